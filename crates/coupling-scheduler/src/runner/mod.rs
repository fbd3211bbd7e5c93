//! Running a scenario (DESIGN §5): DEM-only ([`Run::execute`]) or coupled to the fluid of its
//! `flow` section ([`Run::execute_coupled`], [`crate::setup`]); the DEM inputs of a loaded scenario with Δt chosen from the
//! stability criteria ([`dem_inputs`]), DEM errors mapped back to the field and file position
//! ([`locate_dem_error`]), the start-up time-step table ([`timestep_table`]), the run loop in
//! `output.samples` chunks ([`Run::execute`]) and the run summary with the per-rod shape and
//! motion measures ([`Summary`], [`rod_summaries`]).
//!
//! Nothing here prints or writes files: `cargo xtask run|check` shows the table, each
//! [`Sample`] (through the callback) and the summary, and writes `summary.json`.
//!
//! ```
//! use coupling_scheduler::runner::Run;
//! use coupling_scheduler::scenario::{self, DEFAULT_NAME, DEFAULT_SCENARIO};
//!
//! // Check the built-in default, as `cargo xtask check` does: parse, validate, build.
//! let loaded = scenario::parse(DEFAULT_NAME, DEFAULT_SCENARIO)?;
//! assert_eq!(loaded.scenario.name, "pore");
//! let run = Run::new(loaded)?;
//! assert_eq!(run.system().spheres().len(), 6);
//! assert!(run.timestep_table().contains("← limiting"));
//!
//! // Run the coupled pore scenario shortened to 0.2 ms: the start-up table of eqs 10–14, one
//! // sample per coupling interval, a summary with the coupled figures.
//! let text = DEFAULT_SCENARIO.replacen("end: 0.012", "end: 2.0e-4", 1);
//! let mut run = Run::new(scenario::parse("short.ron", &text)?)?;
//! let (mut table, mut samples) = (String::new(), 0);
//! let summary = run.execute_coupled(|t| table = t.to_string(), |_| samples += 1)?;
//! assert!(table.contains("eq 14") && table.contains("CI / tau_p"));
//! let c = summary.coupled.expect("coupled figures");
//! assert_eq!((summary.status.as_str(), c.intervals), ("completed", samples));
//! assert!(summary.time >= 2.0e-4 && c.pressure_drop > 9.0);
//! # Ok::<(), coupling_scheduler::ScenarioError>(())
//! ```

mod limits;
pub mod observe;

use std::time::Instant;

use dem_bonds::error::{DemError, Owner};
use dem_bonds::material::{BondBreakage, RodMaterial};
use dem_bonds::rod::{Centreline, RodSpec};
use dem_bonds::system::{DemConfig, DemSystem, EnergyReport, estimate_time_step};
use dem_bonds::timestep::TimeStepReport;
use glam::DVec3;
use serde::Serialize;

use crate::Coupler;
use crate::adapters::{DemSide, FluidIbSide};
use crate::checkpoint::{Checkpoint, CheckpointError};
use crate::error::CouplingError;
use crate::scenario::{CentrelineSpec, DtSpec, Loaded, ScenarioError, fmt_num};

pub use limits::{
    Estimate, NOMINAL_CELL_STEPS_PER_SECOND, NOMINAL_SPHERE_STEPS_PER_SECOND, check_derived,
    check_steps, steps_f64,
};
pub use observe::{FrameClock, Observer, OnCoupled, OnSample, View};

/// DEM steps between two looks at the stop request of [`Run::execute_until`] (the run is cut
/// into pieces of at most this many steps; `advance(n)` is `n` single steps, so the physics is
/// the same).
pub const STOP_CHECK_STEPS: u64 = 256;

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
    /// DEM steps to the end time (checked against `time.max_steps`).
    pub steps: u64,
}

/// The field path of a sphere's owner: the rod's centreline (the sphere's index along it is in
/// the message).
fn owner_path(o: &Owner) -> String {
    match o {
        Owner::Rod { rod, .. } => format!("rods[{rod}].centreline"),
        Owner::Free { index } => format!("spheres[{index}]"),
    }
}

