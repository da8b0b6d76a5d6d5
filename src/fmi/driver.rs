//! A small FMI 2.0 Co-Simulation master: unzips an `.fmu` safely, loads its shared library
//! with libloading, resolves all 34 functions and runs the standard call sequence. Used by the
//! tests and by `tibiafmu cosim`; it drives any FMI 2.0 CS FMU with Real variables.

use std::ffi::{c_char, c_void, CStr, CString};
use std::path::{Path, PathBuf};
use std::sync::Mutex;

use model_description::{Causality, ModelDescription, VariableType};

use crate::fmi::types::*;
use crate::runtime::LoadTable;

#[derive(Debug, thiserror::Error)]
pub enum DriverError {
    #[error("{0}")]
    Io(String),
    #[error("{path}: unsafe path in the archive (absolute or `..`)")]
    UnsafePath { path: String },
    #[error("modelDescription.xml: {0}")]
    ModelDescription(String),
    #[error("shared library {path}: {reason}")]
    Library { path: String, reason: String },
    #[error("{function} returned status {status}{}", log_suffix(.log))]
    Status { function: &'static str, status: fmi2Status, log: Vec<String> },
    #[error("fmi2Instantiate returned NULL{}", log_suffix(.log))]
    Instantiate { log: Vec<String> },
    #[error("variable `{0}` is not in the model description")]
    UnknownVariable(String),
}

fn log_suffix(log: &[String]) -> String {
    if log.is_empty() {
        String::new()
    } else {
        format!(": {}", log.join(" | "))
    }
}

extern "C" {
    /// The C shim that formats printf-style messages (src/driver/logger.c).
    fn tibiafmu_logger(
        env: fmi2ComponentEnvironment,
        instance: fmi2String,
        status: fmi2Status,
        category: fmi2String,
        message: fmi2String,
        ...
    );
}

/// What the C shim finds behind `componentEnvironment`: the sink and its context (the
/// instance's message list). Passing the sink by address keeps it out of any symbol table.
#[repr(C)]
struct LogEnv {
    sink: extern "C" fn(*mut c_void, *const c_char, fmi2Status, *const c_char, *const c_char),
    ctx: *mut c_void,
}

/// Receives formatted log messages; `env` is the instance's message list.
extern "C" fn log_sink(env: *mut c_void, instance: *const c_char, status: fmi2Status, category: *const c_char, text: *const c_char) {
    let s = |p: *const c_char| if p.is_null() { String::new() } else { unsafe { CStr::from_ptr(p) }.to_string_lossy().into_owned() };
    if env.is_null() {
        return;
    }
    // SAFETY: env is the Box<Mutex<Vec<String>>> the driver registered with this instance.
    let log = unsafe { &*(env as *const Mutex<Vec<String>>) };
    if let Ok(mut l) = log.lock() {
        l.push(format!("[{}] {} {}: {}", status, s(instance), s(category), s(text)));
    }
}

macro_rules! api {
    ($($field:ident: $sym:literal => fn($($arg:ty),*) $(-> $ret:ty)?;)*) => {
        /// The 34 functions of an FMI 2.0 CS FMU.
        #[allow(non_snake_case)]
        struct Api { $($field: unsafe extern "C" fn($($arg),*) $(-> $ret)?,)* }
        impl Api {
            unsafe fn load(lib: &libloading::Library, path: &str) -> Result<Api, DriverError> {
                Ok(Api { $($field: *lib.get::<unsafe extern "C" fn($($arg),*) $(-> $ret)?>($sym)
                    .map_err(|e| DriverError::Library { path: path.into(), reason: format!("missing {}: {e}", String::from_utf8_lossy(&$sym[..$sym.len() - 1])) })?,)* })
            }
        }
    };
}

api! {
    get_types_platform: b"fmi2GetTypesPlatform\0" => fn() -> *const c_char;
    get_version: b"fmi2GetVersion\0" => fn() -> *const c_char;
    set_debug_logging: b"fmi2SetDebugLogging\0" => fn(fmi2Component, fmi2Boolean, usize, *const fmi2String) -> fmi2Status;
    instantiate: b"fmi2Instantiate\0" => fn(fmi2String, fmi2Type, fmi2String, fmi2String, *const fmi2CallbackFunctions, fmi2Boolean, fmi2Boolean) -> fmi2Component;
    free_instance: b"fmi2FreeInstance\0" => fn(fmi2Component);
    setup_experiment: b"fmi2SetupExperiment\0" => fn(fmi2Component, fmi2Boolean, fmi2Real, fmi2Real, fmi2Boolean, fmi2Real) -> fmi2Status;
    enter_initialization_mode: b"fmi2EnterInitializationMode\0" => fn(fmi2Component) -> fmi2Status;
    exit_initialization_mode: b"fmi2ExitInitializationMode\0" => fn(fmi2Component) -> fmi2Status;
    terminate: b"fmi2Terminate\0" => fn(fmi2Component) -> fmi2Status;
    reset: b"fmi2Reset\0" => fn(fmi2Component) -> fmi2Status;
    get_real: b"fmi2GetReal\0" => fn(fmi2Component, *const fmi2ValueReference, usize, *mut fmi2Real) -> fmi2Status;
    get_integer: b"fmi2GetInteger\0" => fn(fmi2Component, *const fmi2ValueReference, usize, *mut fmi2Integer) -> fmi2Status;
    get_boolean: b"fmi2GetBoolean\0" => fn(fmi2Component, *const fmi2ValueReference, usize, *mut fmi2Boolean) -> fmi2Status;
    get_string: b"fmi2GetString\0" => fn(fmi2Component, *const fmi2ValueReference, usize, *mut fmi2String) -> fmi2Status;
    set_real: b"fmi2SetReal\0" => fn(fmi2Component, *const fmi2ValueReference, usize, *const fmi2Real) -> fmi2Status;
    set_integer: b"fmi2SetInteger\0" => fn(fmi2Component, *const fmi2ValueReference, usize, *const fmi2Integer) -> fmi2Status;
    set_boolean: b"fmi2SetBoolean\0" => fn(fmi2Component, *const fmi2ValueReference, usize, *const fmi2Boolean) -> fmi2Status;
    set_string: b"fmi2SetString\0" => fn(fmi2Component, *const fmi2ValueReference, usize, *const fmi2String) -> fmi2Status;
    get_fmu_state: b"fmi2GetFMUstate\0" => fn(fmi2Component, *mut fmi2FMUstate) -> fmi2Status;
    set_fmu_state: b"fmi2SetFMUstate\0" => fn(fmi2Component, fmi2FMUstate) -> fmi2Status;
    free_fmu_state: b"fmi2FreeFMUstate\0" => fn(fmi2Component, *mut fmi2FMUstate) -> fmi2Status;
    serialized_fmu_state_size: b"fmi2SerializedFMUstateSize\0" => fn(fmi2Component, fmi2FMUstate, *mut usize) -> fmi2Status;
    serialize_fmu_state: b"fmi2SerializeFMUstate\0" => fn(fmi2Component, fmi2FMUstate, *mut fmi2Byte, usize) -> fmi2Status;
    deserialize_fmu_state: b"fmi2DeSerializeFMUstate\0" => fn(fmi2Component, *const fmi2Byte, usize, *mut fmi2FMUstate) -> fmi2Status;
    get_directional_derivative: b"fmi2GetDirectionalDerivative\0" => fn(fmi2Component, *const fmi2ValueReference, usize, *const fmi2ValueReference, usize, *const fmi2Real, *mut fmi2Real) -> fmi2Status;
    set_real_input_derivatives: b"fmi2SetRealInputDerivatives\0" => fn(fmi2Component, *const fmi2ValueReference, usize, *const fmi2Integer, *const fmi2Real) -> fmi2Status;
    get_real_output_derivatives: b"fmi2GetRealOutputDerivatives\0" => fn(fmi2Component, *const fmi2ValueReference, usize, *const fmi2Integer, *mut fmi2Real) -> fmi2Status;
    do_step: b"fmi2DoStep\0" => fn(fmi2Component, fmi2Real, fmi2Real, fmi2Boolean) -> fmi2Status;
    cancel_step: b"fmi2CancelStep\0" => fn(fmi2Component) -> fmi2Status;
    get_status: b"fmi2GetStatus\0" => fn(fmi2Component, fmi2StatusKind, *mut fmi2Status) -> fmi2Status;
    get_real_status: b"fmi2GetRealStatus\0" => fn(fmi2Component, fmi2StatusKind, *mut fmi2Real) -> fmi2Status;
    get_integer_status: b"fmi2GetIntegerStatus\0" => fn(fmi2Component, fmi2StatusKind, *mut fmi2Integer) -> fmi2Status;
    get_boolean_status: b"fmi2GetBooleanStatus\0" => fn(fmi2Component, fmi2StatusKind, *mut fmi2Boolean) -> fmi2Status;
    get_string_status: b"fmi2GetStringStatus\0" => fn(fmi2Component, fmi2StatusKind, *mut fmi2String) -> fmi2Status;
}

/// Extracts an archive into `dest`, refusing entries that would land outside it.
pub fn unzip(archive: &Path, dest: &Path) -> Result<(), DriverError> {
    let io = |e: std::io::Error| DriverError::Io(format!("{}: {e}", archive.display()));
    let f = std::fs::File::open(archive).map_err(io)?;
    let mut zip = zip::ZipArchive::new(f).map_err(|e| DriverError::Io(format!("{}: {e}", archive.display())))?;
    for i in 0..zip.len() {
        let mut entry = zip.by_index(i).map_err(|e| DriverError::Io(e.to_string()))?;
        let Some(rel) = entry.enclosed_name() else {
            return Err(DriverError::UnsafePath { path: entry.name().to_string() });
        };
        let out = dest.join(rel);
        if entry.is_dir() {
            std::fs::create_dir_all(&out).map_err(io)?;
            continue;
        }
        if let Some(p) = out.parent() {
            std::fs::create_dir_all(p).map_err(io)?;
        }
        let mut w = std::fs::File::create(&out).map_err(io)?;
        std::io::copy(&mut entry, &mut w).map_err(io)?;
    }
    Ok(())
}

/// An unpacked, loaded FMU.
pub struct LoadedFmu {
    pub md: ModelDescription,
    pub dir: PathBuf,
    _tmp: Option<tempfile::TempDir>,
    api: Api,
    _lib: libloading::Library,
}

impl LoadedFmu {
    /// Unzips `fmu` into a temporary directory and loads this platform's library
    /// (`binaries/linux64/<id>.so` on Linux).
    pub fn open(fmu: &Path) -> Result<LoadedFmu, DriverError> {
        let tmp = tempfile::tempdir().map_err(|e| DriverError::Io(e.to_string()))?;
        unzip(fmu, tmp.path())?;
        let mut l = Self::open_dir(tmp.path())?;
        l._tmp = Some(tmp);
        Ok(l)
    }

