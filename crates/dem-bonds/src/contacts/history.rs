//! History transfer at a neighbour-list rebuild (module docs of `contacts`, "History"): the
//! non-zero histories of the old list (or of a restored state) carried by storage index,
//! then placed on the new list's pairs and wall candidates; and the per-pair fill in parallel
//! slot blocks that the transfer and the pair constants share.

use super::types::{ContactState, FeatureHistory};
use crate::neighbor::NeighborList;
use crate::par;
use crate::spheres::SphereId;
use glam::DVec3;
use rayon::prelude::*;

/// Slots per parallel task of the rebuild's per-pair loops.
const REBUILD_BLOCK: usize = 1024;

/// Bounds of the rebuild's parallel tasks over the CSR `ps` (`len + 1` pair starts): slot
/// bounds every [`REBUILD_BLOCK`] slots, and the pair bounds at those slots.
fn rebuild_blocks(ps: &[u32]) -> (Vec<usize>, Vec<usize>) {
    let n = ps.len().saturating_sub(1);
    let slots: Vec<usize> = (0..=n.div_ceil(REBUILD_BLOCK))
        .map(|b| (b * REBUILD_BLOCK).min(n))
        .collect();
    let pairs = slots.iter().map(|&s| ps[s] as usize).collect();
    (slots, pairs)
}

/// Sets `out[q] = v` for every pair `q` of the list for which `f(a, b)` gives `Some(v)`, `a` and
/// `b` the storage indices of its first and second member; in parallel over slot blocks
/// ([`rebuild_blocks`]), each entry from the same inputs either way.
pub(super) fn fill_pairs<T, F>(nl: &NeighborList, out: &mut [T], f: F)
where
    T: Send,
    F: Fn(usize, usize) -> Option<T> + Sync,
{
    let order = nl.order();
    let ps = nl.pair_start();
    let pj = nl.pair_second_slot();
    let (slot_bounds, pair_bounds) = rebuild_blocks(ps);
    par::split_mut(out, &pair_bounds)
        .into_par_iter()
        .enumerate()
        .for_each(|(k, out)| {
            let q0 = pair_bounds[k];
            for s in slot_bounds[k]..slot_bounds[k + 1] {
                let a = order[s] as usize;
                for q in ps[s] as usize..ps[s + 1] as usize {
                    if let Some(v) = f(a, order[pj[q] as usize] as usize) {
                        out[q - q0] = v;
                    }
                }
            }
        });
}

/// `ids` as `(id, storage index)` pairs sorted by id, for [`lookup`].
pub(super) fn index_of(ids: &[SphereId]) -> Vec<(SphereId, u32)> {
    let mut v: Vec<(SphereId, u32)> = ids
        .iter()
        .enumerate()
        .map(|(k, &i)| (i, k as u32))
        .collect();
    v.sort_unstable();
    v
}

/// The storage index of `id` in a map from [`index_of`].
pub(super) fn lookup(map: &[(SphereId, u32)], id: SphereId) -> Option<u32> {
    map.binary_search_by_key(&id, |e| e.0)
        .ok()
        .map(|p| map[p].1)
}

/// True when a shear has a non-zero bit (a `-0.0` component counts: histories are moved as
/// they are).
pub(super) fn nonzero(s: DVec3) -> bool {
    s.to_array().iter().any(|c| c.to_bits() != 0)
}

/// The old list's CSR when its slots were the storage indices: pair starts, second-member
/// slots and the shears (see [`transfer_same_slots`]).
pub(super) type SlotCsr = (Vec<u32>, Vec<u32>, Vec<DVec3>);

/// Histories carried over a neighbour-list rebuild, by current storage index.
#[derive(Debug, Default)]
pub(super) struct Carry {
    /// `(owner, other, shear owner→other)` with owner < other.
    pub(super) pairs: Vec<(u32, u32, DVec3)>,
    /// `(sphere, wall, its touching features)`.
    pub(super) walls: Vec<(u32, u32, Vec<FeatureHistory>)>,
}

impl Carry {
    /// Adds the shear `s` of `a` against `b`, oriented from the lower index to the higher.
    fn push_pair(&mut self, a: u32, b: u32, s: DVec3) {
        if a < b {
            self.pairs.push((a, b, s));
        } else {
            self.pairs.push((b, a, -s));
        }
    }

    /// The non-zero histories of the old list `nl` (its pairs' `shear`, unless `skip_pairs`;
    /// every wall history, taken out of `wall_hist`), mapped from the storage at the build
    /// (`built_ids`) to the current one (`ids`).
    pub(super) fn from_list(
        nl: &NeighborList,
        shear: &[DVec3],
        wall_hist: &mut [Vec<FeatureHistory>],
        built_ids: &[SphereId],
        ids: &[SphereId],
        skip_pairs: bool,
    ) -> Carry {
        let mut carry = Carry::default();
        let old_pairs = if skip_pairs { Vec::new() } else { nl.pairs() };
        let remap: Option<Vec<(SphereId, u32)>> = (built_ids != ids).then(|| index_of(ids));
        let map_old = |k: u32| -> Option<u32> {
            match &remap {
                None => Some(k),
                Some(map) => lookup(map, built_ids[k as usize]),
            }
        };
        for (p, &(a, b)) in old_pairs.iter().enumerate() {
            let s = shear[p];
            if !nonzero(s) {
                continue;
            }
            if let (Some(a), Some(b)) = (map_old(a), map_old(b)) {
                carry.push_pair(a, b, s);
            }
        }
        let ws = nl.wall_start();
        let wc = nl.wall_candidates();
        let old_order = nl.order();
        for s in 0..ws.len().saturating_sub(1) {
            for c in ws[s] as usize..ws[s + 1] as usize {
                let h = std::mem::take(&mut wall_hist[c]);
                if h.is_empty() {
                    continue;
                }
                if let Some(nk) = map_old(old_order[s]) {
                    carry.walls.push((nk, wc[c], h));
                }
            }
        }
        carry
    }

