//! Packaging a model as an FMI 2.0 Co-Simulation FMU: `modelDescription.xml` generated from
//! the slave's variables and identity ([`About`]), the shared library of each platform under
//! the model's identifier (`binaries/linux64/<modelIdentifier>.so`, and `win64/….dll`,
//! `darwin64/….dylib` when given: one library serves every model; each checked by its file
//! type, [`check_library`]), the resource file, and a documentation page, zipped atomically
//! (temporary file + rename: a failure leaves no partial `.fmu`). The `.fmu` gets the mode a
//! new file of the user's gets (0666 less the umask), not the temporary file's 0600: an FMU
//! is made to be handed on.
//!
//! The packager reads the resource as the FMU will ([`from_resource`]), so it packages only
//! what an instance accepts, and it knows no model: a new model brings its slave, not a
//! packager.

use std::io::Write;
use std::path::{Path, PathBuf};

use model_description::{
    BaseUnit, Causality, CoSimulationCapabilities, DefaultExperiment, Initial, LogCategory, ModelDescription, RealType, ScalarVariable,
    Unit, Variability, VariableType,
};

use crate::cosim::{from_resource, About, Kind, Role, Slave, Variable, RESOURCE_FILE};
use crate::fmi::platform::{check_library, LibraryFacts, Platform, PlatformLibrary};
use crate::fmi::types::guid_from_hash;

/// File name of the cdylib as cargo builds it.
pub const LIBRARY_FILE: &str = "libtibiafmu_fmu.so";

