//! Contact model: agreement with contact-hertz's single-pair law, thread-count independence,
//! history carry-over across rebuilds, exact restart, exclusions, wall contact.

mod contacts_common;

use contact_hertz::{ContactKinematics, PairCoefficients, TangentialHistory, contact_force};
use contacts_common::*;
use dem_bonds::contacts::{ContactModel, SimdLevel};
use dem_bonds::spheres::Spheres;
use geometry::Geometry;
use glam::DVec3;
use validation::{Check, Tolerance, assert_checks};

fn run_in_pool<T: Send>(threads: usize, f: impl FnOnce() -> T + Send) -> T {
    rayon::ThreadPoolBuilder::new()
        .num_threads(threads)
        .build()
        .expect("thread pool")
        .install(f)
}

/// Two spheres colliding head-on with a tangential offset velocity and spins: the model's force
/// and torques equal contact-hertz's single-pair result at every step (bitwise), and the
/// normal rebound/approach speed ratio is the restitution coefficient (REFERENCES A2, 2 %).
#[test]
fn two_sphere_collision_matches_single_pair_law() {
    let mat = deck_material();
    let r = 1.5e-3;
    let rho = 2500.0;
    let dt = 1e-6;
    let v0 = 0.5;
    let mut s = Spheres::default();
    let wa = DVec3::new(0.0, 30.0, 5.0);
    let wb = DVec3::new(10.0, 0.0, -20.0);
    push(
        &mut s,
        11,
        0,
        r,
        rho,
        DVec3::new(-1.1 * r, 0.0, 0.0),
        DVec3::new(v0, 0.01, 0.0),
        wa,
    );
    push(
        &mut s,
        4,
        0,
        r,
        rho,
        DVec3::new(1.1 * r, 0.0, 0.0),
        DVec3::new(-v0, 0.0, 0.0),
        wb,
    );
    let mut model = ContactModel::new(vec![mat], Geometry::default(), mat, 1e-4);
    let coef = PairCoefficients::new(&mat, &mat);
    let mut hist = TangentialHistory::default();
    let mut steps_in_contact = 0;
    let mut max_force_err: f64 = 0.0;
    for _ in 0..20_000 {
        // Reference: the single-pair law on the same state, sphere 0 as i.
        let kin = ContactKinematics::sphere_sphere(
            s.position[0],
            s.position[1],
            s.radius[0],
            s.radius[1],
            s.mass[0],
            s.mass[1],
            s.velocity[0],
            s.velocity[1],
            s.omega[0],
            s.omega[1],
        );
        let reference = kin.map(|k| contact_force(&coef, &k, &mut hist, dt));
        if reference.is_none() {
            hist = TangentialHistory::default();
        }
        let stats = step(&mut model, &mut s, dt, DVec3::ZERO);
        match reference {
            Some(cf) => {
                steps_in_contact += 1;
                assert_eq!(stats.pair_contacts, 1);
                let err = (s.force[0] - cf.force_i).length()
                    + (s.force[1] + cf.force_i).length()
                    + (s.torque[0] - cf.torque_i).length() * 1e3
                    + (s.torque[1] - cf.torque_j).length() * 1e3;
                max_force_err = max_force_err.max(err / cf.force_i.length());
            }
            None => assert_eq!(stats.pair_contacts, 0),
        }
        if steps_in_contact > 0 && reference.is_none() {
            break;
        }
    }
    let vn_out = (s.velocity[1].x - s.velocity[0].x).abs();
    assert_checks(&[
        Check::new(
            "contacts: two-sphere collision",
            "model vs single-pair law, relative force/torque difference",
            0.0,
            max_force_err,
            Tolerance::Absolute(1e-14),
        ),
        Check::new(
            "contacts: two-sphere collision",
            "steps in contact (resolution)",
            50.0,
            steps_in_contact as f64,
            Tolerance::AtLeast,
        ),
        Check::new(
            "A2 restitution via the contact model",
            "rebound / approach normal speed",
            mat.restitution,
            vn_out / (2.0 * v0),
            Tolerance::Relative(0.02),
        ),
    ]);
}

