//! The Sturm sequence check: how many eigenvalues of `K φ = ω² M φ` lie below a shift σ,
//! counted as the negative pivots of an LDLᵀ of `K − σM` (Sylvester's law of inertia).
//!
//! A solid bone's marrow moves as rigid slabs, each adding `Gᵀ G` (rank 6) to M over every node
//! around the slab, so `K − σM` couples those nodes all to all and its factor fills more than
//! K's (tibia at 200k DOF: 175M against 128M entries). With `M = M₀ + Σ GᵀG` given apart, the
//! count is taken on the bordered matrix
//!
//! ```text
//! H(σ) = [ K − σM₀    √(σs) Gᵀ ]
//!        [ √(σs) G    s I      ]      (s > 0, σ > 0)
//! ```
//!
//! whose Schur complement on the border is `K − σM₀ − σ GᵀG = K − σM`. By Haynsworth's inertia
//! additivity, In(H) = In(s I) + In(K − σM), so H and K − σM have the same negative pivots,
//! and H has K's pattern plus one short border row per rank of each slab.

use faer::sparse::{SparseColMat, SymbolicSparseColMat};
use faer::Par;
use nalgebra::DMatrix;

use crate::sparse::Ordering;
use crate::sparse::{Analysis, FactorError, PencilPattern};

/// A low-rank part `Gᵀ G` of the mass on a few unknowns (`g`: rank × `dofs.len()`).
#[derive(Clone, Debug, PartialEq)]
pub struct LowRankMass {
    pub dofs: Vec<usize>,
    pub g: DMatrix<f64>,
}

impl LowRankMass {
    /// Checks the term against an n-unknown problem: G is rank × dofs, finite, the unknowns in
    /// range. `first_row`: where its border rows start (for the error).
    pub fn validate(&self, n: usize, first_row: usize) -> Result<(), FactorError> {
        if self.g.ncols() != self.dofs.len() || self.dofs.iter().any(|&d| d >= n) || self.g.iter().any(|v| !v.is_finite()) {
            return Err(FactorError::BadMassTerm(first_row));
        }
        Ok(())
    }

    /// The same term on a subset of the unknowns: `new_index[i]` is unknown i's index in the
    /// subset, `usize::MAX` if dropped (the held interface of a Craig–Bampton reduction).
    /// Restriction is exact: `M_II = M₀_II + Σ G_Iᵀ G_I`.
    pub fn restricted(&self, new_index: &[usize]) -> Option<LowRankMass> {
        let keep: Vec<usize> = (0..self.dofs.len()).filter(|&a| new_index[self.dofs[a]] != usize::MAX).collect();
        if keep.is_empty() {
            return None;
        }
        Some(LowRankMass {
            dofs: keep.iter().map(|&a| new_index[self.dofs[a]]).collect(),
            g: DMatrix::from_fn(self.g.nrows(), keep.len(), |r, c| self.g[(r, keep[c])]),
        })
    }
}

/// `H(σ)` above on a fixed pattern: `k` holds K (and G on the border), `m` holds M₀.
pub struct BorderedPencil {
    n: usize,
    pattern: PencilPattern,
    kind: Vec<Entry>,
    scale: f64,
}

#[derive(Clone, Copy, PartialEq)]
enum Entry {
    Pencil,
    Border,
    Diagonal,
}

impl BorderedPencil {
    /// Splits the terms off the pencil's M. Entries of `M − Σ GᵀG` outside K's pattern that
    /// cancel to rounding (≤ 1e-12 max |M|) are dropped; any others stay, so the count is
    /// exact for any terms (only the sparsity depends on their being M's off-pattern part).
    pub fn new(pencil: &PencilPattern, terms: &[LowRankMass]) -> Result<BorderedPencil, FactorError> {
        let n = pencil.n;
        let mut m0 = pencil.m.clone();
        let find = |row: usize, col: usize| -> Option<usize> {
            let r = &pencil.row_idx[pencil.col_ptr[col]..pencil.col_ptr[col + 1]];
            r.binary_search(&row).ok().map(|p| pencil.col_ptr[col] + p)
        };
        let mut border: Vec<Vec<(usize, f64)>> = vec![Vec::new(); n];
        let mut rank = 0;
        for t in terms {
            t.validate(n, rank)?;
            let gtg = t.g.transpose() * &t.g;
            for (b, &db) in t.dofs.iter().enumerate() {
                for (a, &da) in t.dofs.iter().enumerate() {
                    let p = find(da, db).ok_or(FactorError::BadMassTerm(rank))?;
                    m0[p] -= gtg[(a, b)];
                }
                for r in 0..t.g.nrows() {
                    border[db].push((n + rank + r, t.g[(r, b)]));
                }
            }
            rank += t.g.nrows();
        }
        let max_m = pencil.m.iter().fold(0.0f64, |a, v| a.max(v.abs()));
        let diag_k: Vec<f64> = (0..n).filter_map(|j| find(j, j).map(|p| pencil.k[p])).collect();
        let scale = diag_k.iter().sum::<f64>() / diag_k.len().max(1) as f64;
        let mut aux: Vec<Vec<(usize, f64)>> = vec![Vec::new(); rank];
        let (mut col_ptr, mut row_idx, mut k, mut m, mut kind) = (vec![0], Vec::new(), Vec::new(), Vec::new(), Vec::new());
        #[allow(clippy::needless_range_loop, reason = "compressed columns: j and p index parallel arrays")]
        for j in 0..n {
            for p in pencil.col_ptr[j]..pencil.col_ptr[j + 1] {
                if pencil.k[p] != 0.0 || m0[p].abs() > 1e-12 * max_m {
                    row_idx.push(pencil.row_idx[p]);
                    k.push(pencil.k[p]);
                    m.push(m0[p]);
                    kind.push(Entry::Pencil);
                }
            }
            // border rows after every pencil row (they are numbered from n), in rank order
            border[j].sort_by_key(|e| e.0);
            for &(i, g) in &border[j] {
                row_idx.push(i);
                k.push(g);
                m.push(0.0);
                kind.push(Entry::Border);
                aux[i - n].push((j, g));
            }
            col_ptr.push(row_idx.len());
        }
        for (q, col) in aux.iter().enumerate() {
            for &(j, g) in col {
                row_idx.push(j);
                k.push(g);
                m.push(0.0);
                kind.push(Entry::Border);
            }
            row_idx.push(n + q);
            k.push(0.0);
            m.push(0.0);
            kind.push(Entry::Diagonal);
            col_ptr.push(row_idx.len());
        }
        let pattern = PencilPattern { n: n + rank, col_ptr, row_idx, k, m };
        Ok(BorderedPencil { n, pattern, kind, scale })
    }

