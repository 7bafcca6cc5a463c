//! The DEM stable step: a block Gershgorin bound of ω_max over bonds, neighbour pairs and
//! walls with rotation, reduced for damping (docs/verification.md §2.2), and the stiffness
//! products the power iteration and the coupled Lanczos estimate apply.

use super::law::series;
use super::Dem;
use nalgebra::Vector3;

impl Dem {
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

    /// K q of the intact bonds `bonds` alone (those with both ends active), added to `f`
    /// (forces) and `t` (torques): [`Dem::apply_bond_stiffness`] restricted to them.
    pub fn add_bond_stiffness_of(
        &self,
        bonds: &[u32],
        du: &[Vector3<f64>],
        dth: &[Vector3<f64>],
        f: &mut [Vector3<f64>],
        t: &mut [Vector3<f64>],
    ) {
        for &b in bonds {
            let b = &self.bonds[b as usize];
            let (i, j) = (b.i as usize, b.j as usize);
            if b.broken || !(self.active[i] && self.active[j]) {
                continue;
            }
            let (fi, ti, tj) = self.pair_stiffness(i, j, b.kn * b.weight, b.ks * b.weight, du, dth);
            f[i] -= fi;
            f[j] += fi;
            t[i] -= ti;
            t[j] -= tj;
        }
    }

    /// The spring of pair (i, j) (normal `kn`, tangential `ks`) under the increments `du`,
    /// `dth`: the force k·(relative displacement at the contact point) it puts on i, and the
    /// torque arms' products on i and j, (a_i n) × f_t and (a_j n) × f_t.
    fn pair_stiffness(
        &self,
        i: usize,
        j: usize,
        kn: f64,
        ks: f64,
        du: &[Vector3<f64>],
        dth: &[Vector3<f64>],
    ) -> (Vector3<f64>, Vector3<f64>, Vector3<f64>) {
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
        (fi, (ai * nn).cross(&(ks * rt)), (aj * nn).cross(&(ks * rt)))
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
            let (fi, ti, tj) = self.pair_stiffness(i, j, kn, ks, du, dth);
            f[i] += fi;
            f[j] -= fi;
            t[i] += ti;
            t[j] += tj;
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

/// √(1 + 4ζ²) − 2ζ: the damped stable-step factor of central differences with the
/// predicted-velocity dashpot.
fn damped_factor(zeta: f64) -> f64 {
    (1.0 + 4.0 * zeta * zeta).sqrt() - 2.0 * zeta
}
