//! Packing (module docs of `contacts`, step 2): the kinematics of every sphere gathered into
//! one row per slot, by the model itself ([`pack_rows`]) or by the caller's own sweep when its
//! storage is in slot order ([`PackBlock`]).

use super::kernel;
use crate::neighbor::TopTwo;
use crate::spheres::Spheres;
use glam::DVec3;

/// One block of packed rows, filled by the caller's own sweep when its storage is in slot
/// order ([`ContactModel::pack_blocks`](super::ContactModel::pack_blocks)).
pub(crate) struct PackBlock<'a> {
    pub(super) rows: &'a mut [kernel::Row],
    pub(super) xr: &'a mut [kernel::Sphere4],
    pub(super) reference: &'a [DVec3],
    /// The block's two largest displacements from the reference positions so far.
    pub(super) top: TopTwo,
    pub(super) skin: f64,
}

impl PackBlock<'_> {
    /// Packs the sphere at block position `i` and notes its displacement from its reference
    /// position (for [`PackBlock::moved`]).
    #[inline(always)]
    #[allow(clippy::too_many_arguments)]
    pub(crate) fn set(&mut self, i: usize, x: DVec3, v: DVec3, w: DVec3, r: f64, m: f64, mat: u32) {
        self.xr[i] = kernel::Sphere4 { x, r };
        self.rows[i] = kernel::Row { x, v, w, r, m, mat };
        self.top.push((x - self.reference[i]).length_squared());
    }

    /// The two largest displacements of the block's packed spheres and the list's skin.
    pub(crate) fn moved(&self) -> (TopTwo, f64) {
        (self.top, self.skin)
    }
}

/// Packs the kinematics of the spheres `order[..]` (storage indices) into `rows`; returns true
/// when a mass differs from `mass0` (the masses at the last pair-constant update, by slot).
pub(super) fn pack_rows(
    rows: &mut [kernel::Row],
    xr: &mut [kernel::Sphere4],
    order: &[u32],
    mass0: &[f64],
    spheres: &Spheres,
) -> bool {
    let n = spheres.len();
    // Equal-length views: one bounds check per gathered sphere.
    let (x, v, w) = (
        &spheres.position[..n],
        &spheres.velocity[..n],
        &spheres.omega[..n],
    );
    let (r, m, mat) = (
        &spheres.radius[..n],
        &spheres.mass[..n],
        &spheres.material[..n],
    );
    let mut changed = false;
    for (((row, xr), &k), &m0) in rows.iter_mut().zip(xr.iter_mut()).zip(order).zip(mass0) {
        let k = k as usize;
        if k < n {
            *xr = kernel::Sphere4 { x: x[k], r: r[k] };
            *row = kernel::Row {
                x: x[k],
                v: v[k],
                w: w[k],
                r: r[k],
                m: m[k],
                mat: mat[k],
            };
            changed |= m[k].to_bits() != m0.to_bits();
        }
    }
    changed
}
