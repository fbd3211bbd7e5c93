//! Unit and property tests of the wall shapes: exact signed distance against independent
//! brute-force references, and the sphere-contact invariants.

use geometry::{ConstrictionSpec, FreeSide, Geometry, GeometryError, Shape, SurfaceContact, Wall};
use glam::{DVec2, DVec3};
use proptest::prelude::*;

// ------------------------------------------------------------------------------------------
// Independent references (computed differently from the crate: distance to every face patch).

fn seg_dist(q: DVec2, a: DVec2, b: DVec2) -> f64 {
    let e = b - a;
    let s = ((q - a).dot(e) / e.length_squared()).clamp(0.0, 1.0);
    (q - (a + e * s)).length()
}

/// Winding number (not the crossing number the crate uses).
fn winding_inside(v: &[[f64; 2]], q: DVec2) -> bool {
    let mut wn = 0i32;
    let n = v.len();
    for i in 0..n {
        let a = DVec2::from(v[i]);
        let b = DVec2::from(v[(i + 1) % n]);
        let cross = (b - a).perp_dot(q - a);
        if a.y <= q.y {
            if b.y > q.y && cross > 0.0 {
                wn += 1;
            }
        } else if b.y <= q.y && cross < 0.0 {
            wn -= 1;
        }
    }
    wn != 0
}

fn prism_ref(v: &[[f64; 2]], z0: f64, z1: f64, free: FreeSide, q: DVec3) -> f64 {
    let q2 = q.truncate();
    let n = v.len();
    let mut d = f64::INFINITY;
    let mut dbound = f64::INFINITY;
    for i in 0..n {
        let ds = seg_dist(q2, DVec2::from(v[i]), DVec2::from(v[(i + 1) % n]));
        dbound = dbound.min(ds);
        let dzc = q.z - q.z.clamp(z0, z1);
        d = d.min((ds * ds + dzc * dzc).sqrt());
    }
    let ins2 = winding_inside(v, q2);
    for zc in [z0, z1] {
        let dz = q.z - zc;
        let dc = if ins2 {
            dz.abs()
        } else {
            (dbound * dbound + dz * dz).sqrt()
        };
        d = d.min(dc);
    }
    let inside = ins2 && q.z > z0 && q.z < z1;
    let solid = match free {
        FreeSide::Outside => inside,
        FreeSide::Inside => !inside,
    };
    if solid { -d } else { d }
}

fn cyl_ref(s: DVec3, e: DVec3, r: f64, free: FreeSide, q: DVec3) -> f64 {
    let l = (e - s).length();
    let a = (e - s) / l;
    let t = (q - s).dot(a);
    let rho = ((q - s) - a * t).length();
    let side = ((t - t.clamp(0.0, l)).powi(2) + (rho - r).powi(2)).sqrt();
    let cap0 = (t * t + (rho - rho.min(r)).powi(2)).sqrt();
    let cap1 = ((t - l).powi(2) + (rho - rho.min(r)).powi(2)).sqrt();
    let d = side.min(cap0).min(cap1);
    let inside = rho < r && t > 0.0 && t < l;
    let solid = match free {
        FreeSide::Outside => inside,
        FreeSide::Inside => !inside,
    };
    if solid { -d } else { d }
}

fn box_ref(lo: DVec3, hi: DVec3, free: FreeSide, q: DVec3) -> f64 {
    let mut d = f64::INFINITY;
    for k in 0..3 {
        for s in [lo[k], hi[k]] {
            let mut p = q.clamp(lo, hi);
            p[k] = s;
            d = d.min((q - p).length());
        }
    }
    let inside = q.cmpgt(lo).all() && q.cmplt(hi).all();
    let solid = match free {
        FreeSide::Outside => inside,
        FreeSide::Inside => !inside,
    };
    if solid { -d } else { d }
}

// ------------------------------------------------------------------------------------------
// Strategies

fn vec3(r: f64) -> impl Strategy<Value = DVec3> {
    (-r..r, -r..r, -r..r).prop_map(|(x, y, z)| DVec3::new(x, y, z))
}

