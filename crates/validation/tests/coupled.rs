//! Validation cases of REFERENCES.md §D (the same functions `cargo xtask validate` runs).

use validation::assert_checks;
use validation::coupled as cases;

#[test]
fn d1_settling() {
    assert_checks(&cases::d1_settling());
}

#[test]
fn d2_shear() {
    assert_checks(&cases::d2_shear());
}

#[test]
fn d6_wall_shear() {
    assert_checks(&cases::d6_wall_shear());
}

#[test]
fn d7_clog() {
    assert_checks(&cases::d7_clog());
}

#[test]
fn d5_lubrication() {
    assert_checks(&cases::d5_lubrication());
}
