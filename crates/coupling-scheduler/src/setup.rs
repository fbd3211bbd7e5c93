//! The coupled sections of a scenario (DESIGN §5) as plain serde data, and the builder that
//! turns them, with a DEM system and the walls, into a [`Coupler`]: fluid (ρ, μ), grid (spacing
//! or cells across the height), box-face boundary conditions per axis (walls, periodic,
//! pressure drop, flow rate, shear) and the coupling (scheme, interval rule, CFL target).

use dem_bonds::DemSystem;
use fluid_ib::{
    BoundaryConditions, BoxFace, FaceBc, FluidProperties, FluidSolver, Grid, InflowProfile,
    Numerics, OuterCorrectors,
};
use glam::DVec3;
use serde::{Deserialize, Serialize};

use crate::adapters::{DemSide, FluidIbSide};
use crate::coupler::{Coupler, CouplerConfig, FluidStep, Scheme};
use crate::error::{CouplingError, Result};
use crate::lubrication::Lubrication;

/// The fluid (seed eqs 1–2).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct FluidSpec {
    /// Density ρ_f (kg/m³), > 0.
    pub density: f64,
    /// Dynamic viscosity μ (Pa s), > 0.
    pub viscosity: f64,
    /// Stokes limit (default false): the advective term of eq 1 is dropped, for flows at
    /// Re ≪ 1 (state the Reynolds number of the case; validation D3/D4 run at rod Reynolds
    /// numbers γ̇L²/ν = 0.02). The interval is then limited by the spheres' motion
    /// (`coupling.cfl` cells per interval) and `coupling.fluid_step`'s cap, not by the flow.
    #[serde(default)]
    pub stokes: bool,
}

/// The fluid grid: a uniform MAC grid over the domain box.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub enum GridSpec {
    /// Cell size h (m); every domain edge must be a whole number of cells.
    Spacing(f64),
    /// Cells across the domain's z extent (the channel height); the other edges must then be
    /// whole numbers of cells too.
    CellsAcrossHeight(usize),
}

/// Boundary condition of the two box faces normal to one axis.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub enum AxisBc {
    /// No-slip walls on both faces.
    Walls,
    /// Periodic.
    Periodic,
    /// Open faces at a given pressure difference: `pressure` (Pa) on the low face, 0 on the
    /// high one (the experiments' hydrostatic head).
    PressureDrop {
        /// p(low face) − p(high face) (Pa).
        pressure: f64,
    },
    /// A volumetric flow rate (m³/s) entering through the low face with the fully developed
    /// duct profile (a syringe pump), pressure 0 on the high face.
    FlowRate {
        /// Flow rate (m³/s), > 0.
        flow_rate: f64,
    },
    /// Periodic, with the flow rate (m³/s) through the axis held by adjusting the driving
    /// body force every step (a syringe pump in a periodic channel;
    /// [`crate::adapters::FluidIbSide::hold_flow_rate`]).
    PeriodicFlowRate {
        /// Flow rate (m³/s), > 0.
        flow_rate: f64,
    },
    /// Walls sliding in their plane: the low face at `−velocity/2`, the high one at
    /// `+velocity/2` (plane Couette flow).
    Shear {
        /// Relative velocity of the high wall over the low one (m/s), in the wall plane.
        velocity: [f64; 3],
    },
}

/// Boundary conditions of the domain box, one per axis.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct BoundarySpec {
    /// Faces normal to x.
    pub x: AxisBc,
    /// Faces normal to y.
    pub y: AxisBc,
    /// Faces normal to z.
    pub z: AxisBc,
}

fn default_cfl() -> f64 {
    0.5
}

fn default_min_cells() -> f64 {
    6.0
}

/// The coupling section.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CouplingSpec {
    /// The scheme (default: large-interval with the wall-corrected resistance).
    #[serde(default)]
    pub scheme: Scheme,
    /// The interval rule.
    pub fluid_step: FluidStep,
    /// CFL target of the adaptive interval (eq 10), in (0, 1].
    #[serde(default = "default_cfl")]
    pub cfl: f64,
    /// Smallest sphere diameter in grid cells accepted, d_p/h (default 6).
    #[serde(default = "default_min_cells")]
    pub min_cells_per_diameter: f64,
    /// Normal lubrication correction below the resolved gap (default on with the measured
    /// grid gap; `None`: off).
    #[serde(default = "default_lubrication")]
    pub lubrication: Option<Lubrication>,
    /// Outer iterations of each fluid step (default [`COUPLED_OUTER`]): without them the
    /// loads lag a change of the sphere motion by several steps at νΔt/h² ≫ 1.
    #[serde(default = "default_outer")]
    pub outer_correctors: OuterCorrectors,
}

