//! Set-up of [`FluidSolver`]: the builder and the assembly of the grid masks, operators,
//! immersed bodies and linear solvers.

use super::*;

/// Builder of a [`FluidSolver`]; `build` validates everything.
pub struct FluidBuilder {
    grid: Option<Grid>,
    fluid: Option<FluidProperties>,
    bc: BoundaryConditions,
    walls: Option<Box<dyn SignedDistance>>,
    immersed: Vec<(String, Box<dyn SignedDistance>)>,
    numerics: Numerics,
}

impl Default for FluidBuilder {
    fn default() -> Self {
        Self::new()
    }
}

impl FluidBuilder {
    /// An empty builder (all-wall boundaries, default numerics).
    pub fn new() -> Self {
        Self {
            grid: None,
            fluid: None,
            bc: BoundaryConditions::default(),
            walls: None,
            immersed: Vec::new(),
            numerics: Numerics::default(),
        }
    }

    /// The grid (required).
    pub fn grid(mut self, grid: Grid) -> Self {
        self.grid = Some(grid);
        self
    }

    /// Fluid properties (required).
    pub fn fluid(mut self, fluid: FluidProperties) -> Self {
        self.fluid = Some(fluid);
        self
    }

    /// Boundary conditions of the six box faces.
    pub fn boundary_conditions(mut self, bc: BoundaryConditions) -> Self {
        self.bc = bc;
        self
    }

    /// Sets one box face.
    pub fn face(mut self, face: BoxFace, bc: FaceBc) -> Self {
        self.bc = self.bc.with(face, bc);
        self
    }

    /// Static solid walls (channel walls, pore constriction): cells and faces in the solid
    /// are removed from the fluid (no flux through them), the no-slip condition is imposed
    /// at the true surface by wall-distance closures.
    pub fn walls(mut self, walls: impl SignedDistance + 'static) -> Self {
        self.walls = Some(Box::new(walls));
        self
    }

    /// A static immersed body (e.g. the Schäfer–Turek cylinder) treated like a sphere held
    /// at rest: its hydrodynamic force and torque are reported by
    /// [`FluidSolver::immersed_loads`].
    pub fn immersed_static(
        mut self,
        name: impl Into<String>,
        body: impl SignedDistance + 'static,
    ) -> Self {
        self.immersed.push((name.into(), Box::new(body)));
        self
    }

    /// Numerical settings.
    pub fn numerics(mut self, numerics: Numerics) -> Self {
        self.numerics = numerics;
        self
    }

    /// Validates the inputs and assembles the operators.
    pub fn build(self) -> Result<FluidSolver> {
        let grid = self.grid.ok_or(FluidError::Missing { field: "grid" })?;
        let fluid = self.fluid.ok_or(FluidError::Missing { field: "fluid" })?;
        // Re-validate the grid (fields are public).
        let grid = Grid::new(grid.origin, grid.cells, grid.spacing)?;
        fluid.validate()?;
        self.numerics.validate()?;
        self.bc.validate(&grid)?;
        FluidSolver::assemble(
            grid,
            fluid,
            self.bc,
            self.walls,
            self.immersed,
            self.numerics,
        )
    }
}

/// Face kinds of the three velocity components and their fixed values: box-face conditions
/// (`BC_FIXED`, with the inflow velocities), faces inside the static walls (`SOLID`, zero
/// velocity) and the walls' signed distance at every face centre.
struct FaceMasks {
    kind: [Vec<u8>; 3],
    u: [Vec<f64>; 3],
    phi: [Vec<f64>; 3],
}

/// The momentum operator of one component (finite-volume, divided by ρ) and its links to
/// fixed faces and box walls (folded into the right-hand side each step).
struct MomentumOperator {
    stencil: Stencil,
    fixed_links: Vec<(usize, usize, f64)>,
    wall_links: Vec<(usize, BoxFace, f64, f64)>,
}

