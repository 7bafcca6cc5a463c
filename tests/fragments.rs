//! Oracles: §5.2 fragment unit tests a–e (exact components and masses).
//!
//! Fragments from the DEM bond graph (docs/verification.md §5.2, unit tests a–e): the connected
//! components over intact bonds (`metrics::pieces`, union-find), the main-piece rules and the
//! fragment metrics (`metrics::fragments`), on hand-built bond graphs with known answers.
//!
//! Masses (and velocities where sums are compared bit for bit across orders) are dyadic
//! rationals with few bits, so every sum is exact in f64 whatever the order and the expected
//! values can be compared with `==`.
//!
//! (e) is the §5.2 performance guard turned into a correctness test on the full size (1e6
//! particles, 3e6 random bonds, against a breadth-first search): the project has no timed
//! tests, so nothing here measures time.

mod common;

use common::Rng;
use demfem::dem::packing::{lattice_points, BondSpec};
use demfem::dem::{Bond, ContactMaterial, Dem};
use demfem::metrics::{damaged_mass, fragments, pieces, FragmentMetrics, Piece, UnionFind};
use nalgebra::Vector3;
use std::collections::VecDeque;

/// Bonds that never break by themselves (the tests break them by hand).
fn spec() -> BondSpec {
    BondSpec {
        kn: 1.0e6,
        ks: 2.5e5,
        damping_ratio: 0.0,
        friction: 0.5,
        rn: f64::INFINITY,
        rt: f64::INFINITY,
    }
}

/// An empty DEM with one contact material.
fn dem(dim: usize) -> Dem {
    let mut d = Dem::new(dim);
    d.materials.push(ContactMaterial {
        friction: 0.5,
        damping_ratio: 0.0,
    });
    d
}

/// A straight chain of `n` particles of body `body` (radius r = 0.5, spacing 1) starting at
/// `x0`, with masses `mass(i)`, bonded to its neighbours by `bond_body`; returns the index of
/// its first particle.
fn add_chain(
    d: &mut Dem,
    n: usize,
    x0: Vector3<f64>,
    body: u32,
    mass: impl Fn(usize) -> f64,
) -> usize {
    let p0 = d.len();
    for i in 0..n {
        d.add_particle(
            x0 + Vector3::new(i as f64, 0.0, 0.0),
            0.5,
            mass(i),
            1.0e6,
            2.5e5,
            0,
            body,
        );
    }
    let made = d.bond_body(body, 1e-6, spec());
    assert_eq!(made, n - 1, "a chain has n − 1 bonds");
    p0
}

/// Marks broken the bond between particles a and b.
fn cut(d: &mut Dem, a: usize, b: usize) {
    let k = d
        .bonds
        .iter()
        .position(|bd| {
            (bd.i as usize, bd.j as usize) == (a, b) || (bd.i as usize, bd.j as usize) == (b, a)
        })
        .expect("bond exists");
    d.bonds[k].broken = true;
}

/// Expected piece of the particles `ids` (in index order, as `pieces` sums them).
fn expect_piece(d: &Dem, ids: impl Iterator<Item = usize>, main: bool) -> Piece {
    let mut p = Piece {
        particles: 0,
        mass: 0.0,
        velocity: Vector3::zeros(),
        kinetic: 0.0,
        body: u32::MAX,
        main,
        held: false,
    };
    let mut mom = Vector3::zeros();
    for i in ids {
        if p.body == u32::MAX {
            p.body = d.body[i];
        }
        p.particles += 1;
        p.mass += d.mass[i];
        mom += d.mass[i] * d.v[i];
        p.kinetic +=
            0.5 * d.mass[i] * d.v[i].norm_squared() + 0.5 * d.inertia[i] * d.w[i].norm_squared();
    }
    p.velocity = mom / p.mass;
    p
}

/// Fragment metrics from a list of pieces, as the contract defines them (issue 22.4): every
/// detached piece — not main, or main without a support and moving away as a whole —
/// counts in the ejected mass, the largest speed and the kinetic energy whatever its size;
/// `min_particles` filters the count and the largest mass only; the mass-weighted mean mass
/// Σ m² / Σ m is over every detached piece (`fragments.meanMass`).
fn expect_metrics(ps: &[Piece], min_particles: usize) -> FragmentMetrics {
    let mut m = FragmentMetrics::default();
    let mut sum_sq = 0.0;
    for p in ps.iter() {
        let translation = 0.5 * p.mass * p.velocity.norm_squared();
        let away = !p.held && translation > 0.0 && translation >= 0.5 * p.kinetic;
        if p.main && !away {
            continue;
        }
        m.ejected_mass += p.mass;
        sum_sq += p.mass * p.mass;
        m.max_speed = m.max_speed.max(p.velocity.norm());
        m.kinetic_energy += p.kinetic;
        if p.particles >= min_particles {
            m.count += 1;
            m.largest_mass = m.largest_mass.max(p.mass);
        }
    }
    if m.ejected_mass > 0.0 {
        m.mean_mass = sum_sq / m.ejected_mass;
    }
    m
}

