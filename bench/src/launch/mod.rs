//! `hilbench run`: starts the plant, controller and monitor processes of one bench,
//! watches them, stops them, and reads the monitor's summary.
//!
//! The roles are this same executable (`hilbench plant|controller|monitor`). Each
//! listens on a loopback port the system gives it, says which, and connects to the
//! roles started before it (no multicast scouting), unless a Zenoh config file says
//! otherwise. The launch goes in four steps:
//! [`plan`] the topology, [`start`] the roles behind a guard that stops them on every
//! exit path, [`supervise`] them to the end, and read the summary.
//!
//! - [`affinity`]: the CPUs each role runs on.
//! - [`ports`]: where a process started listens, as it reports it.
//! - [`roles`]: the processes started, their logs, the guard.
//! - [`secure`]: the secure profile (router with authentication and access control).
//! - [`tui`]: the terminal dashboard. [`coordinate`]: one trial of roles started anywhere.

pub mod affinity;
pub mod coordinate;
pub mod guard;
pub mod ports;
pub mod roles;
pub mod secure;
pub mod tui;

pub use ports::await_endpoint;

use anyhow::Context;
use hil_common::lifecycle::stop_requested;
use hil_common::metrics::Summary;
use hil_common::report;
use hil_common::run_folder::RunFolder;
use hil_common::scenario::Scenario;
use hil_common::session::{LOOPBACK_ANY, NetworkArgs, RoleArgs, ZenohProfile};
use hil_common::waits::{
    COMMAND_EXIT_GRACE, EXTERNAL_CONTROLLER_WAIT, LOCKSTEP_TICK_ALLOWANCE, PEER_TIMEOUT, STARTUP_ALLOWANCE,
    STOP_WIND_DOWN, WIND_DOWN,
};
use hil_controller::process::ControllerArgs;
use hil_monitor::process::MonitorArgs;
use hil_plant::process::PlantArgs;
use roles::{Role, Started, describe, describe_aside, spawn};
use std::path::PathBuf;
use std::time::{Duration, Instant};

/// The launcher's one deadline for a run, from the start: the plant's wait for the
/// other roles (120 s for an external controller, else 30 s), plus
/// [`STARTUP_ALLOWANCE`], plus the trial: 3 T, and in lockstep
/// [`LOCKSTEP_TICK_ALLOWANCE`] a tick more. Roles still running then are killed, and
/// the launcher says which deadline it was.
pub fn run_deadline(l: &Launch) -> Duration {
    let presence = l.presence_wait();
    let trial = Duration::from_secs_f64(l.scenario.duration_s * 3.0)
        + match l.scenario.clock {
            hil_common::scenario::ClockMode::Lockstep => LOCKSTEP_TICK_ALLOWANCE * l.scenario.ticks(),
            hil_common::scenario::ClockMode::Realtime => Duration::ZERO,
        };
    presence + STARTUP_ALLOWANCE + trial
}

/// The three roles, in the order they are reported (they start in [`START_ORDER`]).
pub const ROLES: [&str; 3] = ["plant", "controller", "monitor"];

/// How to launch one bench.
#[derive(Debug, Clone)]
pub struct Launch {
    pub scenario: Scenario,
    pub bench_id: String,
    pub out: PathBuf,
    pub zenoh_config: Option<PathBuf>,
    pub profile: ZenohProfile,
    /// Extra environment of the three processes (e.g. ZENOH_RUNTIME).
    pub env: Vec<(String, String)>,
    /// Draw the terminal dashboard while the run goes.
    pub tui: bool,
    /// The monitor draws the run's figures (sweeps and perf do not need them).
    pub figures: bool,
    /// The secure profile: the roles are authenticated clients of a router that
    /// enforces access control ([`secure`]).
    pub secure: bool,
    /// Replace another run's files in the run folder (otherwise it is refused).
    pub overwrite: bool,
    /// Which controller closes the loop.
    pub controller: ControllerSource,
    /// The monitor serves the run over the Foxglove WebSocket protocol at this address.
    pub foxglove: Option<String>,
    /// A ROS 2 node is the controller (`run --ros2`): the recording also holds each
    /// status as a ROS 2 JointState.
    pub ros2: bool,
    /// The monitor's niceness (off the loop: at a lower priority its compression and
    /// file writes yield the cores to the plant and the controller) and the plant's
    /// tick-thread priority ([`PriorityArgs`]).
    pub priority: PriorityArgs,
    /// Say on stderr each role that fails as it does (`run` without its dashboard), not
    /// only in [`RunResult::failed`]: a wind-down takes seconds, and a user who sees
    /// nothing meanwhile presses Ctrl-C twice and loses the cause.
    pub report_failures: bool,
}

