//! The read-only view of a contact evaluation ([`Ctx`]): the packed sphere rows, the pair
//! constants and coefficients, the walls and the step, shared by the chunk pass, the wall pass
//! and the block tasks.

use super::kernel;
use contact_hertz::PairCoefficients;
use geometry::Wall;

/// Read-only view of everything a contact evaluation needs (sphere data in slot order).
#[derive(Clone, Copy)]
pub(super) struct Ctx<'a> {
    pub(super) rows: &'a [kernel::Row],
    pub(super) xr: &'a [kernel::Sphere4],
    pub(super) pair_const: &'a [kernel::PairConst],
    pub(super) coef: &'a [PairCoefficients],
    pub(super) wall_coef: &'a [PairCoefficients],
    pub(super) n_mat: usize,
    pub(super) walls: &'a [Wall],
    pub(super) dt: f64,
    /// Run the pair pass at [`SimdLevel::Baseline`].
    pub(super) baseline: bool,
}

impl Ctx<'_> {
    /// The kernel's view of the spheres.
    #[inline]
    pub(super) fn sphere_data(&self) -> kernel::SphereData<'_> {
        kernel::SphereData {
            rows: self.rows,
            coef: self.coef,
            n_mat: self.n_mat,
        }
    }
}
