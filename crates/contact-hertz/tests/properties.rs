//! Property and unit tests of the contact laws: conservation, objectivity, pair symmetry,
//! Coulomb bound, input validation, and wall contacts through the geometry crate.

use contact_hertz::{
    ContactError, ContactKinematics, Material, PairCoefficients, TangentialHistory,
    beta_from_restitution, contact_force, rayleigh_time, restitution_from_beta,
};
use geometry::SurfaceContact;
use glam::{DQuat, DVec3};
use proptest::prelude::*;
use validation::contact::{geometry_targets, wall_rebound};

fn mat(e: f64, mu: f64, mu_r: f64) -> Material {
    Material {
        youngs_modulus: 5.0e6,
        poisson_ratio: 0.45,
        restitution: e,
        friction: mu,
        rolling_friction: mu_r,
    }
}

fn v3(r: f64) -> impl Strategy<Value = DVec3> {
    (-r..r, -r..r, -r..r).prop_map(|(x, y, z)| DVec3::new(x, y, z))
}

fn unit() -> impl Strategy<Value = DVec3> {
    v3(1.0).prop_filter_map("zero", |v| (v.length() > 1e-2).then(|| v.normalize()))
}

fn coef() -> impl Strategy<Value = PairCoefficients> {
    (
        0.05..1.0f64,
        0.0..1.0f64,
        0.0..0.5f64,
        1e6..1e9f64,
        0.0..0.49f64,
    )
        .prop_map(|(e, mu, mr, ym, nu)| {
            let m = Material {
                youngs_modulus: ym,
                poisson_ratio: nu,
                restitution: e,
                friction: mu,
                rolling_friction: mr,
            };
            PairCoefficients::new(&m, &m)
        })
}

/// A random overlapping sphere pair: (x_i, x_j, r_i, r_j, m_i, m_j, v_i, v_j, w_i, w_j).
#[derive(Debug, Clone, Copy)]
struct Pair {
    xi: DVec3,
    xj: DVec3,
    ri: f64,
    rj: f64,
    mi: f64,
    mj: f64,
    vi: DVec3,
    vj: DVec3,
    wi: DVec3,
    wj: DVec3,
}

fn pair() -> impl Strategy<Value = Pair> {
    (
        v3(0.01),
        unit(),
        (1e-4..2e-3f64, 1e-4..2e-3f64, 1e-4..0.2f64),
        (1e-7..1e-4f64, 1e-7..1e-4f64),
        (v3(1.0), v3(1.0), v3(500.0), v3(500.0)),
    )
        .prop_map(|(xi, n, (ri, rj, frac), (mi, mj), (vi, vj, wi, wj))| {
            let overlap = frac * ri.min(rj);
            Pair {
                xi,
                xj: xi - n * (ri + rj - overlap),
                ri,
                rj,
                mi,
                mj,
                vi,
                vj,
                wi,
                wj,
            }
        })
}

fn kin(p: &Pair) -> ContactKinematics {
    ContactKinematics::sphere_sphere(p.xi, p.xj, p.ri, p.rj, p.mi, p.mj, p.vi, p.vj, p.wi, p.wj)
        .unwrap()
}

