//! hilbench plant: the arm (the paper's two-link arm or a URDF arm) and the DSP board
//! around it.
//!
//! - [`body`]: the arm's body, eq. (7): the paper's closed form or a URDF arm's
//!   dynamics, one RK4 for both.
//! - [`friction`]: Coulomb stick-slip friction, solved per substep (not stiff).
//! - [`actuator`]: torque saturation (200 / 15 N m) and optional DAC quantization.
//! - [`encoder`]: joint angles latched as integer counts.
//! - [`board`]: the TMS320C31 board's timing: ticks, actuation policy, zero-order
//!   hold, stale-command discard, watchdog. Every clock drives this one board.
//! - [`network`]: the virtual network (the links' delays, losses, duplicates, order).
//! - [`engine`]: the trial engine, one tick loop for every clock; its lockstep clock
//!   serves the in-process trial and the lockstep process.
//! - [`process`]: the plant process over Zenoh (the engine on the lockstep clock or on
//!   real time).

pub mod actuator;
pub mod board;
pub mod body;
pub mod encoder;
pub mod engine;
pub mod friction;
pub mod network;
#[cfg(feature = "zenoh")]
pub mod process;

pub use board::{Board, BoardConfig, Delivery, IntervalReport};
