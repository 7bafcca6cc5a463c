//! Oracles: mesh measures and conformity computed by hand.
//!
//! Tests of the mesh generators and of the Gmsh reader: counts, measures, orientation,
//! conformity and face groups against values computed by hand.
//!
//! Tolerances: a generated coordinate is a few roundings (ε ≈ 1.1e-16 relative) away from its
//! exact value, so a cell measure is within ~10ε of exact and a sum of N cells within ~10·N·ε
//! relative (N ≤ a few thousand here, so < 1e-12), which is why exact sums are checked to 1e-12.

use demfem::mesh::generators::*;
use demfem::mesh::gmsh::read_msh;
use demfem::mesh::{Mesh, NONE};
use nalgebra::Vector3;
use std::collections::BTreeSet;
use std::f64::consts::PI;
use std::path::{Path, PathBuf};

/// Relative closeness.
fn close(a: f64, b: f64, rel: f64) -> bool {
    (a - b).abs() <= rel * b.abs().max(1e-300)
}

macro_rules! assert_close {
    ($a:expr, $b:expr, $rel:expr) => {{
        let (a, b): (f64, f64) = ($a, $b);
        assert!(
            close(a, b, $rel),
            "{} = {a} is not {b} (rel. tol. {})",
            stringify!($a),
            $rel
        );
    }};
}

/// Length (2D) or area (3D) of a face.
fn face_measure(m: &Mesh, f: &[usize; 3]) -> f64 {
    let (a, b) = (m.nodes[f[0]], m.nodes[f[1]]);
    if m.dim == 2 {
        assert_eq!(f[2], NONE);
        (b - a).norm()
    } else {
        0.5 * (b - a).cross(&(m.nodes[f[2]] - a)).norm()
    }
}

fn group_measure(m: &Mesh, name: &str) -> f64 {
    m.face_groups[name].iter().map(|f| face_measure(m, f)).sum()
}

/// Sorted node set of a face (`NONE` slots dropped).
fn key(f: &[usize; 3]) -> Vec<usize> {
    let mut k: Vec<usize> = f.iter().copied().filter(|&n| n != NONE).collect();
    k.sort_unstable();
    k
}

/// Sorted node sets of all boundary faces of `m`.
fn boundary_keys(m: &Mesh) -> BTreeSet<Vec<usize>> {
    m.boundary_faces().iter().map(|f| key(&f.nodes)).collect()
}

/// Every cell positive, every face of every group a boundary face with `dim` nodes, the group
/// "boundary" exactly the boundary, and each group face oriented outward (its normal, from the
/// node order, agrees with the outward normal of the mesh's boundary face).
fn check_common(m: &Mesh) {
    assert!(m.check_cells().is_ok(), "bad cell: {:?}", m.check_cells());
    for c in 0..m.cells.len() {
        assert!(m.cell_measure(c) > 0.0);
    }
    let boundary: std::collections::BTreeMap<Vec<usize>, Vector3<f64>> = m
        .boundary_faces()
        .iter()
        .map(|f| (key(&f.nodes), f.normal))
        .collect();
    for (name, faces) in &m.face_groups {
        for f in faces {
            assert_eq!(key(f).len(), m.dim, "group {name}: face {f:?}");
            let normal = boundary
                .get(&key(f))
                .unwrap_or_else(|| panic!("group {name}: face {f:?} is not a boundary face"));
            let (a, b) = (m.nodes[f[0]], m.nodes[f[1]]);
            let n = if m.dim == 2 {
                Vector3::new(b.y - a.y, a.x - b.x, 0.0)
            } else {
                (b - a).cross(&(m.nodes[f[2]] - a))
            };
            assert!(
                n.dot(normal) > 0.0,
                "group {name}: face {f:?} points inward"
            );
        }
    }
    let all: BTreeSet<Vec<usize>> = m.face_groups["boundary"].iter().map(key).collect();
    assert_eq!(
        all.len(),
        m.face_groups["boundary"].len(),
        "duplicate boundary faces"
    );
    assert_eq!(all, boundary.keys().cloned().collect::<BTreeSet<_>>());
    // Every node is used by a cell.
    let mut used = vec![false; m.nodes.len()];
    for c in 0..m.cells.len() {
        for &n in m.cell_nodes(c) {
            used[n] = true;
        }
    }
    assert!(used.iter().all(|&u| u), "unused node");
}

// ------------------------------------------------------------------------------------------
// rectangle

#[test]
fn rectangle_counts_area_and_sides_both_patterns() {
    for pattern in [Diagonal::Right, Diagonal::Alternating] {
        let m = rectangle([-1.0, 2.0], [3.0, 1.5], [6, 4], pattern, None);
        check_common(&m);
        assert_eq!(m.dim, 2);
        assert_eq!(m.nodes.len(), 7 * 5);
        assert_eq!(m.cells.len(), 2 * 6 * 4);
        assert!(m.nodes.iter().all(|x| x.z == 0.0));
        assert!(m.cells.iter().all(|c| c[3] == NONE));
        assert_close!(m.total_measure(), 4.5, 1e-12);
        assert_close!(group_measure(&m, "left"), 1.5, 1e-12);
        assert_close!(group_measure(&m, "right"), 1.5, 1e-12);
        assert_close!(group_measure(&m, "bottom"), 3.0, 1e-12);
        assert_close!(group_measure(&m, "top"), 3.0, 1e-12);
        assert_close!(group_measure(&m, "boundary"), 9.0, 1e-12);
        assert_eq!(m.face_groups["left"].len(), 4);
        assert_eq!(m.face_groups["bottom"].len(), 6);
        assert_eq!(m.face_groups["boundary"].len(), 20);
        assert!(!m.face_groups.contains_key("hole"));
        // Side groups lie on their sides (exact coordinates: grid ends are origin + size).
        assert!(m.face_groups["left"]
            .iter()
            .all(|f| m.nodes[f[0]].x == -1.0 && m.nodes[f[1]].x == -1.0));
        assert!(m.face_groups["top"]
            .iter()
            .all(|f| m.nodes[f[0]].y == 3.5 && m.nodes[f[1]].y == 3.5));
        let (lo, hi) = m.bounds();
        assert_eq!((lo.x, lo.y, hi.x, hi.y), (-1.0, 2.0, 2.0, 3.5));
    }
}

