//! Elastic bonds between neighbouring spheres of a rod (seed eqs 5–8; Guo et al. 2013,
//! Schramm et al. 2019; DESIGN §3).
//!
//! # Model
//!
//! A bond joins spheres `a` and `b` (the lower id is `a`). With `d = x_a − x_b`, `r = |d|`,
//! `n = d/r` and the bond cross-section of radius r_b = min(r_a, r_b) (= r_p in a rod):
//! `A = π r_b²`, `I = π r_b⁴/4`, `J = π r_b⁴/2`, rest length l_b (the initial centre distance,
//! = 2 r_p on a straight rod), stiffnesses `K_n = E_b A/l_b`, `K_t = G_b A/l_b`,
//! `K_bend = E_b I/l_b`, `K_tor = G_b J/l_b`.
//!
//! * **Normal force, total form**: `F_n = −K_n (r − l_b) n` on `a`. This is eq 5 integrated
//!   exactly (`dF_n = K_n v_n dt` summed over the steps gives `K_n (r − l_b)`), as Schramm's
//!   bond style computes it; it has no drift and makes the axial case exact.
//! * **Shear force, incremental (eq 6)**: `F_t ← F_t − K_t v_t dt`, with `v_t` the tangential
//!   relative velocity of the two spheres' material points at the bond's contact point
//!   `x_c = x_a − w_a d` (`w_a = r_a/(r_a + r_b)`, `w_b = 1 − w_a`):
//!   `v_c = v_a − v_b + d_½ × (w_a ω_a + w_b ω_b)`, `v_t = v_c − (v_c·n) n`, where
//!   `d_½ = d − ½ (v_a − v_b) Δt` is the bond vector at the half step, where velocity Verlet's
//!   velocities live (a rigidly rotating bond then gets an increment of third, not second,
//!   order in its rotation angle per step).
//! * **Bending and torsion moments, incremental**: with `ω_r = ω_a − ω_b`,
//!   `M_b ← M_b − K_bend (ω_r − (ω_r·n) n) dt`, `M_t ← M_t − K_tor (ω_r·n) dt` (stored as the
//!   signed scalar along n).
//! * **Re-projection**: before each increment the stored shear force and bending moment are
//!   carried with the bond's rigid rotation over the step: the minimal rotation taking the
//!   previous axis to the current one, followed by the spin about the axis by the mean axial
//!   angular velocity `½(ω_a + ω_b)·n dt` (so a rod spinning about its own axis carries its
//!   shear and bending state with it). A rotation preserves the magnitudes exactly; the
//!   vectors are then projected onto the plane normal to the current axis to remove round-off
//!   and rescaled to their magnitude before the projection (so the re-projection never
//!   shrinks them, as in Schramm's code). To first order in the rotation angle this equals
//!   Schramm's project-and-rescale; unlike it, it is objective for spin about the axis.
//! * **Lever-arm torque**: the shear force acts at the contact point `x_c`, so sphere `a`
//!   gets `(−w_a d) × S` and `b` gets `(w_b d) × (−S)` (S = elastic + damping shear). The two
//!   add to `−d × S`, which cancels the moment of the force pair exactly: internal forces and
//!   torques conserve linear and angular momentum to round-off for any stretch r
//!   (Schramm's `r_i/r` lever arms do so only at r = r_a + r_b).
//! * **Damping (eqs 7–8)**: `2 β √(m* K) v` per channel, opposing the channel's relative
//!   velocity: normal `−c_n (v_ab·n) n` (centre velocities), shear `−c_t v_t`, bending
//!   `−c_bend ω_t`, torsion `−c_tor (ω_r·n) n`, with the reduced mass
//!   `m* = m_a m_b/(m_a + m_b)` for the force channels and the reduced inertia
//!   `I* = I_a I_b/(I_a + I_b)` for the moment channels (Schramm's `DAMPSTYLE_YU_GUO`).
//!   β is thus the damping ratio of each two-body channel. The seed's eqs 7–8 write the
//!   sphere mass m_p; for equal spheres m* = m_p/2, i.e. the seed's coefficient would be
//!   √2 larger for the same β — we follow the code that produced the seed's results.
//!   The shear damping force also acts at the contact point (lever-arm torque), so damping
//!   conserves angular momentum too.
//! * **Breakage (optional)**: after the update, `σ = T/A + |M_b| r_b/I` (T = K_n (r − l_b),
//!   tension positive) and `τ = |F_t|/A + |M_t| r_b/J` from the elastic parts; above either
//!   strength the bond breaks and transmits nothing from that evaluation on.
//!
//! The elastic energy `½K_n(r−l_b)² + |F_t|²/(2K_t) + |M_b|²/(2K_bend) + M_t²/(2K_tor)` is
//! conserved with the work of the bond loads to the integrator's accuracy (REFERENCES B7).

