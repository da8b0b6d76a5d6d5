//! FMI 2.0 Co-Simulation exports of the tibiafmu FMU: all 34 functions a CS FMU has.
//!
//! Each export is a thin shim: catch panics, check pointers, check the call sequence
//! ([`instance::allowed`]), convert arguments, call the core's `cosim::Slave` (lists of
//! values through `cosim::requests`). One library serves every model (the beam, the solid
//! twin, the leg): the resource file says which, and each FMU carries it under its own model
//! identifier. No global mutable state: every instance owns everything it uses, its FMU
//! states included, so instances on different threads are independent.
//!
//! **Every refusal is fmi2Error**, logged, and leaves the instance in the error state, from
//! which fmi2Reset, fmi2FreeInstance, the getters and fmi2SetFMUstate lead out. That includes a
//! step whose state or outputs would not be finite (finite but absurd inputs): FMI 2.0 keeps
//! fmi2Discard for a step the slave "computed successfully only a subinterval" of, which the
//! master should retry with a shorter step; this step fails whole, for the inputs and at any
//! step size, so a shorter step would not help and fmi2Discard would send a master retrying
//! in vain. As for every fmi2Error the refused step changes nothing, so a master recovers by
//! restoring a state saved before it (or by fmi2Reset) and setting sane inputs.
//!
//! **fmi2SetFMUstate** restores the slave and puts the instance into the phase the state was
//! taken in: a state taken after initialization ended (in stepComplete, terminated, or the
//! error state that followed) into stepComplete, ready to step from the state's time; one
//! taken before into instantiated, or initializationMode if the instance is in it. A state
//! belongs to the instance that handed it out and is freed with it by fmi2FreeInstance; it
//! moves to another instance by serialisation.

#![allow(non_snake_case, clippy::missing_safety_doc)]

pub mod instance;
pub mod uri;

use std::collections::HashMap;
use std::ffi::{c_char, CStr};
use std::panic::{catch_unwind, AssertUnwindSafe};
use std::ptr;

use instance::{allowed, log_raw, state_name, Instance, CATEGORIES, FATAL, INITIALIZATION_MODE, INSTANTIATED, STEP_COMPLETE, TERMINATED};
use tibiafmu::cosim::{from_resource, read_resource, requests, RESOURCE_FILE};
use tibiafmu::fmi::types::*;

/// `&[T]` from a C array; an empty array may be NULL.
unsafe fn slice<'a, T>(p: *const T, n: usize) -> Option<&'a [T]> {
    if n == 0 {
        Some(&[])
    } else if p.is_null() {
        None
    } else {
        Some(std::slice::from_raw_parts(p, n))
    }
}

unsafe fn slice_mut<'a, T>(p: *mut T, n: usize) -> Option<&'a mut [T]> {
    if n == 0 {
        Some(&mut [])
    } else if p.is_null() {
        None
    } else {
        Some(std::slice::from_raw_parts_mut(p, n))
    }
}

/// Runs `f` on the instance behind `c` if the call is allowed in its state; a panic becomes
/// fmi2Fatal with a log message, never an unwind across the ABI.
fn with_instance(c: fmi2Component, function: &str, mask: instance::State, f: impl FnOnce(&mut Instance) -> fmi2Status) -> fmi2Status {
    if c.is_null() {
        return fmi2Error;
    }
    let r = catch_unwind(AssertUnwindSafe(|| {
        // SAFETY: non-null components are only ever created by fmi2Instantiate.
        let inst = unsafe { &mut *(c as *mut Instance) };
        if let Err(s) = inst.allow(function, mask) {
            return s;
        }
        f(inst)
    }));
    r.unwrap_or_else(|_| {
        // SAFETY: as above; the panic left the instance in an unknown state, which Fatal says.
        let inst = unsafe { &mut *(c as *mut Instance) };
        inst.state = FATAL;
        inst.log(fmi2Fatal, "logStatusError", &format!("{function}: internal error (panic); the instance is unusable"));
        fmi2Fatal
    })
}

#[no_mangle]
pub extern "C" fn fmi2GetTypesPlatform() -> *const c_char {
    fmi2TypesPlatform.as_ptr() as *const c_char
}

