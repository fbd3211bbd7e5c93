//! Coupled validation cases (REFERENCES.md §D): fluid-ib and dem-bonds joined by
//! coupling-scheduler, with the large-interval scheme at the CFL interval and, side by side,
//! the seed's strict scheme on the same case.
//!
//! * D1 — a sphere settling in a periodic cube at Re_p ≈ 2e-3 for ρ_p/ρ_f = 0.8 (rising), 1.1,
//!   2 and 10: settling speed relative to the volume flux against `U_Stokes / K(c)`, `K` the drag
//!   factor of the simple-cubic array at the box's solid fraction c (Hasimoto 1959 / Sangani &
//!   Acrivos 1982, REFERENCES.md C4: the wall correction of the box used), 5 %; the transient
//!   monotone and within 3 % of the final value after two intervals; CI/τ_p ≥ 50 reached; the
//!   strict scheme at 0.5 τ_p agreeing with it (2 %), and the strict scheme at its own limit
//!   CI = τ_p oscillating (measured).
//! * D2 — a neutrally buoyant free sphere near the centre of a plane Couette flow: spin
//!   `Ω = γ̇/2` (3 %) and translation with the local fluid (≤ 0.03 γ̇a) at CI ≥ 50 τ_p; the strict
//!   scheme diverges even at 0.1 τ_p (the explicit added-mass instability, measured), so it
//!   cannot serve as the reference there.
//! * D3, D4 — bonded rods in Couette shear, the fluid in its Stokes limit ([`rods`]): a stiff
//!   rod's Jeffery orbit (one r_e fits φ(t); r_e within 3 % between two grids), and a
//!   flexible rod's bending over three decades of E_b (monotone; straight → bent).
//! * D5 — a sphere approaching a plane wall: the resolved force plus the lubrication
//!   correction against Brenner's (1961) exact series, 10 %, held at gaps 0.05a–1a; and the
//!   coupled free approach at CI ≫ τ_p (velocity vs the quasi-steady one, 10 %).
//! * D6 — a sphere held touching a plane wall in linear shear: force and torque against
//!   O'Neill (1968), 5 %.
//! * D7 — the default scenario's flexible rod driven by a constant flow rate into the pore: it
//!   comes to rest on the teeth, the walls' contact force balances the hydrodynamic force on the
//!   rod (2 %), and the pressure drop is higher than without the rod.

use coupling_scheduler::adapters::{DemSide, FluidIbSide};
use coupling_scheduler::setup::{COUPLED_OUTER, pressure_drop_x};
use coupling_scheduler::{Coupler, CouplerConfig, FluidStep, ResistanceModel, Scheme};
use dem_bonds::{DemConfig, DemSystem, FreeSphereSpec, RodMaterial};
use fluid_ib::{BoundaryConditions, BoxFace, FaceBc, FluidProperties, FluidSolver, Grid, Numerics};
use glam::DVec3;

use crate::{Check, Tolerance};

pub mod rods;

/// Water.
const RHO_F: f64 = 1000.0;
/// Water (Pa s).
const MU: f64 = 1e-3;
/// Sphere radius (m).
const A: f64 = 1e-6;
/// Grid spacing: d/h = 8.
const H: f64 = A / 4.0;

/// The large-interval scheme with the given resistance model at the CFL interval.
pub fn large_interval(resistance: ResistanceModel) -> CouplerConfig {
    CouplerConfig {
        scheme: Scheme::LargeInterval { resistance },
        fluid_step: FluidStep::Adaptive {
            dt_max: f64::INFINITY,
        },
        lubrication: Some(coupling_scheduler::Lubrication::default()),
    }
}

/// The strict scheme at a fixed interval `ci` (s), violations accepted (to measure them).
pub fn strict_fixed(ci: f64) -> CouplerConfig {
    CouplerConfig {
        scheme: Scheme::Strict {
            accept_violation: true,
        },
        fluid_step: FluidStep::Fixed { dt: ci },
        lubrication: Some(coupling_scheduler::Lubrication::default()),
    }
}

/// A contact material soft enough for a Rayleigh step of ~1e-8 s at µm radii (contacts are
/// off in these cases; eq 11 still sets the DEM step).
pub(crate) fn soft_contact() -> contact_hertz::Material {
    contact_hertz::Material {
        youngs_modulus: 1e7,
        poisson_ratio: 0.3,
        restitution: 0.5,
        friction: 0.3,
        rolling_friction: 0.0,
    }
}

