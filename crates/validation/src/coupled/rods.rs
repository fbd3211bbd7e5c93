//! Bonded rods in plane Couette shear (REFERENCES.md D3, D4): a chain of N spheres in the
//! flow–gradient plane of `u = γ̇ (y − H/2) x̂`, the fluid in its Stokes limit (no advection:
//! the rod Reynolds number `γ̇ L²/ν` is stated with each case), coupled by the large-interval
//! scheme, each interval limited by the spheres' motion (at most `cfl` cells per interval).
//!
//! * D3 — a stiff rod (4, 6, 8 spheres) turns in a Jeffery orbit: its orientation angle φ(t)
//!   (from the gradient axis toward the flow) fits Jeffery's (1922) solution
//!   `tan φ = r_e tan(γ̇ t r_e / (r_e² + 1))` with one effective aspect ratio r_e, and r_e
//!   changes by at most 3 % between two grids.
//! * D4 — a flexible rod turning through the compressional quadrant: its smallest end-to-end
//!   distance over the flip follows the bond stiffness over three decades of E_b (stiffer →
//!   straighter), with the straight → bent transition inside the sweep.

use coupling_scheduler::adapters::{DemSide, FluidIbSide};
use coupling_scheduler::setup::COUPLED_OUTER;
use coupling_scheduler::{Coupler, CouplerConfig, FluidStep, ResistanceModel, Scheme};
use dem_bonds::{Centreline, DemConfig, DemSystem, RodMaterial, RodSpec};
use fluid_ib::{FluidProperties, FluidSolver, Grid, Numerics};
use glam::DVec3;
use std::f64::consts::PI;

use super::{A, MU, RHO_F, soft_contact};
use crate::{Check, Tolerance};

/// One rod-in-shear case.
#[derive(Debug, Clone, Copy)]
pub struct RodShear {
    /// Spheres in the rod N.
    pub spheres: usize,
    /// Sphere diameter in grid cells d/h.
    pub d_h: f64,
    /// Box length (periodic x) and height (walls at y = 0 and y = H) over the rod length
    /// `L = 2 N a` (tip to tip).
    pub box_over_length: f64,
    /// Box depth (periodic z) in sphere radii.
    pub depth_a: f64,
    /// Shear rate γ̇ (1/s).
    pub shear_rate: f64,
    /// Bond Young's modulus E_b (Pa).
    pub bond_modulus: f64,
    /// Rod density over the fluid's ρ_p/ρ_f.
    pub density_ratio: f64,
    /// Initial orientation φ₀ (rad, from the gradient axis y toward the flow x).
    pub phi0: f64,
    /// The rod's turn to simulate, φ − φ₀ (rad).
    pub turn: f64,
    /// Largest sphere displacement per coupling interval, in cells.
    pub cfl: f64,
    /// The fluid's outer iterations per step.
    pub outer: fluid_ib::OuterCorrectors,
    /// Initial bow: the rod's midpoint displaced by this fraction of L across its axis in the
    /// shear plane (its printed, stress-free shape; the seed from which a soft rod buckles).
    pub bow: f64,
    /// `Some(k)`: the seed's strict scheme at the fixed interval `k τ_p` instead of the
    /// large-interval scheme at the motion limit.
    pub strict: Option<f64>,
}

impl RodShear {
    /// A rod of `spheres` spheres (a = 1 µm, ρ_p/ρ_f = `density_ratio`) on a grid of `d_h`
    /// cells per diameter, in a box of 2L × 2L × 8a, the shear rate set by the rod Reynolds
    /// number `γ̇ L²/ν = reynolds` and the bond modulus by the bending number
    /// `μ γ̇ (L/a)⁴ / E_b = bending`; interval limit 0.5 cells of sphere motion.
    pub fn new(spheres: usize, d_h: f64, reynolds: f64, bending: f64, density_ratio: f64) -> Self {
        let mut c = Self {
            spheres,
            d_h,
            box_over_length: 2.0,
            depth_a: 8.0,
            shear_rate: 0.0,
            bond_modulus: 0.0,
            density_ratio,
            phi0: 0.0,
            turn: PI,
            cfl: 0.5,
            outer: COUPLED_OUTER,
            strict: None,
            bow: 0.0,
        };
        c.shear_rate = reynolds * MU / (RHO_F * c.length().powi(2));
        c.bond_modulus = MU * c.shear_rate * (c.length() / A).powi(4) / bending;
        c
    }

