//! Explicit finite elements: 3-node triangles (2D, plane strain or plane stress, thickness t)
//! and 4-node tetrahedra (3D), linear elastic, small strain, lumped mass, with linear +
//! quadratic bulk viscosity. In the step this module computes internal forces f_int = ∫Bᵀσ
//! (element kernels in parallel, gathered per node in a fixed order), the element stable step
//! from the safe length L_e = 2/√(n Σ|∇N_I|²) (docs/verification.md §1.1), strain energy and the
//! work of the bulk viscosity.

use crate::par::{self, Gather};
use nalgebra::{Matrix3, Vector3};
use serde::{Deserialize, Serialize};

/// 2D kinematic assumption.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "snake_case")]
pub enum Plane {
    /// ε_zz = 0, σ_zz = λ(ε_xx + ε_yy).
    #[default]
    Strain,
    /// σ_zz = 0.
    Stress,
}

/// Linear elastic constants as the kernels use them.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct Elastic {
    /// Density ρ (kg/m³).
    pub density: f64,
    /// Young's modulus E (Pa).
    pub young: f64,
    /// Poisson's ratio ν.
    pub poisson: f64,
    /// In-plane (2D) or 3D first Lamé constant used in σ = λ tr(ε) I + 2με (Pa); plane stress
    /// uses λ* = 2λμ/(λ + 2μ).
    pub lambda: f64,
    /// Shear modulus μ (Pa).
    pub mu: f64,
    /// Out-of-plane coefficient: σ_zz = `lambda_zz` · tr(ε) (λ in plane strain, 0 otherwise).
    pub lambda_zz: f64,
    /// Dilatational wave speed used for the stable step (m/s): c_d, or c_p in plane stress.
    pub wave_speed: f64,
}

impl Elastic {
    /// Constants for dimension `dim` (2 or 3) and 2D assumption `plane`.
    pub fn new(density: f64, young: f64, poisson: f64, dim: usize, plane: Plane) -> Self {
        let lam = young * poisson / ((1.0 + poisson) * (1.0 - 2.0 * poisson));
        let mu = young / (2.0 * (1.0 + poisson));
        let (lambda, lambda_zz) = if dim == 2 && plane == Plane::Stress {
            (2.0 * lam * mu / (lam + 2.0 * mu), 0.0)
        } else if dim == 2 {
            (lam, lam)
        } else {
            (lam, 0.0)
        };
        let wave_speed = ((lambda + 2.0 * mu) / density).sqrt();
        Elastic {
            density,
            young,
            poisson,
            lambda,
            mu,
            lambda_zz,
            wave_speed,
        }
    }

    /// Stress from a (symmetric, in-plane in 2D) strain; σ_zz from `lambda_zz` in 2D.
    #[inline]
    pub fn stress(&self, eps: &Matrix3<f64>, dim: usize) -> Matrix3<f64> {
        let tr = eps.trace();
        let mut s = eps * (2.0 * self.mu);
        for k in 0..dim {
            s[(k, k)] += self.lambda * tr;
        }
        if dim == 2 {
            s[(2, 2)] = self.lambda_zz * tr;
        }
        s
    }
}

/// Bulk viscosity coefficients (LS-DYNA convention): q = ρ l (C_q l ε̇_v² − C_l c ε̇_v) for
/// ε̇_v < 0.
#[derive(Clone, Copy, Debug, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct BulkViscosity {
    /// Linear coefficient C_l (default 0.06).
    #[serde(default = "default_linear")]
    pub linear: f64,
    /// Quadratic coefficient C_q (default 1.5).
    #[serde(default = "default_quadratic")]
    pub quadratic: f64,
}
fn default_linear() -> f64 {
    0.06
}
fn default_quadratic() -> f64 {
    1.5
}
impl Default for BulkViscosity {
    fn default() -> Self {
        BulkViscosity {
            linear: default_linear(),
            quadratic: default_quadratic(),
        }
    }
}

