//! Builds a [`World`] from a validated [`Scene`]: meshes every body, assembles one FEM part
//! from the `fem` and `adaptive` bodies and one DEM part from the `dem` bodies and the dormant
//! packings of the `adaptive` ones (lattice packing inside the body's mesh, bonds between
//! touching neighbours), sets up the coupling and converts any initial discrete region, then
//! resolves zones, supports, monitors and walls. Only what the scene uses is built.

use super::{Body, Faces, MeshCfg, Method, Region, Scene};
use crate::dem::grid::CellHash;
use crate::dem::packing::{self, BondSpec};
use crate::dem::{lattice, ContactMaterial, Dem, Wall};
use crate::error::{Error, Result};
use crate::fem::{Elastic, Fem};
use crate::mesh::{generators, gmsh, BoundaryFace, Mesh, NONE};
use crate::world::{Monitor, PendingFace, Settings, Source, Target, World, Zone};
use nalgebra::Vector3;
use std::collections::{BTreeMap, HashMap, HashSet};
use std::path::PathBuf;

/// How a body ended up in the world.
#[derive(Clone, Debug)]
pub enum Placement {
    /// Elements and nodes of the FEM part: global node of each mesh node, element range.
    Fem {
        /// Global node of each node of the body's mesh (bodies made of groups of one Gmsh
        /// file share the nodes of equal tags).
        nodes: Vec<usize>,
        /// Global element indices.
        elems: std::ops::Range<usize>,
    },
    /// Particles of the DEM part.
    Dem {
        /// Global particle indices.
        particles: std::ops::Range<usize>,
    },
}

/// A body's mesh and where the body went.
pub struct Built {
    /// The mesh of each body.
    pub meshes: Vec<Mesh>,
    /// Where each body went.
    pub placement: Vec<Placement>,
    /// Per body: the faces of its mesh (sorted local nodes) shared with a body it is tied to
    /// (a conforming interface, not a boundary of the model): no zone loads them.
    pub tied_faces: Vec<HashSet<Vec<usize>>>,
    /// What the caller should show as warnings (coincident unfused nodes).
    pub warnings: Vec<String>,
}

fn vec3(v: &[f64]) -> Vector3<f64> {
    Vector3::new(v[0], v[1], if v.len() > 2 { v[2] } else { 0.0 })
}

/// Generates or reads the mesh of body `i`, checking its cells.
pub fn body_mesh(scene: &Scene, i: usize, b: &Body) -> Result<Mesh> {
    let dim = scene.scene.dimension;
    let mesh = match &b.mesh {
        MeshCfg::Rectangle {
            origin,
            size,
            cells,
            diagonal,
            hole,
        } => generators::rectangle(
            *origin,
            *size,
            *cells,
            match diagonal {
                super::DiagonalCfg::Right => generators::Diagonal::Right,
                super::DiagonalCfg::Alternating => generators::Diagonal::Alternating,
                super::DiagonalCfg::Mirrored => generators::Diagonal::Mirrored,
                super::DiagonalCfg::Crossed => generators::Diagonal::Crossed,
            },
            hole.map(|[o, s]| (o, s)),
        ),
        MeshCfg::Annulus {
            centre,
            inner_radius,
            outer_radius,
            cells,
            diagonal,
        } => generators::annulus_with(
            *centre,
            *inner_radius,
            *outer_radius,
            *cells,
            match diagonal {
                super::DiagonalCfg::Mirrored => generators::Diagonal::Mirrored,
                _ => generators::Diagonal::Right,
            },
        ),
        MeshCfg::Box {
            origin,
            size,
            cells,
        } => generators::cuboid(*origin, *size, *cells),
        MeshCfg::ArchDam {
            height,
            crest_length,
            crest_thickness,
            base_thickness,
            upstream_overhang,
            radius_crest,
            radius_base,
            cells,
        } => generators::arch_dam(&generators::ArchDam {
            height: *height,
            crest_length: *crest_length,
            crest_thickness: *crest_thickness,
            base_thickness: *base_thickness,
            upstream_overhang: *upstream_overhang,
            radius_crest: *radius_crest,
            radius_base: *radius_base,
            cells: *cells,
        }),
        MeshCfg::File { path, group } => {
            let whole = gmsh::read_msh(&scene.resolve(path), dim).map_err(|e| match e {
                Error::Mesh { file, message } => Error::scene(
                    &scene.path,
                    format!("body[{i}].mesh.path"),
                    format!("cannot use mesh file {}: {message}", file.display()),
                ),
                other => other,
            })?;
            match group {
                None => whole,
                Some(g) => group_mesh(scene, i, &whole, g)?,
            }
        }
    };
    if mesh.cells.is_empty() {
        return Err(Error::scene(
            &scene.path,
            format!("body[{i}].mesh"),
            "the mesh has no cells",
        ));
    }
    if let Err((c, m)) = mesh.check_cells() {
        return Err(Error::scene(
            &scene.path,
            format!("body[{i}].mesh"),
            format!(
                "{} is {} ({} {m:.3e}, {}): every cell must have a positive {} (counter-clockwise triangles, positively oriented tetrahedra)",
                mesh.cell_name(c),
                if m.is_nan() { "broken" } else if m < 0.0 { "inverted" } else { "degenerate" },
                if dim == 2 { "area" } else { "volume" },
                if m > 0.0 { "below the tolerance 1e-14·L^d, L the mesh's bounding-box diagonal" } else { "in m^d" },
                if dim == 2 { "area" } else { "volume" }
            ),
        ));
    }
    Ok(mesh)
}

/// The part of the mesh `whole` (read for body `i`) made of its cell group `g`.
fn group_mesh(scene: &Scene, i: usize, whole: &Mesh, g: &str) -> Result<Mesh> {
    let kind = if whole.dim == 2 { "surface" } else { "volume" };
    let part = whole.cell_group(g).ok_or_else(|| {
        Error::scene(
            &scene.path,
            format!("body[{i}].mesh.group"),
            format!(
                "the mesh file has no physical {kind} group \"{g}\" (its {}D groups: {})",
                whole.dim,
                whole.cell_group_names()
            ),
        )
    })?;
    if part.cells.is_empty() {
        return Err(Error::scene(
            &scene.path,
            format!("body[{i}].mesh.group"),
            format!("the physical {kind} group \"{g}\" holds no cell"),
        ));
    }
    Ok(part)
}

