//! Writing then reading must give back the same description, and the text
//! written must have the shape FMI 2.0 importers expect.

mod common;

use common::{tibia, INPUTS};
use model_description::*;

// The project's importer reads what the exporter wrote; any field lost or
// changed on the way would silently change the FMU's interface.
#[test]
fn tibia_description_round_trips() {
    let md = tibia();
    let xml = md.to_xml().unwrap();
    let back = ModelDescription::from_xml(&xml).unwrap();
    assert_eq!(back, md);
    // Writing the read-back value again is byte-identical (nothing depends on hidden state).
    assert_eq!(back.to_xml().unwrap(), xml);
}

fn pos(xml: &str, needle: &str) -> usize {
    xml.find(needle).unwrap_or_else(|| panic!("{needle} not in XML:\n{xml}"))
}

// The schema is a sequence: elements out of order make the whole file invalid.
#[test]
fn elements_follow_schema_order() {
    let xml = tibia().to_xml().unwrap();
    let order = [
        "<fmiModelDescription",
        "<CoSimulation",
        "<UnitDefinitions>",
        "<TypeDefinitions>",
        "<LogCategories>",
        "<DefaultExperiment",
        "<ModelVariables>",
        "<ModelStructure>",
        "<Outputs>",
        "<InitialUnknowns>",
    ];
    for w in order.windows(2) {
        assert!(pos(&xml, w[0]) < pos(&xml, w[1]), "{} must come before {}", w[0], w[1]);
    }
    assert!(xml.starts_with("<?xml version=\"1.0\" encoding=\"UTF-8\"?>"));
    for attr in ["fmiVersion=\"2.0\"", "variableNamingConvention=\"structured\"", "numberOfEventIndicators=\"0\""] {
        pos(&xml, attr);
    }
}

// Units: zero exponents, factor 1 and offset 0 are schema defaults and are
// left out; the ustrain factor must be display = 1e6 * value.
#[test]
fn units_are_written_compactly() {
    let xml = tibia().to_xml().unwrap();
    pos(&xml, "<Unit name=\"N\">\n      <BaseUnit kg=\"1\" m=\"1\" s=\"-2\"/>");
    pos(&xml, "<Unit name=\"1\">\n      <BaseUnit/>\n      <DisplayUnit name=\"ustrain\" factor=\"1000000\"/>");
    pos(&xml, "<DefaultExperiment startTime=\"0\" stopTime=\"1\" tolerance=\"1e-6\" stepSize=\"0.001\"/>");
    pos(&xml, "<Real declaredType=\"Strain\"/>");
}

// ModelStructure is derived: every output in Outputs (in index order), with
// dependencies only where given; InitialUnknowns = outputs whose initial is
// (by default) calculated, never the parameter or the inputs.
#[test]
fn model_structure_is_derived_from_variables() {
    let md = tibia();
    let xml = md.to_xml().unwrap();
    let deps = (1..=INPUTS).map(|i| i.to_string()).collect::<Vec<_>>().join(" ");
    let outputs = &xml[pos(&xml, "<Outputs>")..pos(&xml, "</Outputs>")];
    for i in 13..=18 {
        assert!(outputs.contains(&format!("<Unknown index=\"{i}\" dependencies=\"{deps}\"/>")), "{outputs}");
    }
    for i in 19..=21 {
        assert!(outputs.contains(&format!("<Unknown index=\"{i}\"/>")), "{outputs}");
    }
    assert_eq!(outputs.matches("<Unknown").count(), 9);
    assert!(!xml.contains("dependenciesKind"));
    let initial = &xml[pos(&xml, "<InitialUnknowns>")..pos(&xml, "</InitialUnknowns>")];
    let expected: String = (13..=21).map(|i| format!("<Unknown index=\"{i}\"/>")).collect::<Vec<_>>().join("\n      ");
    assert!(initial.contains(&expected), "{initial}");
    assert_eq!(initial.matches("<Unknown").count(), 9);
}

