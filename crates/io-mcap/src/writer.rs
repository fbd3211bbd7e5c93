//! [`RunWriter`]: one MCAP file per run, encoded and written on a background thread.

use std::collections::BTreeMap;
use std::fs::File;
use std::io::BufWriter;
use std::path::{Path, PathBuf};
use std::sync::mpsc::{Receiver, SyncSender, TrySendError, sync_channel};
use std::thread::JoinHandle;
use std::time::{Duration, Instant};

use foxglove::Encode;
use foxglove::messages::{
    Grid, PackedElementField, PointCloud, Pose, Quaternion, SceneUpdate, Vector2, Vector3,
    packed_element_field::NumericType,
};
use mcap::records::{MessageHeader, Metadata};
use serde::Serialize;

use crate::error::OutputError;
use crate::format::{
    FLUID_FIELDS, FORMAT_VERSION, FRAME_ID, FrameInfo, JSON_SCHEMA_EVENT, JSON_SCHEMA_FRAME_INFO,
    JSON_SCHEMA_RODS, JSON_SCHEMA_SLICE_INFO, MAX_EXACT_F64_INT, METADATA_NAME, RESERVED_KEYS,
    SCHEMA_EVENT, SCHEMA_FRAME_INFO, SCHEMA_RODS, SCHEMA_SLICE_INFO, SPHERE_FIELDS, SliceInfo,
    TOPIC_EVENTS, TOPIC_FLUID, TOPIC_FLUID_INFO, TOPIC_FRAMES, TOPIC_RODS, TOPIC_SCENE,
    TOPIC_SPHERES, TOPIC_WALLS, length_scale_for, log_time_ns, time_scale_for,
};
use crate::model::{Event, FluidSlice, RodScalars, RunMetadata, SphereFrame, StaticScene};
use crate::scene::{rod_entities, slice_pose, timestamp, walls_entity};

/// How a run file is written.
#[derive(Debug, Clone, PartialEq)]
pub struct WriterOptions {
    /// Simulated end time of the run (s), which sets the playback time scale (≥ 10 s of
    /// playback). `None`: taken from `RunMetadata::extra["end_time"]` (parsed as `f64`, s), and
    /// if that is absent too the time scale is 1 (log time = simulated time).
    pub end_time: Option<f64>,
    /// zstd compression level of the chunks (default 1: for a 20 000-sphere frame, 26 ms of
    /// encoding and compression against 34 ms at zstd's own default 3, for 9 % more bytes;
    /// 0 = zstd's default).
    pub compression_level: u32,
    /// How many items (frames, slices, …) may wait for the background thread before the
    /// caller's call blocks.
    pub queue_depth: usize,
}

impl Default for WriterOptions {
    fn default() -> Self {
        Self {
            end_time: None,
            compression_level: 1,
            queue_depth: 8,
        }
    }
}

/// What a finished [`RunWriter`] wrote and what it cost.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct WriteStats {
    /// Size of the closed file (bytes).
    pub bytes: u64,
    /// Messages written per topic.
    pub messages: BTreeMap<String, u64>,
    /// Sphere frames written.
    pub frames: u64,
    /// Fluid slices written.
    pub fluid_slices: u64,
    /// Seconds the caller spent in [`RunWriter::create`] (metadata, walls, file set-up).
    pub setup_seconds: f64,
    /// Seconds the caller spent in `frame`, `fluid`, `rods` and `event` (checks, copies, and
    /// waiting when the queue was full).
    pub caller_seconds: f64,
    /// Of `caller_seconds`, the seconds spent waiting because the queue was full (the
    /// background thread was behind).
    pub caller_blocked_seconds: f64,
    /// Seconds the background thread spent encoding and writing (including the final summary).
    pub writer_seconds: f64,
}

/// One item handed to the background thread.
enum Item {
    Frame(Box<SphereFrame>),
    Fluid(Box<FluidSlice>),
    Rods(Box<RodScalars>),
    Event(Box<Event>),
}

