//! The checks a parsed scenario passes before anything is built: names (one becomes a
//! directory), counts and the memory estimate (before any allocation), geometry that the
//! sphere positions are computed from, and the ranges that need no solver (the solvers
//! re-check what they own). Also the number formatting of error messages ([`fmt_num`],
//! [`tidy_numbers`]): `1e308`, never 309 digits.

use super::{CentrelineSpec, ContactMaterialSpec, DtSpec, Loaded, Scenario, ScenarioError};
use crate::setup::GridSpec;

/// Longest name accepted (characters), for the scenario name and the wall and material names.
pub const MAX_NAME_CHARS: usize = 64;
/// Longest description accepted (characters).
pub const MAX_DESCRIPTION_CHARS: usize = 4096;
/// Estimated bytes per sphere (state arrays, neighbour list, contact histories).
pub const BYTES_PER_SPHERE: f64 = 2048.0;
/// Estimated bytes per bond (parameters, state, loads, incidence).
pub const BYTES_PER_BOND: f64 = 512.0;
/// Estimated bytes per fluid cell (fields, BDF2 history, operators, multigrid, direct factor):
/// the peak resident memory of the default pore run was 970 B per cell at 128 000 cells and
/// 880 B at 432 000 (d_p/h = 6 and 9, whole process), so 1024 B bounds it from above.
pub const BYTES_PER_CELL: f64 = 1024.0;
/// Most progress samples (`output.samples`).
pub const MAX_SAMPLES: usize = 1_000_000;

/// Most recorded frames (`output.frames`).
pub const MAX_FRAMES: usize = 1_000_000;

/// A number for a message: plain for ordinary magnitudes, exponent form (`1e308`, `5e-324`)
/// for very large or very small ones.
pub fn fmt_num(x: f64) -> String {
    let a = x.abs();
    if x.is_finite() && a != 0.0 && !(1e-4..1e15).contains(&a) {
        format!("{x:e}")
    } else {
        format!("{x}")
    }
}

/// Rewrites every run of digits in `s` longer than 24 characters (how Rust's `{}` prints
/// 1e308 or 5e-324) in exponent form, so no message carries a 309-digit number.
pub fn tidy_numbers(s: &str) -> String {
    let is_num = |c: char| c.is_ascii_digit() || c == '.';
    let mut out = String::with_capacity(s.len().min(512));
    let mut rest = s;
    while let Some(start) = rest.find(|c: char| c.is_ascii_digit()) {
        let (head, tail) = rest.split_at(start);
        out.push_str(head);
        let len = tail.find(|c: char| !is_num(c)).unwrap_or(tail.len());
        let run = &tail[..len];
        match run.parse::<f64>() {
            Ok(v) if len > 24 => out.push_str(&format!("{v:e}")),
            _ => out.push_str(run),
        }
        rest = &tail[len..];
    }
    out.push_str(rest);
    out
}

/// What a scenario would allocate, estimated from its counts before anything is built.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct MemoryEstimate {
    /// Spheres (summed in floating point: no overflow).
    pub spheres: f64,
    /// Bonds.
    pub bonds: f64,
    /// Fluid cells (0 for a DEM-only run).
    pub cells: f64,
    /// Estimated bytes.
    pub bytes: f64,
}

/// The memory estimate of a scenario: [`BYTES_PER_SPHERE`], [`BYTES_PER_BOND`] and
/// [`BYTES_PER_CELL`] times the counts (infinite when a count is).
pub fn memory_estimate(s: &Scenario) -> MemoryEstimate {
    let (mut spheres, mut bonds) = (0.0f64, 0.0f64);
    for r in &s.rods {
        let n = sphere_count(&r.centreline) as f64;
        spheres += n;
        bonds += (n - 1.0).max(0.0);
    }
    let cells = s.flow.as_ref().map_or(0.0, |f| {
        let edge = |k: usize| s.domain.max[k] - s.domain.min[k];
        let h = match f.grid {
            GridSpec::Spacing(h) => h,
            GridSpec::CellsAcrossHeight(n) => edge(2) / n as f64,
        };
        // Whole cells (round-off of an exact fit does not add a layer).
        (0..3)
            .map(|k| (edge(k) / h * (1.0 - 1e-9)).ceil().max(1.0))
            .product()
    });
    let bytes = spheres * BYTES_PER_SPHERE + bonds * BYTES_PER_BOND + cells * BYTES_PER_CELL;
    MemoryEstimate {
        spheres,
        bonds,
        cells,
        bytes: if bytes.is_nan() { f64::INFINITY } else { bytes },
    }
}

