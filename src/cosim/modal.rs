//! The slave of a reduced-model file (the beam's and the solid twin's): the port loads in,
//! the modal damping ratio as a tunable parameter, gauge rosettes, accelerations and port
//! displacements out, stepped exactly by the floating frame ([`crate::runtime`]).
//!
//! Both bodies write the same file, so they share everything but their identity: a
//! [`ModalBody`] says which reduced models are its own, what they are called and how their
//! state blobs are marked, and `ModalSlave<B>` is the slave of body `B`.

use std::marker::PhantomData;

use crate::cosim::{
    boolean, check_input_derivative, check_restored, check_set, check_set_boolean, identity_derivative, real, snapshot, About, Kind, Role,
    Slave, SlaveError, Variable,
};
use crate::reduction::ReducedModel;
use crate::reduction::RIGID_MODES;
use crate::rosette::{Rosette, QUANTITIES};
use crate::runtime::{Hold, ModalState};
use crate::runtime::{Outputs, Simulation};

/// What tells apart bodies that run the modal machinery.
pub trait ModalBody: Send + 'static {
    /// The C identifier of the model ([`About::identifier`]).
    const IDENTIFIER: &'static str;
    /// What the body is, in messages (`solid twin`).
    const BODY: &'static str;
    /// Magic of its state blobs, and what it is called in messages.
    const SNAPSHOT: (&'static [u8; 8], &'static str);
    /// Whether a reduced model is of this body (its settings say which).
    fn is_of(rm: &ReducedModel) -> bool;
    /// Names, description and notes of a reduced model of this body.
    fn about(rm: &ReducedModel) -> About;
}

#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum Output {
    Gauge(usize, usize),
    Sensor(usize, usize),
    Interface(usize),
}

