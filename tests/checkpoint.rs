//! Oracles: restart ≡ uninterrupted run bit for bit (reference solution); refusals of bad checkpoints.
//!
//! CLI checkpoint and restart (issue 8), through the `demfem` binary as a user runs it.
//!
//! The scene `tests/scenes/good/adaptive_impact_small.toml` converts most of an adaptive plate,
//! breaks bonds, brings a bonded slug into contact with the mesh and counts fragments within its
//! 1 ms, so a checkpoint taken mid-run carries every part of the world (FEM, DEM, coupling,
//! contact history, energy account, loads).
//!
//! - A run resumed from a checkpoint writes, from the restart time on, the rows of the
//!   uninterrupted run bit for bit (series.csv rows are printed in shortest round-trip form, so
//!   equal text is equal bits); resumed into the uninterrupted run's folder, the whole
//!   `series.csv` and `frames.pvd` come out byte-equal.
//! - A checkpoint of another scene, of another format version, a truncated or altered one, and
//!   a file that is no checkpoint are refused with exit code 2 and a message naming the file.
//! - Writing a later checkpoint leaves the earlier ones byte-equal and no temporary file behind.

use std::path::{Path, PathBuf};
use std::process::Command;

fn root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
}

fn scene() -> PathBuf {
    root().join("tests/scenes/good/adaptive_impact_small.toml")
}

#[path = "common/scratch.rs"]
mod scratch;

fn scratch(name: &str) -> scratch::Scratch {
    scratch::Scratch::new(&format!("ckpt-{name}"))
}

/// Runs `demfem run` with `args`; returns (exit code, stdout + stderr).
fn demfem(args: &[&str]) -> (i32, String) {
    let out = Command::new(env!("CARGO_BIN_EXE_demfem"))
        .arg("run")
        .args(args)
        .arg("--quiet")
        .output()
        .expect("demfem runs");
    let text = format!(
        "{}{}",
        String::from_utf8_lossy(&out.stdout),
        String::from_utf8_lossy(&out.stderr)
    );
    (out.status.code().unwrap_or(-1), text)
}

fn s(p: &Path) -> &str {
    p.to_str().expect("utf-8 path")
}

/// The uninterrupted run with a checkpoint every 0.1 ms, in `dir`.
fn full_run(dir: &Path) {
    let (code, text) = demfem(&[s(&scene()), "--out", s(dir), "--checkpoint-every", "1e-4"]);
    assert_eq!(code, 0, "{text}");
}

fn ckpt(dir: &Path, t: &str) -> PathBuf {
    dir.join(format!("checkpoint-{t}.ckpt"))
}

