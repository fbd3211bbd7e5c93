//! The Foxglove scene entities: the static walls and domain outline, and one entity per rod and
//! frame (spheres and bond lines). Everything here is for display, in display units
//! (metres × `length_scale`); the exact data lives in the other channels.

use std::collections::HashMap;

use foxglove::messages::{
    Color, CubePrimitive, CylinderPrimitive, Duration, LinePrimitive, Point3, Pose, Quaternion,
    SceneEntity, SpherePrimitive, Timestamp, TriangleListPrimitive, Vector3, line_primitive,
};
use geometry::{FreeSide, Shape};
use glam::{DMat3, DQuat, DVec3};

use crate::format::FRAME_ID;
use crate::model::{SphereFrame, StaticScene};

/// Rod colours, cycled by rod index (Tableau 10).
const PALETTE: [[f64; 3]; 10] = [
    [0.122, 0.467, 0.706],
    [1.000, 0.498, 0.055],
    [0.173, 0.627, 0.173],
    [0.839, 0.153, 0.157],
    [0.580, 0.404, 0.741],
    [0.549, 0.337, 0.294],
    [0.890, 0.467, 0.761],
    [0.498, 0.498, 0.498],
    [0.737, 0.741, 0.133],
    [0.090, 0.745, 0.812],
];

/// The colour of rod `rod`.
pub fn rod_color(rod: u32) -> Color {
    let [r, g, b] = PALETTE[rod as usize % PALETTE.len()];
    Color { r, g, b, a: 1.0 }
}

/// Solid (outside-free) walls: grey, half transparent.
const SOLID: Color = Color {
    r: 0.6,
    g: 0.6,
    b: 0.62,
    a: 0.5,
};
/// Container walls (free space inside): light grey, mostly transparent.
const CONTAINER: Color = Color {
    r: 0.7,
    g: 0.7,
    b: 0.72,
    a: 0.18,
};
/// The domain box outline.
const OUTLINE: Color = Color {
    r: 0.3,
    g: 0.3,
    b: 0.3,
    a: 1.0,
};

fn point(p: DVec3, s: f64) -> Point3 {
    Point3 {
        x: p.x * s,
        y: p.y * s,
        z: p.z * s,
    }
}

fn vector(v: DVec3) -> Vector3 {
    Vector3 {
        x: v.x,
        y: v.y,
        z: v.z,
    }
}

fn pose(position: DVec3, orientation: DQuat) -> Pose {
    Pose {
        position: Some(vector(position)),
        orientation: Some(Quaternion {
            x: orientation.x,
            y: orientation.y,
            z: orientation.z,
            w: orientation.w,
        }),
    }
}

fn identity_pose() -> Pose {
    pose(DVec3::ZERO, DQuat::IDENTITY)
}

/// The Foxglove timestamp of a display log time (ns).
pub fn timestamp(log_time: u64) -> Timestamp {
    Timestamp::new(
        (log_time / 1_000_000_000).min(u64::from(u32::MAX)) as u32,
        (log_time % 1_000_000_000) as u32,
    )
}

/// A line list (pairs of points) with one colour.
fn line_list(
    points: Vec<Point3>,
    indices: Vec<u32>,
    color: Color,
    thickness: f64,
) -> LinePrimitive {
    LinePrimitive {
        r#type: line_primitive::Type::LineList as i32,
        pose: Some(identity_pose()),
        thickness,
        scale_invariant: true,
        points,
        color: Some(color),
        colors: Vec::new(),
        indices,
    }
}

/// The 12 edges of the box `[lo, hi]` as a line list.
fn box_outline(lo: DVec3, hi: DVec3, s: f64, color: Color) -> LinePrimitive {
    let corner = |i: u32| {
        DVec3::new(
            if i & 1 == 0 { lo.x } else { hi.x },
            if i & 2 == 0 { lo.y } else { hi.y },
            if i & 4 == 0 { lo.z } else { hi.z },
        )
    };
    let points = (0..8).map(|i| point(corner(i), s)).collect();
    let mut indices = Vec::with_capacity(24);
    for i in 0..8u32 {
        for bit in [1u32, 2, 4] {
            if i & bit == 0 {
                indices.extend([i, i | bit]);
            }
        }
    }
    line_list(points, indices, color, 1.5)
}

