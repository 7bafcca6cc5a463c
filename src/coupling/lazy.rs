//! Lazy packings of adaptive bodies: the lattice of a body is a function of position, and its
//! particles and bonds are created when their element is about to need them (when the element
//! converts or a node of it gets α > 0), not held dormant from t = 0.
//!
//! A body's lattice is the one [`crate::dem::packing::pack_mesh`] generates over the mesh's
//! bounding box (hexagonal in 2D, fcc in 3D, or the fcc of the given lattice constant); a site
//! is named by its integer lattice coordinates ([`Key`]: i, j, k and the fcc basis index), its
//! centre is computed by the same expression as there, its owner is the first cell of the
//! body's [`CellBins`] holding it (the rule of [`crate::dem::packing::Locator`]), and it is kept
//! only if it is clear of the boundary (the rule of
//! [`crate::dem::packing::clear_of_boundary`], with the boundary faces binned on the same grid).
//! So the set of sites, their owners and positions are exactly those of the eager packing; only
//! the particle numbering follows the order of creation. Bonds are local: a new particle is
//! bonded to the existing particles at neighbouring lattice coordinates (found through
//! [`Lattice::map`]) whose distance is within the bonding tolerance.
//!
//! At the first conversion one pass over the lattice (no particle stored; a transient bit per
//! lattice point) counts the sites of every element, the bonds of the full packing (added to
//! `bond_stats.initial`, so that `damage.brokenBondFraction` keeps its denominator), and, for
//! an element that holds no site, the site nearest its centroid (its mass carrier). All of it
//! is FEM-sized. The build only checks that some particle fits.
//!
//! [`materialise`] is called at the start of every conversion batch: it predicts the batch's
//! converted set (the queue and the elements it leaves with α = 1 at every node), takes the
//! elements within `layers` rings of it (their nodes may get α > 0) and those within a bond
//! length of these (their particles may become slaves of a bond of positive weight), and
//! creates the particles of those not yet created, with their bonds, owner data and carriers.
//! If the particles would pass `solver.max_particles`, or their storage cannot be reserved, it
//! creates nothing, clears the queue and leaves the message in [`Lattice::error`]; the stepper
//! stops the run with it.

use super::{shape_at, Coupling};
use crate::dem::grid::min_image;
use crate::dem::packing::{barycentric_of, BondSpec, CellBins};
use crate::dem::Dem;
use crate::fem::Fem;
use crate::mesh::{Mesh, NONE};
use nalgebra::Vector3;
use serde::{Deserialize, Serialize};
use std::collections::{BTreeMap, BTreeSet};

/// Integer lattice coordinates of a site: (i, j, k, basis) in 3D, (i, j, 0, 0) in 2D.
pub type Key = [i32; 4];

/// Bonding tolerance of the packings: a pair is bonded when its gap is below 1e-6 (r_i + r_j).
const BOND_TOL: f64 = 1e-6;

/// The lattice of one adaptive body and what its particles are made of.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct BodyLattice {
    /// Body index.
    pub body: u32,
    /// Body name (for messages).
    pub name: String,
    /// Global element range of the body.
    pub elems: (u32, u32),
    /// Dimension.
    pub dim: usize,
    /// Particle radius (m).
    pub r: f64,
    /// fcc cube edge when given (`lattice_constant`), else touching spheres.
    pub fcc: Option<f64>,
    /// Mesh bounding box (m), which the lattice covers.
    pub lo: Vector3<f64>,
    /// Upper corner.
    pub hi: Vector3<f64>,
    /// Lattice mass of a particle (kg).
    pub mass: f64,
    /// Contact stiffnesses (N/m).
    pub kn: f64,
    /// Tangential.
    pub ks: f64,
    /// Material index.
    pub material: u32,
    /// Bond parameters.
    pub spec: BondSpec,
    /// Cell bins (local cell indices).
    pub bins: CellBins,
    /// Boundary faces (global nodes; NONE-padded in 2D as u32::MAX).
    pub faces: Vec<[u32; 3]>,
    /// Per bin: first index into `face_items` (faces whose box grown by r overlaps the bin).
    pub face_start: Vec<u32>,
    /// Faces, grouped by bin.
    pub face_items: Vec<u32>,
}

