//! The measurement file of a gap diagnosis (JSON). Any of three kinds of observation, each
//! optionally flagged `"holdout": true` to keep it out of every fit:
//!
//! ```json
//! {
//!   "frequencies": [{"type": "FML-1", "f_hz": 431, "sd_hz": 1}, {"f_hz": 2575, "sd_hz": 68, "holdout": true}],
//!   "frfs": [{"excitation": "anteromedial_midshaft", "sensor": "anteromedial_midshaft",
//!             "f_hz": [100, 110], "accelerance": [[0.1, 0.02], [0.12, 0.03]], "coherence": [0.99, 0.98],
//!             "sd_rel": 0.05}],
//!   "strains": [{"gauge": "anteromedial_midshaft", "component": "principal_min", "t_s": [0.5, 0.51],
//!                "microstrain": [-120, -131], "sd_microstrain": 20,
//!                "loads": "gait2392_walk_tibia_r_joint_loads.csv", "frame": "opensim-tibia"}]
//! }
//! ```
//!
//! Seed 000's transcription (`measured_frequencies_table1`) reads as it is, and errors name a
//! field the way the file spells it. A frequency without a `type` label is paired with the base
//! model's nearest unpaired mode (the calibration needs every label). A strain series' `loads`
//! is a load table beside the file, or `"gait2392"` for the bundled OpenSim walk.
//!
//! This is the one reader of measurements: the calibration and the diagnosis both take what
//! [`Measurements::load`] gives, which also knows the bundled tables ([`BUNDLED`]) by name.

use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};

use crate::estimation::parse_label;
use crate::runtime::LoadFrame;
use crate::subject::describe_json_error;

#[derive(Clone, Debug, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct FrequencyObservation {
    #[serde(rename = "type", default, skip_serializing_if = "Option::is_none")]
    pub label: Option<String>,
    /// Seed 000 numbers its modes; accepted and ignored.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub mode: Option<u32>,
    pub f_hz: f64,
    pub sd_hz: f64,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub holdout: Option<bool>,
}

impl FrequencyObservation {
    /// A measured frequency of the mode `label`, fitted.
    pub fn labelled(label: &str, f_hz: f64, sd_hz: f64) -> FrequencyObservation {
        FrequencyObservation { label: Some(label.into()), mode: None, f_hz, sd_hz, holdout: None }
    }
}

#[derive(Clone, Debug, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct FrfObservation {
    pub excitation: String,
    pub sensor: String,
    pub f_hz: Vec<f64>,
    /// Complex accelerance `[re, im]` [m/s²/N] per frequency, or give `magnitude`.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub accelerance: Option<Vec<[f64; 2]>>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub magnitude: Option<Vec<f64>>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub coherence: Option<Vec<f64>>,
    /// Relative sd of the magnitude at coherence 1.
    #[serde(default = "default_sd_rel")]
    pub sd_rel: f64,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub holdout: Option<bool>,
}

fn default_sd_rel() -> f64 {
    0.05
}

/// Which strain of a gauge a series reads (the rosette quantities of seed 002 table 3).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Deserialize, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum StrainComponent {
    #[default]
    Axial,
    Hoop,
    /// Engineering shear strain along the hoop direction.
    Shear,
    PrincipalMax,
    PrincipalMin,
    /// Maximum engineering shear strain `ε1 − ε2`.
    ShearMax,
}

impl StrainComponent {
    pub fn name(self) -> &'static str {
        match self {
            StrainComponent::Axial => "axial",
            StrainComponent::Hoop => "hoop",
            StrainComponent::Shear => "shear",
            StrainComponent::PrincipalMax => "principal_max",
            StrainComponent::PrincipalMin => "principal_min",
            StrainComponent::ShearMax => "shear_max",
        }
    }
}

