//! 2D polygon helpers for [`Shape::ExtrudedPolygon`](crate::Shape::ExtrudedPolygon): exact signed
//! distance, closest boundary point, orientation, simplicity check.

use glam::DVec2;

/// Vertex `i` of the polygon as a `DVec2`.
#[inline]
pub(crate) fn vtx(v: &[[f64; 2]], i: usize) -> DVec2 {
    let a = v[i];
    DVec2::new(a[0], a[1])
}

/// Twice the signed area (shoelace): > 0 for counter-clockwise vertex order.
pub(crate) fn signed_area2(v: &[[f64; 2]]) -> f64 {
    let n = v.len();
    let mut s = 0.0;
    for i in 0..n {
        let a = vtx(v, i);
        let b = vtx(v, (i + 1) % n);
        s += a.perp_dot(b);
    }
    s
}

/// Closest point of the polygon boundary to `q`.
#[derive(Debug, Clone, Copy)]
pub(crate) struct BoundaryPoint {
    /// Unsigned distance from `q` to the boundary.
    pub dist: f64,
    /// Edge index `i` (edge from vertex `i` to vertex `i + 1`).
    pub edge: usize,
    /// Parameter along the edge, clamped to [0, 1].
    pub s: f64,
    /// The closest point.
    pub point: DVec2,
    /// True when `q` is strictly inside the polygon (crossing-number test).
    pub inside: bool,
}

impl BoundaryPoint {
    /// Signed distance: negative inside the polygon.
    #[inline]
    pub fn signed(&self) -> f64 {
        if self.inside { -self.dist } else { self.dist }
    }
}

/// Exact closest boundary point and inside/outside classification in one pass over the edges.
pub(crate) fn closest_boundary(v: &[[f64; 2]], q: DVec2) -> BoundaryPoint {
    let n = v.len();
    let mut best_d2 = f64::INFINITY;
    let mut best_edge = 0;
    let mut best_s = 0.0;
    let mut best_p = DVec2::ZERO;
    let mut inside = false;
    for i in 0..n {
        let a = vtx(v, i);
        let b = vtx(v, (i + 1) % n);
        let e = b - a;
        let len2 = e.length_squared();
        let s = if len2 > 0.0 {
            ((q - a).dot(e) / len2).clamp(0.0, 1.0)
        } else {
            0.0
        };
        let p = a + e * s;
        let d2 = (q - p).length_squared();
        if d2 < best_d2 {
            best_d2 = d2;
            best_edge = i;
            best_s = s;
            best_p = p;
        }
        // Crossing number with the half-open rule (a.y <= q.y < b.y or b.y <= q.y < a.y).
        if (a.y <= q.y) != (b.y <= q.y) {
            let x_cross = a.x + (q.y - a.y) * (b.x - a.x) / (b.y - a.y);
            if q.x < x_cross {
                inside = !inside;
            }
        }
    }
    let dist = best_d2.sqrt();
    BoundaryPoint {
        dist,
        edge: best_edge,
        s: best_s,
        point: best_p,
        // A point on the boundary is not inside (distance 0 either way).
        inside: inside && dist > 0.0,
    }
}

/// True when the closed segments `[a, b]` and `[c, d]` intersect (including touching).
pub(crate) fn segments_intersect(a: DVec2, b: DVec2, c: DVec2, d: DVec2) -> bool {
    let o1 = (b - a).perp_dot(c - a);
    let o2 = (b - a).perp_dot(d - a);
    let o3 = (d - c).perp_dot(a - c);
    let o4 = (d - c).perp_dot(b - c);
    if ((o1 > 0.0 && o2 < 0.0) || (o1 < 0.0 && o2 > 0.0))
        && ((o3 > 0.0 && o4 < 0.0) || (o3 < 0.0 && o4 > 0.0))
    {
        return true;
    }
    let on = |p: DVec2, q: DVec2, r: DVec2| {
        // r collinear with p–q and within its bounding box
        r.x >= p.x.min(q.x) && r.x <= p.x.max(q.x) && r.y >= p.y.min(q.y) && r.y <= p.y.max(q.y)
    };
    (o1 == 0.0 && on(a, b, c))
        || (o2 == 0.0 && on(a, b, d))
        || (o3 == 0.0 && on(c, d, a))
        || (o4 == 0.0 && on(c, d, b))
}

/// Why a polygon is not simple, if it is not: `(first edge, second edge)` that intersect.
pub(crate) fn self_intersection(v: &[[f64; 2]]) -> Option<(usize, usize)> {
    let n = v.len();
    for i in 0..n {
        let a = vtx(v, i);
        let b = vtx(v, (i + 1) % n);
        for j in (i + 1)..n {
            let c = vtx(v, j);
            let d = vtx(v, (j + 1) % n);
            let adjacent = j == i + 1 || (i == 0 && j == n - 1);
            if adjacent {
                // Adjacent edges share one vertex; they must not fold back onto each other.
                let (shared, p, r) = if j == i + 1 { (b, a, d) } else { (a, b, c) };
                let e1 = p - shared;
                let e2 = r - shared;
                if e1.perp_dot(e2) == 0.0 && e1.dot(e2) > 0.0 {
                    return Some((i, j));
                }
            } else if segments_intersect(a, b, c, d) {
                return Some((i, j));
            }
        }
    }
    None
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn unit_square_distances() {
        let sq = [[0.0, 0.0], [1.0, 0.0], [1.0, 1.0], [0.0, 1.0]];
        assert_eq!(signed_area2(&sq), 2.0);
        let c = closest_boundary(&sq, DVec2::new(0.5, 0.25));
        assert!(c.inside);
        assert!((c.signed() + 0.25).abs() < 1e-15, "got {}", c.signed());
        let o = closest_boundary(&sq, DVec2::new(2.0, 2.0));
        assert!(!o.inside);
        assert!((o.dist - 2f64.sqrt()).abs() < 1e-15);
        assert_eq!(o.edge, 1);
        assert_eq!(o.s, 1.0);
    }

    #[test]
    fn bowtie_is_not_simple() {
        let bow = [[0.0, 0.0], [1.0, 1.0], [1.0, 0.0], [0.0, 1.0]];
        assert!(self_intersection(&bow).is_some());
        let sq = [[0.0, 0.0], [1.0, 0.0], [1.0, 1.0], [0.0, 1.0]];
        assert!(self_intersection(&sq).is_none());
        let fold = [[0.0, 0.0], [2.0, 0.0], [1.0, 0.0], [0.0, 1.0]];
        assert!(self_intersection(&fold).is_some());
    }
}
