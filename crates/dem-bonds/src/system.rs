//! The DEM system: spheres, bonds, contacts and the velocity-Verlet integrator (seed eq 9,
//! DESIGN §3).
//!
//! # Step
//!
//! One [`DemSystem::step`] of length Δt (velocity Verlet, translation and rotation):
//!
//! 1. half kick `v += F/m Δt/2`, `ω += T/I Δt/2` (isotropic inertia `(2/5) m r²`; held degrees
//!    of freedom keep their velocity), drift `x += v Δt`, orientation `q ← exp(ω Δt) q`
//!    (the rotation by the half-step ω, its Taylor series for small angles, renormalised);
//! 2. forces at `x(t+Δt)` with the half-step velocities: bonds (each bond independently,
//!    [`crate::bonds::evaluate`], increments over Δt), gathered per sphere in bond order; then
//!    contacts (`ContactModel::accumulate`); then the external loads and gravity
//!    (`F_b = m g`), summed per sphere in that fixed order;
//! 3. second half kick with the new forces;
//! 4. stability check: every position, velocity and angular velocity finite and every speed
//!    `|v|` and `|ω| r_p` below the bound (`max_speed`, default `0.5 r_min/Δt`: a sphere that
//!    moves half its radius per step resolves no contact); otherwise [`DemError::Unstable`]
//!    names the sphere and its dominant force channel.
//!
//! External loads are held constant over a step: [`DemSystem::set_external_loads`] updates
//! the stored total force at once, so both half kicks of the next step use the new loads.
//! An implicit linear drag ([`DemSystem::set_external_drag`]) turns each half kick into the
//! exact solution of `m dv/dt = F − c v` over Δt/2 with `F` held, `v ← e v + φ F`
//! (`e = exp(−cΔt/2m)`, `φ = (1 − e)/c`): a fluid load linearised in the sphere velocity
//! stays stable however small the particle response time `m/c` is against Δt. The drag may
//! have an anisotropic translational part ([`DemSystem::set_external_drag_tensor`], a normal
//! lubrication resistance): the kick is then the matrix exponential `v ← E v + Φ F`.
//!
//! # Storage order
//!
//! With contacts on, the sphere storage is re-sorted into the neighbour list's cell order at
//! construction and at every list rebuild (as LAMMPS' and LIGGGHTS' `atom_modify sort`), so a
//! block of storage is a block of space and each thread's sweeps touch their own memory. The
//! storage index of a sphere therefore changes during [`DemSystem::step`]; address spheres by
//! id ([`DemSystem::index_of`], [`Spheres::id`]). Between calls, [`DemSystem::spheres`],
//! [`DemSystem::contact_forces`] and the arrays of [`DemSystem::set_external_loads`] share one
//! order. Without contacts the storage keeps the construction order (rods, then free spheres).
//!
//! # Parallel step
//!
//! Systems of at least 2048 spheres are split into one block per rayon thread, and a step runs
//! as three parallel regions: (1) half kick, drift, orientation and the contact rows with the
//! rebuild test; (2) bond loads and the contacts' boundary layers (`crate::contacts`);
//! (3) per block the contact sums, bond sums, totals, second half kick and stability screen.
//! Each region ends on all threads together (a finished task spins while another is still
//! running), so the pool's workers do not fall asleep between regions; waking a sleeping worker
//! costs about 0.1 ms on the 2-vCPU machine the benchmarks ran on, more than a block's work.
//!
//! # Determinism
//!
//! Each loop computes per element (bond, or sphere) from the previous stage's arrays and
//! sums per sphere in a fixed order (bonds sorted by id pair; the contact model orders its
//! neighbour list by id), so results are bitwise equal for 1 and N rayon threads and
//! independent of the storage order of the spheres ([`DemSystem::reorder`]; tested with
//! contacts in `tests/system_determinism.rs`).

use glam::{DMat3, DQuat, DVec3};
use serde::{Deserialize, Serialize};

use crate::bonds::{Bond, BondEnd, BondLoads, BondParams, BondState, EndMass, evaluate};
use crate::contacts::{ContactModel, ContactStats, EdgeTask, MainTask, PackBlock};
use crate::drag::{drag_half_kick, tensor_half_kick};
use crate::error::{DemError, ForceChannel, Owner, fmt_vec};
use crate::material::{RodMaterial, validate_contact_material};
use crate::neighbor::TopTwo;
use crate::par;
use crate::rod::{FreeSphereSpec, RodSpec, sample_centreline};
use crate::spheres::{Cycles, Fixity, NewSphere, SphereId, Spheres, gather};
use crate::timestep::{
    Criterion, CriterionLimit, RAYLEIGH_FRACTION, TimeStepReport, bond_limits, rayleigh_time,
};

fn default_true() -> bool {
    true
}

/// Configuration of a DEM system.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct DemConfig {
    /// Lower corner of the domain box (m); every sphere must start entirely inside the box.
    pub domain_min: DVec3,
    /// Upper corner of the domain box (m).
    pub domain_max: DVec3,
    /// Body-force acceleration g (m/s²), F_b = m g in eq 9; zero to neglect it (as the seed).
    #[serde(default)]
    pub gravity: DVec3,
    /// Time step Δt (s).
    pub dt: f64,
    /// Accept a Δt above the stability limit ([`crate::timestep`]).
    #[serde(default)]
    pub allow_unstable_dt: bool,
    /// Verlet skin of the contact neighbour list (m), ≥ 0.
    pub skin: f64,
    /// Static walls.
    #[serde(default)]
    pub walls: geometry::Geometry,
    /// Contact material of the walls.
    pub wall_material: contact_hertz::Material,
    /// Compute contacts (false: bonds, loads and gravity only, e.g. an isolated rod).
    #[serde(default = "default_true")]
    pub contacts: bool,
    /// Speed bound of the stability check (m/s); default `0.5 r_min / Δt`.
    #[serde(default)]
    pub max_speed: Option<f64>,
}

/// Energies of the system (J). Contact elastic energy is not included.
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize)]
pub struct EnergyReport {
    /// Σ ½ m v².
    pub translational: f64,
    /// Σ ½ I ω².
    pub rotational: f64,
    /// Σ over intact bonds of the elastic energy ([`crate::bonds::BondParams::elastic_energy`]).
    pub bond_elastic: f64,
    /// Gravitational potential Σ −m g·x (zero at the origin).
    pub gravitational: f64,
    /// Velocity Verlet's leading-order energy offset `(Δt²/8) Σ (|F|²/m + |T|²/I)` over the
    /// free degrees of freedom: `total() − verlet_correction` (the "shadow" energy) is what the
    /// integrator conserves to O(Δt⁴) for conservative forces (exactly for linear springs),
    /// while the physical total oscillates by O((ω Δt)²).
    pub verlet_correction: f64,
}

impl EnergyReport {
    /// Kinetic energy (translational + rotational).
    pub fn kinetic(&self) -> f64 {
        self.translational + self.rotational
    }

    /// Sum of the physical terms (kinetic + bond elastic + gravitational).
    pub fn total(&self) -> f64 {
        self.translational + self.rotational + self.bond_elastic + self.gravitational
    }

    /// `total() − verlet_correction`: the energy velocity Verlet conserves (see the field).
    pub fn shadow_total(&self) -> f64 {
        self.total() - self.verlet_correction
    }
}

/// What one call of [`DemSystem::step`] / [`DemSystem::advance`] did.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct StepStats {
    /// Contact statistics of the last force evaluation (`None` with contacts off).
    pub contacts: Option<ContactStats>,
    /// Bonds broken during the call.
    pub bonds_broken: usize,
}

/// One rod of the system: its spheres have ids `first_id .. first_id + spheres`.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct RodInfo {
    /// Id of the first sphere (sphere 0 along the centreline).
    pub first_id: SphereId,
    /// Number of spheres N.
    pub spheres: usize,
    /// Material index.
    pub material: usize,
}

impl RodInfo {
    /// Id of sphere `k` along the rod.
    pub fn id(&self, k: usize) -> SphereId {
        self.first_id + k as SphereId
    }
}

/// Per-sphere list of incident bonds (CSR), in bond order.
#[derive(Debug, Clone, Default)]
struct Incidence {
    offsets: Vec<usize>,
    entries: Vec<(usize, bool)>,
}