#[no_mangle]
pub extern "C" fn fmi2GetVersion() -> *const c_char {
    fmi2Version.as_ptr() as *const c_char
}

#[no_mangle]
pub unsafe extern "C" fn fmi2SetDebugLogging(
    c: fmi2Component,
    loggingOn: fmi2Boolean,
    nCategories: usize,
    categories: *const fmi2String,
) -> fmi2Status {
    with_instance(c, "fmi2SetDebugLogging", allowed::SET_DEBUG_LOGGING, |inst| {
        let Some(cats) = slice(categories, nCategories) else {
            return inst.fail("fmi2SetDebugLogging", "categories is NULL");
        };
        inst.logging_on = loggingOn != fmi2False;
        if cats.is_empty() {
            inst.enabled = [inst.logging_on; 4];
            return fmi2OK;
        }
        for &p in cats {
            if p.is_null() {
                return inst.fail("fmi2SetDebugLogging", "a category name is NULL");
            }
            let name = CStr::from_ptr(p).to_string_lossy();
            match CATEGORIES.iter().position(|c| *c == name) {
                Some(i) => inst.enabled[i] = inst.logging_on,
                None => {
                    return inst.fail("fmi2SetDebugLogging", &format!("unknown log category `{name}` (known: {})", CATEGORIES.join(", ")))
                }
            }
        }
        fmi2OK
    })
}

#[no_mangle]
pub unsafe extern "C" fn fmi2Instantiate(
    instanceName: fmi2String,
    fmuType: fmi2Type,
    fmuGUID: fmi2String,
    fmuResourceLocation: fmi2String,
    functions: *const fmi2CallbackFunctions,
    _visible: fmi2Boolean,
    loggingOn: fmi2Boolean,
) -> fmi2Component {
    catch_unwind(|| instantiate(instanceName, fmuType, fmuGUID, fmuResourceLocation, functions, loggingOn)).unwrap_or(ptr::null_mut())
}

unsafe fn instantiate(
    name: fmi2String,
    fmu_type: fmi2Type,
    guid: fmi2String,
    resources: fmi2String,
    functions: *const fmi2CallbackFunctions,
    logging_on: fmi2Boolean,
) -> fmi2Component {
    if functions.is_null() {
        return ptr::null_mut();
    }
    let cb = *functions;
    // NULL is logged under the empty name; any given name, "?" included, is the instance's own
    let given = (!name.is_null()).then(|| CStr::from_ptr(name).to_owned());
    let name = given.clone().unwrap_or_default();
    let fail = |msg: &str| {
        log_raw(&cb, &name, fmi2Error, "logStatusError", &format!("fmi2Instantiate: {msg}"));
        ptr::null_mut()
    };
    // FMI 2.0: not NULL, and at least one character that is not white space
    if given.is_none_or(|n| n.to_bytes().iter().all(u8::is_ascii_whitespace)) {
        return fail("instanceName is NULL, empty or white space only");
    }
    if fmu_type != fmi2CoSimulation {
        return fail(&format!("fmuType {fmu_type} requested; this FMU supports Co-Simulation (1) only"));
    }
    if guid.is_null() || resources.is_null() {
        return fail("fmuGUID or fmuResourceLocation is NULL");
    }
    let guid = CStr::from_ptr(guid).to_string_lossy().into_owned();
    let location = CStr::from_ptr(resources).to_string_lossy().into_owned();
    let dir = match uri::resource_dir(&location) {
        Ok(d) => d,
        Err(e) => return fail(&format!("fmuResourceLocation `{location}`: {e}")),
    };
    let text = match read_resource(&dir, RESOURCE_FILE) {
        Ok(t) => t,
        Err(e) => return fail(&format!("cannot read the reduced model: {e}")),
    };
    let (slave, hash) = match from_resource(&text) {
        Ok(r) => r,
        Err(e) => return fail(&format!("corrupt reduced model {}: {e}", dir.join(RESOURCE_FILE).display())),
    };
    let expected = guid_from_hash(&hash);
    if guid != expected {
        return fail(&format!(
            "GUID {guid} does not match the resources' {expected} (modelDescription.xml and resources/ come from different packagings)"
        ));
    }
    let inst = Box::new(Instance {
        name,
        callbacks: cb,
        logging_on: logging_on != fmi2False,
        enabled: [logging_on != fmi2False; 4],
        state: INSTANTIATED,
        slave,
        start_time: 0.0,
        stop_time: None,
        states: HashMap::new(),
    });
    inst.event(&format!("fmi2Instantiate: loaded {} from {}", RESOURCE_FILE, dir.display()));
    Box::into_raw(inst) as fmi2Component
}

