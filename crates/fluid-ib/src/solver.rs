//! The fluid solver: incremental pressure-correction projection (rotational form, Guermond &
//! Shen 2004) for eqs 1–2 on the MAC grid, implicit viscosity (backward Euler or BDF2),
//! explicitly extrapolated second-order advection, static solid walls from the shared
//! geometry, and the immersed spheres of eqs 3–4 (see [`crate::ib`]).
//!
//! One step from `uⁿ, pⁿ` with step Δt (BDF2 coefficients `a0, a1, a2` for variable steps,
//! backward Euler on the first step):
//! 1. `(a0/Δt − ν∇²) u* = −(a1 uⁿ + a2 uⁿ⁻¹)/Δt − N* − ∇pⁿ/ρ + g`, with `N*` the advection
//!    term extrapolated from steps n and n−1 and the immersed-body constraints (eq 3) built
//!    into the operator;
//! 2. `∇²δp = (a0 ρ/Δt) ∇·u*`, `uⁿ⁺¹ = u* − (Δt/(a0ρ)) ∇δp` (discretely divergence-free);
//! 3. `pⁿ⁺¹ = pⁿ + δp − μ ∇·u*`.
//!
//! At a steady state δp and ∇·u* vanish, so the converged field solves the discrete steady
//! (Navier–)Stokes equations exactly; with ν Δt/h² ≫ 1 Stokes flow converges in a few steps.
//!
//! Files: `config` (settings and reports), `setup` (the builder and the assembly), this file
//! (the step: CFL, momentum, loads, projection, pressure update, outer iterations), `access`
//! (accessors and field set-up), `probes` (loads, flow rate, point probes, energy),
//! `snapshot` (checkpoint and bitwise restart).

use crate::advection::{Padded, advection};
use crate::bc::{BoundaryConditions, FaceBc};
use crate::error::{FluidError, Result, positive};
use crate::grid::{BoxFace, Grid, Layout, face_cells};
use crate::ib::{HydroLoad, IbState, SphereKinematics};
use crate::linsolve::{LinearSolver, SolveStats, VelocityTolerance, make_solver};
use crate::mask::{BC_FIXED, IB, SOLID, UNKNOWN, crossing_fraction};
pub use crate::mask::{SdfFn, SignedDistance};
use crate::stencil::{Nullspace, Stencil, for_each_plane, norm};
use glam::DVec3;
use rayon::prelude::*;
use std::time::Instant;

mod access;
mod config;
mod probes;
mod setup;
mod snapshot;

pub use setup::FluidBuilder;
pub use snapshot::FluidSnapshot;

use config::accumulate;
pub use config::{
    FluidProperties, Numerics, OuterCorrectors, PhaseSeconds, PressureUpdate, StepStats, TimeScheme,
};

/// Largest relative change of the momentum operators' mass coefficient `a0/Δt` since their
/// solvers' setup was built for which the setup may be reused (5 %: the mass term is
/// `1/(ν Δt/h²)` of the diagonal at the steps of the coupled runs).
const SHIFT_REUSE: f64 = 0.05;

/// Coefficients of one step: the BDF time derivative `(a0 uⁿ⁺¹ + a1 uⁿ + a2 uⁿ⁻¹)/Δt` and
/// the advection extrapolation `N* = e0 Nⁿ + e1 Nⁿ⁻¹`.
#[derive(Debug, Clone, Copy)]
struct StepCoefficients {
    a0: f64,
    a1: f64,
    a2: f64,
    e0: f64,
    e1: f64,
}

