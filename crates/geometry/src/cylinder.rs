//! Sphere contacts of a finite cylinder (feature ids on
//! [`Shape::Cylinder`](crate::Shape::Cylinder)) and its axis frame.

use glam::DVec3;

use crate::shape::{FreeSide, SurfaceContact, combine};

/// Axis frame of a cylinder.
#[derive(Debug, Clone, Copy)]
pub(crate) struct CylFrame {
    pub(crate) start: DVec3,
    pub(crate) axis: DVec3,
    pub(crate) len: f64,
}

impl CylFrame {
    #[inline]
    pub(crate) fn new(start: DVec3, end: DVec3) -> Self {
        let d = end - start;
        let len = d.length();
        Self {
            start,
            axis: d / len,
            len,
        }
    }

    /// Axial coordinate t, radial unit vector, radial distance.
    #[inline]
    pub(crate) fn local(&self, p: DVec3) -> (f64, DVec3, f64) {
        let w = p - self.start;
        let t = w.dot(self.axis);
        let rho = w - self.axis * t;
        let r = rho.length();
        let u = if r > 0.0 {
            rho / r
        } else {
            self.axis.any_orthonormal_vector()
        };
        (t, u, r)
    }
}

pub(crate) fn cylinder_contacts(
    cyl: CylFrame,
    rc: f64,
    free: FreeSide,
    q: DVec3,
    radius: f64,
    f: &mut impl FnMut(SurfaceContact),
) {
    let (t, u, r) = cyl.local(q);
    let a = cyl.axis;
    let l = cyl.len;
    let out = combine(r - rc, (-t).max(t - l));
    let inside_can = out < 0.0;
    // Closest point on the closed can's surface for a point outside it (or on it).
    let outer_closest = || {
        let tc = t.clamp(0.0, l);
        let rr = r.min(rc);
        let p = cyl.start + a * tc + u * rr;
        let feature = if (0.0..=l).contains(&t) {
            0
        } else if t < 0.0 {
            if r <= rc { 1 } else { 3 }
        } else if r <= rc {
            2
        } else {
            4
        };
        (p, feature)
    };
    match free {
        FreeSide::Outside => {
            if inside_can {
                let ds = rc - r;
                let d0 = t;
                let d1 = l - t;
                let c = if ds <= d0 && ds <= d1 {
                    SurfaceContact {
                        feature: 0,
                        normal: u,
                        distance: -ds,
                        point: cyl.start + a * t + u * rc,
                    }
                } else if d0 <= d1 {
                    SurfaceContact {
                        feature: 1,
                        normal: -a,
                        distance: -d0,
                        point: q - a * t,
                    }
                } else {
                    SurfaceContact {
                        feature: 2,
                        normal: a,
                        distance: -d1,
                        point: q + a * d1,
                    }
                };
                if c.distance < radius {
                    f(c);
                }
            } else if out < radius {
                let c = if (0.0..=l).contains(&t) && r >= rc {
                    SurfaceContact {
                        feature: 0,
                        normal: u,
                        distance: r - rc,
                        point: cyl.start + a * t + u * rc,
                    }
                } else if r <= rc {
                    // On or beyond a cap face.
                    if t <= 0.5 * l {
                        SurfaceContact {
                            feature: 1,
                            normal: -a,
                            distance: -t,
                            point: q - a * t,
                        }
                    } else {
                        SurfaceContact {
                            feature: 2,
                            normal: a,
                            distance: t - l,
                            point: q - a * (t - l),
                        }
                    }
                } else {
                    let (p, feature) = outer_closest();
                    SurfaceContact::towards_centre(feature, p, q)
                };
                f(c);
            }
        }
        FreeSide::Inside => {
            if out <= 0.0 {
                let ds = rc - r;
                if ds < radius {
                    f(SurfaceContact {
                        feature: 0,
                        normal: -u,
                        distance: ds,
                        point: cyl.start + a * t + u * rc,
                    });
                }
                if t < radius {
                    f(SurfaceContact {
                        feature: 1,
                        normal: a,
                        distance: t,
                        point: q - a * t,
                    });
                }
                let d1 = l - t;
                if d1 < radius {
                    f(SurfaceContact {
                        feature: 2,
                        normal: -a,
                        distance: d1,
                        point: q + a * d1,
                    });
                }
            } else {
                let (p, feature) = outer_closest();
                f(SurfaceContact::crossed(feature, p, q));
            }
        }
    }
}
