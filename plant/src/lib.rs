//! hilbench plant: the two-link arm and the DSP board around it.
//!
//! - [`paper_body`]: the paper's arm: eq. (7) integrated by fixed-step RK4.
//! - [`friction`]: Coulomb stick-slip friction, solved per substep (not stiff).
//! - [`actuator`]: torque saturation (200 / 15 N m) and optional DAC quantization.
//! - [`encoder`]: joint angles latched as integer counts.
//! - [`board`]: the TMS320C31 board's timing: ticks, actuation policy, zero-order
//!   hold, stale-command discard, watchdog. Both clocks drive this one board.
//! - [`network`]: the virtual network (the links' delays, losses, duplicates, order).
//! - [`engine`]: the trial engine, one tick loop for every clock; its lockstep clock
//!   serves the in-process trial and the lockstep process.
//! - [`process`]: the plant process over Zenoh (the engine on the lockstep clock or on
//!   real time).

pub mod actuator;
pub mod board;
pub mod encoder;
pub mod engine;
pub mod friction;
pub mod network;
pub mod paper_body;
#[cfg(feature = "zenoh")]
pub mod process;
pub mod urdf_body;

pub use board::{Board, BoardConfig, Delivery, IntervalReport};
