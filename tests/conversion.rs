//! Oracles: FEM-TR, CPL-CONV, STB-6.
//!
//! Adaptive FEM→DEM conversion: FEM-TR trigger timing (docs/verification.md §1.7), CPL-CONV
//! conservation and insertion tests (§3.6), STB-6 conversion bursts (§7).
//!
//! Conversions are driven either by the code's own trigger (a Tresca stress reaching
//! `switch_ratio`·σ_f), or by the test hook: `coupling.queue` set between subcycles (the
//! stepper applies it at the start of the next one and books the energy jump), or `queue` +
//! `coupling::apply` called directly (no stepping in between: used where the state right before
//! and right after a conversion is compared).

use demfem::fem::tresca;
use demfem::scene::{build::build, Scene};
use demfem::step::apply_conversions as apply;
use demfem::step::{prime, Stepper};
use demfem::world::World;
use nalgebra::{Matrix3, Vector3};
use std::path::Path;
#[path = "common/oracle.rs"]
mod oracle;

const RHO: f64 = 2400.0;
const YOUNG: f64 = 30e9;
const THICK: f64 = 0.01;

/// An adaptive rectangle [0, lx] × [0, ly] in `nx` × `ny` cells; `extra` is appended (zones,
/// supports). Strengths of the bonds are out of reach unless given in `bond`.
#[allow(clippy::too_many_arguments)]
fn scene(
    lx: f64,
    ly: f64,
    nx: usize,
    ny: usize,
    r: f64,
    poisson: f64,
    tresca: f64,
    solver: &str,
    extra: &str,
) -> Scene {
    let text = format!(
        r#"
[scene]
name = "conversion"
dimension = 2
thickness = {THICK}
plane = "stress"
end_time = 1.0
output_interval = 1.0

[solver]
bulk_viscosity = {{ linear = 0.0, quadratic = 0.0 }}
{solver}

[[material]]
name = "m"
density = {RHO}
young = {YOUNG}
poisson = {poisson}
tresca_strength = {tresca:e}
tensile_strength = 1e15
shear_strength = 1e15
friction = 0.5

[[body]]
name = "plate"
material = "m"
method = "adaptive"
particle_radius = {r}
mesh = {{ generator = "rectangle", origin = [0.0, 0.0], size = [{lx}, {ly}], cells = [{nx}, {ny}] }}
{extra}
"#
    );
    Scene::parse(&text, Path::new("<test>")).expect("conversion scene parses")
}

fn world_of(s: &Scene) -> World {
    build(s).expect("conversion scene builds").0
}

/// Totals over the integrated degrees of freedom: (mass, momentum, first moment Σ m x,
/// translational kinetic energy, Σ m |v|).
struct Totals {
    mass: f64,
    momentum: Vector3<f64>,
    moment: Vector3<f64>,
    kinetic: f64,
    abs_momentum: f64,
}

fn totals(w: &World) -> Totals {
    let f = w.fem.as_ref().unwrap();
    let d = w.dem.as_ref().unwrap();
    let mut t = Totals {
        mass: 0.0,
        momentum: Vector3::zeros(),
        moment: Vector3::zeros(),
        kinetic: 0.0,
        abs_momentum: 0.0,
    };
    for i in 0..f.x0.len() {
        let m = f.mass[i];
        t.mass += m;
        t.momentum += m * f.v[i];
        t.moment += m * (f.x0[i] + f.u[i]);
        t.kinetic += 0.5 * m * f.v[i].norm_squared();
        t.abs_momentum += m * f.v[i].norm();
    }
    for p in 0..d.len() {
        if !d.active[p] || d.slave[p] {
            continue;
        }
        let m = d.mass[p];
        t.mass += m;
        t.momentum += m * d.v[p];
        t.moment += m * d.x[p];
        t.kinetic += 0.5 * m * d.v[p].norm_squared();
        t.abs_momentum += m * d.v[p].norm();
    }
    t
}

/// Deterministic permutation of 0..n.
fn shuffled(n: usize, seed: u64) -> Vec<u32> {
    let mut s = seed;
    let mut next = || {
        s ^= s << 13;
        s ^= s >> 7;
        s ^= s << 17;
        s
    };
    let mut v: Vec<u32> = (0..n as u32).collect();
    for i in (1..n).rev() {
        let j = (next() % (i as u64 + 1)) as usize;
        v.swap(i, j);
    }
    v
}

