//! The DEM force pass: every bond and neighbour pair evaluated into its own slot (in parallel
//! or serially), gathered per particle in a fixed order, energies summed chunk by chunk in the
//! same order on both paths, so the parallel result equals the serial one bit for bit; then
//! the walls.

use super::law::{out_of_reach, pair_force, pair_force_len, wall_pair, Law};
use super::{Bond, Dem, ForceResult, Pair, PairOut};
use crate::par;
use nalgebra::Vector3;

/// Slots per partial sum of the energy terms (both force passes sum the same chunks in the
/// same order, so their totals agree bit for bit).
const ENERGY_CHUNK: usize = 4096;

impl Dem {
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
}
