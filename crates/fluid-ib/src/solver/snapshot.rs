//! Checkpoints: [`FluidSolver::snapshot`] writes the complete evolving state and
//! [`FluidSolver::restore`] installs it into a solver built from the same inputs (the same
//! builder calls), after which the solver continues **bitwise** like the saved one.
//!
//! # What is stored, what is rebuilt
//!
//! Stored: time, step count, the previous step's Δt and the BDF2 / extrapolation flags; the
//! velocity of the last two levels `uⁿ`, `uⁿ⁻¹`, the advection terms `Nⁿ`, `Nⁿ⁻¹`, the last
//! predicted velocity `u*` (the next momentum solves' initial guess) and the pressure; the
//! pending momentum source; the body acceleration and the prescribed face velocities; the
//! diagonals of the momentum operators with and without the immersed rows and their mass
//! coefficient (`Stencil::set_shift` updates a diagonal incrementally, so its bits depend on
//! the sequence of Δt, not only on the last one); the Jacobi scaling of the rotational
//! pressure correction (computed from the operators at the last change of the bodies); the
//! mass coefficient each solver setup was built for; the immersed spheres' kinematics and
//! loads of the last step ([`IbSnapshot`]).
//!
//! Rebuilt: the immersed-body rows and face kinds (a function of the sphere kinematics, the
//! body-free operators' links and the face kinds of the build), the pressure operator and its
//! null space (the body-free one with the faces inside bodies removed), and the linear
//! solvers' setups, refactorised from the restored operators. A direct (Cholesky) solver and
//! multigrid without hierarchy reuse refactorise on every operator change, so their setup is
//! a function of the current operator and the restart is bitwise. **An MG-PCG solver with
//! `SolverOptions::hierarchy_reuse > 0` keeps a preconditioner built for an earlier operator**;
//! the restored one is built for the current operator, so the restarted run agrees only to the
//! solver tolerance (use `hierarchy_reuse = 0`, or the direct solver, where bitwise restarts
//! matter). [`FluidSnapshot::bitwise`] says which case a snapshot is.

use glam::DVec3;
use serde::{Deserialize, Serialize};

use super::{FluidProperties, FluidSolver, Numerics};
use crate::bc::BoundaryConditions;
use crate::error::{FluidError, Result};
use crate::grid::Grid;
use crate::ib::IbSnapshot;
use crate::stencil::Nullspace;

/// The complete evolving state of a [`FluidSolver`] (module docs): restore it with
/// [`FluidSolver::restore`] into a solver built from the same inputs.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct FluidSnapshot {
    /// Grid of the saved solver (checked).
    pub grid: Grid,
    /// Boundary conditions (checked).
    pub bc: BoundaryConditions,
    /// Fluid properties (density and viscosity checked; the body acceleration is restored).
    pub fluid: FluidProperties,
    /// Numerical settings (checked).
    pub numerics: Numerics,
    /// False when a solver keeps a reused preconditioner (module docs): the restart then
    /// agrees to the solver tolerance only.
    pub bitwise: bool,
    /// Simulated time (s).
    pub time: f64,
    /// Steps taken.
    pub step: u64,
    /// Δt of the last step (s).
    pub dt_old: f64,
    /// `uⁿ⁻¹` is valid (BDF2 possible).
    pub has_old: bool,
    /// `Nⁿ⁻¹` is valid (advection extrapolation possible).
    pub has_nl_old: bool,
    /// `star_prev` belongs to the last step.
    pub has_star: bool,
    /// Face velocities `uⁿ` per component.
    pub u: [Vec<f64>; 3],
    /// Face velocities `uⁿ⁻¹`.
    pub u_old: [Vec<f64>; 3],
    /// Advection term `Nⁿ`.
    pub nl: [Vec<f64>; 3],
    /// Advection term `Nⁿ⁻¹`.
    pub nl_old: [Vec<f64>; 3],
    /// The last step's predicted velocity `u*` (initial guess of the next solves).
    pub star_prev: [Vec<f64>; 3],
    /// Cell pressures.
    pub p: Vec<f64>,
    /// Momentum source pending for the next step (N).
    pub pending_force: DVec3,
    /// Prescribed wall velocities per box face ([`FluidSolver::set_face_velocity`]).
    pub face_override: [Option<[Vec<f64>; 3]>; 6],
    /// Mass coefficient of the momentum operators.
    pub vel_shift: f64,
    /// Mass coefficient each momentum solver's setup was last built for.
    pub hier_shift: [f64; 3],
    /// Diagonals of the body-free momentum operators.
    pub base_diag: [Vec<f64>; 3],
    /// Diagonals of the momentum operators with the immersed rows.
    pub vel_diag: [Vec<f64>; 3],
    /// Jacobi scaling of the rotational correction in cut cells.
    pub rot_scale: Vec<(usize, f64)>,
    /// Immersed spheres.
    pub ib: IbSnapshot,
}

