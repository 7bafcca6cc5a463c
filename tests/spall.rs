//! Oracles: DEM-SPALL, VAL-SPALL (§5.1 physics-sanity trend x_s ∝ t_d only).
//!
//! DEM-SPALL (docs/verification.md §2.7): 1D Hopkinson spall in a bonded chain.
//!
//! A chain of N equal particles (mass m, spacing d, bonds of stiffness k between consecutive
//! particles only, k_T = 0, no damping) is loaded at its left end by a compressive triangular
//! pulse of peak σ0 (a pressure on the first particle over the area A) whose front is smoothed
//! over r = 20d (linear rise over r/c) and which decays linearly over λ = 400d; the right end is
//! free. The reflected tension first exceeds σ_t = R_n/A at `x_s = σ_t λ/(2σ0)` from the free
//! end (sharp-front theory) and the scab flies off at `v_scab = (2σ0 − σ_t)/(ρc)`.
//!
//! Units. Chain: c = d√(k/m), ρ = m/(A d), so ρc = √(k m)/A and the velocity unit is
//! σ0/(ρc) = σ0 A/√(k m) (the particle velocity behind a wave of stress σ0). Distances: the end
//! particle stands for the cell [x_end − d/2, x_end + d/2], so the free surface is at
//! x_end + d/2 and the j-th bond from the end lies at exactly j·d from it; a break there leaves
//! a scab of j particles. x_s is that j·d for the first bond to break.
//!
//! Oracles of §2.7 and how they are read here:
//! * x_s: §2.7 gives the analytic 50, 100, 150 d and the [R] (`spall1d.py`) lattice values 38,
//!   88, 138 d, "offset ≈ r/2 + 2d" from the smoothed front, with the tolerance "x_s within
//!   r/2 + 3d". The band r/2 + 3d = 13 d is the documented offset (12 d) plus 1 d; it is
//!   centred on the *analytic* value σ_t λ/(2σ0): the test asserts |x_s − σ_t λ/(2σ0)| ≤ r/2 + 3d.
//!   The [R] values are reported beside it, and checked as a regression at a fine step (below).
//! * v_scab: within 4 % of the [R] values 1.790, 1.538, 1.285 σ0/(ρc), which lie 2–3 % above
//!   the analytic (2 − σ_t/σ0) = 1.75, 1.50, 1.25.
//!
//! Finding: the lattice x_s depends on the time step. At the solver's own step (safety 0.9 of
//! the chain's stable step √(m/k), Courant number 0.9) the first break is at 44, 94, 144 d; at a
//! quarter of it (Courant number 0.225) the run reproduces [R] (37, 88, 138 d; v within 0.5 %):
//! `spall1d.py`'s numbers are the time-converged lattice answer. (At Courant number 1, the
//! chain's "magic" step, x_s is exactly the analytic 50, 100, 150 d.)
//!
//! After the first break the smoothed front keeps breaking bonds in a band behind it: with a
//! front of finite rise the release wave of a break travels with the reflected peak, and the
//! ramp ahead of it is already above σ_t (how many bonds go depends on the step too: 154, 128,
//! 70 at Courant number 0.9 against 21, 16, 13 at 0.225). The outermost piece at the end is then
//! smaller than the first scab, and fragments of that band later catch up with the scab and
//! hit it (real collisions, through the contact left by the broken bond). So the scab velocity
//! is taken from `metrics::pieces` right after the first break, and the momentum of the
//! particles outboard of the first break is checked to stay constant (to round-off) for as long
//! as nothing touches them from inboard.

use demfem::dem::packing::BondSpec;
use demfem::dem::{Bond, ContactMaterial, Dem};
use demfem::load::History;
use demfem::metrics;
use demfem::step::{prime, Stepper};
use demfem::world::{Source, World, Zone};
use nalgebra::Vector3;
#[path = "common/oracle.rs"]
mod oracle;

