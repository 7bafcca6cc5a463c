//! The FMU packager (`demfem package SCENE -o FILE.fmu`): one scene, one FMI 3.0
//! Co-Simulation archive.
//!
//! ```text
//! modelDescription.xml                  from the scene's variable table (fmi-schema)
//! binaries/x86_64-linux/demfem.so       the crate's cdylib
//! resources/scene.toml                  the scene, mesh paths rewritten to resources/meshes/
//! resources/meshes/…                    only the Gmsh files the scene references
//! documentation/index.html, style.css   from fmu/documentation/ (every archive)
//! documentation/licenses/index.html     the linked crates' licenses (every archive)
//! documentation/variables.html          this scene's variables
//! ```
//!
//! The `modelIdentifier` is `demfem` for every scene: the binary is the same solver whatever
//! the scene, which lives in `resources/`; the instantiation token (see [`crate::fmi::token`])
//! tells the packagings apart. Units are carried by declared types (`<Float64Type
//! name="Pressure" unit="Pa"/>`, as the Reference-FMUs do), because the FMI 3 variable types
//! of fmi-schema 0.8 have no `unit` attribute; everything is written through fmi-schema.
//!
//! The packager validates the scene (keys, values, references) but does not mesh or build it:
//! that happens in the FMU on leaving initialization mode, where a scene that cannot be built
//! is reported through the importer's logger.

use crate::error::{Error, Result};
use crate::fmi::logging::Category;
use crate::fmi::variables::{base_unit, Causality, Quantity, Table, Type, Var};
use crate::load::field::LoadField;
use crate::scene::{MeshCfg, Scene};
use fmi_schema::fmi3 as fs;
use std::io::Write;
use std::path::{Path, PathBuf};

/// The model identifier (and name of the binary in `binaries/<platform>/`).
pub const MODEL_IDENTIFIER: &str = "demfem";

/// An FMI 3.0 platform this FMU can carry a binary for.
#[derive(Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord)]
pub enum Platform {
    /// `x86_64-linux` (glibc; release binaries target glibc 2.17).
    X86_64Linux,
    /// `aarch64-linux`.
    Aarch64Linux,
    /// `x86_64-windows`.
    X86_64Windows,
    /// `x86_64-darwin`.
    X86_64Darwin,
    /// `aarch64-darwin`.
    Aarch64Darwin,
}

impl Platform {
    /// Every platform of docs/design.md's FMI layer.
    pub const ALL: [Platform; 5] = [
        Platform::X86_64Linux,
        Platform::Aarch64Linux,
        Platform::X86_64Windows,
        Platform::X86_64Darwin,
        Platform::Aarch64Darwin,
    ];

    /// The platform folder under `binaries/` (FMI 3.0 §2.5.1.1).
    pub fn folder(self) -> &'static str {
        match self {
            Platform::X86_64Linux => "x86_64-linux",
            Platform::Aarch64Linux => "aarch64-linux",
            Platform::X86_64Windows => "x86_64-windows",
            Platform::X86_64Darwin => "x86_64-darwin",
            Platform::Aarch64Darwin => "aarch64-darwin",
        }
    }

    /// The platform of a folder name.
    pub fn from_folder(name: &str) -> Option<Platform> {
        Platform::ALL.into_iter().find(|p| p.folder() == name)
    }

    /// The Rust target triple the binary is built for.
    pub fn rust_target(self) -> &'static str {
        match self {
            Platform::X86_64Linux => "x86_64-unknown-linux-gnu",
            Platform::Aarch64Linux => "aarch64-unknown-linux-gnu",
            Platform::X86_64Windows => "x86_64-pc-windows-gnu",
            Platform::X86_64Darwin => "x86_64-apple-darwin",
            Platform::Aarch64Darwin => "aarch64-apple-darwin",
        }
    }

    /// The file cargo writes for the cdylib on this platform.
    pub fn cdylib_name(self) -> &'static str {
        match self {
            Platform::X86_64Linux | Platform::Aarch64Linux => "libdemfem.so",
            Platform::X86_64Windows => "demfem.dll",
            Platform::X86_64Darwin | Platform::Aarch64Darwin => "libdemfem.dylib",
        }
    }

    /// The binary's path in the archive: `binaries/<folder>/<modelIdentifier>.<so|dll|dylib>`.
    pub fn archive_path(self) -> String {
        let ext = match self {
            Platform::X86_64Linux | Platform::Aarch64Linux => "so",
            Platform::X86_64Windows => "dll",
            Platform::X86_64Darwin | Platform::Aarch64Darwin => "dylib",
        };
        format!("binaries/{}/{MODEL_IDENTIFIER}.{ext}", self.folder())
    }
}

