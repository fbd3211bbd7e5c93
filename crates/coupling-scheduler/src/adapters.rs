//! Adapters joining the two solver crates to the coupler's interface: [`FluidIbSide`] wraps a
//! `fluid_ib::FluidSolver`, [`DemSide`] a `dem_bonds::DemSystem`. They use only the solvers'
//! public API.

use dem_bonds::DemSystem;
use fluid_ib::{BoxFace, FluidSolver, SphereKinematics};
use glam::{DMat3, DVec3};

use crate::interface::{FluidSide, LinearisedLoad, Load, ParticleSide, SideError, SphereState};
use crate::lubrication::WallGap;

/// The fluid side: a `fluid_ib::FluidSolver` and (optionally) the static walls it was built
/// with, for the wall distance of the resistance model.
pub struct FluidIbSide {
    solver: FluidSolver,
    walls: Option<geometry::Geometry>,
    kin: Vec<SphereKinematics>,
    loads: Vec<Load>,
    hold: Option<FlowRateHold>,
}

/// A flow rate held through a periodic axis by adjusting the driving body force after every
/// step (a syringe pump in a periodic channel).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FlowRateHold {
    /// The periodic axis.
    pub axis: usize,
    /// Target volumetric flow rate (m³/s).
    pub flow_rate: f64,
}

impl FluidIbSide {
    /// Wraps a solver; `walls` should be the geometry given to its builder (box-face walls
    /// are found from its boundary conditions).
    pub fn new(solver: FluidSolver, walls: Option<geometry::Geometry>) -> Self {
        Self {
            solver,
            walls,
            kin: Vec::new(),
            loads: Vec::new(),
            hold: None,
        }
    }

    /// Holds the flow rate through the periodic `axis` at `flow_rate` (m³/s): after every step
    /// the driving body acceleration along the axis is scaled by `√(Q_target/Q)` (clamped to
    /// [0.5, 2]), which converges geometrically for the linear (Stokes) response and follows a
    /// changing resistance (a clogging rod). The initial drive is the fully developed duct (or
    /// slot) flow's for the box cross-section (White eq 3-48).
    pub fn hold_flow_rate(&mut self, axis: usize, flow_rate: f64) -> Result<(), SideError> {
        let bc = *self.solver.boundary_conditions();
        if axis > 2 || !bc.periodic_axes()[axis] || !(flow_rate.is_finite() && flow_rate > 0.0) {
            return Err(SideError::Other(format!(
                "a held flow rate needs a periodic axis and a finite flow rate > 0 (axis {axis}, {flow_rate:e} m3/s)"
            )));
        }
        let l = self.solver.grid().lengths();
        let (t1, t2) = ((axis + 1) % 3, (axis + 2) % 3);
        let mu = self.solver.fluid().dynamic_viscosity();
        let per = bc.periodic_axes();
        // Q per unit pressure gradient of the cross-section.
        let q1 = match (per[t1], per[t2]) {
            (false, false) => fluid_ib::duct_flow_rate(0.5 * l[t1], 0.5 * l[t2], 1.0, mu),
            (true, false) => l[t1] * l[t2].powi(3) / (12.0 * mu),
            (false, true) => l[t2] * l[t1].powi(3) / (12.0 * mu),
            (true, true) => {
                return Err(SideError::Other(
                    "a held flow rate needs walls across the flow".into(),
                ));
            }
        };
        let mut g = self.solver.fluid().body_acceleration;
        g[axis] = flow_rate / q1 / self.solver.fluid().density;
        self.solver.set_body_acceleration(g)?;
        self.hold = Some(FlowRateHold { axis, flow_rate });
        Ok(())
    }

    /// The held flow rate, if any.
    pub fn flow_rate_hold(&self) -> Option<FlowRateHold> {
        self.hold
    }

    /// The solver.
    pub fn solver(&self) -> &FluidSolver {
        &self.solver
    }

    /// The solver, mutable.
    pub fn solver_mut(&mut self) -> &mut FluidSolver {
        &mut self.solver
    }

    /// Distance from `x` to the nearest no-slip or moving-wall face of the box (m).
    fn box_wall_distance(&self, x: DVec3) -> f64 {
        let g = self.solver.grid();
        let (lo, hi) = (g.origin, g.max());
        let bc = self.solver.boundary_conditions();
        let mut d = f64::INFINITY;
        for axis in 0..3 {
            if bc.get(BoxFace::of(axis, false)).is_wall() {
                d = d.min(x[axis] - lo[axis]);
            }
            if bc.get(BoxFace::of(axis, true)).is_wall() {
                d = d.min(hi[axis] - x[axis]);
            }
        }
        d
    }
}

