//! The viscoelastic leg as a co-simulation slave (the FMU's leg variant): inputs the knee
//! and ankle loads on the tibia and the shaker force, tunable parameters the B values of the
//! three laws and the support springs and dashpots, outputs tibia gauge axial strains and
//! accelerations. A parameter change marks the state space stale; it is rebuilt from the
//! resource's reduced arrays before the next read or step (the coordinates and internal
//! variables carry over: the state's meaning does not depend on the parameters), and the
//! exact step for the last step size is recomputed. The state space is stepped in its modal
//! form ([`crate::runtime::DiagonalLti`]: the resource's for the defaults, an
//! eigen-decomposition after a change), densely where that form is ill-conditioned.

use std::sync::Arc;

use nalgebra::{DMatrix, DVector};

use crate::cosim::{
    check_input_derivative, check_restored, check_set, identity_derivative, snapshot, About, Kind, Role, Slave, SlaveError, Variable,
};
use crate::leg::LegStateSpace;
use crate::leg::{LegParameters, LegResource};
use crate::runtime::{DiagonalLti, DiagonalStep, LtiStep};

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

/// How the state is stepped: in the modal form (O(n) a step, a new step size n scalar
/// exponentials), or densely (one matrix exponential per step size) where the eigenvector
/// basis is too ill-conditioned.
enum Form {
    Modal(Box<ModalForm>),
    Dense(Option<LtiStep>),
}

/// The modal form with the outputs' rows on its coordinates.
struct ModalForm {
    lti: Arc<DiagonalLti>,
    /// Gauge strains [µε] and their rates on the modal coordinates.
    gauges: DMatrix<f64>,
    gauge_rates: DMatrix<f64>,
    /// Accelerations (without the feedthrough) on the modal coordinates.
    accelerations: DMatrix<f64>,
    step: Option<DiagonalStep>,
}

