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
//! changed. In the step:
//! - `trigger` (after the FEM forces): an intact adaptive element whose centroid Tresca stress
//!   reaches `switch_ratio`·σ_f is queued;
//! - `apply` (end of the subcycle): the queued elements leave the FEM assembly; the nodal weight
//!   α is recomputed (1 on converted elements, falling by 1/`layers` per element layer); FEM
//!   stiffness is weighted by 1 − α at the centroid and the lumped masses are ∫ρ(1 − α)N_J;
//!   particles of the overlap wake with x, v interpolated from the element, mass α m_p, bonds
//!   weighted by α at the bond midpoint (the nodal α interpolated there), and are tied to the
//!   mesh by penalty springs k_p = β μ ω_ref² (VERIFICATION.md §3.4) — so is every integrated
//!   particle with a bond of weight below one (on the α = 1 edge of the overlap; else its
//!   unbalanced bond weights are a ghost force nothing takes up); the dormant ends of bonds of
//!   positive weight (α < α_min) are kept as slaves of the FE field (their forces and torques
//!   mapped to the nodes), so the partition of unity holds at the overlap's edges (§3.2). Mass
//!   and momentum are conserved to round-off and the jump of kinetic + stored energy goes to
//!   `energy.conversion`;
//! - `prepare` (before the forces): slaves take the FE motion (rotation ½ curl v);
//! - `forces` (after the DEM forces): tie forces on particles and nodes, slave forces and
//!   torques to nodes.

