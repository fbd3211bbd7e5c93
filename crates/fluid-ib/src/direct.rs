//! Sparse Cholesky (LLᵀ) of a [`Stencil`] with faer's low-level API: the symbolic analysis
//! (AMD ordering, elimination tree, supernodal/simplicial choice) is done once per sparsity
//! pattern; the numeric factorisation is redone only when the coefficients change (Δt,
//! immersed geometry); the scratch [`MemBuffer`] is allocated once and reused by every
//! factorisation and solve (DESIGN §4).
//!
//! Singular (floating) systems are made definite by eliminating one unknown per floating
//! component (its value is pinned to zero, which is exact for a compatible right-hand side).

use crate::error::{FluidError, Result};
use crate::stencil::{Nullspace, Stencil};
use faer::dyn_stack::{MemBuffer, MemStack, StackReq};
use faer::linalg::cholesky::llt::factor::LltRegularization;
use faer::sparse::linalg::cholesky::{
    LltRef, SymbolicCholesky, SymmetricOrdering, factorize_symbolic_cholesky,
};
use faer::sparse::{SparseColMatRef, SymbolicSparseColMatRef};
use faer::{Conj, MatMut, Par, Side};

/// A factorised stencil operator.
pub struct DirectCholesky {
    n: usize,
    col_ptr: Vec<usize>,
    row_idx: Vec<usize>,
    values: Vec<f64>,
    diag_slot: Vec<usize>,
    /// `link_slot[d][i]`: value slot of link `(i, i+e_d)`, `usize::MAX` if not in the pattern.
    link_slot: [Vec<usize>; 3],
    symbolic: SymbolicCholesky<usize>,
    l_values: Vec<f64>,
    mem: MemBuffer,
    pinned: Vec<bool>,
    factored: bool,
    /// Number of numeric factorisations performed.
    pub factorisations: usize,
}

impl std::fmt::Debug for DirectCholesky {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("DirectCholesky")
            .field("n", &self.n)
            .field("nnz", &self.values.len())
            .field("l_nnz", &self.l_values.len())
            .field("factorisations", &self.factorisations)
            .finish()
    }
}

impl DirectCholesky {
    /// Symbolic analysis of the pattern of `a` (every link with non-zero weight now, plus the
    /// diagonal); later coefficient changes may only zero links, not add new ones.
    pub fn new(a: &Stencil, null: &Nullspace) -> Result<Self> {
        let n = a.len();
        let pinned = Self::pins(n, null);
        // Upper-triangular CSC pattern: column j holds rows i ≤ j.
        let mut cols: Vec<Vec<(usize, (usize, usize))>> = vec![Vec::new(); n];
        // (row, (kind, payload)): kind 3 = diag; d = link direction with payload = link owner.
        for j in 0..n {
            cols[j].push((j, (3, j)));
        }
        for d in 0..3 {
            for i in 0..n {
                if a.w[d][i] != 0.0 {
                    if let Some(j) = a.up(i, d) {
                        if j != i {
                            let (r, c) = if i < j { (i, j) } else { (j, i) };
                            cols[c].push((r, (d, i)));
                        }
                    }
                }
            }
        }
        let mut col_ptr = Vec::with_capacity(n + 1);
        let mut row_idx = Vec::new();
        let mut diag_slot = vec![0usize; n];
        let mut link_slot = [
            vec![usize::MAX; n],
            vec![usize::MAX; n],
            vec![usize::MAX; n],
        ];
        col_ptr.push(0);
        for (j, col) in cols.iter_mut().enumerate() {
            col.sort_by_key(|e| e.0);
            let mut last_row = usize::MAX;
            for &(r, (kind, owner)) in col.iter() {
                if r != last_row {
                    row_idx.push(r);
                    last_row = r;
                }
                let slot = row_idx.len() - 1;
                if kind == 3 {
                    diag_slot[j] = slot;
                } else {
                    link_slot[kind][owner] = slot;
                }
            }
            col_ptr.push(row_idx.len());
        }
        let values = vec![0.0; row_idx.len()];
        let mut s = Self::analysed(col_ptr, row_idx, values, diag_slot, link_slot, pinned)?;
        s.factor(a)?;
        Ok(s)
    }

