//! The largest frequency of the linearised coupled structure (FEM elements weighted by 1 − α,
//! intact bonds, penalty ties, slaves; contacts are bounded apart, see `World::stable_dt_raw`), by Lanczos iteration on
//! M^{-½} K M^{-½}, for the stable step of an adaptive world after each conversion batch
//! (docs/verification.md §3.4, CPL-DT).
//!
//! Degrees of freedom: node displacements, and for every integrated particle its displacement
//! and rotation. Slaves are not degrees of freedom: they move with the element that holds them
//! (u_p = Σ N_k u_k, θ_p = ½ curl u), and their bond forces go to that element's nodes.

use crate::coupling::Coupling;
use crate::dem::Dem;
use crate::fem::Fem;
use nalgebra::Vector3;
use serde::{Deserialize, Serialize};

/// Blocks of a vector on the coupled degrees of freedom.
#[derive(Clone, Debug, Serialize, Deserialize)]
struct Blocks {
    node: Vec<Vector3<f64>>,
    pu: Vec<Vector3<f64>>,
    pt: Vec<Vector3<f64>>,
}

impl Blocks {
    fn dot(&self, o: &Blocks) -> f64 {
        let d = |a: &[Vector3<f64>], b: &[Vector3<f64>]| -> f64 {
            a.iter().zip(b).map(|(x, y)| x.dot(y)).sum()
        };
        d(&self.node, &o.node) + d(&self.pu, &o.pu) + d(&self.pt, &o.pt)
    }

    fn axpy(&mut self, a: f64, o: &Blocks) {
        for (x, y) in self
            .node
            .iter_mut()
            .chain(self.pu.iter_mut())
            .chain(self.pt.iter_mut())
            .zip(o.node.iter().chain(&o.pu).chain(&o.pt))
        {
            *x += a * y;
        }
    }

    fn scale(&mut self, a: f64) {
        for x in self
            .node
            .iter_mut()
            .chain(self.pu.iter_mut())
            .chain(self.pt.iter_mut())
        {
            *x *= a;
        }
    }
}

/// M^{-½} per degree of freedom (zero where held), with the component masks of 2D.
struct Scaling {
    node: Vec<Vector3<f64>>,
    pu: Vec<f64>,
    pt: Vec<f64>,
    dim2: bool,
}

/// M^{-½} of node `j` (zero on held components and, in 2D, out of the plane).
fn node_scale(fem: &Fem, j: usize) -> Vector3<f64> {
    let m = fem.mass[j];
    if fem.fixed[j] || m <= 0.0 {
        return Vector3::zeros();
    }
    let s = 1.0 / m.sqrt();
    let mut v = Vector3::repeat(s);
    if let Some(hold) = fem.fixed_dof.get(j) {
        for (k, &h) in hold.iter().enumerate() {
            if h {
                v[k] = 0.0;
            }
        }
    }
    if fem.dim == 2 {
        v.z = 0.0;
    }
    v
}

/// M^{-½} of particle `p`'s translation and rotation (zero unless integrated and free).
fn part_scale(dem: &Dem, p: usize) -> (f64, f64) {
    let integrated = dem.active[p] && !dem.slave[p] && !dem.fixed[p] && dem.mass[p] > 0.0;
    if !integrated {
        return (0.0, 0.0);
    }
    let pt = if dem.rotation && !dem.rot_fixed[p] && dem.inertia[p] > 0.0 {
        1.0 / dem.inertia[p].sqrt()
    } else {
        0.0
    };
    (1.0 / dem.mass[p].sqrt(), pt)
}

impl Scaling {
    fn new(fem: &Fem, dem: &Dem) -> Self {
        let node = (0..fem.x0.len()).map(|j| node_scale(fem, j)).collect();
        let pu = (0..dem.len()).map(|p| part_scale(dem, p).0).collect();
        let pt = (0..dem.len()).map(|p| part_scale(dem, p).1).collect();
        Scaling {
            node,
            pu,
            pt,
            dim2: fem.dim == 2,
        }
    }

    /// The scaling of the nodes `nodes` and particles `parts` alone (compact blocks).
    fn of(fem: &Fem, dem: &Dem, nodes: &[u32], parts: &[u32]) -> Self {
        Scaling {
            node: nodes.iter().map(|&j| node_scale(fem, j as usize)).collect(),
            pu: parts
                .iter()
                .map(|&p| part_scale(dem, p as usize).0)
                .collect(),
            pt: parts
                .iter()
                .map(|&p| part_scale(dem, p as usize).1)
                .collect(),
            dim2: fem.dim == 2,
        }
    }

