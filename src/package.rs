//! The FMU packager (`demfem package SCENE -o FILE.fmu`): one scene, one FMI 3.0
//! Co-Simulation archive.
//!
//! ```text
//! modelDescription.xml                  from the scene's variable table (fmi-schema)
//! binaries/x86_64-linux/demfem.so       the crate's cdylib
//! resources/scene.toml                  the scene, mesh paths rewritten to resources/meshes/
//! resources/meshes/…                    only the Gmsh files the scene references
//! documentation/index.html, style.css   from fmu/documentation/ (every archive)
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

/// Name of the cdylib cargo builds.
pub const CDYLIB: &str = "libdemfem.so";

/// Platform folder of the FMI 3.0 archive for the platform this crate is built for.
pub fn platform() -> &'static str {
    if cfg!(all(target_arch = "x86_64", target_os = "linux")) {
        "x86_64-linux"
    } else if cfg!(all(target_arch = "aarch64", target_os = "linux")) {
        "aarch64-linux"
    } else if cfg!(all(target_arch = "x86_64", target_os = "macos")) {
        "x86_64-darwin"
    } else if cfg!(all(target_arch = "aarch64", target_os = "macos")) {
        "aarch64-darwin"
    } else {
        "x86_64-windows"
    }
}

/// Extension of shared libraries on this platform.
fn library_extension() -> &'static str {
    if cfg!(target_os = "macos") {
        "dylib"
    } else if cfg!(target_os = "windows") {
        "dll"
    } else {
        "so"
    }
}

const INDEX_HTML: &str = include_str!("../fmu/documentation/index.html");
const STYLE_CSS: &str = include_str!("../fmu/documentation/style.css");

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
        let MeshCfg::File { path } = &b.mesh else {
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
    if v.array {
        f.dimensions = vec![fs::Dimension::Fixed(v.len as u64)];
    }
    if v.causality == Causality::Input {
        // Inputs may be refreshed inside a step, from the intermediate-update callback.
        f.intermediate_update = Some(true);
    }
    f
}

fn uint_var(v: &Var) -> fs::FmiUInt64 {
    let mut u = fs::FmiUInt64::new(
        v.name.clone(),
        v.vr,
        Some(v.description.clone()),
        fs::Causality::Parameter,
        fs::Variability::Fixed,
        v.start.map(|s| vec![s as u64]),
        Some(fs::Initial::Exact),
    );
    u.min = v.min.map(|m| m as u64);
    u.max = v.max.map(|m| m as u64);
    u
}

fn unit(name: &str) -> fs::Fmi3Unit {
    let [kg, m, s] = base_unit(name);
    let nz = |e: i32| (e != 0).then_some(e);
    fs::Fmi3Unit {
        name: name.to_string(),
        base_unit: Some(fs::BaseUnit {
            kg: nz(kg),
            m: nz(m),
            s: nz(s),
            ..Default::default()
        }),
        display_unit: vec![],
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
        generation_tool: Some(format!("demfem {version}")),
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
            might_return_early_from_do_step: Some(false),
            can_return_early_after_intermediate_update: Some(about.intermediate),
            has_event_mode: Some(false),
            provides_evaluate_discrete_states: Some(false),
            ..Default::default()
        }),
        unit_definitions: Some(fs::UnitDefinitions {
            units: units.into_iter().map(unit).collect(),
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
        let dims = if v.array {
            format!("[{}]", v.len)
        } else {
            String::new()
        };
        rows.push_str(&format!(
            "<tr><td>{}</td><td><code>{}{}</code></td><td>{:?}</td><td>{:?}</td><td>{}</td><td>{}</td><td>{}</td></tr>\n",
            v.vr,
            esc(&v.name),
            dims,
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
    let text = std::fs::read_to_string(scene_path).map_err(|e| Error::io(scene_path, e))?;
    let scene = Scene::parse(&text, scene_path)?;
    let res = resources(&scene, &text)?;
    let token = crate::fmi::token::token(&res.scene_text);
    let xml = model_description(&scene, &token)?;
    let table = Table::new(&scene);
    let binary = std::fs::read(cdylib).map_err(|e| Error::io(cdylib, e))?;
    let mut files = archive_head(&xml, binary);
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
    files.push((
        "documentation/index.html".into(),
        INDEX_HTML.as_bytes().to_vec(),
        0o644,
    ));
    files.push((
        "documentation/style.css".into(),
        STYLE_CSS.as_bytes().to_vec(),
        0o644,
    ));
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
    let binary = std::fs::read(cdylib).map_err(|e| Error::io(cdylib, e))?;
    let mut files = archive_head(&xml, binary);
    files.extend([
        ("resources/load.toml".into(), text.into_bytes(), 0o644),
        (
            "documentation/index.html".into(),
            INDEX_HTML.as_bytes().to_vec(),
            0o644,
        ),
        (
            "documentation/style.css".into(),
            STYLE_CSS.as_bytes().to_vec(),
            0o644,
        ),
    ]);
    finish(out, files, token, xml, table.vars.len())
}

/// The first entries of every FMU archive: modelDescription.xml and the platform binary
/// (archive path, bytes, Unix mode).
fn archive_head(xml: &str, binary: Vec<u8>) -> Vec<(String, Vec<u8>, u32)> {
    vec![
        (
            "modelDescription.xml".into(),
            xml.as_bytes().to_vec(),
            0o644,
        ),
        (
            format!(
                "binaries/{}/{MODEL_IDENTIFIER}.{}",
                platform(),
                library_extension()
            ),
            binary,
            0o755,
        ),
    ]
}
