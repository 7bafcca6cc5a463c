//! Conversion FEM → DEM of the queued elements, applied at the start of the subcycle after the
//! one whose trigger queued them. Its stages, in order:
//!
//! 1. [`grow_region`]: the queued elements leave the FEM assembly; the nodal weight α grows
//!    by element rings from their nodes (1 on converted elements, falling by 1/`layers` per
//!    ring); elements left with α = 1 at every node convert as well;
//! 2. [`reweight_fem`]: FEM stiffness weighted by 1 − α at the centroid, element step factors
//!    (the lumped masses ∫ρ(1 − α)N_J are summed in [`assign_masses`]);
//! 3. [`wake_particles`]: particle weights α (the nodal α interpolated at the particle), bond
//!    weights (α at the bond midpoint), edge slaves; the particles that come to life take x, v
//!    and spin from their element;
//! 4. [`assign_masses`]: each element's α_c ρV_e to its carriers (integrated particles; the
//!    others leave it on the nodes), then the nodal masses;
//! 5. [`seed_bond_history`]: bond weights set, tangential history rescaled, new bonds loaded
//!    with the element's strain (docs/verification.md, loaded insertion);
//! 6. [`rebuild_ties`]: penalty ties and the slave list, then their stable-step bound;
//! 7. [`correct_momentum`]: Σ m v restored by a uniform velocity correction of the particles
//!    whose state changed; the batch is booked as an [`Event`].
//!
//! Cost in proportion to the batch (issue 14): every stage visits only the batch's
//! [`Touched`] sets, found from the nodes whose α changed:
//! - elements: those with a node whose α changed (and the converted ones): their weight,
//!   step factor and α_c change, no other element's do;
//! - bond particles: those owned by these elements or by elements sharing a node with them.
//!   A bond's weight is α interpolated in a fixed element (the adaptive element holding its
//!   midpoint, found among its ends' owners and their node neighbours), so only bonds of these
//!   particles can change weight; their other ends join the set (their slave status may
//!   change); the particles' own α is a function of their owner's nodes;
//! - mass particles: the above and the carriers of the touched elements (their α_c ρV_e
//!   changed); mass nodes: the nodes of the touched elements and of the owners of the mass
//!   particles (point masses);
//! - tie particles: the mass particles, the ends of bonds broken since the last batch (a
//!   bridge bond's break changes its ends' edge status), and every particle tied to an
//!   element with a mass node (a tie's k and μ depend on the nodal masses). Any other tie is
//!   unchanged: its particle's mass, α and bonds, its element's activity and its nodes'
//!   masses are what they were, and these are all a tie is made of.
//!
//! The first batch of a world takes every element, particle and node as touched: it is the
//! full pass, and it builds the node → element, particle → bond and particle → carried-element
//! lists that later batches use. A checkpoint or FMU-state restore does not store them: they
//! are rebuilt from the state at the next batch, which stays local (bit-equal resumed runs).

use super::{nearest_element, Coupling, Event, Tie};
use crate::dem::Dem;
use crate::fem::Fem;
use nalgebra::{Matrix3, Vector3};
use std::sync::Arc;

/// Lists grouped by row (compressed rows), each row in the order it was filled.
#[derive(Clone, Debug, Default)]
pub struct Lists<T> {
    start: Vec<u32>,
    items: Vec<T>,
}

impl<T: Copy> Lists<T> {
    /// Groups `(row, item)` pairs by row (`0..rows`), keeping their order within a row.
    fn build(rows: usize, pairs: impl Iterator<Item = (usize, T)> + Clone) -> Self {
        let mut start = vec![0u32; rows + 1];
        for (r, _) in pairs.clone() {
            start[r + 1] += 1;
        }
        for r in 0..rows {
            start[r + 1] += start[r];
        }
        let mut fill = start.clone();
        let mut items = Vec::with_capacity(start[rows] as usize);
        let mut slots: Vec<Option<T>> = vec![None; start[rows] as usize];
        for (r, t) in pairs {
            slots[fill[r] as usize] = Some(t);
            fill[r] += 1;
        }
        items.extend(slots.into_iter().flatten());
        Lists { start, items }
    }

    /// The items of row `r`.
    pub fn of(&self, r: usize) -> &[T] {
        &self.items[self.start[r] as usize..self.start[r + 1] as usize]
    }

    fn rows(&self) -> usize {
        self.start.len().saturating_sub(1)
    }
}

/// Lists per row that can grow (rows appended, items appended or inserted in a row): the
/// per-particle lists, which the lazy packings extend.
#[derive(Clone, Debug, Default)]
struct Rows<T> {
    rows: Vec<Vec<T>>,
}

impl<T: Copy> Rows<T> {
    /// Groups `(row, item)` pairs by row (`0..rows`), keeping their order within a row.
    fn build(rows: usize, pairs: impl Iterator<Item = (usize, T)>) -> Self {
        let mut out = vec![Vec::new(); rows];
        for (r, t) in pairs {
            out[r].push(t);
        }
        Rows { rows: out }
    }

    fn of(&self, r: usize) -> &[T] {
        &self.rows[r]
    }
}

/// Node → elements (ascending element index).
pub type NodeElems = Lists<u32>;

/// Node → elements adjacency of the whole mesh.
fn node_elements(fem: &Fem) -> NodeElems {
    let npe = fem.npe();
    let it = fem
        .elems
        .iter()
        .enumerate()
        .flat_map(move |(e, el)| (0..npe).map(move |k| (el.nodes[k] as usize, e as u32)));
    Lists::build(fem.x0.len(), it)
}

/// A set of indices with O(1) membership, cleared in O(its size).
#[derive(Clone, Debug, Default)]
struct Set {
    mark: Vec<bool>,
    list: Vec<usize>,
}

impl Set {
    fn new(n: usize) -> Self {
        Set {
            mark: vec![false; n],
            list: Vec::new(),
        }
    }