#[derive(Clone, Debug, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct StrainObservation {
    /// A gauge of the subject.
    pub gauge: String,
    /// What it reads (default `axial`; an axial gauge reads nothing else).
    #[serde(default)]
    pub component: StrainComponent,
    pub t_s: Vec<f64>,
    pub microstrain: Vec<f64>,
    pub sd_microstrain: f64,
    /// Load table (CSV, as `tibiafmu simulate --loads`) that produced the strains; a relative
    /// path is taken from the measurement file's folder.
    pub loads: String,
    /// Layout of the load table (`body`, the default, or `opensim-tibia`).
    #[serde(default)]
    pub frame: LoadFrame,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub holdout: Option<bool>,
}

/// A measurement file.
#[derive(Clone, Debug, Default, Deserialize, Serialize)]
pub struct Measurements {
    #[serde(default, alias = "measured_frequencies_table1", skip_serializing_if = "Vec::is_empty")]
    pub frequencies: Vec<FrequencyObservation>,
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub frfs: Vec<FrfObservation>,
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub strains: Vec<StrainObservation>,
    /// Folder that relative load-table paths are read from (the file's own, when read from one).
    #[serde(skip)]
    pub base_dir: Option<PathBuf>,
    /// The key the frequencies were read under, which errors name them by.
    #[serde(skip)]
    pub frequencies_key: FrequenciesKey,
}

/// The key a file lists its frequencies under.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum FrequenciesKey {
    #[default]
    Frequencies,
    /// Seed 000's transcription of its table 1.
    Table1,
}

impl FrequenciesKey {
    /// The key a parsed file used (serde's alias does not tell).
    fn of(text: &str) -> FrequenciesKey {
        #[derive(Deserialize)]
        struct Probe {
            #[serde(default)]
            measured_frequencies_table1: Option<serde::de::IgnoredAny>,
        }
        match serde_json::from_str::<Probe>(text) {
            Ok(Probe { measured_frequencies_table1: Some(_) }) => FrequenciesKey::Table1,
            _ => FrequenciesKey::Frequencies,
        }
    }

    pub fn name(self) -> &'static str {
        match self {
            FrequenciesKey::Frequencies => "frequencies",
            FrequenciesKey::Table1 => "measured_frequencies_table1",
        }
    }
}

/// Thomsen (1990) table 1 (seed 000's measured modes), bundled so `--data thomsen1990` needs no file.
const THOMSEN1990: &str = include_str!("../../examples/data/thomsen1990_measured.json");

/// The bundled measurement tables, by the name [`Measurements::load`] takes instead of a path.
pub const BUNDLED: [(&str, &str); 1] = [("thomsen1990", THOMSEN1990)];

#[derive(Debug, thiserror::Error)]
pub enum MeasurementError {
    #[error("measurement file: {0}")]
    Json(String),
    #[error("measurement file: {field}: {reason}")]
    Field { field: String, reason: String },
    /// An error of the file at `path`, which the message names.
    #[error("measurement file {}: {}", path.display(), inner.detail())]
    InFile { path: PathBuf, inner: Box<MeasurementError> },
}

impl MeasurementError {
    /// The message without its `measurement file` prefix.
    fn detail(&self) -> String {
        match self {
            MeasurementError::Json(s) => s.clone(),
            MeasurementError::Field { field, reason } => format!("{field}: {reason}"),
            MeasurementError::InFile { inner, .. } => inner.detail(),
        }
    }
}

fn field(f: String, reason: impl Into<String>) -> MeasurementError {
    MeasurementError::Field { field: f, reason: reason.into() }
}

impl Measurements {
    pub fn from_json(text: &str) -> Result<Measurements, MeasurementError> {
        let de = &mut serde_json::Deserializer::from_str(text);
        let mut m: Measurements = serde_path_to_error::deserialize(de).map_err(|e| MeasurementError::Json(describe_json_error(&e)))?;
        m.frequencies_key = FrequenciesKey::of(text);
        m.validate()?;
        Ok(m)
    }

    /// A bundled table by name ([`BUNDLED`]), else the measurement file at `name_or_path`.
    pub fn load(name_or_path: &Path) -> Result<Measurements, MeasurementError> {
        match BUNDLED.iter().find(|(name, _)| name_or_path.as_os_str() == *name) {
            Some((_, text)) => Measurements::from_json(text),
            None => Measurements::from_file(name_or_path),
        }
    }

