//! Benchmark cases shared by the criterion benches (`cargo bench -p dem-bonds`) and
//! `cargo xtask bench dem` (DESIGN §6): the LIGGGHTS anchor deck `anchors/liggghts/settle.in`
//! (8000 Hertz spheres with tangential history and CDT rolling friction settling in an open box),
//! 1000 rods × 20 bonded spheres settling in a box, and neighbour-list builds at growing N.
//!
//! Every case is deterministic (fixed seeds). The figures are sphere-steps per second
//! (`spheres × steps / wall time`), the unit of the LIGGGHTS comparison.

use dem_bonds::error::DemError;
use dem_bonds::material::RodMaterial;
use dem_bonds::neighbor::NeighborList;
use dem_bonds::rod::FreeSphereSpec;
use dem_bonds::spheres::SphereId;
use dem_bonds::system::{DemConfig, DemSystem};
use geometry::{Geometry, Shape, Wall};
use glam::DVec3;
use std::time::Instant;
use validation::bonds::rod_spec;

/// Sphere radius of the anchor deck (m).
pub const DECK_RADIUS: f64 = 0.0015;
/// Time step of the anchor deck (s).
pub const DECK_DT: f64 = 1e-5;
/// Verlet skin of the anchor deck (`neighbor 0.0006 bin`, m).
pub const DECK_SKIN: f64 = 0.0006;
/// Steps the deck runs (the bed has settled by step ~15000).
pub const DECK_SETTLE_STEPS: u64 = 20_000;
/// Number of spheres of the deck.
pub const DECK_SPHERES: usize = 8000;

/// SplitMix64 uniform numbers in [0, 1) (deterministic, dependency-free).
#[derive(Debug, Clone)]
pub struct SplitMix(pub u64);

impl SplitMix {
    /// Next uniform number in [0, 1).
    pub fn next_f64(&mut self) -> f64 {
        self.0 = self.0.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        ((z ^ (z >> 31)) >> 11) as f64 / (1u64 << 53) as f64
    }
}

/// Contact material of the deck: E = 5 MPa, ν = 0.45, e = 0.3, μ = 0.5, μ_r = 0.1.
pub fn deck_contact_material() -> contact_hertz::Material {
    contact_hertz::Material {
        youngs_modulus: 5e6,
        poisson_ratio: 0.45,
        restitution: 0.3,
        friction: 0.5,
        rolling_friction: 0.1,
    }
}

/// Sphere material of the deck (ρ = 2500 kg/m³; bond fields unused by free spheres).
pub fn deck_material() -> RodMaterial {
    RodMaterial {
        bond_youngs_modulus: 5e6,
        poisson_ratio: 0.45,
        density: 2500.0,
        bond_damping: 0.0,
        contact: deck_contact_material(),
        breakage: None,
    }
}

/// Planes `z = 0`, `x = 0`, `x = lx`, `y = 0`, `y = ly` (an open-top box, as the deck's
/// `wall/gran ... primitive` fixes).
pub fn open_box(lx: f64, ly: f64) -> Geometry {
    let plane =
        |name: &str, point: DVec3, normal: DVec3| Wall::new(name, Shape::Plane { point, normal });
    Geometry {
        walls: vec![
            plane("zplane 0", DVec3::ZERO, DVec3::Z),
            plane("xplane 0", DVec3::ZERO, DVec3::X),
            plane("xplane lx", DVec3::new(lx, 0.0, 0.0), -DVec3::X),
            plane("yplane 0", DVec3::ZERO, DVec3::Y),
            plane("yplane ly", DVec3::new(0.0, ly, 0.0), -DVec3::Y),
        ],
    }
}

