//! Sphere–sphere and sphere–wall contacts for the DEM (seed eq 9, DESIGN §3): Hertz normal force
//! with restitution damping, Mindlin tangential history spring with Coulomb cap and CDT rolling
//! friction, all from [`contact_hertz::contact_force`] (LIGGGHTS 3.8 conventions, see that
//! crate's docs), over the candidates of a [`NeighborList`].
//!
//! # One evaluation ([`ContactModel::accumulate`])
//!
//! 1. Rebuild the [`NeighborList`] if the two largest displacements add up to more than the
//!    skin (its "Rebuild criterion"), or the sphere set, an id or a radius changed, carrying
//!    the histories over.
//! 2. Pack the kinematics of every sphere in the list's *slot* (cell, then id) order into one
//!    row per sphere, so the pair pass reads neighbouring memory.
//! 3. Pair pass, in chunks of slots: collect the touching candidates (branch-free), evaluate
//!    them in the batched kernel (`contacts/kernel.rs`: `sphere_sphere` + `contact_force`
//!    operation for operation, bitwise equal up to the sign of zero, SIMD lanes), scatter.
//! 4. Wall pass over each sphere's candidate walls (`Shape::for_each_contact` +
//!    `ContactKinematics::sphere_wall` + `contact_force`).
//! 5. Add each sphere's contact sum to the caller's `force` / `torque`.
//!
//! # History
//!
//! Each candidate pair carries its tangential history (the stored shear displacement), oriented
//! from the pair's first member to its second; a pair that is not touching has zero history
//! (LIGGGHTS: history is erased when a contact opens). Each sphere–wall candidate carries one
//! history per touching wall feature. When the neighbour list is rebuilt, histories move to the
//! new list by matching the unordered storage-index pair (a per-sphere CSR walk, no hashing), with
//! the sign flipped when the pair's orientation changed; wall histories move by `(sphere, wall)`
//! key. [`ContactModel::export_state`] / [`ContactModel::import_state`] write and read the
//! complete state keyed by stable ids (pairs by `(lo id, hi id)` with the shear oriented from
//! `lo` to `hi`; walls by `(sphere id, wall index, feature id)`), together with the neighbour
//! list's build-time reference positions, so that a restarted run rebuilds the same list and
//! continues bitwise identically.
//!
//! # Determinism and parallelism
//!
//! Each sphere's contact sum is formed from zero in a fixed order that depends only on the
//! neighbour list (itself a function of the build-time state and the ids, not of the storage
//! order or the thread count): the reactions of the pairs in which it is the second member
//! (ascending pair index), then the sum of its own pairs (as first member; summed from zero),
//! then each candidate wall's sum (summed from zero over its features); the total is then added
//! to the caller's value. The pair pass scatters directly: a pair's second member always sits at
//! a later slot, so all its reactions arrive before its own sum is added.
//!
//! With several rayon threads the slots are cut into one block per thread, of about equal
//! predicted work (candidate pairs, spheres and candidate walls, scaled at each list rebuild by
//! the cost per unit of work measured on each block since the last one). A block's *boundary layer* is
//! its tail of first members that have a pair reaching a later block (one cell layer along the
//! axis with the most cells). The pass then runs in two phases:
//!
//! 1. per block, the contacts of its boundary layer and of a *head* of its first slots (sized so
//!    that every block does about the same work here) are evaluated and kept;
//! 2. per block, each slot's sum is formed in the serial order: the kept reactions from earlier
//!    blocks' boundary layers (ascending), then the kept head, the remaining chunks, the own
//!    boundary layer, and the walls.
//!
//! Only the split of the work between threads depends on the block bounds, never the order of
//! any sum, so the results are **bitwise identical for any number of threads and any storage
//! order**. A neighbour-list rebuild reorders the sums (the cell order changes), so runs that
//! rebuild at different steps agree only to rounding.

// CSR walks index several parallel arrays by the same position.
#![allow(clippy::needless_range_loop)]

mod kernel;

use crate::neighbor::{NeighborList, TopTwo};
use crate::par;
use crate::spheres::{SphereId, Spheres};
use contact_hertz::{
    ContactError, ContactKinematics, Material, PairCoefficients, TangentialHistory, contact_force,
};
use geometry::{Geometry, GeometryError, SurfaceContact, Wall};
use glam::DVec3;
use rayon::prelude::*;
use serde::{Deserialize, Serialize};

/// Below this many spheres the single-thread fused path is used even in a multi-thread pool
/// (the result is the same; only the speed differs).
const PARALLEL_MIN_SPHERES: usize = 512;

/// Counters of one force evaluation.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct ContactStats {
    /// Number of touching sphere–sphere pairs.
    pub pair_contacts: usize,
    /// Number of touching sphere–wall features.
    pub wall_contacts: usize,
    /// Largest overlap divided by the smaller radius of the contact (wall: the sphere radius).
    pub max_overlap_ratio: f64,
    /// True when the neighbour list was rebuilt in this evaluation.
    pub rebuilt: bool,
}

impl ContactStats {
    /// Combines the counters of two disjoint sets of contacts.
    pub(crate) fn merge(self, o: Self) -> Self {
        Self {
            pair_contacts: self.pair_contacts + o.pair_contacts,
            wall_contacts: self.wall_contacts + o.wall_contacts,
            max_overlap_ratio: self.max_overlap_ratio.max(o.max_overlap_ratio),
            rebuilt: self.rebuilt || o.rebuilt,
        }
    }
}

/// Errors in setting up a [`ContactModel`] or restoring its state; each names the field and value.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum ContactModelError {
    /// A contact material is invalid.
    #[error("contact material {index}: {source}")]
    Material {
        /// Material index (`usize::MAX` for the wall material).
        index: usize,
        /// The material's own error.
        source: ContactError,
    },
    /// The wall geometry is invalid.
    #[error("contact walls: {0}")]
    Geometry(#[from] GeometryError),
    /// The Verlet skin is negative or not finite.
    #[error("contact model: field `skin` = {0}: must be finite and ≥ 0")]
    Skin(f64),
    /// A sphere refers to a material index that has no contact material.
    #[error("sphere id {id}: field `material` = {material}: only {available} contact materials")]
    MaterialIndex {
        /// Sphere id.
        id: SphereId,
        /// Its material index.
        material: u32,
        /// Number of materials given.
        available: usize,
    },
    /// A sphere field is out of range for contact (radius or mass not positive and finite).
    #[error("sphere id {id}: field `{field}` = {value}: must be positive and finite")]
    SphereField {
        /// Sphere id.
        id: SphereId,
        /// Field name.
        field: &'static str,
        /// Offending value.
        value: f64,
    },
    /// A saved state names a sphere that is not in the system, or misses one that is.
    #[error("contact state: field `{field}`: sphere id {id} {reason}")]
    StateSphere {
        /// Which part of the state.
        field: &'static str,
        /// Sphere id.
        id: SphereId,
        /// What is wrong.
        reason: &'static str,
    },
    /// A saved history refers to a pair or wall feature the rebuilt list does not contain.
    #[error(
        "contact state: field `{field}`: history for ({a}, {b}) is not a candidate of the \
         rebuilt neighbour list (inconsistent checkpoint)"
    )]
    StateHistory {
        /// Which part of the state.
        field: &'static str,
        /// First key (sphere id).
        a: u64,
        /// Second key (sphere id, or wall index for wall histories).
        b: u64,
    },
}

