//! DEM–FEM contact: particles hit the boundary faces of intact elements (segments in 2D,
//! triangles in 3D) with the DEM contact law (normal spring and dashpot, tangential spring with
//! Coulomb limit), the reaction spread on the face's nodes by the barycentric weights of the
//! contact point. A particle touches each surface once: faces whose closest points fall on a
//! shared vertex or edge, or adjacent faces of a nearly flat surface, count as one contact
//! (`unique_features`). A particle never contacts the faces of its own body (an adaptive body's
//! particles interact with its mesh through the bridge). Built only for scenes with both
//! elements and particles of different bodies. Candidates (particle, face) within r + skin are
//! found on a uniform grid and kept until the particles or the nodes have moved half the skin,
//! or the boundary changed by a conversion; the tangential history lives on the candidate.
//! The stable step includes 2/√(k_n(1/m_p + 1/m_node)) (docs/verification.md STB-1).

use super::grid::CellHash;
use crate::dem::{wall_pair, Dem, Law};
use crate::fem::Fem;
use nalgebra::Vector3;
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;

/// A boundary face of the intact mesh.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct Face {
    /// Nodes (2 used in 2D, 3 in 3D).
    pub nodes: [u32; 3],
    /// Owning element.
    pub elem: u32,
    /// Body of the element.
    pub body: u32,
}

/// A particle–face candidate and its contact history.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct Candidate {
    /// Particle.
    pub p: u32,
    /// Face.
    pub f: u32,
    /// Tangential force on the particle (N).
    pub ft: Vector3<f64>,
    /// Overlap at the last evaluation (m).
    pub gap: f64,
    /// Damping force of the last evaluation (N).
    pub fd: f64,
}

/// The contact state.
#[derive(Clone, Debug, Serialize, Deserialize, Default)]
pub struct FaceContact {
    /// Boundary faces of the active elements.
    pub faces: Vec<Face>,
    /// Candidates, sorted by (particle, face).
    pub cand: Vec<Candidate>,
    /// Node displacements at the last candidate build.
    pub u_build: Vec<Vector3<f64>>,
    /// Particle positions at the last candidate build.
    pub x_build: Vec<Vector3<f64>>,
    /// Set when the faces changed (a conversion): forces a rebuild.
    pub stale: bool,
    /// Stable step of the contact springs (s).
    pub dt_stable: f64,
    /// Face incidence of the active elements, kept between conversion batches so that a batch
    /// updates the faces of the elements it converted only. Not serialized: rebuilt from the
    /// elements at the next call.
    #[serde(skip)]
    cache: Option<std::sync::Arc<FaceCache>>,
}

/// Per face (sorted node key): the active elements having it, as (oriented nodes, element);
/// the boundary faces (exactly one active element) in key order.
#[derive(Clone, Debug, Default)]
struct FaceCache {
    /// Per element: active when the cache was last updated.
    active: Vec<bool>,
    of: BTreeMap<[u32; 3], Vec<([u32; 3], u32)>>,
    boundary: BTreeMap<[u32; 3], ([u32; 3], u32)>,
}

/// The faces of element `el` (local node lists) as (sorted key, oriented nodes).
fn element_faces(
    dim: usize,
    el: &crate::fem::Element,
) -> impl Iterator<Item = ([u32; 3], [u32; 3])> + '_ {
    let local: &'static [&'static [usize]] = if dim == 2 {
        &[&[0, 1], &[1, 2], &[2, 0]]
    } else {
        &[&[0, 2, 1], &[0, 1, 3], &[1, 2, 3], &[0, 3, 2]]
    };
    local.iter().map(move |lf| {
        let mut nodes = [u32::MAX; 3];
        for (k, &l) in lf.iter().enumerate() {
            nodes[k] = el.nodes[l];
        }
        let mut key = nodes;
        key[..lf.len()].sort_unstable();
        (key, nodes)
    })
}

impl FaceCache {
    /// Adds (`on`) or removes element `e`'s faces, keeping the boundary map.
    fn toggle(&mut self, dim: usize, el: &crate::fem::Element, e: u32, on: bool) {
        for (key, nodes) in element_faces(dim, el) {
            let list = self.of.entry(key).or_default();
            if on {
                list.push((nodes, e));
            } else {
                list.retain(|&(_, k)| k != e);
            }
            match list.len() {
                0 => {
                    self.of.remove(&key);
                    self.boundary.remove(&key);
                }
                1 => {
                    self.boundary.insert(key, list[0]);
                }
                _ => {
                    self.boundary.remove(&key);
                }
            }
        }
    }
}

