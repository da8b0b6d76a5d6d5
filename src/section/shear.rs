//! Timoshenko shear stiffness of a (composite) cross-section: Saint-Venant flexure by 2D FE.
//!
//! Why: Cowper's hollow-circle formula (seed 000 eq. 7) stands every section in for a circular
//! tube of equal area and polar moment. The tibia's cortex is a thin, triangular, eccentric shell,
//! and at the metaphyses it holds a soft cancellous core. The flexure problem solved on the actual
//! contours gives the shear stiffness per principal direction and, for the composite section, what
//! the core adds.
//!
//! The problem (beam axis normal to the section, section coordinates r = [x, z] measured from the
//! modulus-weighted centroid). With a shear force V goes a bending stress σ = E (c·r) that grows
//! along the axis at the rate c = D⁻¹V, with D = ∫ E r rᵀ dA. Saint-Venant's semi-inverse solution
//! keeps the in-plane stresses zero. The lateral Poisson strains −ν σ/E need an in-plane
//! displacement, and its axial derivative f = −ν [(c·r) r − ½|r|² c] enters the transverse shear
//! strains. The warping W(r) supplies the rest: γ = ∇W + f, τ = G γ, with
//!
//! div(G (∇W + f)) + E (c·r) = 0 in the section,   G (∇W + f)·n = 0 on free contours.
//!
//! Weak form: ∫ G ∇W·∇v dA = ∫ E (c·r) v dA − ∫ G f·∇v dA for all v, with W fixed up to a
//! constant (one node is pinned). The load integrates to zero because r is taken from the
//! modulus-weighted centroid. Displacement continuity across a material interface is built in,
//! and traction continuity is natural. With one ν in all materials (the default subject) the
//! Poisson fields match at interfaces and the solution is exact. With different ν they do not,
//! and each material keeps its own f (the usual approximation).
//!
//! Two definitions of the shear coefficient are offered; the closed forms checked against must
//! use the same one.
//! - **Cowper (1966)**, homogeneous sections: the mean shear strain is the mean transverse
//!   displacement's slope plus the section rotation Ψ = ∫ u s dA / I (s the coordinate along the
//!   shear). This gives k = (E/G) I² / (A ∫ W s dA + ν/2 · I (I⊥ − I)) for shear along a
//!   principal axis. Its closed forms are the circle 6(1+ν)/(7+6ν), the hollow circle (the
//!   formula of seed 000 eq. 7), the thin tube 2(1+ν)/(4+3ν) and the rectangle
//!   10(1+ν)/(12+11ν). Seed 000 and the beam use this definition.
//! - **Energy**: the shear strain energy per unit length is ½ Vᵀ F V with F = D⁻¹ H D⁻¹ and
//!   H_ij = ∫ G γ_i·γ_j dA (γ_i the strain for c = e_i). The shear stiffness matrix is S = F⁻¹,
//!   and k = S_dd / (G A). This definition extends to composite sections. Its closed forms are the
//!   circle 6(1+ν)²/(7+12ν+4ν²) and the thin tube 1/2.
//!
//! Linear triangles: the energy converges as h², and so does k.

use super::mesh::{self, shape_gradients, Skyline, Triangles};
use crate::polygon::Polygon;

/// The axial elastic constants of one material, as the flexure problem sees them: longitudinal
/// Young's modulus E, longitudinal shear modulus G, and longitudinal Poisson ratio ν (isotropic
/// or transversely isotropic about the beam axis; the in-plane constants do not enter).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Elastic {
    pub e: f64,
    pub g: f64,
    pub nu: f64,
}

impl Elastic {
    /// An isotropic material: G = E / (2(1 + ν)).
    pub fn isotropic(e: f64, nu: f64) -> Self {
        Elastic { e, g: e / (2.0 * (1.0 + nu)), nu }
    }
}

/// Why a shear analysis failed.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
pub enum ShearError {
    #[error("target edge length must be positive and finite, got {0}")]
    InvalidTargetEdge(f64),
    #[error("triangulation failed: {0}")]
    MeshFailed(String),
    #[error("linear solve failed: {0}")]
    SolveFailed(String),
}