    /// The D3 case: a stiff rod (bending number 0.02) at Re_L = 0.02, ρ_p/ρ_f = 10 (Stokes
    /// number ≤ 7e-4: inertia negligible, the DEM step √10 longer than neutrally buoyant),
    /// started on the compressional axis (φ₀ = −π/4) and turned by π (one period of its
    /// orientation).
    pub fn d3(spheres: usize, d_h: f64) -> Self {
        Self {
            phi0: -0.25 * PI,
            turn: PI,
            ..Self::new(spheres, d_h, 0.02, 0.02, 10.0)
        }
    }

    /// The D4 case: a rod of `spheres` spheres at bending number `bending`, started 20° before
    /// the compressional axis (φ₀ = 3π/4 − 0.35) and turned through it and the gradient axis
    /// to the extensional axis (φ = 5π/4), where a bent rod straightens again.
    pub fn d4(spheres: usize, d_h: f64, reynolds: f64, bending: f64) -> Self {
        let phi0 = 0.75 * PI - 0.35;
        Self {
            phi0,
            turn: 1.25 * PI - phi0,
            bow: 0.005,
            ..Self::new(spheres, d_h, reynolds, bending, 10.0)
        }
    }

    /// Rod length tip to tip `L = 2 N a` (m).
    pub fn length(&self) -> f64 {
        2.0 * self.spheres as f64 * A
    }

    /// Rod Reynolds number `γ̇ L² / ν` (the fluid is solved in its Stokes limit).
    pub fn reynolds(&self) -> f64 {
        self.shear_rate * self.length().powi(2) * RHO_F / MU
    }

    /// Particle relaxation time `τ_p = ρ_p d² / 18μ` (s).
    pub fn tau_p(&self) -> f64 {
        self.density_ratio * RHO_F * 4.0 * A * A / (18.0 * MU)
    }

    /// Stokes number `γ̇ τ_p` of one sphere, `τ_p = ρ_p d² / 18μ`.
    pub fn stokes_number(&self) -> f64 {
        self.shear_rate * self.tau_p()
    }

    /// Shear-flow bending number `μ γ̇ (L/a)⁴ / E_b`: the order of the rod's bending strain
    /// under the viscous load (Forgacs & Mason 1959 scale the buckling threshold with it).
    pub fn bending_number(&self) -> f64 {
        MU * self.shear_rate * (self.length() / A).powi(4) / self.bond_modulus
    }
}

/// The record of one rod-in-shear run, one sample per coupling interval (the first at t = 0).
#[derive(Debug, Clone, Default)]
pub struct RodOrbit {
    /// Simulated time (s).
    pub time: Vec<f64>,
    /// Orientation φ of the end-to-end vector, unwrapped (rad).
    pub phi: Vec<f64>,
    /// Straightness: end-to-end distance over the contour length (the sum of the centre
    /// distances along the rod); 1 for a straight rod.
    pub straightness: Vec<f64>,
    /// Bow: the largest distance of a sphere centre from the end-to-end chord over the
    /// contour length.
    pub bow: Vec<f64>,
    /// Smallest centre distance of neighbouring spheres over 2a (below 1: they overlap).
    pub min_spacing: f64,
    /// Median CI / τ_p over the run.
    pub ci_over_tau: f64,
    /// Coupling intervals run.
    pub intervals: usize,
    /// The error that stopped the run, if any.
    pub stopped: Option<String>,
    /// Wall seconds.
    pub seconds: f64,
    /// Wall seconds in the fluid steps.
    pub fluid_seconds: f64,
    /// Wall seconds in the DEM substeps.
    pub dem_seconds: f64,
    /// DEM substeps.
    pub substeps: u64,
    /// Momentum-solve iterations (u, v, w summed) over the run.
    pub velocity_iterations: usize,
    /// Pressure-solve iterations over the run.
    pub pressure_iterations: usize,
}