/// One free sphere of radius [`A`] and density `rho_p` at `x` in a fluid solver, coupled.
fn one_sphere(
    solver: FluidSolver,
    rho_p: f64,
    x: DVec3,
    gravity: DVec3,
    config: CouplerConfig,
) -> Coupler<FluidIbSide, DemSide> {
    let mat = RodMaterial {
        bond_youngs_modulus: 1e9,
        poisson_ratio: 0.3,
        density: rho_p,
        bond_damping: 0.2,
        contact: soft_contact(),
        breakage: None,
    };
    let free = [FreeSphereSpec {
        material: 0,
        radius: A,
        position: x,
        velocity: DVec3::ZERO,
        omega: DVec3::ZERO,
        fixity: Default::default(),
    }];
    let limit = dem_bonds::estimate_time_step(&[mat], &[], &free)
        .expect("valid sphere")
        .limit;
    let cfg = DemConfig {
        domain_min: DVec3::splat(-1.0),
        domain_max: DVec3::splat(1.0),
        gravity,
        dt: 0.5 * limit,
        allow_unstable_dt: false,
        skin: 0.0,
        walls: Default::default(),
        wall_material: soft_contact(),
        contacts: false,
        max_speed: Some(1.0),
        pair_history: Default::default(),
    };
    let sys = DemSystem::new(cfg, vec![mat], &[], &free).expect("valid DEM system");
    Coupler::new(FluidIbSide::new(solver, None), DemSide::new(sys), config).expect("valid coupler")
}

/// Hasimoto / Sangani–Acrivos drag factor of a simple-cubic array at solid fraction `c`
/// (REFERENCES.md C4).
pub fn array_drag_factor(c: f64) -> f64 {
    let t = c.powf(1.0 / 3.0);
    1.0 / (1.0 - 1.7601 * t + c - 1.5593 * c * c + 3.9799 * c.powf(8.0 / 3.0)
        - 3.0734 * c.powf(10.0 / 3.0))
}

/// The history of one D1 run.
#[derive(Debug, Clone)]
pub struct SettlingRun {
    /// Settling speed relative to the volume flux over the Stokes speed, per interval.
    pub history: Vec<f64>,
    /// CI / τ_p of the first interval.
    pub ci_over_tau: f64,
    /// Solid fraction of the box.
    pub solid_fraction: f64,
    /// The error that stopped the run early, if any (a diverging scheme).
    pub stopped: Option<String>,
    /// Wall seconds of the run.
    pub seconds: f64,
    /// Simulated seconds of the run.
    pub simulated: f64,
}

/// D1 at density ratio `ratio`: a sphere of radius 1 µm in a periodic cube of 24³ cells
/// (d/h = 8, c = 0.0194) of water, gravity chosen so that the Stokes speed is 1 mm/s
/// (Re_p = 2e-3), for `intervals` coupling intervals of `config`; a run that fails (a diverging
/// scheme) keeps its history up to the failure.
pub fn d1_run(ratio: f64, config: CouplerConfig, intervals: usize) -> SettlingRun {
    let t0 = std::time::Instant::now();
    let n = 24usize;
    let l = n as f64 * H;
    let rho_p = ratio * RHO_F;
    let vol = 4.0 / 3.0 * std::f64::consts::PI * A.powi(3);
    let u_st = 1e-3;
    let g = DVec3::new(
        0.0,
        0.0,
        -9.0 * MU * u_st / (2.0 * (rho_p - RHO_F).abs() * A * A),
    );
    let mut fl = FluidProperties::new(RHO_F, MU / RHO_F);
    // A periodic cube carries no hydrostatic head: the mixture's pressure gradient is the body
    // force balancing the sphere's excess weight (zero net force on the box).
    fl.body_acceleration = -(rho_p - RHO_F) * vol * g / (RHO_F * l.powi(3));
    let solver = FluidSolver::builder()
        .grid(Grid::new(DVec3::ZERO, [n, n, n], H).expect("grid"))
        .fluid(fl)
        .boundary_conditions(
            BoundaryConditions::walls()
                .periodic(0)
                .periodic(1)
                .periodic(2),
        )
        .numerics(Numerics {
            outer: COUPLED_OUTER,
            ..Numerics::default()
        })
        .build()
        .expect("fluid");
    let x0 = DVec3::splat(0.5 * l) + DVec3::new(0.13, 0.29, 0.41) * H;
    let mut c = one_sphere(solver, rho_p, x0, g, config);
    let ci_over_tau = c.table().ci_over_tau;
    let mut history = Vec::new();
    let mut stopped = None;
    for _ in 0..intervals {
        if let Err(e) = c.step() {
            stopped = Some(e.to_string());
            break;
        }
        let q = c.fluid().solver().flow_rate(2, 0.0).unwrap_or(f64::NAN) / (l * l);
        let v = c.spheres()[0].velocity.z;
        history.push((v - q) / (-u_st * (rho_p - RHO_F).signum()));
    }
    SettlingRun {
        history,
        ci_over_tau,
        solid_fraction: vol / l.powi(3),
        stopped,
        seconds: t0.elapsed().as_secs_f64(),
        simulated: c.time(),
    }
}

