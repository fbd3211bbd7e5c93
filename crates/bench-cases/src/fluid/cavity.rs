//! The OpenFOAM anchor: the 3D lid-driven cavity, its run, centreline profiles and the
//! comparison with icoFoam.

use std::path::Path;
use std::time::Instant;

use glam::DVec3;
use validation::{Check, Tolerance};

use fluid_ib::{
    BoundaryConditions, BoxFace, FaceBc, FluidError, FluidProperties, FluidSolver, Grid, Numerics,
    SolverOptions, TimeScheme,
};

use super::common::{
    BenchError, in_pool, mean_abs_divergence, process_cpu_seconds, resident_bytes,
};
use super::foam::read_foam_vector_field;

/// Edge of the anchor cavity (m), `anchors/openfoam/cavity3d/system/blockMeshDict`.
pub const CAVITY_LENGTH: f64 = 0.1;
/// Kinematic viscosity of the anchor cavity (m²/s), `constant/transportProperties`.
pub const CAVITY_NU: f64 = 0.01;
/// Lid speed of the anchor cavity (m/s), `0/U` (Re = U L / ν = 10).
pub const LID_SPEED: f64 = 1.0;

/// Settings of the lid-driven cavity case (the anchor: [`CavityConfig::anchor`]).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CavityConfig {
    /// Cells per edge.
    pub n: usize,
    /// Time steps.
    pub steps: usize,
    /// Step size (s).
    pub dt: f64,
    /// Viscous time scheme.
    pub time_scheme: TimeScheme,
    /// Linear solvers and tolerances (see the module doc for the meaning of
    /// `pressure_tolerance` relative to OpenFOAM's).
    pub solvers: SolverOptions,
}

impl CavityConfig {
    /// The anchor deck: 64³, Δt = 1 ms, 100 steps, BDF2, pressure tolerance 1e-6, momentum
    /// tolerance 1e-5 (icoFoam's U tolerance), solvers chosen by size.
    pub fn anchor() -> Self {
        Self {
            n: 64,
            steps: 100,
            dt: 1e-3,
            time_scheme: TimeScheme::Bdf2,
            solvers: SolverOptions {
                pressure_tolerance: 1e-6,
                velocity_tolerance: 1e-5,
                ..SolverOptions::default()
            },
        }
    }
}

/// Builds the anchor cavity (walls on all faces, lid `(U, 0, 0)` on `y = max`) at `cfg.n`
/// cells per edge.
pub fn cavity3d_solver(cfg: &CavityConfig) -> Result<FluidSolver, FluidError> {
    let grid = Grid::new(DVec3::ZERO, [cfg.n; 3], CAVITY_LENGTH / cfg.n as f64)?;
    let bc = BoundaryConditions::walls().with(
        BoxFace::YMax,
        FaceBc::MovingWall {
            velocity: DVec3::new(LID_SPEED, 0.0, 0.0),
        },
    );
    let num = Numerics {
        time_scheme: cfg.time_scheme,
        solvers: cfg.solvers,
        ..Numerics::default()
    };
    FluidSolver::builder()
        .grid(grid)
        // icoFoam works with kinematic pressure: ρ = 1.
        .fluid(FluidProperties::new(1.0, CAVITY_NU))
        .boundary_conditions(bc)
        .numerics(num)
        .build()
}