fn shear_for(p: &Pair, s: DVec3) -> TangentialHistory {
    let n = (p.xi - p.xj).normalize();
    TangentialHistory {
        shear: s - n * s.dot(n),
    }
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(1000))]

    /// Linear and angular momentum are conserved by a sphere–sphere contact exactly (up to
    /// rounding): the LIGGGHTS lever arms R − δ/2 add up to the centre distance.
    #[test]
    fn contact_conserves_angular_momentum(c in coef(), p in pair(), s in v3(1e-5), dt in 1e-7..1e-5f64) {
        let k = kin(&p);
        let mut h = shear_for(&p, s);
        let f = contact_force(&c, &k, &mut h, dt);
        let l = p.xi.cross(f.force_i) + p.xj.cross(f.force_j()) + f.torque_i + f.torque_j;
        let scale = f.force_i.length() * (p.ri + p.rj + p.xi.length())
            + f.torque_i.length() + f.torque_j.length() + 1e-300;
        prop_assert!(l.length() <= 1e-12 * scale, "angular momentum rate {:?} (scale {})", l, scale);
        prop_assert!(h.shear.dot(k.normal).abs() <= 1e-12 * h.shear.length() + 1e-300,
            "stored shear left the tangent plane");
    }

    /// Rotating every input rotates every output (objectivity).
    #[test]
    fn contact_is_objective(c in coef(), p in pair(), s in v3(1e-5), axis in unit(), ang in 0.0..std::f64::consts::TAU) {
        let q = DQuat::from_axis_angle(axis, ang);
        let pr = Pair {
            xi: q * p.xi, xj: q * p.xj, vi: q * p.vi, vj: q * p.vj, wi: q * p.wi, wj: q * p.wj, ..p
        };
        let mut h = shear_for(&p, s);
        let mut hr = TangentialHistory { shear: q * h.shear };
        let f = contact_force(&c, &kin(&p), &mut h, 1e-6);
        let fr = contact_force(&c, &kin(&pr), &mut hr, 1e-6);
        let tol = |v: DVec3| 1e-9 * v.length() + 1e-300;
        prop_assert!((q * f.force_i - fr.force_i).length() <= tol(f.force_i));
        prop_assert!((q * f.torque_i - fr.torque_i).length() <= tol(f.torque_i) + 1e-12 * f.force_i.length() * p.ri);
        prop_assert!((q * f.torque_j - fr.torque_j).length() <= tol(f.torque_j) + 1e-12 * f.force_i.length() * p.rj);
        prop_assert!((q * h.shear - hr.shear).length() <= 1e-9 * h.shear.length() + 1e-20);
        prop_assert_eq!(f.sliding, fr.sliding);
    }

    /// Swapping the roles of i and j (and negating the stored shear) gives the same physics.
    #[test]
    fn contact_is_symmetric_in_i_j(c in coef(), p in pair(), s in v3(1e-5)) {
        let swapped = Pair {
            xi: p.xj, xj: p.xi, ri: p.rj, rj: p.ri, mi: p.mj, mj: p.mi, vi: p.vj, vj: p.vi, wi: p.wj, wj: p.wi,
        };
        let mut h = shear_for(&p, s);
        let mut hs = TangentialHistory { shear: -h.shear };
        let f = contact_force(&c, &kin(&p), &mut h, 1e-6);
        let fs = contact_force(&c, &kin(&swapped), &mut hs, 1e-6);
        let tol = 1e-9 * f.force_i.length() + 1e-300;
        prop_assert!((fs.force_i + f.force_i).length() <= tol, "{:?} vs {:?}", fs.force_i, f.force_i);
        let ttol = 1e-9 * (f.torque_i.length() + f.torque_j.length()) + 1e-300;
        prop_assert!((fs.torque_i - f.torque_j).length() <= ttol);
        prop_assert!((fs.torque_j - f.torque_i).length() <= ttol);
        prop_assert!((hs.shear + h.shear).length() <= 1e-9 * h.shear.length() + 1e-300);
    }

    /// Coulomb cap on the spring: when sliding |F_t| = μ|F_n|; the stored spring force never
    /// exceeds μ|F_n|.
    #[test]
    fn coulomb_cap(c in coef(), p in pair(), s in v3(1e-4)) {
        let k = kin(&p);
        let mut h = shear_for(&p, s);
        let f = contact_force(&c, &k, &mut h, 1e-6);
        let ft = f.force_i - k.normal * f.force_i.dot(k.normal);
        let cap = c.friction * f.normal_force.abs();
        let kt = 8.0 * c.g_star * (k.r_eff * k.overlap).sqrt();
        prop_assert!(kt * h.shear.length() <= cap * (1.0 + 1e-12) + 1e-300,
            "spring {} > cap {}", kt * h.shear.length(), cap);
        if f.sliding {
            prop_assert!((ft.length() - cap).abs() <= 1e-9 * cap + 1e-300, "|F_t| {} vs μ|F_n| {}", ft.length(), cap);
        }
    }

    /// Static overlap without motion: pure Hertz force k_n δ along the normal, no torque.
    #[test]
    fn static_overlap_is_pure_hertz(c in coef(), p in pair()) {
        let still = Pair { vi: DVec3::ZERO, vj: DVec3::ZERO, wi: DVec3::ZERO, wj: DVec3::ZERO, ..p };
        let k = kin(&still);
        let mut h = TangentialHistory::default();
        let f = contact_force(&c, &k, &mut h, 1e-6);
        let fref = 4.0 / 3.0 * c.e_star * (k.r_eff * k.overlap).sqrt() * k.overlap;
        prop_assert!((f.force_i - k.normal * fref).length() <= 1e-12 * fref);
        prop_assert_eq!(f.torque_i, DVec3::ZERO);
        prop_assert_eq!(h.shear, DVec3::ZERO);
    }

    /// Rolling friction opposes the relative spin, with magnitude μ_r k_n δ R* for a spin about
    /// a tangent axis (sphere–sphere) and μ_r k_n δ R for a wall (LIGGGHTS 3.8.0).
    #[test]
    fn cdt_opposes_spin(c in coef(), p in pair(), w in 1.0..500.0f64) {
        prop_assume!(c.rolling_friction > 0.0);
        let n = (p.xi - p.xj).normalize();
        let t = n.any_orthonormal_vector();
        // Pure relative rolling about t, no sliding: ω_i = w t, ω_j chosen so v_t,rel = 0.
        // A normal velocity makes the total normal force differ from the elastic one (CDT uses
        // the elastic force k_n δ).
        let still = Pair { vi: n * 0.3, vj: DVec3::ZERO, wi: t * w, wj: DVec3::ZERO, ..p };
        let k = kin(&still);
        let mut h = TangentialHistory::default();
        let cfrict = c.with_friction(0.0).expect("μ = 0 is valid");
        let f = contact_force(&cfrict, &k, &mut h, 1e-6);
        let kn_delta = 4.0 / 3.0 * c.e_star * (k.r_eff * k.overlap).sqrt() * k.overlap;
        prop_assert!((f.normal_elastic - kn_delta).abs() <= 1e-12 * kn_delta);
        let mag = c.rolling_friction * kn_delta * k.r_eff;
        prop_assert!((f.torque_i + t * mag).length() <= 1e-9 * mag, "τ_i {:?}, expected {:?}", f.torque_i, -t * mag);
        prop_assert!((f.torque_j - t * mag).length() <= 1e-9 * mag);
        // Wall.
        let sc = SurfaceContact { feature: 0, normal: DVec3::Z, distance: p.ri * 0.9, point: DVec3::ZERO };
        let kw = ContactKinematics::sphere_wall(&sc, p.ri, p.mi, DVec3::ZERO, DVec3::X * w).unwrap();
        let fw = contact_force(&cfrict, &kw, &mut TangentialHistory::default(), 1e-6);
        let magw = c.rolling_friction * fw.normal_elastic * p.ri;
        prop_assert!((fw.torque_i + DVec3::X * magw).length() <= 1e-9 * magw, "{:?} vs {}", fw.torque_i, magw);
    }
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(48))]

    /// A normal hit on any wall shape (plane, container floor, post, polygon face, polygon
    /// vertex) rebounds exactly as on the reference plane z = 0.
    #[test]
    fn every_wall_shape_rebounds_like_a_plane(e in 0.2..0.95f64, v in 0.1..1.0f64, which in 0usize..5) {
        let m = mat(e, 0.5, 0.1);
        let reference = wall_rebound(
            geometry::Shape::Plane { point: DVec3::ZERO, normal: DVec3::Z }, DVec3::ZERO, DVec3::Z, &m, v,
        );
        let (name, shape, p, n) = geometry_targets().swap_remove(which);
        let measured = wall_rebound(shape, p, n, &m, v);
        prop_assert!((measured - reference).abs() <= 1e-9 * reference,
            "{}: reference (plane) {}, measured {}, tolerance 1e-9 relative", name, reference, measured);
        prop_assert!((measured - e).abs() <= 0.02 * e, "{}: e {} vs rebound {}", name, e, measured);
    }
}

