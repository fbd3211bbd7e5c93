//! REFERENCES.md §A closed-form checks A1–A5 (the same functions `cargo xtask validate` runs).

use ::validation::assert_checks;
use contact_hertz::validation as cases;

#[test]
fn a1_hertz_impact() {
    assert_checks(&cases::a1_hertz_impact());
}

#[test]
fn a2_restitution() {
    assert_checks(&cases::a2_restitution());
}

#[test]
fn a3_oblique_impact() {
    assert_checks(&cases::a3_oblique_impact());
}

#[test]
fn a4_slip_cessation() {
    assert_checks(&cases::a4_slip_cessation());
}

#[test]
fn a5_rolling_friction() {
    assert_checks(&cases::a5_rolling_friction());
}

#[test]
fn liggghts_trajectories() {
    assert_checks(&cases::e1_liggghts_trajectories());
}
