//! Linear solvers behind one trait (DESIGN §4): faer sparse Cholesky for small systems and a
//! matrix-free geometric multigrid (aggregation coarsening, red–black Gauss–Seidel smoothing,
//! faer Cholesky on the coarsest level) used either as a stand-alone V-cycle iteration or as
//! the preconditioner of conjugate gradients. Every solve reports iterations and residuals.
//!
//! Disconnected operators (sealed fluid pockets cut off by solids) are handled per connected
//! component: the small floating components ([`Multigrid`] "pockets") are solved exactly by
//! one sparse Cholesky factor and kept out of the multigrid hierarchy, the others go through
//! the V-cycle, and the constant of every floating component is removed from the right-hand
//! side, the residual and the preconditioned residual.

use crate::direct::DirectCholesky;
use crate::error::{FluidError, Result};
use crate::stencil::{Nullspace, Stencil, axpy, dot, norm, xpby};
use serde::{Deserialize, Serialize};

/// Which linear solver to use for a system.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub enum SolverKind {
    /// Direct for systems up to [`SolverOptions::direct_max_unknowns`], else multigrid-PCG.
    Auto,
    /// faer sparse Cholesky (symbolic once, numeric refactorisation on coefficient change).
    Direct,
    /// Stand-alone multigrid V-cycles.
    Multigrid,
    /// Conjugate gradients preconditioned by one multigrid V-cycle.
    MgPcg,
}

/// What the momentum solves' relative tolerance is relative to.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
pub enum VelocityTolerance {
    /// `‖b_c − A_c u_c‖₂ ≤ tol ‖b_c‖₂` for each component `c` on its own: a component that
    /// carries little of the flow (the cross-stream ones of a channel) is solved to a much
    /// smaller absolute error than the main one.
    PerComponent,
    /// `‖b_c − A_c u_c‖₂ ≤ tol ‖(b_u, b_v, b_w)‖₂`: every component to the same absolute
    /// residual, set by the whole momentum right-hand side (the flow's scale). The default;
    /// in the pore channel it saves a third of the momentum iterations.
    #[default]
    Momentum,
}

/// Linear-solver settings shared by the four systems (u, v, w, pressure).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct SolverOptions {
    /// Solver for the three momentum (Helmholtz) systems.
    pub velocity: SolverKind,
    /// Solver for the pressure (Poisson) system.
    pub pressure: SolverKind,
    /// `Auto` uses the direct solver up to this many unknowns per system (a quarter of it
    /// for 3D grids, where the factor fills in much more).
    pub direct_max_unknowns: usize,
    /// Relative residual tolerance `‖b − Ax‖₂ ≤ tol ‖b‖₂` of the momentum solves.
    pub velocity_tolerance: f64,
    /// What `velocity_tolerance` is relative to.
    #[serde(default)]
    pub velocity_tolerance_scale: VelocityTolerance,
    /// Tolerance of the momentum solves relative to the step's change (issue #13): a solve
    /// also stops once `‖b_c − A_c u_c‖₂ ≤ velocity_change_tolerance · ‖b − A uⁿ‖₂`, the
    /// residual of the old velocity over the three components (what the step changes, in
    /// the operator's norm), whichever of this and `velocity_tolerance` is reached first.
    /// The residual left by a step is then at most this fraction of the step's change (the
    /// error in the velocity can be larger, by up to the operator's condition number for
    /// smooth error); at a steady state the change vanishes and `velocity_tolerance` governs
    /// alone. 0 (the default) turns it off. Measured (issue #13): 1e-5 cuts the pore
    /// channel's momentum iterations by a third, and moves the validation figures by up to a
    /// few 1e-6 relative (the steady force balance of C4 from 1e-8 to 2.5e-7), so it is an
    /// option for runs that accept that, not the default.
    #[serde(default = "change_default")]
    pub velocity_change_tolerance: f64,
    /// Initial guess of the momentum solves: the velocity extrapolated from the last two
    /// steps plus the last step's projection correction `u*ⁿ − uⁿ` (the predicted velocity
    /// differs from the projected one by `τ∇δp`, which changes little from step to step);
    /// `false`: the extrapolated velocity alone. Halves the initial residual in the pore
    /// channel (issue #13).
    #[serde(default = "yes")]
    pub velocity_guess_projection: bool,
    /// Relative residual tolerance of the pressure solve.
    pub pressure_tolerance: f64,
    /// Iteration cap (V-cycles or CG iterations) before [`FluidError::LinearSolveNotConverged`].
    pub max_iterations: usize,
    /// Pre- and post-smoothing red–black Gauss–Seidel sweeps per level.
    pub smoothing_sweeps: usize,
    /// Coarsest multigrid level is solved directly once it has at most this many unknowns.
    pub coarse_max_unknowns: usize,
    /// When only immersed-body rows change (spheres moved), the MG-PCG preconditioner's
    /// coarse levels are rebuilt every this many changes and reused in between (CG iterates
    /// with the current operator, so the solution is unchanged to the tolerance); 0 rebuilds
    /// on every change.
    #[serde(default = "reuse_default")]
    pub hierarchy_reuse: usize,
}

