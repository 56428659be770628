//! The bridge's way to a ROS 2 controller: rmw_zenoh's wire ([`hil_common::ros2`]).
//!
//! Inputs: the bench's samples; the ROS 2 node's commands. State: the session ROS 2
//! nodes join (a Zenoh router at `--ros2-listen`, where rmw_zenoh looks for one), the
//! graph's liveliness tokens, the publishers' sequence numbers. Outputs:
//!
//! - each sample as `sensor_msgs/msg/JointState` on `/joint_states`: `header.stamp` =
//!   t_k (the bench's time, not the wall clock), `name` = the arm's joints, `position` =
//!   the angles the controller would see (encoder counts in rad), `velocity` only where
//!   the scenario gives the exact state, `effort` the torque in force at t_k (the
//!   plant's [`hil_common::wire::Effort`] of the sample, published right before it);
//! - `rosgraph_msgs/msg/Clock` on `/clock` before each sample (`use_sim_time` nodes);
//! - commands from `/joint_commands` (`sensor_msgs/msg/JointState`: `effort` by `name`,
//!   `header.stamp` = the stamp of the sample it answers) and from
//!   `/effort_controller/commands` (`std_msgs/msg/Float64MultiArray`, no stamp: it
//!   answers the newest sample).
//!
//! The topics are the scenario's `[ros2]` section's ([`Ros2Section`]; these by default).

use super::answer::Answer;
use hil_common::joints::Joints;
use hil_common::ros2::{
    self, CLOCK, EndpointKind, FLOAT64_MULTI_ARRAY, GraphNode, JOINT_STATE, JointState, MessageType, Ros2Section, Stamp,
};
use hil_common::wire::{Command, Effort, Sample};
use std::sync::mpsc;
use std::time::Instant;
use zenoh::Wait;

/// The node name the bench shows in the ROS 2 graph.
pub const NODE_NAME: &str = "hilbench";

/// The environment of a ROS 2 node the bridge starts (`--ros2-node-cmd`), as KEY=VALUE:
/// rmw_zenoh as the middleware, its session a peer of the bridge's router at `listen`,
/// the domain; and the endpoint itself for nodes that are not rmw_zenoh.
pub fn node_env(listen: &str, domain: u32) -> Vec<(String, String)> {
    vec![
        ("ROS_DOMAIN_ID".into(), domain.to_string()),
        ("RMW_IMPLEMENTATION".into(), "rmw_zenoh_cpp".into()),
        ("ZENOH_CONFIG_OVERRIDE".into(), format!("mode=\"peer\";connect/endpoints=[{}]", serde_json::json!(listen))),
        ("HILBENCH_ROS2_ENDPOINT".into(), listen.into()),
    ]
}

/// Where `run --ros2` passes the ROS 2 node's command to the bridge.
pub const NODE_CMD_ENV: &str = "HILBENCH_ROS2_NODE_CMD";

/// A ROS 2 node the bridge started (`sh -c`, in a process group of its own): ended with
/// the bridge, SIGTERM to its group, then SIGKILL after [`NODE_STOP_GRACE`].
pub struct NodeProcess(std::process::Child);

/// How long a ROS 2 node gets to end after SIGTERM.
const NODE_STOP_GRACE: std::time::Duration = std::time::Duration::from_secs(3);

/// The process groups of the nodes started and not ended yet: [`end_every_node`] ends
/// them when their owner cannot (a thread the process will not wait for).
static STARTED: std::sync::Mutex<Vec<i32>> = std::sync::Mutex::new(Vec::new());

/// Ends every node this process started and has not ended (SIGTERM to each group,
/// SIGKILL after [`NODE_STOP_GRACE`]).
pub fn end_every_node() {
    let groups: Vec<i32> = STARTED.lock().map(|mut g| std::mem::take(&mut *g)).unwrap_or_default();
    for group in groups {
        end_group(group, None);
    }
}

/// SIGTERM to process group `group`, then SIGKILL once [`NODE_STOP_GRACE`] has passed
/// with any of it left; `child`, its leader, is reaped meanwhile.
fn end_group(group: i32, mut child: Option<&mut std::process::Child>) {
    let group = -group;
    // SAFETY: kill(2) on a process group of our own (signal 0: is any of it left?).
    let alive = || unsafe { libc::kill(group, 0) } == 0;
    unsafe { libc::kill(group, libc::SIGTERM) };
    let until = Instant::now() + NODE_STOP_GRACE;
    while Instant::now() < until {
        if let Some(c) = child.as_mut() {
            let _ = c.try_wait();
        }
        if !alive() {
            return;
        }
        std::thread::sleep(std::time::Duration::from_millis(20));
    }
    unsafe { libc::kill(group, libc::SIGKILL) };
    if let Some(c) = child {
        let _ = c.wait();
    }
}