/// The diagonal of the quad made of cells 2q and 2q + 1: the node pair they share that is not
/// a quad side (the longer shared edge).
fn shared_diagonal(m: &Mesh, q: usize) -> Vec<usize> {
    let a: BTreeSet<usize> = m.cell_nodes(2 * q).iter().copied().collect();
    let b: BTreeSet<usize> = m.cell_nodes(2 * q + 1).iter().copied().collect();
    a.intersection(&b).copied().collect()
}

#[test]
fn rectangle_diagonal_patterns() {
    let nx = 4;
    let right = rectangle([0.0, 0.0], [4.0, 2.0], [nx, 2], Diagonal::Right, None);
    let alt = rectangle([0.0, 0.0], [4.0, 2.0], [nx, 2], Diagonal::Alternating, None);
    for j in 0..2 {
        for i in 0..nx {
            let q = j * nx + i;
            let node = |i: usize, j: usize| j * (nx + 1) + i;
            let up = vec![node(i, j), node(i + 1, j + 1)];
            let down = vec![node(i + 1, j), node(i, j + 1)];
            let sorted = |mut v: Vec<usize>| {
                v.sort_unstable();
                v
            };
            assert_eq!(shared_diagonal(&right, q), sorted(up.clone()));
            let expected = if (i + j) % 2 == 0 { up } else { down };
            assert_eq!(shared_diagonal(&alt, q), sorted(expected));
        }
    }
}

/// With one row of `Diagonal::Right` cells, the lumped (row-sum, area/3 per node) mass of each
/// column of two nodes is the same for all interior columns and half of it at both ends:
/// the strip behaves like a uniform 1D chain.
#[test]
fn rectangle_single_row_right_is_a_uniform_chain() {
    let nx = 10;
    let m = rectangle([0.0, 0.0], [5.0, 0.5], [nx, 1], Diagonal::Right, None);
    check_common(&m);
    let mut mass = vec![0.0; m.nodes.len()];
    for c in 0..m.cells.len() {
        for &n in m.cell_nodes(c) {
            mass[n] += m.cell_measure(c) / 3.0;
        }
    }
    let column = |i: usize| mass[i] + mass[nx + 1 + i];
    let interior = 5.0 * 0.5 / nx as f64; // one cell's area
    for i in 1..nx {
        assert_close!(column(i), interior, 1e-12);
    }
    assert_close!(column(0), interior / 2.0, 1e-12);
    assert_close!(column(nx), interior / 2.0, 1e-12);
}

#[test]
fn rectangle_with_hole() {
    // 4 × 2 plate, 0.5 m cells, hole [1, 3] × [0.5, 1.5] aligned with grid lines: 4 × 2 quads
    // removed and the 3 grid nodes strictly inside the hole dropped.
    for pattern in [Diagonal::Right, Diagonal::Alternating] {
        let hole = ([1.0, 0.5], [2.0, 1.0]);
        let m = rectangle([0.0, 0.0], [4.0, 2.0], [8, 4], pattern, Some(hole));
        check_common(&m);
        assert_eq!(m.cells.len(), 2 * (32 - 8));
        assert_eq!(m.nodes.len(), 45 - 3);
        assert_close!(m.total_measure(), 8.0 - 2.0, 1e-12);
        assert_close!(group_measure(&m, "hole"), 2.0 * (2.0 + 1.0), 1e-12);
        assert_eq!(m.face_groups["hole"].len(), 2 * (4 + 2));
        assert_close!(group_measure(&m, "left"), 2.0, 1e-12);
        assert_close!(group_measure(&m, "top"), 4.0, 1e-12);
        assert_close!(group_measure(&m, "boundary"), 12.0 + 6.0, 1e-12);
        // The cavity walls are on the hole's sides.
        for f in &m.face_groups["hole"] {
            for &n in &f[..2] {
                let x = m.nodes[n];
                let on_x = (x.x == 1.0 || x.x == 3.0) && (0.5..=1.5).contains(&x.y);
                let on_y = (x.y == 0.5 || x.y == 1.5) && (1.0..=3.0).contains(&x.x);
                assert!(on_x || on_y, "hole node at {x:?}");
            }
        }
        // No cell centroid inside the hole.
        for c in 0..m.cells.len() {
            let x = m.cell_centroid(c);
            assert!(!(x.x > 1.0 && x.x < 3.0 && x.y > 0.5 && x.y < 1.5));
        }
    }
}

