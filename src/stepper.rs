//! The stepper: advances a world over a communication step h in n = ⌈h/Δt_stable⌉ subcycles
//! of equal length (re-split if the stable step shrinks on the way), each running the stages in
//! this fixed order:
//!
//! 1. neighbour list (only with particles; rebuilt when the skin is used up),
//! 2. external forces (gravity, zone pressures as step averages),
//! 3. internal forces: FEM elements, DEM bonds and contacts, walls,
//! 4. energy account (trapezoidal work, stored and dissipated energies),
//! 5. central-difference update (translation; rotation only where tangential forces act),
//! 6. queued structural changes (broken bonds), applied at the end of the subcycle,
//! 7. guards: non-finite state or an energy balance beyond its bound stop the run.
//!
//! The stepper holds only scratch (timers); all state is in [`World`].

use crate::error::{Error, Result};
use crate::world::World;
use std::time::{Duration, Instant};

/// Wall-clock time spent per stage.
#[derive(Clone, Debug, Default)]
pub struct Timers {
    /// Neighbour search.
    pub neighbours: Duration,
    /// FEM internal forces.
    pub fem: Duration,
    /// DEM bond, contact and wall forces.
    pub dem: Duration,
    /// Bridge ties, slaves and the conversion trigger.
    pub coupling: Duration,
    /// Applying conversions.
    pub conversion: Duration,
    /// Loads, updates, energy, guards.
    pub other: Duration,
}

/// Advances worlds; holds only per-stage timers.
#[derive(Clone, Debug, Default)]
pub struct Stepper {
    /// Stage timers.
    pub timers: Timers,
}

/// Prepares a freshly built world: first neighbour list, first force evaluation (for the
/// element stable steps), initial kinetic and strain energy (both counted as input).
pub fn prime(world: &mut World) {
    let par = world.settings.parallel;
    if let Some(d) = &mut world.dem {
        d.update_rotation_flag();
        d.rebuild();
    }
    if let Some(f) = &mut world.fem {
        f.internal_forces(par);
    }
    let (mut e0, mut stored0) = (0.0, 0.0);
    if let Some(f) = &world.fem {
        e0 += f.kinetic_half();
        // An initial displacement field stores energy that is input like initial velocities.
        stored0 += f.strain_energy();
    }
    if let Some(d) = &world.dem {
        for i in 0..d.len() {
            if d.active[i] {
                e0 += 0.5 * d.mass[i] * d.v[i].norm_squared() + 0.5 * d.inertia[i] * d.w[i].norm_squared();
            }
        }
    }
    world.energy.initial = e0 + stored0;
    world.energy.kinetic = e0;
    world.energy.strain = stored0;
    world.dt_next = world.step_size();
}

impl Stepper {
    /// A stepper with zeroed timers.
    pub fn new() -> Self {
        Self::default()
    }

    /// Advances `world` by `h` seconds.
    pub fn advance(&mut self, world: &mut World, h: f64) -> Result<()> {
        self.advance_with(world, h, |_, _| true)
    }

    /// Advances `world` by `h`, calling `before(world, t)` ahead of every subcycle (inputs may
    /// be refreshed there); when it returns false the step ends early at that time.
    pub fn advance_with(
        &mut self,
        world: &mut World,
        h: f64,
        mut before: impl FnMut(&mut World, f64) -> bool,
    ) -> Result<()> {
        if !(h > 0.0 && h.is_finite()) {
            return Err(Error::Input {
                name: "step".into(),
                message: format!("the step size must be finite and > 0, got {h}"),
            });
        }
        let t_end = world.time + h;
        let mut n = 0u64;
        let eps = 1e-12 * h.max(world.time.abs());
        while t_end - world.time > eps {
            if !before(world, world.time) {
                break;
            }
            let rem = t_end - world.time;
            let dt_s = world.step_size();
            if !(dt_s > 0.0) {
                return Err(Error::Unstable {
                    time: world.time,
                    entity: "solver".into(),
                    quantity: format!("stable step is {dt_s}"),
                });
            }
            let k = (rem / dt_s * (1.0 - 1e-12)).ceil().max(1.0);
            let dt = rem / k;
            self.subcycle(world, dt)?;
            n += 1;
            if k == 1.0 {
                world.time = t_end;
            }
        }
        world.last_substeps = n;
        Ok(())
    }