/// Translates a DEM error into a scenario error at the right field and file position: every
/// variant names a field (a rod, a material, a wall, a `time` or `domain` field) and, for two
/// owners, the position of the other one.
pub fn locate_dem_error(l: &Loaded, names: &[String], e: DemError) -> ScenarioError {
    let msg = e.to_string();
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
                fmt_num(*value),
                reason.clone(),
            )
        }
        DemError::TimeStepTooLarge { dt, .. } => l.invalid("time.dt", fmt_num(*dt), msg),
        DemError::Overlap {
            owner_a, owner_b, ..
        } => {
            let other = owner_path(owner_b);
            l.invalid(
                &owner_path(owner_a),
                "initial state",
                format!("{msg} (the other at `{other}`, {})", l.position(&other)),
            )
        }
        DemError::WallOverlap { owner, wall, .. } => {
            let k = l.scenario.walls.iter().position(|w| w.name == *wall);
            let wall_path = k.map_or("walls".to_string(), |k| format!("walls[{k}]"));
            l.invalid(
                &owner_path(owner),
                "initial state",
                format!(
                    "{msg} (the wall is `{wall_path}`, {})",
                    l.position(&wall_path)
                ),
            )
        }
        DemError::OutsideDomain {
            owner, position, ..
        } => l.invalid(&owner_path(owner), format!("{position}"), msg),
        DemError::InvalidSphere { index, field, .. } => {
            l.invalid(&format!("spheres[{index}].{field}"), "(see reason)", msg)
        }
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
                _ => "time.dt".to_string(),
            };
            l.invalid(&path, value, reason.clone())
        }
        DemError::LeftDomain { owner, .. } | DemError::Unstable { owner, .. } => {
            l.invalid(&owner_path(owner), "initial state", msg)
        }
        DemError::InvalidInput { .. } => l.invalid("rods", "(see reason)", msg),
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
            contact: m.contact.material(),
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
    // Ranges first (dem-bonds names the field), then what the ranges cannot catch: derived
    // quantities that overflow or underflow, then the step count.
    for (k, m) in materials.iter().enumerate() {
        m.validate(k)
            .map_err(|e| locate_dem_error(l, &material_names, e))?;
    }
    check_derived(l, &materials, &rods)?;
    let report = estimate_time_step(&materials, &rods, &[])
        .map_err(|e| locate_dem_error(l, &material_names, e))?;
    let dt = match s.time.dt {
        DtSpec::Auto { fraction } => fraction * report.limit,
        DtSpec::Fixed(dt) => dt,
    };
    let steps = check_steps(l, dt, &report, &materials, &rods)?;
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
        wall_material: s.wall_material.material(),
        contacts: true,
        max_speed: None,
        pair_history: s.neighbour.pair_history,
    };
    Ok(DemInputs {
        config,
        materials,
        material_names,
        rods,
        report,
        steps,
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
        "  chosen dt = {dt:.4e} s = {:.3} × limit{}; {} steps to t = {} s\n",
        dt / inp.report.limit,
        if dt > inp.report.limit {
            " (ABOVE the limit: allow_unstable_dt)"
        } else {
            ""
        },
        fmt_num(steps_f64(end, dt)),
        fmt_num(end)
    );
    s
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
    /// Centre-of-mass velocity (m/s).
    pub velocity: [f64; 3],
    /// Angle of the end-to-end vector (first to last sphere) to the x axis in the x–y plane
    /// (rad, in (−π, π]; 0 for a single sphere).
    pub orientation_xy: f64,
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
            let orientation_xy = match (idx.first(), idx.last()) {
                (Some(&a), Some(&b)) if idx.len() > 1 => {
                    let d = sp.position[b] - sp.position[a];
                    d.y.atan2(d.x)
                }
                _ => 0.0,
            };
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
                velocity: v.to_array(),
                orientation_xy,
                end_to_end_ratio: ee,
                max_curvature: kmax,
                lowest_point: low,
            }
        })
        .collect()
}

