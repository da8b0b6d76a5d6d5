//! Packaging a reduced model as an FMI 2.0 Co-Simulation FMU: `modelDescription.xml`
//! generated from the slave's variables, the shared library, the reduced model as resource,
//! and a documentation page, zipped atomically (temporary file + rename: a failure leaves no
//! partial `.fmu`).

use std::io::Write;
use std::path::{Path, PathBuf};

use model_description::{
    BaseUnit, Causality, CoSimulationCapabilities, DefaultExperiment, Initial, LogCategory, ModelDescription, RealType, ScalarVariable,
    Unit, Variability,
};

use crate::cosim::{variables, Role};
use crate::fmi2::guid_from_hash;
use crate::reduced_model::ReducedModel;

/// The FMU's model identifier (also the shared library's name inside `binaries/linux64/`).
pub const MODEL_IDENTIFIER: &str = "tibiafmu";
/// File name of the cdylib as cargo builds it.
pub const LIBRARY_FILE: &str = "libtibiafmu_fmu.so";
/// Name of the reduced model inside `resources/` (the FMU reads it at fmi2Instantiate).
pub const RESOURCE_FILE: &str = "reduced.json";

#[derive(Debug, thiserror::Error)]
pub enum PackageError {
    #[error("FMU shared library not found ({0}); build it with `cargo build --release --workspace`, or point TIBIAFMU_FMU_LIBRARY at libtibiafmu_fmu.so")]
    LibraryNotFound(String),
    #[error("{0}")]
    Io(String),
    #[error("modelDescription.xml: {0}")]
    ModelDescription(String),
}

fn base(kg: i32, m: i32, s: i32, rad: i32) -> BaseUnit {
    BaseUnit { kg, m, s, a: 0, k: 0, mol: 0, cd: 0, rad, factor: 1.0, offset: 0.0 }
}

fn unit(name: &str, b: BaseUnit) -> Unit {
    Unit { name: name.into(), base: b, display: vec![] }
}

/// Type name and quantity per unit.
fn real_type(u: &str) -> (&'static str, &'static str) {
    match u {
        "N" => ("Force", "Force"),
        "N.m" => ("Torque", "Torque"),
        "ustrain" => ("Strain", "Strain"),
        "m/s2" => ("Acceleration", "Acceleration"),
        "m" => ("Displacement", "Length"),
        "rad" => ("Rotation", "Angle"),
        _ => ("Ratio", "Ratio"),
    }
}

/// The model description of a reduced model's FMU.
pub fn model_description(rm: &ReducedModel, unix_seconds: u64) -> ModelDescription {
    let vars = variables(rm);
    let inputs: Vec<usize> = vars.iter().enumerate().filter(|(_, v)| v.role == Role::Input).map(|(i, _)| i + 1).collect();
    // microstrain: dimensionless, factor 1e-6 to the SI base
    let ustrain = unit("ustrain", BaseUnit { factor: 1e-6, ..base(0, 0, 0, 0) });
    let units = vec![
        unit("1", base(0, 0, 0, 0)),
        unit("N", base(1, 1, -2, 0)),
        unit("N.m", base(1, 2, -2, 0)),
        unit("m/s2", base(0, 1, -2, 0)),
        unit("m", base(0, 1, 0, 0)),
        unit("rad", base(0, 0, 0, 1)),
        ustrain,
    ];
    let mut types: Vec<RealType> = Vec::new();
    for u in ["N", "N.m", "ustrain", "m/s2", "m", "rad", "1"] {
        let (name, quantity) = real_type(u);
        types.push(RealType { name: name.into(), quantity: Some(quantity.into()), unit: Some(u.into()), display_unit: None });
    }
    let variables = vars
        .iter()
        .enumerate()
        .map(|(i, v)| {
            let (causality, variability, initial, start) = match v.role {
                Role::Input => (Causality::Input, Variability::Continuous, None, v.start),
                Role::Parameter => {
                    (Causality::Parameter, if v.tunable { Variability::Tunable } else { Variability::Fixed }, Some(Initial::Exact), v.start)
                }
                Role::Output => (Causality::Output, Variability::Continuous, Some(Initial::Calculated), None),
            };
            ScalarVariable {
                name: v.name.clone(),
                value_reference: i as u32,
                description: v.description.clone(),
                causality,
                variability,
                initial,
                declared_type: Some(real_type(v.unit).0.into()),
                unit: None,
                start,
                min: v.min,
                max: v.max,
                dependencies: (v.role == Role::Output).then(|| if v.feedthrough { inputs.clone() } else { vec![] }),
            }
        })
        .collect();
    ModelDescription {
        model_name: format!("tibiafmu {}", rm.subject_id),
        model_identifier: MODEL_IDENTIFIER.into(),
        guid: guid_from_hash(&rm.content_hash),
        description: format!(
            "Flexible tibia of subject {}: Craig-Bampton reduced Timoshenko beam ({} modal coordinates), driven by knee and ankle joint loads, reporting periosteal gauge strains, accelerations and port displacements",
            rm.subject_id,
            rm.n_modes()
        ),
        author: "tibiafmu".into(),
        version: env!("CARGO_PKG_VERSION").into(),
        generation_tool: format!("tibiafmu {}", env!("CARGO_PKG_VERSION")),
        generation_date_and_time: model_description::date_time_utc(unix_seconds),
        capabilities: CoSimulationCapabilities {
            needs_execution_tool: false,
            can_handle_variable_communication_step_size: true,
            can_interpolate_inputs: true,
            max_output_derivative_order: 1,
            can_run_asynchronuously: false,
            can_be_instantiated_only_once_per_process: false,
            can_not_use_memory_management_functions: true,
            can_get_and_set_fmu_state: true,
            can_serialize_fmu_state: true,
            provides_directional_derivative: true,
        },
        units,
        types,
        log_categories: ["logEvents", "logStatusWarning", "logStatusError", "logAll"]
            .iter()
            .map(|n| LogCategory { name: n.to_string(), description: format!("{n} messages") })
            .collect(),
        default_experiment: Some(DefaultExperiment { start_time: 0.0, stop_time: 1.0, tolerance: None, step_size: 1e-3 }),
        variables,
    }
}