fn reuse_default() -> usize {
    8
}

fn change_default() -> f64 {
    0.0
}

impl Default for SolverOptions {
    fn default() -> Self {
        Self {
            velocity: SolverKind::Auto,
            pressure: SolverKind::Auto,
            direct_max_unknowns: 40_000,
            velocity_tolerance: 1e-8,
            velocity_tolerance_scale: VelocityTolerance::Momentum,
            velocity_change_tolerance: change_default(),
            pressure_tolerance: 1e-8,
            velocity_guess_projection: true,
            max_iterations: 200,
            smoothing_sweeps: 2,
            coarse_max_unknowns: 4096,
            hierarchy_reuse: reuse_default(),
        }
    }
}

fn yes() -> bool {
    true
}

impl SolverOptions {
    /// Validates tolerances and counts.
    pub fn validate(&self) -> Result<()> {
        for (f, v) in [
            ("solver.velocity_tolerance", self.velocity_tolerance),
            ("solver.pressure_tolerance", self.pressure_tolerance),
        ] {
            if !(v.is_finite() && v > 0.0 && v < 1.0) {
                return Err(FluidError::InvalidParameter {
                    field: f,
                    value: format!("{v:e}"),
                    reason: "must be in (0, 1)",
                });
            }
        }
        let c = self.velocity_change_tolerance;
        if !(c.is_finite() && (0.0..1.0).contains(&c)) {
            return Err(FluidError::InvalidParameter {
                field: "solver.velocity_change_tolerance",
                value: format!("{c:e}"),
                reason: "must be in [0, 1) (0 turns it off)",
            });
        }
        for (f, v) in [
            ("solver.max_iterations", self.max_iterations),
            ("solver.smoothing_sweeps", self.smoothing_sweeps),
            ("solver.coarse_max_unknowns", self.coarse_max_unknowns),
        ] {
            if v == 0 {
                return Err(FluidError::InvalidParameter {
                    field: f,
                    value: "0".into(),
                    reason: "must be ≥ 1",
                });
            }
        }
        Ok(())
    }
}

/// Outcome of one linear solve.
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize)]
pub struct SolveStats {
    /// Iterations (V-cycles or CG iterations; 1 for a direct solve).
    pub iterations: usize,
    /// Relative residual of the initial guess.
    pub initial_residual: f64,
    /// Relative residual of the result.
    pub final_residual: f64,
}

/// A linear solver for one [`Stencil`] system.
pub trait LinearSolver: Send + Sync {
    /// Short name for reports.
    fn name(&self) -> &'static str;
    /// Re-reads the coefficients of `a` (same pattern, changed values) and its null space.
    fn update(&mut self, a: &Stencil, null: &Nullspace) -> Result<()>;
    /// Like [`LinearSolver::update`] for a change local to a few rows (immersed bodies that
    /// moved): a solver whose setup only preconditions may keep it for a while (it solves
    /// with the new `a` either way). Returns true if the setup was rebuilt.
    fn update_local(&mut self, a: &Stencil, null: &Nullspace) -> Result<bool> {
        self.update(a, null).map(|()| true)
    }
    /// True when [`LinearSolver::update_local`] may keep a setup built for an earlier operator
    /// (a reused preconditioner): the setup then depends on the history of the operator, and a
    /// checkpoint restart, which rebuilds it for the current one, agrees only to the tolerance.
    fn may_keep_older_setup(&self) -> bool {
        false
    }
    /// Solves `a x = b` to relative residual `tol`, starting from `x`.
    fn solve(
        &mut self,
        a: &Stencil,
        b: &[f64],
        x: &mut [f64],
        tol: f64,
        max_iter: usize,
        system: &'static str,
    ) -> Result<SolveStats>;
    /// Bytes of solver-owned memory.
    fn memory_bytes(&self) -> usize;
}