impl BodyLattice {
    /// Lattice index ranges (per axis) of the whole lattice: 2D (nx of an even row, ny); 3D
    /// cells per axis.
    fn extent(&self) -> [i64; 3] {
        let d = 2.0 * self.r;
        if self.dim == 2 {
            let dy = d * 3f64.sqrt() / 2.0;
            let ny = ((self.hi.y - self.lo.y - 2.0 * self.r) / dy)
                .floor()
                .max(0.0) as i64
                + 1;
            [i64::MAX, ny, 1]
        } else if let Some(a) = self.fcc {
            let n = |k: usize| ((self.hi[k] - self.lo[k]) / a).ceil().max(0.0) as i64 + 1;
            [n(0), n(1), n(2)]
        } else {
            let a = d * 2f64.sqrt();
            let n = |k: usize| ((self.hi[k] - self.lo[k]) / a).ceil().max(1.0) as i64 + 1;
            [n(0), n(1), n(2)]
        }
    }

    /// Centre of the site `key`, if the lattice holds it (the expressions of
    /// [`crate::dem::packing::lattice_points`] and [`crate::dem::packing::fcc_points`]).
    pub fn position(&self, key: Key) -> Option<Vector3<f64>> {
        self.position_in(&self.extent(), key)
    }

    /// [`BodyLattice::position`] given the lattice's extent.
    fn position_in(&self, n: &[i64; 3], key: Key) -> Option<Vector3<f64>> {
        let (lo, hi, r) = (self.lo, self.hi, self.r);
        let d = 2.0 * r;
        let [i, j, k, b] = key;
        if i < 0 || j < 0 || k < 0 || (j as i64) >= n[1] {
            return None;
        }
        if self.dim == 2 {
            let dy = d * 3f64.sqrt() / 2.0;
            let off = if j % 2 == 1 { r } else { 0.0 };
            let nx = ((hi.x - lo.x - 2.0 * r - off) / d).floor().max(-1.0) as i64 + 1;
            if (i as i64) >= nx.max(0) {
                return None;
            }
            let y = lo.y + r + j as f64 * dy;
            return Some(Vector3::new(lo.x + r + off + i as f64 * d, y, 0.0));
        }
        if (i as i64) >= n[0] || (k as i64) >= n[2] || !(0..4).contains(&b) {
            return None;
        }
        let basis = fcc_basis();
        let c = Vector3::new(i as f64, j as f64, k as f64);
        match self.fcc {
            Some(a) => {
                let p = lo + (c + basis[b as usize]) * a;
                (0..3).all(|q| p[q] < hi[q] - 1e-9 * a).then_some(p)
            }
            None => {
                let a = d * 2f64.sqrt();
                let p = lo + Vector3::repeat(r) + (c + basis[b as usize]) * a;
                (0..3).all(|q| p[q] <= hi[q] - r + 1e-9 * a).then_some(p)
            }
        }
    }

    /// Visits, in lattice order, the sites of the lattice whose centres may lie in the box
    /// [a, b] (index ranges rounded outwards, with a margin of 1e-6 lattice steps).
    pub fn for_each_in_box(
        &self,
        a: &Vector3<f64>,
        b: &Vector3<f64>,
        mut f: impl FnMut(Key, Vector3<f64>),
    ) {
        let n = self.extent();
        self.keys_in_box(a, b, |key| {
            if let Some(p) = self.position_in(&n, key) {
                f(key, p);
            }
        });
    }

    /// The keys [`BodyLattice::for_each_in_box`] visits, and a few beyond the lattice's edge
    /// (whose position is None).
    fn keys_in_box(&self, a: &Vector3<f64>, b: &Vector3<f64>, mut f: impl FnMut(Key)) {
        let d = 2.0 * self.r;
        let n = self.extent();
        // Indices i with origin + (i + shift) step in [lo, hi], shift in [s0, s1].
        let range = |lo: f64, hi: f64, step: f64, origin: f64, s0: f64, s1: f64, n: i64| {
            let s = ((lo - origin) / step - s1 - 1e-6).floor().max(0.0);
            let e = ((hi - origin) / step - s0 + 1e-6).ceil();
            let e = (e.max(-1.0) as i64).min(n.saturating_sub(1));
            (s as i64, e)
        };
        if self.dim == 2 {
            let dy = d * 3f64.sqrt() / 2.0;
            let (j0, j1) = range(a.y, b.y, dy, self.lo.y + self.r, 0.0, 0.0, n[1]);
            let nx = ((self.hi.x - self.lo.x - 2.0 * self.r) / d)
                .floor()
                .max(-1.0) as i64
                + 1;
            for j in j0..=j1 {
                let (i0, i1) = range(a.x, b.x, d, self.lo.x + self.r, 0.0, 0.5, nx);
                for i in i0..=i1 {
                    f([i as i32, j as i32, 0, 0]);
                }
            }
            return;
        }
        let (step, origin) = match self.fcc {
            Some(a) => (a, self.lo),
            None => (d * 2f64.sqrt(), self.lo + Vector3::repeat(self.r)),
        };
        let r = |q: usize| range(a[q], b[q], step, origin[q], 0.0, 0.5, n[q]);
        let ((i0, i1), (j0, j1), (k0, k1)) = (r(0), r(1), r(2));
        for k in k0..=k1 {
            for j in j0..=j1 {
                for i in i0..=i1 {
                    for bb in 0..4 {
                        f([i as i32, j as i32, k as i32, bb]);
                    }
                }
            }
        }
    }

