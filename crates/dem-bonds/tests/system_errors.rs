//! Bad input gets a typed error naming the field and the value; a blow-up stops with a
//! diagnosis (step, sphere, force channel).

use dem_bonds::{
    Centreline, Criterion, DemError, DemSystem, ForceChannel, FreeSphereSpec, Owner, RodSpec,
    estimate_time_step,
};
use glam::DVec3;
use validation::bonds::{config, material, straight_rod};

fn ok_dt(rods: &[RodSpec]) -> f64 {
    0.5 * estimate_time_step(&[material(0.0)], rods, &[])
        .expect("valid specs")
        .limit
}

fn build(rods: &[RodSpec], free: &[FreeSphereSpec]) -> Result<DemSystem, DemError> {
    let dt = ok_dt(&[straight_rod(2, false)]);
    DemSystem::new(
        config(dt, DVec3::ZERO, false),
        vec![material(0.0)],
        rods,
        free,
    )
}

fn expect_rod_field(r: Result<DemSystem, DemError>, field: &str, value_has: &str) {
    match r {
        Err(DemError::InvalidRod {
            field: f, value, ..
        }) => {
            assert_eq!(f, field, "wrong field (value {value})");
            assert!(
                value.contains(value_has),
                "value `{value}` should contain `{value_has}`"
            );
        }
        other => panic!("expected InvalidRod {{ field: {field} }}, got {other:?}"),
    }
}

#[test]
fn bad_radius_is_named() {
    for r in [0.0, -1e-6, f64::NAN] {
        let mut rod = straight_rod(3, false);
        rod.radius = r;
        expect_rod_field(build(&[rod], &[]), "radius", &format!("{r:e}"));
    }
}

#[test]
fn rod_with_no_sphere_is_rejected() {
    let mut rod = straight_rod(3, false);
    rod.centreline = Centreline::Straight {
        start: DVec3::ZERO,
        direction: DVec3::X,
        spheres: 0,
    };
    expect_rod_field(build(&[rod], &[]), "centreline.spheres", "0");
}

#[test]
fn non_finite_centreline_is_named() {
    let mut rod = straight_rod(3, false);
    rod.centreline = Centreline::Straight {
        start: DVec3::new(0.0, f64::INFINITY, 0.0),
        direction: DVec3::X,
        spheres: 3,
    };
    expect_rod_field(build(&[rod], &[]), "centreline.start", "inf");
    let mut rod = straight_rod(3, false);
    rod.centreline = Centreline::Straight {
        start: DVec3::ZERO,
        direction: DVec3::ZERO,
        spheres: 3,
    };
    expect_rod_field(build(&[rod], &[]), "centreline.direction", "0e0");
}

#[test]
fn material_ranges_are_named() {
    let rod = straight_rod(3, false);
    let dt = ok_dt(std::slice::from_ref(&rod));
    type Edit = fn(&mut dem_bonds::RodMaterial);
    let cases: [(&str, Edit, f64); 5] = [
        ("poisson_ratio", |m| m.poisson_ratio = 0.5, 0.5),
        ("poisson_ratio", |m| m.poisson_ratio = -1.2, -1.2),
        ("contact.restitution", |m| m.contact.restitution = 0.0, 0.0),
        ("contact.restitution", |m| m.contact.restitution = 1.5, 1.5),
        (
            "contact.poisson_ratio",
            |m| m.contact.poisson_ratio = 0.7,
            0.7,
        ),
    ];
    for (field, edit, value) in cases {
        let mut m = material(0.0);
        edit(&mut m);
        match DemSystem::new(
            config(dt, DVec3::ZERO, false),
            vec![m],
            std::slice::from_ref(&rod),
            &[],
        ) {
            Err(DemError::InvalidMaterial {
                index: 0,
                field: f,
                value: v,
                ..
            }) => {
                assert_eq!(f, field);
                assert_eq!(v, value, "field {field}");
            }
            other => panic!("expected InvalidMaterial {field} = {value}, got {other:?}"),
        }
    }
    let mut m = material(0.0);
    m.bond_youngs_modulus = f64::NAN;
    let e = DemSystem::new(config(dt, DVec3::ZERO, false), vec![m], &[rod], &[]).unwrap_err();
    assert!(
        e.to_string().contains("bond_youngs_modulus") && e.to_string().contains("finite"),
        "message: {e}"
    );
}

