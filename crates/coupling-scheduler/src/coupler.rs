//! The coupled loop: one fluid step per coupling interval, then the DEM substeps with the
//! fluid's loads held (strict scheme) or linearised in each sphere's own velocity
//! (large-interval scheme). See `docs/coupling.md` for the derivation.
//!
//! One coupling step from `t_n` (explicit staggered coupling, as CFDEMcoupling's resolved
//! solvers):
//! 1. read the spheres (ascending id), choose CI (`n` DEM steps) from eqs 10–14;
//! 2. advance the fluid by CI with the spheres' rigid motion at `t_n` imposed (eq 3) →
//!    loads `F_n`, `T_n` (eq 4);
//! 3. add the buoyancy correction `−ρ_f V_p g` (the fluid's loads include the enclosed fluid's
//!    body force, Uhlmann 2005 eq 17, and the particle side applies `m_p g`);
//! 4. add the normal lubrication correction for gaps the grid misses ([`crate::lubrication`]),
//!    linearised as `F_lub − K (v − v_n)`;
//! 5. hand each sphere `F(v) = F_n − (C + K)(v − v_n)`, `T(ω) = T_n − C_ω (ω − ω_n)` with
//!    `C = 0` (strict) or the sphere's self-resistance (large interval), and advance the DEM
//!    `n` steps.

use std::time::Instant;

use glam::DVec3;
use serde::{Deserialize, Serialize};

use crate::error::{CouplingError, Result};
use crate::interface::{
    FluidSide, LinearisedLoad, Load, ParticleSide, Resistance, SideError, SphereState,
};
use crate::lubrication::{Lubrication, LubricationLoad, WallGap, normal_tensor};
use crate::resistance::brenner_normal_factor;
use crate::schedule::{Limit, TimeStepTable, coupling_limits};

/// How the self-resistance `C` of the large-interval scheme is obtained.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub enum ResistanceModel {
    /// Stokes: `6πμa`, `8πμa³`.
    Stokes,
    /// Stokes times Brenner's (1961) exact factor for approach to the nearest static wall
    /// (the largest of the wall corrections, so the linearisation never under-estimates the
    /// resistance by more than the neighbours' screening), gap clamped at `min_gap` radii.
    WallCorrected {
        /// Smallest gap/a used in the correction (the factor at 0.05 is 21.6).
        min_gap: f64,
    },
}

/// The coupling scheme.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub enum Scheme {
    /// The seed's: loads held constant over the substeps, CI within eqs 12–14 (CI is reduced
    /// to the limit; a fixed CI above it is an error unless `accept_violation`).
    Strict {
        /// Run even if a fixed CI violates eqs 12–14 (to measure what happens).
        accept_violation: bool,
    },
    /// Ours (the default): loads linearised in each sphere's velocity, the linear part
    /// integrated exactly inside the DEM kicks; CI at the fluid's CFL step.
    LargeInterval {
        /// Where the self-resistance comes from.
        resistance: ResistanceModel,
    },
}

impl Default for Scheme {
    fn default() -> Self {
        Scheme::LargeInterval {
            resistance: ResistanceModel::WallCorrected { min_gap: 0.05 },
        }
    }
}

/// How the coupling interval is chosen.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub enum FluidStep {
    /// The fluid's CFL step (eq 10) at every coupling step, capped at `dt_max`.
    Adaptive {
        /// Cap on the interval (s).
        dt_max: f64,
    },
    /// A fixed interval (s), rounded to a whole number of DEM steps.
    Fixed {
        /// The interval (s).
        dt: f64,
    },
}

/// Coupler settings.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CouplerConfig {
    /// The scheme.
    pub scheme: Scheme,
    /// The interval rule.
    pub fluid_step: FluidStep,
    /// Normal lubrication correction for gaps the grid does not resolve (default on;
    /// `None`: off). Applied in both schemes, linearised and implicit in the DEM kicks.
    #[serde(default = "default_lubrication")]
    pub lubrication: Option<Lubrication>,
}

fn default_lubrication() -> Option<Lubrication> {
    Some(Lubrication::default())
}

