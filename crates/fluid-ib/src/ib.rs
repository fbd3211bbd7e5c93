//! Immersed bodies: moving spheres (eq 3) and static immersed solids, with the
//! hydrodynamic force and torque of eq 4 from the discrete momentum balance.
//!
//! **Velocity constraint (eq 3).** Faces whose centre lies inside a body take the rigid-body
//! velocity `v + ω × r` in the momentum step (identity rows). A fluid face whose neighbour
//! lies inside a body replaces that link by a Dirichlet closure at the true surface: the
//! surface point is the exact ray–sphere intersection at fraction θ of the link, and the
//! viscous flux becomes `κ (u_Γ − u)/θ` (the symmetric ghost-value treatment of Gibou et al.,
//! J. Comput. Phys. 176 (2002) 205). The operator stays symmetric positive definite and
//! depends continuously on the sphere position: a face crossing the surface goes from
//! "inside, u = u_Γ" to "outside, tied to u_Γ with weight κ/θ, θ → 0" without a jump, so the
//! forces have no spikes when cells are covered or uncovered. The pressure is solved on the
//! whole domain (the interior carries the rigid motion), so the pressure operator never
//! changes when spheres move.
//!
//! **Loads (eq 4).** With `R_f = (A u* − b)_f` the residual of the plain (body-free) discrete
//! momentum equation on the body's faces — the forcing the body exerts on the one-fluid
//! system — the traction on the body is
//! `F = ρ d/dt ∫_{V_p} u dV − ρ Σ_f R_f`, where the first term is the rate of change of the
//! momentum of the fluid enclosed by the sphere (Uhlmann, J. Comput. Phys. 209 (2005) 448,
//! eq 17), evaluated with the same BDF coefficients as the momentum equation; the torque is
//! the same sum with the lever arm `r_f × e_c`. Because the plain operator is conservative,
//! this equals the momentum flux through any surface enclosing the body.

use crate::error::{FluidError, Result};
use crate::grid::{BoxFace, Layout, face_cells};
use crate::mask::{BC_FIXED, IB, SOLID, SignedDistance, THETA_MIN, UNKNOWN, crossing_fraction};
use crate::stencil::{Nullspace, Stencil};
use glam::DVec3;

/// Overlap of a sphere with a static wall accepted as contact, as a fraction of its radius
/// (Hertz overlaps of a DEM contact are well below 1 % of the radius; a deeper cut is an error).
pub const CONTACT_OVERLAP: f64 = 0.02;

/// Lower clamp of the Schur-complement scaling (smaller values over-correct some cut-cell
/// modes and make the steady-state iteration oscillate; 0.3 was the fastest in the C4 runs).
const SCHUR_MIN: f64 = 0.3;
use serde::{Deserialize, Serialize};

/// Kinematics of one immersed sphere (the particle side's input to the fluid).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct SphereKinematics {
    /// Centre (m).
    pub position: DVec3,
    /// Translational velocity (m/s).
    pub velocity: DVec3,
    /// Angular velocity (rad/s).
    pub angular_velocity: DVec3,
    /// Radius (m).
    pub radius: f64,
}

impl SphereKinematics {
    /// A sphere at rest.
    pub fn at_rest(position: DVec3, radius: f64) -> Self {
        Self {
            position,
            velocity: DVec3::ZERO,
            angular_velocity: DVec3::ZERO,
            radius,
        }
    }

    /// Rigid-body velocity `v + ω × r` at offset `r` from the centre (eq 3).
    pub fn velocity_at(&self, r: DVec3) -> DVec3 {
        self.velocity + self.angular_velocity.cross(r)
    }

    /// Largest surface speed `|v| + |ω| a`.
    pub fn max_speed(&self) -> f64 {
        self.velocity.length() + self.angular_velocity.length() * self.radius
    }
}

/// Hydrodynamic force and torque on a body (eq 4), torque about the sphere centre.
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize, Deserialize)]
pub struct HydroLoad {
    /// Force (N).
    pub force: DVec3,
    /// Torque (N m).
    pub torque: DVec3,
}

