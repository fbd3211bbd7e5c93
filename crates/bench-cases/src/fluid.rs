//! Performance cases of issue #3 as plain functions returning figures, shared by fluid-ib's
//! criterion benches (`crates/fluid-ib/benches/`), the smoke tests `tests/fluid.rs` and
//! `cargo xtask bench fluid`.
//!
//! * [`run_cavity3d`]: the OpenFOAM anchor `anchors/openfoam/cavity3d` (DESIGN §6) — 3D
//!   lid-driven cavity, cube of edge 0.1 m, ν = 0.01 m²/s, lid `(1, 0, 0)` on `y = max`,
//!   Re = 10, Δt = 1 ms, 100 steps — on a rayon pool of a given size: cell-steps per second,
//!   memory per cell, solver iterations and the continuity error after the projection.
//! * [`cavity3d_vs_icofoam`]: centreline velocity profiles at t = 0.1 s against icoFoam's
//!   `0.1/U` ([`read_foam_vector_field`]), max |Δ| / U_lid ≤ 1 % (issue #3).
//! * [`read_icofoam_log`]: icoFoam's own figures (CPU time, iterations, continuity error)
//!   from its log, for the ratio at equal footing (CPU time: little affected by other load).
//! * [`run_microchannel`]: a 20 µm × 40 µm duct at h = 0.5 µm driven by a pressure drop or a
//!   body force, run to steady state (flow rate changing by < 1e-4 per step) with the
//!   implicit viscous step at large Δt; flow rate against the series solution
//!   (REFERENCES.md C1, [`fluid_ib::duct_flow_rate`]).
//!
//! Pressure tolerance. Ours ([`fluid_ib::SolverOptions::pressure_tolerance`]) bounds the
//! Euclidean residual of the pressure-increment equation relative to its right-hand side,
//! `‖b − Aδp‖₂ ≤ tol ‖b‖₂`. OpenFOAM's PCG `tolerance` bounds the *normalised* residual
//! `Σ|b − Ap| / (Σ|Ap − A p̄| + Σ|b − A p̄|)` of the full-pressure equation (`p̄` the mean of
//! the initial guess; for a pure-Neumann Laplacian `A p̄ = 0`, so the denominator is
//! `≈ 2 Σ|b|`). The two right-hand sides differ (increment vs full pressure), so the
//! comparable outcome is the continuity error left after the projection, which both codes
//! report in the same form: [`CavityFigures::continuity_error`] is icoFoam's
//! "time step continuity errors : sum local" (`Δt · ⟨|∇·u|⟩_V`).

// As in fluid-ib: stencil-style loops index several arrays with the same index; NaN-aware
// negated comparisons (`!(x <= tol)`) are deliberate so that a NaN fails the check.
#![allow(clippy::needless_range_loop, clippy::neg_cmp_op_on_partial_ord)]

use std::path::Path;
use std::time::Instant;

use glam::DVec3;
use validation::{Check, Tolerance};

use fluid_ib::{
    BoundaryConditions, BoxFace, FaceBc, FluidError, FluidProperties, FluidSolver, Grid, Numerics,
    SolverKind, SolverOptions, TimeScheme, duct_flow_rate,
};

/// Edge of the anchor cavity (m), `anchors/openfoam/cavity3d/system/blockMeshDict`.
pub const CAVITY_LENGTH: f64 = 0.1;
/// Kinematic viscosity of the anchor cavity (m²/s), `constant/transportProperties`.
pub const CAVITY_NU: f64 = 0.01;
/// Lid speed of the anchor cavity (m/s), `0/U` (Re = U L / ν = 10).
pub const LID_SPEED: f64 = 1.0;

