//! The real client: the official Python `mcap` package (with `mcap-protobuf-support` and
//! `foxglove-schemas-protobuf`) reads a run file and a truncated copy (`tests/read_mcap.py`).
//! Without those packages the test prints SKIPPED and passes, unless
//! `RODFLOW_REQUIRE_PYTHON_MCAP=1` (as in `.ci/run`).

mod common;

use std::process::Command;

use io_mcap::{RunWriter, WriterOptions};
use serde_json::json;

#[test]
fn python_mcap_reads_the_run_file() {
    let run = common::run();
    let path = common::temp_path("python");
    let options = WriterOptions {
        end_time: Some(common::END_TIME),
        ..Default::default()
    };
    let mut w = RunWriter::create(&path, &run.meta, &run.scene, options).unwrap();
    let (ls, ts) = (w.length_scale(), w.time_scale());
    common::write(&run, &mut w).unwrap();
    let stats = w.finish().unwrap();

    // A copy cut in the middle of its last chunk (the last frame).
    let bytes = std::fs::read(&path).unwrap();
    let summary = mcap::Summary::read(&bytes).unwrap().unwrap();
    let last = summary
        .chunk_indexes
        .iter()
        .max_by_key(|c| c.chunk_start_offset)
        .unwrap();
    let trunc_path = common::temp_path("python-truncated");
    std::fs::write(
        &trunc_path,
        &bytes[..(last.chunk_start_offset + last.chunk_length / 2) as usize],
    )
    .unwrap();

    let (fk, si) = (3usize, 7usize);
    let f = &run.frames[fk];
    let (sk, col, row) = (1usize, 3usize, 2usize);
    let s = &run.slices[sk];
    let cell = row * s.dims[0] + col;
    let mut metadata = serde_json::Map::new();
    for (k, v) in [
        ("scenario_name", &run.meta.scenario_name),
        ("scenario_file", &run.meta.scenario_file),
        ("scenario_text", &run.meta.scenario_text),
        ("code_version", &run.meta.code_version),
        ("timestep_table", &run.meta.timestep_table),
    ] {
        metadata.insert(k.into(), json!(v));
    }
    for (k, v) in &run.meta.extra {
        metadata.insert(k.clone(), json!(v));
    }
    metadata.insert("length_scale".into(), json!("1000000"));
    metadata.insert("time_scale".into(), json!("10000"));
    metadata.insert(
        "format_version".into(),
        json!(io_mcap::format::FORMAT_VERSION),
    );
    let channel = |schema: &str, proto: bool, count: u64| {
        json!({
            "schema": schema,
            "schema_encoding": if proto { "protobuf" } else { "jsonschema" },
            "message_encoding": if proto { "protobuf" } else { "json" },
            "count": count,
        })
    };
    let frames = common::FRAMES as u64;
    let slices = common::SLICES as u64;
    let expected = json!({
        "channels": {
            "/scene": channel("foxglove.SceneUpdate", true, frames),
            "/walls": channel("foxglove.SceneUpdate", true, 1),
            "/spheres": channel("foxglove.PointCloud", true, frames),
            "/fluid/slice": channel("foxglove.Grid", true, slices),
            "/frames": channel("rodflow.FrameInfo", false, frames),
            "/fluid/slice_info": channel("rodflow.SliceInfo", false, slices),
            "/rods": channel("rodflow.RodScalars", false, frames),
            "/events": channel("rodflow.Event", false, 3),
        },
        "metadata": metadata,
        "wall_count": run.scene.walls.len(),
        "wall_triangle_lists": 3,
        "wall_cylinders": 2,
        "length_scale": ls,
        "rods": common::RODS,
        "spheres_per_rod": common::SPHERES_PER_ROD,
        "sphere": {
            "frame": fk, "index": si, "count": f.len(), "rod": f.rod[si],
            "x": f.position[si].x * ls,
            "pos_x": f.position[si].x, "pos_y": f.position[si].y,
            "radius": f.radius[si], "vx": f.velocity[si].x, "qw": f.orientation[si].w,
            "id": f.id[si] as f64,
            "log_time": io_mcap::format::log_time_ns(f.time, ts),
        },
        "grid": {
            "slice": sk, "column": col, "row": row, "column_count": s.dims[0],
            "cell_size_x": s.cell_size[0] * ls,
            "speed": s.speed[cell], "pressure": s.pressure[cell], "u_x": s.velocity[cell].x,
        },
        "rod_scalars": {"message": 5, "max_curvature": run.rods[5].rods[1].max_curvature, "time": run.rods[5].time},
        "event_kinds": run.events.iter().map(|e| e.kind.clone()).collect::<Vec<_>>(),
        "truncated": {"path": trunc_path, "frames": frames - 1},
    });
    let exp_path = path.with_extension("expected.json");
    std::fs::write(&exp_path, serde_json::to_string_pretty(&expected).unwrap()).unwrap();
    println!(
        "run file {} ({} bytes), truncated copy {}",
        path.display(),
        stats.bytes,
        trunc_path.display()
    );

    let required = std::env::var("RODFLOW_REQUIRE_PYTHON_MCAP").is_ok_and(|v| v == "1");
    let script = concat!(env!("CARGO_MANIFEST_DIR"), "/tests/read_mcap.py");
    let out = match Command::new("python3")
        .arg(script)
        .arg(&path)
        .arg(&exp_path)
        .output()
    {
        Ok(out) => out,
        Err(e) => {
            assert!(
                !required,
                "RODFLOW_REQUIRE_PYTHON_MCAP=1 but python3 does not start: {e}"
            );
            println!("SKIPPED: python3 does not start ({e})");
            return;
        }
    };
    let stdout = String::from_utf8_lossy(&out.stdout);
    println!("{stdout}");
    eprintln!("{}", String::from_utf8_lossy(&out.stderr));
    if out.status.code() == Some(77) {
        assert!(
            !required,
            "RODFLOW_REQUIRE_PYTHON_MCAP=1 but: {}",
            stdout.trim()
        );
        println!("SKIPPED (set RODFLOW_REQUIRE_PYTHON_MCAP=1 to make this a failure)");
        return;
    }
    assert!(
        out.status.success(),
        "read_mcap.py failed ({}): see its checks above",
        out.status
    );
    assert!(stdout.contains("all Python checks passed"));
    for p in [&path, &trunc_path, &exp_path] {
        std::fs::remove_file(p).ok();
    }
}
