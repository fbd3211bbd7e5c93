//! Run output for rodflow (DESIGN §5): the data a run records ([`model`]), written as one MCAP
//! file per run with Foxglove well-known schemas ([`RunWriter`]), read back ([`RunReader`]),
//! exported for ParaView ([`vtk`]: VTK XML `.vtp` / `.vti` with inline base64 binary arrays and
//! PVD time collections) and drawn as a PNG picture of one frame ([`render`]).
//!
//! This crate has no physics: it stores what the solvers hand it, in SI units and `f64`.
//!
//! # The file
//!
//! | topic | schema (encoding) | content |
//! |---|---|---|
//! | `/walls` | `foxglove.SceneUpdate` (protobuf) | entity `walls` once at t = 0 (lifetime 0 = forever; its own topic, so a seek keeps it): planes clipped to the domain box as triangle lists, solid boxes as cubes and container boxes as outlines, cylinders, extruded polygons as triangle lists of side faces and caps, solid sides grey translucent; the domain box outline |
//! | `/scene` | `foxglove.SceneUpdate` (protobuf) | per frame one entity `rod/<k>` per rod: a sphere per sphere (size = diameter, colour by rod) and a `LINE_LIST` of its bonds |
//! | `/spheres` | `foxglove.PointCloud` (protobuf) | per frame, one point per sphere, packed `FLOAT64` fields [`format::SPHERE_FIELDS`]: `x, y, z` in display units for the 3D panel, then the exact SI values `pos_x, pos_y, pos_z, radius, vx, vy, vz, wx, wy, wz, qx, qy, qz, qw, id, rod` |
//! | `/frames` | `rodflow.FrameInfo` (json) | per frame: sequence number, SI time, step, sphere count and the bonds (index pairs) |
//! | `/fluid/slice` | `foxglove.Grid` (protobuf) | per slice, packed `FLOAT64` fields `speed, pressure, u_x, u_y, u_z` (SI, NaN in solid cells); pose = the slice's corner and plane in display units, `column_count = dims[0]`, rows along the second in-plane axis |
//! | `/fluid/slice_info` | `rodflow.SliceInfo` (json) | per slice: sequence number, SI time, step, normal axis and the exact SI origin, cell size and dims |
//! | `/rods` | `rodflow.RodScalars` (json, with a JSON Schema) | [`RodScalars`] as serde serialises it |
//! | `/events` | `rodflow.Event` (json, with a JSON Schema) | [`Event`] as serde serialises it |
//!
//! One metadata record named `rodflow` ([`format::METADATA_NAME`]) holds every
//! [`RunMetadata`] field under its own name (the `extra` entries flattened to top-level keys,
//! which may therefore not be one of [`format::RESERVED_KEYS`]), `length_scale`, `time_scale`,
//! `format_version` and `static_scene` (the [`StaticScene`] as JSON, so it reads back exactly).
//! It is written first, before any chunk, so a truncated file still has it.
//!
//! # Design choices
//!
//! - **Encoding: protobuf**, through the `foxglove` crate's well-known schemas: it is
//!   Foxglove's native encoding, the sphere and fluid arrays are compact binary `f64`, and the
//!   official Python tools decode it (`mcap` + `mcap-protobuf-support` + `foxglove-schemas-protobuf`;
//!   see `tests/read_mcap.py`). Scalars and events are plain JSON channels with a JSON Schema.
//! - **Display scales.** Foxglove's 3D camera cannot frame a 40 µm domain in metres, so the 3D
//!   channels are in display units = metres × `length_scale`, `10^k` with `k` a multiple of 3
//!   (m, mm, µm, nm) such that the domain's largest extent × scale lies in [1, 1000) (40 µm →
//!   1e6). Message log and publish times (ns) are `round(t × 1e9 × time_scale)`, `time_scale`
//!   the smallest power of ten ≥ 1 such that the run's end time lasts ≥ 10 s of playback. The
//!   end time comes from [`WriterOptions::end_time`], else from `RunMetadata::extra["end_time"]`
//!   (seconds, parsed as `f64`); without either, `time_scale` = 1.
//! - **Exactness.** Scaling by a power of ten is not exactly invertible in `f64`, so nothing the
//!   reader returns goes through a scale: the point cloud carries the SI values next to the
//!   display `x, y, z`, the grid's values are SI (not lengths), and the times, steps, bonds and
//!   slice geometry are in the companion JSON channels, whose numbers round-trip exactly
//!   (shortest round-trip printing, `serde_json`'s `float_roundtrip` parsing). Ids are stored as
//!   `f64`, exact below 2^53: larger ids are refused. So [`RunReader`] returns bit for bit what
//!   [`RunWriter`] was given (NaN cells included). JSON has no NaN: a non-finite number in
//!   a JSON field ([`RodScalars`], [`Event`], a frame's or slice's time, a slice's origin or cell
//!   size) is written as `null` and read back as NaN; a [`StaticScene`] with one is refused.
//! - **Chunking and crash safety.** zstd chunks, ended after every sphere frame, every fluid
//!   slice and every event (per-rod scalars join the next chunk); each time the chunk is
//!   finished the buffered bytes are written to the file (the OS has them, so a killed process
//!   leaves every complete chunk on disk). A killed run loses at most what was queued since the
//!   last frame, slice or event. [`RunReader::open`] reads the file linearly (it needs no
//!   summary): each chunk is decompressed whole and its CRC checked before its records are used,
//!   so a killed run's file, a partial copy or a file still being written reads up to its last
//!   complete chunk, and a damaged chunk stops the reading there; both are reported by
//!   [`RunReader::truncated`]. The reader holds the file in memory while it decodes it.
//! - **Background writing.** [`RunWriter`]'s calls check the input (array lengths, bond
//!   indices, id range: [`OutputError::Invalid`]) and copy it into a bounded queue; a thread
//!   encodes and writes. [`WriteStats`] reports the seconds spent on both sides (and how long
//!   the caller waited on a full queue).
//!   Dropping a writer without [`RunWriter::finish`] still closes the file properly.
//!
//! # Viewing a run
//!
//! Open the file in Foxglove (or Lichtblick) and import `docs/foxglove-layout.json`: a 3D panel
//! with `/walls`, `/scene`, `/spheres` and `/fluid/slice` (coloured by `speed`) and its camera on
//! a 40 × 20 × 20 µm domain at `length_scale` 1e6 (adjust its target for other domains), a Plot
//! of `/rods.rods[0].end_to_end_ratio` and a raw-messages panel of `/events`. The walls have
//! their own topic because players re-send only the last message of each topic before a seek
//! time. Not verified here (no Foxglove in the test environment): how the 3D panel draws the
//! grid's NaN (solid) cells.
//! The Python check of the file is `tests/read_mcap.py`.
//!
//! # Example
//!
//! ```
//! use glam::{DQuat, DVec3};
//! use io_mcap::{RunReader, RunWriter, RunMetadata, SphereFrame, StaticScene, WriterOptions};
//!
//! let path = std::env::temp_dir().join(format!("io-mcap-doctest-{}.mcap", std::process::id()));
//! let scene = StaticScene {
//!     domain_min: DVec3::ZERO,
//!     domain_max: DVec3::new(40e-6, 20e-6, 20e-6),
//!     walls: Vec::new(),
//! };
//! let meta = RunMetadata { scenario_name: "doc".into(), ..Default::default() };
//! let options = WriterOptions { end_time: Some(1e-3), ..Default::default() };
//! let mut w = RunWriter::create(&path, &meta, &scene, options)?;
//! let frame = SphereFrame {
//!     time: 5e-4,
//!     step: 10,
//!     id: vec![0, 1],
//!     rod: vec![0, 0],
//!     radius: vec![1e-6; 2],
//!     position: vec![DVec3::new(10e-6, 10e-6, 10e-6), DVec3::new(12e-6, 10e-6, 10e-6)],
//!     velocity: vec![DVec3::ZERO; 2],
//!     omega: vec![DVec3::ZERO; 2],
//!     orientation: vec![DQuat::IDENTITY; 2],
//!     bonds: vec![[0, 1]],
//! };
//! w.frame(&frame)?;
//! let stats = w.finish()?;
//! assert_eq!(stats.frames, 1);
//!
//! let r = RunReader::open(&path)?;
//! assert!(!r.truncated());
//! assert_eq!(r.frames(), &[frame][..]);
//! assert_eq!(r.length_scale(), 1e6); // µm on screen
//! assert_eq!(r.time_scale(), 1e4); // 1 ms of run = 10 s of playback
//! std::fs::remove_file(&path).ok();
//! # Ok::<(), io_mcap::OutputError>(())
//! ```

pub mod error;
pub mod format;
pub mod model;
pub mod reader;
pub mod render;
mod scene;
pub mod vtk;
pub mod writer;

pub use error::OutputError;
pub use model::{Event, FluidSlice, RodRecord, RodScalars, RunMetadata, SphereFrame, StaticScene};
pub use reader::{ChannelInfo, RunReader};
pub use writer::{RunWriter, WriteStats, WriterOptions};
