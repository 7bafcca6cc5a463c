//! Shared helpers of the integration tests: a deterministic RNG, hand-built structured meshes
//! (independent of `demfem::mesh::generators`, so the oracles do not depend on the code under
//! test for their geometry), worlds for verification runs, operators assembled through the
//! code's own internal-force kernel, and small signal-processing tools (zero crossings, fits).
//!
//! Each test binary uses a different subset of these, hence the `dead_code` allowance.
#![allow(dead_code)]

pub mod oracle;
pub mod scratch;

use demfem::fem::{BulkViscosity, Elastic, Fem};
use demfem::load::History;
use demfem::world::{Source, World, Zone};
use nalgebra::{DMatrix, Vector3};

/// Marker for the unused 4th node of a triangle in a cell.
pub const NONE: usize = usize::MAX;

/// xorshift64* generator: deterministic, seedable, good enough for test geometry.
#[derive(Clone, Debug)]
pub struct Rng(u64);

impl Rng {
    /// A generator from a non-zero seed (0 is replaced by a fixed constant).
    pub fn new(seed: u64) -> Self {
        Rng(if seed == 0 {
            0x9E37_79B9_7F4A_7C15
        } else {
            seed
        })
    }

    /// Next 64 random bits.
    pub fn next_u64(&mut self) -> u64 {
        let mut x = self.0;
        x ^= x >> 12;
        x ^= x << 25;
        x ^= x >> 27;
        self.0 = x;
        x.wrapping_mul(0x2545_F491_4F6C_DD1D)
    }

    /// Uniform in [0, 1).
    pub fn uniform(&mut self) -> f64 {
        (self.next_u64() >> 11) as f64 / (1u64 << 53) as f64
    }

    /// Uniform in [a, b).
    pub fn range(&mut self, a: f64, b: f64) -> f64 {
        a + (b - a) * self.uniform()
    }

    /// Uniform in 0..n.
    pub fn below(&mut self, n: usize) -> usize {
        (self.next_u64() % n as u64) as usize
    }

    /// A dyadic value k/8 with k uniform in lo·8..=hi·8.
    pub fn eighths(&mut self, lo: f64, hi: f64) -> f64 {
        let (a, b) = ((lo * 8.0) as i64, (hi * 8.0) as i64);
        (a + (self.next_u64() % (b - a + 1) as u64) as i64) as f64 / 8.0
    }
}

/// Nodes and simplex cells (triangles `[a, b, c, NONE]` counter-clockwise, or positive tets).
#[derive(Clone, Debug, Default)]
pub struct Grid {
    /// Node coordinates, z = 0 in 2D.
    pub nodes: Vec<Vector3<f64>>,
    /// Cells.
    pub cells: Vec<[usize; 4]>,
}

/// Index of node (i, j) of an `nx`-cell-wide structured 2D grid.
pub fn node2(nx: usize, i: usize, j: usize) -> usize {
    i + j * (nx + 1)
}

/// Index of node (i, j, k) of an `n[0]` × `n[1]` × `n[2]` structured 3D grid.
pub fn node3(n: [usize; 3], i: usize, j: usize, k: usize) -> usize {
    i + (n[0] + 1) * (j + (n[1] + 1) * k)
}

/// Rectangle [0, lx] × [0, ly] in nx × ny squares, each split along its rising ("right")
/// diagonal (i, j)–(i+1, j+1) into two counter-clockwise triangles.
pub fn rectangle_right(nx: usize, ny: usize, lx: f64, ly: f64) -> Grid {
    let mut g = Grid::default();
    for j in 0..=ny {
        for i in 0..=nx {
            g.nodes.push(Vector3::new(
                lx * i as f64 / nx as f64,
                ly * j as f64 / ny as f64,
                0.0,
            ));
        }
    }
    for j in 0..ny {
        for i in 0..nx {
            let (a, b) = (node2(nx, i, j), node2(nx, i + 1, j));
            let (c, d) = (node2(nx, i + 1, j + 1), node2(nx, i, j + 1));
            g.cells.push([a, b, c, NONE]);
            g.cells.push([a, c, d, NONE]);
        }
    }
    g
}

