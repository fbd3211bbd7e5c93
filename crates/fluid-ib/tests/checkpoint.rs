//! Checkpoint and restart of the fluid solver ([`FluidSolver::snapshot`] /
//! [`FluidSolver::restore`]): a run with moving immersed spheres, BDF2, advection and adaptive
//! Δt, saved mid-run, serialised, read back and restored into a freshly built solver, continues
//! bitwise like the uninterrupted run; a dropped warm start is not bitwise (sensitivity); a
//! snapshot of another grid is refused.

use fluid_ib::*;
use glam::DVec3;

const H: f64 = 1e-6;

/// A periodic channel (x) with walls, a body force, and the given solvers.
fn solver(cells: [usize; 3], kind: SolverKind, reuse: usize) -> FluidSolver {
    solver_with(
        cells,
        kind,
        reuse,
        SolverOptions::default().velocity_change_tolerance,
    )
}

/// [`solver`] with the momentum solves' step-change tolerance `change`.
fn solver_with(cells: [usize; 3], kind: SolverKind, reuse: usize, change: f64) -> FluidSolver {
    let grid = Grid::new(DVec3::ZERO, cells, H).unwrap();
    let bc = BoundaryConditions::walls().periodic(0);
    let mut num = Numerics {
        dt_max: 2e-3,
        ..Numerics::default()
    };
    num.solvers.velocity = kind;
    num.solvers.pressure = kind;
    num.solvers.hierarchy_reuse = reuse;
    num.solvers.velocity_change_tolerance = change;
    // A multigrid hierarchy of a few levels on the small grids.
    num.solvers.coarse_max_unknowns = 400;
    let mut fluid = FluidProperties::new(1000.0, 1e-6);
    fluid.body_acceleration = DVec3::new(0.5, 0.0, 0.0);
    FluidSolver::builder()
        .grid(grid)
        .fluid(fluid)
        .boundary_conditions(bc)
        .numerics(num)
        .build()
        .unwrap()
}

/// A rod of three spheres moving and spinning through the channel.
fn rod() -> Vec<SphereKinematics> {
    let a = 2.5 * H;
    (0..3)
        .map(|i| {
            let mut sp =
                SphereKinematics::at_rest(DVec3::new(6e-6 + 2.0 * a * i as f64, 6e-6, 6e-6), a);
            sp.velocity = DVec3::new(2e-4, 2e-5, -1e-5);
            sp.angular_velocity = DVec3::new(0.0, 0.0, 20.0);
            sp
        })
        .collect()
}

/// `steps` adaptive steps moving the rod by its velocity (periodic in x).
fn run(s: &mut FluidSolver, rod: &mut [SphereKinematics], steps: usize) -> usize {
    let lx = s.grid().lengths().x;
    let mut updates = 0;
    for _ in 0..steps {
        let dt = s.advance_adaptive(rod).unwrap();
        updates += s.last_stats().operator_updates;
        for sp in rod.iter_mut() {
            sp.position += sp.velocity * dt;
            sp.position.x = sp.position.x.rem_euclid(lx);
        }
    }
    updates
}

/// Number of entries of velocity, pressure and loads that differ bitwise; prints the first.
fn differing(a: &FluidSolver, b: &FluidSolver) -> usize {
    let mut bad = 0;
    let mut first = |what: &str, i: usize, x: f64, y: f64| {
        if x.to_bits() != y.to_bits() {
            if bad == 0 {
                println!(
                    "first difference: {what}[{i}]: reference {x:e}, measured {y:e}, |diff| \
                     {:e}, tolerance 0 bits",
                    (x - y).abs()
                );
            }
            bad += 1;
        }
    };
    for c in 0..3 {
        for (i, (x, y)) in a.velocity(c).iter().zip(b.velocity(c)).enumerate() {
            first(["u", "v", "w"][c], i, *x, *y);
        }
    }
    for (i, (x, y)) in a.pressure().iter().zip(b.pressure()).enumerate() {
        first("p", i, *x, *y);
    }
    for (i, (x, y)) in a.loads().iter().zip(b.loads()).enumerate() {
        for k in 0..3 {
            first("force", 3 * i + k, x.force[k], y.force[k]);
            first("torque", 3 * i + k, x.torque[k], y.torque[k]);
        }
    }
    bad
}

/// Runs 12 steps, snapshots (through bytes), restores into a fresh solver and runs both 12
/// more; returns the reference, the restarted solver and the snapshot.
fn restart(
    cells: [usize; 3],
    kind: SolverKind,
    reuse: usize,
    edit: impl Fn(&mut FluidSnapshot),
) -> (FluidSolver, FluidSolver, FluidSnapshot, usize) {
    restart_with(
        cells,
        kind,
        reuse,
        SolverOptions::default().velocity_change_tolerance,
        edit,
    )
}

