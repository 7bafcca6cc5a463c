//! Oracles: STB-2, STB-3, STB-5, STB-7, WP-3-style full-DEM reference for a converted monitor.
//!
//! Stability matrix cases of docs/verification.md §7 not pinned elsewhere (STB-2, STB-3, STB-5,
//! STB-7), and the monitor of a converted region (found by the work–precision study). Where
//! the other cases live: docs/stability.md.

use demfem::scene::{build, Scene};
use demfem::step::{prime, Stepper};
use demfem::world::World;
use std::path::Path;
#[path = "common/oracle.rs"]
mod oracle;

fn world_of(text: &str) -> World {
    let sc = Scene::parse(text, Path::new("stability.toml")).expect("scene parses");
    let (mut w, _) = build::build(&sc).expect("scene builds");
    prime(&mut w);
    w
}

fn out(w: &World, name: &str) -> f64 {
    w.outputs()
        .iter()
        .find(|(n, _)| n == name)
        .unwrap_or_else(|| panic!("no output {name}"))
        .1
}

fn all_finite(w: &World) -> bool {
    w.outputs().iter().all(|(_, v)| v.is_finite())
}

// ---------------------------------------------------------------------------------------------
// STB-2: the same physical problem with particles r and r/2.

/// A bonded DEM strip 1 m × 0.1 m (ν = 0: hex lattice with k_s = k_n, an exact 1D bar in plane
/// stress), a cos-bell pressure of 100 µs on its left end, two monitors on lattice sites of an
/// even middle row near x = 0.3 and 0.7 m.
fn strip(r: f64) -> (String, [f64; 2]) {
    let d = 2.0 * r;
    let dy = d * 3f64.sqrt() / 2.0;
    let ny = ((0.1 - 2.0 * r) / dy).floor() as usize + 1;
    let j = 2 * ((ny - 1) as f64 / 4.0).round() as usize;
    let y = r + j as f64 * dy;
    let site = |x: f64| r + ((x - r) / d).round() * d;
    let (x1, x2) = (site(0.3), site(0.7));
    let n = (1.0 / d).round() as usize;
    let text = format!(
        r#"[scene]
name = "stb2"
dimension = 2
thickness = 0.01
plane = "stress"
end_time = 3e-4
output_interval = 1e-5
[solver]
parallel = false
[[material]]
name = "c"
density = 2400.0
young = 30e9
poisson = 0.0
tensile_strength = 1e9
shear_strength = 1e9
damping_ratio = 0.0
[[body]]
name = "strip"
material = "c"
method = "dem"
particle_radius = {r}
mesh = {{ generator = "rectangle", origin = [0.0, 0.0], size = [1.0, 0.1], cells = [{n}, 5] }}
[[zone]]
name = "end"
body = "strip"
faces = {{ group = "left" }}
history = {{ cos_bell = {{ peak = 10e6, width = 1e-4 }} }}
[[monitor]]
name = "a"
point = [{x1}, {y}]
[[monitor]]
name = "b"
point = [{x2}, {y}]
"#
    );
    (text, [x1, x2])
}

/// Time at which a monitor's x-displacement first reaches half of `level` (linear
/// interpolation between subcycles).
fn half_time(hist: &[(f64, f64)], level: f64) -> f64 {
    let h = 0.5 * level;
    for w in hist.windows(2) {
        let ((t0, u0), (t1, u1)) = (w[0], w[1]);
        if u0 < h && u1 >= h {
            return t0 + (h - u0) / (u1 - u0) * (t1 - t0);
        }
    }
    panic!("level never reached");
}

/// E from the lattice wave speed c = Δx/Δt between the two stations' 50 % arrivals of the
/// displacement plateau (the plateau I/(ρc) of d'Alembert), E = ρ c².
fn strip_modulus(r: f64) -> (f64, f64, f64) {
    let (text, [x1, x2]) = strip(r);
    let mut w = world_of(&text);
    let dt = w.step_size();
    let mut st = Stepper::new();
    let (mut ha, mut hb) = (vec![], vec![]);
    while w.time < 3e-4 - 1e-12 {
        st.advance(&mut w, 1e-6).expect("bounded");
        let ua = w.monitor_displacement(&w.monitors[0]).x;
        let ub = w.monitor_displacement(&w.monitors[1]).x;
        ha.push((w.time, ua));
        hb.push((w.time, ub));
    }
    // Plateau: impulse per area of the cos-bell over ρc.
    let rho: f64 = 2400.0;
    let c0 = (30e9 / rho).sqrt();
    let plateau = 10e6 * 0.5 * 1e-4 / (rho * c0);
    let c = (x2 - x1) / (half_time(&hb, plateau) - half_time(&ha, plateau));
    (rho * c * c, hb.last().unwrap().1 / plateau, dt)
}

