//! Run output for rodflow (DESIGN §5): the data a run records ([`model`]), written as one MCAP
//! file per run with Foxglove well-known schemas, read back, and exported for ParaView.
//!
//! This crate has no physics: it stores what the solvers hand it, in SI units and `f64`.

pub mod model;
pub mod render;
pub mod vtk;

pub use model::{Event, FluidSlice, RodRecord, RodScalars, RunMetadata, SphereFrame, StaticScene};
