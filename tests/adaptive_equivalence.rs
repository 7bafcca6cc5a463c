//! Oracles: adaptive ≡ fem bit for bit below the trigger (reference solution: the FEM run).
//!
//! An `adaptive` body under a load too small to trigger any conversion is exactly the `fem`
//! body: its lazy packing (no particle created until an element converts) and the coupling
//! state must not change a single bit of the FEM solution or of the outputs.
//!
//! Each case builds two scenes that differ only in `method` (and in `particle_radius`, which
//! an adaptive body needs and a fem body may not have; the fem body keeps the same material,
//! strengths included), advances both through the same communication steps, and compares after
//! every step: the subcycle counts and steps, FEM displacements, velocities, internal and
//! external forces, masses and element stresses bit for bit, and every entry of `outputs()`
//! (names and bits). The Friedlander pulse keeps `damage.maxTrescaRatio` below the 0.9
//! switch ratio throughout (asserted), the adaptive world's `damage.convertedFraction` stays 0,
//! and its DEM part holds no particle.

use demfem::scene::{build::build, Scene};
use demfem::step::Stepper;
use demfem::world::World;
use nalgebra::Vector3;
use std::path::Path;

const HEADER_2D: &str = r#"
[scene]
name = "equivalence_2d"
dimension = 2
thickness = 0.1
end_time = 1.0e-3
output_interval = 1.0e-5

[[material]]
name = "concrete"
density = 2400.0
young = 30e9
poisson = 0.2
tresca_strength = 4e6
tensile_strength = 3e6
shear_strength = 6e6
"#;

const BODY_2D: &str = r#"
mesh = { generator = "rectangle", origin = [0.0, 0.0], size = [1.0, 0.3], cells = [20, 6] }

[[zone]]
name = "blast"
body = "slab"
faces = { group = "left" }
history = { friedlander = { peak = 2.4e6, duration = 1.0e-4, decay = 1.0, arrival = 2.0e-5 } }

[[support]]
body = "slab"
faces = { below = 0.0 }

[[monitor]]
name = "tip"
point = [1.0, 0.3]
"#;

const HEADER_3D: &str = r#"
[scene]
name = "equivalence_3d"
dimension = 3
end_time = 1.0e-3
output_interval = 2.0e-5

[[material]]
name = "concrete"
density = 2400.0
young = 30e9
poisson = 0.2
tresca_strength = 4e6
tensile_strength = 3e6
shear_strength = 6e6
"#;

const BODY_3D: &str = r#"
mesh = { generator = "box", origin = [0.0, 0.0, 0.0], size = [0.6, 0.3, 0.3], cells = [8, 4, 4] }

[[zone]]
name = "blast"
body = "slab"
faces = { group = "xmin" }
history = { friedlander = { peak = 2.4e6, duration = 1.0e-4, decay = 1.0 } }

[[support]]
body = "slab"
faces = { below = 0.0 }

[[monitor]]
name = "corner"
point = [0.6, 0.3, 0.3]
"#;

/// The scene text with a body `slab` of `method` (the particle radius only for adaptive).
fn scene_text(header: &str, body: &str, method: &str, radius: f64) -> String {
    let radius = if method == "adaptive" {
        format!("particle_radius = {radius}\n")
    } else {
        String::new()
    };
    format!(
        "{header}\n[[body]]\nname = \"slab\"\nmaterial = \"concrete\"\nmethod = \"{method}\"\n{radius}{body}"
    )
}

fn world_of(text: &str, name: &str) -> World {
    let scene = Scene::parse(text, Path::new(name)).expect("scene parses");
    build(&scene).expect("scene builds").0
}

fn bits(v: &[Vector3<f64>]) -> Vec<[u64; 3]> {
    v.iter()
        .map(|x| [x.x.to_bits(), x.y.to_bits(), x.z.to_bits()])
        .collect()
}

