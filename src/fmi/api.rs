//! The C API: all 75 functions of `fmi3Functions.h`, hand-written, with the committed C types
//! of [`super::sys`] and a compile-time check of each against its `fmi3…TYPE` typedef.
//!
//! This shell only turns C arguments into Rust values (NULL checks, arrays into slices, C
//! strings into `String`s) and hands them to [`Instance`]; every body runs inside
//! `catch_unwind`, so no panic reaches the importer: a panic is logged and answered with
//! fmi3Error (the instance then is in its Error mode), or fmi3Fatal if even that failed.
//! Failures are logged under the category of their status, prefixed with the function's name;
//! every fmi3Error moves the instance to Error, except a refused value (a wrong `nValues` on a
//! get or set, a NaN, infinite or below −ambient input pressure, an out-of-range parameter):
//! that call returns fmi3Error and logs why, changes nothing, and the instance stays usable in
//! its mode.
//!
//! Supported: everything Co-Simulation needs (instantiation, initialization, Float64 and
//! UInt64 get/set, DoStep with intermediate update and early return, Terminate, Reset, FMU
//! state get/set/free/serialize/deserialize, debug logging). Get/set of the other types succeed
//! for an empty list (this FMU has no such variables). The rest (Model Exchange, Scheduled
//! Execution, event and configuration modes, clocks, derivatives, dependencies) logs that it is
//! not supported and returns fmi3Error; the two other instantiation functions return NULL.
//!
//! # Safety
//!
//! The functions are `unsafe`: they trust the importer to keep the calling contract of the FMI
//! 3.0 standard (instance and state pointers that this library returned and that are not freed,
//! arrays of the lengths given, NUL-terminated strings, callbacks valid until
//! fmi3FreeInstance). Within that contract they validate everything else.

#![deny(unsafe_op_in_unsafe_fn)]
// The safety contract of every function is the one stated for the module (the standard's).
#![allow(clippy::missing_safety_doc)]

use super::instance::{Instance, Intermediate, Setup};
use super::logging::{Category, Logger};
use super::mode::{Call, Failure, Res, Status};
use super::state::{self, FmuState};
use super::sys::*;
use std::ffi::{c_char, CStr};
use std::panic::{catch_unwind, AssertUnwindSafe};
use std::path::PathBuf;

fn c_status(s: Status) -> fmi3Status {
    match s {
        Status::Ok => fmi3Status_fmi3OK,
        Status::Warning => fmi3Status_fmi3Warning,
        Status::Discard => fmi3Status_fmi3Discard,
        Status::Error => fmi3Status_fmi3Error,
        Status::Fatal => fmi3Status_fmi3Fatal,
    }
}

fn panic_message(p: &(dyn std::any::Any + Send)) -> String {
    if let Some(s) = p.downcast_ref::<&str>() {
        s.to_string()
    } else if let Some(s) = p.downcast_ref::<String>() {
        s.clone()
    } else {
        "(no message)".into()
    }
}

/// The instance behind `ptr`, if it is one.
///
/// # Safety
/// `ptr` is NULL or a pointer returned by [`fmi3InstantiateCoSimulation`] and not yet freed.
unsafe fn instance_ref<'a>(ptr: fmi3Instance) -> Option<&'a Instance> {
    if ptr.is_null() {
        return None;
    }
    // SAFETY: by the contract above `ptr` came from Box::into_raw(Box<Instance>) and is live;
    // the instance is only ever reached through shared references (its mutable parts are cells).
    let inst = unsafe { &*(ptr as *const Instance) };
    inst.is_live().then_some(inst)
}

/// Runs `body` on the instance behind `ptr`, inside catch_unwind; logs a failure under the
/// name `f` and enters the Error mode on fmi3Error.
fn with_instance(
    ptr: fmi3Instance,
    f: &str,
    body: impl FnOnce(&Instance) -> Res<Status>,
) -> fmi3Status {
    // SAFETY: the importer passes a pointer this library returned (module contract).
    let Some(inst) = (unsafe { instance_ref(ptr) }) else {
        return fmi3Status_fmi3Error;
    };
    let r = catch_unwind(AssertUnwindSafe(|| match body(inst) {
        Ok(s) => c_status(s),
        Err(fail) => {
            if fail.status >= Status::Error && fail.enters_error {
                inst.fail();
            }
            inst.log
                .log(fail.category(), &format!("{f}: {}", fail.message));
            c_status(fail.status)
        }
    }));
    match r {
        Ok(s) => s,
        Err(p) => {
            let msg = panic_message(p.as_ref());
            let logged = catch_unwind(AssertUnwindSafe(|| {
                inst.fail();
                inst.log.log(
                    Category::Error,
                    &format!("{f}: internal error (panic: {msg}); the instance is in its Error mode: call fmi3Reset or fmi3SetFMUState to go on"),
                );
            }));
            if logged.is_ok() {
                fmi3Status_fmi3Error
            } else {
                fmi3Status_fmi3Fatal
            }
        }
    }
}

/// A not-supported function: logs and returns fmi3Error.
fn unsupported(ptr: fmi3Instance, f: &str, why: &str) -> fmi3Status {
    with_instance(ptr, f, |_| {
        Err(Failure::error(format!("not supported by this FMU ({why})")))
    })
}

const NO_ME: &str = "it implements Co-Simulation only";
const NO_EVENTS: &str = "it has no event mode: hasEventMode=\"false\"";
const NO_CONFIG: &str = "it has no structural parameters, hence no configuration mode";
const NO_CLOCKS: &str = "it has no clocks";

/// A slice over a C array of `n` elements; `n == 0` needs no pointer.
///
/// # Safety
/// When `n > 0` and `p` is not NULL, `p` points to `n` initialised elements that stay valid
/// and unmodified for `'a`.
unsafe fn slice<'a, T>(p: *const T, n: usize, what: &str) -> Res<&'a [T]> {
    if n == 0 {
        return Ok(&[]);
    }
    if p.is_null() {
        return Err(Failure::error(format!(
            "{what} is NULL but has {n} elements"
        )));
    }
    // SAFETY: p is non-NULL and points to n elements (contract above).
    Ok(unsafe { std::slice::from_raw_parts(p, n) })
}

