//! A seeded, bounded fuzz of the FMU's C ABI: random sequences of FMI 2.0 calls on the packaged
//! beam FMU, each call's status checked against the FMI 2.0 Co-Simulation state table
//! (FMI 2.0.4, section 4.2.4: the states a function may be called in), written here from the
//! standard and not from the FMU's own table, and against what the FMU promises on top of it
//! (README, FMU section): every refusal is fmi2Error with a log message and leaves the
//! instance in the error state (an illegal call logs `illegal call sequence`), a refused step
//! changes nothing, a restored FMU state brings the instance back to the phase it was taken
//! in; no call crashes; no number returned with fmi2OK is non-finite.
//!
//! CI runs a fixed seed and `TIBIAFMU_FUZZ_CASES` sequences (default 2000) of up to 150 calls:
//! a few seconds. A long campaign outside CI, with another seed:
//! `TIBIAFMU_FUZZ_CASES=200000 TIBIAFMU_FUZZ_SEED=7 cargo test --release --test fmu -- fuzz --nocapture`.
//! A failing sequence is shrunk by proptest to a short one and printed with the FMU's log.

use crate::support;

use std::sync::atomic::{AtomicUsize, Ordering};

use model_description::{Causality, Variability, VariableType};
use proptest::prelude::*;
use proptest::test_runner::{Config, RngAlgorithm, TestCaseError, TestRng, TestRunner};
use tibiafmu::fmi::types::*;
use tibiafmu::fmi::LoadedFmu;

macro_rules! api {
    ($($f:ident: $sym:literal => $t:ty;)*) => {
        /// The FMI functions the fuzz calls, resolved from the FMU's library.
        struct Api { _lib: libloading::Library, $($f: $t,)* }
        impl Api {
            fn load(path: &std::path::Path) -> Api {
                // SAFETY: the FMU's library, with the FMI 2.0 signatures below.
                unsafe {
                    let lib = libloading::Library::new(path).unwrap();
                    Api { $($f: *lib.get::<$t>($sym).unwrap(),)* _lib: lib }
                }
            }
        }
    };
}

type Vr = fmi2ValueReference;
type C = fmi2Component;

api! {
    set_debug_logging: b"fmi2SetDebugLogging\0" => unsafe extern "C" fn(C, fmi2Boolean, usize, *const fmi2String) -> fmi2Status;
    setup_experiment: b"fmi2SetupExperiment\0" => unsafe extern "C" fn(C, fmi2Boolean, f64, f64, fmi2Boolean, f64) -> fmi2Status;
    enter_init: b"fmi2EnterInitializationMode\0" => unsafe extern "C" fn(C) -> fmi2Status;
    exit_init: b"fmi2ExitInitializationMode\0" => unsafe extern "C" fn(C) -> fmi2Status;
    terminate: b"fmi2Terminate\0" => unsafe extern "C" fn(C) -> fmi2Status;
    reset: b"fmi2Reset\0" => unsafe extern "C" fn(C) -> fmi2Status;
    get_real: b"fmi2GetReal\0" => unsafe extern "C" fn(C, *const Vr, usize, *mut f64) -> fmi2Status;
    set_real: b"fmi2SetReal\0" => unsafe extern "C" fn(C, *const Vr, usize, *const f64) -> fmi2Status;
    get_integer: b"fmi2GetInteger\0" => unsafe extern "C" fn(C, *const Vr, usize, *mut fmi2Integer) -> fmi2Status;
    set_integer: b"fmi2SetInteger\0" => unsafe extern "C" fn(C, *const Vr, usize, *const fmi2Integer) -> fmi2Status;
    get_boolean: b"fmi2GetBoolean\0" => unsafe extern "C" fn(C, *const Vr, usize, *mut fmi2Boolean) -> fmi2Status;
    set_boolean: b"fmi2SetBoolean\0" => unsafe extern "C" fn(C, *const Vr, usize, *const fmi2Boolean) -> fmi2Status;
    get_string: b"fmi2GetString\0" => unsafe extern "C" fn(C, *const Vr, usize, *mut fmi2String) -> fmi2Status;
    set_string: b"fmi2SetString\0" => unsafe extern "C" fn(C, *const Vr, usize, *const fmi2String) -> fmi2Status;
    get_state: b"fmi2GetFMUstate\0" => unsafe extern "C" fn(C, *mut fmi2FMUstate) -> fmi2Status;
    set_state: b"fmi2SetFMUstate\0" => unsafe extern "C" fn(C, fmi2FMUstate) -> fmi2Status;
    free_state: b"fmi2FreeFMUstate\0" => unsafe extern "C" fn(C, *mut fmi2FMUstate) -> fmi2Status;
    state_size: b"fmi2SerializedFMUstateSize\0" => unsafe extern "C" fn(C, fmi2FMUstate, *mut usize) -> fmi2Status;
    serialize: b"fmi2SerializeFMUstate\0" => unsafe extern "C" fn(C, fmi2FMUstate, *mut fmi2Byte, usize) -> fmi2Status;
    deserialize: b"fmi2DeSerializeFMUstate\0" => unsafe extern "C" fn(C, *const fmi2Byte, usize, *mut fmi2FMUstate) -> fmi2Status;
    directional: b"fmi2GetDirectionalDerivative\0" => unsafe extern "C" fn(C, *const Vr, usize, *const Vr, usize, *const f64, *mut f64) -> fmi2Status;
    set_input_derivatives: b"fmi2SetRealInputDerivatives\0" => unsafe extern "C" fn(C, *const Vr, usize, *const fmi2Integer, *const f64) -> fmi2Status;
    get_output_derivatives: b"fmi2GetRealOutputDerivatives\0" => unsafe extern "C" fn(C, *const Vr, usize, *const fmi2Integer, *mut f64) -> fmi2Status;
    do_step: b"fmi2DoStep\0" => unsafe extern "C" fn(C, f64, f64, fmi2Boolean) -> fmi2Status;
    cancel_step: b"fmi2CancelStep\0" => unsafe extern "C" fn(C) -> fmi2Status;
    get_status: b"fmi2GetStatus\0" => unsafe extern "C" fn(C, fmi2StatusKind, *mut fmi2Status) -> fmi2Status;
    get_real_status: b"fmi2GetRealStatus\0" => unsafe extern "C" fn(C, fmi2StatusKind, *mut f64) -> fmi2Status;
    get_integer_status: b"fmi2GetIntegerStatus\0" => unsafe extern "C" fn(C, fmi2StatusKind, *mut fmi2Integer) -> fmi2Status;
    get_boolean_status: b"fmi2GetBooleanStatus\0" => unsafe extern "C" fn(C, fmi2StatusKind, *mut fmi2Boolean) -> fmi2Status;
    get_string_status: b"fmi2GetStringStatus\0" => unsafe extern "C" fn(C, fmi2StatusKind, *mut fmi2String) -> fmi2Status;
}

