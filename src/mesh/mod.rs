//! Meshes: the geometry every body starts from. A mesh is a set of nodes and simplex cells
//! (3-node triangles in 2D, 4-node tetrahedra in 3D) with named face groups (boundary segments
//! or triangles) and cell groups, from a built-in generator (`generators`) or a Gmsh file
//! (`gmsh`). FEM bodies are meshed by it; DEM bodies are packed inside it.

pub mod generators;
pub mod gmsh;

use nalgebra::Vector3;
use std::collections::BTreeMap;

/// Marker for the unused slot of a triangle in `cells` or of a segment in faces.
pub const NONE: usize = usize::MAX;

/// A simplex mesh in 2D (triangles, z = 0) or 3D (tetrahedra).
#[derive(Clone, Debug, Default)]
pub struct Mesh {
    /// 2 or 3.
    pub dim: usize,
    /// Node coordinates (m); z = 0 in 2D.
    pub nodes: Vec<Vector3<f64>>,
    /// Cells: tetrahedra `[a, b, c, d]` with positive volume, or triangles `[a, b, c, NONE]`
    /// counter-clockwise.
    pub cells: Vec<[usize; 4]>,
    /// Named boundary face sets: triangles `[a, b, c]` in 3D, segments `[a, b, NONE]` in 2D.
    pub face_groups: BTreeMap<String, Vec<[usize; 3]>>,
    /// Named cell sets (indices into `cells`).
    pub cell_groups: BTreeMap<String, Vec<usize>>,
    /// Gmsh element tag of each cell (meshes read from a file; empty for generated ones), for
    /// messages.
    pub cell_tags: Vec<u64>,
    /// Gmsh node tag of each node (meshes read from a file; empty for generated ones): bodies
    /// made of groups of one file share the nodes of equal tags.
    pub node_tags: Vec<u64>,
}

impl Mesh {
    /// How messages name cell `c`: its Gmsh element tag when read from a file, else its index.
    pub fn cell_name(&self, c: usize) -> String {
        match self.cell_tags.get(c) {
            Some(t) => format!("Gmsh element {t} (cell {c})"),
            None => format!("cell {c}"),
        }
    }
}

impl Mesh {
    /// The names of the cell groups, for messages: `"a", "b"` (or `none`).
    pub fn cell_group_names(&self) -> String {
        if self.cell_groups.is_empty() {
            return "none".into();
        }
        let names: Vec<String> = self
            .cell_groups
            .keys()
            .map(|k| format!("\"{k}\""))
            .collect();
        names.join(", ")
    }

