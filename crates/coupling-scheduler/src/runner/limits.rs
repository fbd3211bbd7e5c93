//! What a scenario's inputs imply before it runs: every derived quantity (mass, stiffness,
//! contact modulus, time-step limits) finite and positive, blamed on the input field it came
//! from when not ([`check_derived`]); the step count against `time.max_steps`, naming what
//! sets the step ([`check_steps`]); the run's size and a rough wall time ([`Estimate`]).

use dem_bonds::material::RodMaterial;
use dem_bonds::rod::RodSpec;
use dem_bonds::system::estimate_time_step;
use dem_bonds::timestep::{Criterion, TimeStepReport};

use crate::coupler::FluidStep;
use crate::scenario::{DtSpec, Loaded, ScenarioError, fmt_num, memory_estimate};

/// Sphere-steps per second assumed for the wall-time estimate of the DEM (one core of the
/// development machine on the shipped scenarios, rounded down).
pub const NOMINAL_SPHERE_STEPS_PER_SECOND: f64 = 2.0e6;
/// Fluid cell-steps per second assumed for the wall-time estimate of a coupled run (the pore
/// benchmark with outer iterations, rounded down).
pub const NOMINAL_CELL_STEPS_PER_SECOND: f64 = 2.0e5;

/// Decades from its typical magnitude beyond which an input setting a too-small step is
/// blamed for it (below, the end time is).
const EXTREME_DECADES: f64 = 6.0;
/// A fixed step below this fraction of the stability limit is blamed for too many steps.
const EXTREME_RATIO: f64 = 1e-6;

/// An input a derived quantity comes from: its field path, value and a typical magnitude
/// (the input furthest from its typical magnitude, in decades, is the one blamed).
struct Input {
    field: String,
    value: f64,
    typical: f64,
}

impl Input {
    fn decades_off(&self) -> f64 {
        (self.value.abs() / self.typical).log10().abs()
    }
}

/// The input of `inputs` to blame: the one furthest from its typical magnitude.
fn blame(inputs: &[Input]) -> &Input {
    let mut best = &inputs[0];
    for i in inputs {
        let (d, b) = (i.decades_off(), best.decades_off());
        if d > b || (d.is_nan() && !b.is_nan()) {
            best = i;
        }
    }
    best
}

fn list(inputs: &[Input]) -> String {
    inputs
        .iter()
        .map(|i| format!("{} = {}", i.field, fmt_num(i.value)))
        .collect::<Vec<_>>()
        .join(", ")
}

/// The inputs of rod `k` (material `name`) that the mass and the given moduli come from.
fn rod_inputs(l: &Loaded, k: usize, moduli: &[(&str, f64)]) -> Vec<Input> {
    let r = &l.scenario.rods[k];
    let m = &l.scenario.materials[&r.material];
    let name = &r.material;
    let mut v: Vec<Input> = moduli
        .iter()
        .map(|(f, x)| Input {
            field: format!("materials.{name:?}.{f}"),
            value: *x,
            typical: 1e7,
        })
        .collect();
    v.push(Input {
        field: format!("materials.{name:?}.density"),
        value: m.density,
        typical: 1e3,
    });
    v.push(Input {
        field: format!("rods[{k}].radius"),
        value: r.radius,
        typical: 1e-4,
    });
    v
}

/// A derived quantity: what it is, its value, the moduli it comes from (besides density and
/// radius), whether it applies (bond quantities need two spheres).
type Quantity<'a> = (&'a str, f64, &'a [(&'a str, f64)], bool);

/// Whether a step or interval count (possibly NaN or infinite) is at most `max`.
fn within(count: f64, max: u64) -> bool {
    count.is_finite() && count <= max as f64
}

