mod default;
pub use default::{default_subject, default_subject_with, station_heights, Dimensions, Profile, DEFAULT_LENGTH};
mod file;
pub use file::{
    describe_json_error, Accelerometer, Contours, Gauge, GaugeKind, Joints, MaterialSection, PrecomputedSection, Side, Station, Subject,
    SubjectError, SUBJECT_FORMAT, SUBJECT_VERSION,
};
mod leg;

pub(crate) use leg::bracket;
pub use leg::{default_leg, FibulaSection, LegGeometry, LegStation};
mod ports;
pub use ports::{joint_ports, Port};