    /// Analyses and factorises a general symmetric operator of `diag.len()` unknowns given
    /// by its diagonal and its links `(i, j, w)` (`i ≠ j`; entries `−w` at `(i, j)` and
    /// `(j, i)`, repeated pairs add up), with the unknowns marked in `pinned` fixed to zero
    /// (one per floating component makes a singular operator definite). The operator is
    /// not tied to a [`Stencil`]: [`DirectCholesky::factor`] is not available for it.
    pub fn from_links(
        diag: &[f64],
        links: &[(usize, usize, f64)],
        pinned: Vec<bool>,
    ) -> Result<Self> {
        let n = diag.len();
        if pinned.len() != n {
            return Err(FluidError::InvalidParameter {
                field: "solver.direct.pinned",
                value: format!("{} flags for {n} unknowns", pinned.len()),
                reason: "needs one flag per unknown",
            });
        }
        let mut cols: Vec<Vec<(usize, f64)>> = (0..n).map(|j| vec![(j, diag[j])]).collect();
        for &(i, j, wl) in links {
            if i >= n || j >= n || i == j || !wl.is_finite() {
                return Err(FluidError::InvalidParameter {
                    field: "solver.direct.links",
                    value: format!("({i}, {j}, {wl:e})"),
                    reason: "a link joins two different unknowns below the count with a finite weight",
                });
            }
            if pinned[i] || pinned[j] {
                continue;
            }
            let (r, c) = if i < j { (i, j) } else { (j, i) };
            cols[c].push((r, -wl));
        }
        let mut col_ptr = Vec::with_capacity(n + 1);
        let mut row_idx = Vec::new();
        let mut values = Vec::new();
        let mut diag_slot = vec![0usize; n];
        col_ptr.push(0);
        for (j, col) in cols.iter_mut().enumerate() {
            col.sort_by_key(|e| e.0);
            let mut last_row = usize::MAX;
            for &(r, v) in col.iter() {
                if r != last_row {
                    row_idx.push(r);
                    values.push(0.0);
                    last_row = r;
                }
                let slot = row_idx.len() - 1;
                if r == j {
                    diag_slot[j] = slot;
                    values[slot] = if pinned[j] { 1.0 } else { v };
                } else {
                    values[slot] += v;
                }
            }
            col_ptr.push(row_idx.len());
        }
        let no_links = [Vec::new(), Vec::new(), Vec::new()];
        let mut s = Self::analysed(col_ptr, row_idx, values, diag_slot, no_links, pinned)?;
        s.factor_values()?;
        Ok(s)
    }

    /// The solver for an upper-triangular CSC pattern (`pinned.len()` unknowns) with its
    /// symbolic analysis done and nothing factorised yet.
    fn analysed(
        col_ptr: Vec<usize>,
        row_idx: Vec<usize>,
        values: Vec<f64>,
        diag_slot: Vec<usize>,
        link_slot: [Vec<usize>; 3],
        pinned: Vec<bool>,
    ) -> Result<Self> {
        let n = pinned.len();
        let (symbolic, mem) = Self::analyse(n, &col_ptr, &row_idx)?;
        Ok(Self {
            n,
            values,
            col_ptr,
            row_idx,
            diag_slot,
            link_slot,
            l_values: vec![0.0; symbolic.len_val()],
            symbolic,
            mem,
            pinned,
            factored: false,
            factorisations: 0,
        })
    }

    /// Symbolic analysis of an upper-triangular CSC pattern and the reusable workspace.
    fn analyse(
        n: usize,
        col_ptr: &[usize],
        row_idx: &[usize],
    ) -> Result<(SymbolicCholesky<usize>, MemBuffer)> {
        let sym = SymbolicSparseColMatRef::new_checked(n, n, col_ptr, None, row_idx);
        let symbolic = factorize_symbolic_cholesky(
            sym,
            Side::Upper,
            SymmetricOrdering::Amd,
            Default::default(),
        )
        .map_err(|e| FluidError::InvalidParameter {
            field: "solver.direct",
            value: format!("{e:?}"),
            reason: "symbolic Cholesky analysis failed (out of memory?)",
        })?;
        let req = StackReq::any_of(&[
            symbolic.factorize_numeric_llt_scratch::<f64>(Par::Seq, Default::default()),
            symbolic.solve_in_place_scratch::<f64>(1, Par::Seq),
        ]);
        let mem = MemBuffer::try_new(req).map_err(|_| FluidError::InvalidParameter {
            field: "solver.direct",
            value: format!("{n} unknowns"),
            reason: "cannot allocate the factorisation workspace",
        })?;
        Ok((symbolic, mem))
    }

