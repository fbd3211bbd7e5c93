//! Small analytic implementations of both sides, for the coupler's own tests and examples:
//! a Stokes-drag "fluid" (`F = −6πμa (v − u)`, `T = −8πμa³ (ω − Ω)` in a uniform flow `u`
//! with uniform rotation rate `Ω`) and free point spheres integrated exactly. Their coupled
//! ODE has a closed-form solution, so the time integration across substeps is checked
//! exactly, without a grid.

use glam::DVec3;

use crate::interface::{
    FluidSide, LinearisedLoad, Load, ParticleSide, Resistance, SideError, SphereState,
};

/// A uniform Stokes flow seen through the Stokes drag law (no grid, no back-coupling).
#[derive(Debug, Clone)]
pub struct StokesFluid {
    /// Density ρ_f (kg/m³).
    pub density: f64,
    /// Dynamic viscosity μ (Pa s).
    pub viscosity: f64,
    /// Uniform flow velocity u (m/s).
    pub flow: DVec3,
    /// Uniform rotation rate of the flow Ω = ½ ∇×u (rad/s).
    pub rotation: DVec3,
    /// Stable step reported (s), as a CFL step would be.
    pub stable_dt: f64,
    time: f64,
    loads: Vec<Load>,
}

impl StokesFluid {
    /// A fluid of density `density`, viscosity `viscosity`, flowing at `flow`, whose "CFL"
    /// step is `stable_dt`.
    pub fn new(density: f64, viscosity: f64, flow: DVec3, stable_dt: f64) -> Self {
        Self {
            density,
            viscosity,
            flow,
            rotation: DVec3::ZERO,
            stable_dt,
            time: 0.0,
            loads: Vec::new(),
        }
    }
}

impl FluidSide for StokesFluid {
    fn advance(&mut self, dt: f64, spheres: &[SphereState]) -> Result<(), SideError> {
        self.loads.clear();
        for s in spheres {
            let r = Resistance::stokes(self.viscosity, s.radius);
            self.loads.push(Load {
                force: -r.translational * (s.velocity - self.flow),
                torque: -r.rotational * (s.omega - self.rotation),
            });
        }
        self.time += dt;
        Ok(())
    }

    fn loads(&self) -> &[Load] {
        &self.loads
    }

    fn stable_dt(&self, _spheres: &[SphereState]) -> f64 {
        self.stable_dt
    }

    fn density(&self) -> f64 {
        self.density
    }

    fn viscosity(&self) -> f64 {
        self.viscosity
    }

    fn time(&self) -> f64 {
        self.time
    }

    fn velocity_at(&self, _x: DVec3) -> DVec3 {
        self.flow
    }

    fn wall_distance(&self, _x: DVec3) -> f64 {
        f64::INFINITY
    }

    fn add_momentum(&mut self, _force: DVec3) {}
}

/// Free spheres (no contacts, no bonds) integrated exactly under a held load linearised in
/// their velocity and gravity: `m dv/dt = A − c v + m g` has `v(t) = v_∞ + (v₀ − v_∞) e^{−t/τ}`,
/// `τ = m/c`, `v_∞ = (A + m g)/c`, and `x` its integral.
#[derive(Debug, Clone)]
pub struct PointParticles {
    spheres: Vec<SphereState>,
    loads: Vec<LinearisedLoad>,
    gravity: DVec3,
    dt: f64,
    time: f64,
}

impl PointParticles {
    /// Spheres (ids must be ascending) under gravity `gravity`, stepped by `dt`.
    pub fn new(spheres: Vec<SphereState>, gravity: DVec3, dt: f64) -> Self {
        let loads = vec![LinearisedLoad::default(); spheres.len()];
        Self {
            spheres,
            loads,
            gravity,
            dt,
            time: 0.0,
        }
    }
}

/// Exact update over `t` of `m dv/dt = a − c v` (with `c = 0`: uniform acceleration):
/// returns `(Δx, v(t))`.
fn exact(m: f64, c: f64, a: DVec3, v0: DVec3, t: f64) -> (DVec3, DVec3) {
    if c == 0.0 {
        let acc = a / m;
        return (v0 * t + 0.5 * acc * t * t, v0 + acc * t);
    }
    let tau = m / c;
    let vinf = a / c;
    let e = (-t / tau).exp();
    let em1 = -(-t / tau).exp_m1();
    (vinf * t + (v0 - vinf) * tau * em1, vinf + (v0 - vinf) * e)
}

impl ParticleSide for PointParticles {
    fn spheres(&self, out: &mut Vec<SphereState>) {
        out.clear();
        out.extend_from_slice(&self.spheres);
    }

    fn set_fluid_loads(&mut self, loads: &[LinearisedLoad]) -> Result<(), SideError> {
        if loads.len() != self.spheres.len() {
            return Err(SideError::Other(format!(
                "{} loads for {} spheres",
                loads.len(),
                self.spheres.len()
            )));
        }
        self.loads.copy_from_slice(loads);
        Ok(())
    }

    fn dt(&self) -> f64 {
        self.dt
    }

    fn advance(&mut self, n: u64) -> Result<(), SideError> {
        for _ in 0..n {
            for (s, l) in self.spheres.iter_mut().zip(&self.loads) {
                let r = l.resistance;
                let inertia = 0.4 * s.mass * s.radius * s.radius;
                let a = l.load.force + r.translational * l.velocity + s.mass * self.gravity;
                let (dx, v) = exact(s.mass, r.translational, a, s.velocity, self.dt);
                s.position += dx;
                s.velocity = v;
                let b = l.load.torque + r.rotational * l.omega;
                s.omega = exact(inertia, r.rotational, b, s.omega, self.dt).1;
            }
            self.time += self.dt;
        }
        Ok(())
    }

    fn gravity(&self) -> DVec3 {
        self.gravity
    }

    fn time(&self) -> f64 {
        self.time
    }
}
