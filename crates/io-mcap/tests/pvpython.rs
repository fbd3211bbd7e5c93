//! ParaView reads the export: `pvpython tests/load_vtk.py DIR` opens every file of the synthetic
//! export with ParaView's XML and PVD readers; its point / cell counts and array names must be
//! the expected ones. Skipped (passes, printing "SKIPPED: pvpython not installed") without
//! `pvpython` on PATH, unless `RODFLOW_REQUIRE_PVPYTHON=1`.

#[path = "common_vtk/mod.rs"]
mod common;

use std::path::PathBuf;
use std::process::Command;

use common::*;
use io_mcap::vtk::{VtkFileKind, export_vtk};
use serde_json::Value;

fn pvpython_on_path() -> bool {
    std::env::var_os("PATH")
        .is_some_and(|paths| std::env::split_paths(&paths).any(|d| d.join("pvpython").is_file()))
}

#[test]
fn paraview_reads_the_export() {
    if !pvpython_on_path() {
        if std::env::var("RODFLOW_REQUIRE_PVPYTHON").as_deref() == Ok("1") {
            panic!("pvpython not on PATH and RODFLOW_REQUIRE_PVPYTHON=1");
        }
        println!("SKIPPED: pvpython not installed");
        return;
    }
    let dir = PathBuf::from(env!("CARGO_TARGET_TMPDIR")).join("vtk_pvpython");
    let _ = std::fs::remove_dir_all(&dir);
    let frames = synthetic_frames();
    let slices = synthetic_slices();
    let export = export_vtk(&frames, &slices, &synthetic_scene(), &dir, "run").unwrap();

    let script = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("tests/load_vtk.py");
    let out = Command::new("pvpython")
        .arg(&script)
        .arg(&dir)
        .output()
        .expect("running pvpython");
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert!(
        out.status.success(),
        "pvpython failed ({}):\n{stdout}\n{}",
        out.status,
        String::from_utf8_lossy(&out.stderr)
    );
    let line = stdout
        .lines()
        .find_map(|l| l.strip_prefix("RODFLOW_JSON "))
        .unwrap_or_else(|| panic!("no RODFLOW_JSON line in:\n{stdout}"));
    let report: Value = serde_json::from_str(line).unwrap();
    println!("{}", serde_json::to_string_pretty(&report).unwrap());

    let names = |v: &Value, key: &str| -> Vec<String> {
        let mut n: Vec<String> = v[key].as_object().unwrap().keys().cloned().collect();
        n.sort();
        n
    };
    let count = |v: &Value, key: &str| v[key].as_u64().unwrap() as usize;
    let sphere_arrays = ["id", "omega", "orientation", "radius", "rod", "velocity"];
    let fluid_arrays = ["pressure", "speed", "velocity"];
    for f in &export.files {
        let name = f.path.file_name().unwrap().to_str().unwrap();
        let seen = &report[name];
        assert!(seen.is_object(), "ParaView did not report {name}");
        match f.kind {
            VtkFileKind::Spheres => {
                let fr = &frames[0];
                assert_eq!(count(seen, "points"), f.points, "{name} points");
                assert_eq!(count(seen, "cells"), f.cells, "{name} cells");
                assert_eq!(count(seen, "verts"), fr.len(), "{name} verts");
                assert_eq!(count(seen, "lines"), fr.bonds.len(), "{name} lines");
                assert_eq!(names(seen, "point_arrays"), sphere_arrays, "{name}");
                let comps = |a: &str| count(&seen["point_arrays"][a], "components");
                assert_eq!(
                    [comps("velocity"), comps("omega"), comps("orientation")],
                    [3, 3, 4]
                );
            }
            VtkFileKind::Fluid => {
                let k: usize = name[name.len() - 10..name.len() - 4].parse().unwrap();
                let s = &slices[k];
                assert_eq!(count(seen, "points"), f.points, "{name} points");
                assert_eq!(count(seen, "cells"), f.cells, "{name} cells");
                assert_eq!(names(seen, "point_arrays"), fluid_arrays, "{name}");
                let nan = s.speed.iter().filter(|v| v.is_nan()).count();
                assert_eq!(
                    count(&seen["point_arrays"]["speed"], "nan"),
                    nan,
                    "{name} NaN"
                );
                let mut dims = [1u64; 3];
                let axes = match s.normal_axis {
                    0 => [1, 2],
                    1 => [0, 2],
                    _ => [0, 1],
                };
                dims[axes[0]] = s.dims[0] as u64;
                dims[axes[1]] = s.dims[1] as u64;
                let seen_dims: Vec<u64> = seen["dimensions"]
                    .as_array()
                    .unwrap()
                    .iter()
                    .map(|v| v.as_u64().unwrap())
                    .collect();
                assert_eq!(seen_dims, dims, "{name} dimensions");
                let origin: Vec<f64> = seen["origin"]
                    .as_array()
                    .unwrap()
                    .iter()
                    .map(|v| v.as_f64().unwrap())
                    .collect();
                for (c, (m, r)) in origin.iter().zip(s.origin.to_array()).enumerate() {
                    let tol = 1e-12 * r.abs().max(1e-30);
                    assert!(
                        (m - r).abs() <= tol,
                        "{name} origin[{c}]: reference {r:e} measured {m:e} tol {tol:e}"
                    );
                }
            }
            VtkFileKind::Walls => {
                assert_eq!(count(seen, "points"), f.points, "{name} points");
                assert_eq!(count(seen, "polys"), f.cells, "{name} polys");
                assert_eq!(names(seen, "cell_arrays"), ["wall"], "{name}");
            }
            VtkFileKind::Collection => {
                let times: Vec<f64> = seen["timesteps"]
                    .as_array()
                    .unwrap()
                    .iter()
                    .map(|v| v.as_f64().unwrap())
                    .collect();
                let want: Vec<f64> = if name.contains("spheres") {
                    frames.iter().map(|f| f.time).collect()
                } else {
                    slices.iter().map(|s| s.time).collect()
                };
                assert_eq!(times.len(), f.points, "{name} time steps");
                for (m, r) in times.iter().zip(&want) {
                    let tol = 1e-12 * r.abs();
                    assert!(
                        (m - r).abs() <= tol,
                        "{name} timestep: reference {r:e} measured {m:e} tol {tol:e}"
                    );
                }
            }
        }
    }
}
