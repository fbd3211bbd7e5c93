//! The run file: what `cargo xtask run` records through [`coupling_scheduler::runner::Observer`]
//! — the DEM state and the fluid slice of each frame converted to the [`io_mcap`] model (this
//! module reads `dem-bonds` and `fluid-ib` through their public field access only), and the
//! events of the run.

use std::collections::BTreeMap;

use coupling_scheduler::runner::{RodSummary, View, rod_summaries};
use dem_bonds::system::DemSystem;
use fluid_ib::FluidSolver;
use glam::DVec3;
use io_mcap::{FluidSlice, RodRecord, RodScalars, SphereFrame};

/// The code version recorded in run files and checkpoints: the crate version and the git
/// commit the binary was built from (`unknown` outside a git checkout).
pub fn code_version() -> String {
    format!(
        "rodflow {} (git {})",
        env!("CARGO_PKG_VERSION"),
        option_env!("RODFLOW_GIT").unwrap_or("unknown")
    )
}

/// Every sphere of the system, in storage order, with its unbroken bonds as index pairs.
pub fn sphere_frame(sys: &DemSystem) -> SphereFrame {
    let sp = sys.spheres();
    let bonds = sys
        .bonds()
        .iter()
        .filter(|b| !b.broken)
        .filter_map(|b| Some([sys.index_of(b.a)? as u32, sys.index_of(b.b)? as u32]))
        .collect();
    SphereFrame {
        time: sys.time(),
        step: sys.step_count(),
        id: sp.id.clone(),
        rod: sp.rod.clone(),
        radius: sp.radius.clone(),
        position: sp.position.clone(),
        velocity: sp.velocity.clone(),
        omega: sp.omega.clone(),
        orientation: sp.orientation.clone(),
        bonds,
    }
}

/// Index of the cell layer along `axis` whose centres lie nearest to `at` (m).
fn layer(origin: f64, h: f64, n: usize, at: f64) -> usize {
    let k = ((at - origin) / h - 0.5).round();
    k.clamp(0.0, (n - 1) as f64) as usize
}

/// The plane slice of the fluid normal to `axis` through the cell layer nearest to `at`
/// (default: the domain's mid-plane), on the cell centres: velocity (the average of each
/// component's two faces), speed and pressure; NaN in the cells that take no part in the flow
/// ([`FluidSolver::cell_is_fluid`]: inside static walls, and inside an immersed sphere once the
/// solver has placed it).
pub fn fluid_slice(s: &FluidSolver, axis: usize, at: Option<f64>) -> FluidSlice {
    let g = s.grid();
    let n = g.cells;
    let h = g.spacing;
    let at = at.unwrap_or(0.5 * (g.origin[axis] + g.max()[axis]));
    let k = layer(g.origin[axis], h, n[axis], at);
    let (a, b) = match axis {
        0 => (1, 2),
        1 => (0, 2),
        _ => (0, 1),
    };
    let cells = s.cell_velocities();
    let p = s.pressure();
    let len = n[a] * n[b];
    let (mut velocity, mut speed, mut pressure) = (
        Vec::with_capacity(len),
        Vec::with_capacity(len),
        Vec::with_capacity(len),
    );
    for j in 0..n[b] {
        for i in 0..n[a] {
            let mut ijk = [0usize; 3];
            (ijk[axis], ijk[a], ijk[b]) = (k, i, j);
            let idx = ijk[0] + n[0] * (ijk[1] + n[1] * ijk[2]);
            if s.cell_is_fluid(idx) {
                velocity.push(cells[idx]);
                speed.push(cells[idx].length());
                pressure.push(p[idx]);
            } else {
                velocity.push(DVec3::NAN);
                speed.push(f64::NAN);
                pressure.push(f64::NAN);
            }
        }
    }
    let mut origin = g.origin + 0.5 * h * DVec3::ONE;
    origin[axis] = g.origin[axis] + (k as f64 + 0.5) * h;
    FluidSlice {
        time: s.time(),
        step: s.steps(),
        normal_axis: axis,
        origin,
        cell_size: [h, h],
        dims: [n[a], n[b]],
        velocity,
        speed,
        pressure,
    }
}

/// One rod's record from its summary.
fn rod_record(r: &RodSummary) -> RodRecord {
    RodRecord {
        rod: r.rod as u32,
        centre_of_mass: r.centre_of_mass,
        velocity: r.velocity,
        end_to_end_ratio: r.end_to_end_ratio,
        max_curvature: r.max_curvature,
        orientation: r.orientation_xy,
    }
}

/// Per-rod and run-level scalars of a frame: the rods' shape and motion, the energies, and in
/// a coupled run the pressure drop along x and the coupling intervals.
pub fn rod_scalars(view: &View<'_>) -> RodScalars {
    let sys = view.dem;
    let e = sys.energy();
    let mut run = BTreeMap::new();
    run.insert("kinetic_energy".to_string(), e.kinetic());
    run.insert("bond_energy".to_string(), e.bond_elastic);
    run.insert("total_energy".to_string(), e.total());
    run.insert("max_speed".to_string(), sys.max_speed());
    if let Some(f) = view.fluid {
        run.insert(
            "pressure_drop".to_string(),
            coupling_scheduler::setup::pressure_drop_x(f),
        );
        run.insert("intervals".to_string(), view.intervals as f64);
    }
    RodScalars {
        time: view.time,
        step: sys.step_count(),
        rods: rod_summaries(sys).iter().map(rod_record).collect(),
        run,
    }
}

