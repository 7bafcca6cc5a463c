//! Issue 18 item 2 (and item 3's 3D half model): Gmsh physical groups in scenes. One mesh file,
//! several bodies (`mesh = { generator = "file", path, group }`), each with its material and
//! method; bodies made of groups of one file share the nodes of their common faces (one node:
//! tied, a conforming interface); `discrete_region = { group = ... }`; coincident unfused
//! nodes reported with their count; an unknown group refused with the list of the groups.
//!
//! The small files are hand-written under tests/data/; the bar and the 3D box are written by
//! [`write_msh`] (MSH 4.1 ASCII, one entity per physical group) into a scratch folder.

#[path = "common/scratch.rs"]
mod scratch;

use demfem::mesh::generators;
use demfem::scene::build::{self, Built, Placement};
use demfem::scene::Scene;
use demfem::step::{prime, Stepper};
use demfem::world::World;
use nalgebra::Vector3;
use std::fmt::Write as _;
use std::path::{Path, PathBuf};

fn data(name: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("tests/data")
        .join(name)
}

fn built(text: &str) -> (World, Built) {
    let sc = Scene::parse(text, Path::new("groups.toml")).expect("scene parses");
    let (mut w, b) = build::build(&sc).expect("scene builds");
    prime(&mut w);
    (w, b)
}

fn error_of(text: &str) -> String {
    match Scene::parse(text, Path::new("groups.toml")).and_then(|sc| build::build(&sc)) {
        Ok(_) => panic!("accepted:\n{text}"),
        Err(e) => e.to_string(),
    }
}

const MATERIALS: &str = r#"
[[material]]
name = "concrete"
density = 2400.0
young = 30e9
poisson = 0.2
tresca_strength = 30e6
tensile_strength = 3e6
shear_strength = 6e6

[[material]]
name = "rock"
density = 2700.0
young = 50e9
poisson = 0.25
"#;

fn header(dim: usize) -> String {
    format!(
        "[scene]\nname = \"groups\"\ndimension = {dim}\nend_time = 1e-3\noutput_interval = 1e-4\n"
    )
}

fn file_body(name: &str, material: &str, method: &str, path: &Path, group: &str) -> String {
    let group = if group.is_empty() {
        String::new()
    } else {
        format!(", group = \"{group}\"")
    };
    format!(
        "[[body]]\nname = \"{name}\"\nmaterial = \"{material}\"\nmethod = \"{method}\"\nmesh = {{ generator = \"file\", path = \"{}\"{group} }}\n",
        path.display()
    )
}

fn nodes_of(b: &Built, body: usize) -> &[usize] {
    match &b.placement[body] {
        Placement::Fem { nodes, .. } => nodes,
        Placement::Dem { .. } => panic!("body {body} is not in the FEM part"),
    }
}

/// Two physical surfaces of one file → two bodies with their own materials, sharing the two
/// nodes of their common edge: 6 nodes (not 8), the shared nodes' lumped mass the sum of both
/// sides' (ρ A t/3 per triangle), each element the material of its body, and a zone on all of
/// a body's boundary does not load the tied interface.
#[test]
fn two_groups_make_two_tied_bodies_with_their_materials() {
    let path = data("two_groups.msh");
    let text = format!(
        "{}{MATERIALS}{}{}[[zone]]\nname = \"skin\"\nbody = \"dam\"\nfaces = {{ all = true }}\n",
        header(2),
        file_body("dam", "concrete", "fem", &path, "concrete"),
        file_body("foundation", "rock", "fem", &path, "rock"),
    );
    let (w, b) = built(&text);
    assert!(b.warnings.is_empty(), "warnings: {:?}", b.warnings);
    let f = w.fem.as_ref().unwrap();
    assert_eq!(f.x0.len(), 6, "the interface nodes are shared");
    assert_eq!(f.elems.len(), 4);
    for (e, el) in f.elems.iter().enumerate() {
        let expected = if e < 2 { 0 } else { 1 };
        assert_eq!(el.material, expected, "element {e}");
        assert_eq!(el.body, expected, "element {e}");
    }
    // Nodes (1, 0) and (1, 1): one concrete triangle and two rock triangles each (area 1/2).
    let (rho_c, rho_r) = (2400.0, 2700.0);
    let (dam, rock) = (nodes_of(&b, 0), nodes_of(&b, 1));
    for x in [Vector3::new(1.0, 0.0, 0.0), Vector3::new(1.0, 1.0, 0.0)] {
        let g = (0..6).find(|&i| f.x0[i] == x).expect("interface node");
        assert!(
            dam.contains(&g) && rock.contains(&g),
            "node {x:?} in both bodies"
        );
        let (n_c, n_r) = if x.y == 0.0 { (1.0, 2.0) } else { (2.0, 1.0) };
        let m = (n_c * rho_c + n_r * rho_r) * 0.5 / 3.0;
        assert!(
            (f.mass[g] - m).abs() <= 1e-12 * m,
            "node {x:?}: mass {} vs {m}",
            f.mass[g]
        );
    }
    // The dam's boundary is 4 edges, one of them the interface.
    assert_eq!(w.zones[0].faces.len(), 3);
}