/// Tangential history of a sphere–sphere pair, keyed by ordered ids (`i < j`); the shear is
/// oriented as the history of sphere `i` against sphere `j`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PairHistoryRecord {
    /// Lower sphere id.
    pub i: SphereId,
    /// Higher sphere id.
    pub j: SphereId,
    /// History of `i` against `j`.
    pub history: TangentialHistory,
}

/// Tangential history of a sphere–wall feature contact, keyed by `(sphere, wall, feature)`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct WallHistoryRecord {
    /// Sphere id.
    pub sphere: SphereId,
    /// Wall index in the model's [`Geometry`].
    pub wall: u32,
    /// Feature id within the wall ([`SurfaceContact::feature`]).
    pub feature: u32,
    /// History of the sphere against the wall.
    pub history: TangentialHistory,
}

/// Complete restartable state of a [`ContactModel`] (histories and neighbour-list reference).
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ContactState {
    /// Sphere ids and centre positions at the last neighbour-list build, in storage order then.
    pub reference: Vec<(SphereId, DVec3)>,
    /// Non-zero pair histories, sorted by `(i, j)`.
    pub pairs: Vec<PairHistoryRecord>,
    /// Non-zero wall histories, sorted by `(sphere, wall, feature)`.
    pub walls: Vec<WallHistoryRecord>,
}

/// History of one touching wall feature (per sphere–wall candidate).
#[derive(Debug, Clone, Copy, PartialEq)]
struct FeatureHistory {
    feature: u32,
    history: TangentialHistory,
}

/// Slot blocks of the pair pass (module docs, "Determinism and parallelism"): block `b` owns
/// slots `slot[b]..slot[b + 1]`; its boundary layer `layer[b]..slot[b + 1]` holds the first
/// members that have a pair reaching a later block.
#[derive(Debug, Clone, Default, PartialEq)]
struct Plan {
    /// Slot bounds (blocks + 1 entries, first 0, last the number of slots).
    slot: Vec<usize>,
    /// First slot of each block's boundary layer (`slot[b + 1]` when it has none).
    layer: Vec<usize>,
    /// End of each block's head `slot[b]..pre[b]`, evaluated in the first phase beside the
    /// boundary layers so that phase has about equal work per block (its sums are still
    /// added in the second phase, in order).
    pre: Vec<usize>,
    /// Largest second-member slot of each block's boundary-layer pairs (0 without a layer):
    /// a later block starting past it gets no reaction from this one.
    reach: Vec<usize>,
    /// Neighbour-list build the plan was made for.
    build: u64,
}

impl Plan {
    /// Blocks of about equal work (candidate pairs, spheres and candidate walls) over the list.
    ///
    /// `factor` holds measured relative costs per unit of work of earlier blocks, as (first
    /// slot, end slot, factor ≈ 1): the split then equalises the predicted times (where the
    /// blocks end changes only the speed, never a result).
    fn new(nl: &NeighborList, blocks: usize, factor: &[(usize, usize, f64)]) -> Plan {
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
    fn blocks(&self) -> usize {
        self.slot.len().saturating_sub(1)
    }

    /// Pair offsets `[head₀, main₀, edge₀, head₁, …, end]` that split the pair arrays into
    /// each block's head, main part and boundary layer.
    fn pair_bounds(&self, nl: &NeighborList) -> Vec<usize> {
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
fn fill_pairs<T, F>(nl: &NeighborList, out: &mut [T], f: F)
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

/// Slots per chunk of the pair pass (the chunk's active contacts stay in L1/L2).
const CHUNK_SLOTS: usize = 256;

/// The touching pairs of a chunk of slots and their kernel outputs (reused scratch: the
/// vectors only grow, the first `len` entries are the current ones).
#[derive(Debug, Clone, Default)]
struct ActiveBuf {
    /// The touching pairs, in pair order (`act[..len]`).
    act: Vec<kernel::Active>,
    /// Kernel outputs, one per touching pair (`out[..len]`, when stored).
    out: Vec<kernel::PairOut>,
    /// Number of touching pairs.
    len: usize,
}

impl ActiveBuf {
    /// The touching pairs.
    fn active(&self) -> &[kernel::Active] {
        &self.act[..self.len]
    }

    /// The touching pairs with their stored outputs.
    fn pairs(&self) -> impl Iterator<Item = (&kernel::Active, &kernel::PairOut)> {
        self.act[..self.len].iter().zip(&self.out[..self.len])
    }

    /// Collects the touching pairs of slots `s0..s1` (sphere_sphere's condition
    /// `0 < |x_s − x_t|² < (r_s + r_t)²`) with their histories, and zeroes the histories of all
    /// the slots' pairs (the kernel writes the touching ones back). `p_base` is the index of
    /// the first pair of `shear`. (Always inlined into [`ChunkPass`].)
    #[inline(always)]
    fn collect(
        &mut self,
        rows: &[kernel::Sphere4],
        nl: &NeighborList,
        s0: usize,
        s1: usize,
        p_base: usize,
        shear: &mut [DVec3],
    ) {
        let ps = &nl.pair_start()[s0..=s1];
        let (q0, q1) = (ps[0] as usize, ps[s1 - s0] as usize);
        let pj = &nl.pair_second_slot()[q0..q1];
        let shear = &mut shear[q0 - p_base..q1 - p_base];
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
                w += usize::from(hit);
            }
        }
        // Non-touching pairs lose their history (LIGGGHTS); touching ones carry theirs in
        // `act` and get the updated one back from the kernel.
        shear.fill(DVec3::ZERO);
        self.len = w;
        if self.out.len() < w {
            self.out.resize(w, kernel::PairOut::default());
        }
    }
}

/// Hertz–Mindlin–CDT contact forces over a Verlet neighbour list, with history (seed eq 9).
///
/// ```
/// use contact_hertz::Material;
/// use dem_bonds::contacts::ContactModel;
/// use dem_bonds::spheres::{NewSphere, Spheres};
/// use geometry::{Geometry, Shape, Wall};
/// use glam::DVec3;
///
/// let mat = Material {
///     youngs_modulus: 5e6,
///     poisson_ratio: 0.45,
///     restitution: 0.3,
///     friction: 0.5,
///     rolling_friction: 0.1,
/// };
/// let floor = Geometry {
///     walls: vec![Wall::new("floor", Shape::Plane { point: DVec3::ZERO, normal: DVec3::Z })],
/// };
/// let mut model = ContactModel::try_new(vec![mat], floor, mat, 1e-4).unwrap();
/// let mut spheres = Spheres::default();
/// for (id, z) in [(1, 0.99e-3), (2, 2.97e-3)] {
///     // Two spheres of radius 1 mm stacked on the floor, slightly overlapping.
///     spheres.push(NewSphere {
///         id,
///         rod: u32::MAX,
///         material: 0,
///         radius: 1e-3,
///         density: 2500.0,
///         position: DVec3::new(0.0, 0.0, z),
///         velocity: DVec3::ZERO,
///         omega: DVec3::ZERO,
///         fixity: Default::default(),
///     });
/// }
/// model.check_spheres(&spheres).unwrap();
/// let (mut f, mut t) = (vec![DVec3::ZERO; 2], vec![DVec3::ZERO; 2]);
/// let stats = model.accumulate(&spheres, 1e-6, &mut f, &mut t);
/// assert_eq!((stats.pair_contacts, stats.wall_contacts), (1, 1));
/// assert!(f[1].z > 0.0); // the upper sphere is pushed up by the lower one
/// ```
#[derive(Debug, Clone)]
pub struct ContactModel {
    materials: Vec<Material>,
    wall_material: Material,
    walls: Geometry,
    pair_coef: Vec<PairCoefficients>,
    wall_coef: Vec<PairCoefficients>,
    neighbor: NeighborList,
    shear: Vec<DVec3>,
    pair_const: Vec<kernel::PairConst>,
    slot_mass: Vec<f64>,
    wall_hist: Vec<Vec<FeatureHistory>>,
    rows: Vec<kernel::Row>,
    xr: Vec<kernel::Sphere4>,
    sum_f: Vec<DVec3>,
    sum_t: Vec<DVec3>,
    plan: Plan,
    chunk_buf: Vec<ActiveBuf>,
    edge_buf: Vec<ActiveBuf>,
    head_buf: Vec<ActiveBuf>,
    edge_stats: Vec<ContactStats>,
    block_time: Vec<f64>,
    identity_order: bool,
    built_ids: Vec<SphereId>,
    pending: Option<ContactState>,
    simd: SimdLevel,
}

/// Instruction set of the pair pass ([`ContactModel::set_simd`]); the results are the same bits
/// at every level (Rust contracts no multiply–add into an FMA on its own).
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize)]
pub enum SimdLevel {
    /// The widest instruction set the CPU has, chosen at run time (pulp's dispatch: AVX2 on
    /// x86-64-v3 machines).
    #[default]
    Auto,
    /// The compilation target's baseline only (SSE2 on x86-64): the path of a CPU without AVX2.
    Baseline,
}