fn free_side() -> impl Strategy<Value = FreeSide> {
    prop_oneof![Just(FreeSide::Inside), Just(FreeSide::Outside)]
}

/// Star-shaped (hence simple), generally concave polygons, either orientation.
fn star_polygon() -> impl Strategy<Value = Vec<[f64; 2]>> {
    (3usize..10, any::<bool>()).prop_flat_map(|(n, rev)| {
        (
            proptest::collection::vec(0.0..1.0f64, n),
            proptest::collection::vec(0.25..1.0f64, n),
        )
            .prop_map(move |(jit, rad)| {
                let mut v: Vec<[f64; 2]> = (0..n)
                    .map(|i| {
                        let th = (i as f64 + 0.8 * jit[i]) / n as f64 * std::f64::consts::TAU;
                        [rad[i] * th.cos(), rad[i] * th.sin()]
                    })
                    .collect();
                if rev {
                    v.reverse();
                }
                v
            })
    })
}

fn shape() -> impl Strategy<Value = Shape> {
    prop_oneof![
        (vec3(0.5), vec3(1.0)).prop_filter_map("zero normal", |(p, n)| {
            (n.length() > 1e-3).then_some(Shape::Plane {
                point: p,
                normal: n,
            })
        }),
        (
            vec3(0.5),
            (0.1..1.0f64, 0.1..1.0f64, 0.1..1.0f64),
            free_side()
        )
            .prop_map(|(min, (a, b, c), free)| {
                Shape::Box {
                    min,
                    max: min + DVec3::new(a, b, c),
                    free,
                }
            }),
        (vec3(0.5), vec3(1.0), 0.05..0.6f64, free_side()).prop_filter_map(
            "short axis",
            |(s, d, r, free)| {
                (d.length() > 0.1).then_some(Shape::Cylinder {
                    start: s,
                    end: s + d,
                    radius: r,
                    free,
                })
            }
        ),
        (star_polygon(), -0.6..0.0f64, 0.1..0.8f64, free_side()).prop_map(|(v, z0, h, free)| {
            Shape::ExtrudedPolygon {
                vertices: v,
                z_min: z0,
                z_max: z0 + h,
                free,
            }
        }),
    ]
}

fn reference_sd(s: &Shape, q: DVec3) -> f64 {
    match s {
        Shape::Plane { point, normal } => (q - *point).dot(normal.normalize()),
        Shape::Box { min, max, free } => box_ref(*min, *max, *free, q),
        Shape::Cylinder {
            start,
            end,
            radius,
            free,
        } => cyl_ref(*start, *end, *radius, *free, q),
        Shape::ExtrudedPolygon {
            vertices,
            z_min,
            z_max,
            free,
        } => prism_ref(vertices, *z_min, *z_max, *free, q),
    }
}

