//! Validation cases of REFERENCES.md §C (fluid-ib) as [`Check`] rows (asserted by
//! `tests/fluid.rs`, tabulated by `cargo xtask validate` through [`all`]).
//!
//! Each public `cN_*` function runs the case at its reference resolution; the `*_at`
//! variants take the resolution so the default test suite can run a reduced size with a
//! stated tolerance where the full one is too slow for it.
//!
//! One file per case, like [`crate::cross`]: [`duct`] (C1), [`cavity`] (C2), [`cylinder`]
//! (C3), [`periodic_array`] (C4), [`rotation`] (C5), [`wall`] (C6), [`taylor_green`] (C7),
//! [`ib_smoothness`] and [`pair`] (the touching sphere pair); the closed-form references
//! and shared helpers are in [`common`]. Every case is re-exported here.

// As in fluid-ib: stencil-style loops index several arrays with the same index; NaN-aware
// negated comparisons (`!(x <= tol)`) are deliberate so that a NaN fails the check.
#![allow(clippy::needless_range_loop, clippy::neg_cmp_op_on_partial_ord)]

pub mod cavity;
pub mod common;
pub mod cylinder;
pub mod duct;
pub mod ib_smoothness;
pub mod pair;
pub mod periodic_array;
pub mod rotation;
pub mod taylor_green;
pub mod wall;

pub use cavity::{CavityResult, GHIA_U, GHIA_V, c2_cavity, c2_cavity_at, c2_cavity_checks};
pub use common::{blake_sphere_far_field, blake_velocity, faxen_factor, stokes_sphere_far_field};
pub use cylinder::{CylinderResult, c3_cylinder, c3_cylinder_at, c3_cylinder_checks};
pub use duct::{DuctCase, DuctResult, c1_duct, c1_duct_at, c1_duct_case};
pub use ib_smoothness::{smoothness, smoothness_moving, smoothness_offsets_at};
pub use pair::{touching_pair, touching_pair_at};
pub use periodic_array::{ArrayResult, ZICK_HOMSY, c4_periodic_array, c4_periodic_array_at};
pub use rotation::{RotationResult, c5_rotating_sphere, c5_rotating_sphere_at};
pub use taylor_green::{TaylorGreenResult, c7_taylor_green, c7_taylor_green_at};
pub use wall::{WallDragResult, c6_wall_drag, c6_wall_drag_at};

use crate::Check;

/// Every fluid validation case at its reference resolution (for `cargo xtask validate`).
pub fn all() -> Vec<Check> {
    let mut v = c1_duct();
    v.extend(c2_cavity());
    v.extend(c3_cylinder());
    v.extend(c4_periodic_array());
    v.extend(c5_rotating_sphere());
    v.extend(c6_wall_drag());
    v.extend(smoothness());
    v.extend(touching_pair());
    v.extend(c7_taylor_green());
    v
}