/// Orientation angle of `p` from the y axis toward x (rad), the branch nearest `near`.
fn angle_near(p: DVec3, near: f64) -> f64 {
    let a = p.x.atan2(p.y);
    a + (2.0 * PI) * ((near - a) / (2.0 * PI)).round()
}

/// The case's fluid alone: the Couette box in its Stokes limit, started in the linear
/// profile; and the box size (m).
pub fn shear_fluid(case: &RodShear) -> Result<(FluidSolver, DVec3), String> {
    let h = 2.0 * A / case.d_h;
    let l = case.length();
    let nl = (case.box_over_length * l / h).round() as usize;
    let nz = (case.depth_a * A / h).round() as usize;
    let (lx, ly, lz) = (nl as f64 * h, nl as f64 * h, nz as f64 * h);
    let gamma = case.shear_rate;
    let u = gamma * ly;
    let bc = super::couette(u);
    let mut solver = FluidSolver::builder()
        .grid(Grid::new(DVec3::ZERO, [nl, nl, nz], h).map_err(|e| e.to_string())?)
        .fluid(FluidProperties::new(RHO_F, MU / RHO_F))
        .boundary_conditions(bc)
        .numerics(Numerics {
            advection: false,
            cfl_target: case.cfl,
            outer: case.outer,
            ..Numerics::default()
        })
        .build()
        .map_err(|e| e.to_string())?;
    solver.set_velocity(|x| DVec3::new(gamma * (x.y - 0.5 * ly), 0.0, 0.0));
    Ok((solver, DVec3::new(lx, ly, lz)))
}

/// Builds the case: the Couette box, the rod centred in it at φ₀, the coupler.
pub fn rod_in_shear(case: &RodShear) -> Result<Coupler<FluidIbSide, DemSide>, String> {
    let (solver, size) = shear_fluid(case)?;
    let h = 2.0 * A / case.d_h;
    let l = case.length();
    let (lx, ly, lz) = (size.x, size.y, size.z);
    let gamma = case.shear_rate;
    let dir = DVec3::new(case.phi0.sin(), case.phi0.cos(), 0.0);
    // Centre off the grid nodes, so no symmetry of the grid helps.
    let centre = DVec3::new(0.5 * lx, 0.5 * ly, 0.5 * lz) + DVec3::new(0.13, 0.29, 0.41) * h;
    let half = (case.spheres as f64 - 1.0) * A;
    let mat = RodMaterial {
        bond_youngs_modulus: case.bond_modulus,
        poisson_ratio: 0.3,
        density: case.density_ratio * RHO_F,
        bond_damping: 0.2,
        // Contacts are off (the rod's spheres never meet): the contact material only must not
        // set the DEM step through its Rayleigh limit, so it is as soft as the bonds.
        contact: contact_hertz::Material {
            youngs_modulus: case.bond_modulus,
            ..soft_contact()
        },
        breakage: None,
    };
    let rod = RodSpec {
        material: 0,
        radius: A,
        centreline: if case.bow == 0.0 {
            Centreline::Straight {
                start: centre - half * dir,
                direction: dir,
                spheres: case.spheres,
            }
        } else {
            // A polyline through the bowed midpoint, long enough for N spheres at 2a.
            let across = DVec3::new(dir.y, -dir.x, 0.0) * case.bow * l;
            let ext = 1.01 * half;
            Centreline::Polyline {
                points: vec![centre - ext * dir, centre + across, centre + ext * dir],
                spheres: case.spheres,
            }
        },
        velocity: DVec3::ZERO,
        angular_velocity: DVec3::ZERO,
        clamped: Vec::new(),
    };
    let rods = [rod];
    let limit = dem_bonds::estimate_time_step(&[mat], &rods, &[])
        .map_err(|e| e.to_string())?
        .limit;
    let cfg = DemConfig {
        domain_min: DVec3::splat(-1.0),
        domain_max: DVec3::splat(1.0),
        gravity: DVec3::ZERO,
        dt: 0.5 * limit,
        allow_unstable_dt: false,
        skin: 0.0,
        walls: Default::default(),
        wall_material: mat.contact,
        contacts: false,
        max_speed: Some(1.0),
        pair_history: Default::default(),
    };
    let sys = DemSystem::new(cfg, vec![mat], &rods, &[]).map_err(|e| e.to_string())?;
    let config = match case.strict {
        None => CouplerConfig {
            scheme: Scheme::LargeInterval {
                resistance: ResistanceModel::WallCorrected { min_gap: 0.05 },
            },
            // The sphere-motion limit sets the interval; the cap only bounds the slow phase.
            fluid_step: FluidStep::Adaptive {
                dt_max: 1.0 / gamma,
            },
            lubrication: Some(coupling_scheduler::Lubrication::default()),
        },
        Some(k) => super::strict_fixed(k * case.tau_p()),
    };
    Coupler::new(FluidIbSide::new(solver, None), DemSide::new(sys), config)
        .map_err(|e| e.to_string())
}

