//! The FMI 3.0 Co-Simulation state machine as data: the modes, the calls it rules, the table
//! of the modes in which each call is allowed ([`allowed`]), and the status and failure types
//! every layer returns. No instance here: [`super::instance`] and [`super::state`] both use
//! these types, and neither imports the other for them.
//!
//! Modes: Instantiated → InitializationMode → StepMode (⇄ IntermediateUpdateMode inside
//! `fmi3DoStep`) → Terminated, `fmi3Reset` back to Instantiated from any of them, and Error,
//! entered by every call that returns fmi3Error (an illegal call included) except a refused
//! value ([`Failure::refused`]), from which only `fmi3SetFMUState`, `fmi3Reset` and
//! `fmi3FreeInstance` lead on (FMI 3.0 §2.2.4).

use super::logging::Category;
use serde::{Deserialize, Serialize};

/// State of the FMI 3.0 Co-Simulation state machine (no event or configuration mode: the FMU
/// declares `hasEventMode="false"` and has no structural parameters).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub enum Mode {
    /// After instantiation or reset: parameters and inputs may be set.
    Instantiated,
    /// Between fmi3EnterInitializationMode and fmi3ExitInitializationMode.
    InitializationMode,
    /// Communication steps.
    StepMode,
    /// Inside the intermediate-update callback of fmi3DoStep: inputs may be set.
    IntermediateUpdateMode,
    /// After fmi3Terminate: outputs may still be read.
    Terminated,
    /// After a call returned fmi3Error.
    Error,
}

/// The functions the state machine rules, for [`allowed`].
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Call {
    /// fmi3SetDebugLogging.
    SetDebugLogging,
    /// fmi3FreeInstance.
    FreeInstance,
    /// fmi3EnterInitializationMode.
    EnterInitializationMode,
    /// fmi3ExitInitializationMode.
    ExitInitializationMode,
    /// fmi3Terminate.
    Terminate,
    /// fmi3Reset.
    Reset,
    /// fmi3Get{Float64, UInt64, …}.
    Get,
    /// fmi3Set{Float64, UInt64, …} (each variable's causality narrows it further).
    Set,
    /// fmi3GetFMUState, fmi3SerializedFMUStateSize, fmi3SerializeFMUState.
    GetFmuState,
    /// fmi3SetFMUState, fmi3DeserializeFMUState.
    SetFmuState,
    /// fmi3FreeFMUState.
    FreeFmuState,
    /// fmi3DoStep.
    DoStep,
}

/// The modes in which `call` is allowed.
pub fn allowed(call: Call) -> &'static [Mode] {
    use Mode::*;
    match call {
        Call::SetDebugLogging | Call::FreeFmuState => &[
            Instantiated,
            InitializationMode,
            StepMode,
            IntermediateUpdateMode,
            Terminated,
            Error,
        ],
        Call::FreeInstance | Call::Reset | Call::SetFmuState => &[
            Instantiated,
            InitializationMode,
            StepMode,
            Terminated,
            Error,
        ],
        Call::EnterInitializationMode => &[Instantiated],
        Call::ExitInitializationMode => &[InitializationMode],
        Call::Terminate | Call::DoStep => &[StepMode],
        Call::Get => &[InitializationMode, StepMode, Terminated],
        Call::Set => &[
            Instantiated,
            InitializationMode,
            StepMode,
            IntermediateUpdateMode,
        ],
        Call::GetFmuState => &[Instantiated, InitializationMode, StepMode, Terminated],
    }
}

/// Return status of the safe layer (mapped to `fmi3Status` by the shell).
#[derive(Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord)]
pub enum Status {
    /// fmi3OK.
    Ok,
    /// fmi3Warning.
    Warning,
    /// fmi3Discard.
    Discard,
    /// fmi3Error.
    Error,
    /// fmi3Fatal.
    Fatal,
}

/// Why a call did not succeed; the shell logs `message` under the status's category.
#[derive(Clone, Debug, PartialEq)]
pub struct Failure {
    /// Discard, Error or Fatal.
    pub status: Status,
    /// What went wrong, for the importer's log.
    pub message: String,
    /// An fmi3Error that moves the instance to its Error mode (every one but a refused value).
    pub enters_error: bool,
}

impl Failure {
    /// An fmi3Error; the instance enters its Error mode.
    pub fn error(message: impl Into<String>) -> Self {
        Failure {
            status: Status::Error,
            message: message.into(),
            enters_error: true,
        }
    }

    /// An fmi3Error for a call refused before it changed anything (a wrong `nValues`, a
    /// non-finite or out-of-range input): logged, but the instance stays in its mode and
    /// usable, and the variables keep their values.
    pub fn refused(message: impl Into<String>) -> Self {
        Failure {
            status: Status::Error,
            message: message.into(),
            enters_error: false,
        }
    }

    /// An fmi3Discard.
    pub fn discard(message: impl Into<String>) -> Self {
        Failure {
            status: Status::Discard,
            message: message.into(),
            enters_error: false,
        }
    }

    /// The log category of this failure.
    pub fn category(&self) -> Category {
        match self.status {
            Status::Ok => Category::Events,
            Status::Warning => Category::Warning,
            Status::Discard => Category::Discard,
            Status::Error => Category::Error,
            Status::Fatal => Category::Fatal,
        }
    }
}

/// Result of the safe layer.
pub type Res<T> = std::result::Result<T, Failure>;

/// Checks that `call` is allowed in `mode`.
pub fn check(call: Call, mode: Mode) -> Res<()> {
    if allowed(call).contains(&mode) {
        Ok(())
    } else {
        let modes: Vec<String> = allowed(call).iter().map(|m| format!("{m:?}")).collect();
        Err(Failure::error(format!(
            "not allowed in {mode:?} (allowed in: {})",
            modes.join(", ")
        )))
    }
}
