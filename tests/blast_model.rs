//! Oracles: BLA-KB, BLA-FR (Friedlander fit), BLA-IMP (zone mapping), Rankine–Hugoniot.
//!
//! BLA-KB (docs/verification.md §4.2–4.5): the Kingery–Bulmash load model against an independent
//! reference and physics, the Friedlander fit of its pulses, the zone mapping of load fields
//! (charge and gauges), and the zone outputs for two-way coupling.
//!
//! Independent reference: Swisdak, M. M. (1994), "Simplified Kingery Airblast Calculations",
//! NSWC Indian Head, DTIC ADA526744 — his own metric re-fit of the hemispherical surface-burst
//! K-B data, Y = exp(Σ A_i (ln Z)^i), coefficient ranges as in his tables (docs/verification.md
//! §4.2). The model under test uses the CONWEP polynomials (Randers-Pehrson & Bannister 1997);
//! the two fits of the same data agree to < 1 % (docs/verification.md §4.2), which is the tolerance.

use demfem::load::blast::{
    blend, face_history, kingery_bulmash, rankine_hugoniot_reflection, z_range, Blast, Burst,
    Charge, RangePolicy, P_AMBIENT,
};
use demfem::load::field::{
    self, from_charge, from_gauges, gauge_weights, parse_gauges, GaugeRule, ZoneRule,
};
use demfem::load::History;
use demfem::scene::Scene;
use nalgebra::Vector3;
use std::path::Path;

fn kb(burst: Burst, z: f64) -> Blast {
    // W = 1 kg: Z = R.
    kingery_bulmash(burst, 1.0, z, RangePolicy::Error)
        .unwrap()
        .0
}

fn swisdak(a: &[f64], z: f64) -> f64 {
    let l = z.ln();
    a.iter()
        .enumerate()
        .map(|(i, c)| c * l.powi(i as i32))
        .sum::<f64>()
        .exp()
}

/// Swisdak (1994) surface burst, kPa.
fn swisdak_pso(z: f64) -> f64 {
    if z <= 2.9 {
        swisdak(&[7.2106, -2.1069, -0.3229, 0.1117, 0.0685], z)
    } else if z <= 23.8 {
        swisdak(&[7.5938, -3.0523, 0.40977, 0.0261, -0.01267], z)
    } else {
        swisdak(&[6.0536, -1.4066], z)
    }
}

/// Swisdak (1994) surface burst reflected pressure, kPa.
fn swisdak_pr(z: f64) -> f64 {
    if z <= 2.0 {
        swisdak(
            &[9.006, -2.6893, -0.6295, 0.1011, 0.29255, 0.13505, 0.019736],
            z,
        )
    } else {
        swisdak(
            &[8.8396, -1.733, -2.64, 2.293, -0.8232, 0.14247, -0.0099],
            z,
        )
    }
}

/// Swisdak (1994) surface burst scaled reflected impulse, kPa·ms/kg^{1/3}.
fn swisdak_ir(z: f64) -> f64 {
    swisdak(&[6.7853, -1.3466, 0.101, -0.01123], z)
}

/// Swisdak (1994) surface burst scaled arrival time, ms/kg^{1/3}.
fn swisdak_ta(z: f64) -> f64 {
    if z <= 1.5 {
        swisdak(&[-0.7604, 1.8058, 0.1257, -0.0437, -0.0310, -0.00669], z)
    } else {
        swisdak(&[-0.7137, 1.5732, 0.5561, -0.4213, 0.1054, -0.00929], z)
    }
}

fn log_grid(a: f64, b: f64, n: usize) -> Vec<f64> {
    (0..n)
        .map(|k| a * (b / a).powf(k as f64 / (n - 1) as f64))
        .collect()
}