/// Linear triangles over a section, each tagged with a material index.
#[derive(Clone, Debug)]
pub struct SectionMesh {
    pub nodes: Vec<[f64; 2]>,
    pub triangles: Vec<[usize; 3]>,
    pub material: Vec<usize>,
}

/// Constrained Delaunay mesh of the rings (every ring's edges are kept as mesh edges, so material
/// interfaces are conforming), refined to `target_edge`. Each triangle is classified by its
/// centroid: `material_at` returns its material, or None for triangles that are not part of the
/// section (outside it, or in a hole).
pub fn mesh_section(
    rings: &[&Polygon],
    target_edge: f64,
    material_at: impl Fn([f64; 2]) -> Option<usize>,
) -> Result<SectionMesh, ShearError> {
    if !(target_edge.is_finite() && target_edge > 0.0) {
        return Err(ShearError::InvalidTargetEdge(target_edge));
    }
    // The whole convex hull is refined (holes and concavities too), so budget for its box.
    let (mut lo, mut hi) = ([f64::INFINITY; 2], [f64::NEG_INFINITY; 2]);
    for p in rings.iter().flat_map(|r| &r.0) {
        for k in 0..2 {
            lo[k] = lo[k].min(p[k]);
            hi[k] = hi[k].max(p[k]);
        }
    }
    let box_area = (hi[0] - lo[0]) * (hi[1] - lo[1]);
    let cdt = mesh::triangulate(rings, target_edge, box_area, false).map_err(ShearError::MeshFailed)?;
    let Triangles { nodes, triangles, tags, .. } = cdt.triangles(|p| {
        let centroid = [(p[0][0] + p[1][0] + p[2][0]) / 3.0, (p[0][1] + p[1][1] + p[2][1]) / 3.0];
        material_at(centroid)
    });
    let mesh = SectionMesh { nodes, triangles, material: tags };
    if mesh.triangles.is_empty() {
        return Err(ShearError::MeshFailed("no triangle lies in the section".into()));
    }
    Ok(mesh)
}

/// The solved flexure problem: section integrals and the shear-strain energies of the two unit
/// load cases c = e_x, c = e_z.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Flexure {
    /// Section area ∫ dA.
    pub area: f64,
    /// ∫ G dA.
    pub ga: f64,
    /// Modulus-weighted centroid [x, z].
    pub centroid: [f64; 2],
    /// D = ∫ E r rᵀ dA (bending rigidity tensor).
    pub d: [[f64; 2]; 2],
    /// Area moments ∫ r rᵀ dA about the modulus-weighted centroid.
    pub i: [[f64; 2]; 2],
    /// H_ij = ∫ G γ_i·γ_j dA.
    pub h: [[f64; 2]; 2],
    /// Q_ij = ∫ r_i W_j dA (Cowper's definition).
    pub q: [[f64; 2]; 2],
    /// The single material, when the section has one (Cowper's definition needs it).
    pub homogeneous: Option<Elastic>,
    pub triangles: usize,
}

fn mat_mul(a: [[f64; 2]; 2], b: [[f64; 2]; 2]) -> [[f64; 2]; 2] {
    let mut c = [[0.0; 2]; 2];
    for i in 0..2 {
        for j in 0..2 {
            c[i][j] = a[i][0] * b[0][j] + a[i][1] * b[1][j];
        }
    }
    c
}

fn mat_inv(a: [[f64; 2]; 2]) -> [[f64; 2]; 2] {
    let det = a[0][0] * a[1][1] - a[0][1] * a[1][0];
    [[a[1][1] / det, -a[0][1] / det], [-a[1][0] / det, a[0][0] / det]]
}

fn quad(a: [[f64; 2]; 2], u: [f64; 2], v: [f64; 2]) -> f64 {
    (0..2).map(|i| (0..2).map(|j| u[i] * a[i][j] * v[j]).sum::<f64>()).sum()
}

