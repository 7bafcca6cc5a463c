//! The rollback of `fmi3DoStep`: a tripped guard (or a failed call inside the intermediate
//! update callback) answers fmi3Discard (fmi3Error) with the world as it was at the start of
//! the step.
//!
//! Copying the whole world at every communication point cost 0.2 of a subcycle of a bonded
//! lattice per step (docs/performance.md), the whole FMU overhead at one subcycle per step.
//! [`Rollback`] takes a checkpoint (a copy of the world) only when
//! [`CHECKPOINT_SUBCYCLES`] subcycles have passed since the last one, and journals the steps
//! taken since (step size, inputs, and the inputs of every intermediate update). Rolling back
//! is copying the checkpoint back and replaying the journal: the solver is deterministic (the
//! same world and inputs give the same bits, tests/fmu.rs
//! `restoring_a_state_and_repeating_steps_is_bit_equal`), so the replay reaches the state at
//! the start of the failed step bit for bit. A Discard is rare; the replay costs at most
//! `CHECKPOINT_SUBCYCLES` subcycles plus the steps' bookkeeping.
//!
//! `#[derive(Clone)]` does not forward `clone_from` to the fields, so `backup.clone_from(&w)`
//! would allocate every vector afresh at every step. [`copy`] copies field by field with
//! `Vec::clone_from`, which reuses the buffers of the previous copy (no allocation once the
//! sizes have settled) for the world, its mesh and its particles, which hold nearly all of
//! the state. The destructuring is exhaustive: a field added to `World`, `Fem` or `Dem`
//! fails to compile here until it is copied (or listed as scratch), so the copy cannot
//! silently miss one. The DEM force pass's scratch (`out`, `v_now`: written in full by every
//! force pass before they are read, see `Dem::forces`) is not copied.

use crate::dem::Dem;
use crate::fem::Fem;
use crate::world::World;

/// `dst` becomes a copy of `src`, reusing `dst`'s buffers.
pub fn copy(dst: &mut World, src: &World) {
    let World {
        dim,
        thickness,
        time,
        steps,
        last_substeps,
        dt_prev,
        dt_next,
        fem,
        dem,
        coupling,
        spectral_omega2,
        spectral_mode,
        contact,
        zones,
        monitors,
        gravity,
        settings,
        energy,
        tresca_strength,
    } = src;
    dst.dim = *dim;
    dst.thickness = *thickness;
    dst.time = *time;
    dst.steps = *steps;
    dst.last_substeps = *last_substeps;
    dst.dt_prev = *dt_prev;
    dst.dt_next = *dt_next;
    match (&mut dst.fem, fem) {
        (Some(d), Some(s)) => copy_fem(d, s),
        (d, s) => d.clone_from(s),
    }
    match (&mut dst.dem, dem) {
        (Some(d), Some(s)) => copy_dem(d, s),
        (d, s) => d.clone_from(s),
    }
    dst.coupling.clone_from(coupling);
    dst.spectral_omega2 = *spectral_omega2;
    dst.spectral_mode.clone_from(spectral_mode);
    dst.contact.clone_from(contact);
    dst.zones.clone_from(zones);
    dst.monitors.clone_from(monitors);
    dst.gravity = *gravity;
    dst.settings.clone_from(settings);
    dst.energy.clone_from(energy);
    dst.tresca_strength.clone_from(tresca_strength);
}

/// Copies every field of `s` into `d` but the scratch ones listed after `;` (exhaustive: a
/// new field does not compile).
macro_rules! copy_fields {
    ($d:ident, $s:ident, $ty:ident { $($f:ident),* $(,)? ; $($skip:ident),* $(,)? }) => {{
        let $ty { $($f,)* $($skip: _,)* } = $s;
        $( $d.$f.clone_from($f); )*
    }};
    ($d:ident, $s:ident, $ty:ident { $($f:ident),* $(,)? }) => {{
        let $ty { $($f),* } = $s;
        $( $d.$f.clone_from($f); )*
    }};
}

