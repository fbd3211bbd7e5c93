//! [`PairHistory`] against LIGGGHTS 3.8.0: the committed reference runs of
//! `tests/data/liggghts-recontact/` (made by its `generate.sh` with the installed LIGGGHTS; never
//! run here) replayed with [`DemSystem`] in both modes.
//!
//! The deck: two spheres of radius 1 mm (anchor material, Hertz + tangential history + CDT),
//! Δt = 10 µs; sphere 1 at rest at the origin, 10⁴ times denser than sphere 2 (not frozen: a
//! frozen partner changes LIGGGHTS's effective mass), sphere 2 dropped onto it off-centre with
//! spin under gravity (on sphere 2 only: here an external load `m₂ g`).
//! The first contact (steps ~127–204) leaves a non-zero tangential history, the pair separates
//! and touches again at step ~459. Three neighbour schedules, the only difference between the
//! runs:
//!
//! Pair runs (`recontact.in`):
//!
//! * `once`: the list is built once (LIGGGHTS `neigh_modify once yes`, skin 5 mm; rodflow skin
//!   5 mm never triggers): LIGGGHTS resumes the old history at the re-contact, and differs from
//!   the other two runs from step 460 on.
//! * `every1`: a rebuild every step (LIGGGHTS `every 1 check no`; rodflow skin 0, which rebuilds
//!   whenever sphere 2 moved, i.e. every step): the separated pair's history is dropped.
//! * `check`: displacement-triggered rebuilds (LIGGGHTS skin 0.11 mm, a rebuild when a sphere
//!   moved more than skin/2; rodflow skin 55 µm, a rebuild when the two largest displacements
//!   add up to more than the skin, the same test for one moving sphere), at steps 109, 386
//!   (between the contacts) and 639 (during the second contact): LIGGGHTS's dump equals the
//!   `every1` dump bitwise, so its rebuild drops the separated pair's history and carries the
//!   touching one's.
//!
//! `wall`: one sphere bouncing on the plane z = 0 and touching it again (list built once):
//! rodflow clears a wall history when the wall contact opens in both modes, and agrees with
//! LIGGGHTS to round-off through the re-contact, so LIGGGHTS clears it too (a kept history
//! would show as in the `once` pair run, orders of magnitude above round-off).

use dem_bonds::{DemConfig, DemSystem, Fixity, FreeSphereSpec, PairHistory, RodMaterial};
use geometry::{Geometry, Shape, Wall};
use glam::DVec3;

const RADIUS: f64 = 1e-3;

/// Round-off bounds of the agreement with LIGGGHTS (|Δ| relative to the reference's magnitude,
/// per vector, over every frame): positions, velocities, angular velocities, total forces
/// (measured: 1.1e-16, 5.1e-15, 1.3e-15, 4.7e-12; the force's largest relative error is at a
/// frame where the contact force nearly cancels the weight).
const TOL_X: f64 = 1e-14;
const TOL_V: f64 = 1e-12;
const TOL_W: f64 = 1e-12;
const TOL_F: f64 = 1e-10;

/// One dump frame of sphere 2: step, x, v, ω, f.
struct Frame {
    step: u64,
    x: DVec3,
    v: DVec3,
    w: DVec3,
    f: DVec3,
}

/// Parses a dump of `recontact.in` or `wall.in` (`id x y z vx vy vz omegax omegay omegaz fx fy
/// fz`, one atom: sphere 2, or the wall run's sphere).
fn parse(text: &str) -> Vec<Frame> {
    let lines: Vec<&str> = text.lines().collect();
    let mut out = Vec::new();
    let mut step = 0;
    for (i, l) in lines.iter().enumerate() {
        if l.starts_with("ITEM: TIMESTEP") {
            step = lines[i + 1].trim().parse().expect("time step");
        } else if l.starts_with("ITEM: NUMBER OF ATOMS") {
            assert_eq!(lines[i + 1].trim(), "1", "one atom per frame");
        } else if l.starts_with("ITEM: ATOMS") {
            let v: Vec<f64> = lines[i + 1]
                .split_whitespace()
                .map(|x| x.parse().expect("number"))
                .collect();
            assert_eq!(v.len(), 13, "columns of {:?}", lines[i + 1]);
            let at = |k: usize| DVec3::new(v[k], v[k + 1], v[k + 2]);
            out.push(Frame {
                step,
                x: at(1),
                v: at(4),
                w: at(7),
                f: at(10),
            });
        }
    }
    out
}

