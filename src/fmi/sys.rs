//! FMI 3.0 C types, generated from the standard's headers (fmi3PlatformTypes.h,
//! fmi3FunctionTypes.h, fmi3Functions.h of FMI 3.0) by
//! `python3 tools/gen_fmi3_types.py HEADER_DIR > src/fmi/sys.rs && cargo fmt`.
//! Do not edit by hand: regenerate. No libclang or bindgen at build time; with
//! `--features fmi-sys-check` each type is compared with the fmi-sys crate's at compile time.

#![allow(
    non_upper_case_globals,
    non_camel_case_types,
    non_snake_case,
    dead_code
)]

/// `fmi3Version` (fmi3Functions.h), NUL-terminated.
pub const fmi3Version: &[u8; 4] = b"3.0\0";

pub type fmi3Instance = *mut ::std::ffi::c_void;
pub type fmi3InstanceEnvironment = *mut ::std::ffi::c_void;
pub type fmi3FMUState = *mut ::std::ffi::c_void;
pub type fmi3ValueReference = u32;
pub type fmi3Float32 = f32;
pub type fmi3Float64 = f64;
pub type fmi3Int8 = i8;
pub type fmi3UInt8 = u8;
pub type fmi3Int16 = i16;
pub type fmi3UInt16 = u16;
pub type fmi3Int32 = i32;
pub type fmi3UInt32 = u32;
pub type fmi3Int64 = i64;
pub type fmi3UInt64 = u64;
pub type fmi3Boolean = bool;
pub type fmi3Char = ::std::ffi::c_char;
pub type fmi3String = *const fmi3Char;
pub type fmi3Byte = u8;
pub type fmi3Binary = *const fmi3Byte;
pub type fmi3Clock = bool;

pub const fmi3True: bool = true;
pub const fmi3False: bool = false;
pub const fmi3ClockActive: bool = true;
pub const fmi3ClockInactive: bool = false;

pub type fmi3Status = ::std::ffi::c_uint;
pub const fmi3Status_fmi3OK: fmi3Status = 0;
pub const fmi3Status_fmi3Warning: fmi3Status = 1;
pub const fmi3Status_fmi3Discard: fmi3Status = 2;
pub const fmi3Status_fmi3Error: fmi3Status = 3;
pub const fmi3Status_fmi3Fatal: fmi3Status = 4;

pub type fmi3DependencyKind = ::std::ffi::c_uint;
pub const fmi3DependencyKind_fmi3Independent: fmi3DependencyKind = 0;
pub const fmi3DependencyKind_fmi3Constant: fmi3DependencyKind = 1;
pub const fmi3DependencyKind_fmi3Fixed: fmi3DependencyKind = 2;
pub const fmi3DependencyKind_fmi3Tunable: fmi3DependencyKind = 3;
pub const fmi3DependencyKind_fmi3Discrete: fmi3DependencyKind = 4;
pub const fmi3DependencyKind_fmi3Dependent: fmi3DependencyKind = 5;

pub type fmi3IntervalQualifier = ::std::ffi::c_uint;
pub const fmi3IntervalQualifier_fmi3IntervalNotYetKnown: fmi3IntervalQualifier = 0;
pub const fmi3IntervalQualifier_fmi3IntervalUnchanged: fmi3IntervalQualifier = 1;
pub const fmi3IntervalQualifier_fmi3IntervalChanged: fmi3IntervalQualifier = 2;

pub type fmi3LogMessageCallback = ::std::option::Option<
    unsafe extern "C" fn(fmi3InstanceEnvironment, fmi3Status, fmi3String, fmi3String),
>;
pub type fmi3ClockUpdateCallback =
    ::std::option::Option<unsafe extern "C" fn(fmi3InstanceEnvironment)>;
pub type fmi3IntermediateUpdateCallback = ::std::option::Option<
    unsafe extern "C" fn(
        fmi3InstanceEnvironment,
        fmi3Float64,
        fmi3Boolean,
        fmi3Boolean,
        fmi3Boolean,
        fmi3Boolean,
        *mut fmi3Boolean,
        *mut fmi3Float64,
    ),
>;
pub type fmi3LockPreemptionCallback = ::std::option::Option<unsafe extern "C" fn()>;
pub type fmi3UnlockPreemptionCallback = ::std::option::Option<unsafe extern "C" fn()>;

pub type fmi3GetVersionTYPE =
    ::std::option::Option<unsafe extern "C" fn() -> *const ::std::ffi::c_char>;
pub type fmi3SetDebugLoggingTYPE = ::std::option::Option<
    unsafe extern "C" fn(fmi3Instance, fmi3Boolean, usize, *const fmi3String) -> fmi3Status,
