//! Issue 22.4: the fragment metrics see every moving piece, a body torn off its supports
//! included (`metrics::world_pieces`: nodes and particles joined over intact elements, bonds
//! and bridge ties).

use demfem::scene::{build, Scene};
use demfem::step::{prime, Stepper};
use demfem::world::World;
use std::path::Path;

fn out(w: &World, name: &str) -> f64 {
    w.outputs()
        .iter()
        .find(|(n, _)| n == name)
        .unwrap_or_else(|| panic!("no output {name}"))
        .1
}

/// A free concrete slab (2D plane strain, 1 m × 0.1 m, 1 m out of plane, no support) under a
/// uniform triangular pressure of 1 MPa for 1 ms on its top: impulse I = ½ p t_d A = 500 N·s
/// on M = 240 kg. The pulse is 30 thickness transits long (h/c ≈ 33 µs), so the slab leaves as
/// a whole with little vibration: one piece, its centre-of-mass speed I/M.
const FREE_SLAB: &str = r#"
[scene]
name = "free_slab"
dimension = 2
thickness = 1.0
plane = "strain"
end_time = 1.5e-3
output_interval = 5e-5

[[material]]
name = "concrete"
density = 2400.0
young = 30e9
poisson = 0.2

[[body]]
name = "slab"
material = "concrete"
method = "fem"
mesh = { generator = "rectangle", origin = [0.0, 0.0], size = [1.0, 0.1], cells = [20, 4] }

[[zone]]
name = "top"
body = "slab"
faces = { above = 0.1 }
history = { triangle = { peak = 1e6, duration = 1e-3 } }
"#;

#[test]
fn a_free_slab_under_a_uniform_impulse_leaves_at_i_over_m() {
    let sc = Scene::parse(FREE_SLAB, Path::new("free_slab.toml")).expect("scene parses");
    let (mut w, _) = build::build(&sc).expect("scene builds");
    prime(&mut w);
    // At rest: no piece moves, nothing is ejected (a free body is not debris by itself).
    assert_eq!(out(&w, "fragments.ejectedMass"), 0.0);
    assert_eq!(out(&w, "fragments.maxSpeed"), 0.0);
    let mut st = Stepper::new();
    for _ in 0..30 {
        st.advance(&mut w, 5e-5).expect("runs");
    }
    let mass: f64 = w.fem.as_ref().unwrap().mass.iter().sum();
    let impulse = 0.5 * 1e6 * 1e-3 * 1.0 * 1.0;
    let v = impulse / mass;
    let speed = out(&w, "fragments.maxSpeed");
    let ejected = out(&w, "fragments.ejectedMass");
    let ke = out(&w, "fragments.kineticEnergy");
    println!(
        "free slab: M = {mass:.3} kg, I/M = {v:.5} m/s, maxSpeed {speed:.5} m/s, ejected {ejected:.3} kg, KE {ke:.4e} J"
    );
    // Issue 22.4: speed I/M within 1 % (momentum is delivered to 0.1 %, docs/verification.md §4.5).
    assert!((speed / v - 1.0).abs() < 0.01, "speed {speed} vs I/M {v}");
    // The whole slab is the debris, and it carries at least its translational energy.
    assert!(
        (ejected / mass - 1.0).abs() < 1e-12,
        "ejected {ejected} of {mass}"
    );
    assert!(ke >= 0.5 * mass * speed * speed * (1.0 - 1e-12));
    assert_eq!(out(&w, "fragments.count"), 1.0);
}
