//! Point loads on the beam (muscle attachments): a force at a body point, anywhere on or off
//! the axis, as consistent nodal loads. The two nodes that bracket the point's height share
//! it linearly (the beam's axial shape functions); each node takes its share `w F` and the
//! moment of that share about its own centroid, `(r − c_n) × w F`. The resultant force and
//! moment about any point are therefore exactly those of the point force, and the shaft
//! between the nodes sees the bending and torsion of the off-axis force through the moment —
//! never a single bare nodal force without its arm.

use nalgebra::DMatrix;
use serde::{Deserialize, Serialize};

use crate::beam::BeamModel;
use crate::subject::Port;

/// Where a point load enters the beam.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct PointLoadInfo {
    pub name: String,
    /// Body frame [m].
    pub position: [f64; 3],
    /// Beam nodes and their shares of the load (sum 1).
    pub nodes: Vec<(usize, f64)>,
}

/// The nodes bracketing height `y` and their linear weights (one node at or beyond an end).
fn bracket(node_y: &[f64], y: f64) -> Vec<(usize, f64)> {
    let n = node_y.len();
    if y <= node_y[0] {
        return vec![(0, 1.0)];
    }
    if y >= node_y[n - 1] {
        return vec![(n - 1, 1.0)];
    }
    let i = node_y.partition_point(|&v| v <= y) - 1;
    let w = (y - node_y[i]) / (node_y[i + 1] - node_y[i]);
    if w == 0.0 {
        vec![(i, 1.0)]
    } else {
        vec![(i, 1.0 - w), (i + 1, w)]
    }
}

/// Full-model nodal load vectors (6N × 3) of unit forces along body X, Y, Z at a point.
pub fn point_load_vectors(model: &BeamModel, port: &Port) -> Result<(DMatrix<f64>, PointLoadInfo), String> {
    let r = port.position;
    if r.iter().any(|v| !v.is_finite()) {
        return Err(format!("muscle port `{}`: non-finite position {r:?}", port.name));
    }
    let nodes = bracket(&model.node_y, r[1]);
    let mut f = DMatrix::zeros(model.ndof(), 3);
    for &(n, w) in &nodes {
        // arm from the node's centroid on the axis (0, y_n, 0)
        let a = [r[0], r[1] - model.node_y[n], r[2]];
        for k in 0..3 {
            let mut e = [0.0; 3];
            e[k] = w;
            let d = 6 * n;
            f[(d + k, k)] += w;
            let m = [a[1] * e[2] - a[2] * e[1], a[2] * e[0] - a[0] * e[2], a[0] * e[1] - a[1] * e[0]];
            for j in 0..3 {
                f[(d + 3 + j, k)] += m[j];
            }
        }
    }
    Ok((f, PointLoadInfo { name: port.name.clone(), position: r, nodes }))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_point_load_keeps_its_resultant_force_and_moment() {
        let s = crate::subject::default_subject();
        let model = BeamModel::build(&s, Default::default()).unwrap();
        let port = Port { name: "p".into(), position: [0.02, 0.1234, -0.015] };
        let (f, info) = point_load_vectors(&model, &port).unwrap();
        assert_eq!(info.nodes.len(), 2);
        let rt = model.rigid_body_modes().transpose() * &f;
        // Rᵀ f = resultant force and moment about the origin of a unit force e_k at r
        let r = port.position;
        for k in 0..3 {
            let mut e = [0.0; 3];
            e[k] = 1.0;
            let m = [r[1] * e[2] - r[2] * e[1], r[2] * e[0] - r[0] * e[2], r[0] * e[1] - r[1] * e[0]];
            for j in 0..3 {
                assert!((rt[(j, k)] - e[j]).abs() < 1e-14);
                assert!((rt[(3 + j, k)] - m[j]).abs() < 1e-14, "{k} {j}");
            }
        }
    }
}
