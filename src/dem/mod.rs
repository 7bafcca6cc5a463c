//! Discrete elements: rigid discs (2D, of the scene's thickness) and spheres (3D) with linear
//! normal and tangential springs, a normal dashpot, Coulomb friction, and cohesive bonds that
//! break for good. This file holds the particle state and its topology (bonds, neighbour
//! pairs, walls), the neighbour-list rebuild, the central-difference update and the bond
//! failures; the contact law is in `law`, the force pass (one slot per bond or pair, gathered
//! per particle in a fixed order) in `forces`, the stable-step bound in `stability`, the
//! neighbour search in `grid` (a Verlet list), particle–face contact in `face_contact`.
//! Stiffnesses come from the material's E, ν through the lattice relations (`lattice`);
//! packings are generated inside a mesh (`packing`).

pub mod face_contact;
mod forces;
pub mod grid;
pub mod lattice;
mod law;
pub mod packing;
mod stability;
mod supports;

use crate::par::Gather;
use grid::min_image;
pub(crate) use law::wall_pair;
pub use law::{out_of_reach, pair_force, series, Law};
use nalgebra::Vector3;
use serde::{Deserialize, Serialize};
pub use supports::{support_of_woken, WokenSupport};

/// How the normal dashpot behaves at the end of a contact (docs/verification.md §2.1).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "snake_case")]
pub enum Dashpot {
    /// The total normal force is clipped at zero: no attraction (force-free end).
    #[default]
    NoTension,
    /// The dashpot may pull until the overlap returns to zero (overlap-end convention).
    OverlapEnd,
}

/// Contact properties of a particle material.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct ContactMaterial {
    /// Coulomb friction coefficient μ.
    pub friction: f64,
    /// Normal damping ratio ζ = c_n / (2√(m_eff k_n)).
    pub damping_ratio: f64,
}

/// A cohesive bond between two particles; once broken it acts as a compression-only contact
/// with friction between the same two particles.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct Bond {
    /// First particle.
    pub i: u32,
    /// Second particle.
    pub j: u32,
    /// Normal stiffness k_n (N/m).
    pub kn: f64,
    /// Tangential stiffness k_T (N/m).
    pub ks: f64,
    /// Normal damping coefficient c_n (N·s/m).
    pub cn: f64,
    /// Friction coefficient once broken.
    pub mu: f64,
    /// Tensile strength R_n (N).
    pub rn: f64,
    /// Shear strength R_T (N).
    pub rt: f64,
    /// Rest length (m).
    pub l0: f64,
    /// Tangential spring force on particle i (N), incremental.
    pub ft: Vector3<f64>,
    /// Normal elongation (bonds) or overlap (broken) at the last evaluation (m).
    pub gap: f64,
    /// Normal damping force of the last evaluation (N).
    pub fd: f64,
    /// Broken for good.
    pub broken: bool,
    /// Weight in a bridge zone (1 − α of the FEM side); 1 elsewhere.
    pub weight: f64,
}

/// A contact candidate from the neighbour list (not bonded), with its tangential history.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct Pair {
    /// First particle (i < j).
    pub i: u32,
    /// Second particle.
    pub j: u32,
    /// Tangential spring force on particle i (N).
    pub ft: Vector3<f64>,
    /// Overlap at the last evaluation (m), negative when apart.
    pub gap: f64,
    /// Normal damping force of the last evaluation (N).
    pub fd: f64,
}

/// A rigid plane wall: particles on the side of `normal` are pushed out of it.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct Wall {
    /// A point of the plane (m).
    pub point: Vector3<f64>,
    /// Unit normal, pointing into the particle side.
    pub normal: Vector3<f64>,
    /// Friction coefficient.
    pub friction: f64,
    /// Normal damping ratio.
    pub damping_ratio: f64,
    /// Tangential history per particle (N).
    pub ft: Vec<Vector3<f64>>,
    /// Overlap per particle at the last evaluation (m).
    pub gap: Vec<f64>,
    /// Damping force per particle at the last evaluation (N).
    pub fd: Vec<f64>,
}

