//! The reduced flexible tibia as a file: everything a co-simulation needs at run time
//! (modal frequencies and damping, port-to-modal forces, recovery rows, mass properties),
//! versioned and identified by a content hash of subject + settings. It is the FMU's resource.
//!
//! Modal coordinates are the orthonormal Craig–Bampton modes: the first six are the rigid-body
//! modes of the free body, which carry the frame's motion (inertia relief); the others are the
//! elastic modes of the floating frame.

use serde::{Deserialize, Serialize};
use sha2::{Digest, Sha256};

use crate::beam::{ModelError, RecoveryError};
use crate::reduction::{MassProperties, ReductionError, RIGID_MODES};
use crate::section::{ShearMethod, TorsionMethod};
use crate::solid::{Coupling, LoftOptions};
use crate::subject::Port;
use crate::subject::{GaugeKind, Subject};

pub const REDUCED_MODEL_FORMAT: &str = "tibiafmu-reduced";
pub const REDUCED_MODEL_VERSION: u32 = 1;
/// Default modal damping ratio (seed 000 measured 1.7–2.5 %).
pub const DEFAULT_DAMPING: f64 = 0.02;

/// The input channels in order: loads on the tibia at each port, body axes, N and N·m.
pub fn input_names(ports: &[Port]) -> Vec<String> {
    ports
        .iter()
        .flat_map(|p| ["force.x", "force.y", "force.z", "moment.x", "moment.y", "moment.z"].map(|c| format!("{}.{c}", p.name)))
        .collect()
}

/// The input channels of point loads (muscle ports): `<port>.force.x|y|z`, N, body axes.
pub fn point_input_names(ports: &[Port]) -> Vec<String> {
    ports.iter().flat_map(|p| ["force.x", "force.y", "force.z"].map(|c| format!("{}.{c}", p.name))).collect()
}

/// How the reduced model was made.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct ReductionSettings {
    /// Fixed-interface modes: `{"count": N}` or `{"cutoff_hz": F}`.
    pub modes: ModeSpec,
    /// Modal damping ratio of every elastic mode.
    pub damping_ratio: f64,
    /// Per-mode overrides `(mode index, ratio)`, indices as in `modes` of the reduced model.
    #[serde(default)]
    pub damping_overrides: Vec<(usize, f64)>,
    /// Augment the basis with the six inertia-relief vectors (exact quasi-static deformation
    /// of the floating body under unbalanced loads).
    pub inertia_relief_vectors: bool,
    pub elements_per_segment: usize,
    pub torsion: TorsionMethod,
    /// How the shear coefficients are computed; absent (Cowper, the default) in older files.
    #[serde(default, skip_serializing_if = "ShearMethod::is_cowper")]
    pub shear: ShearMethod,
    /// Material values used (E1, E2, rho1, rho2, rho3), e.g. the calibrated ones.
    pub materials: [f64; 5],
    /// Muscle ports (body frame): 3-force inputs after the joint ports'; absent: none.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub muscles: Vec<Port>,
    /// Augment the basis with the static response to each muscle port's load (attachment
    /// vectors), so the quasi-static strains under muscle loads are exact.
    #[serde(default, skip_serializing_if = "std::ops::Not::not")]
    pub muscle_load_vectors: bool,
    /// Reduce the subject's solid (tetrahedral) twin instead of the beam; absent for the beam.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub solid: Option<SolidSettings>,
}

/// How the solid twin is meshed and tied (stored in the reduced model's settings).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SolidSettings {
    /// Density of the lofted twin (ignored when `mesh_file` is given).
    pub mesh: LoftOptions,
    pub coupling: Coupling,
    /// An imported mesh instead of the lofted twin.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub mesh_file: Option<MeshFile>,
}

/// A user's tetrahedral mesh (Gmsh `.msh` or Abaqus `.inp`): element sets `cortical` (and
/// optionally `cancellous`) name the materials, node sets `knee` and `ankle` the metaphysis
/// surfaces the ports hold. The bone's long axis is taken per tet from the subject's stations
/// (the line through the section centroids at the tet's height).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct MeshFile {
    pub path: String,
    /// Metres per file unit (1e-3 for a mesh in millimetres).
    pub scale: f64,
    /// SHA-256 of the file's bytes, so the reduced model's content hash covers the mesh.
    pub sha256: String,
}