/// Creates the solver of `kind` for operator `a` with null space `null`.
pub fn make_solver(
    kind: SolverKind,
    a: &Stencil,
    null: &Nullspace,
    opt: &SolverOptions,
) -> Result<Box<dyn LinearSolver>> {
    let kind = match kind {
        SolverKind::Auto => {
            // Fill-in of a 3D factor grows much faster than of a 2D one.
            let three_d = a.dims.n.iter().all(|&m| m >= 4);
            let limit = if three_d {
                opt.direct_max_unknowns / 4
            } else {
                opt.direct_max_unknowns
            };
            if a.len() <= limit {
                SolverKind::Direct
            } else {
                SolverKind::MgPcg
            }
        }
        k => k,
    };
    Ok(match kind {
        SolverKind::Direct => Box::new(Direct::new(a, null)?),
        SolverKind::Multigrid => Box::new(Multigrid::new(a, null, opt, false)?),
        _ => Box::new(Multigrid::new(a, null, opt, true)?),
    })
}

fn rel_residual(
    a: &Stencil,
    b: &[f64],
    x: &[f64],
    r: &mut [f64],
    null: &Nullspace,
    bn: f64,
) -> f64 {
    a.residual(b, x, r);
    null.project(r);
    norm(r) / bn
}

/// Direct sparse Cholesky solver.
pub struct Direct {
    chol: DirectCholesky,
    null: Nullspace,
    r: Vec<f64>,
    b: Vec<f64>,
}

impl Direct {
    /// Analyses and factorises `a`.
    pub fn new(a: &Stencil, null: &Nullspace) -> Result<Self> {
        Ok(Self {
            chol: DirectCholesky::new(a, null)?,
            null: null.clone(),
            r: vec![0.0; a.len()],
            b: vec![0.0; a.len()],
        })
    }
}

impl LinearSolver for Direct {
    fn name(&self) -> &'static str {
        "faer sparse Cholesky"
    }
    fn update(&mut self, a: &Stencil, null: &Nullspace) -> Result<()> {
        self.null = null.clone();
        self.chol.set_pinned(null);
        self.chol.factor(a)
    }
    fn solve(
        &mut self,
        a: &Stencil,
        b: &[f64],
        x: &mut [f64],
        tol: f64,
        _max_iter: usize,
        system: &'static str,
    ) -> Result<SolveStats> {
        self.b.copy_from_slice(b);
        self.null.project(&mut self.b);
        let bn = norm(&self.b);
        if bn == 0.0 {
            x.iter_mut().for_each(|v| *v = 0.0);
            return Ok(SolveStats {
                iterations: 0,
                initial_residual: 0.0,
                final_residual: 0.0,
            });
        }
        let r0 = rel_residual(a, &self.b, x, &mut self.r, &self.null, bn);
        x.copy_from_slice(&self.b);
        self.chol.solve_in_place(x);
        let r1 = rel_residual(a, &self.b, x, &mut self.r, &self.null, bn);
        if !(r1 <= tol.max(1e-11)) {
            return Err(FluidError::LinearSolveNotConverged {
                system,
                solver: self.name(),
                iterations: 1,
                residual: r1,
                tolerance: tol,
            });
        }
        Ok(SolveStats {
            iterations: 1,
            initial_residual: r0,
            final_residual: r1,
        })
    }
    fn memory_bytes(&self) -> usize {
        self.chol.memory_bytes() + 16 * self.r.len()
    }
}

struct Level {
    a: Stencil,
    x: Vec<f64>,
    b: Vec<f64>,
}

