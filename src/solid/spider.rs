//! Rigid spiders: how a 6-DOF joint port (knee, ankle) drives the surface nodes of a solid
//! mesh's metaphysis, as seed 002's "many massless rigid beams".
//!
//! Both couplings are master–slave transformations `u = T w`, `w = [ports (6 each) | free
//! DOFs]`, with T sparse, so `Kw = Tᵀ K T` stays sparse and the port DOFs are the
//! Craig–Bampton boundary:
//! - **Rigid** (RBE2-like): every surface node follows the port rigidly,
//!   `u_s = u_p + θ_p × (x_s − x_p)`. The face cannot deform: it stiffens the end.
//! - **Averaging** (RBE3-like): the port moves as the weighted least-squares rigid fit of the
//!   surface nodes (weights = tributary face areas), six constraints only, so the surface
//!   deforms freely and a port load reaches the nodes as `Wᵀ P` (uniform traction for a force
//!   through the face centroid) without stiffening. Because the port must be independent for
//!   Craig–Bampton, six well-conditioned surface DOFs are made dependent instead (Nastran's
//!   "UM" choice): `u_d = W_d⁻¹ (u_p − W_o u_o)`.

use nalgebra::{DMatrix, Vector3};

use crate::solid::TetMesh;
use crate::solid::{rigid_fit, skew, Sparse};
use crate::subject::Port;

#[derive(Clone, Copy, Debug, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Coupling {
    Rigid,
    Averaging,
}

/// A port tied to surface nodes.
#[derive(Clone, Debug, PartialEq)]
pub struct Spider {
    pub port: Port,
    pub nodes: Vec<usize>,
    /// Averaging weights per node (ignored by rigid coupling).
    pub weights: Vec<f64>,
    pub coupling: Coupling,
}

#[derive(Debug, thiserror::Error, PartialEq)]
pub enum SpiderError {
    #[error("port `{0}`: no surface nodes")]
    Empty(String),
    #[error("node {0} is tied to two ports (`{1}` and `{2}`)")]
    Shared(usize, String, String),
    #[error("port `{0}`: the surface nodes are collinear, a rigid fit is undefined")]
    Degenerate(String),
    #[error("port `{0}`: node {1} does not exist")]
    Node(String, usize),
}

/// Tributary area of each node on the tet faces that lie wholly in `nodes` (a third of each
/// face's area per vertex); equal weights if some node is on no such face.
pub fn face_weights(mesh: &TetMesh, nodes: &[usize]) -> Vec<f64> {
    let index: std::collections::HashMap<usize, usize> = nodes.iter().enumerate().map(|(k, &n)| (n, k)).collect();
    let mut w = vec![0.0; nodes.len()];
    for t in &mesh.tets {
        for skip in 0..4 {
            let f: Vec<usize> = (0..4).filter(|&i| i != skip).map(|i| t[i]).collect();
            if let (Some(&a), Some(&b), Some(&c)) = (index.get(&f[0]), index.get(&f[1]), index.get(&f[2])) {
                let p = f.iter().map(|&i| Vector3::from(mesh.nodes[i])).collect::<Vec<_>>();
                let area = 0.5 * (p[1] - p[0]).cross(&(p[2] - p[0])).norm();
                for k in [a, b, c] {
                    w[k] += area / 3.0;
                }
            }
        }
    }
    if w.iter().any(|&x| x <= 0.0) {
        return vec![1.0; nodes.len()];
    }
    w
}

/// `u = T w` as sparse rows: for each full DOF, its (w column, coefficient) pairs.
#[derive(Clone, Debug)]
pub struct Tied {
    pub rows: Vec<Vec<(usize, f64)>>,
    pub n_w: usize,
    /// Port DOFs: the first `n_boundary` entries of `w`.
    pub n_boundary: usize,
    pub ports: Vec<Port>,
}

/// The averaging map `u_p = W u_s` (6 × 3n) for a port at `xp`.
pub fn averaging_map(points: &[[f64; 3]], weights: &[f64], xp: [f64; 3]) -> Option<DMatrix<f64>> {
    let (c, p) = rigid_fit(points, Some(weights))?;
    let d = Vector3::from(xp) - c;
    let mut a = DMatrix::<f64>::identity(6, 6);
    let sk = skew(d);
    for i in 0..3 {
        for j in 0..3 {
            a[(i, 3 + j)] = -sk[(i, j)];
        }
    }
    Some(a * p)
}