    /// One central-difference subcycle of length `dt`.
    pub fn subcycle(&mut self, world: &mut World, dt: f64) -> Result<()> {
        let par = world.settings.parallel;
        let dt_prev = world.dt_prev;
        let t0 = Instant::now();
        if let Some(d) = &mut world.dem {
            d.maybe_rebuild(false);
        }
        let t1 = Instant::now();
        self.timers.neighbours += t1 - t0;
        if let (Some(c), Some(f), Some(d)) = (&world.coupling, &world.fem, &mut world.dem) {
            c.prepare(f, d);
        }
        world.external_forces(dt);
        let t2 = Instant::now();
        self.timers.other += t2 - t1;
        let mut visc = 0.0;
        let mut strain = 0.0;
        if let Some(f) = &mut world.fem {
            visc = f.internal_forces(par);
            strain += f.strain_energy();
        }
        let t3 = Instant::now();
        self.timers.fem += t3 - t2;
        let mut breaks = Vec::new();
        let (mut damp, mut fric) = (0.0, 0.0);
        if let Some(d) = &mut world.dem {
            let r = d.forces(dt_prev, par);
            strain += r.stored;
            damp += r.damping;
            fric += r.friction;
            breaks = r.breaks;
        }
        let t4 = Instant::now();
        self.timers.dem += t4 - t3;
        if let (Some(c), Some(f), Some(d)) = (&mut world.coupling, &mut world.fem, &mut world.dem) {
            strain += c.forces(f, d);
            c.trigger(f, &world.tresca_strength, world.settings.switch_ratio);
        }
        let t4b = Instant::now();
        self.timers.coupling += t4b - t4;
        let t4 = t4b;
        // Energy account at tⁿ.
        let e = &mut world.energy;
        let mut right = 0.0;
        if let Some(f) = &world.fem {
            right += f.work_right(dt_prev);
        }
        if let Some(d) = &world.dem {
            right += d.work_right(dt_prev);
        }
        e.external += e.pending + right;
        e.damping += visc + damp;
        e.friction += fric;
        e.strain = strain;
        // Update.
        let mut k = crate::fem::Kinetics::default();
        if let Some(f) = &mut world.fem {
            k += f.update(dt_prev, dt);
        }
        if let Some(d) = &mut world.dem {
            k += d.update(dt_prev, dt);
        }
        world.energy.pending = k.work_left;
        world.energy.kinetic = k.kinetic;
        world.energy.kinetic_shadow = k.shadow;
        if world.steps == 0 {
            let e = &mut world.energy;
            e.initial_shadow = e.kinetic_shadow + e.strain + e.dissipated() - e.external;
        }
        // Queued structural changes.
        if !breaks.is_empty() {
            if let Some(d) = &mut world.dem {
                world.energy.bonds += d.apply_breaks(&breaks);
            }
        }
        world.time += dt;
        world.steps += 1;
        world.dt_prev = dt;
        if world.coupling.as_ref().is_some_and(|c| !c.queue.is_empty()) {
            let t5 = Instant::now();
            crate::coupling::apply(world);
            self.timers.conversion += t5.elapsed();
        }
        let r = self.guards(world);
        world.dt_next = world.step_size();
        self.timers.other += t4.elapsed();
        r
    }

    fn guards(&self, world: &World) -> Result<()> {
        if let Some(f) = &world.fem {
            if let Some((i, what)) = f.non_finite() {
                return Err(Error::Unstable {
                    time: world.time,
                    entity: format!("node {i}"),
                    quantity: format!("non-finite {what}"),
                });
            }
        }
        if let Some(d) = &world.dem {
            if let Some((i, what)) = d.non_finite() {
                return Err(Error::Unstable {
                    time: world.time,
                    entity: format!("particle {i}"),
                    quantity: format!("non-finite {what}"),
                });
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
        if world.steps > 10 && scale > world.settings.energy_floor && err.abs() > world.settings.energy_guard {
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
}
