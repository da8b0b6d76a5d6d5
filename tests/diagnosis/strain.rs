//! Strain time series in the gap diagnosis: the forward model against the FMU's own reduced
//! model, and the diagnosis on strains made by a richer truth.

use rand::SeedableRng;
use tibiafmu::beam::BeamModel;
use tibiafmu::diagnosis::bench::{measure, DataKind};
use tibiafmu::diagnosis::effects::{self, Knobs};
use tibiafmu::diagnosis::strain::{self, GAIT2392};
use tibiafmu::diagnosis::tibia_model::TibiaModel;
use tibiafmu::diagnosis::{diagnose, DiagnoseOptions, Problem};
use tibiafmu::estimation::{Measurements, StrainComponent};
use tibiafmu::reduction::{reduce, ReductionSettings};
use tibiafmu::runtime::Hold;
use tibiafmu::runtime::{Outputs, Simulation};

/// The bench's strain template (every gauge, the bundled walk every 20 ms), zeros as values.
fn template() -> Measurements {
    let s = tibiafmu::subject::default_subject();
    let beam = BeamModel::build(&s, Default::default()).unwrap();
    let m = TibiaModel::new(&s, beam.sections, 1);
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(0);
    let b = s.materials.priors().map(|p| p.mean);
    let mut d = measure(&s, &m, b, &Knobs::default(), DataKind::Strains, 1.0, &mut rng).unwrap();
    for x in &mut d.strains {
        x.microstrain.iter_mut().for_each(|v| *v = 0.0);
    }
    d
}

#[test]
fn quasi_static_strains_match_the_fmus_reduced_model_through_the_walk() {
    // The diagnosis predicts strains from the full beam, quasi-statically, with inertia relief
    // by its own zero-energy modes; the FMU steps a Craig–Bampton model through the same
    // loads (first-order hold, its modal damping). Both at the subject's material means.
    // Agreement within 1.5 % of each series' peak covers the reduction (inertia relief through
    // the kept modes only) and the dynamics the quasi-static model leaves out, (f/f1)^2 for
    // load content f against the first elastic mode f1 near 400 Hz.
    let s = tibiafmu::subject::default_subject();
    let beam = BeamModel::build(&s, Default::default()).unwrap();
    let model = TibiaModel::new(&s, beam.sections.clone(), 1);
    let data = template();
    let b = s.materials.priors().map(|p| p.mean);
    let infl = strain::influence(&model, b, &Knobs::default()).unwrap();
    let obs = strain::observations(&s, &data).unwrap();
    let rm = reduce(&s, &ReductionSettings::for_subject(&s)).unwrap();
    let gauge_index: Vec<usize> = s.gauges.iter().map(|g| rm.gauges.iter().position(|x| x.name == g.name).unwrap()).collect();
    let mut sim = Simulation::new(rm).unwrap();
    // step the walk at 1 ms from equilibrium at its first sample, reading at every sample time
    let table = {
        let inputs = tibiafmu::reduction::input_names(&tibiafmu::subject::joint_ports(&s));
        let csv = std::fs::read_to_string("examples/data/gait2392_walk_tibia_r_joint_loads.csv").unwrap();
        tibiafmu::runtime::LoadTable::parse(&csv, tibiafmu::runtime::LoadFrame::OpensimTibia, &inputs).unwrap()
    };
    let (h, t0) = (1e-3, obs.iter().filter_map(|o| o.strain.as_ref()).map(|x| x.t_s).fold(f64::INFINITY, f64::min));
    let mut u0 = [0.0; 12];
    table.at(t0, &mut u0);
    sim.equilibrate(&u0);
    let mut t = t0;
    let mut out = Outputs::default();
    let mut samples: Vec<(f64, Vec<tibiafmu::rosette::Rosette>)> = Vec::new();
    let t_end = 1.98;
    while t <= t_end + 1e-9 {
        let mut u = [0.0; 12];
        table.at(t, &mut u);
        sim.outputs(&u, &mut out);
        samples.push((t, out.gauges.clone()));
        let mut u1 = [0.0; 12];
        table.at(t + h, &mut u1);
        sim.step(h, Hold::First, &u, Some(&u1)).unwrap();
        t += h;
    }
    let mut worst: f64 = 0.0;
    for label in ["anteromedial_midshaft axial", "anteromedial_midshaft shear", "midshaft_posterior_medial axial"] {
        let series: Vec<&tibiafmu::diagnosis::Observation> = obs.iter().filter(|o| o.label == label).collect();
        let (mut peak, mut err): (f64, f64) = (0.0, 0.0);
        for o in &series {
            let smp = o.strain.as_ref().unwrap();
            let quasi = strain::predict(&infl, smp);
            let (_, g) = samples.iter().min_by(|a, b| (a.0 - smp.t_s).abs().total_cmp(&(b.0 - smp.t_s).abs())).unwrap();
            let r = &g[gauge_index[smp.gauge]];
            let fmu = 1e6 * if smp.component == StrainComponent::Shear { r.shear } else { r.axial };
            peak = peak.max(fmu.abs());
            err = err.max((quasi - fmu).abs());
        }
        eprintln!("{label}: peak {peak:.1} microstrain, largest difference {err:.2} ({:.2} %)", 100.0 * err / peak);
        worst = worst.max(err / peak);
    }
    assert!(worst < 0.015, "worst difference {:.2} % of the peak", 100.0 * worst);
}

