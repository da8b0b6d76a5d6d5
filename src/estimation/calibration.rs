//! Bayesian calibration of the material parameters against measured natural frequencies
//! (seed 000 eq. 8-14 and appendix).
//!
//! Minimises `S = (Y-f)ᵀ V_Y⁻¹ (Y-f) + (b*-b)ᵀ V_b⁻¹ (b*-b)` with the crate's one estimator
//! ([`crate::estimation::fit`], Gauss–Newton with the prior (eq. 9) and a backtracking line
//! search, in its [`FitOptions::calibration`] setting), with analytic eigen-sensitivities
//! `∂ω²/∂E_q = φᵀ K̂_q φ`, `∂ω²/∂ρ_r = -ω² φᵀ M̂_r φ` (mass-normalised φ) and posterior
//! covariance `P⁻¹` (eq. 14). Measured and model modes are paired by type label (FML-2 with the
//! model's second FML mode), never by index.
//!
//! A measured frequency more than a factor [`PAIRING_RATIO`] from its mode at the prior means
//! cannot be that mode (frequencies go as √(E/ρ): a factor 2 takes E/ρ four times off its
//! prior, tens of prior sd for any bone) and is refused by field, with the model mode nearest
//! to it. A fit that stops before its convergence test passes is returned with
//! `converged: false` and a warning saying why.

use std::cell::RefCell;
use std::rc::Rc;

use nalgebra::{DMatrix, DVector};
use serde::Serialize;

use crate::beam::BeamModel;
use crate::beam::{free_free, Family, ModalAnalysis, ModalError, Mode};
use crate::material::{MaterialValues, Materials};

use super::gauss_newton::{fit, FitError, FitOptions, Forward, Parameter, Termination};
use super::measurements::Measurements;

/// Names, units and display scales of the five parameters, in seed order.
pub const PARAMETERS: [(&str, &str, &str); 5] = [
    ("E1", "Pa", "compact bone Young's modulus"),
    ("E2", "Pa", "cancellous bone Young's modulus"),
    ("rho1", "kg/m^3", "compact bone density"),
    ("rho2", "kg/m^3", "cancellous bone density"),
    ("rho3", "kg/m^3", "marrow density"),
];

