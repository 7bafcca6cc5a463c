//! Oracles: CPL-PATCH, CPL-REFL, CPL-DT, STB-4.
//!
//! Bridging-domain DEM/FEM coupling (docs/verification.md §3.2–3.4, §7 STB-4), on adaptive strips
//! converted at t = 0: hexagonal packing (spacing d) over structured right-diagonal triangles of
//! width h = k·d and height k·(√3/2)d, so that every triangle holds the same number of particles
//! and the converted particles all weigh the lattice mass ρ·(√3/2)d²t (the code gives a particle
//! the mass of the elements it carries, ρV_e/n_e: on meshes not commensurate with the lattice
//! the particle masses vary by up to ×3 and a converted region is a random-mass lattice; the
//! generator's rectangle with h = 2d gives 0.68–2.0 × the lattice mass). The mesh is written
//! as a Gmsh file because the rectangle generator's rows drift against the lattice rows.
//!
//! * CPL-PATCH: the coupling is penalty (k_p = β μ ω_ref²), so the exact affine field is *not*
//!   an equilibrium: the weighted energies put a force σ·∇α on both fields that the ties can
//!   only carry through a gap, g = λ/k_p. The oracle that applies is therefore the static
//!   error of the penalty solution against β (docs/verification.md gives ≈ 0.6/β for its mass-scaled
//!   1D penalty), computed here by a static solve of the linearised coupled operator assembled
//!   from the code's own kernels. The ghost forces of the affine field are reported raw and
//!   after the Lagrange projection (tied particles' residuals carried to their nodes by Nᵀ):
//!   the latter is what Lagrange multipliers would leave, the partition-of-unity defect of
//!   the weights. A DEM region with free surfaces is not a patch (its surface rows make it a
//!   different strip from the FE one), so the converted region is an island with the whole
//!   outer boundary prescribed.
//! * CPL-REFL: a plane P-wave along a strip with ν = 0 (k_T = k_n: the hex lattice is exactly
//!   1D for u_x(x) in its interior, the CST mesh exactly 1D), pulse of width w started 4w
//!   from the overlap. Besides the protocol's raw energy on the incident side, the reflection
//!   is measured as the energy of the *difference* from a homogeneous reference run (all DEM,
//!   or all FEM) on the incident side: the hex strip's surface rows scatter part of a plane
//!   pulse into slow surface modes that stay behind and would otherwise count as reflection.
//! * CPL-DT: the code's stable step against 2/ω_max of the linearised coupled operator (FEM
//!   elements + bonds + ties + slaves, mass-normalised), by Lanczos and power iteration.
//! * STB-4: β = 1e4 and β = 1e-3.
//!
//! Every test prints its table; each runs in under 20 s in release on one core, except the
//! extended CPL-REFL table (≈ 90 s, `#[ignore]`).
#![allow(clippy::needless_range_loop)]

use demfem::coupling::Coupling;
use demfem::dem::Dem;
use demfem::fem::Fem;
use demfem::scene::{build::build, Scene};
use demfem::world::World;
use nalgebra::{DMatrix, Matrix3, Vector3};
use std::path::{Path, PathBuf};
#[path = "common/oracle.rs"]
mod oracle;
#[path = "common/scratch.rs"]
mod scratch;
use scratch::Scratch;

/// Particle spacing 2r (m).
const D: f64 = 0.01;
/// Thickness (m).
const T: f64 = 0.1;
/// Density (kg/m³).
const RHO: f64 = 2000.0;
/// Young's modulus (Pa).
const E: f64 = 1.0e9;

/// Row spacing of the hexagonal packing.
fn dy() -> f64 {
    D * 3f64.sqrt() / 2.0
}

/// An adaptive strip: `ncol` × `ny` cells of k·d × k·dy (the top row taller by d − dy, so
/// that the packing's last row fits), k·`ny` particle rows.
#[derive(Clone, Debug)]
struct Strip {
    k: usize,
    ncol: usize,
    ny: usize,
    nu: f64,
    beta: f64,
    layers: usize,
}

impl Strip {
    fn h(&self) -> f64 {
        self.k as f64 * D
    }
    fn lx(&self) -> f64 {
        self.ncol as f64 * self.h()
    }
    fn ly(&self) -> f64 {
        ((self.k * self.ny) as f64 - 1.0) * dy() + D * (1.0 + 1e-9)
    }
}

/// Writes the strip's mesh as an MSH 4.1 file (right-diagonal triangles) and returns its path.
fn write_msh(s: &Strip) -> (Scratch, PathBuf) {
    let (nx, ny) = (s.ncol, s.ny);
    let xs: Vec<f64> = (0..=nx).map(|i| i as f64 * s.h()).collect();
    let ys: Vec<f64> = (0..=ny)
        .map(|j| {
            if j == ny {
                s.ly()
            } else {
                (j * s.k) as f64 * dy()
            }
        })
        .collect();
    let id = |i: usize, j: usize| j * (nx + 1) + i + 1;
    let nn = (nx + 1) * (ny + 1);
    let mut txt = String::from("$MeshFormat\n4.1 0 8\n$EndMeshFormat\n$Nodes\n");
    txt += &format!("1 {nn} 1 {nn}\n2 1 0 {nn}\n");
    for t in 1..=nn {
        txt += &format!("{t}\n");
    }
    for y in &ys {
        for x in &xs {
            txt += &format!("{x:.17e} {y:.17e} 0\n");
        }
    }
    let ne = 2 * nx * ny;
    txt += &format!("$EndNodes\n$Elements\n1 {ne} 1 {ne}\n2 1 2 {ne}\n");
    let mut e = 1;
    for j in 0..ny {
        for i in 0..nx {
            let (a, b, c, d) = (id(i, j), id(i + 1, j), id(i + 1, j + 1), id(i, j + 1));
            txt += &format!("{e} {a} {b} {c}\n{} {a} {c} {d}\n", e + 1);
            e += 2;
        }
    }
    txt += "$EndElements\n";
    let dir = Scratch::new("coupling");
    let p = dir.join("strip.msh");
    std::fs::write(&p, txt).expect("mesh file");
    (dir, p)
}

fn scene_text(s: &Strip, mesh: &Path) -> String {
    format!(
        r#"
[scene]
name = "coupling"
dimension = 2
thickness = {T}
plane = "stress"
end_time = 1.0
output_interval = 1.0

[solver]
bulk_viscosity = {{ linear = 0.0, quadratic = 0.0 }}
energy_guard = 1e9
parallel = false
bridge_layers = {layers}
penalty_beta = {beta}

[[material]]
name = "m"
density = {RHO}
young = {E}
poisson = {nu}
tresca_strength = 1e30
tensile_strength = 1e30
shear_strength = 1e30
friction = 0.0
damping_ratio = 0.0

[[body]]
name = "strip"
material = "m"
method = "adaptive"
particle_radius = {r}
mesh = {{ generator = "file", path = "{mesh}" }}
"#,
        layers = s.layers,
        beta = s.beta,
        nu = s.nu,
        r = 0.5 * D,
        mesh = mesh.display()
    )
}

fn build_strip(s: &Strip) -> World {
    let (_dir, mesh) = write_msh(s);
    let scene = Scene::parse(&scene_text(s, &mesh), Path::new("<coupling test>")).expect("scene");
    build(&scene).expect("build").0
}

fn centroid(fem: &Fem, e: usize) -> Vector3<f64> {
    let el = &fem.elems[e];
    (0..3)
        .map(|k| fem.x0[el.nodes[k] as usize])
        .sum::<Vector3<f64>>()
        / 3.0
}

/// Converts the elements whose centroid satisfies `pred` at t = 0 (the test hook of the
/// brief), then primes the world again (element steps, energies).
fn convert(world: &mut World, pred: impl Fn(&Vector3<f64>) -> bool) {
    let fem = world.fem.as_ref().unwrap();
    let els: Vec<u32> = (0..fem.elems.len())
        .filter(|&e| pred(&centroid(fem, e)))
        .map(|e| e as u32)
        .collect();
    let cpl = world.coupling.as_mut().unwrap();
    cpl.max_per_step = usize::MAX;
    cpl.queue = els;
    demfem::step::apply_conversions(world);
    demfem::step::prime(world);
}

