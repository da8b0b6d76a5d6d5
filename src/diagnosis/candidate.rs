//! Fitting, re-pairing and judging one candidate, and ranking them: the part of the diagnosis
//! every model shares.
//!
//! A candidate is fitted from the model's starts ([`DiagnosableModel::starts`]), the best
//! posterior kept; where observations were paired with model modes, they are re-paired with
//! the candidate's own posterior modes and refitted until the labels settle. The fitted rows'
//! χ² and the held-out rows' posterior-predictive check judge it; the evidence ranks it.

use nalgebra::{DMatrix, DVector};

use super::effects::Effect;
use super::{
    Candidate, CandidateResult, DiagnosableModel, DiagnoseOptions, FittedParameter, Gap, HowFar, Observation, Quantity, AMBIGUITY_MASS,
    PPC_ALPHA, STRONG_LOG_BAYES_FACTOR,
};
use crate::estimation::{chi2_survival, fit, predictive_check, Fit, FitOptions, Parameter};

pub(super) struct Fitted {
    pub(super) result: CandidateResult,
    pub(super) fit: Option<Fit>,
    /// The observations as this candidate labelled them.
    pub(super) obs: Vec<Observation>,
}

/// Fits one candidate and, where labels came from pairing, re-pairs the observed modes with
/// the candidate's own posterior modes and refits until the labels settle (at most 3 times).
/// An effect that shifts one family more than another (flesh mass lowers bending, not
/// torsion) otherwise keeps the base model's pairing, which can be wrong in a dense band.
pub(super) fn fit_candidate<M: DiagnosableModel>(
    model: &M,
    readout: &M::Readout,
    effect: Option<&'static Effect>,
    obs: &[Observation],
    width: f64,
    warm: Option<&[f64]>,
    opts: &DiagnoseOptions,
) -> Fitted {
    let mut fitted = fit_once(model, readout, effect, obs, width, warm, opts);
    if !obs.iter().any(|o| o.paired) {
        return fitted;
    }
    // Extra peaks can only be paired once the effect makes a mode near them; at its prior mean
    // (a support at zero stiffness) it makes none, and the local gradient may hold it there.
    // So also start with the effect's parameters one prior sd above their means, paired there.
    if effect.is_some() && obs.iter().any(|o| o.unmatched()) {
        let cf = model.candidate(readout, effect, obs, Vec::new(), width);
        let theta0: Vec<f64> = cf
            .parameters()
            .iter()
            .enumerate()
            .map(|(k, p)| match warm {
                Some(w) if k < w.len() => w[k],
                _ if k < cf.base_parameters() => p.mean.clamp(p.lo, p.hi),
                _ => (p.mean + p.sd).clamp(p.lo, p.hi),
            })
            .collect();
        if let Some(relabelled) = model.repair(readout, effect, obs, width, &theta0) {
            let alt = fit_once(model, readout, effect, &relabelled, width, Some(&theta0), opts);
            if alt.result.log_evidence > fitted.result.log_evidence {
                fitted = alt;
            }
        }
    }
    for _ in 0..3 {
        let Some(theta) = fitted.fit.as_ref().map(|f| f.theta.clone()) else { break };
        let Some(relabelled) = model.repair(readout, effect, &fitted.obs, width, &theta) else { break };
        let again = fit_once(model, readout, effect, &relabelled, width, Some(&theta), opts);
        if again.fit.is_none() {
            break;
        }
        fitted = again;
    }
    fitted
}

/// Fits one candidate once from each of the model's starts and keeps the best posterior.
fn fit_once<M: DiagnosableModel>(
    model: &M,
    readout: &M::Readout,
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
    let cf = model.candidate(readout, effect, obs, rows.clone(), width);
    let y = DVector::from_iterator(rows.len(), rows.iter().map(|&i| obs[i].value));
    let sd: Vec<f64> = rows.iter().map(|&i| obs[i].sd).collect();
    let failed = |reason: String| Fitted { result: CandidateResult::failed(&name, reason), fit: None, obs: obs.to_vec() };
    let options = FitOptions::diagnosis(opts.max_iterations);
    let mut best: Option<Fit> = None;
    let mut error = None;
    for start in model.starts(&cf, effect, warm) {
        match fit(&cf, cf.parameters(), &y, &sd, start.as_deref(), &options) {
            Ok(f) if best.as_ref().is_none_or(|b| f.objective < b.objective) => best = Some(f),
            Ok(_) => {}
            Err(e) => error = Some(e.to_string()),
        }
    }
    let Some(f) = best else { return failed(error.unwrap_or_default()) };
    // Predictions and predictive check for every observation at the posterior mode.
    let (pred, jac) = match cf.predict_all(&f.theta) {
        Ok(x) => x,
        Err(e) => return failed(e.to_string()),
    };
    // Held-out labels the posterior model does not show cannot be checked; the rest are.
    let hi: Vec<usize> = hi.into_iter().filter(|&i| pred[i].is_finite()).collect();
    let mut result = CandidateResult::judged(name, cf.parameters(), &f, obs, &rows, &hi, &pred, &jac);
    result.log_evidence += unmatched_ln_density;
    Fitted { result, fit: Some(f), obs: obs.to_vec() }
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
