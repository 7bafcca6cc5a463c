//! Oracles: FMI 3.0 contract (status, modes, states bit-exact), FEM-TR through solver.switchRatio and material strengths, §5.2 fragment definition through fragments.minParticles.
//!
//! The FMU: the C API driven as an importer would drive it (through the `fmi3*` functions the
//! cdylib exports, linked here from the rlib), the safe instance, the packager, and the kept
//! modelDescription.xml files of the example scenes.
//!
//! `DEMFEM_BLESS=1 cargo test --release --test fmu` rewrites `modelDescription/<scene>.xml`
//! from the packager; without it a difference fails.
//!
//! Calling a C API takes `unsafe`: the calls are gathered in the small [`Fmu`] importer below,
//! each with the standard's contract as its safety argument.

use demfem::fmi::api::*;
use demfem::fmi::instance::{Instance, Setup};
use demfem::fmi::logging::Logger;
use demfem::fmi::mode::Mode;
use demfem::fmi::sys::*;
use demfem::fmi::token::token;
use demfem::fmi::variables::{
    Causality, Table, Type, Var, VR_DT_SAFETY, VR_INPUTS, VR_MIN_PARTICLES, VR_MONITORS,
    VR_OUTPUTS, VR_SWITCH_RATIO, VR_TIME, VR_TRIGGER,
};
use demfem::scene::Scene;
#[path = "common/scratch.rs"]
mod scratch;
use scratch::Scratch;
use std::ffi::{c_void, CStr, CString};
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicU64, AtomicUsize, Ordering};
use std::sync::Mutex;

const OK: fmi3Status = fmi3Status_fmi3OK;
const DISCARD: fmi3Status = fmi3Status_fmi3Discard;
const ERROR: fmi3Status = fmi3Status_fmi3Error;

/// VR of `solver.substeps`.
const VR_SUBSTEPS: u32 = VR_OUTPUTS + 13;

fn root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
}

fn scenes_under(dir: &Path, out: &mut Vec<PathBuf>) {
    for e in std::fs::read_dir(dir).unwrap_or_else(|e| panic!("{}: {e}", dir.display())) {
        let p = e.expect("entry").path();
        if p.is_dir() {
            scenes_under(&p, out);
        } else if p.extension().is_some_and(|e| e == "toml") {
            out.push(p);
        }
    }
}

/// Every example scene (examples/scenes/**.toml): each has its modelDescription/<stem>.xml.
fn example_scenes() -> Vec<PathBuf> {
    let mut v = Vec::new();
    scenes_under(&root().join("examples/scenes"), &mut v);
    v.sort();
    v
}

/// The small verification scenes, cheap enough to build in every test run.
fn verification_scenes() -> Vec<PathBuf> {
    let mut v = Vec::new();
    scenes_under(&root().join("examples/scenes/verify"), &mut v);
    v.sort();
    v
}

fn scratch(name: &str) -> Scratch {
    Scratch::new(&format!("fmu-{name}"))
}

/// A resources folder in a self-deleting scratch folder; derefs to the resources path.
struct Resources {
    path: PathBuf,
    _dir: Scratch,
}

impl std::ops::Deref for Resources {
    type Target = Path;
    fn deref(&self) -> &Path {
        &self.path
    }
}

/// A resources folder holding `text` as its scene; returns (folder, token).
fn resources_with(name: &str, text: &str) -> (Resources, String) {
    let dir = scratch(name);
    let path = dir.join("resources");
    std::fs::create_dir_all(&path).expect("resources");
    std::fs::write(path.join("scene.toml"), text).expect("scene");
    (Resources { path, _dir: dir }, token(text))
}

fn example(name: &str) -> String {
    std::fs::read_to_string(root().join(format!("examples/scenes/verify/{name}.toml")))
        .expect("scene")
}

/// What the callbacks see: log lines, intermediate-update calls, and what to do in them.
#[derive(Default)]
struct Env {
    log: Mutex<Vec<(fmi3Status, String, String)>>,
    calls: AtomicU64,
    times: Mutex<Vec<f64>>,
    instance: AtomicUsize,
    /// Pressure to set on load zone 0 inside the callback.
    pressure: Mutex<Option<f64>>,
    /// Status of those sets.
    set_status: Mutex<Vec<fmi3Status>>,
    /// Request an early return at this (1-based) call.
    early_at: Mutex<Option<u64>>,
    /// Call fmi3GetFloat64 (illegal there) at this call.
    illegal_at: Mutex<Option<u64>>,
}

unsafe extern "C" fn log_cb(
    env: fmi3InstanceEnvironment,
    status: fmi3Status,
    category: fmi3String,
    message: fmi3String,
) {
    // SAFETY: env is the Env this test passed at instantiation (alive until after
    // fmi3FreeInstance); the FMU passes NUL-terminated strings.
    let (env, cat, msg) = unsafe {
        (
            &*(env as *const Env),
            CStr::from_ptr(category).to_string_lossy().into_owned(),
            CStr::from_ptr(message).to_string_lossy().into_owned(),
        )
    };
    env.log.lock().unwrap().push((status, cat, msg));
}

#[allow(clippy::too_many_arguments)]
unsafe extern "C" fn update_cb(
    env: fmi3InstanceEnvironment,
    t: fmi3Float64,
    set_requested: fmi3Boolean,
    get_allowed: fmi3Boolean,
    _finished: fmi3Boolean,
    can_return_early: fmi3Boolean,
    early_requested: *mut fmi3Boolean,
    early_time: *mut fmi3Float64,
) {
    // SAFETY: as in log_cb.
    let env = unsafe { &*(env as *const Env) };
    assert!(set_requested && !get_allowed);
    let n = env.calls.fetch_add(1, Ordering::SeqCst) + 1;
    env.times.lock().unwrap().push(t);
    let inst = env.instance.load(Ordering::SeqCst) as fmi3Instance;
    if let Some(p) = *env.pressure.lock().unwrap() {
        let (vr, v) = ([VR_INPUTS], [p]);
        // SAFETY: inst is the live instance that called us; arrays of length 1.
        let s = unsafe { fmi3SetFloat64(inst, vr.as_ptr(), 1, v.as_ptr(), 1) };
        env.set_status.lock().unwrap().push(s);
    }
    if *env.illegal_at.lock().unwrap() == Some(n) {
        let (vr, mut v) = ([VR_OUTPUTS], [0.0]);
        // SAFETY: as above.
        let s = unsafe { fmi3GetFloat64(inst, vr.as_ptr(), 1, v.as_mut_ptr(), 1) };
        env.set_status.lock().unwrap().push(s);
    }
    if *env.early_at.lock().unwrap() == Some(n) && can_return_early {
        // SAFETY: the FMU passes writable pointers.
        unsafe {
            *early_requested = true;
            *early_time = t;
        }
    }
}

/// A minimal importer over the C API.
struct Fmu {
    inst: fmi3Instance,
    env: Box<Env>,
}

impl Fmu {
    fn instantiate(
        resources: Option<&Path>,
        token: &str,
        intermediate: bool,
        early: bool,
        logging: bool,
    ) -> (Option<Fmu>, Box<Env>) {
        let env = Box::new(Env::default());
        let name = CString::new("test").unwrap();
        let tok = CString::new(token).unwrap();
        let res = resources.map(|r| CString::new(format!("{}/", r.display())).unwrap());
        let cb: fmi3IntermediateUpdateCallback = if intermediate { Some(update_cb) } else { None };
        // SAFETY: NUL-terminated strings and callbacks valid for the instance's life (env is
        // boxed and kept in the returned Fmu, freed after the instance).
        let inst = unsafe {
            fmi3InstantiateCoSimulation(
                name.as_ptr(),
                tok.as_ptr(),
                res.as_ref().map_or(std::ptr::null(), |r| r.as_ptr()),
                false,
                logging,
                false,
                early,
                std::ptr::null(),
                0,
                &*env as *const Env as *mut c_void,
                Some(log_cb),
                cb,
            )
        };
        if inst.is_null() {
            return (None, env);
        }
        env.instance.store(inst as usize, Ordering::SeqCst);
        (Some(Fmu { inst, env }), Box::new(Env::default()))
    }

    fn new(resources: &Path, token: &str) -> Fmu {
        Self::instantiate(Some(resources), token, false, false, false)
            .0
            .expect("instantiated")
    }

    fn log_text(&self) -> String {
        self.env
            .log
            .lock()
            .unwrap()
            .iter()
            .map(|(_, c, m)| format!("[{c}] {m}\n"))
            .collect()
    }

    fn enter(&self, stop: Option<f64>) -> fmi3Status {
        // SAFETY: live instance.
        unsafe {
            fmi3EnterInitializationMode(
                self.inst,
                false,
                0.0,
                0.0,
                stop.is_some(),
                stop.unwrap_or(0.0),
            )
        }
    }

    fn exit(&self) -> fmi3Status {
        // SAFETY: live instance.
        unsafe { fmi3ExitInitializationMode(self.inst) }
    }

    fn init(&self) {
        assert_eq!(self.enter(None), OK, "{}", self.log_text());
        assert_eq!(self.exit(), OK, "{}", self.log_text());
    }

    fn set(&self, vrs: &[u32], values: &[f64]) -> fmi3Status {
        // SAFETY: arrays of the lengths given.
        unsafe {
            fmi3SetFloat64(
                self.inst,
                vrs.as_ptr(),
                vrs.len(),
                values.as_ptr(),
                values.len(),
            )
        }
    }

