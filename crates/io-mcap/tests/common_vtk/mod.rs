//! Shared test helpers: the synthetic run (2 rods × 4 spheres, 3 frames, 2 slices with NaN
//! cells, one wall of every shape) and a small XML / base64 reader for the VTK files.

#![allow(dead_code, missing_docs)]

use std::collections::BTreeMap;

use geometry::{FreeSide, Shape, Wall};
use glam::{DQuat, DVec3};
use io_mcap::{FluidSlice, SphereFrame, StaticScene};

/// Length scale of the synthetic scene (m): the domain is 4L × 2L × 1L.
pub const L: f64 = 1e-4;

/// The concave "U" prism (clockwise vertices, in units of L), partly outside the box in x and z.
pub fn u_polygon() -> Vec<[f64; 2]> {
    let ccw = [
        [3.0, 0.5],
        [5.0, 0.5],
        [5.0, 0.8],
        [3.5, 0.8],
        [3.5, 1.2],
        [5.0, 1.2],
        [5.0, 1.5],
        [3.0, 1.5],
    ];
    ccw.iter().rev().map(|&[x, y]| [x * L, y * L]).collect()
}

/// A comb (concave, 4 teeth, counter-clockwise) fully inside the box, in units of L.
pub fn comb_polygon() -> Vec<[f64; 2]> {
    let mut v = vec![[0.2, 0.2], [1.8, 0.2]];
    // Teeth pointing up (+y) from the spine y ∈ [0.2, 0.4].
    for k in (0..4).rev() {
        let x0 = 0.2 + 0.4 * k as f64;
        v.push([x0 + 0.4, 0.4]);
        v.push([x0 + 0.3, 0.9]);
        v.push([x0 + 0.15, 0.9]);
        v.push([x0 + 0.1, 0.4]);
    }
    v.dedup();
    v.iter().map(|&[x, y]| [x * L, y * L]).collect()
}

/// Shoelace area of a polygon (absolute).
pub fn polygon_area(v: &[[f64; 2]]) -> f64 {
    let n = v.len();
    let s: f64 = (0..n)
        .map(|i| {
            let (a, b) = (v[i], v[(i + 1) % n]);
            a[0] * b[1] - b[0] * a[1]
        })
        .sum();
    0.5 * s.abs()
}

/// Perimeter of a polygon.
pub fn polygon_perimeter(v: &[[f64; 2]]) -> f64 {
    let n = v.len();
    (0..n)
        .map(|i| {
            let (a, b) = (v[i], v[(i + 1) % n]);
            ((b[0] - a[0]).powi(2) + (b[1] - a[1]).powi(2)).sqrt()
        })
        .sum()
}

/// One wall of each shape kind (two boxes, two cylinders, two prisms), domain [0,4L]×[0,2L]×[0,L].
pub fn synthetic_scene() -> StaticScene {
    let v = |x: f64, y: f64, z: f64| DVec3::new(x, y, z) * L;
    StaticScene {
        domain_min: DVec3::ZERO,
        domain_max: v(4.0, 2.0, 1.0),
        walls: vec![
            Wall::new(
                "tilted plane",
                Shape::Plane {
                    point: v(2.0, 1.0, 0.5),
                    normal: DVec3::new(1.0, 0.0, 1.0),
                },
            ),
            Wall::new(
                "floor",
                Shape::Plane {
                    point: DVec3::ZERO,
                    normal: DVec3::Z,
                },
            ),
            Wall::new(
                "block",
                Shape::Box {
                    min: v(1.0, 0.5, 0.2),
                    max: v(2.0, 1.5, 0.7),
                    free: FreeSide::Outside,
                },
            ),
            Wall::new(
                "container",
                Shape::Box {
                    min: v(-1.0, 0.0, 0.0),
                    max: v(3.0, 2.0, 1.0),
                    free: FreeSide::Inside,
                },
            ),
            Wall::new(
                "post",
                Shape::Cylinder {
                    start: v(3.0, 1.0, -1.0),
                    end: v(3.0, 1.0, 2.0),
                    radius: 0.5 * L,
                    free: FreeSide::Outside,
                },
            ),
            Wall::new(
                "can",
                Shape::Cylinder {
                    start: v(0.5, 1.0, 0.25),
                    end: v(0.5, 1.0, 0.75),
                    radius: 0.2 * L,
                    free: FreeSide::Inside,
                },
            ),
            Wall::new(
                "U tooth",
                Shape::ExtrudedPolygon {
                    vertices: u_polygon(),
                    z_min: -0.5 * L,
                    z_max: 0.6 * L,
                    free: FreeSide::Outside,
                },
            ),
            Wall::new(
                "comb",
                Shape::ExtrudedPolygon {
                    vertices: comb_polygon(),
                    z_min: 0.1 * L,
                    z_max: 0.2 * L,
                    free: FreeSide::Outside,
                },
            ),
        ],
    }
}

