//! Oracles: DEM-COL-1, DEM-COL-2, DEM-DT, STB-9, DEM-FR-1..3, DEM-EL-2D, DEM-EL-3D, DEM-STR, DEM-WAVE, DEM-CONS.
//!
//! DEM verification oracles of docs/verification.md §2 and STB-9 (§7): normal collisions, the
//! critical step, friction, bonded-lattice elasticity, waves, strength and conservation.
//! Every test prints what it measured next to the oracle and asserts the tolerance that
//! docs/verification.md gives for it. Run in release: `cargo test --release --test dem_verification
//! -- --nocapture`.

use demfem::dem::lattice::{directions, fcc_3d, hex_2d, strengths, Stiffness};
use demfem::dem::packing::{cell_volume, BondSpec};
use demfem::dem::{pair_force, ContactMaterial, Dashpot, Dem, Law, Wall};
use demfem::step::{prime, Stepper};
use demfem::world::World;
use nalgebra::{Matrix3, Vector3};
use std::f64::consts::PI;
#[path = "common/oracle.rs"]
mod oracle;

// ---------------------------------------------------------------------------------------------
// Helpers
// ---------------------------------------------------------------------------------------------

/// xorshift64* generator: deterministic test input.
struct Rng(u64);

impl Rng {
    fn new(seed: u64) -> Self {
        Rng(seed.max(1))
    }
    /// Uniform in [0, 1).
    fn uniform(&mut self) -> f64 {
        let mut x = self.0;
        x ^= x >> 12;
        x ^= x << 25;
        x ^= x >> 27;
        self.0 = x;
        (x.wrapping_mul(0x2545_F491_4F6C_DD1D) >> 11) as f64 / (1u64 << 53) as f64
    }
    /// Uniform in [a, b).
    fn range(&mut self, a: f64, b: f64) -> f64 {
        a + (b - a) * self.uniform()
    }
}

/// A wall through `point` with unit `normal`, friction μ and damping ratio ζ.
fn wall(point: Vector3<f64>, normal: Vector3<f64>, friction: f64, damping_ratio: f64) -> Wall {
    Wall {
        point,
        normal: normal.normalize(),
        friction,
        damping_ratio,
        ft: vec![],
        gap: vec![],
        fd: vec![],
    }
}

/// Bonds that never break, with stiffnesses (k_n, k_T) and no damping.
fn unbreakable(kn: f64, ks: f64) -> BondSpec {
    BondSpec {
        kn,
        ks,
        damping_ratio: 0.0,
        friction: 0.0,
        rn: f64::INFINITY,
        rt: f64::INFINITY,
    }
}

/// A periodic hexagonal (triangular) lattice of discs, spacing `d`, `nx` particles per row and
/// `ny` rows (even), box (nx d, ny d √3/2), bonded to its 6 neighbours with (k_n, k_T). The
/// contact stiffnesses of the particles are (k_n, k_T) too. Material 0 is frictionless.
fn hex_periodic(nx: usize, ny: usize, d: f64, m: f64, k: Stiffness) -> Dem {
    assert!(
        ny % 2 == 0,
        "a periodic hexagonal lattice needs an even number of rows"
    );
    let mut dem = Dem::new(2);
    let dy = d * 3f64.sqrt() / 2.0;
    for j in 0..ny {
        for i in 0..nx {
            let x = (i as f64 + 0.5 * (j % 2) as f64) * d;
            dem.add_particle(
                Vector3::new(x, j as f64 * dy, 0.0),
                0.5 * d,
                m,
                k.kn,
                k.ks,
                0,
                0,
            );
        }
    }
    dem.materials.push(ContactMaterial {
        friction: 0.0,
        damping_ratio: 0.0,
    });
    dem.period = Vector3::new(nx as f64 * d, ny as f64 * dy, 0.0);
    let made = dem.bond_body(0, 1e-6, unbreakable(k.kn, k.ks));
    assert_eq!(
        made,
        3 * nx * ny,
        "every particle of the periodic lattice has six bonds"
    );
    assert_lattice_directions(&dem);
    dem
}

/// Every bond of a perfect lattice lies along ± one of `lattice::directions`.
fn assert_lattice_directions(dem: &Dem) {
    let dirs = directions(dem.dim);
    for b in &dem.bonds {
        let n = dem.branch(b.i as usize, b.j as usize).normalize();
        assert!(
            dirs.iter().any(|d| (n.dot(d).abs() - 1.0).abs() < 1e-12),
            "bond along {n:?}"
        );
    }
}

/// A periodic FCC lattice of spheres, nearest-neighbour spacing `d`, n³ conventional cells of
/// side d√2 (n ≥ 2: the minimum-image convention needs a box wider than 2d), bonded to its 12
/// neighbours with (k_n, k_T).
fn fcc_periodic(n: usize, d: f64, m: f64, k: Stiffness) -> Dem {
    let a = d * 2f64.sqrt();
    let basis = [
        [0.0, 0.0, 0.0],
        [0.5, 0.5, 0.0],
        [0.5, 0.0, 0.5],
        [0.0, 0.5, 0.5],
    ];
    let mut dem = Dem::new(3);
    for kz in 0..n {
        for jy in 0..n {
            for ix in 0..n {
                for b in &basis {
                    let p = Vector3::new(ix as f64 + b[0], jy as f64 + b[1], kz as f64 + b[2]) * a;
                    dem.add_particle(p, 0.5 * d, m, k.kn, k.ks, 0, 0);
                }
            }
        }
    }
    dem.materials.push(ContactMaterial {
        friction: 0.0,
        damping_ratio: 0.0,
    });
    dem.period = Vector3::repeat(n as f64 * a);
    let made = dem.bond_body(0, 1e-6, unbreakable(k.kn, k.ks));
    assert_eq!(
        made,
        6 * 4 * n * n * n,
        "every particle of the periodic FCC lattice has twelve bonds"
    );
    assert_lattice_directions(&dem);
    dem
}

/// A world around `dem`, serial force loops, no gravity.
fn world_of(dem: Dem, thickness: f64) -> World {
    let mut w = World::empty(dem.dim, thickness);
    w.settings.parallel = false;
    w.dem = Some(dem);
    w
}

/// Relative error.
fn rel(a: f64, b: f64) -> f64 {
    (a - b).abs() / b.abs()
}

// ---------------------------------------------------------------------------------------------
// DEM-COL-1/2: normal collision (docs/verification.md §2.1)
// ---------------------------------------------------------------------------------------------

/// Exact contact duration and restitution of the linear spring–dashpot for ζ (ω0 = 1 units:
/// returns ω0·t_c and e).
fn collision_exact(zeta: f64, dashpot: Dashpot) -> (f64, f64) {
    let beta = zeta;
    let wd = (1.0 - zeta * zeta).sqrt();
    match dashpot {
        Dashpot::OverlapEnd => {
            let tc = PI / wd;
            (tc, (-beta * tc).exp())
        }
        Dashpot::NoTension => {
            let phi = (2.0 * beta * wd).atan2(wd * wd - beta * beta);
            let tc = (PI - phi) / wd;
            let e = (-beta * tc).exp() * ((beta / wd) * (wd * tc).sin() - (wd * tc).cos());
            (tc, e)
        }
    }
}

/// What one collision run measured.
struct Collision {
    tc: f64,
    e: f64,
    tc_exact: f64,
    e_exact: f64,
    momentum_error: f64,
}

/// Head-on collision: particle 1 (mass m1) at v0 = 1e-3 onto particle 2 (mass m2, at rest),
/// or onto a rigid wall when `m2` is None (m_eff = m1). k_n = 1, radii 0.5. Δt = t_c/`steps`
/// with t_c the exact duration of the convention; contact starts `offset` steps after t = 0. Measures t_c by linear interpolation of the
/// overlap zero crossing at the start and of the overlap (overlap-end) or of the unclipped
/// normal force k_n δ + c_n δ̇ (no-tension) at the end, and e from the separation velocity.
fn collide(
    zeta: f64,
    dashpot: Dashpot,
    steps: f64,
    offset: f64,
    m1: f64,
    m2: Option<f64>,
) -> Collision {
    let (kn, r, v0) = (1.0, 0.5, 1e-3);
    let meff = m2.map_or(m1, |m2| m1 * m2 / (m1 + m2));
    let w0 = (kn / meff).sqrt();
    let (tcn, e_exact) = collision_exact(zeta, dashpot);
    let tc_exact = tcn / w0;
    let dt = tc_exact / steps;
    let mut dem = Dem::new(3);
    dem.dashpot = dashpot;
    dem.materials.push(ContactMaterial {
        friction: 0.0,
        damping_ratio: zeta,
    });
    let gap0 = v0 * offset * dt;
    dem.skin = 0.05;
    let cn;
    match m2 {
        Some(m2) => {
            dem.add_particle(Vector3::zeros(), r, m1, kn, 0.0, 0, 0);
            dem.add_particle(Vector3::new(2.0 * r + gap0, 0.0, 0.0), r, m2, kn, 0.0, 0, 0);
            dem.v[0] = Vector3::new(v0, 0.0, 0.0);
            cn = 2.0 * zeta * (meff * kn).sqrt();
        }
        None => {
            dem.add_particle(Vector3::new(r + gap0, 0.0, 0.0), r, m1, kn, 0.0, 0, 0);
            dem.v[0] = Vector3::new(-v0, 0.0, 0.0);
            dem.walls
                .push(wall(Vector3::zeros(), Vector3::x(), 0.0, zeta));
            cn = 2.0 * zeta * (m1 * kn).sqrt();
        }
    }
    let mut world = world_of(dem, 1.0);
    world.settings.dt_fixed = Some(dt);
    prime(&mut world);
    let p0 = world.dem.as_ref().unwrap().momentum();
    let p_scale = m1 * v0;
    // Overlap δ and approach speed −δ̇ as the next force evaluation sees them.
    let state = |w: &World| -> (f64, f64) {
        let d = w.dem.as_ref().unwrap();
        if d.len() == 2 {
            let gap = d.x[1].x - d.x[0].x;
            (2.0 * r - gap, d.v[0].x - d.v[1].x)
        } else {
            (r - d.x[0].x, -d.v[0].x)
        }
    };
    let mut stepper = Stepper::new();
    let (mut t_start, mut t_end) = (None, None);
    let (d0, a0) = state(&world);
    let (mut delta_prev, mut force_prev, mut t_prev) = (d0, kn * d0 + cn * a0, 0.0);
    let mut momentum_error: f64 = 0.0;
    let mut after = 0;
    while after < 20 {
        stepper.subcycle(&mut world, dt).expect("collision run");
        let t = world.time;
        let (delta, approach) = state(&world);
        let force = kn * delta + cn * approach;
        if t_start.is_none() && delta_prev < 0.0 && delta >= 0.0 {
            t_start = Some(t_prev + dt * (-delta_prev) / (delta - delta_prev));
        }
        if t_start.is_some() && t_end.is_none() {
            let (a, b) = match dashpot {
                Dashpot::OverlapEnd => (delta_prev, delta),
                Dashpot::NoTension => (force_prev, force),
            };
            if a > 0.0 && b <= 0.0 && delta_prev > 0.0 {
                t_end = Some(t_prev + dt * a / (a - b));
            }
        }
        if t_end.is_some() {
            after += 1;
        }
        if world.dem.as_ref().unwrap().len() == 2 {
            let p = world.dem.as_ref().unwrap().momentum();
            momentum_error = momentum_error.max((p - p0).norm() / p_scale);
        }
        delta_prev = delta;
        force_prev = force;
        t_prev = t;
        assert!(t < 10.0 * tc_exact, "the contact did not end");
    }
    let (_, approach) = state(&world);
    Collision {
        tc: t_end.unwrap() - t_start.unwrap(),
        e: -approach / v0,
        tc_exact,
        e_exact,
        momentum_error,
    }
}