fn contacts(s: &Shape, q: DVec3, r: f64) -> Vec<SurfaceContact> {
    let mut out = Vec::new();
    s.sphere_contacts(q, r, &mut out);
    out
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(2000))]

    /// signed_distance equals the brute-force distance to every face patch, with the sign from
    /// an independent inside test.
    #[test]
    fn signed_distance_is_exact(s in shape(), q in vec3(1.5)) {
        prop_assert!(s.validate("w").is_ok(), "generated shape invalid: {:?}", s);
        let d = s.signed_distance(q);
        let r = reference_sd(&s, q);
        prop_assert!((d - r).abs() <= 1e-12 * (1.0 + r.abs()),
            "shape {:?} at {:?}: reference {}, measured {}, tolerance 1e-12", s, q, r, d);
    }

    /// signed_distance is 1-Lipschitz (a distance function).
    #[test]
    fn signed_distance_is_lipschitz(s in shape(), q in vec3(1.5), dq in vec3(0.05)) {
        let a = s.signed_distance(q);
        let b = s.signed_distance(q + dq);
        prop_assert!((a - b).abs() <= dq.length() * (1.0 + 1e-9) + 1e-14,
            "|Δsd| = {} > |Δq| = {}", (a - b).abs(), dq.length());
    }

    /// Every reported contact is a consistent surface point; the nearest surface point is always
    /// reported; feature ids are unique; a centre in the solid gives exactly one contact.
    #[test]
    fn sphere_contacts_invariants(s in shape(), q in vec3(1.5), r in 0.01..0.5f64) {
        let cs = contacts(&s, q, r);
        let sd = s.signed_distance(q);
        for c in &cs {
            prop_assert!((c.normal.length() - 1.0).abs() < 1e-12, "normal not unit: {:?}", c);
            prop_assert!(c.distance < r, "contact beyond radius: {:?} (r = {})", c, r);
            prop_assert!((c.point + c.normal * c.distance - q).length() < 1e-12,
                "centre != point + distance·normal: {:?}, q = {:?}", c, q);
            prop_assert!(s.signed_distance(c.point).abs() < 1e-12,
                "contact point not on the surface: sd = {}", s.signed_distance(c.point));
            prop_assert!(c.distance >= sd - 1e-12,
                "contact closer ({}) than the signed distance ({})", c.distance, sd);
        }
        let mut ids: Vec<u32> = cs.iter().map(|c| c.feature).collect();
        ids.sort_unstable();
        ids.dedup();
        prop_assert_eq!(ids.len(), cs.len(), "duplicate feature ids: {:?}", cs);
        if sd < r {
            let dmin = cs.iter().map(|c| c.distance).fold(f64::INFINITY, f64::min);
            prop_assert!((dmin - sd).abs() < 1e-12,
                "nearest contact distance {} != signed distance {} ({:?})", dmin, sd, cs);
        } else {
            prop_assert!(cs.is_empty(), "contacts although sd = {} >= r = {}: {:?}", sd, r, cs);
        }
        if sd < 0.0 {
            prop_assert_eq!(cs.len(), 1, "centre in solid must give one contact: {:?}", cs);
        }
    }

    /// Each contact's free-space normal: stepping from the contact point along the normal by a
    /// small h stays at distance ≈ h from the surface when the contact is the nearest one.
    #[test]
    fn nearest_contact_normal_is_gradient(s in shape(), q in vec3(1.5)) {
        let sd = s.signed_distance(q);
        if sd <= 1e-3 {
            return Ok(());
        }
        let cs = contacts(&s, q, sd + 1e-9);
        prop_assert!(!cs.is_empty());
        if cs.len() > 1 {
            // On the medial axis (equidistant from two features) the gradient is undefined.
            return Ok(());
        }
        let c = cs[0];
        let h = 1e-6;
        let g = DVec3::new(
            s.signed_distance(q + DVec3::X * h) - s.signed_distance(q - DVec3::X * h),
            s.signed_distance(q + DVec3::Y * h) - s.signed_distance(q - DVec3::Y * h),
            s.signed_distance(q + DVec3::Z * h) - s.signed_distance(q - DVec3::Z * h),
        ) / (2.0 * h);
        prop_assert!((g - c.normal).length() < 1e-5, "gradient {:?} vs normal {:?}", g, c.normal);
    }
}

// ------------------------------------------------------------------------------------------
// Targeted unit tests

#[test]
fn box_container_corner_gives_three_faces() {
    let s = Shape::Box {
        min: DVec3::ZERO,
        max: DVec3::ONE,
        free: FreeSide::Inside,
    };
    let cs = contacts(&s, DVec3::new(0.03, 0.04, 0.02), 0.05);
    let mut ids: Vec<u32> = cs.iter().map(|c| c.feature).collect();
    ids.sort_unstable();
    assert_eq!(ids, vec![0, 2, 4], "contacts: {cs:?}");
    let floor = cs.iter().find(|c| c.feature == 4).unwrap();
    assert_eq!(floor.normal, DVec3::Z);
    assert!((floor.distance - 0.02).abs() < 1e-15);
    // Far corner: faces 1, 3, 5.
    let cs = contacts(&s, DVec3::splat(0.97), 0.05);
    let mut ids: Vec<u32> = cs.iter().map(|c| c.feature).collect();
    ids.sort_unstable();
    assert_eq!(ids, vec![1, 3, 5]);
}