#[test]
fn gait_phases_of_the_bundled_walk() {
    // The walk (0.5–2.0 s) holds stance and swing; swing knee forces
    // are below STANCE_FRACTION of the peak by construction.
    let s = tibiafmu::subject::default_subject();
    let obs = strain::observations(&s, &template()).unwrap();
    for phase in strain::PHASES {
        assert!(obs.iter().any(|o| o.strain.as_ref().unwrap().phase == phase), "no sample in {phase}");
    }
    let knee = |o: &&tibiafmu::diagnosis::Observation| {
        let l = &o.strain.as_ref().unwrap().loads;
        (l[0] * l[0] + l[1] * l[1] + l[2] * l[2]).sqrt()
    };
    let swing = obs.iter().filter(|o| o.strain.as_ref().unwrap().phase == "swing").map(|o| knee(&o)).fold(0.0, f64::max);
    let peak = 2644.87; // the table's largest knee force [N], rounded up
    assert!(obs.iter().map(|o| knee(&o)).fold(0.0, f64::max) <= peak);
    assert!(swing < strain::STANCE_FRACTION * peak, "swing up to {swing} N");
    // the end of one swing, then a stance, one whole swing (about 1.36-1.79 s) and the next
    // stance: no flicker as the knee force crosses the threshold at heel strike
    let t_swing: Vec<f64> =
        obs.iter().map(|o| o.strain.as_ref().unwrap()).filter(|x| x.phase == "swing" && x.t_s > 1.0).map(|x| x.t_s).collect();
    assert!(obs.iter().map(|o| o.strain.as_ref().unwrap()).filter(|x| (0.6..1.3).contains(&x.t_s)).all(|x| x.phase != "swing"));
    let (a, b) = (t_swing.iter().copied().fold(f64::INFINITY, f64::min), t_swing.iter().copied().fold(0.0, f64::max));
    assert!((1.3..1.45).contains(&a) && (1.7..1.85).contains(&b), "swing {a}-{b} s");
    assert!(obs.iter().map(|o| o.strain.as_ref().unwrap()).filter(|x| x.t_s > a && x.t_s < b).all(|x| x.phase == "swing"));
}

fn diagnose_strains(truth: Knobs, seed: u64) -> tibiafmu::diagnosis::Diagnosis {
    // truth: two elements per station interval, material values off their means; 10 µε noise
    let s = tibiafmu::subject::default_subject();
    let beam = BeamModel::build(&s, Default::default()).unwrap();
    let truth_model = TibiaModel::new(&s, beam.sections.clone(), 2);
    let model = TibiaModel::new(&s, beam.sections, 1);
    let pri = s.materials.priors();
    let mut b = pri.map(|p| p.mean);
    b[0] *= 1.06;
    b[2] *= 0.97;
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(seed);
    let data = measure(&s, &truth_model, b, &truth, DataKind::Strains, 1.0, &mut rng).unwrap();
    let problem = Problem { model: &model, subject: &s, base: Knobs::default() };
    let effects: Vec<&'static effects::Effect> = effects::LIBRARY.iter().collect();
    diagnose(&problem, &data, &effects, &DiagnoseOptions { prior_width_check: false, ..Default::default() }).unwrap()
}

