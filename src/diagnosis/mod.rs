//! Sim-to-real gap diagnosis (DESIGN.md part 4): where the model disagrees with measurements,
//! which unmodelled effect explains it, and how far the gap shrinks once it is added — judged
//! on held-out observations the fits never saw.
//!
//! Every candidate (the base model, "none", and the base model plus one effect of
//! [`effects::LIBRARY`]) is fitted with the same estimator as the calibration (Gauss–Newton
//! with priors, [`crate::estimation::fit`]) over the subject's calibrated material parameters plus the
//! effect's own, and ranked by its Laplace log evidence.

pub mod bench;
pub mod effects;
pub mod frf_modal;
pub mod leg;
pub mod report;
pub mod strain;
pub mod tibia_model;

use nalgebra::{DMatrix, DVector};
use rayon::prelude::*;
use serde::Serialize;

use crate::beam::Family;
use crate::estimation::parse_label;
use crate::estimation::Measurements;
use crate::estimation::{chi2_survival, fit, predictive_check, Fit, FitOptions, Forward, Parameter};
use crate::subject::Subject;
use effects::{Effect, Knobs};
pub use tibia_model::Quantity;
use tibia_model::SUPPORT_PREFIX;
use tibia_model::{observe, observe_df, region_sensitivities, TibiaModel, TibiaModelError, REGIONS};

/// Posterior-predictive p-value below which a candidate fails the held-out check.
pub const PPC_ALPHA: f64 = 0.01;
/// ln 20: the Bayes factor over the base model needed to name an effect when the base model
/// itself explains the data within noise.
pub const STRONG_LOG_BAYES_FACTOR: f64 = 2.995_732_273_553_991;
/// Largest |ln(f_peak / (scale·f_model))| at which an FRF peak is paired with a model mode (6 %).
pub const PAIRING_TOLERANCE: f64 = 0.06;
/// Log-frequency distance within which an extra FRF peak pairs with a candidate's support or
/// fibula mode (`S-k`): wide, since such a mode moves as the square root of an uncertain
/// stiffness and the refit that follows the pairing pulls it onto the peak.
pub const EXTRA_PAIRING_TOLERANCE: f64 = 0.4;
/// Label of an extra peak while no mode is paired with it.
const UNMATCHED_PREFIX: &str = "peak at ";

fn unmatched_label(f_hz: f64) -> String {
    format!("{UNMATCHED_PREFIX}{f_hz:.1} Hz")
}
/// Cumulative posterior probability of the ambiguity set.
pub const AMBIGUITY_MASS: f64 = 0.95;
/// Fraction of the (unflagged) frequencies held out automatically: the highest ones.
pub const AUTO_HOLDOUT_FRACTION: f64 = 0.25;

#[derive(Debug, thiserror::Error)]
pub enum DiagnosisError {
    #[error(transparent)]
    Measurement(#[from] crate::estimation::MeasurementError),
    #[error(transparent)]
    Model(#[from] TibiaModelError),
    #[error("unknown effect \"{0}\" (known: {1})")]
    UnknownEffect(String, String),
    #[error("{0}")]
    Unsupported(String),
    #[error("{0}")]
    Data(String),
}

/// One observation of a modal quantity, paired with a model mode label.
#[derive(Clone, Debug, Serialize)]
pub struct Observation {
    pub label: String,
    pub quantity: Quantity,
    pub value: f64,
    pub sd: f64,
    /// The observed mode's frequency [Hz] (orders, bands and holds out observations).
    pub mode_hz: f64,
    pub holdout: bool,
    /// The base model's discretisation error, included in `sd` ([`add_discretisation_error`]).
    pub model_sd: f64,
    /// The label was found by pairing with a model's modes (FRF peaks, unlabelled
    /// frequencies), so each candidate may re-pair it with its own modes.
    pub paired: bool,
    /// For an FRF peak no base-model mode explains (a support or fibula resonance), the width
    /// [Hz] of the band it was found in: a candidate with no mode for it scores it as a peak
    /// that could have been anywhere in that band (density 1/W) instead of by the Gaussian
    /// likelihood of a predicted one, so models are compared on the same data.
    pub extra_band_hz: Option<f64>,
    /// For a strain sample: which gauge, component, instant and loads.
    #[serde(skip)]
    pub strain: Option<strain::StrainSample>,
}

impl Observation {
    /// `FML-1` for a frequency, `FML-1 damping` for a damping ratio.
    pub fn name(&self) -> String {
        match self.quantity {
            Quantity::Frequency => self.label.clone(),
            Quantity::Damping => format!("{} damping", self.label),
            Quantity::LogMagnitude => format!("{} ln|A|", self.label),
            Quantity::Phase => format!("{} phase", self.label),
            Quantity::Strain => format!("{} at {:.3} s", self.label, self.strain.as_ref().map_or(f64::NAN, |s| s.t_s)),
        }
    }

    fn family(&self) -> Option<Family> {
        parse_label(&self.label).map(|(f, _)| f)
    }

    /// An extra peak that the current labelling leaves without a mode.
    fn unmatched(&self) -> bool {
        self.extra_band_hz.is_some() && self.label.starts_with(UNMATCHED_PREFIX)
    }
}

/// Frequency bands of the where-report [Hz].
pub const BANDS: [(f64, f64); 4] = [(0.0, 1000.0), (1000.0, 2000.0), (2000.0, 3000.0), (3000.0, f64::INFINITY)];

/// What is being diagnosed: the subject's tibia model and its calibration priors.
pub struct Problem<'a> {
    pub model: &'a TibiaModel,
    pub subject: &'a Subject,
    /// The base model's knobs (the seed model by default).
    pub base: Knobs,
}

/// A candidate's forward model: materials with a prior sd, then the effect's parameters.
/// It predicts every observation; `rows` selects what the fit sees. The last evaluation is
/// cached, so the Jacobian after an accepted line-search step costs no extra eigen solve.
struct CandidateForward<'a> {
    problem: &'a Problem<'a>,
    effect: Option<&'static Effect>,
    targets: Vec<(String, Quantity)>,
    rows: Vec<usize>,
    f_max_hz: f64,
    n_materials: usize,
    /// Whether the base model's modal damping ratio is a parameter (after the materials).
    damping: bool,
    free_materials: Vec<usize>,
    params: Vec<Parameter>,
    /// Per target: the strain sample it is, if it is one.
    samples: Vec<Option<strain::StrainSample>>,
    cache: std::cell::RefCell<Option<(Vec<f64>, std::rc::Rc<Evaluation>)>>,
}

struct Evaluation {
    /// Every observation's prediction; NaN for a held-out one whose mode lost its label.
    f: DVector<f64>,
    /// The mode paired with each label (None: a held-out label the model does not show).
    modes: Vec<Option<tibia_model::LabelledMode>>,
}

