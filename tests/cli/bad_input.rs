//! Hostile or absurd input that used to get through: each a clear error (exit code 1, the
//! option or field named), never a panic, a hang, a silently wrong result or a lost input.

use crate::commands::tibiafmu;
use crate::support;

use std::path::Path;

const MINIMAL: &str = concat!(env!("CARGO_MANIFEST_DIR"), "/examples/data/minimal_subject.json");
const WALK: &str = concat!(env!("CARGO_MANIFEST_DIR"), "/examples/data/gait2392_walk_tibia_r_joint_loads.csv");

/// Runs a command that must fail with exit code 1, nothing on stdout and no panic; returns stderr.
fn refused(args: &[&str]) -> String {
    let (code, out, err) = tibiafmu(args);
    assert_eq!(code, 1, "{args:?} should fail: {err}");
    assert!(out.is_empty(), "{args:?}: nothing on stdout: {out}");
    assert!(!err.contains("panicked"), "{args:?}: {err}");
    err
}

fn copy(from: &str, to: &Path) -> String {
    std::fs::copy(from, to).unwrap();
    to.to_str().unwrap().to_string()
}

#[test]
fn an_output_never_overwrites_an_input() {
    let dir = tempfile::tempdir().unwrap();
    let subject = copy(MINIMAL, &dir.path().join("subject.json"));
    let loads = copy(WALK, &dir.path().join("walk.csv"));
    let lib = dir.path().join("lib.so");
    std::fs::copy(support::fmu_library(), &lib).unwrap();
    let lib = lib.to_str().unwrap().to_string();
    let before = |p: &str| std::fs::read(p).unwrap();
    let (subject0, loads0, lib0) = (before(&subject), before(&loads), before(&lib));
    // the same file by another name: through `..`, a symlink, a hard link
    let sub = dir.path().join("sub");
    std::fs::create_dir(&sub).unwrap();
    let dotdot = sub.join("../subject.json");
    let symlink = dir.path().join("link.json");
    std::os::unix::fs::symlink(&subject, &symlink).unwrap();
    let hardlink = dir.path().join("hard.csv");
    std::fs::hard_link(&loads, &hardlink).unwrap();
    let (dotdot, symlink, hardlink) = (dotdot.to_str().unwrap(), symlink.to_str().unwrap(), hardlink.to_str().unwrap());

    for (args, names) in [
        (vec!["package", "--subject", &subject, "-o", &subject, "--library", &lib], ("-o", "--subject")),
        (vec!["package", "--subject", &subject, "-o", &lib, "--library", &lib], ("-o", "--library")),
        (vec!["reduce", "--subject", &subject, "-o", &subject], ("-o", "--subject")),
        (vec!["reduce", "--subject", &subject, "-o", dotdot], ("-o", "--subject")),
        (vec!["reduce", "--subject", &subject, "-o", symlink], ("-o", "--subject")),
        (vec!["simulate", "--subject", &subject, "--loads", &loads, "--frame", "opensim-tibia", "-o", &loads], ("-o", "--loads")),
        (vec!["simulate", "--subject", &subject, "--loads", &loads, "--frame", "opensim-tibia", "-o", hardlink], ("-o", "--loads")),
        (vec!["solid-mesh", "--subject", &subject, "-o", &subject], ("-o", "--subject")),
        (vec!["frf", "--subject", &subject, "--run", "2", "--png", &subject], ("--png", "--subject")),
        (vec!["cosim", "--fmu", &lib, "--loads", &loads, "-o", &loads], ("-o", "--loads")),
        (vec!["cosim", "--fmu", &lib, "--loads", &loads, "-o", "x.csv", "--plot", "./x.csv"], ("--plot", "-o")),
    ] {
        let err = refused(&args);
        assert!(
            err.contains(names.0) && err.contains(names.1) && (err.contains("overwrite") || err.contains("same file")),
            "{args:?}: {err}"
        );
    }
    assert_eq!(before(&subject), subject0, "the subject is untouched");
    assert_eq!(before(&loads), loads0, "the load table is untouched");
    assert_eq!(before(&lib), lib0, "the library is untouched");
    // the report directory's files are outputs too
    let report = dir.path().join("r");
    std::fs::create_dir(&report).unwrap();
    let data = copy(concat!(env!("CARGO_MANIFEST_DIR"), "/tests/data/thomsen1990_excised_tibia.json"), &report.join("report.md"));
    let err = refused(&["diagnose", "--data", &data, "--report", report.to_str().unwrap()]);
    assert!(err.contains("--report") && err.contains("--data"), "{err}");
    // a distinct output is still written
    let out = dir.path().join("reduced.json");
    let (code, _, err) = tibiafmu(&["reduce", "--subject", &subject, "-o", out.to_str().unwrap()]);
    assert_eq!(code, 0, "{err}");
    assert!(out.is_file());
}