/// One constant-strain element.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct Element {
    /// Node indices (tri: 3 used, 4th = first).
    pub nodes: [u32; 4],
    /// Shape-function gradients ∇N_I (1/m), z = 0 in 2D.
    pub grad: [Vector3<f64>; 4],
    /// Volume (m³; area × thickness in 2D).
    pub volume: f64,
    /// Safe characteristic length L_e = 2/√(n Σ|∇N_I|²) (m).
    pub length: f64,
    /// Length used in the bulk viscosity, V^{1/d} (m).
    pub visc_length: f64,
    /// Material index.
    pub material: u32,
    /// Body index.
    pub body: u32,
    /// FEM weight (1 − α in a bridge zone, 1 elsewhere); scales stiffness and mass.
    pub weight: f64,
    /// False once converted to particles: no force, no mass.
    pub active: bool,
    /// Factor on the element's stable step (1, or less in a bridge zone where the lumped
    /// masses ∫ρ(1 − α)N_J fall below the element's stiffness share).
    #[serde(default = "one")]
    pub dt_factor: f64,
}

/// Per-element results of the last force evaluation.
#[derive(Clone, Debug, Default, Serialize, Deserialize)]
pub struct ElementState {
    /// Cauchy stress at the centroid (Pa), elastic part.
    pub stress: Matrix3<f64>,
    /// Volumetric strain tr(ε).
    pub vol_strain: f64,
    /// Bulk-viscosity pressure q (Pa) of the last evaluation.
    pub q: f64,
    /// Stable step of the element (s).
    pub dt: f64,
    /// Strain energy ½Vσ:ε (J).
    pub energy: f64,
    /// Bulk-viscosity work since the previous evaluation (J).
    pub visc_work: f64,
    /// Nodal internal forces of the element (N).
    #[serde(skip)]
    pub force: [Vector3<f64>; 4],
}

/// The finite element part of a world.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct Fem {
    /// 2 or 3.
    pub dim: usize,
    /// Reference node positions (m).
    pub x0: Vec<Vector3<f64>>,
    /// Displacements dⁿ (m).
    pub u: Vec<Vector3<f64>>,
    /// Velocities v^{n−½} (m/s).
    pub v: Vec<Vector3<f64>>,
    /// Internal forces at tⁿ (N).
    pub f_int: Vec<Vector3<f64>>,
    /// External forces at tⁿ (N).
    pub f_ext: Vec<Vector3<f64>>,
    /// Lumped nodal masses (kg).
    pub mass: Vec<f64>,
    /// Fixed nodes (all components held at zero displacement).
    pub fixed: Vec<bool>,
    /// Per-component supports (rollers): component k of node i is held at zero displacement
    /// when `fixed_dof[i][k]`; a node in `fixed` is held in every component regardless.
    #[serde(default)]
    pub fixed_dof: Vec<[bool; 3]>,
    /// Elements.
    pub elems: Vec<Element>,
    /// Element results.
    pub state: Vec<ElementState>,
    /// Materials.
    pub materials: Vec<Elastic>,
    /// Bulk viscosity.
    pub viscosity: BulkViscosity,
    /// Node → element-slot gather (slot = 4·element + local node).
    #[serde(skip)]
    pub gather: Gather,
    /// Per material: 1 / Tresca strength of the conversion trigger (0: never converts); empty
    /// without adaptive bodies. When set, [`Fem::internal_forces`] also records `trigger_peak`.
    #[serde(default)]
    pub trigger_inv: Vec<f64>,
    /// Largest 2√J₂ / strength over the active elements at the last internal-force evaluation
    /// (an upper bound of every element's Tresca ratio), so that the trigger can skip its pass
    /// over the elements while no element is near the switch ratio.
    #[serde(default)]
    pub trigger_peak: f64,
}

