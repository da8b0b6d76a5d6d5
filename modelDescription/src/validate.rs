//! FMI 2.0 rules that the XML schema alone does not catch (plus the schema's
//! own minimums), so a written file passes importers such as fmpy.

use std::collections::{HashMap, HashSet};

use crate::{Causality as C, Error, Initial, ModelDescription, ScalarVariable, Variability as V, VariableType};

fn field(field: impl Into<String>, message: impl Into<String>) -> Error {
    Error::Field { field: field.into(), message: message.into() }
}

fn var(v: &ScalarVariable, message: impl Into<String>) -> Error {
    Error::Variable { variable: v.name.clone(), message: message.into() }
}

/// Characters XML 1.0 can carry at all (`multi_line`: also tab, LF, CR).
fn check_text(name: &str, s: &str, multi_line: bool) -> Result<(), Error> {
    let bad = s.chars().find(|&c| {
        let ws = matches!(c, '\t' | '\n' | '\r');
        (ws && !multi_line) || (!ws && (c < ' ' || c == '\u{FFFE}' || c == '\u{FFFF}'))
    });
    match bad {
        Some(c) => Err(field(name, format!("contains character {c:?}, which this attribute cannot hold"))),
        None => Ok(()),
    }
}

fn check_name(what: &str, s: &str) -> Result<(), Error> {
    if s.trim().is_empty() {
        return Err(field(what, "must not be empty"));
    }
    check_text(what, s, false)
}

fn check_finite(what: &str, x: f64) -> Result<(), Error> {
    if x.is_finite() {
        Ok(())
    } else {
        Err(field(what, format!("must be finite, is {x}")))
    }
}

pub(crate) fn validate(md: &ModelDescription) -> Result<(), Error> {
    check_model(md)?;
    let units = check_units(md)?;
    let types = check_types(md, &units)?;
    check_variables(md, &units, &types)
}

fn check_model(md: &ModelDescription) -> Result<(), Error> {
    if md.model_name.trim().is_empty() {
        return Err(field("modelName", "must not be empty"));
    }
    check_text("modelName", &md.model_name, true)?;
    if !is_c_identifier(&md.model_identifier) {
        return Err(field(
            "modelIdentifier",
            format!("\"{}\" is not a C identifier (it names the shared library and C functions)", md.model_identifier),
        ));
    }
    check_name("guid", &md.guid)?;
    check_text("description", &md.description, true)?;
    check_text("author", &md.author, true)?;
    check_text("version", &md.version, false)?;
    check_text("generationTool", &md.generation_tool, false)?;
    let dt = &md.generation_date_and_time;
    if !dt.is_empty() && !is_xs_date_time(dt) {
        return Err(field("generationDateAndTime", format!("\"{dt}\" is not an xs:dateTime like 2026-12-13T10:00:00Z")));
    }
    let caps = &md.capabilities;
    if caps.can_serialize_fmu_state && !caps.can_get_and_set_fmu_state {
        return Err(field("CoSimulation", "canSerializeFMUstate needs canGetAndSetFMUstate"));
    }
    let mut seen = HashSet::new();
    for c in &md.log_categories {
        check_name("LogCategories/Category name", &c.name)?;
        check_text(&format!("LogCategories/Category \"{}\" description", c.name), &c.description, true)?;
        if !seen.insert(c.name.as_str()) {
            return Err(field(format!("LogCategories/Category \"{}\"", c.name), "name is defined twice"));
        }
    }
    if let Some(e) = &md.default_experiment {
        check_finite("DefaultExperiment startTime", e.start_time)?;
        check_finite("DefaultExperiment stopTime", e.stop_time)?;
        check_finite("DefaultExperiment stepSize", e.step_size)?;
        if e.stop_time <= e.start_time {
            return Err(field("DefaultExperiment stopTime", "must be greater than startTime"));
        }
        if e.step_size <= 0.0 {
            return Err(field("DefaultExperiment stepSize", "must be positive"));
        }
        if let Some(t) = e.tolerance {
            if !(t.is_finite() && t > 0.0) {
                return Err(field("DefaultExperiment tolerance", "must be positive and finite"));
            }
        }
    }
    Ok(())
}