/// Closest point of `faces`'s face to `x`: barycentric weights and the point.
fn closest(fem: &Fem, f: &Face, x: &Vector3<f64>) -> ([f64; 3], Vector3<f64>) {
    let p = |k: usize| fem.x0[f.nodes[k] as usize] + fem.u[f.nodes[k] as usize];
    if fem.dim == 2 {
        let (a, b) = (p(0), p(1));
        let ab = b - a;
        let t = ((x - a).dot(&ab) / ab.norm_squared()).clamp(0.0, 1.0);
        ([1.0 - t, t, 0.0], a + ab * t)
    } else {
        closest_triangle(x, &p(0), &p(1), &p(2))
    }
}

/// Closest point on triangle abc to x (Ericson, Real-Time Collision Detection, §5.1.5).
pub(crate) fn closest_triangle(
    x: &Vector3<f64>,
    a: &Vector3<f64>,
    b: &Vector3<f64>,
    c: &Vector3<f64>,
) -> ([f64; 3], Vector3<f64>) {
    let ab = b - a;
    let ac = c - a;
    let ap = x - a;
    let d1 = ab.dot(&ap);
    let d2 = ac.dot(&ap);
    if d1 <= 0.0 && d2 <= 0.0 {
        return ([1.0, 0.0, 0.0], *a);
    }
    let bp = x - b;
    let d3 = ab.dot(&bp);
    let d4 = ac.dot(&bp);
    if d3 >= 0.0 && d4 <= d3 {
        return ([0.0, 1.0, 0.0], *b);
    }
    let vc = d1 * d4 - d3 * d2;
    if vc <= 0.0 && d1 >= 0.0 && d3 <= 0.0 {
        let v = d1 / (d1 - d3);
        return ([1.0 - v, v, 0.0], a + ab * v);
    }
    let cp = x - c;
    let d5 = ab.dot(&cp);
    let d6 = ac.dot(&cp);
    if d6 >= 0.0 && d5 <= d6 {
        return ([0.0, 0.0, 1.0], *c);
    }
    let vb = d5 * d2 - d1 * d6;
    if vb <= 0.0 && d2 >= 0.0 && d6 <= 0.0 {
        let w = d2 / (d2 - d6);
        return ([1.0 - w, 0.0, w], a + ac * w);
    }
    let va = d3 * d6 - d5 * d4;
    if va <= 0.0 && (d4 - d3) >= 0.0 && (d5 - d6) >= 0.0 {
        let w = (d4 - d3) / ((d4 - d3) + (d5 - d6));
        return ([0.0, 1.0 - w, w], b + (c - b) * w);
    }
    let denom = 1.0 / (va + vb + vc);
    let v = vb * denom;
    let w = vc * denom;
    ([1.0 - v - w, v, w], a + ab * v + ac * w)
}

impl FaceContact {
    /// Contact between the particles and the mesh, if both exist with different bodies.
    pub fn new(fem: &Fem, dem: &Dem) -> Option<Self> {
        Self::for_bodies(fem, dem.body.iter().copied().collect())
    }

    /// [`FaceContact::new`] for particles of the bodies `bodies` (those with particles now or
    /// later: adaptive bodies create theirs as they convert).
    pub fn for_bodies(fem: &Fem, bodies: std::collections::BTreeSet<u32>) -> Option<Self> {
        let fem_bodies: std::collections::BTreeSet<u32> =
            fem.elems.iter().map(|e| e.body).collect();
        let other = bodies.iter().any(|&pb| fem_bodies.iter().any(|&b| b != pb));
        if !other {
            return None;
        }
        let mut c = FaceContact {
            stale: true,
            dt_stable: f64::INFINITY,
            ..Default::default()
        };
        c.rebuild_faces(fem);
        Some(c)
    }

    /// Boundary faces of the active elements (faces belonging to exactly one active element),
    /// in the order of their sorted node keys. Updates the face incidence for the elements whose
    /// activity changed since the last call (all of them at the first call).
    pub fn rebuild_faces(&mut self, fem: &Fem) {
        let dim = fem.dim;
        let ne = fem.elems.len();
        let cache = self
            .cache
            .get_or_insert_with(|| std::sync::Arc::new(FaceCache::default()));
        let cache = std::sync::Arc::make_mut(cache);
        if cache.active.len() != ne {
            *cache = FaceCache {
                active: vec![false; ne],
                ..Default::default()
            };
        }
        for (e, el) in fem.elems.iter().enumerate() {
            if el.active != cache.active[e] {
                cache.toggle(dim, el, e as u32, el.active);
                cache.active[e] = el.active;
            }
        }
        self.faces = cache
            .boundary
            .values()
            .map(|&(nodes, elem)| Face {
                nodes,
                elem,
                body: fem.elems[elem as usize].body,
            })
            .collect();
        self.stale = true;
    }