/// The incompressible Navier–Stokes solver with static walls and immersed spheres.
pub struct FluidSolver {
    pub(crate) layout: Layout,
    pub(crate) bc: BoundaryConditions,
    pub(crate) fluid: FluidProperties,
    pub(crate) num: Numerics,
    pub(crate) walls: Option<Box<dyn SignedDistance>>,
    pub(crate) kind: [Vec<u8>; 3],
    /// Velocity operators without immersed bodies.
    pub(crate) base: [Stencil; 3],
    /// Velocity operators with the immersed-body rows (equal to `base` when there are none).
    pub(crate) vel: [Stencil; 3],
    /// Links of free faces to fixed boundary faces: `(face, fixed face, coefficient)`.
    pub(crate) fixed_links: [Vec<(usize, usize, f64)>; 3],
    /// Dirichlet closures of free faces at box walls: `(face, box face, coefficient, value)`.
    pub(crate) wall_links: [Vec<(usize, BoxFace, f64, f64)>; 3],
    /// Per-face prescribed wall velocities (tangential components on the wall plane) for
    /// the advection ghosts, set by [`FluidSolver::set_face_velocity`].
    face_override: [Option<[Vec<f64>; 3]>; 6],
    pub(crate) pst: Stencil,
    pub(crate) pnull: Nullspace,
    pbase: Stencil,
    pnull_base: Nullspace,
    /// Jacobi scaling of the rotational correction in cells cut by immersed bodies.
    rot_scale: Vec<(usize, f64)>,
    vsolve: Vec<Box<dyn LinearSolver>>,
    psolve: Box<dyn LinearSolver>,
    pub(crate) u: [Vec<f64>; 3],
    pub(crate) u_old: [Vec<f64>; 3],
    pub(crate) ustar: [Vec<f64>; 3],
    nl: [Vec<f64>; 3],
    nl_old: [Vec<f64>; 3],
    /// The last step's predicted velocity u* before its projection (for the next guess).
    star_prev: [Vec<f64>; 3],
    /// True when `star_prev` belongs to the last step.
    has_star: bool,
    /// Scratch of the step-change residual (`SolverOptions::velocity_change_tolerance`):
    /// the old velocity with the new fixed values, and its residual.
    work: [Vec<f64>; 2],
    pub(crate) rhs: [Vec<f64>; 3],
    pub(crate) p: Vec<f64>,
    dp: Vec<f64>,
    prhs: Vec<f64>,
    div: Vec<f64>,
    pad: Padded,
    time: f64,
    step: u64,
    dt_old: f64,
    has_old: bool,
    has_nl_old: bool,
    vel_shift: f64,
    /// Mass coefficient each momentum solver's setup was last built for.
    hier_shift: [f64; 3],
    pub(crate) ib: IbState,
    stats: StepStats,
    phase: PhaseSeconds,
    /// Force for the next step ([`FluidSolver::add_momentum`]).
    pending_force: DVec3,
}

impl FluidSolver {
    /// A builder.
    pub fn builder() -> FluidBuilder {
        FluidBuilder::new()
    }

    // ---------------------------------------------------------------- time step

    /// Largest |u|+|v|+|w| over the cells (cell-averaged face velocities).
    fn max_speed_sum(&self) -> f64 {
        let cd = self.layout.cells();
        let [nx, ny, nz] = cd.n;
        let per = self.layout.periodic;
        let u = &self.u;
        let dims = [0, 1, 2].map(|c| self.layout.faces(c));
        let plane = |k: usize| -> f64 {
            let mut m: f64 = 0.0;
            for j in 0..ny {
                for i in 0..nx {
                    let mut s = 0.0;
                    for c in 0..3 {
                        let fd = dims[c];
                        let mut ijk = [i, j, k];
                        let a = fd.idx(ijk[0], ijk[1], ijk[2]);
                        ijk[c] += 1;
                        if per[c] && ijk[c] == fd.n[c] {
                            ijk[c] = 0;
                        }
                        let b = fd.idx(ijk[0], ijk[1], ijk[2]);
                        s += 0.5 * (u[c][a].abs() + u[c][b].abs());
                    }
                    m = m.max(s);
                }
            }
            m
        };
        if crate::stencil::use_par(cd.len()) {
            (0..nz).into_par_iter().map(plane).reduce(|| 0.0, f64::max)
        } else {
            (0..nz).map(plane).fold(0.0, f64::max)
        }
    }

    /// Stable step from the advective CFL condition (eq 10, `Δt Σ_c max|u_c|/h ≤ cfl_target`)
    /// capped by `dt_max`; `+∞` if neither limits (Stokes flow without a cap).
    pub fn stable_dt(&self) -> f64 {
        let mut dt = self.num.dt_max;
        if self.num.advection {
            let s = self.max_speed_sum().max(self.ib.max_body_speed());
            if s > 0.0 {
                dt = dt.min(self.num.cfl_target * self.layout.grid.spacing / s);
            }
        }
        dt
    }

    /// Adds a force `force` (N) to the fluid for the next [`FluidSolver::advance`] only, spread
    /// uniformly per unit volume over every free face: the discrete momentum added is exactly
    /// `force Δt` per component. A coupler whose particle loads differ from the ones this solver
    /// computed (coupling-scheduler's large-interval scheme) hands the difference back here, so
    /// fluid + spheres conserve momentum. Spread over the whole fluid, it does not feed back on
    /// the sphere it came from (a source in the shell beside the sphere did, and made the
    /// neutrally buoyant sphere of validation case D2 unstable).
    pub fn add_momentum(&mut self, force: DVec3) {
        if force.is_finite() {
            self.pending_force += force;
        }
    }