/// What one coupling step did.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct StepReport {
    /// Coupling steps done (1-based index of this step).
    pub step: u64,
    /// Simulated time at the end of the step (s).
    pub time: f64,
    /// The interval (s).
    pub interval: f64,
    /// DEM substeps.
    pub substeps: u64,
    /// Impulse the fluid exerted on all spheres at the linearisation point, `Σ F_n CI` (N s).
    pub impulse_held: DVec3,
    /// Impulse of the linearised part on all spheres, `−Σ C (Δx − v_n CI)` (N s): zero in the
    /// strict scheme and at a steady state; handed back to the fluid, spread over it, in the
    /// next step (`FluidSide::add_momentum`).
    pub impulse_linearised: DVec3,
    /// Wall seconds in the fluid step.
    pub fluid_seconds: f64,
    /// Wall seconds in the DEM substeps.
    pub dem_seconds: f64,
    /// Wall seconds in the coupler itself (gathering, loads, criteria).
    pub coupler_seconds: f64,
}

/// Consecutive intervals of a sphere's velocity change alternating in sign, growing by more
/// than [`BOUND_GROWTH`] and larger than [`BOUND_SIGNIFICANT`] of its speed, after which the
/// large-interval scheme reports its stability bound violated
/// ([`CouplingError::ResistanceBound`]): the signature of a fixed-point factor below −1.
pub const BOUND_STREAK: u32 = 5;

/// Growth of the velocity change per interval that counts toward [`BOUND_STREAK`].
pub const BOUND_GROWTH: f64 = 1.2;

/// Smallest velocity change, over the sphere's speed, that counts toward [`BOUND_STREAK`].
pub const BOUND_SIGNIFICANT: f64 = 1e-2;

/// One sphere's record for the large-interval bound check (part of a [`CouplerSnapshot`]).
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize, Deserialize)]
pub struct BoundWatch {
    /// Velocity at the start of the last interval.
    pub velocity: DVec3,
    /// The fluid's force computed with `velocity`.
    pub force: DVec3,
    /// Whether `velocity` and `force` hold a previous interval.
    pub seen: bool,
    /// Velocity change over the last interval.
    pub change: DVec3,
    /// Consecutive alternating, growing, significant changes.
    pub streak: u32,
    /// Measured over assumed resistance, from the last two intervals (NaN if undefined).
    pub ratio: f64,
}

/// The coupler's own evolving state between two coupling intervals (the sides' states are
/// their own snapshots): what the next interval depends on, and the run's counters.
///
/// Stored: the interval count, the last interval's DEM step count (the next interval keeps it
/// while it fits, `substep_count`), the momentum of the linearised loads still to be handed
/// back to the fluid, the bound watcher of every sphere, the totals and the last loads.
/// Rebuilt: the sphere list (read from the particle side), the resistances and lubrication
/// loads (computed afresh at the start of every interval) and the time-step table (planned at
/// restore for the next interval: [`Coupler::table`] after a restore is that plan, not the last
/// interval's table).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct CouplerSnapshot {
    /// Settings of the saved coupler (checked).
    pub config: CouplerConfig,
    /// Coupling intervals done.
    pub steps: u64,
    /// DEM steps of the last interval.
    pub substeps: u64,
    /// Impulse of the linearised loads per sphere in the last interval (N s, ascending id),
    /// returned to the fluid in the next one.
    pub returned: Vec<DVec3>,
    /// Bound watcher per sphere (ascending id).
    pub watch: Vec<BoundWatch>,
    /// Totals over the run ([`Coupler::totals`]).
    pub totals: StepReport,
    /// Loads handed to the particle side in the last interval (ascending id).
    pub loads: Vec<LinearisedLoad>,
}

/// Drives a fluid side and a particle side together.
pub struct Coupler<F: FluidSide, P: ParticleSide> {
    fluid: F,
    particles: P,
    config: CouplerConfig,
    spheres: Vec<SphereState>,
    loads: Vec<LinearisedLoad>,
    resistance: Vec<Resistance>,
    /// Impulse of the linearised loads on each sphere in the last step (N s), to be handed
    /// back to the fluid in the next one.
    returned: Vec<DVec3>,
    /// Lubrication loads of the last step (ascending id).
    lubrication: Vec<LubricationLoad>,
    /// Bonded pairs (sorted), excluded from the pair lubrication.
    bonded: Vec<[u64; 2]>,
    walls: Vec<WallGap>,
    substeps: u64,
    steps: u64,
    table: TimeStepTable,
    totals: StepReport,
    /// Per sphere (ascending id), the large-interval bound check.
    watch: Vec<BoundWatch>,
}