impl MeshFile {
    /// Describes a mesh file (hashing its contents).
    pub fn new(path: &str, scale: f64) -> Result<MeshFile, String> {
        let bytes = std::fs::read(path).map_err(|e| format!("{path}: {e}"))?;
        let sha256 = Sha256::digest(&bytes).iter().map(|b| format!("{b:02x}")).collect();
        Ok(MeshFile { path: path.into(), scale, sha256 })
    }
}

#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum ModeSpec {
    Count(usize),
    CutoffHz(f64),
}

impl ReductionSettings {
    /// Defaults for a subject: free-free modes accurate up to 3 kHz, 2 % damping, prior-mean
    /// materials.
    pub fn for_subject(subject: &Subject) -> Self {
        ReductionSettings {
            modes: ModeSpec::CutoffHz(3000.0),
            damping_ratio: DEFAULT_DAMPING,
            damping_overrides: vec![],
            inertia_relief_vectors: true,
            elements_per_segment: 1,
            torsion: TorsionMethod::PrandtlFe,
            shear: ShearMethod::Cowper,
            materials: subject.materials.values().to_vec(),
            muscles: vec![],
            muscle_load_vectors: true,
            solid: None,
        }
    }
}

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct ModeInfo {
    pub index: usize,
    pub rigid: bool,
    /// Free-free natural frequency of the reduced model [Hz] (0 for rigid-body modes).
    pub f_hz: f64,
    /// ω [rad/s].
    pub omega: f64,
    pub damping_ratio: f64,
}

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct PortInfo {
    pub name: String,
    pub position: [f64; 3],
    /// Beam node it is tied to, and the rigid offset node − port [m].
    pub node: usize,
    pub offset: [f64; 3],
}

/// A gauge's strains per modal coordinate (dimensionless strain per unit modal coordinate).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct GaugeModal {
    pub name: String,
    pub kind: GaugeKind,
    pub poisson: f64,
    pub axial: Vec<f64>,
    pub shear: Vec<f64>,
}

/// An accelerometer's acceleration [m/s²] per unit modal acceleration, x, y, z.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct SensorModal {
    pub name: String,
    pub rows: [Vec<f64>; 3],
}

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct ReducedModel {
    pub format: String,
    pub version: u32,
    pub subject_id: String,
    /// SHA-256 (hex) of the subject file and the settings, as canonical JSON.
    pub content_hash: String,
    pub settings: ReductionSettings,
    pub ports: Vec<PortInfo>,
    /// Point loads (muscle ports) after the ports: 3 inputs each.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub point_loads: Vec<crate::reduction::PointLoadInfo>,
    /// Input channel names, e.g. `knee.force.x`, then `muscle.soleus_r.P1.force.x`.
    pub inputs: Vec<String>,
    pub modes: Vec<ModeInfo>,
    /// Modal force per unit input: `input_matrix[mode][input]` (Ψ_Bᵀ).
    pub input_matrix: Vec<Vec<f64>>,
    /// Port displacements and rotations per modal coordinate: `interface[6 port + dof][mode]`.
    pub interface: Vec<Vec<f64>>,
    pub gauges: Vec<GaugeModal>,
    pub sensors: Vec<SensorModal>,
    pub mass_properties: MassProperties,
    /// Fixed-interface frequencies kept [Hz].
    pub fixed_interface_hz: Vec<f64>,
}