#[test]
fn surface_burst_matches_swisdak_1994_within_one_percent() {
    // P_so: Swisdak's fit starts at 0.2 m/kg^1/3; P_r and i_r at 0.06 (the K-B limit 0.0674).
    for z in log_grid(0.2, 40.0, 60) {
        let b = kb(Burst::Surface, z);
        let e = b.p_so / 1e3 / swisdak_pso(z) - 1.0;
        assert!(
            e.abs() < 0.01,
            "P_so at Z = {z}: K-B {} vs Swisdak {} kPa ({:.2} %)",
            b.p_so / 1e3,
            swisdak_pso(z),
            100.0 * e
        );
    }
    for z in log_grid(0.07, 40.0, 60) {
        let b = kb(Burst::Surface, z);
        let e = b.p_r / 1e3 / swisdak_pr(z) - 1.0;
        assert!(e.abs() < 0.01, "P_r at Z = {z}: {:.2} %", 100.0 * e);
        // 1 kg: i_r in Pa·s = kPa·ms.
        let e = b.i_r / swisdak_ir(z) - 1.0;
        assert!(e.abs() < 0.01, "i_r at Z = {z}: {:.2} %", 100.0 * e);
    }
}

#[test]
fn surface_arrival_time_matches_swisdak_1994() {
    // Arrival times: two fits of the same data, like the pressures; the same 1 %.
    let mut worst: f64 = 0.0;
    for z in log_grid(0.07, 40.0, 60) {
        let b = kb(Burst::Surface, z);
        let e = b.t_a * 1e3 / swisdak_ta(z) - 1.0;
        worst = worst.max(e.abs());
        assert!(
            e.abs() < 0.01,
            "t_a at Z = {z}: {} vs {} ms ({:.2} %)",
            b.t_a * 1e3,
            swisdak_ta(z),
            100.0 * e
        );
    }
    eprintln!("t_a: worst deviation from Swisdak {:.2} %", 100.0 * worst);
}

#[test]
fn reflected_pressure_obeys_rankine_hugoniot_at_moderate_range() {
    // Weak to moderate shocks (P_so ≲ 2 bar, Z ≥ 2 m/kg^1/3): air is ideal with γ = 1.4 and
    // the normal reflection relation holds; K-B's P_r agrees within "about 1 %"
    // (docs/verification.md §4.3). Over this grid the worst case is 1.2 % (free air: the ripple of
    // the two independent high-order fits of P_so and P_r), so the bound is 1.5 % pointwise
    // and 0.75 % on the mean (0.51 % free air). Closer in, real-gas effects raise P_r
    // above the ideal-gas value (+10 % at Z = 0.5), which this test would catch.
    for burst in [Burst::FreeAir, Burst::Surface] {
        let (mut worst, mut sum, mut n): (f64, f64, f64) = (0.0, 0.0, 0.0);
        for z in log_grid(2.0, 40.0, 40) {
            let b = kb(burst, z);
            let rh = rankine_hugoniot_reflection(b.p_so, P_AMBIENT);
            let e = b.p_r / rh - 1.0;
            assert!(
                e.abs() < 0.015,
                "{burst:?} Z = {z}: P_r {} vs R-H {} ({:.2} %)",
                b.p_r,
                rh,
                100.0 * e
            );
            assert!(
                b.p_r > 2.0 * b.p_so,
                "reflection factor above the acoustic 2"
            );
            worst = worst.max(e.abs());
            sum += e.abs();
            n += 1.0;
        }
        eprintln!(
            "{burst:?}: R-H worst {:.2} %, mean {:.2} %",
            100.0 * worst,
            100.0 * sum / n
        );
        assert!(sum / n < 0.0075);
    }
}

#[test]
fn check_values_of_verification_4_4() {
    // Free air: 600 MPa at Z = 0.0556, 622 MPa at the lower limit 0.0531; surface burst 600
    // MPa at 0.0797, 733 MPa at 0.0674; free air i_r(0.0556) = 72.7 kPa·s for 1 kg; free-air
    // P_r(Z = 10) = 23.3 kPa (the value a mistranscribed C2 gets wrong, 59.6). 0.5 %: the
    // table's rounding.
    let close = |x: f64, y: f64, what: &str| {
        assert!((x / y - 1.0).abs() < 0.005, "{what}: {x} vs {y}");
    };
    close(
        kb(Burst::FreeAir, 0.0556).p_r,
        600e6,
        "free-air P_r(0.0556)",
    );
    close(
        kb(Burst::FreeAir, 0.0531).p_r,
        622e6,
        "free-air P_r(0.0531)",
    );
    close(kb(Burst::Surface, 0.0797).p_r, 600e6, "surface P_r(0.0797)");
    close(kb(Burst::Surface, 0.0674).p_r, 733e6, "surface P_r(0.0674)");
    close(
        kb(Burst::FreeAir, 0.0556).i_r,
        72.7e3,
        "free-air i_r(0.0556)",
    );
    close(kb(Burst::FreeAir, 10.0).p_r, 23.3e3, "free-air P_r(10)");
}

