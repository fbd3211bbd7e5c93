//! Accessors and field set-up of [`FluidSolver`]: grid, fluid, numerics, statistics, the
//! raw fields and their initialisation.

use super::*;

impl FluidSolver {
    /// The grid.
    pub fn grid(&self) -> &Grid {
        &self.layout.grid
    }

    /// The boundary conditions.
    pub fn boundary_conditions(&self) -> &BoundaryConditions {
        &self.bc
    }

    /// Fluid properties.
    pub fn fluid(&self) -> &FluidProperties {
        &self.fluid
    }

    /// Sets the body-force acceleration g (m/s²) from the next step on (a driving pressure
    /// gradient `−∇p = ρ g` in a periodic channel, adjusted by a flow-rate controller); must be
    /// finite.
    pub fn set_body_acceleration(&mut self, g: DVec3) -> Result<()> {
        if !g.is_finite() {
            return Err(FluidError::InvalidParameter {
                field: "fluid.body_acceleration",
                value: format!("{g:?}"),
                reason: "must be finite",
            });
        }
        self.fluid.body_acceleration = g;
        Ok(())
    }

    /// Numerical settings.
    pub fn numerics(&self) -> &Numerics {
        &self.num
    }

    /// Simulated time (s).
    pub fn time(&self) -> f64 {
        self.time
    }

    /// Number of steps taken.
    pub fn steps(&self) -> u64 {
        self.step
    }

    /// Report of the last step.
    pub fn last_stats(&self) -> &StepStats {
        &self.stats
    }

    /// Wall time per phase of the steps since build or the last reset.
    pub fn phase_seconds(&self) -> &PhaseSeconds {
        &self.phase
    }

    /// Restarts the phase timers.
    pub fn reset_phase_seconds(&mut self) {
        self.phase = PhaseSeconds::default();
    }

    /// Dimensions of the face array of velocity component `c` (x-fastest).
    pub fn velocity_dims(&self, c: usize) -> [usize; 3] {
        self.layout.faces(c).n
    }

    /// Velocity component `c` on its faces (m/s), x-fastest; see [`crate::grid`] for positions.
    pub fn velocity(&self, c: usize) -> &[f64] {
        &self.u[c]
    }

    /// Position of face `ijk` of component `c`.
    pub fn face_position(&self, c: usize, ijk: [usize; 3]) -> DVec3 {
        self.layout.face_pos(c, ijk)
    }

    /// Pressure at cell centres (Pa), x-fastest; 0 in solid cells.
    pub fn pressure(&self) -> &[f64] {
        &self.p
    }

    /// True where cell `idx` takes part in the pressure solve: not inside a static wall, and not
    /// a cell the immersed spheres have cut off from the flow (the pressure operator's active set).
    pub fn cell_is_fluid(&self, idx: usize) -> bool {
        self.pst.active[idx]
    }

    /// Cell-centred velocity (average of the two faces of each component), x-fastest.
    pub fn cell_velocities(&self) -> Vec<DVec3> {
        let cd = self.layout.cells();
        let mut out = vec![DVec3::ZERO; cd.len()];
        for (idx, o) in out.iter_mut().enumerate() {
            let ijk = cd.ijk(idx);
            for c in 0..3 {
                let fd = self.layout.faces(c);
                let a = fd.idx(ijk[0], ijk[1], ijk[2]);
                let mut up = ijk;
                up[c] += 1;
                if up[c] == fd.n[c] {
                    up[c] = 0;
                }
                let b = fd.idx(up[0], up[1], up[2]);
                o[c] = 0.5 * (self.u[c][a] + self.u[c][b]);
            }
        }
        out
    }

    /// Sets the velocity at every free face from `f(x)` (fixed faces keep their boundary
    /// values), clears the time history. Call [`FluidSolver::project`] to make it
    /// divergence-free.
    pub fn set_velocity(&mut self, f: impl Fn(DVec3) -> DVec3) {
        for c in 0..3 {
            let fd = self.layout.faces(c);
            for idx in 0..fd.len() {
                if self.kind[c][idx] == UNKNOWN || self.kind[c][idx] == IB {
                    self.u[c][idx] = f(self.layout.face_pos(c, fd.ijk(idx)))[c];
                }
            }
            self.u_old[c].copy_from_slice(&self.u[c]);
        }
        self.has_old = false;
        self.has_nl_old = false;
    }

