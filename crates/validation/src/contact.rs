//! Validation cases A1–A5 of REFERENCES.md §A, run with contact-hertz's contact laws and a minimal
//! one- or two-body DEM ([`MiniDem`]: velocity Verlet for translation and rotation as LIGGGHTS
//! `fix nve/sphere`, tangential history carried per contact, static [`geometry::Shape`] walls,
//! gravity). Each case returns [`Check`]s; [`all`] runs them all. [`e1_liggghts_trajectories`]
//! replays reference runs of the LIGGGHTS 3.8.0 binary and checks agreement to round-off.
//!
//! Materials: A1, A2, A4, A5 use the LIGGGHTS anchor deck's material (`anchors/liggghts/settle.in`:
//! E = 5 MPa, ν = 0.45, ρ = 2500 kg/m³, R = 1.5 mm) with the case's e, μ, μ_r; A3 uses the
//! aluminium-oxide sphere of Chung & Ooi (2011) test 6 (E = 380 GPa, ν = 0.23,
//! ρ = 4000 kg/m³, R = 2.55 mm, μ = 0.092, e = 0.98, |v| = 3.9 m/s).

use crate::{Check, Tolerance};
use contact_hertz::{
    ContactKinematics, Material, PairCoefficients, TangentialHistory, contact_force,
    hertz_contact_time, hertz_max_overlap,
};
use geometry::{FreeSide, Shape, SurfaceContact};
use glam::DVec3;

/// Standard gravity (m/s²) used by the cases with gravity.
pub const G: f64 = 9.81;

/// A rigid sphere of the validation integrator.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Body {
    /// Centre position (m).
    pub x: DVec3,
    /// Velocity (m/s).
    pub v: DVec3,
    /// Angular velocity (rad/s).
    pub w: DVec3,
    /// Radius (m).
    pub radius: f64,
    /// Mass (kg).
    pub mass: f64,
}

impl Body {
    /// A sphere at rest at `x` with radius `radius` and density `density`.
    pub fn sphere(x: DVec3, radius: f64, density: f64) -> Self {
        Self {
            x,
            v: DVec3::ZERO,
            w: DVec3::ZERO,
            radius,
            mass: 4.0 / 3.0 * std::f64::consts::PI * radius.powi(3) * density,
        }
    }

    /// Moment of inertia of a solid sphere, `2/5 m R²`.
    pub fn inertia(&self) -> f64 {
        0.4 * self.mass * self.radius * self.radius
    }
}

/// Minimal DEM for the validation cases: spheres, static walls, gravity; LIGGGHTS-style velocity
/// Verlet (`fix nve/sphere`: half kick, drift, force evaluation with the half-step velocities,
/// half kick), contact histories keyed by `(i, j)` and `(sphere, wall, feature)` and dropped when
/// a contact opens.
#[derive(Debug, Clone)]
pub struct MiniDem {
    /// The spheres.
    pub bodies: Vec<Body>,
    /// Static walls.
    pub walls: Vec<Shape>,
    /// Sphere–sphere pair coefficients.
    pub pair: PairCoefficients,
    /// Sphere–wall pair coefficients.
    pub wall_pair: PairCoefficients,
    /// Gravitational acceleration (m/s²).
    pub gravity: DVec3,
    /// Time step (s).
    pub dt: f64,
    /// Simulated time (s).
    pub time: f64,
    /// Force on each sphere from the last evaluation (N).
    pub forces: Vec<DVec3>,
    /// Torque on each sphere from the last evaluation (N m).
    pub torques: Vec<DVec3>,
    pair_hist: Vec<(usize, usize, TangentialHistory)>,
    wall_hist: Vec<(usize, u32, u32, TangentialHistory)>,
    scratch: Vec<SurfaceContact>,
    started: bool,
}

impl MiniDem {
    /// A system of `bodies` and `walls` with the given pair coefficients, gravity and step.
    pub fn new(
        bodies: Vec<Body>,
        walls: Vec<Shape>,
        pair: PairCoefficients,
        wall_pair: PairCoefficients,
        gravity: DVec3,
        dt: f64,
    ) -> Self {
        let n = bodies.len();
        Self {
            bodies,
            walls,
            pair,
            wall_pair,
            gravity,
            dt,
            time: 0.0,
            forces: vec![DVec3::ZERO; n],
            torques: vec![DVec3::ZERO; n],
            pair_hist: Vec::new(),
            wall_hist: Vec::new(),
            scratch: Vec::new(),
            started: false,
        }
    }