/// Frees the instance and every FMU state it handed out that the master did not free.
#[no_mangle]
pub unsafe extern "C" fn fmi2FreeInstance(c: fmi2Component) {
    if c.is_null() {
        return;
    }
    let _ = catch_unwind(|| drop(Box::from_raw(c as *mut Instance)));
}

#[no_mangle]
pub unsafe extern "C" fn fmi2SetupExperiment(
    c: fmi2Component,
    _toleranceDefined: fmi2Boolean,
    _tolerance: fmi2Real,
    startTime: fmi2Real,
    stopTimeDefined: fmi2Boolean,
    stopTime: fmi2Real,
) -> fmi2Status {
    with_instance(c, "fmi2SetupExperiment", allowed::SETUP_EXPERIMENT, |inst| {
        if !startTime.is_finite() || (stopTimeDefined != fmi2False && !(stopTime.is_finite() && stopTime >= startTime)) {
            return inst.fail("fmi2SetupExperiment", &format!("startTime {startTime} / stopTime {stopTime} invalid"));
        }
        inst.start_time = startTime;
        inst.stop_time = (stopTimeDefined != fmi2False).then_some(stopTime);
        inst.slave.set_time(startTime);
        fmi2OK
    })
}

#[no_mangle]
pub unsafe extern "C" fn fmi2EnterInitializationMode(c: fmi2Component) -> fmi2Status {
    with_instance(c, "fmi2EnterInitializationMode", allowed::ENTER_INITIALIZATION_MODE, |inst| {
        inst.state = INITIALIZATION_MODE;
        inst.event("fmi2EnterInitializationMode: initialization mode");
        fmi2OK
    })
}

#[no_mangle]
pub unsafe extern "C" fn fmi2ExitInitializationMode(c: fmi2Component) -> fmi2Status {
    with_instance(c, "fmi2ExitInitializationMode", allowed::EXIT_INITIALIZATION_MODE, |inst| {
        if let Err(e) = inst.slave.initialize() {
            return inst.fail("fmi2ExitInitializationMode", &e.to_string());
        }
        inst.state = STEP_COMPLETE;
        inst.event(&format!("fmi2ExitInitializationMode: stepping from t = {}", inst.slave.time()));
        fmi2OK
    })
}

#[no_mangle]
pub unsafe extern "C" fn fmi2Terminate(c: fmi2Component) -> fmi2Status {
    with_instance(c, "fmi2Terminate", allowed::TERMINATE, |inst| {
        inst.state = TERMINATED;
        inst.event(&format!("fmi2Terminate: terminated at t = {}", inst.slave.time()));
        fmi2OK
    })
}

#[no_mangle]
pub unsafe extern "C" fn fmi2Reset(c: fmi2Component) -> fmi2Status {
    with_instance(c, "fmi2Reset", allowed::RESET, |inst| match inst.slave.reset() {
        Ok(()) => {
            inst.state = INSTANTIATED;
            inst.start_time = 0.0;
            inst.stop_time = None;
            inst.event("fmi2Reset: start values restored");
            fmi2OK
        }
        Err(e) => inst.fail("fmi2Reset", &e.to_string()),
    })
}

/// fmi2OK, or the refusal logged as fmi2Error.
fn status(inst: &mut Instance, function: &str, r: Result<(), tibiafmu::cosim::SlaveError>) -> fmi2Status {
    match r {
        Ok(()) => fmi2OK,
        Err(e) => inst.fail(function, &e.to_string()),
    }
}

