//! Checkpoint and restart of the DEM system ([`DemSystem::snapshot`] / [`DemSystem::restore`]):
//! a run interrupted at step k, saved, serialised to bytes, read back and restored into a freshly
//! built system continues bitwise like the uninterrupted run; restoring a perturbed history is
//! not bitwise equal (the comparison is sensitive); a snapshot of another system is refused.

use dem_bonds::{
    DemConfig, DemError, DemSnapshot, DemSystem, RodMaterial, RodSpec, estimate_time_step,
};
use geometry::{FreeSide, Geometry, Shape, Wall};
use glam::{DMat3, DVec3};
use validation::bonds::rod_spec;

const R: f64 = 1e-3;
/// Steps of the whole run.
const N: u64 = 2400;
/// Step of the checkpoint.
const K: u64 = 1500;

/// Rod material with friction and rolling friction (tangential histories are non-zero).
fn material() -> RodMaterial {
    validation::cross::x5_determinism::material()
}

/// Two crossed layers of 12 spinning rods of 20 spheres on the floor of a box, falling under
/// gravity: rods hit rods (the spin), the floor and the box's sides; the Verlet list is rebuilt
/// every ~100 steps.
fn pile(mat: RodMaterial, layers: usize) -> DemSystem {
    let per_layer = 12;
    let n = 20;
    let span = 2.0 * R * (n - 1) as f64;
    let mut rods = Vec::new();
    for l in 0..layers {
        let z = R + l as f64 * 2.05 * R;
        for k in 0..per_layer {
            let across = -0.5 * span + (k as f64 + 0.5) * span / per_layer as f64;
            let (start, dir) = if l % 2 == 0 {
                (DVec3::new(-0.5 * span, across, z), DVec3::X)
            } else {
                (DVec3::new(across, -0.5 * span, z), DVec3::Y)
            };
            rods.push(RodSpec {
                angular_velocity: DVec3::new(0.0, 0.0, if k % 2 == 0 { 3.0 } else { -3.0 }),
                ..rod_spec(R, start, dir, n, DVec3::new(0.02, 0.0, -0.2), vec![])
            });
        }
    }
    let report = estimate_time_step(&[mat], &rods, &[]).unwrap();
    // The box is barely wider than the rods: spinning rods hit its sides.
    let half = 0.5 * span + 1.2 * R;
    let config = DemConfig {
        domain_min: DVec3::new(-half, -half, -0.001),
        domain_max: DVec3::new(half, half, 0.1),
        gravity: DVec3::new(0.0, 0.0, -9.81),
        dt: 0.9 * report.limit,
        allow_unstable_dt: false,
        pair_history: Default::default(),
        skin: 0.4 * R,
        walls: Geometry {
            walls: vec![Wall::new(
                "box",
                Shape::Box {
                    min: DVec3::new(-half, -half, -1e-9),
                    max: DVec3::new(half, half, 0.1),
                    free: FreeSide::Inside,
                },
            )],
        },
        wall_material: mat.contact,
        contacts: true,
        max_speed: None,
    };
    let mut sys = DemSystem::new(config, vec![mat], &rods, &[]).unwrap();
    // An implicit drag (anisotropic on every 7th sphere) and an external load, as a coupler
    // sets them: their per-sphere arrays are part of the state.
    let ns = sys.spheres().len();
    let cv: Vec<f64> = (0..ns).map(|k| 1e-5 * (1 + k % 3) as f64).collect();
    let cw: Vec<f64> = (0..ns).map(|k| 1e-12 * (1 + k % 2) as f64).collect();
    let aniso: Vec<DMat3> = (0..ns)
        .map(|k| {
            let id = sys.spheres().id[k];
            if id % 7 == 0 {
                DMat3::from_diagonal(DVec3::new(2e-5, 0.0, 1e-5))
            } else {
                DMat3::ZERO
            }
        })
        .collect();
    sys.set_external_drag_tensor(&cv, &aniso, &cw).unwrap();
    set_loads(&mut sys, 1.0);
    sys
}

/// External loads by id (a small lift, scaled by `scale`), in the current storage order.
fn set_loads(sys: &mut DemSystem, scale: f64) {
    let f: Vec<DVec3> = sys
        .spheres()
        .id
        .iter()
        .map(|&id| DVec3::new(0.0, 1e-6 * (id % 5) as f64, 2e-5) * scale)
        .collect();
    let t: Vec<DVec3> = sys
        .spheres()
        .id
        .iter()
        .map(|&id| DVec3::new(1e-10 * (id % 3) as f64, 0.0, 0.0) * scale)
        .collect();
    sys.set_external_loads(&f, &t).unwrap();
}

