//! Validation cases of REFERENCES.md §C as [`validation::Check`] rows (used by the crate's
//! tests and by `cargo xtask validate` through [`all`]).
//!
//! Each public `cN_*` function runs the case at its reference resolution; the `*_at`
//! variants take the resolution so the default test suite can run a reduced size with a
//! stated tolerance where the full one is too slow for it.

use crate::bc::{BoundaryConditions, FaceBc, duct_flow_rate};
use crate::error::Result;
use crate::grid::{BoxFace, Grid};
use crate::linsolve::SolverKind;
use crate::solver::{FluidProperties, FluidSolver, Numerics};
use geometry::{FreeSide, Shape};
use glam::DVec3;
use validation::{Check, Tolerance};

/// How the C1 duct flow is driven and walled.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum DuctCase {
    /// Periodic along the duct, driven by a body force equal to the pressure gradient;
    /// walls are box faces (grid-aligned).
    BodyForce,
    /// Finite duct with a given pressure on the inlet and outlet faces (pressure-drop BC).
    PressureDrop,
    /// Periodic along the duct with the walls from the shared geometry (a `Shape::Box` with
    /// free space inside), placed off the grid lines (fractions 0.3 h and 0.35 h).
    GeometryWalls,
}

/// Result of one duct run.
#[derive(Debug, Clone, Copy)]
pub struct DuctResult {
    /// Series flow rate (m³/s).
    pub reference: f64,
    /// Computed flow rate (m³/s).
    pub measured: f64,
    /// Steps to steady state.
    pub steps: usize,
}

/// C1: rectangular duct `2a × 2b` (a/b = 0.5) with `n_short` cells across the short side,
/// run to steady state with ν Δt/h² ≈ 100 n²; flow rate vs the series (White eq 3-48).
pub fn c1_duct_at(n_short: usize, case: DuctCase) -> Result<DuctResult> {
    let a = 1e-5; // half height (m)
    let b = 2e-5; // half width
    let rho = 1000.0;
    let nu = 1e-6;
    let mu = rho * nu;
    let gp = 1e5; // −dp/dx (Pa/m)
    let h = 2.0 * a / n_short as f64;
    let (grid, bc, walls, g) = match case {
        DuctCase::BodyForce => {
            let grid = Grid::new(DVec3::ZERO, [1, n_short, 2 * n_short], h)?;
            (
                grid,
                BoundaryConditions::walls().periodic(0),
                None,
                gp / rho,
            )
        }
        DuctCase::PressureDrop => {
            let nx = 4;
            let grid = Grid::new(DVec3::ZERO, [nx, n_short, 2 * n_short], h)?;
            let dp = gp * nx as f64 * h;
            let bc = BoundaryConditions::walls()
                .with(BoxFace::XMin, FaceBc::Pressure { pressure: dp })
                .with(BoxFace::XMax, FaceBc::Pressure { pressure: 0.0 });
            (grid, bc, None, 0.0)
        }
        DuctCase::GeometryWalls => {
            let grid = Grid::new(DVec3::ZERO, [1, n_short + 2, 2 * n_short + 2], h)?;
            let lo = DVec3::new(-1.0, 0.6 * h, 0.7 * h);
            let hi = DVec3::new(1.0, 0.6 * h + 2.0 * a, 0.7 * h + 2.0 * b);
            let shape = Shape::Box {
                min: lo,
                max: hi,
                free: FreeSide::Inside,
            };
            (
                grid,
                BoundaryConditions::walls().periodic(0),
                Some(shape),
                gp / rho,
            )
        }
    };
    let mut fluid = FluidProperties::new(rho, nu);
    fluid.body_acceleration = DVec3::new(g, 0.0, 0.0);
    let mut b_ = FluidSolver::builder()
        .grid(grid)
        .fluid(fluid)
        .boundary_conditions(bc)
        .numerics(Numerics {
            advection: false,
            ..Numerics::default()
        });
    if let Some(w) = walls {
        b_ = b_.walls(w);
    }
    let mut s = b_.build()?;
    let dt = 100.0 * (n_short * n_short) as f64 * h * h / nu;
    let mut q_old = f64::NAN;
    let mut steps = 0;
    let mut q = 0.0;
    while steps < 60 {
        s.advance(dt, &[])?;
        steps += 1;
        q = s.flow_rate(0, 0.0)?;
        if steps > 2 && ((q - q_old) / q).abs() < 1e-11 {
            break;
        }
        q_old = q;
    }
    Ok(DuctResult {
        reference: duct_flow_rate(a, b, gp, mu),
        measured: q,
        steps,
    })
}

