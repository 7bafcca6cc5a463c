//! Oracles: DEM-STR (Brazilian disc, docs/verification.md §2.6).
//!
//! A bonded 2D disc (diameter D = 40 d, hexagonal lattice of discs of spacing d, k_n = 1,
//! k_T = 0.25 k_n, bond damping ratio 0.2, thickness t = 1, unit density) is squeezed between
//! its poles: the particles within 5° of each pole and 0.0375 D of the surface (the loading
//! jaws) move towards the centre at a constant speed v_p (imposed kinematics, `Dem::slave`),
//! their bonds unbreakable (jaws do not fail). The load P is the reaction on the upper jaw,
//! Σ f_y of its particles. Five "packings" are the lattice turned by 0°, 7.5°, 15°, 22.5°, 30°
//! against the load axis (the lattice repeats after 60° and is mirror symmetric about 0° and
//! 30°, so these are distinct). Oracles of §2.6:
//! * elastic centre stresses at 50 % of the peak load: the Love–Weber stress of the bonds in a
//!   central disc of diameter D/5 is σ_xx = +2P/(πDt), σ_yy = −6P/(πDt), ±10 % (the hex
//!   lattice is elastically isotropic, §2.4; the 5° jaws change the centre stresses of the
//!   point-load solution by O(α²) ≈ 1 % (Hondros));
//! * quasi-static loading: kinetic energy < 1 % of the strain energy at the peak;
//! * loading rate: halving v_p changes σ_t = 2P_peak/(πDt) by < 2 %;
//! * resolution scaling (2D, per unit thickness: radii × s, R_n × s, k_n unchanged): halving d
//!   leaves σ_t unchanged within 5 %.
//!
//! The rate and scaling rows are also given for the load of the first bond failure. The
//! calibration constant σ_t d t/R_n (the form h(R_T/R_n) of Rojek et al. 2012) is reported
//! as the 5-packing mean with its CoV; §2.6 gives no bound on the latter.
//!
//! Outcome (`make validate`, rows in docs/oracles.md): the elastic centre stresses hold (worst
//! 4.6 %), but the strength oracles FAIL and are left failing, not loosened: the first bond
//! breaks near a jaw (14.7–17.8 d from the centre, at 0.44–0.68 of the peak load; a bonded
//! lattice fails by bond extension, which the jaws' compression raises through the Poisson
//! effect, not where the tensile stress peaks), and the peak is reached through progressive,
//! dynamic cracking: KE/strain energy at the peak up to 1.17 % (bound 1 %), halving v_p changes
//! σ_t by +5.5 % (bound 2 %; the first-failure load by 0.03 %), and halving d (jaws of the
//! same size) changes σ_t by −11 % (bound 5 %) and the first-failure load by −31 %: the jaw's
//! edge is a stress concentration that a finer lattice resolves more sharply. So this lattice
//! disc has no rate- and resolution-independent Brazilian strength at these settings, and
//! calibrating R_n to a Brazilian σ_t is not yet meaningful. Calibration constant measured:
//! σ_t d t/R_n = 0.925 (CoV 6.9 % over the 5 orientations) against 1.332 for uniaxial tension
//! along a bond (§2.6 closed form).
//!
//! ≈ 2 min of CPU in release (103 s measured): `#[ignore]`, run by `make validate`.

use demfem::dem::packing::BondSpec;
use demfem::dem::{ContactMaterial, Dem};
use nalgebra::{Matrix3, Vector3};
use std::f64::consts::PI;
#[path = "common/oracle.rs"]
mod oracle;

type V3 = Vector3<f64>;

/// The disc |x| ≤ D/2 − d/2 of hex-lattice sites of spacing `d` turned by `angle`, with the
/// jaw particles (within 5° of ±y) as slaves. Returns (dem, upper jaw, lower jaw).
fn disc(diameter: f64, d: f64, angle: f64, rn: f64) -> (Dem, Vec<usize>, Vec<usize>) {
    let (kn, ks) = (1.0, 0.25);
    let mut dem = Dem::new(2);
    let rmax = 0.5 * diameter - 0.5 * d;
    let dy = 3f64.sqrt() / 2.0;
    let nj = (rmax / (dy * d)).ceil() as i64 + 1;
    let ni = 2 * (rmax / d).ceil() as i64 + 2;
    let (c, s) = (angle.cos(), angle.sin());
    let (mut top, mut bottom) = (Vec::new(), Vec::new());
    let jaw = (5f64).to_radians();
    for j in -nj..=nj {
        for i in -ni..=ni {
            let (x0, y0) = ((i as f64 + 0.5 * j as f64) * d, j as f64 * dy * d);
            let p = V3::new(c * x0 - s * y0, s * x0 + c * y0, 0.0);
            let r = p.norm();
            if r <= rmax + 1e-9 * d {
                // Mass of a lattice cell per unit thickness (unit density): ρ√3d²t/2.
                let k = dem.add_particle(p, 0.5 * d, dy * d * d, kn, ks, 0, 0);
                let off = (p.x / r).asin().abs();
                // Jaw depth 1.5 d at D = 40 d, the same fraction of D at every resolution.
                if r > rmax - 0.0375 * diameter && off < jaw {
                    dem.slave[k] = true;
                    if p.y > 0.0 {
                        top.push(k);
                    } else {
                        bottom.push(k);
                    }
                }
            }
        }
    }
    dem.materials.push(ContactMaterial {
        friction: 0.5,
        damping_ratio: 0.0,
    });
    let spec = BondSpec {
        kn,
        ks,
        damping_ratio: 0.2,
        friction: 0.5,
        rn,
        rt: 2.0 * rn,
    };
    dem.bond_body(0, 1e-6, spec);
    for b in dem.bonds.iter_mut() {
        if dem.slave[b.i as usize] || dem.slave[b.j as usize] {
            b.rn = f64::INFINITY;
            b.rt = f64::INFINITY;
        }
    }
    dem.skin = 0.1 * d;
    dem.rebuild();
    (dem, top, bottom)
}