#[test]
fn material_validation_names_field_and_value() {
    let good = mat(0.5, 0.3, 0.1);
    assert!(good.validate().is_ok());
    let cases: [(Material, &str, f64); 9] = [
        (
            Material {
                youngs_modulus: 0.0,
                ..good
            },
            "youngs_modulus",
            0.0,
        ),
        (
            Material {
                youngs_modulus: f64::INFINITY,
                ..good
            },
            "youngs_modulus",
            f64::INFINITY,
        ),
        (
            Material {
                poisson_ratio: 0.5,
                ..good
            },
            "poisson_ratio",
            0.5,
        ),
        (
            Material {
                poisson_ratio: -1.0,
                ..good
            },
            "poisson_ratio",
            -1.0,
        ),
        (
            Material {
                restitution: 0.0,
                ..good
            },
            "restitution",
            0.0,
        ),
        (
            Material {
                restitution: 1.2,
                ..good
            },
            "restitution",
            1.2,
        ),
        (
            Material {
                friction: -0.1,
                ..good
            },
            "friction",
            -0.1,
        ),
        (
            Material {
                rolling_friction: -1e-3,
                ..good
            },
            "rolling_friction",
            -1e-3,
        ),
        (
            Material {
                friction: f64::NAN,
                ..good
            },
            "friction",
            f64::NAN,
        ),
    ];
    for (m, field, value) in cases {
        match m.validate() {
            Err(ContactError::InvalidMaterial {
                field: f,
                value: v,
                reason,
            }) => {
                assert_eq!(f, field);
                assert!(
                    v == value || (v.is_nan() && value.is_nan()),
                    "{v} vs {value}"
                );
                assert!(!reason.is_empty());
                let msg = m.validate().unwrap_err().to_string();
                assert!(
                    msg.contains(field),
                    "message `{msg}` does not name `{field}`"
                );
            }
            Ok(()) => panic!("{m:?} must be rejected for {field}"),
        }
    }
}

