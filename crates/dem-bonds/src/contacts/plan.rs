//! The slot blocks of the pair pass (module docs of `contacts`, "Determinism and
//! parallelism"): where each block starts, its boundary layer and head, and the work model that
//! balances them. Where the blocks end changes only which thread computes what, never a sum.

use crate::neighbor::NeighborList;

/// Slot blocks of the pair pass (module docs, "Determinism and parallelism"): block `b` owns
/// slots `slot[b]..slot[b + 1]`; its boundary layer `layer[b]..slot[b + 1]` holds the first
/// members that have a pair reaching a later block.
#[derive(Debug, Clone, Default, PartialEq)]
pub(super) struct Plan {
    /// Slot bounds (blocks + 1 entries, first 0, last the number of slots).
    pub(super) slot: Vec<usize>,
    /// First slot of each block's boundary layer (`slot[b + 1]` when it has none).
    pub(super) layer: Vec<usize>,
    /// End of each block's head `slot[b]..pre[b]`, evaluated in the first phase beside the
    /// boundary layers so that phase has about equal work per block (its sums are still
    /// added in the second phase, in order).
    pub(super) pre: Vec<usize>,
    /// Largest second-member slot of each block's boundary-layer pairs (0 without a layer):
    /// a later block starting past it gets no reaction from this one.
    pub(super) reach: Vec<usize>,
    /// Neighbour-list build the plan was made for.
    pub(super) build: u64,
}

impl Plan {
    /// Blocks of about equal work (candidate pairs, spheres and candidate walls) over the list.
    ///
    /// `factor` holds measured relative costs per unit of work of earlier blocks, as (first
    /// slot, end slot, factor ≈ 1): the split then equalises the predicted times (where the
    /// blocks end changes only the speed, never a result).
    pub(super) fn new(nl: &NeighborList, blocks: usize, factor: &[(usize, usize, f64)]) -> Plan {
        let ps = nl.pair_start();
        let pj = nl.pair_second_slot();
        let n = ps.len().saturating_sub(1);
        let blocks = blocks.clamp(1, n.max(1));
        let ws = nl.wall_start();
        // Predicted cost up to each slot: the work model (block_work) scaled by the factor of
        // the earlier block that covered the slot.
        let mut cost = Vec::with_capacity(n + 1);
        cost.push(0.0f64);
        let mut f = factor.iter().peekable();
        for s in 0..n {
            while f.peek().is_some_and(|r| r.1 <= s) {
                f.next();
            }
            let c = match f.peek() {
                Some(&&(a, _, c)) if a <= s && c.is_finite() && c > 0.0 => c,
                _ => 1.0,
            };
            cost.push(cost[s] + c * block_work(ps, ws, s, s + 1));
        }
        let total = cost[n];
        let mut slot = Vec::with_capacity(blocks + 1);
        slot.push(0usize);
        for b in 1..blocks {
            let target = total * b as f64 / blocks as f64;
            let at = cost.partition_point(|&c| c < target).min(n);
            slot.push(at.max(*slot.last().unwrap_or(&0)));
        }
        slot.push(n);
        let layer: Vec<usize> = slot
            .windows(2)
            .map(|w| {
                (w[0]..w[1])
                    .find(|&s| {
                        pj[ps[s] as usize..ps[s + 1] as usize]
                            .iter()
                            .any(|&t| t as usize >= w[1])
                    })
                    .unwrap_or(w[1])
            })
            .collect();
        let edge = |b: usize| (ps[slot[b + 1]] - ps[layer[b]]) as usize;
        let target = (0..blocks).map(edge).max().unwrap_or(0);
        let pre = (0..blocks)
            .map(|b| {
                let need = target - edge(b);
                let (mut lo, mut hi) = (slot[b], layer[b]);
                while lo < hi {
                    let mid = (lo + hi) / 2;
                    if ((ps[mid] - ps[slot[b]]) as usize) < need {
                        lo = mid + 1;
                    } else {
                        hi = mid;
                    }
                }
                lo
            })
            .collect();
        let reach = slot
            .windows(2)
            .zip(&layer)
            .map(|(w, &l)| {
                pj[ps[l] as usize..ps[w[1]] as usize]
                    .iter()
                    .map(|&t| t as usize)
                    .max()
                    .unwrap_or(0)
            })
            .collect();
        Plan {
            slot,
            layer,
            pre,
            reach,
            build: nl.builds(),
        }
    }

    /// Number of blocks.
    pub(super) fn blocks(&self) -> usize {
        self.slot.len().saturating_sub(1)
    }

    /// Pair offsets `[head₀, main₀, edge₀, head₁, …, end]` that split the pair arrays into
    /// each block's head, main part and boundary layer.
    pub(super) fn pair_bounds(&self, nl: &NeighborList) -> Vec<usize> {
        let ps = nl.pair_start();
        let mut v = Vec::with_capacity(3 * self.blocks() + 1);
        for b in 0..self.blocks() {
            v.push(ps[self.slot[b]] as usize);
            v.push(ps[self.pre[b]] as usize);
            v.push(ps[self.layer[b]] as usize);
        }
        v.push(ps[*self.slot.last().unwrap_or(&0)] as usize);
        v
    }
}

/// Work model of slots `s0..s1`: a candidate pair 1, a sphere 2, a candidate wall 8 (measured
/// costs on the settled deck, rounded).
fn block_work(ps: &[u32], ws: &[u32], s0: usize, s1: usize) -> f64 {
    ((ps[s1] - ps[s0]) as usize + 2 * (s1 - s0) + 8 * (ws[s1] - ws[s0]) as usize) as f64
}

/// The relative cost per unit of work of each block of `plan` measured as `block_time` (s),
/// normalised to a mean of 1, as [`Plan::new`]'s `factor`; empty unless `plan` has `want > 1`
/// blocks and every one has a positive measurement.
pub(super) fn measured_factors(
    plan: &Plan,
    nl: &NeighborList,
    block_time: &[f64],
    want: usize,
) -> Vec<(usize, usize, f64)> {
    let mut factor: Vec<(usize, usize, f64)> = Vec::new();
    if plan.blocks() == want && block_time.len() == want && want > 1 {
        let ps = nl.pair_start();
        let ws = nl.wall_start();
        let n = nl.len();
        for (w, &t) in plan.slot.windows(2).zip(block_time) {
            let (a, b) = (w[0].min(n), w[1].min(n));
            let units = block_work(ps, ws, a, b);
            if units > 0.0 && t > 0.0 {
                factor.push((a, b, t / units));
            }
        }
        let mean = factor.iter().map(|r| r.2).sum::<f64>() / factor.len().max(1) as f64;
        if factor.len() == want && mean > 0.0 {
            factor.iter_mut().for_each(|r| r.2 /= mean);
        } else {
            factor.clear();
        }
    }
    factor
}
