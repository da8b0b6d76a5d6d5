//! The viscoelastic leg as a co-simulation slave (the FMU's leg variant): inputs the knee
//! and ankle loads on the tibia and the shaker force, tunable parameters the B values of the
//! three laws and the support springs and dashpots, outputs tibia gauge axial strains and
//! accelerations. A parameter change marks the state space stale; it is rebuilt from the
//! resource's reduced arrays before the next read or step (the coordinates and internal
//! variables carry over: the state's meaning does not depend on the parameters), and the
//! exact step for the last step size is recomputed.

use nalgebra::{DMatrix, DVector};

use crate::cosim::{
    check_input_derivative, check_restored, check_set, identity_derivative, snapshot, About, Kind, Role, Slave, SlaveError, Variable,
};
use crate::leg::LegStateSpace;
use crate::leg::{LegParameters, LegResource};
use crate::runtime::LtiStep;

/// Magic of the leg's state blobs, and what it is called in messages.
const SNAPSHOT: (&[u8; 8], &str) = (b"TIBIALEG", "tibiafmu leg");

/// Parameter names, units and descriptions, in [`params_to_vec`] order.
const PARAMETERS: [(&str, &str, &str); 16] = [
    ("bone.B1", "Pa", "bone B1: unrelaxed deviatoric modulus term"),
    ("bone.B2", "Pa", "bone B2: relaxed deviatoric modulus"),
    ("bone.B3", "1/s", "bone B3: relaxation rate"),
    ("bone.B4", "Pa", "bone B4: hydrostatic modulus"),
    ("flesh.B1", "Pa", "soft tissue B1"),
    ("flesh.B2", "Pa", "soft tissue B2"),
    ("flesh.B3", "1/s", "soft tissue B3"),
    ("flesh.B4", "Pa", "soft tissue B4"),
    ("ligament.B1", "Pa", "interosseous ligament B1"),
    ("ligament.B2", "Pa", "interosseous ligament B2"),
    ("ligament.B3", "1/s", "interosseous ligament B3"),
    ("ligament.B4", "Pa", "interosseous ligament B4"),
    ("support.translational_stiffness", "N/m", "translational spring per bone end (both transverse directions)"),
    ("support.rotational_stiffness", "N.m/rad", "rotational spring per bone end (both bending rotations)"),
    ("support.translational_damping", "N.s/m", "translational dashpot per bone end"),
    ("support.rotational_damping", "N.m.s/rad", "rotational dashpot per bone end"),
];

fn params_to_vec(p: &LegParameters) -> [f64; 16] {
    let s = &p.supports;
    [
        p.bone.b1,
        p.bone.b2,
        p.bone.b3,
        p.bone.b4,
        p.flesh.b1,
        p.flesh.b2,
        p.flesh.b3,
        p.flesh.b4,
        p.ligament.b1,
        p.ligament.b2,
        p.ligament.b3,
        p.ligament.b4,
        s.translational,
        s.rotational,
        s.translational_damping,
        s.rotational_damping,
    ]
}

fn params_from_vec(v: &[f64]) -> LegParameters {
    use crate::viscoelastic::ThreeParameterSolid as L;
    let law = |i: usize| L { b1: v[i], b2: v[i + 1], b3: v[i + 2], b4: v[i + 3] };
    LegParameters {
        bone: law(0),
        flesh: law(4),
        ligament: law(8),
        supports: crate::viscoelastic::ElasticSupports {
            translational: v[12],
            rotational: v[13],
            translational_damping: v[14],
            rotational_damping: v[15],
        },
    }
}

/// The variables of a leg resource: inputs, parameters, gauge strains, accelerations.
fn leg_variables(res: &LegResource) -> Vec<Variable> {
    let mut v = Vec::new();
    let var = |name: String, description: String, role, unit, start, min| Variable {
        name,
        description,
        role,
        kind: Kind::Real,
        unit,
        start,
        min,
        max: None,
        feedthrough: role == Role::Output && unit == "m/s2",
        tunable: role == Role::Parameter,
    };
    for name in &res.inputs {
        let unit = if name.contains("moment") { "N.m" } else { "N" };
        let desc = if name == "shaker.force" {
            "shaker force on the tibia at the anteromedial midshaft, along the outward radial direction".to_string()
        } else {
            format!("{name} on the tibia at its end node (x anterior, y toward the knee, z right); bending only, no axial load")
        };
        v.push(var(name.clone(), desc, Role::Input, unit, Some(0.0), None));
    }
    for ((name, unit, desc), value) in PARAMETERS.iter().zip(params_to_vec(&res.defaults)) {
        v.push(var(name.to_string(), desc.to_string(), Role::Parameter, unit, Some(value), Some(0.0)));
    }
    for g in &res.gauges {
        v.push(var(
            format!("{g}.axial"),
            format!("axial strain at tibia gauge {g} (bending of the leg's beam)"),
            Role::Output,
            "ustrain",
            None,
            None,
        ));
    }
    for s in &res.sensors {
        v.push(var(
            format!("{s}.acceleration"),
            format!("acceleration along the drive direction, accelerometer {s}"),
            Role::Output,
            "m/s2",
            None,
            None,
        ));
    }
    v
}

