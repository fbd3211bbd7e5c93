//! The pore channel of issue #13: a constricted channel in the coupled runs' regime, with
//! optional moving spheres.

use std::time::Instant;

use glam::DVec3;

use fluid_ib::{
    BoundaryConditions, BoxFace, FaceBc, FluidProperties, FluidSolver, Grid, Numerics,
    SolverOptions,
};

use super::common::{BenchError, in_pool, process_cpu_seconds};

/// Settings of the pore-channel case of issue #13 ([`PoreConfig::issue`]): the regime of the
/// coupled runs — a constricted microchannel at low Re, CFL-limited steps with ν Δt / h² in
/// the hundreds, static walls cutting cells and (optionally) immersed spheres moving every step.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PoreConfig {
    /// The channel and its throat ([`geometry::Geometry::constricted_channel`]): inlet at
    /// x = 0, outlet at x = `length`, `|y| ≤ width / 2`, `0 ≤ z ≤ height`.
    pub channel: geometry::ConstrictionSpec,
    /// Grid spacing (m).
    pub spacing: f64,
    /// Kinematic viscosity (m²/s).
    pub nu: f64,
    /// Density (kg/m³).
    pub density: f64,
    /// Pressure drop inlet → outlet (Pa).
    pub pressure_drop: f64,
    /// CFL target of [`FluidSolver::advance_adaptive`] (eq 10).
    pub cfl: f64,
    /// Cap of the step (s), which limits only the first steps from rest.
    pub dt_max: f64,
    /// Immersed spheres (a straight rod, 0 for the static channel).
    pub spheres: usize,
    /// Sphere diameter (m).
    pub sphere_diameter: f64,
    /// Sphere velocity (m/s): every step the rod translates by `velocity · Δt`.
    pub sphere_velocity: DVec3,
    /// Steps run before the timed ones (the flow develops; with spheres they move too).
    pub warmup_steps: usize,
    /// Timed steps.
    pub steps: usize,
    /// Linear solvers and tolerances.
    pub solvers: SolverOptions,
}

impl PoreConfig {
    /// The issue's channel: 60 × 20 × 20 µm at h = 0.5 µm (120 × 40 × 40 = 192k cells), an
    /// 8 µm throat 4 µm long with 6 µm ramps at mid-length, water, Δp = 9 Pa (mean speed
    /// ≈ 0.9 mm/s, Re ≈ 0.02), CFL 0.5 (Δt ≈ 5e-5 s, ν Δt / h² ≈ 200); six spheres of
    /// d = 3 µm in a rod oblique to the flow upstream of the throat, translating at 0.5 mm/s
    /// (`spheres = 0` for the static channel); 20 warm-up and 20 timed steps; default solvers.
    pub fn issue(spheres: usize) -> Self {
        Self {
            channel: geometry::ConstrictionSpec {
                length: 60e-6,
                width: 20e-6,
                height: 20e-6,
                throat_width: 8e-6,
                throat_length: 4e-6,
                taper_length: 6e-6,
                throat_x: 30e-6,
            },
            spacing: 0.5e-6,
            nu: 1e-6,
            density: 1000.0,
            pressure_drop: 9.0,
            cfl: 0.5,
            dt_max: 1e-4,
            spheres,
            sphere_diameter: 3e-6,
            sphere_velocity: DVec3::new(5e-4, 0.0, 0.0),
            warmup_steps: 20,
            steps: 20,
            solvers: SolverOptions::default(),
        }
    }

    /// [`PoreConfig::issue`] at about 4× the cells: the same channel at h = 0.3125 µm
    /// (192 × 64 × 64 = 786k cells, 4.1×), so Δt at CFL 0.5 is ~1.6× smaller and
    /// ν Δt / h² ~1.6× larger; the same spheres, warm-up and timed steps.
    pub fn issue_4x(spheres: usize) -> Self {
        Self {
            spacing: 0.3125e-6,
            ..Self::issue(spheres)
        }
    }

    /// The walls of [`PoreConfig::channel`].
    pub fn geometry(&self) -> Result<geometry::Geometry, geometry::GeometryError> {
        geometry::Geometry::constricted_channel(&self.channel)
    }

    /// The spheres after `t` seconds of motion: a straight rod of touching spheres along
    /// `(1, 1, 0)/√2` centred at `(length/5, 0, height/2)`, translating at `sphere_velocity`.
    pub fn spheres_at(&self, t: f64) -> Vec<fluid_ib::SphereKinematics> {
        let dir = DVec3::new(1.0, 1.0, 0.0).normalize();
        let d = self.sphere_diameter;
        let n = self.spheres;
        let centre = DVec3::new(0.2 * self.channel.length, 0.0, 0.5 * self.channel.height);
        (0..n)
            .map(|i| {
                let s = (i as f64 - 0.5 * (n as f64 - 1.0)) * d;
                fluid_ib::SphereKinematics {
                    position: centre + s * dir + t * self.sphere_velocity,
                    velocity: self.sphere_velocity,
                    angular_velocity: DVec3::ZERO,
                    radius: 0.5 * d,
                }
            })
            .collect()
    }
}

