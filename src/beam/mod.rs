mod model;
pub use model::{
    local_axes, transform, BeamElement, BeamModel, MaterialElement, ModelError, ModelOptions, Physics, PhysicsScales, Uniformity, Variant,
};
mod modes;
pub use modes::{classify, energy_fractions, free_free, EnergyFractions, Family, ModalAnalysis, ModalError, Mode};
mod strain_recovery;
pub use strain_recovery::{gauge_rows, gauge_sites, modal_rows, sensor_rows, GaugeRows, GaugeSite, RecoveryError, SensorRows};
mod timoshenko_element;
pub use timoshenko_element::{local_mass, local_stiffness, plane_bending, plane_strain_rows, Inertias, Mat12, Rigidities, StiffnessParts};
mod variants;
pub use variants::{run_variants, FrequencyChange, VariantError, VariantResult, FLEXURAL_LABELS};
