//! Contact laws for rodflow's DEM (seed eq 9, DESIGN §3), following LIGGGHTS 3.8
//! `pair_style gran model hertz tangential history rolling_friction cdt` (and the same laws for
//! `fix wall/gran`), so that trajectories can be compared with LIGGGHTS directly
//! (REFERENCES §E, `anchors/liggghts/settle.in`).
//!
//! Pure functions over pair state and a small history type: no rods, fluids or files. The hot
//! entry point is [`contact_force`] (allocation-free, `#[inline]`); kinematics come from
//! [`ContactKinematics::sphere_sphere`] or [`ContactKinematics::sphere_wall`] (the latter from a
//! [`geometry::SurfaceContact`]).
//!
//! # Model (LIGGGHTS 3.8, verified against the LIGGGHTS-PUBLIC source and the 3.8.0 binary)
//!
//! File names refer to repository CFDEMproject/LIGGGHTS-PUBLIC (revision 84ba3d7, the 3.8
//! series). Every convention below was also checked against the installed LIGGGHTS 3.8.0
//! executable: three LIGGGHTS runs (an oblique sphere–wall impact with spin, an oblique
//! collision of two unlike spheres with spin, a sphere rolling and slipping on a floor under
//! gravity, all with CDT) are reproduced with this crate's laws to round-off (max |Δω| ≈ 5e-14
//! rad/s over 4000 steps; validation row E1, from the workspace's validation crate).
//!
//! With overlap δ, `s = √(R* δ)` (the one square root of the normal law):
//!
//! * unit normal (`src/pair_gran_base.h`): `n̂ = d · (1/|d|)` with `d = x_i − x_j`, one
//!   division and three products (LIGGGHTS' `rinv = 1.0/r; enx = delx*rinv`).
//! * normal (`src/normal_model_hertz.h`): `k_n = 4/3 E* s`, `S_n = 2 E* s`,
//!   `γ_n = −2 √(5/6) β √(S_n m*)`, `F_n = k_n δ − γ_n v_n` with `v_n = (v_i − v_j)·n̂`
//!   (negative when approaching), so damping is repulsive on approach. No clamp of tensile
//!   `F_n` (LIGGGHTS' `limitForce` is off by default): at the end of a damped contact `F_n` may
//!   be slightly attractive.
//! * effective properties (`src/global_properties.cpp`, `createYeff`, `createGeff`,
//!   `createBetaEff`): `1/E* = (1−ν_i²)/E_i + (1−ν_j²)/E_j`,
//!   `1/G* = 2(2−ν_i)(1+ν_i)/E_i + 2(2−ν_j)(1+ν_j)/E_j`, `β = ln e / √(ln² e + π²)`
//!   (REFERENCES §A). `R* = R_i R_j/(R_i+R_j)`, `m* = m_i m_j/(m_i+m_j)`
//!   (`src/pair_gran_base.h`); for a wall `R* = R_i`, `m* = m_i` (`src/fix_wall_gran_base.h`).
//! * tangential (`src/tangential_model_history.h`): `k_t = S_t = 8 G* s`,
//!   `γ_t = −2 √(5/6) β √(S_t m*)` (`tangential_damping on`, the default), evaluated here as
//!   `γ_t = γ_n · √(S_t/S_n)` with `√(S_t/S_n) = √(4 G*/E*)` precomputed per pair
//!   ([`PairCoefficients::tangential_damping_factor`]): one square root less per contact; it
//!   differs from LIGGGHTS' `sqrt(St*meff)` form only by rounding (a few ulp). Each step the shear
//!   displacement is incremented by `v_t,rel Δt` and then **projected** onto the current tangent
//!   plane (`shear −= (shear·n̂) n̂`) **without rescaling** to its previous length. The spring
//!   force is `−k_t shear` with the *current* `k_t`. Coulomb test on the **spring force only**:
//!   if `k_t |shear| > μ |F_n|` (total normal force, elastic + damping, absolute value) the spring
//!   force is scaled to `μ |F_n|`, the stored shear is reset to `−F_t/k_t`, and **no tangential
//!   damping** is added (sliding); otherwise `F_t = −k_t shear − γ_t v_t,rel` (the damped force
//!   may then exceed `μ|F_n|`).
//! * relative tangential velocity at the contact (`src/surface_model_default.h`):
//!   `v_t,rel = v_t − (c_i ω_i + c_j ω_j) × n̂` with `v_t = v_rel − (v_rel·n̂) n̂`.
//! * lever arms of the tangential force (`src/surface_model_default.h`): sphere–sphere
//!   `c_i = R_i − δ/2`, `c_j = R_j − δ/2`; sphere–wall `c_i = R_i − δ/2` (δ the full wall
//!   overlap), `c_j = 0`. Torques: `τ_i = −c_i (n̂ × F_t)`, `τ_j = −c_j (n̂ × F_t)` (the force
//!   on j is `−F_t`). With these levers the contact conserves angular momentum exactly because
//!   `c_i + c_j = |x_i − x_j|`.
//! * rolling friction CDT (`src/rolling_model_cdt.h`): uses the **elastic** normal force
//!   `k_n δ` (not the total) and the lever **R*** (not `R − δ/2`): sphere–sphere
//!   `M = μ_r k_n δ R* ω̂_rel` with `ω_rel = ω_i − ω_j`; sphere–wall `M = μ_r k_n δ R_i ω̂_i`.
//!   (An older LIGGGHTS-PUBLIC revision, 25fc396, used `R_i − δ/2` for walls; the 3.8.0 binary
//!   uses `R_i`, as implemented here.) The normal (torsion) component of `M` is removed
//!   **without rescaling** (`torsion_torque off`, the default); `τ_i −= M`, `τ_j += M`. No
//!   torque when `|ω_rel| = 0` (the CDT torque is discontinuous there, as in LIGGGHTS: a sphere
//!   brought to rest by CDT chatters at the step scale).
//! * a contact is a wall contact when `lever_j == 0` (the convention of
//!   [`ContactKinematics::sphere_wall`]); for a static wall `ω_j = 0`, so `ω_rel = ω_i`.
//!
//! Sign conventions: `n̂` points from body j to body i (from the wall to the sphere);
//! `v_rel = v_i − v_j`; [`ContactForce::force_i`] acts on i and `−force_i` on j;
//! [`TangentialHistory::shear`] is oriented with `v_rel` (swap i and j ⇒ negate it).
//! History lifetime is the caller's. Zeroing it when a contact opens (drop or zero the history
//! when [`ContactKinematics`] construction returns `None`) is the physical choice, and what
//! LIGGGHTS 3.8.0 does for sphere–wall contacts; for sphere pairs LIGGGHTS keeps the last
//! shear while the pair stays in its neighbour list and resumes it on re-contact, and a list
//! rebuild keeps only the pairs that touched at the last evaluation (measured against the
//! LIGGGHTS 3.8.0 binary in dem-bonds' `tests/liggghts_recontact.rs`; dem-bonds offers both as
//! `PairHistory`). LIGGGHTS does not update the history during the set-up force evaluation
//! before the first step: pass `dt = 0` there to reproduce it.
//!
//! # Mixing rule for unlike materials
//!
//! LIGGGHTS takes e, μ and μ_r as per-type-pair matrices (`peratomtypepair`) and E, ν per type.
//! [`PairCoefficients::new`] derives E*, G* from the two materials as above and takes the
//! **arithmetic mean** of e, μ and μ_r (identical to either value for like materials; for a
//! sphere and a wall made of "wall material" it is the mean of the two). To give explicit pair
//! values as a LIGGGHTS user would, use [`PairCoefficients::with`] (E, ν per material, e, μ, μ_r
//! for the pair) or [`PairCoefficients::from_effective`].
//!
//! # Example
//!
//! ```
//! use contact_hertz::{ContactKinematics, Material, PairCoefficients, TangentialHistory, contact_force};
//! use glam::DVec3;
//!
//! let glass = Material {
//!     youngs_modulus: 5.0e6,
//!     poisson_ratio: 0.45,
//!     restitution: 0.3,
//!     friction: 0.5,
//!     rolling_friction: 0.1,
//! };
//! glass.validate().unwrap();
//! let coef = PairCoefficients::new(&glass, &glass);
//! let (r, m) = (1.5e-3, 3.5e-5);
//! // Two spheres overlapping by 1 µm, approaching at 0.1 m/s.
//! let kin = ContactKinematics::sphere_sphere(
//!     DVec3::ZERO, DVec3::new(0.0, 0.0, 2.0 * r - 1e-6), r, r, m, m,
//!     DVec3::new(0.0, 0.0, 0.05), DVec3::new(0.0, 0.0, -0.05), DVec3::ZERO, DVec3::ZERO,
//! ).unwrap();
//! let mut hist = TangentialHistory::default();
//! let f = contact_force(&coef, &kin, &mut hist, 1e-5);
//! // Sphere i sits below j: pushed down (−z), with elastic part k_n δ = 4/3 E* √(R* δ) δ.
//! let kn_delta = 4.0 / 3.0 * coef.e_star * (0.5 * r * 1e-6f64).sqrt() * 1e-6;
//! assert!((f.normal_elastic - kn_delta).abs() < 1e-12 * kn_delta);
//! assert!(f.force_i.z < -kn_delta); // damping adds to the repulsion on approach
//! assert!(!f.sliding);
//! ```