fn sphere_count(c: &CentrelineSpec) -> usize {
    match c {
        CentrelineSpec::Straight { spheres, .. } | CentrelineSpec::Polyline { spheres, .. } => {
            *spheres
        }
    }
}

fn vec3_finite(v: &[f64; 3]) -> bool {
    v.iter().all(|x| x.is_finite())
}

fn fmt3(v: &[f64; 3]) -> String {
    format!("({}, {}, {})", fmt_num(v[0]), fmt_num(v[1]), fmt_num(v[2]))
}

fn check_contact(l: &Loaded, path: &str, c: &ContactMaterialSpec) -> Result<(), ScenarioError> {
    c.material().validate().map_err(|e| match e {
        contact_hertz::ContactError::InvalidMaterial {
            field,
            value,
            reason,
        } => l.invalid(&format!("{path}.{field}"), fmt_num(value), reason),
    })
}

/// A name shown in messages and output: non-empty, at most [`MAX_NAME_CHARS`], no control
/// characters.
fn check_label(l: &Loaded, field: &str, name: &str) -> Result<(), ScenarioError> {
    let shown = format!("{:?}", name.chars().take(80).collect::<String>());
    if name.trim().is_empty() {
        return Err(l.invalid(field, shown, "must not be empty"));
    }
    if name.chars().count() > MAX_NAME_CHARS {
        return Err(l.invalid(
            field,
            shown,
            format!("longer than {MAX_NAME_CHARS} characters"),
        ));
    }
    if name.chars().any(char::is_control) {
        return Err(l.invalid(field, shown, "must not contain control characters"));
    }
    Ok(())
}

/// Names and free text: the scenario name becomes the output directory `out/<name>/`, so it
/// must be a portable file name (letters, digits, `.`, `_`, `-`; starting with a letter or
/// digit; no `/`, no `..`).
fn check_names(l: &Loaded) -> Result<(), ScenarioError> {
    let s = &l.scenario;
    check_label(l, "name", &s.name)?;
    let portable = |c: char| c.is_ascii_alphanumeric() || matches!(c, '.' | '_' | '-');
    if !s.name.chars().all(portable) || !s.name.starts_with(|c: char| c.is_ascii_alphanumeric()) {
        return Err(l.invalid(
            "name",
            format!("{:?}", s.name),
            "the name becomes the output directory: use letters, digits, `.`, `_`, `-`, \
             starting with a letter or digit",
        ));
    }
    if s.description.chars().count() > MAX_DESCRIPTION_CHARS {
        return Err(l.invalid(
            "description",
            format!("{} characters", s.description.chars().count()),
            format!("longer than {MAX_DESCRIPTION_CHARS} characters"),
        ));
    }
    if s.description
        .chars()
        .any(|c| c.is_control() && c != '\n' && c != '\t')
    {
        return Err(l.invalid(
            "description",
            "(text)",
            "must not contain control characters",
        ));
    }
    for name in s.materials.keys() {
        check_label(l, &format!("materials.{name:?}"), name)?;
    }
    for (k, w) in s.walls.iter().enumerate() {
        check_label(l, &format!("walls[{k}].name"), &w.name)?;
    }
    Ok(())
}

