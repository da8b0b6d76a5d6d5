//! A linear time-invariant system `ẋ = A x + B u` in its (real) modal form: `A = V Λ V⁻¹`,
//! computed once, so that stepping and frequency responses cost O(n) per input instead of
//! the dense path's O(n²) step and O(n³) exponential ([`crate::runtime::Lti`]).
//!
//! The modal coordinates `ξ` are real: one per real eigenvalue, and for each conjugate pair
//! `λ, λ̄` with eigenvector `v` the real and imaginary parts of its complex coordinate `q`,
//! so that `x = V ξ` with the columns `2 Re v, −2 Im v` (the pair contributes
//! `v q + v̄ q̄ = 2 Re(v q)`). Over a step with the input linear from `u0` to `u1` every mode
//! is integrated exactly (Moler & Van Loan 2003, "Nineteen dubious ways…", the φ-functions):
//!
//! ```text
//! q⁺ = e^{λh} q + h φ1(λh) b·u0 + h φ2(λh) b·(u1 − u0),
//! φ1(z) = (e^z − 1)/z,  φ2(z) = (e^z − 1 − z)/z²
//! ```
//!
//! so a new step size costs n scalar exponentials. The price is the transform's conditioning:
//! rounding in `ξ` reaches `x` amplified by up to κ(V). The eigenvectors are normalised in a
//! state metric that weighs displacement-like and velocity-like states alike (a velocity
//! scale chosen to minimise κ), and the form is refused when κ₁ exceeds
//! [`CONDITION_LIMIT`] or the decomposition does not reproduce `A`: callers then step densely.

use std::ops::Range;
use std::sync::OnceLock;

use nalgebra::{Complex, DMatrix, DVector};

use crate::runtime::Lti;

type C = Complex<f64>;

/// Largest accepted 1-norm condition number of the (scaled, column-normalised) eigenvector
/// matrix: rounding of ε ≈ 1.1e-16 in the modal coordinates then stays within κ₁ ε ≈ 1e-10
/// of the state, an order under the 1e-9 agreement with the dense stepper that is asked of it.
pub const CONDITION_LIMIT: f64 = 1e6;

/// Largest accepted residual `‖A V − V Λ‖₁ / (‖A‖₁ ‖V‖₁)` (a backward-stable eigensolver
/// gives a small multiple of n ε).
const RESIDUAL_LIMIT: f64 = 1e-10;

/// The modal form of `ẋ = A x + B u`.
#[derive(Clone, Debug)]
pub struct DiagonalLti {
    /// Real eigenvalues, one per leading coordinate of `ξ`.
    pub real: Vec<f64>,
    /// One eigenvalue of each conjugate pair; pair k owns coordinates
    /// `real.len() + 2k` (Re q) and `+ 1` (Im q).
    pub pairs: Vec<C>,
    /// `V` (n × n): `x = V ξ`.
    pub vectors: DMatrix<f64>,
    /// `V⁻¹ B` (n × inputs).
    pub input: DMatrix<f64>,
    /// κ₁ of the normalised eigenvector matrix in the scaled state metric.
    pub condition: f64,
    /// `V⁻¹`, formed when first needed (going from a physical state to modal coordinates).
    inverse: OnceLock<DMatrix<f64>>,
}

/// Why a system has no usable modal form.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum DiagonalError {
    #[error("the eigensolver failed: {0}")]
    Eigen(String),
    #[error("the eigenvector matrix is ill-conditioned (κ₁ = {0:.3e} > {CONDITION_LIMIT:e})")]
    IllConditioned(f64),
    #[error("the eigen-decomposition does not reproduce A (relative residual {0:.3e})")]
    Inaccurate(f64),
    #[error("modal form: {0}")]
    Shape(String),
}

/// Exact per-mode factors for one step size, `(e^{λh}, h φ1(λh), h φ2(λh))` per mode: with
/// `b = V⁻¹B`, `ξ⁺ = e^{Λh} ξ + h φ1(Λh) b u0 + h φ2(Λh) b (u1 − u0)` ([`DiagonalLti::step`]).
#[derive(Clone, Debug)]
pub struct DiagonalStep {
    pub h: f64,
    real: Vec<[f64; 3]>,
    pairs: Vec<[C; 3]>,
}