/// What the background thread reports when it ends.
struct ThreadReport {
    messages: BTreeMap<String, u64>,
    frames: u64,
    fluid_slices: u64,
    busy: Duration,
}

/// Writes one run to an MCAP file (see the crate docs for the layout). The caller's calls only
/// check and copy; a background thread encodes and writes. Call [`RunWriter::finish`] at the end;
/// dropping the writer without it still closes the file with its summary (errors then ignored).
pub struct RunWriter {
    path: PathBuf,
    length_scale: f64,
    time_scale: f64,
    tx: Option<SyncSender<Item>>,
    thread: Option<JoinHandle<Result<ThreadReport, OutputError>>>,
    setup: Duration,
    caller: Duration,
    blocked: Duration,
}

/// Channel ids of the background writer.
struct Channels {
    scene: u16,
    walls: u16,
    spheres: u16,
    frames: u16,
    fluid: u16,
    fluid_info: u16,
    rods: u16,
    events: u16,
}

/// The background thread's state.
struct Sink {
    path: PathBuf,
    w: mcap::Writer<BufWriter<File>>,
    ch: Channels,
    length_scale: f64,
    time_scale: f64,
    sequence: u32,
    messages: BTreeMap<String, u64>,
    frames: u64,
    fluid_slices: u64,
    buf: Vec<u8>,
}

