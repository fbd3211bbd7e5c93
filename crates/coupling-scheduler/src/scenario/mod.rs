//! The scenario file (RON): schema, parsing and validation (DESIGN §5).
//!
//! The DEM part — domain, materials, walls, rods, time control — is what exists today; the
//! fluid, coupling and output sections arrive with their issues as further optional fields.
//! Unknown fields are errors; every error names the field path and its line:column in the file
//! ([`locate`](mod@locate) maps field paths to positions). [`load`] reads a file (or the
//! built-in default) and [`parse`] checks text; [`crate::runner`] builds the DEM system and
//! runs it.

pub mod locate;

use std::collections::BTreeMap;
use std::path::Path;

use geometry::Shape;
use serde::Deserialize;

use locate::{Pos, locate, position_of};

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
}

/// Neighbour-search settings.
#[derive(Debug, Clone, Copy, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct NeighbourSpec {
    /// Verlet skin as a fraction of the smallest sphere radius.
    pub skin_fraction: f64,
}

impl Default for NeighbourSpec {
    fn default() -> Self {
        Self { skin_fraction: 0.4 }
    }
}

/// Console and summary output.
#[derive(Debug, Clone, Copy, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct OutputSpec {
    /// Number of progress samples over the run (summary table rows).
    pub samples: usize,
}

impl Default for OutputSpec {
    fn default() -> Self {
        Self { samples: 10 }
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
    #[error("{file}:{line}:{col}: {message}")]
    Parse {
        /// File name.
        file: String,
        /// Line (1-based).
        line: usize,
        /// Column (1-based).
        col: usize,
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
            pos: position_of(&self.positions, field)
                .map(|p| p.to_string())
                .unwrap_or_else(|| "?".into()),
            field: field.to_string(),
            value: value.to_string(),
            reason: reason.into(),
        }
    }
}

/// Reads and parses a scenario file, or the built-in default ([`DEFAULT_SCENARIO`], shown as
/// [`DEFAULT_NAME`]) when `path` is `None`.
pub fn load(path: Option<&Path>) -> Result<Loaded, ScenarioError> {
    match path {
        Some(p) => {
            let text = std::fs::read_to_string(p).map_err(|e| ScenarioError::Read {
                path: p.display().to_string(),
                message: e.to_string(),
            })?;
            parse(&p.display().to_string(), &text)
        }
        None => parse(DEFAULT_NAME, DEFAULT_SCENARIO),
    }
}

/// Parses and validates scenario text.
pub fn parse(file: &str, text: &str) -> Result<Loaded, ScenarioError> {
    let scenario: Scenario = ron::Options::default()
        .with_default_extension(ron::extensions::Extensions::IMPLICIT_SOME)
        .from_str(text)
        .map_err(|e| ScenarioError::Parse {
            file: file.to_string(),
            line: e.span.start.line,
            col: e.span.start.col,
            message: e.code.to_string(),
        })?;
    let loaded = Loaded {
        scenario,
        file: file.to_string(),
        text: text.to_string(),
        positions: locate(text),
    };
    validate(&loaded)?;
    Ok(loaded)
}

fn vec3_finite(v: &[f64; 3]) -> bool {
    v.iter().all(|x| x.is_finite())
}

fn fmt3(v: &[f64; 3]) -> String {
    format!("({}, {}, {})", v[0], v[1], v[2])
}

fn check_contact(l: &Loaded, path: &str, c: &ContactMaterialSpec) -> Result<(), ScenarioError> {
    c.material().validate().map_err(|e| match e {
        contact_hertz::ContactError::InvalidMaterial {
            field,
            value,
            reason,
        } => l.invalid(&format!("{path}.{field}"), value, reason),
    })
}

/// Range checks that need no solver (the solvers re-check what they own).
fn validate(l: &Loaded) -> Result<(), ScenarioError> {
    let s = &l.scenario;
    if s.name.trim().is_empty() {
        return Err(l.invalid("name", "\"\"", "must not be empty"));
    }
    for (k, (a, b)) in s.domain.min.iter().zip(&s.domain.max).enumerate() {
        if !(a.is_finite() && b.is_finite() && a < b) {
            return Err(l.invalid(
                &format!("domain.max.{k}"),
                b,
                format!("must be finite and greater than domain.min.{k} = {a}"),
            ));
        }
    }
    if !vec3_finite(&s.gravity) {
        return Err(l.invalid("gravity", fmt3(&s.gravity), "must be finite"));
    }
    check_contact(l, "wall_material", &s.wall_material)?;
    // Rod-material ranges are checked by dem-bonds (mapped back to positions by
    // `runner::locate_dem_error`); only the contact part is checked here, by contact-hertz.
    for (name, m) in &s.materials {
        check_contact(l, &format!("materials.{name:?}.contact"), &m.contact)?;
    }
    for (k, w) in s.walls.iter().enumerate() {
        w.shape.validate(&w.name).map_err(|e| match e {
            geometry::GeometryError::InvalidField {
                field,
                value,
                reason,
                ..
            } => l.invalid(&format!("walls[{k}].shape.{field}"), value, reason),
        })?;
    }
    if s.rods.is_empty() {
        return Err(l.invalid("rods", "[]", "a scenario needs at least one rod"));
    }
    for (k, r) in s.rods.iter().enumerate() {
        let p = format!("rods[{k}]");
        if !s.materials.contains_key(&r.material) {
            let known: Vec<_> = s.materials.keys().map(|k| format!("{k:?}")).collect();
            return Err(l.invalid(
                &format!("{p}.material"),
                format!("{:?}", r.material),
                format!("no such material (defined: {})", known.join(", ")),
            ));
        }
    }
    let t = &s.time;
    if !(t.end.is_finite() && t.end > 0.0) {
        return Err(l.invalid("time.end", t.end, "must be > 0"));
    }
    match t.dt {
        DtSpec::Auto { fraction } if !(fraction > 0.0 && fraction <= 1.0) => {
            return Err(l.invalid("time.dt.fraction", fraction, "must be in (0, 1]"));
        }
        DtSpec::Fixed(dt) if !(dt.is_finite() && dt > 0.0) => {
            return Err(l.invalid("time.dt", dt, "must be > 0"));
        }
        _ => {}
    }
    if !(s.neighbour.skin_fraction.is_finite() && s.neighbour.skin_fraction > 0.0) {
        return Err(l.invalid(
            "neighbour.skin_fraction",
            s.neighbour.skin_fraction,
            "must be > 0",
        ));
    }
    if s.output.samples == 0 {
        return Err(l.invalid("output.samples", 0, "must be >= 1"));
    }
    Ok(())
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
}
