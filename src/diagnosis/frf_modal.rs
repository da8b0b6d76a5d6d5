//! From measured FRFs to modal observations: peak picking with parabolic interpolation of the
//! log magnitude and half-power damping, each with an uncertainty propagated from the FRF's
//! noise — what an experimental modal analysis hands the diagnosis. Also the synthesis of
//! accelerance from a model for the withheld-effect benchmark.

use nalgebra::{DMatrix, DVector};

use super::effects::Knobs;
use super::tibia_model::{damping_ratio, dispersed};

/// A resonance found in an FRF.
#[derive(Clone, Debug, PartialEq)]
pub struct Peak {
    /// Damped natural frequency [Hz] (the accelerance peak corrected for its damping).
    pub f_hz: f64,
    pub sd_hz: f64,
    /// Half-power damping ratio and its sd, when both half-power points are clean.
    pub damping: Option<(f64, f64)>,
    pub magnitude: f64,
}

/// Smallest log-magnitude rise above the neighbouring valleys that counts as a peak (×2).
const PROMINENCE: f64 = 0.1;
/// Uncertainty floors for the single-mode reading of a multi-mode FRF: 5 % of the half-power
/// bandwidth on the frequency, 10 % of ζ on the damping (what the benchmark's synthetic FRFs
/// show between overlapping modes at 2–5 % damping).
const F_FLOOR_OF_BANDWIDTH: f64 = 0.05;
const ZETA_FLOOR: f64 = 0.1;

/// Peaks of `|A(f)|` on an increasing grid; `sd_ln[i]` is the sd of `ln|A|` at point i.
pub fn extract(f: &[f64], mag: &[f64], sd_ln: &[f64]) -> Vec<Peak> {
    let n = f.len();
    let y: Vec<f64> = mag.iter().map(|m| m.max(1e-300).ln()).collect();
    let mut peaks = Vec::new();
    for i in 1..n.saturating_sub(1) {
        if !(y[i] > y[i - 1] && y[i] >= y[i + 1]) {
            continue;
        }
        // prominence against the valleys down to the next higher point on each side
        let valley = |range: &mut dyn Iterator<Item = usize>| {
            let mut lo = y[i];
            for k in range {
                if y[k] > y[i] {
                    break;
                }
                lo = lo.min(y[k]);
            }
            lo
        };
        let left = valley(&mut (0..i).rev());
        let right = valley(&mut (i + 1..n));
        let prominence = y[i] - left.max(right);
        if prominence < PROMINENCE.max(4.0 * sd_ln[i]) {
            continue;
        }
        // parabolic vertex of ln|A| through the three points
        let vertex = |a: f64, b: f64, c: f64| -> (f64, f64) {
            let (x0, x1, x2) = (f[i - 1], f[i], f[i + 1]);
            let d = (x0 - x1) * (x0 - x2) * (x1 - x2);
            let pa = (x2 * (b - a) + x1 * (a - c) + x0 * (c - b)) / d;
            let pb = (x2 * x2 * (a - b) + x1 * x1 * (c - a) + x0 * x0 * (b - c)) / d;
            let pc = (x1 * x2 * (x1 - x2) * a + x2 * x0 * (x2 - x0) * b + x0 * x1 * (x0 - x1) * c) / d;
            if pa >= 0.0 {
                return (x1, b);
            }
            let xv = -pb / (2.0 * pa);
            (xv, pc - pb * pb / (4.0 * pa))
        };
        let (fv, yv) = vertex(y[i - 1], y[i], y[i + 1]);
        let sd_y = sd_ln[i];
        let mut var_f = 0.0;
        for k in 0..3 {
            let mut p = [y[i - 1], y[i], y[i + 1]];
            p[k] += sd_y;
            var_f += (vertex(p[0], p[1], p[2]).0 - fv).powi(2);
        }
        // half-power points, linear in ln|A| between grid points
        let level = yv - std::f64::consts::LN_2 / 2.0;
        let crossing = |range: &mut dyn Iterator<Item = usize>| -> Option<(f64, f64)> {
            let mut prev = i;
            for k in range {
                if y[k] > y[prev] + 3.0 * sd_ln[k] {
                    return None; // rose again: a neighbouring mode before the half-power point
                }
                if y[k] < level {
                    let (fa, fb, ya, yb) = (f[prev], f[k], y[prev], y[k]);
                    let t = (level - ya) / (yb - ya);
                    let slope = ((yb - ya) / (fb - fa)).abs().max(1e-300);
                    return Some((fa + t * (fb - fa), std::f64::consts::SQRT_2 * sd_ln[k] / slope));
                }
                prev = k;
            }
            None
        };
        let lo = crossing(&mut (0..i).rev());
        let hi = crossing(&mut (i + 1..n));
        let (f_hz, sd_hz, damping) = match (lo, hi) {
            (Some((fl, sl)), Some((fh, sh))) => {
                let bw = fh - fl;
                let zeta = bw / (2.0 * fv);
                let sd_zeta = ((sl * sl + sh * sh).sqrt() / (2.0 * fv)).max(ZETA_FLOOR * zeta);
                // accelerance peaks at f_n/√(1−2ζ²); report the damped natural frequency
                let fd = fv * (1.0 - 2.0 * zeta * zeta).max(0.0).sqrt() * (1.0 - zeta * zeta).sqrt();
                (fd, var_f.sqrt().max(F_FLOOR_OF_BANDWIDTH * bw), Some((zeta, sd_zeta)))
            }
            _ => (fv, var_f.sqrt().max(0.5 * (f[i + 1] - f[i - 1]) / 12f64.sqrt()), None),
        };
        peaks.push(Peak { f_hz, sd_hz, damping, magnitude: yv.exp() });
    }
    peaks
}

