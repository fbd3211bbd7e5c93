//! Profiling driver (not a criterion bench) for `perf record` / `valgrind --tool=callgrind`
//! and quick figures. `RODFLOW_CASE=cavity` (default) runs the anchor cavity
//! (`RODFLOW_N` cells per edge, default 64; `RODFLOW_STEPS`, default 100) and prints the
//! [`bench_cases::fluid::CavityFigures`]; `RODFLOW_CASE=channel` runs the issue's
//! microchannel to steady state; `RODFLOW_CASE=pore` the pore channel of issue #13
//! (`RODFLOW_SPHERES`, default 6; `RODFLOW_STEPS` timed steps, default 20; `RODFLOW_H` the spacing, default 0.5e-6, 0.3125e-6 for the 4× case). `RODFLOW_THREADS` (default 1) sizes the rayon pool;
//! `RODFLOW_FOAM=<case>/0.1/U` also prints the centreline agreement with icoFoam.

use bench_cases::fluid::{
    CAVITY_LENGTH, CavityConfig, LID_SPEED, MicrochannelConfig, cavity3d_solver,
    centreline_profiles, compare_profiles, read_foam_vector_field, read_icofoam_log, run_cavity3d,
    run_microchannel,
};
use bench_cases::fluid::{PoreConfig, pore_solver, run_pore};
use fluid_ib::{SolverKind, SolverOptions, TimeScheme, VelocityTolerance};

fn env<T: std::str::FromStr>(name: &str, default: T) -> T {
    std::env::var(name)
        .ok()
        .and_then(|v| v.parse().ok())
        .unwrap_or(default)
}

/// Tolerances, sweeps and coarse size from `RODFLOW_PTOL`, `_VTOL`, `_SWEEPS`, `_COARSE`.
fn solver_env(o: &mut SolverOptions) {
    o.pressure_tolerance = env("RODFLOW_PTOL", o.pressure_tolerance);
    o.velocity_tolerance = env("RODFLOW_VTOL", o.velocity_tolerance);
    o.velocity_change_tolerance = env("RODFLOW_VCHANGE", o.velocity_change_tolerance);
    o.smoothing_sweeps = env("RODFLOW_SWEEPS", o.smoothing_sweeps);
    o.coarse_max_unknowns = env("RODFLOW_COARSE", o.coarse_max_unknowns);
    if env("RODFLOW_VTOL_SCALE", "momentum".to_string()) == "component" {
        o.velocity_tolerance_scale = VelocityTolerance::PerComponent;
    }
    o.velocity_guess_projection = env("RODFLOW_GUESS_PROJECTION", 1) == 1;
    o.hierarchy_reuse = env("RODFLOW_REUSE", o.hierarchy_reuse);
}

fn main() {
    if std::env::args().any(|a| a == "--list" || a == "--test") {
        return;
    }
    let threads: usize = env("RODFLOW_THREADS", 1);
    let case: String = env("RODFLOW_CASE", "cavity".to_string());
    match case.as_str() {
        "channel" => channel(threads),
        "pore-steps" => pore_steps(),
        "pore" => pore(threads),
        "helmholtz" => helmholtz(env("RODFLOW_N", 64)),
        "wake" => wake(),
        "kernels" => kernels(env("RODFLOW_N", 64)),
        "stats" => cavity_stats(),
        _ => cavity(threads),
    }
}

/// `RODFLOW_CASE=channel`: the issue's microchannel to steady state.
fn channel(threads: usize) {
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
}

/// `RODFLOW_CASE=pore-steps`: per-step solver reports of the pore channel (one thread).
fn pore_steps() {
    let mut cfg = PoreConfig::issue(env("RODFLOW_SPHERES", 6));
    solver_env(&mut cfg.solvers);
    let mut s = pore_solver(&cfg).expect("pore");
    let mut t = 0.0;
    for step in 1..=env("RODFLOW_STEPS", 30) {
        t += s.advance_adaptive(&cfg.spheres_at(t)).expect("step");
        let st = s.last_stats();
        let q = s.flow_rate(0, 0.0).expect("q");
        println!(
            "step {step}: dt {:.3e} Q {q:.6e}; u its {:?} r0 {:.2e} {:.2e} {:.2e}; p its {} r0 {:.2e}",
            st.dt,
            st.velocity.map(|v| v.iterations),
            st.velocity[0].initial_residual,
            st.velocity[1].initial_residual,
            st.velocity[2].initial_residual,
            st.pressure.iterations,
            st.pressure.initial_residual
        );
    }
}

