//! Oracles: DAMAGE-SYMMETRY (docs/verification.md §5.3 symmetry metric and §5.4, tunnel:
//! "for a circular section, D_b per 30° sector within 10 %").
//!
//! A bonded 2D ring (a tunnel lining) under an internal, radially symmetric blast must break
//! its bonds symmetrically. The ring is built here as the sites of a hexagonal lattice (spacing
//! d, a site at the centre) with R_in ≤ |x| ≤ R_out: the set is invariant under the lattice's
//! twelve symmetries (D6), whose six mirror lines lie at multiples of 30°, so the twelve 30°
//! sectors are mirror images of one another and every sector must lose the same fraction of
//! its bonds. The mirrors about the x and y axes are exact in floating point (sites at
//! ((i + j/2)d, j(√3/2)d)); the others hold to round-off, and round-off grows in a breaking
//! lattice, which is the "packing-induced scatter" the 10 % allows.
//!
//! The load is the impulse of a blast much shorter than the ring's periods (as in the tunnel
//! scene, where the pulse's impulse sets the break-up): the particles of the inner surface
//! start with a radial velocity v0. The outer surface is held (the lining cast against rock).
//! The run goes through the project's `World`/`Stepper` (forces, bond failure, contacts of the
//! broken bonds, neighbour rebuilds). Oracles:
//! * §5.4: the broken-bond fraction D_b of each 30° sector within 10 % of the ring's D_b;
//! * §5.3: |D_b(left) − D_b(right)|/D_b ≤ 10 % (and top/bottom), the mirror-exact halves.
//! * §5.4's 60° symmetry of the whole response, to 1e-6 of the largest displacement (the set-up
//!   is symmetric to round-off, so the 10 % would let a bias through).
//!
//! A second ring, at the default tunnel's resolution (R_in = 60 d, lining 16 d), is packed from
//! the lattice shifted against the ring's centre, so that it is symmetric only statistically:
//! there the 10 % of §5.3/§5.4 is the bound for the packing-induced scatter (measured 9.2 %
//! for the worst sector, 3.3 % between the halves).
//!
//! The default tunnel scene (examples/scenes/tunnel.toml) packs the lining from its mesh; its
//! symmetry depends on the packing being centred on the ring (branch `gmsh-groups`), so it is
//! not asserted here.

use demfem::dem::packing::BondSpec;
use demfem::dem::{ContactMaterial, Dem};
use demfem::step::{prime, Stepper};
use demfem::world::World;
use nalgebra::Vector3;
use std::f64::consts::PI;
#[path = "common/oracle.rs"]
mod oracle;

/// The ring R_in ≤ |x| ≤ R_out of hex-lattice sites (spacing 1, unit masses, k_n = 1,
/// k_T = 0.25), bonded to its neighbours with tensile strength `rn` and shear strength 2·rn,
/// bond damping ratio 0.05, contact friction 0.5. Returns it with the inner-surface particles.
fn ring(r_in: f64, r_out: f64, rn: f64) -> (Dem, Vec<usize>) {
    ring_shifted(r_in, r_out, rn, Vector3::zeros())
}

