//! The solid tibia: sparse stiffness and consistent mass of a tetrahedral mesh with
//! transversely isotropic bone (long axis per element), plus marrow carried as rigid slabs.
//!
//! Assembly writes straight into a compressed-column pattern built from the node graph (3×3
//! blocks), so a 10⁵-DOF mesh needs no triplet list. Both triangles are stored.

use faer::sparse::{SparseColMat, SymbolicSparseColMat};
use nalgebra::{DMatrix, Matrix3, Matrix6, SMatrix, Vector3};

use crate::solid::TetMesh;
use crate::solid::{b_matrix, gradients, mass, Mat12};
use crate::solid::{loft, LoftError, LoftOptions, LoftedMesh, MarrowSlab, CANCELLOUS, CORTICAL};
use crate::solid::{MaterialError, TransverselyIsotropic};
use crate::subject::Subject;

pub type Sparse = SparseColMat<usize, f64>;

/// One element set's material.
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct SolidMaterial {
    pub elastic: TransverselyIsotropic,
    /// [kg/m³]
    pub density: f64,
}

#[derive(Debug, thiserror::Error)]
pub enum SolidError {
    #[error(transparent)]
    Loft(#[from] LoftError),
    #[error(transparent)]
    Material(#[from] MaterialError),
    #[error("element set `{0}` has no material (known: cortical, cancellous)")]
    UnknownSet(String),
    #[error("tet {0}: {1}")]
    Element(usize, String),
    #[error("{0}")]
    Other(String),
}

/// An assembled solid model.
pub struct SolidModel {
    pub mesh: TetMesh,
    /// Unit long axis per tet.
    pub axis: Vec<[f64; 3]>,
    /// Material per element set (same order as `mesh.element_sets`).
    pub materials: Vec<SolidMaterial>,
    pub marrow: Vec<MarrowSlab>,
    pub marrow_density: f64,
    pub k: Sparse,
    pub m: Sparse,
}

/// `[a]×` with `[a]× b = a × b`.
pub fn skew(a: Vector3<f64>) -> Matrix3<f64> {
    Matrix3::new(0.0, -a.z, a.y, a.z, 0.0, -a.x, -a.y, a.x, 0.0)
}

/// Least-squares rigid motion of a point cloud: `[t; θ] = P u` with `u_i ≈ t + θ × (x_i − c)`,
/// `c` the mean of the points. Returns `(c, P)` with P 6 × 3n.
pub fn rigid_fit(points: &[[f64; 3]], weights: Option<&[f64]>) -> Option<(Vector3<f64>, DMatrix<f64>)> {
    let n = points.len();
    let w: Vec<f64> = weights.map_or(vec![1.0; n], |w| w.to_vec());
    let wsum: f64 = w.iter().sum();
    let c = points.iter().zip(&w).fold(Vector3::zeros(), |a, (p, wi)| a + Vector3::from(*p) * *wi) / wsum;
    let mut j = Matrix3::zeros();
    for (p, wi) in points.iter().zip(&w) {
        let r = Vector3::from(*p) - c;
        j += (Matrix3::identity() * r.norm_squared() - r * r.transpose()) * *wi;
    }
    let ji = j.try_inverse()?;
    let mut pm = DMatrix::zeros(6, 3 * n);
    for (i, (p, wi)) in points.iter().zip(&w).enumerate() {
        let r = Vector3::from(*p) - c;
        let blk = ji * skew(r) * *wi;
        for a in 0..3 {
            pm[(a, 3 * i + a)] = *wi / wsum;
            for b in 0..3 {
                pm[(3 + a, 3 * i + b)] = blk[(a, b)];
            }
        }
    }
    Some((c, pm))
}

/// Compressed-column pattern of 3×3 node blocks.
struct Pattern {
    /// sorted neighbour nodes (self included) of each node
    adj: Vec<Vec<usize>>,
    col_ptr: Vec<usize>,
}

impl Pattern {
    fn new(n_nodes: usize, groups: impl Iterator<Item = Vec<usize>>) -> Pattern {
        let mut adj: Vec<Vec<usize>> = vec![Vec::new(); n_nodes];
        for g in groups {
            for &a in &g {
                adj[a].extend_from_slice(&g);
            }
        }
        for a in &mut adj {
            a.sort_unstable();
            a.dedup();
        }
        let mut col_ptr = vec![0];
        for a in &adj {
            for _ in 0..3 {
                col_ptr.push(col_ptr.last().unwrap() + 3 * a.len());
            }
        }
        Pattern { adj, col_ptr }
    }
    fn row_idx(&self) -> Vec<usize> {
        let mut r = Vec::with_capacity(*self.col_ptr.last().unwrap());
        for a in &self.adj {
            for _ in 0..3 {
                for &b in a {
                    r.extend([3 * b, 3 * b + 1, 3 * b + 2]);
                }
            }
        }
        r
    }
    /// Adds `v` at (row dof 3b+i, column dof 3a+j).
    #[inline]
    fn pos(&self, b: usize, i: usize, a: usize, j: usize) -> usize {
        let k = self.adj[a].binary_search(&b).expect("pattern holds every element pair");
        self.col_ptr[3 * a + j] + 3 * k + i
    }
    fn finish(&self, values: Vec<f64>) -> Sparse {
        let n = 3 * self.adj.len();
        let sym = SymbolicSparseColMat::new_checked(n, n, self.col_ptr.clone(), None, self.row_idx());
        SparseColMat::new(sym, values)
    }
}

impl SolidModel {
    /// Lofts the subject's solid twin and assembles it with the subject's own materials
    /// ([`TransverselyIsotropic::from_beam`]: the beam's E and G along the axis).
    pub fn from_subject(subject: &Subject, options: &LoftOptions) -> Result<SolidModel, SolidError> {
        let lofted = loft(subject, options)?;
        let m = &subject.materials;
        let cortical = SolidMaterial {
            elastic: TransverselyIsotropic::from_beam(&m.compact, m.compact.youngs_modulus.mean),
            density: m.compact.density.mean,
        };
        let cancellous = SolidMaterial {
            elastic: TransverselyIsotropic::from_beam(&m.cancellous, m.cancellous.youngs_modulus.mean),
            density: m.cancellous.density.mean,
        };
        Self::from_lofted(lofted, &[(CORTICAL, cortical), (CANCELLOUS, cancellous)], m.marrow.density.mean)
    }

    /// Assembles a lofted mesh with materials named by element set.
    pub fn from_lofted(l: LoftedMesh, materials: &[(&str, SolidMaterial)], marrow_density: f64) -> Result<SolidModel, SolidError> {
        let mats = l
            .mesh
            .element_sets
            .iter()
            .map(|s| materials.iter().find(|(n, _)| n == s).map(|(_, m)| *m).ok_or_else(|| SolidError::UnknownSet(s.clone())))
            .collect::<Result<Vec<_>, _>>()?;
        Self::assemble(l.mesh, l.axis, mats, l.marrow, marrow_density)
    }

    /// Assembles K and M.
    pub fn assemble(
        mesh: TetMesh,
        axis: Vec<[f64; 3]>,
        materials: Vec<SolidMaterial>,
        marrow: Vec<MarrowSlab>,
        marrow_density: f64,
    ) -> Result<SolidModel, SolidError> {
        for (i, (m, name)) in materials.iter().zip(&mesh.element_sets).enumerate() {
            m.elastic.validate(&format!("materials.{name}"))?;
            if !(m.density.is_finite() && m.density > 0.0) {
                return Err(SolidError::Other(format!("materials.{name}.density: must be positive, found {} (set {i})", m.density)));
            }
        }
        if axis.len() != mesh.tets.len() {
            return Err(SolidError::Other(format!("{} axes for {} tets", axis.len(), mesh.tets.len())));
        }
        let groups = mesh.tets.iter().map(|t| t.to_vec()).chain(marrow.iter().map(|s| s.nodes.clone()));
        let pat = Pattern::new(mesh.nodes.len(), groups);
        let nnz = *pat.col_ptr.last().unwrap();
        let (mut kv, mut mv) = (vec![0.0; nnz], vec![0.0; nnz]);
        // D per (set, axis) is cheap enough to form per tet.
        for (e, t) in mesh.tets.iter().enumerate() {
            let p = t.map(|i| mesh.nodes[i]);
            let mat = &materials[mesh.tet_set[e]];
            let d: Matrix6<f64> = mat.elastic.stiffness_along(axis[e]);
            let (g, vol) = gradients(&p).map_err(|err| SolidError::Element(e, err.to_string()))?;
            let b = b_matrix(&g);
            let ke: Mat12 = b.transpose() * d * b * vol;
            let me = mass(vol, mat.density);
            for (ia, &a) in t.iter().enumerate() {
                for (ib, &bn) in t.iter().enumerate() {
                    for i in 0..3 {
                        for j in 0..3 {
                            let pos = pat.pos(bn, i, a, j);
                            kv[pos] += 0.5 * (ke[(3 * ib + i, 3 * ia + j)] + ke[(3 * ia + j, 3 * ib + i)]);
                            mv[pos] += me[(3 * ib + i, 3 * ia + j)];
                        }
                    }
                }
            }
        }
        for s in &marrow {
            let mb = marrow_mass(&mesh.nodes, s, marrow_density)
                .ok_or_else(|| SolidError::Other("marrow slab bordered by collinear nodes".into()))?;
            for (ia, &a) in s.nodes.iter().enumerate() {
                for (ib, &bn) in s.nodes.iter().enumerate() {
                    for i in 0..3 {
                        for j in 0..3 {
                            mv[pat.pos(bn, i, a, j)] += mb[(3 * ib + i, 3 * ia + j)];
                        }
                    }
                }
            }
        }
        let k = pat.finish(kv);
        let m = pat.finish(mv);
        Ok(SolidModel { mesh, axis, materials, marrow, marrow_density, k, m })
    }

    /// The marrow slabs' part of M as low-rank terms (M = M₀ + Σ GᵀG).
    pub fn marrow_terms(&self) -> Result<Vec<crate::sparse::LowRankMass>, SolidError> {
        let mut out = Vec::new();
        for s in &self.marrow {
            let term = marrow_term(&self.mesh.nodes, s, self.marrow_density)
                .ok_or_else(|| SolidError::Other("marrow slab bordered by collinear nodes".into()))?;
            out.extend(term);
        }
        Ok(out)
    }

    pub fn ndof(&self) -> usize {
        3 * self.mesh.nodes.len()
    }

    /// Rigid-body modes about the origin (3N × 6): translations X, Y, Z, rotations X, Y, Z.
    pub fn rigid_body_modes(&self) -> DMatrix<f64> {
        rigid_body_modes(&self.mesh.nodes)
    }

    /// Strain (Voigt, engineering shears) of tet `e` from full nodal displacements.
    pub fn element_strain(&self, e: usize, u: &[f64]) -> [f64; 6] {
        let t = self.mesh.tets[e];
        let (g, _) = gradients(&t.map(|i| self.mesh.nodes[i])).expect("assembled tets are valid");
        let b = b_matrix(&g);
        let ue = SMatrix::<f64, 12, 1>::from_fn(|r, _| u[3 * t[r / 3] + r % 3]);
        let e = b * ue;
        [e[0], e[1], e[2], e[3], e[4], e[5]]
    }

    /// The strain-displacement row of tet `e` weighted by a Voigt vector `w`: `w·ε = row·u`,
    /// as (dof, value) pairs.
    pub fn strain_row(&self, e: usize, w: &[f64; 6]) -> Vec<(usize, f64)> {
        let t = self.mesh.tets[e];
        let (g, _) = gradients(&t.map(|i| self.mesh.nodes[i])).expect("assembled tets are valid");
        let b = b_matrix(&g);
        (0..12)
            .map(|c| {
                let v: f64 = (0..6).map(|r| w[r] * b[(r, c)]).sum();
                (3 * t[c / 3] + c % 3, v)
            })
            .collect()
    }

    /// Tets on either side of the plane through `x` normal to Y that hold `x` best (largest
    /// smallest barycentric coordinate): below first, then above; one if `x` is on an end.
    pub fn tets_at(&self, x: [f64; 3]) -> Vec<usize> {
        let mut best: [Option<(usize, f64)>; 2] = [None, None];
        for (e, t) in self.mesh.tets.iter().enumerate() {
            let p = t.map(|i| self.mesh.nodes[i]);
            let (ymin, ymax) = p.iter().fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), q| (a.min(q[1]), b.max(q[1])));
            if x[1] < ymin - 1e-9 || x[1] > ymax + 1e-9 {
                continue;
            }
            let yc = p.iter().map(|q| q[1]).sum::<f64>() / 4.0;
            let side = usize::from(yc > x[1]);
            let bary = crate::solid::barycentric(&p, x);
            let score = bary.iter().copied().fold(f64::INFINITY, f64::min);
            if best[side].is_none_or(|(_, s)| score > s) {
                best[side] = Some((e, score));
            }
        }
        best.iter().flatten().map(|(e, _)| *e).collect()
    }

