//! The lowest eigenpairs of a symmetric pencil `K φ = λ M φ` (K positive semi-definite, M
//! positive definite): every pair with `λ ≤ λ_max`, without the full dense decomposition.
//!
//! The unknowns are renumbered to a narrow band (reverse Cuthill–McKee, [`BandOrdering`]), so
//! an `L D Lᵀ` costs `n b²` instead of `n³`. How many eigenvalues lie below `λ_max` is known
//! before any iteration: by Sylvester's law of inertia it is the number of negative pivots of
//! `K − λ_max M` (the Sturm count; Bathe, *Finite Element Procedures*, 2nd ed., §11.4.3).
//! Those `p` pairs are then found by shift-invert block Lanczos with full
//! reorthogonalisation in the M inner product (Ericsson & Ruhe 1980; Grimes, Lewis & Simon
//! 1994): the operator `(K − σM)⁻¹ M`, with `σ < 0` so that `K − σM` is positive definite
//! even for a free body, maps the wanted λ to its largest, best separated eigenvalues
//! `θ = 1/(λ − σ)`. A block of 12, at least the multiplicity of a free assembly's zero
//! eigenvalue (six rigid motions per free beam, two beams), keeps exactly repeated
//! eigenvalues from hiding each other. The Rayleigh–Ritz matrix is formed explicitly
//! as `Vᵀ M Op V`, so a deflated or replaced basis vector cannot corrupt it.
//!
//! A result is returned only when all `p` Ritz pairs have converged, all lie below `λ_max`
//! (so, with the Sturm count, they are exactly the eigenvalues below it) and the vectors are
//! M-orthonormal; otherwise an error, on which callers use the dense solver.

use nalgebra::{DMatrix, SymmetricEigen};

use super::band_ordering::BandOrdering;
use super::{SymBand, ZeroPivot};

/// Lanczos block size (see the module comment).
const BLOCK: usize = 12;
/// Converged: `‖Op y − θ y‖_M ≤ TOLERANCE · θ` (an eigenvector error of `TOLERANCE / gap`).
const TOLERANCE: f64 = 1e-12;
/// Ritz values closer than this (relative) form a cluster, e.g. a free body's rigid motions.
const CLUSTER: f64 = 1e-8;
/// Converged in a cluster: `‖Op y − θ y‖_M ≤ CLUSTER_TOLERANCE · θ`. A vector inside a
/// cluster is not determined by the pencil (any basis of the cluster's space will do), and
/// its residual stalls at the solve's round-off `ε · cond(K − σM)` (~1e-10 on the beam): the
/// solve's error mixes the cluster's vectors. The eigenvalue error is still of order
/// `residual²`.
const CLUSTER_TOLERANCE: f64 = 1e-9;
/// Steps of the Lanczos estimate of the largest eigenvalue.
const LARGEST_STEPS: usize = 40;

/// Why the partial solve gave no result (the dense solver always can).
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
pub enum PartialEigenError {
    #[error("matrices have mismatched sizes {0}x{1} and {2}x{3}")]
    Shape(usize, usize, usize, usize),
    #[error("mass matrix is not positive definite (a DOF carries no inertia)")]
    MassNotPositiveDefinite,
    #[error("the eigenvalue bound must be positive and finite, found {0}")]
    Bound(f64),
    #[error(transparent)]
    Pivot(#[from] ZeroPivot),
    #[error("K − σM is not positive definite at σ = {0:e}: K has a negative eigenvalue")]
    Indefinite(f64),
    #[error("{0} of {1} eigenvalues lie below the bound: the dense solver is cheaper")]
    TooMany(usize, usize),
    #[error("Lanczos did not converge: {converged} of {wanted} pairs in a {dim}-vector basis")]
    NotConverged { converged: usize, wanted: usize, dim: usize },
    #[error("Sturm check failed: {below} eigenvalues lie below {bound:e}, the solver's {found}-th is {value:e}")]
    SturmMismatch { bound: f64, below: usize, found: usize, value: f64 },
    #[error("vectors are not M-orthonormal: max |ΦᵀMΦ − I| = {0:e}")]
    NotOrthonormal(f64),
}

/// What the solve cost and how it was checked.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct PartialReport {
    pub n: usize,
    pub half_bandwidth: usize,
    /// Eigenvalues below the bound by the inertia of `K − λ_max M`.
    pub sturm_count: usize,
    /// Basis vectors the Lanczos used.
    pub krylov_dim: usize,
    /// Largest `‖Op y − θ y‖_M / θ` of the returned pairs.
    pub max_relative_residual: f64,
}

