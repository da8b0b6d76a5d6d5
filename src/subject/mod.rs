//! The subject: one person's tibia as a file (section contours along the long axis, the
//! materials with their priors, joint centres and the ports there, gauge and accelerometer
//! sites, and for seed 001 the leg around it), plus the embedded default subject built from
//! published dimensions (seed 000's tibia). Every model starts from a validated subject.

mod default;
mod file;
mod leg;
mod muscles;
pub mod physical_range;
mod ports;

pub use default::{default_subject, default_subject_with, station_heights, Dimensions, Profile, DEFAULT_LENGTH};
pub use file::{
    describe_json_error, Accelerometer, Contours, Gauge, GaugeKind, Joints, MaterialSection, PrecomputedSection, Side, Station, Subject,
    SubjectError, SUBJECT_FORMAT, SUBJECT_VERSION,
};
pub use leg::{default_leg, FibulaSection, LegGeometry, LegStation};
pub use muscles::{gait2392_muscle_points, muscle_port_name, muscle_ports, opensim_to_body, MusclePoint, PointKind, OPENSIM_KNEE_ANKLE};
pub use ports::{joint_ports, Port};

pub(crate) use leg::bracket;
