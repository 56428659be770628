//! hilbench monitor: watches every stream of a bench and builds the run summary.
//!
//! - [`collector`]: the summary from the plant's status and the controller's trace
//!   (the same [`hil_common::metrics::Tracking`] as the in-process trial).
//! - [`process`]: the monitor process: subscribe, collect, write `summary.json`.
//! - [`recording`]: run.mcap, its channels and their JSON Schemas (from the types).
//! - [`foxglove`]: the same channels live over the Foxglove WebSocket protocol;
//!   [`layout`]: the run's Foxglove layout, for its arm's joints.
//! - [`plot`]: the run's figures; [`dashboard`]: the terminal dashboard's model.

pub mod collector;
pub mod dashboard;
pub mod foxglove;
pub mod layout;
pub mod plot;
pub mod process;
pub mod recording;
pub mod sealed;

pub use collector::Collector;
