//! Bayesian calibration of the material parameters against measured natural frequencies
//! (seed 000 eq. 8-14 and appendix).
//!
//! Minimises `S = (Y-f)ᵀ V_Y⁻¹ (Y-f) + (b*-b)ᵀ V_b⁻¹ (b*-b)` by Gauss–Newton with the prior
//! (eq. 9) and a backtracking line search, with analytic eigen-sensitivities
//! `∂ω²/∂E_q = φᵀ K̂_q φ`, `∂ω²/∂ρ_r = -ω² φᵀ M̂_r φ` (mass-normalised φ) and posterior
//! covariance `P⁻¹` (eq. 14). Measured and model modes are paired by type label (FML-2 with the
//! model's second FML mode), never by index.

use nalgebra::{DMatrix, DVector};
use serde::{Deserialize, Serialize};

use crate::beam::BeamModel;
use crate::beam::{free_free, Family, ModalAnalysis, ModalError, Mode};
use crate::material::{MaterialValues, Materials};

/// One measured natural frequency. The file format is seed 000's table 1 as transcribed in
/// `thomsen1990_excised_tibia.json`: `{"type": "FML-1", "f_hz": 431, "sd_hz": 1}`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct MeasuredFrequency {
    #[serde(rename = "type")]
    pub label: String,
    pub f_hz: f64,
    pub sd_hz: f64,
}

/// A measurement file: the measured frequencies under `measured_frequencies_table1` (or
/// `frequencies`); other keys are ignored, so the seed's JSON reads as it is.
#[derive(Clone, Debug, Deserialize)]
pub struct FrequencyData {
    #[serde(rename = "measured_frequencies_table1", alias = "frequencies")]
    pub frequencies: Vec<MeasuredFrequency>,
}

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
}

impl FrequencyData {
    /// Parses and checks a measurement file.
    pub fn from_json(text: &str) -> Result<FrequencyData, CalibrationError> {
        let de = &mut serde_json::Deserializer::from_str(text);
        let d: FrequencyData =
            serde_path_to_error::deserialize(de).map_err(|e| CalibrationError::Data(crate::subject::describe_json_error(&e)))?;
        d.validate()?;
        Ok(d)
    }

    fn validate(&self) -> Result<(), CalibrationError> {
        let field =
            |i: usize, f: &str, reason: String| CalibrationError::Field { field: format!("measured_frequencies_table1[{i}].{f}"), reason };
        if self.frequencies.is_empty() {
            return Err(CalibrationError::Data("no measured frequencies".into()));
        }
        for (i, m) in self.frequencies.iter().enumerate() {
            if parse_label(&m.label).is_none() {
                return Err(field(i, "type", format!("\"{}\" is not a mode label like FML-1, FAP-2, T-1, L-1", m.label)));
            }
            if !(m.f_hz.is_finite() && m.f_hz > 0.0) {
                return Err(field(i, "f_hz", format!("must be a positive frequency, found {}", m.f_hz)));
            }
            if !(m.sd_hz.is_finite() && m.sd_hz > 0.0) {
                return Err(field(i, "sd_hz", format!("must be a positive standard deviation, found {}", m.sd_hz)));
            }
            if self.frequencies[..i].iter().any(|o| o.label == m.label) {
                return Err(field(i, "type", format!("mode {} is listed twice", m.label)));
            }
        }
        Ok(())
    }
}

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

