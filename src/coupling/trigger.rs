//! The conversion trigger of adaptive elements: which centroid stress measure, against which
//! strength, queues an element for conversion (`solver.trigger`, fired at
//! `solver.switch_ratio` × the criterion's strength).
//!
//! Stresses are tension-positive, σ₁ ≥ σ₂ ≥ σ₃ the principal values of the full 3×3 centroid
//! stress (σ_zz of plane strain counts). Each criterion is a *ratio* r(σ) that equals 1 on the
//! failure surface; an element is queued when r ≥ `switch_ratio`:
//! - `tresca` (default, the paper's): r = (σ₁ − σ₃)/σ_f, σ_f = `tresca_strength`.
//! - `rankine`: r = σ₁/σ_t, σ_t = `tensile_strength` (compression never fires).
//! - `mohr_coulomb`: the Mohr–Coulomb surface (σ₁ − σ₃) + (σ₁ + σ₃) sin φ = 2c cos φ with the
//!   cohesion c = σ_f/2 (so φ = 0 is Tresca exactly), φ = `friction_angle`, and a tension
//!   cut-off σ₁ = σ_t: r = max[((σ₁ − σ₃) + (σ₁ + σ₃) sin φ)/(σ_f cos φ), σ₁/σ_t]. In uniaxial
//!   compression −q it fires at q = ratio·σ_f cos φ/(1 − sin φ) (= ratio·2c cos φ/(1 − sin φ),
//!   the uniaxial compressive strength), in uniaxial tension p at
//!   min(ratio·σ_f cos φ/(1 + sin φ), ratio·σ_t).
//!
//! Each criterion has a cheap upper bound from σ_m = tr σ/3 and √J₂ (no eigenvalues), so that
//! elements far below the threshold skip the principal values.

use serde::{Deserialize, Serialize};

/// `solver.trigger`.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Criterion {
    /// Tresca stress σ₁ − σ₃ against `tresca_strength` (ductile, shear-dominated failure).
    #[default]
    Tresca,
    /// Largest principal stress σ₁ against `tensile_strength` (brittle, tension-dominated).
    Rankine,
    /// Mohr–Coulomb with `friction_angle` and cohesion `tresca_strength`/2, tension cut-off at
    /// `tensile_strength` (pressure-dependent, e.g. concrete in compression–shear).
    MohrCoulomb,
}

impl Criterion {
    /// The scene value (`solver.trigger`).
    pub fn name(self) -> &'static str {
        match self {
            Criterion::Tresca => "tresca",
            Criterion::Rankine => "rankine",
            Criterion::MohrCoulomb => "mohr_coulomb",
        }
    }

    /// Every criterion, in the order of [`Criterion::code`].
    pub const ALL: [Criterion; 3] = [
        Criterion::Tresca,
        Criterion::Rankine,
        Criterion::MohrCoulomb,
    ];

    /// The code of the FMU parameter `solver.trigger`: 0 tresca, 1 rankine, 2 mohr_coulomb.
    pub fn code(self) -> u64 {
        Criterion::ALL.iter().position(|&c| c == self).unwrap() as u64
    }

    /// The criterion of a code, None for an unknown one.
    pub fn from_code(n: u64) -> Option<Criterion> {
        usize::try_from(n)
            .ok()
            .and_then(|i| Criterion::ALL.get(i).copied())
    }
}

/// The trigger of a world: criterion and the per-material strengths it needs beyond the Tresca
/// strength (which the world keeps in `tresca_strength`).
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct Trigger {
    /// The criterion.
    pub criterion: Criterion,
    /// Tensile strength σ_t per material (Pa; ∞ where the material sets none).
    pub tensile: Vec<f64>,
    /// (sin φ, cos φ) of the friction angle per material ((0, 1) where the material sets none).
    pub friction: Vec<(f64, f64)>,
}

impl Trigger {
    /// The trigger a scene asks for (after validation).
    pub fn of_scene(scene: &crate::scene::Scene) -> Trigger {
        Trigger {
            criterion: scene.solver.trigger,
            tensile: scene
                .materials
                .iter()
                .map(|m| m.tensile_strength.unwrap_or(f64::INFINITY))
                .collect(),
            friction: scene
                .materials
                .iter()
                .map(|m| {
                    let phi = m.friction_angle.unwrap_or(0.0).to_radians();
                    (phi.sin(), phi.cos())
                })
                .collect(),
        }
    }

    /// r(σ) of the criterion for an element of material `mat` (tresca strength `sf`), or None
    /// when the cheap bound already shows r < `ratio`.
    pub fn ratio(
        &self,
        s: &nalgebra::Matrix3<f64>,
        mat: usize,
        sf: f64,
        ratio: f64,
    ) -> Option<f64> {
        use crate::fem::{mean_and_sqrt_j2, principal_extremes, tresca, tresca_upper};
        match self.criterion {
            Criterion::Tresca => {
                // 2√J₂ bounds the Tresca stress (with a round-off allowance for pure shear).
                if tresca_upper(s) * (1.0 + 1e-12) < ratio * sf {
                    return None;
                }
                Some(tresca(s) / sf)
            }
            Criterion::Rankine => {
                let st = self.tensile.get(mat).copied().unwrap_or(f64::INFINITY);
                // σ₁ ≤ σ_m + (2/√3)√J₂.
                let (m, j) = mean_and_sqrt_j2(s);
                let up = m + 2.0 / 3f64.sqrt() * j;
                if up + 1e-12 * (m.abs() + j) < ratio * st {
                    return None;
                }
                Some(principal_extremes(s).1 / st)
            }
            Criterion::MohrCoulomb => {
                let st = self.tensile.get(mat).copied().unwrap_or(f64::INFINITY);
                let (sn, cs) = self.friction.get(mat).copied().unwrap_or((0.0, 1.0));
                // (σ₁ − σ₃) ≤ 2√J₂ and σ₁ + σ₃ = 2σ_m − s₂ ≤ 2σ_m + √(J₂/3): bounds of both
                // branches (the cut-off as in `rankine`).
                let (m, j) = mean_and_sqrt_j2(s);
                let up_mc = (2.0 * j + (2.0 * m + j / 3f64.sqrt()) * sn) / (sf * cs);
                let up_t = (m + 2.0 / 3f64.sqrt() * j) / st;
                let tol = 1e-12 * (m.abs() + j) / (sf * cs).min(st);
                if up_mc.max(up_t) + tol < ratio {
                    return None;
                }
                let (lo, hi) = principal_extremes(s);
                Some((((hi - lo) + (hi + lo) * sn) / (sf * cs)).max(hi / st))
            }
        }
    }
}
