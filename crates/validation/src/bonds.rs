//! Validation cases B1–B6 of REFERENCES.md (bond mechanics of dem-bonds), each returning
//! [`Check`]s; `tests/bonds.rs` asserts them and `cargo xtask validate` tabulates [`all`].
//!
//! # Common set-up
//!
//! A straight rod along x of N spheres, r_p = 1 µm, E_b = 1 GPa, ν = 0.3, ρ_p = 1100 kg/m³
//! (the seed's photoresist rods at DESIGN §1's worked example), l_b = 2 r_p, sphere 0 clamped
//! (translation and rotation held) unless stated. Contacts are off (an isolated straight rod
//! cannot touch itself); the contact modulus is set to E_b/10 so that eq 11 does not limit
//! the step and the bond criteria do. Δt = 0.9 × the reported limit.
//!
//! # Static cases: dynamic relaxation
//!
//! Loads are applied as external loads and the rod relaxes under bond damping (β = 0.3) plus a
//! mass-proportional viscous drag `−c m v`, `−c I ω` (passed through `set_external_loads`,
//! like a fluid), with `c = 2 ω₁` (critical for the slowest mode of the case). Bond damping
//! alone is stiffness-proportional: the cantilever's first mode gets a damping ratio of only
//! ≈ 0.01 β, so it would ring for 10⁵–10⁶ steps; the drag decays every mode at rate ω₁ and
//! vanishes at equilibrium, so it does not change the answer. The relaxation runs in chunks
//! of 500 steps until the residual `max_k |F_k − F_drag,k| / F_ref` (the out-of-balance force
//! of the free spheres, torques as |M|/r_p) is below 1e-7 and the measured quantity changed by
//! less than 1e-9 relative over the last chunk; the residual is reported as a check.
//!
//! # The lumped chain versus the continuum beam
//!
//! The chain is a lumped model: rigid spheres joined at each bond's contact point (the
//! midpoint) by a shear spring K_t and a bending spring K_bend = E_b I/l_b. For transverse
//! point loads P_j on spheres j = 1…n (n = N − 1), small deflections, the exact discrete
//! answer is ([`discrete_cantilever`]): bond k carries shear `V_k = Σ_{j>k} P_j` and moment
//! `M_k = Σ_{j>k} P_j (x_j − x_{k+½})`, so `θ_{k+1} = θ_k + M_k/K_bend`,
//! `y_{k+1} = y_k + (l_b/2)(θ_k + θ_{k+1}) + V_k/K_t`, `y_0 = θ_0 = 0`.
//!
//! * Tip load F at sphere n, span L = n l_b (clamped centre to loaded centre): the midpoint
//!   rule is exact for the linear moment, so `θ_n = F L²/(2 E_b I)` exactly; the trapezoid
//!   rule on the quadratic slope gives `y_n = F L³/(3 E_b I) − F L l_b²/(12 E_b I) + F L/(G_b A)`:
//!   relative to Euler–Bernoulli `1 − l_b²/(4L²) + 3 E_b I/(G_b A L²)` = 1.0029 at N = 10
//!   (a Timoshenko shear term with κ = 1 and a trapezoid correction).
//! * Self weight: the N − 1 free spheres carry the mass of the rod beyond the clamp; each
//!   sphere represents the length l_b around its centre, so the equivalent beam runs from the
//!   clamp (sphere 0's centre) to the outer pole of the last sphere, `L = (N − ½) l_b`, with
//!   `q = m_p g / l_b`; the deflection is measured at that pole (a material point of the last,
//!   rigid sphere). The lumped loads are the midpoint rule of q on that beam (+0.5 % with the
//!   shear term at N = 10).
//! * Frequency: the same equivalent length L = (N − ½) l_b and λ = m_p/l_b; the lumped-mass
//!   error shrinks with N (rows N = 10, 20, 40).
//! * Axial and torsion: every bond carries the same load, so the chain is exact:
//!   `(N−1) F/K_n` and `(N−1) T/K_tor`, L = (N − 1) l_b.

use std::f64::consts::PI;

use dem_bonds::error::DemError;
use dem_bonds::material::RodMaterial;
use dem_bonds::rod::{Centreline, RodSpec};
use dem_bonds::system::{DemConfig, DemSystem, estimate_time_step};
use dem_bonds::timestep::Criterion;
use glam::{DQuat, DVec3};

