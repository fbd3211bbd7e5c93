//! Typed errors of the DEM: every bad input names the field, the value and the reason; a run
//! that blows up names the step, the sphere and the dominant force channel.

use std::fmt;

use glam::DVec3;
use serde::Serialize;

use crate::spheres::SphereId;

/// Who a sphere belongs to (for error messages).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Owner {
    /// Sphere `index` (0-based, along the centreline) of rod `rod`.
    Rod {
        /// Rod index (order of the rod specs).
        rod: u32,
        /// Position along the rod.
        index: u32,
    },
    /// A free sphere (index into the free-sphere specs).
    Free {
        /// Free-sphere index.
        index: u32,
    },
}

impl fmt::Display for Owner {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Owner::Rod { rod, index } => write!(f, "rod {rod}, sphere {index} along it"),
            Owner::Free { index } => write!(f, "free sphere {index}"),
        }
    }
}

/// The force channel that dominates a sphere's load (instability diagnosis). Torques are
/// compared as force equivalents |M| / r_p.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ForceChannel {
    /// Bond normal force (elastic, eq 5 in total form, + normal damping, eq 7).
    BondNormal,
    /// Bond shear force (incremental, eq 6, + tangential damping, eq 8) and its lever-arm torque.
    BondShear,
    /// Bond bending moment (incremental) + its damping.
    BondBending,
    /// Bond torsion moment (incremental) + its damping.
    BondTorsion,
    /// Hertz contacts with spheres and walls (eq 9: F_n + F_t).
    Contact,
    /// The caller's external loads (the fluid's, eq 4).
    External,
    /// The body force (gravity, F_b of eq 9).
    Gravity,
}

impl fmt::Display for ForceChannel {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(match self {
            ForceChannel::BondNormal => "bond normal force",
            ForceChannel::BondShear => "bond shear force",
            ForceChannel::BondBending => "bond bending moment",
            ForceChannel::BondTorsion => "bond torsion moment",
            ForceChannel::Contact => "contact force",
            ForceChannel::External => "external load",
            ForceChannel::Gravity => "gravity",
        })
    }
}

// The time-step criterion lives here, below `timestep` (which re-exports it), because
// `DemError::TimeStepTooLarge` names it.
/// A stability criterion.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
pub enum Criterion {
    /// 15 % of the Rayleigh time, seed eq 11.
    Rayleigh,
    /// Damped bond, axial: √(m*/K_n)/(1 + 2.93β) (REFERENCES B6; Guo 2013).
    BondAxial,
    /// Damped bond, coupled shear–rotation–bending analogue of B6.
    BondShearBending,
    /// Damped bond, torsion analogue of B6.
    BondTorsion,
}

impl fmt::Display for Criterion {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(match self {
            Criterion::Rayleigh => "Rayleigh time (eq 11, 15 %)",
            Criterion::BondAxial => "bond axial sqrt(m*/K_n)/(1 + 2.93 beta) (Guo 2013)",
            Criterion::BondShearBending => "bond shear-bending analogue of Guo's criterion",
            Criterion::BondTorsion => "bond torsion analogue of Guo's criterion",
        })
    }
}

/// Formats a vector as `(x, y, z)` with full precision for error messages.
pub(crate) fn fmt_vec(v: DVec3) -> String {
    format!("({:e}, {:e}, {:e})", v.x, v.y, v.z)
}

