//! The viscoelastic law of seed 001: a three-parameter solid in the Laplace domain.
//!
//! Deviatoric `Y^d(s) = (B1 − B2)/(B3 + s) + B2/s`, hydrostatic `Y^h(s) = B4/s`; a beam sees
//! `Y^c = 3Y^d/(2 + Y^d/Y^h)` and its stiffness is `s Y^c(s) K_v`. With `sY^d = 2G` and
//! `sY^h = 3K` this is the elastic `E = 9KG/(3K + G)`. Multiplying out, `sY^c(s)` is itself a
//! standard linear solid, `E(s) = E_r + (E_u − E_r) s/(s + β)`: one relaxing spring, which is
//! what makes the time domain exact with one internal variable per mode.

use nalgebra::Complex;
use serde::{Deserialize, Serialize};

/// The four parameters: B1, B2, B4 in Pa, B3 in 1/s.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct ThreeParameterSolid {
    pub b1: f64,
    pub b2: f64,
    pub b3: f64,
    pub b4: f64,
}

/// The law as a standard linear solid: relaxed and unrelaxed modulus, relaxation rate.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct StandardLinearSolid {
    /// E at s → 0 [Pa].
    pub relaxed: f64,
    /// E at s → ∞ [Pa].
    pub unrelaxed: f64,
    /// β [1/s]: E(s) = E_r + (E_u − E_r) s/(s + β).
    pub rate: f64,
}

impl StandardLinearSolid {
    pub fn modulus(&self, s: Complex<f64>) -> Complex<f64> {
        Complex::new(self.relaxed, 0.0) + s * (self.unrelaxed - self.relaxed) / (s + self.rate)
    }
}

impl ThreeParameterSolid {
    /// `s Y^d(s)` (= 2G of an elastic solid).
    pub fn deviatoric(&self, s: Complex<f64>) -> Complex<f64> {
        s * (self.b1 - self.b2) / (s + self.b3) + self.b2
    }

    /// `s Y^h(s)` (= 3K).
    pub fn hydrostatic(&self) -> f64 {
        self.b4
    }

    /// The beam modulus `s Y^c(s) = 3 sY^d / (2 + sY^d/sY^h)`.
    pub fn beam_modulus(&self, s: Complex<f64>) -> Complex<f64> {
        let d = self.deviatoric(s);
        d * 3.0 / (d / self.b4 + 2.0)
    }

    /// Equivalent elastic E and ν of the relaxed solid (seed 001: `E = sY^c`,
    /// `ν = (Y^h − Y^d)/(2Y^h + Y^d)`), as its table 1 lists them.
    pub fn equivalent_elastic(&self) -> (f64, f64) {
        let (d, h) = (self.b2, self.b4);
        (3.0 * d / (2.0 + d / h), (h - d) / (2.0 * h + d))
    }

    /// `sY^c` multiplied out: `3B4(B1 s + B2 B3) / ((2B4 + B1) s + B3(2B4 + B2))`.
    pub fn standard_linear_solid(&self) -> StandardLinearSolid {
        let (b1, b2, b3, b4) = (self.b1, self.b2, self.b3, self.b4);
        StandardLinearSolid {
            relaxed: 3.0 * b4 * b2 / (2.0 * b4 + b2),
            unrelaxed: 3.0 * b4 * b1 / (2.0 * b4 + b1),
            rate: b3 * (2.0 * b4 + b2) / (2.0 * b4 + b1),
        }
    }

    /// Checks the parameters: positive, B1 ≥ B2 (the instantaneous modulus is the stiffer).
    pub fn validate(&self) -> Result<(), String> {
        let all = [self.b1, self.b2, self.b3, self.b4];
        if all.iter().any(|v| !(v.is_finite() && *v > 0.0)) {
            return Err(format!("B1..B4 must be positive and finite, found {all:?}"));
        }
        if self.b1 < self.b2 {
            return Err(format!("B1 ({}) must not be below B2 ({}): the unrelaxed modulus exceeds the relaxed", self.b1, self.b2));
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn run(b1: f64, b2: f64, b3: f64, b4: f64) -> ThreeParameterSolid {
        ThreeParameterSolid { b1: b1 * 1e9, b2: b2 * 1e9, b3, b4: b4 * 1e9 }
    }

    #[test]
    fn seed_table1_equivalent_moduli() {
        // Seed 001 table 1: runs 1 and 2 list E = 17.2 and 20.7 GPa, ν = 0.3 (3 digits printed).
        let (e1, n1) = run(68.9, 13.2, 1e8, 43.1).equivalent_elastic();
        let (e2, n2) = run(27.6, 15.92, 1e8, 51.7).equivalent_elastic();
        assert!((e1 / 17.2e9 - 1.0).abs() < 3e-3, "{e1}");
        assert!((e2 / 20.7e9 - 1.0).abs() < 3e-3, "{e2}");
        assert!((n1 - 0.3).abs() < 2e-3 && (n2 - 0.3).abs() < 2e-3, "{n1} {n2}");
    }

    #[test]
    fn standard_linear_solid_is_the_same_function() {
        // The multiplied-out form equals 3 sY^d/(2 + sY^d/sY^h) at any s (1e-12 relative).
        let law = run(27.6, 15.92, 2e4, 51.7);
        let sls = law.standard_linear_solid();
        for w in [0.0, 10.0, 1e3, 2e4, 1e5, 1e7] {
            let s = Complex::new(0.0, w);
            let (a, b) = (law.beam_modulus(s), sls.modulus(s));
            assert!((a - b).norm() < 1e-12 * a.norm(), "ω = {w}: {a} vs {b}");
        }
        // limits: relaxed is the table-1 E; the loss peaks near ω = β
        assert!((sls.relaxed - law.equivalent_elastic().0).abs() < 1e-6 * sls.relaxed);
        let loss = |w: f64| {
            let e = sls.modulus(Complex::new(0.0, w));
            e.im / e.re
        };
        assert!(loss(sls.rate) > loss(0.1 * sls.rate) && loss(sls.rate) > loss(10.0 * sls.rate));
    }

    #[test]
    fn invalid_parameters() {
        assert!(run(1.0, 2.0, 1.0, 1.0).validate().is_err());
        assert!(run(1.0, 1.0, -1.0, 1.0).validate().is_err());
        assert!(run(27.6, 15.92, 2e4, 51.7).validate().is_ok());
    }
}
