//! scratch
#![allow(clippy::needless_range_loop)]

use demfem::scene::{build::build, Scene};
use demfem::world::World;
use nalgebra::{DMatrix, Matrix3, Vector3};
use std::path::{Path, PathBuf};

const D: f64 = 0.01;
const T: f64 = 0.1;
const RHO: f64 = 2000.0;
const E: f64 = 1.0e9;

fn dy() -> f64 {
    D * 3f64.sqrt() / 2.0
}

#[derive(Clone, Debug)]
struct Strip {
    k: usize,
    ncol: usize,
    ny: usize,
    nu: f64,
    beta: f64,
    layers: usize,
    tag: String,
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

fn write_msh(s: &Strip) -> PathBuf {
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
    let mut txt = String::from("$MeshFormat\n4.1 0 8\n$EndMeshFormat\n$Nodes\n");
    let nn = (nx + 1) * (ny + 1);
    txt += &format!("1 {nn} 1 {nn}\n2 1 0 {nn}\n");
    for t in 1..=nn {
        txt += &format!("{t}\n");
    }
    for j in 0..=ny {
        for i in 0..=nx {
            txt += &format!("{:.17e} {:.17e} 0\n", xs[i], ys[j]);
        }
    }
    txt += "$EndNodes\n$Elements\n";
    let ne = 2 * nx * ny;
    txt += &format!("1 {ne} 1 {ne}\n2 1 2 {ne}\n");
    let mut e = 1;
    for j in 0..ny {
        for i in 0..nx {
            let (a, b, c, d) = (id(i, j), id(i + 1, j), id(i + 1, j + 1), id(i, j + 1));
            txt += &format!("{e} {a} {b} {c}\n");
            txt += &format!("{} {a} {c} {d}\n", e + 1);
            e += 2;
        }
    }
    txt += "$EndElements\n";
    let dir = std::env::temp_dir().join(format!("demfem-coupling-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let p = dir.join(format!("{}.msh", s.tag));
    std::fs::write(&p, txt).unwrap();
    p
}

fn scene_text(s: &Strip, mesh: &Path) -> String {
    format!(
        r#"
[scene]
name = "cpl"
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
    let mesh = write_msh(s);
    let scene = Scene::parse(&scene_text(s, &mesh), Path::new("<test>")).expect("scene");
    build(&scene).expect("build").0
}

fn centroid(world: &World, e: usize) -> Vector3<f64> {
    let fem = world.fem.as_ref().unwrap();
    let el = &fem.elems[e];
    (0..3)
        .map(|k| fem.x0[el.nodes[k] as usize])
        .sum::<Vector3<f64>>()
        / 3.0
}

/// Converts the elements whose centroid satisfies `pred` at t = 0 and refreshes the step.
fn convert(world: &mut World, pred: impl Fn(&Vector3<f64>) -> bool) {
    let ne = world.fem.as_ref().unwrap().elems.len();
    let els: Vec<u32> = (0..ne)
        .filter(|&e| pred(&centroid(world, e)))
        .map(|e| e as u32)
        .collect();
    let cpl = world.coupling.as_mut().unwrap();
    cpl.max_per_step = usize::MAX;
    cpl.queue = els;
    demfem::coupling::apply(world);
    demfem::stepper::prime(world);
}

/// Degrees of freedom: node J → 2J, 2J+1; particle p → 2nn + 3p + {x, y, θ}.
struct Op {
    fem: demfem::fem::Fem,
    dem: demfem::dem::Dem,
    cpl: demfem::coupling::Coupling,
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

    fn node_u(&self, q: &[f64], j: usize) -> Vector3<f64> {
        Vector3::new(q[2 * j], q[2 * j + 1], 0.0)
    }

    fn interp(&self, q: &[f64], e: usize, n: &[f64; 4]) -> Vector3<f64> {
        let el = &self.fem.elems[e];
        (0..3)
            .map(|k| self.node_u(q, el.nodes[k] as usize) * n[k])
            .sum()
    }

    /// Particle displacement and rotation of the full vector `q` (slaves from the mesh).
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

    /// ½ curl of the nodal field of q over element e.
    fn spin(&self, q: &[f64], e: usize) -> Vector3<f64> {
        let el = &self.fem.elems[e];
        let w: Vector3<f64> = (0..3)
            .map(|k| 0.5 * el.grad[k].cross(&self.node_u(q, el.nodes[k] as usize)))
            .sum();
        Vector3::new(0.0, 0.0, w.z)
    }

    /// K q (internal forces of the linearised coupled system) on the full vector.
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
            let el = &self.fem.elems[e as usize];
            for k in 0..3 {
                let j = el.nodes[k] as usize;
                let n = self.cpl.bary[p as usize][k];
                let m = 0.5 * td[p as usize].cross(&el.grad[k]);
                out[2 * j] += n * fd[p as usize].x + m.x;
                out[2 * j + 1] += n * fd[p as usize].y + m.y;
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

    /// The full vector of a displacement field u(x) (rotations 0).
    fn field(&self, u: impl Fn(&Vector3<f64>) -> Vector3<f64>) -> Vec<f64> {
        let mut q = vec![0.0; 2 * self.nn + 3 * self.np];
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

/// Solves K_ff x_f = b_f by preconditioned CG (preconditioner: the mass), x_f on `free`.
fn pcg(op: &mut Op, b: &[f64], tol: f64, maxit: usize) -> (Vec<f64>, usize, f64) {
    let n = b.len();
    let free = op.free.clone();
    let minv: Vec<f64> = (0..n)
        .map(|i| if free[i] { 1.0 / op.mass[i] } else { 0.0 })
        .collect();
    let mask = |v: &mut Vec<f64>| {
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
    let mut it = 0;
    let mut rel = 1.0;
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

/// Element strain of the full vector q.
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

struct PatchResult {
    err_fem: f64,
    err_dem: f64,
    x_fem: f64,
    x_dem: f64,
    iters: usize,
}

/// Uniaxial stress patch: band `[x1, x2]` converted; left end u_x = 0, right end u_x = ε0 L,
/// one node u_y = 0; static solve; max strain error / ε0 of elements and bonds.
fn patch_static(s: &Strip, x1: f64, x2: f64) -> PatchResult {
    let mut w = build_strip(s);
    convert(&mut w, |c| c.x > x1 && c.x < x2);
    let lx = s.lx();
    {
        let fem = w.fem.as_mut().unwrap();
        for j in 0..fem.x0.len() {
            if fem.x0[j].x < 1e-9 || fem.x0[j].x > lx - 1e-9 {
                fem.fixed_dof[j][0] = true;
            }
        }
        fem.fixed_dof[0][1] = true;
    }
    let mut op = Op::new(&w);
    let eps0 = 1e-4;
    let nu = s.nu;
    let exact = |x: &Vector3<f64>| Vector3::new(eps0 * x.x, -nu * eps0 * x.y, 0.0);
    // Prescribed part.
    let mut q0 = vec![0.0; op.free.len()];
    for j in 0..op.nn {
        let x = op.fem.x0[j];
        if x.x > lx - 1e-9 {
            q0[2 * j] = eps0 * lx;
        }
    }
    let k0 = op.apply(&q0);
    let b: Vec<f64> = k0.iter().map(|v| -v).collect();
    let (x, iters, rel) = pcg(&mut op, &b, 1e-12, 20000);
    assert!(rel < 1e-10, "CG did not converge: {rel:e} after {iters}");
    let q: Vec<f64> = (0..x.len()).map(|i| x[i] + q0[i]).collect();
    let mut ex = Matrix3::zeros();
    ex[(0, 0)] = eps0;
    ex[(1, 1)] = -nu * eps0;
    let _ = exact;
    let (mut err_fem, mut x_fem) = (0.0f64, 0.0);
    for e in 0..op.fem.elems.len() {
        if !op.fem.elems[e].active {
            continue;
        }
        let d = elem_strain(&op, &q, e) - ex;
        let m = d.abs().max() / eps0;
        if m > err_fem {
            err_fem = m;
            x_fem = centroid(&w, e).x;
        }
    }
    let (du, _) = op.particle_fields(&q);
    let (mut err_dem, mut x_dem) = (0.0f64, 0.0);
    for bd in &op.dem.bonds {
        let (i, j) = (bd.i as usize, bd.j as usize);
        if !(op.dem.active[i] && op.dem.active[j]) || bd.weight <= 0.0 {
            continue;
        }
        let br = op.dem.x_ref[j] - op.dem.x_ref[i];
        let n = br / br.norm();
        let st = (du[j] - du[i]).dot(&n) / br.norm();
        let m = (st - n.dot(&(ex * n))).abs() / eps0;
        if m > err_dem {
            err_dem = m;
            x_dem = 0.5 * (op.dem.x_ref[i].x + op.dem.x_ref[j].x);
        }
    }
    PatchResult {
        err_fem,
        err_dem,
        x_fem,
        x_dem,
        iters,
    }
}

#[test]
fn explore_patch() {
    for &k in &[1usize, 2] {
        for &layers in &[1usize, 2, 4] {
            for &beta in &[4.0, 100.0, 1e4] {
                for &nu in &[1.0 / 3.0, 0.2, 0.0] {
                    let s = Strip {
                        k,
                        ncol: 24 / k * 2,
                        ny: 8 / k,
                        nu,
                        beta,
                        layers,
                        tag: format!("p{k}{layers}{beta}"),
                    };
                    let h = s.h();
                    let lx = s.lx();
                    let r =
                        patch_static(&s, 0.5 * lx - 16.0 * D - 1e-9, 0.5 * lx + 16.0 * D + 1e-9);
                    println!("h={k}d L={layers} nu {nu:.3} beta={beta:>6}: fem {:.4e} at x/h {:.1}, dem {:.4e} at x/h {:.1}, err*beta {:.3} its {}", r.err_fem, r.x_fem / h, r.err_dem, r.x_dem / h, r.err_fem.max(r.err_dem) * beta, r.iters);
                }
            }
        }
    }
}

#[test]
fn explore_profile() {
    let k: usize = std::env::var("K").map(|v| v.parse().unwrap()).unwrap_or(1);
    let nu: f64 = std::env::var("NU")
        .map(|v| v.parse().unwrap())
        .unwrap_or(0.2);
    let s = Strip {
        k,
        ncol: 48 / k,
        ny: 8 / k,
        nu,
        beta: 1e4,
        layers: 2,
        tag: "prof".into(),
    };
    let h = s.h();
    let lx = s.lx();
    let mut w = build_strip(&s);
    convert(&mut w, |c| {
        c.x > 0.5 * lx - 4.0 * h && c.x < 0.5 * lx + 4.0 * h
    });
    {
        let fem = w.fem.as_ref().unwrap();
        let cpl = w.coupling.as_ref().unwrap();
        let dem = w.dem.as_ref().unwrap();
        for j in 0..=s.ncol {
            let n = j; // bottom row node
            println!(
                "node col {j}: alpha {:.3} mass {:.4e} (full {:.4e})",
                cpl.alpha[n],
                fem.mass[n],
                RHO * h * h * 0.866 * T
            );
        }
        let mut cnt = std::collections::BTreeMap::new();
        for p in 0..dem.len() {
            if dem.active[p] {
                let key = ((dem.x_ref[p].x / h * 2.0).round() as i64, dem.slave[p]);
                let e = cnt.entry(key).or_insert((0, 0.0, 0.0));
                e.0 += 1;
                e.1 += cpl.palpha[p];
                e.2 += dem.mass[p];
            }
        }
        for (k, v) in cnt {
            println!(
                "x/h {:.1} slave {}: n {} mean alpha {:.3} mean mass {:.3e}",
                k.0 as f64 / 2.0,
                k.1,
                v.0,
                v.1 / v.0 as f64,
                v.2 / v.0 as f64
            );
        }
        for t in cpl.ties.iter().take(5) {
            println!(
                "tie p {} x {:?} k {:.3e} kn {:.3e}",
                t.p, dem.x_ref[t.p as usize], t.k, dem.kn[t.p as usize]
            );
        }
    }
    // affine residuals
    let mut op = Op::new(&w);
    let eps0 = 1e-4;
    let q = op.field(|x| Vector3::new(eps0 * x.x, -nu * eps0 * x.y, 0.0));
    let f = op.apply(&q);
    let fscale = E * eps0 * T * h;
    let mut rows = std::collections::BTreeMap::new();
    for j in 0..op.nn {
        if op.free[2 * j] {
            let key = (op.fem.x0[j].x / h).round() as i64;
            let e = rows.entry(key).or_insert(0.0f64);
            *e = e.max(f[2 * j].abs().max(f[2 * j + 1].abs()) / fscale);
        }
    }
    println!("node residual by column: {rows:?}");
    let mut rows = std::collections::BTreeMap::new();
    for p in 0..op.np {
        let b = 2 * op.nn + 3 * p;
        if op.free[b] {
            let key = (op.dem.x_ref[p].x / h * 2.0).round() as i64;
            let e = rows.entry(key).or_insert(0.0f64);
            *e = e.max(
                f[b].abs()
                    .max(f[b + 1].abs())
                    .max(f[b + 2].abs() / (0.5 * D))
                    / fscale,
            );
        }
    }
    println!("particle residual by half column: {rows:?}");
    let mut lm = f.clone();
    for t in &op.cpl.ties {
        let b = 2 * op.nn + 3 * t.p as usize;
        let el = &op.fem.elems[t.elem as usize];
        for k in 0..3 {
            let j = el.nodes[k] as usize;
            lm[2 * j] += t.n[k] * f[b];
            lm[2 * j + 1] += t.n[k] * f[b + 1];
        }
        lm[b] = 0.0;
        lm[b + 1] = 0.0;
    }
    let mut rows = std::collections::BTreeMap::new();
    for j in 0..op.nn {
        if op.free[2 * j] {
            let key = (op.fem.x0[j].x / h).round() as i64;
            let e = rows.entry(key).or_insert(0.0f64);
            *e = e.max(lm[2 * j].abs().max(lm[2 * j + 1].abs()) / fscale);
        }
    }
    println!("LM node residual by column: {rows:?}");
    let mut rows = std::collections::BTreeMap::new();
    for p in 0..op.np {
        let b = 2 * op.nn + 3 * p;
        if op.free[b] {
            let key = (op.dem.x_ref[p].x / h * 2.0).round() as i64;
            let e = rows.entry(key).or_insert(0.0f64);
            *e = e.max(
                lm[b]
                    .abs()
                    .max(lm[b + 1].abs())
                    .max(lm[b + 2].abs() / (0.5 * D))
                    / fscale,
            );
        }
    }
    println!("LM particle residual by half column: {rows:?}");
}

/// Largest eigenvalue of M^{-1/2} K M^{-1/2} on the free dofs by Lanczos with full
/// reorthogonalisation (`m` steps) from a deterministic random start; also the power-iteration
/// Rayleigh quotient after `m` steps (a lower bound) for comparison.
fn lambda_max(op: &mut Op, m: usize) -> (f64, f64) {
    let n = op.free.len();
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
    let mut seed = 0x2545_F491_4F6C_DD1Du64;
    let mut rnd = move || {
        seed ^= seed << 13;
        seed ^= seed >> 7;
        seed ^= seed << 17;
        (seed >> 11) as f64 / (1u64 << 53) as f64 - 0.5
    };
    let mut a_apply = |op: &mut Op, y: &[f64]| -> Vec<f64> {
        let q: Vec<f64> = (0..n).map(|i| y[i] * sm[i]).collect();
        let f = op.apply(&q);
        (0..n).map(|i| f[i] * sm[i]).collect()
    };
    let mut v0: Vec<f64> = (0..n).map(|i| if free[i] { rnd() } else { 0.0 }).collect();
    let nrm = dot(&v0, &v0).sqrt();
    v0.iter_mut().for_each(|x| *x /= nrm);
    // Power iteration.
    let mut y = v0.clone();
    let mut rq = 0.0;
    for _ in 0..m {
        let ay = a_apply(op, &y);
        rq = dot(&y, &ay);
        let nr = dot(&ay, &ay).sqrt();
        y = ay.iter().map(|v| v / nr).collect();
    }
    // Lanczos.
    let mut vs: Vec<Vec<f64>> = vec![v0];
    let mut alpha = vec![];
    let mut beta: Vec<f64> = vec![];
    for j in 0..m {
        let mut w = a_apply(op, &vs[j]);
        let a = dot(&w, &vs[j]);
        alpha.push(a);
        for v in &vs {
            let c = dot(&w, v);
            w.iter_mut().zip(v).for_each(|(x, y)| *x -= c * y);
        }
        for v in &vs {
            let c = dot(&w, v);
            w.iter_mut().zip(v).for_each(|(x, y)| *x -= c * y);
        }
        let b = dot(&w, &w).sqrt();
        if b < 1e-12 * a.abs() {
            break;
        }
        beta.push(b);
        vs.push(w.iter().map(|x| x / b).collect());
    }
    let k = alpha.len();
    let mut tm = DMatrix::zeros(k, k);
    for i in 0..k {
        tm[(i, i)] = alpha[i];
        if i + 1 < k {
            tm[(i, i + 1)] = beta[i];
            tm[(i + 1, i)] = beta[i];
        }
    }
    let ev = tm.symmetric_eigenvalues();
    let lmax = ev.iter().copied().fold(f64::NEG_INFINITY, f64::max);
    (lmax, rq)
}

#[test]
fn explore_dt() {
    for &(k, layers, beta, nu) in &[
        (1usize, 2usize, 4.0, 0.0),
        (2, 2, 4.0, 0.0),
        (2, 4, 4.0, 0.0),
        (2, 2, 4.0, 0.2),
        (1, 2, 4.0, 0.2),
        (2, 2, 1e4, 0.0),
        (2, 2, 1e-3, 0.0),
        (2, 2, 1.0, 0.0),
        (2, 2, 16.0, 0.0),
    ] {
        let s = Strip {
            k,
            ncol: 40 / k,
            ny: 8 / k,
            nu,
            beta,
            layers,
            tag: format!("dt{k}{layers}{beta}{nu}"),
        };
        let lx = s.lx();
        let mut w = build_strip(&s);
        let dt_fem0 = w.stable_dt_raw();
        convert(&mut w, |c| c.x < 0.5 * lx);
        let mut op = Op::new(&w);
        let (lam, rq) = lambda_max(&mut op, 300);
        let dt_true = 2.0 / lam.sqrt();
        let f = w.fem.as_ref().unwrap();
        let d = w.dem.as_ref().unwrap();
        let c = w.coupling.as_ref().unwrap();
        println!(
            "h={k}d L={layers} beta={beta} nu={nu}: code {:.4e} true {:.4e} (power {:.4e}) ratio {:.3}; fem {:.3e} dem {:.3e} ties {:.3e}; fem0 {:.3e}; dt_true/dt_fem0 {:.3}",
            w.stable_dt_raw(), dt_true, 2.0 / rq.sqrt(), w.stable_dt_raw() / dt_true, f.stable_dt(), d.dt_stable, c.dt_ties, dt_fem0, dt_true / dt_fem0
        );
    }
}
