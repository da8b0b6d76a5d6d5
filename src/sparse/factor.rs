//! Sparse symmetric factorisations for the solid model: one symbolic analysis (fill-reducing
//! ordering, elimination tree, supernodes) of the common pattern of K and M, reused for every
//! numeric factorisation of `K − σ M` — the Cholesky of K for shift-invert and the constraint
//! modes, and the LDLᵀ at a trial shift whose negative pivots count the eigenvalues below it
//! (Sylvester's law of inertia: the Sturm sequence check).

use faer::dyn_stack::{MemBuffer, MemStack};
use faer::linalg::cholesky::ldlt::factor::LdltRegularization;
use faer::sparse::linalg::cholesky::{
    factorize_symbolic_cholesky, simplicial, supernodal, CholeskySymbolicParams, LltRef, SymbolicCholesky, SymbolicCholeskyRaw,
    SymmetricOrdering,
};
use faer::sparse::SparseColMatRef;
use faer::{Conj, MatMut, Par, Side};

use crate::sparse::{Ordering, PatternError, PencilPattern};

/// Why a factorisation failed.
#[derive(Debug, thiserror::Error)]
pub enum FactorError {
    #[error(transparent)]
    Pattern(#[from] PatternError),
    #[error("the stiffness is not positive definite (Cholesky failed): the interface does not hold the body, or K is wrong")]
    NotPositiveDefinite,
    #[error("K − σM is exactly singular at σ = {0:e} (zero pivot): σ is an eigenvalue")]
    SingularShift(f64),
    #[error("the ordering has {0} entries for a matrix with {1} rows, or is not a permutation")]
    BadOrdering(usize, usize),
    #[error("mass term starting at border row {0}: its G is not rank × dofs, names an unknown out of range, is not finite, or reaches outside M's pattern")]
    BadMassTerm(usize),
    #[error("METIS could not order the {0}-row matrix (out of memory, or more than 2^31 graph edges)")]
    MetisFailed(usize),
    #[error("sparse factorisation ran out of memory or overflowed its indices: {0}")]
    Faer(String),
}

/// The symbolic analysis, done once.
pub struct Analysis {
    pub symbolic: SymbolicCholesky<usize>,
    pub par: Par,
}

impl Analysis {
    pub fn new(pattern: &PencilPattern, ordering: &Ordering, par: Par) -> Result<Analysis, FactorError> {
        let sym = pattern.symbolic();
        let perm = match ordering {
            Ordering::Amd => None,
            Ordering::Custom(p) => Some(crate::sparse::permutation(p, pattern.n).ok_or(FactorError::BadOrdering(p.len(), pattern.n))?),
            Ordering::Coordinates(_) => Some(ordering.permutation(pattern).ok_or(FactorError::BadOrdering(0, pattern.n))?),
            Ordering::Metis if pattern.n > crate::sparse::METIS_LIMIT => None,
            Ordering::Metis => Some(ordering.permutation(pattern).ok_or(FactorError::MetisFailed(pattern.n))?),
        };
        let ord = match &perm {
            None => SymmetricOrdering::Amd,
            Some((fwd, inv)) => SymmetricOrdering::Custom(faer::perm::PermRef::new_checked(fwd, inv, pattern.n)),
        };
        let symbolic = factorize_symbolic_cholesky(sym.as_ref(), Side::Lower, ord, CholeskySymbolicParams::default())
            .map_err(|e| FactorError::Faer(format!("{e:?}")))?;
        Ok(Analysis { symbolic, par })
    }

    /// Entries of the factor L (the memory the numeric factorisation needs, in f64 words).
    pub fn factor_nnz(&self) -> usize {
        self.symbolic.len_val()
    }