    fn needs_rebuild(&self, fem: &Fem, dem: &Dem) -> bool {
        if self.stale || self.u_build.len() != fem.u.len() || self.x_build.len() != dem.x.len() {
            return true;
        }
        let lim = 0.25 * dem.skin * dem.skin;
        fem.u
            .iter()
            .zip(&self.u_build)
            .any(|(a, b)| (a - b).norm_squared() > lim)
            || (0..dem.len())
                .any(|i| dem.active[i] && (dem.x[i] - self.x_build[i]).norm_squared() > lim)
    }

    /// Rebuilds the candidate list when needed, keeping the history of surviving candidates.
    pub fn maybe_rebuild(&mut self, fem: &Fem, dem: &Dem) {
        if !self.needs_rebuild(fem, dem) {
            return;
        }
        let nf = fem.dim;
        let r_max = (0..dem.len())
            .filter(|&i| dem.active[i])
            .map(|i| dem.radius[i])
            .fold(0.0, f64::max);
        let reach = r_max + dem.skin;
        let pos = |n: u32| fem.x0[n as usize] + fem.u[n as usize];
        // Grid of face bounding boxes, cells of the largest face extent + reach.
        let mut size: f64 = reach;
        let boxes: Vec<(Vector3<f64>, Vector3<f64>)> = self
            .faces
            .iter()
            .map(|f| {
                let mut lo = Vector3::repeat(f64::INFINITY);
                let mut hi = Vector3::repeat(f64::NEG_INFINITY);
                for &n in &f.nodes[..nf] {
                    lo = lo.inf(&pos(n));
                    hi = hi.sup(&pos(n));
                }
                (lo - Vector3::repeat(reach), hi + Vector3::repeat(reach))
            })
            .collect();
        for (lo, hi) in &boxes {
            size = size.max((hi - lo).max());
        }
        let mut grid = CellHash::new(size);
        for (fi, (lo, hi)) in boxes.iter().enumerate() {
            grid.insert_box(lo, hi, fi as u32);
        }
        let mut found: Vec<(u32, u32)> = Vec::new();
        for p in 0..dem.len() {
            if !dem.active[p] || dem.slave[p] || dem.fixed[p] {
                continue;
            }
            let x = dem.x[p];
            for &fi in grid.cell(grid.key(&x)) {
                let f = &self.faces[fi as usize];
                if f.body == dem.body[p] {
                    continue;
                }
                let (lo, hi) = boxes[fi as usize];
                if (0..3).all(|k| x[k] >= lo[k] && x[k] <= hi[k]) {
                    let (_, q) = closest(fem, f, &x);
                    if (x - q).norm() < dem.radius[p] + dem.skin {
                        found.push((p as u32, fi));
                    }
                }
            }
        }
        found.sort_unstable();
        found.dedup();
        // Keep the history of candidates that survive (faces renumbered by a conversion lose it).
        let old: BTreeMap<(u32, [u32; 3]), Candidate> = if self.stale {
            self.cand
                .drain(..)
                .filter_map(|c| self.faces.get(c.f as usize).map(|_| c))
                .map(|c| ((c.p, [c.f, 0, 0]), c))
                .collect()
        } else {
            self.cand
                .drain(..)
                .map(|c| ((c.p, [c.f, 0, 0]), c))
                .collect()
        };
        let keep = !self.stale;
        self.cand = found
            .into_iter()
            .map(|(p, f)| match old.get(&(p, [f, 0, 0])) {
                Some(c) if keep => c.clone(),
                _ => Candidate {
                    p,
                    f,
                    ft: Vector3::zeros(),
                    gap: 0.0,
                    fd: 0.0,
                },
            })
            .collect();
        self.u_build = fem.u.clone();
        self.x_build = dem.x.clone();
        self.stale = false;
        // Stable step of the contact springs against the lightest node of each face.
        self.dt_stable = self
            .cand
            .iter()
            .map(|c| {
                let f = &self.faces[c.f as usize];
                let p = c.p as usize;
                let m_node = f.nodes[..nf]
                    .iter()
                    .map(|&n| fem.mass[n as usize])
                    .filter(|&m| m > 0.0)
                    .fold(f64::INFINITY, f64::min);
                let inv = 1.0 / dem.mass[p]
                    + if m_node.is_finite() {
                        1.0 / m_node
                    } else {
                        0.0
                    };
                let kk = dem.kn[p].max(dem.ks[p]);
                2.0 / (kk * inv).sqrt()
            })
            .fold(f64::INFINITY, f64::min);
    }

