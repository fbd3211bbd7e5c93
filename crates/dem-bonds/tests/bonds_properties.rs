//! REFERENCES B7 invariants as properties: momentum and angular-momentum conservation of the
//! internal loads, objectivity of the bond law, energy conservation without damping, and
//! independence of the sphere storage order.

use dem_bonds::bonds::{BondEnd, BondParams, BondState, EndMass, evaluate};
use dem_bonds::{Centreline, DemSystem, RodSpec, estimate_time_step};
use glam::{DQuat, DVec3};
use proptest::prelude::*;
use validation::bonds::{RADIUS, config, material};

/// A rod along a random zig-zag polyline (bends ≤ 40° so non-neighbours never overlap).
fn polyline_rod(n: usize, bends: &[(f64, f64)]) -> RodSpec {
    let seg = 2.0 * RADIUS;
    let mut dir = DVec3::X;
    let mut p = DVec3::ZERO;
    let mut points = vec![p];
    for &(turn, roll) in bends.iter().take(n.saturating_sub(1)) {
        p += dir * seg;
        points.push(p);
        let axis = dir.any_orthonormal_vector();
        let axis = DQuat::from_axis_angle(dir, roll) * axis;
        dir = (DQuat::from_axis_angle(axis, turn) * dir).normalize();
    }
    p += dir * seg;
    points.push(p);
    RodSpec {
        material: 0,
        radius: RADIUS,
        centreline: Centreline::Polyline { points, spheres: n },
        velocity: DVec3::ZERO,
        angular_velocity: DVec3::ZERO,
        clamped: vec![],
    }
}

/// The rod's system at `fraction` × the stability limit; `None` when the random polyline
/// happens to fold onto itself (an overlap error).
fn system(rod: &RodSpec, beta: f64, fraction: f64) -> Option<DemSystem> {
    let rods = std::slice::from_ref(rod);
    let lim = estimate_time_step(&[material(beta)], rods, &[])
        .expect("valid rod")
        .limit;
    match DemSystem::new(
        config(fraction * lim, DVec3::ZERO, false),
        vec![material(beta)],
        rods,
        &[],
    ) {
        Ok(s) => Some(s),
        Err(dem_bonds::DemError::Overlap { .. }) => None,
        Err(e) => panic!("unexpected error {e}"),
    }
}

fn v3() -> impl Strategy<Value = DVec3> {
    (-1.0..1.0f64, -1.0..1.0f64, -1.0..1.0f64).prop_map(|(x, y, z)| DVec3::new(x, y, z))
}

fn unit_quat() -> impl Strategy<Value = DQuat> {
    (v3(), -3.1..3.1f64).prop_map(|(a, ang)| {
        let a = if a.length() < 1e-3 {
            DVec3::Z
        } else {
            a.normalize()
        };
        DQuat::from_axis_angle(a, ang)
    })
}

