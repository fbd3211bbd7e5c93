//! REFERENCES.md §A closed-form checks A1–A5 (the same functions `cargo xtask validate` runs).

use validation::assert_checks;
use validation::contact as cases;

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

#[test]
fn all_cases_have_a_prefix() {
    let all = cases::all();
    for p in ["A1 ", "A2 ", "A3 ", "A4 ", "A5 ", "E1 "] {
        assert!(
            all.iter().any(|c| c.case.starts_with(p)),
            "no case starting with {p}"
        );
    }
    assert!(all.iter().all(|c| c.pass()), "a validation case fails");
}