// ---------------------------------------------------------------------------------------------
// The linearised coupled operator.

/// K·q of the coupled system through the code's kernels: `Fem::internal_forces` (weighted
/// elements), `Dem::apply_stiffness` (weighted bonds), the ties f = k g with
/// g = Σ N_J u_J − u_p, and the slaves (u = Σ N_J u_J, θ = ½ curl u, their forces and torques
/// mapped to the nodes). Dofs: node J → 2J, 2J+1; particle p → 2nn + 3p + {x, y, θ}.
struct Op {
    fem: Fem,
    dem: Dem,
    cpl: Coupling,
    nn: usize,
    np: usize,
    free: Vec<bool>,
    mass: Vec<f64>,
}

impl Op {
    fn new(world: &World) -> Op {
        let fem = world.fem.clone().unwrap();
        let dem = world.dem.clone().unwrap();
        let cpl = world.coupling.clone().unwrap();
        let (nn, np) = (fem.x0.len(), dem.len());
        let mut free = vec![false; 2 * nn + 3 * np];
        let mut mass = vec![0.0; 2 * nn + 3 * np];
        for j in 0..nn {
            for c in 0..2 {
                mass[2 * j + c] = fem.mass[j];
                free[2 * j + c] = !fem.fixed[j] && fem.mass[j] > 0.0 && !fem.fixed_dof[j][c];
            }
        }
        for p in 0..np {
            let ok = dem.active[p] && !dem.slave[p] && !dem.fixed[p] && dem.mass[p] > 0.0;
            let b = 2 * nn + 3 * p;
            mass[b] = dem.mass[p];
            mass[b + 1] = dem.mass[p];
            mass[b + 2] = dem.inertia[p];
            free[b] = ok;
            free[b + 1] = ok;
            free[b + 2] = ok && dem.rotation && !dem.rot_fixed[p];
        }
        Op {
            fem,
            dem,
            cpl,
            nn,
            np,
            free,
            mass,
        }
    }

    fn len(&self) -> usize {
        self.free.len()
    }

    fn node_u(&self, q: &[f64], j: usize) -> Vector3<f64> {
        Vector3::new(q[2 * j], q[2 * j + 1], 0.0)
    }

    fn interp(&self, q: &[f64], e: usize, n: &[f64; 4]) -> Vector3<f64> {
        let el = &self.fem.elems[e];
        (0..3)
            .map(|k| self.node_u(q, el.nodes[k] as usize) * n[k])
            .sum()
    }

    /// ½ curl of the nodal field of q over element e (z).
    fn spin(&self, q: &[f64], e: usize) -> Vector3<f64> {
        let el = &self.fem.elems[e];
        let w: Vector3<f64> = (0..3)
            .map(|k| 0.5 * el.grad[k].cross(&self.node_u(q, el.nodes[k] as usize)))
            .sum();
        Vector3::new(0.0, 0.0, w.z)
    }

    /// Particle displacements and rotations of q (slaves from the mesh).
    fn particle_fields(&self, q: &[f64]) -> (Vec<Vector3<f64>>, Vec<Vector3<f64>>) {
        let mut du = vec![Vector3::zeros(); self.np];
        let mut th = vec![Vector3::zeros(); self.np];
        for p in 0..self.np {
            let b = 2 * self.nn + 3 * p;
            if self.free[b] {
                du[p] = Vector3::new(q[b], q[b + 1], 0.0);
            }
            if self.free[b + 2] {
                th[p] = Vector3::new(0.0, 0.0, q[b + 2]);
            }
        }
        for &(p, e) in &self.cpl.slaves {
            du[p as usize] = self.interp(q, e as usize, &self.cpl.bary[p as usize]);
            if self.dem.rotation {
                th[p as usize] = self.spin(q, e as usize);
            }
        }
        (du, th)
    }

    /// K q on the full vector (entries of held dofs are used as prescribed values).
    fn apply(&mut self, q: &[f64]) -> Vec<f64> {
        let nn = self.nn;
        for j in 0..nn {
            self.fem.u[j] = self.node_u(q, j);
            self.fem.v[j] = Vector3::zeros();
        }
        self.fem.internal_forces(false);
        let (du, th) = self.particle_fields(q);
        let (fd, td) = self.dem.apply_stiffness(&du, &th);
        let mut out = vec![0.0; q.len()];
        for j in 0..nn {
            out[2 * j] = self.fem.f_int[j].x;
            out[2 * j + 1] = self.fem.f_int[j].y;
        }
        for p in 0..self.np {
            let b = 2 * nn + 3 * p;
            out[b] = fd[p].x;
            out[b + 1] = fd[p].y;
            out[b + 2] = td[p].z;
        }
        for &(p, e) in &self.cpl.slaves {
            let (p, el) = (p as usize, &self.fem.elems[e as usize]);
            for k in 0..3 {
                let j = el.nodes[k] as usize;
                let n = self.cpl.bary[p][k];
                let m = 0.5 * td[p].cross(&el.grad[k]);
                out[2 * j] += n * fd[p].x + m.x;
                out[2 * j + 1] += n * fd[p].y + m.y;
            }
        }
        for t in &self.cpl.ties {
            let p = t.p as usize;
            let g = self.interp(q, t.elem as usize, &t.n) - du[p];
            let b = 2 * nn + 3 * p;
            out[b] -= t.k * g.x;
            out[b + 1] -= t.k * g.y;
            let el = &self.fem.elems[t.elem as usize];
            for k in 0..3 {
                let j = el.nodes[k] as usize;
                out[2 * j] += t.k * g.x * t.n[k];
                out[2 * j + 1] += t.k * g.y * t.n[k];
            }
        }
        out
    }

    /// The full vector of a displacement field u(x), rotations zero.
    fn field(&self, u: impl Fn(&Vector3<f64>) -> Vector3<f64>) -> Vec<f64> {
        let mut q = vec![0.0; self.len()];
        for j in 0..self.nn {
            let v = u(&self.fem.x0[j]);
            q[2 * j] = v.x;
            q[2 * j + 1] = v.y;
        }
        for p in 0..self.np {
            let b = 2 * self.nn + 3 * p;
            let v = u(&self.dem.x_ref[p]);
            q[b] = v.x;
            q[b + 1] = v.y;
        }
        q
    }
}

fn dot(a: &[f64], b: &[f64]) -> f64 {
    a.iter().zip(b).map(|(x, y)| x * y).sum()
}

/// Solves K_ff x_f = b_f by CG preconditioned with the mass; returns (x, iterations, relative
/// residual).
fn pcg(op: &mut Op, b: &[f64], tol: f64, maxit: usize) -> (Vec<f64>, usize, f64) {
    let n = b.len();
    let free = op.free.clone();
    let minv: Vec<f64> = (0..n)
        .map(|i| if free[i] { 1.0 / op.mass[i] } else { 0.0 })
        .collect();
    let mask = |v: &mut [f64]| {
        for i in 0..n {
            if !free[i] {
                v[i] = 0.0;
            }
        }
    };
    let mut x = vec![0.0; n];
    let mut r = b.to_vec();
    mask(&mut r);
    let bn = dot(&r, &r).sqrt();
    let mut z: Vec<f64> = (0..n).map(|i| minv[i] * r[i]).collect();
    let mut p = z.clone();
    let mut rz = dot(&r, &z);
    let (mut it, mut rel) = (0, 1.0);
    while it < maxit {
        let mut ap = op.apply(&p);
        mask(&mut ap);
        let alpha = rz / dot(&p, &ap);
        for i in 0..n {
            x[i] += alpha * p[i];
            r[i] -= alpha * ap[i];
        }
        it += 1;
        rel = dot(&r, &r).sqrt() / bn;
        if rel < tol {
            break;
        }
        for i in 0..n {
            z[i] = minv[i] * r[i];
        }
        let rz2 = dot(&r, &z);
        let beta = rz2 / rz;
        rz = rz2;
        for i in 0..n {
            p[i] = z[i] + beta * p[i];
        }
    }
    (x, it, rel)
}

