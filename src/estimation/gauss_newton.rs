//! The Bayesian estimator every diagnosis candidate is fitted with: Gauss–Newton with Gaussian
//! priors and a backtracking line search (seed 000 eq. 9, as [`crate::estimation`]), the
//! Laplace log evidence at the posterior mode, and a posterior-predictive check.
//!
//! Parameters are handled in prior-normalised form `z = (θ − μ)/σ`, so the prior term is `|z|²`
//! and the information matrix is well conditioned whatever the units (Pa next to kg).

use nalgebra::{DMatrix, DVector};

use crate::estimation::laplace_log_evidence;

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

/// A posterior fit.
#[derive(Clone, Debug)]
pub struct Fit {
    pub theta: Vec<f64>,
    /// Posterior covariance of θ (Laplace).
    pub covariance: DMatrix<f64>,
    pub prediction: DVector<f64>,
    /// Noise-weighted data misfit χ² at the posterior mode.
    pub chi2: f64,
    /// χ² + prior term: the objective S.
    pub objective: f64,
    pub log_evidence: f64,
    pub iterations: usize,
}

/// Why a fit failed.
#[derive(Debug, thiserror::Error)]
pub enum FitError<E> {
    #[error(transparent)]
    Model(E),
    #[error("posterior information matrix is singular")]
    Singular,
}

/// Maximises the posterior of `θ` given data `y ± sd` and the parameters' priors, starting
/// from `start` (default: the prior means; a nearby start only saves iterations).
pub fn fit<F: Forward>(
    forward: &F,
    params: &[Parameter],
    y: &DVector<f64>,
    sd: &[f64],
    start: Option<&[f64]>,
    max_iterations: usize,
) -> Result<Fit, FitError<F::Error>> {
    let np = params.len();
    let w = DVector::from_iterator(sd.len(), sd.iter().map(|s| 1.0 / (s * s)));
    let theta_of =
        |z: &DVector<f64>| -> Vec<f64> { params.iter().zip(z.iter()).map(|(p, z)| (p.mean + p.sd * z).clamp(p.lo, p.hi)).collect() };
    let z_of = |t: &[f64]| DVector::from_iterator(np, params.iter().zip(t).map(|(p, t)| (t - p.mean) / p.sd));
    let chi2_of = |f: &DVector<f64>| (y - f).iter().zip(w.iter()).map(|(r, w)| r * r * w).sum::<f64>();
    let mut z = z_of(&theta_of(&start.map_or_else(|| DVector::zeros(np), |t| z_of(t))));
    let mut theta = theta_of(&z);
    let mut f = forward.predict(&theta).map_err(FitError::Model)?;
    let mut objective = chi2_of(&f) + z.norm_squared();
    let mut iterations = 0;
    let information = |theta: &[f64]| -> Result<(DMatrix<f64>, DMatrix<f64>), FitError<F::Error>> {
        let jt = forward.jacobian(theta).map_err(FitError::Model)?;
        let jz = DMatrix::from_fn(jt.nrows(), np, |i, k| jt[(i, k)] * params[k].sd);
        let mut p = jz.transpose() * DMatrix::from_diagonal(&w) * &jz;
        for k in 0..np {
            p[(k, k)] += 1.0;
        }
        Ok((jz, p))
    };
    while iterations < max_iterations {
        iterations += 1;
        let (jz, p) = information(&theta)?;
        let r = y - &f;
        let g = jz.transpose() * r.component_mul(&w) - &z;
        // Projected Gauss–Newton: a parameter at a bound whose step points outward is held
        // there and the step re-solved for the others (active set).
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
        let mut alpha = 1.0;
        let accepted = loop {
            let trial_theta = theta_of(&(&z + &step * alpha));
            let trial_z = z_of(&trial_theta);
            // A trial the model cannot evaluate (e.g. a mode pairing lost far from the
            // data) is rejected like one that increases S.
            if let Ok(tf) = forward.predict(&trial_theta) {
                let t_obj = chi2_of(&tf) + trial_z.norm_squared();
                if t_obj <= objective {
                    break Some((trial_theta, trial_z, tf, t_obj));
                }
            }
            alpha *= 0.5;
            if alpha < 1.0 / 256.0 {
                break None;
            }
        };
        let Some((t, tz, tf, t_obj)) = accepted else { break };
        let change = (&tz - &z).amax();
        let decrease = objective - t_obj;
        (theta, z, f, objective) = (t, tz, tf, t_obj);
        // Converged when no parameter moves by more than 1e-3 prior sd (far below any
        // posterior sd that matters), or S stops falling.
        if change < 1e-3 || decrease < 1e-9 * objective.max(1.0) {
            break;
        }
    }
    let (_, p) = information(&theta)?;
    let chi2 = chi2_of(&f);
    let log_evidence = laplace_log_evidence(objective, sd, &vec![1.0; np], &p).ok_or(FitError::Singular)?;
    let pz_inv = p.try_inverse().ok_or(FitError::Singular)?;
    let covariance = DMatrix::from_fn(np, np, |a, b| pz_inv[(a, b)] * params[a].sd * params[b].sd);
    Ok(Fit { theta, covariance, prediction: f, chi2, objective, log_evidence, iterations })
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
        let fit = fit(&Linear { x: x.clone() }, &params, &y, &sd, None, 20).unwrap();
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
}
