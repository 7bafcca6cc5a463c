//! Scene files: the TOML a user writes, read with serde (`deny_unknown_fields` everywhere, so a
//! misspelt key is an error), then validated as a whole before anything is built. Every error
//! names the file, the key path and what was expected. `build` turns a valid scene into a
//! [`World`](crate::World).

pub mod build;
pub mod memory;

use crate::dem::Dashpot;
use crate::error::{Error, Result};
use crate::fem::{BulkViscosity, Plane};
use crate::load::History;
use crate::mesh::generators;
use serde::{Deserialize, Serialize};
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicUsize, Ordering};

/// A whole scene file.
#[derive(Clone, Debug, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct Scene {
    /// Name, dimension, times.
    pub scene: Header,
    /// Solver settings.
    #[serde(default)]
    pub solver: Solver,
    /// Fragment metrics settings.
    #[serde(default)]
    pub fragments: Fragments,
    /// Materials.
    #[serde(default, rename = "material")]
    pub materials: Vec<Material>,
    /// Bodies.
    #[serde(default, rename = "body")]
    pub bodies: Vec<Body>,
    /// Load zones.
    #[serde(default, rename = "zone")]
    pub zones: Vec<ZoneCfg>,
    /// Supports.
    #[serde(default, rename = "support")]
    pub supports: Vec<Support>,
    /// Monitor points.
    #[serde(default, rename = "monitor")]
    pub monitors: Vec<MonitorCfg>,
    /// Rigid plane walls (DEM only).
    #[serde(default, rename = "wall")]
    pub walls: Vec<WallCfg>,
    /// Checks of the meshes as a whole.
    #[serde(default)]
    pub mesh: MeshChecks,
    /// Where the file was read from (for messages and relative mesh paths).
    #[serde(skip)]
    pub path: PathBuf,
}

/// `[mesh]`: checks of the bodies' meshes as a whole.
#[derive(Clone, Debug, Deserialize, Serialize, Default)]
#[serde(deny_unknown_fields)]
pub struct MeshChecks {
    /// Distinct FEM nodes closer than 1e-9 of the model's size (bodies touching without
    /// sharing nodes, Gmsh parts not fused): "warn" (default: a warning with the count),
    /// "error" (the scene is refused) or "ignore".
    #[serde(default)]
    pub coincident_nodes: Coincident,
}

/// `[mesh] coincident_nodes`.
#[derive(Clone, Copy, Debug, Deserialize, Serialize, Default, PartialEq, Eq)]
#[serde(rename_all = "snake_case")]
pub enum Coincident {
    /// A warning with the count.
    #[default]
    Warn,
    /// The scene is refused.
    Error,
    /// Nothing.
    Ignore,
}

/// `[scene]`.
#[derive(Clone, Debug, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct Header {
    /// Scene name.
    pub name: String,
    /// 2 or 3.
    pub dimension: usize,
    /// Out-of-plane thickness in 2D (m).
    #[serde(default = "one")]
    pub thickness: f64,
    /// 2D assumption: "strain" (default) or "stress".
    #[serde(default)]
    pub plane: Plane,
    /// End time of CLI runs (s).
    pub end_time: f64,
    /// Output interval of `series.csv` (s).
    pub output_interval: f64,
    /// Interval of VTK frames (s); default: 10 frames over the run; 0 = none.
    #[serde(default)]
    pub vtk_interval: Option<f64>,
    /// Arrays of the VTU frames: "none" (default, binary appended raw) or "zlib".
    #[serde(default)]
    pub vtk_compression: VtkCompression,
    /// Gravity vector (m/s²), of the scene's dimension.
    #[serde(default)]
    pub gravity: Option<Vec<f64>>,
    /// A box periodic along every axis (DEM-only scenes): branches take the minimum image
    /// and the neighbour grid wraps; positions are not wrapped.
    #[serde(default)]
    pub periodic_box: Option<PeriodicBox>,
    /// Ambient (absolute) pressure around the structure (Pa); default 101325. Load inputs are
    /// gauge pressures and may go down to −ambient (vacuum).
    #[serde(default)]
    pub ambient_pressure: Option<f64>,
}

/// `[scene] vtk_compression`.
#[derive(Clone, Copy, Debug, Deserialize, Serialize, Default, PartialEq, Eq)]
#[serde(rename_all = "snake_case")]
pub enum VtkCompression {
    /// Binary appended raw arrays.
    #[default]
    None,
    /// zlib-compressed appended arrays (`vtkZLibDataCompressor`).
    Zlib,
}

impl Header {
    /// Standard atmosphere (Pa), the ambient pressure of a scene that states none.
    pub const STANDARD_AMBIENT: f64 = 101_325.0;

    /// The ambient pressure (Pa).
    pub fn ambient(&self) -> f64 {
        self.ambient_pressure.unwrap_or(Self::STANDARD_AMBIENT)
    }
}

/// `[scene] periodic_box = { min = [...], max = [...] }`.
#[derive(Clone, Debug, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct PeriodicBox {
    /// Lower corner (m), of the scene's dimension.
    pub min: Vec<f64>,
    /// Upper corner (m); each side must exceed twice the interaction reach 2 r_max + skin.
    pub max: Vec<f64>,
}

/// `[[material]] contact = { kn = ..., kt = ..., gamma_n = ... }`: a contact law given by its
/// stiffnesses instead of the lattice relations from E, ν (granular bodies only).
#[derive(Clone, Debug, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct ContactCfg {
    /// Normal stiffness k_n of a contact between two particles of this material (N/m).
    pub kn: f64,
    /// Tangential stiffness k_T (N/m); default 2/7 k_n (LAMMPS's default for a NULL k_t).
    #[serde(default)]
    pub kt: Option<f64>,
    /// Normal damping rate γ_n (1/s): the dashpot is c_n = γ_n m_eff, m_eff = m_i m_j/(m_i + m_j)
    /// (LAMMPS's `gran/hooke` convention), added to the `damping_ratio` one. Default 0.
    #[serde(default)]
    pub gamma_n: f64,
}

/// `[[body]] particle_mass`: how a particle's mass follows from the density.
#[derive(Clone, Copy, Debug, Deserialize, Serialize, Default, PartialEq, Eq)]
#[serde(rename_all = "snake_case")]
pub enum ParticleMass {
    /// Density × the lattice volume per particle (the packing fills the body's volume).
    #[default]
    Lattice,
    /// Density × the sphere's (3D) or disc's (2D, times thickness) own volume.
    Sphere,
}

fn one() -> f64 {
    1.0
}

