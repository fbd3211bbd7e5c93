//! Validation cases of REFERENCES.md §C (fluid-ib) as [`Check`] rows (asserted by
//! `tests/fluid.rs`, tabulated by `cargo xtask validate` through [`all`]).
//!
//! Each public `cN_*` function runs the case at its reference resolution; the `*_at`
//! variants take the resolution so the default test suite can run a reduced size with a
//! stated tolerance where the full one is too slow for it.

// As in fluid-ib: stencil-style loops index several arrays with the same index; NaN-aware
// negated comparisons (`!(x <= tol)`) are deliberate so that a NaN fails the check.
#![allow(clippy::needless_range_loop, clippy::neg_cmp_op_on_partial_ord)]

use fluid_ib::bc::{BoundaryConditions, FaceBc, duct_flow_rate};
use fluid_ib::error::Result;
use fluid_ib::grid::{BoxFace, Grid};
use fluid_ib::ib::SphereKinematics;
use fluid_ib::linsolve::SolverKind;
use fluid_ib::solver::{FluidProperties, FluidSolver, Numerics};
use geometry::{FreeSide, Shape};
use glam::DVec3;

use crate::{Check, Tolerance};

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

/// Result of the Schäfer–Turek 2D-1 run.
#[derive(Debug, Clone, Copy)]
pub struct CylinderResult {
    /// Drag coefficient `2F_D/(ρŪ²D)`.
    pub c_d: f64,
    /// Lift coefficient `2F_L/(ρŪ²D)`.
    pub c_l: f64,
    /// Pressure difference p(0.15, 0.2) − p(0.25, 0.2) (Pa).
    pub dp: f64,
    /// Steps run.
    pub steps: usize,
}

/// C3: Schäfer & Turek (1996) 2D-1, Re = 20: channel 2.2 × 0.41 (one periodic cell in z),
/// parabolic inflow `4U_m y(H−y)/H²` with U_m = 0.3, zero-pressure outflow, cylinder
/// D = 0.1 at (0.2, 0.2) as a static immersed body (shared `Shape::Cylinder`), ρ = 1,
/// ν = 1e-3; `ny` cells across the height. Starts from the projected Poiseuille field and
/// runs until c_D changes by less than 1e-5 per 10 steps.
pub fn c3_cylinder_at(ny: usize) -> Result<CylinderResult> {
    let hgt = 0.41;
    let h = hgt / ny as f64;
    let nx = (2.2 / h).round() as usize;
    let grid = Grid::new(DVec3::ZERO, [nx, ny, 1], h)?;
    let um = 0.3;
    let bc = BoundaryConditions::walls()
        .periodic(2)
        .with(
            BoxFace::XMin,
            FaceBc::Inflow(fluid_ib::bc::InflowProfile::Parabolic { max_speed: um }),
        )
        .with(BoxFace::XMax, FaceBc::Pressure { pressure: 0.0 });
    let cyl = Shape::Cylinder {
        start: DVec3::new(0.2, 0.2, -1.0),
        end: DVec3::new(0.2, 0.2, 1.0),
        radius: 0.05,
        free: FreeSide::Outside,
    };
    let mut s = FluidSolver::builder()
        .grid(grid)
        .fluid(FluidProperties::new(1.0, 1e-3))
        .boundary_conditions(bc)
        .immersed_static("cylinder", cyl.clone())
        .build()?;
    s.set_velocity(|x| {
        let inside = cyl.signed_distance(x) < 0.0;
        let u = if inside {
            0.0
        } else {
            4.0 * um * x.y * (hgt - x.y) / (hgt * hgt)
        };
        DVec3::new(u, 0.0, 0.0)
    });
    s.project()?;
    let dt = 0.4 * h / um;
    let ubar = 0.2;
    let d = 0.1;
    let coef = 2.0 / (ubar * ubar * d * h);
    let mut last = f64::NAN;
    let mut steps = 0;
    let mut cd = 0.0;
    let mut cl = 0.0;
    while steps < 20_000 {
        s.advance(dt, &[])?;
        steps += 1;
        let f = s.immersed_loads()[0].1.force;
        cd = f.x * coef;
        cl = f.y * coef;
        if steps % 10 == 0 {
            if (cd - last).abs() < 1e-5 * cd.abs() {
                break;
            }
            last = cd;
        }
    }
    let dp = s.pressure_drop(
        DVec3::new(0.15, 0.2, 0.5 * h),
        DVec3::new(0.25, 0.2, 0.5 * h),
    )?;
    Ok(CylinderResult {
        c_d: cd,
        c_l: cl,
        dp,
        steps,
    })
}