fn end_mass() -> EndMass {
    let m = validation::bonds::sphere_mass();
    EndMass {
        radius: RADIUS,
        mass: m,
        inertia: 0.4 * m * RADIUS * RADIUS,
    }
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 24, ..ProptestConfig::default() })]

    /// Internal forces sum to zero and internal torques + x × F sum to zero for random,
    /// deformed, damped rods (bond loads after random motion have built up history).
    #[test]
    fn internal_loads_conserve_momentum_and_angular_momentum(
        n in 2usize..12,
        bends in proptest::collection::vec((-0.7..0.7f64, -3.1..3.1f64), 12),
        beta in 0.0..0.5f64,
        vels in proptest::collection::vec((v3(), v3()), 12),
        steps in 1u64..60,
    ) {
        let rod = polyline_rod(n, &bends);
        let Some(mut sys) = system(&rod, beta, 0.9) else { return Ok(()) };
        for (id, (v, w)) in vels.iter().take(n).enumerate() {
            sys.set_velocity(id as u64, *v * 0.05, *w * 5e4).unwrap();
        }
        sys.advance(steps).unwrap();
        let s = sys.spheres();
        let f_scale = s.force.iter().map(|f| f.length()).fold(0.0, f64::max);
        let x_scale = s.position.iter().map(|x| x.length()).fold(0.0, f64::max);
        let t_scale = s.torque.iter().map(|t| t.length()).fold(0.0, f64::max);
        prop_assume!(f_scale > 0.0);
        let net_f: DVec3 = s.force.iter().copied().sum();
        let net_l: DVec3 = (0..n).map(|k| s.torque[k] + s.position[k].cross(s.force[k])).sum();
        let tol_f = 1e-13 * n as f64 * f_scale;
        let tol_l = 1e-13 * n as f64 * (x_scale * f_scale + t_scale);
        prop_assert!(net_f.length() <= tol_f, "net internal force {} > {tol_f} (scale {f_scale})", net_f.length());
        prop_assert!(net_l.length() <= tol_l, "net internal moment {} > {tol_l}", net_l.length());
    }

    /// The integrator conserves the linear and angular momentum of a free, tumbling, damped rod
    /// to round-off: each kick applies balanced internal loads (Σ F = 0, Σ (τ + x × F) = 0) and
    /// the drift `x += v Δt` leaves Σ m x × v unchanged.
    #[test]
    fn free_rod_conserves_momentum_and_angular_momentum(
        n in 2usize..12,
        bends in proptest::collection::vec((-0.7..0.7f64, -3.1..3.1f64), 12),
        beta in 0.0..0.5f64,
        vels in proptest::collection::vec((v3(), v3()), 12),
    ) {
        let rod = polyline_rod(n, &bends);
        let Some(mut sys) = system(&rod, beta, 0.9) else { return Ok(()) };
        for (id, (v, w)) in vels.iter().take(n).enumerate() {
            sys.set_velocity(id as u64, *v * 0.05, *w * 5e4).unwrap();
        }
        let moments = |s: &DemSystem| {
            let sp = s.spheres();
            let p: DVec3 = (0..sp.len()).map(|k| sp.mass[k] * sp.velocity[k]).sum();
            let l: DVec3 = (0..sp.len())
                .map(|k| sp.mass[k] * sp.position[k].cross(sp.velocity[k]) + sp.inertia[k] * sp.omega[k])
                .sum();
            let p_scale: f64 = (0..sp.len()).map(|k| sp.mass[k] * sp.velocity[k].length()).sum();
            let l_scale: f64 = (0..sp.len())
                .map(|k| sp.mass[k] * sp.position[k].length() * sp.velocity[k].length() + sp.inertia[k] * sp.omega[k].length())
                .sum();
            (p, l, p_scale, l_scale)
        };
        let (p0, l0, ps, ls) = moments(&sys);
        sys.advance(2000).unwrap();
        let (p1, l1, _, _) = moments(&sys);
        prop_assert!((p1 - p0).length() <= 1e-11 * ps, "momentum changed by {:e} (scale {ps:e})", (p1 - p0).length());
        prop_assert!((l1 - l0).length() <= 1e-10 * ls, "angular momentum changed by {:e} (scale {ls:e})", (l1 - l0).length());
    }

    /// Objectivity: a rigidly rotated and translated deformed bond (positions, velocities,
    /// spins and the stored incremental vectors) gives the rotated loads and history, with
    /// unchanged magnitudes.
    #[test]
    fn bond_law_is_objective(
        q in unit_quat(),
        shift in v3(),
        da in v3(), db in v3(),
        va in v3(), vb in v3(), wa in v3(), wb in v3(),
        shear in v3(), bend in v3(), twist in -1.0..1.0f64,
        tilt in v3(),
        dt_frac in 0.0..1.0f64,
    ) {
        let p = BondParams::new(&material(0.3), end_mass(), end_mass(), 2.0 * RADIUS);
        let a = BondEnd { position: DVec3::new(RADIUS, 0.0, 0.0) + da * 0.05 * RADIUS, velocity: va * 1e-2, omega: wa * 1e4 };
        let b = BondEnd { position: DVec3::new(-RADIUS, 0.0, 0.0) + db * 0.05 * RADIUS, velocity: vb * 1e-2, omega: wb * 1e4 };
        // Stored axis slightly off the current one (the bond turned since the last step).
        let axis = (DVec3::X + tilt * 0.02).normalize();
        let ortho = |v: DVec3| v - v.dot(axis) * axis;
        let f0 = p.k_normal * RADIUS * 1e-3;
        let state = BondState {
            shear_force: ortho(shear) * f0,
            bending_moment: ortho(bend) * f0 * RADIUS,
            twist_moment: twist * f0 * RADIUS,
            axis,
        };
        let dt = dt_frac * 1e-9;
        let mut s1 = state;
        let l1 = evaluate(&p, &mut s1, &a, &b, dt);
        let tr = |e: &BondEnd| BondEnd { position: q * e.position + shift * 1e-5, velocity: q * e.velocity, omega: q * e.omega };
        let mut s2 = state.rotated(q);
        let l2 = evaluate(&p, &mut s2, &tr(&a), &tr(&b), dt);
        let close = |x: DVec3, y: DVec3, scale: f64| (x - y).length() <= 1e-9 * scale;
        let fs = l1.force_a.length().max(f0);
        let ts = l1.torque_a.length().max(l1.torque_b.length()).max(f0 * RADIUS);
        prop_assert!(close(l2.force_a, q * l1.force_a, fs), "force {} vs rotated {}", l2.force_a, q * l1.force_a);
        prop_assert!(close(l2.torque_a, q * l1.torque_a, ts), "torque_a {} vs {}", l2.torque_a, q * l1.torque_a);
        prop_assert!(close(l2.torque_b, q * l1.torque_b, ts), "torque_b {} vs {}", l2.torque_b, q * l1.torque_b);
        prop_assert!(close(s2.shear_force, q * s1.shear_force, fs), "stored shear");
        prop_assert!(close(s2.bending_moment, q * s1.bending_moment, ts), "stored bending");
        prop_assert!((s2.twist_moment - s1.twist_moment).abs() <= 1e-9 * ts, "stored twist");
        for (x, y, sc) in [(l1.normal, l2.normal, fs), (l1.shear, l2.shear, fs), (l1.bending, l2.bending, ts), (l1.twist, l2.twist, ts)] {
            prop_assert!((x.length() - y.length()).abs() <= 1e-9 * sc, "channel magnitude {} vs {}", x.length(), y.length());
        }
    }

    /// A bond moving as a rigid body over one step (rotation about any axis, incl. spin about
    /// its own axis) carries its stored vectors with the rotation: magnitudes to third order and
    /// directions to second order in the step's rotation angle (without the spin correction the
    /// direction error would be first order for spin about the bond axis).
    #[test]
    fn rigid_motion_carries_the_history(
        omega_dir in v3(), rate in 1e3..1e6f64,
        shear in v3(), bend in v3(), twist in -1.0..1.0f64,
        q0 in unit_quat(),
    ) {
        prop_assume!(omega_dir.length() > 1e-3);
        let omega = omega_dir.normalize() * rate;
        let dt = 1e-9;
        let p = BondParams::new(&material(0.0), end_mass(), end_mass(), 2.0 * RADIUS);
        let n0 = q0 * DVec3::X;
        let ortho = |v: DVec3| v - v.dot(n0) * n0;
        let f0 = p.k_normal * RADIUS * 1e-3;
        let mut st = BondState { shear_force: ortho(shear) * f0, bending_moment: ortho(bend) * f0 * RADIUS, twist_moment: twist * f0 * RADIUS, axis: n0 };
        let before = st;
        // Midpoint rotation for the half-step velocities, end rotation for the positions.
        let rot = DQuat::from_scaled_axis(omega * dt);
        let half = DQuat::from_scaled_axis(omega * 0.5 * dt);
        let (xa, xb) = (n0 * RADIUS, -n0 * RADIUS);
        let a = BondEnd { position: rot * xa, velocity: omega.cross(half * xa), omega };
        let b = BondEnd { position: rot * xb, velocity: omega.cross(half * xb), omega };
        evaluate(&p, &mut st, &a, &b, dt);
        let angle = rate * dt;
        // The shear increment of a rigid motion is K_t l θ³/8 (the half-step lever arm
        // differs from the true one by l θ²/8 along the bond); the moments get none.
        let third = p.k_shear * 2.0 * RADIUS * angle.powi(3);
        for (now, was, scale, inc) in [
            (st.shear_force, before.shear_force, f0, third),
            (st.bending_moment, before.bending_moment, f0 * RADIUS, 0.0),
        ] {
            prop_assert!((now.length() - was.length()).abs() <= inc + 1e-12 * scale, "magnitude {} vs {}", now.length(), was.length());
            prop_assert!((now - rot * was).length() <= angle * angle * was.length() + inc + 1e-12 * scale,
                "direction: {} vs rigidly rotated {} (angle {angle})", now, rot * was);
        }
        prop_assert!((st.twist_moment - before.twist_moment).abs() <= 1e-12 * f0 * RADIUS, "twist changed");
    }
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 8, ..ProptestConfig::default() })]

    /// Without damping, kinetic + bond elastic energy is conserved over 1e4 steps, for a random
    /// smooth deformation (a few low bending, axial and twist modes) on top of a rigid rotation
    /// and translation. Velocity Verlet's energy error is bounded and oscillatory, O((ω Δt)²):
    /// at the production step Δt = 0.9 × the reported limit the physical energy of a short
    /// rod's axial mode swings by up to ~5 %, without drift. So: (a) at Δt = 0.9 × limit the
    /// shadow energy (`EnergyReport::shadow_total`) is conserved to 1e-3 and the mean physical
    /// energy of the last 1000 steps equals that of the first 1000 to 1e-3 (no drift); (b) at
    /// Δt = 0.1 × limit the physical energy itself stays within 1e-3 at every step.
    #[test]
    fn energy_is_conserved_without_damping(
        n in 5usize..16,
        bends in proptest::collection::vec((-0.4..0.4f64, -3.1..3.1f64), 16),
        modes in proptest::collection::vec(-1.0..1.0f64, 8),
        spin in v3(),
        drift in v3(),
    ) {
        let rod = polyline_rod(n, &bends);
        for fraction in [0.9, 0.1] {
            let Some(mut sys) = system(&rod, 0.0, fraction) else { return Ok(()) };
            let len = 2.0 * RADIUS * (n - 1) as f64;
            let com: DVec3 = sys.spheres().position.iter().copied().sum::<DVec3>() / n as f64;
            let omega_rigid = spin * 2e4; // up to ~0.3 rad over the run at 0.9 x
            for k in 0..n {
                let x = sys.spheres().position[k];
                let s = (k as f64) / (n - 1) as f64;
                let shape = |j: f64| (std::f64::consts::PI * j * s).sin();
                let dshape = |j: f64| std::f64::consts::PI * j / len * (std::f64::consts::PI * j * s).cos();
                let v = DVec3::new(
                    0.02 * (modes[0] * shape(1.0) + modes[1] * shape(2.0)),
                    0.05 * (modes[2] * shape(1.0) + modes[3] * shape(2.0)),
                    0.05 * (modes[4] * shape(1.0) + modes[5] * shape(1.5)),
                );
                let w = DVec3::new(
                    2e3 * (modes[6] * shape(1.0) + modes[7] * shape(2.0)),
                    -0.05 * (modes[4] * dshape(1.0) + modes[5] * dshape(1.5)),
                    0.05 * (modes[2] * dshape(1.0) + modes[3] * dshape(2.0)),
                );
                sys.set_velocity(k as u64, v + drift * 0.01 + omega_rigid.cross(x - com), w + omega_rigid).unwrap();
            }
            let phys = |s: &DemSystem| { let r = s.energy(); r.kinetic() + r.bond_elastic };
            let shadow = |s: &DemSystem| { let r = s.energy(); r.kinetic() + r.bond_elastic - r.verlet_correction };
            let (e0, s0) = (phys(&sys), shadow(&sys));
            let (mut worst_phys, mut worst_shadow): (f64, f64) = (0.0, 0.0);
            let (mut first, mut last) = (0.0, 0.0);
            for step in 0..10_000 {
                sys.step().unwrap();
                let e = phys(&sys);
                worst_phys = worst_phys.max((e - e0).abs() / e0);
                worst_shadow = worst_shadow.max((shadow(&sys) - s0).abs() / s0);
                if step < 1000 { first += e; }
                if step >= 9000 { last += e; }
            }
            let drift_rel = (last - first).abs() / first;
            if fraction > 0.5 {
                prop_assert!(worst_shadow <= 1e-3, "dt = {fraction} x limit: shadow energy error {worst_shadow:e} > 1e-3");
                prop_assert!(drift_rel <= 1e-3, "dt = {fraction} x limit: energy drift {drift_rel:e} > 1e-3 (max swing {worst_phys:e})");
            } else {
                prop_assert!(worst_phys <= 1e-3, "dt = {fraction} x limit: relative energy error {worst_phys:e} > 1e-3");
            }
        }
    }

    /// Permuting the sphere storage gives the same trajectory by id, bitwise.
    #[test]
    fn storage_order_does_not_change_the_trajectory(
        n in 3usize..14,
        bends in proptest::collection::vec((-0.7..0.7f64, -3.1..3.1f64), 14),
        vels in proptest::collection::vec((v3(), v3()), 14),
        keys in proptest::collection::vec(0u64..1_000_000, 14),
        beta in 0.0..0.5f64,
    ) {
        let rod = polyline_rod(n, &bends);
        let Some(mut a) = system(&rod, beta, 0.9) else { return Ok(()) };
        for (id, (v, w)) in vels.iter().take(n).enumerate() {
            a.set_velocity(id as u64, *v * 0.05, *w * 5e4).unwrap();
        }
        let mut b = a.clone();
        let mut order: Vec<usize> = (0..n).collect();
        order.sort_by_key(|&k| (keys[k], k));
        b.reorder(&order).unwrap();
        a.advance(300).unwrap();
        b.advance(300).unwrap();
        for id in 0..n as u64 {
            let (ia, ib) = (a.index_of(id).unwrap(), b.index_of(id).unwrap());
            let (sa, sb) = (a.spheres(), b.spheres());
            for (what, x, y) in [
                ("position", sa.position[ia], sb.position[ib]),
                ("velocity", sa.velocity[ia], sb.velocity[ib]),
                ("omega", sa.omega[ia], sb.omega[ib]),
            ] {
                prop_assert!(x.to_array().map(f64::to_bits) == y.to_array().map(f64::to_bits), "sphere {id} {what}: {x} vs {y}");
            }
        }
    }
}