    /// Loads an already unpacked FMU directory.
    pub fn open_dir(dir: &Path) -> Result<LoadedFmu, DriverError> {
        let xml =
            std::fs::read_to_string(dir.join("modelDescription.xml")).map_err(|e| DriverError::Io(format!("modelDescription.xml: {e}")))?;
        let md = ModelDescription::from_xml(&xml).map_err(|e| DriverError::ModelDescription(e.to_string()))?;
        let platform = crate::fmi::Platform::host().ok_or_else(|| DriverError::Library {
            path: dir.display().to_string(),
            reason: format!("no FMI 2.0 platform folder for {} on {}", std::env::consts::OS, std::env::consts::ARCH),
        })?;
        let so = dir.join(platform.entry(&md.model_identifier));
        let path = so.display().to_string();
        // SAFETY: loading a shared library runs its initialisers; an FMU's are trusted by the
        // user who asked to run it.
        let lib =
            unsafe { libloading::Library::new(&so) }.map_err(|e| DriverError::Library { path: path.clone(), reason: e.to_string() })?;
        // SAFETY: the symbols have the FMI 2.0 signatures declared in `api!`.
        let api = unsafe { Api::load(&lib, &path)? };
        Ok(LoadedFmu { md, dir: dir.to_path_buf(), _tmp: None, api, _lib: lib })
    }

