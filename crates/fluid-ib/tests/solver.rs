//! Solver properties: projection exactness, solver agreement, determinism, typed errors.

use fluid_ib::*;
use geometry::{FreeSide, Shape};
use glam::DVec3;
use proptest::prelude::*;

/// Deterministic pseudo-random value in [-1, 1] from a position and a seed.
fn noise(x: DVec3, seed: u64, c: u64) -> f64 {
    let mut v = seed ^ c.wrapping_mul(0x9E37_79B9_7F4A_7C15);
    for a in [x.x, x.y, x.z] {
        v ^= a.to_bits().wrapping_mul(0xBF58_476D_1CE4_E5B9);
        v = (v ^ (v >> 31)).wrapping_mul(0x94D0_49BB_1331_11EB);
    }
    (v >> 11) as f64 / (1u64 << 52) as f64 - 1.0
}

fn bc_from(code: u8, axis: usize) -> (FaceBc, FaceBc) {
    let _ = axis;
    match code % 4 {
        0 => (FaceBc::Periodic, FaceBc::Periodic),
        1 => (FaceBc::NoSlip, FaceBc::NoSlip),
        2 => (FaceBc::NoSlip, FaceBc::Pressure { pressure: 0.0 }),
        _ => (
            FaceBc::MovingWall {
                velocity: DVec3::ZERO,
            },
            FaceBc::Pressure { pressure: 1.0 },
        ),
    }
}

/// Velocity scale (m/s) and cell size (m) of [`projected_block_case`].
const CASE_U0: f64 = 1e-3;
const CASE_H: f64 = 1e-6;

/// Projects a random field (`noise`, amplitude [`CASE_U0`]) on a grid of `dims` cells of
/// [`CASE_H`] with the box conditions `codes` (see `bc_from`) and a solid block at fractional
/// centre `block` with half size `size` · L; returns max |∇·u| before and after.
fn projected_block_case(
    dims: [usize; 3],
    codes: [u8; 3],
    block: [f64; 3],
    size: f64,
    seed: u64,
    use_mg: bool,
) -> fluid_ib::Result<(f64, f64)> {
    let grid = Grid::new(DVec3::ZERO, dims, CASE_H).unwrap();
    let mut bc = BoundaryConditions::walls();
    for (a, &cd) in codes.iter().enumerate() {
        let (lo, hi) = bc_from(cd, a);
        bc = bc
            .with(BoxFace::of(a, false), lo)
            .with(BoxFace::of(a, true), hi);
    }
    let l = grid.lengths();
    let centre = DVec3::new(block[0] * l.x, block[1] * l.y, block[2] * l.z);
    let half = size * l;
    let solid = Shape::Box {
        min: centre - half,
        max: centre + half,
        free: FreeSide::Outside,
    };
    let mut num = Numerics::default();
    let kind = if use_mg {
        SolverKind::MgPcg
    } else {
        SolverKind::Direct
    };
    num.solvers.pressure = kind;
    num.solvers.velocity = kind;
    num.solvers.pressure_tolerance = 1e-13;
    num.solvers.coarse_max_unknowns = 16;
    let mut s = FluidSolver::builder()
        .grid(grid)
        .fluid(FluidProperties::new(1000.0, 1e-6))
        .boundary_conditions(bc)
        .walls(solid)
        .numerics(num)
        .build()
        .unwrap();
    s.set_velocity(|x| {
        DVec3::new(noise(x, seed, 0), noise(x, seed, 1), noise(x, seed, 2)) * CASE_U0
    });
    let before = s.max_divergence();
    s.project()?;
    Ok((before, s.max_divergence()))
}

proptest! {
    // A fixed seed: the random cases are the same in every run (a random seed found the
    // MG-PCG stall on sealed fluid pockets, fixed since; `mg_pcg_disconnected_pockets` keeps
    // the case it shrank to).
    #![proptest_config(ProptestConfig {
        cases: 24,
        rng_seed: proptest::test_runner::RngSeed::Fixed(0x0005_EED0_FF1D),
        .. ProptestConfig::default()
    })]

    /// After `project`, max |∇·u| < 1e-10 U/h for random fields, box conditions, a random
    /// solid block from the shared geometry, and both solver families.
    #[test]
    fn projection_is_divergence_free(
        nx in 3usize..10, ny in 3usize..10, nz in 1usize..8,
        codes in proptest::array::uniform3(0u8..4),
        block in proptest::array::uniform3(0.2f64..0.8),
        size in 0.1f64..0.35,
        seed in any::<u64>(),
        use_mg in any::<bool>(),
    ) {
        let (before, after) =
            projected_block_case([nx, ny, nz], codes, block, size, seed, use_mg).unwrap();
        let (u0, h) = (CASE_U0, CASE_H);
        prop_assert!(before > 1e-3 * u0 / h, "random field should not be divergence-free: {before:e}");
        prop_assert!(after < 1e-10 * u0 / h, "max |div u| = {after:e} ≥ 1e-10 U/h = {:e}", 1e-10 * u0 / h);
    }
}