use glam::DVec3;
use serde::{Deserialize, Serialize};

/// `√(5/6)`, the factor of LIGGGHTS' Hertz damping coefficient.
const SQRT_FIVE_SIXTHS: f64 = 0.912_870_929_175_276_9;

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

fn bad(field: &'static str, value: f64, reason: &'static str) -> ContactError {
    ContactError::InvalidMaterial {
        field,
        value,
        reason,
    }
}

fn check_restitution(field: &'static str, e: f64) -> Result<(), ContactError> {
    if e.is_finite() && e > 0.0 && e <= 1.0 {
        Ok(())
    } else {
        Err(bad(field, e, "must be finite and in (0, 1]"))
    }
}

fn check_nonneg(field: &'static str, x: f64) -> Result<(), ContactError> {
    if x.is_finite() && x >= 0.0 {
        Ok(())
    } else {
        Err(bad(field, x, "must be finite and >= 0"))
    }
}

fn check_pos(field: &'static str, x: f64) -> Result<(), ContactError> {
    if x.is_finite() && x > 0.0 {
        Ok(())
    } else {
        Err(bad(field, x, "must be finite and > 0"))
    }
}

impl Material {
    /// Validates ranges: E > 0, ν ∈ (−1, 0.5), e ∈ (0, 1], μ ≥ 0, μ_r ≥ 0, all finite.
    pub fn validate(&self) -> Result<(), ContactError> {
        check_pos("youngs_modulus", self.youngs_modulus)?;
        let nu = self.poisson_ratio;
        if !(nu.is_finite() && nu > -1.0 && nu < 0.5) {
            return Err(bad("poisson_ratio", nu, "must be finite and in (-1, 0.5)"));
        }
        check_restitution("restitution", self.restitution)?;
        check_nonneg("friction", self.friction)?;
        check_nonneg("rolling_friction", self.rolling_friction)?;
        Ok(())
    }