#[test]
fn solid_box_face_edge_vertex_ids() {
    let s = Shape::Box {
        min: DVec3::ZERO,
        max: DVec3::ONE,
        free: FreeSide::Outside,
    };
    // Face +z.
    let c = contacts(&s, DVec3::new(0.5, 0.5, 1.05), 0.1);
    assert_eq!(c.len(), 1);
    assert_eq!(c[0].feature, 5);
    // Edge parallel to x at y = max (s_b = 1), z = max (s_c = 1): 6 + 0 + 2 + 1 = 9.
    let c = contacts(&s, DVec3::new(0.5, 1.03, 1.04), 0.1);
    assert_eq!(c.len(), 1);
    assert_eq!(c[0].feature, 9);
    assert!((c[0].distance - 0.05).abs() < 1e-12);
    // Vertex (1, 0, 1): 18 + 1 + 0 + 4 = 23.
    let c = contacts(&s, DVec3::new(1.02, -0.02, 1.01), 0.1);
    assert_eq!(c.len(), 1);
    assert_eq!(c[0].feature, 23);
    assert!((c[0].distance - 0.03).abs() < 1e-12);
}

#[test]
fn cylinder_post_side_cap_rim() {
    let s = Shape::Cylinder {
        start: DVec3::ZERO,
        end: DVec3::new(0.0, 0.0, 1.0),
        radius: 0.2,
        free: FreeSide::Outside,
    };
    let c = contacts(&s, DVec3::new(0.25, 0.0, 0.5), 0.1);
    assert_eq!((c.len(), c[0].feature), (1, 0));
    assert!((c[0].distance - 0.05).abs() < 1e-12);
    assert!((c[0].normal - DVec3::X).length() < 1e-15);
    let c = contacts(&s, DVec3::new(0.1, 0.0, 1.04), 0.1);
    assert_eq!((c.len(), c[0].feature), (1, 2));
    assert!((c[0].distance - 0.04).abs() < 1e-12);
    let c = contacts(&s, DVec3::new(0.0, 0.23, -0.04), 0.1);
    assert_eq!((c.len(), c[0].feature), (1, 3));
    assert!((c[0].distance - 0.05).abs() < 1e-12);
    // Pipe: side + cap near the end.
    let pipe = Shape::Cylinder {
        start: DVec3::ZERO,
        end: DVec3::new(0.0, 0.0, 1.0),
        radius: 0.2,
        free: FreeSide::Inside,
    };
    let c = contacts(&pipe, DVec3::new(0.17, 0.0, 0.96), 0.05);
    let mut ids: Vec<u32> = c.iter().map(|c| c.feature).collect();
    ids.sort_unstable();
    assert_eq!(ids, vec![0, 2]);
    let side = c.iter().find(|c| c.feature == 0).unwrap();
    assert!((side.normal + DVec3::X).length() < 1e-15);
}

