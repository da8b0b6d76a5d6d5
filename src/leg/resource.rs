//! The viscoelastic leg as an FMU resource: the reduced arrays of seed 001's leg (one per
//! law coefficient, so every B value and support constant stays a scalar the slave can
//! change), the reduced input columns (knee and ankle joint loads on the tibia, the shaker
//! force) and output rows (tibia gauge axial strains, accelerometers at and over the drive
//! point). The mesh and the basis are not needed to run: a parameter change rebuilds the
//! state space from these arrays ([`crate::leg::LegStateSpace::from_reduced`]).
//!
//! The model is built on elastic end supports (both bone ends on springs) so the support
//! stiffnesses and dampings are parameters; the basis is trained on the seed's elastic runs
//! (6 and 8) for every input, and the defaults are run 8's laws and supports.
//!
//! The resource also carries the default parameters' state space in modal form
//! ([`LegModes`]), computed at packaging: the eigen-decomposition of the 700-state matrix takes
//! about a second, the slave's first step with it a few milliseconds.

use nalgebra::{DMatrix, DVector};
use serde::{Deserialize, Serialize};
use sha2::{Digest, Sha256};

use crate::leg::LegError;
use crate::leg::LegStateSpace;
use crate::leg::MeshDensity;
use crate::leg::{seed_training, LegTest};
use crate::leg::{ReducedLeg, ReductionSettings};
use crate::runtime::{DiagonalError, DiagonalLti};
use crate::subject::Subject;
use crate::viscoelastic::ThreeParameterSolid;
use crate::viscoelastic::{seed_run, ElasticSupports, EndConditions, LegRun};

pub const LEG_RESOURCE_FORMAT: &str = "tibiafmu-leg";
/// Version 2: the modal form of the defaults (`modes`).
pub const LEG_RESOURCE_VERSION: u32 = 2;

/// The tunable laws and supports of the leg FMU.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct LegParameters {
    pub bone: ThreeParameterSolid,
    pub flesh: ThreeParameterSolid,
    pub ligament: ThreeParameterSolid,
    pub supports: ElasticSupports,
}

impl LegParameters {
    /// Seed run 8 (flesh of runs 7-8, tight ligament, elastic supports).
    pub fn seed_run_8() -> Result<LegParameters, LegError> {
        Self::from_run(&seed_run(8).map_err(LegError::Law)?)
    }

    pub fn from_run(run: &LegRun) -> Result<LegParameters, LegError> {
        let need = |x: Option<ThreeParameterSolid>, what: &str| x.ok_or_else(|| LegError::Law(format!("run {} has no {what}", run.run)));
        let supports = match run.ends {
            EndConditions::Elastic(e) => e,
            EndConditions::Pinned => return Err(LegError::Law(format!("run {} is pinned; the leg FMU has elastic supports", run.run))),
        };
        Ok(LegParameters { bone: run.bone, flesh: need(run.flesh, "flesh")?, ligament: need(run.ligament, "ligament")?, supports })
    }

    /// As a run (for the state space); checks every law, naming the part.
    pub fn run(&self) -> Result<LegRun, LegError> {
        for (name, law) in [("bone", self.bone), ("flesh", self.flesh), ("ligament", self.ligament)] {
            law.validate().map_err(|e| LegError::Law(format!("{name}: {e}")))?;
        }
        self.supports.validate().map_err(|e| LegError::Law(format!("support: {e}")))?;
        Ok(LegRun {
            run: 0,
            bone: self.bone,
            flesh: Some(self.flesh),
            ligament: Some(self.ligament),
            ends: EndConditions::Elastic(self.supports),
        })
    }
}

/// The leg FMU's resource file (`resources/reduced.json`, told apart from the tibia's by
/// `format`). Matrices are stored row by row.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct LegResource {
    pub format: String,
    pub version: u32,
    pub subject_id: String,
    /// SHA-256 of everything below (the FMU's GUID).
    pub content_hash: String,
    pub mesh: [usize; 3],
    /// Reduced coordinates r.
    pub size: usize,
    /// The eight `Γᵀ K_g Γ` (r × r), [`crate::leg::ARRAY_NAMES`] order.
    pub arrays: Vec<Vec<f64>>,
    /// Input names and their reduced columns `Γᵀ b` (length r).
    pub inputs: Vec<String>,
    pub input_columns: Vec<Vec<f64>>,
    /// Accelerometer names and reading rows (length r); each reads along the drive direction.
    pub sensors: Vec<String>,
    pub sensor_rows: Vec<Vec<f64>>,
    /// Tibia gauge names and axial strain rows (length r, strain per unit coordinate).
    pub gauges: Vec<String>,
    pub gauge_rows: Vec<Vec<f64>>,
    pub defaults: LegParameters,
    /// The defaults' state space in modal form; absent when its eigenvector basis is too
    /// ill-conditioned to step with (the slave then steps densely).
    pub modes: Option<LegModes>,
}