impl RunWriter {
    /// Creates the file at `path`, writes the metadata record, the schemas and channels and the
    /// static walls, and starts the background writer thread.
    pub fn create(
        path: &Path,
        meta: &RunMetadata,
        scene: &StaticScene,
        options: WriterOptions,
    ) -> Result<RunWriter, OutputError> {
        let t0 = Instant::now();
        let meta_what = format!("run metadata for {}", path.display());
        for key in meta.extra.keys() {
            if RESERVED_KEYS.contains(&key.as_str()) {
                return Err(OutputError::invalid(
                    meta_what,
                    format!("extra key `{key}` is reserved for the writer (it sets it itself)"),
                ));
            }
        }
        let end_time = match options.end_time {
            Some(t) => Some(t),
            None => match meta.extra.get("end_time") {
                Some(s) => Some(s.trim().parse::<f64>().map_err(|e| {
                    OutputError::invalid(
                        &meta_what,
                        format!("extra[\"end_time\"] = `{s}` is not a number of seconds: {e}"),
                    )
                })?),
                None => None,
            },
        };
        let extent = (scene.domain_max - scene.domain_min).abs().max_element();
        let length_scale = length_scale_for(extent);
        let time_scale = time_scale_for(end_time);

        let scene_what = || format!("static scene for {}", path.display());
        let scene_json = serde_json::to_string(scene)
            .map_err(|e| OutputError::invalid(scene_what(), e.to_string()))?;
        // JSON has no NaN: a non-finite number would come back as `null` and not read.
        if serde_json::from_str::<StaticScene>(&scene_json)
            .ok()
            .as_ref()
            != Some(scene)
        {
            return Err(OutputError::invalid(
                scene_what(),
                "a non-finite number (domain corner or wall parameter)",
            ));
        }
        let file = File::create(path).map_err(|source| OutputError::Io {
            path: path.to_path_buf(),
            action: "creating",
            source,
        })?;
        let opts = mcap::WriteOptions::new()
            .compression(Some(mcap::Compression::Zstd))
            .compression_level(options.compression_level)
            .compression_threads(0)
            .chunk_size(None)
            .profile("")
            .library(format!("rodflow io-mcap {}", env!("CARGO_PKG_VERSION")));
        let mcap_err = |e: mcap::McapError| OutputError::mcap(path, e);
        let mut w = opts
            .create(BufWriter::with_capacity(1 << 20, file))
            .map_err(mcap_err)?;

        let mut md = BTreeMap::new();
        md.insert("scenario_name".to_string(), meta.scenario_name.clone());
        md.insert("scenario_file".to_string(), meta.scenario_file.clone());
        md.insert("scenario_text".to_string(), meta.scenario_text.clone());
        md.insert("code_version".to_string(), meta.code_version.clone());
        md.insert("timestep_table".to_string(), meta.timestep_table.clone());
        for (k, v) in &meta.extra {
            md.insert(k.clone(), v.clone());
        }
        md.insert("length_scale".to_string(), length_scale.to_string());
        md.insert("time_scale".to_string(), time_scale.to_string());
        md.insert("format_version".to_string(), FORMAT_VERSION.to_string());
        md.insert("static_scene".to_string(), scene_json);
        w.write_metadata(&Metadata {
            name: METADATA_NAME.to_string(),
            metadata: md,
        })
        .map_err(mcap_err)?;

        let no_meta = BTreeMap::new();
        let proto = |w: &mut mcap::Writer<_>, topic: &str, schema: Option<foxglove::Schema>| {
            let schema = schema.ok_or_else(|| {
                OutputError::mcap(
                    path,
                    format!("the foxglove crate gives no schema for {topic}"),
                )
            })?;
            let sid = w
                .add_schema(&schema.name, &schema.encoding, &schema.data)
                .map_err(mcap_err)?;
            w.add_channel(sid, topic, "protobuf", &no_meta)
                .map_err(mcap_err)
        };
        let scene_id = proto(&mut w, TOPIC_SCENE, SceneUpdate::get_schema())?;
        let walls_id = proto(&mut w, TOPIC_WALLS, SceneUpdate::get_schema())?;
        let spheres_id = proto(&mut w, TOPIC_SPHERES, PointCloud::get_schema())?;
        let fluid_id = proto(&mut w, TOPIC_FLUID, Grid::get_schema())?;
        let json = |w: &mut mcap::Writer<_>, topic: &str, name: &str, schema: &str| {
            let sid = w.add_schema(name, "jsonschema", schema.as_bytes())?;
            w.add_channel(sid, topic, "json", &no_meta)
        };
        let frames_id = json(
            &mut w,
            TOPIC_FRAMES,
            SCHEMA_FRAME_INFO,
            JSON_SCHEMA_FRAME_INFO,
        )
        .map_err(mcap_err)?;
        let fluid_info_id = json(
            &mut w,
            TOPIC_FLUID_INFO,
            SCHEMA_SLICE_INFO,
            JSON_SCHEMA_SLICE_INFO,
        )
        .map_err(mcap_err)?;
        let rods_id = json(&mut w, TOPIC_RODS, SCHEMA_RODS, JSON_SCHEMA_RODS).map_err(mcap_err)?;
        let events_id =
            json(&mut w, TOPIC_EVENTS, SCHEMA_EVENT, JSON_SCHEMA_EVENT).map_err(mcap_err)?;

        let mut sink = Sink {
            path: path.to_path_buf(),
            w,
            ch: Channels {
                scene: scene_id,
                walls: walls_id,
                spheres: spheres_id,
                frames: frames_id,
                fluid: fluid_id,
                fluid_info: fluid_info_id,
                rods: rods_id,
                events: events_id,
            },
            length_scale,
            time_scale,
            sequence: 0,
            messages: BTreeMap::new(),
            frames: 0,
            fluid_slices: 0,
            buf: Vec::new(),
        };
        let walls = SceneUpdate {
            deletions: Vec::new(),
            entities: vec![walls_entity(scene, length_scale)],
        };
        sink.put_proto(sink.ch.walls, TOPIC_WALLS, 0, &walls)?;
        sink.flush()?;

        let (tx, rx) = sync_channel(options.queue_depth.max(1));
        let thread = std::thread::Builder::new()
            .name("rodflow-mcap-writer".to_string())
            .spawn(move || sink.run(rx))
            .map_err(|source| OutputError::Io {
                path: path.to_path_buf(),
                action: "starting the writer thread for",
                source,
            })?;
        Ok(RunWriter {
            path: path.to_path_buf(),
            length_scale,
            time_scale,
            tx: Some(tx),
            thread: Some(thread),
            setup: t0.elapsed(),
            caller: Duration::ZERO,
            blocked: Duration::ZERO,
        })
    }

