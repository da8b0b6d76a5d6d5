mod mesh;
mod properties;
pub use properties::{
    analyse_stations, cowper_shear_coefficient, from_contours, Principal, SectionError, SectionMaterials, SectionOptions, ShearMethod,
    StationSection, TorsionMethod,
};
mod shear;
pub use shear::{
    composite_flexure, mesh_section, principal_directions, region_flexure, region_shear, solve_flexure, Elastic, Flexure, RegionShear,
    SectionMesh, ShearError,
};
mod torsion;
pub use torsion::{equivalent_ellipse_approximation, polar_moment_approximation, prandtl_torsion, TorsionError, TorsionSolution};