    /// Shear modulus `G = E / (2 (1 + ν))` (Pa), as in seed eq 11 and LIGGGHTS
    /// `fix check/timestep/gran`.
    pub fn shear_modulus(&self) -> f64 {
        self.youngs_modulus / (2.0 * (1.0 + self.poisson_ratio))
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
    /// `√(S_t/S_n) = √(4 G*/E*)`, derived from `e_star` and `g_star` by every constructor (so
    /// build a changed pair with [`PairCoefficients::from_effective`], not by editing the
    /// moduli); see [`PairCoefficients::tangential_damping_factor`].
    tangential_damping_factor: f64,
}

/// `√(S_t/S_n) = √(8 G* s / (2 E* s)) = √(4 G*/E*)`: the ratio γ_t/γ_n of the Hertz–Mindlin
/// damping coefficients (crate docs, tangential law).
fn damping_factor(e_star: f64, g_star: f64) -> f64 {
    (4.0 * g_star / e_star).sqrt()
}

/// Effective Young's modulus E* of two materials (LIGGGHTS `createYeff`).
pub fn effective_youngs_modulus(a: &Material, b: &Material) -> f64 {
    1.0 / ((1.0 - a.poisson_ratio * a.poisson_ratio) / a.youngs_modulus
        + (1.0 - b.poisson_ratio * b.poisson_ratio) / b.youngs_modulus)
}

/// Effective shear modulus G* of two materials (LIGGGHTS `createGeff`).
pub fn effective_shear_modulus(a: &Material, b: &Material) -> f64 {
    1.0 / (2.0 * (2.0 - a.poisson_ratio) * (1.0 + a.poisson_ratio) / a.youngs_modulus
        + 2.0 * (2.0 - b.poisson_ratio) * (1.0 + b.poisson_ratio) / b.youngs_modulus)
}

/// Damping ratio β = ln e / √(ln² e + π²) (LIGGGHTS `createBetaEff`); 0 for e = 1.
pub fn beta_from_restitution(e: f64) -> f64 {
    let l = e.ln();
    l / (l * l + std::f64::consts::PI * std::f64::consts::PI).sqrt()
}

/// Inverse of [`beta_from_restitution`]: `e = exp(π β / √(1 − β²))`.
pub fn restitution_from_beta(beta: f64) -> f64 {
    (std::f64::consts::PI * beta / (1.0 - beta * beta).sqrt()).exp()
}

impl PairCoefficients {
    /// Pair coefficients of materials `a` and `b`: E*, G* from both (REFERENCES §A), e, μ, μ_r
    /// the arithmetic means (the crate's documented mixing rule). Inputs are assumed valid
    /// ([`Material::validate`]); use [`PairCoefficients::try_new`] to check them.
    pub fn new(a: &Material, b: &Material) -> Self {
        let (e_star, g_star) = (
            effective_youngs_modulus(a, b),
            effective_shear_modulus(a, b),
        );
        Self {
            e_star,
            g_star,
            tangential_damping_factor: damping_factor(e_star, g_star),
            beta: beta_from_restitution(0.5 * (a.restitution + b.restitution)),
            friction: 0.5 * (a.friction + b.friction),
            rolling_friction: 0.5 * (a.rolling_friction + b.rolling_friction),
        }
    }

