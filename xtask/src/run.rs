//! `cargo xtask run` and `cargo xtask check`: the command line over
//! [`coupling_scheduler::runner`]: print the scenario, its time-step table and the run's
//! estimate, run with a progress bar, print the sample rows and the summary, and write
//! `summary.json`.
//!
//! The output directory and the summary path are checked before the run starts (a `--out`
//! that is a file or cannot be written, a `summary.json` that is a directory, fail at once).
//! `summary.json` is written atomically (temporary file + rename): with status `running` at
//! the start, so what a killed run leaves says it is incomplete, and with the final status at
//! the end. A stop request (SIGINT/SIGTERM in `main`) ends the run after the current step
//! with status `interrupted` and an error (non-zero exit).

use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, Ordering};

use anyhow::Context;
use coupling_scheduler::checkpoint::Checkpoint;
use coupling_scheduler::runner::{CoupledSample, Observer, Run, Sample, Summary, View};
use coupling_scheduler::scenario;

/// `cargo xtask check`: parse, validate, build, print the time-step table and the estimate.
pub fn check(path: Option<&Path>) -> anyhow::Result<()> {
    let run = Run::new(scenario::load(path)?)?;
    let (l, sys) = (run.loaded(), run.system());
    println!("scenario `{}` ({}): OK", l.scenario.name, l.file);
    println!(
        "  {} rods, {} spheres, {} bonds, {} walls",
        sys.rods().len(),
        sys.spheres().len(),
        sys.bonds().len(),
        l.scenario.walls.len()
    );
    print!("{}", run.timestep_table());
    println!("{}", run.estimate());
    Ok(())
}

/// Writes `bytes` to `path` atomically: a temporary file in the same directory, synced, then
/// renamed over `path` (a reader sees the old or the new file, never a part).
pub fn write_atomic(path: &Path, bytes: &[u8]) -> anyhow::Result<()> {
    use std::io::Write;
    let name = path
        .file_name()
        .with_context(|| format!("{} has no file name", path.display()))?;
    let tmp = path.with_file_name(format!(
        ".{}.tmp-{}",
        name.to_string_lossy(),
        std::process::id()
    ));
    let write = || -> std::io::Result<()> {
        let mut f = std::fs::File::create(&tmp)?;
        f.write_all(bytes)?;
        f.sync_all()?;
        std::fs::rename(&tmp, path)
    };
    write().map_err(|e| {
        let _ = std::fs::remove_file(&tmp);
        anyhow::anyhow!("cannot write {}: {e}", path.display())
    })
}

/// Checks and prepares the output directory before a run: creates it, refuses a `--out` that
/// is not a directory and a summary path that is a directory, and returns the summary path.
/// Whether the directory can be written is found by writing the `running` summary.
pub fn prepare_out(out_dir: &Path) -> anyhow::Result<PathBuf> {
    if out_dir.exists() && !out_dir.is_dir() {
        anyhow::bail!(
            "output directory {} exists and is not a directory",
            out_dir.display()
        );
    }
    std::fs::create_dir_all(out_dir)
        .with_context(|| format!("cannot create output directory {}", out_dir.display()))?;
    let file = out_dir.join("summary.json");
    if file.exists() && !file.is_file() {
        anyhow::bail!(
            "summary path {} exists and is not a regular file",
            file.display()
        );
    }
    Ok(file)
}

/// The summary written when a run starts: status `running` (what stays on disk if the
/// process is killed).
fn running_summary(run: &Run) -> serde_json::Value {
    let e = run.estimate();
    serde_json::json!({
        "scenario": run.loaded().scenario.name,
        "status": "running",
        "diagnosis": "the run has started and not finished: a summary still `running` after \
                      the process ended is from a run that was killed",
        "steps": 0,
        "total_steps": e.dem_steps,
        "dt": run.system().dt(),
        "spheres": e.spheres,
        "estimated_wall_seconds": e.wall_seconds,
    })
}

