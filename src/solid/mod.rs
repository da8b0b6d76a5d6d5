//! The solid twin (seed 002): a tetrahedral tibia, lofted from the subject's contours or
//! imported from Gmsh or Abaqus, of transversely isotropic bone with its marrow as rigid
//! slabs; the knee and ankle ports held by spiders; its modes and gauge strains. It checks
//! the beam and reduces into the same reduced-model file.

mod element;
mod loft;
mod material;
mod mesh_io;
mod model;
mod modes;
mod spider;
mod strain_recovery;

pub use element::{b_matrix, barycentric, gradients, mass, stiffness, strain_tensor, vol6, Mat12, Mat6x12, TetError};
pub use loft::{loft, prism_to_tets, write_gmsh22, LoftError, LoftOptions, LoftedMesh, MarrowSlab, ANKLE, CANCELLOUS, CORTICAL, KNEE};
pub use material::{frame_with_axis, rotate_stiffness, MaterialError, TransverselyIsotropic};
pub use mesh_io::{read_abaqus, read_gmsh, MeshError, TetMesh};
pub use model::{
    marrow_mass, marrow_term, rigid_body_modes, rigid_fit, skew, spmv, to_dense, SolidError, SolidMaterial, SolidModel, Sparse,
};
pub use modes::{family_of, lowest_modes, Modes, SolidModesError};
pub use spider::{averaging_map, face_weights, Coupling, Spider, SpiderError, Tied};
pub use strain_recovery::{clamped_ankle_static, gauge_rows, joint_spiders, solve_with_fixed, SolidGaugeRows};
