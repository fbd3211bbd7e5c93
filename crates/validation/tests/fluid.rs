//! Validation cases of REFERENCES.md §C (the same functions `cargo xtask validate` runs).

use validation::assert_checks;
use validation::fluid::{self as cases, DuctCase};

#[test]
fn c1_duct_body_force() {
    assert_checks(&cases::c1_duct_case(DuctCase::BodyForce));
}

#[test]
fn c1_duct_pressure_drop() {
    assert_checks(&cases::c1_duct_case(DuctCase::PressureDrop));
}

#[test]
fn c1_duct_geometry_walls() {
    assert_checks(&cases::c1_duct_case(DuctCase::GeometryWalls));
}

/// C2 at 64² (the `all()` row runs 128²); same tolerance 0.01 on max |Δu|, |Δv| vs Ghia.
#[test]
fn c2_cavity_64() {
    assert_checks(&cases::c2_cavity_checks(64, 0.01));
}

#[test]
fn c7_taylor_green() {
    assert_checks(&cases::c7_taylor_green());
}

#[test]
fn c3_cylinder() {
    assert_checks(&cases::c3_cylinder());
}

#[test]
fn c4_periodic_array() {
    assert_checks(&cases::c4_periodic_array());
}

#[test]
fn c5_rotating_sphere() {
    assert_checks(&cases::c5_rotating_sphere());
}

#[test]
fn c6_wall_drag() {
    assert_checks(&cases::c6_wall_drag());
}

#[test]
fn ib_smoothness() {
    assert_checks(&cases::smoothness());
}

#[test]
fn touching_sphere_pair() {
    assert_checks(&cases::touching_pair());
}

/// The far-field boundary data used by C6: Blake's solution vanishes on the wall and is
/// divergence-free.
#[test]
fn blake_solution_properties() {
    use glam::DVec3;
    let x0 = DVec3::new(0.3, 2.0, -0.2);
    for f in [DVec3::X, DVec3::Y, DVec3::new(0.3, -0.4, 0.8)] {
        for x in [DVec3::new(1.0, 0.0, 0.5), DVec3::new(-3.0, 0.0, 2.0)] {
            let u = cases::blake_velocity(x, x0, f, 1e-3);
            assert!(
                u.length() < 1e-9 * cases::blake_velocity(x + DVec3::Y, x0, f, 1e-3).length(),
                "u on wall = {u:?}"
            );
        }
        let x = DVec3::new(1.3, 1.1, -0.7);
        let e = 1e-5;
        let mut div = 0.0;
        for k in 0..3 {
            let mut d = DVec3::ZERO;
            d[k] = e;
            div += (cases::blake_velocity(x + d, x0, f, 1.0)[k]
                - cases::blake_velocity(x - d, x0, f, 1.0)[k])
                / (2.0 * e);
        }
        let scale = cases::blake_velocity(x, x0, f, 1.0).length();
        assert!(div.abs() < 1e-6 * scale, "div = {div:e} (|u| = {scale:e})");
    }
}
