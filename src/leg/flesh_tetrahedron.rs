//! Linear 4-node constant-strain tetrahedron (CST) for the viscoelastic leg.
//!
//! The flesh of seed 001's leg obeys (Johnson's form)
//!
//! ```text
//! σ = Y_d · dev(ε) + (Y_h / 3) · tr(ε) · I        (elastic: Y_d = 2G, Y_h = 3K)
//! ```
//!
//! so the element stiffness is returned as two geometric arrays at unit moduli,
//! `K_e = Y_d · k_dev + Y_h · k_hyd`, which lets the viscoelastic law scale the
//! deviatoric and hydrostatic parts independently without re-integrating.
//!
//! The geometry (shape-function gradients, B, consistent mass, the refusal of bad tets) is the
//! solid element's ([`crate::solid::gradients`]): DOF order `x0 y0 z0 … x3 y3 z3`, Voigt order
//! `(xx, yy, zz, yz, zx, xy)` with *engineering* shear strains (γ = 2ε), so the strain energy
//! density is `½ εᵀ D ε` with
//!
//! ```text
//! D_dev = [ 2/3 −1/3 −1/3 ]            D_hyd = (1/3)·ones(3×3) ⊕ 0
//!         [−1/3  2/3 −1/3 ] ⊕ ½·I₃
//!         [−1/3 −1/3  2/3 ]
//! ```
//!
//! (shear: σ_yz = Y_d ε_yz = Y_d γ_yz / 2, hence the ½).

use nalgebra::SMatrix;

use crate::solid::{b_matrix, gradients, mass, Mat12, TetError};

type Mat6 = SMatrix<f64, 6, 6>;

/// Geometric arrays of one tetrahedron, all at unit modulus / unit density.
#[derive(Debug, Clone, PartialEq)]
pub struct TetArrays {
    /// `V Bᵀ D_dev B`: multiply by `Y_d` (= 2G elastically).
    pub k_dev: Mat12,
    /// `V Bᵀ D_hyd B`: multiply by `Y_h` (= 3K elastically).
    pub k_hyd: Mat12,
    /// Consistent mass at unit density: `(V/20)(1 + δ_ij)` per direction.
    pub mass: Mat12,
    /// Volume (positive).
    pub volume: f64,
}

/// Arrays of one tetrahedron with vertices `p[0..4]`, positively oriented:
/// `(p1−p0)·((p2−p0)×(p3−p0)) > 0`.
pub fn tetrahedron(p: [[f64; 3]; 4]) -> Result<TetArrays, TetError> {
    let (grad, volume) = gradients(&p)?;
    let b = b_matrix(&grad);
    let (d_dev, d_hyd) = unit_moduli();
    let k_dev = (b.transpose() * d_dev * b) * volume;
    let k_hyd = (b.transpose() * d_hyd * b) * volume;
    Ok(TetArrays { k_dev, k_hyd, mass: mass(volume, 1.0), volume })
}

/// `(D_dev, D_hyd)` at `Y_d = Y_h = 1` in engineering-shear Voigt form.
fn unit_moduli() -> (Mat6, Mat6) {
    let mut d_dev = Mat6::zeros();
    let mut d_hyd = Mat6::zeros();
    for r in 0..3 {
        for c in 0..3 {
            d_dev[(r, c)] = if r == c { 2.0 / 3.0 } else { -1.0 / 3.0 };
            d_hyd[(r, c)] = 1.0 / 3.0;
        }
        d_dev[(r + 3, r + 3)] = 0.5;
    }
    (d_dev, d_hyd)
}