use crate::{Check, Tolerance};

/// Sphere radius of the validation rods (m).
pub const RADIUS: f64 = 1e-6;
/// Bond Young's modulus (Pa).
pub const E_BOND: f64 = 1e9;
/// Bond Poisson ratio.
pub const NU: f64 = 0.3;
/// Sphere density (kg/m³).
pub const DENSITY: f64 = 1100.0;

/// The validation material with bond damping `beta`.
pub fn material(beta: f64) -> RodMaterial {
    RodMaterial {
        bond_youngs_modulus: E_BOND,
        poisson_ratio: NU,
        density: DENSITY,
        bond_damping: beta,
        contact: contact_hertz::Material {
            youngs_modulus: E_BOND / 10.0,
            poisson_ratio: NU,
            restitution: 0.5,
            friction: 0.3,
            rolling_friction: 0.0,
        },
        breakage: None,
    }
}

/// A straight rod of `n` spheres along +x from the origin, sphere 0 clamped if `clamp`.
pub fn straight_rod(n: usize, clamp: bool) -> RodSpec {
    let clamped = if clamp { vec![0] } else { vec![] };
    rod_spec(RADIUS, DVec3::ZERO, DVec3::X, n, DVec3::ZERO, clamped)
}

/// A straight rod of material 0: `spheres` spheres of `radius` from `start` along `direction`,
/// all moving at `velocity` without spin, the spheres `clamped` held (the rods of the B and X
/// cases).
pub fn rod_spec(
    radius: f64,
    start: DVec3,
    direction: DVec3,
    spheres: usize,
    velocity: DVec3,
    clamped: Vec<usize>,
) -> RodSpec {
    RodSpec {
        material: 0,
        radius,
        centreline: Centreline::Straight {
            start,
            direction,
            spheres,
        },
        velocity,
        angular_velocity: DVec3::ZERO,
        clamped,
    }
}

/// A bond-only config (contacts off) with the given step and gravity.
pub fn config(dt: f64, gravity: DVec3, allow_unstable_dt: bool) -> DemConfig {
    DemConfig {
        domain_min: DVec3::splat(-1e-3),
        domain_max: DVec3::splat(1e-3),
        gravity,
        dt,
        allow_unstable_dt,
        skin: 0.2 * RADIUS,
        walls: geometry::Geometry::default(),
        wall_material: material(0.0).contact,
        contacts: false,
        max_speed: None,
        pair_history: Default::default(),
    }
}

/// Sphere mass m_p (kg).
pub fn sphere_mass() -> f64 {
    4.0 / 3.0 * PI * RADIUS.powi(3) * DENSITY
}

/// Bond section second moment I = π r⁴/4 (m⁴).
pub fn area_moment() -> f64 {
    PI * RADIUS.powi(4) / 4.0
}

/// Builds the rod of `n` spheres with bond damping `beta` at `fraction` × the reported limit.
fn build_rod(
    n: usize,
    clamp: bool,
    beta: f64,
    fraction: f64,
    gravity: DVec3,
) -> Result<DemSystem, DemError> {
    let rods = [straight_rod(n, clamp)];
    let report = estimate_time_step(&[material(beta)], &rods, &[])?;
    DemSystem::new(
        config(fraction * report.limit, gravity, fraction > 1.0),
        vec![material(beta)],
        &rods,
        &[],
    )
}

/// Exact small-deflection answer of the lumped chain (module docs): sphere k at `x_k = k l`,
/// sphere 0 clamped, transverse loads `loads[j]` on sphere j (`loads[0]` is ignored).
/// Returns `(y_k, θ_k, M_k)`: deflections and rotations of the N spheres and the bending
/// moments of the N − 1 bonds.
pub fn discrete_cantilever(
    l: f64,
    k_bending: f64,
    k_shear: f64,
    loads: &[f64],
) -> (Vec<f64>, Vec<f64>, Vec<f64>) {
    let n = loads.len();
    let mut y = vec![0.0; n];
    let mut th = vec![0.0; n];
    let mut m = vec![0.0; n.saturating_sub(1)];
    for k in 0..n.saturating_sub(1) {
        let x_mid = (k as f64 + 0.5) * l;
        let shear: f64 = loads[k + 1..].iter().sum();
        let moment: f64 = (k + 1..n).map(|j| loads[j] * (j as f64 * l - x_mid)).sum();
        m[k] = moment;
        th[k + 1] = th[k] + moment / k_bending;
        y[k + 1] = y[k] + 0.5 * l * (th[k] + th[k + 1]) + shear / k_shear;
    }
    (y, th, m)
}

