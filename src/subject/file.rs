//! The subject file: one person's tibia as section contours along the long axis, its
//! materials with priors, joint centres and instrument sites.
//!
//! Loading checks every field and names the one at fault (`stations[12].contours.periosteal:
//! polygon is self-intersecting (edges 3 and 7)`); nothing downstream panics on a file that
//! passed [`Subject::validate`]. Values must also be physically possible, within the ranges
//! of [`crate::subject::physical_range`] (densities, moduli, how far a section reaches from
//! the axis, the bone's length, where the joints are).

use std::path::Path;

use serde::{Deserialize, Serialize};

use crate::material::{Materials, Prior};
use crate::polygon::Polygon;
use crate::subject::physical_range::{self as range, PhysicalRange};

/// The `format` tag every subject file carries.
pub const SUBJECT_FORMAT: &str = "tibiafmu-subject";
/// The subject file version this build reads and writes.
pub const SUBJECT_VERSION: u32 = 1;

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Subject {
    pub format: String,
    pub version: u32,
    pub id: String,
    pub side: Side,
    #[serde(default, skip_serializing_if = "String::is_empty")]
    pub description: String,
    /// Where the geometry and material values come from.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub sources: Vec<String>,
    pub materials: Materials,
    /// Cross-sections from the ankle end (smallest y) to the knee end, strictly increasing y.
    pub stations: Vec<Station>,
    pub joints: Joints,
    #[serde(default)]
    pub gauges: Vec<Gauge>,
    #[serde(default)]
    pub accelerometers: Vec<Accelerometer>,
    /// The lower leg around the tibia (fibula, skin, tissue densities; seed 001), optional.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub leg: Option<crate::subject::LegGeometry>,
}

#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Side {
    Left,
    Right,
}

impl Side {
    /// Sign of the medial direction along +Z (Z points to the subject's right).
    pub fn medial_z(self) -> f64 {
        match self {
            Side::Right => -1.0,
            Side::Left => 1.0,
        }
    }
}

/// One cross-section, normal to the long axis at height `y` [m] above the ankle joint centre.
/// Give either `contours` or precomputed `properties`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Station {
    pub y: f64,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub contours: Option<Contours>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub properties: Option<PrecomputedSection>,
}

/// Border curves of a section, `[x, z]` in metres (x anterior, z right), relative to the
/// long axis. Compact bone lies between `periosteal` and `endosteal`, cancellous bone between
/// `endosteal` and `marrow`, marrow inside `marrow`. Without `endosteal` the section is solid
/// compact bone; without `marrow` the whole endosteal interior is cancellous; a `marrow`
/// equal to `endosteal` means no cancellous bone.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Contours {
    pub periosteal: Polygon,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub endosteal: Option<Polygon>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub marrow: Option<Polygon>,
}

/// Section properties for users who have them from their own CAD or imaging software.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PrecomputedSection {
    pub compact: MaterialSection,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub cancellous: Option<MaterialSection>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub marrow: Option<MaterialSection>,
    /// Surface points at which gauges or sensors may sit are not derivable without contours;
    /// the outer contour may still be given for them.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub periosteal: Option<Polygon>,
}

/// Geometric properties of one material's region in a section.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct MaterialSection {
    /// Area [m^2].
    pub area: f64,
    /// Centroid `[x, z]` [m].
    pub centroid: [f64; 2],
    /// Second moments about the centroid [m^4]: ∫x² dA, ∫z² dA, ∫xz dA.
    pub ixx: f64,
    pub izz: f64,
    pub ixz: f64,
    /// Saint-Venant torsion constant [m^4] (0 for marrow).
    #[serde(default)]
    pub torsion_constant: f64,
    /// Timoshenko shear coefficient (same in both principal directions, as Cowper's formula).
    #[serde(default)]
    pub shear_coefficient: f64,
    /// Shear coefficients per principal direction [e2, e3] when the section analysis gives
    /// them (section FE); absent: `shear_coefficient` in both.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub shear_coefficients: Option<[f64; 2]>,
}

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Joints {
    /// Knee joint centre `[x, y, z]` [m], body frame.
    pub knee: [f64; 3],
    /// Ankle joint centre `[x, y, z]` [m], body frame (the origin by convention).
    pub ankle: [f64; 3],
}

#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum GaugeKind {
    /// Three-element rosette: axial, hoop and shear strain and their principal values.
    Rosette,
    /// Single element along the long axis.
    Axial,
}

/// A strain gauge bonded to the periosteal surface.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Gauge {
    pub name: String,
    pub kind: GaugeKind,
    /// Index into `stations`.
    pub station: usize,
    /// Point `[x, z]` [m] on (or within a millimetre of) the station's periosteal contour.
    pub point: [f64; 2],
}