/// Geometry of a simplex: gradients, volume (> 0 for either orientation), safe length. `x`
/// holds 3 (tri) or 4 (tet) nodes.
pub fn simplex_geometry(x: &[Vector3<f64>], thickness: f64) -> ([Vector3<f64>; 4], f64, f64) {
    let mut g = [Vector3::zeros(); 4];
    let n = x.len();
    let vol;
    if n == 3 {
        let (a, b, c) = (x[0], x[1], x[2]);
        let area2 = (b.x - a.x) * (c.y - a.y) - (c.x - a.x) * (b.y - a.y);
        // ∇N_I = (y_J − y_K, x_K − x_J)/(2A) for cyclic (I, J, K).
        let idx = [(1, 2), (2, 0), (0, 1)];
        for (i, &(j, k)) in idx.iter().enumerate() {
            g[i] = Vector3::new(x[j].y - x[k].y, x[k].x - x[j].x, 0.0) / area2;
        }
        // The gradients above hold for either orientation; the measure must not change sign
        // (a clockwise triangle would get a negative mass).
        vol = 0.5 * area2.abs() * thickness;
    } else {
        let j = Matrix3::from_columns(&[x[1] - x[0], x[2] - x[0], x[3] - x[0]]);
        let det = j.determinant();
        let jinv_t = j.try_inverse().unwrap_or_else(Matrix3::zeros).transpose();
        // N_1..3 = natural coordinates, N_0 = 1 − Σ; ∇N = J⁻ᵀ ∇_ξ N.
        g[1] = jinv_t.column(0).into();
        g[2] = jinv_t.column(1).into();
        g[3] = jinv_t.column(2).into();
        g[0] = -(g[1] + g[2] + g[3]);
        vol = det.abs() / 6.0;
    }
    let s: f64 = g[..n].iter().map(|v| v.norm_squared()).sum();
    let length = 2.0 / (n as f64 * s).sqrt();
    (g, vol, length)
}

impl Fem {
    /// Builds the FEM part from nodes, cells (3 or 4 nodes used) and per-cell material/body;
    /// thickness applies in 2D.
    pub fn new(
        dim: usize,
        nodes: Vec<Vector3<f64>>,
        cells: &[([usize; 4], u32, u32)],
        materials: Vec<Elastic>,
        thickness: f64,
        viscosity: BulkViscosity,
    ) -> Self {
        let nn = nodes.len();
        let npe = dim + 1;
        let elems: Vec<Element> = cells
            .iter()
            .map(|&(c, mat, body)| {
                let xs: Vec<Vector3<f64>> = c[..npe].iter().map(|&i| nodes[i]).collect();
                let (grad, volume, length) = simplex_geometry(&xs, thickness);
                let visc_length = if dim == 2 {
                    (volume / thickness).sqrt()
                } else {
                    volume.cbrt()
                };
                let mut n4 = [c[0] as u32; 4];
                for k in 0..npe {
                    n4[k] = c[k] as u32;
                }
                Element {
                    nodes: n4,
                    grad,
                    volume,
                    length,
                    visc_length,
                    material: mat,
                    body,
                    weight: 1.0,
                    active: true,
                    dt_factor: 1.0,
                }
            })
            .collect();
        let ne = elems.len();
        let mut fem = Fem {
            dim,
            x0: nodes,
            u: vec![Vector3::zeros(); nn],
            v: vec![Vector3::zeros(); nn],
            f_int: vec![Vector3::zeros(); nn],
            f_ext: vec![Vector3::zeros(); nn],
            mass: vec![0.0; nn],
            fixed: vec![false; nn],
            fixed_dof: vec![[false; 3]; nn],
            elems,
            state: vec![ElementState::default(); ne],
            materials,
            viscosity,
            gather: Gather::default(),
            trigger_inv: vec![],
            trigger_peak: f64::INFINITY,
        };
        fem.rebuild_mass();
        fem.rebuild_gather();
        fem
    }

    /// Nodes per element.
    #[inline]
    pub fn npe(&self) -> usize {
        self.dim + 1
    }

