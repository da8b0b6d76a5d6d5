//! Runs tests/python/test_masters.py (fmpy and libcosim against the packaged FMU) in a venv
//! this test creates itself (`target/python-venv`, pinned fmpy and libcosimpy from PyPI).

mod support;

use std::path::Path;
use std::process::Command;

fn run(cmd: &mut Command) {
    let out = cmd.output().unwrap_or_else(|e| panic!("{cmd:?}: {e}"));
    assert!(out.status.success(), "{cmd:?} failed:\n{}\n{}", String::from_utf8_lossy(&out.stdout), String::from_utf8_lossy(&out.stderr));
}

#[test]
fn fmpy_and_libcosim_run_the_fmu_like_the_in_process_simulation() {
    let target = support::target_dir();
    let venv = target.join("python-venv");
    let python = venv.join("bin/python");
    if !python.is_file() {
        run(Command::new("python3").args(["-m", "venv"]).arg(&venv));
    }
    // pinned versions: the ones this suite was written against
    run(Command::new(&python).args([
        "-m",
        "pip",
        "install",
        "-q",
        "--disable-pip-version-check",
        "fmpy==0.3.32",
        "libcosimpy==0.0.6",
        "numpy<3",
        "pytest==8.3.4",
    ]));
    let fmu = support::default_fmu();
    check_with_masters(&python, &fmu, None);
    // The solid twin (coarse lofted mesh, sparse Craig–Bampton) in the same file format must
    // pass the same checks; its in-process reference reads the FMU's own reduced model.
    let dir = tempfile::tempdir().unwrap();
    let solid = dir.path().join("solid.fmu");
    run(Command::new(env!("CARGO_BIN_EXE_tibiafmu"))
        .args(["package", "--subject", "default", "--model", "solid", "--mesh-level", "0", "-o"])
        .arg(&solid));
    let reduced = dir.path().join("solid_reduced.json");
    let mut zip = zip::ZipArchive::new(std::fs::File::open(&solid).unwrap()).unwrap();
    let mut entry = zip.by_name(&format!("resources/{}", tibiafmu::package::RESOURCE_FILE)).unwrap();
    let mut text = String::new();
    std::io::Read::read_to_string(&mut entry, &mut text).unwrap();
    std::fs::write(&reduced, text).unwrap();
    check_with_masters(&python, &solid, Some(&reduced));
}

/// fmpy validation and simulation, libcosim, against `tibiafmu simulate` in process.
fn check_with_masters(python: &Path, fmu: &Path, reduced: Option<&Path>) {
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let loads = root.join("examples/data/gait2392_walk_tibia_r_joint_loads.csv");
    let dir = tempfile::tempdir().unwrap();
    let (foh, zoh) = (dir.path().join("ref_foh.csv"), dir.path().join("ref_zoh.csv"));
    for (hold, out) in [("first", &foh), ("zero", &zoh)] {
        let mut cmd = Command::new(env!("CARGO_BIN_EXE_tibiafmu"));
        cmd.args(["simulate", "--subject", "default", "--frame", "opensim-tibia", "--hold", hold, "--loads"])
            .arg(&loads)
            .arg("-o")
            .arg(out);
        if let Some(r) = reduced {
            cmd.arg("--reduced").arg(r);
        }
        run(&mut cmd);
    }
    let out = Command::new(python)
        .args(["-m", "pytest", "-q", "-p", "no:cacheprovider"])
        .arg(root.join("tests/python"))
        .env("TIBIAFMU_FMU", fmu)
        .env("TIBIAFMU_LOADS", &loads)
        .env("TIBIAFMU_REF_FOH", &foh)
        .env("TIBIAFMU_REF_ZOH", &zoh)
        .output()
        .unwrap();
    let text = format!("{}\n{}", String::from_utf8_lossy(&out.stdout), String::from_utf8_lossy(&out.stderr));
    println!("{text}");
    assert!(out.status.success(), "pytest failed on {}:\n{text}", fmu.display());
}