/// The variable list of a reduced model: inputs (the port loads), the damping ratio and the
/// equilibrium start (a Boolean), then outputs (gauge strains in microstrain, sensor accelerations, port
/// displacements).
pub fn modal_variables(rm: &ReducedModel) -> Vec<Variable> {
    let mut v = Vec::new();
    for name in &rm.inputs {
        // `<port>.<force|moment>.<axis>`; a muscle port's name has dots of its own
        let (head, axis) = name.rsplit_once('.').unwrap_or((name, ""));
        let (port, what) = head.rsplit_once('.').unwrap_or((head, ""));
        let unit = if what == "force" { "N" } else { "N.m" };
        let place = match port.strip_prefix("muscle.") {
            Some(point) => format!("gait2392 muscle path point {point}"),
            None => format!("{port} joint centre"),
        };
        v.push(Variable {
            name: name.clone(),
            description: format!("{what} on the tibia at the {place}, body-frame {axis} axis (X anterior, Y toward the knee, Z right)"),
            role: Role::Input,
            kind: Kind::Real,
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
        kind: Kind::Real,
        unit: "1",
        start: Some(rm.settings.damping_ratio),
        min: Some(0.0),
        max: Some(0.99),
        feedthrough: false,
        tunable: true,
    });
    v.push(Variable {
        name: "start_in_equilibrium".into(),
        description: "true: when initialization ends, the elastic state is set to the static (inertia-relief) deflection under the inputs, so a run that starts under load does not ring; false: start at rest".into(),
        role: Role::Parameter,
        kind: Kind::Boolean,
        unit: "",
        start: Some(0.0),
        min: None,
        max: None,
        feedthrough: false,
        tunable: false,
    });
    for g in &rm.gauges {
        for q in QUANTITIES {
            v.push(Variable {
                name: format!("{}.{q}", g.name),
                description: format!("{q} strain at {:?} gauge {} on the periosteal surface", g.kind, g.name).to_lowercase(),
                role: Role::Output,
                kind: Kind::Real,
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
                kind: Kind::Real,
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
                    kind: Kind::Real,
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

/// A running slave of a reduced model of body `B`.
pub struct ModalSlave<B: ModalBody> {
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
    /// The state and inputs before a step, to put back if the step is refused.
    saved: ModalState,
    saved_inputs: Vec<f64>,
    body: PhantomData<B>,
}

impl<B: ModalBody> ModalSlave<B> {
    /// The C identifier of the model.
    pub const IDENTIFIER: &'static str = B::IDENTIFIER;

    /// A slave at rest; refuses a reduced model of another body.
    pub fn new(rm: ReducedModel) -> Result<ModalSlave<B>, SlaveError> {
        if !B::is_of(&rm) {
            return Err(SlaveError::Invalid(format!("the reduced model is not of the {}", B::BODY)));
        }
        let vars = modal_variables(&rm);
        let n_inputs = rm.inputs.len();
        let mut outputs_map = Vec::new();
        for g in 0..rm.gauges.len() {
            for q in 0..QUANTITIES.len() {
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
        let n_modes = sim.state().p.len();
        Ok(ModalSlave {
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
            saved: ModalState::zeros(n_modes),
            saved_inputs: vec![0.0; n_inputs],
            body: PhantomData,
        })
    }

    /// The reduced model this slave runs.
    pub fn model(&self) -> &ReducedModel {
        self.sim.model()
    }

    /// Index of the first output variable (after the inputs and the two parameters).
    fn first_output(&self) -> usize {
        self.n_inputs + 2
    }

    fn refresh(&mut self) {
        self.stale = true;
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

    /// Blobs: time, damping ratio, inputs, slopes, modal coordinates and velocities, then the
    /// switches `start_in_equilibrium` and initialized.
    fn layout<'a>(&self, sizes: &'a [(&'static str, usize); 2]) -> snapshot::Layout<'a> {
        let (ni, nm) = (sizes[0].1, sizes[1].1);
        snapshot::Layout { magic: B::SNAPSHOT.0, what: B::SNAPSHOT.1, sizes, values: 2 + 2 * ni + 2 * nm + 2 }
    }

    fn sizes(&self) -> [(&'static str, usize); 2] {
        [("inputs", self.inputs.len()), ("modes", self.sim.state().p.len())]
    }

    /// The blob's values and its switches (`start_in_equilibrium`, initialized), checked as
    /// `set` checks them.
    fn parse_snapshot(&self, b: &[u8]) -> Result<(Vec<f64>, bool, bool), SlaveError> {
        let sizes = self.sizes();
        let vals = snapshot::read(&self.layout(&sizes), b)?;
        let ni = self.n_inputs;
        for (vr, &x) in vals[2..2 + ni].iter().enumerate() {
            check_restored(&self.vars, vr, x)?;
        }
        check_restored(&self.vars, ni, vals[1])?;
        let n = vals.len();
        let equilibrium = snapshot::switch(vals[n - 2], "start_in_equilibrium")?;
        let initialized = snapshot::switch(vals[n - 1], "initialized")?;
        Ok((vals, equilibrium, initialized))
    }

    /// An output's value as reported (gauge strains in microstrain).
    fn reported(&self, o: Output) -> f64 {
        match o {
            Output::Gauge(g, q) => self.out.gauges[g].values()[q] * 1e6,
            Output::Sensor(s, k) => self.out.sensors[s][k],
            Output::Interface(i) => self.out.interface[i],
        }
    }

    /// The first quantity that is not finite in the state and the outputs just computed.
    fn non_finite(&self) -> Option<(String, f64)> {
        let st = self.sim.state();
        if let Some(&x) = st.p.iter().chain(&st.v).find(|x| !x.is_finite()) {
            return Some(("the modal state".into(), x));
        }
        let first = self.first_output();
        self.outputs_map
            .iter()
            .enumerate()
            .map(|(k, &o)| (k, self.reported(o)))
            .find(|(_, y)| !y.is_finite())
            .map(|(k, y)| (format!("`{}`", self.vars[first + k].name), y))
    }

    fn keep_state(&mut self) {
        let st = self.sim.state();
        self.saved.p.copy_from_slice(&st.p);
        self.saved.v.copy_from_slice(&st.v);
    }
}

impl<B: ModalBody> Slave for ModalSlave<B> {
    fn about(&self) -> About {
        B::about(self.sim.model())
    }

    fn variables(&self) -> &[Variable] {
        &self.vars
    }

    fn time(&self) -> f64 {
        self.time
    }

    fn set_time(&mut self, t: f64) {
        self.time = t;
    }

    /// Ends initialization: fixed parameters freeze, and with `start_in_equilibrium` the
    /// elastic state becomes the static deflection under the current inputs (refused if that
    /// is not finite).
    fn initialize(&mut self) -> Result<(), SlaveError> {
        if self.equilibrium {
            self.keep_state();
            self.sim.equilibrate(&self.inputs);
            let st = self.sim.state();
            if let Some(&x) = st.p.iter().chain(&st.v).find(|x| !x.is_finite()) {
                self.sim.set_state(self.saved.clone());
                let (action, what) = ("the equilibrium start".into(), "the modal state".into());
                return Err(SlaveError::StateNotFinite { action, what, value: x });
            }
        }
        self.initialized = true;
        self.refresh();
        Ok(())
    }

    fn is_initialized(&self) -> bool {
        self.initialized
    }

    fn set(&mut self, vr: usize, value: f64) -> Result<(), SlaveError> {
        check_set(&self.vars, vr, value, self.initialized)?;
        if vr < self.n_inputs {
            self.inputs[vr] = value;
        } else {
            self.set_damping(value)?;
        }
        self.refresh();
        Ok(())
    }

    fn set_boolean(&mut self, vr: usize, value: bool) -> Result<(), SlaveError> {
        check_set_boolean(&self.vars, vr, self.initialized)?;
        self.equilibrium = value;
        self.refresh();
        Ok(())
    }

    fn get_boolean(&mut self, vr: usize) -> Result<bool, SlaveError> {
        boolean(&self.vars, vr)?;
        Ok(self.equilibrium)
    }

    fn get(&mut self, vr: usize) -> Result<f64, SlaveError> {
        real(&self.vars, vr)?;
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
        let o = *self.outputs_map.get(vr - self.first_output()).ok_or(SlaveError::UnknownVariable(vr))?;
        Ok(self.reported(o))
    }

    fn set_input_derivative(&mut self, vr: usize, order: i32, value: f64) -> Result<(), SlaveError> {
        check_input_derivative(&self.vars, vr, order, value)?;
        self.slopes[vr] = value;
        Ok(())
    }

    /// The outputs at the step's end are computed with it (a read reuses them): a step whose
    /// state or outputs are not finite is undone.
    fn do_step(&mut self, h: f64) -> Result<(), SlaveError> {
        self.keep_state();
        self.saved_inputs.copy_from_slice(&self.inputs);
        let foh = self.slopes.iter().any(|&s| s != 0.0);
        if foh {
            for i in 0..self.n_inputs {
                self.u1[i] = self.inputs[i] + self.slopes[i] * h;
            }
            // a refused step leaves the state untouched (runtime::Stepper::step)
            self.sim.step(h, Hold::First, &self.inputs, Some(&self.u1))?;
            self.inputs.copy_from_slice(&self.u1);
        } else {
            self.sim.step(h, Hold::Zero, &self.inputs, None)?;
        }
        self.sim.outputs(&self.inputs, &mut self.out);
        if let Some((what, value)) = self.non_finite() {
            self.sim.set_state(self.saved.clone());
            self.inputs.copy_from_slice(&self.saved_inputs);
            self.refresh();
            return Err(SlaveError::StateNotFinite { action: format!("the step from t = {}", self.time), what, value });
        }
        if foh {
            self.slopes.iter_mut().for_each(|s| *s = 0.0);
        }
        self.time += h;
        self.stale = false;
        Ok(())
    }

    /// Nonzero only for accelerations (direct feedthrough).
    fn directional_derivative(&mut self, unknown: usize, known: usize) -> Result<f64, SlaveError> {
        if let Some(d) = identity_derivative(&self.vars, unknown, known)? {
            return Ok(d);
        }
        let rm = self.sim.model();
        Ok(match self.outputs_map[unknown - self.first_output()] {
            Output::Sensor(s, k) => rm.sensors[s].rows[k].iter().zip(&rm.input_matrix).map(|(a, b)| a * b[known]).sum(),
            Output::Gauge(..) | Output::Interface(_) => 0.0,
        })
    }

    /// From the modal velocities and, for accelerations, the input slopes.
    fn output_derivative(&mut self, vr: usize) -> Result<f64, SlaveError> {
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
                let rate = Rosette::at_free_surface(a, s, gm.poisson).rate(da, -gm.poisson * da, ds);
                1e6 * rate.values()[q]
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

    fn reset(&mut self) -> Result<(), SlaveError> {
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

    fn snapshot(&mut self) -> Vec<u8> {
        let st = self.sim.state();
        let sizes = self.sizes();
        let switches = [self.equilibrium, self.initialized].map(|b| if b { 1.0 } else { 0.0 });
        let values = [self.time, self.damping].into_iter().chain(self.inputs.iter().chain(&self.slopes).chain(&st.p).chain(&st.v).copied());
        snapshot::write(&self.layout(&sizes), values.chain(switches))
    }

    fn check_snapshot(&self, b: &[u8]) -> Result<(), SlaveError> {
        self.parse_snapshot(b).map(|_| ())
    }

    fn restore(&mut self, b: &[u8]) -> Result<(), SlaveError> {
        let (vals, equilibrium, initialized) = self.parse_snapshot(b)?;
        let (ni, nm) = (self.inputs.len(), self.sim.state().p.len());
        self.set_damping(vals[1])?;
        self.time = vals[0];
        self.inputs.copy_from_slice(&vals[2..2 + ni]);
        self.slopes.copy_from_slice(&vals[2 + ni..2 + 2 * ni]);
        let p = vals[2 + 2 * ni..2 + 2 * ni + nm].to_vec();
        let v = vals[2 + 2 * ni + nm..2 + 2 * ni + 2 * nm].to_vec();
        self.sim.set_state(ModalState { p, v });
        (self.equilibrium, self.initialized) = (equilibrium, initialized);
        self.refresh();
        Ok(())
    }
}

/// The documentation notes both modal bodies share: the frame and conventions, and the
/// model's numbers.
pub(crate) fn common_notes(rm: &ReducedModel) -> [String; 2] {
    let basis = if rm.settings.inertia_relief_vectors {
        "inertia relief; the basis holds the six inertia-relief vectors, so the quasi-static deformation under unbalanced loads is exact"
    } else {
        "inertia relief on the Craig-Bampton basis alone"
    };
    let mp = &rm.mass_properties;
    [
        format!(
            "Body frame: origin at the ankle joint centre, +Y along the long axis toward the knee, +X anterior, +Z right. Inputs are the loads on the tibia at the joint centres (N, N·m, body axes). The body floats: the rigid-body part of unbalanced loads accelerates the frame (reported in the accelerations), the deformation is computed in the floating frame ({basis}). Strains in microstrain."
        ),
        format!(
            "Subject {}, content hash {}, {} modal coordinates (6 rigid-body), damping ratio {}. Mass {:.4} kg, centre of mass ({:.4}, {:.4}, {:.4}) m.",
            rm.subject_id,
            rm.content_hash,
            rm.n_modes(),
            rm.settings.damping_ratio,
            mp.mass,
            mp.center_of_mass[0],
            mp.center_of_mass[1],
            mp.center_of_mass[2],
        ),
    ]
}
