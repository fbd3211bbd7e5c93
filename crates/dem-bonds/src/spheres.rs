//! Structure-of-arrays sphere storage with stable ids (DESIGN §2).

use glam::{DQuat, DVec3};
use serde::{Deserialize, Serialize};

/// Stable sphere identifier: never reused, independent of storage order.
pub type SphereId = u64;

/// Which degrees of freedom of a sphere are held fixed (clamps for cantilever tests, fixed
/// anchors).
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Fixity {
    /// Translation held (velocity kept at its current value, normally zero).
    pub translation: bool,
    /// Rotation held.
    pub rotation: bool,
}

/// All spheres of a DEM system, one `Vec` per field, index `k` is one sphere.
#[derive(Debug, Clone, Default)]
pub struct Spheres {
    /// Stable id of each sphere.
    pub id: Vec<SphereId>,
    /// Rod index of each sphere (`u32::MAX` for a free sphere).
    pub rod: Vec<u32>,
    /// Material index of each sphere (into the system's material table).
    pub material: Vec<u32>,
    /// Radius r_p (m).
    pub radius: Vec<f64>,
    /// Mass m_p (kg).
    pub mass: Vec<f64>,
    /// Moment of inertia (2/5) m r² (kg m²).
    pub inertia: Vec<f64>,
    /// Centre position (m).
    pub position: Vec<DVec3>,
    /// Velocity (m/s).
    pub velocity: Vec<DVec3>,
    /// Angular velocity (rad/s).
    pub omega: Vec<DVec3>,
    /// Orientation (body to world), integrated from ω; kept for output.
    pub orientation: Vec<DQuat>,
    /// Total force of the last force evaluation (N).
    pub force: Vec<DVec3>,
    /// Total torque of the last force evaluation (N m).
    pub torque: Vec<DVec3>,
    /// External force set by the caller (the fluid's, eq 4), added every step (N).
    pub external_force: Vec<DVec3>,
    /// External torque set by the caller (N m).
    pub external_torque: Vec<DVec3>,
    /// Held degrees of freedom.
    pub fixity: Vec<Fixity>,
}

/// One sphere's initial data, for [`Spheres::push`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct NewSphere {
    /// Stable id.
    pub id: SphereId,
    /// Rod index (`u32::MAX` for a free sphere).
    pub rod: u32,
    /// Material index.
    pub material: u32,
    /// Radius (m).
    pub radius: f64,
    /// Density (kg/m³): mass (4/3) π r³ ρ, inertia (2/5) m r².
    pub density: f64,
    /// Centre (m).
    pub position: DVec3,
    /// Velocity (m/s).
    pub velocity: DVec3,
    /// Angular velocity (rad/s).
    pub omega: DVec3,
    /// Held degrees of freedom.
    pub fixity: Fixity,
}

impl Spheres {
    /// Number of spheres.
    pub fn len(&self) -> usize {
        self.id.len()
    }

    /// True when there are no spheres.
    pub fn is_empty(&self) -> bool {
        self.id.is_empty()
    }

    /// Appends a sphere at rest orientation with zero loads; mass `(4/3) π r³ ρ` and
    /// isotropic inertia `(2/5) m r²` (solid sphere, DESIGN §3).
    pub fn push(&mut self, s: NewSphere) {
        let mass = 4.0 / 3.0 * std::f64::consts::PI * s.radius.powi(3) * s.density;
        self.id.push(s.id);
        self.rod.push(s.rod);
        self.material.push(s.material);
        self.radius.push(s.radius);
        self.mass.push(mass);
        self.inertia.push(0.4 * mass * s.radius * s.radius);
        self.position.push(s.position);
        self.velocity.push(s.velocity);
        self.omega.push(s.omega);
        self.orientation.push(DQuat::IDENTITY);
        self.force.push(DVec3::ZERO);
        self.torque.push(DVec3::ZERO);
        self.external_force.push(DVec3::ZERO);
        self.external_torque.push(DVec3::ZERO);
        self.fixity.push(s.fixity);
    }

    /// Reorders the storage: afterwards slot `j` holds the sphere that was in slot `order[j]`.
    /// `order` must be a permutation of `0..len()` (checked by the caller).
    pub fn permute(&mut self, order: &[usize]) {
        match Cycles::new(order) {
            Some(c) => self.permute_cycles(&c),
            None => {
                gather(&mut self.id, order);
                gather(&mut self.rod, order);
                gather(&mut self.material, order);
                gather(&mut self.radius, order);
                gather(&mut self.mass, order);
                gather(&mut self.inertia, order);
                gather(&mut self.position, order);
                gather(&mut self.velocity, order);
                gather(&mut self.omega, order);
                gather(&mut self.orientation, order);
                gather(&mut self.force, order);
                gather(&mut self.torque, order);
                gather(&mut self.external_force, order);
                gather(&mut self.external_torque, order);
                gather(&mut self.fixity, order);
            }
        }
    }