/// Unit name -> its display unit names.
fn check_units(md: &ModelDescription) -> Result<HashMap<&str, HashSet<&str>>, Error> {
    let mut units = HashMap::new();
    for u in &md.units {
        check_name("UnitDefinitions/Unit name", &u.name)?;
        let what = format!("Unit \"{}\"", u.name);
        if units.contains_key(u.name.as_str()) {
            return Err(field(what, "name is defined twice"));
        }
        check_finite(&format!("{what} BaseUnit factor"), u.base.factor)?;
        check_finite(&format!("{what} BaseUnit offset"), u.base.offset)?;
        if u.base.factor == 0.0 {
            return Err(field(format!("{what} BaseUnit factor"), "must not be zero"));
        }
        let mut display = HashSet::new();
        for d in &u.display {
            check_name(&format!("{what} DisplayUnit name"), &d.name)?;
            let dwhat = format!("{what} DisplayUnit \"{}\"", d.name);
            if !display.insert(d.name.as_str()) {
                return Err(field(dwhat, "name is defined twice in this unit"));
            }
            check_finite(&format!("{dwhat} factor"), d.factor)?;
            check_finite(&format!("{dwhat} offset"), d.offset)?;
            if d.factor == 0.0 {
                return Err(field(format!("{dwhat} factor"), "must not be zero"));
            }
        }
        units.insert(u.name.as_str(), display);
    }
    Ok(units)
}

fn check_types<'a>(md: &'a ModelDescription, units: &HashMap<&str, HashSet<&str>>) -> Result<HashSet<&'a str>, Error> {
    let mut types = HashSet::new();
    for t in &md.types {
        check_name("TypeDefinitions/SimpleType name", &t.name)?;
        let what = format!("SimpleType \"{}\"", t.name);
        if !types.insert(t.name.as_str()) {
            return Err(field(what, "name is defined twice"));
        }
        if let Some(q) = &t.quantity {
            check_text(&format!("{what} quantity"), q, false)?;
        }
        match (&t.unit, &t.display_unit) {
            (None, Some(d)) => {
                return Err(field(what, format!("displayUnit \"{d}\" given without a unit")));
            }
            (Some(u), d) => {
                let Some(display) = units.get(u.as_str()) else {
                    return Err(field(what, format!("unit \"{u}\" is not in UnitDefinitions")));
                };
                if let Some(d) = d {
                    if !display.contains(d.as_str()) {
                        return Err(field(what, format!("displayUnit \"{d}\" is not a DisplayUnit of unit \"{u}\"")));
                    }
                }
            }
            (None, None) => {}
        }
    }
    Ok(types)
}

fn check_variables(md: &ModelDescription, units: &HashMap<&str, HashSet<&str>>, types: &HashSet<&str>) -> Result<(), Error> {
    if md.variables.is_empty() {
        return Err(field("ModelVariables", "must hold at least one variable (schema)"));
    }
    let mut names: HashMap<&str, usize> = HashMap::new();
    let mut vrs: HashMap<(VariableType, u32), &str> = HashMap::new();
    let mut independent: Option<&str> = None;
    for (i, v) in md.variables.iter().enumerate() {
        if !is_structured_name(&v.name) {
            return Err(var(v, "not a legal name for variableNamingConvention=\"structured\""));
        }
        if let Some(first) = names.insert(v.name.as_str(), i + 1) {
            return Err(var(v, format!("name used twice (variables {first} and {})", i + 1)));
        }
        if let Some(other) = vrs.insert((v.variable_type, v.value_reference), v.name.as_str()) {
            return Err(var(v, format!("valueReference {} is already used by \"{other}\"", v.value_reference)));
        }
        check_text(&format!("variable \"{}\" description", v.name), &v.description, true)?;
        if v.causality == C::Independent {
            if let Some(first) = independent {
                return Err(var(v, format!("second independent variable (first is \"{first}\")")));
            }
            independent = Some(&v.name);
        }
        check_combination(v)?;
        check_start(v)?;
        check_range(v)?;
        check_boolean(v)?;
        if let Some(u) = &v.unit {
            if !units.contains_key(u.as_str()) {
                return Err(var(v, format!("unit \"{u}\" is not in UnitDefinitions")));
            }
        }
        if let Some(t) = &v.declared_type {
            if !types.contains(t.as_str()) {
                return Err(var(v, format!("declaredType \"{t}\" is not in TypeDefinitions")));
            }
        }
        check_dependencies(md, v)?;
    }
    Ok(())
}