/// Regression (fixed defect): on this 3×3×2 grid, periodic in x, a solid block leaves three
/// sealed fluid pockets (two of two cells joined only across the periodic seam, one of
/// twelve); with coarse_max_unknowns = 16 MG-preconditioned CG used to stall at a relative
/// residual ≈ 8e-6 after 200 iterations (tolerance 1e-13): aggregation merged the pockets on
/// the coarse level and red–black smoothing cannot reduce a seam pair's difference mode, so
/// the preconditioner was singular on the operator's range. Small pockets are now solved
/// directly. Checks max |∇·u| after the projection: reference 0, tolerance 1e-10 U/h (as
/// the direct solver). Found by a random proptest case; kept as the minimal input it shrank to.
#[test]
fn mg_pcg_disconnected_pockets() {
    let (_, after) = projected_block_case(
        [3, 3, 2],
        [0, 1, 1],
        [0.4959032341404693, 0.4101010255995665, 0.2],
        0.34015211524703465,
        18648251961058876,
        true,
    )
    .unwrap();
    assert_divergence_free(after);
}

/// Asserts a projected field's max |∇·u| (`after`) is below 1e-10 U/h (reference 0).
fn assert_divergence_free(after: f64) {
    let (u0, h) = (CASE_U0, CASE_H);
    println!(
        "max |div u| = {after:e} (reference 0), tolerance 1e-10 U/h = {:e}",
        1e-10 * u0 / h
    );
    assert!(
        after < 1e-10 * u0 / h,
        "max |div u| = {after:e} (reference 0), tolerance 1e-10 U/h = {:e}",
        1e-10 * u0 / h
    );
}

/// Regression (fixed defect): on this 6×4×4 grid (no-slip/pressure in x, walls in y,
/// periodic z) the recursive CG residual reached the tolerance 1e-13 after 8 iterations
/// while the true one was 1.0003e-13 (drift at round-off), and the solve failed; MG-PCG now
/// restarts from the true residual. Found by a 5000-case proptest run with another seed.
/// Checks max |∇·u| after the projection: reference 0, tolerance 1e-10 U/h.
#[test]
fn mg_pcg_restarts_on_residual_drift() {
    let (_, after) = projected_block_case(
        [6, 4, 4],
        [2, 1, 0],
        [0.3439239678119549, 0.4116133028679107, 0.2],
        0.3257241153891487,
        7838201558831083465,
        true,
    )
    .unwrap();
    assert_divergence_free(after);
}

/// Sets positive pseudo-random weights in [0.5, 1.5] (`noise(·, seed, comp)`) on every link
/// between active cells of `a` (cut-cell-like) and returns each cell's sum of its link
/// weights (the diagonal before closures).
fn random_links(
    a: &mut fluid_ib::stencil::Stencil,
    d: fluid_ib::grid::Dims,
    seed: u64,
    comp: u64,
) -> Vec<f64> {
    let n = d.len();
    let mut sum = vec![0.0; n];
    for i in 0..n {
        if !a.active[i] {
            continue;
        }
        for c in 0..3 {
            if let Some(o) = d.neighbour(d.ijk(i), c, true) {
                let j = d.idx(o[0], o[1], o[2]);
                if j != i && a.active[j] {
                    let p = DVec3::new(i as f64, j as f64, c as f64);
                    let wl = 1.0 + 0.5 * noise(p, seed, comp);
                    a.w[c][i] = wl;
                    sum[i] += wl;
                    sum[j] += wl;
                }
            }
        }
    }
    sum
}

/// Diagonal `sum` on active cells, 1 on inactive ones, then finalised.
fn finish_operator(mut a: fluid_ib::stencil::Stencil, sum: &[f64]) -> fluid_ib::stencil::Stencil {
    for ((dg, &act), &s) in a.diag.iter_mut().zip(&a.active).zip(sum) {
        *dg = if act { s } else { 1.0 };
    }
    a.finalize();
    a
}

/// Unit-weight-scaled 7-point Poisson operator on `dims` (periodic in x only) whose active
/// unknowns are the cells where `fluid(i, j, k)`; links carry positive pseudo-random weights
/// in [0.5, 1.5] (cut-cell-like); `closure` adds a Dirichlet closure (anchor) to one cell.
fn poisson_on(
    dims: [usize; 3],
    fluid: impl Fn(usize, usize, usize) -> bool,
    closure: Option<([usize; 3], f64)>,
) -> fluid_ib::stencil::Stencil {
    use fluid_ib::grid::Dims;
    let d = Dims {
        n: dims,
        periodic: [true, false, false],
    };
    let mut a = fluid_ib::stencil::Stencil::identity(d);
    let n = d.len();
    for i in 0..n {
        let [x, y, z] = d.ijk(i);
        a.active[i] = fluid(x, y, z);
    }
    let mut sum = random_links(&mut a, d, 7, 3);
    if let Some((c, v)) = closure {
        sum[d.idx(c[0], c[1], c[2])] += v;
    }
    finish_operator(a, &sum)
}