/// Final state, rebuild count and last pair / wall contact counts of a dense mixed-material
/// pack (with exclusions) in an open box of planes: 300 steps on `threads` threads with the
/// pair pass at `simd`.
fn dense_box_run(threads: usize, simd: SimdLevel) -> (Spheres, usize, usize, usize) {
    let mats = vec![deck_material(), second_material()];
    let wall = second_material();
    run_in_pool(threads, || {
        let mut s = random_pack(3000, 0.03, 1.0e-3, 42);
        let mut model = ContactModel::new(mats.clone(), open_box(0.03), wall, 2e-4);
        model.set_simd(simd);
        let excl: Vec<(u64, u64)> = (0..200).map(|k| (s.id[2 * k], s.id[2 * k + 1])).collect();
        model.set_excluded_pairs(&excl);
        let mut rebuilds = 0;
        let mut contacts = 0;
        let mut wall_contacts = 0;
        for _ in 0..300 {
            let st = step(&mut model, &mut s, 2e-6, DVec3::new(0.0, 0.0, -9.81));
            rebuilds += st.rebuilt as usize;
            contacts = st.pair_contacts;
            wall_contacts = st.wall_contacts;
        }
        (s, rebuilds, contacts, wall_contacts)
    })
}

/// Asserts that runs `a` and `b` of [`dense_box_run`] (named `what`) covered rebuilds, many
/// pair contacts and wall contacts, and ended bitwise equal.
fn assert_dense_runs_equal(
    a: &(Spheres, usize, usize, usize),
    b: &(Spheres, usize, usize, usize),
    what: &str,
) {
    let (a, rebuilds, contacts, wall_contacts) = a;
    let b = &b.0;
    assert!(*rebuilds >= 2, "test must cover rebuilds, got {rebuilds}");
    assert!(
        *contacts > 1000,
        "test must cover many pair contacts, got {contacts}"
    );
    assert!(
        *wall_contacts > 20,
        "test must cover wall contacts, got {wall_contacts}"
    );
    for (name, x, y) in [
        ("forces", &a.force, &b.force),
        ("torques", &a.torque, &b.torque),
        ("positions", &a.position, &b.position),
        ("spins", &a.omega, &b.omega),
    ] {
        let first = x.iter().zip(y).position(|(p, q)| !bits_equal(&[*p], &[*q]));
        assert!(
            x.len() == y.len() && first.is_none(),
            "{name} differ between {what} (reference: bitwise equal, tolerance 0): {} vs {} entries, first difference at {first:?}: {:?} vs {:?}",
            x.len(),
            y.len(),
            first.map(|k| x[k]),
            first.map(|k| y[k]),
        );
    }
}

/// A dense mixed-material pack in an open box of planes: 1 and 2 threads give bitwise equal
/// forces, torques and trajectories over many steps (with rebuilds).
#[test]
fn one_and_two_threads_bitwise_equal() {
    let a = dense_box_run(1, SimdLevel::Auto);
    let b = dense_box_run(2, SimdLevel::Auto);
    assert_dense_runs_equal(&a, &b, "1 and 2 threads");
}

/// The same pack with the pair pass at the baseline instruction set (SSE2 on x86-64, the path
/// of a CPU without AVX2) and at the run-time choice (AVX2 here): bitwise equal trajectories.
#[test]
fn baseline_and_dispatched_simd_bitwise_equal() {
    let a = dense_box_run(1, SimdLevel::Baseline);
    let b = dense_box_run(1, SimdLevel::Auto);
    assert_dense_runs_equal(&a, &b, "the baseline and the dispatched instruction set");
}

