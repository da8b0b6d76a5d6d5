//! The one Bayesian estimator of the crate, used by the calibration ([`crate::estimation::calibrate`])
//! and by every diagnosis candidate: Gauss–Newton with Gaussian priors and a backtracking line
//! search (seed 000 eq. 9), the posterior covariance `P⁻¹` (eq. 14), the Laplace log evidence at
//! the posterior mode, and a posterior-predictive check of held-out data.
//!
//! The solve runs in working coordinates `u = (θ − offset)/scale` ([`Scaling`]), so the
//! information matrix is well conditioned whatever the units (Pa next to kg). The loop has two
//! settings, [`FitOptions::calibration`] and [`FitOptions::diagnosis`]: they differ in scaling,
//! bound handling, line-search depth and stopping rule, and each reproduces the fits its callers
//! were validated with (seed 000's table 3 for the calibration, the diagnosis bench for the
//! candidates), so neither is bent to suit the other.

use nalgebra::{DMatrix, DVector};

/// One fitted parameter: Gaussian prior `N(mean, sd²)`, kept inside `[lo, hi]`.
#[derive(Clone, Debug, PartialEq, serde::Serialize)]
pub struct Parameter {
    pub name: String,
    pub unit: &'static str,
    pub mean: f64,
    pub sd: f64,
    pub lo: f64,
    pub hi: f64,
}

/// A forward model: predicted observables and their Jacobian at `θ`.
pub trait Forward {
    type Error;
    fn predict(&self, theta: &[f64]) -> Result<DVector<f64>, Self::Error>;
    /// `∂prediction/∂θ` (rows: observables, columns: parameters).
    fn jacobian(&self, theta: &[f64]) -> Result<DMatrix<f64>, Self::Error>;
}

/// The working coordinates the solve runs in.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Scaling {
    /// `z = (θ − μ)/σ`: the prior is `N(0, 1)` in every coordinate.
    PriorNormalised,
    /// `u = θ/μ`: the prior is `N(1, (σ/μ)²)` (seed 000's scaled parameters `b/b*`).
    RelativeToPrior,
}

/// What a step that leaves a parameter's `[lo, hi]` does.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Bounds {
    /// θ is clamped into `[lo, hi]`, and a parameter at a bound whose step points outward is
    /// held there while the step is re-solved for the others (active set).
    Project,
    /// A trial outside the open interval `(lo, hi)` is rejected like one that raises S.
    Reject,
}

/// When the iteration stops (besides the iteration limit and a failed line search).
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Convergence {
    /// No working coordinate moves by more than `max_change`, or S falls by less than
    /// `min_decrease · max(S, 1)`.
    Step { max_change: f64, min_decrease: f64 },
    /// Every working coordinate changes by less than this fraction of itself (with
    /// [`Scaling::RelativeToPrior`]: every parameter by less than this fraction).
    Relative(f64),
}

/// What a line-search trial the model cannot evaluate does.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum ModelFailure {
    /// Rejected like a trial that raises S (e.g. a mode pairing lost far from the data).
    Backtrack,
    /// Ends the fit with the model's error.
    Propagate,
}

/// Settings of [`fit`].
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct FitOptions {
    pub max_iterations: usize,
    pub scaling: Scaling,
    pub bounds: Bounds,
    /// Smallest line-search step fraction: halving below it ends the fit.
    pub min_step: f64,
    pub convergence: Convergence,
    pub model_failure: ModelFailure,
}

impl FitOptions {
    /// The calibration's setting (seed 000): parameters relative to their prior means, kept
    /// positive, up to ten halvings, stopping when no parameter changes by more than
    /// `tolerance` of itself; a model that fails to evaluate is an error.
    pub fn calibration(max_iterations: usize, tolerance: f64) -> FitOptions {
        FitOptions {
            max_iterations,
            scaling: Scaling::RelativeToPrior,
            bounds: Bounds::Reject,
            min_step: 1.0 / 1024.0,
            convergence: Convergence::Relative(tolerance),
            model_failure: ModelFailure::Propagate,
        }
    }

    /// The diagnosis candidates' setting: prior-normalised parameters projected onto their
    /// bounds, up to eight halvings, stopping when no parameter moves by more than 1e-3 prior
    /// sd (far below any posterior sd that matters) or S stops falling (1e-9 relative); a
    /// trial the model cannot evaluate is backtracked from.
    pub fn diagnosis(max_iterations: usize) -> FitOptions {
        FitOptions {
            max_iterations,
            scaling: Scaling::PriorNormalised,
            bounds: Bounds::Project,
            min_step: 1.0 / 256.0,
            convergence: Convergence::Step { max_change: 1e-3, min_decrease: 1e-9 },
            model_failure: ModelFailure::Backtrack,
        }
    }
}

