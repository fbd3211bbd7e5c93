//! The contact model's batched pair kernel equals contact-hertz's scalar law
//! (`ContactKinematics::sphere_sphere` + `contact_force`) for every contact, up to the sign of
//! zero, across lanes of mixed materials and models of one material, sliding and sticking
//! contacts, CDT on/off and β = 0; and its wall contacts equal `sphere_wall` + `contact_force`
//! against boxes, planes and posts, with the histories kept per feature.

mod contacts_common;

use contact_hertz::{
    ContactKinematics, Material, PairCoefficients, TangentialHistory, contact_force,
};
use contacts_common::*;
use dem_bonds::contacts::{ContactModel, ContactState, PairHistoryRecord};
use dem_bonds::spheres::Spheres;
use geometry::Geometry;
use glam::DVec3;
use proptest::prelude::*;

/// A third material: perfectly elastic (β = 0) and without rolling friction.
fn elastic_material() -> Material {
    Material {
        youngs_modulus: 1e7,
        poisson_ratio: 0.25,
        restitution: 1.0,
        friction: 0.8,
        rolling_friction: 0.0,
    }
}

#[derive(Debug, Clone)]
struct PairCase {
    mats: (u32, u32),
    radii: (f64, f64),
    overlap_frac: f64,
    dir: DVec3,
    v: (DVec3, DVec3),
    w: (DVec3, DVec3),
    same_spin: bool,
    shear: DVec3,
}

fn vec3(scale: f64) -> impl Strategy<Value = DVec3> {
    (-1.0f64..1.0, -1.0f64..1.0, -1.0f64..1.0)
        .prop_map(move |(x, y, z)| DVec3::new(x, y, z) * scale)
}

fn pair_case() -> impl Strategy<Value = PairCase> {
    (
        (0u32..3, 0u32..3),
        (5e-4f64..2e-3, 5e-4f64..2e-3),
        1e-4f64..0.05,
        vec3(1.0).prop_filter("direction", |d| d.length() > 0.1),
        (vec3(0.5), vec3(0.5)),
        (vec3(300.0), vec3(300.0)),
        any::<bool>(),
        prop_oneof![Just(DVec3::ZERO), vec3(1e-7), vec3(1e-4)],
    )
        .prop_map(
            |(mats, radii, overlap_frac, dir, v, w, same_spin, shear)| PairCase {
                mats,
                radii,
                overlap_frac,
                dir: dir.normalize(),
                v,
                w,
                same_spin,
                shear,
            },
        )
}

