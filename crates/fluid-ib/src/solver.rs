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

use crate::advection::{Padded, advection};
use crate::bc::{BoundaryConditions, FaceBc};
use crate::error::{FluidError, Result, positive};
use crate::grid::{BoxFace, Grid, Layout, face_cells};
use crate::ib::{HydroLoad, IbState, SphereKinematics};
use crate::linsolve::{LinearSolver, SolveStats, SolverOptions, VelocityTolerance, make_solver};
use crate::mask::{BC_FIXED, IB, SOLID, UNKNOWN, crossing_fraction};
pub use crate::mask::{SdfFn, SignedDistance};
use crate::stencil::{Nullspace, Stencil, norm};
use glam::DVec3;
use rayon::prelude::*;
use serde::{Deserialize, Serialize};
use std::time::Instant;

/// Largest relative change of the momentum operators' mass coefficient `a0/Δt` since their
/// solvers' setup was built for which the setup may be reused (5 %: the mass term is
/// `1/(ν Δt/h²)` of the diagonal at the steps of the coupled runs).
const SHIFT_REUSE: f64 = 0.05;

/// Fluid material properties.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct FluidProperties {
    /// Density ρ (kg/m³).
    pub density: f64,
    /// Kinematic viscosity ν = μ/ρ (m²/s).
    pub kinematic_viscosity: f64,
    /// Body acceleration acting on the fluid (m/s²), e.g. a mean pressure gradient −∇p/ρ
    /// driving a periodic flow; it is treated as part of the pressure, so reported loads
    /// include the corresponding buoyancy.
    pub body_acceleration: DVec3,
}

impl FluidProperties {
    /// Water-like properties with the given density and kinematic viscosity, no body force.
    pub fn new(density: f64, kinematic_viscosity: f64) -> Self {
        Self {
            density,
            kinematic_viscosity,
            body_acceleration: DVec3::ZERO,
        }
    }

    /// Dynamic viscosity μ = ρν (Pa s).
    pub fn dynamic_viscosity(&self) -> f64 {
        self.density * self.kinematic_viscosity
    }

    fn validate(&self) -> Result<()> {
        positive("fluid.density", self.density)?;
        positive("fluid.kinematic_viscosity", self.kinematic_viscosity)?;
        if !self.body_acceleration.is_finite() {
            return Err(FluidError::InvalidParameter {
                field: "fluid.body_acceleration",
                value: format!("{:?}", self.body_acceleration),
                reason: "must be finite",
            });
        }
        Ok(())
    }
}

/// Time discretisation of the implicit (viscous) part.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub enum TimeScheme {
    /// First-order backward Euler (L-stable).
    BackwardEuler,
    /// Second-order backward differentiation with variable-step coefficients (L-stable-ish,
    /// damps stiff viscous modes); the first step is backward Euler.
    Bdf2,
}

/// Pressure update of the incremental projection.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub enum PressureUpdate {
    /// `pⁿ⁺¹ = pⁿ + δp`.
    Standard,
    /// `pⁿ⁺¹ = pⁿ + δp − μ∇·u*` (rotational form, Timmermans et al. 1996): removes the
    /// artificial pressure boundary layer and makes steady Stokes converge in a few large steps.
    Rotational,
}

/// Numerical settings.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Numerics {
    /// Viscous time scheme.
    pub time_scheme: TimeScheme,
    /// Include the advection term (false: unsteady Stokes).
    pub advection: bool,
    /// `stable_dt()` returns `cfl_target · h / max(|u|+|v|+|w|)` (eq 10, 3D sum form).
    pub cfl_target: f64,
    /// `advance` rejects steps whose CFL number exceeds this.
    pub cfl_max: f64,
    /// Upper bound of `stable_dt()` (s).
    pub dt_max: f64,
    /// Pressure update form.
    pub pressure_update: PressureUpdate,
    /// Linear solvers.
    pub solvers: SolverOptions,
    /// Outer (pressure-correction) iterations per step.
    #[serde(default)]
    pub outer: OuterCorrectors,
}

/// Outer iterations of one step: the momentum solve and the projection repeated with the
/// updated pressure (the same `uⁿ`, `uⁿ⁻¹`), as PISO/PIMPLE correctors. At νΔt/h² ≫ 1 one
/// incremental projection is one Uzawa iteration on the pressure (the rotational update
/// `−μ∇·u*` is the Uzawa step), so after a change of the boundary motion the loads reach
/// their steady value only over several steps (measured, D5 box: 1.11, 1.26, 1.56, 1.65, 1.76
/// of ≈ 1.9 in the five steps after a sphere starts moving). Repeating within the step until
/// the loads settle removes that lag; the default of one iteration is the plain scheme.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct OuterCorrectors {
    /// Largest number of iterations (≥ 1; 1: the plain incremental projection).
    pub max_iterations: u32,
    /// Stop when no body's force changed by more than this fraction of the largest body
    /// force between two iterations (without bodies: of the largest pressure increment over
    /// the largest pressure).
    pub load_tolerance: f64,
}

impl Default for OuterCorrectors {
    fn default() -> Self {
        Self {
            max_iterations: 1,
            load_tolerance: 1e-3,
        }
    }
}

impl Default for Numerics {
    fn default() -> Self {
        Self {
            time_scheme: TimeScheme::Bdf2,
            advection: true,
            cfl_target: 0.5,
            cfl_max: 1.0,
            dt_max: f64::INFINITY,
            pressure_update: PressureUpdate::Rotational,
            solvers: SolverOptions::default(),
            outer: OuterCorrectors::default(),
        }
    }
}

