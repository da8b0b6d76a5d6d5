//! The one mesh and the one linear solver of the section's FE problems (Prandtl torsion,
//! Saint-Venant flexure).
//!
//! The mesh is spade's constrained Delaunay triangulation of the contours: every contour edge
//! is kept as a mesh edge (so material interfaces conform), and the refinement inserts points
//! until no triangle is larger than the equilateral one of the target edge or has an angle
//! below 25°. The FE matrices are stored by profile (skyline) and factored by Cholesky: with
//! the unknowns numbered along the section's major principal axis the profile stays about one
//! mesh strip wide.

use std::collections::HashSet;

use spade::handles::{FixedFaceHandle, InnerTag};
use spade::{AngleLimit, ConstrainedDelaunayTriangulation, Point2, RefinementParameters, Triangulation};

use crate::polygon::Polygon;

/// Minimum triangle angle asked of the refinement: 25° keeps linear elements accurate and the
/// refinement terminates reliably (limits above ~30° may not).
const MIN_ANGLE_DEG: f64 = 25.0;

/// Refuse meshes beyond this many triangles (a target edge far too small for the section).
const MAX_TRIANGLES: f64 = 2.0e6;

/// A refined constrained Delaunay triangulation of contour rings.
pub(super) struct ConstrainedMesh {
    cdt: ConstrainedDelaunayTriangulation<Point2<f64>>,
    /// Faces the refinement left out (outside the outer ring and inside holes), when asked.
    excluded: HashSet<FixedFaceHandle<InnerTag>>,
}

/// The kept triangles, their vertices renumbered in order of first use.
pub(super) struct Triangles<T> {
    pub nodes: Vec<[f64; 2]>,
    pub triangles: Vec<[usize; 3]>,
    /// What the caller's classification returned for each triangle.
    pub tags: Vec<T>,
    /// Node of each triangulation vertex (`usize::MAX`: in no kept triangle). Input vertices
    /// keep their indices (bulk loading preserves the ring order, refinement only appends).
    pub index: Vec<usize>,
}

/// Triangulates `rings` (each ring's edges kept as mesh edges) and refines it to `target_edge`
/// [m]. `area` is the area the refinement covers, for the triangle-count guard;
/// `exclude_outer` has spade drop the faces of even winding number (the outside and, a hole
/// being a second constraint loop, the hole interior) instead of refining them. The error is
/// the reason, for the caller's own error type.
pub(super) fn triangulate(rings: &[&Polygon], target_edge: f64, area: f64, exclude_outer: bool) -> Result<ConstrainedMesh, String> {
    let mut points = Vec::new();
    let mut edges = Vec::new();
    for ring in rings {
        let (start, n) = (points.len(), ring.len());
        points.extend(ring.0.iter().map(|p| Point2::new(p[0], p[1])));
        edges.extend((0..n).map(|i| [start + i, start + (i + 1) % n]));
    }
    let n_input = points.len();
    let mut conflicts = 0usize;
    let mut cdt: ConstrainedDelaunayTriangulation<Point2<f64>> =
        ConstrainedDelaunayTriangulation::try_bulk_load_cdt(points, edges, |_| conflicts += 1).map_err(|e| format!("{e:?}"))?;
    if conflicts > 0 || cdt.num_vertices() != n_input {
        return Err("contour edges overlap or vertices coincide".into());
    }
    let max_area = 3f64.sqrt() / 4.0 * target_edge * target_edge; // equilateral triangle of edge h
    let expected = area / max_area;
    if expected > MAX_TRIANGLES {
        return Err(format!("target edge {target_edge} m would need ~{expected:.0} triangles"));
    }
    let params = RefinementParameters::<f64>::new()
        .exclude_outer_faces(exclude_outer)
        .with_angle_limit(AngleLimit::from_deg(MIN_ANGLE_DEG))
        .with_max_allowed_area(max_area)
        .with_max_additional_vertices(4 * expected as usize + 10 * n_input + 100);
    let result = cdt.refine(params);
    if !result.refinement_complete {
        return Err("refinement ran out of vertices".into());
    }
    Ok(ConstrainedMesh { cdt, excluded: result.excluded_faces.into_iter().collect() })
}

impl ConstrainedMesh {
    /// The triangles not excluded for which `classify` (given the three vertices) returns a tag.
    pub(super) fn triangles<T>(&self, mut classify: impl FnMut([[f64; 2]; 3]) -> Option<T>) -> Triangles<T> {
        let mut out =
            Triangles { nodes: Vec::new(), triangles: Vec::new(), tags: Vec::new(), index: vec![usize::MAX; self.cdt.num_vertices()] };
        for face in self.cdt.inner_faces() {
            if self.excluded.contains(&face.fix()) {
                continue;
            }
            let v = face.vertices();
            let Some(tag) = classify(v.map(|v| [v.position().x, v.position().y])) else { continue };
            let mut tri = [0; 3];
            for (k, v) in v.iter().enumerate() {
                let i = v.fix().index();
                if out.index[i] == usize::MAX {
                    out.index[i] = out.nodes.len();
                    out.nodes.push([v.position().x, v.position().y]);
                }
                tri[k] = out.index[i];
            }
            out.triangles.push(tri);
            out.tags.push(tag);
        }
        out
    }