/// A running leg slave.
pub struct LegSlave {
    res: LegResource,
    vars: Vec<Variable>,
    arrays: Vec<DMatrix<f64>>,
    gb: DMatrix<f64>,
    cs: DMatrix<f64>,
    /// Strain rows on the coordinates (gauges × r).
    gs: DMatrix<f64>,
    params: [f64; 16],
    ss: Option<LegStateSpace>,
    step: Option<LtiStep>,
    x: DVector<f64>,
    tmp: DVector<f64>,
    inputs: DVector<f64>,
    slopes: DVector<f64>,
    u1: DVector<f64>,
    /// The state and inputs before a step, to put back if the step is refused.
    saved_x: DVector<f64>,
    saved_inputs: DVector<f64>,
    time: f64,
    initialized: bool,
}

impl LegSlave {
    /// The C identifier of the model.
    pub const IDENTIFIER: &'static str = "tibiafmu_leg";

    pub fn new(res: LegResource) -> Result<LegSlave, SlaveError> {
        let r = res.size;
        let arrays = res.array_matrices();
        let (gb, cs) = (res.input_matrix(), res.sensor_matrix());
        let gs = DMatrix::from_fn(res.gauges.len(), r, |i, j| res.gauge_rows[i][j]);
        let m = res.inputs.len();
        let params = params_to_vec(&res.defaults);
        let mut s = LegSlave {
            vars: leg_variables(&res),
            res,
            arrays,
            gb,
            cs,
            gs,
            params,
            ss: None,
            step: None,
            x: DVector::zeros(5 * r),
            tmp: DVector::zeros(5 * r),
            inputs: DVector::zeros(m),
            slopes: DVector::zeros(m),
            u1: DVector::zeros(m),
            saved_x: DVector::zeros(5 * r),
            saved_inputs: DVector::zeros(m),
            time: 0.0,
            initialized: false,
        };
        s.rebuild()?;
        Ok(s)
    }

    pub fn resource(&self) -> &LegResource {
        &self.res
    }

    fn n_inputs(&self) -> usize {
        self.res.inputs.len()
    }

    fn first_output(&self) -> usize {
        self.n_inputs() + PARAMETERS.len()
    }

    /// The state space for the current parameters (refusing invalid laws, naming them).
    fn rebuild(&mut self) -> Result<(), SlaveError> {
        if self.ss.is_none() {
            let run = params_from_vec(&self.params).run().map_err(|e| SlaveError::Invalid(e.to_string()))?;
            let ss = LegStateSpace::from_reduced(&self.arrays, &run, &self.gb, &self.cs).map_err(|e| SlaveError::Invalid(e.to_string()))?;
            if ss.lti.a.nrows() != self.x.len() {
                return Err(SlaveError::Invalid(format!("state size {} changed to {}", self.x.len(), ss.lti.a.nrows())));
            }
            self.ss = Some(ss);
            self.step = None;
        }
        Ok(())
    }

    fn ss(&mut self) -> Result<&LegStateSpace, SlaveError> {
        self.rebuild()?;
        Ok(self.ss.as_ref().expect("just built"))
    }

