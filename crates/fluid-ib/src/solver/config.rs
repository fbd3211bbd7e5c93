//! The solver's plain settings and reports: fluid properties, numerics (time scheme, pressure
//! update, outer iterations, linear solvers), the per-step statistics and the phase timings.

use crate::error::{FluidError, Result, positive};
use crate::linsolve::{SolveStats, SolverOptions};
use glam::DVec3;
use serde::{Deserialize, Serialize};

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

    pub(super) fn validate(&self) -> Result<()> {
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
    pub(super) fn validate(&self) -> Result<()> {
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
pub(super) fn accumulate(a: SolveStats, b: SolveStats) -> SolveStats {
    SolveStats {
        iterations: a.iterations + b.iterations,
        ..b
    }
}

/// Wall time spent in the phases of [`FluidSolver::advance`](crate::FluidSolver::advance), summed over the steps since the
/// solver was built or [`FluidSolver::reset_phase_seconds`](crate::FluidSolver::reset_phase_seconds) was called (s). For benchmarks:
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
