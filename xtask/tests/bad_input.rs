//! Issue #11, one test per class of bad input: unknown fields in enum variants, keys written
//! twice, names used as paths, counts before allocation, runs that cannot finish, derived
//! quantities that overflow or underflow, errors with a place, huge numbers in messages.
//! Each asserts the field named, the reason and, where it matters, the file position.

use coupling_scheduler::runner::Run;
use coupling_scheduler::scenario::{DEFAULT_SCENARIO, ScenarioError, parse};

/// The DEM-only scenario.
const ROD_DROP: &str = include_str!("../../scenarios/rod-drop.ron");

/// `text` with `from` replaced once (which must be present).
fn edit(text: &str, from: &str, to: &str) -> String {
    assert!(text.contains(from), "`{from}` not in the scenario");
    text.replacen(from, to, 1)
}

/// Parses and builds (as `cargo xtask check`), returning the error.
fn rejected(text: &str) -> ScenarioError {
    match parse("test.ron", text) {
        Err(e) => e,
        Ok(l) => match Run::new(l) {
            Err(e) => e,
            Ok(_) => panic!("the scenario must be rejected"),
        },
    }
}

/// Asserts that the error names `field` (as its field path) and that its text contains every
/// one of `parts`.
fn assert_names(e: &ScenarioError, field: &str, parts: &[&str]) {
    let named = match e {
        ScenarioError::Invalid { field, .. } | ScenarioError::Parse { field, .. } => field,
        ScenarioError::Read { .. } => panic!("expected a located error, got {e}"),
    };
    assert_eq!(named, field, "field named by the error; the error is: {e}");
    let msg = e.to_string();
    for p in parts {
        assert!(msg.contains(p), "error should contain `{p}`; it is: {msg}");
    }
}

/// 1-based line:column of the first `needle`.
fn pos_of(text: &str, needle: &str) -> String {
    let at = text.find(needle).expect("needle present");
    let before = &text[..at];
    let line = before.matches('\n').count() + 1;
    let col = before.chars().rev().take_while(|&c| c != '\n').count() + 1;
    format!("{line}:{col}")
}

#[test]
fn unknown_fields_inside_enum_variants_are_errors() {
    let cases = [
        (
            ROD_DROP,
            "dt: Auto(fraction: 1.0)",
            "dt: Auto(fraction: 1.0, safety: 0.5)",
            "safety",
            "time.dt.safety",
        ),
        (
            ROD_DROP,
            "normal: (0.0, 0.0, 1.0))",
            "normal: (0.0, 0.0, 1.0), thickness: 1.0)",
            "thickness",
            "walls[0].shape.thickness",
        ),
        (
            ROD_DROP,
            "radius: 0.004, free: Outside)",
            "radius: 0.004, free: Outside, height: 1.0)",
            "height",
            "walls[1].shape.height",
        ),
        (
            ROD_DROP,
            "direction: (1.0, 0.0, 0.0), spheres: 20)",
            "direction: (1.0, 0.0, 0.0), spheres: 20, spacing: 1.0)",
            "spacing",
            "rods[0].centreline.spacing",
        ),
        (
            DEFAULT_SCENARIO,
            "Adaptive(dt_max: 1.0e-4)",
            "Adaptive(dt_max: 1.0e-4, dt_min: 1.0)",
            "dt_min",
            "flow.coupling.fluid_step.dt_min",
        ),
        (
            DEFAULT_SCENARIO,
            "PressureDrop(pressure: 10.0)",
            "PressureDrop(pressure: 10.0, gradient: 1.0)",
            "gradient",
            "flow.boundaries.x.gradient",
        ),
    ];
    for (base, from, to, unknown, field) in cases {
        let text = edit(base, from, to);
        let e = rejected(&text);
        assert!(
            matches!(e, ScenarioError::Parse { .. }),
            "`{to}`: expected a parse error, got {e}"
        );
        assert_names(&e, field, &[unknown, &pos_of(&text, unknown)]);
    }
}

