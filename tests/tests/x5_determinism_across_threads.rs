//! X5: the full DEM is bitwise identical on 1 and 2 rayon threads.

use validation::assert_checks;

#[test]
fn x5_determinism_across_threads() {
    assert_checks(&validation::cross::x5_determinism_across_threads());
}
