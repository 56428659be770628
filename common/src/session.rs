//! Zenoh session set-up shared by every process of the bench.
//!
//! Default profile: peer mode, no multicast scouting (start-up is deterministic), the
//! endpoints given explicitly. A user's Zenoh JSON5 file replaces the defaults; the
//! explicit endpoints are applied on top.

use crate::waits::{LIVELINESS_QUERY_TIMEOUT, START_REQUEST_TIMEOUT, START_WAIT};
use std::path::PathBuf;
use std::time::{Duration, Instant};
use zenoh::Wait;
use zenoh::qos::{CongestionControl, Priority};

/// Where a process joins the Zenoh network.
#[derive(Debug, Clone, Default, PartialEq, clap::Args)]
pub struct NetworkArgs {
    /// A standard Zenoh JSON5 configuration file (replaces the default profile).
    #[arg(long, value_name = "FILE")]
    pub zenoh_config: Option<PathBuf>,
    /// Zenoh endpoints to listen on, e.g. tcp/127.0.0.1:7447 (comma-separated).
    #[arg(long, value_name = "ENDPOINT", value_delimiter = ',')]
    pub listen: Vec<String>,
    /// Zenoh endpoints to connect to (comma-separated).
    #[arg(long, value_name = "ENDPOINT", value_delimiter = ',')]
    pub connect: Vec<String>,
    /// Transport settings applied on top of the config.
    #[arg(long, value_enum, default_value_t = ZenohProfile::default())]
    pub profile: ZenohProfile,
    /// Authenticate as this user (Zenoh user/password; the secure profile).
    #[arg(long, value_name = "USER")]
    pub zenoh_user: Option<String>,
    /// The user's password: the line `USER:password` of this file (default: the
    /// environment variable HILBENCH_ZENOH_PASSWORD).
    #[arg(long, value_name = "FILE", requires = "zenoh_user")]
    pub zenoh_credentials: Option<PathBuf>,
    /// Once the session listens, write the endpoints it listens on to FILE, one a line
    /// (with `--listen tcp/127.0.0.1:0`: the port the system gave; the launcher reads
    /// it, so that no two processes are ever handed one port).
    #[arg(long, value_name = "FILE")]
    pub endpoint_file: Option<PathBuf>,
}

/// The endpoint to listen on for "any free loopback port": the system picks it when the
/// session binds, and [`NetworkArgs::endpoint_file`] says which it picked.
pub const LOOPBACK_ANY: &str = "tcp/127.0.0.1:0";

/// Environment variable holding the password of `--zenoh-user` when no credentials
/// file is given.
pub const PASSWORD_ENV: &str = "HILBENCH_ZENOH_PASSWORD";
/// Where a Zenoh config keeps its user/password dictionary.
const DICTIONARY_KEY: &str = "transport/auth/usrpwd/dictionary_file";

/// The password of `user` in a file of `user:password` lines (Zenoh's dictionary format).
pub fn password_of(file: &std::path::Path, user: &str) -> Result<String, SessionError> {
    let text = std::fs::read_to_string(file).map_err(|e| SessionError::Config(format!("{}: {e}", file.display())))?;
    text.lines()
        .filter_map(|l| l.trim().split_once(':'))
        .find(|(u, _)| u.trim() == user)
        .map(|(_, p)| p.trim().to_owned())
        .filter(|p| !p.is_empty())
        .ok_or_else(|| SessionError::Config(format!("{}: no password for user `{user}`", file.display())))
}

/// Transport settings of the bench's sessions (measured in BENCHMARKS.md).
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, clap::ValueEnum)]
pub enum ZenohProfile {
    /// Zenoh's defaults (QoS priorities on, batching for non-express traffic).
    #[default]
    Standard,
    /// `transport/unicast/lowlatency: true` with `qos/enabled: false` (required by it).
    Lowlatency,
}

impl ZenohProfile {
    pub fn name(self) -> &'static str {
        match self {
            ZenohProfile::Standard => "standard",
            ZenohProfile::Lowlatency => "lowlatency",
        }
    }
}

/// What every role process is started with.
#[derive(Debug, Clone, clap::Args)]
pub struct RoleArgs {
    /// The bench this process belongs to: its keys live under hil/<bench-id>/.
    #[arg(long)]
    pub bench_id: String,
    /// The run's scenario file (TOML), shared by the three roles.
    #[arg(long, value_name = "FILE")]
    pub scenario: PathBuf,
    #[command(flatten)]
    pub net: NetworkArgs,
}