/// FMI 2.0 table of causality x variability, and the `initial` values each allows.
fn check_combination(v: &ScalarVariable) -> Result<(), Error> {
    use Initial::*;
    let allowed: Option<&[Initial]> = match (v.causality, v.variability) {
        (C::Parameter, V::Fixed | V::Tunable) => Some(&[Exact]),
        (C::CalculatedParameter, V::Fixed | V::Tunable) => Some(&[Calculated, Approx]),
        (C::Input, V::Discrete | V::Continuous) => Some(&[]),
        (C::Output | C::Local, V::Constant) => Some(&[Exact]),
        (C::Output, V::Discrete | V::Continuous) => Some(&[Exact, Approx, Calculated]),
        (C::Local, V::Fixed | V::Tunable) => Some(&[Calculated, Approx]),
        (C::Local, V::Discrete | V::Continuous) => Some(&[Exact, Approx, Calculated]),
        (C::Independent, V::Continuous) => Some(&[]),
        _ => None,
    };
    let Some(allowed) = allowed else {
        let needs = match v.causality {
            C::Parameter | C::CalculatedParameter => "fixed or tunable",
            C::Input => "discrete or continuous",
            C::Output => "constant, discrete or continuous",
            C::Independent => "continuous",
            C::Local => unreachable!("local allows every variability"),
        };
        return Err(var(
            v,
            format!(
                "causality=\"{}\" with variability=\"{}\" is not allowed (needs {needs})",
                v.causality.as_str(),
                v.variability.as_str()
            ),
        ));
    };
    if let Some(i) = v.initial {
        if !allowed.contains(&i) {
            let msg = if allowed.is_empty() {
                format!("initial must not be given for causality=\"{}\"", v.causality.as_str())
            } else {
                let names: Vec<_> = allowed.iter().map(|a| a.as_str()).collect();
                format!(
                    "initial=\"{}\" is not allowed for causality=\"{}\", variability=\"{}\" (allowed: {})",
                    i.as_str(),
                    v.causality.as_str(),
                    v.variability.as_str(),
                    names.join(", ")
                )
            };
            return Err(var(v, msg));
        }
    }
    Ok(())
}

/// start is required for inputs and initial exact/approx, forbidden for
/// initial calculated and the independent variable.
fn check_start(v: &ScalarVariable) -> Result<(), Error> {
    let init = v.effective_initial();
    let required = v.causality == C::Input || matches!(init, Some(Initial::Exact | Initial::Approx));
    let forbidden = v.causality == C::Independent || init == Some(Initial::Calculated);
    match v.start {
        None if required => {
            let why = match init {
                Some(i) => format!("initial=\"{}\"", i.as_str()),
                None => format!("causality=\"{}\"", v.causality.as_str()),
            };
            Err(var(v, format!("start is required ({why})")))
        }
        Some(_) if forbidden => {
            let why = match init {
                Some(i) => format!("initial=\"{}\"", i.as_str()),
                None => format!("causality=\"{}\"", v.causality.as_str()),
            };
            Err(var(
                v,
                format!("start must not be given ({why}{})", if v.initial.is_none() && init.is_some() { ", the default" } else { "" }),
            ))
        }
        _ => Ok(()),
    }
}

fn check_range(v: &ScalarVariable) -> Result<(), Error> {
    if let Some(s) = v.start {
        if !s.is_finite() {
            return Err(var(v, format!("start must be finite, is {s}")));
        }
    }
    for (what, x) in [("min", v.min), ("max", v.max)] {
        if x.is_some_and(f64::is_nan) {
            return Err(var(v, format!("{what} is NaN")));
        }
    }
    if let (Some(lo), Some(hi)) = (v.min, v.max) {
        if lo > hi {
            return Err(var(v, format!("min {lo} is greater than max {hi}")));
        }
    }
    if let Some(s) = v.start {
        if v.min.is_some_and(|lo| s < lo) || v.max.is_some_and(|hi| s > hi) {
            return Err(var(v, format!("start {s} is outside [min, max]")));
        }
    }
    Ok(())
}

