//! The 2-node 12-DOF Timoshenko beam element (Przemieniecki 1968) of constant section.
//!
//! Each bending plane uses the exact static shape functions of a Timoshenko beam (cubic
//! deflection, quadratic section rotation coupled through the shear parameter), so the stiffness
//! is exact and the mass is consistent with it (translational and rotary inertia). Matrices are
//! formed by Gauss quadrature of those shape functions rather than typed-in coefficient tables.
//!
//! Local axes: e1 along the beam, e2 and e3 the principal axes. Local DOFs per node:
//! `u1 u2 u3 θ1 θ2 θ3`. Bending with deflection along e2 pairs with θ3 (`θ3 = du2/dx` in
//! Euler–Bernoulli), deflection along e3 with θ2 (`θ2 = -du3/dx`).

use nalgebra::{Matrix4, SMatrix, Vector4};

pub type Mat12 = SMatrix<f64, 12, 12>;

/// Section rigidities of one material in the element's principal axes.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Rigidities {
    /// Axial EA.
    pub ea: f64,
    /// Torsional GK.
    pub gk: f64,
    /// Bending rigidity for deflection along e2 (E·I33) and along e3 (E·I22).
    pub ei: [f64; 2],
    /// Shear rigidity k·G·A for deflection along e2 and e3; `None` = shear-rigid (Euler–Bernoulli).
    pub kga: Option<[f64; 2]>,
}

/// Inertia per unit length of one material.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Inertias {
    /// Mass per length ρA.
    pub rho_a: f64,
    /// Rotary inertia per length for bending with deflection along e2 (ρI33) and along e3 (ρI22).
    pub rho_i: [f64; 2],
    /// Polar inertia per length ρ(I22 + I33), for torsion.
    pub rho_ip: f64,
}

/// Shape functions of a Timoshenko beam bending in one plane: deflection v (cubic) and section
/// rotation ψ (quadratic), for nodal values (v1, ψ1, v2, ψ2). `c = 6 EI / kGA` couples them
/// (`ψ = v' + c a3` from the Euler–Lagrange equations); c = 0 is Euler–Bernoulli.
struct PlaneShape {
    /// Polynomial coefficients a0..a3 of v per nodal DOF (columns).
    a: Matrix4<f64>,
    c: f64,
}

impl PlaneShape {
    fn new(l: f64, c: f64) -> Self {
        // Rows: v(0), ψ(0), v(L), ψ(L) in terms of (a0, a1, a2, a3).
        let g = Matrix4::new(
            1.0,
            0.0,
            0.0,
            0.0, //
            0.0,
            1.0,
            0.0,
            c, //
            1.0,
            l,
            l * l,
            l * l * l, //
            0.0,
            1.0,
            2.0 * l,
            3.0 * l * l + c,
        );
        let a = g.try_inverse().expect("Timoshenko shape matrix is regular for L > 0");
        PlaneShape { a, c }
    }
    /// (v, v', ψ, ψ') per nodal DOF at x.
    fn eval(&self, x: f64) -> [Vector4<f64>; 4] {
        let pv = Vector4::new(1.0, x, x * x, x * x * x);
        let pdv = Vector4::new(0.0, 1.0, 2.0 * x, 3.0 * x * x);
        let ppsi = Vector4::new(0.0, 1.0, 2.0 * x, 3.0 * x * x + self.c);
        let pdpsi = Vector4::new(0.0, 0.0, 2.0, 6.0 * x);
        let t = self.a.transpose();
        [t * pv, t * pdv, t * ppsi, t * pdpsi]
    }
}

/// Gauss–Legendre points and weights on [0, 1], 4 points (exact to degree 7).
fn gauss4() -> [(f64, f64); 4] {
    let p = [(0.339_981_043_584_856, 0.652_145_154_862_546), (0.861_136_311_594_053, 0.347_854_845_137_454)];
    [(-p[1].0, p[1].1), (-p[0].0, p[0].1), (p[0].0, p[0].1), (p[1].0, p[1].1)].map(|(x, w)| ((x + 1.0) / 2.0, w / 2.0))
}