    /// Value reference of a variable by name.
    pub fn vr(&self, name: &str) -> Result<fmi2ValueReference, DriverError> {
        self.md.variable(name).map(|v| v.value_reference).ok_or_else(|| DriverError::UnknownVariable(name.into()))
    }

    /// `fmi2GetVersion()` and `fmi2GetTypesPlatform()`.
    pub fn version(&self) -> (String, String) {
        // SAFETY: both return static NUL-terminated strings.
        unsafe {
            (
                CStr::from_ptr((self.api.get_version)()).to_string_lossy().into(),
                CStr::from_ptr((self.api.get_types_platform)()).to_string_lossy().into(),
            )
        }
    }

    /// Instantiates with this FMU's GUID and resource location.
    pub fn instantiate(&self, name: &str, logging: bool) -> Result<Instance<'_>, DriverError> {
        // `file:///C:/dir` for a Windows drive path (RFC 8089), `file:///dir` elsewhere
        let path = self.dir.join("resources").display().to_string();
        let path = if cfg!(windows) { path.replace('\\', "/") } else { path };
        let uri = if path.starts_with('/') { format!("file://{path}") } else { format!("file:///{path}") };
        self.instantiate_with(name, &self.md.guid.clone(), &uri, logging)
    }

    /// Instantiates with an explicit GUID and resource URI (tests pass wrong ones on purpose).
    pub fn instantiate_with(&self, name: &str, guid: &str, resource_uri: &str, logging: bool) -> Result<Instance<'_>, DriverError> {
        let log: Box<Mutex<Vec<String>>> = Box::default();
        let env = Box::new(LogEnv { sink: log_sink, ctx: &*log as *const Mutex<Vec<String>> as *mut c_void });
        let logger: unsafe extern "C" fn(fmi2ComponentEnvironment, fmi2String, fmi2Status, fmi2String, fmi2String, ...) = tibiafmu_logger;
        let callbacks = Box::new(fmi2CallbackFunctions {
            logger: Some(logger),
            allocateMemory: Some(calloc_cb),
            freeMemory: Some(free_cb),
            stepFinished: None,
            componentEnvironment: &*env as *const LogEnv as *mut c_void,
        });
        let (n, g, u) = (cstring(name), cstring(guid), cstring(resource_uri));
        // SAFETY: all strings and the callback table outlive the instance (owned by it).
        let c = unsafe {
            (self.api.instantiate)(n.as_ptr(), fmi2CoSimulation, g.as_ptr(), u.as_ptr(), &*callbacks, fmi2False, logging as fmi2Boolean)
        };
        if c.is_null() {
            let log = log.lock().map(|l| l.clone()).unwrap_or_default();
            return Err(DriverError::Instantiate { log });
        }
        Ok(Instance { fmu: self, c, _callbacks: callbacks, _env: env, log })
    }
}

