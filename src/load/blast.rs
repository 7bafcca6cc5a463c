//! Blast load model: from a charge (TNT-equivalent mass, position, free-air or hemispherical
//! surface burst) to the blast parameters at a point (Kingery–Bulmash 1984 fits as coded in
//! CONWEP, docs/verification.md §4.2), to the pressure on a face (angle-of-incidence blending,
//! §4.5) and to a Friedlander pulse with those peak, impulse and duration (§4.1).
//!
//! Scaled distance Z = R/W^{1/3} (m/kg^{1/3}). The polynomials are in the imperial base of
//! the report: `U = K0 + K1 log10(Z_ft)`, `log10(Y) = Σ C_i U^i`. Sources:
//! - P_so, P_r, i_r, i_s, t_a, free air and surface: the CONWEP coefficients of
//!   Randers-Pehrson & Bannister (1997, ARL-TR-1310) listed in docs/verification.md §4.2, checked
//!   here against Rankine–Hugoniot and (surface burst) against Swisdak (1994), see
//!   `tests/blast_model.rs`.
//! - Positive-phase duration t_d, free air: the three K-B (CONWEP) duration fits for
//!   Z ≥ 0.37 ft/lb^{1/3} (0.147 m/kg^{1/3}); one public transcription carries a sign error
//!   in C5 of the middle range, which the continuity of the fit at 2.24 ft/lb^{1/3} settles
//!   (the sign used here joins the neighbouring ranges within 1 %; the other is 8 % off).
//! - t_d, surface burst: Swisdak (1994), 0.2–40 m/kg^{1/3}.
//!
//! Below the duration fits' range (close-in) the pulse is the triangle of duration 2I/p, as
//! CONWEP's near-field logic does (§4.4). The reflected pulse takes the incident duration and
//! the decay fitted to the reflected impulse (CONWEP / LS-DYNA *LOAD_BLAST).
//!
//! A scaled distance outside the fits' validity is an error ([`RangePolicy::Error`]) or is
//! clamped to the nearest limit with a warning returned to the caller
//! ([`RangePolicy::Clamp`]); the fits are never extrapolated.

use super::History;
use nalgebra::Vector3;
use serde::{Deserialize, Serialize};

/// m/kg^{1/3} → ft/lb^{1/3}.
pub const M_TO_FT_SCALED: f64 = 2.520_722_4;
/// psi → Pa.
const PSI: f64 = 6_894.757_29;
/// Scaled time ms/lb^{1/3} → s/kg^{1/3}.
const TIME: f64 = 1.3015e-3;
/// Scaled impulse psi·ms/lb^{1/3} → Pa·s/kg^{1/3}.
const IMPULSE: f64 = 8.973_90;
/// Ambient pressure for the Rankine–Hugoniot check (Pa).
pub const P_AMBIENT: f64 = 101_325.0;

/// Kind of burst.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Burst {
    /// Spherical free-air burst.
    FreeAir,
    /// Hemispherical surface burst (charge on the ground).
    Surface,
}

/// What to do with a scaled distance outside the fits.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum RangePolicy {
    /// Refuse it.
    Error,
    /// Clamp to the nearest valid Z and report a warning.
    Clamp,
}

/// A K-B polynomial: U = k0 + k1 log10(Z_ft), log10 Y = Σ c_i U^i.
struct Fit {
    k: (f64, f64),
    c: &'static [f64],
}

impl Fit {
    fn eval(&self, z_ft: f64) -> f64 {
        let u = self.k.0 + self.k.1 * z_ft.log10();
        let mut s = 0.0;
        for c in self.c.iter().rev() {
            s = s * u + c;
        }
        10f64.powf(s)
    }
}

