//! Oracles: Gurney bound (§5.2: below it, and within ≈ 2× of it — the latter an ignored,
//! failing validation test), §5.3 damage symmetry of the box, BLA-IMP (momentum = ∫pA dt).
//!
//! Physical plausibility of the paper's cases (docs/verification.md §5.2, §5.4, BLA-IMP §4.5), on
//! the shipped scenes themselves (`examples/scenes/tunnel.toml`, `dam.toml`), cut down to the
//! part each check is about:
//!
//! - **Gurney bound**: the concrete box of the tunnel (and wall) scene, alone, under its cavity
//!   pulse. Its pieces must fly slower than the Gurney velocity of the charge (cylinder form
//!   V = √(2E)(M/C + 1/2)^−½, √(2E) = 2.44 km/s for TNT; a value above it means the solver made
//!   energy). M/C: the box's DEM mass per metre (computed here) over the scene header's charge,
//!   1 kg of TNT per metre (derived there from the pulse's impulse through Kingery–Bulmash).
//! - **BLA-IMP**: a free body under a pressure on part of its boundary gains the momentum
//!   ∫p A dt. A closed cavity pushes equally on opposite walls (zero net force), so the box
//!   check loads one cavity wall only; the dam check frees the dam (no supports) and loads its
//!   crest zone, which lies partly on the elements that start as particles
//!   (`discrete_region`), so the load passes through both paths: FE faces and the surface
//!   particles of converted faces. Loads are applied as the exact average of the history over
//!   each step (docs/verification.md §4.5), and every internal force (bonds, contacts, ties, bulk
//!   viscosity) comes in equal and opposite pairs, and conversion keeps momentum, so the
//!   tolerance 1e-3 (tighter than the 1 %, docs/verification.md's 0.1 %) is round-off with
//!   a wide margin.

use demfem::scene::{build::build, Faces, Region, Scene};
use demfem::step::Stepper;
use demfem::World;
use nalgebra::Vector3;
use std::path::Path;
#[path = "common/oracle.rs"]
mod oracle;

/// √(2E) of TNT (m/s), docs/verification.md §5.2.
const GURNEY_TNT: f64 = 2440.0;
/// Charge per metre of the tunnel/wall box (kg/m), from the scene header.
const CHARGE_PER_METRE: f64 = 1.0;

fn scene(name: &str) -> Scene {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join(format!("examples/scenes/{name}.toml"));
    Scene::load(&path).unwrap_or_else(|e| panic!("{name}.toml: {e}"))
}

/// The tunnel scene with only its box (no lining, supports or monitors), run to `end`.
fn box_alone(end: f64, faces: Option<Faces>) -> Scene {
    let mut s = scene("tunnel");
    s.bodies.retain(|b| b.name == "box");
    s.supports.clear();
    s.monitors.clear();
    if let Some(f) = faces {
        s.zones[0].faces = f;
    }
    s.scene.end_time = end;
    s.validate().expect("cut-down scene is valid");
    s
}

fn output(w: &World, name: &str) -> f64 {
    w.outputs()
        .into_iter()
        .find(|(n, _)| n == name)
        .unwrap_or_else(|| panic!("no output {name}"))
        .1
}

/// Linear momentum of everything integrated: FE nodes and particles that are awake and not
/// slaved to the mesh (slaves carry no mass of their own).
fn momentum(w: &World) -> Vector3<f64> {
    let mut p = Vector3::zeros();
    if let Some(f) = &w.fem {
        for (m, v) in f.mass.iter().zip(&f.v) {
            p += *m * v;
        }
    }
    if let Some(d) = &w.dem {
        for i in 0..d.len() {
            if d.active[i] && !d.slave[i] {
                p += d.mass[i] * d.v[i];
            }
        }
    }
    p
}

/// Σ of −(outward normal × area) over a zone's faces and particles: the force per pascal.
fn force_per_pascal(w: &World) -> Vector3<f64> {
    let z = &w.zones[0];
    -(z.faces.iter().map(|f| f.1).sum::<Vector3<f64>>()
        + z.particles.iter().map(|p| p.1).sum::<Vector3<f64>>())
}

