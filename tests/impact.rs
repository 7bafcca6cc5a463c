//! Oracles: CPL-IMP, STB-1.
//!
//! CPL-IMP (docs/verification.md §3.5) and STB-1 (§7): a rigid particle hits the free end of a long
//! elastic FE bar through the particle–face contact (`src/contact.rs`).
//!
//! Set-up: a steel strip of one row of right-diagonal triangles, ν = 0 in plane stress (so it
//! carries a 1D wave), fixed at its far end, which is so far away that no wave comes back within
//! the window; a single unbonded disc of the same steel with ν = 1/3 (hexagonal-lattice
//! k_T = 0: the contact has no tangential spring and the disc does not spin) flies at v0 into
//! the middle of the bar's end face. No damping, no bulk viscosity. Before the reflection
//! returns the bar end is a dashpot of impedance Z = ρcA (A = height × thickness), so the
//! contact force obeys F'' + (k/Z) F' + (k/M) F = 0, F(0) = 0, F'(0) = k v0, with k the disc's
//! k_n and M its mass. The oracle integrates that ODE (RK4, checked against the closed form in
//! the underdamped case) for the actual k, M, ρ, c, A; the runs must match its peak force and
//! its impulse (the disc's momentum change) within 2 % with h ≤ c·t_rise/10, and conserve the
//! momentum of disc + bar to 1e-12.

use demfem::error::Error;
use demfem::scene::{build::build, Scene};
use demfem::step::{prime, Stepper};
use demfem::world::World;
use std::path::Path;
#[path = "common/oracle.rs"]
mod oracle;

const RHO: f64 = 7850.0;
const YOUNG: f64 = 200e9;
const THICK: f64 = 0.01;
/// Disc radius (m); the bar is as high as the disc's diameter.
const R: f64 = 0.005;
const V0: f64 = 2.0;
/// Initial gap between the disc and the bar end (m).
const GAP: f64 = 0.02 * R;

/// The scene: bar [0, len] × [0, 2R] in `nx` × `ny` cells, disc centred at (−R − gap, R).
fn scene_rows(len: f64, nx: usize, ny: usize, gap: f64) -> Scene {
    let h = 2.0 * R;
    let text = format!(
        r#"
[scene]
name = "impact"
dimension = 2
thickness = {THICK}
plane = "stress"
end_time = 1.0
output_interval = 1.0

[solver]
bulk_viscosity = {{ linear = 0.0, quadratic = 0.0 }}

[[material]]
name = "bar"
density = {RHO}
young = {YOUNG}
poisson = 0.0

[[material]]
name = "disc"
density = {RHO}
young = {YOUNG}
poisson = 0.3333333333333333
friction = 0.0
damping_ratio = 0.0

[[body]]
name = "bar"
material = "bar"
method = "fem"
mesh = {{ generator = "rectangle", origin = [0.0, 0.0], size = [{len}, {h}], cells = [{nx}, {ny}] }}

[[body]]
name = "disc"
material = "disc"
method = "dem"
bonded = false
particle_radius = {R}
mesh = {{ generator = "rectangle", origin = [{x0}, 0.0], size = [{h}, {h}], cells = [1, 1] }}
initial_velocity = [{V0}, 0.0]

[[support]]
body = "bar"
faces = {{ group = "right" }}
"#,
        x0 = -2.0 * R - gap,
    );
    Scene::parse(&text, Path::new("<test>")).expect("impact scene parses")
}

/// The world, with the disc's mass and contact stiffness scaled by `mass_factor`, `k_factor`
/// (k_T forced to 0) and the energy account re-primed for them.
fn world(len: f64, nx: usize, mass_factor: f64, k_factor: f64) -> World {
    world_rows(len, nx, 1, mass_factor, k_factor)
}

