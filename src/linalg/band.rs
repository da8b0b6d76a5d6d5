//! Symmetric banded matrices and the complex-symmetric `L D Lᵀ` solve of the leg's unreduced
//! dynamic stiffness `D(jω)`.
//!
//! Numbered station by station, the leg couples only neighbouring stations, so its half
//! bandwidth is about two stations' DOF and a solve costs `n b²/2` instead of `n³/3`.
//! `D(jω) = −ω²M + Σ c_g(jω) K_g` is complex symmetric (not Hermitian); it is factored
//! without pivoting, so every solve reports its residual and callers refuse a large one.

use nalgebra::{Complex, DMatrix};

type C = Complex<f64>;

/// Lower band of a symmetric matrix: entry (i, j), j in [i − b, i], at `data[i (b+1) + i − j]`.
#[derive(Clone, Debug, PartialEq)]
pub struct SymBand<T> {
    pub n: usize,
    pub b: usize,
    pub data: Vec<T>,
}

impl<T: Copy + Default + std::ops::AddAssign> SymBand<T> {
    pub fn zeros(n: usize, b: usize) -> Self {
        SymBand { n, b, data: vec![T::default(); n * (b + 1)] }
    }

    /// Entry (i, j) of the symmetric matrix (zero outside the band).
    pub fn get(&self, i: usize, j: usize) -> T {
        let (i, j) = if i >= j { (i, j) } else { (j, i) };
        if i - j > self.b {
            T::default()
        } else {
            self.data[i * (self.b + 1) + i - j]
        }
    }

    /// Adds `v` to (i, j) (and so to (j, i)); panics outside the band (an assembly bug).
    pub fn add(&mut self, i: usize, j: usize, v: T) {
        let (i, j) = if i >= j { (i, j) } else { (j, i) };
        assert!(i - j <= self.b, "entry ({i}, {j}) outside the half bandwidth {}", self.b);
        self.data[i * (self.b + 1) + i - j] += v;
    }

    /// Rows and columns `keep` (ascending), band preserved.
    pub fn select(&self, keep: &[usize]) -> SymBand<T> {
        let mut out = SymBand::zeros(keep.len(), self.b);
        for (a, &i) in keep.iter().enumerate() {
            for (c, &j) in keep.iter().enumerate().take(a + 1).skip(a.saturating_sub(self.b)) {
                if i - j <= self.b {
                    out.data[a * (self.b + 1) + a - c] = self.get(i, j);
                }
            }
        }
        out
    }
}

impl SymBand<f64> {
    pub fn to_dense(&self) -> DMatrix<f64> {
        DMatrix::from_fn(self.n, self.n, |i, j| self.get(i, j))
    }

    /// `y = A x` into `y` (overwritten).
    pub fn mul_vec_into(&self, x: &[f64], y: &mut [f64]) {
        let w = self.b + 1;
        y.iter_mut().for_each(|v| *v = 0.0);
        for i in 0..self.n {
            let row = &self.data[i * w..i * w + w];
            let j0 = i.saturating_sub(self.b);
            let mut s = row[0] * x[i];
            for j in j0..i {
                let a = row[i - j];
                s += a * x[j];
                y[j] += a * x[i];
            }
            y[i] += s;
        }
    }

    /// `y = A x`.
    pub fn mul_vec(&self, x: &[f64]) -> Vec<f64> {
        let mut y = vec![0.0; self.n];
        for i in 0..self.n {
            for j in i.saturating_sub(self.b)..=i {
                let a = self.data[i * (self.b + 1) + i - j];
                y[i] += a * x[j];
                if i != j {
                    y[j] += a * x[i];
                }
            }
        }
        y
    }

    /// `yᵀ A x` for complex `x`, `y` (A real symmetric): an FRF's derivative along one array.
    pub fn bilinear(&self, y: &[C], x: &[C]) -> C {
        let mut s = C::new(0.0, 0.0);
        for i in 0..self.n {
            for j in i.saturating_sub(self.b)..=i {
                let a = self.data[i * (self.b + 1) + i - j];
                if a != 0.0 {
                    s += if i == j { y[i] * x[i] * a } else { (y[i] * x[j] + y[j] * x[i]) * a };
                }
            }
        }
        s
    }