/// Figures of one cavity run.
#[derive(Debug, Clone, PartialEq)]
pub struct CavityFigures {
    /// Cells.
    pub cells: usize,
    /// Steps run.
    pub steps: usize,
    /// Threads of the rayon pool.
    pub threads: usize,
    /// Wall time of building the solver (assembly, factorisation / hierarchies), s.
    pub build_seconds: f64,
    /// Wall time of the steps, s.
    pub step_seconds: f64,
    /// CPU time of the steps (all threads), s (`None` off Linux).
    pub step_cpu_seconds: Option<f64>,
    /// `cells · steps / step_seconds`.
    pub cell_steps_per_second: f64,
    /// [`FluidSolver::memory_bytes`] (fields, operators, solver hierarchies).
    pub memory_bytes: usize,
    /// `memory_bytes / cells`.
    pub bytes_per_cell: f64,
    /// Growth of the resident set over building and running, bytes (`None` off Linux).
    pub rss_delta_bytes: Option<i64>,
    /// Mean iterations per step of the u, v, w solves.
    pub velocity_iterations: [f64; 3],
    /// Mean iterations per step of the pressure solve.
    pub pressure_iterations: f64,
    /// Largest final relative residual of the pressure solve over the run.
    pub pressure_residual_max: f64,
    /// Max |∇·u| after the last projection (1/s).
    pub max_divergence: f64,
    /// `Δt · ⟨|∇·u|⟩_V` after the last projection: icoFoam's "sum local" continuity error.
    pub continuity_error: f64,
    /// Linear solvers in use (u, v, w, pressure).
    pub solver_names: [&'static str; 4],
}

/// Builds and runs the cavity on a rayon pool of `threads` threads; returns the solver at
/// the final time and the figures (only the steps are timed).
pub fn run_cavity3d(
    cfg: &CavityConfig,
    threads: usize,
) -> Result<(FluidSolver, CavityFigures), BenchError> {
    in_pool(threads, || -> Result<_, BenchError> {
        let rss0 = resident_bytes();
        let t0 = Instant::now();
        let mut s = cavity3d_solver(cfg)?;
        let build_seconds = t0.elapsed().as_secs_f64();
        let mut vit = [0usize; 3];
        let mut pit = 0usize;
        let mut pres: f64 = 0.0;
        let c1 = process_cpu_seconds();
        let t1 = Instant::now();
        for _ in 0..cfg.steps {
            s.advance(cfg.dt, &[])?;
            let st = s.last_stats();
            for c in 0..3 {
                vit[c] += st.velocity[c].iterations;
            }
            pit += st.pressure.iterations;
            pres = pres.max(st.pressure.final_residual);
        }
        let step_seconds = t1.elapsed().as_secs_f64();
        let step_cpu_seconds = process_cpu_seconds().zip(c1).map(|(b, a)| b - a);
        let rss1 = resident_bytes();
        let cells = s.grid().n_cells();
        let steps = cfg.steps.max(1) as f64;
        let memory_bytes = s.memory_bytes();
        let fig = CavityFigures {
            cells,
            steps: cfg.steps,
            threads,
            build_seconds,
            step_seconds,
            step_cpu_seconds,
            cell_steps_per_second: (cells * cfg.steps) as f64 / step_seconds,
            memory_bytes,
            bytes_per_cell: memory_bytes as f64 / cells as f64,
            rss_delta_bytes: rss0.zip(rss1).map(|(a, b)| b as i64 - a as i64),
            velocity_iterations: vit.map(|v| v as f64 / steps),
            pressure_iterations: pit as f64 / steps,
            pressure_residual_max: pres,
            max_divergence: s.last_stats().max_divergence,
            continuity_error: cfg.dt * mean_abs_divergence(&s),
            solver_names: s.solver_names(),
        };
        Ok((s, fig))
    })?
}

/// Velocity profiles through the cavity centre: `u(y)` on the vertical centreline
/// `x = z = L/2` and `v(x)` on the horizontal centreline `y = z = L/2`.
#[derive(Debug, Clone, PartialEq)]
pub struct CentrelineProfiles {
    /// Cell-centre heights `(j + ½) h` (m).
    pub y: Vec<f64>,
    /// `u` at `(L/2, y, L/2)` (m/s).
    pub u: Vec<f64>,
    /// Cell-centre abscissae `(i + ½) h` (m).
    pub x: Vec<f64>,
    /// `v` at `(x, L/2, L/2)` (m/s).
    pub v: Vec<f64>,
}

/// Centreline profiles from cell-centred velocities of an `n³` cube of edge `length`
/// (x fastest, then y, then z — our [`FluidSolver::cell_velocities`] and OpenFOAM's
/// blockMesh order alike). For even `n` the centreline runs along cell edges and the value
/// is the mean of the four adjacent cells (linear interpolation); for odd `n` it is the
/// middle cell.
pub fn centreline_profiles(cells: &[DVec3], n: usize, length: f64) -> CentrelineProfiles {
    let h = length / n as f64;
    let mid: Vec<usize> = if n % 2 == 0 {
        vec![n / 2 - 1, n / 2]
    } else {
        vec![n / 2]
    };
    let w = 1.0 / (mid.len() * mid.len()) as f64;
    let at = |i: usize, j: usize, k: usize| cells[i + n * (j + n * k)];
    let mut p = CentrelineProfiles {
        y: Vec::with_capacity(n),
        u: Vec::with_capacity(n),
        x: Vec::with_capacity(n),
        v: Vec::with_capacity(n),
    };
    for m in 0..n {
        let c = (m as f64 + 0.5) * h;
        let mut u = 0.0;
        let mut v = 0.0;
        for &a in &mid {
            for &b in &mid {
                u += w * at(a, m, b).x;
                v += w * at(m, a, b).y;
            }
        }
        p.y.push(c);
        p.u.push(u);
        p.x.push(c);
        p.v.push(v);
    }
    p
}

/// Max |Δu| / U_lid along the vertical and max |Δv| / U_lid along the horizontal centreline
/// between two profile sets of equal size, as checks against the 1 % target.
pub fn compare_profiles(
    case: &str,
    ours: &CentrelineProfiles,
    reference: &CentrelineProfiles,
    lid_speed: f64,
) -> Vec<Check> {
    let maxdiff = |a: &[f64], b: &[f64]| -> f64 {
        if a.len() != b.len() || a.is_empty() {
            return f64::NAN;
        }
        a.iter()
            .zip(b)
            .map(|(p, q)| (p - q).abs())
            .fold(
                0.0,
                |m: f64, d| if d.is_nan() { f64::NAN } else { m.max(d) },
            )
            / lid_speed
    };
    vec![
        Check::new(
            case,
            "max |Δu| / U_lid on the vertical centreline x = z = L/2",
            0.0,
            maxdiff(&ours.u, &reference.u),
            Tolerance::Absolute(0.01),
        ),
        Check::new(
            case,
            "max |Δv| / U_lid on the horizontal centreline y = z = L/2",
            0.0,
            maxdiff(&ours.v, &reference.v),
            Tolerance::Absolute(0.01),
        ),
    ]
}

/// Issue #3 agreement check: runs the anchor cavity ([`CavityConfig::anchor`], current
/// rayon pool size) to t = 0.1 s and compares the centreline profiles with icoFoam's field
/// at the same time (`u_file`, e.g. `<case>/0.1/U`): max |Δu| and |Δv| ≤ 1 % of the lid
/// speed. A file or solver failure is reported as a failing row.
pub fn cavity3d_vs_icofoam(u_file: &Path) -> Vec<Check> {
    let case = "cavity3d 64³ Re = 10 vs icoFoam (t = 0.1 s)";
    let cfg = CavityConfig::anchor();
    let fail = |why: String| {
        vec![Check::new(
            case,
            format!("failed: {why}"),
            0.0,
            f64::NAN,
            Tolerance::Absolute(0.01),
        )]
    };
    let foam = match read_foam_vector_field(u_file, cfg.n * cfg.n * cfg.n) {
        Ok(f) => f,
        Err(e) => return fail(e.to_string()),
    };
    let threads = rayon::current_num_threads();
    let s = match run_cavity3d(&cfg, threads) {
        Ok((s, _)) => s,
        Err(e) => return fail(e.to_string()),
    };
    compare_profiles(
        case,
        &centreline_profiles(&s.cell_velocities(), cfg.n, CAVITY_LENGTH),
        &centreline_profiles(&foam, cfg.n, CAVITY_LENGTH),
        LID_SPEED,
    )
}
