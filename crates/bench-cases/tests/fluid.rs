//! Smoke tests of the bench cases (`bench_cases::fluid`) at tiny sizes, asserting physics
//! (never speed): the cavity's mass conservation, symmetry, flow structure and continuity;
//! the OpenFOAM field and log readers and the profile comparison used against icoFoam; the
//! microchannel's flow rate
//! against the series solution (REFERENCES.md C1) and its steps to steady state.

use bench_cases::fluid::{
    BenchError, CAVITY_LENGTH, CavityConfig, ChannelDrive, LID_SPEED, MicrochannelConfig,
    PoreConfig, centreline_profiles, compare_profiles, microchannel_checks,
    parse_foam_vector_field, parse_icofoam_log, pore_solver, run_cavity3d, run_microchannel,
};
use glam::DVec3;
use validation::{Check, Tolerance, assert_checks};

/// icoFoam's continuity error ("time step continuity errors : sum local") after step 100 of
/// the anchor cavity (`anchors/openfoam/cavity3d`, PCG tolerance 1e-6), OpenFOAM v1912.
const ICOFOAM_CONTINUITY_ERROR: f64 = 3.93e-10;

#[test]
fn cavity_conserves_mass_and_symmetry() {
    // 32³, 20 steps of 1 ms of the anchor cavity.
    let cfg = CavityConfig {
        n: 32,
        steps: 20,
        ..CavityConfig::anchor()
    };
    let (s, fig) = run_cavity3d(&cfg, 1).expect("cavity run");
    let case = "cavity3d 32³, t = 20 ms";
    let n = cfg.n;
    let h = CAVITY_LENGTH / n as f64;
    // The box is closed: the net flow rate through every interior plane x = i h vanishes.
    let q_max = (1..n)
        .map(|i| s.flow_rate(0, i as f64 * h).expect("flow rate").abs())
        .fold(0.0, f64::max);
    let q_lid = LID_SPEED * CAVITY_LENGTH * CAVITY_LENGTH;
    let cells = s.cell_velocities();
    // Mirror symmetry about z = L/2: u(i, j, k) = u(i, j, n−1−k), w antisymmetric.
    let mut asym: f64 = 0.0;
    for k in 0..n {
        for j in 0..n {
            for i in 0..n {
                let a = cells[i + n * (j + n * k)];
                let b = cells[i + n * (j + n * (n - 1 - k))];
                asym = asym
                    .max((a.x - b.x).abs())
                    .max((a.y - b.y).abs())
                    .max((a.z + b.z).abs());
            }
        }
    }
    // The lid drags the top layer forward (0 < u < U below the lid: maximum principle of
    // the viscous-dominated flow, Re = 10) and mass conservation drives a return flow.
    let prof = centreline_profiles(&cells, n, CAVITY_LENGTH);
    let u_top = prof.u[n - 1];
    let u_min = prof.u.iter().cloned().fold(f64::INFINITY, f64::min);
    assert_checks(&[
        Check::new(
            case,
            "max |Q(x)| / (U L²) through interior planes x = i h",
            0.0,
            q_max / q_lid,
            Tolerance::Absolute(1e-9),
        ),
        Check::new(
            case,
            "max mirror asymmetry about z = L/2 / U",
            0.0,
            asym / LID_SPEED,
            Tolerance::Absolute(1e-6),
        ),
        Check::new(
            case,
            "u / U in the top cell row on x = z = L/2, > 0",
            0.0,
            u_top / LID_SPEED,
            Tolerance::AtLeast,
        ),
        Check::new(
            case,
            "u / U in the top cell row on x = z = L/2, < 1",
            1.0,
            u_top / LID_SPEED,
            Tolerance::AtMost,
        ),
        Check::new(
            case,
            "min u / U on x = z = L/2 (return flow), < 0",
            0.0,
            u_min / LID_SPEED,
            Tolerance::AtMost,
        ),
        Check::new(
            case,
            "continuity error Δt⟨|∇·u|⟩ ≤ icoFoam's on the anchor",
            ICOFOAM_CONTINUITY_ERROR,
            fig.continuity_error,
            Tolerance::AtMost,
        ),
        Check::new(
            case,
            "pressure solve final relative residual ≤ tolerance",
            cfg.solvers.pressure_tolerance,
            fig.pressure_residual_max,
            Tolerance::AtMost,
        ),
        // Fields alone (u, v, w and p in f64) take 32 bytes per cell.
        Check::new(
            case,
            "reported memory per cell ≥ the four f64 fields (B)",
            32.0,
            fig.bytes_per_cell,
            Tolerance::AtLeast,
        ),
    ]);
}