/// Runs `case` until the rod has turned by `case.turn` (at most `max_intervals`).
pub fn rod_orbit(case: &RodShear, max_intervals: usize) -> RodOrbit {
    let t0 = std::time::Instant::now();
    let mut out = RodOrbit {
        min_spacing: f64::INFINITY,
        ..RodOrbit::default()
    };
    let mut c = match rod_in_shear(case) {
        Ok(c) => c,
        Err(e) => {
            out.stopped = Some(e);
            return out;
        }
    };
    // End-to-end vector and straightness.
    let shape = |c: &Coupler<FluidIbSide, DemSide>| {
        let s = c.spheres();
        let p = s[s.len() - 1].position - s[0].position;
        let contour: f64 = s
            .windows(2)
            .map(|w| (w[1].position - w[0].position).length())
            .sum();
        let e = p.normalize_or_zero();
        let bow = s
            .iter()
            .map(|q| {
                let r = q.position - s[0].position;
                (r - e * r.dot(e)).length()
            })
            .fold(0.0, f64::max);
        (p, p.length() / contour, bow / contour)
    };
    let (p0, s0, b0) = shape(&c);
    let mut phi = angle_near(p0, case.phi0);
    let mut ratios = Vec::new();
    out.time.push(c.time());
    out.phi.push(phi);
    out.straightness.push(s0);
    out.bow.push(b0);
    while out.intervals < max_intervals && phi - case.phi0 < case.turn {
        match c.step() {
            Ok(_) => {}
            Err(e) => {
                out.stopped = Some(e.to_string());
                break;
            }
        }
        out.intervals += 1;
        let st = c.fluid().solver().last_stats();
        out.velocity_iterations += st.velocity.iter().map(|v| v.iterations).sum::<usize>();
        out.pressure_iterations += st.pressure.iterations;
        ratios.push(c.table().ci_over_tau);
        let spacing = c
            .spheres()
            .windows(2)
            .map(|w| (w[1].position - w[0].position).length() / (w[0].radius + w[1].radius))
            .fold(f64::INFINITY, f64::min);
        out.min_spacing = out.min_spacing.min(spacing);
        let (p, st, bow) = shape(&c);
        phi = angle_near(p, phi);
        out.time.push(c.time());
        out.phi.push(phi);
        out.straightness.push(st);
        out.bow.push(bow);
    }
    ratios.sort_by(f64::total_cmp);
    out.ci_over_tau = ratios.get(ratios.len() / 2).copied().unwrap_or(f64::NAN);
    out.seconds = t0.elapsed().as_secs_f64();
    let t = c.totals();
    (out.fluid_seconds, out.dem_seconds, out.substeps) =
        (t.fluid_seconds, t.dem_seconds, t.substeps);
    out
}

/// Jeffery's (1922) orientation at time `t` for aspect ratio `r` in shear `gamma`, through
/// `phi_ref` at `t_ref`: `tan φ = r tan θ`, `θ = θ_ref + γ̇ (t − t_ref) r / (r² + 1)`,
/// unwrapped continuously in θ.
pub fn jeffery_phi(r: f64, gamma: f64, phi_ref: f64, t_ref: f64, t: f64) -> f64 {
    let theta_ref = phi_ref.sin().atan2(r * phi_ref.cos());
    // θ on the branch of φ_ref.
    let theta_ref = theta_ref + PI * ((phi_ref - theta_ref) / PI).round();
    let theta = theta_ref + gamma * (t - t_ref) * r / (r * r + 1.0);
    let p = (r * theta.sin()).atan2(theta.cos());
    p + 2.0 * PI * ((theta - p) / (2.0 * PI)).round()
}