/// C3 rows at `ny` cells across the channel: c_D (2 %), Δp (2 %), and c_L reported with an
/// absolute tolerance of 0.01 (its reference 0.0106 is at the level of the discretisation
/// error of a non-body-fitted grid).
pub fn c3_cylinder_checks(ny: usize) -> Vec<Check> {
    let case = format!(
        "C3 Schäfer–Turek 2D-1 (D/h = {:.0})",
        0.1 * ny as f64 / 0.41
    );
    match c3_cylinder_at(ny) {
        Ok(r) => vec![
            Check::new(
                case.clone(),
                "drag coefficient c_D",
                5.5795,
                r.c_d,
                Tolerance::Relative(0.02),
            ),
            Check::new(
                case.clone(),
                "pressure difference Δp (Pa)",
                0.11752,
                r.dp,
                Tolerance::Relative(0.02),
            ),
            Check::new(
                case,
                "lift coefficient c_L",
                0.010619,
                r.c_l,
                Tolerance::Absolute(0.01),
            ),
        ],
        Err(e) => vec![Check::new(
            case,
            format!("run failed: {e}"),
            5.5795,
            f64::NAN,
            Tolerance::Relative(0.02),
        )],
    }
}

/// C3 at D/h = 20 (82 cells across the channel).
pub fn c3_cylinder() -> Vec<Check> {
    c3_cylinder_checks(82)
}

/// Velocity at `x` of a point force `f` (force on the fluid) at `x0` above a no-slip wall
/// `y = 0` in Stokes flow (Blake, Proc. Camb. Phil. Soc. 70 (1971) 303: Stokeslet, image
/// Stokeslet, Stokes doublet and source doublet), viscosity `mu`.
pub fn blake_velocity(x: DVec3, x0: DVec3, f: DVec3, mu: f64) -> DVec3 {
    let n = 1usize;
    let hh = x0.y;
    let r = x - x0;
    let mut xs = x0;
    xs.y = -hh;
    let rr = x - xs;
    let rl = r.length();
    let rrl = rr.length();
    let g = |v: DVec3, l: f64, i: usize, j: usize| -> f64 {
        (if i == j { 1.0 } else { 0.0 }) / l + v[i] * v[j] / (l * l * l)
    };
    let mut u = DVec3::ZERO;
    let r3 = rrl.powi(3);
    let r5 = rrl.powi(5);
    for i in 0..3 {
        let mut s = 0.0;
        for j in 0..3 {
            if f[j] == 0.0 {
                continue;
            }
            let k = j; // M is diagonal: ∂/∂R_j with sign +1 (parallel) or −1 (normal).
            let m = if j == n { -1.0 } else { 1.0 };
            let dik = if i == k { 1.0 } else { 0.0 };
            let din = if i == n { 1.0 } else { 0.0 };
            let dnk = if n == k { 1.0 } else { 0.0 };
            let dphi = hh * (dik / r3 - 3.0 * rr[i] * rr[k] / r5) + din * rr[k] / r3
                - (dik * rr[n] + rr[i] * dnk) / r3
                + 3.0 * rr[i] * rr[n] * rr[k] / r5;
            s += f[j] * (g(r, rl, i, j) - g(rr, rrl, i, j) + 2.0 * hh * m * dphi);
        }
        u[i] = s / (8.0 * std::f64::consts::PI * mu);
    }
    u
}

/// Far field of a sphere of radius `a` translating near the wall `y = 0` with force `f` on
/// the fluid: `(1 + a²/6 ∇₀²)` applied to the Blake solution (Stokeslet plus the degenerate
/// quadrupole of a rigid sphere; ∇₀² with respect to the source point by central
/// differences).
pub fn blake_sphere_far_field(x: DVec3, x0: DVec3, f: DVec3, mu: f64, a: f64) -> DVec3 {
    let d = 0.05 * a;
    let c = blake_velocity(x, x0, f, mu);
    let mut lap = DVec3::ZERO;
    for k in 0..3 {
        let mut e = DVec3::ZERO;
        e[k] = d;
        lap += blake_velocity(x, x0 + e, f, mu) + blake_velocity(x, x0 - e, f, mu) - 2.0 * c;
    }
    c + a * a / 6.0 * lap / (d * d)
}

