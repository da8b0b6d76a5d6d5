//! Saint-Venant torsion constant of a (possibly hollow) cross-section.
//!
//! Why: a bone section's torsional stiffness is G·K, and K equals the polar moment J only for
//! circles and concentric circular tubes. K is found here from the Prandtl stress function φ,
//! solved with linear triangles on a constrained Delaunay mesh of the actual contours:
//!
//! ∇²φ = −2 in Ω = inside(outer) \ inside(hole),  φ = 0 on the outer contour,
//! φ = φ₁ (one unknown shared by all hole-contour nodes) on the hole contour.
//!
//! φ₁ minimises Π = ∫_Ω (½|∇φ|² − 2φ) dA − 2·A_hole·φ₁ (the hole acts as if filled with φ ≡ φ₁),
//! and K = 2∫_Ω φ dA + 2·φ₁·A_hole. The discrete K is the energy of the FE solution, so it
//! converges as h² and from below (a finer mesh never gives a smaller K).
//!
//! Sign convention. Section coordinates are `[x, z]`, the beam axis is +Y, and (z, x, y) is
//! right-handed. For a twist rate θ' about +Y (right-hand rule) the shear stresses are
//!
//! τ_yx = −G θ' ∂φ/∂z,   τ_yz = +G θ' ∂φ/∂x,
//!
//! so |τ| = G θ' |∇φ| and the torque is T = G θ' K. (A solid circle gives φ = (R² − r²)/2,
//! τ_yx = G θ' z, τ_yz = −G θ' x: the rigid rotation u = θ'y ŷ × r.)

use std::f64::consts::PI;

use super::mesh::{self, shape_gradients, Skyline, Triangles};
use crate::polygon::{orient, AreaMoments, Polygon, PolygonError};

/// A triangulated section region and its Prandtl stress function.
#[derive(Clone, Debug)]
pub struct TorsionSolution {
    pub nodes: Vec<[f64; 2]>,
    pub triangles: Vec<[usize; 3]>,
    /// Stress function at the nodes (φ = 0 on the outer contour, φ₁ on the hole contour).
    pub phi: Vec<f64>,
    /// φ₁, the constant value on the hole contour (0 without hole).
    pub hole_value: f64,
    /// Torsion constant K [m^4] such that torque = G θ' K.
    pub torsion_constant: f64,
}

/// Why the torsion problem could not be set up or solved.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
pub enum TorsionError {
    #[error("outer contour is invalid: {0}")]
    InvalidOuter(PolygonError),
    #[error("hole contour is invalid: {0}")]
    InvalidHole(PolygonError),
    #[error("hole contour is not strictly inside the outer contour")]
    HoleNotInside,
    #[error("target edge length must be positive and finite, got {0}")]
    InvalidTargetEdge(f64),
    #[error("triangulation failed: {0}")]
    MeshFailed(String),
    #[error("linear solve failed: {0}")]
    SolveFailed(String),
}

/// Solves the Prandtl stress function on `outer` minus `hole` and returns K with the field.
///
/// `target_edge` is the refinement edge length in metres (e.g. section size / 40, which gives
/// about 0.5 % error in K for compact sections). Contour edges shorter than it are kept as they
/// are, so the mesh is finer near a densely sampled contour.
pub fn prandtl_torsion(outer: &Polygon, hole: Option<&Polygon>, target_edge: f64) -> Result<TorsionSolution, TorsionError> {
    outer.validate().map_err(TorsionError::InvalidOuter)?;
    if let Some(h) = hole {
        h.validate().map_err(TorsionError::InvalidHole)?;
        // `encloses` accepts an identical contour, which would leave no material
        if h == outer || !outer.encloses(h) {
            return Err(TorsionError::HoleNotInside);
        }
    }
    if !(target_edge.is_finite() && target_edge > 0.0) {
        return Err(TorsionError::InvalidTargetEdge(target_edge));
    }
    let mesh = triangulate(outer, hole, target_edge)?;
    solve(mesh, outer, hole)
}