/// Six components on a 9×8×6 grid periodic in x: the main region (162 cells, floating),
/// sealed floating pockets of 24, 12, 2 and 2 cells (each two-cell pocket joined only across
/// the odd periodic seam, both aggregated into the same two coarse cells) and an anchored
/// 4-cell pocket. MG-PCG and stand-alone multigrid (with the four floating pockets solved
/// directly, coarse_max_unknowns = 64, and with the 24-cell one left in the hierarchy with
/// the main region and the anchored pocket, 16; also after `update` from the same box
/// without the solid) reach the
/// relative residual tolerance 1e-12 and agree with the direct solution per component up to
/// its constant: reference 0, max |Δx| / max |x| ≤ 1e-9.
#[test]
fn sealed_pockets_match_direct() {
    use ::validation::{Check, Tolerance, assert_checks};
    use fluid_ib::linsolve::make_solver;
    use fluid_ib::stencil::Nullspace;
    let fluid = |i: usize, j: usize, k: usize| -> bool {
        let main = j >= 5;
        // Two pockets joined only across the seam, aggregated into the same coarse cells.
        let seam_pairs = (i == 0 || i == 8) && ((j == 1 && k == 1) || (j == 0 && k == 0));
        let b12 = (2..5).contains(&i) && j < 2 && k < 2;
        let c24 = (2..6).contains(&i) && j < 3 && (3..5).contains(&k);
        let d4 = (6..8).contains(&i) && j < 2 && k == 5;
        main || seam_pairs || b12 || c24 || d4
    };
    let a = poisson_on([9, 8, 6], fluid, Some(([6, 0, 5], 0.5)));
    let null = Nullspace::find(&a);
    let mut sizes = null.count.clone();
    sizes.sort_unstable();
    assert_eq!(
        sizes,
        vec![2, 2, 12, 24, 162],
        "floating components of the test operator"
    );
    let n = a.len();
    let b: Vec<f64> = (0..n)
        .map(|i| {
            if a.active[i] {
                noise(DVec3::new(i as f64, 0.5, 0.25), 11, 0)
            } else {
                0.0
            }
        })
        .collect();
    let tol = 1e-12;
    // The same box without the solid: the solvers are also built on it and then updated to
    // the sealed operator (links only vanish, as when a body moves in), as in a time step.
    let open = poisson_on([9, 8, 6], |_, _, _| true, Some(([6, 0, 5], 0.5)));
    let solve = |kind: SolverKind, coarse_max: usize, updated: bool| -> (Vec<f64>, SolveStats) {
        let opt = SolverOptions {
            coarse_max_unknowns: coarse_max,
            ..SolverOptions::default()
        };
        let mut s = if updated {
            let mut s = make_solver(kind, &open, &Nullspace::find(&open), &opt).unwrap();
            s.update(&a, &null).unwrap();
            s
        } else {
            make_solver(kind, &a, &null, &opt).unwrap()
        };
        let mut x = vec![0.0; n];
        let st = s.solve(&a, &b, &mut x, tol, 200, "pressure").unwrap();
        null.project(&mut x);
        (x, st)
    };
    let (x_ref, _) = solve(SolverKind::Direct, 64, false);
    let scale = x_ref.iter().fold(0.0f64, |m, v| m.max(v.abs()));
    assert!(scale > 0.0, "direct solution is zero");
    let mut checks = Vec::new();
    for (kind, coarse_max, updated) in [
        (SolverKind::MgPcg, 64, false),
        (SolverKind::MgPcg, 16, false),
        (SolverKind::MgPcg, 16, true),
        (SolverKind::Multigrid, 64, false),
        (SolverKind::Multigrid, 16, false),
        (SolverKind::Multigrid, 16, true),
    ] {
        let (x, st) = solve(kind, coarse_max, updated);
        let how = if updated {
            "updated from the open box"
        } else {
            "built"
        };
        let case = format!(
            "sealed pockets, {kind:?} {how}, coarse_max_unknowns {coarse_max}, {} iterations",
            st.iterations
        );
        let dx = x
            .iter()
            .zip(&x_ref)
            .map(|(p, q)| (p - q).abs())
            .fold(0.0, f64::max);
        checks.push(Check::new(
            case.clone(),
            "max |x − x_direct| / max |x_direct| (per-component constant removed)",
            0.0,
            dx / scale,
            Tolerance::Absolute(1e-9),
        ));
        checks.push(Check::new(
            case,
            "relative residual ‖b − Ax‖/‖b‖ (bound: tolerance)",
            tol,
            st.final_residual,
            Tolerance::AtMost,
        ));
    }
    assert_checks(&checks);
}

fn channel(solver: SolverKind) -> FluidSolver {
    channel_with(solver, |n| {
        n.solvers.velocity_tolerance = 1e-12;
        n.solvers.pressure_tolerance = 1e-12;
        // Tight solves: the right-hand side alone sets the momentum tolerance.
        n.solvers.velocity_change_tolerance = 0.0;
    })
}