    /// The file being written.
    pub fn path(&self) -> &Path {
        &self.path
    }

    /// Display length scale of the 3D channels (display units = metres × this).
    pub fn length_scale(&self) -> f64 {
        self.length_scale
    }

    /// Playback time scale (log time in ns = simulated seconds × 1e9 × this).
    pub fn time_scale(&self) -> f64 {
        self.time_scale
    }

    /// Queues one sphere frame: its spheres (`/spheres`, `/scene`) and its time, step and bonds
    /// (`/frames`). Mismatched array lengths, bond indices out of range and ids ≥ 2^53 are
    /// [`OutputError::Invalid`]; non-finite values are written as they are.
    pub fn frame(&mut self, f: &SphereFrame) -> Result<(), OutputError> {
        let t0 = Instant::now();
        let r = check_frame(f)
            .map_err(|e| self.in_file(e))
            .and_then(|()| self.send(Item::Frame(Box::new(f.clone()))));
        self.caller += t0.elapsed();
        r
    }

    /// Queues one fluid slice (`/fluid/slice`, `/fluid/slice_info`). Array lengths other than
    /// `dims[0] × dims[1]` and a normal axis other than 0, 1, 2 are [`OutputError::Invalid`];
    /// NaN (solid cells) and other non-finite values are written as they are.
    pub fn fluid(&mut self, s: &FluidSlice) -> Result<(), OutputError> {
        let t0 = Instant::now();
        let r = check_slice(s)
            .map_err(|e| self.in_file(e))
            .and_then(|()| self.send(Item::Fluid(Box::new(s.clone()))));
        self.caller += t0.elapsed();
        r
    }

    /// Queues one record of per-rod scalars (`/rods`, JSON).
    pub fn rods(&mut self, r: &RodScalars) -> Result<(), OutputError> {
        let t0 = Instant::now();
        let res = self.send(Item::Rods(Box::new(r.clone())));
        self.caller += t0.elapsed();
        res
    }

    /// Queues one event (`/events`, JSON); its chunk is closed and flushed at once.
    pub fn event(&mut self, e: &Event) -> Result<(), OutputError> {
        let t0 = Instant::now();
        let res = self.send(Item::Event(Box::new(e.clone())));
        self.caller += t0.elapsed();
        res
    }

    /// Waits for the background thread to write everything queued, closes the file with its
    /// summary and index, and returns what was written.
    pub fn finish(mut self) -> Result<WriteStats, OutputError> {
        let report = self.stop()?;
        let bytes = std::fs::metadata(&self.path)
            .map_err(|source| OutputError::Io {
                path: self.path.clone(),
                action: "reading the size of",
                source,
            })?
            .len();
        Ok(WriteStats {
            bytes,
            messages: report.messages,
            frames: report.frames,
            fluid_slices: report.fluid_slices,
            setup_seconds: self.setup.as_secs_f64(),
            caller_seconds: self.caller.as_secs_f64(),
            caller_blocked_seconds: self.blocked.as_secs_f64(),
            writer_seconds: report.busy.as_secs_f64(),
        })
    }

    /// An [`OutputError::Invalid`] with this writer's file named in its `what`.
    fn in_file(&self, e: OutputError) -> OutputError {
        match e {
            OutputError::Invalid { what, reason } => OutputError::Invalid {
                what: format!("{what} for {}", self.path.display()),
                reason,
            },
            other => other,
        }
    }

