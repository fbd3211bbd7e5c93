//! Loads and probes of [`FluidSolver`]: the immersed bodies' loads (eq 4), flow rates,
//! pressure and velocity at a point, kinetic energy.

use super::*;

impl FluidSolver {
    /// Hydrodynamic force and torque on each sphere of the last `advance` (eq 4), in the order
    /// given.
    pub fn loads(&self) -> &[HydroLoad] {
        self.ib.sphere_loads()
    }

    /// Hydrodynamic force and torque on each static immersed body (builder order), with names.
    pub fn immersed_loads(&self) -> Vec<(String, HydroLoad)> {
        self.ib.static_loads()
    }

    /// Volumetric flow rate (m³/s) in the `+axis` direction through the face plane nearest
    /// to `coordinate`.
    pub fn flow_rate(&self, axis: usize, coordinate: f64) -> Result<f64> {
        if axis > 2 || !coordinate.is_finite() {
            return Err(FluidError::InvalidQuery {
                query: "flow_rate",
                point: [coordinate; 3],
                reason: "axis must be 0, 1 or 2 and the coordinate finite",
            });
        }
        let g = self.layout.grid;
        let fd = self.layout.faces(axis);
        let s = ((coordinate - g.origin[axis]) / g.spacing).round();
        if s < 0.0 || s > g.cells[axis] as f64 {
            let mut pt = [0.0; 3];
            pt[axis] = coordinate;
            return Err(FluidError::InvalidQuery {
                query: "flow_rate",
                point: pt,
                reason: "plane outside the domain",
            });
        }
        let mut i = s as usize;
        if self.layout.periodic[axis] && i == g.cells[axis] {
            i = 0;
        }
        let h2 = g.spacing * g.spacing;
        let mut q = 0.0;
        let (a1, a2) = match axis {
            0 => (1, 2),
            1 => (0, 2),
            _ => (0, 1),
        };
        for b in 0..fd.n[a2] {
            for a in 0..fd.n[a1] {
                let mut ijk = [0; 3];
                ijk[axis] = i;
                ijk[a1] = a;
                ijk[a2] = b;
                q += self.u[axis][fd.idx(ijk[0], ijk[1], ijk[2])] * h2;
            }
        }
        Ok(q)
    }

    /// Signed distance to the nearest static wall or immersed body (> 0 in the fluid).
    fn solid_distance(&self, x: DVec3) -> f64 {
        let w = self
            .walls
            .as_ref()
            .map_or(f64::INFINITY, |w| w.signed_distance(x));
        w.min(self.ib.distance(&self.layout, x))
    }