/// The fluid's outer iterations in coupled runs: up to 20, until every sphere's force changed
/// by less than 1e-2 of the largest between two iterations (measured at 1e-3: 18 after a
/// sphere starts from rest, 1–3 in a developed run; `docs/coupling.md`).
pub const COUPLED_OUTER: OuterCorrectors = OuterCorrectors {
    max_iterations: 20,
    load_tolerance: 1e-2,
};

fn default_outer() -> OuterCorrectors {
    COUPLED_OUTER
}

fn default_lubrication() -> Option<Lubrication> {
    Some(Lubrication::default())
}

/// The coupled sections together.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CoupledSpec {
    /// Fluid.
    pub fluid: FluidSpec,
    /// Grid.
    pub grid: GridSpec,
    /// Box-face conditions.
    pub boundaries: BoundarySpec,
    /// Coupling.
    pub coupling: CouplingSpec,
}

/// Pressure difference between the centres of the first and last cell layers along x, on
/// the box's centre line (Pa): the pressure drop along a channel; NaN where that line lies in
/// a wall.
pub fn pressure_drop_x(s: &FluidSolver) -> f64 {
    let g = s.grid();
    let (lo, hi, h) = (g.origin, g.max(), g.spacing);
    let m = 0.5 * (lo + hi);
    match (
        s.pressure_at(DVec3::new(lo.x + 0.5 * h, m.y, m.z)),
        s.pressure_at(DVec3::new(hi.x - 0.5 * h, m.y, m.z)),
    ) {
        (Ok(a), Ok(b)) => a - b,
        _ => f64::NAN,
    }
}

fn invalid(field: &str, value: impl ToString, reason: impl Into<String>) -> CouplingError {
    CouplingError::InvalidParameter {
        field: field.to_string(),
        value: value.to_string(),
        reason: reason.into(),
    }
}

fn positive(field: &str, v: f64) -> Result<()> {
    if v.is_finite() && v > 0.0 {
        Ok(())
    } else {
        Err(invalid(field, v, "must be finite and > 0"))
    }
}

impl CoupledSpec {
    /// Checks every value (field paths relative to the scenario root).
    pub fn validate(&self) -> Result<()> {
        positive("fluid.density", self.fluid.density)?;
        positive("fluid.viscosity", self.fluid.viscosity)?;
        match self.grid {
            GridSpec::Spacing(h) => positive("grid", h)?,
            GridSpec::CellsAcrossHeight(n) if n < 2 => {
                return Err(invalid("grid", n, "at least 2 cells across the height"));
            }
            GridSpec::CellsAcrossHeight(_) => {}
        }
        for (name, bc) in [
            ("boundaries.x", self.boundaries.x),
            ("boundaries.y", self.boundaries.y),
            ("boundaries.z", self.boundaries.z),
        ] {
            match bc {
                AxisBc::PressureDrop { pressure } if !pressure.is_finite() => {
                    return Err(invalid(
                        &format!("{name}.pressure"),
                        pressure,
                        "must be finite",
                    ));
                }
                AxisBc::FlowRate { flow_rate } | AxisBc::PeriodicFlowRate { flow_rate } => {
                    positive(&format!("{name}.flow_rate"), flow_rate)?
                }
                AxisBc::Shear { velocity } if !DVec3::from_array(velocity).is_finite() => {
                    return Err(invalid(
                        &format!("{name}.velocity"),
                        format!("{velocity:?}"),
                        "must be finite",
                    ));
                }
                _ => {}
            }
        }
        let c = &self.coupling;
        if !(c.cfl > 0.0 && c.cfl <= 1.0) {
            return Err(invalid("coupling.cfl", c.cfl, "must be in (0, 1]"));
        }
        positive("coupling.min_cells_per_diameter", c.min_cells_per_diameter)?;
        // What the coupler checks again when it is built, checked here so that `check` (which
        // builds no fluid) sees it.
        if let Scheme::LargeInterval {
            resistance: crate::coupler::ResistanceModel::WallCorrected { min_gap },
        } = c.scheme
        {
            positive("coupling.scheme.resistance.min_gap", min_gap)?;
        }
        if let Some(l) = &c.lubrication {
            l.validate().map_err(|(f, v, r)| invalid(f, v, r))?;
        }
        let outer = &c.outer_correctors;
        if outer.max_iterations == 0 {
            return Err(invalid(
                "coupling.outer_correctors.max_iterations",
                0,
                "must be >= 1 (1: the plain projection)",
            ));
        }
        if !(outer.load_tolerance.is_finite() && outer.load_tolerance >= 0.0) {
            return Err(invalid(
                "coupling.outer_correctors.load_tolerance",
                outer.load_tolerance,
                "must be finite and >= 0",
            ));
        }
        match c.fluid_step {
            FluidStep::Adaptive { dt_max } if dt_max.is_nan() || dt_max <= 0.0 => Err(invalid(
                "coupling.fluid_step.dt_max",
                dt_max,
                "must be > 0 (may be inf)",
            )),
            FluidStep::Fixed { dt } if !(dt.is_finite() && dt > 0.0) => Err(invalid(
                "coupling.fluid_step.dt",
                dt,
                "must be finite and > 0",
            )),
            _ => Ok(()),
        }
    }

