//! Conversion FEM → DEM of the queued elements, applied at the start of the subcycle after the
//! one whose trigger queued them. Its stages, in order:
//!
//! 1. [`grow_region`]: the queued elements leave the FEM assembly; the nodal weight α is
//!    recomputed by element rings (1 on converted elements, falling by 1/`layers` per ring);
//!    elements left with α = 1 at every node convert as well;
//! 2. [`reweight_fem`]: FEM stiffness weighted by 1 − α at the centroid, lumped masses
//!    ∫ρ(1 − α)N_J, element step factors;
//! 3. [`wake_particles`]: particle weights α (the nodal α interpolated at the particle), bond
//!    weights (α at the bond midpoint), edge slaves; the particles that come to life take x, v
//!    and spin from their element;
//! 4. [`assign_masses`]: each element's α_c ρV_e to its carriers (integrated particles; the
//!    others leave it on the nodes);
//! 5. [`seed_bond_history`]: bond weights set, tangential history rescaled, new bonds loaded
//!    with the element's strain (docs/verification.md, loaded insertion);
//! 6. [`rebuild_ties`]: penalty ties and the slave list, then their stable-step bound;
//! 7. [`correct_momentum`]: Σ m v restored by a uniform velocity correction of the particles
//!    whose state changed; the batch is booked as an [`Event`].
//!
//! Every stage covers every element, node, particle and bond: a conversion changes weights
//! within `layers` rings, but the masses of carriers and the momentum correction reach
//! further, and a full pass is cheap next to the subcycles between batches.

use super::{nearest_element, Coupling, Event, Tie};
use crate::dem::Dem;
use crate::fem::Fem;
use nalgebra::{Matrix3, Vector3};

/// Momentum (kg m/s), mass (kg) and kinetic energy (J) of the nodes and integrated particles,
/// before a batch.
struct Totals {
    momentum: Vector3<f64>,
    mass: f64,
    kinetic: f64,
}

impl Totals {
    fn before(fem: &Fem, dem: &Dem) -> Self {
        let (nn, np) = (fem.x0.len(), dem.len());
        let momentum = (0..nn)
            .map(|n| fem.mass[n] * fem.v[n])
            .sum::<Vector3<f64>>()
            + (0..np)
                .filter(|&p| dem.active[p] && !dem.slave[p])
                .map(|p| dem.mass[p] * dem.v[p])
                .sum::<Vector3<f64>>();
        let mass = (0..nn).map(|n| fem.mass[n]).sum::<f64>()
            + (0..np)
                .filter(|&p| dem.active[p] && !dem.slave[p])
                .map(|p| dem.mass[p])
                .sum::<f64>();
        let kinetic = (0..nn)
            .map(|n| 0.5 * fem.mass[n] * fem.v[n].norm_squared())
            .sum::<f64>()
            + (0..np)
                .filter(|&p| dem.active[p] && !dem.slave[p])
                .map(|p| 0.5 * dem.mass[p] * dem.v[p].norm_squared())
                .sum::<f64>();
        Totals {
            momentum,
            mass,
            kinetic,
        }
    }
}

/// Per particle, what it was before the batch.
struct Before {
    active: Vec<bool>,
    mass: Vec<f64>,
}

/// Applies the queued conversions at time `time`. Returns the number of elements converted
/// (queued ones and those left with α = 1 at every node).
pub fn convert(cpl: &mut Coupling, fem: &mut Fem, dem: &mut Dem, time: f64) -> usize {
    super::lazy::materialise(cpl, fem, dem);
    if cpl.queue.is_empty() {
        return 0;
    }
    let queue = std::mem::take(&mut cpl.queue);
    let node_elems = node_elements(fem);
    let totals = Totals::before(fem, dem);
    let before = Before {
        active: dem.active.clone(),
        mass: dem.mass.clone(),
    };
    let count = grow_region(cpl, fem, &node_elems, queue);
    reweight_fem(cpl, fem);
    let (woken, wake_strain, bond_alpha) = wake_particles(cpl, fem, dem, &node_elems, &before);
    assign_masses(cpl, fem, dem);
    seed_bond_history(dem, &bond_alpha, &before, &wake_strain);
    rebuild_ties(cpl, fem, dem, &node_elems);
    cpl.dt_ties = tie_step_bound(cpl, fem, dem);
    correct_momentum(cpl, fem, dem, &totals, &before, time, count, woken);
    // The shadow kinetic energy of the next balance starts from the new masses.
    dem.update_rotation_flag();
    dem.rebuild();
    count
}

/// Node → elements adjacency.
fn node_elements(fem: &Fem) -> Vec<Vec<u32>> {
    let npe = fem.npe();
    let mut node_elems: Vec<Vec<u32>> = vec![Vec::new(); fem.x0.len()];
    for (e, el) in fem.elems.iter().enumerate() {
        for &n in &el.nodes[..npe] {
            node_elems[n as usize].push(e as u32);
        }
    }
    node_elems
}

