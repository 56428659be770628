//! hilbench: the launcher. `sim` runs a trial in one process; `run` starts the plant,
//! controller and monitor processes over Zenoh; `plant`, `controller` and `monitor`
//! run one role each.
//!
//! - [`cli`]: the command line; errors become exit codes in one place.
//! - [`scenario_args`]: the scenario flags shared by `sim`, `run`, `sweep`, `soak`.
//! - [`launch`]: `run`'s launcher (ports, roles, secure profile, dashboard, coordinator).
//! - [`trial`]: the in-process trial (`sim`).
//! - [`attack`]: a hostile session on a bench's keys.
//! - [`bridge`]: the controller role for a board over UDP or serial.
//! - [`dynamics_command`]: `hilbench dynamics`, an arm's M(q), C q' + g and g(q) from its URDF.
//! - [`experiments`]: `paper`, `sweep`, `soak`, `perf`, each with its figure.

pub mod attack;
pub mod bridge;
pub mod cli;
pub mod dynamics_command;
pub mod experiments;
pub mod launch;
pub mod rerun;
pub mod scenario_args;
pub mod stdout;
pub mod trial;