fn world_rows(len: f64, nx: usize, ny: usize, mass_factor: f64, k_factor: f64) -> World {
    let (mut w, _) = build(&scene_rows(len, nx, ny, GAP)).expect("impact scene builds");
    {
        let d = w.dem.as_mut().expect("disc");
        assert_eq!(d.len(), 1, "the disc body holds exactly one particle");
        assert!(
            d.ks[0].abs() <= 1e-9 * d.kn[0],
            "ν = 1/3 gives k_T = 0, got {}",
            d.ks[0]
        );
        d.ks[0] = 0.0;
        d.kn[0] *= k_factor;
        d.mass[0] *= mass_factor;
        d.inertia[0] *= mass_factor;
        d.v[0].x = V0;
        d.rebuild();
    }
    if let Some(c) = w.contact.as_mut() {
        c.stale = true;
    }
    assert!(w.contact.is_some(), "disc and bar are in contact");
    prime(&mut w);
    w
}

/// F(t) of F'' + (k/Z)F' + (k/M)F = 0 by RK4: (peak, impulse up to `t_end` or to the first
/// F = 0, time of the peak, contact duration or t_end).
fn ode(k: f64, m: f64, z: f64, t_end: f64) -> (f64, f64, f64, f64) {
    let n = 400_000usize;
    let dt = t_end / n as f64;
    let rhs = |f: f64, g: f64| (g, -(k / z) * g - (k / m) * f);
    let (mut f, mut g) = (0.0, k * V0);
    let (mut peak, mut t_peak, mut imp) = (0.0f64, 0.0, 0.0);
    for i in 0..n {
        let (a1, b1) = rhs(f, g);
        let (a2, b2) = rhs(f + 0.5 * dt * a1, g + 0.5 * dt * b1);
        let (a3, b3) = rhs(f + 0.5 * dt * a2, g + 0.5 * dt * b2);
        let (a4, b4) = rhs(f + dt * a3, g + dt * b3);
        let f1 = f + dt / 6.0 * (a1 + 2.0 * a2 + 2.0 * a3 + a4);
        let g1 = g + dt / 6.0 * (b1 + 2.0 * b2 + 2.0 * b3 + b4);
        if f1 < 0.0 {
            // Contact ends at the zero crossing (linear in the last step).
            let s = f / (f - f1);
            imp += 0.5 * f * s * dt;
            return (peak, imp, t_peak, (i as f64 + s) * dt);
        }
        imp += 0.5 * (f + f1) * dt;
        f = f1;
        g = g1;
        if f > peak {
            peak = f;
            t_peak = (i + 1) as f64 * dt;
        }
    }
    (peak, imp, t_peak, t_end)
}

/// Closed form of the underdamped case: (peak, impulse, time of peak).
fn closed_form(k: f64, m: f64, z: f64) -> Option<(f64, f64, f64)> {
    let beta = k / (2.0 * z);
    let wd2 = k / m - beta * beta;
    if wd2 <= 0.0 {
        return None;
    }
    let wd = wd2.sqrt();
    let tp = (wd / beta).atan() / wd;
    let peak = k * V0 / wd * (-beta * tp).exp() * (wd * tp).sin();
    let imp = m * V0 * (1.0 + (-beta * std::f64::consts::PI / wd).exp());
    Some((peak, imp, tp))
}

struct Run {
    peak: f64,
    impulse: f64,
    t_start: f64,
    t_end: f64,
    momentum_err: f64,
    balance_max: f64,
    steps: u64,
    dt: f64,
}

fn momentum(w: &World) -> f64 {
    let f = w.fem.as_ref().unwrap();
    let d = w.dem.as_ref().unwrap();
    let pf: f64 = f.mass.iter().zip(&f.v).map(|(m, v)| m * v.x).sum();
    pf + d.mass[0] * d.v[0].x
}