    /// Forces and torques at the current state; `hist_dt` is the history increment step (0 for
    /// the set-up evaluation, as LIGGGHTS does not update contact history during `setup`).
    fn compute_forces(&mut self, hist_dt: f64) {
        let n = self.bodies.len();
        for k in 0..n {
            self.forces[k] = self.gravity * self.bodies[k].mass;
            self.torques[k] = DVec3::ZERO;
        }
        let mut new_pairs = Vec::with_capacity(self.pair_hist.len());
        for i in 0..n {
            for j in (i + 1)..n {
                let (a, b) = (self.bodies[i], self.bodies[j]);
                let Some(kin) = ContactKinematics::sphere_sphere(
                    a.x, b.x, a.radius, b.radius, a.mass, b.mass, a.v, b.v, a.w, b.w,
                ) else {
                    continue;
                };
                let mut h = self
                    .pair_hist
                    .iter()
                    .find(|(p, q, _)| *p == i && *q == j)
                    .map(|e| e.2)
                    .unwrap_or_default();
                let cf = contact_force(&self.pair, &kin, &mut h, hist_dt);
                self.forces[i] += cf.force_i;
                self.forces[j] -= cf.force_i;
                self.torques[i] += cf.torque_i;
                self.torques[j] += cf.torque_j;
                new_pairs.push((i, j, h));
            }
        }
        self.pair_hist = new_pairs;
        let mut new_walls = Vec::with_capacity(self.wall_hist.len());
        for i in 0..n {
            let b = self.bodies[i];
            for (k, wall) in self.walls.iter().enumerate() {
                self.scratch.clear();
                wall.sphere_contacts(b.x, b.radius, &mut self.scratch);
                for c in &self.scratch {
                    let Some(kin) = ContactKinematics::sphere_wall(c, b.radius, b.mass, b.v, b.w)
                    else {
                        continue;
                    };
                    let key = (i, k as u32, c.feature);
                    let mut h = self
                        .wall_hist
                        .iter()
                        .find(|e| (e.0, e.1, e.2) == key)
                        .map(|e| e.3)
                        .unwrap_or_default();
                    let cf = contact_force(&self.wall_pair, &kin, &mut h, hist_dt);
                    self.forces[i] += cf.force_i;
                    self.torques[i] += cf.torque_i;
                    new_walls.push((key.0, key.1, key.2, h));
                }
            }
        }
        self.wall_hist = new_walls;
    }

    /// One velocity-Verlet step.
    pub fn step(&mut self) {
        if !self.started {
            self.compute_forces(0.0);
            self.started = true;
        }
        let h = 0.5 * self.dt;
        for (k, b) in self.bodies.iter_mut().enumerate() {
            b.v += self.forces[k] * (h / b.mass);
            b.w += self.torques[k] * (h / b.inertia());
            b.x += b.v * self.dt;
        }
        self.compute_forces(self.dt);
        for (k, b) in self.bodies.iter_mut().enumerate() {
            b.v += self.forces[k] * (h / b.mass);
            b.w += self.torques[k] * (h / b.inertia());
        }
        self.time += self.dt;
    }

    /// Smallest surface gap of body `k`: to the other spheres and to the walls (< 0 overlapping).
    pub fn gap(&self, k: usize) -> f64 {
        let b = &self.bodies[k];
        let mut g = self
            .walls
            .iter()
            .map(|w| w.signed_distance(b.x) - b.radius)
            .fold(f64::INFINITY, f64::min);
        for (j, o) in self.bodies.iter().enumerate() {
            if j != k {
                g = g.min((b.x - o.x).length() - b.radius - o.radius);
            }
        }
        g
    }

    /// Sets (or creates) the tangential history of the contact of body `body` with feature
    /// `feature` of wall `wall`, e.g. to start a case in a state of steady sliding.
    pub fn set_wall_history(&mut self, body: usize, wall: u32, feature: u32, h: TangentialHistory) {
        match self
            .wall_hist
            .iter_mut()
            .find(|e| (e.0, e.1, e.2) == (body, wall, feature))
        {
            Some(e) => e.3 = h,
            None => self.wall_hist.push((body, wall, feature, h)),
        }
    }

    /// Number of open contacts (sphere–sphere + sphere–wall features) after the last step.
    pub fn open_contacts(&self) -> usize {
        self.pair_hist.len() + self.wall_hist.len()
    }
}

/// The LIGGGHTS anchor material (`settle.in`) with the given restitution, friction and rolling
/// friction.
pub fn anchor_material(restitution: f64, friction: f64, rolling_friction: f64) -> Material {
    Material {
        youngs_modulus: 5.0e6,
        poisson_ratio: 0.45,
        restitution,
        friction,
        rolling_friction,
    }
}

/// Anchor sphere radius (m) and density (kg/m³) of `settle.in`.
pub const ANCHOR_RADIUS: f64 = 1.5e-3;
/// Anchor density (kg/m³).
pub const ANCHOR_DENSITY: f64 = 2500.0;

/// Result of one collision run by [`run_impact`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Impact {
    /// Contact duration from the interpolated zero crossings of the gap (s).
    pub duration: f64,
    /// Maximum overlap, refined by a parabola through the three deepest samples (m).
    pub max_overlap: f64,
    /// Number of steps with overlap.
    pub steps_in_contact: usize,
}

