//! The energy guards of a subcycle (docs/design.md "Guards", docs/verification.md §7 STB-1): stop a run
//! whose energy grows beyond what its loads put in, or whose energy balance drifts beyond
//! `solver.energy_guard`.
//!
//! Both compare the state with the input *so far*, so they must allow for the work the loads
//! are doing right now and the trapezoidal account has not booked yet. At tⁿ the state's
//! kinetic energy is ½m|vⁿ|² with vⁿ = v^{n−½} + ½Δt fⁿ/m: it holds the half-step kick of the
//! current force, (Δt²/8)|fⁿ|²/m, while the work of that kick is booked only once the step
//! is done. Under a load that has just arrived this un-booked energy is the whole state (the
//! input so far is zero or one step's worth), whatever the step count, the arrival time or the
//! shape of the history. The guards therefore bound the state by the input plus the
//! in-flight energy of the **external** forces, E_f = (Δt²/4) Σ|f_extⁿ|²/m (twice the kick's
//! share, since |f|² ≤ 2|f_ext|² + 2|f_int|² and the internal part is the O((ωΔt)²) ripple the
//! factor 2 on the input already covers). E_f is fixed by the load, not by the state: an
//! instability, which grows the internal forces and velocities exponentially under the same
//! load, still trips the guards within a few steps. It vanishes once the load is gone.
//!
//! The balance error (relative to max(W_ext + E0, W_int, W_kin)) is checked once that scale
//! exceeds E_f / `energy_guard`: while the state is mostly in-flight energy its relative
//! error measures the half-step lag of the account, not an error of the run.

use crate::error::{Error, Result};
use crate::world::World;

/// In-flight energy of the external forces at tⁿ (J): (Δt²/4) Σ|f_extⁿ|²/m over the free
/// degrees of freedom, Δt the step that led to tⁿ.
pub fn in_flight(world: &World) -> f64 {
    let dt = world.dt_prev;
    0.25 * dt * dt * super::energy::inverse_mass_norm2(world, false)
}

/// The energy guards at the end of a subcycle: Err(Unstable) when the physical energy exceeds
/// twice the input plus the in-flight energy, or the balance error exceeds the guard.
pub fn check(world: &World) -> Result<()> {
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
    let guard = world.settings.energy_guard;
    if !guard.is_finite() {
        return Ok(());
    }
    let flight = in_flight(world);
    // The balance's shadow kinetic energy is indefinite beyond ωΔt = 2, so a linear blow-up
    // keeps it balanced: also bound the physical energy. Its averaged-velocity ripple is at
    // most (ωΔt)²/4 ≤ 0.81 of the content at the cut-off (dt_safety 0.9), so 2× the largest
    // input so far (plus the in-flight energy, see above) never trips a stable run and
    // catches an exponential growth within a few steps. (Not the current input: under a step
    // load the work flows back out each period, and the bar's dispersive ringing then
    // outlasts it.)
    let input = e.input_peak.max((e.external + e.initial).abs());
    let physical = e.kinetic + e.strain.abs() + e.dissipated();
    let bound = 2.0 * input + flight;
    // Nothing booked as input yet (before a load arrives, or a state set by hand without
    // `prime`, whose initial energy is not on the account): nothing to compare with.
    if input > world.settings.energy_floor && physical > bound {
        return Err(Error::Unstable {
            time: world.time,
            entity: "energy".into(),
            quantity: format!(
                "kinetic + stored + dissipated energy {physical:.4e} J exceeds twice the input {input:.4e} J plus the external forces' in-flight energy {flight:.4e} J: the state is growing"
            ),
        });
    }
    if scale > world.settings.energy_floor && guard * scale > flight && err.abs() > guard {
        return Err(Error::Unstable {
            time: world.time,
            entity: "energy".into(),
            quantity: format!(
                "energy balance error {err:.3e} beyond the bound {guard:.3e} (kinetic {:.4e} J, stored {:.4e} J, dissipated {:.4e} J, input {:.4e} J)",
                e.kinetic,
                e.strain,
                e.dissipated(),
                e.external + e.initial
            ),
        });
    }
    Ok(())
}