fn height_axis(dim: usize) -> usize {
    dim - 1
}

fn in_region(r: &Region, p: &Vector3<f64>, dim: usize) -> bool {
    match r {
        Region::Circle { centre, radius } | Region::Sphere { centre, radius } => {
            (p - vec3(centre)).norm() <= *radius * (1.0 + 1e-12)
        }
        Region::Box { min, max } => (0..dim).all(|k| {
            p[k] >= min[k] - 1e-12 * min[k].abs().max(1.0)
                && p[k] <= max[k] + 1e-12 * max[k].abs().max(1.0)
        }),
        // Cells, not points (discrete_region only, resolved by `preconvert`).
        Region::Group(_) => false,
    }
}

/// The boundary faces of `mesh` selected by `faces`.
pub fn select_faces(
    scene: &Scene,
    key: &str,
    mesh: &Mesh,
    faces: &Faces,
) -> Result<Vec<BoundaryFace>> {
    select_faces_except(scene, key, mesh, faces, &HashSet::new())
}

/// [`select_faces`] leaving out the faces in `skip` (sorted local nodes: a tied interface).
pub fn select_faces_except(
    scene: &Scene,
    key: &str,
    mesh: &Mesh,
    faces: &Faces,
    skip: &HashSet<Vec<usize>>,
) -> Result<Vec<BoundaryFace>> {
    let dim = mesh.dim;
    let mut all = mesh.boundary_faces();
    if !skip.is_empty() {
        all.retain(|f| {
            let mut k: Vec<usize> = f.nodes[..dim].to_vec();
            k.sort_unstable();
            !skip.contains(&k)
        });
    }
    let key_of = |n: &[usize; 3]| {
        let mut k: Vec<usize> = n.iter().copied().filter(|&i| i != NONE).collect();
        k.sort_unstable();
        k
    };
    let sel: Vec<BoundaryFace> = if let Some(g) = &faces.group {
        let Some(list) = mesh.face_groups.get(g) else {
            let avail: Vec<&String> = mesh.face_groups.keys().collect();
            return Err(Error::scene(
                &scene.path,
                format!("{key}.group"),
                format!("the mesh has no face group \"{g}\" (it has: {avail:?})"),
            ));
        };
        let map: BTreeMap<Vec<usize>, &BoundaryFace> =
            all.iter().map(|f| (key_of(&f.nodes), f)).collect();
        list.iter()
            .filter_map(|f| map.get(&key_of(f)).map(|b| (*b).clone()))
            .collect()
    } else {
        let ax = height_axis(dim);
        let pred = |p: &Vector3<f64>| -> bool {
            if let Some(b) = faces.below {
                p[ax] <= b
            } else if let Some(a) = faces.above {
                p[ax] >= a
            } else if let Some(r) = &faces.inside {
                in_region(r, p, dim)
            } else {
                faces.all.unwrap_or(false)
            }
        };
        all.into_iter()
            .filter(|f| {
                f.nodes
                    .iter()
                    .filter(|&&n| n != NONE)
                    .all(|&n| pred(&mesh.nodes[n]))
            })
            .collect()
    };
    if sel.is_empty() {
        let (lo, hi) = mesh.bounds();
        let ax = height_axis(dim);
        return Err(Error::scene(
            &scene.path,
            key,
            format!(
                "selects no boundary face of the body (its nodes span {} ∈ [{}, {}]): expected a selector matching at least one face",
                if dim == 2 { "y" } else { "z" },
                lo[ax],
                hi[ax]
            ),
        ));
    }
    Ok(sel)
}

/// Points sampling a face at spacing ≤ `h`, each with its share of the face measure.
fn sample_face(mesh: &Mesh, f: &BoundaryFace, h: f64) -> Vec<(Vector3<f64>, f64)> {
    let mut x = [Vector3::zeros(); 3];
    for k in 0..mesh.dim {
        x[k] = mesh.nodes[f.nodes[k]];
    }
    sample_face_at(mesh.dim, &x, f.measure, h)
}

/// [`sample_face`] of the face of vertices `x` (the first `dim`) and measure `measure`.
fn sample_face_at(
    dim: usize,
    x: &[Vector3<f64>; 3],
    measure: f64,
    h: f64,
) -> Vec<(Vector3<f64>, f64)> {
    let f = Measure { measure };
    if dim == 2 {
        let (a, b) = (x[0], x[1]);
        let k = ((f.measure / h).ceil() as usize).max(1);
        (0..k)
            .map(|i| {
                (
                    a + (b - a) * ((i as f64 + 0.5) / k as f64),
                    f.measure / k as f64,
                )
            })
            .collect()
    } else {
        let (a, b, c) = (x[0], x[1], x[2]);
        let lmax = (b - a).norm().max((c - b).norm()).max((a - c).norm());
        let k = ((lmax / h).ceil() as usize).max(1);
        // k² sub-triangles, sampled at their centroids.
        let mut pts = Vec::with_capacity(k * k);
        let w = f.measure / (k * k) as f64;
        for i in 0..k {
            for j in 0..k - i {
                let p = |u: f64, v: f64| a + (b - a) * (u / k as f64) + (c - a) * (v / k as f64);
                let (u, v) = (i as f64, j as f64);
                pts.push(((p(u, v) + p(u + 1.0, v) + p(u, v + 1.0)) / 3.0, w));
                if i + j + 1 < k {
                    pts.push((
                        (p(u + 1.0, v) + p(u + 1.0, v + 1.0) + p(u, v + 1.0)) / 3.0,
                        w,
                    ));
                }
            }
        }
        pts
    }
}

struct Measure {
    measure: f64,
}

