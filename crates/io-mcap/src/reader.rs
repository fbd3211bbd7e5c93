//! [`RunReader`]: reads a run file back, closed or cut short by a killed run.

use std::collections::{BTreeMap, HashMap, VecDeque};
use std::path::{Path, PathBuf};

use foxglove::Decode;
use foxglove::messages::{Grid, PackedElementField, PointCloud, packed_element_field::NumericType};
use glam::{DQuat, DVec3};
use mcap::records::{Record, op};
use mcap::sans_io::{LinearReadEvent, LinearReaderOptions};
use serde::Deserialize;
use serde::de::DeserializeOwned;

use crate::error::OutputError;
use crate::format::{
    FLUID_FIELDS, FORMAT_VERSION, FrameInfo, METADATA_NAME, SPHERE_FIELDS, SliceInfo, TOPIC_EVENTS,
    TOPIC_FLUID, TOPIC_FLUID_INFO, TOPIC_FRAMES, TOPIC_RODS, TOPIC_SPHERES,
};
use crate::model::{
    Event, FluidSlice, RodRecord, RodScalars, RunMetadata, SphereFrame, StaticScene,
};

/// One channel of a run file.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct ChannelInfo {
    /// Topic (`/scene`, `/spheres`, …).
    pub topic: String,
    /// Schema name (`foxglove.SceneUpdate`, `rodflow.RodScalars`, …).
    pub schema_name: String,
    /// Schema encoding (`protobuf` or `jsonschema`).
    pub schema_encoding: String,
    /// Message encoding (`protobuf` or `json`).
    pub message_encoding: String,
    /// Messages read on this channel.
    pub message_count: u64,
}

/// A run file read into memory: metadata, static scene, frames, slices, scalars and events.
#[derive(Debug, Clone)]
pub struct RunReader {
    path: PathBuf,
    metadata: RunMetadata,
    length_scale: f64,
    time_scale: f64,
    format_version: String,
    scene: StaticScene,
    frames: Vec<SphereFrame>,
    fluid: Vec<FluidSlice>,
    rods: Vec<RodScalars>,
    events: Vec<Event>,
    channels: Vec<ChannelInfo>,
    truncated: bool,
}

/// A record found inside a chunk, kept until the whole chunk has decoded.
enum Item {
    Schema(u16, String, String),
    Channel(u16, u16, String, String),
    Message(u16, Vec<u8>),
}

impl RunReader {
    /// Reads the file at `path`. A file that ends early (a killed run) is read linearly up to
    /// its last complete chunk and flagged [`RunReader::truncated`].
    pub fn open(path: impl AsRef<Path>) -> Result<RunReader, OutputError> {
        let path = path.as_ref();
        let bytes = std::fs::read(path).map_err(|source| OutputError::Io {
            path: path.to_path_buf(),
            action: "reading",
            source,
        })?;
        let mut meta: Option<BTreeMap<String, String>> = None;
        let mut schemas: HashMap<u16, (String, String)> = HashMap::new();
        // channel id -> (schema id, topic, message encoding)
        let mut channels: BTreeMap<u16, (u16, String, String)> = BTreeMap::new();
        let mut counts: BTreeMap<u16, u64> = BTreeMap::new();
        let mut data = Collector::default();
        let mut saw_footer = false;
        let mut failed: Option<String> = None;

        // Whole records of the file, chunks undecoded (each is decoded on its own).
        let mut records = Records::new(
            &bytes,
            LinearReaderOptions::default()
                .with_emit_chunks(true)
                .with_record_length_limit(bytes.len()),
        );
        while let Some(next) = records.next_record() {
            let items = match next {
                Err(e) => {
                    failed = Some(e.to_string());
                    break;
                }
                Ok((op::CHUNK, body)) => match chunk_items(&body) {
                    Ok(items) => items,
                    Err(e) => {
                        failed = Some(e);
                        break;
                    }
                },
                Ok((opcode, body)) => match mcap::read::parse_record(opcode, &body) {
                    Err(e) => {
                        failed = Some(e.to_string());
                        break;
                    }
                    Ok(Record::Metadata(m)) if m.name == METADATA_NAME => {
                        meta.get_or_insert(m.metadata);
                        continue;
                    }
                    Ok(Record::Footer(_)) => {
                        saw_footer = true;
                        continue;
                    }
                    Ok(other) => match item_of(other) {
                        Some(item) => vec![item],
                        None => continue,
                    },
                },
            };
            for item in items {
                match item {
                    Item::Schema(id, name, enc) => {
                        schemas.insert(id, (name, enc));
                    }
                    Item::Channel(id, sid, topic, enc) => {
                        channels.insert(id, (sid, topic, enc));
                    }
                    Item::Message(cid, bytes) => {
                        *counts.entry(cid).or_insert(0) += 1;
                        let Some((_, topic, _)) = channels.get(&cid) else {
                            return Err(OutputError::format(
                                path,
                                format!("a message on channel {cid}, which has no channel record"),
                            ));
                        };
                        data.message(topic, &bytes)
                            .map_err(|e| OutputError::format(path, e))?;
                    }
                }
            }
        }
        let truncated = failed.is_some() || !saw_footer;

        let meta = meta.ok_or_else(|| {
            let stop = failed
                .as_deref()
                .map_or(String::new(), |e| format!(" (reading stopped at: {e})"));
            OutputError::format(path, format!("no `{METADATA_NAME}` metadata record{stop}"))
        })?;
        let (metadata, length_scale, time_scale, format_version, scene) = parse_meta(path, meta)?;

        let unpaired = !data.clouds.is_empty()
            || !data.infos.is_empty()
            || !data.grids.is_empty()
            || !data.slice_infos.is_empty();
        if unpaired && !truncated {
            return Err(OutputError::format(
                path,
                format!(
                    "unpaired messages at the end: {} /spheres, {} /frames, {} /fluid/slice, {} /fluid/slice_info",
                    data.clouds.len(),
                    data.infos.len(),
                    data.grids.len(),
                    data.slice_infos.len()
                ),
            ));
        }

        let channels = channels
            .iter()
            .map(|(id, (sid, topic, enc))| {
                let (schema_name, schema_encoding) = schemas.get(sid).cloned().unwrap_or_default();
                ChannelInfo {
                    topic: topic.clone(),
                    schema_name,
                    schema_encoding,
                    message_encoding: enc.clone(),
                    message_count: counts.get(id).copied().unwrap_or(0),
                }
            })
            .collect();

        Ok(RunReader {
            path: path.to_path_buf(),
            metadata,
            length_scale,
            time_scale,
            format_version,
            scene,
            frames: data.frames,
            fluid: data.fluid,
            rods: data.rods,
            events: data.events,
            channels,
            truncated,
        })
    }