/// Forcing a neighbour-list rebuild mid-run carries the histories over: forces and histories
/// agree with the run without the forced rebuild to rounding (the sums are reordered), while
/// dropping the histories would change the tangential forces at O(1). A gently compressed
/// lattice pack, so that the reference run does not rebuild at that step.
#[test]
fn history_survives_forced_rebuild() {
    let mats = vec![deck_material(), second_material()];
    let setup = || {
        let (s, l) = lattice_pack(1728, 1.0e-3, 1.97e-3, 0.02, 7);
        let model = ContactModel::new(mats.clone(), open_box(l), deck_material(), 3e-4);
        (s, model)
    };
    let dt = 2e-6;
    let g = DVec3::new(0.0, 0.0, -9.81);
    let (mut sa, mut ma) = setup();
    let (mut sb, mut mb) = setup();
    for _ in 0..100 {
        step(&mut ma, &mut sa, dt, g);
        step(&mut mb, &mut sb, dt, g);
    }
    let builds_before = mb.neighbor().builds();
    mb.invalidate();
    let st_b = step(&mut mb, &mut sb, dt, g);
    let st_a = step(&mut ma, &mut sa, dt, g);
    assert!(st_b.rebuilt && mb.neighbor().builds() == builds_before + 1);
    assert!(
        !st_a.rebuilt,
        "reference run must not rebuild at the forced step"
    );
    assert_eq!(
        ma.neighbor().builds(),
        1,
        "reference run must keep its first list"
    );
    let ha = ma.export_state();
    let hb = mb.export_state();
    assert!(
        ha.pairs.len() > 2000,
        "too few histories: {}",
        ha.pairs.len()
    );
    assert!(
        ha.walls.len() > 100,
        "too few wall histories: {}",
        ha.walls.len()
    );
    assert_eq!(st_a.pair_contacts, st_b.pair_contacts);
    assert_eq!(
        ha.pairs.len(),
        hb.pairs.len(),
        "history count changed by the rebuild"
    );
    assert_eq!(
        ha.walls.len(),
        hb.walls.len(),
        "wall history count changed by the rebuild"
    );
    let mut max_hist_err: f64 = 0.0;
    let mut max_shear: f64 = 0.0;
    for (x, y) in ha.pairs.iter().zip(&hb.pairs) {
        assert_eq!((x.i, x.j), (y.i, y.j));
        max_hist_err = max_hist_err.max((x.history.shear - y.history.shear).length());
        max_shear = max_shear.max(x.history.shear.length());
    }
    let mut max_wall_err: f64 = 0.0;
    let mut max_wall_shear: f64 = 0.0;
    for (x, y) in ha.walls.iter().zip(&hb.walls) {
        assert_eq!((x.sphere, x.wall, x.feature), (y.sphere, y.wall, y.feature));
        max_wall_err = max_wall_err.max((x.history.shear - y.history.shear).length());
        max_wall_shear = max_wall_shear.max(x.history.shear.length());
    }
    let f_scale = sa.force.iter().map(|f| f.length()).fold(0.0, f64::max);
    let max_force_err = sa
        .force
        .iter()
        .zip(&sb.force)
        .map(|(x, y)| (*x - *y).length())
        .fold(0.0, f64::max);
    assert_checks(&[
        Check::new(
            "contacts: forced rebuild",
            "max pair history difference / max shear",
            0.0,
            max_hist_err / max_shear,
            Tolerance::Absolute(1e-9),
        ),
        Check::new(
            "contacts: forced rebuild",
            "max wall history difference / max shear",
            0.0,
            max_wall_err / max_wall_shear,
            Tolerance::Absolute(1e-9),
        ),
        Check::new(
            "contacts: forced rebuild",
            "max force difference / max force",
            0.0,
            max_force_err / f_scale,
            Tolerance::Absolute(1e-9),
        ),
    ]);
}