    /// Reads a measurement file; its load tables are then found beside it.
    pub fn from_file(path: &Path) -> Result<Measurements, MeasurementError> {
        let text = crate::text_file::read_utf8(path).map_err(|e| MeasurementError::Json(format!("reading {}: {e}", path.display())))?;
        let mut m =
            Measurements::from_json(&text).map_err(|e| MeasurementError::InFile { path: path.to_path_buf(), inner: Box::new(e) })?;
        m.base_dir = path.parent().map(|p| p.to_path_buf());
        Ok(m)
    }

    /// Where a strain series' load table is.
    pub fn loads_path(&self, s: &StrainObservation) -> PathBuf {
        let p = Path::new(&s.loads);
        match &self.base_dir {
            Some(d) if p.is_relative() => d.join(p),
            _ => p.to_path_buf(),
        }
    }

    fn validate(&self) -> Result<(), MeasurementError> {
        if self.frequencies.is_empty() && self.frfs.is_empty() && self.strains.is_empty() {
            return Err(MeasurementError::Json("no observations (frequencies, frfs or strains)".into()));
        }
        let pos = |v: f64| v.is_finite() && v > 0.0;
        for (i, f) in self.frequencies.iter().enumerate() {
            let at = |k: &str| format!("{}[{i}].{k}", self.frequencies_key.name());
            if let Some(l) = &f.label {
                if parse_label(l).is_none() {
                    return Err(field(at("type"), format!("\"{l}\" is not a mode label like FML-1, FAP-2, T-1, L-1")));
                }
                if self.frequencies[..i].iter().any(|o| o.label.as_deref() == Some(l)) {
                    return Err(field(at("type"), format!("mode {l} is listed twice")));
                }
            }
            if !pos(f.f_hz) {
                return Err(field(at("f_hz"), format!("must be a positive frequency, found {}", f.f_hz)));
            }
            if !pos(f.sd_hz) {
                return Err(field(at("sd_hz"), format!("must be a positive standard deviation, found {}", f.sd_hz)));
            }
        }
        for (i, r) in self.frfs.iter().enumerate() {
            let at = |k: &str| format!("frfs[{i}].{k}");
            let n = r.f_hz.len();
            if n == 0 || r.f_hz.iter().any(|&f| !(f.is_finite() && f >= 0.0)) || r.f_hz.windows(2).any(|w| w[1] <= w[0]) {
                return Err(field(at("f_hz"), "must be non-negative, finite and strictly increasing"));
            }
            match (&r.accelerance, &r.magnitude) {
                (Some(a), None) if a.len() == n && a.iter().flatten().all(|v| v.is_finite()) => {}
                (None, Some(m)) if m.len() == n && m.iter().all(|v| v.is_finite() && *v >= 0.0) => {}
                (Some(_), Some(_)) => return Err(field(at("accelerance"), "give accelerance or magnitude, not both")),
                _ => return Err(field(at("accelerance"), format!("needs {n} finite values (complex accelerance or magnitude)"))),
            }
            if let Some(c) = &r.coherence {
                if c.len() != n || c.iter().any(|v| !(0.0..=1.0).contains(v)) {
                    return Err(field(at("coherence"), format!("needs {n} values in [0, 1]")));
                }
            }
            if !pos(r.sd_rel) {
                return Err(field(at("sd_rel"), "must be positive"));
            }
        }
        for (i, s) in self.strains.iter().enumerate() {
            let at = |k: &str| format!("strains[{i}].{k}");
            if s.t_s.len() != s.microstrain.len() || s.t_s.is_empty() {
                return Err(field(at("microstrain"), "needs one value per time in t_s"));
            }
            if s.microstrain.iter().chain(&s.t_s).any(|v| !v.is_finite()) {
                return Err(field(at("microstrain"), "values must be finite"));
            }
            if s.t_s.windows(2).any(|w| w[1] <= w[0]) {
                return Err(field(at("t_s"), "must be strictly increasing"));
            }
            if !pos(s.sd_microstrain) {
                return Err(field(at("sd_microstrain"), "must be positive"));
            }
        }
        Ok(())
    }
}
