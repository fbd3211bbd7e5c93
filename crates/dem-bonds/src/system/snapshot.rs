//! Checkpoints: [`DemSystem::snapshot`] writes the complete evolving state, and
//! [`DemSystem::restore`] installs it into a system built from the same inputs, so that the
//! restored system continues **bitwise** like the one that was saved.
//!
//! # What is stored, what is rebuilt
//!
//! Stored (the state that evolves): time and step count; per sphere, in the storage order at
//! the snapshot, the id, position, velocity, angular velocity, orientation, the total force and
//! torque of the last evaluation (the first half kick of the next step uses them), the external
//! loads, the fixity, and the bond and contact sums of the last evaluation (a later
//! [`DemSystem::set_external_loads`] re-assembles the totals from them); the implicit drag
//! coefficients and tensors; per bond its incremental history ([`BondState`]), last loads and
//! broken flag; the contact model's [`ContactState`] (the neighbour list's build-time reference
//! positions and every non-zero pair and wall tangential history, keyed by ids); the last
//! contact statistics and the orientation switch. The configuration and the material table are
//! stored too, only to check that the target system was built from the same inputs.
//!
//! Rebuilt (derived, bitwise the same because each is the same function of stored inputs): the
//! half-kick factors and weights and the drag kicks (`rebuild_constants`, per sphere from mass,
//! Δt, g and the drag), the bond incidence and the id index (from the storage order), the
//! neighbour list (built from the stored reference positions: the list, its slot order and so
//! every contact sum are a function of those, the radii, ids, exclusions and walls only), the
//! per-pair constants, the packed rows and the slot blocks of the parallel pass (these split
//! work, never the order of a sum). The first step after a restore re-sorts the storage into
//! the list's slot order exactly as the step after a [`DemSystem::reorder`] does.
//!
//! Fixed data (bond parameters, masses, rods, owners, the time-step report) come from the
//! freshly built target system and are checked against the snapshot, sphere by sphere and bond
//! by bond, so a snapshot of another system is refused with a
//! [`DemError::InvalidInput`] whose field is `snapshot.<what differs>`.

use glam::{DMat3, DQuat, DVec3};
use serde::{Deserialize, Serialize};

use super::state::DemSystem;
use super::types::DemConfig;
use crate::bonds::{BondLoads, BondState};
use crate::contacts::{ContactState, ContactStats};
use crate::error::DemError;
use crate::material::RodMaterial;
use crate::spheres::{Fixity, SphereId};

/// The evolving state of one sphere at a snapshot.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct SphereSnapshot {
    /// Stable id.
    pub id: SphereId,
    /// Radius (m; checked against the target system, bitwise).
    pub radius: f64,
    /// Mass (kg; checked, bitwise).
    pub mass: f64,
    /// Material index (checked).
    pub material: u32,
    /// Rod index (`u32::MAX` for a free sphere; checked).
    pub rod: u32,
    /// Centre (m).
    pub position: DVec3,
    /// Velocity (m/s).
    pub velocity: DVec3,
    /// Angular velocity (rad/s).
    pub omega: DVec3,
    /// Orientation.
    pub orientation: DQuat,
    /// Total force of the last evaluation (N).
    pub force: DVec3,
    /// Total torque of the last evaluation (N m).
    pub torque: DVec3,
    /// External force (N).
    pub external_force: DVec3,
    /// External torque (N m).
    pub external_torque: DVec3,
    /// Held degrees of freedom.
    pub fixity: Fixity,
    /// Bond force sum of the last evaluation (N).
    pub bond_force: DVec3,
    /// Bond torque sum of the last evaluation (N m).
    pub bond_torque: DVec3,
    /// Contact force sum of the last evaluation (N).
    pub contact_force: DVec3,
    /// Contact torque sum of the last evaluation (N m).
    pub contact_torque: DVec3,
}

/// The evolving state of one bond at a snapshot (bonds in the system's bond order).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct BondSnapshot {
    /// Sphere ids `(a, b)` (checked).
    pub ids: (SphereId, SphereId),
    /// Incremental history (shear force, bending and torsion moments, axis).
    pub state: BondState,
    /// Loads of the last evaluation.
    pub loads: BondLoads,
    /// Broken flag.
    pub broken: bool,
}

