//! XML output in schema element order; ModelStructure is derived here.

use std::borrow::Cow;

use quick_xml::events::attributes::Attribute;
use quick_xml::events::{BytesDecl, BytesEnd, BytesStart, Event};
use quick_xml::name::QName;
use quick_xml::Writer;

use crate::{format_f64, Causality, Error, Initial, ModelDescription, ScalarVariable, VariableType};

/// Attribute-value escaping that also keeps tab/CR/LF, which an XML parser
/// would otherwise normalise to spaces.
fn escape_attr(s: &str) -> String {
    let mut out = String::with_capacity(s.len());
    for c in s.chars() {
        match c {
            '&' => out.push_str("&amp;"),
            '<' => out.push_str("&lt;"),
            '>' => out.push_str("&gt;"),
            '"' => out.push_str("&quot;"),
            '\t' => out.push_str("&#9;"),
            '\n' => out.push_str("&#10;"),
            '\r' => out.push_str("&#13;"),
            c => out.push(c),
        }
    }
    out
}

struct El(BytesStart<'static>);

impl El {
    fn new(name: &'static str) -> Self {
        El(BytesStart::new(name))
    }
    fn attr(mut self, key: &'static str, value: &str) -> Self {
        self.0.push_attribute(Attribute { key: QName(key.as_bytes()), value: Cow::Owned(escape_attr(value).into_bytes()) });
        self
    }
    /// Omitted when empty: the struct uses "" for "not given".
    fn text(self, key: &'static str, value: &str) -> Self {
        if value.is_empty() {
            self
        } else {
            self.attr(key, value)
        }
    }
    fn opt(self, key: &'static str, value: Option<&str>) -> Self {
        match value {
            Some(v) => self.attr(key, v),
            None => self,
        }
    }
    fn num(self, key: &'static str, value: f64) -> Self {
        self.attr(key, &format_f64(value))
    }
    fn opt_num(self, key: &'static str, value: Option<f64>) -> Self {
        match value {
            Some(v) => self.num(key, v),
            None => self,
        }
    }
    /// Written only when different from the schema default.
    fn num_unless(self, key: &'static str, value: f64, default: f64) -> Self {
        if value == default {
            self
        } else {
            self.num(key, value)
        }
    }
    fn int_unless_zero(self, key: &'static str, value: i32) -> Self {
        if value == 0 {
            self
        } else {
            self.attr(key, &value.to_string())
        }
    }
    fn flag(self, key: &'static str, value: bool) -> Self {
        self.attr(key, if value { "true" } else { "false" })
    }
}

struct Out(Writer<Vec<u8>>);

impl Out {
    fn ev(&mut self, e: Event<'_>) -> Result<(), Error> {
        self.0.write_event(e).map_err(|e| Error::Parse(format!("writing XML: {e}")))
    }
    fn start(&mut self, el: El) -> Result<(), Error> {
        self.ev(Event::Start(el.0))
    }
    fn empty(&mut self, el: El) -> Result<(), Error> {
        self.ev(Event::Empty(el.0))
    }
    fn end(&mut self, name: &'static str) -> Result<(), Error> {
        self.ev(Event::End(BytesEnd::new(name)))
    }
}

/// Whether the variable must be listed in `<InitialUnknowns>` (FMI 2.0:
/// outputs with initial approx/calculated, all calculated parameters; we
/// expose no states or derivatives).
pub(crate) fn is_initial_unknown(v: &ScalarVariable) -> bool {
    match v.causality {
        Causality::Output => matches!(v.effective_initial(), Some(Initial::Approx | Initial::Calculated)),
        Causality::CalculatedParameter => true,
        _ => false,
    }
}

fn index_list(deps: &[usize]) -> String {
    deps.iter().map(usize::to_string).collect::<Vec<_>>().join(" ")
}

pub(crate) fn to_xml(md: &ModelDescription) -> Result<String, Error> {
    let mut w = Out(Writer::new_with_indent(Vec::new(), b' ', 2));
    w.ev(Event::Decl(BytesDecl::new("1.0", Some("UTF-8"), None)))?;

    w.start(
        El::new("fmiModelDescription")
            .attr("fmiVersion", "2.0")
            .attr("modelName", &md.model_name)
            .attr("guid", &md.guid)
            .text("description", &md.description)
            .text("author", &md.author)
            .text("version", &md.version)
            .text("generationTool", &md.generation_tool)
            .text("generationDateAndTime", &md.generation_date_and_time)
            .attr("variableNamingConvention", "structured")
            .attr("numberOfEventIndicators", "0"),
    )?;

    let c = &md.capabilities;
    w.empty(
        El::new("CoSimulation")
            .attr("modelIdentifier", &md.model_identifier)
            .flag("needsExecutionTool", c.needs_execution_tool)
            .flag("canHandleVariableCommunicationStepSize", c.can_handle_variable_communication_step_size)
            .flag("canInterpolateInputs", c.can_interpolate_inputs)
            .attr("maxOutputDerivativeOrder", &c.max_output_derivative_order.to_string())
            .flag("canRunAsynchronuously", c.can_run_asynchronuously)
            .flag("canBeInstantiatedOnlyOncePerProcess", c.can_be_instantiated_only_once_per_process)
            .flag("canNotUseMemoryManagementFunctions", c.can_not_use_memory_management_functions)
            .flag("canGetAndSetFMUstate", c.can_get_and_set_fmu_state)
            .flag("canSerializeFMUstate", c.can_serialize_fmu_state)
            .flag("providesDirectionalDerivative", c.provides_directional_derivative),
    )?;

    // The schema wants at least one child in each list element, so empty lists are omitted.
    if !md.units.is_empty() {
        w.start(El::new("UnitDefinitions"))?;
        for u in &md.units {
            w.start(El::new("Unit").attr("name", &u.name))?;
            let b = &u.base;
            w.empty(
                El::new("BaseUnit")
                    .int_unless_zero("kg", b.kg)
                    .int_unless_zero("m", b.m)
                    .int_unless_zero("s", b.s)
                    .int_unless_zero("A", b.a)
                    .int_unless_zero("K", b.k)
                    .int_unless_zero("mol", b.mol)
                    .int_unless_zero("cd", b.cd)
                    .int_unless_zero("rad", b.rad)
                    .num_unless("factor", b.factor, 1.0)
                    .num_unless("offset", b.offset, 0.0),
            )?;
            for d in &u.display {
                w.empty(
                    El::new("DisplayUnit").attr("name", &d.name).num_unless("factor", d.factor, 1.0).num_unless("offset", d.offset, 0.0),
                )?;
            }
            w.end("Unit")?;
        }
        w.end("UnitDefinitions")?;
    }

    if !md.types.is_empty() {
        w.start(El::new("TypeDefinitions"))?;
        for t in &md.types {
            w.start(El::new("SimpleType").attr("name", &t.name))?;
            w.empty(
                El::new("Real")
                    .opt("quantity", t.quantity.as_deref())
                    .opt("unit", t.unit.as_deref())
                    .opt("displayUnit", t.display_unit.as_deref()),
            )?;
            w.end("SimpleType")?;
        }
        w.end("TypeDefinitions")?;
    }

    if !md.log_categories.is_empty() {
        w.start(El::new("LogCategories"))?;
        for c in &md.log_categories {
            w.empty(El::new("Category").attr("name", &c.name).text("description", &c.description))?;
        }
        w.end("LogCategories")?;
    }

    if let Some(e) = &md.default_experiment {
        w.empty(
            El::new("DefaultExperiment")
                .num("startTime", e.start_time)
                .num("stopTime", e.stop_time)
                .opt_num("tolerance", e.tolerance)
                .num("stepSize", e.step_size),
        )?;
    }

    w.start(El::new("ModelVariables"))?;
    for (i, v) in md.variables.iter().enumerate() {
        w.ev(Event::Comment(quick_xml::events::BytesText::new(&format!(" index {} ", i + 1))))?;
        w.start(
            El::new("ScalarVariable")
                .attr("name", &v.name)
                .attr("valueReference", &v.value_reference.to_string())
                .text("description", &v.description)
                .attr("causality", v.causality.as_str())
                .attr("variability", v.variability.as_str())
                .opt("initial", v.initial.map(Initial::as_str)),
        )?;
        match v.variable_type {
            VariableType::Real => w.empty(
                El::new("Real")
                    .opt("declaredType", v.declared_type.as_deref())
                    .opt("unit", v.unit.as_deref())
                    .opt_num("min", v.min)
                    .opt_num("max", v.max)
                    .opt_num("start", v.start),
            )?,
            VariableType::Boolean => {
                let start = v.start.map(|s| if s != 0.0 { "true" } else { "false" });
                w.empty(El::new("Boolean").opt("start", start))?
            }
        }
        w.end("ScalarVariable")?;
    }
    w.end("ModelVariables")?;

    w.start(El::new("ModelStructure"))?;
    let outputs: Vec<(usize, &ScalarVariable)> =
        md.variables.iter().enumerate().filter(|(_, v)| v.causality == Causality::Output).collect();
    if !outputs.is_empty() {
        w.start(El::new("Outputs"))?;
        for (i, v) in &outputs {
            let deps = v.dependencies.as_deref().map(index_list);
            w.empty(El::new("Unknown").attr("index", &(i + 1).to_string()).opt("dependencies", deps.as_deref()))?;
        }
        w.end("Outputs")?;
    }
    // Dependencies omitted = "depends on all knowns"; at initialization the
    // knowns include parameters, which the output lists above do not cover.
    let initial: Vec<usize> = md.variables.iter().enumerate().filter(|(_, v)| is_initial_unknown(v)).map(|(i, _)| i + 1).collect();
    if !initial.is_empty() {
        w.start(El::new("InitialUnknowns"))?;
        for i in initial {
            w.empty(El::new("Unknown").attr("index", &i.to_string()))?;
        }
        w.end("InitialUnknowns")?;
    }
    w.end("ModelStructure")?;
    w.end("fmiModelDescription")?;

    let mut s = String::from_utf8(w.0.into_inner()).map_err(|e| Error::Parse(format!("writing XML: {e}")))?;
    s.push('\n');
    Ok(s)
}