impl RoleArgs {
    /// The command line that gives a child process these arguments.
    pub fn to_args(&self) -> Vec<String> {
        let mut a =
            vec!["--bench-id".into(), self.bench_id.clone(), "--scenario".into(), self.scenario.display().to_string()];
        a.extend(self.net.to_args());
        a
    }

    /// The validated scenario and the bench's keys.
    pub fn load(&self) -> Result<(crate::scenario::Scenario, crate::keys::BenchKeys), crate::scenario::ScenarioError> {
        crate::keys::check_bench_id(&self.bench_id)
            .map_err(|message| crate::scenario::ScenarioError::Flag { flag: "bench-id".into(), message })?;
        let s = crate::scenario::Scenario::from_file(&self.scenario)?;
        s.validate()?;
        Ok((s, crate::keys::BenchKeys::new(&self.bench_id)))
    }
}

#[derive(Debug, thiserror::Error)]
pub enum SessionError {
    #[error("zenoh config: {0}")]
    Config(String),
    #[error("zenoh: {0}")]
    Zenoh(String),
    #[error("timed out after {0:?} waiting for {1}")]
    Timeout(Duration, String),
    #[error("{0}")]
    Duplicate(String),
    /// Another role of the bench runs another scenario.
    #[error("{0}")]
    Mismatch(String),
    #[error("stopped by a signal")]
    Interrupted,
    /// A file the session writes (its endpoint file) could not be written: a full disk,
    /// not the user's input.
    #[error("{0}")]
    Io(String),
    #[error(
        "the plant of bench {0} is present but did not start the trial within {1:?} (a token without a plant behind it?)"
    )]
    NotStarted(String, Duration),
    /// A role the trial needs left before it started.
    #[error("the {} left before the start", .0.name())]
    LeftBeforeStart(crate::keys::Role),
}

fn zerr(e: impl std::fmt::Display) -> SessionError {
    SessionError::Zenoh(e.to_string())
}

/// What is wrong with a Zenoh config file: where it is malformed JSON5 (line, column,
/// what was expected, the line itself), else Zenoh's own first line.
fn config_error(path: &std::path::Path, e: &impl std::fmt::Display) -> String {
    let text = std::fs::read_to_string(path).unwrap_or_default();
    match json5::from_str::<serde_json::Value>(&text) {
        Err(json5::Error::Message { msg, location: Some(at) }) => {
            // pest's message: a position, the line, a caret, then "= expected ..."
            let expected = msg.lines().find_map(|l| l.trim().strip_prefix("= ")).unwrap_or("malformed JSON5");
            let line = text.lines().nth(at.line.saturating_sub(1)).unwrap_or_default().trim();
            format!("{}:{}:{}: {expected} (in `{line}`)", path.display(), at.line, at.column)
        }
        _ => format!("{}: {}", path.display(), first_line(e)),
    }
}

/// Zenoh's config errors carry a debug dump after their first line.
fn first_line(e: &impl std::fmt::Display) -> String {
    e.to_string().lines().next().unwrap_or_default().to_owned()
}

fn json_list(xs: &[String]) -> String {
    serde_json::to_string(xs).unwrap_or_else(|_| "[]".into())
}

impl NetworkArgs {
    /// The command line that gives a child process these arguments (the launcher's
    /// roles): `NetworkArgs::parse(to_args())` is `self`.
    pub fn to_args(&self) -> Vec<String> {
        let mut a: Vec<String> = Vec::new();
        let mut flag = |k: &str, v: String| a.extend([k.to_owned(), v]);
        if let Some(c) = &self.zenoh_config {
            flag("--zenoh-config", c.display().to_string());
        }
        if !self.listen.is_empty() {
            flag("--listen", self.listen.join(","));
        }
        if !self.connect.is_empty() {
            flag("--connect", self.connect.join(","));
        }
        flag("--profile", self.profile.name().to_owned());
        if let Some(u) = &self.zenoh_user {
            flag("--zenoh-user", u.clone());
        }
        if let Some(c) = &self.zenoh_credentials {
            flag("--zenoh-credentials", c.display().to_string());
        }
        if let Some(f) = &self.endpoint_file {
            flag("--endpoint-file", f.display().to_string());
        }
        a
    }

