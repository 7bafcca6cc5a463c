//! The FMI 3.0 Co-Simulation layer: the solver as an FMU.
//!
//! Layers, outermost first:
//!
//! - [`api`]: the 75 `fmi3*` C functions, a thin shell that checks pointers, turns C arrays
//!   and strings into Rust values and catches every panic (the crate's `unsafe` lives here and
//!   in the two callback wrappers of [`logging`] and [`instance`]);
//! - [`instance`]: the safe instance: the state machine with its table of allowed modes,
//!   variable access, loading the scene from `resources/`, communication steps with
//!   subcycling and intermediate update, FMU states;
//! - the model: [`Scene`](crate::scene::Scene), [`World`](crate::World) and
//!   [`Stepper`](crate::Stepper), which know nothing of FMI.
//!
//! [`variables`] is the one table of variables (value references, types, units, bindings)
//! from which both the C API and the packager's modelDescription.xml come; [`token`] ties
//! modelDescription.xml to the packaged scene; [`state`] holds and serializes FMU states.

pub mod api;
pub mod instance;
pub mod logging;
pub mod mode;
pub mod rollback;
pub mod state;
pub mod sys;
pub mod token;
pub mod variables;