#[test]
fn a_file_that_is_not_utf8_is_refused_at_its_position() {
    // a Latin-1 "é" (0xE9) in the description of the minimal subject, in a load table's
    // header comment, in a measurement file and in a reduced model
    let dir = tempfile::tempdir().unwrap();
    let latin1 = |text: &str, anchor: &str, name: &str| -> (String, usize, usize, usize) {
        let at = text.find(anchor).unwrap() + anchor.len();
        let mut bytes = text.as_bytes().to_vec();
        bytes.insert(at, 0xE9);
        let line = 1 + text[..at].matches('\n').count();
        let column = 1 + text[..at].rsplit('\n').next().unwrap().chars().count();
        let p = dir.path().join(name);
        std::fs::write(&p, bytes).unwrap();
        (p.to_str().unwrap().to_string(), at, line, column)
    };
    let subject_text = std::fs::read_to_string(MINIMAL).unwrap();
    let (subject, at, line, column) = latin1(&subject_text, "Three elliptical", "subject.json");
    let says = |err: &str, at: usize, line: usize, column: usize| {
        assert!(err.contains(&format!("byte 0xE9 at byte offset {at} (line {line}, column {column})")), "{err}");
    };
    says(&refused(&["subject", "--check", &subject]), at, line, column);
    says(&refused(&["modes", "--subject", &subject]), at, line, column);
    let walk = std::fs::read_to_string(WALK).unwrap();
    let (loads, at, line, column) = latin1(&walk, "(N,Nm", "walk.csv");
    let err = refused(&["simulate", "--subject", MINIMAL, "--loads", &loads, "--frame", "opensim-tibia"]);
    says(&err, at, line, column);
    assert!(err.contains("walk.csv"), "{err}");
    let table = std::fs::read_to_string(concat!(env!("CARGO_MANIFEST_DIR"), "/tests/data/thomsen1990_excised_tibia.json")).unwrap();
    let (data, at, line, column) = latin1(&table, "\"", "data.json");
    says(&refused(&["calibrate", "--data", &data]), at, line, column);
    let reduced = dir.path().join("reduced.json");
    let (code, _, err) = tibiafmu(&["reduce", "--subject", MINIMAL, "-o", reduced.to_str().unwrap()]);
    assert_eq!(code, 0, "{err}");
    let (reduced, at, line, column) = latin1(&std::fs::read_to_string(&reduced).unwrap(), "\"subject_id\":\"", "bad_reduced.json");
    says(&refused(&["simulate", "--reduced", &reduced, "--loads", WALK, "--frame", "opensim-tibia"]), at, line, column);
}

/// A subject file edited by `f`, written to `dir`, checked by `subject --check`: `Ok` or stderr.
fn check_edited(dir: &Path, base: &str, f: impl FnOnce(&mut serde_json::Value)) -> Result<(), String> {
    let mut v: serde_json::Value = serde_json::from_str(base).unwrap();
    f(&mut v);
    let p = dir.join("edited.json");
    std::fs::write(&p, v.to_string()).unwrap();
    let (code, _, err) = tibiafmu(&["subject", "--check", p.to_str().unwrap()]);
    match code {
        0 => Ok(()),
        1 => Err(err),
        _ => panic!("exit code {code}: {err}"),
    }
}