/// Outcome of a dynamic relaxation.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Relaxation {
    /// Steps taken.
    pub steps: u64,
    /// Final residual (out-of-balance force / reference force).
    pub residual: f64,
    /// The measured quantity at the end.
    pub value: f64,
    /// True when both convergence criteria were met.
    pub converged: bool,
}

/// Dynamic relaxation of `sys` under the applied loads (module docs): drag rate `rate`
/// (1/s), residual normalised by `f_ref` (N), `measure` the reported quantity.
pub fn relax(
    sys: &mut DemSystem,
    applied_force: &[DVec3],
    applied_torque: &[DVec3],
    rate: f64,
    f_ref: f64,
    measure: impl Fn(&DemSystem) -> f64,
    max_steps: u64,
) -> Result<Relaxation, DemError> {
    const CHUNK: u64 = 500;
    let n = sys.spheres().len();
    let mut drag_f = vec![DVec3::ZERO; n];
    let mut drag_t = vec![DVec3::ZERO; n];
    let mut total_f = vec![DVec3::ZERO; n];
    let mut total_t = vec![DVec3::ZERO; n];
    let mut previous = measure(sys);
    let mut steps = 0;
    loop {
        for _ in 0..CHUNK {
            let s = sys.spheres();
            for k in 0..n {
                drag_f[k] = -rate * s.mass[k] * s.velocity[k];
                drag_t[k] = -rate * s.inertia[k] * s.omega[k];
                total_f[k] = applied_force[k] + drag_f[k];
                total_t[k] = applied_torque[k] + drag_t[k];
            }
            sys.set_external_loads(&total_f, &total_t)?;
            sys.step()?;
        }
        steps += CHUNK;
        let s = sys.spheres();
        let residual = (0..n)
            .filter(|&k| !s.fixity[k].translation)
            .map(|k| {
                let f = (s.force[k] - drag_f[k]).length();
                let t = (s.torque[k] - drag_t[k]).length() / s.radius[k];
                f.max(t) / f_ref
            })
            .fold(0.0, f64::max);
        let value = measure(sys);
        let change = (value - previous).abs() / value.abs().max(f64::MIN_POSITIVE);
        previous = value;
        let converged = residual < 1e-7 && change < 1e-9;
        if converged || steps >= max_steps {
            return Ok(Relaxation {
                steps,
                residual,
                value,
                converged,
            });
        }
    }
}

/// The single row reported when a case's run stops with an error: measured NaN, so it fails
/// and the message carries the error.
pub fn failed(case: &str, quantity: &str, reference: f64, e: &DemError) -> Vec<Check> {
    vec![Check::new(
        case,
        format!("{quantity} — run failed: {e}"),
        reference,
        f64::NAN,
        Tolerance::Relative(0.0),
    )]
}

fn residual_check(case: &str, r: &Relaxation) -> Check {
    residual_row(case, r, "F_ref")
}

/// The relaxation-residual row of a case: `max|F_net|/<scale>` at most 1e-7, infinite when the
/// relaxation did not converge.
pub fn residual_row(case: &str, r: &Relaxation, scale: &str) -> Check {
    Check::new(
        case,
        format!(
            "relaxation residual max|F_net|/{scale} after {} steps ({})",
            r.steps,
            if r.converged {
                "converged"
            } else {
                "NOT converged"
            }
        ),
        1e-7,
        if r.converged {
            r.residual
        } else {
            f64::INFINITY
        },
        Tolerance::AtMost,
    )
}

/// Rotation angle of `q` about the unit axis `axis` (twist/bending angle of a sphere).
fn angle_about(q: DQuat, axis: DVec3) -> f64 {
    let v = DVec3::new(q.x, q.y, q.z).dot(axis);
    2.0 * v.atan2(q.w)
}