/// Configuration of the deck: box 0.1 × 0.1 × 0.2 m, gravity 9.81 m/s² along −z, Δt = 1e-5 s,
/// skin 0.6 mm, walls of the sphere material.
pub fn deck_config() -> DemConfig {
    DemConfig {
        domain_min: DVec3::ZERO,
        domain_max: DVec3::new(0.1, 0.1, 0.2),
        gravity: DVec3::new(0.0, 0.0, -9.81),
        dt: DECK_DT,
        allow_unstable_dt: false,
        skin: DECK_SKIN,
        walls: open_box(0.1, 0.1),
        wall_material: deck_contact_material(),
        contacts: true,
        max_speed: None,
        pair_history: Default::default(),
    }
}

/// `n` non-overlapping centres of radius-`r` spheres placed uniformly at random entirely inside
/// the box `[lo, hi]` (random sequential addition, like `insert/pack ... overlapcheck yes
/// all_in yes`). Gives up after `200 n` rejected draws and returns what it placed.
pub fn random_insertion(n: usize, r: f64, lo: DVec3, hi: DVec3, seed: u64) -> Vec<DVec3> {
    let mut rng = SplitMix(seed);
    let lo_c = lo + DVec3::splat(r);
    let span = (hi - lo - DVec3::splat(2.0 * r)).max(DVec3::ZERO);
    let h = 2.0 * r;
    let dims = (span / h).floor().as_uvec3() + glam::UVec3::ONE;
    let (nx, ny, nz) = (dims.x as usize, dims.y as usize, dims.z as usize);
    let mut cells: Vec<Vec<u32>> = vec![Vec::new(); nx * ny * nz];
    let cell = |x: DVec3| {
        let c = ((x - lo_c) / h).floor();
        (
            (c.x.max(0.0) as usize).min(nx - 1),
            (c.y.max(0.0) as usize).min(ny - 1),
            (c.z.max(0.0) as usize).min(nz - 1),
        )
    };
    let mut out: Vec<DVec3> = Vec::with_capacity(n);
    let mut rejected = 0usize;
    while out.len() < n && rejected < 200 * n.max(1) {
        let x = lo_c + DVec3::new(rng.next_f64(), rng.next_f64(), rng.next_f64()) * span;
        let (cx, cy, cz) = cell(x);
        let mut free = true;
        'scan: for iz in cz.saturating_sub(1)..=(cz + 1).min(nz - 1) {
            for iy in cy.saturating_sub(1)..=(cy + 1).min(ny - 1) {
                for ix in cx.saturating_sub(1)..=(cx + 1).min(nx - 1) {
                    for &j in &cells[ix + nx * (iy + ny * iz)] {
                        if (out[j as usize] - x).length_squared() < h * h {
                            free = false;
                            break 'scan;
                        }
                    }
                }
            }
        }
        if free {
            cells[cx + nx * (cy + ny * cz)].push(out.len() as u32);
            out.push(x);
        } else {
            rejected += 1;
        }
    }
    out
}

/// The deck at insertion: `n` spheres at random in `[0.002, 0.098]² × [0.002, 0.198]`, all
/// moving at −0.5 m/s along z (settle.in, seeds of our own). Orientations are not integrated,
/// as in settle.in (`fix nve/sphere`); [`deck_system_with_orientation`] keeps them.
pub fn deck_system(n: usize) -> Result<DemSystem, DemError> {
    let mut sys = deck_system_with_orientation(n)?;
    sys.set_integrate_orientation(false);
    Ok(sys)
}

/// [`deck_system`] with the orientation quaternions integrated (rodflow's default).
pub fn deck_system_with_orientation(n: usize) -> Result<DemSystem, DemError> {
    let centres = random_insertion(
        n,
        DECK_RADIUS,
        DVec3::new(0.002, 0.002, 0.002),
        DVec3::new(0.098, 0.098, 0.198),
        32_452_867,
    );
    let spheres: Vec<FreeSphereSpec> = centres
        .into_iter()
        .map(|position| FreeSphereSpec {
            material: 0,
            radius: DECK_RADIUS,
            position,
            velocity: DVec3::new(0.0, 0.0, -0.5),
            omega: DVec3::ZERO,
            fixity: Default::default(),
        })
        .collect();
    DemSystem::new(deck_config(), vec![deck_material()], &[], &spheres)
}

