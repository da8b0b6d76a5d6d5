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

/// Refines peaks of a complex FRF by a multi-mode fit: the peaks whose ±3 half-power
/// bandwidths overlap form a cluster, fitted together as
/// `A(ω) ≈ Σ_k r_k·(−ω²)/(ω_k² − ω² + 2iζ_kω_kω) + c₀ + c₁ω` over the union of their windows,
/// weighted by the multiplicative noise `sd_rel·|A|`. Fitting neighbours jointly keeps a weak
/// mode beside a strong one from being pulled onto it (a single-mode fit with a linear
/// background was: 3116 → 2972 Hz beside a 2961 Hz peak twice its height). The residues and
/// background are linear (variable projection); `(ω_k, ζ_k)` come with the Gauss–Newton
/// covariance scaled by the fit's own residual variance, so misfit shows in the sd. A mode
/// whose half-power band is cut by the FRF's edge helps the fit but is not reported; modes
/// whose fit fails or drifts out of their own window are dropped.
pub fn refine(f: &[f64], a: &[[f64; 2]], sd_rel: f64, peaks: &[Peak]) -> Vec<Peak> {
    let (f_lo, f_hi) = (f[0], f[f.len() - 1]);
    let mut sorted: Vec<&Peak> = peaks.iter().collect();
    sorted.sort_by(|x, y| x.f_hz.total_cmp(&y.f_hz));
    let z0 = |p: &Peak| p.damping.map_or(0.02, |d| d.0).clamp(0.002, 0.2);
    let window = |p: &Peak| (p.f_hz * (1.0 - 3.0 * z0(p)), p.f_hz * (1.0 + 3.0 * z0(p)));
    let mut clusters: Vec<Vec<&Peak>> = Vec::new();
    for p in sorted {
        match clusters.last_mut() {
            Some(c) if window(c[c.len() - 1]).1 >= window(p).0 => c.push(p),
            _ => clusters.push(vec![p]),
        }
    }
    let mut out = Vec::new();
    for c in clusters {
        let (lo, hi) = (window(c[0]).0.max(f_lo), window(c[c.len() - 1]).1.min(f_hi));
        let pts: Vec<usize> = (0..f.len()).filter(|&i| f[i] >= lo && f[i] <= hi).collect();
        let Some(fit) = fit_cluster(f, a, sd_rel, &pts, &c.iter().map(|p| (p.f_hz, z0(p))).collect::<Vec<_>>()) else { continue };
        for (k, p) in c.iter().enumerate() {
            let (fr, z) = fit.modes[k];
            let (wl, wh) = window(p);
            // readable only if its half-power band (±1.5ζ around it) lies inside the FRF
            let inside = p.f_hz * (1.0 - 1.5 * z0(p)) >= f_lo && p.f_hz * (1.0 + 1.5 * z0(p)) <= f_hi;
            let (var_f, var_z) = (fit.covariance[(2 * k, 2 * k)], fit.covariance[(2 * k + 1, 2 * k + 1)]);
            if !inside || !(0.001..0.3).contains(&z) || !(wl..=wh).contains(&fr) || !var_f.is_finite() || !var_z.is_finite() {
                continue;
            }
            let fd = fr * (1.0 - z * z).sqrt();
            let sd_f = var_f.sqrt().max(F_FLOOR_OF_BANDWIDTH * 2.0 * z * fr);
            let sd_z = var_z.sqrt().max(ZETA_FLOOR * z);
            out.push(Peak { f_hz: fd, sd_hz: sd_f, damping: Some((z, sd_z)), magnitude: p.magnitude });
        }
    }
    out
}

struct ClusterFit {
    /// Undamped natural frequency [Hz] and damping ratio of each mode.
    modes: Vec<(f64, f64)>,
    /// Covariance of `(f_1, ζ_1, f_2, ζ_2, ...)`.
    covariance: DMatrix<f64>,
}