#[test]
fn cube_root_scaling() {
    // Hopkinson–Cranz: pressures depend on Z only, impulses and times scale with W^{1/3}.
    for burst in [Burst::FreeAir, Burst::Surface] {
        let (a, _) = kingery_bulmash(burst, 1.0, 1.5, RangePolicy::Error).unwrap();
        let (b, _) = kingery_bulmash(burst, 8.0, 3.0, RangePolicy::Error).unwrap();
        let rel = |x: f64, y: f64| (x / y - 1.0).abs();
        assert!(rel(a.p_so, b.p_so) < 1e-12 && rel(a.p_r, b.p_r) < 1e-12);
        assert!(rel(2.0 * a.i_r, b.i_r) < 1e-12 && rel(2.0 * a.i_s, b.i_s) < 1e-12);
        assert!(rel(2.0 * a.t_a, b.t_a) < 1e-12);
        assert!(rel(2.0 * a.t_d.unwrap(), b.t_d.unwrap()) < 1e-12);
    }
}

#[test]
fn monotone_decay_with_distance() {
    for burst in [Burst::FreeAir, Burst::Surface] {
        let (lo, hi) = z_range(burst);
        let zs = log_grid(lo, hi, 200);
        for w in zs.windows(2) {
            let (a, b) = (kb(burst, w[0]), kb(burst, w[1]));
            assert!(
                b.p_so < a.p_so && b.p_r < a.p_r && b.i_r < a.i_r,
                "{burst:?} at Z = {}",
                w[1]
            );
            assert!(b.t_a > a.t_a, "arrival increases with distance");
        }
    }
}

#[test]
fn positive_duration_fits_join_continuously() {
    // The K-B duration fits are three least-squares fits on adjacent ranges (free air, joints
    // at 2.24 and 5.75 ft/lb^1/3) and Swisdak's three (surface, joints at 1.02 and 2.8
    // m/kg^1/3); in the sources they join within about 1 %. 1.5 %. This also pins the sign
    // of C5 of the middle free-air range, mistranscribed in one public copy: the other sign
    // leaves an 8 % step at 2.24 ft/lb^1/3.
    let td = |burst, z: f64| kb(burst, z).t_d.unwrap();
    let ft = demfem::load::blast::M_TO_FT_SCALED;
    for (burst, joints) in [
        (Burst::FreeAir, [2.24 / ft, 5.75 / ft]),
        (Burst::Surface, [1.02, 2.8]),
    ] {
        for j in joints {
            let (a, b) = (td(burst, j * (1.0 - 1e-9)), td(burst, j * (1.0 + 1e-9)));
            assert!(
                (a / b - 1.0).abs() < 0.015,
                "{burst:?} t_d at Z = {j}: {a} vs {b}"
            );
        }
    }
    // Close in, no duration fit: triangle (CONWEP near field).
    assert!(kb(Burst::FreeAir, 0.1).t_d.is_none());
    assert!(kb(Burst::Surface, 0.1).t_d.is_none());
}

#[test]
fn out_of_range_scaled_distance_errors_or_clamps_with_a_warning() {
    for burst in [Burst::FreeAir, Burst::Surface] {
        let (lo, hi) = z_range(burst);
        for z in [0.5 * lo, 2.0 * hi] {
            let e = kingery_bulmash(burst, 1.0, z, RangePolicy::Error).unwrap_err();
            assert!(e.contains("outside the Kingery-Bulmash"), "{e}");
            let (b, w) = kingery_bulmash(burst, 1.0, z, RangePolicy::Clamp).unwrap();
            let limit = if z < lo { lo } else { hi };
            assert!(w.unwrap().contains("clamped"));
            assert_eq!(
                b,
                kb(burst, limit),
                "the clamped value is the limit's, not an extrapolation"
            );
        }
        let (_, w) = kingery_bulmash(burst, 1.0, 1.0, RangePolicy::Clamp).unwrap();
        assert!(w.is_none(), "no warning in range");
    }
    assert!(kingery_bulmash(Burst::FreeAir, 0.0, 1.0, RangePolicy::Clamp).is_err());
    assert!(kingery_bulmash(Burst::FreeAir, 1.0, f64::NAN, RangePolicy::Clamp).is_err());
}

