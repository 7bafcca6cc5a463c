//! Logging through the importer's `logMessage` callback, by category (the `LogCategories` of
//! modelDescription.xml).
//!
//! Status categories (`logStatusWarning`, `logStatusDiscard`, `logStatusError`,
//! `logStatusFatal`) explain a non-OK return: the standard asks the FMU to say why, so they are
//! always delivered. `loggingOn` (at instantiation and through `fmi3SetDebugLogging`) switches
//! the debug category `logEvents` (initialization, steps, early returns, states), and a
//! category list given with `loggingOn = true` restricts the debug output to the categories
//! named.

use super::sys::{
    fmi3InstanceEnvironment, fmi3LogMessageCallback, fmi3Status, fmi3Status_fmi3Discard,
    fmi3Status_fmi3Error, fmi3Status_fmi3Fatal, fmi3Status_fmi3OK, fmi3Status_fmi3Warning,
};
use std::cell::{Cell, RefCell};
use std::ffi::CString;

/// A log category.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Category {
    /// Debug: what the FMU does (initialization, scene loading, steps, early return, states).
    Events,
    /// A call that returned fmi3Warning.
    Warning,
    /// A call that returned fmi3Discard.
    Discard,
    /// A call that returned fmi3Error.
    Error,
    /// A call that returned fmi3Fatal.
    Fatal,
}

impl Category {
    /// All categories, in the order of modelDescription.xml.
    pub const ALL: [Category; 5] = [
        Category::Events,
        Category::Warning,
        Category::Discard,
        Category::Error,
        Category::Fatal,
    ];

    /// The category's name in modelDescription.xml.
    pub fn name(self) -> &'static str {
        match self {
            Category::Events => "logEvents",
            Category::Warning => "logStatusWarning",
            Category::Discard => "logStatusDiscard",
            Category::Error => "logStatusError",
            Category::Fatal => "logStatusFatal",
        }
    }

    /// Its description in modelDescription.xml.
    pub fn description(self) -> &'static str {
        match self {
            Category::Events => "Debug: initialization, scene loading, communication steps, early returns, FMU states",
            Category::Warning => "Why a call returned fmi3Warning (always logged)",
            Category::Discard => "Why a call returned fmi3Discard, e.g. a stability guard that tripped (always logged)",
            Category::Error => "Why a call returned fmi3Error: bad scene, parameter or input, illegal call (always logged)",
            Category::Fatal => "Why a call returned fmi3Fatal (always logged)",
        }
    }

    /// The category called `name`.
    pub fn from_name(name: &str) -> Option<Category> {
        Category::ALL.into_iter().find(|c| c.name() == name)
    }

    /// The status reported with a message of this category.
    pub fn status(self) -> fmi3Status {
        match self {
            Category::Events => fmi3Status_fmi3OK,
            Category::Warning => fmi3Status_fmi3Warning,
            Category::Discard => fmi3Status_fmi3Discard,
            Category::Error => fmi3Status_fmi3Error,
            Category::Fatal => fmi3Status_fmi3Fatal,
        }
    }

    fn is_debug(self) -> bool {
        self == Category::Events
    }
}

/// The importer's logger and the instance's debug-logging settings.
pub struct Logger {
    callback: fmi3LogMessageCallback,
    env: fmi3InstanceEnvironment,
    initial_on: bool,
    on: Cell<bool>,
    /// Debug categories enabled; None = all.
    enabled: RefCell<Option<Vec<Category>>>,
}

impl Logger {
    /// A logger calling `callback(env, …)` (none when NULL), with debug logging `logging_on`.
    pub fn new(
        callback: fmi3LogMessageCallback,
        env: fmi3InstanceEnvironment,
        logging_on: bool,
    ) -> Self {
        Logger {
            callback,
            env,
            initial_on: logging_on,
            on: Cell::new(logging_on),
            enabled: RefCell::new(None),
        }
    }

    /// `fmi3SetDebugLogging`: unknown category names are returned as an error.
    pub fn set_debug_logging(&self, on: bool, categories: &[String]) -> Result<(), String> {
        let mut list = Vec::new();
        for c in categories {
            match Category::from_name(c) {
                Some(cat) => list.push(cat),
                None => {
                    let known: Vec<&str> = Category::ALL.iter().map(|c| c.name()).collect();
                    return Err(format!(
                        "unknown log category \"{c}\" (this FMU has {})",
                        known.join(", ")
                    ));
                }
            }
        }
        self.on.set(on);
        *self.enabled.borrow_mut() = if on && !list.is_empty() {
            Some(list)
        } else {
            None
        };
        Ok(())
    }

    /// Back to the settings given at instantiation (`fmi3Reset`).
    pub fn reset(&self) {
        self.on.set(self.initial_on);
        *self.enabled.borrow_mut() = None;
    }

    /// Whether a message of `category` would be delivered.
    pub fn enabled(&self, category: Category) -> bool {
        if self.callback.is_none() {
            return false;
        }
        if !category.is_debug() {
            return true;
        }
        self.on.get()
            && self
                .enabled
                .try_borrow()
                .map(|e| e.as_ref().is_none_or(|l| l.contains(&category)))
                .unwrap_or(false)
    }

    /// Sends `message` under `category` when enabled.
    pub fn log(&self, category: Category, message: &str) {
        if !self.enabled(category) {
            return;
        }
        let Some(cb) = self.callback else { return };
        let cat = CString::new(category.name()).unwrap_or_default();
        let msg = CString::new(message.replace('\0', "\\0")).unwrap_or_default();
        // SAFETY: the importer handed this callback and its environment pointer to
        // fmi3InstantiateCoSimulation; the standard requires both to stay valid until
        // fmi3FreeInstance. Both strings are NUL-terminated and outlive the call.
        unsafe { cb(self.env, category.status(), cat.as_ptr(), msg.as_ptr()) };
    }
}