    /// Rebuilds the lumped masses from the active elements: each node gets w ρ V / n.
    pub fn rebuild_mass(&mut self) {
        self.mass.iter_mut().for_each(|m| *m = 0.0);
        let npe = self.npe();
        for e in self.elems.iter().filter(|e| e.active) {
            let me = e.weight * self.materials[e.material as usize].density * e.volume;
            for &n in &e.nodes[..npe] {
                self.mass[n as usize] += me / npe as f64;
            }
        }
    }

    /// Rebuilds the node → element-slot gather from the active elements.
    pub fn rebuild_gather(&mut self) {
        let npe = self.npe();
        let elems = &self.elems;
        let pairs = elems
            .iter()
            .enumerate()
            .filter(|(_, e)| e.active)
            .flat_map(move |(ei, e)| (0..npe).map(move |k| (e.nodes[k] as usize, 4 * ei + k)));
        self.gather = Gather::build(self.x0.len(), pairs);
    }

    /// Drops the slots of elements that were deactivated (`gone`) from the gather: the same
    /// result as [`Fem::rebuild_gather`], without its sort and allocation. Rows before the first
    /// node of `gone` are kept as they are; the rest of the slot list is compacted in place.
    pub fn drop_from_gather(&mut self, gone: &[usize]) {
        let npe = self.npe();
        let Some(first) = gone
            .iter()
            .flat_map(|&e| self.elems[e].nodes[..npe].iter().copied())
            .min()
        else {
            return;
        };
        let rows = self.x0.len();
        let (g, elems) = (&mut self.gather, &self.elems);
        let mut w = g.start[first as usize];
        let mut a = w;
        for r in first as usize..rows {
            let b = g.start[r + 1];
            g.start[r] = w;
            for k in a..b {
                let s = g.slot[k as usize];
                if elems[s as usize / 4].active {
                    g.slot[w as usize] = s;
                    w += 1;
                }
            }
            a = b;
        }
        g.start[rows] = w;
        g.slot.truncate(w as usize);
    }

    /// Computes internal forces (elastic + bulk viscosity) at the current state into `f_int`,
    /// with element stresses, strain energies and stable steps. Returns the bulk-viscosity work
    /// since the previous evaluation (trapezoidal, J, ≥ 0).
    pub fn internal_forces(&mut self, parallel: bool) -> f64 {
        let npe = self.npe();
        let dim = self.dim;
        let (u, v, elems, mats, visc) = (
            &self.u,
            &self.v,
            &self.elems,
            &self.materials,
            self.viscosity,
        );
        par::for_each_mut(parallel, &mut self.state, |ei, st| {
            element_kernel(
                &elems[ei],
                &mats[elems[ei].material as usize],
                visc,
                u,
                v,
                dim,
                npe,
                st,
            )
        });
        let state = &self.state;
        let gather = &self.gather;
        par::for_each_mut(parallel, &mut self.f_int, |n, f| {
            let mut s = Vector3::zeros();
            for &slot in gather.row(n) {
                s += state[slot as usize / 4].force[slot as usize % 4];
            }
            *f = s;
        });
        if self.trigger_inv.is_empty() {
            return self.state.iter().map(|s| s.visc_work).sum();
        }
        // The trigger's bound, in the same pass over the states.
        // max (2√J₂ / strength)² without a square root per element: 2 s:s of the deviator,
        // s:s = σ:σ − (tr σ)²/3.
        let inv = &self.trigger_inv;
        let mut peak2: f64 = 0.0;
        let work = self
            .state
            .iter()
            .zip(&self.elems)
            .map(|(s, e)| {
                if e.active {
                    let m = s.stress.trace();
                    let dev2 = (s.stress.norm_squared() - m * m / 3.0).max(0.0);
                    let w = inv[e.material as usize];
                    peak2 = peak2.max(2.0 * dev2 * w * w);
                }
                s.visc_work
            })
            .sum();
        // The difference from tresca_upper's rounding is far below the trigger's 1e-9 margin
        // (except for stresses whose deviator is ~1e-8 of their mean, far from any trigger).
        self.trigger_peak = peak2.sqrt();
        work
    }