fn collision_suite(dashpot: Dashpot, zetas: &[f64]) {
    let name = match dashpot {
        Dashpot::OverlapEnd => "DEM-COL-1 (overlap end)",
        Dashpot::NoTension => "DEM-COL-2 (no tension)",
    };
    let cases: [(&str, f64, Option<f64>); 3] = [
        ("pair m2 = m1", 1.0, Some(1.0)),
        ("pair m2 = 10 m1", 1.0, Some(10.0)),
        ("sphere-wall", 1.0, None),
    ];
    for &(case, m1, m2) in &cases {
        for &zeta in zetas {
            // docs/verification.md §2.1: Δt = t_c/50 → |Δe/e| ≤ 2 %, |Δt_c/t_c| ≤ 1.2 %;
            // Δt = t_c/250 → ≤ 0.3 % both; momentum to machine precision.
            for (steps, tol_e, tol_t) in [(50.0, 0.02, 0.012), (250.0, 0.003, 0.003)] {
                // The contact starts at several phases within a step: the errors must not
                // depend on where (the worst over the phases is shown and asserted).
                let mut worst = (0.0f64, 0.0f64, 0.0f64);
                let mut shown = None;
                for offset in [7.3, 7.0, 7.01, 7.25, 7.5, 7.75, 7.99] {
                    let c = collide(zeta, dashpot, steps, offset, m1, m2);
                    let de = (c.e - c.e_exact) / c.e_exact;
                    let dt = (c.tc - c.tc_exact) / c.tc_exact;
                    worst = (
                        worst.0.max(de.abs()),
                        worst.1.max(dt.abs()),
                        worst.2.max(c.momentum_error),
                    );
                    shown.get_or_insert((c, de, dt));
                }
                let (c, de, dt) = shown.unwrap();
                println!(
                    "{name} {case:16} ζ={zeta:<4} Δt=t_c/{steps:<3}: t_c {:.6} (exact {:.6}, {dt:+.2e}), \
                     e {:.6} (exact {:.6}, {de:+.2e}); worst over 7 phases |Δe/e| {:.2e}, |Δt_c/t_c| {:.2e}, |ΔP|/P {:.1e}",
                    c.tc, c.tc_exact, c.e, c.e_exact, worst.0, worst.1, worst.2
                );
                assert!(
                    worst.0 <= tol_e,
                    "{name} {case} ζ={zeta} Δt=t_c/{steps}: e error {:.3e}",
                    worst.0
                );
                assert!(
                    worst.1 <= tol_t,
                    "{name} {case} ζ={zeta} Δt=t_c/{steps}: t_c error {:.3e}",
                    worst.1
                );
                if m2.is_some() {
                    assert!(worst.2 <= 1e-12, "momentum error {:.2e}", worst.2);
                }
            }
        }
    }
}

#[test]
#[allow(clippy::approx_constant)] // 3.1416 is the table's ω0·t_c at ζ = 0
fn dem_col_reference_values() {
    // docs/verification.md §2.1 table (ω0·t_c, e), 4-digit values.
    let table_overlap = [
        (0.0, 3.1416, 1.0),
        (0.05, 3.1455, 0.8545),
        (0.1, 3.1574, 0.7292),
        (0.3, 3.2933, 0.3723),
        (0.5, 3.6276, 0.1630),
    ];
    for (z, tc, e) in table_overlap {
        let (tcx, ex) = collision_exact(z, Dashpot::OverlapEnd);
        println!("overlap end ζ={z}: ω0 t_c {tcx:.5} (table {tc}), e {ex:.5} (table {e})");
        assert!((tcx - tc).abs() < 6e-5 && (ex - e).abs() < 6e-5);
        // Inverse relation ζ = −ln e / √(π² + ln² e).
        let le = ex.ln();
        assert!((-le / (PI * PI + le * le).sqrt() - z).abs() < 1e-12);
    }
    let table_free = [
        (0.0, 3.1416, 1.0),
        (0.1, 2.9561, 0.7441),
        (0.3, 2.6545, 0.4510),
        (0.5, 2.4184, 0.2984),
    ];
    for (z, tc, e) in table_free {
        let (tcx, ex) = collision_exact(z, Dashpot::NoTension);
        println!("no tension  ζ={z}: ω0 t_c {tcx:.5} (table {tc}), e {ex:.5} (table {e})");
        assert!((tcx - tc).abs() < 6e-5 && (ex - e).abs() < 6e-5);
    }
    let (_, e05) = collision_exact(0.05, Dashpot::NoTension);
    println!("no tension  ζ=0.05: e {e05:.5} (table 0.8588)");
    assert!((e05 - 0.8588).abs() < 6e-5);
    // The code against the table itself (not the formula above): pair m2 = m1 at Δt = t_c/1000.
    // The dashpot error is first order in Δt (§2.1: ≤ 0.3 % at t_c/250), so ≤ 0.1 % here, plus
    // the table's rounding (5e-5).
    let mut worst: f64 = 0.0;
    for (dashpot, table) in [
        (Dashpot::OverlapEnd, &table_overlap[..]),
        (Dashpot::NoTension, &table_free[..]),
    ] {
        for &(z, tc, e) in table {
            let c = collide(z, dashpot, 1000.0, 7.3, 1.0, Some(1.0));
            // ω0 = √(k/m_eff) = √2 for k = m = 1.
            let (tcn, de) = (c.tc * 2f64.sqrt(), (c.e - e).abs());
            let dt = (tcn - tc).abs();
            println!(
                "  run {dashpot:?} ζ={z}: ω0 t_c {tcn:.5} (table {tc}), e {:.5} (table {e})",
                c.e
            );
            worst = worst.max(de / e).max(dt / tc);
            assert!(
                de <= 1e-3 * e + 5e-5 && dt <= 1e-3 * tc + 5e-5,
                "ζ = {z}: {tcn}, {}",
                c.e
            );
        }
    }
    oracle::report(
        "DEM-COL-1/2",
        "dem_col_reference_values",
        "1e-3 (Δt=t_c/1000)",
        format!("{worst:.2e}"),
    );
}

#[test]
fn dem_col_1_overlap_end() {
    collision_suite(Dashpot::OverlapEnd, &[0.0, 0.1, 0.3, 0.5]);
}

#[test]
fn dem_col_2_no_tension() {
    collision_suite(Dashpot::NoTension, &[0.0, 0.05, 0.1, 0.3, 0.5]);
}

// ---------------------------------------------------------------------------------------------
// DEM-DT: critical time step (docs/verification.md §2.2)
// ---------------------------------------------------------------------------------------------

/// Power iterations enough for 1e-6 on the small systems and lattices used here.
const POWER_ITERS: usize = 3000;

#[test]
fn dem_dt_hex_lattice_power_iteration() {
    // docs/verification.md §2.2 table, [R] Bloch analysis of the bonded hex lattice with rotation
    // (discs I = mR²/2), k_n = m = d = 1: ω_max/√(k_n/m), tolerance 1e-3. A 12 × 12 periodic
    // lattice samples Γ, the M points and the K points of the Brillouin zone.
    let table = [
        (0.0, 6f64.sqrt()),
        (0.25, 2.5495),
        (1.0 / 3.0, 2.8284),
        (0.5, 3.4641),
        (1.0, 4.8990),
    ];
    for (ratio, oracle) in table {
        let mut dem = hex_periodic(12, 12, 1.0, 1.0, Stiffness { kn: 1.0, ks: ratio });
        dem.rebuild();
        let w = dem.omega_max_power(POWER_ITERS);
        let dt_g = dem.gershgorin_dt();
        let dt_cr = 2.0 / w;
        println!(
            "DEM-DT hex k_s/k_n = {ratio:.4}: ω_max {w:.6} (oracle {oracle}, {:+.1e}); Δt_cr {dt_cr:.5}; \
             Gershgorin Δt {dt_g:.5} = {:.3} Δt_cr",
            w / oracle - 1.0,
            dt_g / dt_cr
        );
        assert!(
            rel(w, oracle) <= 1e-3,
            "k_s/k_n = {ratio}: ω_max {w} vs {oracle}"
        );
        // The production step is a rigorous bound: never above 2/ω_max.
        assert!(dt_g <= 2.0 / oracle * (1.0 + 1e-12) && dt_g <= dt_cr * (1.0 + 1e-12));
    }
}

/// Energy history of a run at a fixed step.
struct Growth {
    /// Largest |H/H0 − 1| of the shadow energy H = ½Σm v^{n−½}·v^{n+½} + stored, which central
    /// differences conserve exactly for linear undamped systems while they are stable.
    shadow: f64,
    /// Largest (kinetic + stored)/E0 with the averaged-velocity kinetic energy: positive
    /// definite, so it shows a blow-up (the shadow form is indefinite for ωΔt > 2 and stays
    /// constant on a linear blow-up).
    energy: f64,
}

/// Runs `world` (random state already set) at the fixed step `dt` for up to `steps` steps with
/// the energy guard off, stopping early once the energy has grown by 1e6.
fn energy_growth(world: &mut World, dt: f64, steps: usize) -> Growth {
    world.settings.dt_fixed = Some(dt);
    world.settings.energy_guard = f64::INFINITY;
    prime(world);
    let e0 = world.energy.initial;
    let mut stepper = Stepper::new();
    let mut g = Growth {
        shadow: 0.0,
        energy: 1.0,
    };
    for _ in 0..steps {
        if stepper.subcycle(world, dt).is_err() {
            g.energy = f64::INFINITY;
            break;
        }
        let e = &world.energy;
        g.shadow = g
            .shadow
            .max(((e.kinetic_shadow + e.strain) / e0 - 1.0).abs());
        g.energy = g.energy.max((e.kinetic + e.strain) / e0);
        if g.energy.is_nan() || g.energy >= 1e6 {
            break;
        }
    }
    g
}

/// Random velocities (and spins) of amplitude `amp` on every particle.
fn randomise(dem: &mut Dem, amp: f64, seed: u64) {
    let mut rng = Rng::new(seed);
    let d3 = dem.dim == 3;
    for i in 0..dem.len() {
        let z = if d3 { rng.range(-amp, amp) } else { 0.0 };
        dem.v[i] = Vector3::new(rng.range(-amp, amp), rng.range(-amp, amp), z);
        let r = dem.radius[i];
        dem.w[i] = if d3 {
            Vector3::new(
                rng.range(-amp, amp),
                rng.range(-amp, amp),
                rng.range(-amp, amp),
            ) / r
        } else {
            Vector3::new(0.0, 0.0, rng.range(-amp, amp) / r)
        };
    }
}