/// `(φ1(z), φ2(z))` accurate to rounding for every z with Re z ≤ 0 (and moderate Re z > 0):
/// the Taylor series near 0, where the closed forms cancel, the closed forms elsewhere with
/// `e^z − 1` formed without cancellation.
fn phi12(z: C) -> (C, C) {
    if z.norm() < 0.5 {
        // φ2 = Σ z^k/(k+2)! by Horner (0.5^16/18! < 1e-20), φ1 = 1 + z φ2
        let mut p2 = C::new(0.0, 0.0);
        for k in (0..16).rev() {
            p2 = p2 * z + INV_FACTORIAL[k + 2];
        }
        return (p2 * z + 1.0, p2);
    }
    let (a, b) = (z.re, z.im);
    // e^{a+ib} − 1 = expm1(a) cos b − 2 sin²(b/2) + i e^a sin b
    let s = (0.5 * b).sin();
    let em1 = C::new(a.exp_m1() * b.cos() - 2.0 * s * s, a.exp() * b.sin());
    let p1 = em1 / z;
    (p1, (p1 - 1.0) / z)
}

/// [`phi12`] for a real argument, in real arithmetic.
fn phi12_real(z: f64) -> (f64, f64) {
    if z.abs() < 0.5 {
        let mut p2 = 0.0;
        for k in (0..16).rev() {
            p2 = p2 * z + INV_FACTORIAL[k + 2];
        }
        return (p2 * z + 1.0, p2);
    }
    let p1 = z.exp_m1() / z;
    (p1, (p1 - 1.0) / z)
}

/// 1/k! for k = 0..=17.
const INV_FACTORIAL: [f64; 18] = {
    let mut t = [1.0; 18];
    let mut k = 1;
    while k < 18 {
        t[k] = t[k - 1] / k as f64;
        k += 1;
    }
    t
};

impl DiagonalLti {
    /// The modal form of `lti`. `velocity` are the states whose unit is a displacement's per
    /// second (their scale relative to the others is chosen to minimise κ); empty if none.
    pub fn new(lti: &Lti, velocity: Range<usize>) -> Result<DiagonalLti, DiagonalError> {
        let n = lti.a.nrows();
        if velocity.end > n {
            return Err(DiagonalError::Shape(format!("velocity states {velocity:?} outside {n} states")));
        }
        let (re, im, u) = real_eigen(&lti.a)?;
        // real form: a column per real eigenvalue, then (2 Re v, −2 Im v) per pair
        let mut real = Vec::new();
        let mut pairs = Vec::new();
        let mut real_cols = Vec::new();
        let mut pair_cols = Vec::new();
        let mut j = 0;
        while j < n {
            if im[j] == 0.0 {
                real.push(re[j]);
                real_cols.push(j);
                j += 1;
            } else {
                pairs.push(C::new(re[j], im[j]));
                pair_cols.push(j);
                j += 2;
            }
        }
        let nr = real.len();
        let mut v = DMatrix::zeros(n, n);
        for (k, &c) in real_cols.iter().enumerate() {
            v.set_column(k, &u.column(c));
        }
        for (k, &c) in pair_cols.iter().enumerate() {
            v.set_column(nr + 2 * k, &(u.column(c) * 2.0));
            v.set_column(nr + 2 * k + 1, &(u.column(c + 1) * -2.0));
        }
        let w = v.clone().try_inverse().ok_or(DiagonalError::IllConditioned(f64::INFINITY))?;
        let (_, d, condition) = best_scaling(&v, &w, nr, &velocity);
        if !(condition <= CONDITION_LIMIT) {
            return Err(DiagonalError::IllConditioned(condition));
        }
        // columns normalised in the scaled metric: V ← V D, V⁻¹ ← D⁻¹ V⁻¹
        for (k, &dk) in d.iter().enumerate() {
            v.column_mut(k).scale_mut(dk);
        }
        // (V D)⁻¹ = D⁻¹ V⁻¹: every form made here takes this path, so the same matrix always
        // gives the same inverse
        let inverse = OnceLock::new();
        let _ = inverse.set(DMatrix::from_fn(n, n, |i, j| w[(i, j)] / d[i]));
        let form = DiagonalLti {
            real,
            pairs,
            input: DMatrix::from_fn(n, lti.b.ncols(), |i, j| (w.row(i) * lti.b.column(j))[0] / d[i]),
            vectors: v,
            condition,
            inverse,
        };
        let res = form.residual(&lti.a);
        if !(res <= RESIDUAL_LIMIT) {
            return Err(DiagonalError::Inaccurate(res));
        }
        Ok(form)
    }

