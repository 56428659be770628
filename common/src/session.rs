//! Zenoh session set-up shared by every process of the bench.
//!
//! Default profile: peer mode, no multicast scouting (start-up is deterministic), the
//! endpoints given explicitly. A user's Zenoh JSON5 file replaces the defaults; the
//! explicit endpoints are applied on top.

use std::path::PathBuf;
use std::time::{Duration, Instant};
use zenoh::Wait;
use zenoh::qos::{CongestionControl, Priority};

/// Where a process joins the Zenoh network.
#[derive(Debug, Clone, Default, clap::Args)]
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
}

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
    /// The validated scenario and the bench's keys.
    pub fn load(&self) -> Result<(crate::scenario::Scenario, crate::keys::BenchKeys), crate::scenario::ScenarioError> {
        if !crate::keys::valid_bench_id(&self.bench_id) {
            return Err(crate::scenario::ScenarioError::Invalid {
                field: "bench-id".into(),
                message: format!("must be 1-64 of [A-Za-z0-9_-], got `{}`", self.bench_id),
            });
        }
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
}

fn zerr(e: impl std::fmt::Display) -> SessionError {
    SessionError::Zenoh(e.to_string())
}

fn json_list(xs: &[String]) -> String {
    serde_json::to_string(xs).unwrap_or_else(|_| "[]".into())
}

impl NetworkArgs {
    pub fn config(&self) -> Result<zenoh::Config, SessionError> {
        let mut c = match &self.zenoh_config {
            Some(p) => {
                zenoh::Config::from_file(p).map_err(|e| SessionError::Config(format!("{}: {e}", p.display())))?
            }
            None => {
                let mut c = zenoh::Config::default();
                let set = |c: &mut zenoh::Config, k: &str, v: &str| {
                    c.insert_json5(k, v).map_err(|e| SessionError::Config(format!("{k}: {e}")))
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
                c.insert_json5(k, &v).map_err(|e| SessionError::Config(format!("{k}: {e}")))?;
            }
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
        zenoh::open(self.config()?).wait().map_err(zerr)
    }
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
/// token at once (the transport's lease), so a loss is seen without polling peers.
pub struct Presence {
    state: std::sync::Arc<std::sync::Mutex<PresenceState>>,
    _sub: zenoh::pubsub::Subscriber<()>,
}

#[derive(Default)]
struct PresenceState {
    alive: std::collections::HashSet<crate::keys::Role>,
    /// Roles that were present and are gone, with the time their token vanished.
    lost: std::collections::HashMap<crate::keys::Role, Instant>,
}

impl Presence {
    pub fn watch(session: &zenoh::Session, keys: &crate::keys::BenchKeys) -> Result<Presence, SessionError> {
        let state = std::sync::Arc::new(std::sync::Mutex::new(PresenceState::default()));
        let st = state.clone();
        let k = keys.clone();
        let sub = session
            .liveliness()
            .declare_subscriber(keys.alive_all())
            .history(true)
            .callback(move |sample| {
                let Some(role) = k.role_of(sample.key_expr().as_str()) else {
                    return;
                };
                let Ok(mut s) = st.lock() else { return };
                match sample.kind() {
                    zenoh::sample::SampleKind::Put => {
                        s.alive.insert(role);
                        s.lost.remove(&role);
                    }
                    zenoh::sample::SampleKind::Delete => {
                        s.alive.remove(&role);
                        s.lost.insert(role, Instant::now());
                    }
                }
            })
            .wait()
            .map_err(zerr)?;
        Ok(Presence { state, _sub: sub })
    }

    pub fn is_alive(&self, role: crate::keys::Role) -> bool {
        self.state.lock().map(|s| s.alive.contains(&role)).unwrap_or(false)
    }

    /// A role that was present and is gone (and has not come back).
    pub fn was_lost(&self, role: crate::keys::Role) -> bool {
        self.lost_for(role).is_some()
    }

    /// How long a role that was present has been gone.
    pub fn lost_for(&self, role: crate::keys::Role) -> Option<Duration> {
        self.state.lock().ok().and_then(|s| s.lost.get(&role).map(|t| t.elapsed()))
    }

    /// Waits until every role in `roles` is present.
    pub fn wait_all(&self, roles: &[crate::keys::Role], timeout: Duration) -> Result<(), SessionError> {
        let start = Instant::now();
        while !roles.iter().all(|r| self.is_alive(*r)) {
            if start.elapsed() > timeout {
                let missing: Vec<&str> = roles.iter().filter(|r| !self.is_alive(**r)).map(|r| r.name()).collect();
                return Err(SessionError::Timeout(timeout, format!("the {} to be present", missing.join(", "))));
            }
            std::thread::sleep(Duration::from_millis(2));
        }
        Ok(())
    }
}

/// Declares this process's liveliness token.
pub fn declare_alive(
    session: &zenoh::Session,
    keys: &crate::keys::BenchKeys,
    role: crate::keys::Role,
) -> Result<zenoh::liveliness::LivelinessToken, SessionError> {
    session.liveliness().declare_token(keys.alive(role)).wait().map_err(zerr)
}
