//! C3: Schäfer & Turek (1996) 2D-1, the channel flow past a static cylinder at Re = 20.

use fluid_ib::bc::{BoundaryConditions, FaceBc};
use fluid_ib::error::Result;
use fluid_ib::grid::{BoxFace, Grid};
use fluid_ib::solver::{FluidProperties, FluidSolver};
use geometry::{FreeSide, Shape};
use glam::DVec3;

use super::common::run_failed;
use crate::{Check, Tolerance};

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
        Err(e) => vec![run_failed(case, e, 5.5795, Tolerance::Relative(0.02))],
    }
}

/// C3 at D/h = 20 (82 cells across the channel).
pub fn c3_cylinder() -> Vec<Check> {
    c3_cylinder_checks(82)
}