    /// The mesh of the cells of the cell group `name`: its nodes (renumbered in their order
    /// here, keeping their Gmsh tags), its cells (in their order here, keeping their tags),
    /// the faces of each face group that are faces of its cells, and each other cell group's
    /// share of its cells. `None` if there is no such group.
    pub fn cell_group(&self, name: &str) -> Option<Mesh> {
        let list = self.cell_groups.get(name)?;
        let mut keep = vec![false; self.cells.len()];
        for &c in list {
            keep[c] = true;
        }
        let cells: Vec<usize> = (0..self.cells.len()).filter(|&c| keep[c]).collect();
        let npc = self.nodes_per_cell();
        let mut new_node = vec![NONE; self.nodes.len()];
        let mut nodes = Vec::new();
        let mut node_tags = Vec::new();
        let mut used = vec![false; self.nodes.len()];
        for &c in &cells {
            for &n in &self.cells[c][..npc] {
                used[n] = true;
            }
        }
        for n in (0..self.nodes.len()).filter(|&n| used[n]) {
            new_node[n] = nodes.len();
            nodes.push(self.nodes[n]);
            if let Some(&t) = self.node_tags.get(n) {
                node_tags.push(t);
            }
        }
        let mut new_cell = vec![NONE; self.cells.len()];
        for (k, &c) in cells.iter().enumerate() {
            new_cell[c] = k;
        }
        let sub_cells: Vec<[usize; 4]> = cells
            .iter()
            .map(|&c| {
                std::array::from_fn(|k| {
                    if k < npc {
                        new_node[self.cells[c][k]]
                    } else {
                        NONE
                    }
                })
            })
            .collect();
        // Faces of the kept cells (sorted node lists).
        let mut own_faces = std::collections::HashSet::new();
        for cell in &sub_cells {
            for skip in 0..npc {
                let mut f: Vec<usize> = (0..npc).filter(|&k| k != skip).map(|k| cell[k]).collect();
                f.sort_unstable();
                own_faces.insert(f);
            }
        }
        let face_groups = self
            .face_groups
            .iter()
            .map(|(g, faces)| {
                let kept = faces
                    .iter()
                    .filter_map(|f| {
                        let mut m = [NONE; 3];
                        for k in 0..self.dim {
                            m[k] = new_node[f[k]];
                            if m[k] == NONE {
                                return None;
                            }
                        }
                        let mut key: Vec<usize> = m[..self.dim].to_vec();
                        key.sort_unstable();
                        own_faces.contains(&key).then_some(m)
                    })
                    .collect();
                (g.clone(), kept)
            })
            .collect();
        let cell_groups = self
            .cell_groups
            .iter()
            .map(|(g, l)| {
                let kept = l
                    .iter()
                    .map(|&c| new_cell[c])
                    .filter(|&c| c != NONE)
                    .collect();
                (g.clone(), kept)
            })
            .collect();
        Some(Mesh {
            dim: self.dim,
            nodes,
            cells: sub_cells,
            face_groups,
            cell_groups,
            cell_tags: cells
                .iter()
                .filter_map(|&c| self.cell_tags.get(c).copied())
                .collect(),
            node_tags,
        })
    }
}

/// A face on the boundary of a mesh, with the cell it belongs to.
#[derive(Clone, Debug)]
pub struct BoundaryFace {
    /// Nodes: `[a, b, c]` (3D) or `[a, b, NONE]` (2D), ordered so that the normal points outward.
    pub nodes: [usize; 3],
    /// The cell owning the face.
    pub cell: usize,
    /// Outward unit normal.
    pub normal: Vector3<f64>,
    /// Length (2D, m) or area (3D, m²).
    pub measure: f64,
    /// Centroid (m).
    pub centroid: Vector3<f64>,
}

impl Mesh {
    /// Nodes per cell: 3 (triangle) or 4 (tetrahedron).
    pub fn nodes_per_cell(&self) -> usize {
        self.dim + 1
    }

    /// The nodes of cell `c` (3 or 4 of them).
    pub fn cell_nodes(&self, c: usize) -> &[usize] {
        &self.cells[c][..self.dim + 1]
    }

    /// Signed area (2D) or volume (3D) of cell `c`; positive for a well-oriented cell.
    pub fn cell_measure(&self, c: usize) -> f64 {
        let n = self.cell_nodes(c);
        let x0 = self.nodes[n[0]];
        let a = self.nodes[n[1]] - x0;
        let b = self.nodes[n[2]] - x0;
        if self.dim == 2 {
            0.5 * (a.x * b.y - a.y * b.x)
        } else {
            let d = self.nodes[n[3]] - x0;
            a.cross(&b).dot(&d) / 6.0
        }
    }

    /// Centroid of cell `c`.
    pub fn cell_centroid(&self, c: usize) -> Vector3<f64> {
        let n = self.cell_nodes(c);
        n.iter().map(|&i| self.nodes[i]).sum::<Vector3<f64>>() / n.len() as f64
    }

    /// Number of face nodes: 2 (segment) or 3 (triangle).
    pub fn nodes_per_face(&self) -> usize {
        self.dim
    }