/// The platform this crate is built for; None on any other target (never mislabelled as one
/// of the five).
pub fn host_platform() -> Option<Platform> {
    if cfg!(all(
        target_arch = "x86_64",
        target_os = "linux",
        target_env = "gnu"
    )) {
        Some(Platform::X86_64Linux)
    } else if cfg!(all(
        target_arch = "aarch64",
        target_os = "linux",
        target_env = "gnu"
    )) {
        Some(Platform::Aarch64Linux)
    } else if cfg!(all(target_arch = "x86_64", target_os = "windows")) {
        Some(Platform::X86_64Windows)
    } else if cfg!(all(target_arch = "x86_64", target_os = "macos")) {
        Some(Platform::X86_64Darwin)
    } else if cfg!(all(target_arch = "aarch64", target_os = "macos")) {
        Some(Platform::Aarch64Darwin)
    } else {
        None
    }
}

/// The host platform, or an error naming the target when it is none of the five.
pub fn host() -> Result<Platform> {
    host_platform().ok_or_else(|| Error::Input {
        name: "platform".into(),
        message: format!(
            "this demfem is built for {}-{}, which is not one of the FMI platforms {}: package with --platforms and binaries built for those",
            std::env::consts::ARCH,
            std::env::consts::OS,
            Platform::ALL.map(|p| p.folder()).join(", ")
        ),
    })
}

/// Name of the cdylib cargo builds for the host.
pub const CDYLIB: &str = if cfg!(target_os = "windows") {
    "demfem.dll"
} else if cfg!(target_os = "macos") {
    "libdemfem.dylib"
} else {
    "libdemfem.so"
};

const INDEX_HTML: &str = include_str!("../fmu/documentation/index.html");
const STYLE_CSS: &str = include_str!("../fmu/documentation/style.css");
/// The licenses of the crates linked into the binary (generated by tools/gen_licenses.py from
/// `cargo metadata`; a test checks it is current).
const LICENSES_HTML: &str = include_str!("../fmu/documentation/licenses/index.html");

/// The scene as it goes into `resources/`: its text (mesh paths rewritten) and the mesh files
/// to copy, as (path under `resources/`, source file).
#[derive(Clone, Debug, PartialEq)]
pub struct Resources {
    /// Text of `resources/scene.toml`.
    pub scene_text: String,
    /// Mesh files: path under `resources/` and the file to copy there.
    pub meshes: Vec<(String, PathBuf)>,
}