    /// A stored form (as [`DiagonalLti::new`] made it), its shapes checked.
    pub fn from_parts(
        real: Vec<f64>,
        pairs: Vec<C>,
        vectors: DMatrix<f64>,
        input: DMatrix<f64>,
        condition: f64,
    ) -> Result<DiagonalLti, DiagonalError> {
        let n = real.len() + 2 * pairs.len();
        if vectors.shape() != (n, n) || input.nrows() != n {
            return Err(DiagonalError::Shape(format!(
                "{} real and {} complex eigenvalues need {n} × {n} vectors and {n} input rows, found {:?} and {}",
                real.len(),
                pairs.len(),
                vectors.shape(),
                input.nrows()
            )));
        }
        Ok(DiagonalLti { real, pairs, vectors, input, condition, inverse: OnceLock::new() })
    }

    pub fn states(&self) -> usize {
        self.vectors.nrows()
    }

    /// `‖A V − V Λ‖₁ / (‖A‖₁ ‖V‖₁)` in the real form (Λ block diagonal).
    pub fn residual(&self, a: &DMatrix<f64>) -> f64 {
        let nr = self.real.len();
        let mut r = a * &self.vectors;
        for (k, &l) in self.real.iter().enumerate() {
            r.column_mut(k).axpy(-l, &self.vectors.column(k), 1.0);
        }
        // A (c_a, c_b) = (c_a, c_b) [[σ, −ω], [ω, σ]] for c_a = 2 Re v, c_b = −2 Im v
        for (k, l) in self.pairs.iter().enumerate() {
            let (ia, ib) = (nr + 2 * k, nr + 2 * k + 1);
            let (ca, cb) = (self.vectors.column(ia).into_owned(), self.vectors.column(ib).into_owned());
            r.column_mut(ia).axpy(-l.re, &ca, 1.0);
            r.column_mut(ia).axpy(-l.im, &cb, 1.0);
            r.column_mut(ib).axpy(l.im, &ca, 1.0);
            r.column_mut(ib).axpy(-l.re, &cb, 1.0);
        }
        norm1(&r) / (norm1(a) * norm1(&self.vectors))
    }

    /// `V⁻¹` (formed once).
    fn inverse(&self) -> &DMatrix<f64> {
        self.inverse.get_or_init(|| self.vectors.clone().try_inverse().expect("a checked modal form has an invertible V"))
    }

    /// `x = V ξ`.
    pub fn to_state(&self, xi: &DVector<f64>, x: &mut DVector<f64>) {
        self.vectors.mul_to(xi, x);
    }

    /// `ξ = V⁻¹ x` (the first call forms `V⁻¹`, O(n³); a zero state needs none).
    pub fn to_modal(&self, x: &DVector<f64>, xi: &mut DVector<f64>) {
        if x.iter().all(|&v| v == 0.0) {
            xi.fill(0.0);
        } else {
            self.inverse().mul_to(x, xi);
        }
    }

    /// Rows acting on the state (`y = R x`) as rows on the modal coordinates (`R V`).
    pub fn project_rows(&self, rows: &DMatrix<f64>) -> DMatrix<f64> {
        rows * &self.vectors
    }

