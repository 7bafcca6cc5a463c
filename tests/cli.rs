//! Oracles: model mass = ρV (conservation of the built model), `--refine` ≡ the hand-refined
//! scene and `--threads 1` ≡ `--threads 2` (reference solutions, byte for byte); refusals.
//!
//! The `demfem` command line as a user runs it: `demfem check` prints the built model (its
//! element count and mass are checked against the scene's geometry: ρ × volume × thickness),
//! `demfem run --refine N` refines generator meshes (×N cells per direction, radii ÷ N): the
//! run equals that of the scene refined by hand, with N² the elements and the same mass, `--threads 1` and `--threads 2` give byte-identical series.csv (reductions
//! in a fixed order, STYLE.md), and bad values of each flag are refused with exit code 2 and
//! a message naming the flag.

use std::path::{Path, PathBuf};
use std::process::Command;
#[path = "common/oracle.rs"]
mod oracle;
#[path = "common/scratch.rs"]
mod scratch;
use scratch::Scratch;

fn root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
}

fn demfem(args: &[&str]) -> (i32, String, String) {
    let out = Command::new(env!("CARGO_BIN_EXE_demfem"))
        .args(args)
        .output()
        .expect("demfem runs");
    (
        out.status.code().unwrap_or(-1),
        String::from_utf8_lossy(&out.stdout).into_owned(),
        String::from_utf8_lossy(&out.stderr).into_owned(),
    )
}

fn s(p: &Path) -> &str {
    p.to_str().unwrap()
}

/// The number after `key` in `text` ("… 200 elements, …", "mass 7.85e-1 kg").
fn number_before(text: &str, key: &str) -> f64 {
    let i = text
        .find(key)
        .unwrap_or_else(|| panic!("no {key:?} in {text}"));
    text[..i]
        .split_whitespace()
        .last()
        .unwrap()
        .trim_end_matches(',')
        .parse()
        .unwrap()
}

fn number_after(text: &str, key: &str) -> f64 {
    let i = text
        .find(key)
        .unwrap_or_else(|| panic!("no {key:?} in {text}"))
        + key.len();
    text[i..]
        .split_whitespace()
        .next()
        .unwrap()
        .trim_end_matches(',')
        .parse()
        .unwrap()
}

#[test]
fn check_prints_the_built_model() {
    let scene = root().join("examples/scenes/verify/bar_wave.toml");
    let (code, out, err) = demfem(&["check", s(&scene)]);
    println!("{out}{err}");
    assert_eq!(code, 0, "{err}");
    // 100 × 1 squares, two triangles each; steel 7850 kg/m³ × 1 m × 0.01 m × 0.01 m.
    assert_eq!(number_before(&out, "elements"), 200.0);
    assert_eq!(number_before(&out, "particles"), 0.0);
    let mass = number_after(&out, "mass");
    let exact = 7850.0 * 1.0 * 0.01 * 0.01;
    oracle::report(
        "MASS",
        "cli::check_prints_the_built_model",
        "1e-6",
        format!("{:.1e}", (mass / exact - 1.0).abs()),
    );
    assert!(
        (mass / exact - 1.0).abs() <= 1e-6,
        "mass {mass} vs ρV {exact}"
    );
    // The stable step of the ν = 0 strip: 0.9 × its exact element bound, below h/c.
    let dt = number_after(&out, "stable step");
    let c = (200e9f64 / 7850.0).sqrt();
    assert!(dt > 0.0 && dt < 0.01 / c, "stable step {dt}");
    let bad = root().join("tests/scenes/bad/dt_safety_1_5.toml");
    let (code, _, err) = demfem(&["check", s(&bad)]);
    assert_eq!(code, 2);
    assert!(
        err.contains(s(&bad)) && err.contains("solver.dt_safety"),
        "{err}"
    );
}

