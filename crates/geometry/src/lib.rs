//! Static wall geometry for rodflow (DESIGN §2): the one description of channel walls, posts and
//! pore constrictions that both the DEM (sphere–wall contacts) and the fluid solver (solid mask /
//! solid volume fraction) read.
//!
//! Every [`Shape`] splits space into a *free* region (fluid, particles) and a *solid* region.
//! [`Shape::signed_distance`] is positive in the free region and negative in the solid, and
//! [`Shape::sphere_contacts`] lists the surface features (faces, edges, vertices) a sphere touches,
//! each with a stable feature id so contact history can be keyed by `(sphere, wall, feature)`.
//!
//! # Exactness
//!
//! `signed_distance` is the true Euclidean distance to the shape's surface, with sign, for every
//! shape and both [`FreeSide`]s — including concave polygons (the sign comes from a crossing-number
//! point-in-polygon test, the magnitude from the nearest edge) and finite cylinders with their caps
//! and rims. For a prism `P × [z_min, z_max]` the distance uses the product-set identity
//! `dist((a, b), P × I)² = dist(a, P)² + dist(b, I)²` outside and `min(dist to ∂P, dist to ∂I)`
//! inside, both exact. [`Geometry::signed_distance`] (the minimum over walls) is exact in free
//! space; inside a region where several walls' solids overlap it is an upper bound of the true
//! (negative) distance.
//!
//! # Contacts
//!
//! [`Shape::sphere_contacts`] reports the *local minima* of the distance from the sphere centre to
//! the surface that are closer than the radius: a face when the centre projects inside it, an
//! edge or vertex only when the centre lies in its normal cone (so a vertex shared by two edges is
//! reported once, under its own feature id, and never together with the faces it bounds). Faces
//! hidden behind solid material from the centre are not reported. If the centre itself is inside
//! the solid, exactly one contact is reported: the nearest surface point, with `distance < 0` and
//! `normal` pointing from the centre's side out to free space. Feature ids are listed on each
//! [`Shape`] variant. A contact moving from a face onto an edge changes feature id (the tangential
//! history of the DEM restarts there, as with LIGGGHTS mesh walls).
//!
//! ```
//! use geometry::{FreeSide, Geometry, Shape, Wall};
//! use glam::DVec3;
//!
//! // A container box with a solid post standing on its floor.
//! let geo = Geometry {
//!     walls: vec![
//!         Wall::new("box", Shape::Box { min: DVec3::ZERO, max: DVec3::splat(1.0), free: FreeSide::Inside }),
//!         Wall::new(
//!             "post",
//!             Shape::Cylinder {
//!                 start: DVec3::new(0.5, 0.5, 0.0),
//!                 end: DVec3::new(0.5, 0.5, 0.5),
//!                 radius: 0.1,
//!                 free: FreeSide::Outside,
//!             },
//!         ),
//!     ],
//! };
//! geo.validate().unwrap();
//! // 0.2 from the post's side, 0.3 from the floor.
//! let p = DVec3::new(0.8, 0.5, 0.3);
//! assert!((geo.signed_distance(p) - 0.2).abs() < 1e-12);
//! assert!(geo.is_solid(DVec3::new(0.5, 0.5, 0.2)));
//!
//! // A sphere of radius 0.05 in the floor corner touches three faces of the box.
//! let mut contacts = Vec::new();
//! geo.sphere_contacts(DVec3::splat(0.04), 0.05, &mut contacts);
//! assert_eq!(contacts.len(), 3);
//! for (wall, c) in &contacts {
//!     assert_eq!(*wall, 0);
//!     assert!((c.distance - 0.04).abs() < 1e-12);
//! }
//! ```

use glam::{DVec2, DVec3};
use serde::{Deserialize, Serialize};

mod polygon;

use polygon::{closest_boundary, self_intersection, signed_area2, vtx};

/// Which side of a closed surface is free space (fluid / particles).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub enum FreeSide {
    /// Free space is inside the surface (a container, a channel outline).
    Inside,
    /// Free space is outside the surface (a post, a solid block, a pore wall).
    Outside,
}