/// L-shaped solid (concave): a sphere in the inner corner touches both faces of the notch,
/// a sphere off the outer convex corner touches only the vertical edge.
#[test]
fn concave_prism_notch_and_vertex() {
    let l_shape = vec![
        [0.0, 0.0],
        [2.0, 0.0],
        [2.0, 1.0],
        [1.0, 1.0],
        [1.0, 2.0],
        [0.0, 2.0],
    ];
    for v in [l_shape.clone(), l_shape.iter().rev().copied().collect()] {
        let s = Shape::ExtrudedPolygon {
            vertices: v.clone(),
            z_min: 0.0,
            z_max: 1.0,
            free: FreeSide::Outside,
        };
        s.validate("L").unwrap();
        let c = contacts(&s, DVec3::new(1.08, 1.06, 0.5), 0.1);
        assert_eq!(c.len(), 2, "notch contacts: {c:?}");
        let mut d: Vec<f64> = c.iter().map(|c| c.distance).collect();
        d.sort_by(f64::total_cmp);
        assert!(
            (d[0] - 0.06).abs() < 1e-12 && (d[1] - 0.08).abs() < 1e-12,
            "{d:?}"
        );
        // Outer convex corner (2, 0): one vertical-edge contact, id n + index.
        let c = contacts(&s, DVec3::new(2.03, -0.04, 0.5), 0.1);
        assert_eq!(c.len(), 1, "{c:?}");
        let idx = v.iter().position(|p| *p == [2.0, 0.0]).unwrap() as u32;
        assert_eq!(c[0].feature, 6 + idx);
        assert!((c[0].distance - 0.05).abs() < 1e-12);
        // Top corner above (2, 0): id 5n + 2 + idx.
        let c = contacts(&s, DVec3::new(2.03, -0.04, 1.01), 0.1);
        assert_eq!(c.len(), 1, "{c:?}");
        assert_eq!(c[0].feature, 5 * 6 + 2 + idx);
        // Above the notch: two top rims.
        let c = contacts(&s, DVec3::new(1.05, 1.05, 1.05), 0.1);
        assert_eq!(c.len(), 2, "{c:?}");
        assert!(
            c.iter()
                .all(|c| c.feature >= 3 * 6 + 2 && c.feature < 4 * 6 + 2)
        );
        // The reflex vertex (1, 1) is never reported as an edge contact.
        let reflex = 6 + v.iter().position(|p| *p == [1.0, 1.0]).unwrap() as u32;
        for x in [1.01, 1.03, 1.05] {
            let c = contacts(&s, DVec3::new(x, x, 0.5), 0.2);
            assert!(c.iter().all(|c| c.feature != reflex));
        }
    }
}

/// Channel outline (free inside): the throat corners are solid-convex vertices.
#[test]
fn channel_outline_throat_corner_and_floor() {
    // A channel 0..4 in x, |y| < 1, with a rectangular throat |y| < 0.5 for 1.5 < x < 2.5.
    let v = vec![
        [0.0, -1.0],
        [1.5, -1.0],
        [1.5, -0.5],
        [2.5, -0.5],
        [2.5, -1.0],
        [4.0, -1.0],
        [4.0, 1.0],
        [2.5, 1.0],
        [2.5, 0.5],
        [1.5, 0.5],
        [1.5, 1.0],
        [0.0, 1.0],
    ];
    let s = Shape::ExtrudedPolygon {
        vertices: v,
        z_min: 0.0,
        z_max: 0.2,
        free: FreeSide::Inside,
    };
    s.validate("channel").unwrap();
    // Sphere just upstream of the throat corner (1.5, -0.5), resting on the floor.
    let c = contacts(&s, DVec3::new(1.47, -0.47, 0.04), 0.05);
    let mut ids: Vec<u32> = c.iter().map(|c| c.feature).collect();
    ids.sort_unstable();
    // vertex 2 → id 12 + 2 = 14; floor = 24.
    assert_eq!(ids, vec![14, 24], "{c:?}");
    let corner = c.iter().find(|c| c.feature == 14).unwrap();
    assert!((corner.distance - 0.03f64.hypot(0.03)).abs() < 1e-12);
    // In the throat next to the wall: face 2 (y = -0.5), ceiling.
    let c = contacts(&s, DVec3::new(2.0, -0.47, 0.17), 0.05);
    let mut ids: Vec<u32> = c.iter().map(|c| c.feature).collect();
    ids.sort_unstable();
    assert_eq!(ids, vec![2, 25], "{c:?}");
}

