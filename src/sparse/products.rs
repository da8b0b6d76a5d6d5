//! Products of a dense block with a tall matrix or a symmetric sparse one, tuned for the
//! solid's shapes (n ≈ 200k rows, a few to a few dozen columns): row chunks in parallel, each
//! a sequential kernel, since faer's own parallel products of these shapes were measured slow.

use faer::{Mat, MatMut, MatRef, Par};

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
