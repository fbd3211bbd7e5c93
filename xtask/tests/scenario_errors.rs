//! Bad scenario input gets a clear error naming the field, the value, the reason and the file
//! position — never a panic.

use coupling_scheduler::runner::Run;
use coupling_scheduler::runner::{dem_inputs, locate_dem_error};
use coupling_scheduler::scenario::{DEFAULT_SCENARIO, ScenarioError, parse};

/// The DEM-only scenario the DEM error cases edit (the default before the coupled pore run).
const ROD_DROP: &str = include_str!("../../scenarios/rod-drop.ron");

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
    build(ROD_DROP).unwrap_or_else(|e| panic!("rod-drop scenario rejected: {e}"));
}

/// The coupled sections: a typo inside `flow` is a parse error at its position; a grid too
/// coarse for the spheres and a bad CFL are errors naming the `flow.` field.
#[test]
fn flow_section_errors_name_the_field() {
    let text = DEFAULT_SCENARIO.replacen("viscosity: 1.0e-3", "viscosty: 1.0e-3", 1);
    let (line, col) = line_col_of(&text, "viscosty");
    match parse("test.ron", &text) {
        Err(ScenarioError::Parse {
            line: l,
            col: c,
            message,
            ..
        }) => {
            assert!(message.contains("viscosty"), "message: {message}");
            assert_eq!((l, c), (line, col), "position of the typo");
        }
        other => panic!("expected a parse error, got {other:?}"),
    }
    let coarse = DEFAULT_SCENARIO.replacen("CellsAcrossHeight(40)", "CellsAcrossHeight(20)", 1);
    let l = parse("test.ron", &coarse).expect("parses");
    // Refused by the check, before the fluid is built or the run starts.
    let err = Run::new(l).err().expect("d_p/h = 3 must be refused");
    let msg = err.to_string();
    for want in ["flow.grid", "d_p/h", "min_cells_per_diameter"] {
        assert!(msg.contains(want), "error should contain `{want}`: {msg}");
    }
    let cfl = DEFAULT_SCENARIO.replacen("cfl: 0.5", "cfl: 1.5", 1);
    let err = Run::new(parse("test.ron", &cfl).expect("parses"))
        .err()
        .expect("cfl 1.5 refused");
    let msg = err.to_string();
    assert!(
        msg.contains("flow.coupling.cfl") && msg.contains("(0, 1]"),
        "{msg}"
    );
}

#[test]
fn unknown_field_is_a_parse_error_with_line_and_column() {
    let text = ROD_DROP.replacen("radius: 1.0e-3,", "raduis: 1.0e-3,", 1);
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
    let text = ROD_DROP.replacen("radius: 1.0e-3,", "radius: -1.0e-3,", 1);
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
    let text = ROD_DROP.replacen("bond_poisson_ratio: 0.45", "bond_poisson_ratio: 0.5", 1);
    expect_error(&text, &["bond_poisson_ratio", "0.5", "(-1, 0.5)"]);
}

#[test]
fn restitution_out_of_range_is_rejected() {
    let text = ROD_DROP.replacen("restitution: 0.3", "restitution: 1.5", 1);
    expect_error(&text, &["contact.restitution", "1.5"]);
}

#[test]
fn time_step_above_the_limit_names_the_criterion() {
    let text = ROD_DROP.replacen("dt: Auto(fraction: 1.0)", "dt: Fixed(1.0e-3)", 1);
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
    let text = ROD_DROP.replacen(
        "start: (0.031, 0.05, 0.03)",
        "start: (0.031, 0.05, 0.0995)",
        1,
    );
    expect_error(&text, &["rods[0].centreline", "not inside the domain"]);
}

#[test]
fn overlapping_rods_are_rejected_naming_both_spheres() {
    let text = ROD_DROP.replacen(
        "start: (0.05, 0.02, 0.002)",
        "start: (0.031, 0.05, 0.0305)",
        1,
    );
    expect_error(&text, &["overlap", "rod 0", "rod 1"]);
}

#[test]
fn unknown_material_lists_the_known_ones() {
    let text = ROD_DROP.replacen("material: \"gel\"", "material: \"gell\"", 1);
    expect_error(&text, &["rods[0].material", "gell", "\"gel\""]);
}

#[test]
fn syntax_error_reports_line_and_column() {
    let text = ROD_DROP.replacen("spheres: 20),", "spheres: 20,", 1);
    let err = parse("test.ron", &text).expect_err("syntax error must be rejected");
    assert!(
        matches!(err, ScenarioError::Parse { .. }),
        "expected a parse error, got {err}"
    );
}