/// Two bodies made of the same group overlap: refused, naming the Gmsh element and the body.
#[test]
fn overlapping_groups_are_refused() {
    let path = data("two_groups.msh");
    let text = format!(
        "{}{MATERIALS}{}{}",
        header(2),
        file_body("a", "concrete", "fem", &path, "concrete"),
        file_body("b", "rock", "fem", &path, "concrete"),
    );
    let e = error_of(&text);
    assert!(
        e.contains("body[1].mesh.group") && e.contains("Gmsh element 7") && e.contains("\"a\""),
        "{e}"
    );
}

/// An unknown group is refused naming it and listing the groups the file has.
#[test]
fn an_unknown_group_is_refused_with_the_groups_that_exist() {
    let path = data("two_groups.msh");
    let text = format!(
        "{}{MATERIALS}{}",
        header(2),
        file_body("dam", "concrete", "fem", &path, "granite"),
    );
    let e = error_of(&text);
    assert!(
        e.contains("body[0].mesh.group")
            && e.contains("\"granite\"")
            && e.contains("\"concrete\", \"rock\""),
        "{e}"
    );
}

/// Two rectangles that were not fused (3 node pairs at x = 1 with equal coordinates): a warning
/// with the count, as one body or as two; refused under `mesh.coincident_nodes = "error"`;
/// silent under "ignore". The fused file gives no warning (previous test).
#[test]
fn unfused_rectangles_give_a_warning_with_the_count() {
    let path = data("two_rectangles_unfused.msh");
    let one = format!(
        "{}{MATERIALS}{}",
        header(2),
        file_body("block", "concrete", "fem", &path, "")
    );
    let (w, b) = built(&one);
    assert_eq!(w.fem.as_ref().unwrap().x0.len(), 12);
    assert_eq!(b.warnings.len(), 1, "{:?}", b.warnings);
    assert!(
        b.warnings[0].starts_with("3 pairs of distinct nodes coincide")
            && b.warnings[0].contains("3 within body \"block\""),
        "{}",
        b.warnings[0]
    );
    let two = format!(
        "{}{MATERIALS}{}{}",
        header(2),
        file_body("l", "concrete", "fem", &path, "left part"),
        file_body("r", "rock", "fem", &path, "right part"),
    );
    let (_, b) = built(&two);
    assert_eq!(b.warnings.len(), 1);
    assert!(
        b.warnings[0].contains("3 between bodies \"l\" and \"r\""),
        "{}",
        b.warnings[0]
    );
    let e = error_of(&format!("{two}[mesh]\ncoincident_nodes = \"error\"\n"));
    assert!(
        e.contains("mesh.coincident_nodes") && e.contains("3 pairs"),
        "{e}"
    );
    let (_, b) = built(&format!("{two}[mesh]\ncoincident_nodes = \"ignore\"\n"));
    assert!(b.warnings.is_empty());
}

/// `discrete_region = { group = "rock" }` converts exactly the elements of that group at t = 0;
/// an unknown one is refused with the body's groups.
#[test]
fn a_discrete_region_by_group_converts_its_cells() {
    let path = data("two_groups.msh");
    let body = file_body("block", "concrete", "adaptive", &path, "");
    let text = format!(
        "{}{MATERIALS}{body}particle_radius = 0.05\ndiscrete_region = {{ group = \"rock\" }}\n",
        header(2)
    );
    let (w, _) = built(&text);
    let f = w.fem.as_ref().unwrap();
    let active: Vec<bool> = f.elems.iter().map(|e| e.active).collect();
    assert_eq!(active, vec![true, true, false, false]);
    assert!(!w.dem.as_ref().unwrap().is_empty());
    let e = error_of(&text.replace("group = \"rock\"", "group = \"granite\""));
    assert!(
        e.contains("discrete_region.group") && e.contains("\"concrete\", \"rock\""),
        "{e}"
    );
}

