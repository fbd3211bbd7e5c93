//! Symmetric 7-point operators on structured grids: the discrete Helmholtz (implicit viscous)
//! and Poisson (pressure) systems of the MAC scheme, in finite-volume scaling
//! (`(A x)_i = d_i x_i − Σ_nb w_{i,nb} x_nb`, every coefficient integrated over a control
//! volume), with deterministic rayon-parallel kernels.
//!
//! Rows of fixed unknowns (Dirichlet faces, solid faces, inactive cells) are identity rows
//! (`d = 1`, no links); links to them are folded into the diagonal and the right-hand side by
//! the assembler, so every operator here is symmetric positive (semi-)definite.

use crate::grid::Dims;
use rayon::prelude::*;

/// Below this many unknowns kernels run sequentially (results are identical either way).
pub(crate) const PAR_MIN: usize = 16_384;

/// True if a kernel over `n` unknowns should use the rayon pool (large enough and more than
/// one thread; the results do not depend on it).
#[inline]
pub(crate) fn use_par(n: usize) -> bool {
    n >= PAR_MIN && rayon::current_num_threads() > 1
}

/// Chunk length of the deterministic reductions (fixed, so sums do not depend on threads).
const RED_CHUNK: usize = 4096;

/// A symmetric 7-point operator on a structured grid.
#[derive(Debug, Clone)]
pub struct Stencil {
    /// Grid dimensions and periodicity.
    pub dims: Dims,
    /// Full diagonal.
    pub diag: Vec<f64>,
    /// `w[d][i]`: coupling between `i` and its `+d` neighbour (wrapped on periodic axes);
    /// 0 where there is no link.
    pub w: [Vec<f64>; 3],
    /// Mass weight: the diagonal contains `shift · vol[i]` (control volume for Helmholtz
    /// systems, 0 for the Poisson system). Used when the hierarchy is coarsened.
    pub vol: Vec<f64>,
    /// Mass coefficient (`a0/Δt` for the momentum systems).
    pub shift: f64,
    /// True for real unknowns, false for fixed (scaled identity) rows.
    pub active: Vec<bool>,
    /// Diagonal of fixed rows (`fixed_diag · x = fixed_diag · value`), chosen of the order
    /// of the active diagonal so that residual norms are not dominated by fixed rows.
    pub fixed_diag: f64,
    /// `1/diag` (set by [`Stencil::finalize`]).
    inv_diag: Vec<f64>,
    /// Row descriptors of `w[0..3]`, `diag`, `inv_diag` (set by [`Stencil::finalize`]): most
    /// rows of a uniform grid hold one value over a contiguous run and another outside it
    /// (walls, fixed end faces), so the kernels rebuild them in cache instead of streaming
    /// five f64 arrays from memory; irregular rows (cut by bodies or solids) are read from
    /// the arrays.
    desc: [Vec<RowDesc>; 5],
}

/// Content of one row of a coefficient array.
#[derive(Debug, Clone, Copy, PartialEq)]
enum RowDesc {
    /// `v` on `lo..hi`, `out` elsewhere.
    Run { lo: u32, hi: u32, v: f64, out: f64 },
    /// Read the array.
    Array,
}

impl RowDesc {
    fn of(row: &[f64]) -> RowDesc {
        let n = row.len();
        let first = row[0];
        let last = row[n - 1];
        // Candidate inside value: the middle element; outside value: an end that differs.
        let v = row[n / 2];
        let out = if first.to_bits() != v.to_bits() {
            first
        } else {
            last
        };
        let lo = row
            .iter()
            .position(|x| x.to_bits() == v.to_bits())
            .unwrap_or(0);
        let hi = n - row
            .iter()
            .rev()
            .position(|x| x.to_bits() == v.to_bits())
            .unwrap_or(0);
        let ok = row[..lo].iter().all(|x| x.to_bits() == out.to_bits())
            && row[lo..hi].iter().all(|x| x.to_bits() == v.to_bits())
            && row[hi..].iter().all(|x| x.to_bits() == out.to_bits());
        if ok {
            RowDesc::Run {
                lo: lo as u32,
                hi: hi as u32,
                v,
                out,
            }
        } else {
            RowDesc::Array
        }
    }
}

/// Where the values of one coefficient row come from.
#[derive(Clone, Copy)]
enum Src<'a> {
    /// `v` on `lo..hi`, `out` elsewhere.
    Run {
        lo: usize,
        hi: usize,
        v: f64,
        out: f64,
    },
    /// Explicit values.
    Slice(&'a [f64]),
    /// All zero (no neighbour).
    Zero,
}

impl<'a> Src<'a> {
    #[inline(always)]
    fn at(&self, i: usize) -> f64 {
        match *self {
            Src::Run { lo, hi, v, out } => {
                if i >= lo && i < hi {
                    v
                } else {
                    out
                }
            }
            Src::Slice(s) => s[i],
            Src::Zero => 0.0,
        }
    }