impl CandidateForward<'_> {
    fn split(&self, theta: &[f64]) -> ([f64; 5], Knobs) {
        let pri = self.problem.subject.materials.priors();
        let mut b = pri.map(|p| p.mean);
        for (k, &j) in self.free_materials.iter().enumerate() {
            b[j] = theta[k];
        }
        let mut kn = self.problem.base;
        let mut k = self.n_materials;
        if self.damping {
            kn.base_damping = theta[k];
            k += 1;
        }
        if let Some(e) = self.effect {
            (e.apply)(&mut kn, &theta[k..]);
        }
        (b, kn)
    }

    fn evaluate(&self, theta: &[f64]) -> Result<std::rc::Rc<Evaluation>, TibiaModelError> {
        if let Some((t, ev)) = self.cache.borrow().as_ref() {
            if t.as_slice() == theta {
                return Ok(ev.clone());
            }
        }
        let (b, kn) = self.split(theta);
        let modal = self.samples.iter().any(Option::is_none);
        let all = if modal { self.problem.model.assemble(b, &kn)?.modes(self.f_max_hz)? } else { Vec::new() };
        // A fitted label must exist; a held-out one may vanish (e.g. T-2 mixing with FAP-3 as
        // it crosses it) without blocking the fit, which never sees it.
        let modes: Vec<Option<tibia_model::LabelledMode>> = self
            .targets
            .iter()
            .zip(&self.samples)
            .map(|((l, _), s)| if s.is_some() { None } else { all.iter().find(|m| &m.label == l).cloned() })
            .collect();
        if let Some(&r) = self.rows.iter().find(|&&r| modes[r].is_none() && self.samples[r].is_none()) {
            return Err(TibiaModelError::MissingMode(self.targets[r].0.clone()));
        }
        let strains = self.strain_predictions(b, &kn)?;
        let f = DVector::from_iterator(
            modes.len(),
            modes
                .iter()
                .zip(&self.targets)
                .zip(strains)
                .map(|((m, (_, q)), e)| e.unwrap_or_else(|| m.as_ref().map_or(f64::NAN, |m| observe(*q, m.f_hz, &kn)))),
        );
        let ev = std::rc::Rc::new(Evaluation { f, modes });
        *self.cache.borrow_mut() = Some((theta.to_vec(), ev.clone()));
        Ok(ev)
    }

    /// The materials and knobs one step of 1e-3 prior sd above and below θ in parameter c
    /// (one-sided at a bound), and the step's width.
    fn central_pair(&self, theta: &[f64], c: usize) -> (([f64; 5], Knobs), ([f64; 5], Knobs), f64) {
        let p = &self.params[c];
        let h = 1e-3 * p.sd;
        let (up, dn) = ((theta[c] + h).min(p.hi), (theta[c] - h).max(p.lo));
        let mut tu = theta.to_vec();
        let mut td = theta.to_vec();
        tu[c] = up;
        td[c] = dn;
        (self.split(&tu), self.split(&td), up - dn)
    }

    /// Each target's strain prediction (None for a modal one).
    fn strain_predictions(&self, b: [f64; 5], kn: &Knobs) -> Result<Vec<Option<f64>>, TibiaModelError> {
        if self.samples.iter().all(Option::is_none) {
            return Ok(vec![None; self.samples.len()]);
        }
        let infl = strain::influence(self.problem.model, b, kn)?;
        Ok(self.samples.iter().map(|s| s.as_ref().map(|s| strain::predict(&infl, s))).collect())
    }

    /// Jacobian of every observation.
    fn full_jacobian(&self, theta: &[f64]) -> Result<DMatrix<f64>, TibiaModelError> {
        let ev = self.evaluate(theta)?;
        let (_, kn0) = self.split(theta);
        let n = ev.modes.iter().flatten().next().map_or(0, |m| m.shape.len());
        let mut j = DMatrix::zeros(self.targets.len(), theta.len());
        let (b0, _) = self.split(theta);
        let sys0 = self.problem.model.assemble(b0, &kn0)?;
        for (c, &mat) in self.free_materials.iter().enumerate() {
            for (i, m) in ev.modes.iter().enumerate().filter_map(|(i, m)| Some((i, m.as_ref()?))) {
                let (qk, qm) = sys0.material_quadratic(self.problem.model, &kn0, mat, &m.shape);
                let df = (qk - m.omega2 * qm) / (8.0 * std::f64::consts::PI.powi(2) * m.f_hz);
                j[(i, c)] = observe_df(self.targets[i].1, m.f_hz, &kn0) * df;
            }
        }
        for c in self.n_materials..self.params.len() {
            // Central difference of the assembly (one-sided at a bound), step 1e-3 prior sd:
            // exact for the knobs that enter K and M linearly.
            let ((bu, ku), (bd, kd), width) = self.central_pair(theta, c);
            let su = self.problem.model.assemble(bu, &ku)?;
            let sd = self.problem.model.assemble(bd, &kd)?;
            // φᵀ ΔK φ over the entries the knob changes (few for most knobs).
            let (dk, dm) = (&su.k - &sd.k, &su.m - &sd.m);
            let entries = |d: &DMatrix<f64>| -> Vec<(usize, usize, f64)> {
                let mut v = Vec::new();
                for c in 0..n {
                    for r in 0..n {
                        let x = d[(r, c)];
                        if x != 0.0 {
                            v.push((r, c, x / width));
                        }
                    }
                }
                v
            };
            let (ek, em) = (entries(&dk), entries(&dm));
            for (i, m) in ev.modes.iter().enumerate().filter_map(|(i, m)| Some((i, m.as_ref()?))) {
                let phi = &m.shape;
                let quad = |e: &[(usize, usize, f64)]| e.iter().map(|&(r, c, x)| phi[r] * x * phi[c]).sum::<f64>();
                let dl = quad(&ek) - m.omega2 * quad(&em);
                let df = dl / (8.0 * std::f64::consts::PI.powi(2) * m.f_hz);
                let q = self.targets[i].1;
                let post = (observe(q, m.f_hz, &ku) - observe(q, m.f_hz, &kd)) / width;
                j[(i, c)] = observe_df(q, m.f_hz, &kn0) * df + post;
            }
        }
        // Strains: central differences of full re-solves (one-sided at a bound), step 1e-3
        // prior sd; the strains are smooth in every parameter, so the error is ~1e-6.
        if self.samples.iter().any(Option::is_some) {
            for c in 0..self.params.len() {
                let ((bu, ku), (bd, kd), width) = self.central_pair(theta, c);
                let (eu, ed) = (self.strain_predictions(bu, &ku)?, self.strain_predictions(bd, &kd)?);
                for (i, (a, b)) in eu.iter().zip(&ed).enumerate() {
                    if let (Some(a), Some(b)) = (a, b) {
                        j[(i, c)] = (a - b) / width;
                    }
                }
            }
        }
        Ok(j)
    }
}

impl Forward for CandidateForward<'_> {
    type Error = TibiaModelError;
    fn predict(&self, theta: &[f64]) -> Result<DVector<f64>, TibiaModelError> {
        let ev = self.evaluate(theta)?;
        Ok(DVector::from_iterator(self.rows.len(), self.rows.iter().map(|&r| ev.f[r])))
    }

    fn jacobian(&self, theta: &[f64]) -> Result<DMatrix<f64>, TibiaModelError> {
        let j = self.full_jacobian(theta)?;
        Ok(DMatrix::from_fn(self.rows.len(), j.ncols(), |a, c| j[(self.rows[a], c)]))
    }
}

/// One candidate's result.
#[derive(Clone, Debug, Serialize)]
pub struct CandidateResult {
    pub effect: String,
    pub log_evidence: f64,
    pub probability: f64,
    pub parameters: Vec<FittedParameter>,
    /// χ² per fitted observation.
    pub chi2_per_obs_fitted: f64,
    pub chi2_per_obs_heldout: Option<f64>,
    /// P(χ² ≥ fitted misfit) with one degree of freedom per fitted observation.
    pub fitted_p_value: f64,
    /// Posterior-predictive p-value of the held-out observations.
    pub heldout_p_value: Option<f64>,
    /// Both p-values at least [`PPC_ALPHA`]: the candidate explains the data within noise.
    pub passes_check: bool,
    pub iterations: usize,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub failure: Option<String>,
    #[serde(skip)]
    predicted: Vec<f64>,
}

impl CandidateResult {
    /// A candidate whose fit failed: ranked last, with the reason.
    pub(super) fn failed(effect: &str, reason: String) -> CandidateResult {
        CandidateResult {
            effect: effect.to_string(),
            log_evidence: f64::NEG_INFINITY,
            probability: 0.0,
            parameters: Vec::new(),
            chi2_per_obs_fitted: f64::NAN,
            chi2_per_obs_heldout: None,
            fitted_p_value: 0.0,
            heldout_p_value: None,
            passes_check: false,
            iterations: 0,
            failure: Some(reason),
            predicted: Vec::new(),
        }
    }

    /// A fitted candidate judged: the fitted rows' χ² p-value and the held-out rows'
    /// posterior-predictive check (noise plus propagated parameter covariance), from every
    /// observation's prediction `pred` and Jacobian `jac` at the posterior mode.
    #[allow(clippy::too_many_arguments)]
    pub(super) fn judged(
        effect: String,
        params: &[Parameter],
        f: &Fit,
        obs: &[Observation],
        rows: &[usize],
        hi: &[usize],
        pred: &DVector<f64>,
        jac: &DMatrix<f64>,
    ) -> CandidateResult {
        let (chi2_h, p_h) = if hi.is_empty() {
            (None, None)
        } else {
            let r = DVector::from_iterator(hi.len(), hi.iter().map(|&i| obs[i].value - pred[i]));
            let jh = DMatrix::from_fn(hi.len(), jac.ncols(), |a, c| jac[(hi[a], c)]);
            let sdh: Vec<f64> = hi.iter().map(|&i| obs[i].sd).collect();
            let chi2_plain: f64 = hi.iter().map(|&i| ((obs[i].value - pred[i]) / obs[i].sd).powi(2)).sum();
            let (_, p) = predictive_check(&r, &sdh, &jh, &f.covariance);
            (Some(chi2_plain / hi.len() as f64), Some(p))
        };
        // A candidate explains the data when neither the fitted misfit nor the held-out
        // prediction is improbable under the stated noise.
        let p_fit = chi2_survival(f.chi2, rows.len());
        let passes = p_fit >= PPC_ALPHA && p_h.is_none_or(|p| p >= PPC_ALPHA);
        let parameters = params
            .iter()
            .enumerate()
            .map(|(k, p)| FittedParameter {
                name: p.name.clone(),
                unit: p.unit,
                prior_mean: p.mean,
                prior_sd: p.sd,
                value: f.theta[k],
                sd: f.covariance[(k, k)].sqrt(),
            })
            .collect();
        CandidateResult {
            effect,
            log_evidence: f.log_evidence,
            probability: 0.0,
            parameters,
            chi2_per_obs_fitted: f.chi2 / rows.len() as f64,
            chi2_per_obs_heldout: chi2_h,
            fitted_p_value: p_fit,
            heldout_p_value: p_h,
            passes_check: passes,
            iterations: f.iterations,
            failure: None,
            predicted: pred.iter().copied().collect(),
        }
    }
}