/// FEM-TR (§1.7): a strip of 4 × 1 cells (8 adaptive elements), fixed on the left and pressed on
/// the right by a slow linear ramp p = ṗt (ν = 0, so σ_T = |σ_xx| ≈ p). At every subcycle the
/// queue must hold exactly the active elements with σ_T ≥ 0.9σ_f (strongest first, at most the
/// cap), read from the stresses of that subcycle: conversion is queued at the first subcycle
/// at which the ratio is reached, not earlier, not later. A queued element is out of the
/// assembly at the next subcycle (zero nodal forces, zero strain energy), and no converted
/// element ever comes back.
#[test]
fn trigger_timing_on_a_ramp() {
    let sigma_f = 10e6;
    let (t_ramp, p_max) = (1e-3, 20e6);
    let extra = format!(
        r#"
[[zone]]
name = "end"
body = "plate"
faces = {{ group = "right" }}
history = {{ table = {{ points = [[0.0, 0.0], [{t_ramp}, {p_max}], [{t2}, 0.0]] }} }}

[[support]]
body = "plate"
faces = {{ group = "left" }}
"#,
        t2 = 2.0 * t_ramp
    );
    let s = scene(0.04, 0.01, 4, 1, 0.0025, 0.0, sigma_f, "", &extra);
    let mut w = world_of(&s);
    let ratio = w.settings.switch_ratio;
    let cap = w.coupling.as_ref().unwrap().max_per_step;
    let ne = w.fem.as_ref().unwrap().elems.len();
    assert_eq!(ne, 8);
    let mut st = Stepper::new();
    let mut first: Option<(u64, f64, f64)> = None;
    let mut max_before: f64 = 0.0;
    let mut converted: Vec<bool> = vec![false; ne];
    let mut fraction: f64 = 0.0;
    let mut n_checked_out = 0;
    while w.time < 2.0 * t_ramp {
        let queued = w.coupling.as_ref().unwrap().queue.clone();
        let dt = w.step_size();
        st.subcycle(&mut w, dt).expect("stable");
        let f = w.fem.as_ref().unwrap();
        // Elements queued by the last subcycle left the assembly at the start of this one.
        for &e in &queued {
            let e = e as usize;
            assert!(!f.elems[e].active, "queued element {e} still active");
            assert!(
                f.state[e].force.iter().all(|v| v.norm() == 0.0) && f.state[e].energy == 0.0,
                "converted element {e} still contributes force or energy"
            );
            converted[e] = true;
            n_checked_out += 1;
        }
        for (e, &c) in converted.iter().enumerate() {
            assert!(!(c && f.elems[e].active), "element {e} came back");
        }
        // The queue of this subcycle against the stresses of this subcycle.
        let mut hits: Vec<(f64, u32)> = (0..ne)
            .filter(|&e| f.elems[e].active)
            .map(|e| (tresca(&f.state[e].stress) / sigma_f, e as u32))
            .filter(|h| h.0 >= ratio)
            .collect();
        hits.sort_by(|a, b| b.0.total_cmp(&a.0).then(a.1.cmp(&b.1)));
        hits.truncate(cap);
        let expected: Vec<u32> = hits.iter().map(|h| h.1).collect();
        assert_eq!(
            w.coupling.as_ref().unwrap().queue,
            expected,
            "at t = {:.4e}",
            w.time
        );
        let best = (0..ne)
            .filter(|&e| f.elems[e].active)
            .map(|e| tresca(&f.state[e].stress) / sigma_f)
            .fold(0.0, f64::max);
        if first.is_none() {
            if expected.is_empty() {
                max_before = max_before.max(best);
            } else {
                first = Some((w.steps, w.time - w.dt_prev, best));
            }
        }
        let fr = w.converted_fraction();
        assert!(fr >= fraction, "converted fraction decreased");
        fraction = fr;
    }
    let (step, t, r) = first.expect("the ramp reaches the trigger");
    let t_qs = ratio * sigma_f / (p_max / t_ramp);
    println!(
        "FEM-TR: first queued at subcycle {step}, t = {t:.5e} s (quasi-static estimate {t_qs:.5e} s, {:+.2} %), σ_T/σ_f = {r:.6}; largest ratio before: {max_before:.6}; {n_checked_out} conversions checked; converted fraction at the end {fraction:.3}",
        100.0 * (t / t_qs - 1.0)
    );
    assert!(max_before < ratio && r >= ratio);
    assert!(n_checked_out >= 1 && fraction > 0.0);
}

/// One CPL-CONV run on an 8 × 8 plate moving with v = v0 + G x (rigid motion plus a
/// velocity gradient), converting the elements in batches of `batch` (random order) through
/// `queue` + `apply`, with 20 subcycles between batches. Returns the per-batch table.
fn conservation_run(r: f64, batch: usize) {
    let h = 0.01;
    let s = scene(0.08, 0.08, 8, 8, r, 0.2, 1e15, "", "");
    let mut w = world_of(&s);
    // apply() is called outside the stepper here, so its energy jump is not booked: the
    // balance guard is off (the energy account is not what this test checks).
    w.settings.energy_guard = f64::INFINITY;
    let v0 = Vector3::new(3.0, -2.0, 0.0);
    let g = Matrix3::new(50.0, 20.0, 0.0, -40.0, -30.0, 0.0, 0.0, 0.0, 0.0);
    {
        let f = w.fem.as_mut().unwrap();
        for i in 0..f.x0.len() {
            f.v[i] = v0 + g * f.x0[i];
        }
    }
    prime(&mut w);
    let ne = w.fem.as_ref().unwrap().elems.len();
    let order = shuffled(ne, 0x2545_F491_4F6C_DD1D);
    let t0 = totals(&w);
    let me = RHO * h * h / 2.0 * THICK;
    let mut st = Stepper::new();
    let (mut worst_mass, mut worst_mom, mut worst_moment): (f64, f64, f64) = (0.0, 0.0, 0.0);
    let mut worst_event: f64 = 0.0;
    println!(
        "CPL-CONV r/h = {:.3}: batch | elements | woken | Δmass/M | ΔP/Σm|v| | |Δ(Σmx)|/(m_batch h) | KE jump/KE",
        r / h
    );
    for (b, chunk) in order.chunks(batch).enumerate() {
        let before = totals(&w);
        let active_before = w.elements();
        w.coupling.as_mut().unwrap().queue = chunk.to_vec();
        let n = apply(&mut w);
        let after = totals(&w);
        let count = active_before - w.elements();
        assert_eq!(n, count);
        let dm = (after.mass - t0.mass).abs() / t0.mass;
        let dp = (after.momentum - before.momentum).norm() / before.abs_momentum;
        let ds = (after.moment - before.moment).norm() / (count as f64 * me * h);
        let ev = w.coupling.as_ref().unwrap().events.last().unwrap().clone();
        let kj = (before.kinetic - after.kinetic) / before.kinetic;
        // The event's first-moment shift is this batch's, summed over its touched set: the
        // same as the whole world's up to the round-off of the sums (~1e-16 of |Σ m x| per term).
        let shift = (after.moment - before.moment).norm();
        assert!(
            (ev.first_moment_shift - shift).abs() <= 1e-12 * before.moment.norm(),
            "events[].first_moment_shift {} vs measured {shift}",
            ev.first_moment_shift
        );
        assert!(
            (ev.batch_mass - count as f64 * me).abs() <= 1e-12 * ev.batch_mass,
            "events[].batch_mass {} vs {}",
            ev.batch_mass,
            count as f64 * me
        );
        worst_event = worst_event.max(ev.first_moment_shift / (ev.batch_mass * h));
        // The shift the batch reports is the one measured here from the state before and after
        // (same sums, other order: round-off of Σ m x, ≤ 1e-9 of it).
        let scale = before.mass * (before.moment.norm() / before.mass + h);
        assert!(
            (ev.first_moment_shift - (after.moment - before.moment).norm()).abs() <= 1e-9 * scale,
            "events[].first_moment_shift {} vs measured {}",
            ev.first_moment_shift,
            (after.moment - before.moment).norm()
        );
        assert!(
            (ev.kinetic_jump - (before.kinetic - after.kinetic)).abs() <= 1e-9 * before.kinetic,
            "events[].kinetic_jump {} vs measured {}",
            ev.kinetic_jump,
            before.kinetic - after.kinetic
        );
        if b < 4 || b % 4 == 3 {
            println!(
                "  {b:>3} | {count:>3} | {:>4} | {dm:.2e} | {dp:.2e} | {ds:.3} | {kj:+.3e}",
                ev.woken
            );
        }
        worst_mass = worst_mass.max(dm);
        worst_mom = worst_mom.max(dp);
        worst_moment = worst_moment.max(ds);
        for _ in 0..20 {
            let dt = w.step_size();
            st.subcycle(&mut w, dt).expect("stable between batches");
        }
    }
    let end = totals(&w);
    let cpl = w.coupling.as_ref().unwrap();
    println!(
        "  worst: mass {worst_mass:.2e}, momentum per apply {worst_mom:.2e}, centroid shift {worst_moment:.3} m_batch·h; unassigned mass {:.2e} of M; momentum drift over the run {:.2e}; converted {:.3}",
        cpl.unassigned_mass.abs() / t0.mass,
        (end.momentum - t0.momentum).norm() / t0.abs_momentum,
        w.converted_fraction()
    );
    assert!(worst_mass <= 1e-12, "mass {worst_mass:.3e}");
    assert!(cpl.unassigned_mass.abs() <= 1e-12 * t0.mass);
    assert!(worst_mom <= 1e-12, "momentum {worst_mom:.3e}");
    // Bound: the mass of a converted element goes from its nodes to its carriers, which are
    // inside it or (when it holds no particle) the particle nearest to its centroid, within an
    // element size of it; the bridge's α changes move mass by less than an element layer. So the
    // first moment moves by less than (mass converted) × (element size h) × 2. (Carrier shares
    // that put the carriers' centre exactly on the element's centroid were tried: 1e-17 m where
    // the particles reach it, but the uneven particle masses they make raise CPL-REFL's R_E at
    // w = 4h tenfold; the momentum is exact anyway through the batch's velocity correction.)
    assert!(
        worst_moment <= 2.0,
        "centroid shift {worst_moment:.3} m_batch·h"
    );
    // Issue 14 item 4 (README, known limitations): the shift each batch reports (checked above
    // to be the measured one) stays within the bound argued above. Measured 0.21 (r = h/4) and
    // 0.42 (r = h/2) with packings anchored at a corner, 0.51 and 0.32 with packings centred
    // on the body's box (issue 18.4): where the lattice sites fall inside the elements moves it.
    println!("  reported first-moment shift: worst {worst_event:.3} m_batch·h");
    assert!(
        worst_event <= 2.0,
        "reported centroid shift {worst_event:.3} m_batch·h"
    );
    assert!((w.converted_fraction() - 1.0).abs() < 1e-12);
}