    /// `(lo, hi, v)` of the constant part (`Zero` is constant 0 everywhere).
    #[inline(always)]
    fn run(&self, n: usize) -> Option<(usize, usize, f64)> {
        match *self {
            Src::Run { lo, hi, v, .. } => Some((lo, hi, v)),
            Src::Zero => Some((0, n, 0.0)),
            Src::Slice(_) => None,
        }
    }

    /// The explicit values, or `out` filled with the run's values.
    #[inline]
    fn slice_or_fill<'b>(&self, out: &'b mut [f64]) -> &'b [f64]
    where
        'a: 'b,
    {
        match *self {
            Src::Slice(s) => s,
            _ => {
                self.fill(out);
                out
            }
        }
    }

    #[inline]
    fn fill(&self, out: &mut [f64]) {
        match *self {
            Src::Run { lo, hi, v, out: o } => {
                out[..lo].iter_mut().for_each(|x| *x = o);
                out[lo..hi].iter_mut().for_each(|x| *x = v);
                out[hi..].iter_mut().for_each(|x| *x = o);
            }
            Src::Slice(s) => out.copy_from_slice(s),
            Src::Zero => out.iter_mut().for_each(|x| *x = 0.0),
        }
    }
}

/// Decoded weights of one row and its y/z neighbour links.
struct RowW {
    w0: Vec<f64>,
    wym: Vec<f64>,
    wyp: Vec<f64>,
    wzm: Vec<f64>,
    wzp: Vec<f64>,
    t: Vec<f64>,
}

impl RowW {
    fn new(nx: usize) -> Self {
        Self {
            w0: vec![0.0; nx],
            wym: vec![0.0; nx],
            wyp: vec![0.0; nx],
            wzm: vec![0.0; nx],
            wzp: vec![0.0; nx],
            t: vec![0.0; nx],
        }
    }
}

/// Row offsets of the y/z neighbours of row `(j, k)`.
#[derive(Clone, Copy)]
struct RowNb {
    ym: Option<usize>,
    yp: Option<usize>,
    zm: Option<usize>,
    zp: Option<usize>,
}

#[inline]
fn nb_index(j: usize, n: usize, periodic: bool, up: bool) -> Option<usize> {
    if n == 1 {
        return None;
    }
    if up {
        if j + 1 < n {
            Some(j + 1)
        } else if periodic {
            Some(0)
        } else {
            None
        }
    } else if j > 0 {
        Some(j - 1)
    } else if periodic {
        Some(n - 1)
    } else {
        None
    }
}

impl Stencil {
    /// An operator of the given dimensions with all rows identity.
    pub fn identity(dims: Dims) -> Self {
        let n = dims.len();
        Self {
            dims,
            diag: vec![1.0; n],
            w: [vec![0.0; n], vec![0.0; n], vec![0.0; n]],
            vol: vec![0.0; n],
            shift: 0.0,
            active: vec![false; n],
            fixed_diag: 1.0,
            inv_diag: vec![1.0; n],
            desc: [
                vec![RowDesc::Array; 0],
                vec![RowDesc::Array; 0],
                vec![RowDesc::Array; 0],
                vec![RowDesc::Array; 0],
                vec![RowDesc::Array; 0],
            ],
        }
    }

    /// Recomputes the derived data the kernels read (inverse diagonal, compressed weights).
    /// Must be called after changing `diag` or `w` directly.
    pub fn finalize(&mut self) {
        for (i, d) in self.inv_diag.iter_mut().zip(&self.diag) {
            *i = 1.0 / d;
        }
        let nx = self.dims.n[0];
        let rows = self.len() / nx;
        for a in 0..5 {
            let arr: &[f64] = match a {
                0..=2 => &self.w[a],
                3 => &self.diag,
                _ => &self.inv_diag,
            };
            self.desc[a] = (0..rows)
                .map(|r| RowDesc::of(&arr[r * nx..(r + 1) * nx]))
                .collect();
        }
    }

