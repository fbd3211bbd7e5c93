//! The DEM-only scenario (scenarios/rod-drop.ron, the default before the coupled pore run) runs to
//! completion and ends in the physically expected state.

use validation::{Check, Tolerance, assert_checks};

#[test]
fn default_scenario_runs_and_rods_come_to_rest_where_expected() {
    let out = std::env::temp_dir().join(format!("rodflow-default-run-{}", std::process::id()));
    let rod_drop =
        std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../scenarios/rod-drop.ron");
    let s =
        xtask::run::run(Some(&rod_drop), Some(out.clone()), true).expect("rod-drop scenario runs");
    assert_eq!(s.status, "completed");
    assert!(out.join("summary.json").is_file(), "summary.json written");

    // Rod 1 lies flat on the plate: every sphere carries its own weight, so its lowest point is
    // −δ with the static Hertz overlap δ = (3 m g / (4 E* √r))^(2/3) (sphere vs plate material,
    // both E = 1 MPa, ν = 0.45 in default.ron). Friction locks in a little bending from the
    // landing, so the deepest sphere may press ~1–2 % harder: tolerance 3 %.
    let (r, rho, g, e, nu) = (1.0e-3_f64, 2500.0_f64, 9.81_f64, 1.0e6_f64, 0.45_f64);
    let m = 4.0 / 3.0 * std::f64::consts::PI * r.powi(3) * rho;
    let e_star = 1.0 / (2.0 * (1.0 - nu * nu) / e);
    let delta = (3.0 * m * g / (4.0 * e_star * r.sqrt())).powf(2.0 / 3.0);
    let rod1 = &s.rods[1];
    let rod0 = &s.rods[0];
    assert_checks(&[
        Check::new(
            "default scenario",
            "rod 1 on the plate: depth of the lowest point (m) vs static Hertz overlap",
            delta,
            -rod1.lowest_point,
            Tolerance::Relative(0.03),
        ),
        Check::new(
            "default scenario",
            "rod 1 centre-of-mass speed at the end (m/s)",
            1e-5,
            rod1.speed,
            Tolerance::AtMost,
        ),
        // Rod 0 was dropped centred across the post (top at z = 20 mm): it must hang over the
        // post's top, not fall through it or off it.
        Check::new(
            "default scenario",
            "rod 0 on the post: centre-of-mass height (m) above the post top minus r",
            0.02 - 1.0e-3,
            rod0.centre_of_mass[2],
            Tolerance::AtLeast,
        ),
        Check::new(
            "default scenario",
            "rod 0 draped over the post: end-to-end / contour length (bent, < 1)",
            0.999,
            rod0.end_to_end_ratio,
            Tolerance::AtMost,
        ),
    ]);
    let _ = std::fs::remove_dir_all(out);
}
