//! The tibia as a straight, twisted, non-uniform Timoshenko beam (seed 000 section 3).
//!
//! One element per pair of adjacent stations (optionally subdivided), its properties the mean
//! of the two bounding sections. Each material contributes its own element matrices in its own
//! principal axes, summed per element. Stiffness is kept per elastic material at unit Young's
//! modulus and mass per material at unit density, so `K = Σ E_q K̂_q`, `M = Σ ρ_r M̂_r` exactly:
//! calibration changes values without rebuilding anything, and `∂K/∂E_q = K̂_q` (seed A7).
//!
//! Global DOFs per node: `ux uy uz θx θy θz` (body frame: X anterior, Y up the long axis,
//! Z right), node `i` at `(0, y_i, 0)`.

use nalgebra::{DMatrix, Matrix3};
use serde::{Deserialize, Serialize};

use crate::beam::{local_mass, local_stiffness, Inertias, Mat12, Rigidities, StiffnessParts};
use crate::material::{MaterialId, MaterialValues};
use crate::section::{analyse_stations, SectionError, SectionMaterials, SectionOptions, StationSection};
use crate::subject::{MaterialSection, Subject};

/// The simplifications of seed 000 section 5, each switched on alone.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Serialize, Deserialize, clap::ValueEnum)]
#[serde(rename_all = "lowercase")]
pub enum Variant {
    /// (a) neglect the stiffness of cancellous bone (its mass stays).
    A,
    /// (b) neglect the mass of bone marrow.
    B,
    /// (c) neglect the twist of the principal planes (one mean angle for all elements).
    C,
    /// (d) neglect shear deformation (Euler–Bernoulli bending).
    D,
    /// (e) neglect rotary inertia in flexure (torsional inertia stays).
    E,
    /// (f) uniform Timoshenko beam with the mid-shaft section.
    F,
    /// (g) uniform beam averaged over the middle 3/5 of the shaft plus a lumped mass at the
    /// proximal end equal to the cancellous bone of the proximal fifth.
    G,
}

impl Variant {
    pub const ALL: [Variant; 7] = [Variant::A, Variant::B, Variant::C, Variant::D, Variant::E, Variant::F, Variant::G];
    pub fn letter(self) -> &'static str {
        ["a", "b", "c", "d", "e", "f", "g"][self as usize]
    }
    pub fn description(self) -> &'static str {
        match self {
            Variant::A => "neglect cancellous bone stiffness",
            Variant::B => "neglect bone marrow mass",
            Variant::C => "neglect twist of principal planes",
            Variant::D => "neglect shear deformation in flexure",
            Variant::E => "neglect rotary inertia in flexure",
            Variant::F => "uniform Timoshenko beam, mid-shaft section",
            Variant::G => "uniform beam averaged over middle 3/5 of shaft + proximal lumped mass",
        }
    }
}

/// Which physical effects the beam model includes (all on for the full model of seed 000).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Physics {
    pub cancellous_stiffness: bool,
    pub marrow_mass: bool,
    /// Each element in its own principal axes; off: one mean angle for all.
    pub twist: bool,
    /// Timoshenko shear deformation; off: Euler–Bernoulli bending.
    pub shear_deformation: bool,
    /// Rotary inertia of the sections in flexure (torsional inertia always stays).
    pub rotary_inertia: bool,
}

impl Default for Physics {
    fn default() -> Self {
        Physics { cancellous_stiffness: true, marrow_mass: true, twist: true, shear_deformation: true, rotary_inertia: true }
    }
}

/// How element sections are taken from the stations.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum Uniformity {
    /// Each element from its two bounding stations.
    #[default]
    AsMeasured,
    /// Every element with the station nearest mid-length (variant f).
    MidShaft,
    /// Every element with the mean over the middle 3/5, plus the proximal fifth's
    /// cancellous mass lumped at the knee end (variant g).
    MiddleAverageWithProximalMass,
}