/// B1: axial tension F on the last sphere of a rod of N = 10 spheres clamped at sphere 0;
/// stretch `F (N−1) l_b / (E_b A)` (span L = (N−1) l_b, clamp centre to loaded centre);
/// 0.5 %.
pub fn b1_axial() -> Vec<Check> {
    const CASE: &str = "B1 axial";
    let n = 10;
    let l = 2.0 * RADIUS;
    let area = PI * RADIUS * RADIUS;
    let f = 1e-4 * E_BOND * area; // strain 1e-4
    let reference = f * (n - 1) as f64 * l / (E_BOND * area);
    let run = || -> Result<Relaxation, DemError> {
        let mut sys = build_rod(n, true, 0.3, 0.9, DVec3::ZERO)?;
        let mut load = vec![DVec3::ZERO; n];
        load[n - 1] = DVec3::new(f, 0.0, 0.0);
        let x0 = sys.spheres().position[n - 1].x;
        let lambda = sphere_mass() / l;
        let big_l = (n - 1) as f64 * l;
        let omega1 = PI / (2.0 * big_l) * (E_BOND * area / lambda).sqrt();
        relax(
            &mut sys,
            &load,
            &vec![DVec3::ZERO; n],
            2.0 * omega1,
            f,
            |s| s.spheres().position[n - 1].x - x0,
            200_000,
        )
    };
    match run() {
        Ok(r) => vec![
            Check::new(
                CASE,
                "end stretch (m), N = 10",
                reference,
                r.value,
                Tolerance::Relative(0.005),
            ),
            residual_check(CASE, &r),
        ],
        Err(e) => failed(CASE, "end stretch (m)", reference, &e),
    }
}

/// B2: cantilever, N = 10 spheres (Guo 2013), sphere 0 clamped, tip load F ⊥ rod on sphere 9;
/// span L = 9 l_b from the clamped sphere's centre to the loaded sphere's centre; load
/// `F L²/(E_b I) = 0.02` (δ/L ≈ 0.007, small deflection). Checks: tip deflection
/// `F L³/(3 E_b I)` and rotation `F L²/(2 E_b I)` (3 %), the tip deflection against the exact
/// discrete chain (0.3 %), the deflection profile `y/y_max = ξ²(3−ξ)/2` at the sphere centres
/// (max abs error ≤ 3e-3; the exact discrete chain itself differs from it by 5.6e-4) and
/// against the exact discrete profile (≤ 1e-4), and the
/// moment profile `M/M_max = 1 − ξ` at the bond midpoints (M_max = F L; max abs error ≤ 1e-3).
pub fn b2_cantilever_tip_load() -> Vec<Check> {
    const CASE: &str = "B2 cantilever tip load";
    let n = 10;
    let l = 2.0 * RADIUS;
    let big_l = (n - 1) as f64 * l;
    let ei = E_BOND * area_moment();
    let f = 0.02 * ei / (big_l * big_l);
    let delta = f * big_l.powi(3) / (3.0 * ei);
    let theta = f * big_l * big_l / (2.0 * ei);
    let run = || -> Result<(Relaxation, DemSystem), DemError> {
        let mut sys = build_rod(n, true, 0.3, 0.9, DVec3::ZERO)?;
        let mut load = vec![DVec3::ZERO; n];
        load[n - 1] = DVec3::new(0.0, f, 0.0);
        let lambda = sphere_mass() / l;
        let lb = (n as f64 - 0.5) * l;
        let omega1 = 1.8751_f64.powi(2) * (ei / (lambda * lb.powi(4))).sqrt();
        let r = relax(
            &mut sys,
            &load,
            &vec![DVec3::ZERO; n],
            2.0 * omega1,
            f,
            |s| s.spheres().position[n - 1].y,
            400_000,
        )?;
        Ok((r, sys))
    };
    let (r, sys) = match run() {
        Ok(x) => x,
        Err(e) => return failed(CASE, "tip deflection (m)", delta, &e),
    };
    let s = sys.spheres();
    let p = &sys.bonds()[0].params;
    let mut loads = vec![0.0; n];
    loads[n - 1] = f;
    let (yd, _, _) = discrete_cantilever(l, p.k_bending, p.k_shear, &loads);
    let tip_rot = angle_about(s.orientation[n - 1], DVec3::Z);
    let y_tip = s.position[n - 1].y;
    let mut prof_err: f64 = 0.0;
    let mut prof_err_discrete: f64 = 0.0;
    for k in 0..n {
        let xi = k as f64 / (n - 1) as f64;
        let shape = xi * xi * (3.0 - xi) / 2.0;
        prof_err = prof_err.max((s.position[k].y / y_tip - shape).abs());
        prof_err_discrete =
            prof_err_discrete.max((s.position[k].y / y_tip - yd[k] / yd[n - 1]).abs());
    }
    let mut moment_err: f64 = 0.0;
    for (k, b) in sys.bonds().iter().enumerate() {
        let xi = (k as f64 + 0.5) / (n - 1) as f64;
        moment_err =
            moment_err.max((b.state.bending_moment.length() / (f * big_l) - (1.0 - xi)).abs());
    }
    vec![
        Check::new(
            CASE,
            "tip deflection (m) vs F L^3/(3 E I)",
            delta,
            y_tip,
            Tolerance::Relative(0.03),
        ),
        Check::new(
            CASE,
            "tip deflection (m) vs exact lumped chain",
            yd[n - 1],
            y_tip,
            Tolerance::Relative(0.003),
        ),
        Check::new(
            CASE,
            "tip rotation (rad) vs F L^2/(2 E I)",
            theta,
            tip_rot,
            Tolerance::Relative(0.03),
        ),
        Check::new(
            CASE,
            "deflection profile max |y/y_max - xi^2(3-xi)/2|",
            0.0,
            prof_err,
            Tolerance::Absolute(3e-3),
        ),
        Check::new(
            CASE,
            "deflection profile max |y/y_max - y_d/y_d,max| vs exact lumped chain",
            0.0,
            prof_err_discrete,
            Tolerance::Absolute(1e-4),
        ),
        Check::new(
            CASE,
            "moment profile max |M/M_max - (1-xi)|",
            0.0,
            moment_err,
            Tolerance::Absolute(1e-3),
        ),
        residual_check(CASE, &r),
    ]
}