impl TorsionSolution {
    /// ∇φ = [∂φ/∂x, ∂φ/∂z] at point p: constant in the linear triangle containing p; for p on or
    /// outside the boundary, the value of the nearest triangle. Shear stress: τ_yx = −G θ' ∂φ/∂z,
    /// τ_yz = G θ' ∂φ/∂x (see the module doc). Near a convex boundary the element value is that of
    /// the element interior, so it underestimates the surface value by about |∂|∇φ|/∂n|·h/3.
    pub fn gradient_at(&self, p: [f64; 2]) -> [f64; 2] {
        let mut best = (f64::INFINITY, None);
        for (k, t) in self.triangles.iter().enumerate() {
            let d = point_triangle_distance(p, self.nodes[t[0]], self.nodes[t[1]], self.nodes[t[2]]);
            if d < best.0 {
                best = (d, Some(k));
                if d == 0.0 {
                    break;
                }
            }
        }
        best.1.map_or([0.0, 0.0], |k| self.triangle_gradient(k))
    }

    /// Maximum |∇φ| over the triangles with an edge on the outer contour: the peak surface
    /// torsional shear is G θ' times this (same element-level accuracy as `gradient_at`).
    pub fn max_boundary_gradient(&self) -> f64 {
        // Boundary edges belong to one triangle only. Outer ones are those whose nodes were set to
        // exactly 0.0 (hole nodes carry φ₁ > 0; interior nodes are solved values, > 0).
        let mut edges: Vec<(usize, usize, usize)> = Vec::with_capacity(3 * self.triangles.len());
        for (k, t) in self.triangles.iter().enumerate() {
            for e in 0..3 {
                let (a, b) = (t[e], t[(e + 1) % 3]);
                edges.push((a.min(b), a.max(b), k));
            }
        }
        edges.sort_unstable();
        let mut max: f64 = 0.0;
        let mut i = 0;
        while i < edges.len() {
            let shared = i + 1 < edges.len() && edges[i + 1].0 == edges[i].0 && edges[i + 1].1 == edges[i].1;
            if shared {
                i += 2;
                continue;
            }
            let (a, b, k) = edges[i];
            if self.phi[a] == 0.0 && self.phi[b] == 0.0 {
                let [gx, gz] = self.triangle_gradient(k);
                max = max.max(gx.hypot(gz));
            }
            i += 1;
        }
        max
    }

    fn triangle_gradient(&self, k: usize) -> [f64; 2] {
        let t = self.triangles[k];
        let p = [self.nodes[t[0]], self.nodes[t[1]], self.nodes[t[2]]];
        let (b, c, area2) = shape_gradients(p);
        let mut g = [0.0, 0.0];
        for i in 0..3 {
            g[0] += b[i] * self.phi[t[i]];
            g[1] += c[i] * self.phi[t[i]];
        }
        [g[0] / area2, g[1] / area2]
    }
}

/// K = J, the polar moment of the material region about its centroid: the assumption of the
/// femur studies, exact only for circles and concentric circular tubes, too large otherwise.
pub fn polar_moment_approximation(outer: &Polygon, hole: Option<&Polygon>) -> f64 {
    let (xx, zz, _) = material_moments(outer, hole).central();
    xx + zz
}

/// Equivalent hollow ellipse, mimicking "fit the contours to an analytic family, solve exactly".
///
/// Each contour is replaced by its equivalent ellipse: the ellipse of the same area whose
/// semi-axis ratio a/b = √(I₁/I₂) matches the ratio of the contour's principal central second
/// moments (for an elliptical contour this reproduces it exactly). The hollow ellipse is then
/// taken as similar and concentric, for which the closed form is exact:
///
/// K = π a³b³/(a² + b²) · (1 − q⁴),  q = √(a_h b_h / (a b)) = √(A_hole / A_outer),
///
/// q being the geometric mean of the hole-to-outer semi-axis ratios. The hole's own axis ratio,
/// orientation and offset are ignored, which is exactly the approximation being examined.
pub fn equivalent_ellipse_approximation(outer: &Polygon, hole: Option<&Polygon>) -> f64 {
    let (a, b) = equivalent_semi_axes(&outer.moments());
    let solid = PI * a.powi(3) * b.powi(3) / (a * a + b * b);
    let q2 = hole.map_or(0.0, |h| h.moments().a / outer.moments().a);
    solid * (1.0 - q2 * q2)
}