/// Small floating components of the operator ("pockets": fluid sealed off by solids),
/// solved exactly by one sparse Cholesky factor of the operator restricted to them and kept
/// out of the multigrid hierarchy. Aggregation merges cells of different components into
/// one coarse cell, so the coarse levels cannot represent a pocket's own modes and only the
/// smoother reduces them; solved exactly, a pocket's modes cost no iterations.
struct Pockets {
    /// Fine unknown of each pocket unknown (compact order).
    cells: Vec<usize>,
    /// Factor of the operator restricted to the pockets; the first unknown of each floating
    /// pocket is pinned to zero (exact for a compatible right-hand side).
    chol: DirectCholesky,
    /// Compact right-hand side and solution.
    buf: Vec<f64>,
    /// True if some component is left to the multigrid hierarchy.
    has_main: bool,
}

impl Pockets {
    /// Selects the pockets among the floating components `null` of `a` (labelled once per
    /// operator by [`Nullspace::find`]): components of at most two unknowns always, then the
    /// others smallest first while their total stays within `budget` unknowns. `None` (no
    /// extra work) when no floating component is that small — in particular for a connected
    /// operator larger than `budget`, the normal case, which is unchanged.
    fn find(a: &Stencil, null: &Nullspace, budget: usize) -> Result<Option<Pockets>> {
        let mut order: Vec<usize> = (0..null.n_comp)
            .filter(|&c| null.count[c] <= budget.max(2))
            .collect();
        if order.is_empty() || null.comp.len() != a.len() {
            return Ok(None);
        }
        order.sort_by_key(|&c| (null.count[c], c));
        let mut chosen = vec![false; null.n_comp];
        let mut total = 0usize;
        for &c in &order {
            let m = null.count[c];
            if m <= 2 || total + m <= budget {
                chosen[c] = true;
                total += m;
            } else {
                break;
            }
        }
        let mut cells = Vec::with_capacity(total);
        let mut pinned = Vec::with_capacity(total);
        let mut first = vec![true; null.n_comp];
        let mut n_active = 0usize;
        for (i, &c) in null.comp.iter().enumerate() {
            n_active += usize::from(a.active[i]);
            if c != u32::MAX && chosen[c as usize] {
                cells.push(i);
                pinned.push(std::mem::replace(&mut first[c as usize], false));
            }
        }
        let has_main = n_active > cells.len();
        let mut local = vec![u32::MAX; a.len()];
        for (k, &i) in cells.iter().enumerate() {
            local[i] = k as u32;
        }
        let mut diag = Vec::with_capacity(total);
        let mut links = Vec::new();
        for (k, &i) in cells.iter().enumerate() {
            diag.push(a.diag[i]);
            for d in 0..3 {
                let wl = a.w[d][i];
                if wl == 0.0 {
                    continue;
                }
                if let Some(j) = a.up(i, d) {
                    // A link stays within its component, so `j` is a pocket unknown.
                    if j != i && local[j] != u32::MAX {
                        links.push((k, local[j] as usize, wl));
                    }
                }
            }
        }
        let chol = DirectCholesky::from_links(&diag, &links, pinned)?;
        Ok(Some(Pockets {
            cells,
            chol,
            buf: vec![0.0; total],
            has_main,
        }))
    }

    /// Operator `a` with the pocket unknowns made inactive (the one the hierarchy is built
    /// from).
    fn masked(&self, a: &Stencil) -> Stencil {
        let mut m = a.clone();
        for &i in &self.cells {
            m.active[i] = false;
        }
        m
    }

    /// Sets the pocket entries of `z` to the exact pocket solution for right-hand side `r`.
    fn solve(&mut self, r: &[f64], z: &mut [f64]) {
        for (v, &i) in self.buf.iter_mut().zip(&self.cells) {
            *v = r[i];
        }
        self.chol.solve_in_place(&mut self.buf);
        self.restore(z);
    }

    /// Writes the last pocket solution into the pocket entries of `z`.
    fn restore(&self, z: &mut [f64]) {
        for (v, &i) in self.buf.iter().zip(&self.cells) {
            z[i] = *v;
        }
    }

    /// Zeroes the pocket entries of `v`.
    fn zero(&self, v: &mut [f64]) {
        for &i in &self.cells {
            v[i] = 0.0;
        }
    }