/// Steps until the contact has ended (underdamped) or until `window` after its start.
fn run(w: &mut World, window: f64, t_max: f64) -> Result<Run, Error> {
    let c = w.fem.as_ref().unwrap().materials[0].wave_speed;
    let len = w
        .fem
        .as_ref()
        .unwrap()
        .x0
        .iter()
        .map(|x| x.x)
        .fold(0.0, f64::max);
    let mut st = Stepper::new();
    let p0 = momentum(w);
    let m = w.dem.as_ref().unwrap().mass[0];
    let (mut peak, mut t_start, mut ended) = (0.0f64, f64::NAN, false);
    let mut momentum_err: f64 = 0.0;
    let mut balance_max: f64 = 0.0;
    let mut steps = 0;
    // Element columns between the loaded end and the support: the discrete signal reaches
    // the support after that many force evaluations, whatever c says (a stiff contact makes
    // the step, and so that time, far shorter than L/c on a coarse strip).
    let columns = {
        let mut xs: Vec<i64> = w
            .fem
            .as_ref()
            .unwrap()
            .x0
            .iter()
            .map(|x| (x.x * 1e9).round() as i64)
            .collect();
        xs.sort();
        xs.dedup();
        xs.len() - 1
    };
    let mut since_contact = 0usize;
    let mut dt_min = f64::INFINITY;
    let t_max = t_max + GAP / V0;
    while w.time < t_max {
        let dt = w.step_size();
        dt_min = dt_min.min(dt);
        st.subcycle(w, dt)?;
        steps += 1;
        let d = w.dem.as_ref().unwrap();
        // dem.f holds the contact force of the evaluation at the start of the subcycle.
        let f = -d.f[0].x;
        let t_n = w.time - dt;
        if f > 0.0 && t_start.is_nan() {
            // Contact started between the last two evaluations: overlap δ = v0 (t − t0).
            let fc = w.contact.as_ref().unwrap();
            let gap = fc.cand.first().map_or(0.0, |c| c.gap);
            t_start = t_n - gap / V0;
        }
        peak = peak.max(f);
        // Momentum of disc + bar is conserved until the wave reaches the fixed end; the
        // dispersive precursor of a sharp front gets there from ≈ 0.85 L/c on.
        if !t_start.is_nan() {
            since_contact += 1;
        }
        if t_start.is_nan() || (t_n - t_start < 0.75 * len / c && since_contact < columns) {
            momentum_err = momentum_err.max((momentum(w) - p0).abs() / p0.abs());
        }
        if w.energy.scale() > 0.0 {
            balance_max = balance_max.max(w.energy.balance_error().abs());
        }
        if !t_start.is_nan() && f == 0.0 && w.dem.as_ref().unwrap().v[0].x < 0.0 {
            ended = true;
        }
        if ended || (!t_start.is_nan() && t_n - t_start >= window) {
            break;
        }
    }
    let d = w.dem.as_ref().unwrap();
    Ok(Run {
        peak,
        impulse: m * (V0 - d.v[0].x),
        t_start,
        t_end: w.time,
        momentum_err,
        balance_max,
        steps,
        dt: dt_min,
    })
}

fn check(name: &str, len: f64, nx: usize, mass_factor: f64, window: f64) {
    check_rows(name, len, nx, 1, mass_factor, window)
}

