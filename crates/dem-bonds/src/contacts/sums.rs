//! The sums (module docs of `contacts`, step 5): each sphere's contact sum, formed from zero in
//! slot order, added to the caller's force and torque in its storage order.

use glam::DVec3;
use rayon::prelude::*;

/// Adds `sum_f[slot_of[k]]` / `sum_t[slot_of[k]]` to `force[k]` / `torque[k]` for every sphere
/// `k`, in parallel chunks of 1024 spheres when `parallel` (each addition the same either way).
pub(super) fn add_to_caller(
    parallel: bool,
    force: &mut [DVec3],
    torque: &mut [DVec3],
    slot_of: &[u32],
    sum_f: &[DVec3],
    sum_t: &[DVec3],
) {
    if parallel {
        force
            .par_chunks_mut(1024)
            .zip(torque.par_chunks_mut(1024))
            .zip(slot_of.par_chunks(1024))
            .for_each(|((f, t), so)| add_sums(f, t, so, sum_f, sum_t));
    } else {
        add_sums(force, torque, slot_of, sum_f, sum_t);
    }
}

/// `force[k] += sum_f[slot_of[k]]` (and the torques) for the given spheres.
fn add_sums(
    force: &mut [DVec3],
    torque: &mut [DVec3],
    slot_of: &[u32],
    sum_f: &[DVec3],
    sum_t: &[DVec3],
) {
    let n = sum_f.len().min(sum_t.len());
    let (sum_f, sum_t) = (&sum_f[..n], &sum_t[..n]);
    for ((f, t), &s) in force.iter_mut().zip(torque.iter_mut()).zip(slot_of) {
        let s = s as usize;
        if s < n {
            *f += sum_f[s];
            *t += sum_t[s];
        }
    }
}
