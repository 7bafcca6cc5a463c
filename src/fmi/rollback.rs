//! The rollback copy of `fmi3DoStep`: the world as it was at the communication point, kept so
//! that a tripped guard can answer fmi3Discard with the state before the call.
//!
//! `#[derive(Clone)]` does not forward `clone_from` to the fields, so `backup.clone_from(&w)`
//! would allocate every vector afresh at every step. [`copy`] copies field by field with
//! `Vec::clone_from`, which reuses the buffers of the previous copy (no allocation once the
//! sizes have settled) for the world, its mesh and its particles, which hold nearly all of
//! the state. The destructuring is exhaustive: a field added to `World`, `Fem` or `Dem`
//! fails to compile here until it is copied, so the copy cannot silently miss one.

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

/// Copies every field of `s` into `d` (exhaustive: a new field does not compile).
macro_rules! copy_fields {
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
            out,
            v_now,
            rebuilds,
        }
    );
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