/// Golden-section minimum of `f` on `[lo, hi]` (to a relative width of 1e-6).
fn golden(mut lo: f64, mut hi: f64, f: impl Fn(f64) -> f64) -> f64 {
    let g = 0.5 * (5f64.sqrt() - 1.0);
    let (mut a, mut b) = (hi - g * (hi - lo), lo + g * (hi - lo));
    let (mut fa, mut fb) = (f(a), f(b));
    while hi - lo > 1e-6 * hi.abs().max(1e-12) {
        if fa < fb {
            hi = b;
            b = a;
            fb = fa;
            a = hi - g * (hi - lo);
            fa = f(a);
        } else {
            lo = a;
            a = b;
            fa = fb;
            b = lo + g * (hi - lo);
            fb = f(b);
        }
    }
    0.5 * (lo + hi)
}

/// The least-squares Jeffery fit of an orbit: r_e, and the largest |φ − φ_Jeffery| (rad).
#[derive(Debug, Clone, Copy)]
pub struct JefferyFit {
    /// Effective aspect ratio r_e.
    pub aspect_ratio: f64,
    /// Time offset of the fitted orbit (s).
    pub time_offset: f64,
    /// Largest residual over the fitted samples (rad).
    pub max_residual: f64,
}

/// Fits Jeffery's orbit to `orbit` after a start-up of `skip` intervals: r_e and a time
/// offset (the rod starts from rest), by nested golden sections on the squared residual.
pub fn fit_jeffery(orbit: &RodOrbit, gamma: f64, skip: usize) -> JefferyFit {
    let n = orbit.phi.len();
    if n < skip + 3 {
        return JefferyFit {
            aspect_ratio: f64::NAN,
            time_offset: f64::NAN,
            max_residual: f64::NAN,
        };
    }
    let (t_ref, phi_ref) = (orbit.time[skip], orbit.phi[skip]);
    let residuals = |r: f64, dt: f64| {
        (skip..n)
            .map(move |i| orbit.phi[i] - jeffery_phi(r, gamma, phi_ref, t_ref + dt, orbit.time[i]))
    };
    let sq = |r: f64, dt: f64| residuals(r, dt).map(|e| e * e).sum::<f64>();
    let span = 0.2 / gamma;
    let best_dt = |r: f64| golden(-span, span, |dt| sq(r, dt));
    let r = golden(1.0, 30.0, |r| sq(r, best_dt(r)));
    let dt = best_dt(r);
    JefferyFit {
        aspect_ratio: r,
        time_offset: dt,
        max_residual: residuals(r, dt).map(f64::abs).fold(0.0, f64::max),
    }
}

/// Grids of the D3 rows per rod, in cells per sphere diameter: d/h = 4 and 6 for the 4- and
/// 6-sphere rods; 4 and 5 for the 8-sphere rod (its 6-cell grid, 96 × 96 × 24 cells over
/// ~170 intervals, would double the test suite's time).
pub const D3_GRIDS: [(usize, f64, f64); 3] = [(4, 4.0, 6.0), (6, 4.0, 6.0), (8, 4.0, 5.0)];

/// Largest Jeffery-fit residual accepted (rad, ≈ 2.3°).
pub const D3_MAX_RESIDUAL: f64 = 0.04;

