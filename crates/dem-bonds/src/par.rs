//! Element-wise loops that run sequentially for small inputs and on rayon for large ones.
//!
//! Every element is computed by the same closure from the same inputs either way and no
//! reduction crosses elements, so the results are bitwise identical for 1 and N threads and
//! for either path (DESIGN §2).

use rayon::prelude::*;

/// Below this many elements the loops run on the calling thread (rayon's fork/join costs a
/// few µs, more than a small rod's whole step).
pub(crate) const PAR_THRESHOLD: usize = 2048;

/// Chunk size given to rayon above the threshold.
const MIN_LEN: usize = 512;

/// `f(k, &mut a[k], &mut b[k])` for every k (`a`, `b` of equal length).
pub(crate) fn for_each_mut2<A, B, F>(a: &mut [A], b: &mut [B], f: F)
where
    A: Send,
    B: Send,
    F: Fn(usize, &mut A, &mut B) + Sync + Send,
{
    debug_assert_eq!(a.len(), b.len());
    if a.len() < PAR_THRESHOLD {
        a.iter_mut()
            .zip(b.iter_mut())
            .enumerate()
            .for_each(|(k, (x, y))| f(k, x, y));
    } else {
        a.par_iter_mut()
            .zip(b.par_iter_mut())
            .enumerate()
            .with_min_len(MIN_LEN)
            .for_each(|(k, (x, y))| f(k, x, y));
    }
}

/// True when `pred(k)` holds for some k in `0..n` (a boolean, so order-independent).
pub(crate) fn any<F>(n: usize, pred: F) -> bool
where
    F: Fn(usize) -> bool + Sync + Send,
{
    if n < PAR_THRESHOLD {
        (0..n).any(pred)
    } else {
        (0..n).into_par_iter().with_min_len(MIN_LEN).any(pred)
    }
}

/// Splits `s` at the ascending offsets `bounds` (first 0, last at most `s.len()`) into
/// consecutive mutable blocks.
pub(crate) fn split_mut<'a, T>(mut s: &'a mut [T], bounds: &[usize]) -> Vec<&'a mut [T]> {
    let mut out = Vec::with_capacity(bounds.len().saturating_sub(1));
    for w in bounds.windows(2) {
        let (head, tail) = s.split_at_mut(w[1] - w[0]);
        out.push(head);
        s = tail;
    }
    out
}

/// Bounds of `blocks` consecutive blocks of about equal length over `0..n`.
pub(crate) fn even_bounds(n: usize, blocks: usize) -> Vec<usize> {
    let blocks = blocks.max(1);
    (0..=blocks).map(|b| n * b / blocks).collect()
}

/// Adds one to the counter when dropped (also while unwinding).
struct Count<'a>(&'a std::sync::atomic::AtomicUsize);

impl Drop for Count<'_> {
    fn drop(&mut self) {
        self.0.fetch_add(1, std::sync::atomic::Ordering::AcqRel);
    }
}

/// `f` applied to every item, one rayon task per item when there are several (results in item
/// order; each item computes the same either way).
///
/// A task that finishes while another task of the same call is still running on some other
/// thread spins (without sleeping) until that one is done too: the region then ends on all
/// threads together and the pool's workers are still awake when the next region of the step
/// starts (on this VM waking a sleeping worker costs about 0.1 ms, more than a block's work).
/// A task never waits for one that has not started (it may be queued behind this one), so
/// the wait cannot deadlock.
pub(crate) fn run_blocks<T, R, F>(items: Vec<T>, f: F) -> Vec<R>
where
    T: Send,
    R: Send,
    F: Fn(T) -> R + Sync + Send,
{
    use std::sync::atomic::{AtomicUsize, Ordering};
    if items.len() > 1 {
        let started = AtomicUsize::new(0);
        let done = AtomicUsize::new(0);
        items
            .into_par_iter()
            .with_max_len(1)
            .map(|item| {
                started.fetch_add(1, Ordering::AcqRel);
                let r = {
                    // Counted as done even if `f` panics, so the other tasks stop waiting and
                    // rayon carries the panic to the caller (instead of a hang).
                    let _done = Count(&done);
                    f(item)
                };
                while done.load(Ordering::Acquire) < started.load(Ordering::Acquire) {
                    std::hint::spin_loop();
                }
                r
            })
            .collect()
    } else {
        items.into_iter().map(f).collect()
    }
}

/// Runs `f` on the calling thread while the pool's other workers poll for rayon work
/// ([`rayon::yield_now`]) instead of going to sleep, so that the short parallel loops inside
/// `f` (the neighbour-list rebuild's) start at once: on this VM a sleeping worker takes about
/// 0.1 ms to wake, as long as such a loop. Returns `f`'s result; with one thread, just `f()`.
///
/// A poller never runs on the calling thread (it returns at once if the caller picks it up
/// while waiting inside `f`), so `f` can always finish, and the pollers stop when it has.
pub(crate) fn with_workers_awake<R, F>(f: F) -> R
where
    R: Send,
    F: FnOnce() -> R + Send,
{
    use std::sync::atomic::{AtomicBool, Ordering};
    let threads = rayon::current_num_threads();
    let Some(caller) = rayon::current_thread_index() else {
        return f();
    };
    if threads < 2 {
        return f();
    }
    let stop = AtomicBool::new(false);
    let mut out = None;
    rayon::scope(|sc| {
        for _ in 1..threads {
            sc.spawn(|_| {
                if rayon::current_thread_index() == Some(caller) {
                    return;
                }
                while !stop.load(Ordering::Acquire) {
                    if rayon::yield_now() != Some(rayon::Yield::Executed) {
                        std::hint::spin_loop();
                    }
                }
            });
        }
        out = Some(f());
        stop.store(true, Ordering::Release);
    });
    out.expect("f ran in the scope")
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A panic in one block reaches the caller (within 20 s) instead of leaving the other
    /// blocks spinning for it forever.
    #[test]
    fn run_blocks_propagates_a_panic() {
        let (tx, rx) = std::sync::mpsc::channel();
        std::thread::spawn(move || {
            let pool = rayon::ThreadPoolBuilder::new()
                .num_threads(2)
                .build()
                .expect("pool");
            let r = std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| {
                pool.install(|| {
                    run_blocks(vec![0u32, 1, 2, 3], |k| {
                        assert_ne!(k, 2, "block 2 fails on purpose");
                        k
                    })
                })
            }));
            let _ = tx.send(r.is_err());
        });
        let got = rx.recv_timeout(std::time::Duration::from_secs(20));
        assert_eq!(
            got,
            Ok(true),
            "reference: the panic returned as Err within 20 s; measured: {got:?} (Ok(false): no panic seen, Err: timed out, i.e. hung)"
        );
    }

    /// Results come back in item order, each computed once, on 1 and 2 threads.
    #[test]
    fn run_blocks_results_in_item_order() {
        for threads in [1, 2] {
            let pool = rayon::ThreadPoolBuilder::new()
                .num_threads(threads)
                .build()
                .expect("pool");
            let got = pool.install(|| run_blocks((0..7u64).collect(), |k| k * k));
            let want: Vec<u64> = (0..7).map(|k| k * k).collect();
            assert_eq!(
                got, want,
                "{threads} thread(s): reference {want:?}, measured {got:?}"
            );
        }
    }
}