// ---------------------------------------------------------------------------------------------
// (a) chain of 100 particles with bonds removed at known indices
// ---------------------------------------------------------------------------------------------

/// Pieces of the 100-chain cut after particles 11, 12, 21, 61, 63, 64: sizes 12, 1, 9, 40, 2,
/// 1, 35 (in order of their first particle), the 40-piece the largest, hence main.
const CUTS: [usize; 6] = [11, 12, 21, 61, 63, 64];
const SIZES: [usize; 7] = [12, 1, 9, 40, 2, 1, 35];

fn chain_mass(i: usize) -> f64 {
    0.5 + (i % 7) as f64 * 0.125
}

fn chain100() -> Dem {
    let mut d = dem(2);
    add_chain(&mut d, 100, Vector3::zeros(), 0, chain_mass);
    d
}

fn check_chain100(d: &Dem) {
    let ps = pieces(d, None);
    let sizes: Vec<usize> = ps.iter().map(|p| p.particles).collect();
    assert_eq!(sizes, SIZES);
    let mut start = 0;
    for (k, p) in ps.iter().enumerate() {
        let mass: f64 = (start..start + SIZES[k]).map(chain_mass).sum();
        assert_eq!(p.mass, mass, "piece {k}: mass");
        assert_eq!(p.body, 0);
        assert_eq!(
            p.main,
            k == 3,
            "piece {k}: only the 40-particle piece is main"
        );
        start += SIZES[k];
    }
    let total: f64 = (0..100).map(chain_mass).sum();
    let ejected = total - ps[3].mass;
    // Detached pieces: 12, 1, 9, 2, 1, 35 particles.
    let mass_of = |k: usize| ps[k].mass;
    for (min, count, largest) in [
        (1, 6, mass_of(0).max(mass_of(6))),
        (2, 4, mass_of(0).max(mass_of(6))),
        (10, 2, mass_of(0).max(mass_of(6))),
        (13, 1, mass_of(6)),
        (36, 0, 0.0),
    ] {
        let f = fragments(d, None, min);
        assert_eq!(f.count, count, "min_particles {min}: count");
        assert_eq!(f.largest_mass, largest, "min_particles {min}: largest mass");
        assert_eq!(
            f.ejected_mass, ejected,
            "min_particles {min}: ejected mass is every detached piece"
        );
        assert_eq!(f, expect_metrics(&ps, min));
        // Mass-weighted mean over the six detached pieces, independent of min_particles: the
        // squares and their sum are exact in f64 (dyadic masses), so one rounded division.
        let sq: f64 = [0, 1, 2, 4, 5, 6]
            .iter()
            .map(|&k| mass_of(k) * mass_of(k))
            .sum();
        assert_eq!(f.mean_mass, sq / ejected);
        assert!(f.mean_mass <= mass_of(0).max(mass_of(6)) && f.mean_mass >= ejected / 6.0);
    }
}

/// `damage.damagedMass` (`metrics::damaged_mass`): the particles at either end of a broken bond,
/// each once, inactive ones left out, and a coupling's full masses used where given.
#[test]
fn a_chain_damaged_mass_is_the_particles_of_broken_bonds() {
    let mut d = chain100();
    assert_eq!(damaged_mass(&d, None), 0.0, "intact chain: nothing damaged");
    for &c in &CUTS {
        cut(&mut d, c, c + 1);
    }
    // Cuts after 11, 12, 21, 61, 63, 64: particles 11, 12, 13, 21, 22, 61, 62, 63, 64, 65 (12
    // and 64 sit between two cut bonds and count once).
    let hit = [11, 12, 13, 21, 22, 61, 62, 63, 64, 65];
    let expect: f64 = hit.iter().map(|&i| chain_mass(i)).sum();
    assert_eq!(damaged_mass(&d, None), expect);
    d.active[13] = false;
    assert_eq!(damaged_mass(&d, None), expect - chain_mass(13));
    // Full masses (an adaptive body's particles carry only a share in the bridge): where one is
    // positive it replaces the particle's own mass; 0 (no adaptive element) keeps it.
    let mut full = vec![0.0; d.len()];
    full[11] = 8.0;
    assert_eq!(
        damaged_mass(&d, Some(&full)),
        expect - chain_mass(13) - chain_mass(11) + 8.0
    );
}