/// τ_p of the D1 sphere at density ratio `ratio` (s).
pub fn d1_tau(ratio: f64) -> f64 {
    ratio * RHO_F * 4.0 * A * A / (18.0 * MU)
}

/// D1 rows (module docs).
pub fn d1_settling() -> Vec<Check> {
    let mut v = Vec::new();
    let mut large_at_10 = f64::NAN;
    let mut cost_at_10 = f64::NAN;
    for ratio in [0.8, 1.1, 2.0, 10.0] {
        let case = format!(
            "D1 sphere settling, periodic cube, rho_p/rho_f = {ratio}, large-interval (d/h = 8)"
        );
        let r = d1_run(
            ratio,
            large_interval(ResistanceModel::WallCorrected { min_gap: 0.05 }),
            16,
        );
        let reference = 1.0 / array_drag_factor(r.solid_fraction);
        let last = r.history.last().copied().unwrap_or(f64::NAN);
        if ratio == 10.0 {
            large_at_10 = last;
            cost_at_10 = r.seconds / r.simulated;
        }
        v.push(Check::new(
            case.clone(),
            format!(
                "settling speed / U_Stokes vs 1/K(c = {:.4}) after 16 intervals",
                r.solid_fraction
            ),
            reference,
            if r.stopped.is_some() { f64::NAN } else { last },
            Tolerance::Relative(0.05),
        ));
        v.push(Check::new(
            case.clone(),
            "CI / tau_p reached (>= 50)",
            50.0,
            r.ci_over_tau,
            Tolerance::AtLeast,
        ));
        // The transient is monotone (issue #9): with the fluid's outer iterations the loads
        // belong to the sphere velocity of the step (no lag), and the speed approaches its
        // final value from one side. Measured: the largest step against the direction of
        // approach, over the final value.
        let dir = r.history.first().map_or(0.0, |h0| (h0 - last).signum());
        let reversal = r
            .history
            .windows(2)
            .map(|w| ((w[1] - w[0]) * dir).max(0.0) / last.abs())
            .fold(if r.history.len() > 2 { 0.0 } else { f64::NAN }, f64::max);
        v.push(Check::new(
            case.clone(),
            "largest step against the approach over intervals 1-16 / final (monotone transient)",
            1e-3,
            reversal,
            Tolerance::AtMost,
        ));
        let spread = if r.history.len() > 2 {
            r.history[2..]
                .iter()
                .map(|x| (x - last).abs() / last.abs())
                .fold(0.0, f64::max)
        } else {
            f64::NAN
        };
        v.push(Check::new(
            case,
            "max |speed - final| / final over intervals 3-16",
            0.03,
            spread,
            Tolerance::AtMost,
        ));
    }
    // Strict scheme on the same case: at 0.5 τ_p (ρ_p/ρ_f = 10) it settles to the
    // large-interval value; at its own limit CI = τ_p (ρ_p/ρ_f = 2) it oscillates.
    let tau10 = d1_tau(10.0);
    let s = d1_run(10.0, strict_fixed(0.5 * tau10), 30);
    v.push(Check::new(
        "D1 sphere settling, rho_p/rho_f = 10, strict CI = 0.5 tau_p vs large-interval",
        format!(
            "strict settling speed / U_Stokes after 30 intervals vs the large-interval value (wall time per simulated second, strict / large = {:.0})",
            (s.seconds / s.simulated) / cost_at_10
        ),
        large_at_10,
        s.history.last().copied().unwrap_or(f64::NAN),
        Tolerance::Relative(0.02),
    ));
    let s2 = d1_run(2.0, strict_fixed(d1_tau(2.0)), 200);
    let max = s2.history.iter().map(|x| x.abs()).fold(0.0, f64::max);
    v.push(Check::new(
        "D1 sphere settling, rho_p/rho_f = 2, strict CI = tau_p (the eq 14 limit)",
        "max |settling speed| / U_Stokes over 200 intervals (>= 1.5: the held scheme oscillates)",
        1.5,
        max,
        Tolerance::AtLeast,
    ));
    v
}

/// The result of one D2 run.
#[derive(Debug, Clone)]
pub struct ShearRun {
    /// Spin about the vorticity axis over γ̇/2 (sign: with the flow's vorticity), per interval.
    pub spin: Vec<f64>,
    /// Sphere velocity minus the undisturbed fluid velocity at its centre, over γ̇ a, at the end.
    pub slip: f64,
    /// CI / τ_p of the first interval.
    pub ci_over_tau: f64,
    /// The error that stopped the run early, if any (a diverging scheme).
    pub stopped: Option<String>,
    /// Wall seconds.
    pub seconds: f64,
}

