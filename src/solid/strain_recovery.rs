//! Gauge strains on the solid tibia and static solves with the joint ports.
//!
//! A gauge on the periosteal surface reads the constant strain of the tet that holds it,
//! averaged over the tets just below and just above its station (the gauge sits on the plane
//! between two slabs, as the beam averages its two adjacent elements). Axial strain is along
//! the tet's long axis `a`; engineering shear along the hoop direction `t = Y × n` (n the
//! contour's outward normal at the gauge), `γ = 2 aᵀ ε t`: the same quantities as the beam's
//! rows, so the same rosette formulas apply.

use faer::linalg::solvers::Solve;
use faer::sparse::Triplet;
use faer::{Mat, Side};

use crate::solid::{face_weights, Coupling, Spider, SpiderError, Tied};
use crate::solid::{SolidModel, Sparse};
use crate::solid::{ANKLE, KNEE};
use crate::subject::joint_ports;
use crate::subject::{GaugeKind, Subject};

/// Sparse strain rows of one gauge: (dof, value) pairs over the full solid DOFs.
#[derive(Clone, Debug)]
pub struct SolidGaugeRows {
    pub name: String,
    pub kind: GaugeKind,
    pub axial: Vec<(usize, f64)>,
    pub shear: Vec<(usize, f64)>,
    pub poisson: f64,
}

impl SolidGaugeRows {
    pub fn axial_of(&self, u: &[f64]) -> f64 {
        self.axial.iter().map(|&(d, v)| v * u[d]).sum()
    }
    pub fn shear_of(&self, u: &[f64]) -> f64 {
        self.shear.iter().map(|&(d, v)| v * u[d]).sum()
    }
}

/// Outward unit normal `[x, z]` of a contour at its edge nearest `p`.
fn outward_normal(poly: &crate::polygon::Polygon, p: [f64; 2]) -> [f64; 2] {
    let c = poly.counter_clockwise();
    let (i, _) = c.nearest_edge(p);
    let (a, b) = (c.0[i], c.0[(i + 1) % c.len()]);
    let (dx, dz) = (b[0] - a[0], b[1] - a[1]);
    let l = (dx * dx + dz * dz).sqrt();
    [dz / l, -dx / l]
}

/// Strain rows of every gauge of the subject on a lofted solid model.
pub fn gauge_rows(subject: &Subject, model: &SolidModel) -> Result<Vec<SolidGaugeRows>, String> {
    subject
        .gauges
        .iter()
        .map(|g| {
            let st = &subject.stations[g.station];
            let contours = st.contours.as_ref().ok_or_else(|| format!("gauge `{}`: station {} has no contours", g.name, g.station))?;
            let x = [g.point[0], st.y, g.point[1]];
            let tets = model.tets_at(x);
            if tets.is_empty() {
                return Err(format!("gauge `{}`: no element at its site", g.name));
            }
            let n = outward_normal(&contours.periosteal, g.point);
            let t = [n[1], 0.0, -n[0]];
            // Linear-tet strain is the strain at the tet's centroid, inside the surface: fit
            // ε(x) = a + g·(x − x_gauge) over the patch of tets sharing a node with the holding
            // tets (least squares, volume weights) and read a, the strain at the gauge itself.
            let patch_nodes: std::collections::HashSet<usize> = tets.iter().flat_map(|&e| model.mesh.tets[e]).collect();
            let patch: Vec<usize> =
                (0..model.mesh.tets.len()).filter(|&e| model.mesh.tets[e].iter().any(|n| patch_nodes.contains(n))).collect();
            let coef =
                patch_extrapolation(model, &patch, x).unwrap_or_else(|| tets.iter().map(|&e| (e, 1.0 / tets.len() as f64)).collect());
            let (mut axial, mut shear) = (Vec::new(), Vec::new());
            for &(e, w) in &coef {
                let a = model.axis[e];
                let wa = [a[0] * a[0], a[1] * a[1], a[2] * a[2], a[1] * a[2], a[2] * a[0], a[0] * a[1]];
                let ws = [
                    2.0 * a[0] * t[0],
                    2.0 * a[1] * t[1],
                    2.0 * a[2] * t[2],
                    a[1] * t[2] + a[2] * t[1],
                    a[2] * t[0] + a[0] * t[2],
                    a[0] * t[1] + a[1] * t[0],
                ];
                axial.extend(model.strain_row(e, &wa).into_iter().map(|(d, v)| (d, w * v)));
                shear.extend(model.strain_row(e, &ws).into_iter().map(|(d, v)| (d, w * v)));
            }
            Ok(SolidGaugeRows { name: g.name.clone(), kind: g.kind, axial, shear, poisson: subject.materials.compact.poisson })
        })
        .collect()
}