/// A [`FluidError::SnapshotMismatch`].
fn mismatch(field: impl Into<String>, solver: impl ToString, snap: impl ToString) -> FluidError {
    FluidError::SnapshotMismatch {
        field: field.into(),
        solver: solver.to_string(),
        snapshot: snap.to_string(),
    }
}

/// Checks that an array of the snapshot has the solver's length.
fn same_len(field: &str, solver: usize, snap: usize) -> Result<()> {
    if solver == snap {
        Ok(())
    } else {
        Err(mismatch(format!("{field}.len()"), solver, snap))
    }
}

impl FluidSolver {
    /// Whether every linear solver's setup is a function of its current operator (module
    /// docs): true unless a multigrid-preconditioned CG may reuse an older hierarchy
    /// ([`crate::LinearSolver::may_keep_older_setup`]).
    fn restart_is_bitwise(&self) -> bool {
        !(self.vsolve.iter().any(|s| s.may_keep_older_setup())
            || self.psolve.may_keep_older_setup())
    }

    /// Rebuilds every linear solver's setup from its current operator, as
    /// [`FluidSolver::restore`] does (a multigrid hierarchy kept from an older operator is
    /// replaced). Results then differ from a run without the refresh at solver tolerance only.
    pub fn refresh_solver_setups(&mut self) -> Result<()> {
        let no_null = Nullspace::default();
        for c in 0..3 {
            self.vsolve[c].update(&self.vel[c], &no_null)?;
        }
        self.psolve.update(&self.pst, &self.pnull)
    }

    /// [`FluidSolver::refresh_solver_setups`], then [`FluidSolver::snapshot`]: a run that goes
    /// on from here and a run restored from this snapshot have the same setups, so the restart
    /// is bitwise for every solver kind ([`FluidSnapshot::bitwise`] is true).
    pub fn snapshot_for_restart(&mut self) -> Result<FluidSnapshot> {
        self.refresh_solver_setups()?;
        let mut s = self.snapshot();
        s.bitwise = true;
        Ok(s)
    }

    /// The complete evolving state (module docs of `solver::snapshot`); take it between steps.
    pub fn snapshot(&self) -> FluidSnapshot {
        FluidSnapshot {
            grid: self.layout.grid,
            bc: self.bc,
            fluid: self.fluid,
            numerics: self.num,
            bitwise: self.restart_is_bitwise(),
            time: self.time,
            step: self.step,
            dt_old: self.dt_old,
            has_old: self.has_old,
            has_nl_old: self.has_nl_old,
            has_star: self.has_star,
            u: self.u.clone(),
            u_old: self.u_old.clone(),
            nl: self.nl.clone(),
            nl_old: self.nl_old.clone(),
            star_prev: self.star_prev.clone(),
            p: self.p.clone(),
            pending_force: self.pending_force,
            face_override: self.face_override.clone(),
            vel_shift: self.vel_shift,
            hier_shift: self.hier_shift,
            base_diag: [0, 1, 2].map(|c| self.base[c].diag.clone()),
            vel_diag: [0, 1, 2].map(|c| self.vel[c].diag.clone()),
            rot_scale: self.rot_scale.clone(),
            ib: self.ib.snapshot(),
        }
    }