    /// Total mass from the rigid translation: `1ᵀ M 1` along Y.
    pub fn total_mass(&self) -> f64 {
        let r = self.rigid_body_modes();
        let y = r.column(1).into_owned();
        let my = spmv(&self.m, y.as_slice());
        y.iter().zip(&my).map(|(a, b)| a * b).sum()
    }
}

/// Rigid-body modes of points about the origin (3N × 6).
pub fn rigid_body_modes(nodes: &[[f64; 3]]) -> DMatrix<f64> {
    let mut r = DMatrix::zeros(3 * nodes.len(), 6);
    for (n, p) in nodes.iter().enumerate() {
        for k in 0..3 {
            r[(3 * n + k, k)] = 1.0;
        }
        // θ × p
        let (x, y, z) = (p[0], p[1], p[2]);
        r[(3 * n + 1, 3)] = -z;
        r[(3 * n + 2, 3)] = y;
        r[(3 * n, 4)] = z;
        r[(3 * n + 2, 4)] = -x;
        r[(3 * n, 5)] = -y;
        r[(3 * n + 1, 5)] = x;
    }
    r
}

/// Mass matrix (3n × 3n over the slab's nodes) of a marrow slab moving as the rigid body
/// that best fits its bordering nodes: `Pᵀ M_rb P`.
pub fn marrow_mass(nodes: &[[f64; 3]], s: &MarrowSlab, rho: f64) -> Option<DMatrix<f64>> {
    let (p, mrb) = marrow_rigid_body(nodes, s, rho)?;
    Some(p.transpose() * mrb * p)
}

