//! `hilbench plant --ros2`: the plant role that speaks ROS 2 itself. The plant runs as
//! ever on the main thread, each sample with its effort; the ROS 2 link ([`super::ros2`])
//! is the trial's controller role on a thread of the same process, its bench session
//! connected to the plant's own (the endpoints the plant's session reports once open).
//! The ROS 2 node joins at `--ros2-listen` as it would join `hilbench bridge --ros2`; a
//! monitor joins the plant as for any plant.

use super::{BridgeArgs, Ros2Flags};
use hil_common::session::{NetworkArgs, RoleArgs};
use std::time::{Duration, Instant};

/// `hilbench plant`'s arguments: the plant role's, and the ROS 2 side's.
#[derive(Debug, clap::Args)]
pub struct PlantCmd {
    #[command(flatten)]
    pub plant: hil_plant::process::PlantArgs,
    /// Speak ROS 2 in this process: a ROS 2 node (rmw_zenoh) is the controller, joining
    /// at --ros2-listen; each sample goes out as a JointState with the torque in force
    /// (docs/ros2.md).
    #[arg(long)]
    pub ros2: bool,
    #[command(flatten)]
    pub ros2_flags: Ros2Flags,
}

/// How long the plant's session has to report where it listens.
const ENDPOINTS_WAIT: Duration = Duration::from_secs(30);
/// How long the process waits, after the plant's end, for its ROS 2 side to end (and end
/// the node it started).
const ROS2_END_WAIT: Duration = Duration::from_secs(15);

/// `hilbench plant`: the plant role, with its ROS 2 side when asked.
pub fn main_with(cmd: &PlantCmd) -> std::process::ExitCode {
    if !cmd.ros2 {
        return hil_plant::process::main_with(&cmd.plant);
    }
    let mut plant = cmd.plant.clone();
    if plant.role.net.zenoh_user.is_some() {
        hil_common::report!("hilbench plant: --ros2 with --zenoh-user: the ROS 2 side cannot be the controller user");
        return std::process::ExitCode::from(hil_common::exit::EXIT_BAD_INPUT);
    }
    plant.efforts = true;
    // the ROS 2 side joins once the node has: the plant waits for it as long, and more
    let wait_s = cmd.ros2_flags.ros2_wait_s.ceil() as u64;
    plant.presence_timeout_s = plant.presence_timeout_s.max(wait_s + hil_plant::process::PRESENCE_TIMEOUT.as_secs());
    let own_file = plant.role.net.endpoint_file.is_none();
    let endpoints = plant.role.net.endpoint_file.clone().unwrap_or_else(|| {
        std::env::temp_dir().join(format!("hilbench-plant-{}.endpoints", std::process::id()))
    });
    let _ = std::fs::remove_file(&endpoints);
    plant.role.net.endpoint_file = Some(endpoints.clone());
    let bridge = BridgeArgs {
        role: RoleArgs {
            bench_id: plant.role.bench_id.clone(),
            scenario: plant.role.scenario.clone(),
            net: NetworkArgs {
                zenoh_config: plant.role.net.zenoh_config.clone(),
                profile: plant.role.net.profile,
                connect: plant.role.net.connect.clone(),
                ..NetworkArgs::default()
            },
        },
        udp: None,
        serial: None,
        baud: 0,
        ros2: true,
        ros2_flags: cmd.ros2_flags.clone(),
        answer_timeout_ms: super::DEFAULT_ANSWER_TIMEOUT_MS,
    };
    let side = std::thread::Builder::new().name("ros2".into()).spawn(move || ros2_side(bridge, &endpoints));
    let code = hil_plant::process::main_with(&plant);
    if let Ok(side) = side {
        let waited = Instant::now();
        while !side.is_finished() && waited.elapsed() < ROS2_END_WAIT {
            std::thread::sleep(Duration::from_millis(20));
        }
        if side.is_finished() {
            let _ = side.join();
        }
    }
    if own_file && let Some(f) = &plant.role.net.endpoint_file {
        let _ = std::fs::remove_file(f);
    }
    code
}

/// The ROS 2 side: once the plant's session says where it listens, the bridge's role
/// with its bench session connected there; what went wrong is said on stderr (the plant
/// then waits out its presence timeout and says the controller is missing).
fn ros2_side(mut bridge: BridgeArgs, endpoints: &std::path::Path) {
    let started = Instant::now();
    let listened = loop {
        match std::fs::read_to_string(endpoints) {
            Ok(t) if !t.trim().is_empty() => break Some(t),
            _ if started.elapsed() > ENDPOINTS_WAIT => break None,
            _ => std::thread::sleep(Duration::from_millis(10)),
        }
    };
    let Some(listened) = listened else {
        hil_common::report!("hilbench plant: the plant's session reported no endpoint within {ENDPOINTS_WAIT:?}");
        return;
    };
    bridge.role.net.connect.extend(listened.lines().map(str::trim).filter(|l| !l.is_empty()).map(String::from));
    match super::bridge(&bridge) {
        Ok(r) => hil_common::report!("hilbench bridge: {}", serde_json::to_string(&r).unwrap_or_default()),
        Err(e) => hil_common::report!("hilbench plant: the ROS 2 side: {e:#}"),
    }
}
