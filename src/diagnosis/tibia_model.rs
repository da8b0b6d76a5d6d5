//! The tibia beam with every effect of the library as a knob, and its natural frequencies by
//! mode label with their parameter sensitivities.
//!
//! DOF layout: the tibia's `6N`, then (when the interosseous-ligament effect is in play) a
//! fibula beam's `6N_f`, then (with a sensor) the sensor's 3 translations. Modes are paired with
//! measurements by label; a mode whose strain energy is mostly outside the tibia (a support,
//! fibula or sensor mode) is labelled `S-k`, and only FRF peaks the base model lacks pair with
//! it.
//!
//! Sensitivities use `∂ω²/∂θ = φᵀ(∂K/∂θ − ω² ∂M/∂θ)φ` with mass-normalised φ (seed 000's
//! appendix generalised), the matrix derivatives by central differences of the assembly —
//! exact for the many knobs that enter linearly, and one eigen solve per Jacobian.
//!
//! The tibia is diagnosed as [`Problem`], its [`DiagnosableModel`]: observations paired with
//! its modes (`observations.rs`), one candidate forward model per effect (`tibia_candidate.rs`),
//! its discretisation error from a mesh twice as fine at the prior means.

use nalgebra::{DMatrix, DVector, Matrix3};

use crate::beam::{energy_fractions, Family};
use crate::beam::{gauge_sites, GaugeSite};
use crate::beam::{BeamModel, ModelError, ModelOptions, PhysicsScales};
use crate::linalg::{generalized_symmetric, lowest_modes_below, EigenError};
use crate::material::{MaterialId, MaterialValues};
use crate::section::{cowper_shear_coefficient, StationSection};
use crate::subject::{joint_ports, Port};
use crate::subject::{MaterialSection, Subject};

use super::effects::{Effect, Knobs};
use super::observations::{labelling_limit_hz, observations, repair};
use super::tibia_candidate::{tibia_candidate, TibiaCandidate};
pub use super::where_map::REGIONS;
use super::where_map::{band_groups, group};
use super::{strain, DiagnosableModel, DiagnosisError, Group, Holdout, Observation, RegionSignatures, ResidualEntry};
use crate::estimation::Measurements;

/// Reference frequency of the constant-Q dispersion: E is quoted at 1 kHz.
pub const DISPERSION_REFERENCE_HZ: f64 = 1000.0;

/// A default fibula: a uniform cortical tube of 14 mm outer and 6 mm inner diameter over the
/// tibia's length (adult fibulae are 10–17 mm across at mid-shaft).
pub const FIBULA_DIAMETERS_M: [f64; 2] = [0.014, 0.006];
/// Nodes of the fibula beam (it only needs its first few bending modes).
const FIBULA_NODES: usize = 15;