    /// Pressure (Pa) at a point: trilinear interpolation of the cell-centre values when all
    /// eight neighbours are fluid, otherwise a weighted least-squares quadratic fit over the
    /// fluid cells within 3.2 cells (extrapolates to a wall or body surface).
    pub fn pressure_at(&self, x: DVec3) -> Result<f64> {
        let g = self.layout.grid;
        let h = g.spacing;
        let lo = g.origin;
        let hi = g.max();
        if !x.is_finite() || (0..3).any(|a| x[a] < lo[a] - 1e-12 * h || x[a] > hi[a] + 1e-12 * h) {
            return Err(FluidError::InvalidQuery {
                query: "pressure_at",
                point: x.to_array(),
                reason: "outside the domain",
            });
        }
        let cd = self.layout.cells();
        let s = (x - lo) / h - DVec3::splat(0.5);
        let base = [0, 1, 2].map(|a| s[a].floor() as i64);
        let cell_of = |ii: [i64; 3]| -> Option<usize> {
            let mut q = [0usize; 3];
            for a in 0..3 {
                let n = cd.n[a] as i64;
                let mut v = ii[a];
                if self.layout.periodic[a] {
                    v = v.rem_euclid(n);
                } else if v < 0 || v >= n {
                    return None;
                }
                q[a] = v as usize;
            }
            Some(cd.idx(q[0], q[1], q[2]))
        };
        let usable = |idx: usize| -> bool {
            let [i, j, k] = cd.ijk(idx);
            self.pst.active[idx] && self.solid_distance(g.cell_centre(i, j, k)) > 0.0
        };
        // Trilinear.
        let mut val = 0.0;
        let mut ok = true;
        for dz in 0..2 {
            for dy in 0..2 {
                for dx in 0..2 {
                    let ii = [base[0] + dx, base[1] + dy, base[2] + dz];
                    let mut wgt = 1.0;
                    for (a, d) in [dx, dy, dz].iter().enumerate() {
                        let f = s[a] - base[a] as f64;
                        let f = if cd.n[a] == 1 { 0.5 } else { f };
                        wgt *= if *d == 1 { f } else { 1.0 - f };
                    }
                    if wgt == 0.0 {
                        continue;
                    }
                    match cell_of(ii).filter(|&c| usable(c)) {
                        Some(c) => val += wgt * self.p[c],
                        None => ok = false,
                    }
                }
            }
        }
        if ok {
            return Ok(val);
        }
        // Weighted least-squares quadratic fit over usable cells within 3.2 cells.
        let dims: Vec<usize> = (0..3).filter(|&a| cd.n[a] > 1).collect();
        let nd = dims.len();
        let m = 1 + nd + nd * (nd + 1) / 2;
        let mut ata = [[0.0f64; 10]; 10];
        let mut atb = [0.0f64; 10];
        let mut count = 0;
        let r = 3i64;
        for dz in -r..=r + 1 {
            for dy in -r..=r + 1 {
                for dx in -r..=r + 1 {
                    let ii = [base[0] + dx, base[1] + dy, base[2] + dz];
                    let Some(c) = cell_of(ii) else { continue };
                    if !usable(c) {
                        continue;
                    }
                    let [i, j, k] = cd.ijk(c);
                    let xc = g.cell_centre(i, j, k);
                    let dxv = self.layout.min_image(xc, x) / h;
                    if dxv.length() > 3.2 {
                        continue;
                    }
                    let mut row = [0.0f64; 10];
                    row[0] = 1.0;
                    let mut t = 1;
                    for &a in &dims {
                        row[t] = dxv[a];
                        t += 1;
                    }
                    for (ia, &a) in dims.iter().enumerate() {
                        for &b in &dims[ia..] {
                            row[t] = dxv[a] * dxv[b];
                            t += 1;
                        }
                    }
                    let wgt = 1.0 / (1.0 + dxv.length_squared());
                    for p in 0..m {
                        for q in 0..m {
                            ata[p][q] += wgt * row[p] * row[q];
                        }
                        atb[p] += wgt * row[p] * self.p[c];
                    }
                    count += 1;
                }
            }
        }
        if count < 2 * m {
            return Err(FluidError::InvalidQuery {
                query: "pressure_at",
                point: x.to_array(),
                reason: "not enough fluid cells near the point",
            });
        }
        // Gaussian elimination with partial pivoting.
        let mut a = ata;
        let mut b = atb;
        for p in 0..m {
            let piv_row = (p..m)
                .max_by(|&u, &v| a[u][p].abs().total_cmp(&a[v][p].abs()))
                .unwrap_or(p);
            a.swap(p, piv_row);
            b.swap(p, piv_row);
            let piv = a[p][p];
            if piv.abs() < 1e-12 {
                return Err(FluidError::InvalidQuery {
                    query: "pressure_at",
                    point: x.to_array(),
                    reason: "degenerate neighbourhood for the pressure fit",
                });
            }
            for q in p + 1..m {
                let f = a[q][p] / piv;
                for t in p..m {
                    a[q][t] -= f * a[p][t];
                }
                b[q] -= f * b[p];
            }
        }
        let mut sol = [0.0; 10];
        for p in (0..m).rev() {
            let mut v = b[p];
            for q in p + 1..m {
                v -= a[p][q] * sol[q];
            }
            sol[p] = v / a[p][p];
        }
        Ok(sol[0])
    }

    /// Pressure drop `p(a) − p(b)` (Pa) between two points (see [`FluidSolver::pressure_at`]).
    pub fn pressure_drop(&self, a: DVec3, b: DVec3) -> Result<f64> {
        Ok(self.pressure_at(a)? - self.pressure_at(b)?)
    }

    /// Velocity at a point by trilinear interpolation of each staggered component.
    pub fn velocity_at(&self, x: DVec3) -> Result<DVec3> {
        let g = self.layout.grid;
        let lo = g.origin;
        let hi = g.max();
        if !x.is_finite() || (0..3).any(|a| x[a] < lo[a] - 1e-12 || x[a] > hi[a] + 1e-12) {
            return Err(FluidError::InvalidQuery {
                query: "velocity_at",
                point: x.to_array(),
                reason: "outside the domain",
            });
        }
        let mut out = DVec3::ZERO;
        for c in 0..3 {
            let fd = self.layout.faces(c);
            let mut s = [0.0; 3];
            for a in 0..3 {
                s[a] = (x[a] - lo[a]) / g.spacing - if a == c { 0.0 } else { 0.5 };
            }
            let mut v = 0.0;
            for corner in 0..8 {
                let mut wgt = 1.0;
                let mut q = [0usize; 3];
                for a in 0..3 {
                    let bit = (corner >> a) & 1;
                    let n = fd.n[a] as i64;
                    let b0 = s[a].floor() as i64;
                    let f = s[a] - b0 as f64;
                    let mut ii = b0 + bit as i64;
                    if self.layout.periodic[a] {
                        ii = ii.rem_euclid(n);
                    } else {
                        ii = ii.clamp(0, n - 1);
                    }
                    q[a] = ii as usize;
                    wgt *= if bit == 1 { f } else { 1.0 - f };
                }
                if wgt != 0.0 {
                    v += wgt * self.u[c][fd.idx(q[0], q[1], q[2])];
                }
            }
            out[c] = v;
        }
        Ok(out)
    }

    /// Kinetic energy `½ ρ Σ u² V` over the free faces (J).
    pub fn kinetic_energy(&self) -> f64 {
        let v = self.layout.grid.cell_volume();
        let mut e = 0.0;
        for c in 0..3 {
            for (idx, x) in self.u[c].iter().enumerate() {
                if self.kind[c][idx] == UNKNOWN {
                    e += x * x;
                }
            }
        }
        0.5 * self.fluid.density * v * e
    }
}