/// Rewrites the mesh paths of `scene` (read from `text`) to `meshes/<file>` under resources.
/// A scene without mesh files keeps its text byte for byte.
pub fn resources(scene: &Scene, text: &str) -> Result<Resources> {
    let mut meshes: Vec<(String, PathBuf)> = Vec::new();
    let mut rewrites: Vec<(usize, String)> = Vec::new();
    for (i, b) in scene.bodies.iter().enumerate() {
        let MeshCfg::File { path, .. } = &b.mesh else {
            continue;
        };
        let src = scene.resolve(path);
        let src = src.canonicalize().map_err(|e| Error::io(&src, e))?;
        let dest = match meshes.iter().find(|(_, s)| *s == src) {
            Some((d, _)) => d.clone(),
            None => {
                let file = src
                    .file_name()
                    .map(|f| f.to_string_lossy().into_owned())
                    .unwrap_or_else(|| "mesh.msh".into());
                let mut dest = format!("meshes/{file}");
                if meshes.iter().any(|(d, _)| *d == dest) {
                    dest = format!("meshes/body{i}_{file}");
                }
                meshes.push((dest.clone(), src));
                dest
            }
        };
        rewrites.push((i, dest));
    }
    if rewrites.is_empty() {
        return Ok(Resources {
            scene_text: text.to_string(),
            meshes,
        });
    }
    let mut doc: toml_edit::DocumentMut = text.parse().map_err(|e: toml_edit::TomlError| {
        Error::scene(&scene.path, "(top level)", e.to_string())
    })?;
    for (i, dest) in rewrites {
        let key = format!("body[{i}].mesh.path");
        let mesh = doc
            .get_mut("body")
            .and_then(|b| b.as_array_of_tables_mut())
            .and_then(|b| b.get_mut(i))
            .and_then(|b| b.get_mut("mesh"))
            .and_then(|m| m.as_table_like_mut())
            .ok_or_else(|| {
                Error::scene(
                    &scene.path,
                    &key,
                    "cannot rewrite this mesh path for the FMU's resources",
                )
            })?;
        let old = mesh
            .get_mut("path")
            .ok_or_else(|| Error::scene(&scene.path, &key, "missing"))?;
        let decor = old.as_value().map(|v| v.decor().clone());
        let mut new = toml_edit::Value::from(dest);
        if let Some(d) = decor {
            *new.decor_mut() = d;
        }
        *old = toml_edit::Item::Value(new);
    }
    Ok(Resources {
        scene_text: doc.to_string(),
        meshes,
    })
}

fn float_var(v: &Var) -> fs::FmiFloat64 {
    let (causality, variability, initial) = match v.causality {
        Causality::Independent => (
            fs::Causality::Independent,
            fs::Variability::Continuous,
            None,
        ),
        Causality::Parameter => (
            fs::Causality::Parameter,
            fs::Variability::Fixed,
            Some(fs::Initial::Exact),
        ),
        Causality::Input => (fs::Causality::Input, fs::Variability::Continuous, None),
        Causality::Output => (
            fs::Causality::Output,
            fs::Variability::Continuous,
            Some(fs::Initial::Calculated),
        ),
    };
    let mut f = fs::FmiFloat64::new(
        v.name.clone(),
        v.vr,
        Some(v.description.clone()),
        causality,
        variability,
        v.start.map(|s| vec![s]),
        initial,
    );
    f.declared_type = v.quantity.map(|q| q.type_name().to_string());
    f.min = v.min;
    f.max = v.max;
    if v.causality == Causality::Input {
        // Inputs may be refreshed inside a step, from the intermediate-update callback.
        f.intermediate_update = Some(true);
    }
    f
}

fn uint_var(v: &Var) -> fs::FmiUInt64 {
    let (causality, variability, initial) = match v.causality {
        // Counts change only at communication points.
        Causality::Output => (
            fs::Causality::Output,
            fs::Variability::Discrete,
            fs::Initial::Calculated,
        ),
        _ => (
            fs::Causality::Parameter,
            fs::Variability::Fixed,
            fs::Initial::Exact,
        ),
    };
    let mut u = fs::FmiUInt64::new(
        v.name.clone(),
        v.vr,
        Some(v.description.clone()),
        causality,
        variability,
        v.start.map(|s| vec![s as u64]),
        Some(initial),
    );
    u.min = v.min.map(|m| m as u64);
    u.max = v.max.map(|m| m as u64);
    u
}

fn unit(name: &str, quantities: &[Quantity]) -> fs::Fmi3Unit {
    let [kg, m, s] = base_unit(name);
    let mut display: Vec<(&str, f64)> = quantities
        .iter()
        .filter(|q| q.unit() == name)
        .filter_map(|q| q.display_unit())
        .collect();
    display.dedup();
    let nz = |e: i32| (e != 0).then_some(e);
    fs::Fmi3Unit {
        name: name.to_string(),
        base_unit: Some(fs::BaseUnit {
            kg: nz(kg),
            m: nz(m),
            s: nz(s),
            ..Default::default()
        }),
        display_unit: display
            .into_iter()
            .map(|(name, factor)| fs::DisplayUnit {
                name: name.into(),
                factor: Some(factor),
                ..Default::default()
            })
            .collect(),
        annotations: None,
    }
}