/// Plane Couette flow along x: walls y = 0 and y = H sliding at ∓`u`/2, periodic in x and z.
pub(crate) fn couette(u: f64) -> BoundaryConditions {
    BoundaryConditions::walls()
        .periodic(0)
        .periodic(2)
        .with(
            BoxFace::YMin,
            FaceBc::MovingWall {
                velocity: DVec3::new(-0.5 * u, 0.0, 0.0),
            },
        )
        .with(
            BoxFace::YMax,
            FaceBc::MovingWall {
                velocity: DVec3::new(0.5 * u, 0.0, 0.0),
            },
        )
}

/// D2: a neutrally buoyant sphere (a = 1 µm, d/h = 8) near the centre of a plane Couette flow
/// between walls at y = 0 and y = 8a moving at ∓U/2 (γ̇ = U/8a, U = 1 mm/s), periodic in x and z
/// over 6a, started from rest in the linear profile; `intervals` coupling intervals.
pub fn d2_run(config: CouplerConfig, intervals: usize) -> ShearRun {
    let t0 = std::time::Instant::now();
    let (nx, ny, nz) = (24usize, 32usize, 24usize);
    let (lx, ly) = (nx as f64 * H, ny as f64 * H);
    let u = 1e-3;
    let gamma = u / ly;
    let bc = couette(u);
    let mut solver = FluidSolver::builder()
        .grid(Grid::new(DVec3::ZERO, [nx, ny, nz], H).expect("grid"))
        .fluid(FluidProperties::new(RHO_F, MU / RHO_F))
        .boundary_conditions(bc)
        .numerics(Numerics {
            outer: COUPLED_OUTER,
            ..Numerics::default()
        })
        .build()
        .expect("fluid");
    solver.set_velocity(|x| DVec3::new(gamma * (x.y - 0.5 * ly), 0.0, 0.0));
    let x0 = DVec3::new(0.5 * lx, 0.5 * ly, 0.5 * lx) + DVec3::new(0.13, 0.29, 0.41) * H;
    let mut c = one_sphere(solver, RHO_F, x0, DVec3::ZERO, config);
    let ci_over_tau = c.table().ci_over_tau;
    let mut spin = Vec::new();
    let mut stopped = None;
    for _ in 0..intervals {
        if let Err(e) = c.step() {
            stopped = Some(e.to_string());
            break;
        }
        // u = γ̇ y x̂ has vorticity −γ̇ ẑ: the free sphere spins at −γ̇/2 about z.
        spin.push(-c.spheres()[0].omega.z / (0.5 * gamma));
    }
    let s = c.spheres()[0];
    let u_local = gamma * (s.position.y - 0.5 * ly);
    ShearRun {
        spin,
        slip: (s.velocity - DVec3::new(u_local, 0.0, 0.0)).length() / (gamma * A),
        ci_over_tau,
        stopped,
        seconds: t0.elapsed().as_secs_f64(),
    }
}

/// D2 rows (module docs): the large-interval scheme at the CFL interval (40 intervals); the
/// strict scheme at 0.1 τ_p goes unstable (the explicit added-mass instability of a
/// neutrally buoyant body, measured).
pub fn d2_shear() -> Vec<Check> {
    let mut v = Vec::new();
    let case = "D2 neutrally buoyant sphere in Couette shear, large-interval (d/h = 8, H = 8a)";
    let r = d2_run(
        large_interval(ResistanceModel::WallCorrected { min_gap: 0.05 }),
        40,
    );
    let ok = r.stopped.is_none();
    v.push(Check::new(
        case,
        "spin / (shear rate / 2) after 40 intervals",
        1.0,
        if ok {
            r.spin.last().copied().unwrap_or(f64::NAN)
        } else {
            f64::NAN
        },
        Tolerance::Relative(0.03),
    ));
    v.push(Check::new(
        case,
        "|v - u(x)| / (shear rate a): translates with the local fluid",
        0.03,
        if ok { r.slip } else { f64::NAN },
        Tolerance::AtMost,
    ));
    v.push(Check::new(
        case,
        "CI / tau_p reached (>= 50)",
        50.0,
        r.ci_over_tau,
        Tolerance::AtLeast,
    ));
    let s = d2_run(strict_fixed(0.1 * d1_tau(1.0)), 150);
    let max = s.spin.iter().map(|x| x.abs()).fold(0.0, f64::max);
    v.push(Check::new(
        "D2 neutrally buoyant sphere in Couette shear, strict CI = 0.1 tau_p",
        "max |spin| / (shear rate / 2) before the run ends or the DEM stops it (>= 2: diverges)",
        2.0,
        max,
        Tolerance::AtLeast,
    ));
    v
}

