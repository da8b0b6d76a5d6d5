//! K and M of a pencil on one sparsity pattern (the union of theirs), so `K − σM` is a
//! value-wise sum and one symbolic analysis ([`crate::sparse::Analysis`]) serves every shift;
//! and the interior block of a matrix (`K_II` of a reduction) on its own pattern.

use faer::sparse::{SparseColMat, SparseColMatRef, SymbolicSparseColMat};
use faer::{Mat, MatRef};

use crate::sparse::symmetric_times;

/// Why two matrices do not form a pencil.
#[derive(Debug, thiserror::Error)]
pub enum PatternError {
    #[error("matrix `{0}` is {1}x{2}, expected square {3}x{3}")]
    Shape(&'static str, usize, usize, usize),
    #[error("matrix `{0}` has a non-finite entry at ({1}, {2})")]
    NotFinite(&'static str, usize, usize),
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
    pub fn new(k: SparseColMatRef<'_, usize, f64>, m: SparseColMatRef<'_, usize, f64>) -> Result<PencilPattern, PatternError> {
        let n = k.nrows();
        if k.ncols() != n {
            return Err(PatternError::Shape("K", k.nrows(), k.ncols(), n));
        }
        if m.nrows() != n || m.ncols() != n {
            return Err(PatternError::Shape("M", m.nrows(), m.ncols(), n));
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
                    return Err(PatternError::NotFinite(name, a.row_idx_of_col_raw(j)[p], j));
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

    pub(super) fn symbolic(&self) -> SymbolicSparseColMat<usize> {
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
