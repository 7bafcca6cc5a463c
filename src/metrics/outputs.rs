//! The output row of a world (names of the public contract in docs/design.md, SI units):
//! damage, fragments, energies, solver counters, monitor displacements and zone motions,
//! computed once per communication step.

use crate::step::loads::face_is_converted;
use crate::world::{Monitor, Target, World, Zone};
use nalgebra::Vector3;

/// One row of outputs: names as in the public contract (docs/design.md), values in SI units.
pub type Outputs = Vec<(String, f64)>;

impl World {
    /// Displacement of a monitor (m).
    pub fn monitor_displacement(&self, m: &Monitor) -> Vector3<f64> {
        match m.target {
            Target::Node(i) => self.fem.as_ref().map_or(Vector3::zeros(), |f| f.u[i]),
            Target::Particle(i) => self
                .dem
                .as_ref()
                .map_or(Vector3::zeros(), |d| d.x[i] - d.x_ref[i]),
        }
    }

    /// Largest σ_Tresca/strength over the active elements.
    pub fn max_tresca_ratio(&self) -> f64 {
        let Some(f) = &self.fem else { return 0.0 };
        // The eigenvalues only where the bound 2√J₂ could beat the running maximum.
        let mut best: f64 = 0.0;
        for (e, s) in f.elems.iter().zip(&f.state).filter(|(e, _)| e.active) {
            let st = self
                .tresca_strength
                .get(e.material as usize)
                .copied()
                .unwrap_or(f64::INFINITY);
            if crate::fem::tresca_upper(&s.stress) * (1.0 + 1e-12) / st <= best {
                continue;
            }
            best = best.max(crate::fem::tresca(&s.stress) / st);
        }
        best
    }

    /// Fraction of the initial bonds now broken.
    pub fn broken_bond_fraction(&self) -> f64 {
        let Some(d) = &self.dem else { return 0.0 };
        let init = d.bond_stats.initial;
        if init == 0 {
            0.0
        } else {
            (d.bond_stats.tension + d.bond_stats.shear) as f64 / init as f64
        }
    }

    /// Mass of the particles with at least one broken bond (kg), [`crate::metrics::damaged_mass`]
    /// with the coupling's full particle masses.
    pub fn damaged_mass(&self) -> f64 {
        let Some(d) = &self.dem else { return 0.0 };
        let full = self.coupling.as_ref().map(|c| c.full_mass.as_slice());
        crate::metrics::damaged_mass(d, full)
    }

    /// Volume fraction of the structure now modelled by particles: converted elements'
    /// volume over the volume of all adaptive elements (0 without adaptive bodies).
    pub fn converted_fraction(&self) -> f64 {
        self.coupling
            .as_ref()
            .map_or(0.0, |c| c.converted_fraction())
    }

    /// The output row at the current time: names and layout from [`crate::outputs`]
    /// (docs/design.md's public contract; the order is that of the FMU's output variables).
    pub fn outputs(&self) -> Outputs {
        crate::outputs::names(self)
            .into_iter()
            .zip(crate::outputs::values(self))
            .collect()
    }

    /// Mean normal displacement (m) and velocity (m/s) of a zone, for two-way coupling:
    /// Σ A_f n_f·u_f / Σ A_f over its facets, n_f the unit outward normal (positive = the
    /// surface moves out of the structure, towards the fluid or the charge). A mesh face
    /// uses the mean of its nodes (velocity v^{n−½}); once its element has converted and its
    /// particles carry the load, the area-weighted particles under it; a surface particle its
    /// own displacement and velocity.
    pub fn zone_normal_motion(&self, z: &Zone) -> (f64, f64) {
        let (mut su, mut sv, mut sa) = (0.0, 0.0, 0.0);
        let mut add = |a: &Vector3<f64>, u: Vector3<f64>, v: Vector3<f64>| {
            // a = A n, so a·u = A (n·u).
            su += a.dot(&u);
            sv += a.dot(&v);
            sa += a.norm();
        };
        if let Some(f) = &self.fem {
            for (k, (nodes, area)) in z.faces.iter().enumerate() {
                if let (Some((e, parts)), Some(d)) = (z.face_particles.get(k), self.dem.as_ref()) {
                    if face_is_converted(f, d, *e, parts) {
                        let w: f64 = parts.iter().map(|(_, a)| a.norm()).sum();
                        if w > 0.0 {
                            let (mut u, mut v) = (Vector3::zeros(), Vector3::zeros());
                            for (i, a) in parts {
                                let i = *i as usize;
                                u += (d.x[i] - d.x_ref[i]) * a.norm();
                                v += d.v[i] * a.norm();
                            }
                            add(area, u / w, v / w);
                            continue;
                        }
                    }
                }
                let used: Vec<usize> = nodes
                    .iter()
                    .filter(|&&n| n != u32::MAX)
                    .map(|&n| n as usize)
                    .collect();
                let n = used.len() as f64;
                let u = used.iter().map(|&i| f.u[i]).sum::<Vector3<f64>>() / n;
                let v = used.iter().map(|&i| f.v[i]).sum::<Vector3<f64>>() / n;
                add(area, u, v);
            }
        }
        if let Some(d) = &self.dem {
            for (i, area) in &z.particles {
                let i = *i as usize;
                add(area, d.x[i] - d.x_ref[i], d.v[i]);
            }
        }
        if sa > 0.0 {
            (su / sa, sv / sa)
        } else {
            (0.0, 0.0)
        }
    }
}