    /// The histories of a saved state (already validated by `import_state`) for the spheres
    /// `ids`.
    pub(super) fn from_state(state: &ContactState, ids: &[SphereId]) -> Carry {
        let mut carry = Carry::default();
        let map = index_of(ids);
        for rec in &state.pairs {
            if let (Some(a), Some(b)) = (lookup(&map, rec.i), lookup(&map, rec.j)) {
                carry.push_pair(a, b, rec.history.shear);
            }
        }
        for rec in &state.walls {
            if let Some(k) = lookup(&map, rec.sphere) {
                let h = FeatureHistory {
                    feature: rec.feature,
                    history: rec.history,
                };
                match carry.walls.last_mut() {
                    Some(last) if last.0 == k && last.1 == rec.wall => last.2.push(h),
                    _ => carry.walls.push((k, rec.wall, vec![h])),
                }
            }
        }
        carry
    }
}

/// Each new pair of `nl` takes the non-zero old history of the same two spheres (old slots are
/// the storage indices), with the sign flipped when the new list orders them the other way
/// round. Gathered per new pair, in parallel over blocks of slots.
pub(super) fn transfer_same_slots(nl: &NeighborList, shear: &mut [DVec3], old: SlotCsr) {
    let (old_ps, old_pj, old_shear) = old;
    fill_pairs(nl, shear, |a, b| {
        let (lo, hi, sign) = if a < b { (a, b, 1.0) } else { (b, a, -1.0) };
        let (p0, p1) = (old_ps[lo] as usize, old_ps[lo + 1] as usize);
        let p = old_pj[p0..p1].iter().position(|&t| t as usize == hi)?;
        let sh = old_shear[p0 + p];
        nonzero(sh).then(|| sh * sign)
    });
}

/// Puts the carried pair histories (`pairs`, owners below `n`) onto the new list's pairs:
/// a per-owner CSR of the carried entries, then one scan per new pair.
pub(super) fn place_pairs(
    nl: &NeighborList,
    n: usize,
    pairs: &[(u32, u32, DVec3)],
    shear: &mut [DVec3],
) {
    if pairs.is_empty() {
        return;
    }
    let mut start = vec![0u32; n + 1];
    for &(a, _, _) in pairs {
        start[a as usize + 1] += 1;
    }
    for k in 0..n {
        start[k + 1] += start[k];
    }
    let mut entries = vec![(0u32, DVec3::ZERO); pairs.len()];
    let mut cursor = start[..n].to_vec();
    for &(a, b, s) in pairs {
        let c = &mut cursor[a as usize];
        entries[*c as usize] = (b, s);
        *c += 1;
    }
    let order = nl.order();
    let ps = nl.pair_start();
    let pj = nl.pair_second_slot();
    for (slot, &a) in order.iter().enumerate() {
        for p in ps[slot] as usize..ps[slot + 1] as usize {
            let b = order[pj[p] as usize];
            let (lo, hi, sign) = if a < b { (a, b, 1.0) } else { (b, a, -1.0) };
            let list = &entries[start[lo as usize] as usize..start[lo as usize + 1] as usize];
            if let Some(e) = list.iter().find(|e| e.0 == hi) {
                shear[p] = e.1 * sign;
            }
        }
    }
}

/// The wall histories of the new list's candidates (the first `n` slots): the carried
/// `(sphere, wall)` histories, found by binary search.
pub(super) fn place_walls(
    nl: &NeighborList,
    n: usize,
    mut walls: Vec<(u32, u32, Vec<FeatureHistory>)>,
) -> Vec<Vec<FeatureHistory>> {
    let ws = nl.wall_start();
    let wc = nl.wall_candidates();
    let mut wall_hist = Vec::new();
    wall_hist.resize_with(wc.len(), Vec::new);
    if !walls.is_empty() {
        if !walls.is_sorted_by_key(|e| (e.0, e.1)) {
            walls.sort_by_key(|e| (e.0, e.1));
        }
        let order = nl.order();
        for s in 0..n {
            for c in ws[s] as usize..ws[s + 1] as usize {
                let key = (order[s], wc[c]);
                if let Ok(i) = walls.binary_search_by_key(&key, |e| (e.0, e.1)) {
                    wall_hist[c] = std::mem::take(&mut walls[i].2);
                }
            }
        }
    }
    wall_hist
}