/// Converts the queued elements, recomputes the nodal α by rings around the converted region,
/// and repeats with the elements left with α = 1 at every node (zero FEM weight) until none
/// is left. Returns the number of elements converted.
fn grow_region(
    cpl: &mut Coupling,
    fem: &mut Fem,
    node_elems: &[Vec<u32>],
    queue: Vec<u32>,
) -> usize {
    let npe = fem.npe();
    let ne = fem.elems.len();
    let mut converted_now: Vec<usize> = queue.iter().map(|&e| e as usize).collect();
    let mut count = 0;
    loop {
        for &e in &converted_now {
            if fem.elems[e].active {
                fem.elems[e].active = false;
                cpl.converted_volume += fem.elems[e].volume;
                count += 1;
            }
        }
        nodal_alpha(cpl, fem, node_elems);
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
    count
}

/// Nodal α by rings around the converted region: 1 on its nodes, falling by 1/`layers` per
/// ring of intact adaptive elements.
fn nodal_alpha(cpl: &mut Coupling, fem: &Fem, node_elems: &[Vec<u32>]) {
    let npe = fem.npe();
    let nn = fem.x0.len();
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
}

/// FEM weights and masses: stiffness (1 − α_c), mass ∫ρ(1 − α)N_J (elements without particles
/// keep their full mass on the nodes), and each element's step factor for its lighter nodes.
fn reweight_fem(cpl: &Coupling, fem: &mut Fem) {
    let npe = fem.npe();
    let ne = fem.elems.len();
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
}

/// Small strain sym(∇u) of the element each particle woke from, per particle (loaded
/// insertion).
type WakeStrain = Vec<Option<Matrix3<f64>>>;

/// Particle and bond weights, edge slaves, and the wake-up of the particles that come to life
/// (x, v and the rotation rate ½ curl v interpolated from their element). Returns the number
/// woken, their elements' strains, and the bond weights (NaN for bonds outside adaptive
/// bodies, which keep theirs).
fn wake_particles(
    cpl: &mut Coupling,
    fem: &Fem,
    dem: &mut Dem,
    node_elems: &[Vec<u32>],
    before: &Before,
) -> (usize, WakeStrain, Vec<f64>) {
    let npe = fem.npe();
    let was_active = &before.active;
    let mut new_alpha = vec![0.0; dem.len()];
    let mut awake = vec![false; dem.len()];
    for p in 0..dem.len() {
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
    let bond_alpha = bond_weights(cpl, fem, dem, node_elems, &new_alpha);
    // Edge particles: the dormant ends of every bond of positive weight become slaves, so that
    // the weights of the existing bonds and elements sum to one everywhere (docs/verification.md
    // §3.2: a bond of weight α left out where its element weighs 1 − α is a ghost force).
    let mut slave = vec![false; dem.len()];
    for (b, &wb) in dem.bonds.iter().zip(&bond_alpha) {
        let (i, j) = (b.i as usize, b.j as usize);
        for a in [i, j] {
            if !awake[a]
                && cpl.owner[a] != u32::MAX
                && fem.elems[cpl.owner[a] as usize].active
                && (wb > 0.0 || dem.slave[a])
            {
                slave[a] = true;
            }
        }
    }
    let dim2 = fem.dim == 2;
    let mut woken = 0;
    let mut wake_strain: WakeStrain = vec![None; dem.len()];
    for p in 0..dem.len() {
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
    (woken, wake_strain, bond_alpha)
}

/// Bond weights: α at the bond midpoint (the nodal α interpolated in the element holding it;
/// NaN for bonds outside adaptive bodies, which keep their weight).
fn bond_weights(
    cpl: &Coupling,
    fem: &Fem,
    dem: &Dem,
    node_elems: &[Vec<u32>],
    new_alpha: &[f64],
) -> Vec<f64> {
    let npe = fem.npe();
    dem.bonds
        .iter()
        .map(|b| {
            let (i, j) = (b.i as usize, b.j as usize);
            let (ei, ej) = (cpl.owner[i], cpl.owner[j]);
            if ei == u32::MAX || ej == u32::MAX {
                return f64::NAN;
            }
            let xm = 0.5 * (dem.x_ref[i] + dem.x_ref[j]);
            let adaptive = |k: usize| cpl.adaptive[k];
            let w = match nearest_element(fem, node_elems, adaptive, &[ei, ej], &xm) {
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
        .collect()
}

/// Masses: each element's α_c ρV_e goes to its carriers; integrated particles take it, the
/// others (slaves, dormant) leave it on the nodes of their element (`point_mass`).
fn assign_masses(cpl: &mut Coupling, fem: &mut Fem, dem: &mut Dem) {
    let npe = fem.npe();
    let dim2 = fem.dim == 2;
    let mut carried = vec![0.0; dem.len()];
    for e in 0..fem.elems.len() {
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
        for &(p, share) in cpl.carriers(e) {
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
    for n in 0..fem.x0.len() {
        fem.mass[n] += cpl.point_mass[n];
    }
}

/// Bond weights α at the midpoint (the tangential history rescaled with the weight), then
/// loaded insertion: a bond that comes to life here starts with the tangential force of the
/// element's strain, k_T (ε d₀)_t, as if it had been deformed with the continuum (particles
/// turning with the material spin, so that only the symmetric part acts); its normal force
/// already follows from the rest length l₀ = |d₀|. Without it the shear stress of the element
/// is released as a wave (docs/verification.md §3.6).
fn seed_bond_history(dem: &mut Dem, bond_alpha: &[f64], before: &Before, wake_strain: &WakeStrain) {
    for (bd, &w) in dem.bonds.iter_mut().zip(bond_alpha) {
        if w.is_nan() {
            continue;
        }
        if bd.weight > 0.0 {
            bd.ft *= w / bd.weight;
        }
        bd.weight = w;
    }
    let was_active = &before.active;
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
}

/// Ties and the slave list. Tied: every integrated particle of a bridge element (α < 1), and
/// every integrated particle with a bond of weight below one: on the α = 1 edge of the overlap
/// the weights of its bonds do not balance, and without a tie that ghost force has nothing to
/// take it up (docs/verification.md §3.2). A particle of a converted element is tied to the
/// active element whose closure holds it (or, failing one, to the nearest, by the linear
/// extension of its field). Also sets each particle's Gershgorin row of its tie
/// (`Dem::tie_row`).
fn rebuild_ties(cpl: &mut Coupling, fem: &Fem, dem: &mut Dem, node_elems: &[Vec<u32>]) {
    let npe = fem.npe();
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
            match nearest_element(fem, node_elems, active, &[e as u32], &dem.x_ref[p]) {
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
}

/// Stable step bound of the nodes loaded by ties (s): the Gershgorin row of the ties on the
/// node (mass-normalised) added to the largest element frequency (2/Δt_e)² around it; ∞
/// without ties.
fn tie_step_bound(cpl: &Coupling, fem: &Fem, dem: &Dem) -> f64 {
    let npe = fem.npe();
    let nn = fem.x0.len();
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
    (0..nn)
        .filter(|&j| node_row[j] > 0.0)
        .map(|j| 2.0 / (w_elem[j] + node_row[j]).sqrt())
        .fold(f64::INFINITY, f64::min)
}

/// Momentum: Σ m v over nodes and particles is kept by a uniform velocity correction of the
/// particles this batch woke or re-weighted (no other body is touched); then the batch's mass
/// and kinetic-energy changes are booked as an [`Event`] (its energy jump in the balance's
/// metric is measured by the stepper around the conversion).
#[allow(clippy::too_many_arguments)]
fn correct_momentum(
    cpl: &mut Coupling,
    fem: &Fem,
    dem: &mut Dem,
    totals: &Totals,
    before: &Before,
    time: f64,
    count: usize,
    woken: usize,
) {
    let nn = fem.x0.len();
    let integrated: Vec<usize> = (0..dem.len())
        .filter(|&p| dem.active[p] && !dem.slave[p] && dem.mass[p] > 0.0)
        .collect();
    let changed: Vec<usize> = integrated
        .iter()
        .copied()
        .filter(|&p| !before.active[p] || dem.mass[p] != before.mass[p])
        .collect();
    let p_after: Vector3<f64> = (0..nn)
        .map(|n| fem.mass[n] * fem.v[n])
        .sum::<Vector3<f64>>()
        + integrated
            .iter()
            .map(|&p| dem.mass[p] * dem.v[p])
            .sum::<Vector3<f64>>();
    let m_changed: f64 = changed.iter().map(|&p| dem.mass[p]).sum();
    if m_changed > 0.0 {
        let dv = (totals.momentum - p_after) / m_changed;
        for &p in &changed {
            dem.v[p] += dv;
        }
    }
    let m_integrated: f64 = integrated.iter().map(|&p| dem.mass[p]).sum();
    let m_after: f64 = (0..nn).map(|n| fem.mass[n]).sum::<f64>() + m_integrated;
    cpl.unassigned_mass += totals.mass - m_after;
    let k_after: f64 = (0..nn)
        .map(|n| 0.5 * fem.mass[n] * fem.v[n].norm_squared())
        .sum::<f64>()
        + integrated
            .iter()
            .map(|&p| 0.5 * dem.mass[p] * dem.v[p].norm_squared())
            .sum::<f64>();
    cpl.events.push(Event {
        time,
        elements: count,
        woken,
        energy_jump: 0.0,
        kinetic_jump: totals.kinetic - k_after,
        unassigned_mass: totals.mass - m_after,
    });
}
