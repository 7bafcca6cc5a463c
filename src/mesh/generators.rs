//! Built-in mesh generators: structured, deterministic simplex meshes of simple shapes
//! (rectangle with an optional rectangular cavity, annulus, cuboid) and of a double-curvature
//! arch dam. Lengths are in metres (or any consistent unit: nothing here depends on it).
//!
//! Every generator returns positively oriented cells (counter-clockwise triangles, tetrahedra
//! of positive volume) and named face groups whose faces are all boundary faces of the mesh,
//! ordered so that their normal points outward (in 2D a segment `[a, b, NONE]` has the body on
//! its left), plus a group `"boundary"` holding every boundary face.
//!
//! All generators panic on arguments that cannot describe a shape (zero cell counts,
//! non-positive or non-finite sizes); each one's `# Panics` section lists the conditions.

use super::{Mesh, NONE};
use nalgebra::Vector3;
use std::collections::{BTreeMap, HashMap};

/// How [`rectangle`] splits each grid quad into two triangles.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum Diagonal {
    /// Every quad `(i, j)` is split along the same diagonal, from grid node `(i, j)` to
    /// `(i + 1, j + 1)` (bottom-left to top-right).
    #[default]
    Right,
    /// The diagonal direction alternates in a checkerboard pattern: quads with `i + j` even
    /// are split as in [`Diagonal::Right`], the others from `(i + 1, j)` to `(i, j + 1)`.
    Alternating,
    /// Mirror symmetric about the vertical centre line: quads of the left half (`i < nx/2`)
    /// are split as in [`Diagonal::Right`], those of the right half along the mirrored
    /// diagonal `(i + 1, j)`–`(i, j + 1)`. Needs an even `nx` (the scene refuses an odd one).
    Mirrored,
    /// Both diagonals: each quad becomes four triangles around a node at its centre, so the
    /// mesh is mirror symmetric about both centre lines for any `nx`, `ny` (and about the
    /// diagonals of square cells). Twice the cells of the other patterns, and the triangles'
    /// heights are half a cell's diagonal: a smaller stable step for the same cell counts.
    Crossed,
}