/// Counts and the memory estimate, before anything is allocated.
fn check_counts(l: &Loaded) -> Result<(), ScenarioError> {
    let s = &l.scenario;
    if !(s.max_memory.is_finite() && s.max_memory > 0.0) {
        return Err(l.invalid(
            "max_memory",
            fmt_num(s.max_memory),
            "must be finite and > 0",
        ));
    }
    if s.output.samples == 0 || s.output.samples > MAX_SAMPLES {
        return Err(l.invalid(
            "output.samples",
            s.output.samples,
            format!("must be in 1..={MAX_SAMPLES}"),
        ));
    }
    if s.output.frames > MAX_FRAMES {
        return Err(l.invalid(
            "output.frames",
            s.output.frames,
            format!("must be at most {MAX_FRAMES}"),
        ));
    }
    if s.output.slice_axis > 2 {
        return Err(l.invalid(
            "output.slice_axis",
            s.output.slice_axis,
            "must be 0 (x), 1 (y) or 2 (z)",
        ));
    }
    if let Some(at) = s.output.slice_at {
        let a = s.output.slice_axis;
        let (lo, hi) = (s.domain.min[a], s.domain.max[a]);
        if !(at.is_finite() && at >= lo && at <= hi) {
            return Err(l.invalid(
                "output.slice_at",
                fmt_num(at),
                format!(
                    "must lie inside the domain along axis {a}: [{}, {}] m",
                    fmt_num(lo),
                    fmt_num(hi)
                ),
            ));
        }
    }
    let est = memory_estimate(s);
    if est.bytes > s.max_memory {
        // Blame the largest single contribution: a rod's sphere count or the grid.
        let mut blame = (String::from("rods"), 0.0f64, String::new());
        for (k, r) in s.rods.iter().enumerate() {
            let n = sphere_count(&r.centreline) as f64;
            if n * BYTES_PER_SPHERE > blame.1 {
                blame = (
                    format!("rods[{k}].centreline.spheres"),
                    n * BYTES_PER_SPHERE,
                    fmt_num(n),
                );
            }
        }
        if est.cells * BYTES_PER_CELL > blame.1 {
            blame = (
                "flow.grid".into(),
                est.cells * BYTES_PER_CELL,
                format!("{} cells", fmt_num(est.cells)),
            );
        }
        return Err(l.invalid(
            &blame.0,
            blame.2,
            format!(
                "the run would need about {} bytes ({} spheres, {} bonds, {} fluid cells), \
                 above max_memory = {} bytes: reduce it or raise max_memory",
                fmt_num(est.bytes),
                fmt_num(est.spheres),
                fmt_num(est.bonds),
                fmt_num(est.cells),
                fmt_num(s.max_memory)
            ),
        ));
    }
    Ok(())
}

/// The rods' geometry that the sphere positions are computed from: a finite start, a finite
/// non-zero direction, a radius whose sphere fits in the domain.
fn check_rod_geometry(l: &Loaded) -> Result<(), ScenarioError> {
    let s = &l.scenario;
    let min_edge = (0..3)
        .map(|k| s.domain.max[k] - s.domain.min[k])
        .fold(f64::INFINITY, f64::min);
    for (k, r) in s.rods.iter().enumerate() {
        let p = format!("rods[{k}]");
        if !(r.radius.is_finite() && r.radius > 0.0) {
            return Err(l.invalid(
                &format!("{p}.radius"),
                format!("{:e}", r.radius),
                "must be finite and > 0",
            ));
        }
        if 2.0 * r.radius > min_edge {
            return Err(l.invalid(
                &format!("{p}.radius"),
                format!("{:e}", r.radius),
                format!(
                    "the sphere (diameter {}) is larger than the domain's smallest edge {} m",
                    fmt_num(2.0 * r.radius),
                    fmt_num(min_edge)
                ),
            ));
        }
        if sphere_count(&r.centreline) == 0 {
            return Err(l.invalid(
                &format!("{p}.centreline.spheres"),
                0,
                "a rod needs at least one sphere",
            ));
        }
        match &r.centreline {
            CentrelineSpec::Straight {
                start, direction, ..
            } => {
                if !vec3_finite(start) {
                    return Err(l.invalid(
                        &format!("{p}.centreline.start"),
                        fmt3(start),
                        "must be finite",
                    ));
                }
                let dir = glam::DVec3::from_array(*direction);
                let len = dir.length();
                if !(len.is_finite() && len > 0.0) {
                    return Err(l.invalid(
                        &format!("{p}.centreline.direction"),
                        fmt3(direction),
                        "must be finite and non-zero (its length too)",
                    ));
                }
                // The first and the last sphere (the others lie between them) inside the
                // domain, computed as dem-bonds places them, before any sphere is allocated.
                let n = sphere_count(&r.centreline);
                let e = dir / len;
                let (lo, hi) = (
                    glam::DVec3::from_array(s.domain.min),
                    glam::DVec3::from_array(s.domain.max),
                );
                for j in [0, n - 1] {
                    let x = glam::DVec3::from_array(*start) + e * (2.0 * r.radius * j as f64);
                    let inside = (x - r.radius).cmpge(lo).all() && (x + r.radius).cmple(hi).all();
                    if !inside {
                        return Err(l.invalid(
                            &format!("{p}.centreline"),
                            fmt3(&x.to_array()),
                            format!(
                                "sphere {j} of the rod's {n} (radius {:e} m) is not inside the \
                                 domain [{}, {}]",
                                r.radius,
                                fmt3(&s.domain.min),
                                fmt3(&s.domain.max)
                            ),
                        ));
                    }
                }
            }
            CentrelineSpec::Polyline { points, .. } => {
                if let Some(j) = points.iter().position(|q| !vec3_finite(q)) {
                    return Err(l.invalid(
                        &format!("{p}.centreline.points[{j}]"),
                        fmt3(&points[j]),
                        "must be finite",
                    ));
                }
            }
        }
        for (field, v) in [
            ("velocity", &r.velocity),
            ("angular_velocity", &r.angular_velocity),
        ] {
            if !vec3_finite(v) {
                return Err(l.invalid(&format!("{p}.{field}"), fmt3(v), "must be finite"));
            }
        }
    }
    Ok(())
}