impl NodeProcess {
    /// Starts `cmd` with the environment of a node of `cfg`'s router in `domain`, and the
    /// trial's scenario file as `HILBENCH_SCENARIO`.
    pub fn start_for(
        cmd: &str,
        cfg: &Ros2Section,
        domain: u32,
        scenario: &std::path::Path,
    ) -> anyhow::Result<NodeProcess> {
        let mut env = node_env(&cfg.listen, domain);
        env.push(("HILBENCH_SCENARIO".into(), scenario.display().to_string()));
        NodeProcess::start(cmd, &env)
    }

    fn start(cmd: &str, env: &[(String, String)]) -> anyhow::Result<NodeProcess> {
        use std::os::unix::process::CommandExt;
        let mut c = std::process::Command::new("sh");
        c.arg("-c").arg(cmd).envs(env.iter().cloned()).env_remove(NODE_CMD_ENV);
        c.stdin(std::process::Stdio::null()).process_group(0);
        hil_common::lifecycle::end_with_parent(&mut c);
        let child = c.spawn().map_err(|e| anyhow::anyhow!("starting the ROS 2 node `{cmd}`: {e}"))?;
        if let Ok(mut g) = STARTED.lock() {
            g.push(child.id() as i32);
        }
        Ok(NodeProcess(child))
    }

    /// Its exit, if it has exited.
    fn exited(&mut self) -> Option<std::process::ExitStatus> {
        self.0.try_wait().ok().flatten()
    }
}

impl Drop for NodeProcess {
    fn drop(&mut self) {
        // the whole group, even if its shell has exited: what it started may still run
        let group = self.0.id() as i32;
        if let Ok(mut g) = STARTED.lock() {
            g.retain(|x| *x != group);
        }
        end_group(group, Some(&mut self.0));
    }
}

/// A message from the ROS 2 side, as it came (its payload empty if it was over
/// [`ros2::MAX_MESSAGE_BYTES`]: not copied).
struct Incoming {
    stamped: bool,
    key: String,
    payload: Vec<u8>,
    /// Its length on the wire.
    len: usize,
}

/// Messages held between two samples; past it a sender's messages are dropped and
/// counted (a node that publishes faster than the bench ticks cannot grow the bridge).
const INCOMING_QUEUE: usize = 256;

/// Ticks of the plant's efforts the link keeps: each comes right before its sample (a
/// sample duplicated by the sensor link has its effort again), so a few would do.
const EFFORT_RING: usize = 1024;

/// The ROS 2 side of the bridge.
pub struct Ros2Link {
    /// The session ROS 2 nodes join (held open for the publishers and subscribers).
    _session: zenoh::Session,
    states: zenoh::pubsub::Publisher<'static>,
    clock: zenoh::pubsub::Publisher<'static>,
    /// (in a mutex: a step is Sync; only the bridge's worker takes from it)
    rx: std::sync::Mutex<mpsc::Receiver<Incoming>>,
    /// Messages dropped because the queue was full.
    overflow: std::sync::Arc<std::sync::atomic::AtomicU64>,
    _subscribers: Vec<zenoh::pubsub::Subscriber<()>>,
    _tokens: Vec<zenoh::liveliness::LivelinessToken>,
    /// The plant's efforts of the recent samples, by tick (filled on the bench's session:
    /// [`Ros2Link::hear_efforts`]).
    efforts: std::sync::Arc<std::sync::Mutex<Vec<(u32, Joints<f64>)>>>,
    _efforts_sub: Option<zenoh::pubsub::Subscriber<()>>,
    names: Vec<String>,
    /// The samples' and the clock's topics (for what a failed publish says).
    topics: (String, String),
    counts_per_rev: Option<Joints<i64>>,
    /// The bench's ticks: t_k of a sample, the tick of a stamp.
    grid: hil_common::time::TickGrid,
    gids: ([u8; 16], [u8; 16]),
    sequence: i64,
    /// The newest tick published (a stamp past it answers no sample).
    newest: Option<u32>,
    commands: u32,
}

fn bad(e: impl std::fmt::Display) -> anyhow::Error {
    hil_common::exit::BadInput(e.to_string()).into()
}

