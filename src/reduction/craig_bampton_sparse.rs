//! Craig–Bampton reduction of a large sparse model (the solid tibia), same conventions as the
//! dense [`crate::reduction`]: boundary DOFs B (the interface nodes), interior I, basis
//!
//! ```text
//! T = [Ψ_C | Φ_N],   Ψ_C = [I ; −K_II⁻¹ K_IB] (constraint modes),   Φ_N = [0 ; φ] (fixed-interface modes)
//! ```
//!
//! One sparse Cholesky of K_II serves both: the constraint modes are its solves with the nb
//! columns of K_IB at once, and the fixed-interface modes are the shift-invert Lanczos of
//! [`crate::sparse`] on the same factor. `K_red = Tᵀ K T`, `M_red = Tᵀ M T` are small and
//! dense; [`SparseCraigBampton::orthonormalise`] then diagonalises them exactly like the dense
//! reduction (rigid-body modes first).

use std::time::Instant;

use faer::sparse::linalg::matmul::sparse_dense_matmul;
use faer::sparse::{SparseColMat, SymbolicSparseColMat};
use faer::{Accum, Mat};
use nalgebra::DMatrix;

use crate::linalg::{generalized_symmetric, EigenError};
use crate::sparse::{
    analyses, cholesky_of_k, peak_rss_bytes, EigenOptions, GeneralizedModes, ModeRequest, Plan, SolveReport, SparseEigenError,
};
use crate::sparse::{inner, submatrix, symmetric_times, FactorError, PencilPattern};

