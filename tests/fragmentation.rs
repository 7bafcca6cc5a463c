//! Oracles: VAL-FRAG (trend and order of magnitude only, docs/verification.md §5.2).
//!
//! §5.2 compares fragment sizes with the energy-balance / cohesive scalings (Grady 1982; Zhou,
//! Molinari & Ramesh 2006, "ZMR": s/s0 = 4.5/(1 + 4.5 (ε̇/ε̇0)^{2/3}), s0 = E G_c/σ_c²,
//! ε̇0 = c σ_c³/(E² G_c)), with the tolerance "trend & order of magnitude; above resolution
//! cut-off". The project's bonds are brittle: a bond of stiffness k and strength R_n stores
//! G_c A = R_n²/(2k) when it breaks, and for a chain (E = k d/A, σ_c = R_n/A, c = d√(k/m))
//! that gives s0 = d/2 and ε̇0 = 2 c ε_f/d with ε_f = R_n/(k d): ZMR's size is at most
//! 4.5 s0 = 2.25 d at any rate. So for this bond model the theory's fragments are always below
//! §5.2's resolution cut-off (5–10 particle diameters) — sizes cannot be *validated*, and the
//! box/wall scenes' fragments (cm particles, ε̇ ≳ 1e3 s⁻¹, Grady sizes of a few mm) are
//! resolution-limited too (§5.2's "implication"). What can be checked is the trend and the
//! order of magnitude on the 1D expanding chain, the setting of ZMR's fit: a chain of 2000
//! particles (k = m = d = 1) with the uniform expansion v = ε̇(x − x_c) and bond strengths
//! uniform in [0.5, 1.5] R̄ (flaws), run until every bond that will break has broken; the
//! pieces are the project's `metrics::pieces`, the mean size is particles per piece with the
//! two end pieces left out. Oracles, for ε̇/ε̇0 = 0.01, 0.03, 0.1, 0.3 (above 0.3 ε̇0 every bond
//! breaks, s = d):
//! * trend: the mean size decreases strictly with the rate;
//! * order of magnitude: within a factor √10 of ZMR with σ_c = R̄/A, G_c = R̄²/(2kA).
//!
//! Measured: 1.7–2.1 × ZMR (the chain's pieces are larger than the cohesive fit's: a brittle
//! bond dissipates nothing, its energy goes into the pieces' vibration); ≈ 4 s of CPU.

use demfem::dem::packing::BondSpec;
use demfem::dem::{ContactMaterial, Dem};
use demfem::metrics;
use nalgebra::Vector3;
#[path = "common/oracle.rs"]
mod oracle;

/// xorshift64*.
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

/// Mean fragment length (particles per piece, the two end pieces left out) of a chain of `n`
/// particles (k = m = d = 1) stretched at the uniform rate `rate`, bond strengths uniform in
/// [0.5, 1.5]·`rn`.
fn expand(n: usize, rn: f64, rate: f64, seed: u64) -> (f64, usize) {
    let mut dem = Dem::new(3);
    dem.materials.push(ContactMaterial {
        friction: 0.0,
        damping_ratio: 0.0,
    });
    let xc = 0.5 * (n - 1) as f64;
    for i in 0..n {
        let k = dem.add_particle(Vector3::new(i as f64, 0.0, 0.0), 0.5, 1.0, 1.0, 0.0, 0, 0);
        dem.v[k] = Vector3::new(rate * (i as f64 - xc), 0.0, 0.0);
    }
    let spec = BondSpec {
        kn: 1.0,
        ks: 0.0,
        damping_ratio: 0.0,
        friction: 0.0,
        rn,
        rt: f64::INFINITY,
    };
    assert_eq!(dem.bond_body(0, 1e-6, spec), n - 1);
    let mut rng = Rng(seed | 1);
    for b in dem.bonds.iter_mut() {
        b.rn = rn * (0.5 + rng.uniform());
    }
    dem.skin = 0.05;
    dem.rebuild();
    let dt = 0.5 * dem.gershgorin_dt();
    let t_end = 4.0 * 1.5 * rn / rate + 200.0;
    let (mut t, mut dt_prev) = (0.0, 0.0);
    while t < t_end {
        dem.maybe_rebuild(false);
        let r = dem.forces(dt_prev, false);
        dem.apply_breaks(&r.breaks, dt);
        dem.update(dt_prev, dt);
        dt_prev = dt;
        t += dt;
    }
    let pieces = metrics::pieces(&dem, None);
    let inner = &pieces[1..pieces.len() - 1];
    let parts: usize = inner.iter().map(|p| p.particles).sum();
    (parts as f64 / inner.len() as f64, pieces.len())
}

#[test]
fn val_frag_expanding_chain_trend() {
    let rn = 1e-3;
    let rate0 = 2.0 * rn; // ε̇0 = 2cε_f/d, c = d = k = 1
    let s0 = 0.5; // E G_c/σ_c² = d/2
    let mut sizes = Vec::new();
    let mut worst: f64 = 1.0;
    for f in [0.01, 0.03, 0.1, 0.3] {
        let (s, np) = expand(2000, rn, f * rate0, 7);
        let zmr = s0 * 4.5 / (1.0 + 4.5 * f64::powf(f, 2.0 / 3.0));
        let ratio = s / zmr;
        worst = if (ratio.ln()).abs() > worst.ln().abs() {
            ratio
        } else {
            worst
        };
        println!(
            "VAL-FRAG expanding chain, ε̇ = {f} ε̇0: mean size {s:.2} d ({np} pieces), ZMR {zmr:.2} d, ratio {ratio:.2}"
        );
        sizes.push(s);
    }
    let decreasing = sizes.windows(2).all(|w| w[1] < w[0]);
    oracle::report(
        "VAL-FRAG",
        "val_frag_expanding_chain_trend:size/ZMR",
        "1/√10..√10",
        format!("{worst:.2}"),
    );
    oracle::report(
        "VAL-FRAG",
        "val_frag_expanding_chain_trend:trend",
        "decreasing",
        format!("{decreasing}"),
    );
    assert!(
        decreasing,
        "fragment size decreases with the strain rate: {sizes:?}"
    );
    assert!(
        worst.ln().abs() <= 0.5 * 10f64.ln(),
        "within an order of magnitude of ZMR"
    );
}