impl<F: FluidSide, P: ParticleSide> Coupler<F, P> {
    /// Joins the two sides and checks the settings; the start-up table is
    /// [`Coupler::table`]. Both sides must be at the same simulated time.
    pub fn new(fluid: F, particles: P, config: CouplerConfig) -> Result<Self> {
        let bad = |field: &str, value: String, reason: &str| CouplingError::InvalidParameter {
            field: field.into(),
            value,
            reason: reason.into(),
        };
        match config.fluid_step {
            FluidStep::Adaptive { dt_max } if dt_max.is_nan() || dt_max <= 0.0 => {
                return Err(bad(
                    "coupling.fluid_step.dt_max",
                    dt_max.to_string(),
                    "must be > 0 (may be inf)",
                ));
            }
            FluidStep::Fixed { dt } if !(dt > 0.0 && dt.is_finite()) => {
                return Err(bad(
                    "coupling.fluid_step.dt",
                    dt.to_string(),
                    "must be finite and > 0",
                ));
            }
            _ => {}
        }
        if let Scheme::LargeInterval {
            resistance: ResistanceModel::WallCorrected { min_gap },
        } = config.scheme
        {
            if !(min_gap > 0.0 && min_gap.is_finite()) {
                return Err(bad(
                    "coupling.scheme.resistance.min_gap",
                    min_gap.to_string(),
                    "must be finite and > 0",
                ));
            }
        }
        if let Some(l) = &config.lubrication {
            l.validate().map_err(|(f, v, r)| bad(f, v.to_string(), r))?;
        }
        let dt_dem = particles.dt();
        if !(dt_dem > 0.0 && dt_dem.is_finite()) {
            return Err(bad(
                "particles.dt",
                dt_dem.to_string(),
                "must be finite and > 0",
            ));
        }
        if (fluid.time() - particles.time()).abs() > 1e-9 * dt_dem.max(fluid.time().abs()) {
            return Err(bad(
                "time",
                format!("fluid {} s, particles {} s", fluid.time(), particles.time()),
                "both sides must start at the same time",
            ));
        }
        let mut c = Self {
            fluid,
            particles,
            config,
            spheres: Vec::new(),
            loads: Vec::new(),
            resistance: Vec::new(),
            returned: Vec::new(),
            lubrication: Vec::new(),
            bonded: Vec::new(),
            walls: Vec::new(),
            substeps: 0,
            steps: 0,
            table: empty_table(),
            totals: StepReport::default(),
            watch: Vec::new(),
        };
        c.particles.spheres(&mut c.spheres);
        c.table = c.plan()?;
        Ok(c)
    }

    /// The time-step table of the last planned step (the start-up table before the first).
    pub fn table(&self) -> &TimeStepTable {
        &self.table
    }

    /// The settings.
    pub fn config(&self) -> &CouplerConfig {
        &self.config
    }

    /// The fluid side.
    pub fn fluid(&self) -> &F {
        &self.fluid
    }

    /// The fluid side, mutable (e.g. to change a boundary condition between steps).
    pub fn fluid_mut(&mut self) -> &mut F {
        &mut self.fluid
    }

    /// The particle side.
    pub fn particles(&self) -> &P {
        &self.particles
    }

    /// The particle side, mutable.
    pub fn particles_mut(&mut self) -> &mut P {
        &mut self.particles
    }

    /// Both sides, consumed.
    pub fn into_parts(self) -> (F, P) {
        (self.fluid, self.particles)
    }

    /// Coupling steps done.
    pub fn steps(&self) -> u64 {
        self.steps
    }

    /// Simulated time (s).
    pub fn time(&self) -> f64 {
        self.particles.time()
    }

    /// Sums over all steps so far (`step` = steps, `time` = time, seconds and impulses summed).
    pub fn totals(&self) -> &StepReport {
        &self.totals
    }

    /// The spheres as last read (ascending id).
    pub fn spheres(&self) -> &[SphereState] {
        &self.spheres
    }

    /// The loads handed to the particle side in the last step (ascending id).
    pub fn last_loads(&self) -> &[LinearisedLoad] {
        &self.loads
    }