#[test]
fn dem_dt_instability_threshold() {
    // docs/verification.md §2.2 (as FEM-DT-2): stable at 0.98·2/ω_max, blows up at 1.02·2/ω_max.
    for ratio in [0.25, 1.0] {
        let k = Stiffness { kn: 1.0, ks: ratio };
        let mut dem = hex_periodic(12, 12, 1.0, 1.0, k);
        dem.rebuild();
        let w = dem.omega_max_power(POWER_ITERS);
        randomise(&mut dem, 1e-7, 7);
        let mut g = Vec::new();
        for f in [0.98, 1.02] {
            let mut world = world_of(dem.clone(), 1.0);
            g.push(energy_growth(&mut world, f * 2.0 / w, 500));
        }
        println!(
            "DEM-DT instability k_s/k_n = {ratio}, 500 steps: at 0.98·Δt_cr max |H/H0 − 1| {:.2e}, \
             max E/E0 {:.4}; at 1.02·Δt_cr max E/E0 {:.3e}",
            g[0].shadow, g[0].energy, g[1].energy
        );
        assert!(
            g[0].shadow < 0.01 && g[0].energy < 10.0,
            "0.98 Δt_cr must stay bounded"
        );
        assert!(
            g[1].energy > 1e3,
            "1.02 Δt_cr must blow up: growth {}",
            g[1].energy
        );
    }
}

#[test]
fn dem_dt_damped_limit() {
    // The dashpot's velocity prediction (src/dem: vⁿ ≈ v^{n−½} + ½Δt aⁿ⁻¹) gives the damped
    // limit Δt_cr = (2/ω)(√(1 + 4ζ²) − 2ζ), which `gershgorin_dt` uses. One particle bonded
    // to a held one (k = 1, m = 1, bond damping ratio ζ_b, ζ of the oscillator from c_n).
    for zb in [0.05, 0.1, 0.3, 0.5] {
        let mut dem = Dem::new(3);
        dem.materials.push(ContactMaterial {
            friction: 0.0,
            damping_ratio: 0.0,
        });
        dem.add_particle(Vector3::zeros(), 0.5, 1.0, 1.0, 0.0, 0, 0);
        dem.add_particle(Vector3::new(1.0, 0.0, 0.0), 0.5, 1.0, 1.0, 0.0, 0, 0);
        dem.fixed[1] = true;
        dem.bond_body(
            0,
            1e-6,
            BondSpec {
                damping_ratio: zb,
                ..unbreakable(1.0, 0.0)
            },
        );
        let zeta = dem.bonds[0].cn / 2.0; // c/(2√(k m)), k = m = 1
        dem.v[0] = Vector3::new(1e-6, 0.0, 0.0);
        let limit = 2.0 * ((1.0 + 4.0 * zeta * zeta).sqrt() - 2.0 * zeta);
        let mut r = Vec::new();
        for f in [0.98, 1.02] {
            let mut world = world_of(dem.clone(), 1.0);
            world.settings.dt_fixed = Some(f * limit);
            world.settings.energy_guard = f64::INFINITY;
            prime(&mut world);
            let mut stepper = Stepper::new();
            let mut amp: f64 = 0.0;
            for _ in 0..3000 {
                stepper.subcycle(&mut world, f * limit).unwrap();
                amp = amp.max((world.dem.as_ref().unwrap().x[0].x).abs() / 1e-6);
            }
            r.push(amp);
        }
        let mut probe = dem.clone();
        probe.rebuild();
        let dt_g = probe.gershgorin_dt();
        println!(
            "DEM-DT damped ζ = {zeta:.4}: limit ω Δt = {limit:.4}; max |x|/v0 at 0.98× {:.3e}, at 1.02× {:.3e}; \
             Gershgorin Δt {dt_g:.4}",
            r[0], r[1]
        );
        assert!(r[0] < 10.0 && r[1] > 1e3);
        assert!(dt_g <= limit);
    }
}

/// ω_max by power iteration and the Gershgorin step of a small system.
fn small_system(dem: &mut Dem) -> (f64, f64) {
    dem.rebuild();
    (dem.omega_max_power(POWER_ITERS), dem.gershgorin_dt())
}

#[test]
fn dem_dt_simple_systems() {
    // docs/verification.md §2.2 table: Δt_cr = 2/ω_max, power iteration within 1e-3; the production
    // (Gershgorin) step never above it. k = m = 1 (d = 1).
    let mut rows: Vec<(&str, f64, f64, f64)> = Vec::new();
    let mat = ContactMaterial {
        friction: 0.0,
        damping_ratio: 0.0,
    };
    // Particle on a spring to a wall: a sphere touching a rigid wall, k_n = 1.
    {
        let mut dem = Dem::new(3);
        dem.materials.push(mat.clone());
        dem.add_particle(Vector3::new(0.5 - 1e-9, 0.0, 0.0), 0.5, 1.0, 1.0, 0.0, 0, 0);
        dem.walls
            .push(wall(Vector3::zeros(), Vector3::x(), 0.0, 0.0));
        let (w, g) = small_system(&mut dem);
        rows.push(("particle-wall spring", 2.0 / w, 2.0, g));
    }
    // Particle on a spring (bond) to a held particle.
    {
        let mut dem = Dem::new(3);
        dem.materials.push(mat.clone());
        dem.add_particle(Vector3::zeros(), 0.5, 1.0, 1.0, 0.0, 0, 0);
        dem.add_particle(Vector3::new(1.0, 0.0, 0.0), 0.5, 1.0, 1.0, 0.0, 0, 0);
        dem.fixed[1] = true;
        dem.bond_body(0, 1e-6, unbreakable(1.0, 0.0));
        let (w, g) = small_system(&mut dem);
        rows.push(("particle-held spring", 2.0 / w, 2.0, g));
    }
    // Two-particle normal contact: √2·√(m/k_n).
    {
        let mut dem = Dem::new(3);
        dem.materials.push(mat.clone());
        dem.add_particle(Vector3::zeros(), 0.5, 1.0, 1.0, 0.0, 0, 0);
        dem.add_particle(Vector3::new(1.0 - 1e-9, 0.0, 0.0), 0.5, 1.0, 1.0, 0.0, 0, 0);
        let (w, g) = small_system(&mut dem);
        rows.push(("pair normal contact", 2.0 / w, 2f64.sqrt(), g));
    }
    // Infinite 1D chain (periodic, 16 particles): √(m/k).
    {
        let mut dem = Dem::new(2);
        dem.materials.push(mat.clone());
        for i in 0..16 {
            dem.add_particle(Vector3::new(i as f64, 0.0, 0.0), 0.5, 1.0, 1.0, 0.0, 0, 0);
        }
        dem.period = Vector3::new(16.0, 0.0, 0.0);
        assert_eq!(dem.bond_body(0, 1e-6, unbreakable(1.0, 0.0)), 16);
        let (w, g) = small_system(&mut dem);
        rows.push(("periodic chain", 2.0 / w, 1.0, g));
    }
    // Pair, tangential with rotation (k_n = 1e-3 k_T so the tangential mode governs):
    // spheres 2√(m/(7k_T)), discs 2√(m/(6k_T)).
    for (dim, name, oracle) in [
        (3, "pair tangential spheres", 2.0 / 7f64.sqrt()),
        (2, "pair tangential discs", 2.0 / 6f64.sqrt()),
    ] {
        let mut dem = Dem::new(dim);
        dem.materials.push(mat.clone());
        dem.add_particle(Vector3::zeros(), 0.5, 1.0, 1e-3, 1.0, 0, 0);
        dem.add_particle(Vector3::new(1.0, 0.0, 0.0), 0.5, 1.0, 1e-3, 1.0, 0, 0);
        dem.bond_body(0, 1e-6, unbreakable(1e-3, 1.0));
        let (w, g) = small_system(&mut dem);
        rows.push((name, 2.0 / w, oracle, g));
    }
    for (name, dt, oracle, g) in rows {
        println!(
            "DEM-DT {name:24}: Δt_cr (power) {dt:.6}, oracle {oracle:.6} ({:+.1e}); Gershgorin {g:.6}",
            dt / oracle - 1.0
        );
        assert!(rel(dt, oracle) <= 1e-3, "{name}: {dt} vs {oracle}");
        assert!(
            g <= oracle * (1.0 + 1e-12),
            "{name}: Gershgorin {g} above Δt_cr {oracle}"
        );
    }
}

#[test]
fn stb_9_rotational_instability() {
    // docs/verification.md §7 STB-9: bonded hex lattice, k_s/k_n = 1: at 0.9 of the normal-only
    // estimate (Gershgorin with k_s = 0) the run must blow up; at 0.9 of the full estimate it
    // must stay bounded (energy within 1 % of the initial over 2000 steps, no damping).
    let k = Stiffness { kn: 1.0, ks: 1.0 };
    let mut dem = hex_periodic(12, 12, 1.0, 1.0, k);
    randomise(&mut dem, 1e-7, 11);
    dem.rebuild();
    let full = dem.gershgorin_dt();
    let mut normal_only = dem.clone();
    for b in normal_only.bonds.iter_mut() {
        b.ks = 0.0;
    }
    normal_only.ks.iter_mut().for_each(|k| *k = 0.0);
    normal_only.rebuild();
    let dt_n = normal_only.gershgorin_dt();
    assert!(
        rel(dt_n, 2.0 / 12f64.sqrt()) < 1e-12,
        "normal-only Gershgorin 2/√(12 k_n/m)"
    );
    let w = dem.omega_max_power(POWER_ITERS);
    let mut world = world_of(dem.clone(), 1.0);
    let g_full = energy_growth(&mut world, 0.9 * full, 2000);
    let mut world = world_of(dem.clone(), 1.0);
    let g_normal = energy_growth(&mut world, 0.9 * dt_n, 2000);
    // With the default guard the normal-only run is stopped (flagged).
    let mut world = world_of(dem.clone(), 1.0);
    world.settings.dt_fixed = Some(0.9 * dt_n);
    prime(&mut world);
    let mut stepper = Stepper::new();
    let flagged = (0..2000).find_map(|k| {
        stepper
            .subcycle(&mut world, 0.9 * dt_n)
            .err()
            .map(|e| (k, e))
    });
    println!(
        "STB-9: ω_max {w:.4} (Δt_cr {:.4}); full Gershgorin Δt {full:.4}, normal-only {dt_n:.4}; \
         2000 steps at 0.9·full: max |H/H0 − 1| {:.2e}, max E/E0 {:.4}; at 0.9·normal-only: max E/E0 {:.3e}; guard: {:?}",
        2.0 / w,
        g_full.shadow,
        g_full.energy,
        g_normal.energy,
        flagged.as_ref().map(|(k, e)| format!("step {k}: {e}"))
    );
    assert!(
        g_full.shadow <= 0.01 && g_full.energy < 10.0,
        "0.9 × full estimate must be stable"
    );
    assert!(
        g_normal.energy > 1e3,
        "0.9 × normal-only estimate must blow up: {}",
        g_normal.energy
    );
    assert!(flagged.is_some(), "the guard must stop the normal-only run");
}

// ---------------------------------------------------------------------------------------------
// DEM-FR: friction (docs/verification.md §2.3)
// ---------------------------------------------------------------------------------------------

const G: f64 = 9.81;

