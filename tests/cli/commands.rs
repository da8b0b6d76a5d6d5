//! The `tibiafmu` command line as users call it: one JSON document on stdout with `--json`,
//! clear errors (exit code 1, no panic) on bad input.

use crate::support;

use std::process::Command;

pub(crate) fn tibiafmu(args: &[&str]) -> (i32, String, String) {
    let out = Command::new(env!("CARGO_BIN_EXE_tibiafmu")).args(args).output().expect("binary runs");
    (out.status.code().unwrap_or(-1), String::from_utf8(out.stdout).unwrap(), String::from_utf8(out.stderr).unwrap())
}

/// Every named file of a diagnosis report exists and is not empty.
fn assert_report_has(dir: &std::path::Path, files: &[&str]) {
    for f in files {
        assert!(dir.join(f).metadata().map(|m| m.len() > 100).unwrap_or(false), "{f} missing");
    }
}

pub(crate) fn json(args: &[&str]) -> serde_json::Value {
    let (code, out, err) = tibiafmu(args);
    assert_eq!(code, 0, "{args:?} failed: {err}");
    serde_json::from_str(&out).unwrap_or_else(|e| panic!("{args:?}: stdout is not one JSON document ({e}): {out}"))
}

#[test]
fn modes_json() {
    let v = json(&["modes", "--subject", "default", "--count", "9", "--json"]);
    let modes = v["modes"].as_array().unwrap();
    assert_eq!(modes.len(), 9);
    let f: Vec<f64> = modes.iter().map(|m| m["f_hz"].as_f64().unwrap()).collect();
    assert!(f.windows(2).all(|w| w[0] <= w[1]) && f[0] > 100.0, "{f:?}");
    assert_eq!(modes[0]["type"], "FML-1");
    assert_eq!(modes[0]["index"], 1);
    let e = &modes[0]["energy_fractions"];
    let sum: f64 = ["FML", "FAP", "T", "L"].iter().map(|k| e[k].as_f64().unwrap()).sum();
    assert!((sum - 1.0).abs() < 1e-12);
    // a variant changes the spectrum
    let d = json(&["modes", "--variant", "d", "--count", "1", "--json"]);
    assert!(d["modes"][0]["f_hz"].as_f64().unwrap() > f[0]);
}

#[test]
fn calibrate_json_has_the_documented_shape() {
    let data = concat!(env!("CARGO_MANIFEST_DIR"), "/tests/data/thomsen1990_excised_tibia.json");
    let v = json(&["calibrate", "--subject", "default", "--data", data, "--json"]);
    for key in ["parameters", "modes", "rms_deviation_pct", "max_abs_deviation_pct", "iterations", "objective", "predicted"] {
        assert!(!v[key].is_null(), "missing {key}");
    }
    let names: Vec<&str> = v["parameters"].as_array().unwrap().iter().map(|p| p["name"].as_str().unwrap()).collect();
    assert_eq!(names, ["E1", "E2", "rho1", "rho2", "rho3"]);
    for p in v["parameters"].as_array().unwrap() {
        for k in ["prior", "prior_sd", "value", "sd"] {
            assert!(p[k].is_number(), "{k} in {p}");
        }
    }
    let m = &v["modes"][0];
    for k in ["type", "measured_hz", "sd_hz", "model_hz", "deviation_pct"] {
        assert!(!m[k].is_null(), "{k} in {m}");
    }
    // the bundled copy of table 1 gives the same fit as the whole transcription
    let b = json(&["calibrate", "--data", "thomsen1990", "--json"]);
    assert_eq!(b["rms_deviation_pct"], v["rms_deviation_pct"]);
}

#[test]
fn reductions_json_covers_every_variant() {
    let v = json(&["reductions", "--json"]);
    let rows = v["variants"].as_array().unwrap();
    let ids: Vec<&str> = rows.iter().map(|r| r["variant"].as_str().unwrap()).collect();
    assert_eq!(ids, ["a", "b", "c", "d", "e", "f", "g"]);
    for r in rows {
        assert_eq!(r["changes"].as_array().unwrap().len(), 6);
    }
}

#[test]
fn default_subject_writes_out_and_checks_back() {
    let (code, out, _) = tibiafmu(&["subject", "--default"]);
    assert_eq!(code, 0);
    let path = std::env::temp_dir().join(format!("tibiafmu-cli-{}.json", std::process::id()));
    std::fs::write(&path, &out).unwrap();
    let (code, _, err) = tibiafmu(&["subject", "--check", path.to_str().unwrap()]);
    assert_eq!(code, 0, "{err}");
    // the written file drives the same model as `--subject default`
    let a = json(&["modes", "--count", "3", "--json"]);
    let b = json(&["modes", "--subject", path.to_str().unwrap(), "--count", "3", "--json"]);
    assert_eq!(a["modes"], b["modes"]);
    std::fs::remove_file(path).ok();
}