/// Stiffness and mass of one bending plane (4×4 in v1, ψ1, v2, ψ2).
///
/// `shape_c` is the shear coupling used for the shape functions of the mass matrix (the
/// element's structural material), so that non-structural mass moves with the bone.
pub fn plane_bending(l: f64, ei: f64, kga: Option<f64>, rho_a: f64, rho_i: f64, shape_c: f64) -> (Matrix4<f64>, Matrix4<f64>) {
    let mut k = Matrix4::zeros();
    if ei > 0.0 {
        let c = kga.map_or(0.0, |s| 6.0 * ei / s);
        let sh = PlaneShape::new(l, c);
        for (xi, w) in gauss4() {
            let [_, dv, psi, dpsi] = sh.eval(xi * l);
            let gamma = dv - psi;
            k += (ei * dpsi * dpsi.transpose()) * (w * l);
            if let Some(s) = kga {
                k += (s * gamma * gamma.transpose()) * (w * l);
            }
        }
    }
    let mut m = Matrix4::zeros();
    let sh = PlaneShape::new(l, shape_c);
    for (xi, w) in gauss4() {
        let [v, _, psi, _] = sh.eval(xi * l);
        m += (rho_a * v * v.transpose() + rho_i * psi * psi.transpose()) * (w * l);
    }
    (k, m)
}

/// Rows giving, at position `x` in an element of length `l`, the section-rotation gradient ψ'
/// (curvature) and the shear strain γ = v' − ψ of one bending plane as linear functions of the
/// plane's nodal values (v1, ψ1, v2, ψ2). `c = 6 EI/kGA` of the structural material (0 for
/// Euler–Bernoulli). These are the strain-displacement operator D of strain recovery.
pub fn plane_strain_rows(l: f64, c: f64, x: f64) -> (Vector4<f64>, Vector4<f64>) {
    let [_, dv, psi, dpsi] = PlaneShape::new(l, c).eval(x);
    (dpsi, dv - psi)
}

/// The parts of the element stiffness, kept apart for modal energy classification.
#[derive(Clone, Debug)]
pub struct StiffnessParts {
    pub axial: Mat12,
    pub torsion: Mat12,
    /// Bending with deflection along e2, and along e3.
    pub bending: [Mat12; 2],
}

impl StiffnessParts {
    pub fn total(&self) -> Mat12 {
        self.axial + self.torsion + self.bending[0] + self.bending[1]
    }
}

fn scatter2(m: &mut Mat12, dofs: [usize; 2], k: [[f64; 2]; 2]) {
    for i in 0..2 {
        for j in 0..2 {
            m[(dofs[i], dofs[j])] += k[i][j];
        }
    }
}

/// Places a plane-bending 4×4 into the 12×12 local matrix. Plane 0: (u2, θ3); plane 1: (u3, -θ2).
fn scatter_plane(m: &mut Mat12, plane: usize, k4: &Matrix4<f64>) {
    let (v, r, sign) = if plane == 0 { (1, 5, 1.0) } else { (2, 4, -1.0) };
    let dofs = [v, r, 6 + v, 6 + r];
    let signs = [1.0, sign, 1.0, sign];
    for i in 0..4 {
        for j in 0..4 {
            m[(dofs[i], dofs[j])] += signs[i] * signs[j] * k4[(i, j)];
        }
    }
}

/// Local stiffness (by parts) of one material's element.
pub fn local_stiffness(l: f64, r: &Rigidities) -> StiffnessParts {
    let mut axial = Mat12::zeros();
    let ka = r.ea / l;
    scatter2(&mut axial, [0, 6], [[ka, -ka], [-ka, ka]]);
    let mut torsion = Mat12::zeros();
    let kt = r.gk / l;
    scatter2(&mut torsion, [3, 9], [[kt, -kt], [-kt, kt]]);
    let mut bending = [Mat12::zeros(), Mat12::zeros()];
    for (p, b) in bending.iter_mut().enumerate() {
        let (k4, _) = plane_bending(l, r.ei[p], r.kga.map(|s| s[p]), 0.0, 0.0, 0.0);
        scatter_plane(b, p, &k4);
    }
    StiffnessParts { axial, torsion, bending }
}