/// The run summary (`cargo xtask run` writes it to `summary.json`).
#[derive(Debug, Clone, Serialize)]
pub struct Summary {
    /// Scenario name.
    pub scenario: String,
    /// `running` (written at the start by `cargo xtask run`; on disk after a kill), then
    /// `completed`, `unstable` (a blow-up, or a non-finite figure) or `interrupted` (stopped
    /// on request, e.g. SIGINT/SIGTERM).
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
    pub energy: EnergyReport,
    /// Per-rod measures.
    pub rods: Vec<RodSummary>,
    /// Time-step criteria.
    pub timestep: TimeStepReport,
    /// The coupled run's figures (absent for a DEM-only run).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub coupled: Option<CoupledSummary>,
}

/// What a coupled run reports at its end.
#[derive(Debug, Clone, Serialize)]
pub struct CoupledSummary {
    /// The time-step table of the last interval (eqs 10–14, as printed).
    pub table: String,
    /// The start-up table.
    pub startup_table: String,
    /// Coupling intervals (fluid steps).
    pub intervals: u64,
    /// Mean coupling interval (s).
    pub mean_interval: f64,
    /// CI / τ_p of the last interval.
    pub ci_over_tau: f64,
    /// Wall seconds in the fluid steps.
    pub fluid_seconds: f64,
    /// Wall seconds in the DEM substeps.
    pub dem_seconds: f64,
    /// Wall seconds in the coupler.
    pub coupler_seconds: f64,
    /// Fluid cells.
    pub cells: usize,
    /// Pressure drop between the centres of the first and last cell layers along x (Pa).
    pub pressure_drop: f64,
    /// Flow rate through the plane x = mid-domain (m³/s).
    pub flow_rate: f64,
    /// Smallest gap between a sphere surface and a static wall (m).
    pub min_wall_gap: f64,
    /// Sphere id with the smallest gap.
    pub min_wall_gap_sphere: u64,
}

/// One progress sample of a coupled run, after every coupling interval.
#[derive(Debug, Clone, Copy)]
pub struct CoupledSample {
    /// Simulated time (s).
    pub time: f64,
    /// End time (s).
    pub end: f64,
    /// Intervals so far.
    pub intervals: u64,
    /// This interval (s).
    pub interval: f64,
    /// DEM substeps of this interval.
    pub substeps: u64,
    /// Rods' mean centre of mass (m).
    pub centre_of_mass: DVec3,
    /// Largest sphere speed (m/s).
    pub max_speed: f64,
}

/// One progress sample, taken after each of the run's `output.samples` chunks of steps.
#[derive(Debug, Clone, Copy)]
pub struct Sample {
    /// Simulated time (s).
    pub time: f64,
    /// Steps taken so far.
    pub steps: u64,
    /// Steps of the whole run.
    pub total_steps: u64,
    /// Energies (J).
    pub energy: EnergyReport,
    /// Sphere–sphere contacts at the last force evaluation.
    pub pair_contacts: usize,
    /// Sphere–wall contacts at the last force evaluation.
    pub wall_contacts: usize,
    /// Largest sphere speed (m/s).
    pub max_speed: f64,
}

/// A scenario ready to run: its DEM inputs and the built system.
pub struct Run {
    loaded: Loaded,
    inputs: DemInputs,
    system: DemSystem,
    /// Written into checkpoints and required of the one resumed from.
    code_version: String,
    /// A coupled checkpoint to restore once the coupler is built.
    resume: Option<Checkpoint>,
}

impl Run {
    /// Maps the scenario to DEM inputs and builds the system (errors located in the file).
    pub fn new(loaded: Loaded) -> Result<Self, ScenarioError> {
        let inputs = dem_inputs(&loaded)?;
        let system = DemSystem::new(
            inputs.config.clone(),
            inputs.materials.clone(),
            &inputs.rods,
            &[],
        )
        .map_err(|e| locate_dem_error(&loaded, &inputs.material_names, e))?;
        if let Some(flow) = &loaded.scenario.flow {
            flow.check_resolution(&system)
                .map_err(|e| locate_coupling_error(&loaded, e))?;
        }
        Ok(Self {
            loaded,
            inputs,
            system,
            code_version: crate::checkpoint::CODE_VERSION.to_string(),
            resume: None,
        })
    }

