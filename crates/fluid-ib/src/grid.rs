//! The uniform Cartesian grid and the staggered (MAC, Harlow & Welch 1965) index layout.
//!
//! Cells `(i, j, k)` have centres `origin + (i + ½, j + ½, k + ½) h`. The velocity component
//! `c` lives on the faces normal to axis `c`: face `(i, j, k)` of component `c` sits at
//! `origin + h (i, j, k) + ½ h (1 − e_c)`. Along its own axis a component has `n_c + 1` faces
//! (the two boundary faces included) unless that axis is periodic, where face `n_c` is face
//! `0` and only `n_c` are stored. Arrays are x-fastest: `idx = i + m_x (j + m_y k)`.

use crate::error::{FluidError, Result, positive};
use glam::DVec3;
use serde::{Deserialize, Serialize};

/// One of the six faces of the domain box.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
pub enum BoxFace {
    /// The face `x = x_min`.
    XMin,
    /// The face `x = x_max`.
    XMax,
    /// The face `y = y_min`.
    YMin,
    /// The face `y = y_max`.
    YMax,
    /// The face `z = z_min`.
    ZMin,
    /// The face `z = z_max`.
    ZMax,
}

impl BoxFace {
    /// All six faces in the order used by [`crate::BoundaryConditions::faces`].
    pub const ALL: [BoxFace; 6] = [
        BoxFace::XMin,
        BoxFace::XMax,
        BoxFace::YMin,
        BoxFace::YMax,
        BoxFace::ZMin,
        BoxFace::ZMax,
    ];

    /// The face of `axis` (0 = x) on the low (`high = false`) or high side.
    pub fn of(axis: usize, high: bool) -> BoxFace {
        BoxFace::ALL[2 * axis + usize::from(high)]
    }

    /// Index 0..6 in [`BoxFace::ALL`].
    pub fn index(self) -> usize {
        self as usize
    }

    /// The axis normal to the face (0 = x).
    pub fn axis(self) -> usize {
        self.index() / 2
    }

    /// True for the `max` face of its axis.
    pub fn is_high(self) -> bool {
        self.index() % 2 == 1
    }

    /// Name used in messages (`"x_min"`, …).
    pub fn name(self) -> &'static str {
        ["x_min", "x_max", "y_min", "y_max", "z_min", "z_max"][self.index()]
    }
}

/// Name of axis `a` (`"x"`, `"y"`, `"z"`).
pub fn axis_name(a: usize) -> &'static str {
    ["x", "y", "z"][a]
}

/// A uniform Cartesian grid of `cells` cubes of edge `spacing` starting at `origin`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Grid {
    /// Lower corner of the domain (m).
    pub origin: DVec3,
    /// Number of cells along x, y, z.
    pub cells: [usize; 3],
    /// Cell edge length h (m).
    pub spacing: f64,
}

impl Grid {
    /// A grid from its lower corner, cell counts and spacing; rejects zero counts and
    /// non-positive or non-finite spacing.
    pub fn new(origin: DVec3, cells: [usize; 3], spacing: f64) -> Result<Self> {
        positive("grid.spacing", spacing)?;
        if !origin.is_finite() {
            return Err(FluidError::InvalidParameter {
                field: "grid.origin",
                value: format!("{origin:?}"),
                reason: "must be finite",
            });
        }
        for (a, &n) in cells.iter().enumerate() {
            if n == 0 {
                return Err(FluidError::InvalidParameter {
                    field: ["grid.cells.x", "grid.cells.y", "grid.cells.z"][a],
                    value: "0".into(),
                    reason: "need at least one cell along every axis",
                });
            }
        }
        let total = cells[0]
            .checked_mul(cells[1])
            .and_then(|v| v.checked_mul(cells[2]));
        if total.is_none_or(|t| t > u32::MAX as usize) {
            return Err(FluidError::InvalidParameter {
                field: "grid.cells",
                value: format!("{cells:?}"),
                reason: "more than 2^32 cells",
            });
        }
        Ok(Self {
            origin,
            cells,
            spacing,
        })
    }

    /// A grid covering the box `[min, max]` with spacing `h`; every edge must be an integer
    /// number of cells (relative tolerance 1e-9), otherwise [`FluidError::GridDoesNotFit`].
    pub fn fit(min: DVec3, max: DVec3, h: f64) -> Result<Self> {
        positive("grid.spacing", h)?;
        let mut cells = [0usize; 3];
        for a in 0..3 {
            let len = max[a] - min[a];
            if !(len.is_finite() && len > 0.0) {
                return Err(FluidError::InvalidParameter {
                    field: ["domain.x", "domain.y", "domain.z"][a],
                    value: format!("{len:e}"),
                    reason: "domain length must be finite and > 0",
                });
            }
            let ratio = len / h;
            let n = ratio.round();
            if n < 1.0 || (ratio - n).abs() > 1e-9 * ratio.max(1.0) {
                return Err(FluidError::GridDoesNotFit {
                    axis: axis_name(a),
                    length: len,
                    spacing: h,
                    ratio,
                });
            }
            cells[a] = n as usize;
        }
        Self::new(min, cells, h)
    }

    /// Upper corner of the domain.
    pub fn max(&self) -> DVec3 {
        self.origin
            + self.spacing
                * DVec3::new(
                    self.cells[0] as f64,
                    self.cells[1] as f64,
                    self.cells[2] as f64,
                )
    }

