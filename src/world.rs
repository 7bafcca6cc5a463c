//! The world: all simulation state in one value. `fem` and `dem` exist only where the scene
//! has elements or particles; loads, monitors, the energy account and the solver settings sit
//! beside them. The stepper advances it; the FMI layer and the CLI read it through its public
//! API only.

use crate::dem::Dem;
use crate::fem::Fem;
use crate::load::History;
use nalgebra::Vector3;
use serde::{Deserialize, Serialize};

/// Solver settings a world runs with.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct Settings {
    /// Fraction of the stable step actually taken.
    pub dt_safety: f64,
    /// A fixed step (s) that replaces the estimate (verification runs); None = automatic.
    pub dt_fixed: Option<f64>,
    /// Parallel force loops (results identical to serial).
    pub parallel: bool,
    /// Bound on |energy.balanceError| beyond which the run stops (checked once the energies
    /// exceed `energy_floor`).
    pub energy_guard: f64,
    /// Energies below this (J) are too small for the balance check.
    pub energy_floor: f64,
    /// Conversion trigger: fraction of the Tresca strength.
    pub switch_ratio: f64,
    /// Smallest detached piece counted as a fragment, in particles.
    pub min_particles: usize,
}

impl Default for Settings {
    fn default() -> Self {
        Settings {
            dt_safety: 0.9,
            dt_fixed: None,
            parallel: true,
            energy_guard: 0.05,
            energy_floor: 0.0,
            switch_ratio: 0.9,
            min_particles: 2,
        }
    }
}

/// Where a zone's pressure comes from.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub enum Source {
    /// A held value (Pa), set from outside (FMU input).
    Held(f64),
    /// A history of time (CLI runs).
    History(History),
}

/// A particle and its share of a loaded area (area vector, m²).
pub type AreaShare = (u32, Vector3<f64>);

/// A load zone: faces of the mesh and/or surface particles, each with an area vector A·n
/// (outward normal), pressed by −p A n.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct Zone {
    /// Name (FMU input `load.<name>.pressure`).
    pub name: String,
    /// Mesh faces: node indices (2 or 3 used; unused = u32::MAX) and area vector (m²).
    pub faces: Vec<([u32; 3], Vector3<f64>)>,
    /// Per face of an adaptive body: the element owning it (u32::MAX otherwise) and the
    /// particles under it with their area shares, which carry the load once it converts.
    pub face_particles: Vec<(u32, Vec<AreaShare>)>,
    /// Surface particles and their area vectors (m²).
    pub particles: Vec<(u32, Vector3<f64>)>,
    /// Pressure source.
    pub source: Source,
    /// Pressure applied in the last subcycle (step average, Pa).
    pub applied: f64,
}

impl Zone {
    /// Total loaded area (m²).
    pub fn area(&self) -> f64 {
        self.faces.iter().map(|f| f.1.norm()).sum::<f64>()
            + self.particles.iter().map(|p| p.1.norm()).sum::<f64>()
    }
}

/// What a monitor point follows.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub enum Target {
    /// A mesh node.
    Node(usize),
    /// A particle.
    Particle(usize),
}

/// A monitor point (FMU output `monitor.<name>.displacement`).
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct Monitor {
    /// Name.
    pub name: String,
    /// Followed entity.
    pub target: Target,
}