#[derive(Debug, thiserror::Error)]
pub enum TibiaModelError {
    #[error(transparent)]
    Model(#[from] ModelError),
    #[error(transparent)]
    Eigen(#[from] EigenError),
    #[error("the model has no mode {0} below its highest frequencies")]
    MissingMode(String),
    #[error("{0}")]
    Invalid(String),
}

/// One elastic mode of the tibia with its label.
#[derive(Clone, Debug)]
pub struct LabelledMode {
    pub label: String,
    pub family: Family,
    pub omega2: f64,
    pub f_hz: f64,
    pub shape: DVector<f64>,
}

/// The diagnosable tibia of one subject: sections analysed once, matrices rebuilt per knob set.
pub struct TibiaModel {
    pub sections: Vec<StationSection>,
    pub g_over_e: [f64; 2],
    pub poisson: f64,
    pub elements_per_segment: usize,
    /// Sensor point: station node and offset `[x, 0, z]` from the beam axis.
    sensor: Option<(usize, [f64; 3])>,
    fibula: BeamModel,
    /// The tibia at the base knobs, reused by every assembly that does not change them.
    base_tibia: std::sync::Arc<BeamModel>,
    /// The subject's gauges (an error message if their torsion analysis failed) and joint
    /// centres, for strain observations.
    pub gauges: Result<Vec<GaugeSite>, String>,
    pub ports: Vec<Port>,
}

/// Assembled matrices of one knob set.
#[derive(Clone)]
pub struct System {
    pub k: DMatrix<f64>,
    pub m: DMatrix<f64>,
    pub tibia: std::sync::Arc<BeamModel>,
    pub values: MaterialValues,
    /// Bone stiffness of the tibia alone (for labelling).
    k_bone: DMatrix<f64>,
}

impl TibiaModel {
    pub fn new(subject: &Subject, sections: Vec<StationSection>, elements_per_segment: usize) -> TibiaModel {
        let g_over_e = [subject.materials.compact.g_over_e, subject.materials.cancellous.g_over_e];
        let poisson = subject.materials.compact.poisson;
        let sensor = subject.accelerometers.first().map(|a| (a.station, [a.point[0], 0.0, a.point[1]]));
        let (y0, y1) = (sections[0].y, sections[sections.len() - 1].y);
        let [d_out, d_in] = FIBULA_DIAMETERS_M;
        let (ro, ri) = (0.5 * d_out, 0.5 * d_in);
        let pi = std::f64::consts::PI;
        let area = pi * (ro * ro - ri * ri);
        let i = 0.25 * pi * (ro.powi(4) - ri.powi(4));
        let tube = MaterialSection {
            area,
            centroid: [0.0, 0.0],
            ixx: i,
            izz: i,
            ixz: 0.0,
            torsion_constant: 2.0 * i,
            shear_coefficient: cowper_shear_coefficient(area, 2.0 * i, poisson),
            shear_coefficients: None,
        };
        let fib_sections: Vec<StationSection> = (0..FIBULA_NODES)
            .map(|k| StationSection { y: y0 + (y1 - y0) * k as f64 / (FIBULA_NODES - 1) as f64, materials: [Some(tube), None, None] })
            .collect();
        let fibula = BeamModel::from_sections(fib_sections, g_over_e, ModelOptions::default()).expect("a uniform tube is a valid beam");
        let options = ModelOptions { elements_per_segment, ..Default::default() };
        let base_tibia =
            std::sync::Arc::new(BeamModel::from_sections(sections.clone(), g_over_e, options).expect("the subject's sections build"));
        let gauges = gauge_sites(subject, &base_tibia).map_err(|e| e.to_string());
        TibiaModel { sections, g_over_e, poisson, elements_per_segment, sensor, fibula, base_tibia, gauges, ports: joint_ports(subject) }
    }

    /// The tibia beam for the knobs that change its element matrices.
    fn tibia(&self, kn: &Knobs) -> Result<std::sync::Arc<BeamModel>, TibiaModelError> {
        let d = Knobs::default();
        if (kn.shear_compliance, kn.rotary_inertia, kn.twist, kn.compact_g_over_e)
            == (d.shear_compliance, d.rotary_inertia, d.twist, d.compact_g_over_e)
        {
            return Ok(self.base_tibia.clone());
        }
        let mut g = self.g_over_e;
        if let Some(ge) = kn.compact_g_over_e {
            g[0] = ge;
        }
        let options = ModelOptions {
            elements_per_segment: self.elements_per_segment,
            scales: PhysicsScales { shear_compliance: kn.shear_compliance, rotary_inertia: kn.rotary_inertia, twist: kn.twist },
            ..Default::default()
        };
        Ok(std::sync::Arc::new(BeamModel::from_sections(self.sections.clone(), g, options)?))
    }

    /// Builds K and M for material values `b` and knobs.
    pub fn assemble(&self, b: [f64; 5], kn: &Knobs) -> Result<System, TibiaModelError> {
        let tibia = self.tibia(kn)?;
        let values = MaterialValues::from_vec(b);
        let nt = tibia.ndof();
        let nf = if kn.ligament.is_some() { self.fibula.ndof() } else { 0 };
        let ns = if kn.sensor.is_some() { 3 } else { 0 };
        let n = nt + nf + ns;
        let k_bone = tibia.stiffness(&values);
        let mut k = DMatrix::zeros(n, n);
        let mut m = DMatrix::zeros(n, n);
        k.view_mut((0, 0), (nt, nt)).copy_from(&k_bone);
        let mt = &tibia.m_unit[0] * b[2] + &tibia.m_unit[1] * b[3] + &tibia.m_unit[2] * (b[4] * kn.marrow_mass);
        m.view_mut((0, 0), (nt, nt)).copy_from(&mt);
        let nodes = tibia.node_y.len();
        // End masses shared by the cancellous volume of the distal and proximal fifths.
        if kn.end_mass != 0.0 {
            let (vd, vp) = self.end_cancellous_volumes();
            let share = if vd + vp > 0.0 { [vd / (vd + vp), vp / (vd + vp)] } else { [0.5, 0.5] };
            for (node, s) in [(0, share[0]), (nodes - 1, share[1])] {
                for d in 0..3 {
                    m[(6 * node + d, 6 * node + d)] += kn.end_mass * s;
                }
            }
        }
        if kn.flesh_mass != 0.0 {
            for (i, w) in tributary_lengths(&tibia.node_y).into_iter().enumerate() {
                for d in 0..3 {
                    m[(6 * i + d, 6 * i + d)] += kn.flesh_mass * w;
                }
            }
        }
        for (node, s) in [(0, kn.ankle_support), (nodes - 1, kn.knee_support)] {
            for d in 0..3 {
                k[(6 * node + d, 6 * node + d)] += s;
            }
        }
        if let Some(kl) = kn.ligament {
            let kf = &self.fibula.k_unit[0] * b[0];
            let mf = &self.fibula.m_unit[0] * b[2];
            k.view_mut((nt, nt), (nf, nf)).copy_from(&kf);
            m.view_mut((nt, nt), (nf, nf)).copy_from(&mf);
            // Transverse (x, z) springs between each fibula node and the tibia's axis at the
            // same height (its two neighbouring nodes' translations interpolated linearly), so
            // a rigid motion of both bones stretches no spring and the pair stays free-free.
            let tw = tributary_lengths(&self.fibula.node_y);
            let ty = &tibia.node_y;
            for (j, &yf) in self.fibula.node_y.iter().enumerate() {
                let a = ty.partition_point(|&y| y <= yf).clamp(1, nodes - 1) - 1;
                let w = ((yf - ty[a]) / (ty[a + 1] - ty[a])).clamp(0.0, 1.0);
                let s = kl * tw[j];
                for d in [0, 2] {
                    let g = [(6 * a + d, -(1.0 - w)), (6 * (a + 1) + d, -w), (nt + 6 * j + d, 1.0)];
                    for &(r, gr) in &g {
                        for &(c, gc) in &g {
                            k[(r, c)] += s * gr * gc;
                        }
                    }
                }
            }
        }
        if let (Some((ms, log_k)), Some((station, r))) = (kn.sensor, self.sensor) {
            if !(ms > 0.0) {
                return Err(TibiaModelError::Invalid(format!("sensor mass must be positive, found {ms}")));
            }
            let node = tibia.station_node(station);
            let kc = 10f64.powf(log_k);
            // Bone point displacement u_p = u + θ × r = G u_node, G = [I | −[r]×].
            let rx = Matrix3::new(0.0, -r[2], r[1], r[2], 0.0, -r[0], -r[1], r[0], 0.0);
            let mut gm = DMatrix::zeros(3, 6);
            gm.view_mut((0, 0), (3, 3)).copy_from(&Matrix3::identity());
            gm.view_mut((0, 3), (3, 3)).copy_from(&(-rx));
            let s0 = nt + nf;
            let dn = 6 * node;
            let gtg = gm.transpose() * &gm * kc;
            for a in 0..6 {
                for c in 0..6 {
                    k[(dn + a, dn + c)] += gtg[(a, c)];
                }
                for c in 0..3 {
                    k[(dn + a, s0 + c)] -= kc * gm[(c, a)];
                    k[(s0 + c, dn + a)] -= kc * gm[(c, a)];
                }
            }
            for c in 0..3 {
                k[(s0 + c, s0 + c)] += kc;
                m[(s0 + c, s0 + c)] += ms;
            }
        }
        Ok(System { k, m, tibia, values, k_bone })
    }

    /// Zero-energy motions of an assembly without supports, as columns: the six rigid motions
    /// of everything together and, with a fibula, its axial slide and its spin about its own
    /// axis, which the transverse ligament springs do not hold.
    pub fn zero_energy_modes(&self, sys: &System, kn: &Knobs) -> DMatrix<f64> {
        let nt = sys.tibia.ndof();
        let nf = if kn.ligament.is_some() { self.fibula.ndof() } else { 0 };
        let n = sys.k.nrows();
        let extra = if nf > 0 { 2 } else { 0 };
        let mut z = DMatrix::zeros(n, 6 + extra);
        let rt = sys.tibia.rigid_body_modes();
        z.view_mut((0, 0), (nt, 6)).copy_from(&rt);
        if nf > 0 {
            let rf = self.fibula.rigid_body_modes();
            z.view_mut((nt, 0), (nf, 6)).copy_from(&rf);
            for (c, k) in [(6, 1), (7, 4)] {
                z.view_mut((nt, c), (nf, 1)).copy_from(&rf.column(k));
            }
        }
        if let (Some(_), Some((station, r))) = (kn.sensor, self.sensor) {
            let d = 6 * sys.tibia.station_node(station);
            for c in 0..6 {
                let th = [rt[(d + 3, c)], rt[(d + 4, c)], rt[(d + 5, c)]];
                // u + θ × r
                let cross = [th[1] * r[2] - th[2] * r[1], th[2] * r[0] - th[0] * r[2], th[0] * r[1] - th[1] * r[0]];
                for k in 0..3 {
                    z[(nt + nf + k, c)] = rt[(d + k, c)] + cross[k];
                }
            }
        }
        z
    }

    /// Cancellous volume [m³] of the distal and proximal fifths.
    fn end_cancellous_volumes(&self) -> (f64, f64) {
        let s = &self.sections;
        let (y0, y1) = (s[0].y, s[s.len() - 1].y);
        let mut v = (0.0, 0.0);
        for w in s.windows(2) {
            let a =
                0.5 * (w[0].get(MaterialId::Cancellous).map_or(0.0, |c| c.area) + w[1].get(MaterialId::Cancellous).map_or(0.0, |c| c.area));
            let dv = a * (w[1].y - w[0].y);
            let mid = (0.5 * (w[0].y + w[1].y) - y0) / (y1 - y0);
            if mid < 0.2 {
                v.0 += dv;
            } else if mid > 0.8 {
                v.1 += dv;
            }
        }
        v
    }
}

fn tributary_lengths(y: &[f64]) -> Vec<f64> {
    let n = y.len();
    (0..n).map(|i| 0.5 * (y[(i + 1).min(n - 1)] - y[i.saturating_sub(1)])).collect()
}

impl System {
    /// `(φᵀ ∂K/∂b_j φ, φᵀ ∂M/∂b_j φ)` for material parameter j (E1, E2, ρ1, ρ2, ρ3): the
    /// matrices are linear in them (seed 000 eq. A7), the fibula being compact bone.
    pub fn material_quadratic(&self, model: &TibiaModel, kn: &Knobs, j: usize, phi: &DVector<f64>) -> (f64, f64) {
        let nt = self.tibia.ndof();
        let pt = phi.rows(0, nt);
        let q = |a: &DMatrix<f64>| pt.dot(&(a * pt));
        let nf = if kn.ligament.is_some() { model.fibula.ndof() } else { 0 };
        let pf = phi.rows(nt, nf);
        let qf = |a: &DMatrix<f64>| if nf > 0 { pf.dot(&(a * pf)) } else { 0.0 };
        match j {
            0 => (q(&self.tibia.k_unit[0]) + qf(&model.fibula.k_unit[0]), 0.0),
            1 => (q(&self.tibia.k_unit[1]), 0.0),
            2 => (0.0, q(&self.tibia.m_unit[0]) + qf(&model.fibula.m_unit[0])),
            3 => (0.0, q(&self.tibia.m_unit[1])),
            _ => (0.0, kn.marrow_mass * q(&self.tibia.m_unit[2])),
        }
    }

    /// Solves the eigenproblem and labels the elastic modes up to `f_max_hz`: the tibia's by
    /// family and order (FML-1, T-1, ...; every lower mode is labelled), those with most of
    /// their strain energy elsewhere (supports, fibula, sensor) `S-1`, `S-2`, ... by frequency.
    ///
    /// Only the pairs below `f_max_hz` are computed (band `L D Lᵀ` and shift-invert Lanczos,
    /// checked by a Sturm count); should that solver fail, the dense one answers.
    pub fn modes(&self, f_max_hz: f64) -> Result<Vec<LabelledMode>, TibiaModelError> {
        let bound = (2.0 * std::f64::consts::PI * f_max_hz).powi(2);
        let (values, vectors, largest) = match lowest_modes_below(&self.k, &self.m, bound) {
            Ok(p) => (p.values, p.vectors, p.largest),
            Err(_) => {
                let eig = generalized_symmetric(&self.k, &self.m)?;
                let largest = eig.values.last().copied().unwrap_or(1.0);
                (eig.values, eig.vectors, largest)
            }
        };
        let nt = self.tibia.ndof();
        let lmax = largest.abs().max(1.0);
        let mut counts = std::collections::HashMap::new();
        let mut supports = 0;
        let mut out = Vec::new();
        for (i, &l) in values.iter().enumerate() {
            if l < 1e-9 * lmax {
                continue;
            }
            if l.sqrt() / (2.0 * std::f64::consts::PI) > f_max_hz {
                break;
            }
            let phi = vectors.column(i);
            let pt = phi.rows(0, nt).into_owned();
            let bone = pt.dot(&(&self.k_bone * &pt));
            let fr = energy_fractions(&self.tibia, &self.values, pt.as_slice());
            let family = fr.dominant();
            // most strain energy outside the tibia: a support, fibula or sensor resonance
            let label = if bone < 0.5 * l {
                supports += 1;
                format!("{SUPPORT_PREFIX}{supports}")
            } else {
                let order = counts.entry(family).and_modify(|c| *c += 1).or_insert(1usize);
                format!("{}-{}", family.name(), order)
            };
            out.push(LabelledMode { label, family, omega2: l, f_hz: l.sqrt() / (2.0 * std::f64::consts::PI), shape: phi.into_owned() });
        }
        Ok(out)
    }
}

/// Label prefix of modes whose strain energy is mostly outside the tibia (`S-1`, ...).
pub const SUPPORT_PREFIX: &str = "S-";

/// Which quantity an observation measures: a modal one (the tibia), one point of an FRF
/// (the leg, whose viscoelastic flesh has no real modes to extract), or a gauge's strain.
#[derive(Clone, Copy, Debug, PartialEq, Eq, serde::Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Quantity {
    /// Damped natural frequency [Hz].
    Frequency,
    /// Modal damping ratio [-].
    Damping,
    /// ln |A| of an accelerance at one frequency [-].
    LogMagnitude,
    /// arg A of an accelerance at one frequency [rad].
    Phase,
    /// A gauge's strain at one instant of a load history [microstrain].
    Strain,
}

/// Constant-Q dispersion of bone: each mode sees E at its own frequency,
/// `f' = f (f'/f_ref)^(η/π)`, solved for f' (E is quoted at 1 kHz).
pub fn dispersed(f: f64, eta: f64) -> f64 {
    let a = eta / std::f64::consts::PI;
    let lr = DISPERSION_REFERENCE_HZ.ln();
    ((f.ln() - a * lr) / (1.0 - a)).exp()
}

/// Modal damping ratio at dispersed frequency `fp`: the base model's modal damping, hysteretic
/// bone `η/2`, and viscous soft tissue whose ratio falls as `1/f` (given at 1 kHz).
pub fn damping_ratio(fp: f64, kn: &Knobs) -> f64 {
    kn.base_damping + 0.5 * kn.bone_loss_factor + kn.flesh_damping * DISPERSION_REFERENCE_HZ / fp
}

/// What a mode of undamped frequency `f` shows: its damped natural frequency `f' √(1 − ζ²)`
/// or its damping ratio ζ.
pub fn observe(q: Quantity, f: f64, kn: &Knobs) -> f64 {
    let fp = dispersed(f, kn.bone_loss_factor);
    let z = damping_ratio(fp, kn);
    match q {
        Quantity::Frequency => fp * (1.0 - z * z).max(1e-12).sqrt(),
        Quantity::Damping => z,
        Quantity::LogMagnitude | Quantity::Phase | Quantity::Strain => f64::NAN,
    }
}

/// `∂ observe / ∂f` by a central difference (the function is smooth and cheap; 1e-6 relative
/// step gives ~1e-10 accuracy).
pub fn observe_df(q: Quantity, f: f64, kn: &Knobs) -> f64 {
    let h = 1e-6 * f;
    (observe(q, f + h, kn) - observe(q, f - h, kn)) / (2.0 * h)
}

/// Region of the where-map a height `yy` falls in, given the bone's end heights.
fn region_of(yy: f64, y0: f64, y1: f64) -> usize {
    REGIONS.iter().position(|&(_, a, b)| (yy - y0) / (y1 - y0) <= b + 1e-12 && (yy - y0) / (y1 - y0) >= a - 1e-12).unwrap_or(0)
}

/// The part of the assembly's bone stiffness that lies in region `r` (its elements), and the
/// region's share of the tibia's mass, `½(D_r M + M D_r)` with `D_r` selecting its nodes (the
/// shares sum to M): `∂K/∂ln k_r` and `∂M/∂ln m_r`.
pub fn region_matrices(sys: &System, r: usize) -> (DMatrix<f64>, DMatrix<f64>) {
    let n = sys.k.nrows();
    let nt = sys.tibia.ndof();
    let y = &sys.tibia.node_y;
    let (y0, y1) = (y[0], y[y.len() - 1]);
    let mut k = DMatrix::zeros(n, n);
    for el in &sys.tibia.elements {
        if region_of(0.5 * (y[el.nodes[0]] + y[el.nodes[1]]), y0, y1) != r {
            continue;
        }
        let d0 = 6 * el.nodes[0];
        for part in &el.parts {
            let e = sys.values.e[part.material as usize];
            let t = crate::beam::transform(&crate::beam::local_axes(part.angle));
            let kg = t.transpose() * part.stiffness.total() * t * e;
            for a in 0..12 {
                for c in 0..12 {
                    k[(d0 + a, d0 + c)] += kg[(a, c)];
                }
            }
        }
    }
    let mut m = DMatrix::zeros(n, n);
    let inside: Vec<bool> = (0..nt).map(|i| region_of(y[i / 6], y0, y1) == r).collect();
    for a in 0..nt {
        for c in 0..nt {
            let w = 0.5 * (f64::from(u8::from(inside[a])) + f64::from(u8::from(inside[c])));
            m[(a, c)] = w * sys.m[(a, c)];
        }
    }
    (k, m)
}

/// Region-wise sensitivities of mode frequencies: `∂f/∂ln k_r` (bone stiffness of region r
/// scaled) and `∂f/∂ln m_r` (all tibia mass in region r scaled), `[mode][region]`.
pub fn region_sensitivities(sys: &System, modes: &[&LabelledMode]) -> (Vec<Vec<f64>>, Vec<Vec<f64>>) {
    let regions: Vec<(DMatrix<f64>, DMatrix<f64>)> = (0..REGIONS.len()).map(|r| region_matrices(sys, r)).collect();
    let mut ks = Vec::new();
    let mut ms = Vec::new();
    for m in modes {
        let phi = &m.shape;
        let q = |a: &DMatrix<f64>| phi.dot(&(a * phi));
        // ∂ω²/∂θ = φᵀ(∂K/∂θ − ω² ∂M/∂θ)φ, and ∂f = ∂ω² / (8π² f)
        let df = |dl: f64| dl / (8.0 * std::f64::consts::PI.powi(2) * m.f_hz);
        ks.push(regions.iter().map(|(k, _)| df(q(k))).collect());
        ms.push(regions.iter().map(|(_, mr)| df(-m.omega2 * q(mr))).collect());
    }
    (ks, ms)
}

/// Frequency bands of the where-report [Hz].
pub const BANDS: [(f64, f64); 4] = [(0.0, 1000.0), (1000.0, 2000.0), (2000.0, 3000.0), (3000.0, f64::INFINITY)];

/// What is being diagnosed: the subject's tibia model and its calibration priors (the tibia's
/// [`DiagnosableModel`]).
pub struct Problem<'a> {
    pub model: &'a TibiaModel,
    pub subject: &'a Subject,
    /// The base model's knobs (the seed model by default).
    pub base: Knobs,
}