/// Steps `sim` until the gap `gap(sim)` has become negative and then non-negative again and all
/// contacts have opened (at most `max_steps`); `None` if that does not happen.
pub fn run_impact(
    sim: &mut MiniDem,
    gap: impl Fn(&MiniDem) -> f64,
    max_steps: usize,
) -> Option<Impact> {
    let mut g_prev = gap(sim);
    let mut t_prev = sim.time;
    let mut t_in = None;
    let mut samples: [(f64, f64); 3] = [(0.0, 0.0); 3];
    let mut window = (f64::INFINITY, [(0.0, 0.0); 3]);
    let mut steps = 0usize;
    let mut count = 0usize;
    for _ in 0..max_steps {
        sim.step();
        let g = gap(sim);
        let t = sim.time;
        samples = [samples[1], samples[2], (t, g)];
        count += 1;
        if t_in.is_none() && g < 0.0 {
            t_in = Some(t_prev + (t - t_prev) * g_prev / (g_prev - g));
        }
        if t_in.is_some() {
            if g < 0.0 {
                steps += 1;
            }
            // The minimum of the previous sample, with its neighbours.
            if count >= 3
                && samples[1].1 < window.0
                && samples[1].1 <= samples[0].1
                && samples[1].1 <= samples[2].1
            {
                window = (samples[1].1, samples);
            }
            if g >= 0.0 && sim.open_contacts() == 0 {
                let t_out = t_prev + (t - t_prev) * (-g_prev) / (g - g_prev);
                let [(_, a), (_, b), (_, c)] = window.1;
                let curv = a - 2.0 * b + c;
                let g_min = if curv > 0.0 {
                    b - (a - c) * (a - c) / (8.0 * curv)
                } else {
                    b
                };
                return Some(Impact {
                    duration: t_out - t_in?,
                    max_overlap: -g_min,
                    steps_in_contact: steps,
                });
            }
        }
        g_prev = g;
        t_prev = t;
    }
    None
}

fn rel(case: &str, quantity: &str, reference: f64, measured: f64, tol: f64) -> Check {
    Check::new(
        case,
        quantity,
        reference,
        measured,
        Tolerance::Relative(tol),
    )
}

fn floor() -> Shape {
    Shape::Plane {
        point: DVec3::ZERO,
        normal: DVec3::Z,
    }
}

/// A sphere approaching a wall along `-n` with speed `v`, its surface `gap0` from the wall point
/// `p` with normal `n`.
fn wall_impact(
    wall: Shape,
    p: DVec3,
    n: DVec3,
    mat: &Material,
    radius: f64,
    v: f64,
    steps_per_contact: f64,
) -> (MiniDem, f64) {
    let coef = PairCoefficients::new(mat, mat);
    let mut b = Body::sphere(DVec3::ZERO, radius, ANCHOR_DENSITY);
    let tc = hertz_contact_time(coef.e_star, radius, b.mass, v);
    let dt = tc / steps_per_contact;
    // Start 3.37 steps of free flight away (not a whole number of steps).
    b.x = p + n * (radius + 3.37 * v * dt);
    b.v = -n * v;
    (
        MiniDem::new(vec![b], vec![wall], coef, coef, DVec3::ZERO, dt),
        tc,
    )
}

/// A1: elastic (e = 1) Hertz normal impact, sphere–wall and unequal sphere–sphere, at 50 steps
/// per contact: contact duration, maximum overlap and the energy identity against
/// REFERENCES §A1, 1 %.
pub fn a1_hertz_impact() -> Vec<Check> {
    let mut out = Vec::new();
    let mat = anchor_material(1.0, 0.5, 0.0);
    let v = 0.5;
    let steps_per_contact = 50.0;

    // Sphere–wall.
    let case = "A1 Hertz elastic impact, sphere–wall (R 1.5 mm, v 0.5 m/s, 50 steps/contact)";
    let (mut sim, tc) = wall_impact(
        floor(),
        DVec3::ZERO,
        DVec3::Z,
        &mat,
        ANCHOR_RADIUS,
        v,
        steps_per_contact,
    );
    let (e_star, r_eff, m_eff) = (sim.wall_pair.e_star, ANCHOR_RADIUS, sim.bodies[0].mass);
    let imp = run_impact(&mut sim, |s| s.gap(0), 10_000);
    push_a1(
        &mut out,
        case,
        imp,
        tc,
        e_star,
        r_eff,
        m_eff,
        v,
        sim.bodies[0].v.z / v,
    );

    // Sphere–sphere, unequal radii (effective R*, m*).
    let case =
        "A1 Hertz elastic impact, sphere–sphere (R 1.5 / 1.0 mm, v_rel 0.5 m/s, 50 steps/contact)";
    let coef = PairCoefficients::new(&mat, &mat);
    let (r1, r2) = (1.5e-3, 1.0e-3);
    let mut b1 = Body::sphere(DVec3::ZERO, r1, ANCHOR_DENSITY);
    let mut b2 = Body::sphere(DVec3::ZERO, r2, ANCHOR_DENSITY);
    let m_eff = b1.mass * b2.mass / (b1.mass + b2.mass);
    let r_eff = r1 * r2 / (r1 + r2);
    let tc = hertz_contact_time(coef.e_star, r_eff, m_eff, v);
    let dt = tc / steps_per_contact;
    // Centre of mass at rest; approach along x.
    b1.v = DVec3::X * (v * b2.mass / (b1.mass + b2.mass));
    b2.v = -DVec3::X * (v * b1.mass / (b1.mass + b2.mass));
    b2.x = DVec3::X * (r1 + r2 + 3.37 * v * dt);
    let mut sim = MiniDem::new(vec![b1, b2], Vec::new(), coef, coef, DVec3::ZERO, dt);
    let imp = run_impact(&mut sim, |s| s.gap(0), 10_000);
    let v_after = (sim.bodies[1].v - sim.bodies[0].v).x / v;
    push_a1(
        &mut out,
        case,
        imp,
        tc,
        coef.e_star,
        r_eff,
        m_eff,
        v,
        v_after,
    );
    out
}

