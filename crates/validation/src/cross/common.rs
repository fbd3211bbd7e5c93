//! Shared set-up and closed-form helpers of the end-to-end cases: Hertz statics against a
//! wall, the lumped-chain beam references, the total contact force on the spheres and a
//! failure row for a run that errors.

use crate::bonds::discrete_cantilever;
use crate::{Check, Tolerance};
use dem_bonds::{DemError, DemSystem};
use glam::DVec3;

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

/// The single row reported when a case's run stops with an error: measured NaN, so it fails
/// and the message carries the error.
pub fn failed(case: &str, quantity: &str, reference: f64, e: &DemError) -> Vec<Check> {
    vec![Check::new(
        case,
        format!("{quantity} — run failed: {e}"),
        reference,
        f64::NAN,
        Tolerance::Relative(0.0),
    )]
}