/// STB-2: particles r = 5 mm and 2.5 mm give the same Young's modulus within 3 % (measured
/// dynamically from the wave speed), the stable step halves, and the same lattice tensile strength within 5 %
/// (docs/verification.md §2.6: σ_t,x = 2√3 R_n (k_n + k_s)/(d t (3k_n + k_s)) from the built
/// bonds; bond strengths must scale with r in 2D).
#[test]
fn stb2_halving_the_particles_keeps_modulus_and_strength() {
    let (e1, p1, dt1) = strip_modulus(0.005);
    let (e2, p2, dt2) = strip_modulus(0.0025);
    // k_n ∝ E r and m ∝ r² (2D): the stable step scales with r, so halving r doubles the
    // subcycles (cost ∝ r⁻³ here) but nothing else changes.
    println!(
        "STB-2: stable step {dt1:.6e} s (r = 5 mm), {dt2:.6e} s (2.5 mm): ratio {:.6}",
        dt2 / dt1
    );
    assert!((dt2 / dt1 - 0.5).abs() <= 1e-9);
    let e0 = 30e9;
    println!(
        "STB-2: E(r = 5 mm) = {:.4e} ({:+.3} %), E(r = 2.5 mm) = {:.4e} ({:+.3} %), change {:+.3} %; plateau/theory {p1:.4}, {p2:.4}",
        e1,
        100.0 * (e1 / e0 - 1.0),
        e2,
        100.0 * (e2 / e0 - 1.0),
        100.0 * (e2 / e1 - 1.0)
    );
    assert!((e2 / e1 - 1.0).abs() <= 0.03);
    // Against the material's E only as a sanity bound: the 50 % arrival of a 100 µs pulse is
    // biased by the lattice dispersion and the ragged loaded face (DEM-WAVE asserts c within
    // 1 % with a cleaner protocol), so 5 % here.
    assert!((e1 / e0 - 1.0).abs() <= 0.05 && (e2 / e0 - 1.0).abs() <= 0.05);
    let sig = |r: f64| {
        let (text, _) = strip(r);
        let w = world_of(&text);
        let d = w.dem.as_ref().unwrap();
        let b = &d.bonds[d.bonds.len() / 2];
        let t = 0.01;
        2.0 * 3f64.sqrt() * b.rn * (b.kn + b.ks) / (2.0 * r * t * (3.0 * b.kn + b.ks))
    };
    let (s1, s2) = (sig(0.005), sig(0.0025));
    println!("STB-2: lattice σ_t,x {s1:.6e} Pa (r = 5 mm), {s2:.6e} Pa (2.5 mm)");
    assert!((s2 / s1 - 1.0).abs() <= 0.05);
    assert!(
        (s1 / 1e9 - 1.0).abs() <= 0.05,
        "calibrated to the material's tensile strength"
    );
}

// ---------------------------------------------------------------------------------------------
// STB-3: 10× overpressure.

/// A free (unsupported) body 0.4 m × 0.2 m of concrete, 6 GPa triangular pulse of 20 µs on its
/// left face, `method` dem, fem or adaptive. The total linear momentum after the pulse must be
/// ∫pA dt = ½ p t_d · H · thickness within 1 % whenever the run completes; a run that stops must
/// stop with a named cause and finite outputs.
/// Largest overlap ratio δ/(r_i + r_j) over the active pairs and bonds in compression, and the
/// smallest ratio of current to initial area over the active triangles (J; ≤ 0 = inverted).
fn overlap_and_jacobian(w: &World) -> (f64, f64) {
    let mut ov: f64 = 0.0;
    if let Some(d) = &w.dem {
        let pairs = d.pairs.iter().map(|p| (p.i, p.j));
        let bonds = d.bonds.iter().filter(|b| !b.broken).map(|b| (b.i, b.j));
        for (i, j) in pairs.chain(bonds) {
            let (i, j) = (i as usize, j as usize);
            if !(d.active[i] && d.active[j]) {
                continue;
            }
            let s = d.radius[i] + d.radius[j];
            ov = ov.max((s - (d.x[j] - d.x[i]).norm()) / s);
        }
    }
    let mut jmin = f64::INFINITY;
    if let Some(f) = &w.fem {
        for e in f.elems.iter().filter(|e| e.active) {
            let [a, b, c] = [0, 1, 2].map(|k| e.nodes[k] as usize);
            let area = |x: &dyn Fn(usize) -> nalgebra::Vector3<f64>| {
                let (u, v) = (x(b) - x(a), x(c) - x(a));
                0.5 * (u.x * v.y - u.y * v.x)
            };
            let a0 = area(&|k| f.x0[k]);
            let a1 = area(&|k| f.x0[k] + f.u[k]);
            jmin = jmin.min(a1 / a0);
        }
    }
    (ov, jmin)
}

