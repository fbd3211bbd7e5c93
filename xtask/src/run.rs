//! `cargo xtask run` and `cargo xtask check`: build a DEM system from a scenario, print the
//! time-step table, run with a progress bar and write a summary.

use std::path::{Path, PathBuf};
use std::time::Instant;

use dem_bonds::error::{DemError, Owner};
use dem_bonds::material::{BondBreakage, RodMaterial};
use dem_bonds::rod::{Centreline, RodSpec};
use dem_bonds::system::{DemConfig, DemSystem, estimate_time_step};
use dem_bonds::timestep::TimeStepReport;
use glam::DVec3;
use serde::Serialize;

use crate::scenario::{self, CentrelineSpec, ContactMaterialSpec, DtSpec, Loaded, ScenarioError};

/// Reads a scenario file, or the built-in default when `path` is `None`.
pub fn load(path: Option<&Path>) -> anyhow::Result<Loaded> {
    let (name, text) = match path {
        Some(p) => (
            p.display().to_string(),
            std::fs::read_to_string(p)
                .map_err(|e| anyhow::anyhow!("cannot read scenario {}: {e}", p.display()))?,
        ),
        None => (
            scenario::DEFAULT_NAME.to_string(),
            scenario::DEFAULT_SCENARIO.to_string(),
        ),
    };
    Ok(scenario::parse(&name, &text)?)
}

fn contact(c: &ContactMaterialSpec) -> contact_hertz::Material {
    contact_hertz::Material {
        youngs_modulus: c.youngs_modulus,
        poisson_ratio: c.poisson_ratio,
        restitution: c.restitution,
        friction: c.friction,
        rolling_friction: c.rolling_friction,
    }
}

/// The DEM inputs of a scenario.
pub struct DemInputs {
    /// System configuration (Δt chosen).
    pub config: DemConfig,
    /// Material table (in the scenario's name order).
    pub materials: Vec<RodMaterial>,
    /// Material names, same order.
    pub material_names: Vec<String>,
    /// Rods.
    pub rods: Vec<RodSpec>,
    /// The time-step criteria.
    pub report: TimeStepReport,
}

/// Translates a DEM error into a scenario error at the right field and file position.
pub fn locate_dem_error(l: &Loaded, names: &[String], e: DemError) -> ScenarioError {
    let rod_path = |o: &Owner| match o {
        Owner::Rod { rod, .. } => format!("rods[{rod}].centreline"),
        Owner::Free { index } => format!("spheres[{index}]"),
    };
    match &e {
        DemError::InvalidRod {
            rod,
            field,
            value,
            reason,
        } => l.invalid(&format!("rods[{rod}].{field}"), value, reason.clone()),
        DemError::InvalidMaterial {
            index,
            field,
            value,
            reason,
        } => {
            let name = names.get(*index).cloned().unwrap_or_default();
            let field = field
                .replace("poisson_ratio", "bond_poisson_ratio")
                .replace("contact.bond_", "contact.");
            l.invalid(
                &format!("materials.{name:?}.{field}"),
                value,
                reason.clone(),
            )
        }
        DemError::TimeStepTooLarge { dt, .. } => l.invalid("time.dt", dt, e.to_string()),
        DemError::Overlap { owner_a, .. } => {
            l.invalid(&rod_path(owner_a), "initial state", e.to_string())
        }
        DemError::OutsideDomain {
            owner, position, ..
        } => l.invalid(&rod_path(owner), format!("{position}"), e.to_string()),
        DemError::InvalidConfig {
            field,
            value,
            reason,
        } => {
            let path = match field.as_str() {
                f if f.starts_with("domain_") => f
                    .replacen("domain_", "domain.", 1)
                    .replace(".x", ".0")
                    .replace(".y", ".1")
                    .replace(".z", ".2"),
                f if f.starts_with("wall_material") => f.to_string(),
                "walls" => "walls".to_string(),
                "gravity" => "gravity".to_string(),
                "skin" => "neighbour.skin_fraction".to_string(),
                _ => "time".to_string(),
            };
            l.invalid(&path, value, reason.clone())
        }
        _ => l.invalid("", "", e.to_string()),
    }
}