/// `[solver]`.
#[derive(Clone, Debug, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct Solver {
    /// Fraction of the stable step taken (0 < f ≤ 1). Default 0.9 (docs/verification.md §1.1).
    #[serde(default = "default_safety")]
    pub dt_safety: f64,
    /// A fixed step (s) replacing the estimate, for verification runs. Refused at build when
    /// it exceeds the computed stable step, unless `allow_unstable_dt`.
    #[serde(default)]
    pub dt: Option<f64>,
    /// Accept a fixed `dt` above the stable step (stability studies); default false.
    #[serde(default)]
    pub allow_unstable_dt: bool,
    /// Conversion trigger as a fraction of the criterion's strength (default 0.9, the paper's).
    #[serde(default = "default_switch")]
    pub switch_ratio: f64,
    /// Conversion criterion: "tresca" (default, the paper's), "rankine" or "mohr_coulomb".
    #[serde(default)]
    pub trigger: crate::coupling::trigger::Criterion,
    /// Bulk viscosity coefficients.
    #[serde(default)]
    pub bulk_viscosity: BulkViscosity,
    /// Bound on |energy.balanceError| that stops the run (default 0.05, docs/verification.md
    /// FEM-EN-2's hard limit).
    #[serde(default = "default_guard")]
    pub energy_guard: f64,
    /// Parallel force loops (identical results either way).
    #[serde(default = "yes")]
    pub parallel: bool,
    /// Verlet skin as a fraction of the smallest radius (default 0.2).
    #[serde(default = "default_skin")]
    pub verlet_skin: f64,
    /// Dashpot convention: "no_tension" (default) or "overlap_end".
    #[serde(default)]
    pub dashpot: Dashpot,
    /// Largest allowed r_max/r_min over the scene's particles (default 5, docs/verification.md STB-2).
    #[serde(default = "default_ratio")]
    pub max_radius_ratio: f64,
    /// Overlap (bridge) width in element layers for adaptive bodies (default 2).
    #[serde(default = "default_layers")]
    pub bridge_layers: usize,
    /// Penalty factor β of the bridge ties, k_p = β μ ω_ref² (default 4: docs/verification.md §3.3
    /// gives energy reflection ≤ 1e-4 for pulses ≥ 4h at a step 0.6–0.7 of the DEM one).
    #[serde(default = "default_beta")]
    pub penalty_beta: f64,
    /// Largest fraction of the adaptive elements converted in one subcycle (default 0.01,
    /// docs/verification.md STB-6); at least one element.
    #[serde(default = "default_burst")]
    pub max_conversion_fraction: f64,
    /// Largest number of particles the run may hold (pure DEM bodies and the particles adaptive
    /// bodies create as they convert); default: the scene size limit. A conversion that would
    /// pass it stops the run with an error naming the body and the sizes.
    #[serde(default)]
    pub max_particles: Option<usize>,
}

fn default_layers() -> usize {
    2
}
fn default_beta() -> f64 {
    4.0
}
fn default_burst() -> f64 {
    0.01
}

fn default_safety() -> f64 {
    0.9
}
fn default_switch() -> f64 {
    0.9
}
fn default_guard() -> f64 {
    0.05
}
fn yes() -> bool {
    true
}
fn default_skin() -> f64 {
    0.2
}
fn default_ratio() -> f64 {
    5.0
}

impl Default for Solver {
    fn default() -> Self {
        Solver {
            dt_safety: default_safety(),
            dt: None,
            allow_unstable_dt: false,
            switch_ratio: default_switch(),
            trigger: Default::default(),
            bulk_viscosity: BulkViscosity::default(),
            energy_guard: default_guard(),
            parallel: true,
            verlet_skin: default_skin(),
            dashpot: Dashpot::default(),
            max_radius_ratio: default_ratio(),
            bridge_layers: default_layers(),
            penalty_beta: default_beta(),
            max_conversion_fraction: default_burst(),
            max_particles: None,
        }
    }
}

/// `[fragments]`.
#[derive(Clone, Debug, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct Fragments {
    /// Smallest fragment counted, in particles (default 2).
    #[serde(default = "two")]
    pub min_particles: usize,
}
fn two() -> usize {
    2
}
impl Default for Fragments {
    fn default() -> Self {
        Fragments { min_particles: 2 }
    }
}

/// `[[material]]`.
#[derive(Clone, Debug, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct Material {
    /// Name bodies refer to.
    pub name: String,
    /// Density ρ (kg/m³).
    pub density: f64,
    /// Young's modulus E (Pa).
    pub young: f64,
    /// Poisson's ratio ν.
    pub poisson: f64,
    /// Tresca strength σ_f (Pa): conversion of adaptive bodies, `damage.maxTrescaRatio`.
    #[serde(default)]
    pub tresca_strength: Option<f64>,
    /// Tensile strength of the bonded packing (Pa).
    #[serde(default)]
    pub tensile_strength: Option<f64>,
    /// Shear strength of the bonded packing (Pa).
    #[serde(default)]
    pub shear_strength: Option<f64>,
    /// Friction angle φ (degrees, 0 ≤ φ < 90) of the `mohr_coulomb` conversion trigger
    /// (unrelated to the contact `friction` coefficient).
    #[serde(default)]
    pub friction_angle: Option<f64>,
    /// Coulomb friction coefficient of contacts (default 0.5).
    #[serde(default = "default_friction")]
    pub friction: f64,
    /// Normal damping ratio of contacts and bonds (default 0).
    #[serde(default)]
    pub damping_ratio: f64,
    /// Contact law by stiffnesses (granular bodies), replacing the lattice relations.
    #[serde(default)]
    pub contact: Option<ContactCfg>,
}
fn default_friction() -> f64 {
    0.5
}

/// How a body is modelled.
#[derive(Clone, Copy, Debug, Deserialize, Serialize, PartialEq, Eq)]
#[serde(rename_all = "snake_case")]
pub enum Method {
    /// Finite elements only.
    Fem,
    /// Bonded particles only.
    Dem,
    /// Finite elements that turn into bonded particles where they fail.
    Adaptive,
}

