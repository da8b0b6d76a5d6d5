//! The beam FE against closed-form free-free solutions of uniform beams, and convergence
//! under element refinement.

use std::f64::consts::PI;

use tibiafmu::beam::{free_free, Family};
use tibiafmu::beam::{BeamModel, ModelOptions, Physics};
use tibiafmu::material::MaterialValues;
use tibiafmu::section::StationSection;
use tibiafmu::subject::MaterialSection;

const L: f64 = 0.36;
const E: f64 = 17.0e9;
const RHO: f64 = 2000.0;
const G_OVER_E: f64 = 0.23;

/// A uniform compact-bone beam of elliptical section (semi-axes a along x, b along z), with
/// `n` stations.
fn uniform(a: f64, b: f64, k_shear: f64, n: usize) -> Vec<StationSection> {
    let sec = MaterialSection {
        area: PI * a * b,
        centroid: [0.0, 0.0],
        ixx: PI * a.powi(3) * b / 4.0,
        izz: PI * a * b.powi(3) / 4.0,
        ixz: 0.0,
        torsion_constant: PI * a.powi(3) * b.powi(3) / (a * a + b * b),
        shear_coefficient: k_shear,
        shear_coefficients: None,
    };
    (0..n).map(|i| StationSection { y: L * i as f64 / (n - 1) as f64, materials: [Some(sec), None, None] }).collect()
}

fn values() -> MaterialValues {
    MaterialValues { e: [E, 0.0], rho: [RHO, 0.0, 0.0] }
}

fn freqs(model: &BeamModel, fam: Family, n: usize) -> Vec<f64> {
    let modal = free_free(model, &values()).unwrap();
    modal.modes.iter().filter(|m| m.family == fam).take(n).map(|m| m.f_hz).collect()
}

#[test]
fn euler_bernoulli_free_free_beam() {
    // f_n = (βL)² / (2π L²) √(EI/ρA) with βL = 4.7300, 7.8532, 10.9956 (cosh βL cos βL = 1).
    // Cubic Hermite elements converge as h⁴: 40 elements give ~1e-6 on the third mode; we
    // allow 1e-4 for the 5-digit βL values.
    let (a, b) = (0.015, 0.011);
    let opts =
        ModelOptions { physics: Physics { shear_deformation: false, rotary_inertia: false, ..Default::default() }, ..Default::default() };
    let model = BeamModel::from_sections(uniform(a, b, 0.85, 41), [G_OVER_E, G_OVER_E], opts).unwrap();
    let beta_l = [4.730_040_7, 7.853_204_6, 10.995_607_8];
    // FML: deflection along z bends about x, I = ∫z² dA = π a b³ / 4
    let (area, i_ml, i_ap) = (PI * a * b, PI * a * b.powi(3) / 4.0, PI * a.powi(3) * b / 4.0);
    for (fam, i) in [(Family::FML, i_ml), (Family::FAP, i_ap)] {
        let f = freqs(&model, fam, 3);
        for (n, bl) in beta_l.iter().enumerate() {
            let exact = bl * bl / (2.0 * PI * L * L) * (E * i / (RHO * area)).sqrt();
            let err = (f[n] - exact).abs() / exact;
            assert!(err < 1e-4, "{fam:?}-{}: FE {} vs exact {exact}: {err:e}", n + 1, f[n]);
        }
    }
}

