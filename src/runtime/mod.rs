//! The reduced models in time, what an FMU's step runs: exact steppers for uncoupled modal
//! oscillators and for general linear systems (inputs held or linear over a step; densely, or
//! in their modal form at O(n) a step), the
//! reduced tibia in its floating frame, and joint-load tables.

mod balance;
mod diagonal_lti;
mod floating_frame;
mod load_table;
mod lti_stepper;
mod modal_stepper;
#[cfg(test)]
mod stepper_fixture;

pub use balance::{free_body_balance, Balance, Segment, GAIT2392_TIBIA_R};
pub use diagonal_lti::{DiagonalError, DiagonalLti, DiagonalStep, CONDITION_LIMIT};
pub use floating_frame::{Outputs, Simulation};
pub use load_table::{Coverage, LoadError, LoadFrame, LoadTable};
pub use lti_stepper::{Lti, LtiStep};
pub use modal_stepper::{Discretisation, Hold, ModalState, ModalSystem, StepError, Stepper, CACHE_SIZE};