#[derive(Debug, thiserror::Error)]
pub enum CalibrationError {
    #[error("measurement file: {0}")]
    Data(String),
    #[error("{field}: {reason}")]
    Field { field: String, reason: String },
    #[error("model has no mode {0} (the measured modes must all exist in the model's spectrum)")]
    MissingMode(String),
    #[error("no parameter has a prior sd: nothing to calibrate")]
    NothingToCalibrate,
    #[error(transparent)]
    Modal(#[from] ModalError),
    #[error("posterior information matrix is singular")]
    Singular,
    #[error("{field}: measured {measured_hz} Hz cannot be the model's {label} ({model_hz:.1} Hz at the prior means, a factor {ratio:.3e} away; the pairing allows a factor {PAIRING_RATIO}); the model mode nearest to it is {nearest} — check the units, the label and the subject")]
    Unpairable { field: String, measured_hz: f64, label: String, model_hz: f64, ratio: f64, nearest: String },
}

/// How far (as a ratio either way) a measured frequency may lie from its mode at the prior means.
pub const PAIRING_RATIO: f64 = 2.0;

/// Splits `FML-2` into its family and order.
pub fn parse_label(s: &str) -> Option<(Family, usize)> {
    let (f, n) = s.split_once('-')?;
    let n: usize = n.parse().ok()?;
    (n >= 1).then_some((Family::parse(f)?, n))
}

#[derive(Clone, Copy, Debug)]
pub struct CalibrationOptions {
    pub max_iterations: usize,
    /// Stop when every parameter changes by less than this fraction in one iteration
    /// (the seed stopped at 0.01 %).
    pub tolerance: f64,
}

impl Default for CalibrationOptions {
    fn default() -> Self {
        CalibrationOptions { max_iterations: 50, tolerance: 1e-4 }
    }
}

#[derive(Clone, Debug, Serialize)]
pub struct ParameterResult {
    pub name: &'static str,
    pub unit: &'static str,
    pub description: &'static str,
    pub prior: f64,
    pub prior_sd: Option<f64>,
    pub value: f64,
    /// Posterior sd from P⁻¹ (None for parameters held at their prior).
    pub sd: Option<f64>,
}

#[derive(Clone, Debug, Serialize)]
pub struct ModeFit {
    #[serde(rename = "type")]
    pub label: String,
    pub measured_hz: f64,
    pub sd_hz: f64,
    pub model_hz: f64,
    pub deviation_pct: f64,
}

#[derive(Clone, Debug, Serialize)]
pub struct Predicted {
    #[serde(rename = "type")]
    pub label: String,
    pub model_hz: f64,
}

#[derive(Clone, Debug, Serialize)]
pub struct CalibrationResult {
    pub parameters: Vec<ParameterResult>,
    pub modes: Vec<ModeFit>,
    pub rms_deviation_pct: f64,
    pub max_abs_deviation_pct: f64,
    pub iterations: usize,
    /// Whether the fit met its convergence test (see `termination`, `warnings`).
    pub converged: bool,
    pub termination: Termination,
    /// What a user should know before trusting the result (empty when converged).
    pub warnings: Vec<String>,
    pub objective: f64,
    /// ln p(data | model) by the Laplace approximation at the posterior mode (exact for a
    /// linear-Gaussian model): what ranks competing model extensions.
    pub log_evidence: f64,
    /// Model modes not used in the fit, up to 4.5 kHz.
    pub predicted: Vec<Predicted>,
    /// Posterior correlation matrix of the calibrated parameters (order of `parameters` with sd).
    pub correlation: Vec<Vec<f64>>,
    #[serde(skip)]
    pub values: MaterialValues,
}

/// Highest frequency reported among the predictions.
pub const PREDICTION_LIMIT_HZ: f64 = 4500.0;

fn find<'a>(modal: &'a ModalAnalysis, label: &str) -> Result<&'a Mode, CalibrationError> {
    modal.by_label(label).ok_or_else(|| CalibrationError::MissingMode(label.into()))
}

/// Sensitivities ∂f_i/∂b_j [Hz per parameter unit] of measured modes to all five parameters.
pub fn sensitivities(model: &BeamModel, modal: &ModalAnalysis, labels: &[&str]) -> Result<DMatrix<f64>, CalibrationError> {
    let mut x = DMatrix::zeros(labels.len(), 5);
    for (i, label) in labels.iter().enumerate() {
        let m = find(modal, label)?;
        let phi = DVector::from_column_slice(&m.shape);
        let quad = |a: &DMatrix<f64>| phi.dot(&(a * &phi));
        let df_dl = 1.0 / (8.0 * std::f64::consts::PI.powi(2) * m.f_hz);
        x[(i, 0)] = df_dl * quad(&model.k_unit[0]);
        x[(i, 1)] = df_dl * quad(&model.k_unit[1]);
        for r in 0..3 {
            x[(i, 2 + r)] = -df_dl * m.omega2 * quad(&model.m_unit[r]);
        }
    }
    Ok(x)
}

/// The measured modes' labels: the calibration pairs measured and model modes by label only.
fn mode_labels(data: &Measurements) -> Result<Vec<&str>, CalibrationError> {
    if data.frequencies.is_empty() {
        return Err(CalibrationError::Data("no measured frequencies".into()));
    }
    let field = |i: usize| format!("{}[{i}].type", data.frequencies_key.name());
    data.frequencies
        .iter()
        .enumerate()
        .map(|(i, m)| {
            m.label.as_deref().ok_or_else(|| CalibrationError::Field {
                field: field(i),
                reason: "missing (the calibration pairs measured and model modes by label)".into(),
            })
        })
        .collect()
}