/// Free-free Timoshenko beam: roots of the 4×4 boundary determinant (M = Q = 0 at both ends)
/// built from the exact solution of kGA(v'' - ψ') + ρAω²v = 0, EIψ'' + kGA(v' - ψ) + ρIω²ψ = 0.
fn timoshenko_free_free(ei: f64, kga: f64, rho_a: f64, rho_i: f64, count: usize) -> Vec<f64> {
    let det = |w: f64| -> f64 {
        let w2 = w * w;
        // kGA·EI μ² + (kGA ρI + ρA EI) ω² μ + ρA ω² (ρI ω² - kGA) = 0, μ = λ²
        let (qa, qb, qc) = (kga * ei, (kga * rho_i + rho_a * ei) * w2, rho_a * w2 * (rho_i * w2 - kga));
        let disc = (qb * qb - 4.0 * qa * qc).sqrt();
        let (mu1, mu2) = ((-qb + disc) / (2.0 * qa), (-qb - disc) / (2.0 * qa));
        assert!(mu1 > 0.0 && mu2 < 0.0, "below the second spectrum");
        let (a, b) = (mu1.sqrt(), (-mu2).sqrt());
        let ra = (kga * a * a + rho_a * w2) / (kga * a);
        let qb_ = (rho_a * w2 - kga * b * b) / (kga * b);
        // basis: (v, v', ψ, ψ') as functions of x
        let basis = |x: f64| -> [[f64; 4]; 4] {
            let (ch, sh) = ((a * x).cosh(), (a * x).sinh());
            let (c, s) = ((b * x).cos(), (b * x).sin());
            [
                [ch, a * sh, ra * sh, ra * a * ch],
                [sh, a * ch, ra * ch, ra * a * sh],
                [c, -b * s, qb_ * s, qb_ * b * c],
                [s, b * c, -qb_ * c, qb_ * b * s],
            ]
        };
        let mut m = nalgebra::Matrix4::zeros();
        for (row, x) in [(0, 0.0), (2, L)] {
            let f = basis(x);
            for j in 0..4 {
                let [_, dv, psi, dpsi] = f[j];
                m[(row, j)] = ei * dpsi / ((a * L).cosh()); // moment, scaled to keep entries O(1)
                m[(row + 1, j)] = kga * (dv - psi) / ((a * L).cosh());
            }
        }
        m.determinant()
    };
    let mut roots = Vec::new();
    let mut w = 2.0 * PI * 50.0;
    let dw = 2.0 * PI * 2.0;
    let mut d0 = det(w);
    while roots.len() < count {
        let d1 = det(w + dw);
        if d0.signum() != d1.signum() {
            let (mut lo, mut hi) = (w, w + dw);
            for _ in 0..80 {
                let mid = 0.5 * (lo + hi);
                if det(mid).signum() == det(lo).signum() {
                    lo = mid;
                } else {
                    hi = mid;
                }
            }
            roots.push(0.5 * (lo + hi) / (2.0 * PI));
        }
        w += dw;
        d0 = d1;
    }
    roots
}

#[test]
fn timoshenko_free_free_beam() {
    // A stubby beam (semi-axes 25 x 20 mm over 0.36 m, shear coefficient 0.56, G/E = 0.23)
    // where shear and rotary inertia lower the third mode by >5 %. The 2-node element has a
    // constant shear strain per element, so frequencies converge as h² (not h⁴ as in
    // Euler–Bernoulli): we check the h² rate between 80 and 160 elements (error ratio 4 ± 0.3),
    // the 160-element error below 1.5e-4, and the Richardson extrapolation (4 f_h/2 - f_h)/3
    // against the exact roots to 2e-6 (what is left is the h⁴ term).
    let (a, b, k) = (0.025, 0.02, 0.56);
    let area = PI * a * b;
    let g = G_OVER_E * E;
    let coarse = BeamModel::from_sections(uniform(a, b, k, 81), [G_OVER_E, G_OVER_E], ModelOptions::default()).unwrap();
    let fine = BeamModel::from_sections(uniform(a, b, k, 161), [G_OVER_E, G_OVER_E], ModelOptions::default()).unwrap();
    for (fam, i) in [(Family::FML, PI * a * b.powi(3) / 4.0), (Family::FAP, PI * a.powi(3) * b / 4.0)] {
        let exact = timoshenko_free_free(E * i, k * g * area, RHO * area, RHO * i, 3);
        let (fc, ff) = (freqs(&coarse, fam, 3), freqs(&fine, fam, 3));
        for n in 0..3 {
            let (ec, ef) = (fc[n] / exact[n] - 1.0, ff[n] / exact[n] - 1.0);
            assert!(ef > 0.0 && ef < 1.5e-4, "{fam:?}-{}: FE {} vs exact {}: {ef:e}", n + 1, ff[n], exact[n]);
            assert!((ec / ef - 4.0).abs() < 0.3, "{fam:?}-{}: convergence ratio {}", n + 1, ec / ef);
            let extrapolated = (4.0 * ff[n] - fc[n]) / 3.0;
            assert!((extrapolated / exact[n] - 1.0).abs() < 2e-6, "{fam:?}-{}: extrapolated {extrapolated} vs {}", n + 1, exact[n]);
        }
        // and shear matters here: Euler–Bernoulli would be far off on the third mode
        let eb = 10.995_607_8f64.powi(2) / (2.0 * PI * L * L) * (E * i / (RHO * area)).sqrt();
        assert!(eb / exact[2] > 1.05, "test beam must be shear-sensitive");
    }
}