/// B3: cantilever under self weight, N = 10, sphere 0 clamped, gravity −y; equivalent beam
/// length L = (N − ½) l_b from the clamped sphere's centre to the outer pole of the last
/// sphere, q = m_p g/l_b, `δ = q L⁴/(8 E_b I)` at that pole (3 %), and against the exact
/// lumped chain (0.3 %). g is chosen for δ/L ≈ 0.01.
pub fn b3_self_weight() -> Vec<Check> {
    const CASE: &str = "B3 self-weight";
    let n = 10;
    let l = 2.0 * RADIUS;
    let lb = (n as f64 - 0.5) * l;
    let ei = E_BOND * area_moment();
    let m = sphere_mass();
    let q = 0.08 * ei / lb.powi(3);
    let g = q * l / m;
    let delta = q * lb.powi(4) / (8.0 * ei);
    let pole = |s: &DemSystem| {
        let sp = s.spheres();
        -(sp.position[n - 1] + sp.orientation[n - 1] * DVec3::new(RADIUS, 0.0, 0.0)).y
    };
    let run = || -> Result<(Relaxation, DemSystem), DemError> {
        let mut sys = build_rod(n, true, 0.3, 0.9, DVec3::new(0.0, -g, 0.0))?;
        let omega1 = 1.8751_f64.powi(2) * (ei / ((m / l) * lb.powi(4))).sqrt();
        let zero = vec![DVec3::ZERO; n];
        let r = relax(&mut sys, &zero, &zero, 2.0 * omega1, m * g, pole, 400_000)?;
        Ok((r, sys))
    };
    let (r, sys) = match run() {
        Ok(x) => x,
        Err(e) => return failed(CASE, "free-end deflection (m)", delta, &e),
    };
    let p = &sys.bonds()[0].params;
    let mut loads = vec![m * g; n];
    loads[0] = 0.0;
    let (yd, thd, _) = discrete_cantilever(l, p.k_bending, p.k_shear, &loads);
    let discrete = yd[n - 1] + thd[n - 1] * RADIUS;
    vec![
        Check::new(
            CASE,
            "free-end deflection (m) vs q L^4/(8 E I)",
            delta,
            r.value,
            Tolerance::Relative(0.03),
        ),
        Check::new(
            CASE,
            "free-end deflection (m) vs exact lumped chain",
            discrete,
            r.value,
            Tolerance::Relative(0.003),
        ),
        residual_check(CASE, &r),
    ]
}