    /// Cholesky `K − σM = L Lᵀ`; fails unless positive definite.
    pub fn cholesky(&self, a: SparseColMatRef<'_, usize, f64>) -> Result<Cholesky<'_>, FactorError> {
        let mut values = try_zeroed(self.symbolic.len_val())?;
        let req = self.symbolic.factorize_numeric_llt_scratch::<f64>(self.par, Default::default());
        let mut mem = MemBuffer::try_new(req).map_err(|_| FactorError::Faer("out of memory for the Cholesky workspace".into()))?;
        self.symbolic
            .factorize_numeric_llt(&mut values, a, Side::Lower, Default::default(), self.par, MemStack::new(&mut mem), Default::default())
            .map_err(|_| FactorError::NotPositiveDefinite)?;
        Ok(Cholesky { analysis: self, values })
    }

    /// Number of negative pivots of an LDLᵀ of `a` = number of eigenvalues of the pencil
    /// below the shift (Sylvester's law of inertia; the Sturm sequence property).
    pub fn negative_pivots(&self, a: SparseColMatRef<'_, usize, f64>, sigma: f64) -> Result<usize, FactorError> {
        self.negative_pivots_with(a, sigma, self.par)
    }

    /// As [`Analysis::negative_pivots`] with the parallelism given (sequential when it runs
    /// beside the Lanczos).
    pub fn negative_pivots_with(&self, a: SparseColMatRef<'_, usize, f64>, sigma: f64, par: Par) -> Result<usize, FactorError> {
        let mut values = try_zeroed(self.symbolic.len_val())?;
        let req = self.symbolic.factorize_numeric_ldlt_scratch::<f64>(par, Default::default());
        let mut mem = MemBuffer::try_new(req).map_err(|_| FactorError::Faer("out of memory for the LDLT workspace".into()))?;
        self.symbolic
            .factorize_numeric_ldlt(
                &mut values,
                a,
                Side::Lower,
                LdltRegularization::default(),
                par,
                MemStack::new(&mut mem),
                Default::default(),
            )
            .map_err(|_| FactorError::SingularShift(sigma))?;
        let mut negative = 0;
        match self.symbolic.raw() {
            SymbolicCholeskyRaw::Simplicial(s) => {
                // each column of the simplicial factor starts with its diagonal entry D_jj
                let l = simplicial::SimplicialLdltRef::new(s, &values);
                let f = l.symbolic().factor();
                for j in 0..s.nrows() {
                    let p = f.col_ptr()[j];
                    debug_assert_eq!(f.row_idx()[p], j);
                    if l.values()[p] < 0.0 {
                        negative += 1;
                    }
                }
            }
            SymbolicCholeskyRaw::Supernodal(s) => {
                // D sits on the diagonal of each supernode's dense diagonal block
                let l = supernodal::SupernodalLdltRef::new(s, &values);
                for sn in 0..s.n_supernodes() {
                    let v = l.supernode(sn).val();
                    negative += (0..v.ncols()).filter(|&j| v[(j, j)] < 0.0).count();
                }
            }
        }
        Ok(negative)
    }
}

fn try_zeroed(n: usize) -> Result<Vec<f64>, FactorError> {
    let mut v = Vec::new();
    v.try_reserve_exact(n).map_err(|_| FactorError::Faer(format!("cannot allocate {n} factor entries ({} GB)", n as f64 * 8e-9)))?;
    v.resize(n, 0.0);
    Ok(v)
}

/// A numeric Cholesky factor tied to its analysis.
pub struct Cholesky<'a> {
    analysis: &'a Analysis,
    values: Vec<f64>,
}

impl Cholesky<'_> {
    /// Solves `A X = B` in place for all columns of `rhs` at once (the supernodal solve works
    /// on blocks of right-hand sides, far faster than one column at a time). Sequential: see
    /// [`Cholesky::solve_in_place_with`].
    pub fn solve_in_place(&self, rhs: MatMut<'_, f64>) {
        self.solve_in_place_with(rhs, Par::Seq)
    }

    /// As [`Cholesky::solve_in_place`], with the parallelism of the dense kernels given.
    /// (Measured on the 200k tube: `Par::Seq` is 3–25 % faster than faer's rayon kernels for
    /// 1–24 right-hand sides, whose supernode products are too small to split; splitting the
    /// columns over two threads was 50 % slower — the solve is bound by reading L.)
    pub fn solve_in_place_with(&self, rhs: MatMut<'_, f64>, par: Par) {
        let sym = &self.analysis.symbolic;
        let mut mem = MemBuffer::new(sym.solve_in_place_scratch::<f64>(rhs.ncols(), par));
        LltRef::new(sym, &self.values).solve_in_place_with_conj(Conj::No, rhs, par, MemStack::new(&mut mem));
    }
}