/// The [`Ctx`] of a [`ContactModel`] for step `dt`, borrowing only the fields it reads (a macro,
/// not a method, so the caller can still borrow the other fields mutably).
macro_rules! ctx_of {
    ($m:expr, $dt:expr) => {
        Ctx {
            rows: &$m.rows,
            xr: &$m.xr,
            pair_const: &$m.pair_const,
            coef: &$m.pair_coef,
            wall_coef: &$m.wall_coef,
            n_mat: $m.materials.len(),
            walls: &$m.walls.walls,
            dt: $dt,
            baseline: $m.simd == SimdLevel::Baseline,
        }
    };
}

/// Read-only view of everything a contact evaluation needs (sphere data in slot order).
#[derive(Clone, Copy)]
struct Ctx<'a> {
    rows: &'a [kernel::Row],
    xr: &'a [kernel::Sphere4],
    pair_const: &'a [kernel::PairConst],
    coef: &'a [PairCoefficients],
    wall_coef: &'a [PairCoefficients],
    n_mat: usize,
    walls: &'a [Wall],
    dt: f64,
    /// Run the pair pass at [`SimdLevel::Baseline`].
    baseline: bool,
}

impl Ctx<'_> {
    /// The kernel's view of the spheres.
    #[inline]
    fn sphere_data(&self) -> kernel::SphereData<'_> {
        kernel::SphereData {
            rows: self.rows,
            coef: self.coef,
            n_mat: self.n_mat,
        }
    }

    /// Adds the wall forces of the sphere at slot `s` (candidates `cands`, histories `hists`)
    /// to `f`, `t`. Each candidate's features are summed from zero, then added.
    #[inline]
    #[allow(clippy::too_many_arguments)]
    fn walls_of(
        &self,
        s: usize,
        cands: &[u32],
        hists: &mut [Vec<FeatureHistory>],
        f: &mut DVec3,
        t: &mut DVec3,
        stats: &mut ContactStats,
    ) {
        let row = &self.rows[s];
        let (x, r, m, v, w) = (row.x, row.r, row.m, row.v, row.w);
        let coef = &self.wall_coef[row.mat as usize];
        for (&wi, hist) in cands.iter().zip(hists.iter_mut()) {
            let mut acc_f = DVec3::ZERO;
            let mut acc_t = DVec3::ZERO;
            let mut any = false;
            let mut contact = |sc: SurfaceContact, h: &mut TangentialHistory| {
                let kin = ContactKinematics::sphere_wall(&sc, r, m, v, w)?;
                let cf = contact_force(coef, &kin, h, self.dt);
                acc_f += cf.force_i;
                acc_t += cf.torque_i;
                any = true;
                stats.wall_contacts += 1;
                stats.max_overlap_ratio = stats.max_overlap_ratio.max(kin.overlap / r);
                Some(())
            };
            let shape = &self.walls[wi as usize].shape;
            let old_len = hist.len();
            if old_len <= 64 {
                // Existing features are updated in place (marked in `seen`), new ones appended;
                // old ones not touched this step are dropped afterwards.
                let mut seen: u64 = 0;
                shape.for_each_contact(x, r, &mut |sc: SurfaceContact| match hist[..old_len]
                    .iter()
                    .position(|o| o.feature == sc.feature)
                {
                    Some(i) => {
                        if contact(sc, &mut hist[i].history).is_some() {
                            seen |= 1 << i;
                        }
                    }
                    None => {
                        let mut h = TangentialHistory::default();
                        if contact(sc, &mut h).is_some() {
                            hist.push(FeatureHistory {
                                feature: sc.feature,
                                history: h,
                            });
                        }
                    }
                });
                let all = if old_len == 64 {
                    u64::MAX
                } else {
                    (1u64 << old_len) - 1
                };
                if seen != all {
                    let mut i = 0usize;
                    hist.retain(|_| {
                        let keep = i >= old_len || seen & (1 << i) != 0;
                        i += 1;
                        keep
                    });
                }
            } else {
                // Many features of one wall at once (a finely faceted shape): rebuild the list.
                let old = std::mem::take(hist);
                shape.for_each_contact(x, r, &mut |sc: SurfaceContact| {
                    let mut h = old
                        .iter()
                        .find(|o| o.feature == sc.feature)
                        .map(|o| o.history)
                        .unwrap_or_default();
                    if contact(sc, &mut h).is_some() {
                        hist.push(FeatureHistory {
                            feature: sc.feature,
                            history: h,
                        });
                    }
                });
            }
            if any {
                *f += acc_f;
                *t += acc_t;
            }
        }
    }
}