fn kinematics(s: &SphereState) -> SphereKinematics {
    SphereKinematics {
        position: s.position,
        velocity: s.velocity,
        angular_velocity: s.omega,
        radius: s.radius,
    }
}

impl FluidSide for FluidIbSide {
    fn advance(&mut self, dt: f64, spheres: &[SphereState]) -> Result<(), SideError> {
        self.kin.clear();
        self.kin.extend(spheres.iter().map(kinematics));
        self.solver.advance(dt, &self.kin)?;
        if let Some(h) = self.hold {
            let g = self.solver.grid();
            let mid = 0.5 * (g.origin[h.axis] + g.max()[h.axis]);
            let q = self.solver.flow_rate(h.axis, mid)?;
            let factor = if q > 0.0 {
                (h.flow_rate / q).sqrt().clamp(0.5, 2.0)
            } else {
                2.0
            };
            let mut acc = self.solver.fluid().body_acceleration;
            acc[h.axis] *= factor;
            self.solver.set_body_acceleration(acc)?;
        }
        self.loads.clear();
        self.loads.extend(self.solver.loads().iter().map(|l| Load {
            force: l.force,
            torque: l.torque,
        }));
        Ok(())
    }

    fn loads(&self) -> &[Load] {
        &self.loads
    }

    fn stable_dt(&self, spheres: &[SphereState]) -> f64 {
        // The solver's CFL step from its field (eq 10, with advection), and the spheres'
        // surface speeds: a sphere moves at most `cfl_target` cells per step whether or not
        // the flow is advected (in Stokes flow this is the only limit: the immersed boundary
        // is placed where the sphere is at the step's start).
        let mut dt = self.solver.stable_dt();
        let num = self.solver.numerics();
        let s = spheres
            .iter()
            .map(|s| s.velocity.length() + s.omega.length() * s.radius)
            .fold(0.0, f64::max);
        if s > 0.0 {
            dt = dt.min(num.cfl_target * self.solver.grid().spacing / s);
        }
        dt
    }

    fn density(&self) -> f64 {
        self.solver.fluid().density
    }

    fn viscosity(&self) -> f64 {
        self.solver.fluid().dynamic_viscosity()
    }

    fn time(&self) -> f64 {
        self.solver.time()
    }

    fn velocity_at(&self, x: DVec3) -> DVec3 {
        self.solver.velocity_at(x).unwrap_or(DVec3::NAN)
    }

    fn wall_distance(&self, x: DVec3) -> f64 {
        let d = self.box_wall_distance(x);
        match &self.walls {
            Some(g) if !g.walls.is_empty() => d.min(g.signed_distance(x)),
            _ => d,
        }
    }

    fn add_momentum(&mut self, force: DVec3) {
        self.solver.add_momentum(force);
    }

    fn grid_spacing(&self) -> f64 {
        self.solver.grid().spacing
    }

    /// Each no-slip or moving box face, and every face, edge and vertex of the geometry's walls
    /// within range (`geometry::Shape::for_each_contact`, the DEM's wall-contact query), all
    /// with exact normals.
    fn wall_gaps(&self, x: DVec3, a: f64, range: f64, out: &mut Vec<WallGap>) {
        out.clear();
        let g = self.solver.grid();
        let (lo, hi) = (g.origin, g.max());
        let bc = self.solver.boundary_conditions();
        for axis in 0..3 {
            for (upper, d) in [(false, x[axis] - lo[axis]), (true, hi[axis] - x[axis])] {
                if bc.get(BoxFace::of(axis, upper)).is_wall() && d - a <= range {
                    let mut normal = DVec3::ZERO;
                    normal[axis] = if upper { -1.0 } else { 1.0 };
                    out.push(WallGap { gap: d - a, normal });
                }
            }
        }
        if let Some(geo) = &self.walls {
            for w in &geo.walls {
                w.shape.for_each_contact(x, a + range, &mut |c| {
                    out.push(WallGap {
                        gap: c.distance - a,
                        normal: c.normal,
                    })
                });
            }
        }
    }
}