/// Structured triangle mesh of the axis-aligned rectangle `[x0, x0 + w] × [y0, y0 + h]`
/// (`origin = [x0, y0]`, `size = [w, h]`, m) made of `cells = [nx, ny]` quads, each split into
/// two triangles according to `pattern` (four around a centre node for
/// [`Diagonal::Crossed`]).
///
/// `hole = Some((hole_origin, hole_size))` (m) cuts out an axis-aligned rectangular cavity: every
/// quad whose centre lies strictly inside `[hx, hx + hw] × [hy, hy + hh]` is removed, then the
/// nodes no cell uses are removed and the others renumbered (keeping their order). The cavity
/// is therefore the union of the removed quads: align the hole with grid lines to get its
/// exact shape.
///
/// Nodes are numbered row by row (x fastest), quads likewise, each quad giving two consecutive
/// cells (crossed: the quad centres are numbered in the same sweep, in the row of nodes between
/// the grid rows, and each quad gives four consecutive cells: bottom, right, top, left). Face groups: `"left"` (x = x0), `"right"` (x = x0 + w), `"bottom"` (y = y0), `"top"`
/// (y = y0 + h) hold the boundary segments lying on each outer side; `"hole"` (only when `hole`
/// is given, possibly empty) holds every other boundary segment, i.e. the cavity's walls;
/// `"boundary"` holds all boundary segments. No cell groups.
///
/// # Panics
/// If `nx` or `ny` is 0, or a size is not positive and finite.
pub fn rectangle(
    origin: [f64; 2],
    size: [f64; 2],
    cells: [usize; 2],
    pattern: Diagonal,
    hole: Option<([f64; 2], [f64; 2])>,
) -> Mesh {
    let [nx, ny] = cells;
    assert!(
        nx > 0 && ny > 0,
        "rectangle: cell counts must be positive, got {cells:?}"
    );
    assert!(
        size.iter().all(|&s| s.is_finite() && s > 0.0) && origin.iter().all(|o| o.is_finite()),
        "rectangle: size must be positive and finite, got origin {origin:?}, size {size:?}"
    );
    // Positions on a grid of half cells: grid node (i, j) is (2i, 2j), a quad's centre
    // (2i + 1, 2j + 1). Only the positions that cells use are kept.
    let (gx, gy) = (2 * nx + 1, 2 * ny + 1);
    let half = |i: usize, j: usize| j * gx + i;
    let grid = |i: usize, j: usize| half(2 * i, 2 * j);
    let x_at = |i: usize| origin[0] + size[0] * (i as f64 / (2 * nx) as f64);
    let y_at = |j: usize| origin[1] + size[1] * (j as f64 / (2 * ny) as f64);
    let inside_hole = |i: usize, j: usize| {
        hole.is_some_and(|(ho, hs)| {
            let cx = origin[0] + size[0] * ((i as f64 + 0.5) / nx as f64);
            let cy = origin[1] + size[1] * ((j as f64 + 0.5) / ny as f64);
            cx > ho[0] && cx < ho[0] + hs[0] && cy > ho[1] && cy < ho[1] + hs[1]
        })
    };

    // Cells in grid numbering.
    let per_quad = if pattern == Diagonal::Crossed { 4 } else { 2 };
    let mut grid_cells = Vec::with_capacity(per_quad * nx * ny);
    for j in 0..ny {
        for i in 0..nx {
            if inside_hole(i, j) {
                continue;
            }
            let (p00, p10, p11, p01) = (
                grid(i, j),
                grid(i + 1, j),
                grid(i + 1, j + 1),
                grid(i, j + 1),
            );
            let right = match pattern {
                Diagonal::Right => true,
                Diagonal::Alternating => (i + j) % 2 == 0,
                Diagonal::Mirrored => 2 * i < nx,
                Diagonal::Crossed => {
                    let c = half(2 * i + 1, 2 * j + 1);
                    grid_cells.push([p00, p10, c, NONE]);
                    grid_cells.push([p10, p11, c, NONE]);
                    grid_cells.push([p11, p01, c, NONE]);
                    grid_cells.push([p01, p00, c, NONE]);
                    continue;
                }
            };
            if right {
                grid_cells.push([p00, p10, p11, NONE]);
                grid_cells.push([p00, p11, p01, NONE]);
            } else {
                grid_cells.push([p00, p10, p01, NONE]);
                grid_cells.push([p10, p11, p01, NONE]);
            }
        }
    }

    // Keep the used nodes, in grid order.
    let (new_index, ij) = compact_nodes(&grid_cells, gx * gy, |g| [g % gx, g / gx, 0]);
    let nodes = ij
        .iter()
        .map(|&[i, j, _]| Vector3::new(x_at(i), y_at(j), 0.0))
        .collect();
    let cells = renumber(&grid_cells, &new_index, 2);

    let mut names = vec!["left", "right", "bottom", "top"];
    if hole.is_some() {
        names.push("hole");
    }
    let face_groups = classify(&cells, 2, &names, |f| {
        let (a, b) = (ij[f[0]], ij[f[1]]);
        if a[0] == 0 && b[0] == 0 {
            "left"
        } else if a[0] == 2 * nx && b[0] == 2 * nx {
            "right"
        } else if a[1] == 0 && b[1] == 0 {
            "bottom"
        } else if a[1] == 2 * ny && b[1] == 2 * ny {
            "top"
        } else {
            "hole"
        }
    });
    Mesh {
        dim: 2,
        nodes,
        cells,
        face_groups,
        cell_groups: BTreeMap::new(),
        cell_tags: Vec::new(),
        node_tags: Vec::new(),
    }
}

/// Triangle mesh of the full ring `inner_radius ≤ |x − centre| ≤ outer_radius` (m) made of
/// `cells = [nr, nt]` quads, `nr` in the radial direction by `nt` around the circumference,
/// each split into two triangles (along the diagonal from the inner node at angle θⱼ to the
/// outer node at θⱼ₊₁).
///
/// Nodes lie on `nr + 1` concentric circles of equally spaced radii, at the `nt` angles
/// θⱼ = 2πj/nt (j = 0 on the +x axis, counter-clockwise); the mesh is periodic in angle with no
/// duplicate nodes. Node `(i, j)` (radius index i, angle index j) has index `j·(nr + 1) + i`.
/// The polygonal area is `nt/2 · sin(2π/nt) · (R² − r²)`.
///
/// Face groups: `"inner"` (the segments on the inner circle), `"outer"` (on the outer circle)
/// and `"boundary"` (both). No cell groups.
///
/// # Panics
/// If `nr` is 0, `nt < 3`, or not `0 < inner_radius < outer_radius` (finite).
pub fn annulus(centre: [f64; 2], inner_radius: f64, outer_radius: f64, cells: [usize; 2]) -> Mesh {
    annulus_with(centre, inner_radius, outer_radius, cells, Diagonal::Right)
}

