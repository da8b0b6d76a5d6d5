//! The tibia FMU's interface, shared by the tests: 12 load inputs, 9 outputs, 1 parameter.
#![allow(dead_code)]

use model_description::*;

pub const INPUTS: usize = 12;

pub fn unit(name: &str, kg: i32, m: i32, s: i32) -> Unit {
    Unit { name: name.into(), base: BaseUnit { kg, m, s, ..BaseUnit::default() }, display: vec![] }
}

/// Shaped like the project's FMU; also carries awkward text (quotes, <, &,
/// newline) so escaping is exercised.
pub fn tibia() -> ModelDescription {
    let mut variables = Vec::new();
    let mut vr = 0;
    for site in ["knee", "ankle"] {
        for (what, unit) in [("force", "N"), ("moment", "N.m")] {
            for axis in ["x", "y", "z"] {
                variables.push(ScalarVariable {
                    description: format!("{site} {what} on the tibia, {axis} component"),
                    unit: Some(unit.into()),
                    start: Some(0.0),
                    ..ScalarVariable::new(&format!("{site}.{what}.{axis}"), vr, Causality::Input, Variability::Continuous)
                });
                vr += 1;
            }
        }
    }
    let all_inputs: Vec<usize> = (1..=INPUTS).collect();
    for (k, s) in ["axial", "hoop", "shear", "principal_max", "principal_min", "shear_max"].iter().enumerate() {
        variables.push(ScalarVariable {
            declared_type: Some("Strain".into()),
            dependencies: Some(all_inputs.clone()),
            ..ScalarVariable::new(&format!("anteromedial_midshaft.{s}"), 100 + k as u32, Causality::Output, Variability::Continuous)
        });
    }
    for (k, axis) in ["x", "y", "z"].iter().enumerate() {
        variables.push(ScalarVariable {
            unit: Some("m/s2".into()),
            ..ScalarVariable::new(
                &format!("medial_malleolus.acceleration.{axis}"),
                200 + k as u32,
                Causality::Output,
                Variability::Continuous,
            )
        });
    }
    variables.push(ScalarVariable {
        description: "Modal damping ratio \"zeta\" (0 <= zeta < 1 & dimensionless)".into(),
        initial: Some(Initial::Exact),
        start: Some(0.02),
        min: Some(0.0),
        max: Some(1.0),
        ..ScalarVariable::new("damping_ratio", 300, Causality::Parameter, Variability::Tunable)
    });

    let mut dimensionless = unit("1", 0, 0, 0);
    dimensionless.display.push(DisplayUnit { name: "ustrain".into(), factor: 1e6, offset: 0.0 });

    ModelDescription {
        model_name: "tibia.subject01".into(),
        model_identifier: "tibia_subject01".into(),
        guid: "{8c4e810f-3df3-4a00-8276-176fa3c9f000}".into(),
        description: "Reduced flexible tibia <Craig-Bampton> & modal\nsecond line".into(),
        author: "tibiafmu".into(),
        version: "0.1.0".into(),
        generation_tool: "tibiafmu 0.1.0".into(),
        generation_date_and_time: "2026-12-13T10:00:00Z".into(),
        capabilities: CoSimulationCapabilities {
            can_handle_variable_communication_step_size: true,
            can_get_and_set_fmu_state: true,
            can_serialize_fmu_state: true,
            ..CoSimulationCapabilities::default()
        },
        units: vec![unit("N", 1, 1, -2), unit("N.m", 1, 2, -2), unit("m/s2", 0, 1, -2), dimensionless],
        types: vec![RealType {
            name: "Strain".into(),
            quantity: Some("Strain".into()),
            unit: Some("1".into()),
            display_unit: Some("ustrain".into()),
        }],
        log_categories: vec![
            LogCategory { name: "logStatusError".into(), description: "Errors".into() },
            LogCategory { name: "logAll".into(), description: String::new() },
        ],
        default_experiment: Some(DefaultExperiment { start_time: 0.0, stop_time: 1.0, tolerance: Some(1e-6), step_size: 1e-3 }),
        variables,
    }
}

/// The tibia plus legal combinations it does not use itself (independent
/// time, calculated parameters, constants, a discrete input, der(..) name,
/// infinite bounds, dependencies on time and on nothing, Booleans).
pub fn variations() -> ModelDescription {
    let mut md = tibia();
    let local = |name: &str, vr, variability| ScalarVariable::new(name, vr, Causality::Local, variability);
    md.variables.push(ScalarVariable::new("time", 900, Causality::Independent, Variability::Continuous));
    md.variables.push(ScalarVariable {
        initial: Some(Initial::Approx),
        start: Some(1.0),
        ..ScalarVariable::new("f1", 901, Causality::CalculatedParameter, Variability::Tunable)
    });
    md.variables.push(ScalarVariable::new("f2", 902, Causality::CalculatedParameter, Variability::Fixed));
    md.variables.push(ScalarVariable { start: Some(9.81), ..local("g", 903, Variability::Constant) });
    md.variables.push(ScalarVariable { start: Some(0.0), ..ScalarVariable::new("gear", 904, Causality::Input, Variability::Discrete) });
    md.variables.push(ScalarVariable { start: Some(1.0), ..ScalarVariable::new("c", 905, Causality::Output, Variability::Constant) });
    md.variables.push(local("aux", 906, Variability::Continuous));
    md.variables.push(ScalarVariable {
        min: Some(f64::NEG_INFINITY),
        max: Some(f64::INFINITY),
        ..local("der(aux)", 907, Variability::Continuous)
    });
    md.variables.push(ScalarVariable {
        start: Some(2.0),
        initial: Some(Initial::Exact),
        ..local("'q name'.x[1,2]", 908, Variability::Discrete)
    });
    let time = md.variables.len() - 8;
    md.variables[18].dependencies = Some(vec![1, time]);
    md.variables[19].dependencies = Some(vec![]);
    md.default_experiment.as_mut().unwrap().tolerance = None;
    md.generation_date_and_time.clear();
    // Booleans: a fixed parameter, and an input sharing value reference 0 with a Real
    // (value references are unique per type)
    md.variables.push(ScalarVariable {
        variable_type: VariableType::Boolean,
        start: Some(0.0),
        ..ScalarVariable::new("start_in_equilibrium", 909, Causality::Parameter, Variability::Fixed)
    });
    md.variables.push(ScalarVariable {
        variable_type: VariableType::Boolean,
        start: Some(1.0),
        ..ScalarVariable::new("switch", 0, Causality::Input, Variability::Discrete)
    });
    md
}