/// [`ring`] from the lattice shifted by `shift` against the ring's centre (no site at the
/// centre: the ring is then symmetric only statistically).
fn ring_shifted(r_in: f64, r_out: f64, rn: f64, shift: Vector3<f64>) -> (Dem, Vec<usize>) {
    let (kn, ks) = (1.0, 0.25);
    let mut dem = Dem::new(2);
    let dy = 3f64.sqrt() / 2.0;
    let (nj, ni) = ((r_out / dy).ceil() as i64 + 1, 2 * r_out.ceil() as i64 + 2);
    let mut inner = Vec::new();
    for j in -nj..=nj {
        for i in -ni..=ni {
            let x = (i as f64 + 0.5 * j as f64) + shift.x;
            let y = j as f64 * dy + shift.y;
            let r = (x * x + y * y).sqrt();
            if r >= r_in - 1e-9 && r <= r_out + 1e-9 {
                let k = dem.add_particle(Vector3::new(x, y, 0.0), 0.5, 1.0, kn, ks, 0, 0);
                if r < r_in + 1.0 {
                    inner.push(k);
                }
                if r > r_out - 1.0 {
                    dem.fixed[k] = true;
                }
            }
        }
    }
    dem.materials.push(ContactMaterial {
        friction: 0.5,
        damping_ratio: 0.05,
    });
    let spec = BondSpec {
        kn,
        ks,
        damping_ratio: 0.05,
        friction: 0.5,
        rn,
        rt: 2.0 * rn,
    };
    let made = dem.bond_body(0, 1e-6, spec);
    assert!(made > 2 * dem.len(), "a bonded lattice ring");
    dem.skin = 0.1;
    dem.rebuild();
    (dem, inner)
}

/// Sector (0..12) shares of the point `p`: one sector, or half to each of the two sectors
/// whose common boundary (a mirror line) the point lies on.
fn sectors(p: Vector3<f64>) -> [(usize, f64); 2] {
    let th = p.y.atan2(p.x).rem_euclid(2.0 * PI);
    let s = th / (PI / 6.0);
    let k = s.round();
    if (s - k).abs() < 1e-9 {
        let k = k as usize % 12;
        [(k, 0.5), ((k + 11) % 12, 0.5)]
    } else {
        [(s.floor() as usize % 12, 1.0), (0, 0.0)]
    }
}

/// What a ring blast left: broken and total bond weight per 30° sector (bond midpoints in the
/// reference configuration), D_b, the world and the reference positions.
struct Blast {
    broken: [f64; 12],
    total: [f64; 12],
    db: f64,
    world: World,
    x0: Vec<Vector3<f64>>,
    dt: f64,
}

impl Blast {
    /// D_b per 30° sector.
    fn per_sector(&self) -> [f64; 12] {
        std::array::from_fn(|k| self.broken[k] / self.total[k])
    }

    /// D_b of the sectors `ks` (mod 12) together.
    fn half(&self, ks: std::ops::Range<usize>) -> f64 {
        let (b, t): (f64, f64) = ks.fold((0.0, 0.0), |a, k| {
            (a.0 + self.broken[k % 12], a.1 + self.total[k % 12])
        });
        b / t
    }

    /// (left, right, top, bottom) D_b: sectors 3..9 (x < 0) against 9..15, 0..6 against 6..12.
    fn halves(&self) -> [f64; 4] {
        [
            self.half(3..9),
            self.half(9..15),
            self.half(0..6),
            self.half(6..12),
        ]
    }
}

/// Runs the ring blast (impulse v0 = 0.03 on the inner layer) to `t_end` at half the
/// Gershgorin step.
fn blast(dem: Dem, inner: &[usize], t_end: impl Fn(&[Vector3<f64>]) -> f64) -> Blast {
    let mut dem = dem;
    for &i in inner {
        let x = dem.x[i];
        dem.v[i] = x / x.norm() * 0.03;
    }
    let mut total = [0.0f64; 12];
    let mids: Vec<Vector3<f64>> = dem
        .bonds
        .iter()
        .map(|b| 0.5 * (dem.x[b.i as usize] + dem.x[b.j as usize]))
        .collect();
    for m in &mids {
        for (k, w) in sectors(*m) {
            total[k] += w;
        }
    }
    let n_bonds = dem.bonds.len();
    let x0 = dem.x.clone();
    let t_end = t_end(&x0);
    let mut world = World::empty(2, 1.0);
    world.settings.parallel = false;
    let dt = 0.5 * dem.gershgorin_dt();
    world.dem = Some(dem);
    world.settings.dt_fixed = Some(dt);
    prime(&mut world);
    let mut stepper = Stepper::new();
    while world.time < t_end {
        stepper.subcycle(&mut world, dt).expect("ring blast run");
    }
    let d = world.dem.as_ref().unwrap();
    assert_eq!(d.bonds.len(), n_bonds);
    assert!(d.non_finite().is_none());
    let mut broken = [0.0f64; 12];
    for (b, m) in d.bonds.iter().zip(&mids) {
        if b.broken {
            for (k, w) in sectors(*m) {
                broken[k] += w;
            }
        }
    }
    let db = broken.iter().sum::<f64>() / n_bonds as f64;
    Blast {
        broken,
        total,
        db,
        world,
        x0,
        dt,
    }
}

