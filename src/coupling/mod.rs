//! Adaptive DEM/FEM: the Tresca-triggered conversion of elements into bonded particles and the
//! bridging-domain overlap that couples the two (Oñate, Labra, Zárate & Rojek 2012; Xiao &
//! Belytschko 2004; Rojek & Oñate 2007). Built only for scenes with `adaptive` bodies.
//!
//! Every adaptive element owns the particles whose centres it holds (created by [`lazy`] when
//! the element is about to need them, not at build time), and has carriers for its mass: its own particles, or (when it holds none, as happens when
//! particles are as large as elements) the particle of its body nearest to its centroid. A
//! particle's mass is Σ over the elements it carries of α_c(e)·ρV_e/(carriers of e), so the
//! particles weigh exactly ∫ρα and, with the FEM masses ∫ρ(1 − α)N_J, the body's mass is
//! conserved to round-off by every conversion, whatever the ratio of particle to element size.
//! Linear momentum is made exact by a uniform velocity correction of the particles whose state
//! changed. In the subcycle (see [`crate::step`]):
//! - `prepare` (before the forces): slaves take the FE motion (rotation ½ curl v);
//! - `forces` (after the DEM forces): tie forces on particles and nodes, slave forces and
//!   torques to nodes;
//! - `trigger` (after the forces): an intact adaptive element whose centroid stress reaches
//!   `switch_ratio` × the strength of the `solver.trigger` criterion (Tresca σ₁ − σ₃ against
//!   σ_f by default; [`trigger`]) is queued;
//! - [`conversion::convert`] (at the start of the next subcycle, before its forces): the queued
//!   elements leave the FEM assembly; the nodal weight α is recomputed (1 on converted
//!   elements, falling by 1/`layers` per element layer); FEM stiffness is weighted by 1 − α at
//!   the centroid and the lumped masses are ∫ρ(1 − α)N_J; particles of the overlap wake with
//!   x, v interpolated from the element, mass α m_p, bonds weighted by α at the bond midpoint
//!   (the nodal α interpolated there), and are tied to the mesh by penalty springs
//!   k_p = β μ ω_ref² (docs/verification.md §3.4) — so is every integrated particle with a
//!   bond of weight below one (on the α = 1 edge of the overlap; else its unbalanced bond
//!   weights are a ghost force nothing takes up); the dormant ends of bonds of positive weight
//!   (α < α_min) are kept as slaves of the FE field (their forces and torques mapped to the
//!   nodes), so the partition of unity holds at the overlap's edges (§3.2). Mass and momentum
//!   are conserved to round-off and the stepper books the jump of kinetic + stored energy in
//!   `energy.conversion`;
//! - [`spectral`]: ω_max² of the coupled structure for the stable step after each batch.
//!
//! This module knows the FEM and DEM parts only, not the world that holds them.

pub mod conversion;
pub mod lazy;
pub mod spectral;
pub mod trigger;

use crate::dem::Dem;
use crate::fem::Fem;
use nalgebra::Vector3;
use serde::{Deserialize, Serialize};

/// A penalty tie of a particle to the FE interpolation at its reference position.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct Tie {
    /// Particle.
    pub p: u32,
    /// Element whose nodes it is tied to.
    pub elem: u32,
    /// Shape-function values N_J at the particle's reference position.
    pub n: [f64; 4],
    /// Penalty stiffness k_p (N/m).
    pub k: f64,
}

/// One applied conversion batch.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct Event {
    /// Time (s).
    pub time: f64,
    /// Elements converted.
    pub elements: usize,
    /// Particles woken (free + bridge + slaves).
    pub woken: usize,
    /// Jump of the balance's energy (shadow kinetic + stored, J, positive = lost), measured by the
    /// stepper with the forces of the old and the new configuration.
    pub energy_jump: f64,
    /// Jump of the kinetic energy ½Σmv² alone (J, positive = lost).
    pub kinetic_jump: f64,
    /// Shift of the first moment |Σ m x after − Σ m x before| over the nodes and integrated
    /// particles of the batch (kg·m): mass moves from nodes to carriers, which sit elsewhere
    /// (README, known limitations). Momentum stays exact.
    #[serde(default)]
    pub first_moment_shift: f64,
    /// Mass of the elements converted in this batch, Σ ρ V_e (kg).
    #[serde(default)]
    pub batch_mass: f64,
    /// Mean characteristic length L_e of the elements converted in this batch (m).
    #[serde(default)]
    pub element_size: f64,
    /// Mass not assigned in this batch (kg).
    pub unassigned_mass: f64,
}

