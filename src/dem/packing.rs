//! Packings: particles generated inside a mesh's domain on a regular lattice (hexagonal in 2D,
//! face-centred cubic in 3D, all of one radius, so r_max/r_min = 1 within a body), each
//! particle remembering the cell that holds its centre; and bonds between touching neighbours.

use super::Dem;
use crate::mesh::Mesh;
use nalgebra::Vector3;
use serde::{Deserialize, Serialize};

/// A generated particle centre and the mesh cell holding it.
#[derive(Clone, Debug)]
pub struct Site {
    /// Centre (m).
    pub x: Vector3<f64>,
    /// Owning cell.
    pub cell: usize,
}

/// Volume per particle of the lattice with spacing `d` (m³; 2D: area × `thickness`).
pub fn cell_volume(dim: usize, d: f64, thickness: f64) -> f64 {
    if dim == 2 {
        3f64.sqrt() / 2.0 * d * d * thickness
    } else {
        d * d * d / 2f64.sqrt()
    }
}

/// Lattice points of spacing `d` = 2r covering the box [lo, hi] (first point at lo + r).
pub fn lattice_points(dim: usize, r: f64, lo: Vector3<f64>, hi: Vector3<f64>) -> Vec<Vector3<f64>> {
    let d = 2.0 * r;
    let mut pts = Vec::new();
    if dim == 2 {
        let dy = d * 3f64.sqrt() / 2.0;
        let ny = ((hi.y - lo.y - 2.0 * r) / dy).floor().max(0.0) as usize + 1;
        for j in 0..ny {
            let off = if j % 2 == 1 { r } else { 0.0 };
            let y = lo.y + r + j as f64 * dy;
            let nx = ((hi.x - lo.x - 2.0 * r - off) / d).floor().max(-1.0) as i64 + 1;
            for i in 0..nx.max(0) {
                pts.push(Vector3::new(lo.x + r + off + i as f64 * d, y, 0.0));
            }
        }
    } else {
        let a = d * 2f64.sqrt();
        let basis = fcc_basis();
        let n: Vec<usize> = (0..3)
            .map(|k| ((hi[k] - lo[k]) / a).ceil().max(1.0) as usize + 1)
            .collect();
        for k in 0..n[2] {
            for j in 0..n[1] {
                for i in 0..n[0] {
                    for b in &basis {
                        let p = lo
                            + Vector3::repeat(r)
                            + (Vector3::new(i as f64, j as f64, k as f64) + b) * a;
                        if (0..3).all(|c| p[c] <= hi[c] - r + 1e-9 * a) {
                            pts.push(p);
                        }
                    }
                }
            }
        }
    }
    pts
}

/// The four sites of the fcc unit cube, in cube edges.
fn fcc_basis() -> [Vector3<f64>; 4] {
    [
        Vector3::new(0.0, 0.0, 0.0),
        Vector3::new(0.5, 0.5, 0.0),
        Vector3::new(0.5, 0.0, 0.5),
        Vector3::new(0.0, 0.5, 0.5),
    ]
}

/// Sites of the fcc lattice of cube edge `a` from `lo`: lo + (i, j, k)·a + basis·a, every
/// coordinate in [lo, hi) (LAMMPS's `create_atoms` convention, so a periodic box of whole
/// cells holds each site once).
pub fn fcc_points(a: f64, lo: Vector3<f64>, hi: Vector3<f64>) -> Vec<Vector3<f64>> {
    let basis = fcc_basis();
    let n: Vec<usize> = (0..3)
        .map(|k| ((hi[k] - lo[k]) / a).ceil().max(0.0) as usize + 1)
        .collect();
    let mut pts = Vec::new();
    for k in 0..n[2] {
        for j in 0..n[1] {
            for i in 0..n[0] {
                for b in &basis {
                    let p = lo + (Vector3::new(i as f64, j as f64, k as f64) + b) * a;
                    if (0..3).all(|c| p[c] < hi[c] - 1e-9 * a) {
                        pts.push(p);
                    }
                }
            }
        }
    }
    pts
}

/// The box a body's lattice covers: [`lattice_box`] of the mesh's bounding box for touching
/// spheres, the bounding box itself for a given fcc cube edge `a`.
pub fn packing_box(mesh: &Mesh, r: f64, a: Option<f64>) -> (Vector3<f64>, Vector3<f64>) {
    let (lo, hi) = mesh.bounds();
    match a {
        Some(_) => (lo, hi),
        None => lattice_box(mesh.dim, r, lo, hi),
    }
}

