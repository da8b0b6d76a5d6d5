//! Dense generalized symmetric eigenproblem `K φ = λ M φ` with mass-normalised vectors.
//!
//! A beam model has a few hundred DOF, so the dense route is exact and fast: Jacobi scaling,
//! Cholesky of the (positive definite, consistent) mass `M = L Lᵀ`, the standard problem
//! `L⁻¹ K L⁻ᵀ y = λ y` by nalgebra's symmetric QR, then `φ = L⁻ᵀ y`, so `φᵀ M φ = I`.
//!
//! faer 0.24's `self_adjoint_eigen` was tried first and rejected: on the free-free tibia (six
//! zero eigenvalues) it returned eigenvectors with residuals `|Kφ - λMφ|` of order 1e4 where
//! nalgebra gives 1e-5; `check_pairs` on the real model (the beam's free-free tibia, in
//! `beam::modes`) guards against such a regression.

use nalgebra::{DMatrix, SymmetricEigen};

/// Why the eigenproblem could not be solved.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
pub enum EigenError {
    #[error("mass matrix is not positive definite (a DOF carries no inertia)")]
    MassNotPositiveDefinite,
    #[error("matrices have mismatched sizes {0}x{1} and {2}x{3}")]
    Shape(usize, usize, usize, usize),
}

/// Eigenvalues (ascending) and M-orthonormal eigenvectors (columns).
pub struct Eigen {
    pub values: Vec<f64>,
    pub vectors: DMatrix<f64>,
}

/// Solves `K φ = λ M φ` for all pairs.
pub fn generalized_symmetric(k: &DMatrix<f64>, m: &DMatrix<f64>) -> Result<Eigen, EigenError> {
    let n = k.nrows();
    if k.ncols() != n || m.nrows() != n || m.ncols() != n {
        return Err(EigenError::Shape(k.nrows(), k.ncols(), m.nrows(), m.ncols()));
    }
    // Jacobi scaling D = diag(M)^-1/2: translations and rotations differ in scale by many
    // orders (m vs rad), which would otherwise amplify round-off in L⁻¹ K L⁻ᵀ.
    if (0..n).any(|i| !(m[(i, i)] > 0.0)) {
        return Err(EigenError::MassNotPositiveDefinite);
    }
    let d: Vec<f64> = (0..n).map(|i| 1.0 / m[(i, i)].sqrt()).collect();
    let ms = DMatrix::from_fn(n, n, |i, j| d[i] * m[(i, j)] * d[j]);
    let ks = DMatrix::from_fn(n, n, |i, j| d[i] * k[(i, j)] * d[j]);
    let l = ms.cholesky().ok_or(EigenError::MassNotPositiveDefinite)?.unpack();
    // C = L⁻¹ K L⁻ᵀ, formed as L⁻¹ (L⁻¹ K)ᵀ using the symmetry of K.
    let x = l.solve_lower_triangular(&ks).expect("Cholesky factor has a positive diagonal");
    let c = l.solve_lower_triangular(&x.transpose()).expect("Cholesky factor has a positive diagonal");
    let c = (&c + c.transpose()) * 0.5;
    let evd = SymmetricEigen::new(c);
    let mut order: Vec<usize> = (0..n).collect();
    order.sort_by(|&a, &b| evd.eigenvalues[a].total_cmp(&evd.eigenvalues[b]));
    let values = order.iter().map(|&i| evd.eigenvalues[i]).collect();
    let y = DMatrix::from_fn(n, n, |r, c| evd.eigenvectors[(r, order[c])]);
    let mut vectors = l.transpose().solve_upper_triangular(&y).expect("Cholesky factor has a positive diagonal");
    for (i, mut row) in vectors.row_iter_mut().enumerate() {
        row *= d[i];
    }
    Ok(Eigen { values, vectors })
}

/// Asserts the defining property of every pair: `|Kφ − λMφ| ≤ tol · max|λ| · |Mφ|`,
/// `ΦᵀMΦ = I` to 1e-9, eigenvalues ascending.
#[cfg(test)]
pub(crate) fn check_pairs(k: &DMatrix<f64>, m: &DMatrix<f64>, e: &Eigen, tol: f64) {
    let n = k.nrows();
    let scale = e.values.iter().fold(0.0f64, |a, v| a.max(v.abs()));
    for i in 0..n {
        let phi = e.vectors.column(i);
        let r = k * phi - (m * phi) * e.values[i];
        // residual relative to the spectrum's scale: backward stability of symmetric QR
        assert!(r.norm() <= tol * scale * (m * phi).norm(), "pair {i}: residual {}", r.norm());
    }
    let g = e.vectors.transpose() * m * &e.vectors;
    assert!((g - DMatrix::<f64>::identity(n, n)).norm() < 1e-9);
    assert!(e.values.windows(2).all(|w| w[0] <= w[1]));
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn defining_property_on_random_spd_pair() {
        let n = 30;
        let mut seed = 7u64;
        let mut rnd = || {
            seed = seed.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
            (seed >> 11) as f64 / (1u64 << 53) as f64 - 0.5
        };
        let a = DMatrix::from_fn(n, n, |_, _| rnd());
        let b = DMatrix::from_fn(n, n, |_, _| rnd());
        let k = &a * a.transpose() + DMatrix::<f64>::identity(n, n);
        let m = &b * b.transpose() + DMatrix::<f64>::identity(n, n) * 2.0;
        let e = generalized_symmetric(&k, &m).unwrap();
        check_pairs(&k, &m, &e, 1e-12);
    }
}