    fn insert(&mut self, i: usize) -> bool {
        if self.mark[i] {
            return false;
        }
        self.mark[i] = true;
        self.list.push(i);
        true
    }

    fn has(&self, i: usize) -> bool {
        self.mark[i]
    }

    fn clear(&mut self) {
        for &i in &self.list {
            self.mark[i] = false;
        }
        self.list.clear();
    }

    fn fill(&mut self, n: usize) {
        self.clear();
        for i in 0..n {
            self.insert(i);
        }
    }

    /// The members in ascending order.
    fn sorted(&mut self) -> &[usize] {
        self.list.sort_unstable();
        &self.list
    }
}

/// The topology the conversion walks: built once, grown with the lazy packings.
#[derive(Clone, Debug)]
struct Topology {
    node_elems: NodeElems,
    /// Particle → its bonds (ascending bond index).
    part_bonds: Rows<u32>,
    /// Particle → (element, share) of the elements it carries mass for (ascending element).
    carried_by: Rows<(u32, f64)>,
    /// (nodes, elements, particles, bonds) it was built for.
    sizes: [usize; 4],
}

/// The batch's touched sets (see the module's documentation).
#[derive(Clone, Debug, Default)]
struct Touched {
    /// Nodes whose α changed.
    alpha_nodes: Set,
    /// Elements with a node whose α changed, and the converted ones.
    elems: Set,
    /// Those and the elements sharing a node with them.
    near: Set,
    /// Particles whose weight, bonds, activity or slave status may change.
    bond_parts: Set,
    /// Bonds whose weight may change.
    bonds: Set,
    /// Particles whose mass may change (bond particles and carriers of touched elements).
    mass_parts: Set,
    /// Nodes whose mass may change.
    mass_nodes: Set,
    /// Particles whose tie or slave entry is rebuilt.
    tie_parts: Set,
}

/// Caches of the local conversion: the topology, and per-particle and per-node values that
/// untouched entities keep from batch to batch. Not serialized: rebuilt by a full pass.
#[derive(Clone, Debug)]
pub struct Local {
    topo: Arc<Topology>,
    /// Per particle: Σ α_c ρV_e·share over the elements it carries (kg).
    carried: Vec<f64>,
    /// Per node: the largest element frequency (2c/(f_e L_e))² of its active elements.
    w_elem: Vec<f64>,
    /// Per node scratch: the ties' Gershgorin rows (zero between batches).
    node_row: Vec<f64>,
    /// Per particle scratch: new α, awake (valid on the bond particles of a batch).
    new_alpha: Vec<f64>,
    awake: Vec<bool>,
    /// Per bond scratch: new weight (valid on the touched bonds of a batch).
    bond_alpha: Vec<f64>,
    /// Per particle scratch: strain of the element it woke from (loaded insertion).
    wake_strain: Vec<Option<Matrix3<f64>>>,
    sets: Touched,
}

impl Local {
    fn new(fem: &Fem, dem: &Dem, cpl: &Coupling) -> Self {
        let (nn, ne, np, nb) = (fem.x0.len(), fem.elems.len(), dem.len(), dem.bonds.len());
        let part_bonds = Rows::build(
            np,
            dem.bonds
                .iter()
                .enumerate()
                .flat_map(|(k, b)| [(b.i as usize, k as u32), (b.j as usize, k as u32)]),
        );
        let carried_by = Rows::build(
            np,
            (0..ne).flat_map(|e| {
                cpl.carriers(e)
                    .iter()
                    .map(move |&(p, share)| (p as usize, (e as u32, share)))
            }),
        );
        let topo = Topology {
            node_elems: node_elements(fem),
            part_bonds,
            carried_by,
            sizes: [nn, ne, np, nb],
        };
        Local {
            topo: Arc::new(topo),
            carried: vec![0.0; np],
            w_elem: vec![0.0; nn],
            node_row: vec![0.0; nn],
            new_alpha: vec![0.0; np],
            awake: vec![false; np],
            bond_alpha: vec![f64::NAN; nb],
            wake_strain: vec![None; np],
            sets: Touched {
                alpha_nodes: Set::new(nn),
                elems: Set::new(ne),
                near: Set::new(ne),
                bond_parts: Set::new(np),
                bonds: Set::new(nb),
                mass_parts: Set::new(np),
                mass_nodes: Set::new(nn),
                tie_parts: Set::new(np),
            },
        }
    }

    /// The per-particle carried masses and per-node element frequencies of the current state
    /// (what the batches keep up to date), after a restore.
    fn restore(&mut self, cpl: &Coupling, fem: &Fem, dem: &Dem) {
        let topo = self.topo.clone();
        for p in 0..dem.len() {
            self.carried[p] = carried_mass(cpl, fem, &topo, p);
        }
        for n in 0..fem.x0.len() {
            refresh_w_elem(fem, &topo, self, n);
        }
    }

    fn fits(&self, fem: &Fem, dem: &Dem) -> bool {
        self.topo.sizes == [fem.x0.len(), fem.elems.len(), dem.len(), dem.bonds.len()]
            && self.topo.node_elems.rows() == fem.x0.len()
    }

    /// Whether the caches can be grown to the current state: same mesh, particles and bonds
    /// only appended since they were built (the lazy packings).
    fn can_grow(&self, fem: &Fem, dem: &Dem) -> bool {
        let [nn, ne, np, nb] = self.topo.sizes;
        nn == fem.x0.len()
            && ne == fem.elems.len()
            && self.topo.node_elems.rows() == nn
            && np <= dem.len()
            && nb <= dem.bonds.len()
    }