impl Incidence {
    fn build(n: usize, bonds: &[Bond]) -> Self {
        let mut count = vec![0usize; n + 1];
        for b in bonds {
            count[b.ia + 1] += 1;
            count[b.ib + 1] += 1;
        }
        for k in 0..n {
            count[k + 1] += count[k];
        }
        let mut fill = count.clone();
        let mut entries = vec![(0usize, false); count[n]];
        for (bi, b) in bonds.iter().enumerate() {
            entries[fill[b.ia]] = (bi, true);
            fill[b.ia] += 1;
            entries[fill[b.ib]] = (bi, false);
            fill[b.ib] += 1;
        }
        Self {
            offsets: count,
            entries,
        }
    }

    fn of(&self, k: usize) -> &[(usize, bool)] {
        &self.entries[self.offsets[k]..self.offsets[k + 1]]
    }
}

/// Spheres, bonds and rods built from specs (shared by [`DemSystem::new`] and
/// [`estimate_time_step`]).
struct Built {
    spheres: Spheres,
    bonds: Vec<Bond>,
    rods: Vec<RodInfo>,
    owners: Vec<Owner>,
}

fn build(
    materials: &[RodMaterial],
    rods: &[RodSpec],
    free: &[FreeSphereSpec],
) -> Result<Built, DemError> {
    for (k, m) in materials.iter().enumerate() {
        m.validate(k)?;
    }
    let mut spheres = Spheres::default();
    let mut bonds = Vec::new();
    let mut infos = Vec::with_capacity(rods.len());
    let mut owners = Vec::new();
    let mut next_id: SphereId = 0;
    for (ri, rod) in rods.iter().enumerate() {
        let rod_err = |field: &str, value: String, reason: String| DemError::InvalidRod {
            rod: ri,
            field: field.to_string(),
            value,
            reason,
        };
        let Some(mat) = materials.get(rod.material) else {
            return Err(rod_err(
                "material",
                rod.material.to_string(),
                format!("no such material (table has {})", materials.len()),
            ));
        };
        if !(rod.radius.is_finite() && rod.radius > 0.0) {
            return Err(rod_err(
                "radius",
                format!("{:e}", rod.radius),
                "must be finite and > 0".into(),
            ));
        }
        for (field, v) in [
            ("velocity", rod.velocity),
            ("angular_velocity", rod.angular_velocity),
        ] {
            if !v.is_finite() {
                return Err(rod_err(field, fmt_vec(v), "must be finite".into()));
            }
        }
        let centres = sample_centreline(&rod.centreline, rod.radius)
            .map_err(|(f, v, r)| rod_err(&f, v, r))?;
        let n = centres.len();
        if let Some(&c) = rod.clamped.iter().find(|&&c| c >= n) {
            return Err(rod_err(
                "clamped",
                c.to_string(),
                format!("index beyond the rod's {n} spheres"),
            ));
        }
        let com = centres.iter().copied().sum::<DVec3>() / n as f64;
        let first = spheres.len();
        let first_id = next_id;
        for (k, &x) in centres.iter().enumerate() {
            let held = rod.clamped.contains(&k);
            let (velocity, omega) = if held {
                (DVec3::ZERO, DVec3::ZERO)
            } else {
                (
                    rod.velocity + rod.angular_velocity.cross(x - com),
                    rod.angular_velocity,
                )
            };
            spheres.push(NewSphere {
                id: next_id,
                rod: ri as u32,
                material: rod.material as u32,
                radius: rod.radius,
                density: mat.density,
                position: x,
                velocity,
                omega,
                fixity: Fixity {
                    translation: held,
                    rotation: held,
                },
            });
            owners.push(Owner::Rod {
                rod: ri as u32,
                index: k as u32,
            });
            next_id += 1;
        }
        for k in 0..n.saturating_sub(1) {
            let (ia, ib) = (first + k, first + k + 1);
            let d = spheres.position[ia] - spheres.position[ib];
            let rest = d.length();
            if rest.is_nan() || rest <= 0.0 {
                return Err(rod_err(
                    "centreline",
                    format!("spheres {k} and {} coincide", k + 1),
                    "bonded spheres need a positive distance".into(),
                ));
            }
            let end = |i: usize| EndMass {
                radius: spheres.radius[i],
                mass: spheres.mass[i],
                inertia: spheres.inertia[i],
            };
            bonds.push(Bond {
                a: spheres.id[ia],
                b: spheres.id[ib],
                rod: ri as u32,
                params: BondParams::new(mat, end(ia), end(ib), rest),
                state: BondState::new(d / rest),
                loads: BondLoads::default(),
                broken: false,
                ia,
                ib,
            });
        }
        infos.push(RodInfo {
            first_id,
            spheres: n,
            material: rod.material,
        });
    }
    for (fi, f) in free.iter().enumerate() {
        let err = |field: &str, value: String, reason: &str| DemError::InvalidSphere {
            index: fi,
            field: field.to_string(),
            value,
            reason: reason.to_string(),
        };
        let Some(mat) = materials.get(f.material) else {
            return Err(err("material", f.material.to_string(), "no such material"));
        };
        if !(f.radius.is_finite() && f.radius > 0.0) {
            return Err(err(
                "radius",
                format!("{:e}", f.radius),
                "must be finite and > 0",
            ));
        }
        for (field, v) in [
            ("position", f.position),
            ("velocity", f.velocity),
            ("omega", f.omega),
        ] {
            if !v.is_finite() {
                return Err(err(field, fmt_vec(v), "must be finite"));
            }
        }
        spheres.push(NewSphere {
            id: next_id,
            rod: u32::MAX,
            material: f.material as u32,
            radius: f.radius,
            density: mat.density,
            position: f.position,
            velocity: if f.fixity.translation {
                DVec3::ZERO
            } else {
                f.velocity
            },
            omega: if f.fixity.rotation {
                DVec3::ZERO
            } else {
                f.omega
            },
            fixity: f.fixity,
        });
        owners.push(Owner::Free { index: fi as u32 });
        next_id += 1;
    }
    Ok(Built {
        spheres,
        bonds,
        rods: infos,
        owners,
    })
}

fn time_step_report(
    materials: &[RodMaterial],
    spheres: &Spheres,
    bonds: &[Bond],
) -> TimeStepReport {
    let mut rayleigh = CriterionLimit {
        criterion: Criterion::Rayleigh,
        limit: f64::INFINITY,
        detail: "no spheres".into(),
    };
    for k in 0..spheres.len() {
        let m = &materials[spheres.material[k] as usize];
        let dt = RAYLEIGH_FRACTION
            * rayleigh_time(
                spheres.radius[k],
                m.density,
                m.contact_shear_modulus(),
                m.contact.poisson_ratio,
            );
        // Ties keep the first sphere (round-off must not pick an arbitrary later one).
        if dt < rayleigh.limit * (1.0 - 1e-12) {
            rayleigh.limit = dt;
            rayleigh.detail = format!(
                "sphere {} (material {}, r_p = {:.4e} m, contact G = {:.4e} Pa)",
                spheres.id[k],
                spheres.material[k],
                spheres.radius[k],
                m.contact_shear_modulus()
            );
        }
    }
    let kinds = [
        Criterion::BondAxial,
        Criterion::BondShearBending,
        Criterion::BondTorsion,
    ];
    let mut bond = kinds.map(|c| CriterionLimit {
        criterion: c,
        limit: f64::INFINITY,
        detail: "no bonds".into(),
    });
    for b in bonds {
        let s = spheres;
        let lim = bond_limits(
            &b.params,
            s.mass[b.ia],
            s.inertia[b.ia],
            s.mass[b.ib],
            s.inertia[b.ib],
        );
        for (c, l) in bond.iter_mut().zip(lim) {
            if l < c.limit * (1.0 - 1e-12) {
                c.limit = l;
                c.detail = format!(
                    "bond ({}, {}) of rod {} (beta = {})",
                    b.a, b.b, b.rod, b.params.beta
                );
            }
        }
    }
    let mut criteria = vec![rayleigh];
    criteria.extend(bond);
    let mut best = 0;
    for (k, c) in criteria.iter().enumerate() {
        if c.limit < criteria[best].limit {
            best = k;
        }
    }
    TimeStepReport {
        limit: criteria[best].limit,
        limiting: criteria[best].criterion,
        criteria,
    }
}

