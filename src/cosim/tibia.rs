//! The reduced tibia as a co-simulation slave, independent of any co-simulation standard:
//! named real variables (inputs, parameters, outputs) addressed by index, a step, the exact
//! partial derivatives of outputs with respect to inputs, and a serialisable snapshot.
//! The FMI 2.0 shim in `fmu/` maps these one to one; nothing here knows FMI.

use crate::beam::Rosette;
use crate::reduction::ReducedModel;
use crate::reduction::RIGID_MODES;
use crate::runtime::{Hold, ModalState, StepError};
use crate::runtime::{Outputs, Simulation};

/// What a variable is for.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Role {
    Input,
    /// Tunable parameter: may change between steps.
    Parameter,
    Output,
}

/// One real variable of the slave.
#[derive(Clone, Debug, PartialEq)]
pub struct Variable {
    pub name: String,
    pub description: String,
    pub role: Role,
    /// Unit name: `N`, `N.m`, `m/s2`, `m`, `rad`, `ustrain`, `1`.
    pub unit: &'static str,
    pub start: Option<f64>,
    pub min: Option<f64>,
    pub max: Option<f64>,
    /// For outputs: whether they depend directly (feedthrough) on the inputs.
    pub feedthrough: bool,
    /// For parameters: may change during the run (else only before initialization ends).
    pub tunable: bool,
}

/// The six rosette quantities, in output order.
pub const GAUGE_QUANTITIES: [&str; 6] = ["axial", "hoop", "shear", "principal_max", "principal_min", "shear_max"];

#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum Output {
    Gauge(usize, usize),
    Sensor(usize, usize),
    Interface(usize),
}

/// The variable list of a reduced model: inputs (the port loads), the damping ratio, then
/// outputs (gauge strains in microstrain, sensor accelerations, port displacements).
pub fn variables(rm: &ReducedModel) -> Vec<Variable> {
    let mut v = Vec::new();
    for name in &rm.inputs {
        let (port, rest) = name.split_once('.').unwrap_or((name, ""));
        let (what, axis) = rest.split_once('.').unwrap_or((rest, ""));
        let unit = if what == "force" { "N" } else { "N.m" };
        v.push(Variable {
            name: name.clone(),
            description: format!(
                "{what} on the tibia at the {port} joint centre, body-frame {axis} axis (X anterior, Y toward the knee, Z right)"
            ),
            role: Role::Input,
            unit,
            start: Some(0.0),
            min: None,
            max: None,
            feedthrough: false,
            tunable: false,
        });
    }
    v.push(Variable {
        name: "damping_ratio".into(),
        description: "modal damping ratio of every elastic mode (seed 000 measured 0.017-0.025)".into(),
        role: Role::Parameter,
        unit: "1",
        start: Some(rm.settings.damping_ratio),
        min: Some(0.0),
        max: Some(0.99),
        feedthrough: false,
        tunable: true,
    });
    v.push(Variable {
        name: "start_in_equilibrium".into(),
        description: "1: when initialization ends, the elastic state is set to the static (inertia-relief) deflection under the inputs, so a run that starts under load does not ring; 0: start at rest".into(),
        role: Role::Parameter,
        unit: "1",
        start: Some(0.0),
        min: Some(0.0),
        max: Some(1.0),
        feedthrough: false,
        tunable: false,
    });
    for g in &rm.gauges {
        for q in GAUGE_QUANTITIES {
            v.push(Variable {
                name: format!("{}.{q}", g.name),
                description: format!("{q} strain at {:?} gauge {} on the periosteal surface", g.kind, g.name).to_lowercase(),
                role: Role::Output,
                unit: "ustrain",
                start: None,
                min: None,
                max: None,
                feedthrough: false,
                tunable: false,
            });
        }
    }
    for s in &rm.sensors {
        for axis in ["x", "y", "z"] {
            v.push(Variable {
                name: format!("{}.acceleration.{axis}", s.name),
                description: format!("acceleration of accelerometer {} along body {axis} (rigid frame + elastic)", s.name),
                role: Role::Output,
                unit: "m/s2",
                start: None,
                min: None,
                max: None,
                feedthrough: true,
                tunable: false,
            });
        }
    }
    for p in &rm.ports {
        for (what, unit) in [("displacement", "m"), ("rotation", "rad")] {
            for axis in ["x", "y", "z"] {
                v.push(Variable {
                    name: format!("{}.{what}.{axis}", p.name),
                    description: format!("elastic {what} of the {} port in the floating body frame, {axis} axis", p.name),
                    role: Role::Output,
                    unit,
                    start: None,
                    min: None,
                    max: None,
                    feedthrough: false,
                    tunable: false,
                });
            }
        }
    }
    v
}

