//! Cost of writing a run of realistic size (ignored by default; run with `--ignored` to see
//! the numbers): 10 rods × 20 spheres, 500 frames, a 64 × 32 slice every 5 frames.

mod common;

use io_mcap::{RunReader, RunWriter, WriterOptions};

#[test]
#[ignore = "a measurement, not a check: cargo test -p io-mcap --test throughput -- --ignored --nocapture"]
fn writer_cost_for_a_realistic_run() {
    let mut rng = common::Rng::new(7);
    let path = common::temp_path("throughput");
    let scene = common::scene();
    let meta = common::metadata();
    let options = WriterOptions {
        end_time: Some(1e-2),
        ..Default::default()
    };
    let mut base = common::frame(0, &mut rng);
    // 10 rods × 20 spheres from the 15-sphere template, ids kept distinct.
    let n = 200;
    fn pick<T: Copy>(v: &[T], n: usize) -> Vec<T> {
        (0..n).map(|i| v[i % v.len()]).collect()
    }
    base.id = (0..n as u64).collect();
    base.rod = (0..n as u32).map(|i| i / 20).collect();
    base.radius = pick(&base.radius, n);
    base.position = pick(&base.position, n);
    base.velocity = pick(&base.velocity, n);
    base.omega = pick(&base.omega, n);
    base.orientation = pick(&base.orientation, n);
    base.bonds = (0..n as u32)
        .filter(|i| i % 20 != 19)
        .map(|i| [i, i + 1])
        .collect();
    let mut slice = common::slice(0, &mut rng);
    slice.dims = [64, 32];
    let cells = 64 * 32;
    slice.velocity = (0..cells).map(|c| slice.velocity[c % 35]).collect();
    slice.speed = (0..cells).map(|c| slice.speed[c % 35]).collect();
    slice.pressure = (0..cells).map(|c| slice.pressure[c % 35]).collect();

    let t0 = std::time::Instant::now();
    let mut w = RunWriter::create(&path, &meta, &scene, options).unwrap();
    let frames = 500;
    for k in 0..frames {
        let mut f = base.clone();
        f.time = k as f64 * 2e-5;
        f.step = k as u64;
        for p in &mut f.position {
            p.x += rng.range(-1e-8, 1e-8);
        }
        w.frame(&f).unwrap();
        if k % 5 == 0 {
            slice.time = f.time;
            w.fluid(&slice).unwrap();
        }
        w.rods(&common::rod_scalars(k, &mut rng)).unwrap();
    }
    let stats = w.finish().unwrap();
    let wall = t0.elapsed().as_secs_f64();
    println!(
        "{frames} frames of {n} spheres + {} slices of {cells} cells: {} bytes ({:.1} KiB/frame); \
         caller {:.3} s ({:.1} µs/frame, of which {:.3} s waiting on a full queue), writer thread {:.3} s, wall {:.3} s",
        stats.fluid_slices,
        stats.bytes,
        stats.bytes as f64 / 1024.0 / frames as f64,
        stats.caller_seconds,
        stats.caller_seconds / frames as f64 * 1e6,
        stats.caller_blocked_seconds,
        stats.writer_seconds,
        wall
    );
    let t1 = std::time::Instant::now();
    let r = RunReader::open(&path).unwrap();
    println!(
        "read back in {:.3} s: {} frames",
        t1.elapsed().as_secs_f64(),
        r.frames().len()
    );
    assert_eq!(r.frames().len(), frames);
    std::fs::remove_file(&path).ok();
}