>;
pub type fmi3InstantiateModelExchangeTYPE = ::std::option::Option<
    unsafe extern "C" fn(
        fmi3String,
        fmi3String,
        fmi3String,
        fmi3Boolean,
        fmi3Boolean,
        fmi3InstanceEnvironment,
        fmi3LogMessageCallback,
    ) -> fmi3Instance,
>;
pub type fmi3InstantiateCoSimulationTYPE = ::std::option::Option<
    unsafe extern "C" fn(
        fmi3String,
        fmi3String,
        fmi3String,
        fmi3Boolean,
        fmi3Boolean,
        fmi3Boolean,
        fmi3Boolean,
        *const fmi3ValueReference,
        usize,
        fmi3InstanceEnvironment,
        fmi3LogMessageCallback,
        fmi3IntermediateUpdateCallback,
    ) -> fmi3Instance,
>;
pub type fmi3InstantiateScheduledExecutionTYPE = ::std::option::Option<
    unsafe extern "C" fn(
        fmi3String,
        fmi3String,
        fmi3String,
        fmi3Boolean,
        fmi3Boolean,
        fmi3InstanceEnvironment,
        fmi3LogMessageCallback,
        fmi3ClockUpdateCallback,
        fmi3LockPreemptionCallback,
        fmi3UnlockPreemptionCallback,
    ) -> fmi3Instance,
>;
pub type fmi3FreeInstanceTYPE = ::std::option::Option<unsafe extern "C" fn(fmi3Instance)>;
pub type fmi3EnterInitializationModeTYPE = ::std::option::Option<
    unsafe extern "C" fn(
        fmi3Instance,
        fmi3Boolean,
        fmi3Float64,
        fmi3Float64,
        fmi3Boolean,
        fmi3Float64,
    ) -> fmi3Status,
>;
pub type fmi3ExitInitializationModeTYPE =
    ::std::option::Option<unsafe extern "C" fn(fmi3Instance) -> fmi3Status>;
pub type fmi3EnterEventModeTYPE =
    ::std::option::Option<unsafe extern "C" fn(fmi3Instance) -> fmi3Status>;
pub type fmi3TerminateTYPE =
    ::std::option::Option<unsafe extern "C" fn(fmi3Instance) -> fmi3Status>;
pub type fmi3ResetTYPE = ::std::option::Option<unsafe extern "C" fn(fmi3Instance) -> fmi3Status>;
pub type fmi3GetFloat32TYPE = ::std::option::Option<
    unsafe extern "C" fn(
        fmi3Instance,
        *const fmi3ValueReference,
        usize,
        *mut fmi3Float32,
        usize,
    ) -> fmi3Status,
>;
pub type fmi3GetFloat64TYPE = ::std::option::Option<
    unsafe extern "C" fn(
        fmi3Instance,
        *const fmi3ValueReference,
        usize,
        *mut fmi3Float64,
        usize,
    ) -> fmi3Status,
>;
pub type fmi3GetInt8TYPE = ::std::option::Option<
    unsafe extern "C" fn(
        fmi3Instance,
        *const fmi3ValueReference,
        usize,
        *mut fmi3Int8,
        usize,
    ) -> fmi3Status,
>;
pub type fmi3GetUInt8TYPE = ::std::option::Option<
    unsafe extern "C" fn(
        fmi3Instance,
        *const fmi3ValueReference,
        usize,
        *mut fmi3UInt8,
        usize,
    ) -> fmi3Status,
>;
pub type fmi3GetInt16TYPE = ::std::option::Option<
    unsafe extern "C" fn(
        fmi3Instance,
        *const fmi3ValueReference,
        usize,
        *mut fmi3Int16,
        usize,
    ) -> fmi3Status,
>;
pub type fmi3GetUInt16TYPE = ::std::option::Option<
    unsafe extern "C" fn(
        fmi3Instance,
        *const fmi3ValueReference,
        usize,
        *mut fmi3UInt16,
        usize,
    ) -> fmi3Status,
>;
pub type fmi3GetInt32TYPE = ::std::option::Option<
    unsafe extern "C" fn(
        fmi3Instance,
        *const fmi3ValueReference,
        usize,
        *mut fmi3Int32,
        usize,
    ) -> fmi3Status,
>;
pub type fmi3GetUInt32TYPE = ::std::option::Option<
    unsafe extern "C" fn(
        fmi3Instance,
        *const fmi3ValueReference,
        usize,
        *mut fmi3UInt32,
        usize,
    ) -> fmi3Status,
