//! Oracles: FEM-DT-1, FEM-DT-2, FEM-BAR-1..4, FEM-MOD-1, FEM-MOD-2, FEM-TIME-ORDER (§1.4), FEM-PT, FEM-EN-1, FEM-EN-2, STB-8, FEM-TR.
//!
//! Verification of the explicit FEM against the oracles of docs/verification.md §1: element critical
//! step (FEM-DT-1), 1D bar waves on a one-row strip (FEM-BAR-1, -3, -4), roller-box modes
//! (FEM-MOD-1), patch tests (FEM-PT), shadow energy and energy balance (FEM-EN-1, -2), variable
//! time step (STB-8) and the Tresca criterion (FEM-TR).
//!
//! Run in release: `cargo test --release --test fem_verification -- --nocapture` prints every
//! measured value next to its oracle. Every tolerance is the one of docs/verification.md (or of the
//! test plan) and is stated at its assertion.
//!
//! Geometry comes from the hand-built meshes of `tests/common` (not from the generators under
//! test). The 1D bar oracles are applied to a one-row strip of right-diagonal triangles with
//! ν = 0, whose interior columns are exactly the 1D lumped chain; the loaded end is placed in
//! the middle of a symmetric strip because a free end column of such a strip is not (see
//! `bar`).
//!
//! Findings while writing these tests (the oracles are unchanged):
//! * FEM-BAR-3's [R] table was made with the traction applied as the point value p(tⁿ) at
//!   each step (reproduced here to all printed digits). The code applies the step average
//!   over [tⁿ − Δt/2, tⁿ + Δt/2] (exact impulse, §4.5), which is second order as well and
//!   25 % (C = 1) to 1 % (C = 0.5) more accurate; both are tested.
//! * The one-row strip's own critical step is 0.69 h/c, below the chain's h/c.

mod common;

use common::*;
use demfem::fem::{tresca, Elastic, Plane};
use demfem::load::History;
use demfem::step::{prime, Stepper};
use demfem::world::{Source, World};
use nalgebra::{DMatrix, DVector, Matrix3, Vector3};
use std::f64::consts::PI;

// ---------------------------------------------------------------------------------------------
// FEM-DT-1: element critical step
// ---------------------------------------------------------------------------------------------

/// Exact element quantities of one simplex.
struct ElementStep {
    /// Exact critical step 2/ω_e of the lumped-mass element (s).
    exact: f64,
    /// The code's stable step `Fem::stable_dt` (s).
    code: f64,
    /// Safe length L_e from the altitudes, computed here independently (m).
    length: f64,
    /// The code's L_e (m).
    code_length: f64,
    /// Wave speed (m/s).
    c: f64,
    /// Minimum altitude h_min (2A/L_max or 3V/A_max), m.
    h_min: f64,
}

/// Builds a one-element Fem on `x` (3 or 4 nodes, either orientation), assembles its stiffness
/// through the code's internal-force kernel and solves the lumped-mass eigenproblem exactly.
fn element_step(x: &[Vector3<f64>], nu: f64, plane: Plane) -> ElementStep {
    let dim = x.len() - 1;
    let cell = if dim == 2 {
        [0, 1, 2, NONE]
    } else {
        [0, 1, 2, 3]
    };
    let grid = Grid {
        nodes: x.to_vec(),
        cells: vec![cell],
    };
    let (rho, young) = (2400.0, 30e9);
    let mut fem = fem_of(
        dim,
        &grid,
        Elastic::new(rho, young, nu, dim, plane),
        1.0,
        no_viscosity(),
    );
    fem.internal_forces(false);
    // Measure and altitudes, independently of simplex_geometry.
    let (measure, alt): (f64, Vec<f64>) = if dim == 2 {
        let a = 0.5 * ((x[1] - x[0]).cross(&(x[2] - x[0]))).norm();
        let alt = (0..3)
            .map(|i| 2.0 * a / (x[(i + 1) % 3] - x[(i + 2) % 3]).norm())
            .collect();
        (a, alt)
    } else {
        let v = tet_volume(&x[0], &x[1], &x[2], &x[3]).abs();
        let alt = (0..4)
            .map(|i| {
                let o: Vec<Vector3<f64>> = (0..4).filter(|&j| j != i).map(|j| x[j]).collect();
                3.0 * v / (0.5 * (o[1] - o[0]).cross(&(o[2] - o[0])).norm())
            })
            .collect();
        (v, alt)
    };
    let n = (dim + 1) as f64;
    // Lumped mass ρV/n on every node (V > 0 for either orientation).
    for &m in &fem.mass {
        assert!(
            (m - rho * measure / n).abs() <= 1e-12 * rho * measure / n,
            "lumped mass {m} is not ρV/n = {}",
            rho * measure / n
        );
    }
    let inv_alt2: f64 = alt.iter().map(|h| 1.0 / (h * h)).sum();
    let length = 2.0 / (n * inv_alt2).sqrt();
    let h_min = alt.iter().copied().fold(f64::INFINITY, f64::min);
    let k = stiffness(&fem);
    let nd = k.nrows();
    let a = DMatrix::from_fn(nd, nd, |i, j| {
        k[(i, j)] / (fem.mass[i / dim] * fem.mass[j / dim]).sqrt()
    });
    let w2 = a.symmetric_eigen().eigenvalues.max();
    ElementStep {
        exact: 2.0 / w2.sqrt(),
        code: fem.stable_dt(),
        length,
        code_length: fem.elems[0].length,
        c: fem.materials[0].wave_speed,
        h_min,
    }
}

/// Asserts the two FEM-DT-1 bounds for one element; returns ω_e²/(c² n Σ|∇N_I|²) = (L_e ω_e/2c)².
fn check_element_bounds(x: &[Vector3<f64>], nu: f64, plane: Plane, what: &str) -> f64 {
    let s = element_step(x, nu, plane);
    // The code's L_e is the formula 2/√(n Σ 1/h_I²) (round-off only).
    assert!(
        (s.code_length - s.length).abs() <= 1e-12 * s.length,
        "{what}: code L_e = {} but 2/√(nΣ1/h²) = {}",
        s.code_length,
        s.length
    );
    // Oracle: Δt_code ≤ 2/ω_e (strict: no shape tested comes closer than 2e-5 to the bound).
    assert!(
        s.code <= s.exact,
        "{what} ν={nu}: code Δt {} > exact 2/ω_e {}",
        s.code,
        s.exact
    );
    // Oracle: L_e/c ≤ (2/ω_e)(1 + 1e-12).
    assert!(
        s.length / s.c <= s.exact * (1.0 + 1e-12),
        "{what} ν={nu}: L_e/c {} > 2/ω_e {}",
        s.length / s.c,
        s.exact
    );
    (s.length / s.c / s.exact).powi(2)
}