/// FMI 2.0 CS states (the asynchronous ones, stepInProgress and stepCanceled, never occur:
/// this FMU steps synchronously).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum Phase {
    Instantiated,
    Init,
    StepComplete,
    StepFailed,
    Terminated,
    Error,
}

use Phase::*;

/// The FMI 2.0 state table, by function group.
mod table {
    use super::Phase::{self, *};
    pub const ALL: &[Phase] = &[Instantiated, Init, StepComplete, StepFailed, Terminated, Error];
    pub const SETUP: &[Phase] = &[Instantiated];
    pub const ENTER_INIT: &[Phase] = &[Instantiated];
    pub const EXIT_INIT: &[Phase] = &[Init];
    pub const TERMINATE: &[Phase] = &[StepComplete, StepFailed];
    pub const GET: &[Phase] = &[Init, StepComplete, StepFailed, Terminated, Error];
    pub const SET: &[Phase] = &[Instantiated, Init, StepComplete];
    pub const DIRECTIONAL: &[Phase] = &[Init, StepComplete, StepFailed, Terminated, Error];
    pub const SET_INPUT_DERIVATIVES: &[Phase] = &[Instantiated, Init, StepComplete];
    pub const GET_OUTPUT_DERIVATIVES: &[Phase] = &[StepComplete, StepFailed, Terminated, Error];
    pub const DO_STEP: &[Phase] = &[StepComplete];
    /// stepInProgress only, which never occurs
    pub const CANCEL_STEP: &[Phase] = &[];
    pub const STATUS: &[Phase] = &[StepComplete, StepFailed, Terminated];
}

/// A number for any argument: ordinary, at the edges of the ranges, huge, non-finite.
fn number() -> impl Strategy<Value = f64> {
    prop_oneof![
        20 => -2000.0..2000.0f64,
        1 => prop::sample::select(vec![0.0, 0.5, 0.99, 0.995, 1.0, 1.5, -0.1, -1e-3, 1e-3]),
        1 => prop::sample::select(vec![1e200, -1e200, 1e308, -1.7e308, f64::MIN_POSITIVE]),
        1 => prop::sample::select(vec![f64::NAN, f64::INFINITY, f64::NEG_INFINITY]),
    ]
}

fn step_size() -> impl Strategy<Value = f64> {
    prop_oneof![
        16 => prop::sample::select(vec![1e-3, 1e-4, 2.5e-3]),
        1 => prop::sample::select(vec![0.0, -1e-3, f64::NAN, f64::INFINITY, 1e308]),
    ]
}

#[derive(Clone, Copy, Debug)]
enum When {
    Now,
    Later,
    NotANumber,
}

#[derive(Clone, Copy, Debug)]
enum Corruption {
    None,
    Truncated,
    Magic,
    /// the damping ratio (the blob's second value) replaced
    Damping(f64),
}

