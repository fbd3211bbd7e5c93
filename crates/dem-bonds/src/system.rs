//! The DEM system: spheres, bonds, contacts and the velocity-Verlet integrator (seed eq 9,
//! DESIGN §3).
//!
//! # Step
//!
//! One [`DemSystem::step`] of length Δt (velocity Verlet, translation and rotation):
//!
//! 1. half kick `v += F/m Δt/2`, `ω += T/I Δt/2` (isotropic inertia `(2/5) m r²`; held degrees
//!    of freedom keep their velocity), drift `x += v Δt`, orientation `q ← exp(ω Δt) q`
//!    (the rotation by the half-step ω, its Taylor series for small angles, renormalised);
//! 2. forces at `x(t+Δt)` with the half-step velocities: bonds (each bond independently,
//!    [`crate::bonds::evaluate`], increments over Δt), gathered per sphere in bond order; then
//!    contacts (`ContactModel::accumulate`); then the external loads and gravity
//!    (`F_b = m g`), summed per sphere in that fixed order;
//! 3. second half kick with the new forces;
//! 4. stability check: every position, velocity and angular velocity finite and every speed
//!    `|v|` and `|ω| r_p` below the bound (`max_speed`, default `0.5 r_min/Δt`: a sphere that
//!    moves half its radius per step resolves no contact); otherwise
//!    [`DemError::Unstable`](crate::DemError::Unstable) names the sphere and its dominant force
//!    channel.
//!
//! External loads are held constant over a step: [`DemSystem::set_external_loads`] updates
//! the stored total force at once, so both half kicks of the next step use the new loads.
//! An implicit linear drag ([`DemSystem::set_external_drag`]) turns each half kick into the
//! exact solution of `m dv/dt = F − c v` over Δt/2 with `F` held, `v ← e v + φ F`
//! (`e = exp(−cΔt/2m)`, `φ = (1 − e)/c`): a fluid load linearised in the sphere velocity
//! stays stable however small the particle response time `m/c` is against Δt. The drag may
//! have an anisotropic translational part ([`DemSystem::set_external_drag_tensor`], a normal
//! lubrication resistance): the kick is then the matrix exponential `v ← E v + Φ F`.
//!
//! # Storage order
//!
//! With contacts on, the sphere storage is re-sorted into the neighbour list's cell order at
//! construction and at every list rebuild (as LAMMPS' and LIGGGHTS' `atom_modify sort`), so a block
//! of storage is a block of space and each thread's sweeps touch their own memory. The storage
//! index of a sphere therefore changes during [`DemSystem::step`]; address spheres by id
//! ([`DemSystem::index_of`], [`Spheres::id`](crate::Spheres::id)). Between calls,
//! [`DemSystem::spheres`], [`DemSystem::contact_forces`] and the arrays of
//! [`DemSystem::set_external_loads`] share one order. Without contacts the storage keeps the
//! construction order (rods, then free spheres).
//!
//! # Parallel step
//!
//! Systems of at least 2048 spheres are split into one block per rayon thread, and a step runs
//! as three parallel regions: (1) half kick, drift, orientation and the contact rows with the
//! rebuild test; (2) bond loads and the contacts' boundary layers (`crate::contacts`);
//! (3) per block the contact sums, bond sums, totals, second half kick and stability screen.
//! Each region ends on all threads together (a finished task spins while another is still
//! running), so the pool's workers do not fall asleep between regions; waking a sleeping worker
//! costs about 0.1 ms on the 2-vCPU machine the benchmarks ran on, more than a block's work.
//!
//! # Determinism
//!
//! Each loop computes per element (bond, or sphere) from the previous stage's arrays and
//! sums per sphere in a fixed order (bonds sorted by id pair; the contact model orders its
//! neighbour list by id), so results are bitwise equal for 1 and N rayon threads and
//! independent of the storage order of the spheres ([`DemSystem::reorder`]; tested with
//! contacts in `tests/system_determinism.rs`).

// One concern a module, each using only the ones above it in this list: plain data and the
// config check (`types`), the state (`state`), integration pieces (`integrate`), neighbour
// rebuild and storage order (`neighbors`), energies and diagnosis (`diagnostics`), the step
// (`step`), access and inputs (`access`), set-up (`setup`), checkpoints (`snapshot`).
mod access;
mod diagnostics;
mod integrate;
mod neighbors;
mod setup;
mod snapshot;
mod state;
mod step;
mod types;

pub use setup::{estimate_time_step, estimate_time_step_with};
pub use snapshot::{BondSnapshot, DemSnapshot, SphereSnapshot};
pub use state::DemSystem;
pub use types::{DemConfig, EnergyReport, RodInfo, StepStats};
