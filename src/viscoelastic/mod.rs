//! Seed 001's viscoelastic bone: the three-parameter solid law, the seed's eight runs read
//! from its tables in one place (where their ambiguous units are decided), the tibia alone on
//! pinned supports (runs 1–3) in the frequency and time domains, and the frequency-response
//! types and strapped sensor the leg shares.

mod frf;
mod pinned_tibia;
mod seed_runs;
mod three_parameter_solid;

pub use frf::{peaks, sweep, Frf, Peak, SensorMount};
pub use pinned_tibia::{DrivePoint, FrfError, PinnedTibia, Supports, TimeDomain};
pub use seed_runs::{seed_bone_law, seed_run, tibia_only, ElasticSupports, EndConditions, LegRun, ELASTIC_SUPPORTS};
pub use three_parameter_solid::{StandardLinearSolid, ThreeParameterSolid};