/// Refines peaks of a complex FRF by a local single-mode fit with a linear complex background,
/// `A(ω) ≈ r·(−ω²)/(ω_r² − ω² + 2iζω_rω) + c₀ + c₁ω`, over ±3 half-power bandwidths (clipped
/// halfway to the neighbouring peaks), weighted by the multiplicative noise `sd_rel·|A|`.
/// The background absorbs the neighbouring modes that bias a bare half-power reading; ω_r and
/// ζ come with the Gauss–Newton covariance scaled by the fit's own residual variance, so
/// misfit shows in the sd. Peaks whose fit fails or is implausible are dropped.
pub fn refine(f: &[f64], a: &[[f64; 2]], sd_rel: f64, peaks: &[Peak]) -> Vec<Peak> {
    let two_pi = 2.0 * std::f64::consts::PI;
    let mut centres: Vec<f64> = peaks.iter().map(|p| p.f_hz).collect();
    centres.sort_by(f64::total_cmp);
    let mut out = Vec::new();
    for p in peaks {
        let z0 = p.damping.map_or(0.02, |d| d.0).clamp(0.002, 0.2);
        let idx = centres.iter().position(|&c| c == p.f_hz).unwrap();
        let lo_lim = if idx > 0 { 0.5 * (centres[idx - 1] + p.f_hz) } else { f64::NEG_INFINITY };
        let hi_lim = if idx + 1 < centres.len() { 0.5 * (centres[idx + 1] + p.f_hz) } else { f64::INFINITY };
        let (lo, hi) = (p.f_hz * (1.0 - 3.0 * z0), p.f_hz * (1.0 + 3.0 * z0));
        if lo < f[0] || hi > f[f.len() - 1] {
            continue; // a resonance cut by the band edge cannot be read
        }
        let (lo, hi) = (lo.max(lo_lim), hi.min(hi_lim));
        let pts: Vec<usize> = (0..f.len()).filter(|&i| f[i] >= lo && f[i] <= hi).collect();
        if pts.len() < 8 {
            continue;
        }
        let w: Vec<f64> = pts.iter().map(|&i| 1.0 / (sd_rel * a[i][0].hypot(a[i][1]).max(1e-300))).collect();
        // weighted residual (re, im stacked) after the best linear coefficients for (ω_r, ζ)
        let residual = |x: [f64; 2]| -> Option<DVector<f64>> {
            let (wr, z) = (two_pi * x[0], x[1]);
            let n = pts.len();
            let mut basis = DMatrix::zeros(2 * n, 6);
            let mut rhs = DVector::zeros(2 * n);
            for (k, &i) in pts.iter().enumerate() {
                let om = two_pi * f[i];
                let (dr, di) = (wr * wr - om * om, 2.0 * z * wr * om);
                let den = dr * dr + di * di;
                let (br, bi) = (-om * om * dr / den, om * om * di / den);
                // complex coefficient (u + iv) times complex basis (br + i bi), and c0, c1·ω
                let cols = [(br, bi), (1.0, 0.0), (om / wr, 0.0)];
                for (c, &(xr, xi)) in cols.iter().enumerate() {
                    basis[(2 * k, 2 * c)] = xr * w[k];
                    basis[(2 * k, 2 * c + 1)] = -xi * w[k];
                    basis[(2 * k + 1, 2 * c)] = xi * w[k];
                    basis[(2 * k + 1, 2 * c + 1)] = xr * w[k];
                }
                rhs[2 * k] = a[i][0] * w[k];
                rhs[2 * k + 1] = a[i][1] * w[k];
            }
            let coef = basis.clone().svd(true, true).solve(&rhs, 1e-12).ok()?;
            Some(rhs - basis * coef)
        };
        let mut x = [p.f_hz / (1.0 - z0 * z0).sqrt(), z0];
        let mut r = match residual(x) {
            Some(r) => r,
            None => continue,
        };
        let mut ok = false;
        let mut cov = DMatrix::zeros(2, 2);
        for _ in 0..30 {
            let h = [1e-6 * x[0], 1e-6 * x[1].max(1e-4)];
            let mut j = DMatrix::zeros(r.len(), 2);
            for c in 0..2 {
                let (mut xu, mut xd) = (x, x);
                xu[c] += h[c];
                xd[c] -= h[c];
                let (Some(ru), Some(rd)) = (residual(xu), residual(xd)) else { break };
                j.set_column(c, &((ru - rd) / (2.0 * h[c])));
            }
            let jtj = j.transpose() * &j;
            let Some(ch) = jtj.clone().cholesky() else { break };
            let step = ch.solve(&(-(j.transpose() * &r)));
            let mut t = 1.0;
            let mut accepted = false;
            while t > 1e-3 {
                let xn = [x[0] + t * step[0], (x[1] + t * step[1]).max(1e-4)];
                if let Some(rn) = residual(xn) {
                    if rn.norm_squared() <= r.norm_squared() {
                        let small = (xn[0] - x[0]).abs() < 1e-9 * x[0] && (xn[1] - x[1]).abs() < 1e-9;
                        x = xn;
                        r = rn;
                        accepted = true;
                        if small {
                            ok = true;
                        }
                        break;
                    }
                }
                t *= 0.5;
            }
            let dof = (r.len() as f64 - 8.0).max(1.0);
            let s2 = (r.norm_squared() / dof).max(1.0);
            cov = jtj.try_inverse().unwrap_or_else(|| DMatrix::from_element(2, 2, f64::INFINITY)) * s2;
            if !accepted || ok {
                ok = true;
                break;
            }
        }
        let (fr, z) = (x[0], x[1]);
        if !ok || !(0.001..0.3).contains(&z) || !(lo..=hi).contains(&fr) || !cov[(0, 0)].is_finite() {
            continue;
        }
        // damped natural frequency and its sd
        let fd = fr * (1.0 - z * z).sqrt();
        let sd_f = cov[(0, 0)].sqrt().max(F_FLOOR_OF_BANDWIDTH * 2.0 * z * fr);
        let sd_z = cov[(1, 1)].sqrt().max(ZETA_FLOOR * z);
        out.push(Peak { f_hz: fd, sd_hz: sd_f, damping: Some((z, sd_z)), magnitude: p.magnitude });
    }
    out
}