/// Adds the base model's own discretisation error at the prior means to each frequency's and
/// strain's sd, in quadrature: 4/3 of the change when the mesh is halved (Richardson, the element converging as h²).
/// FRF peaks are located to a few 1e-4; a model whose mesh error is larger would otherwise
/// be judged wrong for its mesh, not its physics.
fn add_discretisation_error(problem: &Problem, obs: &mut [Observation]) -> Result<(), DiagnosisError> {
    let b = problem.subject.materials.priors().map(|p| p.mean);
    let f_max = labelling_limit_hz(obs.iter().map(|o| o.mode_hz).fold(0.0, f64::max));
    let coarse = problem.model.assemble(b, &problem.base)?.modes(f_max)?;
    let finer = TibiaModel::new(problem.subject, problem.model.sections.clone(), 2 * problem.model.elements_per_segment);
    let fine = finer.assemble(b, &problem.base)?.modes(f_max)?;
    for o in obs.iter_mut().filter(|o| o.quantity == Quantity::Frequency) {
        if let (Some(c), Some(f)) = (coarse.iter().find(|m| m.label == o.label), fine.iter().find(|m| m.label == o.label)) {
            let e = 4.0 / 3.0 * (c.f_hz - f.f_hz).abs() * o.value / c.f_hz;
            o.model_sd = e;
            o.sd = o.sd.hypot(e);
        }
    }
    // strains likewise, sample by sample
    if obs.iter().any(|o| o.strain.is_some()) {
        let (ic, ifine) = (strain::influence(problem.model, b, &problem.base)?, strain::influence(&finer, b, &problem.base)?);
        for o in obs.iter_mut() {
            if let Some(s) = &o.strain {
                let e = 4.0 / 3.0 * (strain::predict(&ic, s) - strain::predict(&ifine, s)).abs();
                o.model_sd = e;
                o.sd = o.sd.hypot(e);
            }
        }
    }
    Ok(())
}