/// One chunk's pair pass: [`ActiveBuf::collect`] of slots `c0..c1`, the batched kernel, and
/// [`apply_pairs`] into `sums` when given. Run through pulp's runtime dispatch
/// ([`ChunkPass::run`]), which compiles it once per x86 instruction set (SSE2, AVX2) and picks
/// the widest the CPU has: with AVX2 a kernel lane array is one register. Rust never fuses a
/// multiply and an add on its own, so every instruction set gives the same bits.
struct ChunkPass<'a, 'c> {
    ctx: &'a Ctx<'c>,
    nl: &'a NeighborList,
    c0: usize,
    c1: usize,
    /// Index of the first pair of `shear`.
    p_base: usize,
    shear: &'a mut [DVec3],
    buf: &'a mut ActiveBuf,
    /// First slot and end of the sums `sum_f`, `sum_t` to apply to.
    sums: Option<(usize, usize, &'a mut [DVec3], &'a mut [DVec3])>,
}

impl ChunkPass<'_, '_> {
    /// Runs the pass with the widest SIMD instruction set available; returns the largest
    /// overlap ratio.
    fn run(self) -> f64 {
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
            buf,
            sums,
        } = self;
        buf.collect(ctx.xr, nl, c0, c1, p_base, shear);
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
fn apply_pairs(buf: &ActiveBuf, s0: usize, s1: usize, sum_f: &mut [DVec3], sum_t: &mut [DVec3]) {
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

/// First phase of one block's pair pass: the contacts of its boundary layer, kept for
/// [`MainTask::run`] of this block and of the later blocks they reach, and those of its head
/// (kept for this block's [`MainTask::run`]).
pub(crate) struct EdgeTask<'a> {
    ctx: Ctx<'a>,
    nl: &'a NeighborList,
    /// Head `h0..h1` and boundary layer `e0..e1`.
    h0: usize,
    h1: usize,
    e0: usize,
    e1: usize,
    head_shear: &'a mut [DVec3],
    edge_shear: &'a mut [DVec3],
    head: &'a mut ActiveBuf,
    edge: &'a mut ActiveBuf,
    stats: &'a mut ContactStats,
}

impl EdgeTask<'_> {
    /// Evaluates the touching pairs of the head and of the boundary layer (histories
    /// advanced).
    pub(crate) fn run(self) {
        let ps = self.nl.pair_start();
        let mut stats = ContactStats::default();
        for (s0, s1, shear, buf) in [
            (self.h0, self.h1, self.head_shear, self.head),
            (self.e0, self.e1, self.edge_shear, self.edge),
        ] {
            let ratio = ChunkPass {
                ctx: &self.ctx,
                nl: self.nl,
                c0: s0,
                c1: s1,
                p_base: ps[s0] as usize,
                shear,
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
    ctx: Ctx<'a>,
    nl: &'a NeighborList,
    s0: usize,
    pre: usize,
    layer: usize,
    s1: usize,
    shear: &'a mut [DVec3],
    wall_hist: &'a mut [Vec<FeatureHistory>],
    buf: &'a mut ActiveBuf,
    earlier: &'a [ActiveBuf],
    /// [`Plan::reach`] of the earlier blocks.
    earlier_reach: &'a [usize],
    head: &'a ActiveBuf,
    edge: &'a ActiveBuf,
    edge_stats: ContactStats,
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

/// One block of packed rows, filled by the caller's own sweep when its storage is in slot
/// order ([`ContactModel::pack_blocks`]).
pub(crate) struct PackBlock<'a> {
    rows: &'a mut [kernel::Row],
    xr: &'a mut [kernel::Sphere4],
    reference: &'a [DVec3],
    /// The block's two largest displacements from the reference positions so far.
    top: TopTwo,
    skin: f64,
}

impl PackBlock<'_> {
    /// Packs the sphere at block position `i` and notes its displacement from its reference
    /// position (for [`PackBlock::moved`]).
    #[inline(always)]
    #[allow(clippy::too_many_arguments)]
    pub(crate) fn set(&mut self, i: usize, x: DVec3, v: DVec3, w: DVec3, r: f64, m: f64, mat: u32) {
        self.xr[i] = kernel::Sphere4 { x, r };
        self.rows[i] = kernel::Row { x, v, w, r, m, mat };
        self.top.push((x - self.reference[i]).length_squared());
    }

    /// The two largest displacements of the block's packed spheres and the list's skin.
    pub(crate) fn moved(&self) -> (TopTwo, f64) {
        (self.top, self.skin)
    }
}

/// Packs the kinematics of the spheres `order[..]` (storage indices) into `rows`; returns true
/// when a mass differs from `mass0` (the masses at the last pair-constant update, by slot).
fn pack_rows(
    rows: &mut [kernel::Row],
    xr: &mut [kernel::Sphere4],
    order: &[u32],
    mass0: &[f64],
    spheres: &Spheres,
) -> bool {
    let n = spheres.len();
    // Equal-length views: one bounds check per gathered sphere.
    let (x, v, w) = (
        &spheres.position[..n],
        &spheres.velocity[..n],
        &spheres.omega[..n],
    );
    let (r, m, mat) = (
        &spheres.radius[..n],
        &spheres.mass[..n],
        &spheres.material[..n],
    );
    let mut changed = false;
    for (((row, xr), &k), &m0) in rows.iter_mut().zip(xr.iter_mut()).zip(order).zip(mass0) {
        let k = k as usize;
        if k < n {
            *xr = kernel::Sphere4 { x: x[k], r: r[k] };
            *row = kernel::Row {
                x: x[k],
                v: v[k],
                w: w[k],
                r: r[k],
                m: m[k],
                mat: mat[k],
            };
            changed |= m[k].to_bits() != m0.to_bits();
        }
    }
    changed
}

/// `force[k] += sum_f[slot_of[k]]` (and the torques) for the given spheres.
fn add_sums(
    force: &mut [DVec3],
    torque: &mut [DVec3],
    slot_of: &[u32],
    sum_f: &[DVec3],
    sum_t: &[DVec3],
) {
    let n = sum_f.len().min(sum_t.len());
    let (sum_f, sum_t) = (&sum_f[..n], &sum_t[..n]);
    for ((f, t), &s) in force.iter_mut().zip(torque.iter_mut()).zip(slot_of) {
        let s = s as usize;
        if s < n {
            *f += sum_f[s];
            *t += sum_t[s];
        }
    }
}

impl ContactModel {
    /// A contact model: `materials[k]` is the contact material of spheres with
    /// [`Spheres::material`] `k`; `walls` are the static walls, all of `wall_material`; `skin`
    /// is the Verlet skin (m). Inputs are not validated here (see [`ContactModel::try_new`]);
    /// a negative or non-finite skin is treated as 0.
    pub fn new(
        materials: Vec<Material>,
        walls: Geometry,
        wall_material: Material,
        skin: f64,
    ) -> ContactModel {
        let n_mat = materials.len();
        let mut pair_coef = Vec::with_capacity(n_mat * n_mat);
        for a in &materials {
            for b in &materials {
                pair_coef.push(PairCoefficients::new(a, b));
            }
        }
        let wall_coef = materials
            .iter()
            .map(|a| PairCoefficients::new(a, &wall_material))
            .collect();
        ContactModel {
            materials,
            wall_material,
            walls,
            pair_coef,
            wall_coef,
            neighbor: NeighborList::new(skin),
            shear: Vec::new(),
            pair_const: Vec::new(),
            slot_mass: Vec::new(),
            wall_hist: Vec::new(),
            rows: Vec::new(),
            xr: Vec::new(),
            sum_f: Vec::new(),
            sum_t: Vec::new(),
            plan: Plan::default(),
            chunk_buf: Vec::new(),
            edge_buf: Vec::new(),
            head_buf: Vec::new(),
            edge_stats: Vec::new(),
            block_time: Vec::new(),
            identity_order: false,
            built_ids: Vec::new(),
            pending: None,
            simd: SimdLevel::Auto,
        }
    }

    /// Like [`ContactModel::new`], after validating every material, the geometry and the skin.
    pub fn try_new(
        materials: Vec<Material>,
        walls: Geometry,
        wall_material: Material,
        skin: f64,
    ) -> Result<ContactModel, ContactModelError> {
        for (index, m) in materials.iter().enumerate() {
            m.validate()
                .map_err(|source| ContactModelError::Material { index, source })?;
        }
        wall_material
            .validate()
            .map_err(|source| ContactModelError::Material {
                index: usize::MAX,
                source,
            })?;
        walls.validate()?;
        if !(skin.is_finite() && skin >= 0.0) {
            return Err(ContactModelError::Skin(skin));
        }
        Ok(Self::new(materials, walls, wall_material, skin))
    }

    /// Checks that every sphere has a contact material and a positive finite radius and mass
    /// (what [`ContactModel::accumulate`] relies on).
    pub fn check_spheres(&self, spheres: &Spheres) -> Result<(), ContactModelError> {
        for k in 0..spheres.len() {
            let id = spheres.id[k];
            let material = spheres.material[k];
            if material as usize >= self.materials.len() {
                return Err(ContactModelError::MaterialIndex {
                    id,
                    material,
                    available: self.materials.len(),
                });
            }
            for (field, value) in [("radius", spheres.radius[k]), ("mass", spheres.mass[k])] {
                if !(value.is_finite() && value > 0.0) {
                    return Err(ContactModelError::SphereField { id, field, value });
                }
            }
        }
        Ok(())
    }

    /// The contact materials (indexed like [`Spheres::material`]).
    pub fn materials(&self) -> &[Material] {
        &self.materials
    }

    /// The wall material.
    pub fn wall_material(&self) -> &Material {
        &self.wall_material
    }

    /// The walls.
    pub fn walls(&self) -> &Geometry {
        &self.walls
    }

    /// The neighbour list (pair and wall candidates, build count).
    pub fn neighbor(&self) -> &NeighborList {
        &self.neighbor
    }

    /// Instruction set of the pair pass (default [`SimdLevel::Auto`]).
    pub fn simd(&self) -> SimdLevel {
        self.simd
    }

    /// Sets the instruction set of the pair pass; every level gives the same bits, so this only
    /// changes the speed (and lets a test run the non-AVX2 path on an AVX2 machine).
    pub fn set_simd(&mut self, level: SimdLevel) {
        self.simd = level;
    }

    /// Bonded pairs (ordered or not) excluded from contact. Takes effect at once (the neighbour
    /// list is rebuilt at the next evaluation; histories of excluded pairs are dropped).
    pub fn set_excluded_pairs(&mut self, pairs: &[(SphereId, SphereId)]) {
        self.neighbor.set_excluded_pairs(pairs);
    }

    /// Forces a neighbour-list rebuild at the next evaluation (histories carry over).
    pub fn invalidate(&mut self) {
        self.neighbor.invalidate();
    }

    /// Adds the contact forces and torques of the current state into `force` / `torque`
    /// (indexed like `spheres`), advancing the tangential histories by `dt`. Rebuilds the
    /// neighbour list when needed (see [`NeighborList::needs_rebuild`]).
    ///
    /// # Panics
    /// If `force` or `torque` is shorter than `spheres`, or a sphere's material index has no
    /// contact material (checked by [`ContactModel::check_spheres`]).
    pub fn accumulate(
        &mut self,
        spheres: &Spheres,
        dt: f64,
        force: &mut [DVec3],
        torque: &mut [DVec3],
    ) -> ContactStats {
        self.evaluate(spheres, dt, force, torque)
    }

    /// [`ContactModel::accumulate`].
    fn evaluate(
        &mut self,
        spheres: &Spheres,
        dt: f64,
        force: &mut [DVec3],
        torque: &mut [DVec3],
    ) -> ContactStats {
        let n = spheres.len();
        let force = &mut force[..n];
        let torque = &mut torque[..n];
        let rebuilt = self.prepare(spheres);
        let threads = rayon::current_num_threads();
        let blocks = if threads > 1 && n >= PARALLEL_MIN_SPHERES {
            threads
        } else {
            1
        };
        self.ensure_plan(blocks);
        let parallel = self.plan.blocks() > 1;
        // Sphere data in slot (cell) order: local accesses in the pair pass.
        self.pack(spheres, parallel);
        let mut sum_f = std::mem::take(&mut self.sum_f);
        let mut sum_t = std::mem::take(&mut self.sum_t);
        sum_f.resize(n, DVec3::ZERO);
        sum_t.resize(n, DVec3::ZERO);
        let mut stats = self.run_pairs(dt, &mut sum_f, &mut sum_t);
        // Add the per-sphere contact sums (formed from zero in slot order) to the caller's.
        let slot_of = self.neighbor.slot_of();
        if parallel {
            force
                .par_chunks_mut(1024)
                .zip(torque.par_chunks_mut(1024))
                .zip(slot_of.par_chunks(1024))
                .for_each(|((f, t), so)| add_sums(f, t, so, &sum_f, &sum_t));
        } else {
            add_sums(force, torque, slot_of, &sum_f, &sum_t);
        }
        self.sum_f = sum_f;
        self.sum_t = sum_t;
        stats.rebuilt = rebuilt;
        stats
    }

    /// Rebuilds the neighbour list when needed ([`NeighborList::needs_rebuild`], or a restored
    /// state pending); true when it did.
    pub(crate) fn prepare(&mut self, spheres: &Spheres) -> bool {
        if self.pending.is_some()
            || self
                .neighbor
                .needs_rebuild(&spheres.position, &spheres.radius, &spheres.id)
        {
            self.rebuild(spheres, None);
            true
        } else {
            false
        }
    }

    /// True when the list is built, valid and its slot order is the storage order (after
    /// [`ContactModel::adopt_slot_order`] and no rebuild since).
    pub(crate) fn storage_is_slot_order(&self, n: usize) -> bool {
        self.neighbor.is_valid()
            && self.pending.is_none()
            && self.neighbor.len() == n
            && self.identity_order
    }

    /// The caller has permuted its storage into slot order (storage `s` = old storage
    /// `order()[s]`): from now on slot and storage index coincide until the next rebuild.
    pub(crate) fn adopt_slot_order(&mut self) {
        let order = self.neighbor.order();
        if self.built_ids.len() == order.len() {
            self.built_ids = order.iter().map(|&k| self.built_ids[k as usize]).collect();
        }
        self.neighbor.adopt_slot_order();
        self.identity_order = true;
    }

    /// Makes the slot blocks of the pair pass for `blocks` blocks (kept while the list and the
    /// block count are unchanged).
    pub(crate) fn ensure_plan(&mut self, blocks: usize) {
        let want = blocks.clamp(1, self.neighbor.len().max(1));
        if self.plan.build != self.neighbor.builds()
            || self.plan.blocks() != want
            || self.plan.slot.last().copied() != Some(self.neighbor.len())
        {
            // Relative cost per unit of work measured on the previous plan's blocks.
            let mut factor: Vec<(usize, usize, f64)> = Vec::new();
            if self.plan.blocks() == want && self.block_time.len() == want && want > 1 {
                let ps = self.neighbor.pair_start();
                let ws = self.neighbor.wall_start();
                let n = self.neighbor.len();
                for (w, &t) in self.plan.slot.windows(2).zip(&self.block_time) {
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
            self.plan = Plan::new(&self.neighbor, want, &factor);
            self.block_time.clear();
        }
        let b = self.plan.blocks();
        self.chunk_buf.resize_with(b, ActiveBuf::default);
        self.edge_buf.resize_with(b, ActiveBuf::default);
        self.head_buf.resize_with(b, ActiveBuf::default);
        self.edge_stats.resize(b, ContactStats::default());
    }

    /// Records the measured time (s) of each block of the current plan in one step: the next
    /// plan (at the next list rebuild) balances the blocks by these costs.
    pub(crate) fn record_block_times(&mut self, seconds: &[f64]) {
        let b = self.plan.blocks();
        if b < 2 || seconds.len() != b || seconds.iter().any(|t| !(t.is_finite() && *t > 0.0)) {
            return;
        }
        // The minimum over the plan's steps: a thread that the host preempts only ever adds
        // time to its block, and one inflated sample must not shift the next plan's split.
        if self.block_time.len() != b {
            self.block_time = seconds.to_vec();
        } else {
            for (m, &t) in self.block_time.iter_mut().zip(seconds) {
                *m = m.min(t);
            }
        }
    }

    /// Slot bounds of the pair-pass blocks (blocks + 1 entries).
    pub(crate) fn block_slots(&self) -> &[usize] {
        &self.plan.slot
    }

    /// Packs the kinematics of every sphere into slot order (gathered through the list's
    /// order) and refreshes the pair constants if a mass changed.
    pub(crate) fn pack(&mut self, spheres: &Spheres, parallel: bool) {
        let n = spheres.len();
        let order = self.neighbor.order();
        self.rows.resize(n, kernel::Row::default());
        self.xr.resize(n, kernel::Sphere4::default());
        let mass_changed = if parallel {
            self.rows
                .par_chunks_mut(1024)
                .zip(self.xr.par_chunks_mut(1024))
                .zip(order.par_chunks(1024))
                .zip(self.slot_mass.par_chunks(1024))
                .map(|(((rows, xr), ord), m0)| pack_rows(rows, xr, ord, m0, spheres))
                .reduce(|| false, |a, b| a | b)
        } else {
            pack_rows(
                &mut self.rows,
                &mut self.xr,
                order,
                &self.slot_mass,
                spheres,
            )
        };
        if mass_changed {
            // A mass changed without a rebuild: refresh m* of every pair.
            self.update_pair_constants();
        }
    }

    /// The packed rows split by the plan's blocks, for a caller whose storage is in slot order
    /// ([`ContactModel::storage_is_slot_order`]) and whose masses never change.
    pub(crate) fn pack_blocks(&mut self) -> Vec<PackBlock<'_>> {
        let n = self.neighbor.len();
        self.rows.resize(n, kernel::Row::default());
        self.xr.resize(n, kernel::Sphere4::default());
        let skin = self.neighbor.skin();
        let reference = self.neighbor.reference_positions();
        let bounds = &self.plan.slot;
        par::split_mut(&mut self.rows[..n], bounds)
            .into_iter()
            .zip(par::split_mut(&mut self.xr[..n], bounds))
            .enumerate()
            .map(|(b, (rows, xr))| PackBlock {
                rows,
                xr,
                reference: &reference[bounds[b]..bounds[b + 1]],
                top: TopTwo::default(),
                skin,
            })
            .collect()
    }

    /// The boundary-layer tasks of the plan's blocks (first phase; rows packed).
    pub(crate) fn edge_tasks(&mut self, dt: f64) -> Vec<EdgeTask<'_>> {
        let pb = self.plan.pair_bounds(&self.neighbor);
        let n_pairs = *pb.last().unwrap_or(&0);
        let ctx = ctx_of!(self, dt);
        let nl = &self.neighbor;
        let plan = &self.plan;
        let mut pieces = par::split_mut(&mut self.shear[..n_pairs], &pb).into_iter();
        let mut tasks = Vec::with_capacity(plan.blocks());
        for (b, ((edge, head), stats)) in self
            .edge_buf
            .iter_mut()
            .zip(self.head_buf.iter_mut())
            .zip(self.edge_stats.iter_mut())
            .enumerate()
            .take(plan.blocks())
        {
            let (Some(head_shear), Some(_), Some(edge_shear)) =
                (pieces.next(), pieces.next(), pieces.next())
            else {
                break;
            };
            tasks.push(EdgeTask {
                ctx,
                nl,
                h0: plan.slot[b],
                h1: plan.pre[b],
                e0: plan.layer[b],
                e1: plan.slot[b + 1],
                head_shear,
                edge_shear,
                head,
                edge,
                stats,
            });
        }
        tasks
    }

    /// The main tasks of the plan's blocks (second phase, after every [`EdgeTask`] ran).
    pub(crate) fn main_tasks(&mut self, dt: f64) -> Vec<MainTask<'_>> {
        let pb = self.plan.pair_bounds(&self.neighbor);
        let n_pairs = *pb.last().unwrap_or(&0);
        let ctx = ctx_of!(self, dt);
        let nl = &self.neighbor;
        let plan = &self.plan;
        let ws = nl.wall_start();
        let n_cand = nl.wall_candidates().len();
        let wb: Vec<usize> = plan.slot.iter().map(|&s| ws[s] as usize).collect();
        let hist = par::split_mut(&mut self.wall_hist[..n_cand], &wb);
        let pieces = par::split_mut(&mut self.shear[..n_pairs], &pb);
        let edge_buf = &self.edge_buf;
        let head_buf = &self.head_buf;
        let edge_stats = &self.edge_stats;
        pieces
            .into_iter()
            .skip(1)
            .step_by(3)
            .zip(hist)
            .zip(self.chunk_buf.iter_mut())
            .enumerate()
            .map(|(b, ((shear, wall_hist), buf))| MainTask {
                ctx,
                nl,
                s0: plan.slot[b],
                pre: plan.pre[b],
                layer: plan.layer[b],
                s1: plan.slot[b + 1],
                shear,
                wall_hist,
                buf,
                earlier: &edge_buf[..b],
                earlier_reach: &plan.reach[..b],
                head: &head_buf[b],
                edge: &edge_buf[b],
                edge_stats: edge_stats[b],
            })
            .collect()
    }

    /// Both phases of the pair pass into slot-ordered sums (rayon when the plan has more
    /// than one block).
    fn run_pairs(&mut self, dt: f64, sum_f: &mut [DVec3], sum_t: &mut [DVec3]) -> ContactStats {
        let bounds = self.plan.slot.clone();
        let parallel = self.plan.blocks() > 1;
        let edges = self.edge_tasks(dt);
        if parallel {
            edges.into_par_iter().for_each(EdgeTask::run);
        } else {
            edges.into_iter().for_each(EdgeTask::run);
        }
        let n = *bounds.last().unwrap_or(&0);
        let fb = par::split_mut(&mut sum_f[..n], &bounds);
        let tb = par::split_mut(&mut sum_t[..n], &bounds);
        let tasks = self.main_tasks(dt);
        if parallel {
            tasks
                .into_par_iter()
                .zip(fb)
                .zip(tb)
                .map(|((task, f), t)| task.run(f, t))
                .reduce(ContactStats::default, ContactStats::merge)
        } else {
            tasks
                .into_iter()
                .zip(fb)
                .zip(tb)
                .map(|((task, f), t)| task.run(f, t))
                .fold(ContactStats::default(), ContactStats::merge)
        }
    }

    /// Rebuilds the neighbour list and moves the histories onto it. With `reference`, the list
    /// is built from those positions (restart) instead of the current ones.
    fn rebuild(&mut self, spheres: &Spheres, reference: Option<&[DVec3]>) {
        let n = spheres.len();
        let pending = self.pending.take();
        // Old state as (owner, other, shear owner→other) by current storage index, owner < other.
        let mut carry: Vec<(u32, u32, DVec3)> = Vec::new();
        let mut wall_carry: Vec<(u32, u32, Vec<FeatureHistory>)> = Vec::new();
        let same_storage = self.built_ids.as_slice() == spheres.id.as_slice();
        let index_of = |ids: &[SphereId]| -> Vec<(SphereId, u32)> {
            let mut v: Vec<(SphereId, u32)> = ids
                .iter()
                .enumerate()
                .map(|(k, &i)| (i, k as u32))
                .collect();
            v.sort_unstable();
            v
        };
        let lookup = |map: &[(SphereId, u32)], id: SphereId| -> Option<u32> {
            map.binary_search_by_key(&id, |e| e.0)
                .ok()
                .map(|p| map[p].1)
        };
        // Fast path: the old list's slots are the storage indices (the caller adopted the slot
        // order) and the sphere set is unchanged, so each old pair is (storage a, storage b)
        // with a < b and its history can be moved straight onto the new list by slot lookup.
        let fast = pending.is_none()
            && same_storage
            && self.identity_order
            && self.neighbor.len() == n
            && self.shear.len() == self.neighbor.pair_count();
        let old_csr = fast.then(|| {
            (
                self.neighbor.pair_start().to_vec(),
                self.neighbor.pair_second_slot().to_vec(),
                std::mem::take(&mut self.shear),
            )
        });
        if pending.is_none() {
            let old_pairs = if fast {
                Vec::new()
            } else {
                self.neighbor.pairs()
            };
            let remap: Option<Vec<(SphereId, u32)>> =
                (!same_storage).then(|| index_of(&spheres.id));
            let map_old = |k: u32| -> Option<u32> {
                match &remap {
                    None => Some(k),
                    Some(map) => lookup(map, self.built_ids[k as usize]),
                }
            };
            for (p, &(a, b)) in old_pairs.iter().enumerate() {
                let s = self.shear[p];
                if !s.to_array().iter().any(|c| c.to_bits() != 0) {
                    continue;
                }
                if let (Some(a), Some(b)) = (map_old(a), map_old(b)) {
                    if a < b {
                        carry.push((a, b, s));
                    } else {
                        carry.push((b, a, -s));
                    }
                }
            }
            let ws = self.neighbor.wall_start();
            let wc = self.neighbor.wall_candidates();
            let old_order = self.neighbor.order();
            for s in 0..ws.len().saturating_sub(1) {
                for c in ws[s] as usize..ws[s + 1] as usize {
                    let h = std::mem::take(&mut self.wall_hist[c]);
                    if h.is_empty() {
                        continue;
                    }
                    if let Some(nk) = map_old(old_order[s]) {
                        wall_carry.push((nk, wc[c], h));
                    }
                }
            }
        }
        // Build the new list.
        match reference {
            Some(x) => self
                .neighbor
                .build(x, &spheres.radius, &spheres.id, &self.walls),
            None => {
                self.neighbor
                    .build(&spheres.position, &spheres.radius, &spheres.id, &self.walls)
            }
        }
        self.built_ids.clear();
        self.built_ids.extend_from_slice(&spheres.id);
        self.identity_order = false;
        if let Some(state) = pending {
            // Restart: histories from the saved state (already validated by import_state).
            let map = index_of(&spheres.id);
            for rec in &state.pairs {
                if let (Some(a), Some(b)) = (lookup(&map, rec.i), lookup(&map, rec.j)) {
                    let s = rec.history.shear;
                    if a < b {
                        carry.push((a, b, s));
                    } else {
                        carry.push((b, a, -s));
                    }
                }
            }
            for rec in &state.walls {
                if let Some(k) = lookup(&map, rec.sphere) {
                    let h = FeatureHistory {
                        feature: rec.feature,
                        history: rec.history,
                    };
                    match wall_carry.last_mut() {
                        Some(last) if last.0 == k && last.1 == rec.wall => last.2.push(h),
                        _ => wall_carry.push((k, rec.wall, vec![h])),
                    }
                }
            }
        }
        self.slot_mass.clear();
        self.slot_mass.resize(n, f64::NAN);
        self.update_pair_constants_from(spheres);
        // Pairs: per-owner CSR of carried histories, then one scan per new pair.
        let n_pairs = self.neighbor.pair_count();
        self.shear.clear();
        self.shear.resize(n_pairs, DVec3::ZERO);
        if let Some((old_ps, old_pj, old_shear)) = old_csr {
            // Each new pair takes the non-zero old history of the same two spheres (old slots
            // are the storage indices), with the sign flipped when the new list orders them
            // the other way round. Gathered per new pair, in parallel over blocks of slots.
            fill_pairs(&self.neighbor, &mut self.shear, |a, b| {
                let (lo, hi, sign) = if a < b { (a, b, 1.0) } else { (b, a, -1.0) };
                let (p0, p1) = (old_ps[lo] as usize, old_ps[lo + 1] as usize);
                let p = old_pj[p0..p1].iter().position(|&t| t as usize == hi)?;
                let sh = old_shear[p0 + p];
                sh.to_array()
                    .iter()
                    .any(|c| c.to_bits() != 0)
                    .then(|| sh * sign)
            });
        }
        if !carry.is_empty() {
            let mut start = vec![0u32; n + 1];
            for &(a, _, _) in &carry {
                start[a as usize + 1] += 1;
            }
            for k in 0..n {
                start[k + 1] += start[k];
            }
            let mut entries = vec![(0u32, DVec3::ZERO); carry.len()];
            let mut cursor = start[..n].to_vec();
            for &(a, b, s) in &carry {
                let c = &mut cursor[a as usize];
                entries[*c as usize] = (b, s);
                *c += 1;
            }
            let order = self.neighbor.order();
            let ps = self.neighbor.pair_start();
            let pj = self.neighbor.pair_second_slot();
            for (slot, &a) in order.iter().enumerate() {
                for p in ps[slot] as usize..ps[slot + 1] as usize {
                    let b = order[pj[p] as usize];
                    let (lo, hi, sign) = if a < b { (a, b, 1.0) } else { (b, a, -1.0) };
                    let list =
                        &entries[start[lo as usize] as usize..start[lo as usize + 1] as usize];
                    if let Some(e) = list.iter().find(|e| e.0 == hi) {
                        self.shear[p] = e.1 * sign;
                    }
                }
            }
        }
        // Walls: carried (sphere, wall) histories onto the new candidates (binary search).
        let ws = self.neighbor.wall_start();
        let wc = self.neighbor.wall_candidates();
        self.wall_hist.clear();
        self.wall_hist.resize_with(wc.len(), Vec::new);
        if !wall_carry.is_empty() {
            if !wall_carry.is_sorted_by_key(|e| (e.0, e.1)) {
                wall_carry.sort_by_key(|e| (e.0, e.1));
            }
            let order = self.neighbor.order();
            for s in 0..n {
                for c in ws[s] as usize..ws[s + 1] as usize {
                    let key = (order[s], wc[c]);
                    if let Ok(i) = wall_carry.binary_search_by_key(&key, |e| (e.0, e.1)) {
                        self.wall_hist[c] = std::mem::take(&mut wall_carry[i].2);
                    }
                }
            }
        }
    }

    /// Recomputes the per-pair constants from the packed rows (after a mass change).
    fn update_pair_constants(&mut self) {
        let rows = &self.rows;
        for (s, m) in self.slot_mass.iter_mut().enumerate() {
            *m = rows[s].m;
        }
        let ps = self.neighbor.pair_start();
        let pj = self.neighbor.pair_second_slot();
        self.pair_const.clear();
        for (s, w) in ps.windows(2).enumerate() {
            let a = &rows[s];
            for &t in &pj[w[0] as usize..w[1] as usize] {
                let b = &rows[t as usize];
                self.pair_const
                    .push(kernel::PairConst::new(a.r, b.r, a.m, b.m));
            }
        }
    }

    /// Computes the per-pair constants of the freshly built list from the sphere storage (in
    /// parallel over blocks of slots; each constant from the same inputs either way).
    fn update_pair_constants_from(&mut self, spheres: &Spheres) {
        let order = self.neighbor.order();
        for (s, m) in self.slot_mass.iter_mut().enumerate() {
            *m = spheres.mass[order[s] as usize];
        }
        self.pair_const.clear();
        self.pair_const
            .resize(self.neighbor.pair_count(), kernel::PairConst::default());
        let (radius, mass) = (&spheres.radius, &spheres.mass);
        fill_pairs(&self.neighbor, &mut self.pair_const, |a, t| {
            Some(kernel::PairConst::new(
                radius[a], radius[t], mass[a], mass[t],
            ))
        });
    }

    /// The complete restartable state: neighbour-list reference and all non-zero histories,
    /// keyed by ids (see the module docs).
    pub fn export_state(&self) -> ContactState {
        let reference = self
            .built_ids
            .iter()
            .copied()
            .zip(self.neighbor.reference_positions().iter().copied())
            .collect();
        let ids = &self.built_ids;
        let mut pairs: Vec<PairHistoryRecord> = Vec::new();
        for (p, (a, b)) in self.neighbor.pairs().into_iter().enumerate() {
            let s = self.shear[p];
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
        let ws = self.neighbor.wall_start();
        let wc = self.neighbor.wall_candidates();
        let order = self.neighbor.order();
        for s in 0..ws.len().saturating_sub(1) {
            for c in ws[s] as usize..ws[s + 1] as usize {
                for h in &self.wall_hist[c] {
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

    /// Restores a state written by [`ContactModel::export_state`] for the same set of spheres
    /// (ids; storage order may differ): rebuilds the neighbour list from the saved reference
    /// positions and installs the histories, so the next [`ContactModel::accumulate`] continues
    /// exactly as the run that was saved.
    pub fn import_state(
        &mut self,
        state: &ContactState,
        spheres: &Spheres,
    ) -> Result<(), ContactModelError> {
        let n = spheres.len();
        let mut map: Vec<(SphereId, u32)> = spheres
            .id
            .iter()
            .enumerate()
            .map(|(k, &i)| (i, k as u32))
            .collect();
        map.sort_unstable();
        let lookup = |id: SphereId| {
            map.binary_search_by_key(&id, |e| e.0)
                .ok()
                .map(|p| map[p].1)
        };
        let mut reference = vec![DVec3::NAN; n];
        for &(id, x) in &state.reference {
            let Some(k) = lookup(id) else {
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
        self.pending = Some(state.clone());
        self.rebuild(spheres, Some(&reference));
        // Verify that every saved history landed on a candidate.
        let installed = self.export_state();
        for rec in &state.pairs {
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
        for rec in &state.walls {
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
}
