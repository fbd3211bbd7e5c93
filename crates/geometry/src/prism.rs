//! Sphere contacts of a prism (a polygon extruded along z,
//! [`Shape::ExtrudedPolygon`](crate::Shape::ExtrudedPolygon)): the centre inside the solid,
//! level with the prism, or above or below it.

use glam::{DVec2, DVec3};

use crate::polygon::{BoundaryPoint, closest_boundary, signed_area2, vtx};
use crate::shape::{FreeSide, SurfaceContact, combine};

/// Per-call view of a prism's polygon.
struct Prism<'a> {
    v: &'a [[f64; 2]],
    n: usize,
    /// +1 for counter-clockwise vertex order, −1 for clockwise.
    orient: f64,
    /// +1 when free space is outside the polygon, −1 when inside.
    free_sign: f64,
}

impl Prism<'_> {
    #[inline]
    fn edge(&self, i: usize) -> (DVec2, DVec2) {
        let a = vtx(self.v, i);
        let b = vtx(self.v, (i + 1) % self.n);
        (a, b - a)
    }

    /// Unit normal of edge i pointing into free space.
    #[inline]
    fn free_normal(&self, e: DVec2) -> DVec2 {
        DVec2::new(e.y, -e.x).normalize() * (self.orient * self.free_sign)
    }

    /// True when vertex j is a convex corner of the solid.
    #[inline]
    fn solid_convex(&self, j: usize) -> bool {
        let p = vtx(self.v, (j + self.n - 1) % self.n);
        let c = vtx(self.v, j);
        let nx = vtx(self.v, (j + 1) % self.n);
        (c - p).perp_dot(nx - c) * self.orient * self.free_sign > 0.0
    }

    /// True when `q` lies in the normal cone of vertex j (projects past the end of the edge
    /// before j and before the start of the edge after j). Half-open so that a boundary point
    /// belongs to exactly one of face / vertex.
    #[inline]
    fn in_vertex_cone(&self, j: usize, q: DVec2) -> bool {
        let p = vtx(self.v, (j + self.n - 1) % self.n);
        let c = vtx(self.v, j);
        let nx = vtx(self.v, (j + 1) % self.n);
        let w = q - c;
        w.dot(c - p) >= 0.0 && w.dot(nx - c) < 0.0
    }

    /// True when the open segment from `q` to `p` crosses no polygon edge other than those in
    /// `skip` (the edges the contact lies on): the contact is not hidden behind solid material.
    fn visible(&self, q: DVec2, p: DVec2, skip: [usize; 2]) -> bool {
        for i in 0..self.n {
            if i == skip[0] || i == skip[1] {
                continue;
            }
            let (a, e) = self.edge(i);
            let b = a + e;
            let o1 = (p - q).perp_dot(a - q);
            let o2 = (p - q).perp_dot(b - q);
            let o3 = e.perp_dot(q - a);
            let o4 = e.perp_dot(p - a);
            if o1 * o2 < 0.0 && o3 * o4 < 0.0 {
                return false;
            }
        }
        true
    }

    /// 2D feature of the closest boundary point: (is_vertex, index).
    fn boundary_feature(&self, edge: usize, s: f64) -> (bool, usize) {
        if s <= 0.0 {
            (true, edge)
        } else if s >= 1.0 {
            (true, (edge + 1) % self.n)
        } else {
            (false, edge)
        }
    }

    /// Feature id from a 2D part (None = polygon interior, Some((is_vertex, i))) and a vertical
    /// part (−1 bottom, 0 middle, +1 top).
    fn feature_id(&self, h: Option<(bool, usize)>, vz: i32) -> u32 {
        let n = self.n;
        let id = match (h, vz) {
            (Some((false, i)), 0) => i,
            (Some((true, i)), 0) => n + i,
            (None, -1) => 2 * n,
            (None, _) => 2 * n + 1,
            (Some((false, i)), -1) => 2 * n + 2 + i,
            (Some((false, i)), _) => 3 * n + 2 + i,
            (Some((true, i)), -1) => 4 * n + 2 + i,
            (Some((true, i)), _) => 5 * n + 2 + i,
        };
        id as u32
    }
}