/// Checks every derived quantity of every rod finite and > 0: sphere mass and moment of
/// inertia, the four bond stiffnesses, the contact shear modulus, the Rayleigh time and the
/// bond time-step limits. The error names the input furthest from its typical magnitude and
/// lists the others.
pub fn check_derived(
    l: &Loaded,
    materials: &[RodMaterial],
    rods: &[RodSpec],
) -> Result<(), ScenarioError> {
    use std::f64::consts::PI;
    for (k, (spec, rod)) in l.scenario.rods.iter().zip(rods).enumerate() {
        let Some(m) = materials.get(rod.material) else {
            continue;
        };
        let r = spec.radius;
        let (e_b, nu) = (m.bond_youngs_modulus, m.poisson_ratio);
        let g_b = e_b / (2.0 * (1.0 + nu));
        let mass = m.density * 4.0 / 3.0 * PI * r * r * r;
        let e_c = m.contact.youngs_modulus;
        let g_c = m.contact_shear_modulus();
        let bonded = rod.centreline.spheres() >= 2;
        let eb = [("bond_youngs_modulus", e_b)];
        let ec = [("contact.youngs_modulus", e_c)];
        let quantities: [Quantity; 9] = [
            ("sphere mass 4/3 π r_p³ ρ_p", mass, &[], true),
            (
                "moment of inertia 0.4 m r_p²",
                0.4 * mass * r * r,
                &[],
                true,
            ),
            (
                "bond normal stiffness E_b π r_p / 2",
                e_b * PI * r / 2.0,
                &eb,
                bonded,
            ),
            (
                "bond shear stiffness G_b π r_p / 2",
                g_b * PI * r / 2.0,
                &eb,
                bonded,
            ),
            (
                "bond bending stiffness E_b π r_p³ / 8",
                e_b * PI * r.powi(3) / 8.0,
                &eb,
                bonded,
            ),
            (
                "bond torsion stiffness G_b π r_p³ / 4",
                g_b * PI * r.powi(3) / 4.0,
                &eb,
                bonded,
            ),
            ("contact shear modulus E / 2(1 + ν)", g_c, &ec, true),
            (
                "Rayleigh time π r_p √(ρ_p/G) / (0.1631 ν + 0.8766)",
                dem_bonds::timestep::rayleigh_time(r, m.density, g_c, m.contact.poisson_ratio),
                &ec,
                true,
            ),
            (
                "bond axial time √(m / K_n)",
                (mass / (e_b * PI * r / 2.0)).sqrt(),
                &eb,
                bonded,
            ),
        ];
        for (what, value, moduli, applies) in quantities {
            if applies && !(value.is_finite() && value > 0.0) {
                let inputs = rod_inputs(l, k, moduli);
                let b = blame(&inputs);
                return Err(l.invalid(
                    &b.field,
                    fmt_num(b.value),
                    format!(
                        "gives rods[{k}]'s {what} = {} (from {}): must be finite and > 0",
                        fmt_num(value),
                        list(&inputs)
                    ),
                ));
            }
        }
        // The Hertz modulus of a sphere–wall contact, 1/E* = (1−ν_w²)/E_w + (1−ν²)/E: a wall
        // modulus that underflows makes the walls silently soft as air.
        let w = &l.scenario.wall_material;
        let (nu_w, nu_c) = (w.poisson_ratio, m.contact.poisson_ratio);
        let e_star = 1.0 / ((1.0 - nu_w * nu_w) / w.youngs_modulus + (1.0 - nu_c * nu_c) / e_c);
        if !(e_star.is_finite() && e_star > 0.0) {
            let inputs = [
                Input {
                    field: "wall_material.youngs_modulus".into(),
                    value: w.youngs_modulus,
                    typical: 1e7,
                },
                Input {
                    field: format!("materials.{:?}.contact.youngs_modulus", spec.material),
                    value: e_c,
                    typical: 1e7,
                },
            ];
            let b = blame(&inputs);
            return Err(l.invalid(
                &b.field,
                fmt_num(b.value),
                format!(
                    "gives the wall contact modulus E* of rods[{k}] = {} (from {}): must be \
                     finite and > 0",
                    fmt_num(e_star),
                    list(&inputs)
                ),
            ));
        }
    }
    Ok(())
}

/// The rod whose own limit of criterion `c` is the smallest (the one setting the step).
fn limiting_rod(materials: &[RodMaterial], rods: &[RodSpec], c: Criterion) -> Option<usize> {
    let mut best: Option<(usize, f64)> = None;
    for (k, rod) in rods.iter().enumerate() {
        if let Ok(rep) = estimate_time_step(materials, std::slice::from_ref(rod), &[]) {
            let lim = rep.limit_of(c);
            if best.is_none_or(|(_, b)| lim < b) {
                best = Some((k, lim));
            }
        }
    }
    best.map(|(k, _)| k)
}

/// `ceil(end / dt)` as a float: never saturates (may be infinite).
pub fn steps_f64(end: f64, dt: f64) -> f64 {
    (end / dt).ceil()
}

