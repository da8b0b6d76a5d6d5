//! Cross-section properties of each bone material, computed from the section contours.
//!
//! Area, centroid and second moments are exact polygon integrals; the torsion constant comes
//! from the Prandtl stress function solved by FE on the actual contour ([`torsion`]); the
//! Timoshenko shear coefficient follows Cowper's hollow-circle formula as in seed 000 eq. 7.

use serde::{Deserialize, Serialize};

use crate::material::{MaterialId, Materials};
use crate::polygon::{AreaMoments, Polygon};
use crate::subject::{Contours, MaterialSection, Station};

/// How the torsion constant of a material region is obtained.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize, clap::ValueEnum)]
#[serde(rename_all = "kebab-case")]
pub enum TorsionMethod {
    /// Prandtl stress function by 2D FE on the contour (the default).
    #[default]
    PrandtlFe,
    /// K = J, the polar moment: the constant-K/J assumption of the femur studies.
    PolarMoment,
    /// Each contour replaced by the ellipse of equal area and moments, solved in closed form:
    /// a stand-in for the seed's analytic border-curve fits (eq. 5-6).
    EquivalentEllipse,
}

/// How the Timoshenko shear coefficients of the material regions are obtained.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize, clap::ValueEnum)]
#[serde(rename_all = "kebab-case")]
pub enum ShearMethod {
    /// Cowper's hollow-circle formula with the circle of equal area and polar moment (seed 000
    /// eq. 7), the same k in both directions (the default).
    #[default]
    Cowper,
    /// Cowper's definition of k, from the flexure problem solved by FE on each region's own
    /// contours: one k per principal direction.
    SectionFe,
    /// The energy definition of k on each region's own contours, one per principal direction.
    SectionFeEnergy,
    /// The energy definition on the composite cortical + cancellous section at the subject's
    /// prior-mean moduli: the composite shear stiffness S shared by both regions in proportion
    /// to their G·A (k = S / Σ G·A, the same for both). Stations without cancellous bone get the
    /// region value (section-fe-energy).
    CompositeFe,
}

impl ShearMethod {
    /// The default, which reduced-model files leave out.
    pub fn is_cowper(&self) -> bool {
        *self == ShearMethod::Cowper
    }
}

/// Settings of the section analysis.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SectionOptions {
    pub torsion: TorsionMethod,
    pub shear: ShearMethod,
    /// Triangulation edge length as a fraction of the region's size (sqrt of its outer area).
    pub mesh_fraction: f64,
}

impl Default for SectionOptions {
    fn default() -> Self {
        SectionOptions { torsion: TorsionMethod::PrandtlFe, shear: ShearMethod::Cowper, mesh_fraction: 1.0 / 40.0 }
    }
}

/// What the section analysis needs of the two elastic materials (compact, cancellous).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SectionMaterials {
    pub poisson: [f64; 2],
    /// G/E (longitudinal shear modulus over longitudinal Young's modulus).
    pub g_over_e: [f64; 2],
    /// Young's moduli [Pa]; only the composite shear analysis uses them (their ratio).
    pub youngs: [f64; 2],
}

impl SectionMaterials {
    /// A subject's materials at their prior means.
    pub fn of(m: &Materials) -> Self {
        SectionMaterials {
            poisson: [m.compact.poisson, m.cancellous.poisson],
            g_over_e: [m.compact.g_over_e, m.cancellous.g_over_e],
            youngs: [m.compact.youngs_modulus.mean, m.cancellous.youngs_modulus.mean],
        }
    }

    fn elastic(&self, q: usize, e: f64) -> super::Elastic {
        super::Elastic { e, g: self.g_over_e[q] * e, nu: self.poisson[q] }
    }
}

/// The properties of the three materials at one station (None where a material is absent).
#[derive(Clone, Debug, PartialEq)]
pub struct StationSection {
    pub y: f64,
    pub materials: [Option<MaterialSection>; 3],
}

impl StationSection {
    pub fn get(&self, m: MaterialId) -> Option<&MaterialSection> {
        self.materials[m as usize].as_ref()
    }
}

/// A section analysis that failed, with the station and material.
#[derive(Debug, thiserror::Error)]
#[error("stations[{station}].{material}: {reason}")]
pub struct SectionError {
    pub station: usize,
    pub material: &'static str,
    pub reason: String,
}

/// Principal second moments and axis angle of a material region.
///
/// The local axes are `e2 = cos(a) Z + sin(a) X` and `e3 = cos(a) X - sin(a) Z` with `a` in
/// [-pi/4, pi/4] (e2 is the principal axis nearest to medio-lateral). `i33 = ∫s2² dA` governs
/// bending with displacement along e2, `i22 = ∫s3² dA` bending with displacement along e3.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Principal {
    pub angle: f64,
    pub i22: f64,
    pub i33: f64,
}

