//! Human-readable output of a diagnosis: a text summary and a Markdown report with SVG plots
//! (residuals by group, evidence bars, region map, before/after).

use std::fmt::Write;
use std::path::Path;

use super::{Diagnosis, Quantity};
use crate::report::bars_svg;

/// Residual lists longer than this (the leg's FRF points) are summarised by group.
const MAX_LISTED_RESIDUALS: usize = 40;

/// A short text summary (what the CLI prints without `--json`).
pub fn summary(d: &Diagnosis) -> String {
    let mut s = String::new();
    let _ = writeln!(s, "held out ({}): {}", d.holdout.chosen_by, d.holdout.observations.join(", "));
    if !d.holdout.unpaired_peaks_hz.is_empty() {
        let f: Vec<String> = d.holdout.unpaired_peaks_hz.iter().map(|f| format!("{f:.1}")).collect();
        let _ = writeln!(s, "FRF peaks the base model has no mode for (not fitted): {} Hz", f.join(", "));
    }
    let _ = writeln!(s, "\nwhere: residuals of the calibrated base model (z = (measured - model)/sd)");
    let many = d.where_.residuals.len() > MAX_LISTED_RESIDUALS;
    if many {
        let _ = writeln!(s, "  ({} observations; by group:)", d.where_.residuals.len());
    }
    for r in d.where_.residuals.iter().filter(|_| !many) {
        let (name, m, p) = match r.quantity {
            Quantity::Frequency => (r.label.clone(), format!("{:>8.1} Hz", r.measured), format!("{:>8.1}", r.model)),
            Quantity::Damping => (format!("{} zeta", r.label), format!("{:>11.4}", r.measured), format!("{:>8.4}", r.model)),
            Quantity::LogMagnitude => (format!("{} ln|A|", r.label), format!("{:>11.3}", r.measured), format!("{:>8.3}", r.model)),
            Quantity::Phase => (format!("{} arg A", r.label), format!("{:>11.3}", r.measured), format!("{:>8.3}", r.model)),
            Quantity::Strain => (
                format!("{} at {:.3} s", r.label, r.t_s.unwrap_or(f64::NAN)),
                format!("{:>8.0} ue", r.measured),
                format!("{:>8.0}", r.model),
            ),
        };
        let _ = writeln!(s, "  {:<13} {m}  model {p}  z {:>+7.2}{}", name, r.z, if r.holdout { "  (held out)" } else { "" });
    }
    for g in &d.where_.groups {
        let _ = writeln!(s, "  {:<24} n {:>2}  chi2 {:>8.2}  p {:.2e}", g.group, g.n, g.chi2, g.p_value);
    }
    let _ = writeln!(s, "  region map (single-region change that best explains the fitted residual):");
    for r in &d.where_.regions {
        let _ = writeln!(
            s,
            "  {:<20} stiffness {:>+7.1} % (explains chi2 {:>6.2})  mass {:>+7.1} % (explains {:>6.2})",
            r.region, r.stiffness_change_pct, r.stiffness_chi2_explained, r.mass_change_pct, r.mass_chi2_explained
        );
    }
    let _ = writeln!(s, "\nwhich: ranking by log evidence");
    for r in &d.which.ranking {
        let pars: Vec<String> = r
            .parameters
            .iter()
            .skip_while(|p| ["E1", "E2", "rho1", "rho2", "rho3", "bone_modulus_factor", "bone_mass_factor"].contains(&p.name.as_str()))
            .map(|p| format!("{} = {:.4} ± {:.4}", p.name, p.value, p.sd))
            .collect();
        let _ = writeln!(
            s,
            "  {:<28} ln Z {:>9.2}  P {:.3}  chi2/n fit {:>7.2} held {:>7}  {}{}",
            r.effect,
            r.log_evidence,
            r.probability,
            r.chi2_per_obs_fitted,
            r.chi2_per_obs_heldout.map_or("-".into(), |c| format!("{c:.2}")),
            pars.join(", "),
            r.failure.as_ref().map_or(String::new(), |f| format!(" FAILED: {f}"))
        );
    }
    let _ = writeln!(s, "  ambiguity set (P = {:.3}): {}", d.which.ambiguity_probability, d.which.ambiguity_set.join(", "));
    let _ = writeln!(s, "  verdict: {}", d.which.verdict);
    let h = &d.how_far;
    let _ = writeln!(s, "\nhow far ({} added):", h.effect);
    let _ = writeln!(
        s,
        "  fitted:   chi2/n {:.2} -> {:.2}, RMS {:.2} % -> {:.2} %, closed {:.0} %",
        h.fitted.chi2_per_obs_before,
        h.fitted.chi2_per_obs_after,
        h.fitted.rms_relative_error_pct_before,
        h.fitted.rms_relative_error_pct_after,
        100.0 * h.fitted.fraction_closed
    );
    if let Some(g) = &h.heldout {
        let _ = writeln!(
            s,
            "  held out: chi2/n {:.2} -> {:.2}, RMS {:.2} % -> {:.2} %, closed {:.0} %",
            g.chi2_per_obs_before,
            g.chi2_per_obs_after,
            g.rms_relative_error_pct_before,
            g.rms_relative_error_pct_after,
            100.0 * g.fraction_closed
        );
    }
    s
}