#[derive(Clone, Debug)]
enum Call {
    SetDebugLogging(bool, Vec<usize>),
    SetupExperiment(f64, Option<f64>),
    EnterInit,
    ExitInit,
    Terminate,
    Reset,
    SetReal(Vec<(usize, f64)>),
    GetReal(Vec<usize>),
    SetBoolean(Vec<(usize, bool)>),
    GetBoolean(Vec<usize>),
    /// Integer or String, get or set, with 0 or 1 value references
    OtherType {
        integer: bool,
        set: bool,
        n: usize,
    },
    SetInputDerivatives(Vec<(usize, i32, f64)>),
    GetOutputDerivatives(Vec<(usize, i32)>),
    Directional(Vec<usize>, Vec<(usize, f64)>),
    DoStep(When, f64),
    GetState(usize),
    SetState(usize),
    FreeState(usize),
    Serialize(usize),
    Deserialize {
        from: usize,
        into: usize,
        corruption: Corruption,
    },
    Status {
        function: usize,
        kind: i32,
    },
    CancelStep,
    /// fmi2GetReal with NULL arrays and a count of 1
    NullArrays,
}

const SLOTS: usize = 3;

/// Picks a variable: mostly one of `likely` (the inputs and parameters, or the outputs),
/// else any of the FMU's or one it does not have.
fn pick(likely: &[usize], n_vars: usize) -> impl Strategy<Value = usize> + Clone {
    prop_oneof![8 => prop::sample::select(likely.to_vec()), 1 => 0..n_vars + 2]
}

/// A sequence of calls: after a start that often gets the instance stepping (so that the
/// calls that follow meet every state), random calls, weighted to keep it going (steps,
/// FMU states and resets).
fn calls(n_vars: usize, settable: &[usize], outputs: &[usize]) -> impl Strategy<Value = Vec<Call>> {
    let set = pick(settable, n_vars);
    let out = pick(outputs, n_vars);
    let any_var = move || 0..n_vars + 2;
    let call = prop_oneof![
        1 => (any::<bool>(), prop::collection::vec(0..5usize, 0..3)).prop_map(|(on, c)| Call::SetDebugLogging(on, c)),
        1 => (prop_oneof![4 => Just(0.0), 1 => number()], prop::option::of(number())).prop_map(|(s, e)| Call::SetupExperiment(s, e)),
        1 => Just(Call::EnterInit),
        1 => Just(Call::ExitInit),
        2 => Just(Call::Terminate),
        1 => Just(Call::Reset),
        6 => prop::collection::vec((set.clone(), number()), 0..3).prop_map(Call::SetReal),
        4 => prop::collection::vec(out.clone(), 0..6).prop_map(Call::GetReal),
        1 => prop::collection::vec((any_var(), any::<bool>()), 0..3).prop_map(Call::SetBoolean),
        1 => prop::collection::vec(any_var(), 0..3).prop_map(Call::GetBoolean),
        1 => (any::<bool>(), any::<bool>(), 0..2usize).prop_map(|(integer, set, n)| Call::OtherType { integer, set, n }),
        2 => prop::collection::vec((set.clone(), prop_oneof![5 => Just(1), 1 => -1..4i32], number()), 0..3).prop_map(Call::SetInputDerivatives),
        2 => prop::collection::vec((out.clone(), prop_oneof![5 => Just(1), 1 => -1..4i32]), 0..3).prop_map(Call::GetOutputDerivatives),
        2 => (prop::collection::vec(out, 0..3), prop::collection::vec((set, number()), 0..3)).prop_map(|(u, k)| Call::Directional(u, k)),
        12 => (prop_oneof![18 => Just(When::Now), 1 => Just(When::Later), 1 => Just(When::NotANumber)], step_size()).prop_map(|(w, h)| Call::DoStep(w, h)),
        6 => (0..SLOTS).prop_map(Call::GetState),
        8 => (0..SLOTS).prop_map(Call::SetState),
        2 => (0..SLOTS).prop_map(Call::FreeState),
        2 => (0..SLOTS).prop_map(Call::Serialize),
        2 => (0..SLOTS, 0..SLOTS, prop_oneof![
            3 => Just(Corruption::None),
            1 => Just(Corruption::Truncated),
            1 => Just(Corruption::Magic),
            1 => prop::sample::select(vec![0.5, 0.995, -0.1]).prop_map(Corruption::Damping),
        ]).prop_map(|(from, into, corruption)| Call::Deserialize { from, into, corruption }),
        3 => (0..5usize, 0..5i32).prop_map(|(function, kind)| Call::Status { function, kind }),
        1 => Just(Call::CancelStep),
        1 => Just(Call::NullArrays),
    ];
    let start = prop_oneof![
        1 => Just(vec![]),
        2 => Just(vec![Call::EnterInit, Call::ExitInit]),
        2 => Just(vec![Call::SetupExperiment(0.0, None), Call::EnterInit, Call::ExitInit, Call::GetState(0), Call::DoStep(When::Now, 1e-3)]),
    ];
    // a reset mostly goes on to a new run (else the calls that follow meet instantiated only)
    let chunk = prop_oneof![
        12 => call.prop_map(|c| vec![c]),
        2 => Just(vec![Call::Reset, Call::EnterInit, Call::ExitInit]),
        1 => Just(vec![Call::Reset, Call::SetupExperiment(0.25, Some(1.0)), Call::EnterInit]),
    ];
    (start, prop::collection::vec(chunk, 1..48)).prop_map(|(mut s, rest)| {
        s.extend(rest.into_iter().flatten());
        s
    })
}