/// The steady Stokes load on one held sphere: steps of 100 viscous times of the box size `l`
/// until the force changes by less than 1e-6 of itself (at most 60).
fn steady_load(
    s: &mut FluidSolver,
    sp: fluid_ib::SphereKinematics,
    l: f64,
) -> Result<fluid_ib::HydroLoad, String> {
    let dt = 100.0 * l * l * RHO_F / MU;
    let mut last = DVec3::NAN;
    for _ in 0..60 {
        s.advance(dt, &[sp]).map_err(|e| e.to_string())?;
        let f = s.loads()[0].force;
        if (f - last).length() < 1e-6 * f.length() {
            break;
        }
        last = f;
    }
    Ok(s.loads()[0])
}

/// D6 loads of a sphere held touching the wall of a linear shear flow: `(F_x / (6πμa γ̇a),
/// −T_z / (4πμa³γ̇))` (O'Neill 1968 gives 1.7005 and 0.9440 for an unbounded shear), for a
/// sphere of radius `a_h` cells at the centre of the no-slip wall y = 0 of a box periodic in
/// x and z over `l_a` radii, the top wall at `h_a` radii moving at γ̇ h; Stokes flow.
pub fn d6_run(a_h: f64, l_a: f64, h_a: f64) -> Result<(f64, f64), String> {
    let h = A / a_h;
    let (nl, nh) = ((l_a * a_h).round() as usize, (h_a * a_h).round() as usize);
    let (lx, ly) = (nl as f64 * h, nh as f64 * h);
    let gamma = 100.0;
    let bc = BoundaryConditions::walls().periodic(0).periodic(2).with(
        BoxFace::YMax,
        FaceBc::MovingWall {
            velocity: DVec3::new(gamma * ly, 0.0, 0.0),
        },
    );
    let mut s = FluidSolver::builder()
        .grid(Grid::new(DVec3::ZERO, [nl, nh, nl], h).map_err(|e| e.to_string())?)
        .fluid(FluidProperties::new(RHO_F, MU / RHO_F))
        .boundary_conditions(bc)
        .numerics(Numerics {
            advection: false,
            ..Numerics::default()
        })
        .build()
        .map_err(|e| e.to_string())?;
    s.set_velocity(|x| DVec3::new(gamma * x.y, 0.0, 0.0));
    let sp = fluid_ib::SphereKinematics::at_rest(DVec3::new(0.5 * lx, A, 0.5 * lx), A);
    let l = steady_load(&mut s, sp, ly)?;
    let pi = std::f64::consts::PI;
    Ok((
        l.force.x / (6.0 * pi * MU * A * gamma * A),
        -l.torque.z / (4.0 * pi * MU * A.powi(3) * gamma),
    ))
}

/// D6 rows: a sphere (d/h = 8) held touching the wall of a linear shear flow in a box of 16
/// radii (periodic in x, z; the top wall at 16a sliding at γ̇ · 16a): force and torque against
/// O'Neill (1968), 5 % (REFERENCES.md D6). This is the resolved flow around a sphere in contact
/// with a static wall — what a clogged rod is. Measured on the way to this box (a = 4h):
/// F/F_O'Neill 0.916 / 0.968 / 0.982 at 8a / 12a / 16a boxes (the periodic images and the top
/// wall cost the rest).
pub fn d6_wall_shear() -> Vec<Check> {
    let case = "D6 sphere touching a wall in linear shear (O'Neill 1968; d/h = 8, box 16a)";
    match d6_run(4.0, 16.0, 16.0) {
        Ok((f, t)) => vec![
            Check::new(
                case,
                "F_x / (6 pi mu a gamma a)",
                1.7005,
                f,
                Tolerance::Relative(0.05),
            ),
            Check::new(
                case,
                "T_z / (4 pi mu a^3 gamma), turning with the vorticity",
                0.9440,
                t,
                Tolerance::Relative(0.05),
            ),
        ],
        Err(e) => vec![Check::new(
            case,
            format!("run failed: {e}"),
            1.7005,
            f64::NAN,
            Tolerance::Relative(0.05),
        )],
    }
}

