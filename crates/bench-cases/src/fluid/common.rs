//! What every fluid bench case uses: the error type, a rayon pool of a given size, the
//! process's resident set and CPU time, and the continuity error of a solution.

use fluid_ib::{FluidError, FluidSolver};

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