#[test]
fn rectangle_hole_off_grid_removes_quads_by_centre() {
    // Hole [0.9, 2.1] × [0.6, 1.4] in the same 0.5 m grid: quad centres x ∈ {1.25, 1.75},
    // y = 0.75 and 1.25 are inside, so the cavity is [1, 2] × [0.5, 1.5] (4 quads).
    let m = rectangle(
        [0.0, 0.0],
        [4.0, 2.0],
        [8, 4],
        Diagonal::Right,
        Some(([0.9, 0.6], [1.2, 0.8])),
    );
    check_common(&m);
    assert_close!(m.total_measure(), 8.0 - 1.0, 1e-12);
    assert_close!(group_measure(&m, "hole"), 4.0, 1e-12);
    assert_eq!(m.nodes.len(), 45 - 1);
}

#[test]
fn rectangle_hole_missing_the_grid_changes_nothing() {
    let m = rectangle(
        [0.0, 0.0],
        [1.0, 1.0],
        [2, 2],
        Diagonal::Right,
        Some(([5.0, 5.0], [1.0, 1.0])),
    );
    check_common(&m);
    assert_eq!(m.cells.len(), 8);
    assert!(m.face_groups["hole"].is_empty());
}

// ------------------------------------------------------------------------------------------
// annulus

#[test]
fn annulus_area_and_perimeters_match_the_polygons() {
    let (r, big_r) = (0.5, 2.0);
    let mut previous_error = f64::INFINITY;
    for nt in [3, 8, 64, 512] {
        let nr = 3;
        let m = annulus([1.0, -2.0], r, big_r, [nr, nt]);
        check_common(&m);
        assert_eq!(m.nodes.len(), (nr + 1) * nt);
        assert_eq!(m.cells.len(), 2 * nr * nt);
        // No duplicate nodes: the closest two are at least one radial step or one chord apart.
        let h = (big_r - r) / nr as f64;
        let chord = 2.0 * r * (PI / nt as f64).sin();
        let mut keys: Vec<(i64, i64)> = m
            .nodes
            .iter()
            .map(|x| ((x.x * 1e9).round() as i64, (x.y * 1e9).round() as i64))
            .collect();
        keys.sort_unstable();
        keys.dedup();
        assert_eq!(keys.len(), m.nodes.len());
        assert!(h.min(chord) > 1e-6);
        // Exact polygonal area and perimeters (see the module tolerance note).
        let n = nt as f64;
        let polygon = n / 2.0 * (2.0 * PI / n).sin() * (big_r * big_r - r * r);
        assert_close!(m.total_measure(), polygon, 1e-12);
        let side = 2.0 * (PI / n).sin();
        assert_close!(group_measure(&m, "inner"), n * r * side, 1e-12);
        assert_close!(group_measure(&m, "outer"), n * big_r * side, 1e-12);
        assert_eq!(m.face_groups["inner"].len(), nt);
        assert_eq!(m.face_groups["outer"].len(), nt);
        assert_eq!(m.face_groups["boundary"].len(), 2 * nt);
        // Nodes of the groups on their circles.
        for (name, radius) in [("inner", r), ("outer", big_r)] {
            for f in &m.face_groups[name] {
                for &k in &f[..2] {
                    let d = (m.nodes[k] - Vector3::new(1.0, -2.0, 0.0)).norm();
                    assert_close!(d, radius, 1e-14);
                }
            }
        }
        // Converges to the disc area, error ≈ (2π/n)²/6 relative.
        let exact = PI * (big_r * big_r - r * r);
        let error = (m.total_measure() - exact).abs() / exact;
        assert!(error < previous_error);
        assert!(error < 1.1 * (2.0 * PI / n).powi(2) / 6.0);
        previous_error = error;
    }
    assert!(previous_error < 3e-5);
}

// ------------------------------------------------------------------------------------------
// cuboid

#[test]
fn cuboid_volume_count_conformity_and_faces() {
    let [nx, ny, nz] = [3, 4, 5];
    let size = [1.0, 2.0, 3.0];
    let m = cuboid([-1.0, 0.5, 2.0], size, [nx, ny, nz]);
    check_common(&m);
    assert_eq!(m.dim, 3);
    assert_eq!(m.nodes.len(), 4 * 5 * 6);
    assert_eq!(m.cells.len(), 6 * nx * ny * nz);
    assert_close!(m.total_measure(), 6.0, 1e-12);
    // Conforming: the faces shared by exactly one tet are exactly the box's surface triangles,
    // 2 per quad of the surface grid (a non-conforming split would leave interior faces).
    let boundary = m.boundary_faces();
    assert_eq!(
        boundary.len(),
        2 * (2 * nx * ny + 2 * ny * nz + 2 * nx * nz)
    );
    // And interior faces are shared by exactly two tets: 4 faces per tet in total.
    let mut count = std::collections::BTreeMap::new();
    for c in 0..m.cells.len() {
        let n = m.cell_nodes(c);
        for skip in 0..4 {
            let mut f: Vec<usize> = (0..4).filter(|&k| k != skip).map(|k| n[k]).collect();
            f.sort_unstable();
            *count.entry(f).or_insert(0) += 1;
        }
    }
    assert!(count.values().all(|&c| c == 1 || c == 2));
    assert_eq!(count.values().filter(|&&c| c == 1).count(), boundary.len());
    // Each tet a sixth of its hexahedron (Kuhn split of a box).
    let hex = size[0] * size[1] * size[2] / (nx * ny * nz) as f64;
    for c in 0..m.cells.len() {
        assert_close!(m.cell_measure(c), hex / 6.0, 1e-12);
    }
    for (name, area, count, axis, value) in [
        ("xmin", 6.0, 2 * ny * nz, 0, -1.0),
        ("xmax", 6.0, 2 * ny * nz, 0, 0.0),
        ("ymin", 3.0, 2 * nx * nz, 1, 0.5),
        ("ymax", 3.0, 2 * nx * nz, 1, 2.5),
        ("zmin", 2.0, 2 * nx * ny, 2, 2.0),
        ("zmax", 2.0, 2 * nx * ny, 2, 5.0),
    ] {
        assert_close!(group_measure(&m, name), area, 1e-12);
        assert_eq!(m.face_groups[name].len(), count, "{name}");
        for f in &m.face_groups[name] {
            assert!(f.iter().all(|&n| m.nodes[n][axis] == value), "{name}");
        }
    }
    assert_close!(
        group_measure(&m, "boundary"),
        2.0 * (6.0 + 3.0 + 2.0),
        1e-12
    );
}

