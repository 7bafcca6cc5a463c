//! FMU overhead against the CLI (docs/performance.md, "FMU overhead"): the same scene, with
//! every zone history replaced by a constant pressure (so the FMU's held input and the CLI's
//! history load the structure identically), advanced over the same number of subcycles
//! (a) by `demfem run`'s loop ([`demfem::run::run`], output interval = communication step,
//! series.csv written, no VTK frames) and (b) through the FMU's C API as an importer drives it:
//! per communication step one fmi3SetFloat64 of the inputs, one fmi3DoStep, one
//! fmi3GetFloat64 of every Float64 output and one fmi3GetUInt64 of the counts (what FMPy's
//! simulate_fmu does). Communication steps of 1, 10 and 100 subcycles. Not a timed test:
//! it prints a table of CPU time per subcycle and the ratio FMU / CLI (best of `REPEATS`).
//! CPU time of the whole process (getrusage: user + system, all threads), not wall time: on a
//! shared machine wall time varies by 2× from run to run; run it with RAYON_NUM_THREADS=1 so
//! that the two sides do the same work on one thread. The last column is the cost of one
//! rollback copy of the world, in subcycles (a checkpoint is taken at the first fmi3DoStep
//! after every `demfem::fmi::rollback::CHECKPOINT_SUBCYCLES` subcycles).
//!
//! `cargo bench --bench fmu_overhead [-- SCENE.toml ...]` (default: box_pulse, lattice_wave,
//! wall). Instruction counts, which do not depend on the machine's load:
//! `tools/fmu_overhead_callgrind.sh` (callgrind's inclusive counts of [`cli`] and [`fmu`]
//! minus one [`build_only`], per subcycle).

use demfem::fmi::api::*;
use demfem::fmi::sys::*;
use demfem::fmi::variables::{Causality, Table, Type};
use demfem::scene::Scene;
use std::ffi::CString;
use std::path::{Path, PathBuf};

/// CPU time of the process so far (s): user + system over all threads.
fn cpu() -> f64 {
    // SAFETY: getrusage writes one rusage struct into the zeroed one we pass.
    let ru = unsafe {
        let mut ru: libc::rusage = std::mem::zeroed();
        libc::getrusage(libc::RUSAGE_SELF, &mut ru);
        ru
    };
    let tv = |t: libc::timeval| t.tv_sec as f64 + t.tv_usec as f64 * 1e-6;
    tv(ru.ru_utime) + tv(ru.ru_stime)
}

/// Subcycles per measurement (rounded to whole communication steps); `DEMFEM_BENCH_SUBCYCLES`.
fn subcycles() -> u64 {
    env_or("DEMFEM_BENCH_SUBCYCLES", 3000)
}

/// Repeats, the best kept (the machine is shared); `DEMFEM_BENCH_REPEATS`.
fn repeats() -> u64 {
    env_or("DEMFEM_BENCH_REPEATS", 3)
}

fn env_or(name: &str, default: u64) -> u64 {
    std::env::var(name)
        .ok()
        .and_then(|s| s.parse().ok())
        .unwrap_or(default)
}

/// Only the build of the scene, for subtracting it from the instruction counts of [`cli`]
/// and [`fmu`] under callgrind (both include one build).
#[inline(never)]
fn build_only(scene: &Scene) {
    std::hint::black_box(demfem::scene::build::build(scene).expect("build"));
}
/// The constant pressure (Pa), a power of two so the CLI's history average is exactly it.
const PRESSURE: f64 = 1048576.0;

fn constant_histories(text: &str) -> String {
    text.lines()
        .map(|l| {
            if l.trim_start().starts_with("history") && l.contains('=') {
                format!("history = {{ step = {{ value = {PRESSURE:?} }} }}")
            } else {
                l.to_string()
            }
        })
        .collect::<Vec<_>>()
        .join("\n")
        + "\n"
}