/// The complete evolving state of a [`DemSystem`] (module docs): restore it with
/// [`DemSystem::restore`] into a system built from the same inputs.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct DemSnapshot {
    /// Configuration of the saved system (checked against the target's).
    pub config: DemConfig,
    /// Material table of the saved system (checked).
    pub materials: Vec<RodMaterial>,
    /// Simulated time (s).
    pub time: f64,
    /// Steps taken.
    pub steps: u64,
    /// Whether orientations are integrated ([`DemSystem::set_integrate_orientation`]).
    pub integrate_orientation: bool,
    /// Spheres in the storage order at the snapshot.
    pub spheres: Vec<SphereSnapshot>,
    /// Implicit drag `[c_v, c_ω]` per sphere (same order; empty when never set).
    pub drag: Vec<[f64; 2]>,
    /// Anisotropic translational drag per sphere (same order; empty when scalar).
    pub drag_tensor: Vec<DMat3>,
    /// Bonds in bond order.
    pub bonds: Vec<BondSnapshot>,
    /// Contact histories and neighbour-list reference (`None` with contacts off).
    pub contacts: Option<ContactState>,
    /// Contact statistics of the last evaluation.
    pub last_contacts: Option<ContactStats>,
}

/// The error of a snapshot that does not match the system: [`DemError::InvalidInput`] with
/// field `snapshot.<what differs>`, the snapshot's value, and the system's in the reason.
fn mismatch(field: impl Into<String>, system: impl ToString, snapshot: impl ToString) -> DemError {
    DemError::InvalidInput {
        field: format!("snapshot.{}", field.into()),
        value: snapshot.to_string(),
        reason: format!(
            "does not match the system, which has {} (a snapshot restores only into a system \
             built from the same inputs)",
            system.to_string()
        ),
    }
}

/// Compares one configuration field (`{:?}` of both in the error).
fn same<T: PartialEq + std::fmt::Debug>(field: &str, system: &T, snap: &T) -> Result<(), DemError> {
    if system == snap {
        Ok(())
    } else {
        Err(mismatch(
            format!("config.{field}"),
            format!("{system:?}"),
            format!("{snap:?}"),
        ))
    }
}

/// Checks that `snap`'s configuration equals `c`, naming the first field that differs.
fn check_config(c: &DemConfig, s: &DemConfig) -> Result<(), DemError> {
    same("domain_min", &c.domain_min, &s.domain_min)?;
    same("domain_max", &c.domain_max, &s.domain_max)?;
    same("gravity", &c.gravity, &s.gravity)?;
    same("dt", &c.dt.to_bits(), &s.dt.to_bits()).map_err(|_| mismatch("config.dt", c.dt, s.dt))?;
    same(
        "allow_unstable_dt",
        &c.allow_unstable_dt,
        &s.allow_unstable_dt,
    )?;
    same("skin", &c.skin, &s.skin)?;
    same("walls", &c.walls, &s.walls)?;
    same("wall_material", &c.wall_material, &s.wall_material)?;
    same("contacts", &c.contacts, &s.contacts)?;
    same("max_speed", &c.max_speed, &s.max_speed)?;
    Ok(())
}

impl DemSystem {
    /// The complete evolving state (module docs of `system::snapshot`); take it between steps.
    pub fn snapshot(&self) -> DemSnapshot {
        let s = &self.spheres;
        let spheres = (0..s.len())
            .map(|k| SphereSnapshot {
                id: s.id[k],
                radius: s.radius[k],
                mass: s.mass[k],
                material: s.material[k],
                rod: s.rod[k],
                position: s.position[k],
                velocity: s.velocity[k],
                omega: s.omega[k],
                orientation: s.orientation[k],
                force: s.force[k],
                torque: s.torque[k],
                external_force: s.external_force[k],
                external_torque: s.external_torque[k],
                fixity: s.fixity[k],
                bond_force: self.bond_force[k],
                bond_torque: self.bond_torque[k],
                contact_force: self.contact_force[k],
                contact_torque: self.contact_torque[k],
            })
            .collect();
        DemSnapshot {
            config: self.config.clone(),
            materials: self.materials.clone(),
            time: self.time,
            steps: self.steps,
            integrate_orientation: self.orientation,
            spheres,
            drag: self.drag.clone(),
            drag_tensor: self.drag_tensor.clone(),
            bonds: self
                .bonds
                .iter()
                .map(|b| BondSnapshot {
                    ids: (b.a, b.b),
                    state: b.state,
                    loads: b.loads,
                    broken: b.broken,
                })
                .collect(),
            contacts: self.contacts.as_ref().map(|c| c.export_state()),
            last_contacts: self.last_contacts,
        }
    }

