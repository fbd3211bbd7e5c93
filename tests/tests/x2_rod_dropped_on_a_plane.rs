//! X2: a tilted rod dropped on a plane comes to rest on its Hertz contacts.

use validation::assert_checks;

#[test]
fn x2_rod_dropped_on_a_plane() {
    assert_checks(&validation::cross::x2_rod_dropped_on_a_plane());
}