/// Computes the particle shares of the zone faces of adaptive bodies whose element's
/// particles now exist: each face's area vector goes to the element's mass carriers, to the
/// nearest of each sample point (spacing r/2). Called after every conversion batch.
pub fn resolve_pending_faces(world: &mut World) {
    let (Some(fem), Some(dem), Some(cpl)) = (&world.fem, &world.dem, &world.coupling) else {
        return;
    };
    for z in &mut world.zones {
        if z.pending.is_empty() {
            continue;
        }
        let pending = std::mem::take(&mut z.pending);
        for pf in pending {
            let k = pf.face as usize;
            let e = z.face_particles[k].0 as usize;
            if !cpl.lattice.done[e] {
                z.pending.push(pf);
                continue;
            }
            let r = pf.radius;
            let carriers: Vec<usize> = cpl.carriers(e).iter().map(|c| c.0 as usize).collect();
            let near = Nearest::new(&dem.x_ref, carriers.iter().copied(), 2.0 * r);
            let nodes = z.faces[k].0;
            let mut x = [Vector3::zeros(); 3];
            for (j, &n) in nodes.iter().enumerate().take(world.dim) {
                x[j] = fem.x0[n as usize];
            }
            let mut share: BTreeMap<usize, Vector3<f64>> = BTreeMap::new();
            for (p, w) in sample_face_at(world.dim, &x, pf.measure, 0.5 * r) {
                if let Some((i, _)) = near.nearest(&p) {
                    *share.entry(i).or_default() += pf.normal * w * pf.scale;
                }
            }
            z.face_particles[k].1 = share.into_iter().map(|(i, a)| (i as u32, a)).collect();
        }
    }
}

/// Nearest-particle lookup over a set of particle indices (uniform hash grid).
struct Nearest<'a> {
    x: &'a [Vector3<f64>],
    h: f64,
    cells: CellHash<usize>,
}

impl<'a> Nearest<'a> {
    fn new(x: &'a [Vector3<f64>], ids: impl Iterator<Item = usize>, h: f64) -> Self {
        let mut cells = CellHash::new(h);
        for i in ids {
            cells.insert(&x[i], i);
        }
        Nearest { x, h, cells }
    }
    fn nearest(&self, p: &Vector3<f64>) -> Option<(usize, f64)> {
        let k = self.cells.key(p);
        let mut best: Option<(usize, f64)> = None;
        for reach in 1..6i64 {
            for dz in -reach..=reach {
                for dy in -reach..=reach {
                    for dx in -reach..=reach {
                        for &i in self.cells.cell([k[0] + dx, k[1] + dy, k[2] + dz]) {
                            let d = (self.x[i] - p).norm();
                            if best.is_none_or(|b| d < b.1 || (d == b.1 && i < b.0)) {
                                best = Some((i, d));
                            }
                        }
                    }
                }
            }
            if best.is_some_and(|b| b.1 <= (reach - 1) as f64 * self.h) {
                break;
            }
        }
        best
    }
}

#[allow(clippy::too_many_arguments)]
fn stiffness(
    scene: &Scene,
    mi: usize,
    dim: usize,
    e: &Elastic,
    young: f64,
    poisson: f64,
    d: f64,
    t: f64,
) -> Result<lattice::Stiffness> {
    let k = if dim == 2 {
        lattice::hex_2d(e.lambda, e.mu, t)
    } else {
        lattice::fcc_3d(young, poisson, d)
    };
    k.map_err(|msg| Error::scene(&scene.path, format!("material[{mi}].poisson"), msg))
}

/// What the particles of body `bi` are made of: radius, lattice mass, contact stiffnesses and
/// bond parameters; checks that the lattice over the mesh's bounding box fits the size limit.
struct Proto {
    r: f64,
    mass: f64,
    kn: f64,
    ks: f64,
    spec: BondSpec,
}

fn particle_proto(
    scene: &Scene,
    dem_len: usize,
    mesh: &Mesh,
    (bi, b): (usize, &Body),
    (mi, m): (usize, &super::Material),
    e: &Elastic,
) -> Result<Proto> {
    let dim = scene.scene.dimension;
    let t = if dim == 2 { scene.scene.thickness } else { 1.0 };
    let r = b.particle_radius.expect("validated");
    let d = 2.0 * r;
    let mut k = stiffness(scene, mi, dim, e, m.young, m.poisson, d, t)?;
    if let Some(c) = &m.contact {
        // Given stiffnesses; the per-particle values combine in series to themselves.
        k.kn = c.kn;
        k.ks = c.kt.unwrap_or(2.0 / 7.0 * c.kn);
    }
    let volume = match b.particle_mass {
        super::ParticleMass::Lattice => match b.lattice_constant {
            Some(a) => a * a * a / 4.0,
            None => packing::cell_volume(dim, d, t),
        },
        super::ParticleMass::Sphere if dim == 2 => std::f64::consts::PI * r * r * t,
        super::ParticleMass::Sphere => 4.0 / 3.0 * std::f64::consts::PI * r * r * r,
    };
    let mass = m.density * volume;
    // The lattice covers the mesh's bounding box: bound its size before generating it.
    let (lo, hi) = mesh.bounds();
    let lattice = (0..dim).map(|k| (hi[k] - lo[k]) / d + 2.0).product::<f64>()
        * if dim == 2 { 2.0 / 3f64.sqrt() } else { 4.0 };
    let (_, max) = super::size_limits();
    if !(lattice.is_finite() && dem_len as f64 + lattice <= max as f64) {
        return Err(Error::scene(
            &scene.path,
            format!("body[{bi}].particle_radius"),
            format!(
                "radius {r} m in a mesh of extent {:?} m makes about {lattice:.3e} particles; a scene may hold at most {max} (over all its bodies)",
                (0..dim).map(|k| hi[k] - lo[k]).collect::<Vec<_>>()
            ),
        ));
    }
    let (rn, rt) = lattice::strengths(
        dim,
        e.lambda,
        e.mu,
        k,
        d,
        m.tensile_strength.unwrap_or(f64::INFINITY),
        m.shear_strength.unwrap_or(f64::INFINITY),
    );
    Ok(Proto {
        r,
        mass,
        kn: k.kn,
        ks: k.ks,
        spec: BondSpec {
            kn: k.kn,
            ks: k.ks,
            damping_ratio: m.damping_ratio,
            friction: m.friction,
            rn,
            rt,
        },
    })
}

/// Packs the pure DEM body `bi` (lattice inside its mesh) and bonds it when the body is
/// bonded. Returns the particles added.
fn pack_body(
    scene: &Scene,
    dem: &mut Dem,
    mesh: &Mesh,
    (bi, b): (usize, &Body),
    (mi, m): (usize, &super::Material),
    e: &Elastic,
) -> Result<std::ops::Range<usize>> {
    let pr = particle_proto(scene, dem.len(), mesh, (bi, b), (mi, m), e)?;
    let p0 = dem.len();
    for site in packing::pack_mesh(mesh, pr.r, b.lattice_constant) {
        dem.add_particle(site.x, pr.r, pr.mass, pr.kn, pr.ks, mi as u32, bi as u32);
    }
    if dem.len() == p0 {
        return Err(no_fit(scene, bi, pr.r));
    }
    if b.bonded {
        dem.bond_body(bi as u32, 1e-6, pr.spec);
    }
    Ok(p0..dem.len())
}