    /// The source of array `a` (0..3 weights, 3 diag, 4 inverse diag) for the row starting at
    /// `start`.
    #[inline]
    fn src(&self, a: usize, start: usize) -> Src<'_> {
        let n = self.dims.n[0];
        let arr: &[f64] = match a {
            0..=2 => &self.w[a][start..start + n],
            3 => &self.diag[start..start + n],
            _ => &self.inv_diag[start..start + n],
        };
        match self.desc[a].get(start / n) {
            Some(RowDesc::Run { lo, hi, v, out }) => Src::Run {
                lo: *lo as usize,
                hi: *hi as usize,
                v: *v,
                out: *out,
            },
            _ => Src::Slice(arr),
        }
    }

    /// `t[i] = Σ_nb w x_nb` over the six links of every cell of row `r0` (neighbour rows
    /// given by `nb`, x values of the own/neighbour rows as slices). Rows whose
    /// coefficients are runs use broadcast constants on their common interior and a
    /// per-cell evaluation at the ends; other rows are expanded into scratch first.
    #[allow(clippy::too_many_arguments)]
    #[inline]
    fn neighbour_sum(
        &self,
        r0: usize,
        nb: RowNb,
        xr: &[f64],
        xym: &[f64],
        xyp: &[f64],
        xzm: &[f64],
        xzp: &[f64],
        t: &mut [f64],
        s: &mut RowW,
    ) {
        let nx = self.dims.n[0];
        let px = self.dims.periodic[0];
        let w0 = self.src(0, r0);
        let wym = nb.ym.map_or(Src::Zero, |o| self.src(1, o));
        let wyp = if nb.yp.is_some() {
            self.src(1, r0)
        } else {
            Src::Zero
        };
        let wzm = nb.zm.map_or(Src::Zero, |o| self.src(2, o));
        let wzp = if nb.zp.is_some() {
            self.src(2, r0)
        } else {
            Src::Zero
        };
        let t = &mut t[..nx];
        let runs = [
            w0.run(nx),
            wym.run(nx),
            wyp.run(nx),
            wzm.run(nx),
            wzp.run(nx),
        ];
        if runs.iter().all(|r| r.is_some()) && nx > 2 {
            let r: [(usize, usize, f64); 5] = runs.map(|r| r.unwrap_or((0, 0, 0.0)));
            let mut lo = r[0].0 + 1;
            let mut hi = r[0].1.min(nx - 1);
            for q in &r[1..] {
                lo = lo.max(q.0);
                hi = hi.min(q.1);
            }
            lo = lo.max(1);
            let (c0, cym, cyp, czm, czp) = (r[0].2, r[1].2, r[2].2, r[3].2, r[4].2);
            if lo < hi {
                for i in lo..hi {
                    t[i] = cym * xym[i]
                        + cyp * xyp[i]
                        + czm * xzm[i]
                        + czp * xzp[i]
                        + c0 * (xr[i + 1] + xr[i - 1]);
                }
            } else {
                lo = 0;
                hi = 0;
            }
            let edge = |i: usize| -> f64 {
                let mut v = wym.at(i) * xym[i]
                    + wyp.at(i) * xyp[i]
                    + wzm.at(i) * xzm[i]
                    + wzp.at(i) * xzp[i];
                if i + 1 < nx {
                    v += w0.at(i) * xr[i + 1];
                } else if px {
                    v += w0.at(i) * xr[0];
                }
                if i > 0 {
                    v += w0.at(i - 1) * xr[i - 1];
                } else if px {
                    v += w0.at(nx - 1) * xr[nx - 1];
                }
                v
            };
            for i in 0..lo {
                t[i] = edge(i);
            }
            for i in hi..nx {
                t[i] = edge(i);
            }
            return;
        }
        // Explicit rows are read in place; only runs are expanded into scratch.
        let w0 = w0.slice_or_fill(&mut s.w0[..nx]);
        let wym = wym.slice_or_fill(&mut s.wym[..nx]);
        let wyp = wyp.slice_or_fill(&mut s.wyp[..nx]);
        let wzm = wzm.slice_or_fill(&mut s.wzm[..nx]);
        let wzp = wzp.slice_or_fill(&mut s.wzp[..nx]);
        for i in 0..nx {
            t[i] = wym[i] * xym[i] + wyp[i] * xyp[i] + wzm[i] * xzm[i] + wzp[i] * xzp[i];
        }
        if nx > 1 {
            for i in 1..nx - 1 {
                t[i] += w0[i] * xr[i + 1] + w0[i - 1] * xr[i - 1];
            }
            t[0] += w0[0] * xr[1];
            t[nx - 1] += w0[nx - 2] * xr[nx - 2];
            if px {
                t[0] += w0[nx - 1] * xr[nx - 1];
                t[nx - 1] += w0[nx - 1] * xr[0];
            }
        }
    }

    /// Number of unknowns.
    pub fn len(&self) -> usize {
        self.diag.len()
    }

    /// True if there are no unknowns.
    pub fn is_empty(&self) -> bool {
        self.diag.is_empty()
    }

    /// Index of the `+d` neighbour of `idx` (wrapped), if it exists.
    #[inline]
    pub fn up(&self, idx: usize, d: usize) -> Option<usize> {
        let ijk = self.dims.ijk(idx);
        if self.dims.n[d] == 1 {
            return None;
        }
        self.dims
            .neighbour(ijk, d, true)
            .map(|o| self.dims.idx(o[0], o[1], o[2]))
    }

    /// Index of the `−d` neighbour of `idx` (wrapped), if it exists.
    #[inline]
    pub fn down(&self, idx: usize, d: usize) -> Option<usize> {
        let ijk = self.dims.ijk(idx);
        if self.dims.n[d] == 1 {
            return None;
        }
        self.dims
            .neighbour(ijk, d, false)
            .map(|o| self.dims.idx(o[0], o[1], o[2]))
    }

    /// Sum of the link weights of unknown `i` at grid position `ijk` (strides `st`).
    #[inline]
    fn link_sum_at(&self, i: usize, ijk: [usize; 3], st: [usize; 3]) -> f64 {
        let mut s = 0.0;
        for d in 0..3 {
            s += self.w[d][i];
            let n = self.dims.n[d];
            if ijk[d] > 0 {
                s += self.w[d][i - st[d]];
            } else if self.dims.periodic[d] && n > 1 {
                s += self.w[d][i + (n - 1) * st[d]];
            }
        }
        s
    }

    /// Sum of the link weights of row `idx`.
    pub fn link_sum(&self, idx: usize) -> f64 {
        let mut s = 0.0;
        for d in 0..3 {
            s += self.w[d][idx];
            if let Some(m) = self.down(idx, d) {
                s += self.w[d][m];
            }
        }
        s
    }

    /// Changes the mass coefficient, updating the diagonal of active rows.
    pub fn set_shift(&mut self, shift: f64) {
        let ds = shift - self.shift;
        if ds != 0.0 {
            for i in 0..self.diag.len() {
                if self.active[i] {
                    self.diag[i] += ds * self.vol[i];
                }
            }
            self.shift = shift;
            self.finalize();
        }
    }

    #[inline]
    fn row_nb(&self, j: usize, k: usize) -> RowNb {
        let [nx, ny, nz] = self.dims.n;
        let p = self.dims.periodic;
        let row = |jj: usize, kk: usize| nx * (jj + ny * kk);
        RowNb {
            ym: nb_index(j, ny, p[1], false).map(|jj| row(jj, k)),
            yp: nb_index(j, ny, p[1], true).map(|jj| row(jj, k)),
            zm: nb_index(k, nz, p[2], false).map(|kk| row(j, kk)),
            zp: nb_index(k, nz, p[2], true).map(|kk| row(j, kk)),
        }
    }

    /// Computes `out_row = b_row − A x` (if `b` is given) or `A x` for one row.
    #[inline]
    fn row_kernel(
        &self,
        r0: usize,
        nb: RowNb,
        x: &[f64],
        b: Option<&[f64]>,
        out: &mut [f64],
        s: &mut RowW,
    ) {
        let nx = self.dims.n[0];
        let xr = &x[r0..r0 + nx];
        let xym = nb.ym.map_or(xr, |o| &x[o..o + nx]);
        let xyp = nb.yp.map_or(xr, |o| &x[o..o + nx]);
        let xzm = nb.zm.map_or(xr, |o| &x[o..o + nx]);
        let xzp = nb.zp.map_or(xr, |o| &x[o..o + nx]);
        let mut t = std::mem::take(&mut s.t);
        self.neighbour_sum(r0, nb, xr, xym, xyp, xzm, xzp, &mut t, s);
        let out = &mut out[..nx];
        let d = self.src(3, r0);
        match (d, b) {
            (Src::Run { lo, hi, v, out: o }, Some(b)) => {
                let br = &b[r0..r0 + nx];
                for i in 0..nx {
                    let di = if i >= lo && i < hi { v } else { o };
                    out[i] = br[i] - (di * xr[i] - t[i]);
                }
            }
            (Src::Run { lo, hi, v, out: o }, None) => {
                for i in 0..nx {
                    let di = if i >= lo && i < hi { v } else { o };
                    out[i] = di * xr[i] - t[i];
                }
            }
            (_, Some(b)) => {
                let br = &b[r0..r0 + nx];
                let dr = &self.diag[r0..r0 + nx];
                for i in 0..nx {
                    out[i] = br[i] - (dr[i] * xr[i] - t[i]);
                }
            }
            (_, None) => {
                let dr = &self.diag[r0..r0 + nx];
                for i in 0..nx {
                    out[i] = dr[i] * xr[i] - t[i];
                }
            }
        }
        s.t = t;
    }

    fn rows_apply(&self, x: &[f64], b: Option<&[f64]>, y: &mut [f64]) {
        let [nx, ny, _] = self.dims.n;
        let nxy = nx * ny;
        let plane = |s: &mut RowW, k: usize, yp: &mut [f64]| {
            for j in 0..ny {
                let r0 = nx * (j + ny * k);
                let nb = self.row_nb(j, k);
                self.row_kernel(r0, nb, x, b, &mut yp[j * nx..(j + 1) * nx], s);
            }
        };
        if use_par(self.len()) {
            y.par_chunks_mut(nxy)
                .enumerate()
                .for_each_init(|| RowW::new(nx), |s, (k, yp)| plane(s, k, yp));
        } else {
            let mut s = RowW::new(nx);
            y.chunks_mut(nxy)
                .enumerate()
                .for_each(|(k, yp)| plane(&mut s, k, yp));
        }
    }

    /// Computes the residual `b − A x` and sums it over the active children of each coarse
    /// cell of `cd` (fused residual and restriction; the fine residual is not stored).
    pub fn residual_restrict(&self, b: &[f64], x: &[f64], cd: Dims, out: &mut [f64]) {
        let [nx, ny, nz] = self.dims.n;
        let cnxy = cd.n[0] * cd.n[1];
        let cplane = |kc: usize, o: &mut [f64]| {
            o.iter_mut().for_each(|v| *v = 0.0);
            let mut s = RowW::new(nx);
            let mut row = vec![0.0; nx];
            for kz in [2 * kc, 2 * kc + 1] {
                if kz >= nz || (nz == 1 && kz > 0) {
                    continue;
                }
                for j in 0..ny {
                    let r0 = nx * (j + ny * kz);
                    let nb = self.row_nb(j, kz);
                    self.row_kernel(r0, nb, x, Some(b), &mut row, &mut s);
                    let crow = cd.n[0] * (j / 2);
                    let act = &self.active[r0..r0 + nx];
                    for i in 0..nx {
                        if act[i] {
                            o[crow + i / 2] += row[i];
                        }
                    }
                }
            }
        };
        if use_par(self.len()) {
            out.par_chunks_mut(cnxy)
                .enumerate()
                .for_each(|(k, o)| cplane(k, o));
        } else {
            out.chunks_mut(cnxy)
                .enumerate()
                .for_each(|(k, o)| cplane(k, o));
        }
    }

    /// `y = A x`.
    pub fn apply(&self, x: &[f64], y: &mut [f64]) {
        self.rows_apply(x, None, y);
    }

    /// `r = b − A x`.
    pub fn residual(&self, b: &[f64], x: &[f64], r: &mut [f64]) {
        self.rows_apply(x, Some(b), r);
    }

    /// One red–black Gauss–Seidel half sweep over the cells of `color` (`(i+j+k) mod 2`).
    /// Planes are updated in phases so that no two planes updated concurrently are
    /// neighbours (a third phase for the last plane of an odd periodic z), and within a plane
    /// sequentially (see `gs_plane`, which also orders the same-colour cells of odd periodic
    /// x and y seams), so the result does not depend on the number of threads. With
    /// `reverse` the phases, the rows and the seam cells are visited in the opposite order:
    /// the reverse half sweep is the adjoint of the forward one.
    pub fn gs_color(&self, b: &[f64], x: &mut [f64], color: usize, reverse: bool) {
        let [nx, ny, nz] = self.dims.n;
        let nxy = nx * ny;
        let pz = self.dims.periodic[2];
        let phase_of = |k: usize| -> usize {
            if pz && nz % 2 == 1 && nz > 1 && k == nz - 1 {
                2
            } else {
                k % 2
            }
        };
        let n_phases = if pz && nz % 2 == 1 && nz > 1 { 3 } else { 2 };
        let order: Vec<usize> = if reverse {
            (0..n_phases).rev().collect()
        } else {
            (0..n_phases).collect()
        };
        let par = use_par(self.len());
        for ph in order {
            let mut mine: Vec<(usize, &mut [f64])> = Vec::with_capacity(nz / 2 + 1);
            let mut others: Vec<Option<&[f64]>> = vec![None; nz];
            for (k, pl) in x.chunks_mut(nxy).enumerate() {
                if phase_of(k) == ph {
                    mine.push((k, pl));
                } else {
                    let s: &[f64] = pl;
                    others[k] = Some(s);
                }
            }
            let others = &others;
            let work = |(k, pl): &mut (usize, &mut [f64])| {
                let k = *k;
                let zm = nb_index(k, nz, pz, false).and_then(|kk| others[kk].map(|s| (kk, s)));
                let zp = nb_index(k, nz, pz, true).and_then(|kk| others[kk].map(|s| (kk, s)));
                let mut tmp = RowW::new(nx);
                self.gs_plane(k, pl, zm, zp, b, color, reverse, &mut tmp);
            };
            if par {
                mine.par_iter_mut().for_each(work);
            } else {
                mine.iter_mut().for_each(work);
            }
        }
    }

    /// Updates the cells of `color` in plane `k` (values `pl`, z-neighbour planes `zm`, `zp`)
    /// row by row, `j = 0..ny` (`reverse`: `ny−1..=0`), each row from the current values of
    /// its neighbours. Cells of one colour are coupled only across an odd periodic seam: in y
    /// (rows 0 and ny−1, handled by the sequential row order) and in x (cells 0 and nx−1 of a
    /// row, updated one after the other: cell 0 first, or cell nx−1 first if `reverse`). So
    /// a half sweep is a Gauss–Seidel sweep in a fixed order and the `reverse` one visits the
    /// same cells in exactly the opposite order (its adjoint).
    #[allow(clippy::too_many_arguments)]
    fn gs_plane(
        &self,
        k: usize,
        pl: &mut [f64],
        zm: Option<(usize, &[f64])>,
        zp: Option<(usize, &[f64])>,
        b: &[f64],
        color: usize,
        reverse: bool,
        s: &mut RowW,
    ) {
        let [nx, ny, _] = self.dims.n;
        let nxy = nx * ny;
        let base = k * nxy;
        let py = self.dims.periodic[1];
        let odd_px = self.dims.periodic[0] && nx % 2 == 1 && nx > 1;
        let mut t = std::mem::take(&mut s.t);
        for jr in 0..ny {
            let j = if reverse { ny - 1 - jr } else { jr };
            let r = j * nx;
            let g0 = base + r;
            let jm = nb_index(j, ny, py, false);
            let jp = nb_index(j, ny, py, true);
            let nb = RowNb {
                ym: jm.map(|jj| base + jj * nx),
                yp: jp.map(|jj| base + jj * nx),
                zm: zm.map(|(kk, _)| kk * nxy + r),
                zp: zp.map(|(kk, _)| kk * nxy + r),
            };
            {
                let xr = &pl[r..r + nx];
                let xym = jm.map_or(xr, |jj| &pl[jj * nx..jj * nx + nx]);
                let xyp = jp.map_or(xr, |jj| &pl[jj * nx..jj * nx + nx]);
                let xzm = zm.map_or(xr, |(_, xs)| &xs[r..r + nx]);
                let xzp = zp.map_or(xr, |(_, xs)| &xs[r..r + nx]);
                self.neighbour_sum(g0, nb, xr, xym, xyp, xzm, xzp, &mut t, s);
            }
            let br = &b[g0..g0 + nx];
            let start = (color + j + k) % 2;
            let row = &mut pl[r..r + nx];
            let idg = self.src(4, g0);
            // Odd periodic x: cells 0 and nx−1 are both of this colour and linked across the
            // seam (weight `w0[nx−1]`); the one updated second sees the new value of the
            // other (its neighbour sum is corrected by the change).
            let seam = odd_px && start == 0;
            let end = if seam { nx - 1 } else { nx };
            let w_seam = if seam {
                self.src(0, g0).at(nx - 1)
            } else {
                0.0
            };
            if seam && reverse {
                let old = row[nx - 1];
                row[nx - 1] = (br[nx - 1] + t[nx - 1]) * idg.at(nx - 1);
                t[0] += w_seam * (row[nx - 1] - old);
            }
            let old0 = row[0];
            match idg {
                Src::Run { lo, hi, v, out } => {
                    let mut i = start;
                    while i < end {
                        let id = if i >= lo && i < hi { v } else { out };
                        row[i] = (br[i] + t[i]) * id;
                        i += 2;
                    }
                }
                _ => {
                    let idg = &self.inv_diag[g0..g0 + nx];
                    let mut i = start;
                    while i < end {
                        row[i] = (br[i] + t[i]) * idg[i];
                        i += 2;
                    }
                }
            }
            if seam && !reverse {
                t[nx - 1] += w_seam * (row[0] - old0);
                row[nx - 1] = (br[nx - 1] + t[nx - 1]) * idg.at(nx - 1);
            }
        }
        s.t = t;
    }

    /// Symmetric Gauss–Seidel smoothing: `sweeps` red–black sweeps, forward colour order
    /// (red, black) if `!reverse`, else backward (black, red) with every half sweep in the
    /// opposite order, so that the `reverse` smoother is the exact adjoint of the forward one
    /// (a symmetric V-cycle for CG) for any periodicity and odd or even sizes.
    pub fn smooth(&self, b: &[f64], x: &mut [f64], sweeps: usize, reverse: bool) {
        for _ in 0..sweeps {
            if reverse {
                self.gs_color(b, x, 1, true);
                self.gs_color(b, x, 0, true);
            } else {
                self.gs_color(b, x, 0, false);
                self.gs_color(b, x, 1, false);
            }
        }
    }

    /// Aggregation coarsening (2 × 2 × 2 children per coarse cell, fewer at odd ends):
    /// mass terms are summed, Laplacian-type terms (links and Dirichlet closures) are summed
    /// and scaled by `lap_scale` (½ reproduces the rediscretised operator on the coarse
    /// spacing).
    pub fn coarsen(&self, lap_scale: f64) -> Stencil {
        let f = self.dims;
        let mut cn = [1usize; 3];
        for d in 0..3 {
            cn[d] = if f.n[d] > 1 { f.n[d].div_ceil(2) } else { 1 };
        }
        let cd = Dims {
            n: cn,
            periodic: f.periodic,
        };
        let mut c = Stencil::identity(cd);
        c.shift = self.shift;
        let nc = cd.len();
        let mut closure = vec![0.0; nc];
        let mut vol = vec![0.0; nc];
        let mut act = vec![false; nc];
        let mut w = [vec![0.0; nc], vec![0.0; nc], vec![0.0; nc]];
        let st = [1, f.n[0], f.n[0] * f.n[1]];
        for kz in 0..f.n[2] {
            for jy in 0..f.n[1] {
                let row = f.idx(0, jy, kz);
                let crow = cd.idx(0, jy / 2, kz / 2);
                let ijk_yz = [0, jy, kz];
                for ix in 0..f.n[0] {
                    let i = row + ix;
                    if !self.active[i] {
                        continue;
                    }
                    let ci = crow + ix / 2;
                    act[ci] = true;
                    vol[ci] += self.vol[i];
                    let mut ijk = ijk_yz;
                    ijk[0] = ix;
                    closure[ci] +=
                        self.diag[i] - self.shift * self.vol[i] - self.link_sum_at(i, ijk, st);
                    for d in 0..3 {
                        let wl = self.w[d][i];
                        if wl == 0.0 {
                            continue;
                        }
                        // The +d link leaves the coarse cell when the index is odd, or wraps
                        // onto a different coarse cell.
                        let t = ijk[d];
                        let crosses = if t + 1 < f.n[d] {
                            t % 2 == 1
                        } else {
                            f.periodic[d] && cd.n[d] > 1
                        };
                        if crosses {
                            w[d][ci] += lap_scale * wl;
                        }
                    }
                }
            }
        }
        c.w = w;
        c.vol = vol;
        c.active = act;
        let cst = [1, cd.n[0], cd.n[0] * cd.n[1]];
        for ci in 0..nc {
            if c.active[ci] {
                let links = c.link_sum_at(ci, cd.ijk(ci), cst);
                c.diag[ci] = c.shift * c.vol[ci] + lap_scale * closure[ci].max(0.0) + links;
            } else {
                c.diag[ci] = 1.0;
            }
        }
        c.finalize();
        c
    }

    /// Sums fine values over the active children of each coarse cell (restriction,
    /// the transpose of [`Stencil::prolong_add`]).
    pub fn restrict(&self, cd: Dims, fine: &[f64], out: &mut [f64]) {
        out.iter_mut().for_each(|v| *v = 0.0);
        let f = self.dims;
        for kz in 0..f.n[2] {
            for jy in 0..f.n[1] {
                let row = f.idx(0, jy, kz);
                let crow = cd.idx(0, jy / 2, kz / 2);
                for ix in 0..f.n[0] {
                    let i = row + ix;
                    if self.active[i] {
                        out[crow + ix / 2] += fine[i];
                    }
                }
            }
        }
    }

    /// Adds the coarse correction to every active fine cell (piecewise-constant prolongation).
    pub fn prolong_add(&self, cd: Dims, xc: &[f64], fine: &mut [f64]) {
        let f = self.dims;
        let [nx, ny, _] = f.n;
        let work = |kz: usize, pl: &mut [f64]| {
            for jy in 0..ny {
                let crow = cd.idx(0, jy / 2, kz / 2);
                let row = f.idx(0, jy, kz);
                for ix in 0..nx {
                    if self.active[row + ix] {
                        pl[jy * nx + ix] += xc[crow + ix / 2];
                    }
                }
            }
        };
        if use_par(self.len()) {
            fine.par_chunks_mut(nx * ny)
                .enumerate()
                .for_each(|(k, pl)| work(k, pl));
        } else {
            fine.chunks_mut(nx * ny)
                .enumerate()
                .for_each(|(k, pl)| work(k, pl));
        }
    }
}

