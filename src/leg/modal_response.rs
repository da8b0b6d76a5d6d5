//! The reduced leg's frequency response from the modal form of its state space
//! ([`crate::leg::LegStateSpace`], [`crate::runtime::DiagonalLti`]): one eigen-decomposition
//! of the internal-variable system, then every frequency is a sum over the n modes,
//! `y(jω) = Σ_k r_k b_k/(jω − λ_k)`, O(n) per input and output instead of a dense r × r
//! complex LU ([`crate::leg::ReducedLeg::frf`], which it equals to rounding: the state
//! space's transfer function is `D_r(jω)⁻¹` term for term).

use nalgebra::{DMatrix, DVector};

use crate::leg::{mounted, LegError, LegStateSpace, ReducedLeg};
use crate::runtime::{DiagonalError, DiagonalLti};
use crate::viscoelastic::LegRun;
use crate::viscoelastic::{Frf, SensorMount};

/// The drive-to-sensor and sensor-to-sensor displacement responses of one law in modal form.
pub struct LegModalResponse {
    pub form: DiagonalLti,
    /// The sensor's displacement row on the modal coordinates (1 × n).
    rows: DMatrix<f64>,
}

impl LegModalResponse {
    /// The modal form of `red` under `run`, driven at `drive` (input 0) and at the sensor
    /// (input 1, the reaction of a strapped sensor), read at `sensor`; refused (naming the
    /// reason) where the eigenvector basis is too ill-conditioned.
    pub fn new(red: &ReducedLeg, run: &LegRun, drive: &DVector<f64>, sensor: &DVector<f64>) -> Result<LegModalResponse, LegError> {
        Self::of(red, run, drive, sensor)?.map_err(|e| LegError::Law(format!("modal form: {e}")))
    }

    fn of(
        red: &ReducedLeg,
        run: &LegRun,
        drive: &DVector<f64>,
        sensor: &DVector<f64>,
    ) -> Result<Result<LegModalResponse, DiagonalError>, LegError> {
        let ss = LegStateSpace::new(red, run, &[drive.clone(), sensor.clone()], std::slice::from_ref(sensor))?;
        let form = match DiagonalLti::new(&ss.lti, ss.r..2 * ss.r) {
            Ok(f) => f,
            Err(e) => return Ok(Err(e)),
        };
        let s = red.project(sensor);
        let n = ss.lti.a.nrows();
        let row = DMatrix::from_fn(1, n, |_, j| if j < ss.r { s[j] } else { 0.0 });
        Ok(Ok(LegModalResponse { rows: form.project_rows(&row), form }))
    }

    /// Accelerance `−ω² sᵀ P(jω)` at `f_hz`, through `mount` if given (as
    /// [`ReducedLeg::frf`]).
    pub fn frf(&self, mount: Option<&SensorMount>, f_hz: &[f64]) -> Result<Frf, LegError> {
        let mut out = Vec::with_capacity(f_hz.len());
        for &fr in f_hz {
            let w = 2.0 * std::f64::consts::PI * fr;
            let h = self.form.frequency_response(&self.rows, w);
            let (cu, cv) = (h[(0, 0)], h[(0, 1)]);
            if !(cu.is_finite() && cv.is_finite()) {
                return Err(LegError::Singular(fr));
            }
            let y = match mount {
                None => cu,
                Some(m) => mounted(m, w, cu, cv),
            };
            out.push(-(w * w) * y);
        }
        Ok(Frf::from_complex(f_hz, out))
    }
}

impl ReducedLeg {
    /// [`ReducedLeg::frf`] through the modal form ([`LegModalResponse`]); the dense solve where
    /// the modal form is ill-conditioned.
    pub fn modal_frf(
        &self,
        run: &LegRun,
        drive: &DVector<f64>,
        sensor: &DVector<f64>,
        mount: Option<&SensorMount>,
        f_hz: &[f64],
    ) -> Result<Frf, LegError> {
        match LegModalResponse::of(self, run, drive, sensor)? {
            Ok(m) => m.frf(mount, f_hz),
            Err(_) => self.frf(run, drive, sensor, mount, f_hz),
        }
    }
}