fn no_fit(scene: &Scene, bi: usize, r: f64) -> Error {
    Error::scene(
        &scene.path,
        format!("body[{bi}].particle_radius"),
        format!("no particle of radius {r} m fits in the body's mesh"),
    )
}

/// The global nodes of the FEM part as the bodies are placed: bodies made of groups of one
/// Gmsh file share the nodes of equal tags (the file's conforming interfaces stay one node:
/// the lumped mass and the internal forces of both sides add up at it, exactly what one body
/// of two materials would give, so explicit FEM is unchanged by the split into bodies, with
/// no tie stiffness to shorten the stable step), and no Gmsh element may belong to two bodies.
#[derive(Default)]
struct Sharing {
    /// The Gmsh files read so far.
    files: Vec<PathBuf>,
    /// (file, Gmsh node tag) → global node.
    by_tag: HashMap<(usize, u64), usize>,
    /// (file, Gmsh element tag) → body.
    cell_owner: HashMap<(usize, u64), usize>,
    /// Per global node: the first body holding it.
    body_of_node: Vec<usize>,
    /// Some node is shared by two bodies.
    shared: bool,
}

impl Sharing {
    /// Places the nodes of body `bi`'s mesh: the global node of each (new ones appended to
    /// `nodes`).
    fn place(
        &mut self,
        scene: &Scene,
        bi: usize,
        mesh: &Mesh,
        nodes: &mut Vec<Vector3<f64>>,
    ) -> Result<Vec<usize>> {
        let file = match &scene.bodies[bi].mesh {
            MeshCfg::File { path, .. } if mesh.node_tags.len() == mesh.nodes.len() => {
                let full = scene.resolve(path);
                Some(full.canonicalize().unwrap_or(full))
            }
            _ => None,
        };
        let Some(file) = file else {
            let n0 = nodes.len();
            nodes.extend(mesh.nodes.iter().copied());
            self.body_of_node.resize(nodes.len(), bi);
            return Ok((n0..nodes.len()).collect());
        };
        let fi = match self.files.iter().position(|f| *f == file) {
            Some(k) => k,
            None => {
                self.files.push(file.clone());
                self.files.len() - 1
            }
        };
        for (c, &tag) in mesh.cell_tags.iter().enumerate() {
            if let Some(&other) = self.cell_owner.get(&(fi, tag)) {
                return Err(Error::scene(
                    &scene.path,
                    format!("body[{bi}].mesh.group"),
                    format!(
                        "{} of {} is in body \"{}\" too (their physical groups overlap): a cell belongs to one body",
                        mesh.cell_name(c),
                        file.display(),
                        scene.bodies[other].name
                    ),
                ));
            }
            self.cell_owner.insert((fi, tag), bi);
        }
        let mut map = Vec::with_capacity(mesh.nodes.len());
        for (x, &tag) in mesh.nodes.iter().zip(&mesh.node_tags) {
            let g = *self.by_tag.entry((fi, tag)).or_insert_with(|| {
                nodes.push(*x);
                nodes.len() - 1
            });
            if g < self.body_of_node.len() {
                self.shared |= self.body_of_node[g] != bi;
            } else {
                self.body_of_node.push(bi);
            }
            map.push(g);
        }
        Ok(map)
    }
}

/// Pairs of distinct FEM nodes closer than 1e-9 of the FEM part's bounding-box diagonal (two
/// bodies that touch without sharing nodes, or a Gmsh mesh of parts that were not fused): a
/// warning naming the count and the bodies, or the error of `mesh.coincident_nodes = "error"`.
fn coincident_nodes(
    scene: &Scene,
    nodes: &[Vector3<f64>],
    body_of_node: &[usize],
) -> Result<Vec<String>> {
    let policy = scene.mesh.coincident_nodes;
    if policy == super::Coincident::Ignore || nodes.len() < 2 {
        return Ok(vec![]);
    }
    let mut lo = Vector3::repeat(f64::INFINITY);
    let mut hi = Vector3::repeat(f64::NEG_INFINITY);
    for x in nodes {
        lo = lo.inf(x);
        hi = hi.sup(x);
    }
    let tol = 1e-9 * (hi - lo).norm();
    if !(tol > 0.0 && tol.is_finite()) {
        return Ok(vec![]);
    }
    let key = |x: &Vector3<f64>| -> [i64; 3] {
        std::array::from_fn(|k| ((x[k] - lo[k]) / tol).floor() as i64)
    };
    // Nodes sorted by their cell of a grid of spacing tol (24 bytes per node, reserved
    // fallibly: a model too large for it is built without the check, and told so).
    let mut sorted: Vec<([i64; 3], usize)> = Vec::new();
    if sorted.try_reserve_exact(nodes.len()).is_err() {
        return Ok(vec![format!(
            "coincident nodes not checked: no memory for the {} nodes' index",
            nodes.len()
        )]);
    }
    sorted.extend(nodes.iter().enumerate().map(|(i, x)| (key(x), i)));
    sorted.sort_unstable();
    // (body a, body b) → pairs, a ≤ b.
    let mut pairs: BTreeMap<(usize, usize), usize> = BTreeMap::new();
    let mut total = 0usize;
    for &(k, i) in &sorted {
        // The 3 × 3 columns of neighbour cells; along z each is contiguous in the order.
        for dx in -1..=1i64 {
            for dy in -1..=1i64 {
                let first = [k[0] + dx, k[1] + dy, k[2] - 1];
                let last = [k[0] + dx, k[1] + dy, k[2] + 1];
                let start = sorted.partition_point(|e| e.0 < first);
                for &(_, j) in sorted[start..].iter().take_while(|e| e.0 <= last) {
                    if j > i && (nodes[j] - nodes[i]).norm() <= tol {
                        let (a, b) = (body_of_node[i], body_of_node[j]);
                        *pairs.entry((a.min(b), a.max(b))).or_default() += 1;
                        total += 1;
                    }
                }
            }
        }
    }
    if total == 0 {
        return Ok(vec![]);
    }
    let name = |b: usize| &scene.bodies[b].name;
    let where_: Vec<String> = pairs
        .iter()
        .map(|(&(a, b), &n)| {
            if a == b {
                format!("{n} within body \"{}\"", name(a))
            } else {
                format!("{n} between bodies \"{}\" and \"{}\"", name(a), name(b))
            }
        })
        .collect();
    let message = format!(
        "{total} pairs of distinct nodes coincide (within 1e-9 of the model's size, {tol:.2e} m): {}; they are not tied, so the model splits there (fuse the parts in Gmsh, e.g. Coherence or BooleanFragments, so that they share nodes; mesh.coincident_nodes = \"ignore\" silences this, \"error\" refuses the scene)",
        where_.join(", ")
    );
    if policy == super::Coincident::Error {
        return Err(Error::scene(&scene.path, "mesh.coincident_nodes", message));
    }
    Ok(vec![message])
}