/// The deck after `steps` steps of settling (the deck runs 20000; the bed is at rest by
/// ~15000).
pub fn settled_deck(n: usize, steps: u64) -> Result<DemSystem, DemError> {
    let mut sys = deck_system(n)?;
    sys.advance(steps)?;
    Ok(sys)
}

/// Rod material of the rods case: soft rods, E_b = 5 MPa, ν = 0.45, ρ = 2500 kg/m³, bond
/// damping 0.1, contacts as the deck.
pub fn rods_material() -> RodMaterial {
    RodMaterial {
        bond_youngs_modulus: 5e6,
        poisson_ratio: 0.45,
        density: 2500.0,
        bond_damping: 0.1,
        contact: deck_contact_material(),
        breakage: None,
    }
}

/// `n_rods` straight rods of `per_rod` spheres (r = 1.5 mm) stacked as a log pile (layers
/// alternately along x and y, 0.3 mm apart) in an open box of 0.2 × 0.2 m, released at rest
/// under gravity; Δt = 1e-5 s, skin 0.6 mm.
pub fn rods_system(n_rods: usize, per_rod: usize) -> Result<DemSystem, DemError> {
    let r = DECK_RADIUS;
    let l = 0.2;
    let rod_len = 2.0 * r * per_rod as f64;
    let pitch = 2.0 * r + 0.0012;
    let rows = ((l - 2.0 * r) / pitch).floor().max(1.0) as usize;
    let per_row = ((l - 0.002) / (rod_len + 0.002)).floor().max(1.0) as usize;
    let per_layer = rows * per_row;
    let mut rods = Vec::with_capacity(n_rods);
    for k in 0..n_rods {
        let layer = k / per_layer;
        let in_layer = k % per_layer;
        let (row, col) = (in_layer / per_row, in_layer % per_row);
        let z = r + 0.0003 + layer as f64 * (2.0 * r + 0.0003);
        let across = 0.5 * pitch + r + row as f64 * pitch;
        let along = 0.002 + r + col as f64 * (rod_len + 0.002);
        let (start, direction) = if layer % 2 == 0 {
            (DVec3::new(along, across, z), DVec3::X)
        } else {
            (DVec3::new(across, along, z), DVec3::Y)
        };
        rods.push(rod_spec(
            r,
            start,
            direction,
            per_rod,
            DVec3::ZERO,
            Vec::new(),
        ));
    }
    let layers = n_rods.div_ceil(per_layer);
    let config = DemConfig {
        domain_min: DVec3::ZERO,
        domain_max: DVec3::new(l, l, (layers as f64 + 2.0) * (2.0 * r + 0.0003) + 0.01),
        walls: open_box(l, l),
        ..deck_config()
    };
    DemSystem::new(config, vec![rods_material()], &rods, &[])
}

/// Untimed steps run on a copy of the system before timing, so the pool's threads and the
/// machine's cores are busy before the clock starts (on the 2-vCPU benchmark VM the first timed
/// 2-thread run of a process was up to 20 % slower than the next ones without it).
pub const WARMUP_STEPS: u64 = 300;

/// Runs `steps` steps on a rayon pool of `threads` threads and returns sphere-steps per
/// second (wall clock), after [`WARMUP_STEPS`] untimed steps of a copy on the same pool.
pub fn sphere_steps_per_second(
    sys: &mut DemSystem,
    steps: u64,
    threads: usize,
) -> Result<f64, BenchError> {
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(threads)
        .build()
        .map_err(|e| BenchError::ThreadPool(e.to_string()))?;
    let mut warm = sys.clone();
    pool.install(|| warm.advance(WARMUP_STEPS))?;
    drop(warm);
    let n = sys.spheres().len() as f64;
    let t0 = Instant::now();
    pool.install(|| sys.advance(steps))?;
    let secs = t0.elapsed().as_secs_f64();
    Ok(n * steps as f64 / secs)
}