#[test]
fn overlapping_rods_name_both_spheres_and_rods() {
    let a = straight_rod(5, false);
    let mut b = straight_rod(5, false);
    b.centreline = Centreline::Straight {
        start: DVec3::new(4e-6, 1.5e-6, 0.0),
        direction: DVec3::Y,
        spheres: 3,
    };
    match build(&[a, b], &[]) {
        Err(DemError::Overlap {
            a,
            owner_a,
            b,
            owner_b,
            distance,
            contact,
        }) => {
            // Rod 1's first sphere (id 5) at (4, 1.5, 0) µm overlaps rod 0's sphere 2 (id 2) at (4, 0, 0) µm.
            assert_eq!((a, b), (2, 5));
            assert_eq!(owner_a, Owner::Rod { rod: 0, index: 2 });
            assert_eq!(owner_b, Owner::Rod { rod: 1, index: 0 });
            assert!(
                (distance - 1.5e-6).abs() < 1e-15 && (contact - 2e-6).abs() < 1e-15,
                "distance {distance}, contact {contact}"
            );
        }
        other => panic!("expected Overlap, got {other:?}"),
    }
    // Touching rods (distance = 2 r) are fine.
    let a = straight_rod(5, false);
    let mut b = straight_rod(5, false);
    b.centreline = Centreline::Straight {
        start: DVec3::new(0.0, 2e-6, 0.0),
        direction: DVec3::X,
        spheres: 5,
    };
    assert!(build(&[a, b], &[]).is_ok());
}

#[test]
fn sharp_polyline_corner_self_overlap_is_rejected() {
    let mut rod = straight_rod(5, false);
    // A hairpin: back along itself after 4 µm -> spheres 1 and 3 coincide.
    rod.centreline = Centreline::Polyline {
        points: vec![
            DVec3::ZERO,
            DVec3::new(4e-6, 0.0, 0.0),
            DVec3::new(0.0, 0.0, 0.0),
        ],
        spheres: 5,
    };
    match build(&[rod], &[]) {
        Err(DemError::Overlap { a, b, owner_a, .. }) => {
            assert_eq!((a, b), (1, 3), "pair");
            assert_eq!(owner_a, Owner::Rod { rod: 0, index: 1 });
        }
        other => panic!("expected Overlap, got {other:?}"),
    }
}

#[test]
fn sphere_outside_domain_is_named() {
    let mut rod = straight_rod(3, false);
    rod.centreline = Centreline::Straight {
        start: DVec3::new(0.0, 0.0, 1e-3 - 0.5e-6),
        direction: DVec3::X,
        spheres: 3,
    };
    match build(&[rod], &[]) {
        Err(DemError::OutsideDomain {
            id,
            position,
            owner,
            ..
        }) => {
            assert_eq!(id, 0);
            assert_eq!(owner, Owner::Rod { rod: 0, index: 0 });
            assert_eq!(position, DVec3::new(0.0, 0.0, 1e-3 - 0.5e-6));
        }
        other => panic!("expected OutsideDomain, got {other:?}"),
    }
    let free = FreeSphereSpec {
        material: 0,
        radius: 1e-6,
        position: DVec3::new(2e-3, 0.0, 0.0),
        velocity: DVec3::ZERO,
        omega: DVec3::ZERO,
        fixity: Default::default(),
    };
    match build(&[], &[free]) {
        Err(DemError::OutsideDomain { owner, .. }) => assert_eq!(owner, Owner::Free { index: 0 }),
        other => panic!("expected OutsideDomain, got {other:?}"),
    }
}