    /// Extends the caches to the particles and bonds created since they were built, and to the
    /// carriers set for the elements `carriers` (their particles, new or old, carry for them
    /// now): the same lists a build from scratch makes (bonds ascending, carried elements
    /// ascending). Returns the particles whose mass or status the next batch must decide: the
    /// new ones and the old carriers of those elements.
    fn grow(&mut self, cpl: &Coupling, fem: &Fem, dem: &Dem, carriers: &[u32]) -> Vec<usize> {
        let [_, _, np0, nb0] = self.topo.sizes;
        let (np, nb) = (dem.len(), dem.bonds.len());
        let topo = Arc::make_mut(&mut self.topo);
        topo.part_bonds.rows.resize(np, Vec::new());
        topo.carried_by.rows.resize(np, Vec::new());
        for (k, b) in dem.bonds.iter().enumerate().skip(nb0) {
            topo.part_bonds.rows[b.i as usize].push(k as u32);
            topo.part_bonds.rows[b.j as usize].push(k as u32);
        }
        let mut extra: Vec<usize> = (np0..np).collect();
        for &e in carriers {
            for &(p, share) in cpl.carriers(e as usize) {
                let row = &mut topo.carried_by.rows[p as usize];
                if row.iter().any(|c| c.0 == e) {
                    continue;
                }
                let at = row.partition_point(|c| c.0 < e);
                row.insert(at, (e, share));
                if (p as usize) < np0 {
                    extra.push(p as usize);
                }
            }
        }
        topo.sizes = [fem.x0.len(), fem.elems.len(), np, nb];
        self.carried.resize(np, 0.0);
        for &p in &extra {
            self.carried[p] = carried_mass(cpl, fem, &self.topo, p);
        }
        self.new_alpha.resize(np, 0.0);
        self.awake.resize(np, false);
        self.bond_alpha.resize(nb, f64::NAN);
        self.wake_strain.resize(np, None);
        for set in [
            &mut self.sets.bond_parts,
            &mut self.sets.mass_parts,
            &mut self.sets.tie_parts,
        ] {
            set.mark.resize(np, false);
        }
        self.sets.bonds.mark.resize(nb, false);
        extra.sort_unstable();
        extra.dedup();
        extra
    }
}

/// Momentum (kg m/s), mass (kg), kinetic energy (J) and first moment Σ m x (kg m) of a set of
/// nodes and integrated particles.
#[derive(Clone, Copy)]
struct Totals {
    momentum: Vector3<f64>,
    mass: f64,
    kinetic: f64,
    moment: Vector3<f64>,
}

impl Totals {
    fn of(fem: &Fem, dem: &Dem, nodes: &[usize], parts: &[usize]) -> Self {
        let mut t = Totals {
            momentum: Vector3::zeros(),
            mass: 0.0,
            kinetic: 0.0,
            moment: Vector3::zeros(),
        };
        for &n in nodes {
            let m = fem.mass[n];
            t.momentum += m * fem.v[n];
            t.mass += m;
            t.kinetic += 0.5 * m * fem.v[n].norm_squared();
            t.moment += m * (fem.x0[n] + fem.u[n]);
        }
        for &p in parts.iter().filter(|&&p| dem.active[p] && !dem.slave[p]) {
            let m = dem.mass[p];
            t.momentum += m * dem.v[p];
            t.mass += m;
            t.kinetic += 0.5 * m * dem.v[p].norm_squared();
            t.moment += m * dem.x[p];
        }
        t
    }
}

/// Applies the queued conversions at time `time`. Returns the number of elements converted
/// (queued ones and those left with α = 1 at every node). The DEM neighbour list is not
/// rebuilt here: the caller does it (woken particles clear `Dem::x_build`).
pub fn convert(cpl: &mut Coupling, fem: &mut Fem, dem: &mut Dem, time: f64) -> usize {
    let np_before = dem.len();
    let carriers = super::lazy::materialise(cpl, fem, dem);
    if cpl.queue.is_empty() {
        return 0;
    }
    let queue = std::mem::take(&mut cpl.queue);
    // The first batch of a world is a full pass (bond weights, ties and slaves are set for the
    // first time). After a restore the caches are rebuilt from the state and the batch stays
    // local, so a resumed run repeats the uninterrupted one bit for bit.
    let mut extra: Vec<usize> = Vec::new();
    let (mut loc, full) = match cpl.local.take() {
        // Particles or bonds were created since the last batch (lazy packings), or elements got
        // their carriers (a siteless element's may be an existing particle, with nothing
        // created): the caches grow with them, and the new particles (and the old carriers of
        // newly carried elements) join the batch's touched sets, so that a new particle of an
        // element already in the bridge is decided as a full pass would.
        Some(mut l) if l.can_grow(fem, dem) => {
            if !l.fits(fem, dem) || !carriers.is_empty() {
                extra = l.grow(cpl, fem, dem, &carriers);
            }
            (l, false)
        }
        Some(_) => (Local::new(fem, dem, cpl), true),
        None => {
            let mut l = Local::new(fem, dem, cpl);
            let full = cpl.events.is_empty();
            if !full {
                l.restore(cpl, fem, dem);
                // What the grown caches of the uninterrupted run would add to the batch: the
                // particles just created and the old carriers of newly carried elements.
                extra = (np_before..dem.len()).collect();
                for &e in &carriers {
                    for &(p, _) in cpl.carriers(e as usize) {
                        if (p as usize) < np_before {
                            extra.push(p as usize);
                        }
                    }
                }
                extra.sort_unstable();
                extra.dedup();
            }
            (l, full)
        }
    };
    let topo = loc.topo.clone();
    let mut sets = std::mem::take(&mut loc.sets);
    let mut converted = Vec::new();
    let count = grow_region(
        cpl,
        fem,
        &topo,
        queue,
        &mut sets.alpha_nodes,
        &mut converted,
    );
    find_touched(cpl, fem, dem, &topo, &mut sets, &converted, &extra, full);
    let nodes = sets.mass_nodes.sorted().to_vec();
    let parts = sets.mass_parts.sorted().to_vec();
    let before = Totals::of(fem, dem, &nodes, &parts);
    let was: Vec<(bool, f64)> = parts
        .iter()
        .map(|&p| (dem.active[p], dem.mass[p]))
        .collect();
    reweight_fem(cpl, fem, sets.elems.sorted());
    fem.drop_from_gather(&converted);
    let woken = wake_particles(cpl, fem, dem, &topo, &mut loc, &mut sets);
    assign_masses(cpl, fem, dem, &topo, &mut loc, &mut sets);
    seed_bond_history(dem, &topo, &loc, &mut sets);
    clear_wake_strain(&mut loc, &sets);
    rebuild_ties(cpl, fem, dem, &topo, &mut sets, full);
    for &e in sets.elems.sorted() {
        for &n in &fem.elems[e].nodes[..fem.npe()] {
            refresh_w_elem(fem, &topo, &mut loc, n as usize);
        }
    }
    cpl.dt_ties = tie_step_bound(cpl, fem, dem, &mut loc);
    let mut m_batch = 0.0;
    let mut size = 0.0;
    for &e in &converted {
        let el = &fem.elems[e];
        m_batch += fem.materials[el.material as usize].density * el.volume;
        size += el.length;
    }
    let batch = Batch {
        time,
        count,
        woken,
        mass: m_batch,
        size: size / converted.len().max(1) as f64,
    };
    correct_momentum(cpl, fem, dem, &before, &nodes, &parts, &was, &batch);
    // The shadow kinetic energy of the next balance starts from the new masses.
    dem.update_rotation_flag();
    cpl.region = Some(batch_region(
        cpl,
        fem,
        &topo,
        &sets.alpha_nodes.list,
        &converted,
    ));
    sets.clear_all();
    loc.sets = sets;
    cpl.local = Some(loc);
    count
}

