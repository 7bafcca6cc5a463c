//! Oracles: DEM-EL-3D (random packing: Voigt bound, calibration curve reproducible over 5
//! packings), DEM-WAVE (random packing: dynamic P-wave speed = √(M/ρ) of the static calibration).
//!
//! docs/verification.md §2.4 and §2.5 for random (non-lattice) 3D bonded packings. The packings
//! are made here, independently of the project's lattice generators: N spheres with radii
//! uniform in [0.85, 1.15] r̄ (5000 per calibration sample, §2.4's ≥ 5000) at random positions in a periodic box (solid fraction 0.60), their
//! overlaps removed by Jacobi push-apart sweeps; every pair closer than 3 % of r_i + r_j is then
//! bonded by the project's `Dem::bond_body` at its current distance (zero initial force), so
//! all force evaluations below are the project's (`Dem::forces`, `Dem::update`).
//!
//! Static calibration (§2.4, "virtual uniaxial compression of a periodic sample, strain ≤ 1e-4,
//! no breakage, quasi-static"): the positions and the period are strained affinely by e_xx =
//! 1e-6, the tangential springs are given their affine loads (the code's `pair_force` on the
//! affine increment, as the FCC/hex tests do), and the non-affine relaxation is found by
//! kinetic damping (velocities zeroed whenever the kinetic energy drops) until the largest
//! particle force is below 1e-6 of the mean bond force. Stress is the Love–Weber sum over the
//! bonds. Oracles:
//! * the affine stress by the code equals the closed-form affine (Voigt) sum over the packing's
//!   own bonds, 1e-5 (the code's geometric terms are of relative order e = 1e-6);
//! * the minimum-energy principle: the relaxed C11 ≤ the affine C11 of the same packing, and
//!   the relaxed E ≤ E_V of §2.4 (N_cℓ² replaced by the packing's Σℓ²);
//! * §2.4: "curve reproducible over 5 packings (CoV ≤ 3 %)", "ν within ±0.03 of the calibrated
//!   curve" (the curve's point is the 5-packing mean).
//!
//! Dynamic check (§2.5, random packings: c_p,dyn = √(M/ρ) with M the P-wave modulus of the
//! static calibration, within 3 %): a sixth packing, a periodic bar 120 r̄ × 16 r̄ × 16 r̄, is
//! given a longitudinal standing wave v_x = A sin(2πx/L_x) (kd = 0.10: the lattice dispersion,
//! ≈ (kd)²/24 = 5e-4, is well inside the tolerance) and its modal amplitude's zero crossings give
//! ω, c = ω/k. M = C11 (uniaxial-strain modulus) is the 5-packing mean of the calibration; the
//! 3 % covers the packing-to-packing scatter of M (CoV ≤ 3 % asserted above, so the bar's own
//! M is within ≈ 1σ of it) and the non-affine dispersion of a random packing at kd = 0.1.
//!
//! Slow (37–114 s of CPU in release, measured on the loaded machine): `#[ignore]`, run by `make validate`.

use demfem::dem::packing::BondSpec;
use demfem::dem::{pair_force, ContactMaterial, Dashpot, Dem, Law};
use nalgebra::{Matrix3, Vector3};
use std::f64::consts::PI;
#[path = "common/oracle.rs"]
mod oracle;

type V3 = Vector3<f64>;

/// xorshift64* generator: deterministic test input.
struct Rng(u64);

impl Rng {
    fn uniform(&mut self) -> f64 {
        let mut x = self.0;
        x ^= x >> 12;
        x ^= x << 25;
        x ^= x >> 27;
        self.0 = x;
        (x.wrapping_mul(0x2545_F491_4F6C_DD1D) >> 11) as f64 / (1u64 << 53) as f64
    }
}

/// Minimum-image difference b − a in the periodic box `l`.
fn image(a: &V3, b: &V3, l: &V3) -> V3 {
    let mut d = b - a;
    for k in 0..3 {
        d[k] -= l[k] * (d[k] / l[k]).round();
    }
    d
}