/// Faxén's drag factor for a sphere translating parallel to one plane wall, λ = a/h
/// (REFERENCES.md C6).
pub fn faxen_factor(lambda: f64) -> f64 {
    1.0 / (1.0 - 9.0 / 16.0 * lambda + lambda.powi(3) / 8.0
        - 45.0 / 256.0 * lambda.powi(4)
        - lambda.powi(5) / 16.0)
}

/// Result of the wall-drag run.
#[derive(Debug, Clone, Copy)]
pub struct WallDragResult {
    /// Measured drag factor K = F/(6πμaU).
    pub k: f64,
    /// Steps.
    pub steps: usize,
}

/// C6: sphere of radius `a = a_h · h` translating at U parallel to the no-slip wall `y = 0`
/// at centre height a/λ (quasi-steady Stokes). The box extends `half_width · a` to both sides
/// and `top · a` above the sphere; its five outer faces carry the far field of the computed
/// force (Blake's image system plus the sphere's degenerate quadrupole), updated every step,
/// which removes the O(a/L) confinement of a finite box.
pub fn c6_wall_drag_at(lambda: f64, a_h: f64, half_width: f64, top: f64) -> Result<WallDragResult> {
    let h = 1e-6;
    let a = a_h * h;
    let hw = a / lambda;
    let nxz = (2.0 * half_width * a / h).round() as usize;
    let ny = ((hw + top * a) / h).round() as usize;
    let grid = Grid::new(DVec3::ZERO, [nxz, ny, nxz], h)?;
    let rho = 1000.0;
    let nu = 1e-6;
    let mu = rho * nu;
    let mut s = FluidSolver::builder()
        .grid(grid)
        .fluid(FluidProperties::new(rho, nu))
        .numerics(Numerics {
            advection: false,
            ..Numerics::default()
        })
        .build()?;
    let l = grid.lengths();
    let centre = DVec3::new(0.5 * l.x + 0.17 * h, hw, 0.5 * l.z + 0.31 * h);
    let uvel = 1e-6;
    let mut sp = SphereKinematics::at_rest(centre, a);
    sp.velocity = DVec3::new(uvel, 0.0, 0.0);
    let f0 = 6.0 * std::f64::consts::PI * mu * a * uvel;
    let mut f = DVec3::new(f0, 0.0, 0.0);
    let dt = 1e4 * h * h / nu;
    let mut last = f64::NAN;
    let mut steps = 0;
    let mut k = 0.0;
    while steps < 150 {
        for face in [
            BoxFace::XMin,
            BoxFace::XMax,
            BoxFace::YMax,
            BoxFace::ZMin,
            BoxFace::ZMax,
        ] {
            s.set_face_velocity(face, |x| blake_sphere_far_field(x, centre, f, mu, a))?;
        }
        s.advance(dt, &[sp])?;
        steps += 1;
        f = -s.loads()[0].force;
        k = f.x / f0;
        if (k - last).abs() < 2e-6 * k {
            break;
        }
        last = k;
    }
    Ok(WallDragResult { k, steps })
}

/// Zick & Homsy (1982) drag factors of a simple-cubic array (REFERENCES.md C4).
pub const ZICK_HOMSY: [(f64, f64); 2] = [(0.064, 2.810), (0.216, 7.442)];

/// Result of the periodic-array run.
#[derive(Debug, Clone, Copy)]
pub struct ArrayResult {
    /// Drag factor K = F/(6πμaU) with F = ρ g L³ (total force per sphere) and U the
    /// superficial velocity (flow rate / L²).
    pub k: f64,
    /// Hydrodynamic force reported on the sphere divided by ρ g L³ (momentum balance).
    pub force_balance: f64,
    /// Sphere radius in cells.
    pub a_h: f64,
    /// Steps.
    pub steps: usize,
}