/// A mutable slice over a C array of `n` elements; `n == 0` needs no pointer.
///
/// # Safety
/// When `n > 0` and `p` is not NULL, `p` points to `n` writable elements that nothing else
/// accesses for `'a`.
unsafe fn slice_mut<'a, T>(p: *mut T, n: usize, what: &str) -> Res<&'a mut [T]> {
    if n == 0 {
        return Ok(&mut []);
    }
    if p.is_null() {
        return Err(Failure::error(format!(
            "{what} is NULL but has {n} elements"
        )));
    }
    // SAFETY: p is non-NULL and points to n writable elements (contract above).
    Ok(unsafe { std::slice::from_raw_parts_mut(p, n) })
}

/// A C string as a Rust string; None for NULL.
///
/// # Safety
/// `p` is NULL or a NUL-terminated string valid for the call.
unsafe fn string(p: fmi3String) -> Option<String> {
    if p.is_null() {
        None
    } else {
        // SAFETY: non-NULL and NUL-terminated (contract above).
        Some(unsafe { CStr::from_ptr(p) }.to_string_lossy().into_owned())
    }
}

/// The state behind `p`.
///
/// # Safety
/// `p` is NULL or a state this library returned and that is not yet freed.
unsafe fn state_ref<'a>(p: fmi3FMUState) -> Res<&'a FmuState> {
    if p.is_null() {
        return Err(Failure::error("FMUState is NULL"));
    }
    // SAFETY: p came from Box::into_raw(Box<FmuState>) and is live (contract above).
    let s = unsafe { &*(p as *const FmuState) };
    if s.is_live() {
        Ok(s)
    } else {
        Err(Failure::error("FMUState is not a live state of this FMU"))
    }
}

/// Stores `snapshot` in `*slot`: a new state when it is NULL, else into the existing one.
///
/// # Safety
/// `slot` is non-NULL and points to an fmi3FMUState that is NULL or a live state of this
/// library that nothing else accesses during the call.
unsafe fn store_state(slot: *mut fmi3FMUState, snapshot: state::Snapshot) -> Res<()> {
    // SAFETY: slot is a valid pointer (contract above).
    let cur = unsafe { *slot };
    if cur.is_null() {
        // SAFETY: as above; the new state is owned by the importer until fmi3FreeFMUState.
        unsafe { *slot = Box::into_raw(Box::new(FmuState::new(snapshot))) as fmi3FMUState };
    } else {
        // SAFETY: cur is one of this library's states, checked live first, and nothing else
        // accesses it during the call (contract above).
        let s = unsafe {
            state_ref(cur)?;
            &mut *(cur as *mut FmuState)
        };
        s.replace(snapshot);
    }
    Ok(())
}

// ------------------------------------------------------------------------------------------
// Common functions
// ------------------------------------------------------------------------------------------

/// fmi3GetVersion: "3.0".
#[no_mangle]
pub unsafe extern "C" fn fmi3GetVersion() -> *const c_char {
    fmi3Version.as_ptr() as *const c_char
}
const _: fmi3GetVersionTYPE = Some(fmi3GetVersion);

/// fmi3SetDebugLogging.
#[no_mangle]
pub unsafe extern "C" fn fmi3SetDebugLogging(
    instance: fmi3Instance,
    logging_on: fmi3Boolean,
    n_categories: usize,
    categories: *const fmi3String,
) -> fmi3Status {
    with_instance(instance, "fmi3SetDebugLogging", |inst| {
        // SAFETY: categories holds nCategories strings (FMI 3.0 §2.3.1).
        let cats = unsafe { slice(categories, n_categories, "categories")? };
        let mut names = Vec::with_capacity(cats.len());
        for &c in cats {
            // SAFETY: each entry is a NUL-terminated string or NULL.
            names.push(unsafe { string(c) }.ok_or_else(|| Failure::error("a category is NULL"))?);
        }
        inst.set_debug_logging(logging_on, &names)
            .map(|_| Status::Ok)
    })
}
const _: fmi3SetDebugLoggingTYPE = Some(fmi3SetDebugLogging);

/// fmi3InstantiateModelExchange: not supported, returns NULL.
#[no_mangle]
pub unsafe extern "C" fn fmi3InstantiateModelExchange(
    _instance_name: fmi3String,
    _instantiation_token: fmi3String,
    _resource_path: fmi3String,
    _visible: fmi3Boolean,
    logging_on: fmi3Boolean,
    instance_environment: fmi3InstanceEnvironment,
    log_message: fmi3LogMessageCallback,
) -> fmi3Instance {
    let _ = catch_unwind(|| {
        Logger::new(log_message, instance_environment, logging_on).log(
            Category::Error,
            &format!("fmi3InstantiateModelExchange: not supported by this FMU ({NO_ME})"),
        )
    });
    std::ptr::null_mut()
}
const _: fmi3InstantiateModelExchangeTYPE = Some(fmi3InstantiateModelExchange);

/// fmi3InstantiateCoSimulation: reads and checks the scene in `resourcePath`; NULL on failure
/// (logged).
#[no_mangle]
pub unsafe extern "C" fn fmi3InstantiateCoSimulation(
    instance_name: fmi3String,
    instantiation_token: fmi3String,
    resource_path: fmi3String,
    _visible: fmi3Boolean,
    logging_on: fmi3Boolean,
    event_mode_used: fmi3Boolean,
    early_return_allowed: fmi3Boolean,
    required_intermediate_variables: *const fmi3ValueReference,
    n_required_intermediate_variables: usize,
    instance_environment: fmi3InstanceEnvironment,
    log_message: fmi3LogMessageCallback,
    intermediate_update: fmi3IntermediateUpdateCallback,
) -> fmi3Instance {
    let errors = Logger::new(log_message, instance_environment, logging_on);
    let r = catch_unwind(AssertUnwindSafe(|| -> Result<Instance, String> {
        // SAFETY: the strings are NULL or NUL-terminated; the array has the length given
        // (FMI 3.0 §2.3.1).
        let (name, token, resources, required) = unsafe {
            (
                string(instance_name).unwrap_or_default(),
                string(instantiation_token).ok_or("instantiationToken is NULL")?,
                string(resource_path),
                slice(
                    required_intermediate_variables,
                    n_required_intermediate_variables,
                    "requiredIntermediateVariables",
                )
                .map_err(|f| f.message)?
                .to_vec(),
            )
        };
        // FMI 3.0 gives a path; accept a file:// URI too (FMI 2 habit of some importers).
        let resources = resources.map(|r| PathBuf::from(r.strip_prefix("file://").unwrap_or(&r)));
        let setup = Setup {
            name,
            token,
            resources,
            event_mode_used,
            early_return_allowed,
            required_intermediate: required,
            intermediate: Intermediate::new(intermediate_update, instance_environment),
        };
        Instance::new(
            setup,
            Logger::new(log_message, instance_environment, logging_on),
        )
    }));
    match r {
        Ok(Ok(inst)) => Box::into_raw(Box::new(inst)) as fmi3Instance,
        Ok(Err(msg)) => {
            let _ = catch_unwind(AssertUnwindSafe(|| {
                errors.log(
                    Category::Error,
                    &format!("fmi3InstantiateCoSimulation: {msg}"),
                )
            }));
            std::ptr::null_mut()
        }
        Err(p) => {
            let msg = panic_message(p.as_ref());
            let _ = catch_unwind(AssertUnwindSafe(|| {
                errors.log(
                    Category::Error,
                    &format!("fmi3InstantiateCoSimulation: internal error (panic: {msg})"),
                )
            }));
            std::ptr::null_mut()
        }
    }
}
const _: fmi3InstantiateCoSimulationTYPE = Some(fmi3InstantiateCoSimulation);

