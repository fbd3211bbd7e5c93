//! X4: a rod thrown at a pore constriction narrower than its length is stopped across it and
//! passes along it.
//!
//! # Set-up
//!
//! The channel of `geometry::Geometry::constricted_channel` (walls 0–3 planes, walls 4–5 the
//! two teeth as `Shape::ExtrudedPolygon`, free `Outside`): 60 µm wide, 6 µm high, throat
//! 20 µm wide and 10 µm long at x = 100 µm, 45° ramps 20 µm long. A rod of N = 20 spheres
//! (r_p = 1 µm, 40 µm long: longer than the throat is wide, far wider than its diameter;
//! E_b = 1 GPa, ρ_p = 1100 kg/m³ as the seed's photoresist, β = 0.3; contact E = 100 MPa,
//! ν = 0.3, e = 0.5, μ = 0.3, rod and walls) moves along +x at mid-height. Gravity is off
//! (the seed neglects it; it would only press the rod on the floor).
//!
//! * **Across** (rod along y, centred): thrown at 0.2 m/s, its end spheres start 0.5 µm
//!   upstream of the ramps. It must be stopped: no sphere ever gets past the throat entrance
//!   `x_b = 95 µm`, and after the impact the rod moves back (centre-of-mass velocity along
//!   the channel ≤ 0) and has left the walls. No wall penetration: at every step, for every
//!   sphere, `d(centre) − r_p ≥ −δ_bound` with d the geometry's signed distance and
//!   `δ_bound = (15 M v² / (16 E* √r_p))^(2/5)` the Hertz overlap that would store the rod's
//!   whole kinetic energy ½ M v² in one contact (an upper bound by energy conservation;
//!   damping, friction, the 45° incidence and the two ends sharing the load only lower it).
//!   The mirror symmetry y → −y is kept (|P_y| ≤ 1e-9 M v) and energy is not created
//!   (kinetic + bond elastic energy at the end ≤ the initial kinetic energy).
//! * **Along** (rod along x, centred), thrown at 1 m/s with a superposed transverse (y) and
//!   axial bending/breathing vibration (amplitude 0.5 µm, far below the 9 µm clearance in the
//!   throat), front sphere starting 1 µm upstream of the ramps: it passes through, every
//!   sphere ending downstream of the throat exit `x_c = 105 µm`, without any wall contact;
//!   so there is no wall impulse and the momentum along the channel is conserved to
//!   round-off (1e-12 relative) although the bonds carry the vibration's internal forces.
//!
//! Measured (1.7 s): across, min clearance −6.7e-9 m against the bound −2.09e-8 m, largest x
//! 84.66 µm (< 95 µm), rebound at −0.161 m/s (0.81 of the impact speed: the ramps squeeze
//! the ends inward and the rod's axial spring gives most of that back), two wall contacts,
//! |P_y|/(M v) 4e-13, energy ratio 0.709; along, last sphere at 110.0 µm (> 105 µm), no wall
//! contact, tooth clearance ≥ 8.6 µm, P_x conserved to 4e-15.

use crate::bonds::rod_spec;
use crate::{Check, Tolerance};
use dem_bonds::{DemConfig, DemError, DemSystem, RodMaterial, RodSpec, estimate_time_step};
use geometry::{ConstrictionSpec, Geometry};
use glam::DVec3;

use crate::cross::common::sphere_mass;

/// Case name.
pub const CASE: &str = "X4 rod at a pore constriction";
/// Number of spheres N.
pub const SPHERES: usize = 20;
/// Sphere radius r_p (m).
pub const RADIUS: f64 = 1e-6;
/// Sphere density (kg/m³).
pub const DENSITY: f64 = 1100.0;
/// Impact speed of the rod thrown across the throat (m/s).
pub const SPEED_ACROSS: f64 = 0.2;
/// Speed of the rod thrown along the throat (m/s).
pub const SPEED_ALONG: f64 = 1.0;

