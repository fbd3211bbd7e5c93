//! A flow rate held through a periodic channel (a syringe pump with periodic ends): the
//! driving body force is adjusted every step until the flow rate equals the target, in a
//! straight duct and in a duct half blocked by a post, where the drive must rise.

use coupling_scheduler::FluidSide;
use coupling_scheduler::adapters::FluidIbSide;
use fluid_ib::{BoundaryConditions, FluidProperties, FluidSolver, Grid, Numerics};
use geometry::{FreeSide, Geometry, Shape, Wall};
use glam::DVec3;

/// Runs a periodic-x duct 8 × 8 µm (16 cells across) of water for `steps` steps of 2e-5 s with
/// the flow rate held at `q`; returns (final flow rate, final body acceleration).
fn held(q: f64, post: bool, steps: usize) -> (f64, f64) {
    let h = 0.5e-6;
    let grid = Grid::new(DVec3::ZERO, [16, 16, 16], h).unwrap();
    let mut b = FluidSolver::builder()
        .grid(grid)
        .fluid(FluidProperties::new(1000.0, 1e-6))
        .boundary_conditions(BoundaryConditions::walls().periodic(0))
        .numerics(Numerics::default());
    let walls = Geometry {
        walls: vec![Wall::new(
            "post",
            Shape::Cylinder {
                start: DVec3::new(4e-6, 4e-6, -1e-6),
                end: DVec3::new(4e-6, 4e-6, 9e-6),
                radius: 2e-6,
                free: FreeSide::Outside,
            },
        )],
    };
    if post {
        b = b.walls(walls.clone());
    }
    let solver = b.build().unwrap();
    let mut f = FluidIbSide::new(solver, post.then_some(walls));
    f.hold_flow_rate(0, q).unwrap();
    for _ in 0..steps {
        f.advance(2e-5, &[]).unwrap();
    }
    let s = f.solver();
    (s.flow_rate(0, 4e-6).unwrap(), s.fluid().body_acceleration.x)
}

#[test]
fn flow_rate_is_held_in_a_periodic_duct_and_the_drive_rises_behind_a_post() {
    let q = 3e-14; // ≈ 0.5 mm/s mean over 8 × 8 µm
    let (q0, g0) = held(q, false, 40);
    let e0 = (q0 - q).abs() / q;
    assert!(
        e0 < 1e-3,
        "straight duct: flow rate reference {q:e}, measured {q0:e}, error {e0:.2e}, tolerance 1e-3"
    );
    let (q1, g1) = held(q, true, 40);
    let e1 = (q1 - q).abs() / q;
    assert!(
        e1 < 1e-3,
        "duct with a post: flow rate reference {q:e}, measured {q1:e}, error {e1:.2e}, tolerance 1e-3"
    );
    assert!(
        g1 > 1.5 * g0,
        "the post blocks half the duct: drive with it {g1:e} m/s2 should exceed 1.5 x the free drive {g0:e}"
    );
}
