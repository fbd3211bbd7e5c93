//! ParaView export: the synthetic run written and parsed back (counts, bit-exact values, NaN),
//! the clipped wall areas against their analytic values, and the error cases.

#[path = "common_vtk/mod.rs"]
mod common;

use std::path::{Path, PathBuf};

use common::*;
use io_mcap::vtk::{CYLINDER_SEGMENTS, VtkError, VtkFileKind, export_vtk, wall_mesh};
use io_mcap::{FluidSlice, SphereFrame};

fn out_dir(test: &str) -> PathBuf {
    let dir = PathBuf::from(env!("CARGO_TARGET_TMPDIR")).join(test);
    let _ = std::fs::remove_dir_all(&dir);
    dir
}

fn read(path: &Path) -> Element {
    parse_xml(&std::fs::read_to_string(path).unwrap())
}

#[test]
fn spheres_round_trip() {
    let dir = out_dir("vtk_spheres");
    let frames = synthetic_frames();
    let export = export_vtk(
        &frames,
        &synthetic_slices(),
        &synthetic_scene(),
        &dir,
        "run",
    )
    .unwrap();
    let files: Vec<_> = export.of_kind(VtkFileKind::Spheres).collect();
    assert_eq!(files.len(), frames.len());
    for (fr, file) in frames.iter().zip(files) {
        let n = fr.len();
        let nb = fr.bonds.len();
        assert_eq!((file.points, file.cells), (n, n + nb));
        assert_eq!(file.time, Some(fr.time));
        let root = read(&file.path);
        assert_eq!(root.name, "VTKFile");
        assert_eq!(root.attr("type"), "PolyData");
        assert_eq!(root.attr("header_type"), "UInt64");
        let piece = root.one("Piece");
        for (key, want) in [
            ("NumberOfPoints", n),
            ("NumberOfVerts", n),
            ("NumberOfLines", nb),
            ("NumberOfPolys", 0),
            ("NumberOfStrips", 0),
        ] {
            assert_eq!(piece.attr_usize(key), want, "{key}: reference {want}");
        }
        let pd = piece.child("PointData").unwrap();
        let flat3 = |v: &[glam::DVec3]| v.iter().flat_map(|p| p.to_array()).collect::<Vec<_>>();
        assert_bits_eq("radius", &fr.radius, &array_f64(pd.array("radius")));
        assert_bits_eq(
            "velocity",
            &flat3(&fr.velocity),
            &array_f64(pd.array("velocity")),
        );
        assert_bits_eq("omega", &flat3(&fr.omega), &array_f64(pd.array("omega")));
        let q: Vec<f64> = fr.orientation.iter().flat_map(|q| q.to_array()).collect();
        assert_bits_eq("orientation", &q, &array_f64(pd.array("orientation")));
        for (name, ncomp) in [
            ("radius", 1),
            ("velocity", 3),
            ("omega", 3),
            ("orientation", 4),
        ] {
            assert_eq!(
                pd.array(name).attr_usize("NumberOfComponents"),
                ncomp,
                "{name}"
            );
        }
        let ids: Vec<u64> = array_i64(pd.array("id"))
            .iter()
            .map(|&i| i as u64)
            .collect();
        assert_eq!(ids, fr.id);
        let rods: Vec<u32> = array_i32(pd.array("rod"))
            .iter()
            .map(|&r| r as u32)
            .collect();
        assert_eq!(rods, fr.rod);
        let pts = piece.child("Points").unwrap().array("Points");
        assert_bits_eq("Points", &flat3(&fr.position), &array_f64(pts));

        let verts = piece.child("Verts").unwrap();
        assert_eq!(
            array_i64(verts.array("connectivity")),
            (0..n as i64).collect::<Vec<_>>()
        );
        assert_eq!(
            array_i64(verts.array("offsets")),
            (1..=n as i64).collect::<Vec<_>>()
        );
        let lines = piece.child("Lines").unwrap();
        let conn: Vec<i64> = fr.bonds.iter().flat_map(|b| b.map(i64::from)).collect();
        assert_eq!(array_i64(lines.array("connectivity")), conn);
        assert_eq!(
            array_i64(lines.array("offsets")),
            (1..=nb as i64).map(|c| 2 * c).collect::<Vec<_>>()
        );
    }
    let sizes: Vec<_> = export
        .files
        .iter()
        .map(|f| {
            format!(
                "{} {} B",
                f.path.file_name().unwrap().to_string_lossy(),
                f.bytes
            )
        })
        .collect();
    println!("files: {sizes:?}\ntotal: {} B", export.total_bytes());
    for f in &export.files {
        assert_eq!(std::fs::metadata(&f.path).unwrap().len(), f.bytes);
    }
}