/// Maps a validated scenario to DEM inputs, choosing Δt from the stability criteria.
pub fn dem_inputs(l: &Loaded) -> Result<DemInputs, ScenarioError> {
    let s = &l.scenario;
    let material_names: Vec<String> = s.materials.keys().cloned().collect();
    let materials: Vec<RodMaterial> = s
        .materials
        .values()
        .map(|m| RodMaterial {
            bond_youngs_modulus: m.bond_youngs_modulus,
            poisson_ratio: m.bond_poisson_ratio,
            density: m.density,
            bond_damping: m.bond_damping,
            contact: contact(&m.contact),
            breakage: m.breakage.map(|b| BondBreakage {
                normal_strength: b.normal_strength,
                shear_strength: b.shear_strength,
            }),
        })
        .collect();
    let rods: Vec<RodSpec> = s
        .rods
        .iter()
        .map(|r| RodSpec {
            material: material_names
                .iter()
                .position(|n| *n == r.material)
                .unwrap_or(0),
            radius: r.radius,
            centreline: match &r.centreline {
                CentrelineSpec::Straight {
                    start,
                    direction,
                    spheres,
                } => Centreline::Straight {
                    start: DVec3::from_array(*start),
                    direction: DVec3::from_array(*direction),
                    spheres: *spheres,
                },
                CentrelineSpec::Polyline { points, spheres } => Centreline::Polyline {
                    points: points.iter().map(|p| DVec3::from_array(*p)).collect(),
                    spheres: *spheres,
                },
            },
            velocity: DVec3::from_array(r.velocity),
            angular_velocity: DVec3::from_array(r.angular_velocity),
            clamped: r.clamped.clone(),
        })
        .collect();
    let report = estimate_time_step(&materials, &rods, &[])
        .map_err(|e| locate_dem_error(l, &material_names, e))?;
    let dt = match s.time.dt {
        DtSpec::Auto { fraction } => fraction * report.limit,
        DtSpec::Fixed(dt) => dt,
    };
    let r_min = s
        .rods
        .iter()
        .map(|r| r.radius)
        .fold(f64::INFINITY, f64::min);
    let config = DemConfig {
        domain_min: DVec3::from_array(s.domain.min),
        domain_max: DVec3::from_array(s.domain.max),
        gravity: DVec3::from_array(s.gravity),
        dt,
        allow_unstable_dt: s.time.allow_unstable_dt,
        skin: s.neighbour.skin_fraction * r_min,
        walls: geometry::Geometry {
            walls: s
                .walls
                .iter()
                .map(|w| geometry::Wall::new(w.name.clone(), w.shape.clone()))
                .collect(),
        },
        wall_material: contact(&s.wall_material),
        contacts: true,
        max_speed: None,
    };
    Ok(DemInputs {
        config,
        materials,
        material_names,
        rods,
        report,
    })
}

/// The start-up table of time scales: every criterion, the chosen Δt and the limiting one.
pub fn timestep_table(inp: &DemInputs, end: f64) -> String {
    let mut s = String::from("DEM time-step criteria\n");
    s += &format!("  {:<58} {:>12}  {}\n", "criterion", "limit (s)", "set by");
    for c in &inp.report.criteria {
        let mark = if c.criterion == inp.report.limiting {
            " ← limiting"
        } else {
            ""
        };
        s += &format!(
            "  {:<58} {:>12.4e}  {}{}\n",
            c.criterion.to_string(),
            c.limit,
            c.detail,
            mark
        );
    }
    let dt = inp.config.dt;
    s += &format!(
        "  chosen dt = {dt:.4e} s = {:.3} × limit{}; {} steps to t = {end} s\n",
        dt / inp.report.limit,
        if dt > inp.report.limit {
            " (ABOVE the limit: allow_unstable_dt)"
        } else {
            ""
        },
        (end / dt).ceil() as u64
    );
    s
}

/// `cargo xtask check`: parse, validate, build, print the time-step table.
pub fn check(path: Option<&Path>) -> anyhow::Result<()> {
    let l = load(path)?;
    let inp = dem_inputs(&l)?;
    let sys = DemSystem::new(inp.config.clone(), inp.materials.clone(), &inp.rods, &[])
        .map_err(|e| locate_dem_error(&l, &inp.material_names, e))?;
    println!("scenario `{}` ({}): OK", l.scenario.name, l.file);
    println!(
        "  {} rods, {} spheres, {} bonds, {} walls",
        sys.rods().len(),
        sys.spheres().len(),
        sys.bonds().len(),
        l.scenario.walls.len()
    );
    print!("{}", timestep_table(&inp, l.scenario.time.end));
    Ok(())
}

/// Per-rod shape and motion measures of the summary (DESIGN §5 analysis).
#[derive(Debug, Clone, Serialize)]
pub struct RodSummary {
    /// Rod index.
    pub rod: usize,
    /// Centre of mass (m).
    pub centre_of_mass: [f64; 3],
    /// Centre-of-mass speed (m/s).
    pub speed: f64,
    /// End-to-end distance / contour length (1 = straight).
    pub end_to_end_ratio: f64,
    /// Largest discrete curvature θ_k / l_b over the interior spheres (1/m).
    pub max_curvature: f64,
    /// Lowest sphere bottom z − r (m).
    pub lowest_point: f64,
}