/// Result of one pair's force evaluation, gathered per particle afterwards.
#[derive(Clone, Copy, Debug, Default)]
pub struct PairOut {
    /// Force on particle i (N); particle j gets −f.
    pub f: Vector3<f64>,
    /// Torque on i (N·m).
    pub ti: Vector3<f64>,
    /// Torque on j (N·m).
    pub tj: Vector3<f64>,
    /// Stored spring energy (J).
    pub stored: f64,
    /// Energy dissipated by the dashpot since the last evaluation (J).
    pub dissipated: f64,
    /// Energy dissipated by friction since the last evaluation (J).
    pub friction: f64,
    /// 0: intact; 1: breaks in tension; 2: breaks in shear.
    pub breaks: u8,
}

/// What one force evaluation returns besides the forces.
#[derive(Clone, Debug, Default)]
pub struct ForceResult {
    /// Stored spring energy of bonds, contacts and walls (J).
    pub stored: f64,
    /// Dashpot work since the last evaluation (J).
    pub damping: f64,
    /// Friction work since the last evaluation (J).
    pub friction: f64,
    /// Bonds that reached their strength: (bond index, 1 tension / 2 shear), applied at the end
    /// of the subcycle.
    pub breaks: Vec<(usize, u8)>,
}

/// Counters of bond failures.
#[derive(Clone, Debug, Default, Serialize, Deserialize)]
pub struct BondStats {
    /// Bonds at build time.
    pub initial: usize,
    /// Broken in tension.
    pub tension: usize,
    /// Broken in shear.
    pub shear: usize,
}

/// The discrete element part of a world.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct Dem {
    /// 2 or 3.
    pub dim: usize,
    /// Positions (m), f64.
    pub x: Vec<Vector3<f64>>,
    /// Reference positions (m), for displacements.
    pub x_ref: Vec<Vector3<f64>>,
    /// Velocities v^{n−½} (m/s).
    pub v: Vec<Vector3<f64>>,
    /// Angular velocities ω^{n−½} (rad/s); only z in 2D.
    pub w: Vec<Vector3<f64>>,
    /// External forces (N).
    pub f_ext: Vec<Vector3<f64>>,
    /// Contact + bond forces of the last evaluation (N).
    pub f: Vec<Vector3<f64>>,
    /// Torques of the last evaluation (N·m).
    pub t: Vec<Vector3<f64>>,
    /// Radii (m).
    pub radius: Vec<f64>,
    /// Masses (kg).
    pub mass: Vec<f64>,
    /// Moments of inertia (kg·m²): ½mR² (disc), ⅖mR² (sphere).
    pub inertia: Vec<f64>,
    /// Contact normal stiffness of each particle (N/m), combined in series for a pair.
    pub kn: Vec<f64>,
    /// Contact tangential stiffness of each particle (N/m).
    pub ks: Vec<f64>,
    /// Contact material index.
    pub material: Vec<u32>,
    /// Body index.
    pub body: Vec<u32>,
    /// Held in place (translation and rotation).
    pub fixed: Vec<bool>,
    /// Rotation locked.
    pub rot_fixed: Vec<bool>,
    /// Translation components held by a partial support (a roller, a symmetry plane), indexed
    /// like the particles; shorter than them (empty without such supports) where the last
    /// particles hold none. [`Dem::update`] keeps these velocity components at zero; the
    /// rotation stays free. `fixed` holds every component and the rotation.
    pub fixed_dof: Vec<[bool; 3]>,
    /// Kinematics imposed from outside (bridge-zone slaves of the FE field): not integrated.
    pub slave: Vec<bool>,
    /// Extra Gershgorin row sums per particle from penalty ties (1/s²); empty when none.
    pub tie_row: Vec<f64>,
    /// Bonds broken since the adaptive conversion last looked (it refreshes the ties of their
    /// ends).
    #[serde(default)]
    pub broken_since: Vec<u32>,
    /// Stepped (false for dormant particles of an adaptive body).
    pub active: Vec<bool>,
    /// Contact materials.
    pub materials: Vec<ContactMaterial>,
    /// Normal damping rate γ_n per contact material (1/s), adding c_n = γ_n m_eff (mean of
    /// the two materials) to a contact's dashpot; empty when no material has one.
    #[serde(default)]
    pub contact_gamma: Vec<f64>,
    /// Bonds.
    pub bonds: Vec<Bond>,
    /// Bond failure counters.
    pub bond_stats: BondStats,
    /// Neighbour pairs (contact candidates).
    pub pairs: Vec<Pair>,
    /// Rigid walls.
    pub walls: Vec<Wall>,
    /// Verlet skin (m).
    pub skin: f64,
    /// Periodic box lengths (0 = not periodic along that axis) (m). Branches use the minimum
    /// image, so a periodic length must exceed twice the interaction reach (2 r_max + skin):
    /// in a shorter box a pair's further images are not seen.
    pub period: Vector3<f64>,
    /// Origin of the periodic box (m).
    pub origin: Vector3<f64>,
    /// Dashpot convention.
    pub dashpot: Dashpot,
    /// Positions at the last neighbour rebuild.
    pub x_build: Vec<Vector3<f64>>,
    /// Whether rotation is integrated (some tangential stiffness or friction exists).
    pub rotation: bool,
    /// Stable step of the current pair set (s), from the Gershgorin bound.
    pub dt_stable: f64,
    /// Gershgorin bound of ω_max² over the contacts alone at the last rebuild
    /// ([`Dem::contact_omega2`]).
    #[serde(default)]
    pub contact_w2: f64,
    /// Damped stable-step factor at the last rebuild ([`Dem::damping_step_factor`]).
    #[serde(default = "unit")]
    pub damp_factor: f64,
    /// Particle → slot gather: slot = 2·k + side, k over bonds then pairs.
    #[serde(skip)]
    pub gather: Gather,
    /// Pair results of the last evaluation (bonds first, then pairs); the serial pass
    /// ([`Dem::forces`] with `parallel` false) fills the bond part only.
    #[serde(skip)]
    pub out: Vec<PairOut>,
    /// Scratch: velocities and spins predicted at tⁿ for the dashpots (see
    /// [`Dem::predicted_velocities`]), kept to reuse the allocation.
    #[serde(skip)]
    pub v_now: Vec<[Vector3<f64>; 2]>,
    /// Number of neighbour-list rebuilds.
    pub rebuilds: u64,
}