    /// y ← S y, component-wise (S = M^{-½}, zero on held components).
    fn apply(&self, y: &mut Blocks) {
        self.map(y, |s| s);
    }

    /// Zeroes the held components of y and keeps the free ones.
    fn mask(&self, y: &mut Blocks) {
        self.map(y, |s| if s == 0.0 { 0.0 } else { 1.0 });
    }

    /// y ← f(S) y, component-wise, with the 2D components out of the plane zeroed.
    fn map(&self, y: &mut Blocks, f: impl Fn(f64) -> f64) {
        for (v, s) in y.node.iter_mut().zip(&self.node) {
            *v = v.component_mul(&s.map(&f));
        }
        for (v, &s) in y.pu.iter_mut().zip(&self.pu) {
            *v *= f(s);
            if self.dim2 {
                v.z = 0.0;
            }
        }
        for (v, &s) in y.pt.iter_mut().zip(&self.pt) {
            *v *= f(s);
            if self.dim2 {
                v.x = 0.0;
                v.y = 0.0;
            }
        }
    }
}

/// K q of the coupled system.
fn apply_k(fem: &Fem, dem: &Dem, cpl: Option<&Coupling>, q: &Blocks) -> Blocks {
    let npe = fem.npe();
    let dim2 = fem.dim == 2;
    // Particle fields: integrated ones from q, slaves from their element.
    let mut du = q.pu.clone();
    let mut dth = q.pt.clone();
    let spin = |e: usize, f: &[Vector3<f64>]| -> Vector3<f64> {
        let el = &fem.elems[e];
        let mut w = Vector3::zeros();
        for k in 0..npe {
            w += 0.5 * el.grad[k].cross(&f[el.nodes[k] as usize]);
        }
        if dim2 {
            Vector3::new(0.0, 0.0, w.z)
        } else {
            w
        }
    };
    if let Some(c) = cpl {
        for &(p, e) in &c.slaves {
            let (p, e) = (p as usize, e as usize);
            let el = &fem.elems[e];
            du[p] = (0..npe)
                .map(|k| q.node[el.nodes[k] as usize] * c.bary[p][k])
                .sum();
            dth[p] = if dem.rotation {
                spin(e, &q.node)
            } else {
                Vector3::zeros()
            };
        }
    }
    let mut out = Blocks {
        node: fem.apply_stiffness(&q.node),
        pu: Vec::new(),
        pt: Vec::new(),
    };
    let (fd, td) = dem.apply_bond_stiffness(&du, &dth);
    if let Some(c) = cpl {
        for &(p, e) in &c.slaves {
            let (p, el) = (p as usize, &fem.elems[e as usize]);
            for k in 0..npe {
                let j = el.nodes[k] as usize;
                out.node[j] += fd[p] * c.bary[p][k] + 0.5 * td[p].cross(&el.grad[k]);
            }
        }
    }
    out.pu = fd;
    out.pt = td;
    if let Some(c) = cpl {
        for t in &c.ties {
            let p = t.p as usize;
            let el = &fem.elems[t.elem as usize];
            let g: Vector3<f64> = (0..npe)
                .map(|k| q.node[el.nodes[k] as usize] * t.n[k])
                .sum::<Vector3<f64>>()
                - du[p];
            out.pu[p] -= g * t.k;
            for k in 0..npe {
                out.node[el.nodes[k] as usize] += g * (t.k * t.n[k]);
            }
        }
    }
    out
}

/// Deterministic pseudo-random start vector (xorshift64*).
fn start(nn: usize, np: usize) -> Blocks {
    let mut seed = 0x9E37_79B9_7F4A_7C15u64;
    let mut rnd = || {
        seed ^= seed >> 12;
        seed ^= seed << 25;
        seed ^= seed >> 27;
        (seed.wrapping_mul(0x2545_F491_4F6C_DD1D) >> 11) as f64 / (1u64 << 53) as f64 - 0.5
    };
    let mut v = || Vector3::new(rnd(), rnd(), rnd());
    Blocks {
        node: (0..nn).map(|_| v()).collect(),
        pu: (0..np).map(|_| v()).collect(),
        pt: (0..np).map(|_| v()).collect(),
    }
}

/// A vector on the coupled degrees of freedom (node, particle translation, particle
/// rotation blocks), kept between estimates to start the next one.
#[derive(Clone, Debug, Default, Serialize, Deserialize)]
pub struct Mode(Option<Blocks>);