#[derive(Clone, Debug, Serialize)]
pub struct FittedParameter {
    pub name: String,
    pub unit: &'static str,
    pub prior_mean: f64,
    pub prior_sd: f64,
    pub value: f64,
    pub sd: f64,
}

#[derive(Clone, Debug, Serialize)]
pub struct ResidualEntry {
    #[serde(rename = "type")]
    pub label: String,
    pub quantity: Quantity,
    /// Hz for a frequency, - for a damping ratio, microstrain for a strain.
    pub measured: f64,
    pub model: f64,
    pub sd: f64,
    pub mode_hz: f64,
    /// (measured − model)/sd.
    pub z: f64,
    pub holdout: bool,
    /// A strain sample's instant [s].
    #[serde(skip_serializing_if = "Option::is_none")]
    pub t_s: Option<f64>,
}

#[derive(Clone, Debug, Serialize)]
pub struct Group {
    pub group: String,
    pub n: usize,
    pub chi2: f64,
    /// P(χ² ≥ observed) under the base model: small means a significant disagreement.
    pub p_value: f64,
    pub mean_z: f64,
}

#[derive(Clone, Debug, Serialize)]
pub struct RegionEntry {
    pub region: &'static str,
    pub from_fraction: f64,
    pub to_fraction: f64,
    /// Best-fitting bone stiffness change of this region alone [%], and the χ² it removes
    /// from the fitted observations (after refitting the global material parameters).
    pub stiffness_change_pct: f64,
    pub stiffness_chi2_explained: f64,
    pub mass_change_pct: f64,
    pub mass_chi2_explained: f64,
}

#[derive(Clone, Debug, Serialize)]
pub struct Where {
    pub residuals: Vec<ResidualEntry>,
    pub groups: Vec<Group>,
    pub regions: Vec<RegionEntry>,
}

#[derive(Clone, Debug, Serialize)]
pub struct PriorWidthCheck {
    pub effect: String,
    pub factor: f64,
    pub log_evidence: f64,
    pub top_effect: String,
}

#[derive(Clone, Debug, Serialize)]
pub struct Which {
    pub ranking: Vec<CandidateResult>,
    pub ambiguity_set: Vec<String>,
    pub ambiguity_probability: f64,
    /// An effect name, `"none"` or `"unexplained"`.
    pub verdict: String,
    pub prior_width_sensitivity: Vec<PriorWidthCheck>,
}

#[derive(Clone, Debug, Serialize)]
pub struct Gap {
    pub n: usize,
    pub chi2_per_obs_before: f64,
    pub chi2_per_obs_after: f64,
    pub rms_relative_error_pct_before: f64,
    pub rms_relative_error_pct_after: f64,
    /// 1 − χ²_after/χ²_before.
    pub fraction_closed: f64,
}

#[derive(Clone, Debug, Serialize)]
pub struct HowFar {
    /// The effect added (the verdict, or the best-ranked effect when the verdict is none or
    /// unexplained).
    pub effect: String,
    pub fitted: Gap,
    pub heldout: Option<Gap>,
}

#[derive(Clone, Debug, Serialize)]
pub struct Holdout {
    /// "flags" (from the file) or "auto" (the highest frequencies).
    pub chosen_by: &'static str,
    pub observations: Vec<String>,
    /// FRF peaks with no base-model mode within [`PAIRING_TOLERANCE`]: resonances the model
    /// lacks (supports, fibula, sensor). Each stays an observation that a candidate with such a
    /// mode pairs and fits (see [`Observation::extra_band_hz`]).
    pub unpaired_peaks_hz: Vec<f64>,
}

#[derive(Clone, Debug, Serialize)]
pub struct Diagnosis {
    pub data: String,
    pub model: &'static str,
    pub holdout: Holdout,
    #[serde(rename = "where")]
    pub where_: Where,
    pub which: Which,
    pub how_far: HowFar,
    /// `[effect, why]` for effects asked for that the model cannot carry (the leg's beams).
    #[serde(skip_serializing_if = "Vec::is_empty")]
    pub not_applicable: Vec<[String; 2]>,
}

/// Options of a diagnosis run.
#[derive(Clone, Debug)]
pub struct DiagnoseOptions {
    pub max_iterations: usize,
    /// Refit the best effects with their prior sd halved and doubled.
    pub prior_width_check: bool,
}

impl Default for DiagnoseOptions {
    fn default() -> Self {
        DiagnoseOptions { max_iterations: 30, prior_width_check: true }
    }
}

/// How far up the spectrum modes are labelled when the highest observed mode is at `top_hz`:
/// far enough that an effect moving it up by tens of percent keeps its label.
fn labelling_limit_hz(top_hz: f64) -> f64 {
    1.6 * top_hz + 500.0
}

/// Resolves effect names (`None`: the whole library).
pub fn select_effects(names: Option<&[String]>) -> Result<Vec<&'static Effect>, DiagnosisError> {
    match names {
        None => Ok(effects::LIBRARY.iter().collect()),
        Some(list) => list
            .iter()
            .map(|n| {
                effects::find(n).ok_or_else(|| {
                    DiagnosisError::UnknownEffect(n.clone(), effects::LIBRARY.iter().map(|e| e.name).collect::<Vec<_>>().join(", "))
                })
            })
            .collect(),
    }
}

