//! The coupled time integration against the closed-form solution of a sphere in a uniform
//! Stokes flow (mock fluid `F = −6πμa (v − u)`): `m dv/dt = −c (v − u) + (m − ρ_f V) g` has
//! `v(t) = v_∞ + (v₀ − v_∞) e^{−t/τ}`, `τ = m/c`, `v_∞ = u + (m − ρ_f V) g / c`.

mod common;

use coupling_scheduler::adapters::DemSide;
use coupling_scheduler::mock::{PointParticles, StokesFluid};
use coupling_scheduler::{
    Coupler, CouplerConfig, CouplingError, FluidStep, ResistanceModel, Scheme, SphereState,
};
use glam::DVec3;

const A: f64 = 1e-6;
const RHO_P: f64 = 2000.0;
const RHO_F: f64 = 1000.0;
const MU: f64 = 1e-3;

fn mass() -> f64 {
    RHO_P * 4.0 / 3.0 * std::f64::consts::PI * A.powi(3)
}

fn tau() -> f64 {
    mass() / (6.0 * std::f64::consts::PI * MU * A)
}

/// Closed form: (Δx, v) at time t from rest at the origin.
fn closed_form(u: DVec3, g: DVec3, t: f64) -> (DVec3, DVec3) {
    let c = 6.0 * std::f64::consts::PI * MU * A;
    let vol = 4.0 / 3.0 * std::f64::consts::PI * A.powi(3);
    let vinf = u + (mass() - RHO_F * vol) * g / c;
    let tau = tau();
    let x = vinf * t - vinf * tau * (-(-t / tau).exp_m1());
    let v = vinf - vinf * (-t / tau).exp();
    (x, v)
}

/// The closed form at time `t` and the sphere's relative errors against it:
/// `(x, v, |Δx|/|x|, |Δv|/|v|)`.
fn errors(s: &SphereState, u: DVec3, g: DVec3, t: f64) -> (DVec3, DVec3, f64, f64) {
    let (x, v) = closed_form(u, g, t);
    let ex = (s.position - x).length() / x.length();
    let ev = (s.velocity - v).length() / v.length();
    (x, v, ex, ev)
}

fn large() -> CouplerConfig {
    CouplerConfig {
        scheme: Scheme::LargeInterval {
            resistance: ResistanceModel::Stokes,
        },
        fluid_step: FluidStep::Adaptive {
            dt_max: f64::INFINITY,
        },
        lubrication: None,
    }
}

fn sphere() -> SphereState {
    SphereState {
        id: 0,
        position: DVec3::ZERO,
        velocity: DVec3::ZERO,
        omega: DVec3::ZERO,
        radius: A,
        mass: mass(),
    }
}

/// Exact particles + exact fluid: the large-interval scheme reproduces the closed form to
/// round-off at CI = 2000 τ_p, and at CI = 0.3 τ_p with many substeps (the linearisation is
/// exact for a Stokes fluid, whatever the interval).
#[test]
fn large_interval_is_exact_for_a_stokes_fluid() {
    let u = DVec3::new(1e-3, -2e-4, 0.0);
    let g = DVec3::new(0.0, 0.0, -9.81e3);
    for (ci_tau, sub) in [(2000.0, 1u64), (0.3, 7)] {
        let ci = ci_tau * tau();
        let fluid = StokesFluid::new(RHO_F, MU, u, ci);
        let parts = PointParticles::new(vec![sphere()], g, ci / sub as f64);
        let mut c = Coupler::new(fluid, parts, large()).unwrap();
        assert_eq!(c.table().substeps, sub);
        for _ in 0..5 {
            c.step().unwrap();
            let t = c.time();
            let s = c.spheres()[0];
            let (x, v, ex, ev) = errors(&s, u, g, t);
            assert!(
                ev < 1e-12 && ex < 1e-12,
                "CI = {ci_tau} tau_p, t = {t:e}: v reference {v}, measured {}, rel err {ev:e}; \
                 x reference {x}, measured {}, rel err {ex:e}; tolerance 1e-12",
                s.velocity,
                s.position
            );
        }
    }
}