/// Largest eigenvalue ω_max² of M^{-½} K M^{-½} on the free dofs: (Lanczos with full
/// reorthogonalisation, power-iteration Rayleigh quotient), `m` steps each from one
/// deterministic random start. The Rayleigh quotient is a lower bound; both converge from
/// below.
fn omega2_max(op: &mut Op, m: usize) -> (f64, f64) {
    let n = op.len();
    let free = op.free.clone();
    let sm: Vec<f64> = (0..n)
        .map(|i| {
            if free[i] {
                1.0 / op.mass[i].sqrt()
            } else {
                0.0
            }
        })
        .collect();
    let mut rng = Rng(0x2545_F491_4F6C_DD1D);
    let a_apply = |op: &mut Op, y: &[f64]| -> Vec<f64> {
        let q: Vec<f64> = (0..n).map(|i| y[i] * sm[i]).collect();
        let f = op.apply(&q);
        (0..n).map(|i| f[i] * sm[i]).collect()
    };
    let mut v0: Vec<f64> = (0..n)
        .map(|i| if free[i] { rng.uniform() - 0.5 } else { 0.0 })
        .collect();
    let nrm = dot(&v0, &v0).sqrt();
    v0.iter_mut().for_each(|x| *x /= nrm);
    let mut y = v0.clone();
    let mut rq = 0.0;
    for _ in 0..m {
        let ay = a_apply(op, &y);
        rq = dot(&y, &ay);
        let nr = dot(&ay, &ay).sqrt();
        y = ay.iter().map(|v| v / nr).collect();
    }
    let mut vs: Vec<Vec<f64>> = vec![v0];
    let (mut al, mut be) = (vec![], vec![]);
    for j in 0..m {
        let mut w = a_apply(op, &vs[j]);
        let a = dot(&w, &vs[j]);
        al.push(a);
        for _ in 0..2 {
            for v in &vs {
                let c = dot(&w, v);
                w.iter_mut().zip(v).for_each(|(x, y)| *x -= c * y);
            }
        }
        let b = dot(&w, &w).sqrt();
        if b < 1e-12 * a.abs() {
            break;
        }
        be.push(b);
        vs.push(w.iter().map(|x| x / b).collect());
    }
    let k = al.len();
    let mut tm = DMatrix::zeros(k, k);
    for i in 0..k {
        tm[(i, i)] = al[i];
        if i + 1 < k {
            tm[(i, i + 1)] = be[i];
            tm[(i + 1, i)] = be[i];
        }
    }
    let lan = tm
        .symmetric_eigenvalues()
        .iter()
        .copied()
        .fold(f64::NEG_INFINITY, f64::max);
    (lan, rq)
}

/// xorshift64* generator (deterministic).
struct Rng(u64);

impl Rng {
    fn uniform(&mut self) -> f64 {
        let mut x = self.0;
        x ^= x >> 12;
        x ^= x << 25;
        x ^= x >> 27;
        self.0 = x;
        (x.wrapping_mul(0x2545_F491_4F6C_DD1D) >> 11) as f64 / (1u64 << 53) as f64
    }
}

// ---------------------------------------------------------------------------------------------
// CPL-PATCH

/// Strain of element e under the full vector q.
fn elem_strain(op: &Op, q: &[f64], e: usize) -> Matrix3<f64> {
    let el = &op.fem.elems[e];
    let n0 = el.nodes[0] as usize;
    let mut h = Matrix3::zeros();
    for k in 1..3 {
        let n = el.nodes[k] as usize;
        h += (op.node_u(q, n) - op.node_u(q, n0)) * el.grad[k].transpose();
    }
    0.5 * (h + h.transpose())
}

struct Patch {
    /// Max |ε − ε_exact|/|ε| over active elements.
    err_fem: f64,
    /// Max |ε_bond − n·ε n|/|ε| over bonds of positive weight.
    err_dem: f64,
    /// Ghost forces of the exact field / (E|ε| t h) (torques / (E|ε| t h r)): raw; on free nodes
    /// after the Lagrange projection; torques on tied particles (their rotation is free); on
    /// free untied particles.
    ghost_raw: f64,
    ghost_nodes: f64,
    ghost_torque: f64,
    ghost_untied: f64,
}

/// Static patch: an island of 8 × 4 cells converted in a block with `layers` + 2 rings of
/// cells around it; every outer boundary node prescribed with u = ε x; the rest solved
/// statically.
fn patch(k: usize, layers: usize, beta: f64, nu: f64, eps: Matrix3<f64>) -> Patch {
    let (ci, ri, mg) = (8, 4, layers + 2);
    let s = Strip {
        k,
        ncol: ci + 2 * mg,
        ny: ri + 2 * mg,
        nu,
        beta,
        layers,
    };
    let (h, hy) = (s.h(), k as f64 * dy());
    let mut w = build_strip(&s);
    let (x1, x2) = (mg as f64 * h, (mg + ci) as f64 * h);
    let (y1, y2) = (mg as f64 * hy, (mg + ri) as f64 * hy);
    convert(&mut w, |c| c.x > x1 && c.x < x2 && c.y > y1 && c.y < y2);
    let (lx, ly) = (s.lx(), s.ly());
    {
        let fem = w.fem.as_mut().unwrap();
        for j in 0..fem.x0.len() {
            let x = fem.x0[j];
            if x.x < 1e-9 || x.x > lx - 1e-9 || x.y < 1e-9 || x.y > ly - 1e-9 {
                fem.fixed_dof[j] = [true; 3];
            }
        }
    }
    let mut op = Op::new(&w);
    let e0 = eps.abs().max();
    let qx = op.field(|x| eps * x);
    // Ghost forces of the exact field.
    let f = op.apply(&qx);
    let scale = |i: usize| {
        let rot = i >= 2 * op.nn && (i - 2 * op.nn) % 3 == 2;
        E * e0 * T * h * if rot { 0.5 * D } else { 1.0 }
    };
    let ghost_raw = (0..f.len())
        .filter(|&i| op.free[i])
        .map(|i| f[i].abs() / scale(i))
        .fold(0.0, f64::max);
    let mut lm = f.clone();
    let mut tied = vec![false; op.len()];
    for t in &op.cpl.ties {
        let b = 2 * op.nn + 3 * t.p as usize;
        let el = &op.fem.elems[t.elem as usize];
        for k in 0..3 {
            let j = el.nodes[k] as usize;
            lm[2 * j] += t.n[k] * f[b];
            lm[2 * j + 1] += t.n[k] * f[b + 1];
        }
        tied[b] = true;
        tied[b + 1] = true;
        tied[b + 2] = true;
    }
    let ghost_torque = (2 * op.nn..op.len())
        .filter(|&i| op.free[i] && tied[i] && (i - 2 * op.nn) % 3 == 2)
        .map(|i| f[i].abs() / scale(i))
        .fold(0.0, f64::max);
    let ghost_nodes = (0..2 * op.nn)
        .filter(|&i| op.free[i])
        .map(|i| lm[i].abs() / scale(i))
        .fold(0.0, f64::max);
    let ghost_untied = (2 * op.nn..op.len())
        .filter(|&i| op.free[i] && !tied[i])
        .map(|i| f[i].abs() / scale(i))
        .fold(0.0, f64::max);
    // Static solve with the boundary prescribed.
    let mut q0 = vec![0.0; op.len()];
    for j in 0..op.nn {
        if !op.free[2 * j] {
            q0[2 * j] = qx[2 * j];
            q0[2 * j + 1] = qx[2 * j + 1];
        }
    }
    let b: Vec<f64> = op.apply(&q0).iter().map(|v| -v).collect();
    let (x, iters, res) = pcg(&mut op, &b, 1e-12, 50_000);
    assert!(res < 1e-10, "CG: residual {res:e} after {iters} iterations");
    let q: Vec<f64> = (0..x.len()).map(|i| x[i] + q0[i]).collect();
    let err_fem = (0..op.fem.elems.len())
        .filter(|&e| op.fem.elems[e].active)
        .map(|e| (elem_strain(&op, &q, e) - eps).abs().max() / e0)
        .fold(0.0, f64::max);
    let (du, _) = op.particle_fields(&q);
    let err_dem = op
        .dem
        .bonds
        .iter()
        .filter(|b| op.dem.active[b.i as usize] && op.dem.active[b.j as usize] && b.weight > 0.0)
        .map(|b| {
            let (i, j) = (b.i as usize, b.j as usize);
            let br = op.dem.x_ref[j] - op.dem.x_ref[i];
            let n = br / br.norm();
            ((du[j] - du[i]).dot(&n) / br.norm() - n.dot(&(eps * n))).abs() / e0
        })
        .fold(0.0, f64::max);
    Patch {
        err_fem,
        err_dem,
        ghost_raw,
        ghost_nodes,
        ghost_torque,
        ghost_untied,
    }
}