/// Pairs the measurements with model mode labels and splits off the held-out ones. FRFs are
/// reduced to their peaks' frequencies and damping ratios ([`frf_modal::extract`]); a peak
/// or unlabelled frequency is paired with the base model's nearest mode once a global
/// frequency scale (what recalibrating E and ρ would do) is divided out.
pub fn observations(problem: &Problem, data: &Measurements) -> Result<(Vec<Observation>, Holdout), DiagnosisError> {
    let strains = strain::observations(problem.subject, data)?;
    let mut obs: Vec<Observation> = Vec::new();
    let needs_pairing = !data.frfs.is_empty() || data.frequencies.iter().any(|f| f.label.is_none());
    let top_hz = data.frequencies.iter().map(|f| f.f_hz).chain(data.frfs.iter().flat_map(|r| r.f_hz.last().copied())).fold(0.0, f64::max);
    let base_modes = if needs_pairing {
        let b = problem.subject.materials.priors().map(|p| p.mean);
        let mut m = problem.model.assemble(b, &problem.base)?.modes(labelling_limit_hz(top_hz))?;
        m.retain(|m| !m.label.starts_with(SUPPORT_PREFIX));
        m
    } else {
        Vec::new()
    };
    let taken =
        |obs: &[Observation], l: &str| obs.iter().any(|o| o.label == l) || data.frequencies.iter().any(|g| g.label.as_deref() == Some(l));
    let nearest = |f: f64, scale: f64, obs: &[Observation]| {
        base_modes
            .iter()
            .filter(|m| !taken(obs, &m.label))
            .min_by(|a, b| (a.f_hz * scale - f).abs().total_cmp(&(b.f_hz * scale - f).abs()))
            .map(|m| m.label.clone())
    };
    for f in &data.frequencies {
        let label = match &f.label {
            Some(l) => l.clone(),
            None => {
                nearest(f.f_hz, 1.0, &obs).ok_or_else(|| DiagnosisError::Data(format!("no model mode left to pair with {} Hz", f.f_hz)))?
            }
        };
        obs.push(Observation {
            label,
            quantity: Quantity::Frequency,
            value: f.f_hz,
            sd: f.sd_hz,
            mode_hz: f.f_hz,
            holdout: f.holdout.unwrap_or(false),
            model_sd: 0.0,
            paired: f.label.is_none(),
            extra_band_hz: None,
            strain: None,
        });
    }
    // FRF peaks, each FRF's holdout flag carried along.
    let mut peaks: Vec<(frf_modal::Peak, bool, f64)> = Vec::new();
    let mut unpaired_peaks = Vec::new();
    let mut extra: Vec<Observation> = Vec::new();
    for r in &data.frfs {
        let mag: Vec<f64> = match (&r.accelerance, &r.magnitude) {
            (Some(a), _) => a.iter().map(|c| c[0].hypot(c[1])).collect(),
            (None, Some(m)) => m.clone(),
            (None, None) => unreachable!("validated"),
        };
        // Random error of ln|A| grows as coherence falls: sd_rel/γ² (a documented heuristic).
        let sd_ln: Vec<f64> = (0..mag.len()).map(|i| r.sd_rel / r.coherence.as_ref().map_or(1.0, |c| c[i].max(0.1).powi(2))).collect();
        let mut found = frf_modal::extract(&r.f_hz, &mag, &sd_ln);
        if let Some(a) = &r.accelerance {
            found = frf_modal::refine(&r.f_hz, a, r.sd_rel, &found);
        }
        let band = r.f_hz[r.f_hz.len() - 1] - r.f_hz[0];
        peaks.extend(found.into_iter().map(|p| (p, r.holdout.unwrap_or(false), band)));
    }
    if !peaks.is_empty() {
        // Global scale: median ratio of the strongest peaks to their nearest modes, twice.
        let mut scale = 1.0;
        for _ in 0..2 {
            let mut ratios: Vec<f64> = peaks
                .iter()
                .filter_map(|(p, _, _)| {
                    base_modes
                        .iter()
                        .map(|m| p.f_hz / (m.f_hz * scale))
                        .min_by(|a, b| a.ln().abs().total_cmp(&b.ln().abs()))
                        .map(|r| r * scale)
                })
                .collect();
            ratios.sort_by(f64::total_cmp);
            if let Some(&r) = ratios.get(ratios.len() / 2) {
                scale = r;
            }
        }
        // Merge the same mode seen in several FRFs by inverse-variance weighting.
        let mut by_label: Vec<(String, Vec<(frf_modal::Peak, bool)>)> = Vec::new();
        let mut unpaired = Vec::new();
        let mut unpaired_obs = Vec::new();
        let mut order: Vec<&(frf_modal::Peak, bool, f64)> = peaks.iter().collect();
        order.sort_by(|a, b| b.0.magnitude.total_cmp(&a.0.magnitude));
        for (p, h, band) in order {
            let nearest = base_modes.iter().min_by(|a, b| (a.f_hz * scale - p.f_hz).abs().total_cmp(&(b.f_hz * scale - p.f_hz).abs()));
            // A peak far from every model mode (a support or fibula resonance the base model
            // lacks) is reported, and kept as an extra peak that candidates may pair.
            let Some(l) = nearest.filter(|m| (p.f_hz / (m.f_hz * scale)).ln().abs() <= PAIRING_TOLERANCE).map(|m| m.label.clone()) else {
                unpaired.push(p.f_hz);
                if !unpaired_obs.iter().any(|o: &Observation| (o.value - p.f_hz).abs() <= 3.0 * o.sd.hypot(p.sd_hz)) {
                    unpaired_obs.push(Observation {
                        label: unmatched_label(p.f_hz),
                        quantity: Quantity::Frequency,
                        value: p.f_hz,
                        sd: p.sd_hz,
                        mode_hz: p.f_hz,
                        holdout: *h,
                        model_sd: 0.0,
                        paired: true,
                        extra_band_hz: Some(*band),
                        strain: None,
                    });
                }
                continue;
            };

            if data.frequencies.iter().any(|g| g.label.as_deref() == Some(l.as_str())) {
                continue;
            }
            match by_label.iter_mut().find(|x| x.0 == l) {
                // another FRF's view of the same mode: merge if within 3 sd, else drop the weaker
                Some(x) if (x.1[0].0.f_hz - p.f_hz).abs() <= 3.0 * (x.1[0].0.sd_hz.hypot(p.sd_hz)) => x.1.push((p.clone(), *h)),
                Some(_) => {}
                None => by_label.push((l, vec![(p.clone(), *h)])),
            }
        }
        unpaired.sort_by(f64::total_cmp);
        unpaired_peaks = unpaired;
        extra = unpaired_obs;
        for (label, views) in by_label {
            let mean = |vals: Vec<(f64, f64)>| -> (f64, f64) {
                let w: f64 = vals.iter().map(|(_, s)| 1.0 / (s * s)).sum();
                (vals.iter().map(|(v, s)| v / (s * s)).sum::<f64>() / w, w.powf(-0.5))
            };
            let holdout = views.iter().all(|v| v.1);
            let (f, sf) = mean(views.iter().map(|v| (v.0.f_hz, v.0.sd_hz)).collect());
            obs.push(Observation {
                label: label.clone(),
                quantity: Quantity::Frequency,
                value: f,
                sd: sf,
                mode_hz: f,
                holdout,
                model_sd: 0.0,
                paired: true,
                extra_band_hz: None,
                strain: None,
            });
            let z: Vec<(f64, f64)> = views.iter().filter_map(|v| v.0.damping).collect();
            if !z.is_empty() {
                let (z, sz) = mean(z);
                obs.push(Observation {
                    label,
                    quantity: Quantity::Damping,
                    value: z,
                    sd: sz,
                    mode_hz: f,
                    holdout,
                    model_sd: 0.0,
                    paired: true,
                    extra_band_hz: None,
                    strain: None,
                });
            }
        }
    }
    if obs.is_empty() && strains.is_empty() {
        return Err(DiagnosisError::Data("no observation to diagnose (no frequencies, and no peak found in the FRFs)".into()));
    }
    let mut strains = strains;
    let flagged = data.frequencies.iter().any(|f| f.holdout.is_some())
        || data.frfs.iter().any(|r| r.holdout.is_some())
        || data.strains.iter().any(|r| r.holdout.is_some());
    let chosen_by = if flagged {
        "flags"
    } else {
        // the highest quarter of the observed modes, all their quantities
        let mut modes: Vec<(String, f64)> = Vec::new();
        for o in &obs {
            if !modes.iter().any(|m| m.0 == o.label) {
                modes.push((o.label.clone(), o.mode_hz));
            }
        }
        let n_hold = ((modes.len() as f64 * AUTO_HOLDOUT_FRACTION).round() as usize).max(1);
        if modes.len() < n_hold + 3 && strains.is_empty() {
            return Err(DiagnosisError::Data(format!("{} observed modes are too few to hold any out (need at least 4)", modes.len())));
        }
        if modes.len() >= n_hold + 3 {
            modes.sort_by(|a, b| b.1.total_cmp(&a.1));
            for o in &mut obs {
                o.holdout = modes[..n_hold].iter().any(|m| m.0 == o.label);
            }
        }
        // and the last quarter of each strain series, in time
        for label in strain::series_labels(&strains) {
            let mut t: Vec<f64> = strains.iter().filter(|o| o.label == label).filter_map(|o| o.strain.as_ref().map(|s| s.t_s)).collect();
            t.sort_by(f64::total_cmp);
            let n_hold = ((t.len() as f64 * AUTO_HOLDOUT_FRACTION).round() as usize).max(1);
            let from = t[t.len().saturating_sub(n_hold)];
            for o in strains.iter_mut().filter(|o| o.label == label) {
                o.holdout = o.strain.as_ref().is_some_and(|s| s.t_s >= from) && t.len() > n_hold;
            }
        }
        "auto"
    };
    // extra peaks after the modes: never part of the automatic split, held out only by their
    // FRF's flag; then the strain samples
    obs.extend(extra);
    obs.extend(strains);
    if obs.iter().filter(|o| !o.holdout && !o.unmatched()).count() < 2 {
        return Err(DiagnosisError::Data("fewer than 2 observations left to fit".into()));
    }
    let holdout = Holdout { chosen_by, observations: held_out_names(&obs), unpaired_peaks_hz: unpaired_peaks };
    Ok((obs, holdout))
}