#[test]
fn a_chain_broken_bonds_exact_fragment_list() {
    let mut d = chain100();
    assert_eq!(pieces(&d, None).len(), 1, "intact chain: one piece");
    for &c in &CUTS {
        cut(&mut d, c, c + 1);
    }
    check_chain100(&d);
}

#[test]
fn a_chain_removed_bonds_same_as_broken() {
    let mut d = chain100();
    d.bonds.retain(|b| !CUTS.contains(&(b.i.min(b.j) as usize)));
    assert_eq!(d.bonds.len(), 99 - CUTS.len());
    check_chain100(&d);
}

// ---------------------------------------------------------------------------------------------
// (b) 2D bonded hex lattice (and a 3D FCC block) with a cut line
// ---------------------------------------------------------------------------------------------

/// A bonded lattice of radius `r` filling [lo, hi], masses 1 + (i mod 5)/4.
fn lattice(dim: usize, r: f64, lo: Vector3<f64>, hi: Vector3<f64>) -> Dem {
    let mut d = dem(dim);
    for (i, x) in lattice_points(dim, r, lo, hi).into_iter().enumerate() {
        d.add_particle(x, r, 1.0 + (i % 5) as f64 * 0.25, 1.0e6, 2.5e5, 0, 0);
    }
    d.bond_body(0, 1e-6, spec());
    d
}

/// Breaks every bond whose particles lie on different sides of the plane through `p` with
/// normal `n`; returns how many, and the side of each particle.
fn cut_plane(d: &mut Dem, p: Vector3<f64>, n: Vector3<f64>) -> (usize, Vec<bool>) {
    let side: Vec<bool> = d.x.iter().map(|x| (x - p).dot(&n) > 0.0).collect();
    for x in &d.x {
        assert!((x - p).dot(&n).abs() > 1e-6, "no centre on the cut");
    }
    let mut k = 0;
    for b in d.bonds.iter_mut() {
        if side[b.i as usize] != side[b.j as usize] {
            b.broken = true;
            k += 1;
        }
    }
    (k, side)
}

fn check_two_sides(d: &Dem, side: &[bool]) {
    let ps = pieces(d, None);
    assert_eq!(
        ps.len(),
        2,
        "a cut through the lattice leaves exactly two pieces"
    );
    let first_side = side[0];
    let a = expect_piece(d, (0..d.len()).filter(|&i| side[i] == first_side), false);
    let b = expect_piece(d, (0..d.len()).filter(|&i| side[i] != first_side), false);
    let (main_a, main_b) = (a.mass >= b.mass, a.mass < b.mass);
    // Piece 0 holds particle 0.
    assert_eq!(
        ps[0],
        Piece {
            main: main_a,
            ..a.clone()
        }
    );
    assert_eq!(
        ps[1],
        Piece {
            main: main_b,
            ..b.clone()
        }
    );
    let f = fragments(d, None, 1);
    assert_eq!(f.count, 1);
    assert_eq!(f.ejected_mass, a.mass.min(b.mass));
    assert_eq!(f.largest_mass, a.mass.min(b.mass));
    println!(
        "two pieces: {} + {} particles, masses {} + {} kg",
        a.particles, b.particles, a.mass, b.mass
    );
}

#[test]
fn b_hex_lattice_cut_line_two_pieces_exact_masses() {
    let r = 0.005;
    let mut d = lattice(2, r, Vector3::zeros(), Vector3::new(0.2, 0.1, 0.0));
    let n = d.len();
    // Triangular lattice: six neighbours in the bulk, fewer on the edges.
    let deg = {
        let mut g = vec![0usize; n];
        for b in &d.bonds {
            g[b.i as usize] += 1;
            g[b.j as usize] += 1;
        }
        g
    };
    assert_eq!(*deg.iter().max().unwrap(), 6);
    assert_eq!(pieces(&d, None).len(), 1);
    // A slanted line, through no centre.
    let (broken, side) = cut_plane(
        &mut d,
        Vector3::new(0.1003, 0.0, 0.0),
        Vector3::new(1.0, -0.3, 0.0).normalize(),
    );
    println!(
        "hex lattice: {n} particles, {} bonds, {broken} cut",
        d.bonds.len()
    );
    assert!(broken > 10);
    check_two_sides(&d, &side);
    // A vertical line between two columns.
    let mut d = lattice(2, r, Vector3::zeros(), Vector3::new(0.2, 0.1, 0.0));
    let (_, side) = cut_plane(&mut d, Vector3::new(0.0312, 0.0, 0.0), Vector3::x());
    check_two_sides(&d, &side);
}

#[test]
fn b_fcc_block_cut_plane_two_pieces_exact_masses() {
    let mut d = lattice(3, 0.01, Vector3::zeros(), Vector3::new(0.2, 0.12, 0.1));
    assert_eq!(pieces(&d, None).len(), 1);
    let (broken, side) = cut_plane(
        &mut d,
        Vector3::new(0.0813, 0.06, 0.05),
        Vector3::new(1.0, 0.4, -0.2).normalize(),
    );
    println!("FCC block: {} particles, {broken} bonds cut", d.len());
    check_two_sides(&d, &side);
}

