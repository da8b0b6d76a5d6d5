//! The bones of seed 001's leg: 8-DOF beams bending in two planes (seed Appendix I), Hermite
//! cubics per plane, the second moments and the mass per length linear along the element.
//! Node DOFs `[u_x, u_x', u_z, u_z']`; no axial or torsional DOFs (the seed's beams carry
//! none).

/// Second derivatives of the four Hermite cubics `[N1, N2, N3, N4]''` at `xi` = s / l of an
/// element of length `l` (DOFs `[u0, u0', u1, u1']`): the curvature per unit DOF.
pub fn curvatures(l: f64, xi: f64) -> [f64; 4] {
    [(-6.0 + 12.0 * xi) / (l * l), (-4.0 + 6.0 * xi) / l, (6.0 - 12.0 * xi) / (l * l), (-2.0 + 6.0 * xi) / l]
}

/// 8-DOF bending element (seed Appendix I) at unit E: stiffness and mass, DOFs
/// `[u_x0, u_x0', u_z0, u_z0', u_x1, u_x1', u_z1, u_z1']`, I and ρA linear along the element.
pub fn bending_element(l: f64, i0: [f64; 3], i1: [f64; 3], mu0: f64, mu1: f64) -> ([[f64; 8]; 8], [[f64; 8]; 8]) {
    // Gauss-Legendre, 4 points: exact for the mass (degree 7) and the stiffness (degree 3)
    let g = [(-0.861_136_311_594_052_6, 0.347_854_845_137_453_9), (-0.339_981_043_584_856_3, 0.652_145_154_862_546_1)];
    let pts: Vec<(f64, f64)> = g.iter().flat_map(|&(x, w)| [((1.0 + x) / 2.0, w / 2.0), ((1.0 - x) / 2.0, w / 2.0)]).collect();
    let (xi, zi) = ([0usize, 1, 4, 5], [2usize, 3, 6, 7]);
    let mut k = [[0.0; 8]; 8];
    let mut m = [[0.0; 8]; 8];
    for (e, w) in pts {
        let n = [
            1.0 - 3.0 * e * e + 2.0 * e.powi(3),
            l * (e - 2.0 * e * e + e.powi(3)),
            3.0 * e * e - 2.0 * e.powi(3),
            l * (e.powi(3) - e * e),
        ];
        let d2 = curvatures(l, e);
        let ii: Vec<f64> = (0..3).map(|c| i0[c] + e * (i1[c] - i0[c])).collect();
        let mu = mu0 + e * (mu1 - mu0);
        for a in 0..4 {
            for b in 0..4 {
                let kk = w * l * d2[a] * d2[b];
                k[xi[a]][xi[b]] += kk * ii[0];
                k[zi[a]][zi[b]] += kk * ii[1];
                k[xi[a]][zi[b]] += kk * ii[2];
                k[zi[a]][xi[b]] += kk * ii[2];
                let mm = w * l * mu * n[a] * n[b];
                m[xi[a]][xi[b]] += mm;
                m[zi[a]][zi[b]] += mm;
            }
        }
    }
    (k, m)
}
