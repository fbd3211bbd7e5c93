//! C5: a sphere rotating in unbounded Stokes flow (torque 8πμa³Ω).

use fluid_ib::error::Result;
use fluid_ib::grid::{BoxFace, Grid};
use fluid_ib::ib::SphereKinematics;
use glam::DVec3;

use super::common::{run_failed, water_stokes};
use crate::{Check, Tolerance};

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
    let (mut s, nu, mu) = water_stokes(grid)?;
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
        Err(e) => vec![run_failed(case, e, 1.0, Tolerance::Relative(0.05))],
    }
}