/// The polygon where the plane through `p` with normal `n` cuts the box `[lo, hi]`, in order
/// around its centroid; fewer than 3 points if the plane misses the box.
fn clip_plane_to_box(p: DVec3, n: DVec3, lo: DVec3, hi: DVec3) -> Vec<DVec3> {
    let corner = |i: u32| {
        DVec3::new(
            if i & 1 == 0 { lo.x } else { hi.x },
            if i & 2 == 0 { lo.y } else { hi.y },
            if i & 4 == 0 { lo.z } else { hi.z },
        )
    };
    let mut pts: Vec<DVec3> = Vec::new();
    for i in 0..8u32 {
        for bit in [1u32, 2, 4] {
            if i & bit != 0 {
                continue;
            }
            let (a, b) = (corner(i), corner(i | bit));
            let (da, db) = ((a - p).dot(n), (b - p).dot(n));
            if da == 0.0 {
                pts.push(a);
            }
            if db == 0.0 {
                pts.push(b);
            }
            if (da < 0.0 && db > 0.0) || (da > 0.0 && db < 0.0) {
                pts.push(a + (b - a) * (da / (da - db)));
            }
        }
    }
    let tol = (hi - lo).length() * 1e-12;
    let mut unique: Vec<DVec3> = Vec::new();
    for q in pts {
        if unique.iter().all(|u| u.distance(q) > tol) {
            unique.push(q);
        }
    }
    if unique.len() < 3 {
        return unique;
    }
    let centre = unique.iter().copied().sum::<DVec3>() / unique.len() as f64;
    let e1 = n.any_orthonormal_vector();
    let e2 = n.cross(e1);
    unique.sort_by(|a, b| {
        let (ra, rb) = (*a - centre, *b - centre);
        let ta = ra.dot(e2).atan2(ra.dot(e1));
        let tb = rb.dot(e2).atan2(rb.dot(e1));
        ta.total_cmp(&tb)
    });
    unique
}

/// Twice the signed area of a polygon (> 0 counter-clockwise).
fn signed_area2(poly: &[[f64; 2]]) -> f64 {
    let n = poly.len();
    (0..n)
        .map(|i| {
            let (a, b) = (poly[i], poly[(i + 1) % n]);
            a[0] * b[1] - b[0] * a[1]
        })
        .sum()
}

/// Ear-clipping triangulation of a simple polygon (either winding): index triples.
fn triangulate(poly: &[[f64; 2]]) -> Vec<[usize; 3]> {
    let n = poly.len();
    if n < 3 {
        return Vec::new();
    }
    let sign = if signed_area2(poly) >= 0.0 { 1.0 } else { -1.0 };
    let cross = |a: [f64; 2], b: [f64; 2], c: [f64; 2]| {
        ((b[0] - a[0]) * (c[1] - a[1]) - (b[1] - a[1]) * (c[0] - a[0])) * sign
    };
    let mut idx: Vec<usize> = (0..n).collect();
    let mut tris = Vec::with_capacity(n - 2);
    let mut guard = 0;
    while idx.len() > 3 && guard < n * n {
        guard += 1;
        let m = idx.len();
        let mut clipped = false;
        for k in 0..m {
            let (ia, ib, ic) = (idx[(k + m - 1) % m], idx[k], idx[(k + 1) % m]);
            let (a, b, c) = (poly[ia], poly[ib], poly[ic]);
            if cross(a, b, c) <= 0.0 {
                continue; // reflex or degenerate: not an ear
            }
            let inside = idx.iter().any(|&j| {
                j != ia
                    && j != ib
                    && j != ic
                    && cross(a, b, poly[j]) >= 0.0
                    && cross(b, c, poly[j]) >= 0.0
                    && cross(c, a, poly[j]) >= 0.0
            });
            if !inside {
                tris.push([ia, ib, ic]);
                idx.remove(k);
                clipped = true;
                break;
            }
        }
        if !clipped {
            // Degenerate input (collinear runs): fall back to a fan of what is left.
            for k in 1..idx.len() - 1 {
                tris.push([idx[0], idx[k], idx[k + 1]]);
            }
            return tris;
        }
    }
    if idx.len() == 3 {
        tris.push([idx[0], idx[1], idx[2]]);
    }
    tris
}

fn free_color(free: FreeSide) -> Color {
    match free {
        FreeSide::Outside => SOLID,
        FreeSide::Inside => CONTAINER,
    }
}

