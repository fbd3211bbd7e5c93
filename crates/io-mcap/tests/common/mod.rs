//! A synthetic run shared by the integration tests: 3 rods × 5 spheres, walls of every shape
//! kind, 20 frames, 10 fluid slices with NaN (solid) cells, per-rod scalars and events. Values
//! come from a fixed pseudo-random sequence, so they use all 52 mantissa bits.
#![allow(dead_code)]

use std::collections::BTreeMap;
use std::path::PathBuf;

use geometry::{FreeSide, Shape, Wall};
use glam::{DQuat, DVec3};
use io_mcap::{Event, FluidSlice, RodRecord, RodScalars, RunMetadata, SphereFrame, StaticScene};

/// A small deterministic generator (SplitMix64).
pub struct Rng(u64);

impl Rng {
    pub fn new(seed: u64) -> Self {
        Self(seed)
    }
    pub fn next_u64(&mut self) -> u64 {
        self.0 = self.0.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        z ^ (z >> 31)
    }
    /// Uniform in [0, 1).
    pub fn unit(&mut self) -> f64 {
        (self.next_u64() >> 11) as f64 / (1u64 << 53) as f64
    }
    pub fn range(&mut self, lo: f64, hi: f64) -> f64 {
        lo + (hi - lo) * self.unit()
    }
    pub fn vec(&mut self, lo: f64, hi: f64) -> DVec3 {
        DVec3::new(self.range(lo, hi), self.range(lo, hi), self.range(lo, hi))
    }
}

pub const RODS: usize = 3;
pub const SPHERES_PER_ROD: usize = 5;
pub const FRAMES: usize = 20;
pub const SLICES: usize = 10;
pub const END_TIME: f64 = 2e-3;

/// A fresh path under the test target's temporary directory.
pub fn temp_path(name: &str) -> PathBuf {
    let dir = PathBuf::from(env!("CARGO_TARGET_TMPDIR")).join("io-mcap-tests");
    std::fs::create_dir_all(&dir).unwrap();
    dir.join(format!("{name}-{}.mcap", std::process::id()))
}

pub fn metadata() -> RunMetadata {
    let mut extra = BTreeMap::new();
    extra.insert("threads".to_string(), "2".to_string());
    extra.insert("cells".to_string(), "40 x 20 x 20".to_string());
    extra.insert("dem_step".to_string(), "1e-9".to_string());
    RunMetadata {
        scenario_name: "synthetic".to_string(),
        scenario_file: "<built-in default>".to_string(),
        scenario_text: "Scenario(\n  name: \"synthetic\",\n  µ: 1e-3, // ünïcode\n)".to_string(),
        code_version: "io-mcap test 0.1.0 (abc1234)".to_string(),
        timestep_table: "dt_dem  1.0e-9 s  (bond)\ndt_cfd  1.0e-7 s".to_string(),
        extra,
    }
}

