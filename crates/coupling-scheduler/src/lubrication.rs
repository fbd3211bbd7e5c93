//! Normal lubrication correction: the part of the squeeze-film resistance of a sphere
//! approaching a wall or another sphere that the grid does not resolve (issue #9, validated
//! by D5; derivation and measurements in `docs/coupling.md`).
//!
//! The resolved immersed-boundary flow carries the approach resistance well down to gaps of
//! about one cell and then saturates. Measured on fluid-ib's grid (D5: steady Stokes flow,
//! a sphere of a/h = 3, 4 and 6 held at a gap δ from a plane wall and moving toward it, centre
//! on and off the grid nodes), the resolved normal force is Brenner's exact one at an effective
//! gap `δ_eff = √(δ² + δ_g²)` with `δ_g ≈ 0.6 h` (within ≈ 5 % for δ from 0.35 h to 3 h). So the
//! correction added to the resolved force is
//!
//! `F_lub = −6πμa [λ(δ) − λ(δ_eff)] (v · n) n`
//!
//! with `λ` Brenner's (1961) exact normal factor for a wall (REFERENCES.md D5) and, for two
//! spheres, Jeffrey & Onishi's (1984) near-contact squeeze resistance `X^A`
//! (`6πμ a₁ [2β²/(1+β)³ /ξ + β(1+7β+β²)/(5(1+β)³) ln(1/ξ)]`, `β = a₂/a₁`, `ξ = 2δ/(a₁+a₂)`)
//! applied to the relative normal velocity. It vanishes smoothly as `δ ≫ δ_g` (no cutoff
//! jump), and the gap is clamped at `min_gap · a` (the roughness scale below which the contact
//! model takes over). Bonded neighbours are excluded (the bond holds their gap).
//!
//! Over a coupling interval the correction is linearised in the sphere's own velocity and
//! integrated implicitly in the DEM kicks as the tensor `c n nᵀ` (it resists approach along
//! `n` only and leaves sliding free). For a pair the partner's motion is represented by the
//! pair's centre-of-mass velocity held over the interval: sphere `i` sees
//! `−c (1 + m_i/m_j) n nᵀ (v_i − v̄)`, which equals `−c n nᵀ (v_i − v_j)` at the start and,
//! unlike holding `v_j`, relaxes the relative velocity to its quasi-steady value instead of
//! alternating about it.

use glam::{DMat3, DVec3};
use serde::{Deserialize, Serialize};

use crate::resistance::brenner_normal_factor;

/// Lubrication settings (the `coupling.lubrication` section of a scenario).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Lubrication {
    /// The gap the grid effectively resolves, in cells (`δ_g / h`; measured 0.6 for fluid-ib,
    /// D5).
    #[serde(default = "default_grid_gap")]
    pub grid_gap: f64,
    /// Smallest gap used, in radii of the smaller sphere (surface roughness; below it the
    /// contact model acts).
    #[serde(default = "default_min_gap")]
    pub min_gap: f64,
}

fn default_grid_gap() -> f64 {
    0.6
}

fn default_min_gap() -> f64 {
    0.01
}

impl Default for Lubrication {
    fn default() -> Self {
        Self {
            grid_gap: default_grid_gap(),
            min_gap: default_min_gap(),
        }
    }
}

impl Lubrication {
    /// Checks the settings; the error names the field.
    pub fn validate(&self) -> Result<(), (&'static str, f64, &'static str)> {
        if !(self.grid_gap >= 0.0 && self.grid_gap.is_finite()) {
            return Err((
                "coupling.lubrication.grid_gap",
                self.grid_gap,
                "must be finite and >= 0",
            ));
        }
        if !(self.min_gap > 0.0 && self.min_gap < 1.0) {
            return Err((
                "coupling.lubrication.min_gap",
                self.min_gap,
                "must be in (0, 1)",
            ));
        }
        Ok(())
    }

    /// Surface gap (m) beyond which the correction is skipped: `30 δ_g`, where it is below
    /// 1e-4 of the Stokes drag (it falls off as `(9/16) a δ_g² / (δ (a + δ)²)`).
    pub fn range(&self, h: f64) -> f64 {
        30.0 * self.grid_gap * h
    }

    /// Normal resistance correction (kg/s) of a sphere of radius `a` at surface gap `gap` (m)
    /// from a plane wall, grid spacing `h`: `6πμa [λ(δ) − λ(√(δ² + δ_g²))]`, Brenner's exact
    /// `λ` (REFERENCES.md D5).
    pub fn wall(&self, mu: f64, a: f64, gap: f64, h: f64) -> f64 {
        let dg = self.grid_gap * h;
        let d = gap.max(self.min_gap * a);
        if d > self.range(h) || dg == 0.0 {
            return 0.0;
        }
        let de = (d * d + dg * dg).sqrt();
        let six = 6.0 * std::f64::consts::PI * mu * a;
        six * (brenner_normal_factor(1.0 + d / a) - brenner_normal_factor(1.0 + de / a)).max(0.0)
    }