    /// [`PairCoefficients::new`] after validating both materials.
    pub fn try_new(a: &Material, b: &Material) -> Result<Self, ContactError> {
        a.validate()?;
        b.validate()?;
        Ok(Self::new(a, b))
    }

    /// LIGGGHTS-style explicit pair values: E, ν from the two materials (their e, μ, μ_r are
    /// ignored), and the pair's own restitution, friction and rolling friction (the
    /// `peratomtypepair` entries of a LIGGGHTS deck).
    pub fn with(
        a: &Material,
        b: &Material,
        restitution: f64,
        friction: f64,
        rolling_friction: f64,
    ) -> Result<Self, ContactError> {
        a.validate()?;
        b.validate()?;
        Self::from_effective(
            effective_youngs_modulus(a, b),
            effective_shear_modulus(a, b),
            restitution,
            friction,
            rolling_friction,
        )
    }

    /// Pair coefficients from effective moduli and pair values directly (field names in errors:
    /// `e_star`, `g_star`, `pair.restitution`, `pair.friction`, `pair.rolling_friction`).
    pub fn from_effective(
        e_star: f64,
        g_star: f64,
        restitution: f64,
        friction: f64,
        rolling_friction: f64,
    ) -> Result<Self, ContactError> {
        check_pos("e_star", e_star)?;
        check_pos("g_star", g_star)?;
        check_restitution("pair.restitution", restitution)?;
        check_nonneg("pair.friction", friction)?;
        check_nonneg("pair.rolling_friction", rolling_friction)?;
        Ok(Self {
            e_star,
            g_star,
            tangential_damping_factor: damping_factor(e_star, g_star),
            beta: beta_from_restitution(restitution),
            friction,
            rolling_friction,
        })
    }

    /// The same pair with another restitution coefficient.
    pub fn with_restitution(self, restitution: f64) -> Result<Self, ContactError> {
        check_restitution("pair.restitution", restitution)?;
        Ok(Self {
            beta: beta_from_restitution(restitution),
            ..self
        })
    }

    /// The same pair with another friction coefficient.
    pub fn with_friction(self, friction: f64) -> Result<Self, ContactError> {
        check_nonneg("pair.friction", friction)?;
        Ok(Self { friction, ..self })
    }

    /// The same pair with another rolling friction coefficient.
    pub fn with_rolling_friction(self, rolling_friction: f64) -> Result<Self, ContactError> {
        check_nonneg("pair.rolling_friction", rolling_friction)?;
        Ok(Self {
            rolling_friction,
            ..self
        })
    }

    /// `√(S_t/S_n) = √(4 G*/E*)`, the factor with which [`contact_force`] forms the tangential
    /// damping coefficient from the normal one, `γ_t = γ_n · √(S_t/S_n)` (crate docs).
    #[inline]
    pub fn tangential_damping_factor(&self) -> f64 {
        self.tangential_damping_factor
    }