#[no_mangle]
pub unsafe extern "C" fn fmi2GetReal(c: fmi2Component, vr: *const fmi2ValueReference, nvr: usize, value: *mut fmi2Real) -> fmi2Status {
    with_instance(c, "fmi2GetReal", allowed::GET_REAL, |inst| {
        let (Some(vr), Some(value)) = (slice(vr, nvr), slice_mut(value, nvr)) else {
            return inst.fail("fmi2GetReal", "vr or value is NULL");
        };
        let r = requests::get_reals(&mut *inst.slave, vr, value);
        status(inst, "fmi2GetReal", r)
    })
}

#[no_mangle]
pub unsafe extern "C" fn fmi2SetReal(c: fmi2Component, vr: *const fmi2ValueReference, nvr: usize, value: *const fmi2Real) -> fmi2Status {
    with_instance(c, "fmi2SetReal", allowed::SET_REAL, |inst| {
        let (Some(vr), Some(value)) = (slice(vr, nvr), slice(value, nvr)) else {
            return inst.fail("fmi2SetReal", "vr or value is NULL");
        };
        let r = requests::set_reals(&mut *inst.slave, vr, value);
        status(inst, "fmi2SetReal", r)
    })
}

#[no_mangle]
pub unsafe extern "C" fn fmi2GetBoolean(
    c: fmi2Component,
    vr: *const fmi2ValueReference,
    nvr: usize,
    value: *mut fmi2Boolean,
) -> fmi2Status {
    with_instance(c, "fmi2GetBoolean", allowed::GET_OTHER, |inst| {
        let (Some(vr), Some(value)) = (slice(vr, nvr), slice_mut(value, nvr)) else {
            return inst.fail("fmi2GetBoolean", "vr or value is NULL");
        };
        let mut b = vec![false; nvr];
        let r = requests::get_booleans(&mut *inst.slave, vr, &mut b);
        value.iter_mut().zip(&b).for_each(|(v, &x)| *v = if x { fmi2True } else { fmi2False });
        status(inst, "fmi2GetBoolean", r)
    })
}

#[no_mangle]
pub unsafe extern "C" fn fmi2SetBoolean(
    c: fmi2Component,
    vr: *const fmi2ValueReference,
    nvr: usize,
    value: *const fmi2Boolean,
) -> fmi2Status {
    with_instance(c, "fmi2SetBoolean", allowed::SET_OTHER, |inst| {
        let (Some(vr), Some(value)) = (slice(vr, nvr), slice(value, nvr)) else {
            return inst.fail("fmi2SetBoolean", "vr or value is NULL");
        };
        // C truth: any value other than fmi2False is true
        let b: Vec<bool> = value.iter().map(|&v| v != fmi2False).collect();
        let r = requests::set_booleans(&mut *inst.slave, vr, &b);
        status(inst, "fmi2SetBoolean", r)
    })
}

/// This FMU has no Integer or String variables: an error unless the array is empty.
fn no_variables_of_type(c: fmi2Component, function: &str, mask: instance::State, nvr: usize) -> fmi2Status {
    with_instance(c, function, mask, |inst| if nvr == 0 { fmi2OK } else { inst.fail(function, "this FMU has no variables of that type") })
}

#[no_mangle]
pub unsafe extern "C" fn fmi2GetInteger(
    c: fmi2Component,
    _vr: *const fmi2ValueReference,
    nvr: usize,
    _value: *mut fmi2Integer,
) -> fmi2Status {
    no_variables_of_type(c, "fmi2GetInteger", allowed::GET_OTHER, nvr)
}

#[no_mangle]
pub unsafe extern "C" fn fmi2GetString(
    c: fmi2Component,
    _vr: *const fmi2ValueReference,
    nvr: usize,
    _value: *mut fmi2String,
) -> fmi2Status {
    no_variables_of_type(c, "fmi2GetString", allowed::GET_OTHER, nvr)
}

#[no_mangle]
pub unsafe extern "C" fn fmi2SetInteger(
    c: fmi2Component,
    _vr: *const fmi2ValueReference,
    nvr: usize,
    _value: *const fmi2Integer,
) -> fmi2Status {
    no_variables_of_type(c, "fmi2SetInteger", allowed::SET_OTHER, nvr)
}

