//! The where-report every model shares: the base model's residuals, their groups (the model's
//! own, then the fitted and held-out splits), and the region map.
//!
//! The region map fits, for each region of the bone, one change of its bone stiffness (or
//! mass) to the base model's fitted residual with the base parameters refitted under their
//! priors, linearised at the posterior mode: the model supplies the signatures
//! ([`DiagnosableModel::region_signatures`]), the fit is [`single_amplitude_fit`].

use nalgebra::{DMatrix, DVector};

use super::{DiagnosableModel, DiagnosisError, Group, Observation, Quantity, RegionEntry, ResidualEntry, Where};
use crate::estimation::{chi2_survival, Fit};

/// Regions along the bone for the where-map, distal to proximal, as fractions of the length.
pub const REGIONS: [(&str, f64, f64); 5] = [
    ("distal metaphysis", 0.0, 0.2),
    ("distal shaft", 0.2, 0.4),
    ("mid shaft", 0.4, 0.6),
    ("proximal shaft", 0.6, 0.8),
    ("proximal metaphysis", 0.8, 1.0),
];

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

/// One group per frequency band `[lo, hi)` [Hz] of the residuals that have a frequency.
pub(super) fn band_groups(bands: &[(f64, f64)], residuals: &[ResidualEntry]) -> Vec<Group> {
    bands
        .iter()
        .filter_map(|&(lo, hi)| {
            let name = if hi.is_finite() { format!("band {lo:.0}-{hi:.0} Hz") } else { format!("band above {lo:.0} Hz") };
            group(name, residuals.iter().filter(|r| r.quantity != Quantity::Strain && r.mode_hz >= lo && r.mode_hz < hi).collect())
        })
        .collect()
}

/// The where-report of the base model: residuals of `obs` (as the base model labelled them)
/// against its predictions `pred` at the posterior `base`, their groups and the region map.
pub(super) fn where_report<M: DiagnosableModel>(
    model: &M,
    readout: &M::Readout,
    obs: &[Observation],
    pred: &[f64],
    base: &Fit,
) -> Result<Where, DiagnosisError> {
    let residuals = residual_entries(obs, pred);
    let mut groups = model.groups(readout, obs, &residuals);
    groups.extend(group("fitted".into(), residuals.iter().filter(|r| !r.holdout).collect()));
    groups.extend(group("held out".into(), residuals.iter().filter(|r| r.holdout).collect()));
    let rows: Vec<usize> = (0..obs.len()).filter(|&i| !obs[i].holdout && !obs[i].unmatched()).collect();
    let sig = model.region_signatures(readout, obs, &rows, &base.theta)?;
    let n = rows.len();
    // Whitened Jacobian in prior-sd units: the base parameters' prior is then the identity.
    let jz = DMatrix::from_fn(n, sig.jacobian.ncols(), |i, c| sig.jacobian[(i, c)] * sig.parameters[c].sd / obs[rows[i]].sd);
    let r = DVector::from_iterator(n, rows.iter().map(|&i| (obs[i].value - pred[i]) / obs[i].sd));
    let fit1 = single_amplitude_fit(&jz, &r);
    let regions = REGIONS
        .iter()
        .enumerate()
        .map(|(k, &(name, a, b))| {
            let (ks, kx) = fit1(sig.stiffness[k].clone());
            let (ms, mx) = fit1(sig.mass[k].clone());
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
