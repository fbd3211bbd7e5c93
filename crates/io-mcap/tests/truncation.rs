//! A run cut short: prefixes of a closed file (mid last chunk, mid summary, and many other
//! cuts), and a writer process killed with SIGKILL.

mod common;

use std::io::{BufRead, BufReader};
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

use io_mcap::{RunReader, RunWriter, WriterOptions};

fn write_full(name: &str) -> (common::Run, Vec<u8>) {
    let run = common::run();
    let path = common::temp_path(name);
    let options = WriterOptions {
        end_time: Some(common::END_TIME),
        ..Default::default()
    };
    let mut w = RunWriter::create(&path, &run.meta, &run.scene, options).unwrap();
    common::write(&run, &mut w).unwrap();
    w.finish().unwrap();
    let bytes = std::fs::read(&path).unwrap();
    std::fs::remove_file(&path).ok();
    (run, bytes)
}

fn open_prefix(name: &str, bytes: &[u8], len: usize) -> RunReader {
    let path = common::temp_path(name);
    std::fs::write(&path, &bytes[..len]).unwrap();
    let r = RunReader::open(&path)
        .unwrap_or_else(|e| panic!("prefix of {len} of {} bytes: {e}", bytes.len()));
    std::fs::remove_file(&path).ok();
    r
}

#[test]
fn cut_in_the_last_chunk_and_in_the_summary() {
    let (run, bytes) = write_full("cut-full");
    let summary = mcap::Summary::read(&bytes).unwrap().unwrap();
    let last = summary
        .chunk_indexes
        .iter()
        .max_by_key(|c| c.chunk_start_offset)
        .unwrap();
    let footer = mcap::read::footer(&bytes).unwrap();
    println!(
        "file {} bytes, {} chunks; last chunk at {} (+{}), summary at {}",
        bytes.len(),
        summary.chunk_indexes.len(),
        last.chunk_start_offset,
        last.chunk_length,
        footer.summary_start
    );
    let n = common::FRAMES;

    let mid_chunk = (last.chunk_start_offset + last.chunk_length / 2) as usize;
    let r = open_prefix("cut-chunk", &bytes, mid_chunk);
    println!(
        "cut mid last chunk ({mid_chunk} bytes): truncated reference true, measured {}; frames reference {} (N-1), measured {}",
        r.truncated(),
        n - 1,
        r.frames().len()
    );
    assert!(r.truncated());
    assert_eq!(r.frames(), &run.frames[..n - 1]);
    assert_eq!(r.fluid_slices().len(), common::SLICES);
    assert_eq!(r.events(), run.events.as_slice());
    assert_eq!(r.rods(), &run.rods[..n - 1]);
    assert_eq!(*r.metadata(), run.meta);
    assert_eq!(*r.scene(), run.scene);

    let footer_at = bytes.len() - 8 - 4 - 8 - 8 - 9; // magic, crc, offsets, record header
    let mid_summary = (footer.summary_start as usize + footer_at) / 2;
    let r = open_prefix("cut-summary", &bytes, mid_summary);
    println!(
        "cut mid summary ({mid_summary} bytes): truncated reference true, measured {}; frames reference {n}, measured {}",
        r.truncated(),
        r.frames().len()
    );
    assert!(r.truncated());
    assert_eq!(r.frames(), run.frames.as_slice());
    assert_eq!(r.rods(), run.rods.as_slice());

    let r = open_prefix("cut-magic", &bytes, bytes.len() - 3);
    println!(
        "cut in the end magic: truncated reference true, measured {}",
        r.truncated()
    );
    assert!(r.truncated());
    assert_eq!(r.frames().len(), n);
}

#[test]
fn every_prefix_reads_a_prefix_of_the_frames() {
    let (run, bytes) = write_full("cut-sweep");
    // The metadata record comes right after the header; before it ends, open must fail cleanly.
    let mut last_frames = 0;
    let mut opened = 0;
    let mut refused = 0;
    let step = (bytes.len() / 400).max(1);
    for len in (0..bytes.len()).step_by(step).chain([bytes.len()]) {
        let path = common::temp_path("cut-sweep-prefix");
        std::fs::write(&path, &bytes[..len]).unwrap();
        match RunReader::open(&path) {
            Ok(r) => {
                opened += 1;
                let k = r.frames().len();
                assert!(
                    k >= last_frames,
                    "prefix {len}: {k} frames after {last_frames}"
                );
                assert_eq!(r.frames(), &run.frames[..k], "prefix {len}");
                assert_eq!(r.truncated(), len < bytes.len(), "prefix {len}");
                last_frames = k;
            }
            Err(e) => {
                refused += 1;
                assert!(
                    opened == 0,
                    "prefix {len} refused after a shorter one opened: {e}"
                );
            }
        }
        std::fs::remove_file(&path).ok();
    }
    println!(
        "prefixes: {opened} opened, {refused} refused (before the metadata record ends); frames at the end: reference {}, measured {last_frames}",
        common::FRAMES
    );
    assert_eq!(last_frames, common::FRAMES);
}

