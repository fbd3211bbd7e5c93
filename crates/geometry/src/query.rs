//! The queries of a [`Shape`]: exact signed distance, the sphere contacts (dispatched to the
//! shape's own module), bounds and free side.

use glam::DVec3;

use crate::boxes::box_contacts;
use crate::cylinder::{CylFrame, cylinder_contacts};
use crate::polygon::closest_boundary;
use crate::prism::prism_contacts;
use crate::shape::{FreeSide, Shape, SurfaceContact, combine};

impl Shape {
    /// Signed distance from `p` to the surface: > 0 in free space, < 0 in the solid. Exact
    /// Euclidean distance for every shape (see the crate docs).
    pub fn signed_distance(&self, p: DVec3) -> f64 {
        match self {
            Shape::Plane { point, normal } => (p - *point).dot(normal.normalize()),
            Shape::Box { min, max, free } => {
                let c = (*min + *max) * 0.5;
                let h = (*max - *min) * 0.5;
                let d = (p - c).abs() - h;
                let out = d.max(DVec3::ZERO).length() + d.max_element().min(0.0);
                match free {
                    FreeSide::Outside => out,
                    FreeSide::Inside => -out,
                }
            }
            Shape::Cylinder {
                start,
                end,
                radius,
                free,
            } => {
                let cyl = CylFrame::new(*start, *end);
                let (t, _, r) = cyl.local(p);
                let out = combine(r - radius, (-t).max(t - cyl.len));
                match free {
                    FreeSide::Outside => out,
                    FreeSide::Inside => -out,
                }
            }
            Shape::ExtrudedPolygon {
                vertices,
                z_min,
                z_max,
                free,
            } => {
                let bp = closest_boundary(vertices, p.truncate());
                let out = combine(bp.signed(), (z_min - p.z).max(p.z - z_max));
                match free {
                    FreeSide::Outside => out,
                    FreeSide::Inside => -out,
                }
            }
        }
    }

    /// Appends to `out` every feature whose surface is closer than `radius` to `centre`
    /// (a sphere of that radius overlaps it). Each physical touching point is reported once
    /// (a vertex shared by two edges is not counted twice). Allocation-free apart from `out`
    /// growing.
    pub fn sphere_contacts(&self, centre: DVec3, radius: f64, out: &mut Vec<SurfaceContact>) {
        self.for_each_contact(centre, radius, &mut |c| out.push(c));
    }

    /// Calls `f` for every contact [`Shape::sphere_contacts`] would report (no allocation).
    pub fn for_each_contact(&self, centre: DVec3, radius: f64, f: &mut impl FnMut(SurfaceContact)) {
        if radius.is_nan() || radius <= 0.0 || !centre.is_finite() {
            return;
        }
        match self {
            Shape::Plane { point, normal } => {
                let n = normal.normalize();
                let d = (centre - *point).dot(n);
                if d < radius {
                    f(SurfaceContact {
                        feature: 0,
                        normal: n,
                        distance: d,
                        point: centre - n * d,
                    });
                }
            }
            Shape::Box { min, max, free } => box_contacts(*min, *max, *free, centre, radius, f),
            Shape::Cylinder {
                start,
                end,
                radius: rc,
                free,
            } => cylinder_contacts(CylFrame::new(*start, *end), *rc, *free, centre, radius, f),
            Shape::ExtrudedPolygon {
                vertices,
                z_min,
                z_max,
                free,
            } => prism_contacts(vertices, *z_min, *z_max, *free, centre, radius, f),
        }
    }

    /// Axis-aligned bounds of the solid part that can be touched (infinite extents as ±∞): the
    /// shape's box for `Outside` solids, all space for `Inside` shapes (their solid is the
    /// complement), a half-space (bounded only along an axis-parallel normal) for planes.
    pub fn bounds(&self) -> (DVec3, DVec3) {
        let inf = DVec3::splat(f64::INFINITY);
        match self {
            Shape::Plane { point, normal } => {
                let mut lo = -inf;
                let mut hi = inf;
                let n = normal.normalize();
                for k in 0..3 {
                    let others_zero = (0..3).filter(|&j| j != k).all(|j| n[j] == 0.0);
                    if others_zero {
                        // Solid is on the side opposite the normal.
                        if n[k] > 0.0 {
                            hi[k] = point[k];
                        } else {
                            lo[k] = point[k];
                        }
                    }
                }
                (lo, hi)
            }
            _ if self.free_side() == Some(FreeSide::Inside) => (-inf, inf),
            _ => self.surface_bounds(),
        }
    }

    /// Axis-aligned bounds of the surface itself (±∞ for a plane): for an `Inside` shape this is
    /// the region that holds its free space.
    pub fn surface_bounds(&self) -> (DVec3, DVec3) {
        let inf = DVec3::splat(f64::INFINITY);
        match self {
            Shape::Plane { .. } => (-inf, inf),
            Shape::Box { min, max, .. } => (*min, *max),
            Shape::Cylinder {
                start, end, radius, ..
            } => {
                // Bounds of the two cap discs: extent r·sqrt(1 − a_k²) along axis k.
                let a = (*end - *start).normalize();
                let e = (DVec3::ONE - a * a)
                    .max(DVec3::ZERO)
                    .to_array()
                    .map(f64::sqrt);
                let e = DVec3::from_array(e) * *radius;
                (start.min(*end) - e, start.max(*end) + e)
            }
            Shape::ExtrudedPolygon {
                vertices,
                z_min,
                z_max,
                ..
            } => {
                let mut lo = DVec3::new(f64::INFINITY, f64::INFINITY, *z_min);
                let mut hi = DVec3::new(f64::NEG_INFINITY, f64::NEG_INFINITY, *z_max);
                for v in vertices {
                    lo.x = lo.x.min(v[0]);
                    lo.y = lo.y.min(v[1]);
                    hi.x = hi.x.max(v[0]);
                    hi.y = hi.y.max(v[1]);
                }
                (lo, hi)
            }
        }
    }

    /// The free side of a closed shape (`None` for a plane).
    pub fn free_side(&self) -> Option<FreeSide> {
        match self {
            Shape::Plane { .. } => None,
            Shape::Box { free, .. }
            | Shape::Cylinder { free, .. }
            | Shape::ExtrudedPolygon { free, .. } => Some(*free),
        }
    }
}
