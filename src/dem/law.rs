//! The contact law shared by bonds, contacts, walls and particle–face contact: linear normal
//! spring with a dashpot on the velocity predicted at tⁿ, linear tangential spring turned with
//! the contact plane, Coulomb limit with its slip work (docs/verification.md §2.1, §2.3).

use super::Dashpot;
use super::PairOut;
use nalgebra::Vector3;

/// Normal and tangential contact law shared by bonds and contacts.
pub struct Law {
    /// k_n (N/m).
    pub kn: f64,
    /// k_T (N/m).
    pub ks: f64,
    /// c_n (N·s/m).
    pub cn: f64,
    /// Friction μ (Coulomb limit μF_n), or None for a bond (no limit).
    pub mu: Option<f64>,
    /// Tension allowed (intact bond).
    pub tension: bool,
}

/// Normal force (positive repels) and its elastic part for an overlap δ (bonds: L0 − L) and a
/// relative normal velocity `vn` at tⁿ (separating > 0); `h` is the step the force acts over.
///
/// The dashpot is second-order accurate and independent of where contact starts and ends
/// within a step (docs/verification.md §2.1): `vn` is the velocity predicted at tⁿ,
/// v^{n−½} + ½Δt aⁿ⁻¹ (with the half-step velocity alone, t_c and e are only first order), and
/// at the contact boundary the dashpot force is weighted by the fraction of the step's impulse
/// interval [tⁿ − h/2, tⁿ + h/2] that lies in contact, w = clamp(½ + δ/(|vn| h), 0, 1), δ
/// being linear in time over the step (a plain on/off switch at δ = 0 makes e depend on the
/// phase of the contact start by up to ζω0Δt/e). Intact bonds (tension) are always in contact.
#[inline]
pub(super) fn normal_force(law: &Law, delta: f64, vn: f64, h: f64, dashpot: Dashpot) -> (f64, f64) {
    if law.tension {
        let f_el = law.kn * delta;
        return (f_el - law.cn * vn, f_el);
    }
    let f_el = law.kn * delta.max(0.0);
    let s = vn.abs() * h;
    let w = if s > 0.0 {
        (0.5 + delta / s).clamp(0.0, 1.0)
    } else if delta > 0.0 {
        1.0
    } else {
        0.0
    };
    let mut fn_ = f_el - w * law.cn * vn;
    if dashpot == Dashpot::NoTension {
        fn_ = fn_.max(0.0);
    }
    (fn_, f_el)
}

/// Whether a compression-only contact with overlap δ (≤ 0: apart) and relative normal velocity
/// `vn` at tⁿ is outside the dashpot's boundary ramp of [`normal_force`], so that it exerts no
/// force over the step `h`.
#[inline]
pub fn out_of_reach(delta: f64, vn: f64, h: f64) -> bool {
    delta <= 0.0 && delta <= -0.5 * vn.abs() * h
}

/// One pair evaluation. `d` is the branch vector x_j − x_i, `vel` = [v_i, ω_i, v_j, ω_j] the
/// half-step velocities v^{n−½} (tangential increments), `vel_now` the same predicted at tⁿ
/// (dashpot), `overlap` the normal spring compression δ (contacts: r_i + r_j − L; bonds:
/// L0 − L, negative in tension), `dt_prev` the step that brought the pair here. Updates the
/// tangential history and the stored gap/damping force; returns the result slot.
#[allow(clippy::too_many_arguments)]
#[inline]
pub fn pair_force(
    law: &Law,
    d: Vector3<f64>,
    ri: f64,
    rj: f64,
    vel: [Vector3<f64>; 4],
    vel_now: [Vector3<f64>; 4],
    overlap: f64,
    dt_prev: f64,
    dashpot: Dashpot,
    ft: &mut Vector3<f64>,
    gap_prev: &mut f64,
    fd_prev: &mut f64,
) -> PairOut {
    pair_force_len(
        law,
        (d, d.norm()),
        ri,
        rj,
        vel,
        vel_now,
        overlap,
        dt_prev,
        dashpot,
        (ft, gap_prev, fd_prev),
    )
}

