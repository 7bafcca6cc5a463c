//! Damage and fragment metrics, computed once per output (communication) step. Fragments are
//! the connected components of particles over intact bonds (union-find with path halving and
//! union by size); a body's main piece is its component holding a support, or its largest one
//! when the body has no support; every other component is detached. The intact finite
//! elements form pieces too (components over shared nodes): one holding a supported node is
//! main. A main piece without any support (the largest piece of an unsupported body, a mesh
//! component torn off its supports) is detached as well when it moves away as a whole: its
//! centre-of-mass kinetic energy is at least half its kinetic energy ([`RIGID_SHARE`]).
//!
//! Every detached piece, whatever its size, counts in `fragments.ejectedMass`, `maxSpeed`
//! (its centre-of-mass speed) and `kineticEnergy`; `min_particles` filters only
//! `fragments.count` and `fragments.largestMass` (a mesh piece always counts as a fragment).
//!
//! The output row itself (`World::outputs`) is in [`outputs`].

pub mod damage;
pub mod outputs;

use crate::dem::Dem;
use nalgebra::Vector3;
pub use outputs::Outputs;

/// Share of a piece's kinetic energy in its centre-of-mass motion from which an unsupported
/// main piece counts as moving away (detached) rather than vibrating in place: ½: the
/// translation carries at least as much as everything else (vibration, spin) together.
pub const RIGID_SHARE: f64 = 0.5;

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
    /// Holds a support (a fixed particle, or one tied to the mesh).
    pub held: bool,
}

impl Piece {
    /// Whether the piece moves away as a whole: centre-of-mass kinetic energy ≥
    /// [`RIGID_SHARE`] of its kinetic energy, and some motion.
    pub fn moves_rigidly(&self) -> bool {
        let translation = 0.5 * self.mass * self.velocity.norm_squared();
        translation > 0.0 && translation >= RIGID_SHARE * self.kinetic
    }

    /// Whether the piece counts as detached in the fragment metrics.
    pub fn detached(&self) -> bool {
        !self.main || (!self.held && self.moves_rigidly())
    }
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
    /// Largest centre-of-mass speed over all detached pieces (m/s).
    pub max_speed: f64,
    /// Kinetic energy of all detached pieces (J).
    pub kinetic_energy: f64,
    /// Mass-weighted mean mass of all detached pieces, Σ m² / Σ m (kg; 0 without any): the
    /// mass of the piece a unit of ejected mass belongs to, on average (a one-number summary
    /// of the fragment-mass distribution).
    pub mean_mass: f64,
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
                held: false,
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
        p.held = supported[k];
    }
    // Unsupported bodies: their largest piece is the main one (ties: the first).
    mark_unsupported_mains(&mut out);
    out
}

/// In each body with no main piece (no support), its largest piece becomes the main one (ties:
/// the first).
fn mark_unsupported_mains(out: &mut [Piece]) {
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
}

