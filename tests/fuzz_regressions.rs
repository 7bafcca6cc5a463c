//! Oracles: none physical (no panic, bounded allocation on fuzzed inputs).
//!
//! The fuzz targets' inputs in the default suite (issue 8): every file of `fuzz/corpus/<target>/`
//! (seeds and a minimised sample of what `make fuzz` found) and of `fuzz/regressions/<target>/`
//! (inputs that once crashed, hung or over-allocated) goes through the same entry points as
//! `fuzz/fuzz_targets/<target>.rs`, and must give a value or an error message, with no panic
//! (not even one caught inside, as libFuzzer's panic hook would report it).
//!
//! A counting global allocator checks "no unbounded allocation": the peak of live heap bytes
//! during one input stays below 64 × the input's length + 8 MB for the Gmsh and state targets
//! (bincode's limit and the reader's checks bound them by the input), and below 64 MB for the
//! scene target (under the fuzz targets' size limit of 2·10⁴ elements and particles).
//!
//! `DEMFEM_WRITE_SEEDS=1 cargo test --release --test fuzz_regressions` rewrites the state
//! seeds (serialized FMU states and checkpoints of two small scenes) after a format change.

use demfem::checkpoint::{self, Checkpoint, CheckpointRef};
use demfem::fmi::mode::Mode;
use demfem::fmi::state::{self, Snapshot};
use std::alloc::{GlobalAlloc, Layout, System};
use std::path::PathBuf;
use std::sync::atomic::{AtomicUsize, Ordering};
use std::sync::Mutex;

/// Heap bytes live now and the peak since the last reset (all threads).
struct Counting;
static LIVE: AtomicUsize = AtomicUsize::new(0);
static PEAK: AtomicUsize = AtomicUsize::new(0);

// SAFETY: forwards to the system allocator unchanged; only counts.
unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, l: Layout) -> *mut u8 {
        // SAFETY: same contract as the caller's.
        let p = unsafe { System.alloc(l) };
        if !p.is_null() {
            let now = LIVE.fetch_add(l.size(), Ordering::Relaxed) + l.size();
            PEAK.fetch_max(now, Ordering::Relaxed);
        }
        p
    }
    unsafe fn dealloc(&self, p: *mut u8, l: Layout) {
        LIVE.fetch_sub(l.size(), Ordering::Relaxed);
        // SAFETY: same contract as the caller's.
        unsafe { System.dealloc(p, l) }
    }
}

#[global_allocator]
static ALLOC: Counting = Counting;

/// The counters are process-wide: the tests of this file take turns.
static SERIAL: Mutex<()> = Mutex::new(());

/// The token the state seeds are written with (as in fuzz/fuzz_targets/state.rs).
const TOKEN: &str = "{00000000-0000-0000-0000-000000000000}";

fn root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
}

/// The inputs of one target: corpus and regressions, sorted.
fn inputs(target: &str) -> Vec<PathBuf> {
    let mut v = Vec::new();
    for dir in ["corpus", "regressions"] {
        let d = root().join("fuzz").join(dir).join(target);
        if let Ok(rd) = std::fs::read_dir(&d) {
            v.extend(rd.filter_map(|e| e.ok()).map(|e| e.path()).filter(|p| {
                p.is_file()
                    && !p
                        .file_name()
                        .is_some_and(|n| n.to_string_lossy().starts_with('.'))
            }));
        }
    }
    v.sort();
    v
}