/// Element rings of buffer around a batch's changed elements in its stable-step region.
const REGION_RINGS: usize = 2;

/// The region of a batch for the local stable-step estimate: the converted elements and those
/// with a node whose α changed, grown by `REGION_RINGS` element rings; its nodes, the elements
/// touching them, and the particles owned by the grown set or tied to one of its elements.
fn batch_region(
    cpl: &Coupling,
    fem: &Fem,
    topo: &Topology,
    alpha_nodes: &[usize],
    converted: &[usize],
) -> super::spectral::Region {
    let npe = fem.npe();
    let mut emark = vec![false; fem.elems.len()];
    let mut elems: Vec<usize> = Vec::new();
    let mut add = |e: usize, elems: &mut Vec<usize>| {
        if !emark[e] {
            emark[e] = true;
            elems.push(e);
        }
    };
    for &e in converted {
        add(e, &mut elems);
    }
    for &n in alpha_nodes {
        for &e in topo.node_elems.of(n) {
            add(e as usize, &mut elems);
        }
    }
    let mut from = 0;
    for _ in 0..REGION_RINGS {
        let to = elems.len();
        for i in from..to {
            let e = elems[i];
            for &n in &fem.elems[e].nodes[..npe] {
                for &k in topo.node_elems.of(n as usize) {
                    add(k as usize, &mut elems);
                }
            }
        }
        from = to;
    }
    let grown = elems.len();
    let mut nmark = vec![false; fem.x0.len()];
    let mut nodes: Vec<u32> = Vec::new();
    for &e in &elems[..grown] {
        for &n in &fem.elems[e].nodes[..npe] {
            if !nmark[n as usize] {
                nmark[n as usize] = true;
                nodes.push(n);
            }
        }
    }
    for i in 0..nodes.len() {
        for &k in topo.node_elems.of(nodes[i] as usize) {
            add(k as usize, &mut elems);
        }
    }
    let mut parts: Vec<u32> = Vec::new();
    for &e in &elems[..grown] {
        parts.extend_from_slice(cpl.owned_by(e));
    }
    let mut gmark = vec![false; fem.elems.len()];
    for &e in &elems[..grown] {
        gmark[e] = true;
    }
    parts.extend(
        cpl.ties
            .iter()
            .filter(|t| gmark[t.elem as usize])
            .map(|t| t.p),
    );
    parts.sort_unstable();
    parts.dedup();
    nodes.sort_unstable();
    let mut elems: Vec<u32> = elems.into_iter().map(|e| e as u32).collect();
    elems.sort_unstable();
    super::spectral::Region {
        nodes,
        parts,
        elems,
    }
}

impl Touched {
    fn clear_all(&mut self) {
        self.alpha_nodes.clear();
        self.elems.clear();
        self.near.clear();
        self.bond_parts.clear();
        self.bonds.clear();
        self.mass_parts.clear();
        self.mass_nodes.clear();
        self.tie_parts.clear();
    }
}