/// fmi3InstantiateScheduledExecution: not supported, returns NULL.
#[no_mangle]
pub unsafe extern "C" fn fmi3InstantiateScheduledExecution(
    _instance_name: fmi3String,
    _instantiation_token: fmi3String,
    _resource_path: fmi3String,
    _visible: fmi3Boolean,
    logging_on: fmi3Boolean,
    instance_environment: fmi3InstanceEnvironment,
    log_message: fmi3LogMessageCallback,
    _clock_update: fmi3ClockUpdateCallback,
    _lock_preemption: fmi3LockPreemptionCallback,
    _unlock_preemption: fmi3UnlockPreemptionCallback,
) -> fmi3Instance {
    let _ = catch_unwind(|| {
        Logger::new(log_message, instance_environment, logging_on).log(
            Category::Error,
            &format!("fmi3InstantiateScheduledExecution: not supported by this FMU ({NO_ME})"),
        )
    });
    std::ptr::null_mut()
}
const _: fmi3InstantiateScheduledExecutionTYPE = Some(fmi3InstantiateScheduledExecution);

/// fmi3FreeInstance (not from inside the intermediate-update callback).
#[no_mangle]
pub unsafe extern "C" fn fmi3FreeInstance(instance: fmi3Instance) {
    let _ = catch_unwind(AssertUnwindSafe(|| {
        // SAFETY: the importer passes a pointer this library returned (module contract).
        let Some(inst) = (unsafe { instance_ref(instance) }) else {
            return;
        };
        if let Err(f) = inst.check(Call::FreeInstance) {
            inst.fail();
            inst.log
                .log(Category::Error, &format!("fmi3FreeInstance: {}", f.message));
            return;
        }
        // SAFETY: the pointer came from Box::into_raw in fmi3InstantiateCoSimulation and is
        // live; the importer does not use it after this call, and no call is under way on it
        // (the mode check above excludes the intermediate-update callback).
        let mut b = unsafe { Box::from_raw(instance as *mut Instance) };
        b.kill();
        drop(b);
    }));
}
const _: fmi3FreeInstanceTYPE = Some(fmi3FreeInstance);

/// fmi3EnterInitializationMode (the tolerance is ignored: the solver is explicit).
#[no_mangle]
pub unsafe extern "C" fn fmi3EnterInitializationMode(
    instance: fmi3Instance,
    _tolerance_defined: fmi3Boolean,
    _tolerance: fmi3Float64,
    start_time: fmi3Float64,
    stop_time_defined: fmi3Boolean,
    stop_time: fmi3Float64,
) -> fmi3Status {
    with_instance(instance, "fmi3EnterInitializationMode", |inst| {
        inst.enter_initialization_mode(start_time, stop_time_defined.then_some(stop_time))
            .map(|_| Status::Ok)
    })
}
const _: fmi3EnterInitializationModeTYPE = Some(fmi3EnterInitializationMode);

/// fmi3ExitInitializationMode: builds the scene with the parameters set.
#[no_mangle]
pub unsafe extern "C" fn fmi3ExitInitializationMode(instance: fmi3Instance) -> fmi3Status {
    with_instance(instance, "fmi3ExitInitializationMode", |inst| {
        inst.exit_initialization_mode().map(|_| Status::Ok)
    })
}
const _: fmi3ExitInitializationModeTYPE = Some(fmi3ExitInitializationMode);

/// fmi3EnterEventMode: not supported.
#[no_mangle]
pub unsafe extern "C" fn fmi3EnterEventMode(instance: fmi3Instance) -> fmi3Status {
    unsupported(instance, "fmi3EnterEventMode", NO_EVENTS)
}
const _: fmi3EnterEventModeTYPE = Some(fmi3EnterEventMode);

/// fmi3Terminate.
#[no_mangle]
pub unsafe extern "C" fn fmi3Terminate(instance: fmi3Instance) -> fmi3Status {
    with_instance(instance, "fmi3Terminate", |inst| {
        inst.terminate().map(|_| Status::Ok)
    })
}
const _: fmi3TerminateTYPE = Some(fmi3Terminate);

/// fmi3Reset.
#[no_mangle]
pub unsafe extern "C" fn fmi3Reset(instance: fmi3Instance) -> fmi3Status {
    with_instance(instance, "fmi3Reset", |inst| {
        inst.reset().map(|_| Status::Ok)
    })
}
const _: fmi3ResetTYPE = Some(fmi3Reset);

// ------------------------------------------------------------------------------------------
// Getting and setting variable values
// ------------------------------------------------------------------------------------------

/// Get or set of a type without variables: fine for an empty list.
fn no_variables(
    instance: fmi3Instance,
    f: &str,
    call: Call,
    ty: &str,
    vrs: *const fmi3ValueReference,
    n: usize,
) -> fmi3Status {
    with_instance(instance, f, |inst| {
        // SAFETY: valueReferences holds nValueReferences elements (FMI 3.0 §2.2.6.2).
        let vrs = unsafe { slice(vrs, n, "valueReferences")? };
        inst.no_variables_of(call, ty, vrs).map(|_| Status::Ok)
    })
}