/// The child half of [`killed_writer_keeps_every_flushed_frame`]: writes 10 frames, says so,
/// and waits to be killed.
#[test]
fn killed_writer_child() {
    let Ok(path) = std::env::var("IO_MCAP_KILL_CHILD_PATH") else {
        return; // only meaningful as the child process
    };
    let run = common::run();
    let mut w = RunWriter::create(
        path.as_ref(),
        &run.meta,
        &run.scene,
        WriterOptions::default(),
    )
    .unwrap();
    for f in &run.frames[..10] {
        w.frame(f).unwrap();
    }
    println!("QUEUED 10");
    std::thread::sleep(Duration::from_secs(60));
    std::mem::forget(w);
}

#[test]
fn killed_writer_keeps_every_flushed_frame() {
    let run = common::run();
    let path = common::temp_path("killed");
    std::fs::remove_file(&path).ok();
    let mut child = Command::new(std::env::current_exe().unwrap())
        .args([
            "--exact",
            "killed_writer_child",
            "--nocapture",
            "--test-threads=1",
        ])
        .env("IO_MCAP_KILL_CHILD_PATH", &path)
        .stdout(Stdio::piped())
        .spawn()
        .unwrap();
    let mut out = BufReader::new(child.stdout.take().unwrap());
    let mut line = String::new();
    let t0 = Instant::now();
    while !line.contains("QUEUED") {
        line.clear();
        assert!(
            out.read_line(&mut line).unwrap() > 0,
            "child ended without writing"
        );
        assert!(t0.elapsed() < Duration::from_secs(60));
    }
    // Give the background thread time to write what was queued, then SIGKILL.
    let mut size = 0;
    for _ in 0..50 {
        std::thread::sleep(Duration::from_millis(100));
        let now = std::fs::metadata(&path).map(|m| m.len()).unwrap_or(0);
        if now == size && now > 0 {
            break;
        }
        size = now;
    }
    child.kill().unwrap();
    child.wait().unwrap();
    let r = RunReader::open(&path).unwrap();
    println!(
        "SIGKILLed writer, {} bytes on disk: truncated reference true, measured {}; frames reference 10, measured {}",
        std::fs::metadata(&path).unwrap().len(),
        r.truncated(),
        r.frames().len()
    );
    assert!(r.truncated());
    assert_eq!(r.frames(), &run.frames[..10]);
    std::fs::remove_file(&path).ok();
}

#[test]
fn corrupted_bytes_are_errors_or_data_never_panics() {
    let (run, bytes) = write_full("corrupt");
    let path = common::temp_path("corrupt-copy");
    let mut outcomes = [0usize; 2];
    let step = (bytes.len() / 300).max(1);
    for at in (0..bytes.len()).step_by(step) {
        for flip in [0x01u8, 0x80, 0xff] {
            let mut b = bytes.clone();
            b[at] ^= flip;
            std::fs::write(&path, &b).unwrap();
            let r = std::panic::catch_unwind(|| RunReader::open(&path));
            match r {
                Ok(Ok(r)) => {
                    // Chunk CRCs guard the data: damage never reads back as wrong frames.
                    let k = r.frames().len();
                    assert_eq!(r.frames(), &run.frames[..k], "byte {at} ^ {flip:#04x}");
                    outcomes[0] += 1;
                }
                Ok(Err(_)) => outcomes[1] += 1,
                Err(_) => panic!("byte {at} ^ {flip:#04x}: RunReader::open panicked"),
            }
        }
    }
    println!(
        "corrupted copies: {} opened (frames read = a prefix of those written), {} refused with an error, reference 0 panics, measured 0",
        outcomes[0], outcomes[1]
    );
    std::fs::remove_file(&path).ok();
}
