//! DEM time-step criteria: the Rayleigh time (seed eq 11, at 15 %) and the damped-bond
//! criterion of Guo et al. 2013 (REFERENCES B6), with its analogues for the other bond
//! channels.
//!
//! # Criteria
//!
//! * **Rayleigh** (eq 11): `Δt_R = (π/2) d_p √(ρ_p/G) / (0.1631 ν + 0.8766)` with the contact
//!   material's `G = E/(2(1+ν))` and ν; the limit is `0.15 Δt_R` of the smallest sphere of
//!   each material.
//! * **Bond axial** (B6, Guo 2013, Schramm's `getMinDt`): `√(m*/K_n) / (1 + 2.93 β)`.
//! * **Bond shear + bending** (the rotational analogue): the transverse motion of a bond
//!   couples the shear spring (through the lever arms) and the bending spring. With the bond
//!   along x, its in-plane degrees of freedom `(u_a, u_b, θ_a, θ_b)`, mass matrix
//!   `M = diag(m_a, m_b, I_a, I_b)` and stiffness `K_t g gᵀ + K_bend h hᵀ` with
//!   `g = (1, −1, −w_a l, −w_b l)`, `h = (0, 0, 1, −1)`, the largest eigenvalue λ of `M⁻¹K`
//!   is that of the 2×2 matrix `[[K_t gᵀM⁻¹g, √(K_t K_bend) gᵀM⁻¹h], [·, K_bend hᵀM⁻¹h]]`; the
//!   criterion is `1/√λ / (1 + 2.93 β)` — the same form as Guo's, whose `λ = K_n/m*`. For
//!   equal solid spheres gᵀM⁻¹h = 0 and `λ = 7 K_t/m_p` (shear–rotation) or
//!   `λ = 5 K_bend/(m_p r_p²)` (bending), so the shear–rotation mode is stiffer than the axial
//!   one (`λ = 2 K_n/m_p`) whenever `ν < 0.75`: for every admissible ν this criterion is
//!   stricter than Guo's, by √(1.75/(1+ν)) (1.16 at ν = 0.3).
//! * **Bond torsion**: `λ = K_tor (1/I_a + 1/I_b)`, same form.
//!
//! Each bond criterion keeps Guo's safety margin: in a chain each sphere has two bonds, so
//! the chain's highest eigenvalue is ≤ 2 λ (Gershgorin over the bond sum) and velocity
//! Verlet is stable for `Δt < 2/√(2λ) = √2/√λ`; the criterion is 1/√2 of that for β = 0.
//! The factor `1/(1 + 2.93 β)` for damping is Guo's empirical fit, applied to every bond
//! channel.

use serde::Serialize;

use crate::bonds::BondParams;
pub use crate::error::Criterion;

/// One criterion's limit and where it comes from.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct CriterionLimit {
    /// The criterion.
    pub criterion: Criterion,
    /// Its limit (s); +∞ when it does not apply (e.g. no bonds).
    pub limit: f64,
    /// Which sphere/bond/material sets it, e.g. `material 0, r_p = 1e-6 m`.
    pub detail: String,
}

/// All DEM step criteria with the limiting one.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct TimeStepReport {
    /// Every criterion, in the order of [`Criterion`].
    pub criteria: Vec<CriterionLimit>,
    /// The smallest limit (s).
    pub limit: f64,
    /// The criterion that sets it.
    pub limiting: Criterion,
}

impl TimeStepReport {
    /// The limit of one criterion.
    pub fn limit_of(&self, c: Criterion) -> f64 {
        self.criteria
            .iter()
            .find(|x| x.criterion == c)
            .map(|x| x.limit)
            .unwrap_or(f64::INFINITY)
    }
}

/// The Rayleigh time of eq 11 (not yet multiplied by 0.15), for a sphere of radius `radius`,
/// density `density` and contact shear modulus `shear_modulus`, Poisson ratio `poisson`.
pub fn rayleigh_time(radius: f64, density: f64, shear_modulus: f64, poisson: f64) -> f64 {
    std::f64::consts::FRAC_PI_2 * 2.0 * radius * (density / shear_modulus).sqrt()
        / (0.1631 * poisson + 0.8766)
}

/// Fraction of the Rayleigh time used as the DEM limit (seed §3: 15 %).
pub const RAYLEIGH_FRACTION: f64 = 0.15;

/// Guo's damping factor `1 + 2.93 β` (REFERENCES B6).
pub fn damping_factor(beta: f64) -> f64 {
    1.0 + 2.93 * beta
}

/// Bond limits `[axial, shear–bending, torsion]` (s) of a bond with parameters `p` between
/// spheres of masses `m_a`, `m_b` and inertias `i_a`, `i_b` (module docs).
pub fn bond_limits(p: &BondParams, m_a: f64, i_a: f64, m_b: f64, i_b: f64) -> [f64; 3] {
    let f = damping_factor(p.beta);
    let l = p.rest_length;
    let lam_axial = p.k_normal * (1.0 / m_a + 1.0 / m_b);
    let (wa, wb) = (p.lever_a * l, p.lever_b * l);
    let gg = 1.0 / m_a + 1.0 / m_b + wa * wa / i_a + wb * wb / i_b;
    let hh = 1.0 / i_a + 1.0 / i_b;
    let gh = -wa / i_a + wb / i_b;
    let a11 = p.k_shear * gg;
    let a22 = p.k_bending * hh;
    let a12 = (p.k_shear * p.k_bending).sqrt() * gh;
    let mean = 0.5 * (a11 + a22);
    let lam_sb = mean + (0.25 * (a11 - a22) * (a11 - a22) + a12 * a12).sqrt();
    let lam_tor = p.k_torsion * hh;
    [lam_axial, lam_sb, lam_tor].map(|lam| 1.0 / lam.sqrt() / f)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::bonds::EndMass;
    use crate::material::RodMaterial;

    #[test]
    fn shear_bending_is_stricter_than_axial_by_the_closed_form() {
        let nu = 0.3;
        let mat = RodMaterial {
            bond_youngs_modulus: 1e9,
            poisson_ratio: nu,
            density: 1000.0,
            bond_damping: 0.0,
            contact: contact_hertz::Material {
                youngs_modulus: 1e9,
                poisson_ratio: 0.3,
                restitution: 0.5,
                friction: 0.3,
                rolling_friction: 0.0,
            },
            breakage: None,
        };
        let r: f64 = 1e-6;
        let m = 4.0 / 3.0 * std::f64::consts::PI * r.powi(3) * 1000.0;
        let e = EndMass {
            radius: r,
            mass: m,
            inertia: 0.4 * m * r * r,
        };
        let p = BondParams::new(&mat, e, e, 2.0 * r);
        let [ax, sb, _] = bond_limits(&p, m, e.inertia, m, e.inertia);
        let guo = (0.5 * m / p.k_normal).sqrt();
        assert!(
            (ax - guo).abs() < 1e-12 * guo,
            "axial limit {ax} vs Guo {guo}"
        );
        let expect = (1.75_f64 / (1.0 + nu)).sqrt();
        assert!(
            (ax / sb - expect).abs() < 1e-12,
            "ratio axial/shear-bending {} expected {expect}",
            ax / sb
        );
    }
}
