//! The stable step: the smallest of the rigorous bounds of the parts (FEM elements, DEM pairs
//! with rotation, penalty ties, particle–face contacts), or, once an adaptive world couples an
//! active DEM part to a mesh, 2/ω_max from the Lanczos estimate of the coupled structure
//! (refreshed after every conversion batch) plus the contacts' Gershgorin bounds
//! (docs/verification.md, CPL-DT). Stepping takes the safety factor times it, or a fixed step.

use crate::world::World;

/// Relative margin on the Lanczos estimate of ω_max² (the step is 1.5 % below 2/ω).
pub const SPECTRAL_MARGIN: f64 = 0.03;

/// Most Lanczos steps per estimate (it stops earlier once the top Ritz value settles).
pub const SPECTRAL_ITERATIONS: usize = 80;

/// Most conversion batches between two full estimates of the coupled stable step. 1: a full
/// (warm) estimate after every batch. The local refresh (16 here) missed a stiffening mode on
/// STB-6's plate once the packings were centred on their bodies: its step was 2.7 % above a
/// fresh full estimate (5.5 % on ω², beyond `SPECTRAL_MARGIN`), so it is off until it is
/// understood; `refresh_spectral_batch` keeps the code path.
pub const SPECTRAL_FULL_EVERY: u32 = 1;

impl World {
    /// Stable step of the current state before the safety factor (s).
    pub fn stable_dt_raw(&self) -> f64 {
        if let (Some(w2), Some(d)) = (self.spectral_omega2, &self.dem) {
            // ω_max² ≤ ω²(structure, Lanczos) + ω²(contacts, Gershgorin) + ω²(particle–face
            // contacts) (Weyl), reduced for damping and bulk viscosity.
            let mut w2 = w2 + d.contact_w2;
            if let Some(c) = &self.contact {
                if c.dt_stable.is_finite() {
                    w2 += (2.0 / c.dt_stable).powi(2);
                }
            }
            let visc = self.fem.as_ref().map_or(1.0, |f| f.viscous_step_factor());
            return 2.0 / w2.sqrt() * d.damp_factor * visc;
        }
        let mut dt = f64::INFINITY;
        if let Some(f) = &self.fem {
            dt = dt.min(f.stable_dt());
        }
        if let Some(d) = &self.dem {
            dt = dt.min(d.dt_stable);
        }
        if let Some(c) = &self.coupling {
            dt = dt.min(c.dt_ties);
        }
        if let Some(c) = &self.contact {
            dt = dt.min(c.dt_stable);
        }
        dt
    }

    /// Recomputes [`World::spectral_omega2`] for the current structure (after a conversion
    /// batch, and when stepping starts): Lanczos on the coupled operator of the FEM elements,
    /// intact bonds, ties and slaves, whose top Ritz value approaches ω_max² from below; the
    /// margin `SPECTRAL_MARGIN` covers what it has not converged (CPL-DT measures it).
    pub fn refresh_spectral(&mut self) {
        if let Some(c) = &mut self.coupling {
            c.spectral_age = 0;
        }
        self.spectral_omega2 = match (&self.fem, &self.dem, &self.coupling) {
            (Some(f), Some(d), Some(c)) if d.active.iter().any(|&a| a) => Some(
                crate::coupling::spectral::omega2_max(
                    f,
                    d,
                    Some(c),
                    SPECTRAL_ITERATIONS,
                    &mut self.spectral_mode,
                ) * (1.0 + SPECTRAL_MARGIN),
            ),
            _ => None,
        };
    }

    /// The coupled stable step after a conversion batch: the last estimate combined with a
    /// local one over the batch's region ([`crate::coupling::spectral::omega2_local`], the
    /// batch's changed elements with `REGION_RINGS` rings of buffer, the rest held), which
    /// finds a stiffer mode the batch made; the structure elsewhere is what it was. A full
    /// (warm) estimate when the local one exceeds the last, every `SPECTRAL_FULL_EVERY`
    /// batches (a batch can only soften what the last estimate saw: the full one lets the step
    /// grow again), and when there is no last estimate.
    pub fn refresh_spectral_batch(&mut self) {
        let region = self.coupling.as_mut().and_then(|c| c.region.take());
        if let (Some(w2), Some(region), Some(f), Some(d), Some(c)) = (
            self.spectral_omega2,
            region,
            &self.fem,
            &self.dem,
            &mut self.coupling,
        ) {
            if c.spectral_age + 1 < SPECTRAL_FULL_EVERY {
                let local =
                    crate::coupling::spectral::omega2_local(f, d, c, &region, SPECTRAL_ITERATIONS)
                        * (1.0 + SPECTRAL_MARGIN);
                if local <= w2 {
                    c.spectral_age += 1;
                    return;
                }
            }
        }
        self.refresh_spectral();
    }

    /// The step the solver takes: the fixed one, or the safety factor times the stable step.
    pub fn step_size(&self) -> f64 {
        match self.settings.dt_fixed {
            Some(dt) => dt,
            None => self.settings.dt_safety * self.stable_dt_raw(),
        }
    }
}