/// Every eigenpair with `λ ≤ λ_max`, ascending, vectors (columns) M-orthonormal.
pub struct LowestModes {
    pub values: Vec<f64>,
    pub vectors: DMatrix<f64>,
    /// A Lanczos estimate (from below) of the pencil's largest eigenvalue, for tests of
    /// "small against the spectrum" that the dense solver answers with its last eigenvalue.
    pub largest: f64,
    pub report: PartialReport,
}

/// Every eigenpair of `K φ = λ M φ` with `λ ≤ lambda_max` (see the module comment).
pub fn lowest_modes_below(k: &DMatrix<f64>, m: &DMatrix<f64>, lambda_max: f64) -> Result<LowestModes, PartialEigenError> {
    let n = k.nrows();
    if k.ncols() != n || m.nrows() != n || m.ncols() != n {
        return Err(PartialEigenError::Shape(k.nrows(), k.ncols(), m.nrows(), m.ncols()));
    }
    if !(lambda_max > 0.0 && lambda_max.is_finite()) {
        return Err(PartialEigenError::Bound(lambda_max));
    }
    if (0..n).any(|i| !(m[(i, i)] > 0.0)) {
        return Err(PartialEigenError::MassNotPositiveDefinite);
    }
    let ordering = BandOrdering::reverse_cuthill_mckee(k, m);
    // Jacobi scaling D = diag(M)^-1/2, as in the dense solver: translations and rotations
    // differ in scale by orders of magnitude, and M-inner products of unscaled vectors lose
    // the orthogonality the Rayleigh–Ritz step relies on. Pairs of (DKD, DMD) are (λ, D⁻¹φ).
    let d: Vec<f64> = ordering.order.iter().map(|&i| 1.0 / m[(i, i)].sqrt()).collect();
    let (mut kb, mut mb) = (ordering.band(k), ordering.band(m));
    for band in [&mut kb, &mut mb] {
        let w = band.b + 1;
        for i in 0..n {
            for j in i.saturating_sub(band.b)..=i {
                band.data[i * w + i - j] *= d[i] * d[j];
            }
        }
    }
    let mut report = PartialReport { n, half_bandwidth: ordering.half_bandwidth, ..Default::default() };
    // Uncoupled parts (a fibula without its ligament) are separate problems: each has its
    // own rigid motions, and one too small for the Lanczos to pay is solved densely.
    let mut pairs: Vec<(f64, Vec<f64>)> = Vec::new();
    let mut largest = f64::NEG_INFINITY;
    for range in &ordering.components {
        let keep: Vec<usize> = range.clone().collect();
        let (kc, mc) = (kb.select(&keep), mb.select(&keep));
        // the Sturm count of the part: how many pairs its solver must return
        let below = combine(&kc, &mc, lambda_max).ldlt()?.negative_pivots();
        report.sturm_count += below;
        let part = if below == 0 {
            Part { pairs: Vec::new(), largest: largest_eigenvalue_of(&kc, &mc)? }
        } else if keep.len() <= DENSE_LIMIT {
            dense_part(&kc, &mc, lambda_max)?
        } else {
            lanczos_part(&kc, &mc, lambda_max, below, &mut report)?
        };
        if part.pairs.len() != below {
            let value = part.pairs.last().map_or(f64::NAN, |x| x.0);
            return Err(PartialEigenError::SturmMismatch { bound: lambda_max, below, found: part.pairs.len(), value });
        }
        largest = largest.max(part.largest);
        for (value, y) in part.pairs {
            let mut full = vec![0.0; n];
            full[range.clone()].copy_from_slice(&y);
            pairs.push((value, full));
        }
    }
    pairs.sort_by(|a, b| a.0.total_cmp(&b.0));
    let p = pairs.len();
    let values = pairs.iter().map(|x| x.0).collect();
    let vectors = DMatrix::from_fn(n, p, |r, c| pairs[c].1[ordering.position[r]] * d[ordering.position[r]]);
    Ok(LowestModes { values, vectors, largest, report })
}

/// Components of at most this many unknowns are solved densely.
const DENSE_LIMIT: usize = 120;

/// The pairs of one uncoupled part below the bound (vectors in its band numbering), and its
/// largest eigenvalue (estimated, for the Lanczos).
struct Part {
    pairs: Vec<(f64, Vec<f64>)>,
    largest: f64,
}