/// Names of the held-out observations; a strain series' held-out samples as one entry,
/// `gauge component at t0-t1 s (n samples)`.
fn held_out_names(obs: &[Observation]) -> Vec<String> {
    let mut out: Vec<String> = Vec::new();
    let mut run: Option<(&str, f64, f64, usize)> = None;
    let flush = |run: &mut Option<(&str, f64, f64, usize)>, out: &mut Vec<String>| {
        if let Some((l, a, b, n)) = run.take() {
            out.push(format!("{l} at {a:.3}-{b:.3} s ({n} samples)"));
        }
    };
    for o in obs.iter().filter(|o| o.holdout) {
        match (&o.strain, run.as_mut()) {
            (Some(s), Some(r)) if r.0 == o.label => {
                r.2 = s.t_s;
                r.3 += 1;
            }
            (Some(s), _) => {
                flush(&mut run, &mut out);
                run = Some((&o.label, s.t_s, s.t_s, 1));
            }
            (None, _) => {
                flush(&mut run, &mut out);
                out.push(o.name());
            }
        }
    }
    flush(&mut run, &mut out);
    out
}

fn candidate<'a>(
    problem: &'a Problem<'a>,
    effect: Option<&'static Effect>,
    obs: &[Observation],
    rows: Vec<usize>,
    width: f64,
) -> CandidateForward<'a> {
    let pri = problem.subject.materials.priors();
    let free: Vec<usize> = (0..5).filter(|&j| pri[j].sd.is_some()).collect();
    let names = ["E1", "E2", "rho1", "rho2", "rho3"];
    let units = ["Pa", "Pa", "kg/m^3", "kg/m^3", "kg/m^3"];
    let mut params: Vec<Parameter> = free
        .iter()
        .map(|&j| Parameter {
            name: names[j].into(),
            unit: units[j],
            mean: pri[j].mean,
            sd: pri[j].sd.unwrap(),
            lo: 1e-3 * pri[j].mean,
            hi: 1e3 * pri[j].mean,
        })
        .collect();
    let damping = obs.iter().any(|o| o.quantity == Quantity::Damping);
    if damping {
        // Seed 000 measured 1.7–2.5 % on the excised tibia.
        params.push(Parameter { name: "base_damping_ratio".into(), unit: "-", mean: 0.02, sd: 0.01, lo: 0.0, hi: 0.3 });
    }
    if let Some(e) = effect {
        for ep in e.parameters {
            let mean = if ep.prior_mean.is_nan() { problem.subject.materials.compact.g_over_e } else { ep.prior_mean };
            params.push(Parameter { name: ep.name.into(), unit: ep.unit, mean, sd: ep.prior_sd * width, lo: ep.lo, hi: ep.hi });
        }
    }
    let f_max_hz = labelling_limit_hz(obs.iter().map(|o| o.mode_hz).fold(0.0, f64::max));
    CandidateForward {
        problem,
        effect,
        targets: obs.iter().map(|o| (o.label.clone(), o.quantity)).collect(),
        rows,
        f_max_hz,
        n_materials: free.len(),
        damping,
        free_materials: free,
        params,
        samples: obs.iter().map(|o| o.strain.clone()).collect(),
        cache: Default::default(),
    }
}

struct Fitted {
    result: CandidateResult,
    fit: Option<Fit>,
    /// The observations as this candidate labelled them.
    obs: Vec<Observation>,
}

/// Fits one candidate and, where labels came from pairing, re-pairs the observed modes with
/// the candidate's own posterior modes and refits until the labels settle (at most 3 times).
/// An effect that shifts one family more than another (flesh mass lowers bending, not
/// torsion) otherwise keeps the base model's pairing, which can be wrong in a dense band.
fn fit_candidate(
    problem: &Problem,
    effect: Option<&'static Effect>,
    obs: &[Observation],
    width: f64,
    warm: Option<&[f64]>,
    opts: &DiagnoseOptions,
) -> Fitted {
    let mut fitted = fit_once(problem, effect, obs, width, warm, opts);
    if !obs.iter().any(|o| o.paired) {
        return fitted;
    }
    // Extra peaks can only be paired once the effect makes a mode near them; at its prior mean
    // (a support at zero stiffness) it makes none, and the local gradient may hold it there.
    // So also start with the effect's parameters one prior sd above their means, paired there.
    if effect.is_some() && obs.iter().any(|o| o.unmatched()) {
        let cf = candidate(problem, effect, obs, Vec::new(), width);
        let theta0: Vec<f64> = cf
            .params
            .iter()
            .enumerate()
            .map(|(k, p)| match warm {
                Some(w) if k < w.len() => w[k],
                _ if k < cf.n_materials + usize::from(cf.damping) => p.mean.clamp(p.lo, p.hi),
                _ => (p.mean + p.sd).clamp(p.lo, p.hi),
            })
            .collect();
        if let Some(relabelled) = repair(problem, effect, obs, width, &theta0) {
            let alt = fit_once(problem, effect, &relabelled, width, Some(&theta0), opts);
            if alt.result.log_evidence > fitted.result.log_evidence {
                fitted = alt;
            }
        }
    }
    for _ in 0..3 {
        let Some(theta) = fitted.fit.as_ref().map(|f| f.theta.clone()) else { break };
        let Some(relabelled) = repair(problem, effect, &fitted.obs, width, &theta) else { break };
        let again = fit_once(problem, effect, &relabelled, width, Some(&theta), opts);
        if again.fit.is_none() {
            break;
        }
        fitted = again;
    }
    fitted
}

/// Re-pairs the paired observations with the modes of `effect`'s model at `theta`: greedy
/// nearest-first assignment in log frequency within [`PAIRING_TOLERANCE`] (an extra peak may
/// also take a support or fibula mode `S-k` within [`EXTRA_PAIRING_TOLERANCE`]), labels given
/// by the data left alone. None when no label changes.
fn repair(problem: &Problem, effect: Option<&'static Effect>, obs: &[Observation], width: f64, theta: &[f64]) -> Option<Vec<Observation>> {
    let cf = candidate(problem, effect, obs, Vec::new(), width);
    let (b, kn) = cf.split(theta);
    let modes = problem.model.assemble(b, &kn).ok()?.modes(cf.f_max_hz).ok()?;
    let fixed: Vec<&str> = obs.iter().filter(|o| !o.paired).map(|o| o.label.as_str()).collect();
    let peaks: Vec<(&str, f64, bool)> = obs
        .iter()
        .filter(|o| o.paired && o.quantity == Quantity::Frequency)
        .map(|o| (o.label.as_str(), o.value, o.extra_band_hz.is_some()))
        .collect();
    let mut pairs: Vec<(f64, usize, usize)> = Vec::new();
    for (i, &(_, f, extra)) in peaks.iter().enumerate() {
        for (k, m) in modes.iter().enumerate() {
            let support = m.label.starts_with(SUPPORT_PREFIX);
            let tolerance = match (extra, support) {
                (false, true) => continue,
                (true, true) => EXTRA_PAIRING_TOLERANCE,
                _ => PAIRING_TOLERANCE,
            };
            let d = (f / observe(Quantity::Frequency, m.f_hz, &kn)).ln().abs();
            if d <= tolerance && !fixed.contains(&m.label.as_str()) {
                pairs.push((d, i, k));
            }
        }
    }
    pairs.sort_by(|a, b| a.0.total_cmp(&b.0));
    let mut new_label: Vec<Option<&str>> = vec![None; peaks.len()];
    let mut used = vec![false; modes.len()];
    for (_, i, k) in pairs {
        if new_label[i].is_none() && !used[k] {
            new_label[i] = Some(&modes[k].label);
            used[k] = true;
        }
    }
    // a peak left without a mode keeps its label unless another peak took it; an extra one
    // goes back to being unmatched
    let taken: Vec<&str> = new_label.iter().flatten().copied().collect();
    let map: Vec<(&str, String)> = peaks
        .iter()
        .zip(&new_label)
        .filter_map(|(&(old, f, extra), new)| match new {
            Some(n) => Some((old, n.to_string())),
            None if extra => Some((old, unmatched_label(f))),
            None => (!taken.contains(&old)).then(|| (old, old.to_string())),
        })
        .collect();
    if map.iter().all(|(o, n)| o == n) && map.len() == peaks.len() {
        return None;
    }
    let out: Vec<Observation> = obs
        .iter()
        .filter_map(|o| {
            if !o.paired {
                return Some(o.clone());
            }
            map.iter().find(|(old, _)| *old == o.label).map(|(_, new)| Observation { label: new.clone(), ..o.clone() })
        })
        .collect();
    (out.len() == obs.len()).then_some(out)
}