    /// The spheres as the CFL check should see them: each sphere's velocity plus its Stokes
    /// settling slip `(m − ρ_f V) g / 6πμa` (the speed it will reach within a few τ_p, so a
    /// run from rest is not planned with a step its first interval would violate); for a
    /// sphere slower than the fluid at its centre, the fluid's velocity there plus the slip (it
    /// follows the flow within a few τ_p: a rod released at rest into a Stokes flow).
    fn predicted_spheres(&self) -> Vec<SphereState> {
        let rho = self.fluid.density();
        let mu = self.fluid.viscosity();
        let g = self.particles.gravity();
        self.spheres
            .iter()
            .map(|s| {
                let c = Resistance::stokes(mu, s.radius).translational;
                let slip = (s.mass - rho * s.volume()) * g / c;
                let u = self.fluid.velocity_at(s.position);
                let mut p = *s;
                if u.is_finite() && u.length() > s.velocity.length() {
                    p.velocity = u;
                }
                p.velocity += slip;
                p
            })
            .collect()
    }

    /// The whole number of DEM steps of the next interval for a target interval `target`:
    /// the last count while it fits and is within 20 % of the target (the fluid then keeps its
    /// operators), else the largest that fits (at least one); a fixed interval rounds.
    fn substep_count(&self, target: f64, dt_dem: f64, fixed: bool) -> Result<u64> {
        let ratio = target / dt_dem;
        let n = if fixed {
            ratio.round().max(1.0)
        } else if self.substeps > 0 {
            let prev = self.substeps as f64;
            if prev <= ratio && prev >= 0.8 * ratio {
                prev
            } else {
                ratio.floor().max(1.0)
            }
        } else {
            ratio.floor().max(1.0)
        };
        if n > 1e15 {
            return Err(CouplingError::InvalidParameter {
                field: "coupling.fluid_step".into(),
                value: format!("{target:e} s"),
                reason: format!(
                    "{n:e} DEM steps of {dt_dem:e} s per coupling interval: choose a smaller interval"
                ),
            });
        }
        Ok(n as u64)
    }

    /// The scheme's line of the table and its stability bound; under the strict scheme an
    /// `interval` beyond eqs 13–14 (`coupling`) is an error unless the scenario accepts it.
    fn scheme_lines(&self, interval: f64, coupling: &[Limit]) -> Result<(String, String)> {
        let eq12 = coupling[0].value.min(coupling[1].value);
        let mut scheme_bound = String::new();
        let scheme = match self.config.scheme {
            Scheme::Strict { accept_violation } => {
                if interval > eq12 * (1.0 + 1e-12) && !accept_violation {
                    let (crit, id) = if coupling[0].value <= coupling[1].value {
                        ("eq 13 (particle -> fluid)", &coupling[0].set_by)
                    } else {
                        ("eq 14 (fluid -> particle)", &coupling[1].set_by)
                    };
                    return Err(CouplingError::CriterionViolated {
                        criterion: crit,
                        interval,
                        limit: eq12,
                        sphere: id
                            .trim_start_matches("sphere id ")
                            .parse()
                            .unwrap_or(u64::MAX),
                    });
                }
                format!(
                    "strict (held loads, CI <= min(eq 13, eq 14){})",
                    if accept_violation && interval > eq12 {
                        "; VIOLATION ACCEPTED by the scenario"
                    } else {
                        ""
                    }
                )
            }
            Scheme::LargeInterval { resistance } => {
                scheme_bound = "large-interval bound: stable for any CI while each sphere's \
                     resistance C is at least half its true self-resistance (fixed-point \
                     factor |1 - C_true/C| < 1); the linear part is integrated exactly in the \
                     DEM kicks, so Delta t_DEM is bounded by eq 11 and the bonds only; \
                     enforced: a sphere whose velocity change alternates in sign and grows for \
                     5 intervals stops the run, naming the sphere and the measured ratio"
                    .into();
                format!(
                    "large-interval (loads linearised in the sphere velocity, resistance {})",
                    match resistance {
                        ResistanceModel::Stokes => "Stokes 6 pi mu a".to_string(),
                        ResistanceModel::WallCorrected { min_gap } =>
                            format!("Stokes x Brenner wall factor, gap >= {min_gap} a"),
                    }
                )
            }
        };
        let scheme = match self.config.lubrication {
            Some(l) => format!(
                "{scheme}; normal lubrication below the resolved gap (delta_g = {} h, gap >= {} a)",
                l.grid_gap, l.min_gap
            ),
            None => format!("{scheme}; no lubrication correction"),
        };
        Ok((scheme, scheme_bound))
    }