    fn get(&self, vrs: &[u32], n: usize) -> (fmi3Status, Vec<f64>) {
        let mut v = vec![f64::NAN; n];
        // SAFETY: arrays of the lengths given.
        let s = unsafe { fmi3GetFloat64(self.inst, vrs.as_ptr(), vrs.len(), v.as_mut_ptr(), n) };
        (s, v)
    }

    fn get_u64(&self, vrs: &[u32], n: usize) -> (fmi3Status, Vec<u64>) {
        let mut v = vec![u64::MAX; n];
        // SAFETY: arrays of the lengths given.
        let s = unsafe { fmi3GetUInt64(self.inst, vrs.as_ptr(), vrs.len(), v.as_mut_ptr(), n) };
        (s, v)
    }

    /// All outputs in row order (value-reference order), the UInt64 counts as f64.
    fn outputs(&self, table: &Table) -> Vec<f64> {
        let outs: Vec<&Var> = table
            .vars
            .iter()
            .filter(|v| v.causality == Causality::Output)
            .collect();
        assert_eq!(outs.len(), table.row_len);
        let of =
            |ty: Type| -> Vec<u32> { outs.iter().filter(|v| v.ty == ty).map(|v| v.vr).collect() };
        let (f, u) = (of(Type::Float64), of(Type::UInt64));
        let (s, fv) = self.get(&f, f.len());
        assert_eq!(s, OK, "{}", self.log_text());
        let (s, uv) = self.get_u64(&u, u.len());
        assert_eq!(s, OK, "{}", self.log_text());
        let (mut fi, mut ui) = (fv.into_iter(), uv.into_iter());
        outs.iter()
            .map(|v| match v.ty {
                Type::Float64 => fi.next().unwrap(),
                Type::UInt64 => ui.next().unwrap() as f64,
            })
            .collect()
    }

    fn step(&self, t: f64, h: f64) -> (fmi3Status, bool, f64) {
        let (mut ev, mut term, mut early, mut last) = (true, true, true, f64::NAN);
        // SAFETY: live instance, writable out-pointers.
        let s = unsafe {
            fmi3DoStep(
                self.inst, t, h, false, &mut ev, &mut term, &mut early, &mut last,
            )
        };
        assert!(!ev && !term);
        (s, early, last)
    }

    fn get_state(&self) -> fmi3FMUState {
        let mut st: fmi3FMUState = std::ptr::null_mut();
        // SAFETY: live instance, pointer to a NULL state.
        assert_eq!(
            unsafe { fmi3GetFMUState(self.inst, &mut st) },
            OK,
            "{}",
            self.log_text()
        );
        st
    }

    fn set_state(&self, st: fmi3FMUState) -> fmi3Status {
        // SAFETY: a state of this instance.
        unsafe { fmi3SetFMUState(self.inst, st) }
    }

    fn free_state(&self, mut st: fmi3FMUState) {
        // SAFETY: a state of this instance, freed once.
        assert_eq!(unsafe { fmi3FreeFMUState(self.inst, &mut st) }, OK);
        assert!(st.is_null());
    }

    fn serialize(&self, st: fmi3FMUState) -> Vec<u8> {
        let mut n = 0usize;
        // SAFETY: a state of this instance, writable size.
        assert_eq!(
            unsafe { fmi3SerializedFMUStateSize(self.inst, st, &mut n) },
            OK
        );
        let mut buf = vec![0u8; n];
        // SAFETY: a buffer of n bytes.
        assert_eq!(
            unsafe { fmi3SerializeFMUState(self.inst, st, buf.as_mut_ptr(), n) },
            OK
        );
        buf
    }

    fn deserialize(&self, bytes: &[u8]) -> (fmi3Status, fmi3FMUState) {
        let mut st: fmi3FMUState = std::ptr::null_mut();
        // SAFETY: a buffer of bytes.len() bytes; pointer to a NULL state.
        let s = unsafe { fmi3DeserializeFMUState(self.inst, bytes.as_ptr(), bytes.len(), &mut st) };
        (s, st)
    }
}

impl Drop for Fmu {
    fn drop(&mut self) {
        // SAFETY: the instance is live and freed once; env outlives it (dropped after).
        unsafe { fmi3FreeInstance(self.inst) };
    }
}

fn table_of(text: &str) -> Table {
    Table::new(&Scene::parse(text, Path::new("scene.toml")).expect("scene"))
}

// ------------------------------------------------------------------------------------------
// modelDescription.xml and the variable table
// ------------------------------------------------------------------------------------------

/// modelDescription.xml without its generationDateAndTime (the one attribute that changes from
/// packaging to packaging).
fn undated(xml: &str) -> String {
    match xml.find("generationDateAndTime=\"") {
        Some(i) => {
            let j = i + xml[i..].find("\" ").map_or(0, |k| k + 2);
            format!("{}{}", &xml[..i], &xml[j..])
        }
        None => xml.to_string(),
    }
}

#[test]
fn kept_model_descriptions_match_the_packager() {
    let bless = std::env::var_os("DEMFEM_BLESS").is_some();
    let mut drift = Vec::new();
    for path in example_scenes() {
        let text = std::fs::read_to_string(&path).unwrap();
        let scene = Scene::parse(&text, &path).unwrap();
        let res = demfem::package::resources(&scene, &text).unwrap();
        let xml = demfem::package::model_description(&scene, &token(&res.scene_text)).unwrap();
        let kept = root().join("modelDescription").join(format!(
            "{}.xml",
            path.file_stem().unwrap().to_string_lossy()
        ));
        if bless {
            std::fs::create_dir_all(kept.parent().unwrap()).unwrap();
            std::fs::write(&kept, &xml).unwrap();
        } else if std::fs::read_to_string(&kept).ok().map(|k| undated(&k)) != Some(undated(&xml)) {
            drift.push(kept.display().to_string());
        }
    }
    assert!(drift.is_empty(), "modelDescription drifted from the packager: {drift:?}; rerun with DEMFEM_BLESS=1 if intended");
}

#[test]
fn every_value_reference_of_the_table_is_in_the_kept_xml() {
    use fmi_schema::fmi3::Fmi3ModelDescription;
    for path in example_scenes() {
        let text = std::fs::read_to_string(&path).unwrap();
        let table = table_of(&text);
        let kept = root().join("modelDescription").join(format!(
            "{}.xml",
            path.file_stem().unwrap().to_string_lossy()
        ));
        let xml =
            std::fs::read_to_string(&kept).unwrap_or_else(|e| panic!("{}: {e}", kept.display()));
        let md: Fmi3ModelDescription =
            fmi_schema::deserialize(&xml).unwrap_or_else(|e| panic!("{}: {e}", kept.display()));
        assert_eq!(md.instantiation_token, token(&text), "{}", kept.display());
        let in_xml: Vec<(u32, String)> = md
            .model_variables
            .iter_abstract()
            .map(|v| (v.value_reference(), v.name().to_string()))
            .collect();
        for v in &table.vars {
            assert!(
                in_xml.contains(&(v.vr, v.name.clone())),
                "{}: {} (vr {}) missing",
                kept.display(),
                v.name,
                v.vr
            );
        }
        assert_eq!(
            in_xml.len(),
            table.vars.len(),
            "{}: extra variables",
            kept.display()
        );
        let outs: Vec<u32> = md
            .model_structure
            .outputs()
            .map(|u| u.value_reference)
            .collect();
        let want: Vec<u32> = table
            .vars
            .iter()
            .filter(|v| v.causality == Causality::Output)
            .map(|v| v.vr)
            .collect();
        assert_eq!(outs, want, "{}: ModelStructure outputs", kept.display());
        let init: Vec<u32> = md
            .model_structure
            .initial_unknowns()
            .map(|u| u.value_reference)
            .collect();
        assert_eq!(
            init,
            want,
            "{}: ModelStructure initial unknowns",
            kept.display()
        );
        let cs = md.co_simulation.as_ref().expect("CoSimulation");
        assert_eq!(cs.model_identifier, "demfem");
        assert_eq!(cs.can_handle_variable_communication_step_size, Some(true));
        assert_eq!(cs.can_get_and_set_fmu_state, Some(true));
        assert_eq!(cs.can_serialize_fmu_state, Some(true));
        assert_eq!(cs.provides_intermediate_update, Some(true));
        assert_eq!(cs.can_return_early_after_intermediate_update, Some(true));
        assert_eq!(cs.has_event_mode, Some(false));
        assert_eq!(cs.needs_execution_tool, Some(false));
    }
}

/// The FMU's output variables and the world's row (`series.csv`) come from one table: for the
/// verification scenes (plain names, so FMU name = column name) the variable bound to column k
/// is named like column k, and every column has exactly one variable.
#[test]
fn output_variables_are_the_columns_of_the_world_row() {
    for path in verification_scenes() {
        let scene = Scene::load(&path).unwrap();
        let (world, _) = demfem::scene::build::build(&scene).unwrap();
        let names: Vec<String> = world.outputs().into_iter().map(|(n, _)| n).collect();
        let table = Table::new(&scene);
        assert_eq!(names.len(), table.row_len, "{}", path.display());
        let mut seen = vec![0; names.len()];
        for v in table
            .vars
            .iter()
            .filter(|v| v.causality == Causality::Output)
        {
            let demfem::fmi::variables::Binding::Output { column } = v.binding else {
                panic!("{} is not bound to a column", v.name)
            };
            assert_eq!(v.name, names[column], "{}", path.display());
            seen[column] += 1;
        }
        assert!(seen.iter().all(|&n| n == 1), "{}", path.display());
        for m in &scene.monitors {
            for (a, axis) in ["x", "y", "z"][..scene.scene.dimension].iter().enumerate() {
                let name = format!("monitor.{}.displacement.{axis}", m.name);
                assert!(names.contains(&name), "{name} in {}", path.display());
                let _ = a;
            }
        }
    }
}

