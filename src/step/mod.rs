//! The stepper: advances a world over a communication step h in n = ⌈h/Δt_stable⌉ subcycles
//! of equal length (re-split if the stable step shrinks on the way). One subcycle
//! ([`Stepper::subcycle`]) runs these stages, in this order:
//!
//! 1. [`update_neighbours`]: DEM neighbour list, only with particles to step (rebuilt when
//!    the Verlet skin is used up);
//! 2. [`Stepper::apply_queued_conversions`]: the conversions the last subcycle's trigger
//!    queued ([`crate::coupling::conversion`]), with the energy jump measured around them
//!    ([`energy::ConversionJump`]); the step is cut if the new structure needs a smaller one;
//! 3. [`Stepper::evaluate`]: slaves take the FE motion, external forces ([`loads`]), FEM
//!    internal forces, DEM bonds, contacts and walls, bridge ties, particle–face contact;
//! 4. [`trigger_conversions`]: the intact adaptive elements at the switch ratio are queued;
//! 5. [`energy::book_forces`]: the energy account at tⁿ (trapezoidal work, stored and
//!    dissipated energies, the conversion jump, the step-change term);
//! 6. [`integrate`]: central-difference update (translation; rotation only where tangential
//!    forces act), then [`energy::book_update`];
//! 7. [`apply_breaks`]: the bonds this subcycle broke, applied at its end;
//! 8. [`guards::check`]: non-finite state, interpenetration or an energy balance beyond its
//!    bound stop the run; then the next stable step ([`timestep`]).
//!
//! The stepper holds only scratch (timers); all state is in [`World`].

pub mod energy;
pub mod energy_guard;
pub mod guards;
pub mod loads;
pub mod timestep;

pub use guards::MAX_OVERLAP_RATIO;

use crate::error::{Error, Result};
use crate::world::{Target, World};
use energy::ConversionJump;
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
    /// Bridge tie and slave forces, particle–face contact.
    pub coupling: Duration,
    /// Applying conversions (with the force evaluation of the old configuration).
    pub conversion: Duration,
    /// The parts of `conversion`: see [`ConversionTimers`].
    pub conversion_parts: ConversionTimers,
    /// Slaves, loads, trigger, energy, updates, guards.
    pub other: Duration,
}

/// Wall-clock time of the parts of the conversion stage.
#[derive(Clone, Debug, Default)]
pub struct ConversionTimers {
    /// Force evaluation of the old configuration (the energy jump).
    pub jump: Duration,
    /// The conversion itself: lazy creation, weights, masses, ties, momentum.
    pub convert: Duration,
    /// DEM neighbour list after the batch.
    pub neighbours: Duration,
    /// Coupled stable step (Lanczos).
    pub spectral: Duration,
    /// Particle–face contact faces.
    pub faces: Duration,
}

/// What one force evaluation gives the energy account.
#[derive(Default)]
pub(crate) struct Eval {
    /// Bulk viscosity work of the step (J).
    pub visc: f64,
    /// Stored energy: elements, bonds, contacts, ties (J).
    pub strain: f64,
    /// Dissipated by contact and bond damping (J).
    pub damping: f64,
    /// Dissipated by friction (J).
    pub friction: f64,
    /// Bonds broken by this evaluation: (bond, mode), applied at the end of the subcycle.
    pub breaks: Vec<(usize, u8)>,
}

/// The DEM part when it has a particle to step: an adaptive body's dormant packing costs
/// nothing per subcycle until its first element converts (its particles, bonds and grid are
/// not visited; they would contribute exact zeros).
fn live_dem(world: &World) -> Option<&crate::dem::Dem> {
    world.dem.as_ref().filter(|d| d.active.iter().any(|&a| a))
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
    energy::book_initial(world);
    world.refresh_spectral();
    world.dt_next = world.step_size();
}

/// The error of a conversion batch whose particles could not be created (the particle limit,
/// or memory that could not be reserved); the batch was not applied.
pub fn growth_error(world: &World) -> Result<()> {
    match world
        .coupling
        .as_ref()
        .and_then(|c| c.lattice.error.as_ref())
    {
        Some((key, msg)) => Err(crate::error::Error::scene(
            &world.coupling.as_ref().expect("coupled").lattice.scene,
            key,
            format!("at t = {:.6e} s: {msg}", world.time),
        )),
        None => Ok(()),
    }
}

/// Applies the queued conversions of `world` to its FEM and DEM parts
/// ([`crate::coupling::conversion::convert`]); the stepper does it at the start of the
/// subcycle after the trigger, and the scene builder for a body's initial discrete region.
/// Returns the number of elements converted. Rebuilds the DEM neighbour list after a batch.
pub fn apply_conversions(world: &mut World) -> usize {
    let queued = world.coupling.as_ref().is_some_and(|c| !c.queue.is_empty());
    let n = convert_queued(world);
    if queued {
        if let Some(d) = &mut world.dem {
            d.rebuild();
        }
    }
    n
}