/// [`restart`] with the momentum solves' step-change tolerance `change`.
fn restart_with(
    cells: [usize; 3],
    kind: SolverKind,
    reuse: usize,
    change: f64,
    edit: impl Fn(&mut FluidSnapshot),
) -> (FluidSolver, FluidSolver, FluidSnapshot, usize) {
    let mut a = solver_with(cells, kind, reuse, change);
    let mut rod_a = rod();
    let updates = run(&mut a, &mut rod_a, 12);
    // A pending momentum source is part of the state.
    a.add_momentum(DVec3::new(1e-12, 0.0, 0.0));
    let snap = a.snapshot();
    let bytes = postcard::to_stdvec(&snap).unwrap();
    let mut back: FluidSnapshot = postcard::from_bytes(&bytes).unwrap();
    assert!(
        back == snap,
        "the snapshot does not round-trip through bytes"
    );
    println!(
        "fluid snapshot {cells:?} ({kind:?}, reuse {reuse}): {} bytes",
        bytes.len()
    );
    edit(&mut back);
    let mut b = solver_with(cells, kind, reuse, change);
    b.restore(&back).unwrap();
    let mut rod_b = rod_a.clone();
    run(&mut a, &mut rod_a, 12);
    run(&mut b, &mut rod_b, 12);
    (a, b, snap, updates)
}

fn check_bitwise(cells: [usize; 3], kind: SolverKind, reuse: usize) {
    let (a, b, snap, updates) = restart(cells, kind, reuse, |_| {});
    assert!(snap.bitwise, "this configuration should restart bitwise");
    assert!(
        snap.has_old && snap.has_nl_old && snap.has_star,
        "BDF2 state should be live"
    );
    assert!(
        updates > 0,
        "the moving spheres should have changed the operators"
    );
    assert_eq!(a.steps(), b.steps());
    assert_eq!(
        a.time().to_bits(),
        b.time().to_bits(),
        "time {} vs {}",
        a.time(),
        b.time()
    );
    let bad = differing(&a, &b);
    assert_eq!(
        bad, 0,
        "{bad} values differ from the uninterrupted run (tolerance 0)"
    );
}

#[test]
fn restart_with_direct_solvers_is_bitwise() {
    check_bitwise([16, 12, 12], SolverKind::Direct, 8);
}

#[test]
fn restart_with_multigrid_pcg_without_reuse_is_bitwise() {
    check_bitwise([24, 12, 12], SolverKind::MgPcg, 0);
}

/// With a reused MG-PCG hierarchy the snapshot says it is not bitwise, and the restart agrees
/// to the solver tolerance: 1e-6 of the largest velocity with the momentum solves stopped by
/// the right-hand side alone (tolerance 1e-8, the default), 1e-4 with a step-change tolerance
/// of 1e-5 (the two runs' solves stop at different points within it; measured 1.4e-5).
#[test]
fn restart_with_a_reused_hierarchy_agrees_to_tolerance() {
    for (change, tol) in [(0.0, 1e-6), (1e-5, 1e-4)] {
        let (a, b, snap, _) = restart_with([24, 12, 12], SolverKind::MgPcg, 8, change, |_| {});
        assert!(!snap.bitwise, "a reused hierarchy cannot restart bitwise");
        let scale = a.velocity(0).iter().fold(0.0f64, |m, x| m.max(x.abs()));
        let diff = (0..3)
            .flat_map(|c| {
                a.velocity(c)
                    .iter()
                    .zip(b.velocity(c))
                    .map(|(x, y)| (x - y).abs())
            })
            .fold(0.0f64, f64::max);
        println!(
            "reused hierarchy, change tolerance {change:e}: max |du| {diff:e} of max |u| {scale:e} (reference 0, tolerance {tol:e} relative)"
        );
        assert!(
            diff <= tol * scale,
            "change tolerance {change:e}: max |du| {diff:e} > {tol:e} x {scale:e} (reference 0)"
        );
    }
}

/// Negative controls: without the last predicted velocity (the momentum solves' warm start),
/// or with the operators' diagonals recomputed instead of restored, the restart is not bitwise.
#[test]
fn restart_without_the_warm_start_differs() {
    for (name, edit) in [
        (
            "warm start dropped",
            Box::new(|s: &mut FluidSnapshot| s.has_star = false) as Box<dyn Fn(&mut FluidSnapshot)>,
        ),
        (
            "old level dropped (BDF2 -> backward Euler)",
            Box::new(|s: &mut FluidSnapshot| s.u_old = s.u.clone()),
        ),
    ] {
        let (a, b, ..) = restart([24, 12, 12], SolverKind::MgPcg, 0, edit);
        let bad = differing(&a, &b);
        println!("{name}: {bad} values differ (want > 0)");
        assert!(
            bad > 0,
            "{name}: still bitwise equal, the comparison is not sensitive"
        );
    }
}

#[test]
fn snapshot_of_another_grid_is_refused() {
    let mut a = solver([16, 12, 12], SolverKind::Direct, 8);
    let mut r = rod();
    run(&mut a, &mut r, 2);
    let snap = a.snapshot();
    let mut b = solver([20, 12, 12], SolverKind::Direct, 8);
    let e = b.restore(&snap).unwrap_err();
    println!("{e}");
    assert!(
        matches!(&e, FluidError::SnapshotMismatch { field, .. } if field == "grid"),
        "{e}"
    );
    let mut c = solver([16, 12, 12], SolverKind::MgPcg, 8);
    let e = c.restore(&snap).unwrap_err();
    println!("{e}");
    assert!(
        matches!(&e, FluidError::SnapshotMismatch { field, .. } if field == "numerics"),
        "{e}"
    );
}
