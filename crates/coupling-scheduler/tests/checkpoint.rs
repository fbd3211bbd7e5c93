//! Checkpoint files and the restart of a coupled run: a small coupled case (a rod sinking in a
//! closed box of fluid, a free sphere falling onto it; large-interval scheme, lubrication, DEM
//! contacts) saved to a file after some intervals, read back and restored into a freshly built
//! coupler continues bitwise like the uninterrupted run; damaged, foreign and other-scenario
//! files are refused with their own errors.

mod common;

use coupling_scheduler::adapters::{DemSide, FluidIbSide};
use coupling_scheduler::checkpoint::{
    CODE_VERSION, Checkpoint, CheckpointError, FORMAT_VERSION, MAGIC, scenario_hash,
};
use coupling_scheduler::{Coupler, CouplerConfig, FluidStep, ResistanceModel, Scheme};
use fluid_ib::{BoundaryConditions, FluidProperties, FluidSolver, Grid, Numerics};
use glam::DVec3;
use std::path::PathBuf;

const H: f64 = 0.5e-6;
const A: f64 = 1e-6;
const SCENARIO: &str = "(name: \"rod-in-a-box\", time: (end: 1e-4))";

fn coupler() -> Coupler<FluidIbSide, DemSide> {
    let lo = DVec3::ZERO;
    let hi = DVec3::splat(8e-6);
    let rods = [common::rod(
        DVec3::new(2.5e-6, 4e-6, 3.5e-6),
        DVec3::X,
        3,
        A,
    )];
    let free = [common::free(
        DVec3::new(4.6e-6, 4.1e-6, 5.51e-6),
        A,
        DVec3::new(0.0, 0.0, -2e-3),
    )];
    let sys = common::dem(
        (lo, hi),
        DVec3::new(0.0, 0.0, -9.81),
        vec![common::material(1e8, 1500.0)],
        &rods,
        &free,
        true,
        0.5,
    );
    let solver = FluidSolver::builder()
        .grid(Grid::new(lo, [16, 16, 16], H).unwrap())
        .fluid(FluidProperties::new(1000.0, 1e-6))
        .boundary_conditions(BoundaryConditions::walls())
        .numerics(Numerics::default())
        .build()
        .unwrap();
    let config = CouplerConfig {
        scheme: Scheme::LargeInterval {
            resistance: ResistanceModel::WallCorrected { min_gap: 0.05 },
        },
        fluid_step: FluidStep::Adaptive { dt_max: 1e-6 },
        lubrication: Some(Default::default()),
    };
    Coupler::new(FluidIbSide::new(solver, None), DemSide::new(sys), config).unwrap()
}

