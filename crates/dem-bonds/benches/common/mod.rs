//! The driver the DEM criterion benches share: one benchmark per rayon pool size.

use criterion::{BatchSize, BenchmarkId, Criterion, Throughput};

/// Benchmarks `routine` on a fresh clone of `state` (the clone is not timed) in rayon pools of
/// 1 and 2 threads, as `group/threads/1` and `group/threads/2`: 20 samples, `elements`
/// (sphere-steps) per iteration.
pub fn per_pool_size<S, R>(c: &mut Criterion, group: &str, elements: u64, state: &S, routine: R)
where
    S: Clone + Send,
    R: Fn(&mut S) + Sync,
{
    let mut grp = c.benchmark_group(group);
    grp.sample_size(20);
    grp.throughput(Throughput::Elements(elements));
    for threads in [1usize, 2] {
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build()
            .expect("pool");
        grp.bench_function(BenchmarkId::new("threads", threads), |b| {
            b.iter_batched_ref(
                || state.clone(),
                |s| pool.install(|| routine(s)),
                BatchSize::LargeInput,
            )
        });
    }
    grp.finish();
}