/// C4: fixed sphere in a periodic cube of `n` cells at solid fraction `c`, Stokes flow driven
/// by a body force (a mean pressure gradient); `offset` shifts the sphere from the cell
/// centre by a fraction of a cell.
pub fn c4_periodic_array_at(n: usize, c: f64, offset: DVec3) -> Result<ArrayResult> {
    let h = 1e-6;
    let l = n as f64 * h;
    let a = l * (3.0 * c / (4.0 * std::f64::consts::PI)).powf(1.0 / 3.0);
    let grid = Grid::new(DVec3::ZERO, [n, n, n], h)?;
    let bc = BoundaryConditions::walls()
        .periodic(0)
        .periodic(1)
        .periodic(2);
    let rho = 1000.0;
    let nu = 1e-6;
    let mut fl = FluidProperties::new(rho, nu);
    let g = 1.0;
    fl.body_acceleration = DVec3::new(g, 0.0, 0.0);
    let mut s = FluidSolver::builder()
        .grid(grid)
        .fluid(fl)
        .boundary_conditions(bc)
        .numerics(Numerics {
            advection: false,
            ..Numerics::default()
        })
        .build()?;
    let sp = SphereKinematics::at_rest(DVec3::splat(0.5 * l) + offset * h, a);
    let dt = 100.0 * l * l / nu;
    let ftot = rho * g * l * l * l;
    let mu = rho * nu;
    let mut last = f64::NAN;
    let mut steps = 0;
    let mut k = 0.0;
    let mut fb = 0.0;
    while steps < 100 {
        s.advance(dt, &[sp])?;
        steps += 1;
        let uu = s.flow_rate(0, 0.0)? / (l * l);
        k = ftot / (6.0 * std::f64::consts::PI * mu * a * uu);
        fb = s.loads()[0].force.x / ftot;
        if (k - last).abs() < 2e-6 * k {
            break;
        }
        last = k;
    }
    Ok(ArrayResult {
        k,
        force_balance: fb,
        a_h: a / h,
        steps,
    })
}

/// C4 rows: K at c = 0.064 (34³, d/h = 16.9) and c = 0.216 (22³, d/h = 16.4) within 3 %,
/// and the force on the sphere equal to the applied ρgL³ (momentum balance, 1e-3).
pub fn c4_periodic_array() -> Vec<Check> {
    let mut v = Vec::new();
    for (c, kref) in ZICK_HOMSY {
        let n = if c < 0.1 { 34 } else { 22 };
        let case = format!("C4 Zick–Homsy periodic array c={c}");
        match c4_periodic_array_at(n, c, DVec3::new(0.13, 0.29, 0.41)) {
            Ok(r) => {
                v.push(Check::new(
                    case.clone(),
                    format!("drag factor K (d/h = {:.1})", 2.0 * r.a_h),
                    kref,
                    r.k,
                    Tolerance::Relative(0.03),
                ));
                v.push(Check::new(
                    case,
                    "sphere force / ρgL³",
                    1.0,
                    r.force_balance,
                    Tolerance::Relative(1e-3),
                ));
            }
            Err(e) => v.push(Check::new(
                case,
                format!("run failed: {e}"),
                kref,
                f64::NAN,
                Tolerance::Relative(0.03),
            )),
        }
    }
    v
}

/// Smoothness (issue 3): drag factor of the c = 0.216 array with the sphere shifted by
/// 0, ¼, ½, ¾ of a cell along x and by ½ cell along the diagonal; returns
/// `(max K / min K − 1, the K values)`.
pub fn smoothness_offsets_at(n: usize) -> Result<(f64, Vec<f64>)> {
    let mut ks = Vec::new();
    for off in [
        DVec3::ZERO,
        DVec3::new(0.25, 0.0, 0.0),
        DVec3::new(0.5, 0.0, 0.0),
        DVec3::new(0.75, 0.0, 0.0),
        DVec3::splat(0.5),
    ] {
        ks.push(c4_periodic_array_at(n, 0.216, off)?.k);
    }
    let mx = ks.iter().cloned().fold(f64::MIN, f64::max);
    let mn = ks.iter().cloned().fold(f64::MAX, f64::min);
    Ok((mx / mn - 1.0, ks))
}

