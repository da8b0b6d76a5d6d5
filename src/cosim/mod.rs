mod leg;
pub use leg::{leg_variables, LegSlave};
mod tibia;
pub(crate) use tibia::check_input_derivative;
pub use tibia::{variables, Role, Slave, SlaveError, TibiaSlave, Variable, GAUGE_QUANTITIES};
