//! Profiling driver (not a criterion bench): runs the settled deck with the contact-only driver
//! for `RODFLOW_STEPS` steps (default 2000) on `RODFLOW_THREADS` threads (default 1) and prints
//! sphere-steps per second (wall and CPU time), for `perf record` / `valgrind --tool=callgrind`.
//! `RODFLOW_SYSTEM=5`: the settled `DemSystem` on 1, 2, 1, 2 threads, each step timed alone:
//! quantiles of the step time (rebuild steps are the top ~2 %) and context switches per step.

use glam::DVec3;

use bench_cases::dem;

fn env(name: &str, default: u64) -> u64 {
    std::env::var(name)
        .ok()
        .and_then(|v| v.parse().ok())
        .unwrap_or(default)
}

fn cpu_seconds() -> f64 {
    // utime + stime of this process from /proc (Linux), in clock ticks of 100 Hz.
    std::fs::read_to_string("/proc/self/stat")
        .ok()
        .and_then(|s| {
            let rest = s.rsplit(')').next()?.to_string();
            let f: Vec<&str> = rest.split_whitespace().collect();
            Some((f.get(11)?.parse::<f64>().ok()? + f.get(12)?.parse::<f64>().ok()?) / 100.0)
        })
        .unwrap_or(f64::NAN)
}

/// Voluntary and involuntary context switches of all this process's threads so far (Linux).
fn ctx_switches() -> (u64, u64) {
    let mut v = (0, 0);
    for e in std::fs::read_dir("/proc/self/task")
        .into_iter()
        .flatten()
        .flatten()
    {
        let st = std::fs::read_to_string(e.path().join("status")).unwrap_or_default();
        for l in st.lines() {
            let n = |l: &str| {
                l.split_whitespace()
                    .nth(1)
                    .and_then(|x| x.parse::<u64>().ok())
                    .unwrap_or(0)
            };
            if l.starts_with("voluntary_ctxt_switches") {
                v.0 += n(l);
            }
            if l.starts_with("nonvoluntary_ctxt_switches") {
                v.1 += n(l);
            }
        }
    }
    v
}

/// Times `steps` steps of `sys` on `threads` threads and prints the rate, wall ns per
/// sphere-step (timed steps only) and CPU ns per sphere-step (including the warm-up).
fn timed(label: &str, sys: &mut dem_bonds::DemSystem, steps: u64, threads: usize) {
    let c0 = cpu_seconds();
    let rate = dem::sphere_steps_per_second(sys, steps, threads).expect("run");
    let cpu = cpu_seconds() - c0;
    let ss = sys.spheres().len() as f64 * (steps + dem::WARMUP_STEPS) as f64;
    let c = sys.contact_stats().unwrap_or_default();
    println!(
        "{label}, {threads} thread(s), {steps} steps: {rate:.3e} sphere-steps/s ({:.1} ns wall, {:.1} ns CPU per sphere-step incl. {} warm-up steps); {} pair, {} wall contacts",
        1e9 / rate,
        cpu / ss * 1e9,
        dem::WARMUP_STEPS,
        c.pair_contacts,
        c.wall_contacts,
    );
}

fn main() {
    if std::env::args().any(|a| a == "--list" || a == "--test") {
        return;
    }
    let steps = env("RODFLOW_STEPS", 2000);
    let threads = env("RODFLOW_THREADS", 1) as usize;
    match env("RODFLOW_SYSTEM", 0) {
        4 => rods(steps),
        5 => step_times(steps),
        3 => settled_system(steps),
        1 | 2 => system_from_insertion(steps, threads),
        _ if env("RODFLOW_FRESH", 0) == 1 => contact_only_at_insertion(steps),
        _ => contact_only_settled(steps, threads),
    }
}

/// `RODFLOW_SYSTEM=4`: bench 2 (1000 rods × 20 spheres after 2000 warm-up steps) on 1, 2, 1, 2
/// threads.
fn rods(steps: u64) {
    let mut warm = dem::rods_system(1000, 20).expect("rods");
    warm.advance(2000).expect("warm-up");
    for threads in [1, 2, 1, 2] {
        let mut sys = warm.clone();
        timed("rods", &mut sys, steps, threads);
    }
}

/// `RODFLOW_SYSTEM=5`: the settled `DemSystem` on 1, 2, 1, 2 threads, each step timed alone.
fn step_times(steps: u64) {
    let settled = dem::settled_deck(dem::DECK_SPHERES, 15_000).expect("deck");
    for threads in [1usize, 2, 1, 2] {
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build()
            .expect("pool");
        let mut sys = settled.clone();
        let mut cs = (0, 0);
        let mut rebuilds = 0u64;
        let mut t: Vec<f64> = pool.install(|| {
            sys.advance(200).expect("warm-up");
            cs = ctx_switches();
            let r = (0..steps)
                .map(|_| {
                    let t0 = std::time::Instant::now();
                    let st = sys.step().expect("step");
                    rebuilds += st.contacts.is_some_and(|c| c.rebuilt) as u64;
                    t0.elapsed().as_secs_f64() * 1e6
                })
                .collect::<Vec<f64>>();
            let c = ctx_switches();
            cs = (c.0 - cs.0, c.1 - cs.1);
            r
        });
        println!(
            "context switches per step: voluntary {:.2}, involuntary {:.2}; {rebuilds} list rebuilds in {steps} steps",
            cs.0 as f64 / steps as f64,
            cs.1 as f64 / steps as f64
        );
        let sum: f64 = t.iter().sum();
        t.sort_by(f64::total_cmp);
        let q = |f: f64| t[((t.len() - 1) as f64 * f) as usize];
        println!(
            "threads {threads}: mean {:.1} us, p10 {:.1} p50 {:.1} p90 {:.1} p99 {:.1} max {:.1}; sum of steps below p50*1.2: {:.1}%",
            sum / t.len() as f64,
            q(0.1),
            q(0.5),
            q(0.9),
            q(0.99),
            q(1.0),
            100.0 * t.iter().filter(|&&x| x < q(0.5) * 1.2).sum::<f64>() / sum
        );
    }
}