fn copy_fem(d: &mut Fem, s: &Fem) {
    copy_fields!(
        d,
        s,
        Fem {
            dim,
            x0,
            u,
            v,
            f_int,
            f_ext,
            mass,
            fixed,
            fixed_dof,
            elems,
            state,
            materials,
            viscosity,
            gather,
            trigger_inv,
            trigger_peak,
        }
    );
}

fn copy_dem(d: &mut Dem, s: &Dem) {
    copy_fields!(
        d,
        s,
        Dem {
            dim,
            x,
            x_ref,
            v,
            w,
            f_ext,
            f,
            t,
            radius,
            mass,
            inertia,
            kn,
            ks,
            material,
            body,
            fixed,
            rot_fixed,
            fixed_dof,
            slave,
            tie_row,
            broken_since,
            active,
            materials,
            contact_gamma,
            bonds,
            bond_stats,
            pairs,
            walls,
            skin,
            period,
            origin,
            dashpot,
            x_build,
            rotation,
            dt_stable,
            contact_w2,
            damp_factor,
            gather,
            rebuilds;
            // Scratch of the force pass, rewritten before it is read (`Dem::forces`).
            out,
            v_now,
        }
    );
}

/// A checkpoint is taken at the start of a step once this many subcycles have passed since
/// the last one: its copy then costs at most 1/16 of a copy per subcycle, and a rollback
/// replays fewer than 16 subcycles plus the last step's.
pub const CHECKPOINT_SUBCYCLES: u64 = 16;

/// A checkpoint is also taken after this many journalled steps, so that steps without a
/// subcycle (an early return at the first callback, a step below the time resolution) cannot
/// grow the journal without bound.
pub const CHECKPOINT_STEPS: usize = 64;

/// One journalled step: what the importer gave it.
#[derive(Default)]
struct Journalled {
    h: f64,
    /// The inputs applied at the start of the step.
    inputs: Vec<f64>,
    /// Whether an intermediate update callback was called before every subcycle.
    callback: bool,
    /// The inputs applied after each callback call, `inputs.len()` values per call.
    updates: Vec<f64>,
    /// The callback call after which the step returned early, if it did.
    stop_at: Option<u64>,
    /// The time reached and the subcycles taken (the replay must repeat them).
    reached: f64,
    substeps: u64,
}

/// The checkpoint and the journal of the steps since (see the module documentation).
#[derive(Default)]
pub struct Rollback {
    checkpoint: Option<World>,
    /// The checkpoint and the journal describe the world's past (false after a load, a
    /// restored FMU state, or a failed replay).
    valid: bool,
    /// Journalled steps, `journal[..len]` in use (the rest keeps its buffers).
    journal: Vec<Journalled>,
    len: usize,
    /// Subcycles taken since the checkpoint.
    subcycles: u64,
}

impl Rollback {
    /// Forgets the checkpoint's meaning (its buffers stay for the next one): the world was
    /// replaced.
    pub fn invalidate(&mut self) {
        self.valid = false;
        self.len = 0;
        self.subcycles = 0;
    }

    /// At the start of a step, before its inputs are applied: takes a checkpoint of `world`
    /// when none is valid, [`CHECKPOINT_SUBCYCLES`] have passed or [`CHECKPOINT_STEPS`] steps
    /// are journalled, then opens the step's
    /// journal entry (step `h`, the `inputs` it applies, `callback` if the importer gave an
    /// intermediate update callback).
    pub fn begin(&mut self, world: &World, h: f64, inputs: &[f64], callback: bool) {
        if !self.valid || self.subcycles >= CHECKPOINT_SUBCYCLES || self.len >= CHECKPOINT_STEPS {
            match &mut self.checkpoint {
                Some(c) => copy(c, world),
                None => self.checkpoint = Some(world.clone()),
            }
            self.valid = true;
            self.len = 0;
            self.subcycles = 0;
        }
        if self.len == self.journal.len() {
            self.journal.push(Journalled::default());
        }
        let e = &mut self.journal[self.len];
        e.h = h;
        e.inputs.clear();
        e.inputs.extend_from_slice(inputs);
        e.callback = callback;
        e.updates.clear();
        e.stop_at = None;
    }

