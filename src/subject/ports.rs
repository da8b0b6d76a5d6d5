//! Interface ports: 6-DOF points (knee, ankle, later muscle attachments) tied rigidly to the
//! bone, where joint loads enter and the Craig–Bampton boundary lies. They belong to the
//! subject (its joint centres): the beam's rigid tie and the solid's spiders hold the same
//! ports.

use serde::{Deserialize, Serialize};

use crate::subject::Subject;

/// A named interface point in the body frame [m].
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Port {
    pub name: String,
    pub position: [f64; 3],
}

/// The subject's standard ports: knee then ankle joint centre.
pub fn joint_ports(subject: &Subject) -> Vec<Port> {
    vec![Port { name: "knee".into(), position: subject.joints.knee }, Port { name: "ankle".into(), position: subject.joints.ankle }]
}