#[test]
fn keys_written_twice_are_errors_at_the_second() {
    const EXTRA: &str = "(bond_youngs_modulus: 1.0, bond_poisson_ratio: 0.3, density: 1.0, \
        bond_damping: 0.0, contact: (youngs_modulus: 1.0, poisson_ratio: 0.3, restitution: 0.5, \
        friction: 0.1, rolling_friction: 0.0))";
    // A struct field twice: serde's duplicate-field error, in that field.
    let text = edit(
        ROD_DROP,
        "    wall_material: (",
        &format!("    materials: {{ \"x\": {EXTRA} }},\n    wall_material: ("),
    );
    assert_names(
        &rejected(&text),
        "materials",
        &["duplicate field named `materials`"],
    );
    // The same material twice in the map (serde would keep the last one silently): an error
    // at the second, naming the first.
    let text = edit(
        ROD_DROP,
        "materials: {",
        &format!("materials: {{\n        \"gel\": {EXTRA},"),
    );
    let first = pos_of(&text, "\"gel\"");
    let second_at = text.find("\"gel\": (\n").expect("the original entry");
    let second = pos_of(&text[second_at..], "\"gel\"");
    let line: usize = text[..second_at].matches('\n').count() + 1;
    let col: usize = text[..second_at]
        .chars()
        .rev()
        .take_while(|&c| c != '\n')
        .count()
        + 1;
    assert_eq!(second, "1:1", "offset of the needle");
    assert_names(
        &rejected(&text),
        "materials.\"gel\"",
        &[
            "written twice",
            &format!("test.ron:{line}:{col}"),
            &format!("first at {first}"),
        ],
    );
}

#[test]
fn names_used_as_paths_are_checked_at_parse_time() {
    let long = "n".repeat(65);
    for bad in [
        "../x",
        "/abs/olute",
        "a/b",
        ".hidden",
        "-dash",
        "a\\u{0}b",
        "sp ace",
        "",
        &long,
    ] {
        let text = edit(ROD_DROP, "name: \"rod-drop\"", &format!("name: \"{bad}\""));
        let e = rejected(&text);
        assert_names(&e, "name", &[&pos_of(&text, &format!("\"{bad}\""))]);
    }
    let text = edit(ROD_DROP, "name: \"plate\"", "name: \"pl\\u{7}ate\"");
    assert_names(&rejected(&text), "walls[0].name", &["control characters"]);
    // Portable names are fine.
    let ok = edit(ROD_DROP, "name: \"rod-drop\"", "name: \"Rod_drop.v2-1\"");
    parse("test.ron", &ok).unwrap_or_else(|e| panic!("portable name refused: {e}"));
}

#[test]
fn counts_and_sizes_are_checked_before_allocating() {
    for count in ["18446744073709551615", "1000000000", "10000000"] {
        let text = edit(ROD_DROP, "spheres: 20)", &format!("spheres: {count})"));
        let t0 = std::time::Instant::now();
        let e = rejected(&text);
        assert!(
            t0.elapsed().as_secs_f64() < 1.0,
            "rejected in {:.3} s, expected < 1 s (before allocating)",
            t0.elapsed().as_secs_f64()
        );
        assert_names(&e, "rods[0].centreline.spheres", &["max_memory", "bytes"]);
    }
    let text = edit(
        DEFAULT_SCENARIO,
        "CellsAcrossHeight(40)",
        "CellsAcrossHeight(100000)",
    );
    assert_names(
        &rejected(&text),
        "flow.grid",
        &["fluid cells", "max_memory"],
    );
    let text = edit(
        DEFAULT_SCENARIO,
        "CellsAcrossHeight(40)",
        "Spacing(1.0e-300)",
    );
    assert_names(&rejected(&text), "flow.grid", &["max_memory"]);
    // The limit is a field.
    let text = edit(
        ROD_DROP,
        "    output:",
        "    max_memory: 1.0e3,\n    output:",
    );
    assert_names(
        &rejected(&text),
        "rods[0].centreline.spheres",
        &["max_memory = 1000"],
    );
}