    /// Domain edge lengths.
    pub fn lengths(&self) -> DVec3 {
        self.max() - self.origin
    }

    /// Number of cells.
    pub fn n_cells(&self) -> usize {
        self.cells.iter().product()
    }

    /// Centre of cell `(i, j, k)`.
    pub fn cell_centre(&self, i: usize, j: usize, k: usize) -> DVec3 {
        self.origin + self.spacing * DVec3::new(i as f64 + 0.5, j as f64 + 0.5, k as f64 + 0.5)
    }

    /// Cell volume h³.
    pub fn cell_volume(&self) -> f64 {
        self.spacing.powi(3)
    }
}

/// Dimensions and periodicity of one staggered component grid (or the cell grid).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Dims {
    /// Entries along x, y, z.
    pub n: [usize; 3],
    /// Wrap-around along x, y, z.
    pub periodic: [bool; 3],
}

impl Dims {
    /// Total number of entries.
    pub fn len(&self) -> usize {
        self.n[0] * self.n[1] * self.n[2]
    }

    /// True if there are no entries.
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// Linear index of `(i, j, k)`.
    #[inline(always)]
    pub fn idx(&self, i: usize, j: usize, k: usize) -> usize {
        i + self.n[0] * (j + self.n[1] * k)
    }

    /// `(i, j, k)` of a linear index.
    #[inline(always)]
    pub fn ijk(&self, idx: usize) -> [usize; 3] {
        let i = idx % self.n[0];
        let r = idx / self.n[0];
        [i, r % self.n[1], r / self.n[1]]
    }

    /// Linear stride of axis `d`.
    #[inline(always)]
    pub fn stride(&self, d: usize) -> usize {
        match d {
            0 => 1,
            1 => self.n[0],
            _ => self.n[0] * self.n[1],
        }
    }

    /// The neighbour of `ijk` one step along `d` (`up` = +), wrapping on periodic axes;
    /// `None` if it falls off a non-periodic end.
    #[inline]
    pub fn neighbour(&self, ijk: [usize; 3], d: usize, up: bool) -> Option<[usize; 3]> {
        let mut o = ijk;
        let n = self.n[d];
        if up {
            if ijk[d] + 1 < n {
                o[d] += 1;
            } else if self.periodic[d] {
                o[d] = 0;
            } else {
                return None;
            }
        } else if ijk[d] > 0 {
            o[d] -= 1;
        } else if self.periodic[d] {
            o[d] = n - 1;
        } else {
            return None;
        }
        Some(o)
    }
}

/// Staggered layout of a grid with given periodicity: the cell grid and the three face grids.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Layout {
    /// The grid.
    pub grid: Grid,
    /// Periodic axes.
    pub periodic: [bool; 3],
}

impl Layout {
    /// Cell-centred (pressure) dimensions.
    pub fn cells(&self) -> Dims {
        Dims {
            n: self.grid.cells,
            periodic: self.periodic,
        }
    }

    /// Dimensions of velocity component `c`.
    pub fn faces(&self, c: usize) -> Dims {
        let mut n = self.grid.cells;
        if !self.periodic[c] {
            n[c] += 1;
        }
        Dims {
            n,
            periodic: self.periodic,
        }
    }

    /// Position of face `ijk` of component `c`.
    #[inline]
    pub fn face_pos(&self, c: usize, ijk: [usize; 3]) -> DVec3 {
        let h = self.grid.spacing;
        let mut p = [0.0; 3];
        for d in 0..3 {
            p[d] = self.grid.origin[d] + h * (ijk[d] as f64 + if d == c { 0.0 } else { 0.5 });
        }
        DVec3::from_array(p)
    }

    /// True if face `ijk` of component `c` lies on a non-periodic domain boundary; returns
    /// which box face.
    #[inline]
    pub fn boundary_face(&self, c: usize, ijk: [usize; 3]) -> Option<BoxFace> {
        if self.periodic[c] {
            return None;
        }
        if ijk[c] == 0 {
            Some(BoxFace::of(c, false))
        } else if ijk[c] == self.grid.cells[c] {
            Some(BoxFace::of(c, true))
        } else {
            None
        }
    }

    /// Minimum-image displacement `a − b` on periodic axes.
    #[inline]
    pub fn min_image(&self, a: DVec3, b: DVec3) -> DVec3 {
        let mut d = a - b;
        let l = self.grid.lengths();
        for ax in 0..3 {
            if self.periodic[ax] {
                d[ax] -= l[ax] * (d[ax] / l[ax]).round();
            }
        }
        d
    }
}

/// The cells on the low and high side of face `ijk` of component `c` (`None` outside).
#[inline]
pub(crate) fn face_cells(
    layout: &Layout,
    c: usize,
    ijk: [usize; 3],
) -> (Option<usize>, Option<usize>) {
    let cd = layout.cells();
    let n = layout.grid.cells[c];
    let mut lo = ijk;
    let mut hi = ijk;
    let l = if ijk[c] > 0 {
        lo[c] -= 1;
        Some(cd.idx(lo[0], lo[1], lo[2]))
    } else if layout.periodic[c] {
        lo[c] = n - 1;
        Some(cd.idx(lo[0], lo[1], lo[2]))
    } else {
        None
    };
    let r = if ijk[c] < n {
        hi[c] = ijk[c];
        Some(cd.idx(hi[0], hi[1], hi[2]))
    } else {
        None
    };
    (l, r)
}