/// series.csv as (header, rows).
fn series(dir: &Path) -> (Vec<String>, Vec<Vec<f64>>) {
    let csv = std::fs::read_to_string(dir.join("series.csv")).expect("series.csv");
    let mut lines = csv.lines();
    let header = lines.next().unwrap().split(',').map(String::from).collect();
    let rows = lines
        .map(|l| l.split(',').map(|v| v.parse().unwrap()).collect())
        .collect();
    (header, rows)
}

fn column(h: &[String], rows: &[Vec<f64>], name: &str) -> Vec<f64> {
    let k = h.iter().position(|c| c == name).unwrap();
    rows.iter().map(|r| r[k]).collect()
}

/// `--refine 2` on bar_wave is the scene with its cells doubled by hand (reference solution:
/// series.csv byte for byte), 4× the elements and the same model mass.
#[test]
fn refine_is_the_scene_with_doubled_cells() {
    let dir = Scratch::new("cli-refine");
    let scene = root().join("examples/scenes/verify/bar_wave.toml");
    let text = std::fs::read_to_string(&scene).unwrap();
    let doubled = text.replace("cells = [100, 1]", "cells = [200, 2]");
    assert_ne!(doubled, text);
    let by_hand = dir.join("bar_wave_x2.toml");
    std::fs::write(&by_hand, doubled).unwrap();
    let (a, b) = (dir.join("a"), dir.join("b"));
    let (code, _, err) = demfem(&["run", s(&scene), "--out", s(&a), "--quiet", "--refine", "2"]);
    assert_eq!(code, 0, "{err}");
    let (code, _, err) = demfem(&["run", s(&by_hand), "--out", s(&b), "--quiet"]);
    assert_eq!(code, 0, "{err}");
    let (ha, ra) = series(&a);
    let (hb, rb) = series(&b);
    assert_eq!(ha, hb);
    assert_eq!(column(&ha, &ra, "solver.elements")[0], 800.0);
    assert!(ra == rb, "--refine 2 differs from the hand-refined scene");
    let (code, out, _) = demfem(&["check", s(&by_hand)]);
    assert_eq!(code, 0);
    let mass = number_after(&out, "mass");
    assert!(
        (mass / (7850.0 * 1.0 * 0.01 * 0.01) - 1.0).abs() <= 1e-6,
        "mass {mass}"
    );
    let (code, _, err) = demfem(&[
        "run",
        s(&scene),
        "--out",
        s(&dir.join("c")),
        "--quiet",
        "--refine",
        "0",
    ]);
    assert_eq!(code, 2);
    assert!(
        err.contains("--refine") && err.contains("expected a factor ≥ 1, got 0"),
        "{err}"
    );
}

#[test]
fn one_thread_and_two_threads_write_the_same_bytes() {
    let dir = Scratch::new("cli-threads");
    let scene = root().join("examples/scenes/verify/lattice_wave.toml");
    let mut csv = vec![];
    for n in ["1", "2"] {
        let out = dir.join(format!("t{n}"));
        let (code, _, err) = demfem(&[
            "run",
            s(&scene),
            "--out",
            s(&out),
            "--quiet",
            "--threads",
            n,
        ]);
        assert_eq!(code, 0, "{err}");
        csv.push(std::fs::read(out.join("series.csv")).unwrap());
    }
    assert!(csv[0].len() > 1000);
    assert!(
        csv[0] == csv[1],
        "series.csv differs between --threads 1 and 2"
    );
    let (code, _, err) = demfem(&[
        "run",
        s(&scene),
        "--out",
        s(&dir.join("t0")),
        "--quiet",
        "--threads",
        "0",
    ]);
    assert_eq!(code, 2, "{err}");
    assert!(err.contains("--threads must be at least 1"), "{err}");
}