    /// Triangulation vertices on contour edges, edge by edge (refinement splits a constraint
    /// edge into constraint edges, so these are exactly the contour nodes).
    pub(super) fn contour_vertices(&self) -> impl Iterator<Item = usize> + '_ {
        self.cdt.undirected_edges().filter(|e| e.is_constraint_edge()).flat_map(|e| e.vertices().map(|v| v.fix().index()))
    }
}

/// Linear-triangle shape function gradients: ∂N_i/∂x = b_i / 2A, ∂N_i/∂z = c_i / 2A, with the
/// signed doubled area 2A (positive counter-clockwise).
pub(super) fn shape_gradients(p: [[f64; 2]; 3]) -> ([f64; 3], [f64; 3], f64) {
    let b = [p[1][1] - p[2][1], p[2][1] - p[0][1], p[0][1] - p[1][1]];
    let c = [p[2][0] - p[1][0], p[0][0] - p[2][0], p[1][0] - p[0][0]];
    (b, c, b[0] * c[1] - b[1] * c[0])
}

/// A symmetric positive definite matrix in profile storage: row i holds columns
/// `first[i]..=i` of the lower triangle, at `l[start[i]..start[i + 1]]`.
pub(super) struct Skyline {
    first: Vec<usize>,
    start: Vec<usize>,
    l: Vec<f64>,
}

impl Skyline {
    /// The zero matrix on the profile of linear triangles: node `a` of a triangle is unknown
    /// `dof[a]` (None: held), `m` unknowns.
    pub(super) fn new(m: usize, triangles: &[[usize; 3]], dof: &[Option<usize>]) -> Skyline {
        let mut first: Vec<usize> = (0..m).collect();
        for t in triangles {
            for &a in t {
                for &b in t {
                    if let (Some(i), Some(j)) = (dof[a], dof[b]) {
                        first[i] = first[i].min(j);
                    }
                }
            }
        }
        let mut start = vec![0usize; m + 1];
        for i in 0..m {
            start[i + 1] = start[i] + (i - first[i] + 1);
        }
        Skyline { l: vec![0.0; start[m]], first, start }
    }

    /// Adds `v` to entry (i, j), j ≤ i.
    pub(super) fn add(&mut self, i: usize, j: usize, v: f64) {
        self.l[self.start[i] + j - self.first[i]] += v;
    }

    /// In-place Cholesky L Lᵀ; the error names the row where the matrix is not positive
    /// definite.
    pub(super) fn factor(&mut self) -> Result<(), String> {
        let (l, start, first) = (&mut self.l, &self.start, &self.first);
        for i in 0..first.len() {
            let fi = first[i];
            for j in fi..=i {
                let fj = first[j];
                let k0 = fi.max(fj);
                let (ri, rj, len) = (start[i] + k0 - fi, start[j] + k0 - fj, j - k0);
                let s = dot(&l[ri..ri + len], &l[rj..rj + len]);
                let idx = start[i] + j - fi;
                let v = l[idx] - s;
                if j < i {
                    l[idx] = v / l[start[j + 1] - 1];
                } else if v > 0.0 {
                    l[idx] = v.sqrt();
                } else {
                    return Err(format!("matrix not positive definite at row {i}"));
                }
            }
        }
        Ok(())
    }

    /// Solves L Lᵀ u = f with the factor from [`Skyline::factor`].
    pub(super) fn solve(&self, f: &[f64]) -> Vec<f64> {
        let (l, start, first) = (&self.l, &self.start, &self.first);
        let m = first.len();
        let mut u = f.to_vec();
        for i in 0..m {
            let row = &l[start[i]..start[i + 1]];
            let s = dot(&row[..row.len() - 1], &u[first[i]..i]);
            u[i] = (u[i] - s) / row[row.len() - 1];
        }
        for i in (0..m).rev() {
            let row = &l[start[i]..start[i + 1]];
            u[i] /= row[row.len() - 1];
            let ui = u[i];
            for (uk, lk) in u[first[i]..i].iter_mut().zip(row) {
                *uk -= lk * ui;
            }
        }
        u
    }
}

/// Dot product with four partial sums, so the compiler can vectorise the factorisation's inner loop.
fn dot(a: &[f64], b: &[f64]) -> f64 {
    let mut s = [0.0; 4];
    let (ca, cb) = (a.chunks_exact(4), b.chunks_exact(4));
    let tail: f64 = ca.remainder().iter().zip(cb.remainder()).map(|(x, y)| x * y).sum();
    for (x, y) in ca.zip(cb) {
        for k in 0..4 {
            s[k] += x[k] * y[k];
        }
    }
    (s[0] + s[1]) + (s[2] + s[3]) + tail
}
