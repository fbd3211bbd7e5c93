//! Momentum bookkeeping (issue: "each coupling step the force the fluid receives is minus the
//! force on the spheres"): loads reach the DEM by sphere id whatever the DEM's storage order
//! (it re-sorts at neighbour-list rebuilds), and the total held force on the spheres equals the
//! total the fluid reported (minus the buoyancy correction) to round-off.

mod common;

use coupling_scheduler::adapters::DemSide;
use coupling_scheduler::{
    Coupler, CouplerConfig, FluidSide, FluidStep, Load, ResistanceModel, Scheme, SideError,
    SphereState,
};
use glam::DVec3;
use proptest::prelude::*;

/// A fluid that returns prescribed loads, keyed by sphere id.
struct Prescribed {
    by_id: Vec<Load>,
    loads: Vec<Load>,
    time: f64,
}

impl FluidSide for Prescribed {
    fn advance(&mut self, dt: f64, spheres: &[SphereState]) -> Result<(), SideError> {
        self.loads = spheres.iter().map(|s| self.by_id[s.id as usize]).collect();
        self.time += dt;
        Ok(())
    }
    fn loads(&self) -> &[Load] {
        &self.loads
    }
    fn stable_dt(&self, _s: &[SphereState]) -> f64 {
        f64::INFINITY
    }
    fn density(&self) -> f64 {
        1000.0
    }
    fn viscosity(&self) -> f64 {
        1e-3
    }
    fn time(&self) -> f64 {
        self.time
    }
    fn velocity_at(&self, _x: DVec3) -> DVec3 {
        DVec3::ZERO
    }
    fn wall_distance(&self, _x: DVec3) -> f64 {
        f64::INFINITY
    }
    fn add_momentum(&mut self, _f: DVec3) {}
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 24, rng_seed: proptest::test_runner::RngSeed::Fixed(0x5eed_c0de), ..ProptestConfig::default() })]

    #[test]
    fn loads_reach_spheres_by_id_and_sum_to_the_fluids(
        seeds in proptest::collection::vec(-1.0f64..1.0, 6 * 23),
        large in any::<bool>(),
    ) {
        let a = 1e-6;
        // Two rods across each other's path and three free spheres: contacts on, so the DEM
        // sorts its storage into cell order (not id order).
        let rods = [
            common::rod(DVec3::new(12e-6, 2e-6, 2e-6), DVec3::new(-1.0, 0.2, 0.1), 10, a),
            common::rod(DVec3::new(2e-6, 9e-6, 5e-6), DVec3::new(1.0, -0.1, 0.3), 10, a),
        ];
        let free = [
            common::free(DVec3::new(15e-6, 15e-6, 15e-6), a, DVec3::ZERO),
            common::free(DVec3::new(3e-6, 15e-6, 3e-6), a, DVec3::ZERO),
            common::free(DVec3::new(15e-6, 3e-6, 12e-6), a, DVec3::ZERO),
        ];
        let g = DVec3::new(0.0, 0.0, -9.81);
        let sys = common::dem(
            (DVec3::splat(-20e-6), DVec3::splat(40e-6)), g,
            vec![common::material(1e8, 1500.0)], &rods, &free, true, 0.5,
        );
        let n = sys.spheres().len();
        prop_assert_eq!(n, 23);
        let scale = 1e-12;
        let by_id: Vec<Load> = (0..n).map(|k| Load {
            force: DVec3::new(seeds[6 * k], seeds[6 * k + 1], seeds[6 * k + 2]) * scale,
            torque: DVec3::new(seeds[6 * k + 3], seeds[6 * k + 4], seeds[6 * k + 5]) * scale * a,
        }).collect();
        let dt = sys.dt();
        let fluid = Prescribed { by_id: by_id.clone(), loads: Vec::new(), time: 0.0 };
        let scheme = if large {
            Scheme::LargeInterval { resistance: ResistanceModel::Stokes }
        } else {
            Scheme::Strict { accept_violation: true }
        };
        let config = CouplerConfig { scheme, fluid_step: FluidStep::Fixed { dt: 3.0 * dt }, lubrication: None };
        let mut c = Coupler::new(fluid, DemSide::new(sys), config).unwrap();
        for _ in 0..2 {
            let before: Vec<SphereState> = c.spheres().to_vec();
            c.step().unwrap();
            let s = c.particles().system().spheres();
            let order_is_ids = s.id.iter().enumerate().all(|(k, &id)| id as usize == k);
            let lin = c.last_loads();
            let mut held_spheres = DVec3::ZERO;
            let mut fluid_total = DVec3::ZERO;
            let mut buoyancy = DVec3::ZERO;
            for k in 0..n {
                let id = s.id[k] as usize;
                let l = &lin[id];
                let vol = 4.0 / 3.0 * std::f64::consts::PI * s.radius[k].powi(3);
                // What the DEM holds for this slot, at the velocity the fluid saw.
                let applied = s.external_force[k] - l.resistance.translational * before[id].velocity;
                let want = by_id[id].force - 1000.0 * vol * g;
                prop_assert!((applied - want).length() <= 1e-12 * want.length().max(scale),
                    "slot {} id {}: force reference {}, measured {}, tolerance 1e-12 rel", k, id, want, applied);
                let torque = s.external_torque[k] - l.resistance.rotational * before[id].omega;
                prop_assert!((torque - by_id[id].torque).length() <= 1e-12 * scale * a,
                    "slot {} id {}: torque reference {}, measured {}", k, id, by_id[id].torque, torque);
                held_spheres += applied;
                fluid_total += by_id[id].force;
                buoyancy += 1000.0 * vol * g;
            }
            let residual = (held_spheres - (fluid_total - buoyancy)).length();
            prop_assert!(residual <= 1e-12 * fluid_total.length().max(scale),
                "sum of held forces on the spheres {} vs the fluid's {} minus buoyancy {}: residual {:e}",
                held_spheres, fluid_total, buoyancy, residual);
            let _ = order_is_ids;
        }
        // The storage really was re-sorted (otherwise the id mapping was not exercised).
        let s = c.particles().system().spheres();
        prop_assert!(s.id.iter().enumerate().any(|(k, &id)| id as usize != k),
            "the DEM storage stayed in id order: the test would not exercise the mapping");
    }
}
