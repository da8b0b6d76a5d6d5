mod element;
pub use element::{b_matrix, barycentric, gradients, mass, stiffness, strain_tensor, vol6, Mat12, Mat6x12, TetError};
mod loft;
pub use loft::{loft, prism_to_tets, write_gmsh22, LoftError, LoftOptions, LoftedMesh, MarrowSlab, ANKLE, CANCELLOUS, CORTICAL, KNEE};
mod material;
pub use material::{frame_with_axis, rotate_stiffness, MaterialError, TransverselyIsotropic};
mod mesh_io;
pub use mesh_io::{read_abaqus, read_gmsh, MeshError, TetMesh};
mod model;
pub use model::{
    marrow_mass, marrow_term, rigid_body_modes, rigid_fit, skew, spmv, to_dense, SolidError, SolidMaterial, SolidModel, Sparse,
};
mod modes;
pub use modes::{family_of, lowest_modes, Modes, SolidModesError};
mod spider;
pub use spider::{averaging_map, face_weights, Coupling, Spider, SpiderError, Tied};
mod strain_recovery;
pub use strain_recovery::{clamped_ankle_static, gauge_rows, joint_spiders, solve_with_fixed, SolidGaugeRows};
