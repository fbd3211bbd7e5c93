//! Linked-cell + Verlet-skin neighbour list (DESIGN §3: "linked cells + Verlet skin, rebuilt on
//! displacement, O(N)").
//!
//! # What the list holds
//!
//! * A **half list** of candidate sphere pairs whose centre distance is below
//!   `r_i + r_j + skin` at build time, bonded (excluded) pairs removed.
//! * For every sphere, the **candidate walls**: walls closer than `r + skin` to it at build time,
//!   so a step tests each sphere only against the walls it can touch.
//!
//! # Ordering (deterministic, spatially sorted)
//!
//! Spheres are counting-sorted into cells of edge `≥ 2 r_max + skin` (cells numbered with the
//! axis that has the most cells varying slowest) and ordered by id within a cell, which gives the *slot* order: slot `s` holds storage index [`NeighborList::order`]`[s]`.
//! Pairs are grouped by their first member in slot order (CSR [`NeighborList::pair_start`]),
//! and the second member of every pair always sits at a later slot than the first (same cell,
//! later in the cell, or one of the 13 forward cells of the half stencil). Consecutive pairs
//! therefore touch spheres that are close in space, and the whole list is a deterministic function
//! of the build-time positions, radii, ids, exclusions, walls and skin — never of the thread count,
//! and (up to the storage indices it stores) not of the storage order either: permuting the
//! spheres permutes the indices but leaves the slot sequence of ids, and so every sum built on
//! it, unchanged.
//!
//! # Rebuild criterion
//!
//! The list stays valid while the two largest displacements since the build add up to at most
//! `skin`: `|Δx₁| + |Δx₂| ≤ skin`. A pair missing from the list was farther apart than
//! `r_a + r_b + skin` at the build and has approached by at most `|Δx_a| + |Δx_b|`, so it cannot
//! touch; a sphere has moved at most `|Δx₁| ≤ skin` towards a static wall that was farther than
//! `r + skin`. This is the exact bound of which the usual "any sphere moved more than
//! `skin / 2`" (LAMMPS' and LIGGGHTS' `neigh_modify check yes`) is the special case of two
//! equal largest displacements: in a settled bed, where a few rattlers move much faster than
//! the rest, it rebuilds about half as often, with the same contacts.
//! [`NeighborList::needs_rebuild`] also asks for a rebuild when the sphere set, an id or a
//! radius changed.

use crate::spheres::SphereId;
use geometry::{Geometry, SurfaceContact};
use glam::DVec3;
use rayon::prelude::*;

/// Number of slots handled by one parallel task while building the pair list.
const BUILD_BLOCK: usize = 1024;

/// Forward rows of the half stencil, as (dy, dz) offsets: the same row (dz = 0, dy = 0) is
/// handled separately (the rest of the own cell and the cell at dx = +1); each of these rows is
/// scanned over dx = −1..=1 as one contiguous range of slots.
const FORWARD_ROWS: [(i64, i64); 4] = [(1, 0), (-1, 1), (0, 1), (1, 1)];

/// Uniform cell grid over the bounding box of the sphere centres.
#[derive(Debug, Clone, Copy, PartialEq)]
struct Grid {
    /// Lower corner of cell (0, 0, 0).
    origin: DVec3,
    /// Inverse cell edge.
    inv_h: f64,
    /// Cells per internal axis (internal axis `i` is physical axis `axes[i]`).
    dims: [usize; 3],
    /// Physical axis of each internal axis, ordered by ascending cell count, so the slowest
    /// internal axis is the one with the most cells: the half stencil then reaches the fewest
    /// slots forward, which keeps the boundary layers of the parallel slot blocks thin.
    axes: [usize; 3],
}

impl Grid {
    /// Cell coordinates of `x` (clamped into the grid; non-finite coordinates map to cell 0).
    #[inline]
    fn coords(&self, x: DVec3) -> [usize; 3] {
        let f = ((x - self.origin) * self.inv_h).to_array();
        let a = self.axes;
        // `as usize` saturates: negative and NaN give 0.
        [
            (f[a[0]] as usize).min(self.dims[0] - 1),
            (f[a[1]] as usize).min(self.dims[1] - 1),
            (f[a[2]] as usize).min(self.dims[2] - 1),
        ]
    }

    /// Linear index of internal cell coordinates (internal axis 0 fastest).
    #[inline]
    fn linear(&self, c: [usize; 3]) -> usize {
        c[0] + self.dims[0] * (c[1] + self.dims[1] * c[2])
    }

