//! The safe FMU instance between the C shell ([`super::api`]) and the model (scene, world,
//! stepper): the Co-Simulation state machine, variable access through the [`Table`], loading
//! the scene, communication steps with subcycling and intermediate update, FMU states.
//!
//! The modes and the table of the calls allowed in each are in [`super::mode`].
//!
//! Two kinds of FMU share the binary: a structure FMU (`resources/scene.toml`: the solver) and
//! a load FMU (`resources/load.toml`: pressures as functions of time), [`Kind`].
//!
//! Outputs are computed when read, once per communication step: the cheap columns on the first
//! read after a step, the fragment columns (a union–find) on the first read of one of them
//! ([`crate::outputs::Row`]). The rollback copy of a step reuses its buffers.
//!
//! The instance is reached through shared references only: the importer may call back into it
//! from the intermediate-update callback while `fmi3DoStep` runs, so the parts such a call may
//! touch (mode, inputs, logger) sit in cells apart from the core that the step holds.

use super::logging::{Category, Logger};
use super::mode::{self, Call, Failure, Mode, Res};
use super::rollback::Rollback;
use super::state::{Snapshot, Value};
use super::sys::{
    fmi3Boolean, fmi3Float64, fmi3InstanceEnvironment, fmi3IntermediateUpdateCallback,
};
use super::variables::{Binding, Causality, Table, Type, Var};
use crate::load::field::LoadField;
use crate::outputs::{self, Row};
use crate::scene::{build, Scene};
use crate::step::Stepper;
use crate::world::World;
use std::cell::{Cell, RefCell, RefMut};
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

/// The importer's intermediate-update callback.
pub struct Intermediate {
    callback: unsafe extern "C" fn(
        fmi3InstanceEnvironment,
        fmi3Float64,
        fmi3Boolean,
        fmi3Boolean,
        fmi3Boolean,
        fmi3Boolean,
        *mut fmi3Boolean,
        *mut fmi3Float64,
    ),
    env: fmi3InstanceEnvironment,
}

impl Intermediate {
    /// Wraps a callback; None for NULL.
    pub fn new(
        callback: fmi3IntermediateUpdateCallback,
        env: fmi3InstanceEnvironment,
    ) -> Option<Self> {
        callback.map(|callback| Intermediate { callback, env })
    }

    /// Calls it at `t` (a subcycle boundary, before the next subcycle): inputs may be set, outputs
    /// may not be read. Returns (earlyReturnRequested, earlyReturnTime).
    fn call(&self, t: f64, can_return_early: bool) -> (bool, f64) {
        let mut requested: fmi3Boolean = false;
        let mut at: fmi3Float64 = t;
        // SAFETY: the importer handed this callback and its environment to
        // fmi3InstantiateCoSimulation, valid until fmi3FreeInstance (FMI 3.0 §4.2.1); the two
        // out-pointers point to locals that live through the call.
        unsafe {
            (self.callback)(
                self.env,
                t,
                true,
                false,
                true,
                can_return_early,
                &mut requested,
                &mut at,
            )
        };
        (requested, at)
    }
}

/// What fmi3InstantiateCoSimulation hands the safe layer.
pub struct Setup {
    /// instanceName.
    pub name: String,
    /// instantiationToken.
    pub token: String,
    /// resourcePath, None when NULL.
    pub resources: Option<PathBuf>,
    /// eventModeUsed.
    pub event_mode_used: bool,
    /// earlyReturnAllowed.
    pub early_return_allowed: bool,
    /// requiredIntermediateVariables.
    pub required_intermediate: Vec<u32>,
    /// intermediateUpdate.
    pub intermediate: Option<Intermediate>,
}

/// What an FMU of this binary models.
enum Kind {
    /// A structure FMU: the solver on a scene.
    Solver(Box<Scene>),
    /// A load FMU: pressures and impulses as functions of time.
    Load(Box<LoadField>),
}

/// A built world and the stepper that advances it.
struct Solver {
    world: World,
    stepper: Stepper,
}

/// The built model.
enum Model {
    /// The solver: a built world and the stepper that advances it (boxed: a world is large).
    Solver(Box<Solver>),
    /// A load FMU: the time and the zones' histories (made from the charge parameters).
    Load {
        time: f64,
        zones: Vec<crate::load::field::ZoneLoad>,
    },
}

impl Model {
    fn time(&self) -> f64 {
        match self {
            Model::Solver(s) => s.world.time,
            Model::Load { time, .. } => *time,
        }
    }
}