/// One static wall primitive. Lengths in metres.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub enum Shape {
    /// Infinite plane through `point`; free space on the side `normal` points to.
    ///
    /// Feature id: 0.
    Plane {
        /// A point on the plane.
        point: DVec3,
        /// Normal pointing into free space (normalised on use; must be non-zero).
        normal: DVec3,
    },
    /// Axis-aligned box `[min, max]`.
    ///
    /// Feature ids: faces `2k + s` (axis k = 0, 1, 2 for x, y, z; s = 0 the `min` face, 1 the
    /// `max` face), so 0..6; edges `6 + 4k + 2 s_b + s_c` for the edge parallel to axis k at side
    /// `s_b` of the next lower-numbered other axis b and side `s_c` of the remaining axis c, so
    /// 6..18; vertices `18 + s_x + 2 s_y + 4 s_z`, so 18..26. An `Inside` box (container) reports up
    /// to three face contacts at a corner; edges and vertices appear only for `Outside` (or for a
    /// sphere whose centre has left the container).
    Box {
        /// Lower corner.
        min: DVec3,
        /// Upper corner.
        max: DVec3,
        /// `Inside`: a container whose six faces are walls; `Outside`: a solid block.
        free: FreeSide,
    },
    /// Circular cylinder of finite length (a post), axis from `start` to `end`, closed by flat
    /// caps.
    ///
    /// Feature ids: side 0, cap at `start` 1, cap at `end` 2, rim at `start` 3, rim at `end` 4.
    /// `Inside` (free space inside a closed can; make it longer than the domain for an open
    /// pipe) reports side and cap contacts; rims appear only for `Outside` (or as the single
    /// contact of a centre that has left the can).
    Cylinder {
        /// Centre of one end cap.
        start: DVec3,
        /// Centre of the other end cap.
        end: DVec3,
        /// Radius.
        radius: f64,
        /// `Outside`: a solid post; `Inside`: a pipe.
        free: FreeSide,
    },
    /// A simple 2D polygon in the x–y plane (vertices counter-clockwise or clockwise, not
    /// self-intersecting), extruded along z from `z_min` to `z_max` — a printed pore constriction.
    ///
    /// With `n` vertices, feature ids: side face of edge i (vertex i → i+1) `i`; vertical edge at
    /// vertex i `n + i`; bottom cap `2n`; top cap `2n + 1`; bottom rim of edge i `2n + 2 + i`; top
    /// rim of edge i `3n + 2 + i`; bottom corner at vertex i `4n + 2 + i`; top corner at vertex i
    /// `5n + 2 + i`. Only vertices that are convex as seen from the solid are ever reported as
    /// vertical edges; `Inside` (a channel outline: floor, ceiling and side walls) reports side
    /// faces, vertical edges, floor (`2n`) and ceiling (`2n + 1`) (rims and corners only as the
    /// single contact of a centre that has left the channel). For the DEM hot loop, cache
    /// [`Shape::surface_bounds`] per wall and skip spheres farther than their radius from it:
    /// each call is O(n) in the vertex count.
    ExtrudedPolygon {
        /// Polygon vertices `[x, y]`, at least three, the last joined to the first.
        vertices: Vec<[f64; 2]>,
        /// Bottom of the extrusion.
        z_min: f64,
        /// Top of the extrusion.
        z_max: f64,
        /// `Outside`: a solid prism; `Inside`: a channel outline (free space inside the prism).
        free: FreeSide,
    },
}

/// A point where a sphere touches (or nearly touches) a wall feature.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SurfaceContact {
    /// Stable id of the face / edge / vertex within the shape (for contact-history keys).
    pub feature: u32,
    /// Unit normal at the contact, pointing from the wall into free space (towards the centre).
    pub normal: DVec3,
    /// Distance from the sphere centre to the surface point, along `normal` (may be < 0 if the
    /// centre has crossed the surface). `centre = point + distance * normal`.
    pub distance: f64,
    /// Closest point on the wall surface.
    pub point: DVec3,
}

/// A wall: a named shape.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Wall {
    /// Name used in error messages and output.
    pub name: String,
    /// The primitive.
    pub shape: Shape,
}

/// Errors in a geometry description; each names the offending field and value.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum GeometryError {
    /// A field has an invalid value.
    #[error("wall `{wall}`: field `{field}` = {value}: {reason}")]
    InvalidField {
        /// Wall name.
        wall: String,
        /// Field name.
        field: &'static str,
        /// The value as written.
        value: String,
        /// Why it is rejected.
        reason: &'static str,
    },
}