impl Dem {
    /// An empty DEM of dimension `dim`.
    pub fn new(dim: usize) -> Self {
        Dem {
            dim,
            x: vec![],
            x_ref: vec![],
            v: vec![],
            w: vec![],
            f_ext: vec![],
            f: vec![],
            t: vec![],
            radius: vec![],
            mass: vec![],
            inertia: vec![],
            kn: vec![],
            ks: vec![],
            material: vec![],
            body: vec![],
            fixed: vec![],
            rot_fixed: vec![],
            fixed_dof: vec![],
            slave: vec![],
            tie_row: vec![],
            broken_since: vec![],
            active: vec![],
            materials: vec![],
            contact_gamma: vec![],
            bonds: vec![],
            bond_stats: BondStats::default(),
            pairs: vec![],
            walls: vec![],
            skin: 0.0,
            period: Vector3::zeros(),
            origin: Vector3::zeros(),
            dashpot: Dashpot::NoTension,
            x_build: vec![],
            rotation: false,
            dt_stable: f64::INFINITY,
            contact_w2: 0.0,
            damp_factor: 1.0,
            gather: Gather::default(),
            out: vec![],
            v_now: vec![],
            rebuilds: 0,
        }
    }

    /// Adds a particle; returns its index.
    #[allow(clippy::too_many_arguments)]
    pub fn add_particle(
        &mut self,
        x: Vector3<f64>,
        radius: f64,
        mass: f64,
        kn: f64,
        ks: f64,
        material: u32,
        body: u32,
    ) -> usize {
        let inertia = if self.dim == 2 { 0.5 } else { 0.4 } * mass * radius * radius;
        self.x.push(x);
        self.x_ref.push(x);
        self.v.push(Vector3::zeros());
        self.w.push(Vector3::zeros());
        self.f_ext.push(Vector3::zeros());
        self.f.push(Vector3::zeros());
        self.t.push(Vector3::zeros());
        self.radius.push(radius);
        self.mass.push(mass);
        self.inertia.push(inertia);
        self.kn.push(kn);
        self.ks.push(ks);
        self.material.push(material);
        self.body.push(body);
        self.fixed.push(false);
        self.rot_fixed.push(false);
        self.slave.push(false);
        self.active.push(true);
        self.x.len() - 1
    }