impl Numerics {
    fn validate(&self) -> Result<()> {
        positive("numerics.cfl_target", self.cfl_target)?;
        positive("numerics.cfl_max", self.cfl_max)?;
        if self.outer.max_iterations == 0 {
            return Err(FluidError::InvalidParameter {
                field: "numerics.outer.max_iterations",
                value: "0".into(),
                reason: "must be >= 1",
            });
        }
        positive("numerics.outer.load_tolerance", self.outer.load_tolerance)?;
        if !(self.dt_max > 0.0) {
            return Err(FluidError::InvalidParameter {
                field: "numerics.dt_max",
                value: format!("{:e}", self.dt_max),
                reason: "must be > 0 (may be infinite)",
            });
        }
        self.solvers.validate()
    }
}

/// Per-step report: step size, CFL number and the four linear solves.
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize)]
pub struct StepStats {
    /// Step size (s).
    pub dt: f64,
    /// Advective CFL number of the step (eq 10, sum form).
    pub cfl: f64,
    /// Momentum solves (u, v, w).
    pub velocity: [SolveStats; 3],
    /// Pressure solve.
    pub pressure: SolveStats,
    /// Max |∇·u| (1/s) after the projection.
    pub max_divergence: f64,
    /// Numeric refactorisations / hierarchy rebuilds this step.
    pub operator_updates: usize,
}

/// Iterations of two solves of one step added (outer iterations); the residual is the last.
fn accumulate(a: SolveStats, b: SolveStats) -> SolveStats {
    SolveStats {
        iterations: a.iterations + b.iterations,
        ..b
    }
}

/// Wall time spent in the phases of [`FluidSolver::advance`], summed over the steps since the
/// solver was built or [`FluidSolver::reset_phase_seconds`] was called (s). For benchmarks:
/// the split of a step's cost (issue #13).
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize)]
pub struct PhaseSeconds {
    /// Steps measured.
    pub steps: u64,
    /// Whole `advance` calls.
    pub total: f64,
    /// Explicit advection term (ghost fill and flux).
    pub advection: f64,
    /// Momentum right-hand sides, initial guesses and the three implicit viscous solves.
    pub viscous: f64,
    /// Divergence, pressure solve, velocity correction and pressure update.
    pub pressure: f64,
    /// Immersed-body rows, loads and the operator updates the moving geometry causes
    /// (solver refactorisations and multigrid rebuilds are in `operators`, a part of it).
    pub ib: f64,
    /// Solver refactorisations / multigrid hierarchy rebuilds (included in `ib`).
    pub operators: f64,
}

impl PhaseSeconds {
    /// `total − advection − viscous − pressure − ib`: CFL check, commit, divergence check.
    pub fn other(&self) -> f64 {
        self.total - self.advection - self.viscous - self.pressure - self.ib
    }
}

/// Builder of a [`FluidSolver`]; `build` validates everything.
pub struct FluidBuilder {
    grid: Option<Grid>,
    fluid: Option<FluidProperties>,
    bc: BoundaryConditions,
    walls: Option<Box<dyn SignedDistance>>,
    immersed: Vec<(String, Box<dyn SignedDistance>)>,
    numerics: Numerics,
}

impl Default for FluidBuilder {
    fn default() -> Self {
        Self::new()
    }
}

impl FluidBuilder {
    /// An empty builder (all-wall boundaries, default numerics).
    pub fn new() -> Self {
        Self {
            grid: None,
            fluid: None,
            bc: BoundaryConditions::default(),
            walls: None,
            immersed: Vec::new(),
            numerics: Numerics::default(),
        }
    }

    /// The grid (required).
    pub fn grid(mut self, grid: Grid) -> Self {
        self.grid = Some(grid);
        self
    }

    /// Fluid properties (required).
    pub fn fluid(mut self, fluid: FluidProperties) -> Self {
        self.fluid = Some(fluid);
        self
    }

    /// Boundary conditions of the six box faces.
    pub fn boundary_conditions(mut self, bc: BoundaryConditions) -> Self {
        self.bc = bc;
        self
    }

    /// Sets one box face.
    pub fn face(mut self, face: BoxFace, bc: FaceBc) -> Self {
        self.bc = self.bc.with(face, bc);
        self
    }

    /// Static solid walls (channel walls, pore constriction): cells and faces in the solid
    /// are removed from the fluid (no flux through them), the no-slip condition is imposed
    /// at the true surface by wall-distance closures.
    pub fn walls(mut self, walls: impl SignedDistance + 'static) -> Self {
        self.walls = Some(Box::new(walls));
        self
    }

    /// A static immersed body (e.g. the Schäfer–Turek cylinder) treated like a sphere held
    /// at rest: its hydrodynamic force and torque are reported by
    /// [`FluidSolver::immersed_loads`].
    pub fn immersed_static(
        mut self,
        name: impl Into<String>,
        body: impl SignedDistance + 'static,
    ) -> Self {
        self.immersed.push((name.into(), Box::new(body)));
        self
    }

    /// Numerical settings.
    pub fn numerics(mut self, numerics: Numerics) -> Self {
        self.numerics = numerics;
        self
    }

    /// Validates the inputs and assembles the operators.
    pub fn build(self) -> Result<FluidSolver> {
        let grid = self.grid.ok_or(FluidError::Missing { field: "grid" })?;
        let fluid = self.fluid.ok_or(FluidError::Missing { field: "fluid" })?;
        // Re-validate the grid (fields are public).
        let grid = Grid::new(grid.origin, grid.cells, grid.spacing)?;
        fluid.validate()?;
        self.numerics.validate()?;
        self.bc.validate(&grid)?;
        FluidSolver::assemble(
            grid,
            fluid,
            self.bc,
            self.walls,
            self.immersed,
            self.numerics,
        )
    }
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