fn invalid(
    wall: &str,
    field: &'static str,
    value: impl std::fmt::Debug,
    reason: &'static str,
) -> GeometryError {
    GeometryError::InvalidField {
        wall: wall.to_string(),
        field,
        value: format!("{value:?}"),
        reason,
    }
}

fn finite3(v: DVec3) -> bool {
    v.is_finite()
}

/// Combines a 2D (or radial) signed distance `a` and an axial signed distance `b` into the exact
/// signed distance to the product set (both negative inside).
#[inline]
fn combine(a: f64, b: f64) -> f64 {
    let oa = a.max(0.0);
    let ob = b.max(0.0);
    a.max(b).min(0.0) + (oa * oa + ob * ob).sqrt()
}

impl Shape {
    /// Checks the shape's parameters (non-zero normal, min < max, radius > 0, a simple polygon
    /// with ≥ 3 vertices, z_min < z_max, all finite).
    pub fn validate(&self, wall: &str) -> Result<(), GeometryError> {
        match self {
            Shape::Plane { point, normal } => {
                if !finite3(*point) {
                    return Err(invalid(wall, "point", point, "must be finite"));
                }
                if !finite3(*normal) {
                    return Err(invalid(wall, "normal", normal, "must be finite"));
                }
                let l = normal.length();
                if !(l > 0.0 && l.is_finite()) {
                    return Err(invalid(wall, "normal", normal, "must be non-zero"));
                }
            }
            Shape::Box { min, max, .. } => {
                if !finite3(*min) {
                    return Err(invalid(wall, "min", min, "must be finite"));
                }
                if !finite3(*max) {
                    return Err(invalid(wall, "max", max, "must be finite"));
                }
                if !(min.cmplt(*max).all()) {
                    return Err(invalid(
                        wall,
                        "max",
                        max,
                        "must be greater than min in every component",
                    ));
                }
            }
            Shape::Cylinder {
                start, end, radius, ..
            } => {
                if !finite3(*start) {
                    return Err(invalid(wall, "start", start, "must be finite"));
                }
                if !finite3(*end) {
                    return Err(invalid(wall, "end", end, "must be finite"));
                }
                let l = (*end - *start).length();
                if !(l > 0.0 && l.is_finite()) {
                    return Err(invalid(
                        wall,
                        "end",
                        end,
                        "must differ from start (axis length > 0)",
                    ));
                }
                if !(radius.is_finite() && *radius > 0.0) {
                    return Err(invalid(wall, "radius", radius, "must be finite and > 0"));
                }
            }
            Shape::ExtrudedPolygon {
                vertices,
                z_min,
                z_max,
                ..
            } => {
                if vertices.len() < 3 {
                    return Err(invalid(
                        wall,
                        "vertices",
                        vertices,
                        "a polygon needs at least 3 vertices",
                    ));
                }
                if let Some(v) = vertices
                    .iter()
                    .find(|v| !(v[0].is_finite() && v[1].is_finite()))
                {
                    return Err(invalid(
                        wall,
                        "vertices",
                        v,
                        "vertex coordinates must be finite",
                    ));
                }
                let n = vertices.len();
                for i in 0..n {
                    if vertices[i] == vertices[(i + 1) % n] {
                        return Err(invalid(
                            wall,
                            "vertices",
                            vertices[i],
                            "repeated consecutive vertex (zero-length edge)",
                        ));
                    }
                }
                let a2 = signed_area2(vertices);
                if !(a2.abs() > 0.0 && a2.is_finite()) {
                    return Err(invalid(wall, "vertices", vertices, "polygon has zero area"));
                }
                if let Some((i, j)) = self_intersection(vertices) {
                    return Err(invalid(
                        wall,
                        "vertices",
                        (i, vertices[i], j, vertices[j]),
                        "polygon is not simple: edges starting at these vertices intersect",
                    ));
                }
                if !z_min.is_finite() {
                    return Err(invalid(wall, "z_min", z_min, "must be finite"));
                }
                if !z_max.is_finite() {
                    return Err(invalid(wall, "z_max", z_max, "must be finite"));
                }
                if z_min >= z_max {
                    return Err(invalid(wall, "z_max", z_max, "must be greater than z_min"));
                }
            }
        }
        Ok(())
    }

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

// ---------------------------------------------------------------------------------------------
// Box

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

fn box_contacts(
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
                let diff = q - p;
                let d = diff.length();
                if d < radius {
                    f(SurfaceContact {
                        feature,
                        normal: diff / d,
                        distance: d,
                        point: p,
                    });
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
                let diff = p - q;
                let d = diff.length();
                f(SurfaceContact {
                    feature,
                    normal: diff / d,
                    distance: -d,
                    point: p,
                });
            }
        }
    }
}