#[test]
fn strains_name_a_withheld_fibula_and_recover_its_ligament() {
    // A fibula tied by a 4e5 N/m² ligament shares the bending: the base model has none. The
    // diagnosis must name it, recover the stiffness within 3 posterior sd, and close more
    // than a third of the held-out gap (the last quarter of the walk, never fitted).
    let truth = 4e5;
    // (noise seed 11 draws a fitted χ²/n of 1.19 even at the true parameters, p = 0.01: the
    // check rejects such a draw by design, 1 time in 100)
    let d = diagnose_strains(Knobs { ligament: Some(truth), ..Default::default() }, 1);
    assert_eq!(d.which.verdict, "interosseous_ligament", "{}", serde_json::to_string(&d.which.ranking).unwrap());
    let top = &d.which.ranking[0];
    let p = top.parameters.last().unwrap();
    assert!((p.value - truth).abs() < 3.0 * p.sd, "{} ± {} for {truth}", p.value, p.sd);
    let h = d.how_far.heldout.as_ref().unwrap();
    assert!(h.fraction_closed > 1.0 / 3.0, "held-out gap closed {:.2}", h.fraction_closed);
    assert!(d.where_.groups.iter().any(|g| g.group == "gait phase stance, mid"));
}

#[test]
fn strains_the_base_model_explains_give_none() {
    let d = diagnose_strains(Knobs::default(), 12);
    assert_eq!(d.which.verdict, "none");
}

