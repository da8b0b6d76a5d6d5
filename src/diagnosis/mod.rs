//! Sim-to-real gap diagnosis (DESIGN.md part 4): where the model disagrees with measurements,
//! which unmodelled effect explains it, and how far the gap shrinks once it is added — judged
//! on held-out observations the fits never saw.
//!
//! One pipeline, [`diagnose`], runs on every [`DiagnosableModel`]: the tibia ([`Problem`], in
//! [`tibia_model`]) and seed 001's viscoelastic leg ([`leg_model::DiagnosableLeg`]). A model
//! reads the measurements as [`Observation`]s and builds each candidate's forward model; the
//! rest is shared. Every candidate (the base model, "none", and the base model plus one effect
//! of [`effects::LIBRARY`] the model can carry) is fitted with the same estimator as the
//! calibration (Gauss–Newton with priors, [`crate::estimation::fit`]) over the model's base
//! parameters (the tibia's calibrated materials, the leg's bone factors) plus the effect's own,
//! ranked by its Laplace log evidence and judged on the held-out observations (`candidate.rs`);
//! the base model's residuals are grouped and mapped onto the bone's regions (`where_map.rs`).

pub mod bench;
mod candidate;
pub mod effects;
pub mod frf_modal;
pub mod leg_model;
mod observations;
pub mod report;
pub mod strain;
mod tibia_candidate;
pub mod tibia_model;
mod where_map;

use nalgebra::{DMatrix, DVector};
use rayon::prelude::*;
use serde::Serialize;

use crate::beam::Family;
use crate::estimation::{parse_label, Forward, Measurements, Parameter};
use candidate::{fit_candidate, how_far, judge, Fitted};
use effects::Effect;
pub use observations::{observations, EXTRA_PAIRING_TOLERANCE, PAIRING_TOLERANCE};
pub use tibia_model::{Problem, Quantity, BANDS};
pub use where_map::REGIONS;

/// Posterior-predictive p-value below which a candidate fails the held-out check.
pub const PPC_ALPHA: f64 = 0.01;
/// ln 20: the Bayes factor over the base model needed to name an effect when the base model
/// itself explains the data within noise.
pub const STRONG_LOG_BAYES_FACTOR: f64 = 2.995_732_273_553_991;
/// Cumulative posterior probability of the ambiguity set.
pub const AMBIGUITY_MASS: f64 = 0.95;
/// Fraction of the (unflagged) observations held out automatically: the highest modes, the
/// last quarter of a strain series in time, the top of the leg's FRF band.
pub const AUTO_HOLDOUT_FRACTION: f64 = 0.25;
/// Label of an extra FRF peak while no mode is paired with it.
const UNMATCHED_PREFIX: &str = "peak at ";

fn unmatched_label(f_hz: f64) -> String {
    format!("{UNMATCHED_PREFIX}{f_hz:.1} Hz")
}

