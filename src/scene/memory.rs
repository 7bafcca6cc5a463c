//! The memory a scene's world needs, estimated from the scene before anything large is
//! allocated (issue 18.5): generator meshes are counted from their cell numbers, Gmsh files
//! and arch dams are read or generated (their size is bounded by the file or the validated
//! cell count), packings are counted from the body's measure and the lattice's site density.
//! Adaptive bodies count their whole packing and its bonds (the worst case: every element
//! converted). A scene whose estimate exceeds the available memory (`/proc/meminfo`
//! MemAvailable, or the limit given by `--max-memory`) is refused with the estimate instead of
//! dying of an allocation failure.
//!
//! The bytes per entity are calibrated against the peak resident set of `demfem check`
//! (`/usr/bin/time -v`) on rectangles, boxes and packings from 10³ to 10⁶ entities: 540 B per
//! triangle (with its share of nodes), 500 B per tetrahedron, 1.9 kB per bonded disc and
//! 3.3 kB per bonded sphere (with their bonds), plus the coupling's share for adaptive bodies;
//! the constants below split those into nodes, elements, particles and bonds and add a 25 %
//! margin.

use super::{MeshCfg, Method, Scene};
use crate::error::{Error, Result};
use std::sync::atomic::{AtomicU64, Ordering};

/// Bytes per FEM node (positions, displacements, velocities, forces, masses, flags, the mesh).
pub const NODE_BYTES: f64 = 200.0;
/// Bytes per element (connectivity, shape gradients, state, stresses, the mesh's copy).
pub const ELEMENT_BYTES: f64 = 600.0;
/// Bytes per particle in 2D and in 3D (state, neighbour grid, Verlet pairs, coupling data).
pub const PARTICLE_BYTES: [f64; 2] = [2000.0, 3200.0];
/// Bytes per bond.
pub const BOND_BYTES: f64 = 150.0;
/// What the program holds before any scene (code, thread pool, buffers).
pub const BASE_BYTES: f64 = 16.0e6;

/// Bonds per particle of a bonded packing: half the lattice's coordination (hexagonal 6,
/// fcc 12).
const BONDS_PER_PARTICLE: [f64; 2] = [3.0, 6.0];

/// The estimated size of a scene's world.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Estimate {
    /// FEM nodes.
    pub nodes: f64,
    /// Elements.
    pub elements: f64,
    /// Particles (adaptive packings counted whole).
    pub particles: f64,
    /// Bonds (adaptive packings bonded whole).
    pub bonds: f64,
    /// Bytes.
    pub bytes: f64,
}

impl std::fmt::Display for Estimate {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(
            f,
            "about {:.3e} bytes ({:.0} nodes, {:.0} elements, {:.0} particles, {:.0} bonds, adaptive packings counted whole)",
            self.bytes, self.nodes, self.elements, self.particles, self.bonds
        )
    }
}

/// The most memory a scene may need (bytes), process-wide; 0 = MemAvailable.
static MAX_MEMORY: AtomicU64 = AtomicU64::new(0);

/// Sets the memory limit scenes are checked against (`--max-memory`); 0 restores the default
/// (MemAvailable of /proc/meminfo, no limit where that cannot be read).
pub fn set_max_memory(bytes: u64) {
    MAX_MEMORY.store(bytes, Ordering::Relaxed);
}

/// The limit scenes are checked against (bytes) and where it comes from, if any.
pub fn limit() -> Option<(u64, &'static str)> {
    match MAX_MEMORY.load(Ordering::Relaxed) {
        0 => available().map(|b| (b, "MemAvailable in /proc/meminfo")),
        b => Some((b, "--max-memory")),
    }
}

/// MemAvailable of /proc/meminfo (bytes), where the system has it.
pub fn available() -> Option<u64> {
    let text = std::fs::read_to_string("/proc/meminfo").ok()?;
    let line = text.lines().find(|l| l.starts_with("MemAvailable:"))?;
    let kb: u64 = line.split_whitespace().nth(1)?.parse().ok()?;
    kb.checked_mul(1024)
}

/// Estimates the world of a validated scene.
pub fn estimate(scene: &Scene) -> Result<Estimate> {
    let dim = scene.scene.dimension;
    let mut e = Estimate::default();
    for (i, b) in scene.bodies.iter().enumerate() {
        // (nodes, elements, measure) of the body's mesh.
        let (n, c, measure) = match &b.mesh {
            MeshCfg::Rectangle {
                size,
                cells,
                diagonal,
                ..
            } => {
                let [x, y] = cells.map(|c| c as f64);
                let (n, c) = ((x + 1.0) * (y + 1.0), 2.0 * x * y);
                if *diagonal == super::DiagonalCfg::Crossed {
                    (n + x * y, 2.0 * c, size[0] * size[1])
                } else {
                    (n, c, size[0] * size[1])
                }
            }
            MeshCfg::Annulus {
                inner_radius,
                outer_radius,
                cells,
                ..
            } => {
                let [r, a] = cells.map(|c| c as f64);
                (
                    (r + 1.0) * a,
                    2.0 * r * a,
                    std::f64::consts::PI * (outer_radius.powi(2) - inner_radius.powi(2)),
                )
            }
            MeshCfg::Box { size, cells, .. } => {
                let [x, y, z] = cells.map(|c| c as f64);
                (
                    (x + 1.0) * (y + 1.0) * (z + 1.0),
                    6.0 * x * y * z,
                    size[0] * size[1] * size[2],
                )
            }
            MeshCfg::ArchDam { .. } | MeshCfg::File { .. } => {
                let mesh = super::build::body_mesh(scene, i, b)?;
                (
                    mesh.nodes.len() as f64,
                    mesh.cells.len() as f64,
                    mesh.total_measure(),
                )
            }
        };
        if b.method != Method::Dem {
            e.nodes += n;
            e.elements += c;
        }
        if b.method != Method::Fem {
            let r = b.particle_radius.unwrap_or(f64::INFINITY);
            let d = 2.0 * r;
            // Sites per unit measure: hexagonal √3/2 d² per disc, fcc a³/4 per sphere.
            let per_site = if dim == 2 {
                3f64.sqrt() / 2.0 * d * d
            } else {
                let a = b.lattice_constant.unwrap_or(2f64.sqrt() * d);
                a * a * a / 4.0
            };
            let p = measure / per_site;
            e.particles += p;
            if b.bonded || b.method == Method::Adaptive {
                e.bonds += BONDS_PER_PARTICLE[dim - 2] * p;
            }
        }
    }
    e.bytes = BASE_BYTES
        + NODE_BYTES * e.nodes
        + ELEMENT_BYTES * e.elements
        + PARTICLE_BYTES[dim - 2] * e.particles
        + BOND_BYTES * e.bonds;
    Ok(e)
}

/// Refuses a scene whose estimate exceeds [`limit`], naming both; returns the estimate.
pub fn check(scene: &Scene) -> Result<Estimate> {
    let e = estimate(scene)?;
    // More particles than a scene may hold: the packing refuses it, naming the radius, before
    // generating any site.
    if e.particles > super::size_limits().1 as f64 {
        return Ok(e);
    }
    if let Some((max, source)) = limit() {
        if e.bytes.is_nan() || e.bytes > max as f64 {
            return Err(Error::scene(
                &scene.path,
                "(memory)",
                format!(
                    "the scene needs {e}, more than the {max} bytes available ({source}): coarsen the meshes or enlarge the particle radii"
                ),
            ));
        }
    }
    Ok(e)
}