/// The result of one D7 run.
#[derive(Debug, Clone, Copy)]
pub struct ClogRun {
    /// Sum of the contact forces on the rod's spheres at rest (N): the walls' reaction.
    pub contact: DVec3,
    /// Sum of the hydrodynamic forces on the rod's spheres at rest (N).
    pub hydrodynamic: DVec3,
    /// Largest sphere speed at the end over the mean flow speed.
    pub speed_ratio: f64,
    /// Intervals run.
    pub intervals: u64,
    /// Pressure drop inlet − outlet with the rod at rest on the teeth (Pa).
    pub dp_clogged: f64,
    /// Pressure drop of the same flow rate without the rod (Pa).
    pub dp_free: f64,
    /// Wall seconds.
    pub seconds: f64,
}

/// D7: the default scenario's rod and pore (`scenarios/default.ron`: 6 spheres, d_p = 3 µm,
/// 8 µm throat, d_p/h = 6), started 6 µm closer to the teeth and driven by a constant flow rate
/// of 4.5e-13 m³/s (a syringe pump; ≈ the default's pressure-driven rate), run until every
/// sphere moves slower than 1e-3 of the mean flow speed for 10 intervals (at most
/// `max_intervals`).
pub fn d7_run(max_intervals: u64) -> Result<ClogRun, String> {
    use coupling_scheduler::runner::Run;
    use coupling_scheduler::scenario::{DEFAULT_SCENARIO, parse};
    let t0 = std::time::Instant::now();
    let q = 4.5e-13;
    let text = DEFAULT_SCENARIO
        .replacen(
            "start: (4.0e-6, -6.0e-6, 10.0e-6)",
            "start: (10.0e-6, -6.0e-6, 10.0e-6)",
            1,
        )
        .replacen(
            "x: PressureDrop(pressure: 10.0)",
            &format!("x: FlowRate(flow_rate: {q:e})"),
            1,
        );
    let run = Run::new(parse("D7 (default.ron edited)", &text).map_err(|e| e.to_string())?)
        .map_err(|e| e.to_string())?;
    let spec = run.loaded().scenario.flow.ok_or("no flow section")?;
    let walls = run.inputs().config.walls.clone();
    let (lo, hi) = (
        run.inputs().config.domain_min,
        run.inputs().config.domain_max,
    );
    let u_mean = q / ((hi.y - lo.y) * (hi.z - lo.z));
    // The same flow without the rod, to a steady state.
    let mut free = spec
        .fluid_solver(lo, hi, &walls)
        .map_err(|e| e.to_string())?;
    let mut dp_free = f64::NAN;
    for _ in 0..60 {
        free.advance_adaptive(&[]).map_err(|e| e.to_string())?;
        let dp = pressure_drop_x(&free);
        let done = (dp - dp_free).abs() < 1e-4 * dp.abs();
        dp_free = dp;
        if done {
            break;
        }
    }
    let mut c = spec
        .build(run.system().clone(), &walls)
        .map_err(|e| e.to_string())?;
    let mut still = 0;
    let mut ratio = f64::INFINITY;
    while c.steps() < max_intervals && still < 10 {
        c.step().map_err(|e| e.to_string())?;
        ratio = c
            .spheres()
            .iter()
            .map(|s| s.velocity.length())
            .fold(0.0, f64::max)
            / u_mean;
        still = if ratio < 1e-3 { still + 1 } else { 0 };
    }
    let sys = c.particles().system();
    let contact: DVec3 = sys.contact_forces().iter().copied().sum();
    let hydrodynamic: DVec3 = c.last_loads().iter().map(|l| l.load.force).sum();
    Ok(ClogRun {
        contact,
        hydrodynamic,
        speed_ratio: ratio,
        intervals: c.steps(),
        dp_clogged: pressure_drop_x(c.fluid().solver()),
        dp_free,
        seconds: t0.elapsed().as_secs_f64(),
    })
}

/// D7 rows (module docs): at rest on the teeth the walls' contact force balances the
/// hydrodynamic force on the rod (2 %), and the pressure drop at the same flow rate is higher
/// than without the rod.
pub fn d7_clog() -> Vec<Check> {
    let case =
        "D7 rod held at a pore constriction (default.ron rod and pore, flow rate 4.5e-13 m3/s)";
    match d7_run(400) {
        Ok(r) => vec![
            Check::new(
                case,
                "max sphere speed / mean flow speed at the end (at rest: <= 1e-3)",
                1e-3,
                r.speed_ratio,
                Tolerance::AtMost,
            ),
            Check::new(
                case,
                "|sum of wall contact forces + sum of hydrodynamic forces| / |hydrodynamic| (force balance)",
                0.02,
                (r.contact + r.hydrodynamic).length() / r.hydrodynamic.length(),
                Tolerance::AtMost,
            ),
            Check::new(
                case,
                "pressure drop with the rod at rest / without the rod (> 1: it clogs)",
                1.0,
                r.dp_clogged / r.dp_free,
                Tolerance::AtLeast,
            ),
        ],
        Err(e) => vec![Check::new(
            case,
            format!("run failed: {e}"),
            0.02,
            f64::NAN,
            Tolerance::AtMost,
        )],
    }
}