/// Writes an MSH 4.1 ASCII file of dimension `dim`: `cells` (0-based node indices) each with
/// its physical group, one entity per group; `faces` likewise as physical groups of dimension
/// `dim − 1`. Groups are `(tag, name)`; node tags are index + 1.
fn write_msh(
    path: &Path,
    dim: usize,
    nodes: &[Vector3<f64>],
    cells: &[(Vec<usize>, i32)],
    cell_groups: &[(i32, &str)],
    faces: &[(Vec<usize>, i32)],
    face_groups: &[(i32, &str)],
) {
    let mut s = String::from("$MeshFormat\n4.1 0 8\n$EndMeshFormat\n$PhysicalNames\n");
    writeln!(s, "{}", cell_groups.len() + face_groups.len()).unwrap();
    for (t, n) in face_groups {
        writeln!(s, "{} {t} \"{n}\"", dim - 1).unwrap();
    }
    for (t, n) in cell_groups {
        writeln!(s, "{dim} {t} \"{n}\"").unwrap();
    }
    s.push_str("$EndPhysicalNames\n$Entities\n");
    let (nf, nc) = (face_groups.len(), cell_groups.len());
    let counts = if dim == 2 {
        [0, nf, nc, 0]
    } else {
        [0, 0, nf, nc]
    };
    writeln!(s, "{} {} {} {}", counts[0], counts[1], counts[2], counts[3]).unwrap();
    // Bounding boxes are not read: the whole model's.
    for (t, _) in face_groups.iter().chain(cell_groups) {
        writeln!(s, "{t} 0 0 0 1 1 1 1 {t} 0").unwrap();
    }
    s.push_str("$EndEntities\n$Nodes\n");
    writeln!(
        s,
        "1 {} 1 {}\n{dim} {} 0 {}",
        nodes.len(),
        nodes.len(),
        cell_groups[0].0,
        nodes.len()
    )
    .unwrap();
    for k in 0..nodes.len() {
        writeln!(s, "{}", k + 1).unwrap();
    }
    for x in nodes {
        writeln!(s, "{:e} {:e} {:e}", x.x, x.y, x.z).unwrap();
    }
    s.push_str("$EndNodes\n$Elements\n");
    let blocks: Vec<(usize, i32, Vec<&Vec<usize>>)> = face_groups
        .iter()
        .map(|(t, _)| {
            (
                dim - 1,
                *t,
                faces.iter().filter(|f| f.1 == *t).map(|f| &f.0).collect(),
            )
        })
        .chain(cell_groups.iter().map(|(t, _)| {
            (
                dim,
                *t,
                cells.iter().filter(|c| c.1 == *t).map(|c| &c.0).collect(),
            )
        }))
        .collect();
    let total: usize = blocks.iter().map(|b| b.2.len()).sum();
    writeln!(s, "{} {total} 1 {total}", blocks.len()).unwrap();
    let mut tag = 0;
    for (d, t, list) in blocks {
        let ty = match (dim, d == dim) {
            (2, false) => 1,
            (2, true) | (3, false) => 2,
            _ => 4,
        };
        writeln!(s, "{d} {t} {ty} {}", list.len()).unwrap();
        for e in list {
            tag += 1;
            let ns: Vec<String> = e.iter().map(|n| (n + 1).to_string()).collect();
            writeln!(s, "{tag} {}", ns.join(" ")).unwrap();
        }
    }
    s.push_str("$EndElements\n");
    std::fs::write(path, s).expect("write msh");
}

/// Peak |σ_xx| over the two triangles of the strip's column starting at `x`, folded into `peak`.
fn column_stress(w: &World, x: f64, h: f64) -> f64 {
    let f = w.fem.as_ref().unwrap();
    let mut s = 0.0;
    let mut n = 0.0;
    for (e, el) in f.elems.iter().enumerate() {
        let xc = (0..3).map(|k| f.x0[el.nodes[k] as usize].x).sum::<f64>() / 3.0;
        if xc > x && xc < x + h {
            s += f.state[e].stress[(0, 0)];
            n += 1.0;
        }
    }
    assert_eq!(n, 2.0);
    s / n
}