#[no_mangle]
pub unsafe extern "C" fn fmi2SetString(
    c: fmi2Component,
    _vr: *const fmi2ValueReference,
    nvr: usize,
    _value: *const fmi2String,
) -> fmi2Status {
    no_variables_of_type(c, "fmi2SetString", allowed::SET_OTHER, nvr)
}

#[no_mangle]
pub unsafe extern "C" fn fmi2GetFMUstate(c: fmi2Component, state: *mut fmi2FMUstate) -> fmi2Status {
    with_instance(c, "fmi2GetFMUstate", allowed::GET_FMU_STATE, |inst| {
        if state.is_null() {
            return inst.fail("fmi2GetFMUstate", "FMUstate pointer is NULL");
        }
        let bytes = inst.slave.snapshot();
        if (*state).is_null() {
            *state = inst.keep(bytes);
            return fmi2OK;
        }
        // FMI 2.0: a non-NULL *FMUstate is a state handed out before, reused
        match inst.state("fmi2GetFMUstate", *state) {
            Ok(s) => {
                s.0 = bytes;
                fmi2OK
            }
            Err(status) => status,
        }
    })
}

#[no_mangle]
pub unsafe extern "C" fn fmi2SetFMUstate(c: fmi2Component, state: fmi2FMUstate) -> fmi2Status {
    with_instance(c, "fmi2SetFMUstate", allowed::SET_FMU_STATE, |inst| {
        let bytes = match inst.state("fmi2SetFMUstate", state) {
            Ok(s) => std::mem::take(&mut s.0),
            Err(status) => return status,
        };
        let restored = inst.slave.restore(&bytes);
        inst.states.get_mut(&(state as usize)).expect("checked").0 = bytes;
        if let Err(e) = restored {
            return inst.fail("fmi2SetFMUstate", &e.to_string());
        }
        let before = inst.state;
        inst.state = match (inst.slave.is_initialized(), inst.state) {
            (true, _) => STEP_COMPLETE,
            (false, INITIALIZATION_MODE) => INITIALIZATION_MODE,
            (false, _) => INSTANTIATED,
        };
        let (t, now, was) = (inst.slave.time(), state_name(inst.state), state_name(before));
        inst.event(&format!("fmi2SetFMUstate: restored the state at t = {t}; the instance is in {now} (was {was})"));
        fmi2OK
    })
}

#[no_mangle]
pub unsafe extern "C" fn fmi2FreeFMUstate(c: fmi2Component, state: *mut fmi2FMUstate) -> fmi2Status {
    with_instance(c, "fmi2FreeFMUstate", allowed::FREE_FMU_STATE, |inst| {
        if state.is_null() || (*state).is_null() {
            return fmi2OK; // nothing to free
        }
        if let Err(status) = inst.state("fmi2FreeFMUstate", *state) {
            return status;
        }
        inst.states.remove(&(*state as usize));
        *state = ptr::null_mut();
        fmi2OK
    })
}

#[no_mangle]
pub unsafe extern "C" fn fmi2SerializedFMUstateSize(c: fmi2Component, state: fmi2FMUstate, size: *mut usize) -> fmi2Status {
    with_instance(c, "fmi2SerializedFMUstateSize", allowed::SERIALIZE, |inst| {
        if size.is_null() {
            return inst.fail("fmi2SerializedFMUstateSize", "size is NULL");
        }
        match inst.state("fmi2SerializedFMUstateSize", state) {
            Ok(s) => {
                *size = s.0.len();
                fmi2OK
            }
            Err(status) => status,
        }
    })
}

#[no_mangle]
pub unsafe extern "C" fn fmi2SerializeFMUstate(
    c: fmi2Component,
    state: fmi2FMUstate,
    serializedState: *mut fmi2Byte,
    size: usize,
) -> fmi2Status {
    with_instance(c, "fmi2SerializeFMUstate", allowed::SERIALIZE, |inst| {
        let Some(out) = slice_mut(serializedState as *mut u8, size) else {
            return inst.fail("fmi2SerializeFMUstate", "serializedState is NULL");
        };
        let bytes = match inst.state("fmi2SerializeFMUstate", state) {
            Ok(s) => &s.0,
            Err(status) => return status,
        };
        if size != bytes.len() {
            let msg = format!("buffer of {size} bytes, the state needs {}", bytes.len());
            return inst.fail("fmi2SerializeFMUstate", &msg);
        }
        out.copy_from_slice(bytes);
        fmi2OK
    })
}