#[test]
fn table_has_one_input_per_zone_and_strength_parameters() {
    let t = table_of(&example("lattice_wave"));
    let names: Vec<&str> = t.vars.iter().map(|v| v.name.as_str()).collect();
    assert!(names.contains(&"load.end.pressure"));
    assert!(names.contains(&"material.concrete.tensileStrength"));
    assert!(names.contains(&"material.concrete.shearStrength"));
    assert!(
        !names.contains(&"material.concrete.trescaStrength"),
        "no Tresca strength in that scene"
    );
    assert!(names.contains(&"monitor.mid.displacement.x"));
    assert!(names.contains(&"monitor.mid.displacement.y"));
    assert!(!names.contains(&"monitor.mid.displacement.z"), "a 2D scene");
    let c = table_of(&example("collision"));
    assert!(
        c.vars.iter().all(|v| v.causality != Causality::Input),
        "collision has no zones"
    );
    let mut vrs: Vec<u32> = t.vars.iter().map(|v| v.vr).collect();
    vrs.dedup();
    assert_eq!(vrs.len(), t.vars.len(), "unique value references");
}

// ------------------------------------------------------------------------------------------
// Instantiation, state machine, variables
// ------------------------------------------------------------------------------------------

#[test]
fn instantiation_checks_token_and_resource_path() {
    let text = example("box_pulse");
    let (res, tok) = resources_with("token", &text);
    let (bad, env) = Fmu::instantiate(
        Some(&res),
        "{00000000-0000-0000-0000-000000000000}",
        false,
        false,
        false,
    );
    assert!(bad.is_none());
    let log: String = env
        .log
        .lock()
        .unwrap()
        .iter()
        .map(|l| l.2.clone())
        .collect();
    assert!(log.contains("does not match the scene"), "{log}");
    let (none, env) = Fmu::instantiate(None, &tok, false, false, false);
    assert!(none.is_none());
    assert!(env.log.lock().unwrap()[0]
        .2
        .contains("resourcePath is NULL"));
    let (ok, _) = Fmu::instantiate(Some(&res), &tok, false, false, false);
    assert!(ok.is_some());
    // The other two interface types are not provided.
    let s = CString::new("x").unwrap();
    // SAFETY: valid strings, NULL callbacks allowed.
    let me = unsafe {
        fmi3InstantiateModelExchange(
            s.as_ptr(),
            s.as_ptr(),
            s.as_ptr(),
            false,
            false,
            std::ptr::null_mut(),
            None,
        )
    };
    assert!(me.is_null());
    // SAFETY: as above.
    let se = unsafe {
        fmi3InstantiateScheduledExecution(
            s.as_ptr(),
            s.as_ptr(),
            s.as_ptr(),
            false,
            false,
            std::ptr::null_mut(),
            None,
            None,
            None,
            None,
        )
    };
    assert!(se.is_null());
}

#[test]
fn a_whole_run_gives_finite_outputs_and_moves_the_monitor() {
    let text = example("box_pulse");
    let table = table_of(&text);
    let (res, tok) = resources_with("run", &text);
    let fmu = Fmu::new(&res, &tok);
    assert_eq!(fmu.enter(Some(2e-4)), OK);
    assert_eq!(fmu.set(&[VR_INPUTS], &[1e6]), OK);
    assert_eq!(fmu.exit(), OK, "{}", fmu.log_text());
    let mut t = 0.0;
    for _ in 0..10 {
        let (s, early, last) = fmu.step(t, 2e-5);
        assert_eq!(s, OK, "{}", fmu.log_text());
        assert!(!early);
        t = last;
    }
    assert!((t - 2e-4).abs() < 1e-15);
    let (_, time) = fmu.get(&[VR_TIME], 1);
    assert_eq!(time[0], t);
    let out = fmu.outputs(&table);
    assert!(out.iter().all(|x| x.is_finite()));
    // The monitor's displacement z, found by name (outputs come in value-reference order).
    let outs: Vec<&Var> = table
        .vars
        .iter()
        .filter(|v| v.causality == Causality::Output)
        .collect();
    let k = outs
        .iter()
        .position(|v| v.name.starts_with("monitor.") && v.name.ends_with(".displacement.z"))
        .unwrap();
    assert!(
        out[k] < 0.0,
        "pressure on top pushes the top down: {}",
        out[k]
    );
    // Past the stop time: refused.
    let (s, _, _) = fmu.step(t, 2e-5);
    assert_eq!(s, ERROR);
    assert!(fmu.log_text().contains("beyond the stop time"));
}

#[test]
fn illegal_calls_are_errors_and_the_error_mode_is_left_by_reset() {
    let text = example("box_pulse");
    let (res, tok) = resources_with("modes", &text);
    let fmu = Fmu::new(&res, &tok);
    // DoStep before initialization.
    assert_eq!(fmu.step(0.0, 1e-5).0, ERROR);
    assert!(
        fmu.log_text()
            .contains("fmi3DoStep: not allowed in Instantiated"),
        "{}",
        fmu.log_text()
    );
    // In the Error mode only SetFMUState, Reset and FreeInstance lead on.
    assert_eq!(fmu.enter(None), ERROR);
    // SAFETY: live instance.
    assert_eq!(unsafe { fmi3Reset(fmu.inst) }, OK);
    fmu.init();
    // Outputs cannot be set; time cannot be set; exit twice is illegal.
    assert_eq!(fmu.set(&[VR_OUTPUTS], &[1.0]), ERROR);
    // SAFETY: live instance.
    assert_eq!(unsafe { fmi3Reset(fmu.inst) }, OK);
    fmu.init();
    assert_eq!(fmu.exit(), ERROR);
    // SAFETY: live instance.
    unsafe {
        assert_eq!(fmi3Reset(fmu.inst), OK);
    }
    fmu.init();
    // Terminate, then outputs can still be read but no more steps.
    // SAFETY: live instance.
    assert_eq!(unsafe { fmi3Terminate(fmu.inst) }, OK);
    assert_eq!(fmu.get(&[VR_OUTPUTS], 1).0, OK);
    assert_eq!(fmu.get_u64(&[VR_SUBSTEPS], 1).0, OK);
    assert_eq!(fmu.step(0.0, 1e-5).0, ERROR);
}

/// Inputs are gauge pressures: any finite value ≥ −ambient is taken (suction), NaN, ±inf and
/// values below −ambient are refused with fmi3Error, the input keeps its value and the
/// instance stays in its mode (README "Input pressures").
#[test]
fn pressures_are_finite_gauge_pressures_above_vacuum() {
    let text = example("box_pulse");
    let (res, tok) = resources_with("pressure", &text);
    let fmu = Fmu::new(&res, &tok);
    fmu.init();
    for good in [-1.0, -5e4, -101_325.0, 0.0, 2e6] {
        assert_eq!(fmu.set(&[VR_INPUTS], &[good]), OK, "{good}");
        assert_eq!(fmu.get(&[VR_INPUTS], 1), (OK, vec![good]));
    }
    assert_eq!(fmu.set(&[VR_INPUTS], &[2e6]), OK);
    for bad in [-101_325.5, -1e9, f64::NAN, f64::INFINITY, f64::NEG_INFINITY] {
        assert_eq!(fmu.set(&[VR_INPUTS], &[bad]), ERROR, "{bad}");
        assert!(
            fmu.log_text()
                .contains("load.top.pressure: ")
                && fmu.log_text().contains("refused: an input pressure is a gauge pressure, finite and >= -ambient = -101325 Pa; the input keeps its previous value"),
            "{}",
            fmu.log_text()
        );
        // Not in the Error mode: the input reads back unchanged and the FMU steps on.
        assert_eq!(fmu.get(&[VR_INPUTS], 1), (OK, vec![2e6]), "{bad}");
    }
    let (s, _, t) = fmu.step(0.0, 1e-5);
    assert_eq!(s, OK, "{}", fmu.log_text());
    assert!((t - 1e-5).abs() < 1e-18);
    // A scene's own ambient pressure moves the bound.
    let thin = text.replacen("[scene]\n", "[scene]\nambient_pressure = 5e4\n", 1);
    assert_ne!(thin, text);
    let (res2, tok2) = resources_with("pressure_ambient", &thin);
    let fmu2 = Fmu::new(&res2, &tok2);
    fmu2.init();
    assert_eq!(fmu2.set(&[VR_INPUTS], &[-5e4]), OK);
    assert_eq!(fmu2.set(&[VR_INPUTS], &[-5.0001e4]), ERROR);
    assert_eq!(fmu2.get(&[VR_INPUTS], 1), (OK, vec![-5e4]));
    // Safe layer: a refused value leaves the held input as it was, and the instance usable.
    let inst = Instance::new(
        Setup {
            name: "safe".into(),
            token: tok.clone(),
            resources: Some(res.to_path_buf()),
            event_mode_used: false,
            early_return_allowed: false,
            required_intermediate: vec![],
            intermediate: None,
        },
        Logger::new(None, std::ptr::null_mut(), false),
    )
    .unwrap();
    inst.enter_initialization_mode(0.0, None).unwrap();
    inst.exit_initialization_mode().unwrap();
    inst.set_f64(&[VR_INPUTS], &[3e6]).unwrap();
    assert!(inst
        .set_f64(&[VR_INPUTS, VR_INPUTS], &[1.0, f64::NAN])
        .is_err());
    let mut v = [0.0];
    inst.get_f64(&[VR_INPUTS], &mut v).unwrap();
    assert_eq!(v[0], 3e6, "all values are checked before any is applied");
    assert_eq!(inst.mode(), Mode::StepMode);
}

