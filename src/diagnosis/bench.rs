//! Proof on withheld effects (`tibiafmu diagnose-bench`): for each effect of the library and
//! for "none", synthetic measurements come from a richer truth than the model under test —
//! the effect switched on at a physiological magnitude drawn at random, material values drawn
//! from their priors, a finer discretisation (two elements per station interval) — plus
//! Gaussian noise at a multiple of the seed's sd. The base model gets the data with the effect
//! withheld and the diagnosis is scored. Never the inverse crime: the truth is never the model
//! being fitted.
//!
//! Three kinds of data for the tibia (and `leg_frf` for the leg, `run_leg`):
//! - `frequencies`: seed 000's seven measured modes with their sd (fitted), and the four modes
//!   the seed saw as uncertain peaks (T-2, L-1, FML-4, FAP-4) at 1 % sd, held out;
//! - `frf`: the free-free tibia's accelerance driven obliquely at the anteromedial mid-shaft
//!   gauge and read at two accelerometers (as seed 000's hammer tests), 1 Hz resolution with
//!   2 % log-magnitude noise at 1×, 100–2800 Hz fitted and 2600–4500 Hz held out (the bands
//!   overlap so a mode near 2.8 kHz is read whole); the truth's modal damping is drawn in seed
//!   000's 1.7–2.5 %. The diagnosis sees only the FRFs and extracts their peaks' frequencies and
//!   damping ratios itself;
//! - `strains`: every gauge's axial strain (and the rosette's shear strain) under the bundled
//!   OpenSim walk's joint loads every 20 ms, 10 µε noise at 1×, the last quarter in time
//!   (1.64–1.98 s) held out.

use std::collections::BTreeMap;

use nalgebra::{Complex, DMatrix, DVector};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, Normal};
use rayon::prelude::*;
use serde::Serialize;

use super::effects::{Effect, EffectParameter, Knobs, LegKnobs, LIBRARY};
use super::frf_modal::{accelerance, point_weights};
use super::leg_model::{self, leg_form, Channel, LegForward, LegProblem};
use super::strain;
use super::tibia_candidate::tibia_candidate;
use super::tibia_model::{observe, Quantity, TibiaModel};
use super::{diagnose, observations, DiagnoseOptions, DiagnosisError, Observation, Problem};
use crate::estimation::Forward;
use crate::estimation::{FrequencyObservation, FrfObservation, Measurements, StrainComponent, StrainObservation};
use crate::section::StationSection;
use crate::subject::{GaugeKind, Subject};

/// Fitted observables and their 1× sd [Hz] (seed 000 table 1).
pub const FITTED: [(&str, f64); 7] =
    [("FML-1", 1.0), ("FAP-1", 2.0), ("T-1", 4.0), ("FML-2", 3.0), ("FAP-2", 10.0), ("FML-3", 23.0), ("FAP-3", 68.0)];
/// Held-out observables (sd 1 % of the frequency at 1×).
pub const HELD_OUT: [&str; 4] = ["T-2", "L-1", "FML-4", "FAP-4"];
const HELD_OUT_SD_FRACTION: f64 = 0.01;
/// FRF bands [Hz]: fitted, held out; resolution; log-magnitude noise at 1×.
const FRF_FITTED_HZ: (f64, f64) = (100.0, 2800.0);
const FRF_HELD_OUT_HZ: (f64, f64) = (2600.0, 4500.0);
const FRF_STEP_HZ: f64 = 1.0;
const FRF_SD_REL: f64 = 0.02;

/// What the synthetic measurements are.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, clap::ValueEnum)]
#[serde(rename_all = "lowercase")]
pub enum DataKind {
    Frequencies,
    Frf,
    /// FRFs of seed 001's viscoelastic leg (`diagnose --model leg`), run 6's laws and springs.
    #[serde(rename = "leg_frf")]
    LegFrf,
    /// Gauge strains under the bundled OpenSim walk's joint loads.
    Strains,
}

/// Strain bench: samples every 20 ms (seed 002's capture rate) over the bundled walk, the last
/// quarter in time held out; gauge noise at 1× [microstrain].
const STRAIN_STEP_S: f64 = 0.02;
const STRAIN_HELD_OUT_FROM_S: f64 = 1.625;
const STRAIN_SD_MICROSTRAIN: f64 = 10.0;

#[derive(Clone, Debug)]
pub struct BenchSettings {
    pub replicates: usize,
    pub noise_levels: Vec<f64>,
    pub seed: u64,
    /// Elements per station interval of the truth model (the model under test uses 1).
    pub truth_elements_per_segment: usize,
    /// Effects in play (default: the whole library).
    pub effects: Vec<&'static Effect>,
    pub data: Vec<DataKind>,
}

