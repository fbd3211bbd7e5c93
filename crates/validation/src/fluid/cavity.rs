//! C2: the lid-driven cavity at Re = 100 against Ghia, Ghia & Shin (1982).

use fluid_ib::bc::{BoundaryConditions, FaceBc};
use fluid_ib::error::Result;
use fluid_ib::grid::{BoxFace, Grid};
use fluid_ib::solver::{FluidProperties, FluidSolver};
use glam::DVec3;

use super::common::run_failed;
use crate::{Check, Tolerance};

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
        Err(e) => vec![run_failed(case, e, 0.0, Tolerance::Absolute(tol))],
    }
}

/// C2 at the reference resolution 128² (tolerance 0.01).
pub fn c2_cavity() -> Vec<Check> {
    c2_cavity_checks(128, 0.01)
}