use glam::{DQuat, DVec3};
use serde::{Deserialize, Serialize};

use crate::material::{BondBreakage, RodMaterial};
use crate::spheres::SphereId;

/// Constant parameters of one bond (geometry, stiffness, damping), seed eqs 5–8.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct BondParams {
    /// Rest length l_b (m): the initial centre distance (2 r_p for a straight rod).
    pub rest_length: f64,
    /// Bond radius r_b = min(r_a, r_b) (m).
    pub radius: f64,
    /// Cross-section area A = π r_b² (m²).
    pub area: f64,
    /// Second moment of area I = π r_b⁴/4 (m⁴).
    pub inertia: f64,
    /// Polar moment J = π r_b⁴/2 (m⁴).
    pub polar: f64,
    /// Normal stiffness K_n = E_b A / l_b (N/m), eq 5.
    pub k_normal: f64,
    /// Shear stiffness K_t = G_b A / l_b (N/m), eq 6.
    pub k_shear: f64,
    /// Bending stiffness E_b I / l_b (N m/rad).
    pub k_bending: f64,
    /// Torsion stiffness G_b J / l_b (N m/rad).
    pub k_torsion: f64,
    /// Normal damping 2 β √(m* K_n) (N s/m), eq 7.
    pub c_normal: f64,
    /// Shear damping 2 β √(m* K_t) (N s/m), eq 8.
    pub c_shear: f64,
    /// Bending damping 2 β √(I* K_bend) (N m s).
    pub c_bending: f64,
    /// Torsion damping 2 β √(I* K_tor) (N m s).
    pub c_torsion: f64,
    /// Contact-point fraction w_a = r_a/(r_a + r_b): x_c = x_a − w_a d.
    pub lever_a: f64,
    /// w_b = 1 − w_a: x_c = x_b + w_b d.
    pub lever_b: f64,
    /// Bond damping ratio β (eqs 7–8).
    pub beta: f64,
    /// Strengths, when the bond can break.
    pub breakage: Option<BondBreakage>,
}

/// Mass properties of one bonded sphere, for [`BondParams::new`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct EndMass {
    /// Radius (m).
    pub radius: f64,
    /// Mass (kg).
    pub mass: f64,
    /// Moment of inertia (kg m²).
    pub inertia: f64,
}

impl BondParams {
    /// Parameters of a bond of `material` between spheres `a` and `b` with rest length
    /// `rest_length` (DESIGN §3: r_b = min radius, reduced mass / inertia in the damping).
    pub fn new(material: &RodMaterial, a: EndMass, b: EndMass, rest_length: f64) -> Self {
        let pi = std::f64::consts::PI;
        let rb = a.radius.min(b.radius);
        let area = pi * rb * rb;
        let inertia = pi * rb.powi(4) / 4.0;
        let polar = pi * rb.powi(4) / 2.0;
        let e = material.bond_youngs_modulus;
        let g = material.bond_shear_modulus();
        let k_normal = e * area / rest_length;
        let k_shear = g * area / rest_length;
        let k_bending = e * inertia / rest_length;
        let k_torsion = g * polar / rest_length;
        let m_red = a.mass * b.mass / (a.mass + b.mass);
        let i_red = a.inertia * b.inertia / (a.inertia + b.inertia);
        let beta = material.bond_damping;
        let lever_a = a.radius / (a.radius + b.radius);
        Self {
            rest_length,
            radius: rb,
            area,
            inertia,
            polar,
            k_normal,
            k_shear,
            k_bending,
            k_torsion,
            c_normal: 2.0 * beta * (m_red * k_normal).sqrt(),
            c_shear: 2.0 * beta * (m_red * k_shear).sqrt(),
            c_bending: 2.0 * beta * (i_red * k_bending).sqrt(),
            c_torsion: 2.0 * beta * (i_red * k_torsion).sqrt(),
            lever_a,
            lever_b: 1.0 - lever_a,
            beta,
            breakage: material.breakage,
        }
    }