    /// Order of sites in the eager packing (lattice generation order).
    fn order(key: &Key) -> [i32; 4] {
        [key[2], key[1], key[0], key[3]]
    }

    /// The element owning a centre at `p`: the first of the body's cells holding it (global
    /// index), as [`crate::dem::packing::Locator::locate`] finds it.
    pub fn owner(&self, fem: &Fem, p: &Vector3<f64>) -> Option<usize> {
        let npe = self.dim + 1;
        self.bins
            .candidates(self.dim, p)
            .iter()
            .map(|&c| self.elems.0 as usize + c as usize)
            .find(|&e| {
                // Clearly inside or outside (beyond 1e-6, far above the round-off between the
                // element's shape functions and the barycentric coordinates): decided by the
                // shape functions; near the boundary by the exact rule of the locator.
                let n = shape_at(fem, e, p);
                let min = n[..npe].iter().copied().fold(f64::INFINITY, f64::min);
                if min >= 1e-6 {
                    return true;
                }
                if min < -1e-6 {
                    return false;
                }
                let el = &fem.elems[e];
                let mut x = [Vector3::zeros(); 4];
                for k in 0..npe {
                    x[k] = fem.x0[el.nodes[k] as usize];
                }
                barycentric_of(self.dim, &x, p).iter().all(|&b| b >= -1e-9)
            })
    }

    /// Whether element `e` owns a centre at `p`: [`BodyLattice::owner`] is `e`. Decided by the
    /// element's own shape functions when `p` is clearly inside or outside it (beyond 1e-6 of
    /// the element, where no other cell of a conforming mesh of cells within a factor 1000 in
    /// size can hold it within the 1e-9 tolerance), by the full rule near its boundary.
    pub fn owns(&self, fem: &Fem, e: usize, p: &Vector3<f64>) -> bool {
        let n = shape_at(fem, e, p);
        let min = n[..self.dim + 1]
            .iter()
            .copied()
            .fold(f64::INFINITY, f64::min);
        if min >= 1e-6 {
            true
        } else if min < -1e-6 {
            false
        } else {
            self.owner(fem, p) == Some(e)
        }
    }

    /// Whether a particle centred at `p` lies within the domain: at least r (less 1e-6 r) from
    /// every boundary face ([`crate::dem::packing::clear_of_boundary`]).
    pub fn clear(&self, fem: &Fem, p: &Vector3<f64>) -> bool {
        let r = self.r;
        let reach = r * (1.0 - 1e-6);
        let nf = self.dim;
        let l = self.bins.lin(self.bins.clamped(self.dim, p));
        self.face_items[self.face_start[l] as usize..self.face_start[l + 1] as usize]
            .iter()
            .all(|&fi| {
                let f = &self.faces[fi as usize];
                let node = |k: usize| fem.x0[f[k] as usize];
                let mut lo = Vector3::repeat(f64::INFINITY);
                let mut hi = Vector3::repeat(f64::NEG_INFINITY);
                for k in 0..nf {
                    lo = lo.inf(&node(k));
                    hi = hi.sup(&node(k));
                }
                let (lo, hi) = (lo - Vector3::repeat(r), hi + Vector3::repeat(r));
                if (0..self.dim).any(|k| p[k] < lo[k] || p[k] > hi[k]) {
                    return true;
                }
                let q = if self.dim == 2 {
                    let (a, b) = (node(0), node(1));
                    let ab = b - a;
                    let t = ((p - a).dot(&ab) / ab.norm_squared()).clamp(0.0, 1.0);
                    a + ab * t
                } else {
                    crate::dem::face_contact::closest_triangle(p, &node(0), &node(1), &node(2)).1
                };
                (p - q).norm() >= reach
            })
    }

