//! Dense generalized symmetric eigenproblem `K φ = λ M φ` with mass-normalised vectors.
//!
//! A beam model has a few hundred DOF, so the dense route is exact and fast: Cholesky of the
//! (positive definite, consistent) mass `M = L Lᵀ`, the standard problem `L⁻¹ K L⁻ᵀ y = λ y`,
//! then `φ = L⁻ᵀ y`, which makes `φᵀ M φ = I`.

use faer::linalg::triangular_solve::{solve_lower_triangular_in_place, solve_upper_triangular_in_place};
use faer::{Mat, MatRef, Par, Side};

/// Why the eigenproblem could not be solved.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
pub enum EigenError {
    #[error("mass matrix is not positive definite (a DOF carries no inertia)")]
    MassNotPositiveDefinite,
    #[error("symmetric eigen solver did not converge")]
    NoConvergence,
    #[error("matrices have mismatched sizes {0}x{1} and {2}x{3}")]
    Shape(usize, usize, usize, usize),
}

/// Eigenvalues (ascending) and M-orthonormal eigenvectors (columns).
pub struct Eigen {
    pub values: Vec<f64>,
    pub vectors: Mat<f64>,
}

/// Solves `K φ = λ M φ` for all pairs.
pub fn generalized_symmetric(k: MatRef<'_, f64>, m: MatRef<'_, f64>) -> Result<Eigen, EigenError> {
    let n = k.nrows();
    if k.ncols() != n || m.nrows() != n || m.ncols() != n {
        return Err(EigenError::Shape(k.nrows(), k.ncols(), m.nrows(), m.ncols()));
    }
    let llt = m.llt(Side::Lower).map_err(|_| EigenError::MassNotPositiveDefinite)?;
    let l = llt.L();
    // C = L⁻¹ K L⁻ᵀ, formed as L⁻¹ (L⁻¹ K)ᵀ using the symmetry of K.
    let mut x = k.to_owned();
    solve_lower_triangular_in_place(l, x.as_mut(), Par::Seq);
    let mut c = x.transpose().to_owned();
    solve_lower_triangular_in_place(l, c.as_mut(), Par::Seq);
    let c = Mat::from_fn(n, n, |i, j| 0.5 * (c[(i, j)] + c[(j, i)]));
    let evd = c.self_adjoint_eigen(Side::Lower).map_err(|_| EigenError::NoConvergence)?;
    let values: Vec<f64> = (0..n).map(|i| evd.S()[i]).collect();
    let mut vectors = evd.U().to_owned();
    solve_upper_triangular_in_place(l.transpose(), vectors.as_mut(), Par::Seq);
    Ok(Eigen { values, vectors })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn defining_property_on_random_spd_pair() {
        // |K φ - λ M φ| small and φᵀ M φ = I, for a random SPD pair.
        let n = 30;
        let mut seed = 7u64;
        let mut rnd = || {
            seed = seed.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
            (seed >> 11) as f64 / (1u64 << 53) as f64 - 0.5
        };
        let a = Mat::from_fn(n, n, |_, _| rnd());
        let b = Mat::from_fn(n, n, |_, _| rnd());
        let k = &a * a.transpose() + Mat::<f64>::identity(n, n);
        let m = &b * b.transpose() + Mat::<f64>::identity(n, n) * 2.0;
        let e = generalized_symmetric(k.as_ref(), m.as_ref()).unwrap();
        for i in 0..n {
            let phi = e.vectors.col(i);
            let r = &k * phi - (&m * phi) * e.values[i];
            assert!(r.norm_l2() < 1e-10 * k.norm_l2(), "residual {}", r.norm_l2());
        }
        let g = e.vectors.transpose() * &m * &e.vectors;
        assert!((g - Mat::<f64>::identity(n, n)).norm_l2() < 1e-10);
        assert!(e.values.windows(2).all(|w| w[0] <= w[1]));
    }
}
