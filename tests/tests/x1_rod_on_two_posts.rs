//! X1: a rod on two cylindrical posts sags like a simply supported beam.

use validation::assert_checks;

#[test]
fn x1_rod_on_two_posts() {
    assert_checks(&validation::cross::x1_rod_on_two_posts());
}
