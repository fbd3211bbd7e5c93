//! Issue #11, output and interrupted runs: output paths checked before the run starts, only
//! regular files read as scenarios (a FIFO must not block), the summary written atomically
//! with status `running` at the start, SIGINT/SIGTERM ending the run with an `interrupted`
//! summary and a non-zero exit, SIGKILL leaving a `running` one.

use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

/// The DEM-only scenario, made long (1000 s simulated: ~2.4e7 steps, minutes of wall time).
fn long_scenario(dir: &Path) -> PathBuf {
    let text = include_str!("../../scenarios/rod-drop.ron").replacen("end: 1.0", "end: 1000.0", 1);
    assert!(text.contains("end: 1000.0"), "end time edited");
    let p = dir.join("long.ron");
    std::fs::write(&p, text).expect("scenario written");
    p
}

/// A fresh scratch directory for one test.
fn scratch(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("rodflow-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).expect("scratch directory");
    d
}

fn expect_err_fast(
    what: &str,
    f: impl FnOnce() -> anyhow::Result<coupling_scheduler::runner::Summary>,
    want: &str,
) {
    let t0 = Instant::now();
    let e = match f() {
        Ok(s) => panic!(
            "{what}: expected an error, the run ended with status {}",
            s.status
        ),
        Err(e) => format!("{e:#}"),
    };
    let took = t0.elapsed().as_secs_f64();
    assert!(
        e.contains(want),
        "{what}: error should contain `{want}`: {e}"
    );
    assert!(
        took < 10.0,
        "{what}: failed after {took:.1} s, expected < 10 s (before the run)"
    );
}

#[test]
fn output_paths_are_checked_before_the_run_starts() {
    let d = scratch("out-paths");
    let scenario = long_scenario(&d);
    let file = d.join("a-file");
    std::fs::write(&file, "x").expect("file");
    expect_err_fast(
        "--out is a file",
        || xtask::run::run(Some(&scenario), Some(file.clone()), true),
        "is not a directory",
    );
    let out = d.join("out");
    std::fs::create_dir_all(out.join("summary.json")).expect("directory in the summary's place");
    expect_err_fast(
        "summary.json is a directory",
        || xtask::run::run(Some(&scenario), Some(out.clone()), true),
        "is not a regular file",
    );
    expect_err_fast(
        "--out cannot be created",
        || {
            xtask::run::run(
                Some(&scenario),
                Some(PathBuf::from("/proc/rodflow-no")),
                true,
            )
        },
        "cannot create output directory",
    );
    let _ = std::fs::remove_dir_all(&d);
}

#[test]
fn only_regular_files_are_read_as_scenarios() {
    let d = scratch("fifo");
    let fifo = d.join("scenario.fifo");
    let made = Command::new("mkfifo").arg(&fifo).status();
    let mut cases = vec![
        (d.clone(), "a directory"),
        (PathBuf::from("/dev/zero"), "a device"),
    ];
    if made.is_ok_and(|s| s.success()) {
        cases.push((fifo, "a FIFO"));
    }
    for (path, kind) in cases {
        let t0 = Instant::now();
        let e = coupling_scheduler::scenario::load(Some(&path))
            .err()
            .unwrap_or_else(|| panic!("{} must be refused", path.display()));
        let msg = e.to_string();
        assert!(
            msg.contains(kind) && msg.contains("not a regular file"),
            "{}: error should say `not a regular file ({kind})`: {msg}",
            path.display()
        );
        assert!(
            t0.elapsed() < Duration::from_secs(2),
            "{}: refused after {:?}, expected at once (no blocking open)",
            path.display(),
            t0.elapsed()
        );
    }
    let _ = std::fs::remove_dir_all(&d);
}

fn read_summary(out: &Path) -> serde_json::Value {
    let text = std::fs::read_to_string(out.join("summary.json")).expect("summary.json readable");
    serde_json::from_str(&text).unwrap_or_else(|e| panic!("summary.json is not JSON ({e}): {text}"))
}

/// Starts `xtask run` on the long DEM scenario into `out` (holding a stale `completed`
/// summary), waits until its summary says `running`, sends `signal`, and returns the exit
/// status and the final summary.
fn interrupt(name: &str, signal: &str) -> (std::process::ExitStatus, serde_json::Value, String) {
    let d = scratch(name);
    let scenario = long_scenario(&d);
    interrupt_run(&d, &scenario, signal, Duration::from_millis(500))
}

/// [`interrupt`] for any scenario file, sending `signal` `after` the `running` summary.
fn interrupt_run(
    d: &Path,
    scenario: &Path,
    signal: &str,
    after: Duration,
) -> (std::process::ExitStatus, serde_json::Value, String) {
    let out = d.join("out");
    std::fs::create_dir_all(&out).expect("out");
    std::fs::write(
        out.join("summary.json"),
        r#"{"scenario": "rod-drop", "status": "completed"}"#,
    )
    .expect("stale summary");
    let mut child = Command::new(env!("CARGO_BIN_EXE_xtask"))
        .args(["run", "--quiet", "--force", "--out"])
        .arg(&out)
        .arg(scenario)
        .stdout(Stdio::null())
        .stderr(Stdio::piped())
        .spawn()
        .expect("xtask starts");
    let t0 = Instant::now();
    loop {
        let s = std::fs::read_to_string(out.join("summary.json")).unwrap_or_default();
        if s.contains("\"running\"") {
            break;
        }
        assert!(
            t0.elapsed() < Duration::from_secs(60),
            "no `running` summary within 60 s (stale one still there: {s})"
        );
        std::thread::sleep(Duration::from_millis(20));
    }
    let v = read_summary(&out);
    assert_eq!(v["status"], "running", "the summary at the start: {v}");
    std::thread::sleep(after);
    let sent = Command::new("kill")
        .args([signal, &child.id().to_string()])
        .status()
        .expect("kill runs");
    assert!(sent.success(), "kill {signal} sent");
    let t1 = Instant::now();
    let status = loop {
        if let Some(s) = child.try_wait().expect("wait") {
            break s;
        }
        if t1.elapsed() > Duration::from_secs(120) {
            let _ = child.kill();
            panic!("xtask still running 120 s after {signal}");
        }
        std::thread::sleep(Duration::from_millis(20));
    };
    let mut err = String::new();
    if let Some(mut e) = child.stderr.take() {
        use std::io::Read;
        let _ = e.read_to_string(&mut err);
    }
    let mut v = read_summary(&out);
    // What the run file says: whether it was closed (summary section present) and its last
    // event.
    if let Ok(r) = io_mcap::RunReader::open(out.join("run.mcap")) {
        v["run_file_closed"] = serde_json::json!(!r.truncated());
        v["run_file_last_event"] = serde_json::json!(r.events().last().map(|e| e.kind.clone()));
    }
    let _ = std::fs::remove_dir_all(d);
    (status, v, err)
}

#[test]
fn sigterm_and_sigint_end_the_run_with_an_interrupted_summary() {
    for (name, signal) in [("sigterm", "-TERM"), ("sigint", "-INT")] {
        let (status, v, err) = interrupt(name, signal);
        assert!(
            !status.success(),
            "{signal}: exit status {status}, expected non-zero"
        );
        assert_eq!(
            v["status"], "interrupted",
            "{signal}: final summary status; stderr: {err}; summary: {v}"
        );
        let steps = v["steps"].as_u64().expect("steps is a number");
        assert!(
            steps > 0,
            "{signal}: steps taken before the stop: {steps}, expected > 0"
        );
        assert!(
            v["energy"]["translational"].is_f64(),
            "{signal}: a full summary (energies): {v}"
        );
        assert!(
            err.contains("interrupted"),
            "{signal}: stderr says so: {err}"
        );
        assert_eq!(
            v["run_file_closed"], true,
            "{signal}: run.mcap closed properly (summary and index): {v}"
        );
        assert_eq!(
            v["run_file_last_event"], "interrupted",
            "{signal}: the run file's last event: {v}"
        );
    }
}

#[test]
fn sigkill_leaves_a_running_summary() {
    let (status, v, _) = interrupt("sigkill", "-KILL");
    assert!(!status.success(), "exit status {status}, expected a kill");
    assert_eq!(
        v["status"], "running",
        "after SIGKILL the summary on disk must say the run is incomplete: {v}"
    );
}

#[test]
fn check_prints_the_steps_and_the_estimate() {
    let rod_drop = Path::new(env!("CARGO_MANIFEST_DIR")).join("../scenarios/rod-drop.ron");
    let out = Command::new(env!("CARGO_BIN_EXE_xtask"))
        .arg("check")
        .arg(&rod_drop)
        .output()
        .expect("xtask check runs");
    let text = String::from_utf8_lossy(&out.stdout);
    assert!(
        out.status.success(),
        "check exit status {}: {text}",
        out.status
    );
    for want in [
        "23677 steps to t = 1 s",
        "estimate: 23677 DEM steps of 40 spheres",
        "wall time",
    ] {
        assert!(
            text.contains(want),
            "check output should contain `{want}`: {text}"
        );
    }
}

#[test]
fn sigterm_ends_a_coupled_run_after_the_current_interval() {
    let d = scratch("sigterm-coupled");
    let scenario = d.join("pore.ron");
    std::fs::write(&scenario, coupling_scheduler::scenario::DEFAULT_SCENARIO).expect("written");
    let (status, v, err) = interrupt_run(&d, &scenario, "-TERM", Duration::from_millis(1500));
    assert!(!status.success(), "exit status {status}, expected non-zero");
    assert_eq!(
        v["status"], "interrupted",
        "final summary status; stderr: {err}; summary: {v}"
    );
    assert!(
        v["coupled"]["intervals"].as_u64().is_some_and(|n| n >= 1),
        "the coupled figures of the intervals done: {v}"
    );
}