/// The measured modes' frequencies as a function of the parameters with a prior sd (in seed
/// order), the others held at their prior means. The last evaluation is kept, so the
/// sensitivities after an accepted line-search step cost no extra eigen solve.
struct FrequencyForward<'a> {
    model: &'a BeamModel,
    prior_mean: [f64; 5],
    free: Vec<usize>,
    labels: Vec<&'a str>,
    cache: RefCell<Option<(Vec<f64>, Rc<Evaluation>)>>,
}

struct Evaluation {
    modal: ModalAnalysis,
    f: DVector<f64>,
}

impl FrequencyForward<'_> {
    fn values(&self, theta: &[f64]) -> MaterialValues {
        let mut b = self.prior_mean;
        for (k, &j) in self.free.iter().enumerate() {
            b[j] = theta[k];
        }
        MaterialValues::from_vec(b)
    }

    fn evaluate(&self, theta: &[f64]) -> Result<Rc<Evaluation>, CalibrationError> {
        if let Some((t, ev)) = self.cache.borrow().as_ref() {
            if t.as_slice() == theta {
                return Ok(ev.clone());
            }
        }
        let modal = free_free(self.model, &self.values(theta))?;
        let f = self.labels.iter().map(|l| find(&modal, l).map(|m| m.f_hz)).collect::<Result<Vec<_>, _>>()?;
        let ev = Rc::new(Evaluation { modal, f: DVector::from_vec(f) });
        *self.cache.borrow_mut() = Some((theta.to_vec(), ev.clone()));
        Ok(ev)
    }
}

impl Forward for FrequencyForward<'_> {
    type Error = CalibrationError;
    fn predict(&self, theta: &[f64]) -> Result<DVector<f64>, CalibrationError> {
        Ok(self.evaluate(theta)?.f.clone())
    }

    fn jacobian(&self, theta: &[f64]) -> Result<DMatrix<f64>, CalibrationError> {
        let x = sensitivities(self.model, &self.evaluate(theta)?.modal, &self.labels)?;
        Ok(DMatrix::from_fn(x.nrows(), self.free.len(), |i, k| x[(i, self.free[k])]))
    }
}

