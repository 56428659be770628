//! hilbench plant: the two-link arm and the DSP board around it.
//!
//! - [`paper_body`]: the paper's arm: eq. (7) integrated by fixed-step RK4.
//! - [`friction`]: Coulomb stick-slip friction, solved per substep (not stiff).
//! - [`actuator`]: torque saturation (200 / 15 N m) and optional DAC quantization.
//! - [`encoder`]: joint angles latched as integer counts.
//! - [`board`]: the TMS320C31 board's timing: ticks, actuation policy, zero-order
//!   hold, stale-command discard, watchdog. Both clocks drive this one board.
//! - [`network`]: the virtual network (the links' delays, losses, duplicates, order).
//! - [`schedule`]: the lockstep schedule, one for the in-process trial and the process.
//! - [`process`]: the plant process over Zenoh (lockstep through [`schedule`], real time).

pub mod actuator;
pub mod board;
pub mod encoder;
pub mod friction;
pub mod network;
pub mod paper_body;
#[cfg(feature = "zenoh")]
pub mod process;
pub mod schedule;
pub mod urdf_body;

pub use board::{Board, BoardConfig, Delivery, IntervalReport};
