//! hilbench controller: the velocity controllers of section 3 and their loop.
//!
//! - [`laws`]: inverse dynamics (13)-(14), PD with compensation (15)-(16), PD+ (18)-(19).
//! - [`estimator`]: joint velocity from encoder positions (backward difference).
//! - [`control`]: the controller of one arm: sample in, command out, integral state z.

pub mod control;
pub mod estimator;
pub mod laws;
pub mod process;

pub use control::{AnyController, ControllerConfig, StepError, StepOutput};