    /// Hands an item to the background thread; if the thread has stopped, its error.
    fn send(&mut self, item: Item) -> Result<(), OutputError> {
        let Some(tx) = &self.tx else {
            return Err(OutputError::WriterThread {
                path: self.path.clone(),
                reason: "the writer has already failed".to_string(),
            });
        };
        let sent = match tx.try_send(item) {
            Ok(()) => true,
            Err(TrySendError::Full(item)) => {
                let t0 = Instant::now();
                let sent = tx.send(item).is_ok();
                self.blocked += t0.elapsed();
                sent
            }
            Err(TrySendError::Disconnected(_)) => false,
        };
        if sent {
            return Ok(());
        }
        // The thread ended early: it failed; report why.
        match self.stop() {
            Err(e) => Err(e),
            Ok(_) => Err(OutputError::WriterThread {
                path: self.path.clone(),
                reason: "the writer thread ended before the run did".to_string(),
            }),
        }
    }

    /// Closes the queue and waits for the thread, which closes the file.
    fn stop(&mut self) -> Result<ThreadReport, OutputError> {
        drop(self.tx.take());
        let Some(thread) = self.thread.take() else {
            return Err(OutputError::WriterThread {
                path: self.path.clone(),
                reason: "the writer has already stopped".to_string(),
            });
        };
        match thread.join() {
            Ok(r) => r,
            Err(panic) => Err(OutputError::WriterThread {
                path: self.path.clone(),
                reason: panic
                    .downcast_ref::<String>()
                    .cloned()
                    .or_else(|| panic.downcast_ref::<&str>().map(|s| s.to_string()))
                    .unwrap_or_else(|| "it panicked".to_string()),
            }),
        }
    }
}

impl Drop for RunWriter {
    fn drop(&mut self) {
        if self.thread.is_some() {
            let _ = self.stop();
        }
    }
}

/// Lengths, bond indices and id range of a frame.
fn check_frame(f: &SphereFrame) -> Result<(), OutputError> {
    let what = || format!("sphere frame at step {} (t = {} s)", f.step, f.time);
    let n = f.id.len();
    for (name, len) in [
        ("rod", f.rod.len()),
        ("radius", f.radius.len()),
        ("position", f.position.len()),
        ("velocity", f.velocity.len()),
        ("omega", f.omega.len()),
        ("orientation", f.orientation.len()),
    ] {
        if len != n {
            return Err(OutputError::invalid(
                what(),
                format!("`{name}` has {len} entries, `id` has {n}"),
            ));
        }
    }
    if let Some((i, id)) =
        f.id.iter()
            .enumerate()
            .find(|(_, id)| **id >= MAX_EXACT_F64_INT)
    {
        return Err(OutputError::invalid(
            what(),
            format!("sphere {i} has id {id} ≥ 2^53, which an f64 field cannot hold exactly"),
        ));
    }
    if let Some((k, b)) = f
        .bonds
        .iter()
        .enumerate()
        .find(|(_, b)| b[0] as usize >= n || b[1] as usize >= n)
    {
        return Err(OutputError::invalid(
            what(),
            format!("bond {k} = {b:?} refers to a sphere beyond the {n} of the frame"),
        ));
    }
    Ok(())
}

/// Lengths, axis and grid size of a slice.
fn check_slice(s: &FluidSlice) -> Result<(), OutputError> {
    let what = || format!("fluid slice at step {} (t = {} s)", s.step, s.time);
    if s.normal_axis > 2 {
        return Err(OutputError::invalid(
            what(),
            format!("normal_axis is {}, not 0, 1 or 2", s.normal_axis),
        ));
    }
    let row_bytes = s.dims[0].checked_mul(8 * FLUID_FIELDS.len());
    if row_bytes.is_none_or(|b| b > u32::MAX as usize) {
        return Err(OutputError::invalid(
            what(),
            format!(
                "{} columns is more than a Foxglove grid row holds",
                s.dims[0]
            ),
        ));
    }
    let Some(n) = s.dims[0].checked_mul(s.dims[1]) else {
        return Err(OutputError::invalid(
            what(),
            format!("dims {:?} overflow", s.dims),
        ));
    };
    for (name, len) in [
        ("velocity", s.velocity.len()),
        ("speed", s.speed.len()),
        ("pressure", s.pressure.len()),
    ] {
        if len != n {
            return Err(OutputError::invalid(
                what(),
                format!(
                    "`{name}` has {len} entries, dims {:?} make {n} cells",
                    s.dims
                ),
            ));
        }
    }
    Ok(())
}