    /// Adds the pending uniform force to the component-`c` momentum right-hand side.
    fn apply_pending_force(&mut self, c: usize) {
        let f = self.pending_force[c];
        if f == 0.0 {
            return;
        }
        let kind = &self.kind[c];
        let vol = &self.base[c].vol;
        let vsum: f64 = (0..kind.len())
            .filter(|&i| kind[i] == UNKNOWN)
            .map(|i| vol[i])
            .sum();
        if vsum > 0.0 {
            let a = f / (self.fluid.density * vsum);
            for (i, r) in self.rhs[c].iter_mut().enumerate() {
                if kind[i] == UNKNOWN {
                    *r += vol[i] * a;
                }
            }
        }
    }

    /// Advances by `stable_dt()` (or `dt_max` if smaller), keeping the previous step while
    /// it is within 20 % of the stable one so that operators are not refactorised every step.
    pub fn advance_adaptive(&mut self, spheres: &[SphereKinematics]) -> Result<f64> {
        let st = self.stable_dt();
        if !st.is_finite() {
            return Err(FluidError::InvalidParameter {
                field: "numerics.dt_max",
                value: "inf".into(),
                reason: "adaptive stepping without advection needs a finite dt_max",
            });
        }
        let dt = if self.has_old && self.dt_old <= st && self.dt_old >= 0.8 * st {
            self.dt_old
        } else {
            st
        };
        self.advance(dt, spheres)?;
        Ok(dt)
    }

    /// Advances the flow by `dt` with the given sphere kinematics (eq 3); afterwards
    /// [`FluidSolver::loads`] holds each sphere's hydrodynamic force and torque (eq 4). On
    /// error the state is unchanged.
    pub fn advance(&mut self, dt: f64, spheres: &[SphereKinematics]) -> Result<()> {
        positive("advance.dt", dt)?;
        let t_start = Instant::now();
        let cfl = self.check_cfl(dt, spheres)?;
        self.ib
            .validate_spheres(&self.layout, self.walls.as_deref(), spheres)?;
        let k = self.step_coefficients(dt);
        let shift = k.a0 / dt;
        let t_ib = Instant::now();
        let (updates, t_ops) = self.prepare_operators(shift, spheres)?;
        let mut ph = self.phase;
        ph.ib += t_ib.elapsed().as_secs_f64();
        ph.operators += t_ops;

        let t_adv = Instant::now();
        self.advection_term();
        ph.advection += t_adv.elapsed().as_secs_f64();

        let (vstats, pstats) = self.outer_iterations(dt, k, &mut ph)?;

        self.commit(dt, spheres);
        let maxdiv = self.max_divergence();
        self.stats = StepStats {
            dt,
            cfl,
            velocity: vstats,
            pressure: pstats,
            max_divergence: maxdiv,
            operator_updates: updates,
        };
        ph.steps += 1;
        ph.total += t_start.elapsed().as_secs_f64();
        self.phase = ph;
        Ok(())
    }

    /// The advective CFL number of a step `dt` (eq 10, sum form; 0 without advection), or
    /// [`FluidError::CflViolated`] above `Numerics::cfl_max`.
    fn check_cfl(&self, dt: f64, spheres: &[SphereKinematics]) -> Result<f64> {
        let h = self.layout.grid.spacing;
        let mut cfl = 0.0;
        if self.num.advection {
            let s = self
                .max_speed_sum()
                .max(spheres.iter().map(|s| s.max_speed()).fold(0.0, f64::max));
            cfl = dt * s / h;
            if cfl > self.num.cfl_max {
                let st = self.num.cfl_target * h / s;
                return Err(FluidError::CflViolated {
                    dt,
                    cfl,
                    limit: self.num.cfl_max,
                    stable_dt: st,
                });
            }
        }
        Ok(cfl)
    }

    /// The BDF2 coefficients of a step `dt` after one of `dt_old` (backward Euler on the first
    /// step or with [`TimeScheme::BackwardEuler`]) and the weights of the advection
    /// extrapolation.
    fn step_coefficients(&self, dt: f64) -> StepCoefficients {
        let bdf2 = self.has_old && self.num.time_scheme == TimeScheme::Bdf2;
        let (a0, a1, a2) = if bdf2 {
            let w = dt / self.dt_old;
            ((1.0 + 2.0 * w) / (1.0 + w), -(1.0 + w), w * w / (1.0 + w))
        } else {
            (1.0, -1.0, 0.0)
        };
        let (e0, e1) =
            if self.has_nl_old && self.has_old && self.num.time_scheme == TimeScheme::Bdf2 {
                let w = dt / self.dt_old;
                (1.0 + w, -w)
            } else {
                (1.0, 0.0)
            };
        StepCoefficients { a0, a1, a2, e0, e1 }
    }

    /// The advection term `Nⁿ` of the current velocity (the step uses
    /// `N* = e0 Nⁿ + e1 Nⁿ⁻¹`); nothing without advection.
    fn advection_term(&mut self) {
        if self.num.advection {
            self.pad
                .fill(&self.layout, &self.bc, &self.u, &self.face_override);
            advection(&self.layout, &self.pad, &mut self.nl);
        }
    }

