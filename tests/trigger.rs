//! Oracles: FEM-TR (Tresca trigger, docs/verification.md §1.7) and its alternatives
//! `solver.trigger = "rankine" | "mohr_coulomb"` (issue 15 item 2), closed-form thresholds.
//!
//! The element centroid stresses of a small adaptive strip are set to a closed-form state
//! (uniaxial tension or compression, pure shear) and `Coupling::trigger` is called directly, so
//! the queue shows which elements the criterion fires on. Thresholds are bracketed at
//! (1 ∓ 1e-9)·closed form: the criteria are a few flops from the principal values (exact in
//! the 2D closed form up to round-off ~1e-16), so 1e-9 separates "just below" from "just above"
//! with a wide margin and would fail for any error of the formula larger than that.
//!
//! Closed forms (tension positive, σ₁ ≥ σ₃ principal values, r = switch_ratio):
//! - Tresca: σ₁ − σ₃ ≥ r σ_f → uniaxial ±σ fires at σ = r σ_f.
//! - Rankine: σ₁ ≥ r σ_t → uniaxial tension fires at r σ_t, compression never.
//! - Mohr–Coulomb with cohesion c = σ_f/2 and friction angle φ, tension cut-off σ_t:
//!   (σ₁ − σ₃) + (σ₁ + σ₃) sin φ ≥ r·2c cos φ, or σ₁ ≥ r σ_t. Uniaxial compression −q fires at
//!   q = r·2c cos φ/(1 − sin φ); uniaxial tension p at min(r·2c cos φ/(1 + sin φ), r σ_t);
//!   pure shear (τ, −τ) at τ = r c cos φ.

use demfem::coupling::trigger::{Criterion, Trigger};
use demfem::scene::{build::build, Scene};
use demfem::world::World;
use nalgebra::Matrix3;
use std::path::Path;

const SF: f64 = 20e6;
const ST: f64 = 10e6;

fn scene_text(trigger: &str, tensile: f64, phi: Option<f64>) -> String {
    let phi = phi.map_or(String::new(), |p| format!("friction_angle = {p}"));
    format!(
        r#"
[scene]
name = "trigger"
dimension = 2
thickness = 0.01
plane = "stress"
end_time = 1.0
output_interval = 1.0

[solver]
trigger = "{trigger}"
max_conversion_fraction = 1.0

[[material]]
name = "m"
density = 2400.0
young = 30e9
poisson = 0.0
tresca_strength = {SF:e}
tensile_strength = {tensile:e}
shear_strength = 1e15
{phi}

[[body]]
name = "strip"
material = "m"
method = "adaptive"
particle_radius = 0.0025
mesh = {{ generator = "rectangle", origin = [0.0, 0.0], size = [0.04, 0.01], cells = [4, 1] }}
"#
    )
}

fn world(trigger: &str, tensile: f64, phi: Option<f64>) -> World {
    let s = Scene::parse(&scene_text(trigger, tensile, phi), Path::new("<test>"))
        .expect("trigger scene parses");
    build(&s).expect("trigger scene builds").0
}

/// Sets every element's centroid stress to `s`, runs the trigger; the number queued.
fn fires(w: &mut World, s: Matrix3<f64>) -> usize {
    let ratio = w.settings.switch_ratio;
    let f = w.fem.as_mut().unwrap();
    for st in &mut f.state {
        st.stress = s;
    }
    let c = w.coupling.as_mut().unwrap();
    c.trigger(
        w.fem.as_ref().unwrap(),
        &w.tresca_strength,
        ratio,
        &w.settings.trigger,
    );
    c.queue.len()
}

fn uniaxial(s: f64) -> Matrix3<f64> {
    Matrix3::from_diagonal(&nalgebra::Vector3::new(s, 0.0, 0.0))
}

/// Uniaxial σ rotated by θ in the plane (exercises the closed-form principal values with shear).
fn rotated(s: f64, th: f64) -> Matrix3<f64> {
    let (c, n) = (th.cos(), th.sin());
    let r = Matrix3::new(c, -n, 0.0, n, c, 0.0, 0.0, 0.0, 1.0);
    r * uniaxial(s) * r.transpose()
}