/// The getters and setters of the types this FMU has no variable of: each checks its mode
/// and succeeds for an empty list only (a value reference of another type is an error), and
/// each is checked against its `fmi3…TYPE` typedef.
macro_rules! no_variables {
    ($($name:ident / $typedef:ident: $call:ident, $ty:literal, ($($arg:ident: $argty:ty),*);)*) => {
        $(
            #[doc = concat!("`", stringify!($name), "`: this FMU has no ", $ty, " variables; an empty list succeeds.")]
            #[no_mangle]
            pub unsafe extern "C" fn $name(
                instance: fmi3Instance,
                value_references: *const fmi3ValueReference,
                n_value_references: usize,
                $($arg: $argty),*
            ) -> fmi3Status {
                no_variables(
                    instance,
                    stringify!($name),
                    Call::$call,
                    $ty,
                    value_references,
                    n_value_references,
                )
            }
            const _: $typedef = Some($name);
        )*
    };
}

/// fmi3GetFloat64: time, Float64 parameters, inputs and outputs.
#[no_mangle]
pub unsafe extern "C" fn fmi3GetFloat64(
    instance: fmi3Instance,
    value_references: *const fmi3ValueReference,
    n_value_references: usize,
    values: *mut fmi3Float64,
    n_values: usize,
) -> fmi3Status {
    with_instance(instance, "fmi3GetFloat64", |inst| {
        // SAFETY: the arrays hold nValueReferences and nValues elements (FMI 3.0 §2.2.6.2).
        let (vrs, out) = unsafe {
            (
                slice(value_references, n_value_references, "valueReferences")?,
                slice_mut(values, n_values, "values")?,
            )
        };
        inst.get_f64(vrs, out).map(|_| Status::Ok)
    })
}
const _: fmi3GetFloat64TYPE = Some(fmi3GetFloat64);

/// fmi3GetUInt64: `fragments.minParticles` and the count outputs.
#[no_mangle]
pub unsafe extern "C" fn fmi3GetUInt64(
    instance: fmi3Instance,
    value_references: *const fmi3ValueReference,
    n_value_references: usize,
    values: *mut fmi3UInt64,
    n_values: usize,
) -> fmi3Status {
    with_instance(instance, "fmi3GetUInt64", |inst| {
        // SAFETY: the arrays hold nValueReferences and nValues elements (FMI 3.0 §2.2.6.2).
        let (vrs, out) = unsafe {
            (
                slice(value_references, n_value_references, "valueReferences")?,
                slice_mut(values, n_values, "values")?,
            )
        };
        inst.get_u64(vrs, out).map(|_| Status::Ok)
    })
}
const _: fmi3GetUInt64TYPE = Some(fmi3GetUInt64);

/// fmi3GetClock: not supported.
#[no_mangle]
pub unsafe extern "C" fn fmi3GetClock(
    instance: fmi3Instance,
    _value_references: *const fmi3ValueReference,
    _n_value_references: usize,
    _values: *mut fmi3Clock,
) -> fmi3Status {
    unsupported(instance, "fmi3GetClock", NO_CLOCKS)
}
const _: fmi3GetClockTYPE = Some(fmi3GetClock);

/// fmi3SetFloat64: Float64 parameters (before initialization ends) and input pressures
/// (gauge, finite and ≥ −ambient; also inside the intermediate-update callback).
#[no_mangle]
pub unsafe extern "C" fn fmi3SetFloat64(
    instance: fmi3Instance,
    value_references: *const fmi3ValueReference,
    n_value_references: usize,
    values: *const fmi3Float64,
    n_values: usize,
) -> fmi3Status {
    with_instance(instance, "fmi3SetFloat64", |inst| {
        // SAFETY: the arrays hold nValueReferences and nValues elements (FMI 3.0 §2.2.6.2).
        let (vrs, vals) = unsafe {
            (
                slice(value_references, n_value_references, "valueReferences")?,
                slice(values, n_values, "values")?,
            )
        };
        inst.set_f64(vrs, vals).map(|_| Status::Ok)
    })
}
const _: fmi3SetFloat64TYPE = Some(fmi3SetFloat64);

/// fmi3SetUInt64: `fragments.minParticles` (before initialization ends).
#[no_mangle]
pub unsafe extern "C" fn fmi3SetUInt64(
    instance: fmi3Instance,
    value_references: *const fmi3ValueReference,
    n_value_references: usize,
    values: *const fmi3UInt64,
    n_values: usize,
) -> fmi3Status {
    with_instance(instance, "fmi3SetUInt64", |inst| {
        // SAFETY: the arrays hold nValueReferences and nValues elements (FMI 3.0 §2.2.6.2).
        let (vrs, vals) = unsafe {
            (
                slice(value_references, n_value_references, "valueReferences")?,
                slice(values, n_values, "values")?,
            )
        };
        inst.set_u64(vrs, vals).map(|_| Status::Ok)
    })
}
const _: fmi3SetUInt64TYPE = Some(fmi3SetUInt64);

no_variables! {
    fmi3GetFloat32 / fmi3GetFloat32TYPE: Get, "Float32", (_values: *mut fmi3Float32, _n_values: usize);
    fmi3GetInt8 / fmi3GetInt8TYPE: Get, "Int8", (_values: *mut fmi3Int8, _n_values: usize);
    fmi3GetUInt8 / fmi3GetUInt8TYPE: Get, "UInt8", (_values: *mut fmi3UInt8, _n_values: usize);
    fmi3GetInt16 / fmi3GetInt16TYPE: Get, "Int16", (_values: *mut fmi3Int16, _n_values: usize);
    fmi3GetUInt16 / fmi3GetUInt16TYPE: Get, "UInt16", (_values: *mut fmi3UInt16, _n_values: usize);
    fmi3GetInt32 / fmi3GetInt32TYPE: Get, "Int32", (_values: *mut fmi3Int32, _n_values: usize);
    fmi3GetUInt32 / fmi3GetUInt32TYPE: Get, "UInt32", (_values: *mut fmi3UInt32, _n_values: usize);
    fmi3GetInt64 / fmi3GetInt64TYPE: Get, "Int64", (_values: *mut fmi3Int64, _n_values: usize);
    fmi3GetBoolean / fmi3GetBooleanTYPE: Get, "Boolean", (_values: *mut fmi3Boolean, _n_values: usize);
    fmi3GetString / fmi3GetStringTYPE: Get, "String", (_values: *mut fmi3String, _n_values: usize);
    fmi3GetBinary / fmi3GetBinaryTYPE: Get, "Binary", (_value_sizes: *mut usize, _values: *mut fmi3Binary, _n_values: usize);
    fmi3SetFloat32 / fmi3SetFloat32TYPE: Set, "Float32", (_values: *const fmi3Float32, _n_values: usize);
    fmi3SetInt8 / fmi3SetInt8TYPE: Set, "Int8", (_values: *const fmi3Int8, _n_values: usize);
    fmi3SetUInt8 / fmi3SetUInt8TYPE: Set, "UInt8", (_values: *const fmi3UInt8, _n_values: usize);
    fmi3SetInt16 / fmi3SetInt16TYPE: Set, "Int16", (_values: *const fmi3Int16, _n_values: usize);
    fmi3SetUInt16 / fmi3SetUInt16TYPE: Set, "UInt16", (_values: *const fmi3UInt16, _n_values: usize);
    fmi3SetInt32 / fmi3SetInt32TYPE: Set, "Int32", (_values: *const fmi3Int32, _n_values: usize);
    fmi3SetUInt32 / fmi3SetUInt32TYPE: Set, "UInt32", (_values: *const fmi3UInt32, _n_values: usize);
    fmi3SetInt64 / fmi3SetInt64TYPE: Set, "Int64", (_values: *const fmi3Int64, _n_values: usize);
    fmi3SetBoolean / fmi3SetBooleanTYPE: Set, "Boolean", (_values: *const fmi3Boolean, _n_values: usize);
    fmi3SetString / fmi3SetStringTYPE: Set, "String", (_values: *const fmi3String, _n_values: usize);
    fmi3SetBinary / fmi3SetBinaryTYPE: Set, "Binary", (_value_sizes: *const usize, _values: *const fmi3Binary, _n_values: usize);
}