#[test]
fn fluid_round_trip() {
    let dir = out_dir("vtk_fluid");
    let slices = synthetic_slices();
    let export = export_vtk(&[], &slices, &synthetic_scene(), &dir, "run").unwrap();
    let files: Vec<_> = export.of_kind(VtkFileKind::Fluid).collect();
    assert_eq!(files.len(), 2);
    // (normal axis, expected WholeExtent, spacing index of the two in-plane axes)
    let expect = [("0 4 0 2 0 0", [0, 1]), ("0 0 0 2 0 3", [1, 2])];
    for ((s, file), (extent, axes)) in slices.iter().zip(files).zip(expect) {
        assert_eq!(file.points, s.dims[0] * s.dims[1]);
        let root = read(&file.path);
        assert_eq!(root.attr("type"), "ImageData");
        let img = root.one("ImageData");
        assert_eq!(img.attr("WholeExtent"), extent, "normal {}", s.normal_axis);
        assert_eq!(root.one("Piece").attr("Extent"), extent);
        let origin: Vec<f64> = img
            .attr("Origin")
            .split(' ')
            .map(|v| v.parse().unwrap())
            .collect();
        assert_bits_eq("Origin", &s.origin.to_array(), &origin);
        let spacing: Vec<f64> = img
            .attr("Spacing")
            .split(' ')
            .map(|v| v.parse().unwrap())
            .collect();
        assert_bits_eq(
            "Spacing (in plane)",
            &s.cell_size,
            &[spacing[axes[0]], spacing[axes[1]]],
        );
        let pd = root.one("PointData");
        assert_bits_eq("speed", &s.speed, &array_f64(pd.array("speed")));
        assert_bits_eq("pressure", &s.pressure, &array_f64(pd.array("pressure")));
        let u: Vec<f64> = s.velocity.iter().flat_map(|v| v.to_array()).collect();
        assert_bits_eq("velocity", &u, &array_f64(pd.array("velocity")));
        let nan = array_f64(pd.array("speed"))
            .iter()
            .filter(|v| v.is_nan())
            .count();
        let want = s.speed.iter().filter(|v| v.is_nan()).count();
        assert!(want > 0);
        assert_eq!(nan, want, "NaN cells: reference {want} measured {nan}");
    }
    // No frames: no spheres collection; the fluid collection is there.
    assert!(!dir.join("run_spheres.pvd").exists());
    assert!(dir.join("run_fluid.pvd").exists());
}

#[test]
fn collections_index_the_frames() {
    let dir = out_dir("vtk_pvd");
    let frames = synthetic_frames();
    let slices = synthetic_slices();
    let export = export_vtk(&frames, &slices, &synthetic_scene(), &dir, "run").unwrap();
    assert_eq!(export.files.len(), 3 + 2 + 1 + 2);
    for (pvd, times) in [
        (
            "run_spheres.pvd",
            frames.iter().map(|f| f.time).collect::<Vec<_>>(),
        ),
        ("run_fluid.pvd", slices.iter().map(|s| s.time).collect()),
    ] {
        let root = read(&dir.join(pvd));
        assert_eq!(root.attr("type"), "Collection");
        let sets = root.all("DataSet");
        let t: Vec<f64> = sets
            .iter()
            .map(|d| d.attr("timestep").parse().unwrap())
            .collect();
        assert_bits_eq(pvd, &times, &t);
        for d in sets {
            assert!(
                dir.join(d.attr("file")).is_file(),
                "{pvd}: {} missing",
                d.attr("file")
            );
        }
    }
}