#[derive(Debug, thiserror::Error)]
pub enum ReducedModelError {
    #[error(transparent)]
    Model(#[from] ModelError),
    #[error(transparent)]
    Reduction(#[from] ReductionError),
    #[error(transparent)]
    Recovery(#[from] RecoveryError),
    #[error("{field}: {reason}")]
    Invalid { field: String, reason: String },
    #[error("reduced model file: {0}")]
    Parse(String),
}

/// The modes of a reduced model (ω² ascending, the first six rigid) with the settings'
/// damping ratios, overrides checked.
pub(super) fn mode_table(omega2: &[f64], settings: &ReductionSettings) -> Result<Vec<ModeInfo>, ReducedModelError> {
    let n = omega2.len();
    let mut modes: Vec<ModeInfo> = (0..n)
        .map(|i| {
            let rigid = i < RIGID_MODES;
            let omega = omega2[i].max(0.0).sqrt();
            ModeInfo {
                index: i,
                rigid,
                f_hz: omega / (2.0 * std::f64::consts::PI),
                omega,
                damping_ratio: if rigid { 0.0 } else { settings.damping_ratio },
            }
        })
        .collect();
    for &(i, z) in &settings.damping_overrides {
        let Some(m) = modes.get_mut(i) else {
            return Err(invalid("damping_overrides", format!("mode {i} does not exist ({n} modes)")));
        };
        if m.rigid || !(z.is_finite() && (0.0..1.0).contains(&z)) {
            return Err(invalid("damping_overrides", format!("mode {i}: ratio {z} (rigid-body modes take none; elastic in [0, 1))")));
        }
        m.damping_ratio = z;
    }
    Ok(modes)
}

pub(super) fn invalid(field: impl Into<String>, reason: impl Into<String>) -> ReducedModelError {
    ReducedModelError::Invalid { field: field.into(), reason: reason.into() }
}

/// Content hash of a subject and reduction settings.
pub fn content_hash(subject: &Subject, settings: &ReductionSettings) -> String {
    let mut h = Sha256::new();
    h.update(serde_json::to_vec(subject).expect("subjects serialise"));
    h.update(serde_json::to_vec(settings).expect("settings serialise"));
    h.finalize().iter().map(|b| format!("{b:02x}")).collect()
}

impl ReducedModel {
    pub fn to_json(&self) -> String {
        serde_json::to_string(self).expect("reduced models serialise")
    }

    /// Reads a reduced model and checks that it is complete and consistent.
    pub fn from_json(text: &str) -> Result<ReducedModel, ReducedModelError> {
        let de = &mut serde_json::Deserializer::from_str(text);
        let rm: ReducedModel =
            serde_path_to_error::deserialize(de).map_err(|e| ReducedModelError::Parse(crate::subject::describe_json_error(&e)))?;
        rm.validate()?;
        Ok(rm)
    }

    pub fn n_modes(&self) -> usize {
        self.modes.len()
    }

    /// Structural checks: sizes agree, numbers finite, damping in range.
    pub fn validate(&self) -> Result<(), ReducedModelError> {
        if self.format != REDUCED_MODEL_FORMAT {
            return Err(invalid("format", format!("expected \"{REDUCED_MODEL_FORMAT}\", found \"{}\"", self.format)));
        }
        if self.version != REDUCED_MODEL_VERSION {
            return Err(invalid("version", format!("this build reads version {REDUCED_MODEL_VERSION}, found {}", self.version)));
        }
        let (n, ni) = (self.modes.len(), self.inputs.len());
        if n < RIGID_MODES || ni != 6 * self.ports.len() + 3 * self.point_loads.len() {
            return Err(invalid(
                "modes",
                format!("{n} modes, {ni} inputs for {} ports and {} point loads", self.ports.len(), self.point_loads.len()),
            ));
        }
        let finite = |v: &[f64]| v.iter().all(|x| x.is_finite());
        for (i, m) in self.modes.iter().enumerate() {
            if m.index != i || !m.omega.is_finite() || m.omega < 0.0 || !(0.0..1.0).contains(&m.damping_ratio) {
                return Err(invalid(format!("modes[{i}]"), "index, omega >= 0 and damping ratio in [0, 1) required"));
            }
        }
        if self.input_matrix.len() != n || self.input_matrix.iter().any(|r| r.len() != ni || !finite(r)) {
            return Err(invalid("input_matrix", format!("must be {n} rows of {ni} finite numbers")));
        }
        let nb = 6 * self.ports.len();
        if self.interface.len() != nb || self.interface.iter().any(|r| r.len() != n || !finite(r)) {
            return Err(invalid("interface", format!("must be {nb} rows of {n} finite numbers")));
        }
        for (i, g) in self.gauges.iter().enumerate() {
            if g.axial.len() != n || g.shear.len() != n || !finite(&g.axial) || !finite(&g.shear) {
                return Err(invalid(format!("gauges[{i}]"), format!("axial and shear must have {n} finite entries")));
            }
        }
        for (i, s) in self.sensors.iter().enumerate() {
            if s.rows.iter().any(|r| r.len() != n || !finite(r)) {
                return Err(invalid(format!("sensors[{i}]"), format!("rows must have {n} finite entries")));
            }
        }
        Ok(())
    }
}