/// A mesh: a built-in generator or a Gmsh file.
#[derive(Clone, Debug, Deserialize, Serialize)]
#[serde(tag = "generator", rename_all = "snake_case", deny_unknown_fields)]
pub enum MeshCfg {
    /// 2D rectangle of triangles, optionally with a rectangular hole.
    Rectangle {
        /// Lower-left corner (m).
        origin: [f64; 2],
        /// Width and height (m).
        size: [f64; 2],
        /// Cells along x and y.
        cells: [usize; 2],
        /// "right" (default), "alternating", "mirrored" (symmetric about x = centre) or
        /// "crossed" (four triangles per quad, symmetric about both centre lines) diagonals.
        #[serde(default)]
        diagonal: DiagonalCfg,
        /// Optional cavity: lower-left corner and size (m).
        #[serde(default)]
        hole: Option<[[f64; 2]; 2]>,
    },
    /// 2D ring.
    Annulus {
        /// Centre (m).
        centre: [f64; 2],
        /// Inner radius (m).
        inner_radius: f64,
        /// Outer radius (m).
        outer_radius: f64,
        /// Cells radially and around.
        cells: [usize; 2],
        /// "right" (default) or "mirrored" (symmetric about the vertical line through the
        /// centre; a multiple of 4 cells around).
        #[serde(default)]
        diagonal: DiagonalCfg,
    },
    /// 3D box of Kuhn tetrahedra.
    Box {
        /// Lower corner (m).
        origin: [f64; 3],
        /// Edge lengths (m).
        size: [f64; 3],
        /// Cells along x, y, z.
        cells: [usize; 3],
    },
    /// 3D double-curvature arch dam.
    ArchDam {
        /// Height (m).
        height: f64,
        /// Crest chord (m).
        crest_length: f64,
        /// Crest thickness (m).
        crest_thickness: f64,
        /// Base thickness (m).
        base_thickness: f64,
        /// Upstream overhang at mid-height (m).
        #[serde(default)]
        upstream_overhang: f64,
        /// Arch radius at the crest (m).
        radius_crest: f64,
        /// Arch radius at the base (m).
        radius_base: f64,
        /// Cells along the arc, through the thickness, in height.
        cells: [usize; 3],
    },
    /// A Gmsh MSH 4.1 file, relative to the scene file.
    File {
        /// Path.
        path: PathBuf,
        /// The physical surface (2D) or volume (3D) group the body is made of (default: every
        /// cell of the file). Bodies made of groups of one file share the nodes of their
        /// common faces (a conforming interface: one node, the bodies stay tied).
        #[serde(default)]
        group: Option<String>,
    },
}

/// Diagonal pattern of rectangle meshes.
#[derive(Clone, Copy, Debug, Deserialize, Serialize, Default, PartialEq, Eq)]
#[serde(rename_all = "snake_case")]
pub enum DiagonalCfg {
    /// All quads split the same way.
    #[default]
    Right,
    /// Checkerboard.
    Alternating,
    /// Mirror symmetric about the rectangle's vertical centre line (even `cells[0]`), or the
    /// annulus's vertical line through its centre (cells around a multiple of 4).
    Mirrored,
    /// Rectangles: four triangles per quad around a centre node (symmetric about both centre
    /// lines).
    Crossed,
}

/// `[[body]]`.
#[derive(Clone, Debug, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct Body {
    /// Name.
    pub name: String,
    /// Material name.
    pub material: String,
    /// fem | dem | adaptive.
    pub method: Method,
    /// Geometry.
    pub mesh: MeshCfg,
    /// Particle radius (m), for `dem` and `adaptive`.
    #[serde(default)]
    pub particle_radius: Option<f64>,
    /// Initial velocity (m/s), of the scene's dimension.
    #[serde(default)]
    pub initial_velocity: Option<Vec<f64>>,
    /// Bond the packing (default true); false gives a loose granular body.
    #[serde(default = "yes")]
    pub bonded: bool,
    /// `adaptive` bodies: the elements whose centroid lies in this region start converted
    /// (bonded particles from t = 0), e.g. the zone next to a charge.
    #[serde(default)]
    pub discrete_region: Option<Region>,
    /// Edge a of the fcc cube (m, 3D granular bodies): sites at lo + (i, j, k)·a + basis·a
    /// from the mesh's lower corner, upper bounds excluded (as LAMMPS's `create_atoms`);
    /// default: touching spheres, a = 2√2 r, first site at lo + r.
    #[serde(default)]
    pub lattice_constant: Option<f64>,
    /// Mass from the lattice volume per particle (default) or from the particle's own volume.
    #[serde(default)]
    pub particle_mass: ParticleMass,
}

/// A region of space.
#[derive(Clone, Debug, Deserialize, Serialize)]
#[serde(rename_all = "snake_case", deny_unknown_fields)]
pub enum Region {
    /// Disc (2D).
    Circle {
        /// Centre (m).
        centre: Vec<f64>,
        /// Radius (m).
        radius: f64,
    },
    /// Ball (3D).
    Sphere {
        /// Centre (m).
        centre: Vec<f64>,
        /// Radius (m).
        radius: f64,
    },
    /// Axis-aligned box.
    Box {
        /// Lower corner (m).
        min: Vec<f64>,
        /// Upper corner (m).
        max: Vec<f64>,
    },
    /// The cells of a physical surface (2D) or volume (3D) group of the body's Gmsh mesh
    /// (`discrete_region` only).
    Group(String),
}

/// Selects boundary faces of a body: exactly one key.
#[derive(Clone, Debug, Deserialize, Serialize, Default)]
#[serde(deny_unknown_fields)]
pub struct Faces {
    /// A named face group of the mesh (generator sides, Gmsh physical groups).
    #[serde(default)]
    pub group: Option<String>,
    /// Faces whose nodes all lie at or below this height (y in 2D, z in 3D), m.
    #[serde(default)]
    pub below: Option<f64>,
    /// Faces whose nodes all lie at or above this height, m.
    #[serde(default)]
    pub above: Option<f64>,
    /// Faces whose nodes all lie inside a region.
    #[serde(default)]
    pub inside: Option<Region>,
    /// All boundary faces.
    #[serde(default)]
    pub all: Option<bool>,
}

/// `[[zone]]`.
#[derive(Clone, Debug, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct ZoneCfg {
    /// Name (FMU input `load.<name>.pressure`): letters, digits, `_`.
    pub name: String,
    /// Body whose faces (or surface particles) are loaded.
    pub body: String,
    /// Which faces.
    pub faces: Faces,
    /// Standalone pressure history for CLI runs.
    #[serde(default)]
    pub history: Option<History>,
}

/// `[[support]]`: fixes the nodes of faces (FEM) or the particles next to them (DEM), or
/// everything inside a region, or the nodes on a plane; in every component, or only in those
/// listed in `fix` (rollers, symmetry planes).
#[derive(Clone, Debug, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct Support {
    /// Body.
    pub body: String,
    /// Faces whose nodes (or nearby particles) are fixed.
    #[serde(default)]
    pub faces: Option<Faces>,
    /// Region whose nodes/particles are fixed.
    #[serde(default)]
    pub region: Option<Region>,
    /// The nodes lying on this plane (within 1e-9 of the body's size) are fixed: with
    /// `fix = ["normal"]`, a symmetry plane.
    #[serde(default)]
    pub plane: Option<PlaneCfg>,
    /// Components held at zero displacement: any of "x", "y", "z" (3D), or "normal" (the axis
    /// of the plane's normal, or of the selected faces' common normal); default all.
    #[serde(default)]
    pub fix: Option<Vec<Component>>,
}