/// modelDescription.xml of `scene` with instantiation token `token`, indented.
pub fn model_description(scene: &Scene, token: &str) -> Result<String> {
    let table = Table::new(scene);
    let h = &scene.scene;
    let about = Md {
        name: h.name.clone(),
        description: format!(
            "demfem adaptive DEM/FEM blast solver, scene \"{}\" ({}D, {} bodies, {} load zones, {} monitors): pressures in, damage and fragment metrics out",
            h.name,
            h.dimension,
            scene.bodies.len(),
            scene.zones.len(),
            scene.monitors.len()
        ),
        end_time: h.end_time,
        step: h.output_interval,
        intermediate: true,
    };
    write_model_description(&table, &about, token)
}

/// `author` of every modelDescription.xml.
pub const AUTHOR: &str = "the demfem developers";

/// `generationDateAndTime`: `$SOURCE_DATE_EPOCH` (reproducible builds) when set, else now, in
/// UTC as xs:dateTime (`2026-12-21T14:00:00Z`).
pub fn generation_date_and_time() -> String {
    let secs = std::env::var("SOURCE_DATE_EPOCH")
        .ok()
        .and_then(|s| s.trim().parse::<i64>().ok())
        .unwrap_or_else(|| {
            std::time::SystemTime::now()
                .duration_since(std::time::UNIX_EPOCH)
                .map_or(0, |d| d.as_secs() as i64)
        });
    let (days, rem) = (secs.div_euclid(86_400), secs.rem_euclid(86_400));
    // Civil date from days since 1970-01-01 (H. Hinnant's algorithm).
    let z = days + 719_468;
    let era = z.div_euclid(146_097);
    let doe = z - era * 146_097;
    let yoe = (doe - doe / 1460 + doe / 36_524 - doe / 146_096) / 365;
    let doy = doe - (365 * yoe + yoe / 4 - yoe / 100);
    let mp = (5 * doy + 2) / 153;
    let d = doy - (153 * mp + 2) / 5 + 1;
    let m = if mp < 10 { mp + 3 } else { mp - 9 };
    let y = yoe + era * 400 + i64::from(m <= 2);
    format!(
        "{y:04}-{m:02}-{d:02}T{:02}:{:02}:{:02}Z",
        rem / 3600,
        rem / 60 % 60,
        rem % 60
    )
}

/// What distinguishes one FMU's modelDescription.xml besides its variables.
struct Md {
    name: String,
    description: String,
    end_time: f64,
    step: f64,
    /// The FMU calls the intermediate-update callback (structure FMUs) or not (load FMUs).
    intermediate: bool,
}