/// One sample row of the console table.
fn sample_row(s: &Sample) -> String {
    format!(
        "{:>10.4} {:>12.4e} {:>12.4e} {:>12.4e} {:>9} {:>9} {:>12.4e}",
        s.time,
        s.energy.kinetic(),
        s.energy.bond_elastic,
        s.energy.total(),
        s.pair_contacts,
        s.wall_contacts,
        s.max_speed
    )
}

/// How `cargo xtask run` runs: where it writes, what it may overwrite, what it resumes.
#[derive(Debug, Clone, Default)]
pub struct RunOptions {
    /// Output directory (default `out/<scenario name>`).
    pub out: Option<PathBuf>,
    /// No progress bar, no periodic progress lines.
    pub quiet: bool,
    /// Overwrite the results of an earlier run in the output directory.
    pub force: bool,
    /// Resume from this checkpoint (written by a run of the same scenario text and code).
    pub restart: Option<PathBuf>,
}

/// `cargo xtask run`: runs the scenario, prints the tables, writes `summary.json` and returns
/// the summary (an unstable stop is an error, after the summary is written).
pub fn run(path: Option<&Path>, out: Option<PathBuf>, quiet: bool) -> anyhow::Result<Summary> {
    let options = RunOptions {
        out,
        quiet,
        force: false,
        restart: None,
    };
    run_with(path, &options, &AtomicBool::new(false))
}

/// [`run`] that stops after the current step once `stop` is set (the signal handler's flag):
/// the summary then says `interrupted` and the result is an error.
pub fn run_until(
    path: Option<&Path>,
    out: Option<PathBuf>,
    quiet: bool,
    stop: &AtomicBool,
) -> anyhow::Result<Summary> {
    let options = RunOptions {
        out,
        quiet,
        force: false,
        restart: None,
    };
    run_with(path, &options, stop)
}

/// The files of a run in its output directory.
#[derive(Debug, Clone)]
pub struct OutPaths {
    /// The output directory.
    pub dir: PathBuf,
    /// `summary.json`.
    pub summary: PathBuf,
    /// `run.mcap` (when `output.mcap` is on).
    pub mcap: PathBuf,
}

/// [`prepare_out`] plus the rule that a run never overwrites an earlier run's results silently:
/// a directory already holding `summary.json` or `run.mcap` is refused unless `force`.
pub fn prepare_run_out(dir: &Path, force: bool) -> anyhow::Result<OutPaths> {
    let summary = prepare_out(dir)?;
    let mcap = dir.join("run.mcap");
    if mcap.exists() && !mcap.is_file() {
        anyhow::bail!(
            "run file path {} exists and is not a regular file",
            mcap.display()
        );
    }
    let earlier: Vec<String> = [&summary, &mcap]
        .into_iter()
        .filter(|p| p.exists())
        .map(|p| {
            p.file_name()
                .unwrap_or_default()
                .to_string_lossy()
                .into_owned()
        })
        .collect();
    if !force && !earlier.is_empty() {
        anyhow::bail!(
            "output directory {} already holds an earlier run ({}): pass --force to overwrite it, or --out DIR",
            dir.display(),
            earlier.join(", ")
        );
    }
    Ok(OutPaths {
        dir: dir.to_path_buf(),
        summary,
        mcap,
    })
}

/// What `cargo xtask run` shows on the console: the sample rows and the progress bar.
struct Console<'a> {
    bar: &'a indicatif::ProgressBar,
    t0: std::time::Instant,
    last_print: f64,
}

impl Console<'_> {
    /// A row above the progress bar on a terminal, straight to stdout otherwise (indicatif
    /// draws nothing, not even `println`, when its target is hidden).
    fn emit(&self, row: &str) {
        if self.bar.is_hidden() {
            println!("{row}");
        } else {
            self.bar.println(row);
        }
    }
}