#[test]
fn parameters_apply_before_initialization_only() {
    let text = example("box_pulse");
    let table = table_of(&text);
    let (res, tok) = resources_with("params", &text);
    let fmu = Fmu::new(&res, &tok);
    assert_eq!(fmu.set(&[VR_DT_SAFETY], &[0.45]), OK);
    let (vr, n) = ([VR_MIN_PARTICLES], [5u64]);
    // SAFETY: arrays of length 1.
    assert_eq!(
        unsafe { fmi3SetUInt64(fmu.inst, vr.as_ptr(), 1, n.as_ptr(), 1) },
        OK
    );
    fmu.init();
    let (s, _, _) = fmu.step(0.0, 2e-4);
    assert_eq!(s, OK);
    let dt_half = fmu.outputs(&table)[14];
    let mut m = [0u64];
    // SAFETY: arrays of length 1.
    assert_eq!(
        unsafe { fmi3GetUInt64(fmu.inst, vr.as_ptr(), 1, m.as_mut_ptr(), 1) },
        OK
    );
    assert_eq!(m[0], 5);
    // A fixed parameter in step mode is refused.
    assert_eq!(fmu.set(&[VR_DT_SAFETY], &[0.9]), ERROR);
    assert!(fmu.log_text().contains("fixed parameter"));
    // With the default 0.9 the subcycles are about twice as long.
    let other = Fmu::new(&res, &tok);
    other.init();
    other.step(0.0, 2e-4);
    let dt_default = other.outputs(&table)[14];
    assert!(dt_default > 1.7 * dt_half, "{dt_default} vs {dt_half}");
    // Out of its declared range: refused at once.
    let third = Fmu::new(&res, &tok);
    assert_eq!(third.set(&[VR_DT_SAFETY], &[1.5]), ERROR);
}

/// A value inside the declared range that the scene refuses (a strength of 0: min is inclusive
/// in FMI 3.0, strengths must be > 0) is reported at exit from initialization; a value outside
/// it (dtSafety = 0, below its small positive min) is refused at once without entering the
/// Error mode.
#[test]
fn a_bad_parameter_value_is_reported_at_exit_initialization() {
    let text = example("lattice_wave");
    let table = table_of(&text);
    let vr = table
        .by_name("material.concrete.tensileStrength")
        .expect("parameter")
        .vr;
    let (res, tok) = resources_with("badparam", &text);
    let fmu = Fmu::new(&res, &tok);
    assert_eq!(fmu.set(&[VR_DT_SAFETY], &[0.0]), ERROR, "below min = 1e-3");
    assert!(
        fmu.log_text()
            .contains("solver.dtSafety: 0 is outside its range [0.001, 1]"),
        "{}",
        fmu.log_text()
    );
    assert_eq!(fmu.set(&[vr], &[0.0]), OK, "in its declared range [0, inf)");
    assert_eq!(fmu.enter(None), OK);
    assert_eq!(fmu.exit(), ERROR);
    let log = fmu.log_text();
    assert!(
        log.contains("tensile_strength: expected a finite number > 0, got 0")
            && log.contains("material.concrete.tensileStrength = 0"),
        "{log}"
    );
}

#[test]
fn a_scene_that_cannot_be_built_is_reported_at_exit_initialization() {
    let text =
        example("box_pulse").replace("faces = { group = \"zmax\" }", "faces = { above = 5.0 }");
    let (res, tok) = resources_with("badscene", &text);
    let fmu = Fmu::new(&res, &tok);
    assert_eq!(fmu.enter(None), OK);
    assert_eq!(fmu.exit(), ERROR);
    let log = fmu.log_text();
    assert!(
        log.contains("fmi3ExitInitializationMode")
            && log.contains("zone[0].faces: selects no boundary face of the body"),
        "{log}"
    );
    assert!(
        log.contains("scene.toml"),
        "the message names the file: {log}"
    );
}

#[test]
fn outputs_in_initialization_mode_build_the_scene_early() {
    let text = example("bar_wave");
    let table = table_of(&text);
    let (res, tok) = resources_with("early", &text);
    let fmu = Fmu::new(&res, &tok);
    assert_eq!(fmu.enter(None), OK);
    let out = fmu.outputs(&table);
    assert!(out[16] >= 100.0, "solver.elements: {}", out[16]);
    // A parameter set afterwards is still taken (the world is built again).
    assert_eq!(fmu.set(&[VR_DT_SAFETY], &[0.3]), OK);
    assert_eq!(fmu.exit(), OK);
    fmu.step(0.0, 2e-5);
    let dt = fmu.outputs(&table)[14];
    let (res2, _) = resources_with("early2", &text);
    let other = Fmu::new(&res2, &tok);
    other.init();
    other.step(0.0, 2e-5);
    assert!(other.outputs(&table)[14] > 2.0 * dt);
}

#[test]
fn other_types_have_no_variables_and_unsupported_functions_are_errors() {
    let text = example("collision");
    let (res, tok) = resources_with("types", &text);
    let fmu = Fmu::new(&res, &tok);
    fmu.init();
    let mut buf = [0i32; 1];
    // SAFETY: empty arrays are fine with NULL; the buffer has one element.
    unsafe {
        assert_eq!(
            fmi3GetInt32(fmu.inst, std::ptr::null(), 0, std::ptr::null_mut(), 0),
            OK
        );
        assert_eq!(
            fmi3GetInt32(fmu.inst, [VR_OUTPUTS].as_ptr(), 1, buf.as_mut_ptr(), 1),
            ERROR
        );
    }
    assert!(
        fmu.log_text().contains("is of type Float64, not Int32"),
        "{}",
        fmu.log_text()
    );
    // SAFETY: live instance.
    unsafe {
        assert_eq!(fmi3Reset(fmu.inst), OK);
        assert_eq!(fmi3EnterEventMode(fmu.inst), ERROR);
    }
    assert!(fmu.log_text().contains("fmi3EnterEventMode: not supported"));
    // SAFETY: valid version string.
    assert_eq!(
        unsafe { CStr::from_ptr(fmi3GetVersion()) }
            .to_str()
            .unwrap(),
        "3.0"
    );
}

#[test]
fn debug_logging_follows_the_switch_and_refuses_unknown_categories() {
    let text = example("bar_wave");
    let (res, tok) = resources_with("logging", &text);
    let (fmu, _) = Fmu::instantiate(Some(&res), &tok, false, false, true);
    let fmu = fmu.unwrap();
    fmu.init();
    assert!(
        fmu.log_text()
            .contains("[logEvents] scene \"bar_wave\" built"),
        "{}",
        fmu.log_text()
    );
    let quiet = CString::new("logStatusError").unwrap();
    let cats = [quiet.as_ptr()];
    // SAFETY: one valid string.
    assert_eq!(
        unsafe { fmi3SetDebugLogging(fmu.inst, true, 1, cats.as_ptr()) },
        OK
    );
    let before = fmu.env.log.lock().unwrap().len();
    fmu.step(0.0, 2e-6);
    assert_eq!(
        fmu.env.log.lock().unwrap().len(),
        before,
        "logEvents switched off"
    );
    let bad = CString::new("logEverything").unwrap();
    let cats = [bad.as_ptr()];
    // SAFETY: one valid string.
    assert_eq!(
        unsafe { fmi3SetDebugLogging(fmu.inst, true, 1, cats.as_ptr()) },
        ERROR
    );
    assert!(fmu
        .log_text()
        .contains("unknown log category \"logEverything\""));
}

// ------------------------------------------------------------------------------------------
// Steps: communication point, guards, intermediate update
// ------------------------------------------------------------------------------------------

#[test]
fn the_communication_point_must_be_the_fmu_time() {
    let text = example("bar_wave");
    let (res, tok) = resources_with("point", &text);
    let fmu = Fmu::new(&res, &tok);
    fmu.init();
    assert_eq!(fmu.step(0.0, 2e-6).0, OK);
    assert_eq!(fmu.step(1e-6, 2e-6).0, ERROR);
    assert!(fmu.log_text().contains("is not the time of the FMU"));
    // SAFETY: live instance.
    assert_eq!(unsafe { fmi3Reset(fmu.inst) }, OK);
    fmu.init();
    assert_eq!(fmu.step(0.0, -1.0).0, ERROR);
}

#[test]
fn variable_communication_steps_reach_the_same_time() {
    let text = example("bar_wave");
    let table = table_of(&text);
    let (res, tok) = resources_with("variable", &text);
    let fmu = Fmu::new(&res, &tok);
    fmu.init();
    let mut t = 0.0;
    for h in [1e-6, 3e-6, 0.5e-6, 7e-6] {
        let (s, _, last) = fmu.step(t, h);
        assert_eq!(s, OK);
        t = last;
        let n = fmu.outputs(&table)[13];
        assert!(n >= 1.0);
    }
    assert!((t - 11.5e-6).abs() < 1e-18);
}

/// Issue 18.1 through the FMU: a scene whose fixed step exceeds the stable step does not
/// initialize (fmi3Error, the log naming solver.dt and both steps); the FMU has no dt
/// parameter, so the scene is the only way to set one.
#[test]
fn a_fixed_step_above_the_stable_step_does_not_initialize() {
    let text = example("bar_wave").replace("dt_safety = 0.9", "dt_safety = 0.9\ndt = 4.0e-6");
    let (res, tok) = resources_with("unstable-dt", &text);
    let fmu = Fmu::new(&res, &tok);
    assert_eq!(fmu.enter(None), OK, "{}", fmu.log_text());
    assert_eq!(fmu.exit(), ERROR);
    let log = fmu.log_text();
    assert!(
        log.contains("solver.dt") && log.contains("4e-6 s exceeds the stable step"),
        "{log}"
    );
}

