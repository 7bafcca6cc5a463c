//! Oracles: none physical (scene contract: good files build, bad files name file and key).
//!
//! Scene-file fixtures (docs/design.md, public contract item 1).
//!
//! - `tests/scenes/good/*.toml`: every file must load, validate and build; the world must hold
//!   exactly the scene's zones and monitors (same names, same order) and its first output row
//!   must be free of NaN and infinities; each is tiny (at most `MAX_ENTITIES` elements plus
//!   particles — a size bound, not a wall-clock one, so a busy machine cannot fail it).
//! - `tests/scenes/bad/*.toml`: one fault each. The first line of every file is
//!   `# expect: <substring>` (more `# expect:` lines may follow it); loading or building the file
//!   must fail with an error whose message contains the scene file's path and every such
//!   substring (so the message names the file, the key and what was expected).
//!
//! Files are visited in sorted order; every message is printed (`--nocapture` shows them) and a
//! failure lists every file that did not behave, not just the first.

use demfem::scene::{build::build, Scene};
use std::panic::{catch_unwind, AssertUnwindSafe};
use std::path::{Path, PathBuf};
use std::time::Instant;

/// Fewest fixtures of each kind, so that deleting files cannot make the test vacuous.
const MIN_GOOD: usize = 8;
const MIN_BAD: usize = 30;
/// Good scenes are meant to be tiny: elements + particles of each built world at most this.
/// (Was a 1 s build-time bound, which flakes on a loaded machine; the size decides the same.)
const MAX_ENTITIES: usize = 20_000;

fn scenes_dir(kind: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("tests")
        .join("scenes")
        .join(kind)
}

/// The `.toml` files of `tests/scenes/<kind>/`, sorted by name.
fn scene_files(kind: &str) -> Vec<PathBuf> {
    let dir = scenes_dir(kind);
    let mut files: Vec<PathBuf> = std::fs::read_dir(&dir)
        .unwrap_or_else(|e| panic!("cannot list {}: {e}", dir.display()))
        .map(|entry| {
            entry
                .unwrap_or_else(|e| panic!("cannot list {}: {e}", dir.display()))
                .path()
        })
        .filter(|p| p.extension().is_some_and(|x| x == "toml"))
        .collect();
    files.sort();
    files
}

/// Text of a panic payload.
fn panic_text(payload: &(dyn std::any::Any + Send)) -> String {
    payload
        .downcast_ref::<&str>()
        .map(|s| s.to_string())
        .or_else(|| payload.downcast_ref::<String>().cloned())
        .unwrap_or_else(|| "unknown panic".into())
}

/// Loads and builds one good scene; `Err` says what went wrong.
fn check_good(path: &Path) -> Result<String, String> {
    let start = Instant::now();
    let scene = Scene::load(path).map_err(|e| format!("load failed: {e}"))?;
    let (world, _built) = build(&scene).map_err(|e| format!("build failed: {e}"))?;
    let elapsed = start.elapsed();
    let size = world.elements() + world.particles();
    if size > MAX_ENTITIES {
        return Err(format!(
            "{size} elements + particles: keep the good scenes tiny (≤ {MAX_ENTITIES})"
        ));
    }

    let zones: Vec<&str> = world.zones.iter().map(|z| z.name.as_str()).collect();
    let want_zones: Vec<&str> = scene.zones.iter().map(|z| z.name.as_str()).collect();
    if zones != want_zones {
        return Err(format!("world zones {zones:?}, scene zones {want_zones:?}"));
    }
    let monitors: Vec<&str> = world.monitors.iter().map(|m| m.name.as_str()).collect();
    let want_monitors: Vec<&str> = scene.monitors.iter().map(|m| m.name.as_str()).collect();
    if monitors != want_monitors {
        return Err(format!(
            "world monitors {monitors:?}, scene monitors {want_monitors:?}"
        ));
    }
    let outputs = world.outputs();
    let bad: Vec<String> = outputs
        .iter()
        .filter(|(_, v)| !v.is_finite())
        .map(|(n, v)| format!("{n} = {v}"))
        .collect();
    if !bad.is_empty() {
        return Err(format!("non-finite outputs: {}", bad.join(", ")));
    }
    let expected_monitor_outputs = scene.monitors.len() * scene.scene.dimension;
    let monitor_outputs = outputs
        .iter()
        .filter(|(n, _)| n.starts_with("monitor."))
        .count();
    if monitor_outputs != expected_monitor_outputs {
        return Err(format!(
            "{monitor_outputs} monitor outputs, expected {expected_monitor_outputs} ({} monitors in {}D)",
            scene.monitors.len(),
            scene.scene.dimension
        ));
    }
    Ok(format!(
        "{} zones, {} monitors, {} elements, {} particles, built in {:.1} ms",
        world.zones.len(),
        world.monitors.len(),
        world.elements(),
        world.particles(),
        elapsed.as_secs_f64() * 1e3
    ))
}