impl Flexure {
    /// Shear stiffness matrix S = D H⁻¹ D [N per unit shear strain], in [x, z]: V = S γ̄ in the
    /// energy sense (the strain energy per length is ½ Vᵀ S⁻¹ V).
    pub fn shear_stiffness(&self) -> [[f64; 2]; 2] {
        mat_mul(self.d, mat_mul(mat_inv(self.h), self.d))
    }

    /// Energy shear stiffness for shear along the unit vector `dir` with no shear strain across
    /// it: dirᵀ S dir.
    pub fn energy_stiffness(&self, dir: [f64; 2]) -> f64 {
        quad(self.shear_stiffness(), dir, dir)
    }

    /// Energy-definition shear coefficient along `dir`: dirᵀ S dir / ∫ G dA.
    pub fn energy_coefficient(&self, dir: [f64; 2]) -> f64 {
        self.energy_stiffness(dir) / self.ga
    }

    /// Coupling of the two directions in the shear flexibility F = S⁻¹: F_23 / √(F_22 F_33),
    /// 0 when `dir` and its normal are principal shear axes.
    pub fn coupling(&self, dir: [f64; 2]) -> f64 {
        let f = mat_inv(self.shear_stiffness());
        let n = [-dir[1], dir[0]];
        quad(f, dir, n) / (quad(f, dir, dir) * quad(f, n, n)).sqrt()
    }

    /// Cowper's shear coefficient for shear along the principal axis `dir` of a homogeneous
    /// section (None for composite sections, where the definition does not apply).
    pub fn cowper_coefficient(&self, dir: [f64; 2]) -> Option<f64> {
        let m = self.homogeneous?;
        let n = [-dir[1], dir[0]];
        let (i, i_n) = (quad(self.i, dir, dir), quad(self.i, n, n));
        Some(m.e / m.g * i * i / (self.area * quad(self.q, dir, dir) + 0.5 * m.nu * i * (i_n - i)))
    }
}

/// Six-point degree-4 rule on the triangle (Dunavant 1985): barycentric points and weights
/// (fractions of the area). H integrates (constant + quadratic)² and needs degree 4.
const GAUSS6: [([f64; 3], f64); 6] = {
    const A1: f64 = 0.445948490915965;
    const W1: f64 = 0.223381589678011;
    const A2: f64 = 0.091576213509771;
    const W2: f64 = 0.109951743655322;
    [
        ([A1, A1, 1.0 - 2.0 * A1], W1),
        ([A1, 1.0 - 2.0 * A1, A1], W1),
        ([1.0 - 2.0 * A1, A1, A1], W1),
        ([A2, A2, 1.0 - 2.0 * A2], W2),
        ([A2, 1.0 - 2.0 * A2, A2], W2),
        ([1.0 - 2.0 * A2, A2, A2], W2),
    ]
};

/// The Poisson term f = −ν [(c·r) r − ½|r|² c] for c = e_j.
fn poisson_term(nu: f64, r: [f64; 2], j: usize) -> [f64; 2] {
    let half_r2 = 0.5 * (r[0] * r[0] + r[1] * r[1]);
    let mut f = [-nu * r[j] * r[0], -nu * r[j] * r[1]];
    f[j] += nu * half_r2;
    f
}