    /// `Xᵀ A X` for a dense `X` (n × k).
    pub fn project(&self, x: &DMatrix<f64>) -> DMatrix<f64> {
        let k = x.ncols();
        let mut ax = DMatrix::zeros(self.n, k);
        for c in 0..k {
            let col: Vec<f64> = x.column(c).iter().copied().collect();
            let y = self.mul_vec(&col);
            ax.column_mut(c).copy_from_slice(&y);
        }
        let r = x.transpose() * ax;
        (&r + r.transpose()) * 0.5
    }
}

impl SymBand<f64> {
    /// The real `L D Lᵀ` factors, without pivoting. A zero or non-finite pivot is an error;
    /// on a positive definite matrix every pivot is positive and the factorisation is stable,
    /// on an indefinite one the pivots' signs still give its inertia (Sylvester's law), which
    /// is what a Sturm count needs.
    pub fn ldlt(&self) -> Result<RealBandFactor, ZeroPivot> {
        let (n, b) = (self.n, self.b);
        let w = b + 1;
        let mut l = self.data.clone();
        for k in 0..n {
            let p = l[k * w];
            if p == 0.0 || !p.is_finite() {
                return Err(ZeroPivot(k));
            }
            let end = (k + b + 1).min(n);
            for i in k + 1..end {
                let lik = l[i * w + i - k] / p;
                if lik == 0.0 {
                    continue;
                }
                for j in k + 1..=i {
                    let ajk = l[j * w + j - k];
                    l[i * w + i - j] -= lik * ajk;
                }
            }
            for i in k + 1..end {
                l[i * w + i - k] /= p;
            }
        }
        Ok(RealBandFactor { n, b, l })
    }
}

/// The pivot (row) at which an `L D Lᵀ` without pivoting broke down.
#[derive(Clone, Copy, Debug, PartialEq, thiserror::Error)]
#[error("zero or non-finite pivot at row {0} of a band L D Lᵀ")]
pub struct ZeroPivot(pub usize);

/// `L D Lᵀ` factors of a real symmetric band matrix (unit `L` below, `D` on the diagonal).
pub struct RealBandFactor {
    n: usize,
    b: usize,
    l: Vec<f64>,
}

impl RealBandFactor {
    /// Negative entries of D: by Sylvester's law of inertia, the number of negative
    /// eigenvalues of the factored matrix.
    pub fn negative_pivots(&self) -> usize {
        (0..self.n).filter(|&i| self.l[i * (self.b + 1)] < 0.0).count()
    }

    /// Solves `A x = f` in place.
    pub fn solve_in_place(&self, x: &mut [f64]) {
        let (n, b, w) = (self.n, self.b, self.b + 1);
        let l = &self.l;
        for i in 0..n {
            let row = &l[i * w..i * w + w];
            let mut s = x[i];
            for j in i.saturating_sub(b)..i {
                s -= row[i - j] * x[j];
            }
            x[i] = s;
        }
        for i in 0..n {
            x[i] /= l[i * w];
        }
        for i in (0..n).rev() {
            let mut s = x[i];
            for j in i + 1..(i + b + 1).min(n) {
                s -= l[j * w + j - i] * x[j];
            }
            x[i] = s;
        }
    }
}

impl SymBand<C> {
    /// `Σ c_g A_g` of real banded arrays with complex coefficients (same n and b).
    pub fn combine(parts: &[(C, &SymBand<f64>)]) -> SymBand<C> {
        let (n, b) = (parts[0].1.n, parts[0].1.b);
        let mut out = SymBand { n, b, data: vec![C::new(0.0, 0.0); n * (b + 1)] };
        for (c, a) in parts {
            assert!(a.n == n && a.b == b, "arrays of different shapes");
            for (o, v) in out.data.iter_mut().zip(&a.data) {
                *o += c * v;
            }
        }
        out
    }