    /// Prescribes a spatially varying velocity `f(x)` on a wall or inflow face of the box
    /// (normal and tangential components, evaluated on the face plane), e.g. the far field
    /// of an unbounded flow on a truncated domain. The normal components change the mass
    /// flux through the face; in a closed domain the net flux must stay zero.
    pub fn set_face_velocity(&mut self, face: BoxFace, f: impl Fn(DVec3) -> DVec3) -> Result<()> {
        match self.bc.get(face) {
            FaceBc::NoSlip | FaceBc::MovingWall { .. } | FaceBc::Inflow(_) => {}
            other => {
                return Err(FluidError::InvalidParameter {
                    field: "set_face_velocity.face",
                    value: format!("{}: {other:?}", face.name()),
                    reason: "only wall and inflow faces carry a prescribed velocity",
                });
            }
        }
        let g = self.layout.grid;
        let d = face.axis();
        let plane = g.origin[d]
            + if face.is_high() {
                g.cells[d] as f64 * g.spacing
            } else {
                0.0
            };
        let on_plane = |mut x: DVec3| {
            x[d] = plane;
            x
        };
        // Normal components on the boundary faces.
        let fd = self.layout.faces(d);
        let i = if face.is_high() { g.cells[d] } else { 0 };
        for idx in 0..fd.len() {
            let ijk = fd.ijk(idx);
            if ijk[d] == i && self.kind[d][idx] == BC_FIXED {
                let v = f(self.layout.face_pos(d, ijk))[d];
                if !v.is_finite() {
                    return Err(FluidError::InvalidParameter {
                        field: "set_face_velocity.f",
                        value: format!("{v}"),
                        reason: "must be finite",
                    });
                }
                self.u[d][idx] = v;
                self.u_old[d][idx] = v;
            }
        }
        // Tangential closures and advection ghosts.
        let mut ov: [Vec<f64>; 3] = [Vec::new(), Vec::new(), Vec::new()];
        for c in (0..3).filter(|&c| c != d) {
            let fc = self.layout.faces(c);
            for e in self.wall_links[c].iter_mut() {
                if e.1 == face {
                    e.3 = f(on_plane(self.layout.face_pos(c, fc.ijk(e.0))))[c];
                }
            }
            let (a1, a2) = match d {
                0 => (1, 2),
                1 => (0, 2),
                _ => (0, 1),
            };
            let mut arr = vec![0.0; fc.n[a1] * fc.n[a2]];
            for q in 0..fc.n[a2] {
                for p in 0..fc.n[a1] {
                    let mut ijk = [0usize; 3];
                    ijk[a1] = p;
                    ijk[a2] = q;
                    arr[p + fc.n[a1] * q] = f(on_plane(self.layout.face_pos(c, ijk)))[c];
                }
            }
            if arr.iter().any(|v| !v.is_finite()) {
                return Err(FluidError::InvalidParameter {
                    field: "set_face_velocity.f",
                    value: "non-finite".into(),
                    reason: "must be finite",
                });
            }
            ov[c] = arr;
        }
        self.face_override[face.index()] = Some(ov);
        Ok(())
    }

    /// Sets the pressure at every fluid cell centre from `f(x)`.
    pub fn set_pressure(&mut self, f: impl Fn(DVec3) -> f64) {
        let cd = self.layout.cells();
        for idx in 0..cd.len() {
            let [i, j, k] = cd.ijk(idx);
            self.p[idx] = if self.pst.active[idx] {
                f(self.layout.grid.cell_centre(i, j, k))
            } else {
                0.0
            };
        }
    }

    /// Memory held by the solver (fields, operators, solver hierarchies and factors), bytes.
    pub fn memory_bytes(&self) -> usize {
        let nf: usize = (0..3).map(|c| self.u[c].len()).sum();
        let nc = self.p.len();
        // u, u_old, ustar, nl, nl_old, rhs, star_prev, padded; stencils (diag, 3w, vol,
        // active) base+vel
        let fields = 8 * nf * 8 + 8 * nc * 4;
        let st = 2 * (5 * 8 + 1) * nf + (5 * 8 + 1) * nc + nf;
        let solvers: usize = self.vsolve.iter().map(|s| s.memory_bytes()).sum::<usize>()
            + self.psolve.memory_bytes();
        fields + st + solvers + 8 * self.pnull.comp.len() / 2
    }

    /// Names of the linear solvers in use (u, v, w, pressure).
    pub fn solver_names(&self) -> [&'static str; 4] {
        [
            self.vsolve[0].name(),
            self.vsolve[1].name(),
            self.vsolve[2].name(),
            self.psolve.name(),
        ]
    }
}