    pub fn config(&self) -> Result<zenoh::Config, SessionError> {
        let mut c = match &self.zenoh_config {
            Some(p) => zenoh::Config::from_file(p).map_err(|e| SessionError::Config(config_error(p, &e)))?,
            None => {
                let mut c = zenoh::Config::default();
                let set = |c: &mut zenoh::Config, k: &str, v: &str| {
                    c.insert_json5(k, v).map_err(|e| SessionError::Config(format!("{k}: {}", first_line(&e))))
                };
                set(&mut c, "mode", "\"peer\"")?;
                set(&mut c, "scouting/multicast/enabled", "false")?;
                c
            }
        };
        if self.profile == ZenohProfile::Lowlatency {
            c.insert_json5("transport/unicast/lowlatency", "true").map_err(|e| SessionError::Config(e.to_string()))?;
            c.insert_json5("transport/unicast/qos/enabled", "false")
                .map_err(|e| SessionError::Config(e.to_string()))?;
        }
        if let Some(p) = &self.zenoh_config {
            resolve_dictionary(&mut c, p)?;
        }
        if let Some(user) = &self.zenoh_user {
            let password = match &self.zenoh_credentials {
                Some(f) => password_of(f, user)?,
                None => std::env::var(PASSWORD_ENV).map_err(|_| {
                    SessionError::Config(format!("--zenoh-user {user}: no --zenoh-credentials and no {PASSWORD_ENV}"))
                })?,
            };
            for (k, v) in [("transport/auth/usrpwd/user", user), ("transport/auth/usrpwd/password", &password)] {
                let v = serde_json::to_string(v).map_err(|e| SessionError::Config(e.to_string()))?;
                c.insert_json5(k, &v).map_err(|e| SessionError::Config(format!("{k}: {}", first_line(&e))))?;
            }
        }
        for (flag, eps) in [("--listen", &self.listen), ("--connect", &self.connect)] {
            eps.iter().try_for_each(|e| check_endpoint(flag, e))?;
        }
        if !self.listen.is_empty() {
            c.insert_json5("listen/endpoints", &json_list(&self.listen))
                .map_err(|e| SessionError::Config(e.to_string()))?;
        }
        if !self.connect.is_empty() {
            c.insert_json5("connect/endpoints", &json_list(&self.connect))
                .map_err(|e| SessionError::Config(e.to_string()))?;
        }
        Ok(c)
    }

    pub fn open(&self) -> Result<zenoh::Session, SessionError> {
        self.open_with(self.config()?)
    }

    /// Opens a session of `config` (this network's, perhaps changed: the router's mode)
    /// and reports where it listens ([`NetworkArgs::endpoint_file`]).
    pub fn open_with(&self, config: zenoh::Config) -> Result<zenoh::Session, SessionError> {
        let session = zenoh::open(config).wait().map_err(zerr)?;
        if let Some(file) = &self.endpoint_file {
            let eps: String = session.info().locators().wait().iter().map(|l| format!("{l}\n")).collect();
            crate::run_folder::write_atomic(file, eps.as_bytes()).map_err(|e| SessionError::Io(e.to_string()))?;
        }
        Ok(session)
    }
}

pub use crate::endpoint::TRANSPORTS;

/// An endpoint of a flag must be `PROTOCOL/ADDRESS` of a transport we have
/// ([`crate::endpoint::check`]); Zenoh's own error for a bad one is a debug dump.
pub fn check_endpoint(flag: &str, endpoint: &str) -> Result<(), SessionError> {
    crate::endpoint::check(endpoint).map_err(|why| SessionError::Config(format!("{flag}: {why}")))
}

/// A relative user/password dictionary in a config file is relative to that file.
fn resolve_dictionary(c: &mut zenoh::Config, config_file: &std::path::Path) -> Result<(), SessionError> {
    let Ok(json) = c.get_json(DICTIONARY_KEY) else { return Ok(()) };
    let Ok(Some(dict)) = serde_json::from_str::<Option<String>>(&json) else { return Ok(()) };
    let path = std::path::Path::new(&dict);
    if path.is_relative() {
        let full = config_file.parent().unwrap_or(std::path::Path::new(".")).join(path);
        let v = serde_json::to_string(&full.display().to_string()).map_err(|e| SessionError::Config(e.to_string()))?;
        c.insert_json5(DICTIONARY_KEY, &v).map_err(|e| SessionError::Config(format!("{DICTIONARY_KEY}: {e}")))?;
    }
    Ok(())
}

