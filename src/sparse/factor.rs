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
use faer::sparse::{SparseColMat, SparseColMatRef, SymbolicSparseColMat};
use faer::{Conj, Mat, MatMut, MatRef, Par, Side};

use crate::sparse::Ordering;

/// Why a factorisation failed.
#[derive(Debug, thiserror::Error)]
pub enum FactorError {
    #[error("matrix `{0}` is {1}x{2}, expected square {3}x{3}")]
    Shape(&'static str, usize, usize, usize),
    #[error("matrix `{0}` has a non-finite entry at ({1}, {2})")]
    NotFinite(&'static str, usize, usize),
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

/// K and M on one sparsity pattern (the union of theirs), so `K − σM` is a value-wise sum
/// and one symbolic analysis serves every shift.
#[derive(Clone)]
pub struct PencilPattern {
    pub n: usize,
    pub col_ptr: Vec<usize>,
    pub row_idx: Vec<usize>,
    pub k: Vec<f64>,
    pub m: Vec<f64>,
}

impl PencilPattern {
    /// Merges the patterns of `k` and `m` (both n×n, both triangles stored, finite).
    pub fn new(k: SparseColMatRef<'_, usize, f64>, m: SparseColMatRef<'_, usize, f64>) -> Result<PencilPattern, FactorError> {
        let n = k.nrows();
        if k.ncols() != n {
            return Err(FactorError::Shape("K", k.nrows(), k.ncols(), n));
        }
        if m.nrows() != n || m.ncols() != n {
            return Err(FactorError::Shape("M", m.nrows(), m.ncols(), n));
        }
        // slot[i] = position of row i in the current column's output, usize::MAX if absent
        let mut slot = vec![usize::MAX; n];
        let mut col_ptr = Vec::with_capacity(n + 1);
        let cap = k.compute_nnz().max(m.compute_nnz());
        let (mut row_idx, mut kv, mut mv) = (Vec::with_capacity(cap), Vec::with_capacity(cap), Vec::with_capacity(cap));
        let mut entries: Vec<(usize, f64, f64)> = Vec::new();
        col_ptr.push(0);
        for j in 0..n {
            for (name, a) in [("K", k), ("M", m)] {
                if let Some(p) = a.val_of_col(j).iter().position(|v| !v.is_finite()) {
                    return Err(FactorError::NotFinite(name, a.row_idx_of_col_raw(j)[p], j));
                }
            }
            let (kr, mr) = (k.row_idx_of_col_raw(j), m.row_idx_of_col_raw(j));
            // fast path: K and M assembled on one pattern, rows sorted (the FE case)
            if kr == mr && kr.windows(2).all(|w| w[0] < w[1]) {
                row_idx.extend_from_slice(kr);
                kv.extend_from_slice(k.val_of_col(j));
                mv.extend_from_slice(m.val_of_col(j));
                col_ptr.push(row_idx.len());
                continue;
            }
            entries.clear();
            for (a, is_k) in [(k, true), (m, false)] {
                for (&i, &v) in a.row_idx_of_col_raw(j).iter().zip(a.val_of_col(j)) {
                    if slot[i] == usize::MAX {
                        slot[i] = entries.len();
                        entries.push((i, 0.0, 0.0));
                    }
                    let e = &mut entries[slot[i]];
                    if is_k {
                        e.1 += v;
                    } else {
                        e.2 += v;
                    }
                }
            }
            // sorted rows within each column: faer's symbolic analysis expects them
            entries.sort_unstable_by_key(|e| e.0);
            for &(i, a, b) in &entries {
                slot[i] = usize::MAX;
                row_idx.push(i);
                kv.push(a);
                mv.push(b);
            }
            col_ptr.push(row_idx.len());
        }
        Ok(PencilPattern { n, col_ptr, row_idx, k: kv, m: mv })
    }

    pub fn nnz(&self) -> usize {
        self.row_idx.len()
    }

    /// K alone on its own nonzero pattern, when that is at least 5 % sparser than the pencil's
    /// (the solid's M couples every node around a marrow slab, K does not): its Cholesky then
    /// fills less (tibia at 200k DOF: 203M instead of 243M entries). `m` is zero there.
    pub fn stiffness_part(&self) -> Option<PencilPattern> {
        let nnz_k = self.k.iter().filter(|&&v| v != 0.0).count();
        if nnz_k as f64 > 0.95 * self.nnz() as f64 {
            return None;
        }
        let mut col_ptr = Vec::with_capacity(self.n + 1);
        let (mut row_idx, mut k) = (Vec::with_capacity(nnz_k), Vec::with_capacity(nnz_k));
        col_ptr.push(0);
        for j in 0..self.n {
            for p in self.col_ptr[j]..self.col_ptr[j + 1] {
                if self.k[p] != 0.0 {
                    row_idx.push(self.row_idx[p]);
                    k.push(self.k[p]);
                }
            }
            col_ptr.push(row_idx.len());
        }
        Some(PencilPattern { n: self.n, col_ptr, row_idx, m: vec![0.0; nnz_k], k })
    }

    /// `M X` (the pencil's mass on a block).
    pub fn mass_times(&self, x: MatRef<'_, f64>) -> Mat<f64> {
        symmetric_times(&self.col_ptr, &self.row_idx, &self.m, x)
    }

    /// `K X`.
    pub fn stiffness_times(&self, x: MatRef<'_, f64>) -> Mat<f64> {
        symmetric_times(&self.col_ptr, &self.row_idx, &self.k, x)
    }

    fn symbolic(&self) -> SymbolicSparseColMat<usize> {
        SymbolicSparseColMat::new_checked(self.n, self.n, self.col_ptr.clone(), None, self.row_idx.clone())
    }

    /// `K − σ M` on the common pattern.
    pub fn shifted(&self, sigma: f64) -> SparseColMat<usize, f64> {
        let vals = self.k.iter().zip(&self.m).map(|(k, m)| k - sigma * m).collect();
        SparseColMat::new(self.symbolic(), vals)
    }

    pub fn stiffness(&self) -> SparseColMat<usize, f64> {
        SparseColMat::new(self.symbolic(), self.k.clone())
    }

    pub fn mass(&self) -> SparseColMat<usize, f64> {
        SparseColMat::new(self.symbolic(), self.m.clone())
    }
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

/// The rows and columns `keep` of `a` (in that order), renumbered 0..keep.len(); duplicate
/// entries are summed. Used for the interior block K_II of a reduction.
pub fn submatrix(a: &SparseColMat<usize, f64>, keep: &[usize]) -> SparseColMat<usize, f64> {
    let mut new_index = vec![usize::MAX; a.nrows()];
    for (r, &i) in keep.iter().enumerate() {
        new_index[i] = r;
    }
    let a = a.as_ref();
    let mut col_ptr = Vec::with_capacity(keep.len() + 1);
    col_ptr.push(0usize);
    let (mut row_idx, mut vals) = (Vec::new(), Vec::new());
    let mut entries: Vec<(usize, f64)> = Vec::new();
    for &j in keep {
        entries.clear();
        entries.extend(
            a.row_idx_of_col_raw(j)
                .iter()
                .zip(a.val_of_col(j))
                .filter_map(|(&i, &v)| (new_index[i] != usize::MAX).then_some((new_index[i], v))),
        );
        entries.sort_unstable_by_key(|e| e.0);
        let start = row_idx.len();
        for &(i, v) in &entries {
            if row_idx.len() > start && *row_idx.last().unwrap() == i {
                *vals.last_mut().unwrap() += v;
            } else {
                row_idx.push(i);
                vals.push(v);
            }
        }
        col_ptr.push(row_idx.len());
    }
    SparseColMat::new(SymbolicSparseColMat::new_checked(keep.len(), keep.len(), col_ptr, None, row_idx), vals)
}

/// `Aᵀ B` for tall, skinny A and B (n × a, n × b): row chunks in parallel, each a sequential
/// faer product, summed. (faer 0.24's parallel matmul of this shape was measured 40× slower
/// than its sequential one on 2 threads: 835 vs 22 ms for 84×200k times 200k×6.)
pub fn inner(a: MatRef<'_, f64>, b: MatRef<'_, f64>) -> Mat<f64> {
    use rayon::prelude::*;
    const CHUNK: usize = 16384;
    let n = a.nrows();
    assert_eq!(b.nrows(), n);
    let (p, q) = (a.ncols(), b.ncols());
    let starts: Vec<usize> = (0..n).step_by(CHUNK).collect();
    starts
        .par_iter()
        .map(|&s| {
            let e = (s + CHUNK).min(n);
            let mut c = Mat::zeros(p, q);
            faer::linalg::matmul::matmul(c.as_mut(), faer::Accum::Replace, a.get(s..e, ..).transpose(), b.get(s..e, ..), 1.0, Par::Seq);
            c
        })
        .reduce(|| Mat::zeros(p, q), |x, y| x + y)
}

/// `C = α A B (+ C)` for tall A (n × p) and small B (p × q): row chunks in parallel, each a
/// sequential faer product (its parallel product of this shape is slow, see [`inner`]).
pub fn tall_times(c: MatMut<'_, f64>, accum: faer::Accum, a: MatRef<'_, f64>, b: MatRef<'_, f64>, alpha: f64) {
    use rayon::prelude::*;
    const CHUNK: usize = 8192;
    assert_eq!(c.nrows(), a.nrows());
    c.par_row_chunks_mut(CHUNK).enumerate().for_each(|(i, ci)| {
        let s = i * CHUNK;
        let e = s + ci.nrows();
        faer::linalg::matmul::matmul(ci, accum, a.get(s..e, ..), b, alpha, Par::Seq);
    });
}

/// `A X` for a symmetric sparse A (both triangles stored) and a dense block X (n × b), in the
/// gather form `y_i = Σ_j A_ji x_j` over column i (= row i by symmetry), rows in parallel and
/// all b columns per entry at once. faer's general sparse × dense product walks the matrix
/// once per column of X (measured ~5× slower for b = 6 on an FE pattern).
pub fn symmetric_times(col_ptr: &[usize], row_idx: &[usize], val: &[f64], x: MatRef<'_, f64>) -> Mat<f64> {
    let b = x.ncols();
    // a fixed width lets the compiler keep the b sums in registers (measured 3× faster at b = 6)
    macro_rules! fixed {
        ($($w:literal)*) => {
            match b {
                $($w => return gather::<$w>(col_ptr, row_idx, val, x),)*
                _ => {}
            }
        };
    }
    fixed!(1 2 3 4 5 6 7 8 9 10 11 12 16 24);
    // wider blocks: in slices of 8 columns
    let mut y = Mat::zeros(x.nrows(), b);
    let mut c0 = 0;
    while c0 < b {
        let w = (b - c0).min(8);
        let part = symmetric_times(col_ptr, row_idx, val, x.get(.., c0..c0 + w));
        y.get_mut(.., c0..c0 + w).copy_from(&part);
        c0 += w;
    }
    y
}

fn gather<const B: usize>(col_ptr: &[usize], row_idx: &[usize], val: &[f64], x: MatRef<'_, f64>) -> Mat<f64> {
    use rayon::prelude::*;
    const ROWS: usize = 2048;
    let n = x.nrows();
    // X row-major, so the B entries of one row are contiguous
    let mut xt = vec![[0.0f64; B]; n];
    xt.par_chunks_mut(ROWS).enumerate().for_each(|(chunk, out)| {
        for (r, row) in out.iter_mut().enumerate() {
            for (c, v) in row.iter_mut().enumerate() {
                *v = x[(chunk * ROWS + r, c)];
            }
        }
    });
    let mut y = Mat::<f64>::zeros(n, B);
    y.as_mut().par_row_chunks_mut(ROWS).enumerate().for_each(|(chunk, mut out)| {
        let i0 = chunk * ROWS;
        for r in 0..out.nrows() {
            let i = i0 + r;
            let mut acc = [0.0f64; B];
            let (s, e) = (col_ptr[i], col_ptr[i + 1]);
            for (&j, &a) in row_idx[s..e].iter().zip(&val[s..e]) {
                let xj = &xt[j];
                for c in 0..B {
                    acc[c] += a * xj[c];
                }
            }
            for c in 0..B {
                out[(r, c)] = acc[c];
            }
        }
    });
    y
}
