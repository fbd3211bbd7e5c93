//! `cargo xtask export-vtk RUN.mcap` and `cargo xtask render RUN.mcap`: a run file read back
//! ([`io_mcap::RunReader`]) and written as ParaView files ([`io_mcap::vtk`]) or drawn as one
//! picture ([`io_mcap::render`]).

use std::path::{Path, PathBuf};

use anyhow::Context;
use io_mcap::RunReader;
use io_mcap::render::{RenderOptions, render_png};
use io_mcap::vtk::export_vtk;

/// Opens a run file, saying so when it was cut short (a killed run).
fn open(run: &Path) -> anyhow::Result<RunReader> {
    let r = RunReader::open(run).with_context(|| format!("cannot read {}", run.display()))?;
    if r.truncated() {
        eprintln!(
            "note: {} ends without its summary (a killed run): read up to its last complete chunk",
            run.display()
        );
    }
    Ok(r)
}

/// The file stem of the run file (`run` for `out/pore/run.mcap`).
fn stem(run: &Path) -> String {
    run.file_stem()
        .map(|s| s.to_string_lossy().into_owned())
        .unwrap_or_else(|| "run".to_string())
}

/// `cargo xtask export-vtk`: every frame as a `.vtp` (spheres as vertices with radius,
/// velocity, rod id; bonds as lines), every fluid slice as a `.vti`, the walls as a `.vtp`,
/// and `.pvd` time indices; into `out` (default: the run file's directory).
pub fn export(run: &Path, out: Option<PathBuf>) -> anyhow::Result<()> {
    let r = open(run)?;
    let dir = out.unwrap_or_else(|| {
        run.parent()
            .map(|p| p.join("vtk"))
            .unwrap_or_else(|| PathBuf::from("vtk"))
    });
    std::fs::create_dir_all(&dir)
        .with_context(|| format!("cannot create output directory {}", dir.display()))?;
    let name = stem(run);
    let e = export_vtk(r.frames(), r.fluid_slices(), r.scene(), &dir, &name)?;
    println!(
        "{}: {} frames, {} fluid slices -> {} files, {:.2} MB in {}",
        run.display(),
        r.frames().len(),
        r.fluid_slices().len(),
        e.files.len(),
        e.total_bytes() as f64 / 1e6,
        dir.display()
    );
    for f in &e.files {
        if f.path.extension().is_some_and(|x| x == "pvd") {
            println!("  {} ({} time steps)", f.path.display(), f.points);
        } else if f.path.to_string_lossy().contains("walls") {
            println!(
                "  {} ({} points, {} triangles)",
                f.path.display(),
                f.points,
                f.cells
            );
        }
    }
    println!(
        "open in ParaView: {name}_spheres.pvd (Glyph: Sphere, scale array radius, factor 2), {name}_fluid.pvd, {name}_walls.vtp"
    );
    Ok(())
}

/// `cargo xtask render`: the frame nearest to `time` (default: the last) with the fluid slice
/// nearest to it, as a PNG of `width` pixels.
pub fn render(run: &Path, png: &Path, time: Option<f64>, width: u32) -> anyhow::Result<()> {
    let r = open(run)?;
    let frames = r.frames();
    let frame = match time {
        None => frames.last(),
        Some(t) => frames
            .iter()
            .min_by(|a, b| (a.time - t).abs().total_cmp(&(b.time - t).abs())),
    }
    .with_context(|| format!("{} holds no frames", run.display()))?;
    let slice = r.fluid_slices().iter().min_by(|a, b| {
        (a.time - frame.time)
            .abs()
            .total_cmp(&(b.time - frame.time).abs())
    });
    let mut options = RenderOptions {
        width_px: width,
        ..Default::default()
    };
    if let Some(s) = slice {
        options.normal_axis = s.normal_axis;
        options.plane_position = Some(s.origin[s.normal_axis]);
    }
    let rep = render_png(frame, slice, r.scene(), &options, png)?;
    println!(
        "{}: frame at t = {:.6e} s (step {}), {} spheres, {} bonds, {}; {} x {} px, scale bar {} µm",
        png.display(),
        frame.time,
        frame.step,
        rep.spheres_drawn,
        rep.bonds_drawn,
        match rep.speed_range {
            Some([lo, hi]) => format!("fluid speed {lo:.3e} to {hi:.3e} m/s"),
            None => "no fluid slice".to_string(),
        },
        rep.width_px,
        rep.height_px,
        rep.scale_bar_um
    );
    Ok(())
}