    fn memory_bytes(&self) -> usize {
        16 * self.cells.len() + self.chol.memory_bytes()
    }
}

/// Geometric multigrid (V-cycle) and multigrid-preconditioned CG.
///
/// On a disconnected operator the small floating components are pockets solved exactly; the
/// preconditioner is then the block-diagonal combination of the V-cycle (on the remaining
/// components, with the hierarchy built without the pockets) and the exact pocket solve,
/// followed by the removal of every floating component's constant: symmetric and positive
/// definite on the range of the operator for any number of floating components.
pub struct Multigrid {
    levels: Vec<Level>,
    coarse: DirectCholesky,
    pockets: Option<Pockets>,
    pcg: bool,
    sweeps: usize,
    lap_scale: f64,
    coarse_max: usize,
    null: Nullspace,
    r: Vec<f64>,
    z: Vec<f64>,
    p: Vec<f64>,
    q: Vec<f64>,
    b: Vec<f64>,
    /// Residual with the pocket entries zeroed (allocated only when there are pockets).
    rm: Vec<f64>,
    /// [`SolverOptions::hierarchy_reuse`].
    reuse: usize,
    /// Local updates since the hierarchy was last built.
    stale: usize,
}

impl Multigrid {
    /// Builds the hierarchy of `a`.
    pub fn new(a: &Stencil, null: &Nullspace, opt: &SolverOptions, pcg: bool) -> Result<Self> {
        let n = a.len();
        let lap_scale = 0.5;
        let (pockets, levels) = Self::build(a, null, lap_scale, opt.coarse_max_unknowns)?;
        let coarse = match levels.last() {
            Some(l) => DirectCholesky::new(&l.a, &Nullspace::find(&l.a))?,
            None => DirectCholesky::new(a, null)?,
        };
        let rm = if pockets.is_some() {
            vec![0.0; n]
        } else {
            Vec::new()
        };
        Ok(Self {
            levels,
            coarse,
            pockets,
            pcg,
            sweeps: opt.smoothing_sweeps,
            lap_scale,
            coarse_max: opt.coarse_max_unknowns,
            null: null.clone(),
            r: vec![0.0; n],
            z: vec![0.0; n],
            p: vec![0.0; n],
            q: vec![0.0; n],
            b: vec![0.0; n],
            rm,
            reuse: opt.hierarchy_reuse,
            stale: 0,
        })
    }

    /// The pockets of `a` (floating components `null`; only if `a` is too large for one
    /// direct solve) and the coarse levels, built from `a` without its pockets.
    fn build(
        a: &Stencil,
        null: &Nullspace,
        lap_scale: f64,
        coarse_max: usize,
    ) -> Result<(Option<Pockets>, Vec<Level>)> {
        if a.len() <= coarse_max {
            return Ok((None, Vec::new()));
        }
        let pockets = Pockets::find(a, null, coarse_max)?;
        let levels = match &pockets {
            Some(p) => Self::build_levels(&p.masked(a), lap_scale, coarse_max),
            None => Self::build_levels(a, lap_scale, coarse_max),
        };
        Ok((pockets, levels))
    }

    fn build_levels(a: &Stencil, lap_scale: f64, coarse_max: usize) -> Vec<Level> {
        let mut levels = Vec::new();
        if a.len() <= coarse_max {
            return levels;
        }
        let mut cur = a.coarsen(lap_scale);
        loop {
            let n = cur.len();
            let can = cur.dims.n.iter().any(|&m| m > 1);
            let next = if n > coarse_max && can {
                Some(cur.coarsen(lap_scale))
            } else {
                None
            };
            levels.push(Level {
                a: cur,
                x: vec![0.0; n],
                b: vec![0.0; n],
            });
            match next {
                Some(c) => cur = c,
                None => break,
            }
        }
        levels
    }

    /// Number of levels including the finest.
    pub fn n_levels(&self) -> usize {
        self.levels.len() + 1
    }

    /// Number of unknowns in sealed pockets solved directly (0 for a connected operator).
    pub fn pocket_unknowns(&self) -> usize {
        self.pockets.as_ref().map_or(0, |p| p.cells.len())
    }