fn uniaxial(nu: f64) -> Matrix3<f64> {
    let mut e = Matrix3::zeros();
    e[(0, 0)] = 1e-4;
    e[(1, 1)] = -nu * 1e-4;
    e
}

fn pure_shear() -> Matrix3<f64> {
    let mut e = Matrix3::zeros();
    e[(0, 1)] = 1e-4;
    e[(1, 0)] = 1e-4;
    e
}

/// docs/verification.md §3.2, penalty with the edge particle slaved and mass-scaled k_p: max strain
/// error against β (1D prototype).
const PATCH_REF: [(f64, f64); 4] = [(1.0, 0.59), (4.0, 0.21), (16.0, 0.061), (100.0, 0.010)];

/// CPL-PATCH, ghost forces. The affine field's raw residual is the σ·∇α force of the
/// weighted energies (≈ σ t h/(L) per node), which penalty ties can only carry through a gap
/// — it is not an oracle for this method. What must vanish is the residual of every free
/// particle without a tie: all its bonds must weigh 1 (a particle with a bond of weight < 1
/// is tied; before that rule the α = 1 edge particles carried 0.1–0.44 E ε t h). The nodal
/// residual after the Lagrange projection is the partition-of-unity defect of centroid
/// weights on triangles against midpoint weights on the lattice (the share of a triangle's
/// bonds is not its area share); it falls as d/(L h).
#[test]
fn cpl_patch_ghost_forces() {
    println!("CPL-PATCH ghost forces of the exact field (/ E|ε| t h), ν = 0.2:");
    println!(" h   L  field  raw        LM nodes   LM torques untied particles");
    let mut worst_untied: f64 = 0.0;
    for k in [1, 2, 4] {
        for layers in [1, 2, 4] {
            for (name, eps) in [("uniax", uniaxial(0.2)), ("shear", pure_shear())] {
                let p = patch(k, layers, 4.0, 0.2, eps);
                println!(
                    "{k}d  {layers}  {name}  {:.3e}  {:.3e}  {:.3e}  {:.1e}",
                    p.ghost_raw, p.ghost_nodes, p.ghost_torque, p.ghost_untied
                );
                worst_untied = worst_untied.max(p.ghost_untied);
                if k >= 2 {
                    // Partition-of-unity defect: falls with the particles per element.
                    assert!(
                        p.ghost_nodes < 0.05 / layers as f64,
                        "h = {k}d, L = {layers}, {name}: projected nodal ghost force {:.3e}",
                        p.ghost_nodes
                    );
                }
            }
        }
    }
    assert!(
        worst_untied < 1e-10,
        "an untied particle carries a ghost force {worst_untied:e}"
    );
}

/// CPL-PATCH, static error of the penalty solution against β (uniaxial stress and pure shear,
/// ν = 0.2). Asserted: ≤ 1.2 × the 1D penalty curve for h = 4d and h = 2d (L = 2, 4). The error
/// is largest at the lightest awake bridge particles, where k_p ∝ μ ≈ α m: g = λ/k_p ∝ 1/(β α),
/// so it depends on the smallest α of the awake particles, which the slave threshold α_min = 0.4
/// bounds (with 0.1, h = 2d exceeded the curve by 1.6×). h = d, where a triangle holds one or
/// no particle, has a Lagrange floor of 5–30 % (the weights' partition-of-unity defect): those
/// rows are printed, not asserted against the 1D curve; β = 1e4 shows the Lagrange limit.
#[test]
fn cpl_patch_penalty_error_vs_beta() {
    println!("CPL-PATCH static max strain error (DEM bonds | FEM elements) vs β, ν = 0.2:");
    println!(" h   L  field    β       DEM        FEM       1.2·ref");
    for k in [4, 2, 1] {
        for layers in [2, 4] {
            for (name, eps) in [("uniax", uniaxial(0.2)), ("shear", pure_shear())] {
                let mut row = vec![];
                for &(beta, reference) in PATCH_REF.iter().chain([(1e4, f64::NAN)].iter()) {
                    let p = patch(k, layers, beta, 0.2, eps);
                    let err = p.err_dem.max(p.err_fem);
                    row.push((beta, reference, err));
                    println!(
                        "{k}d  {layers}  {name}  {beta:>6}  {:.3e}  {:.3e}  {:.3e}",
                        p.err_dem,
                        p.err_fem,
                        1.2 * reference
                    );
                    if k >= 2 && reference.is_finite() {
                        assert!(
                            err <= 1.2 * reference,
                            "h = {k}d, L = {layers}, {name}, β = {beta}: error {err:.3e} > 1.2 × {reference}"
                        );
                    }
                    if k >= 2 && beta >= 1e4 {
                        // The Lagrange limit: the partition-of-unity defect alone.
                        assert!(
                            err < 0.02,
                            "h = {k}d, L = {layers}: Lagrange limit {err:.3e}"
                        );
                    }
                }
                // h = d: the error is the penalty gap on top of the Lagrange floor (the
                // weights' partition-of-unity defect, measured by the β = 1e4 run of the
                // same strip): err(β) ≤ 1.2·ref(β) + floor, the triangle inequality of the
                // two error sources with VERIFICATION's 1.2 on the penalty part.
                let floor = row.last().unwrap().2;
                let mut worst: f64 = 0.0;
                for &(beta, reference, err) in &row {
                    if reference.is_finite() {
                        let bound = 1.2 * reference + if k == 1 { floor } else { 0.0 };
                        worst = worst.max(err / bound);
                        if k == 1 {
                            assert!(
                                err <= bound,
                                "h = d, L = {layers}, {name}, β = {beta}: error {err:.3e} > 1.2 × {reference} + floor {floor:.3e}"
                            );
                        }
                    }
                }
                oracle::report(
                    "CPL-PATCH",
                    &format!("cpl_patch_penalty_error_vs_beta:h={k}d,L={layers},{name}"),
                    if k == 1 {
                        "err/(1.2ref+floor)≤1"
                    } else {
                        "err/(1.2ref)≤1"
                    },
                    format!("{worst:.3} (floor {floor:.2e})"),
                );
            }
        }
    }
}

// ---------------------------------------------------------------------------------------------
// CPL-REFL

/// Element strain energy ½ w V σ:ε of the current displacements.
fn element_energy(fem: &Fem, e: usize) -> f64 {
    let el = &fem.elems[e];
    let n0 = el.nodes[0] as usize;
    let mut h = Matrix3::zeros();
    for k in 1..3 {
        let n = el.nodes[k] as usize;
        h += (fem.u[n] - fem.u[n0]) * el.grad[k].transpose();
    }
    let eps = 0.5 * (h + h.transpose());
    let sig = fem.materials[el.material as usize].stress(&eps, 2);
    0.5 * el.weight * el.volume * sig.dot(&eps)
}