/// Every check that needs no solver, in file order where it matters.
pub(super) fn validate(l: &Loaded) -> Result<(), ScenarioError> {
    let s = &l.scenario;
    check_names(l)?;
    for (k, (a, b)) in s.domain.min.iter().zip(&s.domain.max).enumerate() {
        if !a.is_finite() {
            return Err(l.invalid(&format!("domain.min.{k}"), fmt_num(*a), "must be finite"));
        }
        if !(b.is_finite() && a < b && (b - a).is_finite()) {
            return Err(l.invalid(
                &format!("domain.max.{k}"),
                fmt_num(*b),
                format!(
                    "must be finite and greater than domain.min.{k} = {}, with a finite edge",
                    fmt_num(*a)
                ),
            ));
        }
    }
    if !vec3_finite(&s.gravity) {
        return Err(l.invalid("gravity", fmt3(&s.gravity), "must be finite"));
    }
    check_contact(l, "wall_material", &s.wall_material)?;
    // Rod-material ranges are checked by dem-bonds (mapped back to positions by
    // `runner::locate_dem_error`); only the contact part is checked here, by contact-hertz.
    for (name, m) in &s.materials {
        check_contact(l, &format!("materials.{name:?}.contact"), &m.contact)?;
    }
    for (k, w) in s.walls.iter().enumerate() {
        w.shape.validate(&w.name).map_err(|e| match e {
            geometry::GeometryError::InvalidField {
                field,
                value,
                reason,
                ..
            } => l.invalid(&format!("walls[{k}].shape.{field}"), value, reason),
        })?;
    }
    if s.rods.is_empty() {
        return Err(l.invalid("rods", "[]", "a scenario needs at least one rod"));
    }
    for (k, r) in s.rods.iter().enumerate() {
        if !s.materials.contains_key(&r.material) {
            let known: Vec<_> = s.materials.keys().map(|k| format!("{k:?}")).collect();
            return Err(l.invalid(
                &format!("rods[{k}].material"),
                format!("{:?}", r.material.chars().take(80).collect::<String>()),
                format!("no such material (defined: {})", known.join(", ")),
            ));
        }
    }
    check_counts(l)?;
    check_rod_geometry(l)?;
    let t = &s.time;
    if !(t.end.is_finite() && t.end > 0.0) {
        return Err(l.invalid("time.end", fmt_num(t.end), "must be finite and > 0"));
    }
    match t.dt {
        DtSpec::Auto { fraction } if !(fraction > 0.0 && fraction <= 1.0) => {
            return Err(l.invalid("time.dt.fraction", fmt_num(fraction), "must be in (0, 1]"));
        }
        DtSpec::Fixed(dt) if !(dt.is_finite() && dt > 0.0) => {
            return Err(l.invalid("time.dt", fmt_num(dt), "must be finite and > 0"));
        }
        _ => {}
    }
    if t.max_steps == 0 {
        return Err(l.invalid("time.max_steps", 0, "must be >= 1"));
    }
    if !(s.neighbour.skin_fraction.is_finite()
        && s.neighbour.skin_fraction > 0.0
        && s.neighbour.skin_fraction <= 10.0)
    {
        return Err(l.invalid(
            "neighbour.skin_fraction",
            fmt_num(s.neighbour.skin_fraction),
            "must be in (0, 10] (a fraction of the smallest radius)",
        ));
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn huge_and_tiny_numbers_print_in_exponent_form() {
        for (x, want) in [(1e308, "1e308"), (5e-324, "5e-324"), (-1e-3, "-0.001")] {
            assert_eq!(fmt_num(x), want, "fmt_num({x:e})");
        }
        let long = format!("value {} and {} s", 1e308, 5e-324);
        assert_eq!(
            tidy_numbers(&long),
            "value 1e308 and 5e-324 s",
            "tidied from {} characters",
            long.len()
        );
        let kept = "18446744073709551615 steps, 0.5";
        assert_eq!(tidy_numbers(kept), kept, "short numbers are kept");
    }
}