#[test]
fn physically_absurd_subjects_are_refused_by_field() {
    let dir = tempfile::tempdir().unwrap();
    let minimal = std::fs::read_to_string(MINIMAL).unwrap();
    let (code, default, _) = tibiafmu(&["subject", "--default"]);
    assert_eq!(code, 0);
    // every bundled subject, including the two real (Visible Human Female) tibiae, is valid
    for s in [
        MINIMAL,
        concat!(env!("CARGO_MANIFEST_DIR"), "/tests/data/vhf_left_tibia.json"),
        concat!(env!("CARGO_MANIFEST_DIR"), "/tests/data/vhf_right_tibia.json"),
    ] {
        let (code, _, err) = tibiafmu(&["subject", "--check", s]);
        assert_eq!(code, 0, "{s}: {err}");
    }
    check_edited(dir.path(), &default, |_| {}).unwrap();
    // zero marrow density (dried bone) and zero cancellous stiffness mean "none", still allowed
    check_edited(dir.path(), &minimal, |v| v["materials"]["marrow"]["density"]["mean"] = 0.0.into()).unwrap();

    type Edit = Box<dyn FnOnce(&mut serde_json::Value)>;
    let vertex = |x: f64, z: f64| -> Edit { Box::new(move |v| v["stations"][1]["contours"]["periosteal"][3] = serde_json::json!([x, z])) };
    let cases: Vec<(&str, Edit, &str, &str)> = vec![
        (
            &minimal,
            Box::new(|v| v["materials"]["compact"]["density"]["mean"] = 1e-300.into()),
            "materials.compact.density.mean",
            "1e-300 kg/m³",
        ),
        (
            &minimal,
            Box::new(|v| v["materials"]["compact"]["density"]["mean"] = 4.3e9.into()),
            "materials.compact.density.mean",
            "4.3e9 kg/m³",
        ),
        (
            &minimal,
            Box::new(|v| v["materials"]["cancellous"]["density"]["mean"] = 20.0.into()),
            "materials.cancellous.density.mean",
            "20 kg/m³",
        ),
        (
            &minimal,
            Box::new(|v| v["materials"]["marrow"]["density"]["mean"] = 5000.0.into()),
            "materials.marrow.density.mean",
            "5000 kg/m³",
        ),
        (
            &minimal,
            Box::new(|v| v["materials"]["compact"]["youngs_modulus"]["mean"] = 2.0e14.into()),
            "materials.compact.youngs_modulus.mean",
            "2e14 Pa",
        ),
        (
            &minimal,
            Box::new(|v| v["materials"]["cancellous"]["youngs_modulus"]["mean"] = 10.0.into()),
            "materials.cancellous.youngs_modulus.mean",
            "10 Pa",
        ),
        // a vertex 15 km and 1 m from the axis (1 m made `modes` take 10 s)
        (&minimal, vertex(0.0, 15000.0), "stations[1].contours.periosteal[3]", "15000 m"),
        (&minimal, vertex(1.0, 0.0), "stations[1].contours.periosteal[3]", "1 m"),
        // a subject written in millimetres
        (
            &minimal,
            Box::new(|v| {
                for st in v["stations"].as_array_mut().unwrap() {
                    for c in st["contours"].as_object_mut().unwrap().values_mut() {
                        for p in c.as_array_mut().unwrap() {
                            *p = serde_json::json!([p[0].as_f64().unwrap() * 1e3, p[1].as_f64().unwrap() * 1e3]);
                        }
                    }
                }
            }),
            "stations[0].contours.periosteal[0]",
            "metres",
        ),
        (
            &minimal,
            Box::new(|v| {
                v["stations"][2]["y"] = 15000.0.into();
                v["joints"]["knee"][1] = 15000.0.into();
            }),
            "stations[2].y",
            "spacing 14999.82 m",
        ),
        (
            &minimal,
            Box::new(|v| {
                v["stations"][1]["y"] = 0.9.into();
                v["stations"][2]["y"] = 1.8.into();
                v["joints"]["knee"][1] = 1.8.into();
            }),
            "stations: length 1.8 m",
            "metres",
        ),
        (&minimal, Box::new(|v| v["stations"][1]["y"] = 1e-6.into()), "stations[1].y", "from station 0"),
        (&minimal, Box::new(|v| v["joints"]["knee"][1] = 0.9.into()), "joints.knee", "from the last station"),
        (&minimal, Box::new(|v| v["joints"]["ankle"] = serde_json::json!([0.5, 0.0, 0.0])), "joints.ankle", "off the axis"),
        (&minimal, Box::new(|v| v["accelerometers"][0]["point"] = serde_json::json!([0.0, 5.0])), "accelerometers[0].point", "5 m"),
        (
            &minimal,
            Box::new(|v| {
                v["stations"][0] = serde_json::json!({"y": 0.0, "properties": {"compact": {"area": 1.0, "centroid": [0.0, 0.0],
                    "ixx": 1e-8, "izz": 1e-8, "ixz": 0.0, "torsion_constant": 1e-8, "shear_coefficient": 0.5}}});
            }),
            "stations[0].properties.compact.area",
            "exceeds",
        ),
        (&default, Box::new(|v| v["leg"]["soft_tissue_density"] = 1e9.into()), "leg.soft_tissue_density", "1e9 kg/m³"),
        (&default, Box::new(|v| v["leg"]["stations"][4]["skin"][2] = serde_json::json!([3.0, 0.0])), "leg.stations[4].skin[2]", "3 m"),
    ];
    for (base, edit, field, says) in cases {
        let err = check_edited(dir.path(), base, edit).expect_err(field);
        assert!(err.contains(field) && err.contains(says), "{field} / {says}: {err}");
    }
}

