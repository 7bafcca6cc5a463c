//! Guards at the end of a subcycle: non-finite state, particles interpenetrating beyond the
//! linear contact model, or an energy balance beyond its bound stop the run with
//! [`Error::Unstable`] (the FMU then discards the step; docs/design.md).

use super::live_dem;
use crate::error::{Error, Result};
use crate::world::World;

/// Overlap ratio δ/(r_i + r_j) of two particles beyond which a step stops (docs/verification.md §7
/// STB-3: flag at 0.2). Linear springs let particles interpenetrate without bound under
/// extreme pressure (δ/d ≈ (1–3)·p/E); past 0.2 contact normals can flip and particles tunnel,
/// and the linear contact model no longer describes the material. Stable runs stay far below
/// (the wall scene at 600 MPa reaches 0.027).
pub const MAX_OVERLAP_RATIO: f64 = 0.2;

/// The deepest overlap beyond [`MAX_OVERLAP_RATIO`] among the neighbour pairs and intact bonds
/// of active particles: (i, j, δ/(r_i + r_j)).
fn deepest_overlap(d: &crate::dem::Dem) -> Option<(usize, usize, f64)> {
    let keep = 1.0 - MAX_OVERLAP_RATIO;
    let mut worst: Option<(usize, usize, f64)> = None;
    let pairs = d.pairs.iter().map(|p| (p.i, p.j));
    let bonds = d.bonds.iter().filter(|b| !b.broken).map(|b| (b.i, b.j));
    for (i, j) in pairs.chain(bonds) {
        let (i, j) = (i as usize, j as usize);
        if !(d.active[i] && d.active[j]) {
            continue;
        }
        let s = d.radius[i] + d.radius[j];
        let l2 = crate::dem::grid::min_image(d.x[j] - d.x[i], &d.period).norm_squared();
        if l2 < keep * keep * s * s {
            let r = 1.0 - l2.sqrt() / s;
            if worst.is_none_or(|w| r > w.2) {
                worst = Some((i, j, r));
            }
        }
    }
    worst
}

/// Checks the state of `world` after a subcycle.
pub fn check(world: &World) -> Result<()> {
    if let Some(f) = &world.fem {
        if let Some((i, what)) = f.non_finite() {
            return Err(Error::Unstable {
                time: world.time,
                entity: format!("node {i}"),
                quantity: format!("non-finite {what}"),
            });
        }
    }
    if let Some(d) = live_dem(world) {
        if let Some((i, what)) = d.non_finite() {
            return Err(Error::Unstable {
                time: world.time,
                entity: format!("particle {i}"),
                quantity: format!("non-finite {what}"),
            });
        }
        if world.settings.energy_guard.is_finite() {
            if let Some((i, j, r)) = deepest_overlap(d) {
                return Err(Error::Unstable {
                    time: world.time,
                    entity: format!("particles {i} and {j}"),
                    quantity: format!(
                        "overlap δ/(r_i + r_j) = {r:.3} beyond {MAX_OVERLAP_RATIO}: the particles interpenetrate (a load far beyond the linear contact model)"
                    ),
                });
            }
        }
    }
    super::energy_guard::check(world)
}