/// The clipped wall triangles, read back from the file, sum to the analytic surface area inside
/// the box; every vertex is in the box; every triangle's normal points into free space.
#[test]
fn wall_areas_match_the_clipped_surfaces() {
    let dir = out_dir("vtk_walls");
    let scene = synthetic_scene();
    let export = export_vtk(&[], &[], &scene, &dir, "run").unwrap();
    let file = export.of_kind(VtkFileKind::Walls).next().unwrap();
    let root = read(&file.path);
    let piece = root.one("Piece");
    let np = piece.attr_usize("NumberOfPoints");
    let nt = piece.attr_usize("NumberOfPolys");
    assert_eq!((np, nt), (file.points, file.cells));
    let pts = array_f64(piece.child("Points").unwrap().array("Points"));
    let pts: Vec<glam::DVec3> = pts.chunks(3).map(glam::DVec3::from_slice).collect();
    let polys = piece.child("Polys").unwrap();
    let conn = array_i64(polys.array("connectivity"));
    assert_eq!(
        array_i64(polys.array("offsets")),
        (1..=nt as i64).map(|c| 3 * c).collect::<Vec<_>>()
    );
    let wall = array_i32(piece.child("CellData").unwrap().array("wall"));
    assert_eq!((pts.len(), conn.len(), wall.len()), (np, 3 * nt, nt));

    let (lo, hi) = (scene.domain_min, scene.domain_max);
    let tol_box = 1e-12 * (hi - lo).length();
    for p in &pts {
        assert!(
            p.cmpge(lo - tol_box).all() && p.cmple(hi + tol_box).all(),
            "vertex {p} outside the box"
        );
    }
    let mut area = vec![0.0; scene.walls.len()];
    let mut bad_orientation = vec![0usize; scene.walls.len()];
    for (t, tri) in conn.chunks(3).enumerate() {
        let [a, b, c] = [0, 1, 2].map(|k| pts[tri[k] as usize]);
        let cr = (b - a).cross(c - a);
        let w = wall[t] as usize;
        area[w] += 0.5 * cr.length();
        let centroid = (a + b + c) / 3.0;
        let step = 1e-3 * L * cr.normalize();
        let shape = &scene.walls[w].shape;
        if !(shape.signed_distance(centroid + step) > 0.0
            && shape.signed_distance(centroid - step) < 0.0)
        {
            bad_orientation[w] += 1;
        }
    }
    let mesh = wall_mesh(&scene);
    let reference = synthetic_wall_areas(CYLINDER_SEGMENTS);
    let m = CYLINDER_SEGMENTS as f64;
    // Relative area deficit of an inscribed 96-gon side: 1 − sin(π/m)/(π/m) ≈ (π/m)²/6; caps
    // 1 − sin(2π/m)/(2π/m) ≈ (2π/m)²/6.
    let chord_tol = (2.0 * std::f64::consts::PI / m).powi(2) / 6.0 * 1.01;
    for (w, (tess, smooth)) in reference.iter().enumerate() {
        let measured = area[w];
        let rel = (measured - tess).abs() / tess;
        println!(
            "wall {w} ({}): reference {tess:.15e} measured {measured:.15e} rel {rel:.1e} tol 1e-9",
            scene.walls[w].name
        );
        assert!(
            rel < 1e-9,
            "wall {w}: reference {tess:e} measured {measured:e} rel {rel:e} tol 1e-9"
        );
        let rel_mesh = (mesh.wall_area(w as u32) - tess).abs() / tess;
        assert!(
            rel_mesh < 1e-9,
            "wall_mesh area of wall {w}: rel {rel_mesh:e}"
        );
        let rel_smooth = (measured - smooth).abs() / smooth;
        println!(
            "    smooth reference {smooth:.6e}: rel {rel_smooth:.2e} tol {chord_tol:.2e} (chord error)"
        );
        assert!(
            rel_smooth <= chord_tol,
            "wall {w}: smooth rel {rel_smooth:e} > chord tol {chord_tol:e}"
        );
        assert_eq!(
            bad_orientation[w], 0,
            "wall {w}: triangles not facing free space"
        );
    }
}