#[no_mangle]
pub unsafe extern "C" fn fmi2DeSerializeFMUstate(
    c: fmi2Component,
    serializedState: *const fmi2Byte,
    size: usize,
    state: *mut fmi2FMUstate,
) -> fmi2Status {
    with_instance(c, "fmi2DeSerializeFMUstate", allowed::SERIALIZE, |inst| {
        let (Some(bytes), false) = (slice(serializedState as *const u8, size), state.is_null()) else {
            return inst.fail("fmi2DeSerializeFMUstate", "serializedState or FMUstate pointer is NULL");
        };
        if let Err(e) = inst.slave.check_snapshot(bytes) {
            return inst.fail("fmi2DeSerializeFMUstate", &e.to_string());
        }
        // *FMUstate is an output: a state of this instance is overwritten in place, any other
        // pointer (NULL, uninitialised) replaced by a new state, never read or freed
        match inst.states.get_mut(&(*state as usize)) {
            Some(s) => s.0 = bytes.to_vec(),
            None => *state = inst.keep(bytes.to_vec()),
        }
        fmi2OK
    })
}

#[no_mangle]
pub unsafe extern "C" fn fmi2GetDirectionalDerivative(
    c: fmi2Component,
    vUnknown_ref: *const fmi2ValueReference,
    nUnknown: usize,
    vKnown_ref: *const fmi2ValueReference,
    nKnown: usize,
    dvKnown: *const fmi2Real,
    dvUnknown: *mut fmi2Real,
) -> fmi2Status {
    with_instance(c, "fmi2GetDirectionalDerivative", allowed::DIRECTIONAL_DERIVATIVE, |inst| {
        let (Some(unk), Some(kn), Some(dk), Some(du)) =
            (slice(vUnknown_ref, nUnknown), slice(vKnown_ref, nKnown), slice(dvKnown, nKnown), slice_mut(dvUnknown, nUnknown))
        else {
            return inst.fail("fmi2GetDirectionalDerivative", "an array argument is NULL");
        };
        let r = requests::directional_derivatives(&mut *inst.slave, unk, kn, dk, du);
        status(inst, "fmi2GetDirectionalDerivative", r)
    })
}

#[no_mangle]
pub unsafe extern "C" fn fmi2SetRealInputDerivatives(
    c: fmi2Component,
    vr: *const fmi2ValueReference,
    nvr: usize,
    order: *const fmi2Integer,
    value: *const fmi2Real,
) -> fmi2Status {
    with_instance(c, "fmi2SetRealInputDerivatives", allowed::SET_INPUT_DERIVATIVES, |inst| {
        let (Some(vr), Some(order), Some(value)) = (slice(vr, nvr), slice(order, nvr), slice(value, nvr)) else {
            return inst.fail("fmi2SetRealInputDerivatives", "vr, order or value is NULL");
        };
        let r = requests::set_input_derivatives(&mut *inst.slave, vr, order, value);
        status(inst, "fmi2SetRealInputDerivatives", r)
    })
}

#[no_mangle]
pub unsafe extern "C" fn fmi2GetRealOutputDerivatives(
    c: fmi2Component,
    vr: *const fmi2ValueReference,
    nvr: usize,
    order: *const fmi2Integer,
    value: *mut fmi2Real,
) -> fmi2Status {
    with_instance(c, "fmi2GetRealOutputDerivatives", allowed::GET_OUTPUT_DERIVATIVES, |inst| {
        let (Some(vr), Some(order), Some(value)) = (slice(vr, nvr), slice(order, nvr), slice_mut(value, nvr)) else {
            return inst.fail("fmi2GetRealOutputDerivatives", "vr, order or value is NULL");
        };
        if let Some(o) = order.iter().find(|&&o| o != 1) {
            return inst.fail("fmi2GetRealOutputDerivatives", &format!("order {o}: maxOutputDerivativeOrder is 1"));
        }
        let r = requests::output_derivatives(&mut *inst.slave, vr, value);
        status(inst, "fmi2GetRealOutputDerivatives", r)
    })
}

