//! Issue 18 item 4: symmetric discretisations. Touching-sphere packings are centred on the
//! body's bounding box (mirror symmetric about its vertical mid-line), the rectangle has a
//! crossed diagonal pattern and the annulus a mirrored one, and the tunnel scene uses them:
//! its packings have as many sites left as right, an elastic lining loaded on its invert
//! deforms as its mirror image to round-off, and (slow, `--ignored`) the full run converts
//! as many lining elements on each side to 1 %.

use demfem::scene::build::{self, Built};
use demfem::scene::Scene;
use demfem::step::{prime, Stepper};
use demfem::world::World;
use nalgebra::Vector3;
use std::path::Path;

fn built(text: &str, path: &Path) -> (World, Built) {
    let sc = Scene::parse(text, path).expect("scene parses");
    let (mut w, b) = build::build(&sc).expect("scene builds");
    prime(&mut w);
    (w, b)
}

fn tunnel_text() -> (String, std::path::PathBuf) {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("examples/scenes/tunnel.toml");
    (std::fs::read_to_string(&path).expect("tunnel scene"), path)
}

/// Largest distance from a point of `pts` to the mirror image (about x = `xm`) of its nearest
/// partner in `pts`, and the counts left and right of `xm` (points within `tol` of it apart).
fn mirror_gap(pts: &[Vector3<f64>], xm: f64, tol: f64) -> (f64, usize, usize) {
    let mut worst = 0.0f64;
    for p in pts {
        let m = Vector3::new(2.0 * xm - p.x, p.y, p.z);
        let d = pts
            .iter()
            .map(|q| (q - m).norm())
            .fold(f64::INFINITY, f64::min);
        worst = worst.max(d);
    }
    let left = pts.iter().filter(|p| p.x < xm - tol).count();
    let right = pts.iter().filter(|p| p.x > xm + tol).count();
    (worst, left, right)
}

/// A DEM rectangle whose width is no whole number of diameters: the packing is mirror
/// symmetric about the box's vertical mid-line (every particle's mirror image is a particle,
/// to 1e-12 of the diameter: round-off of coordinates of order 1 m), and in
/// the 3D box about the mid-plane x when the number of half-cube steps across is even.
#[test]
fn packings_are_centred_on_the_bounding_box() {
    let r = 0.01;
    let text = format!(
        r#"[scene]
name = "pack"
dimension = 2
end_time = 1e-4
output_interval = 1e-4
[[material]]
name = "c"
density = 2400.0
young = 30e9
poisson = 0.2
tensile_strength = 3e6
shear_strength = 6e6
[[body]]
name = "b"
material = "c"
method = "dem"
particle_radius = {r}
mesh = {{ generator = "rectangle", origin = [0.013, 0.0], size = [0.6137, 0.3], cells = [6, 3] }}
"#
    );
    let (w, _) = built(&text, Path::new("pack.toml"));
    let x = &w.dem.as_ref().unwrap().x;
    let xm = 0.013 + 0.5 * 0.6137;
    let (gap, left, right) = mirror_gap(x, xm, 1e-9);
    println!(
        "2D: {} particles, {left} left, {right} right, mirror gap {gap:.2e} m",
        x.len()
    );
    assert!(gap <= 1e-12 * 2.0 * r, "mirror gap {gap:e}");
    assert_eq!(left, right);
    // 3D: 0.51 m across, less the two radii, is 34.6 half-cube steps a/2 = √2 r: 34 steps,
    // even, so the fcc sites are mirror symmetric about x = 0.255.
    let text3 = text
        .replace("dimension = 2", "dimension = 3")
        .replace(
            r#"generator = "rectangle", origin = [0.013, 0.0], size = [0.6137, 0.3], cells = [6, 3]"#,
            r#"generator = "box", origin = [0.0, 0.0, 0.0], size = [0.51, 0.2, 0.2], cells = [5, 2, 2]"#,
        );
    let (w, _) = built(&text3, Path::new("pack3.toml"));
    let x = &w.dem.as_ref().unwrap().x;
    let (gap, left, right) = mirror_gap(x, 0.255, 1e-9);
    println!(
        "3D: {} particles, {left} left, {right} right, mirror gap {gap:.2e} m",
        x.len()
    );
    assert!(gap <= 1e-12 * 2.0 * r, "mirror gap {gap:e}");
    assert_eq!(left, right);
}