// ---------------------------------------------------------------------------------------------
// Cylinder

/// Axis frame of a cylinder.
#[derive(Debug, Clone, Copy)]
struct CylFrame {
    start: DVec3,
    axis: DVec3,
    len: f64,
}

impl CylFrame {
    #[inline]
    fn new(start: DVec3, end: DVec3) -> Self {
        let d = end - start;
        let len = d.length();
        Self {
            start,
            axis: d / len,
            len,
        }
    }

    /// Axial coordinate t, radial unit vector, radial distance.
    #[inline]
    fn local(&self, p: DVec3) -> (f64, DVec3, f64) {
        let w = p - self.start;
        let t = w.dot(self.axis);
        let rho = w - self.axis * t;
        let r = rho.length();
        let u = if r > 0.0 {
            rho / r
        } else {
            self.axis.any_orthonormal_vector()
        };
        (t, u, r)
    }
}

fn cylinder_contacts(
    cyl: CylFrame,
    rc: f64,
    free: FreeSide,
    q: DVec3,
    radius: f64,
    f: &mut impl FnMut(SurfaceContact),
) {
    let (t, u, r) = cyl.local(q);
    let a = cyl.axis;
    let l = cyl.len;
    let out = combine(r - rc, (-t).max(t - l));
    let inside_can = out < 0.0;
    // Closest point on the closed can's surface for a point outside it (or on it).
    let outer_closest = || {
        let tc = t.clamp(0.0, l);
        let rr = r.min(rc);
        let p = cyl.start + a * tc + u * rr;
        let feature = if (0.0..=l).contains(&t) {
            0
        } else if t < 0.0 {
            if r <= rc { 1 } else { 3 }
        } else if r <= rc {
            2
        } else {
            4
        };
        (p, feature)
    };
    match free {
        FreeSide::Outside => {
            if inside_can {
                let ds = rc - r;
                let d0 = t;
                let d1 = l - t;
                let c = if ds <= d0 && ds <= d1 {
                    SurfaceContact {
                        feature: 0,
                        normal: u,
                        distance: -ds,
                        point: cyl.start + a * t + u * rc,
                    }
                } else if d0 <= d1 {
                    SurfaceContact {
                        feature: 1,
                        normal: -a,
                        distance: -d0,
                        point: q - a * t,
                    }
                } else {
                    SurfaceContact {
                        feature: 2,
                        normal: a,
                        distance: -d1,
                        point: q + a * d1,
                    }
                };
                if c.distance < radius {
                    f(c);
                }
            } else if out < radius {
                let c = if (0.0..=l).contains(&t) && r >= rc {
                    SurfaceContact {
                        feature: 0,
                        normal: u,
                        distance: r - rc,
                        point: cyl.start + a * t + u * rc,
                    }
                } else if r <= rc {
                    // On or beyond a cap face.
                    if t <= 0.5 * l {
                        SurfaceContact {
                            feature: 1,
                            normal: -a,
                            distance: -t,
                            point: q - a * t,
                        }
                    } else {
                        SurfaceContact {
                            feature: 2,
                            normal: a,
                            distance: t - l,
                            point: q - a * (t - l),
                        }
                    }
                } else {
                    let (p, feature) = outer_closest();
                    let diff = q - p;
                    let d = diff.length();
                    SurfaceContact {
                        feature,
                        normal: diff / d,
                        distance: d,
                        point: p,
                    }
                };
                f(c);
            }
        }
        FreeSide::Inside => {
            if out <= 0.0 {
                let ds = rc - r;
                if ds < radius {
                    f(SurfaceContact {
                        feature: 0,
                        normal: -u,
                        distance: ds,
                        point: cyl.start + a * t + u * rc,
                    });
                }
                if t < radius {
                    f(SurfaceContact {
                        feature: 1,
                        normal: a,
                        distance: t,
                        point: q - a * t,
                    });
                }
                let d1 = l - t;
                if d1 < radius {
                    f(SurfaceContact {
                        feature: 2,
                        normal: -a,
                        distance: d1,
                        point: q + a * d1,
                    });
                }
            } else {
                let (p, feature) = outer_closest();
                let diff = p - q;
                let d = diff.length();
                f(SurfaceContact {
                    feature,
                    normal: diff / d,
                    distance: -d,
                    point: p,
                });
            }
        }
    }
}