    /// The outer pressure-correction iterations of one step ([`Numerics::outer`]): momentum
    /// predictor, loads, projection and pressure update, until the loads (or, without
    /// bodies, the pressure) settle. Returns the solve reports summed over the iterations.
    fn outer_iterations(
        &mut self,
        dt: f64,
        k: StepCoefficients,
        ph: &mut PhaseSeconds,
    ) -> Result<([SolveStats; 3], SolveStats)> {
        let mut vstats = [SolveStats::default(); 3];
        let mut pstats = SolveStats::default();
        let outer = self.num.outer;
        let mut last_loads: Vec<DVec3> = Vec::new();
        for iteration in 0..outer.max_iterations {
            let t_visc = Instant::now();
            self.momentum_predictor(iteration, dt, k, &mut vstats)?;
            ph.viscous += t_visc.elapsed().as_secs_f64();

            let t_loads = Instant::now();
            self.body_loads(dt, k);
            ph.ib += t_loads.elapsed().as_secs_f64();

            if self.num.solvers.velocity_guess_projection {
                for c in 0..3 {
                    self.star_prev[c].copy_from_slice(&self.ustar[c]);
                }
            }

            let t_p = Instant::now();
            let (st, dmax, pmax) = self.projection(dt, k.a0)?;
            pstats = accumulate(pstats, st);
            ph.pressure += t_p.elapsed().as_secs_f64();
            if outer.max_iterations == 1 {
                break;
            }
            if self.outer_settled(iteration, dmax, pmax, &mut last_loads) {
                break;
            }
        }
        Ok((vstats, pstats))
    }

    /// The momentum predictor: right-hand sides, initial guesses and the u, v, w solves
    /// for `u*` (reports added to `vstats`).
    fn momentum_predictor(
        &mut self,
        iteration: u32,
        dt: f64,
        k: StepCoefficients,
        vstats: &mut [SolveStats; 3],
    ) -> Result<()> {
        let g = self.fluid.body_acceleration;
        for c in 0..3 {
            self.momentum_rhs(c, dt, k.a1, k.a2, k.e0, k.e1, g[c]);
            self.apply_pending_force(c);
            self.ib.set_rhs(c, &mut self.rhs[c], self.vel[c].fixed_diag);
            self.momentum_guess(c, iteration, dt);
        }
        let tols = self.velocity_tolerances();
        for c in 0..3 {
            let name = ["u", "v", "w"][c];
            let st = self.vsolve[c].solve(
                &self.vel[c],
                &self.rhs[c],
                &mut self.ustar[c],
                tols[c],
                self.num.solvers.max_iterations,
                name,
            )?;
            vstats[c] = accumulate(vstats[c], st);
        }
        if self.ustar.iter().any(|v| v.iter().any(|x| !x.is_finite())) {
            return Err(FluidError::NonFinite {
                field: "velocity",
                step: self.step + 1,
            });
        }
        Ok(())
    }

    /// Initial guess of the component-`c` solve: extrapolation of the last two steps (plus
    /// the last projection correction, `SolverOptions::velocity_guess_projection`); later
    /// outer iterations start from the last projected velocity.
    fn momentum_guess(&mut self, c: usize, iteration: u32, dt: f64) {
        let fd = self.layout.faces(c);
        let xs = &mut self.ustar[c];
        let corr = self.has_star && self.has_old && self.num.solvers.velocity_guess_projection;
        for idx in 0..fd.len() {
            if iteration > 0 && self.kind[c][idx] == UNKNOWN {
                continue;
            }
            xs[idx] = match self.kind[c][idx] {
                UNKNOWN => {
                    if self.has_old {
                        let e = self.u[c][idx]
                            + (dt / self.dt_old) * (self.u[c][idx] - self.u_old[c][idx]);
                        if corr {
                            e + (self.star_prev[c][idx] - self.u[c][idx])
                        } else {
                            e
                        }
                    } else {
                        self.u[c][idx]
                    }
                }
                IB => self.rhs[c][idx] / self.vel[c].fixed_diag,
                _ => self.u[c][idx],
            };
        }
    }

    /// Loads on the immersed bodies from the discrete momentum balance of `u*` (eq 4).
    fn body_loads(&mut self, dt: f64, k: StepCoefficients) {
        let inv_dt = 1.0 / dt;
        self.ib.compute_loads(
            &self.layout,
            &self.base,
            &self.ustar,
            &self.u,
            &self.u_old,
            (k.a0 * inv_dt, k.a1 * inv_dt, k.a2 * inv_dt),
            self.fluid.density,
        );
    }