/// The adaptive coupling state.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct Coupling {
    /// Overlap width in element layers.
    pub layers: usize,
    /// Penalty factor β.
    pub beta: f64,
    /// Weight below which a bridge particle is a slave.
    pub alpha_min: f64,
    /// Largest number of elements converted in one subcycle.
    pub max_per_step: usize,
    /// Per element: adaptive.
    pub adaptive: Vec<bool>,
    /// Per element: first index into `owned`.
    pub own_start: Vec<u32>,
    /// Per element: number of owned particles (0 until they are created).
    pub own_len: Vec<u32>,
    /// Owned particles, grouped by element (in the order the elements' particles were
    /// created).
    pub owned: Vec<u32>,
    /// Per element: first index into `carry`.
    pub carry_start: Vec<u32>,
    /// Per element: number of mass carriers (0 until they are created).
    pub carry_len: Vec<u32>,
    /// Mass carriers (particle, share of the element's mass), grouped by element.
    pub carry: Vec<(u32, f64)>,
    /// The lazy packings of the adaptive bodies, which create the particles above.
    pub lattice: lazy::Lattice,
    /// Per particle: owner element (u32::MAX if not adaptive).
    pub owner: Vec<u32>,
    /// Per particle: shape-function values in the owner at the reference position.
    pub bary: Vec<[f64; 4]>,
    /// Per particle: its mass once everything it carries is converted (kg).
    pub full_mass: Vec<f64>,
    /// Per particle: current weight α.
    pub palpha: Vec<f64>,
    /// Per node: α.
    pub alpha: Vec<f64>,
    /// Per node: mass of particles below α_min (slaves, dormant ones with α > 0) carried by
    /// the nodes, Σ N_J α_p m_p (kg).
    pub point_mass: Vec<f64>,
    /// Penalty ties.
    pub ties: Vec<Tie>,
    /// Slave particles with their element.
    pub slaves: Vec<(u32, u32)>,
    /// Elements queued for conversion in this subcycle.
    pub queue: Vec<u32>,
    /// Volume of the adaptive elements (m³).
    pub adaptive_volume: f64,
    /// Volume converted so far (m³).
    pub converted_volume: f64,
    /// Mass the conversions could not assign to nodes or particles (quadrature residual of the
    /// particle set), kg; positive = mass taken out of the dynamics.
    pub unassigned_mass: f64,
    /// Conversion batches so far.
    pub events: Vec<Event>,
    /// Stable step bound of the mesh nodes loaded by ties (s), ∞ without ties.
    pub dt_ties: f64,
    /// Adjacency and per-particle caches of the conversion, built at its first batch (and again
    /// after a checkpoint or FMU-state restore, which does not store them, or when the number of
    /// particles, bonds or elements changed): see [`conversion::Local`].
    #[serde(skip)]
    pub local: Option<conversion::Local>,
    /// Conversion batches since the last full estimate of the coupled stable step (the others
    /// are local: `World::refresh_spectral_batch`).
    #[serde(default)]
    pub spectral_age: u32,
    /// The last batch's changed region, for the local estimate of the stable step (taken by it).
    #[serde(skip)]
    pub region: Option<spectral::Region>,
}

fn shape_at(fem: &Fem, e: usize, x: &Vector3<f64>) -> [f64; 4] {
    let el = &fem.elems[e];
    let npe = fem.npe();
    let x0 = fem.x0[el.nodes[0] as usize];
    let mut n = [0.0; 4];
    let mut s = 0.0;
    for k in 1..npe {
        n[k] = el.grad[k].dot(&(x - x0));
        s += n[k];
    }
    n[0] = 1.0 - s;
    n
}

/// ½ curl of the field `f` over element `e`: ½ Σ ∇N_k × f_k (only z in 2D).
fn element_spin(fem: &Fem, e: usize, f: &[Vector3<f64>]) -> Vector3<f64> {
    let el = &fem.elems[e];
    let mut w = Vector3::zeros();
    for k in 0..fem.npe() {
        w += 0.5 * el.grad[k].cross(&f[el.nodes[k] as usize]);
    }
    if fem.dim == 2 {
        Vector3::new(0.0, 0.0, w.z)
    } else {
        w
    }
}

