//! The leg variant of the FMU through its C ABI (the libloading driver as master): the
//! time-domain response reproduces the frequency-domain FRF of the same reduced leg, tunable
//! parameters change the response as the FRF says, invalid laws are refused with fmi2Error.

use crate::support;

use nalgebra::{Complex, DMatrix};
use tibiafmu::fmi::{Instance, LoadedFmu};
use tibiafmu::leg::coefficients;
use tibiafmu::leg::LegResource;
use tibiafmu::viscoelastic::LegRun;

type C = Complex<f64>;

/// Drive-point accelerance of the resource's reduced arrays, solved in the frequency domain
/// (`−ω² s·D(jω)⁻¹ b`, `D = Σ c_g(jω) A_g`): independent of the FMU's state space.
fn frf(res: &LegResource, run: &LegRun, f_hz: &[f64]) -> Vec<f64> {
    let a = res.array_matrices();
    let k = res.inputs.iter().position(|n| n == "shaker.force").unwrap();
    let b = DMatrix::from_fn(res.size, 1, |i, _| C::new(res.input_columns[k][i], 0.0));
    let s = &res.sensor_rows[0];
    f_hz.iter()
        .map(|&f| {
            let w = std::f64::consts::TAU * f;
            let c = coefficients(run, C::new(0.0, w));
            let d = DMatrix::from_fn(res.size, res.size, |i, j| (0..8).map(|g| c[g] * a[g][(i, j)]).sum::<C>());
            let u = d.lu().solve(&b).unwrap();
            ((0..res.size).map(|i| u[(i, 0)] * s[i]).sum::<C>() * (-(w * w))).norm()
        })
        .collect()
}

/// Steady-state amplitude of `drive_point.acceleration` under a unit sine of `f` on
/// `shaker.force`, through the ABI (h = 50 µs, input slopes so the sine is linear between
/// samples, exactly integrated): least-squares fit over the last 50 ms after `settle` s.
fn stepped_sine(fmu: &LoadedFmu, inst: &Instance, f: f64, settle: f64) -> f64 {
    let (u, y, h) = (fmu.vr("shaker.force").unwrap(), fmu.vr("drive_point.acceleration").unwrap(), 5e-5);
    let w = std::f64::consts::TAU * f;
    let (mut ss, mut sc, mut cc, mut ys, mut yc) = (0.0, 0.0, 0.0, 0.0, 0.0);
    let t0 = inst.last_successful_time().unwrap_or(0.0);
    let mut v = [0.0];
    let steps = ((settle + 0.05) / h).round() as usize;
    for k in 0..steps {
        let t = t0 + k as f64 * h;
        inst.set_real(&[u], &[(w * (t - t0)).sin()]).unwrap();
        inst.set_real_input_derivatives(&[u], &[1], &[((w * (t + h - t0)).sin() - (w * (t - t0)).sin()) / h]).unwrap();
        inst.do_step(t, h).unwrap();
        if k as f64 * h > settle {
            inst.get_real(&[y], &mut v).unwrap();
            let (s, c) = (w * (t + h - t0)).sin_cos();
            ss += s * s;
            sc += s * c;
            cc += c * c;
            ys += v[0] * s;
            yc += v[0] * c;
        }
    }
    let det = ss * cc - sc * sc;
    let (p, q) = ((ys * cc - yc * sc) / det, (yc * ss - ys * sc) / det);
    (p * p + q * q).sqrt()
}

