//! The narrow interface between a fluid and a particle system (DESIGN §2): sphere kinematics
//! in, hydrodynamic loads out, each side's stable step. Spheres are addressed by id: a
//! particle side lists its spheres in ascending id order and takes the loads in that order,
//! however it stores them.

use glam::{DMat3, DVec3};
use serde::{Deserialize, Serialize};

use crate::lubrication::WallGap;

/// One sphere as the coupler sees it (the particle side's output, the fluid side's input).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SphereState {
    /// Stable id.
    pub id: u64,
    /// Centre (m).
    pub position: DVec3,
    /// Velocity (m/s).
    pub velocity: DVec3,
    /// Angular velocity (rad/s).
    pub omega: DVec3,
    /// Radius (m).
    pub radius: f64,
    /// Mass (kg).
    pub mass: f64,
}

impl SphereState {
    /// Volume `(4/3) π a³` (m³).
    pub fn volume(&self) -> f64 {
        4.0 / 3.0 * std::f64::consts::PI * self.radius.powi(3)
    }

    /// Density `m / V` (kg/m³).
    pub fn density(&self) -> f64 {
        self.mass / self.volume()
    }
}

/// Hydrodynamic force and torque on one sphere (eq 4; torque about its centre).
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize, Deserialize)]
pub struct Load {
    /// Force (N).
    pub force: DVec3,
    /// Torque (N m).
    pub torque: DVec3,
}

/// Self-resistance of a sphere: `F = −c_v v`, `T = −c_ω ω` for its own motion relative to the
/// fluid (Stokes: `c_v = 6πμa`, `c_ω = 8πμa³`).
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize, Deserialize)]
pub struct Resistance {
    /// Translational resistance c_v (kg/s).
    pub translational: f64,
    /// Rotational resistance c_ω (kg m²/s).
    pub rotational: f64,
}

impl Resistance {
    /// Stokes resistances of a sphere of radius `a` in a fluid of dynamic viscosity `mu`:
    /// `6πμa` and `8πμa³` (Stokes 1851; Lamb).
    pub fn stokes(mu: f64, a: f64) -> Self {
        let pi = std::f64::consts::PI;
        Self {
            translational: 6.0 * pi * mu * a,
            rotational: 8.0 * pi * mu * a * a * a,
        }
    }
}

/// The load a particle side applies over one coupling interval, linearised in the sphere's
/// own velocity (DESIGN §1): `F(v) = force − (c_v I + K) (v − velocity)`, `T(ω) = torque −
/// c_ω (ω − omega)`, `K` the lubrication corrections' `Σ c n nᵀ` ([`crate::lubrication`]).
/// With zero resistances it is the held load of the strict scheme.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct LinearisedLoad {
    /// Load at the linearisation point (N, N m), buoyancy correction included.
    pub load: Load,
    /// Velocity the load was computed with (m/s).
    pub velocity: DVec3,
    /// Angular velocity the load was computed with (rad/s).
    pub omega: DVec3,
    /// Resistance of the linearisation (zero: held load).
    pub resistance: Resistance,
    /// Anisotropic translational resistance `K` (symmetric, kg/s): the normal lubrication
    /// corrections; zero away from walls and other spheres.
    pub lubrication: DMat3,
}

impl Default for LinearisedLoad {
    /// Zero load and zero resistances (glam's `DMat3::default()` is the identity, not zero).
    fn default() -> Self {
        Self {
            load: Load::default(),
            velocity: DVec3::ZERO,
            omega: DVec3::ZERO,
            resistance: Resistance::default(),
            lubrication: DMat3::ZERO,
        }
    }
}

impl LinearisedLoad {
    /// Force at velocity `v`.
    pub fn force_at(&self, v: DVec3) -> DVec3 {
        let dv = v - self.velocity;
        self.load.force - self.resistance.translational * dv - self.lubrication * dv
    }

    /// Torque at angular velocity `w`.
    pub fn torque_at(&self, w: DVec3) -> DVec3 {
        self.load.torque - self.resistance.rotational * (w - self.omega)
    }
}

/// An error of one side, wrapped by the coupler with the step and time.
#[derive(Debug)]
pub enum SideError {
    /// From fluid-ib.
    Fluid(fluid_ib::FluidError),
    /// From dem-bonds.
    Dem(dem_bonds::DemError),
    /// From another implementation (mocks, foreign solvers).
    Other(String),
}

impl From<fluid_ib::FluidError> for SideError {
    fn from(e: fluid_ib::FluidError) -> Self {
        SideError::Fluid(e)
    }
}

impl From<dem_bonds::DemError> for SideError {
    fn from(e: dem_bonds::DemError) -> Self {
        SideError::Dem(e)
    }
}

