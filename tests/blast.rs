//! Oracles: BLA-FR, BLA-IMP (closed-form impulses against independent quadrature).
//!
//! BLA-FR (docs/verification.md §4.1): the Friedlander pulse and its impulse, and the closed-form
//! impulses of every pressure history against an independent adaptive quadrature of
//! `History::pressure`, to 1e-10.

use demfem::load::{friedlander_decay, friedlander_impulse_factor, History};

/// Gauss–Legendre nodes and weights on [−1, 1] (Newton on P_n).
fn gauss_legendre(n: usize) -> Vec<(f64, f64)> {
    (0..n)
        .map(|i| {
            let mut x = (std::f64::consts::PI * (i as f64 + 0.75) / (n as f64 + 0.5)).cos();
            let mut dp = 0.0;
            for _ in 0..100 {
                let (mut p0, mut p1) = (1.0, x);
                for k in 2..=n {
                    let p2 = ((2 * k - 1) as f64 * x * p1 - (k - 1) as f64 * p0) / k as f64;
                    p0 = p1;
                    p1 = p2;
                }
                dp = n as f64 * (x * p1 - p0) / (x * x - 1.0);
                let dx = p1 / dp;
                x -= dx;
                if dx.abs() < 1e-16 {
                    break;
                }
            }
            (x, 2.0 / ((1.0 - x * x) * dp * dp))
        })
        .collect()
}

/// Adaptive Gauss–Legendre quadrature (12 points per panel, panels halved until two levels
/// agree to `tol` absolute, or to round-off) of `f` over [a, b].
fn adaptive(f: &dyn Fn(f64) -> f64, a: f64, b: f64, tol: f64) -> f64 {
    let rule = gauss_legendre(12);
    let panel = |a: f64, b: f64| {
        let (c, h) = (0.5 * (a + b), 0.5 * (b - a));
        rule.iter().map(|&(x, w)| w * f(c + h * x)).sum::<f64>() * h
    };
    fn rec(
        panel: &dyn Fn(f64, f64) -> f64,
        a: f64,
        b: f64,
        whole: f64,
        tol: f64,
        depth: u32,
    ) -> f64 {
        let m = 0.5 * (a + b);
        let (l, r) = (panel(a, m), panel(m, b));
        let err = (l + r - whole).abs();
        if depth == 0 || err <= tol.max(64.0 * f64::EPSILON * (l.abs() + r.abs())) {
            l + r
        } else {
            rec(panel, a, m, l, 0.5 * tol, depth - 1) + rec(panel, m, b, r, 0.5 * tol, depth - 1)
        }
    }
    rec(&panel, a, b, panel(a, b), tol, 40)
}

/// Adaptive quadrature of `f` over [a, b] (alias kept for the factor test).
fn simpson(f: &dyn Fn(f64) -> f64, a: f64, b: f64, tol: f64) -> f64 {
    adaptive(f, a, b, tol)
}

/// ∫₀ᵗ p dt by quadrature, split at the history's breakpoints (where p jumps or kinks), so
/// that each piece is smooth.
fn quadrature(h: &History, t: f64, breaks: &[f64], scale: f64) -> f64 {
    let mut pts: Vec<f64> = std::iter::once(0.0)
        .chain(breaks.iter().copied().filter(|&b| b > 0.0 && b < t))
        .chain(std::iter::once(t))
        .collect();
    pts.sort_by(|a, b| a.partial_cmp(b).unwrap());
    let p = |x: f64| h.pressure(x);
    pts.windows(2)
        .map(|w| {
            // Evaluate strictly inside each piece: the value at a jump belongs to either side.
            let (a, b) = (w[0], w[1]);
            let eps = 1e-13 * (b - a);
            simpson(&p, a + eps, b - eps, 1e-15 * scale) + eps * (p(a + eps) + p(b - eps))
        })
        .sum()
}

fn rel(a: f64, b: f64) -> f64 {
    if b == 0.0 {
        a.abs()
    } else {
        (a - b).abs() / b.abs()
    }
}

#[test]
fn bla_fr_impulse_factor_values() {
    // docs/verification.md §4.1: (b − 1 + e^{−b})/b² = 0.426123, 0.367879, 0.283834, 0.160270 for
    // b = 0.5, 1, 2, 5 (6 digits); b → 0: ½ (triangle).
    for (b, v) in [
        (0.5, 0.426123),
        (1.0, 0.367879),
        (2.0, 0.283834),
        (5.0, 0.160270),
    ] {
        let f = friedlander_impulse_factor(b);
        println!("BLA-FR factor b = {b}: {f:.9} (table {v})");
        assert!((f - v).abs() <= 5e-7);
    }
    assert_eq!(friedlander_impulse_factor(0.0), 0.5);
    // Both branches (series below 1e-4, closed form above) agree with the integral to 1e-13,
    // including across the switch.
    for b in [
        1e-9, 1e-6, 9.99e-5, 1e-4, 1.01e-4, 1e-3, 0.01, 0.1, 10.0, 50.0,
    ] {
        let q = simpson(&|s: f64| (1.0 - s) * (-b * s).exp(), 0.0, 1.0, 1e-17);
        let f = friedlander_impulse_factor(b);
        println!(
            "BLA-FR factor b = {b:e}: {f:.16} vs quadrature {q:.16} ({:.1e})",
            rel(f, q)
        );
        assert!(rel(f, q) <= 1e-13);
    }
}