// ---------------------------------------------------------------------------------------------
// (c) invariance to particle and bond ordering
// ---------------------------------------------------------------------------------------------

/// A hex lattice with random velocities and 70 % of its bonds broken at random (30 % intact,
/// below the bond-percolation threshold 0.347 of the triangular lattice): many pieces.
fn shattered(seed: u64, dyadic: bool) -> Dem {
    let mut rng = Rng::new(seed);
    let mut d = lattice(2, 0.005, Vector3::zeros(), Vector3::new(0.3, 0.2, 0.0));
    for i in 0..d.len() {
        if dyadic {
            d.mass[i] = rng.eighths(0.5, 1.5);
            d.v[i] = Vector3::new(rng.eighths(-2.0, 2.0), rng.eighths(-2.0, 2.0), 0.0);
        } else {
            d.mass[i] = 0.5 + rng.uniform();
            d.v[i] = Vector3::new(rng.uniform() - 0.5, rng.uniform() - 0.5, 0.0);
        }
        d.inertia[i] = 0.0;
    }
    for b in d.bonds.iter_mut() {
        b.broken = rng.uniform() < 0.7;
    }
    d
}

fn shuffle<T>(v: &mut [T], rng: &mut Rng) {
    for i in (1..v.len()).rev() {
        v.swap(i, rng.below(i + 1));
    }
}

/// The pieces as a sorted multiset of (particles, mass, velocity, kinetic, main).
fn multiset(ps: &[Piece]) -> Vec<(usize, f64, [f64; 3], f64, bool)> {
    let mut v: Vec<_> = ps
        .iter()
        .map(|p| {
            (
                p.particles,
                p.mass,
                [p.velocity.x, p.velocity.y, p.velocity.z],
                p.kinetic,
                p.main,
            )
        })
        .collect();
    v.sort_by(|a, b| {
        a.0.cmp(&b.0)
            .then(a.1.total_cmp(&b.1))
            .then(a.2[0].total_cmp(&b.2[0]))
            .then(a.2[1].total_cmp(&b.2[1]))
    });
    v
}

#[test]
fn c_bond_order_does_not_matter() {
    // Arbitrary (non-dyadic) masses: `pieces` sums per particle in index order, so shuffling
    // the bond list (and swapping the ends of bonds) must give the identical list.
    let d0 = shattered(7, false);
    let ps0 = pieces(&d0, None);
    println!(
        "{} particles, {} bonds, {} pieces",
        d0.len(),
        d0.bonds.len(),
        ps0.len()
    );
    assert!(ps0.len() > 50, "a shattered lattice has many pieces");
    let mut rng = Rng::new(99);
    for _ in 0..5 {
        let mut d = d0.clone();
        shuffle(&mut d.bonds, &mut rng);
        for b in d.bonds.iter_mut() {
            if rng.below(2) == 1 {
                std::mem::swap(&mut b.i, &mut b.j);
            }
        }
        assert_eq!(pieces(&d, None), ps0);
        for min in [1, 2, 10] {
            assert_eq!(fragments(&d, None, min), fragments(&d0, None, min));
        }
    }
}

#[test]
fn c_particle_order_does_not_matter() {
    // Renumbered particles: the same multiset of pieces (dyadic data, so sums are exact in any
    // order), the same fragment metrics.
    let d0 = shattered(11, true);
    let ps0 = pieces(&d0, None);
    assert!(ps0.len() > 50);
    let n = d0.len();
    let mut rng = Rng::new(1234);
    for _ in 0..5 {
        let mut perm: Vec<usize> = (0..n).collect(); // new index → old index
        shuffle(&mut perm, &mut rng);
        let mut inv = vec![0usize; n];
        for (new, &old) in perm.iter().enumerate() {
            inv[old] = new;
        }
        let mut d = dem(2);
        for &old in &perm {
            let p = d.add_particle(d0.x[old], d0.radius[old], d0.mass[old], 1.0e6, 2.5e5, 0, 0);
            d.v[p] = d0.v[old];
            d.inertia[p] = d0.inertia[old];
        }
        d.bonds = d0
            .bonds
            .iter()
            .map(|b| Bond {
                i: inv[b.i as usize] as u32,
                j: inv[b.j as usize] as u32,
                ..b.clone()
            })
            .collect();
        shuffle(&mut d.bonds, &mut rng);
        let ps = pieces(&d, None);
        assert_eq!(multiset(&ps), multiset(&ps0));
        for min in [1, 2, 10] {
            assert_eq!(fragments(&d, None, min), fragments(&d0, None, min));
        }
    }
}

