//! Bonded-sphere DEM for flexible rods (seed eqs 5–9 and 11; DESIGN §3).
//!
//! TODO(D1): crate docs + doctest.

pub mod bench_cases;
pub mod bonds;
pub mod contacts;
pub mod error;
pub mod material;
pub mod neighbor;
mod par;
pub mod rod;
pub mod spheres;
pub mod system;
pub mod timestep;
pub mod validation;

pub use bonds::{Bond, BondLoads, BondParams, BondState};
pub use error::{DemError, ForceChannel, Owner};
pub use material::{BondBreakage, RodMaterial};
pub use rod::{Centreline, FreeSphereSpec, RodSpec};
pub use spheres::{Fixity, SphereId, Spheres};
pub use system::{DemConfig, DemSystem, EnergyReport, RodInfo, StepStats, estimate_time_step};
pub use timestep::{Criterion, CriterionLimit, TimeStepReport};
