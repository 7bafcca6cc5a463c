//! Oracles: FEM-BAR (cos-bell plateau and arrival, d'Alembert), DEM-COL-2 (restitution,
//! momentum), DEM-WAVE (bonded-lattice strip speed, two stations), FEM-EN-2 (balance).
//!
//! The verification scenes under examples/scenes/verify/ run to the end through the same code
//! path as `demfem run`, with |energy.balanceError| ≤ 0.01 at the end (docs/verification.md
//! FEM-EN-2: the report threshold ε = 1e-2), and each against its closed-form answer, read
//! from series.csv: bar_wave's plateau u = I/(ρc) and 50 % arrival x/c + t_w/2 at the mid
//! monitor (§1.2), collision's restitution e (§2.1, the no-tension value 0.7441 at ζ = 0.1,
//! Δt ≈ t_c/50: 2 %) from the kinetic energy and from the monitored disc velocities, with the
//! pair's momentum zero, lattice_wave's wave speed between two stations (§2.5).

use demfem::scene::Scene;
use std::path::Path;
#[path = "common/oracle.rs"]
mod oracle;
#[path = "common/scratch.rs"]
mod scratch;
use scratch::Scratch;

/// series.csv of one run: header and rows.
struct Series {
    header: Vec<String>,
    rows: Vec<Vec<f64>>,
}

impl Series {
    fn col(&self, name: &str) -> Vec<f64> {
        let k = self
            .header
            .iter()
            .position(|c| c == name)
            .unwrap_or_else(|| panic!("no column {name}"));
        self.rows.iter().map(|r| r[k]).collect()
    }
}

/// Runs the scene file `name` (with `extra` TOML appended, e.g. more monitors) as the CLI does
/// and checks the common properties; returns its series and scene.
fn check(name: &str, extra: &str) -> (Series, Scene) {
    let path = format!("examples/scenes/verify/{name}.toml");
    let text = std::fs::read_to_string(&path).expect("scene file") + extra;
    let scene = Scene::parse(&text, Path::new(&path)).expect("scene loads");
    let dir = Scratch::new(&format!("verify-{name}"));
    let out = dir.join("out");
    let s = demfem::run::run(&scene, &out, |_, _| {}).expect("run starts");
    println!("{name}: {s}");
    assert!(s.stopped.is_none(), "{name} stopped: {:?}", s.stopped);
    assert!(
        (s.end_time - scene.scene.end_time).abs() <= 1e-9 * scene.scene.end_time,
        "{name} ended at {}",
        s.end_time
    );
    oracle::report(
        "FEM-EN-2",
        &format!("verify_scenes::{name}"),
        "1e-2",
        format!("{:.2e}", s.final_balance.abs()),
    );
    assert!(
        s.final_balance.abs() <= 0.01,
        "{name}: final balance error {}",
        s.final_balance
    );
    let csv = std::fs::read_to_string(out.join("series.csv")).expect("series.csv");
    let header: Vec<String> = csv
        .lines()
        .next()
        .unwrap()
        .split(',')
        .map(String::from)
        .collect();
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
        assert!(
            header.iter().any(|c| c == col),
            "{name}: column {col} missing"
        );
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
    assert!(out.join("frames.pvd").exists(), "{name}: no VTK frames");
    (Series { header, rows }, scene)
}

/// First time the sampled signal reaches `level` (linear interpolation).
fn crossing(t: &[f64], u: &[f64], level: f64) -> f64 {
    for k in 1..u.len() {
        if u[k - 1] < level && u[k] >= level {
            return t[k - 1] + (level - u[k - 1]) / (u[k] - u[k - 1]) * (t[k] - t[k - 1]);
        }
    }
    panic!("level {level} never reached");
}

/// Least-squares slope of (t, u) over t ≥ `from`.
fn slope(t: &[f64], u: &[f64], from: f64) -> f64 {
    let p: Vec<(f64, f64)> = t
        .iter()
        .zip(u)
        .filter(|(t, _)| **t >= from)
        .map(|(t, u)| (*t, *u))
        .collect();
    let n = p.len() as f64;
    let (mt, mu) = (
        p.iter().map(|q| q.0).sum::<f64>() / n,
        p.iter().map(|q| q.1).sum::<f64>() / n,
    );
    let sxy: f64 = p.iter().map(|q| (q.0 - mt) * (q.1 - mu)).sum();
    let sxx: f64 = p.iter().map(|q| (q.0 - mt).powi(2)).sum();
    sxy / sxx
}