/// The batch's touched sets from the nodes whose α changed (every entity on a full pass), and
/// the particles `extra` (created since the last batch, or carrying for a new element).
#[allow(clippy::too_many_arguments)]
fn find_touched(
    cpl: &Coupling,
    fem: &Fem,
    dem: &mut Dem,
    topo: &Topology,
    s: &mut Touched,
    converted: &[usize],
    extra: &[usize],
    full: bool,
) {
    let npe = fem.npe();
    let (nn, ne, np, nb) = (fem.x0.len(), fem.elems.len(), dem.len(), dem.bonds.len());
    let broken = std::mem::take(&mut dem.broken_since);
    if full {
        s.elems.fill(ne);
        s.near.fill(ne);
        s.bond_parts.fill(np);
        s.bonds.fill(nb);
        s.mass_parts.fill(np);
        s.mass_nodes.fill(nn);
        s.tie_parts.fill(np);
        return;
    }
    for &e in converted {
        s.elems.insert(e);
    }
    for &n in &s.alpha_nodes.list {
        for &e in topo.node_elems.of(n) {
            s.elems.insert(e as usize);
        }
    }
    for &e in &s.elems.list {
        s.near.insert(e);
        for &n in &fem.elems[e].nodes[..npe] {
            for &k in topo.node_elems.of(n as usize) {
                s.near.insert(k as usize);
            }
        }
    }
    for &e in &s.near.list {
        for &p in cpl.owned_by(e) {
            s.bond_parts.insert(p as usize);
        }
    }
    for &p in extra {
        s.bond_parts.insert(p);
    }
    let owners: Vec<usize> = s.bond_parts.list.clone();
    for p in owners {
        for &b in topo.part_bonds.of(p) {
            if s.bonds.insert(b as usize) {
                let bd = &dem.bonds[b as usize];
                s.bond_parts.insert(bd.i as usize);
                s.bond_parts.insert(bd.j as usize);
            }
        }
    }
    for &p in &s.bond_parts.list {
        s.mass_parts.insert(p);
    }
    for &e in &s.elems.list {
        for &(p, _) in cpl.carriers(e) {
            s.mass_parts.insert(p as usize);
        }
    }
    for &e in &s.elems.list {
        for &n in &fem.elems[e].nodes[..npe] {
            s.mass_nodes.insert(n as usize);
        }
    }
    for &p in &s.mass_parts.list {
        let o = cpl.owner[p];
        if o != u32::MAX {
            for &n in &fem.elems[o as usize].nodes[..npe] {
                s.mass_nodes.insert(n as usize);
            }
        }
        s.tie_parts.insert(p);
    }
    for b in broken {
        let bd = &dem.bonds[b as usize];
        s.tie_parts.insert(bd.i as usize);
        s.tie_parts.insert(bd.j as usize);
    }
    for t in &cpl.ties {
        let el = &fem.elems[t.elem as usize];
        if el.nodes[..npe]
            .iter()
            .any(|&n| s.mass_nodes.has(n as usize))
        {
            s.tie_parts.insert(t.p as usize);
        }
    }
}

/// Per node: the largest (2c/(f_e L_e))² of its active elements.
fn refresh_w_elem(fem: &Fem, topo: &Topology, loc: &mut Local, n: usize) {
    let mut w: f64 = 0.0;
    for &e in topo.node_elems.of(n) {
        let el = &fem.elems[e as usize];
        if !el.active {
            continue;
        }
        let c = fem.materials[el.material as usize].wave_speed;
        let we = 2.0 * c / (el.dt_factor * el.length);
        w = w.max(we * we);
    }
    loc.w_elem[n] = w;
}

/// Converts the queued elements, grows the nodal α by rings around them, and repeats with the
/// elements left with α = 1 at every node (zero FEM weight) until none is left. Collects the
/// nodes whose α changed and the converted elements. Returns the number converted.
fn grow_region(
    cpl: &mut Coupling,
    fem: &mut Fem,
    topo: &Topology,
    queue: Vec<u32>,
    changed: &mut Set,
    converted: &mut Vec<usize>,
) -> usize {
    let npe = fem.npe();
    let mut now: Vec<usize> = queue.iter().map(|&e| e as usize).collect();
    let mut count = 0;
    loop {
        let mut seeds = Vec::new();
        for &e in &now {
            if fem.elems[e].active {
                fem.elems[e].active = false;
                cpl.converted_volume += fem.elems[e].volume;
                count += 1;
                converted.push(e);
                if cpl.adaptive[e] {
                    seeds.extend(fem.elems[e].nodes[..npe].iter().map(|&n| n as usize));
                }
            }
        }
        let first = changed.list.len();
        spread_alpha(cpl, fem, topo, &seeds, changed);
        let mut next: Vec<usize> = Vec::new();
        for &n in &changed.list[first..] {
            for &e in topo.node_elems.of(n) {
                let el = &fem.elems[e as usize];
                if el.active
                    && cpl.adaptive[e as usize]
                    && el.nodes[..npe]
                        .iter()
                        .all(|&m| cpl.alpha[m as usize] >= 1.0)
                {
                    next.push(e as usize);
                }
            }
        }
        next.sort_unstable();
        next.dedup();
        if next.is_empty() {
            break;
        }
        now = next;
    }
    count
}

/// Nodal α by rings around the converted region: 1 on its nodes, falling by 1/`layers` per
/// ring of intact adaptive elements. α only grows (a ring distance only shrinks when elements
/// convert: their nodes become sources), so the new α is a breadth-first search from the
/// nodes that became sources, through the intact adaptive elements, that stops where it no
/// longer lowers a node's ring distance (read back from its α) — the same values as the search
/// from the whole converted region.
fn spread_alpha(
    cpl: &mut Coupling,
    fem: &Fem,
    topo: &Topology,
    seeds: &[usize],
    changed: &mut Set,
) {
    let npe = fem.npe();
    let layers = cpl.layers;
    let dist = |a: f64| -> usize {
        if a >= 1.0 {
            0
        } else if a <= 0.0 {
            layers
        } else {
            ((1.0 - a) * layers as f64).round() as usize
        }
    };
    let mut ring: Vec<usize> = Vec::new();
    for &n in seeds {
        if dist(cpl.alpha[n]) > 0 {
            cpl.alpha[n] = 1.0;
            changed.insert(n);
            ring.push(n);
        }
    }
    for d in 1..layers {
        let mut next = Vec::new();
        for &n in &ring {
            for &e in topo.node_elems.of(n) {
                let el = &fem.elems[e as usize];
                if !el.active || !cpl.adaptive[e as usize] {
                    continue;
                }
                for &m in &el.nodes[..npe] {
                    let m = m as usize;
                    if dist(cpl.alpha[m]) > d {
                        cpl.alpha[m] = (1.0 - d as f64 / layers as f64).max(0.0);
                        changed.insert(m);
                        next.push(m);
                    }
                }
            }
        }
        ring = next;
    }
}