#[test]
fn cuboid_single_cell() {
    let m = cuboid([0.0; 3], [1.0; 3], [1, 1, 1]);
    check_common(&m);
    assert_eq!(m.cells.len(), 6);
    assert_eq!(m.nodes.len(), 8);
    // All six share the main diagonal, nodes 0 and 7.
    assert!(m.cells.iter().all(|c| c.contains(&0) && c.contains(&7)));
    assert_eq!(m.boundary_faces().len(), 12);
}

// ------------------------------------------------------------------------------------------
// arch dam

/// Exact volume of the curved dam of [`ArchDam`]'s definition: its horizontal section at
/// relative height h is a ring sector of half-angle φ(h) between the radii R(h) − T(h) and
/// R(h), of area φ·(R² − (R − T)²) = φ·T·(2R − T) (the overhang only shifts the section); so
/// V = H·∫₀¹ φ·T·(2R − T) dh, integrated here with composite Simpson on 2000 intervals (the
/// integrand is smooth, so the quadrature error is far below 1e-9 relative).
fn arch_dam_exact_volume(p: &ArchDam) -> f64 {
    let f = |h: f64| {
        let radius = p.radius_base + (p.radius_crest - p.radius_base) * h;
        let thickness = p.base_thickness + (p.crest_thickness - p.base_thickness) * h;
        let chord =
            p.crest_length * (ARCH_DAM_BASE_CHORD_RATIO + (1.0 - ARCH_DAM_BASE_CHORD_RATIO) * h);
        let phi = (chord / (2.0 * radius)).asin();
        phi * thickness * (2.0 * radius - thickness)
    };
    let n = 2000;
    let dh = 1.0 / n as f64;
    let mut sum = f(0.0) + f(1.0);
    for k in 1..n {
        sum += f(k as f64 * dh) * if k % 2 == 1 { 4.0 } else { 2.0 };
    }
    p.height * sum * dh / 3.0
}

#[test]
fn arch_dam_default_is_valid_and_grouped() {
    let p = ArchDam::default();
    let m = arch_dam(&p);
    check_common(&m);
    let [ns, nt, nh] = p.cells;
    assert_eq!(m.cells.len(), 6 * ns * nt * nh);
    assert_eq!(m.nodes.len(), (ns + 1) * (nt + 1) * (nh + 1));
    // The boundary is the disjoint union of the six sides.
    let sides = [
        "upstream",
        "downstream",
        "crest",
        "foundation",
        "left_abutment",
        "right_abutment",
    ];
    let mut union = BTreeSet::new();
    let mut total = 0;
    for s in sides {
        total += m.face_groups[s].len();
        union.extend(m.face_groups[s].iter().map(key));
    }
    assert_eq!(total, m.boundary_faces().len());
    assert_eq!(union, boundary_keys(&m));
    assert_eq!(m.face_groups["upstream"].len(), 2 * ns * nh);
    assert_eq!(m.face_groups["crest"].len(), 2 * ns * nt);
    assert_eq!(m.face_groups["left_abutment"].len(), 2 * nt * nh);
    let abut: BTreeSet<Vec<usize>> = m.face_groups["abutments"].iter().map(key).collect();
    let lr: BTreeSet<Vec<usize>> = m.face_groups["left_abutment"]
        .iter()
        .chain(&m.face_groups["right_abutment"])
        .map(key)
        .collect();
    assert_eq!(abut, lr);
    assert_eq!(m.face_groups["abutments"].len(), 4 * nt * nh);
    // Crest at z = height, foundation at z = 0 (exactly: h = 1 and 0), abutment sides.
    let nodes_of = |g: &str| -> BTreeSet<usize> {
        m.face_groups[g]
            .iter()
            .flat_map(|f| f.iter().copied())
            .collect()
    };
    assert!(nodes_of("crest").iter().all(|&n| m.nodes[n].z == p.height));
    assert!(nodes_of("foundation").iter().all(|&n| m.nodes[n].z == 0.0));
    assert!(nodes_of("left_abutment")
        .iter()
        .all(|&n| m.nodes[n].x < 0.0));
    assert!(nodes_of("right_abutment")
        .iter()
        .all(|&n| m.nodes[n].x > 0.0));
    let (lo, hi) = m.bounds();
    assert_eq!((lo.z, hi.z), (0.0, p.height));
    // Geometry: crest chord of the upstream face = crest_length; base chord = 0.4 of it; the
    // crown's upstream face is at y = 0 at the crest and the foundation and y = overhang at
    // mid-height (nh = 6 is even, so there is a node row there); thickness at the crown.
    let node = |i: usize, j: usize, k: usize| m.nodes[(k * (nt + 1) + j) * (ns + 1) + i];
    assert_close!(
        (node(ns, 0, nh) - node(0, 0, nh)).norm(),
        p.crest_length,
        1e-12
    );
    assert_close!(
        (node(ns, 0, 0) - node(0, 0, 0)).norm(),
        ARCH_DAM_BASE_CHORD_RATIO * p.crest_length,
        1e-12
    );
    assert!(node(ns / 2, 0, nh).y.abs() < 1e-12);
    assert!(node(ns / 2, 0, 0).y.abs() < 1e-12);
    assert_close!(node(ns / 2, 0, nh / 2).y, p.upstream_overhang, 1e-12);
    assert_close!(
        node(ns / 2, 0, 0).y - node(ns / 2, nt, 0).y,
        p.base_thickness,
        1e-12
    );
    assert_close!(
        node(ns / 2, 0, nh).y - node(ns / 2, nt, nh).y,
        p.crest_thickness,
        1e-12
    );
    // Upstream is +y: the upstream face's crown lies upstream of the downstream face's.
    assert!(node(ns / 2, 0, 3).y > node(ns / 2, nt, 3).y);
}

