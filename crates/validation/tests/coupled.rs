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

#[test]
fn d3_jeffery_4_spheres() {
    let (n, c, f) = cases::rods::D3_GRIDS[0];
    assert_checks(&cases::rods::d3_rod(n, c, f));
}

#[test]
fn d3_jeffery_6_spheres() {
    let (n, c, f) = cases::rods::D3_GRIDS[1];
    assert_checks(&cases::rods::d3_rod(n, c, f));
}

#[test]
fn d3_jeffery_8_spheres() {
    let (n, c, f) = cases::rods::D3_GRIDS[2];
    assert_checks(&cases::rods::d3_rod(n, c, f));
}

#[test]
fn d4_bending() {
    assert_checks(&cases::rods::d4_bending());
}