/// Uniform bins of a mesh's cells (their bounding boxes), indexed by local cell: the point
/// location of [`Locator`] without the mesh, kept by the lazy packings of adaptive bodies
/// ([`crate::coupling::lazy`]).
#[derive(Clone, Debug, Default, Serialize, Deserialize)]
pub struct CellBins {
    /// Lower corner of the grid (m).
    pub lo: Vector3<f64>,
    /// Bin size (m).
    pub h: f64,
    /// Bins per axis.
    pub dims: [usize; 3],
    /// Per bin: first index into `items`.
    pub start: Vec<u32>,
    /// Cells, grouped by bin, increasing within a bin.
    pub items: Vec<u32>,
}

impl CellBins {
    /// Bins the cells' bounding boxes on a uniform grid.
    pub fn new(mesh: &Mesh) -> Self {
        let (lo, hi) = mesh.bounds();
        let nc = mesh.cells.len().max(1);
        let span = hi - lo;
        let vol: f64 = (0..mesh.dim).map(|k| span[k].max(1e-12)).product();
        let h = (vol / nc as f64).powf(1.0 / mesh.dim as f64).max(1e-12) * 1.5;
        let mut dims = [1usize; 3];
        for k in 0..mesh.dim {
            dims[k] = ((span[k] / h).floor() as usize + 1).min(4096);
        }
        let mut bins = CellBins {
            lo,
            h,
            dims,
            start: vec![],
            items: vec![],
        };
        let boxes = (0..mesh.cells.len()).map(|c| {
            let mut a = Vector3::repeat(f64::INFINITY);
            let mut b = Vector3::repeat(f64::NEG_INFINITY);
            for &n in mesh.cell_nodes(c) {
                a = a.inf(&mesh.nodes[n]);
                b = b.sup(&mesh.nodes[n]);
            }
            (a, b)
        });
        let (start, items) = bins.bin_boxes(mesh.dim, boxes);
        bins.start = start;
        bins.items = items;
        bins
    }

    /// The bin holding `p`, clamped to the grid.
    pub fn clamped(&self, dim: usize, p: &Vector3<f64>) -> [usize; 3] {
        let mut c = [0usize; 3];
        for k in 0..dim {
            c[k] = (((p[k] - self.lo[k]) / self.h).floor().max(0.0) as usize).min(self.dims[k] - 1);
        }
        c
    }

    /// Linear index of a bin.
    pub fn lin(&self, c: [usize; 3]) -> usize {
        c[0] + self.dims[0] * (c[1] + self.dims[1] * c[2])
    }

    /// CSR lists (start, items) of the boxes (index in iteration order) overlapping each bin.
    pub fn bin_boxes(
        &self,
        dim: usize,
        boxes: impl Iterator<Item = (Vector3<f64>, Vector3<f64>)>,
    ) -> (Vec<u32>, Vec<u32>) {
        let mut lists: Vec<Vec<u32>> = vec![Vec::new(); self.dims[0] * self.dims[1] * self.dims[2]];
        for (i, (a, b)) in boxes.enumerate() {
            let (ca, cb) = (self.clamped(dim, &a), self.clamped(dim, &b));
            for z in ca[2]..=cb[2] {
                for y in ca[1]..=cb[1] {
                    for x in ca[0]..=cb[0] {
                        lists[self.lin([x, y, z])].push(i as u32);
                    }
                }
            }
        }
        let mut start = vec![0];
        let mut items = Vec::new();
        for l in lists {
            items.extend(l);
            start.push(items.len() as u32);
        }
        (start, items)
    }

    /// The cells whose box may hold `p` (none when `p` is more than a bin outside the grid).
    pub fn candidates(&self, dim: usize, p: &Vector3<f64>) -> &[u32] {
        let mut c = [0usize; 3];
        for k in 0..dim {
            let f = ((p[k] - self.lo[k]) / self.h).floor();
            if f < -1.0 || f > self.dims[k] as f64 {
                return &[];
            }
            c[k] = (f.max(0.0) as usize).min(self.dims[k] - 1);
        }
        let l = self.lin(c);
        &self.items[self.start[l] as usize..self.start[l + 1] as usize]
    }
}

/// Barycentric test: the cell of `mesh` containing `p`, if any (on an edge: the first found).
pub struct Locator<'a> {
    mesh: &'a Mesh,
    bins: CellBins,
}

impl<'a> Locator<'a> {
    /// Bins the cells' bounding boxes on a uniform grid.
    pub fn new(mesh: &'a Mesh) -> Self {
        Locator {
            mesh,
            bins: CellBins::new(mesh),
        }
    }

    /// The cell containing `p` (tolerance `tol` in barycentric coordinates).
    pub fn locate(&self, p: &Vector3<f64>, tol: f64) -> Option<usize> {
        self.bins
            .candidates(self.mesh.dim, p)
            .iter()
            .map(|&c| c as usize)
            .find(|&cell| barycentric(self.mesh, cell, p).iter().all(|&b| b >= -tol))
    }
}

