//! Boundary conditions on the six faces of the domain box (DESIGN §4) and the rectangular-duct
//! series solution (White, Viscous Fluid Flow, eq 3-48; REFERENCES.md C1) used both for the
//! flow-rate inflow profile and for validation.

use crate::error::{FluidError, Result};
use crate::grid::{BoxFace, Grid};
use glam::DVec3;
use serde::{Deserialize, Serialize};

/// Shape of a velocity inflow; the velocity is normal to the face and points into the domain.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub enum InflowProfile {
    /// Uniform speed (m/s) over the face.
    Uniform {
        /// Inflow speed (m/s), > 0 into the domain.
        speed: f64,
    },
    /// Parabolic in every non-periodic transverse direction, `U_max Π 4ξ(1−ξ)` with ξ the
    /// normalised transverse coordinate (the Schäfer–Turek inflow in 2D).
    Parabolic {
        /// Peak speed at the face centre (m/s).
        max_speed: f64,
    },
    /// Fully developed rectangular-duct profile (eq 3-48 of White, REFERENCES.md C1) scaled to
    /// the given volumetric flow rate; with one periodic transverse axis it is plane Poiseuille.
    DuctFlowRate {
        /// Volumetric flow rate through the face (m³/s), > 0 into the domain.
        flow_rate: f64,
    },
}

/// Boundary condition on one face of the domain box.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub enum FaceBc {
    /// No-slip, no-penetration wall.
    NoSlip,
    /// Wall sliding in its own plane with the given velocity (shear, lid); the normal
    /// component must be zero.
    MovingWall {
        /// Wall velocity (m/s).
        velocity: DVec3,
    },
    /// Prescribed inflow velocity (normal to the face, tangential components zero).
    Inflow(InflowProfile),
    /// Open boundary at a given static pressure (Pa) with zero normal velocity gradient:
    /// an outflow, or — with different pressures on two faces — a given pressure drop (the
    /// experiments' hydrostatic head).
    Pressure {
        /// Static pressure on the face (Pa).
        pressure: f64,
    },
    /// Periodic; must be set on both faces of an axis.
    Periodic,
}

impl FaceBc {
    /// True for walls (fixed and moving).
    pub fn is_wall(&self) -> bool {
        matches!(self, FaceBc::NoSlip | FaceBc::MovingWall { .. })
    }
}

/// Boundary conditions of all six box faces, indexed by [`BoxFace`].
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct BoundaryConditions {
    /// Conditions in the order of [`BoxFace::ALL`].
    pub faces: [FaceBc; 6],
}

impl Default for BoundaryConditions {
    fn default() -> Self {
        Self {
            faces: [FaceBc::NoSlip; 6],
        }
    }
}

impl BoundaryConditions {
    /// All walls.
    pub fn walls() -> Self {
        Self::default()
    }

    /// Sets the condition on one face.
    pub fn with(mut self, face: BoxFace, bc: FaceBc) -> Self {
        self.faces[face.index()] = bc;
        self
    }

    /// Makes an axis periodic (both faces).
    pub fn periodic(self, axis: usize) -> Self {
        self.with(BoxFace::of(axis, false), FaceBc::Periodic)
            .with(BoxFace::of(axis, true), FaceBc::Periodic)
    }

    /// The condition on a face.
    pub fn get(&self, face: BoxFace) -> FaceBc {
        self.faces[face.index()]
    }

    /// Periodic axes.
    pub fn periodic_axes(&self) -> [bool; 3] {
        [0, 1, 2].map(|a| matches!(self.faces[2 * a], FaceBc::Periodic))
    }

