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
use crate::world::{Monitor, Settings, Source, Target, World, Zone};
use nalgebra::Vector3;
use std::collections::BTreeMap;

/// How a body ended up in the world.
#[derive(Clone, Debug)]
pub enum Placement {
    /// Elements and nodes of the FEM part: node offset, element range.
    Fem {
        /// First global node.
        node0: usize,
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
            },
            hole.map(|[o, s]| (o, s)),
        ),
        MeshCfg::Annulus {
            centre,
            inner_radius,
            outer_radius,
            cells,
        } => generators::annulus(*centre, *inner_radius, *outer_radius, *cells),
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
        MeshCfg::File { path } => {
            gmsh::read_msh(&scene.resolve(path), dim).map_err(|e| match e {
                Error::Mesh { file, message } => Error::scene(
                    &scene.path,
                    format!("body[{i}].mesh.path"),
                    format!("cannot use mesh file {}: {message}", file.display()),
                ),
                other => other,
            })?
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
                "cell {c} is {} ({} {m:.3e}, {}): every cell must have a positive {} (counter-clockwise triangles, positively oriented tetrahedra)",
                if m.is_nan() { "broken" } else if m < 0.0 { "inverted" } else { "degenerate" },
                if dim == 2 { "area" } else { "volume" },
                if m > 0.0 { "below the tolerance 1e-14·L^d, L the mesh's bounding-box diagonal" } else { "in m^d" },
                if dim == 2 { "area" } else { "volume" }
            ),
        ));
    }
    Ok(mesh)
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
    }
}