/// What one STB-3 run gave: outcome, x-momentum, ∫pA dt up to the time reached, balance
/// error, largest overlap ratio, smallest element area ratio, time reached.
struct Over {
    res: Result<(), String>,
    p: f64,
    expected: f64,
    bal: f64,
    ov: f64,
    jmin: f64,
    t: f64,
}

fn overpressure(method: &str, peak: f64) -> Over {
    let text = format!(
        r#"[scene]
name = "stb3"
dimension = 2
thickness = 1.0
plane = "strain"
end_time = 6e-5
output_interval = 1e-6
[[material]]
name = "c"
density = 2400.0
young = 30e9
poisson = 0.2
tresca_strength = 30e6
tensile_strength = 3e6
shear_strength = 6e6
friction = 0.6
damping_ratio = 0.05
[[body]]
name = "b"
material = "c"
method = "{method}"
particle_radius = 0.005
mesh = {{ generator = "rectangle", origin = [0.0, 0.0], size = [0.4, 0.2], cells = [40, 20] }}
[[zone]]
name = "blast"
body = "b"
faces = {{ group = "left" }}
history = {{ triangle = {{ peak = {peak:e}, duration = 2e-5 }} }}
"#
    );
    let text = if method == "fem" {
        text.replace("particle_radius = 0.005\n", "")
    } else {
        text
    };
    let mut w = world_of(&text);
    let mut st = Stepper::new();
    let mut res = Ok(());
    let (mut ov, mut jmin) = (0.0f64, f64::INFINITY);
    while w.time < 6e-5 - 1e-12 {
        if let Err(e) = st.advance(&mut w, 1e-6) {
            res = Err(e.to_string());
            break;
        }
        assert!(
            all_finite(&w),
            "{method}: non-finite output at t = {}",
            w.time
        );
        let (o, j) = overlap_and_jacobian(&w);
        ov = ov.max(o);
        jmin = jmin.min(j);
    }
    // The small-strain FEM has no inversion guard (docs/stability.md): the area ratio is
    // asserted against the plane-wave bound in the test.
    println!(
        "STB-3 {method} {peak:e} Pa: largest overlap ratio δ/d {ov:.4}, smallest element area ratio {jmin:.4}"
    );
    let mut p = 0.0;
    if let Some(f) = &w.fem {
        p += (0..f.x0.len()).map(|i| f.mass[i] * f.v[i].x).sum::<f64>();
    }
    if let Some(d) = &w.dem {
        p += (0..d.len())
            .filter(|&i| d.active[i] && !d.slave[i])
            .map(|i| d.mass[i] * d.v[i].x)
            .sum::<f64>();
    }
    // ∫₀^t p A dt of the triangle (peak, t_d = 20 µs) on the 0.2 m × 1 m face.
    let (td, t) = (2e-5, w.time);
    let expected = peak
        * 0.2
        * if t < td {
            t - t * t / (2.0 * td)
        } else {
            0.5 * td
        };
    Over {
        res,
        p,
        expected,
        bal: out(&w, "energy.balanceError"),
        ov,
        jmin,
        t,
    }
}