// ---------------------------------------------------------------------------------------------
// Extruded polygon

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

fn prism_contacts(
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
        let c = match free {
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
                let diff = p - q;
                let d = diff.length();
                SurfaceContact {
                    feature: pr.feature_id(h, vz),
                    normal: diff / d,
                    distance: -d,
                    point: p,
                }
            }
        };
        f(c);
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
        return;
    }

    // Above or below an `Outside` prism (for `Inside`, sd ≥ 0 implies vz == 0).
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
        let diff = q - p;
        let d = diff.length();
        if d < radius {
            f(SurfaceContact {
                feature: pr.feature_id(Some((false, i)), vz),
                normal: diff / d,
                distance: d,
                point: p,
            });
        }
    }
    for j in 0..n {
        if !pr.solid_convex(j) || !pr.in_vertex_cone(j, q2) {
            continue;
        }
        let p = vtx(v, j).extend(zc);
        let diff = q - p;
        let d = diff.length();
        if d < radius {
            f(SurfaceContact {
                feature: pr.feature_id(Some((true, j)), vz),
                normal: diff / d,
                distance: d,
                point: p,
            });
        }
    }
}

// ---------------------------------------------------------------------------------------------

impl Wall {
    /// A wall from a name and a shape.
    pub fn new(name: impl Into<String>, shape: Shape) -> Self {
        Self {
            name: name.into(),
            shape,
        }
    }
}

/// A set of walls; free space is the intersection of the walls' free regions.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct Geometry {
    /// The walls.
    pub walls: Vec<Wall>,
}

/// Dimensions of a straight channel with a symmetric pore constriction (a throat), as printed in
/// the microfluidic experiments of the seed SI §4 (200 µm wide, 20 µm high channels). The channel
/// runs along x from 0 to `length`, spans `|y| ≤ width / 2` and `0 ≤ z ≤ height`; the throat is
/// centred at `x = throat_x`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ConstrictionSpec {
    /// Channel length along x (m).
    pub length: f64,
    /// Channel width along y (m).
    pub width: f64,
    /// Channel height along z (m).
    pub height: f64,
    /// Free width of the throat (m), < `width`.
    pub throat_width: f64,
    /// Length of the straight part of the throat along x (m), ≥ 0.
    pub throat_length: f64,
    /// Length along x of each converging / diverging ramp (m), ≥ 0.
    pub taper_length: f64,
    /// x position of the throat centre (m).
    pub throat_x: f64,
}

impl Geometry {
    /// Validates every wall.
    pub fn validate(&self) -> Result<(), GeometryError> {
        self.walls
            .iter()
            .try_for_each(|w| w.shape.validate(&w.name))
    }

    /// Signed distance to the nearest wall (min over walls): > 0 in free space.
    pub fn signed_distance(&self, p: DVec3) -> f64 {
        self.walls
            .iter()
            .map(|w| w.shape.signed_distance(p))
            .fold(f64::INFINITY, f64::min)
    }

    /// True where `p` is inside some wall's solid.
    pub fn is_solid(&self, p: DVec3) -> bool {
        self.signed_distance(p) < 0.0
    }

    /// Appends `(wall index, contact)` for every wall feature a sphere at `centre` with `radius`
    /// overlaps (see [`Shape::sphere_contacts`]). Allocation-free apart from `out` growing.
    pub fn sphere_contacts(
        &self,
        centre: DVec3,
        radius: f64,
        out: &mut Vec<(u32, SurfaceContact)>,
    ) {
        for (k, w) in self.walls.iter().enumerate() {
            w.shape
                .for_each_contact(centre, radius, &mut |c| out.push((k as u32, c)));
        }
    }