/// CPL-CONV mass, momentum and centroid with particles smaller than the elements (r = h/4).
#[test]
fn conversion_conserves_mass_and_momentum_small_particles() {
    conservation_run(0.0025, 8);
}

/// The same with particles as large as the elements (r = h/2: elements without a particle of
/// their own hand their mass to the nearest particle).
#[test]
fn conversion_conserves_mass_and_momentum_large_particles() {
    conservation_run(0.005, 8);
}

/// CPL-CONV kinetic energy: one square cell (two elements) spinning rigidly about its centre,
/// converted at once, for r/h = 1/4 … 1/32. The code reports the jump of ½Σmv² (lumped nodal
/// masses before, particles after). The particles converge to the consistent kinetic energy
/// ½∫ρ|v|² = ½ω²·m h²/6 (plus their spin ¼Σ m r²ω², relative size 3r²/h²); the lumped mass
/// gives the square ½ω²·m h²/2, three times as much, so the jump tends to 2/3 of the
/// element's kinetic energy, not to zero (the O(r²/h²) of docs/verification.md §3.6 holds for the
/// particles against the consistent energy, not for the jump from a lumped mesh).
#[test]
fn rigid_rotation_kinetic_energy_jump() {
    let h = 0.01;
    let omega = 100.0;
    println!("CPL-CONV rotation: r/h | particles | KE jump/KE_lumped | (KE_p + spin − KE_cons)/KE_cons | (KE_p − KE_cons)/KE_cons");
    let mut errs = Vec::new();
    for k in [4usize, 8, 16, 32] {
        let r = h / k as f64;
        let s = scene(h, h, 1, 1, r, 0.2, 1e15, "", "");
        let mut w = world_of(&s);
        w.settings.energy_guard = f64::INFINITY;
        let c = Vector3::new(0.5 * h, 0.5 * h, 0.0);
        let wv = Vector3::new(0.0, 0.0, omega);
        {
            let f = w.fem.as_mut().unwrap();
            for i in 0..f.x0.len() {
                f.v[i] = wv.cross(&(f.x0[i] - c));
            }
        }
        prime(&mut w);
        let before = totals(&w);
        let m = RHO * h * h * THICK;
        let ke_cons = 0.5 * omega * omega * m * h * h / 6.0;
        let ke_lumped = 0.5 * omega * omega * m * h * h / 2.0;
        assert!((before.kinetic / ke_lumped - 1.0).abs() < 1e-12);
        w.coupling.as_mut().unwrap().queue = vec![0, 1];
        apply(&mut w);
        let after = totals(&w);
        let d = w.dem.as_ref().unwrap();
        let spin: f64 = (0..d.len())
            .filter(|&p| d.active[p] && !d.slave[p])
            .map(|p| 0.5 * d.inertia[p] * d.w[p].norm_squared())
            .sum();
        let np = (0..d.len()).filter(|&p| d.active[p]).count();
        let jump = w.coupling.as_ref().unwrap().events[0].kinetic_jump / before.kinetic;
        let e_tot = (after.kinetic + spin - ke_cons) / ke_cons;
        let e_tr = (after.kinetic - ke_cons) / ke_cons;
        println!("  1/{k:<3} | {np:>4} | {jump:.4} | {e_tot:+.3e} | {e_tr:+.3e}");
        assert!(w.fem.as_ref().unwrap().mass.iter().all(|&m| m == 0.0));
        // Bookkeeping (exact): the booked jump is KE_lumped − KE_particles, i.e.
        // jump = 1 − KE_cons(1 + e_tr)/KE_lumped = 2/3 − e_tr/3 (KE_cons/KE_lumped = 1/3).
        let identity = (jump - (2.0 / 3.0 - e_tr / 3.0)).abs();
        assert!(
            identity <= 1e-12,
            "1/{k}: jump {jump} vs 2/3 − e/3: {identity:e}"
        );
        // Geometric bound: carriers' centres stay ≥ r inside the element, so their second
        // moment is at most that of the square shrunk by r on each side: the deficit of
        // KE_p (+ spin) against KE_cons is ≤ 1 − (1 − 2r/h)², which vanishes as r/h → 0.
        let bound = 1.0 - (1.0 - 2.0 * r / h).powi(2);
        oracle::report(
            "CPL-CONV",
            &format!("rigid_rotation_kinetic_energy_jump:r/h=1/{k}"),
            format!("≤{bound:.3}"),
            format!("{:.3e}", e_tot.abs()),
        );
        assert!(
            e_tot.abs() <= bound,
            "1/{k}: |e| {:.3e} > {bound:.3e}",
            e_tot.abs()
        );
        errs.push((r / h, e_tot.abs(), jump));
    }
    // The particles approach the consistent energy as they shrink (equal-share carriers whose
    // centres stay r inside the element), the jump approaches 2/3 (lumped → consistent).
    for pair in errs.windows(2) {
        assert!(pair[1].1 < pair[0].1, "no convergence: {errs:?}");
    }
    let last = errs.last().unwrap();
    let rate = (errs[0].1 / last.1).ln() / (errs[0].0 / last.0).ln();
    println!("  observed order of the particle KE error in r/h: {rate:.2} (reported)");
}

