//! `cargo xtask bench dem|fluid|coupled`: rodflow's benchmark cases side by side with the peer codes
//! (LIGGGHTS 3.8, icoFoam) when they are installed. Figures are rates measured in this run on
//! this machine; ratios are only meaningful between numbers of one run.

use std::path::Path;
use std::time::Instant;

use bench_cases::dem as dem_cases;

use crate::anchors;

/// Steps of settling before the settled-bed timing (the deck runs 20000; LIGGGHTS' bed is at
/// rest by ~15000).
const SETTLE_STEPS: u64 = 15_000;
/// Timed steps of the settled bed per run.
const TIMED_STEPS: u64 = 1_000;
/// Interleaved rounds of the settled-bed runs (one run per configuration each).
const ROUNDS: usize = 15;
/// LIGGGHTS runs of the deck.
const REPEATS: usize = 5;

/// Median, minimum and maximum of `v` (sorted in place; `v` not empty).
fn median_range(v: &mut [f64]) -> (f64, f64, f64) {
    v.sort_by(f64::total_cmp);
    let n = v.len();
    let med = if n % 2 == 1 {
        v[n / 2]
    } else {
        0.5 * (v[n / 2 - 1] + v[n / 2])
    };
    (med, v[0], v[n - 1])
}

/// Median run time over the best run's (`rates` in runs per second, not empty): how far the
/// typical run was slowed by something other than the code.
fn median_over_best(rates: &[f64]) -> f64 {
    let mut v = rates.to_vec();
    let (med, _, best) = median_range(&mut v);
    best / med
}

/// A median run this much slower than the best run marks the host as noisy: more than half
/// the runs were slowed (a quiet host gives ≤ 1.10 on this deck).
const NOISY_MEDIAN_OVER_BEST: f64 = 1.15;

fn dem(root: &Path) -> anyhow::Result<()> {
    let n = 8000;
    println!(
        "DEM bench 1: LIGGGHTS anchor deck settle.in, {n} spheres (Hertz + history + CDT), Δt = 1e-5 s"
    );
    let t0 = Instant::now();
    let settled = dem_cases::settled_deck(n, SETTLE_STEPS)?;
    println!(
        "  settled {SETTLE_STEPS} steps in {:.1} s (wall, default pool); kinetic energy {:.3e} J",
        t0.elapsed().as_secs_f64(),
        settled.energy().kinetic()
    );
    // The host's speed drifts by several per cent between runs and comes in bursts that slow
    // a 2-thread run more than a 1-thread one (it needs both vCPUs at once). The
    // configurations are timed in ROUNDS interleaved rounds of short runs; each configuration's
    // median over the rounds is reported with its range, and the 2-thread speed-up as the
    // median of the per-round ratios (the two runs of a round are seconds apart) next to the
    // ratio of the medians.
    // The deck integrates no orientations (settle.in's fix nve/sphere has none); rodflow's
    // default does, so that cost is shown too.
    let configs: [(usize, bool, &str); 3] = [
        (1, false, "1 thread"),
        (2, false, "2 threads"),
        (1, true, "1 thread, orientations integrated too"),
    ];
    let mut samples: Vec<Vec<f64>> = vec![Vec::new(); configs.len()];
    for _ in 0..ROUNDS {
        for (k, &(threads, orientation, _)) in configs.iter().enumerate() {
            let mut sys = settled.clone();
            sys.set_integrate_orientation(orientation);
            samples[k].push(dem_cases::sphere_steps_per_second(
                &mut sys,
                TIMED_STEPS,
                threads,
            )?);
        }
    }
    let mut round_ratio: Vec<f64> = samples[1]
        .iter()
        .zip(&samples[0])
        .map(|(two, one)| two / one)
        .collect();
    let mut rates = Vec::new();
    for (k, &(_, _, label)) in configs.iter().enumerate() {
        let (med, lo, hi) = median_range(&mut samples[k].clone());
        println!(
            "  rodflow settled bed, {label}: {med:.4e} sphere-steps/s ({:.1} ns per sphere-step; range {:.1}–{:.1} ns over {ROUNDS} runs of {TIMED_STEPS} steps)",
            1e9 / med,
            1e9 / hi,
            1e9 / lo
        );
        rates.push(med);
    }
    let with_q = rates[2];
    let (ratio_med, ratio_lo, ratio_hi) = median_range(&mut round_ratio);
    println!(
        "  rodflow 2-thread speed-up: {ratio_med:.2}× (median of the {ROUNDS} rounds' ratios; range {ratio_lo:.2}–{ratio_hi:.2}×; ratio of the medians {:.2}×)",
        rates[1] / rates[0]
    );
    let (noise_1, noise_2) = (median_over_best(&samples[0]), median_over_best(&samples[1]));
    println!(
        "  host noise check: median run / best run {noise_1:.2} on 1 thread, {noise_2:.2} on 2 threads (quiet host ≤ 1.10)"
    );
    if noise_1.max(noise_2) > NOISY_MEDIAN_OVER_BEST {
        println!(
            "  warning: the host was noisy during these runs (median / best > {NOISY_MEDIAN_OVER_BEST:.2}: most runs were slowed by something other than the code, and a 2-thread run, which needs both vCPUs at once, more than a 1-thread one); run `cargo xtask bench dem` again on a quiet machine"
        );
    }
    if anchors::on_path("liggghts") {
        // LIGGGHTS is timed REPEATS times too; the run with the median rate is reported.
        let runs: anyhow::Result<Vec<anchors::LiggghtsTiming>> = (0..REPEATS)
            .map(|_| anchors::run_liggghts(root, n))
            .collect();
        let median = runs.map(|mut v| {
            v.sort_by(|a, b| a.rate().total_cmp(&b.rate()));
            let (lo, hi) = (v[0].rate(), v[v.len() - 1].rate());
            println!(
                "  LIGGGHTS 3.8 over {REPEATS} runs: {:.1}–{:.1} ns per sphere-step",
                1e9 / hi,
                1e9 / lo
            );
            v.swap_remove(v.len() / 2)
        });
        match median {
            Ok(t) => {
                println!(
                    "  LIGGGHTS 3.8 settled phase (steps 15000–20000), 1 process: {:.4e} sphere-steps/s ({:.2} s CPU)",
                    t.rate(),
                    t.seconds
                );
                println!(
                    "  ratio rodflow(1 thread) / LIGGGHTS(1 process): {:.2}× (with orientations: {:.2}×)",
                    rates[0] / t.rate(),
                    with_q / t.rate()
                );
            }
            Err(e) => println!("  LIGGGHTS run failed: {e:#}"),
        }
    } else {
        println!("  LIGGGHTS not installed (apt-get install liggghts): no ratio");
    }

    println!("DEM bench 2: 1000 rods × 20 bonded spheres settling in a box");
    let base = dem_cases::rods_system(1000, 20)?;
    let mut warm = base.clone();
    warm.advance(2000)?;
    let mut rod_rates = Vec::new();
    for threads in [1, 2] {
        let mut sys = warm.clone();
        let r = dem_cases::sphere_steps_per_second(&mut sys, TIMED_STEPS, threads)?;
        println!("  rodflow rods, {threads} thread(s): {r:.4e} sphere-steps/s");
        rod_rates.push(r);
    }
    println!(
        "  rodflow 2-thread speed-up: {:.2}×",
        rod_rates[1] / rod_rates[0]
    );

    println!("neighbour-list build (linked cells, constant density): O(N) check");
    let mut prev: Option<(usize, f64)> = None;
    for n in [1_000, 10_000, 100_000] {
        let s = dem_cases::neighbor_build_seconds(n, 5, 1)?;
        let per = s / n as f64 * 1e9;
        match prev {
            Some((_, p)) => println!(
                "  N = {n:>7}: {:.3e} s per build, {per:.1} ns per sphere (×{:.2} vs previous N)",
                s,
                per / p
            ),
            None => println!(
                "  N = {n:>7}: {:.3e} s per build, {per:.1} ns per sphere",
                s
            ),
        }
        prev = Some((n, per));
    }
    Ok(())
}

