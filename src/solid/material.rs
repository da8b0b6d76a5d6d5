//! Transversely isotropic linear elasticity of bone, symmetric about the long axis.
//!
//! Cortical bone is stiffer along the osteons than across them; in the plane across the axis
//! it is close to isotropic. Five constants describe it: `E_L`, `G_LT` along the axis,
//! `E_T`, `G_TT` across it, and the major Poisson ratio `ν_LT` (lateral contraction per unit
//! axial strain under axial stress). The transverse Poisson ratio follows from isotropy in the
//! transverse plane, `ν_TT = E_T / (2 G_TT) − 1`.
//!
//! Voigt order `(xx, yy, zz, yz, zx, xy)` with engineering shear strains, as in the element
//! ([`crate::solid::b_matrix`]). In the local frame the long axis is the third axis.
//!
//! # Seed 002's constants (decided once, here)
//! Seed 002 prints "E = 17 GPa and G = 10 GPa in the longitudinal direction, 5 and 3.5 GPa
//! transverse". Read literally this is not cortical bone: `G_LT = 10 GPa` is twice the
//! measured 3.3–5.3 GPa (Reilly & Burstein 1975; Ashman et al. 1984; Rho 1996), and in the
//! transverse plane `E_T = 5`, `G_TT = 3.5` force `ν_TT = 5/7 − 1 = −0.29` (an auxetic bone).
//! The literal set still has a positive definite compliance (tested), so positivity alone
//! does not refute it. The four numbers read as `E_L = 17`, `E_T = 10`, `G_LT = 5`,
//! `G_TT = 3.5` GPa are coherent: `ν_TT = 10/7 − 1 = 0.43` (measured 0.4–0.6), `E_T/E_L = 0.59`
//! (measured 0.6–0.7), `G_LT` at the top of the measured range. We take that reading
//! ([`TransverselyIsotropic::seed002`]); the literal one stays available as
//! [`TransverselyIsotropic::seed002_as_printed`]. `ν_LT` is not given; 0.3 is used.

use nalgebra::{Matrix3, Matrix6, Vector3};
use serde::{Deserialize, Serialize};

use crate::material::ElasticMaterial;

/// Five elastic constants [Pa] and the major Poisson ratio.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TransverselyIsotropic {
    /// Young's modulus along the long axis.
    pub e_long: f64,
    /// Young's modulus across the axis.
    pub e_trans: f64,
    /// Shear modulus in planes containing the axis (G_LT).
    pub g_long: f64,
    /// Shear modulus in the transverse plane (G_TT).
    pub g_trans: f64,
    /// Lateral contraction per unit axial strain under axial stress (ν_LT).
    pub nu_long: f64,
}

#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("{field}: {reason}")]
pub struct MaterialError {
    pub field: String,
    pub reason: String,
}

/// Voigt index → tensor index pair.
const VOIGT: [(usize, usize); 6] = [(0, 0), (1, 1), (2, 2), (1, 2), (2, 0), (0, 1)];

impl TransverselyIsotropic {
    /// Seed 002's cortical bone, read as E_L 17, E_T 10, G_LT 5, G_TT 3.5 GPa (see the module
    /// documentation for why), ν_LT 0.3.
    pub fn seed002() -> Self {
        TransverselyIsotropic { e_long: 17e9, e_trans: 10e9, g_long: 5e9, g_trans: 3.5e9, nu_long: 0.3 }
    }

    /// Seed 002's values as printed: E_L 17, G_LT 10, E_T 5, G_TT 3.5 GPa (ν_TT = −0.29).
    pub fn seed002_as_printed() -> Self {
        TransverselyIsotropic { e_long: 17e9, e_trans: 5e9, g_long: 10e9, g_trans: 3.5e9, nu_long: 0.3 }
    }

    /// An isotropic material (G = E / (2(1+ν))).
    pub fn isotropic(e: f64, nu: f64) -> Self {
        let g = e / (2.0 * (1.0 + nu));
        TransverselyIsotropic { e_long: e, e_trans: e, g_long: g, g_trans: g, nu_long: nu }
    }

    /// The solid counterpart of a beam material: the beam sees only `E` along the axis and
    /// `G = (G/E)·E` in shear, so those are kept exactly; the transverse constants, which the
    /// beam (rigid cross-sections) does not see, take seed 002's ratios E_T/E_L = 10/17 and
    /// ν_TT = 0.43.
    pub fn from_beam(m: &ElasticMaterial, e_long: f64) -> Self {
        let s = Self::seed002();
        let e_trans = e_long * s.e_trans / s.e_long;
        let nu_tt = s.nu_trans();
        TransverselyIsotropic { e_long, e_trans, g_long: m.g_over_e * e_long, g_trans: e_trans / (2.0 * (1.0 + nu_tt)), nu_long: m.poisson }
    }

    /// ν_TT from isotropy of the transverse plane.
    pub fn nu_trans(&self) -> f64 {
        self.e_trans / (2.0 * self.g_trans) - 1.0
    }

    /// Compliance in the local frame (axis = third), engineering shears.
    pub fn local_compliance(&self) -> Matrix6<f64> {
        let (el, et, glt, gtt, nlt) = (self.e_long, self.e_trans, self.g_long, self.g_trans, self.nu_long);
        let ntt = self.nu_trans();
        let mut s = Matrix6::zeros();
        s[(0, 0)] = 1.0 / et;
        s[(1, 1)] = 1.0 / et;
        s[(2, 2)] = 1.0 / el;
        s[(0, 1)] = -ntt / et;
        s[(1, 0)] = -ntt / et;
        for t in 0..2 {
            s[(t, 2)] = -nlt / el;
            s[(2, t)] = -nlt / el;
        }
        s[(3, 3)] = 1.0 / glt;
        s[(4, 4)] = 1.0 / glt;
        s[(5, 5)] = 1.0 / gtt;
        s
    }