    /// The file read.
    pub fn path(&self) -> &Path {
        &self.path
    }

    /// The run metadata as written.
    pub fn metadata(&self) -> &RunMetadata {
        &self.metadata
    }

    /// Display length scale of the 3D channels (display units = metres × this).
    pub fn length_scale(&self) -> f64 {
        self.length_scale
    }

    /// Playback time scale (log time in ns = simulated seconds × 1e9 × this).
    pub fn time_scale(&self) -> f64 {
        self.time_scale
    }

    /// The file layout version written (see [`crate::format::FORMAT_VERSION`]).
    pub fn format_version(&self) -> &str {
        &self.format_version
    }

    /// The static scene as written.
    pub fn scene(&self) -> &StaticScene {
        &self.scene
    }

    /// Every complete sphere frame, in order.
    pub fn frames(&self) -> &[SphereFrame] {
        &self.frames
    }

    /// Every complete fluid slice, in order.
    pub fn fluid_slices(&self) -> &[FluidSlice] {
        &self.fluid
    }

    /// Every per-rod scalar record, in order.
    pub fn rods(&self) -> &[RodScalars] {
        &self.rods
    }

    /// Every event, in order.
    pub fn events(&self) -> &[Event] {
        &self.events
    }

    /// The file's channels, by channel id, with the number of messages read on each.
    pub fn channels(&self) -> &[ChannelInfo] {
        &self.channels
    }

    /// True if the file ended before its footer (a killed run, a partial copy) or reading
    /// stopped at a damaged record: what was read is every complete chunk before that point.
    pub fn truncated(&self) -> bool {
        self.truncated
    }
}

/// Decodes messages as they are read, pairing each `/spheres` point cloud with its `/frames`
/// record and each `/fluid/slice` grid with its `/fluid/slice_info` record (written in the same
/// chunk, so a complete chunk holds both).
#[derive(Default)]
struct Collector {
    clouds: VecDeque<PointCloud>,
    infos: VecDeque<FrameInfo>,
    grids: VecDeque<Grid>,
    slice_infos: VecDeque<SliceInfo>,
    frames: Vec<SphereFrame>,
    fluid: Vec<FluidSlice>,
    rods: Vec<RodScalars>,
    events: Vec<Event>,
}

