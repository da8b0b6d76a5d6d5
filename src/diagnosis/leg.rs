//! Diagnosis of the viscoelastic leg (`tibiafmu diagnose --model leg`): seed 001's leg (both
//! bones, flesh, interosseous ligament, end springs) against measured FRFs.
//!
//! The leg's flesh is viscoelastic, so it has no real modes to pair peaks with; its FRFs are
//! compared point by point instead. Each kept frequency gives ln|A| and arg A, with sd
//! `sd_rel/γ²` as the tibia's FRFs. The model's dynamic stiffness is a sum of geometric arrays
//! times scalar coefficients, `D(s) = Σ_g c_g(s, θ) K_g` ([`crate::leg`]), so one banded
//! factorisation per frequency gives the FRF `H = −ω² cᵀx` (x = D⁻¹b) and, with the adjoint
//! `y = D⁻¹c` (D is complex symmetric), every parameter's derivative exactly:
//! `∂(cᵀx)/∂θ = −Σ_g (∂c_g/∂θ) yᵀK_g x`, where only the scalar coefficients are differenced.
//!
//! Candidates, evidence, ranking, verdict and the gap are those of the tibia diagnosis
//! ([`super::judge`], [`super::how_far`]); the effects are the library's entries that have a
//! leg form ([`super::effects::OnTheLeg`]).

use nalgebra::{Complex, DMatrix, DVector};
use rayon::prelude::*;

use super::effects::{Effect, EffectParameter, LegForm, LegKnobs, OnTheLeg, REGION_COUNT};
use super::{
    group, how_far, judge, residual_entries, single_amplitude_fit, CandidateResult, DiagnoseOptions, Diagnosis, DiagnosisError, Holdout,
    Observation, PriorWidthCheck, Quantity, RegionEntry, Where, Which, AUTO_HOLDOUT_FRACTION, REGIONS,
};
use crate::estimation::Measurements;
use crate::estimation::{fit, Fit, FitOptions, Forward, Parameter};
use crate::leg::mounted;
use crate::leg::LegTest;
use crate::leg::MeshDensity;
use crate::linalg::SymBand;
use crate::subject::Subject;
use crate::viscoelastic::SensorMount;
use crate::viscoelastic::{EndConditions, LegRun};

type C = Complex<f64>;

/// At most this many points of each FRF are fitted, log-spaced (each costs one banded
/// factorisation per model evaluation).
pub const POINTS_PER_FRF: usize = 80;

/// The leg's base parameters, free in every candidate (its analogue of the tibia's materials):
/// factors on the bone law's modulus (seed 001 quotes one E for every specimen) and on the bones'
/// mass (marrow and cancellous content).
pub const BASE: [EffectParameter; 2] = [
    EffectParameter {
        name: "bone_modulus_factor",
        unit: "-",
        off: 1.0,
        prior_mean: 1.0,
        prior_sd: 0.1,
        lo: 0.3,
        hi: 3.0,
        truth: [0.0, 0.0],
        signed: false,
    },
    EffectParameter {
        name: "bone_mass_factor",
        unit: "-",
        off: 1.0,
        prior_mean: 1.0,
        prior_sd: 0.05,
        lo: 0.5,
        hi: 2.0,
        truth: [0.0, 0.0],
        signed: false,
    },
];

/// Frequency bands of the leg's where-report [Hz].
pub const LEG_BANDS: [(f64, f64); 4] = [(0.0, 250.0), (250.0, 500.0), (500.0, 1000.0), (1000.0, f64::INFINITY)];

/// The constant-Q factor on bone's modulus for an added loss factor η: `(ω/ω₀)^(2γ) e^(iπγ)`,
/// γ = atan(η)/π, ω₀ at 1 kHz (causal: the loss tangent is η at every frequency, Kjartansson).
pub fn constant_q(eta: f64, w: f64) -> C {
    let g = eta.atan() / std::f64::consts::PI;
    let w0 = 2.0 * std::f64::consts::PI * 1000.0;
    C::from_polar((w / w0).powf(2.0 * g), std::f64::consts::PI * g)
}

// Array order of the coefficient vector.
const BONE_MASS: usize = 0;
const FLESH_MASS: usize = 1;
const END_MASS: usize = 2;
const BONE: usize = 3;
const SOFT_DEV: usize = 4;
const SOFT_HYD: usize = 5;
const LIG_DEV: usize = 6;
const LIG_HYD: usize = 7;
const KNEE: usize = 8;
const ANKLE: usize = 9;
const ROT: usize = 10;
const REGION_STIFFNESS: usize = 11;
const REGION_MASS: usize = REGION_STIFFNESS + REGION_COUNT;
const ARRAYS: usize = REGION_MASS + REGION_COUNT;

/// The scalar coefficient of each array at `s` for the seed run's laws and ends and the knobs.
pub fn coefficients(run: &LegRun, kn: &LegKnobs, s: C) -> [C; ARRAYS] {
    let zero = C::new(0.0, 0.0);
    let s2 = s * s;
    let bone = run.bone.beam_modulus(s) * kn.bone_modulus * constant_q(kn.bone_loss_factor, s.im);
    let mut c = [zero; ARRAYS];
    c[BONE_MASS] = s2 * kn.bone_mass;
    c[FLESH_MASS] = s2 * kn.flesh_mass;
    c[END_MASS] = s2 * kn.end_mass;
    c[BONE] = bone;
    if let Some(mut f) = run.flesh {
        f.b3 = 1.0 / (1.0 / f.b3 + 1e-3 * kn.flesh_relaxation_ms);
        c[SOFT_DEV] = f.deviatoric(s);
        c[SOFT_HYD] = C::new(f.hydrostatic(), 0.0);
    }
    if let Some(l) = run.ligament {
        let k = 10f64.powf(kn.ligament_log10);
        c[LIG_DEV] = l.deviatoric(s) * k;
        c[LIG_HYD] = C::new(l.hydrostatic() * k, 0.0);
    }
    if let EndConditions::Elastic(e) = run.ends {
        let t = e.translational + s * e.translational_damping;
        c[KNEE] = t * 10f64.powf(kn.knee_support_log10);
        c[ANKLE] = t * 10f64.powf(kn.ankle_support_log10);
        c[ROT] = e.rotational + s * e.rotational_damping;
    }
    for r in 0..REGION_COUNT {
        c[REGION_STIFFNESS + r] = bone * kn.region_stiffness[r];
        c[REGION_MASS + r] = s2 * kn.bone_mass * kn.region_mass[r];
    }
    c
}