    fn cycle(levels: &mut [Level], coarse: &mut DirectCholesky, sweeps: usize) {
        let (lev, rest) = levels.split_first_mut().expect("non-empty");
        if rest.is_empty() {
            lev.x.copy_from_slice(&lev.b);
            coarse.solve_in_place(&mut lev.x);
            return;
        }
        lev.a.smooth_from_zero(&lev.b, &mut lev.x, sweeps);
        lev.a
            .residual_restrict(&lev.b, &lev.x, rest[0].a.dims, &mut rest[0].b);
        Self::cycle(rest, coarse, sweeps);
        lev.a.prolong_add(rest[0].a.dims, &rest[0].x, &mut lev.x);
        lev.a.smooth(&lev.b, &mut lev.x, sweeps, true);
    }

    /// One V-cycle on the finest level improving `x` for `a x = b` (`from_zero`: from
    /// `x = 0`, whatever `x` holds on entry).
    fn vcycle(&mut self, a: &Stencil, b: &[f64], x: &mut [f64], from_zero: bool) {
        if self.levels.is_empty() {
            x.copy_from_slice(b);
            self.coarse.solve_in_place(x);
            return;
        }
        if from_zero {
            a.smooth_from_zero(b, x, self.sweeps);
        } else {
            a.smooth(b, x, self.sweeps, false);
        }
        let cd = self.levels[0].a.dims;
        a.residual_restrict(b, x, cd, &mut self.levels[0].b);
        Self::cycle(&mut self.levels, &mut self.coarse, self.sweeps);
        a.prolong_add(cd, &self.levels[0].x, x);
        a.smooth(b, x, self.sweeps, true);
    }

    /// Preconditioned residual `z = M⁻¹ r` of CG: one V-cycle from zero on the multigrid
    /// components, the exact solve on the pockets, then the constant of each floating
    /// component removed. The constants do not change the iterates (`r` has zero mean per
    /// component and `A 1 = 0`); they are removed on the `first` call of a (re)start, and on
    /// every call if there are several floating components or pockets (one O(n) pass that
    /// keeps the per-component constants the V-cycle and the pinned solves add from
    /// accumulating in `p` and `x`); a connected operator keeps the cost it had.
    fn precondition(&mut self, a: &Stencil, r: &[f64], z: &mut [f64], first: bool) {
        match self.pockets.take() {
            None => self.vcycle(a, r, z, true),
            Some(mut pk) => {
                z.iter_mut().for_each(|v| *v = 0.0);
                if pk.has_main {
                    // The pockets are not linked to the other unknowns: with their residual
                    // zeroed the V-cycle acts on the other components only (its values on
                    // the pocket unknowns are overwritten below).
                    let mut rm = std::mem::take(&mut self.rm);
                    rm.copy_from_slice(r);
                    pk.zero(&mut rm);
                    self.vcycle(a, &rm, z, true);
                    self.rm = rm;
                }
                pk.solve(r, z);
                self.pockets = Some(pk);
            }
        }
        if first || self.null.n_comp > 1 || self.pockets.is_some() {
            self.null.project(z);
        }
    }
}