// ---------------------------------------------------------------------------------------------
// (d) main-piece rules, ejected mass, counts, centre-of-mass speed
// ---------------------------------------------------------------------------------------------

/// A 10-chain (masses 1 + (i mod 3)/8) cut after 2 and 6: pieces [0, 2], [3, 6], [7, 9] of
/// 3.375, 4.375 and 3.375 kg.
fn chain10() -> Dem {
    let mut d = dem(2);
    add_chain(&mut d, 10, Vector3::zeros(), 0, |i| {
        1.0 + (i % 3) as f64 * 0.125
    });
    cut(&mut d, 2, 3);
    cut(&mut d, 6, 7);
    d
}

fn mains(ps: &[Piece]) -> Vec<bool> {
    ps.iter().map(|p| p.main).collect()
}

#[test]
fn d_fixed_particle_makes_its_piece_main() {
    let mut d = chain10();
    let ps = pieces(&d, None);
    assert_eq!(
        ps.iter().map(|p| p.particles).collect::<Vec<_>>(),
        [3, 4, 3]
    );
    assert_eq!(
        mains(&ps),
        [false, true, false],
        "unsupported: the largest piece is main"
    );
    // Fixing a particle of the last piece makes it the main one, and the largest piece,
    // no longer main, is a fragment.
    d.fixed[8] = true;
    let ps = pieces(&d, None);
    assert_eq!(mains(&ps), [false, false, true]);
    let f = fragments(&d, None, 1);
    assert_eq!(f.count, 2);
    assert_eq!(f.ejected_mass, ps[0].mass + ps[1].mass);
    assert_eq!(f.largest_mass, ps[1].mass);
    // Two supports: two main pieces.
    d.fixed[0] = true;
    assert_eq!(mains(&pieces(&d, None)), [true, false, true]);
    assert_eq!(fragments(&d, None, 1).ejected_mass, ps[1].mass);
}

#[test]
fn d_attached_particle_makes_its_piece_main() {
    let d = chain10();
    let mut att = vec![false; d.len()];
    assert_eq!(pieces(&d, Some(&att)), pieces(&d, None), "nothing attached");
    att[8] = true;
    let ps = pieces(&d, Some(&att));
    assert_eq!(mains(&ps), [false, false, true]);
    let f = fragments(&d, Some(&att), 2);
    assert_eq!((f.count, f.ejected_mass), (2, ps[0].mass + ps[1].mass));
    att[1] = true;
    assert_eq!(mains(&pieces(&d, Some(&att))), [true, false, true]);
}

#[test]
fn d_main_piece_per_body() {
    // Body 0: a supported 10-chain cut in three; body 1: an unsupported 8-chain cut into 5 + 3.
    let mut d = dem(3);
    add_chain(&mut d, 10, Vector3::zeros(), 0, |_| 1.0);
    add_chain(&mut d, 8, Vector3::new(0.0, 10.0, 0.0), 1, |_| 2.0);
    cut(&mut d, 2, 3);
    cut(&mut d, 6, 7);
    cut(&mut d, 14, 15);
    d.fixed[0] = true;
    let ps = pieces(&d, None);
    let summary: Vec<(u32, usize, bool)> =
        ps.iter().map(|p| (p.body, p.particles, p.main)).collect();
    assert_eq!(
        summary,
        [
            (0, 3, true),
            (0, 4, false),
            (0, 3, false),
            (1, 5, true),
            (1, 3, false)
        ],
        "body 0: the supported piece; body 1: its largest"
    );
    let f = fragments(&d, None, 1);
    assert_eq!(f.count, 3);
    assert_eq!(f.ejected_mass, 4.0 + 3.0 + 6.0);
    assert_eq!(f.largest_mass, 6.0);
}

#[test]
fn d_largest_piece_is_by_mass() {
    // Masses 1 + i/4: pieces of 3, 4 and 3 particles weigh 3.75, 8.5 and 9 kg: the heaviest,
    // not the one with most particles, is main.
    let mut d = dem(2);
    add_chain(&mut d, 10, Vector3::zeros(), 0, |i| 1.0 + i as f64 * 0.25);
    cut(&mut d, 2, 3);
    cut(&mut d, 6, 7);
    let ps = pieces(&d, None);
    assert_eq!(
        ps.iter().map(|p| p.mass).collect::<Vec<_>>(),
        [3.75, 8.5, 9.0]
    );
    assert_eq!(mains(&ps), [false, false, true]);
}

#[test]
fn d_largest_piece_ties_go_to_the_first() {
    let mut d = dem(2);
    add_chain(&mut d, 8, Vector3::zeros(), 0, |_| 1.0);
    cut(&mut d, 3, 4);
    assert_eq!(mains(&pieces(&d, None)), [true, false]);
}