/// Locates the FMU shared library: `TIBIAFMU_FMU_LIBRARY`, else beside the running
/// executable (`target/release/` after `cargo build --release --workspace`), else its parent
/// (test binaries live in `target/release/deps/`).
pub fn find_library() -> Result<PathBuf, PackageError> {
    if let Ok(p) = std::env::var("TIBIAFMU_FMU_LIBRARY") {
        let p = PathBuf::from(p);
        return if p.is_file() { Ok(p) } else { Err(PackageError::LibraryNotFound(format!("TIBIAFMU_FMU_LIBRARY={}", p.display()))) };
    }
    let exe = std::env::current_exe().map_err(|e| PackageError::Io(e.to_string()))?;
    let mut tried = Vec::new();
    for dir in exe.ancestors().skip(1).take(2) {
        let p = dir.join(LIBRARY_FILE);
        if p.is_file() {
            return Ok(p);
        }
        tried.push(p.display().to_string());
    }
    Err(PackageError::LibraryNotFound(format!("looked for {}", tried.join(", "))))
}

fn documentation(rm: &ReducedModel, md: &ModelDescription) -> String {
    let esc = |s: &str| s.replace('&', "&amp;").replace('<', "&lt;").replace('>', "&gt;");
    let mut rows = String::new();
    for v in &md.variables {
        rows.push_str(&format!(
            "<tr><td>{}</td><td>{}</td><td>{}</td><td>{}</td><td>{}</td></tr>\n",
            v.value_reference,
            esc(&v.name),
            format!("{:?}", v.causality).to_lowercase(),
            v.declared_type.as_deref().unwrap_or(""),
            esc(&v.description)
        ));
    }
    let mp = &rm.mass_properties;
    format!(
        "<!DOCTYPE html>\n<html><head><meta charset=\"utf-8\"><title>{name}</title></head><body>\n<h1>{name}</h1>\n<p>{desc}.</p>\n\
<p>Body frame: origin at the ankle joint centre, +Y along the long axis toward the knee, +X anterior, +Z right. Inputs are the loads <em>on the tibia</em> at the joint centres (N, N·m, body axes). The body floats: the rigid-body part of unbalanced loads accelerates the frame (reported in the accelerations), the deformation is computed in the floating frame (inertia relief). Strains in microstrain.</p>\n\
<p>Subject <code>{subject}</code>, content hash <code>{hash}</code>, {modes} modal coordinates (6 rigid-body), damping ratio {zeta}. Mass {m:.4} kg, centre of mass ({cx:.4}, {cy:.4}, {cz:.4}) m.</p>\n\
<p>Capabilities: variable communication step size, input interpolation (first-order hold, exact), output derivatives of order 1, FMU state get/set/serialise, directional derivatives (exact: the system is linear).</p>\n\
<table border=\"1\"><tr><th>vr</th><th>name</th><th>causality</th><th>type</th><th>description</th></tr>\n{rows}</table>\n</body></html>\n",
        name = esc(&md.model_name),
        desc = esc(&md.description),
        subject = esc(&rm.subject_id),
        hash = rm.content_hash,
        modes = rm.n_modes(),
        zeta = rm.settings.damping_ratio,
        m = mp.mass,
        cx = mp.center_of_mass[0],
        cy = mp.center_of_mass[1],
        cz = mp.center_of_mass[2],
    )
}

/// Writes the `.fmu` for a reduced model, atomically.
pub fn package(rm: &ReducedModel, library: &Path, out: &Path) -> Result<ModelDescription, PackageError> {
    let io = |e: std::io::Error| PackageError::Io(format!("{}: {e}", out.display()));
    let now = std::time::SystemTime::now().duration_since(std::time::UNIX_EPOCH).map(|d| d.as_secs()).unwrap_or(0);
    let md = model_description(rm, now);
    let xml = md.to_xml().map_err(|e| PackageError::ModelDescription(e.to_string()))?;
    let so = std::fs::read(library).map_err(|e| PackageError::Io(format!("{}: {e}", library.display())))?;
    let dir = out.parent().filter(|p| !p.as_os_str().is_empty()).unwrap_or(Path::new("."));
    let tmp = tempfile::NamedTempFile::new_in(dir).map_err(io)?;
    {
        let mut zip = zip::ZipWriter::new(tmp.as_file());
        let opts = zip::write::SimpleFileOptions::default().compression_method(zip::CompressionMethod::Deflated);
        let zerr = |e: zip::result::ZipError| PackageError::Io(format!("{}: {e}", out.display()));
        for (name, bytes) in [
            ("modelDescription.xml", xml.as_bytes()),
            (&format!("binaries/linux64/{MODEL_IDENTIFIER}.so") as &str, &so[..]),
            (&format!("resources/{RESOURCE_FILE}"), rm.to_json().as_bytes()),
            ("documentation/index.html", documentation(rm, &md).as_bytes()),
        ] {
            let mode = if name.ends_with(".so") { 0o755 } else { 0o644 };
            zip.start_file(name, opts.unix_permissions(mode)).map_err(zerr)?;
            zip.write_all(bytes).map_err(io)?;
        }
        zip.finish().map_err(zerr)?;
    }
    tmp.persist(out).map_err(|e| io(e.error))?;
    Ok(md)
}
