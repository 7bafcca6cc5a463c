//! Discrete elements: rigid discs (2D, of the scene's thickness) and spheres (3D) with linear
//! normal and tangential springs, a normal dashpot, Coulomb friction, and cohesive bonds that
//! break for good. In the step this module finds neighbour pairs (a Verlet list, `grid`),
//! computes pair forces in parallel (one slot per bond or pair) and gathers them per particle in
//! a fixed order, integrates translation and rotation by central differences, and keeps its part
//! of the energy account. Stiffnesses come from the material's E, ν through the lattice
//! relations (`lattice`); packings are generated inside a mesh (`packing`).

pub mod face_contact;
pub mod grid;
pub mod lattice;
pub mod packing;

use crate::par::{self, Gather};
use grid::min_image;
use nalgebra::Vector3;
use serde::{Deserialize, Serialize};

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
    /// Kinematics imposed from outside (bridge-zone slaves of the FE field): not integrated.
    pub slave: Vec<bool>,
    /// Extra Gershgorin row sums per particle from penalty ties (1/s²); empty when none.
    pub tie_row: Vec<f64>,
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

/// Slots per partial sum of the energy terms (both force passes sum the same chunks in the
/// same order, so their totals agree bit for bit).
const ENERGY_CHUNK: usize = 4096;

/// Normal and tangential contact law shared by bonds and contacts.
pub struct Law {
    /// k_n (N/m).
    pub kn: f64,
    /// k_T (N/m).
    pub ks: f64,
    /// c_n (N·s/m).
    pub cn: f64,
    /// Friction μ (Coulomb limit μF_n), or None for a bond (no limit).
    pub mu: Option<f64>,
    /// Tension allowed (intact bond).
    pub tension: bool,
}

/// Normal force (positive repels) and its elastic part for an overlap δ (bonds: L0 − L) and a
/// relative normal velocity `vn` at tⁿ (separating > 0); `h` is the step the force acts over.
///
/// The dashpot is second-order accurate and independent of where contact starts and ends
/// within a step (docs/verification.md §2.1): `vn` is the velocity predicted at tⁿ,
/// v^{n−½} + ½Δt aⁿ⁻¹ (with the half-step velocity alone, t_c and e are only first order), and
/// at the contact boundary the dashpot force is weighted by the fraction of the step's impulse
/// interval [tⁿ − h/2, tⁿ + h/2] that lies in contact, w = clamp(½ + δ/(|vn| h), 0, 1), δ
/// being linear in time over the step (a plain on/off switch at δ = 0 makes e depend on the
/// phase of the contact start by up to ζω0Δt/e). Intact bonds (tension) are always in contact.
#[inline]
fn normal_force(law: &Law, delta: f64, vn: f64, h: f64, dashpot: Dashpot) -> (f64, f64) {
    if law.tension {
        let f_el = law.kn * delta;
        return (f_el - law.cn * vn, f_el);
    }
    let f_el = law.kn * delta.max(0.0);
    let s = vn.abs() * h;
    let w = if s > 0.0 {
        (0.5 + delta / s).clamp(0.0, 1.0)
    } else if delta > 0.0 {
        1.0
    } else {
        0.0
    };
    let mut fn_ = f_el - w * law.cn * vn;
    if dashpot == Dashpot::NoTension {
        fn_ = fn_.max(0.0);
    }
    (fn_, f_el)
}

/// Whether a compression-only contact with overlap δ (≤ 0: apart) and relative normal velocity
/// `vn` at tⁿ is outside the dashpot's boundary ramp of [`normal_force`], so that it exerts no
/// force over the step `h`.
#[inline]
pub fn out_of_reach(delta: f64, vn: f64, h: f64) -> bool {
    delta <= 0.0 && delta <= -0.5 * vn.abs() * h
}

/// One pair evaluation. `d` is the branch vector x_j − x_i, `vel` = [v_i, ω_i, v_j, ω_j] the
/// half-step velocities v^{n−½} (tangential increments), `vel_now` the same predicted at tⁿ
/// (dashpot), `overlap` the normal spring compression δ (contacts: r_i + r_j − L; bonds:
/// L0 − L, negative in tension), `dt_prev` the step that brought the pair here. Updates the
/// tangential history and the stored gap/damping force; returns the result slot.
#[allow(clippy::too_many_arguments)]
#[inline]
pub fn pair_force(
    law: &Law,
    d: Vector3<f64>,
    ri: f64,
    rj: f64,
    vel: [Vector3<f64>; 4],
    vel_now: [Vector3<f64>; 4],
    overlap: f64,
    dt_prev: f64,
    dashpot: Dashpot,
    ft: &mut Vector3<f64>,
    gap_prev: &mut f64,
    fd_prev: &mut f64,
) -> PairOut {
    pair_force_len(
        law,
        (d, d.norm()),
        ri,
        rj,
        vel,
        vel_now,
        overlap,
        dt_prev,
        dashpot,
        (ft, gap_prev, fd_prev),
    )
}