/// A face hidden behind solid material is not reported.
#[test]
fn hidden_face_not_reported() {
    // Unit square with a slot cut in from the top; the slot wall x = 0.6 faces -x, towards a
    // sphere left of the square, but the solid between x = 0 and x = 0.4 hides it.
    let v = vec![
        [0.0, 0.0],
        [1.0, 0.0],
        [1.0, 1.0],
        [0.6, 1.0],
        [0.6, 0.03],
        [0.4, 0.03],
        [0.4, 1.0],
        [0.0, 1.0],
    ];
    let s = Shape::ExtrudedPolygon {
        vertices: v,
        z_min: 0.0,
        z_max: 1.0,
        free: FreeSide::Outside,
    };
    s.validate("slot").unwrap();
    let c = contacts(&s, DVec3::new(-0.01, 0.5, 0.5), 0.7);
    assert_eq!(c.len(), 1, "{c:?}");
    assert_eq!(c[0].feature, 7);
    assert!((c[0].distance - 0.01).abs() < 1e-12);
}

#[test]
fn vertex_shared_by_two_edges_reported_once() {
    let sq = vec![[0.0, 0.0], [1.0, 0.0], [1.0, 1.0], [0.0, 1.0]];
    let s = Shape::ExtrudedPolygon {
        vertices: sq,
        z_min: 0.0,
        z_max: 1.0,
        free: FreeSide::Outside,
    };
    // Exactly diagonal from the vertex (1, 1).
    let c = contacts(&s, DVec3::new(1.02, 1.02, 0.5), 0.1);
    assert_eq!(c.len(), 1, "{c:?}");
    assert_eq!(c[0].feature, 4 + 2);
    // Exactly at the face/vertex boundary (projects onto s = 1 of edge 1): still once.
    let c = contacts(&s, DVec3::new(1.05, 1.0, 0.5), 0.1);
    assert_eq!(c.len(), 1, "{c:?}");
}

#[test]
fn validate_names_field_and_value() {
    let bad = [
        (
            Shape::Plane {
                point: DVec3::ZERO,
                normal: DVec3::ZERO,
            },
            "normal",
        ),
        (
            Shape::Box {
                min: DVec3::ONE,
                max: DVec3::new(2.0, 0.5, 2.0),
                free: FreeSide::Inside,
            },
            "max",
        ),
        (
            Shape::Cylinder {
                start: DVec3::ZERO,
                end: DVec3::Z,
                radius: -1.0,
                free: FreeSide::Outside,
            },
            "radius",
        ),
        (
            Shape::Cylinder {
                start: DVec3::ONE,
                end: DVec3::ONE,
                radius: 1.0,
                free: FreeSide::Outside,
            },
            "end",
        ),
        (
            Shape::ExtrudedPolygon {
                vertices: vec![[0.0, 0.0], [1.0, 0.0]],
                z_min: 0.0,
                z_max: 1.0,
                free: FreeSide::Outside,
            },
            "vertices",
        ),
        (
            Shape::ExtrudedPolygon {
                vertices: vec![[0.0, 0.0], [1.0, 1.0], [1.0, 0.0], [0.0, 1.0]],
                z_min: 0.0,
                z_max: 1.0,
                free: FreeSide::Outside,
            },
            "vertices",
        ),
        (
            Shape::ExtrudedPolygon {
                vertices: vec![[0.0, 0.0], [1.0, 0.0], [0.0, 1.0]],
                z_min: 1.0,
                z_max: 1.0,
                free: FreeSide::Outside,
            },
            "z_max",
        ),
        (
            Shape::ExtrudedPolygon {
                vertices: vec![[0.0, 0.0], [f64::NAN, 0.0], [0.0, 1.0]],
                z_min: 0.0,
                z_max: 1.0,
                free: FreeSide::Outside,
            },
            "vertices",
        ),
    ];
    for (s, field) in bad {
        match s.validate("w7") {
            Err(GeometryError::InvalidField {
                wall,
                field: f,
                value,
                ..
            }) => {
                assert_eq!(wall, "w7");
                assert_eq!(f, field, "shape {s:?}");
                assert!(!value.is_empty());
            }
            Ok(()) => panic!("shape {s:?} should be rejected (field {field})"),
        }
    }
}