/// The conversion itself, without the neighbour-list rebuild (the stepper does that once).
fn convert_queued(world: &mut World) -> usize {
    let time = world.time;
    let (Some(cpl), Some(fem), Some(dem)) = (
        world.coupling.as_mut(),
        world.fem.as_mut(),
        world.dem.as_mut(),
    ) else {
        return 0;
    };
    let n = crate::coupling::conversion::convert(cpl, fem, dem, time);
    crate::scene::build::resolve_pending_faces(world);
    n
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
            if dt_s.is_nan() || dt_s <= 0.0 {
                return Err(Error::Unstable {
                    time: world.time,
                    entity: "solver".into(),
                    quantity: format!("stable step is {dt_s}"),
                });
            }
            let k = (rem / dt_s * (1.0 - 1e-12)).ceil().max(1.0);
            let dt = rem / k;
            let taken = self.subcycle(world, dt)?;
            n += 1;
            if k == 1.0 && taken == dt {
                world.time = t_end;
            }
        }
        world.last_substeps = n;
        Ok(())
    }

    /// One central-difference subcycle of length `dt`, or shorter when a conversion applied at
    /// its start lowers the stable step: returns the step taken.
    pub fn subcycle(&mut self, world: &mut World, dt: f64) -> Result<f64> {
        let dt_prev = world.dt_prev;
        let t0 = Instant::now();
        update_neighbours(world);
        self.timers.neighbours += t0.elapsed();
        let (dt, jump) = self.apply_queued_conversions(world, dt);
        growth_error(world)?;
        let ev = self.evaluate(world, dt);
        let t4 = Instant::now();
        trigger_conversions(world);
        energy::book_forces(world, &ev, jump.as_ref(), dt_prev, dt);
        integrate(world, dt_prev, dt);
        apply_breaks(world, &ev.breaks, dt);
        world.time += dt;
        world.steps += 1;
        world.dt_prev = dt;
        let r = guards::check(world);
        world.dt_next = world.step_size();
        self.timers.other += t4.elapsed();
        r.map(|_| dt)
    }

    /// Conversions queued by the last subcycle. Their energy jump is measured in the metric of
    /// the balance: Σ½m v·(v + Δt a) + stored, with the forces of the old and of the new
    /// configuration at the same state (the contact history is restored in between). Returns
    /// the step to take (cut if the woken particles, ties and new contacts need a smaller one)
    /// and the old configuration's energy terms, or `dt` and `None` when nothing is queued.
    fn apply_queued_conversions(
        &mut self,
        world: &mut World,
        dt: f64,
    ) -> (f64, Option<ConversionJump>) {
        if world.coupling.as_ref().is_none_or(|c| c.queue.is_empty()) {
            return (dt, None);
        }
        let t5 = Instant::now();
        let saved = world
            .dem
            .as_ref()
            .map(|d| (d.bonds.clone(), d.pairs.clone(), d.walls.clone()));
        let saved_contact = world.contact.clone();
        let stages = self.timers.clone();
        let old = self.evaluate(world, dt);
        // The old configuration's forces count as conversion, not as their stages.
        self.timers = Timers {
            conversion_parts: stages.conversion_parts,
            ..stages
        };
        let jump = ConversionJump::measure(world, &old, world.dt_prev);
        if let (Some(d), Some((b, p, w))) = (world.dem.as_mut(), saved) {
            d.bonds = b;
            d.pairs = p;
            d.walls = w;
        }
        world.contact = saved_contact;
        let t6 = Instant::now();
        convert_queued(world);
        retarget_monitors(world);
        let t7 = Instant::now();
        if let Some(d) = &mut world.dem {
            d.maybe_rebuild(true);
        }
        let t8 = Instant::now();
        world.refresh_spectral_batch();
        let t9 = Instant::now();
        if let (Some(c), Some(f)) = (&mut world.contact, &world.fem) {
            c.rebuild_faces(f);
        }
        let dt = dt.min(world.step_size());
        let parts = &mut self.timers.conversion_parts;
        parts.jump += t6 - t5;
        parts.convert += t7 - t6;
        parts.neighbours += t8 - t7;
        parts.spectral += t9 - t8;
        parts.faces += t9.elapsed();
        self.timers.conversion += t5.elapsed();
        (dt, Some(jump))
    }

    /// Slaves, external and internal forces of the current state (FEM, DEM, bridge ties,
    /// particle–face contact).
    fn evaluate(&mut self, world: &mut World, dt: f64) -> Eval {
        let par = world.settings.parallel;
        let dt_prev = world.dt_prev;
        let t1 = Instant::now();
        let live = live_dem(world).is_some();
        if let (Some(c), Some(f), Some(d), true) =
            (&world.coupling, &world.fem, &mut world.dem, live)
        {
            c.prepare(f, d);
        }
        loads::external_forces(world, dt);
        let t2 = Instant::now();
        self.timers.other += t2 - t1;
        let mut ev = Eval::default();
        if let Some(f) = &mut world.fem {
            ev.visc = f.internal_forces(par);
            ev.strain += f.strain_energy();
        }
        let t3 = Instant::now();
        self.timers.fem += t3 - t2;
        if let (Some(d), true) = (&mut world.dem, live) {
            let r = d.forces(dt_prev, par);
            ev.strain += r.stored;
            ev.damping += r.damping;
            ev.friction += r.friction;
            ev.breaks = r.breaks;
        }
        let t4 = Instant::now();
        self.timers.dem += t4 - t3;
        if let (Some(c), Some(f), Some(d), true) =
            (&world.coupling, &mut world.fem, &mut world.dem, live)
        {
            ev.strain += c.forces(f, d);
        }
        if let (Some(c), Some(f), Some(d), true) =
            (&mut world.contact, &mut world.fem, &mut world.dem, live)
        {
            c.maybe_rebuild(f, d);
            let (s, dd, fr) = c.forces(f, d, dt_prev);
            ev.strain += s;
            ev.damping += dd;
            ev.friction += fr;
        }
        self.timers.coupling += t4.elapsed();
        ev
    }
}

