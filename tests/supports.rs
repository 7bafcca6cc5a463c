//! Issue 18.3: supports by component (`fix = ["x"]`, rollers) and symmetry planes
//! (`plane = {..}` with `fix = ["normal"]`), in 2D and 3D.
//!
//! - A half model with a symmetry plane equals the full model on the mirrored nodes to
//!   round-off: the checkerboard ("alternating") rectangle with an even number of columns is
//!   mirror symmetric about its middle, and its left half is the half model's own mesh, so the
//!   two discrete problems are the same equations (the half's plane nodes carry half the mass
//!   and half the force of the full model's); only the summation order differs.
//! - A roller lets the body slide: it exerts no force along its free component, so the centre
//!   of mass of a body pushed along it moves as ½ (F/M) t², while the held component stays 0.

use demfem::scene::{build, Scene};
use demfem::step::{prime, Stepper};
use demfem::world::World;
use nalgebra::Vector3;
use std::path::Path;

fn world_of(text: &str) -> World {
    let sc = Scene::parse(text, Path::new("supports.toml")).expect("scene parses");
    let (mut w, _) = build::build(&sc).expect("scene builds");
    prime(&mut w);
    w
}

fn error_of(text: &str) -> String {
    match Scene::parse(text, Path::new("supports.toml")).and_then(|sc| build::build(&sc)) {
        Ok(_) => panic!("accepted:\n{text}"),
        Err(e) => e.to_string(),
    }
}

const STEEL: &str = r#"
[[material]]
name = "steel"
density = 7850.0
young = 200e9
poisson = 0.3
"#;

fn plate(width: f64, cols: usize, extra: &str) -> String {
    plate_with("alternating", width, cols, extra)
}

fn plate_with(diagonal: &str, width: f64, cols: usize, extra: &str) -> String {
    format!(
        r#"[scene]
name = "sym"
dimension = 2
end_time = 1e-3
output_interval = 1e-3
[solver]
dt = 1.0e-6
{STEEL}
[[body]]
name = "plate"
material = "steel"
method = "fem"
mesh = {{ generator = "rectangle", origin = [0.0, 0.0], size = [{width}, 0.5], cells = [{cols}, 4], diagonal = "{diagonal}" }}
[[support]]
body = "plate"
faces = {{ below = 0.0 }}
[[zone]]
name = "top"
body = "plate"
faces = {{ above = 0.5 }}
history = {{ cos_bell = {{ peak = 50e6, width = 2.0e-4, arrival = 0.0 }} }}
{extra}"#
    )
}

/// Half of a symmetric plate (left half, symmetry plane x = 1 holding the normal component)
/// against the full plate: the nodal displacements of the half equal those of the full plate's
/// left half to round-off (1e-9 of the largest displacement, over 300 steps of 1 µs, below 0.6 of
/// the stable step), and the full plate's right half mirrors its left half equally closely.
#[test]
fn half_model_with_a_symmetry_plane_matches_the_full_model() {
    let full_text = plate(2.0, 8, "");
    let half_text = plate(
        1.0,
        4,
        "[[support]]\nbody = \"plate\"\nplane = { point = [1.0, 0.0], normal = [1.0, 0.0] }\nfix = [\"normal\"]\n",
    );
    let mut full = world_of(&full_text);
    let mut half = world_of(&half_text);
    assert!(
        1e-6 < 0.6 * full.stable_dt_raw(),
        "dt is well below the stable step"
    );
    let (mut a, mut b) = (Stepper::new(), Stepper::new());
    for _ in 0..30 {
        a.advance(&mut full, 1e-5).expect("full runs");
        b.advance(&mut half, 1e-5).expect("half runs");
    }
    let (ff, hf) = (full.fem.as_ref().unwrap(), half.fem.as_ref().unwrap());
    let scale = ff.u.iter().map(|u| u.norm()).fold(0.0, f64::max);
    assert!(scale > 1e-7, "the load moved the plate: {scale}");
    let find = |x: &Vector3<f64>| {
        ff.x0
            .iter()
            .position(|y| (x - y).norm() < 1e-9)
            .unwrap_or_else(|| panic!("no node at {x:?}"))
    };
    let (mut worst_half, mut worst_mirror) = (0.0f64, 0.0f64);
    for (x, u) in hf.x0.iter().zip(&hf.u) {
        let k = find(x);
        worst_half = worst_half.max((ff.u[k] - u).norm());
        let m = find(&Vector3::new(2.0 - x.x, x.y, 0.0));
        let mirrored = Vector3::new(-ff.u[m].x, ff.u[m].y, 0.0);
        worst_mirror = worst_mirror.max((ff.u[k] - mirrored).norm());
    }
    println!(
        "half vs full {:.2e}, full vs mirror {:.2e} (of {scale:.3e} m)",
        worst_half / scale,
        worst_mirror / scale
    );
    assert!(
        worst_half <= 1e-9 * scale,
        "half vs full: {worst_half:e} of {scale:e}"
    );
    assert!(
        worst_mirror <= 1e-9 * scale,
        "mirror: {worst_mirror:e} of {scale:e}"
    );
    // The plane nodes of the half hold x exactly and move in y.
    let on_plane: Vec<usize> = (0..hf.x0.len()).filter(|&i| hf.x0[i].x == 1.0).collect();
    assert_eq!(on_plane.len(), 5);
    assert!(on_plane.iter().all(|&i| hf.u[i].x == 0.0));
    assert!(on_plane.iter().any(|&i| hf.u[i].y != 0.0));
}

