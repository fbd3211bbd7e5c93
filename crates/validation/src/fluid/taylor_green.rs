//! C7: the decaying 2D Taylor–Green vortex (observed order and energy decay).

use fluid_ib::bc::BoundaryConditions;
use fluid_ib::error::Result;
use fluid_ib::grid::Grid;
use fluid_ib::linsolve::SolverKind;
use fluid_ib::solver::{FluidProperties, FluidSolver, Numerics};
use glam::DVec3;

use super::common::{order, run_failed};
use crate::{Check, Tolerance};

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
    // Solver error far below the discretisation error being measured: the right-hand side
    // alone sets the momentum tolerance.
    num.solvers.velocity_change_tolerance = 0.0;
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
            vec![run_failed(case, format!("{e:?}"), 1.8, Tolerance::AtLeast)]
        }
    }
}