/// Fits one candidate once; `warm` is the base model's posterior mode for the materials (or a
/// whole θ), where missing parameters start at their prior means.
fn fit_once(
    problem: &Problem,
    effect: Option<&'static Effect>,
    obs: &[Observation],
    width: f64,
    warm: Option<&[f64]>,
    opts: &DiagnoseOptions,
) -> Fitted {
    let rows: Vec<usize> = (0..obs.len()).filter(|&i| !obs[i].holdout && !obs[i].unmatched()).collect();
    let hi: Vec<usize> = (0..obs.len()).filter(|&i| obs[i].holdout && !obs[i].unmatched()).collect();
    // fitted extra peaks this candidate has no mode for: density 1/W each
    let unmatched_ln_density: f64 =
        obs.iter().filter(|o| !o.holdout && o.unmatched()).filter_map(|o| o.extra_band_hz).map(|w| -w.ln()).sum();
    let name = effect.map_or("none", |e| e.name).to_string();
    let cf = candidate(problem, effect, obs, rows.clone(), width);
    let y = DVector::from_iterator(rows.len(), rows.iter().map(|&i| obs[i].value));
    let sd: Vec<f64> = rows.iter().map(|&i| obs[i].sd).collect();
    let failed = |reason: String| Fitted { result: CandidateResult::failed(&name, reason), fit: None, obs: obs.to_vec() };
    // Two starts, the better posterior kept: the prior means (as the calibration) and the base
    // model's posterior materials. Neither alone is safe: a strong effect leaves the base
    // materials far off, and from there G/E has been seen to climb into a local optimum
    // (lnZ −164 against −34 from the prior), while near a bound the warm start saves the fit.
    let warm_start: Option<Vec<f64>> =
        warm.map(|w| cf.params.iter().enumerate().map(|(k, p)| if k < w.len() { w[k] } else { p.mean.clamp(p.lo, p.hi) }).collect());
    let mut best: Option<Fit> = None;
    let mut error = None;
    let starts: Vec<Option<&[f64]>> = std::iter::once(None).chain(warm_start.as_deref().map(Some)).collect();
    for start in starts {
        match fit(&cf, &cf.params, &y, &sd, start, &FitOptions::diagnosis(opts.max_iterations)) {
            Ok(f) if best.as_ref().is_none_or(|b| f.objective < b.objective) => best = Some(f),
            Ok(_) => {}
            Err(e) => error = Some(e.to_string()),
        }
    }
    let Some(f) = best else { return failed(error.unwrap_or_default()) };
    // Predictions and predictive check for every observation at the posterior mode.
    let (pred, jac) = match (cf.evaluate(&f.theta), cf.full_jacobian(&f.theta)) {
        (Ok(p), Ok(j)) => (p.f.clone(), j),
        (Err(e), _) | (_, Err(e)) => return failed(e.to_string()),
    };
    // Held-out labels the posterior model does not show cannot be checked; the rest are.
    let hi: Vec<usize> = hi.into_iter().filter(|&i| pred[i].is_finite()).collect();
    let mut result = CandidateResult::judged(name, &cf.params, &f, obs, &rows, &hi, &pred, &jac);
    result.log_evidence += unmatched_ln_density;
    Fitted { result, fit: Some(f), obs: obs.to_vec() }
}

fn gap(obs: &[&Observation], before: &[f64], after: &[f64]) -> Gap {
    // only observations both models predict
    let keep: Vec<usize> = (0..obs.len()).filter(|&i| before[i].is_finite() && after[i].is_finite()).collect();
    let obs: Vec<&Observation> = keep.iter().map(|&i| obs[i]).collect();
    let before: Vec<f64> = keep.iter().map(|&i| before[i]).collect();
    let after: Vec<f64> = keep.iter().map(|&i| after[i]).collect();
    let (before, after) = (&before[..], &after[..]);
    let n = obs.len();
    let chi = |p: &[f64]| obs.iter().zip(p).map(|(o, p)| ((o.value - p) / o.sd).powi(2)).sum::<f64>() / n as f64;
    // relative error of the frequencies (tibia) or of |A| (leg FRF points: ln|A| differences,
    // relative to first order), and strain errors relative to the RMS measured strain (a
    // sample's own value crosses zero); a damping ratio's or phase's relative error is
    // another scale
    let strains: Vec<f64> = obs.iter().filter(|o| o.quantity == Quantity::Strain).map(|o| o.value * o.value).collect();
    let strain_rms = (strains.iter().sum::<f64>() / strains.len().max(1) as f64).sqrt();
    let rms = |p: &[f64]| {
        let e: Vec<f64> = obs
            .iter()
            .zip(p)
            .filter_map(|(o, p)| match o.quantity {
                Quantity::Frequency => Some(((p - o.value) / o.value).powi(2)),
                Quantity::LogMagnitude => Some((p - o.value).exp_m1().powi(2)),
                Quantity::Strain if strain_rms > 0.0 => Some(((p - o.value) / strain_rms).powi(2)),
                _ => None,
            })
            .collect();
        100.0 * (e.iter().sum::<f64>() / e.len().max(1) as f64).sqrt()
    };
    let (cb, ca) = (chi(before), chi(after));
    Gap {
        n,
        chi2_per_obs_before: cb,
        chi2_per_obs_after: ca,
        rms_relative_error_pct_before: rms(before),
        rms_relative_error_pct_after: rms(after),
        fraction_closed: if cb > 0.0 { 1.0 - ca / cb } else { 0.0 },
    }
}

/// Adds the base model's own discretisation error to each frequency's and strain's sd, in quadrature:
/// 4/3 of the change when the mesh is halved (Richardson, the element converging as h²).
/// FRF peaks are located to a few 1e-4; a model whose mesh error is larger would otherwise
/// be judged wrong for its mesh, not its physics.
fn add_discretisation_error(problem: &Problem, obs: &mut [Observation]) -> Result<(), DiagnosisError> {
    let b = problem.subject.materials.priors().map(|p| p.mean);
    let f_max = labelling_limit_hz(obs.iter().map(|o| o.mode_hz).fold(0.0, f64::max));
    let coarse = problem.model.assemble(b, &problem.base)?.modes(f_max)?;
    let finer = TibiaModel::new(problem.subject, problem.model.sections.clone(), 2 * problem.model.elements_per_segment);
    let fine = finer.assemble(b, &problem.base)?.modes(f_max)?;
    for o in obs.iter_mut().filter(|o| o.quantity == Quantity::Frequency) {
        if let (Some(c), Some(f)) = (coarse.iter().find(|m| m.label == o.label), fine.iter().find(|m| m.label == o.label)) {
            let e = 4.0 / 3.0 * (c.f_hz - f.f_hz).abs() * o.value / c.f_hz;
            o.model_sd = e;
            o.sd = o.sd.hypot(e);
        }
    }
    // strains likewise, sample by sample
    if obs.iter().any(|o| o.strain.is_some()) {
        let (ic, ifine) = (strain::influence(problem.model, b, &problem.base)?, strain::influence(&finer, b, &problem.base)?);
        for o in obs.iter_mut() {
            if let Some(s) = &o.strain {
                let e = 4.0 / 3.0 * (strain::predict(&ic, s) - strain::predict(&ifine, s)).abs();
                o.model_sd = e;
                o.sd = o.sd.hypot(e);
            }
        }
    }
    Ok(())
}

/// Posterior model probabilities under equal prior odds, the ranking by evidence, the
/// ambiguity set (the smallest top-ranked set holding [`AMBIGUITY_MASS`]) and the verdict.
/// `results` must hold the base model ("none").
pub(super) fn judge(results: &mut [CandidateResult]) -> (Vec<CandidateResult>, Vec<String>, f64, String) {
    let lmax = results.iter().map(|f| f.log_evidence).fold(f64::NEG_INFINITY, f64::max);
    let z: f64 = results.iter().map(|f| (f.log_evidence - lmax).exp()).sum();
    for f in results.iter_mut() {
        f.probability = (f.log_evidence - lmax).exp() / z;
    }
    let mut ranking: Vec<CandidateResult> = results.to_vec();
    ranking.sort_by(|a, b| b.log_evidence.total_cmp(&a.log_evidence));
    let mut ambiguity_set = Vec::new();
    let mut mass = 0.0;
    for r in &ranking {
        if mass >= AMBIGUITY_MASS {
            break;
        }
        ambiguity_set.push(r.effect.clone());
        mass += r.probability;
    }
    // Name an effect only on strong evidence over the base model (Kass & Raftery: a Bayes
    // factor above 20) or when the base model fails the check and the effect passes it.
    let none = ranking.iter().find(|r| r.effect == "none").expect("the base model is always a candidate");
    let top = &ranking[0];
    let verdict = if none.passes_check && (top.effect == "none" || top.log_evidence - none.log_evidence < STRONG_LOG_BAYES_FACTOR) {
        "none".to_string()
    } else {
        match ranking.iter().find(|r| r.passes_check) {
            None => "unexplained".to_string(),
            Some(r) => r.effect.clone(),
        }
    };
    (ranking, ambiguity_set, mass.min(1.0), verdict)
}