    fn assemble(
        grid: Grid,
        fluid: FluidProperties,
        bc: BoundaryConditions,
        walls: Option<Box<dyn SignedDistance>>,
        immersed: Vec<(String, Box<dyn SignedDistance>)>,
        num: Numerics,
    ) -> Result<FluidSolver> {
        let layout = Layout {
            grid,
            periodic: bc.periodic_axes(),
        };
        let h = grid.spacing;
        let eps = 1e-9 * h;
        let nu = fluid.kinematic_viscosity;
        let sdf_at = |p: DVec3| {
            walls
                .as_ref()
                .map_or(f64::INFINITY, |w| w.signed_distance(p))
        };

        // Face kinds and fixed values.
        let mut kind: [Vec<u8>; 3] = [0, 1, 2].map(|c| vec![UNKNOWN; layout.faces(c).len()]);
        let mut u: [Vec<f64>; 3] = [0, 1, 2].map(|c| vec![0.0; layout.faces(c).len()]);
        let mut phi: [Vec<f64>; 3] = [0, 1, 2].map(|c| vec![f64::INFINITY; layout.faces(c).len()]);
        for c in 0..3 {
            let fd = layout.faces(c);
            let kc = &mut kind[c];
            let uc = &mut u[c];
            let pc = &mut phi[c];
            for idx in 0..fd.len() {
                let ijk = fd.ijk(idx);
                let x = layout.face_pos(c, ijk);
                let f = sdf_at(x);
                pc[idx] = f;
                if let Some(face) = layout.boundary_face(c, ijk) {
                    match bc.get(face) {
                        FaceBc::Pressure { .. } => {}
                        FaceBc::Inflow(_) => {
                            kc[idx] = BC_FIXED;
                            let s = bc.inflow_speed(&grid, face, x);
                            uc[idx] = if face.is_high() { -s } else { s };
                        }
                        _ => kc[idx] = BC_FIXED,
                    }
                }
                if f <= eps {
                    kc[idx] = SOLID;
                    uc[idx] = 0.0;
                }
            }
        }
        // Exact discrete flow rate for flow-rate inflows.
        for face in BoxFace::ALL {
            if let FaceBc::Inflow(crate::bc::InflowProfile::DuctFlowRate { flow_rate }) =
                bc.get(face)
            {
                let c = face.axis();
                let fd = layout.faces(c);
                let i = if face.is_high() { grid.cells[c] } else { 0 };
                let sign = if face.is_high() { -1.0 } else { 1.0 };
                let mut q = 0.0;
                for idx in 0..fd.len() {
                    if fd.ijk(idx)[c] == i && kind[c][idx] == BC_FIXED {
                        q += sign * u[c][idx] * h * h;
                    }
                }
                if q.abs() > 0.0 {
                    let s = flow_rate / q;
                    for idx in 0..fd.len() {
                        if fd.ijk(idx)[c] == i && kind[c][idx] == BC_FIXED {
                            u[c][idx] *= s;
                        }
                    }
                }
            }
        }

        // Momentum operators (finite-volume, divided by ρ).
        let shift0 = nu / (h * h);
        let mut base: Vec<Stencil> = Vec::with_capacity(3);
        let mut fixed_links: [Vec<(usize, usize, f64)>; 3] = [Vec::new(), Vec::new(), Vec::new()];
        let mut wall_links: [Vec<(usize, BoxFace, f64, f64)>; 3] =
            [Vec::new(), Vec::new(), Vec::new()];
        for c in 0..3 {
            let fd = layout.faces(c);
            let mut st = Stencil::identity(fd);
            st.shift = shift0;
            st.fixed_diag = 6.0 * nu * h;
            let kc = &kind[c];
            let mut extra: Vec<f64> = vec![0.0; fd.len()];
            for idx in 0..fd.len() {
                if kc[idx] != UNKNOWN {
                    continue;
                }
                let ijk = fd.ijk(idx);
                let half = layout.boundary_face(c, ijk).is_some();
                let vol = if half { 0.5 * h * h * h } else { h * h * h };
                st.vol[idx] = vol;
                st.active[idx] = true;
                let x = layout.face_pos(c, ijk);
                for d in 0..3 {
                    let area = if d != c && half { 0.5 * h * h } else { h * h };
                    let kappa = nu * area / h;
                    for up in [false, true] {
                        if fd.n[d] == 1 && layout.periodic[d] {
                            continue;
                        }
                        match fd.neighbour(ijk, d, up) {
                            Some(o) => {
                                let g = fd.idx(o[0], o[1], o[2]);
                                match kc[g] {
                                    UNKNOWN => {
                                        if up {
                                            st.w[d][idx] = kappa;
                                        }
                                        extra[idx] += kappa;
                                    }
                                    BC_FIXED if phi[c][g] > eps => {
                                        extra[idx] += kappa;
                                        fixed_links[c].push((idx, g, kappa));
                                    }
                                    _ => {
                                        // Static solid between x and its neighbour.
                                        let xg = layout.face_pos(c, o);
                                        let xg = x + layout.min_image(xg, x);
                                        let th = match walls.as_ref() {
                                            Some(w) => crossing_fraction(
                                                w.as_ref(),
                                                x,
                                                xg,
                                                phi[c][idx],
                                                phi[c][g],
                                            ),
                                            None => 1.0,
                                        };
                                        extra[idx] += kappa / th;
                                    }
                                }
                            }
                            None => {
                                if d == c {
                                    continue; // Neumann at an open boundary face.
                                }
                                let bf = BoxFace::of(d, up);
                                match bc.get(bf) {
                                    FaceBc::NoSlip | FaceBc::Inflow(_) => {
                                        extra[idx] += 2.0 * kappa;
                                        wall_links[c].push((idx, bf, 2.0 * kappa, 0.0));
                                    }
                                    FaceBc::MovingWall { velocity } => {
                                        extra[idx] += 2.0 * kappa;
                                        wall_links[c].push((idx, bf, 2.0 * kappa, velocity[c]));
                                    }
                                    FaceBc::Pressure { .. } | FaceBc::Periodic => {}
                                }
                            }
                        }
                    }
                }
            }
            for idx in 0..fd.len() {
                st.diag[idx] = if st.active[idx] {
                    extra[idx] + shift0 * st.vol[idx]
                } else {
                    st.fixed_diag
                };
            }
            st.finalize();
            base.push(st);
        }
        let base: [Stencil; 3] = base.try_into().expect("three components");

        // Pressure operator (finite-volume): links W = A²/V_f across projection-unknown faces.
        let cd = layout.cells();
        let mut pst = Stencil::identity(cd);
        let mut pextra = vec![0.0; cd.len()];
        for c in 0..3 {
            let fd = layout.faces(c);
            for idx in 0..fd.len() {
                let k = kind[c][idx];
                if k == BC_FIXED || k == SOLID {
                    continue;
                }
                let ijk = fd.ijk(idx);
                let half = layout.boundary_face(c, ijk).is_some();
                let wgt = if half { 2.0 * h } else { h };
                let (lo, hi) = face_cells(&layout, c, ijk);
                match (lo, hi) {
                    (Some(l), Some(r)) => {
                        if l == r {
                            continue;
                        }
                        pst.w[c][l] += wgt;
                        pextra[l] += wgt;
                        pextra[r] += wgt;
                        pst.active[l] = true;
                        pst.active[r] = true;
                    }
                    (Some(l), None) => {
                        pextra[l] += wgt;
                        pst.active[l] = true;
                    }
                    (None, Some(r)) => {
                        pextra[r] += wgt;
                        pst.active[r] = true;
                    }
                    (None, None) => {}
                }
            }
        }
        for i in 0..cd.len() {
            if pst.active[i] {
                pst.diag[i] = pextra[i];
            }
        }
        pst.finalize();
        let pnull = Nullspace::find(&pst);

        // Mass consistency of a closed (floating) domain.
        if !pnull.is_empty() {
            let mut net = 0.0;
            let mut scale = 0.0;
            for c in 0..3 {
                let fd = layout.faces(c);
                for idx in 0..fd.len() {
                    if kind[c][idx] == BC_FIXED {
                        let ijk = fd.ijk(idx);
                        let sgn = if ijk[c] == 0 { 1.0 } else { -1.0 };
                        net += sgn * u[c][idx] * h * h;
                        scale += (u[c][idx] * h * h).abs();
                    }
                }
            }
            if net.abs() > 1e-10 * scale && scale > 0.0 {
                return Err(FluidError::InconsistentBoundaryConditions {
                    reason: format!(
                        "the fluid region is closed (no Pressure face reachable) but the prescribed boundary velocities carry a net inflow of {net:e} m³/s"
                    ),
                });
            }
        }

        let vel = base.clone();
        let sopt = num.solvers;
        let no_null = Nullspace::default();
        let mut vsolve = Vec::with_capacity(3);
        for c in 0..3 {
            vsolve.push(make_solver(sopt.velocity, &base[c], &no_null, &sopt)?);
        }
        let psolve = make_solver(sopt.pressure, &pst, &pnull, &sopt)?;
        let nf = [0, 1, 2].map(|c| layout.faces(c).len());
        let zeros = || [0, 1, 2].map(|c| vec![0.0; nf[c]]);
        let ncell = cd.len();
        let ib = IbState::new(&layout, immersed);
        let mut s = FluidSolver {
            layout,
            bc,
            fluid,
            num,
            walls,
            kind,
            base,
            vel,
            fixed_links,
            wall_links,
            face_override: [None, None, None, None, None, None],
            pbase: pst.clone(),
            rot_scale: Vec::new(),
            pnull_base: pnull.clone(),
            pst,
            pnull,
            vsolve,
            psolve,
            u_old: u.clone(),
            ustar: u.clone(),
            u,
            nl: zeros(),
            nl_old: zeros(),
            star_prev: zeros(),
            has_star: false,
            rhs: zeros(),
            p: vec![0.0; ncell],
            dp: vec![0.0; ncell],
            prhs: vec![0.0; ncell],
            div: vec![0.0; ncell],
            pad: Padded::new(&layout),
            time: 0.0,
            step: 0,
            dt_old: 0.0,
            has_old: false,
            has_nl_old: false,
            vel_shift: shift0,
            hier_shift: [shift0; 3],
            ib,
            stats: StepStats::default(),
            phase: PhaseSeconds::default(),
            pending_force: DVec3::ZERO,
        };
        // Initial pressure: the static pressures of open faces do not matter for a zero
        // velocity field; start from zero.
        s.p.iter_mut().for_each(|v| *v = 0.0);
        Ok(s)
    }