/// One Brazilian test: peak load P (per unit thickness), the centre stresses (σ_xx, σ_yy) at
/// the first passage of 50 % of the peak (from the stored history), and KE/strain energy at
/// the peak.
struct Result {
    peak: f64,
    half_load: f64,
    sxx: f64,
    syy: f64,
    ke_ratio: f64,
    /// Load at the first bond failure, and that bond's distance from the centre.
    first_break: (f64, f64),
}

fn squeeze(diameter: f64, d: f64, angle: f64, rn: f64, vp: f64) -> Result {
    let (mut dem, top, bottom) = disc(diameter, d, angle, rn);
    for &i in &top {
        dem.v[i] = V3::new(0.0, -vp, 0.0);
    }
    for &i in &bottom {
        dem.v[i] = V3::new(0.0, vp, 0.0);
    }
    let inner: Vec<bool> = dem
        .bonds
        .iter()
        .map(|b| {
            (0.5 * (dem.x_ref[b.i as usize] + dem.x_ref[b.j as usize])).norm() < 0.1 * diameter
        })
        .collect();
    let area = PI * (0.1 * diameter).powi(2);
    let dt = 0.5 * dem.gershgorin_dt();
    let mut dt_prev = 0.0;
    // History of (P, centre stress, kinetic, strain energy).
    let mut hist: Vec<(f64, Matrix3<f64>, f64, f64)> = Vec::new(); // (P, σ, KE, strain energy)
    let mut peak: f64 = 0.0;
    let mut first_break = (f64::NAN, f64::NAN);
    loop {
        dem.maybe_rebuild(false);
        let r = dem.forces(dt_prev, false);
        let p: f64 = top.iter().map(|&i| dem.f[i].y).sum();
        let mut s = Matrix3::zeros();
        for ((b, o), &inside) in dem.bonds.iter().zip(&dem.out).zip(&inner) {
            if inside && !b.broken {
                s += o.f * dem.branch(b.i as usize, b.j as usize).transpose();
            }
        }
        let strain: f64 = dem
            .bonds
            .iter()
            .filter(|b| !b.broken)
            .map(|b| 0.5 * b.kn * b.gap * b.gap + 0.5 * b.ft.norm_squared() / b.ks)
            .sum();
        let ke: f64 = (0..dem.len())
            .filter(|&i| !dem.slave[i])
            .map(|i| {
                0.5 * dem.mass[i] * dem.v[i].norm_squared()
                    + 0.5 * dem.inertia[i] * dem.w[i].norm_squared()
            })
            .sum();
        hist.push((p, s / area, ke, strain));
        peak = peak.max(p);
        // After the peak the disc splits: stop once the load has fallen to half of it.
        if peak > 0.0 && p < 0.5 * peak && hist.len() > 10 {
            break;
        }
        assert!(hist.len() < 2_000_000, "the disc did not fail");
        if first_break.0.is_nan() {
            if let Some(&(k, _)) = r.breaks.first() {
                let b = &dem.bonds[k];
                let m = 0.5 * (dem.x_ref[b.i as usize] + dem.x_ref[b.j as usize]);
                first_break = (p, m.norm());
            }
        }
        dem.apply_breaks(&r.breaks, dt);
        dem.update(dt_prev, dt);
        for &i in top.iter().chain(&bottom) {
            let v = dem.v[i];
            dem.x[i] += v * dt;
        }
        dt_prev = dt;
    }
    let k_peak = hist
        .iter()
        .position(|h| h.0 == peak)
        .expect("peak in the history");
    let k_half = hist
        .iter()
        .position(|h| h.0 >= 0.5 * peak)
        .expect("half load reached");
    let (half_load, s, _, _) = hist[k_half];
    let (_, _, ke, strain) = hist[k_peak];
    Result {
        peak,
        half_load,
        sxx: s[(0, 0)],
        syy: s[(1, 1)],
        ke_ratio: ke / strain,
        first_break,
    }
}

