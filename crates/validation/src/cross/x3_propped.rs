//! X3: a propped cantilever — a rod clamped horizontally at one end, its other end resting on
//! a block.
//!
//! # Set-up
//!
//! A straight rod of N = 21 spheres (r_p = 0.5 mm, ρ_p = 1200 kg/m³, β = 0.3) along x, sphere 0
//! clamped (translation and rotation held), the tip sphere n = N − 1 resting on the top face
//! of a solid block (`geometry::Shape::Box`, free `Outside`) that spans only
//! `x ∈ [x_n − r_p, x_n + 2 r_p]` (so that sphere n − 1 cannot reach its edge), started
//! straight, at rest, touching the block (zero overlap), gravity −z. The contact is
//! frictionless (μ = μ_r = 0): a sticking tip would add an axial force at the lever r_p and
//! shift the reaction by ≈ 1.5 μ r_p / L (2 % at μ = 0.5). E_b is chosen for a largest
//! deflection `q L⁴ / (185 E_b I)` of 0.5 % of L. The rod relaxes as in X1 (bond damping,
//! contact damping and the vanishing drag of [`crate::bonds::relax`]).
//!
//! # References
//!
//! Span L = n l_b from the clamped sphere's centre to the prop, which sits under the tip
//! sphere's centre; q = m_p g / l_b. The lumped loads are the trapezoid rule of q on L plus
//! the outer half of the tip sphere, m_p g / 2, which stands directly on the prop. So the
//! block's reaction is
//!
//! * `R = 3 q L / 8 + m_p g / 2` (Euler–Bernoulli propped cantilever), 3 %;
//! * the exact lumped chain ([`crate::cross::common::discrete_propped_reaction`]; +0.1 % from the
//!   continuum at N = 21), 0.2 %.
//!
//! The reaction is measured as the resultant of the wall contact forces on the rod,
//! `Σ_k (F_k − m_k g)` over all spheres (bond forces cancel pairwise;
//! [`crate::cross::common::wall_force_resultant`]), which at rest equals the clamp's complement; the
//! same force from the tip's Hertz overlap with the block top, `(4/3) E* √r_p δ^(3/2)`, must
//! agree with it to 1e-6 (the contact law through the geometry crate's distance; at rest the
//! contact damping force vanishes).
//!
//! Measured (17 500 steps, 0.2 s): R = 4.93502e-5 N against 4.93104e-5 N (continuum,
//! +8.1e-4) and 4.93581e-5 N (chain, −1.6e-4); Hertz of the overlap 7e-12 from it; horizontal
//! wall force exactly 0; one wall contact; residual 1.5e-9.

use crate::bonds::{Relaxation, relax, residual_row};
use crate::{Check, Tolerance};
use dem_bonds::{DemError, DemSystem, RodMaterial};
use geometry::{FreeSide, Geometry, Shape, Wall};
use glam::DVec3;

use crate::cross::common::{
    G, area_moment, beam_material, beam_on_walls, chain_span, discrete_propped_reaction, failed,
    frictionless_contact, hertz_force, sphere_mass, wall_force_resultant, weight_per_length,
};

/// Case name.
pub const CASE: &str = "X3 propped cantilever on a block";
/// Number of spheres N.
pub const SPHERES: usize = 21;
/// Sphere radius r_p (m).
pub const RADIUS: f64 = 0.5e-3;
/// Sphere density (kg/m³).
pub const DENSITY: f64 = 1200.0;
/// Largest deflection over span.
pub const DEFLECTION_RATIO: f64 = 0.005;

/// Span L = (N − 1) l_b (m).
pub fn span() -> f64 {
    chain_span(SPHERES, RADIUS)
}

/// Load per length q = m_p g / l_b (N/m).
pub fn load_per_length() -> f64 {
    weight_per_length(RADIUS, DENSITY)
}

/// Bond modulus giving q L⁴ / (185 E I) = [`DEFLECTION_RATIO`] L.
pub fn bond_modulus() -> f64 {
    load_per_length() * span().powi(3) / (185.0 * area_moment(RADIUS) * DEFLECTION_RATIO)
}

