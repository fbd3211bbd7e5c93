//! C1: pressure- or body-force-driven flow through a rectangular duct (White eq 3-48).

use fluid_ib::bc::{BoundaryConditions, FaceBc, duct_flow_rate};
use fluid_ib::error::Result;
use fluid_ib::grid::{BoxFace, Grid};
use fluid_ib::solver::FluidProperties;
use geometry::{FreeSide, Shape};
use glam::DVec3;

use super::common::{order, run_failed, stokes_builder};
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
    let mut b_ = stokes_builder(grid, fluid, bc);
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
            return vec![run_failed(
                name,
                format!("{e:?}"),
                1.0,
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