/// [`channel`] with its numerics edited by `edit` (from the defaults, multigrid down to 64
/// unknowns).
fn channel_with(solver: SolverKind, edit: impl Fn(&mut Numerics)) -> FluidSolver {
    // A 3D channel with a pressure drop, a solid post from the geometry, advection on.
    let h = 1e-6;
    let grid = Grid::new(DVec3::ZERO, [24, 12, 8], h).unwrap();
    let bc = BoundaryConditions::walls()
        .with(BoxFace::XMin, FaceBc::Pressure { pressure: 2e-2 })
        .with(BoxFace::XMax, FaceBc::Pressure { pressure: 0.0 });
    let post = Shape::Cylinder {
        start: DVec3::new(10.3e-6, 5.7e-6, -1e-6),
        end: DVec3::new(10.3e-6, 5.7e-6, 9e-6),
        radius: 2.2e-6,
        free: FreeSide::Outside,
    };
    let mut num = Numerics::default();
    num.solvers.velocity = solver;
    num.solvers.pressure = solver;
    num.solvers.coarse_max_unknowns = 64;
    edit(&mut num);
    FluidSolver::builder()
        .grid(grid)
        .fluid(FluidProperties::new(1000.0, 1e-6))
        .boundary_conditions(bc)
        .walls(post)
        .numerics(num)
        .build()
        .unwrap()
}

/// Direct, multigrid-PCG and stand-alone multigrid give the same flow to solver tolerance.
#[test]
fn solvers_agree() {
    let mut runs = Vec::new();
    for kind in [SolverKind::Direct, SolverKind::MgPcg, SolverKind::Multigrid] {
        let mut s = channel(kind);
        for _ in 0..4 {
            s.advance(1e-4, &[]).unwrap();
        }
        runs.push((kind, s.velocity(0).to_vec(), s.flow_rate(0, 12e-6).unwrap()));
    }
    let (_, u0, q0) = &runs[0];
    let umax = u0.iter().fold(0.0f64, |m, v| m.max(v.abs()));
    assert!(umax > 0.0);
    for (kind, u, q) in &runs[1..] {
        let d = u
            .iter()
            .zip(u0)
            .map(|(a, b)| (a - b).abs())
            .fold(0.0, f64::max);
        assert!(
            d < 1e-8 * umax,
            "{kind:?}: max |Δu| = {d:e} vs direct (u_max {umax:e}); tolerance 1e-8 u_max"
        );
        assert!(
            ((q - q0) / q0).abs() < 1e-9,
            "{kind:?}: Q = {q:e} vs direct {q0:e}"
        );
    }
}

/// The momentum solves' step-change tolerance (`SolverOptions::velocity_change_tolerance`,
/// issue #13) on the channel with a post, driven from rest, multigrid-PCG at the default
/// tolerances: with 1e-5 the momentum solves take fewer iterations than with it
/// off (0), the transient velocity agrees with the tight run to 1e-4 of the largest velocity
/// (the accuracy the option trades), and the steady state (step 120) agrees to 1e-7 (the step's change
/// vanishes there, so the right-hand-side tolerance governs again).
#[test]
fn step_change_tolerance_saves_iterations_within_accuracy() {
    use ::validation::{Check, Tolerance, assert_checks};
    let run = |change: f64, steps: usize| {
        let mut s = channel_with(SolverKind::MgPcg, |n| {
            n.solvers.velocity_change_tolerance = change;
        });
        let mut its = 0;
        let mut early = Vec::new();
        for step in 0..steps {
            s.advance(1e-4, &[]).unwrap();
            its += s
                .last_stats()
                .velocity
                .iter()
                .map(|v| v.iterations)
                .sum::<usize>();
            if step == 2 {
                early = s.velocity(0).to_vec();
            }
        }
        (its, early, s.velocity(0).to_vec())
    };
    let steps = 120;
    let (its_tight, early_tight, end_tight) = run(0.0, steps);
    let (its, early, end) = run(1e-5, steps);
    let umax = end_tight.iter().fold(0.0f64, |m, v| m.max(v.abs()));
    let diff = |a: &[f64], b: &[f64]| {
        a.iter()
            .zip(b)
            .map(|(x, y)| (x - y).abs())
            .fold(0.0f64, f64::max)
    };
    let checks = vec![
        Check::new(
            "channel with post, 120 steps from rest",
            "momentum iterations with the change tolerance / without (bound: 0.9)",
            0.9,
            its as f64 / its_tight as f64,
            Tolerance::AtMost,
        ),
        Check::new(
            "channel with post, step 3 (transient)",
            "max |u − u_tight| / max |u|",
            0.0,
            diff(&early, &early_tight) / umax,
            Tolerance::Absolute(1e-4),
        ),
        Check::new(
            "channel with post, step 120 (steady)",
            "max |u − u_tight| / max |u|",
            0.0,
            diff(&end, &end_tight) / umax,
            Tolerance::Absolute(1e-7),
        ),
    ];
    println!("momentum iterations: {its} with the change tolerance, {its_tight} without");
    assert_checks(&checks);
}