/// Fragment metrics of the pieces `ps` (DEM or mesh pieces).
pub fn metrics_of(ps: &[Piece], min_particles: usize) -> FragmentMetrics {
    let mut m = FragmentMetrics::default();
    let mut sum_sq = 0.0;
    for p in ps.iter().filter(|p| p.detached()) {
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

/// Mass of the particles with at least one broken bond (kg): the damaged material, defined
/// alike for full DEM and adaptive bodies. Active particles only; `full_mass` (the coupling's
/// per-particle mass of a fully converted element, indexed like the particles; 0 or absent for
/// a particle of no adaptive element) replaces the particle's own mass, which in the bridge is
/// only a share α of it and for a slave is carried by the nodes.
pub fn damaged_mass(dem: &Dem, full_mass: Option<&[f64]>) -> f64 {
    let mut hit = vec![false; dem.len()];
    for b in dem.bonds.iter().filter(|b| b.broken) {
        hit[b.i as usize] = true;
        hit[b.j as usize] = true;
    }
    (0..dem.len())
        .filter(|&i| hit[i] && dem.active[i])
        .map(|i| match full_mass.and_then(|f| f.get(i)) {
            Some(&m) if m > 0.0 => m,
            _ => dem.mass[i],
        })
        // From +0: an empty f64 sum is −0, and an adaptive body with no damaged particle must
        // read bit-equal to the same FEM body (tests/adaptive_equivalence.rs).
        .fold(0.0, |a, m| a + m)
}

/// Fragment metrics of the particles.
pub fn fragments(dem: &Dem, attached: Option<&[bool]>, min_particles: usize) -> FragmentMetrics {
    metrics_of(&pieces(dem, attached), min_particles)
}

/// The pieces of a whole world: connected components of its mesh nodes (over intact
/// elements) and particles (over intact bonds), joined where the bridge ties a particle to an
/// element (penalty tie or slave), in order of their smallest node, then particle. A piece
/// holding a supported node or a fixed particle is main and held; the largest piece of a body
/// with no such piece is main, not held. A mesh piece counts its nodes as `particles`.
pub fn world_pieces(world: &crate::world::World) -> Vec<Piece> {
    let nn = world.fem.as_ref().map_or(0, |f| f.x0.len());
    let np = world.dem.as_ref().map_or(0, |d| d.len());
    let mut uf = UnionFind::new(nn + np);
    let mut used = vec![false; nn + np];
    let mut body = vec![u32::MAX; nn + np];
    if let Some(f) = &world.fem {
        let npe = f.dim + 1;
        for e in f.elems.iter().filter(|e| e.active) {
            let nodes = &e.nodes[..npe];
            for &a in nodes {
                used[a as usize] = true;
                body[a as usize] = e.body;
                uf.union(nodes[0] as usize, a as usize);
            }
        }
    }
    if let Some(d) = &world.dem {
        used[nn..].copy_from_slice(&d.active);
        body[nn..].copy_from_slice(&d.body);
        for b in &d.bonds {
            let (i, j) = (b.i as usize, b.j as usize);
            if !b.broken && d.active[i] && d.active[j] {
                uf.union(nn + i, nn + j);
            }
        }
        if let (Some(c), Some(f)) = (&world.coupling, &world.fem) {
            let tied = c
                .ties
                .iter()
                .map(|t| (t.p, t.elem))
                .chain(c.slaves.iter().copied());
            for (p, e) in tied {
                let el = &f.elems[e as usize];
                if d.active[p as usize] {
                    uf.union(nn + p as usize, el.nodes[0] as usize);
                }
            }
        }
    }
    let mut index = vec![u32::MAX; nn + np];
    let mut out: Vec<Piece> = Vec::new();
    let mut momentum: Vec<Vector3<f64>> = Vec::new();
    for k in (0..nn + np).filter(|&k| used[k]) {
        // (mass, velocity, kinetic energy, support, counts as a particle)
        let (m, v, ke, support) = if k < nn {
            let f = world.fem.as_ref().expect("nodes");
            let fixed = f.fixed[k] || f.fixed_dof.get(k).is_some_and(|d| d.iter().any(|&x| x));
            (
                f.mass[k],
                f.v[k],
                0.5 * f.mass[k] * f.v[k].norm_squared(),
                fixed,
            )
        } else {
            let d = world.dem.as_ref().expect("particles");
            let i = k - nn;
            if d.slave[i] {
                // A slave's mass is carried by the nodes; its bonds join pieces above.
                continue;
            }
            let ke = 0.5 * d.mass[i] * d.v[i].norm_squared()
                + 0.5 * d.inertia[i] * d.w[i].norm_squared();
            (d.mass[i], d.v[i], ke, d.fixed[i])
        };
        let r = uf.find(k);
        if index[r] == u32::MAX {
            index[r] = out.len() as u32;
            out.push(Piece {
                particles: 0,
                mass: 0.0,
                velocity: Vector3::zeros(),
                kinetic: 0.0,
                body: body[k],
                main: false,
                held: false,
            });
            momentum.push(Vector3::zeros());
        }
        let j = index[r] as usize;
        let p = &mut out[j];
        p.particles += 1;
        p.mass += m;
        p.kinetic += ke;
        momentum[j] += m * v;
        p.held |= support;
    }
    for (j, p) in out.iter_mut().enumerate() {
        if p.mass > 0.0 {
            p.velocity = momentum[j] / p.mass;
        }
        p.main = p.held;
    }
    mark_unsupported_mains(&mut out);
    out
}

/// The fragment metrics of a world (`fragments.*` outputs): [`metrics_of`] its
/// [`world_pieces`].
pub fn world_fragments(world: &crate::world::World) -> FragmentMetrics {
    metrics_of(&world_pieces(world), world.settings.min_particles)
}