/// Element `e`'s lumped mass ∫ρ(1 − α)N_J on its local node `j` (kg; 0 if inactive).
fn element_node_mass(cpl: &Coupling, fem: &Fem, e: usize, j: usize) -> f64 {
    let npe = fem.npe();
    let el = &fem.elems[e];
    if !el.active {
        return 0.0;
    }
    let cint = if fem.dim == 2 { 1.0 / 12.0 } else { 1.0 / 20.0 };
    let rho_v = fem.materials[el.material as usize].density * el.volume;
    // ∫(1 − α) N_J = Σ_I (1 − α_I) ∫N_I N_J, ∫N_I N_J = V (1 + δ_IJ)·cint.
    let mut s = 0.0;
    for i in 0..npe {
        let a = if cpl.adaptive[e] {
            cpl.alpha[el.nodes[i] as usize]
        } else {
            0.0
        };
        s += (1.0 - a) * if i == j { 2.0 } else { 1.0 };
    }
    rho_v * cint * s
}

/// FEM weights of the touched elements: stiffness (1 − α_c) and the step factor for their
/// lighter nodes.
fn reweight_fem(cpl: &Coupling, fem: &mut Fem, elems: &[usize]) {
    let npe = fem.npe();
    for &e in elems {
        let el = &fem.elems[e];
        if !el.active {
            continue;
        }
        let rho_v = fem.materials[el.material as usize].density * el.volume;
        let ac = el.nodes[..npe]
            .iter()
            .map(|&n| {
                if cpl.adaptive[e] {
                    cpl.alpha[n as usize]
                } else {
                    0.0
                }
            })
            .sum::<f64>()
            / npe as f64;
        let w = 1.0 - ac;
        let mut factor: f64 = 1.0;
        for j in 0..npe {
            let mj = element_node_mass(cpl, fem, e, j);
            // The element step assumes nodal masses w ρV/n against stiffness w K_e.
            if w > 0.0 {
                factor = factor.min((mj / (w * rho_v / npe as f64)).sqrt());
            }
        }
        let el = &mut fem.elems[e];
        el.weight = if cpl.adaptive[e] { w } else { 1.0 };
        el.dt_factor = factor.min(1.0);
    }
}