/// Shape and motion measures of every rod.
pub fn rod_summaries(sys: &DemSystem) -> Vec<RodSummary> {
    let sp = sys.spheres();
    sys.rods()
        .iter()
        .enumerate()
        .map(|(k, r)| {
            let idx: Vec<usize> = (0..r.spheres)
                .filter_map(|j| sys.index_of(r.id(j)))
                .collect();
            let m: f64 = idx.iter().map(|&i| sp.mass[i]).sum();
            let com = idx
                .iter()
                .map(|&i| sp.position[i] * sp.mass[i])
                .sum::<DVec3>()
                / m;
            let v = idx
                .iter()
                .map(|&i| sp.velocity[i] * sp.mass[i])
                .sum::<DVec3>()
                / m;
            let contour: f64 = idx
                .windows(2)
                .map(|w| sp.position[w[1]].distance(sp.position[w[0]]))
                .sum();
            let ee = match (idx.first(), idx.last()) {
                (Some(&a), Some(&b)) if idx.len() > 1 => {
                    sp.position[b].distance(sp.position[a]) / contour
                }
                _ => 1.0,
            };
            let mut kmax: f64 = 0.0;
            for w in idx.windows(3) {
                let (a, b) = (
                    sp.position[w[1]] - sp.position[w[0]],
                    sp.position[w[2]] - sp.position[w[1]],
                );
                let l = 0.5 * (a.length() + b.length());
                kmax = kmax.max(a.angle_between(b) / l);
            }
            let low = idx
                .iter()
                .map(|&i| sp.position[i].z - sp.radius[i])
                .fold(f64::INFINITY, f64::min);
            RodSummary {
                rod: k,
                centre_of_mass: com.to_array(),
                speed: v.length(),
                end_to_end_ratio: ee,
                max_curvature: kmax,
                lowest_point: low,
            }
        })
        .collect()
}

/// The run summary written to `summary.json`.
#[derive(Debug, Clone, Serialize)]
pub struct Summary {
    /// Scenario name.
    pub scenario: String,
    /// `completed` or `unstable`.
    pub status: String,
    /// Diagnosis when the run stopped early.
    pub diagnosis: Option<String>,
    /// Simulated time reached (s).
    pub time: f64,
    /// Steps taken.
    pub steps: u64,
    /// DEM step (s).
    pub dt: f64,
    /// Spheres.
    pub spheres: usize,
    /// Wall-clock seconds.
    pub wall_seconds: f64,
    /// Sphere-steps per wall-clock second.
    pub sphere_steps_per_second: f64,
    /// Final energies (J).
    pub energy: dem_bonds::system::EnergyReport,
    /// Per-rod measures.
    pub rods: Vec<RodSummary>,
    /// Time-step criteria.
    pub timestep: TimeStepReport,
}