fn check_rows(name: &str, len: f64, nx: usize, ny: usize, mass_factor: f64, window: f64) {
    let mut w = world_rows(len, nx, ny, mass_factor, 1.0);
    let (k, m) = {
        let d = w.dem.as_ref().unwrap();
        (d.kn[0], d.mass[0])
    };
    let f = w.fem.as_ref().unwrap();
    let c = f.materials[0].wave_speed;
    let area = 2.0 * R * THICK;
    let z = RHO * c * area;
    let h = len / nx as f64;
    let ratio = z / (k * m).sqrt();
    // Window: to the end of contact, at most the given one (in units of M/Z for overdamped).
    let t_ode = window.min(1.9 * len / c);
    let (peak, imp, t_peak, t_contact) = ode(k, m, z, t_ode);
    if let Some((p2, i2, tp2)) = closed_form(k, m, z) {
        assert!(
            (p2 - peak).abs() <= 1e-6 * p2,
            "RK4 peak {peak} vs closed form {p2}"
        );
        assert!(
            (i2 - imp).abs() <= 1e-5 * i2,
            "RK4 impulse {imp} vs closed form {i2}"
        );
        assert!((tp2 - t_peak).abs() <= 1e-4 * tp2);
    }
    let cfl = c * t_peak / h;
    assert!(
        cfl >= 10.0,
        "{name}: h = {h:.3e} m is not ≤ c·t_rise/10 (c·t_rise/h = {cfl:.1})"
    );
    assert!(
        t_contact + 0.1 * t_peak < 2.0 * len / c,
        "{name}: the reflection would return within the window"
    );
    let r = run(&mut w, t_contact, 2.0 * len / c).expect("impact run is stable");
    let e_peak = r.peak / peak - 1.0;
    let e_imp = r.impulse / imp - 1.0;
    println!(
        "CPL-IMP {name}: Z/√(kM) = {ratio:.4}, h = {h:.3e} m, c·t_rise/h = {cfl:.1}, dt = {:.3e} s, steps = {}",
        r.dt, r.steps
    );
    println!(
        "  peak F: run {:.6e} N, ODE {:.6e} N (F/(Z v0) = {:.4}), error {:+.3e}",
        r.peak,
        peak,
        peak / (z * V0),
        e_peak
    );
    println!(
        "  impulse: run {:.6e} N·s, ODE {:.6e} N·s (I/(M v0) = {:.4}), error {:+.3e}",
        r.impulse,
        imp,
        imp / (m * V0),
        e_imp
    );
    println!(
        "  contact {:.4e} s (ODE {:.4e} s) from t0 = {:.4e} s; momentum drift {:.2e}; max |balance| {:.2e}; end t = {:.4e} s",
        r.t_end - r.t_start,
        t_contact,
        r.t_start,
        r.momentum_err,
        r.balance_max,
        r.t_end
    );
    assert!(
        e_peak.abs() <= 0.02,
        "{name}: peak force error {e_peak:+.4}"
    );
    assert!(e_imp.abs() <= 0.02, "{name}: impulse error {e_imp:+.4}");
    assert!(
        r.momentum_err <= 1e-12,
        "{name}: momentum of disc + bar drifts by {:.3e}",
        r.momentum_err
    );
}

#[test]
fn impact_natural_disc() {
    // The disc as built: k = 1.5Et/√3, M = ρ(√3/2)d²t, so Z/√(kM) = 2/√3 (ζ = 0.433) and
    // t_rise = 1.25 d/c. h = d/20.
    check("natural (ζ = 0.43)", 0.1, 200, 1.0, f64::INFINITY);
}

#[test]
fn impact_light_disc() {
    // Mass × (2/√3 / 5)²: Z/√(kM) = 5 (ζ = 0.1), the reference case 0.1725 / 1.7292.
    let f = (2.0 / 3f64.sqrt() / 5.0).powi(2);
    check("light (Z/√(kM) = 5)", 0.04, 240, f, f64::INFINITY);
}

#[test]
fn impact_heavy_disc() {
    // Mass × (2/√3 / 0.2)²: Z/√(kM) = 0.2 (ζ = 2.5, overdamped): the force decays from
    // ≈ 0.90 Z v0 with the rigid-mass time constant M/Z; window 5 M/Z < L/c.
    let f = (2.0 / 3f64.sqrt() / 0.2).powi(2);
    let m = RHO * 3f64.sqrt() / 2.0 * (2.0 * R).powi(2) * THICK * f;
    let c = (YOUNG / RHO).sqrt();
    let tau = m / (RHO * c * 2.0 * R * THICK);
    check("heavy (Z/√(kM) = 0.2)", 1.6, 1280, f, 5.0 * tau);
}