impl FluidSolver {
    fn assemble(
        grid: Grid,
        fluid: FluidProperties,
        bc: BoundaryConditions,
        walls: Option<Box<dyn SignedDistance>>,
        immersed: Vec<(String, Box<dyn SignedDistance>)>,
        num: Numerics,
    ) -> Result<FluidSolver> {
        let layout = Layout {
            grid,
            periodic: bc.periodic_axes(),
        };
        let h = grid.spacing;
        let eps = 1e-9 * h;
        let nu = fluid.kinematic_viscosity;

        let mut masks = face_masks(&layout, &bc, walls.as_deref(), eps);
        scale_flow_rate_inflows(&layout, &bc, &masks.kind, &mut masks.u);

        let shift0 = nu / (h * h);
        let mut base: Vec<Stencil> = Vec::with_capacity(3);
        let mut fixed_links: [Vec<(usize, usize, f64)>; 3] = [Vec::new(), Vec::new(), Vec::new()];
        let mut wall_links: [Vec<(usize, BoxFace, f64, f64)>; 3] =
            [Vec::new(), Vec::new(), Vec::new()];
        for c in 0..3 {
            let op = momentum_operator(&layout, &bc, walls.as_deref(), &masks, c, nu, eps);
            fixed_links[c] = op.fixed_links;
            wall_links[c] = op.wall_links;
            base.push(op.stencil);
        }
        let base: [Stencil; 3] = base.try_into().expect("three components");

        let pst = pressure_operator(&layout, &masks.kind);
        let pnull = Nullspace::find(&pst);
        if !pnull.is_empty() {
            check_closed_domain_mass(&layout, &masks.kind, &masks.u)?;
        }
        let FaceMasks { kind, u, .. } = masks;

        let vel = base.clone();
        let sopt = num.solvers;
        let no_null = Nullspace::default();
        let mut vsolve = Vec::with_capacity(3);
        for c in 0..3 {
            vsolve.push(make_solver(sopt.velocity, &base[c], &no_null, &sopt)?);
        }
        let psolve = make_solver(sopt.pressure, &pst, &pnull, &sopt)?;
        let nf = [0, 1, 2].map(|c| layout.faces(c).len());
        let zeros = || [0, 1, 2].map(|c| vec![0.0; nf[c]]);
        let ncell = layout.cells().len();
        let ib = IbState::new(&layout, immersed);
        let mut s = FluidSolver {
            layout,
            bc,
            fluid,
            num,
            walls,
            kind,
            base,
            vel,
            fixed_links,
            wall_links,
            face_override: [None, None, None, None, None, None],
            pbase: pst.clone(),
            rot_scale: Vec::new(),
            pnull_base: pnull.clone(),
            pst,
            pnull,
            vsolve,
            psolve,
            u_old: u.clone(),
            ustar: u.clone(),
            u,
            nl: zeros(),
            nl_old: zeros(),
            star_prev: zeros(),
            has_star: false,
            work: [Vec::new(), Vec::new()],
            rhs: zeros(),
            p: vec![0.0; ncell],
            dp: vec![0.0; ncell],
            prhs: vec![0.0; ncell],
            div: vec![0.0; ncell],
            pad: Padded::new(&layout),
            time: 0.0,
            step: 0,
            dt_old: 0.0,
            has_old: false,
            has_nl_old: false,
            vel_shift: shift0,
            hier_shift: [shift0; 3],
            ib,
            stats: StepStats::default(),
            phase: PhaseSeconds::default(),
            pending_force: DVec3::ZERO,
        };
        // Initial pressure: the static pressures of open faces do not matter for a zero
        // velocity field; start from zero.
        s.p.iter_mut().for_each(|v| *v = 0.0);
        Ok(s)
    }
}

