//! C6: a sphere translating parallel to a plane wall against Faxén's factor.

use fluid_ib::error::Result;
use fluid_ib::grid::Grid;
use fluid_ib::ib::SphereKinematics;
use glam::DVec3;

use super::common::{faxen_factor, run_failed, set_wall_far_field, water_stokes};
use crate::{Check, Tolerance};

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
    let (mut s, nu, mu) = water_stokes(grid)?;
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
        set_wall_far_field(&mut s, centre, f, mu, a)?;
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
            Err(e) => v.push(run_failed(
                case,
                e,
                faxen_factor(lam),
                Tolerance::Relative(0.05),
            )),
        }
    }
    v
}
