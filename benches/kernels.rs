//! Kernel throughput (criterion, `cargo bench --bench kernels`), one thread (serial loops):
//! tet4 and tri3 internal forces per element-cycle, whole DEM subcycles per particle-step on a
//! bonded fcc lattice and on the granular periodic fcc packing of the LAMMPS comparison, the
//! neighbour-grid rebuild per particle, and the union-find fragment metrics per particle.
//! Criterion prints the rate as `thrpt: … elem/s` (elements, particles).

use criterion::{criterion_group, criterion_main, BatchSize, Criterion, Throughput};
use demfem::bench::{granular_fcc, parse, texts};
use demfem::scene::build::build;
use demfem::step::Stepper;
use demfem::World;
use std::hint::black_box;

fn world(text: &str) -> World {
    let mut sc = parse(text);
    sc.solver.parallel = false;
    sc.solver.energy_guard = f64::INFINITY;
    build(&sc).expect("bench scene builds").0
}

fn fem_kernels(c: &mut Criterion) {
    let cases = texts(12);
    let mut g = c.benchmark_group("fem internal force");
    for (name, text) in cases.iter().take(2) {
        let mut w = world(text);
        let fem = w.fem.as_mut().expect("elements");
        g.throughput(Throughput::Elements(fem.elems.len() as u64));
        let label = name.split_whitespace().next().unwrap_or(name);
        g.bench_function(label, |b| b.iter(|| black_box(fem.internal_forces(false))));
    }
    g.finish();
}

fn dem_steps(c: &mut Criterion) {
    let mut g = c.benchmark_group("dem subcycle");
    let bonded = texts(12)[2].1.clone();
    for (label, text) in [
        ("bonded lattice", bonded),
        ("granular fcc", granular_fcc(10)),
    ] {
        let mut w = world(&text);
        let mut st = Stepper::new();
        let dt = w.step_size();
        st.subcycle(&mut w, dt).expect("warm-up");
        g.throughput(Throughput::Elements(w.particles() as u64));
        g.bench_function(label, |b| {
            b.iter(|| st.subcycle(&mut w, dt).expect("bench step"))
        });
    }
    g.finish();
}

fn neighbours(c: &mut Criterion) {
    let w = world(&granular_fcc(10));
    let dem = w.dem.expect("particles");
    let mut g = c.benchmark_group("neighbour grid");
    g.throughput(Throughput::Elements(dem.len() as u64));
    g.bench_function("rebuild granular fcc", |b| {
        b.iter_batched_ref(|| dem.clone(), |d| d.rebuild(), BatchSize::LargeInput)
    });
    g.finish();
}

fn fragments(c: &mut Criterion) {
    // A bonded lattice with every third bond broken: many pieces of various sizes.
    let w = world(&texts(12)[2].1);
    let mut dem = w.dem.expect("particles");
    for (k, b) in dem.bonds.iter_mut().enumerate() {
        b.broken = k % 3 == 0;
    }
    let mut g = c.benchmark_group("fragments");
    g.throughput(Throughput::Elements(dem.len() as u64));
    g.bench_function("union-find bonded lattice", |b| {
        b.iter(|| black_box(demfem::metrics::fragments(&dem, None, 2)))
    });
    g.finish();
}

criterion_group! {
    name = kernels;
    config = Criterion::default().sample_size(20).measurement_time(std::time::Duration::from_secs(3));
    targets = fem_kernels, dem_steps, neighbours, fragments
}
criterion_main!(kernels);