/// The energy account (J), VERIFICATION.md §1.6.
#[derive(Clone, Debug, Default, Serialize, Deserialize)]
pub struct Energy {
    /// Kinetic energy at tⁿ, ½Σm(vⁿ)² with vⁿ = v^{n−½} + ½Δt aⁿ (the `energy.kinetic` output).
    pub kinetic: f64,
    /// ½Σ m v^{n−½}·v^{n+½}: the kinetic energy the balance uses. Central differences conserve
    /// it plus the stored energy exactly for linear undamped systems and balance it exactly
    /// against the trapezoidal external work, so the balance error shows real errors only, not
    /// the O((ωΔt)²) oscillation of the averaged-velocity form (VERIFICATION.md §1.6).
    pub kinetic_shadow: f64,
    /// Stored energy: element strain, bond and contact springs.
    pub strain: f64,
    /// External work (trapezoidal).
    pub external: f64,
    /// Largest |initial energy + external work| so far: what the state can hold at most (the
    /// work of a load can flow back out, so the current input is no bound).
    #[serde(default)]
    pub input_peak: f64,
    /// Dissipated by damping and bulk viscosity.
    pub damping: f64,
    /// Dissipated by friction.
    pub friction: f64,
    /// Released by broken bonds.
    pub bonds: f64,
    /// Kinetic-energy jumps at conversions (issue of adaptivity).
    pub conversion: f64,
    /// Kinetic energy of the initial state (initial velocities), counted as input (J).
    pub initial: f64,
    /// The balance's reference: shadow kinetic + stored energy of the state at t⁰ (J), fixed
    /// by the first subcycle (it differs from `initial` by O(Δt²) because of the half-step
    /// start).
    pub initial_shadow: f64,
    /// Left half of the trapezoid of the step under way (J).
    pub pending: f64,
    /// Change of the balance's metric by step-size changes (J): the shadow kinetic energy is
    /// ½mv² − (Δt²/8)|f|²/m, so a switch from Δt₋ to Δt₊ shifts it by
    /// (Δt₋² − Δt₊²)/8 · Σ|fⁿ|²/m while the state is continuous.
    #[serde(default)]
    pub step_change: f64,
}

impl Energy {
    /// Total dissipated energy.
    pub fn dissipated(&self) -> f64 {
        self.damping + self.friction + self.bonds + self.conversion
    }

    /// (W_kin + W_int + W_diss − W_ext − E0) / max(W_ext + E0, W_int, W_kin) with W_kin the
    /// shadow form; 0 when all vanish.
    pub fn balance_error(&self) -> f64 {
        let scale = self.scale();
        if scale <= 0.0 {
            return 0.0;
        }
        (self.kinetic_shadow + self.strain + self.dissipated()
            - self.external
            - self.initial_shadow
            - self.step_change)
            / scale
    }

    /// The normalisation of the balance error: max(W_ext + E0, W_int, W_kin) (J).
    pub fn scale(&self) -> f64 {
        (self.external + self.initial)
            .abs()
            .max(self.strain.abs())
            .max(self.kinetic)
    }
}

/// The simulation state.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct World {
    /// 2 or 3.
    pub dim: usize,
    /// Out-of-plane thickness (2D), m.
    pub thickness: f64,
    /// Time tⁿ (s).
    pub time: f64,
    /// Subcycles taken since the start.
    pub steps: u64,
    /// Subcycles in the last `advance`.
    pub last_substeps: u64,
    /// The step that led to tⁿ (s); 0 before the first step.
    pub dt_prev: f64,
    /// The step the next subcycle would take (s).
    pub dt_next: f64,
    /// Finite elements, if the scene has any.
    pub fem: Option<Fem>,
    /// Particles, if the scene has any.
    pub dem: Option<Dem>,
    /// Adaptive conversion and bridge coupling, if the scene has adaptive bodies.
    pub coupling: Option<crate::coupling::Coupling>,
    /// ω_max² (rad²/s²) of the bonded and tied structure from the last conversion batch
    /// (Lanczos on the coupled operator, with a margin), when the world couples an active DEM
    /// part to a mesh; `None` otherwise (the stable step is then the minimum of the rigorous
    /// bounds of its parts).
    #[serde(default)]
    pub spectral_omega2: Option<f64>,
    /// The top Ritz vector of the last estimate, to start the next one from (in the state,
    /// so that a restored run repeats the same estimates).
    #[serde(default)]
    pub spectral_mode: crate::spectral::Mode,
    /// Particle–face contact, if the scene has particles and elements of different bodies.
    pub contact: Option<crate::contact::FaceContact>,
    /// Load zones.
    pub zones: Vec<Zone>,
    /// Monitor points.
    pub monitors: Vec<Monitor>,
    /// Gravity (m/s²).
    pub gravity: Vector3<f64>,
    /// Settings.
    pub settings: Settings,
    /// Energy account.
    pub energy: Energy,
    /// Tresca strengths per FEM material (Pa), for `damage.maxTrescaRatio`.
    pub tresca_strength: Vec<f64>,
}