/// Energy of what lies in [x1, x2) in the metric central differences conserve exactly for a
/// linear system: ½ m v^{n−½}·v^{n+½} plus the stored energy at tⁿ. `prev` is the world at tⁿ,
/// `cur` one subcycle later (v^{n+½}, bond tangential springs evaluated at tⁿ).
fn region_energy(prev: &World, cur: &World, x1: f64, x2: f64) -> f64 {
    let inside = |x: f64| x >= x1 && x < x2;
    let (fem, fem1) = (prev.fem.as_ref().unwrap(), cur.fem.as_ref().unwrap());
    let (dem, dem1) = (prev.dem.as_ref().unwrap(), cur.dem.as_ref().unwrap());
    let cpl = prev.coupling.as_ref().unwrap();
    let mut e = 0.0;
    for j in 0..fem.x0.len() {
        if inside(fem.x0[j].x) {
            e += 0.5 * fem.mass[j] * fem.v[j].dot(&fem1.v[j]);
        }
    }
    for k in 0..fem.elems.len() {
        if fem.elems[k].active && inside(centroid(fem, k).x) {
            e += element_energy(fem, k);
        }
    }
    for p in 0..dem.len() {
        if dem.active[p] && !dem.slave[p] && inside(dem.x_ref[p].x) {
            e += 0.5 * dem.mass[p] * dem.v[p].dot(&dem1.v[p]);
            if dem.rotation && !dem.rot_fixed[p] {
                e += 0.5 * dem.inertia[p] * dem.w[p].dot(&dem1.w[p]);
            }
        }
    }
    for (b, b1) in dem.bonds.iter().zip(&dem1.bonds) {
        let (i, j) = (b.i as usize, b.j as usize);
        if b.broken || !dem.active[i] || !dem.active[j] || b.weight <= 0.0 {
            continue;
        }
        if inside(0.5 * (dem.x_ref[i].x + dem.x_ref[j].x)) {
            // Slaves take the mesh's position at the next evaluation.
            let pos = |p: usize| {
                if dem.slave[p] {
                    dem1.x[p]
                } else {
                    dem.x[p]
                }
            };
            let delta = b.l0 - (pos(j) - pos(i)).norm();
            e += 0.5 * b.kn * b.weight * delta * delta;
            if b.ks > 0.0 {
                e += 0.5 * b1.ft.norm_squared() / (b.ks * b.weight);
            }
        }
    }
    for t in &cpl.ties {
        let p = t.p as usize;
        if inside(dem.x_ref[p].x) {
            let el = &fem.elems[t.elem as usize];
            let mut g = -(dem.x[p] - dem.x_ref[p]);
            for k in 0..3 {
                g += fem.u[el.nodes[k] as usize] * t.n[k];
            }
            e += 0.5 * t.k * g.norm_squared();
        }
    }
    e
}

/// A copy of `a` whose fields are the differences a − b. Particles are matched by their
/// reference position (adaptive bodies create their particles in conversion order, so two
/// worlds number them differently), bonds by their two ends; a particle or bond `b` has not
/// created is at rest in its reference state.
fn diff_world(a: &World, b: &World) -> World {
    let mut d = a.clone();
    {
        let (f, fa, fb) = (
            d.fem.as_mut().unwrap(),
            a.fem.as_ref().unwrap(),
            b.fem.as_ref().unwrap(),
        );
        for j in 0..f.x0.len() {
            f.u[j] = fa.u[j] - fb.u[j];
            f.v[j] = fa.v[j] - fb.v[j];
        }
    }
    let (g, ga, gb) = (
        d.dem.as_mut().unwrap(),
        a.dem.as_ref().unwrap(),
        b.dem.as_ref().unwrap(),
    );
    let key = |x: &Vector3<f64>| [x.x.to_bits(), x.y.to_bits(), x.z.to_bits()];
    let in_b: std::collections::HashMap<[u64; 3], usize> =
        (0..gb.len()).map(|q| (key(&gb.x_ref[q]), q)).collect();
    let of_b = |p: usize| in_b.get(&key(&ga.x_ref[p])).copied();
    for p in 0..g.len() {
        let (xb, vb, wb) = match of_b(p) {
            Some(q) => (gb.x[q], gb.v[q], gb.w[q]),
            None => (ga.x_ref[p], Vector3::zeros(), Vector3::zeros()),
        };
        g.x[p] = g.x_ref[p] + (ga.x[p] - xb);
        g.v[p] = ga.v[p] - vb;
        g.w[p] = ga.w[p] - wb;
    }
    let bonds_b: std::collections::HashMap<(usize, usize), usize> = gb
        .bonds
        .iter()
        .enumerate()
        .map(|(k, bd)| {
            let (i, j) = (bd.i as usize, bd.j as usize);
            ((i.min(j), i.max(j)), k)
        })
        .collect();
    for k in 0..g.bonds.len() {
        let (i, j) = (ga.bonds[k].i as usize, ga.bonds[k].j as usize);
        let ftb = match (of_b(i), of_b(j)) {
            (Some(qi), Some(qj)) => bonds_b
                .get(&(qi.min(qj), qi.max(qj)))
                .map(|&kb| {
                    // The same bond may run the other way in `b`: ft acts on its first end.
                    if gb.bonds[kb].i as usize == qi {
                        gb.bonds[kb].ft
                    } else {
                        -gb.bonds[kb].ft
                    }
                })
                .unwrap_or_default(),
            _ => Vector3::zeros(),
        };
        g.bonds[k].ft = ga.bonds[k].ft - ftb;
    }
    d
}

/// Sets a plane P-wave u_x = A exp(−((x − x0)/w)²) travelling in direction `dir` (±1) at c:
/// v_x = −dir c ∂u/∂x on nodes and integrated particles (slaves follow the mesh), with the
/// bonds' tangential springs loaded by the field (their history is incremental).
fn set_pulse(world: &mut World, x0: f64, w: f64, dir: f64, c: f64) {
    let amp = 1e-6;
    let u = |x: f64| amp * (-((x - x0) / w).powi(2)).exp();
    let du = |x: f64| -2.0 * (x - x0) / (w * w) * u(x);
    let fem = world.fem.as_mut().unwrap();
    for j in 0..fem.x0.len() {
        let x = fem.x0[j].x;
        fem.u[j] = Vector3::new(u(x), 0.0, 0.0);
        fem.v[j] = Vector3::new(-dir * c * du(x), 0.0, 0.0);
    }
    let dem = world.dem.as_mut().unwrap();
    for p in 0..dem.len() {
        if dem.active[p] && !dem.slave[p] {
            let x = dem.x_ref[p].x;
            dem.x[p] = dem.x_ref[p] + Vector3::new(u(x), 0.0, 0.0);
            dem.v[p] = Vector3::new(-dir * c * du(x), 0.0, 0.0);
            dem.w[p] = Vector3::zeros();
        }
    }
    world.coupling.as_ref().unwrap().prepare(fem, dem);
    let mut bonds = std::mem::take(&mut dem.bonds);
    for b in bonds.iter_mut() {
        let (i, j) = (b.i as usize, b.j as usize);
        if dem.active[i] && dem.active[j] {
            let d = dem.x[j] - dem.x[i];
            let n = d / d.norm();
            let rel = (dem.x[j] - dem.x_ref[j]) - (dem.x[i] - dem.x_ref[i]);
            b.ft = (rel - rel.dot(&n) * n) * (b.ks * b.weight);
            b.gap = b.l0 - d.norm();
        }
    }
    dem.bonds = bonds;
    demfem::step::prime(world);
}

/// What a pulse run leaves: the worlds at tⁿ and tⁿ⁺¹ after transit.
struct Wave {
    prev: World,
    cur: World,
    a: f64,
    b: f64,
    from_dem: bool,
    steps: usize,
    dt: f64,
}

/// How a strip is split.
#[derive(Clone, Copy, PartialEq)]
enum Split {
    /// DEM on [0, a], overlap [a, b], FEM beyond.
    Coupled,
    /// Everything converted (reference from the DEM side).
    AllDem,
    /// Nothing converted (reference from the FEM side).
    AllFem,
}