use crate::dem::Dem;
use crate::fem::Fem;
use crate::world::World;
use nalgebra::{Matrix3, Vector3};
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
            // particle (CPL-PATCH), so 0.4 keeps it within VERIFICATION's 1.2 × curve for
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

    /// Queues the intact adaptive elements whose centroid Tresca stress reached
    /// `ratio`·strength (strongest first, at most `max_per_step`).
    pub fn trigger(&mut self, fem: &Fem, strength: &[f64], ratio: f64) {
        let mut hits: Vec<(f64, u32)> = Vec::new();
        for (e, el) in fem.elems.iter().enumerate() {
            if !el.active || !self.adaptive[e] {
                continue;
            }
            let s = strength[el.material as usize];
            let st = &fem.state[e].stress;
            // 2√J₂ bounds the Tresca stress (with a round-off allowance for pure shear).
            if crate::fem::tresca_upper(st) * (1.0 + 1e-12) < ratio * s {
                continue;
            }
            let r = crate::fem::tresca(st) / s;
            if r >= ratio {
                hits.push((r, e as u32));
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

/// Applies the queued conversions of `world` (end of a subcycle). Returns the number of
/// elements converted.
pub fn apply(world: &mut World) -> usize {
    let (Some(cpl), Some(fem), Some(dem)) = (
        world.coupling.as_mut(),
        world.fem.as_mut(),
        world.dem.as_mut(),
    ) else {
        return 0;
    };
    if cpl.queue.is_empty() {
        return 0;
    }
    let queue = std::mem::take(&mut cpl.queue);
    let npe = fem.npe();
    let ne = fem.elems.len();
    let nn = fem.x0.len();
    // Node → elements adjacency.
    let mut node_elems: Vec<Vec<u32>> = vec![Vec::new(); nn];
    for (e, el) in fem.elems.iter().enumerate() {
        for &n in &el.nodes[..npe] {
            node_elems[n as usize].push(e as u32);
        }
    }
    let converted_now: Vec<usize> = queue.iter().map(|&e| e as usize).collect();
    // The bookkeeping covers every element, node, particle and bond: a conversion changes
    // weights within `layers` rings, but the masses of carriers and the momentum correction
    // reach further, and a full pass is cheap next to the subcycles between batches.
    let nodes_t: Vec<usize> = (0..nn).collect();
    let part_t = vec![true; dem.len()];
    let bonds_t: Vec<usize> = (0..dem.bonds.len()).collect();
    let parts_t: Vec<usize> = (0..dem.len()).collect();
    let p_before: Vector3<f64> = nodes_t
        .iter()
        .map(|&n| fem.mass[n] * fem.v[n])
        .sum::<Vector3<f64>>()
        + parts_t
            .iter()
            .filter(|&&p| dem.active[p] && !dem.slave[p])
            .map(|&p| dem.mass[p] * dem.v[p])
            .sum::<Vector3<f64>>();
    let m_before: f64 = nodes_t.iter().map(|&n| fem.mass[n]).sum::<f64>()
        + parts_t
            .iter()
            .filter(|&&p| dem.active[p] && !dem.slave[p])
            .map(|&p| dem.mass[p])
            .sum::<f64>();
    let k_before: f64 = nodes_t
        .iter()
        .map(|&n| 0.5 * fem.mass[n] * fem.v[n].norm_squared())
        .sum::<f64>()
        + parts_t
            .iter()
            .filter(|&&p| dem.active[p] && !dem.slave[p])
            .map(|&p| 0.5 * dem.mass[p] * dem.v[p].norm_squared())
            .sum::<f64>();
    let was_active: Vec<bool> = dem.active.clone();
    let mass_before: Vec<f64> = dem.mass.clone();

    // 1. Convert; also elements left with α = 1 at every node (zero FEM weight).
    let mut converted_now = converted_now;
    let mut count = 0;
    loop {
        for &e in &converted_now {
            if fem.elems[e].active {
                fem.elems[e].active = false;
                cpl.converted_volume += fem.elems[e].volume;
                count += 1;
            }
        }
        // 2. Nodal α by rings around the converted region.
        let mut dist = vec![usize::MAX; nn];
        let mut ring: Vec<usize> = Vec::new();
        for (e, el) in fem.elems.iter().enumerate() {
            if cpl.adaptive[e] && !el.active {
                for &n in &el.nodes[..npe] {
                    if dist[n as usize] != 0 {
                        dist[n as usize] = 0;
                        ring.push(n as usize);
                    }
                }
            }
        }
        for d in 1..=cpl.layers {
            let mut next = Vec::new();
            for &n in &ring {
                for &e in &node_elems[n] {
                    let el = &fem.elems[e as usize];
                    if !el.active || !cpl.adaptive[e as usize] {
                        continue;
                    }
                    for &m in &el.nodes[..npe] {
                        if dist[m as usize] == usize::MAX {
                            dist[m as usize] = d;
                            next.push(m as usize);
                        }
                    }
                }
            }
            ring = next;
        }
        for n in 0..nn {
            cpl.alpha[n] = if dist[n] == usize::MAX {
                0.0
            } else {
                (1.0 - dist[n] as f64 / cpl.layers as f64).max(0.0)
            };
        }
        converted_now = (0..ne)
            .filter(|&e| {
                fem.elems[e].active
                    && cpl.adaptive[e]
                    && fem.elems[e].nodes[..npe]
                        .iter()
                        .all(|&n| cpl.alpha[n as usize] >= 1.0)
            })
            .collect();
        if converted_now.is_empty() {
            break;
        }
    }
    // 3. FEM weights and masses: stiffness (1 − α_c), mass ∫ρ(1 − α)N_J (elements without
    //    particles keep their full mass on the nodes).
    let cint = if fem.dim == 2 { 1.0 / 12.0 } else { 1.0 / 20.0 };
    for m in fem.mass.iter_mut() {
        *m = 0.0;
    }
    for e in 0..ne {
        let el = &fem.elems[e];
        if !el.active {
            continue;
        }
        let rho_v = fem.materials[el.material as usize].density * el.volume;
        let a: Vec<f64> = el.nodes[..npe]
            .iter()
            .map(|&n| {
                if cpl.adaptive[e] {
                    cpl.alpha[n as usize]
                } else {
                    0.0
                }
            })
            .collect();
        let ac = a.iter().sum::<f64>() / npe as f64;
        let w = 1.0 - ac;
        let nodes = el.nodes;
        fem.elems[e].weight = if cpl.adaptive[e] { w } else { 1.0 };
        let mut factor: f64 = 1.0;
        for j in 0..npe {
            // ∫(1 − α) N_J = Σ_I (1 − α_I) ∫N_I N_J, ∫N_I N_J = V (1 + δ_IJ)·cint.
            let mut s = 0.0;
            for i in 0..npe {
                s += (1.0 - a[i]) * if i == j { 2.0 } else { 1.0 };
            }
            let mj = rho_v * cint * s;
            fem.mass[nodes[j] as usize] += mj;
            // The element step assumes nodal masses w ρV/n against stiffness w K_e.
            if w > 0.0 {
                factor = factor.min((mj / (w * rho_v / npe as f64)).sqrt());
            }
        }
        fem.elems[e].dt_factor = factor.min(1.0);
    }
    fem.rebuild_gather();
    // 4. Particles: weights, wake-up, masses.
    let mut new_alpha = vec![0.0; dem.len()];
    let mut awake = vec![false; dem.len()];
    for &p in &parts_t {
        let e = cpl.owner[p];
        if e == u32::MAX {
            continue;
        }
        let el = &fem.elems[e as usize];
        let a = if !el.active {
            1.0
        } else {
            let a: f64 = (0..npe)
                .map(|k| cpl.bary[p][k] * cpl.alpha[el.nodes[k] as usize])
                .sum();
            // On the α = 1 edge, round-off must not leave the particle a bridge particle.
            if a > 1.0 - 1e-12 {
                1.0
            } else {
                a.clamp(0.0, 1.0)
            }
        };
        new_alpha[p] = a;
        // α never decreases; a particle integrated once stays integrated.
        awake[p] = a >= cpl.alpha_min || (was_active[p] && !dem.slave[p]);
    }
    // Bond weights: α at the bond midpoint (the nodal α interpolated in the element holding
    // it; NaN for bonds outside adaptive bodies, which keep their weight).
    let bond_alpha: Vec<f64> = dem
        .bonds
        .iter()
        .map(|b| {
            let (i, j) = (b.i as usize, b.j as usize);
            let (ei, ej) = (cpl.owner[i], cpl.owner[j]);
            if ei == u32::MAX || ej == u32::MAX {
                return f64::NAN;
            }
            let xm = 0.5 * (dem.x_ref[i] + dem.x_ref[j]);
            let adaptive = |k: usize| cpl.adaptive[k];
            let w = match nearest_element(fem, &node_elems, adaptive, &[ei, ej], &xm) {
                Some((e, n, min)) if min >= -1e-9 => (0..npe)
                    .map(|k| n[k] * cpl.alpha[fem.elems[e].nodes[k] as usize])
                    .sum::<f64>(),
                _ => 0.5 * (new_alpha[i] + new_alpha[j]),
            };
            // Round-off of Σ N_k α_k must not make a pure-DEM bond a bridge bond.
            if w > 1.0 - 1e-12 {
                1.0
            } else if w < 1e-12 {
                0.0
            } else {
                w
            }
        })
        .collect();
    // Edge particles: the dormant ends of every bond of positive weight become slaves, so that
    // the weights of the existing bonds and elements sum to one everywhere (VERIFICATION.md
    // §3.2: a bond of weight α left out where its element weighs 1 − α is a ghost force).
    let mut slave = vec![false; dem.len()];
    for (b, &wb) in dem.bonds.iter().zip(&bond_alpha) {
        let (i, j) = (b.i as usize, b.j as usize);
        for a in [i, j] {
            if part_t[a]
                && !awake[a]
                && cpl.owner[a] != u32::MAX
                && fem.elems[cpl.owner[a] as usize].active
                && (wb > 0.0 || dem.slave[a])
            {
                slave[a] = true;
            }
        }
    }
    // Keep previous states outside the touched set.
    for p in 0..dem.len() {
        if !part_t[p] {
            new_alpha[p] = cpl.palpha[p];
            awake[p] = dem.active[p] && !dem.slave[p];
            slave[p] = dem.slave[p];
        }
    }
    let dim2 = fem.dim == 2;
    let mut woken = 0;
    // Small strain sym(∇u) of the element each particle woke from (loaded insertion).
    let mut wake_strain: Vec<Option<Matrix3<f64>>> = vec![None; dem.len()];
    for &p in &parts_t {
        if cpl.owner[p] == u32::MAX {
            continue;
        }
        let e = cpl.owner[p] as usize;
        let now = awake[p] || slave[p];
        if now && !was_active[p] {
            woken += 1;
            // Interpolate x, v and the element's rotation rate ½ curl v.
            let el = &fem.elems[e];
            let mut u = Vector3::zeros();
            let mut v = Vector3::zeros();
            let mut hv = Matrix3::zeros();
            let mut hu = Matrix3::zeros();
            for k in 0..npe {
                let n = el.nodes[k] as usize;
                u += fem.u[n] * cpl.bary[p][k];
                v += fem.v[n] * cpl.bary[p][k];
                hv += fem.v[n] * el.grad[k].transpose();
                hu += fem.u[n] * el.grad[k].transpose();
            }
            wake_strain[p] = Some(0.5 * (hu + hu.transpose()));
            dem.x[p] = dem.x_ref[p] + u;
            dem.v[p] = v;
            let curl = Vector3::new(
                hv[(2, 1)] - hv[(1, 2)],
                hv[(0, 2)] - hv[(2, 0)],
                hv[(1, 0)] - hv[(0, 1)],
            ) * 0.5;
            dem.w[p] = if dim2 {
                Vector3::new(0.0, 0.0, curl.z)
            } else {
                curl
            };
            dem.active[p] = true;
            dem.x_build.clear();
        }
        dem.slave[p] = slave[p] && !awake[p];
        cpl.palpha[p] = if dem.slave[p] { 0.0 } else { new_alpha[p] };
    }
    // Masses: each element's α_c ρV_e goes to its carriers; integrated particles take it, the
    // others (slaves, dormant) leave it on the nodes of their element.
    let mut carried = vec![0.0; dem.len()];
    for e in 0..ne {
        if !cpl.adaptive[e] {
            continue;
        }
        let el = &fem.elems[e];
        let ac = if !el.active {
            1.0
        } else {
            el.nodes[..npe]
                .iter()
                .map(|&n| cpl.alpha[n as usize])
                .sum::<f64>()
                / npe as f64
        };
        if ac <= 0.0 {
            continue;
        }
        let me = fem.materials[el.material as usize].density * el.volume;
        for &(p, share) in &cpl.carry[cpl.carry_start[e] as usize..cpl.carry_start[e + 1] as usize]
        {
            carried[p as usize] += ac * me * share;
        }
    }
    cpl.point_mass.iter_mut().for_each(|m| *m = 0.0);
    for p in 0..dem.len() {
        let e = cpl.owner[p];
        if e == u32::MAX {
            continue;
        }
        let integrated = dem.active[p] && !dem.slave[p];
        let r = dem.radius[p];
        if integrated {
            dem.mass[p] = carried[p];
        } else {
            dem.mass[p] = 0.0;
            if carried[p] > 0.0 {
                let el = &fem.elems[e as usize];
                for k in 0..npe {
                    cpl.point_mass[el.nodes[k] as usize] += cpl.bary[p][k] * carried[p];
                }
            }
        }
        dem.inertia[p] = if dim2 { 0.5 } else { 0.4 } * dem.mass[p] * r * r;
    }
    for n in 0..nn {
        fem.mass[n] += cpl.point_mass[n];
    }
    // Bond weights α at the midpoint; rescale the tangential history with the weight.
    for &b in &bonds_t {
        let w = bond_alpha[b];
        if w.is_nan() {
            continue;
        }
        let bd = &mut dem.bonds[b];
        if bd.weight > 0.0 {
            bd.ft *= w / bd.weight;
        }
        bd.weight = w;
    }
    // Loaded insertion: a bond that comes to life here starts with the tangential force of the
    // element's strain, k_T (ε d₀)_t, as if it had been deformed with the continuum (particles
    // turning with the material spin, so that only the symmetric part acts); its normal force
    // already follows from the rest length l₀ = |d₀|. Without it the shear stress of the
    // element is released as a wave (VERIFICATION.md §3.6).
    for b in dem.bonds.iter_mut() {
        let (i, j) = (b.i as usize, b.j as usize);
        if b.broken || !(dem.active[i] && dem.active[j]) || (was_active[i] && was_active[j]) {
            continue;
        }
        let eps = match (wake_strain[i], wake_strain[j]) {
            (Some(a), Some(c)) => 0.5 * (a + c),
            (Some(a), None) | (None, Some(a)) => a,
            (None, None) => continue,
        };
        let d0 = dem.x_ref[j] - dem.x_ref[i];
        let br = dem.x[j] - dem.x[i];
        let len = br.norm();
        if len <= 0.0 {
            continue;
        }
        let n = br / len;
        let du = eps * d0;
        b.ft = (du - du.dot(&n) * n) * (b.ks * b.weight);
    }
    // 5. Ties, slaves list. Tied: every integrated particle of a bridge element (α < 1), and
    //    every integrated particle with a bond of weight below one: on the α = 1 edge of the
    //    overlap the weights of its bonds do not balance, and without a tie that ghost force
    //    has nothing to take it up (VERIFICATION.md §3.2). A particle of a converted element is
    //    tied to the active element whose closure holds it (or, failing one, to the nearest, by
    //    the linear extension of its field).
    cpl.ties.clear();
    cpl.slaves.clear();
    let mut edge = vec![false; dem.len()];
    for b in &dem.bonds {
        let (i, j) = (b.i as usize, b.j as usize);
        if !b.broken && b.weight > 0.0 && b.weight < 1.0 && dem.active[i] && dem.active[j] {
            edge[i] = true;
            edge[j] = true;
        }
    }
    let mut tie_row = vec![0.0; dem.len()];
    for p in 0..dem.len() {
        if cpl.owner[p] == u32::MAX || !dem.active[p] {
            continue;
        }
        let e = cpl.owner[p] as usize;
        if dem.slave[p] {
            cpl.slaves.push((p as u32, e as u32));
            continue;
        }
        let bridge = fem.elems[e].active && cpl.palpha[p] < 1.0;
        if !(bridge || edge[p]) || dem.mass[p] <= 0.0 {
            continue;
        }
        let (e, n) = if fem.elems[e].active {
            (e, cpl.bary[p])
        } else {
            let active = |k: usize| fem.elems[k].active && cpl.adaptive[k];
            match nearest_element(fem, &node_elems, active, &[e as u32], &dem.x_ref[p]) {
                Some((k, n, min)) if min >= -0.5 => (k, n),
                _ => continue,
            }
        };
        let el = &fem.elems[e];
        let mut inv = 1.0 / dem.mass[p];
        for k in 0..npe {
            let mj = fem.mass[el.nodes[k] as usize];
            if mj > 0.0 {
                inv += n[k].powi(2) / mj;
            }
        }
        let mu = 1.0 / inv;
        let wref2 = dem.kn[p] / cpl.full_mass[p];
        let k = cpl.beta * mu * wref2;
        let mut row = k / dem.mass[p];
        for kk in 0..npe {
            let mj = fem.mass[el.nodes[kk] as usize];
            if mj > 0.0 {
                row += k * n[kk].abs() / (dem.mass[p] * mj).sqrt();
            }
        }
        tie_row[p] = row;
        cpl.ties.push(Tie {
            p: p as u32,
            elem: e as u32,
            n,
            k,
        });
    }
    dem.tie_row = tie_row;
    // Nodes loaded by ties: Gershgorin row of the ties on the node (mass-normalised) added to the
    // largest element frequency (2/Δt_e)² around it.
    let mut node_row = vec![0.0; nn];
    for t in &cpl.ties {
        let el = &fem.elems[t.elem as usize];
        let p = t.p as usize;
        for j in 0..npe {
            let mj = fem.mass[el.nodes[j] as usize];
            if mj <= 0.0 {
                continue;
            }
            let mut r = t.k * t.n[j].abs() / (mj * dem.mass[p]).sqrt();
            for kk in 0..npe {
                let mk = fem.mass[el.nodes[kk] as usize];
                if mk > 0.0 {
                    r += t.k * t.n[j].abs() * t.n[kk].abs() / (mj * mk).sqrt();
                }
            }
            node_row[el.nodes[j] as usize] += r;
        }
    }
    let mut w_elem = vec![0.0f64; nn];
    for el in fem.elems.iter().filter(|e| e.active) {
        let c = fem.materials[el.material as usize].wave_speed;
        let we = 2.0 * c / (el.dt_factor * el.length);
        for &n in &el.nodes[..npe] {
            w_elem[n as usize] = w_elem[n as usize].max(we * we);
        }
    }
    cpl.dt_ties = (0..nn)
        .filter(|&j| node_row[j] > 0.0)
        .map(|j| 2.0 / (w_elem[j] + node_row[j]).sqrt())
        .fold(f64::INFINITY, f64::min);
    // 6. Momentum: Σ m v over nodes and particles is kept by a uniform velocity correction of
    // the particles this batch woke or re-weighted (no other body is touched).
    let integrated: Vec<usize> = parts_t
        .iter()
        .copied()
        .filter(|&p| dem.active[p] && !dem.slave[p] && dem.mass[p] > 0.0)
        .collect();
    let changed: Vec<usize> = integrated
        .iter()
        .copied()
        .filter(|&p| !was_active[p] || dem.mass[p] != mass_before[p])
        .collect();
    let p_after: Vector3<f64> = nodes_t
        .iter()
        .map(|&n| fem.mass[n] * fem.v[n])
        .sum::<Vector3<f64>>()
        + integrated
            .iter()
            .map(|&p| dem.mass[p] * dem.v[p])
            .sum::<Vector3<f64>>();
    let m_changed: f64 = changed.iter().map(|&p| dem.mass[p]).sum();
    if m_changed > 0.0 {
        let dv = (p_before - p_after) / m_changed;
        for &p in &changed {
            dem.v[p] += dv;
        }
    }
    let m_integrated: f64 = integrated.iter().map(|&p| dem.mass[p]).sum();
    let m_after: f64 = nodes_t.iter().map(|&n| fem.mass[n]).sum::<f64>() + m_integrated;
    cpl.unassigned_mass += m_before - m_after;
    let k_after: f64 = nodes_t
        .iter()
        .map(|&n| 0.5 * fem.mass[n] * fem.v[n].norm_squared())
        .sum::<f64>()
        + integrated
            .iter()
            .map(|&p| 0.5 * dem.mass[p] * dem.v[p].norm_squared())
            .sum::<f64>();
    // The energy jump in the balance's metric is measured by the stepper around this call.
    cpl.events.push(Event {
        time: world.time,
        elements: count,
        woken,
        energy_jump: 0.0,
        kinetic_jump: k_before - k_after,
        unassigned_mass: m_before - m_after,
    });
    // The shadow kinetic energy of the next balance starts from the new masses.
    dem.update_rotation_flag();
    dem.rebuild();
    count
}
