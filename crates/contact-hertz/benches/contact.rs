//! Cost of one contact evaluation (the DEM hot loop): kinematics + `contact_force`, sphere–sphere
//! and sphere–wall through the geometry crate.

use contact_hertz::{ContactKinematics, PairCoefficients, TangentialHistory, contact_force};
use criterion::{Criterion, criterion_group, criterion_main};
use geometry::{ConstrictionSpec, Geometry};
use glam::DVec3;
use std::hint::black_box;
use validation::contact::anchor_material;

fn bench(c: &mut Criterion) {
    let m = anchor_material(0.3, 0.5, 0.1);
    let coef = PairCoefficients::new(&m, &m);
    let (r, mass) = (1.5e-3, 3.5e-5);
    let xj = DVec3::new(2.0 * r - 2e-6, 1e-5, -2e-5);
    // The pair's kinematics with sphere i moving at `v`, spinning at `w` (sphere j at rest).
    let kin = |v: DVec3, w: DVec3| {
        ContactKinematics::sphere_sphere(
            black_box(DVec3::ZERO),
            black_box(xj),
            r,
            r,
            mass,
            mass,
            black_box(v),
            DVec3::ZERO,
            black_box(w),
            DVec3::ZERO,
        )
        .unwrap()
    };
    c.bench_function("sphere_sphere + contact_force (sticking, CDT)", |b| {
        let mut h = TangentialHistory::default();
        b.iter(|| {
            let k = kin(DVec3::new(1e-3, 0.0, 0.0), DVec3::new(0.0, 1.0, 0.0));
            let f = contact_force(&coef, &k, &mut h, 1e-5);
            h.shear *= 0.5; // keep the spring below the cap
            f
        })
    });
    c.bench_function("sphere_sphere + contact_force (sliding, CDT)", |b| {
        let mut h = TangentialHistory::default();
        b.iter(|| {
            let k = kin(DVec3::new(0.5, 0.0, 0.2), DVec3::new(0.0, 50.0, 0.0));
            contact_force(&coef, &k, &mut h, 1e-5)
        })
    });
    let geo = Geometry::constricted_channel(&ConstrictionSpec {
        length: 1e-3,
        width: 200e-6,
        height: 20e-6,
        throat_width: 40e-6,
        throat_length: 50e-6,
        taper_length: 60e-6,
        throat_x: 0.5e-3,
    })
    .unwrap();
    let (rs, ms) = (5e-6, 1e-12);
    c.bench_function(
        "constricted channel: sphere_contacts + sphere_wall + contact_force",
        |b| {
            let mut out = Vec::with_capacity(8);
            let mut h = TangentialHistory::default();
            b.iter(|| {
                out.clear();
                geo.sphere_contacts(black_box(DVec3::new(0.44e-3, -55e-6, 4.9e-6)), rs, &mut out);
                let mut f = DVec3::ZERO;
                for (_, sc) in &out {
                    if let Some(k) =
                        ContactKinematics::sphere_wall(sc, rs, ms, DVec3::X * 1e-3, DVec3::ZERO)
                    {
                        f += contact_force(&coef, &k, &mut h, 1e-8).force_i;
                    }
                }
                f
            })
        },
    );
}

criterion_group!(benches, bench);
criterion_main!(benches);