/// Particle spacing d = 2r (m).
const D: f64 = 0.01;
/// Particle mass (kg).
const M: f64 = 0.01;
/// Bond stiffness (N/m): c = d√(k/m) = 1000 m/s.
const K: f64 = 1.0e8;
/// Loaded (and bond) area A (m²).
const A: f64 = D * D;
/// Peak pressure σ0 (Pa): bond strain σ0 A/(k d) = 1e-3, small against the spacing.
const SIGMA0: f64 = 1.0e7;
/// Particles in the chain: 600 d long, longer than the whole pulse (r + λ = 420 d), so the
/// loaded end is unloaded again before the reflected tension gets back to it.
const N: usize = 601;
/// Front smoothing r and decay length λ of docs/verification.md §2.7, in d.
const RISE_D: f64 = 20.0;
const LAMBDA_D: f64 = 400.0;
/// σ_t/σ0 of §2.7 and the [R] values of x_s (d) and v_scab (σ0/(ρc)).
const CASES: [(f64, f64, f64); 3] = [
    (0.25, 38.0, 1.790),
    (0.5, 88.0, 1.538),
    (0.75, 138.0, 1.285),
];

/// Wave speed c = d√(k/m) (m/s).
fn wave_speed() -> f64 {
    D * (K / M).sqrt()
}

/// Velocity unit σ0/(ρc) = σ0 A/√(k m) (m/s), with ρ = m/(A d).
fn velocity_unit() -> f64 {
    let rho = M / (A * D);
    SIGMA0 / (rho * wave_speed())
}

/// What one spall run measured.
#[derive(Debug)]
struct Spall {
    /// Distance of the first broken bond from the free end, in d (the one nearest to the free
    /// end if several broke in the same subcycle).
    xs: f64,
    /// All bonds that broke in that first subcycle, in d.
    first_batch: Vec<f64>,
    /// Particles of the piece holding the free-end particle right after the first break.
    scab_particles: usize,
    /// Whether `pieces` marked it a main piece.
    scab_main: bool,
    /// `fragments(…, 2)` right after the first break: count and ejected mass (kg).
    fragments_count: usize,
    ejected_mass: f64,
    /// Scab mass (kg).
    scab_mass: f64,
    /// Its centre-of-mass velocity along x, in σ0/(ρc).
    v_scab: f64,
    /// Time of the first break (s).
    t_break: f64,
    /// Largest relative change of the momentum of the particles outboard of the first break
    /// while nothing touched them from inboard (None if the run stopped at the first break).
    momentum_drift: Option<f64>,
    /// How long that free flight lasted (s): until a fragment from inboard caught up with the
    /// scab, or the end of the run.
    free_flight: f64,
    /// Bonds broken at the end.
    broken: usize,
    /// |energy.balanceError| at the end.
    balance: f64,
}

/// The chain with bond tensile strength R_n = σ_t A, loaded by a triangle of rise `rise_d`·d/c
/// and decay λ/c.
fn chain_world(sigma_t: f64, rise_d: f64) -> World {
    chain_world_lambda(sigma_t, rise_d, LAMBDA_D)
}

/// [`chain_world`] with the decay length `lambda_d` (in d) instead of λ = 400 d.
fn chain_world_lambda(sigma_t: f64, rise_d: f64, lambda_d: f64) -> World {
    let mut dem = Dem::new(3);
    dem.materials.push(ContactMaterial {
        friction: 0.0,
        damping_ratio: 0.0,
    });
    for i in 0..N {
        // Contact stiffness k (the contact left by a broken bond), no tangential stiffness.
        dem.add_particle(
            Vector3::new(i as f64 * D, 0.0, 0.0),
            0.5 * D,
            M,
            K,
            0.0,
            0,
            0,
        );
    }
    let made = dem.bond_body(
        0,
        1e-6,
        BondSpec {
            kn: K,
            ks: 0.0,
            damping_ratio: 0.0,
            friction: 0.0,
            rn: sigma_t * A,
            // No shear force acts (k_T = 0); an infinite strength keeps the shear branch off
            // (the rule is |F_T| ≥ R_T, which a zero strength would meet at zero force).
            rt: f64::INFINITY,
        },
    );
    assert_eq!(made, N - 1, "bonds only between consecutive particles");
    assert!(dem.bonds.iter().all(|b| b.i.abs_diff(b.j) == 1));
    dem.skin = 0.1 * 0.5 * D;
    let c = wave_speed();
    let mut world = World::empty(3, 1.0);
    world.settings.parallel = false;
    world.dem = Some(dem);
    world.zones.push(Zone {
        name: "end".into(),
        faces: vec![],
        face_particles: vec![],
        pending: vec![],
        // Outward normal −x: the pressure −p·(−A x̂) pushes particle 0 into the chain.
        particles: vec![(0, Vector3::new(-A, 0.0, 0.0))],
        source: Source::History(History::Triangle {
            peak: SIGMA0,
            duration: lambda_d * D / c,
            arrival: 0.0,
            rise: rise_d * D / c,
        }),
        applied: 0.0,
    });
    prime(&mut world);
    world
}