#[test]
#[ignore = "slow (≈ 2 min of CPU) and fails its strength rows (module docs): make validate"]
fn dem_str_brazilian_disc() {
    let (diameter, d, t) = (40.0, 1.0, 1.0);
    // Failure strain R_n/(k_n d) = 1e-3; each jaw at 1/16000 of c_L ≈ 1.1 d per unit time
    // (at 1/8000 the kinetic energy at the peak was 0.4–1.2 % of the strain energy).
    let rn = 1e-3;
    let vp = 1.1e-3 / 16.0;
    let sigma = |p: f64| 2.0 * p / (PI * diameter * t);
    let mut peaks = Vec::new();
    let mut firsts = Vec::new();
    let mut worst_elastic: f64 = 0.0;
    let mut worst_ke: f64 = 0.0;
    // The lattice repeats after 60° and is mirror symmetric about 0° and 30°: [0°, 30°] holds
    // every distinct orientation.
    for angle_deg in [0.0, 7.5, 15.0, 22.5, 30.0] {
        let r = squeeze(diameter, d, f64::to_radians(angle_deg), rn, vp);
        let s0 = sigma(r.half_load);
        let (ex, ey) = (r.sxx / s0 - 1.0, r.syy / (-3.0 * s0) - 1.0);
        worst_elastic = worst_elastic.max(ex.abs()).max(ey.abs());
        worst_ke = worst_ke.max(r.ke_ratio);
        println!(
            "DEM-STR Brazilian, lattice at {angle_deg}°: P_peak {:.5e}, σ_t {:.5e} = {:.4} R_n/(dt); first bond failure at \
             P {:.5e} ({:.3} P_peak), {:.1} d from the centre; at P/P_peak {:.3}: σ_xx/(2P/πDt) {:.4} ({ex:+.3}), \
             σ_yy/(−6P/πDt) {:.4} ({ey:+.3}); KE/strain energy at the peak {:.1e}",
            r.peak,
            sigma(r.peak),
            sigma(r.peak) * d * t / rn,
            r.first_break.0,
            r.first_break.0 / r.peak,
            r.first_break.1,
            r.half_load / r.peak,
            r.sxx / s0,
            r.syy / (-3.0 * s0),
            r.ke_ratio
        );
        peaks.push(sigma(r.peak));
        firsts.push(sigma(r.first_break.0));
    }
    let stats = |v: &[f64]| {
        let n = v.len() as f64;
        let mean = v.iter().sum::<f64>() / n;
        let sd = (v.iter().map(|s| (s - mean).powi(2)).sum::<f64>() / (n - 1.0)).sqrt();
        (mean, sd / mean)
    };
    let (mean, cov) = stats(&peaks);
    let (mean_first, cov_first) = stats(&firsts);
    // Loading rate and resolution, on the 0° packing.
    let slow = squeeze(diameter, d, 0.0, rn, 0.5 * vp);
    let fine = squeeze(diameter, 0.5 * d, 0.0, 0.5 * rn, vp);
    let rate = (sigma(slow.peak) / peaks[0] - 1.0).abs();
    let rate_first = (sigma(slow.first_break.0) / firsts[0] - 1.0).abs();
    let scale = (sigma(fine.peak) / peaks[0] - 1.0).abs();
    let scale_first = (sigma(fine.first_break.0) / firsts[0] - 1.0).abs();
    println!(
        "DEM-STR Brazilian: calibration σ_t d t/R_n = {:.4} (CoV {:.1} % over 5 packings), first failure {:.4} (CoV {:.1} %); \
         half speed: σ_t {:+.2e}, first failure {:+.2e}; d/2 with R_n/2: σ_t {:+.2e}, first failure {:+.2e}; \
         closed-form lattice σ_t,x {:.4} R_n/(dt)",
        mean * d * t / rn,
        100.0 * cov,
        mean_first * d * t / rn,
        100.0 * cov_first,
        sigma(slow.peak) / peaks[0] - 1.0,
        sigma(slow.first_break.0) / firsts[0] - 1.0,
        sigma(fine.peak) / peaks[0] - 1.0,
        sigma(fine.first_break.0) / firsts[0] - 1.0,
        2.0 * 3f64.sqrt() * 1.25 / 3.25
    );
    let rows = [
        ("centre_stress", 0.1, worst_elastic),
        ("KE/strain", 0.01, worst_ke),
        ("rate,peak", 0.02, rate),
        ("rate,first_failure", 0.02, rate_first),
        ("scaling,peak", 0.05, scale),
        ("scaling,first_failure", 0.05, scale_first),
    ];
    for (name, tol, value) in rows {
        oracle::report_row(
            "DEM-STR",
            &format!("dem_str_brazilian_disc:{name}"),
            format!("{tol:.0e}"),
            format!("{value:.2e}"),
            value <= tol,
        );
    }
    let failed: Vec<String> = rows
        .iter()
        .filter(|r| r.2 > r.1)
        .map(|r| format!("{} = {:.3e} > {:.0e}", r.0, r.2, r.1))
        .collect();
    assert!(
        failed.is_empty(),
        "Brazilian disc oracles not met: {failed:?}"
    );
}