/// Dot product of one chunk with eight interleaved accumulators (vectorisable, fixed
/// order, so the result does not depend on the thread count).
#[inline]
fn chunk_dot(x: &[f64], y: &[f64]) -> f64 {
    let mut acc = [0.0f64; 8];
    let n8 = x.len() / 8 * 8;
    for (cx, cy) in x[..n8].chunks_exact(8).zip(y[..n8].chunks_exact(8)) {
        for l in 0..8 {
            acc[l] += cx[l] * cy[l];
        }
    }
    let mut tail = 0.0;
    for i in n8..x.len() {
        tail += x[i] * y[i];
    }
    ((acc[0] + acc[4]) + (acc[1] + acc[5])) + ((acc[2] + acc[6]) + (acc[3] + acc[7])) + tail
}

/// Deterministic dot product (fixed chunking, sequential sum of chunk sums).
pub fn dot(a: &[f64], b: &[f64]) -> f64 {
    if use_par(a.len()) {
        let parts: Vec<f64> = a
            .par_chunks(RED_CHUNK)
            .zip(b.par_chunks(RED_CHUNK))
            .map(|(x, y)| chunk_dot(x, y))
            .collect();
        parts.iter().sum()
    } else {
        let mut s = 0.0;
        for (x, y) in a.chunks(RED_CHUNK).zip(b.chunks(RED_CHUNK)) {
            s += chunk_dot(x, y);
        }
        s
    }
}