/// STB-1 run: (run, final balance error after the contact, or the error that stopped it).
fn stb1_run(nx: usize, safety: f64, guard: bool) -> (Result<Run, Error>, f64) {
    let len = 0.1;
    let mut w = world(len, nx, 1.0, 100.0);
    w.settings.dt_safety = safety;
    if !guard {
        w.settings.energy_guard = f64::INFINITY;
    }
    let c = w.fem.as_ref().unwrap().materials[0].wave_speed;
    let r = run(&mut w, f64::INFINITY, 2.0 * len / c);
    (r, w.energy.balance_error())
}

/// STB-1: a contact 100× stiffer than the disc's own (k_n = 87 Et; the strip's end column has
/// EA/h = 20 Et). With the code's step (which includes 2/√(k_n(1/m_p + 1/m_node))) the impact
/// runs through, and its energy balance after the contact is within 1 %; with the step fixed
/// at the FEM-only estimate the energy guard stops the run.
#[test]
fn stb1_stiff_contact() {
    let len = 0.1;
    let nx = 200;
    let w = world(len, nx, 1.0, 100.0);
    let kn = w.dem.as_ref().unwrap().kn[0];
    let fem_dt = w.settings.dt_safety * w.fem.as_ref().unwrap().stable_dt();
    let (r, final_err) = stb1_run(nx, 0.9, true);
    let r = r.expect("stiff contact with the code's step");
    println!(
        "STB-1: k_n = {kn:.3e} N/m = {:.1} E t = {:.2} EA/h; FEM step {fem_dt:.3e} s, code's step {:.3e} s",
        kn / (YOUNG * THICK),
        kn / (YOUNG * THICK * 2.0 * R * nx as f64 / len),
        r.dt
    );
    println!(
        "  code's step: ran through; balance error after the contact {final_err:+.3e} (largest during the contact {:.3e}), momentum drift {:.2e}",
        r.balance_max, r.momentum_err
    );
    assert!(r.dt < 0.6 * fem_dt, "the contact must lower the step");
    assert!(final_err.abs() < 0.01, "energy balance {final_err:.3e}");
    assert!(r.momentum_err <= 1e-12);
    let mut w2 = world(len, nx, 1.0, 100.0);
    w2.settings.dt_fixed = Some(fem_dt);
    let c = w2.fem.as_ref().unwrap().materials[0].wave_speed;
    match run(&mut w2, f64::INFINITY, 2.0 * len / c) {
        Err(Error::Unstable {
            time,
            entity,
            quantity,
        }) => println!(
            "  FEM-only step {fem_dt:.3e} s: stopped {:.1} steps of {fem_dt:.2e} s after first contact ({entity}: {quantity})",
            (time - GAP / V0) / fem_dt
        ),
        Err(e) => panic!("expected Error::Unstable, got {e}"),
        Ok(r) => panic!(
            "expected the energy guard to trip at the FEM-only step, run ended with balance {:.3e}",
            r.balance_max
        ),
    }
}