/// Compares the two worlds bit for bit (FEM state and outputs); returns the outputs.
fn compare(fem: &World, ada: &World, step: usize) -> Vec<(String, f64)> {
    assert_eq!(fem.steps, ada.steps, "step {step}: subcycles so far");
    assert_eq!(fem.last_substeps, ada.last_substeps);
    assert_eq!(fem.time.to_bits(), ada.time.to_bits());
    assert_eq!(fem.dt_prev.to_bits(), ada.dt_prev.to_bits());
    let (a, b) = (fem.fem.as_ref().unwrap(), ada.fem.as_ref().unwrap());
    assert_eq!(bits(&a.u), bits(&b.u), "step {step}: displacements");
    assert_eq!(bits(&a.v), bits(&b.v), "step {step}: velocities");
    assert_eq!(
        bits(&a.f_int),
        bits(&b.f_int),
        "step {step}: internal forces"
    );
    assert_eq!(
        bits(&a.f_ext),
        bits(&b.f_ext),
        "step {step}: external forces"
    );
    assert!(
        a.mass
            .iter()
            .zip(&b.mass)
            .all(|(x, y)| x.to_bits() == y.to_bits()),
        "step {step}: nodal masses"
    );
    for (e, (sa, sb)) in a.state.iter().zip(&b.state).enumerate() {
        assert!(
            sa.stress
                .iter()
                .zip(sb.stress.iter())
                .all(|(x, y)| x.to_bits() == y.to_bits()),
            "step {step}: stress of element {e}"
        );
    }
    let (oa, ob) = (fem.outputs(), ada.outputs());
    assert_eq!(oa.len(), ob.len());
    for ((na, va), (nb, vb)) in oa.iter().zip(&ob) {
        assert_eq!(na, nb);
        assert_eq!(
            va.to_bits(),
            vb.to_bits(),
            "step {step}: output {na}: fem {va:e}, adaptive {vb:e}"
        );
    }
    ob
}

fn output(o: &[(String, f64)], name: &str) -> f64 {
    o.iter()
        .find(|(n, _)| n == name)
        .unwrap_or_else(|| panic!("no output {name}"))
        .1
}

fn check(header: &str, body: &str, radius: f64, steps: usize) {
    let mut fem = world_of(&scene_text(header, body, "fem", radius), "fem.toml");
    let mut ada = world_of(
        &scene_text(header, body, "adaptive", radius),
        "adaptive.toml",
    );
    assert!(fem.dem.is_none() && fem.coupling.is_none());
    {
        let d = ada
            .dem
            .as_ref()
            .expect("the adaptive body has a (lazy) DEM part");
        // Nothing dormant is held: the packing is a function of position whose particles
        // are created when their element converts (its lattice is counted at the first
        // conversion).
        assert_eq!(d.len(), 0, "particles created before any conversion");
        assert!(d.bonds.is_empty() && d.bond_stats.initial == 0);
        println!(
            "{} elements, {} particles, {} bonds of the lazy packing",
            ada.elements(),
            d.len(),
            d.bond_stats.initial
        );
    }
    compare(&fem, &ada, 0);
    let h = 1.0e-5;
    let (mut sa, mut sb) = (Stepper::new(), Stepper::new());
    let mut tresca_max: f64 = 0.0;
    for step in 1..=steps {
        sa.advance(&mut fem, h).expect("fem steps");
        sb.advance(&mut ada, h).expect("adaptive steps");
        let o = compare(&fem, &ada, step);
        tresca_max = tresca_max.max(output(&o, "damage.maxTrescaRatio"));
        assert_eq!(output(&o, "damage.convertedFraction"), 0.0);
        let d = ada.dem.as_ref().unwrap();
        assert_eq!(d.active_count(), 0, "step {step}: a particle woke up");
        let c = ada.coupling.as_ref().unwrap();
        assert!(c.events.is_empty() && c.queue.is_empty() && c.ties.is_empty());
    }
    let o = ada.outputs();
    println!(
        "{steps} steps, {} subcycles: max damage.maxTrescaRatio {tresca_max:.4}, final energy.kinetic {:.4e} J, balance {:.2e}",
        ada.steps,
        output(&o, "energy.kinetic"),
        output(&o, "energy.balanceError")
    );
    assert!(
        tresca_max < 0.9,
        "the load reached the switch ratio: {tresca_max}"
    );
    assert!(tresca_max > 0.05, "the load does something: {tresca_max}");
    assert_eq!(output(&o, "solver.particles"), 0.0);
}