/// Smoothness of the force history of a sphere moving 0.1 h per step across three cells
/// parallel to a wall (λ = 0.4, a = 4h, far-field box): returns `(max |K − mean|/mean,
/// max |K_{n+1} − K_n|/mean)` over the moving steps.
pub fn smoothness_moving() -> Result<(f64, f64)> {
    let lambda: f64 = 0.4;
    let a_h: f64 = 4.0;
    let h: f64 = 1e-6;
    let a = a_h * h;
    let hw = a / lambda;
    let nxz = (8.0 * a / h).round() as usize + 3;
    let ny = ((hw + 4.0 * a) / h).round() as usize;
    let grid = Grid::new(DVec3::ZERO, [nxz, ny, nxz], h)?;
    let rho = 1000.0;
    let nu = 1e-6;
    let mu = rho * nu;
    let mut s = FluidSolver::builder()
        .grid(grid)
        .fluid(FluidProperties::new(rho, nu))
        .numerics(Numerics {
            advection: false,
            ..Numerics::default()
        })
        .build()?;
    let l = grid.lengths();
    let start = DVec3::new(0.5 * l.x - 1.5 * h, hw, 0.5 * l.z + 0.31 * h);
    let uvel = 1e-6;
    let f0 = 6.0 * std::f64::consts::PI * mu * a * uvel;
    let mut f = DVec3::new(f0 * faxen_factor(lambda), 0.0, 0.0);
    let mut sp = SphereKinematics::at_rest(start, a);
    sp.velocity = DVec3::new(uvel, 0.0, 0.0);
    let mut ks = Vec::new();
    let dt_rest = 1e4 * h * h / nu;
    let dt_move = 0.1 * h / uvel;
    for step in 0..100 {
        let moving = step >= 70;
        if moving {
            sp.position.x += uvel * dt_move;
        }
        let centre = sp.position;
        for face in [
            BoxFace::XMin,
            BoxFace::XMax,
            BoxFace::YMax,
            BoxFace::ZMin,
            BoxFace::ZMax,
        ] {
            s.set_face_velocity(face, |x| blake_sphere_far_field(x, centre, f, mu, a))?;
        }
        s.advance(if moving { dt_move } else { dt_rest }, &[sp])?;
        f = -s.loads()[0].force;
        if moving {
            ks.push(f.x / f0);
        }
    }
    let mean = ks.iter().sum::<f64>() / ks.len() as f64;
    let dev = ks
        .iter()
        .map(|k| (k - mean).abs() / mean)
        .fold(0.0, f64::max);
    let jump = ks
        .windows(2)
        .map(|w| (w[1] - w[0]).abs() / mean)
        .fold(0.0, f64::max);
    Ok((dev, jump))
}

/// Smoothness rows: static offsets (< 1 %) and the moving-sphere force history (< 1 %).
pub fn smoothness() -> Vec<Check> {
    let mut v = Vec::new();
    let case = "IB smoothness (sphere shifted by fractions of a cell)";
    match smoothness_offsets_at(22) {
        Ok((d, _)) => v.push(Check::new(
            case,
            "max K / min K − 1 over 5 sub-cell offsets",
            0.01,
            d,
            Tolerance::AtMost,
        )),
        Err(e) => v.push(Check::new(
            case,
            format!("run failed: {e}"),
            0.01,
            f64::NAN,
            Tolerance::AtMost,
        )),
    }
    let case = "IB smoothness (sphere moving across cells)";
    match smoothness_moving() {
        Ok((dev, jump)) => {
            v.push(Check::new(
                case,
                "max |K − mean| / mean while moving 3 cells",
                0.01,
                dev,
                Tolerance::AtMost,
            ));
            v.push(Check::new(
                case,
                "max step-to-step |ΔK| / mean",
                0.01,
                jump,
                Tolerance::AtMost,
            ));
        }
        Err(e) => v.push(Check::new(
            case,
            format!("run failed: {e}"),
            0.01,
            f64::NAN,
            Tolerance::AtMost,
        )),
    }
    v
}