/// Gauss–Newton on the modes' `(f, ζ)` with the linear coefficients eliminated; `start` gives
/// each mode's starting (peak frequency, ζ).
fn fit_cluster(f: &[f64], a: &[[f64; 2]], sd_rel: f64, pts: &[usize], start: &[(f64, f64)]) -> Option<ClusterFit> {
    let two_pi = 2.0 * std::f64::consts::PI;
    let nm = start.len();
    let ncols = 2 * (nm + 2);
    if pts.len() < 4 * nm + 4 {
        return None;
    }
    let w: Vec<f64> = pts.iter().map(|&i| 1.0 / (sd_rel * a[i][0].hypot(a[i][1]).max(1e-300))).collect();
    let om_c = two_pi * 0.5 * (f[pts[0]] + f[pts[pts.len() - 1]]);
    // weighted residual (re, im stacked) after the best linear coefficients for x
    let residual = |x: &[f64]| -> Option<DVector<f64>> {
        let n = pts.len();
        let mut basis = DMatrix::zeros(2 * n, ncols);
        let mut rhs = DVector::zeros(2 * n);
        for (k, &i) in pts.iter().enumerate() {
            let om = two_pi * f[i];
            let mut cols: Vec<(f64, f64)> = (0..nm)
                .map(|m| {
                    let (wr, z) = (two_pi * x[2 * m], x[2 * m + 1]);
                    let (dr, di) = (wr * wr - om * om, 2.0 * z * wr * om);
                    let den = dr * dr + di * di;
                    (-om * om * dr / den, om * om * di / den)
                })
                .collect();
            cols.push((1.0, 0.0));
            cols.push((om / om_c, 0.0));
            // complex coefficient (u + iv) times complex basis (xr + i xi)
            for (c, &(xr, xi)) in cols.iter().enumerate() {
                basis[(2 * k, 2 * c)] = xr * w[k];
                basis[(2 * k, 2 * c + 1)] = -xi * w[k];
                basis[(2 * k + 1, 2 * c)] = xi * w[k];
                basis[(2 * k + 1, 2 * c + 1)] = xr * w[k];
            }
            rhs[2 * k] = a[i][0] * w[k];
            rhs[2 * k + 1] = a[i][1] * w[k];
        }
        // normal equations on unit-scaled columns (well conditioned for distinct modes)
        let scale: Vec<f64> = (0..ncols).map(|c| basis.column(c).norm().max(1e-300)).collect();
        for (c, s) in scale.iter().enumerate() {
            basis.column_mut(c).scale_mut(1.0 / s);
        }
        let coef = (basis.transpose() * &basis).cholesky()?.solve(&(basis.transpose() * &rhs));
        Some(rhs - basis * coef)
    };
    let mut x: Vec<f64> = start.iter().flat_map(|&(fp, z)| [fp / (1.0 - z * z).sqrt(), z]).collect();
    let mut r = residual(&x)?;
    let np = 2 * nm;
    let rows = r.len();
    let jacobian = |x: &[f64]| -> Option<DMatrix<f64>> {
        let mut j = DMatrix::zeros(rows, np);
        for c in 0..np {
            let h = if c % 2 == 0 { 1e-6 * x[c] } else { 1e-6 * x[c].max(1e-4) };
            let (mut xu, mut xd) = (x.to_vec(), x.to_vec());
            xu[c] += h;
            xd[c] -= h;
            j.set_column(c, &((residual(&xu)? - residual(&xd)?) / (2.0 * h)));
        }
        Some(j)
    };
    let mut converged = false;
    for _ in 0..40 {
        let j = jacobian(&x)?;
        let jtj = j.transpose() * &j;
        let step = jtj.cholesky()?.solve(&(-(j.transpose() * &r)));
        let mut t = 1.0;
        let mut accepted = false;
        while t > 1e-3 {
            let xn: Vec<f64> = (0..np).map(|c| if c % 2 == 0 { x[c] + t * step[c] } else { (x[c] + t * step[c]).max(1e-4) }).collect();
            if let Some(rn) = residual(&xn) {
                if rn.norm_squared() <= r.norm_squared() {
                    let small =
                        (0..nm).all(|m| (xn[2 * m] - x[2 * m]).abs() < 1e-9 * x[2 * m] && (xn[2 * m + 1] - x[2 * m + 1]).abs() < 1e-9);
                    x = xn;
                    r = rn;
                    accepted = true;
                    converged = small;
                    break;
                }
            }
            t *= 0.5;
        }
        if !accepted || converged {
            converged = true;
            break;
        }
    }
    if !converged {
        return None;
    }
    let j = jacobian(&x)?;
    let dof = (r.len() as f64 - (ncols + np) as f64).max(1.0);
    let s2 = (r.norm_squared() / dof).max(1.0);
    let covariance = (j.transpose() * &j).try_inverse()? * s2;
    Some(ClusterFit { modes: (0..nm).map(|m| (x[2 * m], x[2 * m + 1])).collect(), covariance })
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
    let eig = crate::linalg::generalized_symmetric(k, m).expect("the model's mass is positive definite");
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

    #[test]
    fn overlapping_modes_are_fitted_jointly() {
        // Two modes 8 % apart at ζ = 2 % (their ±3ζ windows overlap), the upper one half as
        // strong, plus a mass line: noise-free, the joint fit's model is exact, so both
        // frequencies come back within 1e-4 and both ζ within 1 % (grid and background
        // truncation only).
        let w = |f: f64| (2.0 * std::f64::consts::PI * f).powi(2);
        let k = DMatrix::from_diagonal(&DVector::from_row_slice(&[w(1000.0), w(1080.0), 0.0]));
        let m = DMatrix::identity(3, 3);
        let kn = Knobs { base_damping: 0.02, ..Default::default() };
        let drive = DVector::from_row_slice(&[1.0, 0.7, 0.1]);
        let sensor = DVector::from_row_slice(&[1.0, 0.7, 0.1]);
        let f: Vec<f64> = (600..=1500).map(|x| x as f64).collect();
        let a = accelerance(&k, &m, &kn, &drive, &sensor, &f);
        let mag: Vec<f64> = a.iter().map(|c| c[0].hypot(c[1])).collect();
        let found = extract(&f, &mag, &vec![0.001; f.len()]);
        assert_eq!(found.len(), 2, "{found:?}");
        let refined = refine(&f, &a, 0.001, &found);
        assert_eq!(refined.len(), 2, "{refined:?}");
        for (p, f0) in refined.iter().zip([1000.0, 1080.0]) {
            let fd = f0 * (1.0f64 - 0.02 * 0.02).sqrt();
            assert!((p.f_hz / fd - 1.0).abs() < 1e-4, "{p:?} vs {fd}");
            let (z, _) = p.damping.unwrap();
            assert!((z / 0.02 - 1.0).abs() < 0.01, "{z}");
        }
    }
}
