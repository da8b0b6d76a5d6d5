//! Independent check with fmpy: the XSD of FMI 2.0 plus fmpy's own checks
//! (variable names, ModelStructure completeness, start values, units).
//!
//! Needs a Python with fmpy; skipped with a note otherwise:
//!     python3 -m venv /tmp/md_venv && /tmp/md_venv/bin/pip install fmpy
//! Another interpreter can be named with FMPY_PYTHON=/path/to/python.

mod common;

use std::path::PathBuf;
use std::process::Command;

const CHECK: &str = r#"
import sys
from fmpy.model_description import read_model_description, ValidationError
try:
    md = read_model_description(sys.argv[1], validate=True,
                                validate_variable_names=True, validate_model_structure=True)
except ValidationError as e:
    print("INVALID:", *e.problems, sep="\n  ")
    sys.exit(1)
if sys.argv[2] != "tibia":
    print("fmpy: valid")
    sys.exit(0)
# fmpy must read what we meant, not just accept the file.
assert md.coSimulation.modelIdentifier == "tibia_subject01"
assert len(md.modelVariables) == 22
assert [u.variable.name for u in md.outputs][0] == "anteromedial_midshaft.axial"
assert len(md.outputs) == 9 and len(md.initialUnknowns) == 9
assert [v.name for v in md.outputs[0].dependencies] == [v.name for v in md.modelVariables[:12]]
assert md.outputs[6].dependencies is None
one = [u for u in md.unitDefinitions if u.name == "1"][0]
assert one.displayUnits[0].name == "ustrain" and one.displayUnits[0].factor == 1e6
strain = md.modelVariables[12]
assert strain.declaredType.name == "Strain" and strain.unit is None
assert strain.declaredType.unit == "1" and strain.declaredType.displayUnit == "ustrain"
assert [u.variable.name for u in md.initialUnknowns] == [v.name for v in md.modelVariables[12:21]]
d = md.modelVariables[21]
assert (d.name, d.causality, d.variability, d.start, d.min, d.max) == ("damping_ratio", "parameter", "tunable", "0.02", "0", "1")
assert md.defaultExperiment.tolerance == "1e-6"
print("fmpy: valid")
"#;

/// The Python to use, or None (with a printed note) if it lacks fmpy.
fn python() -> Option<PathBuf> {
    // the workspace's test venv (made by tests/fmu/python_masters.rs) if it exists
    let workspace = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../target/release/python-venv/bin/python");
    let py = std::env::var_os("FMPY_PYTHON").map(PathBuf::from).unwrap_or_else(|| {
        if workspace.is_file() {
            workspace
        } else {
            "/tmp/md_venv/bin/python".into()
        }
    });
    let ok = Command::new(&py).args(["-c", "import fmpy"]).output().is_ok_and(|o| o.status.success());
    if !ok {
        println!(
            "SKIPPED fmpy check: no fmpy at {} (python3 -m venv /tmp/md_venv && /tmp/md_venv/bin/pip install fmpy, or set FMPY_PYTHON)",
            py.display()
        );
    }
    ok.then_some(py)
}

/// `tag` "tibia" also checks what fmpy read against the tibia description.
fn fmpy_check(py: &PathBuf, xml: &str, tag: &str) -> (bool, String) {
    let dir = std::env::temp_dir().join(format!("md_fmpy_{}_{tag}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let path = dir.join("modelDescription.xml");
    std::fs::write(&path, xml).unwrap();
    let out = Command::new(py).arg("-c").arg(CHECK).arg(&path).arg(tag).output().unwrap();
    std::fs::remove_dir_all(&dir).ok();
    let text = format!("{}{}", String::from_utf8_lossy(&out.stdout), String::from_utf8_lossy(&out.stderr));
    (out.status.success(), text)
}

// The written file must pass a validator that is not ours: the official
// XSD (via lxml) and fmpy's structural checks, and fmpy must read the
// values we put in (display-unit factor, dependencies, InitialUnknowns).
#[test]
fn fmpy_accepts_the_tibia_description() {
    let Some(py) = python() else { return };
    let (ok, text) = fmpy_check(&py, &common::tibia().to_xml().unwrap(), "tibia");
    assert!(ok, "{text}");
    println!("{text}");
}

// The harness must be able to fail: a file with InitialUnknowns removed
// (which validate() would never write) has to be refused by fmpy.
#[test]
fn fmpy_check_can_fail() {
    let Some(py) = python() else { return };
    let xml = common::tibia().to_xml().unwrap();
    let (a, b) = (xml.find("    <InitialUnknowns>").unwrap(), xml.find("</InitialUnknowns>\n").unwrap());
    let broken = format!("{}{}", &xml[..a], &xml[b + "</InitialUnknowns>\n".len()..]);
    let (ok, text) = fmpy_check(&py, &broken, "broken");
    assert!(!ok, "fmpy accepted a file without InitialUnknowns:\n{text}");
    assert!(text.contains("InitialUnknowns"), "{text}");
}

// The legal combinations the tibia does not use (independent time, calculated
// parameters, constants, quoted and der() names, INF bounds, dependencies on
// time) must be valid for fmpy too, including its InitialUnknowns set.
#[test]
fn fmpy_accepts_the_variations() {
    let Some(py) = python() else { return };
    let (ok, text) = fmpy_check(&py, &common::variations().to_xml().unwrap(), "variations");
    assert!(ok, "{text}");
}
