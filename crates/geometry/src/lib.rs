//! Static wall geometry for rodflow (DESIGN §2): the one description of channel walls, posts and
//! pore constrictions that both the DEM (sphere–wall contacts) and the fluid solver (solid mask /
//! solid volume fraction) read.
//!
//! Every [`Shape`] splits space into a *free* region (fluid, particles) and a *solid* region.
//! [`Shape::signed_distance`] is positive in the free region and negative in the solid, and
//! [`Shape::sphere_contacts`] lists the surface features (faces, edges, vertices) a sphere touches,
//! each with a stable feature id so contact history can be keyed by `(sphere, wall, feature)`.
//!
//! TODO(helper): crate-level doctest.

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

/// One static wall primitive. Lengths in metres.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub enum Shape {
    /// Infinite plane through `point`; free space on the side `normal` points to.
    Plane {
        /// A point on the plane.
        point: DVec3,
        /// Normal pointing into free space (normalised on use; must be non-zero).
        normal: DVec3,
    },
    /// Axis-aligned box `[min, max]`.
    Box {
        /// Lower corner.
        min: DVec3,
        /// Upper corner.
        max: DVec3,
        /// `Inside`: a container whose six faces are walls; `Outside`: a solid block.
        free: FreeSide,
    },
    /// Circular cylinder of finite length (a post), axis from `start` to `end`.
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
    /// centre has crossed the surface).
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

impl Shape {
    /// Checks the shape's parameters (non-zero normal, min < max, radius > 0, a simple polygon
    /// with ≥ 3 vertices, z_min < z_max, all finite).
    pub fn validate(&self, wall: &str) -> Result<(), GeometryError> {
        let _ = wall;
        todo!()
    }

    /// Signed distance from `p` to the surface: > 0 in free space, < 0 in the solid.
    pub fn signed_distance(&self, p: DVec3) -> f64 {
        let _ = p;
        todo!()
    }

    /// Appends to `out` every feature whose surface is closer than `radius` to `centre`
    /// (a sphere of that radius overlaps it). Each physical touching point is reported once
    /// (a vertex shared by two edges is not counted twice).
    pub fn sphere_contacts(&self, centre: DVec3, radius: f64, out: &mut Vec<SurfaceContact>) {
        let _ = (centre, radius, out);
        todo!()
    }

    /// Axis-aligned bounds of the solid part that can be touched (infinite extents as ±∞).
    pub fn bounds(&self) -> (DVec3, DVec3) {
        todo!()
    }
}

impl Wall {
    /// A wall from a name and a shape.
    pub fn new(name: impl Into<String>, shape: Shape) -> Self {
        Self { name: name.into(), shape }
    }
}

/// A set of walls; free space is the intersection of the walls' free regions.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct Geometry {
    /// The walls.
    pub walls: Vec<Wall>,
}

impl Geometry {
    /// Validates every wall.
    pub fn validate(&self) -> Result<(), GeometryError> {
        self.walls.iter().try_for_each(|w| w.shape.validate(&w.name))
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
}