/// `[[support]] plane = { point = [...], normal = [...] }`.
#[derive(Clone, Debug, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct PlaneCfg {
    /// A point of the plane (m).
    pub point: Vec<f64>,
    /// Its normal (any length ≠ 0).
    pub normal: Vec<f64>,
}

/// A displacement component a support holds.
#[derive(Clone, Copy, Debug, Deserialize, Serialize, PartialEq, Eq)]
#[serde(rename_all = "snake_case")]
pub enum Component {
    /// x.
    X,
    /// y.
    Y,
    /// z (3D).
    Z,
    /// Along the normal of the support's plane or faces, which must be a coordinate axis.
    Normal,
}

/// `[[monitor]]`: follows the node or particle nearest to a point.
#[derive(Clone, Debug, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct MonitorCfg {
    /// Name (FMU output `monitor.<name>.displacement`).
    pub name: String,
    /// Point (m), of the scene's dimension.
    pub point: Vec<f64>,
    /// Restrict to one body.
    #[serde(default)]
    pub body: Option<String>,
}

/// `[[wall]]`: a rigid plane for particles.
#[derive(Clone, Debug, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct WallCfg {
    /// A point of the plane (m).
    pub point: Vec<f64>,
    /// Normal pointing to the particle side.
    pub normal: Vec<f64>,
    /// Material (friction and damping ratio taken from it).
    pub material: String,
}

impl Scene {
    /// Reads and validates a scene file.
    pub fn load(path: &Path) -> Result<Scene> {
        let text = std::fs::read_to_string(path).map_err(|e| Error::io(path, e))?;
        Scene::parse(&text, path)
    }

    /// Parses and validates scene text; `path` names it in messages and anchors relative
    /// mesh paths.
    pub fn parse(text: &str, path: &Path) -> Result<Scene> {
        let de = toml::Deserializer::new(text);
        let mut scene: Scene = serde_path_to_error::deserialize(de).map_err(|e| {
            let key = e.path().to_string();
            let key = if key == "." || key.is_empty() {
                "(top level)".to_string()
            } else {
                key
            };
            Error::scene(path, key, e.inner().to_string().trim_end())
        })?;
        scene.path = path.to_path_buf();
        scene.validate()?;
        Ok(scene)
    }

    fn err(&self, key: impl Into<String>, msg: impl Into<String>) -> Error {
        Error::scene(&self.path, key, msg)
    }

    /// The scene at `factor` times its resolution: every generator's cell counts × `factor`,
    /// every particle radius ÷ `factor` (geometry, loads and times unchanged), validated again.
    /// A Gmsh mesh cannot be refined: an error names the body.
    pub fn refined(mut self, factor: usize) -> Result<Scene> {
        if factor == 0 {
            return Err(self.err("--refine", "expected a factor ≥ 1, got 0"));
        }
        if factor == 1 {
            return Ok(self);
        }
        let f = factor;
        // Saturating: an absurd factor ends in the element limit's message, not in a wrapped
        // (release) or panicking (debug) cell count.
        for (i, b) in self.bodies.iter_mut().enumerate() {
            match &mut b.mesh {
                MeshCfg::Rectangle { cells, .. } | MeshCfg::Annulus { cells, .. } => {
                    cells.iter_mut().for_each(|c| *c = c.saturating_mul(f))
                }
                MeshCfg::Box { cells, .. } | MeshCfg::ArchDam { cells, .. } => {
                    cells.iter_mut().for_each(|c| *c = c.saturating_mul(f))
                }
                MeshCfg::File { .. } => {
                    return Err(Error::scene(
                        &self.path,
                        format!("body[{i}].mesh"),
                        "a Gmsh mesh cannot be refined by --refine: mesh it finer in Gmsh",
                    ))
                }
            }
            if let Some(r) = &mut b.particle_radius {
                *r /= f as f64;
            }
        }
        self.validate()?;
        Ok(self)
    }

    /// The material called `name`.
    pub fn material(&self, name: &str) -> Option<(usize, &Material)> {
        self.materials
            .iter()
            .enumerate()
            .find(|(_, m)| m.name == name)
    }

    /// The body called `name`.
    pub fn body(&self, name: &str) -> Option<(usize, &Body)> {
        self.bodies.iter().enumerate().find(|(_, b)| b.name == name)
    }

    /// Checks everything that serde cannot: ranges, references, names, consistency.
    pub fn validate(&self) -> Result<()> {
        self.validate_header()?;
        self.validate_solver()?;
        self.validate_fragments()?;
        self.validate_materials()?;
        let radii = self.validate_bodies()?;
        self.validate_periodic_box(&radii)?;
        self.validate_zones()?;
        self.validate_supports()?;
        self.validate_monitors()?;
        self.validate_walls()
    }

    /// `[scene]`.
    fn validate_header(&self) -> Result<()> {
        let h = &self.scene;
        if h.dimension != 2 && h.dimension != 3 {
            return Err(self.err(
                "scene.dimension",
                format!("expected 2 or 3, got {}", h.dimension),
            ));
        }
        let dim = h.dimension;
        positive(self, "scene.thickness", h.thickness)?;
        positive(self, "scene.end_time", h.end_time)?;
        positive(self, "scene.output_interval", h.output_interval)?;
        if let Some(p) = h.ambient_pressure {
            positive(self, "scene.ambient_pressure", p)?;
        }
        if let Some(v) = h.vtk_interval {
            if !(v.is_finite() && v >= 0.0) {
                return Err(self.err(
                    "scene.vtk_interval",
                    format!("expected a finite number ≥ 0 (0 = no frames), got {v}"),
                ));
            }
        }
        if let Some(g) = &h.gravity {
            vector(self, "scene.gravity", g, dim)?;
        }
        Ok(())
    }

    /// `[solver]`.
    fn validate_solver(&self) -> Result<()> {
        let s = &self.solver;
        if !(s.dt_safety > 0.0 && s.dt_safety <= 1.0) {
            return Err(self.err(
                "solver.dt_safety",
                format!("expected a fraction in (0, 1], got {}", s.dt_safety),
            ));
        }
        if let Some(dt) = s.dt {
            positive(self, "solver.dt", dt)?;
        } else if s.allow_unstable_dt {
            return Err(self.err(
                "solver.allow_unstable_dt",
                "applies to a fixed step: set solver.dt too, or remove it",
            ));
        }
        if !(s.switch_ratio > 0.0 && s.switch_ratio <= 1.0) {
            return Err(self.err(
                "solver.switch_ratio",
                format!("expected a fraction in (0, 1], got {}", s.switch_ratio),
            ));
        }
        positive(self, "solver.energy_guard", s.energy_guard)?;
        positive(self, "solver.verlet_skin", s.verlet_skin)?;
        if s.max_radius_ratio.is_nan() || s.max_radius_ratio < 1.0 {
            return Err(self.err(
                "solver.max_radius_ratio",
                format!("expected a number ≥ 1, got {}", s.max_radius_ratio),
            ));
        }
        if s.bridge_layers < 1 {
            return Err(self.err("solver.bridge_layers", "expected at least 1 layer"));
        }
        positive(self, "solver.penalty_beta", s.penalty_beta)?;
        if s.max_particles == Some(0) {
            return Err(self.err("solver.max_particles", "expected at least 1 particle"));
        }
        if !(s.max_conversion_fraction > 0.0 && s.max_conversion_fraction <= 1.0) {
            return Err(self.err(
                "solver.max_conversion_fraction",
                format!(
                    "expected a fraction in (0, 1], got {}",
                    s.max_conversion_fraction
                ),
            ));
        }
        nonneg(
            self,
            "solver.bulk_viscosity.linear",
            s.bulk_viscosity.linear,
        )?;
        nonneg(
            self,
            "solver.bulk_viscosity.quadratic",
            s.bulk_viscosity.quadratic,
        )?;
        Ok(())
    }