fn write_model_description(table: &Table, about: &Md, token: &str) -> Result<String> {
    table.check().map_err(|message| Error::Input {
        name: "FMU variables".into(),
        message,
    })?;
    let quantities = table.quantities();
    let mut units: Vec<&str> = quantities.iter().map(|q| q.unit()).collect();
    units.sort();
    units.dedup();
    let types = quantities
        .iter()
        .map(|q| {
            fs::TypeDefinition::Float64(fs::Float64Type {
                name: q.type_name().to_string(),
                quantity: Some(q.type_name().to_string()),
                unit: Some(q.unit().to_string()),
                display_unit: q.display_unit().map(|(d, _)| d.to_string()),
                ..Default::default()
            })
        })
        .collect();
    let variables = table
        .vars
        .iter()
        .map(|v| match v.ty {
            Type::Float64 => fs::Variable::Float64(float_var(v)),
            Type::UInt64 => fs::Variable::UInt64(uint_var(v)),
        })
        .collect();
    let outputs: Vec<&Var> = table
        .vars
        .iter()
        .filter(|v| v.causality == Causality::Output)
        .collect();
    let mut unknowns: Vec<fs::VariableDependency> = outputs
        .iter()
        .map(|v| {
            // Outputs are functions of the state only (no direct feedthrough of the inputs).
            fs::VariableDependency::Output(fs::Fmi3Unknown {
                value_reference: v.vr,
                dependencies: Some(fmi_schema::utils::AttrList(vec![])),
                ..Default::default()
            })
        })
        .collect();
    unknowns.extend(outputs.iter().map(|v| {
        fs::VariableDependency::InitialUnknown(fs::Fmi3Unknown {
            value_reference: v.vr,
            ..Default::default()
        })
    }));
    let version = env!("CARGO_PKG_VERSION");
    let md = fs::Fmi3ModelDescription {
        fmi_version: "3.0".into(),
        model_name: about.name.clone(),
        instantiation_token: token.to_string(),
        description: Some(about.description.clone()),
        version: Some(version.into()),
        license: Some("MIT".into()),
        author: Some(AUTHOR.into()),
        generation_tool: Some(format!("demfem {version}")),
        generation_date_and_time: Some(generation_date_and_time()),
        variable_naming_convention: Some("structured".into()),
        co_simulation: Some(fs::Fmi3CoSimulation {
            model_identifier: MODEL_IDENTIFIER.into(),
            needs_execution_tool: Some(false),
            can_be_instantiated_only_once_per_process: Some(false),
            can_get_and_set_fmu_state: Some(true),
            can_serialize_fmu_state: Some(true),
            provides_directional_derivatives: Some(false),
            provides_adjoint_derivatives: Some(false),
            provides_per_element_dependencies: Some(false),
            can_handle_variable_communication_step_size: Some(true),
            max_output_derivative_order: Some(0),
            provides_intermediate_update: Some(about.intermediate),
            // It returns early exactly when the importer asks from intermediate update.
            might_return_early_from_do_step: Some(about.intermediate),
            can_return_early_after_intermediate_update: Some(about.intermediate),
            has_event_mode: Some(false),
            provides_evaluate_discrete_states: Some(false),
            ..Default::default()
        }),
        unit_definitions: Some(fs::UnitDefinitions {
            units: units.into_iter().map(|u| unit(u, &quantities)).collect(),
        }),
        type_definitions: Some(fs::TypeDefinitions {
            type_definitions: types,
        }),
        log_categories: Some(fs::LogCategories {
            categories: Category::ALL
                .iter()
                .map(|c| fs::Category {
                    annotations: None,
                    name: c.name().into(),
                    description: Some(c.description().into()),
                })
                .collect(),
        }),
        default_experiment: Some(fs::DefaultExperiment {
            start_time: Some(0.0),
            stop_time: Some(about.end_time),
            step_size: Some(about.step),
            ..Default::default()
        }),
        model_variables: fs::ModelVariables { variables },
        model_structure: fs::ModelStructure { unknowns },
        ..Default::default()
    };
    let xml = fmi_schema::serialize(&md, false).map_err(|e| Error::Input {
        name: "modelDescription.xml".into(),
        message: e.to_string(),
    })?;
    Ok(indent(&xml))
}

/// Indents compact XML (as fmi-schema writes it) two spaces per level; an element holding
/// only text stays on one line.
pub fn indent(xml: &str) -> String {
    let mut out = String::with_capacity(xml.len() + xml.len() / 4);
    let mut depth: usize = 0;
    let mut after_open = false;
    let bytes = xml.as_bytes();
    let mut i = 0;
    while i < bytes.len() {
        let start = i;
        if bytes[i] != b'<' {
            while i < bytes.len() && bytes[i] != b'<' {
                i += 1;
            }
            let text = xml[start..i].trim();
            if !text.is_empty() {
                out.pop();
                out.push_str(text);
                out.push('\n');
            }
            continue;
        }
        let mut quote = None;
        while i < bytes.len() {
            let c = bytes[i];
            match quote {
                Some(q) if c == q => quote = None,
                Some(_) => {}
                None if c == b'"' || c == b'\'' => quote = Some(c),
                None if c == b'>' => break,
                None => {}
            }
            i += 1;
        }
        i = (i + 1).min(bytes.len());
        let tag = &xml[start..i];
        if tag.starts_with("</") {
            depth = depth.saturating_sub(1);
            if after_open {
                out.pop();
            } else {
                out.push_str(&"  ".repeat(depth));
            }
            after_open = false;
        } else {
            out.push_str(&"  ".repeat(depth));
            after_open = !(tag.ends_with("/>") || tag.starts_with("<?") || tag.starts_with("<!"));
            if after_open {
                depth += 1;
            }
        }
        out.push_str(tag);
        out.push('\n');
    }
    out
}