#[test]
fn a_tripped_guard_discards_the_step_and_keeps_the_state() {
    // A fixed subcycle about twice the stable one: the bar blows up within a step.
    let text = example("bar_wave").replace(
        "dt_safety = 0.9",
        "dt_safety = 0.9\ndt = 4.0e-6\nallow_unstable_dt = true",
    );
    let table = table_of(&text);
    let (res, tok) = resources_with("guard", &text);
    let fmu = Fmu::new(&res, &tok);
    fmu.init();
    assert_eq!(fmu.set(&[VR_INPUTS], &[1e8]), OK);
    let before = fmu.outputs(&table);
    let (s, early, last) = fmu.step(0.0, 2e-4);
    assert_eq!(s, DISCARD, "{}", fmu.log_text());
    assert!(!early);
    assert_eq!(last, 0.0);
    assert!(
        fmu.log_text()
            .contains("[logStatusDiscard] fmi3DoStep: unstable at t"),
        "{}",
        fmu.log_text()
    );
    assert_eq!(fmu.get(&[VR_TIME], 1).1, vec![0.0]);
    let after = fmu.outputs(&table);
    assert_eq!(
        before.iter().map(|x| x.to_bits()).collect::<Vec<_>>(),
        after.iter().map(|x| x.to_bits()).collect::<Vec<_>>()
    );
}

/// The rollback of a Discard copies a checkpoint back and replays the steps since
/// (src/fmi/rollback.rs): after 3 and after 25 good steps (a checkpoint is taken every 16
/// subcycles, so both a replay from an older checkpoint and one from a fresh one), a step
/// with a load far beyond the bonds' model trips a guard; the state after the Discard is the
/// state before it, byte for byte in its serialized form, and the next steps repeat an
/// instance that never took the failed step bit for bit.
#[test]
fn a_discard_after_good_steps_restores_the_state_bit_for_bit() {
    let text = example("lattice_wave");
    let table = table_of(&text);
    let h = 2e-6;
    for ok_steps in [3usize, 25] {
        let (res, tok) = resources_with(&format!("replay-{ok_steps}"), &text);
        let (fmu, twin) = (Fmu::new(&res, &tok), Fmu::new(&res, &tok));
        fmu.init();
        twin.init();
        let mut t = 0.0;
        for k in 0..ok_steps {
            let p = 1e6 * (1.0 + k as f64);
            for f in [&fmu, &twin] {
                assert_eq!(f.set(&[VR_INPUTS], &[p]), OK);
                let (s, _, last) = f.step(t, h);
                assert_eq!(s, OK, "{}", f.log_text());
                assert_eq!(last.to_bits(), (t + h).to_bits());
            }
            t += h;
        }
        let subcycles = count(&fmu, VR_SUBSTEPS);
        assert_eq!(fmu.set(&[VR_INPUTS], &[1e15]), OK);
        let (s, early, last) = fmu.step(t, 1e-4);
        assert_eq!(
            s,
            DISCARD,
            "a 1e15 Pa load trips a guard: {}",
            fmu.log_text()
        );
        assert!(!early);
        assert_eq!(last.to_bits(), t.to_bits());
        // The importer's input stays set (the next step applies it); the twin's too.
        assert_eq!(twin.set(&[VR_INPUTS], &[1e15]), OK);
        let (st, st2) = (fmu.get_state(), twin.get_state());
        assert!(
            fmu.serialize(st) == twin.serialize(st2),
            "{ok_steps} good steps ({subcycles} subcycles in the last): the rolled-back state is the state before the step"
        );
        fmu.free_state(st);
        twin.free_state(st2);
        for k in 0..3 {
            for f in [&fmu, &twin] {
                assert_eq!(f.set(&[VR_INPUTS], &[2e6]), OK);
                let (s, _, _) = f.step(t + k as f64 * h, h);
                assert_eq!(s, OK, "{}", f.log_text());
            }
            assert_eq!(
                bits(&fmu.outputs(&table)),
                bits(&twin.outputs(&table)),
                "step {k} after the Discard"
            );
        }
    }
}

#[test]
fn intermediate_update_is_called_before_every_subcycle() {
    let text = example("bar_wave");
    let table = table_of(&text);
    let (res, tok) = resources_with("update", &text);
    let (fmu, _) = Fmu::instantiate(Some(&res), &tok, true, true, false);
    let fmu = fmu.unwrap();
    fmu.init();
    *fmu.env.pressure.lock().unwrap() = Some(5e6);
    let mut t = 0.0;
    for _ in 0..3 {
        let calls0 = fmu.env.calls.load(Ordering::SeqCst);
        let (s, early, last) = fmu.step(t, 1e-5);
        assert_eq!(s, OK, "{}", fmu.log_text());
        assert!(!early);
        let calls = fmu.env.calls.load(Ordering::SeqCst) - calls0;
        assert_eq!(
            calls as f64,
            fmu.outputs(&table)[13],
            "one call per subcycle"
        );
        assert!(calls > 1);
        t = last;
    }
    assert!(fmu.env.set_status.lock().unwrap().iter().all(|s| *s == OK));
    assert_eq!(
        fmu.get(&[VR_INPUTS], 1).1,
        vec![5e6],
        "set inside the callback"
    );
    let times = fmu.env.times.lock().unwrap().clone();
    assert!(
        times.windows(2).all(|w| w[1] > w[0]),
        "increasing subcycle times"
    );
    // Early return at the 3rd call: two subcycles done.
    *fmu.env.early_at.lock().unwrap() = Some(fmu.env.calls.load(Ordering::SeqCst) + 3);
    let (s, early, last) = fmu.step(t, 1e-5);
    assert_eq!(s, OK);
    assert!(early && last > t && last < t + 1e-5, "{last}");
    assert_eq!(fmu.outputs(&table)[13], 2.0);
    assert_eq!(fmu.get(&[VR_TIME], 1).1, vec![last]);
    let (s, early, end) = fmu.step(last, t + 1e-5 - last);
    assert_eq!(s, OK);
    assert!(!early && (end - (t + 1e-5)).abs() < 1e-18);
}

#[test]
fn an_illegal_call_inside_the_callback_abandons_the_step() {
    let text = example("bar_wave");
    let (res, tok) = resources_with("illegal", &text);
    let (fmu, _) = Fmu::instantiate(Some(&res), &tok, true, false, false);
    let fmu = fmu.unwrap();
    fmu.init();
    *fmu.env.illegal_at.lock().unwrap() = Some(2);
    let (s, _, last) = fmu.step(0.0, 1e-5);
    assert_eq!(s, ERROR);
    assert_eq!(last, 0.0);
    assert_eq!(fmu.env.set_status.lock().unwrap().as_slice(), &[ERROR]);
    let log = fmu.log_text();
    assert!(
        log.contains("fmi3GetFloat64: not allowed in IntermediateUpdateMode")
            && log.contains("was abandoned"),
        "{log}"
    );
}

#[test]
fn without_early_return_allowed_the_step_is_completed() {
    let text = example("bar_wave");
    let (res, tok) = resources_with("noearly", &text);
    let (fmu, _) = Fmu::instantiate(Some(&res), &tok, true, false, false);
    let fmu = fmu.unwrap();
    fmu.init();
    *fmu.env.early_at.lock().unwrap() = Some(2);
    let (s, early, last) = fmu.step(0.0, 1e-5);
    assert_eq!(s, OK);
    assert!(!early && last == 1e-5);
}

// ------------------------------------------------------------------------------------------
// FMU state
// ------------------------------------------------------------------------------------------

fn bits(v: &[f64]) -> Vec<u64> {
    v.iter().map(|x| x.to_bits()).collect()
}

#[test]
fn restoring_a_state_and_repeating_steps_is_bit_equal() {
    for name in ["box_pulse", "collision", "lattice_wave", "bar_wave"] {
        let text = example(name);
        let table = table_of(&text);
        let (res, tok) = resources_with(&format!("state-{name}"), &text);
        let fmu = Fmu::new(&res, &tok);
        fmu.init();
        let h = Scene::parse(&text, Path::new("s"))
            .unwrap()
            .scene
            .output_interval;
        let has_zone = table.vars.iter().any(|v| v.causality == Causality::Input);
        let pressure = |k: usize| 1e6 * (1.0 + k as f64);
        let mut t = 0.0;
        let run = |from: usize, to: usize, t: &mut f64| -> Vec<Vec<f64>> {
            (from..to)
                .map(|k| {
                    if has_zone {
                        assert_eq!(fmu.set(&[VR_INPUTS], &[pressure(k)]), OK);
                    }
                    let (s, _, last) = fmu.step(*t, h);
                    assert_eq!(s, OK, "{name}: {}", fmu.log_text());
                    *t = last;
                    fmu.outputs(&table)
                })
                .collect()
        };
        run(0, 3, &mut t);
        let t_save = t;
        let st = fmu.get_state();
        let bytes = fmu.serialize(st);
        let first = run(3, 8, &mut t);
        // Restore and repeat.
        assert_eq!(fmu.set_state(st), OK);
        let mut t2 = t_save;
        let again = run(3, 8, &mut t2);
        assert_eq!(t2, t);
        for (a, b) in first.iter().zip(&again) {
            assert_eq!(
                bits(a),
                bits(b),
                "{name}: restored state repeats bit for bit"
            );
        }
        // Through the serialized form, in a fresh instance.
        let other = Fmu::new(&res, &tok);
        other.init();
        let (s, st2) = other.deserialize(&bytes);
        assert_eq!(s, OK, "{}", other.log_text());
        assert_eq!(other.set_state(st2), OK);
        assert_eq!(
            other.serialize(st2),
            bytes,
            "{name}: serialize ∘ deserialize = identity"
        );
        let mut t3 = t_save;
        for (k, want) in (3..8).zip(&first) {
            if has_zone {
                assert_eq!(other.set(&[VR_INPUTS], &[pressure(k)]), OK);
            }
            let (s, _, last) = other.step(t3, h);
            assert_eq!(s, OK);
            t3 = last;
            assert_eq!(
                &bits(&other.outputs(&table)),
                &bits(want),
                "{name}: deserialized state repeats bit for bit"
            );
        }
        other.free_state(st2);
        fmu.free_state(st);
        println!("{name}: serialized state {} bytes", bytes.len());
    }
}