/// One measured FRF's excitation and sensor on the leg model.
#[derive(Clone)]
struct Channel {
    name: String,
    drive: Vec<C>,
    sensor: Vec<C>,
}

/// What is being diagnosed: the subject's leg at the seed run's laws and end conditions.
pub struct LegProblem {
    pub test: LegTest,
    pub run: LegRun,
    /// The geometric arrays in coefficient order ([`coefficients`]).
    arrays: Vec<SymBand<f64>>,
}

impl LegProblem {
    /// The leg of `subject` on `run`'s laws and ends, meshed at `density`.
    pub fn new(subject: &Subject, run: LegRun, density: MeshDensity) -> Result<LegProblem, DiagnosisError> {
        let err = |e: crate::leg::LegError| DiagnosisError::Data(format!("leg model: {e}"));
        let test = LegTest::for_run(subject, density, &run).map_err(err)?;
        let m = &test.model;
        let ns = m.mesh.y.len();
        let (_, bone_mass) = m.bone_arrays(0..ns - 1);
        let mut flesh_mass = m.arrays.mass.clone();
        flesh_mass.data.iter_mut().zip(&bone_mass.data).for_each(|(f, b)| *f -= b);
        let mut end = m.end_translations(0, true);
        end.data.iter_mut().zip(&m.end_translations(ns - 1, true).data).for_each(|(a, b)| *a = 0.5 * (*a + b));
        let mut arrays = vec![
            bone_mass,
            flesh_mass,
            end,
            m.arrays.bone.clone(),
            m.arrays.soft_dev.clone(),
            m.arrays.soft_hyd.clone(),
            m.arrays.ligament_dev.clone(),
            m.arrays.ligament_hyd.clone(),
            m.end_translations(ns - 1, false),
            m.end_translations(0, false),
            m.arrays.support_rot.clone(),
        ];
        let regions = region_elements(&m.mesh.y);
        let parts: Vec<(SymBand<f64>, SymBand<f64>)> = regions.iter().map(|r| m.bone_arrays(r.clone())).collect();
        arrays.extend(parts.iter().map(|p| p.0.clone()));
        arrays.extend(parts.into_iter().map(|p| p.1));
        Ok(LegProblem { test, run, arrays })
    }

    fn channel(&self, subject: &Subject, excitation: &str, sensor: &str, field: &str) -> Result<Channel, DiagnosisError> {
        let bad = |what: String| DiagnosisError::Data(format!("{field}: {what}"));
        let (station, dir) = self.test.at_gauge(subject, excitation).map_err(|e| bad(format!("excitation: {e}")))?;
        let model = &self.test.model;
        let drive = model.tibia_point(station, dir);
        let sensor_vec = match sensor {
            "bone" => drive.clone(),
            "skin" => model.skin_point(station, dir).map(|(v, _)| v).ok_or_else(|| bad("no skin in the leg model".into()))?,
            gauge => {
                let (st, d) = self.test.at_gauge(subject, gauge).map_err(|_| {
                    bad(format!("sensor `{gauge}`: the leg reads `bone` or `skin` at the excitation, or a gauge name (bone, radial)"))
                })?;
                model.tibia_point(st, d)
            }
        };
        let c = |v: &DVector<f64>| v.iter().map(|&x| C::new(x, 0.0)).collect();
        Ok(Channel { name: format!("{excitation}->{sensor}"), drive: c(&drive), sensor: c(&sensor_vec) })
    }
}

/// Element ranges of the [`REGIONS`] along the leg mesh (by element mid-point).
fn region_elements(y: &[f64]) -> Vec<std::ops::Range<usize>> {
    let (y0, y1) = (y[0], y[y.len() - 1]);
    let mid = |j: usize| (0.5 * (y[j] + y[j + 1]) - y0) / (y1 - y0);
    REGIONS
        .iter()
        .map(|&(_, a, b)| {
            let js: Vec<usize> = (0..y.len() - 1).filter(|&j| mid(j) >= a && (mid(j) < b || b >= 1.0)).collect();
            js.first().copied().unwrap_or(0)..js.last().map_or(0, |j| j + 1)
        })
        .collect()
}

/// The FRF observations: each kept point's ln|A| (and arg A for complex data), with the
/// channel and frequency each was read at.
#[derive(Clone)]
pub struct LegData {
    pub obs: Vec<Observation>,
    /// Per observation: channel index and frequency [Hz].
    at: Vec<(usize, f64)>,
    channels: Vec<Channel>,
    /// Each channel's excitation and sensor names, as the file gives them.
    specs: Vec<(String, String)>,
    /// Distinct frequencies, ascending.
    freqs: Vec<f64>,
}

impl LegData {
    /// The same observations read on another model of the leg (another mesh).
    fn on(&self, problem: &LegProblem, subject: &Subject) -> Result<LegData, DiagnosisError> {
        let channels = self
            .specs
            .iter()
            .enumerate()
            .map(|(k, (e, s))| problem.channel(subject, e, s, &format!("frfs[{k}]")))
            .collect::<Result<_, _>>()?;
        Ok(LegData { obs: self.obs.clone(), at: self.at.clone(), channels, specs: self.specs.clone(), freqs: self.freqs.clone() })
    }
}