/// `cargo xtask run`: runs the scenario, prints the tables, writes `summary.json` and returns
/// the summary (an unstable stop is an error, after the summary is written).
pub fn run(path: Option<&Path>, out: Option<PathBuf>, quiet: bool) -> anyhow::Result<Summary> {
    let l = load(path)?;
    let inp = dem_inputs(&l)?;
    let mut sys = DemSystem::new(inp.config.clone(), inp.materials.clone(), &inp.rods, &[])
        .map_err(|e| locate_dem_error(&l, &inp.material_names, e))?;
    let end = l.scenario.time.end;
    println!("rodflow — scenario `{}` ({})", l.scenario.name, l.file);
    if !l.scenario.description.is_empty() {
        println!("  {}", l.scenario.description);
    }
    println!(
        "  {} rods, {} spheres, {} bonds, {} walls, gravity {:?} m/s², {} rayon threads",
        sys.rods().len(),
        sys.spheres().len(),
        sys.bonds().len(),
        l.scenario.walls.len(),
        l.scenario.gravity,
        rayon::current_num_threads()
    );
    print!("{}", timestep_table(&inp, end));
    let out_dir = out.unwrap_or_else(|| PathBuf::from("out").join(&l.scenario.name));
    std::fs::create_dir_all(&out_dir)?;

    let dt = sys.dt();
    let total_steps = (end / dt).ceil() as u64;
    let samples = l.scenario.output.samples as u64;
    let chunk = total_steps.div_ceil(samples).max(1);
    let bar = if quiet {
        indicatif::ProgressBar::hidden()
    } else {
        indicatif::ProgressBar::new(total_steps)
    };
    bar.set_style(
        indicatif::ProgressStyle::with_template(
            "{bar:40} {msg} [{elapsed_precise} < {eta_precise}, {per_sec}]",
        )
        .expect("static template"),
    );
    let t0 = Instant::now();
    let mut status = ("completed".to_string(), None);
    // Sample rows go above the progress bar on a terminal, straight to stdout otherwise
    // (indicatif draws nothing, not even `println`, when its target is hidden).
    let emit = |row: &str| {
        if bar.is_hidden() {
            println!("{row}");
        } else {
            bar.println(row);
        }
    };
    emit(&format!(
        "{:>10} {:>12} {:>12} {:>12} {:>9} {:>9} {:>12}",
        "t (s)", "E_kin (J)", "E_bond (J)", "E_total (J)", "contacts", "walls", "max v (m/s)"
    ));
    while sys.step_count() < total_steps {
        let n = chunk.min(total_steps - sys.step_count());
        match sys.advance(n) {
            Ok(stats) => {
                let e = sys.energy();
                let (pc, wc) = stats
                    .contacts
                    .map(|c| (c.pair_contacts, c.wall_contacts))
                    .unwrap_or((0, 0));
                let row = format!(
                    "{:>10.4} {:>12.4e} {:>12.4e} {:>12.4e} {:>9} {:>9} {:>12.4e}",
                    sys.time(),
                    e.kinetic(),
                    e.bond_elastic,
                    e.total(),
                    pc,
                    wc,
                    sys.spheres()
                        .velocity
                        .iter()
                        .map(|v| v.length())
                        .fold(0.0, f64::max)
                );
                emit(&row);
                bar.set_position(sys.step_count());
                bar.set_message(format!("t = {:.4} / {end} s", sys.time()));
            }
            Err(e) => {
                bar.abandon();
                let exceeded: Vec<String> = inp
                    .report
                    .criteria
                    .iter()
                    .filter(|c| dt > c.limit)
                    .map(|c| {
                        format!(
                            "{} (dt = {:.2} × its limit {:.3e} s)",
                            c.criterion,
                            dt / c.limit,
                            c.limit
                        )
                    })
                    .collect();
                let why = if exceeded.is_empty() {
                    format!("{e}")
                } else {
                    format!("{e}; the step violates: {}", exceeded.join(", "))
                };
                eprintln!("run stopped: {why}");
                status = ("unstable".to_string(), Some(why));
                break;
            }
        }
    }
    bar.finish_and_clear();
    let wall = t0.elapsed().as_secs_f64();
    let summary = Summary {
        scenario: l.scenario.name.clone(),
        status: status.0.clone(),
        diagnosis: status.1.clone(),
        time: sys.time(),
        steps: sys.step_count(),
        dt,
        spheres: sys.spheres().len(),
        wall_seconds: wall,
        sphere_steps_per_second: sys.spheres().len() as f64 * sys.step_count() as f64
            / wall.max(1e-12),
        energy: sys.energy(),
        rods: rod_summaries(&sys),
        timestep: inp.report.clone(),
    };
    let file = out_dir.join("summary.json");
    std::fs::write(&file, serde_json::to_string_pretty(&summary)?)?;
    println!(
        "summary ({}): t = {:.4} s in {} steps, {:.2} s wall, {:.3e} sphere-steps/s",
        summary.status, summary.time, summary.steps, wall, summary.sphere_steps_per_second
    );
    println!(
        "  {:>4} {:>30} {:>11} {:>10} {:>12} {:>11}",
        "rod", "centre of mass (m)", "speed m/s", "end/contour", "max κ (1/m)", "lowest (m)"
    );
    for r in &summary.rods {
        println!(
            "  {:>4} ({:>8.5}, {:>8.5}, {:>8.5}) {:>11.3e} {:>10.4} {:>12.3e} {:>11.3e}",
            r.rod,
            r.centre_of_mass[0],
            r.centre_of_mass[1],
            r.centre_of_mass[2],
            r.speed,
            r.end_to_end_ratio,
            r.max_curvature,
            r.lowest_point
        );
    }
    println!("  written: {}", file.display());
    if let Some(d) = status.1 {
        anyhow::bail!("run unstable: {d}");
    }
    Ok(summary)
}

/// `cargo xtask bench dem|fluid`.
pub fn bench(root: &Path, what: &str) -> anyhow::Result<()> {
    crate::bench::bench(root, what)
}
