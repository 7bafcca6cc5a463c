//! Whole-subcycle cost against entity count, 1e3 to 1e6, one thread (`cargo bench --bench
//! scaling`): the granular periodic fcc packing (particles), the bonded fcc lattice
//! (particles) and the tet4 box (elements). For each size it prints the time per subcycle, per
//! entity-step (CPU time of the process, so that other load on the machine does not count;
//! wall time where a run is too short for its 10 ms ticks), and the live heap bytes per
//! entity that the built world holds (a counting allocator: bytes allocated minus freed
//! between before and after the build), then the least-squares exponent p of t ∝ nᵖ. `DEMFEM_SCALING_SIZES=k` runs the k smallest sizes
//! only (default all 6, up to 1e6).
//! Not a criterion bench: one 1e6 case takes seconds per step, and the fit needs the table.

use demfem::bench::{granular_fcc, parse, texts};
use demfem::scene::build::build;
use demfem::step::Stepper;
use std::alloc::{GlobalAlloc, Layout, System};
use std::sync::atomic::{AtomicIsize, Ordering};
use std::time::Instant;

/// Counts live heap bytes.
struct Counting;
static LIVE: AtomicIsize = AtomicIsize::new(0);

// SAFETY: forwards to the system allocator unchanged; only counts the sizes.
unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, l: Layout) -> *mut u8 {
        LIVE.fetch_add(l.size() as isize, Ordering::Relaxed);
        // SAFETY: same layout contract as the caller's.
        unsafe { System.alloc(l) }
    }
    unsafe fn dealloc(&self, p: *mut u8, l: Layout) {
        LIVE.fetch_sub(l.size() as isize, Ordering::Relaxed);
        // SAFETY: `p` came from `alloc` with this layout.
        unsafe { System.dealloc(p, l) }
    }
    unsafe fn realloc(&self, p: *mut u8, l: Layout, new: usize) -> *mut u8 {
        LIVE.fetch_add(new as isize - l.size() as isize, Ordering::Relaxed);
        // SAFETY: as for `realloc` of the system allocator.
        unsafe { System.realloc(p, l, new) }
    }
}

#[global_allocator]
static ALLOC: Counting = Counting;

struct Row {
    n: usize,
    step: f64,
    bytes: f64,
}

fn measure(text: &str) -> Row {
    let mut sc = parse(text);
    sc.solver.parallel = false;
    sc.solver.energy_guard = f64::INFINITY;
    let before = LIVE.load(Ordering::Relaxed);
    let (mut w, built) = build(&sc).expect("bench scene builds");
    drop(built);
    let mut st = Stepper::new();
    let dt = w.step_size();
    // Two warm-up subcycles (the first one sizes the scratch buffers).
    st.subcycle(&mut w, dt).expect("warm-up");
    st.subcycle(&mut w, dt).expect("warm-up");
    let bytes = (LIVE.load(Ordering::Relaxed) - before) as f64;
    let n = w.elements().max(w.particles());
    // About 5e6 entity-steps per run, at least 3 subcycles; the median of 3 runs.
    let steps = (5e6 / n as f64).clamp(3.0, 2000.0) as usize;
    let mut t = Vec::new();
    for _ in 0..3 {
        let (c0, t0) = (cpu_time(), Instant::now());
        for _ in 0..steps {
            st.subcycle(&mut w, dt).expect("bench step");
        }
        let cpu = cpu_time().zip(c0).map(|(a, b)| a - b);
        // CPU time (robust on a shared machine) when it has resolution, else wall time.
        let s = match cpu {
            Some(c) if c >= 0.5 => c,
            _ => t0.elapsed().as_secs_f64(),
        };
        t.push(s / steps as f64);
    }
    t.sort_by(f64::total_cmp);
    Row {
        n,
        step: t[1],
        bytes: bytes / n as f64,
    }
}

/// CPU time of this process (user + system, s) from /proc/self/stat (ticks of 1/100 s), the
/// benches being single-threaded; None where /proc is missing.
fn cpu_time() -> Option<f64> {
    let s = std::fs::read_to_string("/proc/self/stat").ok()?;
    // Fields after the parenthesised command: state is field 3, utime 14, stime 15.
    let rest = &s[s.rfind(')')? + 2..];
    let f: Vec<&str> = rest.split_whitespace().collect();
    let ticks: f64 = f.get(11)?.parse::<f64>().ok()? + f.get(12)?.parse::<f64>().ok()?;
    Some(ticks / 100.0)
}

/// Least-squares slope of ln t against ln n.
fn exponent(rows: &[Row]) -> f64 {
    let m = rows.len() as f64;
    let (xs, ys): (Vec<f64>, Vec<f64>) = rows
        .iter()
        .map(|r| ((r.n as f64).ln(), r.step.ln()))
        .unzip();
    let (mx, my) = (xs.iter().sum::<f64>() / m, ys.iter().sum::<f64>() / m);
    let sxy: f64 = xs.iter().zip(&ys).map(|(x, y)| (x - mx) * (y - my)).sum();
    let sxx: f64 = xs.iter().map(|x| (x - mx) * (x - mx)).sum();
    sxy / sxx
}

fn main() {
    let count: usize = std::env::var("DEMFEM_SCALING_SIZES")
        .ok()
        .and_then(|s| s.parse().ok())
        .unwrap_or(6);
    // Linear sizes giving ≈ 1e3, 4e3, 1.6e4, 6e4, 2.6e5, 1e6 entities.
    let families: [(&str, Vec<String>); 3] = [
        (
            "granular fcc (particles)",
            [6, 10, 16, 25, 40, 63].map(granular_fcc).to_vec(),
        ),
        (
            "bonded fcc lattice (particles)",
            [12, 20, 32, 49, 80, 125]
                .map(|s| texts(s)[2].1.clone())
                .to_vec(),
        ),
        (
            "tet4 box (elements)",
            [6, 9, 14, 22, 35, 55]
                .map(|s| texts(s)[0].1.clone())
                .to_vec(),
        ),
    ];
    for (name, sizes) in families {
        println!("\n{name}");
        println!(
            "{:>10} {:>14} {:>16} {:>14}",
            "entities", "s/subcycle", "ns/entity-step", "bytes/entity"
        );
        let mut rows = Vec::new();
        for text in sizes.iter().take(count) {
            let r = measure(text);
            println!(
                "{:>10} {:>14.4e} {:>16.1} {:>14.0}",
                r.n,
                r.step,
                r.step / r.n as f64 * 1e9,
                r.bytes
            );
            rows.push(r);
        }
        if rows.len() >= 2 {
            println!("exponent p (t ∝ n^p): {:.3}", exponent(&rows));
        }
    }
}
