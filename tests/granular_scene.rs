//! Oracles: DEM-EL-3D (FCC), LAMMPS set-up counts.
//!
//! The granular scene keys (`scene.periodic_box`, `material.contact`, `body.lattice_constant`,
//! `body.particle_mass`) that `examples/scenes/bench/granular_fcc.toml` uses to reproduce the
//! LAMMPS benchmark of issue 7, checked against what they promise: the LAMMPS set-up (counts,
//! masses, stiffnesses, 12 contacts per sphere, static balance) and the `gran/hooke` dashpot
//! c_n = γ_n m_eff through the restitution of a normal impact (docs/verification.md DEM-COL-1).

use demfem::scene::{build::build, Scene};
use demfem::step::Stepper;
use nalgebra::Vector3;
use std::f64::consts::PI;
use std::path::Path;

fn rel(a: f64, b: f64) -> f64 {
    (a - b).abs() / b.abs()
}

#[test]
fn granular_fcc_scene_is_the_lammps_setup() {
    let path =
        Path::new(env!("CARGO_MANIFEST_DIR")).join("examples/scenes/bench/granular_fcc.toml");
    let sc = Scene::load(&path).expect("scene loads");
    let (mut w, _) = build(&sc).expect("scene builds");
    let d = w.dem.as_ref().expect("particles");
    // 20³ fcc cells × 4 sites, each once in the periodic box (upper faces excluded).
    assert_eq!(d.len(), 32000);
    let (r, rho, a) = (0.00505, 2500.0, 0.0141421356);
    let m = rho * 4.0 / 3.0 * PI * r * r * r;
    for i in 0..d.len() {
        assert!(
            rel(d.mass[i], m) < 1e-12,
            "sphere mass {} vs {m}",
            d.mass[i]
        );
        assert!(rel(d.kn[i], 1e5) < 1e-12 && rel(d.ks[i], 2.0 / 7.0 * 1e5) < 1e-12);
    }
    for c in 0..3 {
        assert!(rel(d.period[c], 20.0 * a) < 1e-8, "period {}", d.period[c]);
    }
    // LAMMPS's dashpot: c_n = γ_n m_eff with m_eff = m/2.
    let law = d.contact_law(0, 1);
    assert!(rel(law.cn, 50.0 * 0.5 * m) < 1e-12, "c_n {}", law.cn);
    assert_eq!(law.mu, Some(0.5));
    // The nearest-neighbour distance a/√2 = 10.0 mm is below d = 10.1 mm: after one step
    // every sphere touches its 12 neighbours, and on the perfect periodic lattice the contact
    // forces cancel per sphere (to round-off against one contact force k_n·0.1 mm = 10 N).
    let mut st = Stepper::new();
    let dt = w.step_size();
    assert_eq!(dt, 1e-6);
    st.subcycle(&mut w, dt).expect("step");
    let d = w.dem.as_ref().unwrap();
    assert_eq!(d.touching(), 12 * 32000 / 2);
    let f_contact = 1e5 * (2.0 * r - a / 2f64.sqrt());
    let worst = d.f.iter().map(|f| f.norm()).fold(0.0, f64::max);
    println!(
        "contacts {}, worst net force {worst:.3e} N against {f_contact:.3} N per contact",
        d.touching()
    );
    assert!(worst < 1e-9 * f_contact, "net force {worst} N");
}

/// Two spheres of the scene's contact law (k_n = 1e5 N/m, γ_n = 2000 1/s, overlap-end dashpot
/// as LAMMPS) meet head on: the exact restitution is e = exp(−β t_c), β = c_n/(2 m_eff) = γ_n/2,
/// t_c = π/√(k_n/m_eff − β²). docs/verification.md DEM-COL-1 at Δt = t_c/250: |Δe/e| ≤ 0.3 %.
#[test]
fn gamma_n_dashpot_gives_the_hookean_restitution() {
    let (r, rho, kn, gamma) = (0.005, 2500.0, 1e5, 2000.0);
    let m = rho * 4.0 / 3.0 * PI * r * r * r;
    let meff = 0.5 * m;
    let beta = 0.5 * gamma;
    let t_c = PI / (kn / meff - beta * beta).sqrt();
    let e_exact = (-beta * t_c).exp();
    let dt = t_c / 250.0;
    // A box of 0.75 a × 0.75 a × 0.25 a holds the fcc sites (0, 0, 0) and (½, ½, 0)·a only.
    let a = 0.02;
    let text = format!(
        r#"[scene]
name = "two_spheres"
dimension = 3
end_time = 1.0
output_interval = 1.0
[solver]
dt = {dt}
dashpot = "overlap_end"
[[material]]
name = "grain"
density = {rho}
young = 1e9
poisson = 0.25
friction = 0.0
contact = {{ kn = {kn}, gamma_n = {gamma} }}
[[body]]
name = "pair"
material = "grain"
method = "dem"
bonded = false
particle_radius = {r}
lattice_constant = {a}
particle_mass = "sphere"
mesh = {{ generator = "box", origin = [0.0, 0.0, 0.0], size = [{s}, {s}, {t}], cells = [1, 1, 1] }}
"#,
        s = 0.75 * a,
        t = 0.25 * a
    );
    let sc = Scene::parse(&text, Path::new("<two spheres>")).expect("valid");
    let (mut w, _) = build(&sc).expect("builds");
    let u = 1.0;
    let n = Vector3::new(1.0, 1.0, 0.0).normalize();
    {
        let d = w.dem.as_mut().unwrap();
        assert_eq!(d.len(), 2);
        assert!((d.branch(0, 1).norm() - a / 2f64.sqrt()).abs() < 1e-12);
        d.v[0] = u * n;
        d.v[1] = -u * n;
    }
    let mut st = Stepper::new();
    let mut touched = false;
    for _ in 0..20_000 {
        st.subcycle(&mut w, dt).expect("step");
        let d = w.dem.as_ref().unwrap();
        let apart = d.branch(0, 1).norm() > 2.0 * r;
        touched |= !apart;
        if touched && apart {
            break;
        }
    }
    let d = w.dem.as_ref().unwrap();
    assert!(touched, "the spheres never met");
    let e = (d.v[1] - d.v[0]).dot(&n) / (2.0 * u);
    println!("e {e:.6} (exact {e_exact:.6}, {:+.2e})", e / e_exact - 1.0);
    assert!(rel(e, e_exact) <= 3e-3, "e {e} vs {e_exact}");
}