/// The largest eigenvalue ω_max² (rad²/s²) of M^{-½} K M^{-½} of the linearised coupled
/// system (no damping, no bulk viscosity) by Lanczos with full reorthogonalisation, at most
/// `max_iter` steps, stopping once the top Ritz value has changed by less than 1e-3 (relative)
/// over 3 steps. The Ritz value approaches ω_max² from below. `mode` holds the top Ritz vector
/// of the previous estimate: the next one starts from it (plus a random part, so that a new
/// stiffest region is found too), and it is replaced by this estimate's.
pub fn omega2_max(
    fem: &Fem,
    dem: &Dem,
    cpl: Option<&Coupling>,
    max_iter: usize,
    mode: &mut Mode,
) -> f64 {
    let (nn, np) = (fem.x0.len(), dem.len());
    let sc = Scaling::new(fem, dem);
    let op = |y: &Blocks| -> Blocks {
        let mut q = y.clone();
        sc.apply(&mut q);
        let mut k = apply_k(fem, dem, cpl, &q);
        sc.apply(&mut k);
        k
    };
    let mut v = start(nn, np);
    sc.mask(&mut v);
    let nr = v.dot(&v).sqrt();
    if nr == 0.0 {
        return 0.0;
    }
    if let Some(w) = mode
        .0
        .as_ref()
        .filter(|w| w.node.len() == nn && w.pu.len() <= np && w.pt.len() == w.pu.len())
    {
        // Particles created since the last estimate (lazy packings) start at zero.
        let mut w = w.clone();
        w.pu.resize(np, Vector3::zeros());
        w.pt.resize(np, Vector3::zeros());
        sc.mask(&mut w);
        let nw = w.dot(&w).sqrt();
        if nw > 0.0 {
            v.scale(0.1 / nr);
            v.axpy(1.0 / nw, &w);
        }
    }
    let (top, y) = lanczos(op, v, max_iter);
    mode.0 = Some(y);
    top
}

/// The part of the coupled structure a conversion batch changed, with a buffer of element
/// rings around it (built by the conversion): the degrees of freedom of a restricted estimate.
#[derive(Clone, Debug, Default)]
pub struct Region {
    /// Nodes (ascending).
    pub nodes: Vec<u32>,
    /// Particles (ascending; the integrated ones are degrees of freedom).
    pub parts: Vec<u32>,
    /// The elements with a node among `nodes` (ascending).
    pub elems: Vec<u32>,
}