unsafe extern "C" fn calloc_cb(n: usize, size: usize) -> *mut c_void {
    libc::calloc(n, size)
}

unsafe extern "C" fn free_cb(p: *mut c_void) {
    libc::free(p)
}

fn cstring(s: &str) -> CString {
    CString::new(s.replace('\0', "")).expect("NULs removed")
}

/// One FMU instance; freed on drop.
pub struct Instance<'a> {
    fmu: &'a LoadedFmu,
    c: fmi2Component,
    _callbacks: Box<fmi2CallbackFunctions>,
    _env: Box<LogEnv>,
    log: Box<Mutex<Vec<String>>>,
}

/// An FMU state held by the master.
#[derive(Debug)]
pub struct FmuState(fmi2FMUstate);

impl Instance<'_> {
    /// Messages logged so far.
    pub fn messages(&self) -> Vec<String> {
        self.log.lock().map(|l| l.clone()).unwrap_or_default()
    }

    fn check(&self, function: &'static str, status: fmi2Status) -> Result<(), DriverError> {
        if status == fmi2OK || status == fmi2Warning {
            Ok(())
        } else {
            Err(DriverError::Status { function, status, log: self.messages() })
        }
    }

    /// The raw component, for calling functions the wrapper does not cover.
    pub fn raw(&self) -> fmi2Component {
        self.c
    }

    pub fn set_debug_logging(&self, on: bool, categories: &[&str]) -> Result<(), DriverError> {
        let c: Vec<CString> = categories.iter().map(|s| cstring(s)).collect();
        let p: Vec<fmi2String> = c.iter().map(|s| s.as_ptr()).collect();
        self.check("fmi2SetDebugLogging", unsafe { (self.fmu.api.set_debug_logging)(self.c, on as fmi2Boolean, p.len(), p.as_ptr()) })
    }

    pub fn setup_experiment(&self, start: f64, stop: Option<f64>) -> Result<(), DriverError> {
        self.check("fmi2SetupExperiment", unsafe {
            (self.fmu.api.setup_experiment)(self.c, fmi2False, 0.0, start, stop.is_some() as fmi2Boolean, stop.unwrap_or(0.0))
        })
    }

    pub fn enter_initialization_mode(&self) -> Result<(), DriverError> {
        self.check("fmi2EnterInitializationMode", unsafe { (self.fmu.api.enter_initialization_mode)(self.c) })
    }

    pub fn exit_initialization_mode(&self) -> Result<(), DriverError> {
        self.check("fmi2ExitInitializationMode", unsafe { (self.fmu.api.exit_initialization_mode)(self.c) })
    }

    pub fn set_real(&self, vr: &[fmi2ValueReference], v: &[f64]) -> Result<(), DriverError> {
        assert_eq!(vr.len(), v.len());
        self.check("fmi2SetReal", unsafe { (self.fmu.api.set_real)(self.c, vr.as_ptr(), vr.len(), v.as_ptr()) })
    }

    pub fn get_real(&self, vr: &[fmi2ValueReference], v: &mut [f64]) -> Result<(), DriverError> {
        assert_eq!(vr.len(), v.len());
        self.check("fmi2GetReal", unsafe { (self.fmu.api.get_real)(self.c, vr.as_ptr(), vr.len(), v.as_mut_ptr()) })
    }

    pub fn set_boolean(&self, vr: &[fmi2ValueReference], v: &[bool]) -> Result<(), DriverError> {
        assert_eq!(vr.len(), v.len());
        let b: Vec<fmi2Boolean> = v.iter().map(|&x| if x { fmi2True } else { fmi2False }).collect();
        self.check("fmi2SetBoolean", unsafe { (self.fmu.api.set_boolean)(self.c, vr.as_ptr(), vr.len(), b.as_ptr()) })
    }

    pub fn get_boolean(&self, vr: &[fmi2ValueReference], v: &mut [bool]) -> Result<(), DriverError> {
        assert_eq!(vr.len(), v.len());
        let mut b = vec![fmi2False; vr.len()];
        self.check("fmi2GetBoolean", unsafe { (self.fmu.api.get_boolean)(self.c, vr.as_ptr(), vr.len(), b.as_mut_ptr()) })?;
        v.iter_mut().zip(&b).for_each(|(x, &y)| *x = y != fmi2False);
        Ok(())
    }

    pub fn set_real_input_derivatives(&self, vr: &[fmi2ValueReference], order: &[i32], v: &[f64]) -> Result<(), DriverError> {
        self.check("fmi2SetRealInputDerivatives", unsafe {
            (self.fmu.api.set_real_input_derivatives)(self.c, vr.as_ptr(), vr.len(), order.as_ptr(), v.as_ptr())
        })
    }

    pub fn get_real_output_derivatives(&self, vr: &[fmi2ValueReference], order: &[i32], v: &mut [f64]) -> Result<(), DriverError> {
        self.check("fmi2GetRealOutputDerivatives", unsafe {
            (self.fmu.api.get_real_output_derivatives)(self.c, vr.as_ptr(), vr.len(), order.as_ptr(), v.as_mut_ptr())
        })
    }

    pub fn directional_derivative(
        &self,
        unknown: &[fmi2ValueReference],
        known: &[fmi2ValueReference],
        dv_known: &[f64],
        dv_unknown: &mut [f64],
    ) -> Result<(), DriverError> {
        self.check("fmi2GetDirectionalDerivative", unsafe {
            (self.fmu.api.get_directional_derivative)(
                self.c,
                unknown.as_ptr(),
                unknown.len(),
                known.as_ptr(),
                known.len(),
                dv_known.as_ptr(),
                dv_unknown.as_mut_ptr(),
            )
        })
    }

    pub fn do_step(&self, t: f64, h: f64) -> Result<(), DriverError> {
        self.check("fmi2DoStep", unsafe { (self.fmu.api.do_step)(self.c, t, h, fmi2True) })
    }

    pub fn terminate(&self) -> Result<(), DriverError> {
        self.check("fmi2Terminate", unsafe { (self.fmu.api.terminate)(self.c) })
    }

    pub fn reset(&self) -> Result<(), DriverError> {
        self.check("fmi2Reset", unsafe { (self.fmu.api.reset)(self.c) })
    }

    pub fn get_state(&self) -> Result<FmuState, DriverError> {
        let mut s: fmi2FMUstate = std::ptr::null_mut();
        self.check("fmi2GetFMUstate", unsafe { (self.fmu.api.get_fmu_state)(self.c, &mut s) })?;
        Ok(FmuState(s))
    }

    pub fn set_state(&self, s: &FmuState) -> Result<(), DriverError> {
        self.check("fmi2SetFMUstate", unsafe { (self.fmu.api.set_fmu_state)(self.c, s.0) })
    }

    pub fn free_state(&self, mut s: FmuState) -> Result<(), DriverError> {
        self.check("fmi2FreeFMUstate", unsafe { (self.fmu.api.free_fmu_state)(self.c, &mut s.0) })
    }

    pub fn serialize_state(&self, s: &FmuState) -> Result<Vec<u8>, DriverError> {
        let mut n = 0usize;
        self.check("fmi2SerializedFMUstateSize", unsafe { (self.fmu.api.serialized_fmu_state_size)(self.c, s.0, &mut n) })?;
        let mut b = vec![0u8; n];
        self.check("fmi2SerializeFMUstate", unsafe {
            (self.fmu.api.serialize_fmu_state)(self.c, s.0, b.as_mut_ptr() as *mut fmi2Byte, n)
        })?;
        Ok(b)
    }

    pub fn deserialize_state(&self, b: &[u8]) -> Result<FmuState, DriverError> {
        let mut s: fmi2FMUstate = std::ptr::null_mut();
        self.check("fmi2DeSerializeFMUstate", unsafe {
            (self.fmu.api.deserialize_fmu_state)(self.c, b.as_ptr() as *const fmi2Byte, b.len(), &mut s)
        })?;
        Ok(FmuState(s))
    }

    /// Status of `fmi2GetRealStatus(fmi2LastSuccessfulTime)`.
    pub fn last_successful_time(&self) -> Result<f64, DriverError> {
        let mut t = f64::NAN;
        self.check("fmi2GetRealStatus", unsafe { (self.fmu.api.get_real_status)(self.c, fmi2LastSuccessfulTime, &mut t) })?;
        Ok(t)
    }

    /// Calls the remaining functions with empty arguments (they must exist and answer).
    pub fn probe_other_functions(&self) -> Vec<(&'static str, fmi2Status)> {
        let a = &self.fmu.api;
        let mut st = fmi2OK;
        let mut i = 0;
        let mut b = 0;
        let mut s: fmi2String = std::ptr::null();
        unsafe {
            vec![
                ("fmi2GetInteger", (a.get_integer)(self.c, std::ptr::null(), 0, std::ptr::null_mut())),
                ("fmi2GetBoolean", (a.get_boolean)(self.c, std::ptr::null(), 0, std::ptr::null_mut())),
                ("fmi2GetString", (a.get_string)(self.c, std::ptr::null(), 0, std::ptr::null_mut())),
                ("fmi2SetInteger", (a.set_integer)(self.c, std::ptr::null(), 0, std::ptr::null())),
                ("fmi2SetBoolean", (a.set_boolean)(self.c, std::ptr::null(), 0, std::ptr::null())),
                ("fmi2SetString", (a.set_string)(self.c, std::ptr::null(), 0, std::ptr::null())),
                ("fmi2GetStatus", (a.get_status)(self.c, fmi2DoStepStatus, &mut st)),
                ("fmi2GetIntegerStatus", (a.get_integer_status)(self.c, fmi2DoStepStatus, &mut i)),
                ("fmi2GetBooleanStatus", (a.get_boolean_status)(self.c, fmi2Terminated, &mut b)),
                ("fmi2GetStringStatus", (a.get_string_status)(self.c, fmi2DoStepStatus, &mut s)),
                ("fmi2CancelStep", (a.cancel_step)(self.c)),
            ]
        }
    }
}