/// CPL-CONV zero-stress insertion: elements of a body at rest and free of stress converted in
/// batches through the stepper; after 1000 subcycles nothing moves (max |v| < 1e-12 m/s).
#[test]
fn zero_stress_insertion() {
    let s = scene(0.08, 0.08, 8, 8, 0.0025, 0.2, 1e15, "", "");
    let mut w = world_of(&s);
    let ne = w.fem.as_ref().unwrap().elems.len();
    let order = shuffled(ne, 7);
    let mut st = Stepper::new();
    let mut batches = order.chunks(5);
    let mut vmax: f64 = 0.0;
    for k in 0..1000 {
        if k % 40 == 0 {
            if let Some(b) = batches.next() {
                w.coupling.as_mut().unwrap().queue = b.to_vec();
            }
        }
        let dt = w.step_size();
        st.subcycle(&mut w, dt).expect("stable");
        let f = w.fem.as_ref().unwrap();
        let d = w.dem.as_ref().unwrap();
        let vf = f.v.iter().map(|v| v.norm()).fold(0.0, f64::max);
        let vd = (0..d.len())
            .filter(|&p| d.active[p])
            .map(|p| d.v[p].norm().max(d.w[p].norm() * d.radius[p]))
            .fold(0.0, f64::max);
        vmax = vmax.max(vf).max(vd);
    }
    let d = w.dem.as_ref().unwrap();
    let moved = (0..d.len())
        .filter(|&p| d.active[p])
        .map(|p| (d.x[p] - d.x_ref[p]).norm())
        .fold(0.0, f64::max);
    println!(
        "zero-stress insertion: {} batches, converted {:.3}, {} particles active; max |v| = {vmax:.3e} m/s, max particle displacement {moved:.3e} m, energy scale {:.3e} J",
        w.coupling.as_ref().unwrap().events.len(),
        w.converted_fraction(),
        w.particles(),
        w.energy.scale()
    );
    assert!(w.converted_fraction() > 0.9);
    assert!(vmax < 1e-12, "max |v| = {vmax:.3e} m/s");
}

/// A strip 0.16 × 0.04 (16 × 4 cells) fixed on the left, a constant pressure p0 on the right,
/// ν = 0, starting from the static solution u_x = −p0 x/E: uniform σ_xx = −p0.
fn loaded_strip() -> World {
    let extra = r#"
[[zone]]
name = "end"
body = "plate"
faces = { group = "right" }
history = { step = { value = 1e6 } }

[[support]]
body = "plate"
faces = { group = "left" }
"#;
    let s = scene(0.16, 0.04, 16, 4, 0.0025, 0.0, 1e15, "", extra);
    let mut w = world_of(&s);
    {
        let f = w.fem.as_mut().unwrap();
        for i in 0..f.x0.len() {
            f.u[i] = Vector3::new(-1e6 * f.x0[i].x / YOUNG, 0.0, 0.0);
        }
    }
    prime(&mut w);
    w
}

const P0: f64 = 1e6;

/// Elements of the cells i ∈ [i0, i1), j ∈ [j0, j1) of the 16 × 4 strip.
fn block(i0: usize, i1: usize, j0: usize, j1: usize) -> Vec<u32> {
    let mut v = Vec::new();
    for j in j0..j1 {
        for i in i0..i1 {
            let c = j * 16 + i;
            v.push(2 * c as u32);
            v.push(2 * c as u32 + 1);
        }
    }
    v
}

/// Largest |σ − σ0|/p0 over the active elements (Frobenius norm), split into elements of full
/// weight and bridge elements.
fn stress_deviation(w: &World) -> (f64, f64) {
    let f = w.fem.as_ref().unwrap();
    let mut s0 = Matrix3::zeros();
    s0[(0, 0)] = -P0;
    let (mut full, mut bridge): (f64, f64) = (0.0, 0.0);
    for (e, el) in f.elems.iter().enumerate() {
        if !el.active {
            continue;
        }
        let dev = (f.state[e].stress - s0).norm() / P0;
        if el.weight >= 1.0 {
            full = full.max(dev);
        } else {
            bridge = bridge.max(dev);
        }
    }
    (full, bridge)
}

/// Total external force actually delivered: on nodes with mass (not fixed), on integrated
/// particles with mass, and on slaves (mapped to the nodes by the coupling). Also the force
/// left on massless nodes (lost).
fn delivered_force(w: &World) -> (Vector3<f64>, Vector3<f64>) {
    let f = w.fem.as_ref().unwrap();
    let d = w.dem.as_ref().unwrap();
    let (mut got, mut lost) = (Vector3::zeros(), Vector3::zeros());
    for i in 0..f.x0.len() {
        if f.fixed[i] {
            continue;
        }
        if f.mass[i] > 0.0 {
            got += f.f_ext[i];
        } else {
            lost += f.f_ext[i];
        }
    }
    for p in 0..d.len() {
        if !d.active[p] {
            continue;
        }
        if d.slave[p] || d.mass[p] > 0.0 {
            got += d.f_ext[p];
        } else {
            lost += d.f_ext[p];
        }
    }
    (got, lost)
}