#[allow(clippy::too_many_arguments)]
fn push_a1(
    out: &mut Vec<Check>,
    case: &str,
    imp: Option<Impact>,
    tc: f64,
    e_star: f64,
    r_eff: f64,
    m_eff: f64,
    v: f64,
    rebound_ratio: f64,
) {
    let (dur, dmax) = imp.map_or((f64::NAN, f64::NAN), |i| (i.duration, i.max_overlap));
    out.push(rel(case, "contact duration t_c (s)", tc, dur, 0.01));
    let dref = hertz_max_overlap(e_star, r_eff, m_eff, v);
    out.push(rel(case, "max overlap δ_max (m)", dref, dmax, 0.01));
    out.push(rel(
        case,
        "energy (8/15) E* √R* δ_max^(5/2) vs ½ m* v² (J)",
        0.5 * m_eff * v * v,
        8.0 / 15.0 * e_star * r_eff.sqrt() * dmax.powf(2.5),
        0.01,
    ));
    out.push(rel(
        case,
        "rebound / approach speed (e = 1)",
        1.0,
        rebound_ratio,
        0.01,
    ));
}

/// A2: coefficient of restitution of the LIGGGHTS Hertz damping for e ∈ {0.3, 0.5, 0.9},
/// sphere–wall and sphere–sphere, 2 %; plus e = 0.5 normal hits on every wall shape through the
/// geometry crate (plane, container floor, cylinder post, polygon face, polygon vertex).
pub fn a2_restitution() -> Vec<Check> {
    let mut out = Vec::new();
    let v = 0.5;
    for e in [0.3, 0.5, 0.9] {
        let mat = anchor_material(e, 0.5, 0.1);
        let (mut sim, _) = wall_impact(
            floor(),
            DVec3::ZERO,
            DVec3::Z,
            &mat,
            ANCHOR_RADIUS,
            v,
            100.0,
        );
        let ok = run_impact(&mut sim, |s| s.gap(0), 100_000).is_some();
        let measured = if ok { sim.bodies[0].v.z / v } else { f64::NAN };
        out.push(rel(
            &format!("A2 restitution e = {e}, sphere–wall (v 0.5 m/s)"),
            "rebound / approach normal speed",
            e,
            measured,
            0.02,
        ));

        let coef = PairCoefficients::new(&mat, &mat);
        let mut b1 = Body::sphere(DVec3::ZERO, ANCHOR_RADIUS, ANCHOR_DENSITY);
        let mut b2 = b1;
        let tc = hertz_contact_time(coef.e_star, 0.5 * ANCHOR_RADIUS, 0.5 * b1.mass, v);
        let dt = tc / 100.0;
        b1.v = DVec3::X * (0.5 * v);
        b2.v = -DVec3::X * (0.5 * v);
        b2.x = DVec3::X * (2.0 * ANCHOR_RADIUS + 3.37 * v * dt);
        let mut sim = MiniDem::new(vec![b1, b2], Vec::new(), coef, coef, DVec3::ZERO, dt);
        let ok = run_impact(&mut sim, |s| s.gap(0), 100_000).is_some();
        let measured = if ok {
            (sim.bodies[1].v - sim.bodies[0].v).x / v
        } else {
            f64::NAN
        };
        out.push(rel(
            &format!("A2 restitution e = {e}, sphere–sphere (v_rel 0.5 m/s)"),
            "rebound / approach normal speed",
            e,
            measured,
            0.02,
        ));
    }
    let e = 0.5;
    let mat = anchor_material(e, 0.5, 0.1);
    for (name, wall, p, n) in geometry_targets() {
        let measured = wall_rebound(wall, p, n, &mat, v);
        out.push(rel(
            &format!("A2 restitution e = {e}, normal hit on {name}"),
            "rebound / approach normal speed",
            e,
            measured,
            0.02,
        ));
    }
    out
}