/// Results are bitwise identical on 1 and 2 threads.
#[test]
fn deterministic_across_threads() {
    let run = |threads: usize| {
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build()
            .unwrap();
        pool.install(|| {
            let mut s = channel(SolverKind::MgPcg);
            for _ in 0..3 {
                s.advance(1e-4, &[]).unwrap();
            }
            (s.velocity(0).to_vec(), s.pressure().to_vec())
        })
    };
    let a = run(1);
    let b = run(2);
    assert!(
        a.0.iter()
            .zip(&b.0)
            .all(|(x, y)| x.to_bits() == y.to_bits()),
        "velocity differs between 1 and 2 threads"
    );
    assert!(
        a.1.iter()
            .zip(&b.1)
            .all(|(x, y)| x.to_bits() == y.to_bits()),
        "pressure differs between 1 and 2 threads"
    );
}

fn base_builder() -> FluidBuilder {
    FluidSolver::builder()
        .grid(Grid::new(DVec3::ZERO, [8, 8, 8], 1e-6).unwrap())
        .fluid(FluidProperties::new(1000.0, 1e-6))
}

#[test]
fn rejects_bad_spacing_and_fit() {
    for h in [0.0, -1.0, f64::NAN] {
        let e = Grid::new(DVec3::ZERO, [4, 4, 4], h).unwrap_err();
        assert!(
            matches!(
                e,
                FluidError::InvalidParameter {
                    field: "grid.spacing",
                    ..
                }
            ),
            "{e}"
        );
    }
    let e = Grid::fit(DVec3::ZERO, DVec3::new(1.0, 1.0, 1.05), 0.1).unwrap_err();
    assert!(
        matches!(e, FluidError::GridDoesNotFit { axis: "z", .. }),
        "{e}"
    );
    assert!(Grid::fit(DVec3::ZERO, DVec3::new(1.0, 2.0, 0.3), 0.1).is_ok());
    let e = Grid::new(DVec3::ZERO, [4, 0, 4], 1.0).unwrap_err();
    assert!(e.to_string().contains("grid.cells.y"), "{e}");
}

#[test]
fn rejects_inconsistent_bcs() {
    // Unpaired periodic face.
    let e = base_builder()
        .face(BoxFace::XMin, FaceBc::Periodic)
        .build()
        .err()
        .unwrap();
    assert!(
        matches!(e, FluidError::InconsistentBoundaryConditions { .. }),
        "{e}"
    );
    // All walls plus a flow-rate inflow: no outlet, mass cannot be conserved.
    let e = base_builder()
        .face(
            BoxFace::XMin,
            FaceBc::Inflow(InflowProfile::DuctFlowRate { flow_rate: 1e-15 }),
        )
        .build()
        .err()
        .unwrap();
    assert!(
        matches!(e, FluidError::InconsistentBoundaryConditions { .. }),
        "{e}"
    );
    // Moving wall with a normal component.
    let e = base_builder()
        .face(
            BoxFace::YMax,
            FaceBc::MovingWall {
                velocity: DVec3::new(1.0, 0.5, 0.0),
            },
        )
        .build()
        .err()
        .unwrap();
    assert!(e.to_string().contains("normal component"), "{e}");
    // Inflow balanced by an equal outflow is fine (no pressure face: pressure floats).
    let ok = base_builder()
        .face(
            BoxFace::XMin,
            FaceBc::Inflow(InflowProfile::Uniform { speed: 1e-3 }),
        )
        .face(
            BoxFace::XMax,
            FaceBc::Inflow(InflowProfile::Uniform { speed: -1e-3 }),
        )
        .build();
    assert!(ok.is_ok(), "{:?}", ok.err());
    // Missing fields.
    let e = FluidSolver::builder().build().err().unwrap();
    assert!(matches!(e, FluidError::Missing { field: "grid" }), "{e}");
    let e = base_builder()
        .fluid(FluidProperties::new(-1.0, 1e-6))
        .build()
        .err()
        .unwrap();
    assert!(e.to_string().contains("fluid.density"), "{e}");
}

