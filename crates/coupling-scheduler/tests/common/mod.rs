//! Shared set-up of the coupler's integration tests: DEM systems of free spheres and rods.
#![allow(dead_code)]

use contact_hertz::Material;
use dem_bonds::{Centreline, DemConfig, DemSystem, FreeSphereSpec, RodMaterial, RodSpec};
use glam::DVec3;

/// A soft contact material (E = 1e7 Pa): a Rayleigh step of ~1e-8 s for µm spheres.
pub fn contact() -> Material {
    Material {
        youngs_modulus: 1e7,
        poisson_ratio: 0.3,
        restitution: 0.5,
        friction: 0.3,
        rolling_friction: 0.0,
    }
}

/// A rod material of bond modulus `e_b` and density `rho`.
pub fn material(e_b: f64, rho: f64) -> RodMaterial {
    RodMaterial {
        bond_youngs_modulus: e_b,
        poisson_ratio: 0.3,
        density: rho,
        bond_damping: 0.2,
        contact: contact(),
        breakage: None,
    }
}

/// A DEM system in the box `(lo, hi)` with gravity `g`, at `fraction` of its stable step.
pub fn dem(
    (lo, hi): (DVec3, DVec3),
    g: DVec3,
    materials: Vec<RodMaterial>,
    rods: &[RodSpec],
    free: &[FreeSphereSpec],
    contacts: bool,
    fraction: f64,
) -> DemSystem {
    let report = dem_bonds::estimate_time_step(&materials, rods, free).unwrap();
    let config = DemConfig {
        domain_min: lo,
        domain_max: hi,
        gravity: g,
        dt: fraction * report.limit,
        allow_unstable_dt: false,
        skin: 0.1e-6,
        walls: Default::default(),
        wall_material: contact(),
        contacts,
        max_speed: None,
        pair_history: Default::default(),
    };
    DemSystem::new(config, materials, rods, free).unwrap()
}

/// A free sphere of material 0.
pub fn free(position: DVec3, radius: f64, velocity: DVec3) -> FreeSphereSpec {
    FreeSphereSpec {
        material: 0,
        radius,
        position,
        velocity,
        omega: DVec3::ZERO,
        fixity: Default::default(),
    }
}

/// A straight rod of `n` spheres of radius `a` from `start` along `dir`.
pub fn rod(start: DVec3, dir: DVec3, n: usize, a: f64) -> RodSpec {
    RodSpec {
        material: 0,
        radius: a,
        centreline: Centreline::Straight {
            start,
            direction: dir,
            spheres: n,
        },
        velocity: DVec3::ZERO,
        angular_velocity: DVec3::ZERO,
        clamped: Vec::new(),
    }
}