/// [`annulus`] with a choice of diagonals: [`Diagonal::Right`] (that of [`annulus`]), or
/// [`Diagonal::Mirrored`], mirror symmetric about the vertical line through the centre: the
/// quads of the left half (angles in [π/2, 3π/2)) are split along the other diagonal, from the
/// inner node at θⱼ₊₁ to the outer one at θⱼ. Node positions are those of [`annulus`].
///
/// # Panics
/// As [`annulus`]; also for a pattern other than these two, or `Mirrored` with `nt` not a
/// multiple of 4 (the vertical line must run along quad edges; the scene refuses both).
pub fn annulus_with(
    centre: [f64; 2],
    inner_radius: f64,
    outer_radius: f64,
    cells: [usize; 2],
    pattern: Diagonal,
) -> Mesh {
    let [nr, nt] = cells;
    assert!(
        pattern == Diagonal::Right || (pattern == Diagonal::Mirrored && nt % 4 == 0),
        "annulus: diagonal {pattern:?} with {nt} cells around: expected Right, or Mirrored with a multiple of 4"
    );
    assert!(
        nr > 0 && nt >= 3,
        "annulus: need at least 1 radial and 3 circumferential cells, got {cells:?}"
    );
    assert!(
        inner_radius > 0.0 && inner_radius < outer_radius && outer_radius.is_finite(),
        "annulus: need 0 < inner_radius < outer_radius, got {inner_radius} and {outer_radius}"
    );
    let id = |i: usize, j: usize| (j % nt) * (nr + 1) + i;
    let mut nodes = Vec::with_capacity((nr + 1) * nt);
    for j in 0..nt {
        let theta = 2.0 * std::f64::consts::PI * (j as f64 / nt as f64);
        let (sin, cos) = theta.sin_cos();
        for i in 0..=nr {
            let r = lerp(inner_radius, outer_radius, i as f64 / nr as f64);
            nodes.push(Vector3::new(centre[0] + r * cos, centre[1] + r * sin, 0.0));
        }
    }
    let mut cells = Vec::with_capacity(2 * nr * nt);
    for j in 0..nt {
        for i in 0..nr {
            let (p00, p10, p11, p01) = (id(i, j), id(i + 1, j), id(i + 1, j + 1), id(i, j + 1));
            let left = pattern == Diagonal::Mirrored && (nt / 4..3 * nt / 4).contains(&j);
            if left {
                cells.push([p00, p10, p01, NONE]);
                cells.push([p10, p11, p01, NONE]);
            } else {
                cells.push([p00, p10, p11, NONE]);
                cells.push([p00, p11, p01, NONE]);
            }
        }
    }
    let face_groups = classify(&cells, 2, &["inner", "outer"], |f| {
        if f[0] % (nr + 1) == 0 {
            "inner"
        } else {
            "outer"
        }
    });
    Mesh {
        dim: 2,
        nodes,
        cells,
        face_groups,
        cell_groups: BTreeMap::new(),
        cell_tags: Vec::new(),
        node_tags: Vec::new(),
    }
}

