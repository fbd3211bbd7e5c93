//! Optional bond breakage by peak stress: σ = T/A + |M_b| r_b/I, τ = |F_t|/A + |M_t| r_b/J.

use dem_bonds::{BondBreakage, DemSystem, estimate_time_step};
use glam::DVec3;
use std::f64::consts::PI;
use validation::bonds::{RADIUS, config, material, sphere_mass, straight_rod};
use validation::{Check, Tolerance, assert_checks};

/// Ramps a tip load `dir · F_ref · t/T` on a 5-sphere cantilever (clamped sphere 0) with
/// strengths `strength`, under a light drag that keeps the loading quasi-static; returns the
/// load at the step the first bond broke, the broken bond index and the system.
fn ramp_until_break(
    strength: BondBreakage,
    dir: DVec3,
    f_ref: f64,
    twist: bool,
) -> (f64, usize, DemSystem) {
    let n = 5;
    let mut m = material(0.3);
    m.breakage = Some(strength);
    let rods = [straight_rod(n, true)];
    let lim = estimate_time_step(&[m], &rods, &[]).unwrap().limit;
    let mut sys =
        DemSystem::new(config(0.9 * lim, DVec3::ZERO, false), vec![m], &rods, &[]).unwrap();
    let l = 2.0 * RADIUS;
    let lb = (n as f64 - 0.5) * l;
    let ei = 1e9 * PI * RADIUS.powi(4) / 4.0;
    let omega1 = 1.8751f64.powi(2) * (ei / (sphere_mass() / l * lb.powi(4))).sqrt();
    let ramp_steps = (400.0 * 2.0 * PI / omega1 / sys.dt()) as u64; // 400 periods to reach 2 F_ref
    let rate = 2.0 * omega1;
    let mut force = vec![DVec3::ZERO; n];
    let mut torque = vec![DVec3::ZERO; n];
    for step in 0..ramp_steps {
        let load = 2.0 * f_ref * step as f64 / ramp_steps as f64;
        let s = sys.spheres();
        for k in 0..n {
            force[k] = -rate * s.mass[k] * s.velocity[k];
            torque[k] = -rate * s.inertia[k] * s.omega[k];
        }
        if twist {
            torque[n - 1] += dir * load;
        } else {
            force[n - 1] += dir * load;
        }
        sys.set_external_loads(&force, &torque).unwrap();
        let stats = sys.step().unwrap();
        if stats.bonds_broken > 0 {
            let b = sys.bonds().iter().position(|b| b.broken).unwrap();
            return (load, b, sys);
        }
    }
    panic!("no bond broke up to twice the expected load {f_ref:e}");
}

#[test]
fn tension_breaks_a_bond_at_the_tensile_strength() {
    let sigma = 1e6; // Pa
    let area = PI * RADIUS * RADIUS;
    let (load, _, sys) = ramp_until_break(
        BondBreakage {
            normal_strength: sigma,
            shear_strength: 1e12,
        },
        DVec3::X,
        sigma * area,
        false,
    );
    let broken = sys.bonds().iter().filter(|b| b.broken).count();
    let b = sys.bonds().iter().find(|b| b.broken).unwrap();
    assert_eq!(
        b.loads.force_a,
        DVec3::ZERO,
        "a broken bond transmits nothing"
    );
    assert_checks(&[
        Check::new(
            "bond breakage",
            "tip load at tensile break (N) vs sigma_max A",
            sigma * area,
            load,
            Tolerance::Relative(0.01),
        ),
        Check::new(
            "bond breakage",
            "bonds broken at the first break",
            1.0,
            broken as f64,
            Tolerance::Absolute(0.0),
        ),
    ]);
}

#[test]
fn bending_breaks_the_clamp_bond_first() {
    // Tip load F ⊥ rod: bond 0 (midpoint at l/2 from the clamp) carries M = F (L − l/2), the
    // largest moment; σ = M r/I reaches σ_max at F = σ_max I / (r (L − l/2)). The shear stress
    // F/A is far below the (high) shear strength.
    let n = 5;
    let sigma = 1e6;
    let l = 2.0 * RADIUS;
    let arm = (n - 1) as f64 * l - 0.5 * l;
    let inertia = PI * RADIUS.powi(4) / 4.0;
    let f_break = sigma * inertia / (RADIUS * arm);
    let (load, bond, _) = ramp_until_break(
        BondBreakage {
            normal_strength: sigma,
            shear_strength: 1e12,
        },
        DVec3::Y,
        f_break,
        false,
    );
    assert_eq!(bond, 0, "the clamp bond should break first");
    assert_checks(&[Check::new(
        "bond breakage",
        "tip load at bending break (N) vs sigma_max I/(r (L - l/2))",
        f_break,
        load,
        Tolerance::Relative(0.01),
    )]);
}

#[test]
fn torsion_breaks_a_bond_at_the_shear_strength() {
    let tau = 1e6;
    let polar = PI * RADIUS.powi(4) / 2.0;
    let t_break = tau * polar / RADIUS;
    let (load, _, sys) = ramp_until_break(
        BondBreakage {
            normal_strength: 1e12,
            shear_strength: tau,
        },
        DVec3::X,
        t_break,
        true,
    );
    // The energy no longer counts the broken bond.
    let e = sys.energy();
    let intact: f64 = sys
        .bonds()
        .iter()
        .filter(|b| !b.broken)
        .map(|b| b.params.elastic_energy(&b.state, b.loads.length))
        .sum();
    assert!(
        (e.bond_elastic - intact).abs() <= 1e-9 * intact.max(1e-30),
        "bond energy {} vs intact {intact}",
        e.bond_elastic
    );
    assert_checks(&[Check::new(
        "bond breakage",
        "end torque at torsional break (N m) vs tau_max J/r",
        t_break,
        load,
        Tolerance::Relative(0.01),
    )]);
}