/// Analytic area (m²) of each synthetic wall's surface inside the domain box; for cylinders the
/// exact area of the tessellation with `segments` segments and, separately, the smooth area.
pub fn synthetic_wall_areas(segments: usize) -> Vec<(f64, f64)> {
    let l2 = L * L;
    let m = segments as f64;
    let pi = std::f64::consts::PI;
    let poly_side = |r: f64| m * 2.0 * r * (pi / m).sin();
    let poly_disc = |r: f64| 0.5 * m * r * r * (2.0 * pi / m).sin();
    let (post_r, can_r, can_h) = (0.5 * L, 0.2 * L, 0.5 * L);
    let comb = comb_polygon();
    let comb_area = 2.0 * polygon_area(&comb) + polygon_perimeter(&comb) * 0.1 * L;
    vec![
        // x + z = 2.5 L across y ∈ [0, 2L]: a 2L × √2 L rectangle.
        (2.0 * 2f64.sqrt() * l2, 2.0 * 2f64.sqrt() * l2),
        // z = 0 over the whole box bottom.
        (8.0 * l2, 8.0 * l2),
        // 1 × 1 × 0.5 block, all inside.
        (4.0 * l2, 4.0 * l2),
        // Container [-1,3]×[0,2]×[0,1]: x = 3 face 2, y faces 3 + 3, z faces 6 + 6.
        (20.0 * l2, 20.0 * l2),
        // Post through the box: side over z ∈ [0, L] only.
        (poly_side(post_r) * L, 2.0 * pi * post_r * L),
        // Can inside: side and both caps.
        (
            poly_side(can_r) * can_h + 2.0 * poly_disc(can_r),
            2.0 * pi * can_r * can_h + 2.0 * pi * can_r * can_r,
        ),
        // U clipped to x ≤ 4L, z ∈ [0, 0.6L]: top cap 0.8 L², sides 4.4 L × 0.6 L.
        (3.44 * l2, 3.44 * l2),
        (comb_area, comb_area),
    ]
}

/// Three frames of two straight rods of four spheres, bonded along each rod.
pub fn synthetic_frames() -> Vec<SphereFrame> {
    (0..3)
        .map(|f| {
            let t = f as f64 * 1.0e-4 + 1.0 / 3.0 * 1e-5;
            let mut fr = SphereFrame {
                time: t,
                step: 100 * f as u64,
                ..Default::default()
            };
            for rod in 0..2u32 {
                for k in 0..4 {
                    let i = fr.id.len();
                    fr.id.push(if i == 7 { 1 << 40 } else { 1000 + i as u64 });
                    fr.rod.push(rod);
                    fr.radius.push(0.1 * L * (1.0 + 0.01 * i as f64));
                    let x = 0.3 + 0.2 * k as f64 + 0.05 * f as f64;
                    let y = if rod == 0 { 0.3 } else { 1.7 };
                    fr.position.push(DVec3::new(x, y, 0.5 + 1.0 / 7.0) * L);
                    fr.velocity
                        .push(DVec3::new(1e-3 / 3.0, -2e-4 * i as f64, 7e-5));
                    fr.omega
                        .push(DVec3::new(0.1, std::f64::consts::PI, -(i as f64)));
                    fr.orientation
                        .push(DQuat::from_rotation_z(0.1 * i as f64 + 0.01 * f as f64));
                    if k > 0 {
                        fr.bonds.push([i as u32 - 1, i as u32]);
                    }
                }
            }
            fr
        })
        .collect()
}

