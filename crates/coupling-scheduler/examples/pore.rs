//! A flexible rod carried by pressure-driven flow into a pore constriction, built through the
//! library (`setup::CoupledSpec`): prints the time-step table, progress and wall-time split.
//! `cargo run --release -p coupling-scheduler --example pore -- [end_time_s] [dp_Pa]`
use coupling_scheduler::setup::{AxisBc, BoundarySpec, CoupledSpec, CouplingSpec, FluidSpec, GridSpec};
use coupling_scheduler::{FluidStep, ResistanceModel, Scheme};
use dem_bonds::{Centreline, DemConfig, DemSystem, RodMaterial, RodSpec};
use geometry::{ConstrictionSpec, Geometry};
use glam::DVec3;

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let end: f64 = args.get(1).map(|s| s.parse().unwrap()).unwrap_or(0.02);
    let dp: f64 = args.get(2).map(|s| s.parse().unwrap()).unwrap_or(10.0);
    let (len, wid, hgt) = (60e-6, 20e-6, 20e-6);
    let walls = Geometry::constricted_channel(&ConstrictionSpec {
        length: len,
        width: wid,
        height: hgt,
        throat_width: 8e-6,
        throat_length: 4e-6,
        taper_length: 6e-6,
        throat_x: 40e-6,
    })
    .unwrap();
    let walls = match args.get(4).map(|s| s.as_str()) {
        Some("nowalls") => Geometry { walls: vec![] },
        Some("teeth") => Geometry { walls: walls.walls.into_iter().filter(|w| !w.name.contains("floor") && !w.name.contains("ceiling") && !w.name.contains("side")).collect() },
        _ => walls,
    };
    println!("walls: {:?}", walls.walls.iter().map(|w| w.name.clone()).collect::<Vec<_>>());
    let contact = contact_hertz::Material {
        youngs_modulus: 5e6,
        poisson_ratio: 0.3,
        restitution: 0.5,
        friction: 0.3,
        rolling_friction: 0.0,
    };
    let mat = RodMaterial {
        bond_youngs_modulus: 5e6,
        poisson_ratio: 0.3,
        density: 1100.0,
        bond_damping: 0.3,
        contact,
        breakage: None,
    };
    let a = 1.5e-6;
    let rod = RodSpec {
        material: 0,
        radius: a,
        centreline: Centreline::Straight {
            start: DVec3::new(args.get(5).map(|s| s.parse().unwrap()).unwrap_or(6e-6), -6e-6, 10e-6),
            direction: DVec3::new(0.5, 1.0, 0.0),
            spheres: 6,
        },
        velocity: DVec3::ZERO,
        angular_velocity: DVec3::ZERO,
        clamped: vec![],
    };
    let rep = dem_bonds::estimate_time_step(&[mat], &[rod.clone()], &[]).unwrap();
    let cfg = DemConfig {
        domain_min: DVec3::new(0.0, -0.5 * wid, 0.0),
        domain_max: DVec3::new(len, 0.5 * wid, hgt),
        gravity: DVec3::ZERO,
        dt: 0.9 * rep.limit,
        allow_unstable_dt: false,
        skin: 0.2 * a,
        walls: walls.clone(),
        wall_material: contact,
        contacts: true,
        max_speed: None,
    };
    let dem = DemSystem::new(cfg, vec![mat], &[rod], &[]).unwrap();
    let spec = CoupledSpec {
        fluid: FluidSpec { density: 1000.0, viscosity: 1e-3 },
        grid: GridSpec::CellsAcrossHeight(40),
        boundaries: BoundarySpec {
            x: AxisBc::PressureDrop { pressure: dp },
            y: AxisBc::Walls,
            z: AxisBc::Walls,
        },
        coupling: CouplingSpec {
            scheme: if args.get(3).map(|s| s == "strict").unwrap_or(false) {
                Scheme::Strict { accept_violation: true }
            } else {
                Scheme::LargeInterval { resistance: ResistanceModel::WallCorrected { min_gap: 0.05 } }
            },
            fluid_step: FluidStep::Adaptive { dt_max: 1e-4 },
            cfl: 0.5,
            min_cells_per_diameter: 6.0,
        },
    };
    let mut c = spec.build(dem, &walls).unwrap();
    println!("{}", c.table());
    let t0 = std::time::Instant::now();
    c.step().unwrap();
    for s in c.spheres() { println!("{:?}", s); }
    println!("loads {:?}", c.last_loads().iter().map(|l| l.load.force).collect::<Vec<_>>());
    println!("totals {:?}", c.totals().impulse_linearised);
    let mut k = 0;
    let r = c.run_until(end, |c, r| {
        k += 1;
        if true {
            let s = c.spheres();
            let com = s.iter().map(|s| s.position).sum::<DVec3>() / s.len() as f64;
            let st = c.fluid().solver().last_stats();
            println!(
                "step {k:4} t {:.4e} CI {:.2e} n {} com ({:.2}, {:.2}, {:.2}) um  fluid {:.3} s dem {:.3} s  it p {} u {}",
                r.time, r.interval, r.substeps, com.x * 1e6, com.y * 1e6, com.z * 1e6,
                r.fluid_seconds, r.dem_seconds, st.pressure.iterations, st.velocity[0].iterations
            );
        }
        true
    });
    if let Err(e) = r {
        println!("error: {e}");
    }
    let t = c.totals();
    println!(
        "wall {:.1} s: fluid {:.1} s, dem {:.1} s, coupler {:.2} s, {} steps",
        t0.elapsed().as_secs_f64(), t.fluid_seconds, t.dem_seconds, t.coupler_seconds, t.step
    );
}
