//! X2: a rod dropped onto a plane comes to rest on its Hertz contacts.
//!
//! # Set-up
//!
//! A straight rod of N = 20 spheres (r_p = 1 mm, ρ_p = 2500 kg/m³, E_b = 100 MPa, β = 0.3;
//! contact E = 10 MPa, ν = 0.3, e = 0.3, μ = 0.3, μ_r = 0) is released at rest 1 mm above a
//! `geometry::Shape::Plane` (z = 0, normal +z, wall material E = 100 MPa, ν = 0.25, e = 0.3,
//! μ = 0.3: unlike materials, so E* mixes both), tilted in the x–z plane (its upper end
//! 3 mm higher), under gravity −z. The low end lands first, the rod slaps down, bounces and
//! slides a little; after 0.5 s it lies at rest.
//!
//! # References
//!
//! * Each interior sphere's overlap with the plane (`r_p − z`) against the static Hertz
//!   overlap under its own weight, `δ = (3 m_p g / (4 E* √r_p))^(2/3)`,
//!   `1/E* = (1 − ν²)/E + (1 − ν_w²)/E_w` (contact-hertz, LIGGGHTS `createYeff`), 2 %. A
//!   straight rod on a plane carries its weight sphere by sphere; what friction locks in from
//!   the tilted landing (residual bending held by sticking contacts, which shifts ≈ 1 % of the
//!   weight between spheres here) is the only departure.
//! * The same drop on a frictionless plane (μ = 0 for rod and plane): nothing can hold a
//!   residual bending, so each interior sphere must match the Hertz overlap to 1e-4.
//! * The mean overlap of all spheres, 2 %.
//! * Kinetic energy (translational + rotational) at the end below 1e-6 of the potential
//!   energy released, `Σ m_p g (z_start − z_end)`.
//! * Every sphere in contact with the plane, no sphere–sphere contact (bonded neighbours are
//!   excluded).
//!
//! Measured (two drops of 0.5 s, 3 s): worst interior sphere +1.13 % (sphere 11) with friction,
//! 4e-6 without; mean overlap −1.0e-5; kinetic / released energy 6e-27 (the rod is at rest to
//! round-off).

use crate::bonds::rod_spec;
use crate::{Check, Tolerance};
use dem_bonds::{DemConfig, DemError, DemSystem, RodMaterial, estimate_time_step};
use geometry::{Geometry, Shape, Wall};
use glam::DVec3;

use crate::cross::common::{G, failed, hertz_overlap, sphere_mass};

/// Case name.
pub const CASE: &str = "X2 rod dropped on a plane";
/// Number of spheres N.
pub const SPHERES: usize = 20;
/// Sphere radius (m).
pub const RADIUS: f64 = 1e-3;
/// Sphere density (kg/m³).
pub const DENSITY: f64 = 2500.0;
/// Simulated time (s).
pub const DURATION: f64 = 0.5;

/// Contact material of the rod's spheres.
pub fn rod_contact(friction: f64) -> contact_hertz::Material {
    contact_hertz::Material {
        youngs_modulus: 1e7,
        poisson_ratio: 0.3,
        restitution: 0.3,
        friction,
        rolling_friction: 0.0,
    }
}

/// Contact material of the plane.
pub fn plane_contact(friction: f64) -> contact_hertz::Material {
    contact_hertz::Material {
        youngs_modulus: 1e8,
        poisson_ratio: 0.25,
        restitution: 0.3,
        friction,
        rolling_friction: 0.0,
    }
}

/// The rod material.
pub fn material(friction: f64) -> RodMaterial {
    RodMaterial {
        bond_youngs_modulus: 1e8,
        poisson_ratio: 0.3,
        density: DENSITY,
        bond_damping: 0.3,
        contact: rod_contact(friction),
        breakage: None,
    }
}

/// The tilted rod above the plane (low end 1 mm above it, high end `rise` higher).
pub fn build(friction: f64, rise: f64) -> Result<DemSystem, DemError> {
    let length = 2.0 * RADIUS * (SPHERES - 1) as f64;
    let start = DVec3::new(-0.5 * length, 0.0, RADIUS + 1e-3);
    let direction = DVec3::new(length, 0.0, rise);
    let rods = [rod_spec(
        RADIUS,
        start,
        direction,
        SPHERES,
        DVec3::ZERO,
        vec![],
    )];
    let report = estimate_time_step(&[material(friction)], &rods, &[])?;
    let config = DemConfig {
        domain_min: DVec3::new(-0.05, -0.05, -0.01),
        domain_max: DVec3::new(0.05, 0.05, 0.05),
        gravity: DVec3::new(0.0, 0.0, -G),
        dt: 0.9 * report.limit,
        allow_unstable_dt: false,
        skin: 0.4 * RADIUS,
        walls: Geometry {
            walls: vec![Wall::new(
                "plane",
                Shape::Plane {
                    point: DVec3::ZERO,
                    normal: DVec3::Z,
                },
            )],
        },
        wall_material: plane_contact(friction),
        contacts: true,
        max_speed: None,
        pair_history: Default::default(),
    };
    DemSystem::new(config, vec![material(friction)], &rods, &[])
}