    /// Checks pairing of periodic faces, finiteness, wall velocities tangential, and that the
    /// prescribed net inflow vanishes when no face is open to a given pressure.
    pub fn validate(&self, grid: &Grid) -> Result<()> {
        for a in 0..3 {
            let lo = self.faces[2 * a];
            let hi = self.faces[2 * a + 1];
            if matches!(lo, FaceBc::Periodic) != matches!(hi, FaceBc::Periodic) {
                return Err(FluidError::InconsistentBoundaryConditions {
                    reason: format!(
                        "face {} is {:?} but the opposite face {} is {:?}; periodic faces come in pairs",
                        BoxFace::of(a, false).name(),
                        lo,
                        BoxFace::of(a, true).name(),
                        hi
                    ),
                });
            }
        }
        for f in BoxFace::ALL {
            let bc = self.get(f);
            let bad = |field: &'static str, v: String, reason: &'static str| {
                Err(FluidError::InvalidParameter {
                    field,
                    value: format!("{}: {v}", f.name()),
                    reason,
                })
            };
            match bc {
                FaceBc::MovingWall { velocity } => {
                    if !velocity.is_finite() {
                        return bad(
                            "bc.moving_wall.velocity",
                            format!("{velocity:?}"),
                            "must be finite",
                        );
                    }
                    let vn = velocity[f.axis()];
                    if vn != 0.0 {
                        return bad(
                            "bc.moving_wall.velocity",
                            format!("{velocity:?}"),
                            "a moving wall slides in its own plane: the normal component must be 0",
                        );
                    }
                }
                FaceBc::Pressure { pressure } if !pressure.is_finite() => {
                    return bad("bc.pressure", format!("{pressure:e}"), "must be finite");
                }
                FaceBc::Inflow(p) => {
                    let v = match p {
                        InflowProfile::Uniform { speed } => speed,
                        InflowProfile::Parabolic { max_speed } => max_speed,
                        InflowProfile::DuctFlowRate { flow_rate } => flow_rate,
                    };
                    if !v.is_finite() {
                        return bad("bc.inflow", format!("{v:e}"), "must be finite");
                    }
                    if let InflowProfile::DuctFlowRate { .. } = p {
                        let a = f.axis();
                        for t in (0..3).filter(|&t| t != a) {
                            let walled =
                                self.faces[2 * t].is_wall() && self.faces[2 * t + 1].is_wall();
                            if !(matches!(self.faces[2 * t], FaceBc::Periodic) || walled) {
                                return Err(FluidError::InconsistentBoundaryConditions {
                                    reason: format!(
                                        "duct flow-rate inflow on {} needs walls or periodic faces on both {}-faces",
                                        f.name(),
                                        crate::grid::axis_name(t)
                                    ),
                                });
                            }
                        }
                    }
                }
                _ => {}
            }
        }
        let open = self
            .faces
            .iter()
            .any(|b| matches!(b, FaceBc::Pressure { .. }));
        if !open {
            let net: f64 = BoxFace::ALL
                .iter()
                .map(|&f| self.inflow_rate(grid, f))
                .sum();
            let scale: f64 = BoxFace::ALL
                .iter()
                .map(|&f| self.inflow_rate(grid, f).abs())
                .sum();
            if net.abs() > 1e-12 * scale.max(f64::MIN_POSITIVE) && scale > 0.0 {
                return Err(FluidError::InconsistentBoundaryConditions {
                    reason: format!(
                        "net prescribed inflow {net:e} m³/s but no face is open (no Pressure face): mass cannot be conserved and the pressure has no reference"
                    ),
                });
            }
        }
        Ok(())
    }

    /// Nominal volumetric inflow (m³/s, positive into the domain) through a face from its
    /// profile (0 for walls, pressure and periodic faces).
    pub fn inflow_rate(&self, grid: &Grid, face: BoxFace) -> f64 {
        match self.get(face) {
            FaceBc::Inflow(p) => {
                let a = face.axis();
                let l = grid.lengths();
                let area: f64 = (0..3).filter(|&t| t != a).map(|t| l[t]).product();
                match p {
                    InflowProfile::Uniform { speed } => speed * area,
                    InflowProfile::Parabolic { max_speed } => {
                        let mut f = 1.0;
                        for t in (0..3).filter(|&t| t != a) {
                            if !self.periodic_axes()[t] {
                                f *= 2.0 / 3.0;
                            }
                        }
                        max_speed * area * f
                    }
                    InflowProfile::DuctFlowRate { flow_rate } => flow_rate,
                }
            }
            _ => 0.0,
        }
    }