/// The real-time knobs of `run` and `soak`: where the loop's processes run.
#[derive(Debug, Clone, Copy, clap::Args)]
pub struct PriorityArgs {
    /// Niceness of the monitor process, 0..=19 (0: the same priority as the loop).
    #[arg(long, value_name = "N", default_value_t = MONITOR_NICE,
          value_parser = clap::value_parser!(i32).range(0..=19))]
    pub monitor_nice: i32,
    /// Real time: run the plant's tick thread under SCHED_FIFO at this priority (1..=99;
    /// root or an RLIMIT_RTPRIO; refused: the plant says so and ticks as before).
    #[arg(long, value_name = "P", default_value_t = 0, value_parser = clap::value_parser!(i32).range(0..=99))]
    pub fifo_priority: i32,
    /// The CPUs of each role: `auto` (plant and controller on one CPU, the monitor on
    /// the others), `off` (the scheduler decides) or `plant=1,controller=1,monitor=0`.
    #[arg(long, value_name = "SPEC", default_value = "auto", value_parser = affinity::Affinity::parse)]
    pub affinity: affinity::Affinity,
}

impl Default for PriorityArgs {
    fn default() -> Self {
        PriorityArgs { monitor_nice: MONITOR_NICE, fifo_priority: 0, affinity: affinity::Affinity::default() }
    }
}

/// The monitor's default niceness: 0, as the loop. A niced monitor (`--monitor-nice 10`)
/// did not measurably help in the soaks of BENCHMARKS.md, where the host's steal time
/// decided the misses; it stays a knob, not a default.
pub const MONITOR_NICE: i32 = 0;

impl Launch {
    /// How long the plant waits for the other roles: 120 s for an external controller;
    /// with a ROS 2 node, the bridge's wait for the node (up to 120 s) and then 30 s; else
    /// 30 s.
    pub fn presence_wait(&self) -> Duration {
        match (&self.controller, self.ros2) {
            (ControllerSource::External, _) => EXTERNAL_CONTROLLER_WAIT,
            (_, true) => EXTERNAL_CONTROLLER_WAIT + PEER_TIMEOUT,
            _ => PEER_TIMEOUT,
        }
    }

    /// A launch of `scenario` as bench `bench_id` into `out` with the bench's own
    /// controller, the standard profile, no dashboard and no Foxglove; the rest is set
    /// field by field.
    pub fn new(scenario: Scenario, bench_id: &str, out: PathBuf) -> Launch {
        Launch {
            scenario,
            bench_id: bench_id.to_owned(),
            out,
            zenoh_config: None,
            profile: ZenohProfile::default(),
            env: Vec::new(),
            tui: false,
            figures: true,
            secure: false,
            overwrite: false,
            controller: ControllerSource::Bench,
            foxglove: None,
            ros2: false,
            priority: PriorityArgs::default(),
            report_failures: false,
        }
    }
}

/// The controller of a launch: the bench's own, a command the launcher starts, or one
/// started elsewhere that joins by the bench id (docs/protocol.md).
#[derive(Debug, Clone, Default, PartialEq, Eq)]
pub enum ControllerSource {
    #[default]
    Bench,
    /// A shell command, started with [`ENV_BENCH_ID`], [`ENV_CONNECT`] and
    /// [`ENV_SCENARIO`] in its environment.
    Command(String),
    /// Nothing is started: the plant waits (bounded) for a controller to join.
    External,
}

/// Environment of an external controller: the bench id.
pub const ENV_BENCH_ID: &str = "HILBENCH_BENCH_ID";
/// Environment of an external controller: comma-separated Zenoh endpoints to connect
/// to (the plant's and the monitor's).
pub const ENV_CONNECT: &str = "HILBENCH_CONNECT";
/// Environment of an external controller: the run's scenario file (TOML).
pub const ENV_SCENARIO: &str = "HILBENCH_SCENARIO";