/// Semi-axes (a ≥ b) of the ellipse with the region's area and principal moment ratio.
fn equivalent_semi_axes(m: &AreaMoments) -> (f64, f64) {
    let (xx, zz, xz) = m.central();
    let mean = 0.5 * (xx + zz);
    let radius = (0.25 * (xx - zz).powi(2) + xz * xz).sqrt();
    let ratio = ((mean + radius) / (mean - radius)).sqrt();
    let ab = m.a / PI;
    ((ab * ratio).sqrt(), (ab / ratio).sqrt())
}

fn material_moments(outer: &Polygon, hole: Option<&Polygon>) -> AreaMoments {
    let o = outer.moments();
    hole.map_or(o, |h| o.minus(&h.moments()))
}

#[derive(Clone, Copy, Debug, PartialEq)]
enum NodeKind {
    Interior,
    Outer,
    Hole,
}

/// Triangles of the material region, with each node marked interior, outer or hole contour.
struct Mesh {
    nodes: Vec<[f64; 2]>,
    triangles: Vec<[usize; 3]>,
    kind: Vec<NodeKind>,
}

fn triangulate(outer: &Polygon, hole: Option<&Polygon>, h: f64) -> Result<Mesh, TorsionError> {
    let rings: Vec<&Polygon> = std::iter::once(outer).chain(hole).collect();
    let n_input: usize = rings.iter().map(|r| r.len()).sum();
    let cdt = mesh::triangulate(&rings, h, material_moments(outer, hole).a, true).map_err(TorsionError::MeshFailed)?;
    let Triangles { nodes, triangles, index, .. } = cdt.triangles(|_| Some(()));

    // Input vertices are classified by index, split points by distance.
    let mut kind = vec![NodeKind::Interior; nodes.len()];
    for spade_index in cdt.contour_vertices() {
        let i = index[spade_index];
        if i == usize::MAX || kind[i] != NodeKind::Interior {
            continue;
        }
        let on_hole = match hole {
            None => false,
            Some(_) if spade_index < n_input => spade_index >= outer.len(),
            Some(hp) => polygon_distance(nodes[i], hp) < polygon_distance(nodes[i], outer),
        };
        kind[i] = if on_hole { NodeKind::Hole } else { NodeKind::Outer };
    }
    if !kind.contains(&NodeKind::Interior) && hole.is_none() {
        return Err(TorsionError::MeshFailed("no interior node: target edge too coarse".into()));
    }
    Ok(Mesh { nodes, triangles, kind })
}

/// Assembles and solves the FE system with a profile (skyline) Cholesky factorisation.
///
/// Interior nodes are numbered along the section's major principal axis; the hole unknown
/// comes last (its row is full but only one).
fn solve(mesh: Mesh, outer: &Polygon, hole: Option<&Polygon>) -> Result<TorsionSolution, TorsionError> {
    let Mesh { nodes, triangles, kind } = mesh;
    let n = nodes.len();

    let (xx, zz, xz) = outer.moments().central();
    let angle = 0.5 * (2.0 * xz).atan2(xx - zz);
    let (ca, sa) = (angle.cos(), angle.sin());
    let along = |i: usize| nodes[i][0] * ca + nodes[i][1] * sa;
    let mut interior: Vec<usize> = (0..n).filter(|&i| kind[i] == NodeKind::Interior).collect();
    interior.sort_by(|&a, &b| along(a).total_cmp(&along(b)));

    let has_hole = hole.is_some();
    let m = interior.len() + has_hole as usize;
    let mut dof: Vec<Option<usize>> = vec![None; n];
    for (d, &i) in interior.iter().enumerate() {
        dof[i] = Some(d);
    }
    if has_hole {
        for i in 0..n {
            if kind[i] == NodeKind::Hole {
                dof[i] = Some(m - 1);
            }
        }
    }

    let mut l = Skyline::new(m, &triangles, &dof);
    let mut f = vec![0.0; m];

    for t in &triangles {
        let (b, c, area2) = shape_gradients([nodes[t[0]], nodes[t[1]], nodes[t[2]]]);
        let area = 0.5 * area2.abs();
        if area == 0.0 {
            continue;
        }
        for a in 0..3 {
            let Some(i) = dof[t[a]] else { continue };
            f[i] += 2.0 * area / 3.0;
            for bb in 0..3 {
                let Some(j) = dof[t[bb]] else { continue };
                if j <= i {
                    l.add(i, j, (b[a] * b[bb] + c[a] * c[bb]) / (4.0 * area));
                }
            }
        }
    }
    if let Some(h) = hole {
        f[m - 1] += 2.0 * h.moments().a;
    }

    l.factor().map_err(TorsionError::SolveFailed)?;
    let u = l.solve(&f);

    let phi: Vec<f64> = dof.iter().map(|d| d.map_or(0.0, |d| u[d])).collect();
    let hole_value = if has_hole { u[m - 1] } else { 0.0 };
    let torsion_constant = f.iter().zip(&u).map(|(a, b)| a * b).sum();
    Ok(TorsionSolution { nodes, triangles, phi, hole_value, torsion_constant })
}

