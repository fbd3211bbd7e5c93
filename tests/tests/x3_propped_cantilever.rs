//! X3: a clamped rod propped on a block: the prop reaction of the propped cantilever.

use validation::assert_checks;

#[test]
fn x3_propped_cantilever() {
    assert_checks(&validation::cross::x3_propped_cantilever());
}