    /// `[fragments]`.
    fn validate_fragments(&self) -> Result<()> {
        if self.fragments.min_particles < 1 {
            return Err(self.err("fragments.min_particles", "expected at least 1"));
        }
        Ok(())
    }

    /// `[[material]]` (after the check that the scene has a body at all).
    fn validate_materials(&self) -> Result<()> {
        if self.bodies.is_empty() {
            return Err(self.err("body", "the scene has no [[body]]: expected at least one"));
        }
        for (i, m) in self.materials.iter().enumerate() {
            let k = |f: &str| format!("material[{i}].{f}");
            if self.materials[..i].iter().any(|o| o.name == m.name) {
                return Err(self.err(
                    k("name"),
                    format!("material \"{}\" is defined twice", m.name),
                ));
            }
            positive(self, &k("density"), m.density)?;
            positive(self, &k("young"), m.young)?;
            if !(m.poisson > -1.0 && m.poisson < 0.5) {
                return Err(self.err(
                    k("poisson"),
                    format!("expected −1 < ν < 0.5, got {}", m.poisson),
                ));
            }
            for (f, v) in [
                ("tresca_strength", m.tresca_strength),
                ("tensile_strength", m.tensile_strength),
                ("shear_strength", m.shear_strength),
            ] {
                if let Some(v) = v {
                    positive(self, &k(f), v)?;
                }
            }
            nonneg(self, &k("friction"), m.friction)?;
            if let Some(a) = m.friction_angle {
                if !(0.0..90.0).contains(&a) {
                    return Err(self.err(
                        k("friction_angle"),
                        format!("expected an angle 0 ≤ φ < 90 (degrees), got {a}"),
                    ));
                }
            }
            if !(m.damping_ratio >= 0.0 && m.damping_ratio < 1.0) {
                return Err(self.err(
                    k("damping_ratio"),
                    format!("expected 0 ≤ ζ < 1, got {}", m.damping_ratio),
                ));
            }
            if let Some(c) = &m.contact {
                positive(self, &k("contact.kn"), c.kn)?;
                if let Some(kt) = c.kt {
                    nonneg(self, &k("contact.kt"), kt)?;
                }
                nonneg(self, &k("contact.gamma_n"), c.gamma_n)?;
            }
        }
        Ok(())
    }

    /// `[[body]]`: returns (body, particle radius) of the bodies with particles.
    fn validate_bodies(&self) -> Result<Vec<(usize, f64)>> {
        let h = &self.scene;
        let dim = h.dimension;
        let mut radii = Vec::new();
        // Elements of the generated meshes so far (Gmsh meshes are bounded by their file).
        let mut elements = 0usize;
        for (i, b) in self.bodies.iter().enumerate() {
            let k = |f: &str| format!("body[{i}].{f}");
            if self.bodies[..i].iter().any(|o| o.name == b.name) {
                return Err(self.err(k("name"), format!("body \"{}\" is defined twice", b.name)));
            }
            let Some((_, m)) = self.material(&b.material) else {
                return Err(self.err(
                    k("material"),
                    format!(
                        "no material named \"{}\" (defined: {})",
                        b.material,
                        names(self.materials.iter().map(|m| &m.name))
                    ),
                ));
            };
            match (&b.mesh, dim) {
                (MeshCfg::Rectangle { .. } | MeshCfg::Annulus { .. }, 3) => {
                    return Err(self.err(k("mesh.generator"), "a 2D generator (rectangle, annulus) in a 3D scene: expected box, arch_dam or file"));
                }
                (MeshCfg::Box { .. } | MeshCfg::ArchDam { .. }, 2) => {
                    return Err(self.err(k("mesh.generator"), "a 3D generator (box, arch_dam) in a 2D scene: expected rectangle, annulus or file"));
                }
                _ => {}
            }
            self.validate_mesh(i, &b.mesh, &mut elements)?;
            if let Some(v) = &b.initial_velocity {
                vector(self, &k("initial_velocity"), v, dim)?;
            }
            if let Some(r) = &b.discrete_region {
                if b.method != Method::Adaptive {
                    return Err(self.err(
                        k("discrete_region"),
                        "only an `adaptive` body starts partly converted: remove discrete_region or use method = \"adaptive\"",
                    ));
                }
                self.validate_region(&k("discrete_region"), r)?;
            }
            let granular = b.method == Method::Dem && !b.bonded;
            if m.contact.is_some() && !granular {
                return Err(self.err(k("material"), format!("material \"{}\" has a `contact` law (k_n, k_T given), which only granular bodies take: use method = \"dem\" with bonded = false, or a material without `contact`", m.name)));
            }
            if let Some(a) = b.lattice_constant {
                if !granular {
                    return Err(self.err(k("lattice_constant"), "only granular bodies (method = \"dem\", bonded = false) take a lattice_constant"));
                }
                if dim != 3 {
                    return Err(self.err(
                        k("lattice_constant"),
                        "lattice_constant is the fcc cube edge of 3D packings; a 2D scene has none",
                    ));
                }
                positive(self, &k("lattice_constant"), a)?;
            }
            if b.particle_mass != ParticleMass::Lattice && !granular {
                return Err(self.err(k("particle_mass"), "only granular bodies (method = \"dem\", bonded = false) take particle_mass = \"sphere\": bonded packings need the lattice mass of their wave speed"));
            }
            match b.method {
                Method::Fem => {
                    if b.particle_radius.is_some() {
                        return Err(self.err(k("particle_radius"), "a `fem` body has no particles: remove particle_radius or use method = \"dem\"/\"adaptive\""));
                    }
                }
                Method::Dem | Method::Adaptive => {
                    let Some(r) = b.particle_radius else {
                        return Err(self.err(
                            k("particle_radius"),
                            format!(
                                "a `{}` body needs particle_radius (m)",
                                if b.method == Method::Dem {
                                    "dem"
                                } else {
                                    "adaptive"
                                }
                            ),
                        ));
                    };
                    positive(self, &k("particle_radius"), r)?;
                    radii.push((i, r));
                    if (b.bonded || b.method == Method::Adaptive)
                        && (m.tensile_strength.is_none() || m.shear_strength.is_none())
                    {
                        return Err(self.err(k("material"), format!("bonded particles need tensile_strength and shear_strength in material \"{}\"", m.name)));
                    }
                    let lat = if dim == 2 {
                        let e = crate::fem::Elastic::new(m.density, m.young, m.poisson, 2, h.plane);
                        crate::dem::lattice::hex_2d(e.lambda, e.mu, h.thickness).map(|_| ())
                    } else {
                        crate::dem::lattice::fcc_3d(m.young, m.poisson, 2.0 * r).map(|_| ())
                    };
                    if let Err(msg) = lat {
                        return Err(self.err(
                            format!(
                                "material[{}].poisson",
                                self.material(&b.material).unwrap().0
                            ),
                            msg,
                        ));
                    }
                }
            }
            if b.method == Method::Adaptive && m.tresca_strength.is_none() {
                return Err(self.err(
                    k("material"),
                    format!(
                        "an adaptive body needs tresca_strength in material \"{}\"",
                        m.name
                    ),
                ));
            }
            if b.method == Method::Adaptive {
                use crate::coupling::trigger::Criterion;
                let need = match self.solver.trigger {
                    Criterion::Tresca => None,
                    Criterion::Rankine => {
                        m.tensile_strength.is_none().then_some("tensile_strength")
                    }
                    Criterion::MohrCoulomb => {
                        if m.friction_angle.is_none() {
                            Some("friction_angle")
                        } else {
                            m.tensile_strength.is_none().then_some("tensile_strength")
                        }
                    }
                };
                if let Some(key) = need {
                    let (mi, _) = self.material(&b.material).unwrap();
                    return Err(self.err(
                        format!("material[{mi}].{key}"),
                        format!(
                            "solver.trigger = \"{}\" needs {key} in material \"{}\" (of adaptive body \"{}\")",
                            self.solver.trigger.name(),
                            m.name,
                            b.name
                        ),
                    ));
                }
            }
        }
        if let (Some(lo), Some(hi)) = (
            radii.iter().map(|r| r.1).reduce(f64::min),
            radii.iter().map(|r| r.1).reduce(f64::max),
        ) {
            if hi / lo > self.solver.max_radius_ratio {
                let (imax, _) = radii.iter().find(|r| r.1 == hi).unwrap();
                return Err(self.err(
                    format!("body[{imax}].particle_radius"),
                    format!(
                        "r_max/r_min = {:.3} over the scene's particles exceeds solver.max_radius_ratio = {} (the stable step would be set by the smallest particles)",
                        hi / lo,
                        self.solver.max_radius_ratio
                    ),
                ));
            }
        }
        Ok(radii)
    }