fn fluid(root: &Path) -> anyhow::Result<()> {
    use bench_cases::fluid as fb;
    let cfg = fb::CavityConfig::anchor();
    println!(
        "fluid bench 1: 3D lid-driven cavity {n}³, Re = 10, Δt = {dt} s, {steps} steps, pressure tolerance {tol:e}",
        n = cfg.n,
        dt = cfg.dt,
        steps = cfg.steps,
        tol = cfg.solvers.pressure_tolerance
    );
    let mut rates = Vec::new();
    for threads in [1, 2] {
        let (_, f) = fb::run_cavity3d(&cfg, threads)?;
        println!(
            "  rodflow, {threads} thread(s): {:.4e} cell-steps/s ({:.2} s for {} steps); {:.0} B/cell; iterations per step: pressure {:.1}, velocity {:.1}/{:.1}/{:.1}; solvers {:?}",
            f.cell_steps_per_second,
            f.step_seconds,
            f.steps,
            f.bytes_per_cell,
            f.pressure_iterations,
            f.velocity_iterations[0],
            f.velocity_iterations[1],
            f.velocity_iterations[2],
            f.solver_names
        );
        rates.push(f.cell_steps_per_second);
    }
    println!("  rodflow 2-thread speed-up: {:.2}×", rates[1] / rates[0]);
    if anchors::on_path("icoFoam")
        || std::path::Path::new("/usr/share/openfoam/etc/bashrc").is_file()
    {
        match anchors::run_icofoam(root) {
            Ok((wall, dir)) => {
                let cells = (cfg.n * cfg.n * cfg.n) as f64;
                let ico = cells * 100.0 / wall;
                println!(
                    "  icoFoam (OpenFOAM, PISO 2 correctors, PCG+DIC p tol 1e-6), 1 process: {ico:.4e} cell-steps/s ({wall:.1} s wall)"
                );
                println!(
                    "  ratio rodflow(1 thread) / icoFoam(1 process): {:.1}×",
                    rates[0] / ico
                );
                let u = dir.join("0.1").join("U");
                for c in fb::cavity3d_vs_icofoam(&u) {
                    println!("  {}", c.describe());
                }
            }
            Err(e) => println!("  icoFoam run failed: {e:#}"),
        }
    } else {
        println!("  OpenFOAM not installed (apt-get install openfoam): no ratio");
    }

    pore(Some(&rates))?;
    pore_4x()?;

    let mc = fb::MicrochannelConfig::issue();
    println!(
        "fluid bench 2: microchannel {:.0} µm high × {:.0} µm wide, h = {:.1} µm, ν = {:e} m²/s, to steady state (|ΔQ/Q| < {:e})",
        mc.height * 1e6,
        mc.width * 1e6,
        mc.spacing * 1e6,
        mc.nu,
        mc.steady_tolerance
    );
    let f = fb::run_microchannel(&mc, 1)?;
    println!(
        "  {} cells, {} steps, {:.2} s wall, simulated {:.3e} s (last Δt {:.3e} s); Q = {:.6e} m³/s vs series {:.6e} ({:+.3} %); an explicit viscous scheme would need ≈ {:.2e} steps (Δt ≤ {:.2e} s)",
        f.cells,
        f.steps,
        f.step_seconds,
        f.simulated_time,
        f.last_dt,
        f.flow_rate,
        f.reference_flow_rate,
        100.0 * f.relative_error(),
        f.explicit_steps_estimate,
        f.explicit_dt_limit
    );
    for c in fb::microchannel_checks("microchannel", &f, mc.max_steps) {
        println!("  {}", c.describe());
    }
    Ok(())
}