/// ω_max² of the coupled operator restricted to `region`: its nodes and particles free, every
/// other degree of freedom held (the principal submatrix of M^{-½} K M^{-½}, whose top
/// eigenvalue is at most the whole structure's, Cauchy interlacing). Lanczos from a
/// deterministic start, at most `max_iter` steps; the cost is that of the region (one pass
/// over the bonds to find those of its particles).
pub fn omega2_local(fem: &Fem, dem: &Dem, cpl: &Coupling, region: &Region, max_iter: usize) -> f64 {
    use std::cell::RefCell;
    let npe = fem.npe();
    let (nn, np, ne) = (fem.x0.len(), dem.len(), fem.elems.len());
    let (nodes, parts) = (&region.nodes, &region.parts);
    let sc = Scaling::of(fem, dem, nodes, parts);
    let mut emark = vec![false; ne];
    for &e in &region.elems {
        emark[e as usize] = true;
    }
    let mut pmark = vec![false; np];
    for &p in parts {
        pmark[p as usize] = true;
    }
    let slaves: Vec<(u32, u32)> = cpl
        .slaves
        .iter()
        .filter(|&&(_, e)| emark[e as usize])
        .copied()
        .collect();
    for &(p, _) in &slaves {
        pmark[p as usize] = true;
    }
    let ties: Vec<&super::Tie> = cpl
        .ties
        .iter()
        .filter(|t| pmark[t.p as usize] || emark[t.elem as usize])
        .collect();
    let bonds: Vec<u32> = dem
        .bonds
        .iter()
        .enumerate()
        .filter(|(_, b)| pmark[b.i as usize] || pmark[b.j as usize])
        .map(|(k, _)| k as u32)
        .collect();
    let zero = Vector3::zeros();
    // Full-size scratch, zero outside the entries written by one product (cleared after it).
    let scratch = RefCell::new((
        vec![zero; nn],
        vec![zero; nn],
        vec![zero; np],
        vec![zero; np],
        vec![zero; np],
        vec![zero; np],
    ));
    let dim2 = fem.dim == 2;
    let spin = |e: usize, f: &[Vector3<f64>]| -> Vector3<f64> {
        let el = &fem.elems[e];
        let mut w = Vector3::zeros();
        for k in 0..npe {
            w += 0.5 * el.grad[k].cross(&f[el.nodes[k] as usize]);
        }
        if dim2 {
            Vector3::new(0.0, 0.0, w.z)
        } else {
            w
        }
    };
    let op = |y: &Blocks| -> Blocks {
        let mut q = y.clone();
        sc.apply(&mut q);
        let mut guard = scratch.borrow_mut();
        let (qn, fo, du, dth, fd, td) = &mut *guard;
        for (l, &j) in nodes.iter().enumerate() {
            qn[j as usize] = q.node[l];
        }
        for (l, &p) in parts.iter().enumerate() {
            du[p as usize] = q.pu[l];
            dth[p as usize] = q.pt[l];
        }
        for &(p, e) in &slaves {
            let (p, e) = (p as usize, e as usize);
            let el = &fem.elems[e];
            du[p] = (0..npe)
                .map(|k| qn[el.nodes[k] as usize] * cpl.bary[p][k])
                .sum();
            dth[p] = if dem.rotation { spin(e, qn) } else { zero };
        }
        fem.add_stiffness_of(&region.elems, qn, fo);
        dem.add_bond_stiffness_of(&bonds, du, dth, fd, td);
        for &(p, e) in &slaves {
            let (p, el) = (p as usize, &fem.elems[e as usize]);
            for k in 0..npe {
                let j = el.nodes[k] as usize;
                fo[j] += fd[p] * cpl.bary[p][k] + 0.5 * td[p].cross(&el.grad[k]);
            }
        }
        for t in &ties {
            let p = t.p as usize;
            let el = &fem.elems[t.elem as usize];
            let g: Vector3<f64> = (0..npe)
                .map(|k| qn[el.nodes[k] as usize] * t.n[k])
                .sum::<Vector3<f64>>()
                - du[p];
            fd[p] -= g * t.k;
            for k in 0..npe {
                fo[el.nodes[k] as usize] += g * (t.k * t.n[k]);
            }
        }
        let mut out = Blocks {
            node: nodes.iter().map(|&j| fo[j as usize]).collect(),
            pu: parts.iter().map(|&p| fd[p as usize]).collect(),
            pt: parts.iter().map(|&p| td[p as usize]).collect(),
        };
        // Clear what was written.
        for &j in nodes {
            qn[j as usize] = zero;
        }
        for &e in &region.elems {
            for &j in &fem.elems[e as usize].nodes[..npe] {
                fo[j as usize] = zero;
            }
        }
        for t in &ties {
            for &j in &fem.elems[t.elem as usize].nodes[..npe] {
                fo[j as usize] = zero;
            }
        }
        for &(_, e) in &slaves {
            for &j in &fem.elems[e as usize].nodes[..npe] {
                fo[j as usize] = zero;
            }
        }
        for &b in &bonds {
            let b = &dem.bonds[b as usize];
            for p in [b.i as usize, b.j as usize] {
                du[p] = zero;
                dth[p] = zero;
                fd[p] = zero;
                td[p] = zero;
            }
        }
        for &p in parts.iter().chain(slaves.iter().map(|(p, _)| p)) {
            let p = p as usize;
            du[p] = zero;
            dth[p] = zero;
            fd[p] = zero;
            td[p] = zero;
        }
        for t in &ties {
            let p = t.p as usize;
            du[p] = zero;
            fd[p] = zero;
        }
        drop(guard);
        sc.apply(&mut out);
        out
    };
    let mut v = start(nodes.len(), parts.len());
    sc.mask(&mut v);
    if v.dot(&v) == 0.0 {
        return 0.0;
    }
    lanczos(op, v, max_iter).0
}

/// Lanczos with full reorthogonalisation on the symmetric operator `op` from `v` (not zero),
/// at most `max_iter` steps, stopping once the top Ritz value has changed by less than 1e-3
/// (relative) over 3 steps: the top Ritz value (≥ 0) and its Ritz vector.
fn lanczos(op: impl Fn(&Blocks) -> Blocks, mut v: Blocks, max_iter: usize) -> (f64, Blocks) {
    let nrm = v.dot(&v).sqrt();
    v.scale(1.0 / nrm);
    let mut basis: Vec<Blocks> = vec![v];
    let (mut al, mut be): (Vec<f64>, Vec<f64>) = (vec![], vec![]);
    let mut history: Vec<f64> = vec![];
    for j in 0..max_iter {
        let mut w = op(&basis[j]);
        let a = w.dot(&basis[j]);
        al.push(a);
        for _ in 0..2 {
            for b in &basis {
                let c = w.dot(b);
                w.axpy(-c, b);
            }
        }
        let top = tridiagonal_max(&al, &be);
        history.push(top);
        let b = w.dot(&w).sqrt();
        let settled = history.len() > 5 && {
            let old = history[history.len() - 4];
            (top - old).abs() <= 1e-3 * top.abs()
        };
        if settled || b <= 1e-12 * a.abs().max(f64::MIN_POSITIVE) {
            break;
        }
        be.push(b);
        w.scale(1.0 / b);
        basis.push(w);
    }
    let top = history.last().copied().unwrap_or(0.0).max(0.0);
    // Ritz vector: the tridiagonal's eigenvector for `top` by inverse iteration.
    let k = al.len();
    let s = tridiagonal_vector(&al[..k], &be[..k.saturating_sub(1)], top);
    let mut y = basis[0].clone();
    y.scale(s[0]);
    for (i, b) in basis.iter().enumerate().take(k).skip(1) {
        y.axpy(s[i], b);
    }
    (top, y)
}