/// Observed order `log2(e1/e2)` from errors at spacings h and h/2.
fn order(e_coarse: f64, e_fine: f64) -> f64 {
    (e_coarse.abs() / e_fine.abs()).log2()
}

/// C1 for one drive: flow rate at 16 cells across the short side within 1 %, and the observed
/// order of the flow-rate error on 8/16/32 cells (≥ 1.8).
pub fn c1_duct_case(case: DuctCase) -> Vec<Check> {
    let name = match case {
        DuctCase::BodyForce => "C1 duct (periodic, body force)",
        DuctCase::PressureDrop => "C1 duct (pressure-drop BC)",
        DuctCase::GeometryWalls => "C1 duct (geometry walls off-grid)",
    };
    let run = |n| c1_duct_at(n, case);
    let (r8, r16, r32) = match (run(8), run(16), run(32)) {
        (Ok(a), Ok(b), Ok(c)) => (a, b, c),
        (a, b, c) => {
            let e = [a.err(), b.err(), c.err()].into_iter().flatten().next();
            return vec![Check::new(
                name,
                format!("run failed: {e:?}"),
                1.0,
                f64::NAN,
                Tolerance::Relative(0.01),
            )];
        }
    };
    let e = |r: &DuctResult| (r.measured - r.reference) / r.reference;
    let o1 = order(e(&r8), e(&r16));
    let o2 = order(e(&r16), e(&r32));
    vec![
        Check::new(
            name,
            "flow rate Q at 16 cells (m³/s)",
            r16.reference,
            r16.measured,
            Tolerance::Relative(0.01),
        ),
        Check::new(
            name,
            "observed order of Q error, 8→16 cells",
            1.8,
            o1,
            Tolerance::AtLeast,
        ),
        Check::new(
            name,
            "observed order of Q error, 16→32 cells",
            1.8,
            o2,
            Tolerance::AtLeast,
        ),
    ]
}

/// C1: all three duct variants.
pub fn c1_duct() -> Vec<Check> {
    let mut v = c1_duct_case(DuctCase::BodyForce);
    v.extend(c1_duct_case(DuctCase::PressureDrop));
    v.extend(c1_duct_case(DuctCase::GeometryWalls));
    v
}

/// Ghia, Ghia & Shin (1982) Re = 100: `u(0.5, y)` (REFERENCES.md C2).
pub const GHIA_U: [(f64, f64); 15] = [
    (0.9766, 0.84123),
    (0.9688, 0.78871),
    (0.9609, 0.73722),
    (0.9531, 0.68717),
    (0.8516, 0.23151),
    (0.7344, 0.00332),
    (0.6172, -0.13641),
    (0.5000, -0.20581),
    (0.4531, -0.21090),
    (0.2813, -0.15662),
    (0.1719, -0.10150),
    (0.1016, -0.06434),
    (0.0703, -0.04775),
    (0.0625, -0.04192),
    (0.0547, -0.03717),
];

/// Ghia, Ghia & Shin (1982) Re = 100: `v(x, 0.5)` (REFERENCES.md C2).
pub const GHIA_V: [(f64, f64); 15] = [
    (0.9688, -0.05906),
    (0.9609, -0.07391),
    (0.9531, -0.08864),
    (0.9453, -0.10313),
    (0.9063, -0.16914),
    (0.8594, -0.22445),
    (0.8047, -0.24533),
    (0.5000, 0.05454),
    (0.2344, 0.17527),
    (0.2266, 0.17507),
    (0.1563, 0.16077),
    (0.0938, 0.12317),
    (0.0781, 0.10890),
    (0.0703, 0.10091),
    (0.0625, 0.09233),
];