/// Builds the pore-channel solver: box `[0, L] × [−W/2, W/2] × [0, H]`, given pressures on
/// the x faces, walls elsewhere and the constriction's walls as static solids.
pub fn pore_solver(cfg: &PoreConfig) -> Result<FluidSolver, BenchError> {
    let ch = &cfg.channel;
    let walls = cfg
        .geometry()
        .map_err(|e| BenchError::Geometry(e.to_string()))?;
    let lo = DVec3::new(0.0, -0.5 * ch.width, 0.0);
    let hi = DVec3::new(ch.length, 0.5 * ch.width, ch.height);
    let grid = Grid::fit(lo, hi, cfg.spacing)?;
    let bc = BoundaryConditions::walls()
        .with(
            BoxFace::XMin,
            FaceBc::Pressure {
                pressure: cfg.pressure_drop,
            },
        )
        .with(BoxFace::XMax, FaceBc::Pressure { pressure: 0.0 });
    let num = Numerics {
        cfl_target: cfg.cfl,
        dt_max: cfg.dt_max,
        solvers: cfg.solvers,
        ..Numerics::default()
    };
    Ok(FluidSolver::builder()
        .grid(grid)
        .fluid(FluidProperties::new(cfg.density, cfg.nu))
        .boundary_conditions(bc)
        .walls(walls)
        .numerics(num)
        .build()?)
}

/// Figures of one pore-channel run (timed steps only).
#[derive(Debug, Clone, PartialEq)]
pub struct PoreFigures {
    /// Cells.
    pub cells: usize,
    /// Spheres.
    pub spheres: usize,
    /// Timed steps.
    pub steps: usize,
    /// Threads of the rayon pool.
    pub threads: usize,
    /// Wall time of the timed steps, s.
    pub step_seconds: f64,
    /// CPU time of the timed steps (all threads), s (`None` off Linux).
    pub step_cpu_seconds: Option<f64>,
    /// `cells · steps / step_seconds`.
    pub cell_steps_per_second: f64,
    /// Mean step size of the timed steps (s).
    pub dt: f64,
    /// `ν Δt / h²` of the mean step.
    pub viscous_number: f64,
    /// Mean speed through the inlet plane, `Q / (W H)` (m/s).
    pub mean_speed: f64,
    /// Mean iterations per solve of the momentum systems (u, v, w averaged).
    pub velocity_iterations: f64,
    /// Mean iterations per pressure solve.
    pub pressure_iterations: f64,
    /// Geometric mean over the timed steps of the initial relative residual of the momentum
    /// solves (how good the initial guess is).
    pub velocity_initial_residual: f64,
    /// Geometric mean of the initial relative residual of the pressure solves.
    pub pressure_initial_residual: f64,
    /// Phase split of the timed steps.
    pub phases: fluid_ib::PhaseSeconds,
    /// [`FluidSolver::memory_bytes`] / cells.
    pub bytes_per_cell: f64,
    /// Flow rate at the throat after the last step (m³/s), for comparing runs.
    pub flow_rate: f64,
    /// Sum of |F_x| over the spheres after the last step (N), for comparing runs.
    pub sphere_drag: f64,
}

/// Runs the pore channel on a pool of `threads` threads: `warmup_steps` of
/// [`FluidSolver::advance_adaptive`] from rest, then `steps` timed ones (spheres moving every
/// step when there are any).
pub fn run_pore(cfg: &PoreConfig, threads: usize) -> Result<PoreFigures, BenchError> {
    in_pool(threads, || -> Result<_, BenchError> {
        let mut s = pore_solver(cfg)?;
        let mut t_sph = 0.0;
        for _ in 0..cfg.warmup_steps {
            let sph = cfg.spheres_at(t_sph);
            t_sph += s.advance_adaptive(&sph)?;
        }
        s.reset_phase_seconds();
        let (mut vit, mut pit) = (0usize, 0usize);
        let (mut vlog, mut plog) = (0.0, 0.0);
        let mut dt_sum = 0.0;
        let c1 = process_cpu_seconds();
        let t1 = Instant::now();
        for _ in 0..cfg.steps {
            let sph = cfg.spheres_at(t_sph);
            let dt = s.advance_adaptive(&sph)?;
            t_sph += dt;
            dt_sum += dt;
            let st = s.last_stats();
            vit += st.velocity.iter().map(|v| v.iterations).sum::<usize>();
            pit += st.pressure.iterations;
            let ln = |r: f64| r.max(1e-300).ln();
            vlog += st
                .velocity
                .iter()
                .map(|v| ln(v.initial_residual))
                .sum::<f64>()
                / 3.0;
            plog += ln(st.pressure.initial_residual);
        }
        let step_seconds = t1.elapsed().as_secs_f64();
        let step_cpu_seconds = process_cpu_seconds().zip(c1).map(|(b, a)| b - a);
        let cells = s.grid().n_cells();
        let steps = cfg.steps.max(1) as f64;
        let dt = dt_sum / steps;
        let q_in = s.flow_rate(0, 0.0)?;
        Ok(PoreFigures {
            cells,
            spheres: cfg.spheres,
            steps: cfg.steps,
            threads,
            step_seconds,
            step_cpu_seconds,
            cell_steps_per_second: (cells * cfg.steps) as f64 / step_seconds,
            dt,
            viscous_number: cfg.nu * dt / (cfg.spacing * cfg.spacing),
            mean_speed: q_in / (cfg.channel.width * cfg.channel.height),
            velocity_iterations: vit as f64 / (3.0 * steps),
            pressure_iterations: pit as f64 / steps,
            velocity_initial_residual: (vlog / steps).exp(),
            pressure_initial_residual: (plog / steps).exp(),
            phases: *s.phase_seconds(),
            bytes_per_cell: s.memory_bytes() as f64 / cells as f64,
            flow_rate: s.flow_rate(0, cfg.channel.throat_x)?,
            sphere_drag: s.loads().iter().map(|l| l.force.x.abs()).sum(),
        })
    })?
}
