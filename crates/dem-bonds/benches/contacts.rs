//! Contact evaluation alone on the LIGGGHTS anchor deck, settled and stepped by the contact-only
//! driver (`bench_cases::dem::contact_only_step`: serial velocity Verlet without orientation, plus
//! `ContactModel::accumulate` with its neighbour rebuilds): sphere-steps per second, 1 and 2
//! threads.

use criterion::{Criterion, criterion_group, criterion_main};
use glam::DVec3;

use bench_cases::dem;

mod common;

const STEPS: u64 = 50;

fn contacts(c: &mut Criterion) {
    let g = DVec3::new(0.0, 0.0, -9.81);
    let settle_steps: u64 = std::env::var("RODFLOW_SETTLE_STEPS")
        .ok()
        .and_then(|v| v.parse().ok())
        .unwrap_or(dem::DECK_SETTLE_STEPS);
    let t0 = std::time::Instant::now();
    let (mut s, mut model) = dem::settled_deck_contacts(dem::DECK_SPHERES, settle_steps);
    let builds0 = model.neighbor().builds();
    let mut rebuilds = 0;
    for _ in 0..1000 {
        rebuilds += dem::contact_only_step(&mut model, &mut s, dem::DECK_DT, g).rebuilt as u64;
    }
    let _ = builds0;
    let st = dem::contact_only_step(&mut model, &mut s, dem::DECK_DT, g);
    let ke: f64 = (0..s.len())
        .map(|k| 0.5 * s.mass[k] * s.velocity[k].length_squared())
        .sum();
    eprintln!(
        "settled {} spheres ({settle_steps} steps, loaded/settled in {:.1} s; {rebuilds} rebuilds in the next 1000 steps): {} pair + {} wall contacts, {} candidate pairs, KE {:.3e} J, max overlap/r {:.3e}",
        s.len(),
        t0.elapsed().as_secs_f64(),
        st.pair_contacts,
        st.wall_contacts,
        model.neighbor().pair_count(),
        ke,
        st.max_overlap_ratio
    );
    let n = s.len() as u64;
    let state = (model, s);
    common::per_pool_size(c, "contacts_settled_deck", n * STEPS, &state, |(m, sp)| {
        for _ in 0..STEPS {
            dem::contact_only_step(m, sp, dem::DECK_DT, g);
        }
    });
}

criterion_group!(benches, contacts);
criterion_main!(benches);