/// The run's observer: the console, and the run file when one is written.
struct RunObserver<'a> {
    console: Console<'a>,
    recorder: Option<crate::output::Recorder>,
    /// The output directory (checkpoints go there).
    dir: PathBuf,
    /// Checkpoints written.
    checkpoints: Vec<PathBuf>,
    /// Seconds spent writing them.
    checkpoint_seconds: f64,
}

impl Observer for RunObserver<'_> {
    fn checkpoint(&mut self, ck: &Checkpoint) -> Result<(), String> {
        let t0 = std::time::Instant::now();
        let path = self
            .dir
            .join(format!("checkpoint-{:012}.ckpt", ck.header.dem_steps));
        ck.write(&path).map_err(|e| e.to_string())?;
        self.checkpoint_seconds += t0.elapsed().as_secs_f64();
        if let Some(r) = &mut self.recorder {
            r.event(
                ck.header.time,
                ck.header.dem_steps,
                "checkpoint",
                &path.display().to_string(),
            )?;
        }
        self.checkpoints.push(path);
        Ok(())
    }

    fn start(&mut self, table: &coupling_scheduler::TimeStepTable) {
        self.console
            .emit(&format!("coupling time steps (start-up):\n{table}"));
    }

    fn sample(&mut self, s: &Sample) {
        self.console.emit(&sample_row(s));
        self.console.bar.set_position(s.steps);
        self.console.bar.set_message(format!("t = {:.4} s", s.time));
    }

    fn coupled_sample(&mut self, s: &CoupledSample) {
        let c = &mut self.console;
        c.bar
            .set_position((1000.0 * s.time / s.end).min(1000.0) as u64);
        let wall = c.t0.elapsed().as_secs_f64();
        let rate = s.intervals as f64 / wall.max(1e-9);
        let eta = wall * (s.end - s.time).max(0.0) / s.time.max(1e-300);
        c.bar.set_message(format!(
            "t = {:.4e} / {:.4e} s, {rate:.2} intervals/s, ETA {eta:.0} s",
            s.time, s.end
        ));
        if c.bar.is_hidden() && (wall - c.last_print >= 5.0 || s.time >= s.end) {
            c.last_print = wall;
            c.emit(&format!(
                "t = {:.4e} / {:.4e} s  interval {:>5} ({:.2e} s, {} substeps)  rod centre ({:.2}, {:.2}, {:.2}) µm  {rate:.2} intervals/s  ETA {eta:.0} s",
                s.time, s.end, s.intervals, s.interval, s.substeps,
                s.centre_of_mass.x * 1e6, s.centre_of_mass.y * 1e6, s.centre_of_mass.z * 1e6
            ));
        }
    }

    fn frame(&mut self, view: &View<'_>) -> Result<(), String> {
        match &mut self.recorder {
            Some(r) => r.frame(view),
            None => Ok(()),
        }
    }
}