/// D5 gaps (gap/a) of the rows: the range of REFERENCES.md D5.
pub const D5_GAPS: [f64; 5] = [0.05, 0.1, 0.2, 0.5, 1.0];

/// A box for D5: periodic in x and z over `l_a` radii, the no-slip wall y = 0, an open top
/// (pressure 0) at `l_a` radii; cells of `A / a_h`; Stokes or full Navier–Stokes; `outer`
/// iterations per step.
fn d5_box(
    a_h: f64,
    l_a: f64,
    advection: bool,
    outer: fluid_ib::OuterCorrectors,
) -> Result<(FluidSolver, f64), String> {
    let h = A / a_h;
    let n = (l_a * a_h).round() as usize;
    let bc = BoundaryConditions::walls()
        .periodic(0)
        .periodic(2)
        .with(BoxFace::YMax, FaceBc::Pressure { pressure: 0.0 });
    let s = FluidSolver::builder()
        .grid(Grid::new(DVec3::ZERO, [n, n, n], h).map_err(|e| e.to_string())?)
        .fluid(FluidProperties::new(RHO_F, MU / RHO_F))
        .boundary_conditions(bc)
        .numerics(Numerics {
            advection,
            outer,
            ..Numerics::default()
        })
        .build()
        .map_err(|e| e.to_string())?;
    Ok((s, n as f64 * h))
}

/// D5 held approach: a sphere of radius `a_h` cells held at `gap_a` radii from the wall of
/// [`d5_box`] (10 radii), centre `offset` cells off the grid nodes, moving toward the wall at
/// `U`; steady Stokes flow. Returns the normal force over `6πμaU`: resolved alone, and with
/// the coupler's lubrication correction ([`coupling_scheduler::lubrication`]) added.
pub fn d5_held(a_h: f64, gap_a: f64, offset: f64) -> Result<(f64, f64), String> {
    let (mut s, l) = d5_box(a_h, 10.0, false, Default::default())?;
    let h = A / a_h;
    let u = 1e-6;
    let mut sp = fluid_ib::SphereKinematics::at_rest(
        DVec3::new(
            0.5 * l + offset * h,
            A * (1.0 + gap_a),
            0.5 * l + 0.5 * offset * h,
        ),
        A,
    );
    sp.velocity = DVec3::new(0.0, -u, 0.0);
    let six = 6.0 * std::f64::consts::PI * MU * A;
    let resolved = steady_load(&mut s, sp, l)?.force.y / (six * u);
    let lub = coupling_scheduler::Lubrication::default().wall(MU, A, gap_a * A, h) / six;
    Ok((resolved, resolved + lub))
}

/// The history of a D5 free approach: per interval (gap/a at its start, `v · 6πμa λ(gap) /
/// F_net` at its end).
#[derive(Debug, Clone)]
pub struct ApproachRun {
    /// (gap/a at the start of the interval, velocity at its end over Brenner's quasi-steady
    /// velocity).
    pub samples: Vec<(f64, f64)>,
    /// CI / τ_p of the first interval.
    pub ci_over_tau: f64,
    /// The error that stopped the run early, if any.
    pub stopped: Option<String>,
}

impl ApproachRun {
    /// The ratio at `gap_a`, interpolated linearly between the samples that straddle it
    /// (NaN if the run did not reach it).
    pub fn ratio_at(&self, gap_a: f64) -> f64 {
        self.samples
            .windows(2)
            .find(|w| w[0].0 >= gap_a && w[1].0 <= gap_a)
            .map(|w| {
                let t = (w[0].0 - gap_a) / (w[0].0 - w[1].0);
                w[0].1 + t * (w[1].1 - w[0].1)
            })
            .unwrap_or(f64::NAN)
    }
}

