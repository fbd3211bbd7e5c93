//! Issue #11: with contacts off the Rayleigh criterion (a contact criterion) does not limit
//! the step; only the bond criteria do. With contacts on it still does.

use dem_bonds::{Criterion, DemError, DemSystem, estimate_time_step, estimate_time_step_with};
use glam::DVec3;
use validation::bonds::{config, material, straight_rod};

#[test]
fn rayleigh_limits_the_step_only_with_contacts_on() {
    // A contact material 1e4 times stiffer than the bonds: Rayleigh is the smallest limit.
    let mut mat = material(0.0);
    mat.contact.youngs_modulus *= 1e4;
    let rods = [straight_rod(4, false)];
    let on = estimate_time_step(&[mat], &rods, &[]).expect("valid specs");
    let off = estimate_time_step_with(&[mat], &rods, &[], false).expect("valid specs");
    assert_eq!(
        on.limiting,
        Criterion::Rayleigh,
        "with contacts the stiff contact material limits (limits: {:?})",
        on.criteria
    );
    assert_ne!(
        off.limiting,
        Criterion::Rayleigh,
        "without contacts a bond criterion limits (limits: {:?})",
        off.criteria
    );
    assert_eq!(
        off.limit_of(Criterion::Rayleigh),
        f64::INFINITY,
        "Rayleigh without contacts: expected unlimited"
    );
    assert!(
        off.limit > 10.0 * on.limit,
        "bond limit {:e} s vs Rayleigh {:e} s: expected the bond one > 10× larger here",
        off.limit,
        on.limit
    );
    // A step between the two: accepted without contacts (config() has contacts off) ...
    let dt = 0.5 * off.limit;
    let sys = DemSystem::new(config(dt, DVec3::ZERO, false), vec![mat], &rods, &[])
        .unwrap_or_else(|e| panic!("dt = {dt:e} s below every bond limit refused: {e}"));
    assert_eq!(
        sys.stable_dt().limit,
        off.limit,
        "the built system's report vs estimate_time_step_with(contacts off)"
    );
    // ... and refused with them, naming Rayleigh.
    let mut cfg = config(dt, DVec3::ZERO, false);
    cfg.contacts = true;
    match DemSystem::new(cfg, vec![mat], &rods, &[]) {
        Err(DemError::TimeStepTooLarge { criterion, .. }) => {
            assert_eq!(criterion, Criterion::Rayleigh, "criterion named")
        }
        other => panic!("expected TimeStepTooLarge (Rayleigh) with contacts on, got {other:?}"),
    }
}