    /// The projection of `u*` (pressure-increment solve and velocity correction) and the
    /// pressure update; returns the solve report and the largest pressure change and
    /// pressure.
    fn projection(&mut self, dt: f64, a0: f64) -> Result<(SolveStats, f64, f64)> {
        let tau = dt / (a0 * self.fluid.density);
        let st = self.solve_pressure_increment(tau)?;
        if self.dp.iter().any(|x| !x.is_finite()) {
            return Err(FluidError::NonFinite {
                field: "pressure",
                step: self.step + 1,
            });
        }
        self.correct_star(tau);
        let (dmax, pmax) = self.update_pressure();
        Ok((st, dmax, pmax))
    }

    /// `pⁿ⁺¹ = pⁿ + δp − χ ∇·u*` on the active cells (`χ = μ/h³` in the rotational form,
    /// Jacobi-scaled in cells cut by bodies; 0 in the standard form); returns the largest
    /// |change| and |pressure|.
    fn update_pressure(&mut self) -> (f64, f64) {
        let h = self.layout.grid.spacing;
        let rho = self.fluid.density;
        let nu = self.fluid.kinematic_viscosity;
        let chi = if self.num.pressure_update == PressureUpdate::Rotational {
            rho * nu / (h * h * h)
        } else {
            0.0
        };
        if chi != 0.0 {
            for &(i, sc) in &self.rot_scale {
                self.div[i] /= sc;
            }
        }
        let (mut dmax, mut pmax) = (0.0f64, 0.0f64);
        for i in 0..self.p.len() {
            if self.pst.active[i] {
                let d = self.dp[i] - chi * self.div[i];
                self.p[i] += d;
                dmax = dmax.max(d.abs());
                pmax = pmax.max(self.p[i].abs());
            }
        }
        self.pnull.project(&mut self.p);
        (dmax, pmax)
    }

    /// True when the outer iterations have converged: the body forces changed by at most
    /// `load_tolerance` of the largest since the last iteration (kept in `last_loads`) or,
    /// without bodies, the pressure change is within `load_tolerance` of the pressure.
    fn outer_settled(
        &self,
        iteration: u32,
        dmax: f64,
        pmax: f64,
        last_loads: &mut Vec<DVec3>,
    ) -> bool {
        let outer = self.num.outer;
        let loads: Vec<DVec3> = self.ib.body_forces().collect();
        let settled = if loads.is_empty() {
            dmax <= outer.load_tolerance * pmax
        } else {
            let scale = loads.iter().map(|f| f.length()).fold(0.0, f64::max);
            iteration > 0
                && loads
                    .iter()
                    .zip(&*last_loads)
                    .all(|(a, b)| (*a - *b).length() <= outer.load_tolerance * scale)
        };
        *last_loads = loads;
        settled
    }

    /// Commits the step: `u*` becomes `uⁿ⁺¹` (the old fields shift back), time and step
    /// advance, the pending force is spent and the bodies take the new kinematics.
    fn commit(&mut self, dt: f64, spheres: &[SphereKinematics]) {
        for c in 0..3 {
            std::mem::swap(&mut self.u_old[c], &mut self.u[c]);
            std::mem::swap(&mut self.u[c], &mut self.ustar[c]);
            if self.num.advection {
                std::mem::swap(&mut self.nl_old[c], &mut self.nl[c]);
            }
        }
        self.has_nl_old = self.num.advection;
        self.has_old = true;
        self.has_star = true;
        self.dt_old = dt;
        self.time += dt;
        self.step += 1;
        self.pending_force = DVec3::ZERO;
        self.ib.commit(spheres);
    }

    /// Relative tolerances of the u, v, w solves (against each component's own right-hand
    /// side) that realise [`SolverOptions::velocity_tolerance_scale`] and
    /// [`SolverOptions::velocity_change_tolerance`] (the looser of the two).
    fn velocity_tolerances(&mut self) -> [f64; 3] {
        let tol = self.num.solvers.velocity_tolerance;
        let n = [0, 1, 2].map(|c| norm(&self.rhs[c]));
        let mut abs = match self.num.solvers.velocity_tolerance_scale {
            VelocityTolerance::PerComponent => n.map(|nc| tol * nc),
            VelocityTolerance::Momentum => {
                let all = (n[0] * n[0] + n[1] * n[1] + n[2] * n[2]).sqrt();
                [tol * all; 3]
            }
        };
        let change_tol = self.num.solvers.velocity_change_tolerance;
        if change_tol > 0.0 {
            let change = self.step_change_norm();
            for a in &mut abs {
                *a = a.max(change_tol * change);
            }
        }
        [0, 1, 2].map(|c| if n[c] > 0.0 { abs[c] / n[c] } else { tol })
    }