    /// K·du of the active (weighted) elements for a displacement perturbation `du`: the
    /// internal forces of that field with zero velocity, so without bulk viscosity (N).
    pub fn apply_stiffness(&self, du: &[Vector3<f64>]) -> Vec<Vector3<f64>> {
        let npe = self.npe();
        let zero = vec![Vector3::zeros(); du.len()];
        let mut out = vec![Vector3::zeros(); du.len()];
        let mut st = ElementState::default();
        for e in self.elems.iter().filter(|e| e.active) {
            element_kernel(
                e,
                &self.materials[e.material as usize],
                self.viscosity,
                du,
                &zero,
                self.dim,
                npe,
                &mut st,
            );
            for k in 0..npe {
                out[e.nodes[k] as usize] += st.force[k];
            }
        }
        out
    }

    /// [`Fem::apply_stiffness`] of the elements `elems` alone (the active ones among them),
    /// added to `out`.
    pub fn add_stiffness_of(&self, elems: &[u32], du: &[Vector3<f64>], out: &mut [Vector3<f64>]) {
        let npe = self.npe();
        let zero = [Vector3::zeros(); 4];
        let mut st = ElementState::default();
        let mut u = [Vector3::zeros(); 4];
        for &e in elems {
            let el = &self.elems[e as usize];
            if !el.active {
                continue;
            }
            // The kernel reads the element's own nodes only: a local copy renumbered 0..npe.
            let mut local = el.clone();
            local.nodes = [0, 1, 2, if npe == 3 { 0 } else { 3 }];
            for k in 0..npe {
                u[k] = du[el.nodes[k] as usize];
            }
            element_kernel(
                &local,
                &self.materials[el.material as usize],
                self.viscosity,
                &u,
                &zero,
                self.dim,
                npe,
                &mut st,
            );
            for k in 0..npe {
                out[el.nodes[k] as usize] += st.force[k];
            }
        }
    }

    /// Smallest ratio over active elements of the step with the bulk viscosity of the last
    /// evaluation to the undamped one, c/(Q + √(Q² + c²)) (1 without compression).
    pub fn viscous_step_factor(&self) -> f64 {
        self.state
            .iter()
            .zip(&self.elems)
            .filter(|(s, e)| e.active && s.dt.is_finite() && e.length > 0.0)
            .map(|(s, e)| {
                let c = self.materials[e.material as usize].wave_speed;
                (s.dt * c / (e.dt_factor * e.length)).min(1.0)
            })
            .fold(1.0, f64::min)
    }

    /// Smallest element stable step of the last force evaluation (s).
    pub fn stable_dt(&self) -> f64 {
        self.state
            .iter()
            .zip(&self.elems)
            .filter(|(_, e)| e.active)
            .map(|(s, _)| s.dt)
            .fold(f64::INFINITY, f64::min)
    }

    /// Strain energy of the last force evaluation (J).
    pub fn strain_energy(&self) -> f64 {
        self.state.iter().map(|s| s.energy).sum()
    }

    /// Central-difference update with the variable-step form (docs/verification.md STB-8):
    /// v^{n+½} = v^{n−½} + ½(Δt_{n−½} + Δt_{n+½}) aⁿ, d^{n+1} = dⁿ + Δt_{n+½} v^{n+½}.
    /// Returns the kinetic terms of the energy account.
    pub fn update(&mut self, dt_prev: f64, dt: f64) -> Kinetics {
        let half = 0.5 * (dt_prev + dt);
        let mut k = Kinetics::default();
        for i in 0..self.x0.len() {
            let m = self.mass[i];
            if self.fixed[i] || m <= 0.0 {
                self.v[i] = Vector3::zeros();
                continue;
            }
            let mut a = (self.f_ext[i] - self.f_int[i]) / m;
            let mut v_old = self.v[i];
            if let Some(hold) = self.fixed_dof.get(i) {
                for (k, _) in hold.iter().enumerate().filter(|(_, &h)| h) {
                    a[k] = 0.0;
                    v_old[k] = 0.0;
                }
            }
            let v_new = v_old + a * half;
            let du = v_new * dt;
            self.v[i] = v_new;
            self.u[i] += du;
            k.work_left += 0.5 * du.dot(&self.f_ext[i]);
            let vm = v_old + a * (0.5 * dt_prev);
            k.kinetic += 0.5 * m * vm.norm_squared();
            // At the start the consistent v^{−½} is v⁰ − ½Δt a⁰ (half-step start).
            let v_back = if dt_prev == 0.0 {
                v_old - a * (0.5 * dt)
            } else {
                v_old
            };
            k.shadow += 0.5 * m * v_back.dot(&v_new);
        }
        k
    }

