//! Deterministic vector kernels: dot product (fixed chunks, fixed order of the partial
//! sums), norm, `axpy` and `xpby`.

use super::{RED_CHUNK, use_par};
use rayon::prelude::*;

/// Dot product of one chunk with eight interleaved accumulators (vectorisable, fixed
/// order, so the result does not depend on the thread count).
#[inline]
fn chunk_dot(x: &[f64], y: &[f64]) -> f64 {
    let mut acc = [0.0f64; 8];
    let n8 = x.len() / 8 * 8;
    for (cx, cy) in x[..n8].chunks_exact(8).zip(y[..n8].chunks_exact(8)) {
        for l in 0..8 {
            acc[l] += cx[l] * cy[l];
        }
    }
    let mut tail = 0.0;
    for i in n8..x.len() {
        tail += x[i] * y[i];
    }
    ((acc[0] + acc[4]) + (acc[1] + acc[5])) + ((acc[2] + acc[6]) + (acc[3] + acc[7])) + tail
}

/// Deterministic dot product (fixed chunking, sequential sum of chunk sums).
pub fn dot(a: &[f64], b: &[f64]) -> f64 {
    if use_par(a.len()) {
        let parts: Vec<f64> = a
            .par_chunks(RED_CHUNK)
            .zip(b.par_chunks(RED_CHUNK))
            .map(|(x, y)| chunk_dot(x, y))
            .collect();
        parts.iter().sum()
    } else {
        let mut s = 0.0;
        for (x, y) in a.chunks(RED_CHUNK).zip(b.chunks(RED_CHUNK)) {
            s += chunk_dot(x, y);
        }
        s
    }
}

/// Euclidean norm (deterministic).
pub fn norm(a: &[f64]) -> f64 {
    dot(a, a).sqrt()
}

/// `y += alpha x` (parallel for large vectors).
pub fn axpy(alpha: f64, x: &[f64], y: &mut [f64]) {
    if use_par(y.len()) {
        y.par_chunks_mut(RED_CHUNK)
            .zip(x.par_chunks(RED_CHUNK))
            .for_each(|(yc, xc)| yc.iter_mut().zip(xc).for_each(|(a, b)| *a += alpha * b));
    } else {
        y.iter_mut().zip(x).for_each(|(a, b)| *a += alpha * b);
    }
}

/// `p = z + beta p` (parallel for large vectors).
pub fn xpby(z: &[f64], beta: f64, p: &mut [f64]) {
    if use_par(p.len()) {
        p.par_chunks_mut(RED_CHUNK)
            .zip(z.par_chunks(RED_CHUNK))
            .for_each(|(pc, zc)| pc.iter_mut().zip(zc).for_each(|(a, b)| *a = b + beta * *a));
    } else {
        p.iter_mut().zip(z).for_each(|(a, b)| *a = b + beta * *a);
    }
}