#[test]
fn time_step_above_limit_is_rejected_unless_overridden() {
    let rods = [straight_rod(4, false)];
    let report = estimate_time_step(&[material(0.2)], &rods, &[]).unwrap();
    let dt = 1.01 * report.limit;
    match DemSystem::new(
        config(dt, DVec3::ZERO, false),
        vec![material(0.2)],
        &rods,
        &[],
    ) {
        Err(DemError::TimeStepTooLarge {
            dt: d,
            limit,
            criterion,
        }) => {
            assert_eq!(d, dt);
            assert_eq!(limit, report.limit);
            // ν = 0.3 < 0.75: the shear–bending analogue is the strictest bond criterion.
            assert_eq!(criterion, Criterion::BondShearBending);
        }
        other => panic!("expected TimeStepTooLarge, got {other:?}"),
    }
    assert!(
        DemSystem::new(
            config(dt, DVec3::ZERO, true),
            vec![material(0.2)],
            &rods,
            &[]
        )
        .is_ok()
    );
}

#[test]
fn config_fields_are_named() {
    let rods = [straight_rod(2, false)];
    let dt = ok_dt(&rods);
    let mut c = config(dt, DVec3::ZERO, false);
    c.domain_max.y = c.domain_min.y;
    let e = DemSystem::new(c, vec![material(0.0)], &rods, &[]).unwrap_err();
    assert!(
        matches!(&e, DemError::InvalidConfig { field, .. } if field == "domain_max.y"),
        "{e:?}"
    );
    let mut c = config(dt, DVec3::ZERO, false);
    c.dt = -1.0;
    let e = DemSystem::new(c, vec![material(0.0)], &rods, &[]).unwrap_err();
    assert!(
        matches!(&e, DemError::InvalidConfig { field, value, .. } if field == "dt" && value == "-1"),
        "{e:?}"
    );
    let mut c = config(dt, DVec3::ZERO, false);
    c.wall_material.restitution = 2.0;
    let e = DemSystem::new(c, vec![material(0.0)], &rods, &[]).unwrap_err();
    assert!(
        matches!(&e, DemError::InvalidConfig { field, .. } if field == "wall_material.restitution"),
        "{e:?}"
    );
}

#[test]
fn external_loads_are_checked() {
    let rods = [straight_rod(3, false)];
    let mut sys = build(&rods, &[]).unwrap();
    let e = sys
        .set_external_loads(&[DVec3::ZERO; 2], &[DVec3::ZERO; 3])
        .unwrap_err();
    assert!(
        matches!(&e, DemError::InvalidInput { field, value, .. } if field == "external_force.len()" && value == "2"),
        "{e:?}"
    );
    let mut f = [DVec3::ZERO; 3];
    f[1].x = f64::NAN;
    let e = sys.set_external_loads(&f, &[DVec3::ZERO; 3]).unwrap_err();
    assert!(
        matches!(&e, DemError::InvalidInput { field, .. } if field == "external_force[1]"),
        "{e:?}"
    );
}

#[test]
fn blow_up_names_step_sphere_and_channel() {
    // A huge pulling load on the last sphere of a free rod: the bond normal force dominates and
    // the end sphere exceeds the speed bound within a few steps.
    let rods = [straight_rod(4, false)];
    let mut sys = build(&rods, &[]).unwrap();
    let mut f = [DVec3::ZERO; 4];
    f[3] = DVec3::new(1e3, 0.0, 0.0);
    sys.set_external_loads(&f, &[DVec3::ZERO; 4]).unwrap();
    let err = sys.advance(1000).unwrap_err();
    match &err {
        DemError::Unstable {
            step,
            sphere_id,
            channel,
            criterion,
            ..
        } => {
            assert!(*step >= 1 && *step < 1000, "step {step}");
            assert_eq!(*sphere_id, 3, "{err}");
            assert_eq!(*channel, ForceChannel::External, "{err}");
            assert!(criterion.contains("above the bound"), "{err}");
        }
        other => panic!("expected Unstable, got {other:?}"),
    }
}