/// The `walls` entity: every wall of the scene and the domain box outline, shown forever.
pub fn walls_entity(scene: &StaticScene, s: f64) -> SceneEntity {
    let mut e = SceneEntity {
        timestamp: Some(timestamp(0)),
        frame_id: FRAME_ID.to_string(),
        id: "walls".to_string(),
        lifetime: Some(Duration::new(0, 0)),
        ..Default::default()
    };
    let (lo, hi) = (scene.domain_min, scene.domain_max);
    e.lines.push(box_outline(lo, hi, s, OUTLINE));
    for wall in &scene.walls {
        match &wall.shape {
            Shape::Plane { point: p, normal } => {
                let n = normal.normalize_or_zero();
                if n == DVec3::ZERO {
                    continue;
                }
                let poly = clip_plane_to_box(*p, n, lo, hi);
                if poly.len() < 3 {
                    continue;
                }
                let mut points = Vec::with_capacity(3 * (poly.len() - 2));
                for k in 1..poly.len() - 1 {
                    points.extend([poly[0], poly[k], poly[k + 1]].map(|q| point(q, s)));
                }
                e.triangles.push(TriangleListPrimitive {
                    pose: Some(identity_pose()),
                    points,
                    color: Some(SOLID),
                    colors: Vec::new(),
                    indices: Vec::new(),
                });
            }
            Shape::Box { min, max, free } => match free {
                FreeSide::Outside => e.cubes.push(CubePrimitive {
                    pose: Some(pose((*min + *max) * 0.5 * s, DQuat::IDENTITY)),
                    size: Some(vector((*max - *min) * s)),
                    color: Some(SOLID),
                }),
                FreeSide::Inside => e.lines.push(box_outline(*min, *max, s, SOLID)),
            },
            Shape::Cylinder {
                start,
                end,
                radius,
                free,
            } => {
                let axis = *end - *start;
                let length = axis.length();
                let rotation = if length > 0.0 {
                    DQuat::from_rotation_arc(DVec3::Z, axis / length)
                } else {
                    DQuat::IDENTITY
                };
                e.cylinders.push(CylinderPrimitive {
                    pose: Some(pose((*start + *end) * 0.5 * s, rotation)),
                    size: Some(vector(DVec3::new(2.0 * radius, 2.0 * radius, length) * s)),
                    bottom_scale: 1.0,
                    top_scale: 1.0,
                    color: Some(free_color(*free)),
                });
            }
            Shape::ExtrudedPolygon {
                vertices,
                z_min,
                z_max,
                free,
            } => {
                let n = vertices.len();
                if n < 3 {
                    continue;
                }
                // Counter-clockwise, so every face's winding points out of the prism.
                let mut vertices = vertices.clone();
                if signed_area2(&vertices) < 0.0 {
                    vertices.reverse();
                }
                let at = |i: usize, z: f64| DVec3::new(vertices[i][0], vertices[i][1], z);
                let mut points = Vec::with_capacity(6 * n + 6 * (n - 2));
                for i in 0..n {
                    let j = (i + 1) % n;
                    let (a0, b0, a1, b1) =
                        (at(i, *z_min), at(j, *z_min), at(i, *z_max), at(j, *z_max));
                    points.extend([a0, b0, b1, a0, b1, a1].map(|q| point(q, s)));
                }
                for [a, b, c] in triangulate(&vertices) {
                    points
                        .extend([at(a, *z_min), at(c, *z_min), at(b, *z_min)].map(|q| point(q, s)));
                    points
                        .extend([at(a, *z_max), at(b, *z_max), at(c, *z_max)].map(|q| point(q, s)));
                }
                e.triangles.push(TriangleListPrimitive {
                    pose: Some(identity_pose()),
                    points,
                    color: Some(free_color(*free)),
                    colors: Vec::new(),
                    indices: Vec::new(),
                });
            }
        }
    }
    e
}

/// One entity `rod/<k>` per rod of the frame: a sphere primitive per sphere (size = diameter,
/// the rod's colour) and a line list of the bonds whose first sphere is on the rod.
pub fn rod_entities(f: &SphereFrame, s: f64, log_time: u64) -> Vec<SceneEntity> {
    let mut by_rod: Vec<(u32, SceneEntity, HashMap<u32, u32>, LinePrimitive)> = Vec::new();
    let mut slot: HashMap<u32, usize> = HashMap::new();
    let mut entity_of = |rod: u32, by_rod: &mut Vec<_>| -> usize {
        *slot.entry(rod).or_insert_with(|| {
            by_rod.push((
                rod,
                SceneEntity {
                    timestamp: Some(timestamp(log_time)),
                    frame_id: FRAME_ID.to_string(),
                    id: format!("rod/{rod}"),
                    lifetime: Some(Duration::new(0, 0)),
                    ..Default::default()
                },
                HashMap::new(),
                line_list(Vec::new(), Vec::new(), rod_color(rod), 2.0),
            ));
            by_rod.len() - 1
        })
    };
    for i in 0..f.len() {
        let rod = f.rod[i];
        let k = entity_of(rod, &mut by_rod);
        let d = 2.0 * f.radius[i] * s;
        by_rod[k].1.spheres.push(SpherePrimitive {
            pose: Some(pose(f.position[i] * s, DQuat::IDENTITY)),
            size: Some(vector(DVec3::splat(d))),
            color: Some(rod_color(rod)),
        });
    }
    for &[a, b] in &f.bonds {
        let k = entity_of(f.rod[a as usize], &mut by_rod);
        let (_, _, local, line) = &mut by_rod[k];
        for g in [a, b] {
            let li = *local.entry(g).or_insert_with(|| {
                line.points.push(point(f.position[g as usize], s));
                (line.points.len() - 1) as u32
            });
            line.indices.push(li);
        }
    }
    by_rod.sort_by_key(|(rod, ..)| *rod);
    by_rod
        .into_iter()
        .map(|(_, mut e, _, line)| {
            if !line.indices.is_empty() {
                e.lines.push(line);
            }
            e
        })
        .collect()
}

