//! The bench's experiments, each with its figure beside its data.
//!
//! - [`paper`]: section 4 of the paper on the emulator (figures 5-8, report.md).
//! - [`sweep`]: a grid over delay, jitter, loss, controllers and seeds.
//! - [`soak`]: a long real-time run with each role's memory sampled.
//! - [`perf`]: the loop against raw Zenoh ping-pong.
//! - [`ladder`]: `perf --rates`, the loop at several rates.

pub mod ladder;
pub mod paper;
pub mod perf;
pub mod soak;
pub mod sweep;