/// The mesh replaces each arc of angle Δψ = 2φ/ns by its chord, so its horizontal sections at
/// node levels have sin(Δψ)/Δψ ≈ 1 − Δψ²/6 of the exact ring-sector area; with the default
/// 12 cells Δψ ≤ 2·asin(0.75)/12 = 0.141 rad, a deficit ≤ 0.34%. Between levels the ruled
/// surfaces add an O(Δh²) error of the same small order. Hence 1% for the default mesh, and
/// the error must fall with refinement (below 0.1% with 4× the cells along the arc and 2× in
/// height, where the chord deficit is ≤ 0.02%).
#[test]
fn arch_dam_volume_against_the_exact_solid() {
    let p = ArchDam::default();
    let exact = arch_dam_exact_volume(&p);
    let coarse = arch_dam(&p).total_measure();
    assert_close!(coarse, exact, 1e-2);
    assert!(
        coarse < exact,
        "the chords cut the curved faces: {coarse} vs {exact}"
    );
    let fine = arch_dam(&ArchDam {
        cells: [48, 2, 12],
        ..p.clone()
    })
    .total_measure();
    assert_close!(fine, exact, 1e-3);
    assert!((fine - exact).abs() < (coarse - exact).abs() / 4.0);
    // The overhang shears the horizontal layers without changing any volume.
    let upright = arch_dam(&ArchDam {
        upstream_overhang: 0.0,
        ..p.clone()
    })
    .total_measure();
    assert_close!(upright, coarse, 1e-12);
}

/// Other shapes and resolutions: still valid and grouped; the volume within a tolerance
/// that grows with the coarseness (one cell along a 97° arc keeps sin(1.7)/1.7 ≈ 58% of the
/// sections; a crest arc that is a half circle makes φ(h) steep near the crest, so the
/// interpolation between 4 levels errs by a few tenths of a percent, either way).
#[test]
fn arch_dam_other_shapes_are_valid() {
    for (p, tol) in [
        (
            ArchDam {
                cells: [1, 1, 1],
                ..ArchDam::default()
            },
            0.5,
        ),
        (
            ArchDam {
                upstream_overhang: -5.0,
                cells: [7, 3, 5],
                ..ArchDam::default()
            },
            0.02,
        ),
        (
            ArchDam {
                height: 10.0,
                crest_length: 30.0,
                crest_thickness: 1.0,
                base_thickness: 3.0,
                upstream_overhang: 0.5,
                radius_crest: 15.0,
                radius_base: 10.0,
                cells: [20, 1, 4],
            },
            0.02,
        ),
    ] {
        let m = arch_dam(&p);
        check_common(&m);
        let total: usize = ["upstream", "downstream", "crest", "foundation", "abutments"]
            .iter()
            .map(|g| m.face_groups[*g].len())
            .sum();
        assert_eq!(total, m.boundary_faces().len());
        assert_close!(m.total_measure(), arch_dam_exact_volume(&p), tol);
    }
}

// ------------------------------------------------------------------------------------------
// gmsh

fn fixture(name: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("tests")
        .join("meshes")
        .join(name)
}

/// Writes `text` to a scratch file and returns its path.
fn scratch(name: &str, bytes: &[u8]) -> PathBuf {
    let path = Path::new(env!("CARGO_TARGET_TMPDIR")).join(name);
    std::fs::write(&path, bytes).unwrap();
    path
}