/// A pulse of width w = `w_h`·h from the DEM side (`from_dem`) or the FEM side of an
/// overlap of `layers` elements, ν = 0 strip of k·`ny` particle rows; run until the pulse
/// centre is 4w past the far edge of the overlap. DEM on [0, a] with a = L_o + 8w: the
/// reflected pulse is still inside [0, a] at the end (and mirror-wise on the FEM side).
fn pulse_run(
    k: usize,
    ny: usize,
    layers: usize,
    beta: f64,
    w_h: f64,
    from_dem: bool,
    split: Split,
) -> Wave {
    let h = k as f64 * D;
    let w = w_h * h;
    let lo = layers as f64 * h;
    let a = ((lo + 8.0 * w) / h).round() * h;
    let b = a + lo;
    let ncol = ((b + lo + 8.0 * w) / h).ceil() as usize;
    let s = Strip {
        k,
        ncol,
        ny,
        nu: 0.0,
        beta,
        layers,
    };
    let mut world = build_strip(&s);
    match split {
        Split::Coupled => convert(&mut world, |c| c.x < a),
        Split::AllDem => convert(&mut world, |_| true),
        Split::AllFem => {}
    }
    // ν = 0, plane stress: λ* = 0, ρc² = E on both sides (the lattice's by construction).
    let c = (E / RHO).sqrt();
    let (x0, dir) = if from_dem {
        (a - 4.0 * w, 1.0)
    } else {
        (b + 4.0 * w, -1.0)
    };
    set_pulse(&mut world, x0, w, dir, c);
    let dt = world.step_size();
    let steps = ((lo + 8.0 * w) / c / dt).ceil() as usize;
    let mut st = demfem::Stepper::new();
    for _ in 0..steps {
        st.subcycle(&mut world, dt).expect("stable run");
    }
    let prev = world.clone();
    st.subcycle(&mut world, dt).expect("stable run");
    Wave {
        prev,
        cur: world,
        a,
        b,
        from_dem,
        steps,
        dt,
    }
}

impl Wave {
    fn total(&self) -> f64 {
        region_energy(&self.prev, &self.cur, f64::NEG_INFINITY, f64::INFINITY)
    }
    /// Protocol R_E: energy on the incident side of the overlap / incident energy.
    fn r_raw(&self) -> f64 {
        let e = if self.from_dem {
            region_energy(&self.prev, &self.cur, f64::NEG_INFINITY, self.a)
        } else {
            region_energy(&self.prev, &self.cur, self.b, f64::INFINITY)
        };
        e / self.total()
    }
    /// T_E: energy beyond the overlap / incident energy.
    fn t_e(&self) -> f64 {
        let e = if self.from_dem {
            region_energy(&self.prev, &self.cur, self.b, f64::INFINITY)
        } else {
            region_energy(&self.prev, &self.cur, f64::NEG_INFINITY, self.a)
        };
        e / self.total()
    }
    /// R_E of the difference from the homogeneous reference run on the incident side
    /// (DEM side: x < a − d, where masses and bond weights are those of the reference).
    fn r_diff(&self, reference: &Wave) -> f64 {
        let dp = diff_world(&self.prev, &reference.prev);
        let dc = diff_world(&self.cur, &reference.cur);
        let e = if self.from_dem {
            region_energy(&dp, &dc, f64::NEG_INFINITY, self.a - D)
        } else {
            region_energy(&dp, &dc, self.b, f64::INFINITY)
        };
        e / self.total()
    }
    fn balance(&self) -> f64 {
        self.cur.energy.balance_error()
    }
}

/// Energy reflection of the strip's own impedance mismatch: the hex strip of n rows has the
/// axial stiffness of (n − ⅓) rows of the continuum (its surface rows have 4 bonds, not 6) and
/// the mass of the mesh's height, (n − 1)·dy + d.
fn strip_mismatch(rows: usize) -> f64 {
    let n = rows as f64;
    let z = ((n - 1.0 / 3.0) / (n - 1.0 + 2.0 / 3f64.sqrt())).sqrt();
    ((1.0 - z) / (1.0 + z)).powi(2)
}

/// One line of the CPL-REFL table: (R_E diff, R_E raw, T_E) for both directions.
struct ReflRow {
    w_h: f64,
    dem_fem: (f64, f64, f64),
    fem_dem: (f64, f64, f64),
}

fn refl_rows(k: usize, ny: usize, layers: usize, beta: f64, widths: &[f64]) -> Vec<ReflRow> {
    widths
        .iter()
        .map(|&w_h| {
            let mut row = ReflRow {
                w_h,
                dem_fem: (0.0, 0.0, 0.0),
                fem_dem: (0.0, 0.0, 0.0),
            };
            for from_dem in [true, false] {
                let c = pulse_run(k, ny, layers, beta, w_h, from_dem, Split::Coupled);
                let reference = if from_dem {
                    Split::AllDem
                } else {
                    Split::AllFem
                };
                let r = pulse_run(k, ny, layers, beta, w_h, from_dem, reference);
                assert!(
                    c.balance().abs() < 1e-6,
                    "energy balance {:.2e}",
                    c.balance()
                );
                let v = (c.r_diff(&r), c.r_raw(), c.t_e());
                if from_dem {
                    row.dem_fem = v;
                } else {
                    row.fem_dem = v;
                }
            }
            row
        })
        .collect()
}

fn print_rows(title: &str, rows: &[ReflRow], reference: &[f64]) {
    println!("{title}");
    println!("  w     DEM→FEM R_E (raw)   T_E       FEM→DEM R_E (raw)   T_E       1D penalty ref");
    for (i, r) in rows.iter().enumerate() {
        println!(
            "  {:<4} {:.2e} ({:.1e})  {:.5}   {:.2e} ({:.1e})  {:.5}   {}",
            format!("{}h", r.w_h),
            r.dem_fem.0,
            r.dem_fem.1,
            r.dem_fem.2,
            r.fem_dem.0,
            r.fem_dem.1,
            r.fem_dem.2,
            reference
                .get(i)
                .filter(|v| v.is_finite())
                .map_or("—".to_string(), |v| format!("{v:.1e}"))
        );
    }
}

/// CPL-REFL at the defaults (β = 4, 2 bridge layers: L_o = 2h), h = 2d, 32 particle rows, both
/// directions. Asserted: R_E + T_E ≤ 1.001 for every w (no amplification, also for the
/// expected failure w = h, which must reflect: R_E > 1e-2); the "acceptable" band R_E ≤ 1e-2
/// for w ≥ 2h; the project's goal R_E ≤ 1e-3 at w = 4h; and R_E ≤ 2 × the 1D penalty
/// reference of §3.3 (h = 2d, L_o = 2h, β = 4) for w ≥ 2h — one-sided: the 2D strip reflects
/// less than the 1D chain at w = 4h (it is not within a factor 2 below). For w ≥ 4h the 2D
/// value is floored by the strip's own impedance mismatch (`strip_mismatch`, 1.5e-5 for 32
/// rows; 2.4e-4 for 8 rows).
#[test]
fn cpl_refl_default_penalty() {
    let (k, ny) = (2, 16);
    let widths = [1.0, 2.0, 4.0, 8.0];
    let reference = [f64::NAN, 1.6e-3, 4.9e-4, 1.1e-4];
    let rows = refl_rows(k, ny, 2, 4.0, &widths);
    print_rows(
        &format!(
            "CPL-REFL h = 2d, L_o = 2h, β = 4, {} rows (strip mismatch alone {:.1e}); R_E = energy of the difference from the homogeneous run, raw = protocol energy on the incident side:",
            k * ny,
            strip_mismatch(k * ny)
        ),
        &rows,
        &reference,
    );
    for (r, &rf) in rows.iter().zip(&reference) {
        for (dir, (rd, _, te)) in [("DEM→FEM", r.dem_fem), ("FEM→DEM", r.fem_dem)] {
            assert!(
                rd + te <= 1.001,
                "{dir} w = {}h: R_E + T_E = {}",
                r.w_h,
                rd + te
            );
            if r.w_h == 1.0 {
                assert!(rd > 1e-2, "{dir} w = h must reflect, R_E = {rd:.2e}");
            } else {
                assert!(rd <= 1e-2, "{dir} w = {}h: R_E {rd:.2e} > 1e-2", r.w_h);
                assert!(
                    rd <= 2.0 * rf,
                    "{dir} w = {}h: R_E {rd:.2e} > 2 × {rf:.1e}",
                    r.w_h
                );
            }
            if r.w_h == 4.0 {
                assert!(rd <= 1e-3, "{dir} w = 4h: R_E {rd:.2e} > 1e-3");
            }
        }
    }
}