/// The time-step criteria for a system that would be built from these specs, without
/// building it (to choose Δt as a fraction of the limit before [`DemSystem::new`]).
pub fn estimate_time_step(
    materials: &[RodMaterial],
    rods: &[RodSpec],
    free_spheres: &[FreeSphereSpec],
) -> Result<TimeStepReport, DemError> {
    let b = build(materials, rods, free_spheres)?;
    Ok(time_step_report(materials, &b.spheres, &b.bonds))
}

fn validate_config(c: &DemConfig) -> Result<(), DemError> {
    let err = |field: &str, value: String, reason: &str| DemError::InvalidConfig {
        field: field.to_string(),
        value,
        reason: reason.to_string(),
    };
    for (axis, a, b) in [
        ("x", c.domain_min.x, c.domain_max.x),
        ("y", c.domain_min.y, c.domain_max.y),
        ("z", c.domain_min.z, c.domain_max.z),
    ] {
        if !a.is_finite() {
            return Err(err(
                &format!("domain_min.{axis}"),
                a.to_string(),
                "must be finite",
            ));
        }
        if !(b.is_finite() && b > a) {
            return Err(err(
                &format!("domain_max.{axis}"),
                b.to_string(),
                "must be finite and greater than domain_min",
            ));
        }
    }
    if !c.gravity.is_finite() {
        return Err(err("gravity", fmt_vec(c.gravity), "must be finite"));
    }
    if !(c.dt.is_finite() && c.dt > 0.0) {
        return Err(err("dt", c.dt.to_string(), "must be finite and > 0"));
    }
    if !(c.skin.is_finite() && c.skin >= 0.0) {
        return Err(err("skin", c.skin.to_string(), "must be finite and >= 0"));
    }
    if let Some(v) = c.max_speed {
        if !(v.is_finite() && v > 0.0) {
            return Err(err("max_speed", v.to_string(), "must be finite and > 0"));
        }
    }
    validate_contact_material(&c.wall_material)
        .map_err(|(f, v, r)| err(&format!("wall_material.{f}"), v.to_string(), r))?;
    c.walls
        .validate()
        .map_err(|e| err("walls", "(see message)".into(), &e.to_string()))?;
    Ok(())
}

/// The bonded-sphere DEM system.
#[derive(Debug, Clone)]
pub struct DemSystem {
    config: DemConfig,
    materials: Vec<RodMaterial>,
    spheres: Spheres,
    bonds: Vec<Bond>,
    rods: Vec<RodInfo>,
    owners_by_id: Vec<Owner>,
    id_to_index: Vec<usize>,
    incidence: Incidence,
    contacts: Option<ContactModel>,
    bond_force: Vec<DVec3>,
    bond_torque: Vec<DVec3>,
    contact_force: Vec<DVec3>,
    contact_torque: Vec<DVec3>,
    /// Per sphere `[Δt/(2m), Δt/(2I)]`, the half-kick factors (bitwise the quotients the kick
    /// would form; mass, inertia and Δt never change after construction).
    kick: Vec<[f64; 2]>,
    /// Per sphere the implicit linear drag of [`DemSystem::set_external_drag`]:
    /// `[c_v, c_ω]` (empty when no drag was ever set).
    drag: Vec<[f64; 2]>,
    /// Per sphere the exact half kick under that drag, `[e_v, φ_v, e_ω, φ_ω]` with
    /// `v ← e_v v + φ_v F` (module docs, "External loads"); empty without drag.
    drag_kick: Vec<[f64; 4]>,
    /// Per sphere the anisotropic part `K` of the translational drag
    /// ([`DemSystem::set_external_drag_tensor`]; empty when the drag is scalar).
    drag_tensor: Vec<DMat3>,
    /// Per sphere the exact translational half kick under `c_v I + K`, `[E, Φ]` with
    /// `v ← E v + Φ F`; empty when the drag is scalar.
    tensor_kick: Vec<[DMat3; 2]>,
    /// Per sphere `m g`.
    weight: Vec<DVec3>,
    last_contacts: Option<ContactStats>,
    report: TimeStepReport,
    max_speed: f64,
    /// Whether the step integrates the orientation quaternions.
    orientation: bool,
    breakable: bool,
    intact_cache: usize,
    time: f64,
    steps: u64,
}

impl DemSystem {
    /// Builds and validates a system: rods (ids assigned rod by rod, along each centreline,
    /// then the free spheres), bonds between neighbours of each rod, the contact model with
    /// the bonded pairs excluded, the time-step report (Δt checked against it) and the forces
    /// of the initial state.
    pub fn new(
        config: DemConfig,
        materials: Vec<RodMaterial>,
        rods: &[RodSpec],
        free_spheres: &[FreeSphereSpec],
    ) -> Result<Self, DemError> {
        validate_config(&config)?;
        let Built {
            spheres,
            bonds,
            rods: infos,
            owners,
        } = build(&materials, rods, free_spheres)?;
        // Domain.
        for (k, owner) in owners.iter().enumerate() {
            let (x, r) = (spheres.position[k], spheres.radius[k]);
            let lo = x - DVec3::splat(r);
            let hi = x + DVec3::splat(r);
            if lo.cmplt(config.domain_min).any() || hi.cmpgt(config.domain_max).any() {
                return Err(DemError::OutsideDomain {
                    id: spheres.id[k],
                    owner: *owner,
                    position: x,
                    radius: r,
                    min: config.domain_min,
                    max: config.domain_max,
                });
            }
        }
        check_overlaps(&spheres, &bonds, &owners)?;
        check_wall_overlaps(&spheres, &owners, &config.walls)?;
        let report = time_step_report(&materials, &spheres, &bonds);
        if config.dt > report.limit && !config.allow_unstable_dt {
            return Err(DemError::TimeStepTooLarge {
                dt: config.dt,
                limit: report.limit,
                criterion: report.limiting,
            });
        }
        let r_min = spheres.radius.iter().copied().fold(f64::INFINITY, f64::min);
        let max_speed = config.max_speed.unwrap_or(0.5 * r_min / config.dt);
        let contacts = config.contacts.then(|| {
            let mut c = ContactModel::new(
                materials.iter().map(|m| m.contact).collect(),
                config.walls.clone(),
                config.wall_material,
                config.skin,
            );
            let pairs: Vec<(SphereId, SphereId)> = bonds.iter().map(|b| (b.a, b.b)).collect();
            c.set_excluded_pairs(&pairs);
            c
        });
        let n = spheres.len();
        let incidence = Incidence::build(n, &bonds);
        let breakable = bonds.iter().any(|b| b.params.breakage.is_some());
        let id_to_index = (0..n).collect();
        let intact = bonds.len();
        let mut sys = Self {
            config,
            materials,
            spheres,
            bonds,
            rods: infos,
            owners_by_id: owners,
            id_to_index,
            incidence,
            contacts,
            bond_force: vec![DVec3::ZERO; n],
            bond_torque: vec![DVec3::ZERO; n],
            contact_force: vec![DVec3::ZERO; n],
            contact_torque: vec![DVec3::ZERO; n],
            kick: Vec::new(),
            drag: Vec::new(),
            drag_kick: Vec::new(),
            drag_tensor: Vec::new(),
            tensor_kick: Vec::new(),
            weight: Vec::new(),
            last_contacts: None,
            report,
            max_speed,
            orientation: true,
            breakable,
            intact_cache: intact,
            time: 0.0,
            steps: 0,
        };
        sys.rebuild_constants();
        let blocks = sys.blocks_wanted();
        let rebuilt = sys.refresh_contacts(blocks);
        sys.forces(0.0, blocks, false, rebuilt);
        Ok(sys)
    }

    /// The configuration.
    pub fn config(&self) -> &DemConfig {
        &self.config
    }

    /// The material table.
    pub fn materials(&self) -> &[RodMaterial] {
        &self.materials
    }

    /// Time step Δt (s).
    pub fn dt(&self) -> f64 {
        self.config.dt
    }

    /// Simulated time (s).
    pub fn time(&self) -> f64 {
        self.time
    }

    /// Number of steps taken.
    pub fn step_count(&self) -> u64 {
        self.steps
    }

    /// The spheres (storage order, which changes at neighbour-list rebuilds when contacts are
    /// on: module docs, "Storage order"; use [`DemSystem::index_of`] to find an id).
    pub fn spheres(&self) -> &Spheres {
        &self.spheres
    }

    /// The bonds, sorted by id pair.
    pub fn bonds(&self) -> &[Bond] {
        &self.bonds
    }

