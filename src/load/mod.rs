//! Loads: pressure histories and the load zones they act on. A zone's pressure comes either
//! from its standalone history (CLI runs) or from a held input value (the FMU's
//! `load.<zone>.pressure`). Each subcycle applies the step average of the pressure over
//! [t − Δt₋/2, t + Δt₊/2], so the impulse delivered by central differences is exact
//! (docs/verification.md §4.5).

use serde::{Deserialize, Serialize};

pub mod blast;
pub mod field;

/// A pressure history p(t) in Pa, t in s from the start of the run.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case", deny_unknown_fields)]
pub enum History {
    /// Friedlander pulse p(t) = p_s (1 − τ/t_d) exp(−b τ/t_d), τ = t − t_a ∈ [0, t_d].
    Friedlander {
        /// Peak pressure p_s (Pa).
        peak: f64,
        /// Positive-phase duration t_d (s).
        duration: f64,
        /// Decay coefficient b (dimensionless, ≥ 0; 0 gives a triangle).
        decay: f64,
        /// Arrival time t_a (s).
        #[serde(default)]
        arrival: f64,
    },
    /// Triangle: jump to `peak` at `arrival`, linear decay to zero over `duration`.
    Triangle {
        /// Peak pressure (Pa).
        peak: f64,
        /// Decay duration (s).
        duration: f64,
        /// Arrival time (s).
        #[serde(default)]
        arrival: f64,
        /// Rise time (s) from 0 to the peak before the decay; 0 for a sharp front.
        #[serde(default)]
        rise: f64,
    },
    /// Constant pressure from `arrival` on (a step load).
    Step {
        /// Pressure (Pa).
        value: f64,
        /// Start time (s).
        #[serde(default)]
        arrival: f64,
    },
    /// Smooth cos-bell pulse p = value·½(1 − cos(2πτ/width)), τ ∈ [0, width].
    CosBell {
        /// Peak pressure (Pa).
        peak: f64,
        /// Pulse width (s).
        width: f64,
        /// Start time (s).
        #[serde(default)]
        arrival: f64,
    },
    /// Piecewise-linear table of `[t, p]` points, zero before the first and after the last.
    Table {
        /// Points `[time (s), pressure (Pa)]`, time strictly increasing.
        points: Vec<[f64; 2]>,
    },
}

/// Impulse factor of the Friedlander pulse: I/(p_s t_d) = (b − 1 + e^{−b})/b²
/// (docs/verification.md §4.1), decreasing from ½ (b = 0, the triangle) towards 1/b.
pub fn friedlander_impulse_factor(b: f64) -> f64 {
    if b.abs() < 0.5 {
        // Σ (−b)^k/(k + 2)! = 1/2 − b/6 + b²/24 − …: 24 terms are exact to f64 here (the
        // closed form loses ε/b² to cancellation, 1e-8 at b = 1e-4).
        let (mut term, mut sum) = (0.5, 0.0);
        for k in 0..24 {
            sum += term;
            term *= -b / (k as f64 + 3.0);
        }
        sum
    } else {
        (b + (-b).exp_m1()) / (b * b)
    }
}

/// d/db of [`friedlander_impulse_factor`].
fn friedlander_impulse_factor_slope(b: f64) -> f64 {
    if b.abs() < 0.5 {
        // Σ_{k≥1} k (−1)^k b^{k−1}/(k + 2)!.
        let (mut pow, mut fact, mut sum) = (1.0, 6.0, 0.0);
        for k in 1..25 {
            let sign = if k % 2 == 1 { -1.0 } else { 1.0 };
            sum += sign * k as f64 * pow / fact;
            pow *= b;
            fact *= k as f64 + 3.0;
        }
        sum
    } else {
        (g1(b) - 2.0 * friedlander_impulse_factor(b)) / b
    }
}

/// (1 − e^{−x})/x, stable for small x.
fn g1(x: f64) -> f64 {
    if x == 0.0 {
        1.0
    } else {
        -(-x).exp_m1() / x
    }
}

/// (1 − (1 + x)e^{−x})/x² = ∫₀¹ σ e^{−xσ} dσ, stable for small x.
fn g2(x: f64) -> f64 {
    if x.abs() < 0.5 {
        // Σ (−x)^k / (k! (k + 2)): 24 terms are exact to f64 for |x| < 0.5.
        let (mut term, mut sum) = (1.0, 0.0);
        for k in 0..24 {
            sum += term / (k as f64 + 2.0);
            term *= -x / (k as f64 + 1.0);
        }
        sum
    } else {
        (g1(x) - (-x).exp()) / x
    }
}