/// [`pair_force`] with the branch length |d| already known.
#[allow(clippy::too_many_arguments)]
#[inline(always)]
pub(super) fn pair_force_len(
    law: &Law,
    (d, len): (Vector3<f64>, f64),
    ri: f64,
    rj: f64,
    vel: [Vector3<f64>; 4],
    vel_now: [Vector3<f64>; 4],
    overlap: f64,
    dt_prev: f64,
    dashpot: Dashpot,
    (ft, gap_prev, fd_prev): (&mut Vector3<f64>, &mut f64, &mut f64),
) -> PairOut {
    let [vi, wi, vj, wj] = vel;
    // Reciprocals: one division per normalisation instead of three.
    let n = d * (1.0 / len);
    // Lever arms summing to the distance, so angular momentum is conserved exactly.
    let fi_arm = ri / (ri + rj);
    let ai = len * fi_arm;
    let aj = len - ai;
    // Contact-point velocity: the half-step velocities belong to t^{n−½}, where the branch is
    // d − ½Δt(v_j − v_i); the rolling terms ω × a n use that mid-step geometry. With the
    // end-of-step normal they are first-order wrong, and a spinning bonded pair (spin along
    // the bond, tilting) gains energy without bound at a quarter of the critical step.
    let dm = d - (vj - vi) * (0.5 * dt_prev);
    let lm = dm.norm();
    let nm = if lm > 0.0 { dm * (1.0 / lm) } else { n };
    let aim = lm * fi_arm;
    let ajm = lm - aim;
    let vrel = (vj + wj.cross(&(-ajm * nm))) - (vi + wi.cross(&(aim * nm)));
    let vt = rotate_between(vrel - vrel.dot(&nm) * nm, &nm, &n);
    // Normal: positive f_n repels (contact) — overlap δ > 0; for bonds δ = −elongation.
    let delta = overlap;
    let vn_now = (vel_now[2] - vel_now[0]).dot(&n);
    let (fn_, f_el) = normal_force(law, delta, vn_now, dt_prev, dashpot);
    let fd = fn_ - f_el;
    // Dashpot work since the last evaluation (trapezoidal): ½(fdⁿ + fdⁿ⁺¹)·Δδ.
    let dissipated = 0.5 * (*fd_prev + fd) * (delta - *gap_prev);
    let mut friction = 0.0;
    *gap_prev = delta;
    *fd_prev = fd;
    // Tangential: rotate the history into the current tangent plane, add the increment.
    let mut stored = if law.tension || delta > 0.0 {
        0.5 * law.kn * delta * delta
    } else {
        0.0
    };
    let mut fts = Vector3::zeros();
    if law.ks > 0.0 {
        // The history turns with the bond, from the previous normal (branch d − Δt(v_j − v_i))
        // to the current one; then the elastic increment.
        let dp = d - (vj - vi) * dt_prev;
        let np = dp.norm();
        let mut f_prev = if np > 0.0 {
            rotate_between(*ft, &(dp * (1.0 / np)), &n)
        } else {
            *ft
        };
        f_prev -= f_prev.dot(&n) * n;
        let trial = f_prev + law.ks * vt * dt_prev;
        // Coulomb limit (none for an intact bond; zero once a contact has let go).
        let lim = match law.mu {
            _ if !(law.tension || delta > 0.0) => Some(0.0),
            Some(mu) => Some(mu * fn_.max(0.0)),
            None => None,
        };
        let f = match lim {
            Some(lim) => {
                let tn = trial.norm();
                if tn > lim {
                    let f = trial * (lim / tn);
                    friction += slip_work(&f_prev, &f, &trial, law.ks);
                    f
                } else {
                    trial
                }
            }
            None => trial,
        };
        *ft = f;
        fts = f;
        stored += 0.5 * f.norm_squared() / law.ks;
    } else {
        *ft = Vector3::zeros();
    }
    let fi = -fn_ * n + fts;
    let c = n.cross(&fts);
    PairOut {
        f: fi,
        ti: ai * c,
        tj: aj * c,
        stored,
        dissipated,
        friction,
        breaks: 0,
    }
}