    /// ½Σ Δd·f_ext with Δd = Δt v^{n+½} (the right-hand trapezoid term), J.
    pub fn work_right(&self, dt_prev: f64) -> f64 {
        let mut w = 0.0;
        for i in 0..self.x0.len() {
            if !self.fixed[i] {
                w += 0.5 * dt_prev * self.v[i].dot(&self.f_ext[i]);
            }
        }
        w
    }

    /// Kinetic energy with the half-step velocities ½Σ m (v^{n−½})² (J).
    pub fn kinetic_half(&self) -> f64 {
        self.mass
            .iter()
            .zip(&self.v)
            .map(|(m, v)| 0.5 * m * v.norm_squared())
            .sum()
    }

    /// Linear momentum Σ m v^{n−½} (kg·m/s).
    pub fn momentum(&self) -> Vector3<f64> {
        self.mass.iter().zip(&self.v).map(|(m, v)| *m * v).sum()
    }

    /// First non-finite node, if any: (node, what).
    pub fn non_finite(&self) -> Option<(usize, &'static str)> {
        for i in 0..self.x0.len() {
            if !self.u[i].iter().all(|c| c.is_finite()) {
                return Some((i, "displacement"));
            }
            if !self.v[i].iter().all(|c| c.is_finite()) {
                return Some((i, "velocity"));
            }
        }
        None
    }

    /// Number of active elements.
    pub fn active_elements(&self) -> usize {
        self.elems.iter().filter(|e| e.active).count()
    }
}

/// Kinetic terms of one update, for the energy account.
#[derive(Clone, Copy, Debug, Default)]
pub struct Kinetics {
    /// ½Σ Δd·f_extⁿ, the left half of the trapezoidal external work of this step (J).
    pub work_left: f64,
    /// Kinetic energy at tⁿ with vⁿ = v^{n−½} + ½Δt_{n−½}aⁿ (J).
    pub kinetic: f64,
    /// ½Σ m v^{n−½}·v^{n+½} (J): with it, central differences conserve
    /// kinetic + ½dᵀKd exactly for linear systems and balance the trapezoidal work exactly.
    pub shadow: f64,
}

impl std::ops::AddAssign for Kinetics {
    fn add_assign(&mut self, o: Kinetics) {
        self.work_left += o.work_left;
        self.kinetic += o.kinetic;
        self.shadow += o.shadow;
    }
}

/// Smallest and largest principal values (σ₃, σ₁) of a symmetric stress (of the full 3×3
/// tensor, so the out-of-plane σ_zz of plane strain counts).
pub fn principal_extremes(s: &Matrix3<f64>) -> (f64, f64) {
    if s[(0, 2)] == 0.0 && s[(1, 2)] == 0.0 && s[(2, 0)] == 0.0 && s[(2, 1)] == 0.0 {
        // In-plane block and σ_zz (every 2D stress): closed form, c ± r and σ_zz.
        let c = 0.5 * (s[(0, 0)] + s[(1, 1)]);
        let r = (0.25 * (s[(0, 0)] - s[(1, 1)]).powi(2) + s[(0, 1)] * s[(1, 0)]).sqrt();
        let z = s[(2, 2)];
        return ((c - r).min(z), (c + r).max(z));
    }
    let e = s.symmetric_eigenvalues();
    let (mut lo, mut hi) = (e[0], e[0]);
    for k in 1..3 {
        lo = lo.min(e[k]);
        hi = hi.max(e[k]);
    }
    (lo, hi)
}

