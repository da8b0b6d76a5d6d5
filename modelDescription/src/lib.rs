//! FMI 2.0 Co-Simulation `modelDescription.xml` for the tibia FMU: written from
//! plain Rust values and read back into the same values.
//!
//! Only what the tibia FMU needs is modelled: Real and Boolean variables, units,
//! Real simple types, log categories and the default experiment. `ModelStructure`
//! is derived from the variables on writing (see [`ModelDescription::to_xml`]),
//! so it cannot disagree with them.

mod date;
mod read;
mod validate;
mod write;

pub use date::{date_time_utc, date_time_utc_now};

/// What went wrong, naming the variable or field so a caller can fix it.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum Error {
    /// An FMI 2.0 rule broken by one variable.
    #[error("variable \"{variable}\": {message}")]
    Variable { variable: String, message: String },
    /// An FMI 2.0 rule broken by a model-level field, unit, type or category.
    #[error("{field}: {message}")]
    Field { field: String, message: String },
    /// Malformed XML, or a file this crate cannot represent (e.g. an Integer variable).
    #[error("modelDescription.xml: {0}")]
    Parse(String),
}

/// The whole description; `variables` order is the ModelVariables order
/// (FMI index = position + 1), which dependency lists refer to.
#[derive(Debug, Clone, PartialEq)]
pub struct ModelDescription {
    pub model_name: String,
    /// Also the shared-library name, so it must be a C identifier.
    pub model_identifier: String,
    /// E.g. `"{8c4e810f-3df3-4a00-8276-176fa3c9f000}"`; must match the binary's.
    pub guid: String,
    /// Empty = attribute omitted (same for author, version, generation_*).
    pub description: String,
    pub author: String,
    pub version: String,
    pub generation_tool: String,
    /// xs:dateTime, e.g. `"2026-12-13T10:00:00Z"`; see [`date_time_utc`].
    pub generation_date_and_time: String,
    pub capabilities: CoSimulationCapabilities,
    pub units: Vec<Unit>,
    pub types: Vec<RealType>,
    pub log_categories: Vec<LogCategory>,
    pub default_experiment: Option<DefaultExperiment>,
    pub variables: Vec<ScalarVariable>,
}

/// Attributes of the `<CoSimulation>` element (all default to false / 0).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct CoSimulationCapabilities {
    pub needs_execution_tool: bool,
    pub can_handle_variable_communication_step_size: bool,
    pub can_interpolate_inputs: bool,
    pub max_output_derivative_order: u32,
    /// Spelled as in the standard ("Asynchronuously").
    pub can_run_asynchronuously: bool,
    pub can_be_instantiated_only_once_per_process: bool,
    pub can_not_use_memory_management_functions: bool,
    pub can_get_and_set_fmu_state: bool,
    pub can_serialize_fmu_state: bool,
    pub provides_directional_derivative: bool,
}

/// A unit; variables' values (fmi2Get/SetReal) are in this unit.
#[derive(Debug, Clone, PartialEq)]
pub struct Unit {
    pub name: String,
    pub base: BaseUnit,
    pub display: Vec<DisplayUnit>,
}

/// SI exponents with `base_value = factor * unit_value + offset`.
/// All exponents zero = dimensionless. Zero exponents, factor 1 and offset 0
/// are omitted in the XML. (A `<Unit>` read without `<BaseUnit>` becomes the
/// default here, i.e. dimensionless.)
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct BaseUnit {
    pub kg: i32,
    pub m: i32,
    pub s: i32,
    pub a: i32,
    pub k: i32,
    pub mol: i32,
    pub cd: i32,
    pub rad: i32,
    pub factor: f64,
    pub offset: f64,
}

impl Default for BaseUnit {
    fn default() -> Self {
        BaseUnit { kg: 0, m: 0, s: 0, a: 0, k: 0, mol: 0, cd: 0, rad: 0, factor: 1.0, offset: 0.0 }
    }
}

/// `display_value = factor * unit_value + offset` (FMI 2.0 fmi2Unit.xsd).
/// E.g. strain in unit "1" shown in "ustrain": factor 1e6.
#[derive(Debug, Clone, PartialEq)]
pub struct DisplayUnit {
    pub name: String,
    pub factor: f64,
    pub offset: f64,
}

/// A `<SimpleType>` with a `<Real>` element; variables refer to it by `declared_type`.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct RealType {
    pub name: String,
    pub quantity: Option<String>,
    pub unit: Option<String>,
    /// Must be a display unit of `unit`.
    pub display_unit: Option<String>,
}

