//! IB smoothness: the drag of a sphere shifted by fractions of a cell, and the force history of
//! a sphere moving across cells.

use fluid_ib::error::Result;
use fluid_ib::grid::Grid;
use fluid_ib::ib::SphereKinematics;
use glam::DVec3;

use crate::{Check, Tolerance};

use super::common::{faxen_factor, run_failed, set_wall_far_field, water_stokes};
use super::periodic_array::c4_periodic_array_at;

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
    let (mut s, nu, mu) = water_stokes(grid)?;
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
        set_wall_far_field(&mut s, centre, f, mu, a)?;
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
        Err(e) => v.push(run_failed(case, e, 0.01, Tolerance::AtMost)),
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
        Err(e) => v.push(run_failed(case, e, 0.01, Tolerance::AtMost)),
    }
    v
}