    /// Contact forces: on the particles into `dem.f`/`dem.t`, the reactions into `fem.f_int`.
    /// Returns (stored, dashpot work, friction work) in J.
    pub fn forces(&mut self, fem: &mut Fem, dem: &mut Dem, dt_prev: f64) -> (f64, f64, f64) {
        let nf = fem.dim;
        // The predicted velocities of this evaluation's DEM pass (from the forces of the last
        // subcycle), not recomputed.
        if dem.v_now.len() != dem.len() {
            let mut now = std::mem::take(&mut dem.v_now);
            dem.predicted_velocities_into(dt_prev, &mut now);
            dem.v_now = now;
        }
        let now = std::mem::take(&mut dem.v_now);
        let (mut stored, mut damp, mut fric) = (0.0, 0.0, 0.0);
        // Closest points, and the mesh feature (vertex, edge or face interior) each lies on.
        let geo: Vec<Option<Closest>> = self
            .cand
            .iter()
            .map(|c| {
                let p = c.p as usize;
                let f = &self.faces[c.f as usize];
                if !dem.active[p] || dem.slave[p] || !fem.elems[f.elem as usize].active {
                    return None;
                }
                let (w, q) = closest(fem, f, &dem.x[p]);
                Some(Closest {
                    w,
                    q,
                    feature: feature(f, &w, nf),
                })
            })
            .collect();
        let keep = unique_features(&self.cand, &geo, &self.faces, fem, dem);
        for (k, c) in self.cand.iter_mut().enumerate() {
            let Some(g) = &geo[k] else { continue };
            let p = c.p as usize;
            let f = &self.faces[c.f as usize];
            let (w, q) = (g.w, g.q);
            let d = dem.x[p] - q;
            let dist = d.norm();
            let r = dem.radius[p];
            let overlap = r - dist;
            if overlap <= 0.0 && c.gap <= 0.0 || dist <= 0.0 || !keep[k] {
                c.ft = Vector3::zeros();
                c.fd = 0.0;
                c.gap = overlap;
                continue;
            }
            let n = d / dist;
            let mut vf = Vector3::zeros();
            let mut m_face = 0.0;
            for k in 0..nf {
                vf += fem.v[f.nodes[k] as usize] * w[k];
                m_face += fem.mass[f.nodes[k] as usize] * w[k];
            }
            let mp = dem.mass[p];
            let meff = if m_face > 0.0 {
                mp * m_face / (mp + m_face)
            } else {
                mp
            };
            let mat = &dem.materials[dem.material[p] as usize];
            let emat = fem.elems[f.elem as usize].material as usize;
            let mu =
                0.5 * (mat.friction + dem.materials.get(emat).map_or(mat.friction, |m| m.friction));
            let law = Law {
                kn: dem.kn[p],
                ks: dem.ks[p],
                cn: 2.0 * mat.damping_ratio * (meff * dem.kn[p]).sqrt(),
                mu: Some(mu),
                tension: false,
            };
            let o = wall_pair(
                &law,
                n,
                r,
                (dem.v[p] - vf, dem.w[p]),
                now[p][0] - vf,
                overlap,
                dt_prev,
                dem.dashpot,
                (&mut c.ft, &mut c.gap, &mut c.fd),
            );
            dem.f[p] += o.f;
            dem.t[p] += o.ti;
            for k in 0..nf {
                fem.f_int[f.nodes[k] as usize] += o.f * w[k];
            }
            stored += o.stored;
            damp += o.dissipated;
            fric += o.friction;
        }
        dem.v_now = now;
        (stored, damp, fric)
    }
}

/// A candidate's closest point: barycentric weights, the point, and the feature it lies on.
struct Closest {
    w: [f64; 3],
    q: Vector3<f64>,
    feature: [u32; 3],
}

/// The mesh feature holding the closest point: the face's nodes with non-zero weight, sorted
/// (one node: a vertex; two: an edge, or a 2D face; three: a 3D face), padded with u32::MAX.
fn feature(f: &Face, w: &[f64; 3], nf: usize) -> [u32; 3] {
    let mut key = [u32::MAX; 3];
    let mut n = 0;
    for k in 0..nf {
        if w[k] != 0.0 {
            key[n] = f.nodes[k];
            n += 1;
        }
    }
    key[..n].sort_unstable();
    key
}

/// Whether every node of feature `a` is in feature `b`.
fn within(a: &[u32; 3], b: &[u32; 3]) -> bool {
    a.iter().filter(|&&n| n != u32::MAX).all(|n| b.contains(n))
}