/// The Zenoh router session ROS 2 nodes join at `listen` (no scouting; messages up to
/// 1 MiB).
fn router_session(listen: &str) -> anyhow::Result<zenoh::Session> {
    let mut c = zenoh::Config::default();
    for (k, v) in [
        ("mode", "\"router\"".to_owned()),
        ("scouting/multicast/enabled", "false".to_owned()),
        ("listen/endpoints", serde_json::to_string(&[listen])?),
        // nothing the bench exchanges with ROS 2 is near 1 MiB (Zenoh's default: 1 GiB)
        ("transport/link/rx/max_message_size", "1048576".to_owned()),
    ] {
        c.insert_json5(k, &v).map_err(|e| anyhow::anyhow!("the ROS 2 session's {k}: {e}"))?;
    }
    zenoh::open(c)
        .wait()
        .map_err(|e| bad(format!("--ros2-listen {listen}: {e} (is another router, or ROS 2's rmw_zenohd, there?)")))
}

/// The subscriptions of the two command topics (stamped JointState, unstamped
/// Float64MultiArray), each message onto `tx`; past its bound, counted in `overflow`.
fn subscribe_commands(
    session: &zenoh::Session,
    cfg: &Ros2Section,
    domain: u32,
    tx: &mpsc::SyncSender<Incoming>,
    overflow: &std::sync::Arc<std::sync::atomic::AtomicU64>,
) -> anyhow::Result<Vec<zenoh::pubsub::Subscriber<()>>> {
    let mut subscribers = Vec::new();
    for (stamped, topic, ty) in
        [(true, &cfg.joint_commands_topic, &JOINT_STATE), (false, &cfg.effort_commands_topic, &FLOAT64_MULTI_ARRAY)]
    {
        let (tx, overflow) = (tx.clone(), overflow.clone());
        let sub = session
            .declare_subscriber(ros2::topic_key_any_hash(domain, topic, ty))
            .callback(move |sample| {
                let len = sample.payload().len();
                let payload =
                    if len <= ros2::MAX_MESSAGE_BYTES { sample.payload().to_bytes().into_owned() } else { Vec::new() };
                let m = Incoming { stamped, key: sample.key_expr().to_string(), payload, len };
                if tx.try_send(m).is_err() {
                    overflow.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
                }
            })
            .wait()
            .map_err(|e| anyhow::anyhow!("{topic}: {e}"))?;
        subscribers.push(sub);
    }
    Ok(subscribers)
}

impl Ros2Link {
    /// Opens the session ROS 2 nodes join at `cfg.listen`, declares the bench's node,
    /// publishers and subscriptions in `domain`, and waits up to `wait` for a ROS 2
    /// controller: a subscription of the samples' topic and a publisher of a command
    /// topic in the graph's liveliness tokens.
    pub fn open(
        cfg: &Ros2Section,
        domain: u32,
        s: &hil_common::scenario::Scenario,
        wait: std::time::Duration,
        started: Option<&mut NodeProcess>,
    ) -> anyhow::Result<Ros2Link> {
        let listen = cfg.listen.as_str();
        hil_common::session::check_endpoint("ros2.listen", listen).map_err(bad)?;
        let session = router_session(listen)?;
        let node = GraphNode {
            domain,
            zid: session.zid().to_string(),
            node_id: 0,
            namespace: "/".into(),
            name: NODE_NAME.into(),
        };
        let endpoints: [(EndpointKind, &str, &MessageType); 4] = [
            (EndpointKind::Publisher, &cfg.joint_states_topic, &JOINT_STATE),
            (EndpointKind::Publisher, &cfg.clock_topic, &CLOCK),
            (EndpointKind::Subscription, &cfg.joint_commands_topic, &JOINT_STATE),
            (EndpointKind::Subscription, &cfg.effort_commands_topic, &FLOAT64_MULTI_ARRAY),
        ];
        let keys: Vec<String> = std::iter::once(node.node_token())
            .chain(endpoints.iter().enumerate().map(|(i, (k, t, ty))| node.endpoint_token(i as u32 + 1, *k, t, ty)))
            .collect();
        let gids = (ros2::gid_of(&keys[1]), ros2::gid_of(&keys[2]));
        let mut tokens = Vec::new();
        for k in &keys {
            tokens.push(session.liveliness().declare_token(k.clone()).wait().map_err(|e| anyhow::anyhow!("{k}: {e}"))?);
        }
        let publisher = |topic: &str, ty: &MessageType| {
            session
                .declare_publisher(ros2::topic_key(domain, topic, ty))
                // as rmw_zenoh's keep-last publishers: a subscriber that stops reading
                // cannot stall the bench's loop
                .congestion_control(zenoh::qos::CongestionControl::Drop)
                .express(true)
                .wait()
                .map_err(|e| anyhow::anyhow!("{topic}: {e}"))
        };
        let (states, clock) = (publisher(&cfg.joint_states_topic, &JOINT_STATE)?, publisher(&cfg.clock_topic, &CLOCK)?);
        let (tx, rx) = mpsc::sync_channel(INCOMING_QUEUE);
        let overflow = std::sync::Arc::new(std::sync::atomic::AtomicU64::new(0));
        let subscribers = subscribe_commands(&session, cfg, domain, &tx, &overflow)?;
        wait_for_controller(&session, &states, cfg, domain, wait, started)?;
        Ok(Ros2Link {
            _session: session,
            states,
            clock,
            rx: std::sync::Mutex::new(rx),
            overflow,
            _subscribers: subscribers,
            _tokens: tokens,
            efforts: std::sync::Arc::new(std::sync::Mutex::new(vec![(u32::MAX, Joints::default()); EFFORT_RING])),
            _efforts_sub: None,
            names: s.arm.joint_names(),
            topics: (cfg.joint_states_topic.clone(), cfg.clock_topic.clone()),
            counts_per_rev: s.sensor.quantized(),
            grid: s.timing.grid(),
            gids,
            sequence: 0,
            newest: None,
            commands: 0,
        })
    }

