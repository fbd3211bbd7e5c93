//! Run output for rodflow (DESIGN §5): the data a run records ([`model`]), written as one MCAP
//! file per run with Foxglove well-known schemas, read back, exported for ParaView ([`vtk`]:
//! VTK XML `.vtp` / `.vti` with inline base64 binary arrays and PVD time collections) and
//! drawn as a PNG picture of one frame ([`render`]).
//!
//! This crate has no physics: it stores what the solvers hand it, in SI units and `f64`.

pub mod model;
pub mod render;
pub mod vtk;

pub use model::{Event, FluidSlice, RodRecord, RodScalars, RunMetadata, SphereFrame, StaticScene};