/// A Boolean carries only a start value, and that is false or true.
fn check_boolean(v: &ScalarVariable) -> Result<(), Error> {
    if v.variable_type != VariableType::Boolean {
        return Ok(());
    }
    for (what, given) in
        [("min", v.min.is_some()), ("max", v.max.is_some()), ("unit", v.unit.is_some()), ("declaredType", v.declared_type.is_some())]
    {
        if given {
            return Err(var(v, format!("a Boolean has no {what}")));
        }
    }
    match v.start {
        Some(s) if s != 0.0 && s != 1.0 => Err(var(v, format!("Boolean start {s} is neither 0 (false) nor 1 (true)"))),
        _ => Ok(()),
    }
}

/// Output dependencies at communication points may only name knowns: inputs
/// (and the independent variable; this crate exposes no states).
fn check_dependencies(md: &ModelDescription, v: &ScalarVariable) -> Result<(), Error> {
    let Some(deps) = &v.dependencies else {
        return Ok(());
    };
    if v.causality != C::Output {
        return Err(var(v, "dependencies are only written for outputs"));
    }
    let n = md.variables.len();
    for (k, &d) in deps.iter().enumerate() {
        if d == 0 || d > n {
            return Err(var(v, format!("dependency index {d} is out of range 1..={n}")));
        }
        let target = &md.variables[d - 1];
        if !matches!(target.causality, C::Input | C::Independent) {
            return Err(var(
                v,
                format!(
                    "dependency index {d} is \"{}\" (causality=\"{}\"); outputs may depend only on inputs",
                    target.name,
                    target.causality.as_str()
                ),
            ));
        }
        if k > 0 && deps[k - 1] >= d {
            return Err(var(v, "dependency indices must be strictly increasing"));
        }
    }
    Ok(())
}

fn is_c_identifier(s: &str) -> bool {
    let mut c = s.chars();
    matches!(c.next(), Some(ch) if ch == '_' || ch.is_ascii_alphabetic()) && c.all(|ch| ch == '_' || ch.is_ascii_alphanumeric())
}

/// `YYYY-MM-DDThh:mm:ss[.fff][Z|(+|-)hh:mm]`.
fn is_xs_date_time(s: &str) -> bool {
    let b = s.as_bytes();
    let digits = |r: std::ops::Range<usize>| b.get(r.clone()).is_some_and(|x| x.iter().all(u8::is_ascii_digit));
    let num = |r: std::ops::Range<usize>| s[r].parse::<u32>().unwrap_or(99);
    if b.len() < 19
        || !(digits(0..4) && b[4] == b'-' && digits(5..7) && b[7] == b'-' && digits(8..10) && b[10] == b'T')
        || !(digits(11..13) && b[13] == b':' && digits(14..16) && b[16] == b':' && digits(17..19))
    {
        return false;
    }
    if !(1..=12).contains(&num(5..7)) || !(1..=31).contains(&num(8..10)) || num(11..13) > 24 || num(14..16) > 59 || num(17..19) > 59 {
        return false;
    }
    let mut rest = &s[19..];
    if let Some(frac) = rest.strip_prefix('.') {
        let n = frac.bytes().take_while(u8::is_ascii_digit).count();
        if n == 0 {
            return false;
        }
        rest = &frac[n..];
    }
    match rest.as_bytes() {
        [] | [b'Z'] => true,
        [b'+' | b'-', h1, h2, b':', m1, m2] => [h1, h2, m1, m2].iter().all(|x| x.is_ascii_digit()),
        _ => false,
    }
}