    /// The rods, in the order of their specs.
    pub fn rods(&self) -> &[RodInfo] {
        &self.rods
    }

    /// Storage index of sphere `id`.
    pub fn index_of(&self, id: SphereId) -> Option<usize> {
        self.id_to_index.get(id as usize).copied()
    }

    /// Which rod (and place along it) or free sphere `id` is.
    pub fn owner_of(&self, id: SphereId) -> Option<Owner> {
        self.owners_by_id.get(id as usize).copied()
    }

    /// The time-step criteria and the limiting one (eq 11, REFERENCES B6).
    pub fn stable_dt(&self) -> &TimeStepReport {
        &self.report
    }

    /// Speed bound of the stability check (m/s).
    pub fn max_speed(&self) -> f64 {
        self.max_speed
    }

    /// Contact forces (sphere–sphere and sphere–wall) of the last force evaluation, per sphere
    /// in storage order (N).
    pub fn contact_forces(&self) -> &[DVec3] {
        &self.contact_force
    }

    /// Contact torques of the last force evaluation, per sphere in storage order (N m).
    pub fn contact_torques(&self) -> &[DVec3] {
        &self.contact_torque
    }

    /// Contact statistics of the last force evaluation (`None` with contacts off).
    pub fn contact_stats(&self) -> Option<ContactStats> {
        self.last_contacts
    }

    /// Sets the external force and torque of every sphere (indexed like [`DemSystem::spheres`];
    /// the fluid's loads, eq 4). They are held until the next call.
    pub fn set_external_loads(
        &mut self,
        force: &[DVec3],
        torque: &[DVec3],
    ) -> Result<(), DemError> {
        let n = self.spheres.len();
        for (name, v) in [("external_force", force), ("external_torque", torque)] {
            if v.len() != n {
                return Err(DemError::InvalidInput {
                    field: format!("{name}.len()"),
                    value: v.len().to_string(),
                    reason: format!("must equal the number of spheres {n}"),
                });
            }
            if let Some(k) = v.iter().position(|x| !x.is_finite()) {
                return Err(DemError::InvalidInput {
                    field: format!("{name}[{k}]"),
                    value: fmt_vec(v[k]),
                    reason: format!("must be finite (sphere id {})", self.spheres.id[k]),
                });
            }
        }
        self.spheres.external_force.copy_from_slice(force);
        self.spheres.external_torque.copy_from_slice(torque);
        self.assemble_totals();
        Ok(())
    }

    /// Sets an implicit linear drag per sphere (indexed like [`DemSystem::spheres`]): from now
    /// on the total force is `F − c_v v` and the torque `T − c_ω ω`, with `F`, `T` the sums of
    /// the module docs, integrated exactly over each half kick (`v ← e v + φ F`,
    /// `e = exp(−c Δt/2m)`, `φ = (1 − e)/c`), so a drag of any strength is stable. This is how a
    /// coupler holds the fluid's loads linearised in the sphere velocity across DEM substeps,
    /// `F_f(v) = F_n − C (v − v_n)` (DESIGN §1): pass `F_n + C v_n` as the external force and
    /// `C` here. A zero coefficient gives the plain kick bit for bit. Coefficients are in
    /// kg/s and kg m²/s, finite and ≥ 0.
    pub fn set_external_drag(
        &mut self,
        translational: &[f64],
        rotational: &[f64],
    ) -> Result<(), DemError> {
        let n = self.spheres.len();
        for (name, v) in [
            ("external_drag.translational", translational),
            ("external_drag.rotational", rotational),
        ] {
            if v.len() != n {
                return Err(DemError::InvalidInput {
                    field: format!("{name}.len()"),
                    value: v.len().to_string(),
                    reason: format!("must equal the number of spheres {n}"),
                });
            }
            if let Some(k) = v.iter().position(|x| !(x.is_finite() && *x >= 0.0)) {
                return Err(DemError::InvalidInput {
                    field: format!("{name}[{k}]"),
                    value: v[k].to_string(),
                    reason: format!("must be finite and >= 0 (sphere id {})", self.spheres.id[k]),
                });
            }
        }
        self.drag = translational
            .iter()
            .zip(rotational)
            .map(|(&cv, &cw)| [cv, cw])
            .collect();
        self.drag_tensor.clear();
        self.rebuild_constants();
        Ok(())
    }

    /// Sets an implicit linear drag with an anisotropic translational part: the total force
    /// is `F − (c_v I + K) v` and the torque `T − c_ω ω`, integrated exactly over each half
    /// kick (`v ← E v + Φ F`, `E = exp(−(c_v I + K) Δt/2m)`, `Φ = (c_v I + K)⁻¹ (I − E)`, through
    /// the eigen-decomposition of `K`). This is how a coupler holds a normal lubrication
    /// resistance `Σ c_k n_k n_kᵀ` (which resists approach along `n_k` only) beside the
    /// isotropic self-resistance. `K` must be symmetric, finite and positive semi-definite
    /// (kg/s); `c_v`, `c_ω` as in [`DemSystem::set_external_drag`].
    pub fn set_external_drag_tensor(
        &mut self,
        translational: &[f64],
        anisotropic: &[DMat3],
        rotational: &[f64],
    ) -> Result<(), DemError> {
        let n = self.spheres.len();
        if anisotropic.len() != n {
            return Err(DemError::InvalidInput {
                field: "external_drag.anisotropic.len()".into(),
                value: anisotropic.len().to_string(),
                reason: format!("must equal the number of spheres {n}"),
            });
        }
        for (k, m) in anisotropic.iter().enumerate() {
            let bad = |reason: &str| DemError::InvalidInput {
                field: format!("external_drag.anisotropic[{k}]"),
                value: format!("{m:?}"),
                reason: format!("{reason} (sphere id {})", self.spheres.id[k]),
            };
            if !m.is_finite() {
                return Err(bad("must be finite"));
            }
            let scale = m
                .abs()
                .to_cols_array()
                .iter()
                .fold(0.0f64, |a, &x| a.max(x));
            if !(*m - m.transpose()).abs_diff_eq(DMat3::ZERO, 1e-12 * scale) {
                return Err(bad("must be symmetric"));
            }
            let (lambda, _) = crate::drag::symmetric_eigen(*m);
            if lambda.iter().any(|&l| l < -1e-12 * scale) {
                return Err(bad("must be positive semi-definite"));
            }
        }
        self.set_external_drag(translational, rotational)?;
        if anisotropic.iter().any(|m| *m != DMat3::ZERO) {
            self.drag_tensor = anisotropic.to_vec();
            self.rebuild_constants();
        }
        Ok(())
    }

    /// The anisotropic translational drag `K` per sphere set by
    /// [`DemSystem::set_external_drag_tensor`] (empty when the drag is scalar).
    pub fn external_drag_tensor(&self) -> &[DMat3] {
        &self.drag_tensor
    }

    /// The implicit drag coefficients `[c_v, c_ω]` per sphere set by
    /// [`DemSystem::set_external_drag`] (empty if never set).
    pub fn external_drag(&self) -> &[[f64; 2]] {
        &self.drag
    }

    /// Turns the integration of the orientation quaternions on (the default) or off. They are
    /// outputs only: no force depends on them, so trajectories are bitwise the same either way
    /// and only [`Spheres::orientation`] stops changing. Off matches LIGGGHTS' `fix nve/sphere`,
    /// which integrates x, v and ω but no orientation (the benchmark deck uses it so).
    pub fn set_integrate_orientation(&mut self, on: bool) {
        self.orientation = on;
    }

    /// Whether the orientation quaternions are integrated
    /// ([`DemSystem::set_integrate_orientation`]).
    pub fn integrates_orientation(&self) -> bool {
        self.orientation
    }

    /// Holds or releases the degrees of freedom of sphere `id` (held ones keep their current
    /// velocity; set a clamp on a sphere at rest).
    pub fn set_fixity(&mut self, id: SphereId, fixity: Fixity) -> Result<(), DemError> {
        let k = self.index_of(id).ok_or_else(|| DemError::InvalidInput {
            field: "id".into(),
            value: id.to_string(),
            reason: "no such sphere".into(),
        })?;
        self.spheres.fixity[k] = fixity;
        Ok(())
    }