/// Per body: the faces of its mesh (sorted local nodes) that are faces of another body's
/// mesh too (a tied interface), when some body shares nodes with another.
fn tied_faces(meshes: &[Mesh], placement: &[Placement], shared: bool) -> Vec<HashSet<Vec<usize>>> {
    let mut out = vec![HashSet::new(); meshes.len()];
    if !shared {
        return out;
    }
    // Global sorted face → (body, local sorted face), over every FEM body's boundary.
    let mut seen: HashMap<Vec<usize>, Vec<(usize, Vec<usize>)>> = HashMap::new();
    for (bi, (mesh, pl)) in meshes.iter().zip(placement).enumerate() {
        let Placement::Fem { nodes, .. } = pl else {
            continue;
        };
        for f in mesh.boundary_faces() {
            let mut local: Vec<usize> = f.nodes[..mesh.dim].to_vec();
            local.sort_unstable();
            let mut global: Vec<usize> = local.iter().map(|&n| nodes[n]).collect();
            global.sort_unstable();
            seen.entry(global).or_default().push((bi, local));
        }
    }
    for owners in seen.into_values().filter(|o| o.len() > 1) {
        for (bi, local) in owners {
            out[bi].insert(local);
        }
    }
    out
}

/// Builds the world of a validated scene.
pub fn build(scene: &Scene) -> Result<(World, Built)> {
    let h = &scene.scene;
    let dim = h.dimension;
    let t = if dim == 2 { h.thickness } else { 1.0 };
    // Before anything the size of the scene is allocated.
    super::memory::check(scene)?;
    let mut world = World::empty(dim, t);
    world.settings = Settings {
        dt_safety: scene.solver.dt_safety,
        dt_fixed: scene.solver.dt,
        parallel: scene.solver.parallel,
        energy_guard: scene.solver.energy_guard,
        energy_floor: 0.0,
        switch_ratio: scene.solver.switch_ratio,
        trigger: crate::coupling::trigger::Trigger::of_scene(scene),
        min_particles: scene.fragments.min_particles,
    };
    if let Some(g) = &h.gravity {
        world.gravity = vec3(g);
    }
    let meshes: Vec<Mesh> = scene
        .bodies
        .iter()
        .enumerate()
        .map(|(i, b)| body_mesh(scene, i, b))
        .collect::<Result<_>>()?;
    let elastic: Vec<Elastic> = scene
        .materials
        .iter()
        .map(|m| Elastic::new(m.density, m.young, m.poisson, dim, h.plane))
        .collect();
    world.tresca_strength = scene
        .materials
        .iter()
        .map(|m| m.tresca_strength.unwrap_or(f64::INFINITY))
        .collect();
    // FEM part.
    let mut placement = Vec::new();
    let mut nodes: Vec<Vector3<f64>> = Vec::new();
    let mut cells: Vec<([usize; 4], u32, u32)> = Vec::new();
    let mut dem = Dem::new(dim);
    dem.dashpot = scene.solver.dashpot;
    if let Some(pb) = &h.periodic_box {
        dem.origin = vec3(&pb.min);
        dem.period = vec3(&pb.max) - dem.origin;
    }
    if scene.materials.iter().any(|m| m.contact.is_some()) {
        dem.contact_gamma = scene
            .materials
            .iter()
            .map(|m| m.contact.as_ref().map_or(0.0, |c| c.gamma_n))
            .collect();
    }
    dem.materials = scene
        .materials
        .iter()
        .map(|m| ContactMaterial {
            friction: m.friction,
            damping_ratio: m.damping_ratio,
        })
        .collect();
    // Adaptive bodies: (body, element range); their packings are lazy.
    let mut dormant: Vec<(usize, std::ops::Range<usize>)> = Vec::new();
    let mut sharing = Sharing::default();
    for (bi, (b, mesh)) in scene.bodies.iter().zip(&meshes).enumerate() {
        let (mi, m) = scene.material(&b.material).expect("validated");
        match b.method {
            Method::Fem | Method::Adaptive => {
                let map = sharing.place(scene, bi, mesh, &mut nodes)?;
                let e0 = cells.len();
                for c in &mesh.cells {
                    let mut g = *c;
                    for n in g.iter_mut().take(dim + 1) {
                        *n = map[*n];
                    }
                    cells.push((g, mi as u32, bi as u32));
                }
                placement.push(Placement::Fem {
                    nodes: map,
                    elems: e0..cells.len(),
                });
                if b.method == Method::Adaptive {
                    // The packing is a function of position: its particles and bonds are
                    // created when their element is about to convert (coupling::lazy).
                    dormant.push((bi, e0..cells.len()));
                }
            }
            Method::Dem => {
                let range = pack_body(scene, &mut dem, mesh, (bi, b), (mi, m), &elastic[mi])?;
                let v0 = b.initial_velocity.as_deref().map(vec3).unwrap_or_default();
                for p in range.clone() {
                    dem.v[p] = v0;
                }
                let p0 = range.start;
                placement.push(Placement::Dem {
                    particles: p0..dem.len(),
                });
            }
        }
    }
    let warnings = coincident_nodes(scene, &nodes, &sharing.body_of_node)?;
    let tied_faces = tied_faces(&meshes, &placement, sharing.shared);
    if !cells.is_empty() {
        let mut fem = Fem::new(
            dim,
            nodes,
            &cells,
            elastic.clone(),
            t,
            scene.solver.bulk_viscosity,
        );
        for (b, pl) in scene.bodies.iter().zip(&placement) {
            if let (Placement::Fem { nodes, .. }, Some(v)) = (pl, &b.initial_velocity) {
                for &i in nodes {
                    fem.v[i] = vec3(v);
                }
            }
        }
        world.fem = Some(fem);
    }
    if !dem.is_empty() || !dormant.is_empty() {
        let r_min = dem
            .radius
            .iter()
            .copied()
            .chain(
                dormant
                    .iter()
                    .map(|d| scene.bodies[d.0].particle_radius.expect("validated")),
            )
            .fold(f64::INFINITY, f64::min);
        dem.skin = scene.solver.verlet_skin * r_min;
        if !dormant.is_empty() {
            let fem = world.fem.as_ref().expect("adaptive bodies have elements");
            let max_particles = scene.solver.max_particles.unwrap_or(super::size_limits().1);
            let mut lat = crate::coupling::lazy::Lattice::new(
                fem.elems.len(),
                max_particles,
                scene.path.display().to_string(),
            );
            for (bi, elems) in &dormant {
                let b = &scene.bodies[*bi];
                let Placement::Fem { nodes: map, .. } = &placement[*bi] else {
                    unreachable!("adaptive bodies are in the FEM part")
                };
                let (mi, m) = scene.material(&b.material).expect("validated");
                let mesh = &meshes[*bi];
                let pr = particle_proto(scene, dem.len(), mesh, (*bi, b), (mi, m), &elastic[mi])?;
                // The lattice's box: centred on the mesh's (packing::lattice_box).
                let (lo, hi) = packing::packing_box(mesh, pr.r, b.lattice_constant);
                let fits = lat.add_body(
                    fem,
                    mesh,
                    map,
                    crate::coupling::lazy::BodyLattice {
                        body: *bi as u32,
                        name: b.name.clone(),
                        elems: (elems.start as u32, elems.end as u32),
                        dim,
                        r: pr.r,
                        fcc: b.lattice_constant,
                        lo,
                        hi,
                        mass: pr.mass,
                        kn: pr.kn,
                        ks: pr.ks,
                        material: mi as u32,
                        spec: pr.spec,
                        bins: Default::default(),
                        faces: vec![],
                        face_start: vec![],
                        face_items: vec![],
                    },
                );
                if !fits {
                    return Err(no_fit(scene, *bi, pr.r));
                }
            }
            lat.finish(fem);
            let inv: Vec<f64> = world
                .tresca_strength
                .iter()
                .map(|&s| {
                    if s.is_finite() && s > 0.0 {
                        1.0 / s
                    } else {
                        0.0
                    }
                })
                .collect();
            let mut adaptive = vec![false; fem.elems.len()];
            for (bi, pl) in placement.iter().enumerate() {
                if let (Placement::Fem { elems, .. }, Method::Adaptive) =
                    (pl, scene.bodies[bi].method)
                {
                    for e in elems.clone() {
                        adaptive[e] = true;
                    }
                }
            }
            let n_adaptive = adaptive.iter().filter(|&&a| a).count();
            let burst = ((n_adaptive as f64 * scene.solver.max_conversion_fraction).floor()
                as usize)
                .max(1);
            world.coupling = Some(crate::coupling::Coupling::new(
                fem,
                &dem,
                adaptive,
                lat,
                scene.solver.bridge_layers,
                scene.solver.penalty_beta,
                burst,
            ));
            world.fem.as_mut().expect("elements").trigger_inv = inv;
        }
        world.dem = Some(dem);
    }
    let built = Built {
        meshes,
        placement,
        tied_faces,
        warnings,
    };
    resolve_zones(scene, &mut world, &built)?;
    resolve_supports(scene, &mut world, &built)?;
    resolve_monitors(scene, &mut world, &built)?;
    resolve_walls(scene, &mut world)?;
    if let Some(f) = &mut world.fem {
        f.rebuild_mass();
    }
    preconvert(scene, &mut world, &built)?;
    if let (Some(f), Some(d)) = (&world.fem, &world.dem) {
        // Bodies with particles now or later (adaptive bodies create theirs as they convert).
        let lazy = world
            .coupling
            .iter()
            .flat_map(|c| c.lattice.bodies.iter().map(|b| b.body));
        world.contact = crate::dem::face_contact::FaceContact::for_bodies(
            f,
            d.body.iter().copied().chain(lazy).collect(),
        );
    }
    crate::step::prime(&mut world);
    check_fixed_step(scene, &world)?;
    Ok((world, built))
}