#[derive(Debug, thiserror::Error)]
pub enum SparseReductionError {
    #[error(transparent)]
    Eigen(#[from] SparseEigenError),
    #[error(transparent)]
    Factor(#[from] FactorError),
    #[error(transparent)]
    Dense(#[from] EigenError),
    #[error("boundary DOF {0} is out of range (the model has {1} DOFs)")]
    BoundaryOutOfRange(usize, usize),
    #[error("boundary DOF {0} is listed twice")]
    BoundaryRepeated(usize),
    #[error("matrices are {0}x{1} (K) and {2}x{3} (M), expected equal square")]
    Shape(usize, usize, usize, usize),
    #[error("the ordering does not cover the model's {0} DOFs")]
    Ordering(usize),
    #[error("the orthonormal reduced model has {found} near-zero eigenvalues, expected {expected} rigid-body modes")]
    RigidBody { found: usize, expected: usize },
}

/// Time and memory of one reduction.
#[derive(Clone, Debug, Default, serde::Serialize)]
pub struct ReductionReport {
    pub n: usize,
    pub n_boundary: usize,
    pub n_modes: usize,
    pub nnz_factor: usize,
    pub analysis_s: f64,
    pub factor_s: f64,
    pub constraint_modes_s: f64,
    pub eigen_s: f64,
    pub projection_s: f64,
    pub total_s: f64,
    pub peak_rss_bytes: Option<u64>,
    pub eigen: crate::sparse::SolveReport,
}

/// The reduced model: coordinates `q = [u_B (nb) | η (nm)]`, `u = T q`.
pub struct SparseCraigBampton {
    /// Boundary DOFs in the order of the first nb reduced coordinates.
    pub boundary: Vec<usize>,
    /// Ψ_C (n × nb): static response to a unit displacement of each boundary DOF, the others
    /// held; identity on the boundary rows.
    pub constraint_modes: Mat<f64>,
    /// Fixed-interface modes (n × nm, zero on boundary rows), M-orthonormal.
    pub fixed_interface: GeneralizedModes,
    /// `Tᵀ K T`, `Tᵀ M T` ((nb+nm)², symmetric).
    pub k_reduced: Mat<f64>,
    pub m_reduced: Mat<f64>,
    pub report: ReductionReport,
}

/// Eigen-decomposition of the reduced pencil (the orthonormalisation of seed 002 eq. 2.14).
pub struct OrthonormalModes {
    /// ω*² ascending, the rigid-body ones set to exactly 0.
    pub omega2: Vec<f64>,
    /// Ψ ((nb+nm)²): `Ψᵀ M_red Ψ = I`, `Ψᵀ K_red Ψ = diag(ω*²)`.
    pub psi: DMatrix<f64>,
}

impl SparseCraigBampton {
    pub fn n_reduced(&self) -> usize {
        self.k_reduced.nrows()
    }

    /// Full-model DOFs per reduced coordinate: `T = [Ψ_C | Φ_N]` (n × (nb+nm)).
    pub fn basis(&self) -> Mat<f64> {
        let (n, nb, nm) = (self.constraint_modes.nrows(), self.boundary.len(), self.fixed_interface.len());
        let mut t = Mat::zeros(n, nb + nm);
        t.get_mut(.., ..nb).copy_from(&self.constraint_modes);
        t.get_mut(.., nb..).copy_from(&self.fixed_interface.vectors);
        t
    }

    /// Orthonormal modes of the reduced model, as the dense reduction: eigenvalues below
    /// 1e-9 × the largest count as rigid-body modes and must number `expected_rigid` (6 for a
    /// free body, 0 if the boundary is grounded elsewhere).
    pub fn orthonormalise(&self, expected_rigid: usize) -> Result<OrthonormalModes, SparseReductionError> {
        let r = self.n_reduced();
        let k = DMatrix::from_fn(r, r, |i, j| self.k_reduced[(i, j)]);
        let m = DMatrix::from_fn(r, r, |i, j| self.m_reduced[(i, j)]);
        let e = generalized_symmetric(&k, &m)?;
        let mut omega2 = e.values;
        let scale = omega2.last().copied().unwrap_or(1.0).abs().max(1.0);
        let rigid = omega2.iter().filter(|l| l.abs() < 1e-9 * scale).count();
        if rigid != expected_rigid {
            return Err(SparseReductionError::RigidBody { found: rigid, expected: expected_rigid });
        }
        omega2[..rigid].iter_mut().for_each(|l| *l = 0.0);
        Ok(OrthonormalModes { omega2, psi: e.vectors })
    }

    /// Full-model mode shapes of the orthonormal modes: `Φ = T Ψ` (n × (nb+nm)), `Φᵀ M Φ = I`.
    pub fn orthonormal_shapes(&self, modes: &OrthonormalModes) -> Mat<f64> {
        let t = self.basis();
        let r = self.n_reduced();
        let psi = Mat::from_fn(r, r, |i, j| modes.psi[(i, j)]);
        &t * &psi
    }
}

/// Reduces `(K, M)` (n×n, symmetric, both triangles stored) to the `boundary` DOFs plus the
/// requested fixed-interface modes. `opts.ordering` refers to the full model's DOFs.
pub fn sparse_craig_bampton(
    k: &SparseColMat<usize, f64>,
    m: &SparseColMat<usize, f64>,
    boundary: &[usize],
    request: ModeRequest,
    opts: &EigenOptions,
) -> Result<SparseCraigBampton, SparseReductionError> {
    let t0 = Instant::now();
    let n = k.nrows();
    if k.ncols() != n || m.nrows() != n || m.ncols() != n {
        return Err(SparseReductionError::Shape(k.nrows(), k.ncols(), m.nrows(), m.ncols()));
    }
    let mut is_boundary = vec![false; n];
    for &b in boundary {
        if b >= n {
            return Err(SparseReductionError::BoundaryOutOfRange(b, n));
        }
        if is_boundary[b] {
            return Err(SparseReductionError::BoundaryRepeated(b));
        }
        is_boundary[b] = true;
    }
    let interior: Vec<usize> = (0..n).filter(|&i| !is_boundary[i]).collect();
    let nb = boundary.len();
    let bar = stage_bar(opts.progress);
    let stage = |msg: &str| {
        if let Some(b) = &bar {
            b.set_message(msg.to_string());
        }
    };

    stage("analysis of K_II");
    let (kii, kib) = split(k, &interior, boundary);
    let (mii, _) = split(m, &interior, boundary);
    let ordering = opts.ordering.restricted(&interior, n).ok_or(SparseReductionError::Ordering(n))?;
    let pattern = PencilPattern::new(kii.as_ref(), mii.as_ref()).map_err(FactorError::from)?;
    drop((kii, mii));
    // the mass terms on the interior unknowns
    let mut new_index = vec![usize::MAX; n];
    for (r, &i) in interior.iter().enumerate() {
        new_index[i] = r;
    }
    let mut row = 0;
    for t in &opts.mass_terms {
        t.validate(n, row)?;
        row += t.g.nrows();
    }
    let terms: Vec<_> = opts.mass_terms.iter().filter_map(|t| t.restricted(&new_index)).collect();
    let (sturm, own) = analyses(&pattern, &terms, &ordering, opts.par())?;
    let analysis_s = t0.elapsed().as_secs_f64();
    let mut eigen_report = SolveReport { analysis_s, ..Default::default() };
    let plan = Plan::new(&pattern, &sturm, request, opts, &mut eigen_report)?;

    stage("Cholesky of K_II");
    let t1 = Instant::now();
    let chol = cholesky_of_k(&pattern, &sturm, own.as_ref(), &mut eigen_report)?;
    let factor_s = t1.elapsed().as_secs_f64();
    eigen_report.factor_s = factor_s;

    stage("constraint modes");
    let t2 = Instant::now();
    let mut x = kib; // ni × nb, becomes K_II⁻¹ K_IB
    chol.solve_in_place(x.as_mut());
    let mut constraint_modes = Mat::zeros(n, nb);
    for (c, &b) in boundary.iter().enumerate() {
        constraint_modes[(b, c)] = 1.0;
    }
    for c in 0..nb {
        for (r, &i) in interior.iter().enumerate() {
            constraint_modes[(i, c)] = -x[(r, c)];
        }
    }
    drop(x);
    let constraint_modes_s = t2.elapsed().as_secs_f64();

    stage("fixed-interface modes (block Lanczos)");
    let t3 = Instant::now();
    // the Sturm check needs a second factor of the same size: beside this one while small
    // enough, else after freeing it
    let modes = plan.solve(&pattern, &sturm, chol, opts, eigen_report)?;
    let nm = modes.len();
    let mut padded = Mat::zeros(n, nm);
    for c in 0..nm {
        for (r, &i) in interior.iter().enumerate() {
            padded[(i, c)] = modes.vectors[(r, c)];
        }
    }
    let fixed_interface = GeneralizedModes { omega2: modes.omega2, vectors: padded, report: modes.report };
    drop(pattern);
    let eigen_s = t3.elapsed().as_secs_f64();

    stage("projection");
    let t4 = Instant::now();
    let mut cb = SparseCraigBampton {
        boundary: boundary.to_vec(),
        constraint_modes,
        fixed_interface,
        k_reduced: Mat::zeros(0, 0),
        m_reduced: Mat::zeros(0, 0),
        report: ReductionReport::default(),
    };
    let t = cb.basis();
    let par = opts.par();
    let project = |a: &SparseColMat<usize, f64>| {
        let ar = a.as_ref();
        let at = match ar.symbolic().col_nnz() {
            None => symmetric_times(ar.symbolic().col_ptr(), ar.symbolic().row_idx(), ar.val(), t.as_ref()),
            Some(_) => {
                let mut at = Mat::zeros(n, nb + nm);
                sparse_dense_matmul(at.as_mut(), Accum::Replace, ar, t.as_ref(), 1.0, par);
                at
            }
        };
        let r = inner(t.as_ref(), at.as_ref());
        Mat::from_fn(nb + nm, nb + nm, |i, j| 0.5 * (r[(i, j)] + r[(j, i)]))
    };
    cb.k_reduced = project(k);
    cb.m_reduced = project(m);
    let projection_s = t4.elapsed().as_secs_f64();
    if let Some(b) = bar {
        b.finish_and_clear();
    }
    cb.report = ReductionReport {
        n,
        n_boundary: nb,
        n_modes: nm,
        nnz_factor: sturm.factor_nnz(),
        analysis_s,
        factor_s,
        constraint_modes_s,
        eigen_s,
        projection_s,
        total_s: t0.elapsed().as_secs_f64(),
        peak_rss_bytes: peak_rss_bytes(),
        eigen: cb.fixed_interface.report.clone(),
    };
    Ok(cb)
}

/// `A_II` (sparse, interior renumbered 0..ni) and `A_IB` (dense ni × nb).
fn split(a: &SparseColMat<usize, f64>, interior: &[usize], boundary: &[usize]) -> (SparseColMat<usize, f64>, Mat<f64>) {
    let mut new_index = vec![usize::MAX; a.nrows()];
    for (r, &i) in interior.iter().enumerate() {
        new_index[i] = r;
    }
    let aii = submatrix(a, interior);
    let a = a.as_ref();
    let mut aib = Mat::zeros(interior.len(), boundary.len());
    for (c, &j) in boundary.iter().enumerate() {
        for (&i, &v) in a.row_idx_of_col_raw(j).iter().zip(a.val_of_col(j)) {
            if new_index[i] != usize::MAX {
                aib[(new_index[i], c)] += v;
            }
        }
    }
    (aii, aib)
}

/// A dense symmetric matrix as sparse (entries with |a_ij| > 0), both triangles: for tests and
/// for the beam model.
pub fn sparse_from_dense(a: &DMatrix<f64>) -> SparseColMat<usize, f64> {
    let (r, c) = a.shape();
    let mut col_ptr = vec![0usize];
    let (mut row_idx, mut vals) = (Vec::new(), Vec::new());
    for j in 0..c {
        for i in 0..r {
            if a[(i, j)] != 0.0 {
                row_idx.push(i);
                vals.push(a[(i, j)]);
            }
        }
        col_ptr.push(row_idx.len());
    }
    SparseColMat::new(SymbolicSparseColMat::new_checked(r, c, col_ptr, None, row_idx), vals)
}

fn stage_bar(show: bool) -> Option<indicatif::ProgressBar> {
    if !show {
        return None;
    }
    let bar = indicatif::ProgressBar::new_spinner();
    bar.set_style(indicatif::ProgressStyle::with_template("{spinner} Craig–Bampton [{elapsed_precise}] {msg}").unwrap());
    bar.enable_steady_tick(std::time::Duration::from_millis(200));
    Some(bar)
}