/// The DEM with the linearised load (exact exponential kicks): velocity to round-off, position
/// to second order in Δt_DEM/τ_p, at CI = 400 τ_p (~3e4 substeps).
#[test]
fn dem_substeps_follow_the_closed_form() {
    let u = DVec3::new(1e-3, 0.0, 5e-4);
    let g = DVec3::new(0.0, -9.81e3, 0.0);
    let sys = common::dem(
        (DVec3::splat(-1e-3), DVec3::splat(1e-3)),
        g,
        vec![common::material(1e9, RHO_P)],
        &[],
        &[common::free(DVec3::ZERO, A, DVec3::ZERO)],
        false,
        0.5,
    );
    let dt_dem = sys.dt();
    let ci = 400.0 * tau();
    let fluid = StokesFluid::new(RHO_F, MU, u, ci);
    let mut c = Coupler::new(fluid, DemSide::new(sys), large()).unwrap();
    let n = c.table().substeps;
    assert!(n > 1000, "substeps {n}");
    for _ in 0..3 {
        c.step().unwrap();
    }
    let t = c.time();
    let s = c.spheres()[0];
    let (x, v, ex, ev) = errors(&s, u, g, t);
    let tol_x = 10.0 * (dt_dem / tau()).powi(2) + 1e-12;
    assert!(
        ev < 1e-10,
        "t = {t:e}: v reference {v}, measured {}, rel err {ev:e}, tolerance 1e-10",
        s.velocity
    );
    assert!(
        ex < tol_x,
        "t = {t:e}: x reference {x}, measured {}, rel err {ex:e}, tolerance {tol_x:e}",
        s.position
    );
}

/// The strict scheme (held loads) at CI = 3 τ_p: the sphere's slip velocity is multiplied by
/// `1 − CI/τ_p = −2` every interval (the explicit coupling's instability, measured), while at
/// CI = 0.5 τ_p it contracts by 0.5 per interval; unaccepted, CI = 3 τ_p is refused naming eq 14.
#[test]
fn strict_scheme_diverges_beyond_tau_p_and_is_refused_there() {
    let u = DVec3::new(1e-3, 0.0, 0.0);
    for (ci_tau, factor) in [(3.0, -2.0), (0.5, 0.5)] {
        let ci = ci_tau * tau();
        let fluid = StokesFluid::new(RHO_F, MU, u, f64::INFINITY);
        let parts = PointParticles::new(vec![sphere()], DVec3::ZERO, ci / 16.0);
        let config = CouplerConfig {
            scheme: Scheme::Strict {
                accept_violation: true,
            },
            fluid_step: FluidStep::Fixed { dt: ci },
            lubrication: None,
        };
        let mut c = Coupler::new(fluid, parts, config).unwrap();
        let mut slip = -u.x;
        for k in 0..6 {
            c.step().unwrap();
            let s = c.spheres()[0].velocity.x - u.x;
            let measured = s / slip;
            assert!(
                (measured - factor).abs() < 1e-9,
                "CI = {ci_tau} tau_p, interval {k}: slip ratio reference {factor}, measured \
                 {measured}, tolerance 1e-9"
            );
            slip = s;
        }
    }
    let fluid = StokesFluid::new(RHO_F, MU, u, f64::INFINITY);
    let parts = PointParticles::new(vec![sphere()], DVec3::ZERO, tau() / 16.0);
    let config = CouplerConfig {
        scheme: Scheme::Strict {
            accept_violation: false,
        },
        fluid_step: FluidStep::Fixed { dt: 3.0 * tau() },
        lubrication: None,
    };
    match Coupler::new(fluid, parts, config) {
        Err(CouplingError::CriterionViolated {
            criterion, limit, ..
        }) => {
            assert!(criterion.contains("eq 14"), "criterion {criterion}");
            assert!(
                (limit - tau()).abs() < 1e-12 * tau(),
                "limit reference tau_p = {:e}, measured {limit:e}",
                tau()
            );
        }
        Err(e) => panic!("expected CriterionViolated, got {e}"),
        Ok(_) => panic!("CI = 3 tau_p accepted under the strict scheme"),
    }
}

