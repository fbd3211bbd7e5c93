//! Criterion benches of issue #3 (DESIGN §6), cases from [`bench_cases::fluid`]:
//!
//! * `cavity3d/{n}³/{t}t`: one time step of the anchor cavity (`anchors/openfoam/cavity3d`:
//!   Re = 10, Δt = 1 ms, pressure tolerance 1e-6) on a developed flow (10 warm-up steps),
//!   1 and 2 threads; throughput in cells, so criterion's elements/s are cell-steps/s.
//! * `pore/{s}spheres/{t}t`: one `advance_adaptive` step of the pore channel of issue #13
//!   (`bench_cases::fluid::PoreConfig::issue`: 120 × 40 × 40 cells, constriction, CFL 0.5)
//!   after its warm-up steps, without and with six spheres moving every step, 1 and 2
//!   threads; throughput in cells.
//! * `microchannel/...`: the issue's 20 µm duct from rest to steady state (flow rate
//!   changing by < 1e-4 per step), full Navier–Stokes (CFL-bounded Δt) and Stokes at
//!   Δt = 10 H²/ν.
//! * `kernels/...`: the 7-point stencil kernels the solvers spend their time in (operator
//!   application, residual, one red–black Gauss–Seidel sweep = two colour half-sweeps) on a 64³ Poisson operator,
//!   one thread; throughput in unknowns.

use std::time::{Duration, Instant};

use bench_cases::fluid::{
    CavityConfig, MicrochannelConfig, PoreConfig, cavity3d_solver, pore_solver, run_microchannel,
};
use criterion::{BenchmarkId, Criterion, Throughput, criterion_group, criterion_main};
use fluid_ib::grid::Dims;
use fluid_ib::stencil::Stencil;

fn pool(threads: usize) -> rayon::ThreadPool {
    rayon::ThreadPoolBuilder::new()
        .num_threads(threads)
        .build()
        .expect("rayon pool")
}

fn cavity(c: &mut Criterion) {
    let mut g = c.benchmark_group("cavity3d");
    g.sample_size(10);
    for n in [32usize, 64] {
        g.measurement_time(Duration::from_secs(if n == 64 { 30 } else { 10 }));
        g.throughput(Throughput::Elements((n * n * n) as u64));
        for threads in [1usize, 2] {
            let cfg = CavityConfig {
                n,
                ..CavityConfig::anchor()
            };
            let p = pool(threads);
            let mut s = p.install(|| {
                let mut s = cavity3d_solver(&cfg).expect("cavity");
                for _ in 0..10 {
                    s.advance(cfg.dt, &[]).expect("warm-up step");
                }
                s
            });
            let id = BenchmarkId::new(format!("{n}^3"), format!("{threads}t"));
            g.bench_function(id, |b| {
                b.iter_custom(|iters| {
                    p.install(|| {
                        let t = Instant::now();
                        for _ in 0..iters {
                            s.advance(cfg.dt, &[]).expect("step");
                        }
                        t.elapsed()
                    })
                })
            });
        }
    }
    g.finish();
}

fn pore(c: &mut Criterion) {
    let mut g = c.benchmark_group("pore");
    g.sample_size(10);
    g.measurement_time(Duration::from_secs(20));
    for spheres in [0usize, 6] {
        let cfg = PoreConfig::issue(spheres);
        for threads in [1usize, 2] {
            let p = pool(threads);
            let (mut s, mut t) = p.install(|| {
                let mut s = pore_solver(&cfg).expect("pore");
                let mut t = 0.0;
                for _ in 0..cfg.warmup_steps {
                    t += s
                        .advance_adaptive(&cfg.spheres_at(t))
                        .expect("warm-up step");
                }
                (s, t)
            });
            g.throughput(Throughput::Elements(s.grid().n_cells() as u64));
            let id = BenchmarkId::new(format!("{spheres}spheres"), format!("{threads}t"));
            g.bench_function(id, |b| {
                b.iter_custom(|iters| {
                    p.install(|| {
                        let t0 = Instant::now();
                        for _ in 0..iters {
                            // Wrapped every 5 ms (2.5 µm of travel): the rod stays upstream of the throat.
                            t += s.advance_adaptive(&cfg.spheres_at(t % 5e-3)).expect("step");
                        }
                        t0.elapsed()
                    })
                })
            });
        }
    }
    g.finish();
}

fn microchannel(c: &mut Criterion) {
    let mut g = c.benchmark_group("microchannel");
    g.sample_size(10);
    g.measurement_time(Duration::from_secs(30));
    let ns = MicrochannelConfig::issue();
    let stokes = MicrochannelConfig {
        advection: false,
        ..MicrochannelConfig::issue()
    };
    for (name, cfg) in [("navier-stokes", ns), ("stokes", stokes)] {
        let f = run_microchannel(&cfg, 1).expect("microchannel");
        eprintln!(
            "microchannel {name}: {} cells, {} steps to steady state, Q/Q_series − 1 = {:.3e}",
            f.cells,
            f.steps,
            f.relative_error()
        );
        g.bench_function(BenchmarkId::new("to_steady_state", name), |b| {
            b.iter_custom(|iters| {
                let mut total = Duration::ZERO;
                for _ in 0..iters {
                    let f = run_microchannel(&cfg, 1).expect("microchannel");
                    total += Duration::from_secs_f64(f.build_seconds + f.step_seconds);
                }
                total
            })
        });
    }
    g.finish();
}

/// A Dirichlet Poisson operator on an `n³` cell grid (unit links, `d = Σ links + boundary
/// closures`), all rows active.
fn poisson(n: usize) -> Stencil {
    let dims = Dims {
        n: [n; 3],
        periodic: [false; 3],
    };
    let mut a = Stencil::identity(dims);
    for i in 0..dims.len() {
        let ijk = dims.ijk(i);
        a.active[i] = true;
        a.diag[i] = 6.0;
        for (d, &m) in ijk.iter().enumerate() {
            if m + 1 < n {
                a.w[d][i] = 1.0;
            }
        }
    }
    a.finalize();
    a
}

fn kernels(c: &mut Criterion) {
    let n = 64;
    let a = poisson(n);
    let len = a.len();
    let b: Vec<f64> = (0..len)
        .map(|i| ((i * 7919) % 1000) as f64 * 1e-3)
        .collect();
    let mut x = vec![0.0; len];
    let mut y = vec![0.0; len];
    let mut g = c.benchmark_group("kernels");
    g.throughput(Throughput::Elements(len as u64));
    let p = pool(1);
    g.bench_function("apply/64^3", |bch| {
        bch.iter(|| p.install(|| a.apply(&b, &mut y)))
    });
    g.bench_function("residual/64^3", |bch| {
        bch.iter(|| p.install(|| a.residual(&b, &x, &mut y)))
    });
    g.bench_function("rbgs_sweep/64^3", |bch| {
        bch.iter(|| p.install(|| a.smooth(&b, &mut x, 1, false)))
    });
    g.finish();
}

criterion_group!(benches, kernels, cavity, pore, microchannel);
criterion_main!(benches);
