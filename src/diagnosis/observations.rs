//! The tibia's observations: measured frequencies, FRF peaks and strain samples, each paired
//! with a model mode label (or a gauge), and the split into fitted and held-out ones.
//!
//! FRFs are reduced to their peaks' frequencies and damping ratios ([`frf_modal::extract`]); a
//! peak or unlabelled frequency is paired with the base model's nearest mode once a global
//! frequency scale (what recalibrating E and ρ would do) is divided out, and each candidate
//! re-pairs such observations with its own modes ([`repair`]).

use super::effects::Effect;
use super::tibia_candidate::tibia_candidate;
use super::tibia_model::{observe, Problem, SUPPORT_PREFIX};
use super::{frf_modal, strain, unmatched_label, DiagnosisError, Holdout, Observation, Quantity, AUTO_HOLDOUT_FRACTION};
use crate::estimation::Measurements;

/// Largest |ln(f_peak / (scale·f_model))| at which an FRF peak is paired with a model mode (6 %).
pub const PAIRING_TOLERANCE: f64 = 0.06;
/// Log-frequency distance within which an extra FRF peak pairs with a candidate's support or
/// fibula mode (`S-k`): wide, since such a mode moves as the square root of an uncertain
/// stiffness and the refit that follows the pairing pulls it onto the peak.
pub const EXTRA_PAIRING_TOLERANCE: f64 = 0.4;
/// How far up the spectrum modes are labelled when the highest observed mode is at `top_hz`:
/// far enough that an effect moving it up by tens of percent keeps its label.
pub(super) fn labelling_limit_hz(top_hz: f64) -> f64 {
    1.6 * top_hz + 500.0
}

/// Pairs the measurements with the base model's mode labels and splits off the held-out ones.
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

/// Re-pairs the paired observations with the modes of `effect`'s model at `theta`: greedy
/// nearest-first assignment in log frequency within [`PAIRING_TOLERANCE`] (an extra peak may
/// also take a support or fibula mode `S-k` within [`EXTRA_PAIRING_TOLERANCE`]), labels given
/// by the data left alone. None when no label changes.
pub(super) fn repair(
    problem: &Problem,
    effect: Option<&'static Effect>,
    obs: &[Observation],
    width: f64,
    theta: &[f64],
) -> Option<Vec<Observation>> {
    let cf = tibia_candidate(problem, effect, obs, Vec::new(), width);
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