#[test]
fn time_domain_through_the_abi_reproduces_the_frf_and_parameters_retune_it() {
    // The leg FMU's tolerances: peak frequency within 1 %, amplitudes (and so the peak's)
    // within 3 %. The FMU steps its state space exactly, so the only differences are the
    // 50 ms fit window and a transient not fully decayed after 100 ms.
    let (path, res) = support::leg_fmu();
    let fmu = LoadedFmu::open(&path).unwrap();
    let run = res.defaults.run().unwrap();
    let fine: Vec<f64> = (20..=1000).map(|f| f as f64).collect();
    let a = frf(&res, &run, &fine);
    let amax = a.iter().cloned().fold(0.0, f64::max);
    // every peak above 20 % of the largest (run 8: A, B, C), refined on a 0.01 Hz grid
    let tops: Vec<(f64, f64)> = (1..a.len() - 1)
        .filter(|&i| a[i] > a[i - 1] && a[i] >= a[i + 1] && a[i] > 0.2 * amax)
        .map(|i| {
            let local: Vec<f64> = (-100..=100).map(|k| fine[i] + 0.01 * k as f64).collect();
            let al = frf(&res, &run, &local);
            let j = (0..al.len()).max_by(|&x, &y| al[x].total_cmp(&al[y])).unwrap();
            (local[j], al[j])
        })
        .collect();
    assert!(tops.len() >= 3, "run 8 shows peaks A, B, C: {tops:?}");
    let inst = fmu.instantiate("leg", false).unwrap();
    inst.setup_experiment(0.0, None).unwrap();
    inst.enter_initialization_mode().unwrap();
    inst.exit_initialization_mode().unwrap();
    let rest = inst.get_state().unwrap();
    for &(top, peak) in &tops {
        // 25 periods or 100 ms to settle; points 2 % apart across the peak
        let settle = (25.0 / top).max(0.1);
        let d = 0.02 * top;
        let freqs: Vec<f64> = (-2..=2).map(|k| top + d * k as f64).collect();
        let mut amp = Vec::new();
        for &f in &freqs {
            inst.set_state(&rest).unwrap();
            amp.push(stepped_sine(&fmu, &inst, f, settle));
        }
        let amp_fd = frf(&res, &run, &freqs);
        for k in 0..freqs.len() {
            eprintln!("{:.2} Hz: FMU {:.5} FRF {:.5} ({:+.3} %)", freqs[k], amp[k], amp_fd[k], 100.0 * (amp[k] / amp_fd[k] - 1.0));
            assert!((amp[k] / amp_fd[k] - 1.0).abs() < 0.03, "{} Hz: FMU {} vs FRF {}", freqs[k], amp[k], amp_fd[k]);
        }
        // peak of the parabola through the three middle amplitudes
        let (y0, y1, y2) = (amp[1], amp[2], amp[3]);
        let dv = 0.5 * (y0 - y2) / (y0 - 2.0 * y1 + y2);
        let f_peak = top + d * dv;
        let a_peak = y1 - 0.25 * (y0 - y2) * dv;
        eprintln!(
            "peak: FMU {f_peak:.2} Hz {a_peak:.5}, FRF {top:.2} Hz {peak:.5} ({:+.3} %, {:+.3} %)",
            100.0 * (f_peak / top - 1.0),
            100.0 * (a_peak / peak - 1.0)
        );
        assert!((f_peak / top - 1.0).abs() < 0.01, "peak frequency {f_peak} vs {top} Hz");
        assert!((a_peak / peak - 1.0).abs() < 0.03, "peak amplitude {a_peak} vs {peak}");
    }
    let (top, peak) = *tops.iter().max_by(|x, y| x.1.total_cmp(&y.1)).unwrap();

    // a tunable parameter set after initialization: the support springs four times stiffer
    // change the response at the old peak, and the FMU follows the FRF of the new parameters
    let mut p = res.defaults;
    p.supports.translational *= 4.0;
    p.flesh.b1 *= 2.0;
    inst.set_state(&rest).unwrap();
    inst.set_real(&[fmu.vr("support.translational_stiffness").unwrap()], &[p.supports.translational]).unwrap();
    inst.set_real(&[fmu.vr("flesh.B1").unwrap()], &[p.flesh.b1]).unwrap();
    let retuned = stepped_sine(&fmu, &inst, top, 0.1);
    let want = frf(&res, &p.run().unwrap(), &[top])[0];
    eprintln!("retuned at {top:.2} Hz: FMU {retuned:.5} FRF {want:.5} (was {peak:.5})");
    assert!((want / peak - 1.0).abs() > 0.05, "the retune should move the response: {want} vs {peak}");
    assert!((retuned / want - 1.0).abs() < 0.03, "retuned: FMU {retuned} vs FRF {want}");
    inst.free_state(rest).unwrap();
}