/// Signed volume of a tetrahedron.
pub fn tet_volume(a: &Vector3<f64>, b: &Vector3<f64>, c: &Vector3<f64>, d: &Vector3<f64>) -> f64 {
    (b - a).cross(&(c - a)).dot(&(d - a)) / 6.0
}

/// Box [0, size] in n[0] × n[1] × n[2] cubes, each split into the 6 Kuhn (Freudenthal)
/// tetrahedra around its main diagonal (i, j, k)–(i+1, j+1, k+1); every tet is positive.
pub fn cuboid_kuhn(n: [usize; 3], size: [f64; 3]) -> Grid {
    let mut g = Grid::default();
    for k in 0..=n[2] {
        for j in 0..=n[1] {
            for i in 0..=n[0] {
                g.nodes.push(Vector3::new(
                    size[0] * i as f64 / n[0] as f64,
                    size[1] * j as f64 / n[1] as f64,
                    size[2] * k as f64 / n[2] as f64,
                ));
            }
        }
    }
    let perms = [
        [0, 1, 2],
        [0, 2, 1],
        [1, 0, 2],
        [1, 2, 0],
        [2, 0, 1],
        [2, 1, 0],
    ];
    for k in 0..n[2] {
        for j in 0..n[1] {
            for i in 0..n[0] {
                for p in &perms {
                    let mut c = [i, j, k];
                    let mut tet = [node3(n, c[0], c[1], c[2]); 4];
                    for (s, &axis) in p.iter().enumerate() {
                        c[axis] += 1;
                        tet[s + 1] = node3(n, c[0], c[1], c[2]);
                    }
                    let x = |q: usize| g.nodes[tet[q]];
                    if tet_volume(&x(0), &x(1), &x(2), &x(3)) < 0.0 {
                        tet.swap(2, 3);
                    }
                    g.cells.push(tet);
                }
            }
        }
    }
    g
}

/// No bulk viscosity (linear verification runs: it is a shock device).
pub fn no_viscosity() -> BulkViscosity {
    BulkViscosity {
        linear: 0.0,
        quadratic: 0.0,
    }
}

/// An FEM part of one material over `grid`.
pub fn fem_of(dim: usize, grid: &Grid, mat: Elastic, thickness: f64, visc: BulkViscosity) -> Fem {
    let cells: Vec<([usize; 4], u32, u32)> = grid.cells.iter().map(|&c| (c, 0, 0)).collect();
    Fem::new(dim, grid.nodes.clone(), &cells, vec![mat], thickness, visc)
}

/// A world holding `fem`, serial force loops (single-core timings, bit-reproducible), no
/// energy guard (verification runs assert the balance themselves).
pub fn world_of(fem: Fem, thickness: f64) -> World {
    let mut w = World::empty(fem.dim, thickness);
    w.fem = Some(fem);
    w.settings.parallel = false;
    w.settings.energy_guard = f64::INFINITY;
    w
}

/// A pressure zone on mesh faces (node pairs in 2D, triples in 3D, unused = u32::MAX) with
/// their outward area vectors.
pub fn zone(name: &str, faces: Vec<([u32; 3], Vector3<f64>)>, history: History) -> Zone {
    Zone {
        name: name.into(),
        faces,
        face_particles: vec![],
        pending: vec![],
        particles: vec![],
        source: Source::History(history),
        applied: 0.0,
    }
}

/// Internal forces K·u of displacement field `u` through the code's kernel (a copy of `fem`
/// with zero velocity, so the bulk viscosity contributes nothing).
pub fn apply_k(fem: &Fem, u: &[Vector3<f64>]) -> Vec<Vector3<f64>> {
    let mut f = fem.clone();
    f.u = u.to_vec();
    f.v.iter_mut().for_each(|v| *v = Vector3::zeros());
    f.internal_forces(false);
    f.f_int
}