impl MaterialSection {
    /// Principal moments and angle.
    pub fn principal(&self) -> Principal {
        let (xx, zz, xz) = (self.ixx, self.izz, self.ixz);
        let mut a = 0.5 * (2.0 * xz).atan2(zz - xx);
        let quarter = std::f64::consts::FRAC_PI_4;
        if a > quarter + 1e-12 {
            a -= 2.0 * quarter;
        } else if a < -quarter - 1e-12 {
            a += 2.0 * quarter;
        }
        let (s, c) = a.sin_cos();
        Principal { angle: a, i33: c * c * zz + s * s * xx + 2.0 * s * c * xz, i22: c * c * xx + s * s * zz - 2.0 * s * c * xz }
    }

    /// Polar moment about the centroid.
    pub fn polar(&self) -> f64 {
        self.ixx + self.izz
    }

    /// Weighted mean of several sections' properties (tensors averaged, so angles need no
    /// unwrapping).
    pub fn weighted_mean(parts: &[(f64, &MaterialSection)]) -> MaterialSection {
        let w: f64 = parts.iter().map(|p| p.0).sum();
        let mut m = MaterialSection::default();
        if parts.iter().any(|(_, s)| s.shear_coefficients.is_some()) {
            let mut k = [0.0; 2];
            for (wi, s) in parts {
                let ks = s.shear_coefficients.unwrap_or([s.shear_coefficient; 2]);
                k[0] += wi / w * ks[0];
                k[1] += wi / w * ks[1];
            }
            m.shear_coefficients = Some(k);
        }
        for (wi, s) in parts {
            let f = wi / w;
            m.area += f * s.area;
            m.centroid[0] += f * s.centroid[0];
            m.centroid[1] += f * s.centroid[1];
            m.ixx += f * s.ixx;
            m.izz += f * s.izz;
            m.ixz += f * s.ixz;
            m.torsion_constant += f * s.torsion_constant;
            m.shear_coefficient += f * s.shear_coefficient;
        }
        m
    }
}

/// Cowper's (1966) shear coefficient of a hollow circle, with the diameter ratio squared
/// recovered from area and polar moment as in seed 000 eq. 7b: m² = (1 - t)/(1 + t),
/// t = A²/(2πJ). Limits: 0.886 solid (ν = 0.3), 0.531 thin-walled.
///
/// # Example
/// ```
/// use tibiafmu::section::cowper_shear_coefficient;
/// let (r, pi) = (0.01_f64, std::f64::consts::PI);
/// let k = cowper_shear_coefficient(pi * r * r, pi * r.powi(4) / 2.0, 0.3);
/// assert!((k - 6.0 * 1.3 / 8.8).abs() < 1e-12); // solid circle: 6(1+ν)/(7+6ν)
/// ```
pub fn cowper_shear_coefficient(area: f64, polar: f64, nu: f64) -> f64 {
    let t = (area * area / (2.0 * std::f64::consts::PI * polar)).min(1.0);
    let m2 = ((1.0 - t) / (1.0 + t)).max(0.0);
    let p = (1.0 + m2) * (1.0 + m2);
    6.0 * (1.0 + nu) * p / ((7.0 + 6.0 * nu) * p + (20.0 + 12.0 * nu) * m2)
}

fn perimeter(p: &Polygon) -> f64 {
    let n = p.len();
    (0..n)
        .map(|i| {
            let (a, b) = (p.0[i], p.0[(i + 1) % n]);
            ((b[0] - a[0]).powi(2) + (b[1] - a[1]).powi(2)).sqrt()
        })
        .sum()
}

/// Edge length of the section meshes: a fraction of the section size, and at most half the mean
/// wall thickness so thin cortices get at least two elements across.
fn target_edge(outer: &Polygon, hole: Option<&Polygon>, area: f64, opts: &SectionOptions) -> f64 {
    let size = outer.moments().a.sqrt();
    let wall = hole.map_or(f64::INFINITY, |h| 2.0 * area / (perimeter(outer) + perimeter(h)));
    (size * opts.mesh_fraction).min(0.5 * wall)
}