/// STB-3: 6 GPa, 10× the paper's peak, far beyond the linear model's validity (without the
/// overlap guard the particles reach δ/d = 0.31 here), ends bounded or stops with a named cause,
/// never with NaN. Each method's outcome is pinned: the small-strain FEM has nothing that
/// limits the load and must complete; full DEM must be stopped by the overlap guard (its
/// surface pairs pass δ/d = 0.2); at the paper's 600 MPa all three methods must complete.
/// A completed run has the delivered impulse ∫pA dt as its momentum within 1 % (§7: "momentum
/// delivered still = ∫pA dt"), a balance within the guard's 5 % and no overlap beyond 0.2. (A
/// stopped run is left as the failed subcycle left it — the FMU restores the state of before
/// the step — so its momentum is not asserted: full DEM stopped at 4 µs shows −11 %.) The smallest element area ratio
/// J of the FEM runs is bounded by the plane-wave strain of the load with the C < 1 overshoot
/// of FEM-BAR-2: J ≥ 1 − 1.29 p/M (M = λ + 2μ, plane strain), and J > 0 (no inversion).
#[test]
fn stb3_six_gpa_is_bounded_or_stopped_cleanly() {
    let (young, nu): (f64, f64) = (30e9, 0.2);
    let m_mod = young * (1.0 - nu) / ((1.0 + nu) * (1.0 - 2.0 * nu));
    for (peak, must_complete) in [(6e9, false), (6e8, true)] {
        for method in ["fem", "dem", "adaptive"] {
            let o = overpressure(method, peak);
            let dp = o.p / o.expected - 1.0;
            println!(
                "STB-3 {method} {peak:e} Pa: {} at t = {:.3e} s, momentum {:.6e} N·s vs ∫pA dt {:.6e} ({dp:+.3e}), balance {:.3e}, overlap {:.4}, J_min {:.4}",
                match &o.res {
                    Ok(()) => "completed".to_string(),
                    Err(e) => format!("stopped: {e}"),
                },
                o.t,
                o.p,
                o.expected,
                o.bal,
                o.ov,
                o.jmin
            );
            match (&o.res, method, must_complete) {
                (Ok(()), _, _) => {
                    oracle::report(
                        "STB-3",
                        &format!("stb3_six_gpa_is_bounded_or_stopped_cleanly:{method},{peak:e}"),
                        "momentum 1e-2",
                        format!("{:.2e}", dp.abs()),
                    );
                    assert!(dp.abs() <= 0.01, "{method}: momentum {dp:+.3e} off ∫pA dt");
                    assert!(
                        method != "dem" || must_complete,
                        "dem at 6 GPa must be stopped by the overlap guard"
                    );
                    assert!(o.bal.abs() <= 0.05, "{method}: balance");
                    assert!(
                        o.ov <= demfem::step::MAX_OVERLAP_RATIO,
                        "{method}: overlap {}",
                        o.ov
                    );
                }
                (Err(e), _, true) => panic!("{method} at {peak:e} Pa: {e}"),
                (Err(e), "fem", _) => panic!("fem at {peak:e} Pa must complete: {e}"),
                (Err(e), "dem", _) => assert!(
                    e.contains("overlap"),
                    "dem: the overlap guard must stop it: {e}"
                ),
                (Err(e), _, _) => assert!(
                    e.contains("overlap") || e.contains("energy") || e.contains("non-finite"),
                    "{method}: the stop names its cause: {e}"
                ),
            }
            if method == "fem" {
                let bound = 1.0 - 1.29 * peak / m_mod;
                oracle::report(
                    "STB-3",
                    &format!("stb3_six_gpa_is_bounded_or_stopped_cleanly:J_min,{peak:e}"),
                    format!("≥{bound:.4}"),
                    format!("{:.4}", o.jmin),
                );
                assert!(
                    o.jmin > 0.0 && o.jmin >= bound,
                    "J_min {} below {bound}",
                    o.jmin
                );
            }
        }
    }
}

// ---------------------------------------------------------------------------------------------
// STB-5: mass scaling.

const BAR: &str = r#"[scene]
name = "stb5"
dimension = 2
thickness = 0.01
plane = "stress"
end_time = 2e-4
output_interval = 1e-6
[solver]
bulk_viscosity = { linear = 0.0, quadratic = 0.0 }
[[material]]
name = "steel"
density = DENSITY
young = 200e9
poisson = 0.0
[[body]]
name = "bar"
material = "steel"
method = "fem"
mesh = { generator = "rectangle", origin = [0.0, 0.0], size = [1.0, 0.0025], cells = [400, 1] }
[[zone]]
name = "end"
body = "bar"
faces = { group = "left" }
history = { cos_bell = { peak = 100e6, width = 2e-5 } }
[[monitor]]
name = "mid"
point = [0.5, 0.0]
"#;

/// 50 % arrival time of the displacement plateau at the bar's mid point.
fn bar_arrival(density: f64) -> f64 {
    let mut w = world_of(&BAR.replace("DENSITY", &format!("{density:?}")));
    let mut st = Stepper::new();
    let mut hist = vec![];
    let c = (200e9 / density).sqrt();
    let plateau = 100e6 * 0.5 * 2e-5 / (density * c);
    while w.time < 1.6e-4 {
        st.advance(&mut w, 2e-7).expect("bounded");
        hist.push((w.time, w.monitor_displacement(&w.monitors[0]).x));
    }
    half_time(&hist, plateau)
}