/// STB-1 with elements as large as the disc (square cells, k_n = 100× the disc's = 87 Et ≈
/// 100 k_FE, the end node a fifth of the disc's mass): the code's step keeps the run bounded,
/// but the contact starts and ends within steps of ω_cΔt ≈ 1.8 (ω_c² = k_n(1/m_p + 1/m_node)),
/// and the first sampled overlap books up to (ω_pΔt)²/4 of the impact energy (ω_p² = k_n/m_p,
/// the leapfrog energy oscillation of §1.6): 7.6 % here, beyond the 1 % of STB-1 and the 5 %
/// guard. Asserted: the guarded run stops with the energy guard named (Error::Unstable); the
/// unguarded run stays bounded with its largest balance error within that sampling bound
/// (ω_pΔt)²/4 (+2 % for the node's own motion during the first contact step), and conserves
/// momentum to 1e-12; at dt_safety 0.2 it is below STB-1's 1 %.
#[test]
fn stb1_stiff_contact_coarse_mesh() {
    let nx = 10;
    let (guarded, _) = stb1_run(nx, 0.9, true);
    let (r, final_err) = stb1_run(nx, 0.9, false);
    let r = r.expect("bounded without the guard");
    let (fine, fine_err) = stb1_run(nx, 0.2, true);
    let fine = fine.expect("runs at dt_safety 0.2");
    let w = world(0.1, nx, 1.0, 100.0);
    let d = w.dem.as_ref().unwrap();
    let wp = (d.kn[0] / d.mass[0]).sqrt();
    let bound = (wp * r.dt).powi(2) / 4.0;
    println!(
        "STB-1 coarse: code's step {:.3e} s (ω_pΔt = {:.3}, (ω_pΔt)²/4 = {bound:.3e}): {}",
        r.dt,
        wp * r.dt,
        match &guarded {
            Ok(_) => "ran through".to_string(),
            Err(e) => format!("stopped: {e}"),
        }
    );
    println!(
        "  without the guard: largest balance error {:.3e}, after the contact {final_err:+.3e}; at dt_safety 0.2 (step {:.3e} s): largest {:.3e}, after {fine_err:+.3e}",
        r.balance_max, fine.dt, fine.balance_max
    );
    match guarded {
        Err(Error::Unstable { quantity, .. }) => {
            assert!(quantity.contains("energy"), "the guard names {quantity}")
        }
        Err(e) => panic!("expected the energy guard, got {e}"),
        Ok(g) => panic!(
            "expected the energy guard to stop the run, it ran through (balance {:.3e})",
            g.balance_max
        ),
    }
    oracle::report(
        "STB-1",
        "stb1_stiff_contact_coarse_mesh",
        format!("(ω_pΔt)²/4·1.02={:.3e}", 1.02 * bound),
        format!("{:.3e}", r.balance_max),
    );
    assert!(
        r.balance_max <= 1.02 * bound,
        "bounded by the sampling error: {:.3e} > {:.3e}",
        r.balance_max,
        1.02 * bound
    );
    assert!(r.momentum_err <= 1e-12);
    assert!(fine.balance_max < 0.01 && fine_err.abs() < 0.01);
}

/// The disc hits a two-row strip right at the node between the two end segments: both faces
/// have their closest point there, and the disc must feel k_nδ once, not once per face.
#[test]
fn impact_on_a_vertex() {
    let mut w = world_rows(0.1, 200, 2, 1.0, 1.0);
    let kn = w.dem.as_ref().unwrap().kn[0];
    let mut st = Stepper::new();
    let (mut n_contact, mut worst) = (0, 0.0f64);
    let p0 = momentum(&w);
    let mut drift: f64 = 0.0;
    for _ in 0..900 {
        let dt = w.step_size();
        st.subcycle(&mut w, dt).expect("stable");
        let c = w.contact.as_ref().unwrap();
        let delta = c
            .cand
            .iter()
            .map(|c| c.gap)
            .fold(f64::NEG_INFINITY, f64::max);
        let f = w.dem.as_ref().unwrap().f[0].norm();
        if delta > 0.0 {
            assert!(c.cand.iter().filter(|c| c.gap > 0.0).count() == 2);
            n_contact += 1;
            worst = worst.max((f / (kn * delta) - 1.0).abs());
        }
        drift = drift.max((momentum(&w) - p0).abs() / p0);
    }
    println!(
        "vertex impact: {n_contact} steps in contact with both end faces within reach; max |F/(k_n δ) − 1| = {worst:.2e}; momentum drift {drift:.2e}"
    );
    assert!(n_contact > 50);
    assert!(
        worst <= 1e-9,
        "force {worst:.3e} off k_n δ (double counting)"
    );
    assert!(drift <= 1e-12);
}