/// A particle (mass 1 kg, radius 0.1 m, k_n = 1e6 N/m, k_T as given) resting at its static
/// overlap on a wall through the origin with normal `n` (friction μ, damping ratio 0.3), under
/// gravity −g ŷ. Returns the world and Δt = t_c/100 of the normal contact.
fn on_wall(dim: usize, n: Vector3<f64>, mu: f64, kt: f64) -> (World, f64) {
    let (m, r, kn) = (1.0, 0.1, 1e6);
    let mut dem = Dem::new(dim);
    dem.materials.push(ContactMaterial {
        friction: mu,
        damping_ratio: 0.0,
    });
    let n = n.normalize();
    let delta0 = m * G * n.y / kn;
    dem.add_particle((r - delta0) * n, r, m, kn, kt, 0, 0);
    dem.walls.push(wall(Vector3::zeros(), n, mu, 0.3));
    dem.skin = 0.01;
    let mut world = world_of(dem, 1.0);
    world.gravity = Vector3::new(0.0, -G, 0.0);
    let tc = PI * (m / kn).sqrt();
    (world, tc / 100.0)
}

#[test]
fn dem_fr_unit_constant_sliding_work() {
    // docs/verification.md §2.3: constant-velocity sliding, W_f = μ N s to 1e-12 once sliding.
    let law = Law {
        kn: 1.0,
        ks: 1.0,
        cn: 0.0,
        mu: Some(0.5),
        tension: false,
    };
    let (delta, vt, dt) = (0.01, 1e-3, 0.1);
    let lim = 0.5 * law.kn * delta;
    let d = Vector3::new(1.0 - delta, 0.0, 0.0);
    // Sliding without moving the centres: particle j spins, its surface passes i's contact
    // point at v_t = ω a_j (a_j = |d|/2), so the branch vector stays fixed, consistently.
    let spin = Vector3::new(0.0, 0.0, -vt / (0.5 * d.norm()));
    let vel = [Vector3::zeros(), Vector3::zeros(), Vector3::zeros(), spin];
    let (mut ft, mut gap, mut fd) = (Vector3::zeros(), delta, 0.0);
    let (mut w, mut u) = (0.0, 0.0);
    let mut worst: f64 = 0.0;
    for _ in 0..2000 {
        let o = pair_force(
            &law,
            d,
            0.5,
            0.5,
            vel,
            vel,
            delta,
            dt,
            Dashpot::NoTension,
            &mut ft,
            &mut gap,
            &mut fd,
        );
        u += vt * dt;
        w += o.friction;
        assert!(ft.norm() <= lim * (1.0 + 1e-15));
        // Once sliding, the slip s is the tangential travel less the elastic stretch lim/k_T.
        if w > 0.0 {
            worst = worst.max(rel(w, lim * (u - lim / law.ks)));
        }
    }
    let oracle = lim * (u - lim / law.ks);
    println!(
        "DEM-FR unit: W_f {w:.15e}, μ N s {oracle:.15e}, rel {:.1e} (worst while sliding {worst:.1e})",
        rel(w, oracle)
    );
    assert!(worst <= 1e-12);
}

#[test]
fn dem_fr_1_incline() {
    // docs/verification.md §2.3 DEM-FR-1: a single sphere with rotation locked on a wall inclined by
    // θ. tan θ > μ: a = g(sin θ − μ cos θ), 0.5 % after 1 ms of sliding; friction work
    // μ m g cos θ · s, 0.5 %. tan θ < μ: sticks with creep u = m g sin θ / k_T, 0.5 %.
    let kt = 1e8;
    // Sliding: μ = 0.3, θ = 30°.
    {
        let (mu, th): (f64, f64) = (0.3, 30f64.to_radians());
        let n = Vector3::new(-th.sin(), th.cos(), 0.0);
        let down = Vector3::new(-th.cos(), -th.sin(), 0.0);
        let (mut world, dt) = on_wall(3, n, mu, kt);
        world.dem.as_mut().unwrap().rot_fixed[0] = true;
        world.settings.dt_fixed = Some(dt);
        prime(&mut world);
        let x0 = world.dem.as_ref().unwrap().x[0];
        let mut stepper = Stepper::new();
        let mut t_slide = None;
        let mut samples = Vec::new();
        while world.time < 0.02 {
            stepper.subcycle(&mut world, dt).unwrap();
            let d = world.dem.as_ref().unwrap();
            if t_slide.is_none() && world.energy.friction > 0.0 {
                t_slide = Some(world.time);
            }
            // v^{n+½} belongs to t^n + Δt/2 = time − Δt/2.
            samples.push((world.time - 0.5 * dt, d.v[0].dot(&down)));
        }
        let ts = t_slide.expect("the sphere slides");
        let at = |t: f64| {
            let k = samples.partition_point(|s| s.0 < t);
            let (a, b) = (samples[k - 1], samples[k]);
            a.1 + (b.1 - a.1) * (t - a.0) / (b.0 - a.0)
        };
        let a1 = (at(ts + 1e-3) - at(ts)) / 1e-3;
        let a_late = (at(0.019) - at(0.009)) / 0.01;
        let oracle = G * (th.sin() - mu * th.cos());
        let d = world.dem.as_ref().unwrap();
        // Friction is counted up to the last force evaluation, at xⁿ = x^{n+1} − Δt v^{n+½}.
        let s = (d.x[0] - dt * d.v[0] - x0).dot(&down);
        let wf = world.energy.friction;
        let wf_oracle = mu * G * th.cos() * s;
        println!(
            "DEM-FR-1 slide θ=30° μ=0.3: sliding from t = {ts:.3e} s; a over the first ms {a1:.6} m/s², \
             later {a_late:.6} (oracle {oracle:.6}, {:+.1e}, {:+.1e}); W_f {wf:.6e} J vs μ m g cosθ s {wf_oracle:.6e} ({:+.1e})",
            a1 / oracle - 1.0,
            a_late / oracle - 1.0,
            wf / wf_oracle - 1.0
        );
        assert!(rel(a1, oracle) <= 5e-3 && rel(a_late, oracle) <= 5e-3);
        assert!(rel(wf, wf_oracle) <= 5e-3);
    }
    // Sticking: μ = 0.5, tan θ = 0.2 (< μ/2: the undamped tangential oscillation, between 0
    // and twice the creep, stays inside the cone).
    {
        let (mu, th): (f64, f64) = (0.5, 0.2f64.atan());
        let n = Vector3::new(-th.sin(), th.cos(), 0.0);
        let down = Vector3::new(-th.cos(), -th.sin(), 0.0);
        let (mut world, dt) = on_wall(3, n, mu, kt);
        world.dem.as_mut().unwrap().rot_fixed[0] = true;
        world.settings.dt_fixed = Some(dt);
        prime(&mut world);
        let x0 = world.dem.as_ref().unwrap().x[0];
        let mut stepper = Stepper::new();
        // Time average over 0.05 s (≈ 80 periods of the tangential oscillation).
        let (mut sum, mut cnt, mut umax) = (0.0, 0.0, 0.0f64);
        while world.time < 0.05 {
            stepper.subcycle(&mut world, dt).unwrap();
            let u = (world.dem.as_ref().unwrap().x[0] - x0).dot(&down);
            sum += u;
            cnt += 1.0;
            umax = umax.max(u);
        }
        let creep = sum / cnt;
        let oracle = G * th.sin() / kt;
        println!(
            "DEM-FR-1 stick tanθ=0.2 μ=0.5: mean creep {creep:.6e} m (oracle m g sinθ/k_T {oracle:.6e}, {:+.1e}), \
             max {umax:.3e}, friction work {:.1e} J",
            creep / oracle - 1.0,
            world.energy.friction
        );
        assert!(rel(creep, oracle) <= 5e-3);
        assert_eq!(world.energy.friction, 0.0, "no slip while sticking");
    }
}

/// Hann-weighted mean of `v` over samples with time in [a, b] (suppresses the oscillation of the
/// sticking tangential spring to O(1/(ωT)²)).
fn hann_mean(samples: &[(f64, f64)], a: f64, b: f64) -> f64 {
    let (mut s, mut w) = (0.0, 0.0);
    for &(t, v) in samples.iter().filter(|s| s.0 >= a && s.0 <= b) {
        let h = (PI * (t - a) / (b - a)).sin().powi(2);
        s += h * v;
        w += h;
    }
    s / w
}

/// DEM-FR-2/3: a particle launched horizontally at v0 on a horizontal wall, ω0 = 0; returns
/// (t*, v after t*, friction work, v over the first 0.1 s after t*, v over the last 0.1 s).
fn slide_to_roll(dim: usize, mu: f64, v0: f64, t_end: f64) -> (f64, f64, f64, f64, f64) {
    let (mut world, dt) = on_wall(dim, Vector3::y(), mu, 1e7);
    let r = world.dem.as_ref().unwrap().radius[0];
    world.dem.as_mut().unwrap().v[0] = Vector3::new(v0, 0.0, 0.0);
    world.settings.dt_fixed = Some(dt);
    prime(&mut world);
    let mut stepper = Stepper::new();
    let mut t_star = None;
    let mut slip_prev = v0;
    let mut samples = Vec::new();
    let mut stretch: f64 = 0.0;
    while world.time < t_end {
        stepper.subcycle(&mut world, dt).unwrap();
        let d = world.dem.as_ref().unwrap();
        // Contact-point velocity v + ω × (−R ŷ) along x.
        let slip = d.v[0].x + d.w[0].z * r;
        let t_half = world.time - 0.5 * dt;
        if t_star.is_none() && slip <= 0.0 {
            t_star = Some(t_half - dt * slip / (slip - slip_prev));
        }
        slip_prev = slip;
        samples.push((t_half, d.v[0].x));
        stretch = stretch.max(d.walls[0].ft[0].norm() / d.ks[0]);
    }
    assert!(
        stretch < 1e-3 * r,
        "tangential stretch {stretch} must stay below 1e-3 R"
    );
    let ts = t_star.expect("rolling starts");
    let v_roll = hann_mean(&samples, ts + 0.01, ts + 0.11);
    let v_late = hann_mean(&samples, t_end - 0.1, t_end);
    (ts, v_roll, world.energy.friction, v_roll, v_late)
}

/// Runs `slide_to_roll` and checks it against the oracles t*, v = v_ratio·v0 and
/// ΔE = e_ratio·m v0² (0.5 %), then no spurious deceleration: |Δv| < 1e-6 v0 over 1 s.
fn check_slide_to_roll(
    label: &str,
    dim: usize,
    mu: f64,
    v0: f64,
    t_star: f64,
    v_ratio: f64,
    e_ratio: f64,
) {
    let (ts, v, wf, v1, v2) = slide_to_roll(dim, mu, v0, t_star + 1.2);
    let (v_want, e_want) = (v_ratio * v0, e_ratio * v0 * v0);
    println!(
        "{label}: t* {ts:.6} s (oracle {t_star:.6}, {:+.1e}), v {v:.6} (oracle {v_want:.6}, {:+.1e}), \
         ΔE {wf:.6} J (oracle {e_want:.6}, {:+.1e}); v drift over 1 s {:.1e} v0",
        ts / t_star - 1.0,
        v / v_want - 1.0,
        wf / e_want - 1.0,
        (v2 - v1) / v0
    );
    assert!(rel(ts, t_star) <= 5e-3);
    assert!(rel(v, v_want) <= 5e-3);
    assert!(rel(wf, e_want) <= 5e-3);
    assert!((v2 - v1).abs() < 1e-6 * v0);
}