/// How far: the gap before (base model) and after the named effect, or the best-ranked one
/// when the verdict is none or unexplained, on the fitted and the held-out observations.
pub(super) fn how_far(obs: &[Observation], ranking: &[CandidateResult], verdict: &str) -> HowFar {
    let chosen = if verdict != "none" && verdict != "unexplained" {
        verdict.to_string()
    } else {
        ranking.iter().find(|r| r.effect != "none" && r.failure.is_none()).map(|r| r.effect.clone()).unwrap_or_else(|| "none".into())
    };
    let pred = |name: &str| &ranking.iter().find(|r| r.effect == name).expect("ranked").predicted;
    let (before, after) = (pred("none"), pred(&chosen));
    let split = |h: bool| -> (Vec<&Observation>, Vec<f64>, Vec<f64>) {
        let idx: Vec<usize> = (0..obs.len()).filter(|&i| obs[i].holdout == h).collect();
        (idx.iter().map(|&i| &obs[i]).collect(), idx.iter().map(|&i| before[i]).collect(), idx.iter().map(|&i| after[i]).collect())
    };
    let (fo, fb, fa) = split(false);
    let (ho, hb, ha) = split(true);
    HowFar { effect: chosen, fitted: gap(&fo, &fb, &fa), heldout: (!ho.is_empty()).then(|| gap(&ho, &hb, &ha)) }
}