/// The loaded strip with a block of 4 × 2 cells in its middle converted at once, then three
/// transit times: (largest |σ − σ0|/σ0 in elements of full weight, in bridge elements, the
/// world). With `tangential`, the conversion is applied directly and the tangential springs of
/// the new bonds are then given the force of the affine strain, ks·w·(ε·l)_t, which the code
/// leaves at zero (its normal springs carry the strain through their rest length); the
/// energy jump is not booked in that variant.
fn loaded_wave(zero_shear: bool) -> (f64, f64, World) {
    let mut w = loaded_strip();
    let mut st = Stepper::new();
    for _ in 0..20 {
        let dt = w.step_size();
        st.subcycle(&mut w, dt).expect("static");
    }
    let (pre, _) = stress_deviation(&w);
    assert!(
        pre < 1e-9,
        "the strip is not static before the conversion: {pre:.3e}"
    );
    let c = (YOUNG / RHO).sqrt();
    let t_end = w.time + 3.0 * 0.16 / c;
    w.coupling.as_mut().unwrap().queue = block(6, 10, 1, 3);
    // The stepper applies the batch at the start of the next subcycle (booking its energy
    // jump); a copy converted here shows the bonds' initial state.
    let mut probe = w.clone();
    let was = probe.dem.as_ref().unwrap().active.clone();
    apply(&mut probe);
    // The library starts each new bond with k_T (ε d₀)_t; check that against the exact strain
    // of the static state (ν = 0: ε = diag(−p0/E, 0, 0)), then optionally drop it to show what
    // it is worth.
    let mut eps = Matrix3::zeros();
    eps[(0, 0)] = -P0 / YOUNG;
    let mut ft_err: f64 = 0.0;
    let mut ft_max: f64 = 0.0;
    {
        let d = probe.dem.as_mut().unwrap();
        for b in 0..d.bonds.len() {
            let (i, j) = (d.bonds[b].i as usize, d.bonds[b].j as usize);
            // Particles created by this batch (lazy packing) were not active before it.
            let was_active = |k: usize| was.get(k).copied().unwrap_or(false);
            if !(d.active[i] && d.active[j]) || was_active(i) || was_active(j) {
                continue;
            }
            let du = eps * (d.x_ref[j] - d.x_ref[i]);
            let br = d.x[j] - d.x[i];
            let n = br / br.norm();
            let bd = &mut d.bonds[b];
            let want = (du - du.dot(&n) * n) * (bd.ks * bd.weight);
            ft_err = ft_err.max((bd.ft - want).norm());
            ft_max = ft_max.max(want.norm());
            if zero_shear {
                bd.ft = Vector3::zeros();
            }
        }
    }
    // The static field is affine, so the element strain is exact and each new bond's
    // tangential force equals that of the strain up to round-off (1e-9 of the largest).
    assert!(
        ft_max > 0.0 && ft_err <= 1e-9 * ft_max,
        "new bonds' tangential force off the element strain: {ft_err:e} of {ft_max:e}"
    );
    if zero_shear {
        // Without the shear forces the release is far beyond the default energy guard.
        probe.settings.energy_guard = f64::INFINITY;
        w = probe;
    }
    let (mut full, mut bridge): (f64, f64) = (0.0, 0.0);
    while w.time < t_end {
        let dt = w.step_size();
        st.subcycle(&mut w, dt)
            .expect("stable after the conversion");
        let (a, b) = stress_deviation(&w);
        full = full.max(a);
        bridge = bridge.max(b);
    }
    (full, bridge, w)
}

/// CPL-CONV loaded insertion: a uniformly stressed strip (σ_xx = −p0, static) has a block of
/// 4 × 2 cells in its middle converted at once. docs/verification.md §3.6: the released wave must
/// stay below 5 % of σ0, or the released energy is accepted and reported. The wave here is
/// larger (see the printout), so the test checks the second branch: the energy jump of the
/// batch is measured, booked in `energy.conversion`, and the balance closes.
#[test]
fn loaded_insertion() {
    let (full, bridge, w) = loaded_wave(false);
    let cpl = w.coupling.as_ref().unwrap();
    let ev = &cpl.events[0];
    let e_strain0 = 0.5 * P0 * P0 / YOUNG * 0.16 * 0.04 * THICK;
    println!(
        "loaded insertion: {} elements converted, {} particles woken; max |σ − σ0|/σ0 over 3 transits: full-weight elements {full:.3e}, bridge elements {bridge:.3e}; energy jump {:.3e} J = {:.3e} of the stored energy {e_strain0:.3e} J; energy.conversion {:.3e} J; balance {:+.3e}",
        ev.elements,
        ev.woken,
        ev.energy_jump,
        ev.energy_jump / e_strain0,
        w.energy.conversion,
        w.energy.balance_error()
    );
    let (full_0, bridge_0, _) = loaded_wave(true);
    println!(
        "  the same with the new bonds' tangential forces zeroed: full-weight elements {full_0:.3e}, bridge elements {bridge_0:.3e}"
    );
    assert!(full.is_finite() && full < 1.0, "no instability");
    if full > 0.05 {
        assert!(ev.energy_jump > 0.0);
        assert!((w.energy.conversion - ev.energy_jump).abs() <= 1e-12 * e_strain0);
        assert!(
            w.energy.balance_error().abs() <= 1e-6,
            "released energy not accounted"
        );
    }
    assert!(
        full < 0.5 * full_0,
        "the tangential initialisation should at least halve the wave: {full:.3e} vs {full_0:.3e}"
    );
}

/// CPL-CONV external pressure continuity: the loaded end's elements (the right 4 × 2 cells,
/// which hold two of the four loaded faces) are converted; the total force the pressure
/// delivers (nodes with mass, integrated particles, slaves) stays within 1 % of p0·A at every
/// subcycle across the conversion, and no load is left on massless nodes.
#[test]
fn pressure_continuity_across_conversion() {
    let mut w = loaded_strip();
    let area = 0.04 * THICK;
    let mut st = Stepper::new();
    let mut worst: f64 = 0.0;
    let mut worst_lost: f64 = 0.0;
    let mut on_particles: f64 = 0.0;
    for k in 0..200 {
        if k == 50 {
            w.coupling.as_mut().unwrap().queue = block(12, 16, 1, 3);
        }
        let dt = w.step_size();
        st.subcycle(&mut w, dt).expect("stable");
        let (got, lost) = delivered_force(&w);
        worst = worst.max((got.x / (-P0 * area) - 1.0).abs());
        worst_lost = worst_lost.max(lost.norm() / (P0 * area));
        let d = w.dem.as_ref().unwrap();
        on_particles = on_particles.max(
            (0..d.len())
                .filter(|&p| d.active[p])
                .map(|p| -d.f_ext[p].x)
                .sum::<f64>()
                / (P0 * area),
        );
    }
    println!(
        "pressure continuity: converted {:.3}; max |F/(p0 A) − 1| = {worst:.3e}; share carried by particles {on_particles:.3}; largest load on massless nodes {worst_lost:.3e} p0·A",
        w.converted_fraction()
    );
    assert!(
        on_particles > 0.2,
        "the converted faces' load did not pass to the particles"
    );
    assert!(worst <= 0.01, "applied force off by {worst:.3e}");
    assert!(worst_lost <= 1e-12);
}