    /// The owner of the site `key` if it is a site of the packing (inside the mesh, clear of
    /// the boundary), with its centre.
    pub fn site(&self, fem: &Fem, key: Key) -> Option<(usize, Vector3<f64>)> {
        let p = self.position(key)?;
        let e = self.owner(fem, &p)?;
        self.clear(fem, &p).then_some((e, p))
    }
}

/// Keys of the lattice neighbours that may be within bonding distance of `key`.
fn neighbours(dim: usize, key: Key) -> impl Iterator<Item = Key> {
    let dim3 = dim == 3;
    let [i, j, k, _] = key;
    let dk = if dim3 { -1..=1 } else { 0..=0 };
    dk.flat_map(move |c| {
        (-1..=1).flat_map(move |b| {
            (-1..=1).flat_map(move |a| {
                let nb = if dim3 { 0..4 } else { 0..1 };
                nb.map(move |s| [i + a, j + b, k + c, s])
            })
        })
    })
    .filter(move |n| *n != key)
}

/// One bit per lattice point of a body (transient, for the build pass).
struct Bits {
    n: [i64; 3],
    words: Vec<u64>,
}

impl Bits {
    fn new(bl: &BodyLattice) -> Self {
        let mut n = bl.extent();
        if bl.dim == 2 {
            n[0] = ((bl.hi.x - bl.lo.x) / (2.0 * bl.r)).ceil().max(0.0) as i64 + 2;
        }
        let total = (n[0] * n[1] * n[2] * 4) as usize;
        Bits {
            n,
            words: vec![0; total / 64 + 1],
        }
    }
    fn index(&self, key: Key) -> Option<usize> {
        let [i, j, k, b] = key.map(|v| v as i64);
        if i < 0 || j < 0 || k < 0 || i >= self.n[0] || j >= self.n[1] || k >= self.n[2] {
            return None;
        }
        Some((((k * self.n[1] + j) * self.n[0] + i) * 4 + b) as usize)
    }
    fn set(&mut self, key: Key) {
        let i = self.index(key).expect("a lattice point");
        self.words[i / 64] |= 1 << (i % 64);
    }
    fn get(&self, key: Key) -> bool {
        self.index(key)
            .is_some_and(|i| self.words[i / 64] & (1 << (i % 64)) != 0)
    }
}

fn fcc_basis() -> [Vector3<f64>; 4] {
    [
        Vector3::new(0.0, 0.0, 0.0),
        Vector3::new(0.5, 0.5, 0.0),
        Vector3::new(0.5, 0.0, 0.5),
        Vector3::new(0.0, 0.5, 0.5),
    ]
}

/// The lazy packings of a world's adaptive bodies.
#[derive(Clone, Debug, Default, Serialize, Deserialize)]
pub struct Lattice {
    /// The adaptive bodies.
    pub bodies: Vec<BodyLattice>,
    /// Per element: index into `bodies` (u32::MAX: not adaptive).
    pub elem_body: Vec<u32>,
    /// Per element: number of sites it owns.
    pub sites: Vec<u32>,
    /// Per element: its particles have been created.
    pub done: Vec<bool>,
    /// Elements that own no site: the site (body, key) of their mass carrier.
    pub siteless: BTreeMap<u32, (u32, Key)>,
    /// Per carrier site (body, key): the siteless elements it carries.
    pub carried_by: BTreeMap<(u32, Key), Vec<u32>>,
    /// Created particles by site (body, key).
    pub map: BTreeMap<(u32, Key), u32>,
    /// Node → adaptive elements (CSR start).
    pub node_start: Vec<u32>,
    /// Node → adaptive elements (items).
    pub node_items: Vec<u32>,
    /// Largest number of particles (`solver.max_particles`).
    pub max_particles: usize,
    /// The scene file (for messages).
    pub scene: String,
    /// Set when a batch could not create its particles: (scene key, message).
    pub error: Option<(String, String)>,
    /// Per body: its lattice pass ([`Lattice::count_body`]) is done.
    pub counted: Vec<bool>,
}

impl Lattice {
    /// An empty lattice for `ne` elements and `nn` nodes.
    pub fn new(ne: usize, max_particles: usize, scene: String) -> Self {
        Lattice {
            elem_body: vec![u32::MAX; ne],
            sites: vec![0; ne],
            done: vec![false; ne],
            max_particles,
            scene,
            ..Default::default()
        }
    }