#[derive(Debug, Clone, PartialEq, Eq)]
pub struct LogCategory {
    pub name: String,
    /// Empty = attribute omitted.
    pub description: String,
}

#[derive(Debug, Clone, Copy, PartialEq)]
pub struct DefaultExperiment {
    pub start_time: f64,
    pub stop_time: f64,
    pub tolerance: Option<f64>,
    /// For Co-Simulation: the preferred communication step size.
    pub step_size: f64,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Causality {
    Parameter,
    CalculatedParameter,
    Input,
    Output,
    Local,
    Independent,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Variability {
    Constant,
    Fixed,
    Tunable,
    Discrete,
    Continuous,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Initial {
    Exact,
    Approx,
    Calculated,
}

/// The type element of a `<ScalarVariable>` (the project needs no others).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Default)]
pub enum VariableType {
    #[default]
    Real,
    /// `start` is 0 (false) or 1 (true); no unit, declared type, min or max.
    Boolean,
}

impl VariableType {
    pub fn as_str(self) -> &'static str {
        match self {
            VariableType::Real => "Real",
            VariableType::Boolean => "Boolean",
        }
    }
}

/// A `<ScalarVariable>`: Real, or Boolean ([`VariableType`]).
#[derive(Debug, Clone, PartialEq)]
pub struct ScalarVariable {
    pub name: String,
    pub value_reference: u32,
    /// Value references are unique per type (FMI 2.0).
    pub variable_type: VariableType,
    /// Empty = attribute omitted.
    pub description: String,
    pub causality: Causality,
    pub variability: Variability,
    /// None = attribute omitted, i.e. the FMI default (see [`ScalarVariable::effective_initial`]).
    pub initial: Option<Initial>,
    pub declared_type: Option<String>,
    /// Overrides the declared type's unit.
    pub unit: Option<String>,
    /// For a Boolean: 0 = false, 1 = true.
    pub start: Option<f64>,
    pub min: Option<f64>,
    pub max: Option<f64>,
    /// For outputs: indices (1-based, into ModelVariables) of the variables it
    /// depends on directly; None = depends on all (attribute omitted);
    /// `Some(vec![])` = depends on none.
    pub dependencies: Option<Vec<usize>>,
}

impl ScalarVariable {
    /// A variable with everything optional left out, to fill in with struct update syntax.
    pub fn new(name: &str, value_reference: u32, causality: Causality, variability: Variability) -> Self {
        ScalarVariable {
            name: name.to_string(),
            value_reference,
            variable_type: VariableType::Real,
            description: String::new(),
            causality,
            variability,
            initial: None,
            declared_type: None,
            unit: None,
            start: None,
            min: None,
            max: None,
            dependencies: None,
        }
    }

    /// `initial` as given, else the FMI 2.0 default for this causality and
    /// variability; None where `initial` is not allowed (input, independent)
    /// or the combination itself is illegal.
    pub fn effective_initial(&self) -> Option<Initial> {
        if self.initial.is_some() {
            return self.initial;
        }
        use Causality as C;
        use Variability as V;
        match (self.causality, self.variability) {
            (C::Parameter, V::Fixed | V::Tunable) => Some(Initial::Exact),
            (C::CalculatedParameter, V::Fixed | V::Tunable) => Some(Initial::Calculated),
            (C::Output | C::Local, V::Constant) => Some(Initial::Exact),
            (C::Output, V::Discrete | V::Continuous) => Some(Initial::Calculated),
            (C::Local, _) => Some(Initial::Calculated),
            _ => None,
        }
    }
}

impl Causality {
    pub fn as_str(self) -> &'static str {
        match self {
            Causality::Parameter => "parameter",
            Causality::CalculatedParameter => "calculatedParameter",
            Causality::Input => "input",
            Causality::Output => "output",
            Causality::Local => "local",
            Causality::Independent => "independent",
        }
    }
    fn parse(s: &str) -> Option<Self> {
        [
            Causality::Parameter,
            Causality::CalculatedParameter,
            Causality::Input,
            Causality::Output,
            Causality::Local,
            Causality::Independent,
        ]
        .into_iter()
        .find(|c| c.as_str() == s)
    }
}

impl Variability {
    pub fn as_str(self) -> &'static str {
        match self {
            Variability::Constant => "constant",
            Variability::Fixed => "fixed",
            Variability::Tunable => "tunable",
            Variability::Discrete => "discrete",
            Variability::Continuous => "continuous",
        }
    }
    fn parse(s: &str) -> Option<Self> {
        [Variability::Constant, Variability::Fixed, Variability::Tunable, Variability::Discrete, Variability::Continuous]
            .into_iter()
            .find(|v| v.as_str() == s)
    }
}