    /// Sets the velocity and angular velocity of sphere `id` (initial conditions).
    pub fn set_velocity(
        &mut self,
        id: SphereId,
        velocity: DVec3,
        omega: DVec3,
    ) -> Result<(), DemError> {
        let k = self.index_of(id).ok_or_else(|| DemError::InvalidInput {
            field: "id".into(),
            value: id.to_string(),
            reason: "no such sphere".into(),
        })?;
        for (name, v) in [("velocity", velocity), ("omega", omega)] {
            if !v.is_finite() {
                return Err(DemError::InvalidInput {
                    field: name.into(),
                    value: fmt_vec(v),
                    reason: "must be finite".into(),
                });
            }
        }
        self.spheres.velocity[k] = velocity;
        self.spheres.omega[k] = omega;
        Ok(())
    }

    /// Reorders the sphere storage: slot `j` receives the sphere now in slot `order[j]`.
    /// Ids, bonds and histories are unchanged; trajectories by id are bitwise the same. With
    /// contacts on, the next step sorts the storage back into cell order (module docs,
    /// "Storage order").
    pub fn reorder(&mut self, order: &[usize]) -> Result<(), DemError> {
        let n = self.spheres.len();
        let bad = |reason: String| DemError::InvalidInput {
            field: "order".into(),
            value: format!("{} entries", order.len()),
            reason,
        };
        if order.len() != n {
            return Err(bad(format!("must have one entry per sphere ({n})")));
        }
        let mut seen = vec![false; n];
        for &k in order {
            if k >= n || seen[k] {
                return Err(bad(format!(
                    "entry {k} out of range or repeated: not a permutation"
                )));
            }
            seen[k] = true;
        }
        let contact_state = self.contacts.as_ref().map(|c| c.export_state());
        self.spheres.permute(order);
        gather(&mut self.bond_force, order);
        gather(&mut self.bond_torque, order);
        gather(&mut self.contact_force, order);
        gather(&mut self.contact_torque, order);
        if !self.drag.is_empty() {
            gather(&mut self.drag, order);
        }
        if !self.drag_tensor.is_empty() {
            gather(&mut self.drag_tensor, order);
        }
        self.rebuild_constants();
        self.reindex_after_permute();
        if let (Some(c), Some(state)) = (self.contacts.as_mut(), contact_state) {
            c.import_state(&state, &self.spheres)
                .map_err(|e| DemError::InvalidInput {
                    field: "order".into(),
                    value: format!("{} entries", order.len()),
                    reason: format!("contact state could not follow the reorder: {e}"),
                })?;
        }
        Ok(())
    }

    /// Energies of the current state.
    pub fn energy(&self) -> EnergyReport {
        let s = &self.spheres;
        let g = self.config.gravity;
        let mut e = EnergyReport::default();
        for k in 0..s.len() {
            e.translational += 0.5 * s.mass[k] * s.velocity[k].length_squared();
            e.rotational += 0.5 * s.inertia[k] * s.omega[k].length_squared();
            e.gravitational -= s.mass[k] * g.dot(s.position[k]);
            if !s.fixity[k].translation {
                e.verlet_correction += s.force[k].length_squared() / s.mass[k];
            }
            if !s.fixity[k].rotation {
                e.verlet_correction += s.torque[k].length_squared() / s.inertia[k];
            }
        }
        e.verlet_correction *= self.config.dt * self.config.dt / 8.0;
        for b in self.bonds.iter().filter(|b| !b.broken) {
            let r = (s.position[b.ia] - s.position[b.ib]).length();
            e.bond_elastic += b.params.elastic_energy(&b.state, r);
        }
        e
    }

    /// Advances `n` steps; stops at the first error.
    pub fn advance(&mut self, n: u64) -> Result<StepStats, DemError> {
        let mut stats = StepStats {
            contacts: self.last_contacts,
            bonds_broken: 0,
        };
        for _ in 0..n {
            let s = self.step()?;
            stats.contacts = s.contacts;
            stats.bonds_broken += s.bonds_broken;
        }
        Ok(stats)
    }

    /// Rebuilds the per-sphere constants of the integrator (the half-kick factors and weights).
    fn rebuild_constants(&mut self) {
        let h = 0.5 * self.config.dt;
        let g = self.config.gravity;
        let s = &self.spheres;
        self.kick = (0..s.len())
            .map(|k| [h / s.mass[k], h / s.inertia[k]])
            .collect();
        self.weight = s.mass.iter().map(|&m| m * g).collect();
        self.drag_kick = self
            .drag
            .iter()
            .enumerate()
            .map(|(k, &[cv, cw])| {
                let (ev, pv) = drag_half_kick(cv, s.mass[k], h);
                let (ew, pw) = drag_half_kick(cw, s.inertia[k], h);
                [ev, pv, ew, pw]
            })
            .collect();
        self.tensor_kick = self
            .drag_tensor
            .iter()
            .enumerate()
            .map(|(k, &m)| {
                let (e, phi) = tensor_half_kick(self.drag[k][0], m, s.mass[k], h);
                [e, phi]
            })
            .collect();
    }

    /// Number of blocks the step's sweeps are split into: the rayon pool's threads for systems
    /// of at least [`par::PAR_THRESHOLD`] spheres, else 1 (the results do not depend on it).
    fn blocks_wanted(&self) -> usize {
        if self.spheres.len() >= par::PAR_THRESHOLD {
            rayon::current_num_threads().max(1)
        } else {
            1
        }
    }

    /// Storage bounds of the step's blocks: the contact model's slot blocks when the storage is
    /// in slot order, else equal blocks.
    fn block_bounds(&mut self, blocks: usize) -> (Vec<usize>, bool) {
        let n = self.spheres.len();
        match self.contacts.as_mut() {
            Some(c) if c.storage_is_slot_order(n) => {
                c.ensure_plan(blocks);
                (c.block_slots().to_vec(), true)
            }
            _ => (par::even_bounds(n, blocks), false),
        }
    }

    /// Rebuilds the neighbour list if needed, re-sorts the storage into its slot order (module
    /// docs, "Storage order") and packs the contact rows; true when the list was rebuilt.
    fn refresh_contacts(&mut self, blocks: usize) -> bool {
        let n = self.spheres.len();
        let Some(c) = self.contacts.as_mut() else {
            return false;
        };
        let rebuilt = c.prepare(&self.spheres);
        if !c.storage_is_slot_order(n) {
            let order: Vec<usize> = c.neighbor().order().iter().map(|&k| k as usize).collect();
            if order.iter().enumerate().any(|(j, &k)| j != k) {
                self.permute_storage(&order);
            }
            if let Some(c) = self.contacts.as_mut() {
                c.adopt_slot_order();
            }
        }
        if let Some(c) = self.contacts.as_mut() {
            c.ensure_plan(blocks);
            c.pack(&self.spheres, blocks > 1);
        }
        rebuilt
    }

    /// Moves every per-sphere array to the storage order `order` (new index `j` holds the
    /// sphere at old index `order[j]`); bonds and the incidence follow. Ids and every sum are
    /// unchanged.
    fn permute_storage(&mut self, order: &[usize]) {
        // The neighbour list's order is always a permutation; `Cycles::new` checks it.
        let Some(c) = Cycles::new(order) else {
            self.spheres.permute(order);
            gather(&mut self.bond_force, order);
            gather(&mut self.bond_torque, order);
            gather(&mut self.contact_force, order);
            gather(&mut self.contact_torque, order);
            gather(&mut self.kick, order);
            gather(&mut self.weight, order);
            if !self.drag.is_empty() {
                gather(&mut self.drag, order);
                gather(&mut self.drag_kick, order);
            }
            if !self.drag_tensor.is_empty() {
                gather(&mut self.drag_tensor, order);
                gather(&mut self.tensor_kick, order);
            }
            self.reindex_after_permute();
            return;
        };
        self.spheres.permute_cycles(&c);
        rayon::join(
            || {
                c.apply(&mut self.bond_force);
                c.apply(&mut self.bond_torque);
                c.apply(&mut self.contact_force);
            },
            || {
                c.apply(&mut self.contact_torque);
                c.apply(&mut self.kick);
                c.apply(&mut self.weight);
                if !self.drag.is_empty() {
                    c.apply(&mut self.drag);
                    c.apply(&mut self.drag_kick);
                }
                if !self.drag_tensor.is_empty() {
                    c.apply(&mut self.drag_tensor);
                    c.apply(&mut self.tensor_kick);
                }
            },
        );
        self.reindex_after_permute();
    }

