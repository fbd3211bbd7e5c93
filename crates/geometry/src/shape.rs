//! The wall primitives as plain data: [`Shape`], its [`FreeSide`] and the [`SurfaceContact`]
//! of a sphere with one of its features; and the product-set distance helper the shapes share.

use glam::DVec3;
use serde::{Deserialize, Serialize};

/// Which side of a closed surface is free space (fluid / particles).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub enum FreeSide {
    /// Free space is inside the surface (a container, a channel outline).
    Inside,
    /// Free space is outside the surface (a post, a solid block, a pore wall).
    Outside,
}

/// One static wall primitive. Lengths in metres. Unknown fields inside a variant are
/// deserialisation errors.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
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

impl SurfaceContact {
    /// The contact of a centre `q` in free space with the point `p` of feature `feature`:
    /// normal from `p` towards `q`, distance `|q − p|`.
    #[inline]
    pub(crate) fn towards_centre(feature: u32, p: DVec3, q: DVec3) -> Self {
        let diff = q - p;
        let d = diff.length();
        Self {
            feature,
            normal: diff / d,
            distance: d,
            point: p,
        }
    }

    /// The one contact of a centre `q` that has crossed the surface, with its nearest surface
    /// point `p`: normal from `q` towards `p` (back to free space), distance `−|p − q|`.
    #[inline]
    pub(crate) fn crossed(feature: u32, p: DVec3, q: DVec3) -> Self {
        let diff = p - q;
        let d = diff.length();
        Self {
            feature,
            normal: diff / d,
            distance: -d,
            point: p,
        }
    }
}

/// Combines a 2D (or radial) signed distance `a` and an axial signed distance `b` into the exact
/// signed distance to the product set (both negative inside).
#[inline]
pub(crate) fn combine(a: f64, b: f64) -> f64 {
    let oa = a.max(0.0);
    let ob = b.max(0.0);
    a.max(b).min(0.0) + (oa * oa + ob * ob).sqrt()
}