/// `RODFLOW_CASE=pore`: the pore channel's figures and phase split.
fn pore(threads: usize) {
    let mut cfg = PoreConfig::issue(env("RODFLOW_SPHERES", 6));
    cfg.spacing = env("RODFLOW_H", cfg.spacing);
    cfg.steps = env("RODFLOW_STEPS", cfg.steps);
    cfg.warmup_steps = env("RODFLOW_WARMUP", cfg.warmup_steps);
    solver_env(&mut cfg.solvers);
    let f = run_pore(&cfg, threads).expect("pore");
    println!("{f:?}");
    let p = f.phases;
    println!(
        "pore {} spheres: {:.4e} cell-steps/s, {:.3} s/step, cpu {:.3} s/step; its/solve: velocity {:.2}, pressure {:.2}; split: advection {:.3}, viscous {:.3}, pressure {:.3}, ib {:.3} (operators {:.3}), other {:.3}",
        f.spheres,
        f.cell_steps_per_second,
        f.step_seconds / f.steps as f64,
        f.step_cpu_seconds.unwrap_or(f64::NAN) / f.steps as f64,
        f.velocity_iterations,
        f.pressure_iterations,
        p.advection / p.total,
        p.viscous / p.total,
        p.pressure / p.total,
        p.ib / p.total,
        p.operators / p.total,
        p.other() / p.total
    );
}

/// `RODFLOW_CASE=stats`: per-step solver reports of the anchor cavity (one thread).
fn cavity_stats() {
    let cfg = CavityConfig::anchor();
    let mut s = cavity3d_solver(&cfg).expect("cavity");
    for step in 1..=cfg.steps {
        s.advance(cfg.dt, &[]).expect("step");
        if step <= 3 || step % 20 == 0 {
            let st = s.last_stats();
            println!("step {step}: velocity {:?}", st.velocity);
            println!("step {step}: pressure {:?}", st.pressure);
        }
    }
}

