//! Issue #12, checkpoints: `cargo xtask run --restart CHECKPOINT` continues a run so that it
//! ends **bit for bit** where the uninterrupted run ended (DEM-only and coupled: the final
//! checkpoints, which hold every sphere, bond, contact history, fluid field and coupler
//! state, are equal to the bit but for the wall-clock seconds the coupler totals), and a checkpoint of another scenario text, a damaged
//! file or a file that is no checkpoint is refused with a clear error.

use std::path::{Path, PathBuf};

use xtask::run::{RunOptions, run_with};

/// A fresh scratch directory for one test.
fn scratch(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("rodflow-restart-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).expect("scratch directory");
    d
}

fn run(scenario: &Path, out: &Path, restart: Option<&Path>) -> anyhow::Result<()> {
    let options = RunOptions {
        out: Some(out.to_path_buf()),
        quiet: true,
        force: false,
        restart: restart.map(Path::to_path_buf),
    };
    run_with(Some(scenario), &options, &Default::default()).map(|_| ())
}

/// The checkpoints in `dir`, by step.
fn checkpoints(dir: &Path) -> Vec<PathBuf> {
    let mut v: Vec<PathBuf> = std::fs::read_dir(dir)
        .expect("out dir")
        .map(|e| e.expect("entry").path())
        .filter(|p| p.extension().is_some_and(|x| x == "ckpt"))
        .collect();
    v.sort();
    v
}

/// Runs `scenario` uninterrupted into `a/`, then again from its first mid-run checkpoint into
/// `b/`, and asserts the two final checkpoints are the same bytes.
fn restart_is_bitwise(d: &Path, scenario: &Path, mid_runs: usize) {
    let a = d.join("a");
    run(scenario, &a, None).expect("uninterrupted run");
    let ca = checkpoints(&a);
    assert_eq!(
        ca.len(),
        mid_runs + 1,
        "checkpoints of the uninterrupted run: reference {} ({mid_runs} mid-run + the end), measured {ca:?}",
        mid_runs + 1
    );
    let b = d.join("b");
    run(scenario, &b, Some(&ca[0])).expect("restarted run");
    let cb = checkpoints(&b);
    let (end_a, end_b) = (ca.last().expect("end"), cb.last().expect("end"));
    assert_eq!(
        end_a.file_name(),
        end_b.file_name(),
        "both runs end at the same DEM step"
    );
    // Compare the whole saved state but the wall-clock seconds in the coupler's totals (the
    // time the machine took, not the physics).
    let read = |p: &Path| {
        let mut c = coupling_scheduler::checkpoint::Checkpoint::read(p).expect("checkpoint reads");
        if let Some(k) = &mut c.coupler {
            k.totals.fluid_seconds = 0.0;
            k.totals.dem_seconds = 0.0;
            k.totals.coupler_seconds = 0.0;
        }
        c
    };
    let (x, y) = (read(end_a), read(end_b));
    let bits = |v: &[glam::DVec3]| -> Vec<[u64; 3]> {
        v.iter().map(|p| p.to_array().map(f64::to_bits)).collect()
    };
    let positions = |c: &coupling_scheduler::checkpoint::Checkpoint| {
        bits(&c.dem.spheres.iter().map(|s| s.position).collect::<Vec<_>>())
    };
    let moved = positions(&x)
        .iter()
        .zip(positions(&y))
        .filter(|(p, q)| **p != *q)
        .count();
    assert_eq!(
        moved, 0,
        "spheres whose final position differs after the restart: reference 0, measured {moved}, tolerance 0 (bitwise)"
    );
    assert!(
        x.dem == y.dem,
        "DEM state (spheres, bonds, contact histories) bitwise equal"
    );
    assert!(
        x.fluid == y.fluid,
        "fluid state (fields, BDF2 levels, warm starts) bitwise equal"
    );
    assert!(x.coupler == y.coupler, "coupler state bitwise equal");
    assert!(x.header == y.header, "headers equal");
    // The restarted run's own file starts at the checkpoint and ends at the same last frame.
    let ra = io_mcap::RunReader::open(a.join("run.mcap")).expect("a run.mcap");
    let rb = io_mcap::RunReader::open(b.join("run.mcap")).expect("b run.mcap");
    assert_eq!(
        ra.frames().last(),
        rb.frames().last(),
        "the last frames are equal (==, bit for bit)"
    );
    assert!(
        rb.frames()[0].time > 0.0,
        "the restarted file starts at the checkpoint"
    );
}

#[test]
fn a_dem_only_run_restarted_mid_run_ends_bit_for_bit_as_the_uninterrupted_one() {
    let d = scratch("dem");
    // rod-drop to 0.05 s: ~1200 steps of frictional rods on a post and a plate (contacts with
    // tangential and rolling histories); checkpoints every 500 steps.
    let text = include_str!("../../scenarios/rod-drop.ron")
        .replacen("end: 1.0", "end: 0.05", 1)
        .replacen(
            "output: (samples: 10)",
            "output: (samples: 2, frames: 5, checkpoint_every: 500)",
            1,
        );
    let scenario = d.join("rod-drop.ron");
    std::fs::write(&scenario, &text).expect("scenario");
    restart_is_bitwise(&d, &scenario, 2);

    // A checkpoint of another scenario text is refused, naming both.
    let other = d.join("other.ron");
    std::fs::write(
        &other,
        text.replacen("restitution: 0.3", "restitution: 0.31", 1),
    )
    .expect("scenario");
    let ck = &checkpoints(&d.join("a"))[0];
    let e = format!(
        "{:#}",
        run(&other, &d.join("c"), Some(ck)).expect_err("another scenario")
    );
    assert!(
        e.contains("scenario") && e.contains("hash"),
        "the refusal names the scenario mismatch: {e}"
    );
    // Not a checkpoint; a truncated one.
    let junk = d.join("junk.ckpt");
    std::fs::write(&junk, b"hello").expect("junk");
    let e = format!(
        "{:#}",
        run(&scenario, &d.join("e"), Some(&junk)).expect_err("junk")
    );
    assert!(e.contains("not a rodflow checkpoint"), "{e}");
    let bytes = std::fs::read(ck).expect("checkpoint");
    let cut = d.join("cut.ckpt");
    std::fs::write(&cut, &bytes[..bytes.len() / 2]).expect("cut");
    let e = format!(
        "{:#}",
        run(&scenario, &d.join("f"), Some(&cut)).expect_err("truncated")
    );
    assert!(e.contains("truncated") || e.contains("corrupt"), "{e}");
    let _ = std::fs::remove_dir_all(d);
}

#[test]
fn a_coupled_run_restarted_mid_run_ends_bit_for_bit_as_the_uninterrupted_one() {
    let d = scratch("coupled");
    // The default pore run to 0.3 ms (Δt_DEM ≈ 1.06e-8 s: ~28 300 DEM steps in a handful of
    // coupling intervals), a checkpoint after the interval crossing each 10 000 DEM steps.
    let text = coupling_scheduler::scenario::DEFAULT_SCENARIO
        .replacen("end: 0.012", "end: 3.0e-4", 1)
        .replacen("frames: 100,", "frames: 3,", 1)
        .replacen("checkpoint_every: 0,", "checkpoint_every: 10000,", 1);
    assert!(text.contains("checkpoint_every: 10000"), "scenario edited");
    let scenario = d.join("pore.ron");
    std::fs::write(&scenario, &text).expect("scenario");
    restart_is_bitwise(&d, &scenario, 2);
    let _ = std::fs::remove_dir_all(d);
}