/// How the beam model is built.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ModelOptions {
    pub physics: Physics,
    pub uniformity: Uniformity,
    /// Elements per station interval (1 = the seed's discretisation).
    pub elements_per_segment: usize,
    pub section: SectionOptions,
    /// Continuous strengths of modelled physics (all 1 for the seed's model): what the gap
    /// diagnosis tunes when it asks whether the model has too much or too little of one.
    pub scales: PhysicsScales,
}

/// Multipliers on physics the beam already models. Each is 1 in the seed's model and 0 where
/// the corresponding [`Physics`] switch would remove the effect.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PhysicsScales {
    /// Factor on the shear compliance `1/kGA` (0: Euler–Bernoulli).
    pub shear_compliance: f64,
    /// Factor on the flexural rotary inertia `ρI`.
    pub rotary_inertia: f64,
    /// Factor on each section's principal angle about the length-weighted mean angle
    /// (0: untwisted, variant c).
    pub twist: f64,
}

impl Default for PhysicsScales {
    fn default() -> Self {
        PhysicsScales { shear_compliance: 1.0, rotary_inertia: 1.0, twist: 1.0 }
    }
}

impl Default for ModelOptions {
    fn default() -> Self {
        ModelOptions {
            physics: Physics::default(),
            uniformity: Uniformity::default(),
            elements_per_segment: 1,
            section: SectionOptions::default(),
            scales: PhysicsScales::default(),
        }
    }
}

impl ModelOptions {
    /// These options with one of the seed's simplifications switched on.
    pub fn with_variant(mut self, v: Option<Variant>) -> Self {
        let p = &mut self.physics;
        match v {
            None => {}
            Some(Variant::A) => p.cancellous_stiffness = false,
            Some(Variant::B) => p.marrow_mass = false,
            Some(Variant::C) => p.twist = false,
            Some(Variant::D) => p.shear_deformation = false,
            Some(Variant::E) => p.rotary_inertia = false,
            Some(Variant::F) => self.uniformity = Uniformity::MidShaft,
            Some(Variant::G) => self.uniformity = Uniformity::MiddleAverageWithProximalMass,
        }
        self
    }
}

/// One material's share of an element, kept for energy bookkeeping.
#[derive(Clone, Debug)]
pub struct MaterialElement {
    pub material: MaterialId,
    /// Principal-axis angle (see [`crate::section::Principal`]).
    pub angle: f64,
    /// Local stiffness parts at unit Young's modulus.
    pub stiffness: StiffnessParts,
}

#[derive(Clone, Debug)]
pub struct BeamElement {
    pub nodes: [usize; 2],
    pub length: f64,
    /// Elastic materials' parts (compact, then cancellous if present and stiff).
    pub parts: Vec<MaterialElement>,
    /// The compact bone's section of this element, whose principal frame (`frame_angle`)
    /// and shear coupling `shape_c = 6EI/kGA` per plane define the displacement field used
    /// for mass and strain recovery.
    pub compact: MaterialSection,
    pub frame_angle: f64,
    pub shape_c: [f64; 2],
}

/// Assembled beam model of a tibia.
pub struct BeamModel {
    pub node_y: Vec<f64>,
    pub elements: Vec<BeamElement>,
    /// Stiffness per elastic material at unit E: compact, cancellous.
    pub k_unit: [DMatrix<f64>; 2],
    /// Mass per material at unit density: compact, cancellous, marrow.
    pub m_unit: [DMatrix<f64>; 3],
    pub sections: Vec<StationSection>,
    pub options: ModelOptions,
}