#[test]
fn bad_input_is_a_clear_error_not_a_panic() {
    let path = std::env::temp_dir().join(format!("tibiafmu-bad-{}.json", std::process::id()));
    std::fs::write(&path, r#"{"format": "tibiafmu-subject", "version": 1}"#).unwrap();
    let (code, out, err) = tibiafmu(&["modes", "--subject", path.to_str().unwrap(), "--json"]);
    assert_eq!(code, 1);
    assert!(out.is_empty(), "nothing on stdout: {out}");
    assert!(err.contains("missing field `id`") && !err.contains("panicked"), "{err}");
    let (code, _, err) = tibiafmu(&["calibrate", "--data", "/nonexistent/file.json"]);
    assert_eq!(code, 1);
    assert!(err.contains("/nonexistent/file.json") && !err.contains("panicked"), "{err}");
    std::fs::remove_file(path).ok();
}

#[test]
fn frf_json_tibia_and_leg_runs() {
    let v = json(&["frf", "--subject", "default", "--model", "leg", "--run", "2", "--json"]);
    let f = v["f_hz"].as_array().unwrap();
    let a = v["accelerance"].as_array().unwrap();
    assert_eq!(f.len(), 50, "the seed's 50 points by default");
    assert_eq!(a.len(), 50);
    assert!((f[49].as_f64().unwrap() - 1000.0).abs() < 1e-9);
    assert!(!v["peaks"].as_array().unwrap().is_empty());
    for p in v["peaks"].as_array().unwrap() {
        assert!(p["f_hz"].is_number() && p["amplitude"].is_number());
    }
    // a leg run (unreduced, to keep it quick) with more points
    let v = json(&["frf", "--subject", "default", "--model", "leg", "--run", "5", "--method", "full", "--points", "60", "--json"]);
    assert_eq!(v["f_hz"].as_array().unwrap().len(), 60);
    assert!(v["model"].as_str().unwrap().starts_with("leg (full, 542 DOF)"), "{}", v["model"]);
    assert!(v["peaks"].as_array().unwrap().len() >= 2);
    let (code, out, err) = tibiafmu(&["frf", "--model", "tibia", "--run", "5", "--json"]);
    assert_eq!(code, 1);
    assert!(out.is_empty() && err.contains("use --model leg"), "{err}");
    // --png: all eight runs side by side
    let dir = tempfile::tempdir().unwrap();
    let png = dir.path().join("runs.png");
    json(&["frf", "--run", "4", "--method", "full", "--png", png.to_str().unwrap(), "--json"]);
    let bytes = std::fs::read(&png).unwrap();
    assert!(bytes.starts_with(b"\x89PNG\r\n\x1a\n") && bytes.len() > 10_000, "{} bytes", bytes.len());
    let (code, _, err) = tibiafmu(&["frf", "--run", "4", "--mesh", "11,3,2", "--json"]);
    assert_eq!(code, 1);
    assert!(err.contains("around >= 6"), "{err}");
}

#[test]
fn package_the_leg_variant() {
    // the README's command; the JSON summary counts 9 inputs, 16 parameters and the outputs
    // (one axial strain per gauge, two accelerometers), and a bad --model is a clear error
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("leg.fmu");
    let lib = support::fmu_library();
    let (o, l) = (out.to_str().unwrap(), lib.to_str().unwrap());
    let v = json(&["package", "--subject", "default", "--model", "leg", "-o", o, "--library", l, "--json"]);
    assert_eq!(v["model"], "leg");
    assert_eq!(v["inputs"], 9);
    assert_eq!(v["parameters"], 16);
    let gauges = tibiafmu::subject::default_subject().gauges.len() as u64;
    assert_eq!(v["outputs"].as_u64().unwrap(), gauges + 2);
    assert!(out.is_file());
    let fmu = tibiafmu::fmi::LoadedFmu::open(&out).unwrap();
    assert_eq!(fmu.md.guid, v["guid"].as_str().unwrap());
    let (code, _, err) = tibiafmu(&["package", "--model", "knee", "-o", o, "--library", l]);
    assert_eq!(code, 2, "a usage error");
    assert!(err.contains("invalid value 'knee'") && err.contains("leg"), "{err}");
}

#[test]
fn diagnose_json_and_report() {
    let dir = tempfile::tempdir().unwrap();
    let report = dir.path().join("report");
    let v = json(&[
        "diagnose",
        "--data",
        "thomsen1990",
        "--effects",
        "knee_support_stiffness,shear_deformation",
        "--report",
        report.to_str().unwrap(),
        "--json",
    ]);
    for key in ["where", "which", "how_far", "holdout"] {
        assert!(!v[key].is_null(), "missing {key}");
    }
    let ranking = v["which"]["ranking"].as_array().unwrap();
    assert_eq!(ranking.len(), 3, "none + two effects");
    for r in ranking {
        for key in ["effect", "log_evidence", "probability", "parameters"] {
            assert!(!r[key].is_null(), "ranking entry lacks {key}");
        }
    }
    assert!(v["which"]["verdict"].is_string() && v["which"]["ambiguity_set"].is_array());
    assert!(v["how_far"]["fitted"]["chi2_per_obs_before"].is_f64() && v["how_far"]["heldout"]["fraction_closed"].is_f64());
    assert_eq!(v["where"]["regions"].as_array().unwrap().len(), 5);
    assert_report_has(&report, &["report.md", "residuals.svg", "evidence.svg", "regions.svg", "before_after.svg"]);
    // unknown effects are refused by name
    let (code, _, err) = tibiafmu(&["diagnose", "--data", "thomsen1990", "--effects", "gravity"]);
    assert_eq!(code, 1);
    assert!(err.contains("unknown effect \"gravity\""), "{err}");
    let (code, _, err) = tibiafmu(&["diagnose-bench", "--noise", "0"]);
    assert_eq!(code, 1);
    assert!(err.contains("--noise"), "{err}");
    let (code, _, err) = tibiafmu(&["diagnose-bench", "--replicates", "0"]);
    assert_eq!(code, 1);
    assert!(err.contains("--replicates"), "{err}");
}

#[test]
fn diagnose_strains_under_the_bundled_walk() {
    // The shipped synthetic strain data (examples/strain_data.rs: a fibula tied by a 4.1e5 N/m²
    // ligament, truth mesh twice as fine, 10 µε noise, the last quarter of the walk held out).
    let dir = tempfile::tempdir().unwrap();
    let report = dir.path().join("report");
    let data = concat!(env!("CARGO_MANIFEST_DIR"), "/examples/data/strains_fibula.json");
    let v = json(&[
        "diagnose",
        "--data",
        data,
        "--effects",
        "interosseous_ligament,flesh_added_mass,axis_twist",
        "--report",
        report.to_str().unwrap(),
        "--json",
    ]);
    assert_eq!(v["data"], "strains");
    assert_eq!(v["which"]["verdict"], "interosseous_ligament");
    assert!(v["how_far"]["heldout"]["fraction_closed"].as_f64().unwrap() > 0.3, "{}", v["how_far"]);
    let groups = v["where"]["groups"].as_array().unwrap();
    for g in ["gauge anteromedial_midshaft shear", "gait phase swing", "gait phase stance, mid"] {
        assert!(groups.iter().any(|x| x["group"] == g), "no group {g}");
    }
    assert!(v["where"]["residuals"][0]["t_s"].as_f64().is_some());
    assert_report_has(&report, &["report.md", "strains_anteromedial_midshaft_axial.svg", "regions.svg"]);
    // a relative load table is read beside the measurement file; a missing one is named
    let bad = dir.path().join("bad.json");
    std::fs::write(&bad, std::fs::read_to_string(data).unwrap().replacen("\"gait2392\"", "\"walk.csv\"", 1)).unwrap();
    let (code, _, err) = tibiafmu(&["diagnose", "--data", bad.to_str().unwrap()]);
    assert_eq!(code, 1);
    assert!(err.contains("strains[0].loads") && err.contains("walk.csv"), "{err}");
}

#[test]
fn diagnose_the_leg_from_its_frfs() {
    // The shipped synthetic leg data (examples/leg_frf_data.rs: run 6's leg, ligament 30x
    // stiffer, finer truth mesh, 2 % noise), three candidates and one the leg cannot carry.
    let dir = tempfile::tempdir().unwrap();
    let report = dir.path().join("report");
    let data = concat!(env!("CARGO_MANIFEST_DIR"), "/examples/data/leg_frf_tight_ligament.json");
    let v = json(&[
        "diagnose",
        "--model",
        "leg",
        "--data",
        data,
        "--effects",
        "interosseous_ligament,flesh_damping,knee_support_stiffness,shear_deformation",
        "--report",
        report.to_str().unwrap(),
        "--json",
    ]);
    assert_eq!(v["model"], "leg");
    assert_eq!(v["which"]["ranking"].as_array().unwrap().len(), 4, "none + three leg effects");
    assert_eq!(v["which"]["verdict"], "interosseous_ligament");
    assert_eq!(v["not_applicable"][0][0], "shear_deformation");
    assert!(v["how_far"]["heldout"]["fraction_closed"].as_f64().unwrap() > 0.7, "{}", v["how_far"]);
    assert_eq!(v["where"]["regions"].as_array().unwrap().len(), 5);
    assert!(v["where"]["groups"].as_array().unwrap().iter().any(|g| g["group"] == "FRF anteromedial_midshaft->skin"));
    assert_report_has(&report, &["report.md", "residuals.svg", "evidence.svg", "regions.svg", "before_after.svg"]);
    // the leg is diagnosed from FRFs only, on its own runs
    let (code, _, err) = tibiafmu(&["diagnose", "--model", "leg", "--data", "thomsen1990"]);
    assert_eq!(code, 1);
    assert!(err.contains("FRFs only"), "{err}");
    let (code, _, err) = tibiafmu(&["diagnose", "--model", "leg", "--run", "2", "--data", data]);
    assert_eq!(code, 1);
    assert!(err.contains("4-8"), "{err}");
    let (code, _, err) = tibiafmu(&["diagnose", "--model", "solid", "--data", data]);
    assert_eq!(code, 1);
    assert!(err.contains("tibia") && err.contains("leg"), "{err}");
}