/// Rebound ratio of a normal hit at speed `v` on `wall` at surface point `p` with normal `n`
/// (NaN if the collision does not complete).
pub fn wall_rebound(wall: Shape, p: DVec3, n: DVec3, mat: &Material, v: f64) -> f64 {
    let (mut sim, _) = wall_impact(wall, p, n, mat, ANCHOR_RADIUS, v, 100.0);
    if run_impact(&mut sim, |s| s.gap(0), 100_000).is_none() {
        return f64::NAN;
    }
    sim.bodies[0].v.dot(n) / v
}

/// Named wall features for normal-hit tests: `(name, shape, surface point, outward normal)`.
pub fn geometry_targets() -> Vec<(&'static str, Shape, DVec3, DVec3)> {
    let s2 = std::f64::consts::FRAC_1_SQRT_2;
    let tilted = DVec3::new(0.3, -0.2, 1.0).normalize();
    let square = vec![[0.0, 0.0], [0.02, 0.0], [0.02, 0.02], [0.0, 0.02]];
    vec![
        (
            "a tilted plane",
            Shape::Plane {
                point: DVec3::new(0.01, 0.0, -0.02),
                normal: tilted,
            },
            DVec3::new(0.01, 0.0, -0.02),
            tilted,
        ),
        (
            "a box container floor",
            Shape::Box {
                min: DVec3::splat(-0.05),
                max: DVec3::splat(0.05),
                free: FreeSide::Inside,
            },
            DVec3::new(0.01, -0.02, -0.05),
            DVec3::Z,
        ),
        (
            "a cylinder post side",
            Shape::Cylinder {
                start: DVec3::ZERO,
                end: DVec3::new(0.0, 0.0, 0.05),
                radius: 0.004,
                free: FreeSide::Outside,
            },
            DVec3::new(0.004 * s2, 0.004 * s2, 0.02),
            DVec3::new(s2, s2, 0.0),
        ),
        (
            "an extruded polygon edge (side face)",
            Shape::ExtrudedPolygon {
                vertices: square.clone(),
                z_min: 0.0,
                z_max: 0.02,
                free: FreeSide::Outside,
            },
            DVec3::new(0.02, 0.008, 0.01),
            DVec3::X,
        ),
        (
            "an extruded polygon vertex (vertical edge)",
            Shape::ExtrudedPolygon {
                vertices: square,
                z_min: 0.0,
                z_max: 0.02,
                free: FreeSide::Outside,
            },
            DVec3::new(0.02, 0.02, 0.01),
            DVec3::new(s2, s2, 0.0),
        ),
    ]
}

/// Chung & Ooi (2011) test-6 material: aluminium-oxide sphere on the same material.
pub fn chung_ooi_material() -> Material {
    Material {
        youngs_modulus: 380e9,
        poisson_ratio: 0.23,
        restitution: 0.98,
        friction: 0.092,
        rolling_friction: 0.0,
    }
}

/// A3: oblique impact on a wall in the gross-sliding regime (Chung & Ooi 2011,
/// REFERENCES §A3): tangential velocity change `μ (1+e) v_n` and rebound spin
/// `(5/2) μ (1+e) v_n / R`, at incidence angles 45°, 60° and 80° from the normal
/// (all beyond the sliding threshold `tan θ ≥ (7/2) μ (1+e)`, θ ≥ 32.5°), 2 %.
///
/// The closed form assumes a friction impulse `μ ∫F_n dt`; LIGGGHTS caps the spring at
/// `μ |F_n|`, and a damped Hertz contact ends with a short tensile phase, so the friction
/// impulse exceeds `μ (1+e) m v_n` as e drops. With the anchor material (E = 5 MPa) at θ = 60°,
/// v = 0.5 m/s contact-hertz (like LIGGGHTS) gives Δv_x 11.8 % and ω_y' 10.7 % above the closed
/// form at e = 0.5, μ = 0.3, but +0.08 % / −1.2 % at e = 0.9 (the spin deficit is the lever
/// `R − δ/2` of a soft contact). The check therefore uses Chung & Ooi's hard, nearly elastic
/// material.
pub fn a3_oblique_impact() -> Vec<Check> {
    let mut out = Vec::new();
    let mat = chung_ooi_material();
    let coef = PairCoefficients::new(&mat, &mat);
    let (r, rho, speed) = (2.55e-3, 4000.0, 3.9);
    let (mu, e) = (mat.friction, mat.restitution);
    for deg in [45.0f64, 60.0, 80.0] {
        let th = deg.to_radians();
        let (vt, vn) = (speed * th.sin(), speed * th.cos());
        let mut b = Body::sphere(DVec3::ZERO, r, rho);
        let tc = hertz_contact_time(coef.e_star, r, b.mass, vn);
        let dt = tc / 200.0;
        b.x = DVec3::new(0.0, 0.0, r + 3.37 * vn * dt);
        b.v = DVec3::new(vt, 0.0, -vn);
        let mut sim = MiniDem::new(vec![b], vec![floor()], coef, coef, DVec3::ZERO, dt);
        let ok = run_impact(&mut sim, |s| s.gap(0), 100_000).is_some();
        let b = sim.bodies[0];
        let case = format!("A3 oblique impact, sliding (Chung & Ooi test 6, θ = {deg}°)");
        let (dvx, wy) = if ok {
            (vt - b.v.x, b.w.y)
        } else {
            (f64::NAN, f64::NAN)
        };
        out.push(rel(
            &case,
            "tangential velocity change v_x − v_x' (m/s)",
            mu * (1.0 + e) * vn,
            dvx,
            0.02,
        ));
        out.push(rel(
            &case,
            "rebound spin ω_y' (rad/s)",
            2.5 * mu * (1.0 + e) * vn / r,
            wy,
            0.02,
        ));
        out.push(rel(
            &case,
            "rebound tangential velocity v_x' (m/s)",
            vt - mu * (1.0 + e) * vn,
            if ok { b.v.x } else { f64::NAN },
            0.02,
        ));
    }
    out
}