    /// Sets the code version written into checkpoints and required of a resumed one (default
    /// [`crate::checkpoint::CODE_VERSION`], the crate version; a front-end adds its git commit).
    pub fn set_code_version(&mut self, version: impl Into<String>) {
        self.code_version = version.into();
    }

    /// The code version of [`Run::set_code_version`].
    pub fn code_version(&self) -> &str {
        &self.code_version
    }

    /// The scenario hash written into checkpoints ([`crate::checkpoint::scenario_hash`] of the
    /// scenario text).
    pub fn scenario_hash(&self) -> u64 {
        crate::checkpoint::scenario_hash(&self.loaded.text)
    }

    /// Resumes from `checkpoint`: refused unless it was written by a run of this very scenario
    /// text and code version; a DEM-only checkpoint is restored into the system at once, a
    /// coupled one when the coupled run builds its coupler. The run then continues bit for bit
    /// as the run that wrote the checkpoint did (DEM, fluid and coupler state; see
    /// [`crate::checkpoint`]).
    pub fn resume_from(&mut self, checkpoint: Checkpoint) -> Result<(), CheckpointError> {
        checkpoint.check_compatible(self.scenario_hash(), &self.code_version)?;
        let coupled = self.loaded.scenario.flow.is_some();
        match (
            coupled,
            checkpoint.fluid.is_some() && checkpoint.coupler.is_some(),
        ) {
            (false, false) => checkpoint.restore_dem(&mut self.system),
            (true, true) => {
                self.resume = Some(checkpoint);
                Ok(())
            }
            (c, _) => Err(CheckpointError::Restore {
                part: if c { "coupler" } else { "dem" },
                message: format!(
                    "the checkpoint is of a {} run, the scenario is {}",
                    if c { "DEM-only" } else { "coupled" },
                    if c { "coupled" } else { "DEM-only" }
                ),
            }),
        }
    }

    /// A DEM-only checkpoint of the current state.
    fn dem_checkpoint(&self) -> Checkpoint {
        let c = Checkpoint::of_dem(
            &self.system,
            &self.loaded.scenario.name,
            self.scenario_hash(),
        );
        with_version(c, &self.code_version)
    }

    /// The loaded scenario.
    pub fn loaded(&self) -> &Loaded {
        &self.loaded
    }

    /// The DEM inputs (Δt chosen, time-step criteria).
    pub fn inputs(&self) -> &DemInputs {
        &self.inputs
    }

    /// The DEM system, in its current state.
    pub fn system(&self) -> &DemSystem {
        &self.system
    }

    /// The start-up time-step table ([`timestep_table`] to the scenario's end time).
    pub fn timestep_table(&self) -> String {
        timestep_table(&self.inputs, self.loaded.scenario.time.end)
    }

    /// Steps to the scenario's end time (checked against `time.max_steps` by [`Run::new`]).
    pub fn total_steps(&self) -> u64 {
        self.inputs.steps
    }

    /// The run's size and a rough wall time ([`Estimate`]).
    pub fn estimate(&self) -> Estimate {
        Estimate::new(
            &self.loaded,
            self.total_steps(),
            self.system.spheres().len(),
        )
    }

    /// Runs to the scenario's end time in `output.samples` chunks, calling `on_sample` after
    /// each; an unstable stop ends the run early with status `unstable` and a diagnosis naming
    /// the criteria the step violates.
    pub fn execute(&mut self, on_sample: impl FnMut(&Sample)) -> Summary {
        self.execute_until(&|| false, on_sample)
    }

    /// [`Run::execute`] that asks `stop` every [`STOP_CHECK_STEPS`] steps (and after each
    /// sample) and, when it says so, ends after the current step with status `interrupted`
    /// (a SIGINT/SIGTERM handler's flag, a step budget). The steps taken are the same as
    /// without it.
    pub fn execute_until(
        &mut self,
        stop: &dyn Fn() -> bool,
        on_sample: impl FnMut(&Sample),
    ) -> Summary {
        self.execute_observed(stop, &mut OnSample(on_sample))
    }