fn dense_part(k: &SymBand<f64>, m: &SymBand<f64>, lambda_max: f64) -> Result<Part, PartialEigenError> {
    let e = super::generalized_symmetric(&k.to_dense(), &m.to_dense()).map_err(|_| PartialEigenError::MassNotPositiveDefinite)?;
    let pairs = e
        .values
        .iter()
        .enumerate()
        .take_while(|(_, &l)| l <= lambda_max)
        .map(|(i, &l)| (l, e.vectors.column(i).iter().copied().collect()))
        .collect();
    Ok(Part { pairs, largest: e.values.last().copied().unwrap_or(f64::NEG_INFINITY) })
}

/// The part's largest eigenvalue, estimated from below (see [`largest_eigenvalue`]).
fn largest_eigenvalue_of(kb: &SymBand<f64>, mb: &SymBand<f64>) -> Result<f64, PartialEigenError> {
    let m_factor = mb.ldlt().map_err(|_| PartialEigenError::MassNotPositiveDefinite)?;
    if m_factor.negative_pivots() > 0 {
        return Err(PartialEigenError::MassNotPositiveDefinite);
    }
    Ok(largest_eigenvalue(kb, mb, |x| m_factor.solve_in_place(x)))
}

/// The shift-invert block Lanczos of the module comment on one part with `p` eigenvalues
/// below the bound.
fn lanczos_part(
    kb: &SymBand<f64>,
    mb: &SymBand<f64>,
    lambda_max: f64,
    p: usize,
    report: &mut PartialReport,
) -> Result<Part, PartialEigenError> {
    let n = kb.n;
    let largest = largest_eigenvalue_of(kb, mb)?;
    if 2 * p > n {
        return Err(PartialEigenError::TooMany(p, n));
    }
    // σ well below the spectrum's low end, near enough that the wanted θ stay well separated
    let sigma = -1e-2 * lambda_max;
    let a = combine(kb, mb, sigma).ldlt()?;
    if a.negative_pivots() > 0 {
        return Err(PartialEigenError::Indefinite(sigma));
    }
    let mut basis = MBasis::new(mb, 0x5eed_b10c);
    let max_dim = n.min(4 * p + 5 * BLOCK);
    for _ in 0..BLOCK.min(n) {
        basis.push_random();
    }
    let (theta, y, residuals) = loop {
        let fresh = basis.extend(|_, mv, z| {
            z.copy_from_slice(mv);
            a.solve_in_place(z);
        });
        // Rayleigh–Ritz once the basis could hold the wanted pairs and a block more
        if basis.applied() >= p + BLOCK || basis.applied() == n {
            let (theta, s) = basis.ritz();
            let (y, residuals) = basis.ritz_vectors(&theta, &s, p);
            let converged = (0..p).take_while(|&i| converged(&theta, &residuals, i)).count();
            if converged == p {
                break (theta, y, residuals);
            }
            if basis.len() >= max_dim {
                return Err(PartialEigenError::NotConverged { converged, wanted: p, dim: basis.len() });
            }
        }
        let before = basis.len();
        for z in fresh {
            if basis.len() >= max_dim {
                break;
            }
            if !basis.push(z) {
                basis.push_random();
            }
        }
        if basis.len() == before {
            // the space is exhausted without convergence (round-off in the operator)
            return Err(PartialEigenError::NotConverged { converged: 0, wanted: p, dim: before });
        }
    };
    report.krylov_dim += basis.len();
    report.max_relative_residual = residuals.iter().fold(report.max_relative_residual, |a: f64, &r| a.max(r));
    let values: Vec<f64> = theta[..p].iter().map(|t| sigma + 1.0 / t).collect();
    if values[p - 1] > lambda_max {
        // a pair below the bound was missed (the Sturm count says p lie below it)
        return Err(PartialEigenError::SturmMismatch { bound: lambda_max, below: p, found: p, value: values[p - 1] });
    }
    let mut worst = 0.0f64;
    let mut mphi = vec![0.0; n];
    for i in 0..p {
        mb.mul_vec_into(&y[i], &mut mphi);
        for (j, yj) in y.iter().enumerate().take(i + 1) {
            worst = worst.max((dot(yj, &mphi) - if i == j { 1.0 } else { 0.0 }).abs());
        }
    }
    if !(worst <= 1e-10) {
        return Err(PartialEigenError::NotOrthonormal(worst));
    }
    Ok(Part { pairs: values.into_iter().zip(y).collect(), largest })
}

/// Whether Ritz pair `i` has converged (see [`TOLERANCE`] and [`CLUSTER_TOLERANCE`]).
fn converged(theta: &[f64], residuals: &[f64], i: usize) -> bool {
    let clustered =
        [i.wrapping_sub(1), i + 1].iter().filter_map(|&j| theta.get(j)).any(|t| (t - theta[i]).abs() <= CLUSTER * theta[i].abs());
    residuals[i] <= if clustered { CLUSTER_TOLERANCE } else { TOLERANCE }
}