    /// All boundary faces (faces that belong to exactly one cell), outward oriented, in a
    /// deterministic order (by owning cell, then local face index).
    pub fn boundary_faces(&self) -> Vec<BoundaryFace> {
        let mut count: BTreeMap<Vec<usize>, (usize, usize)> = BTreeMap::new();
        let local = self.local_faces();
        for c in 0..self.cells.len() {
            for (lf, f) in local.iter().enumerate() {
                let mut key: Vec<usize> = f.iter().map(|&k| self.cells[c][k]).collect();
                key.sort_unstable();
                let e = count.entry(key).or_insert((0, c * 8 + lf));
                e.0 += 1;
            }
        }
        let mut owners: Vec<usize> = count
            .values()
            .filter(|(n, _)| *n == 1)
            .map(|&(_, code)| code)
            .collect();
        owners.sort_unstable();
        owners
            .into_iter()
            .map(|code| {
                let (c, lf) = (code / 8, code % 8);
                let f = &local[lf];
                let mut nodes = [NONE; 3];
                for (k, &l) in f.iter().enumerate() {
                    nodes[k] = self.cells[c][l];
                }
                self.make_face(nodes, c)
            })
            .collect()
    }

    /// Local face node indices, ordered so that the face normal points out of a positively
    /// oriented cell.
    fn local_faces(&self) -> Vec<Vec<usize>> {
        if self.dim == 2 {
            vec![vec![0, 1], vec![1, 2], vec![2, 0]]
        } else {
            vec![vec![0, 2, 1], vec![0, 1, 3], vec![1, 2, 3], vec![0, 3, 2]]
        }
    }

    /// Builds a [`BoundaryFace`] from its nodes (in any order) and its owning cell: the normal
    /// is oriented away from the cell's centroid.
    pub fn make_face(&self, nodes: [usize; 3], cell: usize) -> BoundaryFace {
        let xc = self.cell_centroid(cell);
        let (normal, measure, centroid) = if self.dim == 2 {
            let (a, b) = (self.nodes[nodes[0]], self.nodes[nodes[1]]);
            let t = b - a;
            let len = t.norm();
            let mut n = Vector3::new(t.y, -t.x, 0.0) / len;
            let mid = 0.5 * (a + b);
            if n.dot(&(mid - xc)) < 0.0 {
                n = -n;
            }
            (n, len, mid)
        } else {
            let (a, b, c) = (
                self.nodes[nodes[0]],
                self.nodes[nodes[1]],
                self.nodes[nodes[2]],
            );
            let cr = (b - a).cross(&(c - a));
            let area = 0.5 * cr.norm();
            let mut n = cr.normalize();
            let mid = (a + b + c) / 3.0;
            if n.dot(&(mid - xc)) < 0.0 {
                n = -n;
            }
            (n, area, mid)
        };
        BoundaryFace {
            nodes,
            cell,
            normal,
            measure,
            centroid,
        }
    }

    /// Axis-aligned bounding box `(min, max)` of the nodes.
    pub fn bounds(&self) -> (Vector3<f64>, Vector3<f64>) {
        let mut lo = Vector3::repeat(f64::INFINITY);
        let mut hi = Vector3::repeat(f64::NEG_INFINITY);
        for x in &self.nodes {
            lo = lo.inf(x);
            hi = hi.sup(x);
        }
        if self.dim == 2 {
            lo.z = 0.0;
            hi.z = 0.0;
        }
        (lo, hi)
    }

    /// Checks that every cell has positive measure and valid node indices; returns the first
    /// offending cell and its measure otherwise.
    pub fn check_cells(&self) -> Result<(), (usize, f64)> {
        let scale = {
            let (lo, hi) = self.bounds();
            (hi - lo).norm().max(f64::MIN_POSITIVE)
        };
        let tiny = 1e-14 * scale.powi(self.dim as i32);
        for c in 0..self.cells.len() {
            if self.cell_nodes(c).iter().any(|&i| i >= self.nodes.len()) {
                return Err((c, f64::NAN));
            }
            let m = self.cell_measure(c);
            if m.is_nan() || m <= tiny {
                return Err((c, m));
            }
        }
        Ok(())
    }

    /// Total area (2D) or volume (3D).
    pub fn total_measure(&self) -> f64 {
        (0..self.cells.len()).map(|c| self.cell_measure(c)).sum()
    }
}