/// The run file of `cargo xtask run`: an [`io_mcap::RunWriter`] fed by the runner's frames,
/// with a `started` event at the start and the run's status as the last event.
pub struct Recorder {
    writer: io_mcap::RunWriter,
    path: std::path::PathBuf,
    slice_axis: usize,
    slice_at: Option<f64>,
    frames: u64,
    /// Seconds spent in [`Recorder::frame`] on the run's thread (conversion and hand-over).
    seconds: f64,
}

impl Recorder {
    /// Opens `path` for the run: the metadata (scenario text, code version, time-step table)
    /// and the static scene (domain box, walls) go in first.
    pub fn create(path: &std::path::Path, run: &coupling_scheduler::Run) -> anyhow::Result<Self> {
        let l = run.loaded();
        let sc = &l.scenario;
        let sys = run.system();
        let mut extra = BTreeMap::new();
        extra.insert("end_time".to_string(), format!("{:e}", sc.time.end));
        extra.insert("dem_dt".to_string(), format!("{:e}", sys.dt()));
        extra.insert("spheres".to_string(), sys.spheres().len().to_string());
        extra.insert("rods".to_string(), sys.rods().len().to_string());
        extra.insert(
            "threads".to_string(),
            rayon::current_num_threads().to_string(),
        );
        extra.insert("frames".to_string(), sc.output.frames.to_string());
        let meta = io_mcap::RunMetadata {
            scenario_name: sc.name.clone(),
            scenario_file: l.file.clone(),
            scenario_text: l.text.clone(),
            code_version: code_version(),
            timestep_table: run.timestep_table(),
            extra,
        };
        let scene = io_mcap::StaticScene {
            domain_min: DVec3::from_array(sc.domain.min),
            domain_max: DVec3::from_array(sc.domain.max),
            walls: sys.config().walls.walls.clone(),
        };
        let options = io_mcap::WriterOptions {
            end_time: Some(sc.time.end),
            ..Default::default()
        };
        let mut writer = io_mcap::RunWriter::create(path, &meta, &scene, options)?;
        writer.event(&io_mcap::Event {
            time: sys.time(),
            step: sys.step_count(),
            kind: "started".to_string(),
            rod: None,
            detail: format!("scenario `{}` ({})", sc.name, l.file),
        })?;
        Ok(Self {
            writer,
            path: path.to_path_buf(),
            slice_axis: sc.output.slice_axis,
            slice_at: sc.output.slice_at,
            frames: 0,
            seconds: 0.0,
        })
    }

    /// Records one frame: spheres and bonds, the fluid slice (coupled runs), the scalars.
    pub fn frame(&mut self, view: &View<'_>) -> Result<(), String> {
        let t0 = std::time::Instant::now();
        let r = self.record(view);
        self.seconds += t0.elapsed().as_secs_f64();
        r
    }

    /// [`Recorder::frame`] without the clock.
    fn record(&mut self, view: &View<'_>) -> Result<(), String> {
        let w = &mut self.writer;
        w.frame(&sphere_frame(view.dem))
            .map_err(|e| e.to_string())?;
        if let Some(f) = view.fluid {
            w.fluid(&fluid_slice(f, self.slice_axis, self.slice_at))
                .map_err(|e| e.to_string())?;
        }
        w.rods(&rod_scalars(view)).map_err(|e| e.to_string())?;
        self.frames += 1;
        Ok(())
    }

    /// Records an event (`kind`, with `detail`) at simulated `time` and DEM `step`.
    pub fn event(&mut self, time: f64, step: u64, kind: &str, detail: &str) -> Result<(), String> {
        self.writer
            .event(&io_mcap::Event {
                time,
                step,
                kind: kind.to_string(),
                rod: None,
                detail: detail.to_string(),
            })
            .map_err(|e| e.to_string())
    }

    /// Records the run's end (its status and diagnosis as the last event) and closes the file
    /// (summary and index); returns a line saying what was written.
    pub fn finish(mut self, summary: &coupling_scheduler::Summary) -> anyhow::Result<String> {
        self.writer.event(&io_mcap::Event {
            time: summary.time,
            step: summary.steps,
            kind: summary.status.clone(),
            rod: None,
            detail: summary.diagnosis.clone().unwrap_or_default(),
        })?;
        let stats = self.writer.finish()?;
        Ok(format!(
            "{} ({} frames, {:.1} MB; recording took {:.2} s on the run's thread, {:.2} s in the background)",
            self.path.display(),
            self.frames,
            stats.bytes as f64 / 1e6,
            self.seconds,
            stats.writer_seconds
        ))
    }
}
