//! Exact stepping of a general (dense) linear time-invariant system `ẋ = A x + B u`, for
//! systems that are not a set of uncoupled oscillators: viscoelastic internal variables
//! (relaxing springs) couple each mode to a state of its own, and several materials with
//! different laws couple modes to each other.
//!
//! One matrix exponential per step size (Van Loan): `exp([[A, B, 0], [0, 0, I], [0, 0, 0]] h)`
//! gives `Φ = e^{Ah}`, `Γ0 = ∫e^{Aτ}dτ B` and the first-order-hold term, so inputs held or
//! linear over a step are integrated exactly, for any h.

use nalgebra::{DMatrix, DVector};

/// `ẋ = A x + B u`.
#[derive(Clone, Debug)]
pub struct Lti {
    pub a: DMatrix<f64>,
    pub b: DMatrix<f64>,
}

/// Update for one step size: `x⁺ = Φ x + Γ0 u0 + Γ1 (u1 − u0)`.
#[derive(Clone, Debug)]
pub struct LtiStep {
    pub h: f64,
    pub phi: DMatrix<f64>,
    pub gamma0: DMatrix<f64>,
    pub gamma1: DMatrix<f64>,
}

impl Lti {
    pub fn new(a: DMatrix<f64>, b: DMatrix<f64>) -> Result<Lti, String> {
        if a.nrows() != a.ncols() || b.nrows() != a.nrows() {
            return Err(format!("A is {}x{}, B is {}x{}", a.nrows(), a.ncols(), b.nrows(), b.ncols()));
        }
        if a.iter().chain(b.iter()).any(|v| !v.is_finite()) {
            return Err("A and B must be finite".into());
        }
        Ok(Lti { a, b })
    }

    /// The exact discretisation for step `h`.
    pub fn discretise(&self, h: f64) -> Result<LtiStep, String> {
        if !(h.is_finite() && h > 0.0) {
            return Err(format!("step must be positive, got {h}"));
        }
        let (n, m) = (self.a.nrows(), self.b.ncols());
        let mut big = DMatrix::zeros(n + 2 * m, n + 2 * m);
        big.view_mut((0, 0), (n, n)).copy_from(&(&self.a * h));
        big.view_mut((0, n), (n, m)).copy_from(&(&self.b * h));
        big.view_mut((n, n + m), (m, m)).fill_with_identity();
        big.view_mut((n, n + m), (m, m)).scale_mut(h);
        let e = big.exp();
        Ok(LtiStep {
            h,
            phi: e.view((0, 0), (n, n)).into_owned(),
            gamma0: e.view((0, n), (n, m)).into_owned(),
            // the exponential integrates w = (u1 − u0)/h times h: Γ1 = E13 / h
            gamma1: e.view((0, n + m), (n, m)).into_owned() / h,
        })
    }

    /// Transfer function `(jω − A)⁻¹ B` column `j`, i.e. the state response to input j.
    pub fn frequency_response(&self, w: f64, j: usize) -> Option<DVector<nalgebra::Complex<f64>>> {
        let n = self.a.nrows();
        let m = DMatrix::from_fn(n, n, |r, c| nalgebra::Complex::new(-self.a[(r, c)], if r == c { w } else { 0.0 }));
        let rhs = DVector::from_fn(n, |r, _| nalgebra::Complex::new(self.b[(r, j)], 0.0));
        m.lu().solve(&rhs)
    }
}

impl LtiStep {
    /// Advances `x` (scratch `tmp` of the same length avoids allocation).
    pub fn step(&self, x: &mut DVector<f64>, u0: &DVector<f64>, u1: Option<&DVector<f64>>, tmp: &mut DVector<f64>) {
        self.phi.mul_to(x, tmp);
        tmp.gemv(1.0, &self.gamma0, u0, 1.0);
        if let Some(u1) = u1 {
            tmp.gemv(1.0, &self.gamma1, u1, 1.0);
            tmp.gemv(-1.0, &self.gamma1, u0, 1.0);
        }
        x.copy_from(tmp);
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::runtime::{Hold, ModalState, ModalSystem, Stepper};

    /// A damped oscillator set as a dense first-order system.
    fn oscillators(w: &[f64], z: &[f64], b: &[f64]) -> Lti {
        let n = w.len();
        let mut a = DMatrix::zeros(2 * n, 2 * n);
        let mut bb = DMatrix::zeros(2 * n, 1);
        for i in 0..n {
            a[(2 * i, 2 * i + 1)] = 1.0;
            a[(2 * i + 1, 2 * i)] = -w[i] * w[i];
            a[(2 * i + 1, 2 * i + 1)] = -2.0 * z[i] * w[i];
            bb[(2 * i + 1, 0)] = b[i];
        }
        Lti::new(a, bb).unwrap()
    }

    #[test]
    fn matches_the_closed_form_modal_stepper() {
        // Same oscillators, ZOH and FOH, h = 1 ms with modes to 5 kHz (ωh = 31): the matrix
        // exponential agrees with the per-mode closed form to 1e-9 of the response scale.
        let w: Vec<f64> = [420.0, 1100.0, 2600.0, 5000.0].iter().map(|f| 2.0 * std::f64::consts::PI * f).collect();
        let z = vec![0.02; 4];
        let b = vec![1.0, -0.7, 0.4, 0.2];
        let lti = oscillators(&w, &z, &b);
        let d = lti.discretise(1e-3).unwrap();
        let mut st = Stepper::new(ModalSystem::new(w.clone(), z, b, 1).unwrap());
        let mut ms = ModalState::zeros(4);
        let mut x = DVector::zeros(8);
        let mut tmp = DVector::zeros(8);
        let mut scale = 0.0f64;
        for k in 0..200 {
            let (u0, u1) = ((k as f64 * 0.013).sin() * 100.0, ((k + 1) as f64 * 0.013).sin() * 100.0);
            let hold = if k % 2 == 0 { Hold::Zero } else { Hold::First };
            st.step(&mut ms, 1e-3, hold, &[u0], Some(&[u1])).unwrap();
            let u1v = DVector::from_element(1, u1);
            d.step(&mut x, &DVector::from_element(1, u0), (hold == Hold::First).then_some(&u1v), &mut tmp);
            for i in 0..4 {
                scale = scale.max(ms.p[i].abs());
                assert!((x[2 * i] - ms.p[i]).abs() <= 1e-9 * scale.max(1e-12), "step {k} mode {i}: {} vs {}", x[2 * i], ms.p[i]);
            }
        }
    }

    #[test]
    fn refuses_bad_input() {
        assert!(Lti::new(DMatrix::zeros(2, 3), DMatrix::zeros(2, 1)).is_err());
        assert!(Lti::new(DMatrix::from_element(1, 1, f64::NAN), DMatrix::zeros(1, 1)).is_err());
        assert!(oscillators(&[1.0], &[0.1], &[1.0]).discretise(0.0).is_err());
    }
}