/// Distance of bond `b` from the free surface in d: the j-th bond from the end joins the
/// particles N − 1 − j and N − j (0-based) and lies at j·d.
fn bond_distance(b: &Bond) -> f64 {
    (N as u32 - b.i.max(b.j)) as f64
}

/// Runs the chain at `dt_factor` times the solver's step (`until_first`: stop at the first
/// break), measuring x_s and the scab.
fn spall(sigma_t: f64, rise_d: f64, dt_factor: f64, until_first: bool) -> Spall {
    spall_lambda(sigma_t, rise_d, LAMBDA_D, dt_factor, until_first)
}

/// [`spall`] with the decay length `lambda_d` (in d).
fn spall_lambda(
    sigma_t: f64,
    rise_d: f64,
    lambda_d: f64,
    dt_factor: f64,
    until_first: bool,
) -> Spall {
    let mut world = chain_world_lambda(sigma_t, rise_d, lambda_d);
    let c = wave_speed();
    let t_end = ((N - 1) as f64 + RISE_D + lambda_d + 100.0) * D / c;
    let dt = world.step_size() * dt_factor;
    assert!(dt.is_finite() && dt > 0.0);
    let mut stepper = Stepper::new();
    let mut first: Option<Spall> = None;
    let mut scab_momentum = Vector3::zeros();
    // Index of the first broken bond, and whether the scab has touched its neighbour since.
    let mut first_bond = usize::MAX;
    let mut touched = false;
    while world.time < t_end {
        stepper.subcycle(&mut world, dt).expect("stable run");
        if let Some(s) = first.as_mut() {
            let dem = world.dem.as_ref().unwrap();
            // Until a fragment from inboard catches up with the scab (the broken bond at the
            // first-break plane closes: overlap > 0), nothing acts on the scab from outside.
            touched |= dem.bonds[first_bond].gap > 0.0;
            if !touched {
                let p: Vector3<f64> = (N - s.scab_particles..N)
                    .map(|i| dem.v[i] * dem.mass[i])
                    .sum();
                let drift = (p - scab_momentum).norm() / scab_momentum.norm();
                s.momentum_drift = Some(s.momentum_drift.unwrap_or(0.0).max(drift));
                s.free_flight = world.time - s.t_break;
            }
            continue;
        }
        let dem = world.dem.as_ref().unwrap();
        let mut batch: Vec<f64> = dem
            .bonds
            .iter()
            .filter(|b| b.broken)
            .map(bond_distance)
            .collect();
        if batch.is_empty() {
            continue;
        }
        batch.sort_by(f64::total_cmp);
        // Pieces are ordered by their smallest particle index: the one holding the free-end
        // particle is the last.
        let pieces = metrics::pieces(dem, None);
        let scab = pieces.last().unwrap();
        let fr = metrics::fragments(dem, None, 2);
        scab_momentum = scab.velocity * scab.mass;
        first_bond = dem
            .bonds
            .iter()
            .position(|b| b.broken && bond_distance(b) == batch[0])
            .unwrap();
        first = Some(Spall {
            t_break: world.time,
            free_flight: 0.0,
            xs: batch[0],
            first_batch: batch,
            scab_particles: scab.particles,
            scab_main: scab.main,
            fragments_count: fr.count,
            ejected_mass: fr.ejected_mass,
            scab_mass: scab.mass,
            v_scab: scab.velocity.x / velocity_unit(),
            momentum_drift: None,
            broken: 0,
            balance: 0.0,
        });
        if until_first {
            break;
        }
    }
    let mut s = first.expect("the chain spalls");
    s.momentum_drift.get_or_insert(0.0);
    let dem = world.dem.as_ref().unwrap();
    s.broken = dem.bonds.iter().filter(|b| b.broken).count();
    s.balance = world.energy.balance_error().abs();
    s
}

/// The §2.7 tolerance band on x_s: r/2 + 3d, in d.
fn xs_band() -> f64 {
    RISE_D / 2.0 + 3.0
}