impl Default for BenchSettings {
    fn default() -> Self {
        BenchSettings {
            replicates: 10,
            noise_levels: vec![1.0, 2.0],
            seed: 2026,
            truth_elements_per_segment: 2,
            effects: LIBRARY.iter().collect(),
            data: vec![DataKind::Frequencies, DataKind::Frf],
        }
    }
}

/// One replicate's outcome.
#[derive(Clone, Debug, Serialize)]
pub struct Trial {
    pub truth: String,
    pub replicate: usize,
    pub truth_parameters: Vec<f64>,
    pub top1: String,
    pub verdict: String,
    pub ambiguity_set: Vec<String>,
    /// 1 − χ²_held-out(base + true effect) / χ²_held-out(base).
    pub heldout_shrink: Option<f64>,
}

impl Trial {
    /// The outcome of diagnosing data made by `truth` (None: no effect).
    fn of(truth: Option<&Effect>, replicate: usize, truth_parameters: Vec<f64>, d: &super::Diagnosis) -> Trial {
        let chi_h = |n: &str| d.which.ranking.iter().find(|r| r.effect == n).and_then(|r| r.chi2_per_obs_heldout);
        let heldout_shrink = match (truth, chi_h("none")) {
            (Some(e), Some(c0)) if c0 > 0.0 => chi_h(e.name).map(|c| 1.0 - c / c0),
            _ => None,
        };
        Trial {
            truth: truth.map_or("none", |e| e.name).to_string(),
            replicate,
            truth_parameters,
            top1: d.which.ranking[0].effect.clone(),
            verdict: d.which.verdict.clone(),
            ambiguity_set: d.which.ambiguity_set.clone(),
            heldout_shrink,
        }
    }
}

/// The score at one noise level.
#[derive(Clone, Debug, Serialize)]
pub struct BenchReport {
    pub data: DataKind,
    pub noise: f64,
    pub replicates: usize,
    /// Top-1 accuracy over replicates whose truth is an effect the data can separate.
    pub top1_accuracy_separable: f64,
    /// Fraction of all replicates (every truth, "none" included) whose truth is in the ambiguity set.
    pub ambiguity_coverage: f64,
    /// Fraction of "none" truths for which the verdict names an effect.
    pub false_positive_none: f64,
    /// Median held-out gap shrinkage when the true (separable) effect is added.
    pub median_heldout_shrink: f64,
    pub separable: Vec<String>,
    /// `[a, b, why]`; `b` is "none" for an effect too small to see.
    pub confounded_pairs: Vec<[String; 3]>,
    pub confusion: BTreeMap<String, BTreeMap<String, usize>>,
    /// Replicates that could not be scored, with the reason (e.g. the truth lost a mode
    /// label to a fibula mode).
    pub skipped: Vec<String>,
    pub trials: Vec<Trial>,
}

fn labels() -> Vec<String> {
    FITTED.iter().map(|x| x.0.to_string()).chain(HELD_OUT.iter().map(|x| x.to_string())).collect()
}

/// Draws a truth for `effect` (None: no effect): material values from their priors, the
/// effect's parameters at a physiological departure from the base, and (for FRFs) a modal
/// damping in seed 000's measured range.
pub fn draw_truth(subject: &Subject, effect: Option<&Effect>, kind: DataKind, rng: &mut ChaCha8Rng) -> ([f64; 5], Knobs, Vec<f64>) {
    let pri = subject.materials.priors();
    let b = pri.map(|p| match p.sd {
        Some(sd) => {
            let v: f64 = Normal::new(p.mean, sd).unwrap().sample(rng);
            v.max(0.3 * p.mean)
        }
        None => p.mean,
    });
    let mut kn = Knobs::default();
    if kind == DataKind::Frf {
        kn.base_damping = rng.gen_range(0.017..=0.025);
    }
    let mut theta = Vec::new();
    if let Some(e) = effect {
        for p in e.parameters {
            let off = if p.off.is_nan() { subject.materials.compact.g_over_e } else { p.off };
            let mag = rng.gen_range(p.truth[0]..=p.truth[1]);
            let sign = if p.signed && rng.gen_bool(0.5) { -1.0 } else { 1.0 };
            theta.push((off + sign * mag).clamp(p.lo, p.hi));
        }
        (e.apply)(&mut kn, &theta);
    }
    (b, kn, theta)
}

