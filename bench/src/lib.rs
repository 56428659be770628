//! hilbench: the launcher. `sim` runs a trial in one process; `run` starts the plant,
//! controller and monitor processes over Zenoh; `plant`, `controller` and `monitor`
//! run one role each.

pub mod attack;
pub mod cli;
pub mod coordinate;
pub mod launcher;
pub mod paper;
pub mod perf;
pub mod plot;
pub mod scenario_args;
pub mod secure;
pub mod soak;
pub mod sweep;
pub mod trial;
pub mod tui;