impl DiagnosableModel for Problem<'_> {
    type Readout = ();
    type Candidate<'a>
        = TibiaCandidate<'a>
    where
        Self: 'a;
    const NAME: &'static str = "tibia";
    const DISCRETISATION_AT_POSTERIOR: bool = false;

    fn observations(&self, data: &Measurements) -> Result<(Vec<Observation>, (), Holdout), DiagnosisError> {
        let (obs, holdout) = observations(self, data)?;
        Ok((obs, (), holdout))
    }

    fn not_applicable(&self, _: &Effect) -> Option<String> {
        None
    }

    fn add_discretisation_error(&self, _: &(), obs: &mut [Observation], _: Option<&[f64]>) -> Result<(), DiagnosisError> {
        add_discretisation_error(self, obs)
    }

    fn candidate<'a>(
        &'a self,
        _: &'a (),
        effect: Option<&'static Effect>,
        obs: &'a [Observation],
        rows: Vec<usize>,
        width: f64,
    ) -> TibiaCandidate<'a> {
        tibia_candidate(self, effect, obs, rows, width)
    }

    /// Two starts, the better posterior kept: the prior means (as the calibration) and the base
    /// model's posterior materials. Neither alone is safe: a strong effect leaves the base
    /// materials far off, and from there G/E has been seen to climb into a local optimum
    /// (lnZ −164 against −34 from the prior), while near a bound the warm start saves the fit.
    fn starts(&self, cf: &TibiaCandidate<'_>, _: Option<&'static Effect>, warm: Option<&[f64]>) -> Vec<Option<Vec<f64>>> {
        let warm_start: Option<Vec<f64>> =
            warm.map(|w| cf.params.iter().enumerate().map(|(k, p)| if k < w.len() { w[k] } else { p.mean.clamp(p.lo, p.hi) }).collect());
        std::iter::once(None).chain(warm_start.map(Some)).collect()
    }

    fn repair(&self, _: &(), effect: Option<&'static Effect>, obs: &[Observation], width: f64, theta: &[f64]) -> Option<Vec<Observation>> {
        repair(self, effect, obs, width, theta)
    }

    /// By mode family and frequency band, frequencies against damping ratios, strains by gauge
    /// (and component) and by gait phase.
    fn groups(&self, _: &(), obs: &[Observation], residuals: &[ResidualEntry]) -> Vec<Group> {
        let mut groups = Vec::new();
        let mut push = |name: String, members: Vec<&ResidualEntry>| groups.extend(group(name, members));
        for fam in [Family::FML, Family::FAP, Family::T, Family::L] {
            push(
                format!("family {}", fam.name()),
                residuals.iter().zip(obs).filter(|(_, o)| o.family() == Some(fam)).map(|(r, _)| r).collect(),
            );
        }
        groups.extend(band_groups(&BANDS, residuals));
        let mut push = |name: String, members: Vec<&ResidualEntry>| groups.extend(group(name, members));
        if obs.iter().any(|o| o.quantity == Quantity::Damping) {
            push("frequencies".into(), residuals.iter().filter(|r| r.quantity == Quantity::Frequency).collect());
            push("damping ratios".into(), residuals.iter().filter(|r| r.quantity == Quantity::Damping).collect());
        }
        for label in strain::series_labels(obs) {
            push(
                format!("gauge {label}"),
                residuals.iter().zip(obs).filter(|(_, o)| o.strain.is_some() && o.label == label).map(|(r, _)| r).collect(),
            );
        }
        for phase in strain::PHASES {
            push(
                format!("gait phase {phase}"),
                residuals.iter().zip(obs).filter(|(_, o)| o.strain.as_ref().is_some_and(|s| s.phase == phase)).map(|(r, _)| r).collect(),
            );
        }
        groups
    }

    /// A mode's region sensitivities through its frequency ([`region_sensitivities`]), a strain
    /// sample's by re-solves ([`strain::region_sensitivities`]).
    fn region_signatures(&self, _: &(), obs: &[Observation], rows: &[usize], theta: &[f64]) -> Result<RegionSignatures, DiagnosisError> {
        let fitted: Vec<Observation> = rows.iter().map(|&i| obs[i].clone()).collect();
        let cf = tibia_candidate(self, None, &fitted, (0..fitted.len()).collect(), 1.0);
        let (b, kn) = cf.split(theta);
        let sys = self.model.assemble(b, &kn)?;
        let ev = cf.evaluate(theta)?;
        let paired: Vec<&LabelledMode> = ev.modes.iter().flatten().collect();
        let (mk, mm) = region_sensitivities(&sys, &paired);
        let samples: Vec<&strain::StrainSample> = fitted.iter().filter_map(|o| o.strain.as_ref()).collect();
        let (ek, em) =
            if samples.is_empty() { (Vec::new(), Vec::new()) } else { strain::region_sensitivities(self.model, b, &kn, &samples)? };
        // each fitted row's sensitivities [region], whitened: a mode's through its frequency, a
        // strain sample's directly
        let (mut sk, mut sm) = (Vec::new(), Vec::new());
        let (mut next_mode, mut next_sample) = (0, 0);
        for o in &fitted {
            if o.strain.is_some() {
                sk.push(ek[next_sample].iter().map(|v| v / o.sd).collect::<Vec<f64>>());
                sm.push(em[next_sample].iter().map(|v| v / o.sd).collect::<Vec<f64>>());
                next_sample += 1;
            } else {
                let d = observe_df(o.quantity, paired[next_mode].f_hz, &kn) / o.sd;
                sk.push(mk[next_mode].iter().map(|v| v * d).collect());
                sm.push(mm[next_mode].iter().map(|v| v * d).collect());
                next_mode += 1;
            }
        }
        let n = fitted.len();
        let per_region = |s: &[Vec<f64>]| -> Vec<DVector<f64>> {
            (0..REGIONS.len()).map(|k| DVector::from_iterator(n, (0..n).map(|i| s[i][k]))).collect()
        };
        Ok(RegionSignatures {
            jacobian: cf.full_jacobian(theta)?,
            stiffness: per_region(&sk),
            mass: per_region(&sm),
            parameters: cf.params,
        })
    }
}