    /// Holds the translation components `mask` of particle `i` (added to those it holds):
    /// their velocity is zeroed now and kept at zero by [`Dem::update`].
    pub fn hold_components(&mut self, i: usize, mask: [bool; 3]) {
        if !mask.iter().any(|&m| m) {
            return;
        }
        if self.fixed_dof.len() <= i {
            self.fixed_dof.resize(i + 1, [false; 3]);
        }
        for k in (0..3).filter(|&k| mask[k]) {
            self.fixed_dof[i][k] = true;
            self.v[i][k] = 0.0;
        }
    }

    /// The translation components particle `i` holds by a partial support (all false
    /// without one; a `fixed` particle holds everything regardless).
    pub fn held_components(&self, i: usize) -> [bool; 3] {
        self.fixed_dof.get(i).copied().unwrap_or_default()
    }

    /// Number of particles.
    pub fn len(&self) -> usize {
        self.x.len()
    }

    /// True when there are no particles.
    pub fn is_empty(&self) -> bool {
        self.x.is_empty()
    }

    /// Touching neighbour pairs (overlap > 0 at the last force evaluation; bonds not counted).
    pub fn touching(&self) -> usize {
        self.pairs.iter().filter(|p| p.gap > 0.0).count()
    }

    /// Number of active particles.
    pub fn active_count(&self) -> usize {
        self.active.iter().filter(|&&a| a).count()
    }

    /// Branch vector x_j − x_i (minimum image on periodic axes).
    #[inline]
    pub fn branch(&self, i: usize, j: usize) -> Vector3<f64> {
        min_image(self.x[j] - self.x[i], &self.period)
    }

    /// Contact law of two particles (series springs, mean friction and damping ratio).
    #[inline]
    pub fn contact_law(&self, i: usize, j: usize) -> Law {
        let kn = series(self.kn[i], self.kn[j]);
        let ks = series(self.ks[i], self.ks[j]);
        let (mi, mj) = (
            &self.materials[self.material[i] as usize],
            &self.materials[self.material[j] as usize],
        );
        let zeta = 0.5 * (mi.damping_ratio + mj.damping_ratio);
        let (ma, mb) = (self.mass[i], self.mass[j]);
        let meff = if ma == mb {
            0.5 * ma
        } else {
            ma * mb / (ma + mb)
        };
        let mut cn = if zeta > 0.0 {
            2.0 * zeta * (meff * kn).sqrt()
        } else {
            0.0
        };
        if !self.contact_gamma.is_empty() {
            let g = 0.5
                * (self.contact_gamma[self.material[i] as usize]
                    + self.contact_gamma[self.material[j] as usize]);
            cn += g * meff;
        }
        Law {
            kn,
            ks,
            cn,
            mu: Some(0.5 * (mi.friction + mj.friction)),
            tension: false,
        }
    }

    /// Decides whether rotation must be integrated: some tangential spring or friction acts.
    pub fn update_rotation_flag(&mut self) {
        let tangential = self.ks.iter().any(|&k| k > 0.0) || self.bonds.iter().any(|b| b.ks > 0.0);
        self.rotation = tangential;
    }

    /// Rebuilds the neighbour list if the largest displacement since the last build exceeds
    /// half the skin (or `force`), carrying the tangential history of surviving pairs, and
    /// refreshes the gather and the stable step. Returns whether it rebuilt.
    pub fn maybe_rebuild(&mut self, force: bool) -> bool {
        if !force && self.x_build.len() == self.x.len() {
            let lim = 0.25 * self.skin * self.skin;
            let moved = self
                .x
                .iter()
                .zip(&self.x_build)
                .zip(&self.active)
                .any(|((a, b), &act)| act && (a - b).norm_squared() > lim);
            if !moved {
                return false;
            }
        }
        self.rebuild();
        true
    }