/// The tunnel scene's packings: the box's particles and the lining's lazy lattice sites have
/// as many members left of the axis x = 0 as right (the issue measured 274 / 263 for the box
/// before centring), each the mirror image of another.
#[test]
fn the_tunnel_packings_are_left_right_symmetric() {
    let (text, path) = tunnel_text();
    let (w, _) = built(&text, &path);
    let dem = w.dem.as_ref().unwrap();
    let (gap, left, right) = mirror_gap(&dem.x, 0.0, 1e-9);
    println!("box: {left} left, {right} right, mirror gap {gap:.2e} m");
    assert_eq!(left, right);
    assert!(gap <= 1e-12 * 0.02, "box mirror gap {gap:e}");
    let fem = w.fem.as_ref().unwrap();
    let bl = &w.coupling.as_ref().unwrap().lattice.bodies[0];
    let mut sites = Vec::new();
    bl.for_each_in_box(&bl.lo, &bl.hi, |key, _| {
        if let Some((_, p)) = bl.site(fem, key) {
            sites.push(p);
        }
    });
    let left = sites.iter().filter(|p| p.x < -1e-9).count();
    let right = sites.iter().filter(|p| p.x > 1e-9).count();
    println!(
        "lining lattice: {} sites, {left} left, {right} right",
        sites.len()
    );
    assert_eq!(left, right);
}

/// The tunnel's lining (annulus 16 × 424, outer face fixed) as an elastic FEM body loaded by
/// a pulse on the inner faces of its invert (|x| ≤ 0.3 m): with mirrored diagonals the
/// displacement field is its own mirror image (u_x(−x, y) = −u_x(x, y), u_y(−x, y) = u_y(x, y))
/// to 1e-9 of the largest displacement (the discrete equations are mirror images of each
/// other; node positions and sums differ by round-off only); with the default diagonals the
/// difference is of order 1 % (the issue measured 2.1 %), so the check can fail.
#[test]
fn an_elastic_lining_loaded_on_its_invert_deforms_as_its_mirror_image() {
    let asym = |diagonal: &str| -> f64 {
        let text = format!(
            r#"[scene]
name = "lining"
dimension = 2
end_time = 1e-3
output_interval = 1e-4
[[material]]
name = "masonry"
density = 1800.0
young = 5e9
poisson = 0.2
[[body]]
name = "lining"
material = "masonry"
method = "fem"
mesh = {{ generator = "annulus", centre = [0.0, 0.0], inner_radius = 1.5, outer_radius = 1.9, cells = [16, 424], diagonal = "{diagonal}" }}
[[support]]
body = "lining"
faces = {{ group = "outer" }}
[[zone]]
name = "invert"
body = "lining"
faces = {{ inside = {{ box = {{ min = [-0.3, -1.6], max = [0.3, -1.4] }} }} }}
history = {{ cos_bell = {{ peak = 1e6, width = 2e-4 }} }}
"#
        );
        let (mut w, _) = built(&text, Path::new("lining.toml"));
        let mut s = Stepper::new();
        s.advance(&mut w, 1e-3).unwrap();
        let f = w.fem.as_ref().unwrap();
        let (nr, nt) = (16usize, 424usize);
        let id = |i: usize, j: usize| (j % nt) * (nr + 1) + i;
        let scale = f.u.iter().map(|u| u.norm()).fold(0.0, f64::max);
        assert!(scale > 0.0);
        let mut worst = 0.0f64;
        for j in 0..nt {
            for i in 0..=nr {
                let (a, b) = (id(i, j), id(i, (nt + nt / 2 - j) % nt));
                assert!(
                    (f.x0[a].x + f.x0[b].x).abs() < 1e-12 && (f.x0[a].y - f.x0[b].y).abs() < 1e-12
                );
                let m = Vector3::new(-f.u[b].x, f.u[b].y, 0.0);
                worst = worst.max((f.u[a] - m).norm());
            }
        }
        println!(
            "{diagonal}: mirror asymmetry {:.2e} of {scale:.3e} m",
            worst / scale
        );
        worst / scale
    };
    assert!(asym("mirrored") <= 1e-9);
    assert!(asym("right") > 1e-3);
}