#[test]
fn states_of_another_scene_or_corrupt_bytes_are_refused() {
    let (res_a, tok_a) = resources_with("st-a", &example("bar_wave"));
    let (res_b, tok_b) = resources_with("st-b", &example("lattice_wave"));
    let a = Fmu::new(&res_a, &tok_a);
    let b = Fmu::new(&res_b, &tok_b);
    a.init();
    b.init();
    let st = a.get_state();
    let bytes = a.serialize(st);
    let (s, _) = b.deserialize(&bytes);
    assert_eq!(s, ERROR);
    assert!(
        b.log_text().contains("belongs to the FMU with token"),
        "{}",
        b.log_text()
    );
    let mut broken = bytes.clone();
    broken.truncate(bytes.len() / 2);
    let (s, _) = a.deserialize(&broken);
    assert_eq!(s, ERROR);
    assert!(
        a.log_text().contains("corrupt serialized FMU state"),
        "{}",
        a.log_text()
    );
    assert_eq!(a.deserialize(b"not a state at all").0, ERROR);
    // After the error, SetFMUState leads back.
    assert_eq!(a.set_state(st), OK);
    assert_eq!(a.step(0.0, 2e-6).0, OK);
    a.free_state(st);
}

#[test]
fn a_state_carries_the_mode() {
    let text = example("bar_wave");
    let (res, tok) = resources_with("mode-state", &text);
    let fmu = Fmu::new(&res, &tok);
    let st = fmu.get_state(); // Instantiated
    fmu.init();
    fmu.step(0.0, 2e-6);
    assert_eq!(fmu.set_state(st), OK);
    // Back in Instantiated: a step is illegal, initialization is legal again.
    assert_eq!(fmu.enter(None), OK);
    assert_eq!(fmu.exit(), OK);
    assert_eq!(fmu.get(&[VR_TIME], 1).1, vec![0.0]);
    // GetFMUState on an existing state overwrites it.
    let mut st2 = st;
    // SAFETY: live instance, an existing state of it.
    assert_eq!(unsafe { fmi3GetFMUState(fmu.inst, &mut st2) }, OK);
    assert_eq!(st2, st);
    fmu.free_state(st);
}

// ------------------------------------------------------------------------------------------
// Packager
// ------------------------------------------------------------------------------------------

fn fake_cdylib(dir: &Path) -> PathBuf {
    let p = dir.join("libdemfem.so");
    std::fs::write(&p, b"\x7fELF not really").unwrap();
    p
}

fn unzip(fmu: &Path, into: &Path) -> Vec<String> {
    let mut z = zip::ZipArchive::new(std::fs::File::open(fmu).unwrap()).unwrap();
    z.extract(into).unwrap();
    (0..z.len())
        .map(|i| z.by_index(i).unwrap().name().to_string())
        .collect()
}

#[test]
fn the_archive_holds_the_scene_its_meshes_and_the_documentation() {
    let dir = scratch("archive");
    let scene = root().join("tests/scenes/good/gmsh_plate_hole.toml");
    let out = dir.join("plate.fmu");
    let p = demfem::package::package(&scene, &out, &fake_cdylib(&dir)).unwrap();
    let names = unzip(&out, &dir.join("x"));
    for want in [
        "modelDescription.xml",
        "binaries/x86_64-linux/demfem.so",
        "resources/scene.toml",
        "resources/meshes/plate_hole.msh",
        "documentation/index.html",
        "documentation/variables.html",
    ] {
        assert!(
            names.iter().any(|n| n == want),
            "{want} missing from {names:?}"
        );
    }
    assert_eq!(
        names.iter().filter(|n| n.starts_with("resources/")).count(),
        2,
        "only the referenced mesh: {names:?}"
    );
    let packaged = std::fs::read_to_string(dir.join("x/resources/scene.toml")).unwrap();
    assert!(
        packaged.contains("path = \"meshes/plate_hole.msh\""),
        "{packaged}"
    );
    assert!(
        packaged.contains("# 2D FEM plate read from a Gmsh"),
        "comments kept"
    );
    assert_eq!(p.token, token(&packaged));
    // The extracted FMU instantiates and builds from its own resources.
    let table = Table::new(&Scene::load(&dir.join("x/resources/scene.toml")).unwrap());
    let fmu = Fmu::new(&dir.join("x/resources"), &p.token);
    fmu.init();
    assert_eq!(fmu.set(&[VR_INPUTS, VR_INPUTS + 1], &[1e5, 2e5]), OK);
    assert_eq!(fmu.step(0.0, 1e-6).0, OK, "{}", fmu.log_text());
    assert!(fmu.outputs(&table).iter().all(|x| x.is_finite()));
    // Same inputs, same archive.
    let again = dir.join("again.fmu");
    demfem::package::package(&scene, &again, &fake_cdylib(&dir)).unwrap();
    assert_eq!(
        std::fs::read(&out).unwrap(),
        std::fs::read(&again).unwrap(),
        "reproducible archive"
    );
}

#[test]
fn a_scene_without_mesh_files_is_packaged_verbatim() {
    let path = root().join("examples/scenes/verify/box_pulse.toml");
    let text = std::fs::read_to_string(&path).unwrap();
    let scene = Scene::parse(&text, &path).unwrap();
    let r = demfem::package::resources(&scene, &text).unwrap();
    assert_eq!(r.scene_text, text);
    assert!(r.meshes.is_empty());
}

#[test]
fn the_packager_refuses_a_bad_scene_with_its_message() {
    let dir = scratch("refuse");
    let bad = root().join("tests/scenes/bad/dt_safety_1_5.toml");
    let e = demfem::package::package(&bad, &dir.join("x.fmu"), &fake_cdylib(&dir))
        .unwrap_err()
        .to_string();
    assert!(e.contains("solver.dt_safety"), "{e}");
}

#[test]
fn the_indenter_keeps_text_elements_on_one_line() {
    let x = demfem::package::indent("<?xml version=\"1.0\"?><a b=\"x>y\"><c/><d>t</d><e></e></a>");
    assert_eq!(
        x,
        "<?xml version=\"1.0\"?>\n<a b=\"x>y\">\n  <c/>\n  <d>t</d>\n  <e></e>\n</a>\n"
    );
}

#[test]
fn value_reference_blocks_refuse_to_overflow() {
    let mut text = example("box_pulse");
    for i in 0..335 {
        text.push_str(&format!(
            "\n[[material]]\nname = \"m{i}\"\ndensity = 1000.0\nyoung = 1e9\npoisson = 0.2\ntresca_strength = 1e6\ntensile_strength = 1e6\nshear_strength = 1e6\n"
        ));
    }
    let scene = Scene::parse(&text, Path::new("many.toml")).expect("valid scene");
    let e = Table::new(&scene).check().unwrap_err();
    assert!(e.contains("would share value reference"), "{e}");
    assert!(demfem::package::model_description(&scene, "{x}").is_err());
    assert!(table_of(&example("box_pulse")).check().is_ok());
}

// ------------------------------------------------------------------------------------------
// Parameters that change the physics: each set through the C API and checked against what it
// must do (issue 20: the names alone were checked).
// ------------------------------------------------------------------------------------------

/// Value reference of the variable `name` of `table`.
fn vr_of(table: &Table, name: &str) -> u32 {
    table
        .by_name(name)
        .unwrap_or_else(|| panic!("no variable {name}"))
        .vr
}

/// A UInt64 count output (`fragments.count`, `solver.particles`, …), read with its own getter.
fn count(fmu: &Fmu, vr: u32) -> u64 {
    let (s, v) = fmu.get_u64(&[vr], 1);
    assert_eq!(s, OK, "{}", fmu.log_text());
    v[0]
}

/// Sets the UInt64 variable `vr` to `n`, asserting fmi3OK.
fn set_u64(fmu: &Fmu, vr: u32, n: u64) {
    let (vr, v) = ([vr], [n]);
    // SAFETY: arrays of length 1.
    assert_eq!(
        unsafe { fmi3SetUInt64(fmu.inst, vr.as_ptr(), 1, v.as_ptr(), 1) },
        OK,
        "{}",
        fmu.log_text()
    );
}

fn set_min_particles(fmu: &Fmu, n: u64) {
    set_u64(fmu, VR_MIN_PARTICLES, n);
}

/// `tests/scenes/good/adaptive_impact_small.toml` without its slug body: the small adaptive
/// plate and its blast zone.
fn plate_without_slug() -> String {
    let text = std::fs::read_to_string(root().join("tests/scenes/good/adaptive_impact_small.toml"))
        .unwrap();
    let cut = text.find("[[body]]\nname = \"slug\"").unwrap();
    let rest = &text[cut..];
    format!(
        "{}{}",
        &text[..cut],
        &rest[rest.find("[[zone]]").unwrap()..]
    )
}