/// A posterior fit.
#[derive(Clone, Debug)]
pub struct Fit {
    pub theta: Vec<f64>,
    /// Posterior covariance of θ (Laplace).
    pub covariance: DMatrix<f64>,
    /// Posterior covariance in the working coordinates of [`FitOptions::scaling`] (what the
    /// calibration reports its sd and correlations from).
    pub scaled_covariance: DMatrix<f64>,
    pub prediction: DVector<f64>,
    /// Noise-weighted data misfit χ² at the posterior mode.
    pub chi2: f64,
    /// χ² + prior term: the objective S.
    pub objective: f64,
    pub log_evidence: f64,
    pub iterations: usize,
    /// Why the iterations stopped.
    pub termination: Termination,
}

/// Why [`fit`] stopped iterating.
#[derive(Clone, Copy, Debug, PartialEq, Eq, serde::Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Termination {
    /// The convergence test of [`FitOptions::convergence`] passed.
    Converged,
    /// No step along the Gauss–Newton direction, down to [`FitOptions::min_step`] of it,
    /// lowered S (or kept the parameters inside their bounds): a minimum on a bound or
    /// of round-off, or a direction that leads nowhere.
    NoDescent,
    /// [`FitOptions::max_iterations`] reached first.
    IterationLimit,
}

/// Why a fit failed.
#[derive(Debug, thiserror::Error)]
pub enum FitError<E> {
    #[error(transparent)]
    Model(E),
    #[error("posterior information matrix is singular")]
    Singular,
}

/// A parameter's working coordinate: `θ = offset + scale·u`, prior `u ~ N(mean, sd²)`.
struct Working {
    offset: f64,
    scale: f64,
    mean: f64,
    sd: f64,
}

impl Working {
    fn of(p: &Parameter, scaling: Scaling) -> Working {
        match scaling {
            Scaling::PriorNormalised => Working { offset: p.mean, scale: p.sd, mean: 0.0, sd: 1.0 },
            Scaling::RelativeToPrior => Working { offset: 0.0, scale: p.mean, mean: 1.0, sd: p.sd / p.mean },
        }
    }
}