const FA_PSO: Fit = Fit {
    k: (-0.756579301809, 1.35034249993),
    c: &[
        1.77284970457,
        -1.69012801396,
        0.00804973591951,
        0.336743114941,
        -0.00516226351334,
        -0.0809228619888,
        -0.00478507266747,
        0.00793030472242,
        0.0007684469735,
    ],
};
const FA_PR: Fit = Fit {
    k: (-0.756579301809, 1.35034249993),
    c: &[
        2.39106134946,
        -2.21400538997,
        0.035119031446,
        0.657599992109,
        0.0141818951887,
        -0.243076636231,
        -0.0158699803158,
        0.0492741184234,
        0.00227639644004,
        -0.00397126276058,
    ],
};
const FA_IR: Fit = Fit {
    k: (-0.757659920369, 1.37882996018),
    c: &[
        1.60579280091,
        -0.903118886091,
        0.101771877942,
        -0.0242139751146,
    ],
};
const FA_IS_NEAR: Fit = Fit {
    k: (1.04504877747, 3.24299066475),
    c: &[
        1.43534136453,
        -0.443749377691,
        0.168825414684,
        0.0348138030308,
        -0.010435192824,
    ],
};
const FA_IS_FAR: Fit = Fit {
    k: (-2.67912519532, 2.30629231803),
    c: &[
        0.599008468099,
        -0.40463292088,
        -0.0142721946082,
        0.00912366316617,
        -0.0006750681404,
        -0.00800863718901,
        0.00314819515931,
        0.00152044783382,
        -0.0007470265899,
    ],
};
const FA_TA: Fit = Fit {
    k: (-0.80501734056, 1.37407043777),
    c: &[
        -0.0423733936826,
        1.36456871214,
        -0.0570035692784,
        -0.182832224796,
        0.0118851436014,
        0.0432648687627,
        -0.0007997367834,
        -0.00436073555033,
    ],
};
const FA_TD1: Fit = Fit {
    k: (0.209440059933, 5.11588554305),
    c: &[
        -0.801052722864,
        0.164953518069,
        0.127788499497,
        0.00291430135946,
        0.00187957449227,
        0.0173413962543,
        0.00269739758043,
        -0.00361976502798,
        -0.00100926577934,
    ],
};
const FA_TD2: Fit = Fit {
    k: (-5.06778493835, 9.2996288611),
    c: &[
        0.115874238335,
        -0.0297944268969,
        0.0306329542941,
        0.0183405574074,
        -0.0173964666286,
        -0.00106321963576,
        0.0056206003128,
        0.0001618217499,
        -0.0006860188944,
    ],
};
const FA_TD3: Fit = Fit {
    k: (-4.39590134126, 3.1524725364),
    c: &[
        0.50659210403,
        0.0967031995552,
        -0.00801302059667,
        0.00482705779732,
        0.00187587272287,
        -0.00246738509321,
        -0.000841116668,
        0.0006193291052,
    ],
};

const SU_PSO: Fit = Fit {
    k: (-0.756579301809, 1.35034249993),
    c: &[
        1.9422502013,
        -1.6958988741,
        -0.154159376846,
        0.514060730593,
        0.0988534365274,
        -0.293912623038,
        -0.0268112345019,
        0.109097496421,
        0.00162846756311,
        -0.0214631030242,
        0.0001456723382,
        0.00167847752266,
    ],
};
const SU_PR: Fit = Fit {
    k: (-0.789312405513, 1.36637719229),
    c: &[
        2.56431321138,
        -2.21030870597,
        -0.218536586295,
        0.895319589372,
        0.24989009775,
        -0.569249436807,
        -0.11791682383,
        0.224131161411,
        0.0245620259375,
        -0.0455116002694,
        -0.00190930738887,
        0.00361471193389,
    ],
};
const SU_IR: Fit = Fit {
    k: (-0.781951689212, 1.33422049854),
    c: &[
        1.75291677799,
        -0.949516092853,
        0.112136118689,
        -0.0250659183287,
    ],
};
const SU_IS_NEAR: Fit = Fit {
    k: (0.832468843425, 3.0760329666),
    c: &[
        1.57159240621,
        -0.502992763686,
        0.171335645235,
        0.0450176963051,
        -0.0118964626402,
    ],
};
const SU_IS_FAR: Fit = Fit {
    k: (-2.91358616806, 2.40697745406),
    c: &[
        0.719852655584,
        -0.384519026965,
        -0.0280816706301,
        0.00595798753822,
        0.014544526107,
        -0.00663289334734,
        -0.00284189327204,
        0.0013644816227,
    ],
};
const SU_TA: Fit = Fit {
    k: (-0.755684472698, 1.37784223635),
    c: &[
        -0.173607601251,
        1.35706496258,
        0.052492798645,
        -0.196563954086,
        -0.0601770052288,
        0.0696360270891,
        0.0215297490092,
        -0.0161658930785,
        -0.00232531970294,
        0.00147752067524,
    ],
};

