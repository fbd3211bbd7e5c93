//! The restartable state (module docs of `contacts`, "History"): every non-zero history keyed
//! by stable ids, written from the list's storage-index form and checked on the way back in.

use super::history::{index_of, lookup};
use super::types::{
    ContactModelError, ContactState, FeatureHistory, PairHistoryRecord, WallHistoryRecord,
};
use crate::neighbor::NeighborList;
use crate::spheres::{SphereId, Spheres};
use contact_hertz::TangentialHistory;
use glam::DVec3;

/// The state of the list `nl` built for the spheres `ids` (storage order at the build), with
/// its pair shears and wall histories: pairs by `(lo id, hi id)` with the shear oriented from
/// `lo` to `hi`, walls by `(sphere id, wall, feature)`, both sorted.
pub(super) fn export(
    ids: &[SphereId],
    nl: &NeighborList,
    shear: &[DVec3],
    wall_hist: &[Vec<FeatureHistory>],
) -> ContactState {
    let reference = ids
        .iter()
        .copied()
        .zip(nl.reference_positions().iter().copied())
        .collect();
    let mut pairs: Vec<PairHistoryRecord> = Vec::new();
    for (p, (a, b)) in nl.pairs().into_iter().enumerate() {
        let s = shear[p];
        if !s.to_array().iter().any(|c| c.to_bits() != 0) {
            continue;
        }
        let (ia, ib) = (ids[a as usize], ids[b as usize]);
        let (i, j, shear) = if ia < ib { (ia, ib, s) } else { (ib, ia, -s) };
        pairs.push(PairHistoryRecord {
            i,
            j,
            history: TangentialHistory { shear },
        });
    }
    pairs.sort_by_key(|r| (r.i, r.j));
    let mut walls: Vec<WallHistoryRecord> = Vec::new();
    let ws = nl.wall_start();
    let wc = nl.wall_candidates();
    let order = nl.order();
    for s in 0..ws.len().saturating_sub(1) {
        for c in ws[s] as usize..ws[s + 1] as usize {
            for h in &wall_hist[c] {
                walls.push(WallHistoryRecord {
                    sphere: ids[order[s] as usize],
                    wall: wc[c],
                    feature: h.feature,
                    history: h.history,
                });
            }
        }
    }
    walls.sort_by_key(|r| (r.sphere, r.wall, r.feature));
    ContactState {
        reference,
        pairs,
        walls,
    }
}

/// The saved reference positions of `state` in the storage order of `spheres`; an error names
/// a saved sphere that is not in the system or a sphere of the system with no saved position.
pub(super) fn reference_positions(
    state: &ContactState,
    spheres: &Spheres,
) -> Result<Vec<DVec3>, ContactModelError> {
    let map = index_of(&spheres.id);
    let mut reference = vec![DVec3::NAN; spheres.len()];
    for &(id, x) in &state.reference {
        let Some(k) = lookup(&map, id) else {
            return Err(ContactModelError::StateSphere {
                field: "reference",
                id,
                reason: "is not in the system",
            });
        };
        reference[k as usize] = x;
    }
    if let Some(k) = reference.iter().position(|x| x.is_nan()) {
        return Err(ContactModelError::StateSphere {
            field: "reference",
            id: spheres.id[k],
            reason: "has no reference position",
        });
    }
    Ok(reference)
}

/// Checks that every history of `saved` landed on a candidate of the rebuilt list (`installed`
/// is the state exported after the rebuild).
pub(super) fn verify_installed(
    saved: &ContactState,
    installed: &ContactState,
) -> Result<(), ContactModelError> {
    for rec in &saved.pairs {
        if installed
            .pairs
            .binary_search_by_key(&(rec.i, rec.j), |r| (r.i, r.j))
            .is_err()
            && rec.history.shear != DVec3::ZERO
        {
            return Err(ContactModelError::StateHistory {
                field: "pairs",
                a: rec.i,
                b: rec.j,
            });
        }
    }
    for rec in &saved.walls {
        if installed
            .walls
            .binary_search_by_key(&(rec.sphere, rec.wall, rec.feature), |r| {
                (r.sphere, r.wall, r.feature)
            })
            .is_err()
        {
            return Err(ContactModelError::StateHistory {
                field: "walls",
                a: rec.sphere,
                b: rec.wall as u64,
            });
        }
    }
    Ok(())
}
