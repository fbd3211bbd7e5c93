//! The two phases of the pair pass over the plan's blocks (module docs of `contacts`,
//! "Determinism and parallelism"): [`EdgeTask`] evaluates each block's boundary layer and head,
//! [`MainTask`] forms every slot sum of a block in the serial order (earlier blocks'
//! boundary reactions, head, chunks, own boundary layer, walls).

use super::chunk::{ActiveBuf, CHUNK_SLOTS, ChunkPass, apply_pairs};
use super::ctx::Ctx;
use super::types::{ContactStats, FeatureHistory};
use crate::neighbor::NeighborList;
use glam::DVec3;

/// First phase of one block's pair pass: the contacts of its boundary layer, kept for
/// [`MainTask::run`] of this block and of the later blocks they reach, and those of its head
/// (kept for this block's [`MainTask::run`]).
pub(crate) struct EdgeTask<'a> {
    pub(super) ctx: Ctx<'a>,
    pub(super) nl: &'a NeighborList,
    /// Head `h0..h1` and boundary layer `e0..e1`.
    pub(super) h0: usize,
    pub(super) h1: usize,
    pub(super) e0: usize,
    pub(super) e1: usize,
    pub(super) head_shear: &'a mut [DVec3],
    pub(super) edge_shear: &'a mut [DVec3],
    /// Touch flags of the head's and the layer's pairs (empty unless
    /// [`super::PairHistory::KeepUntilRebuild`]).
    pub(super) head_touch: &'a mut [bool],
    pub(super) edge_touch: &'a mut [bool],
    pub(super) head: &'a mut ActiveBuf,
    pub(super) edge: &'a mut ActiveBuf,
    pub(super) stats: &'a mut ContactStats,
}

impl EdgeTask<'_> {
    /// Evaluates the touching pairs of the head and of the boundary layer (histories
    /// advanced).
    pub(crate) fn run(self) {
        let ps = self.nl.pair_start();
        let mut stats = ContactStats::default();
        for (s0, s1, shear, touch, buf) in [
            (
                self.h0,
                self.h1,
                self.head_shear,
                self.head_touch,
                self.head,
            ),
            (
                self.e0,
                self.e1,
                self.edge_shear,
                self.edge_touch,
                self.edge,
            ),
        ] {
            let ratio = ChunkPass {
                ctx: &self.ctx,
                nl: self.nl,
                c0: s0,
                c1: s1,
                p_base: ps[s0] as usize,
                shear,
                touch,
                buf: &mut *buf,
                sums: None,
            }
            .run();
            stats.pair_contacts += buf.len;
            stats.max_overlap_ratio = stats.max_overlap_ratio.max(ratio);
        }
        *self.stats = stats;
    }
}

/// Second phase of one block's pair pass: every contact sum of the block's slots.
pub(crate) struct MainTask<'a> {
    pub(super) ctx: Ctx<'a>,
    pub(super) nl: &'a NeighborList,
    pub(super) s0: usize,
    pub(super) pre: usize,
    pub(super) layer: usize,
    pub(super) s1: usize,
    pub(super) shear: &'a mut [DVec3],
    /// Touch flags of the pairs of `shear` (empty unless
    /// [`super::PairHistory::KeepUntilRebuild`]).
    pub(super) touch: &'a mut [bool],
    pub(super) wall_hist: &'a mut [Vec<FeatureHistory>],
    pub(super) buf: &'a mut ActiveBuf,
    pub(super) earlier: &'a [ActiveBuf],
    /// [`Plan::reach`] of the earlier blocks.
    pub(super) earlier_reach: &'a [usize],
    pub(super) head: &'a ActiveBuf,
    pub(super) edge: &'a ActiveBuf,
    pub(super) edge_stats: ContactStats,
}