/// Solves the flexure problem for the unit load cases c = e_x and c = e_z.
pub fn solve_flexure(mesh: &SectionMesh, materials: &[Elastic]) -> Result<Flexure, ShearError> {
    let SectionMesh { nodes, triangles, material } = mesh;
    let n = nodes.len();
    let tri_pts = |t: &[usize; 3]| [nodes[t[0]], nodes[t[1]], nodes[t[2]]];

    // Modulus-weighted centroid, then moments about it.
    let (mut area, mut ga, mut ea, mut es) = (0.0, 0.0, 0.0, [0.0; 2]);
    for (t, &m) in triangles.iter().zip(material) {
        let p = tri_pts(t);
        let a = 0.5 * shape_gradients(p).2.abs();
        let e = materials[m].e;
        area += a;
        ga += materials[m].g * a;
        ea += e * a;
        for k in 0..2 {
            es[k] += e * a * (p[0][k] + p[1][k] + p[2][k]) / 3.0;
        }
    }
    let c0 = [es[0] / ea, es[1] / ea];
    let rel: Vec<[f64; 2]> = nodes.iter().map(|p| [p[0] - c0[0], p[1] - c0[1]]).collect();
    let (mut d, mut im) = ([[0.0; 2]; 2], [[0.0; 2]; 2]);
    for (t, &m) in triangles.iter().zip(material) {
        let r = [rel[t[0]], rel[t[1]], rel[t[2]]];
        let a = 0.5 * shape_gradients(tri_pts(t)).2.abs();
        for i in 0..2 {
            for j in 0..2 {
                // ∫ r_i r_j dA = A/12 (Σ r_ai r_aj + Σ r_ai Σ r_aj), exact on a triangle
                let s: f64 =
                    r.iter().map(|p| p[i] * p[j]).sum::<f64>() + r.iter().map(|p| p[i]).sum::<f64>() * r.iter().map(|p| p[j]).sum::<f64>();
                im[i][j] += a / 12.0 * s;
                d[i][j] += materials[m].e * a / 12.0 * s;
            }
        }
    }

    // Unknowns: every node but the pinned one, numbered along the major axis of the section so
    // the profile stays about one strip of the mesh wide.
    let angle = 0.5 * (2.0 * im[0][1]).atan2(im[0][0] - im[1][1]);
    let (ca, sa) = (angle.cos(), angle.sin());
    let mut order: Vec<usize> = (0..n).collect();
    order.sort_by(|&a, &b| (rel[a][0] * ca + rel[a][1] * sa).total_cmp(&(rel[b][0] * ca + rel[b][1] * sa)));
    // order[0] is pinned (W = 0 there)
    let mut dof: Vec<Option<usize>> = vec![None; n];
    for (k, &i) in order.iter().skip(1).enumerate() {
        dof[i] = Some(k);
    }
    let m = n - 1;
    let mut l = Skyline::new(m, triangles, &dof);
    let mut rhs = [vec![0.0; m], vec![0.0; m]];
    for (t, &mat) in triangles.iter().zip(material) {
        let (b, c, area2) = shape_gradients(tri_pts(t));
        let a = 0.5 * area2.abs();
        if a == 0.0 {
            continue;
        }
        let Elastic { e, g, nu } = materials[mat];
        let r = [rel[t[0]], rel[t[1]], rel[t[2]]];
        // ∫ f dA by the edge-midpoint rule (exact for the quadratic f)
        let mids = [0, 1, 2].map(|k| {
            let (p, q) = (r[k], r[(k + 1) % 3]);
            [0.5 * (p[0] + q[0]), 0.5 * (p[1] + q[1])]
        });
        for (jc, rhs_j) in rhs.iter_mut().enumerate() {
            let mut fi = [0.0; 2];
            for mp in &mids {
                let f = poisson_term(nu, *mp, jc);
                fi[0] += f[0] * a / 3.0;
                fi[1] += f[1] * a / 3.0;
            }
            let phi_sum: f64 = r.iter().map(|p| p[jc]).sum();
            for k in 0..3 {
                let Some(i) = dof[t[k]] else { continue };
                // ∫ E (c·r) N_k dA (exact: both linear) − ∫ G f·∇N_k dA
                rhs_j[i] += e * a / 12.0 * (phi_sum + r[k][jc]) - g * (fi[0] * b[k] + fi[1] * c[k]) / area2;
            }
        }
        for p in 0..3 {
            let Some(i) = dof[t[p]] else { continue };
            for q in 0..3 {
                let Some(j) = dof[t[q]] else { continue };
                if j <= i {
                    l.add(i, j, g * (b[p] * b[q] + c[p] * c[q]) / (4.0 * a));
                }
            }
        }
    }
    l.factor().map_err(|reason| ShearError::SolveFailed(format!("linear solve failed: {reason}")))?;
    let w: Vec<Vec<f64>> = rhs.iter().map(|f| l.solve(f)).collect();
    let warp = |jc: usize, node: usize| dof[node].map_or(0.0, |k| w[jc][k]);

    let (mut h, mut q) = ([[0.0; 2]; 2], [[0.0; 2]; 2]);
    for (t, &mat) in triangles.iter().zip(material) {
        let (b, c, area2) = shape_gradients(tri_pts(t));
        let a = 0.5 * area2.abs();
        if a == 0.0 {
            continue;
        }
        let Elastic { g, nu, .. } = materials[mat];
        let r = [rel[t[0]], rel[t[1]], rel[t[2]]];
        let wn = [0, 1].map(|jc| [warp(jc, t[0]), warp(jc, t[1]), warp(jc, t[2])]);
        let grad = [0, 1].map(|jc| {
            let wv = wn[jc];
            [(b[0] * wv[0] + b[1] * wv[1] + b[2] * wv[2]) / area2, (c[0] * wv[0] + c[1] * wv[1] + c[2] * wv[2]) / area2]
        });
        for (bary, wt) in GAUSS6 {
            let pt = [0, 1].map(|k| bary[0] * r[0][k] + bary[1] * r[1][k] + bary[2] * r[2][k]);
            let gam = [0, 1].map(|jc| {
                let f = poisson_term(nu, pt, jc);
                [grad[jc][0] + f[0], grad[jc][1] + f[1]]
            });
            for i in 0..2 {
                for j in 0..2 {
                    h[i][j] += g * wt * a * (gam[i][0] * gam[j][0] + gam[i][1] * gam[j][1]);
                }
            }
        }
        for i in 0..2 {
            for j in 0..2 {
                // ∫ r_i W_j dA, both linear: A/12 (Σ r_i Σ W_j + Σ r_ai W_aj)
                let s: f64 =
                    r.iter().map(|p| p[i]).sum::<f64>() * wn[j].iter().sum::<f64>() + (0..3).map(|k| r[k][i] * wn[j][k]).sum::<f64>();
                q[i][j] += a / 12.0 * s;
            }
        }
    }
    let homogeneous = {
        let m0 = materials[material[0]];
        material.iter().all(|&k| materials[k] == m0).then_some(m0)
    };
    Ok(Flexure { area, ga, centroid: c0, d, i: im, h, q, homogeneous, triangles: triangles.len() })
}