/// Interleaved rounds of the pore-channel runs (each configuration once per round; the
/// median rate is reported).
const PORE_ROUNDS: usize = 3;

/// Fluid bench 1b (issue #13): the pore channel without and with six moving spheres, 1 and 2
/// threads, in interleaved rounds; cell-steps/s beside the cavity's (`cavity_rates`, 1 and 2
/// threads, from the same run, when given), iterations per solve and the time split; then
/// icoFoam on the same channel ([`pore_vs_icofoam`]).
fn pore(cavity_rates: Option<&[f64]>) -> anyhow::Result<()> {
    use bench_cases::fluid as fb;
    let base = fb::PoreConfig::issue(0);
    let ch = base.channel;
    println!(
        "fluid bench 1b: pore channel {:.0} × {:.0} × {:.0} µm, {:.0} µm throat, h = {:.1} µm, Δp = {} Pa, CFL {}, {} warm-up + {} timed steps, {PORE_ROUNDS} interleaved rounds",
        ch.length * 1e6,
        ch.width * 1e6,
        ch.height * 1e6,
        ch.throat_width * 1e6,
        base.spacing * 1e6,
        base.pressure_drop,
        base.cfl,
        base.warmup_steps,
        base.steps
    );
    let configs = [(0usize, 1usize), (6, 1), (0, 2), (6, 2)];
    let mut runs: Vec<Vec<fb::PoreFigures>> = vec![Vec::new(); configs.len()];
    for _ in 0..PORE_ROUNDS {
        for (i, &(spheres, threads)) in configs.iter().enumerate() {
            runs[i].push(fb::run_pore(&fb::PoreConfig::issue(spheres), threads)?);
        }
    }
    let mut median = Vec::new();
    for (i, &(spheres, threads)) in configs.iter().enumerate() {
        let mut r: Vec<f64> = runs[i].iter().map(|f| f.cell_steps_per_second).collect();
        let (med, lo, hi) = median_range(&mut r);
        median.push(med);
        let f = &runs[i][0];
        let p = f.phases;
        let share = |x: f64| 100.0 * x / p.total;
        println!(
            "  {spheres} spheres, {threads} thread(s): {med:.4e} cell-steps/s (range {lo:.3e}–{hi:.3e}{}); {} cells, Δt {:.2e} s (νΔt/h² {:.0}), mean speed {:.2} mm/s; {:.0} B/cell; iterations per solve: velocity {:.2}, pressure {:.2}; time: advection {:.1} %, viscous {:.1} %, pressure {:.1} %, IB {:.1} % (operator updates {:.1} %), other {:.1} %",
            cavity_rates.map_or(String::new(), |c| format!(
                "; {:.2} of the cavity's",
                med / c[threads - 1]
            )),
            f.cells,
            f.dt,
            f.viscous_number,
            f.mean_speed * 1e3,
            f.bytes_per_cell,
            f.velocity_iterations,
            f.pressure_iterations,
            share(p.advection),
            share(p.viscous),
            share(p.pressure),
            share(p.ib),
            share(p.operators),
            share(p.other())
        );
    }
    println!(
        "  moving-sphere overhead: {:+.1} % (1 thread), {:+.1} % (2 threads); 2-thread speed-up: {:.2}× static, {:.2}× with spheres",
        100.0 * (median[0] / median[1] - 1.0),
        100.0 * (median[2] / median[3] - 1.0),
        median[2] / median[0],
        median[3] / median[1]
    );
    pore_vs_icofoam(&base, &runs[0], median[0])
}