    /// `scene.periodic_box`, against the particle radii of the bodies.
    fn validate_periodic_box(&self, radii: &[(usize, f64)]) -> Result<()> {
        let h = &self.scene;
        let dim = h.dimension;
        if let Some(pb) = &h.periodic_box {
            vector(self, "scene.periodic_box.min", &pb.min, dim)?;
            vector(self, "scene.periodic_box.max", &pb.max, dim)?;
            if let Some(i) = self.bodies.iter().position(|b| b.method != Method::Dem) {
                return Err(self.err(
                    format!("body[{i}].method"),
                    "a scene with a periodic_box holds `dem` bodies only (elements do not wrap)",
                ));
            }
            let r_max = radii.iter().map(|r| r.1).fold(0.0, f64::max);
            let r_min = radii.iter().map(|r| r.1).fold(f64::INFINITY, f64::min);
            let reach = 2.0 * r_max + self.solver.verlet_skin * r_min;
            for c in 0..dim {
                let side = pb.max[c] - pb.min[c];
                if side.is_nan() || side <= 2.0 * reach {
                    return Err(self.err(
                        "scene.periodic_box.max",
                        format!("side {c} is {side} m: expected more than twice the interaction reach 2 r_max + skin = {reach} m (the minimum image sees one copy of each neighbour)"),
                    ));
                }
            }
        }
        Ok(())
    }

    /// `[[zone]]`.
    fn validate_zones(&self) -> Result<()> {
        for (i, z) in self.zones.iter().enumerate() {
            let k = |f: &str| format!("zone[{i}].{f}");
            identifier(self, &k("name"), &z.name)?;
            if self.zones[..i].iter().any(|o| o.name == z.name) {
                return Err(self.err(k("name"), format!("zone \"{}\" is defined twice", z.name)));
            }
            self.body_ref(&k("body"), &z.body)?;
            self.validate_faces(&k("faces"), &z.faces)?;
            if let Some(hist) = &z.history {
                hist.validate().map_err(|m| self.err(k("history"), m))?;
            }
        }
        Ok(())
    }

    /// `[[support]]`.
    fn validate_supports(&self) -> Result<()> {
        for (i, s) in self.supports.iter().enumerate() {
            let k = |f: &str| format!("support[{i}].{f}");
            self.body_ref(&k("body"), &s.body)?;
            match (&s.faces, &s.region, &s.plane) {
                (Some(f), None, None) => self.validate_faces(&k("faces"), f)?,
                (None, Some(r), None) => self.validate_region(&k("region"), r)?,
                (None, None, Some(p)) => {
                    let dim = self.scene.dimension;
                    vector(self, &k("plane.point"), &p.point, dim)?;
                    vector(self, &k("plane.normal"), &p.normal, dim)?;
                    if p.normal.iter().all(|&c| c == 0.0) {
                        return Err(self.err(k("plane.normal"), "the normal must not be zero"));
                    }
                }
                _ => {
                    return Err(self.err(
                        format!("support[{i}]"),
                        "expected exactly one of `faces`, `region` or `plane`",
                    ))
                }
            }
            if let Some(fix) = &s.fix {
                if fix.is_empty() {
                    return Err(self.err(
                        k("fix"),
                        "expected at least one of \"x\", \"y\", \"z\", \"normal\" (leave `fix` out to hold every component)",
                    ));
                }
                if self.scene.dimension == 2 && fix.contains(&Component::Z) {
                    return Err(self.err(k("fix"), "\"z\" is not a component of a 2D scene: expected \"x\", \"y\" or \"normal\""));
                }
                if fix.contains(&Component::Normal) && s.region.is_some() {
                    return Err(self.err(k("fix"), "\"normal\" needs a `plane` or `faces` to take the normal from, not a `region`"));
                }
            }
        }
        Ok(())
    }