#[cfg(test)]
pub(super) mod tests {
    use super::*;

    /// The default subject and its diagnosable tibia at the seed's discretisation.
    pub(in crate::diagnosis) fn default_model() -> (Subject, TibiaModel) {
        let s = crate::subject::default_subject();
        let bm = BeamModel::build(&s, Default::default()).unwrap();
        let model = TibiaModel::new(&s, bm.sections, 1);
        (s, model)
    }

    #[test]
    fn dispersion_and_damping_closed_forms() {
        // E is quoted at 1 kHz: a 1 kHz mode keeps its frequency; others satisfy the
        // constant-Q fixed point f' = f (f'/1 kHz)^(η/π) to round-off.
        assert!((dispersed(1000.0, 0.05) - 1000.0).abs() < 1e-9);
        let (f, eta) = (2500.0, 0.06);
        let fp = dispersed(f, eta);
        assert!((fp - f * (fp / 1000.0).powf(eta / std::f64::consts::PI)).abs() < 1e-9 * f);
        // viscous flesh: ζ halves when the frequency doubles; bone adds η/2
        let kn = Knobs { flesh_damping: 0.1, bone_loss_factor: 0.04, base_damping: 0.01, ..Default::default() };
        assert!((damping_ratio(2000.0, &kn) - (0.01 + 0.02 + 0.05)).abs() < 1e-15);
        // the damped frequency and the ratio observed together
        let z = damping_ratio(dispersed(f, kn.bone_loss_factor), &kn);
        assert!((observe(Quantity::Damping, f, &kn) - z).abs() < 1e-15);
        assert!((observe(Quantity::Frequency, f, &kn) - dispersed(f, kn.bone_loss_factor) * (1.0 - z * z).sqrt()).abs() < 1e-9);
    }