/// Euclidean norm (deterministic).
pub fn norm(a: &[f64]) -> f64 {
    dot(a, a).sqrt()
}

/// `y += alpha x` (parallel for large vectors).
pub fn axpy(alpha: f64, x: &[f64], y: &mut [f64]) {
    if use_par(y.len()) {
        y.par_chunks_mut(RED_CHUNK)
            .zip(x.par_chunks(RED_CHUNK))
            .for_each(|(yc, xc)| yc.iter_mut().zip(xc).for_each(|(a, b)| *a += alpha * b));
    } else {
        y.iter_mut().zip(x).for_each(|(a, b)| *a += alpha * b);
    }
}

/// `p = z + beta p` (parallel for large vectors).
pub fn xpby(z: &[f64], beta: f64, p: &mut [f64]) {
    if use_par(p.len()) {
        p.par_chunks_mut(RED_CHUNK)
            .zip(z.par_chunks(RED_CHUNK))
            .for_each(|(pc, zc)| pc.iter_mut().zip(zc).for_each(|(a, b)| *a = b + beta * *a));
    } else {
        p.iter_mut().zip(z).for_each(|(a, b)| *a = b + beta * *a);
    }
}

/// Floating (pure-Neumann) connected components of a singular system: the constant on each
/// is in the null space. `comp[i]` is the component of unknown `i` or `u32::MAX`.
#[derive(Debug, Clone, Default)]
pub struct Nullspace {
    /// Component id per unknown, `u32::MAX` for anchored or inactive unknowns.
    pub comp: Vec<u32>,
    /// Number of floating components.
    pub n_comp: usize,
    /// Members per component (counts).
    pub count: Vec<usize>,
}