    /// Adds the adaptive body whose elements start at `e0` (its mesh `mesh`, its node `i` the
    /// global node `nodes[i]`): bins, boundary faces, and the build pass (site counts, bond
    /// count, carriers of siteless elements).
    pub fn add_body(
        &mut self,
        fem: &Fem,
        mesh: &Mesh,
        nodes: &[usize],
        mut bl: BodyLattice,
    ) -> bool {
        let dim = mesh.dim;
        let r = bl.r;
        bl.bins = CellBins::new(mesh);
        let faces = mesh.boundary_faces();
        bl.faces = faces
            .iter()
            .map(|f| {
                let mut n = [u32::MAX; 3];
                for (k, &i) in f.nodes.iter().enumerate() {
                    if i != NONE {
                        n[k] = nodes[i] as u32;
                    }
                }
                n
            })
            .collect();
        let boxes = faces.iter().map(|f| {
            let mut lo = Vector3::repeat(f64::INFINITY);
            let mut hi = Vector3::repeat(f64::NEG_INFINITY);
            for &n in &f.nodes[..dim] {
                lo = lo.inf(&mesh.nodes[n]);
                hi = hi.sup(&mesh.nodes[n]);
            }
            (lo - Vector3::repeat(r), hi + Vector3::repeat(r))
        });
        let (fs, fi) = bl.bins.bin_boxes(dim, boxes);
        bl.face_start = fs;
        bl.face_items = fi;
        let bi = self.bodies.len() as u32;
        let (e0, e1) = (bl.elems.0 as usize, bl.elems.1 as usize);
        for e in e0..e1 {
            self.elem_body[e] = bi;
        }
        // Whether any particle fits (the first element holding a site ends the scan); the
        // full pass waits for the first conversion ([`Lattice::count_body`]).
        let fits = (e0..e1).any(|e| {
            let (a, b) = elem_box(fem, e);
            let mut any = false;
            bl.for_each_in_box(&a, &b, |_, p| {
                any = any || (bl.owns(fem, e, &p) && bl.clear(fem, &p));
            });
            any
        });
        self.bodies.push(bl);
        self.counted.push(false);
        fits
    }

    /// The pass over body `bi`'s lattice, at its first conversion: the sites of every element,
    /// the carrier of each element that holds none, and the number of bonds of the full
    /// packing (returned).
    fn count_body(&mut self, fem: &Fem, bi: u32) -> usize {
        let bl = self.bodies[bi as usize].clone();
        let dim = bl.dim;
        let r = bl.r;
        let (e0, e1) = (bl.elems.0 as usize, bl.elems.1 as usize);
        // One pass over the elements: the sites each owns (a bit per lattice point).
        let mut valid = Bits::new(&bl);
        for e in e0..e1 {
            let (a, b) = elem_box(fem, e);
            let mut n = 0;
            bl.for_each_in_box(&a, &b, |key, p| {
                if bl.owns(fem, e, &p) && bl.clear(fem, &p) {
                    n += 1;
                    valid.set(key);
                }
            });
            self.sites[e] = n;
        }
        let (lo, hi) = (bl.lo, bl.hi);
        let mut bonds = 0;
        let ext = bl.extent();
        let lim = (1.0 + BOND_TOL) * 2.0 * r;
        bl.keys_in_box(&lo, &hi, |key| {
            if !valid.get(key) {
                return;
            }
            let p = bl.position_in(&ext, key).expect("a site");
            for n in neighbours(dim, key) {
                if BodyLattice::order(&n) > BodyLattice::order(&key) && valid.get(n) {
                    let q = bl.position_in(&ext, n).expect("a site");
                    if (q - p).norm() <= lim {
                        bonds += 1;
                    }
                }
            }
        });
        // Carriers of the elements that hold no site: the site nearest the centroid (ties
        // by lattice order, as the eager packing's particle index).
        let npe = dim + 1;
        let diag = (hi - lo).norm().max(r);
        for e in e0..e1 {
            if self.sites[e] > 0 {
                continue;
            }
            let el = &fem.elems[e];
            let xc: Vector3<f64> = el.nodes[..npe]
                .iter()
                .map(|&n| fem.x0[n as usize])
                .sum::<Vector3<f64>>()
                / npe as f64;
            let mut reach = 2.0 * r;
            loop {
                let mut best: Option<(f64, Key)> = None;
                let span = Vector3::repeat(reach);
                bl.keys_in_box(&(xc - span), &(xc + span), |key| {
                    if !valid.get(key) {
                        return;
                    }
                    let p = bl.position_in(&ext, key).expect("a site");
                    let d = (p - xc).norm_squared();
                    if best.is_none_or(|b| {
                        d.total_cmp(&b.0)
                            .then(BodyLattice::order(&key).cmp(&BodyLattice::order(&b.1)))
                            .is_lt()
                    }) {
                        best = Some((d, key));
                    }
                });
                if let Some((d, key)) = best {
                    if d.sqrt() <= reach {
                        self.siteless.insert(e as u32, (bi, key));
                        self.carried_by.entry((bi, key)).or_default().push(e as u32);
                        break;
                    }
                }
                if reach > 2.0 * diag {
                    break;
                }
                reach *= 2.0;
            }
        }
        self.counted[bi as usize] = true;
        bonds
    }