    #[test]
    fn partial_eigensolver_equals_the_dense_one_on_the_assemblies() {
        // The partial solver against the dense one on each kind of assembly the diagnosis
        // builds: the tibia alone, with supports, with a free (uncoupled: two problems), a
        // loosely and a firmly coupled fibula (eight zero eigenvalues), with a sensor. Eigenvalues below 4 kHz (about the highest the diagnosis labels) to 1e-10
        // relative, the same count (by the Sturm check), each vector the dense one up to sign
        // (|φᵀ M φ_dense| = 1 to 1e-8) where its eigenvalue is simple.
        let (s, model) = default_model();
        let b = s.materials.priors().map(|p| p.mean);
        let settings = [
            Knobs::default(),
            Knobs { knee_support: 2e5, ankle_support: 3e5, flesh_mass: 0.2, ..Default::default() },
            Knobs { ligament: Some(0.0), ..Default::default() },
            Knobs { ligament: Some(50.0), ..Default::default() },
            Knobs { ligament: Some(4e5), sensor: Some((0.004, 7.0)), ..Default::default() },
        ];
        let bound = (2.0 * std::f64::consts::PI * 4000.0f64).powi(2);
        for kn in settings {
            let sys = model.assemble(b, &kn).unwrap();
            let dense = generalized_symmetric(&sys.k, &sys.m).unwrap();
            let part = crate::linalg::lowest_modes_below(&sys.k, &sys.m, bound).unwrap_or_else(|e| panic!("{kn:?}: {e}"));
            let count = dense.values.iter().filter(|&&l| l <= bound).count();
            assert_eq!(part.report.sturm_count, count, "{kn:?}");
            assert_eq!(part.values.len(), count);
            let top = dense.values[dense.values.len() - 1];
            assert!((part.largest - top).abs() <= 1e-6 * top, "largest {} vs {top}", part.largest);
            let mphi = &sys.m * &dense.vectors;
            for i in 0..count {
                let (l, d) = (part.values[i], dense.values[i]);
                if d.abs() < 1e-9 * top {
                    // rigid motions: zero to the dense solver's own round-off
                    assert!(l.abs() < 1e-9 * top, "rigid eigenvalue {l}");
                    continue;
                }
                assert!((l - d).abs() <= 1e-10 * d, "{kn:?} pair {i}: {l} vs {d}");
                let gap =
                    [i.wrapping_sub(1), i + 1].iter().filter_map(|&j| dense.values.get(j)).map(|v| (v - d).abs() / d).fold(1.0, f64::min);
                if gap > 1e-6 {
                    let c = part.vectors.column(i).dot(&mphi.column(i));
                    assert!((c.abs() - 1.0).abs() < 1e-8, "{kn:?} pair {i}: |φᵀMφ_dense| = {}", c.abs());
                }
            }
        }
    }
}