    /// `ξ̇ = Λ ξ + V⁻¹ B u`.
    pub fn derivative(&self, xi: &DVector<f64>, u: &DVector<f64>) -> DVector<f64> {
        let nr = self.real.len();
        let mut d = &self.input * u;
        for (k, &l) in self.real.iter().enumerate() {
            d[k] += l * xi[k];
        }
        for (k, l) in self.pairs.iter().enumerate() {
            let q = C::new(xi[nr + 2 * k], xi[nr + 2 * k + 1]) * l;
            d[nr + 2 * k] += q.re;
            d[nr + 2 * k + 1] += q.im;
        }
        d
    }

    /// The exact factors for step `h`: n scalar exponentials (O(n), no matrix).
    pub fn discretise(&self, h: f64) -> Result<DiagonalStep, String> {
        if !(h.is_finite() && h > 0.0) {
            return Err(format!("step must be positive, got {h}"));
        }
        let real = self
            .real
            .iter()
            .map(|&l| {
                let (p1, p2) = phi12_real(l * h);
                [(l * h).exp(), h * p1, h * p2]
            })
            .collect();
        let pairs = self
            .pairs
            .iter()
            .map(|&l| {
                let (p1, p2) = phi12(l * h);
                [(l * h).exp(), p1 * h, p2 * h]
            })
            .collect();
        Ok(DiagonalStep { h, real, pairs })
    }

    /// Advances `xi` over `step` (`du = u1 − u0` for a first-order hold; `tmp`, `tmp1`
    /// scratch of length n): the input projections, then a multiply-add per mode.
    pub fn step(
        &self,
        step: &DiagonalStep,
        xi: &mut DVector<f64>,
        u0: &DVector<f64>,
        du: Option<&DVector<f64>>,
        tmp: &mut DVector<f64>,
        tmp1: &mut DVector<f64>,
    ) {
        self.input.mul_to(u0, tmp);
        let nr = self.real.len();
        match du {
            Some(du) => {
                self.input.mul_to(du, tmp1);
                for (k, &[p, g0, g1]) in step.real.iter().enumerate() {
                    xi[k] = p * xi[k] + g0 * tmp[k] + g1 * tmp1[k];
                }
                for (k, &[p, g0, g1]) in step.pairs.iter().enumerate() {
                    let (ia, ib) = (nr + 2 * k, nr + 2 * k + 1);
                    let q = p * C::new(xi[ia], xi[ib]) + g0 * C::new(tmp[ia], tmp[ib]) + g1 * C::new(tmp1[ia], tmp1[ib]);
                    (xi[ia], xi[ib]) = (q.re, q.im);
                }
            }
            None => {
                for (k, &[p, g0, _]) in step.real.iter().enumerate() {
                    xi[k] = p * xi[k] + g0 * tmp[k];
                }
                for (k, &[p, g0, _]) in step.pairs.iter().enumerate() {
                    let (ia, ib) = (nr + 2 * k, nr + 2 * k + 1);
                    let q = p * C::new(xi[ia], xi[ib]) + g0 * C::new(tmp[ia], tmp[ib]);
                    (xi[ia], xi[ib]) = (q.re, q.im);
                }
            }
        }
    }