    /// Node → adaptive element adjacency (after every body is added).
    pub fn finish(&mut self, fem: &Fem) {
        let npe = fem.npe();
        let nn = fem.x0.len();
        let mut count = vec![0u32; nn + 1];
        for (e, el) in fem.elems.iter().enumerate() {
            if self.elem_body[e] != u32::MAX {
                for &n in &el.nodes[..npe] {
                    count[n as usize + 1] += 1;
                }
            }
        }
        for n in 0..nn {
            count[n + 1] += count[n];
        }
        let mut items = vec![0u32; count[nn] as usize];
        let mut fill = count.clone();
        for (e, el) in fem.elems.iter().enumerate() {
            if self.elem_body[e] != u32::MAX {
                for &n in &el.nodes[..npe] {
                    items[fill[n as usize] as usize] = e as u32;
                    fill[n as usize] += 1;
                }
            }
        }
        self.node_start = count;
        self.node_items = items;
    }

    fn elems_of(&self, n: u32) -> &[u32] {
        &self.node_items
            [self.node_start[n as usize] as usize..self.node_start[n as usize + 1] as usize]
    }
}

fn elem_box(fem: &Fem, e: usize) -> (Vector3<f64>, Vector3<f64>) {
    let mut lo = Vector3::repeat(f64::INFINITY);
    let mut hi = Vector3::repeat(f64::NEG_INFINITY);
    for &n in &fem.elems[e].nodes[..fem.npe()] {
        lo = lo.inf(&fem.x0[n as usize]);
        hi = hi.sup(&fem.x0[n as usize]);
    }
    (lo, hi)
}

/// The elements whose particles the conversion of `queue` may touch (see the module notes).
fn needed(cpl: &Coupling, fem: &Fem, queue: &[u32]) -> BTreeSet<u32> {
    let lat = &cpl.lattice;
    let npe = fem.npe();
    let adaptive_active = |e: u32| cpl.adaptive[e as usize] && fem.elems[e as usize].active;
    // The batch's converted set: the queue and the elements it leaves with α = 1 everywhere.
    let mut conv: BTreeSet<u32> = queue
        .iter()
        .copied()
        .filter(|&e| cpl.adaptive[e as usize])
        .collect();
    let mut conv_nodes: BTreeSet<u32> = BTreeSet::new();
    for &e in &conv {
        conv_nodes.extend(fem.elems[e as usize].nodes[..npe].iter().copied());
    }
    let mut frontier: Vec<u32> = conv.iter().copied().collect();
    while !frontier.is_empty() {
        let mut next = Vec::new();
        for &e in &frontier {
            for &n in &fem.elems[e as usize].nodes[..npe] {
                for &e2 in lat.elems_of(n) {
                    if conv.contains(&e2) || !adaptive_active(e2) {
                        continue;
                    }
                    let surrounded = fem.elems[e2 as usize].nodes[..npe]
                        .iter()
                        .all(|&m| cpl.alpha[m as usize] >= 1.0 || conv_nodes.contains(&m));
                    if surrounded {
                        conv.insert(e2);
                        next.push(e2);
                    }
                }
            }
        }
        for &e in &next {
            conv_nodes.extend(fem.elems[e as usize].nodes[..npe].iter().copied());
        }
        frontier = next;
    }
    // `layers` rings around it: their nodes may get α > 0.
    let mut set = conv.clone();
    let mut ring: Vec<u32> = conv.into_iter().collect();
    for _ in 0..cpl.layers {
        let mut next = Vec::new();
        for &e in &ring {
            for &n in &fem.elems[e as usize].nodes[..npe] {
                for &e2 in lat.elems_of(n) {
                    if set.insert(e2) {
                        next.push(e2);
                    }
                }
            }
        }
        ring = next;
    }
    // Within a bond length of those: a bond of positive weight may end in their particles.
    let mut out = set.clone();
    for &e in &set {
        let bl = &lat.bodies[lat.elem_body[e as usize] as usize];
        let reach = 2.0 * bl.r * (1.0 + BOND_TOL) * 1.01;
        let (lo, hi) = elem_box(fem, e as usize);
        let (lo, hi) = (lo - Vector3::repeat(reach), hi + Vector3::repeat(reach));
        let (ca, cb) = (bl.bins.clamped(bl.dim, &lo), bl.bins.clamped(bl.dim, &hi));
        for z in ca[2]..=cb[2] {
            for y in ca[1]..=cb[1] {
                for x in ca[0]..=cb[0] {
                    let l = bl.bins.lin([x, y, z]);
                    for &c in
                        &bl.bins.items[bl.bins.start[l] as usize..bl.bins.start[l + 1] as usize]
                    {
                        let e2 = bl.elems.0 + c;
                        if out.contains(&e2) {
                            continue;
                        }
                        let (a, b) = elem_box(fem, e2 as usize);
                        if (0..bl.dim).all(|k| a[k] <= hi[k] && b[k] >= lo[k]) {
                            out.insert(e2);
                        }
                    }
                }
            }
        }
    }
    out
}