/// `documentation/variables.html`: this scene's variables.
fn variables_html(scene: &Scene, table: &Table) -> String {
    let esc = |s: &str| {
        s.replace('&', "&amp;")
            .replace('<', "&lt;")
            .replace('>', "&gt;")
    };
    let mut rows = String::new();
    for v in &table.vars {
        let unit = v.quantity.map_or("", Quantity::unit);
        let start = v.start.map_or(String::new(), |s| s.to_string());
        rows.push_str(&format!(
            "<tr><td>{}</td><td><code>{}</code></td><td>{:?}</td><td>{:?}</td><td>{}</td><td>{}</td><td>{}</td></tr>\n",
            v.vr,
            esc(&v.name),
            v.causality,
            v.ty,
            unit,
            start,
            esc(&v.description)
        ));
    }
    format!(
        "<!DOCTYPE html>\n<html lang=\"en\">\n<head><meta charset=\"utf-8\"><title>{name}: variables</title>\
<link rel=\"stylesheet\" href=\"style.css\"></head>\n<body>\n<h1>Scene <code>{name}</code>: variables</h1>\n\
<p>Dimension {dim}; default experiment 0 to {end} s, output interval {dt} s. <a href=\"index.html\">About this FMU</a>.</p>\n\
<table>\n<tr><th>VR</th><th>name</th><th>causality</th><th>type</th><th>unit</th><th>start</th><th>description</th></tr>\n{rows}</table>\n</body>\n</html>\n",
        name = esc(&scene.scene.name),
        dim = scene.scene.dimension,
        end = scene.scene.end_time,
        dt = scene.scene.output_interval,
    )
}

/// Where the FMU binary is: `$DEMFEM_CDYLIB`, else the newest `libdemfem.so` next to the
/// running executable, in its `deps/` or one folder up (`target/release/demfem` →
/// `target/release/libdemfem.so`; test executables live in `target/release/deps/`). The newest
/// wins because `cargo test` refreshes `deps/libdemfem.so` and the `demfem` binary but not the
/// copy in `target/release/`, which would ship a solver older than the one that packages it.
pub fn find_cdylib() -> Result<PathBuf> {
    if let Some(p) = std::env::var_os("DEMFEM_CDYLIB") {
        let p = PathBuf::from(p);
        return if p.is_file() {
            Ok(p)
        } else {
            Err(Error::Input {
                name: "DEMFEM_CDYLIB".into(),
                message: format!("{} is not a file", p.display()),
            })
        };
    }
    let exe = std::env::current_exe().map_err(|e| Error::io("current executable", e))?;
    let dir = exe.parent().unwrap_or(Path::new("."));
    let candidates = [
        dir.join(CDYLIB),
        dir.join("deps").join(CDYLIB),
        dir.join("..").join(CDYLIB),
    ];
    candidates
        .iter()
        .filter_map(|p| Some((std::fs::metadata(p).ok().filter(|m| m.is_file())?.modified().ok()?, p)))
        .max_by_key(|(t, _)| *t)
        .map(|(_, p)| p.clone())
        .ok_or_else(|| Error::Input {
            name: "FMU binary".into(),
            message: format!(
                "{CDYLIB} not found next to {} (looked at {}): build it with `cargo build --release`, or set DEMFEM_CDYLIB",
                exe.display(),
                candidates.iter().map(|p| p.display().to_string()).collect::<Vec<_>>().join(", ")
            ),
        })
}