    /// Normal resistance correction (kg/s) of two spheres `a1`, `a2` at surface gap `gap` (m),
    /// on their relative normal velocity: Jeffrey & Onishi's (1984) near-contact `X^A_11`
    /// at δ minus the same at `√(δ² + δ_g²)`.
    pub fn pair(&self, mu: f64, a1: f64, a2: f64, gap: f64, h: f64) -> f64 {
        let dg = self.grid_gap * h;
        let d = gap.max(self.min_gap * a1.min(a2));
        if d > self.range(h) || dg == 0.0 {
            return 0.0;
        }
        let de = (d * d + dg * dg).sqrt();
        (pair_squeeze(mu, a1, a2, d) - pair_squeeze(mu, a1, a2, de)).max(0.0)
    }
}

/// Jeffrey & Onishi's (1984) near-contact normal resistance of sphere 1 (radius `a1`)
/// approaching sphere 2 (`a2`) at surface gap `d`: `6πμa₁ [g₁/ξ + g₂ ln(1/ξ)]`, `β = a₂/a₁`,
/// `ξ = 2d/(a₁+a₂)`, `g₁ = 2β²/(1+β)³`, `g₂ = β(1+7β+β²)/(5(1+β)³)` (kg/s; the singular part,
/// for gaps well below the radii).
pub fn pair_squeeze(mu: f64, a1: f64, a2: f64, d: f64) -> f64 {
    let b = a2 / a1;
    let xi = 2.0 * d / (a1 + a2);
    let b3 = (1.0 + b).powi(3);
    let g1 = 2.0 * b * b / b3;
    let g2 = b * (1.0 + 7.0 * b + b * b) / (5.0 * b3);
    6.0 * std::f64::consts::PI * mu * a1 * (g1 / xi + g2 * (1.0 / xi).ln().max(0.0))
}

/// `c n nᵀ`.
pub fn normal_tensor(c: f64, n: DVec3) -> DMat3 {
    DMat3::from_cols(n * (c * n.x), n * (c * n.y), n * (c * n.z))
}

/// One sphere's lubrication load over an interval: `F(v) = force − tensor (v − v_n)`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LubricationLoad {
    /// Force at the start of the interval (N).
    pub force: DVec3,
    /// Linearised resistance `Σ c_k n_k n_kᵀ` (kg/s).
    pub tensor: DMat3,
    /// Number of walls and spheres within range.
    pub partners: usize,
}

impl Default for LubricationLoad {
    /// No load (glam's `DMat3::default()` is the identity, not zero).
    fn default() -> Self {
        Self {
            force: DVec3::ZERO,
            tensor: DMat3::ZERO,
            partners: 0,
        }
    }
}

/// A static wall near a sphere: the surface gap (m) and the unit normal from the wall toward
/// the sphere centre.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct WallGap {
    /// Surface gap, centre distance minus radius (m; < 0 in overlap).
    pub gap: f64,
    /// Unit normal pointing from the wall to the sphere.
    pub normal: DVec3,
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The correction restores Brenner's factor where the grid's effective gap is the model's,
    /// vanishes far from the wall, and the pair law has Jeffrey & Onishi's leading term.
    #[test]
    fn corrections_have_the_stated_limits() {
        let (mu, a, h) = (1e-3, 1e-6, 0.25e-6);
        let six = 6.0 * std::f64::consts::PI * mu * a;
        let l = Lubrication::default();
        let gap = 0.1 * a;
        let de = (gap * gap + (0.6 * h) * (0.6 * h)).sqrt();
        let resolved = brenner_normal_factor(1.0 + de / a);
        let total = resolved + l.wall(mu, a, gap, h) / six;
        let exact = brenner_normal_factor(1.1);
        assert!(
            (total - exact).abs() < 1e-12 * exact,
            "model-resolved + correction: reference {exact}, measured {total}, tolerance 1e-12"
        );
        let far = l.wall(mu, a, 3.0 * a, h) / six;
        assert!(far < 2e-3, "correction at gap 3a: {far}, expected < 2e-3");
        assert_eq!(l.wall(mu, a, 20.0 * a, h), 0.0, "beyond the range");
        // Equal spheres: X^A → 6πμa (a/4δ) as δ → 0.
        let d = 1e-4 * a;
        let lead = six * a / (4.0 * d);
        let m = pair_squeeze(mu, a, a, d);
        assert!(
            (m - lead).abs() < 0.01 * lead,
            "equal spheres at gap 1e-4 a: leading term {lead:e}, measured {m:e}, tolerance 1 %"
        );
        // Clamped below min_gap.
        assert_eq!(l.wall(mu, a, 0.0, h), l.wall(mu, a, 0.005 * a, h));
    }
}