/// Swisdak (1994) form: Y = exp(Σ a_i (ln Z)^i), Z in m/kg^{1/3}.
fn swisdak(a: &[f64], z: f64) -> f64 {
    let l = z.ln();
    let mut s = 0.0;
    for c in a.iter().rev() {
        s = s * l + c;
    }
    s.exp()
}

/// Surface-burst positive-phase duration (ms/kg^{1/3}), Swisdak (1994), 0.2–40 m/kg^{1/3}.
fn surface_duration_ms(z: f64) -> f64 {
    if z <= 1.02 {
        swisdak(&[0.5426, 3.2299, -1.5931, -5.9667, -4.0815, -0.9149], z)
    } else if z <= 2.8 {
        swisdak(&[0.5440, 2.7082, -9.7354, 14.3425, -9.7791, 2.8535], z)
    } else {
        swisdak(&[-2.4608, 7.1639, -5.6215, 2.2711, -0.44994, 0.03486], z)
    }
}

/// Valid scaled distances (m/kg^{1/3}) of the pressure, impulse and arrival fits, in the
/// metric form UFC 3-340-02 states them (docs/verification.md §4.2; 0.134–100 and 0.17–100
/// ft/lb^{1/3} rounded).
pub fn z_range(burst: Burst) -> (f64, f64) {
    match burst {
        Burst::FreeAir => (0.0531, 40.0),
        Burst::Surface => (0.0674, 40.0),
    }
}

/// Smallest scaled distance (m/kg^{1/3}) at which the duration fit holds; below it the pulse
/// is the triangle of duration 2I/p.
pub fn z_duration_min(burst: Burst) -> f64 {
    match burst {
        Burst::FreeAir => 0.37 / M_TO_FT_SCALED,
        Burst::Surface => 0.2,
    }
}

/// Blast parameters at one scaled distance, for a charge of mass W (SI units).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct Blast {
    /// Scaled distance used (m/kg^{1/3}), after clamping.
    pub z: f64,
    /// Peak incident (side-on) overpressure P_so (Pa).
    pub p_so: f64,
    /// Peak normally reflected pressure P_r (Pa).
    pub p_r: f64,
    /// Incident impulse i_s (Pa·s).
    pub i_s: f64,
    /// Reflected impulse i_r (Pa·s).
    pub i_r: f64,
    /// Arrival time t_a (s).
    pub t_a: f64,
    /// Positive-phase duration t_d (s); None below the fits' range (close-in).
    pub t_d: Option<f64>,
}