impl MainTask<'_> {
    /// Writes the contact sum of each slot `s` of the block to `sum_f[s − s0]` /
    /// `sum_t[s − s0]` (formed from zero in the order of the module docs) and returns the
    /// block's statistics (its boundary layer's included).
    pub(crate) fn run(self, sum_f: &mut [DVec3], sum_t: &mut [DVec3]) -> ContactStats {
        self.run_with(sum_f, sum_t, |_, _, _| {})
    }

    /// As [`MainTask::run`], calling `done(offset, f, t)` as soon as the sums of a run of the
    /// block's slots are final (`f[i]`, `t[i]` of slot `s0 + offset + i`), so the caller can
    /// finish those spheres while their data is still in cache. Every slot is reported once.
    pub(crate) fn run_with<D>(
        mut self,
        sum_f: &mut [DVec3],
        sum_t: &mut [DVec3],
        mut done: D,
    ) -> ContactStats
    where
        D: FnMut(usize, &[DVec3], &[DVec3]),
    {
        let (s0, pre, layer, s1) = (self.s0, self.pre, self.layer, self.s1);
        let n = s1 - s0;
        let (sum_f, sum_t) = (&mut sum_f[..n], &mut sum_t[..n]);
        sum_f.fill(DVec3::ZERO);
        sum_t.fill(DVec3::ZERO);
        // Reactions from the boundary layers of earlier blocks come first (lower slots).
        for (e, &reach) in self.earlier.iter().zip(self.earlier_reach) {
            if reach < s0 {
                continue;
            }
            for (a, o) in e.pairs() {
                let t = a.t as usize;
                if (s0..s1).contains(&t) {
                    sum_f[t - s0] -= o.force;
                    sum_t[t - s0] += o.torque_j;
                }
            }
        }
        let mut stats = self.edge_stats;
        // A slot's sum is final once its own group is applied (every reaction on it comes
        // from a lower slot) and its walls are added.
        let mut finish = |task: &mut Self, a: usize, b: usize, f: &mut [DVec3], t: &mut [DVec3]| {
            task.walls_range(a, b, f, t, &mut stats);
            if a < b {
                done(a - s0, &f[a - s0..b - s0], &t[a - s0..b - s0]);
            }
        };
        apply_pairs(self.head, s0, s1, sum_f, sum_t);
        finish(&mut self, s0, pre, sum_f, sum_t);
        let ctx = self.ctx;
        let p_base = self.nl.pair_start()[pre] as usize;
        let mut c0 = pre;
        let mut chunk_stats = ContactStats::default();
        while c0 < layer {
            let c1 = (c0 + CHUNK_SLOTS).min(layer);
            let ratio = ChunkPass {
                ctx: &ctx,
                nl: self.nl,
                c0,
                c1,
                p_base,
                shear: &mut *self.shear,
                touch: &mut *self.touch,
                buf: &mut *self.buf,
                sums: Some((s0, s1, &mut *sum_f, &mut *sum_t)),
            }
            .run();
            chunk_stats.max_overlap_ratio = chunk_stats.max_overlap_ratio.max(ratio);
            chunk_stats.pair_contacts += self.buf.len;
            finish(&mut self, c0, c1, sum_f, sum_t);
            c0 = c1;
        }
        apply_pairs(self.edge, s0, s1, sum_f, sum_t);
        finish(&mut self, layer, s1, sum_f, sum_t);
        stats.merge(chunk_stats)
    }

    /// Adds the wall forces of slots `a..b` to their sums (`sum_f[s − s0]`).
    fn walls_range(
        &mut self,
        a: usize,
        b: usize,
        sum_f: &mut [DVec3],
        sum_t: &mut [DVec3],
        stats: &mut ContactStats,
    ) {
        if self.ctx.walls.is_empty() {
            return;
        }
        let s0 = self.s0;
        let ws = self.nl.wall_start();
        let wc = self.nl.wall_candidates();
        let c_base = ws[s0] as usize;
        for s in a..b {
            let (c0, c1) = (ws[s] as usize, ws[s + 1] as usize);
            if c0 == c1 {
                continue;
            }
            let (mut f, mut t) = (sum_f[s - s0], sum_t[s - s0]);
            self.ctx.walls_of(
                s,
                &wc[c0..c1],
                &mut self.wall_hist[c0 - c_base..c1 - c_base],
                &mut f,
                &mut t,
                stats,
            );
            sum_f[s - s0] = f;
            sum_t[s - s0] = t;
        }
    }
}
