//! The wall pass: each sphere's candidate walls through `Shape::for_each_contact`,
//! `ContactKinematics::sphere_wall` and `contact_force`, with one history per touching wall
//! feature (module docs of `contacts`, step 4).

use super::ctx::Ctx;
use super::types::{ContactStats, FeatureHistory};
use contact_hertz::{ContactKinematics, TangentialHistory, contact_force};
use geometry::SurfaceContact;
use glam::DVec3;

impl Ctx<'_> {
    /// Adds the wall forces of the sphere at slot `s` (candidates `cands`, histories `hists`)
    /// to `f`, `t`. Each candidate's features are summed from zero, then added.
    #[inline]
    #[allow(clippy::too_many_arguments)]
    pub(super) fn walls_of(
        &self,
        s: usize,
        cands: &[u32],
        hists: &mut [Vec<FeatureHistory>],
        f: &mut DVec3,
        t: &mut DVec3,
        stats: &mut ContactStats,
    ) {
        let row = &self.rows[s];
        let (x, r, m, v, w) = (row.x, row.r, row.m, row.v, row.w);
        let coef = &self.wall_coef[row.mat as usize];
        for (&wi, hist) in cands.iter().zip(hists.iter_mut()) {
            let mut acc_f = DVec3::ZERO;
            let mut acc_t = DVec3::ZERO;
            let mut any = false;
            let mut contact = |sc: SurfaceContact, h: &mut TangentialHistory| {
                let kin = ContactKinematics::sphere_wall(&sc, r, m, v, w)?;
                let cf = contact_force(coef, &kin, h, self.dt);
                acc_f += cf.force_i;
                acc_t += cf.torque_i;
                any = true;
                stats.wall_contacts += 1;
                stats.max_overlap_ratio = stats.max_overlap_ratio.max(kin.overlap / r);
                Some(())
            };
            let shape = &self.walls[wi as usize].shape;
            let old_len = hist.len();
            if old_len <= 64 {
                // Existing features are updated in place (marked in `seen`), new ones appended;
                // old ones not touched this step are dropped afterwards.
                let mut seen: u64 = 0;
                shape.for_each_contact(x, r, &mut |sc: SurfaceContact| match hist[..old_len]
                    .iter()
                    .position(|o| o.feature == sc.feature)
                {
                    Some(i) => {
                        if contact(sc, &mut hist[i].history).is_some() {
                            seen |= 1 << i;
                        }
                    }
                    None => {
                        let mut h = TangentialHistory::default();
                        if contact(sc, &mut h).is_some() {
                            hist.push(FeatureHistory {
                                feature: sc.feature,
                                history: h,
                            });
                        }
                    }
                });
                let all = if old_len == 64 {
                    u64::MAX
                } else {
                    (1u64 << old_len) - 1
                };
                if seen != all {
                    let mut i = 0usize;
                    hist.retain(|_| {
                        let keep = i >= old_len || seen & (1 << i) != 0;
                        i += 1;
                        keep
                    });
                }
            } else {
                // Many features of one wall at once (a finely faceted shape): rebuild the list.
                let old = std::mem::take(hist);
                shape.for_each_contact(x, r, &mut |sc: SurfaceContact| {
                    let mut h = old
                        .iter()
                        .find(|o| o.feature == sc.feature)
                        .map(|o| o.history)
                        .unwrap_or_default();
                    if contact(sc, &mut h).is_some() {
                        hist.push(FeatureHistory {
                            feature: sc.feature,
                            history: h,
                        });
                    }
                });
            }
            if any {
                *f += acc_f;
                *t += acc_t;
            }
        }
    }
}