    /// [`Spheres::permute`] by a permutation's cycles, in place (no allocation; the arrays in
    /// two parallel groups).
    pub(crate) fn permute_cycles(&mut self, c: &Cycles) {
        rayon::join(
            || {
                c.apply(&mut self.id);
                c.apply(&mut self.rod);
                c.apply(&mut self.material);
                c.apply(&mut self.radius);
                c.apply(&mut self.mass);
                c.apply(&mut self.inertia);
                c.apply(&mut self.position);
                c.apply(&mut self.velocity);
            },
            || {
                c.apply(&mut self.omega);
                c.apply(&mut self.orientation);
                c.apply(&mut self.force);
                c.apply(&mut self.torque);
                c.apply(&mut self.external_force);
                c.apply(&mut self.external_torque);
                c.apply(&mut self.fixity);
            },
        );
    }
}

/// `v[j] ← v[order[j]]` by a gathered copy (the fallback for an `order` that is not a
/// permutation; entries out of range panic, as documented on [`Spheres::permute`]).
pub(crate) fn gather<T: Copy>(v: &mut Vec<T>, order: &[usize]) {
    *v = order.iter().map(|&k| v[k]).collect();
}

/// A permutation of `0..n` as its non-trivial cycles, to apply one reordering to many arrays
/// in place (`new[j] = old[order[j]]`) without allocating.
#[derive(Debug, Clone, Default)]
pub(crate) struct Cycles {
    n: usize,
    /// The cycles' members, one cycle after another (`j, order[j], order[order[j]], …`).
    flat: Vec<u32>,
    /// End of each cycle in `flat`.
    ends: Vec<u32>,
}

impl Cycles {
    /// The cycles of `order`; `None` when it is not a permutation of `0..order.len()`.
    pub(crate) fn new(order: &[usize]) -> Option<Self> {
        let n = order.len();
        let mut seen = vec![false; n];
        let (mut flat, mut ends) = (Vec::new(), Vec::new());
        for i in 0..n {
            if seen[i] {
                continue;
            }
            if order[i] == i {
                seen[i] = true;
                continue;
            }
            let mut j = i;
            loop {
                if j >= n || seen[j] {
                    return None;
                }
                seen[j] = true;
                flat.push(j as u32);
                j = order[j];
                if j == i {
                    break;
                }
            }
            ends.push(flat.len() as u32);
        }
        Some(Cycles { n, flat, ends })
    }

    /// Applies the permutation to `v` in place (`v` of another length is left unchanged).
    pub(crate) fn apply<T: Copy>(&self, v: &mut [T]) {
        if v.len() != self.n {
            return;
        }
        let mut a = 0usize;
        for &e in &self.ends {
            let c = &self.flat[a..e as usize];
            let tmp = v[c[0] as usize];
            for w in c.windows(2) {
                v[w[0] as usize] = v[w[1] as usize];
            }
            v[c[c.len() - 1] as usize] = tmp;
            a = e as usize;
        }
    }
}

#[cfg(test)]
mod tests {
    use super::Cycles;
    use proptest::prelude::*;

    proptest! {
        /// Applying a permutation's cycles in place equals the gather `new[j] = old[order[j]]`.
        #[test]
        fn cycles_equal_gather(perm in Just((0..300usize).collect::<Vec<_>>()).prop_shuffle(), len in 0usize..300) {
            let order: Vec<usize> = {
                // A permutation of 0..len: the shuffled values below len, in their shuffled order.
                perm.iter().copied().filter(|&k| k < len).collect()
            };
            let old: Vec<u64> = (0..len as u64).map(|k| k * 7 + 3).collect();
            let gathered: Vec<u64> = order.iter().map(|&k| old[k]).collect();
            let c = Cycles::new(&order).expect("a permutation");
            let mut v = old.clone();
            c.apply(&mut v);
            prop_assert_eq!(&v, &gathered, "in-place cycles differ from the gather for order {:?}", order);
        }
    }

    /// Not a permutation: repeated or out-of-range entries are rejected.
    #[test]
    fn cycles_reject_non_permutations() {
        for order in [vec![0, 0], vec![1, 2], vec![2, 0, 1, 1]] {
            assert!(
                Cycles::new(&order).is_none(),
                "order {order:?} is not a permutation but was accepted"
            );
        }
        assert!(
            Cycles::new(&[1, 0, 2]).is_some(),
            "order [1, 0, 2] is a permutation but was rejected"
        );
    }
}