#[test]
fn rejects_bad_spheres_and_steps() {
    let wall = Shape::Plane {
        point: DVec3::new(0.0, 2e-6, 0.0),
        normal: DVec3::Y,
    };
    let mut s = base_builder().walls(wall).build().unwrap();
    let c = DVec3::splat(4e-6);
    let ok = SphereKinematics::at_rest(c, 1.5e-6);
    assert!(s.advance(1e-3, &[ok]).is_ok());
    let e = s
        .advance(
            1e-3,
            &[SphereKinematics::at_rest(
                DVec3::new(4e-6, 4e-6, 7.5e-6),
                1.5e-6,
            )],
        )
        .unwrap_err();
    assert!(
        matches!(e, FluidError::SphereLeavesDomain { face: "z_max", .. }),
        "{e}"
    );
    let e = s
        .advance(
            1e-3,
            &[SphereKinematics::at_rest(
                DVec3::new(4e-6, 3e-6, 4e-6),
                1.5e-6,
            )],
        )
        .unwrap_err();
    assert!(matches!(e, FluidError::SphereOverlapsWall { .. }), "{e}");
    let e = s
        .advance(1e-3, &[SphereKinematics::at_rest(c, 0.5e-6)])
        .unwrap_err();
    assert!(
        matches!(
            e,
            FluidError::InvalidSphere {
                field: "radius",
                ..
            }
        ),
        "{e}"
    );
    let mut bad = ok;
    bad.velocity.x = f64::NAN;
    let e = s.advance(1e-3, &[bad]).unwrap_err();
    assert!(
        matches!(
            e,
            FluidError::InvalidSphere {
                field: "velocity",
                ..
            }
        ),
        "{e}"
    );
    for dt in [0.0, -1.0, f64::INFINITY] {
        assert!(s.advance(dt, &[]).is_err());
    }
    // A fast lid and a huge step violate the CFL limit (eq 10).
    let mut s = base_builder()
        .face(
            BoxFace::YMax,
            FaceBc::MovingWall {
                velocity: DVec3::new(1.0, 0.0, 0.0),
            },
        )
        .build()
        .unwrap();
    s.set_velocity(|_| DVec3::new(1.0, 0.0, 0.0));
    let e = s.advance(1.0, &[]).unwrap_err();
    assert!(matches!(e, FluidError::CflViolated { .. }), "{e}");
    let dt = s.stable_dt();
    assert!(dt > 0.0 && dt.is_finite());
    assert!(s.advance(dt, &[]).is_ok());
    for c in 0..3 {
        assert!(s.velocity(c).iter().all(|v| v.is_finite()));
    }
}

#[test]
fn reports_non_convergence() {
    let mut num = Numerics::default();
    num.solvers.pressure = SolverKind::Multigrid;
    num.solvers.velocity = SolverKind::Multigrid;
    num.solvers.max_iterations = 1;
    num.solvers.pressure_tolerance = 1e-14;
    num.solvers.coarse_max_unknowns = 8;
    let mut s = base_builder()
        .face(
            BoxFace::YMax,
            FaceBc::MovingWall {
                velocity: DVec3::new(1e-3, 0.0, 0.0),
            },
        )
        .numerics(num)
        .build()
        .unwrap();
    let before = s.velocity(0).to_vec();
    let e = s.advance(1e-4, &[]).unwrap_err();
    assert!(
        matches!(e, FluidError::LinearSolveNotConverged { iterations: 1, .. }),
        "{e}"
    );
    assert_eq!(
        before,
        s.velocity(0),
        "a failed step must leave the state unchanged"
    );
}

/// A rod of four touching spheres moving through a periodic channel (advection on, adaptive
/// Δt, crossing the periodic x boundary): every step succeeds, the field stays divergence-free,
/// and each sphere's drag opposes its motion through the quiescent fluid.
#[test]
fn moving_rod_navier_stokes() {
    let h = 1e-6;
    let grid = Grid::new(DVec3::ZERO, [40, 24, 24], h).unwrap();
    let bc = BoundaryConditions::walls().periodic(0);
    let num = Numerics {
        dt_max: 2e-3,
        ..Numerics::default()
    };
    let mut s = FluidSolver::builder()
        .grid(grid)
        .fluid(FluidProperties::new(1000.0, 1e-6))
        .boundary_conditions(bc)
        .numerics(num)
        .build()
        .unwrap();
    let a = 2.5 * h;
    let u = DVec3::new(2e-4, 2e-5, 0.0);
    let mut rod: Vec<SphereKinematics> = (0..4)
        .map(|i| {
            let mut sp =
                SphereKinematics::at_rest(DVec3::new(30e-6 + 2.0 * a * i as f64, 10e-6, 12e-6), a);
            sp.velocity = u;
            sp
        })
        .collect();
    let l = grid.lengths();
    for _ in 0..30 {
        let dt = s.advance_adaptive(&rod).unwrap();
        assert!(dt > 0.0 && dt <= 2e-3);
        let st = s.last_stats();
        assert!(
            st.max_divergence < 1e-6 * u.length() / h,
            "max |div u| = {:e} after a moving-body step",
            st.max_divergence
        );
        for (i, ld) in s.loads().iter().enumerate() {
            assert!(ld.force.is_finite() && ld.torque.is_finite());
            assert!(
                ld.force.dot(u) < 0.0,
                "sphere {i}: drag {:?} does not oppose its motion {u:?}",
                ld.force
            );
        }
        for sp in rod.iter_mut() {
            sp.position += sp.velocity * dt;
            sp.position.x = sp.position.x.rem_euclid(l.x);
        }
    }
    assert!(
        rod.iter().any(|sp| sp.position.x < 10e-6),
        "the rod should have crossed the periodic boundary"
    );
}