/// STB-6: a 16 × 16 plate under a uniform biaxial pressure at 0.95 of the Tresca strength on
/// every side, so that all 512 elements reach the trigger at once. The cap
/// `max_conversion_fraction` = 0.02 allows 10 triggered elements per subcycle; elements left
/// with zero FE weight (every node at α = 1) are retired in the same batch. The stable step is
/// refreshed after every batch (locally, fully every `SPECTRAL_FULL_EVERY` batches), never
/// above a fresh full estimate, and the run stays within |balance| ≤ 0.05.
#[test]
fn stb6_conversion_burst() {
    let sigma_f = 10e6;
    let p = 0.95 * sigma_f;
    let mut extra = String::new();
    for g in ["left", "right", "bottom", "top"] {
        extra.push_str(&format!(
            "[[zone]]\nname = \"{g}\"\nbody = \"plate\"\nfaces = {{ group = \"{g}\" }}\nhistory = {{ step = {{ value = {p:e} }} }}\n\n"
        ));
    }
    let s = scene(
        0.16,
        0.16,
        16,
        16,
        0.0025,
        0.2,
        sigma_f,
        "max_conversion_fraction = 0.02",
        &extra,
    );
    let mut w = world_of(&s);
    // Static start: σ = −p I in plane stress, ε = −p/(2(λ* + μ)) I.
    let (lam, mu) = {
        let m = &w.fem.as_ref().unwrap().materials[0];
        (m.lambda, m.mu)
    };
    let eps = -p / (2.0 * (lam + mu));
    {
        let f = w.fem.as_mut().unwrap();
        for i in 0..f.x0.len() {
            let x = f.x0[i] - Vector3::new(0.08, 0.08, 0.0);
            f.u[i] = eps * x;
        }
    }
    prime(&mut w);
    let cap = w.coupling.as_ref().unwrap().max_per_step;
    assert_eq!(cap, 10);
    let mut st = Stepper::new();
    let (mut batches, mut retired, mut changed, mut worst_bal): (usize, usize, usize, f64) =
        (0, 0, 0, 0.0);
    let (mut dt_lo, mut dt_hi) = (f64::INFINITY, 0.0f64);
    let (mut fulls, mut worst_ratio) = (0usize, f64::INFINITY);
    let dt0 = w.step_size();
    let mut steps = 0;
    while w.converted_fraction() < 1.0 && steps < 400 {
        let queued = w.coupling.as_ref().unwrap().queue.clone();
        assert!(queued.len() <= cap, "queue of {} > cap {cap}", queued.len());
        let active_before: Vec<bool> = w
            .fem
            .as_ref()
            .unwrap()
            .elems
            .iter()
            .map(|e| e.active)
            .collect();
        let dt_before = w.step_size();
        st.subcycle(&mut w, dt_before)
            .expect("stable through the burst");
        steps += 1;
        worst_bal = worst_bal.max(w.energy.balance_error().abs());
        if queued.is_empty() {
            continue;
        }
        batches += 1;
        let f = w.fem.as_ref().unwrap();
        let cpl = w.coupling.as_ref().unwrap();
        let ev = cpl.events.last().unwrap();
        // Beyond the queued elements, a batch only retires elements with α = 1 at every node.
        let extra_elems: Vec<usize> = (0..f.elems.len())
            .filter(|&e| active_before[e] && !f.elems[e].active && !queued.contains(&(e as u32)))
            .collect();
        for &e in &extra_elems {
            assert!(
                f.elems[e].nodes[..3]
                    .iter()
                    .all(|&n| cpl.alpha[n as usize] >= 1.0),
                "element {e} converted beyond the cap without zero FE weight"
            );
        }
        assert_eq!(ev.elements, queued.len() + extra_elems.len());
        retired += extra_elems.len();
        // The step of the new configuration is recomputed: the DEM bound is fresh and the
        // next step is the current estimate.
        let d = w.dem.as_ref().unwrap();
        let fresh = d.gershgorin_dt();
        assert!(
            (d.dt_stable - fresh).abs() <= 1e-12 * fresh,
            "stale DEM step {} vs {fresh}",
            d.dt_stable
        );
        assert_eq!(w.dt_next, w.step_size());
        let dt_after = w.step_size();
        if dt_after != dt_before {
            changed += 1;
        }
        // The coupled step after a batch is never above a fresh full estimate of the same
        // structure by more than half the margin the estimate carries (SPECTRAL_MARGIN on ω²,
        // so half of it on the step): two Lanczos runs from different start vectors both
        // settle below ω_max, and differ by 0.8 % on ω² here (0.4 % on the step). A refresh
        // that misses a stiffer mode the batch made fails this (the local refresh did: 2.7 %).
        let mut fresh = w.clone();
        fresh.refresh_spectral();
        let ratio = dt_after / fresh.step_size();
        assert!(
            ratio <= 1.0 + 0.5 * demfem::step::timestep::SPECTRAL_MARGIN,
            "step {dt_after:e} above a fresh full estimate's {:e}",
            fresh.step_size()
        );
        if cpl.spectral_age == 0 {
            // A full estimate agrees with a fresh one (which starts from the Ritz vector the
            // world's estimate just left) to the same half margin.
            assert!(
                (ratio - 1.0).abs() <= 0.5 * demfem::step::timestep::SPECTRAL_MARGIN,
                "full estimate: ratio {ratio}"
            );
            fulls += 1;
        }
        worst_ratio = worst_ratio.min(ratio);
        dt_lo = dt_lo.min(dt_after);
        dt_hi = dt_hi.max(dt_after);
    }
    let cpl = w.coupling.as_ref().unwrap();
    let max_batch = cpl.events.iter().map(|e| e.elements).max().unwrap_or(0);
    println!(
        "STB-6: {batches} batches in {steps} subcycles, converted {:.3}; triggered ≤ {cap} per subcycle, largest batch {max_batch} elements ({retired} retired with zero FE weight in all); step {dt0:.3e} s at the start, {dt_lo:.3e}–{dt_hi:.3e} s after batches, changed after {changed} of {batches} batches ({fulls} full estimates; step ≥ {worst_ratio:.3} × a fresh full estimate's); max |balance| {worst_bal:.3e}; energy.conversion {:.3e} J",
        w.converted_fraction(),
        w.energy.conversion
    );
    assert!(
        batches >= 512 / (2 * cap),
        "the cap did not spread the burst"
    );
    assert!(
        fulls >= batches / demfem::step::timestep::SPECTRAL_FULL_EVERY as usize && changed > 0,
        "the step hardly follows the batches ({fulls} full estimates, changed {changed} times)"
    );
    assert!(worst_bal <= 0.05, "energy balance {worst_bal:.3e}");
}