/// D5 free approach: a sphere (ρ_p/ρ_f = 2, a/h = `a_h`) settling from rest at gap 2.5a onto
/// the wall of [`d5_box`] at a Stokes speed of 0.1 mm/s (Re_p = 2e-4), coupled by `config` at
/// the CFL interval until the gap is below 0.045a. Its velocity is compared with Brenner's
/// quasi-steady `F_net / (6πμa λ(gap))`: the lubrication correction integrated implicitly
/// over intervals of thousands of τ_p.
pub fn d5_approach(
    a_h: f64,
    config: CouplerConfig,
    max_intervals: usize,
) -> Result<ApproachRun, String> {
    let (solver, l) = d5_box(a_h, 10.0, true, COUPLED_OUTER)?;
    let rho_p = 2.0 * RHO_F;
    let u_st = 1e-4;
    let g = DVec3::new(0.0, -9.0 * MU * u_st / (2.0 * (rho_p - RHO_F) * A * A), 0.0);
    let x0 = DVec3::new(0.5 * l + 0.37 * A / a_h, 3.5 * A, 0.5 * l);
    let mut c = one_sphere(solver, rho_p, x0, g, config);
    let ci_over_tau = c.table().ci_over_tau;
    let vol = 4.0 / 3.0 * std::f64::consts::PI * A.powi(3);
    let f_net = (rho_p - RHO_F) * vol * g.y;
    let six = 6.0 * std::f64::consts::PI * MU * A;
    let mut samples = Vec::new();
    let mut stopped = None;
    let mut start = x0.y;
    for _ in 0..max_intervals {
        if let Err(e) = c.step() {
            stopped = Some(e.to_string());
            break;
        }
        // The loads of the interval were computed at its start: the velocity it ends with is
        // the quasi-steady one of the start's gap.
        let s = c.spheres()[0];
        let gap = start / A - 1.0;
        let lambda = coupling_scheduler::resistance::brenner_normal_factor(1.0 + gap);
        samples.push((gap, s.velocity.y * six * lambda / f_net));
        start = s.position.y;
        if gap < 0.045 {
            break;
        }
    }
    Ok(ApproachRun {
        samples,
        ci_over_tau,
        stopped,
    })
}

/// D5 rows: the approach force against Brenner's exact series (REFERENCES.md D5), 10 %, with
/// the lubrication correction, held at the gaps of [`D5_GAPS`] (d/h = 8, centre off the grid
/// nodes); the resolved force alone at gap 0.05a (the need for the correction, measured); and
/// the free approach (the coupled sphere settling onto the wall at CI ≫ τ_p, the fluid with
/// its outer iterations), whose velocity against Brenner's quasi-steady one is held to 10 %.
/// Without the outer iterations the free approach is 2–7 % fast above gap 0.2a, 10 % slow near
/// 0.1a and starts with a damped oscillation (0.2–2.2× the quasi-steady velocity in the
/// first 15 intervals): the loads then lag the sphere velocity by several steps
/// ([`fluid_ib::OuterCorrectors`]).
pub fn d5_lubrication() -> Vec<Check> {
    let case = "D5 sphere approaching a plane wall (Brenner 1961; d/h = 8, box 10a)";
    let mut v = Vec::new();
    for gap in D5_GAPS {
        let brenner = coupling_scheduler::resistance::brenner_normal_factor(1.0 + gap);
        match d5_held(4.0, gap, 0.37) {
            Ok((resolved, corrected)) => {
                v.push(Check::new(
                    case,
                    format!("held, gap/a = {gap}: F / (6 pi mu a U), resolved + lubrication"),
                    brenner,
                    corrected,
                    Tolerance::Relative(0.10),
                ));
                if gap == D5_GAPS[0] {
                    v.push(Check::new(
                        case,
                        format!(
                            "held, gap/a = {gap}: resolved alone / Brenner (the grid's deficit)"
                        ),
                        0.6,
                        resolved / brenner,
                        Tolerance::AtMost,
                    ));
                }
            }
            Err(e) => v.push(Check::new(
                case,
                format!("held, gap/a = {gap}: run failed: {e}"),
                brenner,
                f64::NAN,
                Tolerance::Relative(0.10),
            )),
        }
    }
    match d5_approach(
        4.0,
        large_interval(ResistanceModel::WallCorrected { min_gap: 0.05 }),
        400,
    ) {
        Ok(run) => {
            for gap in D5_GAPS {
                v.push(Check::new(
                    case,
                    format!(
                        "free approach at CI/tau_p = {:.0}, gap/a = {gap}: v / (F_net / 6 pi mu a lambda){}",
                        run.ci_over_tau,
                        run.stopped
                            .as_ref()
                            .map(|e| format!(" (stopped: {e})"))
                            .unwrap_or_default()
                    ),
                    1.0,
                    run.ratio_at(gap),
                    Tolerance::Relative(0.10),
                ));
            }
        }
        Err(e) => v.push(Check::new(
            case,
            format!("free approach: run failed: {e}"),
            1.0,
            f64::NAN,
            Tolerance::Relative(0.10),
        )),
    }
    v
}

/// Every coupled case.
pub fn all() -> Vec<Check> {
    let mut v = d1_settling();
    v.extend(d2_shear());
    v.extend(rods::d3_jeffery());
    v.extend(rods::d4_bending());
    v.extend(d5_lubrication());
    v.extend(d6_wall_shear());
    v.extend(d7_clog());
    v
}