fn same(a: DVec3, b: DVec3) -> bool {
    a.x == b.x && a.y == b.y && a.z == b.z
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(48))]

    #[test]
    fn kernel_matches_contact_force_bitwise(
        cases in prop::collection::vec(pair_case(), 1..40),
        dt in 1e-7f64..1e-4,
        single in prop::option::of(0usize..3),
    ) {
        // `single`: a model of one material (the kernel's broadcast-coefficient path).
        let all = vec![deck_material(), second_material(), elastic_material()];
        let mats = match single {
            Some(k) => vec![all[k]],
            None => all,
        };
        let mut cases = cases;
        if single.is_some() {
            for c in &mut cases {
                c.mats = (0, 0);
            }
        }
        let mut s = Spheres::default();
        let mut records = Vec::new();
        for (k, c) in cases.iter().enumerate() {
            let xa = DVec3::new(0.05 * k as f64, 0.0, 0.0);
            let (ra, rb) = c.radii;
            let xb = xa + c.dir * ((ra + rb) * (1.0 - c.overlap_frac));
            let (ida, idb) = (2 * k as u64 + 10, 2 * k as u64 + 11);
            let wb = if c.same_spin { c.w.0 } else { c.w.1 };
            push(&mut s, ida, c.mats.0, ra, 2500.0, xa, c.v.0, c.w.0);
            push(&mut s, idb, c.mats.1, rb, 1800.0, xb, c.v.1, wb);
            records.push(PairHistoryRecord { i: ida, j: idb, history: TangentialHistory { shear: c.shear } });
        }
        let mut model = ContactModel::new(mats.clone(), Geometry::default(), deck_material(), 1e-4);
        let state = ContactState {
            reference: s.id.iter().copied().zip(s.position.iter().copied()).collect(),
            pairs: records.into_iter().filter(|r| r.history.shear != DVec3::ZERO).collect(),
            walls: Vec::new(),
        };
        model.import_state(&state, &s).expect("import");
        let n = s.len();
        let (mut f, mut t) = (vec![DVec3::ZERO; n], vec![DVec3::ZERO; n]);
        let stats = model.accumulate(&s, dt, &mut f, &mut t);
        prop_assert_eq!(stats.pair_contacts, cases.len());
        let after = model.export_state();
        for (i, j) in model.neighbor().pairs() {
            let (i, j) = (i as usize, j as usize);
            let coef = PairCoefficients::new(&mats[s.material[i] as usize], &mats[s.material[j] as usize]);
            let kin = ContactKinematics::sphere_sphere(
                s.position[i], s.position[j], s.radius[i], s.radius[j], s.mass[i], s.mass[j],
                s.velocity[i], s.velocity[j], s.omega[i], s.omega[j],
            ).expect("overlapping pair");
            // The saved history is oriented lo id → hi id; the list's pair is first → second.
            let (lo, hi) = (s.id[i].min(s.id[j]), s.id[i].max(s.id[j]));
            let sign = if s.id[i] < s.id[j] { 1.0 } else { -1.0 };
            let saved = state.pairs.iter().find(|r| (r.i, r.j) == (lo, hi)).map(|r| r.history.shear).unwrap_or(DVec3::ZERO);
            let mut h = TangentialHistory { shear: saved * sign };
            let cf = contact_force(&coef, &kin, &mut h, dt);
            prop_assert!(same(f[i], cf.force_i), "force on first: {:?} vs {:?}", f[i], cf.force_i);
            prop_assert!(same(f[j], -cf.force_i), "force on second: {:?} vs {:?}", f[j], -cf.force_i);
            prop_assert!(same(t[i], cf.torque_i), "torque on first: {:?} vs {:?}", t[i], cf.torque_i);
            prop_assert!(same(t[j], cf.torque_j), "torque on second: {:?} vs {:?}", t[j], cf.torque_j);
            let new = after.pairs.iter().find(|r| (r.i, r.j) == (lo, hi)).map(|r| r.history.shear).unwrap_or(DVec3::ZERO);
            prop_assert!(same(new * sign, h.shear), "history: {:?} vs {:?}", new * sign, h.shear);
        }
    }
}

/// The property above must exercise every branch of the law: count sliding and sticking
/// contacts, β = 0 and CDT-free pairs over a fixed sample.
#[test]
fn kernel_cases_cover_all_branches() {
    let mats = [deck_material(), second_material(), elastic_material()];
    let mut rng = Rng(123);
    let (mut sliding, mut sticking, mut elastic, mut no_roll) = (0, 0, 0, 0);
    for _ in 0..400 {
        let (ma, mb) = ((rng.next() * 3.0) as usize, (rng.next() * 3.0) as usize);
        let coef = PairCoefficients::new(&mats[ma], &mats[mb]);
        let r = 1e-3;
        let kin = ContactKinematics::sphere_sphere(
            DVec3::ZERO,
            DVec3::new(2.0 * r * (1.0 - 0.02 * rng.next()), 0.0, 0.0),
            r,
            r,
            1e-5,
            1e-5,
            (rng.vec() - DVec3::splat(0.5)) * 1.0,
            DVec3::ZERO,
            (rng.vec() - DVec3::splat(0.5)) * 600.0,
            DVec3::ZERO,
        )
        .expect("contact");
        let shear = if rng.next() < 0.5 {
            (rng.vec() - DVec3::splat(0.5)) * 2e-4
        } else {
            DVec3::ZERO
        };
        let mut h = TangentialHistory { shear };
        let cf = contact_force(&coef, &kin, &mut h, 1e-5);
        if cf.sliding {
            sliding += 1
        } else {
            sticking += 1
        }
        if coef.beta == 0.0 {
            elastic += 1
        }
        if coef.rolling_friction == 0.0 {
            no_roll += 1
        }
    }
    assert!(
        sliding > 20 && sticking > 20 && elastic > 10 && no_roll > 10,
        "branch coverage too thin: sliding {sliding}, sticking {sticking}, β=0 {elastic}, no CDT {no_roll}"
    );
}