/// Kingery–Bulmash parameters of a charge of `w` kg TNT at `r` m. Returns the parameters and
/// a warning if Z was clamped.
pub fn kingery_bulmash(
    burst: Burst,
    w: f64,
    r: f64,
    policy: RangePolicy,
) -> Result<(Blast, Option<String>), String> {
    if !(w.is_finite() && w > 0.0) {
        return Err(format!(
            "charge mass must be finite and > 0 kg TNT, got {w}"
        ));
    }
    if !(r.is_finite() && r >= 0.0) {
        return Err(format!("distance must be finite and ≥ 0 m, got {r}"));
    }
    let cube = w.cbrt();
    let z0 = r / cube;
    let (lo, hi) = z_range(burst);
    let mut warning = None;
    let z = if z0 < lo || z0 > hi {
        let what = format!(
            "scaled distance Z = {z0:.4} m/kg^1/3 (R = {r:.4} m, W = {w} kg) is outside the Kingery-Bulmash {} range [{lo:.4}, {hi:.2}]",
            match burst {
                Burst::FreeAir => "free-air",
                Burst::Surface => "surface-burst",
            }
        );
        match policy {
            RangePolicy::Error => return Err(what),
            RangePolicy::Clamp => {
                let zc = z0.clamp(lo, hi);
                warning = Some(format!("{what}: clamped to {zc:.4}"));
                zc
            }
        }
    } else {
        z0
    };
    let zf = z * M_TO_FT_SCALED;
    let lz = zf.log10();
    let (pso, pr, ir, is, ta) = match burst {
        Burst::FreeAir => (
            FA_PSO.eval(zf),
            FA_PR.eval(zf),
            FA_IR.eval(zf),
            // The range split of the fit at Z = 2 ft/lb^{1/3} (log10 2).
            if lz < std::f64::consts::LOG10_2 {
                FA_IS_NEAR.eval(zf)
            } else {
                FA_IS_FAR.eval(zf)
            },
            FA_TA.eval(zf),
        ),
        Burst::Surface => (
            SU_PSO.eval(zf),
            SU_PR.eval(zf),
            SU_IR.eval(zf),
            if lz < 0.382017 {
                SU_IS_NEAR.eval(zf)
            } else {
                SU_IS_FAR.eval(zf)
            },
            SU_TA.eval(zf),
        ),
    };
    let t_d = if z < z_duration_min(burst) {
        None
    } else {
        Some(match burst {
            Burst::FreeAir => {
                let f = if zf <= 2.24 {
                    &FA_TD1
                } else if zf <= 5.75 {
                    &FA_TD2
                } else {
                    &FA_TD3
                };
                f.eval(zf) * TIME * cube
            }
            Burst::Surface => surface_duration_ms(z) * 1e-3 * cube,
        })
    };
    Ok((
        Blast {
            z,
            p_so: pso * PSI,
            p_r: pr * PSI,
            i_s: is * IMPULSE * cube,
            i_r: ir * IMPULSE * cube,
            t_a: ta * TIME * cube,
            t_d,
        },
        warning,
    ))
}

/// Rankine–Hugoniot normal reflection of a shock of overpressure `p_so` in air (γ = 1.4) at
/// ambient pressure `p0`: P_r = 2 P_so (7 p0 + 4 P_so)/(7 p0 + P_so).
pub fn rankine_hugoniot_reflection(p_so: f64, p0: f64) -> f64 {
    2.0 * p_so * (7.0 * p0 + 4.0 * p_so) / (7.0 * p0 + p_so)
}

/// CONWEP angle-of-incidence blending (docs/verification.md §4.5):
/// `Y = Y_s (1 + c − 2c²) + Y_r c²` for c = cos θ > 0, `Y_s` otherwise; the same for
/// pressure and impulse.
pub fn blend(side_on: f64, reflected: f64, cos_theta: f64) -> f64 {
    if cos_theta > 0.0 {
        let c = cos_theta.min(1.0);
        side_on * (1.0 + c - 2.0 * c * c) + reflected * c * c
    } else {
        side_on
    }
}

/// A charge.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct Charge {
    /// TNT-equivalent mass (kg).
    pub mass: f64,
    /// Centre (m); z = 0 in 2D scenes.
    pub position: Vector3<f64>,
    /// Free air or surface burst.
    pub burst: Burst,
}

/// The pressure history on a face with centroid `centre` and unit outward normal `normal`:
/// K-B at the distance from the charge, blended by the angle between the normal and the
/// direction to the charge, as a Friedlander pulse (triangle where none fits). Returns the
/// history, the blast parameters and a warning if Z was clamped.
pub fn face_history(
    charge: &Charge,
    centre: &Vector3<f64>,
    normal: &Vector3<f64>,
    policy: RangePolicy,
) -> Result<(History, Blast, Option<String>), String> {
    let d = charge.position - centre;
    let r = d.norm();
    let (b, warn) = kingery_bulmash(charge.burst, charge.mass, r, policy)?;
    let cos = if r > 0.0 { normal.dot(&d) / r } else { 1.0 };
    let p = blend(b.p_so, b.p_r, cos);
    let i = blend(b.i_s, b.i_r, cos);
    let h = match b.t_d {
        Some(td) => History::from_peak_impulse(p, i, td, b.t_a),
        None => History::Triangle {
            peak: p,
            duration: 2.0 * i / p,
            arrival: b.t_a,
            rise: 0.0,
        },
    };
    Ok((h, b, warn))
}