#[test]
fn invalid_laws_and_values_are_refused_with_fmi2_error() {
    let (path, res) = support::leg_fmu();
    let fmu = LoadedFmu::open(&path).unwrap();
    assert_eq!(fmu.md.variables.iter().filter(|v| v.name.starts_with("support.")).count(), 4);
    // B1 below B2: the law is refused when initialization ends, naming the tissue
    let inst = fmu.instantiate("bad", true).unwrap();
    inst.enter_initialization_mode().unwrap();
    inst.set_real(&[fmu.vr("flesh.B1").unwrap()], &[0.5 * res.defaults.flesh.b2]).unwrap();
    assert!(inst.exit_initialization_mode().is_err());
    assert!(inst.messages().iter().any(|m| m.contains("flesh") && m.contains("B1")), "{:?}", inst.messages());
    // once in the error state, steps keep failing until reset
    assert!(inst.do_step(0.0, 1e-3).is_err());
    inst.reset().unwrap();
    inst.enter_initialization_mode().unwrap();
    // negative and non-finite values refused at once
    assert!(inst.set_real(&[fmu.vr("support.translational_damping").unwrap()], &[-1.0]).is_err());
    inst.reset().unwrap();
    inst.enter_initialization_mode().unwrap();
    assert!(inst.set_real(&[fmu.vr("knee.force.x").unwrap()], &[f64::NAN]).is_err());
    inst.reset().unwrap();
    inst.enter_initialization_mode().unwrap();
    inst.exit_initialization_mode().unwrap();
    // a knee force bends the tibia: nonzero gauge strain after a few steps
    inst.set_real(&[fmu.vr("knee.force.x").unwrap()], &[100.0]).unwrap();
    for k in 0..20 {
        inst.do_step(k as f64 * 1e-4, 1e-4).unwrap();
    }
    let mut v = [0.0];
    inst.get_real(&[fmu.vr("anteromedial_midshaft.axial").unwrap()], &mut v).unwrap();
    assert!(v[0].is_finite() && v[0].abs() > 1e-3, "{}", v[0]);
}

#[test]
fn the_fmu_resource_matches_the_unreduced_leg() {
    // The FMU's reduced arrays (basis trained on runs 6 and 8 for all nine inputs) against
    // the unreduced banded solve of run 8 (the FMU's defaults), drive-point accelerance every
    // 5 Hz to 1 kHz: within 1 % of the peak (the leg's reduced-vs-unreduced tolerance).
    // Measured: 0.002 %. With the time-domain test above this ties the FMU's stepped response
    // to the unreduced FRF.
    let (_, res) = support::leg_fmu();
    let s = tibiafmu::subject::default_subject();
    let t = tibiafmu::leg::LegTest::new(&s, tibiafmu::leg::MeshDensity::SEED, false, "anteromedial_midshaft").unwrap();
    let run = res.defaults.run().unwrap();
    let f: Vec<f64> = (1..=200).map(|i| 5.0 * i as f64).collect();
    let full = t.model.full_frf(&run, &t.drive, &t.drive, None, &f).unwrap();
    let red = frf(&res, &run, &f);
    let amax = full.accelerance.iter().cloned().fold(0.0, f64::max);
    let worst = (0..f.len()).map(|i| (red[i] - full.accelerance[i]).abs()).fold(0.0, f64::max) / amax;
    eprintln!("{} coordinates: max |reduced| - |unreduced| {:.4} % of the peak", res.size, 100.0 * worst);
    assert!(worst < 0.01, "{worst}");
}

#[test]
fn the_leg_fmu_says_it_is_the_leg_and_documents_every_unit() {
    let (path, res) = support::leg_fmu();
    let fmu = LoadedFmu::open(&path).unwrap();
    assert_eq!(fmu.md.model_identifier, "tibiafmu_leg");
    assert!(fmu.dir.join("binaries/linux64/tibiafmu_leg.so").is_file());
    assert_eq!(fmu.md.model_name, format!("tibiafmu leg {}", res.subject_id));
    let doc = support::check_documentation_units(&fmu);
    assert!(doc.contains("Seed 001's leg") && doc.contains(&res.content_hash), "{doc}");
    for (name, u) in [("support.rotational_stiffness", "N.m/rad"), ("flesh.B3", "1/s"), ("bone.B1", "Pa"), ("shaker.force", "N")] {
        let vr = fmu.vr(name).unwrap();
        assert!(
            doc.contains(&format!("<tr><td>{vr}</td><td>{name}</td><td>"))
                && doc.lines().any(|l| l.starts_with(&format!("<tr><td>{vr}</td>")) && l.contains(&format!("</td><td>{u}</td><td>"))),
            "{name}"
        );
    }
}