#[test]
fn gmsh_unit_square() {
    let m = read_msh(&fixture("unit_square.msh"), 2).unwrap();
    check_groups_are_faces(&m);
    assert_eq!(m.dim, 2);
    assert_eq!(m.nodes.len(), 4);
    assert_eq!(m.cells, vec![[0, 1, 2, NONE], [0, 2, 3, NONE]]);
    assert_eq!(
        m.nodes,
        vec![
            Vector3::new(0.0, 0.0, 0.0),
            Vector3::new(1.0, 0.0, 0.0),
            Vector3::new(1.0, 1.0, 0.0),
            Vector3::new(0.0, 1.0, 0.0),
        ]
    );
    assert!(m.check_cells().is_ok());
    assert_eq!(m.total_measure(), 1.0);
    assert_eq!(
        m.face_groups.keys().collect::<Vec<_>>(),
        vec!["left", "right"]
    );
    assert_eq!(m.face_groups["left"], vec![[3, 0, NONE]]);
    assert_eq!(m.face_groups["right"], vec![[1, 2, NONE]]);
    assert_eq!(m.cell_groups.len(), 1);
    assert_eq!(m.cell_groups["plate"], vec![0, 1]);
}

/// Face groups made of cell faces (the reader checks it; here it is checked again).
fn check_groups_are_faces(m: &Mesh) {
    let mut faces = BTreeSet::new();
    for c in 0..m.cells.len() {
        let n = m.cell_nodes(c);
        for skip in 0..n.len() {
            let mut f: Vec<usize> = (0..n.len()).filter(|&k| k != skip).map(|k| n[k]).collect();
            f.sort_unstable();
            faces.insert(f);
        }
    }
    for (name, group) in &m.face_groups {
        for f in group {
            assert!(faces.contains(&key(f)), "{name}: {f:?}");
        }
    }
}

#[test]
fn gmsh_single_tet() {
    let m = read_msh(&fixture("single_tet.msh"), 3).unwrap();
    assert_eq!(m.dim, 3);
    assert_eq!(m.nodes.len(), 4);
    assert_eq!(m.nodes[3], Vector3::new(0.0, 0.0, 1.0));
    assert_eq!(m.cells, vec![[0, 1, 2, 3]]);
    assert_eq!(m.cell_measure(0), 1.0 / 6.0);
    assert_eq!(m.face_groups.len(), 1);
    assert_eq!(m.face_groups["base"], vec![[0, 2, 1]]);
    assert_eq!(m.cell_groups["solid"], vec![0]);
    check_groups_are_faces(&m);
    // The same file read as 2D: the tetrahedron is of a higher dimension than asked.
    let e = read_msh(&fixture("single_tet.msh"), 2)
        .unwrap_err()
        .to_string();
    assert!(e.contains("single_tet.msh") && e.contains("Tet4"), "{e}");
    // And the square read as 3D has no tetrahedra.
    let e = read_msh(&fixture("unit_square.msh"), 3)
        .unwrap_err()
        .to_string();
    assert!(
        e.contains("unit_square.msh") && e.contains("no tetrahedra"),
        "{e}"
    );
}

/// Meshes written by Gmsh 4.15 itself (ASCII and binary MSH 4.1): a 1 × 0.5 plate with a
/// circular hole of radius 0.15, 69 nodes and 101 triangles, physical curves "outer" (28
/// segments), "hole" (9) and an unnamed one, tag 17 (the left side, 5 segments), physical
/// surface "plate"; and a unit box of 14 nodes and 24 tetrahedra with physical surface
/// "bottom" (4 triangles) and volume "block". Counts from Gmsh's own API.
#[test]
fn gmsh_files_written_by_gmsh() {
    let ascii = read_msh(&fixture("gmsh_plate_hole.msh"), 2).unwrap();
    let binary = read_msh(&fixture("gmsh_plate_hole_binary.msh"), 2).unwrap();
    for m in [&ascii, &binary] {
        assert_eq!(m.nodes.len(), 69);
        assert_eq!(m.cells.len(), 101);
        assert!(m.check_cells().is_ok());
        check_groups_are_faces(m);
        assert_eq!(m.face_groups["outer"].len(), 28);
        assert_eq!(m.face_groups["hole"].len(), 9);
        assert_eq!(m.face_groups["physical 17"].len(), 5);
        assert_eq!(m.cell_groups["plate"].len(), 101);
        // The hole's boundary is a polygon inscribed in the circle of radius 0.15 about
        // (0.5, 0.25), so the mesh's area is the rectangle's less that convex polygon's (the
        // fan of triangles from the centre), to rounding.
        let centre = Vector3::new(0.5, 0.25, 0.0);
        let mut polygon = 0.0;
        for f in &m.face_groups["hole"] {
            for &n in &f[..2] {
                let d = (m.nodes[n] - centre).norm();
                assert!((d - 0.15).abs() < 1e-12);
            }
            let (a, b) = (m.nodes[f[0]] - centre, m.nodes[f[1]] - centre);
            polygon += 0.5 * a.cross(&b).norm();
        }
        assert!(polygon < PI * 0.15 * 0.15 && polygon > 0.9 * PI * 0.15 * 0.15);
        assert_close!(m.total_measure(), 0.5 - polygon, 1e-12);
        assert_close!(group_measure(m, "outer"), 3.0, 1e-12);
        assert_close!(group_measure(m, "physical 17"), 0.5, 1e-12);
        // Groups are boundary faces here (the file's physical curves are all on the boundary).
        let b = boundary_keys(m);
        assert!(m
            .face_groups
            .values()
            .flatten()
            .all(|f| b.contains(&key(f))));
    }
    // The ASCII file prints 16 significant digits, the binary one has the exact doubles.
    same_nodes(&ascii, &binary);
    assert_eq!(ascii.cells, binary.cells);
    assert_eq!(ascii.face_groups, binary.face_groups);
    assert_eq!(ascii.cell_groups, binary.cell_groups);

    let ascii = read_msh(&fixture("gmsh_box.msh"), 3).unwrap();
    let binary = read_msh(&fixture("gmsh_box_binary.msh"), 3).unwrap();
    for m in [&ascii, &binary] {
        assert_eq!(m.nodes.len(), 14);
        assert_eq!(m.cells.len(), 24);
        assert!(m.check_cells().is_ok());
        check_groups_are_faces(m);
        assert_close!(m.total_measure(), 1.0, 1e-12);
        assert_eq!(m.face_groups["bottom"].len(), 4);
        assert_close!(group_measure(m, "bottom"), 1.0, 1e-12);
        assert!(m.face_groups["bottom"]
            .iter()
            .flatten()
            .all(|&n| m.nodes[n].z.abs() < 1e-12));
        assert_eq!(m.cell_groups["block"], (0..24).collect::<Vec<_>>());
    }
    same_nodes(&ascii, &binary);
    assert_eq!(ascii.cells, binary.cells);
    assert_eq!(ascii.face_groups, binary.face_groups);
}