/// The decay coefficient b of a Friedlander pulse with peak `peak`, positive impulse `impulse`
/// and duration `duration`: the root of (b − 1 + e^{−b})/b² = I/(p t_d) (docs/verification.md
/// §4.1; CONWEP / LS-DYNA *LOAD_BLAST logic). None when p t_d/I ≤ 2 (no positive root: a
/// triangle of duration 2I/p carries that impulse) or for non-positive or non-finite input.
pub fn friedlander_decay(peak: f64, impulse: f64, duration: f64) -> Option<f64> {
    let valid = peak > 0.0 && impulse > 0.0 && duration > 0.0;
    if !valid || !(peak * duration / impulse).is_finite() {
        return None;
    }
    let r = impulse / (peak * duration);
    if r >= 0.5 {
        return None;
    }
    // φ(b) = (b − 1 + e^{−b})/b² falls monotonically from ½ to 0 and φ(1/r) < r: the root lies
    // in (0, 1/r). Newton from b0 = p t_d/I − 1, kept inside the bracket by bisection.
    let phi = friedlander_impulse_factor;
    let dphi = friedlander_impulse_factor_slope;
    let (mut lo, mut hi) = (0.0, 1.0 / r);
    let mut b = (1.0 / r - 1.0).clamp(0.0, hi);
    for _ in 0..200 {
        let h = phi(b) - r;
        if h > 0.0 {
            lo = b;
        } else {
            hi = b;
        }
        let mut next = b - h / dphi(b);
        if !(next > lo && next < hi) {
            next = 0.5 * (lo + hi);
        }
        if (next - b).abs() <= 1e-15 * b.max(1e-300) {
            return Some(next);
        }
        b = next;
    }
    Some(b)
}

impl History {
    /// The Friedlander pulse of peak `peak` (Pa), positive impulse `impulse` (Pa·s) and
    /// duration `duration` (s) arriving at `arrival`, its decay from [`friedlander_decay`]; a
    /// triangle of duration 2I/p when no Friedlander pulse fits (p t_d/I ≤ 2).
    pub fn from_peak_impulse(peak: f64, impulse: f64, duration: f64, arrival: f64) -> History {
        match friedlander_decay(peak, impulse, duration) {
            Some(decay) => History::Friedlander {
                peak,
                duration,
                decay,
                arrival,
            },
            None => History::Triangle {
                peak,
                duration: 2.0 * impulse / peak,
                arrival,
                rise: 0.0,
            },
        }
    }

    /// The time the pressure first leaves zero (s): the arrival of a pulse, the first nonzero
    /// point of a table (a table of zeros never arrives: +∞); 0 for a pulse of zero peak
    /// placed at 0.
    pub fn arrival(&self) -> f64 {
        match *self {
            History::Friedlander { arrival, .. }
            | History::Triangle { arrival, .. }
            | History::Step { arrival, .. }
            | History::CosBell { arrival, .. } => arrival,
            History::Table { ref points } => {
                // Linear between points: the pressure leaves zero right after the last zero
                // point before the first positive one.
                match points.iter().position(|p| p[1] > 0.0) {
                    None => f64::INFINITY,
                    Some(0) => points[0][0],
                    Some(k) => points[k - 1][0],
                }
            }
        }
    }

    /// Pressure at time `t` (Pa).
    pub fn pressure(&self, t: f64) -> f64 {
        match *self {
            History::Friedlander {
                peak,
                duration,
                decay,
                arrival,
            } => {
                let tau = t - arrival;
                if tau < 0.0 || tau > duration {
                    0.0
                } else {
                    let s = tau / duration;
                    peak * (1.0 - s) * (-decay * s).exp()
                }
            }
            History::Triangle {
                peak,
                duration,
                arrival,
                rise,
            } => {
                let tau = t - arrival;
                if tau < 0.0 {
                    0.0
                } else if tau < rise {
                    peak * tau / rise
                } else if tau <= rise + duration {
                    peak * (1.0 - (tau - rise) / duration)
                } else {
                    0.0
                }
            }
            History::Step { value, arrival } => {
                if t >= arrival {
                    value
                } else {
                    0.0
                }
            }
            History::CosBell {
                peak,
                width,
                arrival,
            } => {
                let tau = t - arrival;
                if tau < 0.0 || tau > width {
                    0.0
                } else {
                    peak * 0.5 * (1.0 - (2.0 * std::f64::consts::PI * tau / width).cos())
                }
            }
            History::Table { ref points } => table_value(points, t),
        }
    }