    /// Total number of cells.
    fn len(&self) -> usize {
        self.dims[0] * self.dims[1] * self.dims[2]
    }
}

/// Linked-cell Verlet neighbour list of sphere pairs and sphere–wall candidates (DESIGN §3).
#[derive(Debug, Clone)]
pub struct NeighborList {
    skin: f64,
    valid: bool,
    builds: u64,
    ref_position: Vec<DVec3>,
    ref_radius: Vec<f64>,
    ref_id: Vec<SphereId>,
    excluded: Vec<(SphereId, SphereId)>,
    excl_index_ids: Vec<SphereId>,
    excl_index_valid: bool,
    excl_start: Vec<u32>,
    excl_partner: Vec<u32>,
    grid: Option<Grid>,
    cell_of: Vec<u32>,
    slot_cell: Vec<u32>,
    cell_start: Vec<u32>,
    order: Vec<u32>,
    slot_of: Vec<u32>,
    sorted_position: Vec<DVec3>,
    sorted_radius: Vec<f64>,
    pair_start: Vec<u32>,
    pair_j: Vec<u32>,
    wall_start: Vec<u32>,
    wall_index: Vec<u32>,
    block_pairs: Vec<(Vec<u32>, Vec<u32>)>,
    block_walls: Vec<(Vec<u32>, Vec<u32>)>,
}

impl NeighborList {
    /// An empty (not yet built) list with Verlet skin `skin` (m, ≥ 0; a non-finite or negative
    /// value is treated as 0, i.e. rebuild whenever anything moves).
    pub fn new(skin: f64) -> Self {
        let skin = if skin.is_finite() && skin > 0.0 {
            skin
        } else {
            0.0
        };
        Self {
            skin,
            valid: false,
            builds: 0,
            ref_position: Vec::new(),
            ref_radius: Vec::new(),
            ref_id: Vec::new(),
            excluded: Vec::new(),
            excl_index_ids: Vec::new(),
            excl_index_valid: false,
            excl_start: Vec::new(),
            excl_partner: Vec::new(),
            grid: None,
            cell_of: Vec::new(),
            slot_cell: Vec::new(),
            cell_start: Vec::new(),
            order: Vec::new(),
            slot_of: Vec::new(),
            sorted_position: Vec::new(),
            sorted_radius: Vec::new(),
            pair_start: vec![0],
            pair_j: Vec::new(),
            wall_start: vec![0],
            wall_index: Vec::new(),
            block_pairs: Vec::new(),
            block_walls: Vec::new(),
        }
    }

    /// The Verlet skin (m).
    pub fn skin(&self) -> f64 {
        self.skin
    }

    /// Number of builds so far.
    pub fn builds(&self) -> u64 {
        self.builds
    }

    /// True once built and not invalidated.
    pub fn is_valid(&self) -> bool {
        self.valid
    }

    /// Forces a rebuild at the next [`NeighborList::needs_rebuild`] check.
    pub fn invalidate(&mut self) {
        self.valid = false;
    }

    /// Sets the pairs (by sphere id, either order) that never enter the list (bonded
    /// neighbours). Invalidates the list.
    pub fn set_excluded_pairs(&mut self, pairs: &[(SphereId, SphereId)]) {
        self.excluded = pairs
            .iter()
            .filter(|(a, b)| a != b)
            .map(|&(a, b)| if a < b { (a, b) } else { (b, a) })
            .collect();
        self.excluded.sort_unstable();
        self.excluded.dedup();
        self.excl_index_valid = false;
        self.valid = false;
    }

    /// The excluded id pairs, normalised to `lo < hi`, sorted, without duplicates.
    pub fn excluded_pairs(&self) -> &[(SphereId, SphereId)] {
        &self.excluded
    }

    /// True when the list must be rebuilt before use: never built, invalidated, the number of
    /// spheres, an id or a radius changed, or the two largest displacements since the last build
    /// add up to more than the skin (module docs, "Rebuild criterion"; a non-finite position
    /// counts as an infinite displacement).
    pub fn needs_rebuild(&self, position: &[DVec3], radius: &[f64], id: &[SphereId]) -> bool {
        if !self.valid
            || position.len() != self.ref_position.len()
            || radius.len() != position.len()
            || id.len() != position.len()
        {
            return true;
        }
        if id != self.ref_id.as_slice()
            || radius
                .iter()
                .zip(&self.ref_radius)
                .any(|(a, b)| a.to_bits() != b.to_bits())
        {
            return true;
        }
        const CHUNK: usize = 2048;
        let top = |(x, x0): (&[DVec3], &[DVec3])| {
            let mut t = TopTwo::default();
            for (a, b) in x.iter().zip(x0) {
                t.push((*a - *b).length_squared());
            }
            t
        };
        let t = if position.len() > 2 * CHUNK && rayon::current_num_threads() > 1 {
            position
                .par_chunks(CHUNK)
                .zip(self.ref_position.par_chunks(CHUNK))
                .map(top)
                .reduce(TopTwo::default, TopTwo::merge)
        } else {
            top((position, &self.ref_position))
        };
        t.exceeds(self.skin)
    }

