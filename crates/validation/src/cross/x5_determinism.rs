//! X5: the full DEM (bonds, sphere–sphere and sphere–wall contacts on every wall shape,
//! gravity) gives bitwise identical trajectories on 1 and 2 rayon threads.
//!
//! # Set-up
//!
//! 120 rods of 20 spheres (r_p = 1 mm, 2400 spheres, 2280 bonds: above the 2048-element
//! threshold from which dem-bonds' per-sphere and per-bond loops run on rayon, and above the
//! contact model's 512-sphere parallel threshold) in 10 crossed layers of 12, falling at
//! 0.3 m/s under gravity, each rod spinning at ±3 rad/s about z, into a container
//! (`Shape::Box`, `Inside`) whose floor carries four posts (`Shape::Cylinder`, `Outside`), a
//! hexagonal prism (`Shape::ExtrudedPolygon`, `Outside`) and an inclined `Shape::Plane`
//! across one side. Contact with friction and CDT rolling friction (μ = 0.5, μ_r = 0.05),
//! bond damping β = 0.1. The same system is cloned and advanced 2000 steps inside
//! `rayon::ThreadPoolBuilder::new().num_threads(1)` and `.num_threads(2)` pools.
//!
//! # Checks
//!
//! * the number of f64 components (positions, velocities, angular velocities, orientations,
//!   forces, torques) whose bits differ between the two runs: exactly 0;
//! * the run is not trivial: sphere–sphere contacts occurred, and every one of the seven
//!   walls was touched by some sphere (signed distance of a centre below r_p, sampled every
//!   10 steps).
//!
//! Measured (3.5 s for both runs): 0 differing components; up to 394 sphere–sphere contacts;
//! all seven walls touched.

use crate::{Check, Tolerance};
use dem_bonds::{DemConfig, DemError, DemSystem, RodMaterial, RodSpec, estimate_time_step};
use geometry::{FreeSide, Geometry, Shape, Wall};
use glam::DVec3;

use crate::bonds::rod_spec;
use crate::cross::common::G;

/// Case name.
pub const CASE: &str = "X5 determinism 1 vs 2 threads";
/// Sphere radius (m).
pub const RADIUS: f64 = 1e-3;
/// Spheres per rod.
pub const ROD_SPHERES: usize = 20;
/// Rods per layer.
pub const PER_LAYER: usize = 12;
/// Layers.
pub const LAYERS: usize = 10;
/// Steps per run.
pub const STEPS: u64 = 2000;
/// Height of the posts and the prism (m).
pub const OBSTACLE_HEIGHT: f64 = 3e-3;

/// The rod material.
pub fn material() -> RodMaterial {
    RodMaterial {
        bond_youngs_modulus: 1e7,
        poisson_ratio: 0.3,
        density: 2500.0,
        bond_damping: 0.1,
        contact: contact_hertz::Material {
            youngs_modulus: 1e7,
            poisson_ratio: 0.3,
            restitution: 0.5,
            friction: 0.5,
            rolling_friction: 0.05,
        },
        breakage: None,
    }
}

/// Half width of the container (m).
pub fn half_width() -> f64 {
    0.5 * 2.0 * RADIUS * (ROD_SPHERES - 1) as f64 + 2.0 * RADIUS
}

/// The walls: container, inclined plane, four posts, hexagonal prism.
pub fn walls() -> Geometry {
    let h = half_width();
    let mut walls = vec![
        Wall::new(
            "container",
            Shape::Box {
                min: DVec3::new(-h, -h, 0.0),
                max: DVec3::new(h, h, 0.1),
                free: FreeSide::Inside,
            },
        ),
        Wall::new(
            "ramp",
            Shape::Plane {
                point: DVec3::new(-h, 0.0, 4e-3),
                normal: DVec3::new(1.0, 0.0, 2.0),
            },
        ),
    ];
    for (k, (sx, sy)) in [(-1.0, -1.0), (1.0, -1.0), (-1.0, 1.0), (1.0, 1.0)]
        .into_iter()
        .enumerate()
    {
        let c = DVec3::new(sx * 8e-3, sy * 8e-3, 0.0);
        walls.push(Wall::new(
            format!("post {k}"),
            Shape::Cylinder {
                start: c - DVec3::Z * 1e-3,
                end: c + DVec3::Z * OBSTACLE_HEIGHT,
                radius: 1.5e-3,
                free: FreeSide::Outside,
            },
        ));
    }
    let hexagon = (0..6)
        .map(|k| {
            let a = std::f64::consts::FRAC_PI_3 * k as f64;
            [3e-3 * a.cos(), 3e-3 * a.sin()]
        })
        .collect();
    walls.push(Wall::new(
        "prism",
        Shape::ExtrudedPolygon {
            vertices: hexagon,
            z_min: -1e-3,
            z_max: OBSTACLE_HEIGHT,
            free: FreeSide::Outside,
        },
    ));
    Geometry { walls }
}