    /// [`Run::execute_until`] reporting to an [`Observer`]: samples, and the frames of
    /// `output.frames` (the first at the current state, the last at the end of the run,
    /// whatever its status). The run is cut into pieces at the frame steps, which changes no
    /// step (`advance(n)` is `n` single steps).
    pub fn execute_observed(&mut self, stop: &dyn Fn() -> bool, obs: &mut dyn Observer) -> Summary {
        let total_steps = self.total_steps();
        let out = self.loaded.scenario.output;
        let dt = self.system.dt();
        let samples = out.samples as u64;
        let chunk = total_steps.div_ceil(samples).max(1);
        let frame_steps = if out.frames == 0 {
            u64::MAX
        } else {
            total_steps.div_ceil(out.frames as u64).max(1)
        };
        let ck_steps = if out.checkpoint_every == 0 {
            u64::MAX
        } else {
            out.checkpoint_every
        };
        let t0 = Instant::now();
        let mut status = ("completed".to_string(), None);
        let mut framed = None;
        let hash = self.scenario_hash();
        let frame = |sys: &DemSystem, framed: &mut Option<u64>, obs: &mut dyn Observer| {
            if out.frames == 0 || *framed == Some(sys.step_count()) {
                return Ok(());
            }
            *framed = Some(sys.step_count());
            obs.frame(&View {
                time: sys.time(),
                intervals: 0,
                dem: sys,
                fluid: None,
            })
        };
        if let Err(e) = frame(&self.system, &mut framed, obs) {
            status = output_failed(&e);
        }
        'run: while status.1.is_none() && self.system.step_count() < total_steps {
            let sys = &mut self.system;
            let n = chunk.min(total_steps - sys.step_count());
            let mut result = None;
            let mut left = n;
            while left > 0 {
                if stop() {
                    status = interrupted(sys.step_count(), sys.time());
                    break 'run;
                }
                let to_frame = frame_steps - sys.step_count() % frame_steps;
                let to_ck = ck_steps - sys.step_count() % ck_steps;
                let piece = left.min(STOP_CHECK_STEPS).min(to_frame).min(to_ck);
                let r = sys.advance(piece);
                let failed = r.is_err();
                result = Some(r);
                if failed {
                    break;
                }
                left -= piece;
                if sys.step_count() % frame_steps == 0 {
                    if let Err(e) = frame(sys, &mut framed, obs) {
                        status = output_failed(&e);
                        break 'run;
                    }
                }
                if sys.step_count() % ck_steps == 0 && sys.step_count() < total_steps {
                    let ck = Checkpoint::of_dem(sys, &self.loaded.scenario.name, hash);
                    if let Err(e) = obs.checkpoint(&with_version(ck, &self.code_version)) {
                        status = output_failed(&e);
                        break 'run;
                    }
                }
            }
            let Some(result) = result else { continue };
            match result {
                Ok(stats) => {
                    let (pair_contacts, wall_contacts) = stats
                        .contacts
                        .map(|c| (c.pair_contacts, c.wall_contacts))
                        .unwrap_or((0, 0));
                    obs.sample(&Sample {
                        time: sys.time(),
                        steps: sys.step_count(),
                        total_steps,
                        energy: sys.energy(),
                        pair_contacts,
                        wall_contacts,
                        max_speed: sys
                            .spheres()
                            .velocity
                            .iter()
                            .map(|v| v.length())
                            .fold(0.0, f64::max),
                    });
                }
                Err(e) => {
                    let exceeded: Vec<String> = self
                        .inputs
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
                    status = ("unstable".to_string(), Some(why));
                    break;
                }
            }
        }
        if let Err(e) = frame(&self.system, &mut framed, obs) {
            if status.1.is_none() {
                status = output_failed(&e);
            }
        }
        if status.0 == "completed" || status.0 == "interrupted" {
            if let Err(e) = obs.checkpoint(&self.dem_checkpoint()) {
                status = output_failed(&e);
            }
        }
        self.summary(status, t0.elapsed().as_secs_f64(), None)
    }

    /// The summary of the system's current state with this status, wall time and coupled
    /// figures; a non-finite figure makes it `unstable` ([`Summary::flag_non_finite`]).
    fn summary(
        &self,
        status: (String, Option<String>),
        wall: f64,
        coupled: Option<CoupledSummary>,
    ) -> Summary {
        let sys = &self.system;
        let spheres = sys.spheres().len();
        let mut summary = Summary {
            scenario: self.loaded.scenario.name.clone(),
            status: status.0,
            diagnosis: status.1,
            time: sys.time(),
            steps: sys.step_count(),
            dt: sys.dt(),
            spheres,
            wall_seconds: wall,
            sphere_steps_per_second: spheres as f64 * sys.step_count() as f64 / wall.max(1e-12),
            energy: sys.energy(),
            rods: rod_summaries(sys),
            timestep: self.inputs.report.clone(),
            coupled,
        };
        summary.flag_non_finite();
        summary
    }
}