#[test]
fn angle_of_incidence_blending() {
    let (ps, pr) = (1.0e5, 4.5e5);
    assert_eq!(blend(ps, pr, 1.0), pr);
    assert!((blend(ps, pr, 0.0) - ps).abs() < 1e-9);
    assert!((blend(ps, pr, 0.5) - (ps + 0.25 * pr)).abs() < 1e-9);
    assert_eq!(blend(ps, pr, -0.3), ps, "facing away: side-on");
    for k in 0..=90 {
        let c = (k as f64).to_radians().cos();
        assert!(blend(ps, pr, c) >= ps - 1e-9, "P ≥ P_so at {k}°");
    }
}

#[test]
fn face_pulse_carries_the_blended_peak_and_impulse() {
    // A face 2 m from 1 kg, normal towards the charge, then at 60°: the pulse's peak and
    // impulse are the blended K-B values (impulse to 1e-9, the Newton fit's accuracy), its
    // arrival K-B's, its duration K-B's incident duration (or 2I/p for a triangle).
    for burst in [Burst::FreeAir, Burst::Surface] {
        for (dist, deg) in [(2.0, 0.0), (2.0, 60.0), (0.09, 0.0), (8.0, 30.0)] {
            let rad: f64 = f64::to_radians(deg);
            let charge = Charge {
                mass: 1.0,
                position: Vector3::new(0.0, dist, 0.0),
                burst,
            };
            let normal = Vector3::new(rad.sin(), rad.cos(), 0.0);
            let (h, b, _) =
                face_history(&charge, &Vector3::zeros(), &normal, RangePolicy::Error).unwrap();
            let c = rad.cos();
            let (p, i) = (blend(b.p_so, b.p_r, c), blend(b.i_s, b.i_r, c));
            let peak = h.pressure(b.t_a);
            assert!((peak / p - 1.0).abs() < 1e-12, "peak at arrival");
            assert_eq!(
                h.pressure(b.t_a * (1.0 - 1e-9)),
                0.0,
                "nothing before arrival"
            );
            let total = h.impulse(1.0);
            assert!(
                (total / i - 1.0).abs() < 1e-9,
                "{burst:?} {dist} m {deg}°: impulse {total} vs {i}"
            );
            match (h, b.t_d) {
                (History::Friedlander { duration, .. }, Some(td)) => assert_eq!(duration, td),
                (History::Triangle { duration, .. }, None) => {
                    assert!((duration - 2.0 * i / p).abs() < 1e-15)
                }
                (History::Triangle { duration, .. }, Some(td)) => {
                    // p t_d / I ≤ 2: no Friedlander pulse fits; the triangle keeps I.
                    assert!(p * td / i <= 2.0 && (duration - 2.0 * i / p).abs() < 1e-15)
                }
                (h, td) => panic!("unexpected pulse {h:?} with t_d {td:?}"),
            }
        }
    }
}

fn slab() -> Scene {
    Scene::load(Path::new(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/examples/scenes/slab.toml"
    )))
    .unwrap()
}

