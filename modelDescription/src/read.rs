//! XML input: events into a small element tree, then the tree into the structs.

use quick_xml::events::Event;
use quick_xml::Reader;

use crate::{
    parse_f64, BaseUnit, Causality, CoSimulationCapabilities, DefaultExperiment, DisplayUnit, Error, Initial, LogCategory,
    ModelDescription, RealType, ScalarVariable, Unit, Variability, VariableType,
};

fn err(msg: impl Into<String>) -> Error {
    Error::Parse(msg.into())
}

struct Node {
    name: String,
    attrs: Vec<(String, String)>,
    children: Vec<Node>,
}

impl Node {
    fn get(&self, key: &str) -> Option<&str> {
        self.attrs.iter().find(|(k, _)| k == key).map(|(_, v)| v.as_str())
    }
    fn req(&self, key: &str, ctx: &str) -> Result<&str, Error> {
        self.get(key).ok_or_else(|| err(format!("{ctx}: missing attribute {key}")))
    }
    fn string(&self, key: &str) -> String {
        self.get(key).unwrap_or_default().to_string()
    }
    fn opt_string(&self, key: &str) -> Option<String> {
        self.get(key).map(str::to_string)
    }
    fn child(&self, name: &str) -> Option<&Node> {
        self.children.iter().find(|c| c.name == name)
    }
    fn kids<'a>(&'a self, name: &'a str) -> impl Iterator<Item = &'a Node> + 'a {
        self.children.iter().filter(move |c| c.name == name)
    }
    fn f64(&self, key: &str, ctx: &str) -> Result<Option<f64>, Error> {
        self.get(key).map(|s| parse_f64(s).ok_or_else(|| err(format!("{ctx}: {key}=\"{s}\" is not a number")))).transpose()
    }
    fn f64_or(&self, key: &str, default: f64, ctx: &str) -> Result<f64, Error> {
        Ok(self.f64(key, ctx)?.unwrap_or(default))
    }
    fn int<T: std::str::FromStr>(&self, key: &str, ctx: &str) -> Result<Option<T>, Error> {
        self.get(key).map(|s| s.trim().parse().map_err(|_| err(format!("{ctx}: {key}=\"{s}\" is not an integer")))).transpose()
    }
    fn flag(&self, key: &str, ctx: &str) -> Result<bool, Error> {
        match self.get(key).map(str::trim) {
            None | Some("false") | Some("0") => Ok(false),
            Some("true") | Some("1") => Ok(true),
            Some(s) => Err(err(format!("{ctx}: {key}=\"{s}\" is not a boolean"))),
        }
    }
}

fn parse_tree(xml: &str) -> Result<Node, Error> {
    let mut reader = Reader::from_str(xml);
    reader.config_mut().expand_empty_elements = true;
    let mut stack: Vec<Node> = Vec::new();
    loop {
        let pos = reader.buffer_position();
        let ev = reader.read_event().map_err(|e| err(format!("at byte {pos}: {e}")))?;
        match ev {
            Event::Start(e) => {
                let name = std::str::from_utf8(e.name().as_ref()).map_err(|e| err(e.to_string()))?.to_string();
                let mut attrs = Vec::new();
                for a in e.attributes() {
                    let a = a.map_err(|e| err(format!("<{name}> at byte {pos}: {e}")))?;
                    let key = std::str::from_utf8(a.key.as_ref()).map_err(|e| err(e.to_string()))?.to_string();
                    let value = a.unescape_value().map_err(|e| err(format!("<{name}> {key}: {e}")))?.into_owned();
                    attrs.push((key, value));
                }
                stack.push(Node { name, attrs, children: Vec::new() });
            }
            Event::End(_) => {
                let node = stack.pop().ok_or_else(|| err("unbalanced end tag"))?;
                match stack.last_mut() {
                    Some(parent) => parent.children.push(node),
                    None => return Ok(node),
                }
            }
            Event::Eof => return Err(err("no root element or unexpected end of file")),
            // Text, comments, declaration, processing instructions: nothing we keep.
            _ => {}
        }
    }
}