/// Structured tetrahedral mesh of the axis-aligned box `origin + [0, size]` (m) made of
/// `cells = [nx, ny, nz]` hexahedra, each split into the 6 Kuhn tetrahedra that share its main
/// diagonal from grid node `(i, j, k)` to `(i + 1, j + 1, k + 1)`; the split is conforming
/// across hexahedra.
///
/// Node `(i, j, k)` has index `(k·(ny + 1) + j)·(nx + 1) + i`; hexahedra are numbered the same
/// way (x fastest), each giving 6 consecutive cells. Face groups: `"xmin"`, `"xmax"`, `"ymin"`,
/// `"ymax"`, `"zmin"`, `"zmax"` (the triangles on each side, `2·n·m` each) and `"boundary"`
/// (all of them). No cell groups.
///
/// # Panics
/// If a cell count is 0 or a size is not positive and finite.
pub fn cuboid(origin: [f64; 3], size: [f64; 3], cells: [usize; 3]) -> Mesh {
    let [nx, ny, nz] = cells;
    assert!(
        nx > 0 && ny > 0 && nz > 0,
        "cuboid: cell counts must be positive, got {cells:?}"
    );
    assert!(
        size.iter().all(|&s| s.is_finite() && s > 0.0) && origin.iter().all(|o| o.is_finite()),
        "cuboid: size must be positive and finite, got origin {origin:?}, size {size:?}"
    );
    let (nodes, ijk) = grid_nodes_3d(cells, |i, j, k| {
        Vector3::new(
            origin[0] + size[0] * (i as f64 / nx as f64),
            origin[1] + size[1] * (j as f64 / ny as f64),
            origin[2] + size[2] * (k as f64 / nz as f64),
        )
    });
    let cells = kuhn_grid(cells, &nodes);
    let face_groups = classify(
        &cells,
        3,
        &["xmin", "xmax", "ymin", "ymax", "zmin", "zmax"],
        |f| {
            grid_side(
                f,
                &ijk,
                [nx, ny, nz],
                ["xmin", "xmax", "ymin", "ymax", "zmin", "zmax"],
            )
        },
    );
    Mesh {
        dim: 3,
        nodes,
        cells,
        face_groups,
        cell_groups: BTreeMap::new(),
        cell_tags: Vec::new(),
        node_tags: Vec::new(),
    }
}

/// Ratio of the chord of the arch at the foundation (z = 0) to the crest chord: the valley is
/// a V/U shape whose width varies linearly with height between the two.
pub const ARCH_DAM_BASE_CHORD_RATIO: f64 = 0.4;

/// Geometry and resolution of a double-curvature arch dam for [`arch_dam`].
///
/// Coordinates: z up (foundation at z = 0, crest at z = `height`); the valley axis is the y
/// axis, **+y pointing upstream** (toward the reservoir), so the water lies on the +y side; the
/// dam's vertical plane of symmetry (the crown cantilever) is x = 0.
///
/// At the relative height h = z / `height` ∈ [0, 1] the horizontal section is a sector of a
/// circular ring whose centre lies downstream on the y axis:
/// - upstream-face radius R(h) = `radius_base` + (`radius_crest` − `radius_base`)·h,
/// - thickness (radial) T(h) = `base_thickness` + (`crest_thickness` − `base_thickness`)·h,
///   so the downstream face has radius R(h) − T(h) about the same centre,
/// - chord of the upstream face C(h) = `crest_length`·(ρ + (1 − ρ)·h) with
///   ρ = [`ARCH_DAM_BASE_CHORD_RATIO`], so the half-angle of the arc is φ(h) = asin(C / 2R),
/// - the upstream face at the crown is at y_u(h) = 4·`upstream_overhang`·h·(1 − h) (a parabola:
///   0 at the foundation and the crest, the full overhang upstream at mid-height), and the arc
///   centre at y_u(h) − R(h).
///
/// The arch is convex toward upstream (+y); its two ends (the abutments) are radial planes at
/// the angles ±φ(h) from the +y axis, meeting the valley walls.
#[derive(Clone, Debug, PartialEq)]
pub struct ArchDam {
    /// Height from the foundation to the crest (m).
    pub height: f64,
    /// Chord of the upstream face at the crest, from abutment to abutment (m).
    pub crest_length: f64,
    /// Radial thickness at the crest (m).
    pub crest_thickness: f64,
    /// Radial thickness at the foundation (m).
    pub base_thickness: f64,
    /// Upstream bulge of the crown section at mid-height, relative to the straight line from the
    /// foundation to the crest on the upstream face (m); the vertical curvature. Negative leans
    /// downstream.
    pub upstream_overhang: f64,
    /// Radius of the upstream face in plan at the crest (m).
    pub radius_crest: f64,
    /// Radius of the upstream face in plan at the foundation (m).
    pub radius_base: f64,
    /// Hexahedra along the arc, through the thickness and in height.
    pub cells: [usize; 3],
}