/// Two slices: normal z (5 × 3 cells) and normal x (3 × 4 cells), each with NaN cells.
pub fn synthetic_slices() -> Vec<FluidSlice> {
    let mk = |normal_axis: usize, dims: [usize; 2], origin: DVec3, cell: [f64; 2], t: f64| {
        let n = dims[0] * dims[1];
        let mut s = FluidSlice {
            time: t,
            step: (t * 1e6) as u64,
            normal_axis,
            origin,
            cell_size: cell,
            dims,
            ..Default::default()
        };
        for c in 0..n {
            let solid = c % 4 == 1;
            let nan = f64::NAN;
            let u = DVec3::new(1e-3 + c as f64 / 3.0 * 1e-4, -1e-5 * c as f64, 2e-6);
            s.velocity.push(if solid { DVec3::splat(nan) } else { u });
            s.speed.push(if solid { nan } else { u.length() });
            s.pressure.push(if solid {
                nan
            } else {
                101325.0 + c as f64 / 7.0
            });
        }
        s
    };
    vec![
        mk(
            2,
            [5, 3],
            DVec3::new(0.4, 0.3333, 0.5) * L,
            [0.8 * L, 0.6 * L],
            1.0e-4 / 3.0,
        ),
        mk(
            0,
            [3, 4],
            DVec3::new(2.0, 0.25, 0.125) * L,
            [0.5 * L, 0.25 * L],
            2.0e-4 / 3.0,
        ),
    ]
}

// ---------------------------------------------------------------------------------------------
// A small XML reader: elements, attributes, text; comments and the declaration skipped.

#[derive(Debug, Clone, Default)]
pub struct Element {
    pub name: String,
    pub attrs: BTreeMap<String, String>,
    pub children: Vec<Element>,
    pub text: String,
}

impl Element {
    /// All descendants (depth first) named `name`.
    pub fn find_all<'a>(&'a self, name: &str, out: &mut Vec<&'a Element>) {
        for c in &self.children {
            if c.name == name {
                out.push(c);
            }
            c.find_all(name, out);
        }
    }

    pub fn all(&self, name: &str) -> Vec<&Element> {
        let mut v = Vec::new();
        self.find_all(name, &mut v);
        v
    }

    pub fn one(&self, name: &str) -> &Element {
        let v = self.all(name);
        assert_eq!(v.len(), 1, "expected one <{name}>, found {}", v.len());
        v[0]
    }

    pub fn child(&self, name: &str) -> Option<&Element> {
        self.children.iter().find(|c| c.name == name)
    }

    pub fn attr(&self, key: &str) -> &str {
        self.attrs
            .get(key)
            .unwrap_or_else(|| panic!("<{}> has no attribute {key}", self.name))
    }

    pub fn attr_usize(&self, key: &str) -> usize {
        self.attr(key).parse().unwrap()
    }

    /// The `DataArray` child named `name`.
    pub fn array(&self, name: &str) -> &Element {
        self.children
            .iter()
            .find(|c| {
                c.name == "DataArray" && c.attrs.get("Name").map(String::as_str) == Some(name)
            })
            .unwrap_or_else(|| panic!("<{}> has no DataArray {name}", self.name))
    }
}

fn unescape(s: &str) -> String {
    s.replace("&lt;", "<")
        .replace("&gt;", ">")
        .replace("&quot;", "\"")
        .replace("&amp;", "&")
}

/// Parses a whole XML document into its root element (panics on malformed input).
pub fn parse_xml(text: &str) -> Element {
    let mut stack: Vec<Element> = vec![Element::default()];
    let mut rest = text;
    while !rest.is_empty() {
        if let Some(r) = rest.strip_prefix("<?") {
            rest = &r[r.find("?>").expect("unterminated <?") + 2..];
        } else if let Some(r) = rest.strip_prefix("<!--") {
            rest = &r[r.find("-->").expect("unterminated comment") + 3..];
        } else if let Some(r) = rest.strip_prefix("</") {
            let end = r.find('>').expect("unterminated end tag");
            let name = r[..end].trim();
            let el = stack.pop().unwrap();
            assert_eq!(el.name, name, "mismatched end tag");
            stack.last_mut().unwrap().children.push(el);
            rest = &r[end + 1..];
        } else if let Some(r) = rest.strip_prefix('<') {
            let end = r.find('>').expect("unterminated tag");
            let mut body = &r[..end];
            let self_closing = body.ends_with('/');
            if self_closing {
                body = &body[..body.len() - 1];
            }
            let name_end = body.find(char::is_whitespace).unwrap_or(body.len());
            let mut el = Element {
                name: body[..name_end].to_string(),
                ..Default::default()
            };
            let mut a = body[name_end..].trim_start();
            while !a.is_empty() {
                let eq = a.find('=').expect("attribute without =");
                let key = a[..eq].trim().to_string();
                let v = a[eq + 1..].trim_start();
                assert!(v.starts_with('"'), "unquoted attribute {key}");
                let close = v[1..].find('"').expect("unterminated attribute") + 1;
                el.attrs.insert(key, unescape(&v[1..close]));
                a = v[close + 1..].trim_start();
            }
            if self_closing {
                stack.last_mut().unwrap().children.push(el);
            } else {
                stack.push(el);
            }
            rest = &r[end + 1..];
        } else {
            let end = rest.find('<').unwrap_or(rest.len());
            stack.last_mut().unwrap().text.push_str(&rest[..end]);
            rest = &rest[end..];
        }
    }
    assert_eq!(stack.len(), 1, "unclosed elements");
    let mut doc = stack.pop().unwrap();
    assert_eq!(doc.children.len(), 1, "one root element");
    doc.children.pop().unwrap()
}

