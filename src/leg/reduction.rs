//! The reduced leg: a Galerkin projection `U = Γ P` of the assembled arrays (seed 001 eq. 6-7),
//! `D_r(jω) = Σ c_g(jω) Γᵀ K_g Γ`, each array projected once.
//!
//! Why not fixed-bone flesh modes: read as the seed prints them (see
//! [`crate::viscoelastic`]), the relaxed soft tissue has 2G = 345 Pa, so every fixed-bone
//! flesh mode of the seed mesh lies between 2 and 220 Hz — inside the band. Truncating them
//! leaves the flesh statically attached where it really is isolated: 60 of 462 modes gave
//! errors of 700 %, 350 gave 4 %. The flesh has no modal gap to exploit.
//!
//! So the basis is built from responses instead (a multi-point rational Krylov / proper
//! orthogonal decomposition basis): unreduced solutions `U(jω_k)` (real and imaginary parts)
//! for every input, at training frequencies over the band and for a set of training laws
//! (by default the seed's flesh and ligament laws for the model's end conditions),
//! orthonormalised by a mass-weighted SVD and truncated at a relative singular value. The
//! basis is formed once: any B value, support stiffness or damping is a new set of scalar
//! coefficients on the same small arrays. Its accuracy for laws outside the training set is
//! tested on a held-out law.

use nalgebra::{Complex, DMatrix, DVector};

use crate::leg::{coefficients, mounted, LegError, LegModel};
use crate::linalg::SymBand;
use crate::viscoelastic::LegRun;
use crate::viscoelastic::{Frf, SensorMount};

type C = Complex<f64>;

/// How the basis is trained.
#[derive(Clone, Debug, PartialEq, serde::Serialize)]
pub struct ReductionSettings {
    /// Training frequencies [Hz] (0 gives the static shapes).
    pub frequencies: Vec<f64>,
    /// Singular values below `tolerance` × the largest are dropped.
    pub tolerance: f64,
}

impl Default for ReductionSettings {
    fn default() -> Self {
        // 0 Hz and every 5 Hz to 1.2 kHz: the band plus a margin for the peaks near 1 kHz
        ReductionSettings { frequencies: (0..=240).map(|i| 5.0 * i as f64).collect(), tolerance: 1e-7 }
    }
}

pub struct ReducedLeg {
    /// Basis (free DOFs × coordinates), mass-orthonormal.
    pub basis: DMatrix<f64>,
    /// `Γᵀ K_g Γ` in [`crate::leg::ARRAY_NAMES`] order.
    pub arrays: Vec<DMatrix<f64>>,
    /// Solves made to train it.
    pub training_solves: usize,
}

