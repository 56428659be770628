//! hilbench controller: the velocity controllers of section 3 and their loop.
//!
//! - [`laws`]: inverse dynamics (13)-(14), PD with compensation (15)-(16), PD+ (18)-(19);
//!   [`arm_laws`]: the same for a serial arm of n joints from a URDF.
//! - [`estimator`]: joint velocity from encoder positions (backward difference).
//! - [`control`]: the bench's controller of one arm: its law (the paper's in f64 or f32,
//!   a URDF arm's) in [`LawStep`].
//! - [`api`]: one step for every law ([`LawStep`]: the estimator, z, the timing), a
//!   controller of one's own ([`ControlLaw`]) and the [`Step`] trait.
//! - [`step`]: what a step takes and gives (a sample's freshness and angles, the
//!   command and trace, [`StepError`]).
//! - [`process`]: the controller role over Zenoh; [`serve`] and [`serve_law`] put any
//!   [`Step`] or [`ControlLaw`] in a bench's loop.

pub mod api;
pub mod arm_laws;
pub mod control;
pub mod estimator;
pub mod laws;
#[cfg(feature = "zenoh")]
pub mod process;
pub mod step;

pub use api::{ControlLaw, LawStep, LawTick, Step};
pub use control::AnyController;
#[cfg(feature = "zenoh")]
pub use process::{role_from_env, serve, serve_blocking, serve_law};
pub use step::{StepError, StepOutput};