/// Shear coefficients of a homogeneous region along its principal axes e2 = [sin a, cos a] and
/// e3 = [cos a, −sin a] (the convention of [`crate::section::Principal`]).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct RegionShear {
    /// Cowper's definition, [e2, e3].
    pub cowper: [f64; 2],
    /// Energy definition, [e2, e3].
    pub energy: [f64; 2],
    /// Coupling of e2 and e3 in the shear flexibility (see [`Flexure::coupling`]).
    pub coupling: f64,
    pub triangles: usize,
}

/// Principal axes e2, e3 of angle `a` in [x, z].
pub fn principal_directions(a: f64) -> [[f64; 2]; 2] {
    let (s, c) = a.sin_cos();
    [[s, c], [c, -s]]
}

/// The flexure analysis of one homogeneous region (`outer` minus `hole`).
pub fn region_flexure(outer: &Polygon, hole: Option<&Polygon>, material: Elastic, target_edge: f64) -> Result<Flexure, ShearError> {
    let rings: Vec<&Polygon> = std::iter::once(outer).chain(hole).collect();
    let mesh = mesh_section(&rings, target_edge, |p| (outer.contains(p) && !hole.is_some_and(|h| h.contains(p))).then_some(0))?;
    solve_flexure(&mesh, &[material])
}

/// Shear coefficients of one homogeneous region along its principal axes (angle `a`).
pub fn region_shear(
    outer: &Polygon,
    hole: Option<&Polygon>,
    material: Elastic,
    a: f64,
    target_edge: f64,
) -> Result<RegionShear, ShearError> {
    let f = region_flexure(outer, hole, material, target_edge)?;
    let [e2, e3] = principal_directions(a);
    let cowper = [f.cowper_coefficient(e2).unwrap(), f.cowper_coefficient(e3).unwrap()];
    Ok(RegionShear {
        cowper,
        energy: [f.energy_coefficient(e2), f.energy_coefficient(e3)],
        coupling: f.coupling(e2),
        triangles: f.triangles,
    })
}

