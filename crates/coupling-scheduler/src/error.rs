//! The coupler's error type: every variant names the criterion or field, the value and the
//! limit, and mid-run failures name the coupling step and the simulated time.

use thiserror::Error;

/// Errors of the coupled loop and its set-up.
#[derive(Debug, Error)]
pub enum CouplingError {
    /// A parameter of the coupler is out of range.
    #[error("invalid coupling parameter {field} = {value}: {reason}")]
    InvalidParameter {
        /// Field path, e.g. `coupling.dt_max`.
        field: String,
        /// The value as given.
        value: String,
        /// Why it is rejected.
        reason: String,
    },
    /// The strict scheme's coupling interval violates a stability criterion (eqs 12–14) and
    /// the scenario did not accept it.
    #[error(
        "coupling interval {interval:.3e} s violates {criterion} (limit {limit:.3e} s, set by sphere id {sphere}); \
         reduce the interval, use the large-interval scheme, or set accept_violation"
    )]
    CriterionViolated {
        /// The criterion (equation) violated.
        criterion: &'static str,
        /// The interval asked for (s).
        interval: f64,
        /// The criterion's limit (s).
        limit: f64,
        /// The sphere that sets the limit.
        sphere: u64,
    },
    /// The large-interval scheme's own stability bound is violated: a sphere's velocity
    /// change alternated in sign and grew over [`crate::coupler::BOUND_STREAK`] intervals.
    #[error(
        "large-interval scheme unstable for sphere id {sphere} at coupling step {step}: its velocity \
         change alternated in sign and grew for {streak} intervals; measured/assumed resistance ratio \
         {ratio:.3} (the fixed-point factor |1 - ratio| must stay below 1, i.e. the ratio in (0, 2))"
    )]
    ResistanceBound {
        /// The sphere.
        sphere: u64,
        /// Coupling step (1-based) at which it was detected.
        step: u64,
        /// Consecutive intervals of alternating, growing velocity change.
        streak: u32,
        /// Measured (secant of the fluid's load against the sphere velocity between the last
        /// two intervals) over assumed self-resistance.
        ratio: f64,
    },
    /// The fluid solver failed.
    #[error("fluid solver failed at coupling step {step} (t = {time:.6e} s): {source}")]
    Fluid {
        /// Coupling step (1-based) that failed.
        step: u64,
        /// Simulated time at the start of that step (s).
        time: f64,
        /// The fluid's error.
        #[source]
        source: fluid_ib::FluidError,
    },
    /// The particle system failed.
    #[error("particle system failed at coupling step {step} (t = {time:.6e} s): {source}")]
    Particles {
        /// Coupling step (1-based) that failed.
        step: u64,
        /// Simulated time at the start of that step (s).
        time: f64,
        /// The DEM's error.
        #[source]
        source: dem_bonds::DemError,
    },
    /// A mock or foreign implementation of a side failed.
    #[error("{side} failed at coupling step {step} (t = {time:.6e} s): {message}")]
    Side {
        /// Which side ("fluid" or "particles").
        side: &'static str,
        /// Coupling step (1-based).
        step: u64,
        /// Simulated time at the start of that step (s).
        time: f64,
        /// What went wrong.
        message: String,
    },
    /// A hydrodynamic load came back non-finite.
    #[error(
        "non-finite hydrodynamic load on sphere id {sphere} at coupling step {step} (t = {time:.6e} s)"
    )]
    NonFiniteLoad {
        /// The sphere.
        sphere: u64,
        /// Coupling step.
        step: u64,
        /// Simulated time (s).
        time: f64,
    },
}

/// Result with [`CouplingError`].
pub type Result<T, E = CouplingError> = std::result::Result<T, E>;