    /// Rebuilds the list from the current state (O(N) expected for bounded density).
    /// `position`, `radius` and `id` are indexed by storage index and must have equal length.
    pub fn build(&mut self, position: &[DVec3], radius: &[f64], id: &[SphereId], walls: &Geometry) {
        let n = position.len().min(radius.len()).min(id.len());
        let (position, radius, id) = (&position[..n], &radius[..n], &id[..n]);
        self.update_exclusion_index(id);
        self.build_grid(position, radius, id);
        self.build_pairs();
        self.build_walls(walls);
        self.ref_position.clear();
        self.ref_position.extend_from_slice(position);
        self.ref_radius.clear();
        self.ref_radius.extend_from_slice(radius);
        self.ref_id.clear();
        self.ref_id.extend_from_slice(id);
        self.valid = true;
        self.builds += 1;
    }

    /// Number of spheres at the last build.
    pub fn len(&self) -> usize {
        self.ref_position.len()
    }

    /// True when built for zero spheres (or never built).
    pub fn is_empty(&self) -> bool {
        self.ref_position.is_empty()
    }

    /// Positions at the last build (the rebuild criterion's reference), by storage index.
    pub fn reference_positions(&self) -> &[DVec3] {
        &self.ref_position
    }

    /// Tells the list that the caller permuted its sphere storage into the list's slot order
    /// (new storage index `s` holds the sphere that was at storage index `order()[s]`, so slot
    /// and storage index now coincide): the reference arrays follow and `order` / `slot_of`
    /// become the identity. Pairs, walls and every sum built on them are unchanged.
    pub fn adopt_slot_order(&mut self) {
        let order = std::mem::take(&mut self.order);
        let n = order.len();
        if self.ref_position.len() == n && self.ref_radius.len() == n && self.ref_id.len() == n {
            self.ref_position = order
                .iter()
                .map(|&k| self.ref_position[k as usize])
                .collect();
            self.ref_radius = order.iter().map(|&k| self.ref_radius[k as usize]).collect();
            self.ref_id = order.iter().map(|&k| self.ref_id[k as usize]).collect();
        }
        if self.cell_of.len() == n {
            self.cell_of = order.iter().map(|&k| self.cell_of[k as usize]).collect();
        }
        self.order = (0..n as u32).collect();
        self.slot_of.clone_from(&self.order);
    }

    /// Slot order: `order()[s]` is the storage index of the sphere at slot `s` (cell-sorted).
    pub fn order(&self) -> &[u32] {
        &self.order
    }

    /// Inverse of [`NeighborList::order`]: slot of each storage index.
    pub fn slot_of(&self) -> &[u32] {
        &self.slot_of
    }

    /// CSR over slots: the pairs whose first member is the sphere at slot `s` are
    /// `pair_start()[s] .. pair_start()[s + 1]` (length `len() + 1`).
    pub fn pair_start(&self) -> &[u32] {
        &self.pair_start
    }

    /// Slot of the second member of each pair (always greater than the first member's slot).
    pub fn pair_second_slot(&self) -> &[u32] {
        &self.pair_j
    }

    /// Number of pairs in the list.
    pub fn pair_count(&self) -> usize {
        self.pair_j.len()
    }

    /// All pairs as `(first, second)` storage indices, in list order (allocates; for tests and
    /// diagnostics).
    pub fn pairs(&self) -> Vec<(u32, u32)> {
        let mut out = Vec::with_capacity(self.pair_j.len());
        for (s, w) in self.pair_start.windows(2).enumerate() {
            let a = self.order[s];
            for &t in &self.pair_j[w[0] as usize..w[1] as usize] {
                out.push((a, self.order[t as usize]));
            }
        }
        out
    }

    /// CSR over slots: the candidate walls of the sphere at slot `s` are
    /// `wall_candidates()[wall_start()[s] .. wall_start()[s + 1]]` (ascending wall index).
    pub fn wall_start(&self) -> &[u32] {
        &self.wall_start
    }