/// Packed `FLOAT64` fields at consecutive offsets.
fn float64_fields(names: &[&str]) -> Vec<PackedElementField> {
    names
        .iter()
        .enumerate()
        .map(|(k, name)| PackedElementField {
            name: (*name).to_string(),
            offset: (8 * k) as u32,
            r#type: NumericType::Float64 as i32,
        })
        .collect()
}

impl Sink {
    /// Writes items until the queue closes, then the summary; any error ends the thread.
    fn run(mut self, rx: Receiver<Item>) -> Result<ThreadReport, OutputError> {
        let mut busy = Duration::ZERO;
        while let Ok(item) = rx.recv() {
            let t0 = Instant::now();
            match item {
                Item::Frame(f) => self.frame(&f)?,
                Item::Fluid(s) => self.fluid(&s)?,
                Item::Rods(r) => {
                    let t = log_time_ns(r.time, self.time_scale);
                    self.put_json(self.ch.rods, TOPIC_RODS, t, &*r)?;
                }
                Item::Event(e) => {
                    let t = log_time_ns(e.time, self.time_scale);
                    self.put_json(self.ch.events, TOPIC_EVENTS, t, &*e)?;
                    self.flush()?;
                }
            }
            busy += t0.elapsed();
        }
        let t0 = Instant::now();
        let path = self.path.clone();
        self.w.finish().map_err(|e| OutputError::mcap(&path, e))?;
        let file = self
            .w
            .into_inner()
            .into_inner()
            .map_err(|e| OutputError::Io {
                path: path.clone(),
                action: "flushing",
                source: e.into_error(),
            })?;
        file.sync_data().map_err(|source| OutputError::Io {
            path: path.clone(),
            action: "syncing",
            source,
        })?;
        busy += t0.elapsed();
        Ok(ThreadReport {
            messages: self.messages,
            frames: self.frames,
            fluid_slices: self.fluid_slices,
            busy,
        })
    }

    fn frame(&mut self, f: &SphereFrame) -> Result<(), OutputError> {
        let s = self.length_scale;
        let t = log_time_ns(f.time, self.time_scale);
        let scene = SceneUpdate {
            deletions: Vec::new(),
            entities: rod_entities(f, s, t),
        };
        self.put_proto(self.ch.scene, TOPIC_SCENE, t, &scene)?;

        let stride = 8 * SPHERE_FIELDS.len();
        let mut data = Vec::with_capacity(stride * f.len());
        for i in 0..f.len() {
            let (p, v, w, q) = (f.position[i], f.velocity[i], f.omega[i], f.orientation[i]);
            let values = [
                p.x * s,
                p.y * s,
                p.z * s,
                p.x,
                p.y,
                p.z,
                f.radius[i],
                v.x,
                v.y,
                v.z,
                w.x,
                w.y,
                w.z,
                q.x,
                q.y,
                q.z,
                q.w,
                f.id[i] as f64,
                f64::from(f.rod[i]),
            ];
            for x in values {
                data.extend_from_slice(&x.to_le_bytes());
            }
        }
        let cloud = PointCloud {
            timestamp: Some(timestamp(t)),
            frame_id: FRAME_ID.to_string(),
            pose: Some(identity_pose()),
            point_stride: stride as u32,
            fields: float64_fields(&SPHERE_FIELDS),
            data: data.into(),
        };
        self.put_proto(self.ch.spheres, TOPIC_SPHERES, t, &cloud)?;

        let info = FrameInfo {
            index: self.frames,
            time: f.time,
            step: f.step,
            sphere_count: f.len() as u64,
            bonds: f.bonds.clone(),
        };
        self.put_json(self.ch.frames, TOPIC_FRAMES, t, &info)?;
        self.frames += 1;
        self.flush()
    }