impl Nullspace {
    /// True if the system is non-singular.
    pub fn is_empty(&self) -> bool {
        self.n_comp == 0
    }

    /// Removes the mean over each floating component (makes a right-hand side compatible or
    /// fixes the free constant of a solution).
    pub fn project(&self, v: &mut [f64]) {
        if self.n_comp == 0 {
            return;
        }
        if self.n_comp == 1 {
            // Deterministic chunked sum over the members.
            let sum: f64 = v
                .chunks(RED_CHUNK)
                .zip(self.comp.chunks(RED_CHUNK))
                .map(|(x, c)| {
                    x.iter()
                        .zip(c)
                        .filter(|(_, c)| **c == 0)
                        .map(|(x, _)| *x)
                        .sum::<f64>()
                })
                .collect::<Vec<f64>>()
                .iter()
                .sum();
            let mean = sum / self.count[0].max(1) as f64;
            v.iter_mut().zip(&self.comp).for_each(|(x, c)| {
                if *c == 0 {
                    *x -= mean;
                }
            });
            return;
        }
        let mut sum = vec![0.0; self.n_comp];
        for (i, &c) in self.comp.iter().enumerate() {
            if c != u32::MAX {
                sum[c as usize] += v[i];
            }
        }
        for c in 0..self.n_comp {
            sum[c] /= self.count[c].max(1) as f64;
        }
        for (i, &c) in self.comp.iter().enumerate() {
            if c != u32::MAX {
                v[i] -= sum[c as usize];
            }
        }
    }