    /// Id index, bond ends and incidence after the storage was permuted.
    fn reindex_after_permute(&mut self) {
        for (j, &id) in self.spheres.id.iter().enumerate() {
            self.id_to_index[id as usize] = j;
        }
        for b in &mut self.bonds {
            b.ia = self.id_to_index[b.a as usize];
            b.ib = self.id_to_index[b.b as usize];
        }
        self.incidence = Incidence::build(self.spheres.len(), &self.bonds);
    }

    /// One velocity-Verlet step (module docs).
    pub fn step(&mut self) -> Result<StepStats, DemError> {
        let dt = self.config.dt;
        let blocks = self.blocks_wanted();
        let (bounds, sorted) = self.block_bounds(blocks);
        let moved = self.drift(dt, &bounds, sorted);
        // Two spheres may have closed the skin, or the storage is not in slot order yet (first
        // step after a reorder or a restored state): rebuild, re-sort, repack.
        let rebuilt = (!sorted || moved) && {
            if blocks > 1 {
                par::with_workers_awake(|| self.refresh_contacts(blocks))
            } else {
                self.refresh_contacts(blocks)
            }
        };
        let (bad, broken) = self.forces(dt, blocks, true, rebuilt);
        self.steps += 1;
        self.time += dt;
        if bad {
            self.check_stability()?;
        }
        Ok(StepStats {
            contacts: self.last_contacts,
            bonds_broken: broken,
        })
    }