/// Small test operator on `dims` with periodicity `periodic`: positive pseudo-random link
/// weights in [0.5, 1.5] between active cells (cut-cell-like), the cells of `block` (index
/// ranges) inactive (a solid), and `kind` 0: pure-Neumann Poisson (singular), 1: Poisson
/// with a Dirichlet closure on the first active cell, 2: Helmholtz (mass term on every row).
fn small_operator(
    dims: [usize; 3],
    periodic: [bool; 3],
    block: Option<[std::ops::Range<usize>; 3]>,
    kind: u8,
) -> fluid_ib::stencil::Stencil {
    use fluid_ib::grid::Dims;
    let d = Dims { n: dims, periodic };
    let mut a = fluid_ib::stencil::Stencil::identity(d);
    let n = d.len();
    for i in 0..n {
        let p = d.ijk(i);
        a.active[i] = block
            .as_ref()
            .is_none_or(|b| !(0..3).all(|c| b[c].contains(&p[c])));
    }
    let mut sum = random_links(&mut a, d, 5, 1);
    match kind {
        0 => {}
        1 => {
            let first = a.active.iter().position(|&x| x).unwrap_or(0);
            sum[first] += 0.7;
        }
        _ => {
            a.shift = 0.3;
            for ((v, s), &act) in a.vol.iter_mut().zip(&mut sum).zip(&a.active) {
                *v = if act { 1.0 } else { 0.0 };
                *s += a.shift * *v;
            }
        }
    }
    finish_operator(a, &sum)
}

/// The small operators of the symmetry tests: 5×5×5, 4×5×3 and 7×6×5 grids, each axis
/// periodic or not (8 combinations), without and with a solid block, as singular Poisson,
/// anchored Poisson and Helmholtz systems; with a description.
fn small_operators() -> Vec<(String, fluid_ib::stencil::Stencil)> {
    let mut v = Vec::new();
    for dims in [[5, 5, 5], [4, 5, 3], [7, 6, 5]] {
        for code in 0..8u8 {
            let periodic = [code & 1 != 0, code & 2 != 0, code & 4 != 0];
            for with_block in [false, true] {
                for kind in 0..3u8 {
                    let block = with_block.then_some([1..3, 1..3, 1..2]);
                    let name = ["singular Poisson", "anchored Poisson", "Helmholtz"][kind as usize];
                    let desc = format!(
                        "{}×{}×{} periodic {periodic:?}{} {name}",
                        dims[0],
                        dims[1],
                        dims[2],
                        if with_block { " with solid block" } else { "" }
                    );
                    v.push((desc, small_operator(dims, periodic, block, kind)));
                }
            }
        }
    }
    v
}

/// Dense `n × n` matrix (column `j` = `f(e_j)`, row-major `m[i * n + j]`) of a linear map.
fn dense_of(n: usize, mut f: impl FnMut(&[f64], &mut [f64])) -> Vec<f64> {
    let mut m = vec![0.0; n * n];
    let mut e = vec![0.0; n];
    let mut y = vec![0.0; n];
    for j in 0..n {
        e[j] = 1.0;
        y.iter_mut().for_each(|v| *v = 0.0);
        f(&e, &mut y);
        for i in 0..n {
            m[i * n + j] = y[i];
        }
        e[j] = 0.0;
    }
    m
}

/// `max |M − Mᵀ| / max |M|` of a dense `n × n` matrix.
fn asymmetry(n: usize, m: &[f64]) -> f64 {
    let scale = m.iter().fold(0.0f64, |s, v| s.max(v.abs()));
    let mut d = 0.0f64;
    for i in 0..n {
        for j in 0..i {
            d = d.max((m[i * n + j] - m[j * n + i]).abs());
        }
    }
    d / scale
}

/// The multigrid V-cycle (the MG-PCG preconditioner; coarse_max_unknowns 4, so two or three
/// coarse levels, odd periodic sizes on the coarse levels too) is symmetric on every small
/// operator of `small_operators`: V is built column by column from one stand-alone V-cycle
/// on each unit vector (with the null-space projections of the solver, `P V P`);
/// reference 0, max |V − Vᵀ| / max |V| ≤ 1e-12.
#[test]
fn vcycle_preconditioner_is_symmetric() {
    use ::validation::{Check, Tolerance, assert_checks};
    use fluid_ib::linsolve::Multigrid;
    use fluid_ib::stencil::Nullspace;
    let opt = SolverOptions {
        coarse_max_unknowns: 4,
        ..SolverOptions::default()
    };
    let mut checks = Vec::new();
    for (desc, a) in small_operators() {
        let null = Nullspace::find(&a);
        let mut mg = Multigrid::new(&a, &null, &opt, false).unwrap();
        assert!(mg.n_levels() >= 3, "{desc}: {} levels", mg.n_levels());
        let n = a.len();
        let v = dense_of(n, |e, y| {
            // One V-cycle from zero: the iteration cap makes the solve stop (with an error,
            // unless the unit vector sits on an identity row, solved exactly).
            let r = mg.solve(&a, e, y, 1e-300, 1, "pressure");
            assert!(
                matches!(
                    r,
                    Ok(SolveStats { iterations: 1, .. })
                        | Err(FluidError::LinearSolveNotConverged { iterations: 1, .. })
                ),
                "{desc}: {r:?}"
            );
        });
        checks.push(Check::new(
            desc,
            "max |V − Vᵀ| / max |V| of the V-cycle",
            0.0,
            asymmetry(n, &v),
            Tolerance::Absolute(1e-12),
        ));
    }
    assert_checks(&checks);
}

