//! Gap diagnosis end to end on synthetic data from a richer truth (two elements per station
//! interval against the model's one), where the right answer is known.

use tibiafmu::beam::{BeamModel, ModelOptions};
use tibiafmu::diagnosis::bench::{self, BenchSettings, FITTED, HELD_OUT};
use tibiafmu::diagnosis::effects::Knobs;
use tibiafmu::diagnosis::tibia_model::{observe, Quantity, TibiaModel};
use tibiafmu::diagnosis::{diagnose, select_effects, DiagnoseOptions, Problem};
use tibiafmu::estimation::{FrequencyObservation, Measurements};
use tibiafmu::subject::Subject;

fn setup() -> (Subject, Vec<tibiafmu::section::StationSection>) {
    let s = tibiafmu::subject::default_subject();
    let m = BeamModel::build(&s, ModelOptions::default()).unwrap();
    (s, m.sections)
}

/// Noise-free frequencies of the finer truth model with `knobs`, at the prior-mean materials
/// scaled by `e_scale` (so the base model has something to recalibrate).
fn synthetic(subject: &Subject, sections: &[tibiafmu::section::StationSection], knobs: Knobs, e_scale: f64) -> Measurements {
    let truth = TibiaModel::new(subject, sections.to_vec(), 2);
    let mut b = subject.materials.priors().map(|p| p.mean);
    b[0] *= e_scale;
    let modes = truth.assemble(b, &knobs).unwrap().modes(6000.0).unwrap();
    let f = |l: &str| {
        let m = modes.iter().find(|m| m.label == l).unwrap_or_else(|| panic!("truth has no {l}"));
        observe(Quantity::Frequency, m.f_hz, &knobs)
    };
    let mut frequencies: Vec<FrequencyObservation> = FITTED
        .iter()
        .map(|&(l, sd)| FrequencyObservation { label: Some(l.into()), mode: None, f_hz: f(l), sd_hz: sd, holdout: Some(false) })
        .collect();
    frequencies.extend(HELD_OUT.iter().map(|&l| FrequencyObservation {
        label: Some(l.into()),
        mode: None,
        f_hz: f(l),
        sd_hz: 0.01 * f(l),
        holdout: Some(true),
    }));
    Measurements { frequencies, ..Default::default() }
}

fn names(v: &[&str]) -> Vec<String> {
    v.iter().map(|s| s.to_string()).collect()
}

const FAST: DiagnoseOptions = DiagnoseOptions { max_iterations: 30, prior_width_check: false };

#[test]
fn a_withheld_support_spring_is_named_and_closes_the_held_out_gap() {
    // Truth: knee held by 3·10⁵ N/m, E1 4 % off its prior. The library subset includes the
    // right effect and three that cannot mimic it. The support must top the ranking, be named,
    // and close ≥ 70 % of the held-out χ² (the bar for the bench's median held-out shrink).
    let (s, sections) = setup();
    let data = synthetic(&s, &sections, Knobs { knee_support: 3e5, ..Default::default() }, 1.04);
    let model = TibiaModel::new(&s, sections, 1);
    let problem = Problem { model: &model, subject: &s, base: Knobs::default() };
    let effects = select_effects(Some(&names(&[
        "shear_deformation",
        "knee_support_stiffness",
        "cancellous_end_masses",
        "bone_viscoelastic_damping",
    ])))
    .unwrap();
    let d = diagnose(&problem, &data, &effects, &FAST).unwrap();
    assert_eq!(d.which.ranking[0].effect, "knee_support_stiffness", "{:#?}", d.which.ranking);
    assert_eq!(d.which.verdict, "knee_support_stiffness");
    let k = d.which.ranking[0].parameters.last().unwrap();
    // Posterior within 3 sd of the truth (discretisation differs, so not exact).
    assert!((k.value - 3e5).abs() < 3.0 * k.sd + 0.05 * 3e5, "{k:?}");
    let h = d.how_far.heldout.as_ref().unwrap();
    assert!(h.fraction_closed > 0.7, "{h:?}");
    assert_eq!(d.holdout.chosen_by, "flags");
    // probabilities are a distribution
    let total: f64 = d.which.ranking.iter().map(|r| r.probability).sum();
    assert!((total - 1.0).abs() < 1e-12);
}

#[test]
fn data_the_base_model_explains_give_none() {
    // Truth: the base physics on the finer mesh, E1 3 % off. No effect may be named.
    let (s, sections) = setup();
    let data = synthetic(&s, &sections, Knobs::default(), 0.97);
    let model = TibiaModel::new(&s, sections, 1);
    let problem = Problem { model: &model, subject: &s, base: Knobs::default() };
    let effects = select_effects(Some(&names(&["knee_support_stiffness", "cancellous_end_masses", "shear_deformation"]))).unwrap();
    let d = diagnose(&problem, &data, &effects, &FAST).unwrap();
    assert_eq!(d.which.verdict, "none", "{:#?}", d.which.ranking);
    assert!(d.which.ambiguity_set.contains(&"none".to_string()));
}