/// The full 4 ms tunnel run (slow: 137 s on the shared machine): the lining elements
/// converted left and right of the axis agree to 1 % (issue 18's target; it measured 7 % more
/// on one side with the corner-anchored packings and one-way diagonals).
///
/// NOT MET: with the symmetric discretisation this run converts 1548 elements left and 1581
/// right (2.1 %). The build is symmetric (the tests above); the run does not keep it: with
/// `solver.max_conversion_fraction = 1` (no per-subcycle cap) the counts are the same 1548 /
/// 1581, and with `dt_safety = 0.8999` instead of 0.9 (a 1e-4 change of the step) they are
/// 1559 / 1488 (4.7 %, the other side ahead): fragment impacts and bond breaks are threshold
/// events that let round-off differences grow, so one run's left/right difference is of a few
/// percent either way. Kept at the issue's target so that it tells.
#[test]
#[ignore]
fn the_tunnel_converts_as_much_left_as_right() {
    let (text, path) = tunnel_text();
    let (mut w, b) = built(&text, &path);
    let end = 4.0e-3;
    Stepper::new().advance(&mut w, end).unwrap();
    let f = w.fem.as_ref().unwrap();
    let demfem::scene::build::Placement::Fem { elems, .. } = &b.placement[1] else {
        panic!("the lining is in the FEM part")
    };
    let (mut left, mut right) = (0usize, 0usize);
    for e in elems.clone() {
        if f.elems[e].active {
            continue;
        }
        let xc: f64 = (0..3)
            .map(|k| f.x0[f.elems[e].nodes[k] as usize].x)
            .sum::<f64>()
            / 3.0;
        if xc < 0.0 {
            left += 1;
        } else {
            right += 1;
        }
    }
    let rel = (left as f64 - right as f64).abs() / (0.5 * (left + right) as f64);
    println!(
        "tunnel converted: {left} left, {right} right, difference {:.2} %",
        100.0 * rel
    );
    assert!(left + right > 100, "the blast converts part of the lining");
    assert!(rel <= 1e-2, "left {left}, right {right}");
}

/// The crossed rectangle (odd cell counts, 5 × 3): 4 triangles per quad around a centre node,
/// positively oriented, sides in their face groups; a plate fixed at its bottom and pushed on
/// its top centre deforms as its mirror image about the vertical centre line to 1e-9 of the
/// largest displacement ("mirrored" needs an even count along x; "right" is asymmetric).
#[test]
fn the_crossed_rectangle_is_symmetric_for_odd_cell_counts() {
    let m = demfem::mesh::generators::rectangle(
        [0.0, 0.0],
        [1.0, 0.6],
        [5, 3],
        demfem::mesh::generators::Diagonal::Crossed,
        None,
    );
    assert_eq!(m.cells.len(), 4 * 5 * 3);
    assert_eq!(m.nodes.len(), 6 * 4 + 5 * 3);
    assert!(m.check_cells().is_ok());
    assert!((m.total_measure() - 0.6).abs() < 1e-14);
    assert_eq!(m.face_groups["bottom"].len(), 5);
    assert_eq!(m.face_groups["left"].len(), 3);
    assert_eq!(m.face_groups["boundary"].len(), 16);
    let asym = |diagonal: &str| -> f64 {
        let text = format!(
            r#"[scene]
name = "crossed"
dimension = 2
end_time = 1e-3
output_interval = 1e-4
[solver]
dt = 1.0e-6
[[material]]
name = "steel"
density = 7850.0
young = 200e9
poisson = 0.3
[[body]]
name = "plate"
material = "steel"
method = "fem"
mesh = {{ generator = "rectangle", origin = [0.0, 0.0], size = [1.0, 0.6], cells = [5, 3], diagonal = "{diagonal}" }}
[[support]]
body = "plate"
faces = {{ below = 0.0 }}
[[zone]]
name = "top"
body = "plate"
faces = {{ inside = {{ box = {{ min = [0.4, 0.59], max = [0.6, 0.61] }} }} }}
history = {{ cos_bell = {{ peak = 50e6, width = 2.0e-4 }} }}
"#
        );
        let (mut w, _) = built(&text, Path::new("crossed.toml"));
        let mut s = Stepper::new();
        for _ in 0..300 {
            s.subcycle(&mut w, 1.0e-6).unwrap();
        }
        let f = w.fem.as_ref().unwrap();
        let scale = f.u.iter().map(|u| u.norm()).fold(0.0, f64::max);
        let mut worst = 0.0f64;
        for (k, x) in f.x0.iter().enumerate() {
            let m = (0..f.x0.len())
                .find(|&i| (f.x0[i] - Vector3::new(1.0 - x.x, x.y, 0.0)).norm() < 1e-12)
                .expect("mirror node");
            worst = worst.max((f.u[k] - Vector3::new(-f.u[m].x, f.u[m].y, 0.0)).norm());
        }
        println!(
            "{diagonal}: mirror asymmetry {:.2e} of {scale:.3e} m",
            worst / scale
        );
        worst / scale
    };
    assert!(asym("crossed") <= 1e-9);
    assert!(asym("right") > 1e-3);
}