/// Runs `f` on every input of `target` under catch_unwind, with the peak-heap bound
/// `bound(len)`; returns (inputs, accepted). Fails listing every input that misbehaved.
fn drive(
    target: &str,
    bound: impl Fn(usize) -> usize,
    f: impl Fn(&[u8]) -> bool,
) -> (usize, usize) {
    let files = inputs(target);
    let mut bad = Vec::new();
    let mut accepted = 0;
    // As under libFuzzer, a panic counts even when the code catches it (the Gmsh reader wraps
    // mshio in catch_unwind): a panic hook sees every one.
    static PANICS: AtomicUsize = AtomicUsize::new(0);
    let default_hook = std::panic::take_hook();
    std::panic::set_hook(Box::new(|info| {
        PANICS.fetch_add(1, Ordering::Relaxed);
        eprintln!("{info}");
    }));
    for p in &files {
        let bytes = std::fs::read(p).expect("input");
        let base = LIVE.load(Ordering::Relaxed);
        PEAK.store(base, Ordering::Relaxed);
        let before = PANICS.load(Ordering::Relaxed);
        match std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| f(&bytes))) {
            Ok(ok) => accepted += ok as usize,
            Err(_) => bad.push(format!("{}: panicked", p.display())),
        }
        if PANICS.load(Ordering::Relaxed) != before {
            bad.push(format!("{}: panicked (caught inside)", p.display()));
        }
        let peak = PEAK.load(Ordering::Relaxed).saturating_sub(base);
        if peak > bound(bytes.len()) {
            bad.push(format!(
                "{}: peak heap {peak} bytes for {} input bytes",
                p.display(),
                bytes.len()
            ));
        }
    }
    std::panic::set_hook(default_hook);
    assert!(bad.is_empty(), "{target}:\n{}", bad.join("\n"));
    println!(
        "{target}: {} inputs, {accepted} accepted, the rest refused with a message",
        files.len()
    );
    (files.len(), accepted)
}

fn scene_entry(bytes: &[u8]) -> bool {
    demfem::scene::set_size_limits(20_000, 20_000);
    let Ok(text) = std::str::from_utf8(bytes) else {
        return false;
    };
    // As in the fuzz target: relative mesh paths resolve against fuzz/.
    let path = root().join("fuzz").join("fuzz-input.toml");
    match demfem::scene::Scene::parse(text, &path) {
        Ok(s) => match demfem::scene::build::build(&s) {
            Ok(_) => true,
            Err(e) => {
                assert!(!e.to_string().is_empty());
                false
            }
        },
        Err(e) => {
            assert!(e.to_string().contains("fuzz-input.toml"), "{e}");
            false
        }
    }
}

fn gmsh_entry(bytes: &[u8]) -> bool {
    let Some((&first, rest)) = bytes.split_first() else {
        return false;
    };
    let dim = if first & 1 == 0 { 2 } else { 3 };
    match demfem::mesh::gmsh::read_msh_bytes(rest, dim) {
        Ok(_) => true,
        Err(e) => {
            assert!(!e.is_empty());
            false
        }
    }
}

fn state_entry(bytes: &[u8]) -> bool {
    let a = state::deserialize(bytes, TOKEN).is_ok();
    let b =
        state::decode::<Checkpoint>(bytes, checkpoint::MAGIC, checkpoint::FORMAT, TOKEN).is_ok();
    let c = state::decode_payload::<Snapshot>(bytes).is_ok();
    let d = state::decode_payload::<Checkpoint>(bytes).is_ok();
    a || b || c || d
}

#[test]
fn scene_inputs_give_a_scene_or_a_message() {
    let _g = SERIAL.lock().unwrap_or_else(|e| e.into_inner());
    let (n, ok) = drive("scene", |_| 64 << 20, scene_entry);
    assert!(
        n >= 60 && ok >= 10,
        "{n} inputs, {ok} accepted: the corpus is kept in the repo"
    );
}

#[test]
fn gmsh_inputs_give_a_mesh_or_a_message() {
    let _g = SERIAL.lock().unwrap_or_else(|e| e.into_inner());
    let (n, ok) = drive("gmsh", |len| 64 * len + (8 << 20), gmsh_entry);
    assert!(n >= 8 && ok >= 4, "{n} inputs, {ok} accepted");
}

