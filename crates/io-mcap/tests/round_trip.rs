//! Write the synthetic run, read it back: every value bit-exact, channels and counts as laid out.

mod common;

use io_mcap::{RunReader, RunWriter, WriterOptions};

fn expected_channels() -> Vec<(&'static str, &'static str, &'static str, u64)> {
    vec![
        (
            "/scene",
            "foxglove.SceneUpdate",
            "protobuf",
            common::FRAMES as u64,
        ),
        ("/walls", "foxglove.SceneUpdate", "protobuf", 1),
        (
            "/spheres",
            "foxglove.PointCloud",
            "protobuf",
            common::FRAMES as u64,
        ),
        (
            "/fluid/slice",
            "foxglove.Grid",
            "protobuf",
            common::SLICES as u64,
        ),
        (
            "/frames",
            "rodflow.FrameInfo",
            "json",
            common::FRAMES as u64,
        ),
        (
            "/fluid/slice_info",
            "rodflow.SliceInfo",
            "json",
            common::SLICES as u64,
        ),
        ("/rods", "rodflow.RodScalars", "json", common::FRAMES as u64),
        ("/events", "rodflow.Event", "json", 3),
    ]
}

#[test]
fn synthetic_run_round_trips_bit_exactly() {
    let run = common::run();
    let path = common::temp_path("round-trip");
    let options = WriterOptions {
        end_time: Some(common::END_TIME),
        ..Default::default()
    };
    let mut w = RunWriter::create(&path, &run.meta, &run.scene, options).unwrap();
    common::write(&run, &mut w).unwrap();
    let stats = w.finish().unwrap();
    println!(
        "file {} bytes; {} frames, {} slices; caller {:.6} s (setup {:.6} s), writer thread {:.6} s; messages {:?}",
        stats.bytes,
        stats.frames,
        stats.fluid_slices,
        stats.caller_seconds,
        stats.setup_seconds,
        stats.writer_seconds,
        stats.messages
    );
    assert_eq!(stats.frames, common::FRAMES as u64);
    assert_eq!(stats.fluid_slices, common::SLICES as u64);
    assert!(stats.bytes > 0);

    let r = RunReader::open(&path).unwrap();
    println!("truncated: reference false, measured {}", r.truncated());
    assert!(!r.truncated());
    println!(
        "length scale: reference 1e6, measured {:e}, tolerance 0",
        r.length_scale()
    );
    assert_eq!(r.length_scale(), 1e6);
    println!(
        "time scale: reference 1e4, measured {:e}, tolerance 0",
        r.time_scale()
    );
    assert_eq!(r.time_scale(), 1e4);
    assert_eq!(r.format_version(), io_mcap::format::FORMAT_VERSION);

    println!("metadata equal (==): {}", *r.metadata() == run.meta);
    assert_eq!(*r.metadata(), run.meta);
    println!("scene equal (==): {}", *r.scene() == run.scene);
    assert_eq!(*r.scene(), run.scene);

    println!(
        "frames: reference {}, measured {}; all == : {}",
        run.frames.len(),
        r.frames().len(),
        r.frames() == run.frames.as_slice()
    );
    assert_eq!(r.frames(), run.frames.as_slice());

    println!(
        "fluid slices: reference {}, measured {}",
        run.slices.len(),
        r.fluid_slices().len()
    );
    assert_eq!(r.fluid_slices().len(), run.slices.len());
    for (k, (a, b)) in run.slices.iter().zip(r.fluid_slices()).enumerate() {
        assert!(
            common::slices_bit_equal(a, b),
            "slice {k}: written {a:?}, read {b:?} (bitwise)"
        );
        assert!(b.speed[0].is_nan(), "slice {k}: solid cell reads back NaN");
    }
    println!("fluid slices bitwise equal (NaN cells included): true");

    println!(
        "rods: reference {}, measured {}",
        run.rods.len(),
        r.rods().len()
    );
    assert_eq!(r.rods(), run.rods.as_slice());
    println!(
        "events: reference {:?}, measured {:?}",
        run.events,
        r.events()
    );
    assert_eq!(r.events(), run.events.as_slice());

    let got: Vec<_> = r
        .channels()
        .iter()
        .map(|c| {
            (
                c.topic.as_str(),
                c.schema_name.as_str(),
                c.message_encoding.as_str(),
                c.message_count,
            )
        })
        .collect();
    println!(
        "channels: reference {:?}\n          measured  {:?}",
        expected_channels(),
        got
    );
    assert_eq!(got, expected_channels());
    for c in r.channels() {
        let want = if c.message_encoding == "protobuf" {
            "protobuf"
        } else {
            "jsonschema"
        };
        assert_eq!(c.schema_encoding, want, "schema encoding of {}", c.topic);
        assert_eq!(
            stats.messages.get(&c.topic),
            Some(&c.message_count),
            "stats of {}",
            c.topic
        );
    }
    std::fs::remove_file(&path).ok();
}