/// Synthetic measurements of one truth.
pub fn measure(
    subject: &Subject,
    model: &TibiaModel,
    b: [f64; 5],
    kn: &Knobs,
    kind: DataKind,
    noise: f64,
    rng: &mut ChaCha8Rng,
) -> Option<Measurements> {
    let sys = model.assemble(b, kn).ok()?;
    match kind {
        // the leg's measurements are made by its own model (run_leg)
        DataKind::LegFrf => None,
        DataKind::Strains => {
            // every gauge's axial strain, and the rosette's shear too, fitted and held-out parts
            let t: Vec<f64> = (0..=74).map(|i| (50.0 + 100.0 * STRAIN_STEP_S * i as f64) / 100.0).collect();
            let mut template = Measurements::default();
            for g in &subject.gauges {
                let components: &[StrainComponent] = match g.kind {
                    GaugeKind::Rosette => &[StrainComponent::Axial, StrainComponent::Shear],
                    GaugeKind::Axial => &[StrainComponent::Axial],
                };
                for &component in components {
                    for hold in [false, true] {
                        let t_s: Vec<f64> = t.iter().copied().filter(|&x| (x >= STRAIN_HELD_OUT_FROM_S) == hold).collect();
                        template.strains.push(StrainObservation {
                            gauge: g.name.clone(),
                            component,
                            microstrain: vec![0.0; t_s.len()],
                            t_s,
                            sd_microstrain: STRAIN_SD_MICROSTRAIN * noise,
                            loads: strain::GAIT2392.into(),
                            frame: crate::runtime::LoadFrame::OpensimTibia,
                            holdout: Some(hold),
                        });
                    }
                }
            }
            let samples = strain::observations(subject, &template).ok()?;
            let infl = strain::influence(model, b, kn).ok()?;
            let mut next = samples.iter();
            for s in &mut template.strains {
                for v in &mut s.microstrain {
                    let truth = strain::predict(&infl, next.next()?.strain.as_ref()?);
                    *v = truth + Normal::new(0.0, s.sd_microstrain).unwrap().sample(rng);
                }
            }
            Some(template)
        }
        DataKind::Frequencies => {
            let modes = sys.modes(6000.0).ok()?;
            let f: Vec<f64> = labels()
                .iter()
                .map(|l| modes.iter().find(|m| &m.label == l).map(|m| observe(Quantity::Frequency, m.f_hz, kn)))
                .collect::<Option<_>>()?;
            let sds = FITTED.iter().map(|x| x.1).chain(f[FITTED.len()..].iter().map(|f| HELD_OUT_SD_FRACTION * f));
            let frequencies = labels()
                .into_iter()
                .zip(&f)
                .zip(sds)
                .enumerate()
                .map(|(i, ((l, &fv), sd))| FrequencyObservation {
                    label: Some(l),
                    mode: None,
                    f_hz: fv + Normal::new(0.0, sd * noise).unwrap().sample(rng),
                    sd_hz: sd * noise,
                    holdout: Some(i >= FITTED.len()),
                })
                .collect();
            Some(Measurements { frequencies, ..Default::default() })
        }
        DataKind::Frf => {
            let n = sys.k.nrows();
            let node = |station: usize| sys.tibia.station_node(station);
            let unit = |v: [f64; 3]| {
                let l = (v[0] * v[0] + v[1] * v[1] + v[2] * v[2]).sqrt();
                [v[0] / l, v[1] / l, v[2] / l]
            };
            let g = subject.gauge("anteromedial_midshaft")?;
            let drive = point_weights(n, node(g.station), [g.point[0], 0.0, g.point[1]], unit([0.7, 0.3, 0.65]));
            let dirs = [unit([0.5, 0.4, -0.77]), unit([-0.6, 0.35, 0.72])];
            let mut frfs = Vec::new();
            for (k, a) in subject.accelerometers.iter().take(2).enumerate() {
                // an accelerometer with its own mass reads its own motion (the sensor DOFs)
                let sensor = if k == 0 && kn.sensor.is_some() {
                    let mut w = DVector::zeros(n);
                    for d in 0..3 {
                        w[n - 3 + d] = dirs[k][d];
                    }
                    w
                } else {
                    point_weights(n, node(a.station), [a.point[0], 0.0, a.point[1]], dirs[k])
                };
                for (band, hold) in [(FRF_FITTED_HZ, false), (FRF_HELD_OUT_HZ, true)] {
                    let f: Vec<f64> = (0..).map(|i| band.0 + i as f64 * FRF_STEP_HZ).take_while(|&f| f <= band.1).collect();
                    let sd = FRF_SD_REL * noise;
                    let acc = accelerance(&sys.k, &sys.m, kn, &drive, &sensor, &f)
                        .into_iter()
                        .map(|c| {
                            let (lr, ph): (f64, f64) =
                                (Normal::new(0.0, sd).unwrap().sample(rng), Normal::new(0.0, sd).unwrap().sample(rng));
                            let (s, cph) = ph.sin_cos();
                            let e = lr.exp();
                            [e * (c[0] * cph - c[1] * s), e * (c[0] * s + c[1] * cph)]
                        })
                        .collect();
                    frfs.push(FrfObservation {
                        excitation: g.name.clone(),
                        sensor: a.name.clone(),
                        f_hz: f,
                        accelerance: Some(acc),
                        magnitude: None,
                        coherence: None,
                        sd_rel: sd,
                        holdout: Some(hold),
                    });
                }
            }
            Some(Measurements { frfs, ..Default::default() })
        }
    }
}