    /// Elastic energy stored in a bond of centre distance `r` with history `state` (J).
    pub fn elastic_energy(&self, state: &BondState, r: f64) -> f64 {
        let s = r - self.rest_length;
        0.5 * self.k_normal * s * s
            + state.shear_force.length_squared() / (2.0 * self.k_shear)
            + state.bending_moment.length_squared() / (2.0 * self.k_bending)
            + state.twist_moment * state.twist_moment / (2.0 * self.k_torsion)
    }
}

/// The incremental (history) part of a bond: elastic shear force and moments on sphere `a`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct BondState {
    /// Elastic shear force on `a` (N), normal to `axis`.
    pub shear_force: DVec3,
    /// Elastic bending moment on `a` (N m), normal to `axis`.
    pub bending_moment: DVec3,
    /// Elastic torsion moment on `a` along `axis` (N m, signed).
    pub twist_moment: f64,
    /// Unit bond axis (b → a) at the last evaluation.
    pub axis: DVec3,
}

impl BondState {
    /// Unloaded state along the unit axis `axis`.
    pub fn new(axis: DVec3) -> Self {
        Self {
            shear_force: DVec3::ZERO,
            bending_moment: DVec3::ZERO,
            twist_moment: 0.0,
            axis,
        }
    }

    /// The state rigidly rotated by `q` (used to check objectivity, REFERENCES B7).
    pub fn rotated(&self, q: DQuat) -> Self {
        Self {
            shear_force: q * self.shear_force,
            bending_moment: q * self.bending_moment,
            twist_moment: self.twist_moment,
            axis: q * self.axis,
        }
    }
}

/// Kinematics of one bonded sphere at the force evaluation (positions at t + Δt, velocities at
/// the half step, as velocity Verlet provides them).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct BondEnd {
    /// Centre (m).
    pub position: DVec3,
    /// Velocity (m/s).
    pub velocity: DVec3,
    /// Angular velocity (rad/s).
    pub omega: DVec3,
}

/// Loads of one bond evaluation, split by channel (all on sphere `a` unless stated; the
/// forces on `b` are the negatives).
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize, Deserialize)]
pub struct BondLoads {
    /// Total force on `a` (N); `b` gets `−force_a`.
    pub force_a: DVec3,
    /// Total torque on `a` (N m).
    pub torque_a: DVec3,
    /// Total torque on `b` (N m).
    pub torque_b: DVec3,
    /// Normal force on `a`, elastic + damping (N).
    pub normal: DVec3,
    /// Shear force on `a`, elastic + damping (N).
    pub shear: DVec3,
    /// Bending moment on `a`, elastic + damping (N m); `b` gets the negative.
    pub bending: DVec3,
    /// Torsion moment on `a`, elastic + damping (N m); `b` gets the negative.
    pub twist: DVec3,
    /// Elastic tension T = K_n (r − l_b) (N, positive when stretched).
    pub tension: f64,
    /// Peak tensile fibre stress σ = T/A + |M_b| r_b / I (Pa).
    pub normal_stress: f64,
    /// Peak shear stress τ = |F_t|/A + |M_t| r_b / J (Pa).
    pub shear_stress: f64,
    /// Centre distance r (m).
    pub length: f64,
}

/// Minimal rotation taking unit vector `from` to unit vector `to`.
fn rotation_arc(from: DVec3, to: DVec3) -> DQuat {
    let dot = from.dot(to);
    if dot > 1.0 - 2.0 * f64::EPSILON {
        DQuat::IDENTITY
    } else if dot < -1.0 + 2.0 * f64::EPSILON {
        DQuat::from_axis_angle(from.any_orthonormal_vector(), std::f64::consts::PI)
    } else {
        let c = from.cross(to);
        let (x, y, z, w) = (c.x, c.y, c.z, 1.0 + dot);
        let inv = 1.0 / (x * x + y * y + z * z + w * w).sqrt();
        DQuat::from_xyzw(x * inv, y * inv, z * inv, w * inv)
    }
}