impl Default for ArchDam {
    /// A 60 m high dam with a 120 m crest chord, 4 m thick at the crest and 12 m at the base,
    /// 3 m of overhang, radii 80 m (crest) and 50 m (base), 12 × 2 × 6 hexahedra.
    fn default() -> Self {
        ArchDam {
            height: 60.0,
            crest_length: 120.0,
            crest_thickness: 4.0,
            base_thickness: 12.0,
            upstream_overhang: 3.0,
            radius_crest: 80.0,
            radius_base: 50.0,
            cells: [12, 2, 6],
        }
    }
}

impl ArchDam {
    /// The point of parameters `s` ∈ [−1, 1] along the arc (−1 at x < 0), `t` ∈ [0, 1]
    /// through the thickness (0 upstream, 1 downstream) and `h` ∈ [0, 1] in height (m).
    fn point(&self, s: f64, t: f64, h: f64) -> Vector3<f64> {
        let radius = lerp(self.radius_base, self.radius_crest, h);
        let thickness = lerp(self.base_thickness, self.crest_thickness, h);
        let chord = self.crest_length * lerp(ARCH_DAM_BASE_CHORD_RATIO, 1.0, h);
        let half_angle = (chord / (2.0 * radius)).min(1.0).asin();
        let y_upstream = 4.0 * self.upstream_overhang * h * (1.0 - h);
        let centre_y = y_upstream - radius;
        let r = radius - t * thickness;
        let (sin, cos) = (s * half_angle).sin_cos();
        Vector3::new(r * sin, centre_y + r * cos, self.height * h)
    }
}

/// Tetrahedral mesh of a double-curvature arch dam (see [`ArchDam`] for the geometry and the
/// coordinate convention; m).
///
/// The dam is parametrised by (s, t, h) ∈ [−1, 1] × [0, 1] × [0, 1] (along the arc from x < 0 to
/// x > 0, through the thickness from upstream to downstream, in height), meshed as a structured
/// grid of `cells[0] × cells[1] × cells[2]` hexahedra in parameter space, each split into the 6
/// Kuhn tetrahedra of [`cuboid`] (conforming), oriented to positive volume. Nodes lie on the
/// exact curved faces; node `(i, j, k)` has index `(k·(nt + 1) + j)·(ns + 1) + i`.
///
/// Face groups: `"upstream"` (t = 0, the wetted face), `"downstream"` (t = 1), `"crest"`
/// (z = height), `"foundation"` (z = 0), `"left_abutment"` (s = −1, x < 0: on the left of an
/// observer downstream looking at the dam), `"right_abutment"` (s = +1, x > 0), `"abutments"`
/// (both abutments) and `"boundary"` (all boundary faces). No cell groups.
///
/// # Panics
/// If a cell count is 0, a length is not positive and finite, the chord exceeds the arc's
/// diameter (C > 2R) at the crest or the foundation, or the thickness reaches the radius
/// (T ≥ R) there.
pub fn arch_dam(p: &ArchDam) -> Mesh {
    let [ns, nt, nh] = p.cells;
    assert!(
        ns > 0 && nt > 0 && nh > 0,
        "arch_dam: cell counts must be positive, got {:?}",
        p.cells
    );
    let lengths = [
        p.height,
        p.crest_length,
        p.crest_thickness,
        p.base_thickness,
        p.radius_crest,
        p.radius_base,
    ];
    assert!(
        lengths.iter().all(|&l| l.is_finite() && l > 0.0) && p.upstream_overhang.is_finite(),
        "arch_dam: lengths must be positive and finite, got {p:?}"
    );
    for (radius, thickness, chord, level) in [
        (
            p.radius_base,
            p.base_thickness,
            p.crest_length * ARCH_DAM_BASE_CHORD_RATIO,
            "foundation",
        ),
        (p.radius_crest, p.crest_thickness, p.crest_length, "crest"),
    ] {
        assert!(
            chord <= 2.0 * radius,
            "arch_dam: the {level} chord {chord} m exceeds the arc's diameter {} m",
            2.0 * radius
        );
        assert!(
            thickness < radius,
            "arch_dam: the {level} thickness {thickness} m is not below the radius {radius} m"
        );
    }
    let (nodes, ijk) = grid_nodes_3d(p.cells, |i, j, k| {
        p.point(
            lerp(-1.0, 1.0, i as f64 / ns as f64),
            j as f64 / nt as f64,
            k as f64 / nh as f64,
        )
    });
    let cells = kuhn_grid(p.cells, &nodes);
    const SIDES: [&str; 6] = [
        "left_abutment",
        "right_abutment",
        "upstream",
        "downstream",
        "foundation",
        "crest",
    ];
    let mut face_groups = classify(&cells, 3, &SIDES, |f| grid_side(f, &ijk, p.cells, SIDES));
    let abutments = [
        face_groups["left_abutment"].clone(),
        face_groups["right_abutment"].clone(),
    ]
    .concat();
    face_groups.insert("abutments".into(), abutments);
    Mesh {
        dim: 3,
        nodes,
        cells,
        face_groups,
        cell_groups: BTreeMap::new(),
        cell_tags: Vec::new(),
        node_tags: Vec::new(),
    }
}