#[test]
fn a_resumed_run_repeats_the_uninterrupted_one_bit_for_bit() {
    let d = scratch("resume");
    let full = d.join("full");
    full_run(&full);
    for k in 1..=9 {
        let f = ckpt(&full, &format!("{k}.000000e-4"));
        assert!(f.exists(), "{} written", f.display());
    }
    assert!(
        !ckpt(&full, "1.000000e-3").exists(),
        "no checkpoint at the end time"
    );
    let want = std::fs::read_to_string(full.join("series.csv")).expect("series");
    let want: Vec<&str> = want.lines().collect();

    // Resumed into a new folder, from 0.1 ms (conversion under way) and 0.5 ms.
    for t in ["1.000000e-4", "5.000000e-4"] {
        let out = d.join(format!("resumed-{t}"));
        let (code, text) = demfem(&[
            s(&scene()),
            "--out",
            s(&out),
            "--resume",
            s(&ckpt(&full, t)),
        ]);
        assert_eq!(code, 0, "{text}");
        let got = std::fs::read_to_string(out.join("series.csv")).expect("series");
        let got: Vec<&str> = got.lines().collect();
        assert_eq!(got[0], want[0], "same header");
        let t0: f64 = t.parse().unwrap();
        let first = got[1].split(',').next().unwrap().parse::<f64>().unwrap();
        assert!(
            (first - t0).abs() <= 1e-12 * t0,
            "the resumed series starts at the restart time {t0}, got {first}"
        );
        let at = want
            .iter()
            .position(|l| *l == got[1])
            .unwrap_or_else(|| panic!("row at the restart time {t} differs:\n{}", got[1]));
        assert_eq!(
            &want[at..],
            &got[1..],
            "rows from the restart time {t} on equal the uninterrupted run's"
        );
        assert!(got.len() >= 50, "resumed run wrote {} rows", got.len());
    }

    // Resumed into a copy of the uninterrupted run's folder: the whole files come out equal
    // (rows after the restart time are dropped and written again).
    let again = d.join("again");
    std::fs::create_dir_all(&again).unwrap();
    for f in ["series.csv", "frames.pvd"] {
        std::fs::copy(full.join(f), again.join(f)).unwrap();
    }
    let (code, text) = demfem(&[
        s(&scene()),
        "--out",
        s(&again),
        "--resume",
        s(&ckpt(&full, "3.000000e-4")),
        "--checkpoint-every",
        "1e-4",
    ]);
    assert_eq!(code, 0, "{text}");
    for f in ["series.csv", "frames.pvd"] {
        assert_eq!(
            std::fs::read(again.join(f)).unwrap(),
            std::fs::read(full.join(f)).unwrap(),
            "{f} of the resumed run equals the uninterrupted run's"
        );
    }
    // And the checkpoints it wrote after the restart equal the uninterrupted run's.
    assert!(!ckpt(&again, "3.000000e-4").exists());
    for k in 4..=9 {
        let t = format!("{k}.000000e-4");
        assert_eq!(
            std::fs::read(ckpt(&again, &t)).unwrap(),
            std::fs::read(ckpt(&full, &t)).unwrap(),
            "checkpoint at {t} repeats bit for bit"
        );
    }
    let tmp: Vec<_> = std::fs::read_dir(&again)
        .unwrap()
        .filter_map(|e| e.ok())
        .filter(|e| e.file_name().to_string_lossy().ends_with(".tmp"))
        .collect();
    assert!(tmp.is_empty(), "no temporary files left: {tmp:?}");
}

/// Resumes `scene_file` from `file`; asserts refusal with every `expect` in the message.
fn refused(scene_file: &Path, file: &Path, expect: &[&str]) {
    let out = file.with_extension("out");
    let (code, text) = demfem(&[s(scene_file), "--out", s(&out), "--resume", s(file)]);
    assert_eq!(code, 2, "refused with exit code 2: {text}");
    assert!(text.contains(s(file)), "message names the file: {text}");
    for e in expect {
        assert!(text.contains(e), "message contains {e:?}: {text}");
    }
    assert!(!text.contains("panicked"), "{text}");
    println!("{}", text.trim());
}

#[test]
fn checkpoints_of_other_scenes_versions_or_corrupt_bytes_are_refused() {
    let d = scratch("refuse");
    let full = d.join("full");
    let (code, text) = demfem(&[s(&scene()), "--out", s(&full), "--checkpoint-every", "2e-4"]);
    assert_eq!(code, 0, "{text}");
    let good = ckpt(&full, "2.000000e-4");
    let bytes = std::fs::read(&good).expect("checkpoint");

    // Another scene: the same file with one value changed.
    let other = d.join("other.toml");
    let text = std::fs::read_to_string(scene()).unwrap();
    std::fs::write(&other, text.replace("peak = 6e6", "peak = 7e6")).unwrap();
    refused(
        &other,
        &good,
        &["belongs to another scene or solver version"],
    );
    // Only comments changed: the same scene, accepted.
    let comments = d.join("comments.toml");
    std::fs::write(&comments, format!("# a new comment\n{text}")).unwrap();
    let (code, msg) = demfem(&[s(&comments), "--out", s(&d.join("c")), "--resume", s(&good)]);
    assert_eq!(code, 0, "a comment does not change the scene: {msg}");

    // Another format version (bytes 8..12).
    let f = d.join("format.ckpt");
    let mut b = bytes.clone();
    b[8..12].copy_from_slice(&99u32.to_le_bytes());
    std::fs::write(&f, &b).unwrap();
    refused(
        &scene(),
        &f,
        &["checkpoint format version 99", "reads version 3"],
    );

    // Truncated, at several lengths (inside the header, the token, the payload).
    for n in [3, 13, 30, 60, bytes.len() / 2, bytes.len() - 1] {
        let f = d.join(format!("cut{n}.ckpt"));
        std::fs::write(&f, &bytes[..n]).unwrap();
        let expect = if n < 14 {
            "not a demfem checkpoint"
        } else {
            "truncated or corrupt checkpoint"
        };
        refused(&scene(), &f, &[expect]);
    }
    // One bit flipped in the payload.
    let f = d.join("flip.ckpt");
    let mut b = bytes.clone();
    let k = b.len() - 1000;
    b[k] ^= 0x10;
    std::fs::write(&f, &b).unwrap();
    refused(
        &scene(),
        &f,
        &["truncated or corrupt checkpoint", "checksum"],
    );
    // Not a checkpoint at all; a missing file.
    let f = d.join("garbage.ckpt");
    std::fs::write(&f, b"[scene]\nname = \"x\"\n").unwrap();
    refused(&scene(), &f, &["not a demfem checkpoint"]);
    refused(&scene(), &d.join("missing.ckpt"), &["No such file"]);
    // A bad interval.
    let (code, msg) = demfem(&[
        s(&scene()),
        "--out",
        s(&d.join("z")),
        "--checkpoint-every",
        "0",
    ]);
    assert_eq!(code, 2, "{msg}");
    assert!(
        msg.contains("--checkpoint-every: expected a finite time > 0 s"),
        "{msg}"
    );
}

