//! Issue 22.1: the energy guards are scaled to the physics (the input so far plus the external
//! forces' in-flight energy, `demfem::energy_guard`), not to a step count. Every history type,
//! arriving late, runs the stable bar of examples/scenes/verify/bar_wave.toml to its end
//! without a false stop, and an unstable run arriving just as late still stops.

use demfem::error::Error;
use demfem::scene::{build, Scene};
use demfem::step::{prime, Stepper};
use demfem::world::World;
use std::path::Path;

fn bar_with(history: &str, extra_solver: &str) -> String {
    let text = std::fs::read_to_string(
        Path::new(env!("CARGO_MANIFEST_DIR")).join("examples/scenes/verify/bar_wave.toml"),
    )
    .unwrap();
    let out: String = text
        .lines()
        .map(|l| {
            if l.starts_with("history") {
                format!("history = {{ {history} }}")
            } else if l.starts_with("dt_safety") {
                format!("{l}\n{extra_solver}")
            } else {
                l.to_string()
            }
        })
        .collect::<Vec<_>>()
        .join("\n");
    assert!(out.contains(history));
    out
}

fn world_of(text: &str) -> World {
    let sc = Scene::parse(text, Path::new("energy_guard.toml")).expect("scene parses");
    let (mut w, _) = build::build(&sc).expect("scene builds");
    prime(&mut w);
    w
}

/// Runs to the scene's end (200 µs) in communication steps of 2 µs, as the CLI does.
fn run(text: &str) -> Result<World, Error> {
    let mut w = world_of(text);
    let mut st = Stepper::new();
    for _ in 0..100 {
        st.advance(&mut w, 2e-6)?;
    }
    Ok(w)
}

/// Histories with arrival 20 µs (20 subcycles of the bar's ~1 µs step: past the 10 steps the
/// old guard exempted), and the same arriving at 0.
fn histories(arrival: f64) -> Vec<String> {
    let a = arrival;
    vec![
        format!("cos_bell = {{ peak = 100e6, width = 4.0e-5, arrival = {a:e} }}"),
        format!("triangle = {{ peak = 100e6, duration = 4.0e-5, rise = 1.0e-5, arrival = {a:e} }}"),
        format!("triangle = {{ peak = 100e6, duration = 4.0e-5, arrival = {a:e} }}"),
        format!(
            "friedlander = {{ peak = 100e6, duration = 4.0e-5, decay = 1.0, arrival = {a:e} }}"
        ),
        format!("step = {{ value = 100e6, arrival = {a:e} }}"),
        // Leading zeros (when a > 0), then a triangle.
        format!(
            "table = {{ points = [{}[{a:e}, 0.0], [{:e}, 100e6], [{:e}, 0.0]] }}",
            if a > 0.0 { "[0.0, 0.0], " } else { "" },
            a + 4e-5,
            a + 8e-5
        ),
    ]
}

/// No false stop for any history shape or arrival time; the balance stays at round-off (the
/// shadow balance of a linear bar is exact to round-off, docs/verification.md §1.6; 1e-9 is 7
/// orders above the 1e-16 measured and 7 below the guard's 0.05).
#[test]
fn every_history_arriving_late_runs_to_the_end() {
    for a in [0.0, 2e-5, 1.37e-5] {
        for h in histories(a) {
            let w = run(&bar_with(&h, "")).unwrap_or_else(|e| panic!("{h}: stopped: {e}"));
            let b = w.energy.balance_error();
            assert!(b.abs() < 1e-9, "{h}: balance {b:e}");
            assert!(w.energy.external > 0.0, "{h}: the load did work");
        }
    }
}

/// The guard still stops what grows: a fixed subcycle of 4 µs, about twice the bar's stable
/// step, under every late history, stops with the energy named (before the end of the run).
#[test]
fn an_unstable_run_arriving_late_still_stops() {
    for h in histories(2e-5) {
        match run(&bar_with(&h, "dt = 4.0e-6\nallow_unstable_dt = true")) {
            Err(Error::Unstable { entity, time, .. }) => {
                assert!(
                    entity == "energy" || entity.starts_with("node"),
                    "{h}: {entity}"
                );
                assert!(time < 2e-4, "{h}: stopped at {time}");
            }
            Err(e) => panic!("{h}: expected Unstable, got {e}"),
            Ok(w) => panic!(
                "{h}: ran to the end unstable, balance {:e}, kinetic {:e}",
                w.energy.balance_error(),
                w.energy.kinetic
            ),
        }
    }
}