/// Local consistent mass of one material's element. `shape_c` per plane as in [`plane_bending`].
pub fn local_mass(l: f64, i: &Inertias, shape_c: [f64; 2]) -> Mat12 {
    let mut m = Mat12::zeros();
    let ma = i.rho_a * l / 6.0;
    scatter2(&mut m, [0, 6], [[2.0 * ma, ma], [ma, 2.0 * ma]]);
    let mt = i.rho_ip * l / 6.0;
    scatter2(&mut m, [3, 9], [[2.0 * mt, mt], [mt, 2.0 * mt]]);
    for (p, &c) in shape_c.iter().enumerate() {
        let (_, m4) = plane_bending(l, 0.0, None, i.rho_a, i.rho_i[p], c);
        scatter_plane(&mut m, p, &m4);
    }
    m
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Przemieniecki's closed-form Timoshenko stiffness, v-ψ plane:
    /// EI/((1+Φ)L³) [[12, 6L, -12, 6L], [6L, (4+Φ)L², -6L, (2-Φ)L²], ...], Φ = 12EI/(kGA L²).
    fn przemieniecki_k(l: f64, ei: f64, kga: f64) -> Matrix4<f64> {
        let phi = 12.0 * ei / (kga * l * l);
        let f = ei / ((1.0 + phi) * l.powi(3));
        Matrix4::new(
            12.0,
            6.0 * l,
            -12.0,
            6.0 * l,
            6.0 * l,
            (4.0 + phi) * l * l,
            -6.0 * l,
            (2.0 - phi) * l * l,
            -12.0,
            -6.0 * l,
            12.0,
            -6.0 * l,
            6.0 * l,
            (2.0 - phi) * l * l,
            -6.0 * l,
            (4.0 + phi) * l * l,
        ) * f
    }

    #[test]
    fn stiffness_matches_przemieniecki() {
        let (l, ei, kga) = (0.01, 300.0, 2.0e6);
        let (k, _) = plane_bending(l, ei, Some(kga), 0.0, 0.0, 0.0);
        let r = przemieniecki_k(l, ei, kga);
        // Gauss quadrature is exact for these polynomials: agreement to round-off.
        assert!((k - r).norm() < 1e-10 * r.norm(), "{k}\n{r}");
    }

    #[test]
    fn euler_bernoulli_consistent_mass() {
        // Φ = 0, no rotary inertia: the classical cubic-Hermite mass ρAL/420 [156, 22L, 54, -13L; ...].
        let (l, ra) = (0.3, 2.0);
        let (_, m) = plane_bending(l, 0.0, None, ra, 0.0, 0.0);
        let f = ra * l / 420.0;
        let r = Matrix4::new(
            156.0,
            22.0 * l,
            54.0,
            -13.0 * l,
            22.0 * l,
            4.0 * l * l,
            13.0 * l,
            -3.0 * l * l,
            54.0,
            13.0 * l,
            156.0,
            -22.0 * l,
            -13.0 * l,
            -3.0 * l * l,
            -22.0 * l,
            4.0 * l * l,
        ) * f;
        assert!((m - r).norm() < 1e-12 * r.norm());
    }

    #[test]
    fn timoshenko_mass_matches_przemieniecki_translational_terms() {
        // Przemieniecki (1968) eq. 11.41: m11 = ρAL (13/35 + 7Φ/10 + Φ²/3)/(1+Φ)².
        let (l, ei, kga, ra) = (0.02, 250.0, 1.0e6, 1.0);
        let c = 6.0 * ei / kga;
        let phi = 2.0 * c / (l * l);
        let (_, m) = plane_bending(l, 0.0, None, ra, 0.0, c);
        let m11 = ra * l * (13.0 / 35.0 + 0.7 * phi + phi * phi / 3.0) / (1.0 + phi).powi(2);
        let m13 = ra * l * (9.0 / 70.0 + 0.3 * phi + phi * phi / 6.0) / (1.0 + phi).powi(2);
        assert!((m[(0, 0)] / m11 - 1.0).abs() < 1e-12);
        assert!((m[(0, 2)] / m13 - 1.0).abs() < 1e-12);
        // Rotary part: ρI/((1+Φ)²L) · 6/5 for the v-v term.
        let ri = 3.0;
        let (_, mr) = plane_bending(l, 0.0, None, 0.0, ri, c);
        assert!((mr[(0, 0)] / (ri / ((1.0 + phi).powi(2) * l) * 1.2) - 1.0).abs() < 1e-12);
    }

    #[test]
    fn rigid_motions_carry_no_strain_energy() {
        // A rigid rotation θ3 about e3: u2 = θ x, θ3 = θ at both nodes.
        let r = Rigidities { ea: 1e6, gk: 1e2, ei: [3e2, 2e2], kga: Some([1e6, 8e5]) };
        let k = local_stiffness(0.02, &r).total();
        let mut u = nalgebra::SVector::<f64, 12>::zeros();
        u[5] = 1.0;
        u[11] = 1.0;
        u[7] = 0.02;
        assert!((k * u).norm() < 1e-9 * k.norm());
        let mut w = nalgebra::SVector::<f64, 12>::zeros();
        w[4] = 1.0;
        w[10] = 1.0;
        w[8] = -0.02; // rotation about e2 moves e1 toward -e3
        assert!((k * w).norm() < 1e-9 * k.norm());
    }
}
