//! The beam's tie to the ports ([`crate::subject::Port`]): each port is attached to the
//! nearest beam node through a rigid offset, so that node's DOFs become functions of the
//! port's (`u_n = u_p + θ_p × (x_n − x_p)`, `θ_n = θ_p`). The solid ties a port to many
//! surface nodes the same way (RBE2, [`crate::solid`]).

use nalgebra::DMatrix;
use serde::{Deserialize, Serialize};

use crate::beam::BeamModel;
use crate::subject::Port;

/// A port tied to a beam node.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Attachment {
    pub port: Port,
    pub node: usize,
    /// Node position minus port position [m].
    pub offset: [f64; 3],
}

#[derive(Debug, thiserror::Error)]
pub enum InterfaceError {
    #[error("ports `{0}` and `{1}` attach to the same beam node {2}; place them further apart")]
    SharedNode(String, String, usize),
    #[error("port `{0}` has a non-finite position")]
    NotFinite(String),
    #[error("need at least one port")]
    NoPorts,
}

/// The DOFs after tying the ports in: `u_full = T w`, `w = [ports (6 each) | other nodes]`.
pub struct Condensation {
    pub attachments: Vec<Attachment>,
    pub t: DMatrix<f64>,
    /// Number of boundary (port) DOFs, the first entries of `w`.
    pub n_boundary: usize,
}

/// Ties each port to its nearest beam node.
pub fn attach(model: &BeamModel, ports: &[Port]) -> Result<Condensation, InterfaceError> {
    if ports.is_empty() {
        return Err(InterfaceError::NoPorts);
    }
    let mut attachments: Vec<Attachment> = Vec::new();
    for p in ports {
        if p.position.iter().any(|v| !v.is_finite()) {
            return Err(InterfaceError::NotFinite(p.name.clone()));
        }
        let dist = |y: f64| p.position[0].powi(2) + (y - p.position[1]).powi(2) + p.position[2].powi(2);
        let node = (0..model.node_y.len()).min_by(|&a, &b| dist(model.node_y[a]).total_cmp(&dist(model.node_y[b]))).unwrap();
        if let Some(o) = attachments.iter().find(|a| a.node == node) {
            return Err(InterfaceError::SharedNode(o.port.name.clone(), p.name.clone(), node));
        }
        let offset = [-p.position[0], model.node_y[node] - p.position[1], -p.position[2]];
        attachments.push(Attachment { port: p.clone(), node, offset });
    }
    let n_full = model.ndof();
    let nb = 6 * attachments.len();
    let n_w = n_full; // each attached node's 6 DOFs are replaced by its port's 6
    let mut t = DMatrix::zeros(n_full, n_w);
    for (k, a) in attachments.iter().enumerate() {
        let (d, c) = (6 * a.node, 6 * k);
        let [rx, ry, rz] = a.offset;
        for i in 0..6 {
            t[(d + i, c + i)] = 1.0;
        }
        // θ × r
        t[(d, c + 4)] = rz;
        t[(d, c + 5)] = -ry;
        t[(d + 1, c + 5)] = rx;
        t[(d + 1, c + 3)] = -rz;
        t[(d + 2, c + 3)] = ry;
        t[(d + 2, c + 4)] = -rx;
    }
    let mut col = nb;
    for n in 0..model.node_y.len() {
        if attachments.iter().any(|a| a.node == n) {
            continue;
        }
        for i in 0..6 {
            t[(6 * n + i, col)] = 1.0;
            col += 1;
        }
    }
    Ok(Condensation { attachments, t, n_boundary: nb })
}
