//! Strain time series: what the tibia's gauges read under the joint loads that were measured
//! with them.
//!
//! - **Quasi-static.** Gait loads change over tens of milliseconds and the free tibia's first
//!   elastic mode is near 400 Hz, so the dynamic part of the response is of order
//!   `(f/f₁)²`: 1 % for load content at 40 Hz. Each sample is the static response to the
//!   loads at that instant.
//! - **Free body, inertia relief.** The tibia is not held. Joint reactions from OpenSim omit
//!   the muscle forces on the tibia, so they are not in balance, and their resultant
//!   accelerates the body. The body's own d'Alembert forces then carry it, as in the FMU
//!   ([`crate::runtime`]). So the mass effects change the strains too. The support
//!   springs of the free-free tests carry nothing here: the measured joint loads already are
//!   everything the knee and ankle transmit.
//! - **Bone at the stride frequency.** With the constant-Q dispersion effect, E is quoted at
//!   1 kHz and read at [`GAIT_HZ`]: `E(f) = E (f / 1 kHz)^(2η/π)`.
//!
//! Strain is linear in the loads, so a knob set gives each gauge one influence row per strain
//! component (12 load components), and a whole series costs one solve with 12 right-hand sides.

use nalgebra::DMatrix;

use crate::reduction::input_names;
use crate::rosette::Rosette;
use crate::runtime::{LoadFrame, LoadTable};
use crate::subject::{GaugeKind, Subject};

use super::effects::Knobs;
use super::tibia_model::{region_matrices, System, TibiaModel, TibiaModelError, DISPERSION_REFERENCE_HZ};
use super::REGIONS;
use super::{DiagnosisError, Observation, Quantity};
use crate::estimation::{MeasurementError, Measurements, StrainComponent};

/// The frequency bone is read at under gait loads: about one stride per second.
pub const GAIT_HZ: f64 = 1.0;
/// Knee force above which a sample is in stance, as a fraction of the table's largest.
pub const STANCE_FRACTION: f64 = 0.25;
/// Shortest swing [s]: walking swings last about 0.4 s.
pub const MIN_SWING_S: f64 = 0.1;

/// Load-table name of the bundled OpenSim walk (`examples/data/gait2392_walk_tibia_r_joint_loads.csv`,
/// `frame: opensim-tibia`), usable as a strain series' `loads` without a file.
pub const GAIT2392: &str = "gait2392";
const GAIT2392_CSV: &str = include_str!("../../examples/data/gait2392_walk_tibia_r_joint_loads.csv");

/// The gait phases of [`gait_phases`], in order.
pub const PHASES: [&str; 4] = ["stance, early", "stance, mid", "stance, late", "swing"];

/// One sample of a strain series.
#[derive(Clone, Debug)]
pub struct StrainSample {
    /// Index into the subject's gauges.
    pub gauge: usize,
    pub component: StrainComponent,
    pub t_s: f64,
    /// Knee then ankle force and moment at that instant [N, N·m], body frame.
    pub loads: [f64; 12],
    /// Gait phase, from the knee force of the load table ([`gait_phases`]).
    pub phase: &'static str,
}

/// Per gauge: strain per unit load component (axial and hoop-direction shear), and ν.
#[derive(Clone, Debug)]
pub struct GaugeInfluence {
    pub axial: [f64; 12],
    pub shear: [f64; 12],
    pub poisson: f64,
}

/// What a sample reads [microstrain] under the influence rows of every gauge.
pub fn predict(infl: &[GaugeInfluence], s: &StrainSample) -> f64 {
    let g = &infl[s.gauge];
    let dot = |r: &[f64; 12]| r.iter().zip(&s.loads).map(|(a, b)| a * b).sum::<f64>();
    let (axial, shear) = (dot(&g.axial), dot(&g.shear));
    let r = Rosette::at_free_surface(axial, shear, g.poisson);
    1e6 * match s.component {
        StrainComponent::Axial => r.axial,
        StrainComponent::Hoop => r.hoop,
        StrainComponent::Shear => r.shear,
        StrainComponent::PrincipalMax => r.principal_max,
        StrainComponent::PrincipalMin => r.principal_min,
        StrainComponent::ShearMax => r.shear_max,
    }
}

/// The gauges' influence rows for material values `b` and knobs `kn`.
pub fn influence(model: &TibiaModel, b: [f64; 5], kn: &Knobs) -> Result<Vec<GaugeInfluence>, TibiaModelError> {
    let (sys, kn) = strain_system(model, b, kn)?;
    influence_of(model, &sys, &kn)
}

