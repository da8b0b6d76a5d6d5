//! Time-domain response of the reduced tibia to port loads, in the floating frame.
//!
//! Inertia relief: the six rigid-body modal coordinates are never integrated. Their modal
//! accelerations `p̈_r = Ψ_rᵀ f` are the frame's rigid acceleration (resultant / mass properties)
//! and enter the accelerometer outputs; the elastic modes, M-orthogonal to them, feel exactly
//! the loads minus their d'Alembert inertia-relief forces, so unbalanced loads give bounded
//! deformation. Elastic modes step exactly ([`crate::runtime`]).

use crate::reduction::ReducedModel;
use crate::reduction::RIGID_MODES;
use crate::rosette::Rosette;
use crate::runtime::{Hold, ModalState, ModalSystem, StepError, Stepper};

/// What the body reports at one instant.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Outputs {
    /// Per gauge (order of the reduced model): strains, dimensionless.
    pub gauges: Vec<Rosette>,
    /// Per accelerometer: acceleration in the body frame [m/s²], rigid + elastic.
    pub sensors: Vec<[f64; 3]>,
    /// Elastic displacements and rotations of each port in the floating frame [m, rad].
    pub interface: Vec<f64>,
}

/// A running simulation of one reduced model.
pub struct Simulation {
    model: ReducedModel,
    stepper: Stepper,
    state: ModalState,
    /// Scratch: modal forces of the rigid-body modes, accelerations of the elastic modes.
    g: Vec<f64>,
    acc: Vec<f64>,
}

impl Simulation {
    pub fn new(model: ReducedModel) -> Result<Simulation, StepError> {
        let ne = model.n_modes() - RIGID_MODES;
        let ni = model.inputs.len();
        let elastic = &model.modes[RIGID_MODES..];
        let input: Vec<f64> = model.input_matrix[RIGID_MODES..].iter().flatten().copied().collect();
        let system =
            ModalSystem::new(elastic.iter().map(|m| m.omega).collect(), elastic.iter().map(|m| m.damping_ratio).collect(), input, ni)?;
        Ok(Simulation { stepper: Stepper::new(system), state: ModalState::zeros(ne), g: vec![0.0; RIGID_MODES], acc: vec![0.0; ne], model })
    }

    pub fn model(&self) -> &ReducedModel {
        &self.model
    }

    /// Elastic modal state.
    pub fn state(&self) -> &ModalState {
        &self.state
    }

    pub fn set_state(&mut self, s: ModalState) {
        self.state = s;
    }

    /// Sets the elastic state to the static deflection under inputs `u` (`p = g/ω²`, `ṗ = 0`):
    /// the inertia-relief equilibrium of the floating body, so that a run starting under load
    /// does not ring.
    pub fn equilibrate(&mut self, u: &[f64]) {
        let m = &self.model;
        for (e, mode) in m.modes[RIGID_MODES..].iter().enumerate() {
            let g: f64 = m.input_matrix[RIGID_MODES + e].iter().zip(u).map(|(a, b)| a * b).sum();
            self.state.p[e] = g / (mode.omega * mode.omega);
            self.state.v[e] = 0.0;
        }
    }

    /// Modal accelerations `p̈ = Bu − 2ζωṗ − ω²p` of the elastic modes for inputs `u`.
    pub fn elastic_accelerations(&self, u: &[f64], out: &mut [f64]) {
        self.stepper.system().accelerations(&self.state, u, out);
    }

    /// Back to rest.
    pub fn reset(&mut self) {
        self.state = ModalState::zeros(self.model.n_modes() - RIGID_MODES);
    }

    /// Advances by `h` with inputs `u0` at the start and, for first-order hold, `u1` at the end.
    pub fn step(&mut self, h: f64, hold: Hold, u0: &[f64], u1: Option<&[f64]>) -> Result<(), StepError> {
        self.stepper.step(&mut self.state, h, hold, u0, u1)
    }

    /// Outputs for the current state with inputs `u` (accelerations feed through from `u`).
    pub fn outputs(&mut self, u: &[f64], out: &mut Outputs) {
        let m = &self.model;
        let ne = m.n_modes() - RIGID_MODES;
        // rigid-body modal accelerations p̈_r = g_r (elastic ones come from the stepper)
        for (i, gi) in self.g.iter_mut().enumerate() {
            *gi = m.input_matrix[i].iter().zip(u).map(|(a, b)| a * b).sum();
        }
        self.stepper.system().accelerations(&self.state, u, &mut self.acc);
        let p = &self.state.p;
        let elastic = |row: &[f64], x: &[f64]| -> f64 { row[RIGID_MODES..].iter().zip(x).map(|(a, b)| a * b).sum() };
        out.gauges.resize(m.gauges.len(), Rosette::default());
        for (o, g) in out.gauges.iter_mut().zip(&m.gauges) {
            let axial = elastic(&g.axial, p);
            *o = Rosette::at_free_surface(axial, elastic(&g.shear, p), g.poisson);
        }
        out.sensors.resize(m.sensors.len(), [0.0; 3]);
        for (o, s) in out.sensors.iter_mut().zip(&m.sensors) {
            for (ok, row) in o.iter_mut().zip(&s.rows) {
                let rigid: f64 = row[..RIGID_MODES].iter().zip(&self.g[..RIGID_MODES]).map(|(a, b)| a * b).sum();
                *ok = rigid + elastic(row, &self.acc[..ne]);
            }
        }
        out.interface.resize(m.interface.len(), 0.0);
        for (o, r) in out.interface.iter_mut().zip(&m.interface) {
            *o = elastic(r, p);
        }
    }
}
