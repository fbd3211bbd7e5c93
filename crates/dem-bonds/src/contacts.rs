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
//! from the pair's first member to its second. What happens when a pair's contact opens is
//! [`PairHistory`] ([`ContactModel::set_pair_history`], [`crate::DemConfig::pair_history`]):
//!
//! * [`PairHistory::ClearOnSeparation`] (default, physical): a pair that is not touching at an
//!   evaluation has zero history, so a re-contact starts from zero shear.
//! * [`PairHistory::KeepUntilRebuild`] (LIGGGHTS 3.8.0 for sphere pairs, measured against it in
//!   `tests/liggghts_recontact.rs`): a separated pair keeps its last history while it stays in
//!   the neighbour list and resumes it if it touches again before the next rebuild; at a
//!   rebuild only the pairs that touched at the last evaluation keep their history (a per-pair
//!   touch flag written by the pair pass). Results then depend on when the list is rebuilt.
//!
//! Each sphere–wall candidate carries one history per touching wall feature, cleared when that
//! contact opens in both modes (LIGGGHTS does the same for walls). When the neighbour list is
//! rebuilt, the non-zero histories move to the
//! new list by matching the unordered storage-index pair (a per-sphere CSR walk, no hashing), with
//! the sign flipped when the pair's orientation changed; wall histories move by `(sphere, wall)`
//! key. [`ContactModel::export_state`] / [`ContactModel::import_state`] write and read the
//! complete state keyed by stable ids (pairs by `(lo id, hi id)` with the shear oriented from
//! `lo` to `hi`; walls by `(sphere id, wall index, feature id)`), together with the neighbour
//! list's build-time reference positions, so that a restarted run rebuilds the same list and
//! continues bitwise identically (with [`PairHistory::KeepUntilRebuild`] the kept histories of
//! separated pairs are part of the state, and the touch flags are recomputed from the positions
//! at the import, those of the saved run's last evaluation).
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

// The phases, each module using only the ones above it in this list: plain data (`types`), the
// batched pair kernel (`kernel`), the slot blocks (`plan`), history transfer and the restartable
// state (`history`, `state`), packing (`pack`), the evaluation view (`ctx`), the chunk pass
// (`chunk`), the wall pass (`walls`), the two block phases (`blocks`), the sums (`sums`).
mod blocks;
mod chunk;
mod ctx;
mod history;
mod kernel;
mod pack;
mod plan;
mod state;
mod sums;
mod types;
mod walls;

pub(crate) use blocks::{EdgeTask, MainTask};
pub(crate) use pack::PackBlock;
pub use types::{
    ContactModelError, ContactState, ContactStats, PairHistoryRecord, SimdLevel, WallHistoryRecord,
};

use crate::neighbor::{NeighborList, TopTwo};
use crate::par;
use crate::spheres::{SphereId, Spheres};
use chunk::ActiveBuf;
use contact_hertz::{Material, PairCoefficients};
use ctx::Ctx;
use geometry::Geometry;
use glam::DVec3;
use pack::pack_rows;
use plan::Plan;
use rayon::prelude::*;
use types::FeatureHistory;

/// What a sphere pair's tangential history does when its contact opens (module docs,
/// "History"). Sphere–wall histories are cleared when a wall contact opens in either mode.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum PairHistory {
    /// The physical default: the history is zeroed at the first evaluation at which the pair
    /// does not touch, so a re-contact starts from zero shear.
    #[default]
    ClearOnSeparation,
    /// LIGGGHTS 3.8.0's sphere–sphere behaviour (measured, `tests/liggghts_recontact.rs`): a
    /// separated pair keeps its last history while it stays in the neighbour list and resumes
    /// it on re-contact; a list rebuild keeps only the histories of the pairs that touched at
    /// the last evaluation. Trajectories then depend on the rebuild schedule; use it to replay
    /// LIGGGHTS runs.
    KeepUntilRebuild,
}