/// Issue 18.1: a fixed `solver.dt` above the stable step computed at build is refused, the
/// message naming the key and both steps; `solver.allow_unstable_dt = true` accepts it, and
/// `check` then prints the computed stable step next to the chosen one. bar_wave's stable step
/// is the strip's exact element bound, 1.14e-6 s (h = 0.01 m, c = 5048 m/s, below h/c = 1.98e-6 s),
/// so 5e-6 s is over 4× it and 5e-7 s is below it.
#[test]
fn a_fixed_step_above_the_stable_step_is_refused() {
    let dir = Scratch::new("cli-dt");
    let text =
        std::fs::read_to_string(root().join("examples/scenes/verify/bar_wave.toml")).unwrap();
    let with = |extra: &str, name: &str| {
        let t = text.replace("dt_safety = 0.9", &format!("dt_safety = 0.9\n{extra}"));
        assert_ne!(t, text);
        let p = dir.join(name);
        std::fs::write(&p, t).unwrap();
        p
    };
    let c = (200e9f64 / 7850.0).sqrt();
    let (code, out, err) = demfem(&["check", s(&with("", "auto.toml"))]);
    assert_eq!(code, 0, "{err}");
    let stable = number_after(&out, "stable step");
    assert!(stable > 0.0 && stable < 0.01 / c, "stable step {stable}");
    // Without a fixed step, the chosen one is 0.9 × the stable one (both printed at 4 digits).
    let step = number_after(&out, ", step");
    assert!((step / (0.9 * stable) - 1.0).abs() < 1e-3, "{out}");

    let big = with("dt = 5.0e-6", "big.toml");
    let (code, _, err) = demfem(&["check", s(&big)]);
    assert_eq!(code, 2, "{err}");
    assert!(err.contains(s(&big)) && err.contains("solver.dt:"), "{err}");
    assert!(
        err.contains("5e-6 s") && err.contains("allow_unstable_dt"),
        "{err}"
    );
    // The message gives the computed stable step (to the digits check prints).
    let i = err.find("the stable step ").unwrap() + "the stable step ".len();
    let quoted: f64 = err[i..].split_whitespace().next().unwrap().parse().unwrap();
    assert!((quoted / stable - 1.0).abs() < 1e-3, "{quoted} vs {stable}");
    let (code, _, err) = demfem(&["run", s(&big), "--out", s(&dir.join("o")), "--quiet"]);
    assert_eq!(code, 2, "run refuses it too: {err}");
    assert!(err.contains("solver.dt:"), "{err}");

    let study = with("dt = 5.0e-6\nallow_unstable_dt = true", "study.toml");
    let (code, out, err) = demfem(&["check", s(&study)]);
    assert_eq!(code, 0, "{err}");
    assert_eq!(number_after(&out, "stable step"), stable, "{out}");
    assert_eq!(number_after(&out, ", step"), 5e-6, "{out}");
    assert!(out.contains("× the stable step"), "{out}");

    let small = with("dt = 5.0e-7", "small.toml");
    let (code, out, err) = demfem(&["check", s(&small)]);
    assert_eq!(code, 0, "{err}");
    assert_eq!(number_after(&out, ", step"), 5e-7, "{out}");

    let alone = with("allow_unstable_dt = true", "alone.toml");
    let (code, _, err) = demfem(&["check", s(&alone)]);
    assert_eq!(code, 2);
    assert!(err.contains("solver.allow_unstable_dt"), "{err}");
}