    /// Impulse ∫₀ᵗ p dt (Pa·s), in closed form.
    pub fn impulse(&self, t: f64) -> f64 {
        match *self {
            History::Friedlander {
                peak,
                duration,
                decay,
                arrival,
            } => {
                let tau = (t - arrival).clamp(0.0, duration);
                if tau <= 0.0 {
                    return 0.0;
                }
                let s = tau / duration;
                // ∫₀ˢ (1 − σ) e^{−bσ} dσ = s g1(bs) − s² g2(bs), both terms without the
                // cancellation of the closed form [e^{−bσ}(σb − b + 1)/b²]₀ˢ (which loses ε/b²).
                let x = decay * s;
                peak * duration * (s * g1(x) - s * s * g2(x))
            }
            History::Triangle {
                peak,
                duration,
                arrival,
                rise,
            } => {
                let tau = t - arrival;
                if tau <= 0.0 {
                    0.0
                } else if tau < rise {
                    0.5 * peak * tau * tau / rise
                } else {
                    let r = (tau - rise).min(duration);
                    0.5 * peak * rise + peak * (r - 0.5 * r * r / duration)
                }
            }
            History::Step { value, arrival } => value * (t - arrival).max(0.0),
            History::CosBell {
                peak,
                width,
                arrival,
            } => {
                let tau = (t - arrival).clamp(0.0, width);
                let w = 2.0 * std::f64::consts::PI / width;
                peak * 0.5 * (tau - (w * tau).sin() / w)
            }
            History::Table { ref points } => table_impulse(points, t),
        }
    }

    /// Step average (1/(b − a)) ∫ₐᵇ p dt; the point value when b = a.
    pub fn average(&self, a: f64, b: f64) -> f64 {
        if b - a <= 0.0 {
            self.pressure(a)
        } else {
            (self.impulse(b) - self.impulse(a)) / (b - a)
        }
    }

    /// Checks the parameters; returns what is wrong.
    pub fn validate(&self) -> std::result::Result<(), String> {
        let finite_nonneg = |name: &str, v: f64| {
            if v.is_finite() && v >= 0.0 {
                Ok(())
            } else {
                Err(format!("{name} must be a finite number ≥ 0, got {v}"))
            }
        };
        match *self {
            History::Friedlander {
                peak,
                duration,
                decay,
                arrival,
            } => {
                finite_nonneg("peak", peak)?;
                finite_nonneg("decay", decay)?;
                finite_nonneg("arrival", arrival)?;
                if !(duration > 0.0 && duration.is_finite()) {
                    return Err(format!("duration must be > 0, got {duration}"));
                }
            }
            History::Triangle {
                peak,
                duration,
                arrival,
                rise,
            } => {
                finite_nonneg("peak", peak)?;
                finite_nonneg("arrival", arrival)?;
                finite_nonneg("rise", rise)?;
                if !(duration > 0.0 && duration.is_finite()) {
                    return Err(format!("duration must be > 0, got {duration}"));
                }
            }
            History::Step { value, arrival } => {
                finite_nonneg("value", value)?;
                finite_nonneg("arrival", arrival)?;
            }
            History::CosBell {
                peak,
                width,
                arrival,
            } => {
                finite_nonneg("peak", peak)?;
                finite_nonneg("arrival", arrival)?;
                if !(width > 0.0 && width.is_finite()) {
                    return Err(format!("width must be > 0, got {width}"));
                }
            }
            History::Table { ref points } => {
                if points.is_empty() {
                    return Err("points must hold at least one [time, pressure] pair".into());
                }
                for (i, p) in points.iter().enumerate() {
                    if !p[0].is_finite() || !p[1].is_finite() || p[1] < 0.0 {
                        return Err(format!(
                            "points[{i}] = [{}, {}]: time must be finite and pressure finite and ≥ 0",
                            p[0], p[1]
                        ));
                    }
                    if i > 0 && p[0] <= points[i - 1][0] {
                        return Err(format!("points[{i}]: times must increase strictly"));
                    }
                }
            }
        }
        Ok(())
    }
}

fn table_value(points: &[[f64; 2]], t: f64) -> f64 {
    let (first, last) = (points[0], points[points.len() - 1]);
    if t < first[0] || t > last[0] {
        return 0.0;
    }
    if points.len() == 1 {
        return first[1];
    }
    let k = points
        .partition_point(|p| p[0] <= t)
        .clamp(1, points.len() - 1);
    let (a, b) = (points[k - 1], points[k]);
    a[1] + (b[1] - a[1]) * (t - a[0]) / (b[0] - a[0])
}

fn table_impulse(points: &[[f64; 2]], t: f64) -> f64 {
    let mut sum = 0.0;
    for w in points.windows(2) {
        let (a, b) = (w[0], w[1]);
        if t <= a[0] {
            break;
        }
        let tb = t.min(b[0]);
        let pb = a[1] + (b[1] - a[1]) * (tb - a[0]) / (b[0] - a[0]);
        sum += 0.5 * (a[1] + pb) * (tb - a[0]);
    }
    sum
}