    /// The pair restitution coefficient e recovered from β.
    pub fn restitution(&self) -> f64 {
        restitution_from_beta(self.beta)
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
    /// Lever arm from centre i to the contact point for the tangential force: `R_i − δ/2`
    /// (LIGGGHTS 3.8 `surface_model_default.h`, for sphere–sphere and sphere–wall alike). The
    /// CDT rolling torque uses `r_eff` instead.
    pub lever_i: f64,
    /// Lever arm from centre j to the contact point: `R_j − δ/2`; 0 marks a wall contact.
    pub lever_j: f64,
}

impl ContactKinematics {
    /// Sphere–sphere contact (LIGGGHTS lever arms `R − δ/2`); `None` when the spheres do not
    /// overlap (δ ≤ 0) or their centres coincide (no defined normal).
    #[inline]
    #[allow(clippy::too_many_arguments)]
    pub fn sphere_sphere(
        x_i: DVec3,
        x_j: DVec3,
        r_i: f64,
        r_j: f64,
        m_i: f64,
        m_j: f64,
        v_i: DVec3,
        v_j: DVec3,
        w_i: DVec3,
        w_j: DVec3,
    ) -> Option<ContactKinematics> {
        let d = x_i - x_j;
        let rsum = r_i + r_j;
        let dist2 = d.length_squared();
        if !(dist2 < rsum * rsum && dist2 > 0.0) {
            return None;
        }
        let dist = dist2.sqrt();
        let overlap = rsum - dist;
        // One division, then three products, as LIGGGHTS (`pair_gran_base.h`:
        // `rinv = 1.0/r; enx = delx*rinv`).
        let rinv = 1.0 / dist;
        Some(ContactKinematics {
            normal: d * rinv,
            overlap,
            r_eff: r_i * r_j / rsum,
            m_eff: m_i * m_j / (m_i + m_j),
            v_rel: v_i - v_j,
            omega_i: w_i,
            omega_j: w_j,
            lever_i: r_i - 0.5 * overlap,
            lever_j: r_j - 0.5 * overlap,
        })
    }

    /// Sphere against a static wall feature (`R* = R_i`, `m* = m_i`, lever `R_i − δ/2`,
    /// `lever_j = 0`; LIGGGHTS `fix_wall_gran_base.h` / `surface_model_default.h`); `None` when
    /// the sphere does not overlap it.
    #[inline]
    pub fn sphere_wall(
        contact: &geometry::SurfaceContact,
        r_i: f64,
        m_i: f64,
        v_i: DVec3,
        w_i: DVec3,
    ) -> Option<ContactKinematics> {
        Self::sphere_moving_wall(contact, r_i, m_i, v_i, w_i, DVec3::ZERO)
    }

    /// Sphere against a translating wall feature with velocity `v_wall` (no wall spin).
    #[inline]
    pub fn sphere_moving_wall(
        contact: &geometry::SurfaceContact,
        r_i: f64,
        m_i: f64,
        v_i: DVec3,
        w_i: DVec3,
        v_wall: DVec3,
    ) -> Option<ContactKinematics> {
        let overlap = r_i - contact.distance;
        if overlap.is_nan() || overlap <= 0.0 {
            return None;
        }
        Some(ContactKinematics {
            normal: contact.normal,
            overlap,
            r_eff: r_i,
            m_eff: m_i,
            v_rel: v_i - v_wall,
            omega_i: w_i,
            omega_j: DVec3::ZERO,
            lever_i: r_i - 0.5 * overlap,
            lever_j: 0.0,
        })
    }