/// `RODFLOW_SYSTEM=3`: the full `DemSystem` on the settled deck (as `cargo xtask bench dem`):
/// `RODFLOW_THREADS` (a comma list of thread counts), or 1, 2, 1, 2 threads on clones of one
/// settled state when it is unset.
fn settled_system(steps: u64) {
    let settled = dem::settled_deck(dem::DECK_SPHERES, 15_000).expect("deck");
    let list: Vec<usize> = match std::env::var("RODFLOW_THREADS") {
        Ok(t) => t.split(',').filter_map(|x| x.trim().parse().ok()).collect(),
        Err(_) => vec![1, 2, 1, 2],
    };
    for threads in list {
        let mut sys = settled.clone();
        timed("DemSystem settled", &mut sys, steps, threads);
    }
}

/// `RODFLOW_SYSTEM=1` or `2`: the full `DemSystem` step on the deck from insertion (falling
/// spheres, few contacts; the deck's 20000 steps settle it).
fn system_from_insertion(steps: u64, threads: usize) {
    let mut sys = dem::deck_system(dem::DECK_SPHERES).expect("deck");
    timed("DemSystem from insertion", &mut sys, steps, threads);
}

/// `RODFLOW_FRESH=1`: the contact-only driver on the deck at insertion (compare with
/// `RODFLOW_SYSTEM=1`).
fn contact_only_at_insertion(steps: u64) {
    let mut s = dem::deck_spheres(dem::DECK_SPHERES);
    let mut model = dem::deck_contact_model();
    let g = DVec3::new(0.0, 0.0, -9.81);
    let (c0, t0) = (cpu_seconds(), std::time::Instant::now());
    for _ in 0..steps {
        dem::contact_only_step(&mut model, &mut s, dem::DECK_DT, g);
    }
    let (wall, cpu) = (t0.elapsed().as_secs_f64(), cpu_seconds() - c0);
    let ss = s.len() as f64 * steps as f64;
    println!(
        "contact-only at insertion, {steps} steps: {:.1} ns wall, {:.1} ns CPU per sphere-step",
        wall / ss * 1e9,
        cpu / ss * 1e9
    );
}

/// The default: the contact-only driver on the settled deck (`RODFLOW_SORT=1`: storage in
/// the neighbour list's cell order).
fn contact_only_settled(steps: u64, threads: usize) {
    let (mut s, mut model) = dem::settled_deck_contacts(dem::DECK_SPHERES, dem::DECK_SETTLE_STEPS);
    let g = DVec3::new(0.0, 0.0, -9.81);
    if env("RODFLOW_SORT", 0) == 1 {
        // Storage in the neighbour list's cell order (what a periodic spatial sort gives).
        let order: Vec<usize> = model
            .neighbor()
            .order()
            .iter()
            .map(|&k| k as usize)
            .collect();
        let p = |v: &Vec<DVec3>| order.iter().map(|&k| v[k]).collect::<Vec<_>>();
        let sorted = dem_bonds::spheres::Spheres {
            id: order.iter().map(|&k| s.id[k]).collect(),
            rod: order.iter().map(|&k| s.rod[k]).collect(),
            material: order.iter().map(|&k| s.material[k]).collect(),
            radius: order.iter().map(|&k| s.radius[k]).collect(),
            mass: order.iter().map(|&k| s.mass[k]).collect(),
            inertia: order.iter().map(|&k| s.inertia[k]).collect(),
            position: p(&s.position),
            velocity: p(&s.velocity),
            omega: p(&s.omega),
            orientation: order.iter().map(|&k| s.orientation[k]).collect(),
            force: p(&s.force),
            torque: p(&s.torque),
            external_force: p(&s.external_force),
            external_torque: p(&s.external_torque),
            fixity: order.iter().map(|&k| s.fixity[k]).collect(),
        };
        s = sorted;
    }
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(threads)
        .build()
        .expect("pool");
    let (c0, t0) = (cpu_seconds(), std::time::Instant::now());
    let rebuilds: u64 = pool.install(|| {
        (0..steps)
            .map(|_| dem::contact_only_step(&mut model, &mut s, dem::DECK_DT, g).rebuilt as u64)
            .sum()
    });
    let (wall, cpu) = (t0.elapsed().as_secs_f64(), cpu_seconds() - c0);
    let ss = s.len() as f64 * steps as f64;
    println!(
        "{threads} thread(s), {steps} steps, {rebuilds} rebuilds: {:.3e} sphere-steps/s wall ({:.1} ns/sphere-step), CPU {:.1} ns/sphere-step",
        ss / wall,
        wall / ss * 1e9,
        cpu / ss * 1e9
    );
}