    /// `[[monitor]]`.
    fn validate_monitors(&self) -> Result<()> {
        let dim = self.scene.dimension;
        for (i, m) in self.monitors.iter().enumerate() {
            let k = |f: &str| format!("monitor[{i}].{f}");
            identifier(self, &k("name"), &m.name)?;
            if self.monitors[..i].iter().any(|o| o.name == m.name) {
                return Err(self.err(
                    k("name"),
                    format!("monitor \"{}\" is defined twice", m.name),
                ));
            }
            vector(self, &k("point"), &m.point, dim)?;
            if let Some(b) = &m.body {
                self.body_ref(&k("body"), b)?;
            }
        }
        Ok(())
    }

    /// `[[wall]]`.
    fn validate_walls(&self) -> Result<()> {
        let dim = self.scene.dimension;
        for (i, w) in self.walls.iter().enumerate() {
            let k = |f: &str| format!("wall[{i}].{f}");
            vector(self, &k("point"), &w.point, dim)?;
            vector(self, &k("normal"), &w.normal, dim)?;
            if w.normal.iter().map(|c| c * c).sum::<f64>() <= 0.0 {
                return Err(self.err(k("normal"), "the normal must not be zero"));
            }
            if self.material(&w.material).is_none() {
                return Err(self.err(
                    k("material"),
                    format!("no material named \"{}\"", w.material),
                ));
            }
        }
        Ok(())
    }

    fn body_ref(&self, key: &str, name: &str) -> Result<()> {
        if self.body(name).is_none() {
            return Err(self.err(
                key,
                format!(
                    "no body named \"{name}\" (defined: {})",
                    names(self.bodies.iter().map(|b| &b.name))
                ),
            ));
        }
        Ok(())
    }

    fn validate_mesh(&self, i: usize, m: &MeshCfg, total: &mut usize) -> Result<()> {
        let k = |f: &str| format!("body[{i}].mesh.{f}");
        let finite = |key: &str, v: &[f64]| -> Result<()> {
            if v.iter().all(|c| c.is_finite()) {
                Ok(())
            } else {
                Err(self.err(key, "expected finite coordinates"))
            }
        };
        match m {
            MeshCfg::Rectangle {
                origin,
                size,
                cells,
                hole,
                diagonal,
            } => {
                if *diagonal == DiagonalCfg::Mirrored && cells[0] % 2 == 1 {
                    return Err(self.err(
                        k("diagonal"),
                        format!(
                            "\"mirrored\" needs an even number of cells along x, got {}",
                            cells[0]
                        ),
                    ));
                }
                finite(&k("origin"), origin)?;
                if let Some([ho, _]) = hole {
                    finite(&k("hole"), ho)?;
                }
                for (c, v) in size.iter().enumerate() {
                    positive(self, &format!("{}[{c}]", k("size")), *v)?;
                }
                let per_quad = if *diagonal == DiagonalCfg::Crossed {
                    4
                } else {
                    2
                };
                cells_ok(self, &k("cells"), cells, per_quad, total)?;
                if let Some([_, hs]) = hole {
                    for (c, v) in hs.iter().enumerate() {
                        positive(self, &format!("{}[1][{c}]", k("hole")), *v)?;
                    }
                }
            }
            MeshCfg::Annulus {
                centre,
                inner_radius,
                outer_radius,
                cells,
                diagonal,
            } => {
                match diagonal {
                    DiagonalCfg::Right => {}
                    DiagonalCfg::Mirrored if cells[1] % 4 == 0 => {}
                    DiagonalCfg::Mirrored => {
                        return Err(self.err(
                            k("diagonal"),
                            format!(
                                "\"mirrored\" needs a multiple of 4 cells around (the vertical line through the centre must run along cell edges), got {}",
                                cells[1]
                            ),
                        ))
                    }
                    other => {
                        return Err(self.err(
                            k("diagonal"),
                            format!(
                                "an annulus takes \"right\" or \"mirrored\" diagonals, got \"{}\"",
                                if *other == DiagonalCfg::Crossed { "crossed" } else { "alternating" }
                            ),
                        ))
                    }
                }
                finite(&k("centre"), centre)?;
                positive(self, &k("inner_radius"), *inner_radius)?;
                if outer_radius.is_nan()
                    || outer_radius <= inner_radius
                    || !outer_radius.is_finite()
                {
                    return Err(self.err(
                        k("outer_radius"),
                        format!(
                            "expected a radius > inner_radius = {inner_radius}, got {outer_radius}"
                        ),
                    ));
                }
                cells_ok(self, &k("cells"), cells, 2, total)?;
                if cells[1] < 3 {
                    return Err(self.err(k("cells"), "expected at least 3 cells around"));
                }
            }
            MeshCfg::Box {
                origin,
                size,
                cells,
            } => {
                finite(&k("origin"), origin)?;
                for (c, v) in size.iter().enumerate() {
                    positive(self, &format!("{}[{c}]", k("size")), *v)?;
                }
                cells_ok(self, &k("cells"), cells, 6, total)?;
            }
            MeshCfg::ArchDam {
                height,
                crest_length,
                crest_thickness,
                base_thickness,
                radius_crest,
                radius_base,
                cells,
                upstream_overhang,
            } => {
                for (f, v) in [
                    ("height", *height),
                    ("crest_length", *crest_length),
                    ("crest_thickness", *crest_thickness),
                    ("base_thickness", *base_thickness),
                    ("radius_crest", *radius_crest),
                    ("radius_base", *radius_base),
                ] {
                    positive(self, &k(f), v)?;
                }
                if !upstream_overhang.is_finite() {
                    return Err(self.err(k("upstream_overhang"), "expected a finite number"));
                }
                if 2.0 * radius_crest <= *crest_length {
                    return Err(self.err(k("radius_crest"), format!("the crest chord {crest_length} m needs an arch radius > half of it, got {radius_crest} m")));
                }
                let base_chord = generators::ARCH_DAM_BASE_CHORD_RATIO * crest_length;
                if 2.0 * radius_base <= base_chord {
                    return Err(self.err(k("radius_base"), format!("the base chord {base_chord} m needs an arch radius > half of it, got {radius_base} m")));
                }
                if crest_thickness >= radius_crest {
                    return Err(self.err(k("crest_thickness"), "must be smaller than radius_crest"));
                }
                if base_thickness >= radius_base {
                    return Err(self.err(k("base_thickness"), "must be smaller than radius_base"));
                }
                cells_ok(self, &k("cells"), cells, 6, total)?;
            }
            MeshCfg::File { path, group } => {
                if group.as_deref().is_some_and(str::is_empty) {
                    return Err(self.err(
                        k("group"),
                        "expected the name of a physical group, got an empty string",
                    ));
                }
                let full = self.resolve(path);
                if !full.exists() {
                    return Err(self.err(
                        k("path"),
                        format!("mesh file {} does not exist", full.display()),
                    ));
                }
            }
        }
        Ok(())
    }