/// The substrings a bad scene's message must contain: the `# expect: <substring>` first line,
/// plus any `# expect:` lines that directly follow it (for messages that span several lines,
/// such as TOML syntax errors, whose key and explanation are on different lines).
fn expected_substrings(path: &Path) -> Result<Vec<String>, String> {
    let text = std::fs::read_to_string(path).map_err(|e| format!("cannot read: {e}"))?;
    let first = text.lines().next().unwrap_or_default();
    if !first.starts_with("# expect:") {
        return Err(format!(
            "first line is not `# expect: <substring>`: {first:?}"
        ));
    }
    let want: Vec<String> = text
        .lines()
        .map_while(|l| l.strip_prefix("# expect:"))
        .map(|w| w.trim().to_string())
        .collect();
    if want.iter().any(String::is_empty) {
        return Err("an `# expect:` substring is empty".into());
    }
    Ok(want)
}

/// Loads (and, if that succeeds, builds) one bad scene; `Ok` holds the error message when it
/// failed as expected.
fn check_bad(path: &Path) -> Result<String, String> {
    let want = expected_substrings(path)?;
    let message = match Scene::load(path) {
        Err(e) => e.to_string(),
        Ok(scene) => match build(&scene) {
            Err(e) => e.to_string(),
            Ok(_) => {
                return Err(format!(
                    "loaded and built without error (expected an error containing {want:?})"
                ))
            }
        },
    };
    let file = path.display().to_string();
    let mut missing = Vec::new();
    if !message.contains(&file) {
        missing.push(format!("the file's path {file:?}"));
    }
    missing.extend(
        want.iter()
            .filter(|w| !message.contains(w.as_str()))
            .map(|w| format!("{w:?}")),
    );
    if missing.is_empty() {
        Ok(message)
    } else {
        Err(format!(
            "message lacks {}: {message}",
            missing.join(" and ")
        ))
    }
}

/// Runs `check` on every file of `kind`, catching panics; prints one report (in one piece, so
/// the two tests' reports do not interleave) and returns the number of files and the failures.
fn run_all(kind: &str, check: fn(&Path) -> Result<String, String>) -> (usize, Vec<String>) {
    let files = scene_files(kind);
    let mut failures = Vec::new();
    let mut report = String::new();
    for path in &files {
        let name = path.file_name().unwrap().to_string_lossy().into_owned();
        let outcome = catch_unwind(AssertUnwindSafe(|| check(path)))
            .unwrap_or_else(|p| Err(format!("panicked: {}", panic_text(&*p))));
        match outcome {
            Ok(summary) => {
                let summary = summary.replace('\n', "\n        ");
                report.push_str(&format!("{kind}/{name}\n    ok: {summary}\n"));
            }
            Err(why) => {
                let shown = why.replace('\n', "\n        ");
                report.push_str(&format!("{kind}/{name}\n    FAILED: {shown}\n"));
                failures.push(format!("{kind}/{name}: {why}"));
            }
        }
    }
    println!("{report}");
    (files.len(), failures)
}

#[test]
fn good_scenes_load_and_build() {
    let (n, failures) = run_all("good", check_good);
    assert!(
        n >= MIN_GOOD,
        "only {n} good scenes in {}, expected at least {MIN_GOOD}",
        scenes_dir("good").display()
    );
    assert!(
        failures.is_empty(),
        "{} of {n} good scenes failed:\n{}",
        failures.len(),
        failures.join("\n")
    );
}

#[test]
fn bad_scenes_fail_with_clear_messages() {
    let (n, failures) = run_all("bad", check_bad);
    assert!(
        n >= MIN_BAD,
        "only {n} bad scenes in {}, expected at least {MIN_BAD}",
        scenes_dir("bad").display()
    );
    assert!(
        failures.is_empty(),
        "{} of {n} bad scenes did not fail as expected:\n{}",
        failures.len(),
        failures.join("\n")
    );
}