#[test]
fn d_ejected_mass_counts_singletons_count_uses_min_particles() {
    // Pieces: [0], [1, 2], [3], [4 .. 9] (main), [10], [11, 12, 13]; all moving along x.
    let mut d = dem(2);
    add_chain(&mut d, 14, Vector3::zeros(), 0, |i| 0.5 + i as f64 * 0.125);
    for c in [0, 2, 3, 9, 10] {
        cut(&mut d, c, c + 1);
    }
    for i in 0..d.len() {
        d.v[i] = Vector3::new(0.25 * i as f64, 0.0, 0.0);
    }
    // (1) The main piece held by a support (particle 5 fixed): the five others are detached.
    d.fixed[5] = true;
    let ps = pieces(&d, None);
    assert_eq!(
        ps.iter().map(|p| p.particles).collect::<Vec<_>>(),
        [1, 2, 1, 6, 1, 3]
    );
    assert_eq!(mains(&ps), [false, false, false, true, false, false]);
    let m = |k: usize| ps[k].mass;
    let ejected = m(0) + m(1) + m(2) + m(4) + m(5);
    let loose = [0, 1, 2, 4, 5];
    let kinetic: f64 = loose.iter().map(|&k| ps[k].kinetic).sum();
    let speed = loose
        .iter()
        .map(|&k| ps[k].velocity.norm())
        .fold(0.0, f64::max);
    let f: Vec<FragmentMetrics> = (1..=4).map(|n| fragments(&d, None, n)).collect();
    assert_eq!(f.iter().map(|f| f.count).collect::<Vec<_>>(), [5, 2, 1, 0]);
    for f in &f {
        // Issue 22.4: min_particles filters the count (and the largest mass) only.
        assert_eq!(f.ejected_mass, ejected, "ejected mass includes singletons");
        assert_eq!(
            f.kinetic_energy, kinetic,
            "kinetic energy of every loose piece"
        );
        assert_eq!(f.max_speed, speed, "speed of every loose piece");
    }
    assert_eq!(f[1].largest_mass, m(1).max(m(5)));
    assert_eq!(f[3].largest_mass, 0.0);
    // (2) No support: the main piece (the largest of an unsupported body) moves away as a
    // whole (its translation carries all but a sliver of its kinetic energy): it is debris
    // too.
    d.fixed[5] = false;
    let ps = pieces(&d, None);
    assert!(ps[3].main && !ps[3].held && ps[3].moves_rigidly());
    let total: f64 = ps.iter().map(|p| p.mass).sum();
    let f: Vec<FragmentMetrics> = (1..=4).map(|n| fragments(&d, None, n)).collect();
    assert_eq!(f.iter().map(|f| f.count).collect::<Vec<_>>(), [6, 3, 2, 1]);
    assert_eq!(f[0].ejected_mass, total);
    assert_eq!(f[3].largest_mass, m(3));
    // (3) At rest, the unsupported main piece is not debris.
    for i in 0..d.len() {
        d.v[i] = Vector3::zeros();
    }
    assert_eq!(fragments(&d, None, 1).ejected_mass, ejected);
}

#[test]
fn d_max_speed_is_centre_of_mass_speed() {
    // Piece A = [0, 1]: masses 1 and 3, velocities (4, 0) and 0: centre of mass 1 m/s, fastest
    // particle 4 m/s. Piece B = [2, 3]: both (0, 2): 2 m/s. Piece C = [4 .. 9], at rest, main.
    let mut d = dem(2);
    let masses = [1.0, 3.0, 2.0, 2.0, 1.0, 1.0, 1.0, 1.0, 1.0, 1.0];
    add_chain(&mut d, 10, Vector3::zeros(), 0, |i| masses[i]);
    cut(&mut d, 1, 2);
    cut(&mut d, 3, 4);
    d.v[0] = Vector3::new(4.0, 0.0, 0.0);
    d.v[2] = Vector3::new(0.0, 2.0, 0.0);
    d.v[3] = Vector3::new(0.0, 2.0, 0.0);
    // A spinning particle: kinetic energy includes ½Iω².
    d.w[1] = Vector3::new(0.0, 0.0, 8.0);
    let ps = pieces(&d, None);
    assert_eq!(ps[0].velocity, Vector3::new(1.0, 0.0, 0.0));
    assert_eq!(ps[1].velocity, Vector3::new(0.0, 2.0, 0.0));
    assert_eq!(ps[0].kinetic, 0.5 * 16.0 + 0.5 * d.inertia[1] * 64.0);
    assert_eq!(d.inertia[1], 0.5 * 3.0 * 0.25, "disc: I = ½ m r²");
    let f = fragments(&d, None, 2);
    assert_eq!(f.count, 2);
    assert_eq!(
        f.max_speed, 2.0,
        "centre-of-mass speed, not the fastest particle's 4 m/s"
    );
    assert_eq!(f.kinetic_energy, ps[0].kinetic + 0.5 * 4.0 * 4.0);
    // With piece B at rest the largest speed is A's centre-of-mass speed 1 m/s.
    d.v[2] = Vector3::zeros();
    d.v[3] = Vector3::zeros();
    assert_eq!(fragments(&d, None, 2).max_speed, 1.0);
}

