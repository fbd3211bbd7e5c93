//! The scenario file (RON): schema, parsing and validation (DESIGN §5).
//!
//! The DEM part — domain, materials, walls, rods, time control — is what exists today; the
//! fluid, coupling and output sections arrive with their issues as further optional fields.
//! Unknown fields are errors (in enum variants too), and so are keys written twice; names,
//! counts (against a memory estimate, before anything is allocated) and ranges are checked at
//! parse time; every error names the field path and its line:column in the file
//! ([`locate`](mod@locate) maps field paths to positions). [`load`] reads a file (or the
//! built-in default) and [`parse`] checks text; [`crate::runner`] builds the DEM system and
//! runs it.

mod checks;
pub mod locate;

use std::collections::BTreeMap;
use std::path::Path;

use geometry::Shape;
use serde::Deserialize;

pub use checks::{MemoryEstimate, fmt_num, memory_estimate, tidy_numbers};
use locate::{Pos, path_at, position_of, scan};

/// Largest scenario file read (bytes): a scenario is a page of text, not data.
pub const MAX_FILE_BYTES: u64 = 16 << 20;
/// Default of `time.max_steps`: DEM steps a run may take before it is refused as one that
/// cannot finish in useful time.
pub const DEFAULT_MAX_STEPS: u64 = 1_000_000_000;
/// Default of `max_memory` (bytes): the memory estimate a scenario may need.
pub const DEFAULT_MAX_MEMORY: f64 = 8.0e9;

/// The built-in default scenario (`cargo xtask run` with no argument).
pub const DEFAULT_SCENARIO: &str = include_str!("../../../../scenarios/default.ron");
/// The file name shown for the embedded default.
pub const DEFAULT_NAME: &str = "scenarios/default.ron (built in)";

/// A whole scenario.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Scenario {
    /// Short name, used for output file names.
    pub name: String,
    /// Free text.
    #[serde(default)]
    pub description: String,
    /// The simulation box; every sphere must start inside it (m).
    pub domain: Domain,
    /// Body-force acceleration (m/s²); zero when absent (the seed neglects gravity, eq 9).
    #[serde(default)]
    pub gravity: [f64; 3],
    /// Rod materials by name.
    pub materials: BTreeMap<String, RodMaterialSpec>,
    /// Contact material of all walls.
    pub wall_material: ContactMaterialSpec,
    /// Static walls.
    #[serde(default)]
    pub walls: Vec<WallSpec>,
    /// Rods (chains of bonded spheres).
    pub rods: Vec<RodSpec>,
    /// Time control.
    pub time: TimeSpec,
    /// Neighbour search settings.
    #[serde(default)]
    pub neighbour: NeighbourSpec,
    /// Console / summary output settings.
    #[serde(default)]
    pub output: OutputSpec,
    /// The fluid and its coupling to the rods (fluid, grid, boundaries, coupling; DESIGN §5,
    /// [`crate::setup`]); absent: a DEM-only run. The fluid fills the domain box; the walls
    /// are static solids for both the fluid and the DEM.
    #[serde(default)]
    pub flow: Option<crate::setup::CoupledSpec>,
    /// Largest memory estimate accepted (bytes; default [`DEFAULT_MAX_MEMORY`]): spheres,
    /// bonds and fluid cells are counted before anything is allocated ([`memory_estimate`]).
    #[serde(default = "default_max_memory")]
    pub max_memory: f64,
}

fn default_max_memory() -> f64 {
    DEFAULT_MAX_MEMORY
}

fn default_max_steps() -> u64 {
    DEFAULT_MAX_STEPS
}

/// An axis-aligned box (m).
#[derive(Debug, Clone, Copy, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Domain {
    /// Lower corner.
    pub min: [f64; 3],
    /// Upper corner.
    pub max: [f64; 3],
}

/// Contact properties (Hertz–Mindlin, CDT; contact-hertz).
#[derive(Debug, Clone, Copy, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ContactMaterialSpec {
    /// Young's modulus E (Pa).
    pub youngs_modulus: f64,
    /// Poisson ratio ν.
    pub poisson_ratio: f64,
    /// Coefficient of restitution e.
    pub restitution: f64,
    /// Sliding friction μ.
    pub friction: f64,
    /// Rolling friction μ_r (CDT).
    pub rolling_friction: f64,
}

