//! The microchannel of issue #3: a duct driven by a pressure drop or a body force, run to
//! steady state.

use std::time::Instant;

use glam::DVec3;
use validation::{Check, Tolerance};

use fluid_ib::{
    BoundaryConditions, BoxFace, FaceBc, FluidError, FluidProperties, FluidSolver, Grid, Numerics,
    SolverKind, duct_flow_rate,
};

use super::common::{BenchError, in_pool};

/// How the microchannel flow is driven.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ChannelDrive {
    /// Given pressure on the inlet and outlet faces (the experiments' hydrostatic head).
    PressureDrop,
    /// Periodic along the duct with a body acceleration `G/ρ`.
    BodyForce,
}

/// Settings of the microchannel case (the issue's: [`MicrochannelConfig::issue`]).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct MicrochannelConfig {
    /// Duct height, the short side (m), along y.
    pub height: f64,
    /// Duct width (m), along z.
    pub width: f64,
    /// Duct length (m), along x.
    pub length: f64,
    /// Grid spacing (m).
    pub spacing: f64,
    /// Kinematic viscosity (m²/s).
    pub nu: f64,
    /// Density (kg/m³).
    pub density: f64,
    /// Driving pressure gradient `G = −dp/dx` (Pa/m).
    pub pressure_gradient: f64,
    /// Drive.
    pub drive: ChannelDrive,
    /// Include advection (full Navier–Stokes; Δt then also obeys the CFL bound).
    pub advection: bool,
    /// Upper bound of the step (s); steps are `min(dt_max, CFL-stable step)`.
    pub dt_max: f64,
    /// Steady when `|Q_n − Q_{n−1}| < steady_tolerance · |Q_n|`.
    pub steady_tolerance: f64,
    /// Give up after this many steps.
    pub max_steps: usize,
    /// Linear solver of all four systems.
    pub solver: SolverKind,
}

impl MicrochannelConfig {
    /// The issue's channel: 20 µm high, 40 µm wide, 20 µm long, h = 0.5 µm (40 × 80 × 40
    /// cells), water (ν = 1e-6 m²/s, ρ = 1000 kg/m³), a 1 Pa pressure drop (G = 5e4 Pa/m,
    /// mean speed ≈ 1.1 mm/s, Re ≈ 0.02), full Navier–Stokes, Δt ≤ 10 H²/ν (the CFL bound,
    /// eq 10, limits it), steady tolerance 1e-4.
    pub fn issue() -> Self {
        let height = 20e-6;
        let nu = 1e-6;
        Self {
            height,
            width: 40e-6,
            length: 20e-6,
            spacing: 0.5e-6,
            nu,
            density: 1000.0,
            pressure_gradient: 5e4,
            drive: ChannelDrive::PressureDrop,
            advection: true,
            dt_max: 10.0 * height * height / nu,
            steady_tolerance: 1e-4,
            max_steps: 500,
            solver: SolverKind::Auto,
        }
    }
}

