//! Exploration driver for D1 (sphere settling in a periodic box): prints the settling
//! velocity history for both schemes.
use coupling_scheduler::adapters::{DemSide, FluidIbSide};
use coupling_scheduler::{Coupler, CouplerConfig, FluidStep, ResistanceModel, Scheme};
use dem_bonds::{DemConfig, DemSystem, FreeSphereSpec, RodMaterial};
use fluid_ib::{BoundaryConditions, FluidProperties, FluidSolver, Grid, Numerics};
use glam::DVec3;

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let ratio: f64 = args.get(1).map(|s| s.parse().unwrap()).unwrap_or(2.0);
    let strict = args.get(2).map(|s| s == "strict").unwrap_or(false);
    let n: usize = args.get(3).map(|s| s.parse().unwrap()).unwrap_or(24);
    let steps: usize = args.get(4).map(|s| s.parse().unwrap()).unwrap_or(40);
    let a = 1e-6;
    let h = a / 4.0;
    let l = n as f64 * h;
    let rho_f = 1000.0;
    let mu = 1e-3;
    let rho_p = ratio * rho_f;
    let vol = 4.0 / 3.0 * std::f64::consts::PI * a * a * a;
    let u_st = 1e-3;
    let g_mag = 9.0 * mu * u_st / (2.0 * (rho_p - rho_f).abs() * a * a);
    let g = DVec3::new(0.0, 0.0, -g_mag);
    let m_p = rho_p * vol;
    let mut fl = FluidProperties::new(rho_f, mu / rho_f);
    fl.body_acceleration = -(m_p - rho_f * vol) * g / (rho_f * l * l * l);
    let grid = Grid::new(DVec3::ZERO, [n, n, n], h).unwrap();
    let bc = BoundaryConditions::walls()
        .periodic(0)
        .periodic(1)
        .periodic(2);
    let solver = FluidSolver::builder()
        .grid(grid)
        .fluid(fl)
        .boundary_conditions(bc)
        .numerics(Numerics::default())
        .build()
        .unwrap();
    let mat = RodMaterial {
        bond_youngs_modulus: 1e9,
        poisson_ratio: 0.3,
        density: rho_p,
        bond_damping: 0.2,
        contact: contact_hertz::Material {
            youngs_modulus: 1e7,
            poisson_ratio: 0.3,
            restitution: 0.5,
            friction: 0.3,
            rolling_friction: 0.0,
        },
        breakage: None,
    };
    let c0 = DVec3::splat(0.5 * l) + DVec3::new(0.13, 0.29, 0.41) * h;
    let free = [FreeSphereSpec {
        material: 0,
        radius: a,
        position: c0,
        velocity: DVec3::ZERO,
        omega: DVec3::ZERO,
        fixity: Default::default(),
    }];
    let rep = dem_bonds::estimate_time_step(&[mat], &[], &free).unwrap();
    let cfg = DemConfig {
        domain_min: DVec3::splat(-1.0),
        domain_max: DVec3::splat(1.0),
        gravity: g,
        dt: 0.5 * rep.limit,
        allow_unstable_dt: false,
        skin: 0.0,
        walls: Default::default(),
        wall_material: mat.contact,
        contacts: false,
        max_speed: Some(10.0),
    };
    let sys = DemSystem::new(cfg, vec![mat], &[], &free).unwrap();
    let scheme = if strict {
        Scheme::Strict {
            accept_violation: false,
        }
    } else {
        Scheme::LargeInterval {
            resistance: ResistanceModel::Stokes,
        }
    };
    let tau = rho_p * 4.0 * a * a / (18.0 * mu);
    let fluid_step = match args.get(5) {
        Some(f) => FluidStep::Fixed {
            dt: f.parse::<f64>().unwrap() * tau,
        },
        None => FluidStep::Adaptive {
            dt_max: f64::INFINITY,
        },
    };
    let config = CouplerConfig { scheme, fluid_step };
    let mut c = Coupler::new(FluidIbSide::new(solver, None), DemSide::new(sys), config).unwrap();
    println!("{}", c.table());
    let t0 = std::time::Instant::now();
    let every = (steps / 40).max(1);
    for k in 0..steps {
        let r = c.step().unwrap();
        let q = c
            .fluid()
            .solver()
            .flow_rate(2, c.spheres()[0].position.x.rem_euclid(l) * 0.0 + 0.0)
            .unwrap();
        let s = c.spheres()[0];
        let vrel = s.velocity.z - q / (l * l);
        if k % every == 0 || k + 1 == steps {
            println!(
                "step {:5} t {:.4e} CI {:.3e} n {} v {:.6e} q/L2 {:.4e} vrel {:.6e} vrel/Ust {:.5} fluid {:.3} s dem {:.3} s",
                k + 1,
                r.time,
                r.interval,
                r.substeps,
                s.velocity.z,
                q / (l * l),
                vrel,
                vrel / (-u_st * (rho_p - rho_f).signum()),
                r.fluid_seconds,
                r.dem_seconds
            );
        }
    }
    println!("wall {:.2} s", t0.elapsed().as_secs_f64());
}