/// Rotates `v` by `q`, removes its component along `n` and restores the rotated magnitude.
fn carry(q: DQuat, v: DVec3, n: DVec3) -> DVec3 {
    if v == DVec3::ZERO {
        return v;
    }
    let rotated = q * v;
    let projected = rotated - rotated.dot(n) * n;
    let len = projected.length();
    if len > 0.0 {
        projected * (rotated.length() / len)
    } else {
        DVec3::ZERO
    }
}

/// One bond evaluation: carries the history to the current axis, adds the increments over
/// `dt` (eqs 5–6 and the moment analogues; `dt = 0` evaluates without incrementing), and
/// returns the loads including damping (eqs 7–8). See the module docs for the conventions.
pub fn evaluate(
    p: &BondParams,
    state: &mut BondState,
    a: &BondEnd,
    b: &BondEnd,
    dt: f64,
) -> BondLoads {
    let d = a.position - b.position;
    let r = d.length();
    let n = d / r;

    // Carry the history with the bond's rigid rotation over the step.
    let spin = 0.5 * (a.omega + b.omega).dot(n) * dt;
    let q = DQuat::from_axis_angle(n, spin) * rotation_arc(state.axis, n);
    let mut shear = carry(q, state.shear_force, n);
    let mut bending = carry(q, state.bending_moment, n);
    let mut twist = state.twist_moment;

    // Relative velocities.
    let v_centre = a.velocity - b.velocity;
    // Lever arms at the half step, where the velocities are (velocity Verlet).
    let d_mid = d - 0.5 * dt * v_centre;
    let v_contact = v_centre + d_mid.cross(p.lever_a * a.omega + p.lever_b * b.omega);
    let v_t = v_contact - v_contact.dot(n) * n;
    let w = a.omega - b.omega;
    let w_n = w.dot(n);
    let w_t = w - w_n * n;

    // Increments (eq 6 and its moment analogues).
    shear -= p.k_shear * dt * v_t;
    bending -= p.k_bending * dt * w_t;
    twist -= p.k_torsion * dt * w_n;
    *state = BondState {
        shear_force: shear,
        bending_moment: bending,
        twist_moment: twist,
        axis: n,
    };

    // Normal force, total form of eq 5, and damping (eqs 7–8).
    let tension = p.k_normal * (r - p.rest_length);
    let normal = -(tension + p.c_normal * v_centre.dot(n)) * n;
    let shear_total = shear - p.c_shear * v_t;
    let bending_total = bending - p.c_bending * w_t;
    let twist_total = (twist - p.c_torsion * w_n) * n;
    let moment = bending_total + twist_total;
    let lever_a = (-p.lever_a * d).cross(shear_total);
    let lever_b = (p.lever_b * d).cross(-shear_total);

    BondLoads {
        force_a: normal + shear_total,
        torque_a: lever_a + moment,
        torque_b: lever_b - moment,
        normal,
        shear: shear_total,
        bending: bending_total,
        twist: twist_total,
        tension,
        normal_stress: tension / p.area + bending.length() * p.radius / p.inertia,
        shear_stress: shear.length() / p.area + twist.abs() * p.radius / p.polar,
        length: r,
    }
}

/// A bond of the system: ids, parameters, history and last loads.
#[derive(Debug, Clone, PartialEq)]
pub struct Bond {
    /// Sphere `a` (the lower id).
    pub a: SphereId,
    /// Sphere `b` (the higher id).
    pub b: SphereId,
    /// Rod the bond belongs to.
    pub rod: u32,
    /// Constant parameters.
    pub params: BondParams,
    /// Incremental history.
    pub state: BondState,
    /// Loads of the last evaluation (zero once broken).
    pub loads: BondLoads,
    /// True once the bond has broken (it then transmits nothing).
    pub broken: bool,
    /// Storage index of `a` (kept in sync by the system).
    pub(crate) ia: usize,
    /// Storage index of `b`.
    pub(crate) ib: usize,
}