/// A publisher for the control loop: express (no batching), reliable and blocking
/// (lockstep needs every message), real-time priority.
pub fn loop_publisher(
    session: &zenoh::Session,
    key: String,
) -> Result<zenoh::pubsub::Publisher<'static>, SessionError> {
    publisher(session, key, Priority::RealTime, true)
}

/// A publisher for the monitor's streams (status, trace, events): reliable and
/// blocking (the summary needs every message) but batched and below the loop's
/// priority, so that it never delays a sample or a command.
pub fn stream_publisher(
    session: &zenoh::Session,
    key: String,
) -> Result<zenoh::pubsub::Publisher<'static>, SessionError> {
    publisher(session, key, Priority::Data, false)
}

fn publisher(
    session: &zenoh::Session,
    key: String,
    priority: Priority,
    express: bool,
) -> Result<zenoh::pubsub::Publisher<'static>, SessionError> {
    session
        .declare_publisher(key)
        .congestion_control(CongestionControl::Block)
        .priority(priority)
        .express(express)
        .wait()
        .map_err(zerr)
}

/// Puts one payload.
pub fn put(p: &zenoh::pubsub::Publisher<'_>, bytes: Vec<u8>) -> Result<(), SessionError> {
    p.put(bytes).wait().map_err(zerr)
}

/// Waits until `p` has a matching subscriber, polling up to `timeout`.
pub fn wait_matched(p: &zenoh::pubsub::Publisher<'_>, timeout: Duration) -> Result<(), SessionError> {
    let start = Instant::now();
    loop {
        if p.matching_status().wait().map_err(zerr)?.matching() {
            return Ok(());
        }
        if crate::lifecycle::stop_requested() {
            return Err(SessionError::Interrupted);
        }
        if start.elapsed() > timeout {
            return Err(SessionError::Timeout(timeout, format!("a subscriber of {}", p.key_expr())));
        }
        std::thread::sleep(Duration::from_millis(2));
    }
}

/// Declares a callback subscriber; the callback gets the payload bytes.
pub fn subscribe<F>(
    session: &zenoh::Session,
    key: String,
    mut f: F,
) -> Result<zenoh::pubsub::Subscriber<()>, SessionError>
where
    F: FnMut(&[u8]) + Send + Sync + 'static,
{
    session.declare_subscriber(key).callback_mut(move |sample| f(&sample.payload().to_bytes())).wait().map_err(zerr)
}

/// Which roles of a bench are present, from their liveliness tokens: a crash drops the
/// token at once (the transport's lease), so a loss is seen without polling peers. Each
/// token names one instance of a role; two instances of a role on one bench are a
/// conflict ([`Presence::duplicate`]).
pub struct Presence {
    state: std::sync::Arc<std::sync::Mutex<PresenceState>>,
    _subs: [zenoh::pubsub::Subscriber<()>; 2],
}

#[derive(Default)]
struct PresenceState {
    alive: std::collections::HashMap<crate::keys::Role, std::collections::HashSet<String>>,
    /// Every instance ever present (a role of another scenario may leave before this
    /// one looks: its digest is still known).
    seen: std::collections::HashMap<crate::keys::Role, std::collections::HashSet<String>>,
    /// Roles that were present and are gone, with the time their last token vanished.
    lost: std::collections::HashMap<crate::keys::Role, Instant>,
    /// A plant holds its `starting` token (it waits for a start request).
    starting: bool,
}

/// Lets go of a poisoned lock: presence is plain data, always consistent.
fn lock(m: &std::sync::Mutex<PresenceState>) -> std::sync::MutexGuard<'_, PresenceState> {
    m.lock().unwrap_or_else(std::sync::PoisonError::into_inner)
}

