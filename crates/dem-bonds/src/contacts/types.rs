//! Plain data of the contact model: the counters of one evaluation, the set-up and restart
//! errors, the restartable history records, a wall feature's history and the pair pass's
//! instruction-set choice. The bottom of `contacts`: it uses no other part of it.

use crate::spheres::SphereId;
use contact_hertz::{ContactError, TangentialHistory};
use geometry::GeometryError;
use glam::DVec3;
use serde::{Deserialize, Serialize};

/// Counters of one force evaluation.
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize, Deserialize)]
pub struct ContactStats {
    /// Number of touching sphere–sphere pairs.
    pub pair_contacts: usize,
    /// Number of touching sphere–wall features.
    pub wall_contacts: usize,
    /// Largest overlap divided by the smaller radius of the contact (wall: the sphere radius).
    pub max_overlap_ratio: f64,
    /// True when the neighbour list was rebuilt in this evaluation.
    pub rebuilt: bool,
}

impl ContactStats {
    /// Combines the counters of two disjoint sets of contacts.
    pub(crate) fn merge(self, o: Self) -> Self {
        Self {
            pair_contacts: self.pair_contacts + o.pair_contacts,
            wall_contacts: self.wall_contacts + o.wall_contacts,
            max_overlap_ratio: self.max_overlap_ratio.max(o.max_overlap_ratio),
            rebuilt: self.rebuilt || o.rebuilt,
        }
    }
}

/// Errors in setting up a [`ContactModel`](super::ContactModel) or restoring its state; each
/// names the field and value.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum ContactModelError {
    /// A contact material is invalid.
    #[error("contact material {index}: {source}")]
    Material {
        /// Material index (`usize::MAX` for the wall material).
        index: usize,
        /// The material's own error.
        source: ContactError,
    },
    /// The wall geometry is invalid.
    #[error("contact walls: {0}")]
    Geometry(#[from] GeometryError),
    /// The Verlet skin is negative or not finite.
    #[error("contact model: field `skin` = {0}: must be finite and ≥ 0")]
    Skin(f64),
    /// A sphere refers to a material index that has no contact material.
    #[error("sphere id {id}: field `material` = {material}: only {available} contact materials")]
    MaterialIndex {
        /// Sphere id.
        id: SphereId,
        /// Its material index.
        material: u32,
        /// Number of materials given.
        available: usize,
    },
    /// A sphere field is out of range for contact (radius or mass not positive and finite).
    #[error("sphere id {id}: field `{field}` = {value}: must be positive and finite")]
    SphereField {
        /// Sphere id.
        id: SphereId,
        /// Field name.
        field: &'static str,
        /// Offending value.
        value: f64,
    },
    /// A saved state names a sphere that is not in the system, or misses one that is.
    #[error("contact state: field `{field}`: sphere id {id} {reason}")]
    StateSphere {
        /// Which part of the state.
        field: &'static str,
        /// Sphere id.
        id: SphereId,
        /// What is wrong.
        reason: &'static str,
    },
    /// A saved history refers to a pair or wall feature the rebuilt list does not contain.
    #[error(
        "contact state: field `{field}`: history for ({a}, {b}) is not a candidate of the \
         rebuilt neighbour list (inconsistent checkpoint)"
    )]
    StateHistory {
        /// Which part of the state.
        field: &'static str,
        /// First key (sphere id).
        a: u64,
        /// Second key (sphere id, or wall index for wall histories).
        b: u64,
    },
}

/// Tangential history of a sphere–sphere pair, keyed by ordered ids (`i < j`); the shear is
/// oriented as the history of sphere `i` against sphere `j`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PairHistoryRecord {
    /// Lower sphere id.
    pub i: SphereId,
    /// Higher sphere id.
    pub j: SphereId,
    /// History of `i` against `j`.
    pub history: TangentialHistory,
}

/// Tangential history of a sphere–wall feature contact, keyed by `(sphere, wall, feature)`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct WallHistoryRecord {
    /// Sphere id.
    pub sphere: SphereId,
    /// Wall index in the model's [`Geometry`](geometry::Geometry).
    pub wall: u32,
    /// Feature id within the wall ([`SurfaceContact::feature`](geometry::SurfaceContact::feature)).
    pub feature: u32,
    /// History of the sphere against the wall.
    pub history: TangentialHistory,
}

/// Complete restartable state of a [`ContactModel`](super::ContactModel) (histories and
/// neighbour-list reference).
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ContactState {
    /// Sphere ids and centre positions at the last neighbour-list build, in storage order then.
    pub reference: Vec<(SphereId, DVec3)>,
    /// Non-zero pair histories, sorted by `(i, j)`.
    pub pairs: Vec<PairHistoryRecord>,
    /// Non-zero wall histories, sorted by `(sphere, wall, feature)`.
    pub walls: Vec<WallHistoryRecord>,
}

/// History of one touching wall feature (per sphere–wall candidate).
#[derive(Debug, Clone, Copy, PartialEq)]
pub(super) struct FeatureHistory {
    pub(super) feature: u32,
    pub(super) history: TangentialHistory,
}

/// Instruction set of the pair pass ([`ContactModel::set_simd`](super::ContactModel::set_simd));
/// the results are the same bits at every level (Rust contracts no multiply–add into an FMA on its
/// own).
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize)]
pub enum SimdLevel {
    /// The widest instruction set the CPU has, chosen at run time (pulp's dispatch: AVX2 on
    /// x86-64-v3 machines).
    #[default]
    Auto,
    /// The compilation target's baseline only (SSE2 on x86-64): the path of a CPU without AVX2.
    Baseline,
}
