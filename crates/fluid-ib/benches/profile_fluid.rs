//! Profiling driver (not a criterion bench) for `perf record` / `valgrind --tool=callgrind`
//! and quick figures. `RODFLOW_CASE=cavity` (default) runs the anchor cavity
//! (`RODFLOW_N` cells per edge, default 64; `RODFLOW_STEPS`, default 100) and prints the
//! [`fluid_ib::bench_cases::CavityFigures`]; `RODFLOW_CASE=channel` runs the issue's
//! microchannel to steady state. `RODFLOW_THREADS` (default 1) sizes the rayon pool;
//! `RODFLOW_FOAM=<case>/0.1/U` also prints the centreline agreement with icoFoam.

use fluid_ib::bench_cases::{
    CAVITY_LENGTH, CavityConfig, LID_SPEED, MicrochannelConfig, centreline_profiles,
    compare_profiles, read_foam_vector_field, run_cavity3d, run_microchannel,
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
        println!("{f:#?}");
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
    println!("{f:#?}");
    if let Ok(path) = std::env::var("RODFLOW_FOAM") {
        let foam = read_foam_vector_field(path.as_ref(), f.cells).expect("foam field");
        let ours = centreline_profiles(&s.cell_velocities(), cfg.n, CAVITY_LENGTH);
        let theirs = centreline_profiles(&foam, cfg.n, CAVITY_LENGTH);
        for c in compare_profiles("cavity3d vs icoFoam", &ours, &theirs, LID_SPEED) {
            println!("{}", c.describe());
        }
        let whole = s
            .cell_velocities()
            .iter()
            .zip(&foam)
            .map(|(a, b)| (*a - *b).abs().max_element())
            .fold(0.0, f64::max);
        println!(
            "max |Δu_i| over the whole field / U_lid: {:.4e}",
            whole / LID_SPEED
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
