//! X1: a rod resting across two cylindrical posts under gravity — the simply supported beam.
//!
//! # Set-up
//!
//! A straight rod of N = 31 spheres (r_p = 0.5 mm, ρ_p = 1200 kg/m³, l_b = 2 r_p) along x lies
//! on two posts (`geometry::Shape::Cylinder`, axis along y, radius 2 mm, free `Outside`)
//! directly under its end spheres 0 and n = N − 1, started straight, at rest and touching
//! them (zero overlap), gravity −z. The contact is frictionless (μ = μ_r = 0 for rod and
//! posts): the supports are then ideal rollers whose reaction passes through the support
//! sphere's centre (a sticking contact at the bottom pole would add an axial force with the
//! lever r_p, changing the midspan moment by ≈ 4 μ r_p / L — 3 % at μ = 0.5). E_b is chosen
//! for δ/L = 0.01 (small deflection).
//!
//! The rod relaxes under bond damping (β = 0.3), Hertz contact damping (e = 0.5) and the
//! mass-proportional drag of [`crate::bonds::relax`] (rate 2 ω₁, ω₁ the first
//! bending mode of the span; it vanishes at rest, so it does not change the answer) until the
//! out-of-balance force is below 1e-7 m_p g.
//!
//! # References
//!
//! Span L = n l_b (between the support contact points, which sit under the support sphere
//! centres), q = m_p g / l_b. The interior spheres carry q l_b each and the support spheres'
//! weight goes straight into the posts: the trapezoid lumping of q on L. The midspan sag
//! relative to the two support spheres (which cancels the Hertz settlement of the supports)
//! is compared with
//!
//! * Euler–Bernoulli `5 q L⁴ / (384 E_b I)`, 3 %;
//! * the exact lumped chain ([`crate::cross::common::discrete_simply_supported`]; it differs from
//!   the continuum by −4e-5 at N = 31: the trapezoid lumping (−1.8e-3) and the shear term
//!   (+1.7e-3) nearly cancel), 0.2 % (what remains: geometric nonlinearity O((δ/L)²), the
//!   support spheres sliding on the curved posts, the relaxation residual);
//!
//! and each support's contact force, `F = (4/3) E* √r_p δ^(3/2)` from the overlap measured
//! with `geometry` (distance of the sphere centre to the post surface), against the statics
//! `N m_p g / 2` (symmetry), 1e-4; plus the relaxation residual.
//!
//! Measured (29 500 steps, 0.4 s): sag 2.99856e-4 m against 3.00000e-4 m (continuum,
//! −4.8e-4) and 2.99987e-4 m (chain, −4.4e-4); support forces +1.1e-6 from N m_p g / 2;
//! residual 3.4e-9.

use crate::bonds::{Relaxation, relax, residual_row};
use crate::{Check, Tolerance};
use dem_bonds::{DemError, DemSystem, RodMaterial};
use geometry::{FreeSide, Geometry, Shape, Wall};
use glam::DVec3;

use crate::cross::common::{
    G, area_moment, beam_material, beam_on_walls, chain_span, discrete_simply_supported, failed,
    frictionless_contact, hertz_force, sphere_mass, weight_per_length,
};

/// Case name.
pub const CASE: &str = "X1 rod on two posts";
/// Number of spheres N.
pub const SPHERES: usize = 31;
/// Sphere radius r_p (m).
pub const RADIUS: f64 = 0.5e-3;
/// Sphere density (kg/m³).
pub const DENSITY: f64 = 1200.0;
/// Post radius (m).
pub const POST_RADIUS: f64 = 2e-3;
/// Target midspan sag over span δ/L.
pub const SAG_RATIO: f64 = 0.01;

/// Span L = (N − 1) l_b (m).
pub fn span() -> f64 {
    chain_span(SPHERES, RADIUS)
}

/// Load per length q = m_p g / l_b (N/m).
pub fn load_per_length() -> f64 {
    weight_per_length(RADIUS, DENSITY)
}

