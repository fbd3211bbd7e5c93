//! The DEM system with D2's contact model: a rod dropped onto a plate comes to rest at the
//! Hertz rest height, and bonded neighbours never contact each other.

use dem_bonds::{DemConfig, DemSystem, RodMaterial, estimate_time_step};
use geometry::{Geometry, Shape, Wall};
use glam::DVec3;
use validation::bonds::rod_spec;
use validation::{Check, Tolerance, assert_checks};

const R: f64 = 1e-3;

fn contact() -> contact_hertz::Material {
    contact_hertz::Material {
        youngs_modulus: 1e7,
        poisson_ratio: 0.3,
        restitution: 0.3,
        friction: 0.5,
        rolling_friction: 0.1,
    }
}

fn material() -> RodMaterial {
    RodMaterial {
        bond_youngs_modulus: 1e7,
        poisson_ratio: 0.3,
        density: 2500.0,
        bond_damping: 0.3,
        contact: contact(),
        breakage: None,
    }
}

fn plate_config(dt: f64, gravity: DVec3) -> DemConfig {
    DemConfig {
        domain_min: DVec3::new(-0.05, -0.05, -0.01),
        domain_max: DVec3::new(0.05, 0.05, 0.05),
        gravity,
        dt,
        allow_unstable_dt: false,
        skin: 0.4 * R,
        walls: Geometry {
            walls: vec![Wall::new(
                "plate",
                Shape::Plane {
                    point: DVec3::ZERO,
                    normal: DVec3::Z,
                },
            )],
        },
        wall_material: contact(),
        contacts: true,
        max_speed: None,
        pair_history: Default::default(),
    }
}

/// A rod of 10 spheres (r = 1 mm) released 4–5 mm above a plate, slightly tilted, under
/// gravity: after 0.4 s it lies still on the plate (all speeds < 1e-5 m/s) and its spheres
/// rest at the Hertz sphere–plane overlap of their own weight, `δ = (3 m g / (4 E* √r))^(2/3)`,
/// `E* = E / (2 (1 − ν²))` (same material for rod and plate), i.e. at height `r − δ`: the mean
/// overlap within 2 %; individual spheres within 10 % (friction locks in a slight residual
/// bending from the tilted impact, which shifts a few per cent of the weight between spheres).
#[test]
fn rod_dropped_on_a_plate_comes_to_rest_at_the_hertz_height() {
    let n = 10;
    let start = DVec3::new(-0.009, 0.0, R + 0.005);
    let dir = DVec3::new(2.0 * R * (n - 1) as f64, 0.0, -0.001).normalize();
    let rods = [rod_spec(R, start, dir, n, DVec3::ZERO, vec![])];
    let g = 9.81;
    let report = estimate_time_step(&[material()], &rods, &[]).unwrap();
    let dt = 0.9 * report.limit;
    let mut sys = DemSystem::new(
        plate_config(dt, DVec3::new(0.0, 0.0, -g)),
        vec![material()],
        &rods,
        &[],
    )
    .unwrap();
    let steps = (0.4 / dt) as u64;
    sys.advance(steps).unwrap();

    let s = sys.spheres();
    let m = s.mass[0];
    let e_star = contact().youngs_modulus / (2.0 * (1.0 - 0.3 * 0.3));
    let delta = (3.0 * m * g / (4.0 * e_star * R.sqrt())).powf(2.0 / 3.0);
    let overlaps: Vec<f64> = s.position.iter().map(|x| R - x.z).collect();
    let mean = overlaps.iter().sum::<f64>() / n as f64;
    let worst = overlaps
        .iter()
        .map(|d| (d - delta).abs() / delta)
        .fold(0.0, f64::max);
    let vmax = s
        .velocity
        .iter()
        .zip(&s.omega)
        .map(|(v, w)| v.length().max(w.length() * R))
        .fold(0.0, f64::max);
    let stats = sys.contact_stats().expect("contacts on");
    assert_checks(&[
        Check::new(
            "rod drop on plate",
            "mean sphere-plate overlap (m) vs Hertz (3 m g/(4 E* sqrt r))^(2/3)",
            delta,
            mean,
            Tolerance::Relative(0.02),
        ),
        Check::new(
            "rod drop on plate",
            "max over spheres of |overlap - delta|/delta",
            0.0,
            worst,
            Tolerance::Absolute(0.10),
        ),
        Check::new(
            "rod drop on plate",
            "max sphere speed at rest (m/s), incl. |omega| r",
            1e-5,
            vmax,
            Tolerance::AtMost,
        ),
        Check::new(
            "rod drop on plate",
            "sphere-wall contacts at rest",
            n as f64,
            stats.wall_contacts as f64,
            Tolerance::Absolute(0.0),
        ),
        Check::new(
            "rod drop on plate",
            "sphere-sphere contacts (bonded pairs are excluded)",
            0.0,
            stats.pair_contacts as f64,
            Tolerance::Absolute(0.0),
        ),
    ]);
}

/// An axially compressed rod: its bonded neighbours are closer than 2 r but produce no
/// contact (they are excluded), so the shortening is the bonds' alone: `(N−1) F / K_n`.
#[test]
fn compressed_rod_has_no_contacts_between_bonded_neighbours() {
    let n = 6;
    let start = DVec3::new(0.0, 0.0, 0.01);
    let rods = [rod_spec(R, start, DVec3::X, n, DVec3::ZERO, vec![0])];
    let report = estimate_time_step(&[material()], &rods, &[]).unwrap();
    let mut sys = DemSystem::new(
        plate_config(0.9 * report.limit, DVec3::ZERO),
        vec![material()],
        &rods,
        &[],
    )
    .unwrap();
    let k_n = sys.bonds()[0].params.k_normal;
    let f = 0.01 * k_n * R; // 1 % strain
    let mut load = vec![DVec3::ZERO; n];
    load[n - 1] = DVec3::new(-f, 0.0, 0.0);
    let x0 = sys.spheres().position[n - 1].x;
    sys.set_external_loads(&load, &vec![DVec3::ZERO; n])
        .unwrap();
    // Bond damping (β = 0.3) settles the axial modes.
    sys.advance(20_000).unwrap();
    let shortening = x0 - sys.spheres().position[n - 1].x;
    let stats = sys.contact_stats().unwrap();
    let min_gap = sys
        .bonds()
        .iter()
        .map(|b| b.loads.length)
        .fold(f64::INFINITY, f64::min);
    assert!(
        min_gap < 2.0 * R,
        "bonds should be compressed: min length {min_gap}"
    );
    assert_checks(&[
        Check::new(
            "bonded exclusion",
            "axial shortening (m) vs (N-1) F/K_n",
            (n - 1) as f64 * f / k_n,
            shortening,
            Tolerance::Relative(1e-3),
        ),
        Check::new(
            "bonded exclusion",
            "sphere-sphere contacts",
            0.0,
            stats.pair_contacts as f64,
            Tolerance::Absolute(0.0),
        ),
    ]);
}