/// Writes `report.md` and its SVG plots into `dir` (created if needed).
pub fn write(dir: &Path, subject: &str, d: &Diagnosis) -> Result<(), String> {
    std::fs::create_dir_all(dir).map_err(|e| e.to_string())?;
    let res = &d.where_.residuals;
    if res.len() <= MAX_LISTED_RESIDUALS {
        bars_svg(
            &dir.join("residuals.svg"),
            "Base model residuals (held-out marked *)",
            "z = (measured - model) / sd",
            &res.iter()
                .map(|r| {
                    format!("{}{}{}", r.label, if r.quantity == Quantity::Damping { " zeta" } else { "" }, if r.holdout { "*" } else { "" })
                })
                .collect::<Vec<_>>(),
            &[("z".into(), res.iter().map(|r| r.z).collect())],
        )?;
    } else {
        // FRF points (the leg) or strain samples: too many to label, so by group
        let g = &d.where_.groups;
        bars_svg(
            &dir.join("residuals.svg"),
            "Base model residuals by group",
            "chi2 / n and mean z",
            &g.iter().map(|g| g.group.clone()).collect::<Vec<_>>(),
            &[
                ("chi2 / n".into(), g.iter().map(|g| g.chi2 / g.n as f64).collect()),
                ("mean z".into(), g.iter().map(|g| g.mean_z).collect()),
            ],
        )?;
    }
    let rk = &d.which.ranking;
    let best = rk.first().map_or(0.0, |r| r.log_evidence);
    bars_svg(
        &dir.join("evidence.svg"),
        "Log evidence relative to the best candidate",
        "ln Z - ln Z_best",
        &rk.iter().map(|r| r.effect.clone()).collect::<Vec<_>>(),
        &[("ln Z - ln Z_best".into(), rk.iter().map(|r| (r.log_evidence - best).max(-50.0)).collect())],
    )?;
    let reg = &d.where_.regions;
    bars_svg(
        &dir.join("regions.svg"),
        "Chi2 explained by a change in one region (distal to proximal)",
        "chi2 explained",
        &reg.iter().map(|r| r.region.to_string()).collect::<Vec<_>>(),
        &[
            ("stiffness".into(), reg.iter().map(|r| r.stiffness_chi2_explained).collect()),
            ("mass".into(), reg.iter().map(|r| r.mass_chi2_explained).collect()),
        ],
    )?;
    let h = &d.how_far;
    let mut cats = vec!["fitted".to_string()];
    let mut before = vec![h.fitted.chi2_per_obs_before];
    let mut after = vec![h.fitted.chi2_per_obs_after];
    if let Some(g) = &h.heldout {
        cats.push("held out".into());
        before.push(g.chi2_per_obs_before);
        after.push(g.chi2_per_obs_after);
    }
    bars_svg(
        &dir.join("before_after.svg"),
        &format!("Gap before and after adding {}", h.effect),
        "chi2 per observation",
        &cats,
        &[("base model".into(), before), (format!("+ {}", h.effect), after)],
    )?;
    // strain series over time: measured, base model, base + the effect of the how-far section
    let after = rk.iter().find(|r| r.effect == h.effect).map(|r| &r.predicted);
    let mut series: Vec<&str> = Vec::new();
    for r in res.iter().filter(|r| r.quantity == Quantity::Strain) {
        if !series.contains(&r.label.as_str()) {
            series.push(&r.label);
        }
    }
    let mut strain_plots = String::new();
    for label in series {
        let mut idx: Vec<usize> = (0..res.len()).filter(|&i| res[i].quantity == Quantity::Strain && res[i].label == label).collect();
        idx.sort_by(|&a, &b| res[a].t_s.unwrap_or(0.0).total_cmp(&res[b].t_s.unwrap_or(0.0)));
        let file = format!("strains_{}.svg", label.replace(' ', "_"));
        let t: Vec<f64> = idx.iter().map(|&i| res[i].t_s.unwrap_or(f64::NAN)).collect();
        let mut lines = vec![
            ("measured".to_string(), idx.iter().map(|&i| res[i].measured).collect::<Vec<f64>>()),
            ("base model".to_string(), idx.iter().map(|&i| res[i].model).collect()),
        ];
        if let Some(a) = after.filter(|a| a.len() == res.len()) {
            lines.push((format!("+ {}", h.effect), idx.iter().map(|&i| a[i]).collect()));
        }
        crate::report::strains_svg(&dir.join(&file), label, &t, &lines)?;
        strain_plots.push_str(&format!("![{label}]({file})\n\n"));
    }
    let md = format!(
        "# Gap diagnosis: {subject}\n\nData: {} ({} model). Verdict: **{}**.\n\n```\n{}```\n\n\
         ![residuals](residuals.svg)\n\n![evidence](evidence.svg)\n\n![regions](regions.svg)\n\n![before/after](before_after.svg)\n\n{strain_plots}",
        d.data,
        d.model,
        d.which.verdict,
        summary(d)
    );
    std::fs::write(dir.join("report.md"), md).map_err(|e| e.to_string())
}
