//! Sphere contacts of an axis-aligned box (feature ids on [`Shape::Box`](crate::Shape::Box)).

use glam::DVec3;

use crate::shape::{FreeSide, SurfaceContact};

fn box_feature_from_sides(sides: [Option<usize>; 3], fallback_face: u32) -> u32 {
    let count = sides.iter().filter(|s| s.is_some()).count();
    let side = |k: usize| sides[k].unwrap_or(0);
    match count {
        1 => {
            let k = (0..3).find(|&j| sides[j].is_some()).unwrap_or(0);
            (2 * k + side(k)) as u32
        }
        2 => {
            let k = (0..3).find(|&j| sides[j].is_none()).unwrap_or(0);
            let (b, c) = match k {
                0 => (1, 2),
                1 => (0, 2),
                _ => (0, 1),
            };
            (6 + 4 * k + 2 * side(b) + side(c)) as u32
        }
        3 => (18 + side(0) + 2 * side(1) + 4 * side(2)) as u32,
        _ => fallback_face,
    }
}

pub(crate) fn box_contacts(
    min: DVec3,
    max: DVec3,
    free: FreeSide,
    q: DVec3,
    radius: f64,
    f: &mut impl FnMut(SurfaceContact),
) {
    let inside_box = q.cmpge(min).all() && q.cmple(max).all();
    // Nearest face of the box from an inside point: (distance, axis, side).
    let nearest_face = || {
        let mut best = (f64::INFINITY, 0usize, 0usize);
        for k in 0..3 {
            let dlo = q[k] - min[k];
            let dhi = max[k] - q[k];
            if dlo < best.0 {
                best = (dlo, k, 0);
            }
            if dhi < best.0 {
                best = (dhi, k, 1);
            }
        }
        best
    };
    let face_point = |k: usize, s: usize| {
        let mut p = q;
        p[k] = if s == 0 { min[k] } else { max[k] };
        p
    };
    let axis_dir = |k: usize, sign: f64| {
        let mut n = DVec3::ZERO;
        n[k] = sign;
        n
    };
    // Closest point of the box to an outside point, with the feature it lies on.
    let outside_closest = || {
        let p = q.clamp(min, max);
        let mut sides = [None; 3];
        for k in 0..3 {
            if q[k] < min[k] {
                sides[k] = Some(0);
            } else if q[k] > max[k] {
                sides[k] = Some(1);
            }
        }
        (p, box_feature_from_sides(sides, 0))
    };
    match free {
        FreeSide::Outside => {
            if inside_box {
                let (d, k, s) = nearest_face();
                if -d < radius {
                    f(SurfaceContact {
                        feature: (2 * k + s) as u32,
                        normal: axis_dir(k, if s == 0 { -1.0 } else { 1.0 }),
                        distance: -d,
                        point: face_point(k, s),
                    });
                }
            } else {
                let (p, feature) = outside_closest();
                let c = SurfaceContact::towards_centre(feature, p, q);
                if c.distance < radius {
                    f(c);
                }
            }
        }
        FreeSide::Inside => {
            if inside_box {
                for k in 0..3 {
                    let dlo = q[k] - min[k];
                    if dlo < radius {
                        f(SurfaceContact {
                            feature: (2 * k) as u32,
                            normal: axis_dir(k, 1.0),
                            distance: dlo,
                            point: face_point(k, 0),
                        });
                    }
                    let dhi = max[k] - q[k];
                    if dhi < radius {
                        f(SurfaceContact {
                            feature: (2 * k + 1) as u32,
                            normal: axis_dir(k, -1.0),
                            distance: dhi,
                            point: face_point(k, 1),
                        });
                    }
                }
            } else {
                // Centre has left the container: one contact, pointing back inside.
                let (p, feature) = outside_closest();
                f(SurfaceContact::crossed(feature, p, q));
            }
        }
    }
}