    fn fluid(&mut self, sl: &FluidSlice) -> Result<(), OutputError> {
        let s = self.length_scale;
        let t = log_time_ns(sl.time, self.time_scale);
        let stride = 8 * FLUID_FIELDS.len();
        let n = sl.dims[0] * sl.dims[1];
        let mut data = Vec::with_capacity(stride * n);
        for c in 0..n {
            let u = sl.velocity[c];
            for x in [sl.speed[c], sl.pressure[c], u.x, u.y, u.z] {
                data.extend_from_slice(&x.to_le_bytes());
            }
        }
        let grid = Grid {
            timestamp: Some(timestamp(t)),
            frame_id: FRAME_ID.to_string(),
            pose: Some(slice_pose(sl.normal_axis, sl.origin, sl.cell_size, s)),
            column_count: sl.dims[0] as u32,
            cell_size: Some(Vector2 {
                x: sl.cell_size[0] * s,
                y: sl.cell_size[1] * s,
            }),
            row_stride: (stride * sl.dims[0]) as u32,
            cell_stride: stride as u32,
            fields: float64_fields(&FLUID_FIELDS),
            data: data.into(),
        };
        self.put_proto(self.ch.fluid, TOPIC_FLUID, t, &grid)?;
        let info = SliceInfo {
            index: self.fluid_slices,
            time: sl.time,
            step: sl.step,
            normal_axis: sl.normal_axis,
            origin: sl.origin.to_array(),
            cell_size: sl.cell_size,
            dims: sl.dims,
        };
        self.put_json(self.ch.fluid_info, TOPIC_FLUID_INFO, t, &info)?;
        self.fluid_slices += 1;
        self.flush()
    }

    /// Encodes a Foxglove message and writes it.
    fn put_proto<M: Encode>(
        &mut self,
        channel: u16,
        topic: &str,
        log_time: u64,
        msg: &M,
    ) -> Result<(), OutputError> {
        let mut buf = std::mem::take(&mut self.buf);
        buf.clear();
        if let Some(n) = msg.encoded_len() {
            buf.reserve(n);
        }
        msg.encode(&mut buf).map_err(|e| OutputError::Mcap {
            path: self.path.clone(),
            reason: format!("protobuf encoding of a {topic} message: {e}"),
        })?;
        let r = self.put(channel, topic, log_time, &buf);
        self.buf = buf;
        r
    }

    /// Serialises a record as JSON and writes it.
    fn put_json<T: Serialize>(
        &mut self,
        channel: u16,
        topic: &str,
        log_time: u64,
        msg: &T,
    ) -> Result<(), OutputError> {
        let data = serde_json::to_vec(msg).map_err(|e| OutputError::Mcap {
            path: self.path.clone(),
            reason: format!("JSON encoding of a {topic} message: {e}"),
        })?;
        self.put(channel, topic, log_time, &data)
    }

    fn put(
        &mut self,
        channel: u16,
        topic: &str,
        log_time: u64,
        data: &[u8],
    ) -> Result<(), OutputError> {
        let header = MessageHeader {
            channel_id: channel,
            sequence: self.sequence,
            log_time,
            publish_time: log_time,
        };
        self.sequence = self.sequence.wrapping_add(1);
        self.w
            .write_to_known_channel(&header, data)
            .map_err(|e| OutputError::mcap(&self.path, e))?;
        *self.messages.entry(topic.to_string()).or_insert(0) += 1;
        Ok(())
    }

    /// Ends the current chunk and hands everything to the OS (survives a killed process).
    fn flush(&mut self) -> Result<(), OutputError> {
        self.w.flush().map_err(|e| OutputError::mcap(&self.path, e))
    }
}

fn identity_pose() -> Pose {
    Pose {
        position: Some(Vector3 {
            x: 0.0,
            y: 0.0,
            z: 0.0,
        }),
        orientation: Some(Quaternion {
            x: 0.0,
            y: 0.0,
            z: 0.0,
            w: 1.0,
        }),
    }
}