/// Checks what every spall run must show about the scab identified by the fragment metrics.
fn check_scab(s: &Spall) {
    assert_eq!(
        s.scab_particles as f64, s.xs,
        "the piece holding the free end is the scab outboard of the first break"
    );
    assert!(!s.scab_main, "the scab is detached, not the main piece");
    assert_eq!(
        s.fragments_count, 1,
        "one fragment right after the first break"
    );
    assert_eq!(s.ejected_mass, s.scab_mass);
    let m = s.scab_particles as f64 * M;
    assert!((s.scab_mass - m).abs() <= 1e-12 * m);
}

fn run_cases(dt_factor: f64, label: &str) -> Vec<Spall> {
    let dt = chain_world(SIGMA0, RISE_D).step_size() * dt_factor;
    println!(
        "{label}: dt = {:.4} √(m/k) = Courant number c dt/d",
        dt / (M / K).sqrt()
    );
    CASES
        .iter()
        .map(|&(ratio, xs_r, v_r)| {
            let s = spall(ratio * SIGMA0, RISE_D, dt_factor, false);
            let xs_theory = ratio * LAMBDA_D / 2.0;
            let v_theory = 2.0 - ratio;
            println!(
                "  σt/σ0 = {ratio}: x_s = {} d (theory {xs_theory}, [R] {xs_r}, band ±{}), \
                 v_scab = {:.4} (theory {v_theory}, [R] {v_r}, {:+.2} % of [R]), \
                 first batch {:?}, bonds broken {}, momentum drift {:.1e} over {:.0} d/c of free flight, \
                 |balance| {:.1e}",
                s.xs,
                xs_band(),
                s.v_scab,
                100.0 * (s.v_scab / v_r - 1.0),
                s.first_batch,
                s.broken,
                s.momentum_drift.unwrap(),
                s.free_flight * wave_speed() / D,
                s.balance,
            );
            check_scab(&s);
            assert!(
                s.momentum_drift.unwrap() <= 1e-10,
                "σt/σ0 = {ratio}: the scab's momentum changed in free flight by {:e}",
                s.momentum_drift.unwrap()
            );
            assert!(
                s.free_flight * wave_speed() / D >= 50.0,
                "σt/σ0 = {ratio}: the scab flew freely for only {} s",
                s.free_flight
            );
            assert!(s.balance <= 0.01, "σt/σ0 = {ratio}: balance {}", s.balance);
            s
        })
        .collect()
}

/// §2.7 at the solver's own step: x_s within r/2 + 3d of σ_t λ/(2σ0) (the number compared
/// with is the analytic 50, 100, 150 d; the band holds the documented smoothed-front offset of
/// [R]), v_scab within 4 % of [R].
#[test]
fn dem_spall_smoothed_front() {
    let runs = run_cases(1.0, "solver step");
    for (s, &(ratio, xs_r, v_r)) in runs.iter().zip(&CASES) {
        let xs_theory = ratio * LAMBDA_D / 2.0;
        assert!(
            (s.xs - xs_theory).abs() <= xs_band(),
            "σt/σ0 = {ratio}: x_s = {} d, analytic {xs_theory} d, band ±{} d",
            s.xs,
            xs_band()
        );
        // The [R] values lie inside the same band around the analytic ones (38 vs 50, …).
        assert!((xs_r - xs_theory).abs() <= xs_band());
        assert!(
            (s.v_scab / v_r - 1.0).abs() <= 0.04,
            "σt/σ0 = {ratio}: v_scab = {} σ0/(ρc), [R] {v_r}",
            s.v_scab
        );
    }
}

/// The same at a quarter of the solver's step (Courant number 0.225): the §2.7 oracles, and a
/// regression on the [R] lattice values themselves, which a time-converged run reproduces
/// (tighter than §2.7, which gives no tolerance for this: x_s within 2d, v_scab within 1 %).
#[test]
fn dem_spall_fine_step_reproduces_reference() {
    let runs = run_cases(0.25, "quarter step");
    for (s, &(ratio, xs_r, v_r)) in runs.iter().zip(&CASES) {
        let xs_theory = ratio * LAMBDA_D / 2.0;
        assert!((s.xs - xs_theory).abs() <= xs_band());
        assert!((s.v_scab / v_r - 1.0).abs() <= 0.04);
        assert!(
            (s.xs - xs_r).abs() <= 2.0,
            "σt/σ0 = {ratio}: x_s = {} d, [R] {xs_r} d",
            s.xs
        );
        assert!(
            (s.v_scab / v_r - 1.0).abs() <= 0.01,
            "σt/σ0 = {ratio}: v_scab = {}, [R] {v_r}",
            s.v_scab
        );
    }
}

