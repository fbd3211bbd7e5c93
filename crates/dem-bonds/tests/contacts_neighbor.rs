//! Neighbour list (linked cells + Verlet skin) against brute force.

use dem_bonds::neighbor::NeighborList;
use dem_bonds::spheres::SphereId;
use geometry::Geometry;
use glam::DVec3;
use proptest::prelude::*;
use std::collections::BTreeSet;

/// Brute-force candidate pairs (unordered storage-index pairs, lo < hi) with the list's cut-off
/// `(r_a + skin) + r_b`, bonded pairs removed.
fn brute_pairs(
    x: &[DVec3],
    r: &[f64],
    id: &[SphereId],
    skin: f64,
    excluded: &[(SphereId, SphereId)],
) -> BTreeSet<(u32, u32)> {
    let ex: BTreeSet<(SphereId, SphereId)> = excluded
        .iter()
        .map(|&(a, b)| (a.min(b), a.max(b)))
        .collect();
    let mut out = BTreeSet::new();
    for a in 0..x.len() {
        for b in a + 1..x.len() {
            let cut_ab = (r[a] + skin) + r[b];
            let cut_ba = (r[b] + skin) + r[a];
            let d2 = (x[a] - x[b]).length_squared();
            let key = (id[a].min(id[b]), id[a].max(id[b]));
            // The list evaluates the cut-off in one of the two orders; avoid the measure-zero
            // rounding boundary between them.
            assert!(
                (d2 < cut_ab * cut_ab) == (d2 < cut_ba * cut_ba),
                "rounding boundary hit"
            );
            if d2 < cut_ab * cut_ab && !ex.contains(&key) {
                out.insert((a as u32, b as u32));
            }
        }
    }
    out
}

/// Checks every structural invariant of a built list and returns its unordered pair set.
fn check_structure(nl: &NeighborList, n: usize) -> BTreeSet<(u32, u32)> {
    let order = nl.order();
    let slot_of = nl.slot_of();
    assert_eq!(order.len(), n);
    let mut seen = vec![false; n];
    for (s, &k) in order.iter().enumerate() {
        assert!(!seen[k as usize], "order is not a permutation");
        seen[k as usize] = true;
        assert_eq!(
            slot_of[k as usize] as usize, s,
            "slot_of is not the inverse of order"
        );
    }
    let mut set = BTreeSet::new();
    for (p, (a, b)) in nl.pairs().into_iter().enumerate() {
        assert!(
            slot_of[b as usize] > slot_of[a as usize],
            "pair {p}: second member ({b}) not after first ({a}) in slot order"
        );
        assert!(
            set.insert((a.min(b), a.max(b))),
            "pair {a}-{b} listed twice"
        );
    }
    set
}

/// Asserts that every touching pair at positions `y` (brute force) is in `listed` (the list
/// built before the moves); returns the number of touching pairs.
fn assert_touching_listed(y: &[DVec3], r: &[f64], listed: &BTreeSet<(u32, u32)>) -> usize {
    let mut touching = 0;
    for p in 0..y.len() {
        for q in p + 1..y.len() {
            let gap = (y[p] - y[q]).length() - r[p] - r[q];
            if gap < 0.0 {
                touching += 1;
                assert!(
                    listed.contains(&(p as u32, q as u32)),
                    "touching pair {p}-{q} (gap {gap:e} m, reference: listed) missing before rebuild"
                );
            }
        }
    }
    touching
}