impl Initial {
    pub fn as_str(self) -> &'static str {
        match self {
            Initial::Exact => "exact",
            Initial::Approx => "approx",
            Initial::Calculated => "calculated",
        }
    }
    fn parse(s: &str) -> Option<Self> {
        [Initial::Exact, Initial::Approx, Initial::Calculated].into_iter().find(|i| i.as_str() == s)
    }
}

impl ModelDescription {
    /// The XML text; validates first so an invalid FMU is never written.
    pub fn to_xml(&self) -> Result<String, Error> {
        self.validate()?;
        write::to_xml(self)
    }

    /// Parses a modelDescription.xml. Does not validate (call [`Self::validate`]);
    /// fails on anything it cannot hold, e.g. Integer or String variables.
    /// `InitialUnknowns` and `Derivatives` are not read (they are derived on writing);
    /// attributes this crate does not model (nominal, displayUnit on variables,
    /// dependenciesKind, ...) are dropped.
    pub fn from_xml(xml: &str) -> Result<ModelDescription, Error> {
        read::from_xml(xml)
    }

    /// Checks the FMI 2.0 rules (see the README for the list); the first
    /// broken rule is returned, naming the variable or field.
    pub fn validate(&self) -> Result<(), Error> {
        validate::validate(self)
    }

    pub fn variable(&self, name: &str) -> Option<&ScalarVariable> {
        self.variables.iter().find(|v| v.name == name)
    }

    /// 1-based ModelVariables index of `name`, as used in dependency lists.
    pub fn variable_index(&self, name: &str) -> Option<usize> {
        self.variables.iter().position(|v| v.name == name).map(|i| i + 1)
    }
}

/// xs:double text: shortest round-trip digits; exponent form for very small or
/// large magnitudes so `1e-300` does not print 300 zeros.
pub(crate) fn format_f64(x: f64) -> String {
    if x.is_nan() {
        "NaN".to_string()
    } else if x.is_infinite() {
        if x > 0.0 { "INF" } else { "-INF" }.to_string()
    } else {
        let a = x.abs();
        if a != 0.0 && !(1e-5..1e16).contains(&a) {
            format!("{x:e}")
        } else {
            format!("{x}")
        }
    }
}

/// Parses xs:double (also INF, -INF, NaN).
pub(crate) fn parse_f64(s: &str) -> Option<f64> {
    match s.trim() {
        "INF" | "+INF" => Some(f64::INFINITY),
        "-INF" => Some(f64::NEG_INFINITY),
        "NaN" => Some(f64::NAN),
        t => t.parse().ok(),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    // Floats must be valid xs:double and read back bit-exact, since the
    // round trip test compares with ==.
    #[test]
    fn floats_are_xs_double_and_round_trip() {
        for (x, s) in [
            (1e-6, "1e-6"),
            (0.02, "0.02"),
            (1e6, "1000000"),
            (0.0, "0"),
            (-2.5, "-2.5"),
            (1.5e300, "1.5e300"),
            (f64::INFINITY, "INF"),
            (f64::NEG_INFINITY, "-INF"),
        ] {
            assert_eq!(format_f64(x), s);
            assert_eq!(parse_f64(s), Some(x));
        }
        for x in [0.1, 1.0 / 3.0, 123456.789e-12, f64::MIN_POSITIVE, f64::MAX, 9.999e15] {
            assert_eq!(parse_f64(&format_f64(x)), Some(x), "{x}");
        }
        assert!(parse_f64("NaN").unwrap().is_nan());
        assert_eq!(parse_f64(" 1E3 "), Some(1000.0));
    }

    // The defaults decide InitialUnknowns and start rules, so they must
    // match the FMI 2.0 table.
    #[test]
    fn effective_initial_follows_the_fmi2_table() {
        use Causality as C;
        use Variability as V;
        let e = |c, v| ScalarVariable::new("x", 0, c, v).effective_initial();
        assert_eq!(e(C::Parameter, V::Tunable), Some(Initial::Exact));
        assert_eq!(e(C::CalculatedParameter, V::Fixed), Some(Initial::Calculated));
        assert_eq!(e(C::Input, V::Continuous), None);
        assert_eq!(e(C::Output, V::Continuous), Some(Initial::Calculated));
        assert_eq!(e(C::Output, V::Constant), Some(Initial::Exact));
        assert_eq!(e(C::Local, V::Tunable), Some(Initial::Calculated));
        assert_eq!(e(C::Independent, V::Continuous), None);
        assert_eq!(e(C::Parameter, V::Continuous), None);
    }
}
