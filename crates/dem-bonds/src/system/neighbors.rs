//! Neighbour-list rebuilds and the storage order (module docs, "Storage order"): the step's
//! block bounds, the rebuild with its re-sort of every per-sphere array, and the bonded pairs
//! the contact model excludes.

use super::state::{DemSystem, Incidence};
use crate::par;
use crate::spheres::{Cycles, SphereId, gather};

impl DemSystem {
    /// Number of blocks the step's sweeps are split into: the rayon pool's threads for systems
    /// of at least [`par::PAR_THRESHOLD`] spheres, else 1 (the results do not depend on it).
    pub(super) fn blocks_wanted(&self) -> usize {
        if self.spheres.len() >= par::PAR_THRESHOLD {
            rayon::current_num_threads().max(1)
        } else {
            1
        }
    }

    /// Storage bounds of the step's blocks: the contact model's slot blocks when the storage is
    /// in slot order, else equal blocks.
    pub(super) fn block_bounds(&mut self, blocks: usize) -> (Vec<usize>, bool) {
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
    pub(super) fn refresh_contacts(&mut self, blocks: usize) -> bool {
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
    pub(super) fn permute_storage(&mut self, order: &[usize]) {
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
    pub(super) fn reindex_after_permute(&mut self) {
        for (j, &id) in self.spheres.id.iter().enumerate() {
            self.id_to_index[id as usize] = j;
        }
        for b in &mut self.bonds {
            b.ia = self.id_to_index[b.a as usize];
            b.ib = self.id_to_index[b.b as usize];
        }
        self.incidence = Incidence::build(self.spheres.len(), &self.bonds);
    }

    /// Number of intact bonds the contact model currently excludes.
    pub(super) fn excluded_count(&self) -> usize {
        self.intact_cache
    }

    pub(super) fn update_exclusions(&mut self) {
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
}