impl Presence {
    pub fn watch(session: &zenoh::Session, keys: &crate::keys::BenchKeys) -> Result<Presence, SessionError> {
        let state = std::sync::Arc::new(std::sync::Mutex::new(PresenceState::default()));
        let st = state.clone();
        let k = keys.clone();
        let roles = session
            .liveliness()
            .declare_subscriber(keys.alive_all())
            .history(true)
            .callback(move |sample| {
                let Some((role, instance)) = k.role_of(sample.key_expr().as_str()) else {
                    return;
                };
                let mut s = lock(&st);
                match sample.kind() {
                    zenoh::sample::SampleKind::Put => {
                        s.seen.entry(role).or_default().insert(instance.clone());
                        s.alive.entry(role).or_default().insert(instance);
                        s.lost.remove(&role);
                    }
                    zenoh::sample::SampleKind::Delete => {
                        let set = s.alive.entry(role).or_default();
                        if set.remove(&instance) && set.is_empty() {
                            s.lost.insert(role, Instant::now());
                        }
                    }
                }
            })
            .wait()
            .map_err(zerr)?;
        let st = state.clone();
        let starting = session
            .liveliness()
            .declare_subscriber(keys.starting())
            .history(true)
            .callback(move |sample| lock(&st).starting = sample.kind() == zenoh::sample::SampleKind::Put)
            .wait()
            .map_err(zerr)?;
        Ok(Presence { state, _subs: [roles, starting] })
    }

    pub fn is_alive(&self, role: crate::keys::Role) -> bool {
        self.count(role) > 0
    }

    /// How many instances of `role` hold a token now.
    pub fn count(&self, role: crate::keys::Role) -> usize {
        lock(&self.state).alive.get(&role).map_or(0, |s| s.len())
    }

    /// Instances of `role` other than `mine`.
    pub fn others(&self, role: crate::keys::Role, mine: &str) -> Vec<String> {
        let s = lock(&self.state);
        let mut v: Vec<String> =
            s.alive.get(&role).map(|set| set.iter().filter(|i| *i != mine).cloned().collect()).unwrap_or_default();
        v.sort();
        v
    }

    /// Refuses to go on if an instance of one of `roles` runs (or ran: one that refused
    /// this one and left) another scenario than `digest` (instances that carry no digest,
    /// as an SDK controller's, are not asked).
    pub fn refuse_other_scenario(
        &self,
        keys: &crate::keys::BenchKeys,
        role: crate::keys::Role,
        roles: &[crate::keys::Role],
        digest: &str,
    ) -> Result<(), SessionError> {
        let s = lock(&self.state);
        for r in roles {
            let Some(set) = s.seen.get(r) else { continue };
            let mut theirs: Vec<&str> =
                set.iter().filter_map(|i| crate::keys::digest_of_instance(i)).filter(|d| *d != digest).collect();
            theirs.sort_unstable();
            if let Some(d) = theirs.first() {
                return Err(SessionError::Mismatch(format!(
                    "the {} of bench {} runs another scenario (digest {d}) than this {} (digest {digest}): \
                     give every role of a bench the same scenario file (and the same URDF)",
                    r.name(),
                    keys.id,
                    role.name()
                )));
            }
        }
        Ok(())
    }

    /// The first role with more than one instance present (one lock: the plant asks
    /// at every tick).
    pub fn duplicate(&self) -> Option<crate::keys::Role> {
        let s = lock(&self.state);
        crate::keys::Role::ALL.into_iter().find(|r| s.alive.get(r).is_some_and(|set| set.len() > 1))
    }

    /// How long to wait for the trial to start now: [`START_REQUEST_TIMEOUT`] while a
    /// plant holds its `starting` token, [`START_WAIT`] otherwise.
    pub fn start_wait(&self) -> Duration {
        if lock(&self.state).starting { START_REQUEST_TIMEOUT } else { START_WAIT }
    }

    /// A role that is not present: gone, or never seen.
    pub fn gone(&self, role: crate::keys::Role) -> bool {
        self.was_lost(role) || !self.is_alive(role)
    }

    /// A role that was present and is gone (and has not come back).
    pub fn was_lost(&self, role: crate::keys::Role) -> bool {
        self.lost_for(role).is_some()
    }

    /// How long a role that was present has been gone.
    pub fn lost_for(&self, role: crate::keys::Role) -> Option<Duration> {
        lock(&self.state).lost.get(&role).map(|t| t.elapsed())
    }