/// Why a variable access or step was refused.
#[derive(Debug, PartialEq, thiserror::Error)]
pub enum SlaveError {
    #[error("value reference {0} does not exist")]
    UnknownVariable(usize),
    #[error("variable `{0}` is an output and cannot be set")]
    NotSettable(String),
    #[error("variable `{0}`: value {1} is not finite")]
    NotFinite(String, f64),
    #[error("variable `{0}`: value {1} is outside [{2}, {3}]")]
    OutOfRange(String, f64, f64, f64),
    #[error("input derivatives of order {0} are not supported (only 1)")]
    DerivativeOrder(i32),
    #[error("variable `{0}` is not an input")]
    NotAnInput(String),
    #[error("parameter `{0}` is fixed: it can only be set before initialization ends")]
    Fixed(String),
    #[error(transparent)]
    Step(#[from] StepError),
    #[error("snapshot: {0}")]
    Snapshot(String),
    #[error("{0}")]
    Invalid(String),
}

/// A running tibia slave.
pub struct TibiaSlave {
    vars: Vec<Variable>,
    outputs_map: Vec<Output>,
    n_inputs: usize,
    sim: Simulation,
    inputs: Vec<f64>,
    slopes: Vec<f64>,
    damping: f64,
    /// `start_in_equilibrium` and whether fixed parameters are frozen (after initialization).
    equilibrium: bool,
    initialized: bool,
    time: f64,
    out: Outputs,
    /// Outputs are recomputed on the first read after an input, parameter or state changes.
    stale: bool,
    u1: Vec<f64>,
}

/// Magic header of snapshots, then a format version.
const SNAPSHOT_MAGIC: &[u8; 8] = b"TIBIAFMU";
const SNAPSHOT_VERSION: u32 = 1;

impl TibiaSlave {
    pub fn new(rm: ReducedModel) -> Result<TibiaSlave, SlaveError> {
        let vars = variables(&rm);
        let n_inputs = rm.inputs.len();
        let mut outputs_map = Vec::new();
        for g in 0..rm.gauges.len() {
            for q in 0..GAUGE_QUANTITIES.len() {
                outputs_map.push(Output::Gauge(g, q));
            }
        }
        for s in 0..rm.sensors.len() {
            for k in 0..3 {
                outputs_map.push(Output::Sensor(s, k));
            }
        }
        for i in 0..rm.interface.len() {
            outputs_map.push(Output::Interface(i));
        }
        let damping = rm.settings.damping_ratio;
        let sim = Simulation::new(rm)?;
        Ok(TibiaSlave {
            vars,
            outputs_map,
            n_inputs,
            sim,
            inputs: vec![0.0; n_inputs],
            slopes: vec![0.0; n_inputs],
            damping,
            equilibrium: false,
            initialized: false,
            time: 0.0,
            out: Outputs::default(),
            stale: true,
            u1: vec![0.0; n_inputs],
        })
    }

    pub fn variables(&self) -> &[Variable] {
        &self.vars
    }

    pub fn time(&self) -> f64 {
        self.time
    }

    pub fn set_time(&mut self, t: f64) {
        self.time = t;
    }

    /// Index of the first output variable (after the inputs and the two parameters).
    fn first_output(&self) -> usize {
        self.n_inputs + 2
    }