    /// Records the inputs applied after an intermediate update callback call.
    pub fn update(&mut self, inputs: &[f64]) {
        if let Some(e) = self.journal.get_mut(self.len) {
            e.updates.extend_from_slice(inputs);
        }
    }

    /// The step succeeded and left `world`; `stop_at` is the callback call after which it
    /// returned early, if it did.
    pub fn commit(&mut self, world: &World, stop_at: Option<u64>) {
        if let Some(e) = self.journal.get_mut(self.len) {
            e.stop_at = stop_at;
            e.reached = world.time;
            e.substeps = world.last_substeps;
            self.len += 1;
            self.subcycles += world.last_substeps;
        }
    }

    /// The step failed: `world` becomes the world at the start of the step (as it was before
    /// the call: the inputs the importer set stay set, and are applied by the next step), by
    /// copying the checkpoint back and replaying the journal with `stepper`; `apply` sets
    /// the inputs on a world. An error (no valid checkpoint, or a replay that did not repeat
    /// the journalled run) leaves the rollback invalid and the world unusable.
    pub fn restore(
        &mut self,
        world: &mut World,
        stepper: &mut crate::step::Stepper,
        mut apply: impl FnMut(&mut World, &[f64]) -> Result<(), String>,
    ) -> Result<(), String> {
        let (Some(c), true) = (&self.checkpoint, self.valid) else {
            return Err("no rollback checkpoint".into());
        };
        copy(world, c);
        self.valid = false;
        for e in &self.journal[..self.len] {
            apply(world, &e.inputs)?;
            let n = e.inputs.len();
            let mut calls = 0u64;
            let mut failed = None;
            let r = stepper.advance_with(world, e.h, |w, _| {
                if !e.callback {
                    return true;
                }
                calls += 1;
                let k = (calls - 1) as usize * n;
                if n > 0 {
                    let Some(u) = e.updates.get(k..k + n) else {
                        failed = Some("the replay took more subcycles than the run".to_string());
                        return false;
                    };
                    if let Err(m) = apply(w, u) {
                        failed = Some(m);
                        return false;
                    }
                }
                e.stop_at != Some(calls)
            });
            if let Some(m) = failed {
                return Err(format!("rollback replay: {m}"));
            }
            r.map_err(|err| format!("rollback replay: {err}"))?;
            if world.time.to_bits() != e.reached.to_bits() || world.last_substeps != e.substeps {
                return Err(format!(
                    "rollback replay: reached t = {} s in {} subcycles, the run reached {} s in {}",
                    world.time, world.last_substeps, e.reached, e.substeps
                ));
            }
        }
        self.valid = true;
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The copy equals a clone: same serialized bytes (every serialized field, bit for bit).
    #[test]
    fn the_copy_is_a_clone() {
        let text = std::fs::read_to_string(concat!(
            env!("CARGO_MANIFEST_DIR"),
            "/examples/scenes/wall.toml"
        ))
        .unwrap();
        let path = std::path::Path::new(concat!(
            env!("CARGO_MANIFEST_DIR"),
            "/examples/scenes/wall.toml"
        ));
        let scene = crate::scene::Scene::parse(&text, path).unwrap();
        let (mut w, _) = crate::scene::build::build(&scene).unwrap();
        let (mut other, _) = crate::scene::build::build(&scene).unwrap();
        w.set_pressure("cavity", 1e6).ok();
        crate::Stepper::new().advance(&mut w, 2e-5).unwrap();
        copy(&mut other, &w);
        let bytes = |x: &World| bincode::serialize(x).unwrap();
        assert_eq!(bytes(&other), bytes(&w));
    }
}