/// A running leg slave. In the modal form the running state is the modal coordinates `xi`;
/// the physical state `x` (coordinates, velocities, internal variables: what a blob holds and
/// what carries over a parameter change) is formed from them when needed. `exact` says that
/// `x` is the state (after a restore, a reset, a snapshot or a rebuild), `xi_valid` that `xi`
/// is (in the current form's coordinates); at least one holds. A snapshot forms `x` and
/// marks the state `pending`: the next step starts from `V⁻¹ x`, as a restore of the blob
/// does, so that the instance and every restore continue with the same numbers (reads
/// before that step still see the unchanged `xi`, and a refused step puts it back).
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
    /// The stepping form and the parameters it was built for.
    form: Option<(Form, [f64; 16])>,
    /// The resource's modal form of the defaults.
    default_form: Option<Arc<DiagonalLti>>,
    x: DVector<f64>,
    exact: bool,
    xi: DVector<f64>,
    /// Whether `xi` holds the state in the current form's coordinates.
    xi_valid: bool,
    /// Whether the next step restarts `xi` from `x` (after a snapshot).
    pending: bool,
    tmp: DVector<f64>,
    tmp1: DVector<f64>,
    inputs: DVector<f64>,
    slopes: DVector<f64>,
    u1: DVector<f64>,
    du: DVector<f64>,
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
        let default_form = match &res.modes {
            Some(modes) => Some(Arc::new(modes.form(5 * r, m).map_err(|e| SlaveError::Invalid(format!("resource modes: {e}")))?)),
            None => None,
        };
        let mut s = LegSlave {
            vars: leg_variables(&res),
            res,
            arrays,
            gb,
            cs,
            gs,
            params,
            ss: None,
            form: None,
            default_form,
            x: DVector::zeros(5 * r),
            exact: true,
            xi: DVector::zeros(5 * r),
            xi_valid: false,
            pending: false,
            tmp: DVector::zeros(5 * r),
            tmp1: DVector::zeros(5 * r),
            inputs: DVector::zeros(m),
            slopes: DVector::zeros(m),
            u1: DVector::zeros(m),
            du: DVector::zeros(m),
            saved_x: DVector::zeros(5 * r),
            saved_inputs: DVector::zeros(m),
            time: 0.0,
            initialized: false,
        };
        s.prepare()?;
        Ok(s)
    }

    pub fn resource(&self) -> &LegResource {
        &self.res
    }

    /// κ₁ of the modal form the slave steps with now, or None when it steps densely (or has
    /// not built its form for the current parameters yet).
    pub fn modal_condition(&self) -> Option<f64> {
        match &self.form {
            Some((Form::Modal(f), p)) if *p == self.params => Some(f.lti.condition),
            _ => None,
        }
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
        }
        Ok(())
    }

    fn ss(&mut self) -> Result<&LegStateSpace, SlaveError> {
        self.rebuild()?;
        Ok(self.ss.as_ref().expect("just built"))
    }

    fn form_is_current(&self) -> bool {
        self.form.as_ref().is_some_and(|(_, p)| *p == self.params)
    }

    /// Makes `x` the state (from the modal coordinates of the form they belong to).
    fn settle(&mut self) {
        if !self.exact {
            if let Some((Form::Modal(f), _)) = &self.form {
                f.lti.to_state(&self.xi, &mut self.x);
            }
            self.exact = true;
        }
    }

    /// The stepping form for the current parameters, and the state in its coordinates: the
    /// resource's modal form for the defaults, an eigen-decomposition for other parameters
    /// (about a second for 700 states), the dense exponential where that is ill-conditioned.
    fn prepare(&mut self) -> Result<(), SlaveError> {
        self.rebuild()?;
        if !self.form_is_current() {
            self.settle();
            let ss = self.ss.as_ref().expect("built");
            let lti = match &self.default_form {
                Some(f) if self.params == params_to_vec(&self.res.defaults) => Some(f.clone()),
                _ => DiagonalLti::new(&ss.lti, ss.r..2 * ss.r).ok().map(Arc::new),
            };
            let form = match lti {
                Some(lti) => {
                    let r = ss.r;
                    let v = &lti.vectors;
                    Form::Modal(Box::new(ModalForm {
                        gauges: &self.gs * v.rows(0, r) * 1e6,
                        gauge_rates: &self.gs * v.rows(r, r) * 1e6,
                        accelerations: &ss.c * v,
                        lti,
                        step: None,
                    }))
                }
                None => Form::Dense(None),
            };
            self.form = Some((form, self.params));
            self.xi_valid = false;
            self.pending = false;
        }
        if let Some((Form::Modal(f), _)) = &self.form {
            if !self.xi_valid {
                f.lti.to_modal(&self.x, &mut self.xi);
                self.xi_valid = true;
            }
        }
        Ok(())
    }

    /// The modal form whose coordinates `xi` hold the state.
    fn running_modal(&self) -> Option<&ModalForm> {
        match &self.form {
            Some((Form::Modal(f), _)) if self.xi_valid => Some(f),
            _ => None,
        }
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
        let state = if self.running_modal().is_some() { &self.xi } else { &self.x };
        if let Some(&x) = state.iter().find(|x| !x.is_finite()) {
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
            return Ok(match self.running_modal() {
                Some(f) => (f.gauges.row(o) * &self.xi)[0],
                None => 1e6 * (self.gs.row(o) * self.x.rows(0, r))[0],
            });
        }
        let s = o - ng;
        if s >= self.res.sensors.len() {
            return Err(SlaveError::UnknownVariable(vr));
        }
        self.rebuild()?;
        let current = self.form_is_current();
        if !current {
            // the modal coordinates belong to the old parameters' form
            self.settle();
        }
        let ss = self.ss.as_ref().expect("built");
        let feedthrough = (ss.d.row(s) * &self.inputs)[0];
        Ok(match self.running_modal() {
            Some(f) if current => (f.accelerations.row(s) * &self.xi)[0] + feedthrough,
            _ => (ss.c.row(s) * &self.x)[0] + feedthrough,
        })
    }

    fn set_input_derivative(&mut self, vr: usize, order: i32, value: f64) -> Result<(), SlaveError> {
        check_input_derivative(&self.vars, vr, order, value)?;
        self.slopes[vr] = value;
        Ok(())
    }

    fn do_step(&mut self, h: f64) -> Result<(), SlaveError> {
        self.prepare()?;
        // masters compute h as a difference of times, which wobbles in the last bits from step
        // to step: a step within 1e-10 relative of the cached one reuses its factors (the
        // state error is below 1e-10 ωh, far under any output's resolution)
        let same = |cached: f64| (cached - h).abs() <= 1e-10 * h;
        let foh = self.slopes.iter().any(|&s| s != 0.0);
        if foh {
            self.u1.copy_from(&self.inputs);
            self.u1.axpy(h, &self.slopes, 1.0);
        }
        self.saved_inputs.copy_from(&self.inputs);
        let (was_exact, was_pending) = (self.exact, self.pending);
        let (form, _) = self.form.as_mut().expect("prepared");
        match form {
            Form::Modal(f) => {
                if !f.step.as_ref().is_some_and(|s| same(s.h)) {
                    f.step = Some(f.lti.discretise(h).map_err(SlaveError::Invalid)?);
                }
                self.saved_x.copy_from(&self.xi);
                if self.pending {
                    f.lti.to_modal(&self.x, &mut self.xi);
                    self.pending = false;
                }
                let du = if foh {
                    self.du.copy_from(&self.u1);
                    self.du -= &self.inputs;
                    Some(&self.du)
                } else {
                    None
                };
                f.lti.step(f.step.as_ref().expect("just set"), &mut self.xi, &self.inputs, du, &mut self.tmp, &mut self.tmp1);
                self.exact = false;
            }
            Form::Dense(step) => {
                if !step.as_ref().is_some_and(|s| same(s.h)) {
                    *step = Some(self.ss.as_ref().expect("built").lti.discretise(h).map_err(SlaveError::Invalid)?);
                }
                self.saved_x.copy_from(&self.x);
                step.as_ref().expect("just set").step(&mut self.x, &self.inputs, foh.then_some(&self.u1), &mut self.tmp);
            }
        }
        if foh {
            self.inputs.copy_from(&self.u1);
        }
        if let Some((what, value)) = self.non_finite() {
            match self.form.as_ref().map(|f| &f.0) {
                Some(Form::Modal(_)) => self.xi.copy_from(&self.saved_x),
                _ => self.x.copy_from(&self.saved_x),
            }
            (self.exact, self.pending) = (was_exact, was_pending);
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
            return Ok(match self.running_modal() {
                Some(f) => (f.gauge_rates.row(o) * &self.xi)[0],
                None => 1e6 * (self.gs.row(o) * self.x.rows(r, r))[0],
            });
        }
        // the physical state, without settling on it (a read does not change the state)
        let x = match self.running_modal() {
            Some(f) => &f.lti.vectors * &self.xi,
            None => self.x.clone(),
        };
        let (u, du) = (self.inputs.clone(), self.slopes.clone());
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
        self.exact = true;
        self.xi_valid = false;
        self.pending = false;
        self.inputs.fill(0.0);
        self.slopes.fill(0.0);
        self.time = 0.0;
        self.initialized = false;
        self.prepare()?;
        Ok(())
    }

    /// Settles the running state on its physical form first (see [`LegSlave`]).
    fn snapshot(&mut self) -> Vec<u8> {
        if !self.exact {
            self.settle();
            self.pending = true;
        }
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
        self.exact = true;
        self.xi_valid = false;
        self.pending = false;
        self.initialized = initialized;
        Ok(())
    }
}