/// The per-pair constants (R*, m*) cached at a rebuild follow a mass change without a rebuild:
/// the force after the change equals contact_force with the new masses.
#[test]
fn mass_change_between_rebuilds_is_seen() {
    let mat = deck_material();
    let coef = PairCoefficients::new(&mat, &mat);
    let r = 1e-3;
    let mut s = Spheres::default();
    push(
        &mut s,
        1,
        0,
        r,
        2500.0,
        DVec3::ZERO,
        DVec3::new(0.2, 0.0, 0.0),
        DVec3::ZERO,
    );
    push(
        &mut s,
        2,
        0,
        r,
        2500.0,
        DVec3::new(1.99 * r, 0.0, 0.0),
        DVec3::ZERO,
        DVec3::ZERO,
    );
    let mut model = ContactModel::new(vec![mat], Geometry::default(), mat, 1e-4);
    let (mut f, mut t) = (vec![DVec3::ZERO; 2], vec![DVec3::ZERO; 2]);
    model.accumulate(&s, 0.0, &mut f, &mut t);
    s.mass[1] *= 3.0;
    f.fill(DVec3::ZERO);
    t.fill(DVec3::ZERO);
    let st = model.accumulate(&s, 0.0, &mut f, &mut t);
    assert!(
        !st.rebuilt,
        "a mass change must not need a neighbour rebuild"
    );
    let (i, j) = model.neighbor().pairs()[0];
    let (i, j) = (i as usize, j as usize);
    let kin = ContactKinematics::sphere_sphere(
        s.position[i],
        s.position[j],
        s.radius[i],
        s.radius[j],
        s.mass[i],
        s.mass[j],
        s.velocity[i],
        s.velocity[j],
        s.omega[i],
        s.omega[j],
    )
    .expect("contact");
    let cf = contact_force(&coef, &kin, &mut TangentialHistory::default(), 0.0);
    assert!(
        same(f[i], cf.force_i),
        "force {:?} vs {:?} (m* not refreshed?)",
        f[i],
        cf.force_i
    );
}

/// One sphere near the corner of an `Inside` box (up to three face contacts), an oblique plane
/// and an `Outside` post (side, cap or rim), with its motion.
#[derive(Debug, Clone)]
struct WallCase {
    mat: u32,
    r: f64,
    /// Position in units of r from the box corner region (0..1 each: overlapping 0 to 3 faces).
    x: DVec3,
    v: DVec3,
    w: DVec3,
}

