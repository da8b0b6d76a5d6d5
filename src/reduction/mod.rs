mod craig_bampton;
pub use craig_bampton::{
    craig_bampton, full_mass_properties, reduced_mass_properties, CraigBampton, MassProperties, ModeSelection, ReductionError,
    CUTOFF_FACTOR, RIGID_MODES,
};
mod craig_bampton_sparse;
pub use craig_bampton_sparse::{
    sparse_craig_bampton, sparse_from_dense, OrthonormalModes, ReductionReport, SparseCraigBampton, SparseReductionError,
};
mod ports;
pub use ports::{attach, joint_ports, Attachment, Condensation, InterfaceError, Port};
mod reduced_model;
pub(crate) use reduced_model::mode_table;
pub use reduced_model::{
    content_hash, input_names, GaugeModal, ModeInfo, ModeSpec, PortInfo, ReducedModel, ReducedModelError, ReductionSettings, SensorModal,
    DEFAULT_DAMPING, FORMAT, VERSION,
};
mod solid;
pub use solid::{build, build_reporting, free_free, imported_model, solid_model, tied_terms, MeshFile, SolidSettings};
