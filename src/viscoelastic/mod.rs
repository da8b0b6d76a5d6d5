mod frf;
pub use frf::{peaks, seed_bone_law, sweep, tibia_only, DrivePoint, Frf, FrfError, Peak, PinnedTibia, SensorMount, Supports, TimeDomain};
mod seed_runs;
pub use seed_runs::{seed_run, ElasticSupports, EndConditions, LegRun, ELASTIC_SUPPORTS};
mod three_parameter_solid;
pub use three_parameter_solid::{StandardLinearSolid, ThreeParameterSolid};
