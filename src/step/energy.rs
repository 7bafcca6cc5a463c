//! The energy account of a subcycle (docs/verification.md §1.6): the external work by the
//! trapezoidal rule, the shadow kinetic energy ½Σ m v^{n−½}·v^{n+½} that central differences
//! conserve with the stored energy, the dissipated energies, the jump of a conversion batch
//! measured in the balance's own metric, and the shift of that metric when the step size
//! changes. The balance itself ([`crate::world::Energy::balance_error`]) is a function of the
//! account.

use super::{live_dem, Eval};
use crate::world::World;

/// The balance's energy terms of the configuration before a conversion batch, at the state
/// the batch is applied to (forces of the old configuration).
#[derive(Clone, Copy, Debug)]
pub struct ConversionJump {
    /// Kinetic energy K = Σ½mv² (J).
    pub kinetic: f64,
    /// P = Σ½ v·f (W): the shadow kinetic energy the next update books is K + h P.
    pub power: f64,
    /// Stored energy (J).
    pub strain: f64,
    /// The right-hand trapezoid term of the external work of the step that led to tⁿ (J).
    pub work_right: f64,
    /// Bulk viscosity work (J).
    pub viscous: f64,
}

impl ConversionJump {
    /// The old configuration's terms, from its force evaluation `old`.
    pub(crate) fn measure(world: &World, old: &Eval, dt_prev: f64) -> Self {
        let work_right = work_right(world, dt_prev);
        let (kinetic, power) = shadow_parts(world);
        ConversionJump {
            kinetic,
            power,
            strain: old.strain,
            work_right,
            viscous: old.visc,
        }
    }
}

/// Initial kinetic and strain energy of a freshly built world, both counted as input.
pub(crate) fn book_initial(world: &mut World) {
    let par = world.settings.parallel;
    let (mut e0, mut stored0) = (0.0, 0.0);
    if let Some(f) = &world.fem {
        e0 += f.kinetic_half();
        // An initial displacement field stores energy that is input like initial velocities.
        stored0 += f.strain_energy();
    }
    if let Some(d) = &world.dem {
        for i in 0..d.len() {
            if d.active[i] {
                e0 += 0.5 * d.mass[i] * d.v[i].norm_squared()
                    + 0.5 * d.inertia[i] * d.w[i].norm_squared();
            }
        }
        // Springs already compressed at the start (particles placed in overlap) store energy
        // that is input too; evaluated on a copy so no contact history is touched.
        stored0 += d.clone().forces(0.0, par).stored;
    }
    world.energy.initial = e0 + stored0;
    world.energy.kinetic = e0;
    world.energy.strain = stored0;
}

/// Energy account at tⁿ, after the forces of the step from tⁿ: the external work of the last
/// step and the bulk viscosity work belong to the configuration before a conversion
/// (`jump`), whose energy jump is booked in `energy.conversion` and on the batch's event.
pub(crate) fn book_forces(
    world: &mut World,
    ev: &Eval,
    jump: Option<&ConversionJump>,
    dt_prev: f64,
    dt: f64,
) {
    let half = 0.5 * (dt_prev + dt);
    let (right, visc) = match jump {
        Some(j) => (j.work_right, j.viscous),
        None => (work_right(world, dt_prev), ev.visc),
    };
    if let Some(j) = jump {
        let e_old = j.kinetic + half * j.power + j.strain;
        let jump = e_old - (shadow_predict(world, half) + ev.strain);
        world.energy.conversion += jump;
        if let Some(last) = world.coupling.as_mut().and_then(|c| c.events.last_mut()) {
            last.energy_jump = jump;
        }
    }
    if dt_prev > 0.0 && dt != dt_prev {
        let q = force_norm(world);
        world.energy.step_change += (dt_prev * dt_prev - dt * dt) / 8.0 * q;
    }
    let e = &mut world.energy;
    e.external += e.pending + right;
    e.input_peak = e.input_peak.max((e.external + e.initial).abs());
    e.damping += visc + ev.damping;
    e.friction += ev.friction;
    e.bonds += std::mem::take(&mut e.bonds_pending);
    e.strain = ev.strain;
}