/// `material.<m>.trescaStrength` and `solver.switchRatio` (FEM-TR, docs/verification.md §1.7).
/// The small adaptive plate (no slug) under a held 6 MPa on its blast zone, 25 communication
/// steps of 8 µs:
/// * the Tresca ratio σ_T/σ_f is linear in 1/σ_f: with σ_f = 1e12 and 2e12 Pa (nothing
///   converts) damage.maxTrescaRatio halves exactly (1e-12) at every step;
/// * with σ_f set so that the ratio peaks at r* = 0.6, switchRatio 0.9 converts nothing, and
///   switchRatio 0.5 converts, first within the communication step in which the (so far
///   identical) unconverted run's ratio reaches 0.5: not before, not after.
#[test]
fn tresca_strength_and_switch_ratio_parameters_take_effect() {
    let text = plate_without_slug();
    let table = table_of(&text);
    let (res, tok) = resources_with("tresca", &text);
    let (vr_t, vr_ratio, vr_conv) = (
        vr_of(&table, "material.masonry.trescaStrength"),
        vr_of(&table, "damage.maxTrescaRatio"),
        vr_of(&table, "damage.convertedFraction"),
    );
    let run = |strength: f64, switch: Option<f64>| {
        let fmu = Fmu::new(&res, &tok);
        assert_eq!(fmu.set(&[vr_t], &[strength]), OK);
        if let Some(s) = switch {
            assert_eq!(fmu.set(&[VR_SWITCH_RATIO], &[s]), OK);
        }
        fmu.init();
        // The zone's pressure is an input of the FMU (held): 6 MPa, the scene's Friedlander peak.
        assert_eq!(fmu.set(&[VR_INPUTS], &[6e6]), OK);
        let (mut ratio, mut conv) = (vec![], vec![]);
        for k in 0..25 {
            let (s, _, _) = fmu.step(k as f64 * 8e-6, 8e-6);
            assert_eq!(s, OK, "{}", fmu.log_text());
            ratio.push(fmu.get(&[vr_ratio], 1).1[0]);
            conv.push(fmu.get(&[vr_conv], 1).1[0]);
        }
        (ratio, conv)
    };
    let (r1, c1) = run(1e12, None);
    let (r2, _) = run(2e12, None);
    let worst = r1
        .iter()
        .zip(&r2)
        .map(|(a, b)| (2.0 * b / a - 1.0).abs())
        .fold(0.0, f64::max);
    println!("trescaStrength 1e12 → 2e12: max |2 r₂/r₁ − 1| = {worst:.2e}");
    assert!(c1.iter().all(|&c| c == 0.0));
    assert!(
        worst <= 1e-12,
        "the ratio does not scale with 1/σ_f: {worst:e}"
    );
    let peak = r1.iter().cloned().fold(0.0, f64::max);
    let strength = 1e12 * peak / 0.6;
    let (rc, cc) = run(strength, Some(0.9));
    let (_, cd) = run(strength, Some(0.5));
    let cross = rc
        .iter()
        .position(|&r| r >= 0.5)
        .expect("ratio reaches 0.5");
    let first = cd.iter().position(|&c| c > 0.0);
    println!(
        "switchRatio: σ_f {strength:.4e} Pa (peak ratio {:.4}); 0.9: converted {:.4}; 0.5: first conversion at step {first:?}, ratio ≥ 0.5 from step {cross}",
        rc.iter().cloned().fold(0.0, f64::max),
        cc.last().unwrap()
    );
    assert!(cc.iter().all(|&c| c == 0.0), "switchRatio 0.9 converted");
    let first = first.expect("switchRatio 0.5 converts");
    assert!(first <= cross, "converted after the trigger was due");
    assert!(
        first == 0 || rc[first - 1] < 0.5,
        "converted before the trigger was due"
    );
}

fn set_trigger(fmu: &Fmu, n: u64) {
    set_u64(fmu, VR_TRIGGER, n);
}

/// `solver.trigger` (UInt64, 0 tresca, 1 rankine, 2 mohr_coulomb) reaches the trigger: the
/// small adaptive plate (no slug) under a held 6 MPa blast pressure with trescaStrength
/// lowered to 1 kPa converts under tresca within 5 communication steps of 8 µs; under rankine
/// with tensileStrength raised to 1e12 Pa (no principal stress gets near it) nothing converts.
/// An unknown code is refused when it is set (outside the declared range), and mohr_coulomb
/// without the scene's friction_angle at exit-initialization, naming the parameter and the key.
#[test]
fn trigger_parameter_takes_effect_and_bad_codes_are_refused() {
    let text = plate_without_slug();
    let table = table_of(&text);
    let v = table
        .by_name("solver.trigger")
        .expect("solver.trigger parameter");
    assert_eq!(
        (v.vr, v.start, v.min, v.max),
        (VR_TRIGGER, Some(0.0), Some(0.0), Some(2.0))
    );
    let (res, tok) = resources_with("trigger", &text);
    let (vr_sf, vr_st, vr_conv) = (
        vr_of(&table, "material.masonry.trescaStrength"),
        vr_of(&table, "material.masonry.tensileStrength"),
        vr_of(&table, "damage.convertedFraction"),
    );
    let run = |code: u64| {
        let fmu = Fmu::new(&res, &tok);
        set_trigger(&fmu, code);
        assert_eq!(fmu.set(&[vr_sf, vr_st], &[1e3, 1e12]), OK);
        fmu.init();
        assert_eq!(fmu.set(&[VR_INPUTS], &[6e6]), OK);
        for k in 0..5 {
            let (s, _, _) = fmu.step(k as f64 * 8e-6, 8e-6);
            assert_eq!(s, OK, "{}", fmu.log_text());
        }
        fmu.get(&[vr_conv], 1).1[0]
    };
    let (tresca, rankine) = (run(0), run(1));
    println!("solver.trigger: converted fraction tresca {tresca:.4}, rankine {rankine:.4}");
    assert!(tresca > 0.0, "tresca at 1 kPa converts nothing");
    assert_eq!(rankine, 0.0, "rankine converted below 1e12 Pa");
    // An unknown code is refused when it is set (the declared range is [0, 2]), naming the
    // parameter; the instance stays usable and the parameter keeps its value.
    {
        let fmu = Fmu::new(&res, &tok);
        let (vr, v) = ([VR_TRIGGER], [3u64]);
        // SAFETY: arrays of length 1.
        let status = unsafe { fmi3SetUInt64(fmu.inst, vr.as_ptr(), 1, v.as_ptr(), 1) };
        assert_eq!(status, ERROR);
        let log = fmu.log_text();
        assert!(
            log.contains("solver.trigger: 3 is outside its range [0, 2]"),
            "code 3: {log}"
        );
        assert_eq!(fmu.enter(None), OK);
        assert_eq!(fmu.exit(), OK, "{}", fmu.log_text());
    }
    // mohr_coulomb without the scene's friction angle is refused at exit-initialization.
    let fmu = Fmu::new(&res, &tok);
    set_trigger(&fmu, 2);
    assert_eq!(fmu.enter(None), OK);
    assert_eq!(fmu.exit(), ERROR, "code 2");
    let log = fmu.log_text();
    assert!(log.contains("friction_angle"), "code 2: {log}");
}

/// `material.<m>.tensileStrength` / `shearStrength` reach the bonds: the lattice strip under a
/// held 10 MPa on its end for 50 µs keeps every bond at the scene's 1 GPa and breaks some with either lowered to
/// 1 kPa. `fragments.minParticles`: fragments are the detached (non-main) bond-graph pieces of
/// at least that many particles (§5.2): the intact strip has none; the broken strip has, for
/// each minimum, exactly as many as a reference run's pieces of that size.
#[test]
fn bond_strength_and_min_particles_parameters_take_effect() {
    let text = example("lattice_wave");
    let table = table_of(&text);
    let (res, tok) = resources_with("bonds", &text);
    let vr_broken = vr_of(&table, "damage.brokenBondFraction");
    let vr_count = vr_of(&table, "fragments.count");
    let vr_n = vr_of(&table, "solver.particles");
    let run = |name: Option<&str>, v: f64, min: Option<u64>| {
        let fmu = Fmu::new(&res, &tok);
        if let Some(n) = name {
            assert_eq!(fmu.set(&[vr_of(&table, n)], &[v]), OK);
        }
        if let Some(m) = min {
            set_min_particles(&fmu, m);
        }
        fmu.init();
        // The end's pressure is an input (held): 10 MPa, the scene's cos-bell peak.
        assert_eq!(fmu.set(&[VR_INPUTS], &[10e6]), OK);
        let (s, _, _) = fmu.step(0.0, 5e-5);
        assert_eq!(s, OK, "{}", fmu.log_text());
        (
            fmu.get(&[vr_broken], 1).1[0],
            count(&fmu, vr_count),
            count(&fmu, vr_n),
        )
    };
    let (b0, n_frag, n_part) = run(None, 0.0, None);
    let (bt, _, _) = run(Some("material.concrete.tensileStrength"), 1e3, None);
    let (bs, _, _) = run(Some("material.concrete.shearStrength"), 1e3, None);
    println!("broken bonds: {b0} (scene), {bt:.4} (tensile 1 kPa), {bs:.4} (shear 1 kPa); {n_frag} fragment(s) of {n_part} particles");
    assert_eq!(b0, 0.0);
    assert!(bt > 0.0 && bs > 0.0);
    // The intact strip is its body's main piece: no fragment.
    assert_eq!(n_frag, 0);
    let _ = n_part;
    // With both bond strengths at 1 kPa the strip breaks up. Reference: the same scene stepped in
    // process through the library (held 10 MPa, one advance of 50 µs), its pieces over intact
    // bonds (`metrics::pieces`, unit-tested against hand-built graphs in tests/fragments.rs):
    // fragments.count(m) must be the number of non-main pieces with ≥ m particles.
    let weak = text
        .replace("tensile_strength = 1e9", "tensile_strength = 1e3")
        .replace("shear_strength = 1e9", "shear_strength = 1e3");
    assert_ne!(weak, text);
    let sizes: Vec<usize> = {
        let sc = Scene::parse(&weak, Path::new("scene.toml")).unwrap();
        let (mut w, _) = demfem::scene::build::build(&sc).unwrap();
        w.zones[0].source = demfem::world::Source::Held(10e6);
        demfem::step::prime(&mut w);
        demfem::step::Stepper::new().advance(&mut w, 5e-5).unwrap();
        demfem::metrics::pieces(w.dem.as_ref().unwrap(), None)
            .iter()
            .filter(|p| !p.main)
            .map(|p| p.particles)
            .collect()
    };
    let mut seen = vec![];
    for min in [1u64, 2, 3, 10, 1_000_000] {
        let fmu = Fmu::new(&res, &tok);
        for name in [
            "material.concrete.tensileStrength",
            "material.concrete.shearStrength",
        ] {
            assert_eq!(fmu.set(&[vr_of(&table, name)], &[1e3]), OK);
        }
        set_min_particles(&fmu, min);
        fmu.init();
        assert_eq!(fmu.set(&[VR_INPUTS], &[10e6]), OK);
        assert_eq!(fmu.step(0.0, 5e-5).0, OK, "{}", fmu.log_text());
        let c = count(&fmu, vr_count);
        let want = sizes.iter().filter(|&&n| n as u64 >= min).count() as u64;
        seen.push((min, c, want));
        assert_eq!(c, want, "minParticles {min}: FMU {c}, pieces {want}");
    }
    println!("fragments.count by minParticles (FMU, reference pieces): {seen:?}");
    assert!(seen[0].1 > seen[4].1, "minParticles must matter here");
}

