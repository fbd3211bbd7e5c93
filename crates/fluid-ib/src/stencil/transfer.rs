//! Multigrid transfer: aggregation coarsening of the operator, restriction (sum over the
//! children) and piecewise-constant prolongation.

use super::{Stencil, for_each_plane, use_par};
use crate::grid::Dims;

impl Stencil {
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
        for_each_plane(fine, nx * ny, use_par(self.len()), work);
    }
}