    /// Chooses the next interval from the current state: the table (the CFL step of the
    /// predicted motion, the cap, eqs 12–14 under the strict scheme, the DEM step count, the
    /// scheme).
    fn plan(&mut self) -> Result<TimeStepTable> {
        let dt_dem = self.particles.dt();
        let rho = self.fluid.density();
        let mu = self.fluid.viscosity();
        let cfl = self.fluid.stable_dt(&self.predicted_spheres());
        let coupling = coupling_limits(&self.spheres, rho, mu);
        let eq12 = coupling[0].value.min(coupling[1].value);
        let eq12_by = if coupling[0].value <= coupling[1].value {
            (&coupling[0], coupling[0].name)
        } else {
            (&coupling[1], coupling[1].name)
        };
        let (cap, cap_name, fixed) = match self.config.fluid_step {
            FluidStep::Adaptive { dt_max } => (dt_max, "user cap coupling.dt_max", false),
            FluidStep::Fixed { dt } => (dt, "fixed interval coupling.dt", true),
        };
        let strict = matches!(self.config.scheme, Scheme::Strict { .. });
        // The target interval and what limits it.
        let mut target = cap;
        let mut limiting = cap_name.to_string();
        if !fixed && cfl < target {
            target = cfl;
            limiting = "CFL (eq 10)".into();
        }
        if strict && !fixed && eq12 < target {
            target = eq12;
            limiting = format!("{} ({})", eq12_by.1, eq12_by.0.set_by);
        }
        if !target.is_finite() {
            return Err(CouplingError::InvalidParameter {
                field: "coupling.fluid_step.dt_max".into(),
                value: "inf".into(),
                reason: "no criterion limits the coupling interval (Stokes flow without a cap): give a finite dt_max".into(),
            });
        }
        let substeps = self.substep_count(target, dt_dem, fixed)?;
        let interval = substeps as f64 * dt_dem;
        if interval > target * (1.0 + 1e-12) && !fixed {
            limiting = "one DEM step (the DEM step exceeds the fluid's limit)".into();
        }
        let tau = coupling[2].value;
        let (scheme, scheme_bound) = self.scheme_lines(interval, &coupling)?;
        let dem = Limit {
            name: "Delta t_DEM (eq 11, bond criteria)",
            value: dt_dem,
            set_by: "particle side".into(),
        };
        Ok(TimeStepTable {
            dem,
            cfl: Limit {
                name: "Delta t_CFD, CFL (eq 10)",
                value: cfl,
                set_by: "fluid and sphere velocities (+ Stokes settling slip)".into(),
            },
            cap: Limit {
                name: if fixed {
                    "fixed coupling interval"
                } else {
                    "user cap dt_max"
                },
                value: cap,
                set_by: "scenario".into(),
            },
            coupling,
            interval,
            substeps,
            limiting,
            scheme,
            ci_over_tau: interval / tau,
            scheme_bound,
        })
    }

    /// Self-resistances for the large-interval scheme (zero for the strict one). The
    /// wall-corrected model takes Brenner's factor at the gap the grid resolves,
    /// `√(δ² + δ_g²)` ([`crate::lubrication`]; the part below it is the lubrication's).
    fn resistances(&mut self) {
        let mu = self.fluid.viscosity();
        let dg = self.config.lubrication.unwrap_or_default().grid_gap * self.fluid.grid_spacing();
        self.resistance.clear();
        match self.config.scheme {
            Scheme::Strict { .. } => self
                .resistance
                .extend(self.spheres.iter().map(|_| Resistance::default())),
            Scheme::LargeInterval { resistance } => {
                for s in &self.spheres {
                    let mut r = Resistance::stokes(mu, s.radius);
                    if let ResistanceModel::WallCorrected { min_gap } = resistance {
                        let d = self.fluid.wall_distance(s.position);
                        if d.is_finite() {
                            let d = (d - s.radius).max(0.0);
                            let gap = ((d * d + dg * dg).sqrt() / s.radius).max(min_gap);
                            r.translational *= brenner_normal_factor(1.0 + gap);
                        }
                    }
                    self.resistance.push(r);
                }
            }
        }
    }