/// Asserts the criterion fires on `state(x)` for x = (1 + 1e-9) x₀ and not for (1 − 1e-9) x₀.
fn threshold(w: &mut World, x0: f64, state: impl Fn(f64) -> Matrix3<f64>, what: &str) {
    let ne = w.fem.as_ref().unwrap().elems.len();
    assert_eq!(
        fires(w, state(x0 * (1.0 - 1e-9))),
        0,
        "{what}: fired below {x0:e}"
    );
    assert_eq!(
        fires(w, state(x0 * (1.0 + 1e-9))),
        ne,
        "{what}: not every element fired above {x0:e}"
    );
}

#[test]
fn default_trigger_is_tresca() {
    let s = Scene::parse(
        &scene_text("tresca", ST, None).replace("trigger = \"tresca\"\n", ""),
        Path::new("<test>"),
    )
    .unwrap();
    assert_eq!(s.solver.trigger, Criterion::Tresca);
    assert_eq!(
        build(&s).unwrap().0.settings.trigger.criterion,
        Criterion::Tresca
    );
}

#[test]
fn uniaxial_compression_fires_tresca_not_rankine() {
    let mut t = world("tresca", ST, None);
    let mut r = world("rankine", ST, None);
    let ratio = t.settings.switch_ratio;
    // Tresca: |σ| = r σ_f, for compression as for tension.
    threshold(&mut t, ratio * SF, |x| uniaxial(-x), "tresca, compression");
    threshold(
        &mut t,
        ratio * SF,
        |x| rotated(-x, 0.3),
        "tresca, rotated compression",
    );
    // Rankine: no compression fires, however large (σ₁ = 0 < r σ_t).
    for q in [ratio * SF, 10.0 * SF, 1e3 * SF] {
        assert_eq!(
            fires(&mut r, uniaxial(-q)),
            0,
            "rankine fired on compression {q:e}"
        );
        assert_eq!(
            fires(&mut r, rotated(-q, 0.7)),
            0,
            "rankine fired on rotated compression {q:e}"
        );
    }
}

#[test]
fn uniaxial_tension_fires_both_at_their_strengths() {
    let mut t = world("tresca", ST, None);
    let mut r = world("rankine", ST, None);
    let ratio = t.settings.switch_ratio;
    threshold(&mut t, ratio * SF, uniaxial, "tresca, tension");
    threshold(&mut r, ratio * ST, uniaxial, "rankine, tension");
    threshold(
        &mut r,
        ratio * ST,
        |x| rotated(x, 1.1),
        "rankine, rotated tension",
    );
    // Biaxial tension (σ, σ): Tresca sees σ₁ − σ₃ = σ (σ₃ = σ_zz = 0), Rankine σ₁ = σ.
    let bi = |x: f64| Matrix3::from_diagonal(&nalgebra::Vector3::new(x, x, 0.0));
    threshold(&mut r, ratio * ST, bi, "rankine, biaxial tension");
}

#[test]
fn mohr_coulomb_thresholds_match_closed_form() {
    let phi = 30f64.to_radians();
    let (sn, cs) = (phi.sin(), phi.cos());
    let c = SF / 2.0;
    // σ_t above the Mohr–Coulomb tensile strength: the cone governs in tension too.
    let mut w = world("mohr_coulomb", 1e15, Some(30.0));
    let ratio = w.settings.switch_ratio;
    let q = ratio * 2.0 * c * cs / (1.0 - sn);
    threshold(
        &mut w,
        q,
        |x| uniaxial(-x),
        "mohr_coulomb, uniaxial compression",
    );
    threshold(
        &mut w,
        q,
        |x| rotated(-x, 0.4),
        "mohr_coulomb, rotated compression",
    );
    let p = ratio * 2.0 * c * cs / (1.0 + sn);
    threshold(&mut w, p, uniaxial, "mohr_coulomb, uniaxial tension (cone)");
    let shear = |x: f64| Matrix3::from_diagonal(&nalgebra::Vector3::new(x, -x, 0.0));
    threshold(&mut w, ratio * c * cs, shear, "mohr_coulomb, pure shear");
    // Pressure helps: q(φ = 30°) = √3 σ_f·r, well above Tresca's r σ_f.
    assert!(q > 1.7 * ratio * SF);
    // The tension cut-off σ_t below the cone's tensile strength governs in tension.
    let mut w = world("mohr_coulomb", ST, Some(30.0));
    assert!(ST < 2.0 * c * cs / (1.0 + sn));
    threshold(
        &mut w,
        ratio * ST,
        uniaxial,
        "mohr_coulomb, tension cut-off",
    );
    threshold(
        &mut w,
        q,
        |x| uniaxial(-x),
        "mohr_coulomb with cut-off, compression",
    );
    // φ = 0 is Tresca (plus the cut-off, out of reach here).
    let mut w = world("mohr_coulomb", 1e15, Some(0.0));
    threshold(
        &mut w,
        ratio * SF,
        |x| uniaxial(-x),
        "mohr_coulomb φ = 0, compression",
    );
    threshold(&mut w, ratio * SF, uniaxial, "mohr_coulomb φ = 0, tension");
}

