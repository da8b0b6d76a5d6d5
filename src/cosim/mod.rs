//! The models an FMU carries, as co-simulation slaves independent of any co-simulation
//! standard: named real variables (inputs, parameters, outputs) addressed by index, an exact
//! step, the exact partial derivatives of outputs with respect to inputs, and a state blob
//! ([`snapshot`]). The FMI 2.0 shim in `fmu/` maps [`Slave`] one to one; nothing here knows
//! FMI.
//!
//! A model is a file here with an `impl Slave`: the Timoshenko beam ([`TibiaSlave`]) and the
//! solid twin ([`SolidSlave`]) run the same modal machinery over the same reduced-model file
//! and differ in who they say they are; the viscoelastic leg ([`LegSlave`]) is a state space.
//! [`from_resource`] tells them apart by the resource file's `format` (and the solid by its
//! settings), read from a directory it does not trust ([`read_resource`]). Every slave's `set`
//! starts with [`check_set`] and every state blob is one format, checked like `set` when it is
//! restored, so the refusals an FMU user meets are the same whichever model is inside.
//!
//! **Refusals change nothing.** Every refused call leaves the slave as it was: several values
//! are set all or nothing ([`requests`]), and a step whose state or outputs would not be finite
//! (finite but absurd inputs, a knee force of 1e200 N, overflow the arithmetic) is refused with
//! [`SlaveError::StateNotFinite`] and the state before it kept. So a saved state is always a
//! consistent one, and no value a slave reports is NaN or infinite: a read that would be is
//! refused ([`SlaveError::NotFiniteResult`]).

mod leg;
mod modal;
pub mod requests;
mod resource;
pub mod snapshot;
mod solid;
mod tibia;

pub use leg::LegSlave;
pub use modal::{modal_variables, ModalBody, ModalSlave};
pub use resource::{read_resource, ResourceError, RESOURCE_LIMIT};
pub use snapshot::SnapshotError;
pub use solid::{SolidBody, SolidSlave};
pub use tibia::{BeamBody, TibiaSlave};

use crate::leg::LegResource;
use crate::reduction::ReducedModel;
use crate::runtime::StepError;

/// Name of the resource file an FMU carries (in its `resources/`): the reduced model of the
/// beam or the solid twin, or the leg's resource, told apart by its `format` field.
pub const RESOURCE_FILE: &str = "reduced.json";

/// What a variable is for.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Role {
    Input,
    /// Tunable parameter: may change between steps.
    Parameter,
    Output,
}

/// What values a variable takes.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Kind {
    Real,
    /// A switch: read and set as a Boolean (`get_boolean`, `set_boolean`), never as a number.
    Boolean,
}

/// One variable of the slave.
#[derive(Clone, Debug, PartialEq)]
pub struct Variable {
    pub name: String,
    pub description: String,
    pub role: Role,
    pub kind: Kind,
    /// Unit name: `N`, `N.m`, `m/s2`, `m`, `rad`, `ustrain`, `1`, `Pa`, `1/s`, ...; empty for a
    /// Boolean.
    pub unit: &'static str,
    /// For a Boolean: 0 (false) or 1 (true).
    pub start: Option<f64>,
    pub min: Option<f64>,
    pub max: Option<f64>,
    /// For outputs: whether they depend directly (feedthrough) on the inputs.
    pub feedthrough: bool,
    /// For parameters: may change during the run (else only before initialization ends).
    pub tunable: bool,
}

/// Who a slave is, for the people who receive it: the names and the text of an FMU's
/// description and documentation page.
#[derive(Clone, Debug, PartialEq)]
pub struct About {
    /// A C identifier naming the model (an FMU's `modelIdentifier` and library name).
    pub identifier: &'static str,
    /// Human name, with the subject: `tibiafmu solid subject01`.
    pub name: String,
    /// One sentence: the body, its reduction, what drives it and what it reports.
    pub description: String,
    /// Paragraphs of plain text for the documentation: frame, conventions, provenance.
    pub notes: Vec<String>,
}