/// An accelerometer at a point of a station's section.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Accelerometer {
    pub name: String,
    pub station: usize,
    pub point: [f64; 2],
}

/// A subject file that cannot be used, with the field at fault.
#[derive(Debug, thiserror::Error)]
pub enum SubjectError {
    /// The caller names the file; `path` is kept for programs that match on the error.
    #[error("{error}")]
    Io { path: String, error: std::io::Error },
    #[error("{0}")]
    Parse(String),
    #[error("{field}: {reason}")]
    Field { field: String, reason: String },
}

fn field_err(field: impl Into<String>, reason: impl Into<String>) -> SubjectError {
    SubjectError::Field { field: field.into(), reason: reason.into() }
}

impl Subject {
    /// Reads a JSON subject file and validates it.
    pub fn from_file(path: &Path) -> Result<Subject, SubjectError> {
        let text = crate::text_file::read_utf8(path).map_err(|error| SubjectError::Io { path: path.display().to_string(), error })?;
        Subject::from_json(&text)
    }

    /// Parses and validates a JSON subject.
    pub fn from_json(text: &str) -> Result<Subject, SubjectError> {
        let de = &mut serde_json::Deserializer::from_str(text);
        let subject: Subject =
            serde_path_to_error::deserialize(de).map_err(|e| SubjectError::Parse(crate::subject::describe_json_error(&e)))?;
        subject.validate()?;
        Ok(subject)
    }

    pub fn to_json(&self) -> String {
        serde_json::to_string_pretty(self).expect("a subject always serialises")
    }

    /// Bone length between the first and last station [m].
    pub fn length(&self) -> f64 {
        self.stations.last().map_or(0.0, |s| s.y) - self.stations.first().map_or(0.0, |s| s.y)
    }

    /// Index of a gauge by name.
    pub fn gauge(&self, name: &str) -> Option<&Gauge> {
        self.gauges.iter().find(|g| g.name == name)
    }

    /// Checks every field; the error names the first one at fault.
    pub fn validate(&self) -> Result<(), SubjectError> {
        if self.format != SUBJECT_FORMAT {
            return Err(field_err("format", format!("expected \"{SUBJECT_FORMAT}\", found \"{}\"", self.format)));
        }
        if self.version != SUBJECT_VERSION {
            return Err(field_err("version", format!("this build reads version {SUBJECT_VERSION}, found {}", self.version)));
        }
        if self.id.trim().is_empty() {
            return Err(field_err("id", "must not be empty"));
        }
        self.validate_materials()?;
        if self.stations.len() < 2 {
            return Err(field_err("stations", format!("need at least 2 stations, found {}", self.stations.len())));
        }
        for (i, st) in self.stations.iter().enumerate() {
            validate_station(st, &format!("stations[{i}]"))?;
            if i > 0 && st.y <= self.stations[i - 1].y {
                return Err(field_err(
                    format!("stations[{i}].y"),
                    format!("stations must be ordered by increasing y ({} after {})", st.y, self.stations[i - 1].y),
                ));
            }
            if i > 0 {
                range::STATION_SPACING
                    .check(st.y - self.stations[i - 1].y)
                    .map_err(|e| field_err(format!("stations[{i}].y"), format!("from station {}, {e}", i - 1)))?;
            }
        }
        range::LENGTH.check(self.length()).map_err(|e| field_err("stations", e))?;
        for (name, p) in [("joints.knee", self.joints.knee), ("joints.ankle", self.joints.ankle)] {
            if p.iter().any(|v| !v.is_finite()) {
                return Err(field_err(name, "coordinates must be finite"));
            }
        }
        if self.joints.knee[1] <= self.joints.ankle[1] {
            return Err(field_err("joints.knee", "the knee must lie above the ankle (+Y toward the knee)"));
        }
        let (y0, y1) = (self.stations[0].y, self.stations[self.stations.len() - 1].y);
        for (name, p, end, which) in [("joints.knee", self.joints.knee, y1, "last"), ("joints.ankle", self.joints.ankle, y0, "first")] {
            range::JOINT_OFFSET.check((p[1] - end).abs()).map_err(|e| field_err(name, format!("along y from the {which} station, {e}")))?;
            range::JOINT_OFFSET.check(range::radius([p[0], p[2]])).map_err(|e| field_err(name, format!("off the axis, {e}")))?;
        }
        if let Some(leg) = &self.leg {
            leg.validate(self.stations[0].y, self.stations[self.stations.len() - 1].y).map_err(|(f, r)| field_err(f, r))?;
        }
        let mut names = std::collections::HashSet::new();
        for (i, g) in self.gauges.iter().enumerate() {
            let f = format!("gauges[{i}]");
            self.validate_site(&f, &g.name, g.station, g.point, true)?;
            if !names.insert(g.name.as_str()) {
                return Err(field_err(format!("{f}.name"), format!("duplicate instrument name \"{}\"", g.name)));
            }
        }
        for (i, a) in self.accelerometers.iter().enumerate() {
            let f = format!("accelerometers[{i}]");
            self.validate_site(&f, &a.name, a.station, a.point, false)?;
            if !names.insert(a.name.as_str()) {
                return Err(field_err(format!("{f}.name"), format!("duplicate instrument name \"{}\"", a.name)));
            }
        }
        Ok(())
    }