#[test]
fn corrupt_leg_resources_are_refused_naming_the_field() {
    let (_, res) = support::leg_fmu();
    let good = res.to_json();
    assert_eq!(LegResource::from_json(&good).unwrap(), res);
    let (slave, hash) = tibiafmu::cosim::from_resource(&good).unwrap();
    assert!(slave.about().identifier == tibiafmu::cosim::LegSlave::IDENTIFIER && hash == res.content_hash);
    let edit = |f: &dyn Fn(&mut serde_json::Value)| {
        let mut v: serde_json::Value = serde_json::from_str(&good).unwrap();
        f(&mut v);
        LegResource::from_json(&v.to_string()).unwrap_err()
    };
    let e = edit(&|v| v["version"] = 7.into());
    assert!(e.starts_with("version"), "{e}");
    let e = edit(&|v| v["gauge_rows"][0].as_array_mut().unwrap().truncate(3));
    assert!(e.starts_with("gauge_rows[0]"), "{e}");
    let e = edit(&|v| v["arrays"][2][5] = 1.5.into());
    assert!(e.starts_with("content_hash"), "{e}");
    let e = edit(&|v| v["defaults"]["flesh"]["b1"] = serde_json::Value::String("x".into()));
    assert!(e.contains("defaults.flesh.b1"), "{e}");
    assert!(tibiafmu::cosim::from_resource("{}").is_err());
}

#[test]
fn leg_state_serialises_and_replays_bit_identically_and_sequences_are_checked() {
    let (path, _) = support::leg_fmu();
    let fmu = LoadedFmu::open(&path).unwrap();
    // the shim's state machine holds for the leg too: a step before initialization is refused
    let early = fmu.instantiate("early", false).unwrap();
    assert!(early.do_step(0.0, 1e-4).is_err());
    let inst = fmu.instantiate("replay", false).unwrap();
    inst.enter_initialization_mode().unwrap();
    inst.exit_initialization_mode().unwrap();
    let (u, y) = (fmu.vr("shaker.force").unwrap(), fmu.vr("skin.acceleration").unwrap());
    let g = fmu.vr("anteromedial_midshaft.axial").unwrap();
    let run = |inst: &Instance, t0: f64| -> Vec<f64> {
        let mut out = Vec::new();
        let mut v = [0.0, 0.0];
        for k in 0..50 {
            let t = t0 + k as f64 * 1e-4;
            inst.set_real(&[u], &[(t * 2000.0).sin()]).unwrap();
            inst.do_step(t, 1e-4).unwrap();
            inst.get_real(&[y, g], &mut v).unwrap();
            out.extend_from_slice(&v);
        }
        out
    };
    run(&inst, 0.0);
    // a retuned parameter travels with the state
    inst.set_real(&[fmu.vr("ligament.B3").unwrap()], &[5e3]).unwrap();
    let st = inst.get_state().unwrap();
    let bytes = inst.serialize_state(&st).unwrap();
    let a = run(&inst, 5e-3);
    let other = fmu.instantiate("other", false).unwrap();
    other.enter_initialization_mode().unwrap();
    other.exit_initialization_mode().unwrap();
    let st2 = other.deserialize_state(&bytes).unwrap();
    other.set_state(&st2).unwrap();
    let b = run(&other, 5e-3);
    assert!(a.iter().any(|x| *x != 0.0));
    assert_eq!(a, b, "replay from the serialised state must be bit-identical");
    inst.free_state(st).unwrap();
    other.free_state(st2).unwrap();
}

/// The instance's current FMU state as bytes (GetFMUstate, serialise, free).
fn blob(inst: &Instance) -> Vec<u8> {
    let s = inst.get_state().unwrap();
    let b = inst.serialize_state(&s).unwrap();
    inst.free_state(s).unwrap();
    b
}

#[test]
fn a_leg_step_to_non_finite_outputs_is_refused_and_leaves_the_state() {
    // 1e308 N on the shaker is finite and accepted; the accelerations it drives overflow. The
    // step is refused with fmi2Error naming the output, and the state stays as it was.
    let (path, _) = support::leg_fmu();
    let fmu = LoadedFmu::open(&path).unwrap();
    let (u, g) = (fmu.vr("shaker.force").unwrap(), fmu.vr("anteromedial_midshaft.axial").unwrap());
    let inst = fmu.instantiate("huge", false).unwrap();
    inst.enter_initialization_mode().unwrap();
    inst.exit_initialization_mode().unwrap();
    inst.set_real(&[u], &[10.0]).unwrap();
    inst.do_step(0.0, 1e-4).unwrap();
    let mut strain = [0.0];
    inst.get_real(&[g], &mut strain).unwrap();
    inst.set_real(&[u], &[1e308]).unwrap();
    let before = blob(&inst);
    let e = inst.do_step(1e-4, 1e-4).unwrap_err().to_string();
    assert!(e.contains("not finite") && e.contains("state is unchanged"), "{e}");
    assert_eq!(blob(&inst), before);
    let mut now = [0.0];
    inst.get_real(&[g], &mut now).unwrap();
    assert_eq!(now[0], strain[0], "the strain depends on the state only");
    // the acceleration feeds the 1e308 N through: reading it is refused, not answered with inf
    let e = inst.get_real(&[fmu.vr("drive_point.acceleration").unwrap()], &mut now).unwrap_err().to_string();
    assert!(e.contains("not finite"), "{e}");
}