impl ContactMaterialSpec {
    /// The contact-hertz material with these properties.
    pub fn material(&self) -> contact_hertz::Material {
        contact_hertz::Material {
            youngs_modulus: self.youngs_modulus,
            poisson_ratio: self.poisson_ratio,
            restitution: self.restitution,
            friction: self.friction,
            rolling_friction: self.rolling_friction,
        }
    }
}

/// A rod material: bond elasticity (seed eqs 5–8), density, damping and contact properties.
#[derive(Debug, Clone, Copy, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RodMaterialSpec {
    /// Bond Young's modulus E_b (Pa), eq 5.
    pub bond_youngs_modulus: f64,
    /// Bond Poisson ratio ν (G_b = E_b / 2(1+ν)), eq 6.
    pub bond_poisson_ratio: f64,
    /// Sphere density ρ_p (kg/m³).
    pub density: f64,
    /// Bond damping coefficient β_damp, eqs 7–8.
    pub bond_damping: f64,
    /// Contact properties of the rod's spheres.
    pub contact: ContactMaterialSpec,
    /// Optional bond breakage strengths (Pa).
    #[serde(default)]
    pub breakage: Option<BreakageSpec>,
}

/// Bond breakage by peak normal and shear stress.
#[derive(Debug, Clone, Copy, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct BreakageSpec {
    /// Tensile strength σ_max (Pa).
    pub normal_strength: f64,
    /// Shear strength τ_max (Pa).
    pub shear_strength: f64,
}

/// A named wall.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct WallSpec {
    /// Name (error messages, output).
    pub name: String,
    /// The primitive (geometry crate).
    pub shape: Shape,
}

/// Rod centreline.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub enum CentrelineSpec {
    /// `spheres` spheres from `start` along `direction`, spacing 2 r_p.
    Straight {
        /// First sphere centre (m).
        start: [f64; 3],
        /// Direction (normalised on use).
        direction: [f64; 3],
        /// Number of spheres N.
        spheres: usize,
    },
    /// Spheres at spacing 2 r_p along a polyline, by arc length, from its first point.
    Polyline {
        /// Polyline vertices (m).
        points: Vec<[f64; 3]>,
        /// Number of spheres N.
        spheres: usize,
    },
}

/// One rod.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RodSpec {
    /// Material name (a key of `materials`).
    pub material: String,
    /// Sphere radius r_p (m); bond radius r_b = r_p, bond length l_b = 2 r_p.
    pub radius: f64,
    /// Centreline.
    pub centreline: CentrelineSpec,
    /// Initial velocity of every sphere (m/s).
    #[serde(default)]
    pub velocity: [f64; 3],
    /// Initial angular velocity of the rod as a rigid body (rad/s), about its centre of mass.
    #[serde(default)]
    pub angular_velocity: [f64; 3],
    /// Spheres (indices along the rod) clamped in place.
    #[serde(default)]
    pub clamped: Vec<usize>,
}

/// DEM time step choice.
#[derive(Debug, Clone, Copy, Deserialize)]
#[serde(deny_unknown_fields)]
pub enum DtSpec {
    /// The stability limit (eq 11 at 15 %, the damped-bond criterion) times `fraction` ≤ 1.
    Auto {
        /// Fraction of the limit, in (0, 1].
        fraction: f64,
    },
    /// A fixed step (s); rejected when above the limit unless `allow_unstable_dt`.
    Fixed(f64),
}

/// Time control.
#[derive(Debug, Clone, Copy, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TimeSpec {
    /// Simulated end time (s).
    pub end: f64,
    /// DEM step.
    pub dt: DtSpec,
    /// Accept a step above the stability limit (the run is then the user's responsibility).
    #[serde(default)]
    pub allow_unstable_dt: bool,
    /// Most DEM steps the run may take (default [`DEFAULT_MAX_STEPS`]); `end / dt` above it
    /// is an error naming `time.end`, `time.dt` and what sets the step.
    #[serde(default = "default_max_steps")]
    pub max_steps: u64,
}

/// Neighbour-search settings.
#[derive(Debug, Clone, Copy, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct NeighbourSpec {
    /// Verlet skin as a fraction of the smallest sphere radius.
    pub skin_fraction: f64,
    /// Sphere-pair tangential history when a contact opens (default `clear_on_separation`;
    /// `keep_until_rebuild` replays LIGGGHTS 3.8, see [`dem_bonds::PairHistory`]).
    #[serde(default)]
    pub pair_history: dem_bonds::PairHistory,
}

