//! Spatial damage of a load zone (issue 19.3): how deep damaged material reaches under the
//! zone's faces, how much of it there is, and whether it goes through the thickness.
//!
//! Everything is measured in the reference configuration (nodes `x0`, particles `x_ref`): the
//! material that *was* at a depth is what counts, wherever its fragments fly. For each face f
//! of the zone (centroid c, unit outward normal n, lateral radius r = its circumradius; a
//! surface particle: its centre and radius) the *column* of f is the material whose lateral
//! distance from the line c − s n is at most r, and a point's depth is s = (c − x)·n.
//!
//! - Damaged material: converted elements (their nodes' depth interval) and particles with a
//!   broken bond ([s − R, s + R], R the radius).
//! - Thickness T_f: the deepest node (or particle surface) of the structure in the column.
//! - Depth of f: how far the damaged intervals of the column reach from the face without a gap
//!   (gaps up to g = r/4, a quarter of the face's size, are bridged: the intervals of
//!   neighbouring elements of a column touch or overlap, those of a particle lattice touch).
//!   Damage that does not start at the face (a spall of the back face alone) is not depth.
//! - `damageDepth` = max over faces of the depth of f (m); `breach` = 1 when some face's depth
//!   reaches its thickness (within g), else 0; `damagedVolume` = the volume of the converted
//!   elements whose centroid lies in a column of the zone, plus that of the broken-bond
//!   particles of bodies without a mesh (particles of adaptive bodies sit inside their
//!   converted elements: not counted twice) (m³; 2D: area × thickness).
//!
//! Cost: (zone faces) × (nodes + damaged items), once per output row — never per subcycle.

use crate::world::{World, Zone};
use nalgebra::Vector3;

/// The damage of one zone.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct ZoneDamage {
    /// Depth from the zone's faces reached by damaged material, contiguous from the face (m).
    pub depth: f64,
    /// Volume of damaged material under the zone (m³).
    pub volume: f64,
    /// Damage through the whole thickness under some face.
    pub breach: bool,
}

/// A face's column: centroid, unit outward normal, lateral radius.
struct Column {
    c: Vector3<f64>,
    n: Vector3<f64>,
    r: f64,
}

impl Column {
    /// Depth of `x` and whether `x` lies in the column (lateral distance ≤ r + `pad`).
    fn depth(&self, x: &Vector3<f64>, pad: f64) -> Option<f64> {
        let d = self.c - x;
        let s = d.dot(&self.n);
        let lateral = (d - s * self.n).norm();
        (lateral <= self.r + pad).then_some(s)
    }
}

fn columns(world: &World, z: &Zone) -> Vec<Column> {
    let mut out = Vec::with_capacity(z.faces.len() + z.particles.len());
    if let Some(f) = &world.fem {
        for (nodes, a) in &z.faces {
            let v: Vec<Vector3<f64>> = nodes
                .iter()
                .filter(|&&n| n != u32::MAX)
                .map(|&n| f.x0[n as usize])
                .collect();
            let c = v.iter().sum::<Vector3<f64>>() / v.len().max(1) as f64;
            let r = v.iter().map(|x| (x - c).norm()).fold(0.0, f64::max);
            let an = a.norm();
            if an > 0.0 {
                out.push(Column { c, n: a / an, r });
            }
        }
    }
    if let Some(d) = &world.dem {
        for (i, a) in &z.particles {
            let an = a.norm();
            if an > 0.0 {
                out.push(Column {
                    c: d.x_ref[*i as usize],
                    n: a / an,
                    r: d.radius[*i as usize],
                });
            }
        }
    }
    out
}

/// A converted element: its reference nodes, centroid and volume.
type Converted = (Vec<Vector3<f64>>, Vector3<f64>, f64);
/// A particle with a broken bond: reference centre, radius, volume counted.
type Broken = (Vector3<f64>, f64, f64);

