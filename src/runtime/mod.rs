mod floating_frame;
pub use floating_frame::{Outputs, Simulation};
mod load_table;
pub use load_table::{LoadError, LoadFrame, LoadTable};
mod lti_stepper;
pub use lti_stepper::{Lti, LtiStep};
mod modal_stepper;
#[cfg(test)]
mod stepper_fixture;
pub use modal_stepper::{Discretisation, Hold, ModalState, ModalSystem, StepError, Stepper, CACHE_SIZE};