    // ---------------------------------------------------------------- accessors

    /// The grid.
    pub fn grid(&self) -> &Grid {
        &self.layout.grid
    }

    /// The boundary conditions.
    pub fn boundary_conditions(&self) -> &BoundaryConditions {
        &self.bc
    }

    /// Fluid properties.
    pub fn fluid(&self) -> &FluidProperties {
        &self.fluid
    }

    /// Sets the body-force acceleration g (m/s²) from the next step on (a driving pressure
    /// gradient `−∇p = ρ g` in a periodic channel, adjusted by a flow-rate controller); must be
    /// finite.
    pub fn set_body_acceleration(&mut self, g: DVec3) -> Result<()> {
        if !g.is_finite() {
            return Err(FluidError::InvalidParameter {
                field: "fluid.body_acceleration",
                value: format!("{g:?}"),
                reason: "must be finite",
            });
        }
        self.fluid.body_acceleration = g;
        Ok(())
    }

    /// Numerical settings.
    pub fn numerics(&self) -> &Numerics {
        &self.num
    }

    /// Simulated time (s).
    pub fn time(&self) -> f64 {
        self.time
    }

    /// Number of steps taken.
    pub fn steps(&self) -> u64 {
        self.step
    }

    /// Report of the last step.
    pub fn last_stats(&self) -> &StepStats {
        &self.stats
    }

    /// Wall time per phase of the steps since build or the last reset.
    pub fn phase_seconds(&self) -> &PhaseSeconds {
        &self.phase
    }

    /// Restarts the phase timers.
    pub fn reset_phase_seconds(&mut self) {
        self.phase = PhaseSeconds::default();
    }