    /// The grid spacing for a domain `[lo, hi]`.
    pub fn spacing(&self, lo: DVec3, hi: DVec3) -> f64 {
        match self.grid {
            GridSpec::Spacing(h) => h,
            GridSpec::CellsAcrossHeight(n) => (hi.z - lo.z) / n as f64,
        }
    }

    /// The box-face conditions of fluid-ib.
    pub fn boundary_conditions(&self) -> BoundaryConditions {
        let mut bc = BoundaryConditions::walls();
        for (axis, a) in [self.boundaries.x, self.boundaries.y, self.boundaries.z]
            .into_iter()
            .enumerate()
        {
            let (lo, hi) = (BoxFace::of(axis, false), BoxFace::of(axis, true));
            bc = match a {
                AxisBc::Walls => bc,
                AxisBc::Periodic | AxisBc::PeriodicFlowRate { .. } => bc.periodic(axis),
                AxisBc::PressureDrop { pressure } => bc
                    .with(lo, FaceBc::Pressure { pressure })
                    .with(hi, FaceBc::Pressure { pressure: 0.0 }),
                AxisBc::FlowRate { flow_rate } => bc
                    .with(
                        lo,
                        FaceBc::Inflow(InflowProfile::DuctFlowRate { flow_rate }),
                    )
                    .with(hi, FaceBc::Pressure { pressure: 0.0 }),
                AxisBc::Shear { velocity } => {
                    let mut v = DVec3::from_array(velocity);
                    v[axis] = 0.0;
                    bc.with(lo, FaceBc::MovingWall { velocity: -0.5 * v })
                        .with(hi, FaceBc::MovingWall { velocity: 0.5 * v })
                }
            };
        }
        bc
    }

    /// The fluid solver of this section on the box `[lo, hi]` with `walls` as static solids
    /// (no spheres yet).
    pub fn fluid_solver(
        &self,
        lo: DVec3,
        hi: DVec3,
        walls: &geometry::Geometry,
    ) -> Result<FluidSolver> {
        self.validate()?;
        let h = self.spacing(lo, hi);
        let grid = Grid::fit(lo, hi, h).map_err(|e| invalid("grid", h, e.to_string()))?;
        let numerics = Numerics {
            advection: !self.fluid.stokes,
            cfl_target: self.coupling.cfl,
            cfl_max: 1.0_f64.max(self.coupling.cfl),
            outer: self.coupling.outer_correctors,
            ..Numerics::default()
        };
        let mut builder = FluidSolver::builder()
            .grid(grid)
            .fluid(FluidProperties::new(
                self.fluid.density,
                self.fluid.viscosity / self.fluid.density,
            ))
            .boundary_conditions(self.boundary_conditions())
            .numerics(numerics);
        if !walls.walls.is_empty() {
            builder = builder.walls(walls.clone());
        }
        builder
            .build()
            .map_err(|e| invalid("fluid", "(see reason)", e.to_string()))
    }