/// STB-5: the solver has no mass scaling: the scene format refuses a mass-scaling key (unknown
/// keys are errors), the built model's mass is exactly ρV (no added mass, ΔM/M = 0), and the
/// test of §7 shows what scaling would do: uniformly scaled density (ΔM/M = 0.21) shifts the
/// arrival at x = 0.5 m by t_a(√(1 + ΔM/M) − 1) within 1e-3 (relative to t_a).
#[test]
fn stb5_mass_scaling_is_refused_and_would_shift_arrivals() {
    let text = BAR.replace("DENSITY", "7850.0");
    for key in [
        "mass_scaling = true",
        "mass_scaling = 0.01",
        "added_mass = 0.01",
    ] {
        let bad = text.replace("[solver]\n", &format!("[solver]\n{key}\n"));
        let e = Scene::parse(&bad, Path::new("stb5.toml"))
            .err()
            .unwrap_or_else(|| panic!("{key} accepted"))
            .to_string();
        println!("STB-5: `{key}` → {e}");
        let name = key.split(' ').next().unwrap();
        assert!(
            e.contains(&format!("solver.{name}")) && e.contains("unknown field"),
            "{e}"
        );
    }
    let w = world_of(&text);
    let f = w.fem.as_ref().unwrap();
    let m: f64 = f.mass.iter().sum();
    let exact = 7850.0 * 1.0 * 0.0025 * 0.01;
    println!("STB-5: model mass {m:.15e} kg, ρV {exact:.15e} kg");
    assert!((m / exact - 1.0).abs() <= 1e-12);
    let (t0, t1) = (bar_arrival(7850.0), bar_arrival(7850.0 * 1.21));
    let shift = t1 - t0;
    // t_a is the travel time x/c; the pulse's own half-impulse time (width/2) does not scale.
    let ta = 0.5 / (200e9f64 / 7850.0).sqrt();
    let theory = ta * (1.21f64.sqrt() - 1.0);
    println!(
        "STB-5: arrival {t0:.6e} s → {t1:.6e} s with ΔM/M = 0.21: shift {shift:.6e} s, theory {theory:.6e} s ({:+.2e} of t_a)",
        (shift - theory) / ta
    );
    assert!(((shift - theory) / ta).abs() <= 1e-3);
}

// ---------------------------------------------------------------------------------------------
// STB-7: bond-break ringing.

/// Bonds of the wall scene's concrete box (the D_b denominator).
const BOX_BONDS: f64 = 1451.0;

/// The wall scene's concrete box alone (554 bonded discs, a triangular pulse of `peak` Pa and
/// 20 µs in its cavity) for 1 ms at dt_safety `f`: broken-bond fraction, final balance error,
/// subcycles, or the error that stopped the run.
fn box_breaks(peak: &str, f: f64) -> Result<(f64, f64, u64), String> {
    let wall = std::fs::read_to_string(
        Path::new(env!("CARGO_MANIFEST_DIR")).join("examples/scenes/wall.toml"),
    )
    .unwrap()
    .replace("peak = 600e6", &format!("peak = {peak}"));
    let mut sc = Scene::parse(&wall, Path::new("wall.toml")).unwrap();
    sc.bodies.retain(|b| b.name == "box");
    sc.supports.clear();
    sc.monitors.clear();
    sc.solver.dt_safety = f;
    let (mut w, _) = build::build(&sc).expect("box builds");
    prime(&mut w);
    let mut st = Stepper::new();
    while w.time < 1e-3 - 1e-12 {
        st.advance(&mut w, 2e-5).map_err(|e| e.to_string())?;
        assert!(all_finite(&w));
    }
    Ok((
        out(&w, "damage.brokenBondFraction"),
        out(&w, "energy.balanceError"),
        w.steps,
    ))
}