    /// `‖b − A uⁿ‖₂` over the three momentum components: the residual of the old velocity
    /// with the step's fixed values (walls, immersed bodies) taken from the initial guess,
    /// i.e. the step's change of the free velocities in the operator's norm.
    fn step_change_norm(&mut self) -> f64 {
        let [wx, wr] = &mut self.work;
        let mut sum = 0.0;
        for c in 0..3 {
            let n = self.u[c].len();
            wx.resize(n, 0.0);
            wr.resize(n, 0.0);
            for idx in 0..n {
                wx[idx] = if self.kind[c][idx] == UNKNOWN {
                    self.u[c][idx]
                } else {
                    self.ustar[c][idx]
                };
            }
            self.vel[c].residual(&self.rhs[c], wx, wr);
            let r = norm(wr);
            sum += r * r;
        }
        sum.sqrt()
    }

    /// Sets the mass coefficient of the momentum operators, rebuilds the immersed-body rows
    /// and the pressure operator when the geometry changed, and refactorises / rebuilds the
    /// solvers that need it. Returns the number of operator updates and the seconds spent in
    /// the solver updates.
    fn prepare_operators(
        &mut self,
        shift: f64,
        spheres: &[SphereKinematics],
    ) -> Result<(usize, f64)> {
        let mut updates = 0;
        let mut t_ops = 0.0;
        let mut dirty = [false; 3];
        if shift != self.vel_shift {
            for c in 0..3 {
                self.base[c].set_shift(shift);
                self.vel[c].set_shift(shift);
                dirty[c] = true;
            }
            self.vel_shift = shift;
        }
        let ib_changed = self.ib.apply(
            &self.layout,
            &self.base,
            &mut self.vel,
            &mut self.kind,
            spheres,
            self.walls.as_deref(),
        );
        let no_null = Nullspace::default();
        for c in 0..3 {
            if dirty[c] || ib_changed[c] {
                let t = Instant::now();
                // A small change of the mass coefficient (adaptive Δt drifting with the
                // flow) is, like moved bodies, a small change of the operator: the solver
                // may keep its preconditioner ([`SolverOptions::hierarchy_reuse`]).
                let near = (shift / self.hier_shift[c] - 1.0).abs() <= SHIFT_REUSE;
                let rebuilt = if near {
                    self.vsolve[c].update_local(&self.vel[c], &no_null)?
                } else {
                    self.vsolve[c].update(&self.vel[c], &no_null)?;
                    true
                };
                if rebuilt {
                    self.hier_shift[c] = shift;
                }
                t_ops += t.elapsed().as_secs_f64();
                updates += usize::from(rebuilt);
            }
        }
        if ib_changed.iter().any(|&b| b) {
            let was_active = self.pst.active.clone();
            self.pnull =
                self.ib
                    .apply_pressure(&self.layout, &self.pbase, &mut self.pst, &self.pnull_base);
            let t = Instant::now();
            let rebuilt = self.psolve.update_local(&self.pst, &self.pnull)?;
            t_ops += t.elapsed().as_secs_f64();
            updates += usize::from(rebuilt);
            self.fill_new_pressure_cells(&was_active);
            self.rot_scale =
                self.ib
                    .schur_scaling(&self.layout, &self.base, &self.vel, &self.pbase, &self.kind);
        }
        Ok((updates, t_ops))
    }

    /// `out[i] = q(high cell) − q(low cell)` along the face row `(j, k)` of component `c`
    /// (x-fastest), with `lo_bc`/`hi_bc` outside the domain on non-periodic axes.
    #[allow(clippy::too_many_arguments)]
    #[inline]
    fn face_diff_row(
        layout: &Layout,
        c: usize,
        j: usize,
        k: usize,
        q: &[f64],
        lo_bc: f64,
        hi_bc: f64,
        out: &mut [f64],
    ) {
        let [nx, ny, nz] = layout.grid.cells;
        let per = layout.periodic[c];
        let nf = out.len();
        match c {
            0 => {
                let r = &q[nx * (j + ny * k)..nx * (j + ny * k) + nx];
                for i in 1..nx {
                    out[i] = r[i] - r[i - 1];
                }
                if per {
                    out[0] = r[0] - r[nx - 1];
                } else {
                    out[0] = r[0] - lo_bc;
                    out[nx] = hi_bc - r[nx - 1];
                }
            }
            _ => {
                let (jj, n) = if c == 1 { (j, ny) } else { (k, nz) };
                let row = |t: usize| {
                    if c == 1 {
                        nx * (t + ny * k)
                    } else {
                        nx * (j + ny * t)
                    }
                };
                let lo = if jj > 0 {
                    Some(row(jj - 1))
                } else if per {
                    Some(row(n - 1))
                } else {
                    None
                };
                let hi = if jj < n { Some(row(jj)) } else { None };
                match (lo, hi) {
                    (Some(a), Some(b)) => {
                        for i in 0..nf {
                            out[i] = q[b + i] - q[a + i];
                        }
                    }
                    (None, Some(b)) => {
                        for i in 0..nf {
                            out[i] = q[b + i] - lo_bc;
                        }
                    }
                    (Some(a), None) => {
                        for i in 0..nf {
                            out[i] = hi_bc - q[a + i];
                        }
                    }
                    (None, None) => out.iter_mut().for_each(|v| *v = 0.0),
                }
            }
        }
    }