#[test]
fn d_dormant_particles_are_not_in_pieces() {
    // Chain of 5 with particle 2 dormant: its bonds connect nothing, it belongs to no piece.
    let mut d = dem(2);
    add_chain(&mut d, 5, Vector3::zeros(), 0, |_| 1.0);
    d.active[2] = false;
    let ps = pieces(&d, None);
    assert_eq!(ps.iter().map(|p| p.particles).collect::<Vec<_>>(), [2, 2]);
    assert_eq!(ps.iter().map(|p| p.mass).sum::<f64>(), 4.0);
    assert_eq!(fragments(&d, None, 1).ejected_mass, 2.0);
}

/// A piece bonded to a bridge-zone slave is held by the intact mesh through that bond (the
/// slave follows the FE field, and `Coupling::attached` marks slaves as attached), so it must
/// count with the mesh as a main piece. `pieces` skips slaves before it reads `attached`, so
/// the piece joined through the slave is reported as detached. See the report (src/metrics.rs).
#[test]
fn d_piece_bonded_to_a_slave_is_main() {
    // Chain 0–1–…–7, cut between 2 and 3; particle 2 is a slave (bridge edge, attached, as
    // `Coupling::attached` marks it). Pieces without the slave: [0, 1], bonded to it, and
    // [3 .. 7], free. Correct: [0, 1] is main (held by the mesh), [3 .. 7] a fragment. With the
    // slave's attachment ignored the body looks unsupported and its largest piece, [3 .. 7],
    // is made main instead.
    let mut d = dem(2);
    add_chain(&mut d, 8, Vector3::zeros(), 0, |_| 1.0);
    cut(&mut d, 2, 3);
    d.slave[2] = true;
    let mut att = vec![false; d.len()];
    att[2] = true;
    let ps = pieces(&d, Some(&att));
    assert_eq!(ps.iter().map(|p| p.particles).collect::<Vec<_>>(), [2, 5]);
    assert_eq!(mains(&ps), [true, false], "[0, 1] hangs on the slave: main");
    let f = fragments(&d, Some(&att), 2);
    assert_eq!((f.count, f.ejected_mass), (1, 5.0));
}

// ---------------------------------------------------------------------------------------------
// (e) 1e6 particles, 3e6 random bonds, against a breadth-first search
// ---------------------------------------------------------------------------------------------