/// fmi3SetClock: not supported.
#[no_mangle]
pub unsafe extern "C" fn fmi3SetClock(
    instance: fmi3Instance,
    _value_references: *const fmi3ValueReference,
    _n_value_references: usize,
    _values: *const fmi3Clock,
) -> fmi3Status {
    unsupported(instance, "fmi3SetClock", NO_CLOCKS)
}
const _: fmi3SetClockTYPE = Some(fmi3SetClock);

// ------------------------------------------------------------------------------------------
// Variable dependencies
// ------------------------------------------------------------------------------------------

/// fmi3GetNumberOfVariableDependencies: not supported (providesPerElementDependencies is false;
/// the dependencies are in modelDescription.xml).
#[no_mangle]
pub unsafe extern "C" fn fmi3GetNumberOfVariableDependencies(
    instance: fmi3Instance,
    _value_reference: fmi3ValueReference,
    _n_dependencies: *mut usize,
) -> fmi3Status {
    unsupported(
        instance,
        "fmi3GetNumberOfVariableDependencies",
        "the dependencies are declared in modelDescription.xml",
    )
}
const _: fmi3GetNumberOfVariableDependenciesTYPE = Some(fmi3GetNumberOfVariableDependencies);

/// fmi3GetVariableDependencies: not supported.
#[no_mangle]
pub unsafe extern "C" fn fmi3GetVariableDependencies(
    instance: fmi3Instance,
    _dependent: fmi3ValueReference,
    _element_indices_of_dependent: *mut usize,
    _independents: *mut fmi3ValueReference,
    _element_indices_of_independents: *mut usize,
    _dependency_kinds: *mut fmi3DependencyKind,
    _n_dependencies: usize,
) -> fmi3Status {
    unsupported(
        instance,
        "fmi3GetVariableDependencies",
        "the dependencies are declared in modelDescription.xml",
    )
}
const _: fmi3GetVariableDependenciesTYPE = Some(fmi3GetVariableDependencies);

// ------------------------------------------------------------------------------------------
// FMU state
// ------------------------------------------------------------------------------------------

/// fmi3GetFMUState: a new state in `*FMUState` when it is NULL, else overwrites that state.
#[no_mangle]
pub unsafe extern "C" fn fmi3GetFMUState(
    instance: fmi3Instance,
    fmu_state: *mut fmi3FMUState,
) -> fmi3Status {
    with_instance(instance, "fmi3GetFMUState", |inst| {
        if fmu_state.is_null() {
            return Err(Failure::error("FMUState is NULL"));
        }
        let snapshot = inst.snapshot()?;
        // SAFETY: fmu_state is non-NULL and points to NULL or one of this library's states.
        unsafe { store_state(fmu_state, snapshot)? };
        Ok(Status::Ok)
    })
}
const _: fmi3GetFMUStateTYPE = Some(fmi3GetFMUState);

/// fmi3SetFMUState.
#[no_mangle]
pub unsafe extern "C" fn fmi3SetFMUState(
    instance: fmi3Instance,
    fmu_state: fmi3FMUState,
) -> fmi3Status {
    with_instance(instance, "fmi3SetFMUState", |inst| {
        // SAFETY: the importer passes a state this library returned (module contract).
        let s = unsafe { state_ref(fmu_state)? };
        inst.restore(&s.snapshot).map(|_| Status::Ok)
    })
}
const _: fmi3SetFMUStateTYPE = Some(fmi3SetFMUState);

/// fmi3FreeFMUState: frees `*FMUState` and sets it to NULL (NULL is fine).
#[no_mangle]
pub unsafe extern "C" fn fmi3FreeFMUState(
    instance: fmi3Instance,
    fmu_state: *mut fmi3FMUState,
) -> fmi3Status {
    with_instance(instance, "fmi3FreeFMUState", |inst| {
        inst.check(Call::FreeFmuState)?;
        if fmu_state.is_null() {
            return Err(Failure::error("FMUState is NULL"));
        }
        // SAFETY: fmu_state is non-NULL and points to an fmi3FMUState (module contract).
        let cur = unsafe { *fmu_state };
        if cur.is_null() {
            return Ok(Status::Ok);
        }
        // SAFETY: checked live; it came from Box::into_raw(Box<FmuState>) and the importer
        // hands it back for good.
        unsafe {
            state_ref(cur)?;
            let mut b = Box::from_raw(cur as *mut FmuState);
            b.kill();
            drop(b);
            *fmu_state = std::ptr::null_mut();
        }
        Ok(Status::Ok)
    })
}
const _: fmi3FreeFMUStateTYPE = Some(fmi3FreeFMUState);