/// Adaptive strict scheme: the interval is reduced to min(eq 13, eq 14) = τ_p here
/// (ρ_p/ρ_f = 2 > (ε/(1−ε)) ρ_f/ρ_p · ... eq 13 is looser), and the start-up table says so.
#[test]
fn strict_adaptive_interval_is_the_eq14_limit() {
    let fluid = StokesFluid::new(RHO_F, MU, DVec3::X * 1e-3, 1e-4);
    let parts = PointParticles::new(vec![sphere()], DVec3::ZERO, tau() / 10.5);
    let config = CouplerConfig {
        scheme: Scheme::Strict {
            accept_violation: false,
        },
        fluid_step: FluidStep::Adaptive { dt_max: 1.0 },
        lubrication: None,
    };
    let c = Coupler::new(fluid, parts, config).unwrap();
    let t = c.table();
    assert_eq!(t.substeps, 10, "{t}");
    assert!(t.limiting.contains("eq 14"), "{t}");
    assert!(t.ci_over_tau <= 1.0, "{t}");
    let text = t.to_string();
    for want in [
        "eq 13",
        "eq 14",
        "tau_p",
        "CFL",
        "coupling interval",
        "scheme: strict",
    ] {
        assert!(text.contains(want), "table lacks {want}:\n{text}");
    }
}

/// The mock Stokes fluid whose coupler-facing viscosity is `1/k` of the one it computes its
/// drag with: the large-interval scheme then assumes `C = C_true / k`.
struct Misjudged {
    inner: StokesFluid,
    k: f64,
}

impl coupling_scheduler::FluidSide for Misjudged {
    fn advance(&mut self, dt: f64, s: &[SphereState]) -> Result<(), coupling_scheduler::SideError> {
        self.inner.advance(dt, s)
    }
    fn loads(&self) -> &[coupling_scheduler::Load] {
        self.inner.loads()
    }
    fn stable_dt(&self, s: &[SphereState]) -> f64 {
        self.inner.stable_dt(s)
    }
    fn density(&self) -> f64 {
        self.inner.density()
    }
    fn viscosity(&self) -> f64 {
        self.inner.viscosity() / self.k
    }
    fn time(&self) -> f64 {
        self.inner.time()
    }
    fn velocity_at(&self, x: DVec3) -> DVec3 {
        self.inner.velocity_at(x)
    }
    fn wall_distance(&self, x: DVec3) -> f64 {
        self.inner.wall_distance(x)
    }
    fn add_momentum(&mut self, f: DVec3) {
        self.inner.add_momentum(f)
    }
    fn grid_spacing(&self) -> f64 {
        self.inner.grid_spacing()
    }
}

/// The large-interval bound (fixed-point factor `1 − C_t/C`, stable for `C_t/C < 2`): at
/// CI = 2000 τ_p with the resistance under-estimated 3× the velocity change alternates and
/// doubles, and the coupler stops with `ResistanceBound` naming the sphere and the measured
/// ratio 3; under-estimated 1.5× (factor −0.5) it converges to the terminal velocity and
/// never trips the check.
#[test]
fn large_interval_bound_is_enforced() {
    let u = DVec3::new(1e-3, 0.0, 0.0);
    let g = DVec3::new(0.0, 0.0, -9.81e3);
    let ci = 2000.0 * tau();
    let run = |k: f64, intervals: usize| {
        let fluid = Misjudged {
            inner: StokesFluid::new(RHO_F, MU, u, ci),
            k,
        };
        let parts = PointParticles::new(vec![sphere()], g, ci);
        let mut c = Coupler::new(fluid, parts, large()).unwrap();
        for _ in 0..intervals {
            c.step()?;
        }
        Ok::<_, CouplingError>(c.spheres()[0].velocity)
    };
    match run(3.0, 40) {
        Err(CouplingError::ResistanceBound {
            sphere,
            step,
            ratio,
            ..
        }) => {
            assert!(
                sphere == 0 && (ratio - 3.0).abs() < 1e-6 && step <= 10,
                "sphere {sphere} (reference 0), measured ratio {ratio} (reference 3, tolerance \
                 1e-6), detected at step {step} (expected <= 10)"
            );
        }
        other => panic!("C = C_true/3 must trip the large-interval bound, got {other:?}"),
    }
    let v = run(1.5, 40).expect("C = C_true/1.5 is inside the bound");
    let (_, vinf) = closed_form(u, g, 1e3 * tau());
    let err = (v - vinf).length() / vinf.length();
    assert!(
        err < 1e-9,
        "C = C_true/1.5: terminal velocity reference {vinf}, measured {v}, rel err {err:e}, \
         tolerance 1e-9"
    );
}