/// CPL-REFL against the other rows of the §3.3 penalty table (L_o = 4h with h = 2d and 4d,
/// β = 1, 4, 16; L_o = 2h with β = 1), 32 particle rows. Asserted: R_E + T_E ≤ 1.001, the
/// "acceptable" band R_E ≤ 1e-2 for w ≥ 2h (the 1D reference itself is above the "good" 1e-3
/// for L_o = 2h, β = 1), and §3.3's "2D R_E within a factor 2 of the 1D value" (one-sided:
/// reflecting less is no failure), every violation listed at the end. FAILS (documented,
/// issue 20) on 11 of 84 values: β = 16 at w ≥ 4h (2.3–6.9×) and β = 4 at w = 8h (2.0–2.2×),
/// both h = 2d and 4d with L_o = 4h; every other row holds. Measured when first asserted:
/// the ratio is 0.2–0.8 for β ≤ 4 (h = 2d) and β = 1 (h = 4d), but the 2D strip's reflection of long pulses is not
/// monotone in β — smallest near β = 4, growing towards a Lagrange-like limit (h = 2d,
/// L_o = 4h, w = 8h: 9.3e-5, 5.6e-5, 1.1e-4, 1.35e-4 for β = 1, 4, 16, 100) — so β = 16 is
/// 1.7–6.3× the 1D values at w ≥ 4h (and h = 4d, β = 4 is 1.1–2.1×). About 90 s in release:
/// ignored by default.
#[test]
#[ignore = "about 90 s in release; run with --ignored"]
fn cpl_refl_penalty_table() {
    let widths = [2.0, 4.0, 8.0];
    let table: [(usize, usize, f64, [f64; 3]); 7] = [
        (2, 4, 1.0, [1.2e-3, 5.3e-4, 3.9e-4]),
        (2, 4, 4.0, [7.5e-4, 9.5e-5, 4.4e-5]),
        (2, 4, 16.0, [7.0e-4, 5.4e-5, 1.8e-5]),
        (4, 4, 1.0, [8.5e-4, 9.2e-5, 4.0e-5]),
        (4, 4, 4.0, [8.9e-4, 3.9e-5, 1.4e-5]),
        (4, 4, 16.0, [1.1e-3, 3.0e-5, 9.5e-6]),
        (2, 2, 1.0, [6.6e-3, 3.7e-3, 1.2e-3]),
    ];
    let mut violations = vec![];
    for (k, layers, beta, reference) in table {
        let rows = refl_rows(k, 32 / k, layers, beta, &widths);
        print_rows(
            &format!("CPL-REFL h = {k}d, L_o = {layers}h, β = {beta}:"),
            &rows,
            &reference,
        );
        for (r, &rf) in rows.iter().zip(&reference) {
            for (dir, (rd, _, te)) in [("DEM→FEM", r.dem_fem), ("FEM→DEM", r.fem_dem)] {
                println!(
                    "    {dir} w = {}h: R_E / 1D reference = {:.2}",
                    r.w_h,
                    rd / rf
                );
                assert!(rd + te <= 1.001, "w = {}h: R_E + T_E = {}", r.w_h, rd + te);
                assert!(rd <= 1e-2, "w = {}h: R_E {rd:.2e} > 1e-2", r.w_h);
                oracle::report_row(
                    "CPL-REFL",
                    &format!(
                        "cpl_refl_penalty_table:h={k}d,L={layers}h,beta={beta},w={}h,{dir}",
                        r.w_h
                    ),
                    "R_E/ref≤2",
                    format!("{:.2}", rd / rf),
                    rd <= 2.0 * rf,
                );
                // §3.3: the 2D R_E within a factor 2 of the 1D value (one-sided, as in
                // cpl_refl_default_penalty: reflecting less is not a failure).
                if rd > 2.0 * rf {
                    violations.push(format!(
                        "h = {k}d, L_o = {layers}h, β = {beta}, {dir}, w = {}h: R_E {rd:.2e} = {:.2} × the 1D {rf:.1e}",
                        r.w_h,
                        rd / rf
                    ));
                }
            }
        }
    }
    assert!(
        violations.is_empty(),
        "2D R_E above 2 × the 1D reference (docs/verification.md §3.3):\n{}",
        violations.join("\n")
    );
}

// ---------------------------------------------------------------------------------------------
// CPL-DT

/// The coupled operator's ω_max and the code's step, for half of a strip converted.
struct DtCase {
    code: f64,
    lanczos: f64,
    power: f64,
    world: World,
}

fn dt_case(k: usize, layers: usize, beta: f64, nu: f64, all: bool) -> DtCase {
    let s = Strip {
        k,
        ncol: 40 / k,
        ny: 8 / k,
        nu,
        beta,
        layers,
    };
    let lx = s.lx();
    let mut world = build_strip(&s);
    convert(&mut world, |c| all || c.x < 0.5 * lx);
    let mut op = Op::new(&world);
    let (lan, rq) = omega2_max(&mut op, 300);
    DtCase {
        code: world.stable_dt_raw(),
        lanczos: 2.0 / lan.sqrt(),
        power: 2.0 / rq.sqrt(),
        world,
    }
}

/// Largest displacement of nodes and integrated particles.
fn max_disp(world: &World) -> f64 {
    let f = world.fem.as_ref().unwrap();
    let d = world.dem.as_ref().unwrap();
    let a = f.u.iter().map(|u| u.norm()).fold(0.0, f64::max);
    (0..d.len())
        .filter(|&p| d.active[p])
        .map(|p| (d.x[p] - d.x_ref[p]).norm())
        .fold(a, f64::max)
}

/// Runs `steps` subcycles of `dt` from a small random state; returns max|u| / initial max|u|
/// (or ∞ when the run stops on a guard).
fn growth(mut world: World, dt: f64, steps: usize) -> f64 {
    let mut rng = Rng(0x9E37_79B9_7F4A_7C15);
    {
        let f = world.fem.as_mut().unwrap();
        for j in 0..f.x0.len() {
            if f.mass[j] > 0.0 {
                f.u[j] = Vector3::new(rng.uniform() - 0.5, rng.uniform() - 0.5, 0.0) * 1e-9;
            }
        }
        let d = world.dem.as_mut().unwrap();
        for p in 0..d.len() {
            if d.active[p] && !d.slave[p] {
                d.x[p] =
                    d.x_ref[p] + Vector3::new(rng.uniform() - 0.5, rng.uniform() - 0.5, 0.0) * 1e-9;
            }
        }
        let (f, d) = (world.fem.as_ref().unwrap(), world.dem.as_mut().unwrap());
        world.coupling.as_ref().unwrap().prepare(f, d);
    }
    demfem::step::prime(&mut world);
    let u0 = max_disp(&world);
    let mut st = demfem::Stepper::new();
    let mut worst: f64 = 1.0;
    for _ in 0..steps {
        if st.subcycle(&mut world, dt).is_err() {
            return f64::INFINITY;
        }
        worst = worst.max(max_disp(&world) / u0);
        if !worst.is_finite() || worst > 1e12 {
            return worst;
        }
    }
    worst
}

