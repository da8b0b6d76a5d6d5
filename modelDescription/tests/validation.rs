//! One failing example per rule `validate` enforces (and `to_xml` runs first),
//! each checking that the message names the variable or field to fix.

mod common;

use common::tibia;
use model_description::*;

type Case = (&'static str, fn(&mut ModelDescription), &'static [&'static str]);

fn v<'a>(md: &'a mut ModelDescription, name: &str) -> &'a mut ScalarVariable {
    md.variables.iter_mut().find(|v| v.name == name).unwrap()
}

fn local(name: &str, vr: u32, variability: Variability) -> ScalarVariable {
    ScalarVariable::new(name, vr, Causality::Local, variability)
}

/// A Boolean parameter sharing value reference 0 with the Real `knee.force.x` (legal: value
/// references are unique per type).
fn boolean_parameter() -> ScalarVariable {
    ScalarVariable {
        variable_type: VariableType::Boolean,
        start: Some(1.0),
        ..ScalarVariable::new("flag", 0, Causality::Parameter, Variability::Fixed)
    }
}

const CASES: &[Case] = &[
    // Identity of variables (value references: unique per type).
    (
        "duplicate name",
        |md| v(md, "knee.force.y").name = "knee.force.x".into(),
        &["\"knee.force.x\"", "name used twice (variables 1 and 2)"],
    ),
    (
        "duplicate value reference",
        |md| v(md, "anteromedial_midshaft.hoop").value_reference = 0,
        &["variable \"anteromedial_midshaft.hoop\": valueReference 0 is already used by \"knee.force.x\""],
    ),
    ("structured name", |md| v(md, "damping_ratio").name = "damping ratio".into(), &["\"damping ratio\"", "structured"]),
    ("name with bad index", |md| v(md, "damping_ratio").name = "damping[x]".into(), &["\"damping[x]\"", "structured"]),
    // Inputs.
    (
        "input tunable",
        |md| v(md, "knee.force.z").variability = Variability::Tunable,
        &["\"knee.force.z\"", "causality=\"input\" with variability=\"tunable\"", "discrete or continuous"],
    ),
    ("input without start", |md| v(md, "ankle.moment.x").start = None, &["\"ankle.moment.x\"", "start is required (causality=\"input\")"]),
    (
        "input with initial",
        |md| v(md, "knee.moment.y").initial = Some(Initial::Exact),
        &["\"knee.moment.y\"", "initial must not be given for causality=\"input\""],
    ),
    // Outputs.
    (
        "output with start, default initial",
        |md| v(md, "anteromedial_midshaft.hoop").start = Some(0.0),
        &["\"anteromedial_midshaft.hoop\"", "start must not be given (initial=\"calculated\", the default)"],
    ),
    (
        "output calculated with start",
        |md| {
            let x = v(md, "anteromedial_midshaft.shear");
            x.initial = Some(Initial::Calculated);
            x.start = Some(0.0);
        },
        &["\"anteromedial_midshaft.shear\"", "start must not be given (initial=\"calculated\")"],
    ),
    (
        "output exact without start",
        |md| v(md, "medial_malleolus.acceleration.y").initial = Some(Initial::Exact),
        &["\"medial_malleolus.acceleration.y\"", "start is required (initial=\"exact\")"],
    ),
    (
        "output approx without start",
        |md| v(md, "medial_malleolus.acceleration.z").initial = Some(Initial::Approx),
        &["\"medial_malleolus.acceleration.z\"", "start is required (initial=\"approx\")"],
    ),
    (
        "output fixed",
        |md| v(md, "anteromedial_midshaft.axial").variability = Variability::Fixed,
        &["\"anteromedial_midshaft.axial\"", "causality=\"output\" with variability=\"fixed\""],
    ),
    (
        "output constant approx",
        |md| {
            let x = v(md, "anteromedial_midshaft.axial");
            x.variability = Variability::Constant;
            x.initial = Some(Initial::Approx);
            x.start = Some(0.0);
        },
        &["\"anteromedial_midshaft.axial\"", "initial=\"approx\" is not allowed", "(allowed: exact)"],
    ),
    // Parameters.
    (
        "parameter continuous",
        |md| v(md, "damping_ratio").variability = Variability::Continuous,
        &["\"damping_ratio\"", "causality=\"parameter\" with variability=\"continuous\"", "fixed or tunable"],
    ),
    (
        "parameter constant",
        |md| v(md, "damping_ratio").variability = Variability::Constant,
        &["\"damping_ratio\"", "variability=\"constant\""],
    ),
    (
        "parameter calculated",
        |md| {
            let x = v(md, "damping_ratio");
            x.initial = Some(Initial::Calculated);
            x.start = None;
        },
        &["\"damping_ratio\"", "initial=\"calculated\" is not allowed", "(allowed: exact)"],
    ),
    ("parameter without start", |md| v(md, "damping_ratio").start = None, &["\"damping_ratio\"", "start is required (initial=\"exact\")"]),
    (
        "parameter without start, default initial",
        |md| {
            let x = v(md, "damping_ratio");
            x.initial = None;
            x.start = None;
        },
        &["\"damping_ratio\"", "start is required (initial=\"exact\")"],
    ),
    // Calculated parameters.
    (
        "calculatedParameter exact",
        |md| {
            md.variables.push(ScalarVariable {
                initial: Some(Initial::Exact),
                start: Some(1.0),
                ..ScalarVariable::new("eigenfrequency_1", 900, Causality::CalculatedParameter, Variability::Fixed)
            })
        },
        &["\"eigenfrequency_1\"", "initial=\"exact\" is not allowed", "(allowed: calculated, approx)"],
    ),
    (
        "calculatedParameter continuous",
        |md| md.variables.push(ScalarVariable::new("eigenfrequency_1", 900, Causality::CalculatedParameter, Variability::Continuous)),
        &["\"eigenfrequency_1\"", "variability=\"continuous\"", "fixed or tunable"],
    ),
    (
        "calculatedParameter approx without start",
        |md| {
            md.variables.push(ScalarVariable {
                initial: Some(Initial::Approx),
                ..ScalarVariable::new("eigenfrequency_1", 900, Causality::CalculatedParameter, Variability::Fixed)
            })
        },
        &["\"eigenfrequency_1\"", "start is required (initial=\"approx\")"],
    ),
    // Locals and the independent variable.
    (
        "local constant without start",
        |md| md.variables.push(local("g", 900, Variability::Constant)),
        &["\"g\"", "start is required (initial=\"exact\")"],
    ),
    (
        "local tunable exact",
        |md| md.variables.push(ScalarVariable { initial: Some(Initial::Exact), start: Some(1.0), ..local("k", 900, Variability::Tunable) }),
        &["\"k\"", "initial=\"exact\" is not allowed"],
    ),
    (
        "independent discrete",
        |md| md.variables.push(ScalarVariable::new("time", 900, Causality::Independent, Variability::Discrete)),
        &["\"time\"", "needs continuous"],
    ),
    (
        "independent with start",
        |md| {
            md.variables.push(ScalarVariable {
                start: Some(0.0),
                ..ScalarVariable::new("time", 900, Causality::Independent, Variability::Continuous)
            })
        },
        &["\"time\"", "start must not be given (causality=\"independent\")"],
    ),
    (
        "independent with initial",
        |md| {
            md.variables.push(ScalarVariable {
                initial: Some(Initial::Exact),
                ..ScalarVariable::new("time", 900, Causality::Independent, Variability::Continuous)
            })
        },
        &["\"time\"", "initial must not be given"],
    ),
    (
        "two independents",
        |md| {
            md.variables.push(ScalarVariable::new("time", 900, Causality::Independent, Variability::Continuous));
            md.variables.push(ScalarVariable::new("time2", 901, Causality::Independent, Variability::Continuous));
        },
        &["\"time2\"", "second independent variable (first is \"time\")"],
    ),
    // Ranges.
    ("min above max", |md| v(md, "damping_ratio").min = Some(2.0), &["\"damping_ratio\"", "min 2 is greater than max 1"]),
    ("start outside range", |md| v(md, "damping_ratio").start = Some(1.5), &["\"damping_ratio\"", "start 1.5 is outside [min, max]"]),
    ("start not finite", |md| v(md, "knee.force.x").start = Some(f64::NAN), &["\"knee.force.x\"", "start must be finite"]),
    ("max NaN", |md| v(md, "knee.force.x").max = Some(f64::NAN), &["\"knee.force.x\"", "max is NaN"]),
    // Booleans: a start of false or true, nothing else.
    (
        "Boolean start neither false nor true",
        |md| md.variables.push(ScalarVariable { variable_type: VariableType::Boolean, start: Some(0.5), ..boolean_parameter() }),
        &["\"flag\"", "Boolean start 0.5 is neither 0 (false) nor 1 (true)"],
    ),
    (
        "Boolean with max",
        |md| md.variables.push(ScalarVariable { max: Some(1.0), ..boolean_parameter() }),
        &["\"flag\"", "a Boolean has no max"],
    ),
    (
        "Boolean with a declared type",
        |md| md.variables.push(ScalarVariable { declared_type: Some("Strain".into()), ..boolean_parameter() }),
        &["\"flag\"", "a Boolean has no declaredType"],
    ),
    (
        "duplicate Boolean value reference",
        |md| {
            md.variables.push(boolean_parameter());
            md.variables.push(ScalarVariable { name: "flag2".into(), ..boolean_parameter() });
        },
        &["variable \"flag2\": valueReference 0 is already used by \"flag\""],
    ),
    // References to units and types.
    (
        "unknown unit",
        |md| v(md, "medial_malleolus.acceleration.x").unit = Some("m/s^2".into()),
        &["\"medial_malleolus.acceleration.x\"", "unit \"m/s^2\" is not in UnitDefinitions"],
    ),
    (
        "unknown declaredType",
        |md| v(md, "anteromedial_midshaft.principal_max").declared_type = Some("Stress".into()),
        &["\"anteromedial_midshaft.principal_max\"", "declaredType \"Stress\" is not in TypeDefinitions"],
    ),
    // Dependencies.
    (
        "dependencies on an input variable",
        |md| v(md, "knee.force.x").dependencies = Some(vec![2]),
        &["\"knee.force.x\"", "dependencies are only written for outputs"],
    ),
    (
        "dependency index 0",
        |md| v(md, "anteromedial_midshaft.principal_min").dependencies = Some(vec![0]),
        &["\"anteromedial_midshaft.principal_min\"", "dependency index 0 is out of range 1..=22"],
    ),
    (
        "dependency index too large",
        |md| v(md, "anteromedial_midshaft.principal_min").dependencies = Some(vec![1, 23]),
        &["\"anteromedial_midshaft.principal_min\"", "dependency index 23 is out of range"],
    ),
    (
        "dependency on an output",
        |md| v(md, "anteromedial_midshaft.shear_max").dependencies = Some(vec![1, 13]),
        &["\"anteromedial_midshaft.shear_max\"", "dependency index 13 is \"anteromedial_midshaft.axial\" (causality=\"output\")"],
    ),
    (
        "dependency on the parameter",
        |md| v(md, "anteromedial_midshaft.shear_max").dependencies = Some(vec![22]),
        &["\"anteromedial_midshaft.shear_max\"", "\"damping_ratio\" (causality=\"parameter\")"],
    ),
    (
        "dependencies unsorted",
        |md| v(md, "medial_malleolus.acceleration.x").dependencies = Some(vec![2, 1]),
        &["\"medial_malleolus.acceleration.x\"", "strictly increasing"],
    ),
    (
        "dependencies repeated",
        |md| v(md, "medial_malleolus.acceleration.x").dependencies = Some(vec![1, 1]),
        &["\"medial_malleolus.acceleration.x\"", "strictly increasing"],
    ),
    // Model-level fields.
    ("no variables", |md| md.variables.clear(), &["ModelVariables", "at least one"]),
    ("model name empty", |md| md.model_name.clear(), &["modelName", "must not be empty"]),
    (
        "model identifier",
        |md| md.model_identifier = "tibia-subject01".into(),
        &["modelIdentifier", "\"tibia-subject01\" is not a C identifier"],
    ),
    ("guid empty", |md| md.guid.clear(), &["guid", "must not be empty"]),
    ("guid with newline", |md| md.guid.push('\n'), &["guid", "contains character '\\n'"]),
    ("description control char", |md| md.description.push('\u{1}'), &["description", "contains character"]),
    (
        "variable description control char",
        |md| v(md, "damping_ratio").description.push('\u{0}'),
        &["variable \"damping_ratio\" description", "contains character"],
    ),
    ("date", |md| md.generation_date_and_time = "13.12.2026".into(), &["generationDateAndTime", "\"13.12.2026\" is not an xs:dateTime"]),
    (
        "serialize without get/set",
        |md| md.capabilities.can_get_and_set_fmu_state = false,
        &["CoSimulation", "canSerializeFMUstate needs canGetAndSetFMUstate"],
    ),
    (
        "duplicate log category",
        |md| md.log_categories[1].name = "logStatusError".into(),
        &["LogCategories/Category \"logStatusError\"", "defined twice"],
    ),
    (
        "stop before start",
        |md| md.default_experiment.as_mut().unwrap().stop_time = 0.0,
        &["DefaultExperiment stopTime", "greater than startTime"],
    ),
    ("step size zero", |md| md.default_experiment.as_mut().unwrap().step_size = 0.0, &["DefaultExperiment stepSize", "positive"]),
    (
        "tolerance negative",
        |md| md.default_experiment.as_mut().unwrap().tolerance = Some(-1.0),
        &["DefaultExperiment tolerance", "positive"],
    ),
    (
        "start time infinite",
        |md| md.default_experiment.as_mut().unwrap().start_time = f64::NEG_INFINITY,
        &["DefaultExperiment startTime", "finite"],
    ),
    // Units and types.
    ("duplicate unit", |md| md.units[1].name = "N".into(), &["Unit \"N\"", "defined twice"]),
    ("unit factor zero", |md| md.units[0].base.factor = 0.0, &["Unit \"N\" BaseUnit factor", "must not be zero"]),
    (
        "display unit factor zero",
        |md| md.units[3].display[0].factor = 0.0,
        &["Unit \"1\" DisplayUnit \"ustrain\" factor", "must not be zero"],
    ),
    (
        "duplicate display unit",
        |md| {
            let d = md.units[3].display[0].clone();
            md.units[3].display.push(d);
        },
        &["Unit \"1\" DisplayUnit \"ustrain\"", "defined twice"],
    ),
    ("unit name empty", |md| md.units[2].name.clear(), &["UnitDefinitions/Unit name", "must not be empty"]),
    (
        "duplicate type",
        |md| {
            let t = md.types[0].clone();
            md.types.push(t);
        },
        &["SimpleType \"Strain\"", "defined twice"],
    ),
    (
        "type with unknown unit",
        |md| md.types[0].unit = Some("mm/mm".into()),
        &["SimpleType \"Strain\"", "unit \"mm/mm\" is not in UnitDefinitions"],
    ),
    (
        "type display unit not of its unit",
        |md| md.types[0].display_unit = Some("percent".into()),
        &["SimpleType \"Strain\"", "displayUnit \"percent\" is not a DisplayUnit of unit \"1\""],
    ),
    (
        "type display unit without unit",
        |md| md.types[0].unit = None,
        &["SimpleType \"Strain\"", "displayUnit \"ustrain\" given without a unit"],
    ),
];

// The base description must itself be valid, or every case below would pass vacuously.
#[test]
fn tibia_is_valid() {
    tibia().validate().unwrap();
}

// Every rule: the broken description is refused by validate() and by
// to_xml(), and the message says which variable or field to fix.
#[test]
fn each_rule_has_a_failing_example_naming_the_culprit() {
    for (label, mutate, expected) in CASES {
        let mut md = tibia();
        mutate(&mut md);
        let err = md.validate().expect_err(label).to_string();
        for e in *expected {
            assert!(err.contains(e), "{label}: expected {e:?} in {err:?}");
        }
        assert_eq!(md.to_xml().unwrap_err().to_string(), err, "{label}: to_xml must validate first");
    }
}

// Valid variations the rules must not refuse: legal combinations that are
// not in the tibia description itself.
#[test]
fn legal_variations_pass() {
    let md = common::variations();
    md.validate().unwrap();
    let back = ModelDescription::from_xml(&md.to_xml().unwrap()).unwrap();
    assert_eq!(back, md);
}