/// Reads the FRFs of `data` as leg observations and splits off the held-out ones.
pub fn observations(problem: &LegProblem, subject: &Subject, data: &Measurements) -> Result<(LegData, Holdout), DiagnosisError> {
    if !data.frequencies.is_empty() || !data.strains.is_empty() {
        return Err(DiagnosisError::Unsupported(
            "the leg model is diagnosed from FRFs only (its viscoelastic flesh has no real modes to pair frequencies with; strain series are not modelled)"
                .into(),
        ));
    }
    if data.frfs.is_empty() {
        return Err(DiagnosisError::Data("the measurement file holds no FRF".into()));
    }
    let mut obs = Vec::new();
    let mut at = Vec::new();
    let mut channels = Vec::new();
    let specs: Vec<(String, String)> = data.frfs.iter().map(|f| (f.excitation.clone(), f.sensor.clone())).collect();
    for (k, frf) in data.frfs.iter().enumerate() {
        let ch = problem.channel(subject, &frf.excitation, &frf.sensor, &format!("frfs[{k}]"))?;
        let idx = log_spaced(&frf.f_hz, POINTS_PER_FRF);
        for i in idx {
            let f = frf.f_hz[i];
            let gamma = frf.coherence.as_ref().map_or(1.0, |c| c[i]);
            let sd = frf.sd_rel / (gamma * gamma).max(1e-3);
            let o = |quantity, value| Observation {
                label: format!("{} {f:.1} Hz", ch.name),
                quantity,
                value,
                sd,
                mode_hz: f,
                holdout: frf.holdout.unwrap_or(false),
                model_sd: 0.0,
                paired: false,
                extra_band_hz: None,
                strain: None,
            };
            match (&frf.accelerance, &frf.magnitude) {
                (Some(a), _) => {
                    let z = C::new(a[i][0], a[i][1]);
                    obs.push(o(Quantity::LogMagnitude, z.norm().ln()));
                    at.push((channels.len(), f));
                    obs.push(o(Quantity::Phase, z.arg()));
                    at.push((channels.len(), f));
                }
                (None, Some(m)) => {
                    obs.push(o(Quantity::LogMagnitude, m[i].ln()));
                    at.push((channels.len(), f));
                }
                (None, None) => return Err(DiagnosisError::Data(format!("frfs[{k}]: needs `accelerance` or `magnitude`"))),
            }
        }
        channels.push(ch);
    }
    let flagged = data.frfs.iter().any(|f| f.holdout.is_some());
    let holdout = if flagged {
        let names = data.frfs.iter().zip(&channels).filter(|(f, _)| f.holdout == Some(true)).map(|(_, c)| c.name.clone()).collect();
        Holdout { chosen_by: "flags", observations: names, unpaired_peaks_hz: Vec::new() }
    } else {
        // the highest quarter of the band (in log frequency), every FRF
        let (lo, hi) = at.iter().fold((f64::INFINITY, 0f64), |(a, b), &(_, f)| (a.min(f), b.max(f)));
        let cut = lo * (hi / lo).powf(1.0 - AUTO_HOLDOUT_FRACTION);
        for (o, &(_, f)) in obs.iter_mut().zip(&at) {
            o.holdout = f >= cut;
        }
        Holdout { chosen_by: "auto", observations: vec![format!("every FRF point from {cut:.0} Hz")], unpaired_peaks_hz: Vec::new() }
    };
    let mut freqs: Vec<f64> = at.iter().map(|a| a.1).collect();
    freqs.sort_by(f64::total_cmp);
    freqs.dedup();
    Ok((LegData { obs, at, channels, specs, freqs }, holdout))
}

/// At most `n` indices of `f` (positive frequencies), log-spaced, ascending, distinct.
fn log_spaced(f: &[f64], n: usize) -> Vec<usize> {
    let pos: Vec<usize> = (0..f.len()).filter(|&i| f[i] > 0.0).collect();
    if pos.len() <= n {
        return pos;
    }
    let (lo, hi) = (f[pos[0]].ln(), f[pos[pos.len() - 1]].ln());
    let mut out: Vec<usize> = (0..n)
        .map(|k| {
            let t = lo + (hi - lo) * k as f64 / (n - 1) as f64;
            *pos.iter().min_by(|&&a, &&b| (f[a].ln() - t).abs().total_cmp(&(f[b].ln() - t).abs())).unwrap()
        })
        .collect();
    out.dedup();
    out
}

/// A candidate on the leg: the base parameters, then the effect's (or the region knobs for
/// the where-report).
struct LegForward<'a> {
    problem: &'a LegProblem,
    data: &'a LegData,
    effect: Option<&'static Effect>,
    regions: bool,
    rows: Vec<usize>,
    params: Vec<Parameter>,
    cache: std::cell::RefCell<Option<(Vec<f64>, std::rc::Rc<(DVector<f64>, DMatrix<f64>)>)>>,
}

