//! Runs tests/python/test_masters.py (fmpy and libcosim against the packaged FMU) in a venv
//! this test creates itself (`target/python-venv`, pinned fmpy and libcosimpy from PyPI).

use crate::support;

use std::path::Path;
use std::process::Command;

use tibiafmu::cosim::Slave;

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
    let leg = leg_references(&target.join("test-fmus"));
    check_with_masters(&python, &fmu, "tibiafmu_beam", None, Some(&leg));
    // The solid twin (coarse lofted mesh, sparse Craig–Bampton) in the same file format must
    // pass the same checks; its in-process reference reads the FMU's own reduced model.
    let dir = tempfile::tempdir().unwrap();
    let solid = dir.path().join("solid.fmu");
    run(Command::new(env!("CARGO_BIN_EXE_tibiafmu"))
        .args(["package", "--subject", "default", "--model", "solid", "--mesh-level", "0", "-o"])
        .arg(&solid));
    let reduced = dir.path().join("solid_reduced.json");
    let mut zip = zip::ZipArchive::new(std::fs::File::open(&solid).unwrap()).unwrap();
    let mut entry = zip.by_name(&format!("resources/{}", tibiafmu::cosim::RESOURCE_FILE)).unwrap();
    let mut text = String::new();
    std::io::Read::read_to_string(&mut entry, &mut text).unwrap();
    std::fs::write(&reduced, text).unwrap();
    // it says it is the solid twin, not the beam
    let loaded = tibiafmu::fmi::LoadedFmu::open(&solid).unwrap();
    assert_eq!(loaded.md.model_identifier, "tibiafmu_solid");
    assert!(loaded.dir.join("binaries/linux64/tibiafmu_solid.so").is_file());
    assert_eq!(loaded.md.model_name, "tibiafmu solid default-adult-right-tibia");
    assert!(
        loaded.md.description.contains("solid (tetrahedral) twin") && !loaded.md.description.contains("beam"),
        "{}",
        loaded.md.description
    );
    let doc = support::check_documentation_units(&loaded);
    assert!(doc.contains("Solid twin: linear tetrahedra") && !doc.contains("Timoshenko"), "{doc}");
    check_with_masters(&python, &solid, "tibiafmu_solid", Some(&reduced), None);
    check_muscle_fmu(&python, dir.path());
}

/// The beam with its 42 muscle ports (the CLI's default) on the balanced walk: fmpy validates
/// it and runs it like the in-process simulation.
fn check_muscle_fmu(python: &Path, dir: &Path) {
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let data = root.join("examples/data");
    let (fmu, reduced, inputs, reference) =
        (dir.join("muscles.fmu"), dir.join("muscles.json"), dir.join("muscle_inputs.csv"), dir.join("muscle_ref.csv"));
    run(Command::new(env!("CARGO_BIN_EXE_tibiafmu")).args(["package", "--subject", "default", "-o"]).arg(&fmu));
    run(Command::new(env!("CARGO_BIN_EXE_tibiafmu")).args(["reduce", "--subject", "default", "-o"]).arg(&reduced));
    let (loads, muscles) = (data.join("gait2392_walk_tibia_r_joint_loads_check.csv"), data.join("gait2392_walk_tibia_r_muscle_forces.csv"));
    run(Command::new(env!("CARGO_BIN_EXE_tibiafmu"))
        .args(["simulate", "--frame", "opensim-tibia", "--hold", "zero", "--reduced"])
        .arg(&reduced)
        .arg("--loads")
        .arg(&loads)
        .arg("--muscles")
        .arg(&muscles)
        .arg("-o")
        .arg(&reference));
    // the FMU's inputs as the in-process run reads them, one column per input
    let rm = tibiafmu::reduction::ReducedModel::from_json(&std::fs::read_to_string(&reduced).unwrap()).unwrap();
    let table =
        tibiafmu::runtime::LoadTable::from_files(&loads, Some(&muscles), None, tibiafmu::runtime::LoadFrame::OpensimTibia, &rm.inputs)
            .unwrap();
    let mut csv = format!("t,{}\n", table.names.join(","));
    for (t, row) in table.time.iter().zip(&table.values) {
        csv.push_str(&format!("{t},{}\n", row.iter().map(|v| format!("{v:e}")).collect::<Vec<_>>().join(",")));
    }
    std::fs::write(&inputs, csv).unwrap();
    let out = Command::new(python)
        .args(["-m", "pytest", "-q", "-p", "no:cacheprovider"])
        .arg(root.join("tests/python/test_muscle_fmu.py"))
        .env("TIBIAFMU_MUSCLE_FMU", &fmu)
        .env("TIBIAFMU_MUSCLE_INPUTS", &inputs)
        .env("TIBIAFMU_MUSCLE_REF", &reference)
        .output()
        .unwrap();
    let text = format!("{}\n{}", String::from_utf8_lossy(&out.stdout), String::from_utf8_lossy(&out.stderr));
    println!("{text}");
    assert!(out.status.success(), "pytest failed on the muscle FMU:\n{text}");
}

