//! Determinism of the full system (bonds + contacts + walls + gravity): bitwise identical
//! trajectories for 1 and 2 rayon threads, and for a permuted sphere storage.

use dem_bonds::{DemConfig, DemSystem, RodMaterial, RodSpec, estimate_time_step};
use geometry::{FreeSide, Geometry, Shape, Wall};
use glam::DVec3;
use validation::bonds::rod_spec;

const R: f64 = 1e-3;

/// The rod material of the pile (the same as the end-to-end determinism case X5).
fn material() -> RodMaterial {
    validation::cross::x5_determinism::material()
}

/// `layers` × 12 rods of 20 spheres in crossed layers just above each other and a plate,
/// falling and colliding (rods touch rods and the box within a few hundred steps).
fn pile(layers: usize) -> DemSystem {
    let per_layer = 12;
    let n = 20;
    let span = 2.0 * R * (n - 1) as f64;
    let mut rods = Vec::new();
    for l in 0..layers {
        let z = R + l as f64 * 2.05 * R;
        for k in 0..per_layer {
            let across = -0.5 * span + (k as f64 + 0.5) * span / per_layer as f64;
            let (start, dir) = if l % 2 == 0 {
                (DVec3::new(-0.5 * span, across, z), DVec3::X)
            } else {
                (DVec3::new(across, -0.5 * span, z), DVec3::Y)
            };
            let velocity = DVec3::new(0.0, 0.0, -0.2);
            rods.push(RodSpec {
                angular_velocity: DVec3::new(0.0, 0.0, if k % 2 == 0 { 3.0 } else { -3.0 }),
                ..rod_spec(R, start, dir, n, velocity, vec![])
            });
        }
    }
    let report = estimate_time_step(&[material()], &rods, &[]).unwrap();
    let half = 0.5 * span + 2.0 * R;
    let config = DemConfig {
        domain_min: DVec3::new(-half, -half, -0.001),
        domain_max: DVec3::new(half, half, 0.1),
        gravity: DVec3::new(0.0, 0.0, -9.81),
        dt: 0.9 * report.limit,
        allow_unstable_dt: false,
        skin: 0.4 * R,
        walls: Geometry {
            walls: vec![Wall::new(
                "box",
                Shape::Box {
                    min: DVec3::new(-half, -half, -1e-9),
                    max: DVec3::new(half, half, 0.1),
                    free: FreeSide::Inside,
                },
            )],
        },
        wall_material: material().contact,
        contacts: true,
        max_speed: None,
        pair_history: Default::default(),
    };
    DemSystem::new(config, vec![material()], &rods, &[]).unwrap()
}

fn bits(v: &[DVec3]) -> Vec<[u64; 3]> {
    v.iter().map(|x| x.to_array().map(f64::to_bits)).collect()
}

fn run_in_pool(threads: usize, sys: &mut DemSystem, steps: u64) -> usize {
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(threads)
        .build()
        .unwrap();
    let mut max_pairs = 0;
    pool.install(|| {
        for _ in 0..steps / 10 {
            let st = sys.advance(10).unwrap();
            max_pairs = max_pairs.max(st.contacts.unwrap().pair_contacts);
        }
    });
    max_pairs
}

/// 3600 spheres (above the parallel threshold of every loop): 1 vs 2 threads, bitwise.
#[test]
fn one_and_two_threads_give_bitwise_identical_trajectories() {
    let mut a = pile(15);
    let mut b = a.clone();
    assert!(a.spheres().len() >= 3000);
    let pairs = run_in_pool(1, &mut a, 400);
    run_in_pool(2, &mut b, 400);
    assert!(
        pairs > 100,
        "the pile should be in contact (max pair contacts {pairs})"
    );
    let (sa, sb) = (a.spheres(), b.spheres());
    assert!(
        bits(&sa.position) == bits(&sb.position),
        "positions differ between 1 and 2 threads"
    );
    assert!(
        bits(&sa.velocity) == bits(&sb.velocity),
        "velocities differ"
    );
    assert!(
        bits(&sa.omega) == bits(&sb.omega),
        "angular velocities differ"
    );
    assert!(bits(&sa.force) == bits(&sb.force), "forces differ");
}

/// A reversed storage order gives the same trajectory by id, with contacts, bitwise.
#[test]
fn permuted_storage_gives_the_same_trajectory_with_contacts() {
    let mut a = pile(3);
    let mut b = a.clone();
    let n = b.spheres().len();
    let order: Vec<usize> = (0..n).rev().collect();
    b.reorder(&order).unwrap();
    let pairs = run_in_pool(1, &mut a, 600);
    run_in_pool(1, &mut b, 600);
    assert!(
        pairs > 20,
        "rods should be in contact (max pair contacts {pairs})"
    );
    for id in 0..n as u64 {
        let (ia, ib) = (a.index_of(id).unwrap(), b.index_of(id).unwrap());
        let (x, y) = (a.spheres().position[ia], b.spheres().position[ib]);
        assert!(
            x.to_array().map(f64::to_bits) == y.to_array().map(f64::to_bits),
            "sphere {id}: {x} vs {y} (|diff| {:e})",
            (x - y).length()
        );
    }
}