/// `K − s M` on the common band.
fn combine(k: &SymBand<f64>, m: &SymBand<f64>, s: f64) -> SymBand<f64> {
    SymBand { n: k.n, b: k.b, data: k.data.iter().zip(&m.data).map(|(a, b)| a - s * b).collect() }
}

/// Largest eigenvalue of the pencil, from below, by Lanczos on `M⁻¹ K` in the M inner
/// product (the extreme eigenvalue converges first; stops once it settles to 1e-13).
fn largest_eigenvalue(k: &SymBand<f64>, m: &SymBand<f64>, m_solve: impl Fn(&mut [f64])) -> f64 {
    let mut basis = MBasis::new(m, 0x001a_7e57);
    basis.push_random();
    let mut last = f64::NEG_INFINITY;
    for step in 1..=LARGEST_STEPS.min(k.n) {
        let fresh = basis.extend(|v, _, z| {
            k.mul_vec_into(v, z);
            m_solve(z);
        });
        let exhausted = !fresh.into_iter().next().is_some_and(|z| basis.push(z));
        // Rayleigh–Ritz every few steps (the projected eigenproblem costs more than a step)
        if step % 5 == 0 || exhausted || step == LARGEST_STEPS {
            let top = basis.ritz().0[0];
            if exhausted || (top - last).abs() <= 1e-13 * top.abs() {
                return top;
            }
            last = top;
        }
    }
    last
}

/// An M-orthonormal basis `V` (with `M V` and, for the vectors the operator has been applied
/// to, `Z = Op V`), for Rayleigh–Ritz on `Vᵀ M Z`.
struct MBasis<'a> {
    m: &'a SymBand<f64>,
    v: Vec<Vec<f64>>,
    mv: Vec<Vec<f64>>,
    z: Vec<Vec<f64>>,
    /// Lower triangle of `Vᵀ M Z` over the applied vectors, row by row (kept as it grows).
    t: Vec<Vec<f64>>,
    seed: u64,
}