/// The fluid side of the coupling: advances the flow with the spheres' rigid motion imposed
/// (eq 3) and reports the hydrodynamic loads (eq 4).
pub trait FluidSide {
    /// Advances the flow by `dt` with the given spheres (ascending id order); afterwards
    /// [`FluidSide::loads`] has one load per sphere, in the same order.
    fn advance(&mut self, dt: f64, spheres: &[SphereState]) -> Result<(), SideError>;
    /// Loads of the last [`FluidSide::advance`], one per sphere passed to it. The force is the
    /// whole momentum exchange of eq 4 including the enclosed fluid's body force (Uhlmann 2005):
    /// the coupler adds the buoyancy correction `−ρ_f V_p g` itself.
    fn loads(&self) -> &[Load];
    /// Largest stable step of the flow with these spheres (CFL, eq 10); `+∞` if none limits.
    fn stable_dt(&self, spheres: &[SphereState]) -> f64;
    /// Fluid density ρ_f (kg/m³).
    fn density(&self) -> f64;
    /// Dynamic viscosity μ (Pa s).
    fn viscosity(&self) -> f64;
    /// Simulated time of the flow (s).
    fn time(&self) -> f64;
    /// The fluid velocity at `x` (m/s), for the slip velocity in eqs 13–14 and the output.
    fn velocity_at(&self, x: DVec3) -> DVec3;
    /// Distance from `x` to the nearest static wall (m), `+∞` without walls: used by the
    /// wall-corrected resistance model.
    fn wall_distance(&self, x: DVec3) -> f64;
    /// Hands the fluid a force `force` (N) for the next [`FluidSide::advance`] only, spread
    /// over the whole fluid: the large-interval scheme returns the momentum its linearised
    /// loads gave the spheres beyond the computed ones. A fluid that is a momentum reservoir
    /// (the mocks) ignores it.
    fn add_momentum(&mut self, force: DVec3);
    /// Grid spacing h (m) the loads are resolved on; 0 for a fluid that resolves every gap
    /// (the analytic mocks), which turns the lubrication correction off.
    fn grid_spacing(&self) -> f64 {
        0.0
    }
    /// The static walls within `range` (m) of the surface of a sphere at `x` of radius `a`:
    /// gap and normal of each (cleared first). The default takes the nearest wall of
    /// [`FluidSide::wall_distance`] with its normal by central differences.
    fn wall_gaps(&self, x: DVec3, a: f64, range: f64, out: &mut Vec<WallGap>) {
        out.clear();
        let d = self.wall_distance(x);
        if !(d.is_finite() && d - a <= range) {
            return;
        }
        if let Some(normal) = sdf_normal(|p| self.wall_distance(p), x, a) {
            out.push(WallGap { gap: d - a, normal });
        }
    }
}

/// Unit gradient of a distance function at `x` by central differences of step `1e-4 a`, or
/// `None` where it vanishes (a ridge of the distance field).
pub fn sdf_normal(f: impl Fn(DVec3) -> f64, x: DVec3, a: f64) -> Option<DVec3> {
    let e = 1e-4 * a;
    let g = DVec3::new(
        f(x + DVec3::X * e) - f(x - DVec3::X * e),
        f(x + DVec3::Y * e) - f(x - DVec3::Y * e),
        f(x + DVec3::Z * e) - f(x - DVec3::Z * e),
    );
    g.try_normalize()
}

/// The particle side of the coupling: spheres with stable ids, loads in, DEM substeps.
pub trait ParticleSide {
    /// Writes every sphere's state into `out` (cleared first), in ascending id order.
    fn spheres(&self, out: &mut Vec<SphereState>);
    /// Sets the fluid loads, one per sphere in the order of [`ParticleSide::spheres`]; they
    /// hold (linearised) until the next call.
    fn set_fluid_loads(&mut self, loads: &[LinearisedLoad]) -> Result<(), SideError>;
    /// The particle time step Δt_DEM (s) (eq 11 and the bond criteria).
    fn dt(&self) -> f64;
    /// Advances `n` steps of [`ParticleSide::dt`].
    fn advance(&mut self, n: u64) -> Result<(), SideError>;
    /// The body-force acceleration the particle side applies (`m g`, m/s²).
    fn gravity(&self) -> DVec3;
    /// Simulated time (s).
    fn time(&self) -> f64;
    /// The bonded sphere pairs by id (each pair once, lower id first; cleared first): they
    /// get no lubrication correction. The default has none.
    fn bonded_pairs(&self, out: &mut Vec<[u64; 2]>) {
        out.clear();
    }
}