#[test]
fn calibrate_refuses_a_measurement_no_mode_can_pair_with_and_flags_non_convergence() {
    let dir = tempfile::tempdir().unwrap();
    let table = concat!(env!("CARGO_MANIFEST_DIR"), "/examples/data/thomsen1990_measured.json");
    let mut v: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(table).unwrap()).unwrap();
    v["measured_frequencies_table1"][0]["f_hz"] = 2147483648.0.into();
    let data = dir.path().join("absurd.json");
    std::fs::write(&data, v.to_string()).unwrap();
    // this exited 0 at the prior means with RMS 64 %
    let err = refused(&["calibrate", "--data", data.to_str().unwrap(), "--json"]);
    assert!(err.contains("measured_frequencies_table1[0].f_hz") && err.contains("2147483648 Hz") && err.contains("FML-1"), "{err}");
    // commands that calibrate first refuse it too
    let err = refused(&["modes", "--data", data.to_str().unwrap()]);
    assert!(err.contains("measured_frequencies_table1[0].f_hz"), "{err}");
    // a converged fit says so, without warnings
    let v = crate::commands::json(&["calibrate", "--data", "thomsen1990", "--json"]);
    assert_eq!(v["converged"], true);
    assert_eq!(v["termination"], "converged");
    assert_eq!(v["warnings"].as_array().unwrap().len(), 0);
    // the minimal subject (a 0.36 m elliptical tube, not Thomsen's tibia) cannot fit table 1:
    // the fit stalls, the JSON says so and stderr warns
    let (code, out, err) = tibiafmu(&["calibrate", "--subject", MINIMAL, "--data", "thomsen1990", "--json"]);
    assert_eq!(code, 0, "{err}");
    let v: serde_json::Value = serde_json::from_str(&out).unwrap();
    assert_eq!(v["converged"], false, "{v}");
    assert_eq!(v["termination"], "no_descent");
    assert!(v["warnings"][0].as_str().unwrap().starts_with("not converged"), "{v}");
    assert!(err.contains("warning: calibration not converged"), "{err}");
}