/// ν Δt / Δy² on the mesh's finest y spacing (the throat's) of the stable icoFoam runs: with 2
/// PISO and 2 non-orthogonal correctors icoFoam is stable on the pore mesh at 1, and diverges
/// at 11 (`anchors::pore_foam`).
const ICO_STABLE_DIFFUSION: f64 = 1.0;
/// Steps of the icoFoam run with the requested settings at rodflow's Δt (enough to see it
/// diverge).
const ICO_AS_ASKED_STEPS: usize = 4;
/// Length of the cross-check runs in viscous times `1 / (ν π² (1/W² + 1/H²))`, the decay
/// time of the duct's slowest mode: the flow rate has settled to e^−6 ≈ 0.25 %.
const SETTLE_VISCOUS_TIMES: f64 = 6.0;

/// Absolute floor (OpenFOAM `tolerance`) of the cross-check's pressure solves: near steady
/// state `relTol 1e-8` of a vanishing initial residual is below round-off (measured
/// 2026-12-17: final residuals ~1e-15 and 48 of the first 322 steps at GAMG's 5000-iteration
/// cap, the run never finished). 1e-12 is above that floor and far below what the flow rate
/// the check compares (to 0.01 %) depends on.
const CROSS_CHECK_PRESSURE_FLOOR: f64 = 1e-12;

/// The stable Δt of icoFoam on `blocks` ([`ICO_STABLE_DIFFUSION`]).
fn ico_stable_dt(blocks: &anchors::pore_foam::PoreBlocks, nu: f64) -> f64 {
    let w = blocks
        .half_width
        .iter()
        .copied()
        .fold(f64::INFINITY, f64::min);
    let dy = 2.0 * w / blocks.ny as f64;
    ICO_STABLE_DIFFUSION * dy * dy / nu
}

