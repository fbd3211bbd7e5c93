//! Performance cases of issue #3 as plain functions returning figures, shared by fluid-ib's
//! criterion benches (`crates/fluid-ib/benches/`), the smoke tests `tests/fluid.rs` and
//! `cargo xtask bench fluid`.
//!
//! * [`run_cavity3d`]: the OpenFOAM anchor `anchors/openfoam/cavity3d` (DESIGN §6) — 3D
//!   lid-driven cavity, cube of edge 0.1 m, ν = 0.01 m²/s, lid `(1, 0, 0)` on `y = max`,
//!   Re = 10, Δt = 1 ms, 100 steps — on a rayon pool of a given size: cell-steps per second,
//!   memory per cell, solver iterations and the continuity error after the projection.
//! * [`cavity3d_vs_icofoam`]: centreline velocity profiles at t = 0.1 s against icoFoam's
//!   `0.1/U` ([`read_foam_vector_field`]), max |Δ| / U_lid ≤ 1 % (issue #3).
//! * [`read_icofoam_log`]: icoFoam's own figures (CPU time, iterations, continuity error)
//!   from its log, for the ratio at equal footing (CPU time: little affected by other load).
//! * [`run_microchannel`]: a 20 µm × 40 µm duct at h = 0.5 µm driven by a pressure drop or a
//!   body force, run to steady state (flow rate changing by < 1e-4 per step) with the
//!   implicit viscous step at large Δt; flow rate against the series solution
//!   (REFERENCES.md C1, [`fluid_ib::duct_flow_rate`]).
//!
//! Pressure tolerance. Ours ([`fluid_ib::SolverOptions::pressure_tolerance`]) bounds the
//! Euclidean residual of the pressure-increment equation relative to its right-hand side,
//! `‖b − Aδp‖₂ ≤ tol ‖b‖₂`. OpenFOAM's PCG `tolerance` bounds the *normalised* residual
//! `Σ|b − Ap| / (Σ|Ap − A p̄| + Σ|b − A p̄|)` of the full-pressure equation (`p̄` the mean of
//! the initial guess; for a pure-Neumann Laplacian `A p̄ = 0`, so the denominator is
//! `≈ 2 Σ|b|`). The two right-hand sides differ (increment vs full pressure), so the
//! comparable outcome is the continuity error left after the projection, which both codes
//! report in the same form: [`CavityFigures::continuity_error`] is icoFoam's
//! "time step continuity errors : sum local" (`Δt · ⟨|∇·u|⟩_V`).
//!
//! Files: `common` (the error type, thread pools, process figures, the continuity error),
//! `foam` (OpenFOAM field and log readers), `cavity`, `channel` (the microchannel) and
//! `pore`, one case a file; every item is re-exported here.

// As in fluid-ib: stencil-style loops index several arrays with the same index; NaN-aware
// negated comparisons (`!(x <= tol)`) are deliberate so that a NaN fails the check.
#![allow(clippy::needless_range_loop, clippy::neg_cmp_op_on_partial_ord)]

mod cavity;
mod channel;
mod common;
mod foam;
mod pore;

pub use cavity::{
    CAVITY_LENGTH, CAVITY_NU, CavityConfig, CavityFigures, CentrelineProfiles, LID_SPEED,
    cavity3d_solver, cavity3d_vs_icofoam, centreline_profiles, compare_profiles, run_cavity3d,
};
pub use channel::{
    ChannelDrive, MicrochannelConfig, MicrochannelFigures, microchannel_checks,
    microchannel_solver, run_microchannel,
};
pub use common::{BenchError, in_pool, mean_abs_divergence, process_cpu_seconds, resident_bytes};
pub use foam::{
    IcoFoamLog, parse_foam_vector_field, parse_icofoam_log, read_foam_vector_field,
    read_icofoam_log,
};
pub use pore::{PoreConfig, PoreFigures, pore_solver, run_pore};
