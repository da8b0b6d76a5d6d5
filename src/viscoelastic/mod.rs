mod frf;
pub use frf::{peaks, sweep, Frf, Peak, SensorMount};
mod pinned_tibia;
pub use pinned_tibia::{DrivePoint, FrfError, PinnedTibia, Supports, TimeDomain};
mod seed_runs;
pub use seed_runs::{seed_bone_law, seed_run, tibia_only, ElasticSupports, EndConditions, LegRun, ELASTIC_SUPPORTS};
mod three_parameter_solid;
pub use three_parameter_solid::{StandardLinearSolid, ThreeParameterSolid};