/// icoFoam on the pore channel beside rodflow's static 1-thread runs `rod` (median rate
/// `rod_rate`, cell-steps/s): the cell counts; a short run with the cavity anchor's PISO
/// settings at rodflow's Δt; a stable run (smaller Δt, non-orthogonal correctors) of the same
/// number of steps, timed over the last ones, and the ratios; and the flow rates of both
/// codes at steady state on the mesh of spacing 2h (icoFoam needs ≈ 10⁴ stable steps to
/// settle at h).
fn pore_vs_icofoam(
    cfg: &bench_cases::fluid::PoreConfig,
    rod: &[bench_cases::fluid::PoreFigures],
    rod_rate: f64,
) -> anyhow::Result<()> {
    use anchors::pore_foam as pf;
    let blocks = pf::PoreBlocks::new(cfg)?;
    let solver = bench_cases::fluid::pore_solver(cfg)?;
    let n = solver.grid().n_cells();
    let fluid = (0..n).filter(|&i| solver.cell_is_fluid(i)).count();
    drop(solver);
    let h = cfg.spacing;
    let dy: Vec<f64> = blocks
        .half_width
        .iter()
        .map(|w| 2.0 * w / blocks.ny as f64)
        .collect();
    println!(
        "  icoFoam mesh: blockMesh, {} hex blocks, {} × {} × {} = {} cells (x, z spacing h; y spacing {:.3}–{:.3} µm, mean h); rodflow: {n} cells, {fluid} of them fluid (fluid volume / h³ = {:.0})",
        blocks.nx.len(),
        blocks.nx.iter().sum::<usize>(),
        blocks.ny,
        blocks.nz,
        blocks.cells(),
        dy.iter().copied().fold(f64::INFINITY, f64::min) * 1e6,
        dy.iter().copied().fold(0.0, f64::max) * 1e6,
        blocks.fluid_volume() / (h * h * h)
    );
    if !pf::openfoam_installed() {
        println!("  OpenFOAM not installed (apt-get install openfoam): no ratio");
        return Ok(());
    }
    let mut dts: Vec<f64> = rod.iter().map(|f| f.dt).collect();
    let (dt, _, _) = median_range(&mut dts);
    let mut secs: Vec<f64> = rod
        .iter()
        .map(|f| f.step_seconds / f.steps as f64)
        .collect();
    let (rod_step, _, _) = median_range(&mut secs);
    // 1. The requested settings at rodflow's Δt.
    let asked = pf::IcoSettings {
        warmup_steps: 1,
        steps: ICO_AS_ASKED_STEPS - 1,
        ..pf::IcoSettings::rodflow(cfg, dt)
    };
    match pf::run_pore_icofoam(cfg, &asked, "asked") {
        Ok(r) => {
            let co: Vec<String> = r.max_courant.iter().map(|c| format!("{c:.3}")).collect();
            let step = r.timed_cpu_seconds() / r.timed_steps() as f64;
            println!(
                "  icoFoam at rodflow's Δt {dt:.3e} s, PISO 2 correctors, 0 non-orthogonal, PCG+DIC p relTol {:e}, PBiCGStab+DILU U tol {:e}: {} — max Courant per step [{}]; {step:.2} s CPU per step over steps 2–{} ({:.3e} cell-steps/s; {:.2}× rodflow's time per step); p iterations {:.0}, U {:.0} per step",
                cfg.solvers.pressure_tolerance,
                cfg.solvers.velocity_tolerance,
                if r.stable(10.0) { "stable" } else { "DIVERGES" },
                co.join(", "),
                r.steps_done,
                r.timed_rate(),
                step / rod_step,
                r.pressure_iterations,
                r.velocity_iterations
            );
            let _ = std::fs::remove_dir_all(&r.dir);
        }
        Err(e) => println!("  icoFoam run at rodflow's Δt failed: {e:#}"),
    }
    // 2. The stable run: as many steps as rodflow's, the last ones timed.
    let stable = pf::IcoSettings {
        dt: ico_stable_dt(&blocks, cfg.nu),
        warmup_steps: cfg.warmup_steps,
        steps: cfg.steps,
        pressure: pf::PressureSolver::Gamg,
        correctors: 2,
        non_orthogonal_correctors: 2,
        pressure_floor: 0.0,
    };
    match pf::run_pore_icofoam(cfg, &stable, "stable") {
        Ok(r) => {
            let co_max = r.max_courant.last().copied().unwrap_or(f64::NAN);
            let ico_step = r.timed_cpu_seconds() / r.timed_steps() as f64;
            println!(
                "  icoFoam stable run, 1 process: Δt {:.3e} s (rodflow's / {:.0}; ν Δt / Δy² {ICO_STABLE_DIFFUSION} in the throat), PISO 2 correctors, 2 non-orthogonal, GAMG p relTol {:e}, {} steps ({}; last max Courant {co_max:.2e}): {:.4e} cell-steps/s over the last {} steps ({ico_step:.3} s CPU per step; p iterations {:.0}, U {:.0} per step); whole process {:.1} s wall, {:.4e} cell-steps/s",
                stable.dt,
                dt / stable.dt,
                cfg.solvers.pressure_tolerance,
                r.steps_done,
                if r.stable(10.0) {
                    "stable"
                } else {
                    "NOT STABLE"
                },
                r.timed_rate(),
                r.timed_steps(),
                r.pressure_iterations,
                r.velocity_iterations,
                r.wall_seconds,
                r.whole_rate()
            );
            println!(
                "  ratio rodflow (static channel, 0 spheres, 1 thread: {rod_rate:.4e} cell-steps/s, wall, on its {n} cells; {rod_step:.3} s per step) / icoFoam (1 process, stable run): {:.2}× in cell-steps/s each on its own cells, {:.2}× counting rodflow's fluid cells only, {:.2}× per step; per simulated second (icoFoam's Δt is {:.0}× smaller): {:.0}×",
                rod_rate / r.timed_rate(),
                (rod_rate * fluid as f64 / n as f64) / r.timed_rate(),
                ico_step / rod_step,
                dt / stable.dt,
                (ico_step / stable.dt) / (rod_step / dt)
            );
            let _ = std::fs::remove_dir_all(&r.dir);
        }
        Err(e) => println!("  icoFoam stable run failed: {e:#}"),
    }
    // 3. The flow rates at steady state, both codes at spacing 2h.
    let coarse = bench_cases::fluid::PoreConfig {
        spacing: 2.0 * cfg.spacing,
        ..*cfg
    };
    let cb = pf::PoreBlocks::new(&coarse)?;
    let ch = &cfg.channel;
    let tau = 1.0
        / (cfg.nu
            * std::f64::consts::PI.powi(2)
            * (1.0 / (ch.width * ch.width) + 1.0 / (ch.height * ch.height)));
    let cdt = ico_stable_dt(&cb, cfg.nu);
    let csteps = (SETTLE_VISCOUS_TIMES * tau / cdt).ceil() as usize;
    let cset = pf::IcoSettings {
        dt: cdt,
        warmup_steps: csteps - 1,
        steps: 1,
        pressure: pf::PressureSolver::Gamg,
        correctors: 2,
        non_orthogonal_correctors: 2,
        pressure_floor: CROSS_CHECK_PRESSURE_FLOOR,
    };
    let rod2 = bench_cases::fluid::run_pore(&coarse, 1)?;
    match pf::run_pore_icofoam(&coarse, &cset, "coarse") {
        Ok(r) => {
            let area = ch.width * ch.height;
            let q_rod = rod2.mean_speed * area;
            println!(
                "  flow-rate cross-check at h = {:.1} µm, steady (icoFoam {} cells, {csteps} steps of {cdt:.2e} s = {SETTLE_VISCOUS_TIMES} viscous times of {tau:.2e} s, {}; rodflow {} cells, {} steps): icoFoam inlet {:.5e} m³/s, outlet {:.5e}; rodflow inlet {q_rod:.5e}, throat {:.5e}; icoFoam / rodflow − 1 = {:+.2} %; at h rodflow's inlet flow is {:.5e} m³/s",
                coarse.spacing * 1e6,
                r.cells,
                if r.stable(10.0) {
                    "stable"
                } else {
                    "NOT STABLE"
                },
                rod2.cells,
                coarse.warmup_steps + coarse.steps,
                r.inlet_flow,
                r.outlet_flow,
                rod2.flow_rate,
                100.0 * (r.inlet_flow / q_rod - 1.0),
                rod[0].mean_speed * area
            );
            let _ = std::fs::remove_dir_all(&r.dir);
        }
        Err(e) => println!("  icoFoam cross-check run failed: {e:#}"),
    }
    Ok(())
}