fn same_nodes(a: &Mesh, b: &Mesh) {
    assert_eq!(a.nodes.len(), b.nodes.len());
    for (x, y) in a.nodes.iter().zip(&b.nodes) {
        assert!((x - y).norm() < 1e-15, "{x:?} vs {y:?}");
    }
}

const SQUARE_HEAD: &str = "$MeshFormat\n4.1 0 8\n$EndMeshFormat\n\
$Entities\n0 1 1 0\n1 0 0 0 1 1 0 1 5 0\n1 0 0 0 1 1 0 1 6 0\n$EndEntities\n";

#[test]
fn gmsh_node_tags_in_any_order_and_sparse() {
    // Contiguous tags 1..4 listed out of order, in two blocks: the tags, not the positions,
    // decide which node an element uses. Unnamed groups are called "physical <tag>".
    let text = format!(
        "{SQUARE_HEAD}$Nodes\n2 4 1 4\n2 1 0 2\n3\n4\n1 1 0\n0 1 0\n2 1 0 2\n1\n2\n0 0 0\n\
         1 0 0\n$EndNodes\n$Elements\n2 3 1 3\n1 1 1 1\n1 1 4\n2 1 2 2\n2 1 2 3\n3 1 3 4\n\
         $EndElements\n"
    );
    let m = read_msh(&scratch("shuffled.msh", text.as_bytes()), 2).unwrap();
    // File order: tags 3, 4, 1, 2 → indices 0..4.
    assert_eq!(m.nodes[0], Vector3::new(1.0, 1.0, 0.0));
    assert_eq!(m.nodes[2], Vector3::new(0.0, 0.0, 0.0));
    assert_eq!(m.cells, vec![[2, 3, 0, NONE], [2, 0, 1, NONE]]);
    assert!(m.check_cells().is_ok());
    assert_eq!(m.face_groups["physical 5"], vec![[2, 1, NONE]]);
    assert_eq!(m.cell_groups["physical 6"], vec![0, 1]);

    // Sparse tags 10, 20, 30, 40, plus an unused node (tag 99) that is dropped, and nonzero z
    // that is set to 0 in 2D.
    let text = format!(
        "{SQUARE_HEAD}$Nodes\n1 5 10 99\n2 1 0 5\n10\n20\n99\n30\n40\n0 0 7\n1 0 7\n5 5 5\n\
         1 1 7\n0 1 7\n$EndNodes\n$Elements\n1 2 1 2\n2 1 2 2\n1 10 20 30\n2 10 30 40\n\
         $EndElements\n"
    );
    let m = read_msh(&scratch("sparse.msh", text.as_bytes()), 2).unwrap();
    assert_eq!(m.nodes.len(), 4);
    assert_eq!(m.nodes[3], Vector3::new(0.0, 1.0, 0.0));
    assert_eq!(m.cells, vec![[0, 1, 2, NONE], [0, 2, 3, NONE]]);
    assert_eq!(m.face_groups["physical 5"], Vec::<[usize; 3]>::new());
    assert_eq!(m.total_measure(), 1.0);
}

/// Error message of reading `text` as a mesh of dimension `dim`, which must name the file.
fn error_of(name: &str, text: &str, dim: usize) -> String {
    let path = scratch(name, text.as_bytes());
    let e = read_msh(&path, dim).unwrap_err().to_string();
    assert!(e.contains(path.to_str().unwrap()), "{e}");
    e
}

