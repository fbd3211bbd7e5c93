//! Shared helpers for the contact-model tests: sphere packs and a tiny integrator.

#![allow(dead_code)]

use bench_cases::dem::{SplitMix, deck_contact_material};
use contact_hertz::Material;
use dem_bonds::contacts::{ContactModel, ContactStats};
use dem_bonds::spheres::{SphereId, Spheres};
use geometry::{Geometry, Shape, Wall};
use glam::{DQuat, DVec3};

/// SplitMix64 uniform numbers in [0, 1).
pub struct Rng(pub u64);

impl Rng {
    /// The next number (the bench decks' [`SplitMix`] sequence).
    pub fn next(&mut self) -> f64 {
        let mut g = SplitMix(self.0);
        let x = g.next_f64();
        self.0 = g.0;
        x
    }
    pub fn vec(&mut self) -> DVec3 {
        DVec3::new(self.next(), self.next(), self.next())
    }
}

/// The anchor deck's material (LIGGGHTS settle.in): E = 5 MPa, ν = 0.45, e = 0.3, μ = 0.5,
/// μ_r = 0.1.
pub fn deck_material() -> Material {
    deck_contact_material()
}

/// A stiffer second material for mixed-material packs.
pub fn second_material() -> Material {
    Material {
        youngs_modulus: 2e7,
        poisson_ratio: 0.3,
        restitution: 0.6,
        friction: 0.3,
        rolling_friction: 0.05,
    }
}

/// Appends a sphere with density `rho`.
#[allow(clippy::too_many_arguments)]
pub fn push(
    s: &mut Spheres,
    id: SphereId,
    material: u32,
    r: f64,
    rho: f64,
    x: DVec3,
    v: DVec3,
    w: DVec3,
) {
    let m = 4.0 / 3.0 * std::f64::consts::PI * r * r * r * rho;
    s.id.push(id);
    s.rod.push(u32::MAX);
    s.material.push(material);
    s.radius.push(r);
    s.mass.push(m);
    s.inertia.push(0.4 * m * r * r);
    s.position.push(x);
    s.velocity.push(v);
    s.omega.push(w);
    s.orientation.push(DQuat::IDENTITY);
    s.force.push(DVec3::ZERO);
    s.torque.push(DVec3::ZERO);
    s.external_force.push(DVec3::ZERO);
    s.external_torque.push(DVec3::ZERO);
    s.fixity.push(Default::default());
}

/// Open-top box of planes `0 ≤ x, y ≤ l`, `z ≥ 0` (the deck's walls).
pub fn open_box(l: f64) -> Geometry {
    let plane =
        |name: &str, point: DVec3, normal: DVec3| Wall::new(name, Shape::Plane { point, normal });
    Geometry {
        walls: vec![
            plane("floor", DVec3::ZERO, DVec3::Z),
            plane("x0", DVec3::ZERO, DVec3::X),
            plane("x1", DVec3::new(l, 0.0, 0.0), -DVec3::X),
            plane("y0", DVec3::ZERO, DVec3::Y),
            plane("y1", DVec3::new(0.0, l, 0.0), -DVec3::Y),
        ],
    }
}

/// A dense random pack of `n` spheres (radius `r`, mixed materials, some overlapping) in a box
/// of side `l`, with random velocities and spins; ids not in storage order.
pub fn random_pack(n: usize, l: f64, r: f64, seed: u64) -> Spheres {
    let mut rng = Rng(seed);
    let mut s = Spheres::default();
    for k in 0..n {
        let x = DVec3::new(0.8 * r, 0.8 * r, 0.8 * r) + rng.vec() * (l - 1.6 * r);
        let v = (rng.vec() - DVec3::splat(0.5)) * 0.4;
        let w = (rng.vec() - DVec3::splat(0.5)) * 200.0;
        let rk = r * (0.8 + 0.4 * rng.next());
        push(
            &mut s,
            (k as u64 * 7919) % 1_000_003,
            (k % 2) as u32,
            rk,
            2500.0,
            x,
            v,
            w,
        );
    }
    s
}

/// One semi-implicit Euler step with gravity `g` and the contact forces of `model`.
pub fn step(model: &mut ContactModel, s: &mut Spheres, dt: f64, g: DVec3) -> ContactStats {
    let n = s.len();
    let mut f: Vec<DVec3> = s.mass.iter().map(|&m| g * m).collect();
    let mut t = vec![DVec3::ZERO; n];
    let stats = model.accumulate(s, dt, &mut f, &mut t);
    for k in 0..n {
        s.velocity[k] += f[k] / s.mass[k] * dt;
        s.omega[k] += t[k] / s.inertia[k] * dt;
        s.position[k] += s.velocity[k] * dt;
    }
    s.force = f;
    s.torque = t;
    stats
}

/// Bitwise equality of two vector lists.
pub fn bits_equal(a: &[DVec3], b: &[DVec3]) -> bool {
    a.len() == b.len()
        && a.iter().zip(b).all(|(x, y)| {
            x.to_array()
                .iter()
                .zip(y.to_array().iter())
                .all(|(p, q)| p.to_bits() == q.to_bits())
        })
}

/// `n` spheres on a jittered simple-cubic lattice of pitch `pitch` (first centre at `r`), radius
/// `r`, small random velocities (±`v`) and spins: with `pitch < 2 r` every neighbour pair overlaps
/// gently (a compressed, non-explosive pack).
pub fn lattice_pack(n: usize, r: f64, pitch: f64, v: f64, seed: u64) -> (Spheres, f64) {
    let mut rng = Rng(seed);
    let side = (n as f64).cbrt().ceil() as usize;
    let mut s = Spheres::default();
    for k in 0..n {
        let ijk = DVec3::new(
            (k % side) as f64,
            ((k / side) % side) as f64,
            (k / (side * side)) as f64,
        );
        let jitter = (rng.vec() - DVec3::splat(0.5)) * (0.02 * r);
        let x = DVec3::splat(r) + ijk * pitch + jitter;
        let vel = (rng.vec() - DVec3::splat(0.5)) * (2.0 * v);
        let w = (rng.vec() - DVec3::splat(0.5)) * (2.0 * v / r);
        push(
            &mut s,
            (k as u64 * 7919) % 1_000_003,
            (k % 2) as u32,
            r,
            2500.0,
            x,
            vel,
            w,
        );
    }
    (s, (side - 1) as f64 * pitch + 2.0 * r)
}