/// Result of the cavity run: max deviations from Ghia.
#[derive(Debug, Clone, Copy)]
pub struct CavityResult {
    /// max |u − u_Ghia| on the vertical centreline.
    pub max_du: f64,
    /// max |v − v_Ghia| on the horizontal centreline.
    pub max_dv: f64,
    /// Steps to steady state.
    pub steps: usize,
}

/// C2: lid-driven cavity, unit square, lid speed 1, Re = 100 (ν = 0.01), `n × n` cells with
/// one periodic cell in z, run to steady state (max |Δu|/Δt < 1e-4).
pub fn c2_cavity_at(n: usize) -> Result<CavityResult> {
    let h = 1.0 / n as f64;
    let grid = Grid::new(DVec3::ZERO, [n, n, 1], h)?;
    let bc = BoundaryConditions::walls()
        .periodic(2)
        .with(BoxFace::YMax, FaceBc::MovingWall { velocity: DVec3::X });
    let mut s = FluidSolver::builder()
        .grid(grid)
        .fluid(FluidProperties::new(1.0, 0.01))
        .boundary_conditions(bc)
        .build()?;
    let dt = 0.5 * h;
    let mut prev = s.velocity(0).to_vec();
    let mut steps = 0;
    while steps < 40_000 {
        s.advance(dt, &[])?;
        steps += 1;
        if steps % 20 == 0 {
            let cur = s.velocity(0);
            let d = cur
                .iter()
                .zip(&prev)
                .map(|(a, b)| (a - b).abs())
                .fold(0.0, f64::max)
                / (20.0 * dt);
            prev.copy_from_slice(cur);
            if d < 1e-4 {
                break;
            }
        }
    }
    let mut du: f64 = 0.0;
    for (y, u) in GHIA_U {
        du = du.max((s.velocity_at(DVec3::new(0.5, y, 0.5 * h))?.x - u).abs());
    }
    let mut dv: f64 = 0.0;
    for (x, v) in GHIA_V {
        dv = dv.max((s.velocity_at(DVec3::new(x, 0.5, 0.5 * h))?.y - v).abs());
    }
    Ok(CavityResult {
        max_du: du,
        max_dv: dv,
        steps,
    })
}

/// C2 rows at `n` cells with tolerance `tol` on max |Δu|, |Δv|.
pub fn c2_cavity_checks(n: usize, tol: f64) -> Vec<Check> {
    let case = format!("C2 lid-driven cavity Re=100 ({n}²)");
    match c2_cavity_at(n) {
        Ok(r) => vec![
            Check::new(
                case.clone(),
                "max |u − u_Ghia| on x = 0.5",
                0.0,
                r.max_du,
                Tolerance::Absolute(tol),
            ),
            Check::new(
                case,
                "max |v − v_Ghia| on y = 0.5",
                0.0,
                r.max_dv,
                Tolerance::Absolute(tol),
            ),
        ],
        Err(e) => vec![Check::new(
            case,
            format!("run failed: {e}"),
            0.0,
            f64::NAN,
            Tolerance::Absolute(tol),
        )],
    }
}

/// C2 at the reference resolution 128² (tolerance 0.01).
pub fn c2_cavity() -> Vec<Check> {
    c2_cavity_checks(128, 0.01)
}

/// Result of a Taylor–Green run.
#[derive(Debug, Clone, Copy)]
pub struct TaylorGreenResult {
    /// Relative L2 velocity error at the final time.
    pub error: f64,
    /// Kinetic energy ratio E(T)/E(0).
    pub energy_ratio: f64,
    /// Exact ratio exp(−4νk²T) (k = 1, both modes).
    pub energy_ratio_exact: f64,
}