#[derive(Debug, thiserror::Error)]
pub enum DiagnosisError {
    #[error(transparent)]
    Measurement(#[from] crate::estimation::MeasurementError),
    #[error(transparent)]
    Model(#[from] tibia_model::TibiaModelError),
    #[error("unknown effect \"{0}\" (known: {1})")]
    UnknownEffect(String, String),
    #[error("{0}")]
    Unsupported(String),
    #[error("{0}")]
    Data(String),
}

/// One observation: a modal quantity paired with a model mode label (the tibia), one point of
/// an FRF (the leg), or a gauge's strain at one instant.
#[derive(Clone, Debug, Serialize)]
pub struct Observation {
    pub label: String,
    pub quantity: Quantity,
    pub value: f64,
    pub sd: f64,
    /// The observed mode's frequency [Hz] (orders, bands and holds out observations).
    pub mode_hz: f64,
    pub holdout: bool,
    /// The base model's discretisation error, included in `sd`
    /// ([`DiagnosableModel::add_discretisation_error`]).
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

/// A model the diagnosis runs on. It reads the measurements as observations (with whatever
/// else it needs to predict them, its `Readout`), builds each candidate's forward model over
/// them, and says which effects it cannot carry; [`diagnose`] does the rest.
pub trait DiagnosableModel: Sync {
    /// What predicting the observations needs beyond them (the leg: each FRF point's channel).
    type Readout: Sync;
    /// One candidate's forward model.
    type Candidate<'a>: Candidate
    where
        Self: 'a;

    /// The diagnosis's `model`: `"tibia"`, `"leg"`.
    const NAME: &'static str;
    /// Whether the base model's discretisation error is estimated at a first posterior of the
    /// base model (the leg: its error sits at FRF peaks, which move with the fit) rather than
    /// at the prior means before any fit (the tibia).
    const DISCRETISATION_AT_POSTERIOR: bool;

    /// The measurements as observations, and which are held out.
    fn observations(&self, data: &Measurements) -> Result<(Vec<Observation>, Self::Readout, Holdout), DiagnosisError>;

    /// Why the model cannot carry `effect` (None: it can).
    fn not_applicable(&self, effect: &Effect) -> Option<String>;

    /// Adds the base model's own discretisation error (at `theta`, or the prior means) to
    /// each observation's sd, in quadrature, and records it in `model_sd`.
    fn add_discretisation_error(
        &self,
        readout: &Self::Readout,
        obs: &mut [Observation],
        theta: Option<&[f64]>,
    ) -> Result<(), DiagnosisError>;

    /// The forward model of the base model plus `effect` (None: the base model alone), its
    /// effect priors `width` times as wide, over `obs`; the fit sees `rows`.
    fn candidate<'a>(
        &'a self,
        readout: &'a Self::Readout,
        effect: Option<&'static Effect>,
        obs: &'a [Observation],
        rows: Vec<usize>,
        width: f64,
    ) -> Self::Candidate<'a>;

    /// Where the fit of `candidate` starts (None: the prior means); the best posterior is kept.
    /// `warm` is the base model's posterior mode (or a whole θ), missing parameters at their
    /// prior means.
    fn starts(&self, candidate: &Self::Candidate<'_>, effect: Option<&'static Effect>, warm: Option<&[f64]>) -> Vec<Option<Vec<f64>>>;

    /// The observations paired with model modes, re-paired with the modes of `effect`'s model
    /// at `theta`; None when no label changes (or the model pairs nothing).
    fn repair(
        &self,
        readout: &Self::Readout,
        effect: Option<&'static Effect>,
        obs: &[Observation],
        width: f64,
        theta: &[f64],
    ) -> Option<Vec<Observation>>;

    /// The where-report's residual groups of this model (the shared `fitted` and `held out`
    /// follow them).
    fn groups(&self, readout: &Self::Readout, obs: &[Observation], residuals: &[ResidualEntry]) -> Vec<Group>;

    /// The region map's input on the fitted `rows` of `obs` at the base model's posterior θ.
    fn region_signatures(
        &self,
        readout: &Self::Readout,
        obs: &[Observation],
        rows: &[usize],
        theta: &[f64],
    ) -> Result<RegionSignatures, DiagnosisError>;
}

/// One candidate's forward model: its parameters (the model's base ones first, then the
/// effect's), predictions of the fitted rows ([`Forward`]) and of every observation.
pub trait Candidate: Forward<Error = DiagnosisError> {
    fn parameters(&self) -> &[Parameter];
    /// How many leading parameters are the base model's.
    fn base_parameters(&self) -> usize;
    /// Every observation's prediction and Jacobian at θ.
    fn predict_all(&self, theta: &[f64]) -> Result<(DVector<f64>, DMatrix<f64>), DiagnosisError>;
}

/// What the region map fits, on the fitted rows: the base model's Jacobian over its base
/// parameters and, per region of [`REGIONS`], the whitened (`/sd`) change of every row for a
/// 100 % change of the region's bone stiffness and of its mass.
pub struct RegionSignatures {
    pub jacobian: DMatrix<f64>,
    pub parameters: Vec<Parameter>,
    pub stiffness: Vec<DVector<f64>>,
    pub mass: Vec<DVector<f64>>,
}

/// Runs the diagnosis of `model` on `data` with the candidates `effects`.
pub fn diagnose<M: DiagnosableModel>(
    model: &M,
    data: &Measurements,
    effects: &[&'static Effect],
    opts: &DiagnoseOptions,
) -> Result<Diagnosis, DiagnosisError> {
    let (mut obs, readout, holdout) = model.observations(data)?;
    let mut not_applicable: Vec<[String; 2]> = Vec::new();
    let mut candidates: Vec<&'static Effect> = Vec::new();
    for &e in effects {
        match model.not_applicable(e) {
            Some(why) => not_applicable.push([e.name.into(), why]),
            None => candidates.push(e),
        }
    }
    let base_failed =
        |f: Fitted| DiagnosisError::Data(format!("the base model could not be fitted: {}", f.result.failure.unwrap_or_default()));
    // The base model's discretisation error joins every observation's sd: one noise model for
    // every candidate. Estimated at a first posterior, that posterior warm-starts the base fit.
    let first = if M::DISCRETISATION_AT_POSTERIOR {
        let first = fit_candidate(model, &readout, None, &obs, 1.0, None, opts);
        let Some(f) = first.fit else { return Err(base_failed(first)) };
        Some(f.theta)
    } else {
        None
    };
    model.add_discretisation_error(&readout, &mut obs, first.as_deref())?;
    // The base model first: its posterior mode warm-starts every effect's fit.
    let none = fit_candidate(model, &readout, None, &obs, 1.0, first.as_deref(), opts);
    let Some(base) = none.fit.clone() else { return Err(base_failed(none)) };
    let mut fits: Vec<Fitted> = vec![none];
    fits.extend(
        candidates.par_iter().map(|&e| fit_candidate(model, &readout, Some(e), &obs, 1.0, Some(&base.theta), opts)).collect::<Vec<_>>(),
    );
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
                    let f = fit_candidate(model, &readout, Some(e), &obs, factor, Some(&base.theta), opts);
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
    let where_ = where_map::where_report(model, &readout, &fits[0].obs, &base_pred, &base)?;
    let kinds: Vec<&str> =
        [(!data.frequencies.is_empty(), "frequencies"), (!data.frfs.is_empty(), "frf"), (!data.strains.is_empty(), "strains")]
            .iter()
            .filter(|k| k.0)
            .map(|k| k.1)
            .collect();
    Ok(Diagnosis {
        data: kinds.join("+"),
        model: M::NAME,
        holdout,
        where_,
        which: Which { ranking, ambiguity_set, ambiguity_probability: mass, verdict, prior_width_sensitivity },
        how_far,
        not_applicable,
    })
}
