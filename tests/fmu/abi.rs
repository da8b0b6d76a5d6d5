//! The FMU through its C ABI, loaded with the libloading driver as any master would.

use crate::support;

use tibiafmu::fmi::types::*;
use tibiafmu::fmi::{DriverError, LoadedFmu};

fn open() -> LoadedFmu {
    LoadedFmu::open(&support::default_fmu()).unwrap()
}

#[test]
fn version_and_a_standard_run() {
    let fmu = open();
    assert_eq!(fmu.version(), ("2.0".to_string(), "default".to_string()));
    let inst = fmu.instantiate("a", false).unwrap();
    inst.setup_experiment(0.0, Some(1.0)).unwrap();
    inst.enter_initialization_mode().unwrap();
    inst.exit_initialization_mode().unwrap();
    let fy = fmu.vr("knee.force.y").unwrap();
    inst.set_real(&[fy], &[-1000.0]).unwrap();
    for k in 0..10 {
        inst.do_step(k as f64 * 1e-3, 1e-3).unwrap();
    }
    let ax = fmu.vr("anteromedial_midshaft.axial").unwrap();
    let mut v = [0.0];
    inst.get_real(&[ax], &mut v).unwrap();
    assert!(v[0] < -10.0 && v[0] > -1000.0, "compression in microstrain: {}", v[0]);
    assert!((inst.last_successful_time().unwrap() - 0.01).abs() < 1e-12);
    for (f, s) in inst.probe_other_functions() {
        let expect = match f {
            "fmi2CancelStep" => fmi2Error, // steps are synchronous: nothing to cancel
            "fmi2GetIntegerStatus" | "fmi2GetStringStatus" => fmi2Discard,
            _ => fmi2OK,
        };
        assert_eq!(s, expect, "{f}");
    }
    // fmi2CancelStep (last) was an illegal call: the instance is in the error state until reset
    assert!(inst.terminate().is_err());
    inst.reset().unwrap();
}

fn status(e: DriverError) -> fmi2Status {
    match e {
        DriverError::Status { status, .. } => status,
        other => panic!("expected a status error, got {other}"),
    }
}