    /// Boundary pressures of the two box faces normal to axis `c` (0 for closed faces).
    fn bc_pressures(&self, c: usize) -> (f64, f64) {
        let pb = |face: BoxFace| match self.bc.get(face) {
            FaceBc::Pressure { pressure } => pressure,
            _ => 0.0,
        };
        (pb(BoxFace::of(c, false)), pb(BoxFace::of(c, true)))
    }

    #[allow(clippy::too_many_arguments)]
    fn momentum_rhs(&mut self, c: usize, dt: f64, a1: f64, a2: f64, e0: f64, e1: f64, g: f64) {
        let layout = self.layout;
        let fd = layout.faces(c);
        let h = layout.grid.spacing;
        let ar = h * h / self.fluid.density;
        let adv = self.num.advection;
        let kind = &self.kind[c];
        let vol = &self.base[c].vol;
        let fixd = self.base[c].fixed_diag;
        let u = &self.u[c];
        let uo = &self.u_old[c];
        let nl = &self.nl[c];
        let nlo = &self.nl_old[c];
        let p = &self.p;
        let (plo, phi) = self.bc_pressures(c);
        let inv_dt = 1.0 / dt;
        let [nx, ny, _] = fd.n;
        let e1 = if self.has_nl_old { e1 } else { 0.0 };
        let (c1, c2) = (-a1 * inv_dt, -a2 * inv_dt);
        let plane = |k: usize, out: &mut [f64]| {
            let mut diff = vec![0.0; nx];
            for j in 0..ny {
                let o = &mut out[j * nx..(j + 1) * nx];
                let r0 = fd.idx(0, j, k);
                Self::face_diff_row(&layout, c, j, k, p, plo, phi, &mut diff);
                let (ur, uor, vr, kr) = (
                    &u[r0..r0 + nx],
                    &uo[r0..r0 + nx],
                    &vol[r0..r0 + nx],
                    &kind[r0..r0 + nx],
                );
                if adv {
                    let (nr, nor) = (&nl[r0..r0 + nx], &nlo[r0..r0 + nx]);
                    for i in 0..nx {
                        o[i] = vr[i] * (c1 * ur[i] + c2 * uor[i] + g - e0 * nr[i] - e1 * nor[i])
                            - ar * diff[i];
                    }
                } else {
                    for i in 0..nx {
                        o[i] = vr[i] * (c1 * ur[i] + c2 * uor[i] + g) - ar * diff[i];
                    }
                }
                for i in 0..nx {
                    if kr[i] == BC_FIXED || kr[i] == SOLID {
                        o[i] = fixd * ur[i];
                    }
                }
            }
        };
        let rhs = &mut self.rhs[c];
        for_each_plane(rhs, nx * ny, crate::stencil::use_par(fd.len()), plane);
        for &(idx, g, k) in &self.fixed_links[c] {
            rhs[idx] += k * self.u[c][g];
        }
        for &(idx, _, k, v) in &self.wall_links[c] {
            rhs[idx] += k * v;
        }
    }

    /// Gives cells that just became part of the fluid (uncovered by a moving body) the mean
    /// pressure of their fluid neighbours, so the next pressure gradient has no spike.
    fn fill_new_pressure_cells(&mut self, was_active: &[bool]) {
        let n = self.p.len();
        for i in 0..n {
            if self.pst.active[i] && !was_active[i] {
                let mut s = 0.0;
                let mut k = 0.0;
                for d in 0..3 {
                    for j in [self.pst.up(i, d), self.pst.down(i, d)]
                        .into_iter()
                        .flatten()
                    {
                        if was_active[j] {
                            s += self.p[j];
                            k += 1.0;
                        }
                    }
                }
                self.p[i] = if k > 0.0 { s / k } else { 0.0 };
            } else if !self.pst.active[i] {
                self.p[i] = 0.0;
            }
        }
    }