fn segment_distance(p: [f64; 2], a: [f64; 2], b: [f64; 2]) -> f64 {
    let (dx, dz) = (b[0] - a[0], b[1] - a[1]);
    let len2 = dx * dx + dz * dz;
    let t = if len2 > 0.0 { (((p[0] - a[0]) * dx + (p[1] - a[1]) * dz) / len2).clamp(0.0, 1.0) } else { 0.0 };
    (p[0] - a[0] - t * dx).hypot(p[1] - a[1] - t * dz)
}

fn polygon_distance(p: [f64; 2], poly: &Polygon) -> f64 {
    let n = poly.len();
    (0..n).map(|i| segment_distance(p, poly.0[i], poly.0[(i + 1) % n])).fold(f64::INFINITY, f64::min)
}

/// Zero inside or on the triangle, else the distance to its nearest edge.
fn point_triangle_distance(p: [f64; 2], a: [f64; 2], b: [f64; 2], c: [f64; 2]) -> f64 {
    let o = [orient(a, b, p), orient(b, c, p), orient(c, a, p)];
    if o.iter().all(|&s| s >= 0.0) || o.iter().all(|&s| s <= 0.0) {
        return 0.0;
    }
    segment_distance(p, a, b).min(segment_distance(p, b, c)).min(segment_distance(p, c, a))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::polygon::ellipse;

    fn rel(value: f64, exact: f64) -> f64 {
        (value - exact) / exact
    }

    fn rectangle(a: f64, b: f64, c: [f64; 2]) -> Polygon {
        let (h, w) = (a / 2.0, b / 2.0);
        Polygon(vec![[c[0] - h, c[1] - w], [c[0] + h, c[1] - w], [c[0] + h, c[1] + w], [c[0] - h, c[1] + w]])
    }

    /// Series for a full-side a × b rectangle, a ≥ b (Timoshenko & Goodier).
    fn rectangle_k(a: f64, b: f64) -> f64 {
        let sum: f64 = (0..200).map(|k| (2 * k + 1) as f64).map(|n| (n * PI * a / (2.0 * b)).tanh() / n.powi(5)).sum();
        a * b.powi(3) * (1.0 / 3.0 - 64.0 / PI.powi(5) * (b / a) * sum)
    }

    fn ellipse_k(a: f64, b: f64) -> f64 {
        PI * a.powi(3) * b.powi(3) / (a * a + b * b)
    }

    fn mesh_area(s: &TorsionSolution) -> f64 {
        s.triangles.iter().map(|t| 0.5 * shape_gradients([s.nodes[t[0]], s.nodes[t[1]], s.nodes[t[2]]]).2.abs()).sum()
    }

    #[test]
    fn solid_circle() {
        // 256-gon: its area is 1e-4 below the circle's and K (∝ A²) ~2e-4 below, inside the 0.5 %
        // budget. K_h is also a lower bound: the polygon lies inside the circle and FE underestimates.
        let r = 0.012;
        let s = prandtl_torsion(&ellipse(r, r, [0.003, -0.002], 256), None, 2.0 * r / 40.0).unwrap();
        let e = rel(s.torsion_constant, PI * r.powi(4) / 2.0);
        println!("circle: {} triangles, rel err {e:.2e}", s.triangles.len());
        assert!(e < 0.0 && e > -5e-3, "{e}");
        assert_eq!(s.hole_value, 0.0);
    }

    #[test]
    fn hollow_circle() {
        // Concentric tube: K = π(R⁴ − r⁴)/2 and φ₁ = (R² − r²)/2. Both 256-gons, 0.5 % budget.
        let (ro, ri) = (0.012, 0.006);
        let outer = ellipse(ro, ro, [0.0, 0.0], 256);
        let hole = ellipse(ri, ri, [0.0, 0.0], 256);
        let s = prandtl_torsion(&outer, Some(&hole), 2.0 * ro / 40.0).unwrap();
        let e = rel(s.torsion_constant, PI * (ro.powi(4) - ri.powi(4)) / 2.0);
        let e1 = rel(s.hole_value, (ro * ro - ri * ri) / 2.0);
        println!("hollow circle: {} triangles, K rel err {e:.2e}, phi1 rel err {e1:.2e}", s.triangles.len());
        assert!(e.abs() < 5e-3, "{e}");
        assert!(e1.abs() < 5e-3, "{e1}");
        // the hole must be excluded by the mesh: its area equals the annulus polygon area
        let area = outer.moments().a - hole.moments().a;
        assert!(rel(mesh_area(&s), area).abs() < 1e-12);
    }

    #[test]
    fn solid_ellipse() {
        // K = π a³b³/(a² + b²); 256-gon as for the circle, 0.5 % budget.
        let (a, b) = (0.015, 0.009);
        let s = prandtl_torsion(&ellipse(a, b, [0.01, 0.0], 256), None, 2.0 * a / 40.0).unwrap();
        let e = rel(s.torsion_constant, ellipse_k(a, b));
        println!("ellipse: {} triangles, rel err {e:.2e}", s.triangles.len());
        assert!(e < 0.0 && e > -5e-3, "{e}");
    }

    #[test]
    fn rectangles() {
        // The polygon is exact here, so all the error is the FE's, about 0.7·(h/b)² for the
        // slender ones. (diagonal)/40 would leave a 10:1 strip only 4 edges across the width that
        // governs K, so the target edge is capped at (shorter side)/15. 0.5 % budget.
        let b = 0.01;
        for ratio in [1.0, 2.0, 5.0, 10.0] {
            let a = ratio * b;
            let poly = rectangle(a, b, [0.002, 0.001]);
            let exact = rectangle_k(a, b);
            let h = (a.hypot(b) / 40.0).min(b / 15.0);
            let s = prandtl_torsion(&poly, None, h).unwrap();
            let e = rel(s.torsion_constant, exact);
            println!("rectangle {ratio}:1, h = {:.3} b, {} triangles, rel err {e:.2e}", h / b, s.triangles.len());
            assert!(e < 0.0 && e > -5e-3, "{ratio}: {e}");
        }
    }

    #[test]
    fn thin_walled_tube_matches_bredt() {
        // t/R = 0.05: Bredt's K = 4 A_m² t / s = 2π R_m³ t differs from the exact tube by
        // t²/(4 R_m²) = 0.06 %; allow 2 % for a mesh with about one element across the wall.
        let (rm, t) = (0.01, 0.0005);
        let outer = ellipse(rm + t / 2.0, rm + t / 2.0, [0.0, 0.0], 256);
        let hole = ellipse(rm - t / 2.0, rm - t / 2.0, [0.0, 0.0], 256);
        let s = prandtl_torsion(&outer, Some(&hole), 2.0 * (rm + t / 2.0) / 40.0).unwrap();
        let bredt = 4.0 * (PI * rm * rm).powi(2) * t / (2.0 * PI * rm);
        let e = rel(s.torsion_constant, bredt);
        println!("thin tube: {} triangles, rel err vs Bredt {e:.2e}", s.triangles.len());
        assert!(e.abs() < 2e-2, "{e}");
    }

    #[test]
    fn error_decreases_as_h_squared() {
        // Linear elements: energy error O(h²), so halving h divides the error by ~4; require > 3.
        // The ellipse has 1024 vertices so that the polygon's own deficit (~1e-5 in K) stays well
        // below the FE error at both resolutions.
        let (a, b) = (0.015, 0.009);
        let poly = ellipse(a, b, [0.0, 0.0], 1024);
        let exact = ellipse_k(a, b);
        let h = 2.0 * a / 20.0;
        let e1 = rel(prandtl_torsion(&poly, None, h).unwrap().torsion_constant, exact).abs();
        let e2 = rel(prandtl_torsion(&poly, None, h / 2.0).unwrap().torsion_constant, exact).abs();
        println!("convergence: err(h) {e1:.2e}, err(h/2) {e2:.2e}, ratio {:.2}", e1 / e2);
        assert!(e1 / e2 > 3.0, "{e1} {e2}");
    }

    #[test]
    fn boundary_gradient_of_circle() {
        // φ = (R² − r²)/2: ∇φ = −r, |∇φ| = R at the surface. Element values are taken inside the
        // boundary elements (about h/3 in), so allow 3 %; the direction must be inward.
        let r = 0.012;
        let c = [0.003, -0.002];
        let s = prandtl_torsion(&ellipse(r, r, c, 256), None, 2.0 * r / 40.0).unwrap();
        let g = s.gradient_at([c[0] + r, c[1]]);
        let e = rel(g[0].hypot(g[1]), r);
        let emax = rel(s.max_boundary_gradient(), r);
        println!("circle surface gradient: rel err {e:.2e}, max boundary gradient rel err {emax:.2e}");
        assert!(e.abs() < 3e-2, "{e}");
        assert!(emax.abs() < 3e-2, "{emax}");
        assert!(g[0] < 0.0 && g[1].abs() < 0.1 * r, "{g:?}");
        // just outside the contour: the nearest element
        let g_out = s.gradient_at([c[0], c[1] + 1.01 * r]);
        assert!(rel(g_out[0].hypot(g_out[1]), r).abs() < 3e-2 && g_out[1] < 0.0, "{g_out:?}");
    }

    #[test]
    fn orientation_and_position_do_not_matter() {
        // Same mesh input up to vertex order and a shift: K agrees to 1e-3 (meshes differ).
        let p = ellipse(0.015, 0.009, [0.0, 0.0], 128);
        let mut q = p.transformed([1.0, 1.0], [0.05, -0.02]);
        q.0.reverse();
        let k1 = prandtl_torsion(&p, None, 0.00075).unwrap().torsion_constant;
        let k2 = prandtl_torsion(&q, None, 0.00075).unwrap().torsion_constant;
        assert!(rel(k2, k1).abs() < 1e-3, "{k1} {k2}");
    }

    #[test]
    fn approximations() {
        // Exact cases: J and the equivalent ellipse are exact for the concentric tube (to the
        // polygon's 2e-4 deficit); for the ellipse J overestimates K by (a² + b²)²/(4a²b²).
        let (ro, ri) = (0.012, 0.006);
        let outer = ellipse(ro, ro, [0.0, 0.0], 256);
        let hole = ellipse(ri, ri, [0.0, 0.0], 256);
        let exact = PI * (ro.powi(4) - ri.powi(4)) / 2.0;
        assert!(rel(polar_moment_approximation(&outer, Some(&hole)), exact).abs() < 1e-3);
        assert!(rel(equivalent_ellipse_approximation(&outer, Some(&hole)), exact).abs() < 1e-3);
        let (a, b) = (0.015, 0.009);
        let e = ellipse(a, b, [0.0, 0.0], 256).transformed([1.0, 1.0], [0.01, 0.02]);
        assert!(rel(equivalent_ellipse_approximation(&e, None), ellipse_k(a, b)).abs() < 1e-3);
        let j_over_k = (a * a + b * b).powi(2) / (4.0 * a * a * b * b);
        assert!(rel(polar_moment_approximation(&e, None), ellipse_k(a, b) * j_over_k).abs() < 1e-3);
        // An eccentric hole: J and the ellipse fit both miss the FE value (printed for reference).
        let hole_off = ellipse(ri, ri, [0.004, 0.0], 256);
        let fe = prandtl_torsion(&outer, Some(&hole_off), 2.0 * ro / 40.0).unwrap().torsion_constant;
        println!(
            "eccentric tube: FE {fe:.4e}, J {:.4e}, ellipse {:.4e}",
            polar_moment_approximation(&outer, Some(&hole_off)),
            equivalent_ellipse_approximation(&outer, Some(&hole_off))
        );
        assert!(fe < exact);
    }

    #[test]
    fn non_convex_section_with_offset_hole() {
        // Tibia-like trefoil r = R(1 + 0.25 cos 3θ) (concave between the lobes) with an offset
        // elliptical hole: the mesh must cover exactly the material polygon (1e-12, round-off),
        // every contour node must lie on its contour, and K must stay below J (J ≥ K always).
        let r0 = 0.012;
        let outer = Polygon(
            (0..240)
                .map(|i| {
                    let t = 2.0 * PI * i as f64 / 240.0;
                    let r = r0 * (1.0 + 0.25 * (3.0 * t).cos());
                    [r * t.cos(), r * t.sin()]
                })
                .collect(),
        );
        let hole = ellipse(0.004, 0.003, [0.001, 0.0005], 120);
        let s = prandtl_torsion(&outer, Some(&hole), 2.0 * 1.25 * r0 / 40.0).unwrap();
        let area = outer.moments().a - hole.moments().a;
        assert!(rel(mesh_area(&s), area).abs() < 1e-12);
        for (p, &phi) in s.nodes.iter().zip(&s.phi) {
            if phi == 0.0 {
                assert!(polygon_distance(*p, &outer) < 1e-12 * r0);
            } else if phi == s.hole_value {
                assert!(polygon_distance(*p, &hole) < 1e-12 * r0);
            }
        }
        let j = polar_moment_approximation(&outer, Some(&hole));
        println!("trefoil: {} triangles, K/J = {:.3}", s.triangles.len(), s.torsion_constant / j);
        assert!(s.torsion_constant > 0.0 && s.torsion_constant < j);
        // a far too coarse target edge still meshes (angle refinement adds interior nodes)
        assert!(prandtl_torsion(&outer, None, 1.0).is_ok());
    }

    #[test]
    fn invalid_input() {
        // asymmetric, so that its signed area is not zero (a symmetric bow-tie fails as ZeroArea)
        let bowtie = Polygon(vec![[0.0, 0.0], [0.01, 0.01], [0.01, 0.0], [0.0, 0.02]]);
        assert!(matches!(prandtl_torsion(&bowtie, None, 1e-3), Err(TorsionError::InvalidOuter(PolygonError::SelfIntersecting(..)))));
        let outer = ellipse(0.01, 0.01, [0.0, 0.0], 64);
        let outside = ellipse(0.002, 0.002, [0.03, 0.0], 32);
        assert_eq!(prandtl_torsion(&outer, Some(&outside), 1e-3).unwrap_err(), TorsionError::HoleNotInside);
        let crossing = ellipse(0.004, 0.004, [0.009, 0.0], 32);
        assert_eq!(prandtl_torsion(&outer, Some(&crossing), 1e-3).unwrap_err(), TorsionError::HoleNotInside);
        assert_eq!(prandtl_torsion(&outer, Some(&outer), 1e-3).unwrap_err(), TorsionError::HoleNotInside);
        assert!(matches!(prandtl_torsion(&outer, Some(&bowtie), 1e-3), Err(TorsionError::InvalidHole(_))));
        assert!(matches!(prandtl_torsion(&outer, None, 0.0), Err(TorsionError::InvalidTargetEdge(_))));
        assert!(matches!(prandtl_torsion(&outer, None, f64::NAN), Err(TorsionError::InvalidTargetEdge(_))));
        assert!(matches!(prandtl_torsion(&outer, None, 1e-7), Err(TorsionError::MeshFailed(_))));
    }
}