#[test]
fn dem_fr_2_sphere_slide_to_roll() {
    // docs/verification.md §2.3 DEM-FR-2: t* = 2v0/(7μg), v = 5v0/7, ΔE = m v0²/7.
    let (mu, v0) = (0.3, 1.0);
    let t_star = 2.0 * v0 / (7.0 * mu * G);
    check_slide_to_roll("DEM-FR-2 sphere", 3, mu, v0, t_star, 5.0 / 7.0, 1.0 / 7.0);
}

#[test]
fn dem_fr_3_disc_slide_to_roll() {
    // docs/verification.md §2.3 DEM-FR-3 (2D disc, I = mR²/2): t* = v0/(3μg), v = 2v0/3,
    // ΔE = m v0²/6.
    let (mu, v0) = (0.3, 1.0);
    let t_star = v0 / (3.0 * mu * G);
    check_slide_to_roll("DEM-FR-3 disc", 2, mu, v0, t_star, 2.0 / 3.0, 1.0 / 6.0);
}

// ---------------------------------------------------------------------------------------------
// DEM-EL: bonded-lattice elasticity (docs/verification.md §2.4)
// ---------------------------------------------------------------------------------------------

/// Love–Weber stress σ = (1/V) Σ_bonds f_i ⊗ d of the bonds of `dem` (at rest) under the
/// affine strain `eps` (symmetric), each bond evaluated by the code's `pair_force` with the
/// strained branch vector (I + ε)d0 and the tangential increment ε d0 (one step of Δt = 1
/// with velocity ε d0), particle rotations zero. `vol` is the volume of the periodic cell.
/// Also returns the largest per-particle residual force relative to the largest bond force.
fn affine_stress(dem: &Dem, eps: &Matrix3<f64>, vol: f64) -> (Matrix3<f64>, f64) {
    let mut sigma = Matrix3::zeros();
    let mut resid = vec![Vector3::zeros(); dem.len()];
    let mut fmax: f64 = 0.0;
    for b in &dem.bonds {
        let (i, j) = (b.i as usize, b.j as usize);
        let d0 = dem.branch(i, j);
        let du = eps * d0;
        let d = d0 + du;
        let law = Law {
            kn: b.kn,
            ks: b.ks,
            cn: 0.0,
            mu: None,
            tension: true,
        };
        let vel = [Vector3::zeros(), Vector3::zeros(), du, Vector3::zeros()];
        let (mut ft, mut gap, mut fd) = (Vector3::zeros(), 0.0, 0.0);
        let o = pair_force(
            &law,
            d,
            dem.radius[i],
            dem.radius[j],
            vel,
            vel,
            b.l0 - d.norm(),
            1.0,
            Dashpot::NoTension,
            &mut ft,
            &mut gap,
            &mut fd,
        );
        sigma += o.f * d.transpose();
        resid[i] += o.f;
        resid[j] -= o.f;
        fmax = fmax.max(o.f.norm());
    }
    let r = resid.iter().map(|v| v.norm()).fold(0.0, f64::max) / fmax;
    (sigma / vol, r)
}

/// Linear response dσ/de along the strain direction `unit`, by Richardson-extrapolated central
/// differences of [`affine_stress`] (the geometric nonlinearity is O(e²) relative, removed
/// to O(e⁴)); also the largest residual seen.
fn stress_rate(dem: &Dem, unit: &Matrix3<f64>, vol: f64, e: f64) -> (Matrix3<f64>, f64) {
    let mut res: f64 = 0.0;
    let mut central = |h: f64| {
        let (sp, rp) = affine_stress(dem, &(unit * h), vol);
        let (sm, rm) = affine_stress(dem, &(unit * -h), vol);
        res = res.max(rp).max(rm);
        (sp - sm) / (2.0 * h)
    };
    let d1 = central(e);
    let d2 = central(0.5 * e);
    ((4.0 * d2 - d1) / 3.0, res)
}

/// Unit strain tensors: e_xx, e_yy, e_zz and the tensor shear e_xy = e_yx = 1.
fn unit_strain(k: &str) -> Matrix3<f64> {
    let mut m = Matrix3::zeros();
    match k {
        "xx" => m[(0, 0)] = 1.0,
        "yy" => m[(1, 1)] = 1.0,
        "zz" => m[(2, 2)] = 1.0,
        _ => {
            m[(0, 1)] = 1.0;
            m[(1, 0)] = 1.0;
        }
    }
    m
}

/// In-plane constants (C11, C12, C66) of a 2D periodic lattice, and the largest residual.
fn constants_2d(dem: &Dem, vol: f64) -> ([f64; 3], f64) {
    let (sx, r1) = stress_rate(dem, &unit_strain("xx"), vol, 1e-4);
    let (ss, r2) = stress_rate(dem, &unit_strain("xy"), vol, 1e-4);
    ([sx[(0, 0)], sx[(1, 1)], ss[(0, 1)] / 2.0], r1.max(r2))
}

/// Code path check: scales positions and the period by (1 + e) (an isotropic strain, for which
/// the tangential springs stay unloaded), evaluates `Dem::forces` and returns (largest
/// particle force relative to the largest bond force, the mean stress (σ_xx + σ_yy [+ σ_zz])/dim
/// from the bond forces). Every bond stretches by exactly e·l0, so the mean stress is
/// K·dim·e·(1 + e)^{1−dim} with the linear bulk modulus K (the factor is the current branch
/// length over the current volume).
fn isotropic_forces(dem: &Dem, e: f64, vol: f64) -> (f64, f64) {
    let mut d = dem.clone();
    let c = d.origin;
    for x in d.x.iter_mut() {
        *x = c + (*x - c) * (1.0 + e);
    }
    d.period *= 1.0 + e;
    d.rebuild();
    let r = d.forces(0.0, false);
    assert!(r.breaks.is_empty());
    let fmax = d.out.iter().map(|o| o.f.norm()).fold(0.0, f64::max);
    let resid = d.f.iter().map(|f| f.norm()).fold(0.0, f64::max) / fmax;
    let mut sigma = Matrix3::zeros();
    for (b, o) in d.bonds.iter().zip(&d.out) {
        sigma += o.f * d.branch(b.i as usize, b.j as usize).transpose();
    }
    let vol = vol * (1.0 + e).powi(dem.dim as i32);
    (resid, sigma.trace() / (dem.dim as f64 * vol))
}

#[test]
fn dem_el_2d_formula() {
    // docs/verification.md §2.4 numbers (k_n = d = t = 1), 6 digits: E(k_s/k_n), ν(k_s/k_n).
    let table = [
        (0.0, 1.154701, 0.333333),
        (0.1, 1.229197, 0.290323),
        (0.25, 1.332347, 0.230769),
        (0.5, 1.484615, 0.142857),
        (1.0, 1.732051, 0.0),
    ];
    for (ks, e_tab, nu_tab) in table {
        let kn = 1.0;
        let e_f = 2.0 * 3f64.sqrt() * kn * (kn + ks) / (3.0 * kn + ks);
        let nu_f = (kn - ks) / (3.0 * kn + ks);
        // Measured on the lattice (plane-stress reading of the 2D constants).
        let dem = hex_periodic(4, 4, 1.0, 1.0, Stiffness { kn, ks });
        let vol = 16.0 * cell_volume(2, 1.0, 1.0);
        let ([c11, c12, c66], res) = constants_2d(&dem, vol);
        let (lam, mu) = (c12, 0.5 * (c11 - c12));
        let e_m = 4.0 * mu * (lam + mu) / (lam + 2.0 * mu);
        let nu_m = lam / (lam + 2.0 * mu);
        println!(
            "DEM-EL-2D k_s/k_n = {ks}: formula E {e_f:.6} ν {nu_f:.6} (table {e_tab} {nu_tab}); lattice E {e_m:.12} ν {nu_m:.12} \
             (rel {:.1e}, {:.1e}); C66 − μ {:.1e}; residual {res:.1e}",
            rel(e_m, e_f),
            (nu_m - nu_f).abs(),
            (c66 - mu) / mu
        );
        assert!((e_f - e_tab).abs() <= 5e-7 && (nu_f - nu_tab).abs() <= 5e-7);
        oracle::report(
            "DEM-EL-2D",
            &format!("dem_el_2d_formula:ks/kn={ks}"),
            "1e-10",
            format!("{:.1e}", rel(e_m, e_f).max((nu_m - nu_f).abs())),
        );
        assert!(rel(e_m, e_f) <= 1e-10 && (nu_m - nu_f).abs() <= 1e-10);
        assert!(
            ((c66 - mu) / mu).abs() <= 1e-10,
            "isotropy: C66 = (C11 − C12)/2"
        );
        assert!(res <= 1e-10);
    }
}

#[test]
fn dem_el_2d_material() {
    // docs/verification.md §2.4: periodic hex lattice with k_n, k_T from `hex_2d` for E = 30 GPa,
    // ν = 0.2, thickness t = 0.5 m, d = 10 mm: plane stress → lattice E, ν (plane-stress
    // reading) = the material's; plane strain → lattice λ, μ = the material's; 1e-10, zero
    // residual force (1e-10 relative).
    let (young, nu, t, d) = (30e9, 0.2, 0.5, 0.01);
    let mu = young / (2.0 * (1.0 + nu));
    let lam_strain = young * nu / ((1.0 + nu) * (1.0 - 2.0 * nu));
    let lam_stress = young * nu / (1.0 - nu * nu);
    for (name, lam) in [("plane stress", lam_stress), ("plane strain", lam_strain)] {
        let k = hex_2d(lam, mu, t).unwrap();
        let dem = hex_periodic(6, 6, d, 1.0, k);
        let vol = 36.0 * cell_volume(2, d, t);
        let ([c11, c12, c66], res) = constants_2d(&dem, vol);
        let (lm, mm) = (c12, 0.5 * (c11 - c12));
        let e = 1e-3;
        let (rk, mean) = isotropic_forces(&dem, e, vol);
        let bulk = mean * (1.0 + e) / (2.0 * e);
        let k2 = lam + mu; // 2D bulk modulus of the material's in-plane constants
        println!(
            "DEM-EL-2D {name}: k_n {:.6e} N/m, k_T {:.6e} N/m; λ {:.10e} (material {:.10e}, {:.1e}), \
             μ {:.10e} (material {:.10e}, {:.1e}), C66 {:.1e} off; residual {res:.1e}; forces(): residual {rk:.1e}, \
             bulk {:.6e} vs λ+μ {:.6e} ({:.1e})",
            k.kn,
            k.ks,
            lm,
            lam,
            rel(lm, lam),
            mm,
            mu,
            rel(mm, mu),
            rel(c66, mu),
            bulk,
            k2,
            rel(bulk, k2)
        );
        assert!(rel(lm, lam) <= 1e-10 && rel(mm, mu) <= 1e-10 && rel(c66, mu) <= 1e-10);
        assert!(res <= 1e-10 && rk <= 1e-10);
        assert!(rel(bulk, k2) <= 1e-10);
        if name == "plane stress" {
            let e_m = 4.0 * mm * (lm + mm) / (lm + 2.0 * mm);
            let nu_m = lm / (lm + 2.0 * mm);
            println!("DEM-EL-2D plane stress reading: E {e_m:.10e} (30 GPa, {:.1e}), ν {nu_m:.12} ({:.1e})", rel(e_m, young), (nu_m - nu).abs());
            assert!(rel(e_m, young) <= 1e-10 && (nu_m - nu).abs() <= 1e-10);
            // docs/verification.md §2.4 inverse: k_n = E t/(√3(1 − ν)), k_T = k_n(1 − 3ν)/(1 + ν).
            let kn = young * t / (3f64.sqrt() * (1.0 - nu));
            assert!(
                rel(k.kn, kn) <= 1e-12 && rel(k.ks, kn * (1.0 - 3.0 * nu) / (1.0 + nu)) <= 1e-12
            );
        }
    }
}

