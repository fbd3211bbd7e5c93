//! Structure-of-arrays sphere storage with stable ids (DESIGN §2).

use glam::{DQuat, DVec3};

/// Stable sphere identifier: never reused, independent of storage order.
pub type SphereId = u64;

/// Which degrees of freedom of a sphere are held fixed (clamps for cantilever tests, fixed
/// anchors).
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct Fixity {
    /// Translation held (velocity kept at its current value, normally zero).
    pub translation: bool,
    /// Rotation held.
    pub rotation: bool,
}

/// All spheres of a DEM system, one `Vec` per field, index `k` is one sphere.
#[derive(Debug, Clone, Default)]
pub struct Spheres {
    /// Stable id of each sphere.
    pub id: Vec<SphereId>,
    /// Rod index of each sphere (`u32::MAX` for a free sphere).
    pub rod: Vec<u32>,
    /// Material index of each sphere (into the system's material table).
    pub material: Vec<u32>,
    /// Radius r_p (m).
    pub radius: Vec<f64>,
    /// Mass m_p (kg).
    pub mass: Vec<f64>,
    /// Moment of inertia (2/5) m r² (kg m²).
    pub inertia: Vec<f64>,
    /// Centre position (m).
    pub position: Vec<DVec3>,
    /// Velocity (m/s).
    pub velocity: Vec<DVec3>,
    /// Angular velocity (rad/s).
    pub omega: Vec<DVec3>,
    /// Orientation (body to world), integrated from ω; kept for output.
    pub orientation: Vec<DQuat>,
    /// Total force of the last force evaluation (N).
    pub force: Vec<DVec3>,
    /// Total torque of the last force evaluation (N m).
    pub torque: Vec<DVec3>,
    /// External force set by the caller (the fluid's, eq 4), added every step (N).
    pub external_force: Vec<DVec3>,
    /// External torque set by the caller (N m).
    pub external_torque: Vec<DVec3>,
    /// Held degrees of freedom.
    pub fixity: Vec<Fixity>,
}

impl Spheres {
    /// Number of spheres.
    pub fn len(&self) -> usize {
        self.id.len()
    }

    /// True when there are no spheres.
    pub fn is_empty(&self) -> bool {
        self.id.is_empty()
    }
}