#[no_mangle]
pub unsafe extern "C" fn fmi2DoStep(
    c: fmi2Component,
    currentCommunicationPoint: fmi2Real,
    communicationStepSize: fmi2Real,
    _noSetFMUStatePriorToCurrentPoint: fmi2Boolean,
) -> fmi2Status {
    with_instance(c, "fmi2DoStep", allowed::DO_STEP, |inst| {
        let (t, h) = (currentCommunicationPoint, communicationStepSize);
        if !(h.is_finite() && h > 0.0) {
            return inst.fail("fmi2DoStep", &format!("communicationStepSize must be positive, got {h}"));
        }
        let now = inst.slave.time();
        if !t.is_finite() || (t - now).abs() > 1e-9 * now.abs().max(1.0) {
            return inst.fail("fmi2DoStep", &format!("currentCommunicationPoint {t} is not the FMU's time {now}"));
        }
        if !(t + h).is_finite() {
            return inst.fail("fmi2DoStep", &format!("the step from {t} by {h} ends beyond the largest time"));
        }
        match inst.slave.do_step(h) {
            Ok(()) => {
                inst.slave.set_time(t + h);
                fmi2OK
            }
            Err(e) => inst.fail("fmi2DoStep", &e.to_string()),
        }
    })
}

#[no_mangle]
pub unsafe extern "C" fn fmi2CancelStep(c: fmi2Component) -> fmi2Status {
    with_instance(c, "fmi2CancelStep", allowed::CANCEL_STEP, |_| fmi2Error)
}

#[no_mangle]
pub unsafe extern "C" fn fmi2GetStatus(c: fmi2Component, s: fmi2StatusKind, value: *mut fmi2Status) -> fmi2Status {
    with_instance(c, "fmi2GetStatus", allowed::GET_STATUS, |inst| {
        if value.is_null() {
            return inst.fail("fmi2GetStatus", "value is NULL");
        }
        if s != fmi2DoStepStatus {
            return fmi2Discard;
        }
        *value = fmi2OK;
        fmi2OK
    })
}

#[no_mangle]
pub unsafe extern "C" fn fmi2GetRealStatus(c: fmi2Component, s: fmi2StatusKind, value: *mut fmi2Real) -> fmi2Status {
    with_instance(c, "fmi2GetRealStatus", allowed::GET_STATUS, |inst| {
        if value.is_null() {
            return inst.fail("fmi2GetRealStatus", "value is NULL");
        }
        if s != fmi2LastSuccessfulTime {
            return fmi2Discard;
        }
        *value = inst.slave.time();
        fmi2OK
    })
}

#[no_mangle]
pub unsafe extern "C" fn fmi2GetIntegerStatus(c: fmi2Component, _s: fmi2StatusKind, _value: *mut fmi2Integer) -> fmi2Status {
    with_instance(c, "fmi2GetIntegerStatus", allowed::GET_STATUS, |_| fmi2Discard)
}

#[no_mangle]
pub unsafe extern "C" fn fmi2GetBooleanStatus(c: fmi2Component, s: fmi2StatusKind, value: *mut fmi2Boolean) -> fmi2Status {
    with_instance(c, "fmi2GetBooleanStatus", allowed::GET_STATUS, |inst| {
        if value.is_null() {
            return inst.fail("fmi2GetBooleanStatus", "value is NULL");
        }
        if s != fmi2Terminated {
            return fmi2Discard;
        }
        *value = if inst.state == TERMINATED { fmi2True } else { fmi2False };
        fmi2OK
    })
}

#[no_mangle]
pub unsafe extern "C" fn fmi2GetStringStatus(c: fmi2Component, _s: fmi2StatusKind, _value: *mut fmi2String) -> fmi2Status {
    with_instance(c, "fmi2GetStringStatus", allowed::GET_STATUS, |_| fmi2Discard)
}
