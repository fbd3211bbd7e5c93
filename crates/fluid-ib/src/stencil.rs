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
    zero_row: Vec<f64>,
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
            zero_row: vec![0.0; dims.n[0]],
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
    fn row_kernel(&self, r0: usize, nb: RowNb, x: &[f64], b: Option<&[f64]>, out: &mut [f64]) {
        let nx = self.dims.n[0];
        let d = &self.diag[r0..r0 + nx];
        let w0 = &self.w[0][r0..r0 + nx];
        let xr = &x[r0..r0 + nx];
        let z = &self.zero_row[..];
        let (xym, wym) = match nb.ym {
            Some(o) => (&x[o..o + nx], &self.w[1][o..o + nx]),
            None => (xr, z),
        };
        let (xyp, wyp) = match nb.yp {
            Some(o) => (&x[o..o + nx], &self.w[1][r0..r0 + nx]),
            None => (xr, z),
        };
        let (xzm, wzm) = match nb.zm {
            Some(o) => (&x[o..o + nx], &self.w[2][o..o + nx]),
            None => (xr, z),
        };
        let (xzp, wzp) = match nb.zp {
            Some(o) => (&x[o..o + nx], &self.w[2][r0..r0 + nx]),
            None => (xr, z),
        };
        // y/z part and diagonal, vectorisable.
        for i in 0..nx {
            let s = d[i] * xr[i]
                - wym[i] * xym[i]
                - wyp[i] * xyp[i]
                - wzm[i] * xzm[i]
                - wzp[i] * xzp[i];
            out[i] = s;
        }
        // x links.
        if nx > 1 {
            for i in 1..nx - 1 {
                out[i] -= w0[i] * xr[i + 1] + w0[i - 1] * xr[i - 1];
            }
            out[0] -= w0[0] * xr[1];
            out[nx - 1] -= w0[nx - 2] * xr[nx - 2];
            if self.dims.periodic[0] {
                // Wrap link between nx-1 and 0 stored at nx-1.
                out[0] -= w0[nx - 1] * xr[nx - 1];
                out[nx - 1] -= w0[nx - 1] * xr[0];
            }
        }
        if let Some(b) = b {
            let br = &b[r0..r0 + nx];
            for i in 0..nx {
                out[i] = br[i] - out[i];
            }
        }
    }

    fn rows_apply(&self, x: &[f64], b: Option<&[f64]>, y: &mut [f64]) {
        let [nx, ny, _] = self.dims.n;
        let nxy = nx * ny;
        let plane = |k: usize, yp: &mut [f64]| {
            for j in 0..ny {
                let r0 = nx * (j + ny * k);
                let nb = self.row_nb(j, k);
                self.row_kernel(r0, nb, x, b, &mut yp[j * nx..(j + 1) * nx]);
            }
        };
        if use_par(self.len()) {
            y.par_chunks_mut(nxy)
                .enumerate()
                .for_each(|(k, yp)| plane(k, yp));
        } else {
            y.chunks_mut(nxy)
                .enumerate()
                .for_each(|(k, yp)| plane(k, yp));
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
    /// neighbours; each update is a pure function of the other colour, so the result does
    /// not depend on the number of threads.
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
                let mut tmp = vec![0.0; nx];
                self.gs_plane(k, pl, zm, zp, b, color, &mut tmp);
            };
            if par {
                mine.par_iter_mut().for_each(work);
            } else {
                mine.iter_mut().for_each(work);
            }
        }
    }

    #[allow(clippy::too_many_arguments)]
    fn gs_plane(
        &self,
        k: usize,
        pl: &mut [f64],
        zm: Option<(usize, &[f64])>,
        zp: Option<(usize, &[f64])>,
        b: &[f64],
        color: usize,
        tmp: &mut [f64],
    ) {
        let [nx, ny, _] = self.dims.n;
        let nxy = nx * ny;
        let base = k * nxy;
        let px = self.dims.periodic[0];
        let py = self.dims.periodic[1];
        let z = &self.zero_row[..];
        for j in 0..ny {
            let r = j * nx;
            let g0 = base + r;
            {
                let xr = &pl[r..r + nx];
                let (xym, wym) = match nb_index(j, ny, py, false) {
                    Some(jj) => (
                        &pl[jj * nx..jj * nx + nx],
                        &self.w[1][base + jj * nx..base + jj * nx + nx],
                    ),
                    None => (xr, z),
                };
                let (xyp, wyp) = match nb_index(j, ny, py, true) {
                    Some(jj) => (&pl[jj * nx..jj * nx + nx], &self.w[1][g0..g0 + nx]),
                    None => (xr, z),
                };
                let (xzm, wzm) = match zm {
                    Some((kk, xs)) => (&xs[r..r + nx], &self.w[2][kk * nxy + r..kk * nxy + r + nx]),
                    None => (xr, z),
                };
                let (xzp, wzp) = match zp {
                    Some((_, xs)) => (&xs[r..r + nx], &self.w[2][g0..g0 + nx]),
                    None => (xr, z),
                };
                let br = &b[g0..g0 + nx];
                let w0 = &self.w[0][g0..g0 + nx];
                let t = &mut tmp[..nx];
                for i in 0..nx {
                    t[i] = br[i]
                        + wym[i] * xym[i]
                        + wyp[i] * xyp[i]
                        + wzm[i] * xzm[i]
                        + wzp[i] * xzp[i];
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
            let d = &self.diag[g0..g0 + nx];
            let start = (color + j + k) % 2;
            let row = &mut pl[r..r + nx];
            let mut i = start;
            while i < nx {
                row[i] = tmp[i] / d[i];
                i += 2;
            }
        }
    }

    /// Symmetric Gauss–Seidel smoothing: `sweeps` red–black sweeps, forward colour order
    /// (red, black) if `!reverse`, else backward (black, red) with reversed plane phases.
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
        for kz in 0..f.n[2] {
            for jy in 0..f.n[1] {
                for ix in 0..f.n[0] {
                    let i = f.idx(ix, jy, kz);
                    if !self.active[i] {
                        continue;
                    }
                    let ci = cd.idx(ix / 2, jy / 2, kz / 2);
                    act[ci] = true;
                    vol[ci] += self.vol[i];
                    closure[ci] += self.diag[i] - self.shift * self.vol[i] - self.link_sum(i);
                    for d in 0..3 {
                        let wl = self.w[d][i];
                        if wl == 0.0 {
                            continue;
                        }
                        let Some(j) = self.up(i, d) else { continue };
                        let jj = f.ijk(j);
                        let cj = cd.idx(jj[0] / 2, jj[1] / 2, jj[2] / 2);
                        if cj != ci {
                            w[d][ci] += lap_scale * wl;
                        }
                    }
                }
            }
        }
        c.w = w;
        c.vol = vol;
        c.active = act;
        for ci in 0..nc {
            if c.active[ci] {
                let links = c.link_sum(ci);
                c.diag[ci] = c.shift * c.vol[ci] + lap_scale * closure[ci].max(0.0) + links;
            } else {
                c.diag[ci] = 1.0;
            }
        }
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

/// Deterministic dot product (fixed chunking, sequential sum of chunk sums).
pub fn dot(a: &[f64], b: &[f64]) -> f64 {
    if use_par(a.len()) {
        let parts: Vec<f64> = a
            .par_chunks(RED_CHUNK)
            .zip(b.par_chunks(RED_CHUNK))
            .map(|(x, y)| x.iter().zip(y).map(|(p, q)| p * q).sum::<f64>())
            .collect();
        parts.iter().sum()
    } else {
        a.chunks(RED_CHUNK)
            .zip(b.chunks(RED_CHUNK))
            .map(|(x, y)| x.iter().zip(y).map(|(p, q)| p * q).sum::<f64>())
            .collect::<Vec<f64>>()
            .iter()
            .sum()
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