/// The scene text with end time `end`, output interval `h` and no VTK frames.
fn timed(text: &str, end: f64, h: f64) -> String {
    let mut doc: toml_edit::DocumentMut = text.parse().expect("scene TOML");
    doc["scene"]["end_time"] = toml_edit::value(end);
    doc["scene"]["output_interval"] = toml_edit::value(h);
    doc["scene"]["vtk_interval"] = toml_edit::value(0.0);
    // A constant load switched on at t = 0 puts box_pulse's energy balance 6 % off within its
    // first subcycles, past the default guard (5 %), on both sides alike: this bench measures
    // the cost of the steps, not the guard, so the guard is moved out of the way.
    doc["solver"]["energy_guard"] = toml_edit::value(1e9);
    if std::env::var_os("DEMFEM_BENCH_SERIAL").is_some() || rayon::current_num_threads() == 1 {
        // (On one thread the FMU takes the serial loops by itself, as `demfem run --threads 1`
        // does: the CLI side gets them too.)
        // Serial force loops: under callgrind the work then stays on the calling thread.
        doc["solver"]["parallel"] = toml_edit::value(false);
    }
    doc.to_string()
}

#[inline(never)]
fn cli(scene_path: &Path, text: &str, out: &Path) -> (f64, u64) {
    let scene = Scene::parse(text, scene_path).expect("scene");
    // The build is part of the run; subtract a build alone (not part of either loop).
    let t0 = cpu();
    let s = demfem::run::run(&scene, out, |_, _| {}).expect("run");
    let run = cpu() - t0;
    let t0 = cpu();
    let _ = demfem::scene::build::build(&scene).expect("build");
    (run - (cpu() - t0), s.substeps)
}

#[inline(never)]
fn fmu(res: &Path, text: &str, scene_path: &Path, h: f64, steps: u64) -> (f64, u64) {
    let scene = Scene::parse(text, scene_path).expect("scene");
    let table = Table::new(&scene);
    let of = |ty: Type| -> Vec<u32> {
        table
            .vars
            .iter()
            .filter(|v| v.causality == Causality::Output && v.ty == ty)
            .map(|v| v.vr)
            .collect()
    };
    let (fo, uo) = (of(Type::Float64), of(Type::UInt64));
    let inputs: Vec<u32> = table
        .vars
        .iter()
        .filter(|v| v.causality == Causality::Input)
        .map(|v| v.vr)
        .collect();
    let p = vec![PRESSURE; inputs.len()];
    let (mut fv, mut uv) = (vec![0.0; fo.len()], vec![0u64; uo.len()]);
    std::fs::write(res.join("scene.toml"), text).unwrap();
    let token = CString::new(demfem::fmi::token::token(text)).unwrap();
    let name = CString::new("bench").unwrap();
    let path = CString::new(res.to_str().unwrap()).unwrap();
    let mut substeps = 0u64;
    // SAFETY: the FMI 3.0 calling contract: strings NUL-terminated, arrays of the lengths
    // given, the instance used only between instantiation and fmi3FreeInstance.
    let wall = unsafe {
        let inst = fmi3InstantiateCoSimulation(
            name.as_ptr(),
            token.as_ptr(),
            path.as_ptr(),
            false,
            false,
            false,
            false,
            std::ptr::null(),
            0,
            std::ptr::null_mut(),
            None,
            None,
        );
        assert!(!inst.is_null());
        assert_eq!(
            fmi3EnterInitializationMode(inst, false, 0.0, 0.0, false, 0.0),
            fmi3Status_fmi3OK
        );
        assert_eq!(fmi3ExitInitializationMode(inst), fmi3Status_fmi3OK);
        let t0 = cpu();
        let mut t = 0.0;
        for k in 0..steps {
            let s = fmi3SetFloat64(inst, inputs.as_ptr(), inputs.len(), p.as_ptr(), p.len());
            assert_eq!(s, fmi3Status_fmi3OK);
            let (mut ev, mut term, mut early, mut last) = (false, false, false, 0.0);
            let t_next = (k + 1) as f64 * h;
            let s = fmi3DoStep(
                inst,
                t,
                t_next - t,
                true,
                &mut ev,
                &mut term,
                &mut early,
                &mut last,
            );
            assert_eq!(s, fmi3Status_fmi3OK);
            t = last;
            let s = fmi3GetFloat64(inst, fo.as_ptr(), fo.len(), fv.as_mut_ptr(), fv.len());
            assert_eq!(s, fmi3Status_fmi3OK);
            let s = fmi3GetUInt64(inst, uo.as_ptr(), uo.len(), uv.as_mut_ptr(), uv.len());
            assert_eq!(s, fmi3Status_fmi3OK);
            substeps += uv[1];
        }
        let wall = cpu() - t0;
        fmi3FreeInstance(inst);
        wall
    };
    (wall, substeps)
}