/// Why a beam model could not be built.
#[derive(Debug, thiserror::Error)]
pub enum ModelError {
    #[error(transparent)]
    Section(#[from] SectionError),
    #[error("{0}")]
    Geometry(String),
}

/// Rotation from global to local axes: rows e1 = Y, e2 = sin(a) X + cos(a) Z, e3 = cos(a) X - sin(a) Z.
pub fn local_axes(angle: f64) -> Matrix3<f64> {
    let (s, c) = angle.sin_cos();
    Matrix3::new(0.0, 1.0, 0.0, s, 0.0, c, c, 0.0, -s)
}

/// The element transformation `blockdiag(r, r, r, r)`: global to local DOFs of a 2-node element.
pub fn transform(r: &Matrix3<f64>) -> Mat12 {
    let mut t = Mat12::zeros();
    for b in 0..4 {
        t.fixed_view_mut::<3, 3>(3 * b, 3 * b).copy_from(r);
    }
    t
}

/// Second moments (i33, i22) of a section in the frame of angle `a` (products dropped).
fn moments_in_frame(s: &MaterialSection, a: f64) -> (f64, f64) {
    let (sn, c) = a.sin_cos();
    (c * c * s.izz + sn * sn * s.ixx + 2.0 * sn * c * s.ixz, c * c * s.ixx + sn * sn * s.izz - 2.0 * sn * c * s.ixz)
}

/// Element section of one material: mean of the two bounding stations; a material present at
/// one end only enters with half its properties (it tapers out within the element).
fn average_pair(a: Option<&MaterialSection>, b: Option<&MaterialSection>) -> Option<MaterialSection> {
    match (a, b) {
        (Some(a), Some(b)) => Some(MaterialSection::weighted_mean(&[(1.0, a), (1.0, b)])),
        (Some(s), None) | (None, Some(s)) => {
            let mut h = *s;
            h.area *= 0.5;
            h.ixx *= 0.5;
            h.izz *= 0.5;
            h.ixz *= 0.5;
            h.torsion_constant *= 0.5;
            Some(h)
        }
        (None, None) => None,
    }
}

type ElementSections = [Option<MaterialSection>; 3];

/// k·(G/E)·A per principal direction (e2, e3) at unit E, divided by the shear-compliance scale.
fn shear_rigidity(s: &MaterialSection, g_over_e: f64, compliance_scale: f64) -> [f64; 2] {
    s.shear_coefficients.unwrap_or([s.shear_coefficient; 2]).map(|k| k * g_over_e * s.area / compliance_scale.max(f64::MIN_POSITIVE))
}

impl BeamModel {
    /// Builds the model of a subject.
    pub fn build(subject: &Subject, options: ModelOptions) -> Result<BeamModel, ModelError> {
        let sections = analyse_stations(&subject.stations, &SectionMaterials::of(&subject.materials), &options.section)?;
        let g_over_e = [subject.materials.compact.g_over_e, subject.materials.cancellous.g_over_e];
        Self::from_sections(sections, g_over_e, options)
    }