// Edge cases of the derived structure: an empty dependency list means
// "depends on nothing" and must survive; an output with initial="exact" is
// known at initialization and is no initial unknown; a calculatedParameter is.
#[test]
fn initial_unknowns_follow_initial_and_causality() {
    let mut md = tibia();
    md.variables[18].dependencies = Some(vec![]);
    md.variables[19].initial = Some(Initial::Exact);
    md.variables[19].start = Some(0.0);
    md.variables[20].initial = Some(Initial::Approx);
    md.variables[20].start = Some(0.0);
    md.variables.push(ScalarVariable {
        initial: Some(Initial::Calculated),
        ..ScalarVariable::new("natural_frequency_1", 400, Causality::CalculatedParameter, Variability::Tunable)
    });
    let xml = md.to_xml().unwrap();
    assert!(xml.contains("<Unknown index=\"19\" dependencies=\"\"/>"), "{xml}");
    let initial = &xml[pos(&xml, "<InitialUnknowns>")..pos(&xml, "</InitialUnknowns>")];
    let listed: Vec<&str> = initial.split("index=\"").skip(1).map(|s| &s[..s.find('"').unwrap()]).collect();
    assert_eq!(listed, ["13", "14", "15", "16", "17", "18", "19", "21", "23"]);
    assert_eq!(ModelDescription::from_xml(&xml).unwrap(), md);
}

// Descriptions may hold quotes, <, & and newlines; they must be escaped so
// XML parsers (which turn raw newlines in attributes into spaces) give them back.
#[test]
fn awkward_text_is_escaped() {
    let md = tibia();
    let xml = md.to_xml().unwrap();
    pos(&xml, "Reduced flexible tibia &lt;Craig-Bampton&gt; &amp; modal&#10;second line");
    pos(&xml, "Modal damping ratio &quot;zeta&quot;");
    let back = ModelDescription::from_xml(&xml).unwrap();
    assert_eq!(back.description, md.description);
}

// Files from other tools lean on schema defaults (causality local, variability
// continuous, no BaseUnit, booleans as 1/0) and carry extra elements; the
// importer must read them.
#[test]
fn reads_defaults_and_ignores_unmodelled_parts() {
    let xml = r#"<?xml version="1.0" encoding="UTF-8"?>
<!-- written by hand -->
<fmiModelDescription fmiVersion="2.0" modelName="m" guid="{1}" xmlns:xsi="http://www.w3.org/2001/XMLSchema-instance">
  <ModelExchange modelIdentifier="m_me"/>
  <CoSimulation modelIdentifier="m" canHandleVariableCommunicationStepSize="1">
    <SourceFiles><File name="m.c"/></SourceFiles>
  </CoSimulation>
  <UnitDefinitions><Unit name="rad"><DisplayUnit name="deg" factor="57.29577951308232"/></Unit></UnitDefinitions>
  <DefaultExperiment stopTime="2" stepSize="0.5"/>
  <VendorAnnotations><Tool name="x"><anything/></Tool></VendorAnnotations>
  <ModelVariables>
    <ScalarVariable name="time" valueReference="0" causality="independent"><Real/></ScalarVariable>
    <ScalarVariable name="u" valueReference="1" causality="input"><Real start="1" nominal="2"/></ScalarVariable>
    <ScalarVariable name="x" valueReference="2"><Real unit="rad"/></ScalarVariable>
    <ScalarVariable name="y" valueReference="3" causality="output"><Real/></ScalarVariable>
  </ModelVariables>
  <ModelStructure>
    <Outputs><Unknown index="4" dependencies="1 2" dependenciesKind="dependent constant"/></Outputs>
    <InitialUnknowns><Unknown index="4"/></InitialUnknowns>
  </ModelStructure>
</fmiModelDescription>"#;
    let md = ModelDescription::from_xml(xml).unwrap();
    assert!(md.capabilities.can_handle_variable_communication_step_size);
    assert_eq!(md.model_identifier, "m");
    assert_eq!(md.units[0].base, BaseUnit::default());
    assert_eq!(md.units[0].display[0].factor, 57.29577951308232);
    let e = md.default_experiment.unwrap();
    assert_eq!((e.start_time, e.stop_time, e.tolerance, e.step_size), (0.0, 2.0, None, 0.5));
    let x = md.variable("x").unwrap();
    assert_eq!((x.causality, x.variability), (Causality::Local, Variability::Continuous));
    assert_eq!(md.variable("y").unwrap().dependencies, Some(vec![1, 2]));
    assert_eq!(md.variable_index("y"), Some(4));
    md.validate().unwrap();
}