/// D3 rows of one rod of `spheres` spheres on the grids `coarse` and `fine` (d/h): each grid's
/// orbit fits Jeffery's solution with one r_e (largest residual ≤ [`D3_MAX_RESIDUAL`]), r_e
/// changes by at most 3 % between the grids, and the coupling interval is far beyond τ_p.
pub fn d3_rod(spheres: usize, coarse: f64, fine: f64) -> Vec<Check> {
    let mut v = Vec::new();
    let mut r_e = [f64::NAN; 2];
    let mut reached = f64::INFINITY;
    let cox = 1.24 * spheres as f64 / (spheres as f64).ln().sqrt();
    for (k, d_h) in [coarse, fine].into_iter().enumerate() {
        let case = RodShear::d3(spheres, d_h);
        let o = rod_orbit(&case, 2000);
        let fit = fit_jeffery(&o, case.shear_rate, 3);
        let turned = o.phi.last().map_or(0.0, |p| p - case.phi0) >= case.turn;
        r_e[k] = if o.stopped.is_none() && turned {
            fit.aspect_ratio
        } else {
            f64::NAN
        };
        reached = reached.min(o.ci_over_tau);
        let name = format!(
            "D3 Jeffery orbit, stiff rod of {spheres} spheres in Couette shear (d/h = {d_h}, Stokes, Re_L = {:.2})",
            case.reynolds()
        );
        if k == 1 {
            v.push(Check::new(
                name.clone(),
                "1 - min end-to-end / contour length (stiff: stays straight)",
                1e-3,
                1.0 - o.straightness.iter().copied().fold(f64::INFINITY, f64::min),
                Tolerance::AtMost,
            ));
        }
        v.push(Check::new(
            name,
            format!(
                "max |phi - phi_Jeffery(r_e = {:.3})| over a turn by pi, {} intervals (rad){}",
                fit.aspect_ratio,
                o.intervals,
                o.stopped
                    .as_ref()
                    .map(|e| format!(" (stopped: {e})"))
                    .unwrap_or_default()
            ),
            D3_MAX_RESIDUAL,
            if turned { fit.max_residual } else { f64::NAN },
            Tolerance::AtMost,
        ));
    }
    let case = format!(
        "D3 Jeffery orbit, stiff rod of {spheres} spheres, d/h = {coarse} vs {fine} (Cox 1971 slender-body r_e for r = {spheres}: {cox:.2})"
    );
    v.push(Check::new(
        case.clone(),
        format!("r_e on d/h = {coarse} vs r_e on d/h = {fine}"),
        r_e[1],
        r_e[0],
        Tolerance::Relative(0.03),
    ));
    v.push(Check::new(
        case,
        "median CI / tau_p, the smaller of the two runs (>= 50)",
        50.0,
        reached,
        Tolerance::AtLeast,
    ));
    v
}

/// Every D3 row ([`D3_GRIDS`]).
pub fn d3_jeffery() -> Vec<Check> {
    D3_GRIDS
        .iter()
        .flat_map(|&(n, c, f)| d3_rod(n, c, f))
        .collect()
}

/// Bending numbers `μ γ̇ (L/a)⁴ / E_b` of the D4 sweep: E_b over three decades. The soft end
/// is bounded by the bead model itself: one E_b sets both bending and stretching, so the
/// axial strain grows with the bending number (neighbours overlap 3 % at 30, 9 % at 100).
pub const D4_BENDING: [f64; 4] = [0.03, 0.3, 3.0, 30.0];

/// Rod of the D4 cases (spheres).
pub const D4_SPHERES: usize = 6;

/// A D4 run's shape record: the smallest straightness (end-to-end / contour length) and the
/// largest bow over its initial (printed) bow, NaN if it stopped or did not finish its turn.
#[derive(Debug, Clone)]
pub struct BendingRun {
    /// Smallest straightness over the turn.
    pub straightness: f64,
    /// Largest bow over the initial bow.
    pub bow_growth: f64,
    /// The run.
    pub orbit: RodOrbit,
}

/// Runs a D4 case for at most `max_intervals` intervals.
pub fn d4_run(case: &RodShear, max_intervals: usize) -> BendingRun {
    let o = rod_orbit(case, max_intervals);
    let turned = o.phi.last().map_or(0.0, |p| p - case.phi0) >= case.turn;
    let ok = o.stopped.is_none() && turned;
    let min = o.straightness.iter().copied().fold(f64::INFINITY, f64::min);
    let bow = o.bow.iter().copied().fold(0.0, f64::max) / o.bow.first().copied().unwrap_or(1.0);
    BendingRun {
        straightness: if ok { min } else { f64::NAN },
        bow_growth: if ok { bow } else { f64::NAN },
        orbit: o,
    }
}