#[test]
fn strain_series_errors_name_the_field() {
    let s = tibiafmu::subject::default_subject();
    let base = r#"{"strains": [{"gauge": "anteromedial_midshaft", "t_s": [0.6, 0.7], "microstrain": [1, 2], "sd_microstrain": 10, "loads": "gait2392"}]}"#;
    let check = |text: String, field: &str| {
        let m = Measurements::from_json(&text).unwrap();
        let e = strain::observations(&s, &m).map(|_| ()).unwrap_err().to_string();
        assert!(e.contains(field), "{e}");
    };
    assert_eq!(GAIT2392, "gait2392");
    check(base.replace("anteromedial_midshaft", "lateral_condyle"), "strains[0].gauge");
    check(
        base.replace(r#""gauge": "anteromedial_midshaft""#, r#""gauge": "midshaft_anterior_medial", "component": "shear""#),
        "strains[0].component",
    );
    check(base.replace("0.7]", "2.5]"), "strains[0].t_s");
    check(base.replace("gait2392", "/nonexistent/walk.csv"), "strains[0].loads");
    // an unknown component is a parse error naming it
    let e = Measurements::from_json(&base.replace(r#""t_s""#, r#""component": "radial", "t_s""#)).unwrap_err().to_string();
    assert!(e.contains("strains[0].component"), "{e}");
    // the bundled walk parses without a frame given
    assert_eq!(strain::observations(&s, &Measurements::from_json(base).unwrap()).unwrap().len(), 2);
}

#[test]
fn frequencies_and_strains_diagnosed_together() {
    // One truth measured both ways: seed 000's modes (bench layout) and the gauges through the
    // walk. The fit carries modal and strain rows in one forward model; bone viscoelasticity
    // shows twice, as dispersion in the modes and as a softer bone at the stride frequency.
    let s = tibiafmu::subject::default_subject();
    let beam = BeamModel::build(&s, Default::default()).unwrap();
    let truth_model = TibiaModel::new(&s, beam.sections.clone(), 2);
    let model = TibiaModel::new(&s, beam.sections, 1);
    let b = s.materials.priors().map(|p| p.mean);
    let truth = Knobs { bone_loss_factor: 0.06, ..Default::default() };
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(5);
    let mut data = measure(&s, &truth_model, b, &truth, DataKind::Frequencies, 1.0, &mut rng).unwrap();
    data.strains = measure(&s, &truth_model, b, &truth, DataKind::Strains, 1.0, &mut rng).unwrap().strains;
    let problem = Problem { model: &model, subject: &s, base: Knobs::default() };
    let effects: Vec<&'static effects::Effect> = effects::LIBRARY.iter().collect();
    let d = diagnose(&problem, &data, &effects, &DiagnoseOptions { prior_width_check: false, ..Default::default() }).unwrap();
    assert_eq!(d.data, "frequencies+strains");
    assert_eq!(
        d.which.verdict,
        "bone_viscoelastic_damping",
        "{:?}",
        d.which.ranking.iter().map(|r| (&r.effect, r.log_evidence)).collect::<Vec<_>>()
    );
    let eta = d.which.ranking[0].parameters.last().unwrap();
    assert!((eta.value - 0.06).abs() < 3.0 * eta.sd, "{} ± {}", eta.value, eta.sd);
    // the where-report has both kinds of group and a region map over both kinds of row
    assert!(d.where_.groups.iter().any(|g| g.group == "family FML"));
    assert!(d.where_.groups.iter().any(|g| g.group == "gait phase swing"));
    assert_eq!(d.where_.regions.len(), 5);
}

#[test]
fn small_strain_bench_separates_stiffness_from_invisible_effects() {
    // Three effects, two replicates at 1× noise on the strain bench. The ligament and G/E
    // change the midshaft's stiffness response (separable a priori); the knee support carries
    // nothing under measured joint loads and must come out confounded with "none". Thresholds:
    // every separable truth named first and inside its ambiguity set, no false positive.
    let s = tibiafmu::subject::default_subject();
    let beam = BeamModel::build(&s, Default::default()).unwrap();
    let names: Vec<String> = ["interosseous_ligament", "anisotropic_shear_modulus", "knee_support_stiffness"].map(String::from).to_vec();
    let settings = tibiafmu::diagnosis::bench::BenchSettings {
        replicates: 2,
        noise_levels: vec![1.0],
        effects: tibiafmu::diagnosis::select_effects(Some(&names)).unwrap(),
        data: vec![DataKind::Strains],
        ..Default::default()
    };
    let r = &tibiafmu::diagnosis::bench::run(&s, &beam.sections, &settings).unwrap()[0];
    let summary = tibiafmu::diagnosis::bench::summary(r);
    assert!(r.separable.contains(&names[0]) && r.separable.contains(&names[1]), "{summary}");
    assert!(r.confounded_pairs.iter().any(|p| p[0] == "knee_support_stiffness" && p[1] == "none"), "{summary}");
    assert_eq!(r.top1_accuracy_separable, 1.0, "{summary}");
    assert_eq!(r.false_positive_none, 0.0, "{summary}");
    assert!(r.ambiguity_coverage >= 0.99, "{summary}");
}

#[test]
fn unflagged_strain_series_hold_out_their_last_quarter() {
    // No holdout flags: each series' last quarter in time is held out (round(75/4) = 19 of its
    // 75 samples here), and the held-out list names each series once with its span.
    let s = tibiafmu::subject::default_subject();
    let beam = BeamModel::build(&s, Default::default()).unwrap();
    let model = TibiaModel::new(&s, beam.sections, 1);
    let problem = Problem { model: &model, subject: &s, base: Knobs::default() };
    let mut data = template();
    // one unflagged series per gauge and component: the fitted and held-out parts joined
    let mut joined: Vec<tibiafmu::estimation::StrainObservation> = Vec::new();
    for x in data.strains.drain(..) {
        match joined.iter_mut().find(|j| j.gauge == x.gauge && j.component == x.component) {
            Some(j) => {
                j.t_s.extend(&x.t_s);
                j.microstrain.extend(&x.microstrain);
            }
            None => joined.push(tibiafmu::estimation::StrainObservation { holdout: None, ..x }),
        }
    }
    data.strains = joined;
    let (obs, holdout) = tibiafmu::diagnosis::observations(&problem, &data).unwrap();
    assert_eq!(holdout.chosen_by, "auto");
    assert_eq!(holdout.observations.len(), data.strains.len(), "{:?}", holdout.observations);
    assert!(holdout.observations[0].ends_with("at 1.620-1.980 s (19 samples)"), "{}", holdout.observations[0]);
    for x in &data.strains {
        let label = format!("{} {}", x.gauge, x.component.name());
        let held: Vec<f64> = obs.iter().filter(|o| o.label == label && o.holdout).map(|o| o.strain.as_ref().unwrap().t_s).collect();
        assert_eq!(held.len(), 19);
        assert!(obs.iter().filter(|o| o.label == label && !o.holdout).all(|o| o.strain.as_ref().unwrap().t_s < held[0]));
    }
}
