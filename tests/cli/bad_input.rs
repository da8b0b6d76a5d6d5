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