    /// Checks the section against a DEM system without building the fluid (what `cargo xtask
    /// check` can know): the values, the grid fitting the domain box in whole cells, and the
    /// smallest sphere resolved by `min_cells_per_diameter` cells. Returns the spacing h.
    pub fn check_resolution(&self, dem: &DemSystem) -> Result<f64> {
        self.validate()?;
        let (lo, hi) = (dem.config().domain_min, dem.config().domain_max);
        let h = self.spacing(lo, hi);
        Grid::fit(lo, hi, h).map_err(|e| invalid("grid", h, e.to_string()))?;
        let d_min = dem
            .spheres()
            .radius
            .iter()
            .copied()
            .fold(f64::INFINITY, f64::min)
            * 2.0;
        if d_min / h < self.coupling.min_cells_per_diameter * (1.0 - 1e-9) {
            return Err(invalid(
                "grid",
                format!("h = {h:e} m (d_p/h = {:.2})", d_min / h),
                format!(
                    "the smallest sphere (d_p = {d_min:e} m) needs d_p/h >= {} \
                     (coupling.min_cells_per_diameter): refine the grid",
                    self.coupling.min_cells_per_diameter
                ),
            ));
        }
        self.check_periodic_walls(lo, hi, h, &dem.config().walls)?;
        Ok(h)
    }

    /// Walls are clipped by the domain box (the fluid and the DEM see the part inside it; a
    /// solid through a no-slip or open face fills the cells at that face). Across a periodic
    /// axis the flow leaving one face enters the other, so a wall must be the same next to
    /// both faces: sampled on a 32 × 32 grid of points half a cell inside each face, a point
    /// solid on one side and free on the other is an error naming the wall and the axis.
    fn check_periodic_walls(
        &self,
        lo: DVec3,
        hi: DVec3,
        h: f64,
        walls: &geometry::Geometry,
    ) -> Result<()> {
        const SAMPLES: usize = 32;
        let b = &self.boundaries;
        for (axis, name, bc) in [(0, "x", b.x), (1, "y", b.y), (2, "z", b.z)] {
            if !matches!(bc, AxisBc::Periodic | AxisBc::PeriodicFlowRate { .. }) {
                continue;
            }
            let (u, v) = ((axis + 1) % 3, (axis + 2) % 3);
            for (k, w) in walls.walls.iter().enumerate() {
                for i in 0..SAMPLES {
                    for j in 0..SAMPLES {
                        let mut p = lo;
                        p[u] += (hi[u] - lo[u]) * (i as f64 + 0.5) / SAMPLES as f64;
                        p[v] += (hi[v] - lo[v]) * (j as f64 + 0.5) / SAMPLES as f64;
                        let (mut a, mut c) = (p, p);
                        a[axis] = lo[axis] + 0.5 * h;
                        c[axis] = hi[axis] - 0.5 * h;
                        let solid = |q: DVec3| w.shape.signed_distance(q) < 0.0;
                        if solid(a) != solid(c) {
                            let at = |q: DVec3| format!("({:e}, {:e}, {:e})", q.x, q.y, q.z);
                            let (s_pt, f_pt) = if solid(a) { (a, c) } else { (c, a) };
                            return Err(invalid(
                                &format!("boundaries.{name}"),
                                "periodic",
                                format!(
                                    "wall `{}` (walls[{k}]) is solid at {} and free at {}, \
                                     next to the two periodic faces normal to {name}: a solid \
                                     crossing a periodic face must continue through the other",
                                    w.name,
                                    at(s_pt),
                                    at(f_pt)
                                ),
                            ));
                        }
                    }
                }
            }
        }
        Ok(())
    }

    /// Builds the coupled system: the fluid on the DEM's domain box with the DEM's walls as
    /// static solids, the spheres checked against the resolution limit and the walls.
    pub fn build(
        &self,
        dem: DemSystem,
        walls: &geometry::Geometry,
    ) -> Result<Coupler<FluidIbSide, DemSide>> {
        self.check_resolution(&dem)?;
        let (lo, hi) = (dem.config().domain_min, dem.config().domain_max);
        let solver = self.fluid_solver(lo, hi, walls)?;
        let config = CouplerConfig {
            scheme: self.coupling.scheme,
            fluid_step: self.coupling.fluid_step,
            lubrication: self.coupling.lubrication,
        };
        let mut fluid = FluidIbSide::new(solver, Some(walls.clone()));
        for (axis, (name, a)) in [
            ("boundaries.x", self.boundaries.x),
            ("boundaries.y", self.boundaries.y),
            ("boundaries.z", self.boundaries.z),
        ]
        .into_iter()
        .enumerate()
        {
            if let AxisBc::PeriodicFlowRate { flow_rate } = a {
                fluid.hold_flow_rate(axis, flow_rate).map_err(|e| {
                    invalid(
                        &format!("{name}.flow_rate"),
                        flow_rate,
                        match e {
                            crate::interface::SideError::Other(m) => m,
                            other => format!("{other:?}"),
                        },
                    )
                })?;
            }
        }
        Coupler::new(fluid, DemSide::new(dem), config)
    }
}