/// The channel (see module docs).
pub fn spec() -> ConstrictionSpec {
    ConstrictionSpec {
        length: 200e-6,
        width: 60e-6,
        height: 6e-6,
        throat_width: 20e-6,
        throat_length: 10e-6,
        taper_length: 20e-6,
        throat_x: 100e-6,
    }
}

/// Contact material of the rod and the walls.
pub fn contact() -> contact_hertz::Material {
    contact_hertz::Material {
        youngs_modulus: 1e8,
        poisson_ratio: 0.3,
        restitution: 0.5,
        friction: 0.3,
        rolling_friction: 0.0,
    }
}

/// The rod material.
pub fn material() -> RodMaterial {
    RodMaterial {
        bond_youngs_modulus: 1e9,
        poisson_ratio: 0.3,
        density: DENSITY,
        bond_damping: 0.3,
        contact: contact(),
        breakage: None,
    }
}

/// Throat entrance x_b and exit x_c (m).
pub fn throat() -> (f64, f64) {
    let s = spec();
    (
        s.throat_x - 0.5 * s.throat_length,
        s.throat_x + 0.5 * s.throat_length,
    )
}

fn system(rod: RodSpec, walls: Geometry) -> Result<DemSystem, DemError> {
    let rods = [rod];
    let report = estimate_time_step(&[material()], &rods, &[])?;
    let config = DemConfig {
        domain_min: DVec3::new(-50e-6, -50e-6, -10e-6),
        domain_max: DVec3::new(250e-6, 50e-6, 20e-6),
        gravity: DVec3::ZERO,
        dt: 0.9 * report.limit,
        allow_unstable_dt: false,
        skin: 0.4 * RADIUS,
        walls,
        wall_material: contact(),
        contacts: true,
        max_speed: None,
        pair_history: Default::default(),
    };
    DemSystem::new(config, vec![material()], &rods, &[])
}

/// Measurements of one throw.
#[derive(Debug, Clone, Copy, Default)]
pub struct Throw {
    /// Smallest `d(centre) − r_p` over all spheres and steps (m); negative is an overlap.
    pub min_clearance: f64,
    /// Smallest `d(centre) − r_p` to the two teeth (walls 4–5) over all spheres and steps (m).
    pub min_tooth_clearance: f64,
    /// Largest x of any sphere centre over the run (m).
    pub max_x: f64,
    /// Smallest x of any sphere centre at the end (m).
    pub final_min_x: f64,
    /// Momentum at the start and end (kg m/s).
    pub momentum: [DVec3; 2],
    /// Kinetic energy at the start, kinetic + bond elastic energy at the end (J).
    pub energy: [f64; 2],
    /// Largest number of sphere–wall contacts at any step.
    pub max_wall_contacts: usize,
    /// Sphere–wall contacts at the end.
    pub final_wall_contacts: usize,
    /// Steps taken.
    pub steps: u64,
}

fn momentum(sys: &DemSystem) -> DVec3 {
    let s = sys.spheres();
    (0..s.len()).map(|k| s.mass[k] * s.velocity[k]).sum()
}

