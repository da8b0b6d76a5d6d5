//! The reduced model file: round trip, content hash, refusal of corrupt files; load tables;
//! the `reduce` and `simulate` commands.

use std::process::Command;

use tibiafmu::reduction::{content_hash, reduce, ReducedModel, ReductionSettings};
use tibiafmu::runtime::{LoadFrame, LoadTable};

fn default_reduced() -> ReducedModel {
    let s = tibiafmu::subject::default_subject();
    reduce(&s, &ReductionSettings::for_subject(&s)).unwrap()
}

#[test]
fn round_trip_and_content_hash() {
    let s = tibiafmu::subject::default_subject();
    let settings = ReductionSettings::for_subject(&s);
    let rm = default_reduced();
    let back = ReducedModel::from_json(&rm.to_json()).unwrap();
    assert_eq!(back, rm, "the file restores the model exactly");
    assert_eq!(rm.content_hash.len(), 64);
    assert_eq!(rm.content_hash, content_hash(&s, &settings), "deterministic");
    let mut other = settings.clone();
    other.damping_ratio = 0.025;
    assert_ne!(content_hash(&s, &other), rm.content_hash, "settings change the hash");
    let mut s2 = s.clone();
    s2.materials.compact.density.mean += 1.0;
    assert_ne!(content_hash(&s2, &settings), rm.content_hash, "the subject changes the hash");
    assert_eq!(rm.inputs[0], "knee.force.x");
    assert_eq!(rm.inputs[11], "ankle.moment.z");
    assert_eq!(rm.modes.iter().filter(|m| m.rigid).count(), 6);
    assert!(rm.modes.iter().filter(|m| !m.rigid).all(|m| m.damping_ratio == 0.02));
}

#[test]
fn corrupt_reduced_models_are_refused_with_the_field() {
    let rm = default_reduced();
    let mut v: serde_json::Value = serde_json::from_str(&rm.to_json()).unwrap();
    v["input_matrix"][3].as_array_mut().unwrap().pop();
    let e = ReducedModel::from_json(&v.to_string()).unwrap_err().to_string();
    assert!(e.contains("input_matrix"), "{e}");
    let mut v: serde_json::Value = serde_json::from_str(&rm.to_json()).unwrap();
    v["modes"][8]["damping_ratio"] = 1.5.into();
    assert!(ReducedModel::from_json(&v.to_string()).unwrap_err().to_string().contains("modes[8]"));
    let mut v: serde_json::Value = serde_json::from_str(&rm.to_json()).unwrap();
    v["version"] = 99.into();
    assert!(ReducedModel::from_json(&v.to_string()).unwrap_err().to_string().contains("version"));
    assert!(ReducedModel::from_json("{\"format\": 1}").is_err());
}

#[test]
fn damping_overrides() {
    let s = tibiafmu::subject::default_subject();
    let mut settings = ReductionSettings::for_subject(&s);
    settings.damping_overrides = vec![(7, 0.05)];
    let rm = reduce(&s, &settings).unwrap();
    assert_eq!(rm.modes[7].damping_ratio, 0.05);
    assert_eq!(rm.modes[8].damping_ratio, 0.02);
    settings.damping_overrides = vec![(2, 0.05)];
    assert!(reduce(&s, &settings).unwrap_err().to_string().contains("rigid"));
    settings.damping_overrides = vec![];
    settings.damping_ratio = f64::NAN;
    assert!(reduce(&s, &settings).unwrap_err().to_string().contains("damping_ratio"));
}

#[test]
fn opensim_load_table_maps_to_body_inputs() {
    let rm = default_reduced();
    let path = concat!(env!("CARGO_MANIFEST_DIR"), "/examples/data/gait2392_walk_tibia_r_joint_loads.csv");
    let t = LoadTable::from_file(path.as_ref(), LoadFrame::OpensimTibia, &rm.inputs).unwrap();
    assert_eq!(t.time.len(), 151);
    assert!((t.time[0] - 0.5).abs() < 1e-12 && (t.time[150] - 1.999).abs() < 1e-9);
    // first row of the file: knee_fx = 20.6879, ankle_fy = 319.4877 → same components
    assert_eq!(t.values[0][0], 20.6879);
    assert_eq!(t.values[0][7], 319.4877);
    // peak knee compression ~3.7 body weights of the 72.6 kg subject
    let peak = t.values.iter().map(|r| -r[1]).fold(0.0, f64::max);
    assert!((peak / (72.6 * 9.81) - 3.7).abs() < 0.3, "{peak}");
    // body layout: our names, any column order
    let text = "t,ankle.moment.z,knee.force.x,knee.force.y,knee.force.z,knee.moment.x,knee.moment.y,knee.moment.z,ankle.force.x,ankle.force.y,ankle.force.z,ankle.moment.x,ankle.moment.y\n0,1,2,3,4,5,6,7,8,9,10,11,12\n0.1,1,2,3,4,5,6,7,8,9,10,11,12\n";
    let b = LoadTable::parse(text, LoadFrame::Body, &rm.inputs).unwrap();
    assert_eq!(b.values[0], vec![2.0, 3.0, 4.0, 5.0, 6.0, 7.0, 8.0, 9.0, 10.0, 11.0, 12.0, 1.0]);
    let mut u = vec![0.0; 12];
    b.at(0.05, &mut u);
    assert_eq!(u[0], 2.0);
    // errors name the line or column
    let e = LoadTable::parse("t,knee.force.x\n0,1\n", LoadFrame::Body, &rm.inputs).unwrap_err().to_string();
    assert!(e.contains("missing column `knee.force.y`"), "{e}");
    let bad = text.replace("0.1,1,2,3", "0.1,1,x,3");
    let e = LoadTable::parse(&bad, LoadFrame::Body, &rm.inputs).unwrap_err().to_string();
    assert!(e.contains("line 3") && e.contains("`x` is not a number"), "{e}");
    let back = text.replace("0.1,1,2", "0,1,2");
    assert!(LoadTable::parse(&back, LoadFrame::Body, &rm.inputs).unwrap_err().to_string().contains("does not increase"));
}