impl ReducedLeg {
    /// Trains a basis on `laws` (runs whose end conditions match the model) for the input
    /// vectors `inputs`.
    pub fn build(model: &LegModel, laws: &[LegRun], inputs: &[DVector<f64>], settings: &ReductionSettings) -> Result<ReducedLeg, LegError> {
        let n = model.ndof();
        let arrays = model.arrays.all();
        let mut snaps: Vec<DVector<f64>> = Vec::new();
        let mut solves = 0;
        for law in laws {
            for &fr in &settings.frequencies {
                let w = 2.0 * std::f64::consts::PI * fr;
                let c = coefficients(law, C::new(0.0, w));
                let parts: Vec<(C, &SymBand<f64>)> = c.iter().copied().zip(arrays.iter().copied()).collect();
                let d = SymBand::combine(&parts);
                let fac = d.factor();
                for b in inputs {
                    let f: Vec<C> = b.iter().map(|&v| C::new(v, 0.0)).collect();
                    let u = fac.solve(&f);
                    let res = d.residual(&u, &f);
                    solves += 1;
                    if !(res < 1e-8) {
                        return Err(LegError::Inaccurate { f_hz: fr, residual: res });
                    }
                    let re = DVector::from_iterator(n, u.iter().map(|z| z.re));
                    let im = DVector::from_iterator(n, u.iter().map(|z| z.im));
                    for v in [re, im] {
                        let norm = v.norm();
                        if norm > 0.0 {
                            snaps.push(v / norm);
                        }
                    }
                }
            }
        }
        if snaps.is_empty() {
            return Err(LegError::Law("no training snapshots".into()));
        }
        // mass-weighted POD: with M = L Lᵀ, the left singular vectors U of Lᵀ S (from the
        // n × n matrix Lᵀ S Sᵀ L) give the M-orthonormal Γ = L⁻ᵀ U
        let s = DMatrix::from_columns(&snaps);
        let l = model.arrays.mass.to_dense().cholesky().ok_or(LegError::Law("the mass array is not positive definite".into()))?.unpack();
        let y = l.transpose() * &s;
        let c = &y * y.transpose();
        let eig = nalgebra::SymmetricEigen::new((&c + c.transpose()) * 0.5);
        let smax = eig.eigenvalues.iter().cloned().fold(0.0, f64::max);
        let mut order: Vec<usize> = (0..n).filter(|&i| eig.eigenvalues[i] > settings.tolerance.powi(2) * smax).collect();
        order.sort_by(|&a, &b| eig.eigenvalues[b].total_cmp(&eig.eigenvalues[a]));
        let u = DMatrix::from_fn(n, order.len(), |r, k| eig.eigenvectors[(r, order[k])]);
        let basis = l.transpose().solve_upper_triangular(&u).expect("positive diagonal");
        let reduced = arrays.iter().map(|x| x.project(&basis)).collect();
        Ok(ReducedLeg { basis, arrays: reduced, training_solves: solves })
    }

    pub fn size(&self) -> usize {
        self.basis.ncols()
    }

    /// `Γᵀ v`.
    pub fn project(&self, v: &DVector<f64>) -> DVector<f64> {
        self.basis.transpose() * v
    }

    /// Reduced accelerance `−ω² sᵀΓP` with `D_r(jω) P = Γᵀ F`.
    pub fn frf(
        &self,
        run: &LegRun,
        drive: &DVector<f64>,
        sensor: &DVector<f64>,
        mount: Option<&SensorMount>,
        f_hz: &[f64],
    ) -> Result<Frf, LegError> {
        let (b, s) = (self.project(drive), self.project(sensor));
        let bc = b.map(|v| C::new(v, 0.0));
        let k = self.size();
        let mut out = Vec::with_capacity(f_hz.len());
        // faer's blocked LU: several times nalgebra's at these sizes (the whole point of the
        // reduced sweep)
        let mut d = faer::Mat::<C>::zeros(k, k);
        let mut rhs = faer::Mat::<C>::zeros(k, 2);
        for &fr in f_hz {
            let w = 2.0 * std::f64::consts::PI * fr;
            let c = coefficients(run, C::new(0.0, w));
            for j in 0..k {
                for i in 0..k {
                    let mut v = C::new(0.0, 0.0);
                    for (cg, a) in c.iter().zip(&self.arrays) {
                        v += cg * a[(i, j)];
                    }
                    d[(i, j)] = v;
                }
            }
            for i in 0..k {
                rhs[(i, 0)] = bc[i];
                rhs[(i, 1)] = C::new(s[i], 0.0);
            }
            let lu = d.partial_piv_lu();
            let x = faer::linalg::solvers::Solve::solve(&lu, &rhs);
            if (0..k).any(|i| !x[(i, 0)].is_finite() || !x[(i, 1)].is_finite()) {
                return Err(LegError::Singular(fr));
            }
            let cu: C = (0..k).map(|i| x[(i, 0)] * s[i]).sum();
            let y = match mount {
                None => cu,
                Some(m) => mounted(m, w, cu, (0..k).map(|i| x[(i, 1)] * s[i]).sum()),
            };
            out.push(-(w * w) * y);
        }
        Ok(Frf::from_complex(f_hz, out))
    }
}
