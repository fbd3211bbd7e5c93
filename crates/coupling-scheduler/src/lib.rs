//! Resolved CFD-DEM coupling for rodflow (seed eqs 3, 4, 9–14; DESIGN §1, §2, §5): the narrow
//! traits joining a fluid and a particle system ([`FluidSide`], [`ParticleSide`]: kinematics
//! in, loads out, stable steps), adapters for `fluid-ib` and `dem-bonds`
//! ([`adapters::FluidIbSide`], [`adapters::DemSide`]), time-step selection and the stability
//! criteria of eqs 10–14 ([`schedule`]), and the coupled loop ([`Coupler`]) with two schemes:
//!
//! * [`Scheme::Strict`] (the seed's): the fluid's loads held constant over the DEM substeps,
//!   the coupling interval within eqs 12–14 — CI ≤ τ_p for the Stokes drag coefficient;
//! * [`Scheme::LargeInterval`] (the default): the loads linearised in each sphere's own
//!   velocity, `F(v) = F_n − C (v − v_n)`, `T(ω) = T_n − C_ω (ω − ω_n)`, with the linear part
//!   integrated exactly inside the DEM's kicks, so the interval can be the fluid's CFL step,
//!   many τ_p (derivation and stability bound: `docs/coupling.md`).
//!
//! The coupler reaches into neither solver: spheres are addressed by id.
//!
//! The crate also owns runs: the scenario schema ([`scenario`]: RON, every error with its field
//! path and line:column), the coupled sections and their builder ([`setup`]) and the runner
//! ([`runner`]: DEM-only or coupled, a callback per sample, the summary), so a program can load
//! and run a scenario without the command line.
//!
//! ```
//! use coupling_scheduler::mock::{PointParticles, StokesFluid};
//! use coupling_scheduler::{Coupler, CouplerConfig, FluidStep, ResistanceModel, Scheme, SphereState};
//! use glam::DVec3;
//! // A 2 µm sphere (ρ_p = 2000) in water flowing at 1 mm/s, Stokes drag: τ_p ≈ 0.44 µs.
//! let a = 1e-6;
//! let m = 2000.0 * 4.0 / 3.0 * std::f64::consts::PI * a * a * a;
//! let sphere = SphereState { id: 0, position: DVec3::ZERO, velocity: DVec3::ZERO,
//!                            omega: DVec3::ZERO, radius: a, mass: m };
//! let fluid = StokesFluid::new(1000.0, 1e-3, DVec3::new(1e-3, 0.0, 0.0), 1e-4);
//! let particles = PointParticles::new(vec![sphere], DVec3::ZERO, 1e-8);
//! let config = CouplerConfig {
//!     scheme: Scheme::LargeInterval { resistance: ResistanceModel::Stokes },
//!     fluid_step: FluidStep::Adaptive { dt_max: f64::INFINITY },
//!     lubrication: None,
//! };
//! let mut c = Coupler::new(fluid, particles, config).unwrap();
//! assert!(c.table().ci_over_tau > 100.0); // one coupling interval is > 100 τ_p …
//! c.step().unwrap();
//! // … and the sphere moves with the flow after it, as the exact solution does.
//! let v = c.spheres()[0].velocity.x;
//! assert!((v - 1e-3).abs() < 1e-12, "v = {v}");
//! ```

pub mod adapters;
pub mod checkpoint;
pub mod coupler;
pub mod error;
pub mod interface;
pub mod lubrication;
pub mod mock;
pub mod resistance;
pub mod runner;
pub mod scenario;
pub mod schedule;
pub mod setup;

pub use coupler::{
    BoundWatch, Coupler, CouplerConfig, CouplerSnapshot, FluidStep, ResistanceModel, Scheme,
    StepReport,
};
pub use error::{CouplingError, Result};
pub use interface::{
    FluidSide, LinearisedLoad, Load, ParticleSide, Resistance, SideError, SphereState,
};
pub use lubrication::Lubrication;
pub use runner::{Run, Sample, Summary, run_scenario};
pub use scenario::{Loaded, Scenario, ScenarioError};
pub use schedule::{Limit, TimeStepTable};