    pub fn pattern(&self) -> &PencilPattern {
        &self.pattern
    }

    /// `H(σ)`, σ > 0.
    pub fn matrix(&self, sigma: f64) -> SparseColMat<usize, f64> {
        let b = (sigma * self.scale).sqrt();
        let p = &self.pattern;
        let vals = (0..p.nnz())
            .map(|e| match self.kind[e] {
                Entry::Pencil => p.k[e] - sigma * p.m[e],
                Entry::Border => b * p.k[e],
                Entry::Diagonal => self.scale,
            })
            .collect();
        SparseColMat::new(SymbolicSparseColMat::new_checked(p.n, p.n, p.col_ptr.clone(), None, p.row_idx.clone()), vals)
    }

    /// The ordering of H from one of the pencil: border rows at the centroid of their
    /// unknowns (geometric), last (custom), or as METIS / AMD choose.
    fn ordering(&self, o: &Ordering) -> Ordering {
        let rank = self.pattern.n - self.n;
        match o {
            Ordering::Amd => Ordering::Amd,
            Ordering::Metis => Ordering::Metis,
            Ordering::Custom(order) => Ordering::Custom(order.iter().copied().chain(self.n..self.n + rank).collect()),
            Ordering::Coordinates(c) => {
                let mut c = c.clone();
                let p = &self.pattern;
                for q in 0..rank {
                    let rows = &p.row_idx[p.col_ptr[self.n + q]..p.col_ptr[self.n + q + 1] - 1];
                    let mut x = [0.0; 3];
                    for &i in rows {
                        for d in 0..3 {
                            x[d] += c.get(i).map_or(0.0, |v| v[d]) / rows.len().max(1) as f64;
                        }
                    }
                    c.push(x);
                }
                Ordering::Coordinates(c)
            }
        }
    }
}

/// Counts eigenvalues below a shift, on the pencil's own pattern or on the bordered one.
pub enum Sturm {
    Pencil(Analysis),
    Bordered(BorderedPencil, Analysis),
}

impl Sturm {
    /// The symbolic analysis for the counts: bordered when mass terms are given.
    pub fn new(pencil: &PencilPattern, terms: &[LowRankMass], ordering: &Ordering, par: Par) -> Result<Sturm, FactorError> {
        if terms.is_empty() {
            return Ok(Sturm::Pencil(Analysis::new(pencil, ordering, par)?));
        }
        let b = BorderedPencil::new(pencil, terms)?;
        let a = Analysis::new(b.pattern(), &b.ordering(ordering), par)?;
        Ok(Sturm::Bordered(b, a))
    }

    /// Eigenvalues of the pencil below σ.
    pub fn count(&self, pencil: &PencilPattern, sigma: f64, par: Par) -> Result<usize, FactorError> {
        match self {
            Sturm::Pencil(a) => a.negative_pivots_with(pencil.shifted(sigma).as_ref(), sigma, par),
            // K positive definite, M semi-definite: K − σM has no negative pivot for σ ≤ 0
            Sturm::Bordered(_, _) if sigma <= 0.0 => Ok(0),
            Sturm::Bordered(b, a) => a.negative_pivots_with(b.matrix(sigma).as_ref(), sigma, par),
        }
    }

    /// Entries of the LDLᵀ factor.
    pub fn factor_nnz(&self) -> usize {
        match self {
            Sturm::Pencil(a) | Sturm::Bordered(_, a) => a.factor_nnz(),
        }
    }

    /// The pencil's analysis, if the counts use it (it then also serves the Cholesky of K
    /// when K's own pattern is not sparser).
    pub fn pencil_analysis(&self) -> Option<&Analysis> {
        match self {
            Sturm::Pencil(a) => Some(a),
            Sturm::Bordered(..) => None,
        }
    }
}
