//! The file layout shared by the writer and the reader: topics, schema names, the packed field
//! lists, the companion JSON records and the display scales.

use serde::{Deserialize, Deserializer, Serialize};

/// Version of the file layout below, written to the metadata record (`format_version`).
pub const FORMAT_VERSION: &str = "1";

/// Name of the MCAP metadata record holding the run metadata, the scales and the static scene.
pub const METADATA_NAME: &str = "rodflow";

/// Topic of the Foxglove scene (walls once, then one entity per rod and frame).
pub const TOPIC_SCENE: &str = "/scene";
/// Topic of the static walls and the domain outline (`foxglove.SceneUpdate`, once at t = 0):
/// their own topic, so a player that re-sends the last message of each topic on a seek keeps
/// them.
pub const TOPIC_WALLS: &str = "/walls";
/// Topic of the per-sphere point cloud (every sphere field, exact).
pub const TOPIC_SPHERES: &str = "/spheres";
/// Topic of the per-frame companion record (time, step, sphere count, bonds).
pub const TOPIC_FRAMES: &str = "/frames";
/// Topic of the fluid slice grid.
pub const TOPIC_FLUID: &str = "/fluid/slice";
/// Topic of the per-slice companion record (time, step, exact slice geometry).
pub const TOPIC_FLUID_INFO: &str = "/fluid/slice_info";
/// Topic of the per-rod scalars.
pub const TOPIC_RODS: &str = "/rods";
/// Topic of the run events.
pub const TOPIC_EVENTS: &str = "/events";

/// Frame id of every 3D message (there are no transforms: it is the display frame).
pub const FRAME_ID: &str = "world";

/// Schema name of the `/frames` JSON records.
pub const SCHEMA_FRAME_INFO: &str = "rodflow.FrameInfo";
/// Schema name of the `/fluid/slice_info` JSON records.
pub const SCHEMA_SLICE_INFO: &str = "rodflow.SliceInfo";
/// Schema name of the `/rods` JSON records.
pub const SCHEMA_RODS: &str = "rodflow.RodScalars";
/// Schema name of the `/events` JSON records.
pub const SCHEMA_EVENT: &str = "rodflow.Event";

/// Packed `FLOAT64` fields of every `/spheres` point, in this order. `x, y, z` are the centre
/// in display units (for the 3D panel); `pos_*` and all others are the exact SI values.
pub const SPHERE_FIELDS: [&str; 19] = [
    "x", "y", "z", "pos_x", "pos_y", "pos_z", "radius", "vx", "vy", "vz", "wx", "wy", "wz", "qx",
    "qy", "qz", "qw", "id", "rod",
];

/// Packed `FLOAT64` fields of every `/fluid/slice` cell, in this order (SI, NaN in solid).
pub const FLUID_FIELDS: [&str; 5] = ["speed", "pressure", "u_x", "u_y", "u_z"];

/// Largest integer an `f64` holds exactly together with all smaller ones (2^53).
pub const MAX_EXACT_F64_INT: u64 = 1 << 53;

/// Metadata keys the writer sets itself; `RunMetadata::extra` may not use them.
pub const RESERVED_KEYS: [&str; 9] = [
    "scenario_name",
    "scenario_file",
    "scenario_text",
    "code_version",
    "timestep_table",
    "length_scale",
    "time_scale",
    "format_version",
    "static_scene",
];

/// The `/frames` record: what a [`crate::SphereFrame`] holds besides its per-sphere arrays.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct FrameInfo {
    /// Sequence number of the frame in the file (0, 1, …), as of its `/spheres` message.
    pub index: u64,
    /// Simulated time (s).
    #[serde(deserialize_with = "f64_or_nan")]
    pub time: f64,
    /// DEM step count.
    pub step: u64,
    /// Number of spheres (points in the matching `/spheres` message).
    pub sphere_count: u64,
    /// Bonds as index pairs into the frame's arrays.
    pub bonds: Vec<[u32; 2]>,
}