    /// Ends initialization: fixed parameters freeze, and with `start_in_equilibrium` the
    /// elastic state becomes the static deflection under the current inputs.
    pub fn initialize(&mut self) {
        if self.equilibrium {
            self.sim.equilibrate(&self.inputs);
        }
        self.initialized = true;
        self.refresh();
    }

    fn refresh(&mut self) {
        self.stale = true;
    }

    /// Sets an input or parameter (refusing outputs, non-finite and out-of-range values).
    pub fn set(&mut self, vr: usize, value: f64) -> Result<(), SlaveError> {
        let var = self.vars.get(vr).ok_or(SlaveError::UnknownVariable(vr))?;
        if var.role == Role::Output {
            return Err(SlaveError::NotSettable(var.name.clone()));
        }
        if !value.is_finite() {
            return Err(SlaveError::NotFinite(var.name.clone(), value));
        }
        if let (Some(lo), Some(hi)) = (var.min, var.max) {
            if value < lo || value > hi {
                return Err(SlaveError::OutOfRange(var.name.clone(), value, lo, hi));
            }
        }
        if var.role == Role::Parameter && !var.tunable && self.initialized {
            return Err(SlaveError::Fixed(var.name.clone()));
        }
        if vr < self.n_inputs {
            self.inputs[vr] = value;
        } else if vr == self.n_inputs {
            self.set_damping(value)?;
        } else {
            self.equilibrium = value > 0.5;
        }
        self.refresh();
        Ok(())
    }

    fn set_damping(&mut self, z: f64) -> Result<(), SlaveError> {
        if z == self.damping {
            return Ok(());
        }
        let mut rm = self.sim.model().clone();
        for m in rm.modes.iter_mut().filter(|m| !m.rigid) {
            m.damping_ratio = z;
        }
        let state = self.sim.state().clone();
        self.sim = Simulation::new(rm)?;
        self.sim.set_state(state);
        self.damping = z;
        Ok(())
    }

    /// Current value of any variable (outputs for the current state and inputs).
    pub fn get(&mut self, vr: usize) -> Result<f64, SlaveError> {
        if self.stale {
            self.sim.outputs(&self.inputs, &mut self.out);
            self.stale = false;
        }
        if vr < self.n_inputs {
            return Ok(self.inputs[vr]);
        }
        if vr == self.n_inputs {
            return Ok(self.damping);
        }
        if vr == self.n_inputs + 1 {
            return Ok(if self.equilibrium { 1.0 } else { 0.0 });
        }
        let o = *self.outputs_map.get(vr - self.first_output()).ok_or(SlaveError::UnknownVariable(vr))?;
        Ok(match o {
            Output::Gauge(g, q) => rosette_value(&self.out.gauges[g], q) * 1e6,
            Output::Sensor(s, k) => self.out.sensors[s][k],
            Output::Interface(i) => self.out.interface[i],
        })
    }

    /// Sets dⁿu/dtⁿ of an input for the next step (order 1: a linearly varying input).
    pub fn set_input_derivative(&mut self, vr: usize, order: i32, value: f64) -> Result<(), SlaveError> {
        check_input_derivative(&self.vars, vr, order, value)?;
        self.slopes[vr] = value;
        Ok(())
    }

    /// Advances from the current time by h: inputs held, or linear with the slopes set by
    /// [`TibiaSlave::set_input_derivative`] (first-order hold), exactly. Slopes apply to this step.
    pub fn do_step(&mut self, h: f64) -> Result<(), SlaveError> {
        let foh = self.slopes.iter().any(|&s| s != 0.0);
        if foh {
            for i in 0..self.n_inputs {
                self.u1[i] = self.inputs[i] + self.slopes[i] * h;
            }
            self.sim.step(h, Hold::First, &self.inputs, Some(&self.u1))?;
            self.inputs.copy_from_slice(&self.u1);
            self.slopes.iter_mut().for_each(|s| *s = 0.0);
        } else {
            self.sim.step(h, Hold::Zero, &self.inputs, None)?;
        }
        self.time += h;
        self.refresh();
        Ok(())
    }

