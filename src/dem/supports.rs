//! Supports carried to particles woken in a supported element (issue 14.3 / 18.3).
//!
//! Supports hold mesh nodes: every component (`Fem::fixed`) or some (`Fem::fixed_dof`: a
//! roller, a symmetry plane). When an element converts, its particles replace its nodes; a
//! particle that lies on a supported face of the element takes the support of that face:
//! - the components every node of the face holds (a node in `fixed` holds them all);
//! - all of them (translation and rotation): the particle becomes `fixed`, as before;
//! - some of them: a per-particle mask (`Dem::fixed_dof`), applied where the velocities are
//!   updated ([`Dem::update`]); the rotation stays free, as a roller's.
//!
//! "On the face": the centre at most 1.5 r from the face plane, measured in the reference
//! configuration (N_k / |∇N_k|, the distance to the face opposite node k). The packing keeps
//! centres about r inside the boundary (jittered), so 1.5 r takes the boundary layer of
//! particles and not the next one (centres ≈ 3 r in); it is the rule of the supports of DEM
//! bodies in `scene::build`.

use super::Dem;
use crate::fem::Fem;

/// What a woken particle takes from the supports of its element.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum WokenSupport {
    /// Not on a supported face.
    None,
    /// Held in every component of the scene's dimension (and its rotation locked).
    All,
    /// Held in these translation components only.
    Components([bool; 3]),
}

/// The support a particle of element `e` at shape values `n` (radius `r`) takes when it
/// wakes: the union over the element's faces within 1.5 r of it of the components held by
/// every node of the face.
pub fn support_of_woken(fem: &Fem, e: usize, n: &[f64; 4], r: f64) -> WokenSupport {
    let npe = fem.npe();
    let dim = fem.dim;
    let el = &fem.elems[e];
    let node_mask = |g: usize| -> [bool; 3] {
        if fem.fixed[g] {
            [true; 3]
        } else {
            fem.fixed_dof.get(g).copied().unwrap_or_default()
        }
    };
    let mut mask = [false; 3];
    for k in 0..npe {
        // Distance to the face opposite node k: N_k / |∇N_k|.
        let g = el.grad[k].norm();
        if !(g > 0.0 && n[k] / g <= 1.5 * r) {
            continue;
        }
        let mut face = [true; 3];
        for j in (0..npe).filter(|&j| j != k) {
            let m = node_mask(el.nodes[j] as usize);
            for c in 0..3 {
                face[c] &= m[c];
            }
        }
        // A face of fully held nodes (`Fem::fixed`): the particle is fixed, as it always was.
        if (0..npe)
            .filter(|&j| j != k)
            .all(|j| fem.fixed[el.nodes[j] as usize])
        {
            return WokenSupport::All;
        }
        for c in 0..3 {
            mask[c] |= face[c];
        }
    }
    if mask[..dim].iter().all(|&m| m) {
        WokenSupport::All
    } else if mask[..dim].iter().any(|&m| m) {
        let mut m = [false; 3];
        m[..dim].copy_from_slice(&mask[..dim]);
        WokenSupport::Components(m)
    } else {
        WokenSupport::None
    }
}

impl Dem {
    /// Applies a support to particle `i`: `All` fixes it (velocity and spin zeroed),
    /// `Components` holds those translation components.
    pub fn take_support(&mut self, i: usize, s: WokenSupport) {
        match s {
            WokenSupport::All => {
                self.fixed[i] = true;
                self.v[i] = nalgebra::Vector3::zeros();
                self.w[i] = nalgebra::Vector3::zeros();
            }
            WokenSupport::Components(mask) => self.hold_components(i, mask),
            WokenSupport::None => {}
        }
    }
}
