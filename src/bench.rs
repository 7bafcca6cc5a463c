//! `demfem bench`: throughput of whole subcycles on synthetic scenes, single- or multi-threaded:
//! tet4 and tri3 element-cycles per second (FEM only, bulk viscosity on) and DEM particle-steps
//! per second on a bonded lattice (bonds, rotation) and on a loose granular packing (contacts
//! with friction). A figure is the median over `repeats` runs, each after a warm-up subcycle.

use crate::scene::{build::build, Scene};
use crate::step::Stepper;
use std::path::Path;
use std::time::Instant;

/// One measured case.
#[derive(Clone, Debug)]
pub struct Case {
    /// What was run.
    pub name: String,
    /// Entities (elements or particles).
    pub entities: usize,
    /// Subcycles per run.
    pub steps: usize,
    /// Entity-steps per second (median).
    pub rate: f64,
}

fn scene(text: &str) -> Scene {
    Scene::parse(text, Path::new("<bench>")).expect("bench scene is valid")
}

const CONCRETE: &str = r#"
[[material]]
name = "concrete"
density = 2400.0
young = 30e9
poisson = 0.2
tensile_strength = 1e9
shear_strength = 1e9
friction = 0.5
damping_ratio = 0.05
"#;

/// The scene texts of the cases at linear resolution `size`: tet4, tri3, bonded DEM lattice,
/// loose granular packing (also used by `benches/`).
pub fn texts(size: usize) -> Vec<(&'static str, String)> {
    let n3 = size;
    let n2 = size * 5;
    let tet = format!(
        r#"[scene]
name = "bench_tet4"
dimension = 3
end_time = 1.0
output_interval = 1.0
{CONCRETE}
[[body]]
name = "block"
material = "concrete"
method = "fem"
mesh = {{ generator = "box", origin = [0.0, 0.0, 0.0], size = [1.0, 1.0, 1.0], cells = [{n3}, {n3}, {n3}] }}
initial_velocity = [0.0, 0.0, -1.0]
[[support]]
body = "block"
faces = {{ below = 0.0 }}
"#
    );
    let tri = format!(
        r#"[scene]
name = "bench_tri3"
dimension = 2
end_time = 1.0
output_interval = 1.0
{CONCRETE}
[[body]]
name = "plate"
material = "concrete"
method = "fem"
mesh = {{ generator = "rectangle", origin = [0.0, 0.0], size = [1.0, 1.0], cells = [{n2}, {n2}] }}
initial_velocity = [0.0, -1.0]
[[support]]
body = "plate"
faces = {{ below = 0.0 }}
"#
    );
    let r = 0.5 / (size as f64 * 0.75);
    let lattice = format!(
        r#"[scene]
name = "bench_dem_bonded"
dimension = 3
end_time = 1.0
output_interval = 1.0
{CONCRETE}
[[body]]
name = "block"
material = "concrete"
method = "dem"
particle_radius = {r}
mesh = {{ generator = "box", origin = [0.0, 0.0, 0.0], size = [1.0, 1.0, 1.0], cells = [1, 1, 1] }}
initial_velocity = [0.0, 0.0, -1.0]
[[support]]
body = "block"
faces = {{ below = 0.0 }}
"#
    );
    let granular = lattice
        .replace("bench_dem_bonded", "bench_dem_granular")
        .replace("method = \"dem\"", "method = \"dem\"\nbonded = false")
        .replace(
            "initial_velocity = [0.0, 0.0, -1.0]",
            "initial_velocity = [0.0, 0.0, -0.1]",
        );
    vec![
        ("tet4 element-cycles", tet),
        ("tri3 element-cycles", tri),
        ("DEM bonded particle-steps", lattice),
        ("DEM granular particle-steps", granular),
    ]
}

/// Runs the benchmark cases at linear resolution `size` with `threads` threads.
pub fn run(size: usize, threads: usize, steps: usize, repeats: usize) -> Vec<Case> {
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(threads)
        .build()
        .expect("thread pool");
    let mut out = Vec::new();
    for (name, text) in texts(size) {
        let mut sc = scene(&text);
        sc.solver.parallel = threads > 1;
        sc.solver.energy_guard = f64::INFINITY;
        let mut rates = Vec::new();
        let mut entities = 0;
        for _ in 0..repeats {
            let (mut w, _) = build(&sc).expect("bench scene builds");
            entities = w.elements().max(w.particles());
            let mut st = Stepper::new();
            let dt = w.step_size();
            pool.install(|| {
                st.subcycle(&mut w, dt).expect("warm-up");
                let t0 = Instant::now();
                for _ in 0..steps {
                    st.subcycle(&mut w, dt).expect("bench step");
                }
                rates.push((entities * steps) as f64 / t0.elapsed().as_secs_f64());
            });
        }
        rates.sort_by(f64::total_cmp);
        out.push(Case {
            name: name.to_string(),
            entities,
            steps,
            rate: rates[rates.len() / 2],
        });
    }
    out
}

/// The periodic granular fcc packing of `examples/scenes/bench/granular_fcc.toml` with
/// `cells`³ fcc cells (4 spheres each, every one touching its 12 neighbours), at rest.
pub fn granular_fcc(cells: usize) -> String {
    let a = 0.0141421356;
    let l = cells as f64 * a;
    format!(
        r#"[scene]
name = "bench_granular_fcc"
dimension = 3
end_time = 1.0
output_interval = 1.0
vtk_interval = 0.0
periodic_box = {{ min = [0.0, 0.0, 0.0], max = [{l}, {l}, {l}] }}
[solver]
dt = 1.0e-6
verlet_skin = 0.198019802
dashpot = "overlap_end"
energy_guard = 1.0
[[material]]
name = "grain"
density = 2500.0
young = 1.0e9
poisson = 0.25
friction = 0.5
contact = {{ kn = 1.0e5, gamma_n = 50.0 }}
[[body]]
name = "grains"
material = "grain"
method = "dem"
bonded = false
particle_radius = 0.00505
lattice_constant = {a}
particle_mass = "sphere"
mesh = {{ generator = "box", origin = [0.0, 0.0, 0.0], size = [{l}, {l}, {l}], cells = [1, 1, 1] }}
"#
    )
}

/// A parsed scene of bench text (panics on an invalid one: bench texts are fixed).
pub fn parse(text: &str) -> Scene {
    scene(text)
}
