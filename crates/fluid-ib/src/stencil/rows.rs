//! Row descriptors of the coefficient arrays and the operator application: `A x`, `b − A x`
//! and the fused residual and restriction, row by row over x-rows.

use super::{Stencil, for_each_plane, use_par};
use crate::grid::Dims;
use rayon::prelude::*;

/// Content of one row of a coefficient array.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(super) enum RowDesc {
    /// `v` on `lo..hi`, `out` elsewhere.
    Run { lo: u32, hi: u32, v: f64, out: f64 },
    /// Read the array.
    Array,
}

impl RowDesc {
    pub(super) fn of(row: &[f64]) -> RowDesc {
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
pub(super) enum Src<'a> {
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
    pub(super) fn at(&self, i: usize) -> f64 {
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
pub(super) struct RowW {
    w0: Vec<f64>,
    wym: Vec<f64>,
    wyp: Vec<f64>,
    wzm: Vec<f64>,
    wzp: Vec<f64>,
    pub(super) t: Vec<f64>,
}

impl RowW {
    pub(super) fn new(nx: usize) -> Self {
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
pub(super) struct RowNb {
    pub(super) ym: Option<usize>,
    pub(super) yp: Option<usize>,
    pub(super) zm: Option<usize>,
    pub(super) zp: Option<usize>,
}

#[inline]
pub(super) fn nb_index(j: usize, n: usize, periodic: bool, up: bool) -> Option<usize> {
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
    /// The source of array `a` (0..3 weights, 3 diag, 4 inverse diag) for the row starting at
    /// `start`.
    #[inline]
    pub(super) fn src(&self, a: usize, start: usize) -> Src<'_> {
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
    pub(super) fn neighbour_sum(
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

    #[inline]
    pub(super) fn row_nb(&self, j: usize, k: usize) -> RowNb {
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
        for_each_plane(out, cnxy, use_par(self.len()), cplane);
    }

    /// `y = A x`.
    pub fn apply(&self, x: &[f64], y: &mut [f64]) {
        self.rows_apply(x, None, y);
    }

    /// `r = b − A x`.
    pub fn residual(&self, b: &[f64], x: &[f64], r: &mut [f64]) {
        self.rows_apply(x, Some(b), r);
    }
}