/// File of the run folder that lists where the bench's Zenoh sessions listen (JSON,
/// role or "router" -> endpoint): a dashboard, a probe or `hilbench attack` joins there.
pub const ENDPOINTS_FILE: &str = "endpoints.json";

/// A role that did not end well.
#[derive(Debug)]
pub struct Failure {
    pub role: String,
    pub what: String,
    pub log: PathBuf,
    /// The last lines the role wrote on stderr.
    pub last_words: Vec<String>,
    /// Why its log is incomplete, if it is (a full disk).
    pub log_error: Option<String>,
}

impl Failure {
    /// `r`'s failure, `what` became of it, with its last words.
    fn of(r: &mut Role, what: String) -> Failure {
        let (last_words, log_error) = r.last_words();
        Failure { role: r.name.to_owned(), what, log: r.log.clone(), last_words, log_error }
    }

    /// The role, what became of it and its log, then its last words (all of them when its
    /// log is incomplete), on stderr.
    pub fn report(&self) {
        report!("hilbench: the {} {} (log: {})", self.role, self.what, self.log.display());
        if let Some(e) = &self.log_error {
            report!("hilbench: the {}'s log {} is incomplete: {e}; its last words:", self.role, self.log.display());
            self.last_words.iter().for_each(|l| report!("  {l}"));
        } else if let Some(l) = self.last_words.last() {
            report!("  {l}");
        }
    }
}

/// What became of a run.
#[derive(Debug)]
pub struct RunResult {
    pub summary: Option<Summary>,
    /// Roles that died (exit status not success) before the trial ended.
    pub failed: Vec<Failure>,
    /// The run was stopped by this signal (forwarded to the roles as SIGTERM).
    pub stopped_by: Option<i32>,
    /// The roles the launcher confined to CPUs (`--affinity`), and their CPUs.
    pub cpus: Vec<(&'static str, affinity::CpuSet)>,
}

/// A fresh bench id: process id and time, unique on this host.
pub fn fresh_bench_id() -> String {
    let t = std::time::SystemTime::now().duration_since(std::time::UNIX_EPOCH).map(|d| d.as_micros()).unwrap_or(0);
    format!("b{}-{}", std::process::id(), t % 1_000_000_000)
}

/// Where each role joins the network, and the router of the secure profile: filled in
/// as the processes start, each listening on a port the system gives it and saying
/// which ([`NetworkArgs::endpoint_file`]), so that no two are ever handed one port.
struct Topology {
    /// Role (index in [`ROLES`]) -> the endpoint it listens on, once it does.
    endpoints: [Option<String>; 3],
    secure: Option<secure::SecureFiles>,
    router_ep: String,
}

/// For the secure profile, writes its files.
fn plan(l: &Launch) -> anyhow::Result<Topology> {
    let secure = if l.secure { Some(secure::prepare(&l.out.join(secure::DIR))?) } else { None };
    Ok(Topology { endpoints: Default::default(), secure, router_ep: String::new() })
}

/// Index of the controller in [`ROLES`].
const CONTROLLER: usize = 1;
/// The order the roles start in: each connects to those before it, and a controller
/// that is not the bench's joins the plant and the monitor.
const START_ORDER: [usize; 3] = [0, 2, CONTROLLER];

/// Where a process of the run says it listens (in the run folder).
fn endpoint_file(l: &Launch, name: &str) -> PathBuf {
    l.out.join(format!(".endpoint-{name}"))
}

impl Topology {
    /// The endpoints of the roles started so far, but `except`.
    fn listening(&self, except: usize) -> Vec<String> {
        (0..ROLES.len()).filter(|j| *j != except).filter_map(|j| self.endpoints[j].clone()).collect()
    }