    /// Waits until every role in `roles` is present (a stop request ends the wait),
    /// asking `check` at each look with the roles still missing (a peer that already told
    /// us it cannot join ends the wait at once, not at its timeout).
    pub fn wait_all(
        &self,
        roles: &[crate::keys::Role],
        timeout: Duration,
        mut check: impl FnMut(&[crate::keys::Role]) -> Result<(), SessionError>,
    ) -> Result<(), SessionError> {
        let start = Instant::now();
        loop {
            let missing: Vec<crate::keys::Role> = roles.iter().copied().filter(|r| !self.is_alive(*r)).collect();
            if missing.is_empty() {
                return Ok(());
            }
            check(&missing)?;
            if crate::lifecycle::stop_requested() {
                return Err(SessionError::Interrupted);
            }
            if start.elapsed() > timeout {
                return Err(SessionError::Timeout(timeout, format!("the {} to be present", role_names(&missing))));
            }
            std::thread::sleep(Duration::from_millis(2));
        }
    }

    /// Refuses to go on if another instance of `role` is present, as this process's
    /// subscriber sees it or as a liveliness query of the network answers now. `mine`:
    /// this process's own instance, if it declared its token already.
    pub fn refuse_duplicate(
        &self,
        session: &zenoh::Session,
        keys: &crate::keys::BenchKeys,
        role: crate::keys::Role,
        mine: Option<&str>,
    ) -> Result<(), SessionError> {
        let mine = mine.unwrap_or("\u{0}");
        let mut others = self.others(role, mine);
        let replies =
            session.liveliness().get(keys.alive(role, "**")).timeout(LIVELINESS_QUERY_TIMEOUT).wait().map_err(zerr)?;
        while let Ok(reply) = replies.recv() {
            if let Ok(sample) = reply.result()
                && let Some((r, instance)) = keys.role_of(sample.key_expr().as_str())
                && r == role
                && instance != mine
                && !others.contains(&instance)
            {
                others.push(instance);
            }
        }
        if others.is_empty() {
            return Ok(());
        }
        let names: Vec<String> =
            others.iter().map(|i| if i.is_empty() { "unnamed".into() } else { i.clone() }).collect();
        Err(SessionError::Duplicate(format!(
            "another {} is already on bench {} (instance {}); one {} per bench id",
            role.name(),
            keys.id,
            names.join(", "),
            role.name()
        )))
    }
}

/// This process's liveliness token, and the instance it names.
pub struct Alive {
    pub instance: String,
    _token: zenoh::liveliness::LivelinessToken,
}

/// Declares this process's liveliness token (a fresh instance of `role`, running the
/// scenario of `scenario_digest`).
pub fn declare_alive(
    session: &zenoh::Session,
    keys: &crate::keys::BenchKeys,
    role: crate::keys::Role,
    scenario_digest: &str,
) -> Result<Alive, SessionError> {
    let instance = crate::keys::instance_id(scenario_digest);
    let token = session.liveliness().declare_token(keys.alive(role, &instance)).wait().map_err(zerr)?;
    Ok(Alive { instance, _token: token })
}

/// Declares the plant's `starting` token (held while it waits for a start request).
pub fn declare_starting(
    session: &zenoh::Session,
    keys: &crate::keys::BenchKeys,
) -> Result<zenoh::liveliness::LivelinessToken, SessionError> {
    session.liveliness().declare_token(keys.starting()).wait().map_err(zerr)
}

/// Roles by name, for messages: "controller, monitor".
pub fn role_names(roles: &[crate::keys::Role]) -> String {
    roles.iter().map(|r| r.name()).collect::<Vec<_>>().join(", ")
}

#[cfg(test)]
mod tests {
    use super::*;

    #[derive(clap::Parser)]
    struct Cli {
        #[command(flatten)]
        net: NetworkArgs,
    }

    /// What the launcher renders for a child is what the child parses.
    #[test]
    fn network_args_render_the_command_line_they_parse_from() {
        use clap::Parser;
        let full = NetworkArgs {
            zenoh_config: Some("/run/client.json5".into()),
            listen: vec![LOOPBACK_ANY.into()],
            connect: vec!["tcp/127.0.0.1:7447".into(), "tcp/127.0.0.1:7448".into()],
            profile: ZenohProfile::Lowlatency,
            zenoh_user: Some("plant".into()),
            zenoh_credentials: Some("/run/credentials.txt".into()),
            endpoint_file: Some("/run/endpoint-plant".into()),
        };
        for net in [full, NetworkArgs::default()] {
            let args = net.to_args();
            let parsed = Cli::try_parse_from(std::iter::once("role".to_owned()).chain(args.clone())).unwrap();
            assert_eq!(parsed.net, net, "{args:?}");
        }
    }
}
