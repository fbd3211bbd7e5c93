//! Shared set-up and closed-form helpers of the end-to-end cases: Hertz statics against a
//! wall, the lumped-chain beam references, the total contact force on the spheres and a
//! failure row for a run that errors.

use crate::bonds::{discrete_cantilever, rod_spec};
use dem_bonds::{DemConfig, DemError, DemSystem, RodMaterial, estimate_time_step};
use geometry::Geometry;
use glam::DVec3;

pub use crate::bonds::failed;

/// Standard gravity (m/s²).
pub const G: f64 = 9.81;

/// Sphere mass `(4/3) π r³ ρ` (kg), as `dem_bonds::Spheres::push` computes it.
pub fn sphere_mass(radius: f64, density: f64) -> f64 {
    4.0 / 3.0 * std::f64::consts::PI * radius.powi(3) * density
}

/// Bond section second moment `I = π r⁴ / 4` (m⁴) of a rod of sphere radius `radius`
/// (bond radius r_b = r_p, seed §2).
pub fn area_moment(radius: f64) -> f64 {
    std::f64::consts::PI * radius.powi(4) / 4.0
}

/// Static Hertz overlap of a sphere pressed on a wall by `force`:
/// `δ = (3 F / (4 E* √R))^(2/3)` (inverse of `F = (4/3) E* √R δ^(3/2)`, the elastic part of
/// LIGGGHTS `model hertz` with the wall's `R* = R_i`; contact-hertz crate docs).
pub fn hertz_overlap(force: f64, e_star: f64, radius: f64) -> f64 {
    (3.0 * force / (4.0 * e_star * radius.sqrt())).powf(2.0 / 3.0)
}

/// Elastic Hertz force `F = (4/3) E* √R δ^(3/2)` of a sphere–wall overlap `δ` (0 when
/// `δ ≤ 0`).
pub fn hertz_force(overlap: f64, e_star: f64, radius: f64) -> f64 {
    if overlap <= 0.0 {
        0.0
    } else {
        4.0 / 3.0 * e_star * radius.sqrt() * overlap.powf(1.5)
    }
}

/// Sum over all spheres of `force − external − m g`: the bond forces cancel pairwise (the
/// bonds are the only internal forces besides sphere–sphere contacts, which cancel too), so
/// this is the resultant of the wall contact forces on the spheres (N), at any instant.
pub fn wall_force_resultant(sys: &DemSystem) -> DVec3 {
    let s = sys.spheres();
    let g = sys.config().gravity;
    (0..s.len())
        .map(|k| s.force[k] - s.external_force[k] - s.mass[k] * g)
        .sum()
}

/// Exact small-deflection answer of the lumped chain (the model of
/// `crate::bonds::discrete_cantilever`: rigid spheres at spacing `l` joined at the
/// bond midpoints by a bending spring `k_bending` and a shear spring `k_shear`) on simple
/// supports at spheres 0 and n = `loads.len() − 1` under transverse point loads `loads[k]`
/// (the loads on the two support spheres go straight into the supports). Returns the
/// deflections `y_k` (y_0 = y_n = 0), in the direction of positive loads.
///
/// Superposition: the cantilever answer clamped at sphere 0 for the loads plus the reaction
/// at sphere n (moment balance about sphere 0), then the rigid rotation about sphere 0 that
/// brings sphere n back to zero.
///
/// ```
/// use validation::cross::common::discrete_simply_supported;
/// // 31 spheres of radius 1 (l = 2), E = 1, ν = 0.3, unit loads: midspan within 1e-4 of
/// // 5 q L⁴ / (384 E I), q = P / l.
/// let (r, e, g) = (1.0_f64, 1.0, 1.0 / 2.6);
/// let (a, i) = (std::f64::consts::PI * r * r, std::f64::consts::PI * r.powi(4) / 4.0);
/// let l = 2.0 * r;
/// let y = discrete_simply_supported(l, e * i / l, g * a / l, &[1.0; 31]);
/// let big_l = 30.0 * l;
/// let continuum = 5.0 * (1.0 / l) * big_l.powi(4) / (384.0 * e * i);
/// assert!((y[15] / continuum - 1.0).abs() < 1e-4);
/// assert!(y[0] == 0.0 && y[30].abs() < 1e-9 * y[15]);
/// ```
pub fn discrete_simply_supported(l: f64, k_bending: f64, k_shear: f64, loads: &[f64]) -> Vec<f64> {
    let n = loads.len() - 1;
    let reaction: f64 = (0..=n).map(|j| loads[j] * j as f64).sum::<f64>() / n as f64;
    let mut p = loads.to_vec();
    p[n] -= reaction;
    let (y, _, _) = discrete_cantilever(l, k_bending, k_shear, &p);
    let theta0 = -y[n] / (n as f64 * l);
    y.iter()
        .enumerate()
        .map(|(k, yk)| yk + theta0 * k as f64 * l)
        .collect()
}