#[test]
fn an_effect_outside_the_library_is_unexplained() {
    // Truth: a strong knee support, but the library offered lacks any support: nothing may
    // pass the check, and the verdict must say so rather than name a wrong effect.
    let (s, sections) = setup();
    let data = synthetic(&s, &sections, Knobs { knee_support: 4e5, ..Default::default() }, 1.0);
    let model = TibiaModel::new(&s, sections, 1);
    let problem = Problem { model: &model, subject: &s, base: Knobs::default() };
    let effects = select_effects(Some(&names(&["marrow_mass", "flesh_damping"]))).unwrap();
    let d = diagnose(&problem, &data, &effects, &FAST).unwrap();
    assert_eq!(d.which.verdict, "unexplained", "{:#?}", d.which.ranking);
}

#[test]
fn automatic_holdout_takes_the_highest_modes() {
    let (s, sections) = setup();
    let mut data = synthetic(&s, &sections, Knobs::default(), 1.0);
    for f in &mut data.frequencies {
        f.holdout = None;
    }
    let model = TibiaModel::new(&s, sections, 1);
    let problem = Problem { model: &model, subject: &s, base: Knobs::default() };
    let (obs, h) = tibiafmu::diagnosis::observations(&problem, &data).unwrap();
    assert_eq!(h.chosen_by, "auto");
    // 11 observations → round(11/4) = 3 held out: the three highest frequencies.
    let mut f: Vec<(f64, bool)> = obs.iter().map(|o| (o.value, o.holdout)).collect();
    f.sort_by(|a, b| b.0.total_cmp(&a.0));
    assert!(f[..3].iter().all(|x| x.1) && f[3..].iter().all(|x| !x.1), "{f:?}");
}

#[test]
fn unlabelled_frequencies_pair_with_the_nearest_mode() {
    let (s, sections) = setup();
    let mut data = synthetic(&s, &sections, Knobs::default(), 1.0);
    for f in &mut data.frequencies {
        f.label = None;
    }
    let model = TibiaModel::new(&s, sections, 1);
    let problem = Problem { model: &model, subject: &s, base: Knobs::default() };
    let (obs, _) = tibiafmu::diagnosis::observations(&problem, &data).unwrap();
    let expected: Vec<&str> = FITTED.iter().map(|x| x.0).chain(HELD_OUT).collect();
    let got: Vec<&str> = obs.iter().map(|o| o.label.as_str()).collect();
    assert_eq!(got, expected);
}