/// Among the elements `seeds` and those sharing a node with them that pass `filter`, the one
/// whose closure holds `x` most nearly: (element, shape values at `x`, their minimum, ≥ 0
/// inside).
fn nearest_element(
    fem: &Fem,
    node_elems: &conversion::NodeElems,
    filter: impl Fn(usize) -> bool,
    seeds: &[u32],
    x: &Vector3<f64>,
) -> Option<(usize, [f64; 4], f64)> {
    let npe = fem.npe();
    let consider = |e: usize, best: &mut Option<(usize, [f64; 4], f64)>| {
        if !filter(e) || best.as_ref().is_some_and(|b| b.0 == e) {
            return;
        }
        let n = shape_at(fem, e, x);
        let min = n[..npe].iter().copied().fold(f64::INFINITY, f64::min);
        if best.as_ref().is_none_or(|b| min > b.2) {
            *best = Some((e, n, min));
        }
    };
    let mut best = None;
    for &s in seeds {
        consider(s as usize, &mut best);
    }
    if best.as_ref().is_some_and(|b| b.2 >= -1e-9) {
        return best;
    }
    for &s in seeds {
        for &nd in &fem.elems[s as usize].nodes[..npe] {
            for &e in node_elems.of(nd as usize) {
                consider(e as usize, &mut best);
            }
        }
    }
    best
}

impl Coupling {
    /// Sets up the coupling for the adaptive elements `adaptive` (per element) with the lazy
    /// packings `lattice` (no particle of an adaptive body exists yet; `dem` holds the pure DEM
    /// bodies' particles).
    #[allow(clippy::too_many_arguments)]
    pub fn new(
        fem: &Fem,
        dem: &Dem,
        adaptive: Vec<bool>,
        lattice: lazy::Lattice,
        layers: usize,
        beta: f64,
        max_per_step: usize,
    ) -> Self {
        let ne = fem.elems.len();
        let np = dem.len();
        let adaptive_volume = (0..ne)
            .filter(|&e| adaptive[e])
            .map(|e| fem.elems[e].volume)
            .sum();
        Coupling {
            layers: layers.max(1),
            beta,
            // Particles below this weight are slaves of the FE field. Below 0.1 their mass (α m)
            // would be so small against their bonds (weighted by α at the bond midpoint, larger
            // than α at the particle near the overlap's edge) that they would set the stable
            // step; the static error of the penalty ties goes as 1/(β α) of the lightest tied
            // particle (CPL-PATCH), so 0.4 keeps it within docs/verification.md's 1.2 × curve for
            // h = 2d as well as 4d (0.1: 1.6× at h = 2d; 0.3: 1.2×), for a reflection at w = 2h
            // of 2.5e-3 instead of 8.5e-4 (4h: 1.8e-4 instead of 8.8e-5).
            alpha_min: 0.4,
            max_per_step: max_per_step.max(1),
            adaptive,
            own_start: vec![0; ne],
            own_len: vec![0; ne],
            owned: vec![],
            carry_start: vec![0; ne],
            carry_len: vec![0; ne],
            carry: vec![],
            lattice,
            owner: vec![u32::MAX; np],
            bary: vec![[0.0; 4]; np],
            full_mass: vec![0.0; np],
            palpha: vec![0.0; np],
            alpha: vec![0.0; fem.x0.len()],
            point_mass: vec![0.0; fem.x0.len()],
            ties: vec![],
            slaves: vec![],
            queue: vec![],
            adaptive_volume,
            converted_volume: 0.0,
            unassigned_mass: 0.0,
            events: vec![],
            dt_ties: f64::INFINITY,
            local: None,
            spectral_age: 0,
            region: None,
        }
    }

    /// The particles owned by element `e`.
    pub fn owned_by(&self, e: usize) -> &[u32] {
        let s = self.own_start[e] as usize;
        &self.owned[s..s + self.own_len[e] as usize]
    }

    /// The mass carriers of element `e`: (particle, share of the element's mass).
    pub fn carriers(&self, e: usize) -> &[(u32, f64)] {
        let s = self.carry_start[e] as usize;
        &self.carry[s..s + self.carry_len[e] as usize]
    }