#[test]
fn dem_el_3d_fcc() {
    // docs/verification.md §2.4: periodic FCC, C11 = √2(k_n+k_T)/d, C12 = (k_n−k_T)/(√2 d),
    // C44 = (k_n+k_T)/(√2 d) to 1e-10; with `fcc_3d` (E = 30 GPa, ν = 0.2) the Voigt average
    // gives the material's bulk modulus and shear modulus exactly.
    let (young, nu, d) = (30e9, 0.2, 0.01);
    let k = fcc_3d(young, nu, d).unwrap();
    let dem = fcc_periodic(2, d, 1.0, k);
    let vol = 32.0 * cell_volume(3, d, 1.0);
    let (sx, r1) = stress_rate(&dem, &unit_strain("xx"), vol, 1e-4);
    let (ss, r2) = stress_rate(&dem, &unit_strain("xy"), vol, 1e-4);
    let (c11, c12, c13, c44) = (sx[(0, 0)], sx[(1, 1)], sx[(2, 2)], ss[(0, 1)] / 2.0);
    let s2 = 2f64.sqrt();
    let (o11, o12, o44) = (
        (k.kn + k.ks) * s2 / d,
        (k.kn - k.ks) / (s2 * d),
        (k.kn + k.ks) / (s2 * d),
    );
    let kv = (c11 + 2.0 * c12) / 3.0;
    let gv = (c11 - c12 + 3.0 * c44) / 5.0;
    let (kb, gb) = (young / (3.0 * (1.0 - 2.0 * nu)), young / (2.0 * (1.0 + nu)));
    let e = 1e-3;
    let (rk, mean) = isotropic_forces(&dem, e, vol);
    let kf = mean * (1.0 + e).powi(2) / (3.0 * e);
    println!(
        "DEM-EL-3D FCC k_n {:.6e} k_T {:.6e}: C11 {c11:.10e} ({:.1e}), C12 {c12:.10e} ({:.1e}, C13 {:.1e}), \
         C44 {c44:.10e} ({:.1e}); Voigt K {kv:.10e} vs {kb:.10e} ({:.1e}), G {gv:.10e} vs {gb:.10e} ({:.1e}); \
         residual {:.1e}; forces(): residual {rk:.1e}, K {:.6e} ({:.1e})",
        k.kn,
        k.ks,
        rel(c11, o11),
        rel(c12, o12),
        rel(c13, o12),
        rel(c44, o44),
        rel(kv, kb),
        rel(gv, gb),
        r1.max(r2),
        kf,
        rel(kf, kb)
    );
    let pairs = [
        (c11, o11),
        (c12, o12),
        (c13, o12),
        (c44, o44),
        (kv, kb),
        (gv, gb),
    ];
    let worst = pairs.iter().map(|&(a, b)| rel(a, b)).fold(0.0, f64::max);
    oracle::report(
        "DEM-EL-3D",
        "dem_el_3d_fcc",
        "1e-10",
        format!("{worst:.1e}"),
    );
    for (a, b) in pairs {
        assert!(rel(a, b) <= 1e-10);
    }
    assert!(r1.max(r2) <= 1e-10 && rk <= 1e-10);
    assert!(rel(kf, kb) <= 1e-10);
    // The [100] values of §2.4 (k_n = d = 1): E_100 d/k_n = 0.94281, 1.52300, 2.02031, 2.82843.
    for (ks, e_tab) in [
        (0.0, 0.94281),
        (0.25, 1.52300),
        (0.5, 2.02031),
        (1.0, 2.82843),
    ] {
        let dem = fcc_periodic(2, 1.0, 1.0, Stiffness { kn: 1.0, ks });
        let vol = 32.0 * cell_volume(3, 1.0, 1.0);
        let (sx, _) = stress_rate(&dem, &unit_strain("xx"), vol, 1e-4);
        let (a, b) = (sx[(0, 0)], sx[(1, 1)]);
        let e100 = (a - b) * (a + 2.0 * b) / (a + b);
        println!("DEM-EL-3D k_s/k_n = {ks}: E_100 {e100:.6} (table {e_tab})");
        assert!((e100 - e_tab).abs() <= 6e-6);
    }
}

// ---------------------------------------------------------------------------------------------
// DEM-STR: lattice strength (docs/verification.md §2.6)
// ---------------------------------------------------------------------------------------------

/// Lamé constants (λ, μ) of the 2D hex lattice (k_n, k_T), thickness t.
fn hex_lame(k: Stiffness, t: f64) -> (f64, f64) {
    let s3 = 3f64.sqrt();
    (
        s3 * (k.kn - k.ks) / (4.0 * t),
        s3 * (k.kn + k.ks) / (4.0 * t),
    )
}

/// Strain of a uniaxial stress σ = 1 Pa along x (`along_x`) or y for 2D constants (λ, μ).
fn uniaxial(lam: f64, mu: f64, along_x: bool) -> Matrix3<f64> {
    let young = 4.0 * mu * (lam + mu) / (lam + 2.0 * mu);
    let nu = lam / (lam + 2.0 * mu);
    let (a, b) = if along_x { (0, 1) } else { (1, 0) };
    let mut e = Matrix3::zeros();
    e[(a, a)] = 1.0 / young;
    e[(b, b)] = -nu / young;
    e
}

/// The smallest uniaxial stress (Pa) at which `Dem::forces` reports a bond failure, found by
/// bisection: positions and the period strained affinely by σ·`unit` (diagonal), forces
/// evaluated by the code (its break rule F_n ≥ R_n). Returns (σ, failure mode of the first bond).
fn first_failure(dem: &Dem, unit: &Matrix3<f64>, hi: f64) -> (f64, u8) {
    let breaks_at = |sigma: f64| -> Option<u8> {
        let mut d = dem.clone();
        let f = Matrix3::identity() + unit * sigma;
        for (x, x0) in d.x.iter_mut().zip(&dem.x_ref) {
            *x = f * x0;
        }
        d.period = f * dem.period;
        d.rebuild();
        d.forces(0.0, false).breaks.first().map(|b| b.1)
    };
    assert!(breaks_at(hi).is_some() && breaks_at(0.0).is_none());
    let (mut lo, mut hi) = (0.0, hi);
    for _ in 0..80 {
        let mid = 0.5 * (lo + hi);
        if breaks_at(mid).is_some() {
            hi = mid;
        } else {
            lo = mid;
        }
    }
    (hi, breaks_at(hi).unwrap())
}

#[test]
fn dem_str_hex_first_failure() {
    // docs/verification.md §2.6: first-bond failure of the hex lattice under uniaxial stress,
    // σ_t,x = 2√3 R_n(k_n+k_s)/(d t(3k_n+k_s)) along a bond direction and
    // σ_t,y = 2√3 R_n(k_n+k_s)/(d t(2k_n+k_s)) normal to it, 1e-6. R_n is small (failure strain
    // ≈ 1e-7) so that the geometric nonlinearity of the inclined bonds stays below 1e-6.
    let table = [
        (0.0, 1.1547, 1.7321),
        (0.25, 1.3323, 1.9245),
        (0.5, 1.4846, 2.0785),
    ];
    let (d, t, rn) = (1.0, 1.0, 1e-7);
    for (ks, tx, ty) in table {
        let k = Stiffness { kn: 1.0, ks };
        let mut dem = hex_periodic(6, 6, d, 1.0, k);
        for b in dem.bonds.iter_mut() {
            b.rn = rn;
        }
        let (lam, mu) = hex_lame(k, t);
        let s3 = 3f64.sqrt();
        let ox = 2.0 * s3 * rn * (k.kn + k.ks) / (d * t * (3.0 * k.kn + k.ks));
        let oy = 2.0 * s3 * rn * (k.kn + k.ks) / (d * t * (2.0 * k.kn + k.ks));
        let (sx, mx) = first_failure(&dem, &uniaxial(lam, mu, true), 3.0 * ox);
        let (sy, my) = first_failure(&dem, &uniaxial(lam, mu, false), 3.0 * oy);
        println!(
            "DEM-STR k_s/k_n = {ks}: σ_t,x {:.9} R_n/(dt) (oracle {:.9}, {:+.1e}, mode {mx}), \
             σ_t,y {:.9} (oracle {:.9}, {:+.1e}, mode {my}); table {tx} / {ty}",
            sx / rn,
            ox / rn,
            sx / ox - 1.0,
            sy / rn,
            oy / rn,
            sy / oy - 1.0
        );
        assert!((ox / rn - tx).abs() <= 5e-5 && (oy / rn - ty).abs() <= 5e-5);
        oracle::report(
            "DEM-STR",
            &format!("dem_str_hex_first_failure:ks/kn={ks}"),
            "1e-6",
            format!("{:.1e}", rel(sx, ox).max(rel(sy, oy))),
        );
        assert!(rel(sx, ox) <= 1e-6 && rel(sy, oy) <= 1e-6);
        assert!(mx == 1 && my == 1, "tension failures");
    }
}