/// Bond modulus giving 5 q L⁴ / (384 E I) = [`SAG_RATIO`] L.
pub fn bond_modulus() -> f64 {
    5.0 * load_per_length() * span().powi(3) / (384.0 * area_moment(RADIUS) * SAG_RATIO)
}

/// The rod material (β = 0.3).
pub fn material() -> RodMaterial {
    beam_material(bond_modulus(), DENSITY)
}

/// The two posts: axes along y under spheres 0 and n, tops at z = 0.
pub fn posts() -> Geometry {
    let post = |name: &str, x: f64| {
        Wall::new(
            name,
            Shape::Cylinder {
                start: DVec3::new(x, -3e-3, -POST_RADIUS),
                end: DVec3::new(x, 3e-3, -POST_RADIUS),
                radius: POST_RADIUS,
                free: FreeSide::Outside,
            },
        )
    };
    Geometry {
        walls: vec![post("post 0", 0.0), post("post n", span())],
    }
}

/// The system: the rod touching both posts at rest, Δt = 0.9 × the reported limit.
pub fn build() -> Result<DemSystem, DemError> {
    beam_on_walls(material(), SPHERES, RADIUS, vec![], posts())
}

/// Midspan sag relative to the two support spheres (m), positive downwards.
pub fn sag(sys: &DemSystem) -> f64 {
    let z = |k: usize| sys.spheres().position[sys.index_of(k as u64).unwrap_or(k)].z;
    0.5 * (z(0) + z(SPHERES - 1)) - z((SPHERES - 1) / 2)
}

/// Runs the relaxation; returns it with the relaxed system.
pub fn run() -> Result<(Relaxation, DemSystem), DemError> {
    let mut sys = build()?;
    let n = sys.spheres().len();
    let m = sphere_mass(RADIUS, DENSITY);
    let ei = bond_modulus() * area_moment(RADIUS);
    let omega1 = (std::f64::consts::PI / span()).powi(2) * (ei / (m / (2.0 * RADIUS))).sqrt();
    let zero = vec![DVec3::ZERO; n];
    let r = relax(&mut sys, &zero, &zero, 2.0 * omega1, m * G, sag, 400_000)?;
    Ok((r, sys))
}

/// X1 checks (module docs).
pub fn x1_rod_on_two_posts() -> Vec<Check> {
    let l = 2.0 * RADIUS;
    let m = sphere_mass(RADIUS, DENSITY);
    let ei = bond_modulus() * area_moment(RADIUS);
    let continuum = 5.0 * load_per_length() * span().powi(4) / (384.0 * ei);
    let (relaxation, sys) = match run() {
        Ok(x) => x,
        Err(e) => return failed(CASE, "midspan sag (m)", continuum, &e),
    };
    let p = &sys.bonds()[0].params;
    let y = discrete_simply_supported(l, p.k_bending, p.k_shear, &vec![m * G; SPHERES]);
    let discrete = y[(SPHERES - 1) / 2];
    let e_star =
        contact_hertz::effective_youngs_modulus(&frictionless_contact(), &frictionless_contact());
    let walls = &sys.config().walls;
    let mut out = vec![
        Check::new(
            CASE,
            "midspan sag rel. to supports (m) vs 5 q L^4/(384 E I)",
            continuum,
            relaxation.value,
            Tolerance::Relative(0.03),
        ),
        Check::new(
            CASE,
            "midspan sag rel. to supports (m) vs exact lumped chain",
            discrete,
            relaxation.value,
            Tolerance::Relative(0.002),
        ),
    ];
    for (wall, k) in [(0usize, 0usize), (1, SPHERES - 1)] {
        let j = sys.index_of(k as u64).unwrap_or(k);
        let x = sys.spheres().position[j];
        let overlap = RADIUS - walls.walls[wall].shape.signed_distance(x);
        out.push(Check::new(
            CASE,
            format!("support force of sphere {k} (N), Hertz of measured overlap vs N m g/2"),
            0.5 * SPHERES as f64 * m * G,
            hertz_force(overlap, e_star, RADIUS),
            Tolerance::Relative(1e-4),
        ));
    }
    out.push(residual_row(CASE, &relaxation, "(m g)"));
    out
}
