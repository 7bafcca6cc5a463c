//! Damage and fragment metrics, computed once per output (communication) step. Fragments are
//! the connected components of particles over intact bonds (union-find with path halving and
//! union by size); a body's main piece is its component holding a support, or its largest one
//! when the body has no support; every other component is detached, and counts as a fragment
//! when it has at least `min_particles` particles. Finite elements are main bodies. The output
//! row itself (`World::outputs`) is in [`outputs`].

pub mod outputs;

use crate::dem::Dem;
use nalgebra::Vector3;
pub use outputs::Outputs;

/// Disjoint sets over `0..n`.
#[derive(Clone, Debug)]
pub struct UnionFind {
    parent: Vec<u32>,
    size: Vec<u32>,
}

impl UnionFind {
    /// `n` singletons.
    pub fn new(n: usize) -> Self {
        UnionFind {
            parent: (0..n as u32).collect(),
            size: vec![1; n],
        }
    }

    /// Representative of `i`'s set (path halving).
    pub fn find(&mut self, mut i: usize) -> usize {
        while self.parent[i] as usize != i {
            let p = self.parent[i] as usize;
            self.parent[i] = self.parent[p];
            i = self.parent[i] as usize;
        }
        i
    }

    /// Merges the sets of `a` and `b` (union by size).
    pub fn union(&mut self, a: usize, b: usize) {
        let (mut ra, mut rb) = (self.find(a), self.find(b));
        if ra == rb {
            return;
        }
        if self.size[ra] < self.size[rb] {
            std::mem::swap(&mut ra, &mut rb);
        }
        self.parent[rb] = ra as u32;
        self.size[ra] += self.size[rb];
    }
}

/// One connected piece of particles.
#[derive(Clone, Debug, PartialEq)]
pub struct Piece {
    /// Particles in it.
    pub particles: usize,
    /// Mass (kg).
    pub mass: f64,
    /// Centre-of-mass velocity (m/s).
    pub velocity: Vector3<f64>,
    /// Kinetic energy of its particles, translation and rotation (J).
    pub kinetic: f64,
    /// Body of its particles (of the first one).
    pub body: u32,
    /// A main piece: holds a support, or is the largest piece of an unsupported body.
    pub main: bool,
}

/// Fragment metrics (docs/design.md outputs `fragments.*`).
#[derive(Clone, Debug, Default, PartialEq)]
pub struct FragmentMetrics {
    /// Detached pieces with at least `min_particles` particles.
    pub count: usize,
    /// Mass of the largest such piece (kg).
    pub largest_mass: f64,
    /// Mass of all detached pieces, whatever their size (kg).
    pub ejected_mass: f64,
    /// Largest centre-of-mass speed over the counted fragments (m/s).
    pub max_speed: f64,
    /// Kinetic energy of the counted fragments (J).
    pub kinetic_energy: f64,
}

/// The connected pieces of the active particles over intact bonds, in order of their smallest
/// particle index (so independent of bond order). `attached` marks particles held by intact
/// elements (bridge ties): their pieces count with the mesh, as main pieces.
pub fn pieces(dem: &Dem, attached: Option<&[bool]>) -> Vec<Piece> {
    let n = dem.len();
    let mut uf = UnionFind::new(n);
    for b in &dem.bonds {
        let (i, j) = (b.i as usize, b.j as usize);
        if !b.broken && dem.active[i] && dem.active[j] {
            uf.union(i, j);
        }
    }
    // Held roots: a piece is held by the mesh through any fixed, attached or slave particle in it
    // (slaves are skipped below, but their bonds join pieces).
    let mut held = vec![false; n];
    for i in 0..n {
        if dem.active[i] && (dem.fixed[i] || dem.slave[i] || attached.is_some_and(|a| a[i])) {
            let r = uf.find(i);
            held[r] = true;
        }
    }
    let mut index = vec![u32::MAX; n];
    let mut out: Vec<Piece> = Vec::new();
    let mut momentum: Vec<Vector3<f64>> = Vec::new();
    let mut supported: Vec<bool> = Vec::new();
    for i in 0..n {
        if !dem.active[i] || dem.slave[i] {
            continue;
        }
        let r = uf.find(i);
        if index[r] == u32::MAX {
            index[r] = out.len() as u32;
            out.push(Piece {
                particles: 0,
                mass: 0.0,
                velocity: Vector3::zeros(),
                kinetic: 0.0,
                body: dem.body[i],
                main: false,
            });
            momentum.push(Vector3::zeros());
            supported.push(false);
        }
        let k = index[r] as usize;
        let p = &mut out[k];
        p.particles += 1;
        p.mass += dem.mass[i];
        p.kinetic += 0.5 * dem.mass[i] * dem.v[i].norm_squared()
            + 0.5 * dem.inertia[i] * dem.w[i].norm_squared();
        momentum[k] += dem.mass[i] * dem.v[i];
        supported[k] |= held[r];
    }
    for (k, p) in out.iter_mut().enumerate() {
        p.velocity = momentum[k] / p.mass;
        p.main = supported[k];
    }
    // Unsupported bodies: their largest piece is the main one (ties: the first).
    let bodies: std::collections::BTreeSet<u32> = out.iter().map(|p| p.body).collect();
    for b in bodies {
        if out.iter().any(|p| p.body == b && p.main) {
            continue;
        }
        let mut best: Option<usize> = None;
        for (k, p) in out.iter().enumerate() {
            if p.body == b && best.is_none_or(|m| p.mass > out[m].mass) {
                best = Some(k);
            }
        }
        if let Some(k) = best {
            out[k].main = true;
        }
    }
    out
}

/// Fragment metrics of the current state.
pub fn fragments(dem: &Dem, attached: Option<&[bool]>, min_particles: usize) -> FragmentMetrics {
    let mut m = FragmentMetrics::default();
    for p in pieces(dem, attached).iter().filter(|p| !p.main) {
        m.ejected_mass += p.mass;
        if p.particles >= min_particles {
            m.count += 1;
            m.largest_mass = m.largest_mass.max(p.mass);
            m.max_speed = m.max_speed.max(p.velocity.norm());
            m.kinetic_energy += p.kinetic;
        }
    }
    m
}
