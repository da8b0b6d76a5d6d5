//! `tibiafmu cosim` on every FMU this tool makes (the beam, the solid twin, the leg), each
//! against an independent in-process run of the same model on the same table.

use crate::support;

use std::path::Path;
use std::process::Command;

use tibiafmu::cosim::Slave;

const GAIT: &str = concat!(env!("CARGO_MANIFEST_DIR"), "/examples/data/gait2392_walk_tibia_r_joint_loads.csv");

fn tibiafmu(args: &[&str]) -> (i32, String, String) {
    let out = Command::new(env!("CARGO_BIN_EXE_tibiafmu")).args(args).output().expect("binary runs");
    (out.status.code().unwrap_or(-1), String::from_utf8(out.stdout).unwrap(), String::from_utf8(out.stderr).unwrap())
}

/// A CSV with a header row: column names and rows.
fn read_csv(path: &Path) -> (Vec<String>, Vec<Vec<f64>>) {
    let text = std::fs::read_to_string(path).unwrap();
    let mut lines = text.lines();
    let names =
        lines.next().unwrap().trim_start_matches('#').split(" (").next().unwrap().split(',').map(|s| s.trim().to_string()).collect();
    let rows = lines.filter(|l| !l.trim().is_empty()).map(|l| l.split(',').map(|x| x.trim().parse().unwrap()).collect()).collect();
    (names, rows)
}

/// Every column of `reference` is in `got` and agrees to 1e-9 of the column's largest value.
fn assert_columns_match(got: &(Vec<String>, Vec<Vec<f64>>), reference: &(Vec<String>, Vec<Vec<f64>>)) {
    assert_eq!(got.1.len(), reference.1.len(), "rows");
    for (j, name) in reference.0.iter().enumerate() {
        let i = got.0.iter().position(|n| n == name).unwrap_or_else(|| panic!("no column {name}"));
        let scale = reference.1.iter().map(|r| r[j].abs()).fold(0.0, f64::max);
        let err = got.1.iter().zip(&reference.1).map(|(a, b)| (a[i] - b[j]).abs()).fold(0.0, f64::max);
        assert!(err <= 1e-9 * scale.max(1e-300), "{name}: max |difference| {err:e} against scale {scale:e}");
    }
}

fn json_run(args: &[&str]) -> serde_json::Value {
    let (code, out, err) = tibiafmu(args);
    assert_eq!(code, 0, "{args:?}: {err}");
    serde_json::from_str(&out).unwrap_or_else(|e| panic!("{args:?}: {e}: {out}"))
}

/// `cosim` on the gait loads (OpenSim layout) through the FMU at `fmu`; returns its JSON and CSV.
fn cosim(fmu: &Path, dir: &Path, name: &str) -> (serde_json::Value, (Vec<String>, Vec<Vec<f64>>)) {
    let csv = dir.join(format!("{name}.csv"));
    let v = json_run(&[
        "cosim",
        "--fmu",
        fmu.to_str().unwrap(),
        "--loads",
        GAIT,
        "--frame",
        "opensim-tibia",
        "-o",
        csv.to_str().unwrap(),
        "--json",
    ]);
    (v, read_csv(&csv))
}

/// The JSON's peak equals the CSV column's extreme (the CSV has 10 significant digits).
fn assert_peak(json: &serde_json::Value, csv_extreme: f64) {
    let p = json.as_f64().unwrap();
    assert!((p - csv_extreme).abs() <= 1e-9 * p.abs(), "peak {p} vs CSV {csv_extreme}");
}

fn column_max(t: &(Vec<String>, Vec<Vec<f64>>), name: &str, sign: f64) -> f64 {
    let i = t.0.iter().position(|n| n == name).unwrap();
    t.1.iter().map(|r| sign * r[i]).fold(f64::NEG_INFINITY, f64::max) * sign
}

#[test]
fn cosim_runs_the_beam_and_the_solid_twin_like_the_in_process_simulation() {
    let dir = tempfile::tempdir().unwrap();
    let beam = support::default_fmu();
    let solid = dir.path().join("solid.fmu");
    let lib = support::fmu_library();
    let (code, _, err) = tibiafmu(&[
        "package",
        "--subject",
        "default",
        "--model",
        "solid",
        "--mesh-level",
        "0",
        "--library",
        lib.to_str().unwrap(),
        "-o",
        solid.to_str().unwrap(),
    ]);
    assert_eq!(code, 0, "{err}");
    for (fmu, name) in [(&beam, "beam"), (&solid, "solid")] {
        // the in-process reference: `simulate` on the FMU's own resource, first-order hold
        // (what the driver's input slopes give)
        let loaded = tibiafmu::fmi::LoadedFmu::open(fmu).unwrap();
        let reduced = loaded.dir.join("resources").join(tibiafmu::cosim::RESOURCE_FILE);
        let ref_csv = dir.path().join(format!("{name}_ref.csv"));
        let (code, _, err) = tibiafmu(&[
            "simulate",
            "--reduced",
            reduced.to_str().unwrap(),
            "--loads",
            GAIT,
            "--frame",
            "opensim-tibia",
            "--hold",
            "first",
            "-o",
            ref_csv.to_str().unwrap(),
        ]);
        assert_eq!(code, 0, "{name}: {err}");
        let (v, got) = cosim(fmu, dir.path(), name);
        assert_columns_match(&got, &read_csv(&ref_csv));
        let p = &v["peaks_microstrain"];
        assert_peak(&p["principal_max"], column_max(&got, "anteromedial_midshaft.principal_max", 1.0));
        assert_peak(&p["principal_min"], column_max(&got, "anteromedial_midshaft.principal_min", -1.0));
        assert!(v["seed002_table3_simulation"]["principal_max"].is_number(), "{name}: {v}");
        assert_eq!(v["inputs_not_in_table"], serde_json::json!([]), "{name}: every load drives the tibia");
        assert_eq!(v["table_columns_unused"], serde_json::json!([]), "{name}");
    }
}

