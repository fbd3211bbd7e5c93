//! Reading the system and setting its inputs: accessors, external loads and drag, fixity,
//! velocities, the orientation switch and storage reordering.

use glam::{DMat3, DVec3};

use super::state::DemSystem;
use super::types::{DemConfig, RodInfo};
use crate::bonds::Bond;
use crate::contacts::ContactStats;
use crate::error::{DemError, Owner, fmt_vec};
use crate::material::RodMaterial;
use crate::spheres::{Fixity, SphereId, Spheres, gather};
use crate::timestep::TimeStepReport;

impl DemSystem {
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
            one_per_sphere(name, v.len(), n)?;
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
            one_per_sphere(name, v.len(), n)?;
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
        one_per_sphere(
            "external_drag.anisotropic",
            anisotropic.len(),
            self.spheres.len(),
        )?;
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
}

/// Checks that the input `name` has one entry per sphere (`len` against the `n` spheres).
fn one_per_sphere(name: &str, len: usize, n: usize) -> Result<(), DemError> {
    if len != n {
        return Err(DemError::InvalidInput {
            field: format!("{name}.len()"),
            value: len.to_string(),
            reason: format!("must equal the number of spheres {n}"),
        });
    }
    Ok(())
}