/// All pairs (i < j) closer than `cut` + r_i + r_j in the periodic box `l`, by a cell list.
fn near_pairs(x: &[V3], r: &[f64], l: &V3, cut: f64) -> Vec<(usize, usize)> {
    let rmax = r.iter().cloned().fold(0.0, f64::max);
    let reach = 2.0 * rmax + cut;
    let nc: Vec<usize> = (0..3)
        .map(|k| ((l[k] / reach).floor() as usize).max(1))
        .collect();
    assert!(
        nc.iter().all(|&n| n >= 3),
        "the box must hold 3 cells per axis"
    );
    let cell = |p: &V3| -> [usize; 3] {
        let mut c = [0; 3];
        for k in 0..3 {
            let f = (p[k] / l[k]).rem_euclid(1.0);
            c[k] = ((f * nc[k] as f64) as usize).min(nc[k] - 1);
        }
        c
    };
    let lin = |c: [usize; 3]| c[0] + nc[0] * (c[1] + nc[1] * c[2]);
    let mut bins = vec![Vec::new(); nc[0] * nc[1] * nc[2]];
    for (i, p) in x.iter().enumerate() {
        bins[lin(cell(p))].push(i);
    }
    let mut out = Vec::new();
    for (i, p) in x.iter().enumerate() {
        let c = cell(p);
        for dz in 0..3 {
            for dy in 0..3 {
                for dx in 0..3 {
                    let o = [dx, dy, dz];
                    let mut cc = [0; 3];
                    for k in 0..3 {
                        cc[k] = (c[k] + nc[k] + o[k] - 1) % nc[k];
                    }
                    for &j in &bins[lin(cc)] {
                        if j > i && image(p, &x[j], l).norm() < r[i] + r[j] + cut {
                            out.push((i, j));
                        }
                    }
                }
            }
        }
    }
    out
}

/// A random packing: radii uniform in [0.85, 1.15] (r̄ = 1), solid fraction `phi`, box
/// proportional to `aspect`, overlaps removed to 1e-4 r̄. Returns (positions, radii, box).
fn random_packing(n: usize, aspect: V3, phi: f64, seed: u64) -> (Vec<V3>, Vec<f64>, V3) {
    let mut rng = Rng(seed.wrapping_mul(0x9E37_79B9_7F4A_7C15) | 1);
    let r: Vec<f64> = (0..n).map(|_| 0.85 + 0.3 * rng.uniform()).collect();
    let vs: f64 = r.iter().map(|ri| 4.0 / 3.0 * PI * ri.powi(3)).sum();
    let s = (vs / phi / (aspect.x * aspect.y * aspect.z)).cbrt();
    let l = aspect * s;
    let mut x: Vec<V3> = (0..n)
        .map(|_| {
            V3::new(
                rng.uniform() * l.x,
                rng.uniform() * l.y,
                rng.uniform() * l.z,
            )
        })
        .collect();
    // Jacobi sweeps over a Verlet list (pairs within 0.4 r̄, rebuilt every sweep while the
    // random start's large overlaps clear, then every 10 sweeps); done when a fresh list has no
    // overlap above 1e-4 r̄.
    let mut pairs = Vec::new();
    for sweep in 0..20_000 {
        if sweep < 200 || sweep % 10 == 0 {
            pairs = near_pairs(&x, &r, &l, 0.4);
        }
        let mut dx = vec![V3::zeros(); n];
        let mut worst: f64 = 0.0;
        for &(i, j) in &pairs {
            let d = image(&x[i], &x[j], &l);
            let dist = d.norm();
            let o = r[i] + r[j] - dist;
            if o <= 0.0 {
                continue;
            }
            worst = worst.max(o);
            let nrm = d / dist;
            dx[i] -= 0.5 * o * nrm;
            dx[j] += 0.5 * o * nrm;
        }
        if worst < 1e-4 {
            let fresh = near_pairs(&x, &r, &l, 0.0);
            let worst = fresh
                .iter()
                .map(|&(i, j)| r[i] + r[j] - image(&x[i], &x[j], &l).norm())
                .fold(0.0, f64::max);
            if worst < 1e-4 {
                println!("packing seed {seed}: {n} spheres, overlaps removed in {sweep} sweeps");
                return (x, r, l);
            }
        }
        for (p, d) in x.iter_mut().zip(&dx) {
            *p += 0.6 * d;
        }
    }
    panic!("the overlaps of packing {seed} were not removed");
}