impl Collector {
    /// Decodes one message of `topic` (other topics than the data ones are skipped).
    fn message(&mut self, topic: &str, data: &[u8]) -> Result<(), String> {
        let bad = |e: &dyn std::fmt::Display| format!("a {topic} message does not decode: {e}");
        match topic {
            TOPIC_SPHERES => self
                .clouds
                .push_back(PointCloud::decode(data).map_err(|e| bad(&e))?),
            TOPIC_FRAMES => self.infos.push_back(json(data).map_err(|e| bad(&e))?),
            TOPIC_FLUID => self
                .grids
                .push_back(Grid::decode(data).map_err(|e| bad(&e))?),
            TOPIC_FLUID_INFO => self.slice_infos.push_back(json(data).map_err(|e| bad(&e))?),
            TOPIC_RODS => self.rods.push(rods_json(data).map_err(|e| bad(&e))?),
            TOPIC_EVENTS => self.events.push(event_json(data).map_err(|e| bad(&e))?),
            _ => {}
        }
        while let Some((cloud, info)) = pop_pair(&mut self.clouds, &mut self.infos) {
            let k = self.frames.len();
            if info.index != k as u64 {
                return Err(format!("/frames record {k} has index {}", info.index));
            }
            let frame =
                sphere_frame(&cloud, &info).map_err(|r| format!("/spheres message {k}: {r}"))?;
            self.frames.push(frame);
        }
        while let Some((grid, info)) = pop_pair(&mut self.grids, &mut self.slice_infos) {
            let k = self.fluid.len();
            if info.index != k as u64 {
                return Err(format!(
                    "/fluid/slice_info record {k} has index {}",
                    info.index
                ));
            }
            let slice =
                fluid_slice(&grid, &info).map_err(|r| format!("/fluid/slice message {k}: {r}"))?;
            self.fluid.push(slice);
        }
        Ok(())
    }
}

/// The front of both queues, if neither is empty.
fn pop_pair<A, B>(a: &mut VecDeque<A>, b: &mut VecDeque<B>) -> Option<(A, B)> {
    if a.is_empty() || b.is_empty() {
        return None;
    }
    Some((a.pop_front()?, b.pop_front()?))
}

/// The schema, channel or message of a record outside a chunk; `None` for any other record.
fn item_of(record: Record<'_>) -> Option<Item> {
    match record {
        Record::Schema { header, .. } => {
            Some(Item::Schema(header.id, header.name, header.encoding))
        }
        Record::Channel(c) => Some(Item::Channel(
            c.id,
            c.schema_id,
            c.topic,
            c.message_encoding,
        )),
        Record::Message { header, data } => {
            Some(Item::Message(header.channel_id, data.into_owned()))
        }
        _ => None,
    }
}

/// Records of MCAP bytes in memory, through the sans-I/O linear reader (whose options bound
/// every allocation).
struct Records<'a> {
    reader: mcap::sans_io::LinearReader,
    rest: &'a [u8],
}

impl<'a> Records<'a> {
    fn new(input: &'a [u8], options: LinearReaderOptions) -> Self {
        Self {
            reader: mcap::sans_io::LinearReader::new_with_options(options),
            rest: input,
        }
    }

    /// The next record's opcode and body, an error where the bytes stop making sense or end
    /// early, `None` at a proper end.
    fn next_record(&mut self) -> Option<mcap::McapResult<(u8, Vec<u8>)>> {
        loop {
            let need = match self.reader.next_event()? {
                Ok(LinearReadEvent::ReadRequest(n)) => n,
                Ok(LinearReadEvent::Record { opcode, data }) => {
                    return Some(Ok((opcode, data.to_vec())));
                }
                Err(e) => return Some(Err(e)),
            };
            let k = need.min(self.rest.len());
            self.reader.insert(k).copy_from_slice(&self.rest[..k]);
            self.reader.notify_read(k);
            self.rest = &self.rest[k..];
        }
    }
}