/// The damage of every zone of `world`, in zone order.
pub fn zone_damage(world: &World) -> Vec<ZoneDamage> {
    // Damaged items: (reference centre, depth half-extent source) as intervals per column.
    // Converted elements: their used nodes; broken-bond particles: centre and radius.
    let mut converted: Vec<Converted> = Vec::new();
    let mut mesh_bodies: Vec<u32> = Vec::new();
    if let Some(f) = &world.fem {
        for e in &f.elems {
            if !mesh_bodies.contains(&e.body) {
                mesh_bodies.push(e.body);
            }
            if e.active {
                continue;
            }
            let n = if world.dim == 3 { 4 } else { 3 };
            let v: Vec<Vector3<f64>> = e.nodes[..n].iter().map(|&i| f.x0[i as usize]).collect();
            let c = v.iter().sum::<Vector3<f64>>() / n as f64;
            converted.push((v, c, e.volume));
        }
    }
    let mut broken: Vec<Broken> = Vec::new();
    if let Some(d) = &world.dem {
        let mut hit = vec![false; d.x_ref.len()];
        for b in d.bonds.iter().filter(|b| b.broken) {
            hit[b.i as usize] = true;
            hit[b.j as usize] = true;
        }
        for (i, _) in hit.iter().enumerate().filter(|(_, h)| **h) {
            let r = d.radius[i];
            let vol = if world.dim == 3 {
                4.0 / 3.0 * std::f64::consts::PI * r * r * r
            } else {
                std::f64::consts::PI * r * r * world.thickness
            };
            // Particles of meshed (adaptive) bodies lie inside their converted elements.
            let counted = if mesh_bodies.contains(&d.body[i]) {
                0.0
            } else {
                vol
            };
            broken.push((d.x_ref[i], r, counted));
        }
    }
    world
        .zones
        .iter()
        .map(|z| zone(world, z, &converted, &broken))
        .collect()
}

fn zone(world: &World, z: &Zone, converted: &[Converted], broken: &[Broken]) -> ZoneDamage {
    let cols = columns(world, z);
    let mut out = ZoneDamage::default();
    if cols.is_empty() {
        return out;
    }
    // Volume: each damaged item once, if in some column at a depth ≥ 0.
    let in_zone = |x: &Vector3<f64>, pad: f64| {
        cols.iter()
            .any(|c| c.depth(x, pad).is_some_and(|s| s >= -pad))
    };
    for (_, c, vol) in converted {
        if in_zone(c, 0.0) {
            out.volume += vol;
        }
    }
    for (x, r, vol) in broken {
        if *vol > 0.0 && in_zone(x, *r) {
            out.volume += vol;
        }
    }
    if converted.is_empty() && broken.is_empty() {
        return out;
    }
    let mut intervals: Vec<(f64, f64)> = Vec::new();
    for col in &cols {
        let gap = 0.25 * col.r;
        intervals.clear();
        for (v, c, _) in converted {
            if col.depth(c, 0.0).is_some() {
                let s: Vec<f64> = v.iter().map(|x| (col.c - x).dot(&col.n)).collect();
                let lo = s.iter().copied().fold(f64::INFINITY, f64::min);
                let hi = s.iter().copied().fold(f64::NEG_INFINITY, f64::max);
                intervals.push((lo, hi));
            }
        }
        for (x, r, _) in broken {
            if let Some(s) = col.depth(x, 0.0) {
                intervals.push((s - r, s + r));
            }
        }
        intervals.sort_by(|a, b| a.0.total_cmp(&b.0));
        // Reach from the face (s = 0) through intervals with gaps ≤ `gap`.
        let mut reach = 0.0;
        let mut touched = false;
        for &(lo, hi) in &intervals {
            if lo > reach + gap {
                break;
            }
            if hi > reach {
                reach = hi;
            }
            touched = true;
        }
        if !touched {
            continue;
        }
        // Thickness: the deepest material of the column (only for a column damage reaches: the
        // scan over every node and particle is the cost of this function).
        let mut thick: f64 = 0.0;
        if let Some(f) = &world.fem {
            for x in &f.x0 {
                if let Some(s) = col.depth(x, 0.0) {
                    thick = thick.max(s);
                }
            }
        }
        if let Some(d) = &world.dem {
            for (x, r) in d.x_ref.iter().zip(&d.radius) {
                if let Some(s) = col.depth(x, 0.0) {
                    thick = thick.max(s + r);
                }
            }
        }
        let depth = reach.clamp(0.0, thick.max(0.0));
        out.depth = out.depth.max(depth);
        if thick > 0.0 && depth >= thick - gap {
            out.breach = true;
        }
    }
    out
}
