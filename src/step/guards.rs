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
    let e = &world.energy;
    let scale = e.scale();
    let err = e.balance_error();
    if !err.is_finite() {
        return Err(Error::Unstable {
            time: world.time,
            entity: "energy".into(),
            quantity: "non-finite energy".into(),
        });
    }
    // The balance's shadow kinetic energy is indefinite beyond ωΔt = 2, so a linear blow-up
    // keeps it balanced: also bound the physical energy. Its averaged-velocity ripple is at
    // most (ωΔt)²/4 ≤ 0.81 of the content at the cut-off (dt_safety 0.9), so 2× the largest
    // input so far never trips a stable run and catches an exponential growth within a few
    // steps. (Not the current input: under a step load the work flows back out each
    // period, and the bar's dispersive ringing then outlasts it.)
    let input = e.input_peak.max((e.external + e.initial).abs());
    let physical = e.kinetic + e.strain.abs() + e.dissipated();
    let guarded = world.settings.energy_guard.is_finite();
    if guarded && world.steps > 10 && input > world.settings.energy_floor && physical > 2.0 * input
    {
        return Err(Error::Unstable {
            time: world.time,
            entity: "energy".into(),
            quantity: format!(
                "kinetic + stored + dissipated energy {physical:.4e} J exceeds twice the input {input:.4e} J: the state is growing"
            ),
        });
    }
    if world.steps > 10
        && scale > world.settings.energy_floor
        && err.abs() > world.settings.energy_guard
    {
        return Err(Error::Unstable {
            time: world.time,
            entity: "energy".into(),
            quantity: format!(
                "energy balance error {err:.3e} beyond the bound {:.3e} (kinetic {:.4e} J, stored {:.4e} J, dissipated {:.4e} J, input {:.4e} J)",
                world.settings.energy_guard,
                e.kinetic,
                e.strain,
                e.dissipated(),
                e.external + e.initial
            ),
        });
    }
    Ok(())
}