// A Boolean is written as `<Boolean start="true|false"/>` and read back, also in the 1/0
// spelling other tools use; its start must be a boolean.
#[test]
fn booleans_round_trip() {
    let md = common::variations();
    let xml = md.to_xml().unwrap();
    pos(&xml, "<ScalarVariable name=\"start_in_equilibrium\" valueReference=\"909\" causality=\"parameter\" variability=\"fixed\">\n      <Boolean start=\"false\"/>");
    pos(&xml, "<Boolean start=\"true\"/>");
    let back = ModelDescription::from_xml(&xml).unwrap();
    let b = back.variable("switch").unwrap();
    assert_eq!((b.variable_type, b.value_reference, b.start), (VariableType::Boolean, 0, Some(1.0)));
    assert_eq!(back.variable("knee.force.x").unwrap().variable_type, VariableType::Real);
    let other = |start: &str| {
        format!(
            r#"<fmiModelDescription fmiVersion="2.0" modelName="m" guid="g"><CoSimulation modelIdentifier="m"/>
            <ModelVariables><ScalarVariable name="b" valueReference="1" causality="parameter" variability="fixed"><Boolean start="{start}"/></ScalarVariable></ModelVariables>
            <ModelStructure/></fmiModelDescription>"#
        )
    };
    assert_eq!(ModelDescription::from_xml(&other("1")).unwrap().variables[0].start, Some(1.0));
    assert_eq!(ModelDescription::from_xml(&other("0")).unwrap().variables[0].start, Some(0.0));
    let e = ModelDescription::from_xml(&other("yes")).unwrap_err().to_string();
    assert!(e.contains("\"b\": start=\"yes\" is not a boolean"), "{e}");
}

// What this crate cannot hold must be refused by name, not dropped.
#[test]
fn refuses_what_it_cannot_represent() {
    let wrap = |vars: &str, structure: &str| {
        format!(
            r#"<fmiModelDescription fmiVersion="2.0" modelName="m" guid="g"><CoSimulation modelIdentifier="m"/>
            <ModelVariables>{vars}</ModelVariables><ModelStructure>{structure}</ModelStructure></fmiModelDescription>"#
        )
    };
    let real = r#"<ScalarVariable name="a" valueReference="1"><Real/></ScalarVariable>"#;
    let cases = [
        (
            wrap(r#"<ScalarVariable name="count" valueReference="1" causality="output"><Integer/></ScalarVariable>"#, ""),
            "\"count\": type Integer",
        ),
        (wrap(real, r#"<Outputs><Unknown index="1"/></Outputs>"#), "\"a\", not an output"),
        (wrap(real, r#"<Outputs><Unknown index="2"/></Outputs>"#), "index 2 is out of range"),
        (
            wrap(r#"<ScalarVariable name="b" valueReference="1" causality="sideways"><Real/></ScalarVariable>"#, ""),
            "\"b\": causality=\"sideways\"",
        ),
        (wrap(r#"<ScalarVariable name="c" valueReference="x"><Real/></ScalarVariable>"#, ""), "\"c\": valueReference=\"x\""),
        (wrap(r#"<ScalarVariable name="d" valueReference="1"><Real start="one"/></ScalarVariable>"#, ""), "\"d\": start=\"one\""),
        (r#"<fmiModelDescription fmiVersion="3.0" modelName="m" guid="g"/>"#.to_string(), "fmiVersion=\"3.0\""),
        (
            r#"<fmiModelDescription fmiVersion="2.0" modelName="m" guid="g"><ModelExchange modelIdentifier="m"/></fmiModelDescription>"#
                .to_string(),
            "no <CoSimulation>",
        ),
        (r#"<fmiModelDescription fmiVersion="2.0"><CoSimulation></fmiModelDescription>"#.to_string(), "ill-formed document"),
    ];
    for (xml, expected) in cases {
        let e = ModelDescription::from_xml(&xml).unwrap_err().to_string();
        assert!(e.contains(expected), "expected {expected:?} in {e:?}");
    }
}