/// Rebuilds the DEM neighbour list when the Verlet skin is used up (only with particles to
/// step).
fn update_neighbours(world: &mut World) {
    if live_dem(world).is_some() {
        if let Some(d) = &mut world.dem {
            d.maybe_rebuild(false);
        }
    }
}

/// Queues the intact adaptive elements whose centroid stress reached the switch ratio of the
/// trigger criterion;
/// the next subcycle converts them.
fn trigger_conversions(world: &mut World) {
    if let (Some(c), Some(f)) = (&mut world.coupling, &world.fem) {
        let (ratio, trig) = (world.settings.switch_ratio, &world.settings.trigger);
        // The force pass just bounded the stresses: an element pass that cannot fire is skipped.
        if crate::coupling::Coupling::nothing_can_trigger(f, ratio, trig) {
            c.queue.clear();
        } else {
            c.trigger(f, &world.tresca_strength, ratio, trig);
        }
    }
}

/// Central-difference update of nodes and (with particles to step) particles from tⁿ to
/// tⁿ⁺¹, then the kinetic terms of the energy account.
fn integrate(world: &mut World, dt_prev: f64, dt: f64) {
    let mut k = crate::fem::Kinetics::default();
    if let Some(f) = &mut world.fem {
        k += f.update(dt_prev, dt);
    }
    if live_dem(world).is_some() {
        if let Some(d) = &mut world.dem {
            k += d.update(dt_prev, dt);
        }
    }
    energy::book_update(world, &k);
}

/// Queued structural changes: the bonds broken by this subcycle's forces, their released
/// energy booked with the next account (`Energy::bonds_pending`).
fn apply_breaks(world: &mut World, breaks: &[(usize, u8)], dt: f64) {
    if !breaks.is_empty() {
        if let Some(d) = &mut world.dem {
            world.energy.bonds_pending += d.apply_breaks(breaks, dt);
        }
    }
}

/// Points every monitor whose node lost its last active element (converted to particles)
/// at the nearest active particle, so the output keeps following the material: a node
/// without elements is no longer integrated and its displacement would freeze. Woken
/// particles take x from the element's displacement field and keep their packing position
/// as reference, so the followed displacement carries on continuously.
fn retarget_monitors(world: &mut World) {
    let (Some(f), Some(d)) = (&world.fem, &world.dem) else {
        return;
    };
    let npe = f.npe();
    for m in &mut world.monitors {
        let Target::Node(i) = m.target else {
            continue;
        };
        let held = f
            .elems
            .iter()
            .any(|e| e.active && e.nodes[..npe].contains(&(i as u32)));
        if held {
            continue;
        }
        let p = f.x0[i] + f.u[i];
        let best = (0..d.len())
            .filter(|&j| d.active[j])
            .map(|j| (j, (d.x[j] - p).norm_squared()))
            .min_by(|a, b| a.1.total_cmp(&b.1));
        if let Some((j, _)) = best {
            m.target = Target::Particle(j);
        }
    }
}
