//! `hilbench plant --ros2`: the plant role that speaks ROS 2 itself. The plant runs as
//! ever on the main thread, each sample with its effort; the ROS 2 link ([`super::ros2`])
//! is the trial's controller role on a thread of the same process, its bench session
//! connected to a loopback listener the plant's session opens for it. The ROS 2 node
//! joins at `--ros2-listen` as it would join `hilbench bridge --ros2`; a monitor joins
//! the plant as for any plant.
//!
//! The two sides end together: a ROS 2 side that fails (a bad `--ros2-listen`, a port
//! taken, no node within `--ros2-wait-s`) ends the process at once with its exit code;
//! once the plant has ended, its ROS 2 side is asked to stop, and every node it started
//! is ended before the process exits.

use super::{BridgeArgs, Ros2Flags};
use hil_common::exit::{EXIT_BAD_INPUT, exit_code_of};
use hil_common::session::{NetworkArgs, RoleArgs};
use hil_common::waits::{ENDPOINTS_WAIT, PEER_TIMEOUT};
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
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

/// The loopback listener the plant opens for its ROS 2 side.
const SIDE_LISTEN: &str = "tcp/127.0.0.1:0";
/// How long the process waits, after the plant's end, for its ROS 2 side to end.
const ROS2_END_WAIT: Duration = Duration::from_secs(10);

/// `hilbench plant`: the plant role, with its ROS 2 side when asked.
pub fn main_with(cmd: &PlantCmd) -> std::process::ExitCode {
    if !cmd.ros2 {
        return hil_plant::process::main_with(&cmd.plant);
    }
    let mut plant = cmd.plant.clone();
    let bad = |what: &str| {
        hil_common::report!("hilbench plant: --ros2 {what}");
        std::process::ExitCode::from(EXIT_BAD_INPUT)
    };
    let net = &plant.role.net;
    if net.zenoh_user.is_some() || net.zenoh_config.is_some() {
        return bad("takes neither --zenoh-user nor --zenoh-config (its ROS 2 side joins the plant on the loopback)");
    }
    // the ROS 2 side's settings before anything starts: a bad one is said at once
    if let Ok((s, _)) = plant.role.load()
        && let Err(e) = super::ros2_settings(&s, cmd.ros2_flags.ros2_listen.as_deref(), cmd.ros2_flags.ros2_domain)
    {
        hil_common::report!("hilbench plant: {e:#}");
        return std::process::ExitCode::from(exit_code_of(e.as_ref()));
    }
    let dir = match private_dir() {
        Ok(d) => d,
        Err(e) => {
            hil_common::report!("hilbench plant: a private folder for the plant's endpoints: {e}");
            return std::process::ExitCode::from(hil_common::exit::EXIT_FAILURE);
        }
    };
    plant.efforts = true;
    // the ROS 2 side joins once the node has: the plant waits for it as long, and more
    let wait_s = cmd.ros2_flags.ros2_wait_s.ceil() as u64;
    plant.presence_timeout_s = plant.presence_timeout_s.max(wait_s + PEER_TIMEOUT.as_secs());
    plant.role.net.listen.push(SIDE_LISTEN.into());
    let endpoints = plant.role.net.endpoint_file.clone().unwrap_or_else(|| dir.join("endpoints"));
    plant.role.net.endpoint_file = Some(endpoints.clone());
    let bridge = BridgeArgs {
        role: RoleArgs {
            bench_id: plant.role.bench_id.clone(),
            scenario: plant.role.scenario.clone(),
            net: NetworkArgs { profile: plant.role.net.profile, ..NetworkArgs::default() },
        },
        udp: None,
        serial: None,
        baud: 0,
        ros2: true,
        ros2_flags: cmd.ros2_flags.clone(),
        answer_timeout_ms: super::DEFAULT_ANSWER_TIMEOUT_MS,
    };
    let ending = Arc::new(AtomicBool::new(false));
    let e = ending.clone();
    let side = std::thread::Builder::new().name("ros2".into()).spawn(move || ros2_side(bridge, &endpoints, &e));
    let code = hil_plant::process::main_with(&plant);
    // the plant has ended: its ROS 2 side stops (a stop request ends its waits), and no
    // node it started outlives the process
    ending.store(true, Ordering::SeqCst);
    hil_common::lifecycle::request_stop();
    if let Ok(side) = side {
        let waited = Instant::now();
        while !side.is_finished() && waited.elapsed() < ROS2_END_WAIT {
            std::thread::sleep(Duration::from_millis(20));
        }
        if side.is_finished() {
            let _ = side.join();
        }
    }
    super::ros2::end_every_node();
    let _ = std::fs::remove_dir_all(&dir);
    code
}

/// A folder of this process's own (mode 0700, a name no one else could have made first).
fn private_dir() -> std::io::Result<std::path::PathBuf> {
    use std::os::unix::fs::DirBuilderExt;
    let mut random = [0u8; 8];
    std::io::Read::read_exact(&mut std::fs::File::open("/dev/urandom")?, &mut random)?;
    let hex: String = random.iter().map(|b| format!("{b:02x}")).collect();
    let dir = std::env::temp_dir().join(format!("hilbench-plant-{}-{hex}", std::process::id()));
    std::fs::DirBuilder::new().mode(0o700).create(&dir)?;
    Ok(dir)
}

/// The ROS 2 side: once the plant's session says where it listens, the bridge's role
/// with its bench session connected to the plant's loopback listener. A failure before
/// the plant has ended ends the process with its exit code (the trial cannot go on
/// without its controller), the nodes it started ended first.
fn ros2_side(mut bridge: BridgeArgs, endpoints: &std::path::Path, ending: &AtomicBool) {
    let started = Instant::now();
    let listened = loop {
        match std::fs::read_to_string(endpoints) {
            Ok(t) if !t.trim().is_empty() => break Some(t),
            _ if ending.load(Ordering::SeqCst) => return,
            _ if started.elapsed() > ENDPOINTS_WAIT => break None,
            _ => std::thread::sleep(Duration::from_millis(10)),
        }
    };
    let Some(listened) = listened else {
        hil_common::report!("hilbench plant: the plant's session reported no endpoint within {ENDPOINTS_WAIT:?}");
        std::process::exit(i32::from(hil_common::exit::EXIT_FAILURE));
    };
    let all: Vec<String> = listened.lines().map(str::trim).filter(|l| !l.is_empty()).map(String::from).collect();
    let loopback: Vec<String> = all.iter().filter(|l| l.starts_with("tcp/127.0.0.1:")).cloned().collect();
    bridge.role.net.connect = if loopback.is_empty() { all } else { loopback };
    match super::bridge(&bridge) {
        Ok(r) => {
            hil_common::report!("hilbench plant: its ROS 2 side: {}", serde_json::to_string(&r).unwrap_or_default())
        }
        Err(_) if ending.load(Ordering::SeqCst) => {}
        Err(e) => {
            hil_common::report!("hilbench plant: its ROS 2 side: {e:#}");
            super::ros2::end_every_node();
            std::process::exit(i32::from(exit_code_of(e.as_ref())));
        }
    }
}