>;
pub type fmi3GetInt64TYPE = ::std::option::Option<
    unsafe extern "C" fn(
        fmi3Instance,
        *const fmi3ValueReference,
        usize,
        *mut fmi3Int64,
        usize,
    ) -> fmi3Status,
>;
pub type fmi3GetUInt64TYPE = ::std::option::Option<
    unsafe extern "C" fn(
        fmi3Instance,
        *const fmi3ValueReference,
        usize,
        *mut fmi3UInt64,
        usize,
    ) -> fmi3Status,
>;
pub type fmi3GetBooleanTYPE = ::std::option::Option<
    unsafe extern "C" fn(
        fmi3Instance,
        *const fmi3ValueReference,
        usize,
        *mut fmi3Boolean,
        usize,
    ) -> fmi3Status,
>;
pub type fmi3GetStringTYPE = ::std::option::Option<
    unsafe extern "C" fn(
        fmi3Instance,
        *const fmi3ValueReference,
        usize,
        *mut fmi3String,
        usize,
    ) -> fmi3Status,
>;
pub type fmi3GetBinaryTYPE = ::std::option::Option<
    unsafe extern "C" fn(
        fmi3Instance,
        *const fmi3ValueReference,
        usize,
        *mut usize,
        *mut fmi3Binary,
        usize,
    ) -> fmi3Status,
>;
pub type fmi3GetClockTYPE = ::std::option::Option<
    unsafe extern "C" fn(
        fmi3Instance,
        *const fmi3ValueReference,
        usize,
        *mut fmi3Clock,
    ) -> fmi3Status,
>;
pub type fmi3SetFloat32TYPE = ::std::option::Option<
    unsafe extern "C" fn(
        fmi3Instance,
        *const fmi3ValueReference,
        usize,
        *const fmi3Float32,
        usize,
    ) -> fmi3Status,
>;
pub type fmi3SetFloat64TYPE = ::std::option::Option<
    unsafe extern "C" fn(
        fmi3Instance,
        *const fmi3ValueReference,
        usize,
        *const fmi3Float64,
        usize,
    ) -> fmi3Status,
>;
pub type fmi3SetInt8TYPE = ::std::option::Option<
    unsafe extern "C" fn(
        fmi3Instance,
        *const fmi3ValueReference,
        usize,
        *const fmi3Int8,
        usize,
    ) -> fmi3Status,
>;
pub type fmi3SetUInt8TYPE = ::std::option::Option<
    unsafe extern "C" fn(
        fmi3Instance,
        *const fmi3ValueReference,
        usize,
        *const fmi3UInt8,
        usize,
    ) -> fmi3Status,
>;
pub type fmi3SetInt16TYPE = ::std::option::Option<
    unsafe extern "C" fn(
        fmi3Instance,
        *const fmi3ValueReference,
        usize,
        *const fmi3Int16,
        usize,
    ) -> fmi3Status,
>;
pub type fmi3SetUInt16TYPE = ::std::option::Option<
    unsafe extern "C" fn(
        fmi3Instance,
        *const fmi3ValueReference,
        usize,
        *const fmi3UInt16,
        usize,
    ) -> fmi3Status,
>;
pub type fmi3SetInt32TYPE = ::std::option::Option<
    unsafe extern "C" fn(
        fmi3Instance,
        *const fmi3ValueReference,
        usize,
        *const fmi3Int32,
        usize,
    ) -> fmi3Status,
>;
pub type fmi3SetUInt32TYPE = ::std::option::Option<
    unsafe extern "C" fn(
        fmi3Instance,
        *const fmi3ValueReference,
        usize,
        *const fmi3UInt32,
        usize,
    ) -> fmi3Status,
>;
pub type fmi3SetInt64TYPE = ::std::option::Option<
    unsafe extern "C" fn(
        fmi3Instance,
        *const fmi3ValueReference,
        usize,
        *const fmi3Int64,
        usize,
    ) -> fmi3Status,
>;
pub type fmi3SetUInt64TYPE = ::std::option::Option<
    unsafe extern "C" fn(
        fmi3Instance,
        *const fmi3ValueReference,
        usize,
        *const fmi3UInt64,
        usize,
    ) -> fmi3Status,
>;
pub type fmi3SetBooleanTYPE = ::std::option::Option<
    unsafe extern "C" fn(
        fmi3Instance,
        *const fmi3ValueReference,
        usize,
        *const fmi3Boolean,
        usize,
    ) -> fmi3Status,
>;
pub type fmi3SetStringTYPE = ::std::option::Option<
    unsafe extern "C" fn(
        fmi3Instance,
        *const fmi3ValueReference,
        usize,
        *const fmi3String,
        usize,
    ) -> fmi3Status,