/// The assembly strains are solved on: no supports, bone at the stride frequency.
fn strain_system(model: &TibiaModel, b: [f64; 5], kn: &Knobs) -> Result<(System, Knobs), TibiaModelError> {
    // a ligament of no stiffness holds no fibula: leave it out rather than solve for its float
    let ligament = kn.ligament.filter(|&k| k > 0.0);
    let kn = Knobs { knee_support: 0.0, ankle_support: 0.0, ligament, ..*kn };
    let soften = (GAIT_HZ / DISPERSION_REFERENCE_HZ).powf(2.0 * kn.bone_loss_factor / std::f64::consts::PI);
    let mut bs = b;
    bs[0] *= soften;
    bs[1] *= soften;
    Ok((model.assemble(bs, &kn)?, kn))
}

/// `[sample][region]`.
pub type PerRegion = Vec<Vec<f64>>;

/// Per sample and region (distal to proximal): `∂ε/∂ln k_r` and `∂ε/∂ln m_r` [microstrain],
/// region r's bone stiffness or tibia mass scaled ([`region_matrices`]), by central
/// differences of the solve (step 1e-3; the strains are smooth in both).
pub fn region_sensitivities(
    model: &TibiaModel,
    b: [f64; 5],
    kn: &Knobs,
    samples: &[&StrainSample],
) -> Result<(PerRegion, PerRegion), TibiaModelError> {
    let (sys, kn) = strain_system(model, b, kn)?;
    let h = 1e-3;
    let mut ks = vec![vec![0.0; REGIONS.len()]; samples.len()];
    let mut ms = ks.clone();
    for r in 0..REGIONS.len() {
        let (dk, dm) = region_matrices(&sys, r);
        for (stiffness, out) in [(true, &mut ks), (false, &mut ms)] {
            let at = |sign: f64| {
                let mut s = sys.clone();
                if stiffness {
                    s.k += &dk * (sign * h);
                } else {
                    s.m += &dm * (sign * h);
                }
                influence_of(model, &s, &kn)
            };
            let (up, dn) = (at(1.0)?, at(-1.0)?);
            for (i, smp) in samples.iter().enumerate() {
                out[i][r] = (predict(&up, smp) - predict(&dn, smp)) / (2.0 * h);
            }
        }
    }
    Ok((ks, ms))
}

/// The gauges' influence rows on an assembled strain system.
fn influence_of(model: &TibiaModel, sys: &System, kn: &Knobs) -> Result<Vec<GaugeInfluence>, TibiaModelError> {
    let sites = model.gauges.as_ref().map_err(|e| TibiaModelError::Invalid(format!("gauges: {e}")))?;
    let n = sys.k.nrows();
    // Loads of unit components at the joint centres, moved to their beam nodes.
    let attach = crate::reduction::attach(&sys.tibia, &model.ports).map_err(|e| TibiaModelError::Invalid(e.to_string()))?;
    let mut f = DMatrix::zeros(n, 6 * model.ports.len());
    for (p, a) in attach.attachments.iter().enumerate() {
        let d = 6 * a.node;
        let o = a.offset;
        for k in 0..3 {
            let mut e = [0.0; 3];
            e[k] = 1.0;
            // moment about the node of a unit force at the port: (x_p − x_n) × e = −o × e
            let m = [-(o[1] * e[2] - o[2] * e[1]), -(o[2] * e[0] - o[0] * e[2]), -(o[0] * e[1] - o[1] * e[0])];
            f[(d + k, 6 * p + k)] = 1.0;
            for j in 0..3 {
                f[(d + 3 + j, 6 * p + k)] = m[j];
            }
            f[(d + 3 + k, 6 * p + 3 + k)] = 1.0;
        }
    }
    // Inertia relief: with Z the zero-energy motions M-orthonormalised, the loads less their
    // d'Alembert part, f − M Z Zᵀ f, are in balance, and (K + α M Z Zᵀ M) u = that gives the
    // deflection M-orthogonal to Z for any α > 0; α brings the added term to K's scale.
    let z = model.zero_energy_modes(sys, kn);
    let mz = &sys.m * &z;
    let gram = z.transpose() * &mz;
    let l = gram.cholesky().ok_or_else(|| TibiaModelError::Invalid("the body has no mass to relieve its loads".into()))?;
    let linv = l.l().try_inverse().ok_or_else(|| TibiaModelError::Invalid("singular rigid-body mass".into()))?;
    let mzn = mz * linv.transpose();
    let zn = z * linv.transpose();
    let mzzm = &mzn * mzn.transpose();
    let alpha = sys.k.diagonal().max() / mzzm.diagonal().max();
    let kreg = &sys.k + mzzm * alpha;
    let fe = &f - &mzn * (zn.transpose() * &f);
    let chol = kreg.cholesky().ok_or_else(|| TibiaModelError::Invalid("the free tibia's stiffness is not positive definite".into()))?;
    let u = chol.solve(&fe);
    let nt = sys.tibia.ndof();
    let ut = u.rows(0, nt);
    sites
        .iter()
        .map(|site| {
            let rows = site.rows(&sys.tibia).map_err(|e| TibiaModelError::Invalid(e.to_string()))?;
            let (a, s) = (&rows.axial * ut, &rows.shear * ut);
            Ok(GaugeInfluence { axial: std::array::from_fn(|k| a[k]), shear: std::array::from_fn(|k| s[k]), poisson: rows.poisson })
        })
        .collect()
}