/// C7: 2D Taylor–Green vortex on the periodic square `[0, 2π]²`, `u = sin x cos y F`,
/// `v = −cos x sin y F`, `F = exp(−2νt)`, ν = 0.1, to T = 1 with Δt = 0.4 h (CFL ≤ 0.4).
pub fn c7_taylor_green_at(n: usize, solver: SolverKind) -> Result<TaylorGreenResult> {
    let l = 2.0 * std::f64::consts::PI;
    let h = l / n as f64;
    let nu = 0.1;
    let grid = Grid::new(DVec3::ZERO, [n, n, 1], h)?;
    let bc = BoundaryConditions::walls()
        .periodic(0)
        .periodic(1)
        .periodic(2);
    let mut num = Numerics::default();
    num.solvers.velocity = solver;
    num.solvers.pressure = solver;
    num.solvers.pressure_tolerance = 1e-12;
    num.solvers.velocity_tolerance = 1e-12;
    let mut s = FluidSolver::builder()
        .grid(grid)
        .fluid(FluidProperties::new(1.0, nu))
        .boundary_conditions(bc)
        .numerics(num)
        .build()?;
    let exact =
        |x: DVec3, f: f64| DVec3::new(x.x.sin() * x.y.cos() * f, -x.x.cos() * x.y.sin() * f, 0.0);
    s.set_velocity(|x| exact(x, 1.0));
    s.set_pressure(|x| 0.25 * ((2.0 * x.x).cos() + (2.0 * x.y).cos()));
    let e0 = s.kinetic_energy();
    let t_end = 1.0;
    let steps = (t_end / (0.4 * h)).ceil() as usize;
    let dt = t_end / steps as f64;
    for _ in 0..steps {
        s.advance(dt, &[])?;
    }
    let f = (-2.0 * nu * s.time()).exp();
    let mut num_e = 0.0;
    let mut den = 0.0;
    for c in 0..2 {
        let dims = s.velocity_dims(c);
        let u = s.velocity(c);
        for k in 0..dims[2] {
            for j in 0..dims[1] {
                for i in 0..dims[0] {
                    let idx = i + dims[0] * (j + dims[1] * k);
                    let ue = exact(s.face_position(c, [i, j, k]), f)[c];
                    num_e += (u[idx] - ue).powi(2);
                    den += ue * ue;
                }
            }
        }
    }
    Ok(TaylorGreenResult {
        error: (num_e / den).sqrt(),
        energy_ratio: s.kinetic_energy() / e0,
        energy_ratio_exact: (-4.0 * nu * s.time()).exp(),
    })
}

/// C7 rows: observed order on 16/32/64 cells (≥ 1.8) and the energy decay at 64² (0.1 %).
pub fn c7_taylor_green() -> Vec<Check> {
    let case = "C7 Taylor–Green vortex";
    let r = (
        c7_taylor_green_at(16, SolverKind::Auto),
        c7_taylor_green_at(32, SolverKind::Auto),
        c7_taylor_green_at(64, SolverKind::Auto),
    );
    match r {
        (Ok(a), Ok(b), Ok(c)) => vec![
            Check::new(
                case,
                "observed order of velocity error, 16→32",
                1.8,
                order(a.error, b.error),
                Tolerance::AtLeast,
            ),
            Check::new(
                case,
                "observed order of velocity error, 32→64",
                1.8,
                order(b.error, c.error),
                Tolerance::AtLeast,
            ),
            Check::new(
                case,
                "kinetic energy ratio E(1)/E(0) at 64²",
                c.energy_ratio_exact,
                c.energy_ratio,
                Tolerance::Relative(1e-3),
            ),
        ],
        (a, b, c) => {
            let e = [a.err(), b.err(), c.err()].into_iter().flatten().next();
            vec![Check::new(
                case,
                format!("run failed: {e:?}"),
                1.8,
                f64::NAN,
                Tolerance::AtLeast,
            )]
        }
    }
}

/// Every fluid validation case at its reference resolution (for `cargo xtask validate`).
pub fn all() -> Vec<Check> {
    let mut v = c1_duct();
    v.extend(c2_cavity());
    v.extend(c7_taylor_green());
    v
}