    /// Phase 1 of a step, per block: half kick, drift, orientation update, and (storage in
    /// slot order) the contact rows with the rebuild test; true when the two largest
    /// displacements since the last list build add up to more than the skin.
    fn drift(&mut self, dt: f64, bounds: &[usize], sorted: bool) -> bool {
        let s = &mut self.spheres;
        let (force, torque, kick, fixity) = (&s.force, &s.torque, &self.kick, &s.fixity);
        let (drag_kick, tensor_kick) = (&self.drag_kick, &self.tensor_kick);
        let (radius, mass, material) = (&s.radius, &s.mass, &s.material);
        let v = par::split_mut(&mut s.velocity, bounds);
        let w = par::split_mut(&mut s.omega, bounds);
        let x = par::split_mut(&mut s.position, bounds);
        let q = par::split_mut(&mut s.orientation, bounds);
        let mut packs: Vec<Option<PackBlock<'_>>> = match self.contacts.as_mut() {
            Some(c) if sorted => c.pack_blocks().into_iter().map(Some).collect(),
            _ => Vec::new(),
        };
        packs.resize_with(bounds.len() - 1, || None);
        let mut items = Vec::with_capacity(bounds.len() - 1);
        for (b, ((((v, w), x), q), pack)) in
            v.into_iter().zip(w).zip(x).zip(q).zip(packs).enumerate()
        {
            items.push((bounds[b], v, w, x, q, pack));
        }
        let orient = self.orientation;
        let moved = par::run_blocks(items, |(k0, v, w, x, q, mut pack)| {
            let n = v.len();
            let (w, x, q) = (&mut w[..n], &mut x[..n], &mut q[..n]);
            let r = k0..k0 + n;
            let (force, torque) = (&force[r.clone()], &torque[r.clone()]);
            let (kick, fixity) = (&kick[r.clone()], &fixity[r.clone()]);
            let drag_kick = if drag_kick.is_empty() {
                &[][..]
            } else {
                &drag_kick[r.clone()]
            };
            let tensor_kick = if tensor_kick.is_empty() {
                &[][..]
            } else {
                &tensor_kick[r.clone()]
            };
            let (radius, mass, material) = (&radius[r.clone()], &mass[r.clone()], &material[r]);
            for i in 0..n {
                let fx = fixity[i];
                if drag_kick.is_empty() {
                    let [hv, hw] = kick[i];
                    if !fx.translation {
                        v[i] += force[i] * hv;
                    }
                    if !fx.rotation {
                        w[i] += torque[i] * hw;
                    }
                } else {
                    let [ev, pv, ew, pw] = drag_kick[i];
                    if !fx.translation {
                        v[i] = match tensor_kick.get(i) {
                            Some([e, phi]) => *e * v[i] + *phi * force[i],
                            None => v[i] * ev + force[i] * pv,
                        };
                    }
                    if !fx.rotation {
                        w[i] = w[i] * ew + torque[i] * pw;
                    }
                }
                x[i] += v[i] * dt;
                if orient && w[i] != DVec3::ZERO {
                    q[i] = (rotation(w[i] * dt) * q[i]).normalize();
                }
                if let Some(p) = pack.as_mut() {
                    p.set(i, x[i], v[i], w[i], radius[i], mass[i], material[i]);
                }
            }
            pack.map(|p| p.moved())
        });
        // The blocks' largest displacements merged in block order (a maximum: the same for
        // any split).
        let mut skin = 0.0;
        let top = moved.into_iter().flatten().fold(None, |acc, (t, s)| {
            skin = s;
            Some(acc.map_or(t, |a: TopTwo| a.merge(t)))
        });
        top.is_some_and(|t| t.exceeds(skin))
    }

    /// Phases 2 and 3 of a step (or the initial evaluation with `kick` false): bond loads and
    /// the contacts' boundary layers, then per block the contact sums, the bond sums, the
    /// totals, the second half kick and the stability screen. Returns (some sphere failed the
    /// screen, bonds broken).
    fn forces(&mut self, dt: f64, blocks: usize, kick: bool, rebuilt: bool) -> (bool, usize) {
        let mut rebuilt = rebuilt;
        let n = self.spheres.len();
        // Phase 2: bonds (equal blocks of bonds) and the contacts' boundary layers, in one
        // region unless bonds can break: then the layers wait for the breakage check (a broken
        // bond rebuilds the list, and a layer evaluated before would advance its histories
        // twice).
        let fuse = !self.breakable;
        let bond_bounds = par::even_bounds(self.bonds.len(), blocks);
        // Seconds of each block's contact work in this step (for the block balance).
        let mut block_secs: Vec<f64> = {
            let s = &self.spheres;
            let end = |k: usize| BondEnd {
                position: s.position[k],
                velocity: s.velocity[k],
                omega: s.omega[k],
            };
            let mut edges: Vec<Option<EdgeTask<'_>>> = match self.contacts.as_mut() {
                Some(c) if fuse => c.edge_tasks(dt).into_iter().map(Some).collect(),
                _ => Vec::new(),
            };
            let chunks = par::split_mut(&mut self.bonds, &bond_bounds);
            let parts = chunks.len().max(edges.len());
            edges.resize_with(parts, || None);
            let mut items: Vec<(Option<&mut [Bond]>, Option<EdgeTask<'_>>)> =
                edges.into_iter().map(|e| (None, e)).collect();
            for (item, chunk) in items.iter_mut().zip(chunks) {
                item.0 = Some(chunk);
            }
            par::run_blocks(items, |(chunk, edge)| {
                let mut secs = 0.0;
                for b in chunk.into_iter().flatten() {
                    if b.broken {
                        continue;
                    }
                    b.loads = evaluate(&b.params, &mut b.state, &end(b.ia), &end(b.ib), dt);
                    if b.exceeds_strength() {
                        b.broken = true;
                        b.loads = BondLoads::default();
                    }
                }
                if let Some(e) = edge {
                    let t0 = std::time::Instant::now();
                    e.run();
                    secs = t0.elapsed().as_secs_f64();
                }
                secs
            })
        };
        let mut broken_now = 0;
        if self.breakable {
            let before = self.excluded_count();
            let after = self.bonds.iter().filter(|b| !b.broken).count();
            broken_now = before - after;
            if broken_now > 0 {
                self.update_exclusions();
                if self.contacts.is_some() {
                    // The broken pairs may touch now: rebuild, re-sort, repack.
                    rebuilt |= self.refresh_contacts(blocks);
                }
            }
            if let Some(c) = self.contacts.as_mut() {
                block_secs = par::run_blocks(c.edge_tasks(dt), |e| {
                    let t0 = std::time::Instant::now();
                    e.run();
                    t0.elapsed().as_secs_f64()
                });
            }
        }
        // Phase 3, per block of storage (= slot blocks with contacts).
        let bounds = match self.contacts.as_ref() {
            Some(c) => c.block_slots().to_vec(),
            None => par::even_bounds(n, blocks),
        };
        let v2max = self.max_speed * self.max_speed * (1.0 - 1e-9);
        let (lo, hi) = (self.config.domain_min, self.config.domain_max);
        let has_bonds = !self.bonds.is_empty();
        let (bonds, inc) = (&self.bonds, &self.incidence);
        let s = &mut self.spheres;
        let (ef, et, weight, kicks, fixity, pos, rad) = (
            &s.external_force,
            &s.external_torque,
            &self.weight,
            &self.kick,
            &s.fixity,
            &s.position,
            &s.radius,
        );
        let (drag_kick, tensor_kick) = (&self.drag_kick, &self.tensor_kick);
        let mut mains: Vec<Option<MainTask<'_>>> = match self.contacts.as_mut() {
            Some(c) => c.main_tasks(dt).into_iter().map(Some).collect(),
            None => Vec::new(),
        };
        mains.resize_with(bounds.len() - 1, || None);
        let bf = par::split_mut(&mut self.bond_force, &bounds);
        let bt = par::split_mut(&mut self.bond_torque, &bounds);
        let cf = par::split_mut(&mut self.contact_force, &bounds);
        let ct = par::split_mut(&mut self.contact_torque, &bounds);
        let f = par::split_mut(&mut s.force, &bounds);
        let t = par::split_mut(&mut s.torque, &bounds);
        let v = par::split_mut(&mut s.velocity, &bounds);
        let w = par::split_mut(&mut s.omega, &bounds);
        let mut items = Vec::with_capacity(bounds.len() - 1);
        for (b, ((((((((bf, bt), cf), ct), f), t), v), w), main)) in bf
            .into_iter()
            .zip(bt)
            .zip(cf)
            .zip(ct)
            .zip(f)
            .zip(t)
            .zip(v)
            .zip(w)
            .zip(mains)
            .enumerate()
        {
            items.push((bounds[b], bf, bt, cf, ct, f, t, v, w, main));
        }
        let results = par::run_blocks(items, |(k0, bf, bt, cf, ct, f, t, v, w, main)| {
            let n = f.len();
            let (bf, bt, t, v, w) = (
                &mut bf[..n],
                &mut bt[..n],
                &mut t[..n],
                &mut v[..n],
                &mut w[..n],
            );
            let r = k0..k0 + n;
            let (ef, et, weight) = (&ef[r.clone()], &et[r.clone()], &weight[r.clone()]);
            let (kicks, fixity) = (&kicks[r.clone()], &fixity[r.clone()]);
            let drag_kick = if drag_kick.is_empty() {
                &[][..]
            } else {
                &drag_kick[r.clone()]
            };
            let tensor_kick = if tensor_kick.is_empty() {
                &[][..]
            } else {
                &tensor_kick[r.clone()]
            };
            let (pos, rad) = (&pos[r.clone()], &rad[r]);
            let mut bad = false;
            // Spheres i0.. of the block whose contact sums `cf`, `ct` are final.
            let mut finish = |i0: usize, cf: &[DVec3], ct: &[DVec3]| {
                for (j, (&c_f, &c_t)) in cf.iter().zip(ct).enumerate() {
                    let i = i0 + j;
                    // Without bonds the bond sums are +0 (never written): the same sums bitwise.
                    let (b_f, b_t) = if has_bonds {
                        let (mut ff, mut tt) = (DVec3::ZERO, DVec3::ZERO);
                        for &(bi, is_a) in inc.of(k0 + i) {
                            let l = &bonds[bi].loads;
                            if is_a {
                                ff += l.force_a;
                                tt += l.torque_a;
                            } else {
                                ff -= l.force_a;
                                tt += l.torque_b;
                            }
                        }
                        bf[i] = ff;
                        bt[i] = tt;
                        (ff, tt)
                    } else {
                        (DVec3::ZERO, DVec3::ZERO)
                    };
                    let fi = (b_f + c_f) + ef[i] + weight[i];
                    let ti = (b_t + c_t) + et[i];
                    f[i] = fi;
                    t[i] = ti;
                    if kick {
                        let fx = fixity[i];
                        if drag_kick.is_empty() {
                            let [hv, hw] = kicks[i];
                            if !fx.translation {
                                v[i] += fi * hv;
                            }
                            if !fx.rotation {
                                w[i] += ti * hw;
                            }
                        } else {
                            let [ev, pv, ew, pw] = drag_kick[i];
                            if !fx.translation {
                                v[i] = match tensor_kick.get(i) {
                                    Some([e, phi]) => *e * v[i] + *phi * fi,
                                    None => v[i] * ev + fi * pv,
                                };
                            }
                            if !fx.rotation {
                                w[i] = w[i] * ew + ti * pw;
                            }
                        }
                        let (x, r) = (pos[i], rad[i]);
                        bad |= !((v[i].length_squared() <= v2max)
                            & (w[i].length_squared() * (r * r) <= v2max)
                            & x.cmpge(lo).all()
                            & x.cmple(hi).all());
                    }
                }
            };
            let t0 = std::time::Instant::now();
            let stats = match main {
                Some(m) => Some(m.run_with(cf, ct, &mut finish)),
                None => {
                    finish(0, &cf[..n], &ct[..n]);
                    None
                }
            };
            (bad, stats, t0.elapsed().as_secs_f64())
        });
        let mut bad = false;
        let mut stats: Option<ContactStats> = None;
        block_secs.resize(results.len(), 0.0);
        for (k, (b, st, secs)) in results.into_iter().enumerate() {
            block_secs[k] += secs;
            bad |= b;
            if let Some(st) = st {
                stats = Some(stats.map_or(st, |a| a.merge(st)));
            }
        }
        if let Some(c) = self.contacts.as_mut() {
            if !rebuilt {
                // (Skipped on rebuild steps: phase 2 may have run twice there.)
                c.record_block_times(&block_secs);
            }
            let mut st = stats.unwrap_or_default();
            st.rebuilt = rebuilt;
            self.last_contacts = Some(st);
        }
        (bad, broken_now)
    }

    /// Number of intact bonds the contact model currently excludes.
    fn excluded_count(&self) -> usize {
        self.intact_cache
    }

    fn update_exclusions(&mut self) {
        let pairs: Vec<(SphereId, SphereId)> = self
            .bonds
            .iter()
            .filter(|b| !b.broken)
            .map(|b| (b.a, b.b))
            .collect();
        self.intact_cache = pairs.len();
        if let Some(c) = self.contacts.as_mut() {
            c.set_excluded_pairs(&pairs);
        }
    }

    /// `force = (bond + contact) + external + m g`, `torque = (bond + contact) + external`.
    fn assemble_totals(&mut self) {
        let s = &mut self.spheres;
        let (bf, bt, cf, ct) = (
            &self.bond_force,
            &self.bond_torque,
            &self.contact_force,
            &self.contact_torque,
        );
        let (ef, et, weight) = (&s.external_force, &s.external_torque, &self.weight);
        par::for_each_mut2(&mut s.force, &mut s.torque, |k, f, t| {
            *f = (bf[k] + cf[k]) + ef[k] + weight[k];
            *t = (bt[k] + ct[k]) + et[k];
        });
    }

    fn check_stability(&self) -> Result<(), DemError> {
        let s = &self.spheres;
        let vmax = self.max_speed;
        let (lo, hi) = (self.config.domain_min, self.config.domain_max);
        let outside = |k: usize| s.position[k].cmplt(lo).any() || s.position[k].cmpgt(hi).any();
        let bad = |k: usize| {
            !(s.position[k].is_finite()
                && s.velocity[k].is_finite()
                && s.omega[k].is_finite()
                && s.velocity[k].length() <= vmax
                && s.omega[k].length() * s.radius[k] <= vmax)
                || outside(k)
        };
        if !par::any(s.len(), bad) {
            return Ok(());
        }
        let unstable = (0..s.len()).any(|k| {
            !(s.position[k].is_finite()
                && s.velocity[k].is_finite()
                && s.omega[k].is_finite()
                && s.velocity[k].length() <= vmax
                && s.omega[k].length() * s.radius[k] <= vmax)
        });
        if !unstable {
            // A well-behaved sphere whose centre crossed the domain box (a missing wall, or an
            // escape through a gap): LIGGGHTS stops with "lost atoms" likewise.
            let k = (0..s.len())
                .filter(|&k| outside(k))
                .min_by_key(|&k| s.id[k])
                .expect("some sphere is outside");
            return Err(DemError::LeftDomain {
                step: self.steps,
                sphere_id: s.id[k],
                owner: self.owners_by_id[s.id[k] as usize],
                position: s.position[k],
                velocity: s.velocity[k],
            });
        }
        // Diagnose: the lowest id with a non-finite state, else the fastest sphere.
        let mut pick: Option<(usize, String)> = None;
        let mut fastest = (f64::NEG_INFINITY, usize::MAX);
        for k in 0..s.len() {
            let what = if !s.position[k].is_finite() {
                Some("non-finite position")
            } else if !s.velocity[k].is_finite() {
                Some("non-finite velocity")
            } else if !s.omega[k].is_finite() {
                Some("non-finite angular velocity")
            } else {
                None
            };
            if let Some(w) = what {
                if pick.as_ref().is_none_or(|(j, _)| s.id[k] < s.id[*j]) {
                    pick = Some((k, w.to_string()));
                }
            }
            let speed = s.velocity[k]
                .length()
                .max(s.omega[k].length() * s.radius[k]);
            if speed > fastest.0 || (speed == fastest.0 && s.id[k] < s.id[fastest.1]) {
                fastest = (speed, k);
            }
        }
        let (k, criterion) = pick.unwrap_or_else(|| {
            let k = fastest.1;
            let (v, wr) = (s.velocity[k].length(), s.omega[k].length() * s.radius[k]);
            let what = if v >= wr {
                format!("speed {v:e} m/s above the bound {vmax:e} m/s")
            } else {
                format!("surface spin speed |omega| r_p = {wr:e} m/s above the bound {vmax:e} m/s")
            };
            (k, what)
        });
        let (channel, magnitude) = self.dominant_channel(k);
        Err(DemError::Unstable {
            step: self.steps,
            sphere_id: s.id[k],
            owner: self.owners_by_id[s.id[k] as usize],
            position: s.position[k],
            criterion,
            channel,
            magnitude,
        })
    }

    /// The channel with the largest force-equivalent magnitude on sphere `k` (torques as
    /// |M|/r_p; non-finite counts as infinite).
    fn dominant_channel(&self, k: usize) -> (ForceChannel, f64) {
        let s = &self.spheres;
        let r = s.radius[k];
        let (mut normal, mut shear, mut lever, mut bending, mut twist) = (
            DVec3::ZERO,
            DVec3::ZERO,
            DVec3::ZERO,
            DVec3::ZERO,
            DVec3::ZERO,
        );
        for &(bi, is_a) in self.incidence.of(k) {
            let l = &self.bonds[bi].loads;
            let sign = if is_a { 1.0 } else { -1.0 };
            normal += sign * l.normal;
            shear += sign * l.shear;
            bending += sign * l.bending;
            twist += sign * l.twist;
            let torque = if is_a { l.torque_a } else { l.torque_b };
            lever += torque - sign * (l.bending + l.twist);
        }
        let mag = |x: f64| if x.is_finite() { x } else { f64::INFINITY };
        let channels = [
            (ForceChannel::BondNormal, normal.length()),
            (ForceChannel::BondShear, shear.length() + lever.length() / r),
            (ForceChannel::BondBending, bending.length() / r),
            (ForceChannel::BondTorsion, twist.length() / r),
            (
                ForceChannel::Contact,
                self.contact_force[k].length() + self.contact_torque[k].length() / r,
            ),
            (
                ForceChannel::External,
                s.external_force[k].length() + s.external_torque[k].length() / r,
            ),
            (
                ForceChannel::Gravity,
                s.mass[k] * self.config.gravity.length(),
            ),
        ];
        let mut best = (channels[0].0, mag(channels[0].1));
        for &(c, m) in &channels[1..] {
            if mag(m) > best.1 {
                best = (c, mag(m));
            }
        }
        best
    }
}