/// Documented negative test (§2.7): a sharp front (rise < 5d/c) makes the chain ring, and the
/// ringing breaks bonds spuriously near the free end, closer to it than the oracle allows. At
/// σ_t/σ0 = 0.25 the first break is at the free end itself (≤ 3d; theory 50 d); at 0.5 and 0.75
/// it comes at about half to two thirds of the analytic depth. This is a real lattice artefact
/// of the sharp front, not a solver fault; the smoothed front of the positive tests avoids it.
#[test]
fn dem_spall_sharp_front_breaks_spuriously() {
    for rise in [0.0, 2.0, 4.0] {
        for &(ratio, _, _) in &CASES {
            let s = spall(ratio * SIGMA0, rise, 1.0, true);
            let xs_theory = ratio * LAMBDA_D / 2.0;
            println!(
                "rise {rise} d/c, σt/σ0 = {ratio}: first break at {} d (batch {:?}), theory {xs_theory} d",
                s.xs, s.first_batch
            );
            assert!(
                s.xs < xs_theory - xs_band(),
                "rise {rise} d/c, σt/σ0 = {ratio}: the first break at {} d is not spurious",
                s.xs
            );
            if ratio == 0.25 {
                assert!(
                    s.xs <= 3.0,
                    "rise {rise} d/c: the ringing should break a bond at the free end, first break at {} d",
                    s.xs
                );
            }
        }
    }
}

/// VAL-SPALL, physics-sanity part (docs/verification.md §5.1, last paragraph): the scab
/// thickness x_s ≈ σ_t λ/(2σ0) with λ = c t_d is for checking trends, x_s ∝ σ_t and x_s ∝ t_d,
/// not magnitudes. x_s ∝ σ_t is asserted above (three σ_t at one λ); here t_d is halved
/// (λ = 400 d → 200 d) at σ_t/σ0 = 0.5. The continuum answer with the smoothed front is still
/// exactly σ_t λ/(2σ0) (the reflected and incident ramps superpose linearly: checked by hand
/// for r = 20 d, λ = 200, 400 d); the lattice breaks nearer the free end because its
/// dispersion spreads the front over the distance travelled (§2.7: offset ≈ r/2 + 2d at
/// λ = 400 d), so each run's x_s must lie in [σ_t λ/(2σ0) − (r/2 + 3d), σ_t λ/(2σ0)] (50 d and
/// 100 d here), and the difference x_s(400 d) − x_s(200 d), the trend, is then σ_t Δλ/(2σ0) =
/// 50 d within the same r/2 + 3d = 13 d. The offset is not the same in both runs (it grows
/// with the travel), so no tighter bound on the difference follows.
/// (The class-agreement protocol of §5.1 — ≥ 6 slabs classified against the UFC 3-340-02 /
/// McVay / Morishita spall and breach curves — needs those curves digitised from the primary
/// documents, which §5.1 forbids taking from memory; it is not implemented.)
#[test]
fn val_spall_scab_thickness_follows_pulse_duration() {
    let ratio = 0.5;
    let xs: Vec<f64> = [200.0, LAMBDA_D]
        .iter()
        .map(|&lambda| {
            let s = spall_lambda(ratio * SIGMA0, RISE_D, lambda, 1.0, true);
            let theory = ratio * lambda / 2.0;
            println!(
                "VAL-SPALL trend: λ = {lambda} d (t_d = {:.1} µs), σt/σ0 = {ratio}: x_s = {} d (σ_t λ/(2σ0) = {theory} d)",
                lambda * D / wave_speed() * 1e6,
                s.xs
            );
            assert!(
                s.xs <= theory && s.xs >= theory - xs_band(),
                "λ = {lambda} d: x_s = {} d, analytic {theory} d, band −{} d",
                s.xs,
                xs_band()
            );
            s.xs
        })
        .collect();
    let diff = xs[1] - xs[0];
    let want = ratio * (LAMBDA_D - 200.0) / 2.0;
    oracle::report(
        "VAL-SPALL",
        "val_spall_scab_thickness_follows_pulse_duration:Δx_s",
        format!("{want}±{} d", xs_band()),
        format!("{diff} d"),
    );
    assert!(
        (diff - want).abs() <= xs_band(),
        "x_s ∝ t_d: Δx_s = {diff} d, σ_t Δλ/(2σ0) = {want} d"
    );
}