/// The default case: the anchor cavity's figures, with icoFoam's when `RODFLOW_FOAMLOG` /
/// `RODFLOW_FOAM` name its log / field.
fn cavity(threads: usize) {
    let mut cfg = CavityConfig::anchor();
    cfg.n = env("RODFLOW_N", cfg.n);
    cfg.steps = env("RODFLOW_STEPS", cfg.steps);
    solver_env(&mut cfg.solvers);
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

/// The x-momentum (Helmholtz) operator of the anchor cavity at `n³` cells: BDF2 shift
/// `1.5/Δt`, Δt = 1 ms, ν = 0.01 m²/s, ρ = 1; fixed faces on x = 0, L; wall closures at
/// distance h/2 on the four tangential walls.
fn u_operator(n: usize) -> fluid_ib::stencil::Stencil {
    use fluid_ib::grid::Dims;
    let h = CAVITY_LENGTH / n as f64;
    let nu = 0.01;
    let shift = 1.5 / 1e-3;
    let dims = Dims {
        n: [n + 1, n, n],
        periodic: [false; 3],
    };
    let mut a = fluid_ib::stencil::Stencil::identity(dims);
    a.shift = shift;
    let link = nu * h;
    let interior = shift * h * h * h + 6.0 * link;
    a.fixed_diag = interior;
    for idx in 0..dims.len() {
        let [i, j, k] = dims.ijk(idx);
        if i == 0 || i == n {
            a.diag[idx] = interior;
            continue;
        }
        a.active[idx] = true;
        a.vol[idx] = h * h * h;
        let mut d = shift * h * h * h + 2.0 * link; // x links (to fixed faces folded in)
        for m in [j, k] {
            d += if m == 0 || m + 1 == n {
                3.0 * link
            } else {
                2.0 * link
            };
        }
        a.diag[idx] = d;
        if i + 1 < n {
            a.w[0][idx] = link;
        }
        if j + 1 < n {
            a.w[1][idx] = link;
        }
        if k + 1 < n {
            a.w[2][idx] = link;
        }
    }
    a.finalize();
    a
}

/// Conjugate gradients with a symmetric preconditioner `prec(r, z)`; returns iterations.
fn pcg(
    a: &fluid_ib::stencil::Stencil,
    b: &[f64],
    x: &mut [f64],
    tol: f64,
    prec: &mut dyn FnMut(&[f64], &mut [f64]),
) -> usize {
    use fluid_ib::stencil::{axpy, dot, norm, xpby};
    let n = b.len();
    let bn = norm(b);
    let mut r = vec![0.0; n];
    a.residual(b, x, &mut r);
    if norm(&r) <= tol * bn {
        return 0;
    }
    let mut z = vec![0.0; n];
    prec(&r, &mut z);
    let mut p = z.clone();
    let mut q = vec![0.0; n];
    let mut rz = dot(&r, &z);
    for it in 1..=500 {
        a.apply(&p, &mut q);
        let alpha = rz / dot(&p, &q);
        axpy(alpha, &p, x);
        axpy(-alpha, &q, &mut r);
        if norm(&r) <= tol * bn {
            return it;
        }
        prec(&r, &mut z);
        let rz1 = dot(&r, &z);
        xpby(&z, rz1 / rz, &mut p);
        rz = rz1;
    }
    usize::MAX
}

/// Solver choices for the momentum systems of the anchor cavity, on its x-momentum operator:
/// iterations and time of one solve to relative residual 1e-5 from a developed-flow guess
/// (relative residual ≈ 5e-5, as after step 40) and from zero (as in the first steps).
fn helmholtz(n: usize) {
    use fluid_ib::linsolve::{SolverOptions, make_solver};
    use fluid_ib::stencil::{Nullspace, norm};
    use std::time::Instant;
    let a = u_operator(n);
    let len = a.len();
    let dims = a.dims;
    let h = CAVITY_LENGTH / n as f64;
    let mut seed = 0x2545_f491_4f6c_dd1du64;
    let mut rnd = move || {
        seed ^= seed << 13;
        seed ^= seed >> 7;
        seed ^= seed << 17;
        (seed >> 11) as f64 / (1u64 << 53) as f64 - 0.5
    };
    let pi = std::f64::consts::PI;
    let mut xt = vec![0.0; len];
    let mut err = vec![0.0; len];
    for idx in 0..len {
        let [i, j, k] = dims.ijk(idx);
        let (x, y, z) = (i as f64 * h, (j as f64 + 0.5) * h, (k as f64 + 0.5) * h);
        let l = CAVITY_LENGTH;
        if a.active[idx] {
            xt[idx] = (pi * x / l).sin() * (2.0 * pi * y / l).sin() * (pi * z / l).sin();
            err[idx] =
                (pi * x / l).sin() * (pi * y / l).cos() * (3.0 * pi * z / l).sin() + 0.1 * rnd();
        }
    }
    let mut b = vec![0.0; len];
    a.apply(&xt, &mut b);
    // Scale the guess error to a relative residual of 5e-5.
    let mut r = vec![0.0; len];
    a.apply(&err, &mut r);
    let scale = 5e-5 * norm(&b) / norm(&r);
    let tol = 1e-5;
    let null = Nullspace::default();
    for (label, from_zero) in [("developed guess", false), ("zero guess", true)] {
        let x0: Vec<f64> = if from_zero {
            vec![0.0; len]
        } else {
            xt.iter().zip(&err).map(|(t, e)| t + scale * e).collect()
        };
        println!("u-momentum {n}³ operator, {label}, tol {tol:e}:");
        let time = |f: &mut dyn FnMut(&mut [f64]) -> usize| {
            let mut best = f64::INFINITY;
            let mut its = 0;
            for _ in 0..5 {
                let mut x = x0.clone();
                let t = Instant::now();
                its = f(&mut x);
                best = best.min(t.elapsed().as_secs_f64());
                let mut r = vec![0.0; len];
                a.residual(&b, &x, &mut r);
                assert!(norm(&r) <= 1.01 * tol * norm(&b), "not converged");
            }
            (its, best)
        };
        for (kind, sweeps) in [
            (SolverKind::MgPcg, 2),
            (SolverKind::MgPcg, 1),
            (SolverKind::Multigrid, 2),
            (SolverKind::Multigrid, 1),
        ] {
            let opt = SolverOptions {
                smoothing_sweeps: sweeps,
                ..SolverOptions::default()
            };
            let mut sv = make_solver(kind, &a, &null, &opt).expect("solver");
            let (its, t) = time(&mut |x| {
                sv.solve(&a, &b, x, tol, 200, "u")
                    .expect("solve")
                    .iterations
            });
            println!(
                "  {kind:?} sweeps {sweeps}: {its} iterations, {:.3} ms",
                1e3 * t
            );
        }
        let inv: Vec<f64> = a.diag.iter().map(|d| 1.0 / d).collect();
        let (its, t) = time(&mut |x| {
            pcg(&a, &b, x, tol, &mut |r, z| {
                z.iter_mut()
                    .zip(r.iter().zip(&inv))
                    .for_each(|(z, (r, d))| *z = r * d)
            })
        });
        println!("  Jacobi-PCG: {its} iterations, {:.3} ms", 1e3 * t);
        let (its, t) = time(&mut |x| {
            pcg(&a, &b, x, tol, &mut |r, z| {
                z.iter_mut().for_each(|v| *v = 0.0);
                a.smooth(r, z, 1, false);
                a.smooth(r, z, 1, true);
            })
        });
        println!(
            "  symmetric red-black GS-PCG: {its} iterations, {:.3} ms",
            1e3 * t
        );
        let mut one = vec![0.0; len];
        let t = Instant::now();
        for _ in 0..20 {
            a.apply(&xt, &mut one);
        }
        println!(
            "  (one operator application: {:.3} ms)",
            1e3 * t.elapsed().as_secs_f64() / 20.0
        );
    }
}

/// Wall time per call of the stencil kernels on the cavity's x-momentum operator, on 1 and 2
/// threads (parallel efficiency of the kernels alone).
fn kernels(n: usize) {
    use bench_cases::fluid::in_pool;
    use fluid_ib::stencil::{axpy, dot};
    use std::time::Instant;
    let a = u_operator(n);
    let len = a.len();
    let x: Vec<f64> = (0..len)
        .map(|i| ((i * 7919) % 1000) as f64 * 1e-3)
        .collect();
    let b = x.clone();
    for threads in [1usize, 2] {
        in_pool(threads, || {
            let mut y = vec![0.0; len];
            let mut z = x.clone();
            // Best of 10 batches of 20 calls (the machine is shared).
            let time = |f: &mut dyn FnMut()| {
                f();
                let mut best = f64::INFINITY;
                for _ in 0..10 {
                    let t = Instant::now();
                    for _ in 0..20 {
                        f();
                    }
                    best = best.min(1e3 * t.elapsed().as_secs_f64() / 20.0);
                }
                best
            };
            let ta = time(&mut || a.apply(&x, &mut y));
            let tr = time(&mut || a.residual(&b, &x, &mut y));
            let ts = time(&mut || a.smooth(&b, &mut z, 1, false));
            let mut acc = 0.0;
            let td = time(&mut || acc += dot(&x, &b));
            let tx = time(&mut || axpy(1e-9, &x, &mut y));
            println!(
                "{n}³ u-operator, {threads} thread(s): apply {ta:.3} ms, residual {tr:.3} ms, RBGS sweep {ts:.3} ms, dot {td:.3} ms, axpy {tx:.3} ms ({acc:.1e})"
            );
        })
        .expect("pool");
    }
}

/// Cost of a parallel region after a serial gap: a rayon worker that found no work for a
/// while sleeps and must be woken, so short regions after a gap run mostly on the caller.
fn wake() {
    use bench_cases::fluid::in_pool;
    use rayon::prelude::*;
    use std::time::Instant;
    let n = 262_144;
    let x: Vec<f64> = (0..n).map(|i| i as f64 * 1e-6).collect();
    let mut y = vec![0.0; n];
    let spin = |us: f64| {
        let t = Instant::now();
        while t.elapsed().as_secs_f64() < us * 1e-6 {
            std::hint::spin_loop();
        }
    };
    for threads in [1usize, 2] {
        in_pool(threads, || {
            for gap in [0.0, 20.0, 50.0, 200.0, 1000.0] {
                let mut total = 0.0;
                let reps = 200;
                for _ in 0..reps {
                    spin(gap);
                    let t = Instant::now();
                    y.par_chunks_mut(4096)
                        .zip(x.par_chunks(4096))
                        .for_each(|(a, b)| {
                            for (p, q) in a.iter_mut().zip(b) {
                                *p = (q * 1.000001).sqrt() + 0.5 * *p + 0.25;
                            }
                        });
                    total += t.elapsed().as_secs_f64();
                }
                println!(
                    "{threads} thread(s), serial gap {gap:6.0} µs: parallel region {:.1} µs",
                    1e6 * total / reps as f64
                );
            }
        })
        .expect("pool");
    }
}
