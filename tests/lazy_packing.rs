//! Oracles of the lazy packings of adaptive bodies (`coupling::lazy`): the reference is the
//! eager packing the builder generated before (`packing::pack_mesh` + `clear_of_boundary`,
//! bonded by `Dem::bond_body`).
//!
//! - The lattice as a function of position gives the same sites (positions bit for bit, in
//!   lattice order), the same owners and the same bond count as the eager packing, on an
//!   aligned rectangle, an annulus and an arch dam (curved boundaries, where the clearance
//!   rule removes sites), and a 3D box.
//! - Converting every element creates exactly those particles and bonds, and the particles'
//!   full masses sum to the body's mass (to round-off, 1e-12 relative: a sum of ~10³ positive
//!   terms).
//! - A conversion that would pass `solver.max_particles` stops with an error naming the key,
//!   the body and the sizes (at build time for a discrete region, at run time in the CLI with
//!   a non-zero exit code), and creates nothing.

use demfem::dem::packing::{self, BondSpec};
use demfem::dem::Dem;
use demfem::scene::build::{body_mesh, build};
use demfem::scene::Scene;
use std::path::Path;
use std::process::Command;

const MATERIAL: &str = r#"
[[material]]
name = "concrete"
density = 2400.0
young = 30e9
poisson = 0.2
tresca_strength = 4e6
tensile_strength = 3e6
shear_strength = 6e6
"#;

fn scene_2d(mesh: &str, radius: f64, extra: &str) -> String {
    format!(
        r#"
[scene]
name = "lazy"
dimension = 2
thickness = 0.1
end_time = 1.0e-4
output_interval = 1.0e-5
{extra}
{MATERIAL}
[[body]]
name = "wall"
material = "concrete"
method = "adaptive"
particle_radius = {radius}
mesh = {mesh}
"#
    )
}

fn scene_3d(mesh: &str, radius: f64) -> String {
    format!(
        r#"
[scene]
name = "lazy3"
dimension = 3
end_time = 1.0e-4
output_interval = 1.0e-5
{MATERIAL}
[[body]]
name = "block"
material = "concrete"
method = "adaptive"
particle_radius = {radius}
mesh = {mesh}
"#
    )
}

fn parse(text: &str) -> Scene {
    Scene::parse(text, Path::new("lazy.toml")).expect("scene parses")
}

/// Compares the lazy lattice of the scene's only body with the eager packing; returns the
/// number of sites.
fn same_as_eager(text: &str) -> usize {
    let scene = parse(text);
    let (mut world, _) = build(&scene).expect("builds");
    let mesh = body_mesh(&scene, 0, &scene.bodies[0]).expect("mesh");
    let r = scene.bodies[0].particle_radius.unwrap();
    let eager = packing::clear_of_boundary(
        &mesh,
        packing::pack_mesh(&mesh, r, scene.bodies[0].lattice_constant),
        r,
    );
    let fem = world.fem.as_ref().unwrap();
    let cpl = world.coupling.as_ref().unwrap();
    let bl = &cpl.lattice.bodies[0];
    assert!(
        !cpl.lattice.counted[0],
        "the lattice pass waits for a conversion"
    );
    let mut lazy = Vec::new();
    bl.for_each_in_box(&bl.lo, &bl.hi, |key, _| {
        if let Some((e, p)) = bl.site(fem, key) {
            lazy.push((e, p));
        }
    });
    assert_eq!(lazy.len(), eager.len(), "site count");
    for (k, (l, s)) in lazy.iter().zip(&eager).enumerate() {
        assert_eq!(l.1, s.x, "site {k}: position");
        assert_eq!(l.0, s.cell, "site {k}: owner");
    }
    // Bonds of the eager packing.
    let mut dem = Dem::new(mesh.dim);
    for s in &eager {
        dem.add_particle(s.x, r, 1.0, 1.0, 1.0, 0, 0);
    }
    let spec = BondSpec {
        kn: 1.0,
        ks: 1.0,
        damping_ratio: 0.0,
        friction: 0.5,
        rn: 1.0,
        rt: 1.0,
    };
    let bonds = dem.bond_body(0, 1e-6, spec);
    let d = world.dem.as_ref().unwrap();
    assert_eq!(d.len(), 0, "no particle before a conversion");
    // Converting everything creates exactly the eager packing.
    let ne = fem.elems.len();
    let body_mass: f64 = fem
        .elems
        .iter()
        .map(|e| fem.materials[e.material as usize].density * e.volume)
        .sum();
    world.coupling.as_mut().unwrap().queue = (0..ne as u32).collect();
    demfem::step::apply_conversions(&mut world);
    demfem::step::growth_error(&world).expect("no limit reached");
    let d = world.dem.as_ref().unwrap();
    let cpl = world.coupling.as_ref().unwrap();
    assert_eq!(d.len(), eager.len(), "particles created");
    assert_eq!(d.bonds.len(), bonds, "bonds created");
    assert_eq!(
        d.bond_stats.initial, bonds,
        "bond count of the full packing"
    );
    let mut created: Vec<[u64; 3]> = d
        .x_ref
        .iter()
        .map(|x| [x.x, x.y, x.z].map(f64::to_bits))
        .collect();
    let mut want: Vec<[u64; 3]> = eager
        .iter()
        .map(|s| [s.x.x, s.x.y, s.x.z].map(f64::to_bits))
        .collect();
    created.sort_unstable();
    want.sort_unstable();
    assert_eq!(created, want, "the created particles are the eager sites");
    let full: f64 = cpl.full_mass.iter().sum();
    assert!(
        (full - body_mass).abs() <= 1e-12 * body_mass,
        "full masses {full} vs body mass {body_mass}"
    );
    for e in 0..ne {
        assert!(!cpl.carriers(e).is_empty(), "element {e} has carriers");
    }
    println!("{} sites, {bonds} bonds", eager.len());
    eager.len()
}