#[test]
fn a_deserialised_leg_state_is_checked_like_set_real() {
    // the leg's parameters are at least 0 through SetReal, and so through a blob (values:
    // time, inputs, slopes, the 16 parameters, the state; 20 bytes of header)
    let (path, res) = support::leg_fmu();
    let fmu = LoadedFmu::open(&path).unwrap();
    let inst = fmu.instantiate("blob", false).unwrap();
    let good = blob(&inst);
    let k = 1 + 2 * res.inputs.len() + 14; // support.translational_damping
    let at = 20 + 8 * k;
    assert_eq!(f64::from_le_bytes(good[at..at + 8].try_into().unwrap()), res.defaults.supports.translational_damping);
    let mut bad = good.clone();
    bad[at..at + 8].copy_from_slice(&(-1.0f64).to_le_bytes());
    let e = inst.deserialize_state(&bad).unwrap_err().to_string();
    assert!(e.contains("support.translational_damping") && e.contains("-1"), "{e}");
}

#[test]
fn the_modal_leg_steps_like_the_dense_exponential() {
    // The slave steps the modal form (the resource's for the defaults, a new
    // eigen-decomposition after a retune); the reference is the dense Van Loan stepper
    // (`Lti::discretise`, one matrix exponential per step size) of the same state space, fed
    // the same inputs. All nine inputs carry sines, steps alternate zero- and first-order
    // hold, three step sizes, then flesh B1 ×2 mid-run (the state carries over). The dense
    // exponential of the raw matrix (rows of ω² ≈ 1e10 beside rows of 1, a relaxation rate of
    // 1e8/s) is itself only good to about 1e-7 of the response: the reference is the same
    // stepper on the power-of-two balanced matrix `D⁻¹AD` (an exact similarity, Parlett &
    // Reinsch 1969), `x = D x_b`. Every output within 1e-9 of its largest value of that
    // reference; the raw dense stepper within 1e-6.
    use nalgebra::DVector;
    use tibiafmu::cosim::{LegSlave, Slave};
    use tibiafmu::leg::LegStateSpace;
    use tibiafmu::runtime::Lti;
    let (_, res) = support::leg_fmu();
    assert!(res.modes.is_some(), "the resource carries the defaults' modal form");
    let mut slave = LegSlave::new(res.clone()).unwrap();
    slave.initialize().unwrap();
    let cond = slave.modal_condition().expect("the defaults step in modal form");
    eprintln!("leg modal form: κ₁ = {cond:.3e}");
    let names: Vec<String> = slave.variables().iter().map(|v| v.name.clone()).collect();
    let vr = |name: &str| names.iter().position(|n| n == name).unwrap();
    let (m, r) = (res.inputs.len(), res.size);
    let outputs: Vec<usize> = (m + 16..names.len()).collect();
    let space = |run: &LegRun| LegStateSpace::from_reduced(&res.array_matrices(), run, &res.input_matrix(), &res.sensor_matrix()).unwrap();
    let mut run = res.defaults.run().unwrap();
    let mut ss = space(&run);
    let n = ss.lti.a.nrows();
    let (mut xp, mut tmp, mut u) = (DVector::<f64>::zeros(n), DVector::zeros(n), DVector::zeros(m));
    let mut x_raw = DVector::zeros(n);
    let balanced = |lti: &Lti| -> (Lti, Vec<f64>) {
        let d = balance(&lti.a);
        let a = DMatrix::from_fn(n, n, |i, j| lti.a[(i, j)] * d[j] / d[i]);
        let b = DMatrix::from_fn(n, m, |i, j| lti.b[(i, j)] / d[i]);
        (Lti::new(a, b).unwrap(), d)
    };
    let gs = DMatrix::from_fn(res.gauges.len(), r, |i, j| res.gauge_rows[i][j]);
    let reference = |x: &DVector<f64>, u: &DVector<f64>, ss: &LegStateSpace| -> Vec<f64> {
        let g = (&gs * x.rows(0, r)) * 1e6;
        let a = &ss.c * x + &ss.d * u;
        g.iter().chain(a.iter()).copied().collect()
    };
    let mut scale = vec![0.0f64; outputs.len()];
    let mut err = vec![0.0f64; outputs.len()];
    let mut err_raw = vec![0.0f64; outputs.len()];
    let mut t = 0.0;
    let plan = [(1e-4, 60, false), (5e-5, 60, false), (2.5e-4, 40, false), (1e-4, 60, true)];
    for (h, steps, retune) in plan {
        if retune {
            let k = vr("flesh.B1");
            let v = 2.0 * slave.get(k).unwrap();
            slave.set(k, v).unwrap();
            run.flesh.as_mut().unwrap().b1 = v;
            ss = space(&run);
        }
        let raw = ss.lti.discretise(h).unwrap();
        let (bal, d) = balanced(&ss.lti);
        let step = bal.discretise(h).unwrap();
        let mut x = DVector::from_fn(n, |i, _| xp[i] / d[i]);
        for k in 0..steps {
            let sig = |j: usize, t: f64| (t * (700.0 + 410.0 * j as f64)).sin() * if j == m - 1 { 5.0 } else { 40.0 + j as f64 };
            let foh = k % 2 == 1;
            for j in 0..m {
                u[j] = sig(j, t);
                slave.set(j, u[j]).unwrap();
                if foh {
                    slave.set_input_derivative(j, 1, (sig(j, t + h) - u[j]) / h).unwrap();
                }
            }
            slave.do_step(h).unwrap();
            if foh {
                let mut u1 = u.clone();
                for j in 0..m {
                    u1[j] = u[j] + (sig(j, t + h) - u[j]) / h * h;
                }
                step.step(&mut x, &u, Some(&u1), &mut tmp);
                raw.step(&mut x_raw, &u, Some(&u1), &mut tmp);
                u = u1;
            } else {
                step.step(&mut x, &u, None, &mut tmp);
                raw.step(&mut x_raw, &u, None, &mut tmp);
            }
            t += h;
            let xs = DVector::from_fn(n, |i, _| x[i] * d[i]);
            let want = reference(&xs, &u, &ss);
            let want_raw = reference(&x_raw, &u, &ss);
            for (i, &o) in outputs.iter().enumerate() {
                let got = slave.get(o).unwrap();
                scale[i] = scale[i].max(want[i].abs());
                err[i] = err[i].max((got - want[i]).abs());
                err_raw[i] = err_raw[i].max((want_raw[i] - want[i]).abs());
            }
        }
        // the physical state carries over to the next (balanced) system: powers of two, exact
        xp = DVector::from_fn(n, |i, _| x[i] * d[i]);
    }
    assert!(slave.modal_condition().is_some(), "the retuned leg steps in modal form too");
    for (i, &o) in outputs.iter().enumerate() {
        eprintln!(
            "{}: max |modal − balanced dense| = {:.2e}, |raw dense − balanced dense| = {:.2e} of {:.3e}",
            names[o],
            err[i] / scale[i],
            err_raw[i] / scale[i],
            scale[i]
        );
        assert!(scale[i] > 0.0 && err[i] <= 1e-9 * scale[i], "{}: {:e} of its largest value", names[o], err[i] / scale[i]);
        assert!(err_raw[i] <= 1e-6 * scale[i], "{}: raw dense {:e}", names[o], err_raw[i] / scale[i]);
    }
}

/// Power-of-two diagonal balancing (Parlett & Reinsch 1969; LAPACK `dgebal` without
/// permutations): `d` such that the rows and columns of `D⁻¹ A D` have similar norms.
fn balance(a: &DMatrix<f64>) -> Vec<f64> {
    let n = a.nrows();
    let mut d = vec![1.0f64; n];
    loop {
        let mut done = true;
        for i in 0..n {
            let c: f64 = (0..n).filter(|&j| j != i).map(|j| (a[(j, i)] * d[i] / d[j]).abs()).sum();
            let r: f64 = (0..n).filter(|&j| j != i).map(|j| (a[(i, j)] * d[j] / d[i]).abs()).sum();
            if c == 0.0 || r == 0.0 {
                continue;
            }
            let (mut f, mut cf) = (1.0, c);
            while cf < r / 2.0 {
                f *= 2.0;
                cf *= 4.0;
            }
            while cf > 2.0 * r {
                f /= 2.0;
                cf /= 4.0;
            }
            if (cf + r) / f < 0.95 * (c + r) {
                d[i] *= f;
                done = false;
            }
        }
        if done {
            return d;
        }
    }
}