/// Relative margin on the Lanczos estimate of ω_max² (the step is 1.5 % below 2/ω).
pub const SPECTRAL_MARGIN: f64 = 0.03;

/// Most Lanczos steps per estimate (it stops earlier once the top Ritz value settles).
pub const SPECTRAL_ITERATIONS: usize = 80;

/// One row of outputs: names as in DESIGN.md's public contract, values in SI units.
pub type Outputs = Vec<(String, f64)>;

impl World {
    /// A world with no content.
    pub fn empty(dim: usize, thickness: f64) -> Self {
        World {
            dim,
            thickness,
            time: 0.0,
            steps: 0,
            last_substeps: 0,
            dt_prev: 0.0,
            dt_next: 0.0,
            fem: None,
            dem: None,
            coupling: None,
            spectral_omega2: None,
            spectral_mode: Default::default(),
            contact: None,
            zones: vec![],
            monitors: vec![],
            gravity: Vector3::zeros(),
            settings: Settings::default(),
            energy: Energy::default(),
            tresca_strength: vec![],
        }
    }

    /// Rebuilds what serde does not store (force gathers, scratch), after a state was
    /// deserialized. A restored world then steps bit-equally to the one that was saved.
    pub fn rebuild_caches(&mut self) {
        if let Some(f) = &mut self.fem {
            f.rebuild_gather();
            for s in &mut f.state {
                s.force = Default::default();
            }
        }
        if let Some(d) = &mut self.dem {
            d.rebuild_gather();
        }
    }

    /// Points every monitor whose node lost its last active element (converted to particles)
    /// at the nearest active particle, so the output keeps following the material: a node
    /// without elements is no longer integrated and its displacement would freeze. Woken
    /// particles take x from the element's displacement field and keep their packing position
    /// as reference, so the followed displacement carries on continuously.
    pub fn retarget_monitors(&mut self) {
        let (Some(f), Some(d)) = (&self.fem, &self.dem) else {
            return;
        };
        let npe = f.npe();
        for m in &mut self.monitors {
            let Target::Node(i) = m.target else {
                continue;
            };
            let held = f
                .elems
                .iter()
                .any(|e| e.active && e.nodes[..npe].contains(&(i as u32)));
            if held {
                continue;
            }
            let p = f.x0[i] + f.u[i];
            let best = (0..d.len())
                .filter(|&j| d.active[j])
                .map(|j| (j, (d.x[j] - p).norm_squared()))
                .min_by(|a, b| a.1.total_cmp(&b.1));
            if let Some((j, _)) = best {
                m.target = Target::Particle(j);
            }
        }
    }

    /// Number of active particles.
    pub fn particles(&self) -> usize {
        self.dem.as_ref().map_or(0, |d| d.active_count())
    }

