//! The chunk pass (module docs of `contacts`, step 3): the touching candidates of a chunk of
//! slots collected branch-free ([`ActiveBuf::collect`]), evaluated in the batched kernel and
//! scattered into the slot sums ([`apply_pairs`]), all inside one pulp dispatch
//! ([`ChunkPass`]).
//!
//! `collect`, the kernel call and `apply_pairs` stay inlined into [`ChunkPass`]'s `with_simd`
//! (`#[inline(always)]`) so that pulp compiles the whole chunk once per instruction set.

use super::ctx::Ctx;
use super::kernel;
use crate::neighbor::NeighborList;
use glam::DVec3;

/// Slots per chunk of the pair pass (the chunk's active contacts stay in L1/L2).
pub(super) const CHUNK_SLOTS: usize = 256;

/// The touching pairs of a chunk of slots and their kernel outputs (reused scratch: the
/// vectors only grow, the first `len` entries are the current ones).
#[derive(Debug, Clone, Default)]
pub(super) struct ActiveBuf {
    /// The touching pairs, in pair order (`act[..len]`).
    pub(super) act: Vec<kernel::Active>,
    /// Kernel outputs, one per touching pair (`out[..len]`, when stored).
    pub(super) out: Vec<kernel::PairOut>,
    /// Number of touching pairs.
    pub(super) len: usize,
}

impl ActiveBuf {
    /// The touching pairs.
    pub(super) fn active(&self) -> &[kernel::Active] {
        &self.act[..self.len]
    }

    /// The touching pairs with their stored outputs.
    pub(super) fn pairs(&self) -> impl Iterator<Item = (&kernel::Active, &kernel::PairOut)> {
        self.act[..self.len].iter().zip(&self.out[..self.len])
    }

    /// Collects the touching pairs of slots `s0..s1` (sphere_sphere's condition
    /// `0 < |x_s − x_t|² < (r_s + r_t)²`) with their histories. With `KEEP` false
    /// ([`PairHistory::ClearOnSeparation`]) it zeroes the histories of all the slots' pairs
    /// (the kernel writes the touching ones back) and `touch` is unused; with `KEEP`
    /// ([`PairHistory::KeepUntilRebuild`]) the histories stay and `touch[p]` (indexed like
    /// `shear`) records whether pair `p` touches. `p_base` is the index of the first pair of
    /// `shear`. (Always inlined into [`ChunkPass`].)
    ///
    /// [`PairHistory::ClearOnSeparation`]: super::PairHistory::ClearOnSeparation
    /// [`PairHistory::KeepUntilRebuild`]: super::PairHistory::KeepUntilRebuild
    #[inline(always)]
    #[allow(clippy::too_many_arguments)]
    pub(super) fn collect<const KEEP: bool>(
        &mut self,
        rows: &[kernel::Sphere4],
        nl: &NeighborList,
        s0: usize,
        s1: usize,
        p_base: usize,
        shear: &mut [DVec3],
        touch: &mut [bool],
    ) {
        let ps = &nl.pair_start()[s0..=s1];
        let (q0, q1) = (ps[0] as usize, ps[s1 - s0] as usize);
        let pj = &nl.pair_second_slot()[q0..q1];
        let shear = &mut shear[q0 - p_base..q1 - p_base];
        let touch: &mut [bool] = if KEEP {
            &mut touch[q0 - p_base..q1 - p_base]
        } else {
            &mut []
        };
        let act = &mut self.act;
        if act.len() < q1 - q0 {
            act.resize(q1 - q0, kernel::Active::default());
        }
        let mut w = 0usize;
        for (ds, win) in ps.windows(2).enumerate() {
            let (p0, p1) = (win[0] as usize - q0, win[1] as usize - q0);
            if p0 == p1 {
                continue;
            }
            let s = (s0 + ds) as u32;
            let (xa, ra) = (rows[s as usize].x, rows[s as usize].r);
            for (i, (&t, h)) in pj[p0..p1].iter().zip(&shear[p0..p1]).enumerate() {
                let row = &rows[t as usize];
                let d = xa - row.x;
                let rsum = ra + row.r;
                let dist2 = d.length_squared();
                let hit = dist2 < rsum * rsum && dist2 > 0.0;
                // Written for every candidate, kept only for touching ones (branch-free: hits
                // are random and a branch would mispredict about half the time).
                if let Some(e) = act.get_mut(w) {
                    *e = kernel::Active {
                        s,
                        t,
                        h: (q0 - p_base + p0 + i) as u32,
                        hist: *h,
                    };
                }
                if KEEP {
                    touch[p0 + i] = hit;
                }
                w += usize::from(hit);
            }
        }
        if !KEEP {
            // Non-touching pairs lose their history; touching ones carry theirs in `act` and
            // get the updated one back from the kernel.
            shear.fill(DVec3::ZERO);
        }
        self.len = w;
        if self.out.len() < w {
            self.out.resize(w, kernel::PairOut::default());
        }
    }
}