#[test]
fn adaptive_below_trigger_equals_fem_2d() {
    check(HEADER_2D, BODY_2D, 0.01, 100);
}

#[test]
fn adaptive_below_trigger_equals_fem_3d() {
    check(HEADER_3D, BODY_3D, 0.02, 60);
}

/// The 2D pair with the pulse raised past the switch ratio (8 MPa: the adaptive body converts).
fn raised_pair() -> (World, World) {
    let body = BODY_2D.replace("peak = 2.4e6", "peak = 8.0e6");
    (
        world_of(&scene_text(HEADER_2D, &body, "fem", 0.01), "fem.toml"),
        world_of(
            &scene_text(HEADER_2D, &body, "adaptive", 0.01),
            "adaptive.toml",
        ),
    )
}

/// Control: with the raised pulse the adaptive body converts, and the comparison above sees
/// the difference at once (it is not comparing two fem bodies).
#[test]
fn adaptive_above_trigger_differs_2d() {
    let (mut fem, mut ada) = raised_pair();
    let (mut sa, mut sb) = (Stepper::new(), Stepper::new());
    for step in 1..=100 {
        sa.advance(&mut fem, 1.0e-5).expect("fem steps");
        sb.advance(&mut ada, 1.0e-5).expect("adaptive steps");
        if ada.converted_fraction() > 0.0 {
            println!(
                "step {step}: converted fraction {:.4}, {} particles awake",
                ada.converted_fraction(),
                ada.particles()
            );
            assert!(ada.particles() > 0);
            // The conversion is applied inside a subcycle, before its update.
            let (a, b) = (fem.fem.as_ref().unwrap(), ada.fem.as_ref().unwrap());
            assert_ne!(bits(&a.v), bits(&b.v), "conversion changed nothing");
            return;
        }
        compare(&fem, &ada, step);
    }
    panic!("the raised pulse did not convert any element");
}

/// docs/design.md: the stable step is "recomputed after every conversion batch". The subcycle that
/// applies a batch must therefore not be longer than the stable step of the converted
/// configuration. `Stepper::subcycle` applies the batch queued by the previous subcycle at its
/// start but integrates it with the `dt` its caller chose before the conversion: here 5.0 µs
/// against a stable step of 2.03 µs once the first batch's particles are awake (2.5× too
/// long). The energy balance error then jumps from ~1e-3 to 0.36 within the next step and the
/// run stops on the energy guard at t = 44 µs. See the report (src/stepper.rs).
#[test]
fn adaptive_conversion_subcycle_respects_new_stable_step() {
    let (_, mut ada) = raised_pair();
    let mut stepper = Stepper::new();
    let mut seen = 0usize;
    for step in 1..=100 {
        // Before every subcycle: if the one just taken applied a batch, its length must not
        // exceed the stable step of the configuration it produced.
        stepper
            .advance_with(&mut ada, 1.0e-5, |w, t| {
                let n = w.coupling.as_ref().unwrap().events.len();
                if n > seen {
                    seen = n;
                    assert!(
                        w.dt_prev <= w.stable_dt_raw(),
                        "t = {t:.4e} s: the subcycle that applied conversion batch {n} took {:.3e} s, the stable step after it is {:.3e} s",
                        w.dt_prev,
                        w.stable_dt_raw()
                    );
                }
                true
            })
            .unwrap_or_else(|e| panic!("step {step}: {e:?}"));
    }
    assert!(seen > 0);
}
