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

/// What one force evaluation gives the energy account.
#[derive(Default)]
struct Eval {
    visc: f64,
    strain: f64,
    damping: f64,
    friction: f64,
    breaks: Vec<(usize, u8)>,
}

/// Right-hand trapezoid term ½Σ Δd·f_ext of the step that led to tⁿ.
fn work_right(world: &World, dt_prev: f64) -> f64 {
    world.fem.as_ref().map_or(0.0, |f| f.work_right(dt_prev))
        + live_dem(world).map_or(0.0, |d| d.work_right(dt_prev))
}

/// The DEM part when it has a particle to step: an adaptive body's dormant packing costs
/// nothing per subcycle until its first element converts (its particles, bonds and grid are
/// not visited; they would contribute exact zeros).
fn live_dem(world: &World) -> Option<&crate::dem::Dem> {
    world.dem.as_ref().filter(|d| d.active.iter().any(|&a| a))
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
    let mut q = 0.0;
    if let Some(f) = &world.fem {
        for i in 0..f.x0.len() {
            let m = f.mass[i];
            if f.fixed[i] || m <= 0.0 {
                continue;
            }
            let mut g = f.f_ext[i] - f.f_int[i];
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
            q += (d.f[i] + d.f_ext[i]).norm_squared() / m;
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

/// Overlap ratio δ/(r_i + r_j) of two particles beyond which a step stops (VERIFICATION.md §7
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
    world.refresh_spectral();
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
        let mut dt = dt;
        let t0 = Instant::now();
        if live_dem(world).is_some() {
            if let Some(d) = &mut world.dem {
                d.maybe_rebuild(false);
            }
        }
        self.timers.neighbours += t0.elapsed();
        // Conversions queued by the last subcycle. Their energy jump is measured in the metric
        // of the balance: Σ½m v·(v + Δt a) + stored, with the forces of the old and of the new
        // configuration at the same state (the contact history is restored in between).
        let mut before: Option<(f64, f64, f64, f64, f64)> = None;
        if world.coupling.as_ref().is_some_and(|c| !c.queue.is_empty()) {
            let t5 = Instant::now();
            let saved = world
                .dem
                .as_ref()
                .map(|d| (d.bonds.clone(), d.pairs.clone(), d.walls.clone()));
            let saved_contact = world.contact.clone();
            let old = self.evaluate(world, dt);
            let right = work_right(world, dt_prev);
            let (k_old, p_old) = shadow_parts(world);
            if let (Some(d), Some((b, p, w))) = (world.dem.as_mut(), saved) {
                d.bonds = b;
                d.pairs = p;
                d.walls = w;
            }
            world.contact = saved_contact;
            crate::coupling::apply(world);
            world.retarget_monitors();
            if let Some(d) = &mut world.dem {
                d.maybe_rebuild(true);
            }
            world.refresh_spectral();
            if let (Some(c), Some(f)) = (&mut world.contact, &world.fem) {
                c.rebuild_faces(f);
            }
            // The woken particles, ties and new contacts may need a smaller step.
            dt = dt.min(world.step_size());
            before = Some((k_old, p_old, old.strain, right, old.visc));
            self.timers.conversion += t5.elapsed();
        }
        let half = 0.5 * (dt_prev + dt);
        let ev = self.evaluate(world, dt);
        let t4 = Instant::now();
        if let (Some(c), Some(f)) = (&mut world.coupling, &world.fem) {
            c.trigger(f, &world.tresca_strength, world.settings.switch_ratio);
        }
        // Energy account at tⁿ (the external work of the last step and the bulk viscosity work
        // belong to the configuration before a conversion).
        let (right, visc) = match before {
            Some((_, _, _, r, v)) => (r, v),
            None => (work_right(world, dt_prev), ev.visc),
        };
        if let Some((k_old, p_old, s_old, _, _)) = before {
            let e_old = k_old + half * p_old + s_old;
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
        e.strain = ev.strain;
        // Update.
        let mut k = crate::fem::Kinetics::default();
        if let Some(f) = &mut world.fem {
            k += f.update(dt_prev, dt);
        }
        if live_dem(world).is_some() {
            if let Some(d) = &mut world.dem {
                k += d.update(dt_prev, dt);
            }
        }
        world.energy.pending = k.work_left;
        world.energy.kinetic = k.kinetic;
        world.energy.kinetic_shadow = k.shadow;
        if world.steps == 0 {
            let e = &mut world.energy;
            e.initial_shadow = e.kinetic_shadow + e.strain + e.dissipated() - e.external;
        }
        // Queued structural changes.
        if !ev.breaks.is_empty() {
            if let Some(d) = &mut world.dem {
                world.energy.bonds += d.apply_breaks(&ev.breaks, dt);
            }
        }
        world.time += dt;
        world.steps += 1;
        world.dt_prev = dt;
        let r = self.guards(world);
        world.dt_next = world.step_size();
        self.timers.other += t4.elapsed();
        r.map(|_| dt)
    }

    /// Slaves, external and internal forces of the current state (FEM, DEM, bridge ties).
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
        world.external_forces(dt);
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
        crate::energy_guard::check(world)
    }
}