#[test]
fn cavity_is_thread_count_independent() {
    let cfg = CavityConfig {
        n: 24,
        steps: 3,
        ..CavityConfig::anchor()
    };
    let (s1, _) = run_cavity3d(&cfg, 1).expect("1 thread");
    let (s2, f2) = run_cavity3d(&cfg, 2).expect("2 threads");
    assert_eq!(f2.threads, 2);
    let d = s1
        .cell_velocities()
        .iter()
        .zip(s2.cell_velocities())
        .map(|(a, b)| (*a - b).abs().max_element())
        .fold(0.0, f64::max);
    assert_checks(&[Check::new(
        "cavity3d 24³, 3 steps",
        "max |u(1 thread) − u(2 threads)| (m/s)",
        0.0,
        d,
        Tolerance::Absolute(0.0),
    )]);
}

/// An OpenFOAM ascii volVectorField with the given internal field.
fn foam_text(cells: &[DVec3]) -> String {
    let mut t = String::from(
        "FoamFile\n{\n    version     2.0;\n    format      ascii;\n    class       volVectorField;\n    location    \"0.1\";\n    object      U;\n}\n\ndimensions      [0 1 -1 0 0 0 0];\n\ninternalField   nonuniform List<vector> \n",
    );
    t.push_str(&format!("{}\n(\n", cells.len()));
    for c in cells {
        t.push_str(&format!("({} {} {})\n", c.x, c.y, c.z));
    }
    t.push_str(")\n;\n\nboundaryField\n{\n    movingWall\n    {\n        type            fixedValue;\n        value           uniform (1 0 0);\n    }\n}\n");
    t
}

#[test]
fn foam_reader_and_profile_comparison() {
    let n = 6;
    let l = 0.3;
    let h = l / n as f64;
    // u = f(y), v = g(x): centreline profiles reproduce f and g at the cell centres.
    let f = |y: f64| y * y - 0.1;
    let g = |x: f64| (3.0 * x).sin();
    let mut cells = Vec::new();
    for k in 0..n {
        for j in 0..n {
            for i in 0..n {
                let x = (i as f64 + 0.5) * h;
                let y = (j as f64 + 0.5) * h;
                cells.push(DVec3::new(f(y), g(x), 1e-3 * k as f64));
            }
        }
    }
    let text = foam_text(&cells);
    let parsed = parse_foam_vector_field(&text, n * n * n, "<test>").expect("parse");
    assert_eq!(parsed, cells);
    let p = centreline_profiles(&parsed, n, l);
    let mut checks = Vec::new();
    for m in 0..n {
        let c = (m as f64 + 0.5) * h;
        checks.push(Check::new(
            "OpenFOAM reader + centreline",
            format!("u at y = {c:.3}"),
            f(c),
            p.u[m],
            Tolerance::Absolute(1e-12),
        ));
        checks.push(Check::new(
            "OpenFOAM reader + centreline",
            format!("v at x = {c:.3}"),
            g(c),
            p.v[m],
            Tolerance::Absolute(1e-12),
        ));
    }
    // Identical fields agree; a 0.08 U spike in one of the four cells around the vertical
    // centreline moves that profile point by 0.02 U and must fail the 1 % check.
    let same = compare_profiles("identical", &p, &p, 1.0);
    assert!(
        same.iter().all(|c| c.pass() && c.measured == 0.0),
        "{same:?}"
    );
    let mut spiked = parsed.clone();
    spiked[n / 2 + n * (2 + n * (n / 2))].x += 0.08;
    let q = centreline_profiles(&spiked, n, l);
    let cmp = compare_profiles("spiked", &q, &p, 1.0);
    checks.push(Check::new(
        "profile comparison",
        "max |Δu| / U of a 0.08 U single-cell spike",
        0.02,
        cmp[0].measured,
        Tolerance::Absolute(1e-12),
    ));
    assert_checks(&checks);
    assert!(!cmp[0].pass() && cmp[1].pass(), "{cmp:?}");

    // `uniform` fields expand; wrong sizes and malformed entries are typed errors.
    let u = parse_foam_vector_field("internalField   uniform (0 0 1);", 5, "<u>").expect("uniform");
    assert_eq!(u, vec![DVec3::Z; 5]);
    match parse_foam_vector_field(&text, 7, "<wrong size>") {
        Err(BenchError::FoamFile { path, reason }) => {
            assert_eq!(path, "<wrong size>");
            assert!(reason.contains("216") && reason.contains('7'), "{reason}");
        }
        other => panic!("expected a size error, got {other:?}"),
    }
    let bad = text.replacen(&format!("({} ", cells[0].x), "(zero ", 1);
    assert_ne!(bad, text);
    assert!(matches!(
        parse_foam_vector_field(&bad, n * n * n, "<bad>"),
        Err(BenchError::FoamFile { .. })
    ));
    assert!(matches!(
        parse_foam_vector_field("nothing here", 1, "<none>"),
        Err(BenchError::FoamFile { .. })
    ));
}