pub(crate) fn from_xml(xml: &str) -> Result<ModelDescription, Error> {
    let root = parse_tree(xml)?;
    if root.name != "fmiModelDescription" {
        return Err(err(format!("root element is <{}>, not <fmiModelDescription>", root.name)));
    }
    let ctx = "fmiModelDescription";
    let version = root.req("fmiVersion", ctx)?;
    if version != "2.0" {
        return Err(err(format!("fmiVersion=\"{version}\", only \"2.0\" is read")));
    }
    let cs = root.child("CoSimulation").ok_or_else(|| err("no <CoSimulation> element (not a Co-Simulation FMU)"))?;
    let c = "CoSimulation";
    let capabilities = CoSimulationCapabilities {
        needs_execution_tool: cs.flag("needsExecutionTool", c)?,
        can_handle_variable_communication_step_size: cs.flag("canHandleVariableCommunicationStepSize", c)?,
        can_interpolate_inputs: cs.flag("canInterpolateInputs", c)?,
        max_output_derivative_order: cs.int("maxOutputDerivativeOrder", c)?.unwrap_or(0),
        can_run_asynchronuously: cs.flag("canRunAsynchronuously", c)?,
        can_be_instantiated_only_once_per_process: cs.flag("canBeInstantiatedOnlyOncePerProcess", c)?,
        can_not_use_memory_management_functions: cs.flag("canNotUseMemoryManagementFunctions", c)?,
        can_get_and_set_fmu_state: cs.flag("canGetAndSetFMUstate", c)?,
        can_serialize_fmu_state: cs.flag("canSerializeFMUstate", c)?,
        provides_directional_derivative: cs.flag("providesDirectionalDerivative", c)?,
    };

    let mut units = Vec::new();
    for u in root.child("UnitDefinitions").into_iter().flat_map(|n| n.kids("Unit")) {
        let name = u.req("name", "Unit")?.to_string();
        let ctx = format!("Unit \"{name}\"");
        let base = match u.child("BaseUnit") {
            None => BaseUnit::default(),
            Some(b) => {
                let e = |k| b.int::<i32>(k, &ctx).map(Option::unwrap_or_default);
                BaseUnit {
                    kg: e("kg")?,
                    m: e("m")?,
                    s: e("s")?,
                    a: e("A")?,
                    k: e("K")?,
                    mol: e("mol")?,
                    cd: e("cd")?,
                    rad: e("rad")?,
                    factor: b.f64_or("factor", 1.0, &ctx)?,
                    offset: b.f64_or("offset", 0.0, &ctx)?,
                }
            }
        };
        let mut display = Vec::new();
        for d in u.kids("DisplayUnit") {
            display.push(DisplayUnit {
                name: d.req("name", &ctx)?.to_string(),
                factor: d.f64_or("factor", 1.0, &ctx)?,
                offset: d.f64_or("offset", 0.0, &ctx)?,
            });
        }
        units.push(Unit { name, base, display });
    }

    let mut types = Vec::new();
    for t in root.child("TypeDefinitions").into_iter().flat_map(|n| n.kids("SimpleType")) {
        let name = t.req("name", "SimpleType")?.to_string();
        let real = t.child("Real").ok_or_else(|| err(format!("SimpleType \"{name}\": only Real types are supported")))?;
        types.push(RealType {
            name,
            quantity: real.opt_string("quantity"),
            unit: real.opt_string("unit"),
            display_unit: real.opt_string("displayUnit"),
        });
    }

    let log_categories = root
        .child("LogCategories")
        .into_iter()
        .flat_map(|n| n.kids("Category"))
        .map(|c| Ok(LogCategory { name: c.req("name", "Category")?.to_string(), description: c.string("description") }))
        .collect::<Result<Vec<_>, Error>>()?;

    let default_experiment = match root.child("DefaultExperiment") {
        None => None,
        Some(e) => {
            let c = "DefaultExperiment";
            Some(DefaultExperiment {
                start_time: e.f64_or("startTime", 0.0, c)?,
                stop_time: e.f64("stopTime", c)?.ok_or_else(|| err("DefaultExperiment: stopTime not given"))?,
                tolerance: e.f64("tolerance", c)?,
                step_size: e.f64("stepSize", c)?.ok_or_else(|| err("DefaultExperiment: stepSize not given"))?,
            })
        }
    };

    let mv = root.child("ModelVariables").ok_or_else(|| err("no <ModelVariables>"))?;
    let mut variables = Vec::new();
    for (i, sv) in mv.kids("ScalarVariable").enumerate() {
        variables.push(read_variable(sv, i + 1)?);
    }

    if let Some(outputs) = root.child("ModelStructure").and_then(|m| m.child("Outputs")) {
        let mut seen = std::collections::HashSet::new();
        for u in outputs.kids("Unknown") {
            let index: usize = u.int("index", "Outputs/Unknown")?.ok_or_else(|| err("Outputs/Unknown: missing index"))?;
            let n = variables.len();
            let v = index
                .checked_sub(1)
                .and_then(|k| variables.get_mut(k))
                .ok_or_else(|| err(format!("Outputs/Unknown index {index} is out of range 1..={n}")))?;
            if v.causality != Causality::Output {
                return Err(err(format!("Outputs/Unknown index {index} is \"{}\", not an output", v.name)));
            }
            if !seen.insert(index) {
                return Err(err(format!("output \"{}\" is listed twice in Outputs", v.name)));
            }
            if let Some(list) = u.get("dependencies") {
                let deps = list
                    .split_whitespace()
                    .map(|s| s.parse::<usize>())
                    .collect::<Result<Vec<_>, _>>()
                    .map_err(|_| err(format!("output \"{}\": dependencies=\"{list}\" is not a list of indices", v.name)))?;
                v.dependencies = Some(deps);
            }
        }
    }

    Ok(ModelDescription {
        model_name: root.req("modelName", ctx)?.to_string(),
        model_identifier: cs.req("modelIdentifier", "CoSimulation")?.to_string(),
        guid: root.req("guid", ctx)?.to_string(),
        description: root.string("description"),
        author: root.string("author"),
        version: root.string("version"),
        generation_tool: root.string("generationTool"),
        generation_date_and_time: root.string("generationDateAndTime"),
        capabilities,
        units,
        types,
        log_categories,
        default_experiment,
        variables,
    })
}