/// The boundary faces of `mesh` selected by `faces`.
pub fn select_faces(
    scene: &Scene,
    key: &str,
    mesh: &Mesh,
    faces: &Faces,
) -> Result<Vec<BoundaryFace>> {
    let dim = mesh.dim;
    let all = mesh.boundary_faces();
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
    if mesh.dim == 2 {
        let (a, b) = (mesh.nodes[f.nodes[0]], mesh.nodes[f.nodes[1]]);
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
        let (a, b, c) = (
            mesh.nodes[f.nodes[0]],
            mesh.nodes[f.nodes[1]],
            mesh.nodes[f.nodes[2]],
        );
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

/// Packs body `bi` (lattice inside its mesh), bonds it when the body is bonded (dormant packings
/// of adaptive bodies always are), and records each particle's owner element (`elem0` + cell
/// for adaptive bodies, none otherwise). Returns the particles added.
#[allow(clippy::too_many_arguments)]
fn pack_body(
    scene: &Scene,
    dem: &mut Dem,
    owner: &mut Vec<u32>,
    mesh: &Mesh,
    (bi, b): (usize, &Body),
    (mi, m): (usize, &super::Material),
    e: &Elastic,
    elem0: Option<usize>,
) -> Result<std::ops::Range<usize>> {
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
    let p0 = dem.len();
    // The lattice covers the mesh's bounding box: bound its size before generating it.
    let (lo, hi) = mesh.bounds();
    let lattice = (0..dim).map(|k| (hi[k] - lo[k]) / d + 2.0).product::<f64>()
        * if dim == 2 { 2.0 / 3f64.sqrt() } else { 4.0 };
    let (_, max) = super::size_limits();
    if !(lattice.is_finite() && p0 as f64 + lattice <= max as f64) {
        return Err(Error::scene(
            &scene.path,
            format!("body[{bi}].particle_radius"),
            format!(
                "radius {r} m in a mesh of extent {:?} m makes about {lattice:.3e} particles; a scene may hold at most {max} (over all its bodies)",
                (0..dim).map(|k| hi[k] - lo[k]).collect::<Vec<_>>()
            ),
        ));
    }
    let mut sites = packing::pack_mesh(mesh, r, b.lattice_constant);
    if elem0.is_some() {
        sites = packing::clear_of_boundary(mesh, sites, r);
    }
    for site in sites {
        dem.add_particle(site.x, r, mass, k.kn, k.ks, mi as u32, bi as u32);
        owner.push(elem0.map_or(u32::MAX, |e0| (e0 + site.cell) as u32));
    }
    if dem.len() == p0 {
        return Err(Error::scene(
            &scene.path,
            format!("body[{bi}].particle_radius"),
            format!("no particle of radius {r} m fits in the body's mesh"),
        ));
    }
    if b.bonded || elem0.is_some() {
        let (rn, rt) = lattice::strengths(
            dim,
            e.lambda,
            e.mu,
            k,
            d,
            m.tensile_strength.expect("validated"),
            m.shear_strength.expect("validated"),
        );
        dem.bond_body(
            bi as u32,
            1e-6,
            BondSpec {
                kn: k.kn,
                ks: k.ks,
                damping_ratio: m.damping_ratio,
                friction: m.friction,
                rn,
                rt,
            },
        );
    }
    Ok(p0..dem.len())
}

/// Builds the world of a validated scene.
pub fn build(scene: &Scene) -> Result<(World, Built)> {
    let h = &scene.scene;
    let dim = h.dimension;
    let t = if dim == 2 { h.thickness } else { 1.0 };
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
    let mut owner: Vec<u32> = Vec::new();
    let mut dormant: Vec<(usize, std::ops::Range<usize>)> = Vec::new();
    for (bi, (b, mesh)) in scene.bodies.iter().zip(&meshes).enumerate() {
        let (mi, m) = scene.material(&b.material).expect("validated");
        let pack = |dem: &mut Dem, owner: &mut Vec<u32>, elem0: Option<usize>| {
            pack_body(
                scene,
                dem,
                owner,
                mesh,
                (bi, b),
                (mi, m),
                &elastic[mi],
                elem0,
            )
        };
        match b.method {
            Method::Fem | Method::Adaptive => {
                let node0 = nodes.len();
                let e0 = cells.len();
                nodes.extend(mesh.nodes.iter().copied());
                for c in &mesh.cells {
                    let mut g = *c;
                    for n in g.iter_mut().take(dim + 1) {
                        *n += node0;
                    }
                    cells.push((g, mi as u32, bi as u32));
                }
                placement.push(Placement::Fem {
                    node0,
                    elems: e0..cells.len(),
                });
                if b.method == Method::Adaptive {
                    // The dormant packing: generated once, bonded, each particle owned by the
                    // element holding its centre; woken by conversion.
                    let range = pack(&mut dem, &mut owner, Some(e0))?;
                    dormant.push((bi, range));
                }
            }
            Method::Dem => {
                let range = pack(&mut dem, &mut owner, None)?;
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
    if !cells.is_empty() {
        let mut fem = Fem::new(
            dim,
            nodes,
            &cells,
            elastic.clone(),
            t,
            scene.solver.bulk_viscosity,
        );
        for (bi, (b, pl)) in scene.bodies.iter().zip(&placement).enumerate() {
            if let (Placement::Fem { node0, .. }, Some(v)) = (pl, &b.initial_velocity) {
                for i in *node0..*node0 + meshes[bi].nodes.len() {
                    fem.v[i] = vec3(v);
                }
            }
        }
        world.fem = Some(fem);
    }
    if !dem.is_empty() {
        let r_min = dem.radius.iter().copied().fold(f64::INFINITY, f64::min);
        dem.skin = scene.solver.verlet_skin * r_min;
        if !dormant.is_empty() {
            let fem = world.fem.as_ref().expect("adaptive bodies have elements");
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
                &mut dem,
                adaptive,
                owner,
                scene.solver.bridge_layers,
                scene.solver.penalty_beta,
                burst,
            ));
        }
        world.dem = Some(dem);
    }
    let built = Built { meshes, placement };
    resolve_zones(scene, &mut world, &built)?;
    resolve_supports(scene, &mut world, &built)?;
    resolve_monitors(scene, &mut world, &built)?;
    resolve_walls(scene, &mut world)?;
    if let Some(f) = &mut world.fem {
        f.rebuild_mass();
    }
    preconvert(scene, &mut world, &built)?;
    if let (Some(f), Some(d)) = (&world.fem, &world.dem) {
        world.contact = crate::dem::face_contact::FaceContact::new(f, d);
    }
    crate::step::prime(&mut world);
    Ok((world, built))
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
    Ok(())
}

fn resolve_zones(scene: &Scene, world: &mut World, built: &Built) -> Result<()> {
    let t = world.thickness;
    for (zi, z) in scene.zones.iter().enumerate() {
        let key = format!("zone[{zi}].faces");
        let (bi, b) = scene.body(&z.body).expect("validated");
        let mesh = &built.meshes[bi];
        let faces = select_faces(scene, &key, mesh, &z.faces)?;
        let mut zone = Zone {
            name: z.name.clone(),
            faces: vec![],
            particles: vec![],
            face_particles: vec![],
            source: match &z.history {
                Some(hist) => Source::History(hist.clone()),
                None => Source::Held(0.0),
            },
            applied: 0.0,
        };
        let scale = if world.dim == 2 { t } else { 1.0 };
        match &built.placement[bi] {
            Placement::Fem { node0, elems } => {
                for f in &faces {
                    let mut n = [u32::MAX; 3];
                    for (k, &i) in f.nodes.iter().enumerate() {
                        if i != NONE {
                            n[k] = (i + node0) as u32;
                        }
                    }
                    zone.faces.push((n, f.normal * f.measure * scale));
                }
                if b.method == Method::Adaptive {
                    // Each face's load passes, once its element converts, to the particles
                    // under it (nearest particle of each sample point; same total area).
                    let dem = world.dem.as_ref().expect("adaptive bodies have particles");
                    let cpl = world.coupling.as_ref().expect("adaptive coupling");
                    let r = b.particle_radius.expect("validated");
                    let _ = (r, elems.end);
                    for f in &faces {
                        // The face's element carries its load once converted: its mass
                        // carriers share the face's area vector, nearest sample points first.
                        let e = f.cell + elems.start;
                        let carriers: Vec<usize> =
                            cpl.carriers(e).iter().map(|c| c.0 as usize).collect();
                        let near = Nearest::new(&dem.x_ref, carriers.iter().copied(), 2.0 * r);
                        let mut share: BTreeMap<usize, Vector3<f64>> = BTreeMap::new();
                        for (p, w) in sample_face(mesh, f, 0.5 * r) {
                            if let Some((i, _)) = near.nearest(&p) {
                                *share.entry(i).or_default() += f.normal * w * scale;
                            }
                        }
                        zone.face_particles.push((
                            e as u32,
                            share.into_iter().map(|(i, a)| (i as u32, a)).collect(),
                        ));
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

fn resolve_supports(scene: &Scene, world: &mut World, built: &Built) -> Result<()> {
    for (si, s) in scene.supports.iter().enumerate() {
        let (bi, b) = scene.body(&s.body).expect("validated");
        let mesh = &built.meshes[bi];
        let mut count = 0usize;
        match &built.placement[bi] {
            Placement::Fem { node0, .. } => {
                let fem = world.fem.as_mut().expect("fem body");
                let mut nodes: Vec<usize> = Vec::new();
                if let Some(f) = &s.faces {
                    for face in select_faces(scene, &format!("support[{si}].faces"), mesh, f)? {
                        nodes.extend(face.nodes.iter().filter(|&&n| n != NONE));
                    }
                } else if let Some(r) = &s.region {
                    nodes.extend(
                        (0..mesh.nodes.len()).filter(|&n| in_region(r, &mesh.nodes[n], mesh.dim)),
                    );
                }
                for n in nodes {
                    if !fem.fixed[n + node0] {
                        count += 1;
                    }
                    fem.fixed[n + node0] = true;
                }
            }
            Placement::Dem { particles } => {
                let dem = world.dem.as_mut().expect("dem body");
                let r = b.particle_radius.expect("validated");
                let ids: Vec<usize> = if let Some(f) = &s.faces {
                    let faces = select_faces(scene, &format!("support[{si}].faces"), mesh, f)?;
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
                } else {
                    let reg = s.region.as_ref().expect("validated");
                    particles
                        .clone()
                        .filter(|&i| in_region(reg, &dem.x[i], dem.dim))
                        .collect()
                };
                for i in ids {
                    dem.fixed[i] = true;
                    dem.v[i] = Vector3::zeros();
                    count += 1;
                }
            }
        }
        if count == 0 {
            let which = if s.faces.is_some() { "faces" } else { "region" };
            return Err(Error::scene(
                &scene.path,
                format!("support[{si}].{which}"),
                format!("fixes no node or particle of body \"{}\": expected a selection holding at least one of them", b.name),
            ));
        }
    }
    Ok(())
}

fn resolve_monitors(scene: &Scene, world: &mut World, built: &Built) -> Result<()> {
    for m in &scene.monitors {
        let p = vec3(&m.point);
        let mut best: Option<(Target, f64)> = None;
        for (bi, b) in scene.bodies.iter().enumerate() {
            if m.body.as_ref().is_some_and(|n| n != &b.name) {
                continue;
            }
            match &built.placement[bi] {
                Placement::Fem { node0, .. } => {
                    for (k, x) in built.meshes[bi].nodes.iter().enumerate() {
                        let d = (x - p).norm();
                        if best.as_ref().is_none_or(|b| d < b.1) {
                            best = Some((Target::Node(k + node0), d));
                        }
                    }
                }
                Placement::Dem { particles } => {
                    let dem = world.dem.as_ref().expect("dem");
                    for i in particles.clone() {
                        let d = (dem.x[i] - p).norm();
                        if best.as_ref().is_none_or(|b| d < b.1) {
                            best = Some((Target::Particle(i), d));
                        }
                    }
                }
            }
        }
        let (target, _) = best.expect("bodies exist");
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
