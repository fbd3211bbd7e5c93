//! [`Shape::validate`]: the parameter checks of every shape.

use glam::DVec3;

use crate::error::{GeometryError, invalid};
use crate::polygon::{self_intersection, signed_area2};
use crate::shape::Shape;

fn finite3(v: DVec3) -> bool {
    v.is_finite()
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
}