/// Maximises the posterior of `θ` given data `y ± sd` and the parameters' priors, starting
/// from `start` (default: the prior means; a nearby start only saves iterations).
pub fn fit<F: Forward>(
    forward: &F,
    params: &[Parameter],
    y: &DVector<f64>,
    sd: &[f64],
    start: Option<&[f64]>,
    opts: &FitOptions,
) -> Result<Fit, FitError<F::Error>> {
    let np = params.len();
    let coords: Vec<Working> = params.iter().map(|p| Working::of(p, opts.scaling)).collect();
    let project = opts.bounds == Bounds::Project;
    let w = DVector::from_iterator(sd.len(), sd.iter().map(|s| 1.0 / (s * s)));
    let theta_of = |u: &DVector<f64>| -> Vec<f64> {
        params
            .iter()
            .zip(&coords)
            .zip(u.iter())
            .map(|((p, c), u)| {
                let t = c.offset + c.scale * u;
                if project {
                    t.clamp(p.lo, p.hi)
                } else {
                    t
                }
            })
            .collect()
    };
    let u_of = |t: &[f64]| DVector::from_iterator(np, coords.iter().zip(t).map(|(c, t)| (t - c.offset) / c.scale));
    let inside = |t: &[f64]| project || params.iter().zip(t).all(|(p, &t)| p.lo < t && t < p.hi);
    let chi2_of = |f: &DVector<f64>| (y - f).iter().zip(w.iter()).map(|(r, w)| r * r * w).sum::<f64>();
    let prior_of =
        |u: &DVector<f64>| DVector::from_iterator(np, coords.iter().zip(u.iter()).map(|(c, u)| (u - c.mean) / c.sd)).norm_squared();
    let first = start.map_or_else(|| DVector::from_iterator(np, coords.iter().map(|c| c.mean)), u_of);
    // Projected, the working coordinates follow the clamped θ.
    let mut u = if project { u_of(&theta_of(&first)) } else { first };
    let mut theta = theta_of(&u);
    let mut f = forward.predict(&theta).map_err(FitError::Model)?;
    let mut objective = chi2_of(&f) + prior_of(&u);
    let mut iterations = 0;
    let mut termination = Termination::IterationLimit;
    // the Jacobian in the working coordinates and JᵀWJ + the prior precision
    type Information = (DMatrix<f64>, DMatrix<f64>);
    let information = |theta: &[f64]| -> Result<Information, FitError<F::Error>> {
        let jt = forward.jacobian(theta).map_err(FitError::Model)?;
        let ju = DMatrix::from_fn(jt.nrows(), np, |i, k| jt[(i, k)] * coords[k].scale);
        let mut p = ju.transpose() * DMatrix::from_diagonal(&w) * &ju;
        for k in 0..np {
            p[(k, k)] += 1.0 / (coords[k].sd * coords[k].sd);
        }
        Ok((ju, p))
    };
    while iterations < opts.max_iterations {
        iterations += 1;
        let (ju, p) = information(&theta)?;
        let r = y - &f;
        let mut g = ju.transpose() * r.component_mul(&w);
        for k in 0..np {
            g[k] += (coords[k].mean - u[k]) / (coords[k].sd * coords[k].sd);
        }
        let at_lo = |k: usize| theta[k] <= params[k].lo;
        let at_hi = |k: usize| theta[k] >= params[k].hi;
        let mut active = vec![false; np];
        let step = loop {
            let free: Vec<usize> = (0..np).filter(|&k| !active[k]).collect();
            let pf = DMatrix::from_fn(free.len(), free.len(), |a, b| p[(free[a], free[b])]);
            let gf = DVector::from_iterator(free.len(), free.iter().map(|&k| g[k]));
            let sf = pf.cholesky().ok_or(FitError::Singular)?.solve(&gf);
            let mut step = DVector::zeros(np);
            for (a, &k) in free.iter().enumerate() {
                step[k] = sf[a];
            }
            let newly: Vec<usize> = free.iter().copied().filter(|&k| (at_lo(k) && step[k] < 0.0) || (at_hi(k) && step[k] > 0.0)).collect();
            if newly.is_empty() {
                break step;
            }
            newly.iter().for_each(|&k| active[k] = true);
        };
        // Backtracking line search (Dennis & Schnabel): halve until S does not increase.
        let mut alpha = 1.0;
        let accepted = loop {
            let trial = &u + &step * alpha;
            let trial_theta = theta_of(&trial);
            let trial = if project { u_of(&trial_theta) } else { trial };
            if inside(&trial_theta) {
                match forward.predict(&trial_theta) {
                    Ok(tf) => {
                        let t_obj = chi2_of(&tf) + prior_of(&trial);
                        if t_obj <= objective {
                            break Some((trial_theta, trial, tf, t_obj));
                        }
                    }
                    Err(e) if opts.model_failure == ModelFailure::Propagate => return Err(FitError::Model(e)),
                    Err(_) => {}
                }
            }
            alpha *= 0.5;
            if alpha < opts.min_step {
                break None;
            }
        };
        let Some((t, tu, tf, t_obj)) = accepted else {
            termination = Termination::NoDescent;
            break;
        };
        let converged = match opts.convergence {
            Convergence::Step { max_change, min_decrease } => {
                (&tu - &u).amax() < max_change || objective - t_obj < min_decrease * t_obj.max(1.0)
            }
            Convergence::Relative(tolerance) => tu.iter().zip(u.iter()).map(|(a, b)| ((a - b) / b).abs()).fold(0.0, f64::max) < tolerance,
        };
        (theta, u, f, objective) = (t, tu, tf, t_obj);
        if converged {
            termination = Termination::Converged;
            break;
        }
    }
    let (_, p) = information(&theta)?;
    let chi2 = chi2_of(&f);
    let prior_sd: Vec<f64> = coords.iter().map(|c| c.sd).collect();
    let log_evidence = laplace_log_evidence(objective, sd, &prior_sd, &p).ok_or(FitError::Singular)?;
    let scaled_covariance = p.try_inverse().ok_or(FitError::Singular)?;
    let covariance = DMatrix::from_fn(np, np, |a, b| scaled_covariance[(a, b)] * coords[a].scale * coords[b].scale);
    Ok(Fit { theta, covariance, scaled_covariance, prediction: f, chi2, objective, log_evidence, iterations, termination })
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

/// Posterior-predictive check of held-out observations: the statistic
/// `χ² = rᵀ (V + J C Jᵀ)⁻¹ r` against a χ² distribution with one degree of freedom per
/// observation, where C is the posterior covariance and V the measurement noise.
/// Returns `(χ², p-value)`.
pub fn predictive_check(residual: &DVector<f64>, sd: &[f64], jacobian: &DMatrix<f64>, covariance: &DMatrix<f64>) -> (f64, f64) {
    let n = residual.len();
    if n == 0 {
        return (0.0, 1.0);
    }
    let mut c = jacobian * covariance * jacobian.transpose();
    for i in 0..n {
        c[(i, i)] += sd[i] * sd[i];
    }
    let chi2 = match c.cholesky() {
        Some(ch) => residual.dot(&ch.solve(residual)),
        None => f64::INFINITY,
    };
    (chi2, chi2_survival(chi2, n))
}

/// `P(X ≥ x)` for X ~ χ²(k).
pub fn chi2_survival(x: f64, k: usize) -> f64 {
    use statrs::distribution::{ChiSquared, ContinuousCDF};
    if !x.is_finite() {
        return 0.0;
    }
    ChiSquared::new(k as f64).map(|d| d.sf(x)).unwrap_or(0.0)
}

#[cfg(test)]
mod tests {
    use super::*;

    struct Linear {
        x: DMatrix<f64>,
    }
    impl Forward for Linear {
        type Error = ();
        fn predict(&self, t: &[f64]) -> Result<DVector<f64>, ()> {
            Ok(&self.x * DVector::from_column_slice(t))
        }
        fn jacobian(&self, _: &[f64]) -> Result<DMatrix<f64>, ()> {
            Ok(self.x.clone())
        }
    }

    #[test]
    fn linear_gaussian_fit_and_evidence_match_the_closed_form() {
        // y = X θ + e: posterior mean, covariance and evidence are closed-form Gaussians;
        // Gauss–Newton must land on them in one step (1e-9 relative, round-off level).
        let x = DMatrix::from_row_slice(4, 2, &[1.0, 0.5, 2.0, -1.0, 0.3, 3.0, -1.0, 1.0]);
        let params: Vec<Parameter> = [(0.5, 2.0), (-1.0, 0.7)]
            .iter()
            .enumerate()
            .map(|(i, &(mean, sd))| Parameter { name: format!("p{i}"), unit: "-", mean, sd, lo: -1e9, hi: 1e9 })
            .collect();
        let y = DVector::from_row_slice(&[1.0, 2.0, -0.5, 0.8]);
        let sd = [0.3, 0.5, 0.4, 0.2];
        let fit = fit(&Linear { x: x.clone() }, &params, &y, &sd, None, &FitOptions::diagnosis(20)).unwrap();
        let vy = DMatrix::from_diagonal(&DVector::from_iterator(4, sd.iter().map(|s| s * s)));
        let vb = DMatrix::from_diagonal(&DVector::from_iterator(2, params.iter().map(|p| p.sd * p.sd)));
        let mu = DVector::from_iterator(2, params.iter().map(|p| p.mean));
        let cov_y = &vy + &x * &vb * x.transpose();
        let e = &y - &x * &mu;
        let ch = cov_y.clone().cholesky().unwrap();
        let exact = -0.5 * e.dot(&ch.solve(&e)) - 0.5 * ch.determinant().ln() - 2.0 * (2.0 * std::f64::consts::PI).ln();
        assert!((fit.log_evidence - exact).abs() < 1e-9 * exact.abs(), "{} vs {exact}", fit.log_evidence);
        let post_cov = (x.transpose() * vy.clone().try_inverse().unwrap() * &x + vb.clone().try_inverse().unwrap()).try_inverse().unwrap();
        let post_mean = &post_cov * (x.transpose() * vy.try_inverse().unwrap() * &y + vb.try_inverse().unwrap() * &mu);
        for k in 0..2 {
            assert!((fit.theta[k] - post_mean[k]).abs() < 1e-9, "{:?} vs {post_mean}", fit.theta);
            for l in 0..2 {
                assert!((fit.covariance[(k, l)] - post_cov[(k, l)]).abs() < 1e-9 * post_cov[(k, k)]);
            }
        }
    }

    #[test]
    fn chi2_survival_matches_known_quantiles() {
        // Tabulated χ² quantiles: P(χ²(1) ≥ 3.841) = 0.05, P(χ²(5) ≥ 15.086) = 0.01.
        assert!((chi2_survival(3.841459, 1) - 0.05).abs() < 1e-6);
        assert!((chi2_survival(15.086272, 5) - 0.01).abs() < 1e-6);
    }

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