    /// Unconditional neighbour-list rebuild (also refreshes the rotation flag, on which the
    /// stable step depends).
    pub fn rebuild(&mut self) {
        self.update_rotation_flag();
        // Bonded pairs are handled by the bond list (intact or broken).
        let n = self.x.len();
        let mut adj: Vec<Vec<u32>> = vec![Vec::new(); n];
        for b in &self.bonds {
            let (i, j) = (b.i.min(b.j), b.i.max(b.j));
            adj[i as usize].push(j);
        }
        for a in adj.iter_mut() {
            a.sort_unstable();
        }
        let found = grid::find_pairs(
            &self.x,
            &self.radius,
            &self.active,
            self.skin,
            self.dim,
            &self.period,
            &self.origin,
            |i, j| {
                let (a, b) = if i < j { (i, j) } else { (j, i) };
                adj[a].binary_search(&(b as u32)).is_ok()
            },
        );
        // Merge with the old list (both sorted by (i, j)) to keep the tangential history.
        let old = std::mem::take(&mut self.pairs);
        let mut k = 0;
        let mut pairs = Vec::with_capacity(found.len());
        for (i, j) in found {
            while k < old.len() && (old[k].i, old[k].j) < (i, j) {
                k += 1;
            }
            if k < old.len() && (old[k].i, old[k].j) == (i, j) {
                pairs.push(old[k].clone());
            } else {
                pairs.push(Pair {
                    i,
                    j,
                    ft: Vector3::zeros(),
                    gap: 0.0,
                    fd: 0.0,
                });
            }
        }
        self.pairs = pairs;
        self.x_build = self.x.clone();
        self.rebuilds += 1;
        self.rebuild_gather();
        self.dt_stable = self.gershgorin_dt();
        self.contact_w2 = self.contact_omega2();
        self.damp_factor = self.damping_step_factor();
    }

    /// Rebuilds the particle → slot gather for the current bonds and pairs.
    pub fn rebuild_gather(&mut self) {
        let nb = self.bonds.len();
        let bonds = &self.bonds;
        let pairs = &self.pairs;
        let it = bonds
            .iter()
            .map(|b| (b.i, b.j))
            .chain(pairs.iter().map(|p| (p.i, p.j)))
            .enumerate()
            .flat_map(|(k, (i, j))| [(i as usize, 2 * k), (j as usize, 2 * k + 1)]);
        self.gather = Gather::build(self.x.len(), it);
        self.out = vec![PairOut::default(); nb + pairs.len()];
    }

    /// Central-difference update of translation and rotation (variable-step form). Returns the
    /// kinetic terms of the energy account (translational + rotational).
    pub fn update(&mut self, dt_prev: f64, dt: f64) -> crate::fem::Kinetics {
        let half = 0.5 * (dt_prev + dt);
        let mut k = crate::fem::Kinetics::default();
        let dim2 = self.dim == 2;
        for i in 0..self.x.len() {
            if !self.active[i] {
                continue;
            }
            let m = self.mass[i];
            if self.slave[i] {
                continue;
            }
            if self.fixed[i] {
                self.v[i] = Vector3::zeros();
                self.w[i] = Vector3::zeros();
                continue;
            }
            let mut a = (self.f[i] + self.f_ext[i]) / m;
            let mut v_old = self.v[i];
            if let Some(hold) = self.fixed_dof.get(i) {
                // A partial support: the held components neither accelerate nor move (as
                // `Fem::update` does for `fixed_dof`).
                for k in (0..3).filter(|&k| hold[k]) {
                    a[k] = 0.0;
                    v_old[k] = 0.0;
                }
            }
            let v_new = v_old + a * half;
            let mut du = v_new * dt;
            if dim2 {
                du.z = 0.0;
            }
            self.v[i] = v_new;
            self.x[i] += du;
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
            if self.rotation && !self.rot_fixed[i] {
                let ii = self.inertia[i];
                let w_old = self.w[i];
                let alpha = self.t[i] / ii;
                let mut w_new = w_old + alpha * half;
                if dim2 {
                    w_new.x = 0.0;
                    w_new.y = 0.0;
                }
                self.w[i] = w_new;
                let mut wm = w_old + alpha * (0.5 * dt_prev);
                if dim2 {
                    wm.x = 0.0;
                    wm.y = 0.0;
                }
                k.kinetic += 0.5 * ii * wm.norm_squared();
                let w_back = if dt_prev == 0.0 {
                    w_old - alpha * (0.5 * dt)
                } else {
                    w_old
                };
                k.shadow += 0.5 * ii * w_back.dot(&w_new);
            } else if self.rot_fixed[i] {
                // Locked rotation is held at zero (a spin left on it would drive its contacts).
                self.w[i] = Vector3::zeros();
            }
        }
        k
    }