impl<'a> MBasis<'a> {
    fn new(m: &'a SymBand<f64>, seed: u64) -> MBasis<'a> {
        MBasis { m, v: Vec::new(), mv: Vec::new(), z: Vec::new(), t: Vec::new(), seed }
    }

    fn len(&self) -> usize {
        self.v.len()
    }

    /// Vectors the operator has been applied to (the leading ones).
    fn applied(&self) -> usize {
        self.z.len()
    }

    /// Applies `op(v, Mv, z)` to every vector not yet applied; returns copies of the new
    /// `Op v` (the next block's candidates).
    fn extend(&mut self, op: impl Fn(&[f64], &[f64], &mut [f64])) -> Vec<Vec<f64>> {
        let n = self.m.n;
        let mut fresh = Vec::new();
        for j in self.z.len()..self.v.len() {
            let mut z = vec![0.0; n];
            op(&self.v[j], &self.mv[j], &mut z);
            fresh.push(z.clone());
            self.z.push(z);
        }
        fresh
    }

    /// M-orthogonalises `w` against the basis (classical Gram–Schmidt, twice: "twice is
    /// enough", Giraud et al. 2005) and appends it normalised; false if it (nearly) lay in
    /// the span already.
    fn push(&mut self, mut w: Vec<f64>) -> bool {
        if self.v.len() >= self.m.n {
            return false;
        }
        let n = self.m.n;
        let mut mw = vec![0.0; n];
        self.m.mul_vec_into(&w, &mut mw);
        let before = dot(&w, &mw).sqrt();
        if !(before > 0.0 && before.is_finite()) {
            return false;
        }
        for _ in 0..2 {
            let h: Vec<f64> = self.mv.iter().map(|mvj| dot(mvj, &w)).collect();
            for (vj, hj) in self.v.iter().zip(&h) {
                for (a, b) in w.iter_mut().zip(vj) {
                    *a -= hj * b;
                }
            }
        }
        self.m.mul_vec_into(&w, &mut mw);
        let norm = dot(&w, &mw).sqrt();
        if !(norm > 1e-8 * before) {
            return false;
        }
        w.iter_mut().for_each(|a| *a /= norm);
        mw.iter_mut().for_each(|a| *a /= norm);
        self.v.push(w);
        self.mv.push(mw);
        true
    }

    /// Appends a pseudo-random direction (reproducible: a fixed xorshift sequence).
    fn push_random(&mut self) -> bool {
        for _ in 0..3 {
            let w: Vec<f64> = (0..self.m.n)
                .map(|_| {
                    self.seed ^= self.seed << 13;
                    self.seed ^= self.seed >> 7;
                    self.seed ^= self.seed << 17;
                    (self.seed >> 11) as f64 / (1u64 << 53) as f64 - 0.5
                })
                .collect();
            if self.push(w) {
                return true;
            }
        }
        false
    }

    /// Ritz values of `Vᵀ M Z` over the applied vectors, descending, and their coefficient
    /// vectors (columns, same order).
    fn ritz(&mut self) -> (Vec<f64>, DMatrix<f64>) {
        let d = self.z.len();
        for a in self.t.len()..d {
            let row = (0..=a).map(|b| 0.5 * (dot(&self.mv[a], &self.z[b]) + dot(&self.mv[b], &self.z[a]))).collect();
            self.t.push(row);
        }
        let t = DMatrix::from_fn(d, d, |a, b| if b <= a { self.t[a][b] } else { self.t[b][a] });
        let e = SymmetricEigen::new(t);
        let mut order: Vec<usize> = (0..d).collect();
        order.sort_by(|&a, &b| e.eigenvalues[b].total_cmp(&e.eigenvalues[a]));
        let theta = order.iter().map(|&i| e.eigenvalues[i]).collect();
        let s = DMatrix::from_fn(d, d, |r, c| e.eigenvectors[(r, order[c])]);
        (theta, s)
    }

    /// The first `p` Ritz vectors `y = V s` and their relative residuals `‖Z s − θ y‖_M / θ`.
    fn ritz_vectors(&self, theta: &[f64], s: &DMatrix<f64>, p: usize) -> (Vec<Vec<f64>>, Vec<f64>) {
        let n = self.m.n;
        let mut ys = Vec::with_capacity(p);
        let mut res = Vec::with_capacity(p);
        let mut mr = vec![0.0; n];
        for i in 0..p.min(theta.len()) {
            let mut y = vec![0.0; n];
            let mut r = vec![0.0; n];
            for (c, (vc, zc)) in self.v.iter().zip(&self.z).enumerate() {
                let sc = s[(c, i)];
                for ((yk, rk), (a, b)) in y.iter_mut().zip(r.iter_mut()).zip(vc.iter().zip(zc)) {
                    *yk += sc * a;
                    *rk += sc * b;
                }
            }
            for (rk, yk) in r.iter_mut().zip(&y) {
                *rk -= theta[i] * yk;
            }
            self.m.mul_vec_into(&r, &mut mr);
            res.push(dot(&r, &mr).max(0.0).sqrt() / theta[i].abs());
            ys.push(y);
        }
        (ys, res)
    }
}

fn dot(a: &[f64], b: &[f64]) -> f64 {
    a.iter().zip(b).map(|(x, y)| x * y).sum()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::linalg::generalized_symmetric;

    /// A free-free chain of `n` unit masses on springs of stiffness 1..: one zero eigenvalue
    /// (the rigid translation), a distinct spectrum above it.
    fn chain(n: usize) -> (DMatrix<f64>, DMatrix<f64>) {
        let mut k = DMatrix::zeros(n, n);
        for i in 0..n - 1 {
            let s = 1.0 + 0.1 * i as f64;
            k[(i, i)] += s;
            k[(i + 1, i + 1)] += s;
            k[(i, i + 1)] -= s;
            k[(i + 1, i)] -= s;
        }
        let m = DMatrix::from_fn(n, n, |i, j| if i == j { 1.0 + 0.01 * i as f64 } else { 0.0 });
        (k, m)
    }

    #[test]
    fn lowest_pairs_of_a_free_chain_equal_the_dense_solver() {
        let (k, m) = chain(60);
        let dense = generalized_symmetric(&k, &m).unwrap();
        let bound = 0.5 * (dense.values[9] + dense.values[10]);
        let part = lowest_modes_below(&k, &m, bound).unwrap();
        assert_eq!(part.report.sturm_count, 10);
        assert_eq!(part.values.len(), 10);
        for i in 0..10 {
            let scale = dense.values[59];
            assert!((part.values[i] - dense.values[i]).abs() <= 1e-12 * scale, "{i}");
            let c: f64 = (0..60).map(|r| part.vectors[(r, i)] * (&m * dense.vectors.column(i))[r]).sum();
            assert!((c.abs() - 1.0).abs() < 1e-9, "mode {i}: |φᵀMφ_dense| = {}", c.abs());
        }
        assert!((part.largest - dense.values[59]).abs() <= 1e-9 * dense.values[59]);
    }
}