/// A [`DiagonalLti`] as stored: matrices row by row.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct LegModes {
    /// Real eigenvalues [1/s].
    pub real: Vec<f64>,
    /// One eigenvalue `[re, im]` of each conjugate pair [1/s].
    pub pairs: Vec<[f64; 2]>,
    /// Eigenvector matrix `V` (states × states): state = V · modal coordinates.
    pub vectors: Vec<f64>,
    /// `V⁻¹ B` (states × inputs).
    pub input: Vec<f64>,
    /// κ₁ of the normalised `V` (see [`crate::runtime::CONDITION_LIMIT`]).
    pub condition: f64,
}

impl LegModes {
    pub fn of(form: &DiagonalLti) -> LegModes {
        LegModes {
            real: form.real.clone(),
            pairs: form.pairs.iter().map(|l| [l.re, l.im]).collect(),
            vectors: rows(&form.vectors),
            input: rows(&form.input),
            condition: form.condition,
        }
    }

    /// The form for `states` states and `inputs` inputs.
    pub fn form(&self, states: usize, inputs: usize) -> Result<DiagonalLti, DiagonalError> {
        let n = self.real.len() + 2 * self.pairs.len();
        if n != states || self.vectors.len() != n * n || self.input.len() != n * inputs {
            return Err(DiagonalError::Shape(format!(
                "{n} eigenvalues, {} vector and {} input numbers for {states} states and {inputs} inputs",
                self.vectors.len(),
                self.input.len()
            )));
        }
        DiagonalLti::from_parts(
            self.real.clone(),
            self.pairs.iter().map(|p| nalgebra::Complex::new(p[0], p[1])).collect(),
            DMatrix::from_row_slice(n, n, &self.vectors),
            DMatrix::from_row_slice(n, inputs, &self.input),
            self.condition,
        )
    }
}

/// The knee and ankle loads on the tibia node (DOF index in `[u_x, u_x', u_z, u_z']`, sign):
/// forces along x and z; moments about x and z, whose conjugate slopes are `u_z' = θ_x` and
/// `u_x' = −θ_z` (y toward the knee).
const JOINT_LOADS: [(&str, usize, f64); 4] = [("force.x", 0, 1.0), ("force.z", 2, 1.0), ("moment.x", 3, 1.0), ("moment.z", 1, -1.0)];

fn rows(m: &DMatrix<f64>) -> Vec<f64> {
    (0..m.nrows()).flat_map(|i| (0..m.ncols()).map(move |j| m[(i, j)])).collect()
}

impl LegResource {
    /// Builds the leg of `subject` at mesh `density`, trains the basis on every input for the
    /// seed's elastic runs, and projects everything the FMU needs.
    pub fn build(subject: &Subject, density: MeshDensity, settings: &ReductionSettings) -> Result<LegResource, LegError> {
        let test = LegTest::new(subject, density, false, "anteromedial_midshaft")?;
        let model = &test.model;
        let knee = model.mesh.y.len() - 1;
        let mut names = Vec::new();
        let mut vectors: Vec<DVector<f64>> = Vec::new();
        for (port, station) in [("knee", knee), ("ankle", 0)] {
            for (what, k, sign) in JOINT_LOADS {
                names.push(format!("{port}.{what}"));
                vectors.push(model.tibia_node_dof(station, k) * sign);
            }
        }
        names.push("shaker.force".into());
        vectors.push(test.drive.clone());
        let laws = seed_training(false)?;
        let red = ReducedLeg::build(model, &laws, &vectors, settings)?;
        let mut gauges = Vec::new();
        let mut gauge_rows = Vec::new();
        for g in &subject.gauges {
            let yg = subject.stations[g.station].y;
            let st = model.mesh.nearest_station(yg);
            gauges.push(g.name.clone());
            gauge_rows.push(red.project(&model.tibia_axial_strain(st, g.point)).as_slice().to_vec());
        }
        let sensors = vec!["drive_point".to_string(), "skin".to_string()];
        let sensor_rows = vec![
            red.project(&test.sensor(crate::leg::SensorSite::Bone)?).as_slice().to_vec(),
            red.project(&test.sensor(crate::leg::SensorSite::Skin)?).as_slice().to_vec(),
        ];
        let mut res = LegResource {
            format: LEG_RESOURCE_FORMAT.into(),
            version: LEG_RESOURCE_VERSION,
            subject_id: subject.id.clone(),
            content_hash: String::new(),
            mesh: [density.stations, density.around, density.layers],
            size: red.size(),
            arrays: red.arrays.iter().map(rows).collect(),
            inputs: names,
            input_columns: vectors.iter().map(|v| red.project(v).as_slice().to_vec()).collect(),
            sensors,
            sensor_rows,
            gauges,
            gauge_rows,
            defaults: LegParameters::seed_run_8()?,
            modes: None,
        };
        // from the resource's own numbers, exactly what the slave rebuilds
        let ss = LegStateSpace::from_reduced(&res.array_matrices(), &res.defaults.run()?, &res.input_matrix(), &res.sensor_matrix())?;
        res.modes = DiagonalLti::new(&ss.lti, ss.r..2 * ss.r).ok().map(|f| LegModes::of(&f));
        res.content_hash = res.hash();
        Ok(res)
    }