/// Splits a hexahedron into 5 tetrahedra (local vertex indices 0..8).
///
/// Vertex convention (the usual trilinear-brick one): 0,1,2,3 is the bottom face,
/// counter-clockwise when seen from above (i.e. from the top face), and 4,5,6,7
/// sit above 0,1,2,3. On the unit cube: 0=(0,0,0) 1=(1,0,0) 2=(1,1,0) 3=(0,1,0),
/// 4=(0,0,1) 5=(1,0,1) 6=(1,1,1) 7=(0,1,1). A hex is non-inverted when this
/// numbering is right-handed (positive trilinear Jacobian).
///
/// The split is four corner tets plus one central tet. `parity == false` puts the
/// central tet on {1,3,4,6} (corners cut off at 0,2,5,7); `parity == true` is the
/// mirror image, central tet on {0,2,5,7}. Every face diagonal joins the two
/// face vertices belonging to the central tet, so for a structured mesh use
/// `parity = (i + j + k) % 2 == 1` for hex (i, j, k): neighbours then alternate
/// and the diagonals on shared faces coincide (conforming mesh).
///
/// Each quadruple is positively oriented for a non-inverted (convex) hex.
pub fn hex_to_tets(parity: bool) -> [[usize; 4]; 5] {
    if !parity {
        [[0, 1, 3, 4], [2, 3, 1, 6], [5, 4, 6, 1], [7, 6, 4, 3], [1, 3, 4, 6]]
    } else {
        // Mirror x → 1−x (0↔1, 2↔3, 4↔5, 6↔7), last two swapped to restore orientation.
        [[1, 0, 5, 2], [3, 2, 7, 0], [4, 5, 0, 7], [6, 7, 2, 5], [0, 2, 7, 5]]
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::{Matrix3, SVector, Vector3};

    type Vec12 = SVector<f64, 12>;

    /// Tiny deterministic xorshift so the tests need no extra crate.
    struct Rng(u64);
    impl Rng {
        fn next(&mut self) -> f64 {
            self.0 ^= self.0 << 13;
            self.0 ^= self.0 >> 7;
            self.0 ^= self.0 << 17;
            (self.0 >> 11) as f64 / (1u64 << 53) as f64 * 2.0 - 1.0 // in [−1, 1)
        }
    }

    /// Random positively oriented, reasonably shaped tet (perturbed corner tet,
    /// ~7 cm, near the origin). Kept near the origin on purpose: u = E·x at
    /// |x| ≫ h is mostly a rigid translation, and the cancellation inflates the
    /// energy round-off by ~(|x|/h)² (offset 3 m gave 1.3e-12, an artefact of
    /// the test, not of the element).
    fn random_tet(rng: &mut Rng) -> [[f64; 3]; 4] {
        let base = [[0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]];
        let off = [rng.next() * 0.1, rng.next() * 0.1, rng.next() * 0.1];
        base.map(|q| [0, 1, 2].map(|d| 0.07 * (q[d] + 0.3 * rng.next()) + off[d]))
    }

    fn nodal(p: &[[f64; 3]; 4], f: impl Fn(Vector3<f64>) -> Vector3<f64>) -> Vec12 {
        let mut u = Vec12::zeros();
        for (a, q) in p.iter().enumerate() {
            let ua = f(Vector3::from(*q));
            u.fixed_rows_mut::<3>(3 * a).copy_from(&ua);
        }
        u
    }

    fn random_sym(rng: &mut Rng) -> Matrix3<f64> {
        let a = Matrix3::from_fn(|_, _| rng.next());
        (a + a.transpose()) * 0.5
    }

    /// σ from the seed-001 law, and ε:σ.
    fn energy_density(e: &Matrix3<f64>, yd: f64, yh: f64) -> f64 {
        let tr = e.trace();
        let dev = e - Matrix3::identity() * (tr / 3.0);
        let sigma = dev * yd + Matrix3::identity() * (yh / 3.0 * tr);
        0.5 * e.component_mul(&sigma).sum()
    }

    fn energy(k: &Mat12, u: &Vec12) -> f64 {
        0.5 * (u.transpose() * k * u)[(0, 0)]
    }

    /// Rigid translations and infinitesimal rotations are exactly strain-free, so
    /// K·u vanishes up to round-off: tolerance 1e-12 relative to ‖K‖‖u‖.
    #[test]
    fn rigid_body_modes_are_in_the_null_space() {
        let mut rng = Rng(0x9E3779B97F4A7C15);
        let p = random_tet(&mut rng);
        let t = tetrahedron(p).unwrap();
        let mut worst: f64 = 0.0;
        for d in 0..3 {
            let mut e = Vector3::zeros();
            e[d] = 1.0;
            let trans = nodal(&p, |_| e);
            let theta = e * 1e-3;
            let rot = nodal(&p, |x| theta.cross(&x));
            for u in [trans, rot] {
                for k in [&t.k_dev, &t.k_hyd] {
                    let rel = (k * u).norm() / (k.norm() * u.norm());
                    worst = worst.max(rel);
                }
            }
        }
        println!("rigid body: worst relative |K u| = {worst:e}");
        assert!(worst < 1e-12, "{worst:e}");
    }

    /// A linear field u = E x is represented exactly by a CST, so the element
    /// energy must equal V·½ε:σ to round-off: 1e-12 relative.
    #[test]
    fn patch_test_uniform_strain_energy() {
        let mut rng = Rng(12345);
        let mut worst: f64 = 0.0;
        for _ in 0..20 {
            let p = random_tet(&mut rng);
            let t = tetrahedron(p).unwrap();
            let e = random_sym(&mut rng);
            let (yd, yh) = (1.0 + rng.next().abs() * 10.0, 1.0 + rng.next().abs() * 10.0);
            let u = nodal(&p, |x| e * x);
            let k = t.k_dev * yd + t.k_hyd * yh;
            let want = t.volume * energy_density(&e, yd, yh);
            worst = worst.max((energy(&k, &u) - want).abs() / want.abs());
        }
        println!("patch test: worst relative energy error = {worst:e}");
        assert!(worst < 1e-12, "{worst:e}");
    }

    /// With Y_d = 2G and Y_h = 3K the split must reproduce the textbook Lamé CST
    /// (same B, different D assembly): 1e-12 relative to ‖K‖.
    #[test]
    fn elastic_equivalence_with_lame_stiffness() {
        let (young, nu) = (1.0, 0.3);
        let lambda = young * nu / ((1.0 + nu) * (1.0 - 2.0 * nu));
        let g = young / (2.0 * (1.0 + nu));
        let bulk = lambda + 2.0 * g / 3.0;
        let mut rng = Rng(777);
        let p = random_tet(&mut rng);
        let t = tetrahedron(p).unwrap();
        let split = t.k_dev * (2.0 * g) + t.k_hyd * (3.0 * bulk);

        // Independent reference: ∇N_i from the opposite face normal, N_i = (x−a)·n / (v_i−a)·n.
        let v = p.map(Vector3::from);
        let six_v = (v[1] - v[0]).dot(&(v[2] - v[0]).cross(&(v[3] - v[0])));
        let mut grad = [Vector3::zeros(); 4];
        for i in 0..4 {
            let (a, b, c) = (v[(i + 1) % 4], v[(i + 2) % 4], v[(i + 3) % 4]);
            let n = (b - a).cross(&(c - a));
            grad[i] = n / (v[i] - a).dot(&n);
        }
        let b = b_matrix(&grad);
        let mut d = Mat6::zeros();
        for r in 0..3 {
            for c in 0..3 {
                d[(r, c)] = lambda + if r == c { 2.0 * g } else { 0.0 };
            }
            d[(r + 3, r + 3)] = g;
        }
        let reference = b.transpose() * d * b * (six_v / 6.0);
        let rel = (split - reference).norm() / reference.norm();
        println!("elastic equivalence: relative ‖K_split − K_Lamé‖ = {rel:e}");
        assert!(rel < 1e-12, "{rel:e}");
    }

    /// dev(e·I) = 0 and tr(shear) = 0 exactly, so the "wrong" array must hold
    /// only round-off energy: 1e-12 relative to the energy in the other array.
    #[test]
    fn volumetric_and_shear_strains_decouple() {
        let mut rng = Rng(4242);
        let p = random_tet(&mut rng);
        let t = tetrahedron(p).unwrap();
        let vol = nodal(&p, |x| x * 0.01);
        let mut s = random_sym(&mut rng);
        s -= Matrix3::identity() * (s.trace() / 3.0);
        let shear = nodal(&p, |x| s * x);
        let r_vol = energy(&t.k_dev, &vol).abs() / energy(&t.k_hyd, &vol);
        let r_shear = energy(&t.k_hyd, &shear).abs() / energy(&t.k_dev, &shear);
        println!("decoupling: dev energy of volumetric = {r_vol:e}, hyd energy of shear = {r_shear:e}");
        assert!(r_vol < 1e-12 && r_shear < 1e-12, "{r_vol:e} {r_shear:e}");
    }

    /// Consistent mass integrates ρ=1 exactly: Σ M_xx = V and vᵀMv = V for a
    /// unit translation v (kinetic energy ½vᵀMv = V/2). 1e-14 relative (a few ulps
    /// over 16 summands).
    #[test]
    fn mass_totals() {
        let mut rng = Rng(99);
        let p = random_tet(&mut rng);
        let t = tetrahedron(p).unwrap();
        let mut total = 0.0;
        for a in 0..4 {
            for c in 0..4 {
                total += t.mass[(3 * a, 3 * c)];
            }
        }
        let mut worst = ((total - t.volume) / t.volume).abs();
        for d in 0..3 {
            let mut e = Vector3::zeros();
            e[d] = 1.0;
            let v = nodal(&p, |_| e);
            let two_ke = (v.transpose() * t.mass * v)[(0, 0)];
            worst = worst.max(((two_ke - t.volume) / t.volume).abs());
        }
        println!("mass: worst relative error = {worst:e}");
        assert!(worst < 1e-14, "{worst:e}");
        assert_eq!(t.mass, t.mass.transpose());
    }

    const CUBE: [[f64; 3]; 8] = [
        [0.0, 0.0, 0.0],
        [1.0, 0.0, 0.0],
        [1.0, 1.0, 0.0],
        [0.0, 1.0, 0.0],
        [0.0, 0.0, 1.0],
        [1.0, 0.0, 1.0],
        [1.0, 1.0, 1.0],
        [0.0, 1.0, 1.0],
    ];

    /// Outward faces of the hex, each as (a, b, c, d) counter-clockwise from outside.
    const FACES: [[usize; 4]; 6] = [[0, 3, 2, 1], [4, 5, 6, 7], [0, 1, 5, 4], [1, 2, 6, 5], [2, 3, 7, 6], [3, 0, 4, 7]];

    /// Hex volume by the divergence theorem, V = Σ_tri (1/6) a·(b×c), with each
    /// (possibly warped) face split along the diagonal documented for `parity`:
    /// the one joining the face's two central-tet vertices. Independent of the
    /// tet list itself.
    fn hex_volume(x: &[[f64; 3]; 8], parity: bool) -> f64 {
        let central: [usize; 4] = if parity { [0, 2, 5, 7] } else { [1, 3, 4, 6] };
        let v = x.map(Vector3::from);
        let mut vol = 0.0;
        for f in FACES {
            // Rotate the quad so the diagonal runs f[0]–f[2] through central vertices.
            let s = if central.contains(&f[0]) { 0 } else { 1 };
            let q = [f[s], f[(s + 1) % 4], f[(s + 2) % 4], f[(s + 3) % 4]];
            for (a, b, c) in [(q[0], q[1], q[2]), (q[0], q[2], q[3])] {
                vol += v[a].dot(&v[b].cross(&v[c])) / 6.0;
            }
        }
        vol
    }

    fn tet_volumes(x: &[[f64; 3]; 8], parity: bool) -> Vec<f64> {
        hex_to_tets(parity).iter().map(|t| tetrahedron(t.map(|i| x[i])).expect("valid tet").volume).collect()
    }

    /// Volumes: cube exactly 1; an oblique frustum (planar faces, not affine to a
    /// cube) exactly 3.5; a randomly warped hex against the divergence theorem.
    /// 1e-13 relative (sums of a handful of products).
    #[test]
    fn hex_split_volumes() {
        // Oblique frustum: bottom 2×2 at z=0, top = midpoints toward apex (1.4,0.6,3).
        let apex = [1.4, 0.6, 3.0];
        let mut frustum = [[0.0; 3]; 8];
        for i in 0..4 {
            frustum[i] = CUBE[i].map(|c| 2.0 * c);
            frustum[i + 4] = [0, 1, 2].map(|d| 0.5 * (frustum[i][d] + apex[d]));
        }
        let mut rng = Rng(2024);
        let warped = CUBE.map(|q| q.map(|c| c + 0.15 * rng.next()));
        let mut worst: f64 = 0.0;
        for parity in [false, true] {
            for (x, exact) in [(CUBE, Some(1.0)), (frustum, Some(3.5)), (warped, None)] {
                let vols = tet_volumes(&x, parity);
                assert!(vols.iter().all(|&v| v > 0.0), "{vols:?}");
                let want = hex_volume(&x, parity);
                if let Some(e) = exact {
                    worst = worst.max(((want - e) / e).abs());
                }
                let sum: f64 = vols.iter().sum();
                worst = worst.max(((sum - want) / want).abs());
            }
        }
        println!("hex split: worst relative volume error = {worst:e}");
        assert!(worst < 1e-13, "{worst:e}");
    }

    /// Boundary triangles (tet faces lying in `plane` of axis `d`) as sorted
    /// global coordinates, for comparing the two sides of a shared face exactly.
    fn face_triangles(shift: [f64; 3], parity: bool, d: usize, plane: f64) -> Vec<Vec<[i64; 3]>> {
        let mut tris = Vec::new();
        for t in hex_to_tets(parity) {
            for skip in 0..4 {
                let mut tri: Vec<[i64; 3]> =
                    (0..4).filter(|&k| k != skip).map(|k| [0, 1, 2].map(|c| (CUBE[t[k]][c] + shift[c]) as i64)).collect();
                if tri.iter().all(|q| q[d] == plane as i64) {
                    tri.sort();
                    tris.push(tri);
                }
            }
        }
        tris.sort();
        tris
    }

    /// Neighbouring cubes along x, y and z with parities (i+j+k)%2 must triangulate
    /// their common face identically (exact integer comparison).
    #[test]
    fn adjacent_hexes_share_face_diagonals() {
        for d in 0..3 {
            let mut shift = [0.0; 3];
            shift[d] = 1.0;
            for p0 in [false, true] {
                let left = face_triangles([0.0; 3], p0, d, 1.0);
                let right = face_triangles(shift, !p0, d, 1.0);
                assert_eq!(left.len(), 2);
                assert_eq!(left, right, "axis {d}, parity {p0}");
                // Same parity would NOT conform: the check has teeth.
                assert_ne!(left, face_triangles(shift, p0, d, 1.0));
            }
        }
    }

    #[test]
    fn bad_tets_are_refused() {
        let flat = [[0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.3, 0.3, 0.0]];
        assert!(matches!(tetrahedron(flat), Err(TetError::Degenerate(_))));
        let inverted = [[0.0, 0.0, 0.0], [0.0, 1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, 1.0]];
        assert_eq!(tetrahedron(inverted), Err(TetError::Inverted(-1.0 / 6.0)));
        let nan = [[f64::NAN, 0.0, 0.0], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]];
        assert_eq!(tetrahedron(nan), Err(TetError::NotFinite));
    }
}