/// C6 rows: K/K_Faxén at λ = 0.2 and 0.4 (a = 5h, box ±4a laterally and 4a above the
/// sphere, far-field boundaries) within 5 %.
pub fn c6_wall_drag() -> Vec<Check> {
    let mut v = Vec::new();
    for lam in [0.2, 0.4] {
        let case = format!("C6 sphere parallel to a wall λ={lam}");
        match c6_wall_drag_at(lam, 5.0, 4.0, 4.0) {
            Ok(r) => v.push(Check::new(
                case,
                "drag factor F/(6πμaU)",
                faxen_factor(lam),
                r.k,
                Tolerance::Relative(0.05),
            )),
            Err(e) => v.push(Check::new(
                case,
                format!("run failed: {e}"),
                faxen_factor(lam),
                f64::NAN,
                Tolerance::Relative(0.05),
            )),
        }
    }
    v
}

/// Result of the rotating-sphere run.
#[derive(Debug, Clone, Copy)]
pub struct RotationResult {
    /// Torque on the sphere about the rotation axis divided by −8πμa³Ω.
    pub ratio: f64,
    /// Largest force component / (6πμa·Ωa) (must vanish by symmetry).
    pub force_ratio: f64,
    /// Steps.
    pub steps: usize,
}

/// C5: sphere of radius `a = a_h h` rotating at Ω about z in an unbounded fluid (Stokes),
/// emulated by a cube of side `box_a · a` whose faces carry the rotlet far field
/// `u = T × r/(8πμ r³)` of the computed torque T (exact outside a rotating sphere).
pub fn c5_rotating_sphere_at(a_h: f64, box_a: f64) -> Result<RotationResult> {
    let h = 1e-6;
    let a = a_h * h;
    let n = (box_a * a / h).round() as usize;
    let grid = Grid::new(DVec3::ZERO, [n, n, n], h)?;
    let rho = 1000.0;
    let nu = 1e-6;
    let mu = rho * nu;
    let mut s = FluidSolver::builder()
        .grid(grid)
        .fluid(FluidProperties::new(rho, nu))
        .numerics(Numerics {
            advection: false,
            ..Numerics::default()
        })
        .build()?;
    let l = grid.lengths();
    let centre = 0.5 * l + DVec3::new(0.13, 0.29, 0.41) * h;
    let om = 1.0;
    let mut sp = SphereKinematics::at_rest(centre, a);
    sp.angular_velocity = DVec3::new(0.0, 0.0, om);
    let t0 = 8.0 * std::f64::consts::PI * mu * a.powi(3) * om;
    let mut tq = DVec3::new(0.0, 0.0, t0);
    let dt = 1e4 * h * h / nu;
    let mut last = f64::NAN;
    let mut steps = 0;
    let mut ratio = 0.0;
    let mut fr = 0.0;
    while steps < 100 {
        for face in BoxFace::ALL {
            s.set_face_velocity(face, |x| {
                let r = x - centre;
                tq.cross(r) / (8.0 * std::f64::consts::PI * mu * r.length().powi(3))
            })?;
        }
        s.advance(dt, &[sp])?;
        steps += 1;
        let ld = s.loads()[0];
        tq = -ld.torque;
        ratio = -ld.torque.z / t0;
        fr = ld.force.abs().max_element() / (6.0 * std::f64::consts::PI * mu * a * om * a);
        if (ratio - last).abs() < 2e-6 * ratio {
            break;
        }
        last = ratio;
    }
    Ok(RotationResult {
        ratio,
        force_ratio: fr,
        steps,
    })
}

/// C5 rows (a = 6h, box 6a): torque / (8πμa³Ω) within 5 %, net force below 1e-3 of 6πμa²Ω.
pub fn c5_rotating_sphere() -> Vec<Check> {
    let case = "C5 rotating sphere (a = 6h)";
    match c5_rotating_sphere_at(6.0, 6.0) {
        Ok(r) => vec![
            Check::new(
                case,
                "torque / (8πμa³Ω)",
                1.0,
                r.ratio,
                Tolerance::Relative(0.05),
            ),
            Check::new(
                case,
                "|force| / (6πμa²Ω)",
                1e-3,
                r.force_ratio,
                Tolerance::AtMost,
            ),
        ],
        Err(e) => vec![Check::new(
            case,
            format!("run failed: {e}"),
            1.0,
            f64::NAN,
            Tolerance::Relative(0.05),
        )],
    }
}