/// The cdylib built for `platform`: `$DEMFEM_CDYLIB_<FOLDER>` (e.g.
/// `DEMFEM_CDYLIB_X86_64_WINDOWS`), else `target/<triple>/release/<lib>` next to the target
/// folder of the running executable (where `cargo build --target <triple>` and
/// `cargo zigbuild --target x86_64-unknown-linux-gnu.2.17` put it), else for the host
/// platform [`find_cdylib`].
pub fn find_cdylib_for(platform: Platform) -> Result<PathBuf> {
    let var = format!(
        "DEMFEM_CDYLIB_{}",
        platform.folder().replace('-', "_").to_uppercase()
    );
    if let Some(p) = std::env::var_os(&var) {
        let p = PathBuf::from(p);
        return if p.is_file() {
            Ok(p)
        } else {
            Err(Error::Input {
                name: var,
                message: format!("{} is not a file", p.display()),
            })
        };
    }
    let exe = std::env::current_exe().map_err(|e| Error::io("current executable", e))?;
    // target/release/demfem or target/release/deps/<test> → target/
    let target = exe
        .ancestors()
        .find(|a| a.file_name().is_some_and(|n| n == "release"))
        .and_then(Path::parent)
        .map(Path::to_path_buf);
    if let Some(t) = &target {
        let p = t
            .join(platform.rust_target())
            .join("release")
            .join(platform.cdylib_name());
        if p.is_file() {
            return Ok(p);
        }
    }
    if host_platform() == Some(platform) {
        return find_cdylib();
    }
    Err(Error::Input {
        name: format!("{} binary", platform.folder()),
        message: format!(
            "no {} under {}/{}/release/ and {var} is not set: build it with `cargo build --release --lib --target {}`",
            platform.cdylib_name(),
            target.map_or("target".into(), |t| t.display().to_string()),
            platform.rust_target(),
            platform.rust_target()
        ),
    })
}

/// Parses `--platforms x86_64-linux,aarch64-linux,…` (`all` for the five).
pub fn parse_platforms(list: &str) -> Result<Vec<Platform>> {
    if list.trim() == "all" {
        return Ok(Platform::ALL.to_vec());
    }
    list.split(',')
        .map(|s| {
            Platform::from_folder(s.trim()).ok_or_else(|| Error::Input {
                name: "--platforms".into(),
                message: format!(
                    "unknown platform {s:?}; expected some of {} or all",
                    Platform::ALL.map(|p| p.folder()).join(", ")
                ),
            })
        })
        .collect()
}

/// What [`package`] wrote.
#[derive(Clone, Debug)]
pub struct Packaged {
    /// The archive.
    pub path: PathBuf,
    /// Its instantiation token.
    pub token: String,
    /// Its modelDescription.xml.
    pub model_description: String,
    /// Number of variables.
    pub variables: usize,
    /// Files in the archive.
    pub files: Vec<String>,
}

/// Packages the scene file `scene_path` as the FMU `out` with the cdylib `cdylib`.
pub fn package(scene_path: &Path, out: &Path, cdylib: &Path) -> Result<Packaged> {
    package_for(scene_path, out, &[(host()?, cdylib.to_path_buf())])
}

/// Packages the scene file `scene_path` as the FMU `out` with one binary per platform.
pub fn package_for(
    scene_path: &Path,
    out: &Path,
    binaries: &[(Platform, PathBuf)],
) -> Result<Packaged> {
    let text = std::fs::read_to_string(scene_path).map_err(|e| Error::io(scene_path, e))?;
    let scene = Scene::parse(&text, scene_path)?;
    let res = resources(&scene, &text)?;
    let token = crate::fmi::token::token(&res.scene_text);
    let xml = model_description(&scene, &token)?;
    let table = Table::new(&scene);
    let mut files = archive_head(&xml, binaries)?;
    files.push((
        "resources/scene.toml".into(),
        res.scene_text.clone().into_bytes(),
        0o644,
    ));
    for (dest, src) in &res.meshes {
        files.push((
            format!("resources/{dest}"),
            std::fs::read(src).map_err(|e| Error::io(src, e))?,
            0o644,
        ));
    }
    files.extend(documentation());
    files.push((
        "documentation/variables.html".into(),
        variables_html(&scene, &table).into_bytes(),
        0o644,
    ));
    finish(out, files, token, xml, table.vars.len())
}

/// Writes the archive and describes it.
fn finish(
    out: &Path,
    files: Vec<(String, Vec<u8>, u32)>,
    token: String,
    model_description: String,
    variables: usize,
) -> Result<Packaged> {
    write_zip(out, &files)?;
    Ok(Packaged {
        path: out.to_path_buf(),
        token,
        model_description,
        variables,
        files: files.into_iter().map(|f| f.0).collect(),
    })
}