fn read_variable(sv: &Node, index: usize) -> Result<ScalarVariable, Error> {
    let ctx = format!("ScalarVariable {index}");
    let name = sv.req("name", &ctx)?.to_string();
    let ctx = format!("variable \"{name}\"");
    let bad = |key: &str, value: &str| err(format!("{ctx}: {key}=\"{value}\" is not an FMI 2.0 value"));
    let causality = match sv.get("causality") {
        None => Causality::Local,
        Some(s) => Causality::parse(s).ok_or_else(|| bad("causality", s))?,
    };
    let variability = match sv.get("variability") {
        None => Variability::Continuous,
        Some(s) => Variability::parse(s).ok_or_else(|| bad("variability", s))?,
    };
    let initial = match sv.get("initial") {
        None => None,
        Some(s) => Some(Initial::parse(s).ok_or_else(|| bad("initial", s))?),
    };
    let value_reference = sv.int("valueReference", &ctx)?.ok_or_else(|| err(format!("{ctx}: missing valueReference")))?;
    if let Some(b) = sv.child("Boolean") {
        let start = match b.get("start").map(str::trim) {
            None => None,
            Some("true") | Some("1") => Some(1.0),
            Some("false") | Some("0") => Some(0.0),
            Some(s) => return Err(err(format!("{ctx}: start=\"{s}\" is not a boolean"))),
        };
        return Ok(ScalarVariable {
            variable_type: VariableType::Boolean,
            description: sv.string("description"),
            initial,
            start,
            ..ScalarVariable::new(&name, value_reference, causality, variability)
        });
    }
    let real = match sv.child("Real") {
        Some(r) => r,
        None => {
            let other = sv.children.first().map_or("none", |c| c.name.as_str());
            return Err(err(format!("{ctx}: type {other} is not supported (only Real and Boolean)")));
        }
    };
    Ok(ScalarVariable {
        value_reference,
        variable_type: VariableType::Real,
        description: sv.string("description"),
        causality,
        variability,
        initial,
        declared_type: real.opt_string("declaredType"),
        unit: real.opt_string("unit"),
        start: real.f64("start", &ctx)?,
        min: real.f64("min", &ctx)?,
        max: real.f64("max", &ctx)?,
        dependencies: None,
        name,
    })
}