    /// Inflow normal velocity (m/s, into the domain) at transverse position `p` on a face.
    pub(crate) fn inflow_speed(&self, grid: &Grid, face: BoxFace, p: DVec3) -> f64 {
        let FaceBc::Inflow(prof) = self.get(face) else {
            return 0.0;
        };
        let a = face.axis();
        let per = self.periodic_axes();
        let l = grid.lengths();
        match prof {
            InflowProfile::Uniform { speed } => speed,
            InflowProfile::Parabolic { max_speed } => {
                let mut f = max_speed;
                for t in (0..3).filter(|&t| t != a) {
                    if !per[t] {
                        let xi = (p[t] - grid.origin[t]) / l[t];
                        f *= 4.0 * xi * (1.0 - xi);
                    }
                }
                f
            }
            InflowProfile::DuctFlowRate { flow_rate } => {
                let ts: Vec<usize> = (0..3).filter(|&t| t != a).collect();
                let walled: Vec<usize> = ts.iter().copied().filter(|&t| !per[t]).collect();
                let area = l[ts[0]] * l[ts[1]];
                match walled.len() {
                    0 => flow_rate / area,
                    1 => {
                        let t = walled[0];
                        let xi = (p[t] - grid.origin[t]) / l[t];
                        1.5 * flow_rate / area * 4.0 * xi * (1.0 - xi)
                    }
                    _ => {
                        // Half-widths: a along the shorter side.
                        let (ty, tz) = if l[ts[0]] <= l[ts[1]] {
                            (ts[0], ts[1])
                        } else {
                            (ts[1], ts[0])
                        };
                        let ha = 0.5 * l[ty];
                        let hb = 0.5 * l[tz];
                        let y = p[ty] - grid.origin[ty] - ha;
                        let z = p[tz] - grid.origin[tz] - hb;
                        // u for G/μ = 1, scaled to the flow rate.
                        let q1 = duct_flow_rate(ha, hb, 1.0, 1.0);
                        duct_velocity(ha, hb, 1.0, 1.0, y, z) * flow_rate / q1
                    }
                }
            }
        }
    }
}

/// Volumetric flow rate of fully developed flow in the duct `−a ≤ y ≤ a`, `−b ≤ z ≤ b`
/// (a ≤ b) driven by `G = −dp/dx`, dynamic viscosity `mu` (White eq 3-48, REFERENCES.md C1):
/// `Q = (4 b a³ G / (3μ)) [1 − (192 a / (π⁵ b)) Σ_{i odd} tanh(iπb/(2a)) / i⁵]`.
pub fn duct_flow_rate(a: f64, b: f64, g: f64, mu: f64) -> f64 {
    let (a, b) = if a <= b { (a, b) } else { (b, a) };
    let pi = std::f64::consts::PI;
    let mut s = 0.0;
    let mut i = 1.0f64;
    while i < 2001.0 {
        s += (i * pi * b / (2.0 * a)).tanh() / i.powi(5);
        i += 2.0;
    }
    4.0 * b * a.powi(3) * g / (3.0 * mu) * (1.0 - 192.0 * a / (pi.powi(5) * b) * s)
}

/// Velocity of fully developed duct flow at `(y, z)` (White eq 3-48, REFERENCES.md C1):
/// `u = (16 a² G/(μ π³)) Σ_{i odd} (−1)^((i−1)/2) [1 − cosh(iπz/(2a))/cosh(iπb/(2a))] cos(iπy/(2a)) / i³`.
pub fn duct_velocity(a: f64, b: f64, g: f64, mu: f64, y: f64, z: f64) -> f64 {
    let (a, b, y, z) = if a <= b { (a, b, y, z) } else { (b, a, z, y) };
    let pi = std::f64::consts::PI;
    let mut s = 0.0;
    let mut i = 1.0f64;
    let mut sign = 1.0;
    while i < 400.0 {
        let k = i * pi / (2.0 * a);
        // cosh(kz)/cosh(kb) computed stably as exp(k(|z|-b)) (1+e^{-2k|z|})/(1+e^{-2kb}).
        let ratio = (k * (z.abs() - b)).exp() * (1.0 + (-2.0 * k * z.abs()).exp())
            / (1.0 + (-2.0 * k * b).exp());
        s += sign * (1.0 - ratio) * (k * y).cos() / i.powi(3);
        sign = -sign;
        i += 2.0;
    }
    16.0 * a * a * g / (mu * pi.powi(3)) * s
}
