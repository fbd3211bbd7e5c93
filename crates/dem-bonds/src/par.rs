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

/// `f(k, &mut v[k])` for every k.
pub(crate) fn for_each_mut<T, F>(v: &mut [T], f: F)
where
    T: Send,
    F: Fn(usize, &mut T) + Sync + Send,
{
    if v.len() < PAR_THRESHOLD {
        v.iter_mut().enumerate().for_each(|(k, x)| f(k, x));
    } else {
        v.par_iter_mut()
            .enumerate()
            .with_min_len(MIN_LEN)
            .for_each(|(k, x)| f(k, x));
    }
}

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

/// Chunk length of [`chunks_mut4_any`].
pub(crate) const CHUNK: usize = MIN_LEN;

/// `f(c, a_c, b_c, c_c, d_c)` for every chunk `c` of [`CHUNK`] elements (equal lengths, every
/// chunk visited; rayon above the threshold); true when `f` returned true for some chunk.
pub(crate) fn chunks_mut4_any<A, B, C, D, F>(
    a: &mut [A],
    b: &mut [B],
    c: &mut [C],
    d: &mut [D],
    f: F,
) -> bool
where
    A: Send,
    B: Send,
    C: Send,
    D: Send,
    F: Fn(usize, &mut [A], &mut [B], &mut [C], &mut [D]) -> bool + Sync + Send,
{
    debug_assert!(a.len() == b.len() && b.len() == c.len() && c.len() == d.len());
    if a.len() < PAR_THRESHOLD {
        a.chunks_mut(CHUNK)
            .zip(b.chunks_mut(CHUNK))
            .zip(c.chunks_mut(CHUNK))
            .zip(d.chunks_mut(CHUNK))
            .enumerate()
            .fold(false, |acc, (k, (((w, x), y), z))| f(k, w, x, y, z) | acc)
    } else {
        (
            a.par_chunks_mut(CHUNK),
            b.par_chunks_mut(CHUNK),
            c.par_chunks_mut(CHUNK),
            d.par_chunks_mut(CHUNK),
        )
            .into_par_iter()
            .enumerate()
            .map(|(k, (w, x, y, z))| f(k, w, x, y, z))
            .reduce(|| false, |p, q| p | q)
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