    /// The lubrication loads of every sphere at the start of the interval
    /// ([`crate::lubrication`]): walls within range of each sphere, and sphere pairs (not
    /// bonded) found by binning the centres in cubes of `2 a_max + range`.
    fn lubrication_loads(&mut self) {
        self.lubrication.clear();
        self.lubrication
            .resize(self.spheres.len(), LubricationLoad::default());
        let (Some(lub), h) = (self.config.lubrication, self.fluid.grid_spacing()) else {
            return;
        };
        if h.is_nan() || h <= 0.0 {
            return;
        }
        let mu = self.fluid.viscosity();
        let range = lub.range(h);
        for (s, out) in self.spheres.iter().zip(self.lubrication.iter_mut()) {
            self.fluid
                .wall_gaps(s.position, s.radius, range, &mut self.walls);
            for w in &self.walls {
                let c = lub.wall(mu, s.radius, w.gap, h);
                if c > 0.0 {
                    out.force -= c * s.velocity.dot(w.normal) * w.normal;
                    out.tensor += normal_tensor(c, w.normal);
                    out.partners += 1;
                }
            }
        }
        if self.spheres.len() < 2 {
            return;
        }
        self.particles.bonded_pairs(&mut self.bonded);
        self.bonded.sort_unstable();
        let a_max = self.spheres.iter().map(|s| s.radius).fold(0.0, f64::max);
        let cell = 2.0 * a_max + range;
        let key = |x: DVec3| {
            let k = (x / cell).floor();
            (k.x as i64, k.y as i64, k.z as i64)
        };
        let mut bins: std::collections::HashMap<(i64, i64, i64), Vec<usize>> =
            std::collections::HashMap::new();
        for (i, s) in self.spheres.iter().enumerate() {
            bins.entry(key(s.position)).or_default().push(i);
        }
        for (i, si) in self.spheres.iter().enumerate() {
            let (kx, ky, kz) = key(si.position);
            for dx in -1..=1 {
                for dy in -1..=1 {
                    for dz in -1..=1 {
                        let Some(list) = bins.get(&(kx + dx, ky + dy, kz + dz)) else {
                            continue;
                        };
                        for &j in list.iter().filter(|&&j| j > i) {
                            let sj = &self.spheres[j];
                            let r = sj.position - si.position;
                            let dist = r.length();
                            let gap = dist - si.radius - sj.radius;
                            if !(gap <= range && dist > 0.0) {
                                continue;
                            }
                            let pair = [si.id.min(sj.id), si.id.max(sj.id)];
                            if self.bonded.binary_search(&pair).is_ok() {
                                continue;
                            }
                            let c = lub.pair(mu, si.radius, sj.radius, gap, h);
                            if c <= 0.0 {
                                continue;
                            }
                            let n = r / dist;
                            let f = -c * (si.velocity - sj.velocity).dot(n) * n;
                            let (mi, mj) = (si.mass, sj.mass);
                            let li = &mut self.lubrication[i];
                            li.force += f;
                            li.tensor += normal_tensor(c * (1.0 + mi / mj), n);
                            li.partners += 1;
                            let lj = &mut self.lubrication[j];
                            lj.force -= f;
                            lj.tensor += normal_tensor(c * (1.0 + mj / mi), n);
                            lj.partners += 1;
                        }
                    }
                }
            }
        }
    }

    /// The lubrication loads handed to the particle side in the last step (ascending id).
    pub fn last_lubrication(&self) -> &[LubricationLoad] {
        &self.lubrication
    }