/// Calls `f` for every contact of a sphere (centre `q`, `radius`) with the prism of polygon `v`
/// over `z_min..z_max` (feature ids on [`Shape::ExtrudedPolygon`](crate::Shape::ExtrudedPolygon)).
pub(crate) fn prism_contacts(
    v: &[[f64; 2]],
    z_min: f64,
    z_max: f64,
    free: FreeSide,
    q: DVec3,
    radius: f64,
    f: &mut impl FnMut(SurfaceContact),
) {
    let n = v.len();
    if n < 3 {
        return;
    }
    let pr = Prism {
        v,
        n,
        orient: signed_area2(v).signum(),
        free_sign: match free {
            FreeSide::Outside => 1.0,
            FreeSide::Inside => -1.0,
        },
    };
    let q2 = q.truncate();
    let bp = closest_boundary(v, q2);
    let d2 = bp.signed();
    let dz = (z_min - q.z).max(q.z - z_max);
    let out = combine(d2, dz);
    let sd = match free {
        FreeSide::Outside => out,
        FreeSide::Inside => -out,
    };
    if sd >= radius {
        return;
    }
    if sd < 0.0 {
        // Centre inside the solid: one contact at the nearest surface point.
        f(inside_contact(&pr, &bp, z_min, z_max, free, q));
        return;
    }

    // Centre in free space: enumerate local minima of the distance closer than `radius`.
    let vz = if q.z > z_max {
        1
    } else if q.z < z_min {
        -1
    } else {
        0
    };
    if vz == 0 {
        side_contacts(&pr, z_min, z_max, free, q, radius, f);
    } else {
        // Above or below an `Outside` prism (for `Inside`, sd ≥ 0 implies vz == 0).
        cap_contacts(&pr, &bp, vz, z_min, z_max, q, radius, f);
    }
}

/// The one contact of a centre `q` inside the prism's solid: the nearest surface point
/// (`bp` the polygon boundary point nearest to `q`).
fn inside_contact(
    pr: &Prism<'_>,
    bp: &BoundaryPoint,
    z_min: f64,
    z_max: f64,
    free: FreeSide,
    q: DVec3,
) -> SurfaceContact {
    let q2 = q.truncate();
    match free {
        FreeSide::Outside => {
            let side = bp.dist;
            let top = z_max - q.z;
            let bottom = q.z - z_min;
            if side <= top && side <= bottom {
                let p2 = bp.point;
                let nrm = if side > 0.0 {
                    (p2 - q2) / side
                } else {
                    pr.free_normal(pr.edge(bp.edge).1)
                };
                SurfaceContact {
                    feature: pr.feature_id(Some(pr.boundary_feature(bp.edge, bp.s)), 0),
                    normal: nrm.extend(0.0),
                    distance: -side,
                    point: p2.extend(q.z),
                }
            } else if top <= bottom {
                SurfaceContact {
                    feature: pr.feature_id(None, 1),
                    normal: DVec3::Z,
                    distance: -top,
                    point: q2.extend(z_max),
                }
            } else {
                SurfaceContact {
                    feature: pr.feature_id(None, -1),
                    normal: DVec3::NEG_Z,
                    distance: -bottom,
                    point: q2.extend(z_min),
                }
            }
        }
        FreeSide::Inside => {
            let outside2 = !bp.inside && bp.dist > 0.0;
            let (p2, h) = if outside2 {
                (bp.point, Some(pr.boundary_feature(bp.edge, bp.s)))
            } else {
                (q2, None)
            };
            let vz = if q.z > z_max {
                1
            } else if q.z < z_min {
                -1
            } else {
                0
            };
            let p = p2.extend(q.z.clamp(z_min, z_max));
            SurfaceContact::crossed(pr.feature_id(h, vz), p, q)
        }
    }
}