/// Refuses a fixed `solver.dt` above the stable step computed for the built world (before the
/// safety factor), unless `solver.allow_unstable_dt` asks for it.
fn check_fixed_step(scene: &Scene, world: &World) -> Result<()> {
    let Some(dt) = scene.solver.dt else {
        return Ok(());
    };
    let stable = world.stable_dt_raw();
    if dt > stable && !scene.solver.allow_unstable_dt {
        return Err(Error::scene(
            &scene.path,
            "solver.dt",
            format!(
                "the fixed step {dt:e} s exceeds the stable step {stable:e} s computed for this scene ({:.3}×): lower solver.dt, remove it (the solver then takes solver.dt_safety × the stable step), or set solver.allow_unstable_dt = true for a stability study",
                dt / stable
            ),
        ));
    }
    Ok(())
}

/// Converts, before the first step, the elements of adaptive bodies whose centroid lies in
/// their `discrete_region` (same path as a conversion during the run: mass carriers, bridge
/// weights, ties; everything is at rest, so no momentum or energy changes).
fn preconvert(scene: &Scene, world: &mut World, built: &Built) -> Result<()> {
    let mut queue: Vec<u32> = Vec::new();
    for (bi, b) in scene.bodies.iter().enumerate() {
        let (Some(region), Placement::Fem { elems, .. }) =
            (&b.discrete_region, &built.placement[bi])
        else {
            continue;
        };
        let mesh = &built.meshes[bi];
        let before = queue.len();
        if let Region::Group(g) = region {
            let Some(list) = mesh.cell_groups.get(g) else {
                return Err(Error::scene(
                    &scene.path,
                    format!("body[{bi}].discrete_region.group"),
                    format!(
                        "body \"{}\" has no cell group \"{g}\" (its groups: {})",
                        b.name,
                        mesh.cell_group_names()
                    ),
                ));
            };
            let mut cells = list.clone();
            cells.sort_unstable();
            cells.dedup();
            queue.extend(cells.into_iter().map(|c| (elems.start + c) as u32));
        }
        for c in 0..mesh.cells.len() {
            if in_region(region, &mesh.cell_centroid(c), mesh.dim) {
                queue.push((elems.start + c) as u32);
            }
        }
        if queue.len() == before {
            return Err(Error::scene(
                &scene.path,
                format!("body[{bi}].discrete_region"),
                format!("holds no element centroid of body \"{}\": expected a region around part of the body", b.name),
            ));
        }
    }
    if queue.is_empty() {
        return Ok(());
    }
    world
        .coupling
        .as_mut()
        .expect("adaptive bodies are coupled")
        .queue = queue;
    crate::step::apply_conversions(world);
    crate::step::growth_error(world)
}