/// Work of the Coulomb slip in one step: the tangential force goes from `f_prev` (the history
/// turned into the current plane) to `f` on the cone, the elastic trial being `trial`; the slip
/// is (trial − f)/k_T and the force over it is taken as the mean ½(f_prev + f). This is the
/// dissipation that closes the energy balance of central differences (whose work of the
/// tangential force is the trapezoid of consecutive forces); in steady sliding it is exactly
/// μ F_n × slip, and when a contact lets go it takes the energy left in the spring.
#[inline]
pub(super) fn slip_work(
    f_prev: &Vector3<f64>,
    f: &Vector3<f64>,
    trial: &Vector3<f64>,
    ks: f64,
) -> f64 {
    0.5 * (f_prev + f).dot(&(trial - f)) / ks
}

/// The vector `v` turned by the smallest rotation that takes the unit vector `a` to the unit
/// vector `b` (Rodrigues with k = a × b, c = a·b: R v = c v + k × v + k (k·v)/(1 + c)).
#[inline]
pub(super) fn rotate_between(v: Vector3<f64>, a: &Vector3<f64>, b: &Vector3<f64>) -> Vector3<f64> {
    let c = a.dot(b);
    if c <= -1.0 + 1e-12 {
        return v;
    }
    let k = a.cross(b);
    v * c + k.cross(&v) + k * (k.dot(&v) / (1.0 + c))
}

/// Series combination of two particle stiffnesses: 2 k_i k_j/(k_i + k_j) (= k for equal ones).
#[inline]
pub fn series(a: f64, b: f64) -> f64 {
    if a == b {
        a
    } else if a + b > 0.0 {
        2.0 * a * b / (a + b)
    } else {
        0.0
    }
}

/// Particle–wall contact: `n` is the wall normal (from the wall into the particle side), the
/// contact point sits at −r n from the centre. Returns the force and torque on the particle.
#[allow(clippy::too_many_arguments)]
pub(crate) fn wall_pair(
    law: &Law,
    n: Vector3<f64>,
    r: f64,
    (v, w): (Vector3<f64>, Vector3<f64>),
    v_now: Vector3<f64>,
    overlap: f64,
    dt_prev: f64,
    dashpot: Dashpot,
    (ft, gap, fd): (&mut Vector3<f64>, &mut f64, &mut f64),
) -> PairOut {
    let vrel = v + w.cross(&(-r * n));
    let vn = vrel.dot(&n);
    let vt = vrel - vn * n;
    // δ̇ = −v_n: the dashpot resists approach and separation.
    let (fn_, f_el) = normal_force(law, overlap, v_now.dot(&n), dt_prev, dashpot);
    let fdn = fn_ - f_el;
    let dissipated = 0.5 * (*fd + fdn) * (overlap - *gap);
    let mut friction = 0.0;
    *gap = overlap;
    *fd = fdn;
    let mut stored = if overlap > 0.0 {
        0.5 * law.kn * overlap * overlap
    } else {
        0.0
    };
    let mut fts = Vector3::zeros();
    if law.ks > 0.0 {
        let f_prev = *ft - ft.dot(&n) * n;
        // The force on the particle opposes its tangential motion.
        let trial = f_prev - law.ks * vt * dt_prev;
        let lim = if overlap > 0.0 {
            law.mu.map(|mu| mu * fn_.max(0.0))
        } else {
            Some(0.0)
        };
        let f = match lim {
            Some(lim) if trial.norm() > lim => {
                let f = trial * (lim / trial.norm());
                friction += slip_work(&f_prev, &f, &trial, law.ks);
                f
            }
            _ => trial,
        };
        *ft = f;
        fts = f;
        stored += 0.5 * f.norm_squared() / law.ks;
    } else {
        *ft = Vector3::zeros();
    }
    PairOut {
        f: fn_ * n + fts,
        ti: (-r * n).cross(&fts),
        tj: Vector3::zeros(),
        stored,
        dissipated,
        friction,
        breaks: 0,
    }
}