#[test]
fn state_inputs_give_a_state_or_a_message() {
    let _g = SERIAL.lock().unwrap_or_else(|e| e.into_inner());
    // The stored seeds go stale when the world's fields change (then they are refused, which
    // is fine here); state_seeds_round_trip checks freshly written ones.
    let (n, _) = drive("state", |len| 64 * len + (8 << 20), state_entry);
    assert!(n >= 4, "{n} inputs");
}

/// Seeds of the state target: the FMU state and the checkpoint of two small scenes, framed,
/// and their bare payloads. They must decode (the framing round-trips) and are written to
/// fuzz/corpus/state/ with DEMFEM_WRITE_SEEDS=1 (collision only: bar_wave's 82 kB are too long for
/// the fuzzer).
#[test]
fn state_seeds_round_trip() {
    let _g = SERIAL.lock().unwrap_or_else(|e| e.into_inner());
    let write = std::env::var_os("DEMFEM_WRITE_SEEDS").is_some();
    for name in ["collision", "bar_wave"] {
        let sc =
            demfem::scene::Scene::load(&root().join(format!("examples/scenes/verify/{name}.toml")))
                .expect("scene");
        let (mut world, _) = demfem::scene::build::build(&sc).expect("build");
        demfem::Stepper::new()
            .advance(&mut world, 1e-6)
            .expect("step");
        let snap = Snapshot {
            mode: Mode::StepMode,
            params: Default::default(),
            inputs: vec![0.0; world.zones.len()],
            load_time: None,
            world: Some(world.clone()),
            start_time: 0.0,
            stop_time: Some(1e-3),
        };
        let fmu = state::serialize(&snap, TOKEN).expect("serialize");
        let back = state::deserialize(&fmu, TOKEN).expect("deserialize");
        assert_eq!(
            state::serialize(&back, TOKEN).unwrap(),
            fmu,
            "{name}: round trip"
        );
        let ck = state::encode(
            &CheckpointRef {
                world: &world,
                next_row: 3,
                next_vtk: 1e-4,
                frames: &[(0.0, "fem_0000.vtu".into())],
                frame_count: 1,
                worst_balance: 0.0,
                peak_scale: 0.0,
            },
            checkpoint::MAGIC,
            checkpoint::FORMAT,
            TOKEN,
        )
        .expect("encode");
        let c: Checkpoint =
            state::decode(&ck, checkpoint::MAGIC, checkpoint::FORMAT, TOKEN).expect("decode");
        assert_eq!(c.world.time.to_bits(), world.time.to_bits());
        // The bare payloads follow the 14 + token + 8 bytes of the frame.
        let skip = 14 + TOKEN.len() + 8;
        assert!(state::decode_payload::<Snapshot>(&fmu[skip..]).is_ok());
        assert!(state::decode_payload::<Checkpoint>(&ck[skip..]).is_ok());
        if write && name == "collision" {
            let d = root().join("fuzz/corpus/state");
            std::fs::create_dir_all(&d).unwrap();
            for (k, b) in [
                ("fmu", &fmu[..]),
                ("ckpt", &ck[..]),
                ("fmu-payload", &fmu[skip..]),
                ("ckpt-payload", &ck[skip..]),
            ] {
                std::fs::write(d.join(format!("seed-{name}-{k}.bin")), b).unwrap();
            }
        }
    }
}

/// Length prefixes that ask for far more than the input holds are refused without the
/// allocation they ask for.
#[test]
fn huge_length_prefixes_do_not_allocate() {
    let _g = SERIAL.lock().unwrap_or_else(|e| e.into_inner());
    for fill in [0xffu8, 0x7f, 0x10] {
        for len in [8usize, 64, 1000] {
            let bytes = vec![fill; len];
            let base = LIVE.load(Ordering::Relaxed);
            PEAK.store(base, Ordering::Relaxed);
            assert!(!state_entry(&bytes) || fill == 0x10);
            let peak = PEAK.load(Ordering::Relaxed) - base;
            assert!(
                peak <= 64 * len + (1 << 20),
                "{len} bytes of {fill:#x}: peak heap {peak}"
            );
        }
    }
}