/// Every record of one complete chunk (its record body), or why it is damaged. The chunk is
/// decompressed whole and its CRC checked before any record is taken from it.
fn chunk_items(body: &[u8]) -> Result<Vec<Item>, String> {
    let header = match mcap::read::parse_record(op::CHUNK, body) {
        Ok(Record::Chunk { header, .. }) => header,
        Ok(_) => return Err("a chunk record that is not a chunk".to_string()),
        Err(e) => return Err(format!("a damaged chunk header: {e}")),
    };
    // The decompressor allocates the declared size up front: refuse a size no compressed data
    // of this length can have, rather than abort on the allocation. A zstd block of at least
    // 4 bytes yields at most 128 KiB, so the ratio is at most 32768.
    let limit = match header.compression.as_str() {
        "" => header.compressed_size,
        _ => header
            .compressed_size
            .saturating_mul(32 * 1024)
            .saturating_add(128 * 1024),
    };
    if header.uncompressed_size > limit {
        return Err(format!(
            "a chunk declaring {} bytes from {} compressed",
            header.uncompressed_size, header.compressed_size
        ));
    }
    let limit = usize::try_from(header.uncompressed_size)
        .unwrap_or(usize::MAX)
        .max(body.len());
    let mut record = Vec::with_capacity(9 + body.len());
    record.push(op::CHUNK);
    record.extend_from_slice(&(body.len() as u64).to_le_bytes());
    record.extend_from_slice(body);
    let mut records = Records::new(
        &record,
        LinearReaderOptions::default()
            .with_skip_start_magic(true)
            .with_skip_end_magic(true)
            .with_validate_chunk_crcs(true)
            .with_prevalidate_chunk_crcs(true)
            .with_record_length_limit(limit),
    );
    let mut items = Vec::new();
    while let Some(next) = records.next_record() {
        let (opcode, data) = next.map_err(|e| format!("a damaged chunk: {e}"))?;
        let record = mcap::read::parse_record(opcode, &data)
            .map_err(|e| format!("a damaged record in a chunk: {e}"))?;
        if let Some(item) = item_of(record) {
            items.push(item);
        }
    }
    Ok(items)
}

/// The run metadata, scales, format version and static scene of the metadata record.
fn parse_meta(
    path: &Path,
    mut md: BTreeMap<String, String>,
) -> Result<(RunMetadata, f64, f64, String, StaticScene), OutputError> {
    let mut take = |key: &str| {
        md.remove(key)
            .ok_or_else(|| OutputError::format(path, format!("the metadata record has no `{key}`")))
    };
    let scenario_name = take("scenario_name")?;
    let scenario_file = take("scenario_file")?;
    let scenario_text = take("scenario_text")?;
    let code_version = take("code_version")?;
    let timestep_table = take("timestep_table")?;
    let length_scale = take("length_scale")?;
    let time_scale = take("time_scale")?;
    let format_version = take("format_version")?;
    let scene = take("static_scene")?;
    if format_version != FORMAT_VERSION {
        return Err(OutputError::format(
            path,
            format!("format version {format_version}, this reader reads {FORMAT_VERSION}"),
        ));
    }
    let num = |key: &str, s: &str| {
        s.parse::<f64>()
            .map_err(|e| OutputError::format(path, format!("`{key}` = `{s}`: {e}")))
    };
    let length_scale = num("length_scale", &length_scale)?;
    let time_scale = num("time_scale", &time_scale)?;
    let scene: StaticScene = serde_json::from_str(&scene)
        .map_err(|e| OutputError::format(path, format!("`static_scene`: {e}")))?;
    let metadata = RunMetadata {
        scenario_name,
        scenario_file,
        scenario_text,
        code_version,
        timestep_table,
        extra: md,
    };
    Ok((metadata, length_scale, time_scale, format_version, scene))
}

fn json<T: DeserializeOwned>(data: &[u8]) -> Result<T, serde_json::Error> {
    serde_json::from_slice(data)
}

/// A JSON number that was written as `null` because it was not finite (JSON has no NaN).
fn num(x: Option<f64>) -> f64 {
    x.unwrap_or(f64::NAN)
}

/// [`RodRecord`] with non-finite numbers read back as NaN.
#[derive(Deserialize)]
struct LenientRod {
    rod: u32,
    centre_of_mass: [Option<f64>; 3],
    velocity: [Option<f64>; 3],
    end_to_end_ratio: Option<f64>,
    max_curvature: Option<f64>,
    orientation: Option<f64>,
}

/// [`RodScalars`] with non-finite numbers read back as NaN.
#[derive(Deserialize)]
struct LenientRods {
    time: Option<f64>,
    step: u64,
    rods: Vec<LenientRod>,
    run: BTreeMap<String, Option<f64>>,
}

/// [`Event`] with a non-finite time read back as NaN.
#[derive(Deserialize)]
struct LenientEvent {
    time: Option<f64>,
    step: u64,
    kind: String,
    rod: Option<u32>,
    detail: String,
}

fn rods_json(data: &[u8]) -> Result<RodScalars, serde_json::Error> {
    if let Ok(r) = json::<RodScalars>(data) {
        return Ok(r);
    }
    let l: LenientRods = json(data)?;
    Ok(RodScalars {
        time: num(l.time),
        step: l.step,
        rods: l
            .rods
            .into_iter()
            .map(|r| RodRecord {
                rod: r.rod,
                centre_of_mass: r.centre_of_mass.map(num),
                velocity: r.velocity.map(num),
                end_to_end_ratio: num(r.end_to_end_ratio),
                max_curvature: num(r.max_curvature),
                orientation: num(r.orientation),
            })
            .collect(),
        run: l.run.into_iter().map(|(k, v)| (k, num(v))).collect(),
    })
}