#[test]
fn charge_field_on_zone_faces() {
    let scene = slab();
    let (world, _) = demfem::scene::build::build(&scene).unwrap();
    let facets = field::zone_facets(&world, 0);
    assert_eq!(facets.len(), 30, "the slab's top face has 30 segments");
    let c = field::area_centroid(&facets);
    assert!((c - Vector3::new(0.6, 0.12, 0.0)).norm() < 1e-12);
    let charge = Charge {
        mass: 2.0,
        position: Vector3::new(0.3, 1.12, 0.0),
        burst: Burst::FreeAir,
    };
    let (area, w) =
        from_charge(&world, "slab", &charge, ZoneRule::Area, RangePolicy::Error).unwrap();
    assert!(w.is_empty());
    let z = &area[0];
    let wsum: f64 = z.terms.iter().map(|t| t.weight).sum();
    assert!((wsum - 1.0).abs() < 1e-12, "area weights sum to 1");
    // Area rule: the zone impulse is the area average of the K-B impulse over the top face,
    // here against a composite Gauss–Legendre reference over x ∈ [0, 1.2] (1200 panels of
    // 8 points: exact to ~1e-12 for this smooth integrand). Tolerance: the quadrature stops
    // at a relative change of QUAD_TOL = 1e-2 per piece, whose midpoint error is then ~1/3 of
    // it; 5e-3 on the zone.
    let gl = [
        (-0.960_289_856_497_536_2, 0.101_228_536_290_376_26),
        (-0.796_666_477_413_626_7, 0.222_381_034_453_374_47),
        (-0.525_532_409_916_329, 0.313_706_645_877_887_3),
        (-0.183_434_642_495_649_8, 0.362_683_783_378_362),
        (0.183_434_642_495_649_8, 0.362_683_783_378_362),
        (0.525_532_409_916_329, 0.313_706_645_877_887_3),
        (0.796_666_477_413_626_7, 0.222_381_034_453_374_47),
        (0.960_289_856_497_536_2, 0.101_228_536_290_376_26),
    ];
    let mut reference = 0.0;
    let panels = 1200;
    let hx = 1.2 / panels as f64;
    for k in 0..panels {
        for (xi, wi) in gl {
            let x = (k as f64 + 0.5 + 0.5 * xi) * hx;
            let (h, _, _) = face_history(
                &charge,
                &Vector3::new(x, 0.12, 0.0),
                &Vector3::y(),
                RangePolicy::Error,
            )
            .unwrap();
            reference += 0.5 * wi * hx * h.impulse(1.0);
        }
    }
    reference /= 1.2;
    assert!(
        (z.impulse(1.0) / reference - 1.0).abs() < 5e-3,
        "zone impulse {} vs reference {reference}",
        z.impulse(1.0)
    );
    // Nearest rule: the quadrature point nearest to the charge, right under it at x = 0.3
    // (within the smallest piece, 1/2^k of a 0.04 m face), one term, normal incidence.
    let (near, _) = from_charge(
        &world,
        "slab",
        &charge,
        ZoneRule::Nearest,
        RangePolicy::Error,
    )
    .unwrap();
    assert_eq!(near[0].terms.len(), 1);
    let (h, _, _) = face_history(
        &charge,
        &Vector3::new(0.3, 0.12, 0.0),
        &Vector3::y(),
        RangePolicy::Error,
    )
    .unwrap();
    assert!((near[0].terms[0].history.impulse(1.0) / h.impulse(1.0) - 1.0).abs() < 1e-3);
    assert!(
        near[0].impulse(1.0) > z.impulse(1.0),
        "nearest face: the conservative choice"
    );
    // Out of range (charge 30 m away for 1 g): an error naming the zone.
    let far = Charge {
        mass: 1e-3,
        position: Vector3::new(0.6, 30.0, 0.0),
        burst: Burst::FreeAir,
    };
    let e = from_charge(&world, "slab", &far, ZoneRule::Area, RangePolicy::Error).unwrap_err();
    assert!(e.contains("load zone top") && e.contains("outside"), "{e}");
    let (_, w) = from_charge(&world, "slab", &far, ZoneRule::Area, RangePolicy::Clamp).unwrap();
    assert_eq!(w.len(), 1, "one warning per zone");
}