/// bar_wave: steel (E = 200 GPa, ρ = 7850, ν = 0: the one-row strip is the 1D chain), a
/// cos-bell of 100 MPa and t_w = 40 µs on the left end, monitor at x = 0.5 m. d'Alembert: the
/// pulse leaves u = I/(ρc), I = σ0 t_w/2, behind it (plateau ±1 %, §1.2 (iii)); its 50 %
/// level passes x at x/c + t_w/2 (the cos-bell's half-impulse time), within h/c (§1.2 (ii)).
/// The reflection from the fixed end at x = 1 m returns to the monitor at 1.5 L/c = 297 µs,
/// after the run's 200 µs. Bulk viscosity is on (the scene's default).
#[test]
fn bar_wave() {
    let (s, _) = check("bar_wave", "");
    let (rho, young, peak, tw, x, h): (f64, f64, f64, f64, f64, f64) =
        (7850.0, 200e9, 100e6, 4e-5, 0.5, 0.01);
    let c = (young / rho).sqrt();
    let plateau = peak * tw / 2.0 / (rho * c);
    let (t, u) = (s.col("time"), s.col("monitor.mid.displacement.x"));
    let u_end = *u.last().unwrap();
    let t50 = crossing(&t, &u, 0.5 * plateau);
    let (e_plateau, e_arrival) = (u_end / plateau - 1.0, (t50 - (x / c + tw / 2.0)) / (h / c));
    println!(
        "bar_wave: plateau {u_end:.6e} m vs I/(ρc) {plateau:.6e} m ({e_plateau:+.2e}, tol 1e-2); \
         50 % arrival {t50:.6e} s vs x/c + t_w/2 {:.6e} s ({e_arrival:+.3} h/c, tol 1)",
        x / c + tw / 2.0
    );
    oracle::report(
        "FEM-BAR-3",
        "verify_scenes::bar_wave:plateau",
        "1e-2",
        format!("{:.2e}", e_plateau.abs()),
    );
    oracle::report(
        "FEM-BAR-3",
        "verify_scenes::bar_wave:arrival",
        "1 h/c",
        format!("{:.3} h/c", e_arrival.abs()),
    );
    assert!(e_plateau.abs() <= 0.01, "plateau {e_plateau:+.3e}");
    assert!(e_arrival.abs() <= 1.0, "arrival off by {e_arrival} h/c");
}

/// collision: two equal unbonded discs at ±1 m/s, linear spring with a no-tension dashpot,
/// ζ = 0.1: e = 0.7441 (§2.1, force-free convention), tolerance 2 % at Δt ≈ t_c/50 (the scene's
/// dt_safety 0.2). Measured twice: from the kinetic energy, KE_end/KE_0 = e² (no other
/// motion), and from the monitored disc centres, v_after = ∓e·1 m/s; the pair's momentum
/// stays zero (equal and opposite contact forces) to round-off.
#[test]
fn collision() {
    let extra = "\n[[monitor]]\nname = \"right\"\npoint = [0.0151, 0.005]\n";
    let (s, _) = check("collision", extra);
    let e_exact = 0.7441;
    let ke = s.col("energy.kinetic");
    let e_energy = (ke.last().unwrap() / ke[0]).sqrt();
    let t = s.col("time");
    let t_end = *t.last().unwrap();
    let vl = slope(&t, &s.col("monitor.left.displacement.x"), 0.7 * t_end);
    let vr = slope(&t, &s.col("monitor.right.displacement.x"), 0.7 * t_end);
    let v_before = slope(
        &t[..t.len() / 5],
        &s.col("monitor.left.displacement.x")[..t.len() / 5],
        0.0,
    );
    let p = (vl + vr).abs();
    println!(
        "collision: e from KE {e_energy:.5}, from velocities {:.5} / {:.5} (before {v_before:.6} m/s) vs {e_exact}; \
         |v_l + v_r| {p:.2e} m/s",
        -vl, vr
    );
    for (what, e) in [("energy", e_energy), ("left", -vl), ("right", vr)] {
        oracle::report(
            "DEM-COL-2",
            &format!("verify_scenes::collision:{what}"),
            "2e-2",
            format!("{:.2e}", (e / e_exact - 1.0).abs()),
        );
        assert!((e / e_exact - 1.0).abs() <= 0.02, "{what}: e = {e}");
    }
    assert!((v_before - 1.0).abs() <= 1e-6, "approach speed {v_before}");
    assert!(p <= 1e-6, "momentum of the pair: {p:e}");
}