#[test]
fn rectangle_sites_owners_bonds_as_eager() {
    let n = same_as_eager(&scene_2d(
        r#"{ generator = "rectangle", origin = [0.0, 0.0], size = [0.5, 0.2], cells = [10, 4] }"#,
        0.01,
        "",
    ));
    assert!(n > 100);
}

#[test]
fn coarse_particles_siteless_elements_as_eager() {
    // Particles larger than elements: many elements own no site and are carried by the
    // nearest one.
    same_as_eager(&scene_2d(
        r#"{ generator = "rectangle", origin = [0.0, 0.0], size = [0.5, 0.2], cells = [20, 8] }"#,
        0.02,
        "",
    ));
}

#[test]
fn annulus_curved_boundary_as_eager() {
    same_as_eager(&scene_2d(
        r#"{ generator = "annulus", centre = [0.0, 0.0], inner_radius = 0.3, outer_radius = 0.5, cells = [4, 48] }"#,
        0.01,
        "",
    ));
}

#[test]
fn box_3d_as_eager() {
    same_as_eager(&scene_3d(
        r#"{ generator = "box", origin = [0.0, 0.0, 0.0], size = [0.3, 0.2, 0.2], cells = [6, 4, 4] }"#,
        0.02,
    ));
}

#[test]
fn arch_dam_3d_as_eager() {
    same_as_eager(&scene_3d(
        r#"{ generator = "arch_dam", height = 30.0, crest_length = 60.0, crest_thickness = 3.0, base_thickness = 8.0, upstream_overhang = 1.0, radius_crest = 40.0, radius_base = 30.0, cells = [12, 2, 6] }"#,
        0.8,
    ));
}

#[test]
fn particle_limit_at_build_names_key_body_and_sizes() {
    let text = scene_2d(
        r#"{ generator = "rectangle", origin = [0.0, 0.0], size = [0.5, 0.2], cells = [10, 4] }
discrete_region = { circle = { centre = [0.25, 0.1], radius = 0.1 } }"#,
        0.01,
        "[solver]\nmax_particles = 20",
    );
    let err = match build(&parse(&text)) {
        Ok(_) => panic!("the discrete region needs more than 20 particles"),
        Err(e) => e.to_string(),
    };
    println!("{err}");
    assert!(err.contains("solver.max_particles"), "{err}");
    assert!(err.contains("\"wall\""), "{err}");
    assert!(err.contains("limit of 20 particles"), "{err}");
}

#[test]
fn particle_limit_at_run_time_stops_the_cli_cleanly() {
    let text = std::fs::read_to_string("tests/scenes/good/adaptive_impact_small.toml").unwrap();
    let text = text.replacen(
        "[[material]]",
        "[solver]\nmax_particles = 150\n\n[[material]]",
        1,
    );
    let dir = std::env::temp_dir().join(format!("demfem_lazy_limit_{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let path = dir.join("limited.toml");
    std::fs::write(&path, text).unwrap();
    let out = Command::new(env!("CARGO_BIN_EXE_demfem"))
        .args(["run", path.to_str().unwrap(), "--quiet", "--out"])
        .arg(dir.join("out"))
        .output()
        .unwrap();
    let err = format!(
        "{}{}",
        String::from_utf8_lossy(&out.stdout),
        String::from_utf8_lossy(&out.stderr)
    );
    println!("{err}");
    assert_ne!(out.status.code(), Some(0), "the run must fail");
    assert!(out.status.code().is_some(), "no abort or signal");
    assert!(err.contains("solver.max_particles"), "{err}");
    assert!(err.contains("\"plate\""), "{err}");
    assert!(err.contains("limited.toml"), "{err}");
    assert!(!err.contains("panicked"), "{err}");
    let _ = std::fs::remove_dir_all(&dir);
}