/// Centre-of-mass displacement Σ m u / Σ m of the FEM part.
fn com(w: &World) -> Vector3<f64> {
    let f = w.fem.as_ref().unwrap();
    let m: f64 = f.mass.iter().sum();
    f.mass
        .iter()
        .zip(&f.u)
        .map(|(m, u)| u * *m)
        .sum::<Vector3<f64>>()
        / m
}

/// A 2D bar on a roller (bottom face, `fix = ["y"]`) pushed by a constant pressure on its left
/// end slides: the centre of mass moves ½ (F/M) t² along x (1e-9 relative: internal forces sum
/// to zero and central differences integrate a constant acceleration exactly, so only
/// round-off remains), the bottom nodes keep u_y = 0 exactly and move along x; with the bottom
/// held in every component the centre of mass moves less than 1 % of that (only the elastic
/// strain of the strip, of order p·L/E).
#[test]
fn a_roller_lets_the_body_slide() {
    let text = |fix: &str| {
        format!(
            r#"[scene]
name = "roller"
dimension = 2
end_time = 1e-3
output_interval = 1e-3
[solver]
dt = 1.0e-6
{STEEL}
[[body]]
name = "bar"
material = "steel"
method = "fem"
mesh = {{ generator = "rectangle", origin = [0.0, 0.0], size = [1.0, 0.1], cells = [20, 2] }}
[[support]]
body = "bar"
faces = {{ below = 0.0 }}
{fix}
[[zone]]
name = "push"
body = "bar"
faces = {{ inside = {{ box = {{ min = [-0.01, -0.01], max = [0.01, 0.11] }} }} }}
history = {{ step = {{ value = 1e6, arrival = 0.0 }} }}
"#
        )
    };
    let t_end = 3e-4;
    let run = |fix: &str| {
        let mut w = world_of(&text(fix));
        let mut st = Stepper::new();
        for _ in 0..30 {
            st.advance(&mut w, t_end / 30.0).expect("runs");
        }
        w
    };
    let roller = run("fix = [\"y\"]");
    let (force, mass) = (1e6 * 0.1 * 1.0, 7850.0 * 1.0 * 0.1);
    let expect = 0.5 * force / mass * t_end * t_end;
    let c = com(&roller);
    println!("roller: com x {:.6e} m, ½(F/M)t² = {expect:.6e} m", c.x);
    assert!((c.x / expect - 1.0).abs() < 1e-9, "com {c:?} vs {expect:e}");
    let f = roller.fem.as_ref().unwrap();
    let bottom: Vec<usize> = (0..f.x0.len()).filter(|&i| f.x0[i].y == 0.0).collect();
    assert_eq!(bottom.len(), 21);
    assert!(bottom.iter().all(|&i| f.u[i].y == 0.0 && f.u[i].x > 0.0));
    let held = run("");
    let c = com(&held);
    println!("held: com x {:.3e} m", c.x);
    assert!(c.x.abs() < 1e-2 * expect, "held bar's com {c:?}");
}

/// 3D: a cube on a symmetry plane z = 0 (`plane` + `fix = ["normal"]`) pushed along x slides
/// like the 2D roller (½ (F/M) t² within 1e-9 relative), its plane nodes keeping u_z = 0 exactly.
#[test]
fn a_symmetry_plane_in_3d_holds_the_normal_only() {
    let text = format!(
        r#"[scene]
name = "cube"
dimension = 3
end_time = 1e-3
output_interval = 1e-3
[solver]
dt = 2.0e-6
{STEEL}
[[body]]
name = "cube"
material = "steel"
method = "fem"
mesh = {{ generator = "box", origin = [0.0, 0.0, 0.0], size = [0.2, 0.2, 0.2], cells = [3, 3, 3] }}
[[support]]
body = "cube"
plane = {{ point = [0.0, 0.0, 0.0], normal = [0.0, 0.0, 2.0] }}
fix = ["normal"]
[[zone]]
name = "push"
body = "cube"
faces = {{ inside = {{ box = {{ min = [-0.01, -0.01, -0.01], max = [0.01, 0.21, 0.21] }} }} }}
history = {{ step = {{ value = 1e6, arrival = 0.0 }} }}
"#
    );
    let mut w = world_of(&text);
    let t_end = 3e-4;
    let mut st = Stepper::new();
    for _ in 0..30 {
        st.advance(&mut w, t_end / 30.0).expect("runs");
    }
    let (force, mass) = (1e6 * 0.04, 7850.0 * 0.008);
    let expect = 0.5 * force / mass * t_end * t_end;
    let c = com(&w);
    println!("cube: com x {:.6e} m, ½(F/M)t² = {expect:.6e} m", c.x);
    assert!((c.x / expect - 1.0).abs() < 1e-9, "com {c:?} vs {expect:e}");
    let f = w.fem.as_ref().unwrap();
    let base: Vec<usize> = (0..f.x0.len()).filter(|&i| f.x0[i].z == 0.0).collect();
    assert_eq!(base.len(), 16);
    assert!(base.iter().all(|&i| f.u[i].z == 0.0 && f.u[i].x > 0.0));
}

