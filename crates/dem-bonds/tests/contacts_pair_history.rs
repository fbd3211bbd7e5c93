//! [`PairHistory::KeepUntilRebuild`] in a dense pack: the kept histories of separated pairs
//! change the trajectory, the parallel pair pass (touch flags split over the blocks) gives the
//! same bits on 1 and 2 threads, an exported state restarts exactly, and switching back to
//! [`PairHistory::ClearOnSeparation`] drops the kept histories. (Agreement with LIGGGHTS:
//! `tests/liggghts_recontact.rs`.)

mod contacts_common;

use contacts_common::*;
use dem_bonds::PairHistory;
use dem_bonds::contacts::ContactModel;
use dem_bonds::spheres::Spheres;
use glam::DVec3;

const DT: f64 = 2e-6;
const G: DVec3 = DVec3::new(0.0, 0.0, -9.81);

fn run_in_pool<T: Send>(threads: usize, f: impl FnOnce() -> T + Send) -> T {
    rayon::ThreadPoolBuilder::new()
        .num_threads(threads)
        .build()
        .expect("thread pool")
        .install(f)
}

/// A dense mixed-material pack of 3000 spheres in an open box with pair history `mode`.
fn pack(mode: PairHistory) -> (Spheres, ContactModel) {
    let s = random_pack(3000, 0.03, 1.0e-3, 42);
    let mut model = ContactModel::new(
        vec![deck_material(), second_material()],
        open_box(0.03),
        second_material(),
        2e-4,
    );
    model.set_pair_history(mode);
    assert_eq!(model.pair_history(), mode);
    (s, model)
}

/// `steps` steps of [`pack`] on `threads` threads: the final spheres, the number of rebuilds,
/// and the largest number of kept histories beyond the touching pairs seen after a step.
fn run(mode: PairHistory, threads: usize, steps: usize) -> (Spheres, usize, usize) {
    run_in_pool(threads, || {
        let (mut s, mut model) = pack(mode);
        let (mut rebuilds, mut kept) = (0, 0);
        for _ in 0..steps {
            let st = step(&mut model, &mut s, DT, G);
            rebuilds += st.rebuilt as usize;
            let histories = model.export_state().pairs.len();
            kept = kept.max(histories.saturating_sub(st.pair_contacts));
        }
        (s, rebuilds, kept)
    })
}

/// With kept histories the 3000-sphere pack runs on 1 and 2 threads (the parallel block path)
/// to bitwise equal states, keeps histories of separated pairs between rebuilds, and ends in a
/// different state than the default mode (re-contacts resume their histories).
#[test]
fn keep_until_rebuild_is_thread_independent_and_matters() {
    let (a, rebuilds, kept) = run(PairHistory::KeepUntilRebuild, 1, 1000);
    let (b, _, _) = run(PairHistory::KeepUntilRebuild, 2, 1000);
    assert!(rebuilds >= 2, "test must cover rebuilds, got {rebuilds}");
    assert!(kept > 10, "separated pairs must keep histories, got {kept}");
    for (name, x, y) in [
        ("positions", &a.position, &b.position),
        ("spins", &a.omega, &b.omega),
        ("forces", &a.force, &b.force),
        ("torques", &a.torque, &b.torque),
    ] {
        assert!(
            bits_equal(x, y),
            "{name} differ between 1 and 2 threads (tolerance 0)"
        );
    }
    let (c, _, kept_clear) = run(PairHistory::ClearOnSeparation, 1, 1000);
    assert_eq!(kept_clear, 0, "the default mode keeps no separated history");
    assert!(
        !bits_equal(&a.position, &c.position),
        "kept histories must change the trajectory of the dense pack"
    );
}

/// Export → import with kept histories continues bitwise identically (through rebuilds).
#[test]
fn keep_until_rebuild_restarts_exactly() {
    let (mut s, mut model) = pack(PairHistory::KeepUntilRebuild);
    for _ in 0..150 {
        step(&mut model, &mut s, DT, G);
    }
    let state = model.export_state();
    let mut s2 = s.clone();
    let (_, mut model2) = pack(PairHistory::KeepUntilRebuild);
    model2.import_state(&state, &s2).expect("import");
    assert_eq!(model2.export_state(), state, "re-export differs");
    let mut rebuilt = 0;
    for _ in 0..200 {
        let a = step(&mut model, &mut s, DT, G);
        let b = step(&mut model2, &mut s2, DT, G);
        assert_eq!(a.rebuilt, b.rebuilt, "restart rebuilds at a different step");
        rebuilt += a.rebuilt as usize;
    }
    assert!(rebuilt >= 1, "restart test must cover a rebuild");
    assert!(bits_equal(&s.position, &s2.position), "positions differ");
    assert!(bits_equal(&s.omega, &s2.omega), "spins differ");
}

/// Switching a run with kept histories to [`PairHistory::ClearOnSeparation`] leaves only the
/// histories of the pairs that touched at the last evaluation.
#[test]
fn switching_to_clear_drops_kept_histories() {
    let (mut s, mut model) = pack(PairHistory::KeepUntilRebuild);
    let mut st = step(&mut model, &mut s, DT, G);
    for _ in 0..100 {
        st = step(&mut model, &mut s, DT, G);
    }
    let before = model.export_state().pairs.len();
    assert!(
        before > st.pair_contacts,
        "kept: {before} histories, {} touching",
        st.pair_contacts
    );
    model.set_pair_history(PairHistory::ClearOnSeparation);
    let after = model.export_state().pairs.len();
    assert!(
        after <= st.pair_contacts,
        "cleared: {after} histories, {} touching",
        st.pair_contacts
    );
}
