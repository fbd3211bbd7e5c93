//! Two touching spheres translating along their line of centres (Stimson & Jeffery 1926).

use fluid_ib::error::Result;
use fluid_ib::grid::{BoxFace, Grid};
use fluid_ib::ib::SphereKinematics;
use glam::DVec3;

use super::common::{run_failed, stokes_sphere_far_field, water_stokes};
use crate::{Check, Tolerance};

/// Two touching spheres (centre distance 2a) translating along their line of centres in
/// unbounded Stokes flow: drag per sphere / (6πμaU) (Stimson & Jeffery, Proc. R. Soc. A 111
/// (1926) 110: 0.645). The box faces carry the far field of the pair's total force.
pub fn touching_pair_at(a_h: f64, box_a: f64) -> Result<(f64, f64)> {
    let h = 1e-6;
    let a = a_h * h;
    let n = (box_a * a / h).round() as usize;
    let grid = Grid::new(DVec3::ZERO, [n, n, n], h)?;
    let (mut s, nu, mu) = water_stokes(grid)?;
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
        Err(e) => vec![run_failed(case, e, 0.645, Tolerance::Relative(0.03))],
    }
}