/// A file `name` in a fresh directory of test `test` (tests run in parallel).
fn temp(test: &str, name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("rodflow-ckpt-{test}-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    dir.join(name)
}

fn bits(v: DVec3) -> [u64; 3] {
    v.to_array().map(f64::to_bits)
}

/// Values of the DEM spheres (by id), the fluid fields and the coupler totals that differ
/// bitwise between `a` and `b`; prints the first.
fn differing(a: &Coupler<FluidIbSide, DemSide>, b: &Coupler<FluidIbSide, DemSide>) -> usize {
    let mut bad = 0;
    let mut note = |what: String, same: bool| {
        if !same {
            if bad == 0 {
                println!("first difference: {what} (tolerance 0 bits)");
            }
            bad += 1;
        }
    };
    let (sa, sb) = (a.particles().system(), b.particles().system());
    for id in 0..sa.spheres().len() as u64 {
        let (i, j) = (sa.index_of(id).unwrap(), sb.index_of(id).unwrap());
        let (x, y) = (sa.spheres(), sb.spheres());
        for (name, p, q) in [
            ("position", x.position[i], y.position[j]),
            ("velocity", x.velocity[i], y.velocity[j]),
            ("omega", x.omega[i], y.omega[j]),
            ("force", x.force[i], y.force[j]),
        ] {
            note(
                format!("sphere {id} {name}: reference {p}, measured {q}"),
                bits(p) == bits(q),
            );
        }
    }
    let (fa, fb) = (a.fluid().solver(), b.fluid().solver());
    for c in 0..3 {
        for (k, (p, q)) in fa.velocity(c).iter().zip(fb.velocity(c)).enumerate() {
            note(
                format!("velocity[{c}][{k}]: reference {p:e}, measured {q:e}"),
                p.to_bits() == q.to_bits(),
            );
        }
    }
    for (k, (p, q)) in fa.pressure().iter().zip(fb.pressure()).enumerate() {
        note(
            format!("pressure[{k}]: reference {p:e}, measured {q:e}"),
            p.to_bits() == q.to_bits(),
        );
    }
    let (ta, tb) = (a.totals(), b.totals());
    note(
        format!("totals: reference {ta:?}, measured {tb:?}"),
        ta.step == tb.step
            && ta.time.to_bits() == tb.time.to_bits()
            && ta.substeps == tb.substeps
            && bits(ta.impulse_held) == bits(tb.impulse_held)
            && bits(ta.impulse_linearised) == bits(tb.impulse_linearised),
    );
    bad
}

#[test]
fn coupled_restart_from_a_file_is_bitwise_identical() {
    let hash = scenario_hash(SCENARIO);
    let mut a = coupler();
    for _ in 0..6 {
        a.step().unwrap();
    }
    let ck = Checkpoint::of_coupler(&a, "rod-in-a-box", hash);
    let state = ck.coupler.as_ref().unwrap();
    assert!(
        state.returned.iter().any(|j| *j != DVec3::ZERO),
        "the linearised impulse to return should be non-zero at the checkpoint"
    );
    assert!(
        state.watch.iter().all(|w| w.seen),
        "the bound watcher should be live"
    );
    let pairs = ck.dem.contacts.as_ref().unwrap().pairs.len();
    println!(
        "checkpoint after {} intervals, t = {:e} s, {} DEM steps, {pairs} pair histories, \
         contacts now {:?}",
        ck.header.intervals,
        ck.header.time,
        ck.header.dem_steps,
        a.particles().system().contact_stats()
    );
    let path = temp("coupled", "coupled.ckpt");
    ck.write(&path).unwrap();
    let size = std::fs::metadata(&path).unwrap().len();
    println!("checkpoint file {}: {size} bytes", path.display());
    let back = Checkpoint::read(&path).unwrap();
    back.check_compatible(hash, CODE_VERSION).unwrap();
    assert!(
        back.to_bytes().unwrap() == ck.to_bytes().unwrap(),
        "the checkpoint does not round-trip through the file"
    );
    let mut b = coupler();
    back.restore_coupler(&mut b).unwrap();
    assert_eq!(b.steps(), a.steps());
    assert_eq!(b.time().to_bits(), a.time().to_bits());
    for _ in 0..6 {
        let (ra, rb) = (a.step().unwrap(), b.step().unwrap());
        assert_eq!(
            (ra.substeps, ra.interval.to_bits()),
            (rb.substeps, rb.interval.to_bits()),
            "interval {}: reference {} substeps of {:e} s, measured {} of {:e} s",
            ra.step,
            ra.substeps,
            ra.interval,
            rb.substeps,
            rb.interval
        );
    }
    let bad = differing(&a, &b);
    assert_eq!(
        bad, 0,
        "{bad} values differ from the uninterrupted run (tolerance 0)"
    );

    // Negative control: without the returned impulse and the bound watcher (a coupler state
    // rebuilt from the sides only) the restart is not bitwise.
    let mut partial = back.clone();
    let st = partial.coupler.as_mut().unwrap();
    st.returned.clear();
    st.watch.clear();
    st.substeps = 0;
    let mut c = coupler();
    partial.restore_coupler(&mut c).unwrap();
    for _ in 0..6 {
        c.step().unwrap();
    }
    let bad = differing(&a, &c);
    println!("without the coupler state: {bad} values differ (want > 0)");
    assert!(
        bad > 0,
        "the coupler state made no difference: the test is not sensitive"
    );
    let _ = std::fs::remove_dir_all(path.parent().unwrap());
}

/// A DEM-only checkpoint: write / read round trip, and every kind of bad file refused with its
/// own error.
#[test]
fn checkpoint_files_round_trip_and_bad_files_are_refused() {
    let mut sys = coupler().into_parts().1.system().clone();
    sys.advance(50).unwrap();
    let hash = scenario_hash(SCENARIO);
    let mut ck = Checkpoint::of_dem(&sys, "rod-in-a-box", hash);
    // f64 round-trips bit for bit, NaN payloads included.
    let nan = f64::from_bits(0x7ff8_dead_beef_0001);
    ck.header.time = nan;
    let path = temp("files", "dem.ckpt");
    ck.write(&path).unwrap();
    let bytes = std::fs::read(&path).unwrap();
    println!("DEM-only checkpoint: {} bytes", bytes.len());
    let back = Checkpoint::read(&path).unwrap();
    assert_eq!(
        back.header.time.to_bits(),
        nan.to_bits(),
        "NaN payload changed"
    );
    assert!(back.dem == ck.dem, "DEM snapshot changed through the file");
    assert_eq!(back.header.format_version, FORMAT_VERSION);
    // No temporary file is left beside it.
    let left: Vec<_> = std::fs::read_dir(path.parent().unwrap())
        .unwrap()
        .filter_map(|e| e.ok())
        .filter(|e| e.file_name().to_string_lossy().contains(".tmp"))
        .collect();
    assert!(left.is_empty(), "temporary files left: {left:?}");
    let mut restored = coupler().into_parts().1.system().clone();
    back.restore_dem(&mut restored).unwrap();
    assert_eq!(restored.step_count(), 50);

    let write = |name: &str, data: &[u8]| {
        let p = temp("files", name);
        std::fs::write(&p, data).unwrap();
        p
    };
    // Truncated.
    for cut in [bytes.len() - 1, bytes.len() / 2, 20, 4] {
        let p = write("cut.ckpt", &bytes[..cut]);
        let e = Checkpoint::read(&p).unwrap_err();
        println!("truncated to {cut} bytes: {e}");
        assert!(matches!(e, CheckpointError::Corrupt { .. }), "{e}");
        assert!(e.to_string().contains("truncated"), "{e}");
    }
    // A flipped payload byte.
    let mut flipped = bytes.clone();
    let k = bytes.len() - 100;
    flipped[k] ^= 0x10;
    let e = Checkpoint::read(write("flip.ckpt", &flipped)).unwrap_err();
    println!("flipped byte: {e}");
    assert!(
        matches!(e, CheckpointError::Corrupt { .. }) && e.to_string().contains("checksum"),
        "{e}"
    );
    // Wrong magic.
    let e = Checkpoint::read(write(
        "other.ckpt",
        b"PK\x03\x04 a zip file, not a checkpoint",
    ))
    .unwrap_err();
    println!("wrong magic: {e}");
    assert!(e.to_string().contains("not a rodflow checkpoint"), "{e}");
    // Unknown format version.
    let mut v2 = bytes.clone();
    v2[8..12].copy_from_slice(&(FORMAT_VERSION + 1).to_le_bytes());
    let e = Checkpoint::read(write("v2.ckpt", &v2)).unwrap_err();
    println!("version: {e}");
    assert!(
        matches!(e, CheckpointError::UnknownVersion { found, .. } if found == FORMAT_VERSION + 1),
        "{e}"
    );
    assert_eq!(&bytes[..8], &MAGIC);
    // Another scenario text (one character changed).
    let other = scenario_hash(&SCENARIO.replace("1e-4", "2e-4"));
    assert_ne!(other, hash);
    let e = back.check_compatible(other, CODE_VERSION).unwrap_err();
    println!("other scenario: {e}");
    let msg = e.to_string();
    assert!(
        msg.contains(&format!("{hash:016x}")) && msg.contains(&format!("{other:016x}")),
        "the message should name both hashes: {msg}"
    );
    // Another code version.
    let e = back.check_compatible(hash, "0.0.0-other").unwrap_err();
    println!("other code: {e}");
    assert!(
        matches!(e, CheckpointError::CodeVersionMismatch { .. }),
        "{e}"
    );
    // A coupled restore from a DEM-only checkpoint is refused.
    let e = back.restore_coupler(&mut coupler()).unwrap_err();
    println!("DEM-only into a coupler: {e}");
    assert!(
        matches!(e, CheckpointError::Restore { part: "fluid", .. }),
        "{e}"
    );
    // The hash is stable (FNV-1a 64 of the bytes), not randomised per process.
    assert_eq!(scenario_hash(""), 0xcbf2_9ce4_8422_2325);
    assert_eq!(scenario_hash("a"), 0xaf63_dc4c_8601_ec8c);
    let _ = std::fs::remove_dir_all(path.parent().unwrap());
}