/// Two steps of the anchor's `log.icoFoam` (OpenFOAM v1912), verbatim.
const ICOFOAM_LOG: &str = "\
Time = 0.001

Courant Number mean: 0 max: 0
smoothSolver:  Solving for Ux, Initial residual = 1, Final residual = 9.49738e-06, No Iterations 52
smoothSolver:  Solving for Uy, Initial residual = 0, Final residual = 0, No Iterations 0
smoothSolver:  Solving for Uz, Initial residual = 0, Final residual = 0, No Iterations 0
DICPCG:  Solving for p, Initial residual = 1, Final residual = 0.0417419, No Iterations 52
time step continuity errors : sum local = 2.49786e-05, global = -5.12852e-22, cumulative = -5.12852e-22
DICPCG:  Solving for p, Initial residual = 0.719088, Final residual = 8.71357e-07, No Iterations 177
time step continuity errors : sum local = 7.18004e-10, global = 1.14675e-21, cumulative = 6.33893e-22
ExecutionTime = 2.34 s  ClockTime = 2 s

Time = 0.002

Courant Number mean: 0.0359016 max: 0.461303
smoothSolver:  Solving for Ux, Initial residual = 0.155718, Final residual = 9.0377e-06, No Iterations 54
smoothSolver:  Solving for Uy, Initial residual = 0.347371, Final residual = 8.61528e-06, No Iterations 60
smoothSolver:  Solving for Uz, Initial residual = 0.975771, Final residual = 9.37017e-06, No Iterations 62
DICPCG:  Solving for p, Initial residual = 0.68917, Final residual = 0.0288854, No Iterations 49
time step continuity errors : sum local = 2.87406e-05, global = 3.8114e-20, cumulative = 3.87479e-20
DICPCG:  Solving for p, Initial residual = 0.607641, Final residual = 8.89972e-07, No Iterations 175
time step continuity errors : sum local = 8.82285e-10, global = -2.25951e-20, cumulative = 1.61528e-20
ExecutionTime = 4.47 s  ClockTime = 4 s

End
";