fn resolve_zones(scene: &Scene, world: &mut World, built: &Built) -> Result<()> {
    let t = world.thickness;
    for (zi, z) in scene.zones.iter().enumerate() {
        let key = format!("zone[{zi}].faces");
        let (bi, b) = scene.body(&z.body).expect("validated");
        let mesh = &built.meshes[bi];
        let faces = select_faces_except(scene, &key, mesh, &z.faces, &built.tied_faces[bi])?;
        let mut zone = Zone {
            name: z.name.clone(),
            faces: vec![],
            particles: vec![],
            face_particles: vec![],
            pending: vec![],
            source: match &z.history {
                Some(hist) => Source::History(hist.clone()),
                None => Source::Held(0.0),
            },
            applied: 0.0,
        };
        let scale = if world.dim == 2 { t } else { 1.0 };
        match &built.placement[bi] {
            Placement::Fem { nodes, elems } => {
                for f in &faces {
                    let mut n = [u32::MAX; 3];
                    for (k, &i) in f.nodes.iter().enumerate() {
                        if i != NONE {
                            n[k] = nodes[i] as u32;
                        }
                    }
                    zone.faces.push((n, f.normal * f.measure * scale));
                }
                if b.method == Method::Adaptive {
                    // Each face's load passes, once its element converts, to the particles
                    // under it; they are found once the element's particles exist
                    // (`resolve_pending_faces`).
                    let r = b.particle_radius.expect("validated");
                    for (k, f) in faces.iter().enumerate() {
                        zone.face_particles
                            .push(((f.cell + elems.start) as u32, vec![]));
                        zone.pending.push(PendingFace {
                            face: k as u32,
                            normal: f.normal,
                            measure: f.measure,
                            radius: r,
                            scale,
                        });
                    }
                }
            }
            Placement::Dem { particles } => {
                let dem = world.dem.as_ref().expect("dem body");
                let r = b.particle_radius.expect("validated");
                let near = Nearest::new(&dem.x, particles.clone(), 2.0 * r);
                let mut share: BTreeMap<usize, Vector3<f64>> = BTreeMap::new();
                for f in &faces {
                    for (p, w) in sample_face(mesh, f, 0.5 * r) {
                        if let Some((i, _)) = near.nearest(&p) {
                            *share.entry(i).or_default() += f.normal * w * scale;
                        }
                    }
                }
                zone.particles = share.into_iter().map(|(i, a)| (i as u32, a)).collect();
            }
        }
        world.zones.push(zone);
    }
    Ok(())
}

/// The axis (0, 1, 2) a normal lies along, if it does (other components below 1e-9 of it).
fn axis_of(n: &Vector3<f64>) -> Option<usize> {
    let k = n.iamax();
    let big = n[k].abs();
    (big > 0.0 && (0..3).all(|j| j == k || n[j].abs() <= 1e-9 * big)).then_some(k)
}

/// The components `support[si]` holds, given the axis of its plane or faces' normal (if
/// they share one): every component when `fix` is absent.
fn support_mask(
    scene: &Scene,
    si: usize,
    dim: usize,
    normal_axis: std::result::Result<usize, &str>,
) -> Result<[bool; 3]> {
    let s = &scene.supports[si];
    let Some(fix) = &s.fix else {
        return Ok([true, true, dim == 3]);
    };
    let mut mask = [false; 3];
    for c in fix {
        let k = match c {
            super::Component::X => 0,
            super::Component::Y => 1,
            super::Component::Z => 2,
            super::Component::Normal => normal_axis.map_err(|what| {
                Error::scene(
                    &scene.path,
                    format!("support[{si}].fix"),
                    format!("\"normal\" needs {what} along a coordinate axis (x, y or z): hold the components by name instead"),
                )
            })?,
        };
        mask[k] = true;
    }
    Ok(mask)
}