/// Runs `steps` steps; returns the number of neighbour-list rebuilds and the largest pair and
/// wall contact counts.
fn run(sys: &mut DemSystem, steps: u64) -> (usize, usize, usize) {
    let (mut rebuilds, mut pairs, mut walls) = (0, 0, 0);
    for _ in 0..steps {
        let st = sys.step().unwrap().contacts.unwrap();
        rebuilds += st.rebuilt as usize;
        pairs = pairs.max(st.pair_contacts);
        walls = walls.max(st.wall_contacts);
    }
    (rebuilds, pairs, walls)
}

fn bits3(v: DVec3) -> [u64; 3] {
    v.to_array().map(f64::to_bits)
}

/// Number of spheres (by id) whose position, velocity, angular velocity, orientation or force
/// differ bitwise between `a` and `b`; prints the first difference.
fn differing(a: &DemSystem, b: &DemSystem) -> usize {
    let (sa, sb) = (a.spheres(), b.spheres());
    assert_eq!(sa.len(), sb.len());
    let mut bad = 0;
    for id in 0..sa.len() as u64 {
        let (i, j) = (a.index_of(id).unwrap(), b.index_of(id).unwrap());
        let same = bits3(sa.position[i]) == bits3(sb.position[j])
            && bits3(sa.velocity[i]) == bits3(sb.velocity[j])
            && bits3(sa.omega[i]) == bits3(sb.omega[j])
            && bits3(sa.force[i]) == bits3(sb.force[j])
            && sa.orientation[i].to_array().map(f64::to_bits)
                == sb.orientation[j].to_array().map(f64::to_bits);
        if !same {
            if bad == 0 {
                println!(
                    "first difference, sphere {id}: reference x {} v {} w {}; measured x {} v {} \
                     w {} (|dx| {:e}, tolerance 0 bits)",
                    sa.position[i],
                    sa.velocity[i],
                    sa.omega[i],
                    sb.position[j],
                    sb.velocity[j],
                    sb.omega[j],
                    (sa.position[i] - sb.position[j]).length()
                );
            }
            bad += 1;
        }
    }
    bad
}

/// The run from step K on, from `snap` restored into a freshly built system.
fn continue_from(snap: &DemSnapshot) -> DemSystem {
    let mut b = pile(material(), 2);
    b.restore(snap).unwrap();
    set_loads(&mut b, 2.0);
    run(&mut b, N - K);
    b
}

/// The snapshot at step K, after a storage reorder (the snapshot's order is not the slot order).
fn checkpoint() -> (DemSnapshot, usize, usize, usize) {
    let mut a = pile(material(), 2);
    let (rebuilds, pairs, walls) = run(&mut a, K);
    let order: Vec<usize> = (0..a.spheres().len()).rev().collect();
    a.reorder(&order).unwrap();
    (a.snapshot(), rebuilds, pairs, walls)
}

/// The uninterrupted run (loads changed at step K as in the restarted one).
fn reference() -> (DemSystem, usize) {
    let mut r = pile(material(), 2);
    run(&mut r, K);
    set_loads(&mut r, 2.0);
    let (rebuilds_after, _, _) = run(&mut r, N - K);
    (r, rebuilds_after)
}

#[test]
fn restart_from_a_serialised_snapshot_is_bitwise_identical() {
    assert!(material().contact.friction > 0.0 && material().contact.rolling_friction > 0.0);
    let (snap, rebuilds_before, pairs, walls) = checkpoint();
    let bytes = postcard::to_stdvec(&snap).unwrap();
    let back: DemSnapshot = postcard::from_bytes(&bytes).unwrap();
    println!(
        "snapshot: {} spheres, {} bonds, {} pair and {} wall histories, {} bytes",
        snap.spheres.len(),
        snap.bonds.len(),
        snap.contacts.as_ref().unwrap().pairs.len(),
        snap.contacts.as_ref().unwrap().walls.len(),
        bytes.len()
    );
    assert!(
        back == snap,
        "the snapshot does not round-trip through bytes"
    );
    // The state at the checkpoint is rich enough that a missing piece would show.
    let c = snap.contacts.as_ref().unwrap();
    println!(
        "before the checkpoint: {rebuilds_before} rebuilds, up to {pairs} pair and {walls} wall \
         contacts"
    );
    assert!(
        rebuilds_before >= 2,
        "rebuilds before K: {rebuilds_before}, want >= 2"
    );
    assert!(
        pairs > 10 && walls > 10,
        "contacts: {pairs} pairs, {walls} walls; want > 10 each"
    );
    assert!(
        c.pairs.len() > 10 && c.walls.len() > 10,
        "non-zero histories at the checkpoint: {} pairs, {} walls; want > 10 each",
        c.pairs.len(),
        c.walls.len()
    );
    let bent = snap
        .bonds
        .iter()
        .filter(|b| b.state.shear_force != DVec3::ZERO && b.state.bending_moment != DVec3::ZERO)
        .count();
    assert!(
        bent > 10,
        "bonds with shear and bending history: {bent}, want > 10"
    );

    let (r, rebuilds_after) = reference();
    println!("after the checkpoint: {rebuilds_after} rebuilds in the reference run");
    assert!(
        rebuilds_after >= 2,
        "rebuilds after K: {rebuilds_after}, want >= 2"
    );
    let b = continue_from(&back);
    assert_eq!(b.step_count(), N);
    assert_eq!(
        b.time().to_bits(),
        r.time().to_bits(),
        "time {} vs {}",
        r.time(),
        b.time()
    );
    let bad = differing(&r, &b);
    assert_eq!(
        bad, 0,
        "{bad} spheres differ from the uninterrupted run (tolerance 0)"
    );
    let (er, eb) = (r.energy(), b.energy());
    for (name, x, y) in [
        ("translational", er.translational, eb.translational),
        ("rotational", er.rotational, eb.rotational),
        ("bond_elastic", er.bond_elastic, eb.bond_elastic),
        ("gravitational", er.gravitational, eb.gravitational),
    ] {
        assert_eq!(
            x.to_bits(),
            y.to_bits(),
            "energy {name}: reference {x:e}, measured {y:e}, tolerance 0 bits"
        );
    }
    for (x, y) in r.bonds().iter().zip(b.bonds()) {
        assert!(x.state == y.state, "bond {:?}: history differs", x.ids());
    }
    assert_eq!(r.contact_stats(), b.contact_stats());
}