#[test]
fn a_non_finite_result_is_an_error_naming_its_time_and_output() {
    // A knee force of 1e308 N (or 1e200 N) for one row: the strains overflow. This exited 0
    // with plausible JSON peaks while the CSV held non-finite cells (1e200: `null` peaks).
    let dir = tempfile::tempdir().unwrap();
    let header = "t,knee_fx,knee_fy,knee_fz,knee_mx,knee_my,knee_mz,ankle_fx,ankle_fy,ankle_fz,ankle_mx,ankle_my,ankle_mz\n";
    let zeros = ",0,0,0,0,0,0,0,0,0,0,0,0\n";
    for force in ["1e308", "1e200"] {
        let loads = dir.path().join(format!("loads_{force}.csv"));
        std::fs::write(&loads, format!("{header}0{zeros}0.05,{force},0,0,0,0,0,0,0,0,0,0,0\n0.1{zeros}")).unwrap();
        let csv = dir.path().join("out.csv");
        let (l, o) = (loads.to_str().unwrap(), csv.to_str().unwrap());
        let err = refused(&["simulate", "--subject", MINIMAL, "--loads", l, "--frame", "opensim-tibia", "-o", o, "--json"]);
        assert!(err.contains("not finite: midshaft_anterior.") && err.contains("at t = 0.001 s"), "{force}: {err}");
        assert!(!csv.exists(), "no output table with non-finite cells");
        let fmu = support::default_fmu();
        let err = refused(&["cosim", "--fmu", fmu.to_str().unwrap(), "--loads", l, "--frame", "opensim-tibia", "-o", o, "--json"]);
        assert!(err.contains("finite"), "{force}: {err}");
        assert!(!csv.exists(), "no output table with non-finite cells");
    }
    // an absurd sensor mount: the accelerance is NaN from the first frequency on
    let err = refused(&["frf", "--run", "2", "--sensor-mount", "1e-300,1e300,0", "--json"]);
    assert!(err.contains("not finite: accelerance = NaN at 20 Hz"), "{err}");
}

/// Runs the binary, failing the test if it has not finished within `seconds`.
fn within(seconds: u64, args: &[&str]) -> (i32, String) {
    let mut child = std::process::Command::new(env!("CARGO_BIN_EXE_tibiafmu"))
        .args(args)
        .stdout(std::process::Stdio::null())
        .stderr(std::process::Stdio::piped())
        .spawn()
        .unwrap();
    let start = std::time::Instant::now();
    loop {
        if let Some(status) = child.try_wait().unwrap() {
            let mut err = String::new();
            std::io::Read::read_to_string(child.stderr.as_mut().unwrap(), &mut err).unwrap();
            return (status.code().unwrap_or(-1), err);
        }
        if start.elapsed().as_secs() >= seconds {
            child.kill().unwrap();
            panic!("{args:?} still running after {seconds} s");
        }
        std::thread::sleep(std::time::Duration::from_millis(50));
    }
}

#[test]
fn a_load_table_too_long_to_step_is_refused_unless_allowed() {
    // 9e9 s at 1 ms is 9e12 steps: this stepped forever with growing memory
    let dir = tempfile::tempdir().unwrap();
    let header = "t,knee_fx,knee_fy,knee_fz,knee_mx,knee_my,knee_mz,ankle_fx,ankle_fy,ankle_fz,ankle_mx,ankle_my,ankle_mz\n";
    let row = |t: &str| format!("{t},0,-700,0,0,0,0,0,700,0,0,0,0\n");
    let long = dir.path().join("long.csv");
    std::fs::write(&long, format!("{header}{}{}", row("0"), row("9e9"))).unwrap();
    let long = long.to_str().unwrap();
    let fmu = support::default_fmu();
    for args in [
        vec!["simulate", "--subject", MINIMAL, "--loads", long, "--frame", "opensim-tibia", "--json"],
        vec!["cosim", "--fmu", fmu.to_str().unwrap(), "--loads", long, "--frame", "opensim-tibia", "--json"],
    ] {
        let (code, err) = within(60, &args);
        assert_eq!(code, 1, "{err}");
        assert!(err.contains("9.000e12 steps") && err.contains("--max-steps 1000000"), "{err}");
    }
    // 3 s at 1 ms: 3000 steps, refused below --max-steps 3000, run at it
    let short = dir.path().join("short.csv");
    std::fs::write(&short, format!("{header}{}{}", row("0"), row("3"))).unwrap();
    let short = short.to_str().unwrap();
    let args = ["simulate", "--subject", MINIMAL, "--loads", short, "--frame", "opensim-tibia", "--json", "--max-steps"];
    let err = refused(&[&args[..], &["2999"]].concat());
    assert!(err.contains("pass --max-steps 3000"), "{err}");
    let v = crate::commands::json(&[&args[..], &["3000"]].concat());
    assert_eq!(v["steps"], 3000);
}