    fn validate_faces(&self, key: &str, f: &Faces) -> Result<()> {
        let n = [
            f.group.is_some(),
            f.below.is_some(),
            f.above.is_some(),
            f.inside.is_some(),
            f.all.is_some(),
        ]
        .iter()
        .filter(|&&b| b)
        .count();
        if n != 1 {
            return Err(self.err(
                key,
                "expected exactly one of `group`, `below`, `above`, `inside`, `all`",
            ));
        }
        for (s, v) in [("below", f.below), ("above", f.above)] {
            if let Some(v) = v {
                if !v.is_finite() {
                    return Err(self.err(format!("{key}.{s}"), "expected a finite number"));
                }
            }
        }
        if let Some(r) = &f.inside {
            self.validate_region(&format!("{key}.inside"), r)?;
        }
        Ok(())
    }

    fn validate_region(&self, key: &str, r: &Region) -> Result<()> {
        let dim = self.scene.dimension;
        match r {
            Region::Circle { centre, radius } => {
                if dim != 2 {
                    return Err(self.err(
                        format!("{key}.circle"),
                        "a circle is a 2D region: use sphere in 3D",
                    ));
                }
                vector(self, &format!("{key}.circle.centre"), centre, 2)?;
                positive(self, &format!("{key}.circle.radius"), *radius)?;
            }
            Region::Sphere { centre, radius } => {
                if dim != 3 {
                    return Err(self.err(
                        format!("{key}.sphere"),
                        "a sphere is a 3D region: use circle in 2D",
                    ));
                }
                vector(self, &format!("{key}.sphere.centre"), centre, 3)?;
                positive(self, &format!("{key}.sphere.radius"), *radius)?;
            }
            Region::Group(g) => {
                if !key.ends_with("discrete_region") {
                    return Err(self.err(
                        format!("{key}.group"),
                        "a group region selects the cells of a body's Gmsh group: it applies to discrete_region (faces are selected by faces = { group = ... })",
                    ));
                }
                let file = key
                    .strip_suffix(".discrete_region")
                    .and_then(|b| b.strip_prefix("body["))
                    .and_then(|b| b.strip_suffix(']'))
                    .and_then(|i| i.parse::<usize>().ok())
                    .and_then(|i| self.bodies.get(i))
                    .is_some_and(|b| matches!(b.mesh, MeshCfg::File { .. }));
                if !file {
                    return Err(self.err(
                        format!("{key}.group"),
                        format!("the body's mesh is not a Gmsh file, so it has no group \"{g}\""),
                    ));
                }
            }
            Region::Box { min, max } => {
                vector(self, &format!("{key}.box.min"), min, dim)?;
                vector(self, &format!("{key}.box.max"), max, dim)?;
                if min.iter().zip(max).any(|(a, b)| a > b) {
                    return Err(self.err(
                        format!("{key}.box"),
                        "expected min ≤ max in every coordinate",
                    ));
                }
            }
        }
        Ok(())
    }

    /// A path relative to the scene file's folder.
    pub fn resolve(&self, p: &Path) -> PathBuf {
        if p.is_absolute() {
            p.to_path_buf()
        } else {
            self.path.parent().unwrap_or(Path::new(".")).join(p)
        }
    }
}

fn positive(s: &Scene, key: &str, v: f64) -> Result<()> {
    if v.is_finite() && v > 0.0 {
        Ok(())
    } else {
        Err(s.err(key, format!("expected a finite number > 0, got {v}")))
    }
}

fn nonneg(s: &Scene, key: &str, v: f64) -> Result<()> {
    if v.is_finite() && v >= 0.0 {
        Ok(())
    } else {
        Err(s.err(key, format!("expected a finite number ≥ 0, got {v}")))
    }
}

fn vector(s: &Scene, key: &str, v: &[f64], dim: usize) -> Result<()> {
    if v.len() != dim {
        return Err(s.err(
            key,
            format!(
                "expected {dim} components (the scene's dimension), got {}",
                v.len()
            ),
        ));
    }
    if v.iter().any(|c| !c.is_finite()) {
        return Err(s.err(key, "expected finite components"));
    }
    Ok(())
}

fn cells_ok<const N: usize>(
    s: &Scene,
    key: &str,
    c: &[usize; N],
    per_cell: usize,
    total: &mut usize,
) -> Result<()> {
    if c.contains(&0) {
        return Err(s.err(
            key,
            format!("expected at least 1 cell in every direction, got {c:?}"),
        ));
    }
    let (max, _) = size_limits();
    let n = c
        .iter()
        .try_fold(per_cell, |a, &b| a.checked_mul(b))
        .and_then(|n| n.checked_add(*total))
        .filter(|&n| n <= max);
    match n {
        Some(n) => {
            *total = n;
            Ok(())
        }
        None => Err(s.err(
            key,
            format!(
                "{c:?} makes more than the {max} elements a scene may hold (over all its bodies)"
            ),
        )),
    }
}

/// Default of the most elements, and of the most particles, a scene may hold (over all its
/// bodies): 10⁷ of either is several GB of state, beyond any scene this solver is meant for;
/// the bound turns a mistyped cell count or particle radius into a message instead of an
/// allocation that takes the machine down.
pub const MAX_ENTITIES: usize = 10_000_000;

static MAX_ELEMENTS: AtomicUsize = AtomicUsize::new(MAX_ENTITIES);
static MAX_PARTICLES: AtomicUsize = AtomicUsize::new(MAX_ENTITIES);

/// The most elements and the most particles a scene may hold (process-wide).
pub fn size_limits() -> (usize, usize) {
    (
        MAX_ELEMENTS.load(Ordering::Relaxed),
        MAX_PARTICLES.load(Ordering::Relaxed),
    )
}

/// Sets [`size_limits`] (the fuzz targets lower them to keep every input cheap).
pub fn set_size_limits(elements: usize, particles: usize) {
    MAX_ELEMENTS.store(elements, Ordering::Relaxed);
    MAX_PARTICLES.store(particles, Ordering::Relaxed);
}

fn identifier(s: &Scene, key: &str, name: &str) -> Result<()> {
    let ok = !name.is_empty()
        && name
            .chars()
            .next()
            .is_some_and(|c| c.is_ascii_alphabetic() || c == '_')
        && name.chars().all(|c| c.is_ascii_alphanumeric() || c == '_');
    if ok {
        Ok(())
    } else {
        Err(s.err(key, format!("\"{name}\" is not a valid name: expected letters, digits and `_`, starting with a letter (it becomes an FMU variable name)")))
    }
}

fn names<'a>(it: impl Iterator<Item = &'a String>) -> String {
    let v: Vec<String> = it.map(|s| format!("\"{s}\"")).collect();
    if v.is_empty() {
        "none".into()
    } else {
        v.join(", ")
    }
}