/// `elastic`: (material index, materials) for the elastic regions, None for marrow.
fn region_section(
    outer: &Polygon,
    hole: Option<&Polygon>,
    elastic: Option<(usize, &SectionMaterials)>,
    opts: &SectionOptions,
) -> Result<Option<MaterialSection>, String> {
    let mut m: AreaMoments = outer.moments();
    if let Some(h) = hole {
        m = m.minus(&h.moments());
    }
    // A region thinner than the digitising precision carries nothing.
    if m.a <= 1e-9 * outer.moments().a {
        return Ok(None);
    }
    let (ixx, izz, ixz) = m.central();
    let mut s = MaterialSection { area: m.a, centroid: m.centroid(), ixx, izz, ixz, ..Default::default() };
    if let Some((q, mats)) = elastic {
        let h = target_edge(outer, hole, s.area, opts);
        s.shear_coefficient = cowper_shear_coefficient(s.area, s.polar(), mats.poisson[q]);
        if matches!(opts.shear, ShearMethod::SectionFe | ShearMethod::SectionFeEnergy | ShearMethod::CompositeFe) {
            let r = super::region_shear(outer, hole, mats.elastic(q, 1.0), s.principal().angle, h)
                .map_err(|e| format!("shear analysis failed: {e}"))?;
            let k = if opts.shear == ShearMethod::SectionFe { r.cowper } else { r.energy };
            s.shear_coefficient = 0.5 * (k[0] + k[1]);
            s.shear_coefficients = Some(k);
        }
        s.torsion_constant = match opts.torsion {
            TorsionMethod::PrandtlFe => {
                super::prandtl_torsion(outer, hole, h).map_err(|e| format!("torsion analysis failed: {e}"))?.torsion_constant
            }
            TorsionMethod::PolarMoment => super::polar_moment_approximation(outer, hole),
            TorsionMethod::EquivalentEllipse => super::equivalent_ellipse_approximation(outer, hole),
        };
    }
    Ok(Some(s))
}

/// Properties of compact, cancellous and marrow regions of one contour set.
pub fn from_contours(
    c: &Contours,
    mats: &SectionMaterials,
    opts: &SectionOptions,
) -> Result<[Option<MaterialSection>; 3], (MaterialId, String)> {
    let mut compact = region_section(&c.periosteal, c.endosteal.as_ref(), Some((0, mats)), opts).map_err(|e| (MaterialId::Compact, e))?;
    let (mut cancellous, marrow) = match (&c.endosteal, &c.marrow) {
        (None, _) => (None, None),
        (Some(e), None) => (region_section(e, None, Some((1, mats)), opts).map_err(|r| (MaterialId::Cancellous, r))?, None),
        (Some(e), Some(mw)) => {
            let canc =
                if e == mw { None } else { region_section(e, Some(mw), Some((1, mats)), opts).map_err(|r| (MaterialId::Cancellous, r))? };
            (canc, region_section(mw, None, None, opts).map_err(|r| (MaterialId::Marrow, r))?)
        }
    };
    if let (ShearMethod::CompositeFe, Some(canc), Some(comp), Some(endo)) =
        (opts.shear, cancellous.as_mut(), compact.as_mut(), &c.endosteal)
    {
        let hole = c.marrow.as_ref();
        let h = target_edge(&c.periosteal, Some(endo), comp.area, opts);
        let materials = [mats.elastic(0, mats.youngs[0]), mats.elastic(1, mats.youngs[1])];
        let f = super::composite_flexure(&c.periosteal, endo, hole, materials, h)
            .map_err(|e| (MaterialId::Compact, format!("composite shear analysis failed: {e}")))?;
        for s in [comp, canc] {
            let [e2, e3] = super::principal_directions(s.principal().angle);
            let k = [f.energy_coefficient(e2), f.energy_coefficient(e3)];
            s.shear_coefficient = 0.5 * (k[0] + k[1]);
            s.shear_coefficients = Some(k);
        }
    }
    Ok([compact, cancellous, marrow])
}

