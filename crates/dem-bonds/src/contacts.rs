//! Sphere–sphere and sphere–wall contacts for the DEM (seed eq 9, DESIGN §3): Hertz normal force
//! with restitution damping, Mindlin tangential history spring with Coulomb cap and CDT rolling
//! friction, all from [`contact_hertz::contact_force`] (LIGGGHTS 3.8 conventions, see that
//! crate's docs), over the candidates of a [`NeighborList`].
//!
//! # History
//!
//! Each candidate pair carries its tangential history (the stored shear displacement), oriented
//! from the pair's first member to its second; a pair that is not touching has zero history
//! (LIGGGHTS: history is erased when a contact opens). Each sphere–wall candidate carries one
//! history per touching wall feature. When the neighbour list is rebuilt, histories move to the
//! new list by matching the unordered storage-index pair (a per-sphere CSR walk, no hashing), with
//! the sign flipped when the pair's orientation changed; wall histories move by a sorted merge on
//! `(sphere, wall)`. [`ContactModel::export_state`] / [`ContactModel::import_state`] write and
//! read the complete state keyed by stable ids (pairs by `(lo id, hi id)` with the shear oriented
//! from `lo` to `hi`; walls by `(sphere id, wall index, feature id)`), together with the
//! neighbour list's build-time reference positions, so that a restarted run rebuilds the same
//! list and continues bitwise identically.
//!
//! # Determinism and parallelism
//!
//! The force on sphere `k` is accumulated in a fixed order that depends only on the neighbour
//! list (itself a function of the build-time state): first the caller's value, then the
//! reactions of the pairs in which `k` is the second member (ascending pair index), then the sum
//! of `k`'s own pairs (as first member; summed from zero), then the sum over `k`'s candidate
//! walls (each wall summed from zero over its features). With one thread this is done in a
//! single fused pass (pairs in slot order scatter directly: a pair's second member always sits
//! at a later slot, so its reactions arrive before its own block is added); with more threads
//! pair forces are computed in parallel into a per-pair buffer and gathered per sphere in the
//! same order. The results are therefore **bitwise identical for any number of threads**.
//! A neighbour-list rebuild reorders the sums (the cell order changes), so runs that rebuild at
//! different steps agree only to rounding.

// CSR walks index several parallel arrays by the same position.
#![allow(clippy::needless_range_loop)]