/// Measured first natural frequency (Hz) of a clamped rod of `n` spheres (β = 0), started
/// straight with the velocity field of the continuum first mode; period from the zero
/// crossings of the tip deflection over ≈ 8 periods.
pub fn measured_first_frequency(n: usize) -> Result<f64, DemError> {
    let l = 2.0 * RADIUS;
    let lb = (n as f64 - 0.5) * l;
    let ei = E_BOND * area_moment();
    let lambda = sphere_mass() / l;
    let beta_l: f64 = 1.8751;
    let omega = beta_l * beta_l * (ei / (lambda * lb.powi(4))).sqrt();
    let mut sys = build_rod(n, true, 0.0, 0.9, DVec3::ZERO)?;
    // Continuum mode shape φ(x) and slope φ'(x), β L = 1.8751, σ = (cosh βL + cos βL)/(sinh βL + sin βL).
    let b = beta_l / lb;
    let sigma = (beta_l.cosh() + beta_l.cos()) / (beta_l.sinh() + beta_l.sin());
    let phi = |x: f64| (b * x).cosh() - (b * x).cos() - sigma * ((b * x).sinh() - (b * x).sin());
    let dphi =
        |x: f64| b * ((b * x).sinh() + (b * x).sin() - sigma * ((b * x).cosh() - (b * x).cos()));
    let amp = 0.005 * lb * omega / phi(lb); // peak tip deflection ≈ 0.5 % of L
    for k in 1..n {
        let x = k as f64 * l;
        sys.set_velocity(
            k as u64,
            DVec3::new(0.0, amp * phi(x), 0.0),
            DVec3::new(0.0, 0.0, amp * dphi(x)),
        )?;
    }
    let period = 2.0 * PI / omega;
    let steps = (8.5 * period / sys.dt()) as u64;
    let mut crossings = Vec::new();
    let mut prev = (0.0, sys.spheres().position[n - 1].y);
    for _ in 0..steps {
        sys.step()?;
        let now = (sys.time(), sys.spheres().position[n - 1].y);
        if prev.1 != 0.0 && (prev.1 > 0.0) != (now.1 > 0.0) {
            crossings.push(prev.0 + (now.0 - prev.0) * prev.1 / (prev.1 - now.1));
        }
        prev = now;
    }
    if crossings.len() < 3 {
        return Ok(f64::NAN);
    }
    let half_periods = (crossings.len() - 1) as f64;
    Ok(half_periods / (2.0 * (crossings[crossings.len() - 1] - crossings[0])))
}

/// B4: first natural frequency of the clamped rod, `f₁ = (1.8751²/2π) √(E_b I/(λ L⁴))`,
/// λ = m_p/l_b, L = (N − ½) l_b (module docs), rows N = 10, 20, 40. Tolerance 5 % (REFERENCES
/// B4 asks it for N ≥ 20; it holds at N = 10 too); the error must shrink from 10 to 20 to 40.
pub fn b4_natural_frequency() -> Vec<Check> {
    const CASE: &str = "B4 first natural frequency";
    let mut out = Vec::new();
    let mut errors = Vec::new();
    for n in [10usize, 20, 40] {
        let l = 2.0 * RADIUS;
        let lb = (n as f64 - 0.5) * l;
        let f1 = 1.8751_f64.powi(2) / (2.0 * PI)
            * (E_BOND * area_moment() / (sphere_mass() / l * lb.powi(4))).sqrt();
        let tol = 0.05;
        match measured_first_frequency(n) {
            Ok(f) => {
                errors.push((n, (f - f1).abs() / f1));
                out.push(Check::new(
                    CASE,
                    format!("f1 (Hz), N = {n}"),
                    f1,
                    f,
                    Tolerance::Relative(tol),
                ));
            }
            Err(e) => out.extend(failed(CASE, &format!("f1 (Hz), N = {n}"), f1, &e)),
        }
    }
    for w in errors.windows(2) {
        out.push(Check::new(
            CASE,
            format!("relative error at N = {} ≤ error at N = {}", w[1].0, w[0].0),
            w[0].1,
            w[1].1,
            Tolerance::AtMost,
        ));
    }
    out
}