/// The FMI 2.0 EBNF for variableNamingConvention="structured":
/// `name = identifier | "der(" identifier ["," unsignedInteger] ")"`,
/// `identifier = B-name [arrayIndices] {"." B-name [arrayIndices]}`.
pub(crate) fn is_structured_name(s: &str) -> bool {
    if let Some(inner) = s.strip_prefix("der(").and_then(|r| r.strip_suffix(')')) {
        let mut p = Parser { s: inner.as_bytes(), i: 0 };
        if !p.identifier() {
            return false;
        }
        if p.eat(b',') && !p.unsigned() {
            return false;
        }
        return p.i == p.s.len();
    }
    let mut p = Parser { s: s.as_bytes(), i: 0 };
    p.identifier() && p.i == p.s.len()
}

struct Parser<'a> {
    s: &'a [u8],
    i: usize,
}

impl Parser<'_> {
    fn peek(&self) -> Option<u8> {
        self.s.get(self.i).copied()
    }
    fn eat(&mut self, c: u8) -> bool {
        let hit = self.peek() == Some(c);
        self.i += usize::from(hit);
        hit
    }
    fn identifier(&mut self) -> bool {
        loop {
            if !self.b_name() {
                return false;
            }
            if self.peek() == Some(b'[') && !self.array_indices() {
                return false;
            }
            if !self.eat(b'.') {
                return true;
            }
        }
    }
    fn b_name(&mut self) -> bool {
        match self.peek() {
            Some(c) if c == b'_' || c.is_ascii_alphabetic() => {
                while self.peek().is_some_and(|c| c == b'_' || c.is_ascii_alphanumeric()) {
                    self.i += 1;
                }
                true
            }
            Some(b'\'') => self.q_name(),
            _ => false,
        }
    }
    fn q_name(&mut self) -> bool {
        self.i += 1; // opening quote
        let start = self.i;
        loop {
            match self.peek() {
                Some(b'\'') if self.i > start => {
                    self.i += 1;
                    return true;
                }
                Some(b'\\') => {
                    self.i += 1;
                    match self.peek() {
                        Some(b'\'' | b'"' | b'?' | b'\\' | b'a' | b'b' | b'f' | b'n' | b'r' | b't' | b'v') => self.i += 1,
                        _ => return false,
                    }
                }
                // Q-char: printable ASCII other than quote and backslash, or space.
                Some(c) if (b' '..=b'~').contains(&c) && c != b'\'' && c != b'"' && c != b'`' => self.i += 1,
                _ => return false,
            }
        }
    }
    fn unsigned(&mut self) -> bool {
        let start = self.i;
        while self.peek().is_some_and(|c| c.is_ascii_digit()) {
            self.i += 1;
        }
        self.i > start
    }
    fn array_indices(&mut self) -> bool {
        self.i += 1; // '['
        loop {
            if !self.unsigned() {
                return false;
            }
            if self.eat(b']') {
                return true;
            }
            if !self.eat(b',') {
                return false;
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    // The names fmpy's structured-name grammar accepts must be accepted here
    // and vice versa, or a file we write fails fmpy's variable-name check.
    #[test]
    fn structured_names() {
        for ok in [
            "knee.force.x",
            "anteromedial_midshaft.principal_max",
            "_a1.b[1].c[2,3]",
            "der(x)",
            "der(a.b[1],2)",
            "'quoted name'.x",
            "'a\\'b'",
            "time",
        ] {
            assert!(is_structured_name(ok), "{ok}");
        }
        for bad in ["", "1x", "a..b", "a.", ".a", "a b", "a[]", "a[1", "a[x]", "der(x", "''", "a-b", "knee.force.x "] {
            assert!(!is_structured_name(bad), "{bad}");
        }
    }

    // generationDateAndTime must satisfy xs:dateTime or the schema rejects the file.
    #[test]
    fn date_time_shapes() {
        for ok in ["2026-12-13T10:00:00Z", "2026-12-13T10:00:00", "2026-12-13T10:00:00.25+01:00"] {
            assert!(is_xs_date_time(ok), "{ok}");
        }
        for bad in ["2026-12-13 10:00:00Z", "2026-13-13T10:00:00Z", "2026-12-13T10:00Z", "2026-12-13T10:00:00.Z", "yesterday"] {
            assert!(!is_xs_date_time(bad), "{bad}");
        }
    }
}