/// Laplace approximation of the log evidence of a Gauss–Newton fit with Gaussian prior:
/// `ln p(Y) ≈ −S/2 − ½ ln|V_Y| − ½ ln|V_b| − ½ ln|P| − (n/2) ln 2π`, S the objective at the
/// posterior mode, P the posterior precision (in any parametrisation: |V_b||P| is invariant).
/// Exact when the model is linear in the parameters.
pub fn laplace_log_evidence(objective: f64, data_sd: &[f64], prior_sd: &[f64], precision: &DMatrix<f64>) -> Option<f64> {
    let chol = precision.clone().cholesky()?;
    let log_det_p: f64 = 2.0 * chol.l().diagonal().iter().map(|d| d.ln()).sum::<f64>();
    let log_det_vy: f64 = data_sd.iter().map(|s| 2.0 * s.ln()).sum();
    let log_det_vb: f64 = prior_sd.iter().map(|s| 2.0 * s.ln()).sum();
    let n = data_sd.len() as f64;
    Some(-0.5 * objective - 0.5 * log_det_vy - 0.5 * log_det_vb - 0.5 * log_det_p - 0.5 * n * (2.0 * std::f64::consts::PI).ln())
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

struct Evaluation {
    modal: ModalAnalysis,
    f: DVector<f64>,
    objective: f64,
}

/// Calibrates the parameters that have a prior sd.
pub fn calibrate(
    model: &BeamModel,
    materials: &Materials,
    data: &FrequencyData,
    opts: &CalibrationOptions,
) -> Result<CalibrationResult, CalibrationError> {
    let priors = materials.priors();
    let prior_mean: Vec<f64> = priors.iter().map(|p| p.mean).collect();
    let free: Vec<usize> = (0..5).filter(|&j| priors[j].sd.is_some()).collect();
    if free.is_empty() {
        return Err(CalibrationError::NothingToCalibrate);
    }
    let labels: Vec<&str> = data.frequencies.iter().map(|m| m.label.as_str()).collect();
    let y = DVector::from_iterator(labels.len(), data.frequencies.iter().map(|m| m.f_hz));
    let w = DVector::from_iterator(labels.len(), data.frequencies.iter().map(|m| 1.0 / (m.sd_hz * m.sd_hz)));
    // Scaled parameters u_j = b_j / b*_j keep P well conditioned; prior of u is 1 ± sd/b*.
    let scale: Vec<f64> = free.iter().map(|&j| prior_mean[j]).collect();
    let u_sd: Vec<f64> = free.iter().map(|&j| priors[j].sd.unwrap() / prior_mean[j]).collect();
    let values_of = |u: &DVector<f64>| {
        let mut b: [f64; 5] = prior_mean.clone().try_into().unwrap();
        for (k, &j) in free.iter().enumerate() {
            b[j] = u[k] * scale[k];
        }
        MaterialValues::from_vec(b)
    };
    let evaluate = |u: &DVector<f64>| -> Result<Evaluation, CalibrationError> {
        let modal = free_free(model, &values_of(u))?;
        let f =
            DVector::from_iterator(labels.len(), labels.iter().map(|l| find(&modal, l).map(|m| m.f_hz)).collect::<Result<Vec<_>, _>>()?);
        let r = &y - &f;
        let data_term: f64 = r.iter().zip(w.iter()).map(|(r, w)| r * r * w).sum();
        let prior_term: f64 = u.iter().zip(&u_sd).map(|(u, s)| ((1.0 - u) / s).powi(2)).sum();
        Ok(Evaluation { modal, f, objective: data_term + prior_term })
    };
    let information = |ev: &Evaluation| -> Result<(DMatrix<f64>, DMatrix<f64>), CalibrationError> {
        let x_all = sensitivities(model, &ev.modal, &labels)?;
        let x = DMatrix::from_fn(labels.len(), free.len(), |i, k| x_all[(i, free[k])] * scale[k]);
        let mut p = x.transpose() * DMatrix::from_diagonal(&w) * &x;
        for k in 0..free.len() {
            p[(k, k)] += 1.0 / (u_sd[k] * u_sd[k]);
        }
        Ok((x, p))
    };

    let mut u = DVector::from_element(free.len(), 1.0);
    let mut ev = evaluate(&u)?;
    let mut iterations = 0;
    while iterations < opts.max_iterations {
        iterations += 1;
        let (x, p) = information(&ev)?;
        let r = &y - &ev.f;
        let mut g = x.transpose() * DVector::from_iterator(r.len(), r.iter().zip(w.iter()).map(|(r, w)| r * w));
        for k in 0..free.len() {
            g[k] += (1.0 - u[k]) / (u_sd[k] * u_sd[k]);
        }
        let step = p.cholesky().ok_or(CalibrationError::Singular)?.solve(&g);
        // Backtracking line search (Dennis & Schnabel): halve until S decreases and every
        // parameter stays positive.
        let mut alpha = 1.0;
        let accepted = loop {
            let trial = &u + &step * alpha;
            if trial.iter().all(|&v| v > 0.0) {
                let t = evaluate(&trial)?;
                if t.objective <= ev.objective {
                    break Some((trial, t));
                }
            }
            alpha *= 0.5;
            if alpha < 1.0 / 1024.0 {
                break None;
            }
        };
        let Some((trial, t)) = accepted else { break };
        let change = trial.iter().zip(u.iter()).map(|(a, b)| ((a - b) / b).abs()).fold(0.0, f64::max);
        u = trial;
        ev = t;
        if change < opts.tolerance {
            break;
        }
    }
    let (_, p) = information(&ev)?;
    let data_sd: Vec<f64> = data.frequencies.iter().map(|m| m.sd_hz).collect();
    let log_evidence = laplace_log_evidence(ev.objective, &data_sd, &u_sd, &p).ok_or(CalibrationError::Singular)?;
    let cov = p.try_inverse().ok_or(CalibrationError::Singular)?;
    let values = values_of(&u);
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
                sd: k.map(|k| cov[(k, k)].sqrt() * scale[k]),
            }
        })
        .collect();
    let correlation =
        (0..free.len()).map(|a| (0..free.len()).map(|b| cov[(a, b)] / (cov[(a, a)] * cov[(b, b)]).sqrt()).collect()).collect();
    let modes: Vec<ModeFit> = data
        .frequencies
        .iter()
        .zip(ev.f.iter())
        .map(|(m, &f)| ModeFit {
            label: m.label.clone(),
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
    Ok(CalibrationResult {
        parameters,
        modes,
        rms_deviation_pct: rms,
        max_abs_deviation_pct: max_abs,
        iterations,
        objective: ev.objective,
        log_evidence,
        predicted,
        correlation,
        values,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn laplace_evidence_is_exact_for_a_linear_gaussian_model() {
        // y = X b + e, e ~ N(0, diag(sy²)), b ~ N(b*, diag(sb²)): the evidence is the Gaussian
        // N(y; X b*, V_y + X V_b Xᵀ) in closed form; the Laplace formula at the exact posterior
        // mode must reproduce it to round-off (1e-10).
        let (n, p) = (7, 3);
        let mut seed = 11u64;
        let mut rnd = || {
            seed = seed.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
            (seed >> 11) as f64 / (1u64 << 53) as f64 - 0.5
        };
        let x = DMatrix::from_fn(n, p, |_, _| rnd() * 4.0);
        let sy: Vec<f64> = (0..n).map(|_| 0.5 + rnd().abs()).collect();
        let sb: Vec<f64> = (0..p).map(|_| 1.0 + rnd().abs()).collect();
        let bstar = DVector::from_fn(p, |_, _| rnd());
        let y = DVector::from_fn(n, |_, _| rnd() * 3.0);
        let vy_inv = DMatrix::from_diagonal(&DVector::from_iterator(n, sy.iter().map(|s| 1.0 / (s * s))));
        let vb_inv = DMatrix::from_diagonal(&DVector::from_iterator(p, sb.iter().map(|s| 1.0 / (s * s))));
        let prec = x.transpose() * &vy_inv * &x + &vb_inv;
        let mode = prec.clone().cholesky().unwrap().solve(&(x.transpose() * &vy_inv * &y + &vb_inv * &bstar));
        let r = &y - &x * &mode;
        let d = &bstar - &mode;
        let s_min = (r.transpose() * &vy_inv * &r)[0] + (d.transpose() * &vb_inv * &d)[0];
        let laplace = laplace_log_evidence(s_min, &sy, &sb, &prec).unwrap();
        let cov = DMatrix::from_diagonal(&DVector::from_iterator(n, sy.iter().map(|s| s * s)))
            + &x * DMatrix::from_diagonal(&DVector::from_iterator(p, sb.iter().map(|s| s * s))) * x.transpose();
        let e = &y - &x * &bstar;
        let chol = cov.clone().cholesky().unwrap();
        let quad = (e.transpose() * chol.solve(&e))[0];
        let log_det: f64 = 2.0 * chol.l().diagonal().iter().map(|v| v.ln()).sum::<f64>();
        let exact = -0.5 * quad - 0.5 * log_det - 0.5 * n as f64 * (2.0 * std::f64::consts::PI).ln();
        assert!((laplace - exact).abs() < 1e-10 * exact.abs(), "{laplace} vs {exact}");
    }
}
