//! hilbench analysis: predict, then measure. The linearised, sampled closed loop of each
//! law for a scenario, its delay and jitter margins and its expected cost.
//!
//! - [`expm`]: the matrix exponential and the zero-order hold (Van Loan's block form).
//! - [`linear`]: the arm and a law linearised at a frozen point of eq. (21)'s motion.
//! - [`sampled`]: the sampled loop with a constant delay of whole and part periods.
//! - [`arm_loop`]: the bench's controller (backward difference, forward-Euler z) as a loop.
//! - [`margins`]: spectral radius against delay, the delay margins.
//! - [`jitter`]: the jitter margin by a small-gain bound on the sampled loop.
//! - [`cost`]: the stationary cost of the loop under noise and random delays.
//! - [`par`]: the independent computations (frozen points, delays) on every core, in order.
//! - [`report`]: [`analyze`] of a scenario, as a table or JSON.
//! - [`predict`]: one law's loops built once, many scenarios' predictions on them.

pub mod arm_loop;
pub mod cost;
pub mod expm;
pub mod hqr;
pub mod jitter;
pub mod linear;
pub mod margins;
pub mod par;
pub mod predict;
pub mod report;
pub mod sampled;

pub use report::{Analysis, analyze, analyze_with_progress};