    /// ∂output/∂input at constant state: nonzero only for accelerations (direct feedthrough).
    pub fn directional_derivative(&self, unknown: usize, known: usize) -> Result<f64, SlaveError> {
        if unknown >= self.vars.len() {
            return Err(SlaveError::UnknownVariable(unknown));
        }
        if known >= self.vars.len() {
            return Err(SlaveError::UnknownVariable(known));
        }
        if known >= self.n_inputs {
            return Err(SlaveError::NotAnInput(self.vars[known].name.clone()));
        }
        if unknown < self.first_output() {
            return Ok(if unknown == known { 1.0 } else { 0.0 });
        }
        let rm = self.sim.model();
        Ok(match self.outputs_map[unknown - self.first_output()] {
            Output::Sensor(s, k) => rm.sensors[s].rows[k].iter().zip(&rm.input_matrix).map(|(a, b)| a * b[known]).sum(),
            Output::Gauge(..) | Output::Interface(_) => 0.0,
        })
    }

    /// d/dt of an output now (order 1), from the modal velocities and, for accelerations,
    /// the input slopes.
    pub fn output_derivative(&self, vr: usize) -> Result<f64, SlaveError> {
        if vr < self.first_output() || vr >= self.vars.len() {
            return Err(SlaveError::UnknownVariable(vr));
        }
        let rm = self.sim.model();
        let st = self.sim.state();
        let dot = |row: &[f64], x: &[f64]| -> f64 { row[RIGID_MODES..].iter().zip(x).map(|(a, b)| a * b).sum() };
        Ok(match self.outputs_map[vr - self.first_output()] {
            Output::Gauge(g, q) => {
                let gm = &rm.gauges[g];
                let (a, s) = (dot(&gm.axial, &st.p), dot(&gm.shear, &st.p));
                let (da, ds) = (dot(&gm.axial, &st.v), dot(&gm.shear, &st.v));
                // Mohr: c = (a+h)/2, r = √(((a−h)/2)² + (s/2)²), ε1,2 = c ± r, γmax = 2r
                let (h, dh) = (-gm.poisson * a, -gm.poisson * da);
                let (x, dx) = (0.5 * (a - h), 0.5 * (da - dh));
                let r = (x * x + 0.25 * s * s).sqrt();
                let dr = if r > 0.0 { (x * dx + 0.25 * s * ds) / r } else { (dx * dx + 0.25 * ds * ds).sqrt() };
                let dc = 0.5 * (da + dh);
                1e6 * [da, dh, ds, dc + dr, dc - dr, 2.0 * dr][q]
            }
            Output::Sensor(sn, k) => {
                // d/dt (Σ rows·p̈): rigid part rows·B u̇, elastic part rows·(B u̇ − 2ζω p̈ − ω² ṗ)
                let row = &rm.sensors[sn].rows[k];
                let mut d = 0.0;
                let mut acc = vec![0.0; st.p.len()];
                self.sim.elastic_accelerations(&self.inputs, &mut acc);
                for (i, r) in row.iter().enumerate() {
                    let bu: f64 = rm.input_matrix[i].iter().zip(&self.slopes).map(|(a, b)| a * b).sum();
                    d += r * if i < RIGID_MODES {
                        bu
                    } else {
                        let e = i - RIGID_MODES;
                        let m = &rm.modes[i];
                        bu - 2.0 * m.damping_ratio * m.omega * acc[e] - m.omega * m.omega * st.v[e]
                    };
                }
                d
            }
            Output::Interface(i) => dot(&rm.interface[i], &st.v),
        })
    }