fn resolve_supports(scene: &Scene, world: &mut World, built: &Built) -> Result<()> {
    for (si, s) in scene.supports.iter().enumerate() {
        let (bi, b) = scene.body(&s.body).expect("validated");
        let mesh = &built.meshes[bi];
        let dim = mesh.dim;
        let mut count = 0usize;
        match &built.placement[bi] {
            Placement::Fem { nodes: map, .. } => {
                let fem = world.fem.as_mut().expect("fem body");
                let mut nodes: Vec<usize> = Vec::new();
                let mut axis = Err("a plane or faces");
                if let Some(f) = &s.faces {
                    let faces = select_faces(scene, &format!("support[{si}].faces"), mesh, f)?;
                    let axes: Vec<Option<usize>> =
                        faces.iter().map(|f| axis_of(&f.normal)).collect();
                    axis = match axes.first() {
                        Some(Some(k)) if axes.iter().all(|a| *a == Some(*k)) => Ok(*k),
                        _ => Err("the selected faces to share one normal"),
                    };
                    for face in faces {
                        nodes.extend(face.nodes.iter().filter(|&&n| n != NONE));
                    }
                } else if let Some(r) = &s.region {
                    nodes.extend(
                        (0..mesh.nodes.len()).filter(|&n| in_region(r, &mesh.nodes[n], mesh.dim)),
                    );
                } else if let Some(pl) = &s.plane {
                    let n = vec3(&pl.normal).normalize();
                    let p0 = vec3(&pl.point);
                    let (lo, hi) = mesh.bounds();
                    let tol = 1e-9 * (hi - lo).norm();
                    axis = axis_of(&n).ok_or("the plane's normal");
                    nodes.extend(
                        (0..mesh.nodes.len())
                            .filter(|&k| (mesh.nodes[k] - p0).dot(&n).abs() <= tol),
                    );
                }
                let mask = support_mask(scene, si, dim, axis)?;
                let all = mask[..dim].iter().all(|&m| m);
                for n in nodes {
                    let g = map[n];
                    if all {
                        if !fem.fixed[g] {
                            count += 1;
                        }
                        fem.fixed[g] = true;
                    } else {
                        let hold = &mut fem.fixed_dof[g];
                        if (0..3).any(|k| mask[k] && !hold[k]) && !fem.fixed[g] {
                            count += 1;
                        }
                        for k in 0..3 {
                            hold[k] |= mask[k];
                        }
                        for k in (0..3).filter(|&k| mask[k]) {
                            fem.v[g][k] = 0.0;
                        }
                    }
                }
            }
            Placement::Dem { particles } => {
                let dem = world.dem.as_mut().expect("dem body");
                let r = b.particle_radius.expect("validated");
                // A particle is on a face or plane when its centre lies within 1.5 r of it
                // (the packing keeps centres about r inside the boundary).
                let mut axis = Err("a plane or faces");
                let ids: Vec<usize> = if let Some(f) = &s.faces {
                    let faces = select_faces(scene, &format!("support[{si}].faces"), mesh, f)?;
                    let axes: Vec<Option<usize>> =
                        faces.iter().map(|f| axis_of(&f.normal)).collect();
                    axis = match axes.first() {
                        Some(Some(k)) if axes.iter().all(|a| *a == Some(*k)) => Ok(*k),
                        _ => Err("the selected faces to share one normal"),
                    };
                    let pts: Vec<Vector3<f64>> = faces
                        .iter()
                        .flat_map(|f| sample_face(mesh, f, 0.5 * r))
                        .map(|p| p.0)
                        .collect();
                    let near = Nearest::new(&pts, 0..pts.len(), 2.0 * r);
                    particles
                        .clone()
                        .filter(|&i| near.nearest(&dem.x[i]).is_some_and(|(_, d)| d <= 1.5 * r))
                        .collect()
                } else if let Some(reg) = &s.region {
                    particles
                        .clone()
                        .filter(|&i| in_region(reg, &dem.x[i], dem.dim))
                        .collect()
                } else {
                    let pl = s.plane.as_ref().expect("validated");
                    let n = vec3(&pl.normal).normalize();
                    let p0 = vec3(&pl.point);
                    axis = axis_of(&n).ok_or("the plane's normal");
                    particles
                        .clone()
                        .filter(|&i| (dem.x[i] - p0).dot(&n).abs() <= 1.5 * r)
                        .collect()
                };
                let mask = support_mask(scene, si, dim, axis)?;
                let all = mask[..dim].iter().all(|&m| m);
                for i in ids {
                    if all {
                        dem.fixed[i] = true;
                        dem.v[i] = Vector3::zeros();
                    } else {
                        dem.hold_components(i, mask);
                    }
                    count += 1;
                }
            }
        }
        if count == 0 {
            let which = if s.faces.is_some() {
                "faces"
            } else if s.region.is_some() {
                "region"
            } else {
                "plane"
            };
            return Err(Error::scene(
                &scene.path,
                format!("support[{si}].{which}"),
                format!("fixes no node or particle of body \"{}\": expected a selection holding at least one of them", b.name),
            ));
        }
    }
    Ok(())
}

/// The reach of a body for its monitors (m): its longest element edge (a point of the body is
/// within it of a node), or two particle diameters (of a site of the packing).
fn body_reach(scene: &Scene, bi: usize, mesh: &Mesh) -> f64 {
    let b = &scene.bodies[bi];
    if b.method == Method::Dem {
        return 4.0 * b.particle_radius.expect("validated");
    }
    let npc = mesh.nodes_per_cell();
    let mut h = 0.0f64;
    for c in &mesh.cells {
        for i in 0..npc {
            for j in i + 1..npc {
                h = h.max((mesh.nodes[c[i]] - mesh.nodes[c[j]]).norm());
            }
        }
    }
    h
}

fn resolve_monitors(scene: &Scene, world: &mut World, built: &Built) -> Result<()> {
    for (mi, m) in scene.monitors.iter().enumerate() {
        let p = vec3(&m.point);
        let mut best: Option<(Target, f64, usize)> = None;
        for (bi, b) in scene.bodies.iter().enumerate() {
            if m.body.as_ref().is_some_and(|n| n != &b.name) {
                continue;
            }
            match &built.placement[bi] {
                Placement::Fem { nodes, .. } => {
                    for (k, x) in built.meshes[bi].nodes.iter().enumerate() {
                        let d = (x - p).norm();
                        if best.as_ref().is_none_or(|b| d < b.1) {
                            best = Some((Target::Node(nodes[k]), d, bi));
                        }
                    }
                }
                Placement::Dem { particles } => {
                    let dem = world.dem.as_ref().expect("dem");
                    for i in particles.clone() {
                        let d = (dem.x[i] - p).norm();
                        if best.as_ref().is_none_or(|b| d < b.1) {
                            best = Some((Target::Particle(i), d, bi));
                        }
                    }
                }
            }
        }
        let (target, d, bi) = best.expect("bodies exist");
        let reach = body_reach(scene, bi, &built.meshes[bi]);
        if d.is_nan() || d > reach {
            return Err(Error::scene(
                &scene.path,
                format!("monitor[{mi}].point"),
                format!(
                    "{:?} is {d:.4e} m from the nearest {} of body \"{}\", farther than {} ({reach:.4e} m): expected a point on or next to the body",
                    m.point,
                    if matches!(target, Target::Node(_)) { "node" } else { "particle" },
                    scene.bodies[bi].name,
                    if scene.bodies[bi].method == Method::Dem { "two particle diameters" } else { "its longest element edge" }
                ),
            ));
        }
        world.monitors.push(Monitor {
            name: m.name.clone(),
            target,
        });
    }
    Ok(())
}

fn resolve_walls(scene: &Scene, world: &mut World) -> Result<()> {
    if scene.walls.is_empty() {
        return Ok(());
    }
    let Some(dem) = world.dem.as_mut() else {
        return Err(Error::scene(
            &scene.path,
            "wall[0]",
            "walls act on particles, and the scene has none",
        ));
    };
    for w in &scene.walls {
        let (_, m) = scene.material(&w.material).expect("validated");
        dem.walls.push(Wall {
            point: vec3(&w.point),
            normal: vec3(&w.normal).normalize(),
            friction: m.friction,
            damping_ratio: m.damping_ratio,
            ft: vec![],
            gap: vec![],
            fd: vec![],
        });
    }
    Ok(())
}