/// Face kinds and fixed values from the box-face conditions and the static walls (a face
/// within `eps` of the wall surface or inside it is `SOLID`).
fn face_masks(
    layout: &Layout,
    bc: &BoundaryConditions,
    walls: Option<&dyn SignedDistance>,
    eps: f64,
) -> FaceMasks {
    let grid = layout.grid;
    let sdf_at = |p: DVec3| walls.map_or(f64::INFINITY, |w| w.signed_distance(p));
    let mut kind: [Vec<u8>; 3] = [0, 1, 2].map(|c| vec![UNKNOWN; layout.faces(c).len()]);
    let mut u: [Vec<f64>; 3] = [0, 1, 2].map(|c| vec![0.0; layout.faces(c).len()]);
    let mut phi: [Vec<f64>; 3] = [0, 1, 2].map(|c| vec![f64::INFINITY; layout.faces(c).len()]);
    for c in 0..3 {
        let fd = layout.faces(c);
        let kc = &mut kind[c];
        let uc = &mut u[c];
        let pc = &mut phi[c];
        for idx in 0..fd.len() {
            let ijk = fd.ijk(idx);
            let x = layout.face_pos(c, ijk);
            let f = sdf_at(x);
            pc[idx] = f;
            if let Some(face) = layout.boundary_face(c, ijk) {
                match bc.get(face) {
                    FaceBc::Pressure { .. } => {}
                    FaceBc::Inflow(_) => {
                        kc[idx] = BC_FIXED;
                        let s = bc.inflow_speed(&grid, face, x);
                        uc[idx] = if face.is_high() { -s } else { s };
                    }
                    _ => kc[idx] = BC_FIXED,
                }
            }
            if f <= eps {
                kc[idx] = SOLID;
                uc[idx] = 0.0;
            }
        }
    }
    FaceMasks { kind, u, phi }
}

/// Scales the inflow velocities of `DuctFlowRate` faces so that the discrete flow rate
/// through the face is exactly the prescribed one.
fn scale_flow_rate_inflows(
    layout: &Layout,
    bc: &BoundaryConditions,
    kind: &[Vec<u8>; 3],
    u: &mut [Vec<f64>; 3],
) {
    let grid = layout.grid;
    let h = grid.spacing;
    for face in BoxFace::ALL {
        if let FaceBc::Inflow(crate::bc::InflowProfile::DuctFlowRate { flow_rate }) = bc.get(face) {
            let c = face.axis();
            let fd = layout.faces(c);
            let i = if face.is_high() { grid.cells[c] } else { 0 };
            let sign = if face.is_high() { -1.0 } else { 1.0 };
            let mut q = 0.0;
            for idx in 0..fd.len() {
                if fd.ijk(idx)[c] == i && kind[c][idx] == BC_FIXED {
                    q += sign * u[c][idx] * h * h;
                }
            }
            if q.abs() > 0.0 {
                let s = flow_rate / q;
                for idx in 0..fd.len() {
                    if fd.ijk(idx)[c] == i && kind[c][idx] == BC_FIXED {
                        u[c][idx] *= s;
                    }
                }
            }
        }
    }
}

/// The component-`c` momentum operator (finite-volume, divided by ρ; mass coefficient
/// `ν/h²` until the first step sets it): viscous links between unknown faces, links to fixed
/// faces, Dirichlet closures at the static walls (at the wall-distance fraction θ of the
/// link) and at the no-slip / moving box walls (at h/2).
fn momentum_operator(
    layout: &Layout,
    bc: &BoundaryConditions,
    walls: Option<&dyn SignedDistance>,
    masks: &FaceMasks,
    c: usize,
    nu: f64,
    eps: f64,
) -> MomentumOperator {
    let h = layout.grid.spacing;
    let shift0 = nu / (h * h);
    let phi = &masks.phi;
    let mut fixed_links = Vec::new();
    let mut wall_links = Vec::new();
    let fd = layout.faces(c);
    let mut st = Stencil::identity(fd);
    st.shift = shift0;
    st.fixed_diag = 6.0 * nu * h;
    let kc = &masks.kind[c];
    let mut extra: Vec<f64> = vec![0.0; fd.len()];
    for idx in 0..fd.len() {
        if kc[idx] != UNKNOWN {
            continue;
        }
        let ijk = fd.ijk(idx);
        let half = layout.boundary_face(c, ijk).is_some();
        let vol = if half { 0.5 * h * h * h } else { h * h * h };
        st.vol[idx] = vol;
        st.active[idx] = true;
        let x = layout.face_pos(c, ijk);
        for d in 0..3 {
            let area = if d != c && half { 0.5 * h * h } else { h * h };
            let kappa = nu * area / h;
            for up in [false, true] {
                if fd.n[d] == 1 && layout.periodic[d] {
                    continue;
                }
                match fd.neighbour(ijk, d, up) {
                    Some(o) => {
                        let g = fd.idx(o[0], o[1], o[2]);
                        match kc[g] {
                            UNKNOWN => {
                                if up {
                                    st.w[d][idx] = kappa;
                                }
                                extra[idx] += kappa;
                            }
                            BC_FIXED if phi[c][g] > eps => {
                                extra[idx] += kappa;
                                fixed_links.push((idx, g, kappa));
                            }
                            _ => {
                                // Static solid between x and its neighbour.
                                let xg = layout.face_pos(c, o);
                                let xg = x + layout.min_image(xg, x);
                                let th = match walls {
                                    Some(w) => crossing_fraction(w, x, xg, phi[c][idx], phi[c][g]),
                                    None => 1.0,
                                };
                                extra[idx] += kappa / th;
                            }
                        }
                    }
                    None => {
                        if d == c {
                            continue; // Neumann at an open boundary face.
                        }
                        let bf = BoxFace::of(d, up);
                        match bc.get(bf) {
                            FaceBc::NoSlip | FaceBc::Inflow(_) => {
                                extra[idx] += 2.0 * kappa;
                                wall_links.push((idx, bf, 2.0 * kappa, 0.0));
                            }
                            FaceBc::MovingWall { velocity } => {
                                extra[idx] += 2.0 * kappa;
                                wall_links.push((idx, bf, 2.0 * kappa, velocity[c]));
                            }
                            FaceBc::Pressure { .. } | FaceBc::Periodic => {}
                        }
                    }
                }
            }
        }
    }
    for idx in 0..fd.len() {
        st.diag[idx] = if st.active[idx] {
            extra[idx] + shift0 * st.vol[idx]
        } else {
            st.fixed_diag
        };
    }
    st.finalize();
    MomentumOperator {
        stencil: st,
        fixed_links,
        wall_links,
    }
}