/// The particle side: a `dem_bonds::DemSystem`. Loads are mapped by sphere id (the DEM
/// re-sorts its storage at neighbour-list rebuilds); the linearised part goes to
/// `DemSystem::set_external_drag` (exact in the kicks).
pub struct DemSide {
    sys: DemSystem,
    force: Vec<DVec3>,
    torque: Vec<DVec3>,
    cv: Vec<f64>,
    cw: Vec<f64>,
    lub: Vec<DMat3>,
}

impl DemSide {
    /// Wraps a DEM system.
    pub fn new(sys: DemSystem) -> Self {
        Self {
            sys,
            force: Vec::new(),
            torque: Vec::new(),
            cv: Vec::new(),
            cw: Vec::new(),
            lub: Vec::new(),
        }
    }

    /// The DEM system.
    pub fn system(&self) -> &DemSystem {
        &self.sys
    }

    /// The DEM system, mutable.
    pub fn system_mut(&mut self) -> &mut DemSystem {
        &mut self.sys
    }
}

impl ParticleSide for DemSide {
    fn spheres(&self, out: &mut Vec<SphereState>) {
        let s = self.sys.spheres();
        let n = s.len();
        out.clear();
        let state = |k: usize| SphereState {
            id: s.id[k],
            position: s.position[k],
            velocity: s.velocity[k],
            omega: s.omega[k],
            radius: s.radius[k],
            mass: s.mass[k],
        };
        if s.id.iter().all(|&id| (id as usize) < n) {
            out.resize(
                n,
                SphereState {
                    id: 0,
                    position: DVec3::ZERO,
                    velocity: DVec3::ZERO,
                    omega: DVec3::ZERO,
                    radius: 0.0,
                    mass: 0.0,
                },
            );
            for k in 0..n {
                out[s.id[k] as usize] = state(k);
            }
        } else {
            out.extend((0..n).map(state));
            out.sort_by_key(|x| x.id);
        }
    }

    fn set_fluid_loads(&mut self, loads: &[LinearisedLoad]) -> Result<(), SideError> {
        let n = self.sys.spheres().len();
        if loads.len() != n {
            return Err(SideError::Other(format!(
                "{} loads for {n} spheres",
                loads.len()
            )));
        }
        self.force.resize(n, DVec3::ZERO);
        self.torque.resize(n, DVec3::ZERO);
        self.cv.resize(n, 0.0);
        self.cw.resize(n, 0.0);
        self.lub.resize(n, DMat3::ZERO);
        let mut any_tensor = false;
        let ids = &self.sys.spheres().id;
        let mut any_drag = false;
        // Loads are in ascending id order; storage slot k holds id ids[k].
        let dense = ids.iter().all(|&id| (id as usize) < n);
        let mut sorted = Vec::new();
        if !dense {
            sorted = ids.clone();
            sorted.sort_unstable();
        }
        let rank = |id: u64| {
            if dense {
                id as usize
            } else {
                sorted.binary_search(&id).expect("id present")
            }
        };
        for k in 0..n {
            let l = &loads[rank(ids[k])];
            let (cv, cw) = (l.resistance.translational, l.resistance.rotational);
            any_drag |= cv != 0.0 || cw != 0.0;
            // F(v) = F_n − (C + K) (v − v_n) = (F_n + (C + K) v_n) − (C + K) v.
            self.force[k] = l.load.force + cv * l.velocity + l.lubrication * l.velocity;
            self.torque[k] = l.load.torque + cw * l.omega;
            self.cv[k] = cv;
            self.cw[k] = cw;
            self.lub[k] = l.lubrication;
            any_tensor |= l.lubrication != DMat3::ZERO;
        }
        self.sys.set_external_loads(&self.force, &self.torque)?;
        if any_tensor {
            self.sys
                .set_external_drag_tensor(&self.cv, &self.lub, &self.cw)?;
        } else if any_drag || !self.sys.external_drag().is_empty() {
            self.sys.set_external_drag(&self.cv, &self.cw)?;
        }
        Ok(())
    }

    fn dt(&self) -> f64 {
        self.sys.dt()
    }

    fn advance(&mut self, n: u64) -> Result<(), SideError> {
        self.sys.advance(n)?;
        Ok(())
    }

    fn gravity(&self) -> DVec3 {
        self.sys.config().gravity
    }

    fn time(&self) -> f64 {
        self.sys.time()
    }

    fn bonded_pairs(&self, out: &mut Vec<[u64; 2]>) {
        out.clear();
        out.extend(
            self.sys
                .bonds()
                .iter()
                .filter(|b| !b.broken)
                .map(|b| [b.a, b.b]),
        );
    }
}