/// Section properties at every station of a subject.
///
/// Stations are independent, so they are analysed in parallel.
pub fn analyse_stations(stations: &[Station], mats: &SectionMaterials, opts: &SectionOptions) -> Result<Vec<StationSection>, SectionError> {
    use rayon::prelude::*;
    stations
        .par_iter()
        .enumerate()
        .map(|(i, st)| {
            let materials = match (&st.contours, &st.properties) {
                (Some(c), _) => {
                    from_contours(c, mats, opts).map_err(|(m, reason)| SectionError { station: i, material: m.name(), reason })?
                }
                (None, Some(p)) => [Some(p.compact), p.cancellous, p.marrow],
                (None, None) => return Err(SectionError { station: i, material: "contours", reason: "station has no geometry".into() }),
            };
            Ok(StationSection { y: st.y, materials })
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::polygon::ellipse;

    #[test]
    fn cowper_limits() {
        // Cowper (1966): solid circle 6(1+ν)/(7+6ν) = 0.886 at ν = 0.3; thin tube 2(1+ν)/(4+3ν) = 0.531.
        let r: f64 = 0.01;
        let solid = cowper_shear_coefficient(std::f64::consts::PI * r * r, std::f64::consts::PI * r.powi(4) / 2.0, 0.3);
        assert!((solid - 7.8 / 8.8).abs() < 1e-12, "{solid}");
        let (ro, ri): (f64, f64) = (0.01, 0.00999);
        let a = std::f64::consts::PI * (ro * ro - ri * ri);
        let j = std::f64::consts::PI * (ro.powi(4) - ri.powi(4)) / 2.0;
        let thin = cowper_shear_coefficient(a, j, 0.3);
        assert!((thin - 2.6 / 4.9).abs() < 1e-4, "{thin}"); // m = 0.999, not exactly 1
    }

    #[test]
    fn section_fe_shear_reduces_to_cowper_on_a_circular_tube() {
        // Concentric circular tube with an isotropic G/E: the section FE under Cowper's
        // definition is the default's closed form (1e-3, the FE and 256-gon error); the energy
        // definition gives less for a tube (Cowper 0.58, energy 0.55 at m = 0.6, measured in
        // shear.rs). A flattened tube (2:1 ellipses) gets a lower k for shear along its short
        // axis than along its long one, which the equal-area-and-J circle cannot tell apart.
        use crate::subject::Contours;
        let nu = 0.3;
        let mats = SectionMaterials { poisson: [nu; 2], g_over_e: [1.0 / (2.0 * (1.0 + nu)); 2], youngs: [20e9, 0.27e9] };
        let (ro, ri) = (0.012, 0.0072);
        let c = Contours { periosteal: ellipse(ro, ro, [0.0, 0.0], 256), endosteal: Some(ellipse(ri, ri, [0.0, 0.0], 256)), marrow: None };
        let run = |c: &Contours, shear| from_contours(c, &mats, &SectionOptions { shear, ..Default::default() }).unwrap();
        let cowper = run(&c, ShearMethod::Cowper)[0].unwrap();
        let fe = run(&c, ShearMethod::SectionFe)[0].unwrap();
        assert!(cowper.shear_coefficients.is_none());
        for k in fe.shear_coefficients.unwrap() {
            assert!((k / cowper.shear_coefficient - 1.0).abs() < 1e-3, "{k} vs {}", cowper.shear_coefficient);
        }
        let flat = Contours {
            periosteal: ellipse(0.5 * ro, ro, [0.0, 0.0], 256),
            endosteal: Some(ellipse(0.5 * ri, ri, [0.0, 0.0], 256)),
            marrow: None,
        };
        let f = run(&flat, ShearMethod::SectionFe)[0].unwrap();
        let p = f.principal();
        let k = f.shear_coefficients.unwrap();
        // e2 is the z axis here (angle 0), the long axis: shear along it is the stiffer
        assert!(p.angle.abs() < 1e-9 && k[0] > 1.2 * k[1], "{k:?}");
        // the composite section with the cancellous core: both regions get one k, S / Σ G·A, read
        // in each region's principal frame (arbitrary for circles, where S is isotropic to 1e-5)
        let comp = run(&c, ShearMethod::CompositeFe);
        let (kc, kk) = (comp[0].unwrap().shear_coefficients.unwrap(), comp[1].unwrap().shear_coefficients.unwrap());
        assert!((kc[0] / kk[0] - 1.0).abs() < 1e-4 && kc[0] > 0.0 && kc[0] < 1.0, "{kc:?} {kk:?}");
    }

    #[test]
    fn principal_axes_of_rotated_ellipse() {
        // An ellipse with semi-axes 2 (along its own axis u) and 1, rotated so u makes 30° with Z
        // toward X: the principal angle is 30°, i33 = π a³b/4 about the axis normal to e2.
        let (a, b) = (0.02, 0.01);
        let t = 30f64.to_radians();
        let e = ellipse(b, a, [0.0, 0.0], 720); // semi-axis a along z before rotation
        let rot = Polygon(e.0.iter().map(|p| [p[0] * t.cos() + p[1] * t.sin(), -p[0] * t.sin() + p[1] * t.cos()]).collect());
        let m = rot.moments();
        let (ixx, izz, ixz) = m.central();
        let s = MaterialSection { area: m.a, ixx, izz, ixz, ..Default::default() };
        let p = s.principal();
        assert!((p.angle - t).abs() < 1e-9, "angle {}", p.angle.to_degrees());
        let i33 = std::f64::consts::PI * a.powi(3) * b / 4.0;
        assert!((p.i33 / i33 - 1.0).abs() < 1e-4); // polygon of 720 sides: area error ~ 1e-5
    }
}