use crate::neighbor::NeighborList;
use crate::spheres::{SphereId, Spheres};
use contact_hertz::{
    ContactError, ContactForce, ContactKinematics, Material, PairCoefficients, TangentialHistory,
    contact_force,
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
    fn merge(self, o: Self) -> Self {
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

/// A pair's reaction on its second member, for the parallel gather.
#[derive(Debug, Clone, Copy, Default)]
struct Reaction {
    force: DVec3,
    torque: DVec3,
    active: bool,
}

/// Per-slot sum of a sphere's own pairs, for the parallel gather.
#[derive(Debug, Clone, Copy, Default)]
struct OwnSum {
    force: DVec3,
    torque: DVec3,
    active: bool,
}

/// Hertz–Mindlin–CDT contact forces over a Verlet neighbour list, with history (seed eq 9).
#[derive(Debug, Clone)]
pub struct ContactModel {
    materials: Vec<Material>,
    wall_material: Material,
    walls: Geometry,
    pair_coef: Vec<PairCoefficients>,
    wall_coef: Vec<PairCoefficients>,
    neighbor: NeighborList,
    shear: Vec<DVec3>,
    wall_hist: Vec<Vec<FeatureHistory>>,
    reaction: Vec<Reaction>,
    own: Vec<OwnSum>,
    built_ids: Vec<SphereId>,
    pending: Option<ContactState>,
}

/// Read-only view of everything a contact evaluation needs.
struct Ctx<'a> {
    x: &'a [DVec3],
    r: &'a [f64],
    m: &'a [f64],
    v: &'a [DVec3],
    w: &'a [DVec3],
    mat: &'a [u32],
    coef: &'a [PairCoefficients],
    wall_coef: &'a [PairCoefficients],
    n_mat: usize,
    walls: &'a [Wall],
    dt: f64,
}

impl Ctx<'_> {
    /// Force of pair `(a, b)` with its history `shear` (updated; zeroed when not touching).
    /// Returns the force and the overlap ratio when touching.
    #[inline(always)]
    fn pair(&self, a: usize, b: usize, shear: &mut DVec3) -> Option<(ContactForce, f64)> {
        let (xa, xb) = (self.x[a], self.x[b]);
        let (ra, rb) = (self.r[a], self.r[b]);
        let sum = ra + rb;
        if (xa - xb).length_squared() >= sum * sum {
            *shear = DVec3::ZERO;
            return None;
        }
        let Some(kin) = ContactKinematics::sphere_sphere(
            xa, xb, ra, rb, self.m[a], self.m[b], self.v[a], self.v[b], self.w[a], self.w[b],
        ) else {
            *shear = DVec3::ZERO;
            return None;
        };
        let coef = &self.coef[self.mat[a] as usize * self.n_mat + self.mat[b] as usize];
        let mut h = TangentialHistory { shear: *shear };
        let cf = contact_force(coef, &kin, &mut h, self.dt);
        *shear = h.shear;
        Some((cf, kin.overlap / ra.min(rb)))
    }

    /// Adds the wall forces of sphere `k` (candidates `cands`, histories `hists`) to `f`, `t`.
    #[inline]
    #[allow(clippy::too_many_arguments)]
    fn walls_of(
        &self,
        k: usize,
        cands: &[u32],
        hists: &mut [Vec<FeatureHistory>],
        old: &mut Vec<FeatureHistory>,
        f: &mut DVec3,
        t: &mut DVec3,
        stats: &mut ContactStats,
    ) {
        let (x, r) = (self.x[k], self.r[k]);
        let (m, v, w) = (self.m[k], self.v[k], self.w[k]);
        let coef = &self.wall_coef[self.mat[k] as usize];
        for (&wi, hist) in cands.iter().zip(hists.iter_mut()) {
            old.clear();
            old.append(hist);
            let mut acc_f = DVec3::ZERO;
            let mut acc_t = DVec3::ZERO;
            let mut any = false;
            self.walls[wi as usize]
                .shape
                .for_each_contact(x, r, &mut |sc: SurfaceContact| {
                    let Some(kin) = ContactKinematics::sphere_wall(&sc, r, m, v, w) else {
                        return;
                    };
                    let mut h = old
                        .iter()
                        .find(|o| o.feature == sc.feature)
                        .map(|o| o.history)
                        .unwrap_or_default();
                    let cf = contact_force(coef, &kin, &mut h, self.dt);
                    hist.push(FeatureHistory {
                        feature: sc.feature,
                        history: h,
                    });
                    acc_f += cf.force_i;
                    acc_t += cf.torque_i;
                    any = true;
                    stats.wall_contacts += 1;
                    stats.max_overlap_ratio = stats.max_overlap_ratio.max(kin.overlap / r);
                });
            if any {
                *f += acc_f;
                *t += acc_t;
            }
        }
    }
}

