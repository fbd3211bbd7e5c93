//! Incompressible Navier–Stokes on a uniform Cartesian MAC grid with static solid walls and
//! immersed moving spheres — the fluid half of rodflow (seed eqs 1–4 and 10, DESIGN §4).
//!
//! * [`FluidSolver`]: eqs 1–2 by incremental pressure-correction projection (rotational form)
//!   with implicit viscosity (BDF2 or backward Euler) and explicit second-order advection;
//!   box-face boundary conditions ([`FaceBc`]: walls, moving walls, inflow profiles, given
//!   pressure, periodic); static walls from any [`SignedDistance`] (the shared
//!   [`geometry::Geometry`]); adaptive Δt from the CFL condition (eq 10).
//! * Immersed spheres ([`SphereKinematics`] in, [`HydroLoad`] out): the rigid velocity of
//!   eq 3 imposed with sub-cell wall-distance closures; force and torque of eq 4 from the
//!   discrete momentum balance, including the enclosed fluid's momentum change ([`ib`]).
//! * Linear solvers behind [`LinearSolver`]: faer sparse Cholesky (symbolic once, numeric
//!   refactorisation on change, reused workspace) and matrix-free geometric multigrid
//!   (stand-alone or as a CG preconditioner), chosen by size ([`SolverKind::Auto`]).
//!
//! Parallel kernels (rayon) are deterministic: reductions use fixed chunks and Gauss–Seidel
//! sweeps update planes in a fixed phase order, so results are bitwise identical for any
//! number of threads.
//!
//! ```
//! use fluid_ib::{BoundaryConditions, FaceBc, BoxFace, FluidProperties, FluidSolver, Grid, Numerics};
//! use glam::DVec3;
//! // Plane Couette flow between a fixed wall (y = 0) and a wall sliding at 1 mm/s (y = 1 mm),
//! // periodic in x and z: the steady profile is linear.
//! let grid = Grid::fit(DVec3::ZERO, DVec3::new(1e-3, 1e-3, 1e-4), 1e-4).unwrap();
//! let bc = BoundaryConditions::walls()
//!     .periodic(0)
//!     .periodic(2)
//!     .with(BoxFace::YMax, FaceBc::MovingWall { velocity: DVec3::new(1e-3, 0.0, 0.0) });
//! let mut fluid = FluidSolver::builder()
//!     .grid(grid)
//!     .fluid(FluidProperties::new(1000.0, 1e-6))
//!     .boundary_conditions(bc)
//!     .numerics(Numerics { advection: false, ..Numerics::default() })
//!     .build()
//!     .unwrap();
//! for _ in 0..8 {
//!     fluid.advance(10.0, &[]).unwrap(); // ν Δt / h² = 1000: a handful of steps to steady state
//! }
//! let u = fluid.velocity_at(DVec3::new(5e-4, 2.5e-4, 5e-5)).unwrap();
//! assert!((u.x - 2.5e-4).abs() < 1e-9, "u = {}", u.x);
//! // Flow rate through x = 0.5 mm: ½ U H W.
//! let q = fluid.flow_rate(0, 5e-4).unwrap();
//! assert!((q - 0.5 * 1e-3 * 1e-3 * 1e-4).abs() < 1e-15);
//! ```

// Stencil code indexes several arrays with the same index; NaN-aware negated comparisons
// (`!(x <= tol)`) are deliberate so that a NaN fails the check.
#![allow(clippy::needless_range_loop, clippy::neg_cmp_op_on_partial_ord)]

pub mod advection;
pub mod bc;
pub mod direct;
pub mod error;
pub mod grid;
pub mod ib;
pub mod linsolve;
mod mask;
pub mod solver;
pub mod stencil;

pub use bc::{BoundaryConditions, FaceBc, InflowProfile, duct_flow_rate, duct_velocity};
pub use error::{FluidError, Result};
pub use grid::{BoxFace, Grid};
pub use ib::{HydroLoad, IbSnapshot, SphereKinematics};
pub use linsolve::{LinearSolver, SolveStats, SolverKind, SolverOptions, VelocityTolerance};
pub use solver::{
    FluidBuilder, FluidProperties, FluidSnapshot, FluidSolver, Numerics, OuterCorrectors,
    PhaseSeconds, PressureUpdate, SdfFn, SignedDistance, StepStats, TimeScheme,
};