/// Which effects the fitted data can separate, decided before any run from the linearised
/// problem at the prior means: each candidate c is a linear-Gaussian model of the whitened
/// fitted frequencies, `y = J_b z + s_c u + ε` (materials z ~ N(0, I), the effect's amplitude
/// u ~ N(0, σ_c²), noise ε ~ N(0, I)), whose evidence is exact. For data made by effect a at its
/// typical magnitude (plus material scatter and noise), the expected log Bayes factor of a over
/// b is computed in closed form; a pair is confounded when it falls below ln 3 ("not worth
/// more than a bare mention", Kass & Raftery 1995). b = "none" means a is too small to see.
pub(super) fn confounding(
    problem: &Problem,
    template: &[Observation],
    effects: &[&'static Effect],
) -> Result<(Vec<String>, Vec<[String; 3]>), DiagnosisError> {
    // fitted observations the base model pairs: an unmatched extra peak (noise can make one)
    // has no mode, hence no signature
    let obs: Vec<Observation> = template.iter().filter(|o| !o.holdout && !o.unmatched()).cloned().collect();
    let rows: Vec<usize> = (0..obs.len()).collect();
    let base = tibia_candidate(problem, None, &obs, rows.clone(), 1.0);
    let theta0: Vec<f64> = base.params.iter().map(|p| p.mean).collect();
    let jb = base.full_jacobian(&theta0)?;
    let n = obs.len();
    let jbz = DMatrix::from_fn(n, jb.ncols(), |i, c| jb[(i, c)] * base.params[c].sd / obs[i].sd);
    let mut sig: Vec<Signature> = Vec::new();
    for &e in effects {
        let cf = tibia_candidate(problem, Some(e), &obs, rows.clone(), 1.0);
        let theta: Vec<f64> = cf.params.iter().map(|p| p.mean.clamp(p.lo, p.hi)).collect();
        let j = cf.full_jacobian(&theta)?;
        let k = theta.len() - e.parameters.len(); // the effect's first parameter
        let p = &e.parameters[0];
        let s = DVector::from_iterator(n, (0..n).map(|i| j[(i, k)] / obs[i].sd));
        sig.push((e.name.to_string(), s, p.prior_sd, 0.5 * (p.truth[0] + p.truth[1])));
    }
    Ok(confounded_pairs(&jbz, &sig))
}

/// An effect's whitened signature for the a-priori separability analysis: its name, the
/// whitened change of every observation per unit amplitude, the amplitude's prior sd and its
/// typical magnitude.
pub type Signature = (String, DVector<f64>, f64, f64);

/// The a-priori separability analysis in closed form, from the base model's whitened
/// Jacobian `jbz` (prior-sd units) and each effect's whitened signature `(name, s, prior sd,
/// typical magnitude)`: every model is linear-Gaussian there, so the expected log Bayes factor of
/// a over b for data made by a is exact. Returns the separable effects and the confounded pairs.
pub fn confounded_pairs(jbz: &DMatrix<f64>, effects: &[Signature]) -> (Vec<String>, Vec<[String; 3]>) {
    let n = jbz.nrows();
    let c_none = DMatrix::identity(n, n) + jbz * jbz.transpose();
    let mut sig: Vec<Signature> = vec![("none".into(), DVector::zeros(n), 0.0, 0.0)];
    sig.extend(effects.iter().cloned());
    let cov = |c: usize| -> DMatrix<f64> {
        let (_, s, sd, _) = &sig[c];
        &c_none + s * s.transpose() * (sd * sd)
    };
    let expected_log_evidence = |c: usize, truth: usize| -> f64 {
        let cc = cov(c).cholesky().expect("covariances are positive definite");
        let y = &sig[truth].1 * sig[truth].3;
        let quad = y.dot(&cc.solve(&y));
        let tr = cc.solve(&c_none).trace();
        let log_det: f64 = 2.0 * cc.l().diagonal().iter().map(|d| d.ln()).sum::<f64>();
        -0.5 * (quad + tr + log_det)
    };
    let threshold = 3f64.ln();
    let mut pairs = Vec::new();
    for a in 1..sig.len() {
        let own = expected_log_evidence(a, a);
        for b in 0..sig.len() {
            if b == a {
                continue;
            }
            let bf = own - expected_log_evidence(b, a);
            if bf < threshold {
                let (na, nb) = (sig[a].0.clone(), sig[b].0.clone());
                if b > 0 && pairs.iter().any(|p: &[String; 3]| p[0] == nb && p[1] == na) {
                    continue;
                }
                let why = if b == 0 {
                    format!(
                        "at its typical magnitude, data made by it favour it over the base model by an expected Bayes factor of only {:.2}",
                        bf.exp()
                    )
                } else {
                    format!(
                        "data made by {na} at its typical magnitude favour it over {nb} by an expected Bayes factor of only {:.2}",
                        bf.exp()
                    )
                };
                pairs.push([na, nb, why]);
            }
        }
    }
    let separable = sig[1..].iter().map(|x| x.0.clone()).filter(|n| !pairs.iter().any(|p| &p[0] == n || &p[1] == n)).collect();
    (separable, pairs)
}

/// Runs the benchmark: one report per noise level.
pub fn run(subject: &Subject, sections: &[StationSection], settings: &BenchSettings) -> Result<Vec<BenchReport>, DiagnosisError> {
    let model = TibiaModel::new(subject, sections.to_vec(), 1);
    let truth_model = TibiaModel::new(subject, sections.to_vec(), settings.truth_elements_per_segment);
    let problem = Problem { model: &model, subject, base: Knobs::default() };
    let opts = DiagnoseOptions { prior_width_check: false, ..Default::default() };
    let truths: Vec<Option<&'static Effect>> = std::iter::once(None).chain(settings.effects.iter().map(|&e| Some(e))).collect();
    let mut reports = Vec::new();
    for (di, &kind) in settings.data.iter().enumerate() {
        if kind == DataKind::LegFrf {
            reports.extend(run_leg(subject, settings, di)?);
            continue;
        }
        for (ni, &noise) in settings.noise_levels.iter().enumerate() {
            let rng_for = |ti: usize, rep: usize| {
                ChaCha8Rng::seed_from_u64(settings.seed ^ ((di as u64) << 56) ^ ((ni as u64) << 48) ^ ((ti as u64) << 32) ^ rep as u64)
            };
            // The observation set (labels, sd) of a no-effect truth decides what is separable.
            let mut rng = rng_for(0, 0);
            let (b, kn, _) = draw_truth(subject, None, kind, &mut rng);
            let template = measure(subject, &truth_model, b, &kn, kind, noise, &mut rng)
                .ok_or_else(|| DiagnosisError::Data("the no-effect truth lost a mode label".into()))?;
            let (template, _) = observations(&problem, &template)?;
            let (separable, confounded_pairs) = confounding(&problem, &template, &settings.effects)?;
            let report = score(kind, noise, settings, &truths, separable, confounded_pairs, |ti, rep| {
                let truth = truths[ti];
                let name = truth.map_or("none", |e| e.name);
                let mut rng = rng_for(ti, rep);
                let (b, kn, theta) = draw_truth(subject, truth, kind, &mut rng);
                let Some(data) = measure(subject, &truth_model, b, &kn, kind, noise, &mut rng) else {
                    return Err(format!("truth {name} replicate {rep}: the truth model lost a mode label"));
                };
                let d = diagnose(&problem, &data, &settings.effects, &opts).map_err(|e| format!("truth {name} replicate {rep}: {e}"))?;
                Ok(Trial::of(truth, rep, theta, &d))
            });
            reports.push(report);
        }
    }
    Ok(reports)
}

/// Mesh of the leg bench's truth: three times as many stations as the model under test (whose
/// discretisation error is estimated against twice as many).
pub const LEG_TRUTH_STATIONS_FACTOR: usize = 3;

/// The leg bench: seed 001 run 6's leg (elastic ends) as the base model, each leg-form effect
/// and "none" as truths on a finer mesh, the shaker FRFs of [`measure_leg`].
fn run_leg(subject: &Subject, settings: &BenchSettings, di: usize) -> Result<Vec<BenchReport>, DiagnosisError> {
    use super::leg_model::{self, DiagnosableLeg, LegProblem};
    use crate::leg::MeshDensity;
    let run = crate::viscoelastic::seed_run(6).map_err(DiagnosisError::Data)?;
    let density = MeshDensity::SEED;
    let problem = LegProblem::new(subject, run, density)?;
    let finer = LegProblem::new(subject, run, leg_model::finer(density))?;
    let truth_density = MeshDensity { stations: LEG_TRUTH_STATIONS_FACTOR * (density.stations - 1) + 1, ..density };
    let truth_model = LegProblem::new(subject, run, truth_density)?;
    let effects: Vec<&'static Effect> =
        settings.effects.iter().copied().filter(|e| matches!(e.leg, super::effects::OnTheLeg::Form(_))).collect();
    let opts = DiagnoseOptions { prior_width_check: false, ..Default::default() };
    let truths: Vec<Option<&'static Effect>> = std::iter::once(None).chain(effects.iter().map(|&e| Some(e))).collect();
    let mut reports = Vec::new();
    for (ni, &noise) in settings.noise_levels.iter().enumerate() {
        let rng_for = |ti: usize, rep: usize| {
            ChaCha8Rng::seed_from_u64(settings.seed ^ ((di as u64) << 56) ^ ((ni as u64) << 48) ^ ((ti as u64) << 32) ^ rep as u64)
        };
        let sd = LEG_SD_REL * noise;
        let mut rng = rng_for(0, 0);
        let (kn, _) = draw_leg_truth(None, &mut rng);
        let template = measure_leg(&truth_model, subject, &kn, sd, &mut rng)?;
        let (jbz, sig) = leg_signatures(&problem, subject, &template, &effects)?;
        let (separable, confounded_pairs) = confounded_pairs(&jbz, &sig);
        let report = score(DataKind::LegFrf, noise, settings, &truths, separable, confounded_pairs, |ti, rep| {
            let truth = truths[ti];
            let name = truth.map_or("none", |e| e.name);
            let mut rng = rng_for(ti, rep);
            let (kn, theta) = draw_leg_truth(truth, &mut rng);
            let fail = |e: DiagnosisError| format!("truth {name} replicate {rep}: {e}");
            let data = measure_leg(&truth_model, subject, &kn, sd, &mut rng).map_err(fail)?;
            let leg = DiagnosableLeg { problem: &problem, finer: &finer, subject };
            let d = diagnose(&leg, &data, &effects, &opts).map_err(fail)?;
            Ok(Trial::of(truth, rep, theta, &d))
        });
        reports.push(report);
    }
    Ok(reports)
}

/// The leg bench's shaker test (seed 001's): driven at the anteromedial mid-shaft, read on the
/// bone there and on the skin over it, [`POINTS_PER_FRF`](super::leg_model::POINTS_PER_FRF) log-spaced points over this band [Hz],
/// with this relative sd of |A| and of the phase at 1× noise (the tibia FRF bench's 2 %).
pub const LEG_BAND_HZ: (f64, f64) = (30.0, 1000.0);
pub const LEG_SD_REL: f64 = 0.02;
pub(super) const LEG_EXCITATION: &str = "anteromedial_midshaft";

/// Synthetic FRFs of the leg `problem` at knobs `kn` (the truth), with log-normal magnitude
/// and normal phase noise of sd `sd_rel`.
pub fn measure_leg(
    problem: &LegProblem,
    subject: &Subject,
    kn: &LegKnobs,
    sd_rel: f64,
    rng: &mut impl rand::Rng,
) -> Result<Measurements, DiagnosisError> {
    use rand_distr::{Distribution, Normal};
    let (lo, hi) = LEG_BAND_HZ;
    let n = leg_model::POINTS_PER_FRF;
    let f_hz: Vec<f64> = (0..n).map(|k| lo * (hi / lo).powf(k as f64 / (n - 1) as f64)).collect();
    let sensors = ["bone", "skin"];
    let channels: Vec<Channel> = sensors
        .iter()
        .enumerate()
        .map(|(k, s)| problem.channel(subject, LEG_EXCITATION, s, &format!("frfs[{k}]")))
        .collect::<Result<_, _>>()?;
    let h = leg_model::sweep(problem, &channels, &f_hz, |_, _| true, kn, &[])?;
    let noise = Normal::new(0.0, sd_rel).map_err(|e| DiagnosisError::Data(e.to_string()))?;
    let frfs = sensors
        .iter()
        .enumerate()
        .map(|(ci, s)| {
            let accelerance = h
                .iter()
                .map(|row| {
                    let z = row[ci].as_ref().expect("every point").0 * Complex::new(noise.sample(rng), noise.sample(rng)).exp();
                    [z.re, z.im]
                })
                .collect();
            crate::estimation::FrfObservation {
                excitation: LEG_EXCITATION.into(),
                sensor: s.to_string(),
                f_hz: f_hz.clone(),
                accelerance: Some(accelerance),
                magnitude: None,
                coherence: None,
                sd_rel,
                holdout: None,
            }
        })
        .collect();
    Ok(Measurements { frfs, ..Default::default() })
}

/// Knobs of a bench truth: base parameters drawn from their priors, `effect` (if any) at a
/// physiological departure drawn from its leg form's `truth` range. Returns the knobs and
/// the effect's parameter values.
pub fn draw_leg_truth(effect: Option<&'static Effect>, rng: &mut impl rand::Rng) -> (LegKnobs, Vec<f64>) {
    use rand_distr::{Distribution, Normal};
    let draw = |p: &EffectParameter, rng: &mut dyn rand::RngCore| -> f64 {
        Normal::new(p.prior_mean, p.prior_sd).unwrap().sample(rng).clamp(p.lo, p.hi)
    };
    let mut kn = LegKnobs { bone_modulus: draw(&leg_model::BASE[0], rng), bone_mass: draw(&leg_model::BASE[1], rng), ..Default::default() };
    let mut theta = Vec::new();
    if let Some(f) = effect.and_then(leg_form) {
        for p in f.parameters {
            let mag = rng.gen_range(p.truth[0]..=p.truth[1]);
            let sign = if p.signed && rng.gen_bool(0.5) { -1.0 } else { 1.0 };
            theta.push((p.off + sign * mag).clamp(p.lo, p.hi));
        }
        (f.apply)(&mut kn, &theta);
    }
    (kn, theta)
}

/// The bench's a-priori separability input: the base model's whitened Jacobian (prior-sd
/// units) and each effect's whitened signature per unit of its first parameter, at the prior
/// means, on the fitted observations of `data` (see [`super::bench::confounded_pairs`]).
pub fn leg_signatures(
    problem: &LegProblem,
    subject: &Subject,
    data: &Measurements,
    effects: &[&'static Effect],
) -> Result<(DMatrix<f64>, Vec<Signature>), DiagnosisError> {
    let (obs, readout, _) = leg_model::observations(problem, subject, data)?;
    let rows: Vec<usize> = (0..obs.len()).filter(|&i| !obs[i].holdout).collect();
    let n = rows.len();
    let forward = |e| LegForward::new(problem, readout.channels(), &readout, &obs, e, false, rows.clone(), 1.0);
    let base = forward(None);
    let mean: Vec<f64> = base.params.iter().map(|p| p.mean).collect();
    let jb = base.jacobian(&mean)?;
    let jbz = DMatrix::from_fn(n, jb.ncols(), |i, c| jb[(i, c)] * base.params[c].sd / obs[rows[i]].sd);
    let mut sig = Vec::new();
    for &e in effects {
        let Some(form) = leg_form(e) else { continue };
        let cf = forward(Some(e));
        let theta: Vec<f64> = cf.params.iter().map(|p| p.mean.clamp(p.lo, p.hi)).collect();
        let j = cf.jacobian(&theta)?;
        let p = &form.parameters[0];
        let s = DVector::from_iterator(n, (0..n).map(|i| j[(i, leg_model::BASE.len())] / obs[rows[i]].sd));
        sig.push((e.name.to_string(), s, p.prior_sd, 0.5 * (p.truth[0] + p.truth[1])));
    }
    Ok((jbz, sig))
}

/// Runs every (truth, replicate) trial and scores them.
fn score(
    data: DataKind,
    noise: f64,
    settings: &BenchSettings,
    truths: &[Option<&'static Effect>],
    separable: Vec<String>,
    mut confounded_pairs: Vec<[String; 3]>,
    trial: impl Fn(usize, usize) -> Result<Trial, String> + Sync,
) -> BenchReport {
    let jobs: Vec<(usize, usize)> = (0..truths.len()).flat_map(|t| (0..settings.replicates).map(move |r| (t, r))).collect();
    let outcomes: Vec<Result<Trial, String>> = jobs.par_iter().map(|&(ti, rep)| trial(ti, rep)).collect();
    let skipped: Vec<String> = outcomes.iter().filter_map(|o| o.as_ref().err().cloned()).collect();
    let trials: Vec<Trial> = outcomes.into_iter().filter_map(Result::ok).collect();
    let mut confusion: BTreeMap<String, BTreeMap<String, usize>> = BTreeMap::new();
    for t in &trials {
        *confusion.entry(t.truth.clone()).or_default().entry(t.top1.clone()).or_default() += 1;
    }
    // Pairs the runs themselves confuse in at least a third of a truth's replicates.
    for (truth, named) in &confusion {
        let total: usize = named.values().sum();
        for (n, &c) in named {
            if n != truth
                && 3 * c >= total
                && total > 0
                && !confounded_pairs.iter().any(|p| (&p[0] == truth && &p[1] == n) || (&p[1] == truth && &p[0] == n))
            {
                confounded_pairs.push([truth.clone(), n.clone(), format!("named instead in {c} of {total} replicates")]);
            }
        }
    }
    let sep: Vec<&Trial> = trials.iter().filter(|t| separable.contains(&t.truth)).collect();
    let frac = |num: usize, den: usize| if den == 0 { f64::NAN } else { num as f64 / den as f64 };
    let top1 = frac(sep.iter().filter(|t| t.top1 == t.truth).count(), sep.len());
    let coverage = frac(trials.iter().filter(|t| t.ambiguity_set.contains(&t.truth)).count(), trials.len());
    let nones: Vec<&Trial> = trials.iter().filter(|t| t.truth == "none").collect();
    let fp = frac(nones.iter().filter(|t| t.verdict != "none" && t.verdict != "unexplained").count(), nones.len());
    let mut shrink: Vec<f64> = sep.iter().filter_map(|t| t.heldout_shrink).collect();
    shrink.sort_by(f64::total_cmp);
    let median = if shrink.is_empty() { f64::NAN } else { shrink[shrink.len() / 2] };
    BenchReport {
        data,
        noise,
        replicates: settings.replicates,
        top1_accuracy_separable: top1,
        ambiguity_coverage: coverage,
        false_positive_none: fp,
        median_heldout_shrink: median,
        separable: separable.clone(),
        confounded_pairs,
        confusion,
        skipped,
        trials,
    }
}

/// A text summary of one report.
pub fn summary(r: &BenchReport) -> String {
    use std::fmt::Write;
    let mut s = String::new();
    let _ = writeln!(s, "data {:?} at {}x noise, {} replicates per truth ({} skipped)", r.data, r.noise, r.replicates, r.skipped.len());
    for k in &r.skipped {
        let _ = writeln!(s, "  skipped: {k}");
    }
    let _ = writeln!(s, "  top-1 accuracy (separable effects)  {:.1} %", 100.0 * r.top1_accuracy_separable);
    let _ = writeln!(s, "  truth in ambiguity set              {:.1} %", 100.0 * r.ambiguity_coverage);
    let _ = writeln!(s, "  false positives on none             {:.1} %", 100.0 * r.false_positive_none);
    let _ = writeln!(s, "  median held-out gap shrinkage       {:.1} %", 100.0 * r.median_heldout_shrink);
    let _ = writeln!(s, "  separable: {}", r.separable.join(", "));
    for p in &r.confounded_pairs {
        let _ = writeln!(s, "  confounded: {} ~ {}: {}", p[0], p[1], p[2]);
    }
    let _ = writeln!(s, "  confusion (truth: named x count):");
    for (t, named) in &r.confusion {
        let row: Vec<String> = named.iter().map(|(n, c)| format!("{n} x{c}")).collect();
        let _ = writeln!(s, "    {t}: {}", row.join(", "));
    }
    s
}

#[cfg(test)]
mod tests {
    use super::super::tibia_model::tests::default_model;
    use super::super::unmatched_label;
    use super::*;

    #[test]
    fn the_bench_separability_analysis_skips_an_unmatched_extra_peak() {
        // At 2x noise a no-effect FRF template once carried an extra peak the base model has
        // no mode for (at 173.1 Hz); the a-priori analysis must leave it out, not fail.
        let (s, model) = default_model();
        let problem = Problem { model: &model, subject: &s, base: Knobs::default() };
        let obs = |label: String, value: f64, extra: Option<f64>| Observation {
            label,
            quantity: Quantity::Frequency,
            value,
            sd: 5.0,
            mode_hz: value,
            holdout: false,
            model_sd: 0.0,
            paired: true,
            extra_band_hz: extra,
            strain: None,
        };
        let mut template: Vec<Observation> = [("FML-1", 420.0), ("FAP-1", 520.0), ("FML-2", 1150.0), ("FAP-2", 1400.0)]
            .iter()
            .map(|&(l, f)| obs(l.into(), f, None))
            .collect();
        template.push(obs(unmatched_label(173.1), 173.1, Some(3000.0)));
        assert!(template[4].unmatched());
        let effects: Vec<&'static Effect> = LIBRARY.iter().take(3).collect();
        let (separable, _) = confounding(&problem, &template, &effects).unwrap();
        assert!(separable.iter().all(|e| effects.iter().any(|x| x.name == e) || e == "none"));
    }
}