/// The same mass as `Gᵀ G` (G = Λ^½ Vᵀ P with `M_rb = V Λ Vᵀ`, rank ≤ 6, × 3n), on the slab's
/// node DOFs: the form the Sturm check uses to keep the slab's all-to-all coupling out of its
/// factor. `Some(None)` for a massless slab (marrow density 0).
pub fn marrow_term(nodes: &[[f64; 3]], s: &MarrowSlab, rho: f64) -> Option<Option<crate::sparse::LowRankMass>> {
    let (p, mrb) = marrow_rigid_body(nodes, s, rho)?;
    let e = nalgebra::SymmetricEigen::new(mrb);
    let top = e.eigenvalues.iter().fold(0.0f64, |a, &v| a.max(v));
    let keep: Vec<usize> = (0..6).filter(|&i| e.eigenvalues[i] > 1e-14 * top).collect();
    if keep.is_empty() {
        return Some(None);
    }
    let root = DMatrix::from_fn(keep.len(), 6, |r, c| e.eigenvalues[keep[r]].sqrt() * e.eigenvectors[(c, keep[r])]);
    let dofs = s.nodes.iter().flat_map(|&i| [3 * i, 3 * i + 1, 3 * i + 2]).collect();
    Some(Some(crate::sparse::LowRankMass { dofs, g: root * p }))
}

