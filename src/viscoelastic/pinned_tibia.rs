//! Frequency response of the viscoelastic tibia on pinned supports (seed 001 runs 1–3, the
//! tibia alone): `(−ω² M + e(jω) K_r) U = F` with `e(s) = sY^c(s)/E_r` from the
//! three-parameter solid applied to all bone stiffness (the transversely isotropic G/E of the
//! beam model is kept). The drive point is a surface point loaded along a unit direction and
//! read by an accelerometer there, along the same direction (the seed's shaker and strapped
//! accelerometer); the accelerance is `−ω² dᵀu(r) / F`.
//!
//! Two solutions: the unreduced complex solve at every frequency, and the modal one (the
//! pinned modes of the relaxed bone up to a cutoff plus the static residual of the others,
//! scaled by the same `1/e(jω)`), which is exact when bone is the only viscoelastic material.

use nalgebra::{Complex, DMatrix, DVector};

use crate::beam::BeamModel;
use crate::linalg::{generalized_symmetric, Eigen, EigenError};
use crate::material::MaterialValues;
use crate::runtime::Lti;
use crate::viscoelastic::{Frf, SensorMount, ThreeParameterSolid};

/// A point of the bone loaded (or read) along a direction: station node, arm from the axis
/// `[x, z]`, unit direction in the body frame.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct DrivePoint {
    pub node: usize,
    pub arm: [f64; 2],
    pub direction: [f64; 3],
}

impl DrivePoint {
    /// Generalised load vector of a unit force at the point (also the sensor's row).
    fn vector(&self, ndof: usize) -> DVector<f64> {
        let mut b = DVector::zeros(ndof);
        let d = self.direction;
        let r = [self.arm[0], 0.0, self.arm[1]];
        let m = [r[1] * d[2] - r[2] * d[1], r[2] * d[0] - r[0] * d[2], r[0] * d[1] - r[1] * d[0]];
        for k in 0..3 {
            b[6 * self.node + k] = d[k];
            b[6 * self.node + 3 + k] = m[k];
        }
        b
    }
}

/// End conditions at knee and ankle.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Supports {
    /// Translations of both end nodes held, rotations free (the seed's runs 1-5, 7).
    Pinned,
    /// Springs on the translations [N/m] and bending rotations [N m/rad] of both end nodes
    /// (elastic supports allow rigid-body motion, seed runs 6 and 8).
    Elastic { translational: f64, rotational: f64 },
}

/// The tibia on its supports. In both cases the spin about the long axis is held at the
/// ankle (two supports on the axis leave that rigid rotation free; the seed's beams have no
/// torsion).
pub struct PinnedTibia {
    free: Vec<usize>,
    m: DMatrix<f64>,
    k: DMatrix<f64>,
    /// Support springs (not viscoelastic: they do not scale with the bone's law).
    springs: Option<DMatrix<f64>>,
    law: ThreeParameterSolid,
    relaxed: f64,
}

#[derive(Debug, thiserror::Error)]
pub enum FrfError {
    #[error("{0}")]
    Law(String),
    #[error(transparent)]
    Eigen(#[from] EigenError),
    #[error("the supported stiffness is singular")]
    Singular,
    #[error("{0}")]
    Method(String),
}

impl PinnedTibia {
    /// Pins the first and last node; the bone stiffness is the model's at E1 = the law's
    /// relaxed modulus (cancellous scaled alike), the mass the model's at `values`.
    pub fn new(model: &BeamModel, values: &MaterialValues, law: ThreeParameterSolid) -> Result<PinnedTibia, FrfError> {
        Self::supported(model, values, law, Supports::Pinned)
    }