    /// Installs `snap` into this solver, which must have been built from the same inputs
    /// (grid, boundary conditions, fluid, walls, static bodies, numerics); its own state is
    /// replaced entirely. A snapshot of another set-up gives [`FluidError::SnapshotMismatch`]
    /// naming what differs, with the solver unchanged. An error of a solver refactorisation
    /// (not expected: the operators were factorised before) leaves the solver unusable.
    pub fn restore(&mut self, snap: &FluidSnapshot) -> Result<()> {
        if self.layout.grid != snap.grid {
            return Err(mismatch(
                "grid",
                format!("{:?}", self.layout.grid),
                format!("{:?}", snap.grid),
            ));
        }
        if self.bc != snap.bc {
            return Err(mismatch(
                "boundary_conditions",
                format!("{:?}", self.bc),
                format!("{:?}", snap.bc),
            ));
        }
        let (a, b) = (&self.fluid, &snap.fluid);
        if a.density.to_bits() != b.density.to_bits()
            || a.kinematic_viscosity.to_bits() != b.kinematic_viscosity.to_bits()
        {
            return Err(mismatch("fluid", format!("{a:?}"), format!("{b:?}")));
        }
        if self.num != snap.numerics {
            return Err(mismatch(
                "numerics",
                format!("{:?}", self.num),
                format!("{:?}", snap.numerics),
            ));
        }
        for c in 0..3 {
            let n = self.u[c].len();
            for (name, len) in [
                ("u", snap.u[c].len()),
                ("u_old", snap.u_old[c].len()),
                ("nl", snap.nl[c].len()),
                ("nl_old", snap.nl_old[c].len()),
                ("star_prev", snap.star_prev[c].len()),
                ("base_diag", snap.base_diag[c].len()),
                ("vel_diag", snap.vel_diag[c].len()),
            ] {
                same_len(&format!("{name}[{c}]"), n, len)?;
            }
        }
        same_len("p", self.p.len(), snap.p.len())?;
        if let Some(&(i, _)) = snap.rot_scale.iter().find(|(i, _)| *i >= self.p.len()) {
            return Err(mismatch("rot_scale cell", self.p.len(), i));
        }
        for (f, o) in snap.face_override.iter().enumerate() {
            if let Some(o) = o {
                for c in 0..3 {
                    same_len(
                        &format!("face_override[{f}][{c}]"),
                        self.u[c].len(),
                        o[c].len(),
                    )?;
                }
            }
        }
        same_len(
            "ib.static_loads",
            self.ib.static_count(),
            snap.ib.static_loads.len(),
        )?;
        same_len("ib.loads", snap.ib.spheres.len(), snap.ib.loads.len())?;

        // Fields and counters.
        self.u.clone_from(&snap.u);
        self.u_old.clone_from(&snap.u_old);
        self.nl.clone_from(&snap.nl);
        self.nl_old.clone_from(&snap.nl_old);
        self.star_prev.clone_from(&snap.star_prev);
        self.p.clone_from(&snap.p);
        self.time = snap.time;
        self.step = snap.step;
        self.dt_old = snap.dt_old;
        self.has_old = snap.has_old;
        self.has_nl_old = snap.has_nl_old;
        self.has_star = snap.has_star;
        self.pending_force = snap.pending_force;
        self.face_override.clone_from(&snap.face_override);
        self.fluid.body_acceleration = snap.fluid.body_acceleration;

        // Operators: the body-free ones with their saved diagonals, then the immersed rows
        // rebuilt for the saved spheres, then the saved diagonals of the cut operators.
        self.ib
            .forget_rows(&self.base, &mut self.vel, &mut self.kind);
        for c in 0..3 {
            self.base[c].diag.clone_from(&snap.base_diag[c]);
            self.base[c].shift = snap.vel_shift;
            self.base[c].finalize();
            self.vel[c] = self.base[c].clone();
        }
        if snap.ib.applied {
            self.ib.apply(
                &self.layout,
                &self.base,
                &mut self.vel,
                &mut self.kind,
                &snap.ib.spheres,
                self.walls.as_deref(),
            );
        }
        for c in 0..3 {
            self.vel[c].diag.clone_from(&snap.vel_diag[c]);
            self.vel[c].finalize();
        }
        self.pnull =
            self.ib
                .apply_pressure(&self.layout, &self.pbase, &mut self.pst, &self.pnull_base);
        self.rot_scale.clone_from(&snap.rot_scale);
        self.ib.set_checkpoint_values(&snap.ib);
        self.vel_shift = snap.vel_shift;
        self.hier_shift = snap.hier_shift;

        // Solver setups for the restored operators.
        self.refresh_solver_setups()
    }
}