#[test]
fn box_fragments_fly_below_the_gurney_bound() {
    // 0.4 ms: 20 pulse lengths; the pieces have separated and coast (no other body to hit).
    let s = box_alone(4e-4, None);
    let (mut w, _) = build(&s).expect("box builds");
    let d = w.dem.as_ref().unwrap();
    let m_box: f64 = (0..d.len())
        .filter(|&i| d.active[i])
        .map(|i| d.mass[i])
        .sum();
    let v_gurney = GURNEY_TNT / (m_box / CHARGE_PER_METRE + 0.5).sqrt();
    let mut st = Stepper::new();
    st.advance(&mut w, s.scene.end_time).expect("box run");
    let d = w.dem.as_ref().unwrap();
    let (mut mv, mut m, mut vmax) = (0.0, 0.0, 0.0f64);
    for i in (0..d.len()).filter(|&i| d.active[i]) {
        let v = d.v[i].norm();
        mv += d.mass[i] * v;
        m += d.mass[i];
        vmax = vmax.max(v);
    }
    let v_mean = mv / m;
    let v_frag = output(&w, "fragments.maxSpeed");
    let broken = output(&w, "damage.brokenBondFraction");
    println!(
        "box {m_box:.1} kg/m, M/C = {:.0}: Gurney {v_gurney:.1} m/s; fastest piece {v_frag:.1} m/s, \
         mass-weighted mean {v_mean:.1} m/s, fastest particle {vmax:.1} m/s, broken bonds {broken:.3}, \
         fragments {}",
        m_box / CHARGE_PER_METRE,
        output(&w, "fragments.count")
    );
    assert!(broken > 0.0, "the box must break");
    assert!(
        v_frag > 0.0 && v_frag < v_gurney,
        "fastest piece {v_frag} m/s vs Gurney {v_gurney} m/s"
    );
    assert!(
        v_mean < v_gurney,
        "mean speed {v_mean} m/s vs Gurney {v_gurney} m/s"
    );
    oracle::report(
        "GURNEY",
        "box_fragments_fly_below_the_gurney_bound",
        "<1",
        format!("{:.3}", v_mean / v_gurney),
    );
    symmetric_damage(d, "600 MPa");
    // Energy form of the same bound: the box's kinetic energy cannot exceed the charge's
    // Gurney energy shared with its own gases, E·C·M/(M + C/2).
    let e_gurney =
        0.5 * GURNEY_TNT.powi(2) * CHARGE_PER_METRE * m_box / (m_box + 0.5 * CHARGE_PER_METRE);
    let ke = output(&w, "energy.kinetic");
    println!("box kinetic energy {ke:.3e} J vs Gurney energy {e_gurney:.3e} J");
    assert!(ke < e_gurney, "kinetic {ke} J vs {e_gurney} J");
}

#[test]
fn bla_imp_one_cavity_wall_of_the_box() {
    // Only the right wall of the cavity (x = 0.2 m) is loaded; 50 µs covers the 20 µs pulse.
    let faces = Faces {
        inside: Some(Region::Box {
            min: vec![0.19, -1.33],
            max: vec![0.21, -0.91],
        }),
        ..Faces::default()
    };
    let s = box_alone(5e-5, Some(faces));
    let (mut w, _) = build(&s).expect("box builds");
    let a = force_per_pascal(&w);
    // Triangle of 600 MPa over 20 µs (the scene's history): ∫p dt = ½ P t_d.
    let impulse = 0.5 * 600e6 * 2e-5;
    let expected = a * impulse;
    let mut st = Stepper::new();
    st.advance(&mut w, s.scene.end_time).expect("box run");
    let p = momentum(&w);
    let err = (p - expected).norm() / expected.norm();
    println!(
        "one-sided box: ∫pA dt = {:?} N·s, momentum {:?} N·s, relative error {err:.2e}",
        expected.as_slice(),
        p.as_slice()
    );
    assert!(
        (expected.x - 0.4 * impulse).abs() < 1e-9 * impulse,
        "loaded area"
    );
    assert!(err < 1e-3, "relative error {err}");
}

#[test]
fn bla_imp_free_dam_under_the_crest_blast() {
    let mut s = scene("dam");
    s.supports.clear();
    // 0.2 ms: the 0.13 ms pulse and a few steps more.
    s.scene.end_time = 2e-4;
    s.validate().expect("free dam is valid");
    let (mut w, _) = build(&s).expect("dam builds");
    let a = force_per_pascal(&w);
    let (converted, loaded_faces) = (
        output(&w, "damage.convertedFraction"),
        w.zones[0].face_particles.len(),
    );
    assert!(
        converted > 0.0,
        "the dam's discrete region starts converted"
    );
    let impulse = 0.5 * 600e6 * 1.3e-4;
    let expected = a * impulse;
    let mut st = Stepper::new();
    st.advance(&mut w, s.scene.end_time).expect("dam run");
    let p = momentum(&w);
    let err = (p - expected).norm() / expected.norm();
    println!(
        "free dam: {loaded_faces} loaded faces, converted fraction {converted:.4}, ∫pA dt = {:?} N·s, \
         momentum {:?} N·s, relative error {err:.2e}",
        expected.as_slice(),
        p.as_slice()
    );
    assert!(err < 1e-3, "relative error {err}");
}