    /// Dimensions of the face array of velocity component `c` (x-fastest).
    pub fn velocity_dims(&self, c: usize) -> [usize; 3] {
        self.layout.faces(c).n
    }

    /// Velocity component `c` on its faces (m/s), x-fastest; see [`crate::grid`] for positions.
    pub fn velocity(&self, c: usize) -> &[f64] {
        &self.u[c]
    }

    /// Position of face `ijk` of component `c`.
    pub fn face_position(&self, c: usize, ijk: [usize; 3]) -> DVec3 {
        self.layout.face_pos(c, ijk)
    }

    /// Pressure at cell centres (Pa), x-fastest; 0 in solid cells.
    pub fn pressure(&self) -> &[f64] {
        &self.p
    }

    /// True where cell `idx` takes part in the flow (not inside a static wall).
    pub fn cell_is_fluid(&self, idx: usize) -> bool {
        self.pst.active[idx]
    }

    /// Cell-centred velocity (average of the two faces of each component), x-fastest.
    pub fn cell_velocities(&self) -> Vec<DVec3> {
        let cd = self.layout.cells();
        let mut out = vec![DVec3::ZERO; cd.len()];
        for (idx, o) in out.iter_mut().enumerate() {
            let ijk = cd.ijk(idx);
            for c in 0..3 {
                let fd = self.layout.faces(c);
                let a = fd.idx(ijk[0], ijk[1], ijk[2]);
                let mut up = ijk;
                up[c] += 1;
                if up[c] == fd.n[c] {
                    up[c] = 0;
                }
                let b = fd.idx(up[0], up[1], up[2]);
                o[c] = 0.5 * (self.u[c][a] + self.u[c][b]);
            }
        }
        out
    }

    /// Sets the velocity at every free face from `f(x)` (fixed faces keep their boundary
    /// values), clears the time history. Call [`FluidSolver::project`] to make it
    /// divergence-free.
    pub fn set_velocity(&mut self, f: impl Fn(DVec3) -> DVec3) {
        for c in 0..3 {
            let fd = self.layout.faces(c);
            for idx in 0..fd.len() {
                if self.kind[c][idx] == UNKNOWN || self.kind[c][idx] == IB {
                    self.u[c][idx] = f(self.layout.face_pos(c, fd.ijk(idx)))[c];
                }
            }
            self.u_old[c].copy_from_slice(&self.u[c]);
        }
        self.has_old = false;
        self.has_nl_old = false;
    }

    /// Prescribes a spatially varying velocity `f(x)` on a wall or inflow face of the box
    /// (normal and tangential components, evaluated on the face plane), e.g. the far field
    /// of an unbounded flow on a truncated domain. The normal components change the mass
    /// flux through the face; in a closed domain the net flux must stay zero.
    pub fn set_face_velocity(&mut self, face: BoxFace, f: impl Fn(DVec3) -> DVec3) -> Result<()> {
        match self.bc.get(face) {
            FaceBc::NoSlip | FaceBc::MovingWall { .. } | FaceBc::Inflow(_) => {}
            other => {
                return Err(FluidError::InvalidParameter {
                    field: "set_face_velocity.face",
                    value: format!("{}: {other:?}", face.name()),
                    reason: "only wall and inflow faces carry a prescribed velocity",
                });
            }
        }
        let g = self.layout.grid;
        let d = face.axis();
        let plane = g.origin[d]
            + if face.is_high() {
                g.cells[d] as f64 * g.spacing
            } else {
                0.0
            };
        let on_plane = |mut x: DVec3| {
            x[d] = plane;
            x
        };
        // Normal components on the boundary faces.
        let fd = self.layout.faces(d);
        let i = if face.is_high() { g.cells[d] } else { 0 };
        for idx in 0..fd.len() {
            let ijk = fd.ijk(idx);
            if ijk[d] == i && self.kind[d][idx] == BC_FIXED {
                let v = f(self.layout.face_pos(d, ijk))[d];
                if !v.is_finite() {
                    return Err(FluidError::InvalidParameter {
                        field: "set_face_velocity.f",
                        value: format!("{v}"),
                        reason: "must be finite",
                    });
                }
                self.u[d][idx] = v;
                self.u_old[d][idx] = v;
            }
        }
        // Tangential closures and advection ghosts.
        let mut ov: [Vec<f64>; 3] = [Vec::new(), Vec::new(), Vec::new()];
        for c in (0..3).filter(|&c| c != d) {
            let fc = self.layout.faces(c);
            for e in self.wall_links[c].iter_mut() {
                if e.1 == face {
                    e.3 = f(on_plane(self.layout.face_pos(c, fc.ijk(e.0))))[c];
                }
            }
            let (a1, a2) = match d {
                0 => (1, 2),
                1 => (0, 2),
                _ => (0, 1),
            };
            let mut arr = vec![0.0; fc.n[a1] * fc.n[a2]];
            for q in 0..fc.n[a2] {
                for p in 0..fc.n[a1] {
                    let mut ijk = [0usize; 3];
                    ijk[a1] = p;
                    ijk[a2] = q;
                    arr[p + fc.n[a1] * q] = f(on_plane(self.layout.face_pos(c, ijk)))[c];
                }
            }
            if arr.iter().any(|v| !v.is_finite()) {
                return Err(FluidError::InvalidParameter {
                    field: "set_face_velocity.f",
                    value: "non-finite".into(),
                    reason: "must be finite",
                });
            }
            ov[c] = arr;
        }
        self.face_override[face.index()] = Some(ov);
        Ok(())
    }

    /// Sets the pressure at every fluid cell centre from `f(x)`.
    pub fn set_pressure(&mut self, f: impl Fn(DVec3) -> f64) {
        let cd = self.layout.cells();
        for idx in 0..cd.len() {
            let [i, j, k] = cd.ijk(idx);
            self.p[idx] = if self.pst.active[idx] {
                f(self.layout.grid.cell_centre(i, j, k))
            } else {
                0.0
            };
        }
    }

