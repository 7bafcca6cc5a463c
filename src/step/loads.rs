//! External forces at tⁿ: gravity on every integrated mass and zone pressures, averaged over
//! the step [tⁿ − Δt₋/2, tⁿ + Δt₊/2], pressing each face or surface particle by −p A n. A face
//! of an adaptive body passes its load to the particles under it once its element has
//! converted and they are all integrated ([`face_is_converted`], shared with the zone motion
//! outputs of [`crate::metrics`]).

use crate::dem::Dem;
use crate::fem::Fem;
use crate::world::{AreaShare, Source, World};
use nalgebra::Vector3;

/// Whether the face owned by element `owner` (u32::MAX: not adaptive) has converted and the
/// particles `parts` under it carry its load: the element is gone and every one of them is
/// integrated (active, not a slave, with mass).
pub fn face_is_converted(fem: &Fem, dem: &Dem, owner: u32, parts: &[AreaShare]) -> bool {
    let ready = !parts.is_empty()
        && parts.iter().all(|(i, _)| {
            dem.active[*i as usize] && !dem.slave[*i as usize] && dem.mass[*i as usize] > 0.0
        });
    owner != u32::MAX && !fem.elems[owner as usize].active && ready
}

/// Sets `f_ext` of nodes and particles to the external forces at tⁿ for a next step `dt_next`,
/// and records each zone's applied (step-averaged) pressure.
pub fn external_forces(world: &mut World, dt_next: f64) {
    let (a, b) = (world.time - 0.5 * world.dt_prev, world.time + 0.5 * dt_next);
    let g = world.gravity;
    if let Some(f) = &mut world.fem {
        for (fe, m) in f.f_ext.iter_mut().zip(&f.mass) {
            *fe = g * *m;
        }
    }
    if let Some(d) = &mut world.dem {
        for i in 0..d.len() {
            d.f_ext[i] = if d.active[i] {
                g * d.mass[i]
            } else {
                Vector3::zeros()
            };
        }
    }
    for z in &mut world.zones {
        let p = match &z.source {
            Source::Held(p) => *p,
            Source::History(h) => h.average(a.max(0.0), b),
        };
        z.applied = p;
        if p == 0.0 {
            continue;
        }
        if let Some(f) = &mut world.fem {
            for (k, (nodes, area)) in z.faces.iter().enumerate() {
                // A converted face passes its load to the particles under it (only when all
                // of them are integrated; until then the nodes keep it).
                if let (Some((e, parts)), Some(d)) = (z.face_particles.get(k), world.dem.as_mut()) {
                    if face_is_converted(f, d, *e, parts) {
                        for (i, a) in parts {
                            d.f_ext[*i as usize] -= p * a;
                        }
                        continue;
                    }
                }
                let k = nodes.iter().filter(|&&n| n != u32::MAX).count();
                let share = -p * area / k as f64;
                for &n in nodes.iter().filter(|&&n| n != u32::MAX) {
                    f.f_ext[n as usize] += share;
                }
            }
        }
        if let Some(d) = &mut world.dem {
            for (i, area) in &z.particles {
                if d.active[*i as usize] {
                    d.f_ext[*i as usize] -= p * area;
                }
            }
        }
    }
}
