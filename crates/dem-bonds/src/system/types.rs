//! Plain data of the system: its configuration (and the checks of it), the energy report, the
//! step counters and the rods' id ranges. The bottom of `system`.

use glam::DVec3;
use serde::{Deserialize, Serialize};

use crate::contacts::ContactStats;
use crate::error::{DemError, fmt_vec};
use crate::material::validate_contact_material;
use crate::spheres::SphereId;

fn default_true() -> bool {
    true
}

/// Configuration of a DEM system.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct DemConfig {
    /// Lower corner of the domain box (m); every sphere must start entirely inside the box.
    pub domain_min: DVec3,
    /// Upper corner of the domain box (m).
    pub domain_max: DVec3,
    /// Body-force acceleration g (m/s²), F_b = m g in eq 9; zero to neglect it (as the seed).
    #[serde(default)]
    pub gravity: DVec3,
    /// Time step Δt (s).
    pub dt: f64,
    /// Accept a Δt above the stability limit ([`crate::timestep`]).
    #[serde(default)]
    pub allow_unstable_dt: bool,
    /// Verlet skin of the contact neighbour list (m), ≥ 0.
    pub skin: f64,
    /// Static walls.
    #[serde(default)]
    pub walls: geometry::Geometry,
    /// Contact material of the walls.
    pub wall_material: contact_hertz::Material,
    /// Compute contacts (false: bonds, loads and gravity only, e.g. an isolated rod; the
    /// Rayleigh criterion, a contact criterion, then does not limit the step).
    #[serde(default = "default_true")]
    pub contacts: bool,
    /// Speed bound of the stability check (m/s); default `0.5 r_min / Δt`.
    #[serde(default)]
    pub max_speed: Option<f64>,
    /// Sphere-pair tangential history when a contact opens: cleared (default, physical) or
    /// kept until the next neighbour-list rebuild as LIGGGHTS 3.8 does
    /// ([`crate::contacts::PairHistory`]).
    #[serde(default)]
    pub pair_history: crate::contacts::PairHistory,
}

/// Energies of the system (J). Contact elastic energy is not included.
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize)]
pub struct EnergyReport {
    /// Σ ½ m v².
    pub translational: f64,
    /// Σ ½ I ω².
    pub rotational: f64,
    /// Σ over intact bonds of the elastic energy ([`crate::bonds::BondParams::elastic_energy`]).
    pub bond_elastic: f64,
    /// Gravitational potential Σ −m g·x (zero at the origin).
    pub gravitational: f64,
    /// Velocity Verlet's leading-order energy offset `(Δt²/8) Σ (|F|²/m + |T|²/I)` over the
    /// free degrees of freedom: `total() − verlet_correction` (the "shadow" energy) is what the
    /// integrator conserves to O(Δt⁴) for conservative forces (exactly for linear springs),
    /// while the physical total oscillates by O((ω Δt)²).
    pub verlet_correction: f64,
}

impl EnergyReport {
    /// Kinetic energy (translational + rotational).
    pub fn kinetic(&self) -> f64 {
        self.translational + self.rotational
    }

    /// Sum of the physical terms (kinetic + bond elastic + gravitational).
    pub fn total(&self) -> f64 {
        self.translational + self.rotational + self.bond_elastic + self.gravitational
    }

    /// `total() − verlet_correction`: the energy velocity Verlet conserves (see the field).
    pub fn shadow_total(&self) -> f64 {
        self.total() - self.verlet_correction
    }
}

/// What one call of [`DemSystem::step`](super::DemSystem::step) /
/// [`DemSystem::advance`](super::DemSystem::advance) did.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct StepStats {
    /// Contact statistics of the last force evaluation (`None` with contacts off).
    pub contacts: Option<ContactStats>,
    /// Bonds broken during the call.
    pub bonds_broken: usize,
}

/// One rod of the system: its spheres have ids `first_id .. first_id + spheres`.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct RodInfo {
    /// Id of the first sphere (sphere 0 along the centreline).
    pub first_id: SphereId,
    /// Number of spheres N.
    pub spheres: usize,
    /// Material index.
    pub material: usize,
}

impl RodInfo {
    /// Id of sphere `k` along the rod.
    pub fn id(&self, k: usize) -> SphereId {
        self.first_id + k as SphereId
    }
}

/// Checks every field of a configuration (domain, gravity, Δt, skin, speed bound, wall
/// material and walls); an error names the field and value.
pub(super) fn validate_config(c: &DemConfig) -> Result<(), DemError> {
    let err = |field: &str, value: String, reason: &str| DemError::InvalidConfig {
        field: field.to_string(),
        value,
        reason: reason.to_string(),
    };
    for (axis, a, b) in [
        ("x", c.domain_min.x, c.domain_max.x),
        ("y", c.domain_min.y, c.domain_max.y),
        ("z", c.domain_min.z, c.domain_max.z),
    ] {
        if !a.is_finite() {
            return Err(err(
                &format!("domain_min.{axis}"),
                a.to_string(),
                "must be finite",
            ));
        }
        if !(b.is_finite() && b > a) {
            return Err(err(
                &format!("domain_max.{axis}"),
                b.to_string(),
                "must be finite and greater than domain_min",
            ));
        }
    }
    if !c.gravity.is_finite() {
        return Err(err("gravity", fmt_vec(c.gravity), "must be finite"));
    }
    if !(c.dt.is_finite() && c.dt > 0.0) {
        return Err(err("dt", c.dt.to_string(), "must be finite and > 0"));
    }
    if !(c.skin.is_finite() && c.skin >= 0.0) {
        return Err(err("skin", c.skin.to_string(), "must be finite and >= 0"));
    }
    if let Some(v) = c.max_speed {
        if !(v.is_finite() && v > 0.0) {
            return Err(err("max_speed", v.to_string(), "must be finite and > 0"));
        }
    }
    validate_contact_material(&c.wall_material)
        .map_err(|(f, v, r)| err(&format!("wall_material.{f}"), v.to_string(), r))?;
    c.walls
        .validate()
        .map_err(|e| err("walls", "(see message)".into(), &e.to_string()))?;
    Ok(())
}