/// fmpy validation and simulation, libcosim, against `tibiafmu simulate` in process (the FMU's
/// model identifier: `identifier`); with `leg` (FMU, inputs, reference) the leg FMU's tests
/// run too.
fn check_with_masters(
    python: &Path,
    fmu: &Path,
    identifier: &str,
    reduced: Option<&Path>,
    leg: Option<&(std::path::PathBuf, std::path::PathBuf, std::path::PathBuf)>,
) {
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
        match reduced {
            Some(r) => cmd.arg("--reduced").arg(r),
            // the test FMU is the joint-load beam (no muscle ports)
            None => cmd.arg("--no-muscles"),
        };
        run(&mut cmd);
    }
    let mut cmd = Command::new(python);
    cmd.args(["-m", "pytest", "-q", "-p", "no:cacheprovider"])
        .env("TIBIAFMU_FMU", fmu)
        .env("TIBIAFMU_MODEL_IDENTIFIER", identifier)
        .env("TIBIAFMU_LOADS", &loads)
        .env("TIBIAFMU_REF_FOH", &foh)
        .env("TIBIAFMU_REF_ZOH", &zoh);
    match leg {
        Some((leg_fmu, leg_inputs, leg_ref)) => {
            cmd.arg(root.join("tests/python/test_masters.py"))
                .arg(root.join("tests/python/test_leg_masters.py"))
                .env("TIBIAFMU_LEG_FMU", leg_fmu)
                .env("TIBIAFMU_LEG_INPUTS", leg_inputs)
                .env("TIBIAFMU_LEG_REF", leg_ref);
        }
        None => {
            cmd.arg(root.join("tests/python/test_masters.py"));
        }
    }
    let out = cmd.output().unwrap();
    let text = format!("{}\n{}", String::from_utf8_lossy(&out.stdout), String::from_utf8_lossy(&out.stderr));
    println!("{text}");
    assert!(out.status.success(), "pytest failed on {}:\n{text}", fmu.display());
}

/// The leg FMU, an input table (a 300 Hz shaker sine of 10 N and a 50 N knee force from
/// 20 ms, rows at every 0.2 ms step) and the in-process leg slave's gauge strains under it
/// with the inputs held over each step (what fmpy and libcosim do without derivatives).
fn leg_references(dir: &Path) -> (std::path::PathBuf, std::path::PathBuf, std::path::PathBuf) {
    let (fmu, res) = support::leg_fmu();
    let mut slave = tibiafmu::cosim::LegSlave::new(res.clone()).unwrap();
    let vars = slave.variables().to_vec();
    let vr = |n: &str| vars.iter().position(|v| v.name == n).unwrap();
    let outs: Vec<usize> = (0..vars.len()).filter(|&i| vars[i].name.ends_with(".axial")).collect();
    let (h, n) = (2e-4, 500);
    let u = |t: f64| [10.0 * (std::f64::consts::TAU * 300.0 * t).sin(), if t >= 0.02 { 50.0 } else { 0.0 }];
    let mut inputs = String::from("time,shaker.force,knee.force.x\n");
    let mut reference = format!("t,{}\n", outs.iter().map(|&i| vars[i].name.clone()).collect::<Vec<_>>().join(","));
    slave.initialize().unwrap();
    let row = |slave: &mut tibiafmu::cosim::LegSlave, t: f64| {
        let vals: Vec<String> = outs.iter().map(|&i| format!("{:e}", slave.get(i).unwrap())).collect();
        format!("{t:e},{}\n", vals.join(","))
    };
    reference.push_str(&row(&mut slave, 0.0));
    for k in 0..=n {
        let t = k as f64 * h;
        let [a, b] = u(t);
        inputs.push_str(&format!("{t:e},{a:e},{b:e}\n"));
        if k < n {
            slave.set(vr("shaker.force"), a).unwrap();
            slave.set(vr("knee.force.x"), b).unwrap();
            slave.do_step(h).unwrap();
            reference.push_str(&row(&mut slave, (k + 1) as f64 * h));
        }
    }
    let (pi, pr) = (dir.join("leg_inputs.csv"), dir.join("leg_ref.csv"));
    std::fs::create_dir_all(dir).unwrap();
    std::fs::write(&pi, inputs).unwrap();
    std::fs::write(&pr, reference).unwrap();
    (fmu, pi, pr)
}