/// Fluid bench 1c (issue #13): the pore channel at ~4× the cells
/// ([`bench_cases::fluid::PoreConfig::issue_4x`]), without and with the spheres, 1 and 2
/// threads, one round (a step costs ~5× the 192k-cell one).
fn pore_4x() -> anyhow::Result<()> {
    use bench_cases::fluid as fb;
    let base = fb::PoreConfig::issue_4x(0);
    println!(
        "fluid bench 1c: the pore channel at h = {:.4} µm, {} warm-up + {} timed steps, one round",
        base.spacing * 1e6,
        base.warmup_steps,
        base.steps
    );
    let mut rates = Vec::new();
    for (spheres, threads) in [(0usize, 1usize), (6, 1), (0, 2), (6, 2)] {
        let f = fb::run_pore(&fb::PoreConfig::issue_4x(spheres), threads)?;
        println!(
            "  {spheres} spheres, {threads} thread(s): {:.4e} cell-steps/s; {} cells, Δt {:.2e} s (νΔt/h² {:.0}); {:.0} B/cell; iterations per solve: velocity {:.2}, pressure {:.2}",
            f.cell_steps_per_second,
            f.cells,
            f.dt,
            f.viscous_number,
            f.bytes_per_cell,
            f.velocity_iterations,
            f.pressure_iterations
        );
        rates.push(f.cell_steps_per_second);
    }
    println!(
        "  moving-sphere overhead: {:+.1} % (1 thread), {:+.1} % (2 threads); 2-thread speed-up: {:.2}× static, {:.2}× with spheres",
        100.0 * (rates[0] / rates[1] - 1.0),
        100.0 * (rates[2] / rates[3] - 1.0),
        rates[2] / rates[0],
        rates[3] / rates[1]
    );
    Ok(())
}

/// Figures of one coupled run.
struct CoupledFigures {
    intervals: u64,
    wall: f64,
    fluid: f64,
    dem: f64,
    coupler: f64,
    cells: usize,
    ci_over_tau: f64,
    /// The fluid's own phase split over the coupled run (s).
    phases: fluid_ib::PhaseSeconds,
    /// Seconds per step of the same fluid alone (no spheres) over the same number of steps.
    fluid_alone: f64,
}

/// Runs `c` until `stop` says so (at most `max_intervals`), then `alone` (the same fluid
/// without spheres) over the same sequence of steps.
fn measure_coupled<P: coupling_scheduler::ParticleSide>(
    mut c: coupling_scheduler::Coupler<coupling_scheduler::adapters::FluidIbSide, P>,
    mut alone: fluid_ib::FluidSolver,
    max_intervals: u64,
    end: f64,
) -> anyhow::Result<CoupledFigures> {
    c.fluid_mut().solver_mut().reset_phase_seconds();
    let t0 = Instant::now();
    let mut dts = Vec::new();
    while c.steps() < max_intervals && c.time() < end * (1.0 - 1e-12) {
        dts.push(c.step()?.interval);
    }
    let wall = t0.elapsed().as_secs_f64();
    let t = *c.totals();
    let t1 = Instant::now();
    for &dt in &dts {
        alone.advance(dt, &[])?;
    }
    let fluid_alone = t1.elapsed().as_secs_f64() / t.step.max(1) as f64;
    let s = c.fluid().solver();
    Ok(CoupledFigures {
        intervals: t.step,
        wall,
        fluid: t.fluid_seconds,
        dem: t.dem_seconds,
        coupler: t.coupler_seconds,
        cells: s.grid().n_cells(),
        ci_over_tau: c.table().ci_over_tau,
        phases: *s.phase_seconds(),
        fluid_alone,
    })
}

/// The default scenario (`scenarios/default.ron`) to `end` seconds on `threads` threads, then
/// its fluid alone (the same grid, walls and boundary conditions, no spheres) over the same
/// sequence of steps.
fn coupled_default(threads: usize, end: f64) -> anyhow::Result<CoupledFigures> {
    use coupling_scheduler::runner::Run;
    use coupling_scheduler::scenario::{DEFAULT_SCENARIO, parse};
    let text = DEFAULT_SCENARIO.replacen("end: 0.012", &format!("end: {end:e}"), 1);
    bench_cases::fluid::in_pool(threads, || -> anyhow::Result<CoupledFigures> {
        let run = Run::new(parse("default.ron (bench)", &text)?)?;
        let spec = run.loaded().scenario.flow.expect("the default is coupled");
        let walls = run.inputs().config.walls.clone();
        let (lo, hi) = (
            run.inputs().config.domain_min,
            run.inputs().config.domain_max,
        );
        let c = spec.build(run.system().clone(), &walls)?;
        let alone = spec.fluid_solver(lo, hi, &walls)?;
        measure_coupled(c, alone, u64::MAX, end)
    })?
}