/// A jittered simple-cubic pack of `n` spheres (r = 1.5 mm ± 5 %, lattice pitch 2.05 r, jitter
/// ±0.05 r) filling the cube `[0, neighbor_pack_side(n)]³`, about 3 candidate pairs per sphere
/// with the deck's skin: constant density, so the build cost shows its scaling in N.
pub fn neighbor_pack(n: usize, seed: u64) -> (Vec<DVec3>, Vec<f64>, Vec<SphereId>) {
    let mut rng = SplitMix(seed);
    let side = lattice_side(n);
    let a = 2.05 * DECK_RADIUS;
    let mut x = Vec::with_capacity(n);
    let mut r = Vec::with_capacity(n);
    for k in 0..n {
        let (i, j, l) = (k % side, (k / side) % side, k / (side * side));
        let jitter = DVec3::new(rng.next_f64(), rng.next_f64(), rng.next_f64()) - DVec3::splat(0.5);
        let lattice = DVec3::new(i as f64, j as f64, l as f64) + DVec3::splat(0.5);
        x.push(lattice * a + jitter * (0.1 * DECK_RADIUS));
        r.push(DECK_RADIUS * (0.95 + 0.1 * rng.next_f64()));
    }
    // Shuffle the storage order (a real system is not stored in cell order).
    for k in (1..n).rev() {
        let j = ((rng.next_f64() * (k + 1) as f64) as usize).min(k);
        x.swap(k, j);
        r.swap(k, j);
    }
    let id = (0..n as SphereId).collect();
    (x, r, id)
}

/// Lattice points per axis of [`neighbor_pack`].
fn lattice_side(n: usize) -> usize {
    (n as f64).cbrt().ceil().max(1.0) as usize
}

/// Edge of the cube holding [`neighbor_pack`]`(n)` (m).
pub fn neighbor_pack_side(n: usize) -> f64 {
    lattice_side(n) as f64 * 2.05 * DECK_RADIUS
}

/// Mean wall time (s) of one neighbour-list build of [`neighbor_pack`]`(n)` with the deck's
/// skin and an open box of planes around the pack, over `reps` builds, on a pool of `threads` threads.
pub fn neighbor_build_seconds(n: usize, reps: usize, threads: usize) -> Result<f64, BenchError> {
    let (x, r, id) = neighbor_pack(n, 1);
    let side = neighbor_pack_side(n);
    let walls = open_box(side, side);
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(threads)
        .build()
        .map_err(|e| BenchError::ThreadPool(e.to_string()))?;
    let mut nl = NeighborList::new(DECK_SKIN);
    nl.build(&x, &r, &id, &walls);
    let reps = reps.max(1);
    let t0 = Instant::now();
    pool.install(|| {
        for _ in 0..reps {
            nl.invalidate();
            nl.build(&x, &r, &id, &walls);
        }
    });
    Ok(t0.elapsed().as_secs_f64() / reps as f64)
}