/// fmi3SerializedFMUStateSize.
#[no_mangle]
pub unsafe extern "C" fn fmi3SerializedFMUStateSize(
    instance: fmi3Instance,
    fmu_state: fmi3FMUState,
    size: *mut usize,
) -> fmi3Status {
    with_instance(instance, "fmi3SerializedFMUStateSize", |inst| {
        inst.check(Call::GetFmuState)?;
        if size.is_null() {
            return Err(Failure::error("size is NULL"));
        }
        // SAFETY: the importer passes a state this library returned (module contract).
        let s = unsafe { state_ref(fmu_state)? };
        let n = s.bytes(inst.token()).map_err(Failure::error)?.len();
        // SAFETY: size is non-NULL and writable.
        unsafe { *size = n };
        Ok(Status::Ok)
    })
}
const _: fmi3SerializedFMUStateSizeTYPE = Some(fmi3SerializedFMUStateSize);

/// fmi3SerializeFMUState: writes the state into a buffer of at least its serialized size.
#[no_mangle]
pub unsafe extern "C" fn fmi3SerializeFMUState(
    instance: fmi3Instance,
    fmu_state: fmi3FMUState,
    serialized_state: *mut fmi3Byte,
    size: usize,
) -> fmi3Status {
    with_instance(instance, "fmi3SerializeFMUState", |inst| {
        inst.check(Call::GetFmuState)?;
        // SAFETY: the importer passes a state this library returned (module contract).
        let s = unsafe { state_ref(fmu_state)? };
        let bytes = s.bytes(inst.token()).map_err(Failure::error)?;
        if size < bytes.len() {
            return Err(Failure::error(format!(
                "size = {size} but the state needs {} bytes (fmi3SerializedFMUStateSize)",
                bytes.len()
            )));
        }
        // SAFETY: the buffer holds `size` ≥ bytes.len() writable bytes.
        let out = unsafe { slice_mut(serialized_state, bytes.len(), "serializedState")? };
        out.copy_from_slice(&bytes);
        Ok(Status::Ok)
    })
}
const _: fmi3SerializeFMUStateTYPE = Some(fmi3SerializeFMUState);

/// fmi3DeserializeFMUState: into a new state when `*FMUState` is NULL, else into that state.
#[no_mangle]
pub unsafe extern "C" fn fmi3DeserializeFMUState(
    instance: fmi3Instance,
    serialized_state: *const fmi3Byte,
    size: usize,
    fmu_state: *mut fmi3FMUState,
) -> fmi3Status {
    with_instance(instance, "fmi3DeserializeFMUState", |inst| {
        inst.check(Call::SetFmuState)?;
        if fmu_state.is_null() {
            return Err(Failure::error("FMUState is NULL"));
        }
        // SAFETY: the buffer holds `size` bytes (FMI 3.0 §2.2.6.4).
        let bytes = unsafe { slice(serialized_state, size, "serializedState")? };
        let snapshot = state::deserialize(bytes, inst.token()).map_err(Failure::error)?;
        // SAFETY: fmu_state is non-NULL and points to NULL or one of this library's states.
        unsafe { store_state(fmu_state, snapshot)? };
        Ok(Status::Ok)
    })
}
const _: fmi3DeserializeFMUStateTYPE = Some(fmi3DeserializeFMUState);

// ------------------------------------------------------------------------------------------
// Derivatives, configuration, clocks, discrete states: not supported
// ------------------------------------------------------------------------------------------

/// fmi3GetDirectionalDerivative: not supported.
#[no_mangle]
pub unsafe extern "C" fn fmi3GetDirectionalDerivative(
    instance: fmi3Instance,
    _unknowns: *const fmi3ValueReference,
    _n_unknowns: usize,
    _knowns: *const fmi3ValueReference,
    _n_knowns: usize,
    _seed: *const fmi3Float64,
    _n_seed: usize,
    _sensitivity: *mut fmi3Float64,
    _n_sensitivity: usize,
) -> fmi3Status {
    unsupported(
        instance,
        "fmi3GetDirectionalDerivative",
        "providesDirectionalDerivatives=\"false\"",
    )
}
const _: fmi3GetDirectionalDerivativeTYPE = Some(fmi3GetDirectionalDerivative);

/// fmi3GetAdjointDerivative: not supported.
#[no_mangle]
pub unsafe extern "C" fn fmi3GetAdjointDerivative(
    instance: fmi3Instance,
    _unknowns: *const fmi3ValueReference,
    _n_unknowns: usize,
    _knowns: *const fmi3ValueReference,
    _n_knowns: usize,
    _seed: *const fmi3Float64,
    _n_seed: usize,
    _sensitivity: *mut fmi3Float64,
    _n_sensitivity: usize,
) -> fmi3Status {
    unsupported(
        instance,
        "fmi3GetAdjointDerivative",
        "providesAdjointDerivatives=\"false\"",
    )
}
const _: fmi3GetAdjointDerivativeTYPE = Some(fmi3GetAdjointDerivative);

/// fmi3EnterConfigurationMode: not supported.
#[no_mangle]
pub unsafe extern "C" fn fmi3EnterConfigurationMode(instance: fmi3Instance) -> fmi3Status {
    unsupported(instance, "fmi3EnterConfigurationMode", NO_CONFIG)
}
const _: fmi3EnterConfigurationModeTYPE = Some(fmi3EnterConfigurationMode);

/// fmi3ExitConfigurationMode: not supported.
#[no_mangle]
pub unsafe extern "C" fn fmi3ExitConfigurationMode(instance: fmi3Instance) -> fmi3Status {
    unsupported(instance, "fmi3ExitConfigurationMode", NO_CONFIG)
}
const _: fmi3ExitConfigurationModeTYPE = Some(fmi3ExitConfigurationMode);

/// fmi3GetIntervalDecimal: not supported.
#[no_mangle]
pub unsafe extern "C" fn fmi3GetIntervalDecimal(
    instance: fmi3Instance,
    _value_references: *const fmi3ValueReference,
    _n_value_references: usize,
    _intervals: *mut fmi3Float64,
    _qualifiers: *mut fmi3IntervalQualifier,
) -> fmi3Status {
    unsupported(instance, "fmi3GetIntervalDecimal", NO_CLOCKS)
}
const _: fmi3GetIntervalDecimalTYPE = Some(fmi3GetIntervalDecimal);

/// fmi3GetIntervalFraction: not supported.
#[no_mangle]
pub unsafe extern "C" fn fmi3GetIntervalFraction(
    instance: fmi3Instance,
    _value_references: *const fmi3ValueReference,
    _n_value_references: usize,
    _counters: *mut fmi3UInt64,
    _resolutions: *mut fmi3UInt64,
    _qualifiers: *mut fmi3IntervalQualifier,
) -> fmi3Status {
    unsupported(instance, "fmi3GetIntervalFraction", NO_CLOCKS)
}
const _: fmi3GetIntervalFractionTYPE = Some(fmi3GetIntervalFraction);