/// The cheap pre-checks (σ_m and √J₂ bounds) never skip a stress at or above the threshold:
/// for general 3D stresses the ratio is computed exactly, then asked for at exactly that
/// switch ratio, and must come back.
#[test]
fn cheap_bounds_never_skip_a_firing_element() {
    let mut seed = 0x9E37_79B9_7F4A_7C15u64;
    let mut next = || {
        seed ^= seed << 13;
        seed ^= seed >> 7;
        seed ^= seed << 17;
        (seed >> 11) as f64 / (1u64 << 53) as f64 * 2.0 - 1.0
    };
    let (sn, cs) = (35f64.to_radians().sin(), 35f64.to_radians().cos());
    for crit in [
        Criterion::Tresca,
        Criterion::Rankine,
        Criterion::MohrCoulomb,
    ] {
        let t = Trigger {
            criterion: crit,
            tensile: vec![ST],
            friction: vec![(sn, cs)],
        };
        for k in 0..2000 {
            let a = Matrix3::from_fn(|_, _| next() * 30e6);
            let mut s = a + a.transpose();
            if k % 3 == 0 {
                // 2D states (closed-form branch), uniaxial and pure shear among them.
                s[(0, 2)] = 0.0;
                s[(2, 0)] = 0.0;
                s[(1, 2)] = 0.0;
                s[(2, 1)] = 0.0;
            }
            if k % 7 == 0 {
                s = Matrix3::from_diagonal(&nalgebra::Vector3::new(next() * 3e7, 0.0, 0.0));
            }
            let exact = t
                .ratio(&s, 0, SF, f64::NEG_INFINITY)
                .expect("a ratio of −∞ is never skipped");
            if exact <= 0.0 {
                continue;
            }
            let got = t.ratio(&s, 0, SF, exact);
            assert_eq!(
                got,
                Some(exact),
                "{crit:?}: stress {s} skipped at its own ratio"
            );
        }
    }
}

/// A compressive pulse in a free strip (1D uniaxial stress, ν = 0): 20 MPa peak = σ_f, rise
/// 20 µs, run until the front is 0.2 m in (60 µs, c = 3536 m/s; its reflection from the far
/// end at 0.4 m has not started). Tresca fires on the compression (σ₁ − σ₃ = 20 MPa ≥ 0.9 σ_f);
/// Rankine sees σ₁ = max(σ_yy, σ_zz) ≈ 0 against 0.9 σ_t = 9 MPa and converts nothing, as no
/// tension exists before the reflection (the FEM ringing behind the front is far below 9 MPa).
#[test]
fn a_compressive_pulse_converts_under_tresca_only() {
    let run = |trigger: &str| {
        let text = scene_text(trigger, ST, None).replace(
            "size = [0.04, 0.01], cells = [4, 1]",
            "size = [0.4, 0.02], cells = [80, 4]",
        ) + r#"
[[zone]]
name = "end"
body = "strip"
faces = { group = "left" }
history = { triangle = { peak = 20e6, duration = 2.2e-4, rise = 2.0e-5 } }
"#;
        let s = Scene::parse(&text, Path::new("<test>")).expect("pulse scene parses");
        let mut w = build(&s).expect("pulse scene builds").0;
        demfem::step::prime(&mut w);
        demfem::step::Stepper::new()
            .advance(&mut w, 6.0e-5)
            .expect("pulse run is stable");
        let c = w.coupling.as_ref().unwrap();
        c.converted_volume / c.adaptive_volume
    };
    let (tresca, rankine) = (run("tresca"), run("rankine"));
    println!("compressive pulse: converted fraction tresca {tresca:.4}, rankine {rankine:.4}");
    assert!(tresca > 0.1, "tresca converted only {tresca}");
    assert_eq!(rankine, 0.0, "rankine converted on compression");
}