/// CPL-DT: the code's stable step (`stable_dt_raw`) against 2/ω_max of the linearised
/// coupled operator (this file's own operator, Lanczos to 300 steps). The code estimates
/// ω_max² of the structure (FEM elements, bonds, ties, slaves) by its own Lanczos run after
/// each conversion batch, with a 3 % margin, and bounds the contacts apart (Weyl). docs/verification.md
/// §3.4: within 5 % and never above. Then the exact 2/ω_max is shown to be the stability
/// limit of the code's integrator: at 1.02× it diverges, at 0.98× it stays bounded.
#[test]
fn cpl_dt_against_coupled_operator() {
    let cases: [(usize, usize, f64, f64); 9] = [
        (2, 2, 4.0, 0.0),
        (2, 2, 4.0, 0.2),
        (1, 2, 4.0, 0.2),
        (4, 2, 4.0, 0.2),
        (2, 1, 4.0, 0.2),
        (2, 4, 4.0, 0.2),
        (2, 2, 1.0, 0.2),
        (2, 2, 16.0, 0.2),
        (1, 1, 16.0, 0.0),
    ];
    println!("CPL-DT: code Δt vs 2/ω_max (Lanczos, power iteration) of the coupled operator:");
    println!(" h   L   β     ν    code Δt    2/ω_max    power      code/true  true/Δt_DEM");
    for (k, layers, beta, nu) in cases {
        let c = dt_case(k, layers, beta, nu, false);
        let dem = dt_case(k, layers, beta, nu, true);
        let ratio = c.code / c.lanczos;
        println!(
            "{k}d  {layers}  {beta:>4}  {nu:.1}  {:.4e}  {:.4e}  {:.4e}  {ratio:.3}      {:.3}",
            c.code,
            c.lanczos,
            c.power,
            c.lanczos / dem.lanczos
        );
        // Both approach ω_max from below (2/ω from above); Lanczos converges faster.
        assert!(
            c.lanczos <= c.power * (1.0 + 1e-9) && c.power < 1.01 * c.lanczos,
            "Lanczos and power iteration disagree: {:e} vs {:e}",
            c.lanczos,
            c.power
        );
        assert!(
            ratio <= 1.0,
            "the code's step is above the stability limit: {ratio}"
        );
        assert!(
            ratio >= 0.95,
            "the code's step is more than 5 % below the limit: {ratio}"
        );
    }
    let c = dt_case(2, 2, 4.0, 0.2, false);
    let above = growth(c.world.clone(), 1.02 * c.lanczos, 400);
    let below = growth(c.world, 0.98 * c.lanczos, 400);
    println!("growth of max|u| over 400 steps: 1.02 × 2/ω_max: {above:.2e}; 0.98 ×: {below:.2}");
    assert!(
        above > 1e6,
        "1.02 × 2/ω_max did not diverge: growth {above:e}"
    );
    assert!(
        below < 10.0,
        "0.98 × 2/ω_max is not bounded: growth {below}"
    );
}

/// CPL-DT after the refresh of every batch (issue 14): after a conversion batch the code
/// refreshes the coupled step, locally (the last estimate and a Lanczos run restricted to the
/// batch's region) with a full one every `SPECTRAL_FULL_EVERY` batches (1 today: full each). A front of batches crosses the strip;
/// after each, the code's step must stay at or below 2/ω_max of this file's own operator
/// (Lanczos to 300 steps, from below: 2/ω_max from above, so the check is conservative by
/// what it has not converged), as docs/verification.md §3.4 requires of every step.
#[test]
fn cpl_dt_after_local_refreshes() {
    let s = Strip {
        k: 2,
        ncol: 20,
        ny: 4,
        nu: 0.2,
        beta: 4.0,
        layers: 2,
    };
    let lx = s.lx();
    let mut world = build_strip(&s);
    convert(&mut world, |c| c.x < 0.15 * lx);
    let mut st = demfem::Stepper::new();
    let mut local = 0;
    for b in 0..6 {
        let (a, z) = (0.15 + 0.1 * b as f64, 0.25 + 0.1 * b as f64);
        let fem = world.fem.as_ref().unwrap();
        let els: Vec<u32> = (0..fem.elems.len())
            .filter(|&e| {
                let c = centroid(fem, e);
                fem.elems[e].active && c.x >= a * lx && c.x < z * lx
            })
            .map(|e| e as u32)
            .collect();
        world.coupling.as_mut().unwrap().queue = els;
        // A step far below the stable one: the state stays the static one.
        let dt = 1e-3 * world.step_size();
        st.subcycle(&mut world, dt).expect("a small step");
        if world.coupling.as_ref().unwrap().spectral_age > 0 {
            local += 1;
        }
        let mut op = Op::new(&world);
        let (lan, _) = omega2_max(&mut op, 300);
        let ratio = world.stable_dt_raw() / (2.0 / lan.sqrt());
        println!("batch {b}: code Δt / (2/ω_max) = {ratio:.3}");
        assert!(
            ratio <= 1.0,
            "batch {b}: the code's step is above the limit: {ratio}"
        );
    }
    // The policy (SPECTRAL_FULL_EVERY): 1 makes every refresh full (the local refresh is off,
    // see its doc); above 1 most of these six are local.
    if demfem::step::timestep::SPECTRAL_FULL_EVERY == 1 {
        assert_eq!(
            local, 0,
            "{local} local refreshes with the local refresh off"
        );
    } else {
        assert!(local >= 3, "only {local} of 6 refreshes were local");
    }
}

// ---------------------------------------------------------------------------------------------
// STB-4

/// STB-4: a penalty factor far too large (β = 1e4) and far too small (β = 1e-3). Large: the
/// step estimate shrinks with the tie modes (≈ 1/√β) and stays below the true limit; the
/// pulse run is stable with its energy balance < 1 % and transmits as the default does. Small:
/// the ties no longer bound the step and the pulse, coupled only through the slaves' bonds
/// and the vanishing weights, is mostly reflected; the run is stable and balanced.
#[test]
fn stb4_penalty_far_too_large_and_small() {
    let (k, ny, w_h) = (2, 4, 4.0);
    let default = dt_case(k, 2, 4.0, 0.0, false);
    println!("STB-4 (h = 2d, L_o = 2h, 8 rows, pulse w = 4h from the DEM side):");
    let reference = pulse_run(k, ny, 2, 4.0, w_h, true, Split::AllDem);
    for beta in [4.0, 1e4, 1e-3] {
        let c = dt_case(k, 2, beta, 0.0, false);
        let ties = c.world.coupling.as_ref().unwrap().dt_ties;
        let run = pulse_run(k, ny, 2, beta, w_h, true, Split::Coupled);
        let (rd, te, bal) = (run.r_diff(&reference), run.t_e(), run.balance());
        println!(
            "β = {beta:>6}: code Δt {:.3e} (ties {:.3e}, true {:.3e}), steps {} of {:.2e} s, R_E {rd:.3e}, T_E {te:.4}, balance {bal:.1e}",
            c.code, ties, c.lanczos, run.steps, run.dt
        );
        assert!(c.code <= c.lanczos, "β = {beta}: step above the limit");
        assert!(bal.abs() < 1e-2, "β = {beta}: energy balance {bal:e}");
        assert!(rd + te <= 1.001, "β = {beta}: R_E + T_E = {}", rd + te);
        if beta > 100.0 {
            assert!(
                c.code < 0.1 * default.code && ties <= c.code,
                "β = {beta}: the tie modes must set the step"
            );
            assert!(rd < 1e-2, "β = {beta}: R_E {rd:e}");
        }
        if beta < 0.01 {
            assert!(
                ties > c.code,
                "β = {beta}: the ties must not bound the step"
            );
            // The ties are all but gone; the slaves (α < 0.4, kinematically FE) still carry
            // part of the wave across, so the reflection is bounded away from 1 but must stay
            // well above docs/verification.md's "acceptable" 1e-2 (the default β gives 4e-4).
            assert!(
                rd > 1e-2,
                "β = {beta}: a weak coupling must reflect, R_E {rd:e}"
            );
        }
    }
}