    fn pins(n: usize, null: &Nullspace) -> Vec<bool> {
        // Pinned unknowns: the first member of each floating component.
        let mut pinned = vec![false; n];
        if !null.is_empty() {
            let mut done = vec![false; null.n_comp];
            for (i, &c) in null.comp.iter().enumerate() {
                if c != u32::MAX && !done[c as usize] {
                    done[c as usize] = true;
                    pinned[i] = true;
                }
            }
        }
        pinned
    }

    /// Re-selects the pinned unknowns (one per floating component of `null`).
    pub fn set_pinned(&mut self, null: &Nullspace) {
        self.pinned = Self::pins(self.n, null);
    }

    /// Number of stored entries of the factor L.
    pub fn factor_nnz(&self) -> usize {
        self.l_values.len()
    }

    /// Bytes held (matrix, factor, workspace).
    pub fn memory_bytes(&self) -> usize {
        8 * (self.values.len() + self.l_values.len() + self.row_idx.len() + self.col_ptr.len())
            + 8 * (self.diag_slot.len() + 3 * self.link_slot[0].len())
            + self.mem.len()
    }

    /// Numeric refactorisation with the coefficients of `a` (same pattern).
    pub fn factor(&mut self, a: &Stencil) -> Result<()> {
        let n = self.n;
        if a.len() != n || self.link_slot[0].len() != n {
            return Err(FluidError::InvalidParameter {
                field: "solver.direct",
                value: format!("{} unknowns for a factor of {n}", a.len()),
                reason: "the factor was not analysed from a stencil of this size",
            });
        }
        self.values.iter_mut().for_each(|v| *v = 0.0);
        for i in 0..n {
            if self.pinned[i] {
                self.values[self.diag_slot[i]] = 1.0;
            } else {
                self.values[self.diag_slot[i]] = a.diag[i];
            }
        }
        for d in 0..3 {
            for i in 0..n {
                let wl = a.w[d][i];
                if wl == 0.0 {
                    continue;
                }
                let slot = self.link_slot[d][i];
                if slot == usize::MAX {
                    return Err(FluidError::InvalidParameter {
                        field: "solver.direct",
                        value: format!("link ({i}, {d})"),
                        reason: "operator gained a link outside the analysed pattern",
                    });
                }
                let j = a.up(i, d).unwrap_or(i);
                if self.pinned[i] || self.pinned[j] {
                    continue;
                }
                self.values[slot] -= wl;
            }
        }
        self.factor_values()
    }

    /// Numeric factorisation of the assembled `values`.
    fn factor_values(&mut self) -> Result<()> {
        let n = self.n;
        let sym = SymbolicSparseColMatRef::new_checked(n, n, &self.col_ptr, None, &self.row_idx);
        let mat = SparseColMatRef::new(sym, &self.values);
        let stack = MemStack::new(&mut self.mem);
        let res = self.symbolic.factorize_numeric_llt(
            &mut self.l_values,
            mat,
            Side::Upper,
            LltRegularization::default(),
            Par::Seq,
            stack,
            Default::default(),
        );
        self.factorisations += 1;
        match res {
            Ok(_) => {
                self.factored = true;
                Ok(())
            }
            Err(_) => {
                self.factored = false;
                Err(FluidError::LinearSolveNotConverged {
                    system: "direct",
                    solver: "faer sparse Cholesky: non-positive pivot (matrix not positive definite)",
                    iterations: 0,
                    residual: f64::INFINITY,
                    tolerance: 0.0,
                })
            }
        }
    }

    /// Solves `A x = b` in place (`x` holds `b` on entry); pinned unknowns are set to 0.
    pub fn solve_in_place(&mut self, x: &mut [f64]) {
        for (i, p) in self.pinned.iter().enumerate() {
            if *p {
                x[i] = 0.0;
            }
        }
        let llt = LltRef::<'_, usize, f64>::new(&self.symbolic, &self.l_values);
        let stack = MemStack::new(&mut self.mem);
        llt.solve_in_place_with_conj(
            Conj::No,
            MatMut::from_column_major_slice_mut(x, self.n, 1),
            Par::Seq,
            stack,
        );
    }

    /// True after a successful numeric factorisation.
    pub fn is_factored(&self) -> bool {
        self.factored
    }
}