    /// The `L D Lᵀ` factors, without pivoting (see the module comment: callers check residuals).
    pub fn factor(&self) -> BandFactor {
        let (n, b) = (self.n, self.b);
        let w = b + 1;
        let mut l = self.data.clone();
        for k in 0..n {
            let p = l[k * w];
            let end = (k + b + 1).min(n);
            for i in k + 1..end {
                let lik = l[i * w + i - k] / p;
                if lik == C::new(0.0, 0.0) {
                    continue;
                }
                // row i, columns k+1..=i: a(i, j) -= l_ik a(j, k)
                for j in k + 1..=i {
                    let ajk = l[j * w + j - k];
                    l[i * w + i - j] -= lik * ajk;
                }
            }
            for i in k + 1..end {
                l[i * w + i - k] /= p;
            }
        }
        BandFactor { n, b, l }
    }

    /// `|A x − f| / |f|`.
    pub fn residual(&self, x: &[C], f: &[C]) -> f64 {
        let (n, b, w) = (self.n, self.b, self.b + 1);
        let mut r: Vec<C> = f.iter().map(|v| -v).collect();
        for i in 0..n {
            for j in i.saturating_sub(b)..=i {
                let v = self.data[i * w + i - j];
                r[i] += v * x[j];
                if i != j {
                    r[j] += v * x[i];
                }
            }
        }
        let norm = |v: &[C]| v.iter().map(|z| z.norm_sqr()).sum::<f64>().sqrt();
        norm(&r) / norm(f).max(f64::MIN_POSITIVE)
    }

    /// Factors and solves `A x = f`; returns `x` and its relative residual.
    pub fn solve_checked(&self, f: &[C]) -> (Vec<C>, f64) {
        let x = self.factor().solve(f);
        let r = self.residual(&x, f);
        (x, r)
    }
}

/// `L D Lᵀ` factors of a complex-symmetric band matrix (unit `L` below, `D` on the diagonal).
pub struct BandFactor {
    n: usize,
    b: usize,
    l: Vec<C>,
}

impl BandFactor {
    pub fn solve(&self, f: &[C]) -> Vec<C> {
        let (n, b, w) = (self.n, self.b, self.b + 1);
        let l = &self.l;
        let mut x = f.to_vec();
        for i in 0..n {
            let mut s = x[i];
            for j in i.saturating_sub(b)..i {
                s -= l[i * w + i - j] * x[j];
            }
            x[i] = s;
        }
        for i in 0..n {
            x[i] /= l[i * w];
        }
        for i in (0..n).rev() {
            let mut s = x[i];
            for j in i + 1..(i + b + 1).min(n) {
                s -= l[j * w + j - i] * x[j];
            }
            x[i] = s;
        }
        x
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn banded_solve_equals_dense_lu() {
        // A random complex-symmetric banded matrix with an indefinite real part (as D(jω)
        // above resonances): the band solve equals nalgebra's pivoted dense LU to 1e-10.
        let (n, b) = (40, 5);
        let mut s: u64 = 7;
        let mut rnd = || {
            s ^= s << 13;
            s ^= s >> 7;
            s ^= s << 17;
            (s >> 11) as f64 / (1u64 << 53) as f64 - 0.5
        };
        let mut a = SymBand { n, b, data: vec![C::new(0.0, 0.0); n * (b + 1)] };
        for i in 0..n {
            for j in i.saturating_sub(b)..=i {
                let d = if i == j {
                    if i % 3 == 0 {
                        -4.0
                    } else {
                        4.0
                    }
                } else {
                    0.0
                };
                a.data[i * (b + 1) + i - j] = C::new(rnd() + d, 0.3 * rnd());
            }
        }
        let f: Vec<C> = (0..n).map(|i| C::new(i as f64, 1.0)).collect();
        let (x, res) = a.solve_checked(&f);
        assert!(res < 1e-12, "{res}");
        let dense = DMatrix::from_fn(n, n, |i, j| {
            let (i, j) = if i >= j { (i, j) } else { (j, i) };
            if i - j > b {
                C::new(0.0, 0.0)
            } else {
                a.data[i * (b + 1) + i - j]
            }
        });
        let y = dense.lu().solve(&nalgebra::DVector::from_vec(f)).unwrap();
        for i in 0..n {
            assert!((x[i] - y[i]).norm() < 1e-10 * y.norm(), "{i}");
        }
    }
}