>;
pub type fmi3SetBinaryTYPE = ::std::option::Option<
    unsafe extern "C" fn(
        fmi3Instance,
        *const fmi3ValueReference,
        usize,
        *const usize,
        *const fmi3Binary,
        usize,
    ) -> fmi3Status,
>;
pub type fmi3SetClockTYPE = ::std::option::Option<
    unsafe extern "C" fn(
        fmi3Instance,
        *const fmi3ValueReference,
        usize,
        *const fmi3Clock,
    ) -> fmi3Status,
>;
pub type fmi3GetNumberOfVariableDependenciesTYPE = ::std::option::Option<
    unsafe extern "C" fn(fmi3Instance, fmi3ValueReference, *mut usize) -> fmi3Status,
>;
pub type fmi3GetVariableDependenciesTYPE = ::std::option::Option<
    unsafe extern "C" fn(
        fmi3Instance,
        fmi3ValueReference,
        *mut usize,
        *mut fmi3ValueReference,
        *mut usize,
        *mut fmi3DependencyKind,
        usize,
    ) -> fmi3Status,
>;
pub type fmi3GetFMUStateTYPE =
    ::std::option::Option<unsafe extern "C" fn(fmi3Instance, *mut fmi3FMUState) -> fmi3Status>;
pub type fmi3SetFMUStateTYPE =
    ::std::option::Option<unsafe extern "C" fn(fmi3Instance, fmi3FMUState) -> fmi3Status>;
pub type fmi3FreeFMUStateTYPE =
    ::std::option::Option<unsafe extern "C" fn(fmi3Instance, *mut fmi3FMUState) -> fmi3Status>;
pub type fmi3SerializedFMUStateSizeTYPE = ::std::option::Option<
    unsafe extern "C" fn(fmi3Instance, fmi3FMUState, *mut usize) -> fmi3Status,
>;
pub type fmi3SerializeFMUStateTYPE = ::std::option::Option<
    unsafe extern "C" fn(fmi3Instance, fmi3FMUState, *mut fmi3Byte, usize) -> fmi3Status,
>;
pub type fmi3DeserializeFMUStateTYPE = ::std::option::Option<
    unsafe extern "C" fn(fmi3Instance, *const fmi3Byte, usize, *mut fmi3FMUState) -> fmi3Status,
>;
pub type fmi3GetDirectionalDerivativeTYPE = ::std::option::Option<
    unsafe extern "C" fn(
        fmi3Instance,
        *const fmi3ValueReference,
        usize,
        *const fmi3ValueReference,
        usize,
        *const fmi3Float64,
        usize,
        *mut fmi3Float64,
        usize,
    ) -> fmi3Status,
>;
pub type fmi3GetAdjointDerivativeTYPE = ::std::option::Option<
    unsafe extern "C" fn(
        fmi3Instance,
        *const fmi3ValueReference,
        usize,
        *const fmi3ValueReference,
        usize,
        *const fmi3Float64,
        usize,
        *mut fmi3Float64,
        usize,
    ) -> fmi3Status,
>;
pub type fmi3EnterConfigurationModeTYPE =
    ::std::option::Option<unsafe extern "C" fn(fmi3Instance) -> fmi3Status>;
pub type fmi3ExitConfigurationModeTYPE =
    ::std::option::Option<unsafe extern "C" fn(fmi3Instance) -> fmi3Status>;
pub type fmi3GetIntervalDecimalTYPE = ::std::option::Option<
    unsafe extern "C" fn(
        fmi3Instance,
        *const fmi3ValueReference,
        usize,
        *mut fmi3Float64,
        *mut fmi3IntervalQualifier,
    ) -> fmi3Status,
>;
pub type fmi3GetIntervalFractionTYPE = ::std::option::Option<
    unsafe extern "C" fn(
        fmi3Instance,
        *const fmi3ValueReference,
        usize,
        *mut fmi3UInt64,
        *mut fmi3UInt64,
        *mut fmi3IntervalQualifier,
    ) -> fmi3Status,
>;
pub type fmi3GetShiftDecimalTYPE = ::std::option::Option<
    unsafe extern "C" fn(
        fmi3Instance,
        *const fmi3ValueReference,
        usize,
        *mut fmi3Float64,
    ) -> fmi3Status,
>;
pub type fmi3GetShiftFractionTYPE = ::std::option::Option<
    unsafe extern "C" fn(
        fmi3Instance,
        *const fmi3ValueReference,
        usize,
        *mut fmi3UInt64,
        *mut fmi3UInt64,
    ) -> fmi3Status,
