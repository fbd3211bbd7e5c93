//! Neighbour-list build time at N = 1e3, 1e4, 1e5 (DESIGN §3: O(N)); one thread.

use criterion::{BenchmarkId, Criterion, Throughput, criterion_group, criterion_main};

use bench_cases::dem;

fn neighbor_build(c: &mut Criterion) {
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(1)
        .build()
        .expect("pool");
    let mut g = c.benchmark_group("neighbor_build");
    g.sample_size(20);
    for n in [1_000usize, 10_000, 100_000] {
        let (x, r, id) = dem::neighbor_pack(n, 1);
        let side = dem::neighbor_pack_side(n);
        let walls = dem::open_box(side, side);
        let mut nl = dem_bonds::neighbor::NeighborList::new(dem::DECK_SKIN);
        nl.build(&x, &r, &id, &walls);
        eprintln!(
            "neighbor_build N = {n}: {} pairs ({:.2} per sphere), {} wall candidates",
            nl.pair_count(),
            nl.pair_count() as f64 / n as f64,
            nl.wall_candidates().len()
        );
        g.throughput(Throughput::Elements(n as u64));
        g.bench_with_input(BenchmarkId::from_parameter(n), &n, |b, _| {
            b.iter(|| {
                pool.install(|| {
                    nl.invalidate();
                    nl.build(&x, &r, &id, &walls);
                })
            })
        });
    }
    g.finish();
}

criterion_group!(benches, neighbor_build);
criterion_main!(benches);