/// Weights `c_e` with `Σ c_e ε_e` = the value at `x` of the least-squares linear fit of the
/// element strains over `patch` (centroids, volume weights). None if the patch is too flat.
fn patch_extrapolation(model: &SolidModel, patch: &[usize], x: [f64; 3]) -> Option<Vec<(usize, f64)>> {
    use nalgebra::{Matrix4, Vector4};
    let rows: Vec<(usize, Vector4<f64>, f64)> = patch
        .iter()
        .map(|&e| {
            let p = model.mesh.tets[e].map(|i| model.mesh.nodes[i]);
            let c: [f64; 3] = std::array::from_fn(|k| p.iter().map(|q| q[k]).sum::<f64>() / 4.0);
            let v = crate::solid::vol6(&p).abs() / 6.0;
            (e, Vector4::new(1.0, c[0] - x[0], c[1] - x[1], c[2] - x[2]), v)
        })
        .collect();
    let mut ata = Matrix4::zeros();
    for (_, a, w) in &rows {
        ata += a * a.transpose() * *w;
    }
    // scale-aware singularity check
    let inv = ata.try_inverse()?;
    if !(inv.iter().all(|v| v.is_finite())) || rows.len() < 8 {
        return None;
    }
    let first = inv.row(0).transpose();
    Some(rows.iter().map(|(e, a, w)| (*e, first.dot(a) * *w)).collect())
}

/// The knee and ankle ports ([`joint_ports`]) tied to the mesh's `knee` / `ankle`
/// node sets.
pub fn joint_spiders(subject: &Subject, model: &SolidModel, coupling: Coupling) -> Result<Vec<Spider>, SpiderError> {
    joint_ports(subject)
        .into_iter()
        .map(|port| {
            let set = if port.name == "knee" { KNEE } else { ANKLE };
            let nodes = model.mesh.node_sets.iter().find(|(n, _)| n == set).map(|(_, v)| v.clone()).unwrap_or_default();
            if nodes.is_empty() {
                return Err(SpiderError::Empty(port.name.clone()));
            }
            let weights = face_weights(&model.mesh, &nodes);
            Ok(Spider { port, nodes, weights, coupling })
        })
        .collect()
}

/// Solves `Kw w = f` with the listed w-DOFs held at zero (sparse Cholesky).
pub fn solve_with_fixed(kw: &Sparse, fixed: &[usize], f: &[f64]) -> Result<Vec<f64>, String> {
    let n = kw.nrows();
    let mut map = vec![usize::MAX; n];
    let mut next = 0;
    for (i, m) in map.iter_mut().enumerate() {
        if !fixed.contains(&i) {
            *m = next;
            next += 1;
        }
    }
    let s = kw.symbolic();
    let (cp, ri, v) = (s.col_ptr(), s.row_idx(), kw.val());
    let mut trip = Vec::with_capacity(v.len());
    for j in 0..n {
        if map[j] == usize::MAX {
            continue;
        }
        for k in cp[j]..cp[j + 1] {
            if map[ri[k]] != usize::MAX {
                trip.push(Triplet::new(map[ri[k]], map[j], v[k]));
            }
        }
    }
    let a = Sparse::try_new_from_triplets(next, next, &trip).map_err(|e| format!("{e:?}"))?;
    let llt = a.sp_cholesky(Side::Lower).map_err(|_| "the held DOFs do not restrain the body".to_string())?;
    let mut rhs = Mat::<f64>::zeros(next, 1);
    for i in 0..n {
        if map[i] != usize::MAX {
            rhs[(map[i], 0)] = f[i];
        }
    }
    llt.solve_in_place(rhs.as_mut());
    Ok((0..n).map(|i| if map[i] == usize::MAX { 0.0 } else { rhs[(map[i], 0)] }).collect())
}

/// Full-model displacements under a knee load `[F; M]` (body axes) with the ankle port clamped.
pub fn clamped_ankle_static(subject: &Subject, model: &SolidModel, coupling: Coupling, knee_load: [f64; 6]) -> Result<Vec<f64>, String> {
    let spiders = joint_spiders(subject, model, coupling).map_err(|e| e.to_string())?;
    let tied = Tied::new(&model.mesh.nodes, &spiders).map_err(|e| e.to_string())?;
    let kw = tied.congruence(&model.k);
    let mut f = vec![0.0; tied.n_w];
    f[..6].copy_from_slice(&knee_load); // knee is the first port
    let w = solve_with_fixed(&kw, &(6..12).collect::<Vec<_>>(), &f)?;
    Ok(tied.expand(&w))
}