/// The reference dumps.
const ONCE: &str = include_str!("data/liggghts-recontact/once.dump");
const EVERY1: &str = include_str!("data/liggghts-recontact/every1.dump");
const CHECK: &str = include_str!("data/liggghts-recontact/check.dump");
const WALL: &str = include_str!("data/liggghts-recontact/wall.dump");

/// Largest relative deviations (x, v, ω, f) of a replay from the reference over all frames,
/// and the steps at which rodflow rebuilt its neighbour list.
struct Replay {
    dev: [f64; 4],
    /// Deviations before the re-contact (frames with step < [`RECONTACT`]).
    dev_before: [f64; 4],
    rebuilds: Vec<u64>,
}

/// First step of the second contact in every run (LIGGGHTS's `once` run first differs from
/// the others at 460).
const RECONTACT: u64 = 459;

/// Replays the deck with skin `skin` and `mode`, comparing with `frames`.
fn replay(frames: &[Frame], skin: f64, mode: PairHistory) -> Replay {
    let contact = contact_hertz::Material {
        youngs_modulus: 5e6,
        poisson_ratio: 0.45,
        restitution: 0.3,
        friction: 0.5,
        rolling_friction: 0.1,
    };
    let material = |density| RodMaterial {
        bond_youngs_modulus: 5e6,
        poisson_ratio: 0.45,
        density,
        bond_damping: 0.0,
        contact,
        breakage: None,
    };
    let config = DemConfig {
        domain_min: DVec3::splat(-0.02),
        domain_max: DVec3::splat(0.02),
        gravity: DVec3::ZERO,
        dt: 1e-5,
        allow_unstable_dt: false,
        skin,
        walls: Default::default(),
        wall_material: contact,
        contacts: true,
        max_speed: None,
        pair_history: mode,
    };
    let spheres = [
        FreeSphereSpec {
            material: 1,
            radius: RADIUS,
            position: DVec3::ZERO,
            velocity: DVec3::ZERO,
            omega: DVec3::ZERO,
            fixity: Fixity::default(),
        },
        FreeSphereSpec {
            material: 0,
            radius: RADIUS,
            position: DVec3::new(0.0003, 0.0001, 0.00203),
            velocity: DVec3::new(0.02, -0.01, -0.04),
            omega: DVec3::new(4.0, -6.0, 2.0),
            fixity: Fixity::default(),
        },
    ];
    let materials = vec![material(2500.0), material(2.5e7)];
    let mut sys = DemSystem::new(config, materials, &[], &spheres).expect("system");
    assert_eq!(sys.config().pair_history, mode);
    let upper = sys.spheres().id[1].max(sys.spheres().id[0]);
    // LIGGGHTS's `fix gravity` on sphere 2: m₂ (0, 0, −9.81) added after the contact force.
    let mut load = vec![DVec3::ZERO; 2];
    let k2 = sys.index_of(upper).expect("sphere 2");
    load[k2] = sys.spheres().mass[k2] * DVec3::new(0.0, 0.0, -9.81);
    sys.set_external_loads(&load, &[DVec3::ZERO; 2])
        .expect("loads");
    let rel = |a: DVec3, b: DVec3| (a - b).length() / b.length().max(f64::MIN_POSITIVE);
    let mut out = Replay {
        dev: [0.0; 4],
        dev_before: [0.0; 4],
        rebuilds: Vec::new(),
    };
    let mut step = 0u64;
    for fr in frames {
        while step < fr.step {
            let st = sys.step().expect("step");
            step += 1;
            if st.contacts.is_some_and(|c| c.rebuilt) {
                out.rebuilds.push(step);
            }
        }
        let k = sys.index_of(upper).expect("sphere 2");
        let s = sys.spheres();
        let d = [
            rel(s.position[k], fr.x),
            rel(s.velocity[k], fr.v),
            rel(s.omega[k], fr.w),
            rel(s.force[k], fr.f),
        ];
        for (j, e) in d.into_iter().enumerate() {
            out.dev[j] = out.dev[j].max(e);
            if fr.step < RECONTACT {
                out.dev_before[j] = out.dev_before[j].max(e);
            }
        }
    }
    assert_eq!(step, 700, "the reference runs have 700 steps");
    out
}

