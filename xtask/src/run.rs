//! `cargo xtask run` and `cargo xtask check`: the command line over
//! [`coupling_scheduler::runner`]: print the scenario and its time-step table, run with a
//! progress bar, print the sample rows and the summary, and write `summary.json`.

use std::path::{Path, PathBuf};

use coupling_scheduler::runner::{Run, Sample, Summary};
use coupling_scheduler::scenario;

/// `cargo xtask check`: parse, validate, build, print the time-step table.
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
    Ok(())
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

/// `cargo xtask run`: runs the scenario, prints the tables, writes `summary.json` and returns
/// the summary (an unstable stop is an error, after the summary is written).
pub fn run(path: Option<&Path>, out: Option<PathBuf>, quiet: bool) -> anyhow::Result<Summary> {
    let mut run = Run::new(scenario::load(path)?)?;
    let (l, sys) = (run.loaded(), run.system());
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
    print!("{}", run.timestep_table());
    let l_has_flow = l.scenario.flow.is_some();
    if l_has_flow {
        println!(
            "coupled run: the DEM table above is the particle side; the coupling table follows"
        );
    }
    let out_dir = out.unwrap_or_else(|| PathBuf::from("out").join(&l.scenario.name));
    std::fs::create_dir_all(&out_dir)?;

    let bar = if quiet {
        indicatif::ProgressBar::hidden()
    } else {
        indicatif::ProgressBar::new(run.total_steps())
    };
    bar.set_style(
        indicatif::ProgressStyle::with_template(
            "{bar:40} {msg} [{elapsed_precise} < {eta_precise}, {per_sec}]",
        )
        .expect("static template"),
    );
    // Sample rows go above the progress bar on a terminal, straight to stdout otherwise
    // (indicatif draws nothing, not even `println`, when its target is hidden).
    let emit = |row: &str| {
        if bar.is_hidden() {
            println!("{row}");
        } else {
            bar.println(row);
        }
    };
    let summary = if l_has_flow {
        bar.set_length(1000);
        let t0 = std::time::Instant::now();
        let mut last_print = 0.0f64;
        run.execute_coupled(
            |t| emit(&format!("coupling time steps (start-up):\n{t}")),
            |s| {
            bar.set_position((1000.0 * s.time / s.end).min(1000.0) as u64);
            let wall = t0.elapsed().as_secs_f64();
            let rate = s.intervals as f64 / wall.max(1e-9);
            let eta = wall * (s.end - s.time).max(0.0) / s.time.max(1e-300);
            bar.set_message(format!(
                "t = {:.4e} / {:.4e} s, {rate:.2} intervals/s, ETA {eta:.0} s",
                s.time, s.end
            ));
            if bar.is_hidden() && (wall - last_print >= 5.0 || s.time >= s.end) {
                last_print = wall;
                emit(&format!(
                    "t = {:.4e} / {:.4e} s  interval {:>5} ({:.2e} s, {} substeps)  rod centre ({:.2}, {:.2}, {:.2}) µm  {rate:.2} intervals/s  ETA {eta:.0} s",
                    s.time, s.end, s.intervals, s.interval, s.substeps,
                    s.centre_of_mass.x * 1e6, s.centre_of_mass.y * 1e6, s.centre_of_mass.z * 1e6
                ));
            }
        },
        )?
    } else {
        emit(&format!(
            "{:>10} {:>12} {:>12} {:>12} {:>9} {:>9} {:>12}",
            "t (s)", "E_kin (J)", "E_bond (J)", "E_total (J)", "contacts", "walls", "max v (m/s)"
        ));
        run.execute(|s| {
            emit(&sample_row(s));
            bar.set_position(s.steps);
            bar.set_message(format!("t = {:.4} / {end} s", s.time));
        })
    };
    if let Some(why) = &summary.diagnosis {
        bar.abandon();
        eprintln!("run stopped: {why}");
    }
    bar.finish_and_clear();
    let file = out_dir.join("summary.json");
    std::fs::write(&file, serde_json::to_string_pretty(&summary)?)?;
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
    println!("  written: {}", file.display());
    if let Some(d) = &summary.diagnosis {
        anyhow::bail!("run unstable: {d}");
    }
    Ok(summary)
}

/// `cargo xtask bench dem|fluid`.
pub fn bench(root: &Path, what: &str) -> anyhow::Result<()> {
    crate::bench::bench(root, what)
}
