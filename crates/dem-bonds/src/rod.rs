//! Rod and free-sphere specifications, and the centreline sampling that turns a rod spec into
//! sphere centres (N spheres at arc-length spacing l_b = 2 r_p, seed §2).

use glam::DVec3;
use serde::{Deserialize, Serialize};

use crate::spheres::Fixity;

/// The centreline a rod's spheres are placed on.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub enum Centreline {
    /// `spheres` spheres from `start` along `direction` (normalised on use), spacing 2 r_p.
    Straight {
        /// First sphere centre (m).
        start: DVec3,
        /// Direction, non-zero.
        direction: DVec3,
        /// Number of spheres N ≥ 1.
        spheres: usize,
    },
    /// `spheres` spheres along the polyline from its first point, at arc-length spacing 2 r_p
    /// (the polyline must be at least (N − 1) 2 r_p long). Across a vertex the chord between
    /// neighbours is shorter than 2 r_p; each bond's rest length is the initial centre distance,
    /// so the printed (bent) shape is stress-free.
    Polyline {
        /// Vertices (m), at least two.
        points: Vec<DVec3>,
        /// Number of spheres N ≥ 1.
        spheres: usize,
    },
}

impl Centreline {
    /// Number of spheres N.
    pub fn spheres(&self) -> usize {
        match self {
            Centreline::Straight { spheres, .. } | Centreline::Polyline { spheres, .. } => *spheres,
        }
    }
}

/// A rod: a chain of bonded spheres of one radius and one material.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RodSpec {
    /// Index into the system's material table.
    pub material: usize,
    /// Sphere radius r_p (m), > 0; bond radius r_b = r_p, bond length l_b = 2 r_p.
    pub radius: f64,
    /// Centreline.
    pub centreline: Centreline,
    /// Initial translational velocity of the rod (m/s).
    #[serde(default)]
    pub velocity: DVec3,
    /// Initial angular velocity of the rod as a rigid body about its centre of mass (rad/s):
    /// every sphere gets `v + Ω × (x − x_com)` and ω = Ω.
    #[serde(default)]
    pub angular_velocity: DVec3,
    /// Spheres (indices along the rod) clamped: translation and rotation held.
    #[serde(default)]
    pub clamped: Vec<usize>,
}

/// A free (unbonded) sphere.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct FreeSphereSpec {
    /// Index into the system's material table (density and contact properties are used).
    pub material: usize,
    /// Radius (m), > 0.
    pub radius: f64,
    /// Centre (m).
    pub position: DVec3,
    /// Initial velocity (m/s).
    #[serde(default)]
    pub velocity: DVec3,
    /// Initial angular velocity (rad/s).
    #[serde(default)]
    pub omega: DVec3,
    /// Held degrees of freedom.
    #[serde(default)]
    pub fixity: Fixity,
}

/// A field error while sampling a centreline: (field, value, reason).
pub(crate) type FieldError = (String, String, String);

fn finite(v: DVec3) -> bool {
    v.is_finite()
}

/// Sphere centres of a centreline for radius `radius` (already validated > 0).
pub(crate) fn sample_centreline(c: &Centreline, radius: f64) -> Result<Vec<DVec3>, FieldError> {
    let spacing = 2.0 * radius;
    let n = c.spheres();
    if n < 1 {
        return Err((
            "centreline.spheres".into(),
            n.to_string(),
            "a rod needs at least one sphere".into(),
        ));
    }
    match c {
        Centreline::Straight {
            start, direction, ..
        } => {
            if !finite(*start) {
                return Err((
                    "centreline.start".into(),
                    crate::error::fmt_vec(*start),
                    "must be finite".into(),
                ));
            }
            let len = direction.length();
            if !(direction.is_finite() && len > 0.0) {
                return Err((
                    "centreline.direction".into(),
                    crate::error::fmt_vec(*direction),
                    "must be finite and non-zero".into(),
                ));
            }
            let e = *direction / len;
            Ok((0..n).map(|k| *start + e * (spacing * k as f64)).collect())
        }
        Centreline::Polyline { points, .. } => {
            if points.len() < 2 {
                return Err((
                    "centreline.points".into(),
                    format!("{} point(s)", points.len()),
                    "a polyline needs at least two points".into(),
                ));
            }
            if let Some((k, p)) = points.iter().enumerate().find(|(_, p)| !finite(**p)) {
                return Err((
                    format!("centreline.points[{k}]"),
                    crate::error::fmt_vec(*p),
                    "must be finite".into(),
                ));
            }
            // Cumulative arc length at each vertex.
            let mut s = Vec::with_capacity(points.len());
            s.push(0.0);
            for w in points.windows(2) {
                let last = *s.last().unwrap_or(&0.0);
                s.push(last + (w[1] - w[0]).length());
            }
            let total = *s.last().unwrap_or(&0.0);
            let needed = spacing * (n - 1) as f64;
            // Allow round-off in the polyline length (relative 1e-9).
            if total < needed * (1.0 - 1e-9) {
                return Err((
                    "centreline.points".into(),
                    format!("arc length {total:e} m"),
                    format!(
                        "too short for {n} spheres at spacing 2 r_p = {spacing:e} m (needs {needed:e} m)"
                    ),
                ));
            }
            let mut out = Vec::with_capacity(n);
            let mut seg = 0usize;
            for k in 0..n {
                let target = (spacing * k as f64).min(total);
                while seg + 2 < s.len() && s[seg + 1] < target {
                    seg += 1;
                }
                let (s0, s1) = (s[seg], s[seg + 1]);
                let t = if s1 > s0 {
                    ((target - s0) / (s1 - s0)).clamp(0.0, 1.0)
                } else {
                    0.0
                };
                out.push(points[seg].lerp(points[seg + 1], t));
            }
            Ok(out)
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn straight_spacing_is_two_radii() {
        let c = Centreline::Straight {
            start: DVec3::ZERO,
            direction: DVec3::new(0.0, 2.0, 0.0),
            spheres: 4,
        };
        let p = sample_centreline(&c, 0.5).unwrap();
        assert_eq!(p.len(), 4);
        for (k, x) in p.iter().enumerate() {
            assert!(
                (x.y - k as f64).abs() < 1e-15,
                "sphere {k} at {x}, expected y = {k}"
            );
        }
    }

    #[test]
    fn polyline_by_arc_length() {
        // An L: 1.5 along x then along y; spacing 1 (r = 0.5).
        let c = Centreline::Polyline {
            points: vec![
                DVec3::ZERO,
                DVec3::new(1.5, 0.0, 0.0),
                DVec3::new(1.5, 2.0, 0.0),
            ],
            spheres: 4,
        };
        let p = sample_centreline(&c, 0.5).unwrap();
        let expect = [
            DVec3::ZERO,
            DVec3::new(1.0, 0.0, 0.0),
            DVec3::new(1.5, 0.5, 0.0),
            DVec3::new(1.5, 1.5, 0.0),
        ];
        for (k, (a, b)) in p.iter().zip(expect).enumerate() {
            assert!(
                (*a - b).length() < 1e-14,
                "sphere {k}: measured {a}, expected {b}"
            );
        }
        let short = Centreline::Polyline {
            points: vec![DVec3::ZERO, DVec3::X],
            spheres: 3,
        };
        let e = sample_centreline(&short, 0.5).unwrap_err();
        assert_eq!(e.0, "centreline.points", "error {e:?}");
    }
}