/// STB-7's first remedy, break energy counted in W_diss, checked at every subcycle: the box at
/// 10 MPa loses 29 % of its bonds in bursts (61 in one step at 37 µs) at the default step, and
/// the balance must stay within FEM-EN-2's report threshold (1e-2) throughout, not only between
/// bursts. Before the release was booked at the account of tⁿ⁺¹ (`Energy::bonds_pending`), the
/// burst's energy was counted twice for one subcycle: 3.4 % and 4.6 %, then 9.4 % at 42 µs, and
/// the energy guard stopped the run.
#[test]
fn stb7_a_burst_of_breaks_keeps_the_balance_at_every_subcycle() {
    let wall = std::fs::read_to_string(
        Path::new(env!("CARGO_MANIFEST_DIR")).join("examples/scenes/wall.toml"),
    )
    .unwrap()
    .replace("peak = 600e6", "peak = 10e6");
    let mut sc = Scene::parse(&wall, Path::new("wall.toml")).unwrap();
    sc.bodies.retain(|b| b.name == "box");
    sc.supports.clear();
    sc.monitors.clear();
    let (mut w, _) = build::build(&sc).expect("box builds");
    prime(&mut w);
    let mut st = Stepper::new();
    let (mut worst, mut broken) = (0.0f64, 0.0);
    while w.time < 6e-5 {
        let dt = w.step_size();
        st.advance(&mut w, dt)
            .expect("the guard must not stop the box");
        worst = worst.max(w.energy.balance_error().abs());
        broken = out(&w, "damage.brokenBondFraction");
    }
    println!(
        "STB-7 10 MPa burst: D_b {broken:.4} at 60 µs, worst per-subcycle balance {worst:.2e}"
    );
    assert!(broken > 0.2, "the burst must happen (D_b {broken})");
    oracle::report(
        "STB-7",
        "stb7_a_burst_of_breaks_keeps_the_balance_at_every_subcycle",
        "1e-2",
        format!("{worst:.2e}"),
    );
    assert!(worst <= 1e-2, "balance {worst:.3e} during the burst");
}

/// STB-7: halving the step changes the broken-bond fraction of the exploding box by < 5 %, at
/// the paper's 600 MPa and at 60 MPa (both well above the box's failure load, ≈ 3 MPa).
#[test]
fn stb7_halving_the_step_keeps_the_broken_bond_fraction() {
    for peak in ["600e6", "60e6"] {
        let (d1, b1, n1) = box_breaks(peak, 0.9).expect("bounded");
        let (d2, b2, n2) = box_breaks(peak, 0.45).expect("bounded");
        println!(
            "STB-7 {peak} Pa: D_b = {d1:.5} ({n1} subcycles, balance {b1:.2e}) at dt_safety 0.9, {d2:.5} ({n2}, {b2:.2e}) at 0.45: change {:+.3} %",
            100.0 * (d2 / d1 - 1.0)
        );
        assert!(d1 > 0.05, "the box must break");
        assert!((d2 / d1 - 1.0).abs() < 0.05);
    }
}

/// STB-7 near the damage onset (`make validate`): D_b at dt_safety 0.9, 0.45, 0.225 for cavity
/// peaks from 5 MPa to 600 MPa. Asserted: every run ends bounded (the energy guard never
/// stops one: the release of a burst of breaks is booked at the account of tⁿ⁺¹, see
/// `Energy::bonds_pending`; before, 10 MPa stopped at 42 µs with a transient 9.4 % error), and
/// each pair of consecutive steps gives D_b within 5 % (STB-7's oracle) at every peak from
/// 10 MPa (D_b 0.28) up.
///
/// At 5 MPa, the onset, only 55 of 1451 bonds break and the oracle's relative 5 % is 2.8
/// bonds: each bond that ends within O((ωΔt)²) of its strength flips with the step, so the
/// count moves by a few bonds (measured 55, 52, 58, 56, 57, 57 at dt_safety 0.9 … 0.028:
/// −5.5 % and +11.5 % for the first two halvings). The relative oracle cannot hold there; what
/// is pinned instead is that the count converges as Δt → 0 (the two finest steps within one
/// bond of each other) and that every step from the default down is within 10 % of the
/// converged count (a tolerance that is the documented finding, not an oracle: docs/stability.md).
#[test]
#[ignore = "20 runs of the exploding box; make validate"]
fn stb7_onset_table() {
    let mut bad = vec![];
    for peak in ["5e6", "10e6", "30e6", "60e6", "150e6", "600e6"] {
        let onset = peak == "5e6";
        let steps: &[f64] = if onset {
            &[0.9, 0.45, 0.225, 0.1125, 0.05625, 0.028125]
        } else {
            &[0.9, 0.45, 0.225]
        };
        let mut row = format!("STB-7 {peak:>6} Pa:");
        let mut got = vec![];
        for &f in steps {
            match box_breaks(peak, f) {
                Ok((d, b, n)) => {
                    row += &format!("  f {f}: D_b {d:.4} (balance {b:+.1e}, {n} steps)");
                    got.push(d);
                }
                Err(e) => {
                    bad.push(format!("{peak} Pa, f {f}: stopped: {e}"));
                    row += &format!("  f {f}: stopped");
                    got.push(f64::NAN);
                }
            }
        }
        println!("{row}");
        if onset {
            let converged = got[got.len() - 1];
            let last_two = (got[got.len() - 2] - converged).abs() * BOX_BONDS;
            let close = last_two <= 1.0 + 1e-9; // false for NaN too
            if !close {
                bad.push(format!(
                    "{peak} Pa: the two finest steps differ by {last_two:.1} bonds"
                ));
            }
            for (&f, &d) in steps.iter().zip(&got) {
                let err = (d / converged - 1.0).abs();
                oracle::report_row(
                    "STB-7",
                    &format!("stb7_onset_table:{peak},f{f},vs_converged"),
                    "1e-1",
                    format!("{err:.2e}"),
                    err <= 0.1,
                );
                let within = err <= 0.1; // false for NaN (a stopped run) too
                if !within {
                    bad.push(format!(
                        "{peak} Pa, f {f}: D_b {d:.4} is {:+.1} % off the converged {converged:.4}",
                        100.0 * (d / converged - 1.0)
                    ));
                }
            }
            continue;
        }
        for (k, pair) in got.windows(2).enumerate() {
            let change = (pair[1] / pair[0] - 1.0).abs();
            oracle::report_row(
                "STB-7",
                &format!("stb7_onset_table:{peak},pair{k}"),
                "5e-2",
                format!("{change:.2e}"),
                change < 0.05,
            );
            let held = change < 0.05; // false for NaN (a stopped run) too
            if !held {
                bad.push(format!(
                    "{peak} Pa, step pair {k}: D_b {:.4} → {:.4} ({:+.1} %)",
                    pair[0],
                    pair[1],
                    100.0 * (pair[1] / pair[0] - 1.0)
                ));
            }
        }
    }
    assert!(
        bad.is_empty(),
        "STB-7 onset table off its oracle:\n{}",
        bad.join("\n")
    );
}

