//! The verification scenes under examples/scenes/verify/ run to the end through the same code
//! path as `demfem run`, with |energy.balanceError| ≤ 0.01 at the end (docs/verification.md
//! FEM-EN-2: the report threshold ε = 1e-2) and a non-trivial response.

use demfem::scene::Scene;
use std::path::Path;

fn check(name: &str) {
    let path = format!("examples/scenes/verify/{name}.toml");
    let scene = Scene::load(Path::new(&path)).expect("scene loads");
    let out = std::env::temp_dir().join(format!("demfem-verify-{name}-{}", std::process::id()));
    let s = demfem::run::run(&scene, &out, |_, _| {}).expect("run starts");
    println!("{name}: {s}");
    assert!(s.stopped.is_none(), "{name} stopped: {:?}", s.stopped);
    assert!(
        (s.end_time - scene.scene.end_time).abs() <= 1e-9 * scene.scene.end_time,
        "{name} ended at {}",
        s.end_time
    );
    assert!(
        s.final_balance.abs() <= 0.01,
        "{name}: final balance error {}",
        s.final_balance
    );
    let csv = std::fs::read_to_string(out.join("series.csv")).expect("series.csv");
    let header: Vec<&str> = csv.lines().next().unwrap().split(',').collect();
    assert_eq!(header[0], "time");
    for col in [
        "energy.kinetic",
        "energy.strain",
        "energy.externalWork",
        "energy.dissipated",
        "energy.balanceError",
        "solver.substeps",
        "solver.dt",
        "solver.particles",
        "solver.elements",
    ] {
        assert!(header.contains(&col), "{name}: column {col} missing");
    }
    let rows: Vec<Vec<f64>> = csv
        .lines()
        .skip(1)
        .map(|l| l.split(',').map(|v| v.parse().unwrap()).collect())
        .collect();
    assert!(rows.len() > 10);
    assert!(
        rows.iter().flatten().all(|v| v.is_finite()),
        "{name}: a non-finite value was written"
    );
    let ke = header.iter().position(|c| *c == "energy.kinetic").unwrap();
    assert!(rows.iter().any(|r| r[ke] > 0.0), "{name}: nothing moved");
    assert!(out.join("frames.pvd").exists(), "{name}: no VTK frames");
    let _ = std::fs::remove_dir_all(&out);
}

#[test]
fn bar_wave() {
    check("bar_wave");
}

#[test]
fn collision() {
    check("collision");
}

#[test]
fn lattice_wave() {
    check("lattice_wave");
}

#[test]
fn box_pulse() {
    check("box_pulse");
}