/// The packing as a periodic bonded `Dem` (unit particle density, contact stiffness = bond
/// stiffness), bonds (k_n, k_s) between pairs closer than `BOND_GAP`·(r_i + r_j).
fn bonded(x: &[V3], r: &[f64], l: &V3, kn: f64, ks: f64) -> Dem {
    let mut dem = Dem::new(3);
    for (p, &ri) in x.iter().zip(r) {
        let mut q = *p;
        for k in 0..3 {
            q[k] = q[k].rem_euclid(l[k]);
        }
        dem.add_particle(q, ri, 4.0 / 3.0 * PI * ri.powi(3), kn, ks, 0, 0);
    }
    dem.materials.push(ContactMaterial {
        friction: 0.0,
        damping_ratio: 0.0,
    });
    dem.period = *l;
    let spec = BondSpec {
        kn,
        ks,
        damping_ratio: 0.0,
        friction: 0.0,
        rn: f64::INFINITY,
        rt: f64::INFINITY,
    };
    let made = dem.bond_body(0, BOND_GAP, spec);
    assert!(made > 0);
    dem.skin = 0.05;
    dem.rebuild();
    dem
}

/// Bonding distance: gap below 3 % of r_i + r_j.
const BOND_GAP: f64 = 0.03;

/// Love–Weber stress (1/V) Σ_bonds f ⊗ d of the last force evaluation.
fn bond_stress(dem: &Dem, vol: f64) -> Matrix3<f64> {
    let mut s = Matrix3::zeros();
    for (b, o) in dem.bonds.iter().zip(&dem.out) {
        s += o.f * dem.branch(b.i as usize, b.j as usize).transpose();
    }
    s / vol
}

/// Affine stress of the packing under `eps` in closed form (§2.4, Voigt):
/// σ = (1/V) Σ ℓ² [k_n (n·εn) n + k_s (I − nn)εn] ⊗ n.
fn voigt_stress(dem: &Dem, eps: &Matrix3<f64>, vol: f64) -> Matrix3<f64> {
    let mut s = Matrix3::zeros();
    for b in &dem.bonds {
        let d = dem.branch(b.i as usize, b.j as usize);
        let l = d.norm();
        let n = d / l;
        let en = eps * n;
        let f = l * (b.kn * n.dot(&en) * n + b.ks * (en - n.dot(&en) * n));
        s += f * (l * n).transpose();
    }
    s / vol
}

/// Outcome of one static calibration.
struct Calib {
    /// Relaxed constants C11 = σ_xx/e, C12 = (σ_yy + σ_zz)/2e (Pa in model units).
    c11: f64,
    c12: f64,
    /// Affine C11 of the same packing.
    c11_affine: f64,
    /// Code's affine stress against the closed-form sum (relative).
    affine_err: f64,
    /// Voigt E_V, ν_V of §2.4 with the packing's Σℓ²/V.
    e_voigt: f64,
    nu_voigt: f64,
    /// Mean coordination.
    z: f64,
    /// Density Σm/V.
    rho: f64,
    /// Kinetic-damping steps.
    steps: usize,
}

impl Calib {
    fn young(&self) -> f64 {
        (self.c11 - self.c12) * (self.c11 + 2.0 * self.c12) / (self.c11 + self.c12)
    }
    fn poisson(&self) -> f64 {
        self.c12 / (self.c11 + self.c12)
    }
}