#[test]
fn too_large_step_blow_up_names_the_bond_normal_channel() {
    // Axial motion only, 3x the axial criterion (allowed by the override): the axial mode
    // grows and the bond normal force dominates the fastest sphere.
    let rods = [straight_rod(10, false)];
    let report = estimate_time_step(&[material(0.0)], &rods, &[]).unwrap();
    let dt = 3.0 * report.limit_of(Criterion::BondAxial);
    let mut sys = DemSystem::new(
        config(dt, DVec3::ZERO, true),
        vec![material(0.0)],
        &rods,
        &[],
    )
    .unwrap();
    for id in 0..10u64 {
        let v = if id % 2 == 0 { 1e-3 } else { -1e-3 };
        sys.set_velocity(id, DVec3::new(v, 0.0, 0.0), DVec3::ZERO)
            .unwrap();
    }
    match sys.advance(10_000).unwrap_err() {
        DemError::Unstable { channel, step, .. } => {
            assert_eq!(channel, ForceChannel::BondNormal);
            assert!(step < 200, "took {step} steps to blow up");
        }
        other => panic!("expected Unstable, got {other:?}"),
    }
}

#[test]
fn sphere_leaving_the_domain_during_a_run_stops_it_with_a_diagnosis() {
    // A free sphere 2 µm from the +x face of the ±1 mm domain, moving out at 1 mm/s, no walls:
    // it must be reported at the step its centre crosses x = 1 mm, not lost silently.
    let dt = ok_dt(&[straight_rod(2, false)]);
    let x0 = 1e-3 - 2e-6;
    let v = 1e-3;
    let free = FreeSphereSpec {
        material: 0,
        radius: 1e-6,
        position: DVec3::new(x0, 0.0, 0.0),
        velocity: DVec3::new(v, 0.0, 0.0),
        omega: DVec3::ZERO,
        fixity: Default::default(),
    };
    let mut sys = DemSystem::new(
        config(dt, DVec3::ZERO, false),
        vec![material(0.0)],
        &[],
        &[free],
    )
    .expect("valid start");
    let expected_step = ((1e-3 - x0) / (v * dt)).ceil() as u64;
    match sys.advance(10 * expected_step) {
        Err(DemError::LeftDomain {
            step,
            sphere_id,
            owner,
            position,
            ..
        }) => {
            assert_eq!(sphere_id, 0);
            assert_eq!(owner, Owner::Free { index: 0 });
            assert!(
                position.x > 1e-3,
                "reported centre {position} must be outside"
            );
            assert!(
                step.abs_diff(expected_step) <= 1,
                "stop step: expected {expected_step} ± 1, got {step}"
            );
        }
        other => panic!("expected LeftDomain, got {other:?}"),
    }
}

#[test]
fn sphere_overlapping_a_wall_at_start_is_named() {
    // A rod whose first sphere (r = 1 µm) sits 0.5 µm above a floor plane: overlap 0.5 µm.
    let mut rod = straight_rod(3, false);
    rod.centreline = Centreline::Straight {
        start: DVec3::new(0.0, 0.0, 0.5e-6),
        direction: DVec3::X,
        spheres: 3,
    };
    let mut cfg = config(ok_dt(&[straight_rod(2, false)]), DVec3::ZERO, false);
    cfg.walls = geometry::Geometry {
        walls: vec![geometry::Wall::new(
            "floor",
            geometry::Shape::Plane {
                point: DVec3::ZERO,
                normal: DVec3::Z,
            },
        )],
    };
    match DemSystem::new(
        cfg.clone(),
        vec![material(0.0)],
        std::slice::from_ref(&rod),
        &[],
    ) {
        Err(DemError::WallOverlap {
            id,
            owner,
            wall,
            distance,
            radius,
        }) => {
            assert_eq!((id, owner), (0, Owner::Rod { rod: 0, index: 0 }));
            assert_eq!(wall, "floor");
            assert!(
                (distance - 0.5e-6).abs() < 1e-15 && radius == 1e-6,
                "distance {distance:e} (expected 5e-7), radius {radius:e}"
            );
        }
        other => panic!("expected WallOverlap, got {other:?}"),
    }
    // Exactly touching is accepted.
    rod.centreline = Centreline::Straight {
        start: DVec3::new(0.0, 0.0, 1e-6),
        direction: DVec3::X,
        spheres: 3,
    };
    DemSystem::new(cfg, vec![material(0.0)], &[rod], &[])
        .unwrap_or_else(|e| panic!("a sphere touching the floor must be accepted: {e}"));
}
