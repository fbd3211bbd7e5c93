//! Explicit advection term of eq 1, `(u·∇)u` in conservative form `∇·(u u)`, second-order
//! central differences on the MAC grid (Harlow & Welch 1965; energy conserving for
//! divergence-free fields). Boundary values come from one ghost layer per component filled
//! from the box-face conditions.

use crate::bc::{BoundaryConditions, FaceBc};
use crate::grid::{BoxFace, Dims, Layout};
use crate::stencil::for_each_plane;

/// Padded (one ghost layer) copies of the three velocity components.
#[derive(Debug, Clone)]
pub struct Padded {
    /// Padded dimensions per component.
    pub dims: [[usize; 3]; 3],
    /// Values per component.
    pub v: [Vec<f64>; 3],
}

impl Padded {
    /// Zeroed padded arrays for `layout`.
    pub fn new(layout: &Layout) -> Self {
        let dims = [0, 1, 2].map(|c| {
            let n = layout.faces(c).n;
            [n[0] + 2, n[1] + 2, n[2] + 2]
        });
        let v = [0, 1, 2].map(|c| vec![0.0; dims[c][0] * dims[c][1] * dims[c][2]]);
        Self { dims, v }
    }

    #[inline(always)]
    fn pidx(d: &[usize; 3], i: usize, j: usize, k: usize) -> usize {
        i + d[0] * (j + d[1] * k)
    }

    /// Copies `u` into the interiors and fills the ghost layers from the boundary conditions.
    pub fn fill(
        &mut self,
        layout: &Layout,
        bc: &BoundaryConditions,
        u: &[Vec<f64>; 3],
        ov: &[Option<[Vec<f64>; 3]>; 6],
    ) {
        for c in 0..3 {
            let fd = layout.faces(c);
            let pd = self.dims[c];
            let pv = &mut self.v[c];
            let uc = &u[c];
            for k in 0..fd.n[2] {
                for j in 0..fd.n[1] {
                    let src = fd.idx(0, j, k);
                    let dst = Self::pidx(&pd, 1, j + 1, k + 1);
                    pv[dst..dst + fd.n[0]].copy_from_slice(&uc[src..src + fd.n[0]]);
                }
            }
            for d in 0..3 {
                Self::fill_dir(layout, bc, c, d, fd, pd, pv, ov);
            }
        }
    }

    #[allow(clippy::too_many_arguments)]
    fn fill_dir(
        layout: &Layout,
        bc: &BoundaryConditions,
        c: usize,
        d: usize,
        fd: Dims,
        pd: [usize; 3],
        pv: &mut [f64],
        ov: &[Option<[Vec<f64>; 3]>; 6],
    ) {
        let m = fd.n[d];
        let (a1, a2) = match d {
            0 => (1, 2),
            1 => (0, 2),
            _ => (0, 1),
        };
        let at = |t: usize, p: usize, q: usize| -> usize {
            let mut ijk = [0usize; 3];
            ijk[d] = t;
            ijk[a1] = p;
            ijk[a2] = q;
            Self::pidx(&pd, ijk[0], ijk[1], ijk[2])
        };
        for side in [false, true] {
            let ghost = if side { m + 1 } else { 0 };
            let adj = if side { m } else { 1 };
            let rule = if layout.periodic[d] {
                Rule::Copy(if side { 1 } else { m })
            } else {
                let face = BoxFace::of(d, side);
                if d == c {
                    Rule::Copy(adj)
                } else {
                    match bc.get(face) {
                        FaceBc::NoSlip | FaceBc::Inflow(_) => Rule::Reflect(0.0),
                        FaceBc::MovingWall { velocity } => Rule::Reflect(velocity[c]),
                        FaceBc::Pressure { .. } | FaceBc::Periodic => Rule::Copy(adj),
                    }
                }
            };
            let over = if layout.periodic[d] || d == c {
                None
            } else {
                ov[BoxFace::of(d, side).index()].as_ref().map(|o| &o[c])
            };
            for q in 0..pd[a2] {
                for p in 0..pd[a1] {
                    let g = at(ghost, p, q);
                    pv[g] = match rule {
                        Rule::Copy(t) => pv[at(t, p, q)],
                        Rule::Reflect(uw) => {
                            let w = match over {
                                Some(o) if p >= 1 && q >= 1 && p <= fd.n[a1] && q <= fd.n[a2] => {
                                    o[(p - 1) + fd.n[a1] * (q - 1)]
                                }
                                _ => uw,
                            };
                            2.0 * w - pv[at(adj, p, q)]
                        }
                    };
                }
            }
        }
    }
}

#[derive(Clone, Copy)]
enum Rule {
    Copy(usize),
    Reflect(f64),
}

/// Computes `out[c] = ∇·(u u_c)` at every face of component `c` (values on fixed faces are
/// computed too and ignored by the caller).
pub fn advection(layout: &Layout, pad: &Padded, out: &mut [Vec<f64>; 3]) {
    let inv_h = 1.0 / layout.grid.spacing;
    for c in 0..3 {
        let fd = layout.faces(c);
        let [nx, ny, _] = fd.n;
        let pdc = pad.dims[c];
        let uc = &pad.v[c];
        let sc = [1, pdc[0], pdc[0] * pdc[1]];
        let others: Vec<usize> = (0..3).filter(|&d| d != c).collect();
        let plane = |k: usize, o: &mut [f64]| {
            for j in 0..ny {
                for i in 0..nx {
                    let ijk = [i, j, k];
                    let pc = Padded::pidx(&pdc, i + 1, j + 1, k + 1);
                    let ua = 0.5 * (uc[pc] + uc[pc + sc[c]]);
                    let ub = 0.5 * (uc[pc - sc[c]] + uc[pc]);
                    let mut n = ua * ua - ub * ub;
                    for &d in &others {
                        let pdd = pad.dims[d];
                        let ud = &pad.v[d];
                        let sd = [1, pdd[0], pdd[0] * pdd[1]];
                        // comp-d entry at (cell i_c − 1, face j_d) in padded indices.
                        let mut q = [ijk[0] + 1, ijk[1] + 1, ijk[2] + 1];
                        q[c] -= 1;
                        let b = Padded::pidx(&pdd, q[0], q[1], q[2]);
                        let vlo = 0.5 * (ud[b] + ud[b + sd[c]]);
                        let vhi = 0.5 * (ud[b + sd[d]] + ud[b + sd[c] + sd[d]]);
                        let chi = 0.5 * (uc[pc] + uc[pc + sc[d]]);
                        let clo = 0.5 * (uc[pc - sc[d]] + uc[pc]);
                        n += vhi * chi - vlo * clo;
                    }
                    o[j * nx + i] = n * inv_h;
                }
            }
        };
        for_each_plane(
            &mut out[c],
            nx * ny,
            crate::stencil::use_par(fd.len()),
            plane,
        );
    }
}