/// Everything a communication step holds.
struct Core {
    params: BTreeMap<u32, Value>,
    model: Option<Model>,
    /// The output row of the model's current state, computed on demand.
    outputs: Row,
    /// The rollback of a failed step: a checkpoint of the world and the steps since.
    rollback: Rollback,
    start_time: f64,
    stop_time: Option<f64>,
}

impl Core {
    fn new(params: BTreeMap<u32, Value>) -> Self {
        Core {
            params,
            model: None,
            outputs: Row::default(),
            rollback: Rollback::default(),
            start_time: 0.0,
            stop_time: None,
        }
    }

    /// The time of the model, or the start time before it is built.
    fn time(&self) -> f64 {
        self.model.as_ref().map_or(self.start_time, Model::time)
    }
}

/// What fmi3DoStep reports on success.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct StepOutcome {
    /// The step ended before t + h (early return).
    pub early_return: bool,
    /// The time reached.
    pub last_successful_time: f64,
}

/// Magic number of a live instance.
const TAG: u64 = 0x6465_6d66_656d_4931;

/// One FMU instance.
pub struct Instance {
    tag: u64,
    name: String,
    /// The importer's logger.
    pub log: Logger,
    token: String,
    kind: Kind,
    /// Lower bound of the input pressures: −ambient (Pa).
    min_pressure: f64,
    table: Table,
    intermediate: Option<Intermediate>,
    early_return_allowed: bool,
    mode: Cell<Mode>,
    inputs: RefCell<Vec<f64>>,
    core: RefCell<Core>,
}

/// The path of the packaged scene under `resources`.
pub fn scene_path(resources: &Path) -> PathBuf {
    resources.join("scene.toml")
}

/// The path of a load FMU's field under `resources` (`demfem package-load`).
pub fn load_path(resources: &Path) -> PathBuf {
    resources.join("load.toml")
}

impl Instance {
    /// fmi3InstantiateCoSimulation: reads the scene from `resources`, checks the token, builds
    /// the variable table (the scene is built into a world later, on leaving initialization).
    pub fn new(setup: Setup, log: Logger) -> Result<Instance, String> {
        if setup.event_mode_used {
            return Err(
                "eventModeUsed = true, but this FMU has no event mode (hasEventMode=\"false\")"
                    .into(),
            );
        }
        let resources = setup.resources.clone().ok_or(
            "resourcePath is NULL: this FMU reads its scene from resources/scene.toml and needs the path of the extracted resources folder",
        )?;
        let lpath = load_path(&resources);
        if lpath.is_file() {
            return Self::new_load(setup, log, &lpath);
        }
        let path = scene_path(&resources);
        let text = std::fs::read_to_string(&path)
            .map_err(|e| format!("cannot read the scene {}: {e}", path.display()))?;
        let token = super::token::token(&text);
        if setup.token != token {
            return Err(format!(
                "the instantiation token {} does not match the scene {} (its token is {token}): modelDescription.xml and resources/ come from different packagings or solver versions",
                setup.token,
                path.display()
            ));
        }
        let scene = Scene::parse(&text, &path).map_err(|e| e.to_string())?;
        let table = Table::new(&scene);
        table.check()?;
        for vr in &setup.required_intermediate {
            match table.get(*vr) {
                Some(v) if v.causality == Causality::Input => {}
                Some(v) => log.log(
                    Category::Warning,
                    &format!("requiredIntermediateVariables: {} is not an input; only inputs can be set during intermediate update, outputs are computed once per communication step", v.name),
                ),
                None => return Err(format!("requiredIntermediateVariables: no variable has value reference {vr}")),
            }
        }
        let inputs = vec![0.0; scene.zones.len()];
        let core = Core::new(start_parameters(&table));
        log.log(
            Category::Events,
            &format!(
                "instantiated {} for scene \"{}\" ({} variables, intermediate update {})",
                setup.name,
                scene.scene.name,
                table.vars.len(),
                if setup.intermediate.is_some() {
                    "on"
                } else {
                    "off"
                }
            ),
        );
        Ok(Instance {
            tag: TAG,
            name: setup.name,
            log,
            token,
            min_pressure: -scene.scene.ambient(),
            kind: Kind::Solver(Box::new(scene)),
            table,
            intermediate: setup.intermediate,
            early_return_allowed: setup.early_return_allowed,
            mode: Cell::new(Mode::Instantiated),
            inputs: RefCell::new(inputs),
            core: RefCell::new(core),
        })
    }