    /// Wall index of each sphere–wall candidate (see [`NeighborList::wall_start`]).
    pub fn wall_candidates(&self) -> &[u32] {
        &self.wall_index
    }

    /// Rebuilds the per-storage-index exclusion CSR when the ids or the exclusions changed.
    fn update_exclusion_index(&mut self, id: &[SphereId]) {
        if self.excl_index_valid && self.excl_index_ids.as_slice() == id {
            return;
        }
        let n = id.len();
        self.excl_start.clear();
        self.excl_start.resize(n + 1, 0);
        self.excl_partner.clear();
        if !self.excluded.is_empty() {
            let mut by_id: Vec<(SphereId, u32)> =
                id.iter().enumerate().map(|(k, &i)| (i, k as u32)).collect();
            by_id.sort_unstable();
            let find = |x: SphereId| {
                by_id
                    .binary_search_by_key(&x, |e| e.0)
                    .ok()
                    .map(|p| by_id[p].1)
            };
            let mut links: Vec<(u32, u32)> = Vec::with_capacity(2 * self.excluded.len());
            for &(a, b) in &self.excluded {
                if let (Some(ka), Some(kb)) = (find(a), find(b)) {
                    links.push((ka, kb));
                    links.push((kb, ka));
                }
            }
            links.sort_unstable();
            for &(a, _) in &links {
                self.excl_start[a as usize + 1] += 1;
            }
            for k in 0..n {
                self.excl_start[k + 1] += self.excl_start[k];
            }
            self.excl_partner.extend(links.iter().map(|l| l.1));
        }
        self.excl_index_ids.clear();
        self.excl_index_ids.extend_from_slice(id);
        self.excl_index_valid = true;
    }

    /// Sets up the cell grid and the slot order.
    fn build_grid(&mut self, position: &[DVec3], radius: &[f64], id: &[SphereId]) {
        let n = position.len();
        let mut lo = DVec3::splat(f64::INFINITY);
        let mut hi = DVec3::splat(f64::NEG_INFINITY);
        let mut r_max: f64 = 0.0;
        for (x, &r) in position.iter().zip(radius) {
            if x.is_finite() {
                lo = lo.min(*x);
                hi = hi.max(*x);
            }
            if r.is_finite() {
                r_max = r_max.max(r);
            }
        }
        if !(lo.is_finite() && hi.is_finite()) {
            lo = DVec3::ZERO;
            hi = DVec3::ZERO;
        }
        // Cell edge ≥ the largest pair cut-off, with a relative margin against rounding in the
        // cell-coordinate computation.
        let cut = 2.0 * r_max + self.skin;
        let mut h = if cut > 0.0 && cut.is_finite() {
            cut * (1.0 + 1e-9)
        } else {
            1.0
        };
        let ext = hi - lo;
        let max_cells = (2 * n + 8) as f64;
        let dims_for = |h: f64| {
            let d = |e: f64| ((e / h).floor() + 1.0).clamp(1.0, 1e15);
            [d(ext.x), d(ext.y), d(ext.z)]
        };
        let mut d = dims_for(h);
        // Sparse systems (a sphere far from the rest): coarsen the grid so memory stays O(N).
        while d[0] * d[1] * d[2] > max_cells {
            h *= ((d[0] * d[1] * d[2]) / max_cells).cbrt().max(1.01);
            d = dims_for(h);
        }
        // Internal axes by ascending cell count (ties by physical axis: deterministic).
        let mut axes = [0usize, 1, 2];
        axes.sort_by(|&a, &b| d[a].total_cmp(&d[b]).then(a.cmp(&b)));
        let grid = Grid {
            origin: lo,
            inv_h: 1.0 / h,
            dims: axes.map(|a| d[a] as usize),
            axes,
        };
        let n_cells = grid.len();
        self.cell_of.clear();
        self.cell_of
            .extend(position.iter().map(|x| grid.linear(grid.coords(*x)) as u32));
        self.cell_start.clear();
        self.cell_start.resize(n_cells + 1, 0);
        for &c in &self.cell_of {
            self.cell_start[c as usize + 1] += 1;
        }
        for c in 0..n_cells {
            self.cell_start[c + 1] += self.cell_start[c];
        }
        self.order.clear();
        self.order.resize(n, 0);
        {
            // Stable counting sort: cursor per cell.
            let mut cursor: Vec<u32> = self.cell_start[..n_cells].to_vec();
            for (k, &c) in self.cell_of.iter().enumerate() {
                let s = &mut cursor[c as usize];
                self.order[*s as usize] = k as u32;
                *s += 1;
            }
        }
        // Within a cell, order by id: the slot order (and with it the pair list and every
        // force sum) is then independent of the storage order.
        for c in 0..n_cells {
            let (c0, c1) = (self.cell_start[c] as usize, self.cell_start[c + 1] as usize);
            if c1 - c0 > 1 {
                self.order[c0..c1].sort_unstable_by_key(|&k| id[k as usize]);
            }
        }
        self.slot_cell.clear();
        self.slot_cell
            .extend(self.order.iter().map(|&k| self.cell_of[k as usize]));
        self.slot_of.clear();
        self.slot_of.resize(n, 0);
        for (s, &k) in self.order.iter().enumerate() {
            self.slot_of[k as usize] = s as u32;
        }
        self.sorted_position.clear();
        self.sorted_position
            .extend(self.order.iter().map(|&k| position[k as usize]));
        self.sorted_radius.clear();
        self.sorted_radius
            .extend(self.order.iter().map(|&k| radius[k as usize]));
        self.grid = Some(grid);
    }