>;
pub type fmi3SetIntervalDecimalTYPE = ::std::option::Option<
    unsafe extern "C" fn(
        fmi3Instance,
        *const fmi3ValueReference,
        usize,
        *const fmi3Float64,
    ) -> fmi3Status,
>;
pub type fmi3SetIntervalFractionTYPE = ::std::option::Option<
    unsafe extern "C" fn(
        fmi3Instance,
        *const fmi3ValueReference,
        usize,
        *const fmi3UInt64,
        *const fmi3UInt64,
    ) -> fmi3Status,
>;
pub type fmi3SetShiftDecimalTYPE = ::std::option::Option<
    unsafe extern "C" fn(
        fmi3Instance,
        *const fmi3ValueReference,
        usize,
        *const fmi3Float64,
    ) -> fmi3Status,
>;
pub type fmi3SetShiftFractionTYPE = ::std::option::Option<
    unsafe extern "C" fn(
        fmi3Instance,
        *const fmi3ValueReference,
        usize,
        *const fmi3UInt64,
        *const fmi3UInt64,
    ) -> fmi3Status,
>;
pub type fmi3EvaluateDiscreteStatesTYPE =
    ::std::option::Option<unsafe extern "C" fn(fmi3Instance) -> fmi3Status>;
pub type fmi3UpdateDiscreteStatesTYPE = ::std::option::Option<
    unsafe extern "C" fn(
        fmi3Instance,
        *mut fmi3Boolean,
        *mut fmi3Boolean,
        *mut fmi3Boolean,
        *mut fmi3Boolean,
        *mut fmi3Boolean,
        *mut fmi3Float64,
    ) -> fmi3Status,
>;
pub type fmi3EnterContinuousTimeModeTYPE =
    ::std::option::Option<unsafe extern "C" fn(fmi3Instance) -> fmi3Status>;
pub type fmi3CompletedIntegratorStepTYPE = ::std::option::Option<
    unsafe extern "C" fn(
        fmi3Instance,
        fmi3Boolean,
        *mut fmi3Boolean,
        *mut fmi3Boolean,
    ) -> fmi3Status,
>;
pub type fmi3SetTimeTYPE =
    ::std::option::Option<unsafe extern "C" fn(fmi3Instance, fmi3Float64) -> fmi3Status>;
pub type fmi3SetContinuousStatesTYPE = ::std::option::Option<
    unsafe extern "C" fn(fmi3Instance, *const fmi3Float64, usize) -> fmi3Status,
>;
pub type fmi3GetContinuousStateDerivativesTYPE = ::std::option::Option<
    unsafe extern "C" fn(fmi3Instance, *mut fmi3Float64, usize) -> fmi3Status,
>;
pub type fmi3GetEventIndicatorsTYPE = ::std::option::Option<
    unsafe extern "C" fn(fmi3Instance, *mut fmi3Float64, usize) -> fmi3Status,
>;
pub type fmi3GetContinuousStatesTYPE = ::std::option::Option<
    unsafe extern "C" fn(fmi3Instance, *mut fmi3Float64, usize) -> fmi3Status,
>;
pub type fmi3GetNominalsOfContinuousStatesTYPE = ::std::option::Option<
    unsafe extern "C" fn(fmi3Instance, *mut fmi3Float64, usize) -> fmi3Status,
>;
pub type fmi3GetNumberOfEventIndicatorsTYPE =
    ::std::option::Option<unsafe extern "C" fn(fmi3Instance, *mut usize) -> fmi3Status>;
pub type fmi3GetNumberOfContinuousStatesTYPE =
    ::std::option::Option<unsafe extern "C" fn(fmi3Instance, *mut usize) -> fmi3Status>;
pub type fmi3EnterStepModeTYPE =
    ::std::option::Option<unsafe extern "C" fn(fmi3Instance) -> fmi3Status>;
pub type fmi3GetOutputDerivativesTYPE = ::std::option::Option<
    unsafe extern "C" fn(
        fmi3Instance,
        *const fmi3ValueReference,
        usize,
        *const fmi3Int32,
        *mut fmi3Float64,
        usize,
    ) -> fmi3Status,
>;
pub type fmi3DoStepTYPE = ::std::option::Option<
    unsafe extern "C" fn(
        fmi3Instance,
        fmi3Float64,
        fmi3Float64,
        fmi3Boolean,
        *mut fmi3Boolean,
        *mut fmi3Boolean,
        *mut fmi3Boolean,
        *mut fmi3Float64,
    ) -> fmi3Status,
>;
pub type fmi3ActivateModelPartitionTYPE = ::std::option::Option<
    unsafe extern "C" fn(fmi3Instance, fmi3ValueReference, fmi3Float64) -> fmi3Status,