    /// The projection's pressure solve: `∇²δp = ∇·u*/τ` on the active cells (`div` of `u*`
    /// computed here), `δp` from zero. Returns the solve report.
    fn solve_pressure_increment(&mut self, tau: f64) -> Result<SolveStats> {
        self.divergence_of_star();
        for i in 0..self.prhs.len() {
            self.prhs[i] = if self.pst.active[i] {
                -self.div[i] / tau
            } else {
                0.0
            };
        }
        self.dp.iter_mut().for_each(|v| *v = 0.0);
        self.psolve.solve(
            &self.pst,
            &self.prhs,
            &mut self.dp,
            self.num.solvers.pressure_tolerance,
            self.num.solvers.max_iterations,
            "pressure",
        )
    }

    /// `div[cell] = Σ_faces A u·n` of `ustar` (m³/s).
    fn divergence_of_star(&mut self) {
        Self::divergence(&self.layout, &self.ustar, &mut self.div);
    }

    fn divergence(layout: &Layout, u: &[Vec<f64>; 3], div: &mut [f64]) {
        let cd = layout.cells();
        let h = layout.grid.spacing;
        let a = h * h;
        let [nx, ny, nz] = cd.n;
        let dims = [0, 1, 2].map(|c| layout.faces(c));
        let per = layout.periodic;
        let plane = |k: usize, out: &mut [f64]| {
            for j in 0..ny {
                let o = &mut out[j * nx..(j + 1) * nx];
                // x faces within the row.
                let fx = dims[0];
                let r = fx.idx(0, j, k);
                let ux = &u[0][r..r + fx.n[0]];
                for i in 0..nx {
                    let hi = if i + 1 == fx.n[0] { ux[0] } else { ux[i + 1] };
                    o[i] = hi - ux[i];
                }
                // y faces: rows j and j+1 of v.
                let fy = dims[1];
                let jp = if per[1] && j + 1 == ny { 0 } else { j + 1 };
                let (r0, r1) = (fy.idx(0, j, k), fy.idx(0, jp, k));
                for i in 0..nx {
                    o[i] += u[1][r1 + i] - u[1][r0 + i];
                }
                // z faces: planes k and k+1 of w.
                let fz = dims[2];
                let kp = if per[2] && k + 1 == nz { 0 } else { k + 1 };
                let (r0, r1) = (fz.idx(0, j, k), fz.idx(0, j, kp));
                for i in 0..nx {
                    o[i] = a * (o[i] + u[2][r1 + i] - u[2][r0 + i]);
                }
            }
        };
        for_each_plane(div, nx * ny, crate::stencil::use_par(cd.len()), plane);
    }

    /// `ustar -= τ (A/V) ∇δp` on projection unknowns.
    fn correct_star(&mut self, tau: f64) {
        let layout = self.layout;
        let h = layout.grid.spacing;
        let a = h * h;
        for c in 0..3 {
            let fd = layout.faces(c);
            let kind = &self.kind[c];
            let vol = &self.base[c].vol;
            let dp = &self.dp;
            let [nx, ny, _] = fd.n;
            let full = tau * a / (h * h * h);
            let plane = |k: usize, out: &mut [f64]| {
                let mut diff = vec![0.0; nx];
                for j in 0..ny {
                    let r0 = fd.idx(0, j, k);
                    Self::face_diff_row(&layout, c, j, k, dp, 0.0, 0.0, &mut diff);
                    let o = &mut out[j * nx..(j + 1) * nx];
                    let (kr, vr) = (&kind[r0..r0 + nx], &vol[r0..r0 + nx]);
                    for i in 0..nx {
                        if kr[i] == UNKNOWN {
                            let f = if vr[i] > 0.0 { tau * a / vr[i] } else { full };
                            o[i] -= f * diff[i];
                        }
                    }
                }
            };
            let us = &mut self.ustar[c];
            for_each_plane(us, nx * ny, crate::stencil::use_par(fd.len()), plane);
        }
    }

    /// Projects the current velocity onto discretely divergence-free fields (one pressure
    /// solve; the pressure is not changed). Returns the solve report.
    pub fn project(&mut self) -> Result<SolveStats> {
        for c in 0..3 {
            self.ustar[c].copy_from_slice(&self.u[c]);
        }
        let st = self.solve_pressure_increment(1.0)?;
        self.correct_star(1.0);
        for c in 0..3 {
            std::mem::swap(&mut self.u[c], &mut self.ustar[c]);
        }
        self.has_old = false;
        self.has_nl_old = false;
        Ok(st)
    }

    /// Largest |∇·u| over fluid cells (1/s).
    pub fn max_divergence(&self) -> f64 {
        let mut d = vec![0.0; self.p.len()];
        Self::divergence(&self.layout, &self.u, &mut d);
        let v = self.layout.grid.cell_volume();
        d.iter()
            .zip(&self.pst.active)
            .filter(|(_, a)| **a)
            .map(|(x, _)| x.abs() / v)
            .fold(0.0, f64::max)
    }
}