#[derive(Debug, thiserror::Error)]
pub enum PackageError {
    #[error("FMU shared library not found ({0}); build it with `fmu/build-portable-linux.sh` (any glibc from 2.17) or `cargo build --release --workspace` (this machine's glibc), or point TIBIAFMU_FMU_LIBRARY at libtibiafmu_fmu.so")]
    LibraryNotFound(String),
    #[error("{0}")]
    Io(String),
    #[error("modelDescription.xml: {0}")]
    ModelDescription(String),
    #[error("the resource is refused: {0}")]
    Resource(String),
    #[error("{platform} library {path}: {reason}")]
    Library { platform: Platform, path: String, reason: String },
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

/// The model description of a slave's FMU (`content_hash`: its resource's, the GUID's source).
pub fn model_description(slave: &dyn Slave, content_hash: &str, unix_seconds: u64) -> ModelDescription {
    describe(slave.variables(), &slave.about(), guid_from_hash(content_hash), unix_seconds)
}

fn describe(vars: &[Variable], about: &About, guid: String, unix_seconds: u64) -> ModelDescription {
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
            let (variable_type, declared_type) = match v.kind {
                Kind::Real => (VariableType::Real, Some(real_type(v.unit).0.into())),
                Kind::Boolean => (VariableType::Boolean, None),
            };
            ScalarVariable {
                name: v.name.clone(),
                value_reference: i as u32,
                variable_type,
                description: v.description.clone(),
                causality,
                variability,
                initial,
                declared_type,
                unit: None,
                start,
                min: v.min,
                max: v.max,
                dependencies: (v.role == Role::Output).then(|| if v.feedthrough { inputs.clone() } else { vec![] }),
            }
        })
        .collect();
    ModelDescription {
        model_name: about.name.clone(),
        model_identifier: about.identifier.into(),
        guid,
        description: about.description.clone(),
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

/// Where the portable build (`fmu/build-portable-linux.sh`: cargo-zigbuild against glibc
/// 2.17, profile `fmu`) puts the library, relative to the target directory.
pub const PORTABLE_LIBRARY: &str = "x86_64-unknown-linux-gnu/fmu/libtibiafmu_fmu.so";

/// Locates the FMU shared library: `TIBIAFMU_FMU_LIBRARY`, else the portable build's in the
/// target directory, else the one beside the running executable (`target/release/` after
/// `cargo build --release --workspace`: it needs the build machine's glibc), or in its parent
/// (test binaries live in `target/release/deps/`).
pub fn find_library() -> Result<PathBuf, PackageError> {
    if let Ok(p) = std::env::var("TIBIAFMU_FMU_LIBRARY") {
        let p = PathBuf::from(p);
        return if p.is_file() { Ok(p) } else { Err(PackageError::LibraryNotFound(format!("TIBIAFMU_FMU_LIBRARY={}", p.display()))) };
    }
    let exe = std::env::current_exe().map_err(|e| PackageError::Io(e.to_string()))?;
    let dirs: Vec<&Path> = exe.ancestors().skip(1).take(2).collect();
    let candidates =
        dirs.iter().filter_map(|d| d.parent()).map(|t| t.join(PORTABLE_LIBRARY)).chain(dirs.iter().map(|d| d.join(LIBRARY_FILE)));
    let mut tried = Vec::new();
    for p in candidates {
        if p.is_file() {
            return Ok(p);
        }
        tried.push(p.display().to_string());
    }
    Err(PackageError::LibraryNotFound(format!("looked for {}", tried.join(", "))))
}

/// Writes the `.fmu` of a resource file's text (the beam's or the solid twin's reduced model,
/// or the leg's resource) with the Linux library only, atomically.
pub fn package(resource: &str, library: &Path, out: &Path) -> Result<ModelDescription, PackageError> {
    package_for(resource, &[PlatformLibrary { platform: Platform::Linux64, path: library.to_path_buf() }], out).map(|p| p.model_description)
}

/// What [`package_for`] wrote.
#[derive(Clone, Debug)]
pub struct Packaged {
    pub model_description: ModelDescription,
    /// Per platform, in `binaries/` order: what its library's check found.
    pub libraries: Vec<(Platform, LibraryFacts)>,
}

/// Writes the `.fmu` of a resource with one prebuilt library per platform (each checked by its
/// file type, one per platform), atomically.
pub fn package_for(resource: &str, libraries: &[PlatformLibrary], out: &Path) -> Result<Packaged, PackageError> {
    if libraries.is_empty() {
        return Err(PackageError::Io("no library given: an FMU needs at least one platform's".into()));
    }
    let mut binaries: Vec<(Platform, Vec<u8>, LibraryFacts)> = Vec::new();
    for l in libraries {
        let fail = |reason: String| PackageError::Library { platform: l.platform, path: l.path.display().to_string(), reason };
        if binaries.iter().any(|(p, ..)| *p == l.platform) {
            return Err(fail(format!("a second library for {}: give one per platform", l.platform)));
        }
        let bytes = std::fs::read(&l.path).map_err(|e| fail(e.to_string()))?;
        let facts = check_library(l.platform, &bytes).map_err(fail)?;
        binaries.push((l.platform, bytes, facts));
    }
    binaries.sort_by_key(|(p, ..)| *p);
    let (slave, hash) = from_resource(resource).map_err(PackageError::Resource)?;
    let about = slave.about();
    let md = describe(slave.variables(), &about, guid_from_hash(&hash), now());
    let doc = documentation(&about, &md);
    let entries: Vec<(String, &[u8])> = binaries.iter().map(|(p, b, _)| (p.entry(&md.model_identifier), &b[..])).collect();
    write_fmu(&md, &entries, resource, &doc, out)?;
    Ok(Packaged { model_description: md, libraries: binaries.into_iter().map(|(p, _, f)| (p, f)).collect() })
}

fn now() -> u64 {
    std::time::SystemTime::now().duration_since(std::time::UNIX_EPOCH).map(|d| d.as_secs()).unwrap_or(0)
}

fn html_escape(s: &str) -> String {
    s.replace('&', "&amp;").replace('<', "&lt;").replace('>', "&gt;")
}

/// The documentation page: the model's identity and notes, what the FMU can do, and every
/// variable with its unit.
fn documentation(about: &About, md: &ModelDescription) -> String {
    let esc = html_escape;
    let notes: String = about.notes.iter().map(|n| format!("<p>{}</p>\n", esc(n))).collect();
    let unit = |declared: Option<&str>| md.types.iter().find(|t| Some(t.name.as_str()) == declared).and_then(|t| t.unit.clone());
    let mut rows = String::new();
    for v in &md.variables {
        rows.push_str(&format!(
            "<tr><td>{}</td><td>{}</td><td>{}</td><td>{}</td><td>{}</td><td>{}</td></tr>\n",
            v.value_reference,
            esc(&v.name),
            format!("{:?}", v.causality).to_lowercase(),
            v.declared_type.as_deref().unwrap_or(if v.variable_type == VariableType::Boolean { "Boolean" } else { "" }),
            esc(&unit(v.declared_type.as_deref()).unwrap_or_default()),
            esc(&v.description)
        ));
    }
    format!(
        "<!DOCTYPE html>\n<html><head><meta charset=\"utf-8\"><title>{name}</title></head><body>\n<h1>{name}</h1>\n<p>{desc}.</p>\n{notes}\
<p>Capabilities: variable communication step size, input interpolation (first-order hold, exact), output derivatives of order 1, FMU state get/set/serialise, directional derivatives (exact: the system is linear).</p>\n\
<table border=\"1\"><tr><th>vr</th><th>name</th><th>causality</th><th>type</th><th>unit</th><th>description</th></tr>\n{rows}</table>\n</body></html>\n",
        name = esc(&md.model_name),
        desc = esc(&md.description),
    )
}

/// A temporary file beside `out` that becomes it, created with the mode a new file gets
/// (0666 less the umask: the kernel applies the umask at `open`), not tempfile's 0600.
fn temporary_beside(out: &Path) -> std::io::Result<tempfile::NamedTempFile> {
    let dir = out.parent().filter(|p| !p.as_os_str().is_empty()).unwrap_or(Path::new("."));
    let mut b = tempfile::Builder::new();
    #[cfg(unix)]
    {
        use std::os::unix::fs::PermissionsExt;
        b.permissions(std::fs::Permissions::from_mode(0o666));
    }
    b.tempfile_in(dir)
}

fn write_fmu(md: &ModelDescription, binaries: &[(String, &[u8])], resource: &str, doc: &str, out: &Path) -> Result<(), PackageError> {
    let io = |e: std::io::Error| PackageError::Io(format!("{}: {e}", out.display()));
    let xml = md.to_xml().map_err(|e| PackageError::ModelDescription(e.to_string()))?;
    let tmp = temporary_beside(out).map_err(io)?;
    {
        let mut zip = zip::ZipWriter::new(tmp.as_file());
        let opts = zip::write::SimpleFileOptions::default().compression_method(zip::CompressionMethod::Deflated);
        let zerr = |e: zip::result::ZipError| PackageError::Io(format!("{}: {e}", out.display()));
        let resource_entry = format!("resources/{RESOURCE_FILE}");
        let files = std::iter::once(("modelDescription.xml", xml.as_bytes(), 0o644))
            .chain(binaries.iter().map(|(name, bytes)| (name.as_str(), *bytes, 0o755)))
            .chain([(resource_entry.as_str(), resource.as_bytes(), 0o644), ("documentation/index.html", doc.as_bytes(), 0o644)]);
        for (name, bytes, mode) in files {
            zip.start_file(name, opts.unix_permissions(mode)).map_err(zerr)?;
            zip.write_all(bytes).map_err(io)?;
        }
        zip.finish().map_err(zerr)?;
    }
    tmp.persist(out).map_err(|e| io(e.error))?;
    Ok(())
}