#[test]
fn gauge_field_mapping_on_a_hand_made_field() {
    // Two gauges above the top zone's area centroid (0.6, 0.12): A at 0.4 m, B at 0.2 m, so
    // the inverse-distance-squared weights are 1/0.16 : 1/0.04 = 0.2 : 0.8. A ramps to 100 kPa
    // at 1 ms, B is a 200 kPa triangle peaking at 0.5 ms; a third gauge listed later with
    // interleaved rows tests the grouping by position.
    let csv = "x,y,z,t,p\n\
               0.6,0.52,0,0,0\n\
               0.6,0.32,0,0,0\n\
               0.6,0.52,0,1e-3,1e5\n\
               0.6,0.32,0,5e-4,2e5\n\
               0.6,0.32,0,1e-3,0\n";
    let gauges = parse_gauges(csv, "hand.csv").unwrap();
    assert_eq!(gauges.len(), 2);
    let scene = slab();
    let (world, _) = demfem::scene::build::build(&scene).unwrap();
    let idw = from_gauges(&world, &gauges, GaugeRule::InverseDistance);
    let z = &idw[0];
    let w: Vec<f64> = z.terms.iter().map(|t| t.weight).collect();
    assert!(
        (w[0] - 0.2).abs() < 1e-12 && (w[1] - 0.8).abs() < 1e-12,
        "{w:?}"
    );
    // Linear interpolation in time: at 0.25 ms, A = 25 kPa, B = 100 kPa.
    assert!((z.pressure(2.5e-4) - (0.2 * 2.5e4 + 0.8 * 1e5)).abs() < 1e-6);
    assert!((z.pressure(7.5e-4) - (0.2 * 7.5e4 + 0.8 * 1e5)).abs() < 1e-6);
    // Impulse: A 50 Pa·s, B 100 Pa·s by 1 ms.
    assert!((z.impulse(1e-3) - (0.2 * 50.0 + 0.8 * 100.0)).abs() < 1e-9);
    // After the last sample a gauge reads zero.
    assert_eq!(z.pressure(1.1e-3), 0.0);
    // Nearest: B alone.
    let near = from_gauges(&world, &gauges, GaugeRule::Nearest);
    assert_eq!(near[0].terms.len(), 1);
    assert_eq!(near[0].pressure(5e-4), 2e5);
    // A gauge on the centroid takes it alone.
    let on = parse_gauges("x,y,z,t,p\n0.6,0.12,0,0,7\n0.6,0.2,0,0,9\n", "on.csv").unwrap();
    assert_eq!(
        gauge_weights(
            &on,
            &Vector3::new(0.6, 0.12, 0.0),
            GaugeRule::InverseDistance
        ),
        vec![1.0, 0.0]
    );
}

#[test]
fn bad_gauge_files_are_refused_with_the_reason() {
    for (csv, needle) in [
        ("", "empty file"),
        ("x,y,t,p\n0,0,0,1\n", "no column z"),
        (
            "x,y,z,t,p\n0,0,0,1e-3,1\n0,0,0,1e-4,1\n",
            "does not increase",
        ),
        ("x,y,z,t,p\n0,0,0,0,-5\n", "must be ≥ 0"),
        ("x,y,z,t,p\n0,0,0,abc,1\n", "is not a number"),
        ("x,y,z,t,p\n", "no samples"),
        ("x,y,z,t,p\n0,0,0,0,inf\n", "not finite"),
    ] {
        let e = parse_gauges(csv, "g.csv").unwrap_err();
        assert!(e.contains(needle) && e.starts_with("g.csv"), "{csv:?}: {e}");
    }
}

#[test]
fn field_round_trips_through_its_toml() {
    let scene = slab();
    let charge = Charge {
        mass: 1.0,
        position: Vector3::new(0.6, 0.6, 0.0),
        burst: Burst::Surface,
    };
    let (f, _) = field::for_scene(
        &scene,
        &field::FieldSource::Charge(charge, ZoneRule::Area, RangePolicy::Error),
    )
    .unwrap();
    let back = field::LoadField::parse(&f.to_toml().unwrap()).unwrap();
    assert_eq!(back, f, "bit-equal after TOML (shortest round-trip floats)");
}