/// Outward unit normal of face `f` (pointing away from its element's centroid), current
/// configuration.
fn outward_normal(fem: &Fem, f: &Face) -> Vector3<f64> {
    let p = |n: u32| fem.x0[n as usize] + fem.u[n as usize];
    let npe = fem.npe();
    let el = &fem.elems[f.elem as usize];
    let xc = el.nodes[..npe].iter().map(|&n| p(n)).sum::<Vector3<f64>>() / npe as f64;
    let (n, xf) = if fem.dim == 2 {
        let (a, b) = (p(f.nodes[0]), p(f.nodes[1]));
        let t = b - a;
        (Vector3::new(t.y, -t.x, 0.0), 0.5 * (a + b))
    } else {
        let (a, b, c) = (p(f.nodes[0]), p(f.nodes[1]), p(f.nodes[2]));
        ((b - a).cross(&(c - a)), (a + b + c) / 3.0)
    };
    let n = n.normalize();
    if n.dot(&(xf - xc)) < 0.0 {
        -n
    } else {
        n
    }
}

/// Faces whose outward normals are closer than this (cos 30°) form one smooth surface.
const SMOOTH: f64 = 0.866_025_403_784_438_6;

/// Per candidate: whether it acts. A particle's contacts with a faceted boundary would count
/// the same surface more than once:
/// - faces sharing a vertex (or, in 3D, an edge) all find their closest point on it when the
///   particle is near it (a disc pressed onto the node between two collinear segments would
///   get twice k_nδ): one contact per feature is kept, and a contact whose feature lies within
///   the feature of another contact of the particle (the vertex of a segment whose interior it
///   touches) is dropped;
/// - on a slightly concave vertex (the dent a particle's own load makes in a flat face) the
///   particle overlaps the interiors of both faces: of contacts with adjacent faces (sharing a
///   node) whose outward normals differ by less than 30°, only the deepest acts, so that the
///   stored energy is ½k_n(max δ)² over the smooth surface, conservative and continuous as
///   the closest point crosses a vertex.
///
/// At a real corner (normals 30° apart or more) every touched face acts. Candidates are
/// sorted by particle.
fn unique_features(
    cand: &[Candidate],
    geo: &[Option<Closest>],
    faces: &[Face],
    fem: &Fem,
    dem: &Dem,
) -> Vec<bool> {
    let nf = fem.dim;
    let mut keep = vec![true; cand.len()];
    let mut i = 0;
    while i < cand.len() {
        let mut j = i + 1;
        while j < cand.len() && cand[j].p == cand[i].p {
            j += 1;
        }
        if j - i > 1 {
            let p = cand[i].p as usize;
            let r = dem.radius[p];
            let depth = |k: usize| geo[k].as_ref().map(|g| r - (dem.x[p] - g.q).norm());
            // Only candidates within reach of the particle compete.
            let near = |k: usize| {
                depth(k).is_some_and(|d| d > 0.0) || (geo[k].is_some() && cand[k].gap > 0.0)
            };
            for a in i..j {
                if !near(a) {
                    continue;
                }
                let fa = geo[a].as_ref().map(|g| g.feature).unwrap_or_default();
                for b in i..j {
                    if a == b || !near(b) || !keep[b] {
                        continue;
                    }
                    let fb = geo[b].as_ref().map(|g| g.feature).unwrap_or_default();
                    // Same feature: the first one acts; a feature within another's: the larger.
                    if (fa == fb && b < a) || (fa != fb && within(&fa, &fb)) {
                        keep[a] = false;
                        break;
                    }
                }
            }
            let normals: Vec<Option<Vector3<f64>>> = (i..j)
                .map(|k| near(k).then(|| outward_normal(fem, &faces[cand[k].f as usize])))
                .collect();
            for a in i..j {
                let Some(na) = normals[a - i] else { continue };
                if !keep[a] {
                    continue;
                }
                let da = depth(a).unwrap_or(f64::NEG_INFINITY);
                let fa = &faces[cand[a].f as usize];
                for b in i..j {
                    let Some(nb) = normals[b - i] else { continue };
                    if a == b || !keep[b] {
                        continue;
                    }
                    let fb = &faces[cand[b].f as usize];
                    let adjacent = fa.nodes[..nf].iter().any(|n| fb.nodes[..nf].contains(n));
                    let db = depth(b).unwrap_or(f64::NEG_INFINITY);
                    if adjacent && na.dot(&nb) >= SMOOTH && (db > da || (db == da && b < a)) {
                        keep[a] = false;
                        break;
                    }
                }
            }
        }
        i = j;
    }
    keep
}
