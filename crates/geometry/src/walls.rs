//! A named [`Wall`] and a set of them, [`Geometry`], with the queries over all its walls.

use glam::DVec3;
use serde::{Deserialize, Serialize};

use crate::error::GeometryError;
use crate::shape::{Shape, SurfaceContact};

/// A wall: a named shape.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Wall {
    /// Name used in error messages and output.
    pub name: String,
    /// The primitive.
    pub shape: Shape,
}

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
}