    /// Builds the model from analysed sections.
    pub fn from_sections(sections: Vec<StationSection>, g_over_e: [f64; 2], options: ModelOptions) -> Result<BeamModel, ModelError> {
        let nseg = sections.len() - 1;
        let sub = options.elements_per_segment.max(1);
        let mut seg: Vec<ElementSections> =
            (0..nseg).map(|i| MaterialId::ALL.map(|m| average_pair(sections[i].get(m), sections[i + 1].get(m)))).collect();
        if seg.iter().any(|s| s[0].is_none()) {
            return Err(ModelError::Geometry("every element needs compact bone".into()));
        }
        let y0 = sections[0].y;
        let length = sections[nseg].y - y0;
        let mut lumped_cancellous = 0.0;
        match options.uniformity {
            Uniformity::MidShaft => {
                let mid = y0 + 0.5 * length;
                let i = (0..sections.len()).min_by(|&a, &b| (sections[a].y - mid).abs().total_cmp(&(sections[b].y - mid).abs())).unwrap();
                let s = sections[i].materials;
                seg.iter_mut().for_each(|e| *e = s);
            }
            Uniformity::MiddleAverageWithProximalMass => {
                let (lo, hi) = (y0 + 0.2 * length, y0 + 0.8 * length);
                let mean: ElementSections = MaterialId::ALL.map(|m| {
                    let parts: Vec<(f64, MaterialSection)> = (0..nseg)
                        .filter(|&i| sections[i].y >= lo - 1e-12 && sections[i + 1].y <= hi + 1e-12)
                        .map(|i| (sections[i + 1].y - sections[i].y, seg[i][m as usize].unwrap_or_default()))
                        .collect();
                    let refs: Vec<(f64, &MaterialSection)> = parts.iter().map(|(w, s)| (*w, s)).collect();
                    let s = MaterialSection::weighted_mean(&refs);
                    (s.area > 0.0).then_some(s)
                });
                if mean[0].is_none() {
                    return Err(ModelError::Geometry("variant g: no stations in the middle 3/5".into()));
                }
                // cancellous volume of the proximal fifth, lumped at the knee end
                lumped_cancellous = (0..nseg)
                    .filter(|&i| sections[i].y >= hi - 1e-12)
                    .map(|i| seg[i][1].map_or(0.0, |s| s.area) * (sections[i + 1].y - sections[i].y))
                    .sum();
                seg.iter_mut().for_each(|e| *e = mean);
            }
            Uniformity::AsMeasured => {}
        }
        let ph = options.physics;
        let sc = options.scales;
        let twist = if ph.twist { sc.twist } else { 0.0 };
        // Length- and area-weighted mean principal angle: the axis the twist is scaled about.
        let mean_angle = {
            let (mut w, mut a) = (0.0, 0.0);
            for (i, s) in seg.iter().enumerate() {
                let c = s[0].as_ref().unwrap();
                let l = sections[i + 1].y - sections[i].y;
                w += c.area * l;
                a += c.area * l * c.principal().angle;
            }
            a / w
        };
        let scaled_angle = |angle: f64| mean_angle + twist * (angle - mean_angle);

        let mut node_y = vec![y0];
        for i in 0..nseg {
            let (ya, yb) = (sections[i].y, sections[i + 1].y);
            for k in 1..=sub {
                node_y.push(ya + (yb - ya) * k as f64 / sub as f64);
            }
        }
        let ndof = 6 * node_y.len();
        let mut k_unit = [DMatrix::zeros(ndof, ndof), DMatrix::zeros(ndof, ndof)];
        let mut m_unit = [DMatrix::zeros(ndof, ndof), DMatrix::zeros(ndof, ndof), DMatrix::zeros(ndof, ndof)];
        let mut elements = Vec::with_capacity(nseg * sub);
        let shear = if ph.shear_deformation { sc.shear_compliance } else { 0.0 };
        let no_shear = shear == 0.0;
        let rotary = if ph.rotary_inertia { sc.rotary_inertia } else { 0.0 };
        let skip_cancellous_k = !ph.cancellous_stiffness;
        let skip_marrow_m = !ph.marrow_mass;

        for (i, s) in seg.iter().enumerate() {
            let compact = s[0].as_ref().unwrap();
            let frame = scaled_angle(compact.principal().angle);
            let (c33, c22) = moments_in_frame(compact, frame);
            let kga_c = shear_rigidity(compact, g_over_e[0], shear);
            let shape_c = if no_shear { [0.0, 0.0] } else { [6.0 * c33 / kga_c[0], 6.0 * c22 / kga_c[1]] };
            for e in 0..sub {
                let n0 = i * sub + e;
                let l = node_y[n0 + 1] - node_y[n0];
                let dofs: Vec<usize> = (6 * n0..6 * n0 + 12).collect();
                let mut parts = Vec::new();
                for (q, sec) in s.iter().enumerate().take(2) {
                    let Some(sec) = sec else { continue };
                    if q == 1 && skip_cancellous_k {
                        continue;
                    }
                    let p = sec.principal();
                    let angle = scaled_angle(p.angle);
                    let (i33, i22) = moments_in_frame(sec, angle);
                    let r = Rigidities {
                        ea: sec.area,
                        gk: g_over_e[q] * sec.torsion_constant,
                        ei: [i33, i22],
                        kga: (!no_shear).then_some(shear_rigidity(sec, g_over_e[q], shear)),
                    };
                    let parts_l = local_stiffness(l, &r);
                    let t = transform(&local_axes(angle));
                    let kg = t.transpose() * parts_l.total() * t;
                    add(&mut k_unit[q], &dofs, &kg);
                    parts.push(MaterialElement { material: MaterialId::ALL[q], angle, stiffness: parts_l });
                }
                let t = transform(&local_axes(frame));
                for (r, sec) in s.iter().enumerate() {
                    let Some(sec) = sec else { continue };
                    if r == 2 && skip_marrow_m {
                        continue;
                    }
                    let (i33, i22) = moments_in_frame(sec, frame);
                    let inert = Inertias { rho_a: sec.area, rho_i: [rotary * i33, rotary * i22], rho_ip: i33 + i22 };
                    let mg = t.transpose() * local_mass(l, &inert, shape_c) * t;
                    add(&mut m_unit[r], &dofs, &mg);
                }
                elements.push(BeamElement { nodes: [n0, n0 + 1], length: l, parts, compact: *compact, frame_angle: frame, shape_c });
            }
        }
        if lumped_cancellous > 0.0 {
            let n = node_y.len() - 1;
            for d in 0..3 {
                m_unit[1][(6 * n + d, 6 * n + d)] += lumped_cancellous;
            }
        }
        Ok(BeamModel { node_y, elements, k_unit, m_unit, sections, options })
    }