/// Checks the run's length against `time.max_steps`: the DEM steps `end / dt` and, for a
/// coupled run, the coupling intervals (at least `end / dt_max`, or `end / dt` for a fixed
/// interval). The error names `time.end`, `time.max_steps` and what sets the step: `time.dt`
/// when fixed, else the limiting criterion with its inputs.
pub fn check_steps(
    l: &Loaded,
    dt: f64,
    report: &TimeStepReport,
    materials: &[RodMaterial],
    rods: &[RodSpec],
) -> Result<u64, ScenarioError> {
    let t = &l.scenario.time;
    let steps = steps_f64(t.end, dt);
    let max = t.max_steps;
    if !within(steps, max) {
        let (field, value, cause) = match t.dt {
            DtSpec::Fixed(_) => {
                // A step far below the stability limit is the cause; else the end time is.
                let (field, value) = if dt < EXTREME_RATIO * report.limit {
                    ("time.dt".to_string(), fmt_num(dt))
                } else {
                    ("time.end".to_string(), fmt_num(t.end))
                };
                (
                    field,
                    value,
                    format!(
                        "the fixed step time.dt = {} s (the stability limit is {} s)",
                        fmt_num(dt),
                        fmt_num(report.limit)
                    ),
                )
            }
            DtSpec::Auto { fraction } => {
                let c = report.limiting;
                let (field, value, inputs) = match limiting_rod(materials, rods, c) {
                    Some(k) => {
                        let m = &materials[rods[k].material];
                        let moduli = match c {
                            Criterion::Rayleigh => {
                                [("contact.youngs_modulus", m.contact.youngs_modulus)]
                            }
                            _ => [("bond_youngs_modulus", m.bond_youngs_modulus)],
                        };
                        let inputs = rod_inputs(l, k, &moduli);
                        let b = blame(&inputs);
                        if b.decades_off() > EXTREME_DECADES {
                            (b.field.clone(), fmt_num(b.value), list(&inputs))
                        } else {
                            ("time.end".into(), fmt_num(t.end), list(&inputs))
                        }
                    }
                    None => ("time.dt".into(), fmt_num(dt), list(&[])),
                };
                (
                    field,
                    value,
                    format!(
                        "time.dt = Auto(fraction: {}) × the limit {} s of `{c}` ({}; from {inputs})",
                        fmt_num(fraction),
                        fmt_num(report.limit),
                        report
                            .criteria
                            .iter()
                            .find(|x| x.criterion == c)
                            .map_or("", |x| x.detail.as_str())
                    ),
                )
            }
        };
        return Err(l.invalid(
            &field,
            value,
            format!(
                "time.end = {} s / dt = {} s is {} DEM steps, above time.max_steps = {max}; \
                 the step is {cause}: shorten time.end, change what sets the step, or raise \
                 time.max_steps",
                fmt_num(t.end),
                fmt_num(dt),
                fmt_num(steps)
            ),
        ));
    }
    if let Some(flow) = &l.scenario.flow {
        let (field, interval) = match flow.coupling.fluid_step {
            FluidStep::Adaptive { dt_max } => ("flow.coupling.fluid_step.dt_max", dt_max),
            FluidStep::Fixed { dt } => ("flow.coupling.fluid_step.dt", dt),
        };
        let intervals = steps_f64(t.end, interval);
        if !within(intervals, max) {
            return Err(l.invalid(
                field,
                fmt_num(interval),
                format!(
                    "time.end = {} s needs at least {} coupling intervals of at most {} s, \
                     above time.max_steps = {max}",
                    fmt_num(t.end),
                    fmt_num(intervals),
                    fmt_num(interval)
                ),
            ));
        }
    }
    Ok(steps as u64)
}

/// The size of a run and a rough wall time, printed by `cargo xtask check` and `run`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Estimate {
    /// DEM steps to the end time.
    pub dem_steps: u64,
    /// Spheres.
    pub spheres: usize,
    /// Fluid cells (0: DEM only).
    pub cells: f64,
    /// Coupling intervals at least (`end / dt_max`, or `end / dt` when fixed; 0: DEM only).
    pub min_intervals: f64,
    /// Estimated bytes ([`memory_estimate`]).
    pub bytes: f64,
    /// Rough wall seconds at the nominal rates (a lower bound for a coupled run, whose
    /// intervals may be shorter than `dt_max`).
    pub wall_seconds: f64,
}

impl Estimate {
    /// The estimate of a loaded scenario with `dem_steps` steps of `spheres` spheres.
    pub fn new(l: &Loaded, dem_steps: u64, spheres: usize) -> Self {
        let mem = memory_estimate(&l.scenario);
        let end = l.scenario.time.end;
        let min_intervals = l.scenario.flow.as_ref().map_or(0.0, |f| {
            match f.coupling.fluid_step {
                FluidStep::Adaptive { dt_max } => steps_f64(end, dt_max),
                FluidStep::Fixed { dt } => steps_f64(end, dt),
            }
            .max(1.0)
        });
        let dem = spheres as f64 * dem_steps as f64 / NOMINAL_SPHERE_STEPS_PER_SECOND;
        let fluid = mem.cells * min_intervals / NOMINAL_CELL_STEPS_PER_SECOND;
        Self {
            dem_steps,
            spheres,
            cells: mem.cells,
            min_intervals,
            bytes: mem.bytes,
            wall_seconds: dem + fluid,
        }
    }
}

impl std::fmt::Display for Estimate {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(
            f,
            "estimate: {} DEM steps of {} spheres",
            self.dem_steps, self.spheres
        )?;
        if self.cells > 0.0 {
            write!(
                f,
                ", >= {} coupling intervals of {} fluid cells",
                fmt_num(self.min_intervals),
                fmt_num(self.cells)
            )?;
        }
        write!(
            f,
            "; ~{:.0} MB; wall time {}~{} s at nominal rates",
            self.bytes / 1e6,
            if self.cells > 0.0 { ">= " } else { "" },
            fmt_num(self.wall_seconds.max(0.0).round().max(1.0))
        )
    }
}
