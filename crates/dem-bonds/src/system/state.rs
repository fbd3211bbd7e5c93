//! The system's state ([`DemSystem`]'s fields) and the per-sphere bond incidence. The
//! behaviour is added by the modules above: integration constants (`integrate`), neighbour
//! rebuild and storage order (`neighbors`), diagnostics (`diagnostics`), the step (`step`),
//! access and inputs (`access`), set-up (`setup`).

use glam::{DMat3, DVec3};

use super::types::{DemConfig, RodInfo};
use crate::bonds::Bond;
use crate::contacts::{ContactModel, ContactStats};
use crate::error::Owner;
use crate::material::RodMaterial;
use crate::spheres::Spheres;
use crate::timestep::TimeStepReport;

/// Per-sphere list of incident bonds (CSR), in bond order.
#[derive(Debug, Clone, Default)]
pub(super) struct Incidence {
    offsets: Vec<usize>,
    entries: Vec<(usize, bool)>,
}

impl Incidence {
    /// The incidence of `bonds` over `n` spheres.
    pub(super) fn build(n: usize, bonds: &[Bond]) -> Self {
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

    /// The bonds of sphere `k`: (bond index, the sphere is the bond's first end).
    pub(super) fn of(&self, k: usize) -> &[(usize, bool)] {
        &self.entries[self.offsets[k]..self.offsets[k + 1]]
    }
}

/// The bonded-sphere DEM system.
#[derive(Debug, Clone)]
pub struct DemSystem {
    pub(super) config: DemConfig,
    pub(super) materials: Vec<RodMaterial>,
    pub(super) spheres: Spheres,
    pub(super) bonds: Vec<Bond>,
    pub(super) rods: Vec<RodInfo>,
    pub(super) owners_by_id: Vec<Owner>,
    pub(super) id_to_index: Vec<usize>,
    pub(super) incidence: Incidence,
    pub(super) contacts: Option<ContactModel>,
    pub(super) bond_force: Vec<DVec3>,
    pub(super) bond_torque: Vec<DVec3>,
    pub(super) contact_force: Vec<DVec3>,
    pub(super) contact_torque: Vec<DVec3>,
    /// Per sphere `[Δt/(2m), Δt/(2I)]`, the half-kick factors (bitwise the quotients the kick
    /// would form; mass, inertia and Δt never change after construction).
    pub(super) kick: Vec<[f64; 2]>,
    /// Per sphere the implicit linear drag of [`DemSystem::set_external_drag`]:
    /// `[c_v, c_ω]` (empty when no drag was ever set).
    pub(super) drag: Vec<[f64; 2]>,
    /// Per sphere the exact half kick under that drag, `[e_v, φ_v, e_ω, φ_ω]` with
    /// `v ← e_v v + φ_v F` (module docs, "External loads"); empty without drag.
    pub(super) drag_kick: Vec<[f64; 4]>,
    /// Per sphere the anisotropic part `K` of the translational drag
    /// ([`DemSystem::set_external_drag_tensor`]; empty when the drag is scalar).
    pub(super) drag_tensor: Vec<DMat3>,
    /// Per sphere the exact translational half kick under `c_v I + K`, `[E, Φ]` with
    /// `v ← E v + Φ F`; empty when the drag is scalar.
    pub(super) tensor_kick: Vec<[DMat3; 2]>,
    /// Per sphere `m g`.
    pub(super) weight: Vec<DVec3>,
    pub(super) last_contacts: Option<ContactStats>,
    pub(super) report: TimeStepReport,
    pub(super) max_speed: f64,
    /// Whether the step integrates the orientation quaternions.
    pub(super) orientation: bool,
    pub(super) breakable: bool,
    pub(super) intact_cache: usize,
    pub(super) time: f64,
    pub(super) steps: u64,
}
