//! Reduction (seed 002): the subject's Timoshenko beam or its solid twin condensed by
//! Craig–Bampton into the reduced-model file, the FMU's resource. [`reduce`] picks the body
//! from the settings; the file format ([`ReducedModel`]) is plain data that knows neither
//! body, so an FMU cannot tell a beam's reduced model from a solid's.

mod beam;
mod craig_bampton;
mod craig_bampton_sparse;
mod point_loads;
mod ports;
mod reduced_model;
mod solid;

pub use craig_bampton::{
    craig_bampton, craig_bampton_with_loads, full_mass_properties, reduced_mass_properties, CraigBampton, MassProperties, ModeSelection,
    ReductionError, CUTOFF_FACTOR, RIGID_MODES,
};
pub use craig_bampton_sparse::{
    sparse_craig_bampton, sparse_from_dense, OrthonormalModes, ReductionReport, SparseCraigBampton, SparseReductionError,
};
pub use point_loads::{point_load_vectors, PointLoadInfo};
pub use ports::{attach, Attachment, Condensation, InterfaceError};
pub use reduced_model::{
    content_hash, input_names, point_input_names, GaugeModal, MeshFile, ModeInfo, ModeSpec, PortInfo, ReducedModel, ReducedModelError,
    ReductionSettings, SensorModal, SolidSettings, DEFAULT_DAMPING, REDUCED_MODEL_FORMAT, REDUCED_MODEL_VERSION,
};
pub use solid::{free_free, imported_model, solid_model, tied_terms};

use crate::subject::Subject;
use reduced_model::invalid;

/// Reduces a subject: its beam, or its solid twin when the settings carry `solid`.
pub fn reduce(subject: &Subject, settings: &ReductionSettings) -> Result<ReducedModel, ReducedModelError> {
    reduce_reporting(subject, settings, false).map(|(rm, _)| rm)
}

/// As [`reduce`]; the solid's reduction (it can take minutes) shows a progress bar on stderr
/// if asked and returns its time and memory (None for the beam).
pub fn reduce_reporting(
    subject: &Subject,
    settings: &ReductionSettings,
    progress: bool,
) -> Result<(ReducedModel, Option<ReductionReport>), ReducedModelError> {
    if !(settings.damping_ratio.is_finite() && (0.0..1.0).contains(&settings.damping_ratio)) {
        return Err(invalid("damping_ratio", format!("must lie in [0, 1), found {}", settings.damping_ratio)));
    }
    match &settings.solid {
        Some(body) => solid::reduce_solid(subject, settings, body, progress).map(|(rm, report)| (rm, Some(report))),
        None => beam::reduce_beam(subject, settings).map(|rm| (rm, None)),
    }
}