/// `checkpoint` with its header's code version set to `version`.
fn with_version(mut checkpoint: Checkpoint, version: &str) -> Checkpoint {
    checkpoint.header.code_version = version.to_string();
    checkpoint
}

/// The observer's view of a coupler between intervals.
fn coupled_view(c: &Coupler<FluidIbSide, DemSide>) -> View<'_> {
    let dem = c.particles().system();
    View {
        time: dem.time(),
        intervals: c.steps(),
        dem,
        fluid: Some(c.fluid().solver()),
    }
}

/// The status and diagnosis of a run whose output failed (a full disk, a closed file).
fn output_failed(e: &str) -> (String, Option<String>) {
    (
        "output-failed".to_string(),
        Some(format!("writing the run's output failed: {e}")),
    )
}

/// The status and diagnosis of a run stopped on request.
fn interrupted(steps: u64, time: f64) -> (String, Option<String>) {
    (
        "interrupted".to_string(),
        Some(format!(
            "interrupted on request after step {steps} (t = {time:e} s)"
        )),
    )
}

impl Summary {
    /// The first non-finite figure of the summary (`energy.bond_elastic`, `rods[1].speed`,
    /// …), if any. The coupled `pressure_drop` and `flow_rate` are NaN by definition where the
    /// probe line lies in a wall, and are not counted.
    pub fn non_finite(&self) -> Option<String> {
        let e = &self.energy;
        let mut figures: Vec<(String, f64)> = vec![
            ("time".into(), self.time),
            ("dt".into(), self.dt),
            ("energy.translational".into(), e.translational),
            ("energy.rotational".into(), e.rotational),
            ("energy.bond_elastic".into(), e.bond_elastic),
            ("energy.gravitational".into(), e.gravitational),
            ("energy.verlet_correction".into(), e.verlet_correction),
        ];
        for (k, r) in self.rods.iter().enumerate() {
            figures.extend([
                (
                    format!("rods[{k}].centre_of_mass"),
                    r.centre_of_mass.iter().sum(),
                ),
                (format!("rods[{k}].speed"), r.speed),
                (format!("rods[{k}].end_to_end_ratio"), r.end_to_end_ratio),
                (format!("rods[{k}].max_curvature"), r.max_curvature),
                (format!("rods[{k}].lowest_point"), r.lowest_point),
            ]);
        }
        if let Some(c) = &self.coupled {
            figures.extend([
                ("coupled.mean_interval".into(), c.mean_interval),
                ("coupled.min_wall_gap".into(), c.min_wall_gap),
            ]);
        }
        figures
            .into_iter()
            .find(|(_, v)| !v.is_finite())
            .map(|(name, v)| format!("{name} = {v}"))
    }

    /// Marks a run whose figures are not all finite as `unstable` (never `completed` with a
    /// NaN), naming the figure.
    pub fn flag_non_finite(&mut self) {
        if let Some(what) = self.non_finite() {
            let why = format!("non-finite result: {what}");
            self.diagnosis = Some(match self.diagnosis.take() {
                Some(d) => format!("{d}; {why}"),
                None => why,
            });
            if self.status != "interrupted" {
                self.status = "unstable".into();
            }
        }
    }
}

/// Translates a coupler set-up error into a scenario error under `flow.`.
pub fn locate_coupling_error(l: &Loaded, e: CouplingError) -> ScenarioError {
    match e {
        CouplingError::InvalidParameter {
            field,
            value,
            reason,
        } => {
            let path = if field.starts_with("particles") || field == "time" {
                "time.dt".to_string()
            } else {
                format!("flow.{field}")
            };
            l.invalid(&path, &value, reason)
        }
        other => l.invalid("flow", "(see reason)", other.to_string()),
    }
}