    /// A straight channel with a pore constriction: floor, ceiling and the two side walls as
    /// planes (walls 0–3: `floor`, `ceiling`, `side -y`, `side +y`), and the two constriction
    /// teeth as solid trapezoidal prisms (walls 4–5) whose slanted faces continue into the side
    /// walls and whose caps are buried in the floor and ceiling, so that no artificial edge of a
    /// tooth lies on a free surface. Inlet (x = 0) and outlet (x = `length`) are open.
    pub fn constricted_channel(spec: &ConstrictionSpec) -> Result<Geometry, GeometryError> {
        let w = "constricted_channel";
        let pos = |field: &'static str, v: f64| {
            if v.is_finite() && v > 0.0 {
                Ok(())
            } else {
                Err(invalid(w, field, v, "must be finite and > 0"))
            }
        };
        let nonneg = |field: &'static str, v: f64| {
            if v.is_finite() && v >= 0.0 {
                Ok(())
            } else {
                Err(invalid(w, field, v, "must be finite and >= 0"))
            }
        };
        pos("length", spec.length)?;
        pos("width", spec.width)?;
        pos("height", spec.height)?;
        pos("throat_width", spec.throat_width)?;
        nonneg("throat_length", spec.throat_length)?;
        nonneg("taper_length", spec.taper_length)?;
        if spec.throat_width >= spec.width {
            return Err(invalid(
                w,
                "throat_width",
                spec.throat_width,
                "must be smaller than width",
            ));
        }
        if !spec.throat_x.is_finite() {
            return Err(invalid(w, "throat_x", spec.throat_x, "must be finite"));
        }
        if spec.throat_length + spec.taper_length <= 0.0 {
            return Err(invalid(
                w,
                "throat_length",
                spec.throat_length,
                "throat_length + taper_length must be > 0",
            ));
        }
        let hw = 0.5 * spec.width;
        let ht = 0.5 * spec.throat_width;
        let pad = spec.width;
        let xb = spec.throat_x - 0.5 * spec.throat_length;
        let xc = spec.throat_x + 0.5 * spec.throat_length;
        // The ramp runs from (xb − taper, −hw) to (xb, −ht); continue it down to y = −hw − pad.
        let run_per_drop = spec.taper_length / (hw - ht);
        let xa = xb - spec.taper_length - pad * run_per_drop;
        let xd = xc + spec.taper_length + pad * run_per_drop;
        let lower = vec![[xa, -hw - pad], [xd, -hw - pad], [xc, -ht], [xb, -ht]];
        let upper = vec![[xa, hw + pad], [xb, ht], [xc, ht], [xd, hw + pad]];
        let (z0, z1) = (-spec.height, 2.0 * spec.height);
        let g = Geometry {
            walls: vec![
                Wall::new(
                    "floor",
                    Shape::Plane {
                        point: DVec3::ZERO,
                        normal: DVec3::Z,
                    },
                ),
                Wall::new(
                    "ceiling",
                    Shape::Plane {
                        point: DVec3::new(0.0, 0.0, spec.height),
                        normal: DVec3::NEG_Z,
                    },
                ),
                Wall::new(
                    "side -y",
                    Shape::Plane {
                        point: DVec3::new(0.0, -hw, 0.0),
                        normal: DVec3::Y,
                    },
                ),
                Wall::new(
                    "side +y",
                    Shape::Plane {
                        point: DVec3::new(0.0, hw, 0.0),
                        normal: DVec3::NEG_Y,
                    },
                ),
                Wall::new(
                    "constriction -y",
                    Shape::ExtrudedPolygon {
                        vertices: lower,
                        z_min: z0,
                        z_max: z1,
                        free: FreeSide::Outside,
                    },
                ),
                Wall::new(
                    "constriction +y",
                    Shape::ExtrudedPolygon {
                        vertices: upper,
                        z_min: z0,
                        z_max: z1,
                        free: FreeSide::Outside,
                    },
                ),
            ],
        };
        g.validate()?;
        Ok(g)
    }
}