/// Errors of the benchmark drivers.
#[derive(Debug, thiserror::Error)]
pub enum BenchError {
    /// The rayon pool could not be built.
    #[error("bench: rayon thread pool: {0}")]
    ThreadPool(String),
    /// The DEM system failed (set-up or a step).
    #[error("bench: {0}")]
    Dem(#[from] DemError),
}

/// The deck's spheres at insertion as bare [`Spheres`](dem_bonds::Spheres) (ids 0..n,
/// material 0), for the contact-only cases.
pub fn deck_spheres(n: usize) -> dem_bonds::spheres::Spheres {
    let centres = random_insertion(
        n,
        DECK_RADIUS,
        DVec3::new(0.002, 0.002, 0.002),
        DVec3::new(0.098, 0.098, 0.198),
        32_452_867,
    );
    let mut s = dem_bonds::spheres::Spheres::default();
    let m = 4.0 / 3.0 * std::f64::consts::PI * DECK_RADIUS.powi(3) * 2500.0;
    for (k, x) in centres.into_iter().enumerate() {
        s.id.push(k as SphereId);
        s.rod.push(u32::MAX);
        s.material.push(0);
        s.radius.push(DECK_RADIUS);
        s.mass.push(m);
        s.inertia.push(0.4 * m * DECK_RADIUS * DECK_RADIUS);
        s.position.push(x);
        s.velocity.push(DVec3::new(0.0, 0.0, -0.5));
        s.omega.push(DVec3::ZERO);
        s.orientation.push(glam::DQuat::IDENTITY);
        s.force.push(DVec3::ZERO);
        s.torque.push(DVec3::ZERO);
        s.external_force.push(DVec3::ZERO);
        s.external_torque.push(DVec3::ZERO);
        s.fixity.push(Default::default());
    }
    s
}

/// The deck's contact model (walls and skin of settle.in).
pub fn deck_contact_model() -> dem_bonds::contacts::ContactModel {
    dem_bonds::contacts::ContactModel::new(
        vec![deck_contact_material()],
        open_box(0.1, 0.1),
        deck_contact_material(),
        DECK_SKIN,
    )
}

/// One velocity-Verlet step of free spheres under gravity `g` and contacts only (no bonds, no
/// orientation): the contact-only driver of the `contacts` bench. `s.force` / `s.torque` must
/// hold the forces of the current state on entry and hold the new ones on exit.
pub fn contact_only_step(
    model: &mut dem_bonds::contacts::ContactModel,
    s: &mut dem_bonds::spheres::Spheres,
    dt: f64,
    g: DVec3,
) -> dem_bonds::contacts::ContactStats {
    let h = 0.5 * dt;
    for k in 0..s.len() {
        s.velocity[k] += s.force[k] * (h / s.mass[k]);
        s.omega[k] += s.torque[k] * (h / s.inertia[k]);
        s.position[k] += s.velocity[k] * dt;
    }
    let mut force = std::mem::take(&mut s.force);
    let mut torque = std::mem::take(&mut s.torque);
    for (f, &m) in force.iter_mut().zip(&s.mass) {
        *f = g * m;
    }
    torque.fill(DVec3::ZERO);
    let stats = model.accumulate(s, dt, &mut force, &mut torque);
    s.force = force;
    s.torque = torque;
    for k in 0..s.len() {
        s.velocity[k] += s.force[k] * (h / s.mass[k]);
        s.omega[k] += s.torque[k] * (h / s.inertia[k]);
    }
    stats
}

/// Directory for cached bench states: `$CARGO_TARGET_DIR/rodflow-bench`, else the workspace's
/// `target/rodflow-bench`.
pub fn cache_dir() -> std::path::PathBuf {
    let target = std::env::var_os("CARGO_TARGET_DIR")
        .map(std::path::PathBuf::from)
        .unwrap_or_else(|| std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../../target"));
    target.join("rodflow-bench")
}

/// Little-endian binary writer/reader of the contact-only bench state (no extra dependency).
mod state_file {
    use contact_hertz::TangentialHistory;
    use dem_bonds::contacts::{ContactState, PairHistoryRecord, WallHistoryRecord};
    use dem_bonds::spheres::Spheres;
    use glam::DVec3;
    use std::io::{self, Read, Write};

    const MAGIC: &[u8; 8] = b"RFDECK01";

    fn w_u64(w: &mut impl Write, v: u64) -> io::Result<()> {
        w.write_all(&v.to_le_bytes())
    }
    fn w_vec(w: &mut impl Write, v: DVec3) -> io::Result<()> {
        for c in v.to_array() {
            w.write_all(&c.to_bits().to_le_bytes())?;
        }
        Ok(())
    }
    fn r_u64(r: &mut impl Read) -> io::Result<u64> {
        let mut b = [0u8; 8];
        r.read_exact(&mut b)?;
        Ok(u64::from_le_bytes(b))
    }
    fn r_vec(r: &mut impl Read) -> io::Result<DVec3> {
        Ok(DVec3::new(
            f64::from_bits(r_u64(r)?),
            f64::from_bits(r_u64(r)?),
            f64::from_bits(r_u64(r)?),
        ))
    }

    /// Writes positions, velocities, spins, forces, torques (by storage index) and the state.
    pub fn write(w: &mut impl Write, s: &Spheres, state: &ContactState) -> io::Result<()> {
        w.write_all(MAGIC)?;
        w_u64(w, s.len() as u64)?;
        for k in 0..s.len() {
            for v in [
                s.position[k],
                s.velocity[k],
                s.omega[k],
                s.force[k],
                s.torque[k],
            ] {
                w_vec(w, v)?;
            }
        }
        w_u64(w, state.reference.len() as u64)?;
        for &(id, x) in &state.reference {
            w_u64(w, id)?;
            w_vec(w, x)?;
        }
        w_u64(w, state.pairs.len() as u64)?;
        for p in &state.pairs {
            w_u64(w, p.i)?;
            w_u64(w, p.j)?;
            w_vec(w, p.history.shear)?;
        }
        w_u64(w, state.walls.len() as u64)?;
        for h in &state.walls {
            w_u64(w, h.sphere)?;
            w_u64(w, (h.wall as u64) << 32 | h.feature as u64)?;
            w_vec(w, h.history.shear)?;
        }
        Ok(())
    }

    /// Reads what [`write`] wrote into `s` (which must have the same number of spheres).
    pub fn read(r: &mut impl Read, s: &mut Spheres) -> io::Result<ContactState> {
        let bad = |m: &str| io::Error::new(io::ErrorKind::InvalidData, m.to_string());
        let mut magic = [0u8; 8];
        r.read_exact(&mut magic)?;
        if &magic != MAGIC {
            return Err(bad("not a rodflow deck state"));
        }
        if r_u64(r)? != s.len() as u64 {
            return Err(bad("sphere count differs"));
        }
        for k in 0..s.len() {
            s.position[k] = r_vec(r)?;
            s.velocity[k] = r_vec(r)?;
            s.omega[k] = r_vec(r)?;
            s.force[k] = r_vec(r)?;
            s.torque[k] = r_vec(r)?;
        }
        let mut state = ContactState::default();
        for _ in 0..r_u64(r)? {
            let id = r_u64(r)?;
            state.reference.push((id, r_vec(r)?));
        }
        for _ in 0..r_u64(r)? {
            let (i, j) = (r_u64(r)?, r_u64(r)?);
            let shear = r_vec(r)?;
            state.pairs.push(PairHistoryRecord {
                i,
                j,
                history: TangentialHistory { shear },
            });
        }
        for _ in 0..r_u64(r)? {
            let sphere = r_u64(r)?;
            let wf = r_u64(r)?;
            let shear = r_vec(r)?;
            state.walls.push(WallHistoryRecord {
                sphere,
                wall: (wf >> 32) as u32,
                feature: wf as u32,
                history: TangentialHistory { shear },
            });
        }
        Ok(state)
    }
}

/// The deck settled for `steps` steps by the contact-only driver ([`contact_only_step`]), with
/// its contact model (histories included). Cached in [`cache_dir`] (keyed by `n` and `steps`):
/// the first call settles and writes the file, later calls read it and continue exactly.
pub fn settled_deck_contacts(
    n: usize,
    steps: u64,
) -> (
    dem_bonds::spheres::Spheres,
    dem_bonds::contacts::ContactModel,
) {
    let g = DVec3::new(0.0, 0.0, -9.81);
    let mut s = deck_spheres(n);
    let mut model = deck_contact_model();
    let path = cache_dir().join(format!("deck-contacts-{n}-{steps}.bin"));
    if let Ok(f) = std::fs::File::open(&path) {
        let mut r = std::io::BufReader::new(f);
        if let Ok(state) = state_file::read(&mut r, &mut s)
            && model.import_state(&state, &s).is_ok()
        {
            return (s, model);
        }
        s = deck_spheres(n);
        model = deck_contact_model();
    }
    // Forces of the initial state (history not advanced), then settle.
    let (mut f, mut t) = (vec![DVec3::ZERO; s.len()], vec![DVec3::ZERO; s.len()]);
    for (fk, &m) in f.iter_mut().zip(&s.mass) {
        *fk = g * m;
    }
    model.accumulate(&s, 0.0, &mut f, &mut t);
    s.force = f;
    s.torque = t;
    for _ in 0..steps {
        contact_only_step(&mut model, &mut s, DECK_DT, g);
    }
    let _ = std::fs::create_dir_all(cache_dir());
    if let Ok(f) = std::fs::File::create(&path) {
        let mut w = std::io::BufWriter::new(f);
        let _ = state_file::write(&mut w, &s, &model.export_state());
    }
    (s, model)
}

/// One benchmark figure: the case, the thread count and the rate.
#[derive(Debug, Clone, PartialEq)]
pub struct BenchFigure {
    /// Case name (`settle`, `rods`, `contacts`).
    pub case: &'static str,
    /// Rayon threads.
    pub threads: usize,
    /// Spheres in the case.
    pub spheres: usize,
    /// Steps timed.
    pub steps: u64,
    /// Sphere-steps per second (wall clock).
    pub sphere_steps_per_second: f64,
}

/// The anchor deck settled by `DemSystem` (`settle_steps`, 20000 as the deck), then `steps`
/// steps timed on each thread count (each from the same settled state).
pub fn settle_figures(
    settle_steps: u64,
    steps: u64,
    threads: &[usize],
) -> Result<Vec<BenchFigure>, BenchError> {
    let sys = settled_deck(DECK_SPHERES, settle_steps)?;
    time_system("settle", &sys, steps, threads)
}

/// 1000 rods × 20 spheres after `warmup` steps, then `steps` steps timed on each thread count.
pub fn rods_figures(
    warmup: u64,
    steps: u64,
    threads: &[usize],
) -> Result<Vec<BenchFigure>, BenchError> {
    let mut sys = rods_system(1000, 20)?;
    sys.advance(warmup)?;
    time_system("rods", &sys, steps, threads)
}

/// Times `steps` steps of clones of `sys` on each thread count.
fn time_system(
    case: &'static str,
    sys: &DemSystem,
    steps: u64,
    threads: &[usize],
) -> Result<Vec<BenchFigure>, BenchError> {
    threads
        .iter()
        .map(|&t| {
            let mut s = sys.clone();
            let rate = sphere_steps_per_second(&mut s, steps, t)?;
            Ok(BenchFigure {
                case,
                threads: t,
                spheres: s.spheres().len(),
                steps,
                sphere_steps_per_second: rate,
            })
        })
        .collect()
}

/// The contact model alone on the settled deck ([`settled_deck_contacts`], cached in
/// [`cache_dir`]) stepped by [`contact_only_step`]: `steps` steps timed on each thread count.
pub fn contacts_figures(steps: u64, threads: &[usize]) -> Result<Vec<BenchFigure>, BenchError> {
    let (s0, m0) = settled_deck_contacts(DECK_SPHERES, DECK_SETTLE_STEPS);
    let g = DVec3::new(0.0, 0.0, -9.81);
    threads
        .iter()
        .map(|&t| {
            let (mut s, mut m) = (s0.clone(), m0.clone());
            let pool = rayon::ThreadPoolBuilder::new()
                .num_threads(t)
                .build()
                .map_err(|e| BenchError::ThreadPool(e.to_string()))?;
            let t0 = Instant::now();
            pool.install(|| {
                for _ in 0..steps {
                    contact_only_step(&mut m, &mut s, DECK_DT, g);
                }
            });
            Ok(BenchFigure {
                case: "contacts",
                threads: t,
                spheres: s.len(),
                steps,
                sphere_steps_per_second: s.len() as f64 * steps as f64 / t0.elapsed().as_secs_f64(),
            })
        })
        .collect()
}