#[test]
fn writing_a_checkpoint_leaves_the_earlier_ones_intact() {
    use demfem::checkpoint::{read, scene_identity, write, CheckpointRef};
    let d = scratch("atomic");
    let sc = demfem::scene::Scene::load(&scene()).unwrap();
    let id = scene_identity(&sc).unwrap();
    let (mut world, _) = demfem::scene::build::build(&sc).unwrap();
    let mut stepper = demfem::Stepper::new();
    let save = |w: &demfem::World| {
        write(
            &d,
            &CheckpointRef {
                world: w,
                next_row: 1,
                next_vtk: 0.0,
                frames: &[],
                frame_count: 0,
                worst_balance: 0.0,
                peak_scale: 0.0,
            },
            &id,
        )
        .unwrap()
    };
    stepper.advance(&mut world, 2e-5).unwrap();
    let first = save(&world);
    let first_bytes = std::fs::read(&first).unwrap();
    stepper.advance(&mut world, 2e-5).unwrap();
    let second = save(&world);
    assert_ne!(first, second);
    assert_eq!(
        std::fs::read(&first).unwrap(),
        first_bytes,
        "earlier checkpoint untouched"
    );
    // A leftover temporary file of a crashed write does not disturb the next write.
    let stale = d.join(format!(
        ".{}.tmp",
        demfem::checkpoint::file_name(world.time)
    ));
    std::fs::write(&stale, b"half a checkp").unwrap();
    let again = save(&world);
    assert_eq!(again, second);
    assert!(!stale.exists(), "the temporary file was renamed into place");
    let ck = read(&second, &id).unwrap();
    assert_eq!(ck.world.time.to_bits(), world.time.to_bits());
    assert_eq!(ck.world.steps, world.steps);
}

/// A checkpoint forged with a valid checksum and scene identity but a bond pointing past the
/// particle arrays: `--resume` refuses it with a message naming the file (exit 2), it does not
/// crash.
#[test]
fn a_forged_checkpoint_is_refused_not_a_crash() {
    use demfem::checkpoint::{self, CheckpointRef};
    use demfem::scene::{build, Scene};
    let dir = scratch("forged");
    let sc = Scene::load(&scene()).expect("scene");
    let (mut w, _) = build::build(&sc).expect("builds");
    demfem::step::prime(&mut w);
    let np = w.dem.as_ref().expect("particles").len() as u32;
    w.dem.as_mut().unwrap().bonds[0].j = np + 1000;
    let identity = checkpoint::scene_identity(&sc).expect("identity");
    let file = checkpoint::write(
        &dir,
        &CheckpointRef {
            world: &w,
            next_row: 0,
            next_vtk: 0.0,
            frames: &[],
            frame_count: 0,
            worst_balance: 0.0,
            peak_scale: 0.0,
        },
        &identity,
    )
    .expect("written");
    let (code, text) = demfem(&[s(&scene()), "--out", s(&dir), "--resume", s(&file)]);
    assert_eq!(code, 2, "{text}");
    assert!(
        text.contains("--resume") && text.contains("inconsistent state"),
        "{text}"
    );
}