/// Barycentric coordinates of `p` in cell `c` (3 or 4 values; the unused 4th is 0 in 2D).
pub fn barycentric(mesh: &Mesh, c: usize, p: &Vector3<f64>) -> [f64; 4] {
    let n = mesh.cell_nodes(c);
    let mut x = [Vector3::zeros(); 4];
    for (k, &i) in n.iter().enumerate().take(mesh.dim + 1) {
        x[k] = mesh.nodes[i];
    }
    barycentric_of(mesh.dim, &x, p)
}

/// Barycentric coordinates of `p` in the simplex of vertices `x` (the first dim + 1).
pub fn barycentric_of(dim: usize, x: &[Vector3<f64>; 4], p: &Vector3<f64>) -> [f64; 4] {
    let x0 = x[0];
    if dim == 2 {
        let (a, b) = (x[1] - x0, x[2] - x0);
        let q = p - x0;
        let det = a.x * b.y - a.y * b.x;
        let l1 = (q.x * b.y - q.y * b.x) / det;
        let l2 = (a.x * q.y - a.y * q.x) / det;
        [1.0 - l1 - l2, l1, l2, 0.0]
    } else {
        let m = nalgebra::Matrix3::from_columns(&[x[1] - x0, x[2] - x0, x[3] - x0]);
        let l = m.try_inverse().map(|mi| mi * (p - x0)).unwrap_or_default();
        [1.0 - l.x - l.y - l.z, l.x, l.y, l.z]
    }
}

/// The box of the touching-sphere lattice of radius `r` centred on the bounding box
/// [lo, hi]: [`lattice_points`] over it generates the same number of rows (2D) and of sites
/// per axis as over [lo, hi], shifted so that the outermost centres are equally far from the
/// two sides along every axis. The packing is then mirror symmetric about the bounding box's
/// mid-lines (mid-planes) wherever the lattice is: in 2D about the vertical mid-line always
/// (even rows centred, odd rows one site shorter, offset by r), about the horizontal one when
/// the number of rows is odd; in 3D (fcc) about the mid-plane normal to an axis when the
/// number of half-cube steps along it is even. The box is that span plus 2r, its upper side
/// moved out by 1e-9·2r so that the floor of the counts is not at the mercy of round-off (the
/// sites start at the lower side + r, so they stay centred to round-off).
///
/// The fcc lattice of a given cube edge (`lattice_constant`) keeps its corner at lo (LAMMPS's
/// `create_atoms`, whole cells of a periodic box): this function is for touching spheres.
pub fn lattice_box(
    dim: usize,
    r: f64,
    lo: Vector3<f64>,
    hi: Vector3<f64>,
) -> (Vector3<f64>, Vector3<f64>) {
    let d = 2.0 * r;
    let eps = 1e-9 * d;
    // Lattice step along each axis between the sites' coordinates: rows dy = √3/2·d and
    // spacing d in 2D; in 3D the fcc sites' coordinates are multiples of a/2 = d/√2.
    let steps: [f64; 3] = if dim == 2 {
        [d, d * 3f64.sqrt() / 2.0, 0.0]
    } else {
        let h = d * 2f64.sqrt() / 2.0;
        [h, h, h]
    };
    let (mut a, mut b) = (lo, hi);
    for k in 0..dim {
        let span = hi[k] - lo[k] - d;
        if !(span.is_finite() && span >= 0.0) {
            continue;
        }
        let n = (span / steps[k] + 1e-9).floor();
        let used = n * steps[k] + d;
        let mid = 0.5 * (lo[k] + hi[k]);
        a[k] = mid - 0.5 * used;
        b[k] = mid + 0.5 * used + eps;
    }
    (a, b)
}

/// Lattice sites of radius `r` whose centres lie inside `mesh`: touching spheres over the
/// box of [`lattice_box`] (centred on the mesh's bounding box), or the fcc lattice of cube
/// edge `a` when given ([`fcc_points`], 3D, from the bounding box's corner).
pub fn pack_mesh(mesh: &Mesh, r: f64, a: Option<f64>) -> Vec<Site> {
    let (lo, hi) = packing_box(mesh, r, a);
    let loc = Locator::new(mesh);
    let pts = match a {
        Some(a) => fcc_points(a, lo, hi),
        None => lattice_points(mesh.dim, r, lo, hi),
    };
    pts.into_iter()
        .filter_map(|x| loc.locate(&x, 1e-9).map(|cell| Site { x, cell }))
        .collect()
}