#[test]
fn pair_coefficients_rules() {
    let a = mat(0.3, 0.5, 0.1);
    let b = Material {
        youngs_modulus: 2.0e7,
        poisson_ratio: 0.25,
        restitution: 0.9,
        friction: 0.1,
        rolling_friction: 0.0,
    };
    let aa = PairCoefficients::new(&a, &a);
    let e = a.youngs_modulus;
    let nu = a.poisson_ratio;
    assert!((aa.e_star - e / (2.0 * (1.0 - nu * nu))).abs() < 1e-9 * aa.e_star);
    assert!((aa.g_star - e / (4.0 * (2.0 - nu) * (1.0 + nu))).abs() < 1e-9 * aa.g_star);
    assert!((aa.restitution() - 0.3).abs() < 1e-12);
    let ab = PairCoefficients::new(&a, &b);
    assert!((ab.restitution() - 0.6).abs() < 1e-12, "mean restitution");
    assert!((ab.friction - 0.3).abs() < 1e-15);
    assert!((ab.rolling_friction - 0.05).abs() < 1e-15);
    assert_eq!(
        PairCoefficients::new(&a, &b).e_star,
        PairCoefficients::new(&b, &a).e_star
    );
    // Explicit LIGGGHTS-style pair values.
    let w = PairCoefficients::with(&a, &b, 0.7, 0.2, 0.05).unwrap();
    assert_eq!((w.e_star, w.g_star), (ab.e_star, ab.g_star));
    assert!((w.restitution() - 0.7).abs() < 1e-12);
    assert_eq!((w.friction, w.rolling_friction), (0.2, 0.05));
    assert!(matches!(
        PairCoefficients::with(&a, &b, 1.5, 0.2, 0.0),
        Err(ContactError::InvalidMaterial {
            field: "pair.restitution",
            ..
        })
    ));
    assert!(matches!(
        aa.with_friction(-1.0),
        Err(ContactError::InvalidMaterial {
            field: "pair.friction",
            ..
        })
    ));
    assert!(matches!(
        PairCoefficients::try_new(
            &a,
            &Material {
                poisson_ratio: 0.7,
                ..b
            }
        ),
        Err(ContactError::InvalidMaterial {
            field: "poisson_ratio",
            ..
        })
    ));
    // β for e = 1 is 0 (no damping); the inverse recovers e.
    assert_eq!(beta_from_restitution(1.0), 0.0);
    for e in [0.1, 0.3, 0.5, 0.9] {
        assert!((restitution_from_beta(beta_from_restitution(e)) - e).abs() < 1e-12);
    }
}

