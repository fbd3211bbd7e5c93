//! Rod materials: bond elasticity and damping (seed eqs 5–8), sphere density and the contact
//! material of the spheres (eq 9, contact-hertz). Plain serde data: scenario files embed it.

use serde::{Deserialize, Serialize};

use crate::error::DemError;

/// Material of a rod (or of free spheres): bond properties, density, contact properties.
///
/// The bond is a cylinder of radius r_b = r_p and length l_b = 2 r_p (seed §2) with
/// `G_b = E_b / (2 (1 + ν))`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RodMaterial {
    /// Bond Young's modulus E_b (Pa), > 0 (eq 5).
    pub bond_youngs_modulus: f64,
    /// Bond Poisson ratio ν in (−1, 0.5); G_b = E_b / (2(1 + ν)) (eq 6). Also accepted under the
    /// scenario name `bond_poisson_ratio`.
    #[serde(alias = "bond_poisson_ratio")]
    pub poisson_ratio: f64,
    /// Sphere density ρ_p (kg/m³), > 0.
    pub density: f64,
    /// Bond damping coefficient β_damp ≥ 0 (eqs 7–8; the damping ratio of each bond channel).
    pub bond_damping: f64,
    /// Contact material of the spheres (Hertz–Mindlin + CDT, contact-hertz).
    pub contact: contact_hertz::Material,
    /// Optional bond breakage by peak stress (none: bonds never break).
    #[serde(default)]
    pub breakage: Option<BondBreakage>,
}

/// Bond strengths: a bond breaks when the peak tensile fibre stress
/// `σ = F_n/A + |M_b| r_b / I` exceeds `normal_strength` or the peak shear stress
/// `τ = |F_t|/A + |M_t| r_b / J` exceeds `shear_strength` (Potyondy & Cundall 2004, as in
/// Schramm's bond style; elastic parts only).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct BondBreakage {
    /// Tensile strength σ_max (Pa), > 0.
    pub normal_strength: f64,
    /// Shear strength τ_max (Pa), > 0.
    pub shear_strength: f64,
}

impl RodMaterial {
    /// Bond shear modulus `G_b = E_b / (2(1 + ν))` (seed §2).
    pub fn bond_shear_modulus(&self) -> f64 {
        self.bond_youngs_modulus / (2.0 * (1.0 + self.poisson_ratio))
    }

    /// Contact shear modulus `G = E / (2(1 + ν))` of the contact material (used by eq 11).
    pub fn contact_shear_modulus(&self) -> f64 {
        self.contact.youngs_modulus / (2.0 * (1.0 + self.contact.poisson_ratio))
    }

    /// Checks every field; `index` is the material's place in the table (for the message).
    pub fn validate(&self, index: usize) -> Result<(), DemError> {
        let err = |field: &str, value: f64, reason: &str| DemError::InvalidMaterial {
            index,
            field: field.to_string(),
            value,
            reason: reason.to_string(),
        };
        let checks: [(&str, f64, bool, &str); 4] = [
            (
                "bond_youngs_modulus",
                self.bond_youngs_modulus,
                self.bond_youngs_modulus > 0.0,
                "must be > 0",
            ),
            (
                "poisson_ratio",
                self.poisson_ratio,
                self.poisson_ratio > -1.0 && self.poisson_ratio < 0.5,
                "must be in (-1, 0.5)",
            ),
            ("density", self.density, self.density > 0.0, "must be > 0"),
            (
                "bond_damping",
                self.bond_damping,
                self.bond_damping >= 0.0,
                "must be >= 0",
            ),
        ];
        for (field, value, ok, reason) in checks {
            if !value.is_finite() {
                return Err(err(field, value, "must be finite"));
            }
            if !ok {
                return Err(err(field, value, reason));
            }
        }
        validate_contact_material(&self.contact)
            .map_err(|(field, value, reason)| err(&format!("contact.{field}"), value, reason))?;
        if let Some(b) = self.breakage {
            for (field, value) in [
                ("breakage.normal_strength", b.normal_strength),
                ("breakage.shear_strength", b.shear_strength),
            ] {
                if !(value.is_finite() && value > 0.0) {
                    return Err(err(field, value, "must be finite and > 0"));
                }
            }
        }
        Ok(())
    }
}

/// Range checks of a contact material: E > 0, ν ∈ (−1, 0.5), e ∈ (0, 1], μ ≥ 0, μ_r ≥ 0, all
/// finite. Returns the offending field name, value and reason.
pub fn validate_contact_material(
    m: &contact_hertz::Material,
) -> Result<(), (&'static str, f64, &'static str)> {
    let checks: [(&'static str, f64, bool, &'static str); 5] = [
        (
            "youngs_modulus",
            m.youngs_modulus,
            m.youngs_modulus > 0.0,
            "must be > 0",
        ),
        (
            "poisson_ratio",
            m.poisson_ratio,
            m.poisson_ratio > -1.0 && m.poisson_ratio < 0.5,
            "must be in (-1, 0.5)",
        ),
        (
            "restitution",
            m.restitution,
            m.restitution > 0.0 && m.restitution <= 1.0,
            "must be in (0, 1]",
        ),
        ("friction", m.friction, m.friction >= 0.0, "must be >= 0"),
        (
            "rolling_friction",
            m.rolling_friction,
            m.rolling_friction >= 0.0,
            "must be >= 0",
        ),
    ];
    for (field, value, ok, reason) in checks {
        if !value.is_finite() {
            return Err((field, value, "must be finite"));
        }
        if !ok {
            return Err((field, value, reason));
        }
    }
    Ok(())
}
