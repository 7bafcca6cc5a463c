//! Oracles: parallel ≡ serial bit for bit.
//!
//! Parallel force loops give results bit-equal to the serial ones (docs/design.md: each loop writes
//! one slot per element/pair, gathered per node/particle in a fixed order). Pins it on a FEM
//! scene (tets), a bonded DEM scene with contacts, friction and rotation, and with more threads
//! than the machine has cores.

use demfem::scene::{build::build, Scene};
use demfem::step::Stepper;
use demfem::World;
use std::path::Path;

fn world(path: &str, parallel: bool) -> World {
    let mut scene = Scene::load(Path::new(path)).expect("scene loads");
    scene.solver.parallel = parallel;
    build(&scene).expect("scene builds").0
}

fn bits(v: &[nalgebra::Vector3<f64>]) -> Vec<u64> {
    v.iter()
        .flat_map(|x| x.iter().map(|c| c.to_bits()).collect::<Vec<_>>())
        .collect()
}

fn run(path: &str, parallel: bool, threads: usize, h: f64) -> World {
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(threads)
        .build()
        .expect("pool");
    pool.install(|| {
        let mut w = world(path, parallel);
        Stepper::new().advance(&mut w, h).expect("runs");
        w
    })
}

fn assert_same(a: &World, b: &World) {
    if let (Some(fa), Some(fb)) = (&a.fem, &b.fem) {
        assert_eq!(bits(&fa.u), bits(&fb.u), "FEM displacements differ");
        assert_eq!(bits(&fa.v), bits(&fb.v), "FEM velocities differ");
    }
    if let (Some(da), Some(db)) = (&a.dem, &b.dem) {
        assert_eq!(bits(&da.x), bits(&db.x), "DEM positions differ");
        assert_eq!(bits(&da.v), bits(&db.v), "DEM velocities differ");
        assert_eq!(bits(&da.w), bits(&db.w), "DEM angular velocities differ");
    }
    let (oa, ob) = (a.outputs(), b.outputs());
    for ((n, x), (_, y)) in oa.iter().zip(&ob) {
        assert_eq!(x.to_bits(), y.to_bits(), "output {n} differs: {x} vs {y}");
    }
}

#[test]
fn parallel_equals_serial_fem_tets() {
    let p = "examples/scenes/verify/box_pulse.toml";
    let serial = run(p, false, 1, 4e-4);
    assert!(
        serial
            .fem
            .as_ref()
            .unwrap()
            .u
            .iter()
            .any(|u| u.norm() > 0.0),
        "the load moved nothing"
    );
    assert_same(&serial, &run(p, true, 2, 4e-4));
    assert_same(&serial, &run(p, true, 5, 4e-4));
}

#[test]
fn parallel_equals_serial_bonded_dem() {
    let p = "examples/scenes/verify/lattice_wave.toml";
    let serial = run(p, false, 1, 1e-4);
    assert!(
        serial
            .dem
            .as_ref()
            .unwrap()
            .v
            .iter()
            .any(|v| v.norm() > 0.0),
        "the load moved nothing"
    );
    assert_same(&serial, &run(p, true, 2, 1e-4));
    assert_same(&serial, &run(p, true, 7, 1e-4));
}

/// The granular periodic fcc packing (864 spheres, 5184 contacts: more than one chunk of the
/// energy sums), stirred with deterministic velocities so that dashpots and friction act; the
/// serial pass (forces straight into f/t) against the parallel one (slots and gather).
#[test]
fn parallel_equals_serial_granular_contacts() {
    let text = demfem::bench::granular_fcc(6);
    let go = |parallel: bool, threads: usize| {
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build()
            .expect("pool");
        pool.install(|| {
            let mut sc = demfem::bench::parse(&text);
            sc.solver.parallel = parallel;
            let (mut w, _) = build(&sc).expect("builds");
            let d = w.dem.as_mut().unwrap();
            for (i, v) in d.v.iter_mut().enumerate() {
                let s = (i as f64 * 0.7).sin();
                *v = nalgebra::Vector3::new(s, (i as f64 * 1.3).cos(), s * s - 0.5) * 2.0;
            }
            // The stirred kinetic energy is the input of the energy account.
            demfem::step::prime(&mut w);
            Stepper::new().advance(&mut w, 2e-4).expect("runs");
            w
        })
    };
    let serial = go(false, 1);
    let d = serial.dem.as_ref().unwrap();
    assert!(
        d.pairs.len() > 4096 && d.touching() > 0,
        "contacts: {}",
        d.touching()
    );
    let e = &serial.energy;
    assert!(
        e.friction > 0.0 && e.damping > 0.0,
        "friction {} J, damping {} J",
        e.friction,
        e.damping
    );
    assert_same(&serial, &go(true, 2));
    assert_same(&serial, &go(true, 3));
}