/// The contacts of a centre `q` level with the prism (`z_min ≤ q.z ≤ z_max`) in free space:
/// side faces, vertical edges, and for an `Inside` prism floor and ceiling.
fn side_contacts(
    pr: &Prism<'_>,
    z_min: f64,
    z_max: f64,
    free: FreeSide,
    q: DVec3,
    radius: f64,
    f: &mut impl FnMut(SurfaceContact),
) {
    let (v, n) = (pr.v, pr.n);
    let q2 = q.truncate();
    // Side faces and vertical edges (both free sides).
    for i in 0..n {
        let (a, e) = pr.edge(i);
        let s = (q2 - a).dot(e) / e.length_squared();
        if !(0.0..1.0).contains(&s) {
            continue;
        }
        let nf = pr.free_normal(e);
        let d = (q2 - a).dot(nf);
        if !(0.0..radius).contains(&d) {
            continue;
        }
        let p2 = a + e * s;
        if !pr.visible(q2, p2, [i, i]) {
            continue;
        }
        f(SurfaceContact {
            feature: pr.feature_id(Some((false, i)), 0),
            normal: nf.extend(0.0),
            distance: d,
            point: p2.extend(q.z),
        });
    }
    for j in 0..n {
        if !pr.solid_convex(j) || !pr.in_vertex_cone(j, q2) {
            continue;
        }
        let c = vtx(v, j);
        let w = q2 - c;
        let d = w.length();
        if d >= radius || d == 0.0 {
            continue;
        }
        if !pr.visible(q2, c, [(j + n - 1) % n, j]) {
            continue;
        }
        f(SurfaceContact {
            feature: pr.feature_id(Some((true, j)), 0),
            normal: (w / d).extend(0.0),
            distance: d,
            point: c.extend(q.z),
        });
    }
    if free == FreeSide::Inside {
        let dfloor = q.z - z_min;
        if dfloor < radius {
            f(SurfaceContact {
                feature: pr.feature_id(None, -1),
                normal: DVec3::Z,
                distance: dfloor,
                point: q2.extend(z_min),
            });
        }
        let dceil = z_max - q.z;
        if dceil < radius {
            f(SurfaceContact {
                feature: pr.feature_id(None, 1),
                normal: DVec3::NEG_Z,
                distance: dceil,
                point: q2.extend(z_max),
            });
        }
    }
}

/// The contacts of a centre `q` above (`vz` = 1) or below (−1) an `Outside` prism: the cap,
/// its rims and corners.
#[allow(clippy::too_many_arguments)]
fn cap_contacts(
    pr: &Prism<'_>,
    bp: &BoundaryPoint,
    vz: i32,
    z_min: f64,
    z_max: f64,
    q: DVec3,
    radius: f64,
    f: &mut impl FnMut(SurfaceContact),
) {
    let (v, n) = (pr.v, pr.n);
    let q2 = q.truncate();
    let zc = if vz > 0 { z_max } else { z_min };
    let dzc = (q.z - zc).abs();
    if bp.inside && dzc < radius {
        f(SurfaceContact {
            feature: pr.feature_id(None, vz),
            normal: if vz > 0 { DVec3::Z } else { DVec3::NEG_Z },
            distance: dzc,
            point: q2.extend(zc),
        });
    }
    for i in 0..n {
        let (a, e) = pr.edge(i);
        let s = (q2 - a).dot(e) / e.length_squared();
        if !(0.0..1.0).contains(&s) {
            continue;
        }
        let nf = pr.free_normal(e);
        let dh = (q2 - a).dot(nf);
        if dh < 0.0 {
            continue;
        }
        let p = (a + e * s).extend(zc);
        let c = SurfaceContact::towards_centre(pr.feature_id(Some((false, i)), vz), p, q);
        if c.distance < radius {
            f(c);
        }
    }
    for j in 0..n {
        if !pr.solid_convex(j) || !pr.in_vertex_cone(j, q2) {
            continue;
        }
        let p = vtx(v, j).extend(zc);
        let c = SurfaceContact::towards_centre(pr.feature_id(Some((true, j)), vz), p, q);
        if c.distance < radius {
            f(c);
        }
    }
}