fn main() {
    let root = PathBuf::from(env!("CARGO_MANIFEST_DIR"));
    let mut scenes: Vec<PathBuf> = std::env::args()
        .skip(1)
        .filter(|a| a.ends_with(".toml"))
        .map(PathBuf::from)
        .collect();
    if scenes.is_empty() {
        scenes = ["verify/box_pulse", "verify/lattice_wave", "wall"]
            .iter()
            .map(|s| root.join(format!("examples/scenes/{s}.toml")))
            .collect();
    }
    let work = std::env::temp_dir().join(format!("demfem_fmu_bench_{}", std::process::id()));
    println!("| scene | subcycles/step | CLI µs/subcycle | FMU µs/subcycle | FMU/CLI | rollback copy / subcycle |");
    println!("|---|---|---|---|---|---|");
    for path in &scenes {
        let text = timed(
            &constant_histories(&std::fs::read_to_string(path).expect("scene file")),
            1.0,
            1.0,
        );
        let scene = Scene::parse(&text, path).expect("scene");
        let (world, _) = demfem::scene::build::build(&scene).expect("build");
        let dt = world.step_size();
        // One rollback copy (as fmi3DoStep takes it: into the buffers of the last one).
        let mut backup = world.clone();
        let t0 = cpu();
        for _ in 0..200 {
            demfem::fmi::rollback::copy(&mut backup, &world);
        }
        let copy = (cpu() - t0) / 200.0;
        let mut sub = None;
        build_only(&scene);
        let only: Option<u64> = std::env::var("DEMFEM_BENCH_N")
            .ok()
            .and_then(|s| s.parse().ok());
        for n in [1u64, 10, 100]
            .into_iter()
            .filter(|n| only.is_none_or(|o| o == *n))
        {
            // h slightly below n stable steps: exactly n subcycles per communication step.
            let h = n as f64 * dt * 0.999;
            let steps = (subcycles() / n).max(3);
            let t = timed(&text, steps as f64 * h, h);
            let (mut best_cli, mut best_fmu) = (f64::INFINITY, f64::INFINITY);
            let (mut n_cli, mut n_fmu) = (0, 0);
            for r in 0..repeats() {
                let dir = work.join(format!("{}_{n}_{r}", scene.scene.name));
                let res = dir.join("resources");
                std::fs::create_dir_all(&res).unwrap();
                let (w, s) = cli(path, &t, &dir.join("out"));
                best_cli = best_cli.min(w);
                n_cli = s;
                let (w, s) = fmu(&res, &t, path, h, steps);
                best_fmu = best_fmu.min(w);
                n_fmu = s;
            }
            assert_eq!(n_cli, n_fmu, "same subcycles");
            let (c, f) = (best_cli / n_cli as f64 * 1e6, best_fmu / n_fmu as f64 * 1e6);
            let per_sub = *sub.get_or_insert(c);
            println!(
                "| {} | {n} | {c:.1} | {f:.1} | {:.3} | {:.2} |",
                scene.scene.name,
                f / c,
                copy * 1e6 / per_sub
            );
        }
    }
    let _ = std::fs::remove_dir_all(&work);
}