/// The flexure analysis of a composite section: material 0 between `outer` and `interface`,
/// material 1 inside `interface`, `hole` (e.g. marrow, no stiffness) free.
pub fn composite_flexure(
    outer: &Polygon,
    interface: &Polygon,
    hole: Option<&Polygon>,
    materials: [Elastic; 2],
    target_edge: f64,
) -> Result<Flexure, ShearError> {
    let rings: Vec<&Polygon> = [outer, interface].into_iter().chain(hole).collect();
    let mesh = mesh_section(&rings, target_edge, |p| {
        if !outer.contains(p) || hole.is_some_and(|h| h.contains(p)) {
            None
        } else if interface.contains(p) {
            Some(1)
        } else {
            Some(0)
        }
    })?;
    solve_flexure(&mesh, &materials)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::polygon::ellipse;
    use crate::section::cowper_shear_coefficient;

    use std::f64::consts::PI;

    const NU: f64 = 0.3;

    fn rel(v: f64, exact: f64) -> f64 {
        (v - exact) / exact
    }

    fn rectangle(a: f64, b: f64) -> Polygon {
        let (h, w) = (a / 2.0, b / 2.0);
        Polygon(vec![[-h + 0.001, -w], [h + 0.001, -w], [h + 0.001, w], [-h + 0.001, w]])
    }

    fn circle_k(nu: f64) -> (f64, f64) {
        (6.0 * (1.0 + nu) / (7.0 + 6.0 * nu), 6.0 * (1.0 + nu).powi(2) / (7.0 + 14.0 * nu + 8.0 * nu * nu))
    }

    /// Cowper (1966) for an ellipse, shear along the semi-axis b (the other semi-axis a);
    /// re-derived here from the polynomial flexure function, it reduces to the circle at a = b.
    fn ellipse_cowper(a: f64, b: f64, nu: f64) -> f64 {
        12.0 * (1.0 + nu) * b * b * (a * a + 3.0 * b * b)
            / ((40.0 + 37.0 * nu) * b.powi(4) + (16.0 + 10.0 * nu) * a * a * b * b + nu * a.powi(4))
    }

    #[test]
    fn solid_circle_both_definitions() {
        // 512-gon (area deficit 2.5e-5) at h = D/40: the FE error is ~2e-4 (printed). Allow 1e-3.
        let r = 0.01;
        for nu in [0.0, 0.3, 0.45] {
            let f = region_flexure(&ellipse(r, r, [0.003, -0.001], 512), None, Elastic::isotropic(1.0, nu), 2.0 * r / 40.0).unwrap();
            let (cowper, energy) = circle_k(nu);
            for dir in [[1.0, 0.0], [0.0, 1.0]] {
                let (ec, ee) = (rel(f.cowper_coefficient(dir).unwrap(), cowper), rel(f.energy_coefficient(dir), energy));
                println!("circle nu {nu}: {} triangles, Cowper rel err {ec:.1e}, energy rel err {ee:.1e}", f.triangles);
                assert!(ec.abs() < 1e-3 && ee.abs() < 1e-3, "{nu} {dir:?}: {ec} {ee}");
            }
            assert!(f.coupling([1.0, 0.0]).abs() < 1e-3);
        }
    }

    #[test]
    fn hollow_circles_match_cowper_formula() {
        // Cowper's hollow-circle formula (seed 000 eq. 7) is exact under his definition for every
        // diameter ratio m; it tends to 2(1+ν)/(4+3ν) (Cowper) and the energy k to 1/2 (thin-wall
        // shear flow τ = V sinθ/(πRt)) as m → 1. 512-gons, h = min(D/40, wall/3). Allow 1e-3.
        let ro = 0.01;
        for m in [0.3, 0.6, 0.9, 0.98] {
            let ri = m * ro;
            let (outer, hole) = (ellipse(ro, ro, [0.0, 0.0], 512), ellipse(ri, ri, [0.0, 0.0], 512));
            let h = (2.0 * ro / 40.0).min((ro - ri) / 3.0);
            let f = region_flexure(&outer, Some(&hole), Elastic::isotropic(1.0, NU), h).unwrap();
            let a = PI * (ro * ro - ri * ri);
            let exact = cowper_shear_coefficient(a, PI * (ro.powi(4) - ri.powi(4)) / 2.0, NU);
            let e = rel(f.cowper_coefficient([0.0, 1.0]).unwrap(), exact);
            println!(
                "tube m = {m}: {} triangles, k {:.4}, Cowper rel err {e:.1e}, energy k {:.4}",
                f.triangles,
                exact,
                f.energy_coefficient([0.0, 1.0])
            );
            assert!(e.abs() < 1e-3, "{m}: {e}");
        }
        // thin-walled limits at m = 0.98 differ from the limits by O(1 - m): allow 1 %
        let (ri, h) = (0.98 * ro, 0.02 * ro / 3.0);
        let f = region_flexure(&ellipse(ro, ro, [0.0, 0.0], 512), Some(&ellipse(ri, ri, [0.0, 0.0], 512)), Elastic::isotropic(1.0, NU), h)
            .unwrap();
        assert!(rel(f.cowper_coefficient([1.0, 0.0]).unwrap(), 2.0 * (1.0 + NU) / (4.0 + 3.0 * NU)).abs() < 1e-2);
        assert!(rel(f.energy_coefficient([1.0, 0.0]), 0.5).abs() < 1e-2);
    }

    #[test]
    fn rectangles_match_cowper_for_any_aspect_ratio() {
        // Cowper: k = 10(1+ν)/(12+11ν) for every aspect ratio and both directions (the series
        // terms of the flexure function integrate to zero against s). The polygon is exact, so
        // all of the error is the FE's (~3e-4 at h = b/30). Allow 1e-3. The energy k is not
        // aspect-independent (it falls toward wide, thin strips loaded across their width).
        let b = 0.01;
        let exact = 10.0 * (1.0 + NU) / (12.0 + 11.0 * NU);
        for ratio in [1.0, 2.0, 4.0] {
            let f = region_flexure(&rectangle(ratio * b, b), None, Elastic::isotropic(1.0, NU), b / 30.0).unwrap();
            for dir in [[1.0, 0.0], [0.0, 1.0]] {
                let e = rel(f.cowper_coefficient(dir).unwrap(), exact);
                println!("rectangle {ratio}:1 along {dir:?}: Cowper rel err {e:.1e}, energy k {:.4}", f.energy_coefficient(dir));
                assert!(e.abs() < 1e-3, "{ratio} {dir:?}: {e}");
            }
        }
    }

    #[test]
    fn ellipses_and_rotation() {
        // Ellipse 2:1 (512-gon, h = 2a/60) in both directions, then the same ellipse rotated by
        // 30°: its principal directions give the same k (frame independence) and no coupling.
        // Allow 1e-3 (observed ≤ 5e-4).
        let (a, b) = (0.02, 0.01);
        let f = region_flexure(&ellipse(a, b, [0.0, 0.0], 512), None, Elastic::isotropic(1.0, NU), 2.0 * a / 60.0).unwrap();
        let (kx, kz) = (ellipse_cowper(b, a, NU), ellipse_cowper(a, b, NU));
        assert!((ellipse_cowper(b, b, NU) - circle_k(NU).0).abs() < 1e-12);
        let (ex, ez) = (rel(f.cowper_coefficient([1.0, 0.0]).unwrap(), kx), rel(f.cowper_coefficient([0.0, 1.0]).unwrap(), kz));
        println!("ellipse 2:1: k_x {kx:.4} rel err {ex:.1e}, k_z {kz:.4} rel err {ez:.1e}");
        assert!(ex.abs() < 1e-3 && ez.abs() < 1e-3);
        let t = 30f64.to_radians();
        let e = ellipse(b, a, [0.0, 0.0], 512); // a along z, so along e2 after the rotation
        let rot = Polygon(e.0.iter().map(|p| [p[0] * t.cos() + p[1] * t.sin(), -p[0] * t.sin() + p[1] * t.cos()]).collect());
        let s = region_shear(&rot, None, Elastic::isotropic(1.0, NU), t, 2.0 * a / 60.0).unwrap();
        println!("rotated ellipse: {s:?}");
        assert!(rel(s.cowper[0], kx).abs() < 1e-3 && rel(s.cowper[1], kz).abs() < 1e-3, "{s:?}");
        assert!(s.coupling.abs() < 1e-3);
    }

    #[test]
    fn error_falls_as_h_squared() {
        // Exact polygon (rectangle 2:1), linear triangles: halving h divides the error in k by
        // about 4; require > 3 in both definitions (the energy reference is the h/8 solution).
        let b = 0.01;
        let poly = rectangle(2.0 * b, b);
        let exact = 10.0 * (1.0 + NU) / (12.0 + 11.0 * NU);
        let run = |h: f64| region_flexure(&poly, None, Elastic::isotropic(1.0, NU), h).unwrap();
        let (f1, f2, f8) = (run(b / 8.0), run(b / 16.0), run(b / 64.0));
        let dir = [0.0, 1.0];
        let (c1, c2) = (rel(f1.cowper_coefficient(dir).unwrap(), exact).abs(), rel(f2.cowper_coefficient(dir).unwrap(), exact).abs());
        let e_ref = f8.energy_coefficient(dir);
        let (e1, e2) = (rel(f1.energy_coefficient(dir), e_ref).abs(), rel(f2.energy_coefficient(dir), e_ref).abs());
        println!("convergence: Cowper {c1:.2e} -> {c2:.2e} ({:.2}), energy {e1:.2e} -> {e2:.2e} ({:.2})", c1 / c2, e1 / e2);
        assert!(c1 / c2 > 3.0 && e1 / e2 > 3.0);
    }

    #[test]
    fn composite_limits() {
        // (1) Two regions of the same material are the homogeneous union: the energy shear
        // stiffness agrees to the mesh difference (the interface is a mesh line in one only),
        // 1e-3. (2) A core 10⁻⁶ times as stiff leaves the shell as if the core were a hole, 1e-3.
        // (3) The shear force of the unit load cases is D (by construction of the load), so
        // S = D H⁻¹ D is symmetric positive definite.
        let (ro, ri) = (0.012, 0.009);
        let (outer, inner) = (ellipse(ro, 0.8 * ro, [0.0, 0.0], 256), ellipse(ri, 0.7 * ri, [0.001, 0.0], 256));
        let h = (ro - ri) / 3.0;
        let bone = Elastic { e: 20e9, g: 4.6e9, nu: 0.3 };
        let union = region_flexure(&outer, None, bone, h).unwrap();
        let same = composite_flexure(&outer, &inner, None, [bone, bone], h).unwrap();
        for dir in [[1.0, 0.0], [0.0, 1.0]] {
            let e = rel(same.energy_stiffness(dir), union.energy_stiffness(dir));
            assert!(e.abs() < 1e-3, "{dir:?}: {e}");
        }
        let soft = Elastic { e: bone.e * 1e-6, g: bone.g * 1e-6, nu: 0.3 };
        let shell = region_flexure(&outer, Some(&inner), bone, h).unwrap();
        let cored = composite_flexure(&outer, &inner, None, [bone, soft], h).unwrap();
        for dir in [[1.0, 0.0], [0.0, 1.0]] {
            let e = rel(cored.energy_stiffness(dir), shell.energy_stiffness(dir));
            assert!(e.abs() < 1e-3, "{dir:?}: {e}");
        }
        let s = cored.shear_stiffness();
        assert!(rel(s[0][1], s[1][0]).abs() < 1e-9 && s[0][0] > 0.0 && s[0][0] * s[1][1] > s[0][1] * s[0][1]);
    }
}
