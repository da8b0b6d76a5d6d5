//! Shared by the FMU and CLI tests: build the FMU shared library and package the default subject once.

use std::path::PathBuf;
use std::sync::OnceLock;

/// `target/release` (the test binary lives in `target/release/deps`).
pub fn target_dir() -> PathBuf {
    std::env::current_exe().unwrap().parent().unwrap().parent().unwrap().to_path_buf()
}

/// Builds the FMU library as it ships — against glibc 2.17, stripped
/// (`fmu/build-portable-linux.sh`: cargo-zigbuild and zig from PyPI in a venv under target/) —
/// and returns its path: every FMU test runs the library users get.
pub fn fmu_library() -> PathBuf {
    static LIB: OnceLock<PathBuf> = OnceLock::new();
    LIB.get_or_init(|| {
        let script = concat!(env!("CARGO_MANIFEST_DIR"), "/fmu/build-portable-linux.sh");
        let start = std::time::Instant::now();
        let out = std::process::Command::new("bash")
            .arg(script)
            .env("CARGO_TARGET_DIR", target_dir().parent().unwrap())
            .stderr(std::process::Stdio::inherit())
            .output()
            .expect("bash runs");
        assert!(out.status.success(), "building the portable FMU library failed");
        eprintln!("portable FMU library built in {:.1} s", start.elapsed().as_secs_f64());
        let lib = PathBuf::from(String::from_utf8(out.stdout).unwrap().trim());
        assert!(lib.is_file(), "{} missing", lib.display());
        lib
    })
    .clone()
}

/// The default subject packaged as an FMU (once per test binary).
#[allow(dead_code)]
pub fn default_fmu() -> PathBuf {
    static FMU: OnceLock<PathBuf> = OnceLock::new();
    FMU.get_or_init(|| {
        let s = tibiafmu::subject::default_subject();
        let rm = tibiafmu::reduction::reduce(&s, &tibiafmu::reduction::ReductionSettings::for_subject(&s)).unwrap();
        let dir = target_dir().join("test-fmus");
        std::fs::create_dir_all(&dir).unwrap();
        let out = dir.join(format!("default-{}.fmu", std::process::id()));
        tibiafmu::fmi::package(&rm.to_json(), &fmu_library(), &out).unwrap();
        out
    })
    .clone()
}

/// The training settings of the test leg FMU: every 50 Hz to 1.2 kHz, singular values to
/// 1e-3 (the CLI's defaults; 140 coordinates on the seed mesh).
pub fn leg_settings() -> tibiafmu::leg::ReductionSettings {
    tibiafmu::leg::ReductionSettings { frequencies: (0..=24).map(|i| 50.0 * i as f64).collect(), tolerance: 1e-3 }
}

/// The default subject's viscoelastic leg packaged as an FMU (once per test binary).
#[allow(dead_code)]
pub fn leg_fmu() -> (PathBuf, tibiafmu::leg::LegResource) {
    static FMU: OnceLock<(PathBuf, tibiafmu::leg::LegResource)> = OnceLock::new();
    FMU.get_or_init(|| {
        let s = tibiafmu::subject::default_subject();
        let res = tibiafmu::leg::LegResource::build(&s, tibiafmu::leg::MeshDensity::SEED, &leg_settings()).unwrap();
        let dir = target_dir().join("test-fmus");
        std::fs::create_dir_all(&dir).unwrap();
        let out = dir.join(format!("leg-{}.fmu", std::process::id()));
        tibiafmu::fmi::package(&res.to_json(), &fmu_library(), &out).unwrap();
        (out, res)
    })
    .clone()
}

/// Checks that an unpacked FMU's documentation page lists every variable of its model
/// description, in value-reference order, with the unit of its declared type (a Boolean: type
/// `Boolean`, no unit); returns the page.
#[allow(dead_code)]
pub fn check_documentation_units(fmu: &tibiafmu::fmi::LoadedFmu) -> String {
    let doc = std::fs::read_to_string(fmu.dir.join("documentation/index.html")).unwrap();
    let rows: Vec<Vec<&str>> = doc
        .lines()
        .filter_map(|l| l.strip_prefix("<tr><td>")?.strip_suffix("</td></tr>"))
        .map(|r| r.split("</td><td>").collect())
        .collect();
    assert_eq!(rows.len(), fmu.md.variables.len(), "one row per variable");
    for (row, v) in rows.iter().zip(&fmu.md.variables) {
        // a Boolean has no declared type and no unit: the type column says Boolean
        let unit = match v.variable_type {
            model_description::VariableType::Boolean => {
                assert_eq!(row[3], "Boolean", "{row:?}");
                String::new()
            }
            model_description::VariableType::Real => {
                fmu.md.types.iter().find(|t| Some(&t.name) == v.declared_type.as_ref()).and_then(|t| t.unit.clone()).unwrap()
            }
        };
        assert_eq!((row[0], row[1], row[4]), (v.value_reference.to_string().as_str(), v.name.as_str(), unit.as_str()), "{row:?}");
    }
    doc
}