#[test]
fn bla_fr_friedlander_impulse() {
    // docs/verification.md §4.1: I = p_s t_d (b − 1 + e^{−b})/b² vs quadrature of the pressure,
    // 1e-10; and History::impulse at intermediate times (partial impulse) vs quadrature.
    let (peak, td, ta) = (600e6, 1e-4, 2e-5);
    for b in [0.0, 1e-7, 1e-4, 1e-3, 0.5, 1.0, 2.0, 5.0, 20.0] {
        let h = History::Friedlander {
            peak,
            duration: td,
            decay: b,
            arrival: ta,
        };
        let scale = peak * td;
        let closed = peak * td * friedlander_impulse_factor(b);
        let q = quadrature(&h, ta + td, &[ta], scale);
        let end = h.impulse(ta + 2.0 * td);
        println!(
            "BLA-FR b = {b:e}: I closed form {closed:.12e}, quadrature {q:.12e} ({:.1e}), History::impulse {end:.12e} ({:.1e})",
            rel(closed, q),
            rel(end, q)
        );
        assert!(rel(closed, q) <= 1e-10 && rel(end, q) <= 1e-10);
        for f in [0.0, 0.1, 0.37, 0.5, 0.9, 1.0] {
            let t = ta + f * td;
            let (i, q) = (h.impulse(t), quadrature(&h, t, &[ta], scale));
            assert!(
                (i - q).abs() <= 1e-10 * scale,
                "b = {b}, t = {t}: {i} vs {q}"
            );
        }
        assert_eq!(h.impulse(0.5 * ta), 0.0);
    }
}

/// Every history variant with its breakpoints.
fn variants() -> Vec<(&'static str, History, Vec<f64>, f64)> {
    vec![
        (
            "Friedlander",
            History::Friedlander {
                peak: 2e6,
                duration: 3e-3,
                decay: 1.7,
                arrival: 1e-3,
            },
            vec![1e-3, 4e-3],
            6e-3,
        ),
        (
            "Triangle (sharp)",
            History::Triangle {
                peak: 5e5,
                duration: 2e-3,
                arrival: 5e-4,
                rise: 0.0,
            },
            vec![5e-4, 2.5e-3],
            4e-3,
        ),
        (
            "Triangle (rise)",
            History::Triangle {
                peak: 5e5,
                duration: 2e-3,
                arrival: 5e-4,
                rise: 3e-4,
            },
            vec![5e-4, 8e-4, 2.8e-3],
            4e-3,
        ),
        (
            "Step",
            History::Step {
                value: 1e5,
                arrival: 2e-4,
            },
            vec![2e-4],
            1e-3,
        ),
        (
            "CosBell",
            History::CosBell {
                peak: 3e6,
                width: 1.5e-3,
                arrival: 1e-4,
            },
            vec![1e-4, 1.6e-3],
            3e-3,
        ),
        (
            "Table",
            History::Table {
                points: vec![
                    [1e-4, 0.0],
                    [2e-4, 4e6],
                    [5e-4, 1e6],
                    [9e-4, 2.5e6],
                    [1.4e-3, 0.0],
                    [1.6e-3, 7e5],
                ],
            },
            vec![1e-4, 2e-4, 5e-4, 9e-4, 1.4e-3, 1.6e-3],
            2e-3,
        ),
    ]
}

#[test]
fn bla_fr_impulse_every_variant() {
    // docs/verification.md §4.1: History::impulse against quadrature of History::pressure for every
    // variant, 1e-10 (of the total impulse), at times before, inside and after the pulse.
    for (name, h, breaks, t_end) in variants() {
        h.validate().expect("valid history");
        let total = quadrature(&h, t_end, &breaks, 1.0);
        let mut worst: f64 = 0.0;
        for k in 0..=40 {
            let t = t_end * k as f64 / 40.0 + 1.234e-6;
            let (i, q) = (h.impulse(t), quadrature(&h, t, &breaks, total));
            worst = worst.max((i - q).abs() / total);
        }
        println!("BLA-FR {name}: total impulse {total:.9e} Pa·s; worst |I − quadrature| / I_total {worst:.1e}");
        assert!(worst <= 1e-10, "{name}");
    }
}

#[test]
fn bla_fr_average_is_impulse_difference() {
    // The step average applied by the world is (I(b) − I(a))/(b − a) (docs/verification.md §4.5),
    // the point value for an empty interval.
    for (name, h, breaks, t_end) in variants() {
        let total = quadrature(&h, t_end, &breaks, 1.0);
        let mut worst: f64 = 0.0;
        for k in 0..60 {
            let a = t_end * k as f64 / 60.0;
            let b = a + t_end / 47.0;
            let avg = h.average(a, b);
            assert_eq!(avg, (h.impulse(b) - h.impulse(a)) / (b - a), "{name}");
            let q = quadrature(&h, b, &breaks, total) - quadrature(&h, a, &breaks, total);
            worst = worst.max((avg * (b - a) - q).abs() / total);
            assert_eq!(h.average(a, a), h.pressure(a));
        }
        println!("BLA-FR {name}: worst |average·Δt − ∫p| / I_total {worst:.1e}");
        assert!(worst <= 1e-10);
    }
}