fn wall_case() -> impl Strategy<Value = WallCase> {
    (
        0u32..3,
        5e-4f64..2e-3,
        (0.9f64..1.2, 0.9f64..1.2, 0.9f64..1.2),
        vec3(0.5),
        vec3(300.0),
    )
        .prop_map(|(mat, r, (x, y, z), v, w)| WallCase {
            mat,
            r,
            x: DVec3::new(x, y, z),
            v,
            w,
        })
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(32))]

    /// The model's wall contacts (sums and per-feature history bookkeeping) equal
    /// contact-hertz's scalar `sphere_wall` + `contact_force` per feature, summed per wall
    /// from zero in the shapes' feature order, bitwise up to the sign of zero, over three
    /// steps (so histories are carried, updated, created and dropped), with the same number
    /// of wall contacts and the same stored histories.
    #[test]
    fn wall_contacts_match_contact_force_bitwise(
        cases in prop::collection::vec(wall_case(), 1..24),
        dt in 1e-7f64..1e-5,
        drift in vec3(2e-4),
    ) {
        use geometry::{FreeSide, Shape, Wall};
        use std::collections::HashMap;
        let mats = vec![deck_material(), second_material(), elastic_material()];
        // Each sphere gets its own corner of a row of identical cells along x (cell k at
        // x = 0.05 k): a container box per cell would overlap, so the walls are one long
        // container box, planes y = 0 and z = 0 being its faces, plus an oblique plane and a
        // post at each sphere's corner region.
        let mut walls = vec![Wall::new(
            "box",
            Shape::Box { min: DVec3::new(-1.0, 0.0, 0.0), max: DVec3::new(2.0, 1.0, 1.0), free: FreeSide::Inside },
        )];
        walls.push(Wall::new(
            "oblique",
            Shape::Plane { point: DVec3::new(0.0, 0.0, 2.2e-3), normal: DVec3::new(0.1, 0.3, -1.0) },
        ));
        let mut s = Spheres::default();
        for (k, c) in cases.iter().enumerate() {
            let x0 = DVec3::new(0.05 * k as f64 + 0.01, 0.0, 0.0);
            let x = x0 + DVec3::new(0.0, c.x.y * c.r, c.x.z * c.r);
            push(&mut s, 100 + k as u64, c.mat, c.r, 2500.0, x, c.v, c.w);
            walls.push(Wall::new(
                "post",
                Shape::Cylinder {
                    start: x + DVec3::new(c.r * c.x.x + 2e-4, 0.0, -1e-3),
                    end: x + DVec3::new(c.r * c.x.x + 2e-4, 0.0, 1e-3),
                    radius: 2e-4,
                    free: FreeSide::Outside,
                },
            ));
        }
        let geometry = Geometry { walls: walls.clone() };
        let wall_mat = deck_material();
        let mut model = ContactModel::new(mats.clone(), geometry, wall_mat, 1e-3);
        let mut reference: HashMap<(u64, usize, u32), DVec3> = HashMap::new();
        let n = s.len();
        for step in 0..3 {
            let (mut f, mut t) = (vec![DVec3::ZERO; n], vec![DVec3::ZERO; n]);
            let stats = model.accumulate(&s, dt, &mut f, &mut t);
            let mut next: HashMap<(u64, usize, u32), DVec3> = HashMap::new();
            for k in 0..n {
                let coef = PairCoefficients::new(&mats[s.material[k] as usize], &wall_mat);
                let (mut rf, mut rt) = (DVec3::ZERO, DVec3::ZERO);
                for (wi, wall) in walls.iter().enumerate() {
                    let (mut acc_f, mut acc_t, mut any) = (DVec3::ZERO, DVec3::ZERO, false);
                    wall.shape.for_each_contact(s.position[k], s.radius[k], &mut |sc| {
                        let Some(kin) = ContactKinematics::sphere_wall(&sc, s.radius[k], s.mass[k], s.velocity[k], s.omega[k]) else {
                            return;
                        };
                        let key = (s.id[k], wi, sc.feature);
                        let mut h = TangentialHistory { shear: reference.get(&key).copied().unwrap_or(DVec3::ZERO) };
                        let cf = contact_force(&coef, &kin, &mut h, dt);
                        acc_f += cf.force_i;
                        acc_t += cf.torque_i;
                        any = true;
                        next.insert(key, h.shear);
                    });
                    if any {
                        rf += acc_f;
                        rt += acc_t;
                    }
                }
                let (rf, rt) = (DVec3::ZERO + rf, DVec3::ZERO + rt);
                prop_assert!(same(f[k], rf), "step {}, sphere {}: force {:?} vs scalar {:?}", step, k, f[k], rf);
                prop_assert!(same(t[k], rt), "step {}, sphere {}: torque {:?} vs scalar {:?}", step, k, t[k], rt);
            }
            prop_assert_eq!(stats.wall_contacts, next.len(), "step {}: wall contacts, model vs scalar", step);
            reference = next;
            let saved = model.export_state();
            let mut stored: HashMap<(u64, usize, u32), DVec3> = HashMap::new();
            for rec in &saved.walls {
                stored.insert((rec.sphere, rec.wall as usize, rec.feature), rec.history.shear);
            }
            let nonzero: HashMap<_, _> = reference.iter().filter(|(_, v)| **v != DVec3::ZERO).map(|(k, v)| (*k, *v)).collect();
            prop_assert_eq!(stored.len(), nonzero.len(), "step {}: stored wall histories", step);
            for (key, v) in &nonzero {
                let got = stored.get(key).copied();
                prop_assert!(got.is_some_and(|g| same(g, *v)), "step {}: history {:?}: {:?} vs scalar {:?}", step, key, got, v);
            }
            for x in &mut s.position {
                *x += drift;
            }
        }
    }
}
