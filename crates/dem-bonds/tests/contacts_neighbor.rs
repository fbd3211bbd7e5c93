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

/// The rebuild criterion: nothing moved → valid; a move just under skin/2 → valid; just over →
/// rebuild; id, radius or count changes → rebuild.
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
    let mut y = x.clone();
    y[123].z += 0.499 * skin;
    assert!(
        !nl.needs_rebuild(&y, &r, &id),
        "move 0.499 skin must not rebuild"
    );
    y[123].z += 0.002 * skin;
    assert!(
        nl.needs_rebuild(&y, &r, &id),
        "move 0.501 skin must rebuild"
    );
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
    let mut touching = 0;
    for a in 0..y.len() {
        for b in a + 1..y.len() {
            if (y[a] - y[b]).length() < r[a] + r[b] {
                touching += 1;
                assert!(
                    listed.contains(&(a as u32, b as u32)),
                    "touching pair {a}-{b} missing before rebuild"
                );
            }
        }
    }
    assert!(
        touching > 50,
        "test pack too sparse: {touching} touching pairs"
    );
}
