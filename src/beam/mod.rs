//! The Timoshenko beam of seed 000 (sections 3–5): the tibia as a straight, twisted,
//! non-uniform beam of 12-DOF elements, its free-free modes labelled by family (FML, FAP, T,
//! L), the rows that turn its DOFs into gauge strains and accelerations, and the seed's study
//! of the model's simplifications (a)–(g).

mod model;
mod modes;
mod strain_recovery;
mod timoshenko_element;
mod variants;

pub use model::{
    local_axes, transform, BeamElement, BeamModel, MaterialElement, ModelError, ModelOptions, Physics, PhysicsScales, Uniformity, Variant,
};
pub use modes::{classify, energy_fractions, free_free, EnergyFractions, Family, ModalAnalysis, ModalError, Mode};
pub use strain_recovery::{gauge_rows, gauge_sites, modal_rows, sensor_rows, GaugeRows, GaugeSite, RecoveryError, SensorRows};
pub use timoshenko_element::{local_mass, local_stiffness, plane_bending, plane_strain_rows, Inertias, Mat12, Rigidities, StiffnessParts};
pub use variants::{run_variants, FrequencyChange, VariantError, VariantResult, FLEXURAL_LABELS};