/// `a + (b − a)·f`, exact at both ends (`f = 0` gives `a`, `f = 1` gives `b`).
fn lerp(a: f64, b: f64, f: f64) -> f64 {
    a * (1.0 - f) + b * f
}

/// The nodes of a structured `(n0 + 1) × (n1 + 1) × (n2 + 1)` grid, index
/// `(k·(n1 + 1) + j)·(n0 + 1) + i`, placed by `at(i, j, k)`, with their grid indices.
fn grid_nodes_3d(
    n: [usize; 3],
    at: impl Fn(usize, usize, usize) -> Vector3<f64>,
) -> (Vec<Vector3<f64>>, Vec<[usize; 3]>) {
    let count = (n[0] + 1) * (n[1] + 1) * (n[2] + 1);
    let mut nodes = Vec::with_capacity(count);
    let mut ijk = Vec::with_capacity(count);
    for k in 0..=n[2] {
        for j in 0..=n[1] {
            for i in 0..=n[0] {
                nodes.push(at(i, j, k));
                ijk.push([i, j, k]);
            }
        }
    }
    (nodes, ijk)
}

/// The side of a structured 3D grid (`cells` per axis) a boundary face lies on, by the grid
/// indices `ijk` of its nodes: `names` in the order (axis 0 low, high, axis 1 low, high, axis 2
/// low, high); a face on none of the first five is on the last.
fn grid_side<'a>(
    f: &[usize],
    ijk: &[[usize; 3]],
    cells: [usize; 3],
    names: [&'a str; 6],
) -> &'a str {
    let on = |axis: usize, value: usize| f.iter().all(|&n| ijk[n][axis] == value);
    for axis in 0..3 {
        if on(axis, 0) {
            return names[2 * axis];
        }
        if axis < 2 && on(axis, cells[axis]) {
            return names[2 * axis + 1];
        }
    }
    names[5]
}

/// The 6 Kuhn tetrahedra of every hexahedron of a structured grid of `n` hexahedra (node
/// numbering of [`grid_nodes_3d`]), each with positive volume in parameter space; any
/// tetrahedron whose volume in `nodes` is negative (an orientation-reversing map from
/// parameter space) gets two nodes swapped.
fn kuhn_grid(n: [usize; 3], nodes: &[Vector3<f64>]) -> Vec<[usize; 4]> {
    // Axis permutations and whether they are even. The tetrahedron of permutation p walks from
    // corner 000 along axis p[0], then p[1], then p[2] to corner 111; its volume in parameter
    // space is sign(p)/6 of the hexahedron's (the determinant of the permuted unit vectors).
    const PERMUTATIONS: [([usize; 3], bool); 6] = [
        ([0, 1, 2], true),
        ([0, 2, 1], false),
        ([1, 0, 2], false),
        ([1, 2, 0], true),
        ([2, 0, 1], true),
        ([2, 1, 0], false),
    ];
    let id = |i: usize, j: usize, k: usize| (k * (n[1] + 1) + j) * (n[0] + 1) + i;
    let volume = |t: &[usize; 4]| {
        let x0 = nodes[t[0]];
        (nodes[t[1]] - x0)
            .cross(&(nodes[t[2]] - x0))
            .dot(&(nodes[t[3]] - x0))
    };
    let mut cells = Vec::with_capacity(6 * n[0] * n[1] * n[2]);
    for k in 0..n[2] {
        for j in 0..n[1] {
            for i in 0..n[0] {
                // Corner (a, b, c) ∈ {0, 1}³ is corner[a + 2b + 4c].
                let corner: [usize; 8] =
                    std::array::from_fn(|c| id(i + (c & 1), j + ((c >> 1) & 1), k + (c >> 2)));
                for (p, even) in PERMUTATIONS {
                    let (c1, c2) = (1 << p[0], (1 << p[0]) | (1 << p[1]));
                    let mut tet = [corner[0], corner[c1], corner[c2], corner[7]];
                    if !even {
                        tet.swap(1, 2);
                    }
                    if volume(&tet) < 0.0 {
                        tet.swap(1, 2);
                    }
                    cells.push(tet);
                }
            }
        }
    }
    cells
}