/// lattice_wave: bonded hex lattice (r = 5 mm, E = 30 GPa, ν = 0.2, ρ = 2400) in a strip
/// 1 m × 0.1 m with free long sides, a cos-bell of 100 µs (λ = c t_w ≈ 0.36 m = 3.6 × the
/// height) on its left end. A wave much longer than the strip is high runs at the bar speed
/// c_0 = √(E/ρ) (uniaxial stress; the plane-stress P-wave speed √(E/(ρ(1 − ν²))) is 2 %
/// faster), lowered by the strip's surface rows: of n rows only n − 1 layers of inclined bonds
/// exist, and at k_s/k_n = 1/3 the inclined bonds carry 1/5 of the affine axial stiffness
/// (horizontal k_n against 2·(k_n + 3k_s)/16 per particle), so c = c_0 √(1 − 1/(5n)) to first
/// order in 1/n (n = 11: −0.9 %). Measured between the 50 % arrivals at stations x = 0.15 and
/// 0.45 m (30 d apart; the ragged loaded face cancels; the far station's half level passes at
/// ≈ 177 µs of the run's 200), tolerance 1 % (§2.5: it excludes c_0 and the P-wave speed).
/// Momentum (BLA-IMP): the plateau behind the pulse is u = I F₁/(μ c), I = σ0 t_w/2, F₁ the
/// zone's force per pascal and μ the strip's mass per length (both from the built model: the
/// lattice's effective height is n·(√3/2)d, not the 0.1 m loaded), within 1 % at the near
/// station, which the whole pulse has passed.
#[test]
fn lattice_wave() {
    let extra = "\n[[monitor]]\nname = \"a\"\npoint = [0.15, 0.05]\n\n[[monitor]]\nname = \"b\"\npoint = [0.45, 0.05]\n";
    let (s, scene) = check("lattice_wave", extra);
    let (rho, young, nu, peak, tw, r): (f64, f64, f64, f64, f64, f64) =
        (2400.0, 30e9, 0.2, 10e6, 1e-4, 0.005);
    let (w, _) = demfem::scene::build::build(&scene).expect("builds");
    let d = w.dem.as_ref().unwrap();
    let mass: f64 = d.mass.iter().sum();
    let rows = {
        let mut ys: Vec<i64> =
            d.x.iter()
                .map(|x| (x.y / (0.1 * r)).round() as i64)
                .collect();
        ys.sort();
        ys.dedup();
        ys.len() as f64
    };
    let force_per_pa: f64 = w.zones[0].particles.iter().map(|p| p.1.x.abs()).sum();
    let c0 = (young / rho).sqrt();
    let c_strip = c0 * (1.0 - 1.0 / (5.0 * rows)).sqrt();
    let c_ps = (young / (rho * (1.0 - nu * nu))).sqrt();
    let plateau = peak * tw / 2.0 * force_per_pa / (mass / 1.0 * c_strip);
    let t = s.col("time");
    let (ua, ub) = (
        s.col("monitor.a.displacement.x"),
        s.col("monitor.b.displacement.x"),
    );
    let c = 0.3 / (crossing(&t, &ub, 0.5 * plateau) - crossing(&t, &ua, 0.5 * plateau));
    let ua_end = *ua.last().unwrap();
    println!(
        "lattice_wave: {rows} rows, mass {mass:.4e} kg, force/Pa {force_per_pa:.4e} m²; speed {c:.2} m/s vs c_0 √(1 − 1/5n) \
         {c_strip:.2} ({:+.2e}, tol 1e-2); c_0 {c0:.2} ({:+.2e}); plane-stress c_L {c_ps:.2} ({:+.2e}); plateau at \
         x = 0.15 m {ua_end:.4e} m vs I F₁/(μc) {plateau:.4e} ({:+.2e}, tol 1e-2)",
        c / c_strip - 1.0,
        c / c0 - 1.0,
        c / c_ps - 1.0,
        ua_end / plateau - 1.0
    );
    oracle::report(
        "DEM-WAVE",
        "verify_scenes::lattice_wave:speed",
        "1e-2",
        format!("{:.2e}", (c / c_strip - 1.0).abs()),
    );
    oracle::report(
        "BLA-IMP",
        "verify_scenes::lattice_wave:plateau",
        "1e-2",
        format!("{:.2e}", (ua_end / plateau - 1.0).abs()),
    );
    assert!((c / c_strip - 1.0).abs() <= 0.01, "speed {c}");
    assert!((c / c0 - 1.0).abs() > 0.01 || (c / c_ps - 1.0).abs() > 0.01);
    assert!((ua_end / plateau - 1.0).abs() <= 0.01, "plateau {ua_end}");
}

/// box_pulse: the 3D tet path (fixed base, Friedlander pulse on top); its oracle here is the
/// energy account only (FEM-EN-2), the tet kernel's own oracles are FEM-DT-1/-2, FEM-MOD-1
/// and FEM-PT in tests/fem_verification.rs.
#[test]
fn box_pulse() {
    let (s, _) = check("box_pulse", "");
    let ke = s.col("energy.kinetic");
    assert!(ke.iter().any(|&k| k > 0.0), "nothing moved");
}