    /// Back to the start values at rest.
    pub fn reset(&mut self) -> Result<(), SlaveError> {
        self.set_damping(self.sim.model().settings.damping_ratio)?;
        self.sim.reset();
        self.inputs.iter_mut().for_each(|u| *u = 0.0);
        self.slopes.iter_mut().for_each(|u| *u = 0.0);
        self.time = 0.0;
        self.equilibrium = false;
        self.initialized = false;
        self.refresh();
        Ok(())
    }

    /// The complete dynamic state as bytes: magic, version, sizes, then little-endian f64s.
    pub fn snapshot(&self) -> Vec<u8> {
        let st = self.sim.state();
        let mut b = Vec::with_capacity(32 + 8 * (3 + self.inputs.len() * 2 + st.p.len() * 2));
        b.extend_from_slice(SNAPSHOT_MAGIC);
        b.extend_from_slice(&SNAPSHOT_VERSION.to_le_bytes());
        b.extend_from_slice(&(self.inputs.len() as u32).to_le_bytes());
        b.extend_from_slice(&(st.p.len() as u32).to_le_bytes());
        for x in [self.time, self.damping].iter().chain(&self.inputs).chain(&self.slopes).chain(&st.p).chain(&st.v) {
            b.extend_from_slice(&x.to_le_bytes());
        }
        b
    }

    /// Checks that bytes are a snapshot this slave can restore.
    pub fn check_snapshot(&self, b: &[u8]) -> Result<(), SlaveError> {
        self.parse_snapshot(b).map(|_| ())
    }

    fn parse_snapshot(&self, b: &[u8]) -> Result<Vec<f64>, SlaveError> {
        let err = |m: &str| SlaveError::Snapshot(m.into());
        if b.len() < 20 || &b[..8] != SNAPSHOT_MAGIC {
            return Err(err("not a tibiafmu state (bad magic header)"));
        }
        let word = |i: usize| u32::from_le_bytes(b[i..i + 4].try_into().unwrap());
        if word(8) != SNAPSHOT_VERSION {
            return Err(err(&format!("state version {} is not {SNAPSHOT_VERSION}", word(8))));
        }
        let (ni, nm) = (word(12) as usize, word(16) as usize);
        if ni != self.inputs.len() || nm != self.sim.state().p.len() {
            return Err(err(&format!(
                "state is for {ni} inputs and {nm} modes, this model has {} and {}",
                self.inputs.len(),
                self.sim.state().p.len()
            )));
        }
        let need = 20 + 8 * (2 + 2 * ni + 2 * nm);
        if b.len() != need {
            return Err(err(&format!("state has {} bytes, expected {need}", b.len())));
        }
        let vals: Vec<f64> = b[20..].chunks_exact(8).map(|c| f64::from_le_bytes(c.try_into().unwrap())).collect();
        if vals.iter().any(|v| !v.is_finite()) || !(0.0..1.0).contains(&vals[1]) {
            return Err(err("state holds non-finite numbers or an invalid damping ratio"));
        }
        Ok(vals)
    }

    /// Restores a snapshot taken from any slave of the same reduced model.
    pub fn restore(&mut self, b: &[u8]) -> Result<(), SlaveError> {
        let vals = self.parse_snapshot(b)?;
        let (ni, nm) = (self.inputs.len(), self.sim.state().p.len());
        self.set_damping(vals[1])?;
        self.time = vals[0];
        self.inputs.copy_from_slice(&vals[2..2 + ni]);
        self.slopes.copy_from_slice(&vals[2 + ni..2 + 2 * ni]);
        let p = vals[2 + 2 * ni..2 + 2 * ni + nm].to_vec();
        let v = vals[2 + 2 * ni + nm..].to_vec();
        self.sim.set_state(ModalState { p, v });
        self.refresh();
        Ok(())
    }
}

fn rosette_value(r: &Rosette, q: usize) -> f64 {
    [r.axial, r.hoop, r.shear, r.principal_max, r.principal_min, r.shear_max][q]
}

/// A slave of either model, chosen by the resource's `format`.
pub enum Slave {
    Tibia(TibiaSlave),
    Leg(crate::cosim::LegSlave),
}

macro_rules! each {
    ($self:ident, $s:ident => $e:expr) => {
        match $self {
            Slave::Tibia($s) => $e,
            Slave::Leg($s) => $e,
        }
    };
}

impl Slave {
    pub fn new(rm: ReducedModel) -> Result<Slave, SlaveError> {
        TibiaSlave::new(rm).map(Slave::Tibia)
    }

