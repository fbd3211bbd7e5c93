//! Time-step selection and the stability criteria of the coupling (seed eqs 10–14, DESIGN §1).
//!
//! * Δt_DEM: the particle side's step (eq 11 and the bond criteria, dem-bonds).
//! * Δt_CFD: the fluid side's CFL step (eq 10) with the current fluid and sphere velocities,
//!   capped by the user's `dt_max`.
//! * Coupling interval CI = n Δt_DEM, `n = ⌊Δt_CFD / Δt_DEM⌋ ≥ 1` (the DEM step is fixed by its
//!   material; the fluid takes the whole number of DEM steps that fits its limit).
//! * Eqs 12–14 with the seed's Stokes drag coefficient `C_d = 24/Re_p`, `Re_p = ρ_f |u − v| d/μ`:
//!   the slip velocity cancels, and
//!   - eq 14: `Δt_fp ≤ (4/3) d ρ_p / (C_d ρ_f |u − v|) = ρ_p d² / (18 μ) = τ_p`, the particle
//!     response time;
//!   - eq 13: `Δt_pf ≤ (4/3) (ε/(1 − ε)) d / (C_d |u − v|) = (ε/(1 − ε)) ρ_f d²/(18 μ)`, with ε the
//!     fluid fraction of the sphere's coupling cell, here the cube of side 2d centred on it
//!     (`1 − ε = π/48`: a resolved sphere has no CFD cell of its own, so the cell is stated).
//!
//! The strict scheme obeys CI ≤ min(Δt_pf, Δt_fp) (eq 12); the large-interval scheme is not
//! bound by eqs 12–14 (its own bound is reported by the coupler, see `docs/coupling.md`).

use std::fmt;

use crate::interface::SphereState;

/// Fluid fraction ε of a sphere's coupling cell (cube of side 2d): `1 − π/48`.
pub const CELL_FLUID_FRACTION: f64 = 1.0 - std::f64::consts::PI / 48.0;

/// A limit on a time step and what sets it.
#[derive(Debug, Clone, PartialEq)]
pub struct Limit {
    /// What the limit is.
    pub name: &'static str,
    /// The value (s); `+∞` when nothing limits.
    pub value: f64,
    /// What sets it (a sphere id, "fluid velocity", "user cap").
    pub set_by: String,
}

/// Particle response time τ_p = m / (3π μ d) (= ρ_p d²/(18 μ) for a solid sphere; eqs 13–14
/// with the Stokes C_d).
pub fn response_time(s: &SphereState, mu: f64) -> f64 {
    s.mass / (3.0 * std::f64::consts::PI * mu * 2.0 * s.radius)
}

/// Eq 14 with the Stokes drag coefficient: `Δt_fp ≤ ρ_p d² / (18 μ)` for sphere `s`.
pub fn eq14_fluid_to_particle(s: &SphereState, mu: f64) -> f64 {
    let d = 2.0 * s.radius;
    s.density() * d * d / (18.0 * mu)
}

/// Eq 13 with the Stokes drag coefficient: `Δt_pf ≤ (ε/(1−ε)) ρ_f d² / (18 μ)` for sphere `s`.
pub fn eq13_particle_to_fluid(s: &SphereState, rho_f: f64, mu: f64) -> f64 {
    let d = 2.0 * s.radius;
    let e = CELL_FLUID_FRACTION;
    e / (1.0 - e) * rho_f * d * d / (18.0 * mu)
}

/// The smallest of `f` over the spheres, with the id of the sphere setting it.
fn min_over(spheres: &[SphereState], f: impl Fn(&SphereState) -> f64) -> (f64, u64) {
    spheres
        .iter()
        .map(|s| (f(s), s.id))
        .fold(
            (f64::INFINITY, u64::MAX),
            |a, b| if b.0 < a.0 { b } else { a },
        )
}

/// Eqs 12–14 evaluated over all spheres: `(Δt_pf, id, Δt_fp, id, τ_p min, id)`.
pub fn coupling_limits(spheres: &[SphereState], rho_f: f64, mu: f64) -> [Limit; 3] {
    let (pf, ipf) = min_over(spheres, |s| eq13_particle_to_fluid(s, rho_f, mu));
    let (fp, ifp) = min_over(spheres, |s| eq14_fluid_to_particle(s, mu));
    let (tp, itp) = min_over(spheres, |s| response_time(s, mu));
    let by = |id: u64| {
        if id == u64::MAX {
            "no spheres".to_string()
        } else {
            format!("sphere id {id}")
        }
    };
    [
        Limit {
            name: "eq 13 particle -> fluid, Stokes C_d",
            value: pf,
            set_by: by(ipf),
        },
        Limit {
            name: "eq 14 fluid -> particle, Stokes C_d",
            value: fp,
            set_by: by(ifp),
        },
        Limit {
            name: "particle response time tau_p = m/(3 pi mu d)",
            value: tp,
            set_by: by(itp),
        },
    ]
}

/// The start-up (and re-checked) time-step table of a coupled run.
#[derive(Debug, Clone, PartialEq)]
pub struct TimeStepTable {
    /// Δt_DEM and its criterion.
    pub dem: Limit,
    /// Δt_CFD from the CFL condition (eq 10).
    pub cfl: Limit,
    /// The user's cap on Δt_CFD (`+∞` if none), or the fixed interval.
    pub cap: Limit,
    /// Eq 13, eq 14 and τ_p.
    pub coupling: [Limit; 3],
    /// The coupling interval chosen (s).
    pub interval: f64,
    /// DEM substeps per coupling interval.
    pub substeps: u64,
    /// What limits the interval.
    pub limiting: String,
    /// The scheme, as text.
    pub scheme: String,
    /// CI / τ_p (smallest τ_p).
    pub ci_over_tau: f64,
    /// The large-interval scheme's own bound, as text (empty for the strict scheme).
    pub scheme_bound: String,
}

impl fmt::Display for TimeStepTable {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        writeln!(
            f,
            "{:<48} {:>12}  set by",
            "time step / criterion", "value (s)"
        )?;
        let row = |f: &mut fmt::Formatter<'_>, l: &Limit| {
            writeln!(f, "{:<48} {:>12.4e}  {}", l.name, l.value, l.set_by)
        };
        row(f, &self.dem)?;
        row(f, &self.cfl)?;
        row(f, &self.cap)?;
        for l in &self.coupling {
            row(f, l)?;
        }
        writeln!(
            f,
            "{:<48} {:>12.4e}  {} DEM substeps; limited by {}",
            "coupling interval CI", self.interval, self.substeps, self.limiting
        )?;
        writeln!(f, "{:<48} {:>12.4e}", "CI / tau_p", self.ci_over_tau)?;
        write!(f, "scheme: {}", self.scheme)?;
        if !self.scheme_bound.is_empty() {
            write!(f, "\n{}", self.scheme_bound)?;
        }
        Ok(())
    }
}
