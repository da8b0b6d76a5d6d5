//! Cross-sections (seed 000): each station's area, centroid and second moments per material
//! as exact polygon integrals, the Saint-Venant torsion constant from the Prandtl stress
//! function and, if asked, the shear coefficients from the flexure problem, both solved by FE
//! on the actual contours on one constrained Delaunay mesh; the seed's closed forms (polar
//! moment, Cowper's hollow circle) remain as options to compare with.

mod mesh;
mod properties;
mod shear;
mod torsion;

pub use properties::{
    analyse_stations, cowper_shear_coefficient, from_contours, Principal, SectionError, SectionMaterials, SectionOptions, ShearMethod,
    StationSection, TorsionMethod,
};
pub use shear::{
    composite_flexure, mesh_section, principal_directions, region_flexure, region_shear, solve_flexure, Elastic, Flexure, RegionShear,
    SectionMesh, ShearError,
};
pub use torsion::{equivalent_ellipse_approximation, polar_moment_approximation, prandtl_torsion, TorsionError, TorsionSolution};