/// A plane-strain strip (ν = 0, u_y held by a roller support, so a 1D bar) of two materials,
/// two groups of one Gmsh file: material 1 (c₁ = 1000 m/s, Z₁ = 1e6) on [0, 1] m, material 2
/// (c₂ = 2000 m/s, Z₂ = 2e6) on [1, 3] m, tied at x = 1. A compressive cos-bell pressure on
/// x = 0 (width 0.4 ms: 40 elements of 1 cm in material 1, 80 in material 2) sends an incident
/// stress pulse of amplitude σ₀; the interface transmits T = 2Z₂/(Z₁+Z₂) = 4/3 of it and
/// reflects R = (Z₂−Z₁)/(Z₁+Z₂) = 1/3 (same sign).
///
/// Tolerance 1 %: the peak of a smooth pulse of 40–80 elements per width on a lumped-mass
/// strip at C ≈ 0.9 is off the continuum value by the discrete dispersion, second order in
/// h/width (FEM-BAR-3: rate 2.00), a few 1e-3 here; the incident peak is held to the same 1 %
/// against σ₀ so that the measurement itself is checked. Untied (the same strip as two
/// unfused parts) nothing crosses: the transmitted peak is 0 and the pulse reflects whole.
#[test]
fn a_wave_crosses_a_tied_interface_with_the_impedance_ratio() {
    let dir = scratch::Scratch::new("groups-bar");
    let (h, n1, n2) = (0.01, 100usize, 200usize);
    let nx = n1 + n2;
    let sigma0 = 1e6;
    // (incident compression, reflected compression, reflected tension, transmitted
    // compression) peaks, warnings.
    let run = |fused: bool| -> (f64, f64, f64, f64, Vec<String>) {
        // Nodes: bottom and top rows; unfused: the column at x = 1 twice.
        let mut nodes = Vec::new();
        let mut id = vec![[0usize; 2]; nx + 1];
        let mut id2 = [0usize; 2];
        for (i, slot) in id.iter_mut().enumerate() {
            for (j, s) in slot.iter_mut().enumerate() {
                *s = nodes.len();
                nodes.push(Vector3::new(i as f64 * h, j as f64 * h, 0.0));
            }
        }
        if !fused {
            for (j, s) in id2.iter_mut().enumerate() {
                *s = nodes.len();
                nodes.push(Vector3::new(n1 as f64 * h, j as f64 * h, 0.0));
            }
        }
        let mut cells = Vec::new();
        for i in 0..nx {
            let g = if i < n1 { 1 } else { 2 };
            let left = if i == n1 && !fused { id2 } else { id[i] };
            let (p00, p01, p10, p11) = (left[0], left[1], id[i + 1][0], id[i + 1][1]);
            cells.push((vec![p00, p10, p11], g));
            cells.push((vec![p00, p11, p01], g));
        }
        let faces = vec![(vec![id[0][1], id[0][0]], 3)];
        let file = dir.join(format!("bar_{fused}.msh"));
        write_msh(
            &file,
            2,
            &nodes,
            &cells,
            &[(1, "soft"), (2, "stiff")],
            &faces,
            &[(3, "left")],
        );
        let text = format!(
            r#"[scene]
name = "bar"
dimension = 2
end_time = 1.9e-3
output_interval = 1e-4
[solver]
bulk_viscosity = {{ linear = 0.0, quadratic = 0.0 }}
[[material]]
name = "m1"
density = 1000.0
young = 1e9
poisson = 0.0
[[material]]
name = "m2"
density = 1000.0
young = 4e9
poisson = 0.0
{}{}[[zone]]
name = "push"
body = "soft"
faces = {{ group = "left" }}
history = {{ cos_bell = {{ peak = {sigma0}, width = 4e-4 }} }}
[[support]]
body = "soft"
region = {{ box = {{ min = [-1.0, -1.0], max = [4.0, 1.0] }} }}
fix = ["y"]
[[support]]
body = "stiff"
region = {{ box = {{ min = [-1.0, -1.0], max = [4.0, 1.0] }} }}
fix = ["y"]
"#,
            file_body("soft", "m1", "fem", &file, "soft"),
            file_body("stiff", "m2", "fem", &file, "stiff"),
        );
        let (mut w, b) = built(&text);
        let mut stepper = Stepper::new();
        let (mut incident, mut reflected, mut tension, mut transmitted) =
            (0.0f64, 0.0f64, 0.0f64, 0.0f64);
        while w.time < 1.9e-3 {
            let dt = w.step_size();
            stepper.subcycle(&mut w, dt).unwrap();
            let s1 = column_stress(&w, 0.5, h);
            // Incident peak passes x = 0.5 at 0.7 ms (gone by 0.9 ms); the reflection comes
            // back there from 1.3 ms; the transmitted peak passes x = 1.5 at 1.45 ms, and
            // nothing reflected from x = 3 is back there before 2.25 ms.
            if w.time < 1.0e-3 {
                incident = incident.max(-s1);
            } else {
                reflected = reflected.max(-s1);
                tension = tension.max(s1);
            }
            transmitted = transmitted.max(-column_stress(&w, 1.5, h));
        }
        (incident, reflected, tension, transmitted, b.warnings)
    };
    let (z1, z2) = (1e6, 2e6);
    let (t_exact, r_exact) = (2.0 * z2 / (z1 + z2), (z2 - z1) / (z1 + z2));
    let (inc, refl, _, trans, warnings) = run(true);
    println!(
        "tied: incident {:.5} σ0, transmitted {:.5} (exact {t_exact:.5}), reflected {:.5} (exact {r_exact:.5})",
        inc / sigma0,
        trans / inc,
        refl / inc
    );
    assert!(warnings.is_empty(), "{warnings:?}");
    assert!((inc / sigma0 - 1.0).abs() <= 1e-2, "incident {inc}");
    assert!(
        (trans / inc - t_exact).abs() <= 1e-2 * t_exact,
        "T = {}",
        trans / inc
    );
    assert!(
        (refl / inc - r_exact).abs() <= 1e-2 * r_exact,
        "R = {}",
        refl / inc
    );
    let (inc, refl, tension, trans, warnings) = run(false);
    println!(
        "unfused: incident {:.5} σ0, transmitted {:.3e}, reflected compression {:.5}, tension {:.5}",
        inc / sigma0,
        trans / inc,
        refl / inc,
        tension / inc
    );
    assert_eq!(warnings.len(), 1);
    assert!(warnings[0].starts_with("2 pairs"), "{}", warnings[0]);
    assert_eq!(trans, 0.0, "nothing crosses an untied interface");
    // A free end reflects the compression whole as tension (R = −1, to the 1 % above); what
    // compression follows is the dispersive ringing of the tail (C < 1 overshoot, FEM-BAR-2),
    // measured 1.8 %: bounded by 5 %, against 1/3 when tied.
    assert!(
        (tension / inc - 1.0).abs() <= 1e-2,
        "reflected tension {tension}"
    );
    assert!(refl <= 5e-2 * inc, "reflected compression {refl}");
}