/// D4 rows: a rod of [`D4_SPHERES`] spheres printed with a bow of 0.5 % of L (d/h = 4,
/// Stokes, Re_L = 0.02, ρ_p/ρ_f = 10) turned through the compressional quadrant at the bending
/// numbers of [`D4_BENDING`]: its smallest end-to-end distance falls monotonically as E_b
/// falls; the stiffest keeps its printed shape (bow growth ≤ 1.05), the softest bends (bow
/// growth ≥ 2.5); the softest case's bow agrees to 2 % with the run at half the interval; and
/// the seed's strict scheme on the same rod at CI = 0.5 τ_p diverges (the held loads of
/// touching spheres), so it cannot serve as the reference here (as in D2).
pub fn d4_bending() -> Vec<Check> {
    let name = format!(
        "D4 flexible rod of {D4_SPHERES} spheres in Couette shear, E_b sweep (d/h = 4, Stokes, Re_L = 0.02)"
    );
    let mut v = Vec::new();
    let runs: Vec<(RodShear, BendingRun)> = D4_BENDING
        .iter()
        .map(|&b| {
            let case = RodShear::d4(D4_SPHERES, 4.0, 0.02, b);
            let r = d4_run(&case, 600);
            (case, r)
        })
        .collect();
    for w in runs.windows(2) {
        let ((c0, r0), (c1, r1)) = (&w[0], &w[1]);
        v.push(Check::new(
            name.clone(),
            format!(
                "min end-to-end / contour: E_b {:.3e} Pa (bending number {}) minus E_b {:.3e} Pa ({}); stiffer is straighter (ties to 1e-6)",
                c0.bond_modulus,
                c0.bending_number(),
                c1.bond_modulus,
                c1.bending_number()
            ),
            -1e-6,
            r0.straightness - r1.straightness,
            Tolerance::AtLeast,
        ));
    }
    let (c_stiff, r_stiff) = &runs[0];
    let (c_soft, r_soft) = &runs[runs.len() - 1];
    v.push(Check::new(
        name.clone(),
        format!(
            "largest bow / printed bow, E_b {:.3e} Pa ({} intervals): keeps its shape",
            c_stiff.bond_modulus, r_stiff.orbit.intervals
        ),
        1.05,
        r_stiff.bow_growth,
        Tolerance::AtMost,
    ));
    v.push(Check::new(
        name.clone(),
        format!(
            "largest bow / printed bow, E_b {:.3e} Pa (min end-to-end / contour {:.5}, neighbours at {:.3} x 2a): bends",
            c_soft.bond_modulus, r_soft.straightness, r_soft.orbit.min_spacing
        ),
        2.5,
        r_soft.bow_growth,
        Tolerance::AtLeast,
    ));
    v.push(Check::new(
        name.clone(),
        "median CI / tau_p of the stiffest run (>= 50)",
        50.0,
        r_stiff.orbit.ci_over_tau,
        Tolerance::AtLeast,
    ));
    // The interval: the softest case again at half the sphere motion per interval.
    let half = RodShear {
        cfl: 0.5 * c_soft.cfl,
        ..*c_soft
    };
    let r_half = d4_run(&half, 1200);
    v.push(Check::new(
        format!("{name}: the softest case at half the interval"),
        format!(
            "largest bow / printed bow at {} vs {} cells of motion per interval ({} vs {} intervals)",
            c_soft.cfl, half.cfl, r_soft.orbit.intervals, r_half.orbit.intervals
        ),
        r_half.bow_growth,
        r_soft.bow_growth,
        Tolerance::Relative(0.02),
    ));
    // The strict scheme on the softest case at 0.5 τ_p.
    let strict = RodShear {
        strict: Some(0.5),
        ..*c_soft
    };
    let r_strict = d4_run(&strict, 200);
    v.push(Check::new(
        format!("{name}: strict CI = 0.5 tau_p on the softest case"),
        format!(
            "intervals before the strict run stops unstable (of 200 tried; the turn needs ~{:.0}){}",
            strict.turn / (strict.shear_rate * 0.5 * strict.tau_p()),
            r_strict
                .orbit
                .stopped
                .as_ref()
                .map(|e| format!(": {}", e.chars().take(90).collect::<String>()))
                .unwrap_or_default()
        ),
        200.0,
        if r_strict.orbit.stopped.is_some() {
            r_strict.orbit.intervals as f64
        } else {
            f64::INFINITY
        },
        Tolerance::AtMost,
    ));
    v
}