impl Default for NeighbourSpec {
    fn default() -> Self {
        Self {
            skin_fraction: 0.4,
            pair_history: dem_bonds::PairHistory::default(),
        }
    }
}

/// Console, summary and run-file output (DESIGN §5).
#[derive(Debug, Clone, Copy, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct OutputSpec {
    /// Number of progress samples over the run (summary table rows).
    pub samples: usize,
    /// Frames recorded over the run (spheres, bonds, the fluid slice, per-rod scalars), evenly
    /// spaced in simulated time, plus the initial and the final state; 0: none.
    pub frames: usize,
    /// Write the run file (`run.mcap`, Foxglove schemas).
    pub mcap: bool,
    /// DEM steps between checkpoints (exact-restart files); 0: a checkpoint at the end only.
    /// A coupled run writes its checkpoint at the end of the first coupling interval reaching
    /// each multiple.
    pub checkpoint_every: u64,
    /// Axis normal to the recorded fluid slice: 0 = x, 1 = y, 2 = z.
    pub slice_axis: usize,
    /// Position of the fluid slice along `slice_axis` (m); absent: the domain's mid-plane.
    pub slice_at: Option<f64>,
}

impl Default for OutputSpec {
    fn default() -> Self {
        Self {
            samples: 10,
            frames: 100,
            mcap: true,
            checkpoint_every: 0,
            slice_axis: 2,
            slice_at: None,
        }
    }
}

/// A scenario error: what, where (field path and file position), and why.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum ScenarioError {
    /// The scenario file cannot be read.
    #[error("cannot read scenario {path}: {message}")]
    Read {
        /// The path as given.
        path: String,
        /// The I/O error's message.
        message: String,
    },
    /// The text is not valid RON for the schema (syntax, type, unknown or missing field).
    #[error("{file}:{line}:{col}: {message} (in `{field}`)")]
    Parse {
        /// File name.
        file: String,
        /// Line (1-based).
        line: usize,
        /// Column (1-based).
        col: usize,
        /// The field the error is in (the last field path written before the position;
        /// `(top level)` before the first).
        field: String,
        /// serde/ron's message.
        message: String,
    },
    /// A value is out of its physical or numerical range.
    #[error("{file}:{pos}: field `{field}` = {value}: {reason}")]
    Invalid {
        /// File name.
        file: String,
        /// Position of the value (or of its enclosing item).
        pos: String,
        /// Field path, e.g. `rods[1].radius`.
        field: String,
        /// The offending value.
        value: String,
        /// Why it is rejected.
        reason: String,
    },
}

/// A parsed scenario with its source, for position look-ups in later errors.
#[derive(Debug, Clone)]
pub struct Loaded {
    /// The scenario.
    pub scenario: Scenario,
    /// File name as given.
    pub file: String,
    /// Source text.
    pub text: String,
    positions: std::collections::HashMap<String, Pos>,
}

impl Loaded {
    /// An `Invalid` error for `field`, with its file position.
    pub fn invalid(
        &self,
        field: &str,
        value: impl std::fmt::Display,
        reason: impl Into<String>,
    ) -> ScenarioError {
        ScenarioError::Invalid {
            file: self.file.clone(),
            pos: self.position(field),
            field: field.to_string(),
            value: tidy_numbers(&value.to_string()),
            reason: tidy_numbers(&reason.into()),
        }
    }

    /// The `line:column` of `field` (or of its closest located parent), `?` if none.
    pub fn position(&self, field: &str) -> String {
        position_of(&self.positions, field)
            .map(|p| p.to_string())
            .unwrap_or_else(|| "?".into())
    }
}