impl Run {
    /// Runs the coupled scenario (its `flow` section) to the end time, calling `on_start` with
    /// the start-up time-step table (eqs 10–14) and `on_sample` after every coupling interval; a failure mid-run ends it with status `unstable` and the
    /// diagnosis (step, time, sphere or solve), and the summary is still returned.
    pub fn execute_coupled(
        &mut self,
        on_start: impl FnOnce(&crate::schedule::TimeStepTable),
        on_sample: impl FnMut(&CoupledSample),
    ) -> Result<Summary, ScenarioError> {
        self.execute_coupled_until(&|| false, on_start, on_sample)
    }

    /// [`Run::execute_coupled`] that asks `stop` after every coupling interval and, when it
    /// says so, ends there with status `interrupted`.
    pub fn execute_coupled_until(
        &mut self,
        stop: &dyn Fn() -> bool,
        on_start: impl FnOnce(&crate::schedule::TimeStepTable),
        on_sample: impl FnMut(&CoupledSample),
    ) -> Result<Summary, ScenarioError> {
        self.execute_coupled_observed(stop, &mut OnCoupled(Some(on_start), on_sample))
    }

    /// [`Run::execute_coupled_until`] reporting to an [`Observer`]: the start-up table, a
    /// sample after every interval, and the frames of `output.frames` (at the start, after the
    /// first interval reaching each frame time, and at the end whatever the status).
    pub fn execute_coupled_observed(
        &mut self,
        stop: &dyn Fn() -> bool,
        obs: &mut dyn Observer,
    ) -> Result<Summary, ScenarioError> {
        let flow = self.loaded.scenario.flow.ok_or_else(|| {
            self.loaded.invalid(
                "flow",
                "absent",
                "a coupled run needs a flow section".to_string(),
            )
        })?;
        let walls = self.inputs.config.walls.clone();
        let mut c = flow
            .build(self.system.clone(), &walls)
            .map_err(|e| locate_coupling_error(&self.loaded, e))?;
        if let Some(ck) = self.resume.take() {
            ck.restore_coupler(&mut c).map_err(|e| {
                self.loaded
                    .invalid("restart", "(checkpoint)", e.to_string())
            })?;
        }
        let startup_table = c.table().to_string();
        obs.start(c.table());
        let end = self.loaded.scenario.time.end;
        let out = self.loaded.scenario.output;
        let mut clock = FrameClock::new(end, out.frames);
        let (name, hash) = (self.loaded.scenario.name.clone(), self.scenario_hash());
        let ck_every = out.checkpoint_every;
        let mut ck_done = c.particles().system().step_count() / ck_every.max(1);
        let checkpoint = |c: &mut Coupler<FluidIbSide, DemSide>, obs: &mut dyn Observer| {
            let ck =
                Checkpoint::of_coupler_for_restart(c, &name, hash).map_err(|e| e.to_string())?;
            obs.checkpoint(&with_version(ck, &self.code_version))
        };
        let mut output_error = None;
        let mut framed = None;
        if clock.due(c.time()) {
            framed = Some(c.steps());
            if let Err(e) = obs.frame(&coupled_view(&c)) {
                output_error = Some(e);
            }
        }
        let t0 = Instant::now();
        let mut status = ("completed".to_string(), None);
        let mut r = Ok(());
        while output_error.is_none() && c.time() < end * (1.0 - 1e-12) {
            let rep = match c.step() {
                Ok(rep) => rep,
                Err(e) => {
                    r = Err(e);
                    break;
                }
            };
            let s = c.spheres();
            let com = s.iter().map(|s| s.position).sum::<DVec3>() / s.len().max(1) as f64;
            obs.coupled_sample(&CoupledSample {
                time: rep.time,
                end,
                intervals: rep.step,
                interval: rep.interval,
                substeps: rep.substeps,
                centre_of_mass: com,
                max_speed: s.iter().map(|s| s.velocity.length()).fold(0.0, f64::max),
            });
            if clock.due(c.time()) {
                framed = Some(c.steps());
                if let Err(e) = obs.frame(&coupled_view(&c)) {
                    output_error = Some(e);
                    break;
                }
            }
            let k = c.particles().system().step_count() / ck_every.max(1);
            if ck_every > 0 && k > ck_done && c.time() < end * (1.0 - 1e-12) {
                ck_done = k;
                if let Err(e) = checkpoint(&mut c, obs) {
                    output_error = Some(e);
                    break;
                }
            }
            if stop() {
                break;
            }
        }
        if !clock.off() && framed != Some(c.steps()) && output_error.is_none() {
            if let Err(e) = obs.frame(&coupled_view(&c)) {
                output_error = Some(e);
            }
        }
        if r.is_ok() && output_error.is_none() {
            if let Err(e) = checkpoint(&mut c, obs) {
                output_error = Some(e);
            }
        }
        let stopped = r.is_ok() && c.time() < end * (1.0 - 1e-12);
        if let Err(e) = r {
            status = ("unstable".to_string(), Some(e.to_string()));
        } else if let Some(e) = &output_error {
            status = output_failed(e);
        }
        let wall = t0.elapsed().as_secs_f64();
        let totals = *c.totals();
        let table = c.table().to_string();
        let ci_over_tau = c.table().ci_over_tau;
        let (fluid, parts) = c.into_parts();
        let solver = fluid.solver();
        let g = solver.grid();
        let mid = 0.5 * (g.origin + g.max());
        let pressure_drop = crate::setup::pressure_drop_x(solver);
        let flow_rate = solver.flow_rate(0, mid.x).unwrap_or(f64::NAN);
        self.system = parts.system().clone();
        let sys = &self.system;
        if stopped && output_error.is_none() {
            status = interrupted(sys.step_count(), sys.time());
        }
        let sp = sys.spheres();
        let (mut gap, mut gap_id) = (f64::INFINITY, u64::MAX);
        for k in 0..sp.len() {
            let d = walls.signed_distance(sp.position[k]) - sp.radius[k];
            if d < gap {
                gap = d;
                gap_id = sp.id[k];
            }
        }
        let coupled = CoupledSummary {
            table,
            startup_table,
            intervals: totals.step,
            mean_interval: totals.interval / totals.step.max(1) as f64,
            ci_over_tau,
            fluid_seconds: totals.fluid_seconds,
            dem_seconds: totals.dem_seconds,
            coupler_seconds: totals.coupler_seconds,
            cells: g.n_cells(),
            pressure_drop,
            flow_rate,
            min_wall_gap: gap,
            min_wall_gap_sphere: gap_id,
        };
        Ok(self.summary(status, wall, Some(coupled)))
    }
}