    fn hash(&self) -> String {
        let mut c = self.clone();
        c.content_hash.clear();
        let mut h = Sha256::new();
        h.update(serde_json::to_vec(&c).expect("resources serialise"));
        h.finalize().iter().map(|b| format!("{b:02x}")).collect()
    }

    pub fn to_json(&self) -> String {
        serde_json::to_string(self).expect("resources serialise")
    }

    /// Reads and checks a resource: format, version, sizes, finiteness, hash.
    pub fn from_json(text: &str) -> Result<LegResource, String> {
        let de = &mut serde_json::Deserializer::from_str(text);
        let r: LegResource = serde_path_to_error::deserialize(de).map_err(|e| format!("{}: {}", e.path(), e.inner()))?;
        if r.format != LEG_RESOURCE_FORMAT {
            return Err(format!("format: `{}` is not `{LEG_RESOURCE_FORMAT}`", r.format));
        }
        if r.version != LEG_RESOURCE_VERSION {
            return Err(format!("version: {} is not {LEG_RESOURCE_VERSION}", r.version));
        }
        let n = r.size;
        let check = |field: &str, v: &[Vec<f64>], len: usize| -> Result<(), String> {
            for (i, x) in v.iter().enumerate() {
                if x.len() != len {
                    return Err(format!("{field}[{i}]: {} numbers, expected {len}", x.len()));
                }
                if x.iter().any(|y| !y.is_finite()) {
                    return Err(format!("{field}[{i}]: not finite"));
                }
            }
            Ok(())
        };
        if r.arrays.len() != 8 {
            return Err(format!("arrays: {} arrays, expected 8", r.arrays.len()));
        }
        check("arrays", &r.arrays, n * n)?;
        check("input_columns", &r.input_columns, n)?;
        check("sensor_rows", &r.sensor_rows, n)?;
        check("gauge_rows", &r.gauge_rows, n)?;
        for (field, a, b) in [
            ("inputs", r.inputs.len(), r.input_columns.len()),
            ("sensors", r.sensors.len(), r.sensor_rows.len()),
            ("gauges", r.gauges.len(), r.gauge_rows.len()),
        ] {
            if a != b {
                return Err(format!("{field}: {a} names but {b} rows"));
            }
        }
        if let Some(m) = &r.modes {
            let states = 5 * n;
            let numbers = m.real.iter().chain(m.pairs.iter().flatten()).chain(&m.vectors).chain(&m.input).chain([&m.condition]);
            if numbers.into_iter().any(|x| !x.is_finite()) {
                return Err("modes: not finite".into());
            }
            m.form(states, r.inputs.len()).map_err(|e| format!("modes: {e}"))?;
        }
        if r.hash() != r.content_hash {
            return Err("content_hash: does not match the content (edited or corrupt)".into());
        }
        r.defaults.run().map_err(|e| format!("defaults: {e}"))?;
        Ok(r)
    }

    pub fn array_matrices(&self) -> Vec<DMatrix<f64>> {
        self.arrays.iter().map(|a| DMatrix::from_row_slice(self.size, self.size, a)).collect()
    }

    /// `Γᵀ B` (r × inputs).
    pub fn input_matrix(&self) -> DMatrix<f64> {
        DMatrix::from_fn(self.size, self.inputs.len(), |i, j| self.input_columns[j][i])
    }

    /// Sensor rows (sensors × r).
    pub fn sensor_matrix(&self) -> DMatrix<f64> {
        DMatrix::from_fn(self.sensors.len(), self.size, |i, j| self.sensor_rows[i][j])
    }
}