#[test]
fn inconsistent_data_are_errors() {
    let dir = out_dir("vtk_errors");
    let scene = synthetic_scene();
    let mut frames = synthetic_frames();
    frames[1].radius.pop();
    match export_vtk(&frames, &[], &scene, &dir, "run") {
        Err(VtkError::Invalid { path, reason }) => {
            assert!(path.ends_with("run_spheres_000001.vtp"), "{path:?}");
            assert!(reason.contains("`radius` has 7 entries"), "{reason}");
        }
        other => panic!("expected Invalid, got {other:?}"),
    }
    let mut frames = synthetic_frames();
    frames[0].bonds.push([3, 8]);
    let err = export_vtk(&frames, &[], &scene, &dir, "run").unwrap_err();
    assert!(
        err.to_string().contains("bond 6 joins spheres 3 and 8"),
        "{err}"
    );
    let mut slices = synthetic_slices();
    slices[1].pressure.push(0.0);
    let err = export_vtk(&[], &slices, &scene, &dir, "run").unwrap_err();
    let msg = err.to_string();
    assert!(
        msg.contains("run_fluid_000001.vti") && msg.contains("`pressure` has 13 entries"),
        "{msg}"
    );
    let mut slices = synthetic_slices();
    slices[0].normal_axis = 3;
    assert!(export_vtk(&[], &slices, &scene, &dir, "run").is_err());
    assert!(export_vtk(&[], &[], &scene, &dir, "a/b").is_err());
    assert!(export_vtk(&[], &[], &scene, &dir, "").is_err());
    // Empty inputs are fine: walls only.
    let export = export_vtk(&[SphereFrame::default()], &[], &scene, &dir, "empty").unwrap();
    assert_eq!(export.files[0].points, 0);
    let _ = FluidSlice::default();
}

/// The default scenario's shape: teeth that extend far beyond the box are clipped to it.
#[test]
fn constricted_channel_teeth_are_clipped() {
    let spec = geometry::ConstrictionSpec {
        length: 1e-3,
        width: 200e-6,
        height: 20e-6,
        throat_width: 50e-6,
        throat_length: 100e-6,
        taper_length: 150e-6,
        throat_x: 500e-6,
    };
    let g = geometry::Geometry::constricted_channel(&spec).unwrap();
    let scene = io_mcap::StaticScene {
        domain_min: glam::DVec3::new(0.0, -100e-6, 0.0),
        domain_max: glam::DVec3::new(1e-3, 100e-6, 20e-6),
        walls: g.walls,
    };
    let mesh = wall_mesh(&scene);
    for p in &mesh.points {
        assert!(p.cmpge(scene.domain_min - 1e-15).all() && p.cmple(scene.domain_max + 1e-15).all());
    }
    // Each tooth in the box: side faces (two ramps and the throat face, height 20 µm) only; the
    // caps are buried in the floor / ceiling planes at z = −H and 2H, outside the box.
    let (hw, ht): (f64, f64) = (100e-6, 25e-6);
    let ramp = (spec.taper_length.powi(2) + (hw - ht).powi(2)).sqrt();
    let tooth = (2.0 * ramp + spec.throat_length) * spec.height;
    for w in [4u32, 5] {
        let a = mesh.wall_area(w);
        let rel = (a - tooth).abs() / tooth;
        println!("tooth {w}: reference {tooth:e} measured {a:e} rel {rel:.1e} tol 1e-9");
        assert!(rel < 1e-9);
    }
}