/// Builds and runs a loaded scenario ([`Run::new`], [`Run::execute`]); pass `|_| {}` for no
/// progress callback.
pub fn run_scenario(
    loaded: Loaded,
    on_sample: impl FnMut(&Sample),
) -> Result<Summary, ScenarioError> {
    Ok(Run::new(loaded)?.execute(on_sample))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::scenario::parse;

    /// The DEM-only scenario.
    const ROD_DROP: &str = include_str!("../../../../scenarios/rod-drop.ron");

    #[test]
    fn an_unstable_stop_is_a_summary_naming_the_violated_criteria() {
        let text = ROD_DROP.replacen("end: 1.0", "end: 0.05", 1).replacen(
            "dt: Auto(fraction: 1.0)",
            "dt: Fixed(1.0e-3), allow_unstable_dt: true",
            1,
        );
        let mut run = Run::new(parse("test.ron", &text).expect("parses")).expect("builds");
        assert_eq!(run.total_steps(), 50);
        let mut last = None;
        let summary = run.execute(|s| last = Some(s.steps));
        assert_eq!(summary.status, "unstable");
        let why = summary.diagnosis.expect("a diagnosis");
        assert!(why.contains("the step violates: Rayleigh"), "{why}");
        assert!(summary.steps < 50 && last.is_none_or(|n| n < summary.steps));
        assert_eq!(summary.steps, run.system().step_count());
    }
}