#[test]
fn zone_outputs_follow_a_rigid_motion() {
    // A free FEM block moving down at 1 m/s: its top zone (outward normal +y) has normal
    // velocity −1 m/s and normal displacement −t exactly (no load, no deformation); its bottom
    // zone (normal −y) +1 m/s and +t.
    let text = r#"
[scene]
name = "moving"
dimension = 2
end_time = 1e-4
output_interval = 1e-5
[solver]
bulk_viscosity = { linear = 0.0, quadratic = 0.0 }
[[material]]
name = "steel"
density = 7800.0
young = 200e9
poisson = 0.3
[[body]]
name = "b"
material = "steel"
method = "fem"
mesh = { generator = "rectangle", origin = [0.0, 0.0], size = [0.2, 0.1], cells = [4, 2] }
initial_velocity = [0.0, -1.0]
[[zone]]
name = "top"
body = "b"
faces = { above = 0.1 }
[[zone]]
name = "bottom"
body = "b"
faces = { below = 0.0 }
"#;
    let scene = Scene::parse(text, Path::new("moving.toml")).unwrap();
    let (mut world, _) = demfem::scene::build::build(&scene).unwrap();
    let mut st = demfem::Stepper::new();
    st.advance(&mut world, 1e-4).unwrap();
    let o: std::collections::HashMap<String, f64> = world.outputs().into_iter().collect();
    let t = world.time;
    let close = |k: &str, v: f64| {
        let x = o[k];
        assert!(
            (x - v).abs() < 1e-12 * v.abs().max(1.0),
            "{k} = {x}, expected {v}"
        );
    };
    close("load.top.normalVelocity", -1.0);
    close("load.bottom.normalVelocity", 1.0);
    close("load.top.normalDisplacement", -t);
    close("load.bottom.normalDisplacement", t);
}