/// The `/fluid/slice_info` record: the exact SI geometry of the matching `/fluid/slice` grid.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SliceInfo {
    /// Sequence number of the slice in the file (0, 1, …).
    pub index: u64,
    /// Simulated time (s).
    #[serde(deserialize_with = "f64_or_nan")]
    pub time: f64,
    /// Fluid step count.
    pub step: u64,
    /// Axis normal to the slice.
    pub normal_axis: usize,
    /// Centre of cell (0, 0) (m).
    #[serde(deserialize_with = "array_or_nan")]
    pub origin: [f64; 3],
    /// Cell size along the two in-plane axes (m).
    #[serde(deserialize_with = "array_or_nan")]
    pub cell_size: [f64; 2],
    /// Cells along the two in-plane axes.
    pub dims: [usize; 2],
}

/// A JSON number, or NaN for `null` (how `serde_json` writes a non-finite `f64`).
fn f64_or_nan<'de, D: Deserializer<'de>>(d: D) -> Result<f64, D::Error> {
    Ok(Option::<f64>::deserialize(d)?.unwrap_or(f64::NAN))
}

/// An array of JSON numbers, NaN for each `null`.
fn array_or_nan<'de, D: Deserializer<'de>, const N: usize>(d: D) -> Result<[f64; N], D::Error> {
    let v: Vec<Option<f64>> = Vec::deserialize(d)?;
    let n = v.len();
    let v: Vec<f64> = v.into_iter().map(|x| x.unwrap_or(f64::NAN)).collect();
    v.try_into()
        .map_err(|_| serde::de::Error::invalid_length(n, &"an array of the expected length"))
}

/// JSON Schema of [`FrameInfo`].
pub const JSON_SCHEMA_FRAME_INFO: &str = r#"{
  "$schema": "https://json-schema.org/draft/2020-12/schema",
  "title": "rodflow.FrameInfo",
  "description": "Time, step and bonds of the sphere frame in the /spheres message of the same sequence number",
  "type": "object",
  "properties": {
    "index": {"type": "integer", "minimum": 0, "description": "sequence number of the frame"},
    "time": {"type": "number", "description": "simulated time (s)"},
    "step": {"type": "integer", "minimum": 0, "description": "DEM step count"},
    "sphere_count": {"type": "integer", "minimum": 0},
    "bonds": {"type": "array", "items": {"type": "array", "items": {"type": "integer", "minimum": 0}, "minItems": 2, "maxItems": 2}, "description": "bonds as index pairs into the frame's spheres"}
  },
  "required": ["index", "time", "step", "sphere_count", "bonds"]
}"#;

/// JSON Schema of [`SliceInfo`].
pub const JSON_SCHEMA_SLICE_INFO: &str = r#"{
  "$schema": "https://json-schema.org/draft/2020-12/schema",
  "title": "rodflow.SliceInfo",
  "description": "Exact SI geometry of the /fluid/slice grid of the same sequence number",
  "type": "object",
  "properties": {
    "index": {"type": "integer", "minimum": 0},
    "time": {"type": "number", "description": "simulated time (s)"},
    "step": {"type": "integer", "minimum": 0, "description": "fluid step count"},
    "normal_axis": {"type": "integer", "minimum": 0, "maximum": 2, "description": "0 = x, 1 = y, 2 = z"},
    "origin": {"type": "array", "items": {"type": "number"}, "minItems": 3, "maxItems": 3, "description": "centre of cell (0, 0) (m)"},
    "cell_size": {"type": "array", "items": {"type": "number"}, "minItems": 2, "maxItems": 2, "description": "cell size along the in-plane axes (m)"},
    "dims": {"type": "array", "items": {"type": "integer", "minimum": 0}, "minItems": 2, "maxItems": 2}
  },
  "required": ["index", "time", "step", "normal_axis", "origin", "cell_size", "dims"]
}"#;

/// JSON Schema of [`crate::RodScalars`].
pub const JSON_SCHEMA_RODS: &str = r#"{
  "$schema": "https://json-schema.org/draft/2020-12/schema",
  "title": "rodflow.RodScalars",
  "description": "Per-rod shape and motion measures and run-level scalars at one instant (SI units)",
  "type": "object",
  "properties": {
    "time": {"type": "number", "description": "simulated time (s)"},
    "step": {"type": "integer", "minimum": 0, "description": "DEM step count"},
    "rods": {
      "type": "array",
      "items": {
        "type": "object",
        "properties": {
          "rod": {"type": "integer", "minimum": 0},
          "centre_of_mass": {"type": "array", "items": {"type": "number"}, "minItems": 3, "maxItems": 3, "description": "m"},
          "velocity": {"type": "array", "items": {"type": "number"}, "minItems": 3, "maxItems": 3, "description": "m/s"},
          "end_to_end_ratio": {"type": "number", "description": "end-to-end distance / contour length"},
          "max_curvature": {"type": "number", "description": "1/m"},
          "orientation": {"type": "number", "description": "angle of the end-to-end vector to x in the x-y plane (rad)"}
        },
        "required": ["rod", "centre_of_mass", "velocity", "end_to_end_ratio", "max_curvature", "orientation"]
      }
    },
    "run": {"type": "object", "additionalProperties": {"type": "number"}, "description": "run-level scalars by name"}
  },
  "required": ["time", "step", "rods", "run"]
}"#;

