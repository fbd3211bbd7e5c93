//! Symmetric 7-point operators on structured grids: the discrete Helmholtz (implicit viscous)
//! and Poisson (pressure) systems of the MAC scheme, in finite-volume scaling
//! (`(A x)_i = d_i x_i − Σ_nb w_{i,nb} x_nb`, every coefficient integrated over a control
//! volume), with deterministic rayon-parallel kernels.
//!
//! Rows of fixed unknowns (Dirichlet faces, solid faces, inactive cells) are identity rows
//! (`d = 1`, no links); links to them are folded into the diagonal and the right-hand side by
//! the assembler, so every operator here is symmetric positive (semi-)definite.
//!
//! Files: `rows` (the compressed row descriptors and the operator application `A x`,
//! `b − A x`, the fused residual and restriction), `smooth` (red–black Gauss–Seidel),
//! `transfer` (multigrid coarsening, restriction and prolongation), `vector` (the
//! deterministic dot product, norm and updates), `nullspace` (the floating components of
//! a singular system). This file holds [`Stencil`] and its set-up.

use crate::grid::Dims;
use rayon::prelude::*;

mod nullspace;
mod rows;
mod smooth;
mod transfer;
mod vector;

pub use nullspace::Nullspace;
use rows::RowDesc;
pub use vector::{axpy, dot, norm, xpby};

/// Below this many unknowns kernels run sequentially (results are identical either way).
pub(crate) const PAR_MIN: usize = 16_384;

/// True if a kernel over `n` unknowns should use the rayon pool (large enough and more than
/// one thread; the results do not depend on it).
#[inline]
pub(crate) fn use_par(n: usize) -> bool {
    n >= PAR_MIN && rayon::current_num_threads() > 1
}

/// Runs `f(k, plane)` on the consecutive `len`-long chunks of `out` (the z-planes of a grid
/// array), on the rayon pool when `par`. Every chunk is written by exactly one call, so the
/// result does not depend on `par` or the number of threads.
#[inline]
pub(crate) fn for_each_plane<F>(out: &mut [f64], len: usize, par: bool, f: F)
where
    F: Fn(usize, &mut [f64]) + Sync,
{
    if par {
        out.par_chunks_mut(len)
            .enumerate()
            .for_each(|(k, o)| f(k, o));
    } else {
        out.chunks_mut(len).enumerate().for_each(|(k, o)| f(k, o));
    }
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
        self.neighbour(idx, d, true)
    }

    /// Index of the `−d` neighbour of `idx` (wrapped), if it exists.
    #[inline]
    pub fn down(&self, idx: usize, d: usize) -> Option<usize> {
        self.neighbour(idx, d, false)
    }

    /// Index of the `±d` neighbour of `idx` (`up`: `+d`; wrapped), if it exists.
    #[inline]
    fn neighbour(&self, idx: usize, d: usize, up: bool) -> Option<usize> {
        let ijk = self.dims.ijk(idx);
        if self.dims.n[d] == 1 {
            return None;
        }
        self.dims
            .neighbour(ijk, d, up)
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
}
