//! Set-up: spheres, bonds and rods built from their specs, the time-step report, the start-up
//! checks (domain, overlaps, walls) and [`DemSystem::new`].

use glam::DVec3;

use super::state::{DemSystem, Incidence};
use super::types::{DemConfig, RodInfo, validate_config};
use crate::bonds::{Bond, BondLoads, BondParams, BondState, EndMass};
use crate::contacts::ContactModel;
use crate::error::{DemError, Owner, fmt_vec};
use crate::material::RodMaterial;
use crate::rod::{FreeSphereSpec, RodSpec, sample_centreline};
use crate::spheres::{Fixity, NewSphere, SphereId, Spheres};
use crate::timestep::{
    Criterion, CriterionLimit, RAYLEIGH_FRACTION, TimeStepReport, bond_limits, rayleigh_time,
};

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
    let mut built = Built {
        spheres: Spheres::default(),
        bonds: Vec::new(),
        rods: Vec::with_capacity(rods.len()),
        owners: Vec::new(),
    };
    let mut next_id: SphereId = 0;
    for (ri, rod) in rods.iter().enumerate() {
        built.add_rod(materials, ri, rod, &mut next_id)?;
    }
    for (fi, f) in free.iter().enumerate() {
        built.add_free(materials, fi, f, &mut next_id)?;
    }
    Ok(built)
}

impl Built {
    /// Adds rod `ri`: its spheres along the centreline (ids from `next_id`), the bonds between
    /// neighbours and its [`RodInfo`]; an error names the rod's field.
    fn add_rod(
        &mut self,
        materials: &[RodMaterial],
        ri: usize,
        rod: &RodSpec,
        next_id: &mut SphereId,
    ) -> Result<(), DemError> {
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
        let first = self.spheres.len();
        let first_id = *next_id;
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
            self.spheres.push(NewSphere {
                id: *next_id,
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
            self.owners.push(Owner::Rod {
                rod: ri as u32,
                index: k as u32,
            });
            *next_id += 1;
        }
        for k in 0..n.saturating_sub(1) {
            let (ia, ib) = (first + k, first + k + 1);
            let d = self.spheres.position[ia] - self.spheres.position[ib];
            let rest = d.length();
            if rest.is_nan() || rest <= 0.0 {
                return Err(rod_err(
                    "centreline",
                    format!("spheres {k} and {} coincide", k + 1),
                    "bonded spheres need a positive distance".into(),
                ));
            }
            let end = |i: usize| EndMass {
                radius: self.spheres.radius[i],
                mass: self.spheres.mass[i],
                inertia: self.spheres.inertia[i],
            };
            self.bonds.push(Bond {
                a: self.spheres.id[ia],
                b: self.spheres.id[ib],
                rod: ri as u32,
                params: BondParams::new(mat, end(ia), end(ib), rest),
                state: BondState::new(d / rest),
                loads: BondLoads::default(),
                broken: false,
                ia,
                ib,
            });
        }
        self.rods.push(RodInfo {
            first_id,
            spheres: n,
            material: rod.material,
        });
        Ok(())
    }

    /// Adds free sphere `fi` (id `next_id`); an error names its field.
    fn add_free(
        &mut self,
        materials: &[RodMaterial],
        fi: usize,
        f: &FreeSphereSpec,
        next_id: &mut SphereId,
    ) -> Result<(), DemError> {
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
        self.spheres.push(NewSphere {
            id: *next_id,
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
        self.owners.push(Owner::Free { index: fi as u32 });
        *next_id += 1;
        Ok(())
    }
}

/// The time-step criteria of a built system; without contacts (`contacts` false) the
/// Rayleigh criterion, a contact criterion, does not apply and is reported as unlimited.
fn time_step_report(
    materials: &[RodMaterial],
    spheres: &Spheres,
    bonds: &[Bond],
    contacts: bool,
) -> TimeStepReport {
    let mut rayleigh = CriterionLimit {
        criterion: Criterion::Rayleigh,
        limit: f64::INFINITY,
        detail: if contacts {
            "no spheres".into()
        } else {
            "contacts off: no contact criterion".into()
        },
    };
    let contact_spheres = if contacts { spheres.len() } else { 0 };
    for k in 0..contact_spheres {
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
/// building it (to choose Δt as a fraction of the limit before [`DemSystem::new`]), with
/// contacts on (the Rayleigh criterion applies; [`estimate_time_step_with`] for a system
/// without contacts).
pub fn estimate_time_step(
    materials: &[RodMaterial],
    rods: &[RodSpec],
    free_spheres: &[FreeSphereSpec],
) -> Result<TimeStepReport, DemError> {
    estimate_time_step_with(materials, rods, free_spheres, true)
}

/// [`estimate_time_step`] for a system with `contacts` on or off ([`DemConfig::contacts`]):
/// without contacts the Rayleigh criterion does not limit the step, only the bonds do.
pub fn estimate_time_step_with(
    materials: &[RodMaterial],
    rods: &[RodSpec],
    free_spheres: &[FreeSphereSpec],
    contacts: bool,
) -> Result<TimeStepReport, DemError> {
    let b = build(materials, rods, free_spheres)?;
    Ok(time_step_report(materials, &b.spheres, &b.bonds, contacts))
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
        let report = time_step_report(&materials, &spheres, &bonds, config.contacts);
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
            c.set_pair_history(config.pair_history);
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
}

/// Relative overlap with a wall tolerated at start (a sphere placed exactly touching a wall is
/// fine; one placed inside it is an input error, not a huge first-step force).
const WALL_OVERLAP_TOLERANCE: f64 = 1e-6;

/// Rejects a sphere that starts inside a wall (by more than [`WALL_OVERLAP_TOLERANCE`] of its
/// radius).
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

/// Rejects any pair of spheres, not bonded to each other, whose centres are closer than the
/// sum of their radii (1e-9 relative tolerance for touching spheres). Linked cells of size
/// 2 r_max; the reported pair is the first found in id order.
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