/// Export → import into a fresh model continues bitwise identically to the uninterrupted run.
#[test]
fn exact_restart_from_exported_state() {
    let mats = vec![deck_material(), second_material()];
    let dt = 2e-6;
    let g = DVec3::new(0.0, 0.0, -9.81);
    let mut s = random_pack(1200, 0.022, 1.0e-3, 3);
    let mut model = ContactModel::new(mats.clone(), open_box(0.022), deck_material(), 2e-4);
    for _ in 0..150 {
        step(&mut model, &mut s, dt, g);
    }
    let state = model.export_state();
    assert!(!state.pairs.is_empty() && !state.walls.is_empty());
    let mut s2 = s.clone();
    let mut model2 = ContactModel::new(mats, open_box(0.022), deck_material(), 2e-4);
    model2.import_state(&state, &s2).expect("import");
    assert_eq!(
        model2.export_state(),
        state,
        "re-export differs from the imported state"
    );
    let mut rebuilt = 0;
    for _ in 0..200 {
        let a = step(&mut model, &mut s, dt, g);
        let b = step(&mut model2, &mut s2, dt, g);
        assert_eq!(
            a.rebuilt, b.rebuilt,
            "restarted run rebuilds at a different step"
        );
        rebuilt += a.rebuilt as usize;
    }
    assert!(rebuilt >= 1, "restart test must cover a rebuild");
    assert!(
        bits_equal(&s.position, &s2.position),
        "restart not exact (positions)"
    );
    assert!(bits_equal(&s.omega, &s2.omega), "restart not exact (spins)");
    // Bad state: an unknown sphere.
    let mut bad = state.clone();
    bad.reference[0].0 = 99_999_999;
    assert!(model2.import_state(&bad, &s2).is_err());
}

/// Excluded (bonded) pairs feel no contact force even when overlapping.
#[test]
fn excluded_pairs_feel_no_contact() {
    let mat = deck_material();
    let r = 1e-3;
    let mut s = Spheres::default();
    push(
        &mut s,
        1,
        0,
        r,
        2500.0,
        DVec3::ZERO,
        DVec3::ZERO,
        DVec3::ZERO,
    );
    push(
        &mut s,
        2,
        0,
        r,
        2500.0,
        DVec3::new(1.9 * r, 0.0, 0.0),
        DVec3::ZERO,
        DVec3::ZERO,
    );
    push(
        &mut s,
        3,
        0,
        r,
        2500.0,
        DVec3::new(-1.9 * r, 0.0, 0.0),
        DVec3::ZERO,
        DVec3::ZERO,
    );
    let mut model = ContactModel::new(vec![mat], Geometry::default(), mat, 1e-4);
    model.set_excluded_pairs(&[(2, 1)]);
    let mut f = vec![DVec3::ZERO; 3];
    let mut t = vec![DVec3::ZERO; 3];
    let st = model.accumulate(&s, 1e-6, &mut f, &mut t);
    assert_eq!(
        st.pair_contacts, 1,
        "only the non-excluded pair 1-3 touches"
    );
    assert_eq!(
        f[1],
        DVec3::ZERO,
        "excluded sphere 2 got a force {:?}",
        f[1]
    );
    assert!(f[0].x > 0.0 && f[2].x < 0.0, "pair 1-3 must repel: {f:?}");
}

/// A sphere settling on the floor under gravity comes to rest at the static Hertz overlap
/// `δ = (3 m g / (4 E* √R))^(2/3)` (wall as R → ∞, m → ∞), within 1 %.
#[test]
fn sphere_rests_at_static_hertz_overlap_on_wall() {
    let mat = deck_material();
    let r = 1.5e-3;
    let g = 9.81;
    let mut s = Spheres::default();
    push(
        &mut s,
        1,
        0,
        r,
        2500.0,
        DVec3::new(0.05, 0.05, r),
        DVec3::ZERO,
        DVec3::ZERO,
    );
    let mut model = ContactModel::new(vec![mat], open_box(0.1), mat, 6e-4);
    for _ in 0..40_000 {
        step(&mut model, &mut s, 1e-5, DVec3::new(0.0, 0.0, -g));
    }
    let e_star = PairCoefficients::new(&mat, &mat).e_star;
    let delta = (3.0 * s.mass[0] * g / (4.0 * e_star * r.sqrt())).powf(2.0 / 3.0);
    assert_checks(&[Check::new(
        "contacts: sphere at rest on a plane",
        "static overlap (m)",
        delta,
        r - s.position[0].z,
        Tolerance::Relative(0.01),
    )]);
}