    /// Transfer from inputs to outputs `rows_modal · (jω − Λ)⁻¹ V⁻¹ B` (outputs × inputs),
    /// `rows_modal` the output rows on the modal coordinates ([`Self::project_rows`]): per
    /// frequency O(n · outputs · inputs). A pair's phasors are `Q = b u/(jω − λ)` and
    /// `Q̄ = b̄ u/(jω − λ̄)` (the conjugate mode, a signal of its own in the frequency domain),
    /// so `Ξ_a = (Q + Q̄)/2`, `Ξ_b = (Q − Q̄)/2j`.
    pub fn frequency_response(&self, rows_modal: &DMatrix<f64>, w: f64) -> DMatrix<C> {
        let nr = self.real.len();
        let (no, m) = (rows_modal.nrows(), self.input.ncols());
        let jw = C::new(0.0, w);
        let mut out = DMatrix::from_element(no, m, C::new(0.0, 0.0));
        for (k, &l) in self.real.iter().enumerate() {
            let g = 1.0 / (jw - l);
            for j in 0..m {
                let b = self.input[(k, j)] * g;
                for o in 0..no {
                    out[(o, j)] += b * rows_modal[(o, k)];
                }
            }
        }
        for (k, &l) in self.pairs.iter().enumerate() {
            let (ia, ib) = (nr + 2 * k, nr + 2 * k + 1);
            let (g, gc) = (1.0 / (jw - l), 1.0 / (jw - l.conj()));
            for j in 0..m {
                let b = C::new(self.input[(ia, j)], self.input[(ib, j)]);
                let (q, qc) = (b * g, b.conj() * gc);
                let (xa, xb) = ((q + qc) * 0.5, (q - qc) * C::new(0.0, -0.5));
                for o in 0..no {
                    out[(o, j)] += xa * rows_modal[(o, ia)] + xb * rows_modal[(o, ib)];
                }
            }
        }
        out
    }
}

fn norm1(m: &DMatrix<f64>) -> f64 {
    m.column_iter().map(|c| c.iter().map(|v| v.abs()).sum::<f64>()).fold(0.0, f64::max)
}

/// Real parts, imaginary parts of the eigenvalues, and the real eigenvector matrix.
type RealEigen = (Vec<f64>, Vec<f64>, DMatrix<f64>);

/// Eigenvalues (real and imaginary parts) and the real eigenvector matrix of LAPACK's layout
/// (a pair at j, j+1 has `v = U_j + i U_{j+1}` for `λ = re_j + i im_j`), single-threaded so
/// that the same matrix always gives the same bits.
fn real_eigen(a: &DMatrix<f64>) -> Result<RealEigen, DiagonalError> {
    use faer::dyn_stack::{MemBuffer, MemStack};
    use faer::linalg::evd::{evd_real, evd_scratch, ComputeEigenvectors};
    let n = a.nrows();
    let d = balance(a);
    let fa = faer::Mat::<f64>::from_fn(n, n, |i, j| a[(i, j)] * d[j] / d[i]);
    let mut u = faer::Mat::<f64>::zeros(n, n);
    let mut re = faer::diag::Diag::<f64>::zeros(n);
    let mut im = faer::diag::Diag::<f64>::zeros(n);
    let par = faer::Par::Seq;
    let mut buf = MemBuffer::new(evd_scratch::<f64>(n, ComputeEigenvectors::No, ComputeEigenvectors::Yes, par, Default::default()));
    evd_real(fa.as_ref(), re.as_mut(), im.as_mut(), None, Some(u.as_mut()), par, MemStack::new(&mut buf), Default::default())
        .map_err(|e| DiagonalError::Eigen(format!("{e:?}")))?;
    let (re, im): (Vec<f64>, Vec<f64>) = (0..n).map(|i| (re[i], im[i])).unzip();
    if re.iter().chain(&im).any(|v| !v.is_finite()) {
        return Err(DiagonalError::Eigen("non-finite eigenvalues".into()));
    }
    // eigenvectors of D⁻¹ A D are D⁻¹ v
    Ok((re, im, DMatrix::from_fn(n, n, |i, j| u[(i, j)] * d[i])))
}

/// Diagonal balancing by powers of two (Parlett & Reinsch 1969, as LAPACK's `dgebal` before
/// `dgeev`): `D` such that each row and column of `D⁻¹ A D` have similar norms. The similarity
/// is exact in floating point, and it matters here: a mechanical state matrix has rows of
/// ω² next to rows of 1, and an eigensolver's backward error ε‖A‖ would otherwise move the
/// slow modes' eigenvalues by ε ω_max²/ω_min relative to themselves.
fn balance(a: &DMatrix<f64>) -> Vec<f64> {
    let n = a.nrows();
    let mut d = vec![1.0f64; n];
    for _sweep in 0..100 {
        let mut done = true;
        for i in 0..n {
            let (mut c, mut r) = (0.0, 0.0);
            for j in 0..n {
                if j != i {
                    c += (a[(j, i)] * d[i] / d[j]).abs();
                    r += (a[(i, j)] * d[j] / d[i]).abs();
                }
            }
            if c == 0.0 || r == 0.0 {
                continue;
            }
            // column i times f, row i over f: the pair's sum becomes c f + r/f
            let s = c + r;
            let mut f = 1.0;
            let mut cf = c;
            while cf < r / 2.0 {
                f *= 2.0;
                cf *= 4.0;
            }
            while cf > r * 2.0 {
                f /= 2.0;
                cf /= 4.0;
            }
            if (cf + r) / f < 0.95 * s {
                done = false;
                d[i] *= f;
            }
        }
        if done {
            break;
        }
    }
    d
}