fn random_pack(
    n: usize,
    seed: u64,
    box_len: f64,
    r_min: f64,
    r_max: f64,
) -> (Vec<DVec3>, Vec<f64>, Vec<SphereId>) {
    // SplitMix64: deterministic, dependency-free.
    let mut s = seed;
    let mut next = move || {
        s = s.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = s;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        ((z ^ (z >> 31)) >> 11) as f64 / (1u64 << 53) as f64
    };
    let x: Vec<DVec3> = (0..n)
        .map(|_| DVec3::new(next(), next(), next()) * box_len)
        .collect();
    let r: Vec<f64> = (0..n).map(|_| r_min + (r_max - r_min) * next()).collect();
    // Ids deliberately not in storage order.
    let id: Vec<SphereId> = (0..n as u64).map(|k| (k * 7919) % 100_003 + 17).collect();
    (x, r, id)
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(64))]

    /// The list equals brute force for random polydisperse packs, skins and exclusions.
    #[test]
    fn list_matches_brute_force(
        n in 0usize..400,
        seed in any::<u64>(),
        box_len in 0.01f64..0.2,
        r_min in 1e-4f64..2e-3,
        r_span in 0.0f64..3e-3,
        skin in 0.0f64..2e-3,
        n_excl in 0usize..60,
    ) {
        let (x, r, id) = random_pack(n, seed, box_len, r_min, r_min + r_span);
        let excluded: Vec<(SphereId, SphereId)> = (0..n_excl.min(n / 2))
            .map(|k| (id[2 * k], id[(2 * k + 5) % n]))
            .collect();
        let mut nl = NeighborList::new(skin);
        nl.set_excluded_pairs(&excluded);
        nl.build(&x, &r, &id, &Geometry::default());
        let got = check_structure(&nl, n);
        let want = brute_pairs(&x, &r, &id, skin, &excluded);
        prop_assert_eq!(&got, &want, "linked-cell list ≠ brute force (n = {}, skin = {})", n, skin);
    }

    /// A sparse configuration (one sphere far away) coarsens the grid but stays exact.
    #[test]
    fn sparse_outlier_is_exact(n in 2usize..200, seed in any::<u64>(), far in 1.0f64..1e6) {
        let (mut x, r, id) = random_pack(n, seed, 0.02, 5e-4, 1.5e-3);
        x[n - 1] = DVec3::new(far, -far, 0.5 * far);
        let mut nl = NeighborList::new(3e-4);
        nl.build(&x, &r, &id, &Geometry::default());
        let got = check_structure(&nl, n);
        prop_assert_eq!(got, brute_pairs(&x, &r, &id, 3e-4, &[]));
    }
}

/// The rebuild criterion `|Δx₁| + |Δx₂| ≤ skin`: nothing moved → valid; one sphere just under
/// a full skin → valid, just over → rebuild; two spheres just under skin/2 each → valid, just
/// over → rebuild; a non-finite position → rebuild; id, radius or count changes → rebuild.
#[test]
fn rebuild_criterion() {
    let (x, r, id) = random_pack(300, 7, 0.05, 1e-3, 1e-3);
    let skin = 4e-4;
    let mut nl = NeighborList::new(skin);
    assert!(
        nl.needs_rebuild(&x, &r, &id),
        "fresh list must ask for a build"
    );
    nl.build(&x, &r, &id, &Geometry::default());
    assert!(
        !nl.needs_rebuild(&x, &r, &id),
        "unchanged state must not rebuild"
    );
    let moved = |moves: &[(usize, f64)]| {
        let mut y = x.clone();
        for &(k, d) in moves {
            y[k].z += d * skin;
        }
        nl.needs_rebuild(&y, &r, &id)
    };
    for (moves, want) in [
        (vec![(123, 0.999)], false),
        (vec![(123, 1.001)], true),
        (vec![(123, 0.499), (7, -0.499)], false),
        (vec![(123, 0.501), (7, -0.501)], true),
        (vec![(123, 0.7), (7, 0.2), (200, 0.09)], false),
        (vec![(123, 0.7), (7, 0.2), (200, 0.31)], true),
    ] {
        assert_eq!(
            moved(&moves),
            want,
            "moves (sphere, fraction of the skin) {moves:?}: reference rebuild = {want} (|Δx₁| + |Δx₂| vs skin)"
        );
    }
    let mut y = x.clone();
    y[42].x = f64::NAN;
    assert!(nl.needs_rebuild(&y, &r, &id), "a NaN position must rebuild");
    let mut r2 = r.clone();
    r2[5] *= 1.01;
    assert!(nl.needs_rebuild(&x, &r2, &id), "radius change must rebuild");
    let mut id2 = id.clone();
    id2.swap(1, 2);
    assert!(nl.needs_rebuild(&x, &r, &id2), "id change must rebuild");
    assert!(
        nl.needs_rebuild(&x[1..], &r[1..], &id[1..]),
        "count change must rebuild"
    );
    nl.invalidate();
    assert!(
        nl.needs_rebuild(&x, &r, &id),
        "invalidate must force a rebuild"
    );
}