/// Item 3 in 3D: a box [0, 2] × [0, 0.5] × [0, 0.5] m meshed mirror-symmetrically about x = 1
/// (the Kuhn cuboid on the left and its mirror image on the right, sharing the plane's
/// nodes), as one file with the groups "left" and "right". The full model (two tied bodies),
/// loaded by a pulse on its top and fixed at its bottom, against the half model (the body of
/// group "left" with a symmetry plane x = 1 holding u_x): the half's displacements equal the
/// full model's on the left half to 1e-9 of the largest displacement (the same discrete
/// equations: the plane's nodes carry half the mass and half the force; only summation order
/// differs), and the full model's right half mirrors its left. The same full model as one body
/// (no group) equals the two tied bodies to the same bound: the split into bodies changes
/// nothing.
#[test]
fn half_model_in_3d_matches_the_full_model() {
    let dir = scratch::Scratch::new("groups-3d");
    let left = generators::cuboid([0.0, 0.0, 0.0], [1.0, 0.5, 0.5], [4, 2, 2]);
    let mut nodes = left.nodes.clone();
    let mut mirror = vec![usize::MAX; nodes.len()];
    for (i, x) in left.nodes.iter().enumerate() {
        if x.x == 1.0 {
            mirror[i] = i;
        } else {
            mirror[i] = nodes.len();
            nodes.push(Vector3::new(2.0 - x.x, x.y, x.z));
        }
    }
    let mut cells: Vec<(Vec<usize>, i32)> = Vec::new();
    for c in &left.cells {
        cells.push((c.to_vec(), 1));
    }
    for c in &left.cells {
        // A mirror image is inverted: swap two nodes.
        cells.push((
            vec![mirror[c[1]], mirror[c[0]], mirror[c[2]], mirror[c[3]]],
            2,
        ));
    }
    let mut faces: Vec<(Vec<usize>, i32)> = Vec::new();
    for f in &left.face_groups["zmin"] {
        faces.push((f.to_vec(), 3));
        faces.push((f.iter().map(|&n| mirror[n]).collect(), 3));
    }
    for f in &left.face_groups["zmax"] {
        faces.push((f.to_vec(), 4));
        faces.push((f.iter().map(|&n| mirror[n]).collect(), 4));
    }
    let file = dir.join("box.msh");
    write_msh(
        &file,
        3,
        &nodes,
        &cells,
        &[(1, "left"), (2, "right")],
        &faces,
        &[(3, "bottom"), (4, "top")],
    );
    let body = |name: &str, group: &str| {
        format!(
            "{}[[support]]\nbody = \"{name}\"\nfaces = {{ group = \"bottom\" }}\n[[zone]]\nname = \"top_{name}\"\nbody = \"{name}\"\nfaces = {{ group = \"top\" }}\nhistory = {{ cos_bell = {{ peak = 50e6, width = 2.0e-4 }} }}\n",
            file_body(name, "steel", "fem", &file, group)
        )
    };
    let head = "[scene]\nname = \"box\"\ndimension = 3\nend_time = 1e-3\noutput_interval = 1e-3\n[solver]\ndt = 1.0e-6\n[[material]]\nname = \"steel\"\ndensity = 7850.0\nyoung = 200e9\nposson = 0.3\n".replace("posson", "poisson");
    let full = format!("{head}{}{}", body("l", "left"), body("r", "right"));
    let half = format!(
        "{head}{}[[support]]\nbody = \"l\"\nplane = {{ point = [1.0, 0.0, 0.0], normal = [1.0, 0.0, 0.0] }}\nfix = [\"normal\"]\n",
        body("l", "left")
    );
    let whole = format!("{head}{}", body("w", ""));
    let (mut fw, fb) = built(&full);
    let (mut hw, hb) = built(&half);
    let (mut ww, wb) = built(&whole);
    let mut steppers = [Stepper::new(), Stepper::new(), Stepper::new()];
    for _ in 0..300 {
        for (w, s) in [&mut fw, &mut hw, &mut ww].into_iter().zip(&mut steppers) {
            s.subcycle(w, 1.0e-6).unwrap();
        }
    }
    let (ff, hf, wf) = (
        fw.fem.as_ref().unwrap(),
        hw.fem.as_ref().unwrap(),
        ww.fem.as_ref().unwrap(),
    );
    let scale = ff.u.iter().map(|u| u.norm()).fold(0.0, f64::max);
    assert!(scale > 1e-7, "the load moved the box: {scale:e}");
    let (fl, fr, hl, wn) = (
        nodes_of(&fb, 0),
        nodes_of(&fb, 1),
        nodes_of(&hb, 0),
        nodes_of(&wb, 0),
    );
    assert_eq!(ff.x0.len(), nodes.len(), "the plane's nodes are shared");
    let (mut half_err, mut mirror_err, mut split_err) = (0.0f64, 0.0f64, 0.0f64);
    for k in 0..fl.len() {
        half_err = half_err.max((ff.u[fl[k]] - hf.u[hl[k]]).norm());
    }
    // The right body's mesh is the mirror part of the file: node positions give the partner.
    let find = |x: &Vector3<f64>| {
        (0..ff.x0.len())
            .find(|&i| (ff.x0[i] - x).norm() < 1e-12)
            .unwrap()
    };
    for &g in fr {
        let x = ff.x0[g];
        let m = find(&Vector3::new(2.0 - x.x, x.y, x.z));
        let mirrored = Vector3::new(-ff.u[m].x, ff.u[m].y, ff.u[m].z);
        mirror_err = mirror_err.max((ff.u[g] - mirrored).norm());
    }
    for &g in wn {
        split_err = split_err.max((wf.u[g] - ff.u[find(&wf.x0[g])]).norm());
    }
    println!(
        "3D: half vs full {:.2e}, mirror {:.2e}, one body vs two tied {:.2e} (of {scale:.3e} m)",
        half_err / scale,
        mirror_err / scale,
        split_err / scale
    );
    assert!(half_err <= 1e-9 * scale, "half vs full {half_err:e}");
    assert!(mirror_err <= 1e-9 * scale, "mirror {mirror_err:e}");
    assert!(split_err <= 1e-9 * scale, "one body vs two {split_err:e}");
    let plane: Vec<usize> = hl.iter().copied().filter(|&g| hf.x0[g].x == 1.0).collect();
    assert_eq!(plane.len(), 9);
    assert!(plane.iter().all(|&g| hf.u[g].x == 0.0));
}