/// Errors of the bench cases: a solver error, a thread pool that cannot be built, or an
/// OpenFOAM field file that cannot be read.
#[derive(Debug, thiserror::Error)]
pub enum BenchError {
    /// The case's geometry is invalid.
    #[error("bench geometry: {0}")]
    Geometry(String),
    /// The fluid solver rejected the case or failed.
    #[error(transparent)]
    Fluid(#[from] FluidError),
    /// The rayon pool could not be built.
    #[error("bench: rayon thread pool of {threads} threads: {reason}")]
    ThreadPool {
        /// Requested number of threads.
        threads: usize,
        /// The pool builder's message.
        reason: String,
    },
    /// An OpenFOAM file (field or log) could not be read or parsed.
    #[error("OpenFOAM file `{path}`: {reason}")]
    FoamFile {
        /// The file (or `"<text>"` for in-memory input).
        path: String,
        /// What is wrong.
        reason: String,
    },
}

/// Runs `f` on a fresh rayon pool of `threads` threads (1 = sequential kernels).
pub fn in_pool<T: Send>(threads: usize, f: impl FnOnce() -> T + Send) -> Result<T, BenchError> {
    if threads == 0 {
        return Err(BenchError::ThreadPool {
            threads,
            reason: "must be ≥ 1".into(),
        });
    }
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(threads)
        .build()
        .map_err(|e| BenchError::ThreadPool {
            threads,
            reason: e.to_string(),
        })?;
    Ok(pool.install(f))
}

/// Resident set size of this process (bytes) from `/proc/self/status` (`None` off Linux).
pub fn resident_bytes() -> Option<usize> {
    let s = std::fs::read_to_string("/proc/self/status").ok()?;
    let line = s.lines().find(|l| l.starts_with("VmRSS:"))?;
    let kb: usize = line.split_whitespace().nth(1)?.parse().ok()?;
    Some(kb * 1024)
}

/// CPU time (user + system, all threads) of this process so far, s, from `/proc/self/stat`
/// (clock ticks of 1/100 s; `None` off Linux). Unlike wall time it is little affected by
/// other processes competing for the cores.
pub fn process_cpu_seconds() -> Option<f64> {
    let s = std::fs::read_to_string("/proc/self/stat").ok()?;
    let rest = s.rsplit(')').next()?;
    let f: Vec<&str> = rest.split_whitespace().collect();
    let ticks = f.get(11)?.parse::<f64>().ok()? + f.get(12)?.parse::<f64>().ok()?;
    Some(ticks / 100.0)
}

/// Volume-weighted mean of `|∇·u|` over the fluid cells (1/s), from the face velocities.
pub fn mean_abs_divergence(s: &FluidSolver) -> f64 {
    let g = *s.grid();
    let [nx, ny, nz] = g.cells;
    let dims: [[usize; 3]; 3] = [s.velocity_dims(0), s.velocity_dims(1), s.velocity_dims(2)];
    let vel = [s.velocity(0), s.velocity(1), s.velocity(2)];
    let mut sum = 0.0;
    let mut count = 0usize;
    for k in 0..nz {
        for j in 0..ny {
            for i in 0..nx {
                let cell = i + nx * (j + ny * k);
                if !s.cell_is_fluid(cell) {
                    continue;
                }
                let mut div = 0.0;
                for c in 0..3 {
                    let m = dims[c];
                    let lo = [i, j, k];
                    let mut hi = lo;
                    hi[c] += 1;
                    if hi[c] == m[c] {
                        hi[c] = 0; // periodic axis: n_c faces stored
                    }
                    let id = |p: [usize; 3]| p[0] + m[0] * (p[1] + m[1] * p[2]);
                    div += vel[c][id(hi)] - vel[c][id(lo)];
                }
                sum += div.abs();
                count += 1;
            }
        }
    }
    if count == 0 {
        0.0
    } else {
        sum / (count as f64 * g.spacing)
    }
}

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
/// between two profile sets of equal size, as checks against the issue's 1 % target.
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

/// Parses the `internalField` of an OpenFOAM ascii `volVectorField` (`nonuniform
/// List<vector> N ( (x y z) … )` or `uniform (x y z)`, the latter expanded to `cells`
/// entries); `origin` names the source in errors.
pub fn parse_foam_vector_field(
    text: &str,
    cells: usize,
    origin: &str,
) -> Result<Vec<DVec3>, BenchError> {
    let err = |reason: String| BenchError::FoamFile {
        path: origin.to_string(),
        reason,
    };
    let start = text
        .find("internalField")
        .ok_or_else(|| err("no `internalField` entry".into()))?;
    let rest = &text[start + "internalField".len()..];
    let rest = rest.trim_start();
    let num = |s: &str| -> Result<f64, BenchError> {
        s.parse::<f64>()
            .map_err(|_| err(format!("`{s}` is not a number")))
    };
    let vec3 = |s: &str| -> Result<DVec3, BenchError> {
        let parts: Vec<&str> = s.split_whitespace().collect();
        if parts.len() != 3 {
            return Err(err(format!("`({s})` is not a 3-vector")));
        }
        Ok(DVec3::new(num(parts[0])?, num(parts[1])?, num(parts[2])?))
    };
    if let Some(r) = rest.strip_prefix("uniform") {
        let (a, b) = (r.find('('), r.find(')'));
        let (Some(a), Some(b)) = (a, b) else {
            return Err(err("malformed `uniform` value".into()));
        };
        let v = vec3(&r[a + 1..b])?;
        return Ok(vec![v; cells]);
    }
    let r = rest
        .strip_prefix("nonuniform")
        .ok_or_else(|| err("internalField is neither `uniform` nor `nonuniform`".into()))?
        .trim_start();
    let r = r
        .strip_prefix("List<vector>")
        .ok_or_else(|| err("expected `List<vector>` (is this a vector field?)".into()))?
        .trim_start();
    let open = r
        .find('(')
        .ok_or_else(|| err("no opening `(` of the list".into()))?;
    let count: usize = r[..open].trim().parse().map_err(|_| {
        err(format!(
            "list size `{}` is not an integer",
            r[..open].trim()
        ))
    })?;
    if count != cells {
        return Err(err(format!(
            "list has {count} entries, the grid has {cells} cells"
        )));
    }
    let mut out = Vec::with_capacity(count);
    let mut body = &r[open + 1..];
    while out.len() < count {
        let a = body
            .find('(')
            .ok_or_else(|| err(format!("list ends after {} of {count} vectors", out.len())))?;
        let b = body[a..]
            .find(')')
            .ok_or_else(|| err(format!("unterminated vector {}", out.len())))?
            + a;
        out.push(vec3(&body[a + 1..b])?);
        body = &body[b + 1..];
    }
    if let Some(v) = out.iter().find(|v| !v.is_finite()) {
        return Err(err(format!("non-finite vector {v:?}")));
    }
    Ok(out)
}

/// Reads an OpenFOAM ascii `volVectorField` file (e.g. icoFoam's `0.1/U`) with `cells`
/// cells; see [`parse_foam_vector_field`].
pub fn read_foam_vector_field(path: &Path, cells: usize) -> Result<Vec<DVec3>, BenchError> {
    let text = std::fs::read_to_string(path).map_err(|e| BenchError::FoamFile {
        path: path.display().to_string(),
        reason: e.to_string(),
    })?;
    parse_foam_vector_field(&text, cells, &path.display().to_string())
}

/// Figures parsed from an icoFoam log (`log.icoFoam` of the anchor run).
#[derive(Debug, Clone, PartialEq)]
pub struct IcoFoamLog {
    /// Time steps (`Time = …` lines).
    pub steps: usize,
    /// Last `ExecutionTime` (s): OpenFOAM's `elapsedCpuTime`, the process CPU time, little
    /// affected by other load on the machine.
    pub cpu_seconds: f64,
    /// Last `ClockTime` (s, whole seconds): wall time.
    pub clock_seconds: f64,
    /// Mean PCG iterations per step, summed over the PISO correctors.
    pub pressure_iterations: f64,
    /// Mean smoothSolver iterations per step, summed over Ux, Uy, Uz.
    pub velocity_iterations: f64,
    /// Last "time step continuity errors : sum local" (`Δt ⟨|∇·φ|⟩_V`).
    pub continuity_error: f64,
}

/// Parses an icoFoam log; `origin` names the source in errors.
pub fn parse_icofoam_log(text: &str, origin: &str) -> Result<IcoFoamLog, BenchError> {
    let err = |reason: String| BenchError::FoamFile {
        path: origin.to_string(),
        reason,
    };
    let after = |line: &str, key: &str| -> Option<f64> {
        let rest = &line[line.find(key)? + key.len()..];
        rest.trim_start()
            .split(|c: char| c.is_whitespace() || c == ',')
            .next()?
            .parse()
            .ok()
    };
    let mut log = IcoFoamLog {
        steps: 0,
        cpu_seconds: f64::NAN,
        clock_seconds: f64::NAN,
        pressure_iterations: 0.0,
        velocity_iterations: 0.0,
        continuity_error: f64::NAN,
    };
    for line in text.lines() {
        if line.starts_with("Time = ") {
            log.steps += 1;
        } else if line.starts_with("ExecutionTime") {
            log.cpu_seconds = after(line, "ExecutionTime =").unwrap_or(f64::NAN);
            log.clock_seconds = after(line, "ClockTime =").unwrap_or(f64::NAN);
        } else if line.contains("Solving for p,") {
            log.pressure_iterations += after(line, "No Iterations").unwrap_or(f64::NAN);
        } else if line.contains("Solving for U") {
            log.velocity_iterations += after(line, "No Iterations").unwrap_or(f64::NAN);
        } else if line.contains("continuity errors") {
            log.continuity_error = after(line, "sum local =").unwrap_or(f64::NAN);
        }
    }
    if log.steps == 0 || !log.cpu_seconds.is_finite() {
        return Err(err(
            "no `Time =` steps with an `ExecutionTime` (not an icoFoam log?)".into(),
        ));
    }
    log.pressure_iterations /= log.steps as f64;
    log.velocity_iterations /= log.steps as f64;
    Ok(log)
}

/// Reads an icoFoam log file; see [`parse_icofoam_log`].
pub fn read_icofoam_log(path: &Path) -> Result<IcoFoamLog, BenchError> {
    let text = std::fs::read_to_string(path).map_err(|e| BenchError::FoamFile {
        path: path.display().to_string(),
        reason: e.to_string(),
    })?;
    parse_icofoam_log(&text, &path.display().to_string())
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