/// Stokes far field of a rigid sphere of radius `a` exerting force `f` on an unbounded fluid:
/// Stokeslet plus degenerate quadrupole (exact outside a translating sphere).
pub fn stokes_sphere_far_field(x: DVec3, x0: DVec3, f: DVec3, mu: f64, a: f64) -> DVec3 {
    let r = x - x0;
    let l = r.length();
    let rf = r.dot(f);
    let st = f / l + r * rf / (l * l * l);
    let quad = (f / (l * l * l) - 3.0 * r * rf / l.powi(5)) * (a * a / 3.0);
    (st + quad) / (8.0 * std::f64::consts::PI * mu)
}

/// Two touching spheres (centre distance 2a) translating along their line of centres in
/// unbounded Stokes flow: drag per sphere / (6πμaU) (Stimson & Jeffery, Proc. R. Soc. A 111
/// (1926) 110: 0.645). The box faces carry the far field of the pair's total force.
pub fn touching_pair_at(a_h: f64, box_a: f64) -> Result<(f64, f64)> {
    let h = 1e-6;
    let a = a_h * h;
    let n = (box_a * a / h).round() as usize;
    let grid = Grid::new(DVec3::ZERO, [n, n, n], h)?;
    let rho = 1000.0;
    let nu = 1e-6;
    let mu = rho * nu;
    let mut s = FluidSolver::builder()
        .grid(grid)
        .fluid(FluidProperties::new(rho, nu))
        .numerics(Numerics {
            advection: false,
            ..Numerics::default()
        })
        .build()?;
    let centre = 0.5 * grid.lengths() + DVec3::new(0.17, 0.29, 0.41) * h;
    let uvel = 1e-6;
    let mut s1 = SphereKinematics::at_rest(centre - DVec3::X * a, a);
    let mut s2 = SphereKinematics::at_rest(centre + DVec3::X * a, a);
    s1.velocity = DVec3::new(uvel, 0.0, 0.0);
    s2.velocity = s1.velocity;
    let f0 = 6.0 * std::f64::consts::PI * mu * a * uvel;
    let mut f = DVec3::new(2.0 * 0.645 * f0, 0.0, 0.0);
    let dt = 1e4 * h * h / nu;
    let mut last = f64::NAN;
    let (mut k1, mut k2) = (0.0, 0.0);
    for _ in 0..150 {
        for face in BoxFace::ALL {
            s.set_face_velocity(face, |x| stokes_sphere_far_field(x, centre, f, mu, a))?;
        }
        s.advance(dt, &[s1, s2])?;
        let l = s.loads();
        f = -(l[0].force + l[1].force);
        k1 = -l[0].force.x / f0;
        k2 = -l[1].force.x / f0;
        if ((k1 + k2) - last).abs() < 4e-6 * (k1 + k2) {
            break;
        }
        last = k1 + k2;
    }
    Ok((k1, k2))
}

/// Touching-pair rows (a = 5h, box 10a): mean drag factor vs Stimson & Jeffery (3 %), and
/// the two spheres' drags equal by symmetry (1 %).
pub fn touching_pair() -> Vec<Check> {
    let case = "IB touching sphere pair (Stimson & Jeffery 1926)";
    match touching_pair_at(5.0, 10.0) {
        Ok((k1, k2)) => vec![
            Check::new(
                case,
                "drag per sphere / (6πμaU), along the line of centres",
                0.645,
                0.5 * (k1 + k2),
                Tolerance::Relative(0.03),
            ),
            Check::new(
                case,
                "drag of leading / trailing sphere",
                1.0,
                k2 / k1,
                Tolerance::Relative(0.01),
            ),
        ],
        Err(e) => vec![Check::new(
            case,
            format!("run failed: {e}"),
            0.645,
            f64::NAN,
            Tolerance::Relative(0.03),
        )],
    }
}

/// Every fluid validation case at its reference resolution (for `cargo xtask validate`).
pub fn all() -> Vec<Check> {
    let mut v = c1_duct();
    v.extend(c2_cavity());
    v.extend(c3_cylinder());
    v.extend(c4_periodic_array());
    v.extend(c5_rotating_sphere());
    v.extend(c6_wall_drag());
    v.extend(smoothness());
    v.extend(touching_pair());
    v.extend(c7_taylor_green());
    v
}