/// Within the skin the list stays complete: after random moves below skin/2 per sphere, every
/// pair that touches is still in the list built before the moves.
#[test]
fn list_complete_until_rebuild() {
    let (x, r, id) = random_pack(2000, 99, 0.06, 1e-3, 1.5e-3);
    let skin = 6e-4;
    let mut nl = NeighborList::new(skin);
    nl.build(&x, &r, &id, &Geometry::default());
    let listed = check_structure(&nl, x.len());
    let (dx, _, _) = random_pack(x.len(), 5, 1.0, 0.0, 0.0);
    let y: Vec<DVec3> = x
        .iter()
        .zip(&dx)
        .map(|(p, d)| *p + (*d - DVec3::splat(0.5)).normalize_or_zero() * 0.499 * skin * 0.5)
        .collect();
    assert!(!nl.needs_rebuild(&y, &r, &id));
    let touching = assert_touching_listed(&y, &r, &listed);
    assert!(
        touching > 50,
        "test pack too sparse: {touching} touching pairs"
    );
}

/// The list built before the moves stays complete up to the criterion's bound: one sphere
/// moves 0.99 skin straight at the nearest sphere it is not listed with and that one 0.009
/// skin back at it (sum 0.999 skin: no rebuild asked), every other sphere up to 0.009 skin at
/// random, and one sphere 0.99 skin down into the floor. Every touching pair is listed, and
/// every sphere touching the floor has it as a candidate.
#[test]
fn list_complete_up_to_the_two_largest_displacements() {
    let (mut x, r, id) = random_pack(1500, 3, 0.05, 1e-3, 1.5e-3);
    let skin = 6e-4;
    // Sphere 0 sits 0.6 skin above the floor z = 0 (a candidate; it will touch after its move).
    x[0] = DVec3::new(0.025, 0.025, r[0] + 0.6 * skin);
    let floor = Geometry {
        walls: vec![geometry::Wall::new(
            "floor",
            geometry::Shape::Plane {
                point: DVec3::ZERO,
                normal: DVec3::Z,
            },
        )],
    };
    let mut nl = NeighborList::new(skin);
    nl.build(&x, &r, &id, &floor);
    let listed = check_structure(&nl, x.len());
    // The unlisted pair with the smallest gap (sphere 0 aside): moved at each other.
    let mut best: Option<(f64, usize, usize)> = None;
    for a in 1..x.len() {
        for b in a + 1..x.len() {
            let gap = (x[a] - x[b]).length() - r[a] - r[b];
            if !listed.contains(&(a as u32, b as u32)) && best.is_none_or(|g| gap < g.0) {
                best = Some((gap, a, b));
            }
        }
    }
    let (gap, a, b) = best.expect("some pair is not listed");
    assert!(
        gap > skin && gap < 1.2 * skin,
        "test set-up: nearest unlisted gap {gap:e} m should be just over the skin {skin:e} m"
    );
    let (dx, _, _) = random_pack(x.len(), 11, 1.0, 0.0, 0.0);
    let mut y: Vec<DVec3> = x
        .iter()
        .zip(&dx)
        .map(|(p, d)| *p + (*d - DVec3::splat(0.5)).normalize_or_zero() * 0.009 * skin)
        .collect();
    let u = (x[b] - x[a]).normalize();
    y[a] = x[a] + u * (0.99 * skin);
    y[b] = x[b] - u * (0.009 * skin);
    assert!(
        !nl.needs_rebuild(&y, &r, &id),
        "largest displacements 0.99 + 0.009 skin must not ask for a rebuild"
    );
    let closed = (y[a] - y[b]).length() - r[a] - r[b];
    assert!(
        closed < gap - 0.99 * skin,
        "test set-up: the pair's gap should have closed by 0.999 skin ({gap:e} → {closed:e} m)"
    );
    let touching = assert_touching_listed(&y, &r, &listed);
    assert!(
        touching > 20,
        "test pack too sparse: {touching} touching pairs"
    );
    // Now the wall move instead of the pair move.
    let mut y = x.clone();
    y[0].z -= 0.99 * skin;
    assert!(
        !nl.needs_rebuild(&y, &r, &id),
        "0.99 skin alone must not rebuild"
    );
    let mut on_floor = 0;
    for k in 0..y.len() {
        if y[k].z < r[k] {
            on_floor += 1;
            let s = nl.slot_of()[k] as usize;
            let ws = nl.wall_start();
            let cands = &nl.wall_candidates()[ws[s] as usize..ws[s + 1] as usize];
            assert!(
                cands.contains(&0),
                "sphere {k} touches the floor (overlap {:e} m) but the floor is not its candidate",
                r[k] - y[k].z
            );
        }
    }
    assert!(
        on_floor >= 1,
        "sphere 0 must touch the floor after its move"
    );
}