fn leg_form(e: &'static Effect) -> Option<&'static LegForm> {
    match &e.leg {
        OnTheLeg::Form(f) => Some(f),
        OnTheLeg::NotApplicable(_) => None,
    }
}

impl<'a> LegForward<'a> {
    fn new(
        problem: &'a LegProblem,
        data: &'a LegData,
        effect: Option<&'static Effect>,
        regions: bool,
        rows: Vec<usize>,
        width: f64,
    ) -> Self {
        let to = |p: &EffectParameter, w: f64| Parameter {
            name: p.name.into(),
            unit: p.unit,
            mean: p.prior_mean,
            sd: p.prior_sd * w,
            lo: p.lo,
            hi: p.hi,
        };
        let mut params: Vec<Parameter> = BASE.iter().map(|p| to(p, 1.0)).collect();
        if let Some(f) = effect.and_then(leg_form) {
            params.extend(f.parameters.iter().map(|p| to(p, width)));
        }
        if regions {
            for kind in ["stiffness", "mass"] {
                for (name, _, _) in REGIONS {
                    params.push(Parameter { name: format!("{name} {kind}"), unit: "-", mean: 0.0, sd: 1.0, lo: -1.0, hi: 10.0 });
                }
            }
        }
        LegForward { problem, data, effect, regions, rows, params, cache: Default::default() }
    }

    fn knobs(&self, theta: &[f64]) -> LegKnobs {
        let mut k = LegKnobs { bone_modulus: theta[0], bone_mass: theta[1], ..Default::default() };
        let mut next = 2;
        if let Some(f) = self.effect.and_then(leg_form) {
            (f.apply)(&mut k, &theta[2..2 + f.parameters.len()]);
            next += f.parameters.len();
        }
        if self.regions {
            k.region_stiffness.copy_from_slice(&theta[next..next + REGION_COUNT]);
            k.region_mass.copy_from_slice(&theta[next + REGION_COUNT..next + 2 * REGION_COUNT]);
        }
        k
    }

    /// Every observation's prediction and its Jacobian at θ.
    fn evaluate(&self, theta: &[f64]) -> Result<std::rc::Rc<(DVector<f64>, DMatrix<f64>)>, DiagnosisError> {
        if let Some((t, e)) = self.cache.borrow().as_ref() {
            if t.as_slice() == theta {
                return Ok(e.clone());
            }
        }
        let np = theta.len();
        let kn = self.knobs(theta);
        // knobs at θ ± h e_p: the coefficients' (and the sensor's) derivatives by central differences
        let steps: Vec<(f64, LegKnobs, LegKnobs)> = (0..np)
            .map(|p| {
                let h = 1e-6 * self.params[p].sd.max(theta[p].abs() * 1e-3);
                let (mut a, mut b) = (theta.to_vec(), theta.to_vec());
                a[p] += h;
                b[p] -= h;
                (h, self.knobs(&a), self.knobs(&b))
            })
            .collect();
        let per_freq = sweep(
            self.problem,
            &self.data.channels,
            &self.data.freqs,
            |ci, f| self.data.at.iter().any(|&(c, ff)| c == ci && ff == f),
            &kn,
            &steps,
        )?;
        let n = self.data.obs.len();
        let mut pred = DVector::zeros(n);
        let mut jac = DMatrix::zeros(n, np);
        for (i, (o, &(ci, f))) in self.data.obs.iter().zip(&self.data.at).enumerate() {
            let k = self.data.freqs.partition_point(|&x| x < f);
            let (h, dh) = per_freq[k][ci].as_ref().expect("evaluated");
            let ln = h.ln();
            for p in 0..np {
                let d = dh[p] / h;
                jac[(i, p)] = if o.quantity == Quantity::Phase { d.im } else { d.re };
            }
            pred[i] = match o.quantity {
                // the measured phase plus the wrapped difference: residuals stay in (−π, π]
                Quantity::Phase => o.value + wrap(ln.im - o.value),
                _ => ln.re,
            };
        }
        let e = std::rc::Rc::new((pred, jac));
        *self.cache.borrow_mut() = Some((theta.to_vec(), e.clone()));
        Ok(e)
    }
}

/// The FRF of every channel at every frequency it is `needed` at, for knobs `kn`, and its
/// derivative along each of `steps` (central differences `(h, knobs + h, knobs − h)` of the
/// scalar coefficients, exact adjoint bilinear forms for the arrays).
#[allow(clippy::type_complexity)]
fn sweep(
    problem: &LegProblem,
    channels: &[Channel],
    freqs: &[f64],
    needed: impl Fn(usize, f64) -> bool + Sync,
    kn: &LegKnobs,
    steps: &[(f64, LegKnobs, LegKnobs)],
) -> Result<Vec<Vec<Option<(C, Vec<C>)>>>, DiagnosisError> {
    let (run, arrays) = (&problem.run, &problem.arrays);
    let np = steps.len();
    let per_freq: Vec<Result<Vec<Option<(C, Vec<C>)>>, DiagnosisError>> = freqs
        .par_iter()
        .map(|&f| {
            let w = 2.0 * std::f64::consts::PI * f;
            let s = C::new(0.0, w);
            let coef = coefficients(run, &kn, s);
            let dcoef: Vec<Vec<C>> = steps
                .iter()
                .map(|(h, a, b)| {
                    let (ca, cb) = (coefficients(run, a, s), coefficients(run, b, s));
                    (0..ARRAYS).map(|g| (ca[g] - cb[g]) / (2.0 * h)).collect()
                })
                .collect();
            let used: Vec<usize> = (0..ARRAYS).filter(|&g| coef[g].norm() > 0.0).collect();
            let parts: Vec<(C, &SymBand<f64>)> = used.iter().map(|&g| (coef[g], &arrays[g])).collect();
            let d = SymBand::combine(&parts);
            let fac = d.factor();
            let varied: Vec<usize> = (0..ARRAYS).filter(|&g| dcoef.iter().any(|dc| dc[g].norm() > 0.0)).collect();
            let mut out: Vec<Option<(C, Vec<C>)>> = Vec::with_capacity(channels.len());
            for (ci, ch) in channels.iter().enumerate() {
                if !needed(ci, f) {
                    out.push(None);
                    continue;
                }
                let x = fac.solve(&ch.drive);
                if ci == 0 || out.iter().all(|o| o.is_none()) {
                    let res = d.residual(&x, &ch.drive);
                    if !(res < 1e-8) {
                        return Err(DiagnosisError::Data(format!("leg model: the solve at {f} Hz lost accuracy (residual {res:e})")));
                    }
                }
                let y = fac.solve(&ch.sensor);
                let dot = |a: &[C], b: &[C]| a.iter().zip(b).map(|(p, q)| p * q).sum::<C>();
                let (cu, cv) = (dot(&ch.sensor, &x), dot(&ch.sensor, &y));
                let mount = |k: &LegKnobs| k.sensor.map(|(m, lk)| SensorMount { mass: m, stiffness: 10f64.powf(lk), damping: 0.0 });
                let read = |k: &LegKnobs, cu: C, cv: C| match mount(k) {
                    None => cu,
                    Some(m) => mounted(&m, w, cu, cv),
                };
                let h = -(w * w) * read(&kn, cu, cv);
                // the reading is holomorphic in cᵀx and cᵀy: complex derivatives by real steps
                let (eu, ev) = (1e-6 * cu.norm(), 1e-6 * cv.norm().max(1e-300));
                let r_u = (read(&kn, cu + eu, cv) - read(&kn, cu - eu, cv)) / (2.0 * eu);
                let r_v =
                    if kn.sensor.is_some() { (read(&kn, cu, cv + ev) - read(&kn, cu, cv - ev)) / (2.0 * ev) } else { C::new(0.0, 0.0) };
                let q_xy: Vec<C> = varied.iter().map(|&g| arrays[g].bilinear(&y, &x)).collect();
                let q_yy: Vec<C> = if kn.sensor.is_some() { varied.iter().map(|&g| arrays[g].bilinear(&y, &y)).collect() } else { vec![] };
                let dh: Vec<C> = (0..np)
                    .map(|p| {
                        let dcu: C = -varied.iter().zip(&q_xy).map(|(&g, q)| dcoef[p][g] * q).sum::<C>();
                        let dcv: C = -varied.iter().zip(&q_yy).map(|(&g, q)| dcoef[p][g] * q).sum::<C>();
                        let (hp, a, b) = &steps[p];
                        let direct = (read(a, cu, cv) - read(b, cu, cv)) / (2.0 * hp);
                        -(w * w) * (r_u * dcu + r_v * dcv + direct)
                    })
                    .collect();
                out.push(Some((h, dh)));
            }
            Ok(out)
        })
        .collect();
    per_freq.into_iter().collect()
}

fn wrap(a: f64) -> f64 {
    let t = std::f64::consts::TAU;
    a - t * ((a + std::f64::consts::PI) / t).floor()
}

impl Forward for LegForward<'_> {
    type Error = DiagnosisError;
    fn predict(&self, theta: &[f64]) -> Result<DVector<f64>, DiagnosisError> {
        let e = self.evaluate(theta)?;
        Ok(DVector::from_iterator(self.rows.len(), self.rows.iter().map(|&i| e.0[i])))
    }
    fn jacobian(&self, theta: &[f64]) -> Result<DMatrix<f64>, DiagnosisError> {
        let e = self.evaluate(theta)?;
        Ok(DMatrix::from_fn(self.rows.len(), theta.len(), |a, c| e.1[(self.rows[a], c)]))
    }
}