pub fn scene() -> StaticScene {
    StaticScene {
        domain_min: DVec3::ZERO,
        domain_max: DVec3::new(40e-6, 20e-6, 20e-6),
        walls: vec![
            Wall::new(
                "floor",
                Shape::Plane {
                    point: DVec3::new(0.0, 0.0, 1e-6),
                    normal: DVec3::new(0.1, 0.0, 1.0),
                },
            ),
            Wall::new(
                "container",
                Shape::Box {
                    min: DVec3::ZERO,
                    max: DVec3::new(40e-6, 20e-6, 20e-6),
                    free: FreeSide::Inside,
                },
            ),
            Wall::new(
                "block",
                Shape::Box {
                    min: DVec3::new(30e-6, 2e-6, 2e-6),
                    max: DVec3::new(34e-6, 6e-6, 18e-6),
                    free: FreeSide::Outside,
                },
            ),
            Wall::new(
                "post",
                Shape::Cylinder {
                    start: DVec3::new(8e-6, 10e-6, 0.0),
                    end: DVec3::new(8e-6, 12e-6, 20e-6),
                    radius: 2.5e-6,
                    free: FreeSide::Outside,
                },
            ),
            Wall::new(
                "pipe",
                Shape::Cylinder {
                    start: DVec3::new(-1e-6, 10e-6, 10e-6),
                    end: DVec3::new(41e-6, 10e-6, 10e-6),
                    radius: 9e-6,
                    free: FreeSide::Inside,
                },
            ),
            Wall::new(
                "pore",
                Shape::ExtrudedPolygon {
                    vertices: vec![
                        [18e-6, 0.0],
                        [22e-6, 0.0],
                        [22e-6, 7e-6],
                        [20.5e-6, 8e-6],
                        [19.5e-6, 8e-6],
                        [18e-6, 7e-6],
                    ],
                    z_min: 0.0,
                    z_max: 20e-6,
                    free: FreeSide::Outside,
                },
            ),
            Wall::new(
                "channel",
                Shape::ExtrudedPolygon {
                    vertices: vec![[0.0, 0.0], [40e-6, 0.0], [40e-6, 20e-6], [0.0, 20e-6]],
                    z_min: 0.0,
                    z_max: 20e-6,
                    free: FreeSide::Inside,
                },
            ),
        ],
    }
}

/// Frame `k` (time k × END_TIME / (FRAMES − 1)).
pub fn frame(k: usize, rng: &mut Rng) -> SphereFrame {
    let n = RODS * SPHERES_PER_ROD;
    let mut f = SphereFrame {
        time: k as f64 * END_TIME / (FRAMES - 1) as f64,
        step: 1000 * k as u64 + 7,
        ..Default::default()
    };
    for i in 0..n {
        let rod = i / SPHERES_PER_ROD;
        f.id.push(if i == n - 1 {
            (1u64 << 53) - 1
        } else {
            100 + i as u64
        });
        f.rod.push(rod as u32);
        f.radius.push(rng.range(0.9e-6, 1.1e-6));
        f.position.push(DVec3::new(
            5e-6 + 2e-6 * (i % SPHERES_PER_ROD) as f64 + rng.range(-1e-7, 1e-7) + k as f64 * 1e-7,
            5e-6 + 5e-6 * rod as f64 + rng.range(-1e-7, 1e-7),
            10e-6 + rng.range(-1e-7, 1e-7),
        ));
        f.velocity.push(rng.vec(-1e-3, 1e-3));
        f.omega.push(rng.vec(-1e2, 1e2));
        f.orientation.push(DQuat::from_axis_angle(
            rng.vec(0.1, 1.0).normalize(),
            rng.range(0.0, 6.0),
        ));
    }
    for rod in 0..RODS {
        for j in 0..SPHERES_PER_ROD - 1 {
            let a = (rod * SPHERES_PER_ROD + j) as u32;
            f.bonds.push([a, a + 1]);
        }
    }
    f
}

/// Slice `k`: normal axis k % 3, 7 × 5 cells, a solid corner of NaN cells.
pub fn slice(k: usize, rng: &mut Rng) -> FluidSlice {
    let dims = [7usize, 5usize];
    let n = dims[0] * dims[1];
    let mut s = FluidSlice {
        time: (2 * k) as f64 * END_TIME / (FRAMES - 1) as f64,
        step: 10 * k as u64,
        normal_axis: k % 3,
        origin: DVec3::new(0.5e-6, 0.5e-6, 0.5e-6) + DVec3::splat(rng.range(0.0, 1e-9)),
        cell_size: [rng.range(1e-6, 1.1e-6), rng.range(1e-6, 1.1e-6)],
        dims,
        ..Default::default()
    };
    for c in 0..n {
        let (i, j) = (c % dims[0], c / dims[0]);
        if i < 2 && j < 2 {
            s.velocity.push(DVec3::splat(f64::NAN));
            s.speed.push(f64::NAN);
            s.pressure.push(f64::NAN);
        } else {
            let u = rng.vec(-1e-2, 1e-2);
            s.velocity.push(u);
            s.speed.push(u.length());
            s.pressure.push(rng.range(-10.0, 10.0));
        }
    }
    s
}