/// Particle and bond weights, edge slaves, and the wake-up of the particles that come to life
/// (x, v and the rotation rate ½ curl v interpolated from their element), over the bond
/// particles. Returns the number woken; their elements' strains go to `loc.wake_strain`, the
/// bond weights to `loc.bond_alpha` (NaN for bonds outside adaptive bodies, which keep
/// theirs).
fn wake_particles(
    cpl: &mut Coupling,
    fem: &Fem,
    dem: &mut Dem,
    topo: &Topology,
    loc: &mut Local,
    s: &mut Touched,
) -> usize {
    let npe = fem.npe();
    let parts = s.bond_parts.sorted().to_vec();
    for &p in &parts {
        let e = cpl.owner[p];
        loc.wake_strain[p] = None;
        if e == u32::MAX {
            loc.awake[p] = false;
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
        loc.new_alpha[p] = a;
        // α never decreases; a particle integrated once stays integrated.
        loc.awake[p] = a >= cpl.alpha_min || (dem.active[p] && !dem.slave[p]);
    }
    for &b in s.bonds.sorted() {
        loc.bond_alpha[b] = bond_weight(cpl, fem, dem, topo, loc, b);
    }
    // Edge particles: the dormant ends of every bond of positive weight become slaves, so that
    // the weights of the existing bonds and elements sum to one everywhere (docs/verification.md
    // §3.2: a bond of weight α left out where its element weighs 1 − α is a ghost force).
    let dim2 = fem.dim == 2;
    let mut woken = 0;
    for &p in &parts {
        if cpl.owner[p] == u32::MAX {
            continue;
        }
        let e = cpl.owner[p] as usize;
        let mut slave = false;
        if !loc.awake[p] && fem.elems[e].active {
            for &b in topo.part_bonds.of(p) {
                let wb = if s.bonds.has(b as usize) {
                    loc.bond_alpha[b as usize]
                } else {
                    let bd = &dem.bonds[b as usize];
                    if cpl.owner[bd.i as usize] == u32::MAX || cpl.owner[bd.j as usize] == u32::MAX
                    {
                        f64::NAN
                    } else {
                        bd.weight
                    }
                };
                if wb > 0.0 || dem.slave[p] {
                    slave = true;
                    break;
                }
            }
        }
        let now = loc.awake[p] || slave;
        if now && !dem.active[p] {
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
            loc.wake_strain[p] = Some(0.5 * (hu + hu.transpose()));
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
            // A particle on a supported face takes its support (all components, or those of
            // a roller or symmetry plane: `dem::supports`).
            let held = crate::dem::support_of_woken(fem, e, &cpl.bary[p], dem.radius[p]);
            dem.take_support(p, held);
        }
        dem.slave[p] = slave && !loc.awake[p];
        cpl.palpha[p] = if dem.slave[p] { 0.0 } else { loc.new_alpha[p] };
    }
    woken
}

/// Bond `b`'s weight: α at its midpoint (the nodal α interpolated in the element holding it;
/// NaN for bonds outside adaptive bodies, which keep their weight). Needs `loc.new_alpha` of
/// both ends (every end of a touched bond is a bond particle).
fn bond_weight(
    cpl: &Coupling,
    fem: &Fem,
    dem: &Dem,
    topo: &Topology,
    loc: &Local,
    b: usize,
) -> f64 {
    let npe = fem.npe();
    let bd = &dem.bonds[b];
    let (i, j) = (bd.i as usize, bd.j as usize);
    let (ei, ej) = (cpl.owner[i], cpl.owner[j]);
    if ei == u32::MAX || ej == u32::MAX {
        return f64::NAN;
    }
    let xm = 0.5 * (dem.x_ref[i] + dem.x_ref[j]);
    let adaptive = |k: usize| cpl.adaptive[k];
    let w = match nearest_element(fem, &topo.node_elems, adaptive, &[ei, ej], &xm) {
        Some((e, n, min)) if min >= -1e-9 => (0..npe)
            .map(|k| n[k] * cpl.alpha[fem.elems[e].nodes[k] as usize])
            .sum::<f64>(),
        _ => 0.5 * (loc.new_alpha[i] + loc.new_alpha[j]),
    };
    // Round-off of Σ N_k α_k must not make a pure-DEM bond a bridge bond.
    if w > 1.0 - 1e-12 {
        1.0
    } else if w < 1e-12 {
        0.0
    } else {
        w
    }
}

/// α_c of element `e` (1 once converted).
fn element_alpha(cpl: &Coupling, fem: &Fem, e: usize) -> f64 {
    let npe = fem.npe();
    let el = &fem.elems[e];
    if !el.active {
        1.0
    } else {
        el.nodes[..npe]
            .iter()
            .map(|&n| cpl.alpha[n as usize])
            .sum::<f64>()
            / npe as f64
    }
}

/// Σ α_c ρV_e·share over the elements particle `p` carries (kg), elements ascending.
fn carried_mass(cpl: &Coupling, fem: &Fem, topo: &Topology, p: usize) -> f64 {
    let mut c = 0.0;
    for &(e, share) in topo.carried_by.of(p) {
        let e = e as usize;
        let ac = element_alpha(cpl, fem, e);
        if ac <= 0.0 {
            continue;
        }
        let el = &fem.elems[e];
        let me = fem.materials[el.material as usize].density * el.volume;
        c += ac * me * share;
    }
    c
}

/// Masses: each element's α_c ρV_e goes to its carriers; integrated particles take it, the
/// others (slaves, dormant) leave it on the nodes of their element (`point_mass`). Then the
/// nodal masses of the mass nodes: Σ over their elements of ∫ρ(1 − α)N_J plus the point mass
/// (summed in the order of a full pass: elements ascending, then particles ascending).
fn assign_masses(
    cpl: &mut Coupling,
    fem: &mut Fem,
    dem: &mut Dem,
    topo: &Topology,
    loc: &mut Local,
    s: &mut Touched,
) {
    let npe = fem.npe();
    let dim2 = fem.dim == 2;
    for &p in s.mass_parts.sorted() {
        let c = carried_mass(cpl, fem, topo, p);
        loc.carried[p] = c;
        if cpl.owner[p] == u32::MAX {
            continue;
        }
        let integrated = dem.active[p] && !dem.slave[p];
        dem.mass[p] = if integrated { c } else { 0.0 };
        let r = dem.radius[p];
        dem.inertia[p] = if dim2 { 0.5 } else { 0.4 } * dem.mass[p] * r * r;
    }
    let mut contrib: Vec<(usize, f64)> = Vec::new();
    for &n in s.mass_nodes.sorted() {
        contrib.clear();
        let mut m = 0.0;
        for &e in topo.node_elems.of(n) {
            let e = e as usize;
            let el = &fem.elems[e];
            let Some(k) = el.nodes[..npe].iter().position(|&x| x as usize == n) else {
                continue;
            };
            m += element_node_mass(cpl, fem, e, k);
            for &p in cpl.owned_by(e) {
                let p = p as usize;
                if (dem.slave[p] || !dem.active[p]) && loc.carried[p] > 0.0 {
                    contrib.push((p, cpl.bary[p][k] * loc.carried[p]));
                }
            }
        }
        contrib.sort_unstable_by_key(|c| c.0);
        let pm = contrib.iter().fold(0.0, |a, c| a + c.1);
        cpl.point_mass[n] = pm;
        fem.mass[n] = m + pm;
    }
}

/// Bond weights α at the midpoint (the tangential history rescaled with the weight), then
/// loaded insertion: a bond that comes to life here starts with the tangential force of the
/// element's strain, k_T (ε d₀)_t, as if it had been deformed with the continuum (particles
/// turning with the material spin, so that only the symmetric part acts); its normal force
/// already follows from the rest length l₀ = |d₀|. Without it the shear stress of the element
/// is released as a wave (docs/verification.md §3.6).
fn seed_bond_history(dem: &mut Dem, topo: &Topology, loc: &Local, s: &mut Touched) {
    for &b in s.bonds.sorted() {
        let w = loc.bond_alpha[b];
        let bd = &mut dem.bonds[b];
        if w.is_nan() {
            continue;
        }
        if bd.weight > 0.0 {
            bd.ft *= w / bd.weight;
        }
        bd.weight = w;
    }
    // A bond is new when an end woke in this batch (its strain is set) and the other was
    // asleep before: both ends are bond particles.
    for &p in s.bond_parts.sorted() {
        if loc.wake_strain[p].is_none() {
            continue;
        }
        for &b in topo.part_bonds.of(p) {
            let b = b as usize;
            let (i, j) = (dem.bonds[b].i as usize, dem.bonds[b].j as usize);
            let q = if i == p { j } else { i };
            // Visit each bond once: from its lower woken end.
            if loc.wake_strain[q].is_some() && q < p {
                continue;
            }
            let bd = &dem.bonds[b];
            if bd.broken || !(dem.active[i] && dem.active[j]) {
                continue;
            }
            let eps = match (loc.wake_strain[i], loc.wake_strain[j]) {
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
            let bd = &mut dem.bonds[b];
            bd.ft = (du - du.dot(&n) * n) * (bd.ks * bd.weight);
        }
    }
}

/// Forgets the batch's wake strains (so no stale one is read by a later batch).
fn clear_wake_strain(loc: &mut Local, s: &Touched) {
    for &p in &s.bond_parts.list {
        loc.wake_strain[p] = None;
    }
}

/// Ties and the slave list of the tie particles (the others keep theirs; see the module's
/// documentation). Tied: every integrated particle of a bridge element (α < 1), and every
/// integrated particle with a bond of weight below one: on the α = 1 edge of the overlap the
/// weights of its bonds do not balance, and without a tie that ghost force has nothing to take
/// it up (docs/verification.md §3.2). A particle of a converted element is tied to the active
/// element whose closure holds it (or, failing one, to the nearest, by the linear extension of
/// its field). Also sets each tie particle's Gershgorin row of its tie (`Dem::tie_row`). Both
/// lists stay sorted by particle, as a full pass makes them.
fn rebuild_ties(
    cpl: &mut Coupling,
    fem: &Fem,
    dem: &mut Dem,
    topo: &Topology,
    s: &mut Touched,
    full: bool,
) {
    let npe = fem.npe();
    // Particles only get appended (lazy packings): the rows of the others stay.
    dem.tie_row.resize(dem.len(), 0.0);
    if full {
        cpl.ties.clear();
        cpl.slaves.clear();
    } else {
        let tp = &s.tie_parts;
        cpl.ties.retain(|t| !tp.has(t.p as usize));
        cpl.slaves.retain(|sl| !tp.has(sl.0 as usize));
    }
    let (n_ties, n_slaves) = (cpl.ties.len(), cpl.slaves.len());
    for &p in s.tie_parts.sorted() {
        dem.tie_row[p] = 0.0;
        if cpl.owner[p] == u32::MAX || !dem.active[p] {
            continue;
        }
        let e = cpl.owner[p] as usize;
        if dem.slave[p] {
            cpl.slaves.push((p as u32, e as u32));
            continue;
        }
        let bridge = fem.elems[e].active && cpl.palpha[p] < 1.0;
        let edge = || {
            topo.part_bonds.of(p).iter().any(|&b| {
                let b = &dem.bonds[b as usize];
                !b.broken
                    && b.weight > 0.0
                    && b.weight < 1.0
                    && dem.active[b.i as usize]
                    && dem.active[b.j as usize]
            })
        };
        if !(bridge || edge()) || dem.mass[p] <= 0.0 {
            continue;
        }
        let (e, n) = if fem.elems[e].active {
            (e, cpl.bary[p])
        } else {
            let active = |k: usize| fem.elems[k].active && cpl.adaptive[k];
            match nearest_element(fem, &topo.node_elems, active, &[e as u32], &dem.x_ref[p]) {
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
        dem.tie_row[p] = row;
        cpl.ties.push(Tie {
            p: p as u32,
            elem: e as u32,
            n,
            k,
        });
    }
    if cpl.ties.len() > n_ties && n_ties > 0 {
        cpl.ties.sort_by_key(|t| t.p);
    }
    if cpl.slaves.len() > n_slaves && n_slaves > 0 {
        cpl.slaves.sort_by_key(|sl| sl.0);
    }
}

/// Stable step bound of the nodes loaded by ties (s): the Gershgorin row of the ties on the
/// node (mass-normalised) added to the largest element frequency (2/Δt_e)² around it (kept
/// per node, refreshed on the touched elements' nodes); ∞ without ties. Visits the ties only
/// (they live in the overlap).
fn tie_step_bound(cpl: &Coupling, fem: &Fem, dem: &Dem, loc: &mut Local) -> f64 {
    let npe = fem.npe();
    let mut loaded: Vec<usize> = Vec::new();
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
            let n = el.nodes[j] as usize;
            if loc.node_row[n] == 0.0 {
                loaded.push(n);
            }
            loc.node_row[n] += r;
        }
    }
    let mut dt = f64::INFINITY;
    for &j in &loaded {
        if loc.node_row[j] > 0.0 {
            dt = dt.min(2.0 / (loc.w_elem[j] + loc.node_row[j]).sqrt());
        }
        loc.node_row[j] = 0.0;
    }
    dt
}

/// What a batch converted.
struct Batch {
    time: f64,
    count: usize,
    woken: usize,
    /// Σ ρ V_e of the converted elements (kg).
    mass: f64,
    /// Their mean L_e (m).
    size: f64,
}

/// Momentum: Σ m v over nodes and particles is kept by a uniform velocity correction of the
/// particles this batch woke or re-weighted (no other body is touched); then the batch's mass,
/// kinetic-energy and first-moment changes are booked as an [`Event`] (its energy jump in the
/// balance's metric is measured by the stepper around the conversion). Every sum runs over the
/// mass nodes and mass particles: nothing else changed mass or velocity, so the differences
/// are those of the whole world (to round-off).
#[allow(clippy::too_many_arguments)]
fn correct_momentum(
    cpl: &mut Coupling,
    fem: &Fem,
    dem: &mut Dem,
    before: &Totals,
    nodes: &[usize],
    parts: &[usize],
    was: &[(bool, f64)],
    batch: &Batch,
) {
    let integrated = |dem: &Dem, p: usize| dem.active[p] && !dem.slave[p] && dem.mass[p] > 0.0;
    // Held particles (supports) keep v = 0: they take no share of the correction.
    let changed: Vec<usize> = parts
        .iter()
        .zip(was)
        .filter(|&(&p, &(active, mass))| {
            integrated(dem, p) && !dem.fixed[p] && (!active || dem.mass[p] != mass)
        })
        .map(|(&p, _)| p)
        .collect();
    let after = Totals::of(fem, dem, nodes, parts);
    let m_changed: f64 = changed.iter().map(|&p| dem.mass[p]).sum();
    if m_changed > 0.0 {
        let dv = (before.momentum - after.momentum) / m_changed;
        for &p in &changed {
            dem.v[p] += dv;
        }
    }
    let after = Totals::of(fem, dem, nodes, parts);
    cpl.unassigned_mass += before.mass - after.mass;
    cpl.events.push(Event {
        time: batch.time,
        elements: batch.count,
        woken: batch.woken,
        energy_jump: 0.0,
        kinetic_jump: before.kinetic - after.kinetic,
        unassigned_mass: before.mass - after.mass,
        first_moment_shift: (after.moment - before.moment).norm(),
        batch_mass: batch.mass,
        element_size: batch.size,
    });
}