    /// True for a wall contact (`lever_j == 0`).
    #[inline]
    pub fn is_wall(&self) -> bool {
        self.lever_j == 0.0
    }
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

impl ContactForce {
    /// Total force on body j (`−force_i`).
    #[inline]
    pub fn force_j(&self) -> DVec3 {
        -self.force_i
    }
}

/// Hertz–Mindlin contact force with CDT rolling friction (LIGGGHTS 3.8 forms; DESIGN §3; every
/// convention in the crate docs). Updates `history` by one step of length `dt`. Zero force and a
/// cleared history when `kin.overlap ≤ 0`. Allocation-free.
#[inline]
pub fn contact_force(
    coef: &PairCoefficients,
    kin: &ContactKinematics,
    history: &mut TangentialHistory,
    dt: f64,
) -> ContactForce {
    let delta = kin.overlap;
    if delta.is_nan() || delta <= 0.0 {
        history.shear = DVec3::ZERO;
        return ContactForce::default();
    }
    let n = kin.normal;
    let m = kin.m_eff;

    // Normal: Hertz spring + viscoelastic damping (normal_model_hertz.h).
    let sqrtval = (kin.r_eff * delta).sqrt();
    let sn = 2.0 * coef.e_star * sqrtval;
    let st = 8.0 * coef.g_star * sqrtval;
    let kn = (2.0 / 3.0) * sn;
    let kt = st;
    let (gamman, gammat) = if coef.beta != 0.0 {
        let c = -2.0 * SQRT_FIVE_SIXTHS * coef.beta;
        // γ_t = γ_n √(S_t/S_n): LIGGGHTS' `sqrt(St*meff)` up to rounding, one sqrt less.
        let gamman = c * (sn * m).sqrt();
        (gamman, gamman * coef.tangential_damping_factor)
    } else {
        (0.0, 0.0)
    };
    let vn = kin.v_rel.dot(n);
    let fn_elastic = kn * delta;
    let fn_total = fn_elastic - gamman * vn;

    // Tangential: history spring, projected, Coulomb cap on the spring (tangential_model_history.h).
    let vt = kin.v_rel - n * vn;
    let vtr = vt - (kin.omega_i * kin.lever_i + kin.omega_j * kin.lever_j).cross(n);
    let mut shear = history.shear + vtr * dt;
    shear -= n * shear.dot(n);
    let mut ft = shear * (-kt);
    let ft_friction = coef.friction * fn_total.abs();
    let shr2 = shear.length_squared();
    let sliding = kt * kt * shr2 > ft_friction * ft_friction;
    if sliding {
        if shr2 != 0.0 {
            let ratio = ft_friction / (kt * shr2.sqrt());
            ft *= ratio;
            shear *= ratio;
        } else {
            ft = DVec3::ZERO;
        }
    } else {
        ft -= vtr * gammat;
    }
    history.shear = shear;

    let tor = n.cross(ft);
    let mut torque_i = tor * (-kin.lever_i);
    let mut torque_j = tor * (-kin.lever_j);

    // Rolling friction, constant directional torque (rolling_model_cdt.h).
    if coef.rolling_friction > 0.0 {
        let wr = kin.omega_i - kin.omega_j;
        let wr2 = wr.length_squared();
        if wr2 > 0.0 {
            let mut mr = wr * (coef.rolling_friction * fn_elastic * kin.r_eff / wr2.sqrt());
            mr -= n * mr.dot(n);
            torque_i -= mr;
            torque_j += mr;
        }
    }

    ContactForce {
        force_i: n * fn_total + ft,
        torque_i,
        torque_j,
        normal_force: fn_total,
        normal_elastic: fn_elastic,
        sliding,
    }
}

/// Hertz contact duration for a normal impact at speed `v` (REFERENCES §A1):
/// `t_c = 2.868 (m*² / (R* E*² v))^(1/5)`.
pub fn hertz_contact_time(e_star: f64, r_eff: f64, m_eff: f64, v: f64) -> f64 {
    2.868 * (m_eff * m_eff / (r_eff * e_star * e_star * v)).powf(0.2)
}

/// Maximum overlap of an elastic Hertz impact at speed `v` (REFERENCES §A1):
/// `δ_max = (15 m* v² / (16 E* √R*))^(2/5)`.
pub fn hertz_max_overlap(e_star: f64, r_eff: f64, m_eff: f64, v: f64) -> f64 {
    (15.0 * m_eff * v * v / (16.0 * e_star * r_eff.sqrt())).powf(0.4)
}

/// Rayleigh time of a sphere (seed eq 11; LIGGGHTS `fix check/timestep/gran`):
/// `Δt_R = π R √(ρ/G) / (0.1631 ν + 0.8766)`, `G = E/(2(1+ν))`. The DEM step is 15 % of it in
/// the paper.
pub fn rayleigh_time(material: &Material, radius: f64, density: f64) -> f64 {
    std::f64::consts::PI * radius * (density / material.shear_modulus()).sqrt()
        / (0.1631 * material.poisson_ratio + 0.8766)
}

/// LIGGGHTS' Hertz-time estimate as printed by `fix check/timestep/gran`:
/// `2.87 (m² / (R/2 · E*² v))^(1/5)` with `m` the *full* sphere mass `4/3 π R³ ρ`, `R/2` the
/// effective radius of two equal spheres, and `v` the largest relative speed (LIGGGHTS uses
/// `2 |v|_max`). Reproduces LIGGGHTS' reported fraction `Δt / t_Hertz` for comparison.
pub fn liggghts_hertz_time(e_star: f64, radius: f64, density: f64, v_rel_max: f64) -> f64 {
    let m = 4.0 / 3.0 * std::f64::consts::PI * radius.powi(3) * density;
    2.87 * (m * m / (0.5 * radius * e_star * e_star * v_rel_max)).powf(0.2)
}