/// Keeps the nodes of a grid of `count` nodes that `cells` use, in grid order: returns the
/// grid → new index map (`NONE` for dropped nodes) and the grid position (`pos(grid index)`) of
/// every kept node.
fn compact_nodes(
    cells: &[[usize; 4]],
    count: usize,
    pos: impl Fn(usize) -> [usize; 3],
) -> (Vec<usize>, Vec<[usize; 3]>) {
    let mut used = vec![false; count];
    for c in cells {
        for &n in c.iter().filter(|&&n| n != NONE) {
            used[n] = true;
        }
    }
    let mut new_index = vec![NONE; count];
    let mut kept = Vec::new();
    for g in (0..count).filter(|&g| used[g]) {
        new_index[g] = kept.len();
        kept.push(pos(g));
    }
    (new_index, kept)
}

/// `cells` with their first `dim + 1` node indices mapped through `new_index`.
fn renumber(cells: &[[usize; 4]], new_index: &[usize], dim: usize) -> Vec<[usize; 4]> {
    cells
        .iter()
        .map(|c| std::array::from_fn(|k| if k <= dim { new_index[c[k]] } else { NONE }))
        .collect()
}

/// Boundary faces of `cells` (faces of exactly one cell), in the order of their cells and local
/// faces, outward oriented (the local face orderings of [`Mesh`]): `[a, b, NONE]` in 2D,
/// `[a, b, c]` in 3D.
fn boundary(cells: &[[usize; 4]], dim: usize) -> Vec<[usize; 3]> {
    let local: &[&[usize]] = if dim == 2 {
        &[&[0, 1], &[1, 2], &[2, 0]]
    } else {
        &[&[0, 2, 1], &[0, 1, 3], &[1, 2, 3], &[0, 3, 2]]
    };
    let face = |c: &[usize; 4], l: &[usize]| -> [usize; 3] {
        std::array::from_fn(|k| l.get(k).map_or(NONE, |&m| c[m]))
    };
    let key = |mut f: [usize; 3]| {
        f.sort_unstable();
        f
    };
    let mut count: HashMap<[usize; 3], u32> = HashMap::with_capacity(cells.len() * (dim + 1));
    for c in cells {
        for l in local {
            *count.entry(key(face(c, l))).or_default() += 1;
        }
    }
    cells
        .iter()
        .flat_map(|c| local.iter().map(move |l| face(c, l)))
        .filter(|&f| count[&key(f)] == 1)
        .collect()
}

/// Face groups from the boundary of `cells`: `which` names the group of each boundary face
/// (one of `names`); every name of `names` gets a group (possibly empty) and `"boundary"` gets
/// all the faces.
fn classify<'a>(
    cells: &[[usize; 4]],
    dim: usize,
    names: &[&'a str],
    which: impl Fn(&[usize]) -> &'a str,
) -> BTreeMap<String, Vec<[usize; 3]>> {
    let faces = boundary(cells, dim);
    let mut groups: BTreeMap<String, Vec<[usize; 3]>> =
        names.iter().map(|&n| (n.to_string(), Vec::new())).collect();
    for f in &faces {
        let name = which(&f[..dim]);
        groups.entry(name.to_string()).or_default().push(*f);
    }
    groups.insert("boundary".into(), faces);
    groups
}