fn throw(mut sys: DemSystem, duration: f64) -> Result<Throw, DemError> {
    let walls = sys.config().walls.clone();
    let mut t = Throw {
        min_clearance: f64::INFINITY,
        min_tooth_clearance: f64::INFINITY,
        max_x: f64::NEG_INFINITY,
        momentum: [momentum(&sys), DVec3::ZERO],
        energy: [sys.energy().kinetic(), 0.0],
        ..Throw::default()
    };
    let steps = (duration / sys.dt()).ceil() as u64;
    for _ in 0..steps {
        let st = sys.step()?;
        t.max_wall_contacts = t
            .max_wall_contacts
            .max(st.contacts.map_or(0, |c| c.wall_contacts));
        let s = sys.spheres();
        for k in 0..s.len() {
            let x = s.position[k];
            t.min_clearance = t.min_clearance.min(walls.signed_distance(x) - s.radius[k]);
            let teeth = walls.walls[4..]
                .iter()
                .map(|w| w.shape.signed_distance(x))
                .fold(f64::INFINITY, f64::min);
            t.min_tooth_clearance = t.min_tooth_clearance.min(teeth - s.radius[k]);
            t.max_x = t.max_x.max(x.x);
        }
    }
    let s = sys.spheres();
    t.final_min_x = s.position.iter().map(|x| x.x).fold(f64::INFINITY, f64::min);
    t.momentum[1] = momentum(&sys);
    let e = sys.energy();
    t.energy[1] = e.kinetic() + e.bond_elastic;
    t.final_wall_contacts = sys.contact_stats().map_or(0, |c| c.wall_contacts);
    t.steps = sys.step_count();
    Ok(t)
}

/// The constricted channel of `s` (a geometry error as the config field `walls`).
fn channel_walls(s: &ConstrictionSpec) -> Result<Geometry, DemError> {
    Geometry::constricted_channel(s).map_err(|e| DemError::InvalidConfig {
        field: "walls".into(),
        value: "constricted_channel".into(),
        reason: e.to_string(),
    })
}

/// The rod thrown across the throat (along y, centred), run for 20 µs.
pub fn run_across() -> Result<Throw, DemError> {
    let (xb, _) = throat();
    let s = spec();
    let half = RADIUS * (SPHERES - 1) as f64;
    // The ramp meets y = ±half at x = x_b − (half − throat_width/2) (45°); the end spheres
    // touch it when their centres are √2 r_p upstream of that point.
    let x_touch = xb - (half - 0.5 * s.throat_width) - std::f64::consts::SQRT_2 * RADIUS;
    let start = DVec3::new(x_touch - 0.5e-6, -half, 0.5 * s.height);
    let velocity = DVec3::new(SPEED_ACROSS, 0.0, 0.0);
    let rod = rod_spec(RADIUS, start, DVec3::Y, SPHERES, velocity, vec![]);
    throw(system(rod, channel_walls(&s)?)?, 20e-6)
}

/// The rod thrown along the throat (along x, centred) with a superposed vibration, run until
/// its last sphere is 5 µm past the throat exit.
pub fn run_along() -> Result<Throw, DemError> {
    let (xb, xc) = throat();
    let s = spec();
    let length = 2.0 * RADIUS * (SPHERES - 1) as f64;
    let front = xb - s.taper_length - 1e-6;
    let start = DVec3::new(front - length, 0.0, 0.5 * s.height);
    let velocity = DVec3::new(SPEED_ALONG, 0.0, 0.0);
    let rod = rod_spec(RADIUS, start, DVec3::X, SPHERES, velocity, vec![]);
    let mut sys = system(rod, channel_walls(&s)?)?;
    // Free-free bending (y) and breathing (x) vibrations of amplitude ≈ 0.5 µm: velocity
    // amplitude a ω with ω an estimate of the first free-free bending frequency.
    let ei = material().bond_youngs_modulus * std::f64::consts::PI * RADIUS.powi(4) / 4.0;
    let lambda = sphere_mass(RADIUS, DENSITY) / (2.0 * RADIUS);
    let omega = (4.73 / length).powi(2) * (ei / lambda).sqrt();
    let a = 0.5e-6 * omega;
    let shape: Vec<DVec3> = (0..SPHERES)
        .map(|k| {
            let phase = std::f64::consts::PI * k as f64 / (SPHERES - 1) as f64;
            DVec3::new(0.2 * a * phase.cos(), a * (2.0 * phase).cos(), 0.0)
        })
        .collect();
    // Remove the perturbation's net momentum (the sampled cosines do not sum to zero).
    let mean = shape.iter().copied().sum::<DVec3>() / SPHERES as f64;
    for (k, dv) in shape.iter().enumerate() {
        let v = DVec3::new(SPEED_ALONG, 0.0, 0.0) + *dv - mean;
        sys.set_velocity(k as u64, v, DVec3::ZERO)?;
    }
    let travel = xc + 5e-6 - (front - length);
    throw(sys, travel / SPEED_ALONG)
}