/// A sphere resting on the floor at its static Hertz overlap under gravity.
fn resting_sphere(coef: &PairCoefficients) -> Body {
    let mut b = Body::sphere(DVec3::ZERO, ANCHOR_RADIUS, ANCHOR_DENSITY);
    let f = b.mass * G;
    // m g = 4/3 E* √R δ^(3/2)
    let delta = (f / (4.0 / 3.0 * coef.e_star * ANCHOR_RADIUS.sqrt())).powf(2.0 / 3.0);
    b.x = DVec3::new(0.0, 0.0, ANCHOR_RADIUS - delta);
    b
}

/// A4: a sphere launched without spin on a plane under gravity slides with deceleration μg and
/// rolls without slip from `u = 5 u0 / 7` on (REFERENCES §A4), 1 % on the final speed and spin,
/// 2 % on the slip duration `2 u0 / (7 μ g)`. The sphere starts in steady sliding: its
/// tangential spring is preloaded to the Coulomb cap (otherwise the LIGGGHTS-style set-up
/// evaluation, which does not update history, would apply an uncapped tangential damping force
/// `γ_t u0` for the first half step — physically a launch transient, not part of the case).
pub fn a4_slip_cessation() -> Vec<Check> {
    let mut out = Vec::new();
    for (mu, u0) in [(0.5, 0.1), (0.2, 0.3)] {
        let mat = anchor_material(0.3, mu, 0.0);
        let coef = PairCoefficients::new(&mat, &mat);
        let mut b = resting_sphere(&coef);
        b.v = DVec3::X * u0;
        let dt = 1e-5;
        let t_slip = 2.0 * u0 / (7.0 * mu * G);
        let mut sim = MiniDem::new(vec![b], vec![floor()], coef, coef, DVec3::NEG_Z * G, dt);
        let delta = b.radius - b.x.z;
        let kt = 8.0 * coef.g_star * (b.radius * delta).sqrt();
        let cap = mu * b.mass * G;
        sim.set_wall_history(
            0,
            0,
            0,
            TangentialHistory {
                shear: DVec3::X * (cap / kt * (1.0 + 1e-6)),
            },
        );
        let slip = |b: &Body| b.v.x - b.w.y * b.radius;
        let mut prev = (0.0, slip(&sim.bodies[0]));
        let mut t_stop = f64::NAN;
        let t_end = 2.0 * t_slip + 0.01;
        let mut avg = (0.0, 0.0, 0usize);
        while sim.time < t_end {
            sim.step();
            let b = sim.bodies[0];
            let s = slip(&b);
            if t_stop.is_nan() && s <= 0.0 {
                t_stop = prev.0 + (sim.time - prev.0) * prev.1 / (prev.1 - s);
            }
            prev = (sim.time, s);
            if sim.time > 1.5 * t_slip + 0.005 {
                avg.0 += b.v.x;
                avg.1 += b.w.y;
                avg.2 += 1;
            }
        }
        let nav = avg.2.max(1) as f64;
        let case = format!("A4 slip cessation (μ = {mu}, u0 = {u0} m/s)");
        out.push(rel(
            &case,
            "final speed 5 u0 / 7 (m/s)",
            5.0 * u0 / 7.0,
            avg.0 / nav,
            0.01,
        ));
        out.push(rel(
            &case,
            "final spin 5 u0 / (7 R) (rad/s)",
            5.0 * u0 / (7.0 * ANCHOR_RADIUS),
            avg.1 / nav,
            0.01,
        ));
        out.push(rel(
            &case,
            "slip duration 2 u0 / (7 μ g) (s)",
            t_slip,
            t_stop,
            0.02,
        ));
    }
    out
}

/// Least-squares slope of `y(t)`.
fn slope(samples: &[(f64, f64)]) -> f64 {
    let n = samples.len() as f64;
    if samples.len() < 2 {
        return f64::NAN;
    }
    let (st, sy) = samples
        .iter()
        .fold((0.0, 0.0), |a, s| (a.0 + s.0, a.1 + s.1));
    let (mt, my) = (st / n, sy / n);
    let (num, den) = samples.iter().fold((0.0, 0.0), |a, s| {
        (a.0 + (s.0 - mt) * (s.1 - my), a.1 + (s.0 - mt) * (s.0 - mt))
    });
    num / den
}