/// Validation case D3's 6-sphere rod (d/h = 4, Stokes limit) for `intervals` intervals on
/// `threads` threads, then its fluid alone.
fn coupled_d3(threads: usize, intervals: u64) -> anyhow::Result<CoupledFigures> {
    use validation::coupled::rods::{RodShear, rod_in_shear, shear_fluid};
    let case = RodShear::d3(6, 4.0);
    bench_cases::fluid::in_pool(threads, || -> anyhow::Result<CoupledFigures> {
        let c = rod_in_shear(&case).map_err(anyhow::Error::msg)?;
        let (alone, _) = shear_fluid(&case).map_err(anyhow::Error::msg)?;
        measure_coupled(c, alone, intervals, f64::INFINITY)
    })?
}

/// Prints one case's figures at 1 and 2 threads.
fn print_coupled(
    title: &str,
    alone_note: Option<&str>,
    run: impl Fn(usize) -> anyhow::Result<CoupledFigures>,
) -> anyhow::Result<()> {
    println!("{title}");
    let mut one = None;
    for threads in [1usize, 2] {
        let f = run(threads)?;
        let n = f.intervals as f64;
        let per = |x: f64| 1e3 * x / n;
        let inside = f.cells as f64 * n / f.fluid;
        let alone = f.cells as f64 / f.fluid_alone;
        println!(
            "  {threads} thread(s): {} intervals, {:.1} ms/interval = fluid {:.1} + DEM {:.1} + coupler {:.2} (+ other {:.2}); CI/tau_p {:.0}",
            f.intervals,
            per(f.wall),
            per(f.fluid),
            per(f.dem),
            per(f.coupler),
            per(f.wall - f.fluid - f.dem - f.coupler),
            f.ci_over_tau
        );
        let p = &f.phases;
        println!(
            "    fluid phases (ms/interval): advection {:.1}, viscous solves {:.1}, pressure {:.1}, IB update and loads {:.1}, operators {:.1}, other {:.1}",
            per(p.advection),
            per(p.viscous),
            per(p.pressure),
            per(p.ib),
            per(p.operators),
            per(p.other())
        );
        match alone_note {
            None => println!(
                "    fluid: {:.3e} cell-steps/s in the coupled loop, {:.3e} alone ({} cells): ratio {:.2} (target >= 0.8)",
                inside,
                alone,
                f.cells,
                inside / alone
            ),
            Some(note) => println!(
                "    fluid: {:.3e} cell-steps/s in the coupled loop ({} cells); alone {:.3e} ({note})",
                inside, f.cells, alone
            ),
        }
        if threads == 1 {
            one = Some(f.wall / n);
        } else if let Some(w1) = one {
            println!(
                "  2-thread speed-up of the coupled interval: {:.2}x",
                w1 / (f.wall / n)
            );
        }
    }
    Ok(())
}

/// `cargo xtask bench coupled`: the default coupled run (shortened to 3 ms) and validation
/// case D3's 6-sphere rod (40 intervals), 1 and 2 threads, with the wall time per interval
/// split into fluid (and the fluid's own phases), DEM and coupler, and the fluid's
/// cell-steps/s inside the coupled loop over the same fluid alone.
fn coupled() -> anyhow::Result<()> {
    let end = 3e-3;
    print_coupled(
        &format!("coupled bench: scenarios/default.ron to t = {end} s (rod in the pore channel)"),
        None,
        |threads| coupled_default(threads, end),
    )?;
    print_coupled(
        "coupled bench: validation D3, 6-sphere rod in Couette shear (d/h = 4, Stokes limit), 40 intervals",
        Some(
            "not a ratio: without the rod the linear Couette profile is already the discrete solution, so the alone solver has nothing to solve",
        ),
        |threads| coupled_d3(threads, 40),
    )
}

/// Wall time of `steps` DEM steps of `sys`, recording a frame every `every` steps (and at the
/// start) into `writer` when given; returns the wall seconds and, with a writer, its statistics
/// and the seconds the run's thread spent recording (conversion, hand-over, closing).
fn dem_with_frames(
    mut sys: dem_bonds::system::DemSystem,
    steps: u64,
    every: u64,
    writer: Option<io_mcap::RunWriter>,
) -> anyhow::Result<(f64, Option<(io_mcap::WriteStats, f64)>)> {
    use coupling_scheduler::runner::View;
    let frame = |sys: &dem_bonds::system::DemSystem, w: &mut io_mcap::RunWriter| {
        let view = View {
            time: sys.time(),
            intervals: 0,
            dem: sys,
            fluid: None,
        };
        w.frame(&crate::output::sphere_frame(sys))?;
        w.rods(&crate::output::rod_scalars(&view))?;
        anyhow::Ok(())
    };
    let mut writer = writer;
    let t0 = std::time::Instant::now();
    let mut recording = 0.0;
    let mut record = |sys: &dem_bonds::system::DemSystem, w: &mut Option<io_mcap::RunWriter>| {
        if let Some(w) = w {
            let t = std::time::Instant::now();
            frame(sys, w)?;
            recording += t.elapsed().as_secs_f64();
        }
        anyhow::Ok(())
    };
    record(&sys, &mut writer)?;
    let mut done = 0;
    while done < steps {
        let n = every.min(steps - done);
        sys.advance(n)?;
        done += n;
        record(&sys, &mut writer)?;
    }
    let t = std::time::Instant::now();
    let stats = writer.map(|w| w.finish()).transpose()?;
    recording += t.elapsed().as_secs_f64();
    Ok((t0.elapsed().as_secs_f64(), stats.map(|s| (s, recording))))
}

