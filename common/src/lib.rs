//! hilbench common: what every process of the bench agrees on.
//!
//! - [`arm`]: the two-link direct-drive arm of section 4 (eq. 7, Table 1);
//!   [`robot`]: any serial arm from a URDF, its n-joint rigid-body dynamics.
//! - [`trajectory`]: the desired joint velocity, eq. (21), and its derivative.
//! - [`time`]: simulated time as integer nanoseconds, counted in ticks of h;
//!   [`canary`]: the platform's own lateness beside the real-time loop's.
//! - [`scenario`]: the TOML scenario schema; its defaults reproduce the paper.
//! - [`metrics`]: the L2_T criterion (eq. 24, discrete form) and the run summary;
//!   [`outcome`]: how a run ended and its clock, as types.
//! - [`wire`], [`keys`], [`session`]: postcard messages, key expressions, Zenoh set-up.
//! - [`hist`]: latency histograms; [`impair`]: the link impairment model.
//! - [`joints`]: one value per joint (1 to 8 joints), the vector of the wire and the loop.
//! - [`role`]: the runtime of every role process (its `main`, joining a bench,
//!   following the plant's trial).
//! - [`lifecycle`]: signals, roles that end with their launcher; [`exit`]: exit codes.
//! - [`waits`]: every wait between the processes, in one table with its rules.
//! - [`run_folder`]: one owner per run folder, atomic writes; [`digest`]: a stable
//!   hash for names processes compare.

pub mod arm;
pub mod canary;
pub mod digest;
pub mod endpoint;
pub mod exit;
pub mod hist;
pub mod impair;
pub mod joints;
pub mod keys;
pub mod lifecycle;
pub mod metrics;
pub mod outcome;
pub mod robot;
#[cfg(feature = "zenoh")]
pub mod role;
pub mod ros2;
pub mod run_folder;
pub mod scenario;
#[cfg(feature = "zenoh")]
pub mod session;
pub mod time;
pub mod trajectory;
pub mod waits;
pub mod wire;

pub use nalgebra::{Matrix2, Vector2};
