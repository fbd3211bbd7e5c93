//! Issue #12, the run file: `cargo xtask run` writes `run.mcap` that the reader (and the
//! official Python `mcap` package, see `crates/io-mcap/tests/python_reader.rs`) opens: the
//! frames of `output.frames`, the fluid slice of a coupled run, the scalars and the events, the
//! metadata with the scenario text; a killed run leaves a file readable up to its last
//! complete chunk; a second run into the same directory is refused without `--force`.

use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

use io_mcap::RunReader;
use xtask::run::{RunOptions, run_with};

/// A fresh scratch directory for one test.
fn scratch(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("rodflow-file-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).expect("scratch directory");
    d
}

/// rod-drop.ron with its end time and output section replaced, written into `dir`.
fn rod_drop(dir: &Path, end: &str, output: &str) -> PathBuf {
    let text = include_str!("../../scenarios/rod-drop.ron")
        .replacen("end: 1.0", &format!("end: {end}"), 1)
        .replacen("output: (samples: 10)", output, 1);
    assert!(text.contains(output), "output section edited");
    let p = dir.join("rod-drop.ron");
    std::fs::write(&p, text).expect("scenario written");
    p
}

fn options(out: &Path, force: bool) -> RunOptions {
    RunOptions {
        out: Some(out.to_path_buf()),
        quiet: true,
        force,
        restart: None,
    }
}

#[test]
fn a_dem_run_writes_its_frames_scalars_events_and_scenario() {
    let d = scratch("dem");
    let scenario = rod_drop(&d, "0.05", "output: (samples: 2, frames: 10)");
    let out = d.join("out");
    let s = run_with(Some(&scenario), &options(&out, false), &Default::default()).expect("runs");
    assert_eq!(s.status, "completed");
    let r = RunReader::open(out.join("run.mcap")).expect("run.mcap opens");
    assert!(!r.truncated(), "a finished run's file is complete");
    let m = r.metadata();
    assert_eq!(m.scenario_name, "rod-drop");
    assert_eq!(
        m.scenario_text,
        std::fs::read_to_string(&scenario).expect("scenario"),
        "the metadata holds the scenario text"
    );
    assert!(m.code_version.starts_with("rodflow "), "{}", m.code_version);
    assert!(
        m.timestep_table.contains("limiting"),
        "{}",
        m.timestep_table
    );
    let frames = r.frames();
    assert_eq!(
        frames.len(),
        11,
        "frames: reference 11 (start + 10), measured {}",
        frames.len()
    );
    let last = frames.last().expect("frames");
    assert_eq!(last.step, s.steps, "the last frame is the final step");
    assert_eq!(last.len(), 40, "spheres per frame: reference 40");
    assert_eq!(last.bonds.len(), 38, "bonds per frame: reference 2 × 19");
    assert!(r.fluid_slices().is_empty(), "no fluid in a DEM-only run");
    assert_eq!(r.rods().len(), frames.len(), "one scalar record per frame");
    // The last frame's rod 1 centre of mass equals the summary's.
    let com = |rod: u32| {
        let (mut m, mut c) = (0.0, glam::DVec3::ZERO);
        for k in 0..last.len() {
            if last.rod[k] == rod {
                let w = last.radius[k].powi(3);
                m += w;
                c += last.position[k] * w;
            }
        }
        c / m
    };
    for rod in [0u32, 1] {
        let want = glam::DVec3::from_array(s.rods[rod as usize].centre_of_mass);
        let got = com(rod);
        assert!(
            got.distance(want) <= 1e-12 * want.length(),
            "rod {rod} centre of mass from the last frame: reference {want}, measured {got}, tolerance 1e-12 relative"
        );
    }
    let ev = r.events();
    assert_eq!(ev.first().map(|e| e.kind.as_str()), Some("started"));
    assert_eq!(ev.last().map(|e| e.kind.as_str()), Some("completed"));
    python_decodes(&out.join("run.mcap"), &r);
    let _ = std::fs::remove_dir_all(&d);
}

/// The official Python `mcap` reader with Foxglove's protobuf schemas decodes every message of
/// a real run's file, with the message counts the Rust reader finds; skipped (with a message)
/// where the packages are missing, unless `RODFLOW_REQUIRE_PYTHON_MCAP=1`.
fn python_decodes(file: &Path, r: &RunReader) {
    let script = r#"
import json, sys
from mcap.reader import make_reader
from mcap_protobuf.decoder import DecoderFactory
from foxglove_schemas_protobuf.SceneUpdate_pb2 import SceneUpdate
counts, spheres = {}, 0
with open(sys.argv[1], "rb") as f:
    reader = make_reader(f, decoder_factories=[DecoderFactory()])
    for schema, channel, message in reader.iter_messages():
        counts[channel.topic] = counts.get(channel.topic, 0) + 1
        if channel.topic == "/scene":
            spheres = sum(len(e.spheres) for e in SceneUpdate.FromString(message.data).entities)
    for schema, channel, message, decoded in reader.iter_decoded_messages(topics=["/spheres"]):
        last = decoded
    topics = sorted(c.topic for c in reader.get_summary().channels.values())
print(json.dumps({"counts": counts, "topics": topics, "scene_spheres": spheres, "cloud_points": len(last.data) // last.point_stride}))
"#;
    let out = Command::new("python3")
        .arg("-c")
        .arg(script)
        .arg(file)
        .output();
    let ok = matches!(&out, Ok(o) if o.status.success());
    if !ok {
        let why = match &out {
            Ok(o) => String::from_utf8_lossy(&o.stderr).into_owned(),
            Err(e) => e.to_string(),
        };
        if std::env::var("RODFLOW_REQUIRE_PYTHON_MCAP").as_deref() == Ok("1") {
            panic!("the Python mcap reader failed on {}: {why}", file.display());
        }
        println!("SKIPPED: the Python mcap check ({why})");
        return;
    }
    let v: serde_json::Value =
        serde_json::from_slice(&out.expect("ran").stdout).expect("the script prints JSON");
    let topics: Vec<&str> = v["topics"]
        .as_array()
        .expect("the script lists the channels")
        .iter()
        .filter_map(|t| t.as_str())
        .collect();
    for c in r.channels() {
        assert!(
            topics.contains(&c.topic.as_str()),
            "{}: a channel of the Rust reader missing from the Python reader's summary {topics:?}",
            c.topic
        );
        // A channel without messages (the fluid slice of a DEM-only run) is in the summary
        // but never iterated.
        assert_eq!(
            v["counts"][&c.topic].as_u64().unwrap_or(0),
            c.message_count,
            "{}: messages decoded by Python vs the Rust reader: {v}",
            c.topic
        );
    }
    let n = r.frames().last().expect("frames").len() as u64;
    assert_eq!(
        v["scene_spheres"].as_u64(),
        Some(n),
        "spheres in the last SceneUpdate: {v}"
    );
    assert_eq!(
        v["cloud_points"].as_u64(),
        Some(n),
        "points in the last PointCloud: {v}"
    );
}

#[test]
fn a_second_run_into_the_same_directory_needs_force() {
    let d = scratch("force");
    let scenario = rod_drop(&d, "0.002", "output: (samples: 1, frames: 1)");
    let out = d.join("out");
    run_with(Some(&scenario), &options(&out, false), &Default::default()).expect("first run");
    let e = run_with(Some(&scenario), &options(&out, false), &Default::default())
        .expect_err("a second run without --force must be refused");
    let e = format!("{e:#}");
    assert!(
        e.contains("already holds an earlier run") && e.contains("--force"),
        "the refusal says why and what to do: {e}"
    );
    run_with(Some(&scenario), &options(&out, true), &Default::default())
        .expect("--force overwrites");
    let _ = std::fs::remove_dir_all(&d);
}

#[test]
fn a_coupled_run_records_the_fluid_slice() {
    let d = scratch("coupled");
    let text = coupling_scheduler::scenario::DEFAULT_SCENARIO
        .replacen("end: 0.012", "end: 2.0e-4", 1)
        .replacen("frames: 100,", "frames: 2,", 1);
    let scenario = d.join("short.ron");
    std::fs::write(&scenario, text).expect("scenario");
    let out = d.join("out");
    let s = run_with(Some(&scenario), &options(&out, false), &Default::default()).expect("runs");
    let r = RunReader::open(out.join("run.mcap")).expect("run.mcap opens");
    let slices = r.fluid_slices();
    assert!(
        slices.len() >= 2 && slices.len() == r.frames().len(),
        "fluid slices: reference one per frame (≥ 2), measured {} for {} frames",
        slices.len(),
        r.frames().len()
    );
    let sl = slices.last().expect("slices");
    // The default grid: 40 cells across the 20 µm height, so 80 × 40 in the x–y mid-plane.
    assert_eq!(sl.normal_axis, 2);
    assert_eq!(sl.dims, [80, 40], "slice dims");
    let solid = sl.speed.iter().filter(|v| v.is_nan()).count();
    let moving = sl.speed.iter().filter(|v| **v > 0.0).count();
    assert!(
        solid > 100 && moving > 1000,
        "the teeth are solid (NaN) and the water moves: {solid} NaN cells, {moving} moving"
    );
    let dp = r.rods().last().expect("scalars").run["pressure_drop"];
    let c = s.coupled.expect("coupled figures");
    assert_eq!(
        dp, c.pressure_drop,
        "pressure drop of the last frame: reference {} (summary), measured {dp}",
        c.pressure_drop
    );
    let _ = std::fs::remove_dir_all(&d);
}

#[test]
fn sigkill_leaves_a_readable_run_file() {
    let d = scratch("sigkill");
    // 1000 s simulated (minutes of wall time) with a frame every 0.05 s: many small chunks.
    let scenario = rod_drop(&d, "1000.0", "output: (samples: 10, frames: 20000)");
    let out = d.join("out");
    let mcap = out.join("run.mcap");
    let mut child = Command::new(env!("CARGO_BIN_EXE_xtask"))
        .args(["run", "--quiet", "--out"])
        .arg(&out)
        .arg(&scenario)
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .spawn()
        .expect("xtask starts");
    let t0 = Instant::now();
    // Wait for a few frames on disk.
    loop {
        let len = std::fs::metadata(&mcap).map(|m| m.len()).unwrap_or(0);
        if len > 64 * 1024 {
            break;
        }
        if t0.elapsed() > Duration::from_secs(120) {
            let _ = child.kill();
            panic!("run.mcap still {len} bytes after 120 s");
        }
        std::thread::sleep(Duration::from_millis(50));
    }
    child.kill().expect("SIGKILL sent");
    let _ = child.wait();
    let r = RunReader::open(&mcap).expect("a killed run's file opens");
    assert!(
        r.truncated(),
        "the killed run's file has no summary section"
    );
    let n = r.frames().len();
    assert!(n >= 2, "frames read back after SIGKILL: {n}, expected ≥ 2");
    for w in r.frames().windows(2) {
        assert!(w[1].time > w[0].time, "frames in time order");
    }
    assert_eq!(r.metadata().scenario_name, "rod-drop");
    let _ = std::fs::remove_dir_all(&d);
}