    /// Installs `snap` into this system, which must have been built from the same inputs
    /// ([`DemSystem::new`] with the same config, materials, rods and free spheres; its own
    /// state is replaced entirely, so a freshly built one is the usual target). The system
    /// then continues bitwise like the one that was saved. A snapshot of another system (other
    /// config, materials, sphere or bond set, radii, masses) gives [`DemError::InvalidInput`]
    /// with field `snapshot.<what differs>` and both values, and leaves `self` unchanged.
    pub fn restore(&mut self, snap: &DemSnapshot) -> Result<(), DemError> {
        check_config(&self.config, &snap.config)?;
        if self.materials.len() != snap.materials.len() {
            return Err(mismatch(
                "materials.len()",
                self.materials.len(),
                snap.materials.len(),
            ));
        }
        for (k, (a, b)) in self.materials.iter().zip(&snap.materials).enumerate() {
            if a != b {
                return Err(mismatch(
                    format!("materials[{k}]"),
                    format!("{a:?}"),
                    format!("{b:?}"),
                ));
            }
        }
        let n = self.spheres.len();
        if snap.spheres.len() != n {
            return Err(mismatch("spheres.len()", n, snap.spheres.len()));
        }
        if self.bonds.len() != snap.bonds.len() {
            return Err(mismatch("bonds.len()", self.bonds.len(), snap.bonds.len()));
        }
        for (name, len) in [
            ("drag.len()", snap.drag.len()),
            ("drag_tensor.len()", snap.drag_tensor.len()),
        ] {
            if len != 0 && len != n {
                return Err(mismatch(name, format!("0 or {n}"), len));
            }
        }
        if !snap.drag_tensor.is_empty() && snap.drag.is_empty() {
            return Err(mismatch("drag.len()", n, 0));
        }
        if snap.contacts.is_some() != self.contacts.is_some() {
            return Err(mismatch(
                "contacts",
                self.contacts.is_some(),
                snap.contacts.is_some(),
            ));
        }
        // The storage order of the snapshot, as indices into this system's storage.
        let mut order = Vec::with_capacity(n);
        let mut seen = vec![false; n];
        for (j, sp) in snap.spheres.iter().enumerate() {
            let Some(k) = self.index_of(sp.id).filter(|&k| !seen[k]) else {
                return Err(mismatch(
                    format!("spheres[{j}].id"),
                    "no such sphere (or it is repeated in the snapshot)",
                    sp.id,
                ));
            };
            seen[k] = true;
            let s = &self.spheres;
            let f = |field: &str| format!("sphere id {}: {field}", sp.id);
            if s.radius[k].to_bits() != sp.radius.to_bits() {
                return Err(mismatch(f("radius"), s.radius[k], sp.radius));
            }
            if s.mass[k].to_bits() != sp.mass.to_bits() {
                return Err(mismatch(f("mass"), s.mass[k], sp.mass));
            }
            if s.material[k] != sp.material {
                return Err(mismatch(f("material"), s.material[k], sp.material));
            }
            if s.rod[k] != sp.rod {
                return Err(mismatch(f("rod"), s.rod[k], sp.rod));
            }
            order.push(k);
        }
        for (k, (b, sb)) in self.bonds.iter().zip(&snap.bonds).enumerate() {
            if (b.a, b.b) != sb.ids {
                return Err(mismatch(
                    format!("bonds[{k}].ids"),
                    format!("{:?}", (b.a, b.b)),
                    format!("{:?}", sb.ids),
                ));
            }
        }
        // Install into a copy, so that a failure below leaves `self` unchanged.
        let mut next = self.clone();
        next.permute_storage(&order);
        let s = &mut next.spheres;
        for (k, sp) in snap.spheres.iter().enumerate() {
            s.position[k] = sp.position;
            s.velocity[k] = sp.velocity;
            s.omega[k] = sp.omega;
            s.orientation[k] = sp.orientation;
            s.force[k] = sp.force;
            s.torque[k] = sp.torque;
            s.external_force[k] = sp.external_force;
            s.external_torque[k] = sp.external_torque;
            s.fixity[k] = sp.fixity;
            next.bond_force[k] = sp.bond_force;
            next.bond_torque[k] = sp.bond_torque;
            next.contact_force[k] = sp.contact_force;
            next.contact_torque[k] = sp.contact_torque;
        }
        next.drag.clone_from(&snap.drag);
        next.drag_tensor.clone_from(&snap.drag_tensor);
        next.rebuild_constants();
        for (b, sb) in next.bonds.iter_mut().zip(&snap.bonds) {
            b.state = sb.state;
            b.loads = sb.loads;
            b.broken = sb.broken;
        }
        next.update_exclusions();
        if let (Some(c), Some(state)) = (next.contacts.as_mut(), snap.contacts.as_ref()) {
            c.import_state(state, &next.spheres)
                .map_err(|e| mismatch("contacts", "a consistent contact state", e))?;
        }
        next.time = snap.time;
        next.steps = snap.steps;
        next.orientation = snap.integrate_orientation;
        next.last_contacts = snap.last_contacts;
        *self = next;
        Ok(())
    }
}