    /// Finds the floating components of `a`: connected sets of active unknowns (through
    /// non-zero links) none of whose rows has a diagonal exceeding its link sum (no Dirichlet
    /// closure and no mass term).
    pub fn find(a: &Stencil) -> Nullspace {
        let n = a.len();
        let mut comp = vec![u32::MAX; n];
        let mut seen = vec![false; n];
        let mut n_comp = 0usize;
        let mut count = Vec::new();
        let mut stack = Vec::new();
        let mut members = Vec::new();
        for s in 0..n {
            if seen[s] || !a.active[s] {
                continue;
            }
            seen[s] = true;
            stack.push(s);
            members.clear();
            let mut anchored = false;
            while let Some(i) = stack.pop() {
                members.push(i);
                let ls = a.link_sum(i);
                if a.diag[i] > ls * (1.0 + 1e-12) + 1e-300 {
                    anchored = true;
                }
                for d in 0..3 {
                    if a.w[d][i] != 0.0 {
                        if let Some(j) = a.up(i, d) {
                            if !seen[j] && a.active[j] {
                                seen[j] = true;
                                stack.push(j);
                            }
                        }
                    }
                    if let Some(j) = a.down(i, d) {
                        if a.w[d][j] != 0.0 && !seen[j] && a.active[j] {
                            seen[j] = true;
                            stack.push(j);
                        }
                    }
                }
            }
            if !anchored {
                for &i in &members {
                    comp[i] = n_comp as u32;
                }
                count.push(members.len());
                n_comp += 1;
            }
        }
        Nullspace {
            comp,
            n_comp,
            count,
        }
    }
}