/// Permuting the storage order of the spheres permutes the results and changes no bit
/// (the neighbour list orders by cell and id; DESIGN §2, REFERENCES B7).
#[test]
fn results_independent_of_storage_order() {
    let mats = vec![deck_material(), second_material()];
    let dt = 2e-6;
    let g = DVec3::new(0.0, 0.0, -9.81);
    let s0 = random_pack(1500, 0.025, 1.0e-3, 11);
    let n = s0.len();
    // A fixed pseudo-random permutation.
    let mut perm: Vec<usize> = (0..n).collect();
    let mut rng = Rng(5);
    for k in (1..n).rev() {
        let j = (rng.next() * (k + 1) as f64) as usize;
        perm.swap(k, j.min(k));
    }
    let permuted = |s: &Spheres| {
        let mut p = Spheres::default();
        for &k in &perm {
            push(
                &mut p,
                s.id[k],
                s.material[k],
                s.radius[k],
                2500.0,
                s.position[k],
                s.velocity[k],
                s.omega[k],
            );
            let last = p.len() - 1;
            p.mass[last] = s.mass[k];
            p.inertia[last] = s.inertia[k];
        }
        p
    };
    let mut sa = s0.clone();
    let mut sb = permuted(&s0);
    let mut ma = ContactModel::new(mats.clone(), open_box(0.025), deck_material(), 2e-4);
    let mut mb = ContactModel::new(mats, open_box(0.025), deck_material(), 2e-4);
    let mut rebuilds = 0;
    for _ in 0..200 {
        rebuilds += step(&mut ma, &mut sa, dt, g).rebuilt as usize;
        step(&mut mb, &mut sb, dt, g);
    }
    assert!(rebuilds >= 2, "test must cover rebuilds, got {rebuilds}");
    let back = permuted(&sa);
    assert!(
        bits_equal(&back.position, &sb.position),
        "positions depend on storage order"
    );
    assert!(
        bits_equal(&back.omega, &sb.omega),
        "spins depend on storage order"
    );
    assert_eq!(
        ma.export_state().pairs,
        mb.export_state().pairs,
        "histories depend on storage order"
    );
}