/// Gait phase of each row of a load table: `swing` while the knee force is below
/// [`STANCE_FRACTION`] of its largest for at least [`MIN_SWING_S`] (shorter dips, as the force
/// crosses the threshold at heel strike, stay in stance); each stance interval split in thirds
/// (`stance, early`, `stance, mid`, `stance, late`).
pub fn gait_phases(table: &LoadTable) -> Vec<&'static str> {
    let knee: Vec<f64> = table.values.iter().map(|v| (v[0] * v[0] + v[1] * v[1] + v[2] * v[2]).sqrt()).collect();
    let top = knee.iter().copied().fold(0.0, f64::max);
    let mut stance: Vec<bool> = knee.iter().map(|&f| f >= STANCE_FRACTION * top).collect();
    // close dips shorter than MIN_SWING_S between two stance rows
    let mut i = 0;
    while i < stance.len() {
        if stance[i] {
            i += 1;
            continue;
        }
        let j = (i..stance.len()).find(|&j| stance[j]).unwrap_or(stance.len());
        let inner = i > 0 && j < stance.len();
        if inner && table.time[j] - table.time[i - 1] < MIN_SWING_S {
            stance[i..j].iter_mut().for_each(|s| *s = true);
        }
        i = j;
    }
    let mut out = vec!["swing"; knee.len()];
    let mut i = 0;
    while i < stance.len() {
        if !stance[i] {
            i += 1;
            continue;
        }
        let j = (i..stance.len()).find(|&j| !stance[j]).unwrap_or(stance.len());
        let (t0, t1) = (table.time[i], table.time[j - 1]);
        for (o, &t) in out[i..j].iter_mut().zip(&table.time[i..j]) {
            let x = if t1 > t0 { (t - t0) / (t1 - t0) } else { 0.5 };
            *o = if x < 1.0 / 3.0 {
                "stance, early"
            } else if x < 2.0 / 3.0 {
                "stance, mid"
            } else {
                "stance, late"
            };
        }
        i = j;
    }
    out
}

/// The labels (`gauge component`) of the strain series among `obs`, each once, in order.
pub fn series_labels(obs: &[Observation]) -> Vec<String> {
    let mut out: Vec<String> = Vec::new();
    for o in obs.iter().filter(|o| o.strain.is_some()) {
        if !out.contains(&o.label) {
            out.push(o.label.clone());
        }
    }
    out
}