/// The sites of `sites` whose particle (radius `r`) lies within the mesh's domain: centre at
/// least `r` (less a round-off margin of 1e-6 r) from every boundary face. On a curved or
/// slanted boundary the lattice leaves discs that stick out of the mesh by up to `r`; in a
/// dormant packing such a disc would wake up overlapping whatever touches the face (a fragment
/// pressed onto the intact mesh), with a spring energy ½k_nδ² the impact never supplied. On
/// faces aligned with the lattice (the rectangle generator) nothing is removed.
pub fn clear_of_boundary(mesh: &Mesh, sites: Vec<Site>, r: f64) -> Vec<Site> {
    let faces = mesh.boundary_faces();
    let nf = mesh.nodes_per_face();
    let reach = r * (1.0 - 1e-6);
    // Face boxes grown by r; a site is tested only against the faces whose box holds it.
    let boxes: Vec<(Vector3<f64>, Vector3<f64>)> = faces
        .iter()
        .map(|f| {
            let mut lo = Vector3::repeat(f64::INFINITY);
            let mut hi = Vector3::repeat(f64::NEG_INFINITY);
            for &n in &f.nodes[..nf] {
                lo = lo.inf(&mesh.nodes[n]);
                hi = hi.sup(&mesh.nodes[n]);
            }
            (lo - Vector3::repeat(r), hi + Vector3::repeat(r))
        })
        .collect();
    sites
        .into_iter()
        .filter(|s| {
            faces.iter().zip(&boxes).all(|(f, (lo, hi))| {
                if (0..mesh.dim).any(|k| s.x[k] < lo[k] || s.x[k] > hi[k]) {
                    return true;
                }
                let p = |k: usize| mesh.nodes[f.nodes[k]];
                let q = if mesh.dim == 2 {
                    let (a, b) = (p(0), p(1));
                    let ab = b - a;
                    let t = ((s.x - a).dot(&ab) / ab.norm_squared()).clamp(0.0, 1.0);
                    a + ab * t
                } else {
                    crate::dem::face_contact::closest_triangle(&s.x, &p(0), &p(1), &p(2)).1
                };
                (s.x - q).norm() >= reach
            })
        })
        .collect()
}

/// Parameters of the bonds of one body.
#[derive(Clone, Copy, Debug, Serialize, Deserialize)]
pub struct BondSpec {
    /// Normal stiffness (N/m).
    pub kn: f64,
    /// Tangential stiffness (N/m).
    pub ks: f64,
    /// Damping ratio of the bond's normal dashpot.
    pub damping_ratio: f64,
    /// Friction once broken.
    pub friction: f64,
    /// Tensile strength (N).
    pub rn: f64,
    /// Shear strength (N).
    pub rt: f64,
}

impl BondSpec {
    /// An intact bond i–j of rest length `l0` (zero initial force) between particles of
    /// effective mass `meff` = m_i m_j/(m_i + m_j), which sets its critical-damping dashpot.
    pub fn bond(&self, i: u32, j: u32, l0: f64, meff: f64) -> super::Bond {
        super::Bond {
            i,
            j,
            kn: self.kn,
            ks: self.ks,
            cn: 2.0 * self.damping_ratio * (meff * self.kn).sqrt(),
            mu: self.friction,
            rn: self.rn,
            rt: self.rt,
            l0,
            ft: Vector3::zeros(),
            gap: 0.0,
            fd: 0.0,
            broken: false,
            weight: 1.0,
        }
    }
}

impl Dem {
    /// Bonds every pair of active particles of body `body` whose gap is below `tol`·(r_i + r_j),
    /// at their current distance (zero initial force). Returns the number of bonds made.
    pub fn bond_body(&mut self, body: u32, tol: f64, spec: BondSpec) -> usize {
        let sel: Vec<bool> = (0..self.len())
            .map(|i| self.active[i] && self.body[i] == body)
            .collect();
        let r_min = (0..self.len())
            .filter(|&i| sel[i])
            .map(|i| self.radius[i])
            .fold(f64::INFINITY, f64::min);
        if !r_min.is_finite() {
            return 0;
        }
        let pairs = super::grid::find_pairs(
            &self.x,
            &self.radius,
            &sel,
            2.0 * tol * r_min,
            self.dim,
            &self.period,
            &self.origin,
            |_, _| false,
        );
        let mut made = 0;
        for (i, j) in pairs {
            let (iu, ju) = (i as usize, j as usize);
            let l = self.branch(iu, ju).norm();
            if l > (1.0 + tol) * (self.radius[iu] + self.radius[ju]) {
                continue;
            }
            let meff = self.mass[iu] * self.mass[ju] / (self.mass[iu] + self.mass[ju]);
            self.bonds.push(spec.bond(i, j, l, meff));
            made += 1;
        }
        self.bond_stats.initial += made;
        made
    }
}