impl LinearSolver for Multigrid {
    fn name(&self) -> &'static str {
        if self.pcg {
            "multigrid-preconditioned CG"
        } else {
            "multigrid V-cycle"
        }
    }

    fn may_keep_older_setup(&self) -> bool {
        self.pcg
            && self.reuse > 0
            && !self.levels.is_empty()
            && self.pockets.is_none()
            && self.null.is_empty()
    }

    fn update_local(&mut self, a: &Stencil, null: &Nullspace) -> Result<bool> {
        // Reuse only a preconditioning hierarchy of a non-singular operator without pockets
        // (a change of the floating components needs the new ones).
        let simple = self.pcg
            && !self.levels.is_empty()
            && self.pockets.is_none()
            && null.is_empty()
            && self.null.is_empty();
        if simple && self.stale < self.reuse {
            self.stale += 1;
            return Ok(false);
        }
        self.update(a, null).map(|()| true)
    }

    fn update(&mut self, a: &Stencil, null: &Nullspace) -> Result<()> {
        self.stale = 0;
        self.null = null.clone();
        let (pockets, levels) = Self::build(a, null, self.lap_scale, self.coarse_max)?;
        self.levels = levels;
        if pockets.is_some() && self.rm.len() != a.len() {
            self.rm = vec![0.0; a.len()];
        }
        self.pockets = pockets;
        match self.levels.last() {
            Some(l) => {
                let null = Nullspace::find(&l.a);
                // Same pattern as before (links can only vanish): refactorise in place.
                self.coarse.set_pinned(&null);
                if self.coarse.factor(&l.a).is_err() {
                    self.coarse = DirectCholesky::new(&l.a, &null)?;
                }
            }
            None => {
                self.coarse.set_pinned(null);
                self.coarse.factor(a)?
            }
        }
        Ok(())
    }

    fn solve(
        &mut self,
        a: &Stencil,
        b: &[f64],
        x: &mut [f64],
        tol: f64,
        max_iter: usize,
        system: &'static str,
    ) -> Result<SolveStats> {
        let mut bb = std::mem::take(&mut self.b);
        bb.copy_from_slice(b);
        self.null.project(&mut bb);
        let bn = norm(&bb);
        if bn == 0.0 {
            x.iter_mut().for_each(|v| *v = 0.0);
            self.b = bb;
            return Ok(SolveStats::default());
        }
        let mut r = std::mem::take(&mut self.r);
        let r0 = rel_residual(a, &bb, x, &mut r, &self.null, bn);
        let mut res = r0;
        let mut it = 0;
        if res > tol {
            if self.pcg {
                let mut z = std::mem::take(&mut self.z);
                let mut p = std::mem::take(&mut self.p);
                let mut q = std::mem::take(&mut self.q);
                loop {
                    self.precondition(a, &r, &mut z, true);
                    p.copy_from_slice(&z);
                    let mut rz = dot(&r, &z);
                    let mut recursive_converged = false;
                    while it < max_iter {
                        it += 1;
                        a.apply(&p, &mut q);
                        let pq = dot(&p, &q);
                        if !(pq > 0.0) {
                            break;
                        }
                        let alpha = rz / pq;
                        axpy(alpha, &p, x);
                        axpy(-alpha, &q, &mut r);
                        self.null.project(&mut r);
                        res = norm(&r) / bn;
                        if res <= tol {
                            recursive_converged = true;
                            break;
                        }
                        self.precondition(a, &r, &mut z, false);
                        let rz_new = dot(&r, &z);
                        let beta = rz_new / rz;
                        rz = rz_new;
                        xpby(&z, beta, &mut p);
                    }
                    // True residual (guards against drift of the recursive one).
                    res = rel_residual(a, &bb, x, &mut r, &self.null, bn);
                    // If only the recursive residual reached the tolerance (drift near
                    // round-off), restart from the true one while iterations remain.
                    if res <= tol || !recursive_converged || it >= max_iter {
                        break;
                    }
                }
                self.z = z;
                self.p = p;
                self.q = q;
            } else {
                // The pockets are solved once; every cycle restores their exact values (the
                // coarse correction is prolonged onto every active cell).
                if let Some(pk) = self.pockets.as_mut() {
                    pk.solve(&bb, x);
                }
                while it < max_iter && res > tol {
                    it += 1;
                    if self.pockets.as_ref().is_none_or(|p| p.has_main) {
                        self.vcycle(a, &bb, x, false);
                    }
                    if let Some(pk) = &self.pockets {
                        pk.restore(x);
                    }
                    self.null.project(x);
                    res = rel_residual(a, &bb, x, &mut r, &self.null, bn);
                }
            }
        }
        self.r = r;
        self.b = bb;
        if !(res <= tol) {
            return Err(FluidError::LinearSolveNotConverged {
                system,
                solver: self.name(),
                iterations: it,
                residual: res,
                tolerance: tol,
            });
        }
        Ok(SolveStats {
            iterations: it,
            initial_residual: r0,
            final_residual: res,
        })
    }

    fn memory_bytes(&self) -> usize {
        let mut m = 8 * (self.r.len() * 6);
        for l in &self.levels {
            m += 8 * l.a.len() * (5 + 3) + l.a.len();
        }
        if let Some(p) = &self.pockets {
            m += p.memory_bytes() + 8 * self.rm.len();
        }
        m + self.coarse.memory_bytes()
    }
}