    /// The network of role `i`: the user's config, the router, or a free loopback
    /// port of its own and the roles before it.
    fn net(&self, l: &Launch, i: usize) -> NetworkArgs {
        let mut net = NetworkArgs { profile: l.profile, ..Default::default() };
        match (&l.zenoh_config, &self.secure) {
            (Some(cfg), _) => net.zenoh_config = Some(cfg.clone()),
            (None, Some(sec)) => sec.client_net(&mut net, ROLES[i], &self.router_ep),
            (None, None) => {
                net.listen = vec![LOOPBACK_ANY.into()];
                net.endpoint_file = Some(endpoint_file(l, ROLES[i]));
                net.connect = self.listening(i);
            }
        }
        net
    }

    /// Where a controller joins: the plant's and the monitor's endpoints, or the router.
    fn controller_connect(&self) -> String {
        match &self.secure {
            Some(_) => self.router_ep.clone(),
            None => self.listening(CONTROLLER).join(","),
        }
    }

    /// endpoints.json: role (or router) -> endpoint.
    fn endpoints(&self) -> serde_json::Value {
        match &self.secure {
            Some(_) => serde_json::json!({ "router": self.router_ep }),
            None => (0..ROLES.len())
                .filter_map(|i| Some((ROLES[i].to_owned(), serde_json::Value::from(self.endpoints[i].clone()?))))
                .collect::<serde_json::Map<_, _>>()
                .into(),
        }
    }