/// B5: torsion, N = 10, sphere 0 clamped, end moment T about the axis on sphere 9; twist of
/// the last sphere `T L/(G_b J)`, L = (N − 1) l_b (clamp centre to loaded centre), 1 %; and
/// the twist profile φ_k/φ_max = ξ_k (max abs error ≤ 1e-3).
pub fn b5_torsion() -> Vec<Check> {
    const CASE: &str = "B5 torsion";
    let n = 10;
    let l = 2.0 * RADIUS;
    let big_l = (n - 1) as f64 * l;
    let g = E_BOND / (2.0 * (1.0 + NU));
    let j = PI * RADIUS.powi(4) / 2.0;
    let t = 0.01 * g * j / big_l; // twist 0.01 rad
    let reference = t * big_l / (g * j);
    let run = || -> Result<(Relaxation, DemSystem), DemError> {
        let mut sys = build_rod(n, true, 0.3, 0.9, DVec3::ZERO)?;
        let mut torque = vec![DVec3::ZERO; n];
        torque[n - 1] = DVec3::new(t, 0.0, 0.0);
        let inertia = sys.spheres().inertia[1];
        let omega1 = PI / (2.0 * big_l) * (g * j / (inertia / l)).sqrt();
        let r = relax(
            &mut sys,
            &vec![DVec3::ZERO; n],
            &torque,
            2.0 * omega1,
            t / RADIUS,
            |s| angle_about(s.spheres().orientation[n - 1], DVec3::X),
            200_000,
        )?;
        Ok((r, sys))
    };
    let (r, sys) = match run() {
        Ok(x) => x,
        Err(e) => return failed(CASE, "end twist (rad)", reference, &e),
    };
    let s = sys.spheres();
    let mut prof: f64 = 0.0;
    for k in 0..n {
        let xi = k as f64 / (n - 1) as f64;
        prof = prof.max((angle_about(s.orientation[k], DVec3::X) / r.value - xi).abs());
    }
    vec![
        Check::new(
            CASE,
            "end twist (rad) vs T L/(G J)",
            reference,
            r.value,
            Tolerance::Relative(0.01),
        ),
        Check::new(
            CASE,
            "twist profile max |phi/phi_max - xi|",
            0.0,
            prof,
            Tolerance::Absolute(1e-3),
        ),
        residual_check(CASE, &r),
    ]
}

/// Which motion a B6 run excites.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Excite {
    /// Random axial velocities only (the rod stays on its axis exactly).
    Axial,
    /// Random transverse (y) velocities and z spins only.
    Transverse,
}

/// Runs a free rod of 20 spheres, bond damping `beta`, at `fraction` × the limit of
/// `criterion`, from random velocities; returns `E_max/E_0` over 20 000 steps (∞-like growth
/// is reported as the energy ratio when the stability check stopped the run).
fn b6_run(
    beta: f64,
    criterion: Criterion,
    fraction: f64,
    excite: Excite,
) -> Result<(f64, Option<String>), DemError> {
    let n = 20;
    let rods = [straight_rod(n, false)];
    let report = estimate_time_step(&[material(beta)], &rods, &[])?;
    let dt = fraction * report.limit_of(criterion);
    let mut sys = DemSystem::new(
        config(dt, DVec3::ZERO, true),
        vec![material(beta)],
        &rods,
        &[],
    )?;
    let mut seed = 0x9e37_79b9_7f4a_7c15_u64;
    let mut rnd = || {
        seed = seed
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        (seed >> 11) as f64 / (1u64 << 53) as f64 - 0.5
    };
    for id in 0..n as u64 {
        let (v, w) = match excite {
            Excite::Axial => (DVec3::new(1e-3 * rnd(), 0.0, 0.0), DVec3::ZERO),
            Excite::Transverse => (
                DVec3::new(0.0, 1e-3 * rnd(), 0.0),
                DVec3::new(0.0, 0.0, 1e3 * rnd()),
            ),
        };
        sys.set_velocity(id, v, w)?;
    }
    let e0 = sys.energy().total();
    let mut emax = e0;
    for _ in 0..20_000 {
        let res = sys.step();
        let e = sys.energy().total();
        if e.is_finite() {
            emax = emax.max(e);
        }
        if let Err(err) = res {
            let msg = match &err {
                DemError::Unstable { step, channel, .. } => {
                    format!("unstable at step {step}, dominant {channel}")
                }
                other => other.to_string(),
            };
            return Ok((emax / e0, Some(msg)));
        }
    }
    Ok((emax / e0, None))
}