/// Static calibration of `dem` by uniaxial strain e_xx = 1e-6 (module docs).
fn calibrate(mut dem: Dem) -> Calib {
    let e = 1e-6;
    let mut eps = Matrix3::zeros();
    eps[(0, 0)] = e;
    let vol0 = dem.period.x * dem.period.y * dem.period.z;
    let (kn, ks) = (dem.bonds[0].kn, dem.bonds[0].ks);
    // Voigt bound of §2.4 from the packing's own Σℓ² (before straining).
    let sum_l2: f64 = dem
        .bonds
        .iter()
        .map(|b| dem.branch(b.i as usize, b.j as usize).norm_squared())
        .sum();
    let e_voigt = sum_l2 / (3.0 * vol0) * kn * (2.0 * kn + 3.0 * ks) / (4.0 * kn + ks);
    let nu_voigt = (kn - ks) / (4.0 * kn + ks);
    let sigma_voigt = voigt_stress(&dem, &eps, vol0);
    // Affine tangential loads by the code's pair law (one step of Δt = 1 with velocity ε d0).
    let branches: Vec<V3> = dem
        .bonds
        .iter()
        .map(|b| dem.branch(b.i as usize, b.j as usize))
        .collect();
    for (b, &d0) in dem.bonds.iter_mut().zip(&branches) {
        let (i, j) = (b.i as usize, b.j as usize);
        let du = eps * d0;
        let d = d0 + du;
        let law = Law {
            kn: b.kn,
            ks: b.ks,
            cn: 0.0,
            mu: None,
            tension: true,
        };
        let vel = [V3::zeros(), V3::zeros(), du, V3::zeros()];
        let (mut gap, mut fd) = (0.0, 0.0);
        let mut ft = V3::zeros();
        pair_force(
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
        b.ft = ft;
    }
    let f = Matrix3::identity() + eps;
    for p in dem.x.iter_mut() {
        *p = f * *p;
    }
    dem.period = f * dem.period;
    dem.rebuild();
    let vol = dem.period.x * dem.period.y * dem.period.z;
    // dt_prev = 0: no tangential increment, the affine state as set.
    dem.forces(0.0, false);
    let s_aff = bond_stress(&dem, vol);
    let affine_err = (s_aff - sigma_voigt).norm() / sigma_voigt.norm();
    let c11_affine = s_aff[(0, 0)] / e;
    let fbond = dem.out[..dem.bonds.len()]
        .iter()
        .map(|o| o.f.norm())
        .sum::<f64>()
        / dem.bonds.len() as f64;
    // Kinetic damping at 0.4 of the stable step: a velocity reset removes ½Mv², but the
    // quantity central differences conserve has the kinetic term ½v^{n−½}·M v^{n+½}, negative
    // for modes with ωΔt near 2, so resets near the limit pump those modes (seen here at 0.8:
    // a growing mode after 400 steps, while the undamped run at 0.8 stays bounded).
    let dt = 0.4 * dem.gershgorin_dt();
    let mut dt_prev = 0.0;
    let mut ke_prev = 0.0;
    let mut steps = 0;
    loop {
        dem.forces(dt_prev, false);
        let resid = dem
            .f
            .iter()
            .map(|v| v.norm())
            .fold(0.0, f64::max)
            .max(dem.t.iter().map(|v| v.norm()).fold(0.0, f64::max));
        if resid < 1e-6 * fbond {
            break;
        }
        assert!(steps < 400_000, "relaxation did not converge: {resid:e}");
        let ke: f64 = (0..dem.len())
            .map(|i| {
                dem.mass[i] * dem.v[i].norm_squared() + dem.inertia[i] * dem.w[i].norm_squared()
            })
            .sum();
        if ke < ke_prev {
            for i in 0..dem.len() {
                dem.v[i] = V3::zeros();
                dem.w[i] = V3::zeros();
            }
            ke_prev = 0.0;
        } else {
            ke_prev = ke;
        }
        dem.update(dt_prev, dt);
        dem.maybe_rebuild(false);
        dt_prev = dt;
        steps += 1;
    }
    let s = bond_stress(&dem, vol);
    assert!(dem.bonds.iter().all(|b| !b.broken));
    let mass: f64 = dem.mass.iter().sum();
    Calib {
        c11: s[(0, 0)] / e,
        c12: 0.5 * (s[(1, 1)] + s[(2, 2)]) / e,
        c11_affine,
        affine_err,
        e_voigt,
        nu_voigt,
        z: 2.0 * dem.bonds.len() as f64 / dem.len() as f64,
        rho: mass / vol0,
        steps,
    }
}

/// Angular frequency of the longitudinal standing wave v_x = A sin(kx), k = 2π/L_x, of `dem`
/// (modal amplitude q(t) = Σ m u_x sin(kx)/Σ m sin²(kx); its first three zero crossings after
/// t = 0 are at π/ω, 2π/ω, 3π/ω).
fn standing_wave_omega(mut dem: Dem) -> (f64, f64) {
    let k = 2.0 * PI / dem.period.x;
    let amp = 1e-6;
    let modal: Vec<f64> = dem.x.iter().map(|p| (k * p.x).sin()).collect();
    let norm: f64 = (0..dem.len())
        .map(|i| dem.mass[i] * modal[i] * modal[i])
        .sum();
    for (v, m) in dem.v.iter_mut().zip(&modal) {
        *v = V3::new(amp * m, 0.0, 0.0);
    }
    let x0 = dem.x.clone();
    let dt = 0.8 * dem.gershgorin_dt();
    // v is v^{−½} here; start with dt_prev = 0 (half-step start).
    let (mut t, mut dt_prev) = (0.0, 0.0);
    let (mut q_prev, mut crossings) = (0.0f64, Vec::new());
    let mut q_peak: f64 = 0.0;
    while crossings.len() < 3 {
        dem.forces(dt_prev, false);
        dem.update(dt_prev, dt);
        dem.maybe_rebuild(false);
        dt_prev = dt;
        t += dt;
        let q: f64 = (0..dem.len())
            .map(|i| dem.mass[i] * (dem.x[i].x - x0[i].x) * modal[i])
            .sum::<f64>()
            / norm;
        q_peak = q_peak.max(q.abs());
        if t > 10.0 * dt && q_prev != 0.0 && q.signum() != q_prev.signum() {
            crossings.push(t - dt * q / (q - q_prev));
        }
        q_prev = q;
        assert!(t < 1e6, "no standing-wave oscillation");
    }
    let omega = crossings
        .iter()
        .enumerate()
        .map(|(n, tc)| (n + 1) as f64 * PI / tc)
        .sum::<f64>()
        / 3.0;
    (omega, q_peak * omega / amp)
}

#[test]
#[ignore = "slow (≈ 1 min): make validate"]
fn dem_el_3d_and_wave_random_packing() {
    let (kn, ks) = (1.0, 0.25);
    let mut runs = Vec::new();
    for seed in 1..=5u64 {
        let (x, r, l) = random_packing(5000, V3::new(1.0, 1.0, 1.0), 0.60, seed);
        let c = calibrate(bonded(&x, &r, &l, kn, ks));
        println!(
            "DEM-EL-3D random packing {seed}: Z {:.2}, ρ {:.4}; affine C11 {:.5} (code vs closed form {:.1e}); \
             relaxed C11 {:.5}, C12 {:.5}, E {:.5} (E_V {:.5}, E/E_V {:.3}), ν {:.4} (ν_V {:.4}); {} steps",
            c.z,
            c.rho,
            c.c11_affine,
            c.affine_err,
            c.c11,
            c.c12,
            c.young(),
            c.e_voigt,
            c.young() / c.e_voigt,
            c.poisson(),
            c.nu_voigt,
            c.steps
        );
        runs.push(c);
    }
    let n = runs.len() as f64;
    let e_mean = runs.iter().map(|c| c.young()).sum::<f64>() / n;
    let e_sd = (runs
        .iter()
        .map(|c| (c.young() - e_mean).powi(2))
        .sum::<f64>()
        / (n - 1.0))
        .sqrt();
    let cov = e_sd / e_mean;
    let nu_mean = runs.iter().map(|c| c.poisson()).sum::<f64>() / n;
    let nu_dev = runs
        .iter()
        .map(|c| (c.poisson() - nu_mean).abs())
        .fold(0.0, f64::max);
    let affine_err = runs.iter().map(|c| c.affine_err).fold(0.0, f64::max);
    let ratio_aff = runs
        .iter()
        .map(|c| c.c11 / c.c11_affine)
        .fold(0.0, f64::max);
    let ratio_voigt = runs
        .iter()
        .map(|c| c.young() / c.e_voigt)
        .fold(0.0, f64::max);
    let r_mean = 1.0; // r̄ of the radius distribution
    println!(
        "DEM-EL-3D random, k_s/k_n = {ks}: calibration E r̄/k_n = {:.4} (CoV {:.2} %), ν = {nu_mean:.4} (max dev {nu_dev:.4})",
        e_mean * r_mean / kn,
        100.0 * cov
    );
    oracle::report(
        "DEM-EL-3D",
        "dem_el_3d_and_wave_random_packing:affine",
        "1e-5",
        format!("{affine_err:.1e}"),
    );
    oracle::report(
        "DEM-EL-3D",
        "dem_el_3d_and_wave_random_packing:C11/C11_affine",
        "≤1",
        format!("{ratio_aff:.3}"),
    );
    oracle::report(
        "DEM-EL-3D",
        "dem_el_3d_and_wave_random_packing:E/E_V",
        "≤1",
        format!("{ratio_voigt:.3}"),
    );
    oracle::report(
        "DEM-EL-3D",
        "dem_el_3d_and_wave_random_packing:CoV(E)",
        "3e-2",
        format!("{cov:.1e}"),
    );
    oracle::report(
        "DEM-EL-3D",
        "dem_el_3d_and_wave_random_packing:ν−mean",
        "0.03",
        format!("{nu_dev:.4}"),
    );

    // DEM-WAVE on a sixth, bar-shaped packing against the calibration's M = C11.
    let m_static = runs.iter().map(|c| c.c11).sum::<f64>() / n;
    let rho = runs.iter().map(|c| c.rho).sum::<f64>() / n;
    let aspect = V3::new(7.5, 1.0, 1.0);
    let nbar = 4300;
    let (x, r, l) = random_packing(nbar, aspect, 0.60, 6);
    let bar = bonded(&x, &r, &l, kn, ks);
    let rho_bar = bar.mass.iter().sum::<f64>() / (l.x * l.y * l.z);
    let (omega, gain) = standing_wave_omega(bar);
    let c_dyn = omega * l.x / (2.0 * PI);
    let c_static = (m_static / rho_bar).sqrt();
    println!(
        "DEM-WAVE random bar {:.1} × {:.1} × {:.1} ({nbar} spheres, ρ {rho_bar:.4} vs cubes {rho:.4}): \
         ω {omega:.6}, c_dyn {c_dyn:.5}; √(M/ρ) {c_static:.5} ({:+.2e}); modal peak/(A/ω) {gain:.3}",
        l.x,
        l.y,
        l.z,
        c_dyn / c_static - 1.0
    );
    oracle::report(
        "DEM-WAVE",
        "dem_el_3d_and_wave_random_packing:c_dyn/√(M/ρ)",
        "3e-2",
        format!("{:.1e}", (c_dyn / c_static - 1.0).abs()),
    );

    // The code evaluates the strained geometry (branch (I + ε)d, volume (1 + e)V): terms of
    // relative order e = 1e-6 that the linear closed form lacks; 1e-5 = 10 e.
    assert!(affine_err <= 1e-5, "code's affine stress vs the Voigt sum");
    assert!(
        runs.iter().all(|c| c.c11 <= c.c11_affine * (1.0 + 1e-6)),
        "relaxation lowers the uniaxial-strain modulus (minimum energy)"
    );
    assert!(
        runs.iter().all(|c| c.young() <= c.e_voigt),
        "E ≤ E_Voigt (§2.4)"
    );
    assert!(cov <= 0.03, "calibration reproducible over 5 packings");
    assert!(nu_dev <= 0.03, "ν within ±0.03 of the calibrated curve");
    assert!(
        (c_dyn / c_static - 1.0).abs() <= 0.03,
        "static/dynamic consistency (§2.5)"
    );
}