#[test]
fn ring_blast_off_centre_packing() {
    // The lattice shifted by (0.31, 0.17) d: no lattice symmetry about the ring's centre, so
    // the sectors differ by the packing alone — the "packing-induced scatter" that §5.3/§5.4's
    // 10 % is for. The ring has the default tunnel's resolution (inner radius 1.5 m, lining
    // 0.4 m, particles of 12.5 mm radius: 60 d and 16 d); at 12 d × 12 d a sector holds only
    // 6 d of the inner surface and the impulse each sector receives varies by the packing.
    let (dem, inner) = ring_shifted(60.0, 76.0, 2e-3, Vector3::new(0.31, 0.17, 0.0));
    // Three lining transits (c_L ≈ 1.1 d per unit time) over the packing's radial span.
    let res = blast(dem, &inner, |x0| {
        let r: Vec<f64> = x0.iter().map(|p| p.norm()).collect();
        let span =
            r.iter().cloned().fold(0.0, f64::max) - r.iter().cloned().fold(f64::INFINITY, f64::min);
        3.0 * span / 1.1
    });
    let (per, db, h) = (res.per_sector(), res.db, res.halves());
    let worst = per.iter().map(|x| (x / db - 1.0).abs()).fold(0.0, f64::max);
    let lr = (h[0] - h[1]).abs() / db;
    let tb = (h[2] - h[3]).abs() / db;
    println!(
        "DAMAGE-SYMMETRY off-centre packing: D_b {db:.4}; per sector {:?}; worst {worst:.2e}; left/right {lr:.2e}, top/bottom {tb:.2e}",
        per.iter().map(|x| format!("{x:.4}")).collect::<Vec<_>>()
    );
    oracle::report(
        "DAMAGE-SYMMETRY",
        "ring_blast_off_centre_packing:sector",
        "0.1",
        format!("{worst:.2e}"),
    );
    oracle::report(
        "DAMAGE-SYMMETRY",
        "ring_blast_off_centre_packing:left/right",
        "0.1",
        format!("{:.2e}", lr.max(tb)),
    );
    assert!(per.iter().all(|&x| x > 0.0) && db < 0.5);
    assert!(worst <= 0.1, "D_b per 30° sector within 10 % (§5.4)");
    assert!(lr <= 0.1 && tb <= 0.1, "§5.3 symmetry metric");
}