/// The velocity scale s (over decades 1 … 1e-6) that minimises κ₁ of `S V D`, `S` scaling the
/// velocity rows by s and `D` normalising each column (each pair's two columns together) in
/// that metric; with `W = V⁻¹`, `(S V D)⁻¹ = D⁻¹ W S⁻¹`, so each candidate costs O(n²).
/// Returns (s, D, κ₁).
fn best_scaling(v: &DMatrix<f64>, w: &DMatrix<f64>, nr: usize, velocity: &Range<usize>) -> (f64, Vec<f64>, f64) {
    let n = v.nrows();
    let candidates: Vec<f64> = if velocity.is_empty() { vec![1.0] } else { (0..=12).map(|k| 10f64.powf(-0.5 * k as f64)).collect() };
    let mut best = (1.0, vec![1.0; n], f64::INFINITY);
    for s in candidates {
        let sc = |i: usize| if velocity.contains(&i) { s } else { 1.0 };
        let norms: Vec<f64> = (0..n).map(|k| (0..n).map(|i| (sc(i) * v[(i, k)]).powi(2)).sum::<f64>()).collect();
        let d: Vec<f64> = (0..n)
            .map(|k| {
                let sq = if k < nr {
                    norms[k]
                } else {
                    let a = nr + 2 * ((k - nr) / 2);
                    norms[a] + norms[a + 1]
                };
                if sq > 0.0 {
                    1.0 / sq.sqrt()
                } else {
                    1.0
                }
            })
            .collect();
        let nv = (0..n).map(|k| d[k] * (0..n).map(|i| (sc(i) * v[(i, k)]).abs()).sum::<f64>()).fold(0.0, f64::max);
        let nw = (0..n).map(|j| (0..n).map(|i| (w[(i, j)] / (d[i] * sc(j))).abs()).sum::<f64>()).fold(0.0, f64::max);
        let kappa = nv * nw;
        if kappa < best.2 {
            best = (s, d, kappa);
        }
    }
    best
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::runtime::LtiStep;

    /// Viscoelastic oscillators (some overdamped), the coupling of the leg's internal
    /// variables: per oscillator `[p, ṗ, z]` with `p̈ = −k p − c ṗ − Δ (p − z) + bᵀu`,
    /// `ż = β (p − z)`; the whole mixed by a block similarity `T` so that A is dense.
    struct Relaxing {
        lti: Lti,
        /// each oscillator alone (3 states), unmixed
        blocks: Vec<Lti>,
        /// (k, c, Δ, β, b) per oscillator
        laws: Vec<(f64, f64, f64, f64, [f64; 2])>,
        t: DMatrix<f64>,
        ti: DMatrix<f64>,
    }

    fn relaxing(n: usize) -> Relaxing {
        let mut a = DMatrix::zeros(3 * n, 3 * n);
        let mut b = DMatrix::zeros(3 * n, 2);
        let mut blocks = Vec::new();
        let mut laws = Vec::new();
        for i in 0..n {
            let w = std::f64::consts::TAU * (30.0 + 170.0 * i as f64);
            let damping = if i % 3 == 0 { 0.8 } else { 0.02 };
            let (k, c, dl, beta) = (w * w, damping * w, 0.3 * w * w, 500.0 + 4e3 * i as f64);
            let bi = [1.0 + 0.1 * i as f64, (i as f64).cos()];
            let blk = [[0.0, 1.0, 0.0], [-(k + dl), -c, dl], [beta, 0.0, -beta]];
            for (r, row) in blk.iter().enumerate() {
                for (q, &v) in row.iter().enumerate() {
                    a[(r * n + i, q * n + i)] = v;
                }
            }
            b[(n + i, 0)] = bi[0];
            b[(n + i, 1)] = bi[1];
            let ab = DMatrix::from_fn(3, 3, |r, q| blk[r][q]);
            blocks.push(Lti::new(ab, DMatrix::from_fn(3, 2, |r, j| if r == 1 { bi[j] } else { 0.0 })).unwrap());
            laws.push((k, c, dl, beta, bi));
        }
        // mix the displacements among themselves, the same in each block (keeps the layout)
        let q = DMatrix::from_fn(n, n, |i, j| ((i * 7 + j * 3) as f64 * 0.37).sin() + if i == j { 3.0 } else { 0.0 });
        let qi = q.clone().try_inverse().unwrap();
        let mut t = DMatrix::zeros(3 * n, 3 * n);
        let mut ti = DMatrix::zeros(3 * n, 3 * n);
        for blk in 0..3 {
            t.view_mut((blk * n, blk * n), (n, n)).copy_from(&q);
            ti.view_mut((blk * n, blk * n), (n, n)).copy_from(&qi);
        }
        Relaxing { lti: Lti::new(&t * a * &ti, &t * b).unwrap(), blocks, laws, t, ti }
    }

    #[test]
    fn steps_like_the_exact_exponential_for_any_step_and_hold() {
        // Truth: each oscillator's own 3-state Van Loan exponential (accurate to rounding),
        // mixed by T. ZOH and FOH alternating, steps from far below to above the slowest
        // period, the modal state mapped back agrees to 1e-9 of the response's largest value.
        let n = 8;
        let sys = relaxing(n);
        let form = DiagonalLti::new(&sys.lti, n..2 * n).unwrap();
        assert!(form.condition < CONDITION_LIMIT && !form.pairs.is_empty() && !form.real.is_empty());
        for h in [1e-6, 1e-4, 3e-3] {
            let steps: Vec<LtiStep> = sys.blocks.iter().map(|b| b.discretise(h).unwrap()).collect();
            let diag = form.discretise(h).unwrap();
            let mut x0: Vec<DVector<f64>> = vec![DVector::zeros(3); n];
            let mut tmp3 = DVector::zeros(3);
            let (mut xi, mut tmp, mut tmp1, mut back) =
                (DVector::zeros(3 * n), DVector::zeros(3 * n), DVector::zeros(3 * n), DVector::zeros(3 * n));
            let (mut scale, mut err) = (0.0f64, 0.0f64);
            for k in 0..300 {
                let u = |t: f64| DVector::from_vec(vec![(t * 900.0).sin() * 50.0, (t * 130.0).cos() * 20.0]);
                let (u0, u1) = (u(k as f64 * h), u((k + 1) as f64 * h));
                let foh = k % 3 != 0;
                for (x, st) in x0.iter_mut().zip(&steps) {
                    st.step(x, &u0, foh.then_some(&u1), &mut tmp3);
                }
                let du = &u1 - &u0;
                form.step(&diag, &mut xi, &u0, foh.then_some(&du), &mut tmp, &mut tmp1);
                form.to_state(&xi, &mut back);
                let unmixed = DVector::from_fn(3 * n, |r, _| x0[r % n][r / n]);
                let x = &sys.t * unmixed;
                scale = scale.max(x.amax());
                err = err.max((&back - &x).amax());
            }
            assert!(err <= 1e-9 * scale, "h {h}: {:e} of the response", err / scale);
        }
    }

    #[test]
    fn frequency_response_equals_the_closed_form() {
        // truth: p_i = bᵀu / (k − ω² + jωc + Δ jω/(jω + β)) for each unmixed displacement
        // (the relaxing spring's complex stiffness), read through rows T⁻¹ on the mixed state
        let n = 6;
        let sys = relaxing(n);
        let form = DiagonalLti::new(&sys.lti, n..2 * n).unwrap();
        let rows = sys.ti.rows(0, n).into_owned();
        let rm = form.project_rows(&rows);
        for w in [1.0, 700.0, 6000.0, 9e4] {
            let h = form.frequency_response(&rm, w);
            let jw = C::new(0.0, w);
            for (i, &(k, c, dl, beta, b)) in sys.laws.iter().enumerate() {
                let d = k - w * w + jw * c + dl * jw / (jw + beta);
                for (j, &bj) in b.iter().enumerate() {
                    let y = bj / d;
                    assert!((h[(i, j)] - y).norm() <= 1e-10 * y.norm(), "ω {w}: {} vs {y}", h[(i, j)]);
                }
            }
        }
    }

    #[test]
    fn round_trips_states_and_reports_derivatives() {
        let sys = relaxing(5);
        let (lti, form) = (&sys.lti, DiagonalLti::new(&sys.lti, 5..10).unwrap());
        let n = lti.a.nrows();
        let x = DVector::from_fn(n, |i, _| (i as f64 * 0.7).sin());
        let u = DVector::from_vec(vec![2.0, -1.0]);
        let mut xi = DVector::zeros(n);
        form.to_modal(&x, &mut xi);
        let mut back = DVector::zeros(n);
        form.to_state(&xi, &mut back);
        assert!((&back - &x).amax() < 1e-12);
        let xdot = &lti.a * &x + &lti.b * &u;
        let mut dback = DVector::zeros(n);
        form.to_state(&form.derivative(&xi, &u), &mut dback);
        assert!((&dback - &xdot).amax() < 1e-9 * xdot.amax());
    }

    #[test]
    fn a_defective_matrix_is_refused() {
        // a Jordan block has no eigenvector basis: κ is unbounded, the dense path must step it
        let a = DMatrix::from_row_slice(3, 3, &[-2.0, 1.0, 0.0, 0.0, -2.0, 1.0, 0.0, 0.0, -2.0]);
        let lti = Lti::new(a, DMatrix::from_element(3, 1, 1.0)).unwrap();
        let e = DiagonalLti::new(&lti, 0..0).unwrap_err();
        assert!(matches!(e, DiagonalError::IllConditioned(_) | DiagonalError::Inaccurate(_)), "{e}");
        assert!(DiagonalLti::from_parts(vec![1.0], vec![], DMatrix::zeros(2, 2), DMatrix::zeros(2, 1), 1.0).is_err());
    }

    #[test]
    fn real_phi_functions_equal_the_complex_ones() {
        for z in [-1e4, -3.0, -0.6, -0.4, -1e-3, -1e-12, 0.0, 0.2] {
            let ((a1, a2), (c1, c2)) = (phi12_real(z), phi12(C::new(z, 0.0)));
            assert!((a1 - c1.re).abs() <= 1e-15 * a1.abs() && (a2 - c2.re).abs() <= 1e-15 * a2.abs(), "{z}");
        }
    }

    #[test]
    fn phi_functions_match_their_series_and_closed_forms() {
        for z in [C::new(1e-9, 0.0), C::new(-0.3, 0.2), C::new(-0.49, 0.0), C::new(-0.51, 0.0), C::new(-3.0, 40.0), C::new(-1e4, 2e5)] {
            let (p1, p2) = phi12(z);
            let e = z.exp();
            // closed forms where they do not cancel, the series' leading terms where they do
            if z.norm() > 0.4 {
                assert!((p1 - (e - 1.0) / z).norm() <= 1e-13 * p1.norm(), "{z}");
                assert!((p2 - (e - 1.0 - z) / (z * z)).norm() <= 1e-12 * p2.norm(), "{z}");
            } else {
                assert!((p1 - (1.0 + z / 2.0 + z * z / 6.0)).norm() <= z.norm().powi(3), "{z}");
                assert!((p2 - (0.5 + z / 6.0 + z * z / 24.0)).norm() <= z.norm().powi(3), "{z}");
            }
        }
    }
}