/// A body as seen by the row builder.
enum Body<'a> {
    Sphere(&'a SphereKinematics),
    Static(&'a dyn SignedDistance),
}

impl Body<'_> {
    #[inline]
    fn inside(&self, layout: &Layout, x: DVec3) -> bool {
        match self {
            Body::Sphere(s) => {
                layout.min_image(x, s.position).length_squared() < s.radius * s.radius
            }
            Body::Static(f) => f.signed_distance(x) < 0.0,
        }
    }

    /// Fraction along `a → b` (a outside, b inside) where the surface is crossed.
    fn theta(&self, layout: &Layout, a: DVec3, b: DVec3) -> f64 {
        match self {
            Body::Sphere(s) => {
                let r0 = layout.min_image(a, s.position);
                let d = b - a;
                let dd = d.length_squared();
                let rd = r0.dot(d);
                let disc = (rd * rd - dd * (r0.length_squared() - s.radius * s.radius)).max(0.0);
                ((-rd - disc.sqrt()) / dd).clamp(THETA_MIN, 1.0)
            }
            Body::Static(f) => {
                crossing_fraction(*f, a, b, f.signed_distance(a), f.signed_distance(b))
            }
        }
    }

    #[inline]
    fn velocity(&self, layout: &Layout, x: DVec3) -> DVec3 {
        match self {
            Body::Sphere(s) => s.velocity_at(layout.min_image(x, s.position)),
            Body::Static(_) => DVec3::ZERO,
        }
    }
}

/// A face inside a body: fixed to the rigid velocity.
#[derive(Debug, Clone, Copy)]
struct Inside {
    idx: usize,
    body: u32,
    value: f64,
    /// Plain right-hand side (filled by `set_rhs`, used by the loads).
    rhs_plain: f64,
}

/// A Dirichlet closure of face `idx` towards neighbour `nb` inside `body`.
#[derive(Debug, Clone, Copy)]
struct Closure {
    idx: usize,
    nb: usize,
    body: u32,
    kappa: f64,
    theta: f64,
    value: f64,
}

#[derive(Debug, Clone, Default)]
struct Rows {
    inside: [Vec<Inside>; 3],
    closure: [Vec<Closure>; 3],
}

/// A static immersed body.
struct StaticBody {
    name: String,
    sdf: Box<dyn SignedDistance>,
    /// Torque reference point (centroid of its interior faces).
    centre: DVec3,
}

/// State of all immersed bodies.
pub(crate) struct IbState {
    statics: Vec<StaticBody>,
    static_rows: Option<Rows>,
    rows: Rows,
    /// Touched `w` entries `(component, direction, index)` and rows to restore.
    touched_w: Vec<(u8, u8, usize)>,
    owner: [Vec<u32>; 3],
    spheres: Vec<SphereKinematics>,
    loads: Vec<HydroLoad>,
    static_loads: Vec<HydroLoad>,
    applied_geometry: Vec<(DVec3, f64)>,
    applied_once: bool,
    /// Pressure-operator entries changed by the last cut: cells and `(direction, cell)` links.
    p_touched_cells: Vec<usize>,
    p_touched_w: Vec<(u8, usize)>,
}

impl IbState {
    pub fn new(layout: &Layout, immersed: Vec<(String, Box<dyn SignedDistance>)>) -> Self {
        let statics = immersed
            .into_iter()
            .map(|(name, sdf)| StaticBody {
                name,
                sdf,
                centre: DVec3::ZERO,
            })
            .collect::<Vec<_>>();
        let nf = [0, 1, 2].map(|c| layout.faces(c).len());
        Self {
            static_loads: vec![HydroLoad::default(); statics.len()],
            statics,
            static_rows: None,
            rows: Rows::default(),
            touched_w: Vec::new(),
            owner: [0, 1, 2].map(|c| vec![u32::MAX; nf[c]]),
            spheres: Vec::new(),
            loads: Vec::new(),
            applied_geometry: Vec::new(),
            applied_once: false,
            p_touched_cells: Vec::new(),
            p_touched_w: Vec::new(),
        }
    }

    /// Largest surface speed of the current spheres.
    pub fn max_body_speed(&self) -> f64 {
        self.spheres
            .iter()
            .map(|s| s.max_speed())
            .fold(0.0, f64::max)
    }

    /// Loads of the spheres of the last step.
    pub fn sphere_loads(&self) -> &[HydroLoad] {
        &self.loads
    }