#[test]
fn bounds_of_shapes() {
    let p = Shape::Plane {
        point: DVec3::new(0.0, 0.0, 2.0),
        normal: DVec3::Z,
    };
    let (lo, hi) = p.bounds();
    assert_eq!(hi.z, 2.0);
    assert!(lo.z.is_infinite() && hi.x.is_infinite());
    let c = Shape::Cylinder {
        start: DVec3::ZERO,
        end: DVec3::new(0.0, 0.0, 3.0),
        radius: 0.5,
        free: FreeSide::Outside,
    };
    let (lo, hi) = c.bounds();
    assert!((lo - DVec3::new(-0.5, -0.5, 0.0)).length() < 1e-15);
    assert!((hi - DVec3::new(0.5, 0.5, 3.0)).length() < 1e-15);
    let b = Shape::Box {
        min: DVec3::ZERO,
        max: DVec3::ONE,
        free: FreeSide::Inside,
    };
    assert!(b.bounds().0.x.is_infinite());
    assert_eq!(b.surface_bounds(), (DVec3::ZERO, DVec3::ONE));
}

#[test]
fn constricted_channel_geometry() {
    let spec = ConstrictionSpec {
        length: 1e-3,
        width: 200e-6,
        height: 20e-6,
        throat_width: 40e-6,
        throat_length: 50e-6,
        taper_length: 60e-6,
        throat_x: 0.5e-3,
    };
    let g = Geometry::constricted_channel(&spec).unwrap();
    assert_eq!(g.walls.len(), 6);
    // Throat centre, mid-height: nearest wall is the floor/ceiling (10 µm) vs tooth (20 µm).
    let sd = g.signed_distance(DVec3::new(0.5e-3, 0.0, 10e-6));
    assert!((sd - 10e-6).abs() < 1e-15, "sd = {sd}");
    // Near the tooth tip at mid-height: 5 µm from the throat wall.
    let sd = g.signed_distance(DVec3::new(0.5e-3, -15e-6, 10e-6));
    assert!((sd - 5e-6).abs() < 1e-15, "sd = {sd}");
    // Inside a tooth.
    assert!(g.is_solid(DVec3::new(0.5e-3, -60e-6, 10e-6)));
    // Far upstream the channel is 200 µm wide.
    assert!(!g.is_solid(DVec3::new(0.05e-3, -95e-6, 10e-6)));
    // A sphere resting on the floor against the ramp touches floor and ramp only: no buried
    // tooth edge shows up.
    let mut cs = Vec::new();
    let ramp_mid = DVec3::new(0.5e-3 - 25e-6 - 30e-6, -(20e-6 + 100e-6) / 2.0, 4.9e-6);
    // Move 4.9 µm off the ramp along its normal.
    let n = DVec3::new(-(80e-6), 60e-6, 0.0).normalize();
    g.sphere_contacts(ramp_mid + n * 4.9e-6, 5e-6, &mut cs);
    let walls: Vec<u32> = cs.iter().map(|(w, _)| *w).collect();
    assert_eq!(walls, vec![0, 4], "{cs:?}");
    let bad = ConstrictionSpec {
        throat_width: 300e-6,
        ..spec
    };
    assert!(matches!(
        Geometry::constricted_channel(&bad),
        Err(GeometryError::InvalidField {
            field: "throat_width",
            ..
        })
    ));
}

#[test]
fn geometry_contacts_carry_wall_index() {
    let g = Geometry {
        walls: vec![
            Wall::new(
                "floor",
                Shape::Plane {
                    point: DVec3::ZERO,
                    normal: DVec3::Z,
                },
            ),
            Wall::new(
                "wall",
                Shape::Plane {
                    point: DVec3::ZERO,
                    normal: DVec3::X,
                },
            ),
        ],
    };
    let mut out = Vec::new();
    g.sphere_contacts(DVec3::new(0.5, 0.0, 0.01), 0.02, &mut out);
    assert_eq!(out.len(), 1);
    assert_eq!(out[0].0, 0);
    g.sphere_contacts(DVec3::new(0.01, 0.0, 0.01), 0.02, &mut out);
    assert_eq!(out.len(), 3);
}