#[test]
fn dem_str_calibrated_strengths() {
    // docs/verification.md §2.6: `lattice::strengths` calibrates R_n so that the lattice matched to
    // the material (E = 30 GPa, ν = 0.2, plane stress, t = 0.5 m, d = 10 mm) loses its first
    // bond at the material's tensile strength (3 MPa) along x, 1e-6; R_T so that pure shear
    // first reaches R_T at the shear strength (6 MPa); and under the uniaxial load the shear
    // force of the inclined bonds is |F_T| = k_s d (√3/4)(1+ν)σ/E < R_T (the shear branch
    // does not fire first).
    let (young, nu, t, d) = (30e9, 0.2, 0.5, 0.01);
    let (tensile, shear) = (3e6, 6e6);
    let mu = young / (2.0 * (1.0 + nu));
    let lam = young * nu / (1.0 - nu * nu);
    let k = hex_2d(lam, mu, t).unwrap();
    let (rn, rt) = strengths(2, lam, mu, k, d, tensile, shear);
    let mut dem = hex_periodic(6, 6, d, 1.0, k);
    for b in dem.bonds.iter_mut() {
        b.rn = rn;
        b.rt = rt;
    }
    let (sx, mode) = first_failure(&dem, &uniaxial(lam, mu, true), 3.0 * tensile);
    // The closed form of §2.6 with these R_n, k: σ_t,x = 2√3 R_n(k_n+k_s)/(d t(3k_n+k_s)).
    let ox = 2.0 * 3f64.sqrt() * rn * (k.kn + k.ks) / (d * t * (3.0 * k.kn + k.ks));
    // Shear forces by the code's pair law under the affine uniaxial strain, linearised by a
    // central difference at ±1e-3 σ_t (the tangent plane turns with the bond: O(ε²)), scaled
    // to σ = σ_t.
    let shear_force = |b: &demfem::dem::Bond, scale: f64| {
        let (i, j) = (b.i as usize, b.j as usize);
        let d0 = dem.branch(i, j);
        let du = uniaxial(lam, mu, true) * (scale * tensile) * d0;
        let law = Law {
            kn: b.kn,
            ks: b.ks,
            cn: 0.0,
            mu: None,
            tension: true,
        };
        let vel = [Vector3::zeros(), Vector3::zeros(), du, Vector3::zeros()];
        let (mut ft, mut gap, mut fd) = (Vector3::zeros(), 0.0, 0.0);
        let dd = d0 + du;
        pair_force(
            &law,
            dd,
            0.5 * d,
            0.5 * d,
            vel,
            vel,
            b.l0 - dd.norm(),
            1.0,
            Dashpot::NoTension,
            &mut ft,
            &mut gap,
            &mut fd,
        );
        ft
    };
    let ft_max = dem
        .bonds
        .iter()
        .map(|b| ((shear_force(b, 1e-3) - shear_force(b, -1e-3)) * 500.0).norm())
        .fold(0.0, f64::max);
    let ft_oracle = k.ks * d * (3f64.sqrt() / 4.0) * (1.0 + nu) * tensile / young;
    // Pure shear τ = shear strength: the largest tangential bond force must equal R_T.
    let mut es = Matrix3::zeros();
    es[(0, 1)] = 0.5 * shear / mu;
    es[(1, 0)] = 0.5 * shear / mu;
    let mut ft_shear: f64 = 0.0;
    for b in &dem.bonds {
        let d0 = dem.branch(b.i as usize, b.j as usize);
        let du = es * d0;
        let n = d0.normalize();
        ft_shear = ft_shear.max(b.ks * (du - du.dot(&n) * n).norm());
    }
    println!(
        "DEM-STR calibrated: R_n {rn:.6e} N, R_T {rt:.6e} N; first failure at σ_x {:.9e} Pa (target {tensile:.3e}, {:+.1e}; \
         closed form {ox:.9e}), mode {mode}; inclined-bond |F_T| at σ_t {ft_max:.6e} N (oracle {ft_oracle:.6e}, {:+.1e}) < R_T; \
         pure shear at τ_s: max |F_T| {ft_shear:.6e} N = R_T ({:+.1e})",
        sx,
        sx / tensile - 1.0,
        rel(ft_max, ft_oracle),
        ft_shear / rt - 1.0
    );
    assert!(rel(sx, tensile) <= 1e-6 && rel(ox, tensile) <= 1e-12 && mode == 1);
    assert!(rel(ft_max, ft_oracle) <= 1e-6);
    assert!(
        ft_max < rt,
        "the shear branch must not fire first under uniaxial tension"
    );
    assert!(rel(ft_shear, rt) <= 1e-12);
}

// ---------------------------------------------------------------------------------------------
// DEM-WAVE: wave speed through a bonded lattice (docs/verification.md §2.5)
// ---------------------------------------------------------------------------------------------

/// One explicit step of a bare `Dem` (no world): forces, central-difference update.
fn dem_step(dem: &mut Dem, dt_prev: f64, dt: f64) {
    dem.maybe_rebuild(false);
    dem.forces(dt_prev, false);
    dem.update(dt_prev, dt);
}

/// First time the sampled signal reaches `level`, by linear interpolation.
fn first_crossing(samples: &[(f64, f64)], level: f64) -> f64 {
    let k = samples
        .iter()
        .position(|s| s.1 >= level)
        .expect("the level is reached");
    let (a, b) = (samples[k - 1], samples[k]);
    a.0 + (b.0 - a.0) * (level - a.1) / (b.1 - a.1)
}

#[test]
fn dem_wave_hex_slab() {
    // docs/verification.md §2.5: bonded hex slab 260 d long, periodic across the width (4 rows),
    // smooth cos-bell force pulse (25 time units ≈ 28 d wide) on the free end; the 50 %
    // arrival at stations 60 d and 180 d (120 d apart) gives c_L = d√(3(3k_n+k_s)/(8m)),
    // within 1 %. k_n = m = d = 1, k_s/k_n = 0.25 (c_L = 1.10397).
    use demfem::load::History;
    let (nx, ny) = (260, 4);
    let k = Stiffness { kn: 1.0, ks: 0.25 };
    let mut dem = Dem::new(2);
    let dy = 3f64.sqrt() / 2.0;
    for j in 0..ny {
        for i in 0..nx {
            let x = i as f64 + 0.5 * (j % 2) as f64;
            dem.add_particle(
                Vector3::new(x, j as f64 * dy, 0.0),
                0.5,
                1.0,
                k.kn,
                k.ks,
                0,
                0,
            );
        }
    }
    dem.materials.push(ContactMaterial {
        friction: 0.0,
        damping_ratio: 0.0,
    });
    dem.period = Vector3::new(0.0, ny as f64 * dy, 0.0);
    let made = dem.bond_body(0, 1e-6, unbreakable(k.kn, k.ks));
    // Rows of nx − 1 bonds, and 2nx − 1 diagonal bonds between each of the ny (periodic) row pairs.
    assert_eq!(
        made,
        3 * nx * ny - 2 * ny,
        "interior particles have six bonds"
    );
    dem.skin = 0.1;
    dem.rebuild();
    let c_l = (3.0 * (3.0 * k.kn + k.ks) / 8.0).sqrt();
    let dt = 0.9 * dem.gershgorin_dt();
    let pulse = History::CosBell {
        peak: 1e-4,
        width: 25.0,
        arrival: 0.0,
    };
    let driven: Vec<usize> = (0..dem.len()).filter(|&i| dem.x[i].x < 0.75).collect();
    let stations = [60.0, 180.0];
    let members: Vec<Vec<usize>> = stations
        .iter()
        .map(|&s| {
            (0..dem.len())
                .filter(|&i| (dem.x[i].x - s).abs() < 0.5 + 1e-9 && dem.x[i].x < s + 0.5 - 1e-9)
                .collect()
        })
        .collect();
    assert!(members.iter().all(|m| m.len() == ny));
    let mut sig: Vec<Vec<(f64, f64)>> = vec![Vec::new(); 2];
    let (mut t, mut dt_prev) = (0.0, 0.0);
    while t < 200.0 / c_l + 40.0 {
        // Step average of the pressure over [tⁿ − Δt/2, tⁿ + Δt/2] (as the world applies it).
        let f = pulse.average((t - 0.5 * dt_prev).max(0.0), t + 0.5 * dt);
        for &i in &driven {
            dem.f_ext[i] = Vector3::new(f, 0.0, 0.0);
        }
        dem_step(&mut dem, dt_prev, dt);
        dt_prev = dt;
        for (s, m) in sig.iter_mut().zip(&members) {
            let v = m.iter().map(|&i| dem.v[i].x).sum::<f64>() / m.len() as f64;
            s.push((t + 0.5 * dt, v));
        }
        t += dt;
    }
    let arrivals: Vec<f64> = sig
        .iter()
        .map(|s| {
            let peak = s.iter().map(|p| p.1).fold(0.0, f64::max);
            first_crossing(s, 0.5 * peak)
        })
        .collect();
    let c = (stations[1] - stations[0]) / (arrivals[1] - arrivals[0]);
    println!(
        "DEM-WAVE hex slab: Δt {dt:.4}; 50 % arrivals {:.3} and {:.3}; c_L {c:.5} (oracle {c_l:.5}, {:+.1e})",
        arrivals[0],
        arrivals[1],
        c / c_l - 1.0
    );
    assert!((c_l - 1.10397).abs() < 5e-6);
    oracle::report(
        "DEM-WAVE",
        "dem_wave_hex_slab",
        "1e-2",
        format!("{:.1e}", rel(c, c_l)),
    );
    assert!(rel(c, c_l) <= 0.01);
}

/// Energy-centroid speed of a right-going Gaussian displacement pulse exp(−x²/w²) in the 1D
/// chain k = m = d = 1 (400 particles, pulse started at x = 100, C = cΔt/d = 0.1), measured
/// between t = 20 and 170.
fn chain_pulse_speed(w: f64) -> f64 {
    let (n, x0, amp) = (400usize, 100.0, 1e-3);
    let mut dem = Dem::new(2);
    for i in 0..n {
        dem.add_particle(Vector3::new(i as f64, 0.0, 0.0), 0.5, 1.0, 1.0, 0.0, 0, 0);
    }
    dem.materials.push(ContactMaterial {
        friction: 0.0,
        damping_ratio: 0.0,
    });
    assert_eq!(dem.bond_body(0, 1e-6, unbreakable(1.0, 0.0)), n - 1);
    dem.skin = 0.1;
    for i in 0..n {
        let s = i as f64 - x0;
        let g = (-(s * s) / (w * w)).exp();
        dem.x[i].x += amp * g;
        dem.v[i].x = 2.0 * amp * s / (w * w) * g; // −c u′ for u(x − ct)
    }
    dem.rebuild();
    let dt = 0.1;
    assert!(dt < dem.gershgorin_dt());
    let centroid = |d: &Dem| {
        let mut e: Vec<f64> = (0..d.len())
            .map(|i| 0.5 * d.mass[i] * d.v[i].norm_squared())
            .collect();
        for b in &d.bonds {
            let (i, j) = (b.i as usize, b.j as usize);
            let s = (d.x[j] - d.x[i]).norm() - b.l0;
            e[i] += 0.25 * b.kn * s * s;
            e[j] += 0.25 * b.kn * s * s;
        }
        let tot: f64 = e.iter().sum();
        (0..d.len()).map(|i| d.x_ref[i].x * e[i]).sum::<f64>() / tot
    };
    let (mut t, mut dt_prev) = (0.0, 0.0);
    let mut marks = Vec::new();
    for target in [20.0, 170.0] {
        while t < target {
            dem_step(&mut dem, dt_prev, dt);
            dt_prev = dt;
            t += dt;
        }
        marks.push((t, centroid(&dem)));
    }
    (marks[1].1 - marks[0].1) / (marks[1].0 - marks[0].0)
}

#[test]
fn dem_wave_chain_gaussian() {
    // docs/verification.md §2.5: 1D chain (k = m = d = 1), right-going Gaussian displacement pulse
    // exp(−x²/w²), w = 10 d: its energy centroid travels at the energy-weighted group velocity
    // c (1 − (3/8)(d/w)²), c = d√(k/m), within 1 %. Central differences add the opposite
    // dispersion, ω_h = (2/Δt) asin(ωΔt/2): the discrete speed is c(1 − (3/8)(d/w)²(1 − C²))
    // with C = cΔt/d (exact at C = 1), so the run uses C = 0.1 to see the lattice's own value.
    let (w, dt) = (10.0, 0.1);
    let c = chain_pulse_speed(w);
    let oracle = 1.0 - 3.0 / 8.0 / (w * w);
    let discrete = 1.0 - 3.0 / 8.0 / (w * w) * (1.0 - dt * dt);
    println!(
        "DEM-WAVE chain: energy centroid speed {c:.6} (c(1 − 3/8 (d/w)²) = {oracle:.6}, {:+.1e}; with the time \
         discretisation {discrete:.6}, {:+.1e}; uncorrected c = 1, {:+.1e})",
        c / oracle - 1.0,
        c / discrete - 1.0,
        c - 1.0
    );
    // §2.5: within 1 % once the (3/8)(d/w)² correction is included — but 1 % is 2.7× the
    // correction itself (c = 1 would pass). The decisive tolerance is a tenth of the
    // correction, (3/8)(d/w)²/10 = 3.75e-4, against the discrete value (the time term is
    // 1 % of the correction at C = 0.1); it fails the uncorrected c = 1 by 10×.
    let tol = 0.1 * 3.0 / 8.0 / (w * w);
    oracle::report(
        "DEM-WAVE",
        "dem_wave_chain_gaussian",
        format!("{tol:.2e}"),
        format!("{:.2e}", rel(c, discrete)),
    );
    assert!(rel(c, oracle) <= 0.01);
    assert!(
        rel(c, discrete) <= tol,
        "{:.3e} > {tol:.3e}",
        rel(c, discrete)
    );
    assert!(rel(1.0, discrete) > tol, "the tolerance must exclude c = 1");
}