// ---------------------------------------------------------------------------------------------
// Monitors in a converted region.

/// A monitor on an adaptive body whose elements all convert must follow the material: before
/// the fix it stayed on the orphaned node, which is no longer integrated, and froze (the wall
/// scene's `wall_mid` read 0.13 mm at 4 ms against 17.6 mm in the full-DEM run). A free block,
/// 1 GPa for 20 µs on its left face, converts around the monitor at ~50 µs. Reference: the same
/// scene in full DEM at the same particle size (docs/verification.md §6, reference 3). The relative
/// L2 difference of the monitor's x-displacement histories over 200 µs must be ≤ 25 % (the
/// adaptive run differs by its FEM phase and the waves released by loaded insertion, 31 % of
/// σ0 in tests/conversion.rs); a frozen monitor gives ≈ 95 %.
#[test]
fn a_monitor_follows_the_material_after_conversion() {
    let (ha, w) = monitor_history(MONITOR_SCENE, 1);
    let (hd, _) = monitor_history(&MONITOR_SCENE.replace("\"adaptive\"", "\"dem\""), 1);
    let e = rel_l2(&ha, &hd);
    let target = w.monitors[0].target.clone();
    println!(
        "monitor: {target:?}, converted {:.3}, u = {:.4e} m (full DEM {:.4e} m), relative L2 difference {e:.3}",
        w.converted_fraction(),
        ha.last().unwrap(),
        hd.last().unwrap()
    );
    assert!(matches!(target, demfem::world::Target::Particle(_)));
    // A regression guard against the frozen monitor (≈ 0.95), not an oracle: the oracle of
    // the adaptive solution against full DEM is WP-3 (`wp_3_adaptive_within_dem_resolution`).
    assert!(e <= 0.25);
}

const MONITOR_SCENE: &str = r#"[scene]
name = "mon"
dimension = 2
thickness = 1.0
end_time = 2e-4
output_interval = 1e-5
[[material]]
name = "c"
density = 2400.0
young = 30e9
poisson = 0.2
tresca_strength = 30e6
tensile_strength = 3e6
shear_strength = 6e6
friction = 0.6
damping_ratio = 0.05
[[body]]
name = "b"
material = "c"
method = "adaptive"
particle_radius = 0.005
mesh = { generator = "rectangle", origin = [0.0, 0.0], size = [0.4, 0.2], cells = [40, 20] }
[[zone]]
name = "blast"
body = "b"
faces = { group = "left" }
history = { triangle = { peak = 1e9, duration = 2e-5 } }
[[monitor]]
name = "m"
point = [0.2, 0.1]
"#;

