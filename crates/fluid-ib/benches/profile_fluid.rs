//! Profiling driver (not a criterion bench) for `perf record` / `valgrind --tool=callgrind`
//! and quick figures. `RODFLOW_CASE=cavity` (default) runs the anchor cavity
//! (`RODFLOW_N` cells per edge, default 64; `RODFLOW_STEPS`, default 100) and prints the
//! [`fluid_ib::bench_cases::CavityFigures`]; `RODFLOW_CASE=channel` runs the issue's
//! microchannel to steady state. `RODFLOW_THREADS` (default 1) sizes the rayon pool;
//! `RODFLOW_FOAM=<case>/0.1/U` also prints the centreline agreement with icoFoam.

use fluid_ib::bench_cases::{
    CAVITY_LENGTH, CavityConfig, LID_SPEED, MicrochannelConfig, centreline_profiles,
    compare_profiles, read_foam_vector_field, read_icofoam_log, run_cavity3d, run_microchannel,
};
use fluid_ib::{SolverKind, TimeScheme};

fn env<T: std::str::FromStr>(name: &str, default: T) -> T {
    std::env::var(name)
        .ok()
        .and_then(|v| v.parse().ok())
        .unwrap_or(default)
}

fn main() {
    if std::env::args().any(|a| a == "--list" || a == "--test") {
        return;
    }
    let threads: usize = env("RODFLOW_THREADS", 1);
    let case: String = env("RODFLOW_CASE", "cavity".to_string());
    if case == "channel" {
        let mut cfg = MicrochannelConfig::issue();
        cfg.advection = env("RODFLOW_ADVECTION", 1) == 1;
        cfg.dt_max = env("RODFLOW_DT_MAX", cfg.dt_max);
        cfg.length = env("RODFLOW_LENGTH", cfg.length);
        let f = run_microchannel(&cfg, threads).expect("microchannel");
        println!("{f:?}");
        println!(
            "Q error {:.4e}; explicit-viscosity steps for the same simulated time: {:.3e}",
            f.relative_error(),
            f.simulated_time / f.explicit_dt_limit
        );
        return;
    }
    let mut cfg = CavityConfig::anchor();
    cfg.n = env("RODFLOW_N", cfg.n);
    cfg.steps = env("RODFLOW_STEPS", cfg.steps);
    let o = &mut cfg.solvers;
    o.pressure_tolerance = env("RODFLOW_PTOL", o.pressure_tolerance);
    o.velocity_tolerance = env("RODFLOW_VTOL", o.velocity_tolerance);
    o.smoothing_sweeps = env("RODFLOW_SWEEPS", o.smoothing_sweeps);
    o.coarse_max_unknowns = env("RODFLOW_COARSE", o.coarse_max_unknowns);
    if env("RODFLOW_BE", 0) == 1 {
        cfg.time_scheme = TimeScheme::BackwardEuler;
    }
    let kind = |v: &str| match env(v, "auto".to_string()).as_str() {
        "mg" => SolverKind::Multigrid,
        "pcg" => SolverKind::MgPcg,
        "direct" => SolverKind::Direct,
        _ => SolverKind::Auto,
    };
    cfg.solvers.velocity = kind("RODFLOW_VSOLVER");
    cfg.solvers.pressure = kind("RODFLOW_PSOLVER");
    let (s, f) = run_cavity3d(&cfg, threads).expect("cavity");
    println!("{cfg:?}");
    println!("{f:?}");
    if let Ok(path) = std::env::var("RODFLOW_FOAMLOG") {
        let log = read_icofoam_log(path.as_ref()).expect("icoFoam log");
        println!("{log:?}");
        let ico = (f.cells * log.steps) as f64 / log.cpu_seconds;
        let ours = f
            .step_cpu_seconds
            .map_or(f64::NAN, |c| (f.cells * f.steps) as f64 / c);
        println!(
            "CPU-time rates: rodflow {ours:.4e} cell-steps/s, icoFoam {ico:.4e} cell-steps/s, ratio {:.2}×",
            ours / ico
        );
    }
    if let Ok(path) = std::env::var("RODFLOW_FOAM") {
        let foam = read_foam_vector_field(path.as_ref(), f.cells).expect("foam field");
        let ours = centreline_profiles(&s.cell_velocities(), cfg.n, CAVITY_LENGTH);
        let theirs = centreline_profiles(&foam, cfg.n, CAVITY_LENGTH);
        for c in compare_profiles("cavity3d vs icoFoam", &ours, &theirs, LID_SPEED) {
            println!("{}", c.describe());
        }
        let ours_cells = s.cell_velocities();
        let (mut worst, mut at, mut sq) = (0.0f64, 0usize, 0.0);
        for (i, (a, b)) in ours_cells.iter().zip(&foam).enumerate() {
            let d = (*a - *b).abs().max_element();
            sq += (*a - *b).length_squared();
            if d > worst {
                worst = d;
                at = i;
            }
        }
        let n = cfg.n;
        println!(
            "whole field: max |Δu_i| / U_lid = {:.4e} at cell ({}, {}, {}) (ours {:?}, icoFoam {:?}); rms |Δu| / U_lid = {:.4e}",
            worst / LID_SPEED,
            at % n,
            (at / n) % n,
            at / (n * n),
            ours_cells[at],
            foam[at],
            (sq / foam.len() as f64).sqrt() / LID_SPEED
        );
        if env("RODFLOW_PRINT", 0) == 1 {
            for j in 0..cfg.n {
                println!(
                    "y {:.5} u ours {:+.5} foam {:+.5} | x {:.5} v ours {:+.5} foam {:+.5}",
                    ours.y[j], ours.u[j], theirs.u[j], ours.x[j], ours.v[j], theirs.v[j]
                );
            }
        }
    }
}