impl Tied {
    pub fn new(nodes: &[[f64; 3]], spiders: &[Spider]) -> Result<Tied, SpiderError> {
        let n_full = 3 * nodes.len();
        let nb = 6 * spiders.len();
        let mut owner: Vec<Option<usize>> = vec![None; nodes.len()];
        for (k, s) in spiders.iter().enumerate() {
            if s.nodes.is_empty() {
                return Err(SpiderError::Empty(s.port.name.clone()));
            }
            for &n in &s.nodes {
                if n >= nodes.len() {
                    return Err(SpiderError::Node(s.port.name.clone(), n));
                }
                if let Some(o) = owner[n] {
                    return Err(SpiderError::Shared(n, spiders[o].port.name.clone(), s.port.name.clone()));
                }
                owner[n] = Some(k);
            }
        }
        // dependent DOFs and their rows in terms of full-DOF indices (port DOFs as n_full + ..)
        let mut dependent: Vec<Option<Vec<(usize, f64)>>> = vec![None; n_full];
        for (k, s) in spiders.iter().enumerate() {
            let pc = n_full + 6 * k; // placeholder index of the port DOFs
            match s.coupling {
                Coupling::Rigid => {
                    for &n in &s.nodes {
                        let r = [nodes[n][0] - s.port.position[0], nodes[n][1] - s.port.position[1], nodes[n][2] - s.port.position[2]];
                        dependent[3 * n] = Some(vec![(pc, 1.0), (pc + 4, r[2]), (pc + 5, -r[1])]);
                        dependent[3 * n + 1] = Some(vec![(pc + 1, 1.0), (pc + 5, r[0]), (pc + 3, -r[2])]);
                        dependent[3 * n + 2] = Some(vec![(pc + 2, 1.0), (pc + 3, r[1]), (pc + 4, -r[0])]);
                    }
                }
                Coupling::Averaging => {
                    let pts: Vec<[f64; 3]> = s.nodes.iter().map(|&i| nodes[i]).collect();
                    let w = averaging_map(&pts, &s.weights, s.port.position).ok_or_else(|| SpiderError::Degenerate(s.port.name.clone()))?;
                    let dofs: Vec<usize> = s.nodes.iter().flat_map(|&n| [3 * n, 3 * n + 1, 3 * n + 2]).collect();
                    let chosen = pivot_columns(&w, 6).ok_or_else(|| SpiderError::Degenerate(s.port.name.clone()))?;
                    let wd = DMatrix::from_fn(6, 6, |i, j| w[(i, chosen[j])]);
                    let wdi = wd.try_inverse().ok_or_else(|| SpiderError::Degenerate(s.port.name.clone()))?;
                    let others: Vec<usize> = (0..dofs.len()).filter(|c| !chosen.contains(c)).collect();
                    // u_d = Wd⁻¹ u_p − Wd⁻¹ W_o u_o
                    for (r, &cd) in chosen.iter().enumerate() {
                        let mut row: Vec<(usize, f64)> = (0..6).map(|j| (pc + j, wdi[(r, j)])).collect();
                        for &o in &others {
                            let v: f64 = -(0..6).map(|j| wdi[(r, j)] * w[(j, o)]).sum::<f64>();
                            if v != 0.0 {
                                row.push((dofs[o], v));
                            }
                        }
                        dependent[dofs[cd]] = Some(row);
                    }
                }
            }
        }
        // w numbering: ports first, then independent full DOFs in order
        let mut wcol = vec![usize::MAX; n_full];
        let mut next = nb;
        for (d, dep) in dependent.iter().enumerate() {
            if dep.is_none() {
                wcol[d] = next;
                next += 1;
            }
        }
        let map = |i: usize| if i >= n_full { i - n_full } else { wcol[i] };
        let rows = (0..n_full)
            .map(|d| match &dependent[d] {
                None => vec![(wcol[d], 1.0)],
                Some(r) => r.iter().map(|&(i, v)| (map(i), v)).collect(),
            })
            .collect();
        Ok(Tied { rows, n_w: next, n_boundary: nb, ports: spiders.iter().map(|s| s.port.clone()).collect() })
    }

    /// `u = T w`.
    pub fn expand(&self, w: &[f64]) -> Vec<f64> {
        self.rows.iter().map(|r| r.iter().map(|&(c, v)| v * w[c]).sum()).collect()
    }

    /// `Tᵀ f`.
    pub fn restrict(&self, f: &[f64]) -> Vec<f64> {
        let mut out = vec![0.0; self.n_w];
        for (r, fi) in self.rows.iter().zip(f) {
            for &(c, v) in r {
                out[c] += v * fi;
            }
        }
        out
    }

    /// `Tᵀ A T`.
    pub fn congruence(&self, a: &Sparse) -> Sparse {
        use faer::sparse::Triplet;
        let s = a.symbolic();
        let (cp, ri, val) = (s.col_ptr(), s.row_idx(), a.val());
        let mut trip = Vec::with_capacity(val.len());
        for j in 0..a.ncols() {
            for k in cp[j]..cp[j + 1] {
                let v = val[k];
                for &(ca, ta) in &self.rows[ri[k]] {
                    for &(cb, tb) in &self.rows[j] {
                        trip.push(Triplet::new(ca, cb, ta * v * tb));
                    }
                }
            }
        }
        Sparse::try_new_from_triplets(self.n_w, self.n_w, &trip).expect("indices are in range")
    }
}

/// `count` columns of `w` chosen by greedy pivoting (largest remaining norm after projecting
/// out the chosen ones), rows scaled to unit norm first so translation and rotation rows weigh
/// alike.
fn pivot_columns(w: &DMatrix<f64>, count: usize) -> Option<Vec<usize>> {
    let mut a = w.clone();
    for mut r in a.row_iter_mut() {
        let n = r.norm();
        if n > 0.0 {
            r /= n;
        }
    }
    let mut chosen = Vec::new();
    let mut basis: Vec<nalgebra::DVector<f64>> = Vec::new();
    for _ in 0..count {
        let mut best = (usize::MAX, 0.0);
        for c in 0..a.ncols() {
            if chosen.contains(&c) {
                continue;
            }
            let mut v = a.column(c).into_owned();
            for b in &basis {
                v -= b * b.dot(&v);
            }
            let n = v.norm();
            if n > best.1 {
                best = (c, n);
            }
        }
        if best.0 == usize::MAX || best.1 < 1e-10 {
            return None;
        }
        let mut v = a.column(best.0).into_owned();
        for b in &basis {
            v -= b * b.dot(&v);
        }
        basis.push(v.normalize());
        chosen.push(best.0);
    }
    a.fill(0.0);
    Some(chosen)
}
