//! Scene files: TOML parsing, validation and, for what validates, building the world (meshes,
//! packings, bonds, zones, supports, monitors, the first force evaluation). Any input must give
//! a scene or an error message: no panic, no hang, no unbounded allocation. The size limits are
//! lowered so that every accepted input builds in milliseconds; an input above them takes the
//! same error path as a 10¹²-cell scene does under the default limits.
#![no_main]

use libfuzzer_sys::fuzz_target;
use std::path::Path;

fuzz_target!(|data: &[u8]| {
    demfem::scene::set_size_limits(20_000, 20_000);
    let Ok(text) = std::str::from_utf8(data) else {
        return;
    };
    // Relative mesh paths resolve against the fuzz folder (cargo fuzz runs there).
    if let Ok(scene) = demfem::scene::Scene::parse(text, Path::new("fuzz-input.toml")) {
        let _ = demfem::scene::build::build(&scene);
    }
});