/// What the standard and the FMU's promises let a call return.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum Expect {
    Ok,
    Error,
    Discard,
    /// finite arithmetic may overflow (huge inputs): fmi2OK, or fmi2Error refusing it
    OkOrError,
}

/// What a call returned, and what it was allowed to.
struct Outcome {
    /// the states the call may be made in
    allowed: &'static [Phase],
    /// what it may return there, with these arguments
    expect: Expect,
    status: fmi2Status,
    /// the numbers it returned (finite under fmi2OK)
    values: Vec<f64>,
    /// a promise broken in what it returned
    complaint: Option<String>,
}

fn outcome(allowed: &'static [Phase], expect: Expect, status: fmi2Status, values: Vec<f64>) -> Outcome {
    Outcome { allowed, expect, status, values, complaint: None }
}

/// One variable as the model description declares it.
struct Var {
    vr: Vr,
    ty: VariableType,
    causality: Causality,
    variability: Variability,
    min: f64,
    max: f64,
}

/// An FMU state the fuzz holds, with what the model knows of it.
#[derive(Clone, Debug)]
struct Held {
    ptr: fmi2FMUstate,
    time: f64,
    initialized: bool,
    huge: bool,
    bytes: Option<Vec<u8>>,
}

#[derive(Clone, Debug)]
enum Slot {
    Empty,
    Live(Held),
    /// freed: the address the master should not use again
    Freed(fmi2FMUstate),
}

/// The instance as the standard says it must be.
struct Model {
    phase: Phase,
    time: f64,
    /// initialization has ended (the slave's fixed parameters are frozen)
    initialized: bool,
    /// an input or slope above 1e100 in magnitude was accepted: results may overflow
    huge: bool,
    slots: Vec<Slot>,
}

/// Counts over the whole run, for the report: calls, statuses, the states calls met.
static CALLS: AtomicUsize = AtomicUsize::new(0);
static STATUSES: [AtomicUsize; 5] = [const { AtomicUsize::new(0) }; 5];
static PHASES: [AtomicUsize; 6] = [const { AtomicUsize::new(0) }; 6];

struct Fuzz<'a> {
    fmu: &'a LoadedFmu,
    api: Api,
    vars: Vec<Var>,
}

