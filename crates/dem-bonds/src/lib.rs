//! Bonded-sphere DEM for flexible rods (seed eqs 5–9 and 11; DESIGN §3).
//!
//! A rod is a chain of N spheres of radius r_p at spacing l_b = 2 r_p joined by elastic bonds
//! (Guo et al. 2013, Schramm et al. 2019): normal and shear forces, bending and torsion
//! moments, with damping (eqs 5–8) and optional stress breakage. Spheres also feel Hertz
//! contacts with each other and with static walls (eq 9, [`contacts`], after
//! `contact_hertz`), external per-sphere loads (the fluid's, eq 4) and gravity. Motion is
//! integrated with velocity Verlet for translation and rotation.
//!
//! * [`system::DemSystem`] — the system: built from a [`system::DemConfig`], a material table
//!   ([`material::RodMaterial`]), rods ([`rod::RodSpec`]) and free spheres; `step`, `advance`,
//!   `set_external_loads`, `energy`, `stable_dt`; module docs describe one step.
//! * [`bonds`] — the bond law and its conventions (total normal force, incremental shear and
//!   moments carried with the bond's rigid rotation, lever-arm torques that conserve angular
//!   momentum exactly, reduced-mass damping).
//! * [`timestep`] — eq 11 at 15 %, Guo's damped-bond criterion (REFERENCES B6) and its
//!   shear–bending and torsion analogues; a Δt above the limit is a
//!   [`error::DemError::TimeStepTooLarge`] unless the config overrides.
//! * [`error`] — typed errors naming field and value; [`error::DemError::Unstable`] names the
//!   step, sphere and dominant force channel of a blow-up.
//! * [`spheres`] — structure-of-arrays storage with stable ids.
//!
//! Results are bitwise identical for any number of rayon threads and any storage order of the
//! spheres (each per-sphere sum runs in an order fixed by ids).
//!
//! # Example: a cantilever rod, stepped alone
//!
//! ```
//! use dem_bonds::{Centreline, DemConfig, DemSystem, RodMaterial, RodSpec, estimate_time_step};
//! use glam::DVec3;
//!
//! let contact = contact_hertz::Material {
//!     youngs_modulus: 1e8, poisson_ratio: 0.3, restitution: 0.5, friction: 0.3, rolling_friction: 0.0,
//! };
//! let material = RodMaterial {
//!     bond_youngs_modulus: 1e9, poisson_ratio: 0.3, density: 1100.0, bond_damping: 0.5,
//!     contact, breakage: None,
//! };
//! // 10 spheres of r = 1 µm along x, the first one clamped.
//! let rod = RodSpec {
//!     material: 0,
//!     radius: 1e-6,
//!     centreline: Centreline::Straight { start: DVec3::ZERO, direction: DVec3::X, spheres: 10 },
//!     velocity: DVec3::ZERO,
//!     angular_velocity: DVec3::ZERO,
//!     clamped: vec![0],
//! };
//! let report = estimate_time_step(&[material], std::slice::from_ref(&rod), &[])?;
//! println!("dt limit {:e} s ({})", report.limit, report.limiting);
//! let config = DemConfig {
//!     domain_min: DVec3::splat(-1e-4),
//!     domain_max: DVec3::splat(1e-4),
//!     gravity: DVec3::ZERO,
//!     dt: 0.9 * report.limit,
//!     allow_unstable_dt: false,
//!     skin: 0.4e-6,
//!     walls: Default::default(),
//!     wall_material: contact,
//!     contacts: true,
//!     max_speed: None,
//!     pair_history: Default::default(),
//! };
//! let mut sys = DemSystem::new(config, vec![material], &[rod], &[])?;
//! // A transverse tip load, held while the rod settles.
//! let mut force = vec![DVec3::ZERO; 10];
//! force[9] = DVec3::new(0.0, 1e-9, 0.0);
//! sys.set_external_loads(&force, &vec![DVec3::ZERO; 10])?;
//! sys.advance(2000)?;
//! let tip = sys.spheres().position[9];
//! assert!(tip.y > 0.0 && tip.y.is_finite());
//! assert_eq!(sys.bonds().len(), 9);
//! # Ok::<(), dem_bonds::DemError>(())
//! ```

pub mod bonds;
pub mod contacts;
mod drag;
pub mod error;
pub mod material;
pub mod neighbor;
mod par;
pub mod rod;
pub mod spheres;
pub mod system;
pub mod timestep;

pub use bonds::{Bond, BondLoads, BondParams, BondState};
pub use contacts::PairHistory;
pub use error::{DemError, ForceChannel, Owner};
pub use material::{BondBreakage, RodMaterial};
pub use rod::{Centreline, FreeSphereSpec, RodSpec};
pub use spheres::{Fixity, SphereId, Spheres};
pub use system::{
    BondSnapshot, DemConfig, DemSnapshot, DemSystem, EnergyReport, RodInfo, SphereSnapshot,
    StepStats, estimate_time_step, estimate_time_step_with,
};
pub use timestep::{Criterion, CriterionLimit, TimeStepReport};
