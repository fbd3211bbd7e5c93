//! Validation cases of REFERENCES.md §C (the same functions `cargo xtask validate` runs).

use ::validation::assert_checks;
use fluid_ib::validation::{self as cases, DuctCase};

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