    /// The tibia on the given supports.
    pub fn supported(
        model: &BeamModel,
        values: &MaterialValues,
        law: ThreeParameterSolid,
        supports: Supports,
    ) -> Result<PinnedTibia, FrfError> {
        law.validate().map_err(FrfError::Law)?;
        let relaxed = law.standard_linear_solid().relaxed;
        let scale = relaxed / values.e[0];
        let stiff = MaterialValues { e: [values.e[0] * scale, values.e[1] * scale], rho: values.rho };
        let n = model.ndof();
        let last = n - 6;
        let held = |d: usize| d == 4 || (supports == Supports::Pinned && (d < 3 || (d >= last && d < last + 3)));
        let free: Vec<usize> = (0..n).filter(|&d| !held(d)).collect();
        let (kf, mf) = (model.stiffness(&stiff), model.mass(values));
        let pick = |a: &DMatrix<f64>| DMatrix::from_fn(free.len(), free.len(), |i, j| a[(free[i], free[j])]);
        let springs = match supports {
            Supports::Pinned => None,
            Supports::Elastic { translational, rotational } => {
                if !(translational.is_finite() && translational >= 0.0 && rotational.is_finite() && rotational >= 0.0) {
                    return Err(FrfError::Law(format!("support stiffnesses must be finite and >= 0, found {translational}, {rotational}")));
                }
                let mut ks = DMatrix::zeros(n, n);
                for node in [0, last] {
                    for k in 0..3 {
                        ks[(node + k, node + k)] = translational;
                    }
                    ks[(node + 3, node + 3)] = rotational;
                    ks[(node + 5, node + 5)] = rotational;
                }
                Some(pick(&ks))
            }
        };
        Ok(PinnedTibia { k: pick(&kf), m: pick(&mf), springs, free, law, relaxed })
    }

    fn load(&self, p: &DrivePoint, ndof: usize) -> DVector<f64> {
        let b = p.vector(ndof);
        DVector::from_iterator(self.free.len(), self.free.iter().map(|&d| b[d]))
    }

    /// The pinned modes of the relaxed bone and how many lie at or below `cutoff_hz`.
    fn pinned_modes(&self, cutoff_hz: f64) -> Result<(Eigen, usize), FrfError> {
        let eig = generalized_symmetric(&self.k, &self.m)?;
        let keep = eig.values.iter().take_while(|&&l| l.sqrt() / (2.0 * std::f64::consts::PI) <= cutoff_hz).count();
        Ok((eig, keep))
    }

    fn e(&self, w: f64) -> Complex<f64> {
        self.law.beam_modulus(Complex::new(0.0, w)) / self.relaxed
    }

    /// Unreduced: a complex LU of `−ω²M + e(jω)K` per frequency.
    pub fn full(&self, p: &DrivePoint, ndof: usize, f_hz: &[f64]) -> Result<Frf, FrfError> {
        let b = self.load(p, ndof).map(|v| Complex::new(v, 0.0));
        let mut out = Vec::with_capacity(f_hz.len());
        for &f in f_hz {
            let w = 2.0 * std::f64::consts::PI * f;
            let e = self.e(w);
            let ks = |i: usize, j: usize| self.springs.as_ref().map_or(0.0, |s| s[(i, j)]);
            let d = DMatrix::from_fn(self.k.nrows(), self.k.ncols(), |i, j| {
                e * self.k[(i, j)] + ks(i, j) - Complex::new(w * w * self.m[(i, j)], 0.0)
            });
            let u = d.lu().solve(&b).ok_or(FrfError::Singular)?;
            out.push(-(w * w) * b.dot(&u));
        }
        Ok(Frf::from_complex(f_hz, out))
    }

