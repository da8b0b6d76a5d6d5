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
//! The leg is diagnosed as [`DiagnosableLeg`], a [`DiagnosableModel`]: candidates, evidence,
//! ranking, verdict, the gap and the region map are the shared pipeline's ([`super::diagnose`]);
//! the effects are the library's entries that have a leg form ([`super::effects::OnTheLeg`]).

use nalgebra::{Complex, DMatrix, DVector};
use rayon::prelude::*;

use super::effects::{Effect, EffectParameter, LegForm, LegKnobs, OnTheLeg, REGION_COUNT};
use super::where_map::{band_groups, group};
use super::{
    Candidate, DiagnosableModel, DiagnosisError, Group, Holdout, Observation, Quantity, RegionSignatures, ResidualEntry,
    AUTO_HOLDOUT_FRACTION, REGIONS,
};
use crate::estimation::{Forward, Measurements, Parameter};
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
pub(super) struct Channel {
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

    pub(super) fn channel(&self, subject: &Subject, excitation: &str, sensor: &str, field: &str) -> Result<Channel, DiagnosisError> {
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

/// How the leg reads its observations: the channel and frequency of each FRF point.
pub struct LegReadout {
    /// Per observation: channel index and frequency [Hz].
    at: Vec<(usize, f64)>,
    channels: Vec<Channel>,
    /// Each channel's excitation and sensor names, as the file gives them (to read them on
    /// another mesh).
    specs: Vec<(String, String)>,
    /// Distinct frequencies, ascending.
    freqs: Vec<f64>,
}

impl LegReadout {
    pub(super) fn channels(&self) -> &[Channel] {
        &self.channels
    }

    /// The channels on another mesh of the same leg.
    fn channels_on(&self, problem: &LegProblem, subject: &Subject) -> Result<Vec<Channel>, DiagnosisError> {
        self.specs.iter().enumerate().map(|(k, (e, s))| problem.channel(subject, e, s, &format!("frfs[{k}]"))).collect()
    }
}

/// Reads the FRFs of `data` as leg observations and splits off the held-out ones.
pub(super) fn observations(
    problem: &LegProblem,
    subject: &Subject,
    data: &Measurements,
) -> Result<(Vec<Observation>, LegReadout, Holdout), DiagnosisError> {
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
    Ok((obs, LegReadout { at, channels, specs, freqs }, holdout))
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

/// Every observation's prediction and its Jacobian at one θ, shared with the cache.
type Evaluation = std::rc::Rc<(DVector<f64>, DMatrix<f64>)>;

/// A candidate on the leg: the base parameters, then the effect's (or the region knobs for
/// the where-report). It predicts every observation; `rows` selects what the fit sees.
pub struct LegForward<'a> {
    problem: &'a LegProblem,
    channels: &'a [Channel],
    readout: &'a LegReadout,
    obs: &'a [Observation],
    effect: Option<&'static Effect>,
    regions: bool,
    rows: Vec<usize>,
    pub(super) params: Vec<Parameter>,
    cache: std::cell::RefCell<Option<(Vec<f64>, Evaluation)>>,
}

pub(super) fn leg_form(e: &'static Effect) -> Option<&'static LegForm> {
    match &e.leg {
        OnTheLeg::Form(f) => Some(f),
        OnTheLeg::NotApplicable(_) => None,
    }
}

impl<'a> LegForward<'a> {
    /// The candidate of `effect` with its priors `width` times as wide, on `problem` read
    /// through `channels` (the readout's, or the same FRFs on another mesh).
    #[allow(clippy::too_many_arguments)]
    pub(super) fn new(
        problem: &'a LegProblem,
        channels: &'a [Channel],
        readout: &'a LegReadout,
        obs: &'a [Observation],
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
        LegForward { problem, channels, readout, obs, effect, regions, rows, params, cache: Default::default() }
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
    pub(super) fn evaluate(&self, theta: &[f64]) -> Result<Evaluation, DiagnosisError> {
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
        let at = &self.readout.at;
        let per_freq =
            sweep(self.problem, self.channels, &self.readout.freqs, |ci, f| at.iter().any(|&(c, ff)| c == ci && ff == f), &kn, &steps)?;
        let n = self.obs.len();
        let mut pred = DVector::zeros(n);
        let mut jac = DMatrix::zeros(n, np);
        for (i, (o, &(ci, f))) in self.obs.iter().zip(at).enumerate() {
            let k = self.readout.freqs.partition_point(|&x| x < f);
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
pub(super) fn sweep(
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
            let coef = coefficients(run, kn, s);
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
                let h = -(w * w) * read(kn, cu, cv);
                // the reading is holomorphic in cᵀx and cᵀy: complex derivatives by real steps
                let (eu, ev) = (1e-6 * cu.norm(), 1e-6 * cv.norm().max(1e-300));
                let r_u = (read(kn, cu + eu, cv) - read(kn, cu - eu, cv)) / (2.0 * eu);
                let r_v = if kn.sensor.is_some() { (read(kn, cu, cv + ev) - read(kn, cu, cv - ev)) / (2.0 * ev) } else { C::new(0.0, 0.0) };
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

/// An angle wrapped into `[−π, π)`.
pub(super) fn wrap(a: f64) -> f64 {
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

impl Candidate for LegForward<'_> {
    fn parameters(&self) -> &[Parameter] {
        &self.params
    }

    fn base_parameters(&self) -> usize {
        BASE.len()
    }

    fn predict_all(&self, theta: &[f64]) -> Result<(DVector<f64>, DMatrix<f64>), DiagnosisError> {
        let e = self.evaluate(theta)?;
        Ok((e.0.clone(), e.1.clone()))
    }
}

/// The base model's discretisation error per observation at θ: `4/3 |coarse − fine|`
/// (Richardson for an h² element when the station count is doubled), widened to its envelope
/// over [`MESH_ERROR_WINDOW`] neighbouring points of the same FRF and quantity, because the
/// error sits at the peaks and the peaks move with the mesh and the physics.
fn mesh_error(
    problem: &LegProblem,
    finer: &LegProblem,
    finer_channels: &[Channel],
    readout: &LegReadout,
    obs: &[Observation],
    theta: &[f64],
) -> Result<Vec<f64>, DiagnosisError> {
    let all: Vec<usize> = (0..obs.len()).collect();
    let coarse = LegForward::new(problem, &readout.channels, readout, obs, None, false, all.clone(), 1.0).evaluate(theta)?.0.clone();
    let fine = LegForward::new(finer, finer_channels, readout, obs, None, false, all, 1.0).evaluate(theta)?.0.clone();
    let e: Vec<f64> = coarse.iter().zip(fine.iter()).map(|(c, f)| 4.0 / 3.0 * (c - f).abs()).collect();
    let same = |i: usize, j: usize| readout.at[i].0 == readout.at[j].0 && obs[i].quantity == obs[j].quantity;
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

/// The mesh the discretisation error is estimated against: twice as many stations.
pub fn finer(density: MeshDensity) -> MeshDensity {
    MeshDensity { stations: 2 * density.stations - 1, ..density }
}

/// The leg as a [`DiagnosableModel`]: its model on a seed run's laws, the same leg on the
/// [`finer`] mesh its discretisation error is estimated against, and the subject whose gauges
/// name the FRFs' excitation and sensor.
pub struct DiagnosableLeg<'a> {
    pub problem: &'a LegProblem,
    pub finer: &'a LegProblem,
    pub subject: &'a Subject,
}

impl DiagnosableModel for DiagnosableLeg<'_> {
    type Readout = LegReadout;
    type Candidate<'a>
        = LegForward<'a>
    where
        Self: 'a;
    const NAME: &'static str = "leg";
    const DISCRETISATION_AT_POSTERIOR: bool = true;

    fn observations(&self, data: &Measurements) -> Result<(Vec<Observation>, LegReadout, Holdout), DiagnosisError> {
        observations(self.problem, self.subject, data)
    }

    fn not_applicable(&self, e: &Effect) -> Option<String> {
        let pinned = self.problem.run.ends == EndConditions::Pinned;
        match e.leg {
            OnTheLeg::NotApplicable(why) => Some(why.into()),
            _ if pinned && (e.name == "knee_support_stiffness" || e.name == "ankle_support_stiffness") => {
                Some(format!("seed run {} holds the ends (pinned): no spring to vary", self.problem.run.run))
            }
            OnTheLeg::Form(_) => None,
        }
    }

    /// At the base model's first posterior (its prior means without one).
    fn add_discretisation_error(&self, readout: &LegReadout, obs: &mut [Observation], theta: Option<&[f64]>) -> Result<(), DiagnosisError> {
        let means: Vec<f64> = BASE.iter().map(|p| p.prior_mean).collect();
        let finer_channels = readout.channels_on(self.finer, self.subject)?;
        let mesh = mesh_error(self.problem, self.finer, &finer_channels, readout, obs, theta.unwrap_or(&means))?;
        for (o, e) in obs.iter_mut().zip(mesh) {
            o.model_sd = e;
            o.sd = o.sd.hypot(e);
        }
        Ok(())
    }

    fn candidate<'a>(
        &'a self,
        readout: &'a LegReadout,
        effect: Option<&'static Effect>,
        obs: &'a [Observation],
        rows: Vec<usize>,
        width: f64,
    ) -> LegForward<'a> {
        LegForward::new(self.problem, &readout.channels, readout, obs, effect, false, rows, width)
    }

    /// The base model's posterior (`warm`, or the prior means) and, for an effect, its first
    /// parameter one prior sd above its mean (either side for a signed one): an FRF misfit is
    /// not convex in a resonance's position, and a support or ligament far from the seed's
    /// value moves peaks by more than their width.
    fn starts(&self, cf: &LegForward<'_>, effect: Option<&'static Effect>, warm: Option<&[f64]>) -> Vec<Option<Vec<f64>>> {
        let np = cf.params.len();
        let mut start: Vec<f64> = cf.params.iter().map(|p| p.mean.clamp(p.lo, p.hi)).collect();
        if let Some(w) = warm {
            start[..w.len().min(np)].copy_from_slice(&w[..w.len().min(np)]);
        }
        let mut starts = vec![Some(start.clone())];
        if effect.is_some() && np > BASE.len() {
            let p = &cf.params[BASE.len()];
            let signed = effect.and_then(leg_form).is_some_and(|f| f.parameters[0].signed);
            for sign in if signed { &[1.0, -1.0][..] } else { &[1.0][..] } {
                let v = (p.mean + sign * p.sd).clamp(p.lo, p.hi);
                if v != p.mean {
                    let mut s = start.clone();
                    s[BASE.len()] = v;
                    starts.push(Some(s));
                }
            }
        }
        starts
    }

    /// FRF points are read at their frequencies: nothing is paired.
    fn repair(&self, _: &LegReadout, _: Option<&'static Effect>, _: &[Observation], _: f64, _: &[f64]) -> Option<Vec<Observation>> {
        None
    }

    /// By FRF, frequency band and quantity (ln|A|, phase).
    fn groups(&self, readout: &LegReadout, _: &[Observation], residuals: &[ResidualEntry]) -> Vec<Group> {
        let mut groups = Vec::new();
        for (ci, ch) in readout.channels.iter().enumerate() {
            groups.extend(group(
                format!("FRF {}", ch.name),
                residuals.iter().zip(&readout.at).filter(|(_, a)| a.0 == ci).map(|(r, _)| r).collect(),
            ));
        }
        groups.extend(band_groups(&LEG_BANDS, residuals));
        groups.extend(group("ln|A|".into(), residuals.iter().filter(|r| r.quantity == Quantity::LogMagnitude).collect()));
        groups.extend(group("phase".into(), residuals.iter().filter(|r| r.quantity == Quantity::Phase).collect()));
        groups
    }

    /// The region knobs' columns of the adjoint Jacobian at the base posterior, regions at zero.
    fn region_signatures(
        &self,
        readout: &LegReadout,
        obs: &[Observation],
        rows: &[usize],
        theta: &[f64],
    ) -> Result<RegionSignatures, DiagnosisError> {
        let cf = LegForward::new(self.problem, &readout.channels, readout, obs, None, true, rows.to_vec(), 1.0);
        let mut theta = theta.to_vec();
        theta.extend(std::iter::repeat_n(0.0, 2 * REGION_COUNT));
        let jac = cf.jacobian(&theta)?;
        let (n, nb) = (rows.len(), BASE.len());
        let column = |c: usize| DVector::from_iterator(n, (0..n).map(|i| jac[(i, c)] / obs[rows[i]].sd));
        Ok(RegionSignatures {
            jacobian: DMatrix::from_fn(n, nb, |i, c| jac[(i, c)]),
            parameters: cf.params[..nb].to_vec(),
            stiffness: (0..REGION_COUNT).map(|k| column(nb + k)).collect(),
            mass: (0..REGION_COUNT).map(|k| column(nb + REGION_COUNT + k)).collect(),
        })
    }
}

#[cfg(test)]
mod tests {
    use super::super::bench::{measure_leg, LEG_EXCITATION, LEG_SD_REL};
    use super::super::{diagnose, select_effects, DiagnoseOptions};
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
            let ch: Vec<Channel> = ["bone", "skin"].iter().map(|x| p.channel(&s, LEG_EXCITATION, x, "t").unwrap()).collect();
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
        let data = measure_leg(&p, &s, &LegKnobs::default(), 0.02, &mut rng).unwrap();
        let (obs, readout, _) = observations(&p, &s, &data).unwrap();
        let all: Vec<usize> = (0..obs.len()).collect();
        for e in super::super::effects::LIBRARY.iter().filter(|e| leg_form(e).is_some()) {
            for regions in [false, true] {
                if regions && e.name != "sensor_mounting" {
                    continue;
                }
                let cf = LegForward::new(&p, &readout.channels, &readout, &obs, Some(e), regions, all.clone(), 1.0);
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
        let data = measure_leg(&truth, &s, &kn, LEG_SD_REL, &mut rng).unwrap();
        let effects = select_effects(None).unwrap();
        let leg = DiagnosableLeg { problem: &p, finer: &finer_p, subject: &s };
        let d = diagnose(&leg, &data, &effects, &DiagnoseOptions { prior_width_check: false, ..Default::default() }).unwrap();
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
        let data = measure_leg(&truth, &s, &LegKnobs { bone_modulus: 0.97, ..Default::default() }, LEG_SD_REL, &mut rng).unwrap();
        let effects = select_effects(None).unwrap();
        let leg = DiagnosableLeg { problem: &p, finer: &finer_p, subject: &s };
        let d = diagnose(&leg, &data, &effects, &DiagnoseOptions { prior_width_check: false, ..Default::default() }).unwrap();
        let none = d.which.ranking.iter().find(|r| r.effect == "none").unwrap();
        assert!(none.passes_check, "{none:?}");
        assert_eq!(d.which.verdict, "none", "{:?}", d.which.ranking.iter().map(|r| (&r.effect, r.log_evidence)).collect::<Vec<_>>());
    }
}