/// `smooth_from_zero` (the V-cycle's pre-smoother, issue #13) is the smoother applied to a
/// zero field, whatever its input holds: on every small operator of `small_operators`
/// (odd periodic sizes, solid blocks, singular and Helmholtz), 1 and 2 sweeps, a
/// pseudo-random right-hand side and garbage in `x` on entry. Reference: zeroing `x` and
/// `smooth(b, x, sweeps, false)`; tolerance 0 (the same operations on the same values).
#[test]
fn smoothing_from_zero_equals_zeroed_smoothing() {
    use ::validation::{Check, Tolerance, assert_checks};
    let mut checks = Vec::new();
    for (desc, a) in small_operators() {
        let n = a.len();
        let b: Vec<f64> = (0..n)
            .map(|i| noise(DVec3::new(i as f64, 1.0, 2.0), 7, 0))
            .collect();
        for sweeps in [1, 2] {
            let mut reference = vec![0.0; n];
            a.smooth(&b, &mut reference, sweeps, false);
            let mut x: Vec<f64> = (0..n).map(|i| 1e3 + i as f64).collect();
            a.smooth_from_zero(&b, &mut x, sweeps);
            let diff = x
                .iter()
                .zip(&reference)
                .fold(0.0f64, |m, (p, q)| m.max((p - q).abs()));
            checks.push(Check::new(
                format!("{desc}, {sweeps} sweep(s)"),
                "max |smooth_from_zero − smooth from 0|",
                0.0,
                diff,
                Tolerance::Absolute(0.0),
            ));
        }
    }
    assert_checks(&checks);
}

/// The smoother is a true symmetric Gauss–Seidel on every small operator of
/// `small_operators`, odd periodic sizes included: with `F` one forward sweep and `R` one
/// reverse sweep from zero (as matrices), `R = Fᵀ` (the post-smoother is the adjoint of the
/// pre-smoother) and `F = (D − L)⁻¹` with `L` strictly lower in some ordering, checked as
/// `F⁻¹ + F⁻ᵀ − A = D`, i.e. `F + Fᵀ − Fᵀ A F − Fᵀ D F = 0` (fails if two coupled cells are
/// updated simultaneously, Jacobi-style). Reference 0, relative tolerance 1e-12 each.
#[test]
fn smoother_is_symmetric_gauss_seidel() {
    use ::validation::{Check, Tolerance, assert_checks};
    let mut checks = Vec::new();
    for (desc, a) in small_operators() {
        let n = a.len();
        let f = dense_of(n, |e, y| a.smooth(e, y, 1, false));
        let r = dense_of(n, |e, y| a.smooth(e, y, 1, true));
        let am = dense_of(n, |e, y| a.apply(e, y));
        let fscale = f.iter().fold(0.0f64, |s, v| s.max(v.abs()));
        let mut adj = 0.0f64;
        for i in 0..n {
            for j in 0..n {
                adj = adj.max((r[i * n + j] - f[j * n + i]).abs());
            }
        }
        // af = A F, then e = F + Fᵀ − Fᵀ (A F) − Fᵀ D F.
        let mut af = vec![0.0; n * n];
        for i in 0..n {
            for k in 0..n {
                let aik = am[i * n + k];
                if aik != 0.0 {
                    for j in 0..n {
                        af[i * n + j] += aik * f[k * n + j];
                    }
                }
            }
        }
        let (mut err, mut scale) = (0.0f64, 0.0f64);
        for i in 0..n {
            for j in 0..n {
                let mut ftaf = 0.0;
                let mut ftdf = 0.0;
                for k in 0..n {
                    ftaf += f[k * n + i] * af[k * n + j];
                    ftdf += f[k * n + i] * a.diag[k] * f[k * n + j];
                }
                let e = f[i * n + j] + f[j * n + i] - ftaf - ftdf;
                err = err.max(e.abs());
                scale = scale.max(ftdf.abs());
            }
        }
        checks.push(Check::new(
            desc.clone(),
            "max |R − Fᵀ| / max |F| (reverse sweep = adjoint of forward sweep)",
            0.0,
            adj / fscale,
            Tolerance::Absolute(1e-12),
        ));
        checks.push(Check::new(
            desc,
            "max |F + Fᵀ − FᵀAF − FᵀDF| / max |FᵀDF| (Gauss–Seidel: F⁻¹ + F⁻ᵀ − A = D)",
            0.0,
            err / scale,
            Tolerance::Absolute(1e-12),
        ));
    }
    assert_checks(&checks);
}