#[test]
fn illegal_call_sequences_are_refused_and_logged() {
    let fmu = open();
    // each case: a fresh instance, calls up to the illegal one
    type Case = (&'static str, fn(&tibiafmu::fmi::Instance) -> Result<(), DriverError>);
    let cases: Vec<Case> = vec![
        ("fmi2DoStep", |i| i.do_step(0.0, 1e-3)),
        ("fmi2ExitInitializationMode", |i| i.exit_initialization_mode()),
        ("fmi2Terminate", |i| i.terminate()),
        ("fmi2GetReal", |i| i.get_real(&[0], &mut [0.0])),
        ("fmi2DoStep", |i| {
            i.enter_initialization_mode()?;
            i.do_step(0.0, 1e-3)
        }),
        ("fmi2SetupExperiment", |i| {
            i.enter_initialization_mode()?;
            i.exit_initialization_mode()?;
            i.setup_experiment(0.0, None)
        }),
        ("fmi2EnterInitializationMode", |i| {
            i.enter_initialization_mode()?;
            i.enter_initialization_mode()
        }),
        ("fmi2DoStep", |i| {
            i.enter_initialization_mode()?;
            i.exit_initialization_mode()?;
            i.terminate()?;
            i.do_step(0.0, 1e-3)
        }),
        ("fmi2SetReal", |i| {
            i.enter_initialization_mode()?;
            i.exit_initialization_mode()?;
            i.terminate()?;
            i.set_real(&[0], &[1.0])
        }),
    ];
    for (k, (function, run)) in cases.iter().enumerate() {
        let inst = fmu.instantiate(&format!("case{k}"), false).unwrap();
        let e = run(&inst).unwrap_err();
        assert_eq!(status(e), fmi2Error, "case {k}");
        let log = inst.messages().join("\n");
        assert!(log.contains(function) && log.contains("illegal call sequence"), "case {k}: {log}");
        // after fmi2Error only reset/free (and queries) are allowed: a step is refused...
        assert_eq!(status(inst.do_step(0.0, 1e-3).unwrap_err()), fmi2Error);
        // ...and reset brings the instance back to a usable state
        inst.reset().unwrap();
        inst.enter_initialization_mode().unwrap();
        inst.exit_initialization_mode().unwrap();
        inst.do_step(0.0, 1e-3).unwrap();
    }
}

#[test]
fn bad_arguments_are_refused_with_a_logged_reason() {
    let fmu = open();
    let started = |name: &str| {
        let i = fmu.instantiate(name, false).unwrap();
        i.enter_initialization_mode().unwrap();
        i.exit_initialization_mode().unwrap();
        i
    };
    let i = started("nan");
    let e = i.set_real(&[0], &[f64::NAN]).unwrap_err();
    assert!(e.to_string().contains("non-finite") && e.to_string().contains("knee.force.x"), "{e}");
    let i = started("inf");
    assert!(i.set_real(&[3], &[f64::INFINITY]).is_err());
    let i = started("zero step");
    assert!(i.do_step(0.0, 0.0).unwrap_err().to_string().contains("communicationStepSize must be positive"));
    let i = started("negative step");
    assert!(i.do_step(0.0, -1e-3).is_err());
    let i = started("wrong time");
    assert!(i.do_step(0.5, 1e-3).unwrap_err().to_string().contains("is not the FMU's time"));
    let i = started("output");
    let out = fmu.vr("anteromedial_midshaft.axial").unwrap();
    assert!(i.set_real(&[out], &[1.0]).unwrap_err().to_string().contains("cannot be set"));
    let i = started("unknown vr");
    assert!(i.get_real(&[100_000], &mut [0.0]).unwrap_err().to_string().contains("does not exist"));
    let i = started("damping range");
    let d = fmu.vr("damping_ratio").unwrap();
    assert!(i.set_real(&[d], &[1.5]).unwrap_err().to_string().contains("outside"));
    // NULL pointers with a non-zero count
    let i = started("null");
    let api_status = unsafe {
        let lib = libloading::Library::new(fmu.dir.join("binaries/linux64/tibiafmu_beam.so")).unwrap();
        let get: libloading::Symbol<unsafe extern "C" fn(fmi2Component, *const u32, usize, *mut f64) -> fmi2Status> =
            lib.get(b"fmi2GetReal\0").unwrap();
        get(i.raw(), std::ptr::null(), 1, std::ptr::null_mut())
    };
    assert_eq!(api_status, fmi2Error);
    assert!(i.messages().iter().any(|m| m.contains("NULL")));
}

#[test]
fn missing_or_corrupt_resources_and_wrong_guid_give_null() {
    let fmu = open();
    let e = fmu.instantiate_with(
        "g",
        "{00000000-0000-0000-0000-000000000000}",
        &format!("file://{}", fmu.dir.join("resources").display()),
        false,
    );
    let Err(DriverError::Instantiate { log }) = e else { panic!("wrong GUID accepted") };
    assert!(log.iter().any(|m| m.contains("GUID")), "{log:?}");
    let e = fmu.instantiate_with("r", &fmu.md.guid, "file:///nonexistent/resources", false);
    let Err(DriverError::Instantiate { log }) = e else { panic!("missing resources accepted") };
    assert!(log.iter().any(|m| m.contains("cannot read the reduced model")), "{log:?}");
    // a corrupt resource
    let dir = tempfile::tempdir().unwrap();
    std::fs::write(dir.path().join("reduced.json"), "{\"format\": \"tibiafmu-reduced\", \"version\": 1}").unwrap();
    let e = fmu.instantiate_with("c", &fmu.md.guid, &format!("file://{}", dir.path().display()), false);
    let Err(DriverError::Instantiate { log }) = e else { panic!("corrupt resources accepted") };
    assert!(log.iter().any(|m| m.contains("corrupt reduced model")), "{log:?}");
    // the URI forms masters pass, percent-encoded included
    let res = fmu.dir.join("resources");
    let enc = res.display().to_string().replace(' ', "%20");
    for uri in [
        format!("file:{}", res.display()),
        format!("file://{enc}"),
        format!("file:///{}/", enc.trim_start_matches('/')),
        format!("file://localhost{enc}"),
    ] {
        fmu.instantiate_with("u", &fmu.md.guid, &uri, false).unwrap_or_else(|e| panic!("{uri}: {e}"));
    }
}

fn run_steps(inst: &tibiafmu::fmi::Instance, fmu: &LoadedFmu, t0: f64, n: usize) -> Vec<f64> {
    let inputs: Vec<u32> = (0..12).collect();
    let outs: Vec<u32> =
        fmu.md.variables.iter().filter(|v| v.causality == model_description::Causality::Output).map(|v| v.value_reference).collect();
    let mut y = vec![0.0; outs.len()];
    let mut all = Vec::new();
    for k in 0..n {
        let t = t0 + k as f64 * 1e-3;
        let u: Vec<f64> = (0..12).map(|j| 300.0 * ((j as f64 + 1.0) * 7.0 * t).sin()).collect();
        inst.set_real(&inputs, &u).unwrap();
        inst.do_step(t, 1e-3).unwrap();
        inst.get_real(&outs, &mut y).unwrap();
        all.extend_from_slice(&y);
    }
    all
}

#[test]
fn fmu_state_round_trips_replay_bit_identically() {
    let fmu = open();
    let a = fmu.instantiate("a", false).unwrap();
    a.enter_initialization_mode().unwrap();
    a.exit_initialization_mode().unwrap();
    run_steps(&a, &fmu, 0.0, 50);
    let state = a.get_state().unwrap();
    let bytes = a.serialize_state(&state).unwrap();
    assert_eq!(&bytes[..8], b"TIBIAFMU");
    let first = run_steps(&a, &fmu, 0.05, 50);
    // back in time on the same instance
    a.set_state(&state).unwrap();
    let again = run_steps(&a, &fmu, 0.05, 50);
    assert!(first.iter().zip(&again).all(|(x, y)| x.to_bits() == y.to_bits()), "get/set replay");
    // into another instance through serialisation
    let b = fmu.instantiate("b", false).unwrap();
    b.enter_initialization_mode().unwrap();
    b.exit_initialization_mode().unwrap();
    let s2 = b.deserialize_state(&bytes).unwrap();
    b.set_state(&s2).unwrap();
    let other = run_steps(&b, &fmu, 0.05, 50);
    assert!(first.iter().zip(&other).all(|(x, y)| x.to_bits() == y.to_bits()), "serialised replay in another instance");
    a.free_state(state).unwrap();
    b.free_state(s2).unwrap();
    // a corrupt blob is refused
    let mut bad = bytes.clone();
    bad[0] = b'X';
    assert!(b.deserialize_state(&bad).unwrap_err().to_string().contains("magic"));
    assert!(b.deserialize_state(&bytes[..bytes.len() - 8]).is_err());
}

#[test]
fn two_instances_on_two_threads_match_one() {
    let fmu = open();
    let single = {
        let i = fmu.instantiate("single", false).unwrap();
        i.enter_initialization_mode().unwrap();
        i.exit_initialization_mode().unwrap();
        run_steps(&i, &fmu, 0.0, 300)
    };
    let results: Vec<Vec<f64>> = std::thread::scope(|s| {
        let hs: Vec<_> = (0..2)
            .map(|k| {
                let fmu = &fmu;
                s.spawn(move || {
                    let i = fmu.instantiate(&format!("thread{k}"), false).unwrap();
                    i.enter_initialization_mode().unwrap();
                    i.exit_initialization_mode().unwrap();
                    run_steps(&i, fmu, 0.0, 300)
                })
            })
            .collect();
        hs.into_iter().map(|h| h.join().unwrap()).collect()
    });
    for r in results {
        assert!(r.iter().zip(&single).all(|(x, y)| x.to_bits() == y.to_bits()));
    }
}

#[test]
fn directional_derivatives_and_output_derivatives_are_exact() {
    let fmu = open();
    let i = fmu.instantiate("d", false).unwrap();
    i.enter_initialization_mode().unwrap();
    i.exit_initialization_mode().unwrap();
    run_steps(&i, &fmu, 0.0, 20);
    let acc = fmu.vr("medial_malleolus.acceleration.x").unwrap();
    let strain = fmu.vr("anteromedial_midshaft.axial").unwrap();
    let fx = fmu.vr("knee.force.x").unwrap();
    // linear system: ∂a/∂u from a finite difference of SetReal equals the directional
    // derivative to round-off (1e-7 relative: the difference of two O(1e3) accelerations)
    let mut base = [0.0];
    i.get_real(&[acc], &mut base).unwrap();
    let mut u0 = [0.0];
    i.get_real(&[fx], &mut u0).unwrap();
    i.set_real(&[fx], &[u0[0] + 1.0]).unwrap();
    let mut bumped = [0.0];
    i.get_real(&[acc], &mut bumped).unwrap();
    i.set_real(&[fx], &[u0[0]]).unwrap();
    let mut dd = [0.0, 0.0];
    i.directional_derivative(&[acc, strain], &[fx], &[1.0], &mut dd).unwrap();
    assert!((dd[0] - (bumped[0] - base[0])).abs() < 1e-7 * dd[0].abs().max(1.0), "{} vs {}", dd[0], bumped[0] - base[0]);
    assert_eq!(dd[1], 0.0, "strains do not feed through");
    // output derivative of a strain vs its change over a tiny step with held inputs
    let mut d = [0.0];
    i.get_real_output_derivatives(&[strain], &[1], &mut d).unwrap();
    let mut s0 = [0.0];
    i.get_real(&[strain], &mut s0).unwrap();
    let t = i.last_successful_time().unwrap();
    i.do_step(t, 1e-8).unwrap();
    let mut s1 = [0.0];
    i.get_real(&[strain], &mut s1).unwrap();
    let fd = (s1[0] - s0[0]) / 1e-8;
    assert!((fd - d[0]).abs() < 1e-3 * d[0].abs().max(1.0), "{fd} vs {}", d[0]);
}

#[test]
fn logging_follows_set_debug_logging() {
    let fmu = open();
    let events = |i: &tibiafmu::fmi::Instance| i.messages().iter().filter(|m| m.contains("logEvents")).count();
    // logging off: no events, but errors are still reported
    let i = fmu.instantiate("quiet", false).unwrap();
    i.enter_initialization_mode().unwrap();
    assert_eq!(events(&i), 0);
    // on, errors only: still no events
    i.set_debug_logging(true, &["logStatusError"]).unwrap();
    i.exit_initialization_mode().unwrap();
    assert_eq!(events(&i), 0);
    // on for events
    i.set_debug_logging(true, &["logEvents"]).unwrap();
    i.terminate().unwrap();
    assert_eq!(events(&i), 1, "{:?}", i.messages());
    // all categories with an empty list; an unknown category is an error that names it
    i.reset().unwrap();
    assert_eq!(events(&i), 2);
    let e = i.set_debug_logging(true, &["logFoo"]).unwrap_err().to_string();
    assert!(e.contains("unknown log category `logFoo`"), "{e}");
    // user text is passed as the argument of "%s", never as the format: a category name full
    // of conversions (a %n would write through a garbage pointer) arrives verbatim
    let j = fmu.instantiate("pct", false).unwrap();
    assert!(j.set_debug_logging(true, &["log%s%n%x"]).is_err());
    assert!(j.messages().iter().any(|m| m.contains("unknown log category `log%s%n%x`")), "{:?}", j.messages());
}

#[test]
fn the_beam_fmu_says_it_is_the_beam_and_documents_every_unit() {
    let fmu = open();
    assert_eq!(fmu.md.model_identifier, "tibiafmu_beam");
    assert!(fmu.dir.join("binaries/linux64/tibiafmu_beam.so").is_file());
    assert_eq!(fmu.md.model_name, "tibiafmu default-adult-right-tibia");
    assert!(fmu.md.description.contains("Timoshenko beam"), "{}", fmu.md.description);
    let doc = support::check_documentation_units(&fmu);
    assert!(doc.contains("Timoshenko beam, 1 element(s) per segment") && !doc.contains("solid"), "{doc}");
    let unit = |name: &str| {
        let vr = fmu.vr(name).unwrap();
        doc.lines().find(|l| l.starts_with(&format!("<tr><td>{vr}</td>"))).unwrap().split("</td><td>").nth(4).unwrap().to_string()
    };
    for (name, u) in [
        ("knee.force.x", "N"),
        ("ankle.moment.z", "N.m"),
        ("damping_ratio", "1"),
        ("anteromedial_midshaft.shear_max", "ustrain"),
        ("medial_malleolus.acceleration.x", "m/s2"),
        ("knee.displacement.x", "m"),
        ("knee.rotation.z", "rad"),
    ] {
        assert_eq!(unit(name), u, "{name}");
    }
}

#[test]
fn failed_packaging_leaves_no_file() {
    let s = tibiafmu::subject::default_subject();
    let rm = tibiafmu::reduction::reduce(&s, &tibiafmu::reduction::ReductionSettings::for_subject(&s)).unwrap();
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("tibia.fmu");
    let e = tibiafmu::fmi::package(&rm.to_json(), std::path::Path::new("/nonexistent/libtibiafmu_fmu.so"), &out).unwrap_err();
    assert!(e.to_string().contains("/nonexistent/libtibiafmu_fmu.so"), "{e}");
    assert_eq!(std::fs::read_dir(dir.path()).unwrap().count(), 0, "nothing written, not even a temporary file");
    // a good packaging replaces an existing file in one step and leaves nothing else
    std::fs::write(&out, b"old").unwrap();
    tibiafmu::fmi::package(&rm.to_json(), &support::fmu_library(), &out).unwrap();
    assert_eq!(std::fs::read_dir(dir.path()).unwrap().count(), 1);
    assert!(LoadedFmu::open(&out).is_ok());
    // the CLI reports the package
    let o = std::process::Command::new(env!("CARGO_BIN_EXE_tibiafmu"))
        .args(["package", "--subject", "default", "--library"])
        .arg(support::fmu_library())
        .arg("-o")
        .arg(&out)
        .arg("--json")
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let v: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    // knee and ankle (12) and the 42 gait2392 muscle points (3 each); the basis grows by their
    // attachment vectors
    assert_eq!(v["inputs"], 12 + 3 * 42);
    assert_eq!(v["model_identifier"], "tibiafmu_beam");
    assert!(v["guid"].as_str().unwrap().starts_with('{'));
    let o = std::process::Command::new(env!("CARGO_BIN_EXE_tibiafmu"))
        .args(["package", "--subject", "default", "--no-muscles", "--library"])
        .arg(support::fmu_library())
        .arg("-o")
        .arg(&out)
        .arg("--json")
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let joints_only: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    assert_eq!(joints_only["inputs"], 12, "--no-muscles keeps the joint-load FMU");
    assert!(joints_only["modal_coordinates"].as_u64() < v["modal_coordinates"].as_u64(), "{joints_only} {v}");
}

#[test]
fn start_in_equilibrium_through_the_abi() {
    // A fixed Boolean parameter: set before initialization ends, refused after; with it the
    // run starts at the static deflection under the initial loads and does not ring.
    let fmu = open();
    let (flag, fy, ax) =
        (fmu.vr("start_in_equilibrium").unwrap(), fmu.vr("knee.force.y").unwrap(), fmu.vr("anteromedial_midshaft.axial").unwrap());
    let v = fmu.md.variable("start_in_equilibrium").unwrap();
    assert_eq!(v.variability, model_description::Variability::Fixed);
    assert_eq!((v.variable_type, v.start), (model_description::VariableType::Boolean, Some(0.0)));
    assert_eq!((v.min, v.max, v.declared_type.as_deref()), (None, None, None));
    let i = fmu.instantiate("eq", false).unwrap();
    // a Boolean is neither read nor set as a Real (0.5 used to be accepted)
    let e = i.set_real(&[flag], &[0.5]).unwrap_err().to_string();
    assert!(e.contains("`start_in_equilibrium` is a Boolean"), "{e}");
    i.reset().unwrap();
    i.enter_initialization_mode().unwrap();
    assert!(i.get_real(&[flag], &mut [0.0]).unwrap_err().to_string().contains("is a Boolean"));
    i.reset().unwrap();
    let mut b = [true];
    i.enter_initialization_mode().unwrap();
    i.get_boolean(&[flag], &mut b).unwrap();
    assert!(!b[0], "starts false");
    i.reset().unwrap();
    // and a Real is not a Boolean
    assert!(i.set_boolean(&[fy], &[true]).unwrap_err().to_string().contains("is not a Boolean"));
    i.reset().unwrap();
    i.set_boolean(&[flag], &[true]).unwrap();
    i.enter_initialization_mode().unwrap();
    i.set_real(&[fy], &[-1500.0]).unwrap();
    i.exit_initialization_mode().unwrap();
    let mut s0 = [0.0];
    i.get_real(&[ax], &mut s0).unwrap();
    assert!(s0[0] < -10.0, "already strained at t0: {}", s0[0]);
    for k in 0..50 {
        i.do_step(k as f64 * 1e-3, 1e-3).unwrap();
    }
    let mut s1 = [0.0];
    i.get_real(&[ax], &mut s1).unwrap();
    assert!((s1[0] - s0[0]).abs() <= 1e-9 * s0[0].abs(), "{} vs {}", s1[0], s0[0]);
    i.get_boolean(&[flag], &mut b).unwrap();
    assert!(b[0]);
    let e = i.set_boolean(&[flag], &[false]).unwrap_err().to_string();
    assert!(e.contains("fixed"), "{e}");
}

#[test]
fn the_library_exports_exactly_the_34_fmi_functions() {
    // A master resolves all 34 functions of an FMI 2.0 CS FMU at load time; nothing else
    // should leak into the dynamic symbol table (nm comes with gcc's binutils).
    let out =
        std::process::Command::new("nm").args(["-D", "--defined-only"]).arg(support::fmu_library()).output().expect("nm (binutils) runs");
    let text = String::from_utf8_lossy(&out.stdout);
    let mut names: Vec<&str> = text.lines().filter(|l| l.contains(" T ")).filter_map(|l| l.split_whitespace().last()).collect();
    names.sort();
    assert_eq!(names.len(), 34, "{names:?}");
    assert!(names.iter().all(|n| n.starts_with("fmi2")), "{names:?}");
    for f in [
        "fmi2Instantiate",
        "fmi2DoStep",
        "fmi2GetFMUstate",
        "fmi2DeSerializeFMUstate",
        "fmi2GetDirectionalDerivative",
        "fmi2SetRealInputDerivatives",
        "fmi2GetStringStatus",
        "fmi2CancelStep",
    ] {
        assert!(names.contains(&f), "{f} missing");
    }
}

/// All output value references of an FMU, and their values now (`None`: refused).
fn outputs(fmu: &LoadedFmu, inst: &tibiafmu::fmi::Instance) -> Vec<Option<f64>> {
    let outs = fmu.md.variables.iter().filter(|v| v.causality == model_description::Causality::Output);
    outs.map(|v| {
        let mut y = [0.0];
        inst.get_real(&[v.value_reference], &mut y).ok().map(|_| y[0])
    })
    .collect()
}

/// The instance's current FMU state as bytes (GetFMUstate, serialise, free).
fn blob(inst: &tibiafmu::fmi::Instance) -> Vec<u8> {
    let s = inst.get_state().unwrap();
    let b = inst.serialize_state(&s).unwrap();
    inst.free_state(s).unwrap();
    b
}

#[test]
fn a_saved_state_recovers_the_instance_from_the_error_state() {
    // FMI 2.0: after fmi2Error a master may restart from an FMU state saved before; the state
    // functions are allowed in the error state. A state taken after initialization brings the
    // instance back to stepComplete, one taken before it back to instantiated.
    let fmu = open();
    let (fy, ax) = (fmu.vr("knee.force.y").unwrap(), fmu.vr("anteromedial_midshaft.axial").unwrap());
    let i = fmu.instantiate("recover", true).unwrap();
    let unstarted = i.get_state().unwrap();
    i.setup_experiment(0.0, None).unwrap();
    i.enter_initialization_mode().unwrap();
    i.exit_initialization_mode().unwrap();
    i.set_real(&[fy], &[-1000.0]).unwrap();
    let s = i.get_state().unwrap();
    i.do_step(0.0, 1e-3).unwrap();
    let mut first = [0.0];
    i.get_real(&[ax], &mut first).unwrap();
    // the issue's reproducer: a step at the wrong time puts the instance in the error state
    assert_eq!(status(i.do_step(5.0, 1e-3).unwrap_err()), fmi2Error);
    assert_eq!(status(i.do_step(1e-3, 1e-3).unwrap_err()), fmi2Error, "in the error state");
    // every state function works there
    let bytes = i.serialize_state(&s).unwrap();
    let copy = i.deserialize_state(&bytes).unwrap();
    let in_error = i.get_state().unwrap();
    i.set_state(&s).unwrap();
    let log = i.messages().join("\n");
    assert!(log.contains("fmi2SetFMUstate") && log.contains("stepComplete") && log.contains("error"), "{log}");
    // restored: the same step again, bit-identically
    i.do_step(0.0, 1e-3).unwrap();
    let mut again = [0.0];
    i.get_real(&[ax], &mut again).unwrap();
    assert_eq!(again[0].to_bits(), first[0].to_bits());
    // a deserialised copy restores the same way
    assert!(i.do_step(7.0, 1e-3).is_err());
    i.set_state(&copy).unwrap();
    i.do_step(0.0, 1e-3).unwrap();
    i.get_real(&[ax], &mut again).unwrap();
    assert_eq!(again[0].to_bits(), first[0].to_bits());
    // a refusal leaves the model as it was, so a state taken in the error state is one after
    // the first step
    i.set_state(&in_error).unwrap();
    i.do_step(1e-3, 1e-3).unwrap();
    // a state taken before initialization: back to instantiated, ready to initialise
    i.set_state(&unstarted).unwrap();
    assert!(i.messages().last().unwrap().contains("instantiated"), "{:?}", i.messages().last());
    i.enter_initialization_mode().unwrap();
    i.exit_initialization_mode().unwrap();
    i.do_step(0.0, 1e-3).unwrap();
    for st in [unstarted, s, copy, in_error] {
        i.free_state(st).unwrap();
    }
}

#[test]
fn fmu_states_belong_to_their_instance() {
    // An FMU state is memory of the instance that made it (freed with it by fmi2FreeInstance):
    // another instance refuses it instead of reading memory it does not own; serialisation is
    // how a state travels between instances.
    let fmu = open();
    let a = fmu.instantiate("a", false).unwrap();
    let b = fmu.instantiate("b", false).unwrap();
    let s = a.get_state().unwrap();
    let e = b.set_state(&s).unwrap_err().to_string();
    assert!(e.contains("not an FMU state of this instance"), "{e}");
    let moved = b.deserialize_state(&a.serialize_state(&s).unwrap()).unwrap();
    b.reset().unwrap();
    b.set_state(&moved).unwrap();
    a.free_state(s).unwrap();
    b.free_state(moved).unwrap();
}

/// The beam's reduced model relabelled as the solid twin's (the same modal data; the
/// settings say which body), packaged: the solid's slave through the ABI without meshing.
fn solid_fmu() -> LoadedFmu {
    let s = tibiafmu::subject::default_subject();
    let mut rm = tibiafmu::reduction::reduce(&s, &tibiafmu::reduction::ReductionSettings::for_subject(&s)).unwrap();
    let mesh = tibiafmu::solid::LoftOptions::level(0);
    rm.settings.solid = Some(tibiafmu::reduction::SolidSettings { mesh, coupling: tibiafmu::solid::Coupling::Rigid, mesh_file: None });
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("solid.fmu");
    tibiafmu::fmi::package(&rm.to_json(), &support::fmu_library(), &path).unwrap();
    let fmu = LoadedFmu::open(&path).unwrap();
    assert_eq!(fmu.md.model_identifier, "tibiafmu_solid");
    fmu
}

#[test]
fn a_step_to_non_finite_outputs_is_refused_and_leaves_the_state() {
    // A knee force of 1e200 N is a finite number SetReal accepts; the step it drives overflows.
    // fmi2DoStep returns fmi2Error with a log naming what became non-finite, the state stays
    // as it was, and no output read afterwards is non-finite.
    for fmu in [open(), solid_fmu()] {
        let id = fmu.md.model_identifier.clone();
        let fy = fmu.vr("knee.force.y").unwrap();
        let i = fmu.instantiate("huge", false).unwrap();
        i.enter_initialization_mode().unwrap();
        i.exit_initialization_mode().unwrap();
        i.set_real(&[fy], &[-1000.0]).unwrap();
        i.do_step(0.0, 1e-3).unwrap();
        let strained = outputs(&fmu, &i);
        i.set_real(&[fy], &[1e200]).unwrap();
        let before = blob(&i);
        let e = i.do_step(1e-3, 1e-3).unwrap_err();
        let text = e.to_string();
        assert_eq!(status(e), fmi2Error, "{id}");
        assert!(text.contains("not finite") && text.contains("state is unchanged"), "{id}: {text}");
        assert_eq!(blob(&i), before, "{id}: the state after the refused step");
        let now = outputs(&fmu, &i);
        assert!(now.iter().flatten().all(|y| y.is_finite()), "{id}: {now:?}");
        // the strains depend on the state only: as after the first step
        let ax = fmu
            .md
            .variables
            .iter()
            .filter(|v| v.causality == model_description::Causality::Output)
            .position(|v| v.name.ends_with(".axial"));
        assert_eq!(now[ax.unwrap()], strained[ax.unwrap()], "{id}");
    }
}

#[test]
fn directional_derivatives_check_every_value_reference() {
    let fmu = open();
    let i = fmu.instantiate("dd", false).unwrap();
    i.enter_initialization_mode().unwrap();
    i.exit_initialization_mode().unwrap();
    let (ax, fx) = (fmu.vr("anteromedial_midshaft.axial").unwrap(), fmu.vr("knee.force.x").unwrap());
    // no knowns: the unknowns still have to exist
    let e = i.directional_derivative(&[4_000_000_000], &[], &[], &mut [0.0]).unwrap_err().to_string();
    assert!(e.contains("value reference 4000000000 does not exist"), "{e}");
    let i = fmu.instantiate("dd2", false).unwrap();
    i.enter_initialization_mode().unwrap();
    // no unknowns: the knowns still have to be inputs
    let e = i.directional_derivative(&[], &[4_000_000_000], &[1.0], &mut []).unwrap_err().to_string();
    assert!(e.contains("value reference 4000000000 does not exist"), "{e}");
    let i = fmu.instantiate("dd3", false).unwrap();
    i.enter_initialization_mode().unwrap();
    let mut d = [f64::NAN];
    i.directional_derivative(&[ax], &[], &[], &mut d).unwrap();
    assert_eq!(d[0], 0.0, "an empty sum");
    let e = i.directional_derivative(&[ax], &[fx], &[f64::NAN], &mut d).unwrap_err().to_string();
    assert!(e.contains("non-finite value NaN for `knee.force.x`"), "{e}");
}

#[test]
fn a_deserialised_state_is_checked_like_set_real() {
    // SetReal caps damping_ratio at 0.99; a blob carrying 0.995 must be refused the same way
    // (the damping ratio is the blob's second value, after the time: 20 bytes of header for a
    // model with two sizes, then 8 bytes per value)
    let fmu = open();
    let i = fmu.instantiate("blob", false).unwrap();
    i.enter_initialization_mode().unwrap();
    i.exit_initialization_mode().unwrap();
    let good = blob(&i);
    let zeta = |b: &[u8]| f64::from_le_bytes(b[28..36].try_into().unwrap());
    assert_eq!(zeta(&good), fmu.md.variable("damping_ratio").unwrap().start.unwrap());
    let mut bad = good.clone();
    bad[28..36].copy_from_slice(&0.995f64.to_le_bytes());
    let e = i.deserialize_state(&bad).unwrap_err().to_string();
    assert!(e.contains("damping_ratio") && e.contains("0.995") && e.contains("0.99]"), "{e}");
    let i = fmu.instantiate("blob2", false).unwrap();
    bad[28..36].copy_from_slice(&0.99f64.to_le_bytes());
    let s = i.deserialize_state(&bad).unwrap();
    i.set_state(&s).unwrap();
    let mut z = [0.0];
    i.get_real(&[fmu.vr("damping_ratio").unwrap()], &mut z).unwrap();
    assert_eq!(z[0], 0.99);
    i.free_state(s).unwrap();
}

/// `fmi2Instantiate` called directly, with a NULL or given instance name and no logger.
fn instantiate_raw(fmu: &LoadedFmu, name: Option<&std::ffi::CStr>) -> bool {
    let lib = unsafe { libloading::Library::new(fmu.dir.join("binaries/linux64/tibiafmu_beam.so")).unwrap() };
    type Inst = unsafe extern "C" fn(
        fmi2String,
        fmi2Type,
        fmi2String,
        fmi2String,
        *const fmi2CallbackFunctions,
        fmi2Boolean,
        fmi2Boolean,
    ) -> fmi2Component;
    let inst: libloading::Symbol<Inst> = unsafe { lib.get(b"fmi2Instantiate\0").unwrap() };
    let free: libloading::Symbol<unsafe extern "C" fn(fmi2Component)> = unsafe { lib.get(b"fmi2FreeInstance\0").unwrap() };
    let cb = fmi2CallbackFunctions {
        logger: None,
        allocateMemory: None,
        freeMemory: None,
        stepFinished: None,
        componentEnvironment: std::ptr::null_mut(),
    };
    let guid = std::ffi::CString::new(fmu.md.guid.clone()).unwrap();
    let uri = std::ffi::CString::new(format!("file://{}", fmu.dir.join("resources").display())).unwrap();
    let c = unsafe {
        inst(name.map_or(std::ptr::null(), |n| n.as_ptr()), fmi2CoSimulation, guid.as_ptr(), uri.as_ptr(), &cb, fmi2False, fmi2False)
    };
    unsafe { free(c) };
    !c.is_null()
}

#[test]
fn any_instance_name_with_a_visible_character_is_accepted() {
    // FMI 2.0: instanceName is not NULL and has at least one character that is not white space
    let fmu = open();
    for name in ["?", "a b", "%s%n", "tibia[1]"] {
        fmu.instantiate(name, false).unwrap_or_else(|e| panic!("`{name}`: {e}"));
    }
    for name in ["", "   ", "\t\n"] {
        let Err(DriverError::Instantiate { log }) = fmu.instantiate(name, false) else { panic!("`{name}` accepted") };
        assert!(log.iter().any(|m| m.contains("instanceName")), "{log:?}");
    }
    assert!(instantiate_raw(&fmu, Some(c"?")));
    assert!(!instantiate_raw(&fmu, None), "NULL instanceName");
}

/// Instantiates with `resources` as the resource directory, on a thread: `Err` with the log,
/// or a panic if fmi2Instantiate does not return within 20 s.
fn instantiate_from(fmu: &LoadedFmu, resources: &std::path::Path) -> Result<(), Vec<String>> {
    let (tx, rx) = std::sync::mpsc::channel();
    let (guid, uri) = (fmu.md.guid.clone(), format!("file://{}", resources.display()));
    let dir = fmu.dir.clone();
    std::thread::spawn(move || {
        let fmu = LoadedFmu::open_dir(&dir).unwrap();
        let r = fmu.instantiate_with("hostile", &guid, &uri, false).map(|_| ()).map_err(|e| match e {
            DriverError::Instantiate { log } => log,
            other => vec![other.to_string()],
        });
        tx.send(r).ok();
    });
    rx.recv_timeout(std::time::Duration::from_secs(20)).expect("fmi2Instantiate blocked (read a FIFO or a device without bound)")
}

#[test]
fn hostile_resource_files_are_refused_without_blocking_or_reading_without_bound() {
    let fmu = open();
    let refused = |dir: &std::path::Path, want: &str| {
        let log = instantiate_from(&fmu, dir).expect_err("instantiated from a hostile resource").join("\n");
        assert!(log.contains("reduced.json") && log.contains(want), "{want}: {log}");
    };
    // a FIFO nobody writes to: opening it for reading would wait for a writer forever
    let fifo = tempfile::tempdir().unwrap();
    let path = std::ffi::CString::new(fifo.path().join("reduced.json").to_str().unwrap()).unwrap();
    assert_eq!(unsafe { libc::mkfifo(path.as_ptr(), 0o600) }, 0);
    refused(fifo.path(), "not a regular file");
    // a symlink to /dev/zero: an endless stream of NUL bytes
    let zero = tempfile::tempdir().unwrap();
    std::os::unix::fs::symlink("/dev/zero", zero.path().join("reduced.json")).unwrap();
    refused(zero.path(), "not a regular file");
    // a directory
    let d = tempfile::tempdir().unwrap();
    std::fs::create_dir(d.path().join("reduced.json")).unwrap();
    refused(d.path(), "not a regular file");
    // a regular file above the size limit (sparse: no disk used)
    let big = tempfile::tempdir().unwrap();
    std::fs::File::create(big.path().join("reduced.json")).unwrap().set_len(tibiafmu::cosim::RESOURCE_LIMIT + 1).unwrap();
    refused(big.path(), "larger than");
    // a symlink to the real resource is a regular file
    let link = tempfile::tempdir().unwrap();
    std::os::unix::fs::symlink(fmu.dir.join("resources/reduced.json"), link.path().join("reduced.json")).unwrap();
    instantiate_from(&fmu, link.path()).unwrap();
}