impl Fuzz<'_> {
    /// The value reference of a picked variable: one of the FMU's, or one it does not have.
    fn vr(&self, pick: usize) -> Vr {
        match pick.checked_sub(self.vars.len()) {
            None => self.vars[pick].vr,
            Some(0) => 4_000_000_000,
            Some(_) => self.vars.len() as Vr,
        }
    }

    fn var(&self, pick: usize) -> Option<&Var> {
        self.vars.get(pick)
    }

    fn is(&self, pick: usize, ty: VariableType) -> bool {
        self.var(pick).is_some_and(|v| v.ty == ty)
    }

    fn run(&self, calls: &[Call]) -> Result<(), String> {
        let inst = self.fmu.instantiate("fuzz", false).map_err(|e| e.to_string())?;
        let c = inst.raw();
        let mut m = Model { phase: Instantiated, time: 0.0, initialized: false, huge: false, slots: vec![Slot::Empty; SLOTS] };
        for (k, call) in calls.iter().enumerate() {
            let logged = inst.messages().len();
            let Outcome { allowed, expect, status, values, complaint } = self.call(c, &mut m, call);
            CALLS.fetch_add(1, Ordering::Relaxed);
            PHASES[table::ALL.iter().position(|&p| p == m.phase).expect("a phase")].fetch_add(1, Ordering::Relaxed);
            if let Some(n) = usize::try_from(status).ok().filter(|&s| s < 5) {
                STATUSES[n].fetch_add(1, Ordering::Relaxed);
            }
            let expect = if allowed.contains(&m.phase) { expect } else { Expect::Error };
            let ok = match expect {
                Expect::Ok => status == fmi2OK,
                Expect::Error => status == fmi2Error,
                Expect::Discard => status == fmi2Discard,
                Expect::OkOrError => status == fmi2OK || status == fmi2Error,
            };
            let log = inst.messages();
            let fail = |why: String| {
                let tail = log.iter().rev().take(4).rev().cloned().collect::<Vec<_>>().join("\n  ");
                Err(format!("call {k} {call:?} in {:?}: {why}\n  log: {tail}", m.phase))
            };
            if !ok {
                return fail(format!("expected {expect:?}, got status {status}"));
            }
            if let Some(why) = complaint {
                return fail(why);
            }
            if status == fmi2OK {
                if let Some(bad) = values.iter().find(|v| !v.is_finite()) {
                    return fail(format!("fmi2OK with the non-finite value {bad}"));
                }
            }
            if status == fmi2Error {
                let new = &log[logged.min(log.len())..];
                if !new.iter().any(|l| l.starts_with("[3]")) {
                    return fail("fmi2Error without a logged reason".into());
                }
                if !allowed.contains(&m.phase) && !new.iter().any(|l| l.contains("illegal call sequence")) {
                    return fail("an illegal call not logged as one".into());
                }
                m.phase = Error;
            } else {
                self.advance(&mut m, call, allowed);
            }
        }
        Ok(())
    }

    /// Makes the call.
    fn call(&self, c: C, m: &mut Model, call: &Call) -> Outcome {
        let a = &self.api;
        let ok_if = |b: bool| if b { Expect::Ok } else { Expect::Error };
        let may_overflow = |e: Expect, huge: bool| if e == Expect::Ok && huge { Expect::OkOrError } else { e };
        // SAFETY (every call below): `c` is a live instance; arrays match their counts.
        unsafe {
            match call {
                Call::SetDebugLogging(on, cats) => {
                    const NAMES: [&std::ffi::CStr; 5] = [c"logEvents", c"logStatusWarning", c"logStatusError", c"logAll", c"logBogus"];
                    let p: Vec<fmi2String> = cats.iter().map(|&i| NAMES[i].as_ptr()).collect();
                    let s = (a.set_debug_logging)(c, *on as fmi2Boolean, p.len(), p.as_ptr());
                    outcome(table::ALL, ok_if(cats.iter().all(|&i| i < 4)), s, vec![])
                }
                Call::SetupExperiment(start, stop) => {
                    let s = (a.setup_experiment)(c, fmi2False, 0.0, *start, stop.is_some() as fmi2Boolean, stop.unwrap_or(0.0));
                    let valid = start.is_finite() && stop.is_none_or(|e| e.is_finite() && e >= *start);
                    outcome(table::SETUP, ok_if(valid), s, vec![])
                }
                Call::EnterInit => outcome(table::ENTER_INIT, Expect::Ok, (a.enter_init)(c), vec![]),
                Call::ExitInit => outcome(table::EXIT_INIT, may_overflow(Expect::Ok, m.huge), (a.exit_init)(c), vec![]),
                Call::Terminate => outcome(table::TERMINATE, Expect::Ok, (a.terminate)(c), vec![]),
                Call::Reset => outcome(table::ALL, Expect::Ok, (a.reset)(c), vec![]),
                Call::SetReal(pairs) => {
                    let vr: Vec<Vr> = pairs.iter().map(|p| self.vr(p.0)).collect();
                    let v: Vec<f64> = pairs.iter().map(|p| p.1).collect();
                    let valid = pairs.iter().all(|&(pick, x)| {
                        self.var(pick).is_some_and(|var| {
                            var.ty == VariableType::Real
                                && var.causality != Causality::Output
                                && x.is_finite()
                                && (var.min..=var.max).contains(&x)
                                && !(var.variability == Variability::Fixed && m.initialized)
                        })
                    });
                    outcome(table::SET, ok_if(valid), (a.set_real)(c, vr.as_ptr(), vr.len(), v.as_ptr()), vec![])
                }
                Call::GetReal(picks) => {
                    let vr: Vec<Vr> = picks.iter().map(|&p| self.vr(p)).collect();
                    let mut v = vec![0.0; vr.len()];
                    let s = (a.get_real)(c, vr.as_ptr(), vr.len(), v.as_mut_ptr());
                    let valid = picks.iter().all(|&p| self.is(p, VariableType::Real));
                    outcome(table::GET, may_overflow(ok_if(valid), m.huge), s, v)
                }
                Call::SetBoolean(pairs) => {
                    let vr: Vec<Vr> = pairs.iter().map(|p| self.vr(p.0)).collect();
                    let v: Vec<fmi2Boolean> = pairs.iter().map(|p| p.1 as fmi2Boolean).collect();
                    let valid = pairs.iter().all(|&(pick, _)| {
                        self.var(pick).is_some_and(|var| {
                            var.ty == VariableType::Boolean
                                && var.causality != Causality::Output
                                && !(var.variability == Variability::Fixed && m.initialized)
                        })
                    });
                    outcome(table::SET, ok_if(valid), (a.set_boolean)(c, vr.as_ptr(), vr.len(), v.as_ptr()), vec![])
                }
                Call::GetBoolean(picks) => {
                    let vr: Vec<Vr> = picks.iter().map(|&p| self.vr(p)).collect();
                    let mut v = vec![7; vr.len()];
                    let s = (a.get_boolean)(c, vr.as_ptr(), vr.len(), v.as_mut_ptr());
                    let valid = picks.iter().all(|&p| self.is(p, VariableType::Boolean));
                    let bad = v.iter().find(|&&b| b != fmi2True && b != fmi2False);
                    let complaint = bad.filter(|_| s == fmi2OK).map(|b| format!("fmi2Boolean {b}"));
                    Outcome { complaint, ..outcome(table::GET, ok_if(valid), s, vec![]) }
                }
                Call::OtherType { integer, set, n } => {
                    let vr = [0 as Vr];
                    let s = match (integer, set) {
                        (true, false) => (a.get_integer)(c, vr.as_ptr(), *n, [0; 1].as_mut_ptr()),
                        (true, true) => (a.set_integer)(c, vr.as_ptr(), *n, [0; 1].as_ptr()),
                        (false, false) => (a.get_string)(c, vr.as_ptr(), *n, [std::ptr::null(); 1].as_mut_ptr()),
                        (false, true) => (a.set_string)(c, vr.as_ptr(), *n, [c"".as_ptr(); 1].as_ptr()),
                    };
                    outcome(if *set { table::SET } else { table::GET }, ok_if(*n == 0), s, vec![])
                }
                Call::SetInputDerivatives(triples) => {
                    let vr: Vec<Vr> = triples.iter().map(|t| self.vr(t.0)).collect();
                    let order: Vec<i32> = triples.iter().map(|t| t.1).collect();
                    let v: Vec<f64> = triples.iter().map(|t| t.2).collect();
                    let valid = triples.iter().all(|&(pick, o, x)| {
                        self.var(pick).is_some_and(|var| var.ty == VariableType::Real && var.causality == Causality::Input)
                            && o == 1
                            && x.is_finite()
                    });
                    let s = (a.set_input_derivatives)(c, vr.as_ptr(), vr.len(), order.as_ptr(), v.as_ptr());
                    outcome(table::SET_INPUT_DERIVATIVES, ok_if(valid), s, vec![])
                }
                Call::GetOutputDerivatives(pairs) => {
                    let vr: Vec<Vr> = pairs.iter().map(|t| self.vr(t.0)).collect();
                    let order: Vec<i32> = pairs.iter().map(|t| t.1).collect();
                    let mut v = vec![0.0; vr.len()];
                    let valid = pairs.iter().all(|&(pick, o)| {
                        self.var(pick).is_some_and(|var| var.ty == VariableType::Real && var.causality == Causality::Output) && o == 1
                    });
                    let s = (a.get_output_derivatives)(c, vr.as_ptr(), vr.len(), order.as_ptr(), v.as_mut_ptr());
                    outcome(table::GET_OUTPUT_DERIVATIVES, may_overflow(ok_if(valid), m.huge), s, v)
                }
                Call::Directional(unknown, known) => {
                    let u: Vec<Vr> = unknown.iter().map(|&p| self.vr(p)).collect();
                    let k: Vec<Vr> = known.iter().map(|p| self.vr(p.0)).collect();
                    let dv: Vec<f64> = known.iter().map(|p| p.1).collect();
                    let mut out = vec![0.0; u.len()];
                    let s = (a.directional)(c, u.as_ptr(), u.len(), k.as_ptr(), k.len(), dv.as_ptr(), out.as_mut_ptr());
                    let valid = unknown.iter().all(|&p| self.is(p, VariableType::Real))
                        && known.iter().all(|&(p, x)| {
                            self.var(p).is_some_and(|v| v.ty == VariableType::Real && v.causality == Causality::Input) && x.is_finite()
                        });
                    let huge = m.huge || dv.iter().any(|x| x.abs() > 1e100);
                    outcome(table::DIRECTIONAL, may_overflow(ok_if(valid), huge), s, out)
                }
                Call::DoStep(when, h) => {
                    let t = match when {
                        When::Now => m.time,
                        When::Later => m.time + 0.37,
                        When::NotANumber => f64::NAN,
                    };
                    let s = (a.do_step)(c, t, *h, fmi2True);
                    // the FMU's documented tolerance on currentCommunicationPoint
                    let on_time = (t - m.time).abs() <= 1e-9 * m.time.abs().max(1.0);
                    let valid = on_time && h.is_finite() && *h > 0.0 && (t + h).is_finite();
                    // a step longer than seconds may exceed what the modal stepper can take
                    outcome(table::DO_STEP, may_overflow(ok_if(valid), m.huge || *h > 10.0), s, vec![])
                }
                Call::GetState(slot) => {
                    let given = self.pointer(m, *slot);
                    let mut p = given;
                    let s = (a.get_state)(c, &mut p);
                    // a pointer given must be one of this instance's states, reused in place
                    let valid = given.is_null() || self.live(m, given).is_some();
                    let complaint = (s == fmi2OK && !given.is_null() && p != given).then(|| "a given state was not reused".to_string());
                    if s == fmi2OK {
                        let held = Held { ptr: p, time: m.time, initialized: m.initialized, huge: m.huge, bytes: None };
                        self.store(m, *slot, held);
                    }
                    Outcome { complaint, ..outcome(table::ALL, ok_if(valid), s, vec![]) }
                }
                Call::SetState(slot) => {
                    let p = self.pointer(m, *slot);
                    outcome(table::ALL, ok_if(self.live(m, p).is_some()), (a.set_state)(c, p), vec![])
                }
                Call::FreeState(slot) => {
                    let given = self.pointer(m, *slot);
                    let mut p = given;
                    // freeing NULL is ignored
                    let valid = given.is_null() || self.live(m, given).is_some();
                    let s = (a.free_state)(c, &mut p);
                    let complaint = (s == fmi2OK && !p.is_null()).then(|| "the freed pointer was not set to NULL".to_string());
                    if s == fmi2OK && !given.is_null() {
                        for sl in m.slots.iter_mut() {
                            if matches!(sl, Slot::Live(h) if h.ptr == given) {
                                *sl = Slot::Freed(given);
                            }
                        }
                    }
                    Outcome { complaint, ..outcome(table::ALL, ok_if(valid), s, vec![]) }
                }
                Call::Serialize(slot) => {
                    let p = self.pointer(m, *slot);
                    let mut n = 0usize;
                    let mut s = (a.state_size)(c, p, &mut n);
                    let mut bytes = vec![0u8; n];
                    if s == fmi2OK {
                        s = (a.serialize)(c, p, bytes.as_mut_ptr() as *mut fmi2Byte, n);
                    }
                    let live = self.live(m, p);
                    if let Some(Slot::Live(h)) = live.filter(|_| s == fmi2OK).map(|i| &mut m.slots[i]) {
                        h.bytes = Some(bytes);
                    }
                    outcome(table::ALL, ok_if(live.is_some()), s, vec![])
                }
                Call::Deserialize { from, into, corruption } => {
                    let src = match &m.slots[*from] {
                        Slot::Live(h) => h.bytes.clone().map(|b| (b, h.clone())),
                        _ => None,
                    };
                    let mut bytes = src.as_ref().map_or(b"junk".to_vec(), |s| s.0.clone());
                    let valid = src.is_some()
                        && match corruption {
                            Corruption::None => true,
                            Corruption::Truncated => {
                                bytes.pop();
                                false
                            }
                            Corruption::Magic => {
                                bytes[0] ^= 0x20;
                                false
                            }
                            Corruption::Damping(z) => {
                                bytes[28..36].copy_from_slice(&z.to_le_bytes());
                                (0.0..=0.99).contains(z)
                            }
                        };
                    let given = self.pointer(m, *into);
                    let mut p = given;
                    let s = (a.deserialize)(c, bytes.as_ptr() as *const fmi2Byte, bytes.len(), &mut p);
                    // into a state of this instance: reused in place; any other pointer is
                    // only overwritten with a new state
                    let reuse = self.live(m, given).is_some();
                    let complaint = (s == fmi2OK && reuse && p != given).then(|| "a given state was not reused".to_string());
                    if s == fmi2OK {
                        let (_, held) = src.expect("deserialised from held bytes");
                        self.store(m, *into, Held { ptr: p, bytes: None, ..held });
                    }
                    Outcome { complaint, ..outcome(table::ALL, ok_if(valid), s, vec![]) }
                }
                Call::Status { function, kind } => {
                    let (s, expect, complaint) = match function {
                        0 => {
                            let mut v = 99;
                            let s = (a.get_status)(c, *kind, &mut v);
                            let bad = (s == fmi2OK && v != fmi2OK).then(|| format!("fmi2DoStepStatus {v} after synchronous steps"));
                            (s, if *kind == fmi2DoStepStatus { Expect::Ok } else { Expect::Discard }, bad)
                        }
                        1 => {
                            let mut v = f64::NAN;
                            let s = (a.get_real_status)(c, *kind, &mut v);
                            // the last successful time is the model's time, to the bit
                            let bad = (s == fmi2OK && v.to_bits() != m.time.to_bits())
                                .then(|| format!("last successful time {v}, not {}", m.time));
                            (s, if *kind == fmi2LastSuccessfulTime { Expect::Ok } else { Expect::Discard }, bad)
                        }
                        2 => {
                            let mut v = 7;
                            let s = (a.get_boolean_status)(c, *kind, &mut v);
                            let want = if m.phase == Terminated { fmi2True } else { fmi2False };
                            let bad = (s == fmi2OK && v != want).then(|| format!("fmi2Terminated {v} in {:?}", m.phase));
                            (s, if *kind == fmi2Terminated { Expect::Ok } else { Expect::Discard }, bad)
                        }
                        3 => ((a.get_integer_status)(c, *kind, &mut 0), Expect::Discard, None),
                        _ => ((a.get_string_status)(c, *kind, &mut std::ptr::null()), Expect::Discard, None),
                    };
                    Outcome { complaint, ..outcome(table::STATUS, expect, s, vec![]) }
                }
                Call::CancelStep => outcome(table::CANCEL_STEP, Expect::Error, (a.cancel_step)(c), vec![]),
                Call::NullArrays => outcome(table::GET, Expect::Error, (a.get_real)(c, std::ptr::null(), 1, std::ptr::null_mut()), vec![]),
            }
        }
    }

    /// The pointer a slot passes.
    fn pointer(&self, m: &Model, slot: usize) -> fmi2FMUstate {
        match &m.slots[slot] {
            Slot::Empty => std::ptr::null_mut(),
            Slot::Live(h) => h.ptr,
            Slot::Freed(p) => *p,
        }
    }

    /// Holds a state got or deserialised: in its slot, and in every slot that held the same
    /// pointer (reused in place).
    fn store(&self, m: &mut Model, slot: usize, held: Held) {
        for sl in m.slots.iter_mut() {
            if matches!(sl, Slot::Live(h) if h.ptr == held.ptr) {
                *sl = Slot::Live(held.clone());
            }
        }
        m.slots[slot] = Slot::Live(held);
    }

    /// The slot holding `p` as a live state (a freed address may have been given out again).
    fn live(&self, m: &Model, p: fmi2FMUstate) -> Option<usize> {
        (!p.is_null()).then(|| m.slots.iter().position(|s| matches!(s, Slot::Live(h) if h.ptr == p))).flatten()
    }

    /// The model after a call that did not fail.
    fn advance(&self, m: &mut Model, call: &Call, allowed: &[Phase]) {
        if !allowed.contains(&m.phase) {
            return;
        }
        match call {
            Call::SetupExperiment(start, _) => m.time = *start,
            Call::EnterInit => m.phase = Init,
            Call::ExitInit => {
                m.phase = StepComplete;
                m.initialized = true;
            }
            Call::Terminate => m.phase = Terminated,
            Call::Reset => {
                *m = Model { phase: Instantiated, time: 0.0, initialized: false, huge: false, slots: std::mem::take(&mut m.slots) };
            }
            Call::SetReal(pairs) => {
                m.huge |= pairs.iter().any(|&(p, x)| x.abs() > 1e100 && self.var(p).is_some_and(|v| v.causality == Causality::Input))
            }
            Call::SetInputDerivatives(triples) => m.huge |= triples.iter().any(|t| t.2.abs() > 1e100),
            Call::DoStep(_, h) => m.time += h,
            Call::SetState(slot) => {
                let Some(Slot::Live(h)) = self.live(m, self.pointer(m, *slot)).map(|i| &m.slots[i]) else { return };
                (m.time, m.initialized, m.huge) = (h.time, h.initialized, h.huge);
                m.phase = if m.initialized {
                    StepComplete
                } else if m.phase == Init {
                    Init
                } else {
                    Instantiated
                };
            }
            _ => {}
        }
    }
}

