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

use crate::cosim::leg_variables;
use crate::cosim::{variables, Role};
use crate::fmi::types::guid_from_hash;
use crate::leg::LegResource;
use crate::reduction::ReducedModel;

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
        "Pa" => ("Modulus", "Pressure"),
        "1/s" => ("Rate", "Frequency"),
        "N/m" => ("TranslationalStiffness", "TranslationalStiffness"),
        "N.m/rad" => ("RotationalStiffness", "RotationalStiffness"),
        "N.s/m" => ("TranslationalDamping", "TranslationalDamping"),
        "N.m.s/rad" => ("RotationalDamping", "RotationalDamping"),
        _ => ("Ratio", "Ratio"),
    }
}

/// The model description of a reduced model's FMU.
pub fn model_description(rm: &ReducedModel, unix_seconds: u64) -> ModelDescription {
    let description = format!(
        "Flexible tibia of subject {}: Craig-Bampton reduced Timoshenko beam ({} modal coordinates), driven by knee and ankle joint loads, reporting periosteal gauge strains, accelerations and port displacements",
        rm.subject_id,
        rm.n_modes()
    );
    describe(&variables(rm), format!("tibiafmu {}", rm.subject_id), guid_from_hash(&rm.content_hash), description, unix_seconds)
}

/// The model description of the viscoelastic leg's FMU.
pub fn leg_model_description(res: &LegResource, unix_seconds: u64) -> ModelDescription {
    let description = format!(
        "Viscoelastic lower leg of subject {} (seed 001: tibia, fibula, flesh, interosseous ligament, elastic end supports), {} reduced coordinates with relaxing-spring internal variables, driven by knee/ankle loads and a shaker force, reporting tibia gauge strains and accelerations",
        res.subject_id, res.size
    );
    describe(&leg_variables(res), format!("tibiafmu leg {}", res.subject_id), guid_from_hash(&res.content_hash), description, unix_seconds)
}

fn describe(vars: &[crate::cosim::Variable], model_name: String, guid: String, description: String, unix_seconds: u64) -> ModelDescription {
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
        unit("Pa", base(1, -1, -2, 0)),
        unit("1/s", base(0, 0, -1, 0)),
        unit("N/m", base(1, 0, -2, 0)),
        unit("N.m/rad", base(1, 2, -2, -1)),
        unit("N.s/m", base(1, 0, -1, 0)),
        unit("N.m.s/rad", base(1, 2, -1, -1)),
    ];
    let used: Vec<&str> = vars.iter().map(|v| v.unit).collect();
    let units: Vec<Unit> = units.into_iter().filter(|u| used.contains(&u.name.as_str())).collect();
    let mut types: Vec<RealType> = Vec::new();
    for u in ["N", "N.m", "ustrain", "m/s2", "m", "rad", "1", "Pa", "1/s", "N/m", "N.m/rad", "N.s/m", "N.m.s/rad"] {
        if !used.contains(&u) {
            continue;
        }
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
        model_name,
        model_identifier: MODEL_IDENTIFIER.into(),
        guid,
        description,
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
    let rows = variable_rows(md);
    let esc = html_escape;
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
    let md = model_description(rm, now());
    let doc = documentation(rm, &md);
    write_fmu(&md, library, &rm.to_json(), &doc, out)
}

/// Writes the `.fmu` of the viscoelastic leg, atomically.
pub fn package_leg(res: &LegResource, library: &Path, out: &Path) -> Result<ModelDescription, PackageError> {
    let md = leg_model_description(res, now());
    let doc = leg_documentation(res, &md);
    write_fmu(&md, library, &res.to_json(), &doc, out)
}

fn now() -> u64 {
    std::time::SystemTime::now().duration_since(std::time::UNIX_EPOCH).map(|d| d.as_secs()).unwrap_or(0)
}

fn html_escape(s: &str) -> String {
    s.replace('&', "&amp;").replace('<', "&lt;").replace('>', "&gt;")
}

fn variable_rows(md: &ModelDescription) -> String {
    let esc = html_escape;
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
    rows
}

fn leg_documentation(res: &LegResource, md: &ModelDescription) -> String {
    let esc = |s: &str| s.replace('&', "&amp;").replace('<', "&lt;").replace('>', "&gt;");
    format!(
        "<!DOCTYPE html>\n<html><head><meta charset=\"utf-8\"><title>{name}</title></head><body>\n<h1>{name}</h1>\n<p>{desc}.</p>\n\
<p>Seed 001's leg: bones are bending beams (x anterior, z right, y from the ankle toward the knee); loads act transversely on the tibia's end nodes, and the shaker pushes at the anteromedial midshaft along the outward radial direction. Strains are bending axial strains in microstrain. Mesh {mesh:?} (stations, tie-ins, layers), content hash <code>{hash}</code>.</p>\n\
<p>All parameters are tunable: a change rebuilds the state space (the relaxing-spring internal variables carry over) before the next step. Defaults are seed run 8.</p>\n\
<table border=\"1\"><tr><th>vr</th><th>name</th><th>causality</th><th>type</th><th>description</th></tr>\n{rows}</table>\n</body></html>\n",
        name = esc(&md.model_name),
        desc = esc(&md.description),
        mesh = res.mesh,
        hash = res.content_hash,
        rows = variable_rows(md),
    )
}

fn write_fmu(md: &ModelDescription, library: &Path, resource: &str, doc: &str, out: &Path) -> Result<ModelDescription, PackageError> {
    let io = |e: std::io::Error| PackageError::Io(format!("{}: {e}", out.display()));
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
            (&format!("resources/{RESOURCE_FILE}"), resource.as_bytes()),
            ("documentation/index.html", doc.as_bytes()),
        ] {
            let mode = if name.ends_with(".so") { 0o755 } else { 0o644 };
            zip.start_file(name, opts.unix_permissions(mode)).map_err(zerr)?;
            zip.write_all(bytes).map_err(io)?;
        }
        zip.finish().map_err(zerr)?;
    }
    tmp.persist(out).map_err(|e| io(e.error))?;
    Ok(md.clone())
}