/// Tresca equivalent stress max|σ_i − σ_j| of a symmetric stress (principal values of the
/// full 3×3 tensor, so the out-of-plane σ_zz of plane strain counts).
pub fn tresca(s: &Matrix3<f64>) -> f64 {
    let (lo, hi) = principal_extremes(s);
    hi - lo
}

/// Upper bound of [`tresca`]: 2√J₂ (J₂ = ½ s:s of the deviator), since σ₁ − σ₃ ≤ 2√J₂ for
/// every stress (equality for pure shear). Cheap, to skip the eigenvalues of elements far
/// from a threshold.
pub fn tresca_upper(s: &Matrix3<f64>) -> f64 {
    let m = s.trace() / 3.0;
    let d = s - Matrix3::identity() * m;
    (2.0 * d.norm_squared()).sqrt()
}

/// Mean stress σ_m = tr σ / 3 and √J₂ of a symmetric stress, for cheap bounds of principal
/// values: the largest deviatoric principal value is at most (2/√3)√J₂ (equality for
/// uniaxial tension), the middle one at most √(J₂/3) in magnitude.
pub fn mean_and_sqrt_j2(s: &Matrix3<f64>) -> (f64, f64) {
    let m = s.trace() / 3.0;
    let d = s - Matrix3::identity() * m;
    (m, (0.5 * d.norm_squared()).sqrt())
}

#[allow(clippy::too_many_arguments)]
#[inline]
fn element_kernel(
    e: &Element,
    m: &Elastic,
    visc: BulkViscosity,
    u: &[Vector3<f64>],
    v: &[Vector3<f64>],
    dim: usize,
    npe: usize,
    st: &mut ElementState,
) {
    if !e.active {
        st.force = [Vector3::zeros(); 4];
        st.energy = 0.0;
        st.visc_work = 0.0;
        st.dt = f64::INFINITY;
        return;
    }
    // Displacement and velocity gradients from values relative to the first node (Σ∇N_I = 0),
    // so that a rigid translation gives exactly zero strain in floating point.
    let mut h = Matrix3::zeros(); // ∂u/∂x
    let mut hv = Matrix3::zeros(); // ∂v/∂x
    let n0 = e.nodes[0] as usize;
    for k in 1..npe {
        let n = e.nodes[k] as usize;
        h += (u[n] - u[n0]) * e.grad[k].transpose();
        hv += (v[n] - v[n0]) * e.grad[k].transpose();
    }
    let eps = 0.5 * (h + h.transpose());
    let sig = m.stress(&eps, dim);
    let rate_v = hv.trace();
    let c = m.wave_speed;
    let l = e.visc_length;
    let (q, qq) = if rate_v < 0.0 {
        (
            m.density * l * (visc.quadratic * l * rate_v * rate_v - visc.linear * c * rate_v),
            visc.linear * c + visc.quadratic * l * rate_v.abs(),
        )
    } else {
        (0.0, 0.0)
    };
    let mut s_tot = sig;
    for k in 0..dim {
        s_tot[(k, k)] -= q;
    }
    let wv = e.weight * e.volume;
    for k in 0..4 {
        st.force[k] = if k < npe {
            s_tot * e.grad[k] * wv
        } else {
            Vector3::zeros()
        };
    }
    // Element stable step with bulk viscosity (LS-DYNA form): Δt = L/(Q + √(Q² + c²)).
    st.dt = e.dt_factor * e.length / (qq + (qq * qq + c * c).sqrt());
    let ev = eps.trace();
    // Bulk viscosity work Δd·f_visc = −½(qⁿ + qⁿ⁺¹) w V Δε_v (trapezoidal in time).
    st.visc_work = -0.5 * (st.q + q) * wv * (ev - st.vol_strain);
    st.q = q;
    st.vol_strain = ev;
    st.energy = 0.5 * wv * sig.dot(&eps);
    st.stress = sig;
}

fn one() -> f64 {
    1.0
}
