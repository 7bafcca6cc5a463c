//! The world: all simulation state in one value, data only. `fem` and `dem` exist only where
//! the scene has elements or particles; loads, monitors, the energy account and the solver
//! settings sit beside them. The stages that change it live in [`crate::step`] (the subcycle,
//! the stable step, the loads, the energy account); its outputs are computed in
//! [`crate::metrics`]. The FMI layer and the CLI read it through its public API only.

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
    /// Conversion trigger: fraction of the criterion's strength.
    pub switch_ratio: f64,
    /// Conversion trigger: criterion and the strengths it needs (`solver.trigger`).
    #[serde(default)]
    pub trigger: crate::coupling::trigger::Trigger,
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
            trigger: Default::default(),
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

/// A zone face of an adaptive body waiting for its element's particles.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct PendingFace {
    /// Index of the face in `Zone::faces` (and `Zone::face_particles`).
    pub face: u32,
    /// Outward unit normal.
    pub normal: Vector3<f64>,
    /// Length (2D) or area (3D) of the face.
    pub measure: f64,
    /// Particle radius of the body (m).
    pub radius: f64,
    /// Thickness factor of the area vectors (2D thickness, 1 in 3D).
    pub scale: f64,
}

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
    /// Faces of an adaptive body whose particle shares (`face_particles`) are not computed
    /// yet: they are, once the element's particles exist ([`crate::scene::build::resolve_pending_faces`]).
    #[serde(default)]
    pub pending: Vec<PendingFace>,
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

/// A monitor point (FMU outputs `monitor.<name>.displacement.x|y|z`).
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct Monitor {
    /// Name.
    pub name: String,
    /// Followed entity.
    pub target: Target,
}

/// The energy account (J), docs/verification.md §1.6.
#[derive(Clone, Debug, Default, Serialize, Deserialize)]
pub struct Energy {
    /// Kinetic energy at tⁿ, ½Σm(vⁿ)² with vⁿ = v^{n−½} + ½Δt aⁿ (the `energy.kinetic` output).
    pub kinetic: f64,
    /// ½Σ m v^{n−½}·v^{n+½}: the kinetic energy the balance uses. Central differences conserve
    /// it plus the stored energy exactly for linear undamped systems and balance it exactly
    /// against the trapezoidal external work, so the balance error shows real errors only, not
    /// the O((ωΔt)²) oscillation of the averaged-velocity form (docs/verification.md §1.6).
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
    /// Released by the bonds the step under way broke, booked into `bonds` with the next
    /// account: the account stands at tⁿ, where `strain` still holds those bonds' stored
    /// energy, and the release (their energy at tⁿ plus the half-step work of their force)
    /// belongs to tⁿ⁺¹. Booked at once, a burst of breaks counted its energy twice for one row
    /// (STB-7: a transient balance error of 3–9 % that stopped the exploding box by the guard).
    pub bonds_pending: f64,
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
    pub spectral_mode: crate::coupling::spectral::Mode,
    /// Particle–face contact, if the scene has particles and elements of different bodies.
    pub contact: Option<crate::dem::face_contact::FaceContact>,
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

    /// Number of active particles.
    pub fn particles(&self) -> usize {
        self.dem.as_ref().map_or(0, |d| d.active_count())
    }

    /// Number of active elements.
    pub fn elements(&self) -> usize {
        self.fem.as_ref().map_or(0, |f| f.active_elements())
    }

    /// Sets the held (gauge) pressure of zone `name`; refuses unknown zones and non-finite
    /// values.
    pub fn set_pressure(&mut self, name: &str, p: f64) -> crate::Result<()> {
        // Gauge pressure: suction (p < 0) is real; the FMU bounds it below by −ambient.
        if !p.is_finite() {
            return Err(crate::Error::Input {
                name: format!("load.{name}.pressure"),
                message: format!("pressure must be finite, got {p}"),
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
}