fn event_json(data: &[u8]) -> Result<Event, serde_json::Error> {
    if let Ok(e) = json::<Event>(data) {
        return Ok(e);
    }
    let l: LenientEvent = json(data)?;
    Ok(Event {
        time: num(l.time),
        step: l.step,
        kind: l.kind,
        rod: l.rod,
        detail: l.detail,
    })
}

/// The byte offsets of `names` among packed `FLOAT64` fields.
fn offsets(fields: &[PackedElementField], names: &[&str]) -> Result<Vec<usize>, String> {
    names
        .iter()
        .map(|name| {
            let f = fields
                .iter()
                .find(|f| f.name == *name)
                .ok_or_else(|| format!("no field `{name}`"))?;
            if f.r#type != NumericType::Float64 as i32 {
                return Err(format!("field `{name}` is not FLOAT64"));
            }
            Ok(f.offset as usize)
        })
        .collect()
}

/// The little-endian `f64` at `at` of `data`.
fn f64_at(data: &[u8], at: usize) -> f64 {
    let mut b = [0u8; 8];
    b.copy_from_slice(&data[at..at + 8]);
    f64::from_le_bytes(b)
}

fn sphere_frame(cloud: &PointCloud, info: &FrameInfo) -> Result<SphereFrame, String> {
    let off = offsets(&cloud.fields, &SPHERE_FIELDS)?;
    let stride = cloud.point_stride as usize;
    let n = info.sphere_count as usize;
    if off.iter().any(|o| o + 8 > stride) {
        return Err(format!("a field lies beyond the point stride {stride}"));
    }
    if stride.checked_mul(n) != Some(cloud.data.len()) {
        return Err(format!(
            "{} bytes of data for {n} points of {stride} bytes",
            cloud.data.len()
        ));
    }
    let mut f = SphereFrame {
        time: info.time,
        step: info.step,
        bonds: info.bonds.clone(),
        ..Default::default()
    };
    let data = &cloud.data[..];
    // Field k of point i (SPHERE_FIELDS order).
    let v = |i: usize, k: usize| f64_at(data, i * stride + off[k]);
    for i in 0..n {
        f.position.push(DVec3::new(v(i, 3), v(i, 4), v(i, 5)));
        f.radius.push(v(i, 6));
        f.velocity.push(DVec3::new(v(i, 7), v(i, 8), v(i, 9)));
        f.omega.push(DVec3::new(v(i, 10), v(i, 11), v(i, 12)));
        f.orientation
            .push(DQuat::from_xyzw(v(i, 13), v(i, 14), v(i, 15), v(i, 16)));
        f.id.push(v(i, 17) as u64);
        f.rod.push(v(i, 18) as u32);
    }
    Ok(f)
}

fn fluid_slice(grid: &Grid, info: &SliceInfo) -> Result<FluidSlice, String> {
    let off = offsets(&grid.fields, &FLUID_FIELDS)?;
    let [nx, ny] = info.dims;
    let (cell, row) = (grid.cell_stride as usize, grid.row_stride as usize);
    if grid.column_count as usize != nx {
        return Err(format!(
            "{} columns, the slice info says {nx}",
            grid.column_count
        ));
    }
    if off.iter().any(|o| o + 8 > cell) || cell.checked_mul(nx).is_none_or(|r| r > row) {
        return Err(format!(
            "cell stride {cell} and row stride {row} do not fit the fields"
        ));
    }
    if row.checked_mul(ny) != Some(grid.data.len()) {
        return Err(format!(
            "{} bytes of data for {ny} rows of {row} bytes",
            grid.data.len()
        ));
    }
    let data = &grid.data[..];
    let mut s = FluidSlice {
        time: info.time,
        step: info.step,
        normal_axis: info.normal_axis,
        origin: DVec3::from_array(info.origin),
        cell_size: info.cell_size,
        dims: info.dims,
        ..Default::default()
    };
    for j in 0..ny {
        for i in 0..nx {
            let at = j * row + i * cell;
            let v = |k: usize| f64_at(data, at + off[k]);
            s.speed.push(v(0));
            s.pressure.push(v(1));
            s.velocity.push(DVec3::new(v(2), v(3), v(4)));
        }
    }
    Ok(s)
}
