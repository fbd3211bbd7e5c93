//! Typed errors of the fluid solver: every variant names the offending field, its value and
//! the reason, so a scenario author can fix the input without reading the solver.

/// Everything that can go wrong when building or advancing a [`crate::FluidSolver`].
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum FluidError {
    /// A scalar input is out of its admissible range (zero / negative spacing, non-finite
    /// density, …).
    #[error("field `{field}` = {value}: {reason}")]
    InvalidParameter {
        /// Field name, e.g. `"grid.spacing"`.
        field: &'static str,
        /// The value as given.
        value: String,
        /// Why it is rejected.
        reason: &'static str,
    },
    /// The domain length along an axis is not an integer number of cells.
    #[error(
        "grid does not fit the domain along {axis}: length {length:e} m / spacing {spacing:e} m = {ratio} cells is not an integer"
    )]
    GridDoesNotFit {
        /// Axis name (`x`, `y`, `z`).
        axis: &'static str,
        /// Domain length along the axis (m).
        length: f64,
        /// Grid spacing (m).
        spacing: f64,
        /// The non-integer ratio.
        ratio: f64,
    },
    /// The boundary conditions cannot be satisfied together.
    #[error("inconsistent boundary conditions: {reason}")]
    InconsistentBoundaryConditions {
        /// What is inconsistent, naming the faces involved.
        reason: String,
    },
    /// A required builder field was not given.
    #[error("missing builder field `{field}`")]
    Missing {
        /// The field.
        field: &'static str,
    },
    /// A sphere is invalid (non-finite state, non-positive radius, too small for the grid).
    #[error("sphere {index}: field `{field}` = {value}: {reason}")]
    InvalidSphere {
        /// Index of the sphere in the slice passed to `advance`.
        index: usize,
        /// Field name.
        field: &'static str,
        /// The value as given.
        value: String,
        /// Why it is rejected.
        reason: &'static str,
    },
    /// A sphere overlaps a static wall (the wall geometry's signed distance at its centre is
    /// less than its radius by more than the contact overlap `ib::CONTACT_OVERLAP`).
    #[error(
        "sphere {index} at {centre:?} with radius {radius:e} m overlaps a static wall (distance to the wall {distance:e} m)"
    )]
    SphereOverlapsWall {
        /// Sphere index.
        index: usize,
        /// Sphere centre (m).
        centre: [f64; 3],
        /// Sphere radius (m).
        radius: f64,
        /// Signed distance of the centre to the wall geometry (m).
        distance: f64,
    },
    /// A sphere extends beyond a non-periodic face of the domain.
    #[error(
        "sphere {index} at {centre:?} with radius {radius:e} m leaves the domain through face {face}"
    )]
    SphereLeavesDomain {
        /// Sphere index.
        index: usize,
        /// Sphere centre (m).
        centre: [f64; 3],
        /// Sphere radius (m).
        radius: f64,
        /// The face it crosses.
        face: &'static str,
    },
    /// An iterative linear solve did not reach its tolerance, or a factorisation failed.
    #[error(
        "linear solve of the {system} system did not converge: {iterations} iterations, relative residual {residual:e} > tolerance {tolerance:e} ({solver})"
    )]
    LinearSolveNotConverged {
        /// Which system (`"u"`, `"v"`, `"w"`, `"pressure"`).
        system: &'static str,
        /// Solver name.
        solver: &'static str,
        /// Iterations performed.
        iterations: usize,
        /// Final relative residual.
        residual: f64,
        /// Requested tolerance.
        tolerance: f64,
    },
    /// The time step violates the advective CFL limit (eq 10).
    #[error(
        "time step {dt:e} s exceeds the advective limit: CFL = {cfl} > {limit} (eq 10); use stable_dt() = {stable_dt:e} s"
    )]
    CflViolated {
        /// Requested step (s).
        dt: f64,
        /// Resulting CFL number.
        cfl: f64,
        /// Allowed CFL number.
        limit: f64,
        /// The stable step (s).
        stable_dt: f64,
    },
    /// The solution became non-finite (reported instead of leaving NaN in the fields).
    #[error("non-finite value in the {field} field after step {step}; the step was rejected")]
    NonFinite {
        /// Field name.
        field: &'static str,
        /// Step number.
        step: u64,
    },
    /// A query point lies outside the domain or in the solid.
    #[error("query point {point:?} for `{query}`: {reason}")]
    InvalidQuery {
        /// Query name.
        query: &'static str,
        /// The point (m).
        point: [f64; 3],
        /// Why it is rejected.
        reason: &'static str,
    },
    /// A checkpoint does not belong to this solver (built from other inputs: grid, boundary
    /// conditions, fluid, numerics): names what differs and both values.
    #[error(
        "snapshot does not match the solver: `{field}`: solver has {solver}, snapshot has {snapshot}"
    )]
    SnapshotMismatch {
        /// What differs, e.g. `grid` or `u[0].len()`.
        field: String,
        /// The solver's value.
        solver: String,
        /// The snapshot's value.
        snapshot: String,
    },
}

/// Result alias for the fluid crate.
pub type Result<T> = std::result::Result<T, FluidError>;

/// Checks that `v` is finite and strictly positive, naming `field` otherwise.
pub(crate) fn positive(field: &'static str, v: f64) -> Result<f64> {
    if v.is_finite() && v > 0.0 {
        Ok(v)
    } else {
        Err(FluidError::InvalidParameter {
            field,
            value: format!("{v:e}"),
            reason: "must be finite and > 0",
        })
    }
}