/// Errors of the DEM.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum DemError {
    /// A field of [`crate::system::DemConfig`] is invalid.
    #[error("DEM config: field `{field}` = {value}: {reason}")]
    InvalidConfig {
        /// Field name, e.g. `dt` or `domain_max.x`.
        field: String,
        /// The value as given.
        value: String,
        /// Why it is rejected.
        reason: String,
    },
    /// A field of a [`crate::material::RodMaterial`] is invalid.
    #[error("material {index}: field `{field}` = {value}: {reason}")]
    InvalidMaterial {
        /// Index in the material table.
        index: usize,
        /// Field name, e.g. `poisson_ratio` or `contact.restitution`.
        field: String,
        /// The value as given.
        value: f64,
        /// Why it is rejected.
        reason: String,
    },
    /// A field of a [`crate::rod::RodSpec`] is invalid.
    #[error("rod {rod}: field `{field}` = {value}: {reason}")]
    InvalidRod {
        /// Rod index.
        rod: usize,
        /// Field name, e.g. `radius` or `centreline.spheres`.
        field: String,
        /// The value as given.
        value: String,
        /// Why it is rejected.
        reason: String,
    },
    /// A field of a [`crate::rod::FreeSphereSpec`] is invalid.
    #[error("free sphere {index}: field `{field}` = {value}: {reason}")]
    InvalidSphere {
        /// Free-sphere index.
        index: usize,
        /// Field name.
        field: String,
        /// The value as given.
        value: String,
        /// Why it is rejected.
        reason: String,
    },
    /// An argument of a run-time call is invalid (wrong length, non-finite, unknown id).
    #[error("input: `{field}` = {value}: {reason}")]
    InvalidInput {
        /// Argument name, e.g. `external_force[12]`.
        field: String,
        /// The value as given.
        value: String,
        /// Why it is rejected.
        reason: String,
    },
    /// Two spheres that are not bonded to each other overlap in the initial state.
    #[error(
        "spheres {a} ({owner_a}) and {b} ({owner_b}) overlap at start: centre distance {distance:e} m < sum of radii {contact:e} m"
    )]
    Overlap {
        /// First sphere id.
        a: SphereId,
        /// Its owner.
        owner_a: Owner,
        /// Second sphere id.
        b: SphereId,
        /// Its owner.
        owner_b: Owner,
        /// Centre distance (m).
        distance: f64,
        /// Sum of radii (m).
        contact: f64,
    },
    /// A sphere overlaps a wall (its centre is closer than its radius to the wall surface, or
    /// inside the solid) at start.
    #[error(
        "sphere {id} ({owner}) overlaps wall `{wall}` at start: centre {distance:e} m from its surface, radius {radius:e} m"
    )]
    WallOverlap {
        /// Sphere id.
        id: SphereId,
        /// Its owner.
        owner: Owner,
        /// Wall name.
        wall: String,
        /// Signed distance of the centre to the wall surface (m; < 0 inside the solid).
        distance: f64,
        /// Sphere radius (m).
        radius: f64,
    },
    /// A sphere does not lie entirely inside the domain box at start.
    #[error(
        "sphere {id} ({owner}) at position {} with radius {radius:e} m is not inside the domain [{}, {}]",
        fmt_vec(*position), fmt_vec(*min), fmt_vec(*max)
    )]
    OutsideDomain {
        /// Sphere id.
        id: SphereId,
        /// Its owner.
        owner: Owner,
        /// Centre (m).
        position: DVec3,
        /// Radius (m).
        radius: f64,
        /// Domain lower corner.
        min: DVec3,
        /// Domain upper corner.
        max: DVec3,
    },
    /// The time step exceeds a stability criterion (eq 11, REFERENCES B6) and the config does
    /// not override.
    #[error(
        "time step dt = {dt:e} s exceeds the stability limit {limit:e} s of criterion `{criterion}` (set `allow_unstable_dt` to override)"
    )]
    TimeStepTooLarge {
        /// Requested step (s).
        dt: f64,
        /// Limit of the most restrictive criterion (s).
        limit: f64,
        /// The limiting criterion.
        criterion: Criterion,
    },
    /// A sphere centre left the domain box during the run (no wall kept it in).
    #[error(
        "step {step}: sphere {sphere_id} ({owner}) left the domain box: centre {}, velocity {} m/s",
        fmt_vec(*position), fmt_vec(*velocity)
    )]
    LeftDomain {
        /// Step count at which the check failed (after the step).
        step: u64,
        /// Offending sphere.
        sphere_id: SphereId,
        /// Its owner.
        owner: Owner,
        /// Its centre (m).
        position: DVec3,
        /// Its velocity (m/s).
        velocity: DVec3,
    },
    /// The run blew up: a non-finite state or a speed above the configured bound.
    #[error(
        "unstable at step {step}: sphere {sphere_id} ({owner}) at {}: {criterion}; dominant force channel: {channel} ({magnitude:e} N)",
        fmt_vec(*position)
    )]
    Unstable {
        /// Step count at which the check failed (after the step).
        step: u64,
        /// Offending sphere.
        sphere_id: SphereId,
        /// Its owner.
        owner: Owner,
        /// Its position.
        position: DVec3,
        /// What failed, e.g. `non-finite velocity` or `speed 3.1e3 m/s above bound 5e2 m/s`.
        criterion: String,
        /// The force channel with the largest magnitude on that sphere in the last evaluation.
        channel: ForceChannel,
        /// That channel's magnitude (N; torques as |M|/r_p).
        magnitude: f64,
    },
}