/// [`run`] with every option ([`RunOptions`]) and the stop flag of [`run_until`].
pub fn run_with(
    path: Option<&Path>,
    options: &RunOptions,
    stop: &AtomicBool,
) -> anyhow::Result<Summary> {
    let mut run = Run::new(scenario::load(path)?)?;
    run.set_code_version(crate::output::code_version());
    if let Some(ck) = &options.restart {
        let checkpoint = Checkpoint::read(ck)?;
        run.resume_from(checkpoint)
            .with_context(|| format!("cannot resume from {}", ck.display()))?;
    }
    let out_dir = options
        .out
        .clone()
        .unwrap_or_else(|| PathBuf::from("out").join(&run.loaded().scenario.name));
    let paths = prepare_run_out(&out_dir, options.force)?;
    let file = paths.summary.clone();
    write_atomic(
        &file,
        serde_json::to_string_pretty(&running_summary(&run))?.as_bytes(),
    )?;
    let (l, sys) = (run.loaded(), run.system());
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
    print!("{}", run.timestep_table());
    println!("{}", run.estimate());
    if let Some(ck) = &options.restart {
        println!(
            "resuming from {} at t = {:.6e} s, DEM step {}",
            ck.display(),
            run.system().time(),
            run.system().step_count()
        );
    }
    let coupled = l.scenario.flow.is_some();
    if coupled {
        println!(
            "coupled run: the DEM table above is the particle side; the coupling table follows"
        );
    }
    let recorder = if l.scenario.output.mcap {
        Some(crate::output::Recorder::create(&paths.mcap, &run)?)
    } else {
        None
    };

    let bar = if options.quiet {
        indicatif::ProgressBar::hidden()
    } else {
        indicatif::ProgressBar::new(if coupled { 1000 } else { run.total_steps() })
    };
    bar.set_style(
        indicatif::ProgressStyle::with_template(
            "{bar:40} {msg} [{elapsed_precise} < {eta_precise}, {per_sec}]",
        )
        .expect("static template"),
    );
    let mut obs = RunObserver {
        console: Console {
            bar: &bar,
            t0: std::time::Instant::now(),
            last_print: 0.0,
        },
        recorder,
        dir: paths.dir.clone(),
        checkpoints: Vec::new(),
        checkpoint_seconds: 0.0,
    };
    let stopped = || stop.load(Ordering::Relaxed);
    let summary = if coupled {
        run.execute_coupled_observed(&stopped, &mut obs)?
    } else {
        obs.console.emit(&format!(
            "{:>10} {:>12} {:>12} {:>12} {:>9} {:>9} {:>12}",
            "t (s)", "E_kin (J)", "E_bond (J)", "E_total (J)", "contacts", "walls", "max v (m/s)"
        ));
        run.execute_observed(&stopped, &mut obs)
    };
    if let Some(why) = &summary.diagnosis {
        bar.abandon();
        eprintln!("run stopped: {why}");
    }
    bar.finish_and_clear();
    let written = match obs.recorder.take() {
        Some(r) => Some(r.finish(&summary)?),
        None => None,
    };
    write_atomic(&file, serde_json::to_string_pretty(&summary)?.as_bytes())?;
    print_summary(&summary);
    println!("  written: {}", file.display());
    if let Some(w) = &written {
        println!("  written: {w}");
    }
    if let Some(last) = obs.checkpoints.last() {
        println!(
            "  written: {} checkpoint(s) in {:.2} s, the last {} (resume with --restart)",
            obs.checkpoints.len(),
            obs.checkpoint_seconds,
            last.display()
        );
    }
    if let Some(d) = &summary.diagnosis {
        anyhow::bail!("run {}: {d}", summary.status);
    }
    Ok(summary)
}

/// Prints the end-of-run summary: status, per-rod table, coupled figures.
fn print_summary(summary: &Summary) {
    println!(
        "summary ({}): t = {:.4} s in {} steps, {:.2} s wall, {:.3e} sphere-steps/s",
        summary.status,
        summary.time,
        summary.steps,
        summary.wall_seconds,
        summary.sphere_steps_per_second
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
    if let Some(c) = &summary.coupled {
        println!(
            "  {} intervals (mean {:.3e} s, CI/tau_p {:.1} at the end), {} cells; wall: fluid {:.1} s, DEM {:.1} s, coupler {:.2} s",
            c.intervals,
            c.mean_interval,
            c.ci_over_tau,
            c.cells,
            c.fluid_seconds,
            c.dem_seconds,
            c.coupler_seconds
        );
        println!(
            "  pressure drop {:.4} Pa, flow rate {:.4e} m³/s, min gap to the walls {:.3e} m (sphere id {})",
            c.pressure_drop, c.flow_rate, c.min_wall_gap, c.min_wall_gap_sphere
        );
    }
}

/// `cargo xtask bench dem|fluid`.
pub fn bench(root: &Path, what: &str) -> anyhow::Result<()> {
    crate::bench::bench(root, what)
}