#[test]
fn bla_fr_decay_from_impulse() {
    // docs/verification.md §4.1: given (p, I, t_d), b solves b² = (p t_d/I)(b − 1 + e^{−b}) (Newton
    // from b0 = p t_d/I − 1); the pulse then reproduces I to 1e-10. No positive root when
    // p t_d/I ≤ 2: a triangle of duration 2I/p.
    let (p, td) = (600e6, 1e-4);
    for b in [1e-6, 1e-3, 0.1, 0.5, 1.0, 2.0, 5.0, 20.0, 100.0] {
        let i = p * td * friedlander_impulse_factor(b);
        let got = friedlander_decay(p, i, td).expect("a root");
        let h = History::from_peak_impulse(p, i, td, 0.0);
        println!(
            "BLA-FR decay: b {b:e} → solved {got:.15e} ({:.1e}); impulse {:.1e}",
            rel(got, b),
            rel(h.impulse(td), i)
        );
        assert!(rel(h.impulse(td), i) <= 1e-10);
        assert!(rel(got, b) <= 1e-6 || (b < 1e-3 && (got - b).abs() <= 1e-6));
    }
    for ratio in [2.0, 1.5] {
        let i = p * td / ratio;
        assert_eq!(friedlander_decay(p, i, td), None);
        match History::from_peak_impulse(p, i, td, 0.0) {
            History::Triangle { duration, .. } => assert!(rel(duration, 2.0 * i / p) <= 1e-15),
            other => panic!("expected a triangle, got {other:?}"),
        }
    }
    assert_eq!(friedlander_decay(-1.0, 1.0, 1.0), None);
    assert_eq!(friedlander_decay(1.0, 0.0, 1.0), None);
    assert_eq!(friedlander_decay(f64::NAN, 1.0, 1.0), None);
}

#[test]
fn bla_fr_validate_refuses_bad_parameters() {
    let bad = |h: History| {
        let r = h.validate();
        assert!(r.is_err(), "{h:?} must be refused");
        println!("refused {h:?}: {}", r.unwrap_err());
    };
    for v in [-1.0, f64::NAN, f64::INFINITY, f64::NEG_INFINITY] {
        let fr = |peak, duration, decay, arrival| History::Friedlander {
            peak,
            duration,
            decay,
            arrival,
        };
        bad(fr(v, 1e-3, 1.0, 0.0));
        bad(fr(1e6, v, 1.0, 0.0));
        bad(fr(1e6, 1e-3, v, 0.0));
        bad(fr(1e6, 1e-3, 1.0, v));
        let tri = |peak, duration, arrival, rise| History::Triangle {
            peak,
            duration,
            arrival,
            rise,
        };
        bad(tri(v, 1e-3, 0.0, 0.0));
        bad(tri(1e6, v, 0.0, 0.0));
        bad(tri(1e6, 1e-3, v, 0.0));
        bad(tri(1e6, 1e-3, 0.0, v));
        bad(History::Step {
            value: v,
            arrival: 0.0,
        });
        bad(History::Step {
            value: 1e6,
            arrival: v,
        });
        let cb = |peak, width, arrival| History::CosBell {
            peak,
            width,
            arrival,
        };
        bad(cb(v, 1e-3, 0.0));
        bad(cb(1e6, v, 0.0));
        bad(cb(1e6, 1e-3, v));
        bad(History::Table {
            points: vec![[0.0, 0.0], [1e-3, v]],
        });
        bad(History::Table {
            points: vec![[0.0, 0.0], [v, 1e6]],
        });
    }
    // Zero durations and widths, empty or non-increasing tables.
    bad(History::Friedlander {
        peak: 1e6,
        duration: 0.0,
        decay: 1.0,
        arrival: 0.0,
    });
    bad(History::Triangle {
        peak: 1e6,
        duration: 0.0,
        arrival: 0.0,
        rise: 0.0,
    });
    bad(History::CosBell {
        peak: 1e6,
        width: 0.0,
        arrival: 0.0,
    });
    bad(History::Table { points: vec![] });
    bad(History::Table {
        points: vec![[1e-3, 1.0], [1e-3, 2.0]],
    });
    bad(History::Table {
        points: vec![[2e-3, 1.0], [1e-3, 2.0]],
    });
    // And accepts the valid ones (zero peak and decay are allowed).
    for (_, h, _, _) in variants() {
        assert!(h.validate().is_ok());
    }
    assert!(History::Friedlander {
        peak: 0.0,
        duration: 1e-3,
        decay: 0.0,
        arrival: 0.0
    }
    .validate()
    .is_ok());
}