    /// ½Σ Δd·f_ext with Δd = Δt_prev v^{n+½} (right-hand trapezoid term), J.
    pub fn work_right(&self, dt_prev: f64) -> f64 {
        let mut w = 0.0;
        for i in 0..self.x.len() {
            if self.active[i] && !self.fixed[i] && !self.slave[i] {
                w += 0.5 * dt_prev * self.v[i].dot(&self.f_ext[i]);
            }
        }
        w
    }

    /// Applies the queued bond failures at the end of a subcycle of length `dt` (positions at
    /// tⁿ⁺¹, velocities v^{n+½}); returns the energy that leaves with the bonds (J). In the
    /// trapezoidal account the bond's force at tⁿ still did work over the step, so the energy
    /// released is its stored energy at tⁿ plus that half-step work:
    /// S(tⁿ) + ½T Δl + ½F_T·Δu_T (T the tension, Δl the elongation over the step, Δu_T the
    /// tangential increment at the contact point); a bond failing in compression keeps its
    /// normal part in the contact that replaces it.
    pub fn apply_breaks(&mut self, breaks: &[(usize, u8)], dt: f64) -> f64 {
        let mut released = 0.0;
        for &(k, mode) in breaks {
            if self.bonds[k].broken {
                continue;
            }
            let (i, j) = (self.bonds[k].i as usize, self.bonds[k].j as usize);
            let d = min_image(self.x[j] - self.x[i], &self.period);
            let len = d.norm();
            let n = d / len;
            let (ri, rj) = (self.radius[i], self.radius[j]);
            let ai = len * ri / (ri + rj);
            let vrel = (self.v[j] + self.w[j].cross(&(-(len - ai) * n)))
                - (self.v[i] + self.w[i].cross(&(ai * n)));
            let vt = vrel - vrel.dot(&n) * n;
            let b = &mut self.bonds[k];
            let kw = b.kn * b.weight;
            let tension = -kw * b.gap;
            let dl = len - (b.l0 - b.gap);
            // In compression the contact that replaces the bond keeps the normal spring energy
            // (same stiffness, overlap = compression for touching lattice bonds).
            let mut el = if b.gap > 0.0 {
                0.0
            } else {
                0.5 * kw * b.gap * b.gap + 0.5 * tension * dl
            };
            if b.ks > 0.0 && b.weight > 0.0 {
                el += 0.5 * b.ft.norm_squared() / (b.ks * b.weight) + 0.5 * b.ft.dot(&(vt * dt));
            }
            released += el;
            self.broken_since.push(k as u32);
            let b = &mut self.bonds[k];
            b.broken = true;
            b.ft = Vector3::zeros();
            b.fd = 0.0;
            // From now on the gap is the contact overlap r_i + r_j − L.
            b.gap = ri + rj - len;
            if mode == 1 {
                self.bond_stats.tension += 1;
            } else {
                self.bond_stats.shear += 1;
            }
        }
        released
    }

    /// Linear momentum Σ m v (kg·m/s) of active particles.
    pub fn momentum(&self) -> Vector3<f64> {
        (0..self.x.len())
            .filter(|&i| self.active[i])
            .map(|i| self.mass[i] * self.v[i])
            .sum()
    }

    /// Angular momentum about the origin Σ (x × m v + I ω) of active particles.
    pub fn angular_momentum(&self) -> Vector3<f64> {
        (0..self.x.len())
            .filter(|&i| self.active[i])
            .map(|i| self.x[i].cross(&(self.mass[i] * self.v[i])) + self.inertia[i] * self.w[i])
            .sum()
    }

    /// First non-finite particle, if any.
    pub fn non_finite(&self) -> Option<(usize, &'static str)> {
        for i in 0..self.x.len() {
            if !self.x[i].iter().all(|c| c.is_finite()) {
                return Some((i, "position"));
            }
            if !self.v[i].iter().all(|c| c.is_finite()) {
                return Some((i, "velocity"));
            }
            if !self.w[i].iter().all(|c| c.is_finite()) {
                return Some((i, "angular velocity"));
            }
        }
        None
    }
}

fn unit() -> f64 {
    1.0
}