/// fmi3GetShiftDecimal: not supported.
#[no_mangle]
pub unsafe extern "C" fn fmi3GetShiftDecimal(
    instance: fmi3Instance,
    _value_references: *const fmi3ValueReference,
    _n_value_references: usize,
    _shifts: *mut fmi3Float64,
) -> fmi3Status {
    unsupported(instance, "fmi3GetShiftDecimal", NO_CLOCKS)
}
const _: fmi3GetShiftDecimalTYPE = Some(fmi3GetShiftDecimal);

/// fmi3GetShiftFraction: not supported.
#[no_mangle]
pub unsafe extern "C" fn fmi3GetShiftFraction(
    instance: fmi3Instance,
    _value_references: *const fmi3ValueReference,
    _n_value_references: usize,
    _counters: *mut fmi3UInt64,
    _resolutions: *mut fmi3UInt64,
) -> fmi3Status {
    unsupported(instance, "fmi3GetShiftFraction", NO_CLOCKS)
}
const _: fmi3GetShiftFractionTYPE = Some(fmi3GetShiftFraction);

/// fmi3SetIntervalDecimal: not supported.
#[no_mangle]
pub unsafe extern "C" fn fmi3SetIntervalDecimal(
    instance: fmi3Instance,
    _value_references: *const fmi3ValueReference,
    _n_value_references: usize,
    _intervals: *const fmi3Float64,
) -> fmi3Status {
    unsupported(instance, "fmi3SetIntervalDecimal", NO_CLOCKS)
}
const _: fmi3SetIntervalDecimalTYPE = Some(fmi3SetIntervalDecimal);

/// fmi3SetIntervalFraction: not supported.
#[no_mangle]
pub unsafe extern "C" fn fmi3SetIntervalFraction(
    instance: fmi3Instance,
    _value_references: *const fmi3ValueReference,
    _n_value_references: usize,
    _counters: *const fmi3UInt64,
    _resolutions: *const fmi3UInt64,
) -> fmi3Status {
    unsupported(instance, "fmi3SetIntervalFraction", NO_CLOCKS)
}
const _: fmi3SetIntervalFractionTYPE = Some(fmi3SetIntervalFraction);

/// fmi3SetShiftDecimal: not supported.
#[no_mangle]
pub unsafe extern "C" fn fmi3SetShiftDecimal(
    instance: fmi3Instance,
    _value_references: *const fmi3ValueReference,
    _n_value_references: usize,
    _shifts: *const fmi3Float64,
) -> fmi3Status {
    unsupported(instance, "fmi3SetShiftDecimal", NO_CLOCKS)
}
const _: fmi3SetShiftDecimalTYPE = Some(fmi3SetShiftDecimal);

/// fmi3SetShiftFraction: not supported.
#[no_mangle]
pub unsafe extern "C" fn fmi3SetShiftFraction(
    instance: fmi3Instance,
    _value_references: *const fmi3ValueReference,
    _n_value_references: usize,
    _counters: *const fmi3UInt64,
    _resolutions: *const fmi3UInt64,
) -> fmi3Status {
    unsupported(instance, "fmi3SetShiftFraction", NO_CLOCKS)
}
const _: fmi3SetShiftFractionTYPE = Some(fmi3SetShiftFraction);

/// fmi3EvaluateDiscreteStates: not supported.
#[no_mangle]
pub unsafe extern "C" fn fmi3EvaluateDiscreteStates(instance: fmi3Instance) -> fmi3Status {
    unsupported(instance, "fmi3EvaluateDiscreteStates", NO_EVENTS)
}
const _: fmi3EvaluateDiscreteStatesTYPE = Some(fmi3EvaluateDiscreteStates);

/// fmi3UpdateDiscreteStates: not supported.
#[no_mangle]
pub unsafe extern "C" fn fmi3UpdateDiscreteStates(
    instance: fmi3Instance,
    _discrete_states_need_update: *mut fmi3Boolean,
    _terminate_simulation: *mut fmi3Boolean,
    _nominals_of_continuous_states_changed: *mut fmi3Boolean,
    _values_of_continuous_states_changed: *mut fmi3Boolean,
    _next_event_time_defined: *mut fmi3Boolean,
    _next_event_time: *mut fmi3Float64,
) -> fmi3Status {
    unsupported(instance, "fmi3UpdateDiscreteStates", NO_EVENTS)
}
const _: fmi3UpdateDiscreteStatesTYPE = Some(fmi3UpdateDiscreteStates);

// ------------------------------------------------------------------------------------------
// Model Exchange: not supported
// ------------------------------------------------------------------------------------------

/// fmi3EnterContinuousTimeMode: not supported.
#[no_mangle]
pub unsafe extern "C" fn fmi3EnterContinuousTimeMode(instance: fmi3Instance) -> fmi3Status {
    unsupported(instance, "fmi3EnterContinuousTimeMode", NO_ME)
}
const _: fmi3EnterContinuousTimeModeTYPE = Some(fmi3EnterContinuousTimeMode);

/// fmi3CompletedIntegratorStep: not supported.
#[no_mangle]
pub unsafe extern "C" fn fmi3CompletedIntegratorStep(
    instance: fmi3Instance,
    _no_set_fmu_state_prior_to_current_point: fmi3Boolean,
    _enter_event_mode: *mut fmi3Boolean,
    _terminate_simulation: *mut fmi3Boolean,
) -> fmi3Status {
    unsupported(instance, "fmi3CompletedIntegratorStep", NO_ME)
}
const _: fmi3CompletedIntegratorStepTYPE = Some(fmi3CompletedIntegratorStep);

/// fmi3SetTime: not supported.
#[no_mangle]
pub unsafe extern "C" fn fmi3SetTime(instance: fmi3Instance, _time: fmi3Float64) -> fmi3Status {
    unsupported(instance, "fmi3SetTime", NO_ME)
}
const _: fmi3SetTimeTYPE = Some(fmi3SetTime);

/// fmi3SetContinuousStates: not supported.
#[no_mangle]
pub unsafe extern "C" fn fmi3SetContinuousStates(
    instance: fmi3Instance,
    _continuous_states: *const fmi3Float64,
    _n_continuous_states: usize,
) -> fmi3Status {
    unsupported(instance, "fmi3SetContinuousStates", NO_ME)
}
const _: fmi3SetContinuousStatesTYPE = Some(fmi3SetContinuousStates);

