//! REFERENCES.md B1–B6 (bond mechanics), asserted with the shared `validation` records.

use validation::assert_checks;
use validation::bonds as v;

#[test]
fn b1_axial() {
    assert_checks(&v::b1_axial());
}

#[test]
fn b2_cantilever_tip_load() {
    assert_checks(&v::b2_cantilever_tip_load());
}

#[test]
fn b3_self_weight() {
    assert_checks(&v::b3_self_weight());
}

#[test]
fn b4_natural_frequency() {
    assert_checks(&v::b4_natural_frequency());
}

#[test]
fn b5_torsion() {
    assert_checks(&v::b5_torsion());
}

#[test]
fn b6_stable_step() {
    assert_checks(&v::b6_stable_step());
}
