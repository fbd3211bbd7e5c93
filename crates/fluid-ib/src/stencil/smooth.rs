//! Red–black Gauss–Seidel: the half sweeps over one colour (planes in phases, rows in
//! order) and the symmetric smoother built from them.

use super::rows::{RowNb, RowW, Src, nb_index};
use super::{Stencil, use_par};
use rayon::prelude::*;

impl Stencil {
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

    /// [`Stencil::smooth`] forward from `x = 0`, whatever `x` holds on entry: the first
    /// half sweep of a zero field is `x = b / d` on the cells of colour 0 (their neighbour
    /// sums vanish), so it is done without the neighbour sums and without zeroing `x` first
    /// (the colour-1 half sweep then overwrites the other cells). The same iterate as zeroing
    /// `x` and calling `smooth(b, x, sweeps, false)`; an operator with an odd periodic axis,
    /// where cells of one colour are linked across the seam, takes that path.
    pub fn smooth_from_zero(&self, b: &[f64], x: &mut [f64], sweeps: usize) {
        let [nx, ny, nz] = self.dims.n;
        let odd_periodic = (0..3).any(|d| self.dims.periodic[d] && self.dims.n[d] % 2 == 1);
        if sweeps == 0 || odd_periodic {
            x.iter_mut().for_each(|v| *v = 0.0);
            self.smooth(b, x, sweeps, false);
            return;
        }
        let nxy = nx * ny;
        let id = &self.inv_diag;
        let red = |k: usize, pl: &mut [f64]| {
            let base = k * nxy;
            for j in 0..ny {
                let r = j * nx;
                let start = (j + k) % 2;
                let row = &mut pl[r..r + nx];
                let br = &b[base + r..base + r + nx];
                let ir = &id[base + r..base + r + nx];
                for i in 0..nx {
                    row[i] = if i % 2 == start { br[i] * ir[i] } else { 0.0 };
                }
            }
        };
        debug_assert_eq!(x.len(), nxy * nz);
        super::for_each_plane(x, nxy, use_par(self.len()), red);
        self.gs_color(b, x, 1, false);
        self.smooth(b, x, sweeps - 1, false);
    }
}