/// Refusals name the key: a "normal" on a slanted plane, z in 2D, an empty list, two
/// selections, a plane holding no node.
#[test]
fn bad_supports_are_refused_with_the_key() {
    let e = error_of(&plate(
        1.0,
        4,
        "[[support]]\nbody = \"plate\"\nplane = { point = [1.0, 0.0], normal = [1.0, 1.0] }\nfix = [\"normal\"]\n",
    ));
    assert!(
        e.contains("support[1].fix") && e.contains("coordinate axis"),
        "{e}"
    );
    let e = error_of(&plate(
        1.0,
        4,
        "[[support]]\nbody = \"plate\"\nfaces = { all = true }\nfix = [\"normal\"]\n",
    ));
    assert!(
        e.contains("support[1].fix") && e.contains("share one normal"),
        "{e}"
    );
    let e = error_of(&plate(
        1.0,
        4,
        "[[support]]\nbody = \"plate\"\nfaces = { all = true }\nfix = [\"z\"]\n",
    ));
    assert!(e.contains("support[1].fix") && e.contains("2D"), "{e}");
    let e = error_of(&plate(
        1.0,
        4,
        "[[support]]\nbody = \"plate\"\nfaces = { all = true }\nfix = []\n",
    ));
    assert!(e.contains("support[1].fix"), "{e}");
    let e = error_of(&plate(
        1.0,
        4,
        "[[support]]\nbody = \"plate\"\nfaces = { all = true }\nregion = { box = { min = [0.0, 0.0], max = [1.0, 1.0] } }\n",
    ));
    assert!(
        e.contains("support[1]") && e.contains("exactly one of"),
        "{e}"
    );
    let e = error_of(&plate(
        1.0,
        4,
        "[[support]]\nbody = \"plate\"\nplane = { point = [5.0, 0.0], normal = [1.0, 0.0] }\n",
    ));
    assert!(
        e.contains("support[1].plane") && e.contains("fixes no node"),
        "{e}"
    );
}

/// Largest |u(x) − M u(M x)| over the nodes of a plate of width 2 after 300 µs of its uniform
/// top load, M the mirror about x = 1, relative to the largest displacement.
fn asymmetry(diagonal: &str) -> f64 {
    let mut w = world_of(&plate_with(diagonal, 2.0, 8, ""));
    let mut st = Stepper::new();
    for _ in 0..30 {
        st.advance(&mut w, 1e-5).expect("runs");
    }
    let f = w.fem.as_ref().unwrap();
    let scale = f.u.iter().map(|u| u.norm()).fold(0.0, f64::max);
    let mut worst = 0.0f64;
    for (x, u) in f.x0.iter().zip(&f.u) {
        let m =
            f.x0.iter()
                .position(|y| (Vector3::new(2.0 - x.x, x.y, 0.0) - y).norm() < 1e-9)
                .expect("mirrored node");
        worst = worst.max((u - Vector3::new(-f.u[m].x, f.u[m].y, 0.0)).norm());
    }
    worst / scale
}

/// Issue 18.4 (generators): `diagonal = "mirrored"` makes the rectangle mirror symmetric about
/// its vertical centre line, and a symmetric load then gives mirrored displacements within
/// 1e-9 relative (round-off; measured about 1e-15); the default "right" pattern does not (its
/// asymmetry is a discretisation effect, far above round-off: more than 1e-6, a thousand
/// times the bound).
#[test]
fn mirrored_diagonals_give_mirrored_displacements() {
    let mirrored = asymmetry("mirrored");
    let right = asymmetry("right");
    println!("asymmetry: mirrored {mirrored:.2e}, right {right:.2e}");
    assert!(mirrored <= 1e-9, "mirrored: {mirrored:e}");
    assert!(right > 1e-6, "right: {right:e}");
    let e = error_of(&plate_with("mirrored", 2.0, 7, ""));
    assert!(
        e.contains("body[0].mesh.diagonal") && e.contains("even number"),
        "{e}"
    );
}