#[test]
fn ring_blast_breaks_bonds_symmetrically() {
    let (r_in, r_out) = (12.25, 24.25);
    // Failure strain R_n/(k_n d) = 2e-3; the inner layer starts at v0 = 0.03 (strain ≈ v0/c ≈
    // 0.03 at the surface, decaying as the wave spreads). The radii are off the lattice's
    // site distances √(i² + ij + j²) (12.25² = 150.06, 13.25², 23.25², 24.25² not integers),
    // so that no site's membership of the ring, the inner layer or the held layer depends on
    // the rounding of its distance (with R_in = 12, sites at distance 13 fell on either side
    // of the inner-layer bound depending on their direction, and the sectors differed by 8 %).
    let (dem, inner) = ring(r_in, r_out, 2e-3);
    // The wave crosses the lining (12 d at c_L ≈ 1.1 d per unit time) about 3 times.
    let res = blast(dem, &inner, |_| 3.0 * (r_out - r_in) / 1.1);
    let (broken, x0, world, dt) = (res.broken, &res.x0, &res.world, res.dt);
    let d = world.dem.as_ref().unwrap();
    let n_bonds = d.bonds.len();
    // Rotation by 60° about the centre maps the ring onto itself: site i onto site j(i), and
    // the displacement of j must be the rotated displacement of i.
    let (c, s) = ((PI / 3.0).cos(), (PI / 3.0).sin());
    let rot = |p: Vector3<f64>| Vector3::new(c * p.x - s * p.y, s * p.x + c * p.y, 0.0);
    let mut rot_err: f64 = 0.0;
    let mut umax: f64 = 0.0;
    for (i, p) in x0.iter().enumerate() {
        let q = rot(*p);
        let j = (0..x0.len())
            .min_by(|&a, &b| (x0[a] - q).norm().total_cmp(&(x0[b] - q).norm()))
            .unwrap();
        assert!(
            (x0[j] - q).norm() < 1e-9,
            "the ring is invariant under a 60° rotation"
        );
        let ui = d.x[i] - x0[i];
        umax = umax.max(ui.norm());
        rot_err = rot_err.max((rot(ui) - (d.x[j] - x0[j])).norm());
    }
    let rot_err = rot_err / umax;
    let n_broken: f64 = broken.iter().sum();
    let db = res.db;
    let db_sector = res.per_sector();
    let worst = db_sector
        .iter()
        .map(|x| (x / db - 1.0).abs())
        .fold(0.0, f64::max);
    let [left, right, top, bottom] = res.halves();
    let lr = (left - right).abs() / db;
    let tb = (top - bottom).abs() / db;
    println!(
        "DAMAGE-SYMMETRY ring {r_in}–{r_out} d, {} particles, {n_bonds} bonds, Δt {dt:.3}, t {:.1}: \
         D_b {db:.4} ({n_broken} broken); per 30° sector {:?}; worst |D_b,s/D_b − 1| {worst:.2e}; \
         left/right {lr:.2e}, top/bottom {tb:.2e}; 60° rotation: displacement mismatch {rot_err:.1e} of the largest",
        d.len(),
        world.time,
        db_sector
            .iter()
            .map(|x| format!("{x:.4}"))
            .collect::<Vec<_>>()
    );
    oracle::report(
        "DAMAGE-SYMMETRY",
        "ring_blast_breaks_bonds_symmetrically:sector",
        "0.1",
        format!("{worst:.2e}"),
    );
    oracle::report(
        "DAMAGE-SYMMETRY",
        "ring_blast_breaks_bonds_symmetrically:left/right",
        "0.1",
        format!("{lr:.2e}"),
    );
    oracle::report(
        "DAMAGE-SYMMETRY",
        "ring_blast_breaks_bonds_symmetrically:rot60",
        "1e-6",
        format!("{rot_err:.1e}"),
    );
    // The test decides only if the blast breaks a fair number of bonds in every sector but
    // not the whole lining.
    assert!(
        broken.iter().all(|&b| b >= 30.0) && db < 0.5,
        "the load must damage, not destroy, the lining: {broken:?}"
    );
    assert!(worst <= 0.1, "D_b per 30° sector within 10 % (§5.4)");
    assert!(lr <= 0.1 && tb <= 0.1, "§5.3 symmetry metric");
    // Here the set-up is symmetric to round-off (no packing scatter), so the code must keep it
    // far tighter than 10 %: the displacement field after the break-up must map onto itself
    // under the 60° rotation (the x and y mirrors hold exactly in floating point, the rotation
    // to round-off, which the cascade of breaks amplifies; 1e-6 of the largest displacement
    // leaves room for that and still catches any direction-dependent force, rebuild or
    // break-ordering bias, which shows at the level of the load itself).
    assert!(
        rot_err <= 1e-6,
        "the response keeps the ring's 60° symmetry"
    );
}
