//! Bad scenario input gets a clear error naming the field, the value, the reason and the file
//! position — never a panic.

use coupling_scheduler::runner::{dem_inputs, locate_dem_error};
use coupling_scheduler::scenario::{DEFAULT_SCENARIO, ScenarioError, parse};

/// Builds the DEM system of a scenario text, returning the first error as text.
fn build(text: &str) -> Result<(), String> {
    let l = parse("test.ron", text).map_err(|e| e.to_string())?;
    let inp = dem_inputs(&l).map_err(|e| e.to_string())?;
    dem_bonds::system::DemSystem::new(inp.config.clone(), inp.materials.clone(), &inp.rods, &[])
        .map(|_| ())
        .map_err(|e| locate_dem_error(&l, &inp.material_names, e).to_string())
}

fn line_col_of(text: &str, needle: &str) -> (usize, usize) {
    let at = text
        .find(needle)
        .unwrap_or_else(|| panic!("`{needle}` not in the scenario"));
    let before = &text[..at];
    let line = before.matches('\n').count() + 1;
    let col = before.chars().rev().take_while(|&c| c != '\n').count() + 1;
    (line, col)
}

fn expect_error(text: &str, parts: &[&str]) {
    let err = build(text).expect_err("the scenario must be rejected");
    for p in parts {
        assert!(
            err.contains(p),
            "error message should contain `{p}`; it is: {err}"
        );
    }
}

#[test]
fn default_scenario_builds() {
    build(DEFAULT_SCENARIO).unwrap_or_else(|e| panic!("default scenario rejected: {e}"));
}

#[test]
fn unknown_field_is_a_parse_error_with_line_and_column() {
    let text = DEFAULT_SCENARIO.replacen("radius: 1.0e-3,", "raduis: 1.0e-3,", 1);
    let (line, col) = line_col_of(&text, "raduis");
    let err = parse("test.ron", &text).expect_err("typo must be rejected");
    match &err {
        ScenarioError::Parse {
            line: l,
            col: c,
            message,
            ..
        } => {
            assert!(
                message.contains("raduis"),
                "message should name the unknown field: {message}"
            );
            assert_eq!(
                (*l, *c),
                (line, col),
                "position of the typo: expected {line}:{col}, got {l}:{c} ({err})"
            );
        }
        other => panic!("expected a parse error, got {other}"),
    }
}

#[test]
fn negative_radius_names_field_value_and_position() {
    let text = DEFAULT_SCENARIO.replacen("radius: 1.0e-3,", "radius: -1.0e-3,", 1);
    let (line, col) = line_col_of(&text, "-1.0e-3");
    expect_error(
        &text,
        &[
            "rods[0].radius",
            "-1e-3",
            "> 0",
            &format!("test.ron:{line}:{col}"),
        ],
    );
}

#[test]
fn poisson_ratio_out_of_range_is_rejected() {
    let text = DEFAULT_SCENARIO.replacen("bond_poisson_ratio: 0.45", "bond_poisson_ratio: 0.5", 1);
    expect_error(&text, &["bond_poisson_ratio", "0.5", "(-1, 0.5)"]);
}

#[test]
fn restitution_out_of_range_is_rejected() {
    let text = DEFAULT_SCENARIO.replacen("restitution: 0.3", "restitution: 1.5", 1);
    expect_error(&text, &["contact.restitution", "1.5"]);
}

#[test]
fn time_step_above_the_limit_names_the_criterion() {
    let text = DEFAULT_SCENARIO.replacen("dt: Auto(fraction: 1.0)", "dt: Fixed(1.0e-3)", 1);
    expect_error(&text, &["time.dt", "Rayleigh", "allow_unstable_dt"]);
    let accepted = text.replacen(
        "dt: Fixed(1.0e-3)",
        "dt: Fixed(1.0e-3), allow_unstable_dt: true",
        1,
    );
    build(&accepted).unwrap_or_else(|e| panic!("the override must be accepted: {e}"));
}

#[test]
fn sphere_outside_domain_names_the_rod_and_sphere() {
    let text = DEFAULT_SCENARIO.replacen(
        "start: (0.031, 0.05, 0.03)",
        "start: (0.031, 0.05, 0.0995)",
        1,
    );
    expect_error(&text, &["rods[0].centreline", "not inside the domain"]);
}

#[test]
fn overlapping_rods_are_rejected_naming_both_spheres() {
    let text = DEFAULT_SCENARIO.replacen(
        "start: (0.05, 0.02, 0.002)",
        "start: (0.031, 0.05, 0.0305)",
        1,
    );
    expect_error(&text, &["overlap", "rod 0", "rod 1"]);
}

#[test]
fn unknown_material_lists_the_known_ones() {
    let text = DEFAULT_SCENARIO.replacen("material: \"gel\"", "material: \"gell\"", 1);
    expect_error(&text, &["rods[0].material", "gell", "\"gel\""]);
}

#[test]
fn syntax_error_reports_line_and_column() {
    let text = DEFAULT_SCENARIO.replacen("spheres: 20),", "spheres: 20,", 1);
    let err = parse("test.ron", &text).expect_err("syntax error must be rejected");
    assert!(
        matches!(err, ScenarioError::Parse { .. }),
        "expected a parse error, got {err}"
    );
}
