//! The data a run records, independent of any file format: what the runner hands the writer
//! and what the reader gives back. SI units (m, s, kg, Pa), `f64` throughout.

use std::collections::BTreeMap;

use geometry::Wall;
use glam::{DQuat, DVec3};
use serde::{Deserialize, Serialize};

/// What identifies a run: written once, as the file's metadata record.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
pub struct RunMetadata {
    /// Scenario name (`Scenario.name`).
    pub scenario_name: String,
    /// The scenario file as given (path or `<built-in default>`).
    pub scenario_file: String,
    /// The scenario file's full text (RON).
    pub scenario_text: String,
    /// Code version: crate version and, where known, the git commit.
    pub code_version: String,
    /// The start-up time-step table as printed (eqs 10–14, the limiting criterion).
    pub timestep_table: String,
    /// Further key–value facts (threads, cells, DEM step, …).
    pub extra: BTreeMap<String, String>,
}

/// What does not move: the simulation box and the static walls (written once, at the start).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct StaticScene {
    /// Lower corner of the simulation box (m).
    pub domain_min: DVec3,
    /// Upper corner of the simulation box (m).
    pub domain_max: DVec3,
    /// The static walls (planes, boxes, cylinders, extruded polygons), as in the scenario.
    pub walls: Vec<Wall>,
}

/// Every sphere at one instant, in the DEM's storage order.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
pub struct SphereFrame {
    /// Simulated time (s).
    pub time: f64,
    /// DEM step count at this instant.
    pub step: u64,
    /// Sphere ids (stable through the run).
    pub id: Vec<u64>,
    /// Rod index of each sphere.
    pub rod: Vec<u32>,
    /// Radius (m).
    pub radius: Vec<f64>,
    /// Centre position (m).
    pub position: Vec<DVec3>,
    /// Translational velocity (m/s).
    pub velocity: Vec<DVec3>,
    /// Angular velocity (rad/s).
    pub omega: Vec<DVec3>,
    /// Orientation (unit quaternion).
    pub orientation: Vec<DQuat>,
    /// Bonds as pairs of indices into this frame's arrays.
    pub bonds: Vec<[u32; 2]>,
}

impl SphereFrame {
    /// Number of spheres.
    pub fn len(&self) -> usize {
        self.id.len()
    }

    /// True if there are no spheres.
    pub fn is_empty(&self) -> bool {
        self.id.is_empty()
    }
}

/// A plane slice of the fluid at one instant, on the solver's cell centres: a regular
/// `dims[0] × dims[1]` image, row-major (index `i + dims[0] * j`), spanning the two axes other
/// than `normal_axis` in increasing order (normal z: columns along x, rows along y).
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
pub struct FluidSlice {
    /// Simulated time (s).
    pub time: f64,
    /// Fluid step count at this instant.
    pub step: u64,
    /// Axis normal to the slice: 0 = x, 1 = y, 2 = z.
    pub normal_axis: usize,
    /// Centre of cell (0, 0) of the slice (m); its `normal_axis` component is the slice's
    /// position.
    pub origin: DVec3,
    /// Cell size along the two in-plane axes (m).
    pub cell_size: [f64; 2],
    /// Cells along the two in-plane axes.
    pub dims: [usize; 2],
    /// Fluid velocity at the cell centres (m/s); NaN in solid cells (walls, and the cells an
    /// immersed sphere covers where the solver takes them out of the flow).
    pub velocity: Vec<DVec3>,
    /// Fluid speed |u| (m/s); NaN in solid cells.
    pub speed: Vec<f64>,
    /// Pressure (Pa); NaN in solid cells.
    pub pressure: Vec<f64>,
}

/// Shape and motion measures of one rod at one instant.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
pub struct RodRecord {
    /// Rod index.
    pub rod: u32,
    /// Centre of mass (m).
    pub centre_of_mass: [f64; 3],
    /// Centre-of-mass velocity (m/s).
    pub velocity: [f64; 3],
    /// End-to-end distance / contour length (1 = straight).
    pub end_to_end_ratio: f64,
    /// Largest discrete curvature over the interior spheres (1/m).
    pub max_curvature: f64,
    /// Angle of the end-to-end vector to the x axis in the x–y plane (rad).
    pub orientation: f64,
}

/// Per-rod scalars at one instant (a plain JSON channel).
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
pub struct RodScalars {
    /// Simulated time (s).
    pub time: f64,
    /// DEM step count.
    pub step: u64,
    /// One record per rod.
    pub rods: Vec<RodRecord>,
    /// Run-level scalars at this instant (kinetic energy, pressure drop, …), by name.
    pub run: BTreeMap<String, f64>,
}

/// Something that happened at one instant (a plain JSON channel): a run started, a checkpoint
/// was written, the run stopped (with its status and diagnosis), a rod entered or left a region.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
pub struct Event {
    /// Simulated time (s).
    pub time: f64,
    /// DEM step count.
    pub step: u64,
    /// What happened, one lower-case word or hyphenated phrase (`started`, `checkpoint`,
    /// `completed`, `interrupted`, `unstable`, …).
    pub kind: String,
    /// The rod concerned, if any.
    pub rod: Option<u32>,
    /// Free text (a diagnosis, a checkpoint path).
    pub detail: String,
}