/// [`pair_force`] with the branch length |d| already known.
#[allow(clippy::too_many_arguments)]
#[inline(always)]
fn pair_force_len(
    law: &Law,
    (d, len): (Vector3<f64>, f64),
    ri: f64,
    rj: f64,
    vel: [Vector3<f64>; 4],
    vel_now: [Vector3<f64>; 4],
    overlap: f64,
    dt_prev: f64,
    dashpot: Dashpot,
    (ft, gap_prev, fd_prev): (&mut Vector3<f64>, &mut f64, &mut f64),
) -> PairOut {
    let [vi, wi, vj, wj] = vel;
    // Reciprocals: one division per normalisation instead of three.
    let n = d * (1.0 / len);
    // Lever arms summing to the distance, so angular momentum is conserved exactly.
    let fi_arm = ri / (ri + rj);
    let ai = len * fi_arm;
    let aj = len - ai;
    // Contact-point velocity: the half-step velocities belong to t^{n−½}, where the branch is
    // d − ½Δt(v_j − v_i); the rolling terms ω × a n use that mid-step geometry. With the
    // end-of-step normal they are first-order wrong, and a spinning bonded pair (spin along
    // the bond, tilting) gains energy without bound at a quarter of the critical step.
    let dm = d - (vj - vi) * (0.5 * dt_prev);
    let lm = dm.norm();
    let nm = if lm > 0.0 { dm * (1.0 / lm) } else { n };
    let aim = lm * fi_arm;
    let ajm = lm - aim;
    let vrel = (vj + wj.cross(&(-ajm * nm))) - (vi + wi.cross(&(aim * nm)));
    let vt = rotate_between(vrel - vrel.dot(&nm) * nm, &nm, &n);
    // Normal: positive f_n repels (contact) — overlap δ > 0; for bonds δ = −elongation.
    let delta = overlap;
    let vn_now = (vel_now[2] - vel_now[0]).dot(&n);
    let (fn_, f_el) = normal_force(law, delta, vn_now, dt_prev, dashpot);
    let fd = fn_ - f_el;
    // Dashpot work since the last evaluation (trapezoidal): ½(fdⁿ + fdⁿ⁺¹)·Δδ.
    let dissipated = 0.5 * (*fd_prev + fd) * (delta - *gap_prev);
    let mut friction = 0.0;
    *gap_prev = delta;
    *fd_prev = fd;
    // Tangential: rotate the history into the current tangent plane, add the increment.
    let mut stored = if law.tension || delta > 0.0 {
        0.5 * law.kn * delta * delta
    } else {
        0.0
    };
    let mut fts = Vector3::zeros();
    if law.ks > 0.0 {
        // The history turns with the bond, from the previous normal (branch d − Δt(v_j − v_i))
        // to the current one; then the elastic increment.
        let dp = d - (vj - vi) * dt_prev;
        let np = dp.norm();
        let mut f_prev = if np > 0.0 {
            rotate_between(*ft, &(dp * (1.0 / np)), &n)
        } else {
            *ft
        };
        f_prev -= f_prev.dot(&n) * n;
        let trial = f_prev + law.ks * vt * dt_prev;
        // Coulomb limit (none for an intact bond; zero once a contact has let go).
        let lim = match law.mu {
            _ if !(law.tension || delta > 0.0) => Some(0.0),
            Some(mu) => Some(mu * fn_.max(0.0)),
            None => None,
        };
        let f = match lim {
            Some(lim) => {
                let tn = trial.norm();
                if tn > lim {
                    let f = trial * (lim / tn);
                    friction += slip_work(&f_prev, &f, &trial, law.ks);
                    f
                } else {
                    trial
                }
            }
            None => trial,
        };
        *ft = f;
        fts = f;
        stored += 0.5 * f.norm_squared() / law.ks;
    } else {
        *ft = Vector3::zeros();
    }
    let fi = -fn_ * n + fts;
    let c = n.cross(&fts);
    PairOut {
        f: fi,
        ti: ai * c,
        tj: aj * c,
        stored,
        dissipated,
        friction,
        breaks: 0,
    }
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
            slave: vec![],
            tie_row: vec![],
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

    /// Computes all contact, bond and wall forces at the current positions. `dt_prev` is the
    /// step that led here (for the tangential increments).
    pub fn forces(&mut self, dt_prev: f64, parallel: bool) -> ForceResult {
        if self.out.len() != self.bonds.len() + self.pairs.len() {
            self.rebuild_gather();
        }
        let nb = self.bonds.len();
        let mut now = std::mem::take(&mut self.v_now);
        self.predicted_velocities_into(dt_prev, &mut now);
        let mut out = std::mem::take(&mut self.out);
        let mut bonds = std::mem::take(&mut self.bonds);
        let mut pairs = std::mem::take(&mut self.pairs);
        if !parallel {
            let r = self.forces_serial(dt_prev, &now, &mut bonds, &mut pairs, &mut out);
            self.bonds = bonds;
            self.pairs = pairs;
            self.out = out;
            let mut r = r;
            self.wall_forces(dt_prev, &now, &mut r);
            self.v_now = now;
            return r;
        }
        {
            let s: &Dem = self;
            let now = &now;
            let (out_b, out_p) = out.split_at_mut(nb);
            par::for_each_zip_mut(parallel, &mut bonds, out_b, |_, b, o| {
                *o = s.bond_force(b, dt_prev, now);
            });
            par::for_each_zip_mut(parallel, &mut pairs, out_p, |_, p, o| {
                *o = s.contact_force(p, dt_prev, now);
            });
        }
        self.bonds = bonds;
        self.pairs = pairs;
        // Gather per particle in slot order.
        {
            let gather = &self.gather;
            let outr = &out;
            par::for_each_zip_mut(parallel, &mut self.f, &mut self.t, |p, fp, tp| {
                let mut f = Vector3::zeros();
                let mut t = Vector3::zeros();
                for &slot in gather.row(p) {
                    let o = &outr[slot as usize / 2];
                    if slot % 2 == 0 {
                        f += o.f;
                        t += o.ti;
                    } else {
                        f -= o.f;
                        t += o.tj;
                    }
                }
                *fp = f;
                *tp = t;
            });
        }
        let mut r = ForceResult::default();
        // Energy sums by fixed chunks of slots, in parallel; the serial pass sums the same
        // chunks in the same order.
        let partials: Vec<[f64; 3]> = {
            use rayon::prelude::*;
            out.par_chunks(ENERGY_CHUNK)
                .map(|c| {
                    let mut e = [0.0; 3];
                    for o in c {
                        e[0] += o.stored;
                        e[1] += o.dissipated;
                        e[2] += o.friction;
                    }
                    e
                })
                .collect()
        };
        for e in partials {
            r.stored += e[0];
            r.damping += e[1];
            r.friction += e[2];
        }
        for (k, o) in out[..nb].iter().enumerate() {
            if o.breaks > 0 {
                r.breaks.push((k, o.breaks));
            }
        }
        self.out = out;
        self.wall_forces(dt_prev, &now, &mut r);
        self.v_now = now;
        r
    }

    /// The serial force pass: each bond's and pair's result goes straight into `f` and `t`
    /// in slot order (bond results also into `out`; pair results are not stored, which saves
    /// a write and a read of every pair's slot per subcycle). Per particle that is the order in which the gather of
    /// the parallel pass adds the same terms (slots sorted by pair index, from zero), so both
    /// passes give the same bits; the energy sums run in the same pair order too.
    fn forces_serial(
        &mut self,
        dt_prev: f64,
        now: &[[Vector3<f64>; 2]],
        bonds: &mut [Bond],
        pairs: &mut [Pair],
        out: &mut [PairOut],
    ) -> ForceResult {
        let mut f = std::mem::take(&mut self.f);
        let mut t = std::mem::take(&mut self.t);
        f.fill(Vector3::zeros());
        t.fill(Vector3::zeros());
        let mut r = ForceResult::default();
        let nb = bonds.len();
        let out_b = &mut out[..nb];
        // Energy sums chunk by chunk of ENERGY_CHUNK slots, as the parallel pass adds them.
        let mut e = [0.0f64; 3];
        let mut in_chunk = 0usize;
        let mut add = |o: &PairOut, i: usize, j: usize, r: &mut ForceResult| {
            f[i] += o.f;
            t[i] += o.ti;
            f[j] -= o.f;
            t[j] += o.tj;
            e[0] += o.stored;
            e[1] += o.dissipated;
            e[2] += o.friction;
            in_chunk += 1;
            if in_chunk == ENERGY_CHUNK {
                r.stored += e[0];
                r.damping += e[1];
                r.friction += e[2];
                e = [0.0; 3];
                in_chunk = 0;
            }
        };
        for (k, (b, slot)) in bonds.iter_mut().zip(out_b.iter_mut()).enumerate() {
            let o = self.bond_force(b, dt_prev, now);
            add(&o, b.i as usize, b.j as usize, &mut r);
            if o.breaks > 0 {
                r.breaks.push((k, o.breaks));
            }
            *slot = o;
        }
        for p in pairs.iter_mut() {
            let o = self.contact_force(p, dt_prev, now);
            add(&o, p.i as usize, p.j as usize, &mut r);
        }
        if in_chunk > 0 {
            r.stored += e[0];
            r.damping += e[1];
            r.friction += e[2];
        }
        self.f = f;
        self.t = t;
        r
    }

    /// Velocities and angular velocities predicted at tⁿ for the dashpots,
    /// vⁿ ≈ v^{n−½} + ½Δt_{n−½} aⁿ⁻¹ with aⁿ⁻¹ from the forces of the last evaluation (second
    /// order; zero for held particles). Damping then lowers the stable step by
    /// √(1 + 4ζ²) − 2ζ (see [`Dem::gershgorin_dt`]). One `[v, ω]` per particle.
    pub fn predicted_velocities(&self, dt_prev: f64) -> Vec<[Vector3<f64>; 2]> {
        let mut out = Vec::new();
        self.predicted_velocities_into(dt_prev, &mut out);
        out
    }

    /// [`Dem::predicted_velocities`] written into `out` (reusing its allocation).
    pub fn predicted_velocities_into(&self, dt_prev: f64, out: &mut Vec<[Vector3<f64>; 2]>) {
        let h = 0.5 * dt_prev;
        let dim2 = self.dim == 2;
        out.clear();
        out.extend((0..self.x.len()).map(|i| {
            if self.fixed[i] || !self.active[i] {
                return [Vector3::zeros(), Vector3::zeros()];
            }
            if self.slave[i] || self.mass[i] <= 0.0 {
                // Slaves carry the FE motion already; they are not integrated.
                return [self.v[i], self.w[i]];
            }
            let mut v = self.v[i] + (self.f[i] + self.f_ext[i]) * (h / self.mass[i]);
            let mut w = self.w[i];
            if self.rotation && !self.rot_fixed[i] {
                w += self.t[i] * (h / self.inertia[i]);
            }
            if dim2 {
                v.z = 0.0;
                w.x = 0.0;
                w.y = 0.0;
            }
            [v, w]
        }));
    }

    /// Force of one bond (intact: tension allowed, no Coulomb limit; broken: contact law).
    fn bond_force(&self, b: &mut Bond, dt_prev: f64, now: &[[Vector3<f64>; 2]]) -> PairOut {
        let (i, j) = (b.i as usize, b.j as usize);
        if !(self.active[i] && self.active[j]) {
            return PairOut::default();
        }
        let d = self.branch(i, j);
        let len = d.norm();
        let law = Law {
            kn: b.kn * b.weight,
            ks: b.ks * b.weight,
            cn: b.cn * b.weight,
            mu: if b.broken { Some(b.mu) } else { None },
            tension: !b.broken,
        };
        let (ri, rj) = (self.radius[i], self.radius[j]);
        let overlap = if b.broken { ri + rj - len } else { b.l0 - len };
        let mut res = pair_force(
            &law,
            d,
            ri,
            rj,
            [self.v[i], self.w[i], self.v[j], self.w[j]],
            [now[i][0], now[i][1], now[j][0], now[j][1]],
            overlap,
            dt_prev,
            self.dashpot,
            &mut b.ft,
            &mut b.gap,
            &mut b.fd,
        );
        // Bonds in a bridge zone (weight < 1) do not break from coupling artefacts
        // (docs/verification.md §3.2); the zone moves on as the structure converts.
        if !b.broken && b.weight >= 1.0 {
            if -b.kn * overlap >= b.rn {
                res.breaks = 1;
            } else if b.ft.norm() >= b.rt * b.weight {
                res.breaks = 2;
            }
        }
        res
    }

    /// Force of one neighbour pair (compression-only contact with friction).
    fn contact_force(&self, p: &mut Pair, dt_prev: f64, now: &[[Vector3<f64>; 2]]) -> PairOut {
        let (i, j) = (p.i as usize, p.j as usize);
        if !(self.active[i] && self.active[j]) {
            return PairOut::default();
        }
        let d = self.branch(i, j);
        let (ri, rj) = (self.radius[i], self.radius[j]);
        let len = d.norm();
        let overlap = ri + rj - len;
        let vn_now = (now[j][0] - now[i][0]).dot(&d) / len;
        if out_of_reach(overlap, vn_now, dt_prev) && p.gap <= 0.0 && p.fd == 0.0 {
            // Apart: keep the true (negative) gap, so the trapezoidal dashpot work of the step
            // in which contact starts uses the whole normal displacement.
            p.ft = Vector3::zeros();
            p.fd = 0.0;
            p.gap = overlap;
            return PairOut::default();
        }
        let law = self.contact_law(i, j);
        pair_force_len(
            &law,
            (d, len),
            ri,
            rj,
            [self.v[i], self.w[i], self.v[j], self.w[j]],
            [now[i][0], now[i][1], now[j][0], now[j][1]],
            overlap,
            dt_prev,
            self.dashpot,
            (&mut p.ft, &mut p.gap, &mut p.fd),
        )
    }

    /// Particle–wall forces, added to `f` and `t` and to the energy terms of `r`.
    fn wall_forces(&mut self, dt_prev: f64, now: &[[Vector3<f64>; 2]], res: &mut ForceResult) {
        let n = self.x.len();
        let mut walls = std::mem::take(&mut self.walls);
        for wl in walls.iter_mut() {
            if wl.ft.len() != n {
                wl.ft.resize(n, Vector3::zeros());
                wl.gap.resize(n, 0.0);
                wl.fd.resize(n, 0.0);
            }
            for i in 0..n {
                if !self.active[i] {
                    continue;
                }
                let r = self.radius[i];
                let h = (self.x[i] - wl.point).dot(&wl.normal);
                let overlap = r - h;
                let vn_now = now[i][0].dot(&wl.normal);
                if out_of_reach(overlap, vn_now, dt_prev) && wl.gap[i] <= 0.0 && wl.fd[i] == 0.0 {
                    wl.ft[i] = Vector3::zeros();
                    wl.fd[i] = 0.0;
                    wl.gap[i] = overlap;
                    continue;
                }
                let kn = self.kn[i];
                let ks = self.ks[i];
                let law = Law {
                    kn,
                    ks,
                    cn: 2.0 * wl.damping_ratio * (self.mass[i] * kn).sqrt(),
                    mu: Some(wl.friction),
                    tension: false,
                };
                let o = wall_pair(
                    &law,
                    wl.normal,
                    r,
                    (self.v[i], self.w[i]),
                    now[i][0],
                    overlap,
                    dt_prev,
                    self.dashpot,
                    (&mut wl.ft[i], &mut wl.gap[i], &mut wl.fd[i]),
                );
                self.f[i] += o.f;
                self.t[i] += o.ti;
                res.stored += o.stored;
                res.damping += o.dissipated;
                res.friction += o.friction;
            }
        }
        self.walls = walls;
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
            let a = (self.f[i] + self.f_ext[i]) / m;
            let v_old = self.v[i];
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

    /// Rigorous upper bound of ω_max by block Gershgorin on M^{-½}KM^{-½} over bonds, neighbour
    /// pairs (touching or within the skin) and walls, with rotation; returns 2/ω_max reduced
    /// for damping, (√(1+4ζ²) − 2ζ)·2/ω (s).
    pub fn gershgorin_dt(&self) -> f64 {
        let (lam, zeta_max) = self.gershgorin_parts(true);
        if lam <= 0.0 {
            return f64::INFINITY;
        }
        // The dashpot uses velocities predicted from the last accelerations, which moves the
        // damped limit of central differences from √(1 + ζ²) − ζ to √(1 + 4ζ²) − 2ζ (modal
        // analysis of v* = v^{n−½} + ½Δt aⁿ⁻¹; docs/verification.md §2.2 quotes the first form for
        // the half-step velocity).
        (2.0 / lam.sqrt()) * damped_factor(zeta_max)
    }

    /// Block-Gershgorin bound of ω_max² over the contacts only: neighbour pairs (touching or
    /// within the skin), broken bonds and walls, without intact bonds and ties (rad²/s²). With
    /// a spectral estimate of the bonded structure, Weyl's inequality λ_max(A + B) ≤
    /// λ_max(A) + λ_max(B) bounds the whole.
    pub fn contact_omega2(&self) -> f64 {
        self.gershgorin_parts(false).0
    }

    /// Factor √(1 + 4ζ²) − 2ζ on the undamped stable step for the largest damping ratio of
    /// bonds, materials and walls.
    pub fn damping_step_factor(&self) -> f64 {
        damped_factor(self.gershgorin_parts(false).1.max(self.bond_zeta_max()))
    }

    fn bond_zeta_max(&self) -> f64 {
        let mut z: f64 = 0.0;
        for b in &self.bonds {
            let (i, j) = (b.i as usize, b.j as usize);
            if self.active[i] && self.active[j] && !self.slave[i] && !self.slave[j] {
                let meff = self.mass[i] * self.mass[j] / (self.mass[i] + self.mass[j]);
                if b.kn > 0.0 && meff > 0.0 {
                    z = z.max(b.cn / (2.0 * (meff * b.kn).sqrt()));
                }
            }
        }
        z
    }

    /// (λ bound, largest damping ratio) of the block-Gershgorin rows; `bonded` includes the
    /// intact bonds and the tie rows, otherwise only broken bonds count (as contacts).
    fn gershgorin_parts(&self, bonded: bool) -> (f64, f64) {
        let n = self.x.len();
        let mut row_t = vec![0.0f64; n];
        let mut row_r = vec![0.0f64; n];
        // M^{-½} per particle, translation and rotation: zero for held degrees of freedom
        // (held particles, locked or non-integrated rotation), which neither have a row nor
        // couple to their neighbours' rows.
        let sm: Vec<f64> = (0..n)
            .map(|i| {
                // Slaves move with the FE field: an infinitely heavy end for their neighbours.
                if self.fixed[i] || self.slave[i] || self.mass[i] <= 0.0 {
                    0.0
                } else {
                    1.0 / self.mass[i].sqrt()
                }
            })
            .collect();
        let si: Vec<f64> = (0..n)
            .map(|i| {
                if self.fixed[i]
                    || self.slave[i]
                    || self.rot_fixed[i]
                    || !self.rotation
                    || self.inertia[i] <= 0.0
                {
                    0.0
                } else {
                    1.0 / self.inertia[i].sqrt()
                }
            })
            .collect();
        // `ri`, `rj` are the lever arms of the pair (radii for contacts, which act only while
        // touching; for bonds the arms at the rest length, l0·r_i/(r_i + r_j), if longer: the
        // elastic stretch is ignored so that the step does not follow the vibration, which
        // pumps energy into bonded clusters through the variable step). Blocks: trans–trans
        // ‖k_n nnᵀ + k_T(I − nnᵀ)‖ = max(k_n, k_T), trans–rot k_T r, rot–rot k_T r_a r_b.
        let mut add = |i: usize, j: usize, kn: f64, ks: f64, ri: f64, rj: f64| {
            let k = kn.max(ks);
            for (a, b, ra, rb) in [(i, j, ri, rj), (j, i, rj, ri)] {
                row_t[a] += k * sm[a] * (sm[a] + sm[b]) + ks * sm[a] * (ra * si[a] + rb * si[b]);
                row_r[a] += ks * ra * si[a] * (ra * si[a] + rb * si[b] + sm[a] + sm[b]);
            }
        };
        let mut zeta_max: f64 = 0.0;
        for b in &self.bonds {
            let (i, j) = (b.i as usize, b.j as usize);
            if self.active[i] && self.active[j] && (bonded || b.broken) {
                let (ri, rj) = (self.radius[i], self.radius[j]);
                let s = (b.l0 / (ri + rj)).max(1.0);
                add(i, j, b.kn * b.weight, b.ks * b.weight, s * ri, s * rj);
                let meff = self.mass[i] * self.mass[j] / (self.mass[i] + self.mass[j]);
                if b.kn > 0.0 && meff > 0.0 && !self.slave[i] && !self.slave[j] {
                    zeta_max = zeta_max.max(b.cn / (2.0 * (meff * b.kn).sqrt()));
                }
            }
        }
        for p in &self.pairs {
            let (i, j) = (p.i as usize, p.j as usize);
            if self.active[i] && self.active[j] {
                let (ri, rj) = (self.radius[i], self.radius[j]);
                if !self.contact_gamma.is_empty() {
                    // A damping rate γ_n: its ratio depends on the pair's m_eff and k_n.
                    let law = self.contact_law(i, j);
                    let meff = self.mass[i] * self.mass[j] / (self.mass[i] + self.mass[j]);
                    if law.kn > 0.0 && meff > 0.0 {
                        zeta_max = zeta_max.max(law.cn / (2.0 * (meff * law.kn).sqrt()));
                    }
                }
                add(
                    i,
                    j,
                    series(self.kn[i], self.kn[j]),
                    series(self.ks[i], self.ks[j]),
                    ri,
                    rj,
                );
            }
        }
        for m in &self.materials {
            zeta_max = zeta_max.max(m.damping_ratio);
        }
        for wl in &self.walls {
            zeta_max = zeta_max.max(wl.damping_ratio);
            for i in 0..n {
                if !self.active[i] {
                    continue;
                }
                let h = (self.x[i] - wl.point).dot(&wl.normal);
                if h < self.radius[i] + self.skin {
                    let r = self.radius[i];
                    let (kn, ks) = (self.kn[i], self.ks[i]);
                    row_t[i] += kn.max(ks) * sm[i] * sm[i] + ks * r * sm[i] * si[i];
                    row_r[i] += ks * r * si[i] * (r * si[i] + sm[i]);
                }
            }
        }
        if bonded {
            for (i, extra) in self.tie_row.iter().enumerate() {
                row_t[i] += extra;
            }
        }
        let lam = (0..n)
            .filter(|&i| self.active[i] && !self.fixed[i])
            .map(|i| row_t[i].max(row_r[i]))
            .fold(0.0, f64::max);
        (lam, zeta_max)
    }

    /// Applies the linearised stiffness of intact bonds, touching contacts and touching walls
    /// to a perturbation (du, dθ), returning (forces, torques) K·q. No geometric stiffness.
    pub fn apply_stiffness(
        &self,
        du: &[Vector3<f64>],
        dth: &[Vector3<f64>],
    ) -> (Vec<Vector3<f64>>, Vec<Vector3<f64>>) {
        self.stiffness_product(du, dth, true)
    }

    /// [`Dem::apply_stiffness`] of the intact bonds alone (no contacts, no walls).
    pub fn apply_bond_stiffness(
        &self,
        du: &[Vector3<f64>],
        dth: &[Vector3<f64>],
    ) -> (Vec<Vector3<f64>>, Vec<Vector3<f64>>) {
        self.stiffness_product(du, dth, false)
    }

    fn stiffness_product(
        &self,
        du: &[Vector3<f64>],
        dth: &[Vector3<f64>],
        contacts: bool,
    ) -> (Vec<Vector3<f64>>, Vec<Vector3<f64>>) {
        let n = self.x.len();
        let mut f = vec![Vector3::zeros(); n];
        let mut t = vec![Vector3::zeros(); n];
        let mut act = |i: usize, j: usize, kn: f64, ks: f64| {
            let d = self.branch(i, j);
            let len = d.norm();
            let nn = d / len;
            let (ri, rj) = (self.radius[i], self.radius[j]);
            let ai = len * ri / (ri + rj);
            let aj = len - ai;
            let rel = (du[j] + dth[j].cross(&(-aj * nn))) - (du[i] + dth[i].cross(&(ai * nn)));
            let rn = rel.dot(&nn);
            let rt = rel - rn * nn;
            let fi = kn * rn * nn + ks * rt;
            f[i] += fi;
            f[j] -= fi;
            t[i] += (ai * nn).cross(&(ks * rt));
            t[j] += (aj * nn).cross(&(ks * rt));
        };
        for b in &self.bonds {
            let (i, j) = (b.i as usize, b.j as usize);
            if !b.broken && self.active[i] && self.active[j] {
                act(i, j, b.kn * b.weight, b.ks * b.weight);
            }
        }
        for p in self.pairs.iter().filter(|_| contacts) {
            let (i, j) = (p.i as usize, p.j as usize);
            if self.active[i] && self.active[j] {
                let d = self.branch(i, j);
                if d.norm() < self.radius[i] + self.radius[j] {
                    act(
                        i,
                        j,
                        series(self.kn[i], self.kn[j]),
                        series(self.ks[i], self.ks[j]),
                    );
                }
            }
        }
        // Touching walls (fixed): the contact point sits at −r n from the centre.
        for wl in self.walls.iter().filter(|_| contacts) {
            for i in 0..n {
                if !self.active[i] {
                    continue;
                }
                let r = self.radius[i];
                if (self.x[i] - wl.point).dot(&wl.normal) >= r {
                    continue;
                }
                let nn = wl.normal;
                let arm = -r * nn;
                let rel = -(du[i] + dth[i].cross(&arm));
                let rn = rel.dot(&nn);
                let rt = rel - rn * nn;
                let fs = self.ks[i] * rt;
                f[i] += self.kn[i] * rn * nn + fs;
                t[i] += arm.cross(&fs);
            }
        }
        // K q gives the restoring force with a minus sign; return K q itself.
        for v in f.iter_mut() {
            *v = -*v;
        }
        for v in t.iter_mut() {
            *v = -*v;
        }
        (f, t)
    }

    /// Largest circular frequency ω_max (rad/s) of the linearised, mass-normalised operator by
    /// `iters` power iterations from a deterministic pseudo-random start (Rayleigh quotient).
    /// Converges from below.
    pub fn omega_max_power(&self, iters: usize) -> f64 {
        let n = self.x.len();
        let mut seed = 0x9E37_79B9_7F4A_7C15u64;
        let mut rnd = || {
            seed ^= seed << 13;
            seed ^= seed >> 7;
            seed ^= seed << 17;
            (seed >> 11) as f64 / (1u64 << 53) as f64 - 0.5
        };
        let free = |i: usize| self.active[i] && !self.fixed[i];
        let dims = self.dim;
        let mut yu: Vec<Vector3<f64>> = (0..n)
            .map(|i| {
                let mut v = Vector3::new(rnd(), rnd(), rnd());
                if dims == 2 {
                    v.z = 0.0;
                }
                if free(i) {
                    v
                } else {
                    Vector3::zeros()
                }
            })
            .collect();
        let use_rot = self.rotation;
        let mut yt: Vec<Vector3<f64>> = (0..n)
            .map(|i| {
                let mut v = Vector3::new(rnd(), rnd(), rnd());
                if dims == 2 {
                    v.x = 0.0;
                    v.y = 0.0;
                }
                if free(i) && use_rot && !self.rot_fixed[i] {
                    v
                } else {
                    Vector3::zeros()
                }
            })
            .collect();
        let mut lam = 0.0;
        for _ in 0..iters {
            let norm: f64 = (yu.iter().map(|v| v.norm_squared()).sum::<f64>()
                + yt.iter().map(|v| v.norm_squared()).sum::<f64>())
            .sqrt();
            if norm == 0.0 {
                return 0.0;
            }
            // q = M^{-½} y
            let qu: Vec<Vector3<f64>> =
                (0..n).map(|i| yu[i] / norm / self.mass[i].sqrt()).collect();
            let qt: Vec<Vector3<f64>> = (0..n)
                .map(|i| yt[i] / norm / self.inertia[i].sqrt())
                .collect();
            let (fu, ftq) = self.apply_stiffness(&qu, &qt);
            let mut dot = 0.0;
            for i in 0..n {
                let mut a = if free(i) {
                    fu[i] / self.mass[i].sqrt()
                } else {
                    Vector3::zeros()
                };
                let mut b = if free(i) && use_rot && !self.rot_fixed[i] {
                    ftq[i] / self.inertia[i].sqrt()
                } else {
                    Vector3::zeros()
                };
                if dims == 2 {
                    a.z = 0.0;
                    b.x = 0.0;
                    b.y = 0.0;
                }
                dot += a.dot(&(yu[i] / norm)) + b.dot(&(yt[i] / norm));
                yu[i] = a;
                yt[i] = b;
            }
            lam = dot;
        }
        lam.max(0.0).sqrt()
    }
}

/// Work of the Coulomb slip in one step: the tangential force goes from `f_prev` (the history
/// turned into the current plane) to `f` on the cone, the elastic trial being `trial`; the slip
/// is (trial − f)/k_T and the force over it is taken as the mean ½(f_prev + f). This is the
/// dissipation that closes the energy balance of central differences (whose work of the
/// tangential force is the trapezoid of consecutive forces); in steady sliding it is exactly
/// μ F_n × slip, and when a contact lets go it takes the energy left in the spring.
#[inline]
fn slip_work(f_prev: &Vector3<f64>, f: &Vector3<f64>, trial: &Vector3<f64>, ks: f64) -> f64 {
    0.5 * (f_prev + f).dot(&(trial - f)) / ks
}

/// The vector `v` turned by the smallest rotation that takes the unit vector `a` to the unit
/// vector `b` (Rodrigues with k = a × b, c = a·b: R v = c v + k × v + k (k·v)/(1 + c)).
#[inline]
fn rotate_between(v: Vector3<f64>, a: &Vector3<f64>, b: &Vector3<f64>) -> Vector3<f64> {
    let c = a.dot(b);
    if c <= -1.0 + 1e-12 {
        return v;
    }
    let k = a.cross(b);
    v * c + k.cross(&v) + k * (k.dot(&v) / (1.0 + c))
}

fn unit() -> f64 {
    1.0
}

/// √(1 + 4ζ²) − 2ζ: the damped stable-step factor of central differences with the
/// predicted-velocity dashpot.
fn damped_factor(zeta: f64) -> f64 {
    (1.0 + 4.0 * zeta * zeta).sqrt() - 2.0 * zeta
}

/// Series combination of two particle stiffnesses: 2 k_i k_j/(k_i + k_j) (= k for equal ones).
#[inline]
pub fn series(a: f64, b: f64) -> f64 {
    if a == b {
        a
    } else if a + b > 0.0 {
        2.0 * a * b / (a + b)
    } else {
        0.0
    }
}

/// Particle–wall contact: `n` is the wall normal (from the wall into the particle side), the
/// contact point sits at −r n from the centre. Returns the force and torque on the particle.
#[allow(clippy::too_many_arguments)]
pub(crate) fn wall_pair(
    law: &Law,
    n: Vector3<f64>,
    r: f64,
    (v, w): (Vector3<f64>, Vector3<f64>),
    v_now: Vector3<f64>,
    overlap: f64,
    dt_prev: f64,
    dashpot: Dashpot,
    (ft, gap, fd): (&mut Vector3<f64>, &mut f64, &mut f64),
) -> PairOut {
    let vrel = v + w.cross(&(-r * n));
    let vn = vrel.dot(&n);
    let vt = vrel - vn * n;
    // δ̇ = −v_n: the dashpot resists approach and separation.
    let (fn_, f_el) = normal_force(law, overlap, v_now.dot(&n), dt_prev, dashpot);
    let fdn = fn_ - f_el;
    let dissipated = 0.5 * (*fd + fdn) * (overlap - *gap);
    let mut friction = 0.0;
    *gap = overlap;
    *fd = fdn;
    let mut stored = if overlap > 0.0 {
        0.5 * law.kn * overlap * overlap
    } else {
        0.0
    };
    let mut fts = Vector3::zeros();
    if law.ks > 0.0 {
        let f_prev = *ft - ft.dot(&n) * n;
        // The force on the particle opposes its tangential motion.
        let trial = f_prev - law.ks * vt * dt_prev;
        let lim = if overlap > 0.0 {
            law.mu.map(|mu| mu * fn_.max(0.0))
        } else {
            Some(0.0)
        };
        let f = match lim {
            Some(lim) if trial.norm() > lim => {
                let f = trial * (lim / trial.norm());
                friction += slip_work(&f_prev, &f, &trial, law.ks);
                f
            }
            _ => trial,
        };
        *ft = f;
        fts = f;
        stored += 0.5 * f.norm_squared() / law.ks;
    } else {
        *ft = Vector3::zeros();
    }
    PairOut {
        f: fn_ * n + fts,
        ti: (-r * n).cross(&fts),
        tj: Vector3::zeros(),
        stored,
        dissipated,
        friction,
        breaks: 0,
    }
}