/// The slab's rigid-fit map P (6 × 3n) and its rigid-body mass M_rb (6 × 6).
fn marrow_rigid_body(nodes: &[[f64; 3]], s: &MarrowSlab, rho: f64) -> Option<(DMatrix<f64>, DMatrix<f64>)> {
    let pts: Vec<[f64; 3]> = s.nodes.iter().map(|&i| nodes[i]).collect();
    let (c, p) = rigid_fit(&pts, None)?;
    let m = rho * s.volume;
    let f = Vector3::from(s.first_moment) * rho; // ∫ρ x
    let sm = Vector3::from(f) - c * m; // ∫ρ (x − c)
    let mut second = Matrix3::from_fn(|a, b| s.second_moment[a][b] * rho); // ∫ρ x xᵀ
    second = second - c * f.transpose() - f * c.transpose() + c * c.transpose() * m; // ∫ρ s sᵀ
    let jc = Matrix3::identity() * second.trace() - second;
    let mut mrb = DMatrix::zeros(6, 6);
    for a in 0..3 {
        mrb[(a, a)] = m;
    }
    let sk = skew(sm);
    for a in 0..3 {
        for b in 0..3 {
            mrb[(a, 3 + b)] = -sk[(a, b)];
            mrb[(3 + a, b)] = sk[(a, b)];
            mrb[(3 + a, 3 + b)] = jc[(a, b)];
        }
    }
    Some((p, mrb))
}

/// `y = A x` for a column-compressed matrix.
pub fn spmv(a: &Sparse, x: &[f64]) -> Vec<f64> {
    let mut y = vec![0.0; a.nrows()];
    let s = a.symbolic();
    let cp = s.col_ptr();
    let ri = s.row_idx();
    let v = a.val();
    for j in 0..a.ncols() {
        let xj = x[j];
        if xj == 0.0 {
            continue;
        }
        for k in cp[j]..cp[j + 1] {
            y[ri[k]] += v[k] * xj;
        }
    }
    y
}

/// Dense copy (tests and small meshes).
pub fn to_dense(a: &Sparse) -> DMatrix<f64> {
    let mut d = DMatrix::zeros(a.nrows(), a.ncols());
    let s = a.symbolic();
    let (cp, ri, v) = (s.col_ptr(), s.row_idx(), a.val());
    for j in 0..a.ncols() {
        for k in cp[j]..cp[j + 1] {
            d[(ri[k], j)] += v[k];
        }
    }
    d
}