/// B6: stable step of a damped bond, `Δt ≤ √(m*/K_n)/(1 + 2.93 β)` (Guo 2013, REFERENCES
/// B6), on a free rod of 20 spheres from random velocities, 2·10⁴ steps:
///
/// * axial motion, β = 0: at 0.9× the limit the energy stays bounded (max E/E₀ ≤ 2: velocity
///   Verlet's energy error at ω Δt ≈ 1.3 is bounded, not growing); at 1.5× it grows (the
///   chain's true limit is √2 × the criterion: E/E₀ ≥ 10⁶, the run stops as unstable);
/// * axial, β = 0.5: at 0.9× the damped limit the energy decays (max E/E₀ ≤ 1); at
///   0.9× the *undamped* limit (2.2× the damped one) it grows — the damping factor matters;
/// * transverse (shear–rotation–bending) motion, β = 0, against the shear–bending analogue
///   ([`dem_bonds::timestep`]): bounded at 0.9×, growing at 2×. (For a long chain the transverse
///   limit is 2√(7/10) = 1.67× this per-bond criterion; the per-bond bound is what guarantees
///   the √2 margin for any bonded topology.)
pub fn b6_stable_step() -> Vec<Check> {
    const CASE: &str = "B6 stable step";
    let cases: [(&str, f64, Criterion, f64, Excite, bool); 6] = [
        (
            "axial, beta = 0, 0.9 x sqrt(m*/K_n): max E/E0",
            0.0,
            Criterion::BondAxial,
            0.9,
            Excite::Axial,
            true,
        ),
        (
            "axial, beta = 0, 1.5 x sqrt(m*/K_n): max E/E0",
            0.0,
            Criterion::BondAxial,
            1.5,
            Excite::Axial,
            false,
        ),
        (
            "axial, beta = 0.5, 0.9 x damped limit: max E/E0",
            0.5,
            Criterion::BondAxial,
            0.9,
            Excite::Axial,
            true,
        ),
        (
            "axial, beta = 0.5, 0.9 x undamped limit (2.2 x damped): max E/E0",
            0.5,
            Criterion::BondAxial,
            0.9 * (1.0 + 2.93 * 0.5),
            Excite::Axial,
            false,
        ),
        (
            "transverse, beta = 0, 0.9 x shear-bending limit: max E/E0",
            0.0,
            Criterion::BondShearBending,
            0.9,
            Excite::Transverse,
            true,
        ),
        (
            "transverse, beta = 0, 2.0 x shear-bending limit: max E/E0",
            0.0,
            Criterion::BondShearBending,
            2.0,
            Excite::Transverse,
            false,
        ),
    ];
    let mut out = Vec::new();
    for (quantity, beta, criterion, fraction, excite, stable) in cases {
        let bound = if stable {
            if beta > 0.0 { 1.0 } else { 2.0 }
        } else {
            1e6
        };
        let tol = if stable {
            Tolerance::AtMost
        } else {
            Tolerance::AtLeast
        };
        match b6_run(beta, criterion, fraction, excite) {
            Ok((ratio, stop)) => {
                let q = match stop {
                    Some(msg) if !stable => format!("{quantity} (stopped: {msg})"),
                    Some(msg) => format!("{quantity} (UNEXPECTED STOP: {msg})"),
                    None => quantity.to_string(),
                };
                let measured = if stable && q.contains("UNEXPECTED") {
                    f64::INFINITY
                } else {
                    ratio
                };
                out.push(Check::new(CASE, q, bound, measured, tol));
            }
            Err(e) => out.extend(failed(CASE, quantity, bound, &e)),
        }
    }
    out
}

/// Every B case.
pub fn all() -> Vec<Check> {
    let mut v = b1_axial();
    v.extend(b2_cantilever_tip_load());
    v.extend(b3_self_weight());
    v.extend(b4_natural_frequency());
    v.extend(b5_torsion());
    v.extend(b6_stable_step());
    v
}
