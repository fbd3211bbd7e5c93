//! Closed-form references and helpers shared by the fluid cases: the observed order of
//! convergence, Blake's wall Stokeslet and the far fields of a translating sphere near a wall
//! and in unbounded fluid, Faxén's wall factor; the set-up the Stokes cases share (the
//! builder without advection, the water solver, the far field on the faces away from the
//! wall) and the row of a failed run.

use fluid_ib::bc::BoundaryConditions;
use fluid_ib::error::Result;
use fluid_ib::grid::{BoxFace, Grid};
use fluid_ib::solver::{FluidBuilder, FluidProperties, FluidSolver, Numerics};
use glam::DVec3;

use crate::{Check, Tolerance};

/// Observed order `log2(e1/e2)` from errors at spacings h and h/2.
pub(super) fn order(e_coarse: f64, e_fine: f64) -> f64 {
    (e_coarse.abs() / e_fine.abs()).log2()
}

/// Velocity at `x` of a point force `f` (force on the fluid) at `x0` above a no-slip wall
/// `y = 0` in Stokes flow (Blake, Proc. Camb. Phil. Soc. 70 (1971) 303: Stokeslet, image
/// Stokeslet, Stokes doublet and source doublet), viscosity `mu`.
pub fn blake_velocity(x: DVec3, x0: DVec3, f: DVec3, mu: f64) -> DVec3 {
    let n = 1usize;
    let hh = x0.y;
    let r = x - x0;
    let mut xs = x0;
    xs.y = -hh;
    let rr = x - xs;
    let rl = r.length();
    let rrl = rr.length();
    let g = |v: DVec3, l: f64, i: usize, j: usize| -> f64 {
        (if i == j { 1.0 } else { 0.0 }) / l + v[i] * v[j] / (l * l * l)
    };
    let mut u = DVec3::ZERO;
    let r3 = rrl.powi(3);
    let r5 = rrl.powi(5);
    for i in 0..3 {
        let mut s = 0.0;
        for j in 0..3 {
            if f[j] == 0.0 {
                continue;
            }
            let k = j; // M is diagonal: ∂/∂R_j with sign +1 (parallel) or −1 (normal).
            let m = if j == n { -1.0 } else { 1.0 };
            let dik = if i == k { 1.0 } else { 0.0 };
            let din = if i == n { 1.0 } else { 0.0 };
            let dnk = if n == k { 1.0 } else { 0.0 };
            let dphi = hh * (dik / r3 - 3.0 * rr[i] * rr[k] / r5) + din * rr[k] / r3
                - (dik * rr[n] + rr[i] * dnk) / r3
                + 3.0 * rr[i] * rr[n] * rr[k] / r5;
            s += f[j] * (g(r, rl, i, j) - g(rr, rrl, i, j) + 2.0 * hh * m * dphi);
        }
        u[i] = s / (8.0 * std::f64::consts::PI * mu);
    }
    u
}

/// Far field of a sphere of radius `a` translating near the wall `y = 0` with force `f` on
/// the fluid: `(1 + a²/6 ∇₀²)` applied to the Blake solution (Stokeslet plus the degenerate
/// quadrupole of a rigid sphere; ∇₀² with respect to the source point by central
/// differences).
pub fn blake_sphere_far_field(x: DVec3, x0: DVec3, f: DVec3, mu: f64, a: f64) -> DVec3 {
    let d = 0.05 * a;
    let c = blake_velocity(x, x0, f, mu);
    let mut lap = DVec3::ZERO;
    for k in 0..3 {
        let mut e = DVec3::ZERO;
        e[k] = d;
        lap += blake_velocity(x, x0 + e, f, mu) + blake_velocity(x, x0 - e, f, mu) - 2.0 * c;
    }
    c + a * a / 6.0 * lap / (d * d)
}

/// Faxén's drag factor for a sphere translating parallel to one plane wall, λ = a/h
/// (REFERENCES.md C6).
pub fn faxen_factor(lambda: f64) -> f64 {
    1.0 / (1.0 - 9.0 / 16.0 * lambda + lambda.powi(3) / 8.0
        - 45.0 / 256.0 * lambda.powi(4)
        - lambda.powi(5) / 16.0)
}

/// Stokes far field of a rigid sphere of radius `a` exerting force `f` on an unbounded fluid:
/// Stokeslet plus degenerate quadrupole (exact outside a translating sphere).
pub fn stokes_sphere_far_field(x: DVec3, x0: DVec3, f: DVec3, mu: f64, a: f64) -> DVec3 {
    let r = x - x0;
    let l = r.length();
    let rf = r.dot(f);
    let st = f / l + r * rf / (l * l * l);
    let quad = (f / (l * l * l) - 3.0 * r * rf / l.powi(5)) * (a * a / 3.0);
    (st + quad) / (8.0 * std::f64::consts::PI * mu)
}

/// The builder the Stokes cases share: `grid`, `fluid` and the box-face conditions `bc`,
/// default numerics without advection.
pub(super) fn stokes_builder(
    grid: Grid,
    fluid: FluidProperties,
    bc: BoundaryConditions,
) -> FluidBuilder {
    FluidSolver::builder()
        .grid(grid)
        .fluid(fluid)
        .boundary_conditions(bc)
        .numerics(Numerics {
            advection: false,
            ..Numerics::default()
        })
}

/// Imposes [`blake_sphere_far_field`] of a sphere of radius `a` at `centre` (force `f` on
/// the fluid, viscosity `mu`) on the five box faces other than the wall `y = 0`.
pub(super) fn set_wall_far_field(
    s: &mut FluidSolver,
    centre: DVec3,
    f: DVec3,
    mu: f64,
    a: f64,
) -> Result<()> {
    for face in [
        BoxFace::XMin,
        BoxFace::XMax,
        BoxFace::YMax,
        BoxFace::ZMin,
        BoxFace::ZMax,
    ] {
        s.set_face_velocity(face, |x| blake_sphere_far_field(x, centre, f, mu, a))?;
    }
    Ok(())
}

/// The row of a case whose run failed: "run failed: `error`", measured NaN.
pub(super) fn run_failed(
    case: impl Into<String>,
    error: impl std::fmt::Display,
    reference: f64,
    tolerance: Tolerance,
) -> Check {
    Check::new(
        case,
        format!("run failed: {error}"),
        reference,
        f64::NAN,
        tolerance,
    )
}

/// A Stokes solver for water (ρ = 1000 kg/m³, ν = 1e-6 m²/s) on `grid` with the default wall
/// box faces (the far-field cases impose their faces' velocities every step); returns it with
/// ν and μ.
pub(super) fn water_stokes(grid: Grid) -> Result<(FluidSolver, f64, f64)> {
    let rho = 1000.0;
    let nu = 1e-6;
    let mu = rho * nu;
    let s = stokes_builder(
        grid,
        FluidProperties::new(rho, nu),
        BoundaryConditions::walls(),
    )
    .build()?;
    Ok((s, nu, mu))
}