    /// Generates the half list in slot order (parallel over slot blocks, concatenated in order).
    fn build_pairs(&mut self) {
        let n = self.order.len();
        let grid = self.grid.expect("grid built before pairs");
        let n_blocks = n.div_ceil(BUILD_BLOCK);
        self.block_pairs.resize_with(n_blocks, Default::default);
        let ctx = PairContext {
            grid,
            skin: self.skin,
            cell_start: &self.cell_start,
            slot_cell: &self.slot_cell,
            order: &self.order,
            any_excluded: !self.excl_partner.is_empty(),
            pos: &self.sorted_position,
            rad: &self.sorted_radius,
            excl_start: &self.excl_start,
            excl_partner: &self.excl_partner,
        };
        self.block_pairs[..n_blocks]
            .par_iter_mut()
            .enumerate()
            .for_each(|(b, (counts, js))| {
                let s0 = b * BUILD_BLOCK;
                let s1 = (s0 + BUILD_BLOCK).min(n);
                ctx.pairs_of_block(s0, s1, counts, js);
            });
        self.pair_start.clear();
        self.pair_start.reserve(n + 1);
        self.pair_start.push(0);
        self.pair_j.clear();
        let mut total = 0u32;
        for (counts, js) in &self.block_pairs[..n_blocks] {
            for &c in counts {
                total += c;
                self.pair_start.push(total);
            }
            self.pair_j.extend_from_slice(js);
        }
    }

    /// Finds the candidate walls of every sphere (parallel over slot blocks).
    fn build_walls(&mut self, walls: &Geometry) {
        let n = self.order.len();
        let position = &self.sorted_position;
        let radius = &self.sorted_radius;
        self.wall_start.clear();
        self.wall_start.push(0);
        self.wall_index.clear();
        if walls.walls.is_empty() {
            self.wall_start.resize(n + 1, 0);
            return;
        }
        let n_blocks = n.div_ceil(BUILD_BLOCK);
        self.block_walls.resize_with(n_blocks, Default::default);
        let skin = self.skin;
        let bounds: Vec<(DVec3, DVec3)> = walls.walls.iter().map(|w| w.shape.bounds()).collect();
        self.block_walls[..n_blocks]
            .par_iter_mut()
            .enumerate()
            .for_each_init(Vec::<SurfaceContact>::new, |scratch, (b, (counts, ws))| {
                counts.clear();
                ws.clear();
                let k0 = b * BUILD_BLOCK;
                let k1 = (k0 + BUILD_BLOCK).min(n);
                for k in k0..k1 {
                    let x = position[k];
                    let reach = radius[k] + skin;
                    let mut c = 0u32;
                    for (w, wall) in walls.walls.iter().enumerate() {
                        let (blo, bhi) = bounds[w];
                        // Distance from x to the wall's touchable bounds: a cheap reject.
                        let gap = (blo - x).max(x - bhi).max(DVec3::ZERO);
                        if gap.length_squared() > reach * reach {
                            continue;
                        }
                        scratch.clear();
                        wall.shape.sphere_contacts(x, reach, scratch);
                        if !scratch.is_empty() {
                            ws.push(w as u32);
                            c += 1;
                        }
                    }
                    counts.push(c);
                }
            });
        let mut total = 0u32;
        for (counts, ws) in &self.block_walls[..n_blocks] {
            for &c in counts {
                total += c;
                self.wall_start.push(total);
            }
            self.wall_index.extend_from_slice(ws);
        }
    }
}

