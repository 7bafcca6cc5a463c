//! What the DEM contact pass costs against a minimal Hookean-with-history kernel
//! (`cargo bench --bench contact_kernel`), on the granular periodic fcc packing of the LAMMPS
//! comparison (4000 spheres, 24000 touching pairs), one thread:
//! - `demfem forces`: `Dem::forces` (serial), the solver's pass: mid-step contact-point
//!   velocity, history turned by exact rotations, dashpot boundary weight, the three energy
//!   terms per pair, predicted velocities;
//! - `minimal hooke/history`: the same pairs with the bare law of LAMMPS's documentation
//!   (F = k_n δ n − m_eff γ_n v_n, history += v_t Δt projected on the tangent plane,
//!   F_t = −k_t s clipped at μ|F_n|, forces and torques accumulated, no energy account).
//!   A cost reference only, never used by the solver.
//!
//! The ratio of the two rates is the price of the verified extras (docs/performance.md).

use criterion::{criterion_group, criterion_main, Criterion, Throughput};
use demfem::bench::{granular_fcc, parse};
use demfem::dem::grid::min_image;
use demfem::scene::build::build;
use demfem::step::Stepper;
use nalgebra::Vector3;
use std::hint::black_box;

/// The bare kernel: one pass over the pairs (i, j), state `shear` per pair.
#[allow(clippy::too_many_arguments)]
fn minimal_pass(
    x: &[Vector3<f64>],
    v: &[Vector3<f64>],
    w: &[Vector3<f64>],
    r: &[f64],
    m: &[f64],
    pairs: &[(u32, u32)],
    shear: &mut [Vector3<f64>],
    period: &Vector3<f64>,
    (kn, kt, gn, mu, dt): (f64, f64, f64, f64, f64),
    f: &mut [Vector3<f64>],
    t: &mut [Vector3<f64>],
) {
    f.fill(Vector3::zeros());
    t.fill(Vector3::zeros());
    for (k, &(i, j)) in pairs.iter().enumerate() {
        let (i, j) = (i as usize, j as usize);
        let d = min_image(x[i] - x[j], period);
        let rs = r[i] + r[j];
        let rsq = d.norm_squared();
        if rsq >= rs * rs {
            shear[k] = Vector3::zeros();
            continue;
        }
        let len = rsq.sqrt();
        let inv = 1.0 / len;
        let n = d * inv;
        let vr = v[i] - v[j];
        let vn = vr.dot(&n);
        let vt = vr - vn * n;
        let meff = m[i] * m[j] / (m[i] + m[j]);
        let fnorm = kn * (rs - len) - meff * gn * vn;
        // Relative tangential velocity at the contact point.
        let vtr = vt - n.cross(&(r[i] * w[i] + r[j] * w[j]));
        let mut s = shear[k] + vtr * dt;
        s -= s.dot(&n) * n;
        let mut fs = -kt * s;
        let lim = mu * fnorm.abs();
        let fsm = fs.norm();
        if fsm > lim {
            let q = lim / fsm;
            s *= q;
            fs *= q;
        }
        shear[k] = s;
        let fi = fnorm * n + fs;
        f[i] += fi;
        f[j] -= fi;
        let c = n.cross(&fs);
        t[i] -= r[i] * c;
        t[j] -= r[j] * c;
    }
}

fn contact_pass(c: &mut Criterion) {
    let mut sc = parse(&granular_fcc(10));
    sc.solver.parallel = false;
    let (mut world, _) = build(&sc).expect("builds");
    let dt = world.step_size();
    Stepper::new().subcycle(&mut world, dt).expect("step");
    let mut dem = world.dem.expect("particles");
    let pairs: Vec<(u32, u32)> = dem.pairs.iter().map(|p| (p.i, p.j)).collect();
    let mut g = c.benchmark_group("contact pass");
    g.throughput(Throughput::Elements(pairs.len() as u64));
    g.bench_function("demfem forces", |b| {
        b.iter(|| black_box(dem.forces(dt, false).stored))
    });
    let mut shear = vec![Vector3::zeros(); pairs.len()];
    let (mut f, mut t) = (dem.f.clone(), dem.t.clone());
    let law = (1e5, 2.0 / 7.0 * 1e5, 50.0, 0.5, dt);
    g.bench_function("minimal hooke/history", |b| {
        b.iter(|| {
            minimal_pass(
                &dem.x,
                &dem.v,
                &dem.w,
                &dem.radius,
                &dem.mass,
                &pairs,
                &mut shear,
                &dem.period,
                law,
                &mut f,
                &mut t,
            );
            black_box(f[0])
        })
    });
    g.finish();
}

criterion_group! {
    name = kernel;
    config = Criterion::default().sample_size(20).measurement_time(std::time::Duration::from_secs(3));
    targets = contact_pass
}
criterion_main!(kernel);