/// Runs the diagnosis.
pub fn diagnose(
    problem: &Problem,
    data: &Measurements,
    effects: &[&'static Effect],
    opts: &DiagnoseOptions,
) -> Result<Diagnosis, DiagnosisError> {
    let (mut obs, holdout) = observations(problem, data)?;
    add_discretisation_error(problem, &mut obs)?;
    let mut candidates: Vec<Option<&'static Effect>> = vec![None];
    candidates.extend(effects.iter().map(|&e| Some(e)));
    // The base model first: its posterior mode warm-starts every effect's fit.
    let none = fit_candidate(problem, None, &obs, 1.0, None, opts);
    let base = match none.fit.clone() {
        Some(f) => f,
        None => {
            return Err(DiagnosisError::Data(format!(
                "the base model could not be fitted: {}",
                none.result.failure.clone().unwrap_or_default()
            )))
        }
    };
    let mut fits: Vec<Fitted> = vec![none];
    fits.extend(candidates[1..].par_iter().map(|&e| fit_candidate(problem, e, &obs, 1.0, Some(&base.theta), opts)).collect::<Vec<_>>());
    let mut results: Vec<CandidateResult> = fits.iter().map(|f| f.result.clone()).collect();
    let base_pred = fits[0].result.predicted.clone();
    let (ranking, ambiguity_set, mass, verdict) = judge(&mut results);
    // Prior-width sensitivity: the best effects refitted with their effect priors ½× and 2× as wide.
    let mut prior_width_sensitivity = Vec::new();
    if opts.prior_width_check {
        let tops: Vec<&'static Effect> =
            ranking.iter().filter(|r| r.effect != "none" && r.failure.is_none()).take(3).filter_map(|r| effects::find(&r.effect)).collect();
        for factor in [0.5, 2.0] {
            let refits: Vec<(String, f64)> = tops
                .par_iter()
                .map(|&e| {
                    let f = fit_candidate(problem, Some(e), &obs, factor, Some(&base.theta), opts);
                    (e.name.to_string(), f.result.log_evidence)
                })
                .collect();
            let mut all: Vec<(String, f64)> = ranking.iter().map(|r| (r.effect.clone(), r.log_evidence)).collect();
            for (n, l) in &refits {
                if let Some(x) = all.iter_mut().find(|x| &x.0 == n) {
                    x.1 = *l;
                }
            }
            let top = all.iter().max_by(|a, b| a.1.total_cmp(&b.1)).map(|x| x.0.clone()).unwrap_or_default();
            for (n, l) in refits {
                prior_width_sensitivity.push(PriorWidthCheck { effect: n, factor, log_evidence: l, top_effect: top.clone() });
            }
        }
    }
    let how_far = how_far(&obs, &ranking, &verdict);
    let where_ = where_report(problem, &fits[0].obs, &base_pred, &fits[0].fit.clone().unwrap_or(base))?;
    let kinds: Vec<&str> =
        [(!data.frequencies.is_empty(), "frequencies"), (!data.frfs.is_empty(), "frf"), (!data.strains.is_empty(), "strains")]
            .iter()
            .filter(|k| k.0)
            .map(|k| k.1)
            .collect();
    let data_kind = kinds.join("+");
    Ok(Diagnosis {
        data: data_kind,
        model: "tibia",
        holdout,
        where_,
        which: Which { ranking, ambiguity_set, ambiguity_probability: mass, verdict, prior_width_sensitivity },
        how_far,
        not_applicable: Vec::new(),
    })
}

/// Each observation's noise-normalised residual against `pred`.
pub(super) fn residual_entries(obs: &[Observation], pred: &[f64]) -> Vec<ResidualEntry> {
    obs.iter()
        .zip(pred)
        .map(|(o, &p)| ResidualEntry {
            label: o.label.clone(),
            quantity: o.quantity,
            measured: o.value,
            model: p,
            sd: o.sd,
            mode_hz: o.mode_hz,
            z: (o.value - p) / o.sd,
            holdout: o.holdout,
            t_s: o.strain.as_ref().map(|s| s.t_s),
        })
        .collect()
}

/// χ², its significance and the mean z of a group of residuals (None when empty).
pub(super) fn group(name: String, members: Vec<&ResidualEntry>) -> Option<Group> {
    let members: Vec<&ResidualEntry> = members.into_iter().filter(|r| r.z.is_finite()).collect();
    if members.is_empty() {
        return None;
    }
    let chi2: f64 = members.iter().map(|r| r.z * r.z).sum();
    let n = members.len();
    Some(Group { group: name, n, chi2, p_value: chi2_survival(chi2, n), mean_z: members.iter().map(|r| r.z).sum::<f64>() / n as f64 })
}

/// The region map's single-amplitude fit: with whitened residual `r`, whitened global
/// Jacobian `jz` (prior-sd units, so the prior is the identity) and a whitened signature `s`,
/// the amplitude [% of the signature's unit] and the decrease of the objective when a free
/// amplitude on s joins the prior-regularised global parameters:
/// `(sᵀr)² / (sᵀs − sᵀJ (JᵀJ + I)⁻¹ Jᵀ s)` (linearised Schur complement).
pub(super) fn single_amplitude_fit<'a>(jz: &'a DMatrix<f64>, r: &'a DVector<f64>) -> impl Fn(DVector<f64>) -> (f64, f64) + 'a {
    let mut h = jz.transpose() * jz;
    for k in 0..h.nrows() {
        h[(k, k)] += 1.0;
    }
    let h_inv = h.try_inverse().unwrap_or_else(|| DMatrix::zeros(jz.ncols(), jz.ncols()));
    move |s: DVector<f64>| {
        let js = jz.transpose() * &s;
        let schur = s.norm_squared() - js.dot(&(&h_inv * &js));
        // nothing to fit: a signature the data cannot see (a 100 % change moving the whitened
        // predictions by less than 1e-3 in all), or one the global parameters already carry
        if schur <= 1e-12 * s.norm_squared().max(1e-300) || schur < 1e-6 {
            return (0.0, 0.0);
        }
        let sr = s.dot(r);
        (100.0 * sr / schur, sr * sr / schur)
    }
}

fn where_report(problem: &Problem, obs: &[Observation], pred: &[f64], base: &Fit) -> Result<Where, DiagnosisError> {
    let residuals = residual_entries(obs, pred);
    let mut groups = Vec::new();
    let mut push = |name: String, members: Vec<&ResidualEntry>| groups.extend(group(name, members));
    for fam in [Family::FML, Family::FAP, Family::T, Family::L] {
        push(
            format!("family {}", fam.name()),
            residuals.iter().zip(obs).filter(|(_, o)| o.family() == Some(fam)).map(|(r, _)| r).collect(),
        );
    }
    for (lo, hi) in BANDS {
        let name = if hi.is_finite() { format!("band {lo:.0}-{hi:.0} Hz") } else { format!("band above {lo:.0} Hz") };
        push(name, residuals.iter().filter(|r| r.quantity != Quantity::Strain && r.mode_hz >= lo && r.mode_hz < hi).collect());
    }
    if obs.iter().any(|o| o.quantity == Quantity::Damping) {
        push("frequencies".into(), residuals.iter().filter(|r| r.quantity == Quantity::Frequency).collect());
        push("damping ratios".into(), residuals.iter().filter(|r| r.quantity == Quantity::Damping).collect());
    }
    // strains by gauge (and component) and by gait phase
    for label in strain::series_labels(obs) {
        push(
            format!("gauge {label}"),
            residuals.iter().zip(obs).filter(|(_, o)| o.strain.is_some() && o.label == label).map(|(r, _)| r).collect(),
        );
    }
    for phase in strain::PHASES {
        push(
            format!("gait phase {phase}"),
            residuals.iter().zip(obs).filter(|(_, o)| o.strain.as_ref().is_some_and(|s| s.phase == phase)).map(|(r, _)| r).collect(),
        );
    }
    push("fitted".into(), residuals.iter().filter(|r| !r.holdout).collect());
    push("held out".into(), residuals.iter().filter(|r| r.holdout).collect());

    // Region map on the fitted observations: the change of one region's bone stiffness (or
    // mass) that best explains the base model's residual, with the global material parameters
    // refitted under their priors (linearised at the posterior mode), and the χ² it removes.
    let rows: Vec<usize> = (0..obs.len()).filter(|&i| !obs[i].holdout && !obs[i].unmatched()).collect();
    let fitted: Vec<Observation> = rows.iter().map(|&i| obs[i].clone()).collect();
    let cf = candidate(problem, None, &fitted, (0..fitted.len()).collect(), 1.0);
    let (b, kn) = cf.split(&base.theta);
    let sys = problem.model.assemble(b, &kn)?;
    let ev = cf.evaluate(&base.theta)?;
    let paired: Vec<&tibia_model::LabelledMode> = ev.modes.iter().flatten().collect();
    let (mk, mm) = region_sensitivities(&sys, &paired);
    let samples: Vec<&strain::StrainSample> = fitted.iter().filter_map(|o| o.strain.as_ref()).collect();
    let (ek, em) =
        if samples.is_empty() { (Vec::new(), Vec::new()) } else { strain::region_sensitivities(problem.model, b, &kn, &samples)? };
    // each fitted row's sensitivities [region], whitened: a mode's through its frequency, a
    // strain sample's directly
    let (mut sk, mut sm) = (Vec::new(), Vec::new());
    let (mut next_mode, mut next_sample) = (0, 0);
    for o in &fitted {
        if o.strain.is_some() {
            sk.push(ek[next_sample].iter().map(|v| v / o.sd).collect::<Vec<f64>>());
            sm.push(em[next_sample].iter().map(|v| v / o.sd).collect::<Vec<f64>>());
            next_sample += 1;
        } else {
            let d = observe_df(o.quantity, paired[next_mode].f_hz, &kn) / o.sd;
            sk.push(mk[next_mode].iter().map(|v| v * d).collect());
            sm.push(mm[next_mode].iter().map(|v| v * d).collect());
            next_mode += 1;
        }
    }
    let jac = cf.full_jacobian(&base.theta)?;
    let n = fitted.len();
    // Whitened Jacobian in prior-sd units: the materials' prior is then the identity.
    let jz = DMatrix::from_fn(n, jac.ncols(), |i, c| jac[(i, c)] * cf.params[c].sd / fitted[i].sd);
    let r = DVector::from_iterator(n, rows.iter().map(|&i| (obs[i].value - pred[i]) / obs[i].sd));
    let fit1 = single_amplitude_fit(&jz, &r);
    let regions = REGIONS
        .iter()
        .enumerate()
        .map(|(k, &(name, a, b))| {
            let (ks, kx) = fit1(DVector::from_iterator(n, (0..n).map(|i| sk[i][k])));
            let (ms, mx) = fit1(DVector::from_iterator(n, (0..n).map(|i| sm[i][k])));
            RegionEntry {
                region: name,
                from_fraction: a,
                to_fraction: b,
                stiffness_change_pct: ks,
                stiffness_chi2_explained: kx,
                mass_change_pct: ms,
                mass_chi2_explained: mx,
            }
        })
        .collect();
    Ok(Where { residuals, groups, regions })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::beam::BeamModel;

    /// The default subject and its diagnosable tibia at the seed's discretisation.
    pub(super) fn default_model() -> (Subject, TibiaModel) {
        let s = crate::subject::default_subject();
        let bm = BeamModel::build(&s, Default::default()).unwrap();
        let model = TibiaModel::new(&s, bm.sections, 1);
        (s, model)
    }

    #[test]
    fn jacobian_matches_finite_differences_of_the_eigen_frequencies() {
        // Every effect's column (and the materials') against central differences of the full
        // prediction (an eigen solve per point) with a step of 1 % prior sd: truncation error
        // O(h²) ~ 1e-4 relative, so 2e-3 of the column's largest entry is a real check.
        let (s, model) = default_model();
        let problem = Problem { model: &model, subject: &s, base: Knobs::default() };
        let obs: Vec<Observation> = ["FML-1", "FAP-1", "T-1", "FML-2", "FAP-2", "FML-3", "FAP-3", "L-1"]
            .iter()
            .map(|l| Observation {
                label: l.to_string(),
                quantity: Quantity::Frequency,
                value: 3000.0,
                sd: 1.0,
                mode_hz: 3000.0,
                holdout: false,
                model_sd: 0.0,
                paired: false,
                extra_band_hz: None,
                strain: None,
            })
            .collect();
        for e in effects::LIBRARY {
            let cf = candidate(&problem, Some(e), &obs, (0..obs.len()).collect(), 1.0);
            // a point off the bounds, with every effect parameter switched on
            let theta: Vec<f64> = cf
                .params
                .iter()
                .enumerate()
                .map(|(k, p)| {
                    let t = if k < cf.n_materials { p.mean } else { p.mean + 0.7 * p.sd };
                    t.clamp(p.lo + 0.05 * p.sd, p.hi)
                })
                .collect();
            let j = cf.full_jacobian(&theta).unwrap();
            for c in 0..theta.len() {
                let h = 1e-2 * cf.params[c].sd;
                let mut tu = theta.clone();
                let mut td = theta.clone();
                tu[c] += h;
                td[c] -= h;
                let fu = cf.evaluate(&tu).unwrap().f.clone();
                let fd = cf.evaluate(&td).unwrap().f.clone();
                let col_max = (0..obs.len()).map(|i| j[(i, c)].abs()).fold(0.0, f64::max);
                for i in 0..obs.len() {
                    let numeric = (fu[i] - fd[i]) / (2.0 * h);
                    assert!(
                        (numeric - j[(i, c)]).abs() <= 2e-3 * col_max + 1e-9,
                        "{} / {}: {} analytic {} vs numeric {numeric}",
                        e.name,
                        cf.params[c].name,
                        obs[i].label,
                        j[(i, c)]
                    );
                }
            }
        }
    }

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
        let effects: Vec<&'static Effect> = effects::LIBRARY.iter().take(3).collect();
        let (separable, _) = bench::confounding(&problem, &template, &effects).unwrap();
        assert!(separable.iter().all(|e| effects.iter().any(|x| x.name == e) || e == "none"));
    }

    #[test]
    fn dispersion_and_damping_closed_forms() {
        use tibia_model::{damping_ratio, dispersed};
        // E is quoted at 1 kHz: a 1 kHz mode keeps its frequency; others satisfy the
        // constant-Q fixed point f' = f (f'/1 kHz)^(η/π) to round-off.
        assert!((dispersed(1000.0, 0.05) - 1000.0).abs() < 1e-9);
        let (f, eta) = (2500.0, 0.06);
        let fp = dispersed(f, eta);
        assert!((fp - f * (fp / 1000.0).powf(eta / std::f64::consts::PI)).abs() < 1e-9 * f);
        // viscous flesh: ζ halves when the frequency doubles; bone adds η/2
        let kn = Knobs { flesh_damping: 0.1, bone_loss_factor: 0.04, base_damping: 0.01, ..Default::default() };
        assert!((damping_ratio(2000.0, &kn) - (0.01 + 0.02 + 0.05)).abs() < 1e-15);
        // the damped frequency and the ratio observed together
        let z = damping_ratio(dispersed(f, kn.bone_loss_factor), &kn);
        assert!((observe(Quantity::Damping, f, &kn) - z).abs() < 1e-15);
        assert!((observe(Quantity::Frequency, f, &kn) - dispersed(f, kn.bone_loss_factor) * (1.0 - z * z).sqrt()).abs() < 1e-9);
    }
}