/// A5: CDT rolling friction on a plane under gravity (REFERENCES §A5): a sphere rolling without
/// slip decelerates with `dω/dt = −5 μ_r g / (7 R)`; a sphere spinning in place about a
/// horizontal axis with zero sliding friction with `dω/dt = −5 μ_r g / (2 R)` (LAMMPS
/// `rolling_decay`). Slopes fitted while ω falls from 90 % to 20 % of ω0; 2 %.
pub fn a5_rolling_friction() -> Vec<Check> {
    let mut out = Vec::new();
    let mu_r = 0.1;
    let v0 = 0.1;
    let w0 = v0 / ANCHOR_RADIUS;
    for (rolling, mu) in [(true, 0.5), (false, 0.0)] {
        let mat = anchor_material(0.3, mu, mu_r);
        let coef = PairCoefficients::new(&mat, &mat);
        let mut b = resting_sphere(&coef);
        b.w = DVec3::Y * w0;
        if rolling {
            b.v = DVec3::X * v0;
        }
        let mut sim = MiniDem::new(vec![b], vec![floor()], coef, coef, DVec3::NEG_Z * G, 1e-5);
        let mut ws = Vec::new();
        let mut vs = Vec::new();
        let t_max = 2.0 * w0 / (5.0 * mu_r * G / (7.0 * ANCHOR_RADIUS));
        while sim.time < t_max {
            sim.step();
            let b = sim.bodies[0];
            if b.w.y < 0.2 * w0 {
                break;
            }
            if b.w.y < 0.9 * w0 {
                ws.push((sim.time, b.w.y));
                vs.push((sim.time, b.v.x));
            }
        }
        if rolling {
            let case =
                format!("A5 CDT rolling without slip (μ_r = {mu_r}, μ = {mu}, v0 = {v0} m/s)");
            let r = -5.0 * mu_r * G / (7.0 * ANCHOR_RADIUS);
            out.push(rel(
                &case,
                "dω/dt = −5 μ_r g / (7 R) (rad/s²)",
                r,
                slope(&ws),
                0.02,
            ));
            out.push(rel(
                &case,
                "dv/dt = −5 μ_r g / 7 (m/s²)",
                r * ANCHOR_RADIUS,
                slope(&vs),
                0.02,
            ));
        } else {
            let case =
                format!("A5 CDT spinning in place (μ_r = {mu_r}, μ = 0, ω0 = {w0:.2} rad/s)");
            let r = -5.0 * mu_r * G / (2.0 * ANCHOR_RADIUS);
            out.push(rel(
                &case,
                "dω/dt = −5 μ_r g / (2 R) (rad/s²)",
                r,
                slope(&ws),
                0.02,
            ));
        }
    }
    out
}

/// One frame of a LIGGGHTS `dump custom … id x y z vx vy vz omegax omegay omegaz`: the time
/// step and, per atom id (1-based, stored at id − 1), `[x, y, z, vx, vy, vz, ωx, ωy, ωz]`.
pub type DumpFrame = (u64, Vec<[f64; 9]>);

/// Parses a LIGGGHTS dump of the form written by the decks in `crates/validation/data/liggghts/`.
pub fn parse_liggghts_dump(text: &str) -> Vec<DumpFrame> {
    let lines: Vec<&str> = text.lines().collect();
    let mut out = Vec::new();
    let mut step = 0u64;
    let mut natoms = 0usize;
    let mut i = 0;
    while i < lines.len() {
        let l = lines[i];
        if l.starts_with("ITEM: TIMESTEP") {
            step = lines
                .get(i + 1)
                .and_then(|s| s.trim().parse().ok())
                .unwrap_or(0);
        } else if l.starts_with("ITEM: NUMBER OF ATOMS") {
            natoms = lines
                .get(i + 1)
                .and_then(|s| s.trim().parse().ok())
                .unwrap_or(0);
        } else if l.starts_with("ITEM: ATOMS") {
            let mut frame = vec![[f64::NAN; 9]; natoms];
            for a in 0..natoms {
                let vals: Vec<f64> = lines
                    .get(i + 1 + a)
                    .map(|s| {
                        s.split_whitespace()
                            .filter_map(|x| x.parse().ok())
                            .collect()
                    })
                    .unwrap_or_default();
                if vals.len() >= 10 {
                    let id = vals[0] as usize;
                    if (1..=natoms).contains(&id) {
                        frame[id - 1].copy_from_slice(&vals[1..10]);
                    }
                }
            }
            out.push((step, frame));
            i += natoms;
        }
        i += 1;
    }
    out
}

const LIGGGHTS_WALL_OBLIQUE: &str = include_str!("../data/liggghts/wall_oblique.dump");
const LIGGGHTS_PAIR_OBLIQUE: &str = include_str!("../data/liggghts/pair_oblique.dump");
const LIGGGHTS_FLOOR_ROLL: &str = include_str!("../data/liggghts/floor_roll.dump");