/// The STB-1 configurations measured (`make validate`). Asserted for every row: the run is
/// bounded (the code's step includes the contact mode) and the momentum of disc + bar is
/// conserved to 1e-12 (until the discrete signal reaches the support); for the rows within
/// STB-1's scope (k_n ≤ 100× the disc's) the balance after the contact is within STB-1's 1 %.
/// The largest error during the contact is reported with the leapfrog sampling bound
/// (ω_pΔt)²/4. FAILS (documented, issue 20) on the coarse strip (nx = 10, elements as large
/// as the disc) at dt_safety 0.9: +4.3 % (k × 100), +2.6 % (mass × 33.3), −1.0 % (ζ = 0.1)
/// after the contact — the accuracy error of `stb1_stiff_contact_coarse_mesh`, not an
/// instability (bounded, momentum exact; dt_safety 0.2 is within 1 %).
#[test]
#[ignore = "a table of 16 runs; make validate"]
fn stb1_table() {
    println!("nx   mass×  k×    ζ    safety step       largest|err| after      (ω_pΔt)²/4");
    let mut bad = vec![];
    for &(nx, mf, kf, zeta, safety) in &[
        (200, 1.0, 1.0, 0.0, 0.9),
        (200, 1.0, 100.0, 0.0, 0.9),
        (400, 1.0, 100.0, 0.0, 0.9),
        (800, 1.0, 100.0, 0.0, 0.9),
        (200, 1.0, 2300.0, 0.0, 0.9),
        (200, 33.3, 100.0, 0.0, 0.9),
        (200, 33.3, 2300.0, 0.0, 0.9),
        (10, 1.0, 100.0, 0.0, 0.9),
        (10, 33.3, 100.0, 0.0, 0.9),
        (10, 1000.0, 100.0, 0.0, 0.9),
        (200, 1.0, 100.0, 0.1, 0.9),
        (200, 1.0, 2300.0, 0.1, 0.9),
        (10, 1.0, 100.0, 0.1, 0.9),
        (200, 1.0, 100.0, 0.0, 0.2),
        (200, 1.0, 2300.0, 0.0, 0.2),
        (10, 1.0, 100.0, 0.0, 0.2),
    ] {
        let len = 0.1;
        let mut w = world(len, nx, mf, kf);
        w.dem.as_mut().unwrap().materials[1].damping_ratio = zeta;
        w.settings.energy_guard = f64::INFINITY;
        w.settings.dt_safety = safety;
        let wp = {
            let d = w.dem.as_ref().unwrap();
            (d.kn[0] / d.mass[0]).sqrt()
        };
        let c = w.fem.as_ref().unwrap().materials[0].wave_speed;
        let row = format!("{nx:<4} {mf:<6} {kf:<5} {zeta:<4} {safety:<4}");
        match run(&mut w, f64::INFINITY, 2.0 * len / c) {
            Ok(r) => {
                let bound = (wp * r.dt).powi(2) / 4.0;
                let after = w.energy.balance_error();
                println!(
                    "{row} {:.3e}  {:.3e}  {after:+.3e}  {bound:.3e}",
                    r.dt, r.balance_max
                );
                oracle::report_row(
                    "STB-1",
                    &format!("stb1_table:nx={nx},m={mf},k={kf},zeta={zeta},f={safety}"),
                    if kf <= 100.0 {
                        "after 1e-2"
                    } else {
                        "after (reported)"
                    },
                    format!(
                        "{:.2e} (largest {:.2e}, (ω_pΔt)²/4 {bound:.2e})",
                        after.abs(),
                        r.balance_max
                    ),
                    kf > 100.0 || after.abs() <= 0.01,
                );
                if kf <= 100.0 && after.abs() > 0.01 {
                    bad.push(format!("{row}: after the contact {after:+.3e}"));
                }
                if r.momentum_err > 1e-12 {
                    bad.push(format!("{row}: momentum drift {:.2e}", r.momentum_err));
                }
            }
            Err(e) => {
                println!("{row} ERR {e}");
                bad.push(format!("{row}: stopped: {e}"));
            }
        }
    }
    assert!(
        bad.is_empty(),
        "STB-1 rows off their oracle:\n{}",
        bad.join("\n")
    );
}
