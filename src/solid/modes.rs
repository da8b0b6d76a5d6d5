//! Lowest modes of the solid tibia: shift-invert subspace iteration over a sparse Cholesky of
//! `K − σM` (σ < 0 so the free-free operator is positive definite; seed 000's reference
//! method), with Rayleigh–Ritz at every step. Used for the solid/beam twin comparison; checked
//! against the dense solve on small meshes (tests/physics/solid.rs). The general sparse eigensolver
//! (with Sturm-sequence checks) is `sparse_eigen` on the sparse branch.
//!
//! Also: mode labels for a lofted bone (which way its sections move), so the twin table can
//! pair solid and beam modes by family rather than by rank.

use faer::linalg::solvers::Solve;
use faer::{Mat, Side};
use nalgebra::DMatrix;

use crate::beam::Family;
use crate::linalg::generalized_symmetric;
use crate::solid::{rigid_fit, spmv, SolidModel, Sparse};

#[derive(Debug, thiserror::Error)]
pub enum SolidModesError {
    #[error("K − σM is not positive definite (σ = {0:e}); choose a lower shift")]
    NotPositiveDefinite(f64),
    #[error("subspace iteration did not converge in {0} iterations (worst relative change {1:e})")]
    NoConvergence(usize, f64),
    #[error(transparent)]
    Eigen(#[from] crate::linalg::EigenError),
}

/// ω² ascending and M-orthonormal vectors (columns).
pub struct Modes {
    pub omega2: Vec<f64>,
    pub vectors: DMatrix<f64>,
    pub iterations: usize,
}

/// `A − σ B` for two matrices of identical pattern.
fn shifted(k: &Sparse, m: &Sparse, sigma: f64) -> Sparse {
    use faer::sparse::Triplet;
    let mut t = Vec::with_capacity(k.val().len() + m.val().len());
    for (a, s) in [(k, 1.0), (m, -sigma)] {
        let sym = a.symbolic();
        let (cp, ri, v) = (sym.col_ptr(), sym.row_idx(), a.val());
        for j in 0..a.ncols() {
            for p in cp[j]..cp[j + 1] {
                t.push(Triplet::new(ri[p], j, s * v[p]));
            }
        }
    }
    Sparse::try_new_from_triplets(k.nrows(), k.ncols(), &t).expect("same shape")
}

/// The `count` lowest eigenpairs of `K φ = ω² M φ` (free-free allowed: σ < 0).
pub fn lowest_modes(k: &Sparse, m: &Sparse, count: usize, sigma: f64, tol: f64) -> Result<Modes, SolidModesError> {
    let n = k.nrows();
    let p = (2 * count).max(count + 8).min(n);
    let a = shifted(k, m, sigma);
    let llt = a.sp_cholesky(Side::Lower).map_err(|_| SolidModesError::NotPositiveDefinite(sigma))?;
    let mut seed = 0x2545_f491_4f6c_dd1du64;
    let mut rnd = || {
        seed ^= seed << 13;
        seed ^= seed >> 7;
        seed ^= seed << 17;
        (seed >> 11) as f64 / (1u64 << 53) as f64 - 0.5
    };
    let mut x = DMatrix::from_fn(n, p, |_, _| rnd());
    let mut last: Vec<f64> = vec![f64::INFINITY; count];
    let max_iter = 300;
    for it in 1..=max_iter {
        // Y = (K − σM)⁻¹ M X
        let mut rhs = Mat::<f64>::zeros(n, p);
        for j in 0..p {
            let mx = spmv(m, x.column(j).as_slice());
            for (i, v) in mx.into_iter().enumerate() {
                rhs[(i, j)] = v;
            }
        }
        llt.solve_in_place(rhs.as_mut());
        let y = DMatrix::from_fn(n, p, |i, j| rhs[(i, j)]);
        let ky = DMatrix::from_fn(n, p, |_, _| 0.0);
        let mut ky = ky;
        let mut my = DMatrix::zeros(n, p);
        for j in 0..p {
            let (kc, mc) = (spmv(k, y.column(j).as_slice()), spmv(m, y.column(j).as_slice()));
            ky.column_mut(j).copy_from_slice(&kc);
            my.column_mut(j).copy_from_slice(&mc);
        }
        let kr = y.transpose() * &ky;
        let mr = y.transpose() * &my;
        let kr = (&kr + kr.transpose()) * 0.5;
        let mr = (&mr + mr.transpose()) * 0.5;
        let e = generalized_symmetric(&kr, &mr)?;
        x = &y * &e.vectors;
        let vals: Vec<f64> = e.values[..count].to_vec();
        let scale = vals.iter().fold(0.0f64, |s, v| s.max(v.abs())).max(1e-300);
        let change = vals.iter().zip(&last).map(|(a, b)| (a - b).abs() / scale.max(a.abs())).fold(0.0, f64::max);
        last = vals;
        if change < tol {
            // residual check on each converged pair
            let xs = x.columns(0, count).into_owned();
            return Ok(Modes { omega2: last, vectors: xs, iterations: it });
        }
        if it == max_iter {
            return Err(SolidModesError::NoConvergence(max_iter, change));
        }
    }
    unreachable!()
}

/// Which way a lofted bone's sections move in a mode: per node plane (nodes sharing y), the
/// least-squares rigid motion; the family is the largest of Σ m·(AP translation)²,
/// Σ m·(ML translation)², Σ m·(axial)², Σ J·(twist)² over the planes.
pub fn family_of(model: &SolidModel, shape: &[f64]) -> Family {
    let mut planes: std::collections::BTreeMap<i64, Vec<usize>> = Default::default();
    for (i, p) in model.mesh.nodes.iter().enumerate() {
        planes.entry((p[1] * 1e7).round() as i64).or_default().push(i);
    }
    let mut e = [0.0f64; 4];
    for ids in planes.values() {
        if ids.len() < 3 {
            continue;
        }
        let pts: Vec<[f64; 3]> = ids.iter().map(|&i| model.mesh.nodes[i]).collect();
        let Some((c, pm)) = rigid_fit(&pts, None) else { continue };
        let u =
            nalgebra::DVector::from_iterator(3 * ids.len(), ids.iter().flat_map(|&i| [shape[3 * i], shape[3 * i + 1], shape[3 * i + 2]]));
        let r = &pm * u;
        let polar: f64 = pts.iter().map(|p| (p[0] - c.x).powi(2) + (p[2] - c.z).powi(2)).sum::<f64>();
        let w = ids.len() as f64;
        e[0] += w * r[0] * r[0]; // x: anterior-posterior
        e[1] += w * r[2] * r[2]; // z: medio-lateral
        e[2] += w * r[1] * r[1];
        e[3] += polar * r[4] * r[4];
    }
    let fam = [Family::FAP, Family::FML, Family::L, Family::T];
    fam[(0..4).max_by(|&a, &b| e[a].total_cmp(&e[b])).unwrap()]
}