/// A named test shape with its table row (Δt_exact·c/h_min at ν = 0.2, 0.3, 0.45).
type Shape = (&'static str, Vec<Vector3<f64>>, [f64; 3]);

fn v3(x: f64, y: f64, z: f64) -> Vector3<f64> {
    Vector3::new(x, y, z)
}

#[test]
fn fem_dt_1_element_critical_step() {
    let s3 = 3f64.sqrt();
    // The 7 shapes of docs/verification.md §1.1 with the [R] values of Δt_exact·c/h_min for
    // ν = 0.2, 0.3, 0.45 (plane strain for the CST). The needle is the right triangle with legs
    // 1 and 5; the sliver is the flat tet (0,0,0), (1,0,0), (0,1,0), (1,1,0.1) (these reproduce
    // the table; the regular tet is written with its vertices in clockwise order on purpose).
    let shapes: Vec<Shape> = vec![
        (
            "CST equilateral",
            vec![v3(0.0, 0.0, 0.0), v3(1.0, 0.0, 0.0), v3(0.5, s3 / 2.0, 0.0)],
            [0.843, 0.789, 0.699],
        ),
        (
            "CST right isosceles",
            vec![v3(0.0, 0.0, 0.0), v3(1.0, 0.0, 0.0), v3(0.0, 1.0, 0.0)],
            [0.929, 0.907, 0.845],
        ),
        (
            "CST needle (aspect 5)",
            vec![v3(0.0, 0.0, 0.0), v3(5.0, 0.0, 0.0), v3(0.0, 1.0, 0.0)],
            [0.828, 0.826, 0.820],
        ),
        (
            "tet regular",
            vec![
                v3(1.0, 1.0, 1.0),
                v3(-1.0, 1.0, -1.0),
                v3(1.0, -1.0, -1.0),
                v3(-1.0, -1.0, 1.0),
            ],
            [0.707, 0.636, 0.533],
        ),
        (
            "tet tri-rectangular corner",
            vec![
                v3(0.0, 0.0, 0.0),
                v3(1.0, 0.0, 0.0),
                v3(0.0, 1.0, 0.0),
                v3(0.0, 0.0, 1.0),
            ],
            [0.848, 0.818, 0.741],
        ),
        (
            "tet Kuhn (cube/6)",
            vec![
                v3(0.0, 0.0, 0.0),
                v3(1.0, 0.0, 0.0),
                v3(1.0, 1.0, 0.0),
                v3(1.0, 1.0, 1.0),
            ],
            [0.732, 0.691, 0.609],
        ),
        (
            "tet sliver",
            vec![
                v3(0.0, 0.0, 0.0),
                v3(1.0, 0.0, 0.0),
                v3(0.0, 1.0, 0.0),
                v3(1.0, 1.0, 0.1),
            ],
            [0.504, 0.504, 0.503],
        ),
    ];
    println!("FEM-DT-1  Δt_exact·c/h_min (measured | table), and Δt_code/Δt_exact");
    for (name, x, table) in &shapes {
        let mut line = format!("  {name:<28}");
        for (k, &nu) in [0.2, 0.3, 0.45].iter().enumerate() {
            let s = element_step(x, nu, Plane::Strain);
            let r = s.exact * s.c / s.h_min;
            line += &format!(
                "  ν={nu}: {r:.4} | {:.3} (code/exact {:.4})",
                table[k],
                s.code / s.exact
            );
            // Oracle: the [R] table, to 2e-3 (it is printed to 3 digits).
            assert!(
                (r - table[k]).abs() <= 2e-3,
                "{name} ν={nu}: Δt_exact·c/h_min = {r:.5}, table {}",
                table[k]
            );
        }
        println!("{line}");
        for &nu in &[0.0, 0.2, 0.3, 0.45, 0.49] {
            check_element_bounds(x, nu, Plane::Strain, name);
            if x.len() == 3 {
                check_element_bounds(x, nu, Plane::Stress, name);
            }
        }
    }
    // 100 random triangles and 100 random tets (random orientation, random size and place),
    // rejecting only near-degenerate ones (h_min below 2 % of the longest edge).
    let mut rng = Rng::new(20240601);
    let mut made = [0usize; 2];
    let mut ratio = [[f64::INFINITY, 0.0f64]; 2];
    for dim in [2usize, 3] {
        while made[dim - 2] < 100 {
            let scale = rng.range(0.01, 10.0);
            let x: Vec<Vector3<f64>> = (0..=dim)
                .map(|_| {
                    let z = if dim == 3 { rng.range(-1.0, 1.0) } else { 0.0 };
                    v3(rng.range(-1.0, 1.0), rng.range(-1.0, 1.0), z) * scale + v3(3.0, -2.0, 0.5)
                })
                .collect();
            let lmax = (0..=dim)
                .flat_map(|i| (0..=dim).map(move |j| (i, j)))
                .map(|(i, j)| (x[i] - x[j]).norm())
                .fold(0.0, f64::max);
            let s = element_step(&x, 0.3, Plane::Strain);
            if s.h_min < 0.02 * lmax {
                continue;
            }
            made[dim - 2] += 1;
            for &nu in &[0.0, 0.2, 0.3, 0.45, 0.49] {
                let planes: &[Plane] = if dim == 2 {
                    &[Plane::Strain, Plane::Stress]
                } else {
                    &[Plane::Strain]
                };
                for &p in planes {
                    let r = check_element_bounds(
                        &x,
                        nu,
                        p,
                        if dim == 2 { "random tri" } else { "random tet" },
                    );
                    let rr = &mut ratio[dim - 2];
                    rr[0] = rr[0].min(r);
                    rr[1] = rr[1].max(r);
                }
            }
        }
    }
    println!(
        "  random: ω_e²/(c² n Σ|∇N|²) ∈ [{:.4}, {:.12}] (CST), [{:.4}, {:.12}] (tet); \
         [R]: [0.50, 1.000] CST, [0.40, 1.000] tet; bound: ≤ 1 + 1e-12",
        ratio[0][0], ratio[0][1], ratio[1][0], ratio[1][1]
    );
}

// ---------------------------------------------------------------------------------------------
// FEM-BAR: 1D bar on a one-row strip
// ---------------------------------------------------------------------------------------------

/// The bar of docs/verification.md §1.2 (E = ρ = 1, c = 1, N elements of length h, traction at
/// x = 0, end x = L fixed, lumped mass with a half-mass loaded end node), realised in 2D and
/// primed; fixed step C·h/c, no bulk viscosity.
///
/// Two facts of the 2D strip shape this construction (both measured while writing the test):
/// * A one-row strip of right-diagonal triangles is NOT the 1D chain at a free end: the two
///   nodes of the end column get 1/3 and 1/6 of an element's mass (2 and 1 triangles) but
///   equal internal and load forces, so the end column does not move uniformly in y (at C = 1
///   the motion departs at the first step). Interior columns are exact chains (3 triangles per
///   node, equal forces).
/// * The strip's own critical step is 0.69 h/c (ω_max = 2.89 c/h by dense eigensolve; 0.94 h/c
///   even with u_y held), so at C = 0.9 and 1 any departure from y-uniform motion is an
///   unstable mode.
///
/// So the loaded end is put in the middle, by symmetry: a strip on [−L, L] (2N elements, both
/// ends fixed) loaded on its centre column x = 0 by a line load 2σ0·h·t pushing +x. The motion
/// is even in x (u(−x) = u(x)), and the centre column (full mass m, force 2F) obeys exactly the
/// half-mass end equation (m/2)a₀ = F + k(u₁ − u₀) of the chain, while every column is an
/// interior column. The coordinates are integers (h = 1, so L = N and times scale by N): every
/// element has the same exactly represented area, the two nodes of a column get bitwise equal
/// mass and force, u_y stays exactly 0 and the unstable transverse modes are never seeded
/// (`chain_nodes` asserts this). Errors are relative and evaluated on the nodes of one row
/// with x ≥ 0, i.e. on the N + 1 nodes of the chain.
fn bar(n: usize, courant: f64, history: History) -> World {
    let len = n as f64;
    let mut grid = rectangle_right(2 * n, 1, 2.0 * len, 1.0);
    grid.nodes.iter_mut().for_each(|x| x.x -= len);
    let mut fem = fem_of(
        2,
        &grid,
        Elastic::new(1.0, 1.0, 0.0, 2, Plane::Strain),
        1.0,
        no_viscosity(),
    );
    assert!((fem.materials[0].wave_speed - 1.0).abs() < 1e-15);
    for i in [0, 2 * n] {
        fem.fixed[node2(2 * n, i, 0)] = true;
        fem.fixed[node2(2 * n, i, 1)] = true;
    }
    let mut w = world_of(fem, 1.0);
    let face = [
        node2(2 * n, n, 0) as u32,
        node2(2 * n, n, 1) as u32,
        u32::MAX,
    ];
    // The two half-bars' end faces (normal −x, length h = 1, thickness 1) on one column.
    w.zones
        .push(zone("centre", vec![(face, v3(-2.0, 0.0, 0.0))], history));
    w.settings.dt_fixed = Some(courant);
    prime(&mut w);
    w
}

/// Exact bar displacement for a left-end traction of impulse S(τ) = `impulse(τ)`:
/// u = S(t − x/c)/(ρc) − S(t − (2L − x)/c)/(ρc) (the fixed end reflects with odd symmetry),
/// valid for 0 ≤ x ≤ L, t < 2L/c (ρ = c = 1).
fn bar_exact(impulse: &dyn Fn(f64) -> f64, len: f64, x: f64, t: f64) -> f64 {
    let s = |tau: f64| if tau > 0.0 { impulse(tau) } else { 0.0 };
    s(t - x) - s(t - (2.0 * len - x))
}

/// The chain's nodes (bottom row, x ≥ 0) as (x, u_x); asserts that the strip moved as the
/// chain: u_y = 0, top = bottom and u(−x) = u(x), all bitwise.
fn chain_nodes(w: &World) -> Vec<(f64, f64)> {
    let f = w.fem.as_ref().unwrap();
    let nx = f.x0.len() / 2 - 1;
    let n = nx / 2;
    for i in 0..=nx {
        let (b, t) = (f.u[node2(nx, i, 0)], f.u[node2(nx, i, 1)]);
        let m = f.u[node2(nx, nx - i, 0)];
        assert!(
            b.y == 0.0 && t.y == 0.0 && b.x == t.x && b.x == m.x,
            "column {i} left the chain motion: bottom {b:?}, top {t:?}, mirror {m:?}"
        );
    }
    (n..=nx)
        .map(|i| (f.x0[node2(nx, i, 0)].x, f.u[node2(nx, i, 0)].x))
        .collect()
}

/// Max |u_x − u_exact| and max |u_exact| over the chain's nodes.
fn bar_errors(w: &World, exact: &dyn Fn(f64) -> f64) -> (f64, f64) {
    let (mut ex, mut um) = (0.0f64, 0.0f64);
    for (x, u) in chain_nodes(w) {
        let ue = exact(x);
        ex = ex.max((u - ue).abs());
        um = um.max(ue.abs());
    }
    (ex, um)
}

#[test]
fn fem_bar_1_step_load_courant_one_is_nodally_exact() {
    let (n, sigma0) = (100usize, 1.0);
    let len = n as f64;
    let mut w = bar(
        n,
        1.0,
        History::Step {
            value: sigma0,
            arrival: 0.0,
        },
    );
    let dt = 1.0;
    let mut stepper = Stepper::new();
    let impulse = |tau: f64| sigma0 * tau;
    let (mut worst_before, mut worst_after) = (0.0f64, 0.0f64);
    let mut at_half = f64::NAN;
    // Levels t_k = k Δt, k = 1 … 2N − 1: before (k ≤ N) and after the reflection at the
    // fixed end, until the reflected front is back at the loaded end (t = 2L/c).
    for k in 1..2 * n {
        stepper.subcycle(&mut w, dt).unwrap();
        let t = k as f64 * dt;
        let (ex, um) = bar_errors(&w, &|x| bar_exact(&impulse, len, x, t));
        let rel = ex / um;
        if k <= n {
            worst_before = worst_before.max(rel);
        } else {
            worst_after = worst_after.max(rel);
        }
        if k == n / 2 {
            at_half = rel;
            assert!((w.time - 0.5 * len).abs() < 1e-12 * len);
        }
    }
    println!(
        "FEM-BAR-1  C=1, N={n}: max|u−u_ex|/u_max at t=0.5 L/c: {at_half:.2e}; over all levels \
         t_k = kΔt ≤ L/c: {worst_before:.2e}; L/c < t_k < 2L/c (reflected): {worst_after:.2e}; \
         oracle 0, tol 1e-12"
    );
    // Oracle: nodally exact d'Alembert at C = 1, 1e-12 relative to u_max.
    assert!(at_half <= 1e-12, "t = 0.5 L/c: relative error {at_half:e}");
    // The discrete d'Alembert argument (u_j^{n+1} = u_{j+1}^n + u_{j−1}^n − u_j^{n−1} at C = 1,
    // and the half-mass loaded node with the step-averaged load) holds at every level before
    // the reflected front returns to the loaded end; assert them all.
    assert!(
        worst_before <= 1e-12,
        "t ≤ L/c: relative error {worst_before:e}"
    );
    assert!(
        worst_after <= 1e-12,
        "L/c < t < 2L/c: relative error {worst_after:e}"
    );
}

/// How the cos-bell traction reaches the bar.
#[derive(Clone, Copy, Debug, PartialEq)]
enum Loading {
    /// The [R] reference algorithm (identified while writing this test: it reproduces the
    /// table to all printed digits): point value p(tⁿ) at every step, set as the held zone
    /// input before each subcycle (the FMU's intermediate-update path), Δt = C·h/c exactly,
    /// k = round(0.6 L/(cΔt)) steps, compared at t_k = kΔt.
    PointValue,
    /// Production: the zone's own `History`, applied as the step average over
    /// [tⁿ − Δt/2, tⁿ + Δt/2] (exact impulse, docs/verification.md §4.5), `advance` over exactly
    /// [0, 0.6 L/c] (so Δt = 0.6L/(k c) ≤ C·h/c).
    StepAverage,
}

/// Relative discrete L2 error of the cos-bell bar at t ≈ 0.6 L/c over the chain's nodes.
fn cos_bell_error(n: usize, courant: f64, loading: Loading) -> f64 {
    let len = n as f64;
    let (sigma0, tw) = (1.0, 0.2 * len);
    let hist = History::CosBell {
        peak: sigma0,
        width: tw,
        arrival: 0.0,
    };
    let mut w = bar(n, courant, hist.clone());
    let mut st = Stepper::new();
    match loading {
        Loading::PointValue => {
            let dt = courant; // h = c = 1
            for _ in 0..(0.6 * len / dt).round() as usize {
                w.zones[0].source = Source::Held(hist.pressure(w.time));
                st.subcycle(&mut w, dt).unwrap();
            }
        }
        Loading::StepAverage => {
            st.advance(&mut w, 0.6 * len).unwrap();
            assert!((w.time - 0.6 * len).abs() < 1e-12 * len);
        }
    }
    let (mut num, mut den) = (0.0, 0.0);
    for (x, u) in chain_nodes(&w) {
        let ue = bar_exact(&|tau| hist.impulse(tau), len, x, w.time);
        num += (u - ue).powi(2);
        den += ue * ue;
    }
    (num / den).sqrt()
}

#[test]
fn fem_bar_3_cos_bell_second_order() {
    let ns = [50usize, 100, 200, 400, 800];
    let table: [(f64, [f64; 5]); 3] = [
        (1.0, [4.96e-3, 1.20e-3, 2.99e-4, 7.47e-5, 1.87e-5]),
        (0.9, [6.04e-3, 1.44e-3, 3.57e-4, 8.91e-5, 2.23e-5]),
        (0.5, [1.45e-2, 3.58e-3, 8.99e-4, 2.26e-4, 5.66e-5]),
    ];
    let x: Vec<f64> = ns[1..].iter().map(|&n| n as f64).collect();
    println!(
        "FEM-BAR-3  relative L2 displacement error at t = 0.6 L/c (measured | table, tol 5 %)"
    );
    for (c, values) in &table {
        for loading in [Loading::PointValue, Loading::StepAverage] {
            let errs: Vec<f64> = ns.iter().map(|&n| cos_bell_error(n, *c, loading)).collect();
            let mut line = format!("  C={c} {loading:?}:");
            for (k, &n) in ns.iter().enumerate() {
                line += &format!("  N={n}: {:.3e} | {:.2e}", errs[k], values[k]);
            }
            let rate = -log_slope(&x, &errs[1..]);
            println!("{line}  rate(N=100…800) {rate:.4} | 2.00 ± 0.05");
            for (k, &n) in ns.iter().enumerate() {
                let r = errs[k] / values[k];
                match loading {
                    // Oracle: the table (the reference algorithm) within 5 %.
                    Loading::PointValue => assert!(
                        (r - 1.0).abs() <= 0.05,
                        "C={c} N={n}: error {:.4e} vs table {:.3e}",
                        errs[k],
                        values[k]
                    ),
                    // The step-averaged load is an algorithm variant (the table does not apply
                    // to it): it must be no less accurate than the reference, within the same 5 %.
                    Loading::StepAverage => assert!(
                        r <= 1.05,
                        "C={c} N={n}: step-average error {:.4e} above the table {:.3e}",
                        errs[k],
                        values[k]
                    ),
                }
            }
            // Oracle: displacement L2 rate 2.00 ± 0.05, for both.
            assert!((rate - 2.0).abs() <= 0.05, "C={c} {loading:?}: rate {rate}");
        }
    }
}

#[test]
fn fem_bar_4_step_load_equipartition() {
    let (n, sigma0) = (400usize, 1.0);
    let t_end = 0.5 * n as f64;
    let mut w = bar(
        n,
        0.9,
        History::Step {
            value: sigma0,
            arrival: 0.0,
        },
    );
    let mut stepper = Stepper::new();
    stepper.advance(&mut w, t_end).unwrap();
    // `world.energy` is the account at the last force evaluation (one step behind `time`):
    // one more subcycle puts it at t = 0.5 L/c.
    let dt = w.dt_prev;
    stepper.subcycle(&mut w, dt).unwrap();
    let e = &w.energy;
    // W_ext = σ0 A u(0, t) = A c t σ0²/E per half-bar with A = h·1 = 1 (E = ρ = c = 1); the
    // strip holds two half-bars (the ratios below are those of one).
    chain_nodes(&w);
    let w_exact = 2.0 * t_end * sigma0 * sigma0;
    let (ke, ie, we) = (e.kinetic / e.external, e.strain / e.external, e.external);
    let bal = (e.kinetic + e.strain - e.external).abs() / e.external;
    println!(
        "FEM-BAR-4  N={n}, C={dt:.4}, t=0.5 L/c: KE/W_ext {ke:.5} | 0.4994–0.4998, IE/W_ext {ie:.5} | \
         0.5000 (tol 1e-3), |KE+IE−W|/W {bal:.2e} | 1.5e-4…6e-4 (tol 1e-3); W_ext/W_exact {:.6}",
        we / w_exact
    );
    // Oracle: KE = IE = W_ext/2 within 1e-3 of W_ext; balance ≤ 1e-3.
    assert!((ke - 0.5).abs() <= 1e-3, "KE/W_ext = {ke}");
    assert!((ie - 0.5).abs() <= 1e-3, "IE/W_ext = {ie}");
    assert!(bal <= 1e-3, "|KE + IE − W_ext|/W_ext = {bal}");
    // The delivered work is the exact one (impulse-exact step load, front within the bar).
    assert!(
        (we / w_exact - 1.0).abs() <= 1e-3,
        "W_ext/W_exact = {}",
        we / w_exact
    );
}

// ---------------------------------------------------------------------------------------------
// Roller box (FEM-MOD-1, FEM-EN-1, STB-8)
// ---------------------------------------------------------------------------------------------

/// Concrete-like material of FEM-MOD-1: E = 30 GPa, ν = 0.25, ρ = 2400, plane strain in 2D.
fn concrete(dim: usize) -> Elastic {
    Elastic::new(2400.0, 30e9, 0.25, dim, Plane::Strain)
}

/// Unit square (2D, right diagonals) or cube (3D, Kuhn tets) with n cells per side and rollers
/// on every face, no bulk viscosity, not primed.
fn roller_world(dim: usize, n: usize) -> World {
    let grid = if dim == 2 {
        rectangle_right(n, n, 1.0, 1.0)
    } else {
        cuboid_kuhn([n; 3], [1.0; 3])
    };
    let mut fem = fem_of(dim, &grid, concrete(dim), 1.0, no_viscosity());
    roller_box(&mut fem, [0.0; 3], [1.0; 3]);
    world_of(fem, 1.0)
}

/// Sets u_x = A sin(πx/L), v = 0 (held components exactly zero); returns the centre node.
fn set_mode(w: &mut World, amp: f64) -> usize {
    let f = w.fem.as_mut().unwrap();
    let mut centre = 0;
    let mid = Vector3::new(0.5, 0.5, if f.dim == 3 { 0.5 } else { 0.0 });
    for i in 0..f.x0.len() {
        f.u[i] = Vector3::zeros();
        if !f.fixed_dof[i][0] {
            f.u[i].x = amp * (PI * f.x0[i].x).sin();
        }
        if (f.x0[i] - mid).norm() < (f.x0[centre] - mid).norm() {
            centre = i;
        }
    }
    centre
}

/// A free-vibration record of one node's u_x.
struct Record {
    t: Vec<f64>,
    u: Vec<f64>,
    /// Max |energy.balanceError| over the run.
    balance: f64,
}

/// Runs the primed world `w` with step `dt(k)` for `steps` subcycles, recording u_x of `node`.
fn run_record(w: &mut World, node: usize, steps: usize, dt: impl Fn(usize) -> f64) -> Record {
    let mut st = Stepper::new();
    let mut r = Record {
        t: vec![w.time],
        u: vec![w.fem.as_ref().unwrap().u[node].x],
        balance: 0.0,
    };
    for k in 0..steps {
        st.subcycle(w, dt(k)).unwrap();
        r.t.push(w.time);
        r.u.push(w.fem.as_ref().unwrap().u[node].x);
        r.balance = r.balance.max(w.energy.balance_error().abs());
    }
    r
}

/// Discrete (lumped chain) frequency of the roller mode: (2c/h) sin(πh/(2L)), L = 1.
fn omega_chain(c: f64, n: usize) -> f64 {
    let h = 1.0 / n as f64;
    2.0 * c / h * (PI * h / 2.0).sin()
}

/// Measures ω of the roller mode on an n-per-side box at a constant step `factor`·Δt_stable
/// over ≥ `periods` periods; returns (ω_h measured, corrected for central differences, ω_h of
/// the chain formula, c_d).
fn roller_mode_omega(dim: usize, n: usize, factor: f64, periods: f64) -> (f64, f64, f64) {
    let mut w = roller_world(dim, n);
    let node = set_mode(&mut w, 1e-4);
    prime(&mut w);
    let dt = factor * w.fem.as_ref().unwrap().stable_dt();
    let c = w.fem.as_ref().unwrap().materials[0].wave_speed;
    let wh = omega_chain(c, n);
    let steps = (periods * 2.0 * PI / wh / dt).ceil() as usize + 2;
    let r = run_record(&mut w, node, steps, |_| dt);
    let cr = zero_crossings(&r.t, &r.u);
    let omega_cd = 2.0 * PI / period(&cr);
    // Central differences give exactly d^n = cos(nθ)φ with θ = 2 asin(ω_hΔt/2) for a modal
    // initial displacement and v⁰ = 0 (the half-step start is consistent), so the analytic
    // correction ω_h = (2/Δt) sin(ω_cd Δt/2) removes the time-integration error exactly.
    let omega = 2.0 / dt * (omega_cd * dt / 2.0).sin();
    (omega, wh, c)
}

#[test]
fn fem_mod_1_roller_box_mode() {
    let table2: [(usize, f64); 4] = [
        (4, -2.550e-2),
        (8, -6.413e-3),
        (16, -1.606e-3),
        (32, -4.015e-4),
    ];
    let table3: [(usize, f64); 2] = [(4, -2.550e-2), (8, -6.413e-3)];
    println!("FEM-MOD-1  ω_h vs (2c_d/h) sin(πh/2L); rel. error vs πc/L (measured | table); Δt = 0.25 Δt_stable, CD-corrected");
    for (dim, table) in [(2usize, &table2[..]), (3, &table3[..])] {
        let mut errs = vec![];
        for &(n, tab) in table {
            let (omega, wh, c) = roller_mode_omega(dim, n, 0.25, 10.5);
            let exact = PI * c;
            let rel_chain = omega / wh - 1.0;
            let rel_exact = omega / exact - 1.0;
            errs.push(-rel_exact);
            println!(
                "  {dim}D n={n:>2}: ω_h/ω_chain − 1 = {rel_chain:+.2e} (tol 1e-3); (ω_h − πc/L)/(πc/L) = \
                 {rel_exact:+.4e} | {tab:+.3e}"
            );
            // Oracle: structured meshes reproduce the chain formula, "1e-3 relative" read as
            // a thousandth of the discretisation error the formula describes (1e-3 of ω
            // itself is 2.5× the whole error at n = 32: the exact πc/L would pass).
            common::oracle::report(
                "FEM-MOD-1",
                &format!("fem_mod_1_roller_box_mode:{dim}D,n={n}"),
                "|ω_h/ω_chain−1| ≤ 1e-3·|table|",
                format!("{:.1e}·|table|", rel_chain.abs() / tab.abs()),
            );
            assert!(
                rel_chain.abs() <= 1e-3 * tab.abs(),
                "{dim}D n={n}: ω_h/ω_chain − 1 = {rel_chain:e}"
            );
            // and the table (the formula, 4 significant digits): 2e-3 of the error.
            assert!(
                (rel_exact / tab - 1.0).abs() <= 2e-3,
                "{dim}D n={n}: {rel_exact:e} vs {tab:e}"
            );
        }
        let ns: Vec<f64> = table.iter().map(|&(n, _)| n as f64).collect();
        let rate = -log_slope(&ns, &errs);
        println!("  {dim}D frequency-error rate {rate:.3} | 2 ± 0.1");
        // Oracle (summary table): rate 2 ± 0.1.
        assert!((rate - 2.0).abs() <= 0.1, "{dim}D rate {rate}");
    }
}

#[test]
fn stb_8_alternating_time_step() {
    let (n, periods) = (8usize, 100.0);
    let run = |alternate: bool| {
        let mut w = roller_world(2, n);
        let node = set_mode(&mut w, 1e-4);
        w.settings.energy_guard = 0.05; // the production guard stays on here
        prime(&mut w);
        let dt = 0.5 * w.fem.as_ref().unwrap().stable_dt();
        let c = w.fem.as_ref().unwrap().materials[0].wave_speed;
        let steps = (periods * 2.0 * PI / omega_chain(c, n) / dt).ceil() as usize + 4;
        let step = move |k: usize| {
            if alternate {
                dt * if k % 2 == 0 { 1.1 } else { 0.9 }
            } else {
                dt
            }
        };
        run_record(&mut w, node, steps, step)
    };
    let (a, b) = (run(false), run(true));
    let (pa, pb) = (
        period(&zero_crossings(&a.t, &a.u)),
        period(&zero_crossings(&b.t, &b.u)),
    );
    let drift = |r: &Record| {
        let p = peak_amplitudes(&r.t, &r.u);
        let k = 5.min(p.len() / 2);
        let first: f64 = p[..k].iter().sum::<f64>() / k as f64;
        let last: f64 = p[p.len() - k..].iter().sum::<f64>() / k as f64;
        (last / first - 1.0, p.len())
    };
    let (da, na) = drift(&a);
    let (db, nb) = drift(&b);
    println!(
        "STB-8  2D n={n}, {periods} periods, Δt = 0.5 Δt_stable ±10 % alternating: period ratio − 1 = \
         {:+.2e} (tol 1e-3); max|balance error| {:.2e} (tol 1e-2; constant Δt {:.2e}); amplitude drift \
         {db:+.2e} over {nb} peaks (tol 1e-2; constant Δt {da:+.2e} over {na})",
        pb / pa - 1.0,
        b.balance,
        a.balance
    );
    // Oracles: period within 1e-3 of the constant-step run, balance < 1 %, drift < 1 %.
    assert!((pb / pa - 1.0).abs() <= 1e-3, "period ratio {}", pb / pa);
    assert!(b.balance < 1e-2, "balance error {}", b.balance);
    assert!(db.abs() < 1e-2, "amplitude drift {db}");
    assert!(da.abs() < 1e-2, "amplitude drift (constant step) {da}");
}

/// Shadow energy H^n = ½(v^{n+½})ᵀMv^{n+½} + ½(dⁿ)ᵀK d^{n+1}, read after a subcycle (then
/// `v` = v^{n+½}, `u` = d^{n+1} and `f_int` = K dⁿ from the code's kernel).
fn shadow_energy(w: &World) -> f64 {
    let f = w.fem.as_ref().unwrap();
    let kin: f64 = f
        .mass
        .iter()
        .zip(&f.v)
        .map(|(m, v)| 0.5 * m * v.norm_squared())
        .sum();
    let pot: f64 = f.u.iter().zip(&f.f_int).map(|(u, k)| 0.5 * u.dot(k)).sum();
    kin + pot
}

#[test]
fn fem_en_1_shadow_energy_conserved() {
    for (dim, n) in [(2usize, 8usize), (3, 3)] {
        let mut w = roller_world(dim, n);
        let mut rng = Rng::new(77 + dim as u64);
        {
            let f = w.fem.as_mut().unwrap();
            for i in 0..f.x0.len() {
                for k in 0..dim {
                    if !f.fixed_dof[i][k] {
                        f.v[i][k] = rng.range(-1.0, 1.0);
                    }
                }
            }
        }
        prime(&mut w);
        let dt = 0.9 * w.fem.as_ref().unwrap().stable_dt();
        let mut st = Stepper::new();
        st.subcycle(&mut w, dt).unwrap();
        let h0 = shadow_energy(&w);
        let (mut worst, mut bal, mut avg) = (0.0f64, 0.0f64, 0.0f64);
        for _ in 1..10_000 {
            st.subcycle(&mut w, dt).unwrap();
            worst = worst.max((shadow_energy(&w) / h0 - 1.0).abs());
            let e = &w.energy;
            bal = bal.max(e.balance_error().abs());
            avg = avg.max(((e.kinetic + e.strain) / e.initial - 1.0).abs());
        }
        println!(
            "FEM-EN-1  {dim}D roller box n={n}, CFL 0.9, 1e4 steps: max|H/H0 − 1| = {worst:.2e} (tol 1e-10); \
             energy.balanceError (shadow kinetic form) up to {bal:.2e}; the averaged-velocity \
             KE + IE oscillates by up to {avg:.2e} of E0 (not conserved: O((ωΔt)²/4), expected)"
        );
        // Oracle: shadow energy conserved to 1e-10.
        assert!(worst <= 1e-10, "{dim}D: max|H/H0 − 1| = {worst:e}");
    }
}

// ---------------------------------------------------------------------------------------------
// FEM-EN-2: loaded, damped run
// ---------------------------------------------------------------------------------------------

#[test]
fn fem_en_2_energy_balance_loaded_damped() {
    // A 1 m × 0.5 m concrete block (plane strain), fixed base, Friedlander pulse (10 MPa,
    // 0.1 ms, b = 1) on the top face, default bulk viscosity, automatic step (0.9 Δt_stable),
    // communication steps of 10 µs, 2 ms in all (≈ 14 wave transits of the height).
    let (nx, ny) = (40usize, 20usize);
    let grid = rectangle_right(nx, ny, 1.0, 0.5);
    let mat = Elastic::new(2400.0, 30e9, 0.2, 2, Plane::Strain);
    let mut fem = fem_of(2, &grid, mat, 1.0, demfem::fem::BulkViscosity::default());
    for i in 0..=nx {
        fem.fixed[node2(nx, i, 0)] = true;
    }
    let mut w = world_of(fem, 1.0);
    let dx = 1.0 / nx as f64;
    let faces = (0..nx)
        .map(|i| {
            let (a, b) = (node2(nx, i, ny) as u32, node2(nx, i + 1, ny) as u32);
            ([a, b, u32::MAX], v3(0.0, dx, 0.0))
        })
        .collect();
    w.zones.push(zone(
        "top",
        faces,
        History::Friedlander {
            peak: 10e6,
            duration: 1e-4,
            decay: 1.0,
            arrival: 0.0,
        },
    ));
    prime(&mut w);
    let mut st = Stepper::new();
    let mut worst = 0.0f64;
    for _ in 0..200 {
        st.advance_with(&mut w, 1e-5, |w, _| {
            if w.steps >= 20 {
                worst = worst.max(w.energy.balance_error().abs());
            }
            true
        })
        .unwrap();
    }
    worst = worst.max(w.energy.balance_error().abs());
    let e = &w.energy;
    println!(
        "FEM-EN-2  2D block, Friedlander 10 MPa, bulk viscosity on, {} steps: max|balanceError| after 20 steps \
         = {worst:.2e} (report ≤ 1e-2: {}, hard ≤ 5e-2); W_ext {:.4e} J, dissipated {:.4e} J, KE {:.4e} J, IE {:.4e} J",
        w.steps,
        if worst <= 1e-2 { "met" } else { "NOT met" },
        e.external,
        e.dissipated(),
        e.kinetic,
        e.strain
    );
    assert!(
        e.dissipated() > 0.0,
        "the bulk viscosity did no work: not a damped run"
    );
    // Oracle: BLM balance, 5e-2 hard.
    assert!(worst <= 5e-2, "max |balance error| = {worst}");
}

// ---------------------------------------------------------------------------------------------
// FEM-PT: patch tests
// ---------------------------------------------------------------------------------------------

/// Irregular patch: structured grid with n cells per side on the unit square/cube, interior
/// nodes moved randomly by up to 0.2 h per component; 2D with a random diagonal per square.
fn irregular_patch(dim: usize, n: usize, rng: &mut Rng) -> Grid {
    let mut g = if dim == 2 {
        let mut g = rectangle_right(n, n, 1.0, 1.0);
        g.cells.clear();
        for j in 0..n {
            for i in 0..n {
                let (a, b) = (node2(n, i, j), node2(n, i + 1, j));
                let (c, d) = (node2(n, i + 1, j + 1), node2(n, i, j + 1));
                if rng.uniform() < 0.5 {
                    g.cells.push([a, b, c, NONE]);
                    g.cells.push([a, c, d, NONE]);
                } else {
                    g.cells.push([a, b, d, NONE]);
                    g.cells.push([b, c, d, NONE]);
                }
            }
        }
        g
    } else {
        cuboid_kuhn([n; 3], [1.0; 3])
    };
    let h = 1.0 / n as f64;
    for x in g.nodes.iter_mut() {
        if (0..dim).all(|k| x[k] > 1e-9 && x[k] < 1.0 - 1e-9) {
            for k in 0..dim {
                x[k] += rng.range(-0.2, 0.2) * h;
            }
        }
    }
    g
}

fn on_boundary(x: &Vector3<f64>, dim: usize) -> bool {
    (0..dim).any(|k| x[k] < 1e-9 || x[k] > 1.0 - 1e-9)
}

/// Hand-written D:ε (λ tr ε I + 2με; plane strain σ_zz = λ tr ε), independent of the code.
fn hooke(young: f64, nu: f64, eps: &Matrix3<f64>, dim: usize) -> Matrix3<f64> {
    let lam = young * nu / ((1.0 + nu) * (1.0 - 2.0 * nu));
    let mu = young / (2.0 * (1.0 + nu));
    let tr = eps.trace();
    let mut s = eps * (2.0 * mu);
    for k in 0..3 {
        s[(k, k)] += lam * tr;
    }
    if dim == 2 {
        // ε_zz = 0 in plane strain: σ_zz = λ tr ε (already there), nothing else out of plane.
        assert_eq!(eps[(2, 2)], 0.0);
    }
    s
}

#[test]
fn fem_pt_patch_tests() {
    let mut rng = Rng::new(4242);
    let (young, nu) = (30e9, 0.25);
    for (dim, n) in [(2usize, 4usize), (3, 3)] {
        let grid = irregular_patch(dim, n, &mut rng);
        let mut fem = fem_of(
            dim,
            &grid,
            Elastic::new(2400.0, young, nu, dim, Plane::Strain),
            1.0,
            no_viscosity(),
        );
        assert!(fem.elems.iter().all(|e| e.volume > 0.0));
        let nn = fem.x0.len();
        let k = stiffness(&fem);
        let k_norm = k.clone().symmetric_eigen().eigenvalues.amax();
        // Linear field u = a + B x.
        let a = v3(1e-3, -2e-3, if dim == 3 { 0.5e-3 } else { 0.0 });
        let mut b = Matrix3::from_fn(|i, j| {
            rng.range(-1e-3, 1e-3) * if i < dim && j < dim { 1.0 } else { 0.0 }
        });
        b[(0, 1)] = 3e-4; // a shear part for sure
        let field = |x: &Vector3<f64>| a + b * x;
        let interior: Vec<usize> = (0..nn).filter(|&i| !on_boundary(&fem.x0[i], dim)).collect();
        let boundary: Vec<usize> = (0..nn).filter(|&i| on_boundary(&fem.x0[i], dim)).collect();
        let dofs = |nodes: &[usize]| -> Vec<usize> {
            nodes
                .iter()
                .flat_map(|&i| (0..dim).map(move |c| dim * i + c))
                .collect()
        };
        let (di, db) = (dofs(&interior), dofs(&boundary));
        let ub = DVector::from_iterator(
            db.len(),
            db.iter().map(|&d| field(&fem.x0[d / dim])[d % dim]),
        );
        let kii = DMatrix::from_fn(di.len(), di.len(), |p, q| k[(di[p], di[q])]);
        let kib = DMatrix::from_fn(di.len(), db.len(), |p, q| k[(di[p], db[q])]);
        let ui = kii.cholesky().expect("K_II is SPD").solve(&(-(kib * ub)));
        for (p, &d) in di.iter().enumerate() {
            fem.u[d / dim][d % dim] = ui[p];
        }
        for &i in &boundary {
            fem.u[i] = field(&fem.x0[i]);
        }
        fem.internal_forces(false);
        let u_norm = fem.u.iter().map(|u| u.norm_squared()).sum::<f64>().sqrt();
        let resid = interior
            .iter()
            .map(|&i| fem.f_int[i].norm())
            .fold(0.0, f64::max);
        let u_err = interior
            .iter()
            .map(|&i| (fem.u[i] - field(&fem.x0[i])).norm())
            .fold(0.0, f64::max);
        let eps = 0.5 * (b + b.transpose());
        let s_exact = hooke(young, nu, &eps, dim);
        let s_err = fem
            .state
            .iter()
            .map(|s| (s.stress - s_exact).amax())
            .fold(0.0, f64::max)
            / s_exact.amax();
        // Rigid translation: zero strain, zero stress, zero force, exactly.
        let mut rigid = fem.clone();
        rigid
            .u
            .iter_mut()
            .for_each(|u| *u = v3(0.37, -1.3, if dim == 3 { 2.1 } else { 0.0 }));
        rigid.internal_forces(false);
        let s_rigid = rigid
            .state
            .iter()
            .map(|s| s.stress.amax())
            .fold(0.0, f64::max);
        let f_rigid = rigid.f_int.iter().map(|f| f.amax()).fold(0.0, f64::max);
        // Infinitesimal rotation (antisymmetric B): zero strain up to round-off.
        let mut rot = fem.clone();
        let w = Matrix3::new(0.0, -1e-3, 2e-3, 1e-3, 0.0, -0.5e-3, -2e-3, 0.5e-3, 0.0);
        let w = if dim == 2 {
            Matrix3::new(0.0, -1e-3, 0.0, 1e-3, 0.0, 0.0, 0.0, 0.0, 0.0)
        } else {
            w
        };
        for (u, x) in rot.u.iter_mut().zip(&rot.x0) {
            *u = w * x;
        }
        rot.internal_forces(false);
        let s_rot = rot
            .state
            .iter()
            .map(|s| s.stress.amax())
            .fold(0.0, f64::max)
            / (young * w.amax());
        println!(
            "FEM-PT  {dim}D irregular patch ({} elements, {} interior nodes): interior residual {:.2e}·‖K‖‖u‖ \
             (tol 1e-12); interior u error {:.2e}·‖u‖; stress error {s_err:.2e} rel. (tol 1e-10); rigid \
             translation: max|σ| = {s_rigid:e}, max|f| = {f_rigid:e} (oracle 0 exactly); small rotation \
             max|σ|/(E|ω|) = {s_rot:.1e}",
            fem.elems.len(),
            interior.len(),
            resid / (k_norm * u_norm),
            u_err / u_norm
        );
        assert!(
            resid <= 1e-12 * k_norm * u_norm,
            "interior residual {resid:e}"
        );
        assert!(s_err <= 1e-10, "element stress error {s_err:e}");
        assert!(
            u_err <= 1e-10 * u_norm,
            "interior displacement error {u_err:e}"
        );
        assert_eq!(s_rigid, 0.0, "rigid translation gives stress");
        assert_eq!(f_rigid, 0.0, "rigid translation gives force");
        assert!(
            s_rot <= 1e-12,
            "infinitesimal rotation gives stress {s_rot:e}"
        );
    }
}

// ---------------------------------------------------------------------------------------------
// FEM-TR: Tresca test vectors
// ---------------------------------------------------------------------------------------------

/// Strain giving in-plane principal stresses (s1, s2) along axes rotated by `angle`, for the
/// 2D material `m` (plane stress or plane strain compliance written out here).
fn strain_for(m: &Elastic, plane: Plane, s1: f64, s2: f64, angle: f64) -> Matrix3<f64> {
    let (e, nu) = (m.young, m.poisson);
    let (e1, e2) = match plane {
        Plane::Stress => ((s1 - nu * s2) / e, (s2 - nu * s1) / e),
        Plane::Strain => (
            ((1.0 - nu * nu) * s1 - nu * (1.0 + nu) * s2) / e,
            ((1.0 - nu * nu) * s2 - nu * (1.0 + nu) * s1) / e,
        ),
    };
    let (c, s) = (angle.cos(), angle.sin());
    let r = Matrix3::new(c, -s, 0.0, s, c, 0.0, 0.0, 0.0, 1.0);
    r * Matrix3::from_diagonal(&v3(e1, e2, 0.0)) * r.transpose()
}

#[test]
fn fem_tr_tresca_vectors() {
    let mpa = 1e6;
    let cases: [(Plane, f64, f64, f64, f64, f64); 4] = [
        // (plane, ν, σ1, σ2 (MPa), σ3 expected, σ_T expected)
        (Plane::Stress, 0.25, 10.0, -5.0, 0.0, 15.0),
        (Plane::Stress, 0.25, 10.0, 5.0, 0.0, 10.0),
        (Plane::Stress, 0.25, -10.0, -5.0, 0.0, 10.0),
        (Plane::Strain, 0.2, 10.0, 5.0, 3.0, 7.0),
    ];
    println!("FEM-TR  Tresca from Elastic::stress (measured | oracle, MPa; tol 1e-12 rel.)");
    for (plane, nu, s1, s2, s3, st) in cases {
        let m = Elastic::new(2400.0, 30e9, nu, 2, plane);
        for angle in [0.0, 0.3, 1.1] {
            let sig = m.stress(&strain_for(&m, plane, s1 * mpa, s2 * mpa, angle), 2);
            let t = tresca(&sig) / mpa;
            let zz = sig[(2, 2)] / mpa;
            if angle == 0.0 {
                println!(
                    "  {plane:?} ν={nu} ({s1}, {s2}): σ3 = {zz:.12} | {s3}, σ_T = {t:.12} | {st}"
                );
            }
            assert!(
                (t - st).abs() <= 1e-12 * st,
                "{plane:?} ({s1},{s2}) at {angle}: σ_T = {t}"
            );
            assert!(
                (zz - s3).abs() <= 1e-12 * st,
                "{plane:?} ({s1},{s2}): σ3 = {zz}"
            );
        }
    }
}

// ---------------------------------------------------------------------------------------------
// FEM-MOD-2 (fixed–free bar), §1.4 time order, FEM-DT-2 (unstructured meshes), FEM-BAR-2
// ---------------------------------------------------------------------------------------------

/// FEM-MOD-2: the fixed–free lumped chain of N elements has ω_m^h = (2c/h) sin((2m−1)πh/(4L))
/// exactly; the exact bar (2m−1)πc/(2L). Realised as the symmetric strip of `bar` (both far
/// ends fixed, the centre column a free end of each half: symmetric modes only), free
/// vibration from u = A cos((2m−1)πx/(2L)), ω from the zero crossings of the free end over
/// ≥ 10 periods, corrected for central differences exactly as in FEM-MOD-1.
fn fixed_free_omega(n: usize, m: usize) -> (f64, f64, f64) {
    let len = n as f64;
    let dt = 0.25;
    let mut w = bar(
        n,
        dt,
        History::Step {
            value: 0.0,
            arrival: 0.0,
        },
    );
    let k = (2 * m - 1) as f64 * PI / (2.0 * len);
    {
        let f = w.fem.as_mut().unwrap();
        for i in 0..f.x0.len() {
            if !f.fixed[i] {
                f.u[i].x = 1e-3 * (k * f.x0[i].x).cos();
            }
        }
    }
    prime(&mut w);
    let node = node2(2 * n, n, 0);
    let chain = 2.0 * (k * 0.5).sin(); // (2c/h) sin((2m−1)πh/(4L)), h = c = 1
    let steps = (10.5 * 2.0 * PI / chain / dt).ceil() as usize + 2;
    let r = run_record(&mut w, node, steps, |_| dt);
    chain_nodes(&w);
    let omega_cd = 2.0 * PI / period(&zero_crossings(&r.t, &r.u));
    let omega = 2.0 / dt * (omega_cd * dt / 2.0).sin();
    (omega, chain, k)
}

#[test]
fn fem_mod_2_fixed_free_bar() {
    // [R] relative error of the chain against the exact bar, m = 1 (docs/verification.md §1.3).
    let table: [(usize, f64); 4] = [(4, -6.41e-3), (8, -1.61e-3), (16, -4.0e-4), (32, -1.0e-4)];
    let mut errs = vec![];
    let mut worst_chain: f64 = 0.0;
    println!("FEM-MOD-2  fixed–free bar, mode 1: (ω_h − ω)/ω measured | table; ω_h/ω_chain − 1");
    for &(n, tab) in &table {
        let (omega, chain, exact) = fixed_free_omega(n, 1);
        let rel = omega / exact - 1.0;
        let rel_chain = omega / chain - 1.0;
        worst_chain = worst_chain.max(rel_chain.abs() / tab.abs());
        println!("  N={n:>2}: {rel:+.4e} | {tab:+.2e}; {rel_chain:+.2e}");
        // The table to its printed digits (2–3): 2 %. The chain formula to 1 % of the
        // discretisation error it describes (a tolerance the exact ω cannot pass).
        assert!((rel / tab - 1.0).abs() <= 0.02, "N={n}: {rel:e} vs {tab:e}");
        assert!(
            rel_chain.abs() <= 0.01 * tab.abs(),
            "N={n}: ω_h/ω_chain − 1 = {rel_chain:e}"
        );
        errs.push(-rel);
    }
    let ns: Vec<f64> = table.iter().map(|&(n, _)| n as f64).collect();
    let rate = -log_slope(&ns, &errs);
    println!("  rate {rate:.3} | 2 ± 0.1");
    common::oracle::report(
        "FEM-MOD-2",
        "fem_mod_2_fixed_free_bar",
        "|ω_h/ω_chain−1| ≤ 0.01·|table|",
        format!("{:.2e}·|table|", worst_chain),
    );
    common::oracle::report(
        "FEM-MOD-2",
        "fem_mod_2_fixed_free_bar:rate",
        "2±0.1",
        format!("{rate:.3}"),
    );
    // Oracle: bars second order.
    assert!((rate - 2.0).abs() <= 0.1, "rate {rate}");
    // Higher modes follow the same chain formula: m = 2, 3 on N = 16.
    for m in [2usize, 3] {
        let (omega, chain, exact) = fixed_free_omega(16, m);
        let (rel, rel_chain) = (omega / exact - 1.0, omega / chain - 1.0);
        println!("  N=16 m={m}: (ω_h − ω)/ω {rel:+.4e}, ω_h/ω_chain − 1 {rel_chain:+.2e}");
        assert!(rel_chain.abs() <= 0.01 * rel.abs(), "m={m}: {rel_chain:e}");
    }
}

/// §1.4 time-order test: the roller-box mode on a fixed mesh (2D, n = 8) at T ≈ 2 periods with
/// Δt, Δt/2, Δt/4 (Δt ≤ 0.5 Δt_cr): (u_Δt − u_Δt/2)/(u_Δt/2 − u_Δt/4) → 4 (±10 %).
#[test]
fn fem_time_order_roller_box() {
    let n = 8;
    let mut probe = roller_world(2, n);
    prime(&mut probe);
    let c = probe.fem.as_ref().unwrap().materials[0].wave_speed;
    let dt_st = probe.fem.as_ref().unwrap().stable_dt();
    let t_end = 2.0 * 2.0 * PI / omega_chain(c, n) + 0.1 / omega_chain(c, n);
    let k0 = (t_end / (0.5 * dt_st)).ceil() as usize;
    let u_at = |k: usize| {
        let mut w = roller_world(2, n);
        let node = set_mode(&mut w, 1e-4);
        prime(&mut w);
        let dt = t_end / k as f64;
        let r = run_record(&mut w, node, k, |_| dt);
        assert!((r.t[k] - t_end).abs() <= 1e-12 * t_end);
        r.u[k]
    };
    let (u1, u2, u4) = (u_at(k0), u_at(2 * k0), u_at(4 * k0));
    let ratio = (u1 - u2) / (u2 - u4);
    println!(
        "§1.4 time order: {k0}/{}/{} steps to T = {t_end:.4e} s: u = {u1:.9e}, {u2:.9e}, {u4:.9e}; ratio {ratio:.4} | 4 ± 10 %",
        2 * k0,
        4 * k0
    );
    common::oracle::report(
        "FEM-TIME-ORDER",
        "fem_time_order_roller_box",
        "4±0.4",
        format!("{ratio:.4}"),
    );
    assert!((ratio - 4.0).abs() <= 0.4, "ratio {ratio}");
}

/// FEM-DT-2: on small unstructured meshes (random diagonals, interior nodes moved by up to
/// 0.2 h; no supports), ω_max from a dense eigensolve of M^{-1/2} K M^{-1/2} (K assembled
/// through the code's kernel, M its lumped masses): the code's stable step is ≤ 2/ω_max; free
/// vibration from random velocities is bounded at 0.98·2/ω_max (shadow energy, exactly
/// conserved when stable, within 1 % over 500 steps) and blows up at 1.02·2/ω_max (top mode
/// amplified by ≈ 1.49 per step: kinetic energy × 1e6 within 500 steps, or a guard stops it).
#[test]
fn fem_dt_2_global_threshold_unstructured() {
    for (dim, n) in [(2usize, 14usize), (3, 5)] {
        let mut rng = Rng::new(2024 + dim as u64);
        let grid = irregular_patch(dim, n, &mut rng);
        let fem = fem_of(dim, &grid, concrete(dim), 1.0, no_viscosity());
        let k = stiffness(&fem);
        let ndof = k.nrows();
        let s: Vec<f64> = (0..ndof).map(|i| 1.0 / fem.mass[i / dim].sqrt()).collect();
        let a = DMatrix::from_fn(ndof, ndof, |i, j| s[i] * k[(i, j)] * s[j]);
        let a = 0.5 * (&a + a.transpose());
        let lmax = a.symmetric_eigenvalues().max();
        let dt_cr = 2.0 / lmax.sqrt();
        let code = {
            let mut w = world_of(fem.clone(), 1.0);
            prime(&mut w);
            w.fem.as_ref().unwrap().stable_dt()
        };
        let run = |factor: f64| {
            let mut w = world_of(fem.clone(), 1.0);
            let mut r = Rng::new(99);
            {
                let f = w.fem.as_mut().unwrap();
                for v in f.v.iter_mut() {
                    for c in 0..dim {
                        v[c] = r.range(-1.0, 1.0);
                    }
                }
            }
            prime(&mut w);
            let dt = factor * dt_cr;
            let mut st = Stepper::new();
            if st.subcycle(&mut w, dt).is_err() {
                return f64::INFINITY;
            }
            let h0 = shadow_energy(&w);
            let ke0: f64 = w.fem.as_ref().unwrap().kinetic_half();
            let mut worst: f64 = 0.0;
            for _ in 1..500 {
                if st.subcycle(&mut w, dt).is_err() {
                    return f64::INFINITY;
                }
                let ke = w.fem.as_ref().unwrap().kinetic_half();
                if !ke.is_finite() {
                    return f64::INFINITY;
                }
                worst = worst.max(if factor < 1.0 {
                    (shadow_energy(&w) / h0 - 1.0).abs()
                } else {
                    ke / ke0
                });
            }
            worst
        };
        let (stable, unstable) = (run(0.98), run(1.02));
        println!(
            "FEM-DT-2  {dim}D unstructured n={n} ({ndof} dof): 2/ω_max {dt_cr:.4e} s, code {code:.4e} s (ratio {:.3}); \
             at 0.98: max|H/H0 − 1| {stable:.2e} (tol 1e-2); at 1.02: KE growth {unstable:.2e} (> 1e6)",
            code / dt_cr
        );
        common::oracle::report(
            "FEM-DT-2",
            &format!("fem_dt_2_global_threshold_unstructured:{dim}D"),
            "stable<1e-2,growth>1e6",
            format!("{stable:.2e},{unstable:.2e}"),
        );
        assert!(
            code <= dt_cr,
            "{dim}D: code's step {code:e} above 2/ω_max {dt_cr:e}"
        );
        assert!(stable <= 1e-2, "{dim}D: not bounded at 0.98: {stable:e}");
        assert!(unstable > 1e6, "{dim}D: no blow-up at 1.02: {unstable:e}");
    }
}

/// FEM-BAR-2 run: step σ0 = 1 on the strip's chain at Courant `c`, N elements, to t ≈ 0.5 L/c;
/// returns (max|u − u_ex|/u_max over the nodes, L1 element-stress error / (σ0 L), peak
/// compressive element stress/σ0). `point`: the [R] convention (σ0 held from t = 0 as the
/// point value, k = round(0.5 L/(cΔt)) steps, compared at t_k); otherwise the code's
/// step-averaged zone history advanced to exactly 0.5 L/c.
fn step_bar_errors(n: usize, courant: f64, point: bool) -> (f64, f64, f64) {
    let len = n as f64;
    let hist = History::Step {
        value: 1.0,
        arrival: 0.0,
    };
    let mut w = bar(n, courant, hist);
    let mut st = Stepper::new();
    if point {
        for _ in 0..(0.5 * len / courant).round() as usize {
            w.zones[0].source = Source::Held(1.0);
            st.subcycle(&mut w, courant).unwrap();
        }
    } else {
        st.advance(&mut w, 0.5 * len).unwrap();
    }
    let t = w.time;
    let nodes = chain_nodes(&w);
    let (ex, um) = bar_errors(&w, &|x| bar_exact(&|tau| tau, len, x, t));
    let (mut l1, mut norm, mut peak) = (0.0, 0.0, 0.0f64);
    for p in nodes.windows(2) {
        let ((x0, u0), (x1, u1)) = (p[0], p[1]);
        let sigma = (u1 - u0) / (x1 - x0); // E = 1
        let xc = 0.5 * (x0 + x1);
        let exact = if t - xc > 0.0 { -1.0 } else { 0.0 };
        l1 += (sigma - exact).abs();
        // [R] normalises by σ0 over the whole half-bar (σ0 L), not by the loaded part.
        norm += 1.0;
        peak = peak.max(-sigma);
    }
    (ex / um, l1 / norm, peak)
}

#[test]
fn fem_bar_2_step_load_courant_below_one() {
    // [R] `bar1d.py`, C = 0.9, t = 0.5 L/c (docs/verification.md §1.2): nodal max error, L1 stress.
    let ns = [50usize, 100, 200, 400];
    let nodal = [9.3e-3, 5.4e-3, 3.3e-3, 1.9e-3];
    let l1_ref = [4.8e-2, 3.5e-2, 2.6e-2, 1.9e-2];
    let mut worst: f64 = 0.0;
    println!(
        "FEM-BAR-2  C=0.9 step load: nodal max err | [R]; L1 stress err | [R]; peak/σ0 (1.20–1.29)"
    );
    for point in [true, false] {
        let mut l1s = vec![];
        for (k, &n) in ns.iter().enumerate() {
            let (e, l1, peak) = step_bar_errors(n, 0.9, point);
            println!(
                "  {} N={n}: {e:.3e} | {:.1e}; {l1:.3e} | {:.1e}; {peak:.4}",
                if point { "point" } else { "step-average" },
                nodal[k],
                l1_ref[k]
            );
            if point {
                // Oracle: the [R] numbers ±20 % (algorithm identical).
                worst = worst
                    .max((e / nodal[k] - 1.0).abs())
                    .max((l1 / l1_ref[k] - 1.0).abs());
                assert!((e / nodal[k] - 1.0).abs() <= 0.2, "N={n}: nodal {e:e}");
                assert!((l1 / l1_ref[k] - 1.0).abs() <= 0.2, "N={n}: L1 {l1:e}");
            }
            // The Gibbs-type overshoot of C < 1 (not convergent): 1.20–1.29 σ0.
            assert!((1.20..=1.29).contains(&peak), "N={n}: overshoot {peak}");
            l1s.push(l1);
        }
        let x: Vec<f64> = ns.iter().map(|&n| n as f64).collect();
        let rate = -log_slope(&x, &l1s);
        println!("  L1 stress rate {rate:.3} | [0.35, 0.65]");
        // Oracle: L1 stress error ~ h^0.5.
        assert!((0.35..=0.65).contains(&rate), "rate {rate}");
        if point {
            common::oracle::report(
                "FEM-BAR-2",
                "fem_bar_2_step_load_courant_below_one",
                "±20% of [R]",
                format!("{:.1}% worst", 100.0 * worst),
            );
            common::oracle::report(
                "FEM-BAR-2",
                "fem_bar_2_step_load_courant_below_one:rate",
                "0.35..0.65",
                format!("{rate:.3}"),
            );
        }
    }
}

/// FEM-MOD-2, cantilever (plane stress, L/depth = 10, ν = 0.25, clamped at x = 0, CST on
/// squares with alternating diagonals): the first bending frequency against Euler–Bernoulli
/// ω1 = 3.5160 √(EI/(ρAL⁴)); CST locks, so the [R] ratios are a regression of the discrete
/// answer on the same mesh (±1 %, docs/verification.md §1.3): ω1/ω_EB = 1.261 (20×2), 1.068
/// (40×4), converging from above towards ≈ 1 (0.998 at 160×16).
#[test]
fn fem_mod_2_cantilever_locking() {
    let (len, depth): (f64, f64) = (10.0, 1.0);
    let omega_eb = 3.5160 * (1.0 / 12.0 / len.powi(4)).sqrt(); // E = ρ = t = 1, I = d³/12
    let mut last = f64::INFINITY;
    for (nx, ny, reference) in [(20usize, 2usize, 1.261), (40, 4, 1.068)] {
        let mut g = rectangle_right(nx, ny, len, depth);
        g.cells.clear();
        for j in 0..ny {
            for i in 0..nx {
                let (a, b) = (node2(nx, i, j), node2(nx, i + 1, j));
                let (c, d) = (node2(nx, i + 1, j + 1), node2(nx, i, j + 1));
                if (i + j) % 2 == 0 {
                    g.cells.push([a, b, c, NONE]);
                    g.cells.push([a, c, d, NONE]);
                } else {
                    g.cells.push([a, b, d, NONE]);
                    g.cells.push([b, c, d, NONE]);
                }
            }
        }
        let fem = fem_of(
            2,
            &g,
            Elastic::new(1.0, 1.0, 0.25, 2, Plane::Stress),
            1.0,
            no_viscosity(),
        );
        let k = stiffness(&fem);
        let free: Vec<usize> = (0..k.nrows()).filter(|&i| fem.x0[i / 2].x > 1e-9).collect();
        let a = DMatrix::from_fn(free.len(), free.len(), |p, q| {
            let (i, j) = (free[p], free[q]);
            k[(i, j)] / (fem.mass[i / 2] * fem.mass[j / 2]).sqrt()
        });
        let a = 0.5 * (&a + a.transpose());
        let lmin = a.symmetric_eigenvalues().min();
        let ratio = lmin.sqrt() / omega_eb;
        println!("FEM-MOD-2 cantilever {nx}×{ny}: ω1/ω_EB = {ratio:.4} | {reference}");
        common::oracle::report(
            "FEM-MOD-2",
            &format!("fem_mod_2_cantilever_locking:{nx}x{ny}"),
            format!("{reference}±1%"),
            format!("{ratio:.4}"),
        );
        assert!(
            (ratio / reference - 1.0).abs() <= 0.01,
            "{nx}×{ny}: {ratio}"
        );
        assert!(ratio < last, "locking must decrease with refinement");
        last = ratio;
    }
}
