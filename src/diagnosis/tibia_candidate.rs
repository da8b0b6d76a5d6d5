//! A tibia candidate's forward model: the base model's free materials (and modal damping, when
//! damping ratios are observed) plus one effect's parameters, predicting every observation —
//! a mode's frequency or damping ratio, a gauge's strain — and its Jacobian.
//!
//! Material columns are exact (seed 000 eq. A7 through [`System::material_quadratic`]); an
//! effect's come from central differences of the assembly, exact for the knobs that enter K
//! and M linearly; strains' from central differences of full re-solves.

use nalgebra::{DMatrix, DVector};

use super::effects::{Effect, Knobs};
use super::observations::labelling_limit_hz;
use super::strain;
use super::tibia_model::{observe, observe_df, LabelledMode, Problem, TibiaModelError};
use super::{Candidate, DiagnosisError, Observation, Quantity};
use crate::estimation::{Forward, Parameter};

/// The materials (E1, E2, ρ1, ρ2, ρ3) and the knobs of one model evaluation.
type Setting = ([f64; 5], Knobs);

/// A candidate's forward model: materials with a prior sd, then the effect's parameters.
/// It predicts every observation; `rows` selects what the fit sees. The last evaluation is
/// cached, so the Jacobian after an accepted line-search step costs no extra eigen solve.
pub struct TibiaCandidate<'a> {
    problem: &'a Problem<'a>,
    effect: Option<&'static Effect>,
    targets: Vec<(String, Quantity)>,
    rows: Vec<usize>,
    pub(super) f_max_hz: f64,
    pub(super) n_materials: usize,
    /// Whether the base model's modal damping ratio is a parameter (after the materials).
    damping: bool,
    free_materials: Vec<usize>,
    pub(super) params: Vec<Parameter>,
    /// Per target: the strain sample it is, if it is one.
    samples: Vec<Option<strain::StrainSample>>,
    cache: std::cell::RefCell<Option<(Vec<f64>, std::rc::Rc<Evaluation>)>>,
}

pub(super) struct Evaluation {
    /// Every observation's prediction; NaN for a held-out one whose mode lost its label.
    pub(super) f: DVector<f64>,
    /// The mode paired with each label (None: a held-out label the model does not show).
    pub(super) modes: Vec<Option<LabelledMode>>,
}

impl TibiaCandidate<'_> {
    pub(super) fn split(&self, theta: &[f64]) -> ([f64; 5], Knobs) {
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

    pub(super) fn evaluate(&self, theta: &[f64]) -> Result<std::rc::Rc<Evaluation>, TibiaModelError> {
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
        let modes: Vec<Option<LabelledMode>> = self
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
    pub(super) fn central_pair(&self, theta: &[f64], c: usize) -> (Setting, Setting, f64) {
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
    pub(super) fn strain_predictions(&self, b: [f64; 5], kn: &Knobs) -> Result<Vec<Option<f64>>, TibiaModelError> {
        if self.samples.iter().all(Option::is_none) {
            return Ok(vec![None; self.samples.len()]);
        }
        let infl = strain::influence(self.problem.model, b, kn)?;
        Ok(self.samples.iter().map(|s| s.as_ref().map(|s| strain::predict(&infl, s))).collect())
    }

    /// Jacobian of every observation.
    pub(super) fn full_jacobian(&self, theta: &[f64]) -> Result<DMatrix<f64>, TibiaModelError> {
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

impl Forward for TibiaCandidate<'_> {
    type Error = DiagnosisError;
    fn predict(&self, theta: &[f64]) -> Result<DVector<f64>, DiagnosisError> {
        let ev = self.evaluate(theta)?;
        Ok(DVector::from_iterator(self.rows.len(), self.rows.iter().map(|&r| ev.f[r])))
    }

    fn jacobian(&self, theta: &[f64]) -> Result<DMatrix<f64>, DiagnosisError> {
        let j = self.full_jacobian(theta)?;
        Ok(DMatrix::from_fn(self.rows.len(), j.ncols(), |a, c| j[(self.rows[a], c)]))
    }
}

impl Candidate for TibiaCandidate<'_> {
    fn parameters(&self) -> &[Parameter] {
        &self.params
    }

    fn base_parameters(&self) -> usize {
        self.n_materials + usize::from(self.damping)
    }

    fn predict_all(&self, theta: &[f64]) -> Result<(DVector<f64>, DMatrix<f64>), DiagnosisError> {
        let f = self.evaluate(theta)?.f.clone();
        Ok((f, self.full_jacobian(theta)?))
    }
}

/// The tibia's candidate forward model of `effect` over `obs` (see [`TibiaCandidate`]).
pub(super) fn tibia_candidate<'a>(
    problem: &'a Problem<'a>,
    effect: Option<&'static Effect>,
    obs: &[Observation],
    rows: Vec<usize>,
    width: f64,
) -> TibiaCandidate<'a> {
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
    TibiaCandidate {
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

#[cfg(test)]
mod tests {
    use super::super::effects;
    use super::super::tibia_model::tests::default_model;
    use super::*;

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
            let cf = tibia_candidate(&problem, Some(e), &obs, (0..obs.len()).collect(), 1.0);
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
}
