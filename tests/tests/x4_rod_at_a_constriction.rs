//! X4: a rod thrown at a pore constriction is stopped across it and passes along it.

use validation::assert_checks;

#[test]
fn x4_rod_at_a_constriction() {
    assert_checks(&validation::cross::x4_rod_at_a_constriction());
}
