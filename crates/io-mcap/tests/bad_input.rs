//! Bad input is an error naming what is wrong, never a panic, and the writer stays usable.

mod common;

use glam::DVec3;
use io_mcap::{OutputError, RunReader, RunWriter, WriterOptions};

fn expect_invalid(r: Result<(), OutputError>, what: &str, reason_has: &str) {
    match r {
        Err(OutputError::Invalid { what: w, reason }) => {
            println!(
                "{what}: reference Invalid(…{reason_has}…), measured Invalid {{ what: {w:?}, reason: {reason:?} }}"
            );
            assert!(reason.contains(reason_has), "{what}: reason {reason:?}");
        }
        other => panic!("{what}: expected OutputError::Invalid, got {other:?}"),
    }
}

#[test]
fn mismatched_frames_and_slices_are_invalid_and_the_file_stays_good() {
    let run = common::run();
    let path = common::temp_path("bad-input");
    let mut w = RunWriter::create(&path, &run.meta, &run.scene, WriterOptions::default()).unwrap();
    let good = &run.frames[0];

    let mut f = good.clone();
    f.radius.pop();
    expect_invalid(w.frame(&f), "short radius", "`radius` has 14 entries");
    let mut f = good.clone();
    f.orientation.push(glam::DQuat::IDENTITY);
    expect_invalid(w.frame(&f), "long orientation", "`orientation` has 16");
    let mut f = good.clone();
    f.rod.clear();
    expect_invalid(w.frame(&f), "empty rod", "`rod` has 0");
    let mut f = good.clone();
    f.bonds.push([3, 15]);
    expect_invalid(w.frame(&f), "bond out of range", "bond 12");
    let mut f = good.clone();
    f.id[4] = 1 << 53;
    expect_invalid(w.frame(&f), "id 2^53", "2^53");

    let mut s = run.slices[0].clone();
    s.pressure.pop();
    expect_invalid(w.fluid(&s), "short pressure", "`pressure` has 34");
    let mut s = run.slices[0].clone();
    s.dims = [6, 5];
    expect_invalid(w.fluid(&s), "dims not matching", "make 30 cells");
    let mut s = run.slices[0].clone();
    s.normal_axis = 3;
    expect_invalid(w.fluid(&s), "normal axis 3", "normal_axis is 3");
    let mut s = run.slices[0].clone();
    s.dims = [usize::MAX, 2];
    expect_invalid(w.fluid(&s), "huge dims", "columns");

    // Non-finite values are data, written as they are.
    let mut f = good.clone();
    f.velocity[0] = DVec3::new(f64::NAN, f64::INFINITY, f64::NEG_INFINITY);
    w.frame(&f).unwrap();
    w.frame(good).unwrap();
    // Even in the fields that go through JSON (read back as NaN, JSON having none).
    let mut f = good.clone();
    f.time = f64::NAN;
    w.frame(&f).unwrap();
    let mut s = run.slices[0].clone();
    s.time = f64::INFINITY;
    s.origin.x = f64::NAN;
    w.fluid(&s).unwrap();
    w.finish().unwrap();
    let r = RunReader::open(&path).unwrap();
    println!(
        "after the refused items: frames reference 2, measured {}; truncated reference false, measured {}",
        r.frames().len(),
        r.truncated()
    );
    assert_eq!(r.frames().len(), 3);
    assert!(!r.truncated());
    let v = r.frames()[0].velocity[0];
    assert!(v.x.is_nan() && v.y == f64::INFINITY && v.z == f64::NEG_INFINITY);
    assert_eq!(r.frames()[1], *good);
    let (t, s) = (r.frames()[2].time, &r.fluid_slices()[0]);
    println!(
        "NaN frame time: measured {t}; inf slice time, NaN origin x: measured {}, {} (JSON null → NaN)",
        s.time, s.origin.x
    );
    assert!(t.is_nan() && s.time.is_nan() && s.origin.x.is_nan());
    assert_eq!(s.pressure.len(), 35);
    std::fs::remove_file(&path).ok();
}

#[test]
fn bad_metadata_and_paths_are_errors() {
    let run = common::run();
    let path = common::temp_path("bad-meta");
    let mut meta = run.meta.clone();
    meta.extra.insert("length_scale".into(), "1".into());
    let r = RunWriter::create(&path, &meta, &run.scene, WriterOptions::default()).map(|_| ());
    expect_invalid(r, "reserved extra key", "reserved");
    let mut meta = run.meta.clone();
    meta.extra.insert("end_time".into(), "soon".into());
    let r = RunWriter::create(&path, &meta, &run.scene, WriterOptions::default()).map(|_| ());
    expect_invalid(r, "end_time not a number", "end_time");

    let mut scene = run.scene.clone();
    scene.domain_max.y = f64::NAN;
    let r = RunWriter::create(&path, &run.meta, &scene, WriterOptions::default()).map(|_| ());
    expect_invalid(r, "NaN in the static scene", "non-finite");

    let missing = std::path::Path::new("/nonexistent-dir-io-mcap/run.mcap");
    match RunWriter::create(missing, &run.meta, &run.scene, WriterOptions::default()) {
        Err(e @ OutputError::Io { .. }) => {
            println!("unwritable path: reference Io naming the path, measured {e}");
            assert!(e.to_string().contains("/nonexistent-dir-io-mcap/run.mcap"));
        }
        other => panic!("expected an Io error, got {:?}", other.map(|_| ())),
    }
    match RunReader::open(missing) {
        Err(e @ OutputError::Io { .. }) => println!("missing file: measured {e}"),
        other => panic!("expected an Io error, got {other:?}"),
    }
}

#[test]
fn files_that_are_not_run_files_are_errors() {
    let path = common::temp_path("garbage");
    for (name, bytes) in [
        ("empty", Vec::new()),
        ("text", b"hello, this is not MCAP at all".to_vec()),
        ("magic only", b"\x89MCAP0\r\n".to_vec()),
        (
            "random",
            (0..4096u32)
                .map(|i| (i.wrapping_mul(2654435761) >> 13) as u8)
                .collect(),
        ),
    ] {
        std::fs::write(&path, &bytes).unwrap();
        match RunReader::open(&path) {
            Err(e) => println!("{name}: reference an error, measured {e}"),
            Ok(_) => panic!("{name}: opened as a run file"),
        }
    }
    // A valid MCAP file without the rodflow metadata record.
    let mut w = mcap::Writer::new(std::io::Cursor::new(Vec::new())).unwrap();
    w.finish().unwrap();
    std::fs::write(&path, w.into_inner().into_inner()).unwrap();
    match RunReader::open(&path) {
        Err(e @ OutputError::Format { .. }) => {
            println!("foreign MCAP: reference Format, measured {e}")
        }
        other => panic!("foreign MCAP: expected a Format error, got {other:?}"),
    }
    std::fs::remove_file(&path).ok();
}