/// One chunk's pair pass: [`ActiveBuf::collect`] of slots `c0..c1`, the batched kernel, and
/// [`apply_pairs`] into `sums` when given. Run through pulp's runtime dispatch
/// ([`ChunkPass::run`]), which compiles it once per x86 instruction set (SSE2, AVX2) and picks
/// the widest the CPU has: with AVX2 a kernel lane array is one register. Rust never fuses a
/// multiply and an add on its own, so every instruction set gives the same bits.
pub(super) struct ChunkPass<'a, 'c> {
    pub(super) ctx: &'a Ctx<'c>,
    pub(super) nl: &'a NeighborList,
    pub(super) c0: usize,
    pub(super) c1: usize,
    /// Index of the first pair of `shear`.
    pub(super) p_base: usize,
    pub(super) shear: &'a mut [DVec3],
    /// Touch flags indexed like `shear` with [`super::PairHistory::KeepUntilRebuild`],
    /// empty with [`super::PairHistory::ClearOnSeparation`].
    pub(super) touch: &'a mut [bool],
    pub(super) buf: &'a mut ActiveBuf,
    /// First slot and end of the sums `sum_f`, `sum_t` to apply to.
    pub(super) sums: Option<(usize, usize, &'a mut [DVec3], &'a mut [DVec3])>,
}

impl ChunkPass<'_, '_> {
    /// Runs the pass with the widest SIMD instruction set available; returns the largest
    /// overlap ratio.
    pub(super) fn run(self) -> f64 {
        if self.ctx.baseline {
            pulp::WithSimd::with_simd(self, pulp::Scalar)
        } else {
            pulp::Arch::new().dispatch(self)
        }
    }
}

impl pulp::WithSimd for ChunkPass<'_, '_> {
    type Output = f64;
    #[inline(always)]
    fn with_simd<S: pulp::Simd>(self, _simd: S) -> f64 {
        let ChunkPass {
            ctx,
            nl,
            c0,
            c1,
            p_base,
            shear,
            touch,
            buf,
            sums,
        } = self;
        // One branch per chunk: the default mode compiles to the collect without touch flags.
        if touch.is_empty() {
            buf.collect::<false>(ctx.xr, nl, c0, c1, p_base, shear, touch);
        } else {
            buf.collect::<true>(ctx.xr, nl, c0, c1, p_base, shear, touch);
        }
        let ratio = kernel::pair_batch(
            &ctx.sphere_data(),
            &ctx.pair_const[p_base..],
            ctx.dt,
            &buf.act[..buf.len],
            shear,
            &mut buf.out,
        );
        if let Some((s0, s1, sum_f, sum_t)) = sums {
            apply_pairs(buf, s0, s1, sum_f, sum_t);
        }
        ratio
    }
}

/// Adds the outputs of the touching pairs of `buf` (first members ascending) to the sums of
/// slots `s0..s1` (`sum_f[s − s0]`): each reaction on a second member inside the range at
/// once, each first member's own sum (formed from zero) after its group; reactions on second
/// members at or past `s1` are left to the later block.
#[inline(always)]
pub(super) fn apply_pairs(
    buf: &ActiveBuf,
    s0: usize,
    s1: usize,
    sum_f: &mut [DVec3],
    sum_t: &mut [DVec3],
) {
    let (act, out) = (buf.active(), &buf.out[..buf.len]);
    let len = act.len();
    let mut k = 0;
    while k < len {
        let s = act[k].s as usize;
        let mut acc_f = DVec3::ZERO;
        let mut acc_t = DVec3::ZERO;
        while k < len && act[k].s as usize == s {
            let o = &out[k];
            let t = act[k].t as usize;
            acc_f += o.force;
            acc_t += o.torque_i;
            if t < s1 {
                sum_f[t - s0] -= o.force;
                sum_t[t - s0] += o.torque_j;
            }
            k += 1;
        }
        sum_f[s - s0] += acc_f;
        sum_t[s - s0] += acc_t;
    }
}