/// The momentum correction of a conversion must stay with the particles whose state the
/// conversion changed. A separate unbonded DEM particle 1 m away from a spinning, straining
/// adaptive plate must not change its velocity when elements of the plate convert.
/// (A regression test: `coupling::apply` once spread the correction over every integrated
/// particle of every body, a 2 % change of the far particle's velocity.)
#[test]
fn momentum_correction_stays_local() {
    let extra = r#"
[[body]]
name = "far"
material = "m"
method = "dem"
bonded = false
particle_radius = 0.005
mesh = { generator = "rectangle", origin = [1.0, 1.0], size = [0.01, 0.01], cells = [1, 1] }
initial_velocity = [1.0, 0.0]
"#;
    let s = scene(0.08, 0.08, 8, 8, 0.005, 0.2, 1e15, "", extra);
    let mut w = world_of(&s);
    w.settings.energy_guard = f64::INFINITY;
    let g = Matrix3::new(50.0, 20.0, 0.0, -40.0, -30.0, 0.0, 0.0, 0.0, 0.0);
    {
        let f = w.fem.as_mut().unwrap();
        for i in 0..f.x0.len() {
            f.v[i] = g * f.x0[i];
        }
    }
    prime(&mut w);
    let d = w.dem.as_ref().unwrap();
    let far = (0..d.len()).find(|&p| d.x[p].x > 0.5).unwrap();
    let v_before = d.v[far];
    w.coupling.as_mut().unwrap().queue = (0..8).collect();
    apply(&mut w);
    let dv = (w.dem.as_ref().unwrap().v[far] - v_before).norm();
    println!("far particle: velocity change {dv:.3e} m/s on 1 m/s");
    assert!(
        dv <= 1e-12,
        "a conversion changed a far particle's velocity by {dv:.3e} m/s"
    );
}

/// Supports of adaptive bodies: the particles that replace converted elements on a supported
/// face take the support (README, known limitations, was "supports are lost"). The plate's
/// bottom nodes are held; its whole bottom row converts; the woken particles within 1.5 r of
/// the held face (the packing's first row, centres r above it) are held, no other particle
/// is, and after 200 subcycles of a plate thrown upwards they have not moved while the rest
/// of the row has.
#[test]
fn converted_supported_elements_keep_their_supports() {
    let r = 0.0025;
    let extra = r#"
[[support]]
body = "plate"
region = { box = { min = [-0.001, -0.001], max = [0.081, 0.001] } }
"#;
    let s = scene(0.08, 0.08, 8, 8, r, 0.2, 1e15, "", extra);
    let mut w = world_of(&s);
    {
        let f = w.fem.as_mut().unwrap();
        for i in 0..f.x0.len() {
            if !f.fixed[i] {
                f.v[i] = Vector3::new(0.0, 0.5, 0.0);
            }
        }
    }
    prime(&mut w);
    // The bottom row: elements with a node on y = 0.
    let bottom: Vec<u32> = {
        let f = w.fem.as_ref().unwrap();
        (0..f.elems.len() as u32)
            .filter(|&e| {
                f.elems[e as usize].nodes[..3]
                    .iter()
                    .any(|&n| f.x0[n as usize].y < 1e-12)
            })
            .collect()
    };
    w.coupling.as_mut().unwrap().queue = bottom;
    apply(&mut w);
    let d = w.dem.as_ref().unwrap();
    let held: Vec<usize> = (0..d.len())
        .filter(|&p| d.active[p] && d.fixed[p])
        .collect();
    let first_row = (0..d.len())
        .filter(|&p| d.active[p] && d.x_ref[p].y <= 1.5 * r)
        .count();
    println!(
        "supports: {} of {first_row} woken particles of the first row held",
        held.len()
    );
    // Each bottom cell's lower triangle holds the held face; its upper one touches it at a
    // corner only, so at least half of the first row is held.
    assert!(2 * held.len() >= first_row && !held.is_empty());
    assert!(held.iter().all(|&p| d.x_ref[p].y <= 1.5 * r + 1e-12));
    let mut st = Stepper::new();
    for _ in 0..200 {
        let dt = w.step_size();
        st.subcycle(&mut w, dt).expect("stable");
    }
    let d = w.dem.as_ref().unwrap();
    let moved_held = held
        .iter()
        .map(|&p| (d.x[p] - d.x_ref[p]).norm())
        .fold(0.0, f64::max);
    let moved_free = (0..d.len())
        .filter(|&p| d.active[p] && !d.fixed[p] && !d.slave[p])
        .map(|p| (d.x[p] - d.x_ref[p]).norm())
        .fold(0.0, f64::max);
    println!("after 200 subcycles: held particles moved {moved_held:.3e} m, free ones up to {moved_free:.3e} m");
    assert_eq!(moved_held, 0.0, "a held particle moved");
    assert!(moved_free > 0.0);
}

/// The 16 × 16 adaptive plate of particle radius `r`, unbreakable, moving with a uniform
/// plus a linear velocity field (so momentum corrections have work to do), primed.
fn moving_plate(r: f64) -> World {
    let s = scene(0.16, 0.16, 16, 16, r, 0.2, 1e15, "", "");
    let mut w = world_of(&s);
    w.settings.energy_guard = f64::INFINITY;
    let g = Matrix3::new(50.0, 20.0, 0.0, -40.0, -30.0, 0.0, 0.0, 0.0, 0.0);
    {
        let f = w.fem.as_mut().unwrap();
        for i in 0..f.x0.len() {
            f.v[i] = Vector3::new(3.0, -2.0, 0.0) + g * f.x0[i];
        }
    }
    prime(&mut w);
    w
}