/// Replays a LIGGGHTS 3.8.0 reference run with [`MiniDem`] from its first frame and returns the
/// largest deviations `(|Δx| m, |Δv| m/s, |Δω| rad/s)` over all frames and atoms.
fn replay(
    frames: &[DumpFrame],
    radii: &[f64],
    walls: Vec<Shape>,
    gravity: DVec3,
    dt: f64,
) -> (f64, f64, f64) {
    let nan = (f64::NAN, f64::NAN, f64::NAN);
    let Some((step0, first)) = frames.first() else {
        return nan;
    };
    if first.len() != radii.len() {
        return nan;
    }
    let mat = anchor_material(0.3, 0.5, 0.1);
    let coef = PairCoefficients::new(&mat, &mat);
    let bodies = first
        .iter()
        .zip(radii)
        .map(|(f, &r)| {
            let mut b = Body::sphere(DVec3::new(f[0], f[1], f[2]), r, ANCHOR_DENSITY);
            b.v = DVec3::new(f[3], f[4], f[5]);
            b.w = DVec3::new(f[6], f[7], f[8]);
            b
        })
        .collect();
    let mut sim = MiniDem::new(bodies, walls, coef, coef, gravity, dt);
    let mut step = *step0;
    let mut err = (0.0f64, 0.0f64, 0.0f64);
    for (s, frame) in &frames[1..] {
        while step < *s {
            sim.step();
            step += 1;
        }
        for (b, f) in sim.bodies.iter().zip(frame) {
            err.0 = err.0.max((b.x - DVec3::new(f[0], f[1], f[2])).length());
            err.1 = err.1.max((b.v - DVec3::new(f[3], f[4], f[5])).length());
            err.2 = err.2.max((b.w - DVec3::new(f[6], f[7], f[8])).length());
        }
    }
    if frames.len() < 10 {
        return nan;
    }
    err
}

/// E1 (REFERENCES §E, LIGGGHTS anchor): trajectories of the LIGGGHTS 3.8.0 decks in
/// `crates/validation/data/liggghts/` (anchor material, e = 0.3, μ = 0.5, μ_r = 0.1; Hertz +
/// history + CDT) replayed with [`MiniDem`]: an oblique sphere–wall impact with spin (Δt =
/// 1 µs, 700 steps), an oblique collision of spheres of 1.5 and 1.0 mm with spins (Δt = 1 µs, 1500 steps), a sphere
/// rolling and slipping on a floor under gravity until CDT has slowed it (Δt = 10 µs,
/// 4000 steps). Bounds: |Δx| ≤ 1e-12 m, |Δv| ≤ 1e-10 m/s, |Δω| ≤ 1e-8 rad/s (round-off; a
/// convention change such as the CDT lever `R − δ/2` shows up as |Δω| ~ 0.5 rad/s).
pub fn e1_liggghts_trajectories() -> Vec<Check> {
    let mut out = Vec::new();
    let runs = [
        (
            "E1 LIGGGHTS 3.8.0 trajectory, oblique sphere–wall impact with spin",
            LIGGGHTS_WALL_OBLIQUE,
            vec![ANCHOR_RADIUS],
            vec![floor()],
            DVec3::ZERO,
            1e-6,
        ),
        (
            "E1 LIGGGHTS 3.8.0 trajectory, oblique sphere–sphere collision with spin",
            LIGGGHTS_PAIR_OBLIQUE,
            vec![1.5e-3, 1.0e-3],
            Vec::new(),
            DVec3::ZERO,
            1e-6,
        ),
        (
            "E1 LIGGGHTS 3.8.0 trajectory, sphere rolling on a floor under gravity (CDT)",
            LIGGGHTS_FLOOR_ROLL,
            vec![ANCHOR_RADIUS],
            vec![floor()],
            DVec3::NEG_Z * G,
            1e-5,
        ),
    ];
    for (case, text, radii, walls, g, dt) in runs {
        let frames = parse_liggghts_dump(text);
        let (ex, ev, ew) = replay(&frames, &radii, walls, g, dt);
        out.push(Check::new(
            case,
            "max |Δx| vs LIGGGHTS (m)",
            1e-12,
            ex,
            Tolerance::AtMost,
        ));
        out.push(Check::new(
            case,
            "max |Δv| vs LIGGGHTS (m/s)",
            1e-10,
            ev,
            Tolerance::AtMost,
        ));
        out.push(Check::new(
            case,
            "max |Δω| vs LIGGGHTS (rad/s)",
            1e-8,
            ew,
            Tolerance::AtMost,
        ));
    }
    out
}

/// All contact-hertz validation cases (A1–A5, and the E1 LIGGGHTS trajectory anchors).
pub fn all() -> Vec<Check> {
    let mut v = a1_hertz_impact();
    v.extend(a2_restitution());
    v.extend(a3_oblique_impact());
    v.extend(a4_slip_cessation());
    v.extend(a5_rolling_friction());
    v.extend(e1_liggghts_trajectories());
    v
}