#[test]
fn dropping_the_writer_still_closes_the_file() {
    let run = common::run();
    let path = common::temp_path("dropped");
    let write = || -> Result<(), io_mcap::OutputError> {
        let mut w = RunWriter::create(&path, &run.meta, &run.scene, WriterOptions::default())?;
        for f in &run.frames[..5] {
            w.frame(f)?;
        }
        Err(io_mcap::OutputError::Invalid {
            what: "test".into(),
            reason: "an early `?` return".into(),
        })
    };
    assert!(write().is_err());
    let r = RunReader::open(&path).unwrap();
    println!(
        "dropped writer: truncated reference false, measured {}; frames reference 5, measured {}",
        r.truncated(),
        r.frames().len()
    );
    assert!(!r.truncated());
    assert_eq!(r.frames(), &run.frames[..5]);
    println!(
        "time scale without end time: reference 1, measured {}",
        r.time_scale()
    );
    assert_eq!(r.time_scale(), 1.0);
    std::fs::remove_file(&path).ok();
}

#[test]
fn end_time_from_metadata_extra() {
    let run = common::run();
    let path = common::temp_path("end-time-extra");
    let mut meta = run.meta.clone();
    meta.extra.insert("end_time".into(), "0.5".into());
    let w = RunWriter::create(&path, &meta, &run.scene, WriterOptions::default()).unwrap();
    println!(
        "time scale for end 0.5 s: reference 100, measured {}",
        w.time_scale()
    );
    assert_eq!(w.time_scale(), 100.0);
    w.finish().unwrap();
    let r = RunReader::open(&path).unwrap();
    assert_eq!(*r.metadata(), meta);
    assert_eq!(r.time_scale(), 100.0);
    std::fs::remove_file(&path).ok();
}

#[test]
fn non_finite_json_numbers_read_back_as_nan() {
    let run = common::run();
    let path = common::temp_path("nan-json");
    let mut rods = run.rods[0].clone();
    rods.rods[1].max_curvature = f64::NAN;
    rods.run.insert("blown_up".into(), f64::INFINITY);
    let mut w = RunWriter::create(&path, &run.meta, &run.scene, WriterOptions::default()).unwrap();
    w.rods(&rods).unwrap();
    w.finish().unwrap();
    let r = RunReader::open(&path).unwrap();
    let got = &r.rods()[0];
    println!(
        "NaN curvature: measured {}; inf run scalar: measured {} (JSON null → NaN)",
        got.rods[1].max_curvature, got.run["blown_up"]
    );
    assert!(got.rods[1].max_curvature.is_nan() && got.run["blown_up"].is_nan());
    assert_eq!(got.rods[0], rods.rods[0]);
    std::fs::remove_file(&path).ok();
}

#[test]
fn writer_and_reader_can_move_between_threads() {
    fn is_send<T: Send>() {}
    is_send::<RunWriter>();
    is_send::<RunReader>();
}
