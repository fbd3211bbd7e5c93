//! rodflow's benchmark systems, kept out of the solvers' public API: plain functions that
//! build the cases and return figures, shared by the criterion benches of the solver crates
//! (`crates/*/benches`, through a dev-dependency) and `cargo xtask bench dem|fluid`.
//!
//! * [`dem`] — the LIGGGHTS anchor deck (8000 Hertz spheres settling in an open box), 1000
//!   rods × 20 bonded spheres, neighbour-list builds at growing N; sphere-steps per second.
//! * [`fluid`] — the OpenFOAM cavity anchor (3D lid-driven cavity, 64³) and the microchannel
//!   run to steady state; cell-steps per second, memory, iterations, continuity error.
//!
//! A new benchmark system goes here, in the module of its solver; the bench that times it
//! goes in that solver's `benches/`.
//!
//! ```
//! use bench_cases::dem;
//! // The anchor deck's insertion is deterministic (fixed seed) and stays inside the box.
//! let s = dem::deck_spheres(100);
//! assert_eq!(s.len(), 100);
//! assert!(s.position.iter().all(|x| x.z > 0.0 && x.x < 0.1 && x.y < 0.1));
//! ```

pub mod dem;
pub mod fluid;