/// Calibrates the parameters that have a prior sd against every measured frequency of `data`
/// (a `holdout` flag is the diagnosis's; FRFs and strains are not read).
pub fn calibrate(
    model: &BeamModel,
    materials: &Materials,
    data: &Measurements,
    opts: &CalibrationOptions,
) -> Result<CalibrationResult, CalibrationError> {
    let labels = mode_labels(data)?;
    let priors = materials.priors();
    let prior_mean = priors.map(|p| p.mean);
    let free: Vec<usize> = (0..5).filter(|&j| priors[j].sd.is_some()).collect();
    if free.is_empty() {
        return Err(CalibrationError::NothingToCalibrate);
    }
    let y = DVector::from_iterator(labels.len(), data.frequencies.iter().map(|m| m.f_hz));
    let data_sd: Vec<f64> = data.frequencies.iter().map(|m| m.sd_hz).collect();
    // The seed's parameters stay positive: no upper bound, a trial at or below zero is rejected.
    let params: Vec<Parameter> = free
        .iter()
        .map(|&j| Parameter {
            name: PARAMETERS[j].0.into(),
            unit: PARAMETERS[j].1,
            mean: prior_mean[j],
            sd: priors[j].sd.unwrap(),
            lo: 0.0,
            hi: f64::INFINITY,
        })
        .collect();
    let forward = FrequencyForward { model, prior_mean, free: free.clone(), labels: labels.clone(), cache: RefCell::default() };
    // the prior means' evaluation is the fit's first (cached): pairing costs no extra solve
    let at_prior = forward.evaluate(&params.iter().map(|p| p.mean).collect::<Vec<_>>())?;
    for (i, (&measured_hz, (&model_hz, &label))) in y.iter().zip(at_prior.f.iter().zip(&labels)).enumerate() {
        let ratio = (measured_hz / model_hz).max(model_hz / measured_hz);
        if !(ratio <= PAIRING_RATIO) {
            let nearest = at_prior
                .modal
                .modes
                .iter()
                .min_by(|a, b| (a.f_hz / measured_hz).ln().abs().total_cmp(&(b.f_hz / measured_hz).ln().abs()))
                .map_or("none".into(), |m| format!("{} at {:.1} Hz", m.label(), m.f_hz));
            return Err(CalibrationError::Unpairable {
                field: format!("{}[{i}].f_hz", data.frequencies_key.name()),
                measured_hz,
                label: label.into(),
                model_hz,
                ratio,
                nearest,
            });
        }
    }
    let fit =
        fit(&forward, &params, &y, &data_sd, None, &FitOptions::calibration(opts.max_iterations, opts.tolerance)).map_err(|e| match e {
            FitError::Model(e) => e,
            FitError::Singular => CalibrationError::Singular,
        })?;
    let ev = forward.evaluate(&fit.theta)?;
    let cov = &fit.scaled_covariance;
    let values = forward.values(&fit.theta);
    let bv = values.to_vec();
    let parameters = (0..5)
        .map(|j| {
            let k = free.iter().position(|&f| f == j);
            ParameterResult {
                name: PARAMETERS[j].0,
                unit: PARAMETERS[j].1,
                description: PARAMETERS[j].2,
                prior: prior_mean[j],
                prior_sd: priors[j].sd,
                value: bv[j],
                sd: k.map(|k| cov[(k, k)].sqrt() * prior_mean[j]),
            }
        })
        .collect();
    let correlation =
        (0..free.len()).map(|a| (0..free.len()).map(|b| cov[(a, b)] / (cov[(a, a)] * cov[(b, b)]).sqrt()).collect()).collect();
    let modes: Vec<ModeFit> = data
        .frequencies
        .iter()
        .zip(fit.prediction.iter())
        .zip(&labels)
        .map(|((m, &f), &label)| ModeFit {
            label: label.into(),
            measured_hz: m.f_hz,
            sd_hz: m.sd_hz,
            model_hz: f,
            deviation_pct: 100.0 * (f - m.f_hz) / m.f_hz,
        })
        .collect();
    let n = modes.len() as f64;
    let rms = (modes.iter().map(|m| m.deviation_pct.powi(2)).sum::<f64>() / n).sqrt();
    let max_abs = modes.iter().map(|m| m.deviation_pct.abs()).fold(0.0, f64::max);
    let predicted = ev
        .modal
        .modes
        .iter()
        .filter(|m| m.f_hz <= PREDICTION_LIMIT_HZ && !labels.contains(&m.label().as_str()))
        .map(|m| Predicted { label: m.label(), model_hz: m.f_hz })
        .collect();
    let warnings = match fit.termination {
        Termination::Converged => vec![],
        Termination::NoDescent => vec![format!(
            "not converged: after {} iterations no step lowered the objective before the parameters changed by less than {} of themselves; the result may not be the posterior mode (check the data against the model)",
            fit.iterations, opts.tolerance
        )],
        Termination::IterationLimit => vec![format!(
            "not converged: the iteration limit {} was reached before the parameters changed by less than {} of themselves",
            opts.max_iterations, opts.tolerance
        )],
    };
    Ok(CalibrationResult {
        parameters,
        modes,
        rms_deviation_pct: rms,
        max_abs_deviation_pct: max_abs,
        iterations: fit.iterations,
        converged: fit.termination == Termination::Converged,
        termination: fit.termination,
        warnings,
        objective: fit.objective,
        log_evidence: fit.log_evidence,
        predicted,
        correlation,
        values,
    })
}
