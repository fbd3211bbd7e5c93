//! C4: Stokes flow through a simple-cubic array of fixed spheres against Zick & Homsy (1982).

use fluid_ib::bc::BoundaryConditions;
use fluid_ib::error::Result;
use fluid_ib::grid::Grid;
use fluid_ib::ib::SphereKinematics;
use fluid_ib::solver::FluidProperties;
use glam::DVec3;

use super::common::{run_failed, stokes_builder};
use crate::{Check, Tolerance};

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
    let mut s = stokes_builder(grid, fl, bc).build()?;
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
            Err(e) => v.push(run_failed(case, e, kref, Tolerance::Relative(0.03))),
        }
    }
    v
}