/// X4 checks (module docs).
pub fn x4_rod_at_a_constriction() -> Vec<Check> {
    let (xb, xc) = throat();
    let m = sphere_mass(RADIUS, DENSITY);
    let big_m = SPHERES as f64 * m;
    let e_star = contact_hertz::effective_youngs_modulus(&contact(), &contact());
    let bound = contact_hertz::hertz_max_overlap(e_star, RADIUS, big_m, SPEED_ACROSS);
    let mut out = Vec::new();
    match run_across() {
        Ok(t) => {
            let p0 = big_m * SPEED_ACROSS;
            out.extend([
                Check::new(
                    CASE,
                    "across: min over steps and spheres of d(centre) - r (m) vs -delta_bound",
                    -bound,
                    t.min_clearance,
                    Tolerance::AtLeast,
                ),
                Check::new(
                    CASE,
                    "across: largest sphere x over the run (m) vs throat entrance x_b",
                    xb,
                    t.max_x,
                    Tolerance::AtMost,
                ),
                Check::new(
                    CASE,
                    "across: centre-of-mass velocity along the channel at the end (m/s)",
                    0.0,
                    t.momentum[1].x / big_m,
                    Tolerance::AtMost,
                ),
                Check::new(
                    CASE,
                    "across: sphere-wall contacts during the impact (at least the two ends)",
                    2.0,
                    t.max_wall_contacts as f64,
                    Tolerance::AtLeast,
                ),
                Check::new(
                    CASE,
                    "across: sphere-wall contacts at the end (rebounded)",
                    0.0,
                    t.final_wall_contacts as f64,
                    Tolerance::Absolute(0.0),
                ),
                Check::new(
                    CASE,
                    "across: |P_y| / (M v) at the end (mirror symmetry)",
                    1e-9,
                    t.momentum[1].y.abs() / p0,
                    Tolerance::AtMost,
                ),
                Check::new(
                    CASE,
                    "across: (kinetic + bond elastic energy at the end) / initial kinetic energy",
                    1.0,
                    t.energy[1] / t.energy[0],
                    Tolerance::AtMost,
                ),
            ]);
        }
        Err(e) => out.extend(crate::cross::common::failed(
            CASE,
            "across: min clearance (m)",
            -bound,
            &e,
        )),
    }
    match run_along() {
        Ok(t) => {
            out.extend([
                Check::new(
                    CASE,
                    "along: smallest sphere x at the end (m) vs throat exit x_c",
                    xc,
                    t.final_min_x,
                    Tolerance::AtLeast,
                ),
                Check::new(
                    CASE,
                    "along: sphere-wall contacts at any step",
                    0.0,
                    t.max_wall_contacts as f64,
                    Tolerance::AtMost,
                ),
                Check::new(
                    CASE,
                    "along: min over steps and spheres of d(centre) - r to the teeth (m)",
                    0.0,
                    t.min_tooth_clearance,
                    Tolerance::AtLeast,
                ),
                Check::new(
                    CASE,
                    "along: min over steps and spheres of d(centre) - r to any wall (m)",
                    0.0,
                    t.min_clearance,
                    Tolerance::AtLeast,
                ),
                Check::new(
                    CASE,
                    "along: momentum along the channel at the end (kg m/s) vs start",
                    t.momentum[0].x,
                    t.momentum[1].x,
                    Tolerance::Relative(1e-12),
                ),
            ]);
        }
        Err(e) => out.extend(crate::cross::common::failed(
            CASE,
            "along: smallest sphere x at the end (m)",
            xc,
            &e,
        )),
    }
    out
}
