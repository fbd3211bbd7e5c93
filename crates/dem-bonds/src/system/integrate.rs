//! Velocity-Verlet pieces shared by the step's sweeps: the per-sphere half-kick factors (plain
//! and under an implicit drag), the half kick itself, the exact small-angle rotation of the
//! orientation update, and the assembly of the total force and torque.

use glam::{DMat3, DQuat, DVec3};

use super::state::DemSystem;
use crate::par;
use crate::spheres::Fixity;

use crate::drag::{drag_half_kick, tensor_half_kick};

/// The half kick of one sphere with force `f` and torque `t` (module docs, "Step"): `kick` =
/// `[Δt/(2m), Δt/(2I)]`, or with `drag` = `[e_v, φ_v, e_ω, φ_ω]` the exact kick under the
/// implicit drag, and with `tensor` = `[E, Φ]` the translational kick under an anisotropic drag
/// (`v ← E v + Φ F`); held degrees of freedom keep their velocity.
#[inline(always)]
#[allow(clippy::too_many_arguments)]
pub(super) fn half_kick(
    v: &mut DVec3,
    w: &mut DVec3,
    f: DVec3,
    t: DVec3,
    fx: Fixity,
    kick: [f64; 2],
    drag: Option<[f64; 4]>,
    tensor: Option<&[DMat3; 2]>,
) {
    match drag {
        None => {
            let [hv, hw] = kick;
            if !fx.translation {
                *v += f * hv;
            }
            if !fx.rotation {
                *w += t * hw;
            }
        }
        Some([ev, pv, ew, pw]) => {
            if !fx.translation {
                *v = match tensor {
                    Some([e, phi]) => *e * *v + *phi * f,
                    None => *v * ev + f * pv,
                };
            }
            if !fx.rotation {
                *w = *w * ew + t * pw;
            }
        }
    }
}

/// The unit quaternion of the rotation by the vector `phi` (angle `|phi|` about `phi/|phi|`),
/// `exp(phi/2)` = `(cos(|phi|/2), sin(|phi|/2) phi/|phi|)`, without trigonometry or a square
/// root for the small angles of a DEM step: with `a² = |phi|²/4 < 0.01` both `cos a` and
/// `sin(a)/a` are their Taylor series in `a²` through `a¹⁰`, whose first omitted terms
/// (`a¹²/12!`, `a¹²/13!`) are below `2.1e-21`, far under the f64 rounding of the result (the
/// same quaternion as [`DQuat::from_scaled_axis`] to a few ulp); larger angles take that
/// exact form. Orientations are outputs only (no force depends on them).
pub(super) fn rotation(phi: DVec3) -> DQuat {
    let x = 0.25 * phi.length_squared();
    if x < 0.01 {
        // cos a = Σ (-x)^k/(2k)!, sin(a)/a = Σ (-x)^k/(2k+1)!, k = 0..5, Horner in x = a².
        // (Coefficients as constant products, no division in the chain.)
        let c = 1.0
            - x * (1.0 / 2.0
                - x * (1.0 / 24.0
                    - x * (1.0 / 720.0 - x * (1.0 / 40320.0 - x * (1.0 / 3628800.0)))));
        let sa = 1.0
            - x * (1.0 / 6.0
                - x * (1.0 / 120.0
                    - x * (1.0 / 5040.0 - x * (1.0 / 362880.0 - x * (1.0 / 39916800.0)))));
        let v = phi * (0.5 * sa);
        DQuat::from_xyzw(v.x, v.y, v.z, c)
    } else {
        DQuat::from_scaled_axis(phi)
    }
}

impl DemSystem {
    /// Rebuilds the per-sphere constants of the integrator (the half-kick factors and weights).
    pub(super) fn rebuild_constants(&mut self) {
        let h = 0.5 * self.config.dt;
        let g = self.config.gravity;
        let s = &self.spheres;
        self.kick = (0..s.len())
            .map(|k| [h / s.mass[k], h / s.inertia[k]])
            .collect();
        self.weight = s.mass.iter().map(|&m| m * g).collect();
        self.drag_kick = self
            .drag
            .iter()
            .enumerate()
            .map(|(k, &[cv, cw])| {
                let (ev, pv) = drag_half_kick(cv, s.mass[k], h);
                let (ew, pw) = drag_half_kick(cw, s.inertia[k], h);
                [ev, pv, ew, pw]
            })
            .collect();
        self.tensor_kick = self
            .drag_tensor
            .iter()
            .enumerate()
            .map(|(k, &m)| {
                let (e, phi) = tensor_half_kick(self.drag[k][0], m, s.mass[k], h);
                [e, phi]
            })
            .collect();
    }

    /// `force = (bond + contact) + external + m g`, `torque = (bond + contact) + external`.
    pub(super) fn assemble_totals(&mut self) {
        let s = &mut self.spheres;
        let (bf, bt, cf, ct) = (
            &self.bond_force,
            &self.bond_torque,
            &self.contact_force,
            &self.contact_torque,
        );
        let (ef, et, weight) = (&s.external_force, &s.external_torque, &self.weight);
        par::for_each_mut2(&mut s.force, &mut s.torque, |k, f, t| {
            *f = (bf[k] + cf[k]) + ef[k] + weight[k];
            *t = (bt[k] + ct[k]) + et[k];
        });
    }
}