    /// Hears the plant's efforts on the bench's session (before the controller's token is
    /// declared: the plant publishes each right before its sample).
    pub fn hear_efforts(&mut self, session: &zenoh::Session, keys: &hil_common::keys::BenchKeys) -> anyhow::Result<()> {
        let (efforts, n) = (self.efforts.clone(), self.names.len());
        let sub = hil_common::session::subscribe(session, keys.effort(), move |bytes| {
            // a frame that does not decode, or of another joint count, leaves its sample
            // without effort; the first effort of a tick is kept (a copy changes nothing)
            if let Ok(e) = hil_common::wire::decode::<Effort>(bytes)
                && e.tau_nm.len() == n
            {
                let mut ring = efforts.lock().unwrap_or_else(std::sync::PoisonError::into_inner);
                let slot = &mut ring[e.tick as usize % EFFORT_RING];
                if slot.0 != e.tick {
                    *slot = (e.tick, e.tau_nm);
                }
            }
        })?;
        self._efforts_sub = Some(sub);
        Ok(())
    }

    /// The plant's effort of the sample of `tick` (empty if none came).
    fn effort_of(&self, tick: u32) -> Vec<f64> {
        let ring = self.efforts.lock().unwrap_or_else(std::sync::PoisonError::into_inner);
        match ring[tick as usize % EFFORT_RING] {
            (t, tau) if t == tick => tau.to_vec(),
            _ => Vec::new(),
        }
    }

    /// The messages that came in before this sample (answers to older ones, or sent on a
    /// timer of the node's own): none may answer the sample about to be published.
    pub fn drain(&mut self) -> u64 {
        let rx = self.rx.lock().unwrap_or_else(std::sync::PoisonError::into_inner);
        rx.try_iter().count() as u64
    }

    /// Messages dropped at a full queue since the last call.
    pub fn overflowed(&self) -> u64 {
        self.overflow.swap(0, std::sync::atomic::Ordering::Relaxed)
    }