    /// Memory held by the solver (fields, operators, solver hierarchies and factors), bytes.
    pub fn memory_bytes(&self) -> usize {
        let nf: usize = (0..3).map(|c| self.u[c].len()).sum();
        let nc = self.p.len();
        // u, u_old, ustar, nl, nl_old, rhs, star_prev, padded; stencils (diag, 3w, vol,
        // active) base+vel
        let fields = 8 * nf * 8 + 8 * nc * 4;
        let st = 2 * (5 * 8 + 1) * nf + (5 * 8 + 1) * nc + nf;
        let solvers: usize = self.vsolve.iter().map(|s| s.memory_bytes()).sum::<usize>()
            + self.psolve.memory_bytes();
        fields + st + solvers + 8 * self.pnull.comp.len() / 2
    }

    /// Names of the linear solvers in use (u, v, w, pressure).
    pub fn solver_names(&self) -> [&'static str; 4] {
        [
            self.vsolve[0].name(),
            self.vsolve[1].name(),
            self.vsolve[2].name(),
            self.psolve.name(),
        ]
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
        let h = self.layout.grid.spacing;
        let rho = self.fluid.density;
        let nu = self.fluid.kinematic_viscosity;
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
        self.ib
            .validate_spheres(&self.layout, self.walls.as_deref(), spheres)?;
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
        let shift = a0 / dt;
        let t_ib = Instant::now();
        let (updates, t_ops) = self.prepare_operators(shift, spheres)?;
        let mut ph = self.phase;
        ph.ib += t_ib.elapsed().as_secs_f64();
        ph.operators += t_ops;

        // Advection N* = e0 Nⁿ + e1 Nⁿ⁻¹.
        let t_adv = Instant::now();
        if self.num.advection {
            self.pad
                .fill(&self.layout, &self.bc, &self.u, &self.face_override);
            advection(&self.layout, &self.pad, &mut self.nl);
        }
        ph.advection += t_adv.elapsed().as_secs_f64();

        // Momentum right-hand sides and solves.
        let g = self.fluid.body_acceleration;
        let mut vstats = [SolveStats::default(); 3];
        let mut pstats = SolveStats::default();
        let outer = self.num.outer;
        let mut last_loads: Vec<DVec3> = Vec::new();
        for iteration in 0..outer.max_iterations {
            let t_visc = Instant::now();
            for c in 0..3 {
                self.momentum_rhs(c, dt, a1, a2, e0, e1, g[c]);
                self.apply_pending_force(c);
                self.ib.set_rhs(c, &mut self.rhs[c], self.vel[c].fixed_diag);
                // Initial guess: extrapolation of the last two steps (plus the last projection
                // correction, `SolverOptions::velocity_guess_projection`); later outer iterations
                // start from the last projected velocity.
                let fd = self.layout.faces(c);
                let xs = &mut self.ustar[c];
                let corr =
                    self.has_star && self.has_old && self.num.solvers.velocity_guess_projection;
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

            ph.viscous += t_visc.elapsed().as_secs_f64();

            // Loads on immersed bodies from the discrete momentum balance (eq 4).
            let t_loads = Instant::now();
            let inv_dt = 1.0 / dt;
            self.ib.compute_loads(
                &self.layout,
                &self.base,
                &self.ustar,
                &self.u,
                &self.u_old,
                (a0 * inv_dt, a1 * inv_dt, a2 * inv_dt),
                rho,
            );
            ph.ib += t_loads.elapsed().as_secs_f64();

            if self.num.solvers.velocity_guess_projection {
                for c in 0..3 {
                    self.star_prev[c].copy_from_slice(&self.ustar[c]);
                }
            }

            // Projection.
            let t_p = Instant::now();
            let tau = dt / (a0 * rho);
            self.divergence_of_star();
            for i in 0..self.prhs.len() {
                self.prhs[i] = if self.pst.active[i] {
                    -self.div[i] / tau
                } else {
                    0.0
                };
            }
            self.dp.iter_mut().for_each(|v| *v = 0.0);
            let st = self.psolve.solve(
                &self.pst,
                &self.prhs,
                &mut self.dp,
                self.num.solvers.pressure_tolerance,
                self.num.solvers.max_iterations,
                "pressure",
            )?;
            pstats = accumulate(pstats, st);
            if self.dp.iter().any(|x| !x.is_finite()) {
                return Err(FluidError::NonFinite {
                    field: "pressure",
                    step: self.step + 1,
                });
            }
            self.correct_star(tau);
            // Pressure update.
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
            ph.pressure += t_p.elapsed().as_secs_f64();
            if outer.max_iterations == 1 {
                break;
            }
            // Converged when the loads (or, without bodies, the pressure) settled.
            let loads: Vec<DVec3> = self.ib.body_forces().collect();
            let settled = if loads.is_empty() {
                dmax <= outer.load_tolerance * pmax
            } else {
                let scale = loads.iter().map(|f| f.length()).fold(0.0, f64::max);
                iteration > 0
                    && loads
                        .iter()
                        .zip(&last_loads)
                        .all(|(a, b)| (*a - *b).length() <= outer.load_tolerance * scale)
            };
            last_loads = loads;
            if settled {
                break;
            }
        }

        // Commit.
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

    /// Relative tolerances of the u, v, w solves (against each component's own right-hand
    /// side) that realise [`SolverOptions::velocity_tolerance_scale`].
    fn velocity_tolerances(&self) -> [f64; 3] {
        let tol = self.num.solvers.velocity_tolerance;
        match self.num.solvers.velocity_tolerance_scale {
            VelocityTolerance::PerComponent => [tol; 3],
            VelocityTolerance::Momentum => {
                let n = [0, 1, 2].map(|c| norm(&self.rhs[c]));
                let all = (n[0] * n[0] + n[1] * n[1] + n[2] * n[2]).sqrt();
                n.map(|nc| if nc > 0.0 { tol * all / nc } else { tol })
            }
        }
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
        if crate::stencil::use_par(fd.len()) {
            rhs.par_chunks_mut(nx * ny)
                .enumerate()
                .for_each(|(k, o)| plane(k, o));
        } else {
            rhs.chunks_mut(nx * ny)
                .enumerate()
                .for_each(|(k, o)| plane(k, o));
        }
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
        if crate::stencil::use_par(cd.len()) {
            div.par_chunks_mut(nx * ny)
                .enumerate()
                .for_each(|(k, o)| plane(k, o));
        } else {
            div.chunks_mut(nx * ny)
                .enumerate()
                .for_each(|(k, o)| plane(k, o));
        }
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
            if crate::stencil::use_par(fd.len()) {
                us.par_chunks_mut(nx * ny)
                    .enumerate()
                    .for_each(|(k, o)| plane(k, o));
            } else {
                us.chunks_mut(nx * ny)
                    .enumerate()
                    .for_each(|(k, o)| plane(k, o));
            }
        }
    }

    /// Projects the current velocity onto discretely divergence-free fields (one pressure
    /// solve; the pressure is not changed). Returns the solve report.
    pub fn project(&mut self) -> Result<SolveStats> {
        for c in 0..3 {
            self.ustar[c].copy_from_slice(&self.u[c]);
        }
        self.divergence_of_star();
        for i in 0..self.prhs.len() {
            self.prhs[i] = if self.pst.active[i] {
                -self.div[i]
            } else {
                0.0
            };
        }
        self.dp.iter_mut().for_each(|v| *v = 0.0);
        let st = self.psolve.solve(
            &self.pst,
            &self.prhs,
            &mut self.dp,
            self.num.solvers.pressure_tolerance,
            self.num.solvers.max_iterations,
            "pressure",
        )?;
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

    // ---------------------------------------------------------------- loads and probes

    /// Hydrodynamic force and torque on each sphere of the last `advance` (eq 4), in the order
    /// given.
    pub fn loads(&self) -> &[HydroLoad] {
        self.ib.sphere_loads()
    }

    /// Hydrodynamic force and torque on each static immersed body (builder order), with names.
    pub fn immersed_loads(&self) -> Vec<(String, HydroLoad)> {
        self.ib.static_loads()
    }

    /// Volumetric flow rate (m³/s) in the `+axis` direction through the face plane nearest
    /// to `coordinate`.
    pub fn flow_rate(&self, axis: usize, coordinate: f64) -> Result<f64> {
        if axis > 2 || !coordinate.is_finite() {
            return Err(FluidError::InvalidQuery {
                query: "flow_rate",
                point: [coordinate; 3],
                reason: "axis must be 0, 1 or 2 and the coordinate finite",
            });
        }
        let g = self.layout.grid;
        let fd = self.layout.faces(axis);
        let s = ((coordinate - g.origin[axis]) / g.spacing).round();
        if s < 0.0 || s > g.cells[axis] as f64 {
            let mut pt = [0.0; 3];
            pt[axis] = coordinate;
            return Err(FluidError::InvalidQuery {
                query: "flow_rate",
                point: pt,
                reason: "plane outside the domain",
            });
        }
        let mut i = s as usize;
        if self.layout.periodic[axis] && i == g.cells[axis] {
            i = 0;
        }
        let h2 = g.spacing * g.spacing;
        let mut q = 0.0;
        let (a1, a2) = match axis {
            0 => (1, 2),
            1 => (0, 2),
            _ => (0, 1),
        };
        for b in 0..fd.n[a2] {
            for a in 0..fd.n[a1] {
                let mut ijk = [0; 3];
                ijk[axis] = i;
                ijk[a1] = a;
                ijk[a2] = b;
                q += self.u[axis][fd.idx(ijk[0], ijk[1], ijk[2])] * h2;
            }
        }
        Ok(q)
    }

    /// Signed distance to the nearest static wall or immersed body (> 0 in the fluid).
    fn solid_distance(&self, x: DVec3) -> f64 {
        let w = self
            .walls
            .as_ref()
            .map_or(f64::INFINITY, |w| w.signed_distance(x));
        w.min(self.ib.distance(&self.layout, x))
    }

    /// Pressure (Pa) at a point: trilinear interpolation of the cell-centre values when all
    /// eight neighbours are fluid, otherwise a weighted least-squares quadratic fit over the
    /// fluid cells within 3.2 cells (extrapolates to a wall or body surface).
    pub fn pressure_at(&self, x: DVec3) -> Result<f64> {
        let g = self.layout.grid;
        let h = g.spacing;
        let lo = g.origin;
        let hi = g.max();
        if !x.is_finite() || (0..3).any(|a| x[a] < lo[a] - 1e-12 * h || x[a] > hi[a] + 1e-12 * h) {
            return Err(FluidError::InvalidQuery {
                query: "pressure_at",
                point: x.to_array(),
                reason: "outside the domain",
            });
        }
        let cd = self.layout.cells();
        let s = (x - lo) / h - DVec3::splat(0.5);
        let base = [0, 1, 2].map(|a| s[a].floor() as i64);
        let cell_of = |ii: [i64; 3]| -> Option<usize> {
            let mut q = [0usize; 3];
            for a in 0..3 {
                let n = cd.n[a] as i64;
                let mut v = ii[a];
                if self.layout.periodic[a] {
                    v = v.rem_euclid(n);
                } else if v < 0 || v >= n {
                    return None;
                }
                q[a] = v as usize;
            }
            Some(cd.idx(q[0], q[1], q[2]))
        };
        let usable = |idx: usize| -> bool {
            let [i, j, k] = cd.ijk(idx);
            self.pst.active[idx] && self.solid_distance(g.cell_centre(i, j, k)) > 0.0
        };
        // Trilinear.
        let mut val = 0.0;
        let mut ok = true;
        for dz in 0..2 {
            for dy in 0..2 {
                for dx in 0..2 {
                    let ii = [base[0] + dx, base[1] + dy, base[2] + dz];
                    let mut wgt = 1.0;
                    for (a, d) in [dx, dy, dz].iter().enumerate() {
                        let f = s[a] - base[a] as f64;
                        let f = if cd.n[a] == 1 { 0.5 } else { f };
                        wgt *= if *d == 1 { f } else { 1.0 - f };
                    }
                    if wgt == 0.0 {
                        continue;
                    }
                    match cell_of(ii).filter(|&c| usable(c)) {
                        Some(c) => val += wgt * self.p[c],
                        None => ok = false,
                    }
                }
            }
        }
        if ok {
            return Ok(val);
        }
        // Weighted least-squares quadratic fit over usable cells within 3.2 cells.
        let dims: Vec<usize> = (0..3).filter(|&a| cd.n[a] > 1).collect();
        let nd = dims.len();
        let m = 1 + nd + nd * (nd + 1) / 2;
        let mut ata = [[0.0f64; 10]; 10];
        let mut atb = [0.0f64; 10];
        let mut count = 0;
        let r = 3i64;
        for dz in -r..=r + 1 {
            for dy in -r..=r + 1 {
                for dx in -r..=r + 1 {
                    let ii = [base[0] + dx, base[1] + dy, base[2] + dz];
                    let Some(c) = cell_of(ii) else { continue };
                    if !usable(c) {
                        continue;
                    }
                    let [i, j, k] = cd.ijk(c);
                    let xc = g.cell_centre(i, j, k);
                    let dxv = self.layout.min_image(xc, x) / h;
                    if dxv.length() > 3.2 {
                        continue;
                    }
                    let mut row = [0.0f64; 10];
                    row[0] = 1.0;
                    let mut t = 1;
                    for &a in &dims {
                        row[t] = dxv[a];
                        t += 1;
                    }
                    for (ia, &a) in dims.iter().enumerate() {
                        for &b in &dims[ia..] {
                            row[t] = dxv[a] * dxv[b];
                            t += 1;
                        }
                    }
                    let wgt = 1.0 / (1.0 + dxv.length_squared());
                    for p in 0..m {
                        for q in 0..m {
                            ata[p][q] += wgt * row[p] * row[q];
                        }
                        atb[p] += wgt * row[p] * self.p[c];
                    }
                    count += 1;
                }
            }
        }
        if count < 2 * m {
            return Err(FluidError::InvalidQuery {
                query: "pressure_at",
                point: x.to_array(),
                reason: "not enough fluid cells near the point",
            });
        }
        // Gaussian elimination with partial pivoting.
        let mut a = ata;
        let mut b = atb;
        for p in 0..m {
            let piv_row = (p..m)
                .max_by(|&u, &v| a[u][p].abs().total_cmp(&a[v][p].abs()))
                .unwrap_or(p);
            a.swap(p, piv_row);
            b.swap(p, piv_row);
            let piv = a[p][p];
            if piv.abs() < 1e-12 {
                return Err(FluidError::InvalidQuery {
                    query: "pressure_at",
                    point: x.to_array(),
                    reason: "degenerate neighbourhood for the pressure fit",
                });
            }
            for q in p + 1..m {
                let f = a[q][p] / piv;
                for t in p..m {
                    a[q][t] -= f * a[p][t];
                }
                b[q] -= f * b[p];
            }
        }
        let mut sol = [0.0; 10];
        for p in (0..m).rev() {
            let mut v = b[p];
            for q in p + 1..m {
                v -= a[p][q] * sol[q];
            }
            sol[p] = v / a[p][p];
        }
        Ok(sol[0])
    }

    /// Pressure drop `p(a) − p(b)` (Pa) between two points (see [`FluidSolver::pressure_at`]).
    pub fn pressure_drop(&self, a: DVec3, b: DVec3) -> Result<f64> {
        Ok(self.pressure_at(a)? - self.pressure_at(b)?)
    }

    /// Velocity at a point by trilinear interpolation of each staggered component.
    pub fn velocity_at(&self, x: DVec3) -> Result<DVec3> {
        let g = self.layout.grid;
        let lo = g.origin;
        let hi = g.max();
        if !x.is_finite() || (0..3).any(|a| x[a] < lo[a] - 1e-12 || x[a] > hi[a] + 1e-12) {
            return Err(FluidError::InvalidQuery {
                query: "velocity_at",
                point: x.to_array(),
                reason: "outside the domain",
            });
        }
        let mut out = DVec3::ZERO;
        for c in 0..3 {
            let fd = self.layout.faces(c);
            let mut s = [0.0; 3];
            for a in 0..3 {
                s[a] = (x[a] - lo[a]) / g.spacing - if a == c { 0.0 } else { 0.5 };
            }
            let mut v = 0.0;
            for corner in 0..8 {
                let mut wgt = 1.0;
                let mut q = [0usize; 3];
                for a in 0..3 {
                    let bit = (corner >> a) & 1;
                    let n = fd.n[a] as i64;
                    let b0 = s[a].floor() as i64;
                    let f = s[a] - b0 as f64;
                    let mut ii = b0 + bit as i64;
                    if self.layout.periodic[a] {
                        ii = ii.rem_euclid(n);
                    } else {
                        ii = ii.clamp(0, n - 1);
                    }
                    q[a] = ii as usize;
                    wgt *= if bit == 1 { f } else { 1.0 - f };
                }
                if wgt != 0.0 {
                    v += wgt * self.u[c][fd.idx(q[0], q[1], q[2])];
                }
            }
            out[c] = v;
        }
        Ok(out)
    }

    /// Kinetic energy `½ ρ Σ u² V` over the free faces (J).
    pub fn kinetic_energy(&self) -> f64 {
        let v = self.layout.grid.cell_volume();
        let mut e = 0.0;
        for c in 0..3 {
            for (idx, x) in self.u[c].iter().enumerate() {
                if self.kind[c][idx] == UNKNOWN {
                    e += x * x;
                }
            }
        }
        0.5 * self.fluid.density * v * e
    }
}