/// Creates the particles and bonds of the elements the conversion of the queued elements is
/// about to need, and fills the coupling's per-particle arrays and carriers for them. On a
/// limit or a failed reservation: creates nothing, clears the queue, and sets
/// [`Lattice::error`]. Returns the elements whose carriers it set (created elements and
/// siteless ones given their carrier).
pub fn materialise(cpl: &mut Coupling, fem: &Fem, dem: &mut Dem) -> Vec<u32> {
    let mut carriers = Vec::new();
    if cpl.queue.is_empty() || cpl.lattice.bodies.is_empty() {
        return carriers;
    }
    for bi in 0..cpl.lattice.bodies.len() {
        if !cpl.lattice.counted[bi] {
            let bonds = cpl.lattice.count_body(fem, bi as u32);
            dem.bond_stats.initial += bonds;
        }
    }
    let want = needed(cpl, fem, &cpl.queue);
    let lat = &cpl.lattice;
    // The elements to create: the needed ones, and the owners of the carriers of the siteless
    // ones among them.
    let mut todo: BTreeSet<u32> = BTreeSet::new();
    for &e in &want {
        if !lat.done[e as usize] {
            todo.insert(e);
        }
        if let Some(&(b, key)) = lat.siteless.get(&e) {
            if !lat.map.contains_key(&(b, key)) {
                let bl = &lat.bodies[b as usize];
                if let Some((owner, _)) = bl.site(fem, key) {
                    todo.insert(owner as u32);
                }
            }
        }
    }
    if todo.is_empty() {
        return carriers;
    }
    let new: usize = todo.iter().map(|&e| lat.sites[e as usize] as usize).sum();
    let total = dem.len() + new;
    let names = {
        let mut names: Vec<&str> = todo
            .iter()
            .map(|&e| lat.bodies[lat.elem_body[e as usize] as usize].name.as_str())
            .collect();
        names.dedup();
        names.join("\", \"")
    };
    if total > lat.max_particles {
        let msg = format!(
            "converting {} elements of body \"{}\" needs {new} more particles, {total} in all, above the limit of {} particles (solver.max_particles, or the scene size limit): raise solver.max_particles, use larger particles, or a smaller adaptive region",
            cpl.queue.len(),
            names,
            lat.max_particles
        );
        cpl.lattice.error = Some(("solver.max_particles".into(), msg));
        cpl.queue.clear();
        return carriers;
    }
    let bonds_per = if fem.dim == 2 { 3 } else { 6 };
    if let Err(e) = reserve(cpl, dem, new, bonds_per * new) {
        let msg = format!(
            "converting {} elements of body \"{}\" needs {new} more particles ({total} in all) and about {} bonds, and their memory cannot be reserved ({e})",
            cpl.queue.len(),
            names,
            bonds_per * new
        );
        cpl.lattice.error = Some(("solver.max_particles".into(), msg));
        cpl.queue.clear();
        return carriers;
    }
    for &e in &todo {
        create_element(cpl, fem, dem, e as usize);
        carriers.push(e);
    }
    // Carriers of the siteless elements now needed.
    for &e in &want {
        let e = e as usize;
        if cpl.own_len[e] == 0 && cpl.carry_len[e] == 0 {
            if let Some(&(b, key)) = cpl.lattice.siteless.get(&(e as u32)) {
                if let Some(&p) = cpl.lattice.map.get(&(b, key)) {
                    cpl.carry_start[e] = cpl.carry.len() as u32;
                    cpl.carry.push((p, 1.0));
                    cpl.carry_len[e] = 1;
                    carriers.push(e as u32);
                }
            }
        }
        cpl.lattice.done[e] = true;
    }
    carriers
}