/// Outcome of a drop.
#[derive(Debug, Clone)]
pub struct Drop {
    /// Overlap `r_p − z` of each sphere at the end, by id (m).
    pub overlaps: Vec<f64>,
    /// Kinetic energy at the end (J).
    pub kinetic: f64,
    /// Potential energy released (J).
    pub released: f64,
    /// Sphere–wall contacts at the end.
    pub wall_contacts: usize,
    /// Largest number of sphere–sphere contacts seen.
    pub max_pair_contacts: usize,
}

/// Drops the rod and runs for [`DURATION`].
pub fn run(friction: f64, rise: f64) -> Result<Drop, DemError> {
    let mut sys = build(friction, rise)?;
    let e0 = sys.energy().gravitational;
    let steps = (DURATION / sys.dt()).ceil() as u64;
    let mut max_pairs = 0;
    let mut left = steps;
    while left > 0 {
        let chunk = left.min(1000);
        let st = sys.advance(chunk)?;
        max_pairs = max_pairs.max(st.contacts.map_or(0, |c| c.pair_contacts));
        left -= chunk;
    }
    let e = sys.energy();
    let s = sys.spheres();
    let overlaps = (0..SPHERES as u64)
        .map(|id| RADIUS - s.position[sys.index_of(id).unwrap_or(id as usize)].z)
        .collect();
    Ok(Drop {
        overlaps,
        kinetic: e.kinetic(),
        released: e0 - e.gravitational,
        wall_contacts: sys.contact_stats().map_or(0, |c| c.wall_contacts),
        max_pair_contacts: max_pairs,
    })
}

/// Index of the interior sphere (1 … N − 2) whose overlap is farthest from `delta`.
pub fn worst_interior(overlaps: &[f64], delta: f64) -> usize {
    let mut worst = (f64::NEG_INFINITY, 1);
    for (k, d) in overlaps.iter().enumerate().take(overlaps.len() - 1).skip(1) {
        let err = (d - delta).abs();
        if err.is_nan() || err > worst.0 {
            worst = (if err.is_nan() { f64::INFINITY } else { err }, k);
        }
    }
    worst.1
}

/// X2 checks (module docs).
pub fn x2_rod_dropped_on_a_plane() -> Vec<Check> {
    let m = sphere_mass(RADIUS, DENSITY);
    let e_star = contact_hertz::effective_youngs_modulus(&rod_contact(0.3), &plane_contact(0.3));
    let delta = hertz_overlap(m * G, e_star, RADIUS);
    let d = match run(0.3, 3e-3) {
        Ok(d) => d,
        Err(e) => return failed(CASE, "sphere-plane overlap (m)", delta, &e),
    };
    let mut out = Vec::new();
    let worst_k = worst_interior(&d.overlaps, delta);
    out.push(Check::new(
        CASE,
        format!(
            "interior sphere overlap (m) vs (3 m g/(4 E* sqrt r))^(2/3), worst sphere ({worst_k})"
        ),
        delta,
        d.overlaps[worst_k],
        Tolerance::Relative(0.02),
    ));
    match run(0.0, 3e-3) {
        Ok(f) => {
            let worst_k = worst_interior(&f.overlaps, delta);
            out.push(Check::new(
                CASE,
                format!("frictionless: interior sphere overlap (m) vs Hertz, worst ({worst_k})"),
                delta,
                f.overlaps[worst_k],
                Tolerance::Relative(1e-4),
            ));
        }
        Err(e) => out.extend(failed(CASE, "frictionless drop: overlap (m)", delta, &e)),
    }
    out.push(Check::new(
        CASE,
        "mean sphere-plane overlap (m) vs Hertz",
        delta,
        d.overlaps.iter().sum::<f64>() / SPHERES as f64,
        Tolerance::Relative(0.02),
    ));
    out.push(Check::new(
        CASE,
        "kinetic energy at rest / potential energy released",
        1e-6,
        d.kinetic / d.released,
        Tolerance::AtMost,
    ));
    out.push(Check::new(
        CASE,
        "sphere-plane contacts at rest",
        SPHERES as f64,
        d.wall_contacts as f64,
        Tolerance::Absolute(0.0),
    ));
    out.push(Check::new(
        CASE,
        "largest number of sphere-sphere contacts (bonded pairs excluded)",
        0.0,
        d.max_pair_contacts as f64,
        Tolerance::AtMost,
    ));
    out
}