/// Reads and parses a scenario file, or the built-in default ([`DEFAULT_SCENARIO`], shown as
/// [`DEFAULT_NAME`]) when `path` is `None`.
///
/// Only a regular file (or a link to one) of at most [`MAX_FILE_BYTES`] is read: a FIFO, a
/// device or a directory is refused before it is opened, so nothing blocks.
pub fn load(path: Option<&Path>) -> Result<Loaded, ScenarioError> {
    match path {
        Some(p) => {
            let read_err = |message: String| ScenarioError::Read {
                path: p.display().to_string(),
                message,
            };
            let meta = std::fs::metadata(p).map_err(|e| read_err(e.to_string()))?;
            if !meta.is_file() {
                return Err(read_err(format!(
                    "not a regular file ({}): a scenario must be a RON text file",
                    file_kind(&meta)
                )));
            }
            if meta.len() > MAX_FILE_BYTES {
                return Err(read_err(format!(
                    "{} bytes: larger than the {MAX_FILE_BYTES} bytes a scenario may have",
                    meta.len()
                )));
            }
            let text = std::fs::read_to_string(p).map_err(|e| read_err(e.to_string()))?;
            parse(&p.display().to_string(), &text)
        }
        None => parse(DEFAULT_NAME, DEFAULT_SCENARIO),
    }
}

/// What a path that is not a regular file is, for the error message.
fn file_kind(meta: &std::fs::Metadata) -> &'static str {
    let t = meta.file_type();
    if t.is_dir() {
        return "a directory";
    }
    #[cfg(unix)]
    {
        use std::os::unix::fs::FileTypeExt;
        if t.is_fifo() {
            return "a FIFO";
        }
        if t.is_char_device() || t.is_block_device() {
            return "a device";
        }
        if t.is_socket() {
            return "a socket";
        }
    }
    "not a file"
}

/// Parses and validates scenario text: the schema (unknown fields are errors everywhere, in
/// enum variants too), keys written twice, names, counts and the memory estimate, ranges.
pub fn parse(file: &str, text: &str) -> Result<Loaded, ScenarioError> {
    let found = scan(text);
    let parsed: Result<Scenario, _> = ron::Options::default()
        .with_default_extension(ron::extensions::Extensions::IMPLICIT_SOME)
        .from_str(text);
    let scenario = parsed.map_err(|e| {
        let pos = Pos {
            line: e.span.start.line,
            col: e.span.start.col,
        };
        ScenarioError::Parse {
            file: file.to_string(),
            line: pos.line,
            col: pos.col,
            field: path_at(&found, pos).unwrap_or_else(|| "(top level)".into()),
            message: tidy_numbers(&e.code.to_string()),
        }
    })?;
    let loaded = Loaded {
        scenario,
        file: file.to_string(),
        text: text.to_string(),
        positions: found.values,
    };
    if let Some(d) = found.duplicates.first() {
        return Err(ScenarioError::Invalid {
            file: file.to_string(),
            pos: d.again.to_string(),
            field: d.path.clone(),
            value: "(written again)".into(),
            reason: format!(
                "written twice in one map or struct (first at {}): remove one",
                d.first
            ),
        });
    }
    checks::validate(&loaded)?;
    Ok(loaded)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn load_reads_the_default_and_names_an_unreadable_file() {
        let l = load(None).expect("the built-in default parses");
        assert_eq!(
            (l.file.as_str(), l.text.as_str()),
            (DEFAULT_NAME, DEFAULT_SCENARIO)
        );
        let missing = Path::new("no/such/scenario.ron");
        match load(Some(missing)) {
            Err(ScenarioError::Read { path, message }) => {
                assert_eq!(path, missing.display().to_string());
                assert!(!message.is_empty());
            }
            other => panic!("expected a read error, got {other:?}"),
        }
    }

    #[test]
    fn neighbour_pair_history_defaults_to_clear_and_reaches_the_dem_config() {
        use dem_bonds::PairHistory;
        let l = parse(DEFAULT_NAME, DEFAULT_SCENARIO).expect("default parses");
        assert_eq!(
            l.scenario.neighbour.pair_history,
            PairHistory::ClearOnSeparation
        );
        let with = |h: &str| {
            DEFAULT_SCENARIO.replacen(
                "    output:",
                &format!("    neighbour: (skin_fraction: 0.4, pair_history: {h}),\n    output:"),
                1,
            )
        };
        let l = parse("keep", &with("keep_until_rebuild")).expect("keep parses");
        assert_eq!(
            l.scenario.neighbour.pair_history,
            PairHistory::KeepUntilRebuild
        );
        let config = crate::runner::dem_inputs(&l).expect("dem inputs").config;
        assert_eq!(config.pair_history, PairHistory::KeepUntilRebuild);
        assert!(parse("bad", &with("forever")).is_err());
    }
}