    /// Forces on every body of the last step, static bodies first (the outer iterations'
    /// convergence test).
    pub fn body_forces(&self) -> impl Iterator<Item = DVec3> + '_ {
        self.static_loads.iter().chain(&self.loads).map(|l| l.force)
    }

    /// Loads of the static bodies with their names.
    pub fn static_loads(&self) -> Vec<(String, HydroLoad)> {
        self.statics
            .iter()
            .zip(&self.static_loads)
            .map(|(b, l)| (b.name.clone(), *l))
            .collect()
    }

    /// Signed distance of `x` to the nearest body surface (> 0 outside all bodies).
    pub fn distance(&self, layout: &Layout, x: DVec3) -> f64 {
        let a = self
            .statics
            .iter()
            .map(|b| b.sdf.signed_distance(x))
            .fold(f64::INFINITY, f64::min);
        let b = self
            .spheres
            .iter()
            .map(|s| layout.min_image(x, s.position).length() - s.radius)
            .fold(f64::INFINITY, f64::min);
        a.min(b)
    }

    /// Rejects spheres that are non-finite, unresolved, leave the domain or cut a wall (a
    /// sphere in contact may overlap a wall or a wall box face by [`CONTACT_OVERLAP`] of its
    /// radius: the DEM's Hertz overlap; the overlapping cap is wall for the fluid).
    pub fn validate_spheres(
        &self,
        layout: &Layout,
        walls: Option<&dyn SignedDistance>,
        spheres: &[SphereKinematics],
    ) -> Result<()> {
        let g = layout.grid;
        let h = g.spacing;
        for (i, s) in spheres.iter().enumerate() {
            let bad = |field: &'static str, v: String, reason: &'static str| {
                Err(FluidError::InvalidSphere {
                    index: i,
                    field,
                    value: v,
                    reason,
                })
            };
            if !(s.radius.is_finite() && s.radius > 0.0) {
                return bad(
                    "radius",
                    format!("{:e}", s.radius),
                    "must be finite and > 0",
                );
            }
            if s.radius < h {
                return bad(
                    "radius",
                    format!("{:e}", s.radius),
                    "below one grid spacing: the sphere is not resolved",
                );
            }
            if !s.position.is_finite() {
                return bad("position", format!("{:?}", s.position), "must be finite");
            }
            if !s.velocity.is_finite() {
                return bad("velocity", format!("{:?}", s.velocity), "must be finite");
            }
            if !s.angular_velocity.is_finite() {
                return bad(
                    "angular_velocity",
                    format!("{:?}", s.angular_velocity),
                    "must be finite",
                );
            }
            let lo = g.origin;
            let hi = g.max();
            for a in 0..3 {
                if layout.periodic[a] {
                    continue;
                }
                if s.position[a] - s.radius * (1.0 - CONTACT_OVERLAP) < lo[a] {
                    return Err(FluidError::SphereLeavesDomain {
                        index: i,
                        centre: s.position.to_array(),
                        radius: s.radius,
                        face: BoxFace::of(a, false).name(),
                    });
                }
                if s.position[a] + s.radius * (1.0 - CONTACT_OVERLAP) > hi[a] {
                    return Err(FluidError::SphereLeavesDomain {
                        index: i,
                        centre: s.position.to_array(),
                        radius: s.radius,
                        face: BoxFace::of(a, true).name(),
                    });
                }
            }
            if let Some(w) = walls {
                let d = w.signed_distance(s.position);
                if d < s.radius * (1.0 - CONTACT_OVERLAP) {
                    return Err(FluidError::SphereOverlapsWall {
                        index: i,
                        centre: s.position.to_array(),
                        radius: s.radius,
                        distance: d,
                    });
                }
            }
        }
        Ok(())
    }

    /// Face index ranges (per axis, possibly wrapped) of component `c` within `r` of `x`.
    fn face_range(layout: &Layout, c: usize, x: DVec3, r: f64) -> [Vec<usize>; 3] {
        let g = layout.grid;
        let fd = layout.faces(c);
        let h = g.spacing;
        [0, 1, 2].map(|a| {
            let off = if a == c { 0.0 } else { 0.5 };
            let lo = ((x[a] - r - g.origin[a]) / h - off).floor() as i64;
            let hi = ((x[a] + r - g.origin[a]) / h - off).ceil() as i64;
            let n = fd.n[a] as i64;
            let mut v = Vec::new();
            if layout.periodic[a] {
                let span = (hi - lo + 1).min(n);
                for t in 0..span {
                    v.push((lo + t).rem_euclid(n) as usize);
                }
            } else {
                for t in lo.max(0)..=hi.min(n - 1) {
                    v.push(t as usize);
                }
            }
            v
        })
    }

    /// Builds rows for `body` (id `id`) over the candidate faces `cand` of component `c`.
    #[allow(clippy::too_many_arguments)]
    fn build_rows_for(
        layout: &Layout,
        base: &[Stencil; 3],
        kind: &mut [Vec<u8>; 3],
        owner: &mut [Vec<u32>; 3],
        body: &Body,
        id: u32,
        cand: &[Vec<usize>; 3],
        c: usize,
        rows: &mut Rows,
        inside_pass: bool,
    ) {
        let fd = layout.faces(c);
        for &k in &cand[2] {
            for &j in &cand[1] {
                for &i in &cand[0] {
                    let idx = fd.idx(i, j, k);
                    let kd = kind[c][idx];
                    if kd == BC_FIXED || kd == SOLID {
                        continue;
                    }
                    let x = layout.face_pos(c, [i, j, k]);
                    if inside_pass {
                        if kd != IB && body.inside(layout, x) {
                            kind[c][idx] = IB;
                            owner[c][idx] = id;
                            rows.inside[c].push(Inside {
                                idx,
                                body: id,
                                value: body.velocity(layout, x)[c],
                                rhs_plain: 0.0,
                            });
                        }
                        continue;
                    }
                    if kd == IB {
                        continue;
                    }
                    let st = &base[c];
                    for d in 0..3 {
                        for up in [false, true] {
                            let (nb, kappa) = if up {
                                match st.up(idx, d) {
                                    Some(g) => (g, st.w[d][idx]),
                                    None => continue,
                                }
                            } else {
                                match st.down(idx, d) {
                                    Some(g) => (g, st.w[d][g]),
                                    None => continue,
                                }
                            };
                            if kappa == 0.0 || kind[c][nb] != IB || owner[c][nb] != id {
                                continue;
                            }
                            let xg = x + layout.min_image(layout.face_pos(c, fd.ijk(nb)), x);
                            let th = body.theta(layout, x, xg);
                            let xs = x + th * (xg - x);
                            rows.closure[c].push(Closure {
                                idx,
                                nb,
                                body: id,
                                kappa,
                                theta: th,
                                value: body.velocity(layout, xs)[c],
                            });
                        }
                    }
                }
            }
        }
    }

    /// Rebuilds the immersed rows of the momentum operators (restoring the previous ones
    /// first); returns which components changed.
    pub fn apply(
        &mut self,
        layout: &Layout,
        base: &[Stencil; 3],
        vel: &mut [Stencil; 3],
        kind: &mut [Vec<u8>; 3],
        spheres: &[SphereKinematics],
        _walls: Option<&dyn SignedDistance>,
    ) -> [bool; 3] {
        let geometry: Vec<(DVec3, f64)> = spheres.iter().map(|s| (s.position, s.radius)).collect();
        let same_geometry = self.applied_once && geometry == self.applied_geometry;
        if self.statics.is_empty()
            && spheres.is_empty()
            && self.rows.inside.iter().all(|v| v.is_empty())
        {
            self.applied_once = true;
            self.applied_geometry = geometry;
            self.spheres = spheres.to_vec();
            return [false; 3];
        }
        if same_geometry {
            // Operator unchanged; refresh the imposed velocities only.
            self.refresh_values(layout, spheres);
            self.spheres = spheres.to_vec();
            return [false; 3];
        }
        self.restore_rows(base, vel, kind);
        let had_rows = self.rows.inside.iter().any(|v| !v.is_empty());
        if self.static_rows.is_none() && !self.statics.is_empty() {
            self.static_rows = Some(self.build_static_rows(layout, base, kind));
        }
        let mut rows = self.static_rows.clone().unwrap_or_default();
        for c in 0..3 {
            for r in &rows.inside[c] {
                kind[c][r.idx] = IB;
                self.owner[c][r.idx] = r.body;
            }
        }
        self.build_sphere_rows(layout, base, kind, spheres, &mut rows);
        self.apply_rows(vel, &rows);
        self.rows = rows;
        self.applied_once = true;
        self.applied_geometry = geometry;
        self.spheres = spheres.to_vec();
        let has_rows = self.rows.inside.iter().any(|v| !v.is_empty())
            || self.rows.closure.iter().any(|v| !v.is_empty());
        let changed = has_rows || had_rows;
        [changed; 3]
    }

    /// Restores the rows and links of the last [`IbState::apply`] to the body-free operators
    /// and face kinds.
    fn restore_rows(
        &mut self,
        base: &[Stencil; 3],
        vel: &mut [Stencil; 3],
        kind: &mut [Vec<u8>; 3],
    ) {
        for c in 0..3 {
            for r in &self.rows.inside[c] {
                kind[c][r.idx] = UNKNOWN;
                self.owner[c][r.idx] = u32::MAX;
                vel[c].diag[r.idx] = base[c].diag[r.idx];
                vel[c].active[r.idx] = base[c].active[r.idx];
            }
            for r in &self.rows.closure[c] {
                vel[c].diag[r.idx] = base[c].diag[r.idx];
            }
        }
        for &(c, d, i) in &self.touched_w {
            vel[c as usize].w[d as usize][i] = base[c as usize].w[d as usize][i];
        }
        self.touched_w.clear();
    }

    /// The rows of the static bodies (computed once: they never move) and each body's torque
    /// reference, the centroid of its interior faces. The face marks are undone; they are
    /// re-applied with the sphere rows.
    fn build_static_rows(
        &mut self,
        layout: &Layout,
        base: &[Stencil; 3],
        kind: &mut [Vec<u8>; 3],
    ) -> Rows {
        let mut rows = Rows::default();
        // All interior faces of every body first, then the closures around them.
        for inside_pass in [true, false] {
            for (bi, b) in self.statics.iter_mut().enumerate() {
                let body = Body::Static(b.sdf.as_ref());
                let mut sum = DVec3::ZERO;
                let mut cnt = 0.0;
                for c in 0..3 {
                    let fd = layout.faces(c);
                    let all = [0, 1, 2].map(|a| (0..fd.n[a]).collect::<Vec<usize>>());
                    let before = rows.inside[c].len();
                    Self::build_rows_for(
                        layout,
                        base,
                        kind,
                        &mut self.owner,
                        &body,
                        bi as u32,
                        &all,
                        c,
                        &mut rows,
                        inside_pass,
                    );
                    for r in &rows.inside[c][before..] {
                        sum += layout.face_pos(c, fd.ijk(r.idx));
                        cnt += 1.0;
                    }
                }
                if inside_pass {
                    b.centre = if cnt > 0.0 { sum / cnt } else { DVec3::ZERO };
                }
            }
        }
        for c in 0..3 {
            for r in &rows.inside[c] {
                kind[c][r.idx] = UNKNOWN;
                self.owner[c][r.idx] = u32::MAX;
            }
        }
        rows
    }

    /// Adds the rows of the spheres (interior faces of all of them first, then the closures)
    /// to `rows` and drops the closures whose face became interior to another body.
    fn build_sphere_rows(
        &mut self,
        layout: &Layout,
        base: &[Stencil; 3],
        kind: &mut [Vec<u8>; 3],
        spheres: &[SphereKinematics],
        rows: &mut Rows,
    ) {
        let ns = self.statics.len() as u32;
        for pass in [true, false] {
            for (si, s) in spheres.iter().enumerate() {
                let body = Body::Sphere(s);
                let id = ns + si as u32;
                let h = layout.grid.spacing;
                for c in 0..3 {
                    let cand = Self::face_range(layout, c, s.position, s.radius + 1.5 * h);
                    Self::build_rows_for(
                        layout,
                        base,
                        kind,
                        &mut self.owner,
                        &body,
                        id,
                        &cand,
                        c,
                        rows,
                        pass,
                    );
                }
            }
        }
        for c in 0..3 {
            let kc = &kind[c];
            rows.closure[c].retain(|r| kc[r.idx] != IB);
        }
    }

    /// Writes `rows` into the momentum operators: interior faces become fixed identity rows
    /// (their links removed and remembered in `touched_w`), closures add `κ (1/θ − 1)` to
    /// the diagonal.
    fn apply_rows(&mut self, vel: &mut [Stencil; 3], rows: &Rows) {
        for c in 0..3 {
            let st = &mut vel[c];
            for r in &rows.inside[c] {
                st.diag[r.idx] = st.fixed_diag;
                st.active[r.idx] = false;
                for d in 0..3 {
                    if st.w[d][r.idx] != 0.0 {
                        st.w[d][r.idx] = 0.0;
                        self.touched_w.push((c as u8, d as u8, r.idx));
                    }
                    if let Some(m) = st.down(r.idx, d) {
                        if st.w[d][m] != 0.0 {
                            st.w[d][m] = 0.0;
                            self.touched_w.push((c as u8, d as u8, m));
                        }
                    }
                }
            }
            for r in &rows.closure[c] {
                st.diag[r.idx] += r.kappa * (1.0 / r.theta - 1.0);
            }
            st.finalize();
        }
    }

    /// Rebuilds the pressure operator from `pbase` with the faces inside bodies removed (the
    /// body surface becomes a no-flux boundary of the projection, so the projected velocity
    /// keeps the rigid motion of eq 3 exactly); cells left without links become inactive.
    /// Returns the null space of the new operator.
    pub fn apply_pressure(
        &mut self,
        layout: &Layout,
        pbase: &Stencil,
        pst: &mut Stencil,
        null_base: &Nullspace,
    ) -> Nullspace {
        for &i in &self.p_touched_cells {
            pst.diag[i] = pbase.diag[i];
            pst.active[i] = pbase.active[i];
        }
        for &(d, i) in &self.p_touched_w {
            pst.w[d as usize][i] = pbase.w[d as usize][i];
        }
        self.p_touched_cells.clear();
        self.p_touched_w.clear();
        for c in 0..3 {
            let fd = layout.faces(c);
            for r in &self.rows.inside[c] {
                let (lo, hi) = face_cells(layout, c, fd.ijk(r.idx));
                if let (Some(l), Some(h)) = (lo, hi) {
                    if l == h {
                        continue;
                    }
                    let w = pst.w[c][l];
                    if w != 0.0 {
                        pst.w[c][l] = 0.0;
                        pst.diag[l] -= w;
                        pst.diag[h] -= w;
                        self.p_touched_w.push((c as u8, l));
                        self.p_touched_cells.push(l);
                        self.p_touched_cells.push(h);
                    }
                }
            }
        }
        let mut null = null_base.clone();
        for &i in &self.p_touched_cells {
            if pst.active[i] && pst.diag[i] <= 1e-9 * pbase.diag[i] {
                pst.active[i] = false;
                pst.diag[i] = 1.0;
            }
        }
        self.seal_floating_slivers(pst, pbase);
        pst.finalize();
        if !null.is_empty() {
            for &i in &self.p_touched_cells {
                if !pst.active[i] && null.comp[i] != u32::MAX {
                    null.count[null.comp[i] as usize] -= 1;
                    null.comp[i] = u32::MAX;
                }
            }
        }
        null
    }

    /// Deactivates the small groups of cut cells that the removed links cut off from the rest
    /// of the pressure domain without any boundary condition (fluid slivers trapped where
    /// spheres touch at an angle to the grid, or between a sphere and a wall): each such group
    /// is a floating pure-Neumann block that makes the pressure operator singular on a domain
    /// with given pressures (the MG-PCG solve then breaks down). A group is looked for from
    /// every touched cell, by flood fill over the remaining links up to
    /// `SLIVER_MAX_CELLS` cells; a group that reaches no more cells and has no boundary term in
    /// its diagonal is taken out of the solve (its pressure is not needed: no face it
    /// shares with the rest of the flow is open). Restored with the other touched cells.
    fn seal_floating_slivers(&mut self, pst: &mut Stencil, pbase: &Stencil) {
        const SLIVER_MAX_CELLS: usize = 64;
        let n = pst.diag.len();
        // Cell → index of the flood fill that reached it (every earlier fill was open or sealed).
        let mut seen: std::collections::HashMap<usize, usize> = std::collections::HashMap::new();
        let starts: Vec<usize> = self.p_touched_cells.clone();
        let mut group: Vec<usize> = Vec::new();
        let mut stack: Vec<usize> = Vec::new();
        for (fill, &start) in starts.iter().enumerate() {
            if start >= n || !pst.active[start] || seen.contains_key(&start) {
                continue;
            }
            group.clear();
            stack.clear();
            stack.push(start);
            seen.insert(start, fill);
            let mut open = false;
            'fill: while let Some(i) = stack.pop() {
                group.push(i);
                if group.len() > SLIVER_MAX_CELLS {
                    open = true;
                    break;
                }
                let mut links = 0.0;
                for d in 0..3 {
                    for (nb, w) in [
                        (pst.up(i, d), pst.w[d][i]),
                        (pst.down(i, d), pst.down(i, d).map_or(0.0, |j| pst.w[d][j])),
                    ] {
                        if let Some(j) = nb {
                            if w != 0.0 && pst.active[j] {
                                links += w.abs();
                                match seen.get(&j) {
                                    None => {
                                        seen.insert(j, fill);
                                        stack.push(j);
                                    }
                                    // Reached an earlier (open) fill: connected to the flow.
                                    Some(&f) if f != fill => {
                                        open = true;
                                        break 'fill;
                                    }
                                    Some(_) => {}
                                }
                            }
                        }
                    }
                }
                // A boundary term (given pressure) remains in the diagonal beyond the links.
                if pst.diag[i] - links > 1e-9 * pbase.diag[i].abs() {
                    open = true;
                    break;
                }
            }
            if open {
                continue;
            }
            for &i in &group {
                pst.active[i] = false;
                pst.diag[i] = 1.0;
                self.p_touched_cells.push(i);
            }
        }
    }

    /// Cells next to body rows with the factor `s_i ∈ (0, 1]` by which the body reduces the
    /// cell's diagonal of the pressure Schur complement `D A⁻¹ G` (estimated with the
    /// diagonals of the momentum operators, relative to the body-free operator). Dividing the
    /// rotational correction `μ∇·u*` by `s_i` is a Jacobi preconditioner for the
    /// pressure iteration near bodies: cut cells whose open faces are tied to the surface by
    /// strong closures otherwise converge very slowly to the steady state. It vanishes with
    /// ∇·u*, so the steady solution is unchanged.
    pub fn schur_scaling(
        &self,
        layout: &Layout,
        base: &[Stencil; 3],
        vel: &[Stencil; 3],
        pbase: &Stencil,
        kind: &[Vec<u8>; 3],
    ) -> Vec<(usize, f64)> {
        let mut cells: Vec<usize> = Vec::new();
        for c in 0..3 {
            let fd = layout.faces(c);
            let push = |idx: usize, cells: &mut Vec<usize>| {
                let (lo, hi) = face_cells(layout, c, fd.ijk(idx));
                cells.extend(lo);
                cells.extend(hi);
            };
            for r in &self.rows.inside[c] {
                push(r.idx, &mut cells);
            }
            for r in &self.rows.closure[c] {
                push(r.idx, &mut cells);
            }
        }
        cells.sort_unstable();
        cells.dedup();
        let cd = layout.cells();
        let mut out = Vec::with_capacity(cells.len());
        for &i in &cells {
            if !pbase.active[i] {
                continue;
            }
            let ijk = cd.ijk(i);
            let mut num = 0.0;
            let mut den = 0.0;
            for c in 0..3 {
                let fd = layout.faces(c);
                for up in [false, true] {
                    let mut f = ijk;
                    if up {
                        f[c] += 1;
                        if f[c] == fd.n[c] {
                            f[c] = 0;
                        }
                    }
                    let idx = fd.idx(f[0], f[1], f[2]);
                    let k = kind[c][idx];
                    if k == BC_FIXED || k == SOLID || !base[c].active[idx] {
                        continue;
                    }
                    let (lo, hi) = face_cells(layout, c, f);
                    let w = match (lo, hi) {
                        (Some(l), Some(h)) if l != h => pbase.w[c][l],
                        (Some(_), Some(_)) => continue,
                        _ => 2.0 * layout.grid.spacing,
                    };
                    den += w;
                    if k != IB {
                        num += w * base[c].diag[idx] / vel[c].diag[idx];
                    }
                }
            }
            if den > 0.0 {
                let s = (num / den).clamp(SCHUR_MIN, 1.0);
                if s < 1.0 {
                    out.push((i, s));
                }
            }
        }
        out
    }

    /// Updates the imposed velocities for unchanged geometry (new v, ω).
    fn refresh_values(&mut self, layout: &Layout, spheres: &[SphereKinematics]) {
        let ns = self.statics.len();
        for c in 0..3 {
            let fd = layout.faces(c);
            for r in self.rows.inside[c].iter_mut() {
                if (r.body as usize) >= ns {
                    let s = &spheres[r.body as usize - ns];
                    let x = layout.face_pos(c, fd.ijk(r.idx));
                    r.value = s.velocity_at(layout.min_image(x, s.position))[c];
                }
            }
            for r in self.rows.closure[c].iter_mut() {
                if (r.body as usize) >= ns {
                    let s = &spheres[r.body as usize - ns];
                    let x = layout.face_pos(c, fd.ijk(r.idx));
                    let xg = x + layout.min_image(layout.face_pos(c, fd.ijk(r.nb)), x);
                    let xs = x + r.theta * (xg - x);
                    r.value = s.velocity_at(layout.min_image(xs, s.position))[c];
                }
            }
        }
    }

    /// Imposes the body rows on the right-hand side of component `c` (keeping the plain
    /// values for the loads).
    pub fn set_rhs(&mut self, c: usize, rhs: &mut [f64], fixed_diag: f64) {
        for r in self.rows.inside[c].iter_mut() {
            r.rhs_plain = rhs[r.idx];
        }
        for r in &self.rows.closure[c] {
            rhs[r.idx] += r.kappa / r.theta * r.value;
        }
        for r in &self.rows.inside[c] {
            rhs[r.idx] = fixed_diag * r.value;
        }
    }

    /// Loads from the discrete momentum balance (module docs); `coef = (a0, a1, a2)/Δt`.
    #[allow(clippy::too_many_arguments)]
    pub fn compute_loads(
        &mut self,
        layout: &Layout,
        base: &[Stencil; 3],
        ustar: &[Vec<f64>; 3],
        un: &[Vec<f64>; 3],
        uo: &[Vec<f64>; 3],
        coef: (f64, f64, f64),
        rho: f64,
    ) {
        let ns = self.statics.len();
        let nb = ns + self.spheres.len();
        let mut f = vec![DVec3::ZERO; nb];
        let mut t = vec![DVec3::ZERO; nb];
        let centre = |b: usize| -> DVec3 {
            if b < ns {
                self.statics[b].centre
            } else {
                self.spheres[b - ns].position
            }
        };
        for c in 0..3 {
            let fd = layout.faces(c);
            let st = &base[c];
            let us = &ustar[c];
            let mut e = DVec3::ZERO;
            e[c] = 1.0;
            for r in &self.rows.inside[c] {
                let i = r.idx;
                // Plain row applied to u*.
                let mut au = st.diag[i] * us[i];
                for d in 0..3 {
                    if let Some(g) = st.up(i, d) {
                        au -= st.w[d][i] * us[g];
                    }
                    if let Some(g) = st.down(i, d) {
                        au -= st.w[d][g] * us[g];
                    }
                }
                let res = au - r.rhs_plain;
                let inertia = st.vol[i] * (coef.0 * us[i] + coef.1 * un[c][i] + coef.2 * uo[c][i]);
                let q = res - inertia;
                let b = r.body as usize;
                let x = layout.face_pos(c, fd.ijk(i));
                let arm = layout.min_image(x, centre(b));
                f[b] -= rho * q * e;
                t[b] -= rho * q * arm.cross(e);
            }
            for r in &self.rows.closure[c] {
                let i = r.idx;
                let res = r.kappa * (us[i] - us[r.nb]) - r.kappa / r.theta * (us[i] - r.value);
                let b = r.body as usize;
                let x = layout.face_pos(c, fd.ijk(i));
                let arm = layout.min_image(x, centre(b));
                f[b] -= rho * res * e;
                t[b] -= rho * res * arm.cross(e);
            }
        }
        self.static_loads = (0..ns)
            .map(|b| HydroLoad {
                force: f[b],
                torque: t[b],
            })
            .collect();
        self.loads = (ns..nb)
            .map(|b| HydroLoad {
                force: f[b],
                torque: t[b],
            })
            .collect();
    }

    /// Records the spheres of a completed step.
    pub fn commit(&mut self, spheres: &[SphereKinematics]) {
        self.spheres = spheres.to_vec();
    }

    /// The evolving immersed-body state of a checkpoint (`solver::snapshot`).
    pub(crate) fn snapshot(&self) -> IbSnapshot {
        IbSnapshot {
            applied: self.applied_once,
            spheres: self.spheres.clone(),
            loads: self.loads.clone(),
            static_loads: self.static_loads.clone(),
        }
    }

    /// Undoes the rows of the last [`IbState::apply`] on `vel` and `kind` and forgets them, so
    /// that the next `apply` rebuilds every row (the first step of a restore; the pressure
    /// entries it touched stay recorded so that `apply_pressure` restores them).
    pub(crate) fn forget_rows(
        &mut self,
        base: &[Stencil; 3],
        vel: &mut [Stencil; 3],
        kind: &mut [Vec<u8>; 3],
    ) {
        self.restore_rows(base, vel, kind);
        self.rows = Rows::default();
        self.applied_once = false;
        self.applied_geometry.clear();
    }

    /// Installs the kinematics and loads of a checkpoint after the rows were rebuilt for them.
    pub(crate) fn set_checkpoint_values(&mut self, snap: &IbSnapshot) {
        self.spheres.clone_from(&snap.spheres);
        self.loads.clone_from(&snap.loads);
        if snap.static_loads.len() == self.static_loads.len() {
            self.static_loads.clone_from(&snap.static_loads);
        }
    }

    /// Number of static immersed bodies.
    pub(crate) fn static_count(&self) -> usize {
        self.statics.len()
    }
}

/// The evolving state of the immersed spheres in a checkpoint: the kinematics of the last
/// step (its operator rows are rebuilt from them) and the loads it computed.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct IbSnapshot {
    /// Whether the rows were ever applied (false before the first step).
    pub applied: bool,
    /// Sphere kinematics of the last step.
    pub spheres: Vec<SphereKinematics>,
    /// Loads on the spheres of the last step.
    pub loads: Vec<HydroLoad>,
    /// Loads on the static bodies of the last step.
    pub static_loads: Vec<HydroLoad>,
}