    /// Blobs: time, inputs, slopes, parameters, state, then the switch initialized.
    fn layout<'a>(&self, sizes: &'a [(&'static str, usize); 2]) -> snapshot::Layout<'a> {
        let (ni, nx) = (sizes[0].1, sizes[1].1);
        snapshot::Layout { magic: SNAPSHOT.0, what: SNAPSHOT.1, sizes, values: 1 + 2 * ni + PARAMETERS.len() + nx + 1 }
    }

    fn sizes(&self) -> [(&'static str, usize); 2] {
        [("inputs", self.inputs.len()), ("states", self.x.len())]
    }

    /// The blob's values and its switch initialized, checked as `set` checks them (the inputs
    /// and parameters are the variables' first values, in order).
    fn parse_snapshot(&self, b: &[u8]) -> Result<(Vec<f64>, bool), SlaveError> {
        let sizes = self.sizes();
        let v = snapshot::read(&self.layout(&sizes), b)?;
        let ni = self.n_inputs();
        for (vr, &x) in v[1..1 + ni].iter().chain(&v[1 + 2 * ni..1 + 2 * ni + PARAMETERS.len()]).enumerate() {
            check_restored(&self.vars, vr, x)?;
        }
        let initialized = snapshot::switch(v[v.len() - 1], "initialized")?;
        Ok((v, initialized))
    }

    /// The first quantity that is not finite in the state and the outputs.
    fn non_finite(&mut self) -> Option<(String, f64)> {
        if let Some(&x) = self.x.iter().find(|x| !x.is_finite()) {
            return Some(("the state".into(), x));
        }
        (self.first_output()..self.vars.len()).find_map(|vr| {
            let y = self.get(vr).ok()?;
            (!y.is_finite()).then(|| (format!("`{}`", self.vars[vr].name), y))
        })
    }
}

impl Slave for LegSlave {
    fn about(&self) -> About {
        let res = &self.res;
        About {
            identifier: Self::IDENTIFIER,
            name: format!("tibiafmu leg {}", res.subject_id),
            description: format!(
                "Viscoelastic lower leg of subject {} (seed 001: tibia, fibula, flesh, interosseous ligament, elastic end supports), {} reduced coordinates with relaxing-spring internal variables, driven by knee/ankle loads and a shaker force, reporting tibia gauge strains and accelerations",
                res.subject_id, res.size
            ),
            notes: vec![
                format!(
                    "Seed 001's leg: bones are bending beams (x anterior, z right, y from the ankle toward the knee); loads act transversely on the tibia's end nodes, and the shaker pushes at the anteromedial midshaft along the outward radial direction. Strains are bending axial strains in microstrain. Mesh: {} stations, {} tie-ins around each section, {} flesh layers; content hash {}.",
                    res.mesh[0], res.mesh[1], res.mesh[2], res.content_hash
                ),
                "All parameters are tunable: a change rebuilds the state space (the relaxing-spring internal variables carry over) before the next step. Defaults are seed run 8.".into(),
            ],
        }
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

    /// Ends initialization: the parameters must form valid laws.
    fn initialize(&mut self) -> Result<(), SlaveError> {
        self.rebuild()?;
        self.initialized = true;
        Ok(())
    }

    fn is_initialized(&self) -> bool {
        self.initialized
    }

    /// A parameter change marks the state space stale (rebuilt before the next read or step).
    fn set(&mut self, vr: usize, value: f64) -> Result<(), SlaveError> {
        check_set(&self.vars, vr, value, self.initialized)?;
        if vr < self.n_inputs() {
            self.inputs[vr] = value;
            return Ok(());
        }
        let k = vr - self.n_inputs();
        if self.params[k] != value {
            self.params[k] = value;
            self.ss = None;
        }
        Ok(())
    }

    fn get(&mut self, vr: usize) -> Result<f64, SlaveError> {
        if vr < self.n_inputs() {
            return Ok(self.inputs[vr]);
        }
        if vr < self.first_output() {
            return Ok(self.params[vr - self.n_inputs()]);
        }
        let o = vr - self.first_output();
        let (ng, r) = (self.res.gauges.len(), self.res.size);
        if o < ng {
            return Ok(1e6 * (self.gs.row(o) * self.x.rows(0, r))[0]);
        }
        let s = o - ng;
        if s >= self.res.sensors.len() {
            return Err(SlaveError::UnknownVariable(vr));
        }
        self.rebuild()?;
        let ss = self.ss.as_ref().expect("built");
        Ok((ss.c.row(s) * &self.x)[0] + (ss.d.row(s) * &self.inputs)[0])
    }

    fn set_input_derivative(&mut self, vr: usize, order: i32, value: f64) -> Result<(), SlaveError> {
        check_input_derivative(&self.vars, vr, order, value)?;
        self.slopes[vr] = value;
        Ok(())
    }

    fn do_step(&mut self, h: f64) -> Result<(), SlaveError> {
        self.rebuild()?;
        // masters compute h as a difference of times, which wobbles in the last bits from step
        // to step: a step within 1e-10 relative of the cached one reuses its exponential
        // (the state error is below 1e-10 ωh, far under any output's resolution)
        let same = |s: &LtiStep| (s.h - h).abs() <= 1e-10 * h;
        if !self.step.as_ref().is_some_and(same) {
            let st = self.ss.as_ref().expect("built").lti.discretise(h).map_err(SlaveError::Invalid)?;
            self.step = Some(st);
        }
        let step = self.step.as_ref().expect("just set");
        self.saved_x.copy_from(&self.x);
        self.saved_inputs.copy_from(&self.inputs);
        let foh = self.slopes.iter().any(|&s| s != 0.0);
        if foh {
            self.u1.copy_from(&(&self.inputs + &self.slopes * h));
            step.step(&mut self.x, &self.inputs, Some(&self.u1), &mut self.tmp);
            self.inputs.copy_from(&self.u1);
        } else {
            step.step(&mut self.x, &self.inputs, None, &mut self.tmp);
        }
        if let Some((what, value)) = self.non_finite() {
            self.x.copy_from(&self.saved_x);
            self.inputs.copy_from(&self.saved_inputs);
            return Err(SlaveError::StateNotFinite { action: format!("the step from t = {}", self.time), what, value });
        }
        if foh {
            self.slopes.fill(0.0);
        }
        self.time += h;
        Ok(())
    }

    fn directional_derivative(&mut self, unknown: usize, known: usize) -> Result<f64, SlaveError> {
        if let Some(d) = identity_derivative(&self.vars, unknown, known)? {
            return Ok(d);
        }
        let o = unknown - self.first_output();
        let ng = self.res.gauges.len();
        if o < ng {
            return Ok(0.0);
        }
        Ok(self.ss()?.d[(o - ng, known)])
    }

    fn output_derivative(&mut self, vr: usize) -> Result<f64, SlaveError> {
        if vr < self.first_output() || vr >= self.vars.len() {
            return Err(SlaveError::UnknownVariable(vr));
        }
        let o = vr - self.first_output();
        let (ng, r) = (self.res.gauges.len(), self.res.size);
        if o < ng {
            return Ok(1e6 * (self.gs.row(o) * self.x.rows(r, r))[0]);
        }
        let (x, u, du) = (self.x.clone(), self.inputs.clone(), self.slopes.clone());
        let ss = self.ss()?;
        let xdot = &ss.lti.a * &x + &ss.lti.b * &u;
        let s = o - ng;
        Ok((ss.c.row(s) * xdot)[0] + (ss.d.row(s) * du)[0])
    }

    fn reset(&mut self) -> Result<(), SlaveError> {
        let defaults = params_to_vec(&self.res.defaults);
        if defaults != self.params {
            self.params = defaults;
            self.ss = None;
        }
        self.x.fill(0.0);
        self.inputs.fill(0.0);
        self.slopes.fill(0.0);
        self.time = 0.0;
        self.initialized = false;
        self.rebuild()?;
        Ok(())
    }

    fn snapshot(&self) -> Vec<u8> {
        let sizes = self.sizes();
        let values = std::iter::once(self.time)
            .chain(self.inputs.iter().copied())
            .chain(self.slopes.iter().copied())
            .chain(self.params.iter().copied())
            .chain(self.x.iter().copied())
            .chain([if self.initialized { 1.0 } else { 0.0 }]);
        snapshot::write(&self.layout(&sizes), values)
    }

    fn check_snapshot(&self, b: &[u8]) -> Result<(), SlaveError> {
        self.parse_snapshot(b).map(|_| ())
    }

    fn restore(&mut self, b: &[u8]) -> Result<(), SlaveError> {
        let (v, initialized) = self.parse_snapshot(b)?;
        let ni = self.inputs.len();
        let np = PARAMETERS.len();
        self.time = v[0];
        self.inputs.copy_from_slice(&v[1..1 + ni]);
        self.slopes.copy_from_slice(&v[1 + ni..1 + 2 * ni]);
        let p = &v[1 + 2 * ni..1 + 2 * ni + np];
        if p != self.params {
            self.params.copy_from_slice(p);
            self.ss = None;
        }
        self.x.copy_from_slice(&v[1 + 2 * ni + np..v.len() - 1]);
        self.initialized = initialized;
        Ok(())
    }
}