#[test]
fn load_fmu_model_description_declares_its_outputs() {
    use fmi_schema::fmi3::Fmi3ModelDescription;
    let scene = slab();
    let charge = Charge {
        mass: 1.0,
        position: Vector3::new(0.6, 0.6, 0.0),
        burst: Burst::FreeAir,
    };
    let (f, _) = field::for_scene(
        &scene,
        &field::FieldSource::Charge(charge, ZoneRule::Area, RangePolicy::Error),
    )
    .unwrap();
    let token = demfem::fmi::token::token(&f.to_toml().unwrap());
    let xml = demfem::package::load_model_description(&f, &token).unwrap();
    let md: Fmi3ModelDescription = fmi_schema::deserialize(&xml).unwrap();
    let vars: Vec<(u32, String)> = md
        .model_variables
        .iter_abstract()
        .map(|v| (v.value_reference(), v.name().to_string()))
        .collect();
    // The structure FMU's input load.top.pressure has value reference 1000: the same here.
    assert!(
        vars.contains(&(1000, "load.top.pressure".into())),
        "{vars:?}"
    );
    assert!(
        vars.contains(&(2000, "load.top.impulse".into())),
        "{vars:?}"
    );
    // Time, the two outputs of the one zone and the five charge parameters (issue 19.1).
    assert_eq!(vars.len(), 8, "{vars:?}");
    for (vr, name) in [
        (1, "charge.mass"),
        (2, "charge.x"),
        (3, "charge.y"),
        (4, "charge.z"),
        (5, "charge.burst"),
    ] {
        assert!(vars.contains(&(vr, name.into())), "{vars:?}");
    }
    assert!(
        xml.contains(r#"unit="Pa.s""#) && xml.contains(r#"providesIntermediateUpdate="false""#)
    );
}

/// Issue 22.2: near-field loading. A 1 kg free-air charge 0.3 m above the centre of a 4 m ×
/// 4 m plate (Z = 0.3 m/kg^⅓: faces of the coarse mesh, 1 m × 1 m halves, are three times the
/// stand-off): the total impulse ∫ i dA on the plate from the load field (zone impulse × zone
/// area) is within 2 % (the issue's bound) of a fine reference integration, for a coarse and
/// a fine mesh alike. Reference: polar integration about the foot of the charge, 4000 × 720
/// midpoint cells over the plate (radial cells 1 mm near the foot; converged to < 1e-4, the
/// integrand is smooth in r).
#[test]
fn near_field_plate_impulse_is_mesh_independent() {
    let charge = Charge {
        mass: 1.0,
        position: Vector3::new(2.0, 2.0, 0.5),
        burst: Burst::FreeAir,
    };
    let i_at = |x: f64, y: f64| {
        let (h, _, _) = face_history(
            &charge,
            &Vector3::new(x, y, 0.2),
            &Vector3::z(),
            RangePolicy::Error,
        )
        .unwrap();
        h.impulse(1.0)
    };
    // Polar reference over the square [0, 4]²: for each angle, r from 0 to the square's edge.
    let (na, nr) = (720, 4000);
    let mut reference = 0.0;
    for a in 0..na {
        let th = (a as f64 + 0.5) * std::f64::consts::TAU / na as f64;
        let (c, s) = (th.cos(), th.sin());
        let rmax = (2.0 / c.abs().max(1e-300)).min(2.0 / s.abs().max(1e-300));
        let dr = rmax / nr as f64;
        for k in 0..nr {
            let r = (k as f64 + 0.5) * dr;
            reference += i_at(2.0 + r * c, 2.0 + r * s) * r * dr;
        }
    }
    reference *= std::f64::consts::TAU / na as f64;
    for cells in [2, 8] {
        let text = format!(
            r#"
[scene]
name = "plate"
dimension = 3
end_time = 1e-3
output_interval = 1e-4
[[material]]
name = "concrete"
density = 2400.0
young = 30e9
poisson = 0.2
[[body]]
name = "plate"
material = "concrete"
method = "fem"
mesh = {{ generator = "box", origin = [0.0, 0.0, 0.0], size = [4.0, 4.0, 0.2], cells = [{cells}, {cells}, 1] }}
[[zone]]
name = "top"
body = "plate"
faces = {{ above = 0.2 }}
"#
        );
        let sc = Scene::parse(&text, Path::new("plate.toml")).unwrap();
        let (world, _) = demfem::scene::build::build(&sc).unwrap();
        let area = world.zones[0].area();
        assert!((area - 16.0).abs() < 1e-9, "zone area {area}");
        let (z, _) =
            from_charge(&world, "plate", &charge, ZoneRule::Area, RangePolicy::Error).unwrap();
        let total = z[0].impulse(1.0) * area;
        // What the old centroid sampling gave (one point per face), for the record.
        let centroid: f64 = field::zone_facets(&world, 0)
            .iter()
            .map(|(c, a)| i_at(c.x, c.y) * a.norm())
            .sum();
        println!(
            "plate {cells}×{cells}: {} terms, ∫i dA = {total:.5e} N·s (reference {reference:.5e}, {:+.3} %); face centroids {centroid:.5e} ({:+.1} %)",
            z[0].terms.len(),
            100.0 * (total / reference - 1.0),
            100.0 * (centroid / reference - 1.0)
        );
        assert!(
            (total / reference - 1.0).abs() < 0.02,
            "{cells}×{cells} mesh: {total} vs {reference}"
        );
    }
}

/// Issue 22.3: a load that arrives after the end time, or peaks below the floor, is named with
/// its numbers. 1 kg 30 m above the slab arrives at ≈ 80 ms (K-B t_a at Z = 30), long after
/// the slab's 1 ms end; 1 kg 0.6 m above it arrives at ≈ 0.2 ms with a peak of MPa, checked
/// against floors below and above its peak.
#[test]
fn weak_loads_are_named_with_their_numbers() {
    let scene = slab();
    let field_of = |mass: f64, y: f64| {
        let c = Charge {
            mass,
            position: Vector3::new(0.6, y, 0.0),
            burst: Burst::FreeAir,
        };
        let src = field::FieldSource::Charge(c, ZoneRule::Area, RangePolicy::Error);
        field::for_scene(&scene, &src).unwrap().0
    };
    let far = field_of(1.0, 30.0);
    let w = far.weak_load_warnings(field::PEAK_FLOOR);
    assert_eq!(w.len(), 1, "{w:?}");
    assert!(
        w[0].contains("load zone top") && w[0].contains("end time 1.0000e-3"),
        "{w:?}"
    );
    let near = field_of(1.0, 0.72);
    let peak = near.zones[0].sampled_peak(near.end_time, 20000);
    assert!(near.weak_load_warnings(field::PEAK_FLOOR).is_empty());
    let w = near.weak_load_warnings(2.0 * peak);
    assert_eq!(w.len(), 1);
    assert!(w[0].contains("below the floor"), "{w:?}");
    assert!(field::report_weak_load(&far, field::PEAK_FLOOR, true).is_err());
    assert!(field::report_weak_load(&near, field::PEAK_FLOOR, true).is_ok());
    // The field records the slab's bounding box for the callers' position checks.
    let b = near.bounds.expect("bounds");
    assert_eq!(b, [[0.0, 0.0, 0.0], [1.2, 0.12, 0.0]]);
}