/// The strain series of a measurement file as observations, one per sample, labelled
/// `gauge component`.
pub fn observations(subject: &Subject, data: &Measurements) -> Result<Vec<Observation>, DiagnosisError> {
    let mut obs = Vec::new();
    let field = |i: usize, k: &str, reason: String| MeasurementError::Field { field: format!("strains[{i}].{k}"), reason };
    let inputs = input_names(&crate::subject::joint_ports(subject));
    for (i, s) in data.strains.iter().enumerate() {
        let gauge = subject.gauges.iter().position(|g| g.name == s.gauge).ok_or_else(|| {
            let known: Vec<&str> = subject.gauges.iter().map(|g| g.name.as_str()).collect();
            field(i, "gauge", format!("the subject has no gauge \"{}\" (it has: {})", s.gauge, known.join(", ")))
        })?;
        if subject.gauges[gauge].kind == GaugeKind::Axial && s.component != StrainComponent::Axial {
            return Err(field(i, "component", format!("\"{}\" is an axial gauge: it reads axial strain only", s.gauge)).into());
        }
        let table = if s.loads == GAIT2392 {
            LoadTable::parse(GAIT2392_CSV, LoadFrame::OpensimTibia, &inputs).map_err(|e| field(i, "loads", e.to_string()))?
        } else {
            let path = data.loads_path(s);
            LoadTable::from_file(&path, s.frame, &inputs).map_err(|e| field(i, "loads", format!("{}: {e}", path.display())))?
        };
        let (t0, t1) = (table.time[0], table.time[table.time.len() - 1]);
        if let Some(t) = s.t_s.iter().find(|&&t| t < t0 || t > t1) {
            return Err(field(i, "t_s", format!("time {t} s is outside the load table's {t0}-{t1} s")).into());
        }
        let phases = gait_phases(&table);
        for (&t, &v) in s.t_s.iter().zip(&s.microstrain) {
            let mut loads = [0.0; 12];
            table.at(t, &mut loads);
            let row = table.time.partition_point(|&x| x < t).min(table.time.len() - 1);
            let row = if row > 0 && t - table.time[row - 1] < table.time[row] - t { row - 1 } else { row };
            obs.push(Observation {
                label: format!("{} {}", s.gauge, s.component.name()),
                quantity: Quantity::Strain,
                value: v,
                sd: s.sd_microstrain,
                mode_hz: 0.0,
                holdout: s.holdout.unwrap_or(false),
                model_sd: 0.0,
                paired: false,
                extra_band_hz: None,
                strain: Some(StrainSample { gauge, component: s.component, t_s: t, loads, phase: phases[row] }),
            });
        }
    }
    Ok(obs)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::diagnosis::tibia_model::tests::default_model;

    #[test]
    fn zero_energy_modes_strain_nothing() {
        // K Z = 0 for every assembly the strains use (fibula and sensor included): otherwise
        // the inertia relief would react unbalanced loads through a spurious stiffness.
        // Tolerance 1e-9 of ‖K‖‖Z‖: round-off of the assembly.
        let (_, model) = default_model();
        let b = [17e9, 1e9, 1900.0, 400.0, 1000.0];
        let kn = Knobs { ligament: Some(3e5), sensor: Some((0.005, 7.0)), ..Default::default() };
        let sys = model.assemble(b, &kn).unwrap();
        let z = model.zero_energy_modes(&sys, &kn);
        assert_eq!(z.ncols(), 8);
        let kz = &sys.k * &z;
        assert!(kz.norm() <= 1e-9 * sys.k.norm() * z.norm(), "{}", kz.norm() / (sys.k.norm() * z.norm()));
    }

    #[test]
    fn balanced_axial_load_gives_f_over_ea() {
        // Equal and opposite axial forces (no imbalance, so no inertia relief): pure
        // compression, and every gauge at the station reads the mean over its two adjacent
        // elements of −F/EA, each element's EA = Σ E_q A_q with A_q the mean of its bounding
        // stations (half where a material tapers out). Tolerance 1e-9: the axial element is
        // exact for end loads.
        let (s, model) = default_model();
        let b = [17e9, 1e9, 1900.0, 400.0, 1000.0];
        let infl = influence(&model, b, &Knobs::default()).unwrap();
        let st = s.gauges[0].station;
        let area = |i: usize, q: usize| model.sections[i].materials[q].map_or(0.0, |x| x.area);
        let ea = |i: usize, j: usize| -> f64 { (0..2).map(|q| b[q] * 0.5 * (area(i, q) + area(j, q))).sum() };
        let f = 1000.0;
        let expect = -1e6 * f * 0.5 * (1.0 / ea(st - 1, st) + 1.0 / ea(st, st + 1));
        let mut loads = [0.0; 12];
        loads[1] = -f; // the knee pushes down on the tibia
        loads[7] = f; // the ankle pushes up
        for gauge in 0..s.gauges.len() {
            let sample = StrainSample { gauge, component: StrainComponent::Axial, t_s: 0.0, loads, phase: "swing" };
            let eps = predict(&infl, &sample);
            assert!((eps - expect).abs() <= 1e-9 * expect.abs(), "{}: {eps} vs {expect}", s.gauges[gauge].name);
        }
    }
}