/// Figures of one microchannel run.
#[derive(Debug, Clone, PartialEq)]
pub struct MicrochannelFigures {
    /// Cells.
    pub cells: usize,
    /// Cells across the height.
    pub cells_across: usize,
    /// Steps to steady state.
    pub steps: usize,
    /// Threads of the rayon pool.
    pub threads: usize,
    /// Wall time of building the solver, s.
    pub build_seconds: f64,
    /// Wall time of the steps to steady state, s.
    pub step_seconds: f64,
    /// Simulated time at steady state (s).
    pub simulated_time: f64,
    /// Last step size (s).
    pub last_dt: f64,
    /// Viscous time `H²/ν` (s).
    pub viscous_time: f64,
    /// Stability limit `h²/(6ν)` of an explicit viscous step (s), for comparison.
    pub explicit_dt_limit: f64,
    /// Steps an explicit viscous scheme would need at its stability limit to reach the same
    /// tolerance: `ln(1/tol) τ₁ / (h²/(6ν))`, with `τ₁ = 1/(π²ν(H⁻² + W⁻²))` the decay time
    /// of the slowest duct mode.
    pub explicit_steps_estimate: f64,
    /// Relative change of Q over the last step.
    pub last_relative_change: f64,
    /// Flow rate at mid-length (m³/s).
    pub flow_rate: f64,
    /// Series solution (White eq 3-48, REFERENCES.md C1) (m³/s).
    pub reference_flow_rate: f64,
    /// Mean iterations per step of the pressure solve.
    pub pressure_iterations: f64,
    /// Mean iterations per step of the momentum solves (u, v, w summed).
    pub velocity_iterations: f64,
    /// [`FluidSolver::memory_bytes`] / cells.
    pub bytes_per_cell: f64,
    /// Linear solvers in use (u, v, w, pressure).
    pub solver_names: [&'static str; 4],
}

impl MicrochannelFigures {
    /// `(Q − Q_ref) / Q_ref`.
    pub fn relative_error(&self) -> f64 {
        (self.flow_rate - self.reference_flow_rate) / self.reference_flow_rate
    }
}

/// Builds the microchannel solver.
pub fn microchannel_solver(cfg: &MicrochannelConfig) -> Result<FluidSolver, FluidError> {
    let grid = Grid::fit(
        DVec3::ZERO,
        DVec3::new(cfg.length, cfg.height, cfg.width),
        cfg.spacing,
    )?;
    let mut fluid = FluidProperties::new(cfg.density, cfg.nu);
    let bc = match cfg.drive {
        ChannelDrive::PressureDrop => BoundaryConditions::walls()
            .with(
                BoxFace::XMin,
                FaceBc::Pressure {
                    pressure: cfg.pressure_gradient * cfg.length,
                },
            )
            .with(BoxFace::XMax, FaceBc::Pressure { pressure: 0.0 }),
        ChannelDrive::BodyForce => {
            fluid.body_acceleration = DVec3::new(cfg.pressure_gradient / cfg.density, 0.0, 0.0);
            BoundaryConditions::walls().periodic(0)
        }
    };
    let mut num = Numerics {
        advection: cfg.advection,
        dt_max: cfg.dt_max,
        ..Numerics::default()
    };
    num.solvers.velocity = cfg.solver;
    num.solvers.pressure = cfg.solver;
    FluidSolver::builder()
        .grid(grid)
        .fluid(fluid)
        .boundary_conditions(bc)
        .numerics(num)
        .build()
}

/// Runs the microchannel from rest to steady state on a pool of `threads` threads with
/// [`FluidSolver::advance_adaptive`] (Δt = min(dt_max, CFL-stable step)). Errors with
/// [`FluidError::InvalidParameter`] on `max_steps` if it is not steady by then.
pub fn run_microchannel(
    cfg: &MicrochannelConfig,
    threads: usize,
) -> Result<MicrochannelFigures, BenchError> {
    in_pool(threads, || -> Result<_, BenchError> {
        let t0 = Instant::now();
        let mut s = microchannel_solver(cfg)?;
        let build_seconds = t0.elapsed().as_secs_f64();
        let x_mid = 0.5 * cfg.length;
        let t1 = Instant::now();
        let mut q_old = s.flow_rate(0, x_mid)?;
        let mut steps = 0;
        let mut change = f64::INFINITY;
        let mut last_dt = 0.0;
        let (mut pit, mut vit) = (0usize, 0usize);
        while steps < cfg.max_steps {
            last_dt = s.advance_adaptive(&[])?;
            steps += 1;
            let st = s.last_stats();
            pit += st.pressure.iterations;
            vit += st.velocity.iter().map(|v| v.iterations).sum::<usize>();
            let q = s.flow_rate(0, x_mid)?;
            change = ((q - q_old) / q).abs();
            q_old = q;
            if change < cfg.steady_tolerance {
                break;
            }
        }
        let step_seconds = t1.elapsed().as_secs_f64();
        if !(change < cfg.steady_tolerance) {
            return Err(FluidError::InvalidParameter {
                field: "microchannel.max_steps",
                value: cfg.max_steps.to_string(),
                reason: "flow rate not steady to the tolerance within this many steps",
            }
            .into());
        }
        let a = 0.5 * cfg.height.min(cfg.width);
        let b = 0.5 * cfg.height.max(cfg.width);
        let cells = s.grid().n_cells();
        Ok(MicrochannelFigures {
            cells,
            cells_across: (cfg.height / cfg.spacing).round() as usize,
            steps,
            threads,
            build_seconds,
            step_seconds,
            simulated_time: s.time(),
            last_dt,
            viscous_time: cfg.height * cfg.height / cfg.nu,
            explicit_dt_limit: cfg.spacing * cfg.spacing / (6.0 * cfg.nu),
            explicit_steps_estimate: {
                let pi2 = std::f64::consts::PI.powi(2);
                let tau1 = 1.0 / (pi2 * cfg.nu * (cfg.height.powi(-2) + cfg.width.powi(-2)));
                (1.0 / cfg.steady_tolerance).ln() * tau1 * 6.0 * cfg.nu / cfg.spacing.powi(2)
            },
            last_relative_change: change,
            flow_rate: q_old,
            reference_flow_rate: duct_flow_rate(a, b, cfg.pressure_gradient, cfg.density * cfg.nu),
            pressure_iterations: pit as f64 / steps as f64,
            velocity_iterations: vit as f64 / steps as f64,
            bytes_per_cell: s.memory_bytes() as f64 / cells as f64,
            solver_names: s.solver_names(),
        })
    })?
}

/// Checks of a microchannel run: flow rate within 1 % of the series solution (REFERENCES.md
/// C1) and steady state reached within `max_steps` steps (the implicit scheme's payoff: an
/// explicit viscous step would need `simulated_time / explicit_dt_limit` steps).
pub fn microchannel_checks(case: &str, fig: &MicrochannelFigures, max_steps: usize) -> Vec<Check> {
    vec![
        Check::new(
            case,
            "flow rate Q vs series (m³/s)",
            fig.reference_flow_rate,
            fig.flow_rate,
            Tolerance::Relative(0.01),
        ),
        Check::new(
            case,
            "steps to steady state (|ΔQ/Q| < 1e-4)",
            max_steps as f64,
            fig.steps as f64,
            Tolerance::AtMost,
        ),
    ]
}
