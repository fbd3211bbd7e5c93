//! The LIGGGHTS anchor deck (`anchors/liggghts/settle.in`) in its settled state, stepped by the
//! full `DemSystem` (velocity Verlet, orientation, contacts, walls, gravity): sphere-steps per
//! second on rayon pools of 1 and 2 threads (DESIGN §6).
//!
//! The bed is settled once per run (`DECK_SETTLE_STEPS` = 20000 steps, as the deck;
//! `RODFLOW_SETTLE_STEPS` overrides): `DemSystem` has no state restore yet, so the settled state
//! cannot be cached across runs (the contact-only `contacts` bench caches its own).

use criterion::{Criterion, criterion_group, criterion_main};

use bench_cases::dem;

mod common;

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
    common::per_pool_size(c, "settle", n * STEPS, &sys, |s| {
        s.advance(STEPS).expect("step");
    });
}

criterion_group!(benches, settle);
criterion_main!(benches);
