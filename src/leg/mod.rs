//! Seed 001's lower leg: tibia and fibula as 8-DOF bending beams, flesh and the interosseous
//! ligament as viscoelastic constant-strain tetrahedra on a hexahedral mesh between the bones
//! and the skin; its unreduced frequency response, a reduced basis trained on the seed's runs
//! and its state space (stepped and swept in modal form), the shaker test, and the leg FMU's resource.

mod bending_beam;
mod flesh_tetrahedron;
mod mesh;
mod modal_response;
mod model;
mod reduction;
mod resource;
mod shaker_test;
mod time_domain;

pub use bending_beam::{bending_element, curvatures};
pub use flesh_tetrahedron::{hex_to_tets, tetrahedron, TetArrays};
pub use mesh::{Bone, BoneSection, Hex, LegMesh, MeshDensity, MeshError, NodeKind, Tissue};
pub use modal_response::LegModalResponse;
pub use model::{coefficients, supports_of, LegArrays, LegError, LegModel, Parts, ARRAY_NAMES};
pub use reduction::{ReducedLeg, ReductionSettings};
pub use resource::{LegModes, LegParameters, LegResource, LEG_RESOURCE_FORMAT, LEG_RESOURCE_VERSION};
pub use shaker_test::{seed_training, LegTest, SensorSite};
pub use time_domain::LegStateSpace;

pub(crate) use model::mounted;