/// The monitor's x-displacement every 2 µs over 200 µs of `text` refined by `refine`
/// (`Scene::refined`: cells × N, radii ÷ N), and the final world.
fn monitor_history(text: &str, refine: usize) -> (Vec<f64>, World) {
    let sc = Scene::parse(text, Path::new("stability.toml"))
        .expect("scene parses")
        .refined(refine)
        .expect("refines");
    let (mut w, _) = build::build(&sc).expect("scene builds");
    prime(&mut w);
    let mut st = Stepper::new();
    let mut h = vec![];
    while w.time < 2e-4 - 1e-12 {
        st.advance(&mut w, 2e-6).expect("bounded");
        h.push(w.monitor_displacement(&w.monitors[0]).x);
    }
    (h, w)
}

/// ‖a − b‖/‖b‖ over the samples.
fn rel_l2(a: &[f64], b: &[f64]) -> f64 {
    let num: f64 = a.iter().zip(b).map(|(a, d)| (a - d).powi(2)).sum();
    let den: f64 = b.iter().map(|d| d * d).sum();
    (num / den).sqrt()
}

/// WP-3 (docs/verification.md §6): the adaptive model's error against full DEM at the same particle
/// size must be ≤ the full-DEM discretisation error, the difference between full DEM at r and
/// at r/2 (the finest pair affordable here: r = 5 and 2.5 mm). The converting block of
/// `a_monitor_follows_the_material_after_conversion`, its monitor history. FAILS (documented,
/// issue 20): adaptive vs full DEM 0.123 against full DEM r vs r/2 0.071 — the adaptive
/// model's error (its FEM phase and the waves released by loaded insertion) exceeds the DEM
/// discretisation error at this resolution.
#[test]
#[ignore = "full DEM at r/2 (≈ 13 000 particles); make validate"]
fn wp_3_adaptive_within_dem_resolution() {
    let dem = MONITOR_SCENE.replace("\"adaptive\"", "\"dem\"");
    let (ha, _) = monitor_history(MONITOR_SCENE, 1);
    let (hd, _) = monitor_history(&dem, 1);
    let (hf, _) = monitor_history(&dem, 2);
    let (e_adaptive, e_dem) = (rel_l2(&ha, &hd), rel_l2(&hd, &hf));
    println!("WP-3: adaptive vs full DEM (r = 5 mm) {e_adaptive:.3}; full DEM r vs r/2 {e_dem:.3}");
    oracle::report(
        "WP-3",
        "wp_3_adaptive_within_dem_resolution",
        format!("≤{e_dem:.3}"),
        format!("{e_adaptive:.3}"),
    );
    assert!(
        e_adaptive <= e_dem,
        "adaptive error {e_adaptive:.3} > DEM discretisation error {e_dem:.3}"
    );
}

/// The physical-energy sentinel (kinetic + stored + dissipated ≤ 2 × input) must not trip a
/// stable run. Under a step load the bar's work flows back out every period (u returns near
/// zero), while its dispersive ringing stays; measured against the current input the sentinel
/// stopped this run at t = 0.259 s (386 077 subcycles) with a balance error of 1e-11. Measured
/// against the largest input so far it runs through, and a real blow-up is still caught (the
/// CPL-DT and STB tests). The bar of `verify/bar_wave.toml` under 1 MPa for 0.3 s.
#[test]
fn a_step_loaded_bar_rings_for_0_3_s_without_a_false_stop() {
    let text = std::fs::read_to_string(
        Path::new(env!("CARGO_MANIFEST_DIR")).join("examples/scenes/verify/bar_wave.toml"),
    )
    .unwrap();
    let text: String = text
        .lines()
        .map(|l| {
            if l.starts_with("end_time") {
                "end_time = 0.3".to_string()
            } else if l.starts_with("history") {
                "history = { step = { value = 1e6 } }".to_string()
            } else {
                l.to_string()
            }
        })
        .collect::<Vec<_>>()
        .join("\n");
    let mut w = world_of(&text);
    let mut st = Stepper::new();
    // Communication steps of the scene's output interval, as the CLI takes them.
    let h: f64 = text
        .lines()
        .find(|l| l.starts_with("output_interval"))
        .and_then(|l| l.split('=').nth(1))
        .and_then(|v| v.split('#').next())
        .and_then(|v| v.trim().parse().ok())
        .expect("output_interval");
    let n = (0.3 / h).round() as usize;
    for _ in 0..n {
        st.advance(&mut w, h)
            .unwrap_or_else(|e| panic!("stopped: {e}"));
    }
    let b = w.energy.balance_error();
    println!("step-loaded bar: {} subcycles, balance {b:.2e}", w.steps);
    // docs/verification.md §1.6: the balance of a stable run stays within 1 %.
    assert!(b.abs() < 1e-2 && all_finite(&w));
}