>;

/// Every type above equals the fmi-sys crate's (bindgen over the same headers).
#[cfg(feature = "fmi-sys-check")]
mod against_fmi_sys {
    use fmi_sys::fmi3 as theirs;
    const _: fn(super::fmi3Instance) -> theirs::fmi3Instance = |x| x;
    const _: fn(super::fmi3InstanceEnvironment) -> theirs::fmi3InstanceEnvironment = |x| x;
    const _: fn(super::fmi3FMUState) -> theirs::fmi3FMUState = |x| x;
    const _: fn(super::fmi3ValueReference) -> theirs::fmi3ValueReference = |x| x;
    const _: fn(super::fmi3Float32) -> theirs::fmi3Float32 = |x| x;
    const _: fn(super::fmi3Float64) -> theirs::fmi3Float64 = |x| x;
    const _: fn(super::fmi3Int8) -> theirs::fmi3Int8 = |x| x;
    const _: fn(super::fmi3UInt8) -> theirs::fmi3UInt8 = |x| x;
    const _: fn(super::fmi3Int16) -> theirs::fmi3Int16 = |x| x;
    const _: fn(super::fmi3UInt16) -> theirs::fmi3UInt16 = |x| x;
    const _: fn(super::fmi3Int32) -> theirs::fmi3Int32 = |x| x;
    const _: fn(super::fmi3UInt32) -> theirs::fmi3UInt32 = |x| x;
    const _: fn(super::fmi3Int64) -> theirs::fmi3Int64 = |x| x;
    const _: fn(super::fmi3UInt64) -> theirs::fmi3UInt64 = |x| x;
    const _: fn(super::fmi3Boolean) -> theirs::fmi3Boolean = |x| x;
    const _: fn(super::fmi3Char) -> theirs::fmi3Char = |x| x;
    const _: fn(super::fmi3String) -> theirs::fmi3String = |x| x;
    const _: fn(super::fmi3Byte) -> theirs::fmi3Byte = |x| x;
    const _: fn(super::fmi3Binary) -> theirs::fmi3Binary = |x| x;
    const _: fn(super::fmi3Clock) -> theirs::fmi3Clock = |x| x;
    const _: fn(super::fmi3Status) -> theirs::fmi3Status = |x| x;
    const _: fn(super::fmi3DependencyKind) -> theirs::fmi3DependencyKind = |x| x;
    const _: fn(super::fmi3IntervalQualifier) -> theirs::fmi3IntervalQualifier = |x| x;
    const _: fn(super::fmi3LogMessageCallback) -> theirs::fmi3LogMessageCallback = |x| x;
    const _: fn(super::fmi3ClockUpdateCallback) -> theirs::fmi3ClockUpdateCallback = |x| x;
    const _: fn(super::fmi3IntermediateUpdateCallback) -> theirs::fmi3IntermediateUpdateCallback =
        |x| x;
    const _: fn(super::fmi3LockPreemptionCallback) -> theirs::fmi3LockPreemptionCallback = |x| x;
    const _: fn(super::fmi3UnlockPreemptionCallback) -> theirs::fmi3UnlockPreemptionCallback =
        |x| x;
    const _: fn(super::fmi3GetVersionTYPE) -> theirs::fmi3GetVersionTYPE = |x| x;
    const _: fn(super::fmi3SetDebugLoggingTYPE) -> theirs::fmi3SetDebugLoggingTYPE = |x| x;
    const _: fn(
        super::fmi3InstantiateModelExchangeTYPE,
    ) -> theirs::fmi3InstantiateModelExchangeTYPE = |x| x;
    const _: fn(super::fmi3InstantiateCoSimulationTYPE) -> theirs::fmi3InstantiateCoSimulationTYPE =
        |x| x;
    const _: fn(
        super::fmi3InstantiateScheduledExecutionTYPE,
    ) -> theirs::fmi3InstantiateScheduledExecutionTYPE = |x| x;
    const _: fn(super::fmi3FreeInstanceTYPE) -> theirs::fmi3FreeInstanceTYPE = |x| x;
    const _: fn(super::fmi3EnterInitializationModeTYPE) -> theirs::fmi3EnterInitializationModeTYPE =
        |x| x;
    const _: fn(super::fmi3ExitInitializationModeTYPE) -> theirs::fmi3ExitInitializationModeTYPE =
        |x| x;
    const _: fn(super::fmi3EnterEventModeTYPE) -> theirs::fmi3EnterEventModeTYPE = |x| x;
    const _: fn(super::fmi3TerminateTYPE) -> theirs::fmi3TerminateTYPE = |x| x;
    const _: fn(super::fmi3ResetTYPE) -> theirs::fmi3ResetTYPE = |x| x;
    const _: fn(super::fmi3GetFloat32TYPE) -> theirs::fmi3GetFloat32TYPE = |x| x;
    const _: fn(super::fmi3GetFloat64TYPE) -> theirs::fmi3GetFloat64TYPE = |x| x;
    const _: fn(super::fmi3GetInt8TYPE) -> theirs::fmi3GetInt8TYPE = |x| x;
    const _: fn(super::fmi3GetUInt8TYPE) -> theirs::fmi3GetUInt8TYPE = |x| x;
    const _: fn(super::fmi3GetInt16TYPE) -> theirs::fmi3GetInt16TYPE = |x| x;
    const _: fn(super::fmi3GetUInt16TYPE) -> theirs::fmi3GetUInt16TYPE = |x| x;
    const _: fn(super::fmi3GetInt32TYPE) -> theirs::fmi3GetInt32TYPE = |x| x;
    const _: fn(super::fmi3GetUInt32TYPE) -> theirs::fmi3GetUInt32TYPE = |x| x;
    const _: fn(super::fmi3GetInt64TYPE) -> theirs::fmi3GetInt64TYPE = |x| x;
    const _: fn(super::fmi3GetUInt64TYPE) -> theirs::fmi3GetUInt64TYPE = |x| x;
    const _: fn(super::fmi3GetBooleanTYPE) -> theirs::fmi3GetBooleanTYPE = |x| x;
    const _: fn(super::fmi3GetStringTYPE) -> theirs::fmi3GetStringTYPE = |x| x;
    const _: fn(super::fmi3GetBinaryTYPE) -> theirs::fmi3GetBinaryTYPE = |x| x;
    const _: fn(super::fmi3GetClockTYPE) -> theirs::fmi3GetClockTYPE = |x| x;
    const _: fn(super::fmi3SetFloat32TYPE) -> theirs::fmi3SetFloat32TYPE = |x| x;
    const _: fn(super::fmi3SetFloat64TYPE) -> theirs::fmi3SetFloat64TYPE = |x| x;
    const _: fn(super::fmi3SetInt8TYPE) -> theirs::fmi3SetInt8TYPE = |x| x;
    const _: fn(super::fmi3SetUInt8TYPE) -> theirs::fmi3SetUInt8TYPE = |x| x;
    const _: fn(super::fmi3SetInt16TYPE) -> theirs::fmi3SetInt16TYPE = |x| x;
    const _: fn(super::fmi3SetUInt16TYPE) -> theirs::fmi3SetUInt16TYPE = |x| x;
    const _: fn(super::fmi3SetInt32TYPE) -> theirs::fmi3SetInt32TYPE = |x| x;
    const _: fn(super::fmi3SetUInt32TYPE) -> theirs::fmi3SetUInt32TYPE = |x| x;
    const _: fn(super::fmi3SetInt64TYPE) -> theirs::fmi3SetInt64TYPE = |x| x;
    const _: fn(super::fmi3SetUInt64TYPE) -> theirs::fmi3SetUInt64TYPE = |x| x;
    const _: fn(super::fmi3SetBooleanTYPE) -> theirs::fmi3SetBooleanTYPE = |x| x;
    const _: fn(super::fmi3SetStringTYPE) -> theirs::fmi3SetStringTYPE = |x| x;
    const _: fn(super::fmi3SetBinaryTYPE) -> theirs::fmi3SetBinaryTYPE = |x| x;
    const _: fn(super::fmi3SetClockTYPE) -> theirs::fmi3SetClockTYPE = |x| x;
    const _: fn(
        super::fmi3GetNumberOfVariableDependenciesTYPE,
    ) -> theirs::fmi3GetNumberOfVariableDependenciesTYPE = |x| x;
    const _: fn(super::fmi3GetVariableDependenciesTYPE) -> theirs::fmi3GetVariableDependenciesTYPE =
        |x| x;
    const _: fn(super::fmi3GetFMUStateTYPE) -> theirs::fmi3GetFMUStateTYPE = |x| x;
    const _: fn(super::fmi3SetFMUStateTYPE) -> theirs::fmi3SetFMUStateTYPE = |x| x;
    const _: fn(super::fmi3FreeFMUStateTYPE) -> theirs::fmi3FreeFMUStateTYPE = |x| x;
    const _: fn(super::fmi3SerializedFMUStateSizeTYPE) -> theirs::fmi3SerializedFMUStateSizeTYPE =
        |x| x;
    const _: fn(super::fmi3SerializeFMUStateTYPE) -> theirs::fmi3SerializeFMUStateTYPE = |x| x;
    const _: fn(super::fmi3DeserializeFMUStateTYPE) -> theirs::fmi3DeserializeFMUStateTYPE = |x| x;
    const _: fn(
        super::fmi3GetDirectionalDerivativeTYPE,
    ) -> theirs::fmi3GetDirectionalDerivativeTYPE = |x| x;
    const _: fn(super::fmi3GetAdjointDerivativeTYPE) -> theirs::fmi3GetAdjointDerivativeTYPE =
        |x| x;
    const _: fn(super::fmi3EnterConfigurationModeTYPE) -> theirs::fmi3EnterConfigurationModeTYPE =
        |x| x;
    const _: fn(super::fmi3ExitConfigurationModeTYPE) -> theirs::fmi3ExitConfigurationModeTYPE =
        |x| x;
    const _: fn(super::fmi3GetIntervalDecimalTYPE) -> theirs::fmi3GetIntervalDecimalTYPE = |x| x;
    const _: fn(super::fmi3GetIntervalFractionTYPE) -> theirs::fmi3GetIntervalFractionTYPE = |x| x;
    const _: fn(super::fmi3GetShiftDecimalTYPE) -> theirs::fmi3GetShiftDecimalTYPE = |x| x;
    const _: fn(super::fmi3GetShiftFractionTYPE) -> theirs::fmi3GetShiftFractionTYPE = |x| x;
    const _: fn(super::fmi3SetIntervalDecimalTYPE) -> theirs::fmi3SetIntervalDecimalTYPE = |x| x;
    const _: fn(super::fmi3SetIntervalFractionTYPE) -> theirs::fmi3SetIntervalFractionTYPE = |x| x;
    const _: fn(super::fmi3SetShiftDecimalTYPE) -> theirs::fmi3SetShiftDecimalTYPE = |x| x;
    const _: fn(super::fmi3SetShiftFractionTYPE) -> theirs::fmi3SetShiftFractionTYPE = |x| x;
    const _: fn(super::fmi3EvaluateDiscreteStatesTYPE) -> theirs::fmi3EvaluateDiscreteStatesTYPE =
        |x| x;
    const _: fn(super::fmi3UpdateDiscreteStatesTYPE) -> theirs::fmi3UpdateDiscreteStatesTYPE =
        |x| x;
    const _: fn(super::fmi3EnterContinuousTimeModeTYPE) -> theirs::fmi3EnterContinuousTimeModeTYPE =
        |x| x;
    const _: fn(super::fmi3CompletedIntegratorStepTYPE) -> theirs::fmi3CompletedIntegratorStepTYPE =
        |x| x;
    const _: fn(super::fmi3SetTimeTYPE) -> theirs::fmi3SetTimeTYPE = |x| x;
    const _: fn(super::fmi3SetContinuousStatesTYPE) -> theirs::fmi3SetContinuousStatesTYPE = |x| x;
    const _: fn(
        super::fmi3GetContinuousStateDerivativesTYPE,
    ) -> theirs::fmi3GetContinuousStateDerivativesTYPE = |x| x;
    const _: fn(super::fmi3GetEventIndicatorsTYPE) -> theirs::fmi3GetEventIndicatorsTYPE = |x| x;
    const _: fn(super::fmi3GetContinuousStatesTYPE) -> theirs::fmi3GetContinuousStatesTYPE = |x| x;
    const _: fn(
        super::fmi3GetNominalsOfContinuousStatesTYPE,
    ) -> theirs::fmi3GetNominalsOfContinuousStatesTYPE = |x| x;
    const _: fn(
        super::fmi3GetNumberOfEventIndicatorsTYPE,
    ) -> theirs::fmi3GetNumberOfEventIndicatorsTYPE = |x| x;
    const _: fn(
        super::fmi3GetNumberOfContinuousStatesTYPE,
    ) -> theirs::fmi3GetNumberOfContinuousStatesTYPE = |x| x;
    const _: fn(super::fmi3EnterStepModeTYPE) -> theirs::fmi3EnterStepModeTYPE = |x| x;
    const _: fn(super::fmi3GetOutputDerivativesTYPE) -> theirs::fmi3GetOutputDerivativesTYPE =
        |x| x;
    const _: fn(super::fmi3DoStepTYPE) -> theirs::fmi3DoStepTYPE = |x| x;
    const _: fn(super::fmi3ActivateModelPartitionTYPE) -> theirs::fmi3ActivateModelPartitionTYPE =
        |x| x;
    const _: &[u8; 4] = theirs::fmi3Version;
}
