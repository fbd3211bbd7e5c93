//! 1000 rods × 20 bonded spheres (r = 1.5 mm, soft rods E_b = 5 MPa) settling as a log pile in
//! an open box under gravity, with contacts: sphere-steps per second on rayon pools of 1 and 2
//! threads (DESIGN §6). Measured after `WARMUP` steps, when the layers are in contact.

use criterion::{Criterion, criterion_group, criterion_main};

use bench_cases::dem;

mod common;

const STEPS: u64 = 50;
const WARMUP: u64 = 2000;

fn rods(c: &mut Criterion) {
    let t0 = std::time::Instant::now();
    let mut sys = dem::rods_system(1000, 20).expect("rods");
    sys.advance(WARMUP).expect("warm-up");
    let st = sys.contact_stats().unwrap_or_default();
    eprintln!(
        "rods: {} spheres, {} bonds, after {WARMUP} steps ({:.1} s): {} pair + {} wall contacts",
        sys.spheres().len(),
        sys.bonds().len(),
        t0.elapsed().as_secs_f64(),
        st.pair_contacts,
        st.wall_contacts
    );
    let n = sys.spheres().len() as u64;
    common::per_pool_size(c, "rods", n * STEPS, &sys, |s| {
        s.advance(STEPS).expect("step");
    });
}

criterion_group!(benches, rods);
criterion_main!(benches);
