//! The anisotropic implicit drag (`DemSystem::set_external_drag_tensor`): a free sphere under
//! a held force relaxes along and across the lubrication normal exactly as
//! `m dv/dt = F − (c I + k n nᵀ) v` does, however stiff the normal part.

use dem_bonds::{DemSystem, FreeSphereSpec, estimate_time_step};
use glam::{DMat3, DVec3};
use validation::bonds::{config, material};

#[test]
fn tensor_drag_relaxes_each_direction_exactly() {
    let free = [FreeSphereSpec {
        material: 0,
        radius: 1e-6,
        position: DVec3::ZERO,
        velocity: DVec3::ZERO,
        omega: DVec3::ZERO,
        fixity: Default::default(),
    }];
    let dt = 0.5
        * estimate_time_step(&[material(0.0)], &[], &free)
            .unwrap()
            .limit;
    let mut sys = DemSystem::new(
        config(dt, DVec3::ZERO, false),
        vec![material(0.0)],
        &[],
        &free,
    )
    .expect("valid system");
    let m = sys.spheres().mass[0];
    let n = DVec3::new(0.0, 0.6, 0.8);
    // Stokes-like isotropic part with m/c = 200 Δt, and a normal part 1e4 times stiffer
    // (m/k = Δt/50: an explicit kick would be unstable).
    let c = m / (200.0 * dt);
    let k = 1e4 * c;
    let kn = DMat3::from_cols(n * (k * n.x), n * (k * n.y), n * (k * n.z));
    let f = DVec3::new(3.0, -1.0, 2.0) * (c * 1e-3);
    sys.set_external_loads(&[f], &[DVec3::ZERO]).unwrap();
    sys.set_external_drag_tensor(&[c], &[kn], &[0.0]).unwrap();
    let steps = 300u64;
    sys.advance(steps).unwrap();
    let t = steps as f64 * dt;
    let v = sys.spheres().velocity[0];
    let relax = |lam: f64, f: f64| (1.0 - (-lam * t / m).exp()) * f / lam;
    let (fn_, ft) = (f.dot(n), f - f.dot(n) * n);
    let exact = relax(c + k, fn_) * n + relax(c, 1.0) * ft;
    let err = (v - exact).length() / exact.length();
    assert!(
        err < 1e-12,
        "velocity after {steps} steps: exact {exact}, measured {v}, relative error {err:e}, tolerance 1e-12"
    );
    // A non-symmetric or indefinite tensor is refused, naming the field.
    let bad = DMat3::from_cols(DVec3::X, DVec3::ZERO, DVec3::ZERO) * -1.0;
    let e = sys
        .set_external_drag_tensor(&[c], &[bad], &[0.0])
        .unwrap_err()
        .to_string();
    assert!(
        e.contains("external_drag.anisotropic[0]") && e.contains("semi-definite"),
        "{e}"
    );
}
