//! `cargo xtask …`: run scenarios, validate, benchmark.

use std::path::PathBuf;
use std::process::ExitCode;
use std::sync::atomic::{AtomicBool, Ordering};

use clap::{Parser, Subcommand};

#[derive(Parser)]
#[command(
    name = "cargo xtask",
    about = "rodflow scenario runner and developer tasks"
)]
struct Cli {
    #[command(subcommand)]
    cmd: Cmd,
}

#[derive(Subcommand)]
enum Cmd {
    /// Run a scenario (default: the built-in scenarios/default.ron).
    Run {
        /// Scenario file (RON).
        scenario: Option<PathBuf>,
        /// Output directory for the summary (default: out/<scenario name>).
        #[arg(long)]
        out: Option<PathBuf>,
        /// No progress bar.
        #[arg(long)]
        quiet: bool,
        /// Overwrite an earlier run's results in the output directory.
        #[arg(long)]
        force: bool,
        /// Resume from a checkpoint (`out/<name>/checkpoint-<step>.ckpt`) written by a run of
        /// the same scenario file and code version.
        #[arg(long)]
        restart: Option<PathBuf>,
    },
    /// Parse and validate a scenario and print its time-step table, without running it.
    Check {
        /// Scenario file (RON).
        scenario: Option<PathBuf>,
    },
    /// Run the validation cases, print the table, write target/validation/report.json and
    /// docs/validation.md; exits non-zero if any check fails.
    Validate {
        /// Only suites whose name contains this (report.json only; docs/validation.md is
        /// written by a full run).
        #[arg(long)]
        only: Option<String>,
    },
    /// Benchmarks side by side with the peer codes when installed.
    Bench {
        /// `dem`, `fluid`, `pore` (the pore channel of `fluid` alone, with icoFoam), `coupled`,
        /// `output` or `all`.
        what: String,
    },
    /// Write a run file's frames, fluid slices and walls as ParaView files (VTP, VTI, PVD).
    ExportVtk {
        /// The run file (`out/<name>/run.mcap`).
        run: PathBuf,
        /// Output directory (default: `vtk/` next to the run file).
        #[arg(long)]
        out: Option<PathBuf>,
    },
    /// Draw one frame of a run file (spheres, walls, fluid slice) as a PNG.
    Render {
        /// The run file (`out/<name>/run.mcap`).
        run: PathBuf,
        /// The picture to write.
        #[arg(long)]
        out: PathBuf,
        /// Simulated time of the frame (s; the nearest frame is drawn; default: the last).
        #[arg(long)]
        time: Option<f64>,
        /// Width in pixels.
        #[arg(long, default_value_t = 1200)]
        width: u32,
    },
}

/// Set by SIGINT/SIGTERM (and SIGHUP): the run ends after the current step.
static STOP: AtomicBool = AtomicBool::new(false);

fn main() -> ExitCode {
    let cli = Cli::parse();
    let root = xtask::workspace_root();
    let result = match cli.cmd {
        Cmd::Run {
            scenario,
            out,
            quiet,
            force,
            restart,
        } => {
            // A second signal while the run finishes its step is ignored (the first one's
            // summary is on its way); SIGKILL leaves the `running` summary.
            if let Err(e) = ctrlc::set_handler(|| {
                if !STOP.swap(true, Ordering::SeqCst) {
                    eprintln!("\nstop requested: finishing the current step, writing the summary");
                }
            }) {
                eprintln!("warning: no SIGINT/SIGTERM handler ({e}); an interrupt loses the run");
            }
            let options = xtask::run::RunOptions {
                out,
                quiet,
                force,
                restart,
            };
            xtask::run::run_with(scenario.as_deref(), &options, &STOP).map(|_| ())
        }
        Cmd::Check { scenario } => xtask::run::check(scenario.as_deref()),
        Cmd::Validate { only } => match xtask::validate::run(&root, only.as_deref()) {
            Ok(checks) => {
                print!("{}", xtask::validate::text_table(&checks));
                let failed = checks.iter().filter(|c| !c.pass()).count();
                println!(
                    "{} checks, {} passed, {failed} failed; report: target/validation/report.json{}",
                    checks.len(),
                    checks.len() - failed,
                    if only.is_none() {
                        ", docs/validation.md"
                    } else {
                        ""
                    }
                );
                if failed > 0 {
                    return ExitCode::FAILURE;
                }
                Ok(())
            }
            Err(e) => Err(e),
        },
        Cmd::Bench { what } => xtask::run::bench(&root, &what),
        Cmd::ExportVtk { run, out } => xtask::export::export(&run, out),
        Cmd::Render {
            run,
            out,
            time,
            width,
        } => xtask::export::render(&run, &out, time, width),
    };
    match result {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("error: {e:#}");
            ExitCode::FAILURE
        }
    }
}