/// `cargo xtask bench output`: the wall-time share of writing the run file at the default
/// frame interval (100 frames per run; target < 5 %), for a DEM-only run of 1000 rods × 20
/// spheres and for the default coupled run, each measured with and without the file in one
/// process.
fn output() -> anyhow::Result<()> {
    let dir = std::env::temp_dir().join(format!("rodflow-bench-output-{}", std::process::id()));
    std::fs::create_dir_all(&dir)?;
    let steps = 10_000;
    let every = steps / 100;
    let sys = bench_cases::dem::rods_system(1000, 20)?;
    let spheres = sys.spheres().len();
    let meta = io_mcap::RunMetadata {
        scenario_name: "rods-1000x20".to_string(),
        code_version: crate::output::code_version(),
        ..Default::default()
    };
    let c = sys.config();
    let scene = io_mcap::StaticScene {
        domain_min: c.domain_min,
        domain_max: c.domain_max,
        walls: c.walls.walls.clone(),
    };
    let path = dir.join("rods.mcap");
    // Without, with, with, without: the smallest wall time of each (the machine's own drift
    // between runs is several per cent).
    let (mut without, mut with) = (f64::INFINITY, f64::INFINITY);
    let mut last = None;
    for file in [false, true, true, false] {
        let writer = if file {
            let options = io_mcap::WriterOptions {
                end_time: Some(steps as f64 * sys.dt()),
                ..Default::default()
            };
            Some(io_mcap::RunWriter::create(&path, &meta, &scene, options)?)
        } else {
            None
        };
        let (wall, stats) = dem_with_frames(sys.clone(), steps, every, writer)?;
        if file {
            with = with.min(wall);
            last = stats;
        } else {
            without = without.min(wall);
        }
    }
    let (stats, recording) = last.expect("a writer was given");
    println!(
        "output bench: DEM-only, 1000 rods x 20 spheres ({spheres} spheres), {steps} steps, a frame every {every} steps ({} frames), {} threads, best of 2 runs each",
        steps / every + 1,
        rayon::current_num_threads()
    );
    println!(
        "  wall {without:.2} s without the file, {with:.2} s with it: writing share {:.1} % (target < 5 %); {:.1} MB; {:.2} s on the run's thread ({:.2} s in the writer's calls), {:.2} s in the background: CPU share {:.1} % of the wall time",
        100.0 * (with - without) / with,
        stats.bytes as f64 / 1e6,
        recording,
        stats.caller_seconds,
        stats.writer_seconds,
        100.0 * (recording + stats.writer_seconds) / with
    );
    let scenario = dir.join("default.ron");
    let mut walls = [0.0f64; 2];
    for (k, mcap) in [false, true].into_iter().enumerate() {
        let text = coupling_scheduler::scenario::DEFAULT_SCENARIO.replacen(
            "mcap: true,",
            &format!("mcap: {mcap},"),
            1,
        );
        std::fs::write(&scenario, text)?;
        let options = crate::run::RunOptions {
            out: Some(dir.join(format!("default-{mcap}"))),
            quiet: true,
            force: true,
            restart: None,
        };
        let s = crate::run::run_with(Some(&scenario), &options, &Default::default())?;
        walls[k] = s.wall_seconds;
    }
    let f = std::fs::metadata(dir.join("default-true").join("run.mcap"))?.len();
    println!(
        "output bench: the default coupled run (scenarios/default.ron, 100 frames): wall {:.1} s without the file, {:.1} s with it: writing share {:.1} % (target < 5 %); run.mcap {:.1} MB",
        walls[0],
        walls[1],
        100.0 * (walls[1] - walls[0]) / walls[1],
        f as f64 / 1e6
    );
    let _ = std::fs::remove_dir_all(&dir);
    Ok(())
}

/// Runs the named benchmark group.
pub fn bench(root: &Path, what: &str) -> anyhow::Result<()> {
    match what {
        "dem" => dem(root),
        "fluid" => fluid(root),
        "pore" => pore(None),
        "coupled" => coupled(),
        "output" => output(),
        "all" => dem(root)
            .and_then(|()| fluid(root))
            .and_then(|()| coupled()),
        other => {
            anyhow::bail!("unknown bench `{other}` (known: dem, fluid, pore, coupled, output, all)")
        }
    }
}