/// Exact prop reaction of the lumped chain clamped at sphere 0 (position and rotation held)
/// and propped at sphere n = `loads.len() − 1` (deflection zero there), under transverse
/// loads `loads[k]` (same model as [`discrete_simply_supported`]): `R = y_n(P) / y_n(e_n)`
/// with `y_n` the cantilever tip deflection, by linearity. Positive along the loads.
pub fn discrete_propped_reaction(l: f64, k_bending: f64, k_shear: f64, loads: &[f64]) -> f64 {
    let n = loads.len() - 1;
    let (y, _, _) = discrete_cantilever(l, k_bending, k_shear, loads);
    let mut unit = vec![0.0; n + 1];
    unit[n] = 1.0;
    let (yu, _, _) = discrete_cantilever(l, k_bending, k_shear, &unit);
    y[n] / yu[n]
}

/// The frictionless contact material of the X1 and X3 rods and walls (E = 10 MPa, ν = 0.3,
/// e = 0.5).
pub fn frictionless_contact() -> contact_hertz::Material {
    contact_hertz::Material {
        youngs_modulus: 1e7,
        poisson_ratio: 0.3,
        restitution: 0.5,
        friction: 0.0,
        rolling_friction: 0.0,
    }
}

/// Span `L = (N − 1) l_b` of a straight chain of `spheres` spheres of `radius` (m).
pub fn chain_span(spheres: usize, radius: f64) -> f64 {
    (spheres - 1) as f64 * 2.0 * radius
}

/// Own-weight load per length `q = m_p g / l_b` of a rod of spheres of `radius` and `density`
/// (N/m).
pub fn weight_per_length(radius: f64, density: f64) -> f64 {
    sphere_mass(radius, density) * G / (2.0 * radius)
}

/// The X1 / X3 beam material: bond modulus `modulus`, ν = 0.3, β = 0.3, `density`, the
/// [`frictionless_contact`].
pub fn beam_material(modulus: f64, density: f64) -> RodMaterial {
    RodMaterial {
        bond_youngs_modulus: modulus,
        poisson_ratio: 0.3,
        density,
        bond_damping: 0.3,
        contact: frictionless_contact(),
        breakage: None,
    }
}

/// The X1 / X3 system: a rod of `material` (`spheres` of `radius`, the spheres `clamped` held)
/// at rest along x from `(0, 0, radius)`, under gravity, on `walls` of the rod's contact
/// material, Δt = 0.9 × the reported limit.
pub fn beam_on_walls(
    material: RodMaterial,
    spheres: usize,
    radius: f64,
    clamped: Vec<usize>,
    walls: Geometry,
) -> Result<DemSystem, DemError> {
    let start = DVec3::new(0.0, 0.0, radius);
    let rods = [rod_spec(
        radius,
        start,
        DVec3::X,
        spheres,
        DVec3::ZERO,
        clamped,
    )];
    let report = estimate_time_step(&[material], &rods, &[])?;
    let config = DemConfig {
        domain_min: DVec3::new(-0.01, -0.01, -0.01),
        domain_max: DVec3::new(chain_span(spheres, radius) + 0.01, 0.01, 0.01),
        gravity: DVec3::new(0.0, 0.0, -G),
        dt: 0.9 * report.limit,
        allow_unstable_dt: false,
        skin: 0.4 * radius,
        walls,
        wall_material: material.contact,
        contacts: true,
        max_speed: None,
        pair_history: Default::default(),
    };
    DemSystem::new(config, vec![material], &rods, &[])
}
