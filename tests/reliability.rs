//! Oracles: FEM-EN-2 over long runs (drift), FMU cycles repeat bit for bit.
//!
//! Short versions of the leak and soak runs (issue 8) for the default suite; the long ones are
//! `make leak` (1000 cycles under valgrind) and `make soak` (10⁶ subcycles with RSS sampling),
//! their results in docs/reliability.md.
//!
//! - The C harness `tests/leak/fmu_cycles.c`, compiled with `cc`, dlopens the packaged FMU of
//!   bar_wave and runs 30 instantiate / initialize / step / state / error-path / free cycles
//!   in one process: every call must return the status the standard prescribes and every
//!   cycle's outputs must be finite and bit-equal to the first cycle's (a freed instance leaves
//!   nothing behind that changes the next one).
//! - The soak scene for 5·10⁴ subcycles: |energy.balanceError| ≤ 1 % at every output time
//!   (docs/verification.md's energy-balance bound for elastic runs), no non-finite output.

use std::path::PathBuf;
use std::process::Command;
#[path = "common/scratch.rs"]
mod scratch;
use scratch::Scratch;

fn root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
}

#[test]
fn fmu_instance_cycles_in_one_process_are_clean_and_repeat() {
    let d = Scratch::new("cycles");
    let exe = d.join("fmu_cycles");
    let cc = Command::new("cc")
        .args(["-O2", "-Wall", "-Wextra", "-Werror", "-o"])
        .arg(&exe)
        .arg(root().join("tests/leak/fmu_cycles.c"))
        .arg("-ldl")
        .output()
        .expect("cc runs (a C compiler is needed to link Rust anyway)");
    assert!(
        cc.status.success(),
        "{}",
        String::from_utf8_lossy(&cc.stderr)
    );
    let fmu = d.join("bar_wave.fmu");
    let cdylib = demfem::package::find_cdylib().expect("libdemfem.so next to the test binary");
    demfem::package::package(
        &root().join("examples/scenes/verify/bar_wave.toml"),
        &fmu,
        &cdylib,
    )
    .expect("package");
    let dir = d.join("fmu");
    zip::ZipArchive::new(std::fs::File::open(&fmu).unwrap())
        .unwrap()
        .extract(&dir)
        .unwrap();
    let out = Command::new(&exe)
        .arg(&dir)
        .args(["30", "5", "2e-6", "1e6", "10"])
        .output()
        .expect("harness runs");
    let text = format!(
        "{}{}",
        String::from_utf8_lossy(&out.stdout),
        String::from_utf8_lossy(&out.stderr)
    );
    assert!(out.status.success(), "{text}");
    assert!(
        text.contains("30 cycles of 5 steps: every status as expected"),
        "{text}"
    );
    println!("{text}");
}

#[test]
fn the_soak_scene_keeps_its_energy_balance_over_5e4_subcycles() {
    let sc = demfem::scene::Scene::load(&root().join("tests/scenes/soak/elastic_soak.toml"))
        .expect("scene");
    let (mut world, _) = demfem::scene::build::build(&sc).expect("build");
    let mut stepper = demfem::Stepper::new();
    let dt_out = sc.scene.output_interval;
    let mut worst: f64 = 0.0;
    let mut k = 0u64;
    while world.steps < 50_000 {
        k += 1;
        let h = k as f64 * dt_out - world.time;
        stepper.advance(&mut world, h).expect("no guard trips");
        for (name, v) in world.outputs() {
            assert!(v.is_finite(), "{name} = {v} at t = {}", world.time);
        }
        worst = worst.max(world.energy.balance_error().abs());
    }
    println!(
        "{} subcycles to t = {:.4e} s: max |energy.balanceError| = {worst:.3e}",
        world.steps, world.time
    );
    assert!(worst <= 1e-2, "energy drift {worst}");
    assert!(world.energy.external > 0.0, "the loads did work");
}

#[test]
fn a_cli_run_that_goes_unstable_stops_with_a_message_and_writes_no_nan() {
    let d = Scratch::new("unstable");
    // A fixed step 50× the stable one: central differences blow up within a few steps.
    let text = std::fs::read_to_string(root().join("tests/scenes/good/adaptive_impact_small.toml"))
        .unwrap()
        .replace(
            "[scene]",
            "[solver]\ndt = 1e-5\nallow_unstable_dt = true\n\n[scene]",
        );
    let scene = d.join("unstable.toml");
    std::fs::write(&scene, text).unwrap();
    let out = Command::new(env!("CARGO_BIN_EXE_demfem"))
        .arg("run")
        .arg(&scene)
        .arg("--out")
        .arg(d.join("out"))
        .arg("--quiet")
        .output()
        .unwrap();
    let msg =
        String::from_utf8_lossy(&out.stdout).to_string() + &String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(1), "{msg}");
    assert!(
        msg.contains("STOPPED") && msg.contains("unstable at t = "),
        "{msg}"
    );
    let csv = std::fs::read_to_string(d.join("out/series.csv")).unwrap();
    assert!(csv.lines().count() >= 1);
    for l in csv.lines().skip(1) {
        for v in l.split(',') {
            let x: f64 = v.parse().unwrap();
            assert!(x.is_finite(), "series.csv holds {v}: {l}");
        }
    }
    println!("{}", msg.lines().last().unwrap_or(""));
    // A scene file that is not there.
    let out = Command::new(env!("CARGO_BIN_EXE_demfem"))
        .args(["run", "no/such/scene.toml", "--quiet"])
        .output()
        .unwrap();
    let msg = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(2), "{msg}");
    assert!(
        msg.contains("no/such/scene.toml") && msg.contains("No such file"),
        "{msg}"
    );
    // An absurd --refine factor: the cell counts saturate into the element limit's message.
    let out = Command::new(env!("CARGO_BIN_EXE_demfem"))
        .arg("run")
        .arg(root().join("examples/scenes/verify/bar_wave.toml"))
        .args(["--refine", "18446744073709551615", "--quiet"])
        .output()
        .unwrap();
    let msg = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(2), "{msg}");
    assert!(
        msg.contains("body[0].mesh.cells") && msg.contains("elements a scene may hold"),
        "{msg}"
    );
}

/// docs/reliability.md's bad-input matrix lists every bad scene of tests/scenes/bad/.
#[test]
fn the_bad_input_matrix_lists_every_bad_scene() {
    let doc =
        std::fs::read_to_string(root().join("docs/reliability.md")).expect("docs/reliability.md");
    let mut missing = Vec::new();
    for e in std::fs::read_dir(root().join("tests/scenes/bad")).unwrap() {
        let p = e.unwrap().path();
        if p.extension().is_some_and(|x| x == "toml") {
            let name = p.file_name().unwrap().to_string_lossy().to_string();
            if !doc.contains(&format!("`{name}`")) {
                missing.push(name);
            }
        }
    }
    assert!(
        missing.is_empty(),
        "not in docs/reliability.md: {missing:?}"
    );
}