    /// Queues the intact adaptive elements whose centroid stress reached `ratio` × the
    /// strength of the `trigger`'s criterion ([`trigger::Trigger::ratio`]; `strength` is the
    /// Tresca strength per material), strongest first, at most `max_per_step`.
    pub fn trigger(&mut self, fem: &Fem, strength: &[f64], ratio: f64, trig: &trigger::Trigger) {
        let mut hits: Vec<(f64, u32)> = Vec::new();
        for (e, el) in fem.elems.iter().enumerate() {
            if !el.active || !self.adaptive[e] {
                continue;
            }
            let m = el.material as usize;
            if let Some(r) = trig.ratio(&fem.state[e].stress, m, strength[m], ratio) {
                if r >= ratio {
                    hits.push((r, e as u32));
                }
            }
        }
        hits.sort_by(|a, b| b.0.total_cmp(&a.0).then(a.1.cmp(&b.1)));
        hits.truncate(self.max_per_step);
        self.queue = hits.into_iter().map(|h| h.1).collect();
    }

    /// Whether the last force pass proved that no element can reach `ratio` under `trig`: for
    /// Tresca, the force pass's largest 2√J₂/strength over the adaptive elements
    /// (`Fem::trigger_peak`, with a margin far above the round-off of its division) is below
    /// the ratio. The other criteria have no such bound and always visit the elements (with
    /// their own per-element pre-checks).
    pub fn nothing_can_trigger(fem: &Fem, ratio: f64, trig: &trigger::Trigger) -> bool {
        trig.criterion == trigger::Criterion::Tresca
            && !fem.trigger_inv.is_empty()
            && fem.trigger_peak * (1.0 + 1e-9) < ratio
    }

    /// Slaves take the FE motion, rotation rate ½ curl v included (before the forces of a
    /// subcycle).
    pub fn prepare(&self, fem: &Fem, dem: &mut Dem) {
        for &(p, e) in &self.slaves {
            let (p, e) = (p as usize, e as usize);
            let n = &self.bary[p];
            let el = &fem.elems[e];
            let mut u = Vector3::zeros();
            let mut v = Vector3::zeros();
            for k in 0..fem.npe() {
                u += fem.u[el.nodes[k] as usize] * n[k];
                v += fem.v[el.nodes[k] as usize] * n[k];
            }
            dem.x[p] = dem.x_ref[p] + u;
            dem.v[p] = v;
            dem.w[p] = element_spin(fem, e, &fem.v);
        }
    }

    /// Tie forces (particle and nodes) and slave forces mapped to the nodes; returns the stored
    /// tie energy ½Σk g² (J). Node forces are added to `fem.f_int` (as internal forces).
    pub fn forces(&self, fem: &mut Fem, dem: &mut Dem) -> f64 {
        let npe = fem.npe();
        let mut stored = 0.0;
        for t in &self.ties {
            let p = t.p as usize;
            let el = &fem.elems[t.elem as usize];
            let mut g = -(dem.x[p] - dem.x_ref[p]);
            for k in 0..npe {
                g += fem.u[el.nodes[k] as usize] * t.n[k];
            }
            let f = g * t.k;
            dem.f[p] += f;
            for k in 0..npe {
                fem.f_int[el.nodes[k] as usize] += f * t.n[k];
            }
            stored += 0.5 * t.k * g.norm_squared();
        }
        for &(p, e) in &self.slaves {
            let p = p as usize;
            let el = &fem.elems[e as usize];
            let f = dem.f[p] + dem.f_ext[p];
            // The slave turns with ω = ½ Σ ∇N_k × v_k: its torque T does the work of the nodal
            // forces ½ T × ∇N_k.
            let t = if dem.rotation {
                dem.t[p]
            } else {
                Vector3::zeros()
            };
            for k in 0..npe {
                fem.f_int[el.nodes[k] as usize] -= f * self.bary[p][k] + 0.5 * t.cross(&el.grad[k]);
            }
        }
        stored
    }

    /// Fraction of the adaptive volume converted.
    pub fn converted_fraction(&self) -> f64 {
        if self.adaptive_volume > 0.0 {
            self.converted_volume / self.adaptive_volume
        } else {
            0.0
        }
    }

    /// Particles tied to (or slaved by) intact elements: they count with the mesh.
    pub fn attached(&self, n: usize) -> Vec<bool> {
        let mut a = vec![false; n];
        for t in &self.ties {
            a[t.p as usize] = true;
        }
        for &(p, _) in &self.slaves {
            a[p as usize] = true;
        }
        a
    }
}