fn env(name: &str, default: u64) -> u64 {
    std::env::var(name).ok().and_then(|v| v.parse().ok()).unwrap_or(default)
}

#[test]
fn random_fmi_call_sequences_follow_the_state_table() {
    let fmu = LoadedFmu::open(&support::default_fmu()).unwrap();
    let api = Api::load(&fmu.dir.join(format!("binaries/linux64/{}.so", fmu.md.model_identifier)));
    let vars = fmu
        .md
        .variables
        .iter()
        .map(|v| Var {
            vr: v.value_reference,
            ty: v.variable_type,
            causality: v.causality,
            variability: v.variability,
            min: v.min.unwrap_or(f64::NEG_INFINITY),
            max: v.max.unwrap_or(f64::INFINITY),
        })
        .collect();
    let settable: Vec<usize> = (0..fmu.md.variables.len()).filter(|&i| fmu.md.variables[i].causality != Causality::Output).collect();
    let outputs: Vec<usize> = (0..fmu.md.variables.len()).filter(|&i| fmu.md.variables[i].causality == Causality::Output).collect();
    let fuzz = Fuzz { fmu: &fmu, api, vars };
    let (cases, seed) = (env("TIBIAFMU_FUZZ_CASES", 2000), env("TIBIAFMU_FUZZ_SEED", 17));
    let mut key = [0u8; 32];
    key[..8].copy_from_slice(&seed.to_le_bytes());
    let config = Config { cases: cases as u32, failure_persistence: None, max_shrink_iters: 20_000, ..Config::default() };
    let mut runner = TestRunner::new_with_rng(config, TestRng::from_seed(RngAlgorithm::ChaCha, &key));
    let started = std::time::Instant::now();
    let result = runner.run(&calls(fuzz.vars.len(), &settable, &outputs), |seq| fuzz.run(&seq).map_err(TestCaseError::fail));
    let counts: Vec<usize> = STATUSES.iter().map(|s| s.load(Ordering::Relaxed)).collect();
    let phases: Vec<usize> = PHASES.iter().map(|s| s.load(Ordering::Relaxed)).collect();
    eprintln!(
        "{cases} sequences (seed {seed}), {} FMI calls in {:.1} s; statuses OK/Warning/Discard/Error/Fatal: {counts:?}; calls in instantiated/initializationMode/stepComplete/stepFailed/terminated/error: {phases:?}",
        CALLS.load(Ordering::Relaxed),
        started.elapsed().as_secs_f64()
    );
    if let Err(e) = result {
        panic!("{e}");
    }
    assert_eq!(counts[4], 0, "fmi2Fatal: a panic in the FMU");
    assert!(counts[0] > 0 && counts[2] > 0 && counts[3] > 0, "the sequences exercise every outcome");
    assert!(phases.iter().enumerate().all(|(i, &n)| n > 0 || table::ALL[i] == StepFailed), "calls in every state that occurs: {phases:?}");
}