    /// One coupling step (module docs). On a fluid error both sides are unchanged; on a
    /// particle error the fluid has advanced and the particle side holds its last good state
    /// or the diagnosed one.
    pub fn step(&mut self) -> Result<StepReport> {
        let t0 = Instant::now();
        let time = self.time();
        let step = self.steps + 1;
        self.particles.spheres(&mut self.spheres);
        self.table = self.plan()?;
        let (ci, n) = (self.table.interval, self.table.substeps);
        self.substeps = n;
        // The momentum the linearised loads gave the spheres in the last interval goes back to
        // the fluid, spread over it during this one (fluid + spheres conserve momentum).
        let back: DVec3 = self.returned.iter().copied().sum();
        if back != DVec3::ZERO {
            self.fluid.add_momentum(-back / ci);
        }
        let t1 = Instant::now();
        self.fluid
            .advance(ci, &self.spheres)
            .map_err(|e| side_error(e, "fluid", step, time))?;
        let t2 = Instant::now();
        self.resistances();
        self.lubrication_loads();
        let g = self.particles.gravity();
        let rho = self.fluid.density();
        let fl = self.fluid.loads();
        if fl.len() != self.spheres.len() {
            return Err(CouplingError::Side {
                side: "fluid",
                step,
                time,
                message: format!("{} loads for {} spheres", fl.len(), self.spheres.len()),
            });
        }
        self.loads.clear();
        self.watch.resize(self.spheres.len(), BoundWatch::default());
        let mut held = DVec3::ZERO;
        for (((s, l), r), lub) in self
            .spheres
            .iter()
            .zip(fl)
            .zip(&self.resistance)
            .zip(&self.lubrication)
        {
            if !(l.force.is_finite() && l.torque.is_finite()) {
                return Err(CouplingError::NonFiniteLoad {
                    sphere: s.id,
                    step,
                    time,
                });
            }
            let load = Load {
                force: l.force - rho * s.volume() * g + lub.force,
                torque: l.torque,
            };
            held += l.force * ci;
            let w = &mut self.watch[self.loads.len()];
            let dv = s.velocity - w.velocity;
            w.ratio = if w.seen && dv.length_squared() > 0.0 && r.translational > 0.0 {
                -(l.force - w.force).dot(dv) / dv.length_squared() / r.translational
            } else {
                f64::NAN
            };
            (w.velocity, w.force, w.seen) = (s.velocity, l.force, true);
            self.loads.push(LinearisedLoad {
                load,
                velocity: s.velocity,
                omega: s.omega,
                resistance: *r,
                lubrication: lub.tensor,
            });
        }
        self.particles
            .set_fluid_loads(&self.loads)
            .map_err(|e| side_error(e, "particles", step, time))?;
        let t3 = Instant::now();
        self.particles
            .advance(n)
            .map_err(|e| side_error(e, "particles", step, time))?;
        let t4 = Instant::now();
        // The linearised part's impulse, −Σ C (Δx − v_n CI), from the displacement.
        let before = std::mem::take(&mut self.spheres);
        self.particles.spheres(&mut self.spheres);
        let mut lin = DVec3::ZERO;
        self.returned.clear();
        for ((a, b), r) in before.iter().zip(&self.spheres).zip(&self.resistance) {
            let j = -r.translational * ((b.position - a.position) - a.velocity * ci);
            lin += j;
            self.returned.push(j);
        }
        self.steps = step;
        self.check_bound(&before, step)?;
        let t5 = Instant::now();
        let rep = StepReport {
            step,
            time: self.time(),
            interval: ci,
            substeps: n,
            impulse_held: held,
            impulse_linearised: lin,
            fluid_seconds: (t2 - t1).as_secs_f64(),
            dem_seconds: (t4 - t3).as_secs_f64(),
            coupler_seconds: ((t1 - t0) + (t3 - t2) + (t5 - t4)).as_secs_f64(),
        };
        let t = &mut self.totals;
        t.step = rep.step;
        t.time = rep.time;
        t.interval += rep.interval;
        t.substeps += rep.substeps;
        t.impulse_held += rep.impulse_held;
        t.impulse_linearised += rep.impulse_linearised;
        t.fluid_seconds += rep.fluid_seconds;
        t.dem_seconds += rep.dem_seconds;
        t.coupler_seconds += rep.coupler_seconds;
        Ok(rep)
    }

    /// The large-interval scheme's stability bound (docs/coupling.md, "Stability"): with a
    /// fixed-point factor `1 − C_t/C` below −1 a sphere's velocity change alternates in sign
    /// and grows every interval. After [`BOUND_STREAK`] such intervals the run stops with
    /// [`CouplingError::ResistanceBound`], naming the sphere and the measured resistance ratio.
    fn check_bound(&mut self, before: &[SphereState], step: u64) -> Result<()> {
        if !matches!(self.config.scheme, Scheme::LargeInterval { .. }) {
            return Ok(());
        }
        for ((a, b), w) in before.iter().zip(&self.spheres).zip(&mut self.watch) {
            let dv = b.velocity - a.velocity;
            let speed = a.velocity.length().max(b.velocity.length());
            let counts = dv.dot(w.change) < 0.0
                && dv.length() > BOUND_GROWTH * w.change.length()
                && dv.length() > BOUND_SIGNIFICANT * speed;
            w.streak = if counts { w.streak + 1 } else { 0 };
            w.change = dv;
            if w.streak >= BOUND_STREAK {
                return Err(CouplingError::ResistanceBound {
                    sphere: b.id,
                    step,
                    streak: w.streak,
                    ratio: w.ratio,
                });
            }
        }
        Ok(())
    }

