//! The LIGGGHTS anchor deck (`anchors/liggghts/settle.in`) in its settled state, stepped by the
//! full `DemSystem` (velocity Verlet, orientation, contacts, walls, gravity): sphere-steps per
//! second on rayon pools of 1 and 2 threads (DESIGN §6).
//!
//! The bed is settled once per run (`DECK_SETTLE_STEPS` = 20000 steps, as the deck;
//! `RODFLOW_SETTLE_STEPS` overrides): `DemSystem` has no state restore yet, so the settled state
//! cannot be cached across runs (the contact-only `contacts` bench caches its own).

use criterion::{BatchSize, BenchmarkId, Criterion, Throughput, criterion_group, criterion_main};

use bench_cases::dem;

const STEPS: u64 = 50;

fn settle(c: &mut Criterion) {
    let settle_steps: u64 = std::env::var("RODFLOW_SETTLE_STEPS")
        .ok()
        .and_then(|v| v.parse().ok())
        .unwrap_or(dem::DECK_SETTLE_STEPS);
    let t0 = std::time::Instant::now();
    let sys = dem::settled_deck(dem::DECK_SPHERES, settle_steps).expect("deck");
    let st = sys.contact_stats().unwrap_or_default();
    eprintln!(
        "settled {} spheres in {settle_steps} steps ({:.1} s): {} pair + {} wall contacts, KE {:.3e} J",
        sys.spheres().len(),
        t0.elapsed().as_secs_f64(),
        st.pair_contacts,
        st.wall_contacts,
        sys.energy().kinetic()
    );
    let n = sys.spheres().len() as u64;
    let mut grp = c.benchmark_group("settle");
    grp.sample_size(20);
    grp.throughput(Throughput::Elements(n * STEPS));
    for threads in [1usize, 2] {
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build()
            .expect("pool");
        grp.bench_function(BenchmarkId::new("threads", threads), |b| {
            b.iter_batched_ref(
                || sys.clone(),
                |s| pool.install(|| s.advance(STEPS).expect("step")),
                BatchSize::LargeInput,
            )
        });
    }
    grp.finish();
}

criterion_group!(benches, settle);
criterion_main!(benches);