pub fn rod_scalars(k: usize, rng: &mut Rng) -> RodScalars {
    let mut run = BTreeMap::new();
    run.insert("kinetic_energy".to_string(), rng.range(0.0, 1e-15));
    run.insert("pressure_drop".to_string(), rng.range(0.0, 100.0));
    RodScalars {
        time: k as f64 * END_TIME / (FRAMES - 1) as f64,
        step: 1000 * k as u64 + 7,
        rods: (0..RODS as u32)
            .map(|rod| RodRecord {
                rod,
                centre_of_mass: rng.vec(0.0, 40e-6).to_array(),
                velocity: rng.vec(-1e-3, 1e-3).to_array(),
                end_to_end_ratio: rng.range(0.9, 1.0),
                max_curvature: rng.range(0.0, 1e5),
                orientation: rng.range(-3.0, 3.0),
            })
            .collect(),
        run,
    }
}

pub fn events() -> Vec<Event> {
    vec![
        Event {
            time: 0.0,
            step: 0,
            kind: "started".to_string(),
            rod: None,
            detail: String::new(),
        },
        Event {
            time: 1.234_567_890_123_456_7e-3,
            step: 1234,
            kind: "entered-pore".to_string(),
            rod: Some(2),
            detail: "centre of mass x > 18 µm".to_string(),
        },
        Event {
            time: END_TIME,
            step: 19007,
            kind: "completed".to_string(),
            rod: None,
            detail: "\"quoted\" and \\ backslash".to_string(),
        },
    ]
}

/// The whole synthetic run, in the order the tests write it.
pub struct Run {
    pub meta: RunMetadata,
    pub scene: StaticScene,
    pub frames: Vec<SphereFrame>,
    pub slices: Vec<FluidSlice>,
    pub rods: Vec<RodScalars>,
    pub events: Vec<Event>,
}

pub fn run() -> Run {
    let mut rng = Rng::new(12);
    let frames = (0..FRAMES).map(|k| frame(k, &mut rng)).collect();
    let slices = (0..SLICES).map(|k| slice(k, &mut rng)).collect();
    let rods = (0..FRAMES).map(|k| rod_scalars(k, &mut rng)).collect();
    Run {
        meta: metadata(),
        scene: scene(),
        frames,
        slices,
        rods,
        events: events(),
    }
}

/// Writes the run as a runner would: start event, then per frame its rods, its slice every
/// other frame, the frame itself; the end event before the last frame (so a frame is last).
pub fn write(run: &Run, w: &mut io_mcap::RunWriter) -> Result<(), io_mcap::OutputError> {
    w.event(&run.events[0])?;
    for k in 0..run.frames.len() {
        if k == run.frames.len() - 1 {
            for e in &run.events[1..] {
                w.event(e)?;
            }
        }
        w.rods(&run.rods[k])?;
        if k % 2 == 0 && k / 2 < run.slices.len() {
            w.fluid(&run.slices[k / 2])?;
        }
        w.frame(&run.frames[k])?;
    }
    Ok(())
}

/// Bitwise equality of two fluid slices (NaN cells compare by their bits).
pub fn slices_bit_equal(a: &FluidSlice, b: &FluidSlice) -> bool {
    let bits = |v: &[f64]| v.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
    let vbits = |v: &[DVec3]| {
        v.iter()
            .flat_map(|x| x.to_array().map(f64::to_bits))
            .collect::<Vec<_>>()
    };
    a.time.to_bits() == b.time.to_bits()
        && a.step == b.step
        && a.normal_axis == b.normal_axis
        && a.origin.to_array().map(f64::to_bits) == b.origin.to_array().map(f64::to_bits)
        && a.cell_size.map(f64::to_bits) == b.cell_size.map(f64::to_bits)
        && a.dims == b.dims
        && bits(&a.speed) == bits(&b.speed)
        && bits(&a.pressure) == bits(&b.pressure)
        && vbits(&a.velocity) == vbits(&b.velocity)
}
