//! The solid mask shared by the solver and the immersed boundary: the kinds a velocity face
//! can have, the signed-distance description of solid geometry and the wall-distance
//! fraction of the Dirichlet closures. Plain data and pure functions, below [`crate::ib`] and
//! [`crate::solver`] (which re-exports [`SignedDistance`] and [`SdfFn`]).

use glam::DVec3;

/// Face kind: an unknown of both the momentum and the projection step.
pub(crate) const UNKNOWN: u8 = 0;
/// Face kind: normal velocity fixed by a box-face condition (wall, inflow).
pub(crate) const BC_FIXED: u8 = 1;
/// Face kind: inside a static solid wall (velocity 0, no flux).
pub(crate) const SOLID: u8 = 2;
/// Face kind: inside an immersed body (velocity imposed in the momentum step, projected).
pub(crate) const IB: u8 = 3;

/// Smallest wall-distance fraction θ used in the Dirichlet closures (Gibou et al. 2002).
pub(crate) const THETA_MIN: f64 = 1e-3;

/// A signed-distance description of solid geometry: > 0 in the fluid, < 0 in the solid.
pub trait SignedDistance: Send + Sync {
    /// Signed distance (m) at `p`.
    fn signed_distance(&self, p: DVec3) -> f64;
}

impl SignedDistance for geometry::Geometry {
    fn signed_distance(&self, p: DVec3) -> f64 {
        geometry::Geometry::signed_distance(self, p)
    }
}

impl SignedDistance for geometry::Shape {
    fn signed_distance(&self, p: DVec3) -> f64 {
        geometry::Shape::signed_distance(self, p)
    }
}

/// Wraps a closure as a [`SignedDistance`].
pub struct SdfFn<F>(pub F);

impl<F: Fn(DVec3) -> f64 + Send + Sync> SignedDistance for SdfFn<F> {
    fn signed_distance(&self, p: DVec3) -> f64 {
        (self.0)(p)
    }
}

/// Refines the fraction θ ∈ (0, 1] along `a → b` where `sdf` crosses zero (`sdf(a) > 0 ≥
/// sdf(b)`), by regula falsi from the linear estimate.
pub(crate) fn crossing_fraction(
    sdf: &dyn SignedDistance,
    a: DVec3,
    b: DVec3,
    fa: f64,
    fb: f64,
) -> f64 {
    let (mut lo, mut hi, mut flo, mut fhi) = (0.0f64, 1.0f64, fa, fb);
    let mut t = fa / (fa - fb);
    for _ in 0..4 {
        if !(t > lo && t < hi) {
            break;
        }
        let ft = sdf.signed_distance(a + t * (b - a));
        if ft.abs() < 1e-14 * (fa.abs() + fb.abs()) {
            break;
        }
        if ft > 0.0 {
            lo = t;
            flo = ft;
        } else {
            hi = t;
            fhi = ft;
        }
        t = lo + (hi - lo) * flo / (flo - fhi);
    }
    t.clamp(THETA_MIN, 1.0)
}