/// Negative controls: restoring without the pair histories, without the wall histories, or with
/// the bond histories zeroed is not bitwise equal to the uninterrupted run.
#[test]
fn restart_without_a_history_differs() {
    let (snap, ..) = checkpoint();
    let (r, _) = reference();
    let mut no_pairs = snap.clone();
    no_pairs.contacts.as_mut().unwrap().pairs.clear();
    let mut no_walls = snap.clone();
    no_walls.contacts.as_mut().unwrap().walls.clear();
    let mut no_bonds = snap.clone();
    for b in &mut no_bonds.bonds {
        b.state.shear_force = DVec3::ZERO;
        b.state.bending_moment = DVec3::ZERO;
        b.state.twist_moment = 0.0;
    }
    for (name, s) in [
        ("pair histories dropped", no_pairs),
        ("wall histories dropped", no_walls),
        ("bond histories zeroed", no_bonds),
    ] {
        let bad = differing(&r, &continue_from(&s));
        println!("{name}: {bad} spheres differ (want > 0)");
        assert!(
            bad > 0,
            "{name}: restart still bitwise equal, the comparison is not sensitive"
        );
    }
}

/// A snapshot of another system is refused with an error naming what differs; the target is
/// left unchanged.
#[test]
fn snapshot_of_another_system_is_refused() {
    let mut a = pile(material(), 2);
    run(&mut a, 20);
    let snap = a.snapshot();
    let mut other_mat = material();
    other_mat.contact.friction = 0.3;
    let mut b = pile(other_mat, 2);
    let before = b.snapshot();
    let e = b.restore(&snap).unwrap_err();
    println!("{e}");
    assert!(
        matches!(&e, DemError::InvalidInput { field, .. } if field == "snapshot.config.wall_material"),
        "{e}"
    );
    assert!(
        b.snapshot() == before,
        "a refused restore changed the system"
    );
    // Same config, other material table.
    let mut s2 = snap.clone();
    s2.materials[0].bond_damping = 0.2;
    let e = pile(material(), 2).restore(&s2).unwrap_err();
    println!("{e}");
    assert!(
        matches!(&e, DemError::InvalidInput { field, .. } if field == "snapshot.materials[0]"),
        "{e}"
    );
    // One layer fewer: other sphere count.
    let mut c = pile(material(), 1);
    let e = c.restore(&snap).unwrap_err();
    println!("{e}");
    assert!(
        matches!(&e, DemError::InvalidInput { field, .. } if field == "snapshot.spheres.len()"),
        "{e}"
    );
    // A changed radius.
    let mut s3 = snap.clone();
    s3.spheres[5].radius *= 1.0 + 1e-15;
    let e = pile(material(), 2).restore(&s3).unwrap_err();
    println!("{e}");
    assert!(
        matches!(&e, DemError::InvalidInput { field, .. } if field.ends_with("radius")),
        "{e}"
    );
    // A bond between other spheres.
    let mut s4 = snap.clone();
    s4.bonds[3].ids.1 += 1;
    let e = pile(material(), 2).restore(&s4).unwrap_err();
    println!("{e}");
    assert!(
        matches!(&e, DemError::InvalidInput { field, .. } if field == "snapshot.bonds[3].ids"),
        "{e}"
    );
}
