//! Linear 4-node tetrahedron with a general (anisotropic) elasticity matrix, for the solid
//! tibia: `K_e = V Bᵀ D B`, consistent mass `ρ V/20 (1 + δ_ij)` per direction.
//!
//! The strain is constant in the element, so a gauge reads the strain of the tet that holds
//! it. DOF order `x0 y0 z0 … x3 y3 z3`, Voigt `(xx, yy, zz, yz, zx, xy)`, engineering shears.

use nalgebra::{Matrix3, Matrix6, SMatrix, Vector3};

/// 12×12 element array (4 nodes × 3 DOF).
pub type Mat12 = SMatrix<f64, 12, 12>;
pub type Mat6x12 = SMatrix<f64, 6, 12>;

/// Why a tetrahedron was refused.
#[derive(Debug, thiserror::Error, PartialEq)]
pub enum TetError {
    /// |signed volume| is negligible against the cube of the longest edge.
    #[error("degenerate tetrahedron (signed volume {0:e})")]
    Degenerate(f64),
    /// Negative orientation; carries the signed volume.
    #[error("inverted tetrahedron (signed volume {0:e})")]
    Inverted(f64),
    /// A vertex coordinate is NaN or infinite.
    #[error("non-finite vertex coordinate")]
    NotFinite,
}

/// Relative threshold on `6V / L³` below which a tet counts as flat: well above
/// round-off (~1e-16) yet far below any usable mesh element.
const DEGENERATE_RTOL: f64 = 1e-12;

/// Signed volume ×6: `(p1−p0)·((p2−p0)×(p3−p0))`.
pub fn vol6(p: &[[f64; 3]; 4]) -> f64 {
    let v = p.map(Vector3::from);
    (v[1] - v[0]).dot(&(v[2] - v[0]).cross(&(v[3] - v[0])))
}

/// Shape-function gradients (rows) and volume of a positively oriented tet:
/// `(p1−p0)·((p2−p0)×(p3−p0)) > 0`.
pub fn gradients(p: &[[f64; 3]; 4]) -> Result<([Vector3<f64>; 4], f64), TetError> {
    if p.iter().flatten().any(|c| !c.is_finite()) {
        return Err(TetError::NotFinite);
    }
    let v = p.map(Vector3::from);
    // x = p0 + J ξ with ξ = (N1, N2, N3): columns of J are the edges from p0.
    let j = Matrix3::from_columns(&[v[1] - v[0], v[2] - v[0], v[3] - v[0]]);
    let det = j.determinant();
    let volume = det / 6.0;
    let mut l_max: f64 = 0.0;
    for a in 0..4 {
        for b in a + 1..4 {
            l_max = l_max.max((v[a] - v[b]).norm());
        }
    }
    if det.abs() <= DEGENERATE_RTOL * l_max.powi(3) {
        return Err(TetError::Degenerate(volume));
    }
    if det < 0.0 {
        return Err(TetError::Inverted(volume));
    }
    // ξ = J⁻¹ (x − p0), so ∇N_i (i = 1..3) are the rows of J⁻¹ and ∇N_0 = −Σ.
    let ji = j.try_inverse().ok_or(TetError::Degenerate(volume))?;
    let g1 = ji.row(0).transpose();
    let g2 = ji.row(1).transpose();
    let g3 = ji.row(2).transpose();
    Ok(([-(g1 + g2 + g3), g1, g2, g3], volume))
}

/// Strain-displacement matrix `ε = B u_e`.
pub fn b_matrix(g: &[Vector3<f64>; 4]) -> Mat6x12 {
    let mut b = Mat6x12::zeros();
    for (a, ga) in g.iter().enumerate() {
        let c = 3 * a;
        b[(0, c)] = ga.x;
        b[(1, c + 1)] = ga.y;
        b[(2, c + 2)] = ga.z;
        b[(3, c + 1)] = ga.z;
        b[(3, c + 2)] = ga.y;
        b[(4, c)] = ga.z;
        b[(4, c + 2)] = ga.x;
        b[(5, c)] = ga.y;
        b[(5, c + 1)] = ga.x;
    }
    b
}

/// Stiffness `V Bᵀ D B` of a positively oriented tet.
pub fn stiffness(p: &[[f64; 3]; 4], d: &Matrix6<f64>) -> Result<Mat12, TetError> {
    let (g, vol) = gradients(p)?;
    let b = b_matrix(&g);
    let k = b.transpose() * d * b * vol;
    Ok((k + k.transpose()) * 0.5)
}

/// Consistent mass at density `rho`.
pub fn mass(volume: f64, rho: f64) -> Mat12 {
    let mut m = Mat12::zeros();
    for a in 0..4 {
        for b in 0..4 {
            let v = rho * volume / 20.0 * if a == b { 2.0 } else { 1.0 };
            for k in 0..3 {
                m[(3 * a + k, 3 * b + k)] = v;
            }
        }
    }
    m
}

/// Strain tensor (symmetric 3×3, tensor shears) from the Voigt vector.
pub fn strain_tensor(e: &[f64; 6]) -> Matrix3<f64> {
    Matrix3::new(e[0], 0.5 * e[5], 0.5 * e[4], 0.5 * e[5], e[1], 0.5 * e[3], 0.5 * e[4], 0.5 * e[3], e[2])
}

/// Barycentric coordinates of `x` in the tet.
pub fn barycentric(p: &[[f64; 3]; 4], x: [f64; 3]) -> [f64; 4] {
    let v = p.map(Vector3::from);
    let j = Matrix3::from_columns(&[v[1] - v[0], v[2] - v[0], v[3] - v[0]]);
    match j.try_inverse() {
        Some(ji) => {
            let xi = ji * (Vector3::from(x) - v[0]);
            [1.0 - xi.x - xi.y - xi.z, xi.x, xi.y, xi.z]
        }
        None => [f64::NAN; 4],
    }
}