/// Below this many spheres the single-thread fused path is used even in a multi-thread pool
/// (the result is the same; only the speed differs).
const PARALLEL_MIN_SPHERES: usize = 512;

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
    pair_history: PairHistory,
    /// With [`PairHistory::KeepUntilRebuild`]: per pair of the list, whether it touched at the
    /// last evaluation (indexed like `shear`); empty otherwise.
    touch: Vec<bool>,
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
            pair_history: PairHistory::default(),
            touch: Vec::new(),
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

    /// What a sphere pair's tangential history does when its contact opens (default
    /// [`PairHistory::ClearOnSeparation`]).
    pub fn pair_history(&self) -> PairHistory {
        self.pair_history
    }

    /// Sets what a sphere pair's tangential history does when its contact opens. Switching to
    /// [`PairHistory::ClearOnSeparation`] clears the kept histories of the pairs that did not
    /// touch at the last evaluation; switching to [`PairHistory::KeepUntilRebuild`] keeps the
    /// current (touching pairs') histories.
    pub fn set_pair_history(&mut self, mode: PairHistory) {
        if mode == self.pair_history {
            return;
        }
        match mode {
            PairHistory::ClearOnSeparation => {
                self.clear_separated();
                self.touch = Vec::new();
            }
            PairHistory::KeepUntilRebuild => {
                self.touch = self.shear.iter().map(|&s| history::nonzero(s)).collect();
            }
        }
        self.pair_history = mode;
    }

    /// True with [`PairHistory::KeepUntilRebuild`].
    fn keeps(&self) -> bool {
        self.pair_history == PairHistory::KeepUntilRebuild
    }

    /// Zeroes the history of every pair that did not touch at the last evaluation (kept
    /// histories, [`PairHistory::KeepUntilRebuild`]).
    fn clear_separated(&mut self) {
        if self.touch.len() == self.shear.len() {
            for (s, &t) in self.shear.iter_mut().zip(&self.touch) {
                if !t {
                    *s = DVec3::ZERO;
                }
            }
        }
    }

    /// The touch flags split at the pair bounds `pb` like the shears (or as many empty
    /// slices with [`PairHistory::ClearOnSeparation`]).
    fn split_touch<'a>(touch: &'a mut [bool], pb: &[usize], keep: bool) -> Vec<&'a mut [bool]> {
        if keep {
            let n = *pb.last().unwrap_or(&0);
            par::split_mut(&mut touch[..n], pb)
        } else {
            pb.windows(2)
                .map(|_| -> &'a mut [bool] { &mut [] })
                .collect()
        }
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
        sums::add_to_caller(
            parallel,
            force,
            torque,
            self.neighbor.slot_of(),
            &sum_f,
            &sum_t,
        );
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
            let factor = plan::measured_factors(&self.plan, &self.neighbor, &self.block_time, want);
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
        let keep = self.pair_history == PairHistory::KeepUntilRebuild;
        let mut touches = Self::split_touch(&mut self.touch, &pb, keep).into_iter();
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
            let (Some(head_touch), Some(_), Some(edge_touch)) =
                (touches.next(), touches.next(), touches.next())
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
                head_touch,
                edge_touch,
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
        let keep = self.pair_history == PairHistory::KeepUntilRebuild;
        let touches = Self::split_touch(&mut self.touch, &pb, keep);
        let edge_buf = &self.edge_buf;
        let head_buf = &self.head_buf;
        let edge_stats = &self.edge_stats;
        pieces
            .into_iter()
            .skip(1)
            .step_by(3)
            .zip(touches.into_iter().skip(1).step_by(3))
            .zip(hist)
            .zip(self.chunk_buf.iter_mut())
            .enumerate()
            .map(|(b, (((shear, touch), wall_hist), buf))| MainTask {
                ctx,
                nl,
                s0: plan.slot[b],
                pre: plan.pre[b],
                layer: plan.layer[b],
                s1: plan.slot[b + 1],
                shear,
                touch,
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

    /// Rebuilds the neighbour list and moves the histories onto it ([`history`]). With
    /// `reference`, the list is built from those positions (restart) instead of the current
    /// ones.
    fn rebuild(&mut self, spheres: &Spheres, reference: Option<&[DVec3]>) {
        let n = spheres.len();
        let pending = self.pending.take();
        if pending.is_none() && self.keeps() {
            // Kept histories of pairs that did not touch at the last evaluation end here.
            self.clear_separated();
        }
        // Fast path: the old list's slots are the storage indices (the caller adopted the slot
        // order) and the sphere set is unchanged, so each old pair is (storage a, storage b)
        // with a < b and its history can be moved straight onto the new list by slot lookup.
        let fast = pending.is_none()
            && self.built_ids.as_slice() == spheres.id.as_slice()
            && self.identity_order
            && self.neighbor.len() == n
            && self.shear.len() == self.neighbor.pair_count();
        let old_csr: Option<history::SlotCsr> = fast.then(|| {
            (
                self.neighbor.pair_start().to_vec(),
                self.neighbor.pair_second_slot().to_vec(),
                std::mem::take(&mut self.shear),
            )
        });
        // Old state by current storage index (before the build).
        let mut carry = match pending {
            None => history::Carry::from_list(
                &self.neighbor,
                &self.shear,
                &mut self.wall_hist,
                &self.built_ids,
                &spheres.id,
                fast,
            ),
            Some(_) => history::Carry::default(),
        };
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
            carry = history::Carry::from_state(&state, &spheres.id);
        }
        self.slot_mass.clear();
        self.slot_mass.resize(n, f64::NAN);
        self.update_pair_constants_from(spheres);
        self.shear.clear();
        self.shear.resize(self.neighbor.pair_count(), DVec3::ZERO);
        if let Some(old) = old_csr {
            history::transfer_same_slots(&self.neighbor, &mut self.shear, old);
        }
        history::place_pairs(&self.neighbor, n, &carry.pairs, &mut self.shear);
        self.wall_hist = history::place_walls(&self.neighbor, n, carry.walls);
        if self.keeps() {
            // Only touching pairs' histories were carried: they count as touching until the
            // next evaluation.
            self.touch.clear();
            self.touch
                .extend(self.shear.iter().map(|&s| history::nonzero(s)));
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
        history::fill_pairs(&self.neighbor, &mut self.pair_const, |a, t| {
            Some(kernel::PairConst::new(
                radius[a], radius[t], mass[a], mass[t],
            ))
        });
    }

    /// The complete restartable state: neighbour-list reference and all non-zero histories,
    /// keyed by ids (see the module docs).
    pub fn export_state(&self) -> ContactState {
        state::export(
            &self.built_ids,
            &self.neighbor,
            &self.shear,
            &self.wall_hist,
        )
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
        let reference = state::reference_positions(state, spheres)?;
        self.pending = Some(state.clone());
        self.rebuild(spheres, Some(&reference));
        if self.keeps() {
            // A saved history of a pair that does not touch now (a kept one) was not touching
            // at the saved run's last evaluation (at these positions) either.
            let mut hit = vec![false; self.neighbor.pair_count()];
            let (x, r) = (&spheres.position, &spheres.radius);
            history::fill_pairs(&self.neighbor, &mut hit, |a, b| {
                let dist2 = (x[a] - x[b]).length_squared();
                let rsum = r[a] + r[b];
                Some(dist2 < rsum * rsum && dist2 > 0.0)
            });
            for (t, h) in self.touch.iter_mut().zip(hit) {
                *t &= h;
            }
        }
        // Verify that every saved history landed on a candidate.
        state::verify_installed(state, &self.export_state())
    }
}