impl Drop for Instance<'_> {
    fn drop(&mut self) {
        // SAFETY: c came from fmi2Instantiate of this library and is freed once.
        unsafe { (self.fmu.api.free_instance)(self.c) };
    }
}

/// Result of a co-simulation run: column names and rows (time first).
pub struct Run {
    pub names: Vec<String>,
    pub rows: Vec<Vec<f64>>,
}

/// The standard call sequence: instantiate, setup, initialise, then per step set the inputs
/// (with their slopes, when the FMU can interpolate inputs), do the step, read every Real
/// output.
pub fn simulate(fmu: &LoadedFmu, table: &LoadTable, step: f64) -> Result<Run, DriverError> {
    let inst = fmu.instantiate("tibiafmu-driver", false)?;
    let inputs: Vec<fmi2ValueReference> = table.names.iter().map(|n| fmu.vr(n)).collect::<Result<_, _>>()?;
    let outputs: Vec<&model_description::ScalarVariable> =
        fmu.md.variables.iter().filter(|v| v.causality == Causality::Output && v.variable_type == VariableType::Real).collect();
    let out_vr: Vec<fmi2ValueReference> = outputs.iter().map(|v| v.value_reference).collect();
    let (t0, t1) = (table.time[0], *table.time.last().unwrap());
    let n = ((t1 - t0) / step).round() as usize;
    inst.setup_experiment(t0, Some(t0 + n as f64 * step))?;
    inst.enter_initialization_mode()?;
    let mut u = vec![0.0; inputs.len()];
    let mut u1 = vec![0.0; inputs.len()];
    table.at(t0, &mut u);
    inst.set_real(&inputs, &u)?;
    inst.exit_initialization_mode()?;
    let interpolate = fmu.md.capabilities.can_interpolate_inputs;
    let order = vec![1; inputs.len()];
    let mut y = vec![0.0; out_vr.len()];
    let mut rows = Vec::with_capacity(n + 1);
    for k in 0..=n {
        let t = t0 + k as f64 * step;
        table.at(t, &mut u);
        inst.set_real(&inputs, &u)?;
        inst.get_real(&out_vr, &mut y)?;
        rows.push(std::iter::once(t).chain(y.iter().copied()).collect());
        if k < n {
            if interpolate {
                table.at(t + step, &mut u1);
                let slope: Vec<f64> = u.iter().zip(&u1).map(|(a, b)| (b - a) / step).collect();
                inst.set_real_input_derivatives(&inputs, &order, &slope)?;
            }
            inst.do_step(t, step)?;
        }
    }
    inst.terminate()?;
    let names = std::iter::once("t".to_string()).chain(outputs.iter().map(|v| v.name.clone())).collect();
    Ok(Run { names, rows })
}
