//! Bond breakage in the blocked parallel step: 120 rods × 20 spheres (2400 spheres, above the
//! parallel threshold) dropped onto the floor with weak bonds break some bonds, and the
//! trajectories are bitwise identical on 1 and 2 rayon threads (a bond breaking rebuilds the
//! neighbour list mid-step; no contact history may be advanced twice).

use bench_cases::dem::{DECK_RADIUS, deck_config, rods_material};
use dem_bonds::{BondBreakage, DemSystem};
use glam::DVec3;
use validation::bonds::rod_spec;

fn falling_rods() -> DemSystem {
    let r = DECK_RADIUS;
    let mut m = rods_material();
    m.breakage = Some(BondBreakage {
        normal_strength: 2e4,
        shear_strength: 2e4,
    });
    let per_rod = 20;
    let rod_len = 2.0 * r * per_rod as f64;
    let mut rods = Vec::new();
    for k in 0..120 {
        let (layer, row) = (k / 12, k % 12);
        let z = 0.01 + layer as f64 * (2.0 * r + 0.001);
        let across = 0.01 + row as f64 * (2.0 * r + 0.0012);
        let along = 0.5 * (0.1 - rod_len) + r;
        let (start, direction) = if layer % 2 == 0 {
            (DVec3::new(along, across, z), DVec3::X)
        } else {
            (DVec3::new(across, along, z), DVec3::Y)
        };
        let velocity = DVec3::new(0.0, 0.0, -1.0);
        rods.push(rod_spec(r, start, direction, per_rod, velocity, Vec::new()));
    }
    DemSystem::new(deck_config(), vec![m], &rods, &[]).expect("falling rods")
}

fn run(threads: usize, steps: u64) -> (DemSystem, usize) {
    let mut sys = falling_rods();
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(threads)
        .build()
        .expect("pool");
    let broken = pool.install(|| {
        (0..steps)
            .map(|_| sys.step().expect("step").bonds_broken)
            .sum()
    });
    (sys, broken)
}

#[test]
fn breakage_is_bitwise_identical_on_one_and_two_threads() {
    let steps = 1500;
    let (a, broken_a) = run(1, steps);
    let (b, broken_b) = run(2, steps);
    assert!(
        broken_a > 0,
        "the test needs broken bonds: none broke in {steps} steps (reference > 0, measured 0)"
    );
    assert_eq!(
        broken_a, broken_b,
        "bonds broken: 1 thread {broken_a}, 2 threads {broken_b}"
    );
    let mut worst = 0.0f64;
    for id in 0..a.spheres().len() as u64 {
        let (ia, ib) = (a.index_of(id).unwrap(), b.index_of(id).unwrap());
        let (x, y) = (a.spheres().position[ia], b.spheres().position[ib]);
        worst = worst.max((x - y).abs().max_element());
    }
    assert_eq!(
        worst, 0.0,
        "positions by id differ between 1 and 2 threads: max |Δx| = {worst:e} m (reference 0, tolerance 0)"
    );
}