/// Rejects any pair of spheres, not bonded to each other, whose centres are closer than the
/// sum of their radii (1e-9 relative tolerance for touching spheres). Linked cells of size
/// 2 r_max; the reported pair is the first found in id order.
/// The unit quaternion of the rotation by the vector `phi` (angle `|phi|` about `phi/|phi|`),
/// `exp(phi/2)` = `(cos(|phi|/2), sin(|phi|/2) phi/|phi|)`, without trigonometry or a square
/// root for the small angles of a DEM step: with `a² = |phi|²/4 < 0.01` both `cos a` and
/// `sin(a)/a` are their Taylor series in `a²` through `a¹⁰`, whose first omitted terms
/// (`a¹²/12!`, `a¹²/13!`) are below `2.1e-21`, far under the f64 rounding of the result (the
/// same quaternion as [`DQuat::from_scaled_axis`] to a few ulp); larger angles take that
/// exact form. Orientations are outputs only (no force depends on them).
fn rotation(phi: DVec3) -> DQuat {
    let x = 0.25 * phi.length_squared();
    if x < 0.01 {
        // cos a = Σ (-x)^k/(2k)!, sin(a)/a = Σ (-x)^k/(2k+1)!, k = 0..5, Horner in x = a².
        // (Coefficients as constant products, no division in the chain.)
        let c = 1.0
            - x * (1.0 / 2.0
                - x * (1.0 / 24.0
                    - x * (1.0 / 720.0 - x * (1.0 / 40320.0 - x * (1.0 / 3628800.0)))));
        let sa = 1.0
            - x * (1.0 / 6.0
                - x * (1.0 / 120.0
                    - x * (1.0 / 5040.0 - x * (1.0 / 362880.0 - x * (1.0 / 39916800.0)))));
        let v = phi * (0.5 * sa);
        DQuat::from_xyzw(v.x, v.y, v.z, c)
    } else {
        DQuat::from_scaled_axis(phi)
    }
}

/// Relative overlap with a wall tolerated at start (a sphere placed exactly touching a wall is
/// fine; one placed inside it is an input error, not a huge first-step force).
const WALL_OVERLAP_TOLERANCE: f64 = 1e-6;

fn check_wall_overlaps(
    s: &Spheres,
    owners: &[Owner],
    walls: &geometry::Geometry,
) -> Result<(), DemError> {
    for (k, &owner) in owners.iter().enumerate() {
        let (x, r) = (s.position[k], s.radius[k]);
        for w in &walls.walls {
            let d = w.shape.signed_distance(x);
            if d < r * (1.0 - WALL_OVERLAP_TOLERANCE) {
                return Err(DemError::WallOverlap {
                    id: s.id[k],
                    owner,
                    wall: w.name.clone(),
                    distance: d,
                    radius: r,
                });
            }
        }
    }
    Ok(())
}

fn check_overlaps(s: &Spheres, bonds: &[Bond], owners: &[Owner]) -> Result<(), DemError> {
    use std::collections::{HashMap, HashSet};
    let n = s.len();
    if n < 2 {
        return Ok(());
    }
    let r_max = s.radius.iter().copied().fold(0.0, f64::max);
    let cell = 2.0 * r_max;
    let key = |x: DVec3| {
        let c = (x / cell).floor();
        (c.x as i64, c.y as i64, c.z as i64)
    };
    let bonded: HashSet<(SphereId, SphereId)> = bonds.iter().map(|b| (b.a, b.b)).collect();
    let mut grid: HashMap<(i64, i64, i64), Vec<usize>> = HashMap::new();
    for k in 0..n {
        let (cx, cy, cz) = key(s.position[k]);
        let mut found: Option<(usize, f64, f64)> = None;
        for dx in -1..=1 {
            for dy in -1..=1 {
                for dz in -1..=1 {
                    let Some(list) = grid.get(&(cx + dx, cy + dy, cz + dz)) else {
                        continue;
                    };
                    for &j in list {
                        let (a, b) = (s.id[j].min(s.id[k]), s.id[j].max(s.id[k]));
                        if bonded.contains(&(a, b)) {
                            continue;
                        }
                        let d = (s.position[k] - s.position[j]).length();
                        let contact = s.radius[k] + s.radius[j];
                        if d < contact * (1.0 - 1e-9)
                            && found.is_none_or(|(f, _, _)| s.id[j] < s.id[f])
                        {
                            found = Some((j, d, contact));
                        }
                    }
                }
            }
        }
        if let Some((j, distance, contact)) = found {
            return Err(DemError::Overlap {
                a: s.id[j],
                owner_a: owners[j],
                b: s.id[k],
                owner_b: owners[k],
                distance,
                contact,
            });
        }
        grid.entry((cx, cy, cz)).or_default().push(k);
    }
    Ok(())
}