/// WP-2 (docs/verification.md §6): the DEM's error in wave problems falls as (d/λ)². The speed
/// deficit 1 − c_pulse/c of Gaussian pulses w = 5, 10, 20 d in the chain: log–log slope in d/w
/// 2 ± 0.1 (the deficit is (3/8)(d/w)²(1 − C²) to leading order).
#[test]
fn wp_2_chain_pulse_error_second_order() {
    let ws = [5.0, 10.0, 20.0];
    let errs: Vec<f64> = ws.iter().map(|&w| 1.0 - chain_pulse_speed(w)).collect();
    let x: Vec<f64> = ws.iter().map(|w| 1.0 / w).collect();
    let lx: Vec<f64> = x.iter().map(|v| v.ln()).collect();
    let ly: Vec<f64> = errs.iter().map(|v| v.ln()).collect();
    let (mx, my) = (lx.iter().sum::<f64>() / 3.0, ly.iter().sum::<f64>() / 3.0);
    let slope = lx
        .iter()
        .zip(&ly)
        .map(|(a, b)| (a - mx) * (b - my))
        .sum::<f64>()
        / lx.iter().map(|a| (a - mx).powi(2)).sum::<f64>();
    let shown: Vec<String> = errs.iter().map(|e| format!("{e:.3e}")).collect();
    println!(
        "WP-2 chain: speed deficit {shown:?} at w = {ws:?} d; slope in d/w {slope:.3} | 2 ± 0.1"
    );
    oracle::report(
        "WP-2",
        "wp_2_chain_pulse_error_second_order",
        "2±0.1",
        format!("{slope:.3}"),
    );
    assert!(errs.iter().all(|&e| e > 0.0));
    assert!((slope - 2.0).abs() <= 0.1, "slope {slope}");
}

// ---------------------------------------------------------------------------------------------
// DEM-CONS: conservation in a closed system (docs/verification.md §2.8)
// ---------------------------------------------------------------------------------------------

/// A closed random granular gas of `n` particles (radii 0.4–0.6, density 1, k_n = 1e3,
/// k_T = 0.4 k_n, μ = 0.5, damping ratio ζ), about a quarter of them in bonded dimers and
/// trimers (breakable bonds), in a ball of radius `l`, moving at random plus an inward drift so
/// that they keep colliding. No walls, no gravity, no periodicity.
fn granular_gas(dim: usize, n: usize, l: f64, zeta: f64, seed: u64) -> Dem {
    let mut rng = Rng::new(seed);
    let mut dem = Dem::new(dim);
    dem.materials.push(ContactMaterial {
        friction: 0.5,
        damping_ratio: zeta,
    });
    let (kn, ks) = (1e3, 400.0);
    let mass = |r: f64| {
        if dim == 3 {
            4.0 / 3.0 * PI * r * r * r
        } else {
            PI * r * r
        }
    };
    let random_point = |rng: &mut Rng| loop {
        let p = Vector3::new(
            rng.range(-l, l),
            rng.range(-l, l),
            if dim == 3 { rng.range(-l, l) } else { 0.0 },
        );
        if p.norm() < l {
            break p;
        }
    };
    let free = |dem: &Dem, p: &Vector3<f64>, r: f64| {
        (0..dem.len()).all(|k| (dem.x[k] - p).norm() > dem.radius[k] + r + 0.05)
    };
    let mut body = 1u32;
    while dem.len() < n {
        let r = rng.range(0.4, 0.6);
        let p = random_point(&mut rng);
        if !free(&dem, &p, r) {
            continue;
        }
        // Every fourth accepted site seeds a cluster of 2 or 3 touching particles.
        if dem.len() % 4 == 0 && dem.len() + 3 <= n {
            let size = 2 + (body as usize % 2);
            let dir = Vector3::new(
                rng.range(-1.0, 1.0),
                rng.range(-1.0, 1.0),
                if dim == 3 { rng.range(-1.0, 1.0) } else { 0.0 },
            )
            .normalize();
            let mut side = dir.cross(&Vector3::z());
            if side.norm() < 1e-3 {
                side = dir.cross(&Vector3::x());
            }
            let side = side.normalize();
            let sites = [
                p,
                p + dir * (2.0 * r),
                p + (dir * 0.5 + side * 0.75f64.sqrt()) * (2.0 * r),
            ];
            if sites[..size]
                .iter()
                .all(|s| free(&dem, s, r) && s.norm() < l)
            {
                for s in &sites[..size] {
                    dem.add_particle(*s, r, mass(r), kn, ks, 0, body);
                }
                dem.bond_body(
                    body,
                    1e-6,
                    BondSpec {
                        kn,
                        ks,
                        damping_ratio: zeta,
                        friction: 0.5,
                        rn: 20.0,
                        rt: 20.0,
                    },
                );
                body += 1;
            }
            continue;
        }
        dem.add_particle(p, r, mass(r), kn, ks, 0, 0);
    }
    for i in 0..dem.len() {
        let x = dem.x[i];
        let mut v = Vector3::new(
            rng.range(-1.0, 1.0),
            rng.range(-1.0, 1.0),
            rng.range(-1.0, 1.0),
        ) - x * (1.5 / l);
        let mut w = Vector3::new(
            rng.range(-1.0, 1.0),
            rng.range(-1.0, 1.0),
            rng.range(-1.0, 1.0),
        );
        if dim == 2 {
            v.z = 0.0;
            w.x = 0.0;
            w.y = 0.0;
        }
        dem.v[i] = v;
        dem.w[i] = w;
    }
    dem.skin = 0.2;
    dem
}

/// Runs the gas for `steps` steps at 0.5 × the stable step and checks Σmv and
/// Σ(x × mv + Iω); returns (momentum drift relative to Σm|v| at the start, angular momentum
/// drift relative to the largest Σ(|x||mv| + I|ω|) of the run (the gas spreads out, and the
/// round-off of x × mv grows with |x|), contact-start count, broken bonds, energy series
/// (kinetic_shadow + stored) every step, dissipated series).
#[allow(clippy::type_complexity)]
fn run_gas(dem: Dem, steps: usize) -> (f64, f64, u64, usize, Vec<f64>, Vec<f64>) {
    let scale_p: f64 = (0..dem.len()).map(|i| dem.mass[i] * dem.v[i].norm()).sum();
    let scale_of = |d: &Dem| -> f64 {
        (0..d.len())
            .map(|i| d.x[i].norm() * d.mass[i] * d.v[i].norm() + d.inertia[i] * d.w[i].norm())
            .sum()
    };
    let mut scale_l = scale_of(&dem);
    let mut world = world_of(dem, 1.0);
    world.settings.dt_safety = 0.5;
    prime(&mut world);
    let (p0, l0) = {
        let d = world.dem.as_ref().unwrap();
        (d.momentum(), d.angular_momentum())
    };
    let mut stepper = Stepper::new();
    let (mut dp, mut dl): (f64, f64) = (0.0, 0.0);
    let mut contacts = 0u64;
    let mut touching_prev = 0usize;
    let (mut energy, mut dissipated) = (Vec::new(), Vec::new());
    for _ in 0..steps {
        let dt = world.step_size();
        stepper.subcycle(&mut world, dt).expect("gas step");
        let d = world.dem.as_ref().unwrap();
        scale_l = scale_l.max(scale_of(d));
        dp = dp.max((d.momentum() - p0).norm() / scale_p);
        dl = dl.max((d.angular_momentum() - l0).norm() / scale_l);
        let touching = d.pairs.iter().filter(|p| p.gap > 0.0).count();
        contacts += touching.saturating_sub(touching_prev) as u64;
        touching_prev = touching;
        let e = &world.energy;
        energy.push(e.kinetic_shadow + e.strain);
        dissipated.push(e.dissipated());
    }
    let broken = {
        let d = world.dem.as_ref().unwrap();
        d.bond_stats.tension + d.bond_stats.shear
    };
    (dp, dl, contacts, broken, energy, dissipated)
}

#[test]
fn dem_cons_momentum() {
    // docs/verification.md §2.8: closed system (no walls, no damping to ground, friction and bonds):
    // Σ m v and Σ (x × m v + I ω) conserved to 1e-12 relative over 1e5 steps; with c_n > 0 the
    // total energy (shadow kinetic + stored) is non-increasing. Central differences conserve
    // energy only up to their own error (contact onsets, the variable step), so "non-increasing"
    // is asserted to that level: no rise above the running minimum larger than the largest
    // energy-balance error |E + W_diss − E0| of the same gas run without damping (friction
    // and bond failures still dissipate there, and are accounted).
    for dim in [3, 2] {
        let l = if dim == 3 { 6.0 } else { 14.0 };
        let steps = 100_000;
        let t0 = std::time::Instant::now();
        let dem = granular_gas(dim, 200, l, 0.1, 5 + dim as u64);
        let nb = dem.bonds.len();
        let (dp, dl, contacts, broken, energy, dissipated) = run_gas(dem, steps);
        let (_, _, _, _, energy0, diss0) =
            run_gas(granular_gas(dim, 200, l, 0.0, 5 + dim as u64), steps);
        let e0 = energy[0];
        let mut rise: f64 = 0.0;
        let mut low = f64::INFINITY;
        for &e in &energy {
            rise = rise.max((e - low) / e0);
            low = low.min(e);
        }
        let err0 = energy0
            .iter()
            .zip(&diss0)
            .map(|(e, w)| ((e + w - energy0[0] - diss0[0]) / energy0[0]).abs())
            .fold(0.0, f64::max);
        let d_drop = dissipated
            .windows(2)
            .map(|w| w[0] - w[1])
            .fold(0.0, f64::max);
        println!(
            "DEM-CONS {dim}D: {steps} steps ×2 ({:.1} s), {nb} bonds ({broken} broken), {contacts} contact starts; \
             |ΔP|/Σm|v| {dp:.1e}, |ΔL|/max Σ(|x||mv| + I|ω|) {dl:.1e}; energy {e0:.4e} → {:.4e} J, largest rise {rise:.1e} E0 \
             (undamped twin: largest balance error {err0:.1e} E0); dissipated energy never decreases ({d_drop:.1e} J)",
            t0.elapsed().as_secs_f64(),
            energy[energy.len() - 1]
        );
        assert!(
            contacts > 100 && broken > 0,
            "the gas must collide and break bonds"
        );
        assert!(dp <= 1e-12 && dl <= 1e-12);
        assert!(
            rise <= err0,
            "energy rose by {rise:.2e} E0, beyond the integrator's error {err0:.2e}"
        );
        assert!(energy[energy.len() - 1] < 0.5 * e0 && d_drop <= 0.0);
    }
}