/// Dense stiffness matrix (dof = dim·node + component) assembled column by column by applying
/// the code's internal-force kernel to unit displacements.
pub fn stiffness(fem: &Fem) -> DMatrix<f64> {
    let (nn, dim) = (fem.x0.len(), fem.dim);
    let mut f = fem.clone();
    f.v.iter_mut().for_each(|v| *v = Vector3::zeros());
    let mut k = DMatrix::zeros(nn * dim, nn * dim);
    for j in 0..nn * dim {
        f.u.iter_mut().for_each(|u| *u = Vector3::zeros());
        f.u[j / dim][j % dim] = 1.0;
        f.internal_forces(false);
        for i in 0..nn * dim {
            k[(i, j)] = f.f_int[i / dim][i % dim];
        }
    }
    k
}

/// Roller supports on the faces of the box [lo, hi]: the normal component of every node on a
/// face is held, the tangential ones are free.
pub fn roller_box(fem: &mut Fem, lo: [f64; 3], hi: [f64; 3]) {
    let tol = 1e-9 * (0..fem.dim).map(|k| hi[k] - lo[k]).fold(0.0, f64::max);
    for (x, hold) in fem.x0.iter().zip(fem.fixed_dof.iter_mut()) {
        for k in 0..fem.dim {
            if (x[k] - lo[k]).abs() < tol || (x[k] - hi[k]).abs() < tol {
                hold[k] = true;
            }
        }
    }
}

/// Times where the sampled signal (t_i, s_i) changes sign, by linear interpolation.
pub fn zero_crossings(t: &[f64], s: &[f64]) -> Vec<f64> {
    let mut out = vec![];
    for i in 1..s.len() {
        let (a, b) = (s[i - 1], s[i]);
        if (a < 0.0 && b >= 0.0) || (a > 0.0 && b <= 0.0) {
            out.push(t[i - 1] + (t[i] - t[i - 1]) * a / (a - b));
        }
    }
    out
}

/// Period from a run of zero crossings (two per period): first to last crossing.
pub fn period(crossings: &[f64]) -> f64 {
    let n = crossings.len();
    assert!(n >= 3, "need at least 3 zero crossings, got {n}");
    2.0 * (crossings[n - 1] - crossings[0]) / (n - 1) as f64
}

/// Local maxima of |s| refined by the parabola through the three samples around each.
pub fn peak_amplitudes(t: &[f64], s: &[f64]) -> Vec<f64> {
    let mut out = vec![];
    for i in 1..s.len().saturating_sub(1) {
        let (a, b, c) = (s[i - 1].abs(), s[i].abs(), s[i + 1].abs());
        if b > a && b >= c {
            // Parabola through (t_{i−1}, a), (t_i, b), (t_{i+1}, c), non-uniform spacing.
            let (x0, x2) = (t[i - 1] - t[i], t[i + 1] - t[i]);
            let d0 = (a - b) / x0;
            let d2 = (c - b) / x2;
            let q = (d2 - d0) / (x2 - x0); // second divided difference
            let p = d0 - q * x0; // slope at t_i
            let peak = if q < 0.0 { b - p * p / (4.0 * q) } else { b };
            out.push(peak);
        }
    }
    out
}

/// Least-squares slope of log(y) against log(x).
pub fn log_slope(x: &[f64], y: &[f64]) -> f64 {
    let n = x.len() as f64;
    let lx: Vec<f64> = x.iter().map(|v| v.ln()).collect();
    let ly: Vec<f64> = y.iter().map(|v| v.ln()).collect();
    let (mx, my) = (lx.iter().sum::<f64>() / n, ly.iter().sum::<f64>() / n);
    let sxy: f64 = lx.iter().zip(&ly).map(|(a, b)| (a - mx) * (b - my)).sum();
    let sxx: f64 = lx.iter().map(|a| (a - mx) * (a - mx)).sum();
    sxy / sxx
}