/// The orientation of a fluid slice's grid plane: grid x along the first in-plane axis, grid y
/// along the second (in increasing axis order), grid normal = their cross product.
pub fn slice_rotation(normal_axis: usize) -> DQuat {
    let (a, b) = match normal_axis {
        0 => (DVec3::Y, DVec3::Z),
        1 => (DVec3::X, DVec3::Z),
        _ => (DVec3::X, DVec3::Y),
    };
    DQuat::from_mat3(&DMat3::from_cols(a, b, a.cross(b)))
}

/// The display pose of a fluid slice's grid: its corner (cell (0, 0) centre minus half a cell
/// along both in-plane axes) and [`slice_rotation`].
pub fn slice_pose(normal_axis: usize, origin: DVec3, cell_size: [f64; 2], s: f64) -> Pose {
    let q = slice_rotation(normal_axis);
    let corner = origin - q * DVec3::new(0.5 * cell_size[0], 0.5 * cell_size[1], 0.0);
    pose(corner * s, q)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn triangulates_non_convex_polygon() {
        // An L shape, area 3.
        let poly = [
            [0.0, 0.0],
            [2.0, 0.0],
            [2.0, 1.0],
            [1.0, 1.0],
            [1.0, 2.0],
            [0.0, 2.0],
        ];
        let tris = triangulate(&poly);
        let area: f64 = tris
            .iter()
            .map(|&[a, b, c]| {
                let (a, b, c) = (poly[a], poly[b], poly[c]);
                0.5 * ((b[0] - a[0]) * (c[1] - a[1]) - (b[1] - a[1]) * (c[0] - a[0]))
            })
            .sum();
        println!(
            "L-shape: reference area 3, measured {area}, tolerance 1e-12; {} triangles",
            tris.len()
        );
        assert_eq!(tris.len(), 4);
        assert!((area - 3.0).abs() < 1e-12);
    }

    #[test]
    fn prism_faces_point_outward_for_either_winding() {
        use geometry::Wall;
        for vertices in [
            vec![[0.0, 0.0], [2.0, 0.0], [2.0, 1.0], [0.0, 1.0]],
            vec![[0.0, 0.0], [0.0, 1.0], [2.0, 1.0], [2.0, 0.0]],
        ] {
            let scene = StaticScene {
                domain_min: DVec3::splat(-1.0),
                domain_max: DVec3::splat(3.0),
                walls: vec![Wall::new(
                    "prism",
                    Shape::ExtrudedPolygon {
                        vertices,
                        z_min: 0.0,
                        z_max: 1.0,
                        free: FreeSide::Outside,
                    },
                )],
            };
            let e = walls_entity(&scene, 1.0);
            let pts = &e.triangles[0].points;
            let centre = DVec3::new(1.0, 0.5, 0.5);
            let v = |p: &Point3| DVec3::new(p.x, p.y, p.z);
            let inward = pts
                .chunks(3)
                .filter(|t| {
                    let (a, b, c) = (v(&t[0]), v(&t[1]), v(&t[2]));
                    (b - a).cross(c - a).dot((a + b + c) / 3.0 - centre) <= 0.0
                })
                .count();
            println!(
                "prism: {} triangles, reference 0 facing inward, measured {inward}",
                pts.len() / 3
            );
            assert_eq!(pts.len() / 3, 12);
            assert_eq!(inward, 0);
        }
    }

    #[test]
    fn plane_clipped_to_unit_box_is_a_square() {
        let poly = clip_plane_to_box(DVec3::splat(0.5), DVec3::Z, DVec3::ZERO, DVec3::ONE);
        println!(
            "z = 0.5 cut of the unit box: reference 4 corners, measured {}",
            poly.len()
        );
        assert_eq!(poly.len(), 4);
    }

    #[test]
    fn slice_rotations_map_grid_axes() {
        for (axis, gx, gy) in [
            (0, DVec3::Y, DVec3::Z),
            (1, DVec3::X, DVec3::Z),
            (2, DVec3::X, DVec3::Y),
        ] {
            let q = slice_rotation(axis);
            let (mx, my) = (q * DVec3::X, q * DVec3::Y);
            println!("normal {axis}: reference {gx} {gy}, measured {mx} {my}, tolerance 1e-12");
            assert!(mx.distance(gx) < 1e-12 && my.distance(gy) < 1e-12);
        }
    }
}