#[test]
fn runs_that_cannot_finish_are_refused_naming_the_fields() {
    // End time: steps never saturate, the error names time.end and time.max_steps.
    let text = edit(ROD_DROP, "end: 1.0", "end: 1.0e308");
    let e = rejected(&text);
    let msg = e.to_string();
    for want in [
        "time.end = 1e308",
        "time.max_steps = 1000000000",
        "DEM steps",
    ] {
        assert!(msg.contains(want), "error should contain `{want}`: {msg}");
    }
    assert!(
        !msg.contains("18446744073709551615"),
        "saturated count in: {msg}"
    );
    // A fixed step far below the limit: blames time.dt.
    let text = edit(ROD_DROP, "dt: Auto(fraction: 1.0)", "dt: Fixed(1.0e-300)");
    assert_names(&rejected(&text), "time.dt", &["1e-300", "time.max_steps"]);
    // A stiff contact material with the automatic step: blames the modulus.
    let text = edit(
        ROD_DROP,
        "youngs_modulus: 1.0e6,",
        "youngs_modulus: 1.0e308,",
    );
    assert_names(
        &rejected(&text),
        "materials.\"gel\".contact.youngs_modulus",
        &["Rayleigh", "time.max_steps", "1e308"],
    );
    // The limit itself: 100 steps refused, the default accepts the scenario.
    let text = edit(ROD_DROP, "end: 1.0,", "end: 1.0, max_steps: 100,");
    assert_names(
        &rejected(&text),
        "time.end",
        &["time.max_steps = 100", "Rayleigh"],
    );
    let run = Run::new(parse("test.ron", ROD_DROP).expect("parses")).expect("builds");
    let est = run.estimate();
    assert_eq!(
        est.dem_steps,
        run.total_steps(),
        "estimate's steps vs the run's"
    );
    let shown = est.to_string();
    assert!(
        shown.contains(&format!("{} DEM steps", run.total_steps())) && shown.contains("wall time"),
        "estimate line: {shown}"
    );
    // A coupled run whose interval cap needs too many intervals.
    let text = edit(DEFAULT_SCENARIO, "dt_max: 1.0e-4", "dt_max: 1.0e-300");
    assert_names(
        &rejected(&text),
        "flow.coupling.fluid_step.dt_max",
        &["coupling intervals", "time.max_steps"],
    );
}

#[test]
fn derived_quantities_are_finite_and_blame_the_input() {
    let cases = [
        (
            "bond_youngs_modulus: 2.0e5",
            "bond_youngs_modulus: 5.0e-324",
            "materials.\"gel\".bond_youngs_modulus",
            "bond normal stiffness",
        ),
        (
            "bond_youngs_modulus: 2.0e5",
            "bond_youngs_modulus: 1.0e308",
            "materials.\"gel\".bond_youngs_modulus",
            "",
        ),
        (
            "density: 2500.0",
            "density: 5.0e-324",
            "materials.\"gel\".density",
            "sphere mass",
        ),
        (
            "youngs_modulus: 1.0e6,\n                poisson",
            "youngs_modulus: 5.0e-324,\n                poisson",
            "materials.\"gel\".contact.youngs_modulus",
            "",
        ),
    ];
    for (from, to, field, what) in cases {
        let e = rejected(&edit(ROD_DROP, from, to));
        assert_names(&e, field, &[what, "must be"]);
        let msg = e.to_string();
        assert!(!msg.contains("time` = 0"), "blames time: {msg}");
        assert!(
            !msg.contains("coincide"),
            "claims coinciding spheres: {msg}"
        );
    }
    // A wall modulus that makes the walls as soft as nothing.
    let e = rejected(&edit(
        ROD_DROP,
        "    wall_material: (\n        youngs_modulus: 1.0e6,",
        "    wall_material: (\n        youngs_modulus: 5.0e-324,",
    ));
    assert_names(
        &e,
        "wall_material.youngs_modulus",
        &["wall contact modulus"],
    );
    // A radius that underflows r³: blames the radius.
    let text = ROD_DROP.replace("radius: 1.0e-3,", "radius: 1.0e-120,");
    let e = rejected(&text);
    assert_names(&e, "rods[0].radius", &["must be finite and > 0"]);
    // 1e308 radius: the sphere does not fit, not "spheres coincide".
    let e = rejected(&edit(ROD_DROP, "radius: 1.0e-3,", "radius: 1.0e308,"));
    assert_names(&e, "rods[0].radius", &["larger than the domain"]);
}