    /// Publishes t_k on the clock topic, then the sample on the samples' topic.
    pub fn send(&mut self, sample: &Sample) -> anyhow::Result<()> {
        let n = self.names.len();
        let position =
            hil_controller::step::position_rad(self.counts_per_rev, n, sample).map_err(|e| anyhow::anyhow!("{e}"))?;
        let t_ns = self.grid.t_ns(sample.tick);
        let stamp = Stamp::from_ns(t_ns).ok_or_else(|| anyhow::anyhow!("t = {t_ns} ns: past a ROS 2 stamp"))?;
        let msg = JointState {
            stamp,
            frame_id: String::new(),
            name: self.names.clone(),
            position: position.to_vec(),
            velocity: sample.exact.map(|e| e.dq_rad_s.to_vec()).unwrap_or_default(),
            effort: self.effort_of(sample.tick),
        };
        self.sequence += 1;
        let wall_ns = std::time::SystemTime::now()
            .duration_since(std::time::UNIX_EPOCH)
            .map_or(0, |d| i64::try_from(d.as_nanos()).unwrap_or(i64::MAX));
        let put = |p: &zenoh::pubsub::Publisher<'static>, payload: Vec<u8>, gid: &[u8; 16]| {
            p.put(payload).attachment(ros2::attachment(self.sequence, wall_ns, gid)).wait()
        };
        put(&self.clock, ros2::clock_to_cdr(&stamp), &self.gids.1)
            .map_err(|e| anyhow::anyhow!("{}: {e}", self.topics.1))?;
        put(&self.states, msg.to_cdr(), &self.gids.0).map_err(|e| anyhow::anyhow!("{}: {e}", self.topics.0))?;
        self.newest = Some(sample.tick);
        Ok(())
    }

    /// The next answer from the ROS 2 side before `deadline`, for the sample of `tick`.
    pub fn recv(&mut self, tick: u32, deadline: Instant) -> Option<Answer> {
        let left = deadline.checked_duration_since(Instant::now())?;
        let m = self.rx.lock().unwrap_or_else(std::sync::PoisonError::into_inner).recv_timeout(left).ok()?;
        Some(self.answer(tick, &m))
    }

    fn answer(&mut self, tick: u32, m: &Incoming) -> Answer {
        let (ty, what) =
            if m.stamped { (&JOINT_STATE, "JointState") } else { (&FLOAT64_MULTI_ARRAY, "Float64MultiArray") };
        if m.len > ros2::MAX_MESSAGE_BYTES {
            return Answer::Rejected("cdr", format!("{what} of {} bytes: over {}", m.len, ros2::MAX_MESSAGE_BYTES));
        }
        let hash = m.key.rsplit('/').next().unwrap_or_default();
        if hash != ty.hash {
            return Answer::Rejected("type hash", format!("{what} of type hash {hash} (ROS 2 Jazzy's is {})", ty.hash));
        }
        let (answers, tau) = if m.stamped {
            let msg = match JointState::from_cdr(&m.payload) {
                Ok(msg) => msg,
                Err(e) => return Answer::Rejected("cdr", format!("{what}: {e}")),
            };
            let Some(t_ns) = msg.stamp.ns() else {
                return Answer::Rejected(
                    "stamp",
                    format!("{what} stamped {}.{:09} s: not a time", msg.stamp.sec, msg.stamp.nanosec),
                );
            };
            let k = t_ns / self.grid.period_ns;
            let sent = self.newest.map_or(false, |newest| u64::from(newest) >= k);
            if t_ns % self.grid.period_ns != 0 || !sent {
                return Answer::Rejected("stamp", format!("{what} stamped {t_ns} ns: the stamp of no sample sent"));
            }
            match ros2::efforts_by_name(&msg, &self.names) {
                Ok(tau) => (k as u32, tau),
                Err(e) => return Answer::Rejected("joints", format!("{what}: {e}")),
            }
        } else {
            match ros2::float64_multi_array_from_cdr(&m.payload) {
                // the newest sample's answer
                Ok(data) => match Joints::from_slice(&data) {
                    Ok(tau) => (tick, tau),
                    Err(e) => return Answer::Rejected("joints", format!("{what}: {e}")),
                },
                Err(e) => return Answer::Rejected("cdr", format!("{what}: {e}")),
            }
        };
        if answers != tick {
            return Answer::Late;
        }
        self.commands = self.commands.wrapping_add(1);
        // a sound message goes on even with non-finite or too few efforts: the plant never
        // applies it, and ends the trial naming the controller's fault
        Answer::Command(Command { seq: self.commands, tick, tau_nm: tau })
    }
}

/// ROS 2 nodes by their session's zid and their node id.
type NodeIds = Vec<(String, String)>;