#[test]
fn e_million_particles_against_bfs() {
    const N: usize = 1_000_000;
    const NB: usize = 3_000_000;
    let mut rng = Rng::new(0x5EED);
    let mut d = dem(3);
    for i in 0..N {
        let p = d.add_particle(
            Vector3::new(i as f64, 0.0, 0.0),
            0.5,
            rng.eighths(0.5, 2.0),
            1.0,
            0.0,
            0,
            (i % 3 == 0) as u32,
        );
        d.v[p] = Vector3::new(
            rng.eighths(-4.0, 4.0),
            rng.eighths(-4.0, 4.0),
            rng.eighths(-4.0, 4.0),
        );
    }
    // A few supports and dormant particles.
    for _ in 0..20 {
        let i = rng.below(N);
        d.fixed[i] = true;
    }
    for _ in 0..1000 {
        let i = rng.below(N);
        d.active[i] = false;
    }
    let template = Bond {
        i: 0,
        j: 0,
        kn: 1.0,
        ks: 0.0,
        cn: 0.0,
        mu: 0.0,
        rn: 1.0,
        rt: 1.0,
        l0: 1.0,
        ft: Vector3::zeros(),
        gap: 0.0,
        fd: 0.0,
        broken: false,
        weight: 1.0,
    };
    // Random bonds within a body (bonds never join bodies in the code), 10 % broken. An average
    // of 6 bond ends per particle, 5.4 intact: a giant component and many small ones.
    let by_body: [Vec<u32>; 2] = [
        (0..N as u32).filter(|i| i % 3 != 0).collect(),
        (0..N as u32).filter(|i| i % 3 == 0).collect(),
    ];
    d.bonds = (0..NB)
        .map(|_| {
            let list = if rng.below(3) == 0 {
                &by_body[1]
            } else {
                &by_body[0]
            };
            let (mut i, mut j) = (0, 0);
            while i == j {
                i = list[rng.below(list.len())];
                j = list[rng.below(list.len())];
            }
            Bond {
                i,
                j,
                broken: rng.below(10) == 0,
                ..template.clone()
            }
        })
        .collect();

    // Reference: breadth-first search over the intact bonds between active particles; labels in
    // order of the smallest particle index, as `pieces` orders them.
    let mut deg = vec![0u32; N + 1];
    for b in d.bonds.iter().filter(|b| !b.broken) {
        let (i, j) = (b.i as usize, b.j as usize);
        if d.active[i] && d.active[j] {
            deg[i + 1] += 1;
            deg[j + 1] += 1;
        }
    }
    for i in 0..N {
        deg[i + 1] += deg[i];
    }
    let mut fill = deg.clone();
    let mut adj = vec![0u32; deg[N] as usize];
    for b in d.bonds.iter().filter(|b| !b.broken) {
        let (i, j) = (b.i as usize, b.j as usize);
        if d.active[i] && d.active[j] {
            adj[fill[i] as usize] = j as u32;
            fill[i] += 1;
            adj[fill[j] as usize] = i as u32;
            fill[j] += 1;
        }
    }
    let mut label = vec![u32::MAX; N];
    let mut n_labels = 0u32;
    let mut queue = VecDeque::new();
    for s in 0..N {
        if !d.active[s] || label[s] != u32::MAX {
            continue;
        }
        label[s] = n_labels;
        queue.push_back(s);
        while let Some(i) = queue.pop_front() {
            for &j in &adj[deg[i] as usize..deg[i + 1] as usize] {
                if label[j as usize] == u32::MAX {
                    label[j as usize] = n_labels;
                    queue.push_back(j as usize);
                }
            }
        }
        n_labels += 1;
    }
    let nl = n_labels as usize;
    let mut expected: Vec<Piece> = vec![
        Piece {
            particles: 0,
            mass: 0.0,
            velocity: Vector3::zeros(),
            kinetic: 0.0,
            body: u32::MAX,
            main: false,
            held: false,
        };
        nl
    ];
    let mut mom = vec![Vector3::zeros(); nl];
    for i in (0..N).filter(|&i| d.active[i]) {
        let k = label[i] as usize;
        let p = &mut expected[k];
        if p.body == u32::MAX {
            p.body = d.body[i];
        }
        p.particles += 1;
        p.mass += d.mass[i];
        p.kinetic +=
            0.5 * d.mass[i] * d.v[i].norm_squared() + 0.5 * d.inertia[i] * d.w[i].norm_squared();
        mom[k] += d.mass[i] * d.v[i];
        p.main |= d.fixed[i];
        p.held |= d.fixed[i];
    }
    for (p, m) in expected.iter_mut().zip(&mom) {
        p.velocity = m / p.mass;
    }
    for body in 0..2u32 {
        if !expected.iter().any(|p| p.body == body && p.main) {
            let mut best: Option<usize> = None;
            for (k, p) in expected.iter().enumerate() {
                if p.body == body && best.is_none_or(|b| p.mass > expected[b].mass) {
                    best = Some(k);
                }
            }
            expected[best.unwrap()].main = true;
        }
    }
    let largest = expected.iter().map(|p| p.particles).max().unwrap();
    let singles = expected.iter().filter(|p| p.particles == 1).count();
    println!(
        "{N} particles, {NB} bonds: {nl} pieces, largest {largest} particles, {singles} singletons"
    );
    assert!(
        nl > 1000 && largest > N / 2,
        "a giant component and many small pieces"
    );

    let ps = pieces(&d, None);
    assert_eq!(ps.len(), nl);
    assert!(
        ps == expected,
        "pieces differ from the breadth-first search"
    );
    for min in [1, 2, 10] {
        assert_eq!(fragments(&d, None, min), expect_metrics(&expected, min));
    }

    // The union-find itself: same partition as the search.
    let mut uf = UnionFind::new(N);
    for b in d.bonds.iter().filter(|b| !b.broken) {
        if d.active[b.i as usize] && d.active[b.j as usize] {
            uf.union(b.i as usize, b.j as usize);
        }
    }
    let mut root_label = vec![u32::MAX; N];
    let mut label_root = vec![u32::MAX; nl];
    for i in (0..N).filter(|&i| d.active[i]) {
        let r = uf.find(i);
        let l = label[i];
        if root_label[r] == u32::MAX {
            root_label[r] = l;
        }
        if label_root[l as usize] == u32::MAX {
            label_root[l as usize] = r as u32;
        }
        assert_eq!(root_label[r], l, "particle {i}: one root, two components");
        assert_eq!(
            label_root[l as usize], r as u32,
            "particle {i}: one component, two roots"
        );
    }
}