/// Splits `s` at the ascending offsets `bounds` (first 0, last `s.len()`).
fn split_at_bounds<'a, T>(mut s: &'a mut [T], bounds: &[usize]) -> Vec<&'a mut [T]> {
    let mut out = Vec::with_capacity(bounds.len().saturating_sub(1));
    for w in bounds.windows(2) {
        let (head, tail) = s.split_at_mut(w[1] - w[0]);
        out.push(head);
        s = tail;
    }
    out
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
            wall_hist: Vec::new(),
            reaction: Vec::new(),
            own: Vec::new(),
            built_ids: Vec::new(),
            pending: None,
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
        let n = spheres.len();
        let force = &mut force[..n];
        let torque = &mut torque[..n];
        let mut rebuilt = false;
        if self.pending.is_some()
            || self
                .neighbor
                .needs_rebuild(&spheres.position, &spheres.radius, &spheres.id)
        {
            self.rebuild(spheres, None);
            rebuilt = true;
        }
        let ctx = Ctx {
            x: &spheres.position,
            r: &spheres.radius,
            m: &spheres.mass,
            v: &spheres.velocity,
            w: &spheres.omega,
            mat: &spheres.material,
            coef: &self.pair_coef,
            wall_coef: &self.wall_coef,
            n_mat: self.materials.len(),
            walls: &self.walls.walls,
            dt,
        };
        let threads = rayon::current_num_threads();
        let mut stats = if threads > 1 && n >= PARALLEL_MIN_SPHERES {
            Self::accumulate_parallel(
                &ctx,
                &self.neighbor,
                &mut self.shear,
                &mut self.wall_hist,
                &mut self.reaction,
                &mut self.own,
                threads,
                force,
                torque,
            )
        } else {
            Self::accumulate_serial(
                &ctx,
                &self.neighbor,
                &mut self.shear,
                &mut self.wall_hist,
                force,
                torque,
            )
        };
        stats.rebuilt = rebuilt;
        stats
    }

    /// Single-thread fused pass (see the module docs for the summation order).
    fn accumulate_serial(
        ctx: &Ctx<'_>,
        nl: &NeighborList,
        shear: &mut [DVec3],
        wall_hist: &mut [Vec<FeatureHistory>],
        force: &mut [DVec3],
        torque: &mut [DVec3],
    ) -> ContactStats {
        let mut stats = ContactStats::default();
        let order = nl.order();
        let ps = nl.pair_start();
        let pj = nl.pair_second();
        for (s, &a) in order.iter().enumerate() {
            let (p0, p1) = (ps[s] as usize, ps[s + 1] as usize);
            if p0 == p1 {
                continue;
            }
            let a = a as usize;
            let mut acc_f = DVec3::ZERO;
            let mut acc_t = DVec3::ZERO;
            let mut any = false;
            for p in p0..p1 {
                let b = pj[p] as usize;
                if let Some((cf, ratio)) = ctx.pair(a, b, &mut shear[p]) {
                    acc_f += cf.force_i;
                    acc_t += cf.torque_i;
                    any = true;
                    force[b] -= cf.force_i;
                    torque[b] += cf.torque_j;
                    stats.pair_contacts += 1;
                    stats.max_overlap_ratio = stats.max_overlap_ratio.max(ratio);
                }
            }
            if any {
                force[a] += acc_f;
                torque[a] += acc_t;
            }
        }
        if !ctx.walls.is_empty() {
            let ws = nl.wall_start();
            let wc = nl.wall_candidates();
            let mut old = Vec::new();
            for k in 0..force.len() {
                let (c0, c1) = (ws[k] as usize, ws[k + 1] as usize);
                if c0 == c1 {
                    continue;
                }
                let mut f = force[k];
                let mut t = torque[k];
                ctx.walls_of(
                    k,
                    &wc[c0..c1],
                    &mut wall_hist[c0..c1],
                    &mut old,
                    &mut f,
                    &mut t,
                    &mut stats,
                );
                force[k] = f;
                torque[k] = t;
            }
        }
        stats
    }

    /// Multi-thread pass: pair forces into per-pair reactions and per-slot own sums, then a
    /// per-sphere gather in the serial path's order (bitwise identical results).
    #[allow(clippy::too_many_arguments)]
    fn accumulate_parallel(
        ctx: &Ctx<'_>,
        nl: &NeighborList,
        shear: &mut [DVec3],
        wall_hist: &mut [Vec<FeatureHistory>],
        reaction: &mut Vec<Reaction>,
        own: &mut Vec<OwnSum>,
        threads: usize,
        force: &mut [DVec3],
        torque: &mut [DVec3],
    ) -> ContactStats {
        let n = force.len();
        let order = nl.order();
        let ps = nl.pair_start();
        let pj = nl.pair_second();
        let n_pairs = pj.len();
        reaction.resize(n_pairs, Reaction::default());
        own.resize(n, OwnSum::default());

        // Phase 1: slot blocks of about equal pair count.
        let n_blocks = (4 * threads).min(n.max(1));
        let mut slot_bounds = Vec::with_capacity(n_blocks + 1);
        slot_bounds.push(0usize);
        for b in 1..n_blocks {
            let target = (n_pairs * b / n_blocks) as u32;
            let s = ps.partition_point(|&x| x < target).min(n);
            slot_bounds.push(s.max(*slot_bounds.last().unwrap_or(&0)));
        }
        slot_bounds.push(n);
        let pair_bounds: Vec<usize> = slot_bounds.iter().map(|&s| ps[s] as usize).collect();
        let own_blocks = split_at_bounds(&mut own[..n], &slot_bounds);
        let shear_blocks = split_at_bounds(&mut shear[..n_pairs], &pair_bounds);
        let reaction_blocks = split_at_bounds(&mut reaction[..n_pairs], &pair_bounds);
        let pair_stats = own_blocks
            .into_par_iter()
            .zip(shear_blocks)
            .zip(reaction_blocks)
            .enumerate()
            .map(|(blk, ((own_b, shear_b), react_b))| {
                let mut stats = ContactStats::default();
                let s0 = slot_bounds[blk];
                let p_base = pair_bounds[blk];
                for (ds, o) in own_b.iter_mut().enumerate() {
                    let s = s0 + ds;
                    let a = order[s] as usize;
                    let (p0, p1) = (ps[s] as usize, ps[s + 1] as usize);
                    let mut acc = OwnSum::default();
                    for p in p0..p1 {
                        let b = pj[p] as usize;
                        let lp = p - p_base;
                        match ctx.pair(a, b, &mut shear_b[lp]) {
                            Some((cf, ratio)) => {
                                acc.force += cf.force_i;
                                acc.torque += cf.torque_i;
                                acc.active = true;
                                react_b[lp] = Reaction {
                                    force: cf.force_i,
                                    torque: cf.torque_j,
                                    active: true,
                                };
                                stats.pair_contacts += 1;
                                stats.max_overlap_ratio = stats.max_overlap_ratio.max(ratio);
                            }
                            None => react_b[lp].active = false,
                        }
                    }
                    *o = acc;
                }
                stats
            })
            .reduce(ContactStats::default, ContactStats::merge);

        // Phase 2: per-sphere gather in storage-index blocks (+ walls).
        let n_blocks = (4 * threads).min(n.max(1));
        let k_bounds: Vec<usize> = (0..=n_blocks).map(|b| n * b / n_blocks).collect();
        let ws = nl.wall_start();
        let wc = nl.wall_candidates();
        let c_bounds: Vec<usize> = k_bounds.iter().map(|&k| ws[k] as usize).collect();
        let is = nl.incoming_start();
        let ip = nl.incoming_pairs();
        let slot_of = nl.slot_of();
        let reaction: &[Reaction] = reaction;
        let own: &[OwnSum] = own;
        let f_blocks = split_at_bounds(force, &k_bounds);
        let t_blocks = split_at_bounds(torque, &k_bounds);
        let h_blocks = split_at_bounds(&mut wall_hist[..wc.len()], &c_bounds);
        let gather_stats = f_blocks
            .into_par_iter()
            .zip(t_blocks)
            .zip(h_blocks)
            .enumerate()
            .map(|(blk, ((f_b, t_b), h_b))| {
                let mut stats = ContactStats::default();
                let mut old = Vec::new();
                let k0 = k_bounds[blk];
                let c_base = c_bounds[blk];
                for (dk, (fk, tk)) in f_b.iter_mut().zip(t_b.iter_mut()).enumerate() {
                    let k = k0 + dk;
                    let mut f = *fk;
                    let mut t = *tk;
                    for &q in &ip[is[k] as usize..is[k + 1] as usize] {
                        let r = &reaction[q as usize];
                        if r.active {
                            f -= r.force;
                            t += r.torque;
                        }
                    }
                    let o = &own[slot_of[k] as usize];
                    if o.active {
                        f += o.force;
                        t += o.torque;
                    }
                    let (c0, c1) = (ws[k] as usize, ws[k + 1] as usize);
                    if c0 != c1 {
                        ctx.walls_of(
                            k,
                            &wc[c0..c1],
                            &mut h_b[c0 - c_base..c1 - c_base],
                            &mut old,
                            &mut f,
                            &mut t,
                            &mut stats,
                        );
                    }
                    *fk = f;
                    *tk = t;
                }
                stats
            })
            .reduce(ContactStats::default, ContactStats::merge);
        pair_stats.merge(gather_stats)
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
        if pending.is_none() {
            let old_pairs = self.neighbor.pairs();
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
                if s == DVec3::ZERO && !s.to_array().iter().any(|c| c.to_bits() != 0) {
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
            for k in 0..ws.len().saturating_sub(1) {
                for c in ws[k] as usize..ws[k + 1] as usize {
                    let h = std::mem::take(&mut self.wall_hist[c]);
                    if h.is_empty() {
                        continue;
                    }
                    if let Some(nk) = map_old(k as u32) {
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
        // Pairs: per-owner CSR of carried histories, then one scan per new pair.
        let n_pairs = self.neighbor.pair_count();
        self.shear.clear();
        self.shear.resize(n_pairs, DVec3::ZERO);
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
            let pj = self.neighbor.pair_second();
            for (slot, &a) in order.iter().enumerate() {
                for p in ps[slot] as usize..ps[slot + 1] as usize {
                    let b = pj[p];
                    let (lo, hi, sign) = if a < b { (a, b, 1.0) } else { (b, a, -1.0) };
                    let list =
                        &entries[start[lo as usize] as usize..start[lo as usize + 1] as usize];
                    if let Some(e) = list.iter().find(|e| e.0 == hi) {
                        self.shear[p] = e.1 * sign;
                    }
                }
            }
        }
        // Walls: sorted merge of carried (sphere, wall) histories with the new candidates.
        let ws = self.neighbor.wall_start();
        let wc = self.neighbor.wall_candidates();
        self.wall_hist.clear();
        self.wall_hist.resize_with(wc.len(), Vec::new);
        if !wall_carry.is_empty() {
            if !wall_carry.is_sorted_by_key(|e| (e.0, e.1)) {
                wall_carry.sort_by_key(|e| (e.0, e.1));
            }
            let mut it = wall_carry.into_iter().peekable();
            'spheres: for k in 0..n {
                for c in ws[k] as usize..ws[k + 1] as usize {
                    let key = (k as u32, wc[c]);
                    while let Some(e) = it.peek() {
                        if (e.0, e.1) < key {
                            it.next();
                        } else {
                            break;
                        }
                    }
                    match it.peek() {
                        None => break 'spheres,
                        Some(e) if (e.0, e.1) == key => {
                            if let Some(e) = it.next() {
                                self.wall_hist[c] = e.2;
                            }
                        }
                        Some(_) => {}
                    }
                }
            }
        }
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
        for k in 0..ws.len().saturating_sub(1) {
            for c in ws[k] as usize..ws[k + 1] as usize {
                for h in &self.wall_hist[c] {
                    walls.push(WallHistoryRecord {
                        sphere: ids[k],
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
