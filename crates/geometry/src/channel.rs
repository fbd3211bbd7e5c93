//! The constricted channel of the seed's microfluidic experiments:
//! [`Geometry::constricted_channel`] from a [`ConstrictionSpec`].

use glam::DVec3;
use serde::{Deserialize, Serialize};

use crate::error::{GeometryError, invalid};
use crate::shape::{FreeSide, Shape};
use crate::walls::{Geometry, Wall};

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