#[test]
fn measurement_file_errors_name_the_field() {
    use tibiafmu::estimation::Measurements as M;
    let cases = [
        (r#"{"frequencies": [{"type": "FML-1", "f_hz": 431, "sd_hz": 0}]}"#, "frequencies[0].sd_hz"),
        (r#"{"frequencies": [{"type": "XX-1", "f_hz": 431, "sd_hz": 1}]}"#, "frequencies[0].type"),
        (
            r#"{"frequencies": [{"type": "FML-1", "f_hz": 431, "sd_hz": 1}, {"type": "FML-1", "f_hz": 432, "sd_hz": 1}]}"#,
            "frequencies[1].type",
        ),
        (r#"{"frequencies": [{"type": "FML-1", "f_hz": "x", "sd_hz": 1}]}"#, "frequencies[0].f_hz"),
        (r#"{"frfs": [{"excitation": "a", "sensor": "b", "f_hz": [1, 2], "magnitude": [1]}]}"#, "frfs[0].accelerance"),
        (r#"{"frfs": [{"excitation": "a", "sensor": "b", "f_hz": [2, 1], "magnitude": [1, 1]}]}"#, "frfs[0].f_hz"),
        (
            r#"{"strains": [{"gauge": "g", "t_s": [0, 1], "microstrain": [1], "sd_microstrain": 1, "loads": "x.csv"}]}"#,
            "strains[0].microstrain",
        ),
        (r#"{}"#, "no observations"),
    ];
    for (text, needle) in cases {
        let e = M::from_json(text).unwrap_err().to_string();
        assert!(e.contains(needle), "{text}: {e}");
    }
    // seed 000's transcription reads as it is
    let seed = std::fs::read_to_string(concat!(env!("CARGO_MANIFEST_DIR"), "/tests/data/thomsen1990_excised_tibia.json")).unwrap();
    assert_eq!(M::from_json(&seed).unwrap().frequencies.len(), 7);
}

#[test]
fn small_bench_identifies_separable_effects_and_reports_confounding() {
    // Three effects, three replicates each at 1× noise. Support stiffness and end masses are
    // strong and distinct signatures at 1× noise; marrow mass is absorbed by the calibrated
    // marrow density and must come out confounded with "none".
    let (s, sections) = setup();
    let settings = BenchSettings {
        replicates: 3,
        noise_levels: vec![1.0],
        effects: select_effects(Some(&names(&["knee_support_stiffness", "cancellous_end_masses", "marrow_mass"]))).unwrap(),
        data: vec![bench::DataKind::Frequencies],
        ..Default::default()
    };
    let r = &bench::run(&s, &sections, &settings).unwrap()[0];
    assert!(r.skipped.is_empty(), "{:?}", r.skipped);
    assert!(r.separable.contains(&"knee_support_stiffness".to_string()), "{:?}", r.confounded_pairs);
    assert!(r.confounded_pairs.iter().any(|p| p[0] == "marrow_mass" && p[1] == "none"), "{:?}", r.confounded_pairs);
    assert!(r.top1_accuracy_separable >= 0.9, "{}", bench::summary(r));
    assert!(r.ambiguity_coverage >= 0.9, "{}", bench::summary(r));
    assert!(r.false_positive_none <= 0.34, "{}", bench::summary(r));
    assert!(r.median_heldout_shrink >= 0.7, "{}", bench::summary(r));
    let total: usize = r.confusion.values().flat_map(|m| m.values()).sum();
    assert_eq!(total, 4 * 3);
}

/// Diagnoses of seed-000-style FRFs (1× noise) of the finer truth with each of `truths`, in
/// order from one random stream, offering `effects`.
fn frf_diagnoses<const N: usize>(effects: &[&str], seed: u64, truths: [Knobs; N]) -> [tibiafmu::diagnosis::Diagnosis; N] {
    use rand::SeedableRng;
    let (s, sections) = setup();
    let truth = TibiaModel::new(&s, sections.clone(), 2);
    let model = TibiaModel::new(&s, sections, 1);
    let problem = Problem { model: &model, subject: &s, base: Knobs::default() };
    let effects = select_effects(Some(&names(effects))).unwrap();
    let b = s.materials.priors().map(|p| p.mean);
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(seed);
    truths.map(|kn| {
        let data = bench::measure(&s, &truth, b, &kn, bench::DataKind::Frf, 1.0, &mut rng).unwrap();
        diagnose(&problem, &data, &effects, &FAST).unwrap()
    })
}

#[test]
fn frf_damping_trend_separates_flesh_from_bone_damping() {
    // Frequency data cannot see damping at all; FRFs can. Truth: viscous flesh damping of
    // 1.2 % at 1 kHz (ζ ∝ 1/f) on a 1.9 % base, measured as seed 000's hammer FRFs with 2 %
    // noise. The diagnosis, given only the FRFs, must extract the peaks, name flesh damping
    // over hysteretic bone damping (constant ζ plus dispersion) and the base model.
    let truths =
        [Knobs { base_damping: 0.019, flesh_damping: 0.012, ..Default::default() }, Knobs { base_damping: 0.019, ..Default::default() }];
    let [d, base] = frf_diagnoses(&["flesh_damping", "bone_viscoelastic_damping", "knee_support_stiffness"], 7, truths);
    assert_eq!(d.data, "frf");
    assert!(d.where_.residuals.iter().any(|r| r.quantity == tibiafmu::diagnosis::Quantity::Damping), "no damping extracted");
    assert_eq!(d.which.verdict, "flesh_damping", "{}", tibiafmu::diagnosis::report::summary(&d));
    let z = d.which.ranking[0].parameters.last().unwrap();
    assert!((z.value - 0.012).abs() < 3.0 * z.sd + 0.002, "{z:?}");
    assert_eq!(base.which.verdict, "none", "{}", tibiafmu::diagnosis::report::summary(&base));
}

#[test]
fn an_frf_peak_the_base_model_lacks_is_paired_by_the_support_that_makes_it() {
    // An ankle support of 3e5 N/m turns the free-free bone's rigid-body motion into resonances
    // in the fitted band, which no mode of the base model is near. Such a peak is kept: the
    // support candidate pairs it with its own support mode (S-k) and fits it, every other
    // candidate scores it as a peak that could be anywhere in the band. The support must win
    // and its posterior stiffness lie within 3 sd (+10 %, the finer truth mesh) of the truth.
    let truth = Knobs { base_damping: 0.02, ankle_support: 3e5, ..Default::default() };
    let [d] = frf_diagnoses(&["ankle_support_stiffness", "anisotropic_shear_modulus", "flesh_added_mass"], 11, [truth]);
    assert!(!d.holdout.unpaired_peaks_hz.is_empty(), "the support resonance was not seen as extra");
    assert_eq!(d.which.ranking[0].effect, "ankle_support_stiffness", "{}", tibiafmu::diagnosis::report::summary(&d));
    let k = d.which.ranking[0].parameters.last().unwrap();
    assert!((k.value - 3e5).abs() < 3.0 * k.sd + 3e4, "{k:?}");
}