#[test]
fn gmsh_bad_contents_are_errors() {
    // Quadrangles: unsupported cell type, named.
    let e = error_of(
        "quads.msh",
        &format!(
            "{SQUARE_HEAD}$Nodes\n1 4 1 4\n2 1 0 4\n1\n2\n3\n4\n0 0 0\n1 0 0\n1 1 0\n0 1 0\n\
             $EndNodes\n$Elements\n1 1 1 1\n2 1 3 1\n1 1 2 3 4\n$EndElements\n"
        ),
        2,
    );
    assert!(e.contains("Qua4") && e.contains("type 3"), "{e}");
    // A triangle using a node that is not there.
    let e = error_of(
        "missing_node.msh",
        &format!(
            "{SQUARE_HEAD}$Nodes\n1 3 1 3\n2 1 0 3\n1\n2\n3\n0 0 0\n1 0 0\n1 1 0\n$EndNodes\n\
             $Elements\n1 1 1 1\n2 1 2 1\n1 1 2 7\n$EndElements\n"
        ),
        2,
    );
    assert!(
        e.contains("node 7") && e.contains("not in the $Nodes"),
        "{e}"
    );
    // A face group with a node no cell uses.
    let e = error_of(
        "stray_face.msh",
        &format!(
            "{SQUARE_HEAD}$Nodes\n1 4 1 4\n2 1 0 4\n1\n2\n3\n4\n0 0 0\n1 0 0\n1 1 0\n0 1 0\n\
             $EndNodes\n$Elements\n2 2 1 2\n1 1 1 1\n1 1 4\n2 1 2 1\n2 1 2 3\n$EndElements\n"
        ),
        2,
    );
    assert!(
        e.contains("physical 5") && e.contains("node 4") && e.contains("no triangle"),
        "{e}"
    );
    // A face group segment across a cell (not one of its edges).
    let e = error_of(
        "diagonal_face.msh",
        &format!(
            "{SQUARE_HEAD}$Nodes\n1 4 1 4\n2 1 0 4\n1\n2\n3\n4\n0 0 0\n1 0 0\n1 1 0\n0 1 0\n\
             $EndNodes\n$Elements\n2 3 1 3\n1 1 1 1\n1 2 4\n2 1 2 2\n2 1 2 3\n3 1 3 4\n\
             $EndElements\n"
        ),
        2,
    );
    assert!(e.contains("not a face"), "{e}");
    // No elements at all.
    let e = error_of("empty.msh", "$MeshFormat\n4.1 0 8\n$EndMeshFormat\n", 2);
    assert!(e.contains("no triangles"), "{e}");
    // MSH 2.2 is not supported.
    let e = error_of(
        "old.msh",
        "$MeshFormat\n2.2 0 8\n$EndMeshFormat\n$Nodes\n1\n1 0 0 0\n$EndNodes\n",
        2,
    );
    assert!(e.contains("not a valid MSH 4.1"), "{e}");
    // Malformed physical names.
    let e = error_of(
        "names.msh",
        "$MeshFormat\n4.1 0 8\n$EndMeshFormat\n$PhysicalNames\n2\n1 1 \"a\"\n1 x b\n\
         $EndPhysicalNames\n",
        2,
    );
    assert!(e.contains("$PhysicalNames") && e.contains("line 7"), "{e}");
    // Bad dimension.
    let e = read_msh(&fixture("unit_square.msh"), 4)
        .unwrap_err()
        .to_string();
    assert!(
        e.contains("unit_square.msh") && e.contains("dimension 4"),
        "{e}"
    );
}

#[test]
fn gmsh_bad_files_are_errors_naming_the_path() {
    for name in ["bad_truncated.msh", "bad_garbage.msh", "does_not_exist.msh"] {
        let path = fixture(name);
        let e = read_msh(&path, 2).unwrap_err();
        assert!(matches!(e, demfem::error::Error::Mesh { .. }), "{e:?}");
        let text = e.to_string();
        assert!(text.contains(path.to_str().unwrap()), "{text}");
    }
    let e = read_msh(&fixture("does_not_exist.msh"), 2)
        .unwrap_err()
        .to_string();
    assert!(e.contains("cannot read"), "{e}");
    let e = read_msh(&fixture("bad_garbage.msh"), 2)
        .unwrap_err()
        .to_string();
    assert!(e.contains("not a Gmsh MSH file"), "{e}");
    let e = read_msh(&fixture("bad_truncated.msh"), 2)
        .unwrap_err()
        .to_string();
    assert!(
        e.contains("not a valid MSH 4.1") && e.contains("ends early"),
        "{e}"
    );
}

/// Every prefix of valid files, and files with bytes changed here and there, give `Ok` or
/// `Err`, never a panic (the reader catches the parser's).
#[test]
fn gmsh_never_panics_on_damaged_files() {
    for name in ["unit_square.msh", "single_tet.msh", "gmsh_box_binary.msh"] {
        let bytes = std::fs::read(fixture(name)).unwrap();
        let dim = if name.contains("square") { 2 } else { 3 };
        let step = (bytes.len() / 400).max(1);
        for len in (0..bytes.len()).step_by(step) {
            let path = scratch(&format!("prefix_{name}"), &bytes[..len]);
            let result = std::panic::catch_unwind(|| read_msh(&path, dim));
            assert!(result.is_ok(), "{name}: panic on the first {len} bytes");
            // Only the last line break may go: the end tag still closes the last section.
            if len + 1 < bytes.len() {
                assert!(result.unwrap().is_err(), "{name}: {len} bytes accepted");
            }
        }
        // Deterministic pseudo-random byte changes (a linear congruential generator).
        let mut state: u64 = 12345;
        let mut next = || {
            state = state
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            (state >> 33) as usize
        };
        for trial in 0..300 {
            let mut damaged = bytes.clone();
            for _ in 0..1 + trial % 3 {
                let at = next() % damaged.len();
                damaged[at] = b"0123456789 -\n$x9e."[next() % 18];
            }
            let path = scratch(&format!("damaged_{name}"), &damaged);
            let result = std::panic::catch_unwind(|| read_msh(&path, dim));
            assert!(
                result.is_ok(),
                "{name}: panic on damaged file, trial {trial}"
            );
        }
    }
}