struct LegFitted {
    result: CandidateResult,
    fit: Option<Fit>,
}

/// The same leg on a finer mesh and the data read on it: the discretisation error's reference.
pub struct Finer<'a> {
    pub problem: &'a LegProblem,
    data: LegData,
}

/// The base model's discretisation error per observation at θ: `4/3 |coarse − fine|`
/// (Richardson for an h² element when the station count is doubled), widened to its envelope
/// over [`MESH_ERROR_WINDOW`] neighbouring points of the same FRF and quantity, because the
/// error sits at the peaks and the peaks move with the mesh and the physics.
fn mesh_error(problem: &LegProblem, finer: &Finer, data: &LegData, theta: &[f64]) -> Result<Vec<f64>, DiagnosisError> {
    let all: Vec<usize> = (0..data.obs.len()).collect();
    let coarse = LegForward::new(problem, data, None, false, all.clone(), 1.0).evaluate(theta)?.0.clone();
    let fine = LegForward::new(finer.problem, &finer.data, None, false, all, 1.0).evaluate(theta)?.0.clone();
    let e: Vec<f64> = coarse.iter().zip(fine.iter()).map(|(c, f)| 4.0 / 3.0 * (c - f).abs()).collect();
    let same = |i: usize, j: usize| data.at[i].0 == data.at[j].0 && data.obs[i].quantity == data.obs[j].quantity;
    Ok((0..e.len())
        .map(|i| {
            let near: Vec<usize> = (0..e.len()).filter(|&j| same(i, j)).collect();
            let k = near.iter().position(|&j| j == i).unwrap_or(0);
            let (a, b) = (k.saturating_sub(MESH_ERROR_WINDOW), (k + MESH_ERROR_WINDOW + 1).min(near.len()));
            near[a..b].iter().map(|&j| e[j]).fold(0.0, f64::max)
        })
        .collect())
}

/// Neighbours either side over which the mesh error is enveloped (±2 points: about ±9 % in
/// frequency at 80 points over 30–1000 Hz).
pub const MESH_ERROR_WINDOW: usize = 2;

/// Fits one candidate and keeps the best posterior of several starts: the base model's
/// posterior (`warm`, or the prior means) and, for an effect, its first parameter one prior sd
/// above its mean (either side for a signed one) (an FRF misfit is not convex in a resonance's position; a support or
/// ligament far from the seed's value moves peaks by more than their width).
fn fit_candidate(
    problem: &LegProblem,
    data: &LegData,
    effect: Option<&'static Effect>,
    width: f64,
    warm: Option<&[f64]>,
    opts: &DiagnoseOptions,
) -> LegFitted {
    let obs = &data.obs;
    let rows: Vec<usize> = (0..obs.len()).filter(|&i| !obs[i].holdout).collect();
    let hi: Vec<usize> = (0..obs.len()).filter(|&i| obs[i].holdout).collect();
    let name = effect.map_or("none", |e| e.name).to_string();
    let cf = LegForward::new(problem, data, effect, false, rows.clone(), width);
    let y = DVector::from_iterator(rows.len(), rows.iter().map(|&i| obs[i].value));
    let sd: Vec<f64> = obs.iter().map(|o| o.sd).collect();
    let failed = |reason: String| LegFitted { result: CandidateResult::failed(&name, reason), fit: None };
    let np = cf.params.len();
    let mut start: Vec<f64> = cf.params.iter().map(|p| p.mean.clamp(p.lo, p.hi)).collect();
    if let Some(w) = warm {
        start[..w.len().min(np)].copy_from_slice(&w[..w.len().min(np)]);
    }
    let mut starts = vec![start.clone()];
    if effect.is_some() && np > BASE.len() {
        let p = &cf.params[BASE.len()];
        let signed = effect.and_then(leg_form).is_some_and(|f| f.parameters[0].signed);
        for sign in if signed { &[1.0, -1.0][..] } else { &[1.0][..] } {
            let v = (p.mean + sign * p.sd).clamp(p.lo, p.hi);
            if v != p.mean {
                let mut s = start.clone();
                s[BASE.len()] = v;
                starts.push(s);
            }
        }
    }
    let fit_rows = |sd: &[f64], starts: &[Vec<f64>]| -> Result<Fit, String> {
        let sd: Vec<f64> = rows.iter().map(|&i| sd[i]).collect();
        let mut best: Option<Fit> = None;
        let mut error = String::new();
        for start in starts {
            match fit(&cf, &cf.params, &y, &sd, Some(start), &FitOptions::diagnosis(opts.max_iterations)) {
                Ok(f) if best.as_ref().is_none_or(|b| f.objective < b.objective) => best = Some(f),
                Ok(_) => {}
                Err(e) => error = e.to_string(),
            }
        }
        best.ok_or(error)
    };
    let f = match fit_rows(&sd, &starts) {
        Ok(f) => f,
        Err(e) => return failed(e),
    };
    let all = LegForward::new(problem, data, effect, false, (0..obs.len()).collect(), width);
    let (pred, jac) = match all.evaluate(&f.theta) {
        Ok(e) => (e.0.clone(), e.1.clone()),
        Err(e) => return failed(e.to_string()),
    };
    let result = CandidateResult::judged(name, &cf.params, &f, obs, &rows, &hi, &pred, &jac);
    LegFitted { result, fit: Some(f) }
}

/// The mesh the discretisation error is estimated against: twice as many stations.
pub fn finer(density: MeshDensity) -> MeshDensity {
    MeshDensity { stations: 2 * density.stations - 1, ..density }
}