#[test]
fn cosim_runs_the_leg_on_the_opensim_loads_it_takes() {
    // The leg is a bending model with a shaker: the OpenSim table drives its knee and ankle
    // forces and moments across the bone; the axial forces and torsion moments have no input.
    let dir = tempfile::tempdir().unwrap();
    let (fmu, res) = support::leg_fmu();
    let (v, got) = cosim(&fmu, dir.path(), "leg");
    assert_eq!(v["inputs_not_in_table"], serde_json::json!(["shaker.force"]));
    assert_eq!(v["table_columns_unused"], serde_json::json!(["knee_fy", "knee_my", "ankle_fy", "ankle_my"]));
    assert!(v["seed002_table3_simulation"].is_null(), "an axial gauge has no seed 002 counterpart: {v}");
    // independent reference: the leg slave in process, the table's columns mapped by hand,
    // inputs linear over each step (first-order hold, as the driver's slopes give)
    let (cols, rows) = read_csv(Path::new(GAIT));
    let mut slave = tibiafmu::cosim::LegSlave::new(res).unwrap();
    let vars = slave.variables().to_vec();
    let vr = |n: &str| vars.iter().position(|v| v.name == n).unwrap();
    let map = [("knee_fx", "knee.force.x"), ("knee_fz", "knee.force.z"), ("knee_mx", "knee.moment.x"), ("knee_mz", "knee.moment.z")];
    let map: Vec<(usize, usize)> = map
        .iter()
        .chain(&[
            ("ankle_fx", "ankle.force.x"),
            ("ankle_fz", "ankle.force.z"),
            ("ankle_mx", "ankle.moment.x"),
            ("ankle_mz", "ankle.moment.z"),
        ])
        .map(|(c, i)| (cols.iter().position(|x| x == c).unwrap(), vr(i)))
        .collect();
    let at = |t: f64, c: usize| {
        let k = rows.partition_point(|r| r[0] <= t).clamp(1, rows.len() - 1);
        let (a, b) = (&rows[k - 1], &rows[k]);
        let w = ((t - a[0]) / (b[0] - a[0])).clamp(0.0, 1.0);
        a[c] * (1.0 - w) + b[c] * w
    };
    let outs: Vec<usize> = (0..vars.len()).filter(|&i| vars[i].role == tibiafmu::cosim::Role::Output).collect();
    let (h, t0) = (1e-3, rows[0][0]);
    let n = ((rows.last().unwrap()[0] - t0) / h).round() as usize;
    let mut reference = (std::iter::once("t".to_string()).chain(outs.iter().map(|&i| vars[i].name.clone())).collect::<Vec<_>>(), vec![]);
    slave.initialize().unwrap();
    for k in 0..=n {
        let t = t0 + k as f64 * h;
        for &(c, i) in &map {
            slave.set(i, at(t, c)).unwrap();
        }
        reference.1.push(std::iter::once(t).chain(outs.iter().map(|&i| slave.get(i).unwrap())).collect());
        if k < n {
            for &(c, i) in &map {
                slave.set_input_derivative(i, 1, (at(t + h, c) - at(t, c)) / h).unwrap();
            }
            slave.do_step(h).unwrap();
        }
    }
    assert_columns_match(&got, &reference);
    let p = &v["peaks_microstrain"];
    assert_peak(&p["axial_max"], column_max(&got, "anteromedial_midshaft.axial", 1.0));
    assert_peak(&p["axial_min"], column_max(&got, "anteromedial_midshaft.axial", -1.0));
    assert!(p["axial_max"].as_f64().unwrap() > 10.0, "the gait bends the leg: {p}");
    // the text report and a plot; an unknown gauge names the FMU's gauges
    let svg = dir.path().join("leg.svg");
    let (code, out, err) =
        tibiafmu(&["cosim", "--fmu", fmu.to_str().unwrap(), "--loads", GAIT, "--frame", "opensim-tibia", "--plot", svg.to_str().unwrap()]);
    assert_eq!(code, 0, "{err}");
    assert!(out.contains("max axial strain") && err.contains("shaker.force") && err.contains("knee_fy"), "{out}\n{err}");
    assert!(std::fs::read_to_string(&svg).unwrap().contains("<svg"));
    let (code, _, err) =
        tibiafmu(&["cosim", "--fmu", fmu.to_str().unwrap(), "--loads", GAIT, "--frame", "opensim-tibia", "--gauge", "patella"]);
    assert_eq!(code, 1);
    assert!(err.contains("no gauge `patella`") && err.contains("anteromedial_midshaft, midshaft_anterior_medial"), "{err}");
}
