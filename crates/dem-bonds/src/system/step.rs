//! One velocity-Verlet step (module docs, "Step" and "Parallel step"): phase 1 (half kick,
//! drift, contact rows and the rebuild test), phase 2 (bond loads and the contacts' boundary
//! layers, with bond breakage) and phase 3 (per block the contact sums, bond sums, totals,
//! second half kick and stability screen).

use glam::DVec3;

use super::integrate::{half_kick, rotation};
use super::state::DemSystem;
use super::types::StepStats;
use crate::bonds::{Bond, BondEnd, BondLoads, evaluate};
use crate::contacts::{ContactStats, EdgeTask, MainTask, PackBlock};
use crate::error::DemError;
use crate::neighbor::TopTwo;
use crate::par;

impl DemSystem {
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
    pub(super) fn drift(&mut self, dt: f64, bounds: &[usize], sorted: bool) -> bool {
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
            let (drag_kick, tensor_kick) = (
                optional_block(drag_kick, r.clone()),
                optional_block(tensor_kick, r.clone()),
            );
            let (radius, mass, material) = (&radius[r.clone()], &mass[r.clone()], &material[r]);
            for i in 0..n {
                let drag = drag_kick.get(i).copied();
                half_kick(
                    &mut v[i],
                    &mut w[i],
                    force[i],
                    torque[i],
                    fixity[i],
                    kick[i],
                    drag,
                    tensor_kick.get(i),
                );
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
    pub(super) fn forces(
        &mut self,
        dt: f64,
        blocks: usize,
        kick: bool,
        rebuilt: bool,
    ) -> (bool, usize) {
        let mut rebuilt = rebuilt;
        // Phase 2: bonds (equal blocks of bonds) and the contacts' boundary layers, in one
        // region unless bonds can break: then the layers wait for the breakage check (a broken
        // bond rebuilds the list, and a layer evaluated before would advance its histories
        // twice).
        let fuse = !self.breakable;
        // Seconds of each block's contact work in this step (for the block balance).
        let mut block_secs = self.bonds_and_edges(dt, blocks, fuse);
        let mut broken_now = 0;
        if self.breakable {
            broken_now = self.break_bonds(blocks, &mut rebuilt);
            if let Some(c) = self.contacts.as_mut() {
                block_secs = par::run_blocks(c.edge_tasks(dt), |e| {
                    let t0 = std::time::Instant::now();
                    e.run();
                    t0.elapsed().as_secs_f64()
                });
            }
        }
        let (bad, stats) = self.sums_and_kick(dt, blocks, kick, &mut block_secs);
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

    /// Phase 2: the bond loads (equal blocks of bonds; a bond over its strength breaks) and,
    /// with `edges`, the contacts' boundary layers beside them in the same region. Returns
    /// the seconds of each block's boundary-layer work.
    fn bonds_and_edges(&mut self, dt: f64, blocks: usize, edges: bool) -> Vec<f64> {
        let bond_bounds = par::even_bounds(self.bonds.len(), blocks);
        let s = &self.spheres;
        let end = |k: usize| BondEnd {
            position: s.position[k],
            velocity: s.velocity[k],
            omega: s.omega[k],
        };
        let mut tasks: Vec<Option<EdgeTask<'_>>> = match self.contacts.as_mut() {
            Some(c) if edges => c.edge_tasks(dt).into_iter().map(Some).collect(),
            _ => Vec::new(),
        };
        let chunks = par::split_mut(&mut self.bonds, &bond_bounds);
        let parts = chunks.len().max(tasks.len());
        tasks.resize_with(parts, || None);
        let mut items: Vec<(Option<&mut [Bond]>, Option<EdgeTask<'_>>)> =
            tasks.into_iter().map(|e| (None, e)).collect();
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
    }

    /// After phase 2 with breakable bonds: the bonds broken in it stop being excluded from
    /// contact (the list is rebuilt, the storage re-sorted and repacked, `rebuilt` set).
    /// Returns the number broken.
    fn break_bonds(&mut self, blocks: usize, rebuilt: &mut bool) -> usize {
        let before = self.excluded_count();
        let after = self.bonds.iter().filter(|b| !b.broken).count();
        let broken_now = before - after;
        if broken_now > 0 {
            self.update_exclusions();
            if self.contacts.is_some() {
                // The broken pairs may touch now: rebuild, re-sort, repack.
                *rebuilt |= self.refresh_contacts(blocks);
            }
        }
        broken_now
    }

    /// Phase 3, per block of storage (= slot blocks with contacts): the contact sums and, as
    /// soon as a run of them is final, the bond sums, totals, second half kick (with `kick`)
    /// and stability screen of those spheres. Adds each block's seconds to `block_secs`;
    /// returns (some sphere failed the screen, the contact statistics).
    fn sums_and_kick(
        &mut self,
        dt: f64,
        blocks: usize,
        kick: bool,
        block_secs: &mut Vec<f64>,
    ) -> (bool, Option<ContactStats>) {
        let n = self.spheres.len();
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
            let (drag_kick, tensor_kick) = (
                optional_block(drag_kick, r.clone()),
                optional_block(tensor_kick, r.clone()),
            );
            let (pos, rad) = (&pos[r.clone()], &rad[r]);
            let mut bad = false;
            // Spheres i0.. of the block whose contact sums `cf`, `ct` are final.
            let mut finish = |i0: usize, cf: &[DVec3], ct: &[DVec3]| {
                for (j, (&c_f, &c_t)) in cf.iter().zip(ct).enumerate() {
                    let i = i0 + j;
                    // Without bonds the bond sums are +0 (never written): the same sums bitwise.
                    let (b_f, b_t) = if has_bonds {
                        let (ff, tt) = bond_sum(bonds, inc.of(k0 + i));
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
                        let drag = drag_kick.get(i).copied();
                        let tensor = tensor_kick.get(i);
                        half_kick(
                            &mut v[i], &mut w[i], fi, ti, fixity[i], kicks[i], drag, tensor,
                        );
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
        (bad, stats)
    }
}

/// The bond force and torque on a sphere from its incident bonds `of` (bond index, the sphere
/// is the first end), summed from zero in bond order.
#[inline(always)]
fn bond_sum(bonds: &[Bond], of: &[(usize, bool)]) -> (DVec3, DVec3) {
    let (mut ff, mut tt) = (DVec3::ZERO, DVec3::ZERO);
    for &(bi, is_a) in of {
        let l = &bonds[bi].loads;
        if is_a {
            ff += l.force_a;
            tt += l.torque_a;
        } else {
            ff -= l.force_a;
            tt += l.torque_b;
        }
    }
    (ff, tt)
}

/// The block `r` of a per-sphere array that is empty when unused (the drag kicks without a
/// drag): the slice, or empty.
fn optional_block<T>(v: &[T], r: std::ops::Range<usize>) -> &[T] {
    if v.is_empty() { &[] } else { &v[r] }
}