/// The rod material (β = 0.3).
pub fn material() -> RodMaterial {
    beam_material(bond_modulus(), DENSITY)
}

/// The block under the tip: top face at z = 0.
pub fn block() -> Geometry {
    let x = span();
    Geometry {
        walls: vec![Wall::new(
            "block",
            Shape::Box {
                min: DVec3::new(x - RADIUS, -2.0 * RADIUS, -4.0 * RADIUS),
                max: DVec3::new(x + 2.0 * RADIUS, 2.0 * RADIUS, 0.0),
                free: FreeSide::Outside,
            },
        )],
    }
}

/// The system: rod clamped at sphere 0, tip touching the block, Δt = 0.9 × the limit.
pub fn build() -> Result<DemSystem, DemError> {
    beam_on_walls(material(), SPHERES, RADIUS, vec![0], block())
}

/// Runs the relaxation (measured quantity: the wall force resultant's z component).
pub fn run() -> Result<(Relaxation, DemSystem), DemError> {
    let mut sys = build()?;
    let n = sys.spheres().len();
    let m = sphere_mass(RADIUS, DENSITY);
    let ei = bond_modulus() * area_moment(RADIUS);
    // First mode of the clamped–pinned beam: β L = 3.9266.
    let omega1 = (3.9266 / span()).powi(2) * (ei / (m / (2.0 * RADIUS))).sqrt();
    let zero = vec![DVec3::ZERO; n];
    let r = relax(
        &mut sys,
        &zero,
        &zero,
        2.0 * omega1,
        m * G,
        |s| wall_force_resultant(s).z,
        400_000,
    )?;
    Ok((r, sys))
}

/// X3 checks (module docs).
pub fn x3_propped_cantilever() -> Vec<Check> {
    let l = 2.0 * RADIUS;
    let m = sphere_mass(RADIUS, DENSITY);
    let continuum = 3.0 * load_per_length() * span() / 8.0 + 0.5 * m * G;
    let (relaxation, sys) = match run() {
        Ok(x) => x,
        Err(e) => return failed(CASE, "prop reaction (N)", continuum, &e),
    };
    let p = &sys.bonds()[0].params;
    let mut loads = vec![m * G; SPHERES];
    loads[0] = 0.0;
    let discrete = discrete_propped_reaction(l, p.k_bending, p.k_shear, &loads);
    let tip = sys.spheres().position[sys.index_of((SPHERES - 1) as u64).unwrap_or(SPHERES - 1)];
    let overlap = RADIUS - sys.config().walls.signed_distance(tip);
    let e_star =
        contact_hertz::effective_youngs_modulus(&frictionless_contact(), &frictionless_contact());
    let resultant = wall_force_resultant(&sys);
    let stats = sys.contact_stats().unwrap_or_default();
    vec![
        Check::new(
            CASE,
            "prop reaction (N), wall force on the rod, vs 3 q L/8 + m g/2",
            continuum,
            relaxation.value,
            Tolerance::Relative(0.03),
        ),
        Check::new(
            CASE,
            "prop reaction (N) vs exact lumped chain",
            discrete,
            relaxation.value,
            Tolerance::Relative(0.002),
        ),
        Check::new(
            CASE,
            "tip Hertz force (4/3) E* sqrt(r) delta^1.5 of its overlap (N) vs the wall force",
            relaxation.value,
            hertz_force(overlap, e_star, RADIUS),
            Tolerance::Relative(1e-6),
        ),
        Check::new(
            CASE,
            "horizontal wall force |F_x, F_y| (N) (frictionless flat top)",
            0.0,
            resultant.truncate().length(),
            Tolerance::Absolute(1e-9 * continuum),
        ),
        Check::new(
            CASE,
            "sphere-wall contacts at rest (the tip only)",
            1.0,
            stats.wall_contacts as f64,
            Tolerance::Absolute(0.0),
        ),
        residual_row(CASE, &relaxation, "(m g)"),
    ]
}