impl Bond {
    /// Ordered id pair `(a, b)`, `a < b`.
    pub fn ids(&self) -> (SphereId, SphereId) {
        (self.a, self.b)
    }

    /// True when the loads of the last evaluation exceed a strength (if breakage is set).
    pub fn exceeds_strength(&self) -> bool {
        match self.params.breakage {
            Some(s) => {
                self.loads.normal_stress > s.normal_strength
                    || self.loads.shear_stress > s.shear_strength
            }
            None => false,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn material() -> RodMaterial {
        RodMaterial {
            bond_youngs_modulus: 1e9,
            poisson_ratio: 0.3,
            density: 1100.0,
            bond_damping: 0.0,
            contact: contact_hertz::Material {
                youngs_modulus: 1e8,
                poisson_ratio: 0.3,
                restitution: 0.5,
                friction: 0.3,
                rolling_friction: 0.0,
            },
            breakage: None,
        }
    }

    fn end(r: f64) -> EndMass {
        let m = 4.0 / 3.0 * std::f64::consts::PI * r.powi(3) * 1100.0;
        EndMass {
            radius: r,
            mass: m,
            inertia: 0.4 * m * r * r,
        }
    }

    #[test]
    fn stiffnesses_follow_seed_eqs() {
        let r = 1e-6;
        let p = BondParams::new(&material(), end(r), end(r), 2.0 * r);
        let pi = std::f64::consts::PI;
        let kn = 1e9 * pi * r * r / (2.0 * r);
        assert!(
            (p.k_normal - kn).abs() < 1e-12 * kn,
            "K_n measured {} expected {kn}",
            p.k_normal
        );
        let kt = kn / 2.6;
        assert!(
            (p.k_shear - kt).abs() < 1e-12 * kt,
            "K_t measured {} expected {kt}",
            p.k_shear
        );
        let kb = 1e9 * pi * r.powi(4) / 4.0 / (2.0 * r);
        assert!(
            (p.k_bending - kb).abs() < 1e-12 * kb,
            "K_bend measured {} expected {kb}",
            p.k_bending
        );
        let kr = 1e9 / 2.6 * pi * r.powi(4) / 2.0 / (2.0 * r);
        assert!(
            (p.k_torsion - kr).abs() < 1e-12 * kr,
            "K_tor measured {} expected {kr}",
            p.k_torsion
        );
    }

    #[test]
    fn rigid_rotation_leaves_history_magnitude_and_adds_nothing() {
        let r = 1e-6;
        let p = BondParams::new(&material(), end(r), end(r), 2.0 * r);
        let mut st = BondState::new(DVec3::X);
        st.shear_force = DVec3::new(0.0, 1e-6, 0.0);
        st.bending_moment = DVec3::new(0.0, 0.0, 2e-12);
        // The pair rotates rigidly about z at Ω through the midpoint; after a step dt the axis
        // has turned by Ω dt.
        let omega = DVec3::new(0.0, 0.0, 1e5);
        let dt = 1e-7;
        let ang = omega.z * dt;
        let n = DVec3::new(ang.cos(), ang.sin(), 0.0);
        let a = BondEnd {
            position: n * r,
            velocity: omega.cross(n * r),
            omega,
        };
        let b = BondEnd {
            position: -n * r,
            velocity: omega.cross(-n * r),
            omega,
        };
        let loads = evaluate(&p, &mut st, &a, &b, dt);
        let expect_shear = DQuat::from_rotation_z(ang) * DVec3::new(0.0, 1e-6, 0.0);
        assert!(
            (st.shear_force - expect_shear).length() < 1e-12 * 1e-6,
            "shear measured {} expected {expect_shear}",
            st.shear_force
        );
        assert!(
            (st.bending_moment.z - 2e-12).abs() < 1e-24,
            "bending measured {}",
            st.bending_moment
        );
        assert!(
            loads.tension.abs() < 1e-9 * p.k_normal * r,
            "tension {}",
            loads.tension
        );
    }
}
