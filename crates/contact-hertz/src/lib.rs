//! Contact laws for rodflow's DEM (seed eq 9, DESIGN §3), following LIGGGHTS 3.8
//! `pair_style gran model hertz tangential history rolling_friction cdt`.
//!
//! TODO(helper): conventions section + crate-level doctest.

use glam::DVec3;
use serde::{Deserialize, Serialize};

/// Contact material of one body (a rod's spheres, or a wall).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Material {
    /// Young's modulus E (Pa), > 0.
    pub youngs_modulus: f64,
    /// Poisson ratio ν, in (−1, 0.5).
    pub poisson_ratio: f64,
    /// Coefficient of restitution e, in (0, 1].
    pub restitution: f64,
    /// Coulomb friction coefficient μ, ≥ 0.
    pub friction: f64,
    /// Rolling friction coefficient μ_r (CDT), ≥ 0.
    pub rolling_friction: f64,
}

/// Errors in contact input; each names the field and the value.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum ContactError {
    /// A material field is out of range.
    #[error("contact material: field `{field}` = {value}: {reason}")]
    InvalidMaterial {
        /// Field name.
        field: &'static str,
        /// Offending value.
        value: f64,
        /// Why it is rejected.
        reason: &'static str,
    },
}

impl Material {
    /// Validates ranges: E > 0, ν ∈ (−1, 0.5), e ∈ (0, 1], μ ≥ 0, μ_r ≥ 0, all finite.
    pub fn validate(&self) -> Result<(), ContactError> {
        todo!()
    }
}

/// Effective (pair) coefficients of a contact between two materials (REFERENCES §A).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PairCoefficients {
    /// Effective Young's modulus E*, `1/E* = (1−ν_i²)/E_i + (1−ν_j²)/E_j`.
    pub e_star: f64,
    /// Effective shear modulus G*, `1/G* = 2(2−ν_i)(1+ν_i)/E_i + 2(2−ν_j)(1+ν_j)/E_j`.
    pub g_star: f64,
    /// Damping ratio β = ln e / √(ln² e + π²) (≤ 0) from the pair restitution.
    pub beta: f64,
    /// Pair friction coefficient μ.
    pub friction: f64,
    /// Pair rolling friction coefficient μ_r.
    pub rolling_friction: f64,
}

impl PairCoefficients {
    /// Pair coefficients of materials `a` and `b` (mixing rule for e, μ, μ_r documented in the
    /// crate docs).
    pub fn new(a: &Material, b: &Material) -> Self {
        let _ = (a, b);
        todo!()
    }
}

/// Kinematic state of one contact, everything the force law needs.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ContactKinematics {
    /// Unit normal pointing from body j to body i (for a wall: from the wall to the sphere).
    pub normal: DVec3,
    /// Overlap δ > 0.
    pub overlap: f64,
    /// Effective radius R* (for a wall: R_i).
    pub r_eff: f64,
    /// Effective mass m* (for a wall: m_i).
    pub m_eff: f64,
    /// Centre velocity difference v_i − v_j (for a wall: v_i − v_wall).
    pub v_rel: DVec3,
    /// Angular velocity of body i.
    pub omega_i: DVec3,
    /// Angular velocity of body j (zero for a static wall).
    pub omega_j: DVec3,
    /// Lever arm from centre i to the contact point (LIGGGHTS 3.8: documented in the crate docs).
    pub lever_i: f64,
    /// Lever arm from centre j to the contact point (0 for a wall).
    pub lever_j: f64,
}

/// Tangential history of one contact: the stored shear displacement (m), rotated into the
/// current tangent plane every step.
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize, Deserialize)]
pub struct TangentialHistory {
    /// Accumulated tangential spring displacement.
    pub shear: DVec3,
}

/// Force and torques produced by one contact.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct ContactForce {
    /// Total force on body i (the force on j is its negative).
    pub force_i: DVec3,
    /// Torque on body i (tangential lever-arm torque + rolling friction).
    pub torque_i: DVec3,
    /// Torque on body j.
    pub torque_j: DVec3,
    /// Signed normal force magnitude (elastic + damping), positive repulsive.
    pub normal_force: f64,
    /// Elastic part of the normal force k_n δ.
    pub normal_elastic: f64,
    /// True when the tangential force is at the Coulomb cap (sliding).
    pub sliding: bool,
}

/// Hertz–Mindlin contact force with CDT rolling friction (LIGGGHTS 3.8 forms; DESIGN §3).
/// Updates `history` by one step of length `dt`.
pub fn contact_force(
    coef: &PairCoefficients,
    kin: &ContactKinematics,
    history: &mut TangentialHistory,
    dt: f64,
) -> ContactForce {
    let _ = (coef, kin, history, dt);
    todo!()
}

/// Hertz contact duration for a normal impact at speed `v` (REFERENCES §A1):
/// `t_c = 2.868 (m*² / (R* E*² v))^(1/5)`.
pub fn hertz_contact_time(e_star: f64, r_eff: f64, m_eff: f64, v: f64) -> f64 {
    2.868 * (m_eff * m_eff / (r_eff * e_star * e_star * v)).powf(0.2)
}
