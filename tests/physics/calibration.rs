//! Bayesian calibration: analytic eigen-sensitivities against finite differences, the seed's
//! sum-to-zero identity, recovery of known parameters, and the acceptance fit to Thomsen's
//! measured frequencies.

use std::path::PathBuf;

use tibiafmu::beam::free_free;
use tibiafmu::beam::{BeamModel, ModelOptions};
use tibiafmu::estimation::{calibrate, parse_label, sensitivities, CalibrationOptions, FrequencyObservation, Measurements};
use tibiafmu::material::MaterialValues;

const LABELS: [&str; 7] = ["FML-1", "FAP-1", "T-1", "FML-2", "FAP-2", "FML-3", "FAP-3"];

fn thomsen() -> Measurements {
    let p = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("tests/data/thomsen1990_excised_tibia.json");
    Measurements::from_json(&std::fs::read_to_string(p).expect("tests/data/thomsen1990_excised_tibia.json")).unwrap()
}

fn model() -> (tibiafmu::subject::Subject, BeamModel) {
    let s = tibiafmu::subject::default_subject();
    let m = BeamModel::build(&s, ModelOptions::default()).unwrap();
    (s, m)
}

#[test]
fn sensitivities_match_central_differences() {
    // ∂f/∂b from the appendix formulas vs (f(b+h) - f(b-h)) / 2h with h = 1e-5 b:
    // truncation ~h² f''' ~ 1e-10 relative, round-off ~ eps f / h ~ 1e-11; tolerance 1e-6
    // relative to the largest sensitivity of that frequency.
    let (s, m) = model();
    let v = s.materials.values();
    let modal = free_free(&m, &v).unwrap();
    let x = sensitivities(&m, &modal, &LABELS).unwrap();
    let b = v.to_vec();
    for j in 0..5 {
        let h = 1e-5 * b[j];
        let at = |d: f64| {
            let mut bb = b;
            bb[j] += d;
            let modal = free_free(&m, &MaterialValues::from_vec(bb)).unwrap();
            LABELS.map(|l| modal.by_label(l).unwrap().f_hz)
        };
        let (fp, fm) = (at(h), at(-h));
        for i in 0..LABELS.len() {
            let fd = (fp[i] - fm[i]) / (2.0 * h);
            let scale = (0..5).map(|k| (x[(i, k)] * b[k]).abs()).fold(0.0, f64::max) / b[j];
            assert!((fd - x[(i, j)]).abs() < 1e-6 * scale, "{} d/db{j}: analytic {} vs FD {fd}", LABELS[i], x[(i, j)]);
        }
    }
}

#[test]
fn normalised_sensitivities_sum_to_zero() {
    // Seed A11: Σ_j (b_j/f) ∂f/∂b_j = 0, since scaling every modulus and density by the same
    // factor leaves the frequencies unchanged; and each |normalised sensitivity| <= 0.5.
    let (s, m) = model();
    let v = s.materials.values();
    let modal = free_free(&m, &v).unwrap();
    let x = sensitivities(&m, &modal, &LABELS).unwrap();
    let b = v.to_vec();
    for (i, l) in LABELS.iter().enumerate() {
        let f = modal.by_label(l).unwrap().f_hz;
        let n: Vec<f64> = (0..5).map(|j| b[j] / f * x[(i, j)]).collect();
        assert!(n.iter().sum::<f64>().abs() < 1e-9, "{l}: {n:?}");
        assert!(n.iter().all(|v| v.abs() <= 0.5 + 1e-12), "{l}: {n:?}");
    }
}

#[test]
fn recovers_a_known_modulus() {
    // Frequencies made by the same model with E1 10 % above its prior mean, tight priors on
    // the densities (sd 0.1 %) so the data identify E1: the fit must return E1 within 0.2 %.
    // (An optimiser check, not a validation: the diagnosis never scores on its own model's data.)
    let (s, m) = model();
    let mut truth = s.materials.values();
    truth.e[0] *= 1.1;
    let modal = free_free(&m, &truth).unwrap();
    let data = Measurements {
        frequencies: LABELS.iter().map(|l| FrequencyObservation::labelled(l, modal.by_label(l).unwrap().f_hz, 1.0)).collect(),
        ..Default::default()
    };
    let mut mat = s.materials;
    for p in [&mut mat.compact.density, &mut mat.cancellous.density, &mut mat.marrow.density] {
        p.sd = Some(1e-3 * p.mean);
    }
    let r = calibrate(&m, &mat, &data, &CalibrationOptions::default()).unwrap();
    assert!((r.values.e[0] / truth.e[0] - 1.0).abs() < 2e-3, "E1 {} vs {}", r.values.e[0], truth.e[0]);
    assert!(r.rms_deviation_pct < 0.05, "rms {}", r.rms_deviation_pct);
}

#[test]
fn fits_thomsen_table1_better_than_the_seed() {
    // Better than the seed's fit: RMS <= 2 %, max |dev| <= 4 % (seed table 3: ~3 % and 6 %), every
    // parameter within 3 prior sd, posterior sd below prior sd, and the calibrated model's
    // mode order equal to table 1's.
    let (s, m) = model();
    let data = thomsen();
    let r = calibrate(&m, &s.materials, &data, &CalibrationOptions::default()).unwrap();
    assert!(r.rms_deviation_pct <= 2.0, "RMS {:.2} %", r.rms_deviation_pct);
    assert!(r.max_abs_deviation_pct <= 4.0, "max {:.2} %", r.max_abs_deviation_pct);
    for p in &r.parameters {
        let sd = p.prior_sd.unwrap();
        assert!(((p.value - p.prior) / sd).abs() <= 3.0, "{} = {} is beyond 3 sd of {}", p.name, p.value, p.prior);
        assert!(p.sd.unwrap() < sd, "{}: posterior sd {} not below prior {}", p.name, p.sd.unwrap(), sd);
    }
    assert!(r.iterations < 30);
    let modal = free_free(&m, &r.values).unwrap();
    let order: Vec<String> = modal.modes.iter().take(7).map(|m| m.label()).collect();
    assert_eq!(order, LABELS, "calibrated mode order");
    // predictions exclude fitted modes and reach 4.5 kHz
    assert!(r.predicted.iter().all(|p| !LABELS.contains(&p.label.as_str()) && p.model_hz <= 4500.0));
    assert!(r.predicted.iter().any(|p| p.label == "L-1") && r.predicted.iter().any(|p| p.label == "FML-4"));
}

#[test]
fn measurement_file_errors_name_the_field() {
    let bad = r#"{"measured_frequencies_table1": [{"type": "FML-1", "f_hz": 431, "sd_hz": 1}, {"type": "FLM-2", "f_hz": 1, "sd_hz": 1}]}"#;
    let e = Measurements::from_json(bad).unwrap_err().to_string();
    assert!(e.contains("measured_frequencies_table1[1].type") && e.contains("FLM-2"), "{e}");
    let bad = r#"{"measured_frequencies_table1": [{"type": "FML-1", "f_hz": 431, "sd_hz": -1}]}"#;
    assert!(Measurements::from_json(bad).unwrap_err().to_string().contains("[0].sd_hz"));
    let bad = r#"{"measured_frequencies_table1": [{"type": "FML-1", "f_hz": "x", "sd_hz": 1}]}"#;
    assert!(Measurements::from_json(bad).unwrap_err().to_string().contains("measured_frequencies_table1[0].f_hz"));
    assert_eq!(parse_label("FAP-3").map(|(f, n)| (f.name(), n)), Some(("FAP", 3)));
    assert!(parse_label("FAP-0").is_none());
}