    fn validate_materials(&self) -> Result<(), SubjectError> {
        let m = &self.materials;
        let check_prior = |field: &str, p: &Prior, allow_zero: bool| -> Result<(), SubjectError> {
            let ok = p.mean.is_finite() && (p.mean > 0.0 || (allow_zero && p.mean == 0.0));
            if !ok {
                return Err(field_err(format!("{field}.mean"), format!("must be a positive number, found {}", p.mean)));
            }
            if let Some(sd) = p.sd {
                if !(sd.is_finite() && sd > 0.0) {
                    return Err(field_err(format!("{field}.sd"), format!("must be a positive number, found {sd}")));
                }
            }
            Ok(())
        };
        // zero is allowed where the model means "none": a cancellous region without stiffness,
        // marrow without mass
        let in_range = |field: String, p: &Prior, r: &PhysicalRange, zero_allowed: bool| {
            if zero_allowed && p.mean == 0.0 {
                return Ok(());
            }
            r.check(p.mean).map_err(|e| field_err(format!("{field}.mean"), e))
        };
        for (name, e, modulus, density) in [
            ("compact", &m.compact, &range::COMPACT_YOUNGS_MODULUS, &range::COMPACT_DENSITY),
            ("cancellous", &m.cancellous, &range::CANCELLOUS_YOUNGS_MODULUS, &range::CANCELLOUS_DENSITY),
        ] {
            check_prior(&format!("materials.{name}.youngs_modulus"), &e.youngs_modulus, name == "cancellous")?;
            check_prior(&format!("materials.{name}.density"), &e.density, false)?;
            in_range(format!("materials.{name}.youngs_modulus"), &e.youngs_modulus, modulus, name == "cancellous")?;
            in_range(format!("materials.{name}.density"), &e.density, density, false)?;
            if !(e.g_over_e.is_finite() && e.g_over_e > 0.0 && e.g_over_e <= 0.5) {
                return Err(field_err(format!("materials.{name}.g_over_e"), format!("must lie in (0, 0.5], found {}", e.g_over_e)));
            }
            if !(e.poisson.is_finite() && e.poisson > -1.0 && e.poisson < 0.5) {
                return Err(field_err(format!("materials.{name}.poisson"), format!("must lie in (-1, 0.5), found {}", e.poisson)));
            }
        }
        check_prior("materials.marrow.density", &m.marrow.density, true)?;
        in_range("materials.marrow.density".into(), &m.marrow.density, &range::MARROW_DENSITY, true)
    }

    fn validate_site(&self, f: &str, name: &str, station: usize, point: [f64; 2], on_surface: bool) -> Result<(), SubjectError> {
        if name.is_empty() || !name.chars().all(|c| c.is_ascii_alphanumeric() || c == '_') {
            return Err(field_err(format!("{f}.name"), format!("\"{name}\" must be non-empty ASCII letters, digits or '_'")));
        }
        let Some(st) = self.stations.get(station) else {
            return Err(field_err(format!("{f}.station"), format!("station {station} does not exist ({} stations)", self.stations.len())));
        };
        if point.iter().any(|v| !v.is_finite()) {
            return Err(field_err(format!("{f}.point"), "coordinates must be finite"));
        }
        range::SECTION_RADIUS.check(range::radius(point)).map_err(|e| field_err(format!("{f}.point"), e))?;
        let outer = st.contours.as_ref().map(|c| &c.periosteal).or(st.properties.as_ref().and_then(|p| p.periosteal.as_ref()));
        match outer {
            Some(poly) if on_surface => {
                let d = poly.distance_to_boundary(point);
                if d > 1.0e-3 {
                    return Err(field_err(
                        format!("{f}.point"),
                        format!("a gauge must sit on the periosteal surface; it is {:.2} mm away", d * 1e3),
                    ));
                }
            }
            Some(_) => {}
            None if on_surface => {
                return Err(field_err(
                    format!("{f}.station"),
                    "a gauge needs the station's periosteal contour (give contours or properties.periosteal)",
                ))
            }
            None => {}
        }
        Ok(())
    }
}

