//! Lattice relations: the bond and contact stiffnesses k_n, k_T that give a regular packing the
//! material's elastic constants, and the bond strengths that make the perfect lattice fail at
//! the material's tensile and shear strength (docs/verification.md §2.4, §2.6).
//!
//! 2D (hexagonal packing, thickness t): the lattice has the Lamé constants
//! λ = √3(k_n − k_T)/(4t), μ = √3(k_n + k_T)/(4t); matched to the in-plane constants of the
//! material (plane strain: λ, μ; plane stress: λ* = 2λμ/(λ+2μ), μ), i.e.
//! k_n = 2t(λ+μ)/√3, k_T = 2t(μ−λ)/√3 (plane stress gives k_n = Et/(√3(1−ν)),
//! k_T = k_n(1−3ν)/(1+ν)). Needs λ ≤ μ: ν ≤ 1/3 (plane stress) or ν ≤ 1/4 (plane strain).
//!
//! 3D (FCC packing, spacing d): the isotropic (Voigt) average of the cubic FCC tensor equals the
//! random-packing Voigt estimate, so k_T/k_n = (1 − 4ν)/(1 + ν), k_n = dE/(2√2(1 − 2ν)) give
//! the material's bulk modulus exactly and its shear modulus on average (FCC is cubic:
//! C11 = √2(k_n+k_T)/d, C12 = (k_n−k_T)/(√2 d), C44 = (k_n+k_T)/(√2 d)). Needs ν ≤ 1/4.

use nalgebra::{Matrix3, Vector3};

/// Bond/contact stiffnesses (N/m).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Stiffness {
    /// Normal k_n.
    pub kn: f64,
    /// Tangential k_T.
    pub ks: f64,
}

/// Hexagonal-lattice stiffness for in-plane Lamé constants (`lambda`, `mu`) and thickness `t`.
pub fn hex_2d(lambda: f64, mu: f64, t: f64) -> Result<Stiffness, String> {
    let s3 = 3f64.sqrt();
    let ks = 2.0 * t * (mu - lambda) / s3;
    if ks < -1e-12 * mu.abs() * t {
        return Err(format!(
            "a hexagonal packing cannot have this Poisson ratio: it needs λ ≤ μ in the plane \
             (ν ≤ 1/3 in plane stress, ν ≤ 1/4 in plane strain); here λ = {lambda:.4e} Pa > μ = {mu:.4e} Pa"
        ));
    }
    Ok(Stiffness {
        kn: 2.0 * t * (lambda + mu) / s3,
        ks: ks.max(0.0),
    })
}

/// FCC-lattice stiffness for Young's modulus `young`, Poisson ratio `poisson` and particle
/// spacing `d` = 2r.
pub fn fcc_3d(young: f64, poisson: f64, d: f64) -> Result<Stiffness, String> {
    if poisson > 0.25 + 1e-12 {
        return Err(format!(
            "a bonded sphere packing with central and shear springs needs ν ≤ 1/4, got ν = {poisson}"
        ));
    }
    let kn = d * young / (2.0 * 2f64.sqrt() * (1.0 - 2.0 * poisson));
    Ok(Stiffness {
        kn,
        ks: (kn * (1.0 - 4.0 * poisson) / (1.0 + poisson)).max(0.0),
    })
}

/// Unit bond directions of the lattice (one per bond pair, ± counted once).
pub fn directions(dim: usize) -> Vec<Vector3<f64>> {
    if dim == 2 {
        (0..3)
            .map(|k| {
                let a = k as f64 * std::f64::consts::PI / 3.0;
                Vector3::new(a.cos(), a.sin(), 0.0)
            })
            .collect()
    } else {
        let s = 1.0 / 2f64.sqrt();
        vec![
            Vector3::new(s, s, 0.0),
            Vector3::new(s, -s, 0.0),
            Vector3::new(s, 0.0, s),
            Vector3::new(s, 0.0, -s),
            Vector3::new(0.0, s, s),
            Vector3::new(0.0, s, -s),
        ]
    }
}

/// Strain under a unit uniaxial stress σ_xx = 1 Pa for (in-plane in 2D) Lamé constants.
fn uniaxial_strain(dim: usize, lambda: f64, mu: f64) -> Matrix3<f64> {
    let mut e = Matrix3::zeros();
    if dim == 2 {
        let den = 4.0 * mu * (lambda + mu);
        e[(0, 0)] = (lambda + 2.0 * mu) / den;
        e[(1, 1)] = -lambda / den;
    } else {
        let young = mu * (3.0 * lambda + 2.0 * mu) / (lambda + mu);
        let nu = lambda / (2.0 * (lambda + mu));
        e[(0, 0)] = 1.0 / young;
        e[(1, 1)] = -nu / young;
        e[(2, 2)] = -nu / young;
    }
    e
}

/// Bond strengths (R_n, R_T) in N such that the perfect lattice, strained affinely, loses its
/// first bond at a uniaxial stress `tensile` (along x, a bond direction in 2D) or a pure shear
/// stress `shear` (in the x–y plane). `lambda`, `mu` are the in-plane (2D) or 3D Lamé constants
/// the lattice was matched to, `d` the spacing.
pub fn strengths(
    dim: usize,
    lambda: f64,
    mu: f64,
    k: Stiffness,
    d: f64,
    tensile: f64,
    shear: f64,
) -> (f64, f64) {
    let dirs = directions(dim);
    let et = uniaxial_strain(dim, lambda, mu);
    let mut es = Matrix3::zeros();
    es[(0, 1)] = 0.5 / mu;
    es[(1, 0)] = 0.5 / mu;
    let fnmax = dirs
        .iter()
        .map(|n| k.kn * d * n.dot(&(et * n)))
        .fold(0.0, f64::max);
    let ftmax = dirs
        .iter()
        .map(|n| {
            let en = es * n;
            k.ks * d * (en - n.dot(&en) * n).norm()
        })
        .fold(0.0, f64::max);
    let rn = if fnmax > 0.0 {
        tensile * fnmax
    } else {
        f64::INFINITY
    };
    let rt = if ftmax > 0.0 {
        shear * ftmax
    } else {
        f64::INFINITY
    };
    (rn, rt)
}
