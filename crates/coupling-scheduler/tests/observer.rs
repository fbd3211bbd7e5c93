//! The runner's output schedule (`output.frames`, issue #12): frames at the start, every
//! `end / frames` of simulated time and at the end, for DEM-only and coupled runs, and the run
//! takes exactly the same steps with and without an observer (bit for bit).

use coupling_scheduler::runner::{Observer, Run, View};
use coupling_scheduler::scenario::{self, DEFAULT_SCENARIO};

/// Records the time and the step of every frame, and the positions of the last one.
#[derive(Default)]
struct Frames {
    times: Vec<f64>,
    steps: Vec<u64>,
    fluid: usize,
    last: Vec<[u64; 3]>,
}

impl Observer for Frames {
    fn frame(&mut self, v: &View<'_>) -> Result<(), String> {
        self.times.push(v.time);
        self.steps.push(v.dem.step_count());
        self.fluid += usize::from(v.fluid.is_some());
        self.last = bits(v.dem);
        Ok(())
    }
}

fn bits(sys: &dem_bonds::system::DemSystem) -> Vec<[u64; 3]> {
    sys.spheres()
        .position
        .iter()
        .map(|p| p.to_array().map(f64::to_bits))
        .collect()
}

const ROD_DROP: &str = include_str!("../../../scenarios/rod-drop.ron");

#[test]
fn dem_only_frames_fall_on_the_schedule_and_change_no_step() {
    let text = ROD_DROP.replacen("end: 1.0", "end: 0.02", 1).replacen(
        "output: (samples: 10)",
        "output: (samples: 3, frames: 8)",
        1,
    );
    let load = || scenario::parse("frames.ron", &text).expect("parses");
    let mut plain = Run::new(load()).expect("builds");
    let s0 = plain.execute(|_| {});
    let mut run = Run::new(load()).expect("builds");
    let total = run.total_steps();
    let mut f = Frames::default();
    let s1 = run.execute_observed(&|| false, &mut f);
    assert_eq!(s1.status, "completed", "{:?}", s1.diagnosis);
    assert_eq!(
        f.times.len(),
        9,
        "frames: reference 9 (start + 8), measured {} at {:?}",
        f.times.len(),
        f.times
    );
    let every = total.div_ceil(8);
    for (k, &st) in f.steps.iter().enumerate() {
        let want = (k as u64 * every).min(total);
        assert_eq!(st, want, "frame {k}: step reference {want}, measured {st}");
    }
    assert_eq!(f.fluid, 0, "no fluid in a DEM-only run");
    assert_eq!(
        bits(run.system()),
        bits(plain.system()),
        "final positions with frames must equal those without, bit for bit"
    );
    assert_eq!(
        f.last,
        bits(run.system()),
        "the last frame is the final state"
    );
    assert_eq!(s0.steps, s1.steps);
}

#[test]
fn coupled_frames_follow_the_intervals_and_end_on_the_final_state() {
    let text = DEFAULT_SCENARIO
        .replacen("end: 0.012", "end: 4.0e-4", 1)
        .replacen("frames: 100,", "frames: 4,", 1);
    let mut run = Run::new(scenario::parse("short.ron", &text).expect("parses")).expect("builds");
    let mut f = Frames::default();
    let s = run
        .execute_coupled_observed(&|| false, &mut f)
        .expect("runs");
    assert_eq!(s.status, "completed", "{:?}", s.diagnosis);
    let end = 4.0e-4;
    assert!(
        f.times.len() >= 3 && f.times.len() <= 6,
        "frames: reference 3..=6 (start, each quarter reached, end), measured {} at {:?}",
        f.times.len(),
        f.times
    );
    assert_eq!(f.times[0], 0.0, "first frame at the start");
    let last = *f.times.last().expect("frames");
    assert!(
        (last - s.time).abs() <= 1e-15 && last >= end * (1.0 - 1e-12),
        "last frame time: reference {} (the end), measured {last}",
        s.time
    );
    assert_eq!(
        f.fluid,
        f.times.len(),
        "every coupled frame carries the fluid"
    );
    for w in f.times.windows(2) {
        assert!(w[1] > w[0], "frame times increase: {:?}", f.times);
    }
    assert_eq!(
        f.last,
        bits(run.system()),
        "the last frame is the final state"
    );
}

#[test]
fn output_fields_are_checked() {
    for (edit, field) in [
        ("output: (slice_axis: 3)", "output.slice_axis"),
        ("output: (slice_at: 1.0)", "output.slice_at"),
        ("output: (frames: 2000000)", "output.frames"),
        ("output: (frame: 3)", "frame"),
    ] {
        let text = ROD_DROP.replacen("output: (samples: 10)", edit, 1);
        let e = match scenario::parse("bad.ron", &text) {
            Ok(l) => match Run::new(l) {
                Ok(_) => panic!("`{edit}` accepted"),
                Err(e) => e.to_string(),
            },
            Err(e) => e.to_string(),
        };
        assert!(
            e.contains(field),
            "`{edit}`: the error should name `{field}`: {e}"
        );
    }
}
