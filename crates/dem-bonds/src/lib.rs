//! Bonded-sphere DEM for flexible rods (seed eqs 5–9 and 11; DESIGN §3).
//!
//! TODO(D1): crate docs + doctest.

pub mod bonds;
pub mod contacts;
pub mod error;
pub mod material;
pub mod neighbor;
pub mod rod;
pub mod spheres;
pub mod system;
pub mod timestep;
