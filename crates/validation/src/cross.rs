//! Cross-crate end-to-end validation of rodflow's DEM: bonds (dem-bonds, seed eqs 5–8), Hertz
//! contacts (contact-hertz, eq 9), walls (geometry) and gravity together, each case compared
//! with a closed-form reference at a stated tolerance.
//!
//! Every case is a function returning [`Check`]s; the cross-crate tests of `rodflow-tests`
//! (`tests/tests/*.rs`) assert them with [`crate::assert_checks`] and [`all`] runs them all for
//! `cargo xtask validate`.
//!
//! * [`x1_rod_on_two_posts`] — simply supported beam on two cylindrical posts.
//! * [`x2_rod_dropped_on_a_plane`] — a tilted rod dropped on a plane rests on Hertz contacts.
//! * [`x3_propped_cantilever`] — a clamped rod propped on a block: the prop reaction.
//! * [`x4_rod_at_a_constriction`] — a rod thrown at a pore throat: stopped across, passes along.
//! * [`x5_determinism_across_threads`] — 2400 spheres, all wall shapes: 1 vs 2 threads bitwise.
//!
//! The closed-form helpers are in [`common`]. Measured values and run times are listed in
//! each case's module docs and printed by the tests (`cargo test -p rodflow-tests --
//! --nocapture`).
//!
//! # Example: one case, alone
//!
//! ```
//! // The propped cantilever (≈ 0.1 s optimised): the block's reaction against 3 q L/8.
//! let checks = validation::cross::x3_propped_cantilever();
//! for c in &checks {
//!     println!("{}", c.describe());
//! }
//! assert!(checks.iter().all(|c| c.pass()));
//! ```

pub mod common;
pub mod x1_beam;
pub mod x2_drop;
pub mod x3_propped;
pub mod x4_constriction;
pub mod x5_determinism;

pub use x1_beam::x1_rod_on_two_posts;
pub use x2_drop::x2_rod_dropped_on_a_plane;
pub use x3_propped::x3_propped_cantilever;
pub use x4_constriction::x4_rod_at_a_constriction;
pub use x5_determinism::x5_determinism_across_threads;

use crate::Check;

/// Every end-to-end case, in order.
pub fn all() -> Vec<Check> {
    let mut out = Vec::new();
    out.extend(x1_rod_on_two_posts());
    out.extend(x2_rod_dropped_on_a_plane());
    out.extend(x3_propped_cantilever());
    out.extend(x4_rod_at_a_constriction());
    out.extend(x5_determinism_across_threads());
    out
}