/// Issue 14: the conversion's caches grow with the lazy lattice. A batch that creates particles
/// (and bonds to the existing ones) extends the per-particle bond and carrier lists and stays
/// local; it must give what a full pass over the whole world gives from the same state: the
/// same activity, slave status, weights, ties and slaves, and masses and velocities equal to
/// round-off (the momentum correction's sums run over the touched set instead of the world,
/// so they differ in their last bits: 1e-12 relative is a thousand times that). Small particles
/// (several per element) and large ones (siteless elements, carried by a neighbour's particle).
#[test]
fn grown_caches_batch_equals_a_full_pass() {
    for r in [0.0025, 0.006] {
        let mut w = moving_plate(r);
        // A front crossing the plate (elements in mesh order, row by row), with a few
        // scattered ones: most batches need particles ahead of the front.
        let ne = w.fem.as_ref().unwrap().elems.len() as u32;
        let scattered = shuffled(ne as usize, 0x9E37_79B9_7F4A_7C15);
        let order: Vec<Vec<u32>> = (0..16u32)
            .map(|b| {
                vec![
                    4 * b,
                    4 * b + 1,
                    4 * b + 2,
                    4 * b + 3,
                    scattered[b as usize],
                ]
            })
            .collect();
        let mut grown = 0;
        for chunk in &order {
            let np0 = w.dem.as_ref().unwrap().len();
            let local = w.coupling.as_ref().unwrap().local.is_some();
            let mut full = w.clone();
            {
                // No caches and no batch yet: the full pass of a world's first batch.
                let c = full.coupling.as_mut().unwrap();
                c.local = None;
                c.events.clear();
                c.queue = chunk.to_vec();
            }
            w.coupling.as_mut().unwrap().queue = chunk.to_vec();
            let n = apply(&mut w);
            assert_eq!(n, apply(&mut full));
            if local && w.dem.as_ref().unwrap().len() > np0 {
                grown += 1;
            }
            let (f, ff) = (w.fem.as_ref().unwrap(), full.fem.as_ref().unwrap());
            let (d, df) = (w.dem.as_ref().unwrap(), full.dem.as_ref().unwrap());
            let (c, cf) = (
                w.coupling.as_ref().unwrap(),
                full.coupling.as_ref().unwrap(),
            );
            let close = |a: f64, b: f64, scale: f64| (a - b).abs() <= 1e-12 * scale;
            let m_max = f
                .mass
                .iter()
                .chain(&d.mass)
                .fold(0.0, |a: f64, &b| a.max(b));
            let v_max =
                f.v.iter()
                    .chain(&d.v)
                    .fold(0.0, |a: f64, b| a.max(b.norm()));
            assert_eq!(d.len(), df.len());
            for j in 0..f.x0.len() {
                assert!(close(f.mass[j], ff.mass[j], m_max), "node {j} mass");
                assert!((f.v[j] - ff.v[j]).norm() <= 1e-12 * v_max, "node {j} v");
            }
            for p in 0..d.len() {
                assert_eq!(
                    (d.active[p], d.slave[p], d.fixed[p]),
                    (df.active[p], df.slave[p], df.fixed[p]),
                    "particle {p} status"
                );
                assert!(close(d.mass[p], df.mass[p], m_max), "particle {p} mass");
                assert!(close(c.palpha[p], cf.palpha[p], 1.0), "particle {p} α");
                assert!((d.v[p] - df.v[p]).norm() <= 1e-12 * v_max, "particle {p} v");
                assert!(close(d.tie_row[p], df.tie_row[p], df.tie_row[p].abs()));
            }
            for (b, bf) in d.bonds.iter().zip(&df.bonds) {
                assert!(close(b.weight, bf.weight, 1.0) && b.broken == bf.broken);
            }
            assert_eq!(c.slaves, cf.slaves);
            assert_eq!(c.ties.len(), cf.ties.len());
            for (t, tf) in c.ties.iter().zip(&cf.ties) {
                assert_eq!((t.p, t.elem), (tf.p, tf.elem));
                assert!(close(t.k, tf.k, tf.k));
            }
            assert!(close(c.dt_ties, cf.dt_ties, cf.dt_ties.min(1.0)));
            let (e, ef) = (c.events.last().unwrap(), cf.events.last().unwrap());
            // Both are differences of sums of |Σ m x| (round-off ~1e-16 of it per term).
            let moment = totals(&w).moment.norm();
            assert!(
                (e.first_moment_shift - ef.first_moment_shift).abs() <= 1e-12 * moment,
                "first-moment shift {} vs full pass {}",
                e.first_moment_shift,
                ef.first_moment_shift
            );
            assert!(close(c.unassigned_mass, cf.unassigned_mass, m_max));
        }
        println!("r = {r}: {grown} of 16 batches grew the caches");
        // The front creates particles in most batches (12 and 6 of 16 at the two radii).
        assert!(grown >= 4, "too few batches created particles: {grown}");
    }
}

/// A restored world rebuilds the conversion's caches from its state at the next batch (they are
/// not serialized). When that batch creates particles it must decide them as the uninterrupted
/// run's grown caches do: a front of batches run twice, once uninterrupted and once dropping
/// the caches before every batch (what a checkpoint or FMU-state restore does), gives the same
/// masses, velocities, activity and ties bit for bit.
#[test]
fn batches_after_a_restore_equal_the_uninterrupted_run() {
    for r in [0.0025, 0.006] {
        let mut w = moving_plate(r);
        let mut restored = w.clone();
        let ne = w.fem.as_ref().unwrap().elems.len() as u32;
        let scattered = shuffled(ne as usize, 0x9E37_79B9_7F4A_7C15);
        for b in 0..16u32 {
            let chunk = vec![
                4 * b,
                4 * b + 1,
                4 * b + 2,
                4 * b + 3,
                scattered[b as usize],
            ];
            w.coupling.as_mut().unwrap().queue = chunk.clone();
            apply(&mut w);
            let c = restored.coupling.as_mut().unwrap();
            c.local = None;
            c.queue = chunk;
            apply(&mut restored);
            let (d, dr) = (w.dem.as_ref().unwrap(), restored.dem.as_ref().unwrap());
            let (f, fr) = (w.fem.as_ref().unwrap(), restored.fem.as_ref().unwrap());
            assert_eq!(f.mass, fr.mass, "r = {r}, batch {b}: node masses");
            assert_eq!(f.v, fr.v, "r = {r}, batch {b}: node velocities");
            assert_eq!(d.mass, dr.mass, "r = {r}, batch {b}: particle masses");
            assert_eq!(d.v, dr.v, "r = {r}, batch {b}: particle velocities");
            assert_eq!(d.active, dr.active, "r = {r}, batch {b}: activity");
            assert_eq!(d.slave, dr.slave, "r = {r}, batch {b}: slaves");
            let (c, cr) = (
                w.coupling.as_ref().unwrap(),
                restored.coupling.as_ref().unwrap(),
            );
            let ties = |c: &demfem::coupling::Coupling| -> Vec<(u32, u32, f64)> {
                c.ties.iter().map(|t| (t.p, t.elem, t.k)).collect()
            };
            assert_eq!(ties(c), ties(cr), "r = {r}, batch {b}: ties");
        }
    }
}