/// Replays `wall.in` (one sphere on the plane z = 0, list never rebuilt) with `mode`.
fn replay_wall(frames: &[Frame], mode: PairHistory) -> Replay {
    let contact = contact_hertz::Material {
        youngs_modulus: 5e6,
        poisson_ratio: 0.45,
        restitution: 0.3,
        friction: 0.5,
        rolling_friction: 0.1,
    };
    let material = RodMaterial {
        bond_youngs_modulus: 5e6,
        poisson_ratio: 0.45,
        density: 2500.0,
        bond_damping: 0.0,
        contact,
        breakage: None,
    };
    let floor = Wall::new(
        "floor",
        Shape::Plane {
            point: DVec3::ZERO,
            normal: DVec3::Z,
        },
    );
    let config = DemConfig {
        domain_min: DVec3::new(-0.02, -0.02, -0.001),
        domain_max: DVec3::splat(0.02),
        gravity: DVec3::new(0.0, 0.0, -9.81),
        dt: 1e-5,
        allow_unstable_dt: false,
        skin: 5e-3,
        walls: Geometry { walls: vec![floor] },
        wall_material: contact,
        contacts: true,
        max_speed: None,
        pair_history: mode,
    };
    let sphere = FreeSphereSpec {
        material: 0,
        radius: RADIUS,
        position: DVec3::new(0.0003, 0.0001, 0.00103),
        velocity: DVec3::new(0.02, -0.01, -0.04),
        omega: DVec3::new(4.0, -6.0, 2.0),
        fixity: Fixity::default(),
    };
    let mut sys = DemSystem::new(config, vec![material], &[], &[sphere]).expect("system");
    let rel = |a: DVec3, b: DVec3| (a - b).length() / b.length().max(f64::MIN_POSITIVE);
    let mut out = Replay {
        dev: [0.0; 4],
        dev_before: [0.0; 4],
        rebuilds: Vec::new(),
    };
    let mut step = 0u64;
    for fr in frames {
        while step < fr.step {
            let st = sys.step().expect("step");
            step += 1;
            if st.contacts.is_some_and(|c| c.rebuilt) {
                out.rebuilds.push(step);
            }
        }
        let s = sys.spheres();
        let d = [
            rel(s.position[0], fr.x),
            rel(s.velocity[0], fr.v),
            rel(s.omega[0], fr.w),
            rel(s.force[0], fr.f),
        ];
        for (j, e) in d.into_iter().enumerate() {
            out.dev[j] = out.dev[j].max(e);
        }
    }
    assert_eq!(step, 700, "the reference run has 700 steps");
    out
}

/// Prints and checks that a replay agrees with LIGGGHTS to round-off (all frames).
fn assert_agrees(case: &str, r: &Replay) {
    let names = ["x", "v", "omega", "f"];
    let tol = [TOL_X, TOL_V, TOL_W, TOL_F];
    for j in 0..4 {
        println!(
            "{case}: max relative |d{}| vs LIGGGHTS: reference 0, measured {:.3e}, tolerance {:.0e}",
            names[j], r.dev[j], tol[j]
        );
    }
    for j in 0..4 {
        assert!(
            r.dev[j] <= tol[j],
            "{case}: {} deviates {:.3e} > {:.0e}",
            names[j],
            r.dev[j],
            tol[j]
        );
    }
}