/// fmi3GetContinuousStateDerivatives: not supported.
#[no_mangle]
pub unsafe extern "C" fn fmi3GetContinuousStateDerivatives(
    instance: fmi3Instance,
    _derivatives: *mut fmi3Float64,
    _n_continuous_states: usize,
) -> fmi3Status {
    unsupported(instance, "fmi3GetContinuousStateDerivatives", NO_ME)
}
const _: fmi3GetContinuousStateDerivativesTYPE = Some(fmi3GetContinuousStateDerivatives);

/// fmi3GetEventIndicators: not supported.
#[no_mangle]
pub unsafe extern "C" fn fmi3GetEventIndicators(
    instance: fmi3Instance,
    _event_indicators: *mut fmi3Float64,
    _n_event_indicators: usize,
) -> fmi3Status {
    unsupported(instance, "fmi3GetEventIndicators", NO_ME)
}
const _: fmi3GetEventIndicatorsTYPE = Some(fmi3GetEventIndicators);

/// fmi3GetContinuousStates: not supported.
#[no_mangle]
pub unsafe extern "C" fn fmi3GetContinuousStates(
    instance: fmi3Instance,
    _continuous_states: *mut fmi3Float64,
    _n_continuous_states: usize,
) -> fmi3Status {
    unsupported(instance, "fmi3GetContinuousStates", NO_ME)
}
const _: fmi3GetContinuousStatesTYPE = Some(fmi3GetContinuousStates);

/// fmi3GetNominalsOfContinuousStates: not supported.
#[no_mangle]
pub unsafe extern "C" fn fmi3GetNominalsOfContinuousStates(
    instance: fmi3Instance,
    _nominals: *mut fmi3Float64,
    _n_continuous_states: usize,
) -> fmi3Status {
    unsupported(instance, "fmi3GetNominalsOfContinuousStates", NO_ME)
}
const _: fmi3GetNominalsOfContinuousStatesTYPE = Some(fmi3GetNominalsOfContinuousStates);

/// fmi3GetNumberOfEventIndicators: not supported.
#[no_mangle]
pub unsafe extern "C" fn fmi3GetNumberOfEventIndicators(
    instance: fmi3Instance,
    _n_event_indicators: *mut usize,
) -> fmi3Status {
    unsupported(instance, "fmi3GetNumberOfEventIndicators", NO_ME)
}
const _: fmi3GetNumberOfEventIndicatorsTYPE = Some(fmi3GetNumberOfEventIndicators);

/// fmi3GetNumberOfContinuousStates: not supported.
#[no_mangle]
pub unsafe extern "C" fn fmi3GetNumberOfContinuousStates(
    instance: fmi3Instance,
    _n_continuous_states: *mut usize,
) -> fmi3Status {
    unsupported(instance, "fmi3GetNumberOfContinuousStates", NO_ME)
}
const _: fmi3GetNumberOfContinuousStatesTYPE = Some(fmi3GetNumberOfContinuousStates);

// ------------------------------------------------------------------------------------------
// Co-Simulation
// ------------------------------------------------------------------------------------------

/// fmi3EnterStepMode: not supported (it leaves event mode, which this FMU does not have;
/// fmi3ExitInitializationMode enters step mode directly).
#[no_mangle]
pub unsafe extern "C" fn fmi3EnterStepMode(instance: fmi3Instance) -> fmi3Status {
    unsupported(instance, "fmi3EnterStepMode", NO_EVENTS)
}
const _: fmi3EnterStepModeTYPE = Some(fmi3EnterStepMode);

/// fmi3GetOutputDerivatives: not supported (maxOutputDerivativeOrder is 0).
#[no_mangle]
pub unsafe extern "C" fn fmi3GetOutputDerivatives(
    instance: fmi3Instance,
    _value_references: *const fmi3ValueReference,
    _n_value_references: usize,
    _orders: *const fmi3Int32,
    _values: *mut fmi3Float64,
    _n_values: usize,
) -> fmi3Status {
    unsupported(
        instance,
        "fmi3GetOutputDerivatives",
        "maxOutputDerivativeOrder is 0",
    )
}
const _: fmi3GetOutputDerivativesTYPE = Some(fmi3GetOutputDerivatives);

/// fmi3DoStep: n = ⌈h/Δt_stable⌉ subcycles, the intermediate-update callback before each;
/// fmi3Discard with the state of the communication point when a stability guard trips.
#[no_mangle]
pub unsafe extern "C" fn fmi3DoStep(
    instance: fmi3Instance,
    current_communication_point: fmi3Float64,
    communication_step_size: fmi3Float64,
    _no_set_fmu_state_prior_to_current_point: fmi3Boolean,
    event_handling_needed: *mut fmi3Boolean,
    terminate_simulation: *mut fmi3Boolean,
    early_return: *mut fmi3Boolean,
    last_successful_time: *mut fmi3Float64,
) -> fmi3Status {
    with_instance(instance, "fmi3DoStep", |inst| {
        if event_handling_needed.is_null()
            || terminate_simulation.is_null()
            || early_return.is_null()
            || last_successful_time.is_null()
        {
            return Err(Failure::error("an output argument is NULL"));
        }
        // SAFETY: the four pointers are non-NULL and point to writable values (FMI 3.0 §4.2.1).
        unsafe {
            *event_handling_needed = false;
            *terminate_simulation = false;
            *early_return = false;
            *last_successful_time = current_communication_point;
        }
        let outcome = inst.do_step(current_communication_point, communication_step_size)?;
        // SAFETY: as above.
        unsafe {
            *early_return = outcome.early_return;
            *last_successful_time = outcome.last_successful_time;
        }
        Ok(Status::Ok)
    })
}
const _: fmi3DoStepTYPE = Some(fmi3DoStep);

// ------------------------------------------------------------------------------------------
// Scheduled Execution: not supported
// ------------------------------------------------------------------------------------------

/// fmi3ActivateModelPartition: not supported.
#[no_mangle]
pub unsafe extern "C" fn fmi3ActivateModelPartition(
    instance: fmi3Instance,
    _clock_reference: fmi3ValueReference,
    _activation_time: fmi3Float64,
) -> fmi3Status {
    unsupported(instance, "fmi3ActivateModelPartition", NO_ME)
}
const _: fmi3ActivateModelPartitionTYPE = Some(fmi3ActivateModelPartition);