/// The pressure operator (finite-volume): links `W = A²/V_f` across projection-unknown
/// faces; cells without such faces are inactive.
fn pressure_operator(layout: &Layout, kind: &[Vec<u8>; 3]) -> Stencil {
    let h = layout.grid.spacing;
    let cd = layout.cells();
    let mut pst = Stencil::identity(cd);
    let mut pextra = vec![0.0; cd.len()];
    for c in 0..3 {
        let fd = layout.faces(c);
        for idx in 0..fd.len() {
            let k = kind[c][idx];
            if k == BC_FIXED || k == SOLID {
                continue;
            }
            let ijk = fd.ijk(idx);
            let half = layout.boundary_face(c, ijk).is_some();
            let wgt = if half { 2.0 * h } else { h };
            let (lo, hi) = face_cells(layout, c, ijk);
            match (lo, hi) {
                (Some(l), Some(r)) => {
                    if l == r {
                        continue;
                    }
                    pst.w[c][l] += wgt;
                    pextra[l] += wgt;
                    pextra[r] += wgt;
                    pst.active[l] = true;
                    pst.active[r] = true;
                }
                (Some(l), None) => {
                    pextra[l] += wgt;
                    pst.active[l] = true;
                }
                (None, Some(r)) => {
                    pextra[r] += wgt;
                    pst.active[r] = true;
                }
                (None, None) => {}
            }
        }
    }
    for i in 0..cd.len() {
        if pst.active[i] {
            pst.diag[i] = pextra[i];
        }
    }
    pst.finalize();
    pst
}

/// Mass consistency of a closed (floating) fluid region: the prescribed boundary velocities
/// must carry no net inflow.
fn check_closed_domain_mass(layout: &Layout, kind: &[Vec<u8>; 3], u: &[Vec<f64>; 3]) -> Result<()> {
    let h = layout.grid.spacing;
    let mut net = 0.0;
    let mut scale = 0.0;
    for c in 0..3 {
        let fd = layout.faces(c);
        for idx in 0..fd.len() {
            if kind[c][idx] == BC_FIXED {
                let ijk = fd.ijk(idx);
                let sgn = if ijk[c] == 0 { 1.0 } else { -1.0 };
                net += sgn * u[c][idx] * h * h;
                scale += (u[c][idx] * h * h).abs();
            }
        }
    }
    if net.abs() > 1e-10 * scale && scale > 0.0 {
        return Err(FluidError::InconsistentBoundaryConditions {
            reason: format!(
                "the fluid region is closed (no Pressure face reachable) but the prescribed boundary velocities carry a net inflow of {net:e} m³/s"
            ),
        });
    }
    Ok(())
}