/// Issue 18.5: `check` prints the memory estimate of the world (bytes), and a scene whose
/// estimate exceeds `--max-memory` is refused by `check` and `run` with exit code 2 and the
/// estimate, before anything of its size is allocated (no abort). The estimate of the 2236²
/// rectangle of issue 18 (10⁷ triangles, 6.9 GB measured in the issue) is refused under 2 GB in
/// a process that stays small.
#[test]
fn a_scene_over_the_memory_limit_is_refused_with_the_estimate() {
    let dir = Scratch::new("cli-memory");
    let scene = root().join("examples/scenes/verify/bar_wave.toml");
    let (code, out, err) = demfem(&["check", s(&scene)]);
    assert_eq!(code, 0, "{err}");
    let bytes = number_after(&out, "memory estimate");
    // 200 triangles, 202 nodes: more than their bare f64 state, far below a gigabyte.
    assert!(bytes > 202.0 * 5.0 * 24.0 && bytes < 1e9, "{out}");
    let (code, out, err) = demfem(&["check", s(&scene), "--json"]);
    assert_eq!(code, 0, "{err}");
    let v: serde_json::Value = serde_json::from_str(&out).expect("one JSON object");
    let json = v["memory_estimate"].as_f64().expect("memory_estimate");
    assert!((json / bytes - 1.0).abs() < 1e-3, "{json} vs {bytes}");
    let (code, _, err) = demfem(&["check", s(&scene), "--max-memory", "1000"]);
    assert_eq!(code, 2, "{err}");
    assert!(
        err.contains("(memory)")
            && err.contains("1000 bytes available (--max-memory)")
            && err.contains("200 elements"),
        "{err}"
    );
    let (code, _, err) = demfem(&[
        "run",
        s(&scene),
        "--out",
        s(&dir.join("o")),
        "--quiet",
        "--max-memory",
        "1000",
    ]);
    assert_eq!(code, 2, "{err}");
    assert!(err.contains("(memory)"), "{err}");
    assert!(!dir.join("o").join("series.csv").exists());
    let (code, _, err) = demfem(&["check", s(&scene), "--max-memory", "0"]);
    assert_eq!(code, 2, "{err}");
    assert!(err.contains("--max-memory"), "{err}");

    let text = std::fs::read_to_string(&scene)
        .unwrap()
        .replace("cells = [100, 1]", "cells = [2236, 2236]")
        .replace("size = [1.0, 0.01]", "size = [1.0, 1.0]");
    let big = dir.join("big.toml");
    std::fs::write(&big, text).unwrap();
    let (code, _, err) = demfem(&["check", s(&big), "--max-memory", "2000000000"]);
    assert_eq!(code, 2, "{err}");
    assert!(
        err.contains("(memory)") && err.contains("9999392 elements"),
        "{err}"
    );
}

/// Issue 18.6: a run stopped by a guard says so on stderr and exits with code 1 (README "The
/// command line"); a monitor farther than the body's longest element edge from every node
/// is refused (it used to attach silently to the nearest node, 70 m away in the issue).
#[test]
fn guard_stops_go_to_stderr_and_far_monitors_are_refused() {
    let dir = Scratch::new("cli-guard");
    let text =
        std::fs::read_to_string(root().join("examples/scenes/verify/bar_wave.toml")).unwrap();
    let write = |t: String, name: &str| {
        let p = dir.join(name);
        std::fs::write(&p, t).unwrap();
        p
    };
    // About 4× the stable step: the bar blows up and a guard stops it.
    let unstable = write(
        text.replace(
            "dt_safety = 0.9",
            "dt_safety = 0.9\ndt = 4.0e-6\nallow_unstable_dt = true",
        ),
        "unstable.toml",
    );
    let (code, _, err) = demfem(&["run", s(&unstable), "--out", s(&dir.join("u")), "--quiet"]);
    assert_eq!(code, 1, "{err}");
    assert!(err.contains("stopped early (exit code 1): "), "{err}");

    let far = write(
        text.replace("point = [0.5, 0.0]", "point = [0.5, 70.0]"),
        "far.toml",
    );
    let (code, _, err) = demfem(&["check", s(&far)]);
    assert_eq!(code, 2, "{err}");
    assert!(
        err.contains("monitor[0].point") && err.contains("\"bar\""),
        "{err}"
    );
    // 12 mm below the bar: nearer than its longest edge, the 14.1 mm diagonal of a 10 mm cell.
    let near = write(
        text.replace("point = [0.5, 0.0]", "point = [0.5, -0.012]"),
        "near.toml",
    );
    let (code, _, err) = demfem(&["check", s(&near)]);
    assert_eq!(code, 0, "{err}");
}