/// Kinetic terms after the update: the left trapezoid half of the step under way, the kinetic
/// and shadow kinetic energies; the first subcycle fixes the balance's reference.
pub(crate) fn book_update(world: &mut World, k: &crate::fem::Kinetics) {
    world.energy.pending = k.work_left;
    world.energy.kinetic = k.kinetic;
    world.energy.kinetic_shadow = k.shadow;
    if world.steps == 0 {
        let e = &mut world.energy;
        e.initial_shadow = e.kinetic_shadow + e.strain + e.dissipated() - e.external;
    }
}

/// Right-hand trapezoid term ½Σ Δd·f_ext of the step that led to tⁿ.
fn work_right(world: &World, dt_prev: f64) -> f64 {
    world.fem.as_ref().map_or(0.0, |f| f.work_right(dt_prev))
        + live_dem(world).map_or(0.0, |d| d.work_right(dt_prev))
}

/// Σ ½ m v·(v + h a) = K + h P over the integrated degrees of freedom, with K = Σ½mv² and
/// P = Σ½ v·f: the shadow kinetic energy the next update would book for the current forces
/// (h = ½(Δt₋ + Δt₊)).
fn shadow_predict(world: &World, h: f64) -> f64 {
    let (k, p) = shadow_parts(world);
    k + h * p
}

/// Σ|f|²/m (+ Σ|τ|²/I) over the integrated degrees of freedom, for the step-change term of the
/// energy account.
fn force_norm(world: &World) -> f64 {
    inverse_mass_norm2(world, true)
}

/// Σ|g|²/m over the integrated degrees of freedom (held components left out), with g the whole
/// force f_ext − f_int and the torques' Σ|τ|²/I (`all_forces`), or the external force alone
/// (the energy guard's in-flight term).
pub(super) fn inverse_mass_norm2(world: &World, all_forces: bool) -> f64 {
    let mut q = 0.0;
    if let Some(f) = &world.fem {
        for i in 0..f.x0.len() {
            let m = f.mass[i];
            if f.fixed[i] || m <= 0.0 {
                continue;
            }
            let mut g = if all_forces {
                f.f_ext[i] - f.f_int[i]
            } else {
                f.f_ext[i]
            };
            if let Some(hold) = f.fixed_dof.get(i) {
                for k in 0..3 {
                    if hold[k] {
                        g[k] = 0.0;
                    }
                }
            }
            q += g.norm_squared() / m;
        }
    }
    if let Some(d) = &world.dem {
        for i in 0..d.len() {
            let m = d.mass[i];
            if !d.active[i] || d.slave[i] || d.fixed[i] || m <= 0.0 {
                continue;
            }
            let mut g = if all_forces {
                d.f[i] + d.f_ext[i]
            } else {
                d.f_ext[i]
            };
            if let Some(hold) = d.fixed_dof.get(i) {
                for k in (0..3).filter(|&k| hold[k]) {
                    g[k] = 0.0;
                }
            }
            q += g.norm_squared() / m;
            if !all_forces {
                continue;
            }
            if d.rotation && !d.rot_fixed[i] && d.inertia[i] > 0.0 {
                q += d.t[i].norm_squared() / d.inertia[i];
            }
        }
    }
    q
}

/// (K, P) of [`shadow_predict`].
fn shadow_parts(world: &World) -> (f64, f64) {
    let (mut k, mut p) = (0.0, 0.0);
    if let Some(f) = &world.fem {
        for i in 0..f.x0.len() {
            let m = f.mass[i];
            if f.fixed[i] || m <= 0.0 {
                continue;
            }
            k += 0.5 * m * f.v[i].norm_squared();
            p += 0.5 * f.v[i].dot(&(f.f_ext[i] - f.f_int[i]));
        }
    }
    if let Some(d) = &world.dem {
        for i in 0..d.len() {
            let m = d.mass[i];
            if !d.active[i] || d.slave[i] || d.fixed[i] || m <= 0.0 {
                continue;
            }
            k += 0.5 * m * d.v[i].norm_squared();
            p += 0.5 * d.v[i].dot(&(d.f[i] + d.f_ext[i]));
            if d.rotation && !d.rot_fixed[i] && d.inertia[i] > 0.0 {
                k += 0.5 * d.inertia[i] * d.w[i].norm_squared();
                p += 0.5 * d.w[i].dot(&d.t[i]);
            }
        }
    }
    (k, p)
}