    /// Checks the constants are finite, positive and give a positive definite compliance
    /// (strain energy positive for every strain), naming the offending field.
    pub fn validate(&self, field: &str) -> Result<(), MaterialError> {
        let err = |f: &str, r: String| MaterialError { field: format!("{field}.{f}"), reason: r };
        for (name, v) in [("e_long", self.e_long), ("e_trans", self.e_trans), ("g_long", self.g_long), ("g_trans", self.g_trans)] {
            if !(v.is_finite() && v > 0.0) {
                return Err(err(name, format!("must be a positive number, found {v}")));
            }
        }
        if !self.nu_long.is_finite() {
            return Err(err("nu_long", "must be finite".into()));
        }
        let min = self.local_compliance().symmetric_eigenvalues().min();
        if min.is_nan() || min <= 0.0 {
            return Err(err(
                "nu_long",
                format!(
                    "the compliance is not positive definite (ν_LT = {}, ν_TT = {:.3}): need |ν_TT| < 1 and 1 − ν_TT − 2 ν_LT² E_T/E_L > 0",
                    self.nu_long,
                    self.nu_trans()
                ),
            ));
        }
        Ok(())
    }

    /// Stiffness in the local frame (inverse of the compliance).
    pub fn local_stiffness(&self) -> Matrix6<f64> {
        self.local_compliance().try_inverse().expect("validated materials have an invertible compliance")
    }

    /// Stiffness in global axes for a long axis `axis` (any length, non-zero).
    pub fn stiffness_along(&self, axis: [f64; 3]) -> Matrix6<f64> {
        rotate_stiffness(&self.local_stiffness(), &frame_with_axis(axis))
    }
}

/// A right-handed orthonormal frame (columns e1, e2, e3) whose third axis is `axis`.
pub fn frame_with_axis(axis: [f64; 3]) -> Matrix3<f64> {
    let a = Vector3::from(axis).normalize();
    // any vector not parallel to a
    let helper = if a.x.abs() < 0.9 { Vector3::x() } else { Vector3::z() };
    let e1 = helper.cross(&a).normalize();
    let e2 = a.cross(&e1);
    Matrix3::from_columns(&[e1, e2, a])
}

/// `C'_ijkl = Q_ia Q_jb Q_kc Q_ld C_abcd`: a Voigt stiffness given in the frame whose axes are
/// the columns of `q`, expressed in global axes.
pub fn rotate_stiffness(c: &Matrix6<f64>, q: &Matrix3<f64>) -> Matrix6<f64> {
    // Tensor form of the local stiffness.
    let mut t = [[[[0.0f64; 3]; 3]; 3]; 3];
    for (i, &(a, b)) in VOIGT.iter().enumerate() {
        for (j, &(cc, d)) in VOIGT.iter().enumerate() {
            let v = c[(i, j)];
            for (p, q2) in [(a, b), (b, a)] {
                for (r, s) in [(cc, d), (d, cc)] {
                    t[p][q2][r][s] = v;
                }
            }
        }
    }
    let mut out = Matrix6::zeros();
    for (i, &(p, q2)) in VOIGT.iter().enumerate() {
        for (j, &(r, s)) in VOIGT.iter().enumerate() {
            let mut sum = 0.0;
            for a in 0..3 {
                let qa = q[(p, a)];
                if qa == 0.0 {
                    continue;
                }
                for b in 0..3 {
                    let qb = qa * q[(q2, b)];
                    if qb == 0.0 {
                        continue;
                    }
                    for cc in 0..3 {
                        let qc = qb * q[(r, cc)];
                        if qc == 0.0 {
                            continue;
                        }
                        for d in 0..3 {
                            sum += qc * q[(s, d)] * t[a][b][cc][d];
                        }
                    }
                }
            }
            out[(i, j)] = sum;
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn seed_readings_are_positive_definite_and_the_printed_one_is_auxetic() {
        let s = TransverselyIsotropic::seed002();
        s.validate("m").unwrap();
        assert!((s.nu_trans() - 3.0 / 7.0).abs() < 1e-12);
        let p = TransverselyIsotropic::seed002_as_printed();
        p.validate("m").unwrap();
        assert!(p.nu_trans() < -0.28);
        // an impossible set is refused, naming the field
        let bad = TransverselyIsotropic { nu_long: 1.2, ..s };
        let e = bad.validate("materials.cortical").unwrap_err();
        assert_eq!(e.field, "materials.cortical.nu_long");
    }

    #[test]
    fn isotropic_stiffness_is_rotation_invariant() {
        let m = TransverselyIsotropic::isotropic(10e9, 0.3);
        let c0 = m.stiffness_along([0.0, 0.0, 1.0]);
        let c1 = m.stiffness_along([0.3, -0.5, 0.8]);
        assert!((c0 - c1).norm() < 1e-6 * c0.norm());
        // Lamé form
        let (l, mu) = (10e9 * 0.3 / (1.3 * 0.4), 10e9 / 2.6);
        assert!((c0[(0, 0)] - (l + 2.0 * mu)).abs() < 1e-6 * l);
        assert!((c0[(0, 1)] - l).abs() < 1e-6 * l);
        assert!((c0[(3, 3)] - mu).abs() < 1e-6 * mu);
    }
}
