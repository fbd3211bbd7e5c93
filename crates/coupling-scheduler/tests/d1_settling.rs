//! D1 (REFERENCES.md D1, C4): a sphere settling in a periodic cube at Re_p ≈ 2e-3, coupled
//! with the large-interval scheme at the CFL interval (CI ≥ 50 τ_p), for ρ_p/ρ_f = 0.8 (rising),
//! 1.1, 2 and 10. Reference: the settling speed relative to the volume flux is
//! `U_Stokes / K(c)`, `K` the drag factor of the simple-cubic array at the solid fraction c of
//! the box (Hasimoto 1959 / Sangani & Acrivos 1982 series, which Zick & Homsy 1982 confirm),
//! here c = 0.0194 (a = 4h, 24³ cells): the wall correction of the box used.

use coupling_scheduler::adapters::{DemSide, FluidIbSide};
use coupling_scheduler::{Coupler, CouplerConfig, FluidStep, ResistanceModel, Scheme};
use dem_bonds::{DemConfig, DemSystem, FreeSphereSpec, RodMaterial};
use fluid_ib::{BoundaryConditions, FluidProperties, FluidSolver, Grid, Numerics};
use glam::DVec3;

/// Hasimoto / Sangani–Acrivos drag factor of a simple-cubic array (REFERENCES.md C4).
fn k_array(c: f64) -> f64 {
    let t = c.powf(1.0 / 3.0);
    1.0 / (1.0 - 1.7601 * t + c - 1.5593 * c * c + 3.9799 * c.powf(8.0 / 3.0)
        - 3.0734 * c.powf(10.0 / 3.0))
}

struct D1 {
    /// Settling speed relative to the volume flux over the Stokes speed, per step.
    history: Vec<f64>,
    /// CI / τ_p of the first interval.
    ci_over_tau: f64,
    /// Solid fraction of the box.
    c: f64,
}

fn run(ratio: f64, steps: usize) -> D1 {
    let (n, a) = (24usize, 1e-6);
    let h = a / 4.0;
    let l = n as f64 * h;
    let (rho_f, mu) = (1000.0, 1e-3);
    let rho_p = ratio * rho_f;
    let vol = 4.0 / 3.0 * std::f64::consts::PI * a.powi(3);
    let u_st = 1e-3;
    // Gravity giving a Stokes speed of 1 mm/s (Re_p = 2e-3); buoyancy by the coupler.
    let g = DVec3::new(
        0.0,
        0.0,
        -9.0 * mu * u_st / (2.0 * (rho_p - rho_f).abs() * a * a),
    );
    let mut fl = FluidProperties::new(rho_f, mu / rho_f);
    // A periodic cube carries no hydrostatic head: the mixture's pressure gradient is the body
    // force that balances the sphere's excess weight (zero net force on the box).
    fl.body_acceleration = -(rho_p - rho_f) * vol * g / (rho_f * l.powi(3));
    let solver = FluidSolver::builder()
        .grid(Grid::new(DVec3::ZERO, [n, n, n], h).unwrap())
        .fluid(fl)
        .boundary_conditions(
            BoundaryConditions::walls()
                .periodic(0)
                .periodic(1)
                .periodic(2),
        )
        .numerics(Numerics::default())
        .build()
        .unwrap();
    let contact = contact_hertz::Material {
        youngs_modulus: 1e7,
        poisson_ratio: 0.3,
        restitution: 0.5,
        friction: 0.3,
        rolling_friction: 0.0,
    };
    let mat = RodMaterial {
        bond_youngs_modulus: 1e9,
        poisson_ratio: 0.3,
        density: rho_p,
        bond_damping: 0.2,
        contact,
        breakage: None,
    };
    let free = [FreeSphereSpec {
        material: 0,
        radius: a,
        position: DVec3::splat(0.5 * l) + DVec3::new(0.13, 0.29, 0.41) * h,
        velocity: DVec3::ZERO,
        omega: DVec3::ZERO,
        fixity: Default::default(),
    }];
    let limit = dem_bonds::estimate_time_step(&[mat], &[], &free)
        .unwrap()
        .limit;
    let cfg = DemConfig {
        domain_min: DVec3::splat(-1.0),
        domain_max: DVec3::splat(1.0),
        gravity: g,
        dt: 0.5 * limit,
        allow_unstable_dt: false,
        skin: 0.0,
        walls: Default::default(),
        wall_material: contact,
        contacts: false,
        max_speed: Some(1.0),
    };
    let sys = DemSystem::new(cfg, vec![mat], &[], &free).unwrap();
    let config = CouplerConfig {
        scheme: Scheme::LargeInterval {
            resistance: ResistanceModel::Stokes,
        },
        fluid_step: FluidStep::Adaptive {
            dt_max: f64::INFINITY,
        },
    };
    let mut c = Coupler::new(FluidIbSide::new(solver, None), DemSide::new(sys), config).unwrap();
    let ci_over_tau = c.table().ci_over_tau;
    let mut history = Vec::new();
    for _ in 0..steps {
        c.step().unwrap();
        let q = c.fluid().solver().flow_rate(2, 0.0).unwrap() / (l * l);
        let v = c.spheres()[0].velocity.z;
        history.push((v - q) / (-u_st * (rho_p - rho_f).signum()));
    }
    D1 {
        history,
        ci_over_tau,
        c: vol / l.powi(3),
    }
}

#[test]
fn d1_settling_speed_at_large_intervals() {
    for ratio in [0.8, 1.1, 2.0, 10.0] {
        let r = run(ratio, 16);
        let reference = 1.0 / k_array(r.c);
        let last = *r.history.last().unwrap();
        let err = (last - reference).abs() / reference;
        println!(
            "D1 rho_p/rho_f = {ratio}: CI/tau_p {:.1}, reference {reference:.5}, measured {last:.5}, error {err:.4}",
            r.ci_over_tau
        );
        assert!(
            err < 0.05,
            "D1 rho_p/rho_f = {ratio}: settling speed / U_Stokes reference 1/K(c = {:.4}) = \
             {reference:.5}, measured {last:.5}, error {err:.4}, tolerance 0.05",
            r.c
        );
        assert!(
            r.ci_over_tau >= 50.0,
            "D1 rho_p/rho_f = {ratio}: CI/tau_p reference >= 50, measured {:.1}",
            r.ci_over_tau
        );
        // No coupling oscillation: after the two start-up intervals (the first starts the flow
        // around a sphere at rest, the second receives the first one's returned momentum) every
        // value stays within 2 % of the final one.
        let spread = r.history[2..]
            .iter()
            .map(|v| (v - last).abs() / last)
            .fold(0.0, f64::max);
        assert!(
            spread < 0.02,
            "D1 rho_p/rho_f = {ratio}: max deviation from the final value after interval 2 \
             reference <= 0.02, measured {spread:.4} (history {:?})",
            r.history
        );
    }
}