fn reserve(
    cpl: &mut Coupling,
    dem: &mut Dem,
    n: usize,
    nb: usize,
) -> Result<(), std::collections::TryReserveError> {
    dem.x.try_reserve(n)?;
    dem.x_ref.try_reserve(n)?;
    dem.v.try_reserve(n)?;
    dem.w.try_reserve(n)?;
    dem.f_ext.try_reserve(n)?;
    dem.f.try_reserve(n)?;
    dem.t.try_reserve(n)?;
    dem.radius.try_reserve(n)?;
    dem.mass.try_reserve(n)?;
    dem.inertia.try_reserve(n)?;
    dem.kn.try_reserve(n)?;
    dem.ks.try_reserve(n)?;
    dem.material.try_reserve(n)?;
    dem.body.try_reserve(n)?;
    dem.fixed.try_reserve(n)?;
    dem.rot_fixed.try_reserve(n)?;
    dem.slave.try_reserve(n)?;
    dem.active.try_reserve(n)?;
    dem.bonds.try_reserve(nb)?;
    cpl.owner.try_reserve(n)?;
    cpl.bary.try_reserve(n)?;
    cpl.full_mass.try_reserve(n)?;
    cpl.palpha.try_reserve(n)?;
    cpl.owned.try_reserve(n)?;
    cpl.carry.try_reserve(n)?;
    Ok(())
}

/// Creates the particles of element `e` (in lattice order), their bonds to the existing
/// particles of the body, and the element's owned list and carriers.
fn create_element(cpl: &mut Coupling, fem: &Fem, dem: &mut Dem, e: usize) {
    let lat = &cpl.lattice;
    let bi = lat.elem_body[e];
    let bl = &lat.bodies[bi as usize];
    let (lo, hi) = elem_box(fem, e);
    let mut keys: Vec<(Key, Vector3<f64>)> = Vec::new();
    bl.for_each_in_box(&lo, &hi, |key, p| {
        if lat.map.contains_key(&(bi, key)) {
            return;
        }
        if bl.owns(fem, e, &p) && bl.clear(fem, &p) {
            keys.push((key, p));
        }
    });
    keys.sort_by_key(|(k, _)| BodyLattice::order(k));
    let (r, mass, kn, ks, material, body, spec, dim) = (
        bl.r,
        bl.mass,
        bl.kn,
        bl.ks,
        bl.material,
        bl.body,
        bl.spec,
        bl.dim,
    );
    let density =
        |k: usize| fem.materials[fem.elems[k].material as usize].density * fem.elems[k].volume;
    let count = keys.len();
    cpl.own_start[e] = cpl.owned.len() as u32;
    cpl.own_len[e] = count as u32;
    cpl.carry_start[e] = cpl.carry.len() as u32;
    cpl.carry_len[e] = count as u32;
    let share = 1.0 / count.max(1) as f64;
    let lim = (1.0 + BOND_TOL) * 2.0 * r;
    for (key, x) in keys {
        let p = dem.add_particle(x, r, mass, kn, ks, material, body);
        dem.active[p] = false;
        let p32 = p as u32;
        cpl.owned.push(p32);
        cpl.carry.push((p32, share));
        cpl.owner.push(e as u32);
        cpl.bary.push(shape_at(fem, e, &x));
        cpl.palpha.push(0.0);
        // Its mass once everything it carries is converted, summed in element order.
        let mut parts: Vec<(u32, f64)> = vec![(e as u32, density(e) * share)];
        if let Some(list) = cpl.lattice.carried_by.get(&(bi, key)) {
            parts.extend(list.iter().map(|&k| (k, density(k as usize))));
        }
        parts.sort_by_key(|a| a.0);
        cpl.full_mass.push(parts.iter().fold(0.0, |s, a| s + a.1));
        for n in neighbours(dim, key) {
            let Some(&q) = cpl.lattice.map.get(&(bi, n)) else {
                continue;
            };
            let (qu, pu) = (q as usize, p);
            let l = min_image(dem.x_ref[pu] - dem.x_ref[qu], &dem.period).norm();
            if l > lim {
                continue;
            }
            let meff = mass * mass / (mass + mass);
            dem.bonds.push(spec.bond(q, p32, l, meff));
        }
        cpl.lattice.map.insert((bi, key), p32);
    }
    cpl.lattice.done[e] = true;
}