    /// Reads a resource file (the tibia's reduced model or the leg's, told apart by its
    /// `format` field) and returns the slave and the content hash its GUID derives from.
    pub fn from_resource(text: &str) -> Result<(Slave, String), String> {
        #[derive(serde::Deserialize)]
        struct Head {
            format: String,
        }
        let head: Head = serde_json::from_str(text).map_err(|e| format!("format: {e}"))?;
        if head.format == crate::leg::FORMAT {
            let res = crate::leg::LegResource::from_json(text)?;
            let hash = res.content_hash.clone();
            let s = crate::cosim::LegSlave::new(res).map_err(|e| format!("leg model rejected: {e}"))?;
            return Ok((Slave::Leg(s), hash));
        }
        let rm = ReducedModel::from_json(text).map_err(|e| e.to_string())?;
        let hash = rm.content_hash.clone();
        Ok((Slave::new(rm).map_err(|e| format!("reduced model rejected: {e}"))?, hash))
    }

    pub fn variables(&self) -> &[Variable] {
        each!(self, s => s.variables())
    }
    pub fn time(&self) -> f64 {
        each!(self, s => s.time())
    }
    pub fn set_time(&mut self, t: f64) {
        each!(self, s => s.set_time(t))
    }
    pub fn initialize(&mut self) -> Result<(), SlaveError> {
        match self {
            Slave::Tibia(s) => {
                s.initialize();
                Ok(())
            }
            Slave::Leg(s) => s.initialize(),
        }
    }
    pub fn set(&mut self, vr: usize, value: f64) -> Result<(), SlaveError> {
        each!(self, s => s.set(vr, value))
    }
    pub fn get(&mut self, vr: usize) -> Result<f64, SlaveError> {
        each!(self, s => s.get(vr))
    }
    pub fn set_input_derivative(&mut self, vr: usize, order: i32, value: f64) -> Result<(), SlaveError> {
        each!(self, s => s.set_input_derivative(vr, order, value))
    }
    pub fn do_step(&mut self, h: f64) -> Result<(), SlaveError> {
        each!(self, s => s.do_step(h))
    }
    pub fn directional_derivative(&mut self, unknown: usize, known: usize) -> Result<f64, SlaveError> {
        each!(self, s => s.directional_derivative(unknown, known))
    }
    pub fn output_derivative(&mut self, vr: usize) -> Result<f64, SlaveError> {
        each!(self, s => s.output_derivative(vr))
    }
    pub fn reset(&mut self) -> Result<(), SlaveError> {
        each!(self, s => s.reset())
    }
    pub fn snapshot(&self) -> Vec<u8> {
        each!(self, s => s.snapshot())
    }
    pub fn check_snapshot(&self, b: &[u8]) -> Result<(), SlaveError> {
        each!(self, s => s.check_snapshot(b))
    }
    pub fn restore(&mut self, b: &[u8]) -> Result<(), SlaveError> {
        each!(self, s => s.restore(b))
    }
}

/// Checks a `set_input_derivative` call (both slaves): an input, order 1, a finite value.
pub(crate) fn check_input_derivative(vars: &[Variable], vr: usize, order: i32, value: f64) -> Result<(), SlaveError> {
    let var = vars.get(vr).ok_or(SlaveError::UnknownVariable(vr))?;
    if var.role != Role::Input {
        return Err(SlaveError::NotAnInput(var.name.clone()));
    }
    if order != 1 {
        return Err(SlaveError::DerivativeOrder(order));
    }
    if !value.is_finite() {
        return Err(SlaveError::NotFinite(var.name.clone(), value));
    }
    Ok(())
}