/// List built once: with [`PairHistory::KeepUntilRebuild`] the re-contact resumes the old
/// history as LIGGGHTS does, and the whole run agrees to round-off; with the default
/// [`PairHistory::ClearOnSeparation`] it agrees up to the re-contact and then differs by far
/// more than round-off (the option matters).
#[test]
fn list_built_once_keep_until_rebuild_matches_liggghts_and_clear_differs() {
    let frames = parse(ONCE);
    assert_eq!(frames.len(), 141);
    let keep = replay(&frames, 5e-3, PairHistory::KeepUntilRebuild);
    assert_eq!(keep.rebuilds, Vec::<u64>::new(), "LIGGGHTS: 0 builds");
    assert_agrees("once, KeepUntilRebuild", &keep);

    let clear = replay(&frames, 5e-3, PairHistory::ClearOnSeparation);
    assert_eq!(clear.rebuilds, Vec::<u64>::new());
    let before = clear.dev_before;
    println!(
        "once, ClearOnSeparation, before the re-contact: max relative |dx| {:.3e}, |dv| {:.3e}, \
         |domega| {:.3e}, |df| {:.3e} (tolerances {TOL_X:.0e}, {TOL_V:.0e}, {TOL_W:.0e}, {TOL_F:.0e})",
        before[0], before[1], before[2], before[3]
    );
    assert!(before[0] <= TOL_X && before[1] <= TOL_V && before[2] <= TOL_W && before[3] <= TOL_F);
    // After the re-contact the cleared history shows: force and velocity differ by orders of
    // magnitude more than the round-off bounds.
    let (lo_x, lo_v, lo_f) = (1e3 * TOL_X, 1e3 * TOL_V, 1e3 * TOL_F);
    println!(
        "once, ClearOnSeparation, whole run: max relative |dx| {:.3e} (must exceed {lo_x:.0e}), \
         |dv| {:.3e} (> {lo_v:.0e}), |df| {:.3e} (> {lo_f:.0e})",
        clear.dev[0], clear.dev[1], clear.dev[3]
    );
    assert!(clear.dev[0] > lo_x && clear.dev[1] > lo_v && clear.dev[3] > lo_f);
}

/// A rebuild every step: LIGGGHTS drops the separated pair's history at the first rebuild,
/// so both modes agree with it to round-off.
#[test]
fn rebuild_every_step_both_modes_match_liggghts() {
    let frames = parse(EVERY1);
    for mode in [
        PairHistory::ClearOnSeparation,
        PairHistory::KeepUntilRebuild,
    ] {
        let r = replay(&frames, 0.0, mode);
        assert_eq!(
            r.rebuilds,
            (1..=700).collect::<Vec<u64>>(),
            "LIGGGHTS: 700 builds"
        );
        assert_agrees(&format!("every1, {mode:?}"), &r);
    }
}

/// Displacement-triggered rebuilds at the same steps as LIGGGHTS (one between the contacts,
/// one during the second): the rebuild between the contacts drops the kept history, the one
/// during the contact carries it, so both modes agree with LIGGGHTS to round-off.
#[test]
fn displacement_triggered_rebuilds_both_modes_match_liggghts() {
    let frames = parse(CHECK);
    for mode in [
        PairHistory::ClearOnSeparation,
        PairHistory::KeepUntilRebuild,
    ] {
        let r = replay(&frames, 5.5e-5, mode);
        assert_eq!(r.rebuilds, vec![109, 386, 639], "LIGGGHTS: 3 builds");
        assert_agrees(&format!("check, {mode:?}"), &r);
    }
}

/// A sphere that bounces on a plane and touches it again with the list never rebuilt: both
/// modes clear the wall history when the wall contact opens, and agree with LIGGGHTS to
/// round-off (first contact steps ~70–135, re-contact from ~375 on).
#[test]
fn wall_history_is_cleared_on_separation_in_both_modes_as_liggghts() {
    let frames = parse(WALL);
    assert_eq!(frames.len(), 71);
    for mode in [
        PairHistory::ClearOnSeparation,
        PairHistory::KeepUntilRebuild,
    ] {
        let r = replay_wall(&frames, mode);
        assert_eq!(r.rebuilds, Vec::<u64>::new(), "LIGGGHTS: 0 builds");
        assert_agrees(&format!("wall, {mode:?}"), &r);
    }
}
