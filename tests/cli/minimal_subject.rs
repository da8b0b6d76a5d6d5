//! Every command on the README's minimal subject (three elliptical stations, one gauge, one
//! accelerometer): a result, or a clear error naming what the subject lacks; never a panic.

use crate::commands::{json, tibiafmu};
use crate::support;

const MINIMAL: &str = concat!(env!("CARGO_MANIFEST_DIR"), "/examples/data/minimal_subject.json");
const WALK: &str = concat!(env!("CARGO_MANIFEST_DIR"), "/examples/data/gait2392_walk_tibia_r_joint_loads.csv");

#[test]
fn every_command_runs_on_the_minimal_subject() {
    let dir = tempfile::tempdir().unwrap();
    let path = |name: &str| dir.path().join(name).to_str().unwrap().to_string();
    let lib = support::fmu_library();
    let lib = lib.to_str().unwrap();
    let (reduced, fmu, msh) = (path("reduced.json"), path("minimal.fmu"), path("minimal.msh"));

    let v = json(&["modes", "--subject", MINIMAL, "--count", "4", "--json"]);
    assert_eq!(v["modes"].as_array().unwrap().len(), 4);
    json(&["sections", "--subject", MINIMAL, "--json"]);
    json(&["calibrate", "--subject", MINIMAL, "--data", "thomsen1990", "--json"]);
    // three stations leave one interior node, whose six DOFs the fixed-interface modes span:
    // no inertia-relief vector remains (this panicked)
    let r = json(&["reduce", "--subject", MINIMAL, "-o", &reduced, "--json"]);
    assert!(r["modal_coordinates"].as_u64().unwrap() >= 12, "{r}");
    for m in r["modes"].as_array().unwrap() {
        assert!(m["error_pct"].as_f64().unwrap().abs() < 0.5, "{m}");
    }
    json(&["reduce", "--subject", MINIMAL, "--model", "solid", "--mesh-level", "0", "--json"]);
    let s = json(&["simulate", "--subject", MINIMAL, "--loads", WALK, "--frame", "opensim-tibia", "--json"]);
    let from_file = json(&["simulate", "--reduced", &reduced, "--loads", WALK, "--frame", "opensim-tibia", "--json"]);
    assert_eq!(s["gauges"], from_file["gauges"], "the written reduced model simulates as the in-process one");
    let peak = s["gauges"]["midshaft_anterior"]["principal_max"].as_f64().unwrap();
    assert!(peak > 10.0 && peak < 1e4, "{peak} microstrain");
    json(&["package", "--subject", MINIMAL, "-o", &fmu, "--library", lib, "--json"]);
    let c = json(&["cosim", "--fmu", &fmu, "--loads", WALK, "--frame", "opensim-tibia", "--gauge", "midshaft_anterior", "--json"]);
    let through_fmu = c["peaks_microstrain"]["principal_max"].as_f64().unwrap();
    assert!((through_fmu - peak).abs() < 1e-3 * peak, "FMU {through_fmu} vs in process {peak}");
    json(&["solid-mesh", "--subject", MINIMAL, "--mesh-level", "0", "-o", &msh, "--json"]);
    json(&["diagnose", "--subject", MINIMAL, "--data", "thomsen1990", "--effects", "shear_deformation", "--json"]);
    let (code, _, err) = tibiafmu(&["subject", "--check", MINIMAL]);
    assert_eq!(code, 0, "{err}");

    // what the minimal subject lacks is named, exit code 1
    for (args, says) in [
        (vec!["frf", "--subject", MINIMAL, "--run", "2"], "no gauge `anteromedial_midshaft`"),
        (vec!["frf", "--subject", MINIMAL, "--run", "5", "--method", "full"], "no `leg` section"),
        (vec!["package", "--subject", MINIMAL, "--model", "leg", "-o", &fmu, "--library", lib], "no `leg` section"),
        (vec!["reductions", "--subject", MINIMAL], "no stations in the middle"),
        (vec!["diagnose-bench", "--subject", MINIMAL, "--replicates", "1"], "error"),
    ] {
        let (code, _, err) = tibiafmu(&args);
        assert_eq!(code, 1, "{args:?}: {err}");
        assert!(err.contains(says) && !err.contains("panicked"), "{args:?}: {err}");
    }
}