/// Eigenvector of the symmetric tridiagonal (a, b) for the eigenvalue near `lam`: three steps
/// of inverse iteration (Thomas algorithm, shift nudged off the eigenvalue).
fn tridiagonal_vector(a: &[f64], b: &[f64], lam: f64) -> Vec<f64> {
    let n = a.len();
    let shift = lam * (1.0 + 1e-10) + 1e-300;
    let mut x = vec![1.0; n];
    for _ in 0..3 {
        // Solve (T − shift I) y = x.
        let mut c = vec![0.0; n];
        let mut d = vec![0.0; n];
        let mut piv = a[0] - shift;
        if piv == 0.0 {
            piv = f64::MIN_POSITIVE;
        }
        c[0] = if n > 1 { b[0] / piv } else { 0.0 };
        d[0] = x[0] / piv;
        for i in 1..n {
            let mut p = a[i] - shift - b[i - 1] * c[i - 1];
            if p == 0.0 {
                p = f64::MIN_POSITIVE;
            }
            c[i] = if i + 1 < n { b[i] / p } else { 0.0 };
            d[i] = (x[i] - b[i - 1] * d[i - 1]) / p;
        }
        let mut y = vec![0.0; n];
        y[n - 1] = d[n - 1];
        for i in (0..n - 1).rev() {
            y[i] = d[i] - c[i] * y[i + 1];
        }
        let nr = y.iter().map(|v| v * v).sum::<f64>().sqrt();
        if !(nr.is_finite() && nr > 0.0) {
            break;
        }
        x = y.iter().map(|v| v / nr).collect();
    }
    x
}

/// Largest eigenvalue of the symmetric tridiagonal matrix with diagonal `a` and off-diagonal
/// `b` (|b| = |a| − 1), by bisection on the Sturm count to round-off.
fn tridiagonal_max(a: &[f64], b: &[f64]) -> f64 {
    let n = a.len();
    if n == 0 {
        return 0.0;
    }
    // Gershgorin interval.
    let (mut lo, mut hi) = (f64::INFINITY, f64::NEG_INFINITY);
    for i in 0..n {
        let r = if i > 0 { b[i - 1].abs() } else { 0.0 } + if i + 1 < n { b[i].abs() } else { 0.0 };
        lo = lo.min(a[i] - r);
        hi = hi.max(a[i] + r);
    }
    // Number of eigenvalues below x.
    let count = |x: f64| -> usize {
        let mut c = 0;
        let mut d = 1.0;
        for i in 0..n {
            let off = if i > 0 { b[i - 1] * b[i - 1] } else { 0.0 };
            d = a[i] - x - if i > 0 { off / d } else { 0.0 };
            if d == 0.0 {
                d = f64::MIN_POSITIVE;
            }
            if d < 0.0 {
                c += 1;
            }
        }
        c
    };
    for _ in 0..200 {
        let mid = 0.5 * (lo + hi);
        if mid <= lo || mid >= hi {
            break;
        }
        if count(mid) < n {
            lo = mid;
        } else {
            hi = mid;
        }
    }
    hi
}

#[cfg(test)]
mod tests {
    use super::tridiagonal_max;

    /// The path-graph Laplacian tridiag(−1, 2, −1) of size n has λ_max = 2 − 2cos(nπ/(n+1)).
    #[test]
    fn tridiagonal_top_eigenvalue() {
        for n in [1usize, 2, 5, 40] {
            let a = vec![2.0; n];
            let b = vec![-1.0; n.saturating_sub(1)];
            let exact = 2.0 - 2.0 * (n as f64 * std::f64::consts::PI / (n as f64 + 1.0)).cos();
            assert!((tridiagonal_max(&a, &b) - exact).abs() <= 1e-12 * exact.max(1.0));
        }
    }
}