/// Non-plane walls: a sphere pressed into the corner of a box container touches its three faces
/// and is pushed towards the interior along the diagonal; a sphere pressed against a cylindrical
/// post is pushed radially away from its axis. Histories of every feature survive a rebuild.
#[test]
fn box_corner_and_cylinder_post_contacts() {
    use geometry::{FreeSide, Shape, Wall};
    let mat = deck_material();
    let r = 1e-3;
    let walls = Geometry {
        walls: vec![
            Wall::new(
                "box",
                Shape::Box {
                    min: DVec3::ZERO,
                    max: DVec3::splat(0.02),
                    free: FreeSide::Inside,
                },
            ),
            Wall::new(
                "post",
                Shape::Cylinder {
                    start: DVec3::new(0.01, 0.01, 0.0),
                    end: DVec3::new(0.01, 0.01, 0.02),
                    radius: 2e-3,
                    free: FreeSide::Outside,
                },
            ),
        ],
    };
    let mut s = Spheres::default();
    // Corner sphere: overlaps the three faces x = 0, y = 0, z = 0 by 1 % of r.
    // Spinning (tangential slip at every face) but not moving (no normal damping).
    push(
        &mut s,
        7,
        0,
        r,
        2500.0,
        DVec3::splat(0.99 * r),
        DVec3::ZERO,
        DVec3::ZERO,
    );
    // Post sphere: overlaps the post surface (radius 2 mm) by 1 % of r, along +x.
    let xp = DVec3::new(0.01 + 2e-3 + 0.99 * r, 0.01, 0.01);
    push(&mut s, 9, 0, r, 2500.0, xp, DVec3::ZERO, DVec3::ZERO);
    let mut model = ContactModel::new(vec![mat], walls, mat, 2e-4);
    let (mut f, mut t) = (vec![DVec3::ZERO; 2], vec![DVec3::ZERO; 2]);
    // At rest: only elastic normal forces.
    let st = model.accumulate(&s, 1e-6, &mut f, &mut t);
    assert_eq!(
        st.wall_contacts, 4,
        "three box faces + one post contact, got {}",
        st.wall_contacts
    );
    let diag = f[0].normalize().dot(DVec3::ONE.normalize());
    assert!(
        diag > 1.0 - 1e-12,
        "corner force {:?} not along the inward diagonal",
        f[0]
    );
    let radial = f[1].normalize().dot(DVec3::X);
    assert!(radial > 1.0 - 1e-12, "post force {:?} not radial", f[1]);
    // Spinning: tangential slip builds a history at every feature.
    s.omega[0] = DVec3::new(10.0, -20.0, 5.0);
    s.omega[1] = DVec3::new(0.0, 0.0, 30.0);
    for _ in 0..5 {
        model.accumulate(&s, 1e-6, &mut f, &mut t);
    }
    let before = model.export_state();
    assert_eq!(before.walls.len(), 4, "one history per touching feature");
    assert!(
        before.walls.iter().all(|w| w.history.shear.length() > 0.0),
        "histories not built"
    );
    model.invalidate();
    let st = model.accumulate(&s, 0.0, &mut f, &mut t);
    assert!(st.rebuilt);
    let after = model.export_state();
    let keys = |v: &Vec<dem_bonds::contacts::WallHistoryRecord>| {
        v.iter()
            .map(|w| (w.sphere, w.wall, w.feature))
            .collect::<Vec<_>>()
    };
    assert_eq!(
        keys(&before.walls),
        keys(&after.walls),
        "wall histories lost at a rebuild"
    );
    for (a, b) in before.walls.iter().zip(&after.walls) {
        let err = (a.history.shear - b.history.shear).length() / a.history.shear.length();
        assert!(
            err < 1e-12,
            "history changed across a dt = 0 rebuild: {a:?} vs {b:?}"
        );
    }
}

/// Degenerate systems evaluate without panicking: no spheres, one sphere, two coincident
/// spheres (no defined normal: no contact, as sphere_sphere).
#[test]
fn degenerate_systems() {
    let mat = deck_material();
    let mut model = ContactModel::new(vec![mat], open_box(0.01), mat, 1e-4);
    let st = model.accumulate(&Spheres::default(), 1e-6, &mut [], &mut []);
    assert_eq!((st.pair_contacts, st.wall_contacts), (0, 0));
    let mut s = Spheres::default();
    push(
        &mut s,
        1,
        0,
        1e-3,
        2500.0,
        DVec3::splat(0.005),
        DVec3::ZERO,
        DVec3::ZERO,
    );
    let (mut f, mut t) = (vec![DVec3::ZERO; 2], vec![DVec3::ZERO; 2]);
    let st = model.accumulate(&s, 1e-6, &mut f[..1], &mut t[..1]);
    assert_eq!((st.pair_contacts, st.wall_contacts), (0, 0));
    push(
        &mut s,
        2,
        0,
        1e-3,
        2500.0,
        DVec3::splat(0.005),
        DVec3::ZERO,
        DVec3::ZERO,
    );
    let st = model.accumulate(&s, 1e-6, &mut f, &mut t);
    assert_eq!(
        st.pair_contacts, 0,
        "coincident centres have no contact normal"
    );
    assert!(f.iter().all(|v| v.is_finite()), "non-finite force {f:?}");
}