    /// Modal: pinned modes below `cutoff_hz` plus the static residual of the rest.
    pub fn modal(&self, p: &DrivePoint, ndof: usize, f_hz: &[f64], cutoff_hz: f64) -> Result<Frf, FrfError> {
        if self.springs.is_some() {
            // the springs do not relax with the bone: e(jω)K + K_s is not diagonal in any
            // real modal basis, so only the unreduced solve is exact
            return Err(FrfError::Method(
                "the modal solution is exact for pinned supports only; use the full solve with elastic supports".into(),
            ));
        }
        let b = self.load(p, ndof);
        let (eig, keep) = self.pinned_modes(cutoff_hz)?;
        // participation (φᵀb)² and the residual flexibility bᵀ(K⁻¹ − Σ φφᵀ/ω²)b
        let part: Vec<f64> = (0..keep).map(|i| eig.vectors.column(i).dot(&b).powi(2)).collect();
        let flex = b.dot(&self.k.clone().cholesky().ok_or(FrfError::Singular)?.solve(&b));
        let residual = flex - (0..keep).map(|i| part[i] / eig.values[i]).sum::<f64>();
        let out = f_hz
            .iter()
            .map(|&f| {
                let w = 2.0 * std::f64::consts::PI * f;
                let e = self.e(w);
                let mut h = Complex::new(residual, 0.0) / e;
                for (p, lambda) in part.iter().zip(eig.values.iter()).take(keep) {
                    h += p / (e * lambda - w * w);
                }
                -(w * w) * h
            })
            .collect();
        Ok(Frf::from_complex(f_hz, out))
    }
}

/// The pinned viscoelastic tibia in the time domain: per pinned mode `p̈ = −ω²p − (ΔE/E_r)ω²(p − z) + φᵀb F`
/// with the relaxing spring's internal variable `ż = β(p − z)` (the standard-linear-solid form
/// of the law), and the drive-point acceleration `y = C x + D F`. The static residual of the
/// truncated modes is left out (it carries no acceleration below the cutoff).
pub struct TimeDomain {
    pub lti: Lti,
    pub c: DVector<f64>,
    pub d: f64,
}

impl PinnedTibia {
    pub fn time_domain(&self, p: &DrivePoint, ndof: usize, cutoff_hz: f64) -> Result<TimeDomain, FrfError> {
        if self.springs.is_some() {
            return Err(FrfError::Method("the modal time domain is built for pinned supports only".into()));
        }
        let b = self.load(p, ndof);
        let (eig, keep) = self.pinned_modes(cutoff_hz)?;
        let sls = self.law.standard_linear_solid();
        let r = (sls.unrelaxed - sls.relaxed) / sls.relaxed;
        let mut a = DMatrix::zeros(3 * keep, 3 * keep);
        let mut bb = DMatrix::zeros(3 * keep, 1);
        let mut c = DVector::zeros(3 * keep);
        let mut d = 0.0;
        for i in 0..keep {
            let (w2, g) = (eig.values[i], eig.vectors.column(i).dot(&b));
            let k = 3 * i;
            a[(k, k + 1)] = 1.0;
            a[(k + 1, k)] = -w2 * (1.0 + r);
            a[(k + 1, k + 2)] = w2 * r;
            a[(k + 2, k)] = sls.rate;
            a[(k + 2, k + 2)] = -sls.rate;
            bb[(k + 1, 0)] = g;
            // acceleration at the drive point: Σ g v̇_i
            c[k] = -g * w2 * (1.0 + r);
            c[k + 2] = g * w2 * r;
            d += g * g;
        }
        Ok(TimeDomain { lti: Lti::new(a, bb).map_err(FrfError::Law)?, c, d })
    }
}

impl PinnedTibia {
    /// Unreduced solve with the sensor as an extra degree of freedom (a mass on a spring and
    /// dashpot along the drive direction): the independent check of [`SensorMount::apply`].
    pub fn full_with_mount(&self, p: &DrivePoint, ndof: usize, f_hz: &[f64], mount: &SensorMount) -> Result<Frf, FrfError> {
        let b = self.load(p, ndof);
        let n = self.k.nrows();
        let mut out = Vec::with_capacity(f_hz.len());
        for &f in f_hz {
            let w = 2.0 * std::f64::consts::PI * f;
            let e = self.e(w);
            let kc = Complex::new(mount.stiffness, w * mount.damping);
            let mut d = DMatrix::from_element(n + 1, n + 1, Complex::new(0.0, 0.0));
            for i in 0..n {
                for j in 0..n {
                    let ks = self.springs.as_ref().map_or(0.0, |s| s[(i, j)]);
                    d[(i, j)] = e * self.k[(i, j)] + ks - Complex::new(w * w * self.m[(i, j)], 0.0) + kc * b[i] * b[j];
                }
                d[(i, n)] = -kc * b[i];
                d[(n, i)] = -kc * b[i];
            }
            d[(n, n)] = kc - w * w * mount.mass;
            let rhs = DVector::from_fn(n + 1, |i, _| Complex::new(if i < n { b[i] } else { 0.0 }, 0.0));
            let u = d.lu().solve(&rhs).ok_or(FrfError::Singular)?;
            out.push(-(w * w) * u[n]);
        }
        Ok(Frf::from_complex(f_hz, out))
    }
}