/// Suction is applied as a load: with bulk viscosity off, the bar of bar_wave is linear elastic
/// and every operation of a subcycle is linear in the load, and IEEE negation is exact, so the
/// response to −p is bit for bit the negation of the response to +p (monitor displacement and
/// zone motion); the zone moves inward (negative normal displacement) under +p and outward
/// under suction.
#[test]
fn suction_is_applied_as_the_exact_negative_of_pressure() {
    let text = example("bar_wave").replacen(
        "[solver]\n",
        "[solver]\nbulk_viscosity = { linear = 0.0, quadratic = 0.0 }\n",
        1,
    );
    assert!(text.contains("bulk_viscosity"));
    let table = table_of(&text);
    let (res, tok) = resources_with("suction", &text);
    let run = |p: f64| {
        let fmu = Fmu::new(&res, &tok);
        fmu.init();
        assert_eq!(fmu.set(&[VR_INPUTS], &[p]), OK);
        let mut t = 0.0;
        for _ in 0..5 {
            let (s, _, last) = fmu.step(t, 2e-6);
            assert_eq!(s, OK, "{}", fmu.log_text());
            t = last;
        }
        let names: Vec<&str> = table
            .vars
            .iter()
            .filter(|v| v.causality == Causality::Output)
            .map(|v| v.name.as_str())
            .collect();
        let out = fmu.outputs(&table);
        let at = |n: &str| out[names.iter().position(|x| *x == n).unwrap()];
        (
            at("monitor.mid.displacement.x"),
            at("load.end.normalDisplacement"),
        )
    };
    let (up, zp) = run(5e4);
    let (us, zs) = run(-5e4);
    assert!(
        zp < 0.0 && zs > 0.0,
        "inward under pressure {zp}, outward under suction {zs}"
    );
    assert_eq!(zs.to_bits(), (-zp).to_bits(), "zone: {zs} vs {zp}");
    // (== rather than bits here: at a point the wave has not reached both are ±0.)
    assert_eq!(us, -up, "monitor: {us} vs {up}");
}

/// A wrong nValues is refused with fmi3Error and a message, reads or writes nothing, and does
/// not put the instance in its Error mode (README "Wrong nValues").
#[test]
fn a_wrong_n_values_is_refused_without_entering_the_error_mode() {
    let text = example("box_pulse");
    let (res, tok) = resources_with("nvalues", &text);
    let fmu = Fmu::new(&res, &tok);
    fmu.init();
    assert_eq!(fmu.set(&[VR_INPUTS], &[1e6]), OK);
    let (s, v) = fmu.get(&[VR_TIME, VR_INPUTS], 3);
    assert_eq!(s, ERROR);
    assert!(v.iter().all(|x| x.is_nan()), "nothing written: {v:?}");
    assert!(
        fmu.log_text()
            .contains("fmi3GetFloat64: nValues = 3 but the 2 value references hold 2 values"),
        "{}",
        fmu.log_text()
    );
    // SAFETY: arrays of the lengths given (1 reference, 2 values).
    let s = unsafe { fmi3SetFloat64(fmu.inst, [VR_INPUTS].as_ptr(), 1, [2e6, 3e6].as_ptr(), 2) };
    assert_eq!(s, ERROR);
    assert_eq!(fmu.get_u64(&[VR_SUBSTEPS], 2).0, ERROR);
    // Still in step mode, nothing changed: the input is 1e6 and the FMU steps.
    assert_eq!(fmu.get(&[VR_INPUTS], 1), (OK, vec![1e6]));
    assert_eq!(fmu.step(0.0, 1e-5).0, OK, "{}", fmu.log_text());
    assert!(fmu.get_u64(&[VR_SUBSTEPS], 1).1[0] >= 1);
}

/// Monitor outputs are scalars `.x`, `.y` (`.z` in 3D) at 2100 + 3 m + axis, and equal the
/// world's monitor displacement; counts are UInt64 outputs.
#[test]
fn monitors_are_scalars_and_counts_are_uint64() {
    let text = example("bar_wave");
    let table = table_of(&text);
    let x = table.by_name("monitor.mid.displacement.x").expect(".x");
    let y = table.by_name("monitor.mid.displacement.y").expect(".y");
    assert_eq!((x.vr, y.vr), (VR_MONITORS, VR_MONITORS + 1));
    assert!(table.by_name("monitor.mid.displacement").is_none());
    for n in [
        "fragments.count",
        "solver.substeps",
        "solver.particles",
        "solver.elements",
    ] {
        assert_eq!(table.by_name(n).unwrap().ty, Type::UInt64, "{n}");
    }
    let (res, tok) = resources_with("monitor_scalars", &text);
    let fmu = Fmu::new(&res, &tok);
    fmu.init();
    assert_eq!(fmu.set(&[VR_INPUTS], &[1e7]), OK);
    let mut t = 0.0;
    for _ in 0..10 {
        t = fmu.step(t, 2e-6).2;
    }
    // The pulse has not reached the middle of the 1 m bar (c ≈ 5 km/s, 20 µs ≈ 0.1 m).
    let (s, v) = fmu.get(&[x.vr, y.vr], 2);
    assert_eq!(s, OK);
    assert_eq!(v, vec![0.0, 0.0]);
    let (s, n) = fmu.get_u64(&[VR_OUTPUTS + 16], 1);
    assert_eq!((s, n[0] > 0), (OK, true), "solver.elements");
}

/// Non-ASCII names give valid structured names (`_` for each other character), the
/// description keeps the original, and two names that map to one are refused.
#[test]
fn non_ascii_material_names_are_sanitized() {
    let text = example("lattice_wave").replace("\"concrete\"", "\"béton\"");
    assert!(text.contains("béton"));
    let t = table_of(&text);
    let v = t
        .by_name("material.b_ton.tensileStrength")
        .expect("sanitized");
    assert!(v.description.contains("béton"), "{}", v.description);
    assert!(t.vars.iter().all(|v| v.name.is_ascii()));
    assert_eq!(demfem::fmi::variables::element("été 1"), "'_t_ 1'");
    assert_eq!(demfem::fmi::variables::element("a'b"), "'a\\'b'");
}

/// Issue 22.1: the energy guards follow the physics, not the step count. A pressure held by the
/// importer at 0 until 20 µs, then ramped (1 µs communication steps, as FMPy would set it at
/// each left point) to 100 MPa, stays on through the bar's transit: every step is fmi3OK (a
/// stable linear bar balances to round-off) and the balance output stays at round-off
/// (docs/verification.md §1.6: the shadow balance is exact for linear undamped systems; the bulk
/// viscosity's work is booked; 1e-6 leaves 10 orders of margin over 1e-16 and is 5e4 below the
/// guard's 0.05 that stopped this run before).
#[test]
fn a_late_ramp_through_the_fmu_is_not_a_false_stop() {
    let text = example("bar_wave");
    let table = table_of(&text);
    let (res, tok) = resources_with("late_ramp", &text);
    let fmu = Fmu::new(&res, &tok);
    fmu.init();
    // Scalar outputs come first, in SCALAR_OUTPUTS order.
    let balance = table
        .vars
        .iter()
        .filter(|v| v.causality == Causality::Output)
        .position(|v| v.name == "energy.balanceError")
        .expect("balance output");
    let h = 1e-6;
    for k in 0..150 {
        let t = k as f64 * h;
        let p = (100e6 * (t - 20e-6) / 40e-6).clamp(0.0, 100e6);
        assert_eq!(fmu.set(&[VR_INPUTS], &[p]), OK);
        let (s, _, _) = fmu.step(t, h);
        assert_eq!(s, OK, "step {k} at t = {t:e} s: {}", fmu.log_text());
        let out = fmu.outputs(&table);
        assert!(
            out[balance].abs() < 1e-6,
            "step {k}: balance {}",
            out[balance]
        );
    }
}