/// The nodes of the ROS 2 graph in `domain`, other than the session `ours`, that
/// subscribe to the samples' topic and that publish a command topic (the topics mangled
/// as the graph's keys write them), of the bench's types and hashes.
fn graph_endpoints(
    session: &zenoh::Session,
    domain: u32,
    ours: &str,
    (states, commands, efforts): (&str, &str, &str),
) -> anyhow::Result<(NodeIds, NodeIds)> {
    let (mut subscribers, mut publishers) = (Vec::new(), Vec::new());
    let replies = session
        .liveliness()
        .get(format!("@ros2_lv/{domain}/**"))
        .timeout(std::time::Duration::from_millis(500))
        .wait()
        .map_err(|e| anyhow::anyhow!("the ROS 2 graph: {e}"))?;
    while let Ok(reply) = replies.recv() {
        let Ok(sample) = reply.result() else { continue };
        let parts: Vec<&str> = sample.key_expr().as_str().split('/').collect();
        // @ros2_lv/domain/zid/node/entity/kind/enclave/namespace/node name/topic/...
        let (Some(zid), Some(nid), Some(kind), Some(topic), Some(ty), Some(hash)) =
            (parts.get(2), parts.get(3), parts.get(5), parts.get(9), parts.get(10), parts.get(11))
        else {
            continue;
        };
        if *zid == ours {
            continue;
        }
        let is = |t: &MessageType| *ty == t.dds && *hash == t.hash;
        let node = (zid.to_string(), nid.to_string());
        if *kind == "MS" && *topic == states && is(&JOINT_STATE) {
            subscribers.push(node);
        } else if *kind == "MP"
            && ((*topic == commands && is(&JOINT_STATE)) || (*topic == efforts && is(&FLOAT64_MULTI_ARRAY)))
        {
            publishers.push(node);
        }
    }
    Ok((subscribers, publishers))
}

/// Waits until the ROS 2 graph of `domain` (other sessions than ours) has a subscription
/// of the samples' topic and a publisher of a command topic (their liveliness tokens;
/// `/joint_states`, `/joint_commands`, `/effort_controller/commands` by default), or,
/// from a node that declares no tokens, until Zenoh matches a subscriber to the samples'
/// publisher; a stop (a signal) ends the wait with [`SessionError::Interrupted`], whose
/// exit code is 128 + the signal, once the node the bridge started is ended.
///
/// [`SessionError::Interrupted`]: hil_common::session::SessionError::Interrupted
fn wait_for_controller(
    session: &zenoh::Session,
    samples: &zenoh::pubsub::Publisher<'static>,
    cfg: &Ros2Section,
    domain: u32,
    wait: std::time::Duration,
    mut node: Option<&mut NodeProcess>,
) -> anyhow::Result<()> {
    let ours = session.zid().to_string();
    let start = Instant::now();
    let listen = cfg.listen.as_str();
    let mangled = |t: &str| t.replace('/', "%");
    let (states, commands, efforts) =
        (mangled(&cfg.joint_states_topic), mangled(&cfg.joint_commands_topic), mangled(&cfg.effort_commands_topic));
    let mut told = false;
    loop {
        let (subscribers, publishers) = graph_endpoints(session, domain, &ours, (&states, &commands, &efforts))?;
        let subscribed = !subscribers.is_empty();
        let publishing = !publishers.is_empty();
        if subscribers.iter().any(|n| publishers.contains(n)) {
            return Ok(());
        }
        // a subscriber of the samples without the graph's tokens: a node of the bare wire
        let matched = samples.matching_status().wait().is_ok_and(|m| m.matching());
        if matched && !subscribed {
            hil_common::report!(
                "hilbench bridge: a subscriber of {} without ROS 2 graph tokens: taken as the controller",
                cfg.joint_states_topic
            );
            return Ok(());
        }
        // a stop (signal) ends the wait as an error, so that the node is ended with it
        if hil_common::lifecycle::stop_requested() {
            return Err(hil_common::session::SessionError::Interrupted.into());
        }
        if let Some(st) = node.as_mut().and_then(|n| n.exited()) {
            anyhow::bail!("the ROS 2 node exited ({st}) before it joined at {listen}");
        }
        if start.elapsed() >= wait {
            anyhow::bail!(
                "no ROS 2 controller joined at {listen} within {:.0} s (domain {domain}: {}): a node must subscribe to {} and publish {} or {}",
                wait.as_secs_f64(),
                match (subscribed, publishing) {
                    (false, false) => "no subscription of the samples, no publisher of commands",
                    (true, false) => "a subscription of the samples, no publisher of commands",
                    _ => "a publisher of commands, no subscription of the samples",
                },
                cfg.joint_states_topic,
                cfg.joint_commands_topic,
                cfg.effort_commands_topic
            );
        }
        if !told {
            hil_common::report!("hilbench bridge: waiting for a ROS 2 controller at {listen} (domain {domain})");
            told = true;
        }
        std::thread::sleep(std::time::Duration::from_millis(100));
    }
}