/// The two largest squared displacements of a set of spheres (NaN counted as +∞), for the
/// rebuild criterion (module docs).
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub(crate) struct TopTwo {
    /// Largest squared displacement.
    first: f64,
    /// Second largest.
    second: f64,
}

impl TopTwo {
    /// Adds one squared displacement.
    #[inline(always)]
    pub(crate) fn push(&mut self, d2: f64) {
        let d2 = if d2.is_nan() { f64::INFINITY } else { d2 };
        if d2 > self.second {
            if d2 > self.first {
                self.second = self.first;
                self.first = d2;
            } else {
                self.second = d2;
            }
        }
    }

    /// The two largest of both sets.
    pub(crate) fn merge(mut self, other: TopTwo) -> TopTwo {
        self.push(other.first);
        self.push(other.second);
        self
    }

    /// True when `|Δx₁| + |Δx₂| > skin`: the list built before these moves may miss a contact.
    pub(crate) fn exceeds(&self, skin: f64) -> bool {
        self.first.sqrt() + self.second.sqrt() > skin
    }
}

/// Read-only state shared by the parallel pair-generation tasks.
struct PairContext<'a> {
    grid: Grid,
    skin: f64,
    cell_start: &'a [u32],
    slot_cell: &'a [u32],
    order: &'a [u32],
    any_excluded: bool,
    pos: &'a [DVec3],
    rad: &'a [f64],
    excl_start: &'a [u32],
    excl_partner: &'a [u32],
}

impl PairContext<'_> {
    /// Appends the pairs of slots `s0..s1` (per-slot counts and second members).
    fn pairs_of_block(&self, s0: usize, s1: usize, counts: &mut Vec<u32>, js: &mut Vec<u32>) {
        counts.clear();
        js.clear();
        let g = &self.grid;
        let [nx, ny, nz] = g.dims;
        let row = |y: i64, z: i64| -> Option<usize> {
            (y >= 0 && z >= 0 && y < ny as i64 && z < nz as i64)
                .then(|| nx * (y as usize + ny * z as usize))
        };
        for s in s0..s1 {
            let xa = self.pos[s];
            let ra = self.rad[s] + self.skin;
            let before = js.len();
            let c = self.slot_cell[s] as usize;
            let cx = c % nx;
            let (cy, cz) = (((c / nx) % ny) as i64, (c / (nx * ny)) as i64);
            // Own row: rest of the own cell, then the cell at dx = +1.
            let own_end = self.cell_start[c + 1 + usize::from(cx + 1 < nx)] as usize;
            self.scan(xa, ra, s + 1, own_end, js);
            for &(dy, dz) in &FORWARD_ROWS {
                if let Some(r0) = row(cy + dy, cz + dz) {
                    let lo = r0 + cx.saturating_sub(1);
                    let hi = r0 + (cx + 1).min(nx - 1);
                    let (t0, t1) = (
                        self.cell_start[lo] as usize,
                        self.cell_start[hi + 1] as usize,
                    );
                    self.scan(xa, ra, t0, t1, js);
                }
            }
            if self.any_excluded && js.len() > before {
                let a = self.order[s] as usize;
                let excl = &self.excl_partner
                    [self.excl_start[a] as usize..self.excl_start[a + 1] as usize];
                if !excl.is_empty() {
                    let mut w = before;
                    for r in before..js.len() {
                        let t = js[r];
                        js[w] = t;
                        w += usize::from(!excl.contains(&self.order[t as usize]));
                    }
                    js.truncate(w);
                }
            }
            counts.push((js.len() - before) as u32);
        }
    }

    /// Appends every slot `t ∈ t0..t1` within the pair cut-off
    /// `(r_a + skin) + r_t` of the sphere at `xa` (branch-free append).
    #[inline(always)]
    fn scan(&self, xa: DVec3, ra: f64, t0: usize, t1: usize, js: &mut Vec<u32>) {
        if t1 <= t0 {
            return;
        }
        let base = js.len();
        js.resize(base + (t1 - t0), 0);
        let mut w = base;
        for (t, (p, &r)) in (t0..t1).zip(self.pos[t0..t1].iter().zip(&self.rad[t0..t1])) {
            let cut = ra + r;
            let hit = (*p - xa).length_squared() < cut * cut;
            js[w] = t as u32;
            w += usize::from(hit);
        }
        js.truncate(w);
    }
}