#[test]
fn wall_and_pair_overlaps_name_rod_sphere_and_wall_with_positions() {
    // Rod 1 moved onto the line of the post (walls[1]).
    let text = edit(
        ROD_DROP,
        "start: (0.05, 0.02, 0.002)",
        "start: (0.035, 0.05, 0.002)",
    );
    let e = rejected(&text);
    let wall_pos = pos_of(&text, "(name: \"post\"");
    assert_names(
        &e,
        "rods[1].centreline",
        &["rod 1, sphere", "wall `post`", "walls[1]", &wall_pos],
    );
    let text = edit(
        ROD_DROP,
        "start: (0.05, 0.02, 0.002)",
        "start: (0.031, 0.05, 0.0305)",
    );
    let e = rejected(&text);
    assert_names(&e, "rods[0].centreline", &["rods[1].centreline", "rod 1"]);
    let ScenarioError::Invalid { pos, .. } = &e else {
        panic!("expected an invalid-value error, got {e}");
    };
    assert_ne!(pos, "4:1", "a place inside the rods, not the file start");
}

#[test]
fn huge_numbers_are_printed_in_exponent_form() {
    for (from, to) in [
        ("max: (0.1, 0.1, 0.1)", "max: (0.1, 0.1, -1.0e308)"),
        ("radius: 1.0e-3,", "radius: -1.0e308,"),
        ("restitution: 0.3", "restitution: 1.0e308"),
    ] {
        let msg = rejected(&edit(ROD_DROP, from, to)).to_string();
        let longest = msg
            .split(|c: char| !(c.is_ascii_digit() || c == '.'))
            .map(str::len)
            .max()
            .unwrap_or(0);
        assert!(
            longest <= 24,
            "`{to}`: a {longest}-character number in the message: {msg}"
        );
        assert!(msg.contains("1e308"), "`{to}`: the value as 1e308: {msg}");
    }
}

#[test]
fn docs_breakage_example_parses() {
    let docs = include_str!("../../docs/scenarios.md");
    let at = docs
        .find("```ron\n\"brittle\"")
        .expect("the breakage example in docs/scenarios.md");
    let block = &docs[at + 7..];
    let block = &block[..block.find("```").expect("end of the block")];
    let text = edit(ROD_DROP, "materials: {", &format!("materials: {{\n{block}"));
    let l = parse("test.ron", &text).unwrap_or_else(|e| panic!("docs example refused: {e}"));
    let b = l.scenario.materials["brittle"]
        .breakage
        .expect("breakage parsed as given");
    assert_eq!(
        (b.normal_strength, b.shear_strength),
        (1.0e4, 1.0e4),
        "strengths (normal, shear) from the docs example"
    );
    Run::new(l).unwrap_or_else(|e| panic!("docs example does not build: {e}"));
}

#[test]
fn a_wall_through_a_periodic_face_must_continue_through_the_other() {
    // The default pore, periodic along x: the teeth sit mid-channel, so a post through the
    // low x face only is solid next to one periodic face and free next to the other.
    let periodic = edit(
        DEFAULT_SCENARIO,
        "x: PressureDrop(pressure: 10.0),",
        "x: PeriodicFlowRate(flow_rate: 1.0e-13),",
    );
    let l = parse("test.ron", &periodic).expect("parses");
    Run::new(l).unwrap_or_else(|e| panic!("teeth away from the periodic faces refused: {e}"));
    let post = edit(
        &periodic,
        "    walls: [",
        "    walls: [\n        (name: \"inlet post\", shape: Cylinder(start: (-5.0e-6, 5.0e-6, 0.0), end: (5.0e-6, 5.0e-6, 0.0), radius: 3.0e-6, free: Outside)),",
    );
    let e = rejected(&post);
    assert_names(
        &e,
        "flow.boundaries.x",
        &["wall `inlet post` (walls[0])", "periodic faces normal to x"],
    );
    // Through a no-slip face the wall is clipped (the default's teeth cross floor and
    // ceiling): accepted.
    let clipped = edit(&post, "PeriodicFlowRate(flow_rate: 1.0e-13)", "Walls");
    Run::new(parse("test.ron", &clipped).expect("parses"))
        .unwrap_or_else(|e| panic!("a wall through a no-slip face refused: {e}"));
}