    /// The coupler's own state (the sides are saved by their own snapshots); take it between
    /// coupling intervals.
    pub fn snapshot_state(&self) -> CouplerSnapshot {
        CouplerSnapshot {
            config: self.config,
            steps: self.steps,
            substeps: self.substeps,
            returned: self.returned.clone(),
            watch: self.watch.clone(),
            totals: self.totals,
            loads: self.loads.clone(),
        }
    }

    /// Installs a [`CouplerSnapshot`] after both sides were restored to the same saved
    /// instant: re-reads the spheres and plans the next interval. A snapshot of another
    /// configuration or sphere count is refused ([`CouplingError::InvalidParameter`] on
    /// `checkpoint.coupler.*`), with the coupler unchanged.
    pub fn restore_state(&mut self, snap: &CouplerSnapshot) -> Result<()> {
        let bad = |field: &str, value: String, reason: String| CouplingError::InvalidParameter {
            field: format!("checkpoint.coupler.{field}"),
            value,
            reason,
        };
        if snap.config != self.config {
            return Err(bad(
                "config",
                format!("{:?}", snap.config),
                format!("does not match the scenario's {:?}", self.config),
            ));
        }
        let mut spheres = Vec::new();
        self.particles.spheres(&mut spheres);
        for (name, len) in [
            ("returned", snap.returned.len()),
            ("watch", snap.watch.len()),
            ("loads", snap.loads.len()),
        ] {
            if len != 0 && len != spheres.len() {
                return Err(bad(
                    &format!("{name}.len()"),
                    len.to_string(),
                    format!("the particle side has {} spheres", spheres.len()),
                ));
            }
        }
        let dt = self.particles.dt();
        if (self.fluid.time() - self.particles.time()).abs()
            > 1e-9 * dt.max(self.fluid.time().abs())
        {
            return Err(bad(
                "time",
                format!(
                    "fluid {} s, particles {} s",
                    self.fluid.time(),
                    self.particles.time()
                ),
                "restore both sides from the same checkpoint first".into(),
            ));
        }
        let old = (
            std::mem::replace(&mut self.spheres, spheres),
            self.steps,
            self.substeps,
        );
        self.steps = snap.steps;
        self.substeps = snap.substeps;
        match self.plan() {
            Ok(t) => self.table = t,
            Err(e) => {
                (self.spheres, self.steps, self.substeps) = old;
                return Err(e);
            }
        }
        self.returned.clone_from(&snap.returned);
        self.watch.clone_from(&snap.watch);
        self.totals = snap.totals;
        self.loads.clone_from(&snap.loads);
        Ok(())
    }

    /// Steps until the simulated time reaches `end` (the last step may end past it by less
    /// than one interval), calling `each` after every step; stops at the first error or when
    /// `each` returns false.
    pub fn run_until(
        &mut self,
        end: f64,
        mut each: impl FnMut(&Self, &StepReport) -> bool,
    ) -> Result<()> {
        while self.time() < end * (1.0 - 1e-12) {
            let r = self.step()?;
            if !each(self, &r) {
                break;
            }
        }
        Ok(())
    }
}

fn side_error(e: SideError, side: &'static str, step: u64, time: f64) -> CouplingError {
    match e {
        SideError::Fluid(source) => CouplingError::Fluid { step, time, source },
        SideError::Dem(source) => CouplingError::Particles { step, time, source },
        SideError::Other(message) => CouplingError::Side {
            side,
            step,
            time,
            message,
        },
    }
}

fn empty_table() -> TimeStepTable {
    let l = || Limit {
        name: "",
        value: f64::NAN,
        set_by: String::new(),
    };
    TimeStepTable {
        dem: l(),
        cfl: l(),
        cap: l(),
        coupling: [l(), l(), l()],
        interval: f64::NAN,
        substeps: 0,
        limiting: String::new(),
        scheme: String::new(),
        ci_over_tau: f64::NAN,
        scheme_bound: String::new(),
    }
}