    /// How the dashboard joins.
    fn dashboard_net(&self, l: &Launch) -> NetworkArgs {
        let mut net = NetworkArgs { profile: l.profile, ..Default::default() };
        match (&l.zenoh_config, &self.secure) {
            (Some(cfg), _) => net.zenoh_config = Some(cfg.clone()),
            (None, Some(sec)) => sec.client_net(&mut net, secure::OPERATOR, &self.router_ep),
            (None, None) => net.connect = self.listening(usize::MAX),
        }
        net
    }
}

/// The command line of role `i` of a launch.
fn role_args(l: &Launch, top: &Topology, i: usize, scenario_path: &std::path::Path) -> Vec<String> {
    let role = RoleArgs { bench_id: l.bench_id.clone(), scenario: scenario_path.to_owned(), net: top.net(l, i) };
    match ROLES[i] {
        "plant" => PlantArgs {
            role,
            wait_start: false,
            presence_timeout_s: l.presence_wait().as_secs(),
            fifo_priority: l.priority.fifo_priority,
            efforts: false,
        }
        .to_args(),
        "monitor" => MonitorArgs {
            role,
            out: l.out.clone(),
            no_figures: !l.figures,
            overwrite: false,
            foxglove: l.foxglove.clone(),
            folder_owned_by_launcher: true,
            ros2_joint_states: l.ros2,
            controller_command: match &l.controller {
                ControllerSource::Bench => None,
                ControllerSource::Command(c) => Some(c.clone()),
                ControllerSource::External => Some("external".into()),
            },
        }
        .to_args(),
        _ => ControllerArgs { role }.role.to_args(),
    }
}

/// Starts the router (secure profile) and the three roles; the guard stops them all if
/// anything later fails. The router, if any, is the guard's first entry; the roles
/// follow in the order of [`ROLES`].
fn start(l: &Launch, top: &mut Topology, scenario_path: &std::path::Path) -> anyhow::Result<(Started, usize)> {
    let exe = std::env::current_exe().context("locating hilbench")?;
    let mut started = Started::default();
    match guard::Guard::start() {
        Ok(g) => started.guard = Some(g),
        Err(e) => {
            report!("hilbench: no guardian process ({e}): a launcher killed by SIGKILL may leave processes behind")
        }
    }
    if let Some(sec) = &top.secure {
        let net = NetworkArgs {
            zenoh_config: Some(sec.router_config.clone()),
            listen: vec![LOOPBACK_ANY.into()],
            endpoint_file: Some(endpoint_file(l, "router")),
            ..Default::default()
        };
        let log = l.out.join("router.log");
        started.push(spawn(&exe, "router", &net.to_args(), &l.env, &log, 0, Default::default())?);
        top.router_ep = await_endpoint(started.roles.last_mut().expect("just pushed"), &endpoint_file(l, "router"))?;
    }
    let first_role = started.roles.len();
    let cpus = l.priority.affinity.sets(affinity::CpuSet::allowed());
    for i in START_ORDER {
        let name = ROLES[i];
        let log = l.out.join(format!("{name}.log"));
        let role = match (&l.controller, i == CONTROLLER) {
            (ControllerSource::External, true) => continue,
            (ControllerSource::Command(cmd), true) => {
                let mut env = l.env.clone();
                // `hilbench bridge ...` in the command is this hilbench, found first
                let path = std::env::var_os("PATH").unwrap_or_default();
                let dirs =
                    exe.parent().map(std::path::Path::to_path_buf).into_iter().chain(std::env::split_paths(&path));
                let path = std::env::join_paths(dirs).context("the controller command's PATH")?;
                env.extend([
                    ("PATH".to_owned(), path.to_string_lossy().into_owned()),
                    (ENV_BENCH_ID.to_owned(), l.bench_id.clone()),
                    (ENV_CONNECT.to_owned(), top.controller_connect()),
                    (ENV_SCENARIO.to_owned(), scenario_path.display().to_string()),
                ]);
                roles::spawn_shell(name, cmd, &env, &log)?
            }
            _ => {
                let nice = if name == "monitor" { l.priority.monitor_nice } else { 0 };
                let args = role_args(l, top, i, scenario_path);
                spawn(&exe, name, &args, &l.env, &log, nice, cpus[i])?
            }
        };
        started.push(role);
        let reports = !matches!((&l.controller, i == CONTROLLER), (ControllerSource::Command(_), true));
        if reports && l.zenoh_config.is_none() && top.secure.is_none() {
            top.endpoints[i] =
                Some(await_endpoint(started.roles.last_mut().expect("just pushed"), &endpoint_file(l, name))?);
        }
    }
    let order = |r: &Role| ROLES.iter().position(|n| *n == r.name).unwrap_or(0);
    started.roles[first_role..].sort_by_key(order);
    std::fs::write(l.out.join(ENDPOINTS_FILE), serde_json::to_string_pretty(&top.endpoints())?)
        .with_context(|| format!("writing {}", l.out.join(ENDPOINTS_FILE).display()))?;
    Ok((started, first_role))
}

/// Watches the roles to their end: a role that dies starts the others' wind-down, a
/// stop request (signal) is forwarded to them as SIGTERM, a run past its deadline is
/// killed. A role still running [`WIND_DOWN`] after the wind-down began (one waiting for
/// a peer that died before it joined) is asked to stop with SIGTERM, so it ends as a
/// stopped role does (its lock let go, its log whole), and killed only if it is still
/// there [`STOP_WIND_DOWN`] later. Returns the failures, the signal that stopped the
/// run, and a plant's exit on a stop signal of its own (128 + N) with what it would be as
/// a failure: [`launch`] tells by the summary whether it was a clean stop.
fn supervise(l: &Launch, roles: &mut [Role]) -> anyhow::Result<(Vec<Failure>, Option<i32>, Option<(i32, Failure)>)> {
    let allowed = run_deadline(l);
    let deadline = Instant::now() + allowed;
    let mut failed = Vec::new();
    let mut wind_down_from: Option<Instant> = None;
    let mut stopped_by = None;
    let mut command_exit: Option<Instant> = None;
    // when the launcher asked the roles still running at the wind-down's end to stop
    let mut asked_from: Option<Instant> = None;
    let mut asked = vec![false; roles.len()];
    // a plant that a signal of its own stopped (128 + N)
    let mut plant_stopped_by: Option<(i32, Failure)> = None;
    let mut fail = |r: &mut Role, what: String| {
        let f = Failure::of(r, what);
        if l.report_failures {
            f.report();
        }
        failed.push(f);
    };
    loop {
        if stop_requested() && stopped_by.is_none() {
            stopped_by = Some(hil_common::lifecycle::stop_signal().unwrap_or(libc::SIGTERM));
            roles.iter().for_each(|r| r.signal(libc::SIGTERM));
        }
        for (r, asked) in roles.iter_mut().zip(&asked).filter(|(r, _)| r.status.is_none()) {
            if let Some(st) = r.child.try_wait()? {
                // with a reconnect window the plant decides whether the trial goes on
                // without the role that died (it may be restarted by hand)
                let waits = l.scenario.timing.reconnect_ms > 0 && r.name != "plant";
                r.status = Some(st);
                if *asked {
                    let why = format!(
                        "did not stop within {} s after the run's end began; stopped by SIGTERM {}",
                        WIND_DOWN.as_secs(),
                        describe_aside(&st)
                    );
                    fail(r, why);
                } else if let Some(sig) = stop_signal_of(&st)
                    && (stopped_by.is_some() || r.name == "plant")
                {
                    // the stop the launcher forwarded, or one the plant was given itself
                    if r.name == "plant" && stopped_by.is_none() {
                        plant_stopped_by = Some((sig, Failure::of(r, describe(&st))));
                    }
                } else if !st.success() {
                    fail(r, describe(&st));
                    if !waits {
                        wind_down_from.get_or_insert_with(Instant::now);
                    }
                }
            }
        }
        if roles.iter().all(|r| r.status.is_some()) {
            break;
        }
        if let Some(c) = roles.iter().position(|r| r.name == "controller")
            && matches!(l.controller, ControllerSource::Command(_))
            && roles[c].status.is_some_and(|st| st.success())
            && roles[0].status.is_none()
            && wind_down_from.is_none()
        {
            let since = *command_exit.get_or_insert_with(Instant::now);
            if since.elapsed() > COMMAND_EXIT_GRACE {
                // "the controller " comes first in the line that reports it
                let why = format!(
                    "command exited (status 0) while the trial had not ended (the plant still ran {} s later): a \
                     controller must stay until the plant's end event",
                    COMMAND_EXIT_GRACE.as_secs()
                );
                fail(&mut roles[c], why);
                wind_down_from = Some(Instant::now());
            }
        }
        if roles[0].status.is_some() {
            wind_down_from.get_or_insert_with(Instant::now);
        }
        let grace = if stopped_by.is_some() { STOP_WIND_DOWN } else { WIND_DOWN };
        let wound_down = wind_down_from.is_some_and(|t| t.elapsed() > grace);
        if wound_down && stopped_by.is_none() && asked_from.is_none() {
            for (r, asked) in roles.iter_mut().zip(asked.iter_mut()).filter(|(r, _)| r.status.is_none()) {
                // one that ended by itself since its look above is not called stopped
                // (its exit status stays with the child for that look's next pass)
                if r.child.try_wait().ok().flatten().is_none() {
                    r.signal(libc::SIGTERM);
                    *asked = true;
                }
            }
            asked_from = Some(Instant::now());
        }
        let past_deadline = Instant::now() > deadline;
        let past_ask = asked_from.is_some_and(|t| t.elapsed() > STOP_WIND_DOWN);
        // a stop request after the launcher's own SIGTERM leaves those asked their
        // STOP_WIND_DOWN from it
        if past_deadline || past_ask || (wound_down && stopped_by.is_some() && asked_from.is_none()) {
            let why = if past_deadline {
                format!(
                    "still running at the launcher's deadline ({:.0} s: the wait for the roles, {} s to start, the trial's 3 T{}); killed",
                    allowed.as_secs_f64(),
                    STARTUP_ALLOWANCE.as_secs(),
                    if l.scenario.clock == hil_common::scenario::ClockMode::Lockstep { " and 2 ms a tick" } else { "" }
                )
            } else if past_ask {
                format!(
                    "did not stop within {} s after the run's end began, nor {} s after SIGTERM; killed",
                    WIND_DOWN.as_secs(),
                    STOP_WIND_DOWN.as_secs()
                )
            } else {
                format!("did not stop within {} s after the run's end began; killed", grace.as_secs())
            };
            for r in roles.iter_mut().filter(|r| r.status.is_none()) {
                r.kill();
                fail(r, why.clone());
            }
            break;
        }
        std::thread::sleep(Duration::from_millis(10));
    }
    Ok((failed, stopped_by, plant_stopped_by))
}

/// The stop signal (SIGINT, SIGTERM, SIGHUP) a role's exit status says it ended on:
/// 128 + N, the code of a clean end after a stop by signal N, or killed by it (a user's
/// controller command without a handler).
fn stop_signal_of(st: &std::process::ExitStatus) -> Option<i32> {
    use std::os::unix::process::ExitStatusExt;
    let sig = st.code().map(|c| c - 128).or(st.signal())?;
    [libc::SIGINT, libc::SIGTERM, libc::SIGHUP].contains(&sig).then_some(sig)
}

/// Runs one bench to the end and returns the monitor's summary. `on_start` gets the
/// roles' pids once they run.
pub fn launch(l: &Launch, on_start: impl FnOnce(&[(&'static str, u32)])) -> anyhow::Result<RunResult> {
    let _folder = RunFolder::claim(&l.out, l.overwrite)?;
    let scenario_path = l.out.join("scenario.toml");
    // a URDF that is no regular file (a pipe: `--arm <(xacro ...)`) was read once, with
    // the scenario: the roles read its text from the run folder, not the pipe again
    let mut scenario = l.scenario.clone();
    // a `[ros2]` section names a ROS 2 node as the controller: a launch of another
    // controller (a sweep's, a soak's) runs without it, and says so
    if !l.ros2 && scenario.ros2.take().is_some() {
        report!("hilbench: the scenario's [ros2] section is not used: this run's controller is not a ROS 2 node");
    }
    if let Some(path) = &scenario.arm.urdf
        && (!std::fs::metadata(path).is_ok_and(|m| m.is_file())
            || path.starts_with("/proc")
            || path.starts_with("/dev"))
        && let Some(text) = scenario.arm.urdf_text()?
    {
        let copy = l.out.join("arm.urdf");
        std::fs::write(&copy, text.as_bytes()).with_context(|| format!("writing {}", copy.display()))?;
        scenario.arm.urdf = Some(copy);
    }
    std::fs::write(&scenario_path, scenario.to_toml())
        .with_context(|| format!("writing {}", scenario_path.display()))?;
    let mut top = plan(l)?;
    let (mut started, first_role) = start(l, &mut top, &scenario_path)?;
    let pids: Vec<(&'static str, u32)> = started.roles[first_role..].iter().map(|r| (r.name, r.pid())).collect();
    let cpus = started.roles[first_role..].iter().filter(|r| !r.cpus.is_empty()).map(|r| (r.name, r.cpus)).collect();
    on_start(&pids);
    if l.controller == ControllerSource::External {
        // then the three values as lines a shell can take (`export` each)
        report!(
            "hilbench: waiting up to {} s for a controller of bench {}; it joins with:\n{ENV_BENCH_ID}={}\n{ENV_CONNECT}={}\n{ENV_SCENARIO}={}",
            EXTERNAL_CONTROLLER_WAIT.as_secs(),
            l.bench_id,
            l.bench_id,
            top.controller_connect(),
            scenario_path.display()
        );
    }
    let finished = std::sync::Arc::new(std::sync::atomic::AtomicBool::new(false));
    let dashboard = l.tui.then(|| {
        let (s, id, done, net) = (l.scenario.clone(), l.bench_id.clone(), finished.clone(), top.dashboard_net(l));
        std::thread::spawn(move || tui::run(&s, &id, net, done))
    });
    let (mut failed, mut stopped_by, plant_stop) = supervise(l, &mut started.roles[first_role..])?;
    finished.store(true, std::sync::atomic::Ordering::Relaxed);
    drop(started); // the router, if any
    if let Some(h) = dashboard {
        match h.join() {
            Ok(Err(e)) => report!("hilbench: dashboard: {e:#}"),
            Err(_) => report!("hilbench: dashboard thread panicked"),
            Ok(Ok(())) => {}
        }
    }
    let path = l.out.join(hil_monitor::process::SUMMARY_FILE);
    let summary: Option<Summary> = std::fs::read_to_string(&path).ok().and_then(|t| serde_json::from_str(&t).ok());
    // a plant that exited 128 + N stopped the run by N when its trial ended cleanly (the
    // summary says stopped); else it ended at once (a second SIGINT) or before the start
    if let Some((sig, f)) = plant_stop {
        if summary.as_ref().is_some_and(|s| s.outcome == hil_common::metrics::Outcome::STOPPED) {
            stopped_by = stopped_by.or(Some(sig));
        } else {
            if l.report_failures {
                f.report();
            }
            failed.push(f);
        }
    }
    Ok(RunResult { summary, failed, stopped_by, cpus })
}