fn tibiafmu(args: &[&str]) -> (i32, String, String) {
    let out = Command::new(env!("CARGO_BIN_EXE_tibiafmu")).args(args).output().unwrap();
    (out.status.code().unwrap_or(-1), String::from_utf8(out.stdout).unwrap(), String::from_utf8(out.stderr).unwrap())
}

#[test]
fn reduce_and_simulate_commands() {
    let dir = std::env::temp_dir().join(format!("tibiafmu-reduce-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let file = dir.join("reduced.json");
    let (code, out, err) = tibiafmu(&["reduce", "--subject", "default", "-o", file.to_str().unwrap(), "--json"]);
    assert_eq!(code, 0, "{err}");
    let v: serde_json::Value = serde_json::from_str(&out).unwrap();
    assert_eq!(v["rigid_body_modes"], 6);
    for m in v["modes"].as_array().unwrap() {
        assert!(m["error_pct"].as_f64().unwrap().abs() < 0.5, "{m}");
        assert!(m["full_hz"].as_f64().unwrap() <= 3000.0);
    }
    assert_eq!(v["modes"][0]["type"], "FML-1");
    // no temporary file is left beside the output
    let leftovers: Vec<_> = std::fs::read_dir(&dir).unwrap().filter_map(|e| e.ok()).filter(|e| e.file_name() != "reduced.json").collect();
    assert!(leftovers.is_empty());

    let loads = concat!(env!("CARGO_MANIFEST_DIR"), "/examples/data/gait2392_walk_tibia_r_joint_loads.csv");
    let csv = dir.join("out.csv");
    let (code, out, err) = tibiafmu(&[
        "simulate",
        "--reduced",
        file.to_str().unwrap(),
        "--loads",
        loads,
        "--frame",
        "opensim-tibia",
        "-o",
        csv.to_str().unwrap(),
        "--json",
    ]);
    assert_eq!(code, 0, "{err}");
    let v: serde_json::Value = serde_json::from_str(&out).unwrap();
    let am = &v["gauges"]["anteromedial_midshaft"];
    let (pmax, pmin, smax) =
        (am["principal_max"].as_f64().unwrap(), am["principal_min"].as_f64().unwrap(), am["shear_max"].as_f64().unwrap());
    // seed 002 table 3 spans (in vivo and simulated): max 305-840, min -434 to -672, max shear
    // 829-1183 microstrain. Joint reactions alone (no muscles on the tibia) are a different
    // loading; we require the same order of magnitude: within a factor 2 of those ranges.
    assert!(pmax > 150.0 && pmax < 1700.0, "{pmax}");
    assert!(pmin < -200.0 && pmin > -1400.0, "{pmin}");
    assert!(smax > 400.0 && smax < 2400.0, "{smax}");
    assert!(
        (smax - (pmax - pmin)).abs() < 0.5 * smax,
        "max shear is the principal difference at the same instant, bounded by the extremes"
    );
    let table = std::fs::read_to_string(&csv).unwrap();
    assert!(table.starts_with("t,anteromedial_midshaft.axial"));
    assert_eq!(table.lines().count(), 1 + 1500); // 0.5 s to 1.999 s at 1 ms
                                                 // simulate straight from the subject gives the same peaks
    let (_, out2, _) = tibiafmu(&["simulate", "--subject", "default", "--loads", loads, "--frame", "opensim-tibia", "--json"]);
    let v2: serde_json::Value = serde_json::from_str(&out2).unwrap();
    assert_eq!(v2["gauges"], v["gauges"]);
    // bad step
    let (code, _, err) =
        tibiafmu(&["simulate", "--reduced", file.to_str().unwrap(), "--loads", loads, "--frame", "opensim-tibia", "--step", "0"]);
    assert_eq!(code, 1);
    assert!(err.contains("--step") && !err.contains("panicked"), "{err}");
    std::fs::remove_dir_all(dir).ok();
}