    pub fn ndof(&self) -> usize {
        6 * self.node_y.len()
    }

    /// The node at station `i` of the subject.
    pub fn station_node(&self, i: usize) -> usize {
        i * self.options.elements_per_segment.max(1)
    }

    /// Rigid-body modes about the body origin as columns (6N × 6): translations along X, Y, Z,
    /// then small rotations about X, Y, Z (`u = θ × r`, nodes at `(0, y, 0)`).
    pub fn rigid_body_modes(&self) -> DMatrix<f64> {
        let mut r = DMatrix::zeros(self.ndof(), 6);
        for (n, &y) in self.node_y.iter().enumerate() {
            let d = 6 * n;
            for k in 0..3 {
                r[(d + k, k)] = 1.0;
                r[(d + 3 + k, 3 + k)] = 1.0;
            }
            // θ × (0, y, 0): θx → uz = θx y; θz → ux = −θz y
            r[(d + 2, 3)] = y;
            r[(d, 5)] = -y;
        }
        r
    }

    /// `K = E1 K̂1 + E2 K̂2`.
    pub fn stiffness(&self, v: &MaterialValues) -> DMatrix<f64> {
        &self.k_unit[0] * v.e[0] + &self.k_unit[1] * v.e[1]
    }

    /// `M = ρ1 M̂1 + ρ2 M̂2 + ρ3 M̂3`.
    pub fn mass(&self, v: &MaterialValues) -> DMatrix<f64> {
        &self.m_unit[0] * v.rho[0] + &self.m_unit[1] * v.rho[1] + &self.m_unit[2] * v.rho[2]
    }

    /// Total mass [kg].
    pub fn total_mass(&self, v: &MaterialValues) -> f64 {
        // Rigid translation along Y: uᵀ M u is the total mass.
        let m = self.mass(v);
        let n = self.node_y.len();
        let mut s = 0.0;
        for a in 0..n {
            for b in 0..n {
                s += m[(6 * a + 1, 6 * b + 1)];
            }
        }
        s
    }
}

fn add(g: &mut DMatrix<f64>, dofs: &[usize], k: &Mat12) {
    for (i, &di) in dofs.iter().enumerate() {
        for (j, &dj) in dofs.iter().enumerate() {
            g[(di, dj)] += k[(i, j)];
        }
    }
}
