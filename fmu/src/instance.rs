//! One FMU instance: the FMI 2.0 Co-Simulation state machine, logging through the master's
//! callback, the core slave it drives and the FMU states it has handed out.

use std::collections::HashMap;
use std::ffi::{CStr, CString};

use tibiafmu::cosim::Slave;
use tibiafmu::fmi::types::*;

/// States of FMI 2.0 CS (section 4.2.4), as bits so a call's allowed states are one mask.
pub type State = u32;
pub const INSTANTIATED: State = 1 << 0;
pub const INITIALIZATION_MODE: State = 1 << 1;
pub const STEP_COMPLETE: State = 1 << 2;
pub const STEP_FAILED: State = 1 << 3;
pub const TERMINATED: State = 1 << 4;
pub const ERROR: State = 1 << 5;
pub const FATAL: State = 1 << 6;

/// The whole call-sequence contract in one place: which states each function may be called in.
pub mod allowed {
    use super::*;
    const ANY: State = INSTANTIATED | INITIALIZATION_MODE | STEP_COMPLETE | STEP_FAILED | TERMINATED | ERROR;
    pub const SET_DEBUG_LOGGING: State = ANY;
    pub const SETUP_EXPERIMENT: State = INSTANTIATED;
    pub const ENTER_INITIALIZATION_MODE: State = INSTANTIATED;
    pub const EXIT_INITIALIZATION_MODE: State = INITIALIZATION_MODE;
    pub const TERMINATE: State = STEP_COMPLETE | STEP_FAILED;
    pub const RESET: State = ANY;
    pub const GET_REAL: State = INITIALIZATION_MODE | STEP_COMPLETE | STEP_FAILED | TERMINATED | ERROR;
    pub const SET_REAL: State = INSTANTIATED | INITIALIZATION_MODE | STEP_COMPLETE;
    pub const GET_OTHER: State = GET_REAL;
    pub const SET_OTHER: State = SET_REAL;
    // in the error state too: restoring a saved state is how a master recovers from fmi2Error
    pub const GET_FMU_STATE: State = ANY;
    pub const SET_FMU_STATE: State = ANY;
    pub const FREE_FMU_STATE: State = ANY;
    pub const SERIALIZE: State = ANY;
    pub const DIRECTIONAL_DERIVATIVE: State = INITIALIZATION_MODE | STEP_COMPLETE | STEP_FAILED | TERMINATED | ERROR;
    pub const SET_INPUT_DERIVATIVES: State = INSTANTIATED | INITIALIZATION_MODE | STEP_COMPLETE;
    pub const GET_OUTPUT_DERIVATIVES: State = STEP_COMPLETE | STEP_FAILED | TERMINATED | ERROR;
    pub const DO_STEP: State = STEP_COMPLETE;
    pub const CANCEL_STEP: State = 0; // never: steps are synchronous
    pub const GET_STATUS: State = STEP_COMPLETE | STEP_FAILED | TERMINATED;
}

pub fn state_name(s: State) -> &'static str {
    match s {
        INSTANTIATED => "instantiated",
        INITIALIZATION_MODE => "initializationMode",
        STEP_COMPLETE => "stepComplete",
        STEP_FAILED => "stepFailed",
        TERMINATED => "terminated",
        ERROR => "error",
        FATAL => "fatal",
        _ => "unknown",
    }
}

/// Log categories declared in modelDescription.xml.
pub const CATEGORIES: [&str; 4] = ["logEvents", "logStatusWarning", "logStatusError", "logAll"];

pub struct Instance {
    pub name: CString,
    pub callbacks: fmi2CallbackFunctions,
    pub logging_on: bool,
    /// Enabled categories, indexed like [`CATEGORIES`].
    pub enabled: [bool; 4],
    pub state: State,
    pub slave: Box<dyn Slave>,
    pub start_time: f64,
    pub stop_time: Option<f64>,
    /// The FMU states handed out and not yet freed, by address (the `fmi2FMUstate` the master
    /// holds). They are freed with the instance.
    pub states: HashMap<usize, Box<Snapshot>>,
}

/// An FMU state: the slave's blob ([`Slave::snapshot`]), which says for itself whether it was
/// taken before or after initialization ended.
pub struct Snapshot(pub Vec<u8>);

impl Instance {
    /// Sends a message to the master's logger, with "%s" as the format so the text is never
    /// interpreted. Errors are always reported; other messages follow fmi2SetDebugLogging.
    pub fn log(&self, status: fmi2Status, category: &str, msg: &str) {
        let idx = CATEGORIES.iter().position(|c| *c == category).unwrap_or(3);
        let always = status >= fmi2Error;
        if !always && !(self.logging_on && (self.enabled[idx] || self.enabled[3])) {
            return;
        }
        log_raw(&self.callbacks, &self.name, status, category, msg);
    }

    pub fn event(&self, msg: &str) {
        self.log(fmi2OK, "logEvents", msg);
    }

    /// Logs an error and puts the instance into the error state (FMI 2.0: after fmi2Error only
    /// fmi2Reset, fmi2FreeInstance and queries may follow).
    pub fn fail(&mut self, function: &str, msg: &str) -> fmi2Status {
        self.log(fmi2Error, "logStatusError", &format!("{function}: {msg}"));
        self.state = ERROR;
        fmi2Error
    }

    /// Keeps a new FMU state and returns the pointer the master gets for it.
    pub fn keep(&mut self, bytes: Vec<u8>) -> fmi2FMUstate {
        let b = Box::new(Snapshot(bytes));
        let p = &*b as *const Snapshot as fmi2FMUstate;
        self.states.insert(p as usize, b);
        p
    }

    /// The FMU state behind a pointer the master passed, if this instance handed it out and it
    /// is not freed: any other pointer (another instance's state, a freed one, garbage) is
    /// refused without being read.
    pub fn state(&mut self, function: &str, p: fmi2FMUstate) -> Result<&mut Snapshot, fmi2Status> {
        if p.is_null() {
            return Err(self.fail(function, "FMUstate is NULL"));
        }
        if !self.states.contains_key(&(p as usize)) {
            return Err(self.fail(function, "not an FMU state of this instance (freed, from another instance, or never handed out)"));
        }
        Ok(self.states.get_mut(&(p as usize)).expect("present"))
    }

    /// Checks the call sequence; on violation logs why and returns fmi2Error, which (as every
    /// fmi2Error) leaves the instance in the error state until fmi2Reset.
    pub fn allow(&mut self, function: &str, mask: State) -> Result<(), fmi2Status> {
        if self.state & mask != 0 {
            return Ok(());
        }
        if self.state == FATAL {
            return Err(fmi2Fatal);
        }
        let msg = format!("illegal call sequence: not allowed in state {}", state_name(self.state));
        Err(self.fail(function, &msg))
    }
}

/// Logs through a callback table without an instance (e.g. from fmi2Instantiate).
pub fn log_raw(cb: &fmi2CallbackFunctions, name: &CStr, status: fmi2Status, category: &str, msg: &str) {
    let Some(logger) = cb.logger else { return };
    let cat = CString::new(category).unwrap_or_default();
    let text = CString::new(msg.replace('\0', " ")).unwrap_or_default();
    // SAFETY: the master gave us this logger for exactly this signature; every string is a
    // valid NUL-terminated C string that outlives the call; "%s" takes one char* argument.
    unsafe { logger(cb.componentEnvironment, name.as_ptr(), status, cat.as_ptr(), c"%s".as_ptr(), text.as_ptr()) };
}