/// §5.2/§5.4, the other half of the Gurney check: the box's mass-weighted mean fragment speed
/// is below Gurney *and within a factor ≈ 2 of it* (brittle casings vent early, so Gurney
/// over-predicts, but not by much more). A validation test (`make validate`) that FAILS with
/// the shipped scenes (issue 20): at 0.4 ms the mean is 24.6 m/s against Gurney 115.4 m/s
/// (0.21, M/C = 446 with the header's 1 kg/m), the fastest piece 82.9 m/s (0.72). Either the
/// header's charge per metre (derived from the pulse's impulse) is too large for this pulse,
/// or the box takes up less of the impulse than a Gurney casing; the physics is not changed
/// here.
#[test]
#[ignore = "validation: fails (mean/Gurney = 0.21), see the doc comment"]
fn box_fragments_within_a_factor_2_of_gurney() {
    let s = box_alone(4e-4, None);
    let (mut w, _) = build(&s).expect("box builds");
    let d = w.dem.as_ref().unwrap();
    let m_box: f64 = (0..d.len())
        .filter(|&i| d.active[i])
        .map(|i| d.mass[i])
        .sum();
    let v_gurney = GURNEY_TNT / (m_box / CHARGE_PER_METRE + 0.5).sqrt();
    let mut st = Stepper::new();
    st.advance(&mut w, s.scene.end_time).expect("box run");
    let d = w.dem.as_ref().unwrap();
    let (mut mv, mut m) = (0.0, 0.0);
    for i in (0..d.len()).filter(|&i| d.active[i]) {
        mv += d.mass[i] * d.v[i].norm();
        m += d.mass[i];
    }
    let v_mean = mv / m;
    println!(
        "Gurney {v_gurney:.1} m/s, mass-weighted mean {v_mean:.1} m/s: ratio {:.3}",
        v_mean / v_gurney
    );
    oracle::report(
        "GURNEY",
        "box_fragments_within_a_factor_2_of_gurney",
        "0.5..1",
        format!("{:.3}", v_mean / v_gurney),
    );
    assert!(
        v_mean >= 0.5 * v_gurney,
        "mean speed {v_mean:.1} m/s below half the Gurney {v_gurney:.1} m/s"
    );
}

/// §5.3 symmetry metric of the box (symmetric about both axes through the charge, with its
/// cavity pulse): the broken-bond fractions of the two halves differ by packing-induced
/// scatter only, |D_b(left) − D_b(right)|/D_b ≤ 10 % (and bottom/top).
fn symmetric_damage(d: &demfem::dem::Dem, what: &str) {
    let c: Vector3<f64> = d.x_ref.iter().sum::<Vector3<f64>>() / d.len() as f64;
    for (axis, name) in [(0usize, "left/right"), (1, "bottom/top")] {
        let (mut n, mut b) = ([0usize; 2], [0usize; 2]);
        for bond in &d.bonds {
            let mid = 0.5 * (d.x_ref[bond.i as usize] + d.x_ref[bond.j as usize]) - c;
            if mid[axis].abs() < 1e-9 {
                continue;
            }
            let k = usize::from(mid[axis] > 0.0);
            n[k] += 1;
            b[k] += usize::from(bond.broken);
        }
        let (d0, d1) = (b[0] as f64 / n[0] as f64, b[1] as f64 / n[1] as f64);
        let asym = (d0 - d1).abs() / (0.5 * (d0 + d1));
        println!(
            "{what}: D_b {name}: {d0:.4} / {d1:.4} ({} / {} bonds): asymmetry {asym:.3e} (tol 0.1)",
            n[0], n[1]
        );
        oracle::report(
            "DAMAGE-SYMMETRY",
            &format!("box {what}:{name}"),
            "1e-1",
            format!("{asym:.2e}"),
        );
        assert!(d0 + d1 > 0.0, "{what}: nothing broke");
        assert!(asym <= 0.1, "{what} {name}: D_b {d0} vs {d1}");
    }
}

/// §5.3 symmetry near the damage onset, where D_b is far from saturation (600 MPa breaks 96 %
/// of the bonds): the box under a 30 MPa cavity pulse for 0.4 ms.
#[test]
fn box_damage_is_symmetric_about_the_charge() {
    let mut s = box_alone(4e-4, None);
    s.zones[0].history = Some(demfem::load::History::Triangle {
        peak: 30e6,
        duration: 2e-5,
        arrival: 0.0,
        rise: 0.0,
    });
    let (mut w, _) = build(&s).expect("box builds");
    Stepper::new()
        .advance(&mut w, s.scene.end_time)
        .expect("box run");
    symmetric_damage(w.dem.as_ref().unwrap(), "30 MPa");
}