/// Why a variable access or step was refused.
#[derive(Debug, PartialEq, thiserror::Error)]
pub enum SlaveError {
    #[error("value reference {0} does not exist")]
    UnknownVariable(usize),
    #[error("variable `{0}` is an output and cannot be set")]
    NotSettable(String),
    #[error("refused non-finite value {1} for `{0}`")]
    NotFinite(String, f64),
    #[error("variable `{0}` is a Boolean, not a Real")]
    NotReal(String),
    #[error("variable `{0}` is not a Boolean")]
    NotBoolean(String),
    #[error("variable `{0}` would be {1}, which is not finite: the inputs or the state are too large for finite arithmetic")]
    NotFiniteResult(String, f64),
    /// `action`: `the step from t = 0.001`, `the equilibrium start`.
    #[error("{action} was refused: {what} would be {value}, which is not finite (the inputs are too large for finite arithmetic); the state is unchanged")]
    StateNotFinite { action: String, what: String, value: f64 },
    #[error("variable `{0}`: value {1} is outside [{2}, {3}]")]
    OutOfRange(String, f64, f64, f64),
    #[error("input derivatives of order {0} are not supported (only 1)")]
    DerivativeOrder(i32),
    #[error("variable `{0}` is not an input")]
    NotAnInput(String),
    #[error("parameter `{0}` is fixed: it can only be set before initialization ends")]
    Fixed(String),
    #[error(transparent)]
    Step(#[from] StepError),
    #[error("snapshot: {0}")]
    Snapshot(#[from] SnapshotError),
    #[error("{0}")]
    Invalid(String),
}

/// A running model. Value references are indices into [`Slave::variables`].
pub trait Slave: Send {
    /// Who this model is.
    fn about(&self) -> About;
    fn variables(&self) -> &[Variable];
    fn time(&self) -> f64;
    fn set_time(&mut self, t: f64);
    /// Ends initialization: fixed parameters freeze; the parameters must form a valid model.
    fn initialize(&mut self) -> Result<(), SlaveError>;
    /// Whether initialization has ended (since the start or the last reset; a restored state
    /// says it for itself).
    fn is_initialized(&self) -> bool;
    /// Sets a Real input or parameter, after [`check_set`].
    fn set(&mut self, vr: usize, value: f64) -> Result<(), SlaveError>;
    /// Current value of any Real variable (outputs for the current state and inputs).
    fn get(&mut self, vr: usize) -> Result<f64, SlaveError>;
    /// Sets a Boolean parameter, after [`check_set_boolean`]. A model without Booleans keeps
    /// the default, whose check refuses every value reference.
    fn set_boolean(&mut self, vr: usize, _value: bool) -> Result<(), SlaveError> {
        check_set_boolean(self.variables(), vr, self.is_initialized())?;
        Err(SlaveError::NotBoolean(self.variables()[vr].name.clone()))
    }
    /// Current value of a Boolean variable.
    fn get_boolean(&mut self, vr: usize) -> Result<bool, SlaveError> {
        boolean(self.variables(), vr)?;
        Err(SlaveError::NotBoolean(self.variables()[vr].name.clone()))
    }
    /// Sets dⁿu/dtⁿ of an input for the next step, after [`check_input_derivative`] (order 1:
    /// a linearly varying input).
    fn set_input_derivative(&mut self, vr: usize, order: i32, value: f64) -> Result<(), SlaveError>;
    /// Advances from the current time by h, exactly: inputs held, or linear with the slopes
    /// set (first-order hold). Slopes apply to this step only. A step whose state or outputs
    /// would not be finite is refused and changes nothing ([`SlaveError::StateNotFinite`]).
    fn do_step(&mut self, h: f64) -> Result<(), SlaveError>;
    /// ∂unknown/∂known at constant state, `known` an input ([`identity_derivative`] first).
    fn directional_derivative(&mut self, unknown: usize, known: usize) -> Result<f64, SlaveError>;
    /// d/dt of an output now (order 1).
    fn output_derivative(&mut self, vr: usize) -> Result<f64, SlaveError>;
    /// Back to the start values at rest, before initialization.
    fn reset(&mut self) -> Result<(), SlaveError>;
    /// The complete state as a blob ([`snapshot`]): the dynamic state, every parameter and
    /// whether initialization has ended. A slave whose running state is a transform of the
    /// stored one may settle it on the stored form (so that it continues exactly as a restore
    /// of the blob would).
    fn snapshot(&mut self) -> Vec<u8>;
    /// Checks that bytes are a state this slave can restore, its values as [`check_set`] would
    /// (a blob is refused what `set` refuses).
    fn check_snapshot(&self, b: &[u8]) -> Result<(), SlaveError>;
    /// Restores a state taken from any slave of the same model.
    fn restore(&mut self, b: &[u8]) -> Result<(), SlaveError>;
}

/// Reads a resource file (the beam's or the solid twin's reduced model, or the leg's) and
/// returns its slave and the content hash an FMU's GUID derives from.
pub fn from_resource(text: &str) -> Result<(Box<dyn Slave>, String), String> {
    #[derive(serde::Deserialize)]
    struct Head {
        format: String,
    }
    let head: Head = serde_json::from_str(text).map_err(|e| format!("format: {e}"))?;
    if head.format == crate::leg::LEG_RESOURCE_FORMAT {
        let res = LegResource::from_json(text)?;
        let hash = res.content_hash.clone();
        let s = LegSlave::new(res).map_err(|e| format!("leg model rejected: {e}"))?;
        return Ok((Box::new(s), hash));
    }
    let rm = ReducedModel::from_json(text).map_err(|e| e.to_string())?;
    let hash = rm.content_hash.clone();
    let slave: Result<Box<dyn Slave>, SlaveError> = if SolidBody::is_of(&rm) {
        SolidSlave::new(rm).map(|s| Box::new(s) as Box<dyn Slave>)
    } else {
        TibiaSlave::new(rm).map(|s| Box::new(s) as Box<dyn Slave>)
    };
    Ok((slave.map_err(|e| format!("reduced model rejected: {e}"))?, hash))
}

/// The variable `vr` if it is a Real.
pub fn real(vars: &[Variable], vr: usize) -> Result<&Variable, SlaveError> {
    let var = vars.get(vr).ok_or(SlaveError::UnknownVariable(vr))?;
    match var.kind {
        Kind::Real => Ok(var),
        Kind::Boolean => Err(SlaveError::NotReal(var.name.clone())),
    }
}

/// The variable `vr` if it is a Boolean.
pub fn boolean(vars: &[Variable], vr: usize) -> Result<&Variable, SlaveError> {
    let var = vars.get(vr).ok_or(SlaveError::UnknownVariable(vr))?;
    match var.kind {
        Kind::Boolean => Ok(var),
        Kind::Real => Err(SlaveError::NotBoolean(var.name.clone())),
    }
}

/// The check every slave's `set` starts with: the variable exists, is a Real and not an
/// output, the value is finite and inside the declared range, and a fixed parameter is set
/// only before initialization ends.
pub fn check_set(vars: &[Variable], vr: usize, value: f64, initialized: bool) -> Result<(), SlaveError> {
    let var = vars.get(vr).ok_or(SlaveError::UnknownVariable(vr))?;
    if var.role == Role::Output {
        return Err(SlaveError::NotSettable(var.name.clone()));
    }
    let var = real(vars, vr)?;
    if !value.is_finite() {
        return Err(SlaveError::NotFinite(var.name.clone(), value));
    }
    let (lo, hi) = (var.min.unwrap_or(f64::NEG_INFINITY), var.max.unwrap_or(f64::INFINITY));
    if value < lo || value > hi {
        return Err(SlaveError::OutOfRange(var.name.clone(), value, lo, hi));
    }
    if var.role == Role::Parameter && !var.tunable && initialized {
        return Err(SlaveError::Fixed(var.name.clone()));
    }
    Ok(())
}

/// The check of `set_boolean`: the variable exists, is a Boolean and not an output, and a
/// fixed parameter is set only before initialization ends.
pub fn check_set_boolean(vars: &[Variable], vr: usize, initialized: bool) -> Result<(), SlaveError> {
    let var = boolean(vars, vr)?;
    if var.role == Role::Output {
        return Err(SlaveError::NotSettable(var.name.clone()));
    }
    if var.role == Role::Parameter && !var.tunable && initialized {
        return Err(SlaveError::Fixed(var.name.clone()));
    }
    Ok(())
}

/// A restored blob's value of `vr`, checked as `set` checks it before initialization: what
/// `set` refuses, a blob cannot bring in.
pub fn check_restored(vars: &[Variable], vr: usize, value: f64) -> Result<(), SnapshotError> {
    check_set(vars, vr, value, false).map_err(|e| SnapshotError::Invalid(e.to_string()))
}

/// Checks a `set_input_derivative` call: an input, order 1, a finite value.
pub fn check_input_derivative(vars: &[Variable], vr: usize, order: i32, value: f64) -> Result<(), SlaveError> {
    let var = real(vars, vr)?;
    if var.role != Role::Input {
        return Err(SlaveError::NotAnInput(var.name.clone()));
    }
    if order != 1 {
        return Err(SlaveError::DerivativeOrder(order));
    }
    if !value.is_finite() {
        return Err(SlaveError::NotFinite(var.name.clone(), value));
    }
    Ok(())
}

/// The part of ∂unknown/∂known every slave shares: both variables exist and are Reals, and
/// `known` is an input; an unknown that is not an output is a coordinate of its own
/// (`Some(δ)`). `None`: an output, which the model answers.
pub fn identity_derivative(vars: &[Variable], unknown: usize, known: usize) -> Result<Option<f64>, SlaveError> {
    let u = real(vars, unknown)?;
    let k = real(vars, known)?;
    if k.role != Role::Input {
        return Err(SlaveError::NotAnInput(k.name.clone()));
    }
    Ok((u.role != Role::Output).then_some(if unknown == known { 1.0 } else { 0.0 }))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn var(name: &str, role: Role, min: Option<f64>, max: Option<f64>, tunable: bool) -> Variable {
        let (description, unit, start, feedthrough, kind) = (String::new(), "1", None, false, Kind::Real);
        Variable { name: name.into(), description, role, kind, unit, start, min, max, feedthrough, tunable }
    }

    #[test]
    fn set_refuses_outputs_non_finite_out_of_range_and_late_fixed_values() {
        let vars = [
            var("u", Role::Input, None, None, false),
            var("zeta", Role::Parameter, Some(0.0), Some(0.99), true),
            var("flag", Role::Parameter, Some(0.0), Some(1.0), false),
            var("b", Role::Parameter, Some(0.0), None, true),
            var("y", Role::Output, None, None, false),
        ];
        assert_eq!(check_set(&vars, 0, -1e300, true), Ok(()));
        assert_eq!(check_set(&vars, 5, 0.0, false), Err(SlaveError::UnknownVariable(5)));
        assert_eq!(check_set(&vars, 4, 0.0, false), Err(SlaveError::NotSettable("y".into())));
        assert!(matches!(check_set(&vars, 0, f64::NAN, false), Err(SlaveError::NotFinite(..))));
        assert_eq!(check_set(&vars, 1, 1.5, false), Err(SlaveError::OutOfRange("zeta".into(), 1.5, 0.0, 0.99)));
        // a range open above reads [min, inf]
        assert_eq!(check_set(&vars, 3, -1.0, false), Err(SlaveError::OutOfRange("b".into(), -1.0, 0.0, f64::INFINITY)));
        assert_eq!(check_set(&vars, 3, 1e12, true), Ok(()));
        assert_eq!(check_set(&vars, 2, 1.0, false), Ok(()));
        assert_eq!(check_set(&vars, 2, 1.0, true), Err(SlaveError::Fixed("flag".into())));
        assert_eq!(check_set(&vars, 1, 0.5, true), Ok(()), "tunable after initialization");
    }

    #[test]
    fn a_boolean_is_set_only_as_a_boolean_and_a_real_only_as_a_real() {
        let flag = Variable { kind: Kind::Boolean, unit: "", min: None, max: None, ..var("flag", Role::Parameter, None, None, false) };
        let vars = [var("u", Role::Input, None, None, false), flag];
        assert_eq!(check_set(&vars, 1, 1.0, false), Err(SlaveError::NotReal("flag".into())));
        assert_eq!(check_set_boolean(&vars, 0, false), Err(SlaveError::NotBoolean("u".into())));
        assert_eq!(check_set_boolean(&vars, 1, false), Ok(()));
        assert_eq!(check_set_boolean(&vars, 1, true), Err(SlaveError::Fixed("flag".into())));
        assert_eq!(check_set_boolean(&vars, 2, false), Err(SlaveError::UnknownVariable(2)));
        assert_eq!(identity_derivative(&vars, 1, 0), Err(SlaveError::NotReal("flag".into())));
    }

    #[test]
    fn a_state_blob_restores_only_into_a_slave_of_its_own_model() {
        use crate::reduction::{reduce, ReductionSettings, SolidSettings};
        let s = crate::subject::default_subject();
        let rm = reduce(&s, &ReductionSettings::for_subject(&s)).unwrap();
        // the same modal data labelled as the solid twin's: the file's settings say which body
        let mut solid_rm = rm.clone();
        let mesh = crate::solid::LoftOptions::level(0);
        solid_rm.settings.solid = Some(SolidSettings { mesh, coupling: crate::solid::Coupling::Rigid, mesh_file: None });
        assert!(TibiaSlave::new(solid_rm.clone()).is_err() && SolidSlave::new(rm.clone()).is_err());
        let (solid, _) = from_resource(&solid_rm.to_json()).unwrap();
        assert_eq!(solid.about().identifier, "tibiafmu_solid");
        let (mut beam, hash) = from_resource(&rm.to_json()).unwrap();
        assert_eq!((beam.about().identifier, hash.as_str()), ("tibiafmu_beam", rm.content_hash.as_str()));
        let b = beam.snapshot();
        assert_eq!(&b[..8], b"TIBIAFMU");
        assert_eq!(solid.check_snapshot(&b), Err(SlaveError::Snapshot(SnapshotError::Magic("tibiafmu solid"))));
        beam.restore(&b).unwrap();
        // the damping ratio (the second value) must lie in [0, 0.99], as for `set`
        for z in [1.0, -0.1, 0.995] {
            let mut bad = b.clone();
            bad[20 + 8..20 + 16].copy_from_slice(&f64::to_le_bytes(z));
            assert!(matches!(beam.check_snapshot(&bad), Err(SlaveError::Snapshot(SnapshotError::Invalid(_)))), "{z}");
        }
    }

    #[test]
    fn derivatives_of_non_outputs_are_the_identity_and_only_inputs_are_known() {
        let vars = [
            var("u", Role::Input, None, None, false),
            var("p", Role::Parameter, None, None, true),
            var("y", Role::Output, None, None, false),
        ];
        assert_eq!(identity_derivative(&vars, 0, 0), Ok(Some(1.0)));
        assert_eq!(identity_derivative(&vars, 1, 0), Ok(Some(0.0)));
        assert_eq!(identity_derivative(&vars, 2, 0), Ok(None));
        assert_eq!(identity_derivative(&vars, 2, 1), Err(SlaveError::NotAnInput("p".into())));
        assert_eq!(identity_derivative(&vars, 3, 0), Err(SlaveError::UnknownVariable(3)));
        assert_eq!(check_input_derivative(&vars, 0, 2, 1.0), Err(SlaveError::DerivativeOrder(2)));
        assert_eq!(check_input_derivative(&vars, 1, 1, 1.0), Err(SlaveError::NotAnInput("p".into())));
    }
}