    /// Number of active elements.
    pub fn elements(&self) -> usize {
        self.fem.as_ref().map_or(0, |f| f.active_elements())
    }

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
        self.spectral_omega2 = match (&self.fem, &self.dem, &self.coupling) {
            (Some(f), Some(d), Some(c)) if d.active.iter().any(|&a| a) => Some(
                crate::spectral::omega2_max(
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

    /// The step the solver takes: the fixed one, or the safety factor times the stable step.
    pub fn step_size(&self) -> f64 {
        match self.settings.dt_fixed {
            Some(dt) => dt,
            None => self.settings.dt_safety * self.stable_dt_raw(),
        }
    }

    /// Sets the held pressure of zone `name`; refuses unknown zones and negative or non-finite
    /// values.
    pub fn set_pressure(&mut self, name: &str, p: f64) -> crate::Result<()> {
        if !(p.is_finite() && p >= 0.0) {
            return Err(crate::Error::Input {
                name: format!("load.{name}.pressure"),
                message: format!("pressure must be finite and ≥ 0 Pa, got {p}"),
            });
        }
        match self.zones.iter_mut().find(|z| z.name == name) {
            Some(z) => {
                z.source = Source::Held(p);
                Ok(())
            }
            None => Err(crate::Error::Input {
                name: format!("load.{name}.pressure"),
                message: "no such load zone in this scene".into(),
            }),
        }
    }

    /// External forces at tⁿ: gravity and zone pressures averaged over
    /// [tⁿ − Δt₋/2, tⁿ + Δt₊/2].
    pub fn external_forces(&mut self, dt_next: f64) {
        let (a, b) = (self.time - 0.5 * self.dt_prev, self.time + 0.5 * dt_next);
        let g = self.gravity;
        if let Some(f) = &mut self.fem {
            for (fe, m) in f.f_ext.iter_mut().zip(&f.mass) {
                *fe = g * *m;
            }
        }
        if let Some(d) = &mut self.dem {
            for i in 0..d.len() {
                d.f_ext[i] = if d.active[i] {
                    g * d.mass[i]
                } else {
                    Vector3::zeros()
                };
            }
        }
        for z in &mut self.zones {
            let p = match &z.source {
                Source::Held(p) => *p,
                Source::History(h) => h.average(a.max(0.0), b),
            };
            z.applied = p;
            if p == 0.0 {
                continue;
            }
            if let Some(f) = &mut self.fem {
                for (k, (nodes, area)) in z.faces.iter().enumerate() {
                    // A converted face passes its load to the particles under it.
                    // (Only when all of them are integrated; until then the nodes keep it.)
                    if let (Some((e, parts)), Some(d)) =
                        (z.face_particles.get(k), self.dem.as_mut())
                    {
                        let ready = !parts.is_empty()
                            && parts.iter().all(|(i, _)| {
                                d.active[*i as usize]
                                    && !d.slave[*i as usize]
                                    && d.mass[*i as usize] > 0.0
                            });
                        if *e != u32::MAX && !f.elems[*e as usize].active && ready {
                            for (i, a) in parts {
                                d.f_ext[*i as usize] -= p * a;
                            }
                            continue;
                        }
                    }
                    let k = nodes.iter().filter(|&&n| n != u32::MAX).count();
                    let share = -p * area / k as f64;
                    for &n in nodes.iter().filter(|&&n| n != u32::MAX) {
                        f.f_ext[n as usize] += share;
                    }
                }
            }
            if let Some(d) = &mut self.dem {
                for (i, area) in &z.particles {
                    if d.active[*i as usize] {
                        d.f_ext[*i as usize] -= p * area;
                    }
                }
            }
        }
    }

    /// Displacement of a monitor (m).
    pub fn monitor_displacement(&self, m: &Monitor) -> Vector3<f64> {
        match m.target {
            Target::Node(i) => self.fem.as_ref().map_or(Vector3::zeros(), |f| f.u[i]),
            Target::Particle(i) => self
                .dem
                .as_ref()
                .map_or(Vector3::zeros(), |d| d.x[i] - d.x_ref[i]),
        }
    }

    /// Largest σ_Tresca/strength over the active elements.
    pub fn max_tresca_ratio(&self) -> f64 {
        let Some(f) = &self.fem else { return 0.0 };
        // The eigenvalues only where the bound 2√J₂ could beat the running maximum.
        let mut best: f64 = 0.0;
        for (e, s) in f.elems.iter().zip(&f.state).filter(|(e, _)| e.active) {
            let st = self
                .tresca_strength
                .get(e.material as usize)
                .copied()
                .unwrap_or(f64::INFINITY);
            if crate::fem::tresca_upper(&s.stress) * (1.0 + 1e-12) / st <= best {
                continue;
            }
            best = best.max(crate::fem::tresca(&s.stress) / st);
        }
        best
    }

    /// Fraction of the initial bonds now broken.
    pub fn broken_bond_fraction(&self) -> f64 {
        let Some(d) = &self.dem else { return 0.0 };
        let init = d.bond_stats.initial;
        if init == 0 {
            0.0
        } else {
            (d.bond_stats.tension + d.bond_stats.shear) as f64 / init as f64
        }
    }

    /// Volume fraction of the structure now modelled by particles: converted elements'
    /// volume over the volume of all adaptive elements (0 without adaptive bodies).
    pub fn converted_fraction(&self) -> f64 {
        self.coupling
            .as_ref()
            .map_or(0.0, |c| c.converted_fraction())
    }

    /// The output row at the current time (names of DESIGN.md's public contract; the order is
    /// that of the FMU's output variables).
    pub fn outputs(&self) -> Outputs {
        let e = &self.energy;
        let fr = crate::metrics::world_fragments(self);
        let mut o: Outputs = vec![
            ("damage.convertedFraction".into(), self.converted_fraction()),
            (
                "damage.brokenBondFraction".into(),
                self.broken_bond_fraction(),
            ),
            ("damage.maxTrescaRatio".into(), self.max_tresca_ratio()),
            ("fragments.count".into(), fr.count as f64),
            ("fragments.largestMass".into(), fr.largest_mass),
            ("fragments.ejectedMass".into(), fr.ejected_mass),
            ("fragments.maxSpeed".into(), fr.max_speed),
            ("fragments.kineticEnergy".into(), fr.kinetic_energy),
            ("energy.kinetic".into(), e.kinetic),
            ("energy.strain".into(), e.strain),
            ("energy.externalWork".into(), e.external),
            ("energy.dissipated".into(), e.dissipated()),
            ("energy.balanceError".into(), e.balance_error()),
            ("solver.substeps".into(), self.last_substeps as f64),
            ("solver.dt".into(), self.dt_prev),
            ("solver.particles".into(), self.particles() as f64),
            ("solver.elements".into(), self.elements() as f64),
        ];
        for m in &self.monitors {
            let u = self.monitor_displacement(m);
            for k in 0..self.dim {
                o.push((format!("monitor.{}.displacement[{}]", m.name, k + 1), u[k]));
            }
        }
        for z in &self.zones {
            let (un, vn) = self.zone_normal_motion(z);
            o.push((format!("load.{}.normalDisplacement", z.name), un));
            o.push((format!("load.{}.normalVelocity", z.name), vn));
        }
        o
    }

    /// Mean normal displacement (m) and velocity (m/s) of a zone, for two-way coupling:
    /// Σ A_f n_f·u_f / Σ A_f over its facets, n_f the unit outward normal (positive = the
    /// surface moves out of the structure, towards the fluid or the charge). A mesh face
    /// uses the mean of its nodes (velocity v^{n−½}); once its element has converted and its
    /// particles carry the load, the area-weighted particles under it; a surface particle its
    /// own displacement and velocity.
    pub fn zone_normal_motion(&self, z: &Zone) -> (f64, f64) {
        let (mut su, mut sv, mut sa) = (0.0, 0.0, 0.0);
        let mut add = |a: &Vector3<f64>, u: Vector3<f64>, v: Vector3<f64>| {
            // a = A n, so a·u = A (n·u).
            su += a.dot(&u);
            sv += a.dot(&v);
            sa += a.norm();
        };
        if let Some(f) = &self.fem {
            for (k, (nodes, area)) in z.faces.iter().enumerate() {
                if let (Some((e, parts)), Some(d)) = (z.face_particles.get(k), self.dem.as_ref()) {
                    let converted = *e != u32::MAX
                        && !f.elems[*e as usize].active
                        && !parts.is_empty()
                        && parts.iter().all(|(i, _)| d.active[*i as usize]);
                    if converted {
                        let w: f64 = parts.iter().map(|(_, a)| a.norm()).sum();
                        if w > 0.0 {
                            let (mut u, mut v) = (Vector3::zeros(), Vector3::zeros());
                            for (i, a) in parts {
                                let i = *i as usize;
                                u += (d.x[i] - d.x_ref[i]) * a.norm();
                                v += d.v[i] * a.norm();
                            }
                            add(area, u / w, v / w);
                            continue;
                        }
                    }
                }
                let used: Vec<usize> = nodes
                    .iter()
                    .filter(|&&n| n != u32::MAX)
                    .map(|&n| n as usize)
                    .collect();
                let n = used.len() as f64;
                let u = used.iter().map(|&i| f.u[i]).sum::<Vector3<f64>>() / n;
                let v = used.iter().map(|&i| f.v[i]).sum::<Vector3<f64>>() / n;
                add(area, u, v);
            }
        }
        if let Some(d) = &self.dem {
            for (i, area) in &z.particles {
                let i = *i as usize;
                add(area, d.x[i] - d.x_ref[i], d.v[i]);
            }
        }
        if sa > 0.0 {
            (su / sa, sv / sa)
        } else {
            (0.0, 0.0)
        }
    }
}