#[test]
fn kinematics_constructors() {
    let (r1, r2) = (1e-3, 2e-3);
    let k = ContactKinematics::sphere_sphere(
        DVec3::ZERO,
        DVec3::new(2.9e-3, 0.0, 0.0),
        r1,
        r2,
        1.0,
        3.0,
        DVec3::X,
        DVec3::ZERO,
        DVec3::Y,
        DVec3::Z,
    )
    .unwrap();
    assert!((k.overlap - 1e-4).abs() < 1e-15);
    assert!((k.normal + DVec3::X).length() < 1e-15);
    assert!((k.r_eff - 2e-3 / 3.0).abs() < 1e-15);
    assert!((k.m_eff - 0.75).abs() < 1e-15);
    assert!((k.lever_i - 0.95e-3).abs() < 1e-15 && (k.lever_j - 1.95e-3).abs() < 1e-15);
    assert!(!k.is_wall());
    // Two unit-mass spheres of radii r1, r2 at rest at xi, xj.
    let at_rest = |xi: DVec3, xj: DVec3| {
        let z = DVec3::ZERO;
        ContactKinematics::sphere_sphere(xi, xj, r1, r2, 1.0, 1.0, z, z, z, z)
    };
    let apart = at_rest(DVec3::ZERO, DVec3::new(3.1e-3, 0.0, 0.0));
    assert!(apart.is_none());
    let same = at_rest(DVec3::ONE, DVec3::ONE);
    assert!(same.is_none(), "coincident centres have no normal");
    let sc = SurfaceContact {
        feature: 3,
        normal: DVec3::Y,
        distance: 0.8e-3,
        point: DVec3::ZERO,
    };
    let kw = ContactKinematics::sphere_wall(&sc, r1, 2.0, DVec3::X, DVec3::Z).unwrap();
    assert!((kw.overlap - 0.2e-3).abs() < 1e-15);
    assert!((kw.lever_i - 0.9e-3).abs() < 1e-15);
    assert_eq!((kw.r_eff, kw.m_eff, kw.lever_j), (r1, 2.0, 0.0));
    assert!(kw.is_wall());
    let far = SurfaceContact {
        distance: 1.1e-3,
        ..sc
    };
    assert!(ContactKinematics::sphere_wall(&far, r1, 2.0, DVec3::X, DVec3::Z).is_none());
}

/// LIGGGHTS 3.8 `tangential_model_history.h`: the stored shear is projected onto the new
/// tangent plane without restoring its length; below the cap it gives F_t = −k_t shear − γ_t v_t.
#[test]
fn history_projection_without_rescale() {
    let c = PairCoefficients::new(&mat(0.5, 1.0, 0.0), &mat(0.5, 1.0, 0.0));
    let n = DVec3::new(0.0, 0.6, 0.8);
    let k = ContactKinematics {
        normal: n,
        overlap: 1e-5,
        r_eff: 1e-3,
        m_eff: 1e-5,
        v_rel: DVec3::ZERO,
        omega_i: DVec3::ZERO,
        omega_j: DVec3::ZERO,
        lever_i: 1e-3,
        lever_j: 0.0,
    };
    let s0 = DVec3::new(1e-8, 1e-8, 0.0); // has a component along n
    let mut h = TangentialHistory { shear: s0 };
    let f = contact_force(&c, &k, &mut h, 1e-6);
    let projected = s0 - n * s0.dot(n);
    assert!(
        (h.shear - projected).length() < 1e-22,
        "stored {:?}, expected {:?}",
        h.shear,
        projected
    );
    assert!(h.shear.length() < s0.length());
    let kt = 8.0 * c.g_star * (1e-3f64 * 1e-5).sqrt();
    let ft = f.force_i - n * f.force_i.dot(n);
    assert!((ft + projected * kt).length() < 1e-12 * kt * projected.length());
    assert!(!f.sliding);
}

#[test]
fn opening_contact_clears_history() {
    let c = PairCoefficients::new(&mat(0.5, 0.5, 0.1), &mat(0.5, 0.5, 0.1));
    let k = ContactKinematics {
        normal: DVec3::Z,
        overlap: 0.0,
        r_eff: 1e-3,
        m_eff: 1e-5,
        v_rel: DVec3::X,
        omega_i: DVec3::ZERO,
        omega_j: DVec3::ZERO,
        lever_i: 1e-3,
        lever_j: 0.0,
    };
    let mut h = TangentialHistory { shear: DVec3::X };
    let f = contact_force(&c, &k, &mut h, 1e-6);
    assert_eq!(f.force_i, DVec3::ZERO);
    assert_eq!(h.shear, DVec3::ZERO);
}

#[test]
fn rayleigh_time_of_anchor_material() {
    // settle.in: E = 5 MPa, ν = 0.45, ρ = 2500, R = 1.5 mm. G = E/(2(1+ν)) = 1.7241e6 Pa,
    // π R √(ρ/G) = 1.79444e-4 s, / (0.1631·0.45 + 0.8766 = 0.949995) = 1.88890e-4 s.
    let t = rayleigh_time(&mat(0.3, 0.5, 0.1), 1.5e-3, 2500.0);
    assert!(
        (t - 1.88890e-4).abs() < 1e-3 * 1.88890e-4,
        "reference 1.88890e-4 s, measured {t}, tolerance 0.1 %"
    );
}