/// Writes the archive `out` (fixed timestamps: the same inputs give the same archive).
fn write_zip(out: &Path, files: &[(String, Vec<u8>, u32)]) -> Result<()> {
    if let Some(dir) = out.parent().filter(|d| !d.as_os_str().is_empty()) {
        std::fs::create_dir_all(dir).map_err(|e| Error::io(dir, e))?;
    }
    let zip_err = |e: zip::result::ZipError| Error::io(out, std::io::Error::other(e));
    let file = std::fs::File::create(out).map_err(|e| Error::io(out, e))?;
    let mut zip = zip::ZipWriter::new(std::io::BufWriter::new(file));
    for (name, bytes, mode) in files {
        // Fixed timestamps: the same inputs give the same archive.
        let opts = zip::write::SimpleFileOptions::default()
            .compression_method(zip::CompressionMethod::Deflated)
            .last_modified_time(zip::DateTime::default())
            .unix_permissions(*mode);
        zip.start_file(name.as_str(), opts).map_err(zip_err)?;
        zip.write_all(bytes).map_err(|e| Error::io(out, e))?;
    }
    zip.finish()
        .map_err(zip_err)?
        .flush()
        .map_err(|e| Error::io(out, e))?;
    Ok(())
}

/// modelDescription.xml of the load FMU of `field` with instantiation token `token`.
pub fn load_model_description(field: &LoadField, token: &str) -> Result<String> {
    let table = Table::for_load(field);
    let about = Md {
        name: format!("{}_load", field.scene),
        description: format!(
            "demfem load model for scene \"{}\": {}; outputs load.<zone>.pressure for {} zones, functions of time",
            field.scene,
            field.source,
            field.zones.len()
        ),
        end_time: field.end_time,
        step: field.output_interval,
        intermediate: false,
    };
    write_model_description(&table, &about, token)
}

/// Packages the load field `field` as the load FMU `out` with the cdylib `cdylib`: the same
/// binary as a structure FMU, `resources/load.toml` instead of `resources/scene.toml`.
pub fn package_load(field: &LoadField, out: &Path, cdylib: &Path) -> Result<Packaged> {
    let text = field.to_toml().map_err(|message| Error::Input {
        name: "load field".into(),
        message,
    })?;
    let token = crate::fmi::token::token(&text);
    let xml = load_model_description(field, &token)?;
    let table = Table::for_load(field);
    let mut files = archive_head(&xml, &[(host()?, cdylib.to_path_buf())])?;
    files.push(("resources/load.toml".into(), text.into_bytes(), 0o644));
    files.extend(documentation());
    finish(out, files, token, xml, table.vars.len())
}

/// The documentation every FMU archive carries (archive path, bytes, Unix mode).
fn documentation() -> Vec<(String, Vec<u8>, u32)> {
    [
        ("documentation/index.html", INDEX_HTML),
        ("documentation/style.css", STYLE_CSS),
        ("documentation/licenses/index.html", LICENSES_HTML),
    ]
    .into_iter()
    .map(|(p, s)| (p.to_string(), s.as_bytes().to_vec(), 0o644))
    .collect()
}

/// The first entries of every FMU archive: modelDescription.xml and the platform binary
/// (archive path, bytes, Unix mode).
fn archive_head(
    xml: &str,
    binaries: &[(Platform, PathBuf)],
) -> Result<Vec<(String, Vec<u8>, u32)>> {
    if binaries.is_empty() {
        return Err(Error::Input {
            name: "FMU binaries".into(),
            message: "no platform binary given".into(),
        });
    }
    let mut files = vec![(
        "modelDescription.xml".into(),
        xml.as_bytes().to_vec(),
        0o644,
    )];
    let mut seen = Vec::new();
    for (p, path) in binaries {
        if seen.contains(p) {
            return Err(Error::Input {
                name: "FMU binaries".into(),
                message: format!("two binaries for {}", p.folder()),
            });
        }
        seen.push(*p);
        let bytes = std::fs::read(path).map_err(|e| Error::io(path, e))?;
        files.push((p.archive_path(), bytes, 0o755));
    }
    Ok(files)
}