/// The falling pile.
pub fn build() -> Result<DemSystem, DemError> {
    let span = 2.0 * RADIUS * (ROD_SPHERES - 1) as f64;
    let mut rods = Vec::new();
    for l in 0..LAYERS {
        let z = OBSTACLE_HEIGHT + 2.0 * RADIUS + l as f64 * 2.05 * RADIUS;
        for k in 0..PER_LAYER {
            let across = -0.5 * span + (k as f64 + 0.5) * span / PER_LAYER as f64;
            let (start, direction) = if l % 2 == 0 {
                (DVec3::new(-0.5 * span, across, z), DVec3::X)
            } else {
                (DVec3::new(across, -0.5 * span, z), DVec3::Y)
            };
            let velocity = DVec3::new(0.0, 0.0, -0.3);
            rods.push(RodSpec {
                angular_velocity: DVec3::new(0.0, 0.0, if k % 2 == 0 { 3.0 } else { -3.0 }),
                ..rod_spec(RADIUS, start, direction, ROD_SPHERES, velocity, vec![])
            });
        }
    }
    let report = estimate_time_step(&[material()], &rods, &[])?;
    let h = half_width();
    let config = DemConfig {
        domain_min: DVec3::new(-h, -h, -2e-3),
        domain_max: DVec3::new(h, h, 0.1),
        gravity: DVec3::new(0.0, 0.0, -G),
        dt: 0.9 * report.limit,
        allow_unstable_dt: false,
        skin: 0.4 * RADIUS,
        walls: walls(),
        wall_material: material().contact,
        contacts: true,
        max_speed: None,
        pair_history: Default::default(),
    };
    DemSystem::new(config, vec![material()], &rods, &[])
}

/// What a run saw: the largest number of sphere–sphere contacts and, per wall, whether some
/// sphere touched it.
#[derive(Debug, Clone, PartialEq)]
pub struct Seen {
    /// Largest number of sphere–sphere contacts at a sampled step.
    pub max_pair_contacts: usize,
    /// Per wall: touched at some sampled step.
    pub touched: Vec<bool>,
}

/// Advances `sys` by [`STEPS`] in a pool of `threads` rayon threads.
pub fn run_in_pool(threads: usize, sys: &mut DemSystem) -> Result<Seen, DemError> {
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(threads)
        .build()
        .map_err(|e| DemError::InvalidInput {
            field: "threads".into(),
            value: threads.to_string(),
            reason: format!("rayon pool: {e}"),
        })?;
    let walls = sys.config().walls.clone();
    pool.install(|| {
        let mut seen = Seen {
            max_pair_contacts: 0,
            touched: vec![false; walls.walls.len()],
        };
        for _ in 0..STEPS / 10 {
            let st = sys.advance(10)?;
            seen.max_pair_contacts = seen
                .max_pair_contacts
                .max(st.contacts.map_or(0, |c| c.pair_contacts));
            let s = sys.spheres();
            for (w, t) in walls.walls.iter().zip(seen.touched.iter_mut()) {
                *t = *t
                    || (0..s.len()).any(|k| w.shape.signed_distance(s.position[k]) < s.radius[k]);
            }
        }
        Ok(seen)
    })
}

/// Number of f64 components whose bits differ between the two systems' state arrays.
pub fn differing_components(a: &DemSystem, b: &DemSystem) -> usize {
    let (sa, sb) = (a.spheres(), b.spheres());
    // Components of two arrays whose bits differ.
    fn bits<const N: usize>(p: [f64; N], q: [f64; N]) -> usize {
        p.iter()
            .zip(q)
            .filter(|(u, v)| u.to_bits() != v.to_bits())
            .count()
    }
    let v3 = |x: &[DVec3], y: &[DVec3]| {
        x.iter()
            .zip(y)
            .map(|(p, q)| bits(p.to_array(), q.to_array()))
            .sum::<usize>()
            + x.len().abs_diff(y.len()) * 3
    };
    let quats = sa
        .orientation
        .iter()
        .zip(&sb.orientation)
        .map(|(p, q)| bits(p.to_array(), q.to_array()))
        .sum::<usize>();
    v3(&sa.position, &sb.position)
        + v3(&sa.velocity, &sb.velocity)
        + v3(&sa.omega, &sb.omega)
        + v3(&sa.force, &sb.force)
        + v3(&sa.torque, &sb.torque)
        + quats
}

/// X5 checks (module docs).
pub fn x5_determinism_across_threads() -> Vec<Check> {
    let run = || -> Result<(DemSystem, DemSystem, Seen), DemError> {
        let mut a = build()?;
        let mut b = a.clone();
        let seen = run_in_pool(1, &mut a)?;
        run_in_pool(2, &mut b)?;
        Ok((a, b, seen))
    };
    let (a, b, seen) = match run() {
        Ok(x) => x,
        Err(e) => {
            return crate::cross::common::failed(CASE, "differing components", 0.0, &e);
        }
    };
    let mut out = vec![
        Check::new(
            CASE,
            format!("f64 state components differing bitwise after {STEPS} steps"),
            0.0,
            differing_components(&a, &b) as f64,
            Tolerance::Absolute(0.0),
        ),
        Check::new(
            CASE,
            "spheres (parallel loops need >= 2048)",
            2048.0,
            a.spheres().len() as f64,
            Tolerance::AtLeast,
        ),
        Check::new(
            CASE,
            "largest number of sphere-sphere contacts (sampled every 10 steps)",
            1.0,
            seen.max_pair_contacts as f64,
            Tolerance::AtLeast,
        ),
    ];
    for (w, touched) in a.config().walls.walls.iter().zip(&seen.touched) {
        out.push(Check::new(
            CASE,
            format!("wall `{}` touched by a sphere (1 = yes)", w.name),
            1.0,
            f64::from(u8::from(*touched)),
            Tolerance::Absolute(0.0),
        ));
    }
    out
}