fn validate_station(st: &Station, f: &str) -> Result<(), SubjectError> {
    if !st.y.is_finite() {
        return Err(field_err(format!("{f}.y"), "must be finite"));
    }
    match (&st.contours, &st.properties) {
        (Some(c), None) => validate_contours(c, &format!("{f}.contours")),
        (None, Some(p)) => validate_precomputed(p, &format!("{f}.properties")),
        (Some(_), Some(_)) => Err(field_err(f, "give either contours or properties, not both")),
        (None, None) => Err(field_err(f, "needs contours or properties")),
    }
}

fn validate_contours(c: &Contours, f: &str) -> Result<(), SubjectError> {
    // the reach first: a vertex kilometres away is a unit slip, not a self-intersection
    let poly = |name: &str, p: &Polygon| {
        range::check_contour(&p.0, &range::SECTION_RADIUS).map_err(|(i, e)| field_err(format!("{f}.{name}[{i}]"), e))?;
        p.validate().map_err(|e| field_err(format!("{f}.{name}"), e.to_string()))
    };
    poly("periosteal", &c.periosteal)?;
    if let Some(e) = &c.endosteal {
        poly("endosteal", e)?;
        if !c.periosteal.encloses(e) || e == &c.periosteal {
            return Err(field_err(format!("{f}.endosteal"), "must lie strictly inside the periosteal contour"));
        }
    }
    if let Some(m) = &c.marrow {
        poly("marrow", m)?;
        let Some(e) = &c.endosteal else {
            return Err(field_err(format!("{f}.marrow"), "a marrow contour needs an endosteal contour around it"));
        };
        if !e.encloses(m) {
            return Err(field_err(format!("{f}.marrow"), "must lie inside the endosteal contour"));
        }
    }
    Ok(())
}

fn validate_precomputed(p: &PrecomputedSection, f: &str) -> Result<(), SubjectError> {
    let check = |name: &str, s: &MaterialSection, elastic: bool| -> Result<(), SubjectError> {
        let g = format!("{f}.{name}");
        let vals = [s.area, s.centroid[0], s.centroid[1], s.ixx, s.izz, s.ixz, s.torsion_constant, s.shear_coefficient];
        if vals.iter().any(|v| !v.is_finite()) {
            return Err(field_err(g, "all values must be finite"));
        }
        if s.area <= 0.0 {
            return Err(field_err(format!("{g}.area"), format!("must be positive, found {}", s.area)));
        }
        if s.ixx <= 0.0 || s.izz <= 0.0 || s.ixz * s.ixz >= s.ixx * s.izz {
            return Err(field_err(g, "second moments must form a positive definite tensor (ixx, izz > 0, ixz² < ixx·izz)"));
        }
        // a region within R of the axis has its centroid there, area <= pi R², and second
        // moments and torsion constant at most those about the axis, <= A R² (K <= Ip <= 2 A R²)
        let r = range::SECTION_RADIUS.max;
        range::SECTION_RADIUS.check(range::radius(s.centroid)).map_err(|e| field_err(format!("{g}.centroid"), e))?;
        let bounded = |name: &str, v: f64, max: f64| {
            if v <= max {
                Ok(())
            } else {
                Err(field_err(
                    format!("{g}.{name}"),
                    format!("{v} exceeds {max:.3e}, the most a section within {r} m of the long axis can have (values are in metres)"),
                ))
            }
        };
        bounded("area", s.area, std::f64::consts::PI * r * r)?;
        bounded("ixx", s.ixx, s.area * r * r)?;
        bounded("izz", s.izz, s.area * r * r)?;
        bounded("torsion_constant", s.torsion_constant, 2.0 * s.area * r * r)?;
        if elastic {
            if s.torsion_constant <= 0.0 {
                return Err(field_err(format!("{g}.torsion_constant"), "must be positive"));
            }
            if !(s.shear_coefficient > 0.0 && s.shear_coefficient <= 1.0) {
                return Err(field_err(format!("{g}.shear_coefficient"), "must lie in (0, 1]"));
            }
            if let Some(k) = s.shear_coefficients {
                if !k.iter().all(|k| k.is_finite() && *k > 0.0 && *k <= 1.0) {
                    return Err(field_err(format!("{g}.shear_coefficients"), "both must lie in (0, 1]"));
                }
            }
        }
        Ok(())
    };
    check("compact", &p.compact, true)?;
    if let Some(c) = &p.cancellous {
        check("cancellous", c, true)?;
    }
    if let Some(m) = &p.marrow {
        check("marrow", m, false)?;
    }
    if let Some(poly) = &p.periosteal {
        poly.validate().map_err(|e| field_err(format!("{f}.periosteal"), e.to_string()))?;
    }
    Ok(())
}

/// A JSON parse error with the path of the field at fault (`stations[3].y: ...`).
pub fn describe_json_error(e: &serde_path_to_error::Error<serde_json::Error>) -> String {
    let path = e.path().to_string();
    if path == "." {
        e.inner().to_string()
    } else {
        format!("{path}: {}", e.inner())
    }
}