/// JSON Schema of [`crate::Event`].
pub const JSON_SCHEMA_EVENT: &str = r#"{
  "$schema": "https://json-schema.org/draft/2020-12/schema",
  "title": "rodflow.Event",
  "description": "Something that happened at one instant of the run",
  "type": "object",
  "properties": {
    "time": {"type": "number", "description": "simulated time (s)"},
    "step": {"type": "integer", "minimum": 0, "description": "DEM step count"},
    "kind": {"type": "string", "description": "started, checkpoint, completed, interrupted, unstable, ..."},
    "rod": {"type": ["integer", "null"], "minimum": 0, "description": "the rod concerned, if any"},
    "detail": {"type": "string"}
  },
  "required": ["time", "step", "kind", "rod", "detail"]
}"#;

/// `10^k` as the correctly rounded `f64` (exact for `0 ≤ k ≤ 22`).
pub fn pow10(k: i32) -> f64 {
    format!("1e{k}").parse().unwrap_or(1.0)
}

/// The display length scale: `10^k` with `k` a multiple of 3 (m, mm, µm, nm, …) such that the
/// largest extent × scale lies in [1, 1000); 1 if the extent is zero or not finite.
pub fn length_scale_for(extent: f64) -> f64 {
    if !(extent.is_finite() && extent > 0.0) {
        return 1.0;
    }
    let mut k: i32 = 0;
    while extent * pow10(k) >= 1000.0 && k > -300 {
        k -= 3;
    }
    while extent * pow10(k) < 1.0 && k < 300 {
        k += 3;
    }
    pow10(k)
}

/// The display time scale: the smallest `10^k ≥ 1` such that `end_time × scale ≥ 10` s of
/// playback; 1 if the end time is unknown, zero or not finite.
pub fn time_scale_for(end_time: Option<f64>) -> f64 {
    let Some(t) = end_time.filter(|t| t.is_finite() && *t > 0.0) else {
        return 1.0;
    };
    let mut k: i32 = 0;
    while t * pow10(k) < 10.0 && k < 300 {
        k += 1;
    }
    pow10(k)
}

/// The MCAP log time (ns) of simulated time `t` (s): `round(t × 1e9 × time_scale)`, clamped to
/// the `u64` range (NaN and negative times give 0).
pub fn log_time_ns(t: f64, time_scale: f64) -> u64 {
    let ns = (t * 1e9 * time_scale).round();
    if ns.is_nan() || ns <= 0.0 {
        0
    } else if ns >= u64::MAX as f64 {
        u64::MAX
    } else {
        ns as u64
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn length_scale_examples() {
        for (extent, want) in [
            (40e-6, 1e6),
            (1e-6, 1e6),
            (999e-6, 1e6),
            (1e-3, 1e3),
            (2.0, 1.0),
            (1500.0, 1e-3),
            (0.0, 1.0),
        ] {
            let got = length_scale_for(extent);
            println!("extent {extent}: reference {want}, measured {got}, tolerance 0");
            assert_eq!(got, want);
        }
    }

    #[test]
    fn time_scale_examples() {
        for (end, want) in [
            (Some(2e-3), 1e4),
            (Some(1e-3), 1e4),
            (Some(10.0), 1.0),
            (Some(0.5), 1e2),
            (None, 1.0),
        ] {
            let got = time_scale_for(end);
            println!("end {end:?}: reference {want}, measured {got}, tolerance 0");
            assert_eq!(got, want);
        }
        assert_eq!(log_time_ns(1e-3, 1e4), 10_000_000_000);
        assert_eq!(log_time_ns(f64::NAN, 1e4), 0);
    }
}