    /// fmi3InstantiateCoSimulation of a load FMU: reads the field, checks the token.
    fn new_load(setup: Setup, log: Logger, path: &Path) -> Result<Instance, String> {
        let text = std::fs::read_to_string(path)
            .map_err(|e| format!("cannot read the load field {}: {e}", path.display()))?;
        let token = super::token::token(&text);
        if setup.token != token {
            return Err(format!(
                "the instantiation token {} does not match the load field {} (its token is {token})",
                setup.token,
                path.display()
            ));
        }
        let field = LoadField::parse(&text).map_err(|e| format!("{}: {e}", path.display()))?;
        let table = Table::for_load(&field);
        table.check()?;
        log.log(
            Category::Events,
            &format!(
                "instantiated load FMU {} for scene \"{}\" ({} zones, from {})",
                setup.name,
                field.scene,
                field.zones.len(),
                field.source
            ),
        );
        let core = Core::new(start_parameters(&table));
        Ok(Instance {
            tag: TAG,
            name: setup.name,
            log,
            token,
            kind: Kind::Load(Box::new(field)),
            min_pressure: 0.0,
            table,
            // A load FMU has no inputs to refresh: it never calls back.
            intermediate: None,
            early_return_allowed: setup.early_return_allowed,
            mode: Cell::new(Mode::Instantiated),
            inputs: RefCell::new(vec![]),
            core: RefCell::new(core),
        })
    }