#[test]
fn icofoam_log_parser() {
    let log = parse_icofoam_log(ICOFOAM_LOG, "<log>").expect("parse");
    assert_eq!(log.steps, 2);
    assert_checks(&[
        Check::new(
            "icoFoam log",
            "CPU time (s)",
            4.47,
            log.cpu_seconds,
            Tolerance::Absolute(0.0),
        ),
        Check::new(
            "icoFoam log",
            "clock time (s)",
            4.0,
            log.clock_seconds,
            Tolerance::Absolute(0.0),
        ),
        Check::new(
            "icoFoam log",
            "p iterations per step",
            (52.0 + 177.0 + 49.0 + 175.0) / 2.0,
            log.pressure_iterations,
            Tolerance::Absolute(0.0),
        ),
        Check::new(
            "icoFoam log",
            "U iterations per step",
            (52.0 + 54.0 + 60.0 + 62.0) / 2.0,
            log.velocity_iterations,
            Tolerance::Absolute(0.0),
        ),
        Check::new(
            "icoFoam log",
            "last continuity error",
            8.82285e-10,
            log.continuity_error,
            Tolerance::Absolute(0.0),
        ),
    ]);
    assert!(matches!(
        parse_icofoam_log("Time = 0.1\n", "<no cpu>"),
        Err(BenchError::FoamFile { .. })
    ));
}

#[test]
fn microchannel_reaches_series_flow_rate_in_a_few_large_steps() {
    // 20 cells across the 20 µm height (h = 1 µm; the error is second order, ≈ 0.6 % here,
    // 0.16 % at the issue's 40 cells), both drives.
    for drive in [ChannelDrive::PressureDrop, ChannelDrive::BodyForce] {
        let cfg = MicrochannelConfig {
            spacing: 1e-6,
            length: match drive {
                ChannelDrive::PressureDrop => 10e-6,
                ChannelDrive::BodyForce => 1e-6,
            },
            drive,
            ..MicrochannelConfig::issue()
        };
        let f = run_microchannel(&cfg, 1).expect("microchannel");
        // A flow rate steady to 1e-4 needs the slowest duct mode, decaying as exp(−t/τ₁),
        // τ₁ = 1/(π²ν(H⁻² + W⁻²)), to have decayed by 1e-4 in simulated time.
        let tau1 = 1.0
            / (std::f64::consts::PI.powi(2) * cfg.nu * (cfg.height.powi(-2) + cfg.width.powi(-2)));
        assert!(
            f.simulated_time >= (1e4f64).ln() * tau1,
            "steady state claimed at t = {:e} s before ln(1e4) τ₁ = {:e} s: {f:?}",
            f.simulated_time,
            (1e4f64).ln() * tau1
        );
        assert_checks(&microchannel_checks(
            &format!("microchannel 20 cells across, {drive:?}"),
            &f,
            20,
        ));
    }
}

#[test]
fn pore_channel_conserves_mass_and_drags_the_rod() {
    // The pore case at h = 1 µm (60 × 20 × 20 cells), with the six-sphere rod moving: after
    // the projection the flow rate is the same through the inlet, the throat and the outlet
    // (incompressibility, to the pressure tolerance), the flow goes downstream, and the rod,
    // slower than the fluid around it, is dragged downstream (F_x > 0).
    let mut cfg = PoreConfig::issue(6);
    cfg.spacing = 1e-6;
    let mut s = pore_solver(&cfg).expect("pore solver");
    let mut t = 0.0;
    for _ in 0..8 {
        t += s.advance_adaptive(&cfg.spheres_at(t)).expect("step");
    }
    let ch = cfg.channel;
    let q: Vec<f64> = [0.0, 0.25 * ch.length, ch.throat_x, ch.length]
        .iter()
        .map(|&x| s.flow_rate(0, x).expect("flow rate"))
        .collect();
    let case = "pore channel h = 1 µm, 8 steps, 6 moving spheres";
    let mut checks: Vec<Check> = q[1..]
        .iter()
        .map(|&qi| {
            Check::new(
                case,
                "flow rate through a plane / through the inlet",
                1.0,
                qi / q[0],
                Tolerance::Absolute(1e-6),
            )
        })
        .collect();
    checks.push(Check::new(
        case,
        "inlet flow rate (m³/s), downstream",
        0.0,
        q[0],
        Tolerance::AtLeast,
    ));
    let fx: f64 = s.loads().iter().map(|l| l.force.x).sum();
    checks.push(Check::new(
        case,
        "sum of sphere drag F_x (N), downstream",
        0.0,
        fx,
        Tolerance::AtLeast,
    ));
    assert_checks(&checks);
}
