//! Energies and the stability diagnosis: [`DemSystem::energy`], and on a failed screen the
//! sphere, criterion and dominant force channel of [`DemError::Unstable`] (or
//! [`DemError::LeftDomain`]).

use glam::DVec3;

use super::state::DemSystem;
use super::types::EnergyReport;
use crate::error::{DemError, ForceChannel};
use crate::par;

impl DemSystem {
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

    pub(super) fn check_stability(&self) -> Result<(), DemError> {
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
    pub(super) fn dominant_channel(&self, k: usize) -> (ForceChannel, f64) {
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