#[test]
fn torsion_and_axial_rods() {
    // Free-free rods: f_n = n/(2L) √(GK/(ρ Ip)) and n/(2L) √(E/ρ). Linear elements with
    // consistent mass converge as h² from above: 200 elements give ~(nπh/L)²/12 ≈ 2e-5 at n = 2.
    let (a, b) = (0.015, 0.011);
    let model = BeamModel::from_sections(uniform(a, b, 0.85, 201), [G_OVER_E, G_OVER_E], ModelOptions::default()).unwrap();
    let k = PI * a.powi(3) * b.powi(3) / (a * a + b * b);
    let ip = PI * a * b * (a * a + b * b) / 4.0;
    let ft = freqs(&model, Family::T, 2);
    let fl = freqs(&model, Family::L, 2);
    for n in 1..=2 {
        let t = n as f64 / (2.0 * L) * (G_OVER_E * E * k / (RHO * ip)).sqrt();
        let l = n as f64 / (2.0 * L) * (E / RHO).sqrt();
        assert!((ft[n - 1] / t - 1.0).abs() < 1e-4, "T-{n}: {} vs {t}", ft[n - 1]);
        assert!((fl[n - 1] / l - 1.0).abs() < 1e-4, "L-{n}: {} vs {l}", fl[n - 1]);
        assert!(ft[n - 1] >= t && fl[n - 1] >= l, "consistent mass bounds from above");
    }
}

#[test]
fn tibia_frequencies_converge_under_refinement() {
    // Each station interval split into 1, 2, 4, 8 elements: differences must shrink
    // (ratio > 3 per halving, h² to h⁴ convergence), and 1 element per interval (the seed's
    // mesh) must already be within 0.5 % of the finest on the seven measured modes.
    let s = tibiafmu::subject::default_subject();
    let v = s.materials.values();
    let base = BeamModel::build(&s, ModelOptions::default()).unwrap();
    let labels = ["FML-1", "FAP-1", "T-1", "FML-2", "FAP-2", "FML-3", "FAP-3"];
    let f_of = |n: usize| -> Vec<f64> {
        let m =
            BeamModel::from_sections(base.sections.clone(), [0.23, 0.23], ModelOptions { elements_per_segment: n, ..Default::default() })
                .unwrap();
        let modal = free_free(&m, &v).unwrap();
        labels.iter().map(|l| modal.by_label(l).unwrap().f_hz).collect()
    };
    let f: Vec<Vec<f64>> = [1, 2, 4, 8].iter().map(|&n| f_of(n)).collect();
    for (i, l) in labels.iter().enumerate() {
        let d1 = (f[0][i] - f[1][i]).abs();
        let d2 = (f[1][i] - f[2][i]).abs();
        let d3 = (f[2][i] - f[3][i]).abs();
        assert!(d2 < d1 / 3.0 && d3 < d2 / 3.0 + 1e-9 * f[3][i], "{l}: differences {d1} {d2} {d3}");
        assert!((f[0][i] / f[3][i] - 1.0).abs() < 5e-3, "{l}: coarse {} vs fine {}", f[0][i], f[3][i]);
    }
}