/// Runs the leg diagnosis. `finer` is the same leg on [`finer`]'s mesh.
pub fn diagnose(
    problem: &LegProblem,
    finer: &LegProblem,
    subject: &Subject,
    data: &Measurements,
    effects: &[&'static Effect],
    opts: &DiagnoseOptions,
) -> Result<Diagnosis, DiagnosisError> {
    let (mut data, holdout) = observations(problem, subject, data)?;
    let finer = Finer { problem: finer, data: data.on(finer, subject)? };
    let mut not_applicable: Vec<[String; 2]> = Vec::new();
    let mut candidates: Vec<&'static Effect> = Vec::new();
    let pinned = problem.run.ends == EndConditions::Pinned;
    for &e in effects {
        match e.leg {
            OnTheLeg::NotApplicable(why) => not_applicable.push([e.name.into(), why.into()]),
            _ if pinned && (e.name == "knee_support_stiffness" || e.name == "ankle_support_stiffness") => {
                not_applicable.push([e.name.into(), format!("seed run {} holds the ends (pinned): no spring to vary", problem.run.run)])
            }
            OnTheLeg::Form(_) => candidates.push(e),
        }
    }
    // The base model on the noise alone, then its discretisation error at that posterior joins
    // every observation's sd (in quadrature): one noise model for every candidate.
    let first = fit_candidate(problem, &data, None, 1.0, None, opts);
    let Some(first_fit) = first.fit else {
        return Err(DiagnosisError::Data(format!("the base model could not be fitted: {}", first.result.failure.unwrap_or_default())));
    };
    let mesh = mesh_error(problem, &finer, &data, &first_fit.theta)?;
    for (o, e) in data.obs.iter_mut().zip(mesh) {
        o.model_sd = e;
        o.sd = o.sd.hypot(e);
    }
    let none = fit_candidate(problem, &data, None, 1.0, Some(&first_fit.theta), opts);
    let Some(base) = none.fit.clone() else {
        return Err(DiagnosisError::Data(format!("the base model could not be fitted: {}", none.result.failure.unwrap_or_default())));
    };
    let mut results = vec![none.result];
    results.extend(
        candidates.par_iter().map(|&e| fit_candidate(problem, &data, Some(e), 1.0, Some(&base.theta), opts).result).collect::<Vec<_>>(),
    );
    let (ranking, ambiguity_set, mass, verdict) = judge(&mut results);
    let mut prior_width_sensitivity = Vec::new();
    if opts.prior_width_check {
        let tops: Vec<&'static Effect> = ranking
            .iter()
            .filter(|r| r.effect != "none" && r.failure.is_none())
            .take(3)
            .filter_map(|r| super::effects::find(&r.effect))
            .collect();
        for factor in [0.5, 2.0] {
            let refits: Vec<(String, f64)> = tops
                .par_iter()
                .map(|&e| (e.name.to_string(), fit_candidate(problem, &data, Some(e), factor, Some(&base.theta), opts).result.log_evidence))
                .collect();
            let mut all: Vec<(String, f64)> = ranking.iter().map(|r| (r.effect.clone(), r.log_evidence)).collect();
            for (n, l) in &refits {
                if let Some(x) = all.iter_mut().find(|x| &x.0 == n) {
                    x.1 = *l;
                }
            }
            let top = all.iter().max_by(|a, b| a.1.total_cmp(&b.1)).map(|x| x.0.clone()).unwrap_or_default();
            for (n, l) in refits {
                prior_width_sensitivity.push(PriorWidthCheck { effect: n, factor, log_evidence: l, top_effect: top.clone() });
            }
        }
    }
    let how_far = how_far(&data.obs, &ranking, &verdict);
    let where_ = where_report(problem, &data, &ranking[ranking.iter().position(|r| r.effect == "none").unwrap()].predicted, &base)?;
    Ok(Diagnosis {
        data: "frf".into(),
        model: "leg",
        holdout,
        where_,
        which: Which { ranking, ambiguity_set, ambiguity_probability: mass, verdict, prior_width_sensitivity },
        how_far,
        not_applicable,
    })
}

/// Residuals of the calibrated base model by FRF, band, quantity and split, and the region
/// map: each region's bone stiffness or mass change that best explains the fitted residual
/// once the base parameters are refitted under their priors (linearised at the posterior).
fn where_report(problem: &LegProblem, data: &LegData, pred: &[f64], base: &Fit) -> Result<Where, DiagnosisError> {
    let obs = &data.obs;
    let residuals = residual_entries(obs, pred);
    let mut groups = Vec::new();
    for (ci, ch) in data.channels.iter().enumerate() {
        groups
            .extend(group(format!("FRF {}", ch.name), residuals.iter().zip(&data.at).filter(|(_, a)| a.0 == ci).map(|(r, _)| r).collect()));
    }
    for (lo, hi) in LEG_BANDS {
        let name = if hi.is_finite() { format!("band {lo:.0}-{hi:.0} Hz") } else { format!("band above {lo:.0} Hz") };
        groups.extend(group(name, residuals.iter().filter(|r| r.mode_hz >= lo && r.mode_hz < hi).collect()));
    }
    groups.extend(group("ln|A|".into(), residuals.iter().filter(|r| r.quantity == Quantity::LogMagnitude).collect()));
    groups.extend(group("phase".into(), residuals.iter().filter(|r| r.quantity == Quantity::Phase).collect()));
    groups.extend(group("fitted".into(), residuals.iter().filter(|r| !r.holdout).collect()));
    groups.extend(group("held out".into(), residuals.iter().filter(|r| r.holdout).collect()));
    let rows: Vec<usize> = (0..obs.len()).filter(|&i| !obs[i].holdout).collect();
    let cf = LegForward::new(problem, data, None, true, rows.clone(), 1.0);
    let mut theta = base.theta.clone();
    theta.extend(std::iter::repeat_n(0.0, 2 * REGION_COUNT));
    let jac = cf.jacobian(&theta)?;
    let n = rows.len();
    let nb = BASE.len();
    let jz = DMatrix::from_fn(n, nb, |i, c| jac[(i, c)] * cf.params[c].sd / obs[rows[i]].sd);
    let r = DVector::from_iterator(n, rows.iter().map(|&i| (obs[i].value - pred[i]) / obs[i].sd));
    let fit1 = single_amplitude_fit(&jz, &r);
    let column = |c: usize| DVector::from_iterator(n, (0..n).map(|i| jac[(i, c)] / obs[rows[i]].sd));
    let regions = REGIONS
        .iter()
        .enumerate()
        .map(|(k, &(name, a, b))| {
            let (ks, kx) = fit1(column(nb + k));
            let (ms, mx) = fit1(column(nb + REGION_COUNT + k));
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

/// The bench's shaker test (seed 001's): driven at the anteromedial mid-shaft, read on the
/// bone there and on the skin over it, [`POINTS_PER_FRF`] log-spaced points over this band [Hz],
/// with this relative sd of |A| and of the phase at 1× noise (the tibia FRF bench's 2 %).
pub const BENCH_BAND_HZ: (f64, f64) = (30.0, 1000.0);
pub const BENCH_SD_REL: f64 = 0.02;
const BENCH_EXCITATION: &str = "anteromedial_midshaft";

/// Synthetic FRFs of the leg `problem` at knobs `kn` (the truth), with log-normal magnitude
/// and normal phase noise of sd `sd_rel`.
pub fn synthesize(
    problem: &LegProblem,
    subject: &Subject,
    kn: &LegKnobs,
    sd_rel: f64,
    rng: &mut impl rand::Rng,
) -> Result<Measurements, DiagnosisError> {
    use rand_distr::{Distribution, Normal};
    let (lo, hi) = BENCH_BAND_HZ;
    let n = POINTS_PER_FRF;
    let f_hz: Vec<f64> = (0..n).map(|k| lo * (hi / lo).powf(k as f64 / (n - 1) as f64)).collect();
    let sensors = ["bone", "skin"];
    let channels: Vec<Channel> = sensors
        .iter()
        .enumerate()
        .map(|(k, s)| problem.channel(subject, BENCH_EXCITATION, s, &format!("frfs[{k}]")))
        .collect::<Result<_, _>>()?;
    let h = sweep(problem, &channels, &f_hz, |_, _| true, kn, &[])?;
    let noise = Normal::new(0.0, sd_rel).map_err(|e| DiagnosisError::Data(e.to_string()))?;
    let frfs = sensors
        .iter()
        .enumerate()
        .map(|(ci, s)| {
            let accelerance = h
                .iter()
                .map(|row| {
                    let z = row[ci].as_ref().expect("every point").0 * C::new(noise.sample(rng), noise.sample(rng)).exp();
                    [z.re, z.im]
                })
                .collect();
            crate::estimation::FrfObservation {
                excitation: BENCH_EXCITATION.into(),
                sensor: s.to_string(),
                f_hz: f_hz.clone(),
                accelerance: Some(accelerance),
                magnitude: None,
                coherence: None,
                sd_rel,
                holdout: None,
            }
        })
        .collect();
    Ok(Measurements { frfs, ..Default::default() })
}

/// Knobs of a bench truth: base parameters drawn from their priors, `effect` (if any) at a
/// physiological departure drawn from its leg form's `truth` range. Returns the knobs and
/// the effect's parameter values.
pub fn draw_truth(effect: Option<&'static Effect>, rng: &mut impl rand::Rng) -> (LegKnobs, Vec<f64>) {
    use rand_distr::{Distribution, Normal};
    let draw = |p: &EffectParameter, rng: &mut dyn rand::RngCore| -> f64 {
        Normal::new(p.prior_mean, p.prior_sd).unwrap().sample(rng).clamp(p.lo, p.hi)
    };
    let mut kn = LegKnobs { bone_modulus: draw(&BASE[0], rng), bone_mass: draw(&BASE[1], rng), ..Default::default() };
    let mut theta = Vec::new();
    if let Some(f) = effect.and_then(leg_form) {
        for p in f.parameters {
            let mag = rng.gen_range(p.truth[0]..=p.truth[1]);
            let sign = if p.signed && rng.gen_bool(0.5) { -1.0 } else { 1.0 };
            theta.push((p.off + sign * mag).clamp(p.lo, p.hi));
        }
        (f.apply)(&mut kn, &theta);
    }
    (kn, theta)
}

/// The bench's a-priori separability input: the base model's whitened Jacobian (prior-sd
/// units) and each effect's whitened signature per unit of its first parameter, at the prior
/// means, on the fitted observations of `data` (see [`super::bench::confounded_pairs`]).
pub fn signatures(
    problem: &LegProblem,
    subject: &Subject,
    data: &Measurements,
    effects: &[&'static Effect],
) -> Result<(DMatrix<f64>, Vec<(String, DVector<f64>, f64, f64)>), DiagnosisError> {
    let (d, _) = observations(problem, subject, data)?;
    let rows: Vec<usize> = (0..d.obs.len()).filter(|&i| !d.obs[i].holdout).collect();
    let n = rows.len();
    let base = LegForward::new(problem, &d, None, false, rows.clone(), 1.0);
    let mean: Vec<f64> = base.params.iter().map(|p| p.mean).collect();
    let jb = base.jacobian(&mean)?;
    let jbz = DMatrix::from_fn(n, jb.ncols(), |i, c| jb[(i, c)] * base.params[c].sd / d.obs[rows[i]].sd);
    let mut sig = Vec::new();
    for &e in effects {
        let Some(form) = leg_form(e) else { continue };
        let cf = LegForward::new(problem, &d, Some(e), false, rows.clone(), 1.0);
        let theta: Vec<f64> = cf.params.iter().map(|p| p.mean.clamp(p.lo, p.hi)).collect();
        let j = cf.jacobian(&theta)?;
        let p = &form.parameters[0];
        let s = DVector::from_iterator(n, (0..n).map(|i| j[(i, BASE.len())] / d.obs[rows[i]].sd));
        sig.push((e.name.to_string(), s, p.prior_sd, 0.5 * (p.truth[0] + p.truth[1])));
    }
    Ok((jbz, sig))
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::SeedableRng;

    fn setup() -> (Subject, LegProblem) {
        let s = crate::subject::default_subject();
        let run = crate::viscoelastic::seed_run(6).unwrap();
        let p = LegProblem::new(&s, run, MeshDensity::SEED).unwrap();
        (s, p)
    }

    #[test]
    fn the_split_arrays_reproduce_the_leg_models_own_frf() {
        // The 21 arrays at the base knobs (bone and flesh mass split, springs split by end,
        // regions at zero) must sum to the leg model's 8: same FRF as its own unreduced solve,
        // to round-off (1e-10 relative), on the bone and on the skin, pinned and elastic.
        let s = crate::subject::default_subject();
        for run in [4, 6] {
            let run = crate::viscoelastic::seed_run(run).unwrap();
            let p = LegProblem::new(&s, run, MeshDensity::SEED).unwrap();
            let f = [35.0, 120.0, 333.0, 870.0];
            let ch: Vec<Channel> = ["bone", "skin"].iter().map(|x| p.channel(&s, BENCH_EXCITATION, x, "t").unwrap()).collect();
            let h = sweep(&p, &ch, &f, |_, _| true, &LegKnobs::default(), &[]).unwrap();
            for (ci, site) in [crate::leg::SensorSite::Bone, crate::leg::SensorSite::Skin].into_iter().enumerate() {
                let own = p.test.full(&run, site, None, &f).unwrap();
                for (k, z) in own.complex.iter().enumerate() {
                    let ours = h[k][ci].as_ref().unwrap().0;
                    assert!((ours - z).norm() <= 1e-10 * z.norm(), "run {} {site:?} {} Hz: {ours} vs {z}", run.run, f[k]);
                }
            }
        }
    }

    #[test]
    fn the_adjoint_jacobian_matches_finite_differences_of_the_frf() {
        // Every effect's and the base parameters' columns of ∂(ln|A|, arg A)/∂θ against central
        // differences of full re-solves, with the sensor and regions in play. Step 1e-5 prior
        // sd: near the lightly damped peaks ln|A| curves sharply, and at 1e-4 sd the
        // difference's own truncation error was 1.2e-4 of the column; at 1e-5 it is 100x less,
        // so 1e-4 of the column's norm is a bound the adjoint must meet, not the difference.
        let (s, p) = setup();
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(1);
        let data = synthesize(&p, &s, &LegKnobs::default(), 0.02, &mut rng).unwrap();
        let (d, _) = observations(&p, &s, &data).unwrap();
        let all: Vec<usize> = (0..d.obs.len()).collect();
        for e in super::super::effects::LIBRARY.iter().filter(|e| leg_form(e).is_some()) {
            for regions in [false, true] {
                if regions && e.name != "sensor_mounting" {
                    continue;
                }
                let cf = LegForward::new(&p, &d, Some(e), regions, all.clone(), 1.0);
                let theta: Vec<f64> = cf.params.iter().map(|q| (q.mean + 0.3 * q.sd).clamp(q.lo, q.hi)).collect();
                let j = cf.jacobian(&theta).unwrap();
                // the base columns once (with the sensor), else the effect's own
                let from = if e.name == "sensor_mounting" { 0 } else { BASE.len() };
                for k in from..theta.len() {
                    let h = 1e-5 * cf.params[k].sd;
                    let (mut a, mut b) = (theta.clone(), theta.clone());
                    a[k] += h;
                    b[k] -= h;
                    // phase rows are differenced modulo 2π (a prediction sits within π of the data)
                    let diff = cf.predict(&a).unwrap() - cf.predict(&b).unwrap();
                    let fd = DVector::from_iterator(diff.len(), diff.iter().map(|x| wrap(*x) / (2.0 * h)));
                    let col = j.column(k);
                    let err = (&fd - col).norm();
                    assert!(
                        err <= 1e-4 * col.norm().max(1e-12),
                        "{} {}: |fd - J| = {err:e} of {:e}",
                        e.name,
                        cf.params[k].name,
                        col.norm()
                    );
                }
            }
        }
    }

    #[test]
    fn a_withheld_tight_ligament_is_named_from_leg_frfs() {
        // Truth: the ligament 30x stiffer than seed run 6's (log10 factor 1.5), on a mesh with
        // three times the stations, 2 % noise. The diagnosis must name it, recover the factor
        // within 3 posterior sd + 0.1, and close most of the held-out gap.
        let (s, p) = setup();
        let run = p.run;
        let truth = LegProblem::new(&s, run, MeshDensity { stations: 31, ..MeshDensity::SEED }).unwrap();
        let finer_p = LegProblem::new(&s, run, finer(MeshDensity::SEED)).unwrap();
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(7);
        let kn = LegKnobs { ligament_log10: 1.5, bone_modulus: 1.05, ..Default::default() };
        let data = synthesize(&truth, &s, &kn, BENCH_SD_REL, &mut rng).unwrap();
        let effects = super::super::select_effects(None).unwrap();
        let d = diagnose(&p, &finer_p, &s, &data, &effects, &DiagnoseOptions { prior_width_check: false, ..Default::default() }).unwrap();
        assert_eq!(d.which.verdict, "interosseous_ligament");
        let lig = d.which.ranking.iter().find(|r| r.effect == "interosseous_ligament").unwrap();
        let par = lig.parameters.last().unwrap();
        assert!((par.value - 1.5).abs() <= 3.0 * par.sd + 0.1, "{par:?}");
        assert!(d.how_far.heldout.as_ref().unwrap().fraction_closed > 0.7, "{:?}", d.how_far);
        assert_eq!(d.not_applicable.len(), 5);
    }

    #[test]
    fn leg_frfs_of_the_base_model_give_none() {
        // No effect in the truth (finer mesh, bone modulus 3 % low, 2 % noise): the verdict
        // must be "none" and the base model must pass its own checks.
        let (s, p) = setup();
        let truth = LegProblem::new(&s, p.run, MeshDensity { stations: 31, ..MeshDensity::SEED }).unwrap();
        let finer_p = LegProblem::new(&s, p.run, finer(MeshDensity::SEED)).unwrap();
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(11);
        let data = synthesize(&truth, &s, &LegKnobs { bone_modulus: 0.97, ..Default::default() }, BENCH_SD_REL, &mut rng).unwrap();
        let effects = super::super::select_effects(None).unwrap();
        let d = diagnose(&p, &finer_p, &s, &data, &effects, &DiagnoseOptions { prior_width_check: false, ..Default::default() }).unwrap();
        let none = d.which.ranking.iter().find(|r| r.effect == "none").unwrap();
        assert!(none.passes_check, "{none:?}");
        assert_eq!(d.which.verdict, "none", "{:?}", d.which.ranking.iter().map(|r| (&r.effect, r.log_evidence)).collect::<Vec<_>>());
    }
}
