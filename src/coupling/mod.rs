//! Adaptive DEM/FEM: the Tresca-triggered conversion of elements into bonded particles and the
//! bridging-domain overlap that couples the two (Oñate, Labra, Zárate & Rojek 2012; Xiao &
//! Belytschko 2004; Rojek & Oñate 2007). Built only for scenes with `adaptive` bodies.
//!
//! At build time every adaptive element owns the dormant particles whose centres it holds, and
//! has carriers for its mass: its own particles, or (when it holds none, as happens when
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
    /// Owned particles, grouped by element.
    pub owned: Vec<u32>,
    /// Per element: first index into `carry`.
    pub carry_start: Vec<u32>,
    /// Mass carriers (particle, share of the element's mass), grouped by element.
    pub carry: Vec<(u32, f64)>,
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
    node_elems: &[Vec<u32>],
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
            for &e in &node_elems[nd as usize] {
                consider(e as usize, &mut best);
            }
        }
    }
    best
}

/// Mass carriers of every adaptive element: (element, particle, share), grouped by element.
fn carriers(
    fem: &Fem,
    dem: &Dem,
    adaptive: &[bool],
    lists: &[Vec<u32>],
) -> (Vec<u32>, Vec<(u32, f64)>) {
    let npe = fem.npe();
    let mut start = Vec::with_capacity(fem.elems.len() + 1);
    let mut items = Vec::new();
    // Particles per body, for the nearest-particle fallback.
    let mut by_body: std::collections::BTreeMap<u32, Vec<u32>> = Default::default();
    for (e, l) in lists.iter().enumerate() {
        if adaptive[e] {
            by_body
                .entry(fem.elems[e].body)
                .or_default()
                .extend_from_slice(l);
        }
    }
    for (e, el) in fem.elems.iter().enumerate() {
        start.push(items.len() as u32);
        if !adaptive[e] {
            continue;
        }
        if !lists[e].is_empty() {
            let share = 1.0 / lists[e].len() as f64;
            items.extend(lists[e].iter().map(|&p| (p, share)));
        } else {
            let xc: Vector3<f64> = el.nodes[..npe]
                .iter()
                .map(|&n| fem.x0[n as usize])
                .sum::<Vector3<f64>>()
                / npe as f64;
            let best = by_body.get(&el.body).and_then(|ps| {
                ps.iter().copied().min_by(|&a, &b| {
                    let da = (dem.x_ref[a as usize] - xc).norm_squared();
                    let db = (dem.x_ref[b as usize] - xc).norm_squared();
                    da.total_cmp(&db).then(a.cmp(&b))
                })
            });
            if let Some(p) = best {
                items.push((p, 1.0));
            }
        }
    }
    start.push(items.len() as u32);
    (start, items)
}

impl Coupling {
    /// Sets up the coupling for the adaptive elements `adaptive` (per element), given each
    /// dormant particle's owner element (`owner[p]`, u32::MAX for particles of pure DEM bodies).
    #[allow(clippy::too_many_arguments)]
    pub fn new(
        fem: &Fem,
        dem: &mut Dem,
        adaptive: Vec<bool>,
        owner: Vec<u32>,
        layers: usize,
        beta: f64,
        max_per_step: usize,
    ) -> Self {
        let ne = fem.elems.len();
        let np = dem.len();
        let mut lists: Vec<Vec<u32>> = vec![Vec::new(); ne];
        for (p, &e) in owner.iter().enumerate() {
            if e != u32::MAX {
                lists[e as usize].push(p as u32);
            }
        }
        let mut own_start = Vec::with_capacity(ne + 1);
        let mut owned = Vec::new();
        for l in &lists {
            own_start.push(owned.len() as u32);
            owned.extend_from_slice(l);
        }
        own_start.push(owned.len() as u32);
        let mut bary = vec![[0.0; 4]; np];
        let mut adaptive_volume = 0.0;
        for e in 0..ne {
            if !adaptive[e] {
                continue;
            }
            adaptive_volume += fem.elems[e].volume;
            for &p in &lists[e] {
                bary[p as usize] = shape_at(fem, e, &dem.x_ref[p as usize]);
            }
        }
        let (carry_start, carry) = carriers(fem, dem, &adaptive, &lists);
        let mut full_mass = vec![0.0; np];
        for e in 0..ne {
            let me = fem.materials[fem.elems[e].material as usize].density * fem.elems[e].volume;
            for &(p, share) in &carry[carry_start[e] as usize..carry_start[e + 1] as usize] {
                full_mass[p as usize] += me * share;
            }
        }
        for p in 0..np {
            if owner[p] != u32::MAX {
                dem.active[p] = false;
            }
        }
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
            own_start,
            owned,
            carry_start,
            carry,
            owner,
            bary,
            full_mass,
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
        }
    }

    /// The particles owned by element `e`.
    pub fn owned_by(&self, e: usize) -> &[u32] {
        &self.owned[self.own_start[e] as usize..self.own_start[e + 1] as usize]
    }

    /// The mass carriers of element `e`: (particle, share of the element's mass).
    pub fn carriers(&self, e: usize) -> &[(u32, f64)] {
        &self.carry[self.carry_start[e] as usize..self.carry_start[e + 1] as usize]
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