    /// The output row of the model in `core` (built), with the fragment columns when
    /// `fragments` is set.
    fn row<'a>(&self, core: &'a mut Core, fragments: bool) -> Res<&'a [f64]> {
        let Core { model, outputs, .. } = core;
        match (model, &self.kind) {
            (Some(Model::Solver(s)), _) => Ok(outputs.get(&s.world, fragments)),
            (Some(Model::Load { time, zones }), Kind::Load(_)) => {
                if outputs.complete().is_none() {
                    // Pressures, then impulses.
                    let mut r: Vec<f64> = zones.iter().map(|z| z.pressure(*time)).collect();
                    r.extend(zones.iter().map(|z| z.impulse(*time)));
                    *outputs = Row::from_values(r);
                }
                Ok(outputs.complete().unwrap_or(&[]))
            }
            _ => Err(Failure::error("internal: no model built")),
        }
    }

    /// Whether this looks like a live instance (the shell checks pointers with it).
    pub fn is_live(&self) -> bool {
        self.tag == TAG
    }

    /// Marks the instance dead (just before it is freed).
    pub fn kill(&mut self) {
        self.tag = 0;
    }

    /// instanceName.
    pub fn name(&self) -> &str {
        &self.name
    }

    /// The instantiation token.
    pub fn token(&self) -> &str {
        &self.token
    }

    /// The variable table.
    pub fn table(&self) -> &Table {
        &self.table
    }

    /// The current mode.
    pub fn mode(&self) -> Mode {
        self.mode.get()
    }

    /// Enters the Error mode (the shell does so for every fmi3Error).
    pub fn fail(&self) {
        self.mode.set(Mode::Error);
    }

    /// Checks that `call` (named `f` in messages) is allowed in the current mode.
    pub fn check(&self, call: Call) -> Res<()> {
        mode::check(call, self.mode.get())
    }

    fn core(&self) -> Res<RefMut<'_, Core>> {
        self.core
            .try_borrow_mut()
            .map_err(|_| Failure::error("the instance is busy in fmi3DoStep (called from the intermediate-update callback?)"))
    }

    fn var(&self, vr: u32, ty: Type) -> Res<&Var> {
        let v = self
            .table
            .get(vr)
            .ok_or_else(|| Failure::error(format!("no variable has value reference {vr}")))?;
        if v.ty != ty {
            return Err(Failure::error(format!(
                "{} (value reference {vr}) is of type {:?}, not {ty:?}",
                v.name, v.ty
            )));
        }
        Ok(v)
    }

    /// fmi3SetDebugLogging.
    pub fn set_debug_logging(&self, on: bool, categories: &[String]) -> Res<()> {
        self.check(Call::SetDebugLogging)?;
        self.log
            .set_debug_logging(on, categories)
            .map_err(Failure::error)
    }

    /// fmi3EnterInitializationMode (the tolerance is not used: the solver is explicit).
    pub fn enter_initialization_mode(&self, start_time: f64, stop_time: Option<f64>) -> Res<()> {
        self.check(Call::EnterInitializationMode)?;
        if !start_time.is_finite() {
            return Err(Failure::error(format!(
                "startTime must be finite, got {start_time}"
            )));
        }
        if let Some(stop) = stop_time {
            if !(stop.is_finite() && stop >= start_time) {
                return Err(Failure::error(format!(
                    "stopTime must be finite and ≥ startTime = {start_time}, got {stop}"
                )));
            }
        }
        let mut core = self.core()?;
        core.start_time = start_time;
        core.stop_time = stop_time;
        match &mut core.model {
            Some(Model::Solver(s)) => s.world.time = start_time,
            Some(Model::Load { time, .. }) => *time = start_time,
            None => {}
        }
        core.outputs.invalidate();
        self.mode.set(Mode::InitializationMode);
        Ok(())
    }

    /// fmi3ExitInitializationMode: builds the scene with the parameters applied.
    pub fn exit_initialization_mode(&self) -> Res<()> {
        self.check(Call::ExitInitializationMode)?;
        let mut core = self.core()?;
        self.load(&mut core)?;
        self.mode.set(Mode::StepMode);
        Ok(())
    }

    /// fmi3Terminate.
    pub fn terminate(&self) -> Res<()> {
        self.check(Call::Terminate)?;
        self.mode.set(Mode::Terminated);
        Ok(())
    }

    /// fmi3Reset: back to the state right after instantiation.
    pub fn reset(&self) -> Res<()> {
        self.check(Call::Reset)?;
        let mut core = self.core()?;
        *core = Core::new(start_parameters(&self.table));
        let n = self.inputs.borrow().len();
        *self.inputs.borrow_mut() = vec![0.0; n];
        self.log.reset();
        self.mode.set(Mode::Instantiated);
        Ok(())
    }

    /// The scene with the importer's parameter values, validated.
    fn scene_with_parameters(&self, params: &BTreeMap<u32, Value>) -> Res<Scene> {
        let Kind::Solver(scene) = &self.kind else {
            return Err(Failure::error("internal: no scene"));
        };
        let mut s = (**scene).clone();
        let mut changed = Vec::new();
        for (vr, val) in params {
            let Some(v) = self.table.get(*vr) else {
                continue;
            };
            if v.start != Some(value_f64(*val)) {
                changed.push(format!("{} = {}", v.name, value_f64(*val)));
            }
            match (v.binding, *val) {
                (Binding::DtSafety, Value::F64(x)) => s.solver.dt_safety = x,
                (Binding::SwitchRatio, Value::F64(x)) => s.solver.switch_ratio = x,
                (Binding::MinParticles, Value::U64(n)) => {
                    s.fragments.min_particles = usize::try_from(n)
                        .map_err(|_| Failure::error(format!("{} = {n} is too large", v.name)))?
                }
                (Binding::Trigger, Value::U64(n)) => {
                    s.solver.trigger = crate::coupling::trigger::Criterion::from_code(n)
                        .ok_or_else(|| {
                            Failure::error(format!(
                                "{} = {n}: expected 0 (tresca), 1 (rankine) or 2 (mohr_coulomb)",
                                v.name
                            ))
                        })?
                }
                (Binding::Strength { material, kind }, Value::F64(x)) => {
                    kind.set(&mut s.materials[material], x)
                }
                _ => {
                    return Err(Failure::error(format!(
                        "internal: parameter {} has a value of the wrong type",
                        v.name
                    )))
                }
            }
        }
        s.validate().map_err(|e| {
            let set = if changed.is_empty() {
                String::new()
            } else {
                format!(" (parameters set by the importer: {})", changed.join(", "))
            };
            Failure::error(format!("{e}{set}"))
        })?;
        Ok(s)
    }

    /// Builds the world (once; again after a parameter changed).
    fn load(&self, core: &mut Core) -> Res<()> {
        if core.model.is_some() {
            return Ok(());
        }
        core.outputs.invalidate();
        if let Kind::Load(_) = self.kind {
            let zones = self.load_zones(&core.params)?;
            core.model = Some(Model::Load {
                time: core.start_time,
                zones,
            });
            return Ok(());
        }
        let mut scene = self.scene_with_parameters(&core.params)?;
        // On one thread (RAYON_NUM_THREADS=1, or a one-core machine) the serial force loops,
        // as `demfem run --threads 1`: the parallel ones on a one-thread pool cost a quarter
        // more per subcycle for the same bits (docs/performance.md, FMU overhead).
        scene.solver.parallel &= rayon::current_num_threads() > 1;
        let (mut world, built) = build::build(&scene).map_err(|e| Failure::error(e.to_string()))?;
        for w in &built.warnings {
            self.log.log(Category::Warning, w);
        }
        world.time = core.start_time;
        self.apply_inputs(&mut world, &self.inputs.borrow())?;
        self.log.log(
            Category::Events,
            &format!(
                "scene \"{}\" built from {}: dimension {}, {} elements, {} particles, {} load zones, stable step {:.4e} s, step {:.4e} s",
                scene.scene.name,
                scene.path.display(),
                world.dim,
                world.elements(),
                world.particles(),
                world.zones.len(),
                world.stable_dt_raw(),
                world.step_size()
            ),
        );
        core.rollback.invalidate();
        core.model = Some(Model::Solver(Box::new(Solver {
            world,
            stepper: Stepper::new(),
        })));
        Ok(())
    }

    /// The zones' histories of a load FMU for the parameter values `params`: the packaged ones
    /// for a gauge field, made again from the `charge.*` parameters for a charge field. A bad
    /// charge (mass ≤ 0, centre inside the structure, scaled distance out of range without
    /// clamp) is refused with the reason; the instance stays in its mode.
    fn load_zones(&self, params: &BTreeMap<u32, Value>) -> Res<Vec<crate::load::field::ZoneLoad>> {
        let Kind::Load(field) = &self.kind else {
            return Err(Failure::error("internal: no load field"));
        };
        let Some(spec) = &field.charge else {
            return Ok(field.zones.clone());
        };
        let mut charge = spec.charge();
        for (vr, val) in params {
            let Some(v) = self.table.get(*vr) else {
                continue;
            };
            match (v.binding, *val) {
                (Binding::ChargeMass, Value::F64(x)) => charge.mass = x,
                (Binding::ChargePosition { axis }, Value::F64(x)) => charge.position[axis] = x,
                (Binding::ChargeBurst, Value::U64(n)) => {
                    charge.burst = match n {
                        0 => crate::load::blast::Burst::FreeAir,
                        1 => crate::load::blast::Burst::Surface,
                        _ => {
                            return Err(Failure::refused(format!(
                                "charge.burst = {n}: expected 0 (free air) or 1 (surface burst)"
                            )))
                        }
                    }
                }
                _ => {
                    return Err(Failure::error(format!(
                        "internal: parameter {} has a value of the wrong type",
                        v.name
                    )))
                }
            }
        }
        if charge == spec.charge() {
            // The packaged charge: its histories are in the field already.
            return Ok(field.zones.clone());
        }
        let (f, warnings) = field.recharged(&charge).map_err(|e| {
            Failure::refused(format!(
                "{e}; the load FMU stays in its mode: set other charge parameters and try again"
            ))
        })?;
        for w in &warnings {
            self.log.log(Category::Warning, w);
        }
        self.log.log(
            Category::Events,
            &format!("load field made for {}", f.source),
        );
        Ok(f.zones)
    }

    fn apply_inputs(&self, world: &mut World, inputs: &[f64]) -> Res<()> {
        let Kind::Solver(scene) = &self.kind else {
            return Ok(());
        };
        for (z, p) in scene.zones.iter().zip(inputs) {
            world
                .set_pressure(&z.name, *p)
                .map_err(|e| Failure::error(format!("internal: {e}")))?;
        }
        Ok(())
    }

    /// The values of output variables `vars` (all outputs) into `put`, after building the
    /// model if it is not built yet (outputs read in initialization mode).
    fn read_outputs(&self, vars: &[&Var], mut put: impl FnMut(usize, f64)) -> Res<()> {
        let mut core = self.core()?;
        self.load(&mut core)?;
        let t = core.time();
        let fragments = vars.iter().any(|v| match v.binding {
            Binding::Output { column } => outputs::SCALARS.get(column).is_some_and(|s| s.fragments),
            _ => false,
        });
        let row = self.row(&mut core, fragments)?;
        for (k, v) in vars.iter().enumerate() {
            let Binding::Output { column } = v.binding else {
                continue;
            };
            let x = row[column];
            if !x.is_finite() {
                return Err(Failure::error(format!(
                    "internal: output {} is not finite ({x}) at t = {t:e} s; refusing to hand it out",
                    v.name
                )));
            }
            put(k, x);
        }
        Ok(())
    }

    /// Checks `nValues` of a get or set call: this FMU has scalar variables only, one value
    /// per value reference. A mismatch is refused (fmi3Error, the instance stays usable).
    fn check_n_values(vrs: usize, values: usize) -> Res<()> {
        if vrs == values {
            Ok(())
        } else {
            Err(Failure::refused(format!(
                "nValues = {values} but the {vrs} value references hold {vrs} values (every variable of this FMU is a scalar); nothing was read or written and the instance stays usable"
            )))
        }
    }

    /// fmi3GetFloat64: `out[k]` is the value of `vrs[k]`.
    pub fn get_f64(&self, vrs: &[u32], out: &mut [f64]) -> Res<()> {
        self.check(Call::Get)?;
        let vars: Vec<&Var> = vrs
            .iter()
            .map(|vr| self.var(*vr, Type::Float64))
            .collect::<Res<_>>()?;
        Self::check_n_values(vars.len(), out.len())?;
        let outs: Vec<&Var> = vars
            .iter()
            .copied()
            .filter(|v| v.causality == Causality::Output)
            .collect();
        if !outs.is_empty() {
            let at: Vec<usize> = (0..vars.len())
                .filter(|&k| vars[k].causality == Causality::Output)
                .collect();
            self.read_outputs(&outs, |k, x| out[at[k]] = x)?;
        }
        let core = self.core()?;
        for (v, o) in vars.iter().zip(out.iter_mut()) {
            match v.binding {
                Binding::Time => *o = core.time(),
                Binding::Pressure { zone } => *o = self.inputs.borrow()[zone],
                Binding::Output { .. } => {}
                _ => match core.params.get(&v.vr) {
                    Some(Value::F64(x)) => *o = *x,
                    _ => return Err(Failure::error(format!("internal: no value for {}", v.name))),
                },
            }
        }
        Ok(())
    }

    /// fmi3GetUInt64: `fragments.minParticles` and the four count outputs.
    pub fn get_u64(&self, vrs: &[u32], out: &mut [u64]) -> Res<()> {
        self.check(Call::Get)?;
        let vars: Vec<&Var> = vrs
            .iter()
            .map(|vr| self.var(*vr, Type::UInt64))
            .collect::<Res<_>>()?;
        Self::check_n_values(vars.len(), out.len())?;
        let outs: Vec<&Var> = vars
            .iter()
            .copied()
            .filter(|v| v.causality == Causality::Output)
            .collect();
        if !outs.is_empty() {
            let at: Vec<usize> = (0..vars.len())
                .filter(|&k| vars[k].causality == Causality::Output)
                .collect();
            // Counts are stored exactly in the f64 row (they are far below 2^53).
            self.read_outputs(&outs, |k, x| out[at[k]] = x as u64)?;
        }
        let core = self.core()?;
        for (v, o) in vars.iter().zip(out.iter_mut()) {
            if v.causality == Causality::Output {
                continue;
            }
            match core.params.get(&v.vr) {
                Some(Value::U64(n)) => *o = *n,
                _ => return Err(Failure::error(format!("internal: no value for {}", v.name))),
            }
        }
        Ok(())
    }

    /// Checks that variable `v` may be set now.
    fn settable(&self, v: &Var) -> Res<()> {
        let mode = self.mode.get();
        let ok = match v.causality {
            Causality::Parameter => matches!(mode, Mode::Instantiated | Mode::InitializationMode),
            Causality::Input => true,
            Causality::Output | Causality::Independent => false,
        };
        if ok {
            Ok(())
        } else {
            Err(Failure::error(match v.causality {
                Causality::Parameter => format!(
                    "{} is a fixed parameter: it can be set before fmi3ExitInitializationMode only (the scene is built with it), not in {mode:?}",
                    v.name
                ),
                c => format!("{} has causality {c:?} and cannot be set", v.name),
            }))
        }
    }

    /// fmi3SetFloat64: all values are checked first; on a bad one nothing is changed.
    pub fn set_f64(&self, vrs: &[u32], values: &[f64]) -> Res<()> {
        self.check(Call::Set)?;
        let vars: Vec<&Var> = vrs
            .iter()
            .map(|vr| self.var(*vr, Type::Float64))
            .collect::<Res<_>>()?;
        Self::check_n_values(vars.len(), values.len())?;
        for (v, x) in vars.iter().zip(values) {
            self.settable(v)?;
            match v.causality {
                Causality::Input if !(x.is_finite() && *x >= self.min_pressure) => {
                    return Err(Failure::refused(format!(
                        "{}: {x} Pa refused: an input pressure is a gauge pressure, finite and >= -ambient = {} Pa; the input keeps its previous value and the instance stays usable",
                        v.name, self.min_pressure
                    )))
                }
                Causality::Parameter => {
                    let below = v.min.is_some_and(|m| *x < m);
                    let above = v.max.is_some_and(|m| *x > m);
                    if !x.is_finite() || below || above {
                        return Err(Failure::refused(format!(
                            "{}: {x} is outside its range [{}, {}]; the parameter keeps its value",
                            v.name,
                            v.min.map_or("-inf".into(), |m| m.to_string()),
                            v.max.map_or("inf".into(), |m| m.to_string())
                        )));
                    }
                }
                _ => {}
            }
        }
        let params: Vec<(u32, f64)> = vars
            .iter()
            .zip(values)
            .filter(|(v, _)| v.causality == Causality::Parameter)
            .map(|(v, x)| (v.vr, *x))
            .collect();
        if !params.is_empty() {
            let mut core = self.core()?;
            for (vr, x) in params {
                core.params.insert(vr, Value::F64(x));
            }
            // A world built early (outputs read in initialization mode) is rebuilt.
            core.model = None;
            core.outputs.invalidate();
        }
        let mut inputs = self
            .inputs
            .try_borrow_mut()
            .map_err(|_| Failure::error("internal: inputs busy"))?;
        for (v, x) in vars.iter().zip(values) {
            if let Binding::Pressure { zone } = v.binding {
                inputs[zone] = *x;
            }
        }
        Ok(())
    }

    /// fmi3SetUInt64.
    pub fn set_u64(&self, vrs: &[u32], values: &[u64]) -> Res<()> {
        self.check(Call::Set)?;
        let vars: Vec<&Var> = vrs
            .iter()
            .map(|vr| self.var(*vr, Type::UInt64))
            .collect::<Res<_>>()?;
        Self::check_n_values(vars.len(), values.len())?;
        for (v, n) in vars.iter().zip(values) {
            self.settable(v)?;
            let below = v.min.is_some_and(|m| (*n as f64) < m);
            let above = v.max.is_some_and(|m| (*n as f64) > m);
            if below || above {
                return Err(Failure::refused(format!(
                    "{}: {n} is outside its range [{}, {}]; the parameter keeps its value",
                    v.name,
                    v.min.map_or("0".into(), |m| m.to_string()),
                    v.max.map_or("inf".into(), |m| m.to_string())
                )));
            }
        }
        let mut core = self.core()?;
        for (v, n) in vars.iter().zip(values) {
            core.params.insert(v.vr, Value::U64(*n));
        }
        core.model = None;
        core.outputs.invalidate();
        Ok(())
    }

    /// Get or set of a type this FMU has no variable of: only an empty list succeeds.
    pub fn no_variables_of(&self, call: Call, type_name: &str, vrs: &[u32]) -> Res<()> {
        self.check(call)?;
        match vrs.first() {
            None => Ok(()),
            Some(vr) => Err(Failure::error(match self.table.get(*vr) {
                Some(v) => format!(
                    "{} (value reference {vr}) is of type {:?}, not {type_name}",
                    v.name, v.ty
                ),
                None => format!(
                    "no variable has value reference {vr} (this FMU has no {type_name} variables)"
                ),
            })),
        }
    }

    /// fmi3DoStep from `t` over `h`: subcycles with intermediate update; on a tripped guard
    /// the world is restored and fmi3Discard returned.
    pub fn do_step(&self, t: f64, h: f64) -> Res<StepOutcome> {
        self.check(Call::DoStep)?;
        let mut guard = self.core()?;
        let core = &mut *guard;
        let stop = core.stop_time;
        let model = core
            .model
            .as_mut()
            .ok_or_else(|| Failure::error("internal: no model in step mode"))?;
        let now = model.time();
        if !(h.is_finite() && h > 0.0) {
            return Err(Failure::error(format!(
                "communicationStepSize must be finite and > 0, got {h}"
            )));
        }
        if !(t.is_finite() && (t - now).abs() <= 1e-12 * t.abs().max(now.abs()).max(h)) {
            return Err(Failure::error(format!(
                "currentCommunicationPoint = {t} s is not the time of the FMU, {now} s (the end of the last step)"
            )));
        }
        if let Some(stop) = stop {
            if now + h > stop + 1e-12 * stop.abs().max(h) {
                return Err(Failure::error(format!(
                    "the step to {} s goes beyond the stop time {stop} s",
                    now + h
                )));
            }
        }
        core.outputs.invalidate();
        let (world, stepper) = match model {
            Model::Load { time, .. } => {
                // The importer's communication point is the time base: outputs at t + h exactly.
                *time = t + h;
                return Ok(StepOutcome {
                    early_return: false,
                    last_successful_time: t + h,
                });
            }
            Model::Solver(s) => {
                let Solver { world, stepper } = &mut **s;
                (world, stepper)
            }
        };
        {
            let inputs = self.inputs.borrow();
            // A checkpoint when due (the world as before the call), and this step's journal
            // entry; then the inputs.
            core.rollback
                .begin(world, h, &inputs, self.intermediate.is_some());
            self.apply_inputs(world, &inputs)?;
        }
        let rollback = &mut core.rollback;
        let t_end = now + h;
        let (mut aborted, mut early) = (false, false);
        let mut calls = 0u64;
        let result = stepper.advance_with(world, h, |world, tc| {
            let Some(cb) = &self.intermediate else {
                return true;
            };
            calls += 1;
            self.mode.set(Mode::IntermediateUpdateMode);
            let (requested, at) = cb.call(tc, self.early_return_allowed);
            if self.mode.get() == Mode::Error {
                aborted = true;
                return false;
            }
            self.mode.set(Mode::StepMode);
            let ok = match self.inputs.try_borrow() {
                Ok(p) => {
                    rollback.update(&p);
                    self.apply_inputs(world, &p).is_ok()
                }
                Err(_) => false,
            };
            if !ok {
                aborted = true;
                return false;
            }
            if requested && self.early_return_allowed && at < t_end {
                early = true;
                return false;
            }
            true
        });
        if aborted || result.is_err() {
            let replay = rollback.restore(world, stepper, |w, p| {
                self.apply_inputs(w, p).map_err(|f| f.message)
            });
            if let Err(m) = replay {
                return Err(Failure::error(format!(
                    "internal: the step from t = {t} s failed and the state of t = {t} s could not be restored ({m})"
                )));
            }
        } else {
            rollback.commit(world, early.then_some(calls));
        }
        if aborted {
            return Err(Failure::error(format!(
                "the step from t = {t} s was abandoned: a call inside the intermediate-update callback at subcycle {calls} failed; the state is that of t = {t} s"
            )));
        }
        if let Err(e) = result {
            return Err(Failure::discard(format!(
                "{e}; the step from t = {t} s over h = {h} s is discarded and the FMU is back at t = {t} s (retry with a smaller step, or lower solver.dtSafety)"
            )));
        }
        let reached = world.time;
        let substeps = world.last_substeps;
        if early {
            self.log.log(Category::Events, &format!("early return at t = {reached} s after {substeps} subcycles (requested by the importer)"));
        }
        if self.log.enabled(Category::Events) {
            self.log.log(
                Category::Events,
                &format!("step t = {t} s, h = {h} s: {substeps} subcycles, now t = {reached} s"),
            );
        }
        Ok(StepOutcome {
            early_return: early || reached < t_end - 1e-12 * h,
            last_successful_time: reached,
        })
    }

    /// Copies the instance's state (fmi3GetFMUState).
    pub fn snapshot(&self) -> Res<Snapshot> {
        self.check(Call::GetFmuState)?;
        let core = self.core()?;
        let (world, time) = match &core.model {
            Some(Model::Solver(s)) => (Some(s.world.clone()), None),
            Some(Model::Load { time, .. }) => (None, Some(*time)),
            None => (None, None),
        };
        Ok(Snapshot {
            mode: self.mode.get(),
            params: core.params.clone(),
            inputs: self.inputs.borrow().clone(),
            world,
            load_time: time,
            start_time: core.start_time,
            stop_time: core.stop_time,
        })
    }

    /// Restores a state (fmi3SetFMUState).
    pub fn restore(&self, s: &Snapshot) -> Res<()> {
        self.check(Call::SetFmuState)?;
        let load = matches!(self.kind, Kind::Load(_));
        let fits = match &s.world {
            Some(w) => {
                !load
                    && outputs::row_len(w.dim, w.monitors.len(), w.zones.len())
                        == self.table.row_len
            }
            None => load || s.load_time.is_none(),
        };
        if s.inputs.len() != self.inputs.borrow().len() || !fits {
            return Err(Failure::error(
                "the FMU state does not belong to this scene",
            ));
        }
        let mut core = self.core()?;
        core.params = s.params.clone();
        core.rollback.invalidate();
        core.model = match (&s.world, s.load_time) {
            (Some(world), _) => Some(Model::Solver(Box::new(Solver {
                world: world.clone(),
                stepper: Stepper::new(),
            }))),
            (None, Some(time)) => Some(Model::Load {
                time,
                zones: self.load_zones(&s.params)?,
            }),
            (None, None) => None,
        };
        core.outputs.invalidate();
        core.start_time = s.start_time;
        core.stop_time = s.stop_time;
        *self.inputs.borrow_mut() = s.inputs.clone();
        self.mode.set(s.mode);
        self.log.log(
            Category::Events,
            &format!("FMU state restored ({:?}, t = {} s)", s.mode, s.time()),
        );
        Ok(())
    }
}

fn start_parameters(table: &Table) -> BTreeMap<u32, Value> {
    table
        .vars
        .iter()
        .filter(|v| v.causality == Causality::Parameter)
        .map(|v| {
            let s = v.start.unwrap_or(0.0);
            (
                v.vr,
                if v.ty == Type::UInt64 {
                    Value::U64(s as u64)
                } else {
                    Value::F64(s)
                },
            )
        })
        .collect()
}

fn value_f64(v: Value) -> f64 {
    match v {
        Value::F64(x) => x,
        Value::U64(n) => n as f64,
    }
}