/// Decodes RFC 4648 base64 (padding allowed, whitespace ignored).
pub fn base64_decode(text: &str) -> Vec<u8> {
    let val = |c: u8| -> u32 {
        match c {
            b'A'..=b'Z' => u32::from(c - b'A'),
            b'a'..=b'z' => u32::from(c - b'a') + 26,
            b'0'..=b'9' => u32::from(c - b'0') + 52,
            b'+' => 62,
            b'/' => 63,
            _ => panic!("bad base64 character {c:?}"),
        }
    };
    let chars: Vec<u8> = text.bytes().filter(|c| !c.is_ascii_whitespace()).collect();
    assert_eq!(chars.len() % 4, 0, "base64 length not a multiple of 4");
    let mut out = Vec::with_capacity(chars.len() / 4 * 3);
    for q in chars.chunks(4) {
        let pad = q.iter().filter(|&&c| c == b'=').count();
        let n = q
            .iter()
            .map(|&c| if c == b'=' { 0 } else { val(c) })
            .fold(0u32, |acc, v| (acc << 6) | v);
        let bytes = [(n >> 16) as u8, (n >> 8) as u8, n as u8];
        out.extend_from_slice(&bytes[..3 - pad]);
    }
    out
}

/// The payload bytes of a binary `DataArray` (after checking its UInt64 length header).
pub fn array_bytes(el: &Element) -> Vec<u8> {
    assert_eq!(el.attr("format"), "binary");
    let raw = base64_decode(&el.text);
    let len = u64::from_le_bytes(raw[..8].try_into().unwrap()) as usize;
    assert_eq!(len, raw.len() - 8, "header byte count vs payload");
    raw[8..].to_vec()
}

pub fn array_f64(el: &Element) -> Vec<f64> {
    assert_eq!(el.attr("type"), "Float64");
    array_bytes(el)
        .chunks(8)
        .map(|c| f64::from_le_bytes(c.try_into().unwrap()))
        .collect()
}

pub fn array_i64(el: &Element) -> Vec<i64> {
    assert_eq!(el.attr("type"), "Int64");
    array_bytes(el)
        .chunks(8)
        .map(|c| i64::from_le_bytes(c.try_into().unwrap()))
        .collect()
}

pub fn array_i32(el: &Element) -> Vec<i32> {
    assert_eq!(el.attr("type"), "Int32");
    array_bytes(el)
        .chunks(4)
        .map(|c| i32::from_le_bytes(c.try_into().unwrap()))
        .collect()
}

/// Bit-equal comparison of two f64 lists (NaN equals NaN), with a message naming the array.
pub fn assert_bits_eq(what: &str, reference: &[f64], measured: &[f64]) {
    assert_eq!(
        reference.len(),
        measured.len(),
        "{what}: length reference {} measured {}",
        reference.len(),
        measured.len()
    );
    for (k, (r, m)) in reference.iter().zip(measured).enumerate() {
        let same = r.to_bits() == m.to_bits() || (r.is_nan() && m.is_nan());
        assert!(
            same,
            "{what}[{k}]: reference {r:e} measured {m:e} tolerance 0 (bit-exact)"
        );
    }
}