/// A point load or reading on the beam: weights on the 6 DOFs of one node, so that
/// `n·u_point = wᵀ u_node` for a point at offset r in direction n (`n·(u + θ×r)`).
pub fn point_weights(ndof: usize, node: usize, offset: [f64; 3], direction: [f64; 3]) -> DVector<f64> {
    let (r, d) = (offset, direction);
    let mut w = DVector::zeros(ndof);
    for k in 0..3 {
        w[6 * node + k] = d[k];
    }
    // θ·(r × n)
    let c = [r[1] * d[2] - r[2] * d[1], r[2] * d[0] - r[0] * d[2], r[0] * d[1] - r[1] * d[0]];
    for k in 0..3 {
        w[6 * node + 3 + k] = c[k];
    }
    w
}

/// Accelerance `ü_s/F_d` [m/s²/N] by modal superposition over every mode of `K φ = λ M φ`
/// (rigid-body modes give the mass line), with each mode's dispersion and damping.
pub fn accelerance(
    k: &DMatrix<f64>,
    m: &DMatrix<f64>,
    kn: &Knobs,
    drive: &DVector<f64>,
    sensor: &DVector<f64>,
    f_hz: &[f64],
) -> Vec<[f64; 2]> {
    let eig = crate::eigen::generalized_symmetric(k, m).expect("the model's mass is positive definite");
    let lmax = eig.values.last().copied().unwrap_or(1.0).abs().max(1.0);
    let two_pi = 2.0 * std::f64::consts::PI;
    let modes: Vec<(f64, f64, f64)> = eig
        .values
        .iter()
        .enumerate()
        .map(|(i, &l)| {
            let phi = eig.vectors.column(i);
            let ab = phi.dot(drive) * phi.dot(sensor);
            if l < 1e-9 * lmax {
                (0.0, 0.0, ab)
            } else {
                let fp = dispersed(l.sqrt() / two_pi, kn.bone_loss_factor);
                (two_pi * fp, damping_ratio(fp, kn), ab)
            }
        })
        .collect();
    f_hz.iter()
        .map(|&f| {
            let w = two_pi * f;
            let (mut re, mut im) = (0.0, 0.0);
            for &(wk, z, ab) in &modes {
                if wk == 0.0 {
                    re += ab;
                    continue;
                }
                // −ω² ab / (ωk² − ω² + 2iζωkω)
                let (dr, di) = (wk * wk - w * w, 2.0 * z * wk * w);
                let den = dr * dr + di * di;
                re += -w * w * ab * dr / den;
                im += w * w * ab * di / den;
            }
            [re, im]
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn single_mode_frf_gives_back_its_frequency_and_damping() {
        // One mode at 500 Hz with ζ = 2 % plus a mass line, sampled at 1 Hz: the extracted
        // damped frequency within 0.05 % and ζ within 3 % (half-power on accelerance is a
        // first-order estimator, error O(ζ²) and grid interpolation).
        let k = DMatrix::from_row_slice(2, 2, &[(2.0 * std::f64::consts::PI * 500.0f64).powi(2), 0.0, 0.0, 1e-3]);
        let m = DMatrix::identity(2, 2);
        let kn = Knobs { base_damping: 0.02, ..Default::default() };
        let d = DVector::from_row_slice(&[1.0, 0.1]);
        let f: Vec<f64> = (100..=1000).map(|x| x as f64).collect();
        let a = accelerance(&k, &m, &kn, &d, &d, &f);
        let mag: Vec<f64> = a.iter().map(|c| c[0].hypot(c[1])).collect();
        let peaks = extract(&f, &mag, &vec![0.01; f.len()]);
        assert_eq!(peaks.len(), 1, "{peaks:?}");
        let p = &peaks[0];
        let fd = 500.0 * (1.0f64 - 0.02 * 0.02).sqrt();
        assert!((p.f_hz - fd).abs() < 5e-4 * fd, "{p:?}");
        let (z, sz) = p.damping.unwrap();
        assert!((z - 0.02).abs() < 0.03 * 0.02, "{z}");
        assert!(sz > 0.0 && sz < 0.2 * z);
    }
}
