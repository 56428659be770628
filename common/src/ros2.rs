//! ROS 2's wire as rmw_zenoh speaks it (ros2/rmw_zenoh, docs/design.md; ROS 2 Jazzy):
//! the key expressions of topics and of the graph's liveliness tokens, the attachment
//! of each published sample, and the CDR (OMG XCDR1, little endian) of the messages the
//! bench exchanges: `sensor_msgs/msg/JointState`, `std_msgs/msg/Float64MultiArray` and
//! `rosgraph_msgs/msg/Clock`.
//!
//! - data: `<domain>/<topic without its outer slashes>/<DDS type name>/<type hash>`, e.g.
//!   `0/joint_states/sensor_msgs::msg::dds_::JointState_/RIHS01_a13e...`;
//! - liveliness: `@ros2_lv/<domain>/<zid>/<node id>/<entity id>/<kind>/<enclave>/
//!   <namespace>/<node>[/<topic>/<type>/<hash>/<qos>]`, kinds NN (node), MP (publisher),
//!   MS (subscription), every `/` inside a name written `%`;
//! - attachment: the sequence number (i64), the source timestamp (i64, ns since the UNIX
//!   epoch) and the publisher's 16-byte GID after its length byte 16, little endian (33
//!   bytes, zenoh-ext's serialisation of (i64, i64, [u8; 16]); rmw_zenoh since Jazzy 0.2.4);
//! - payload: the 4-byte encapsulation header 00 01 00 00 (CDR, little endian), then the
//!   message, each primitive aligned to its size from the header's end.
//!
//! The type hashes are ROS 2 Jazzy's (RIHS01, REP 2011), checked against rosbags' in the
//! tests (bench/tests/ros2.rs).

use crate::joints::{Joints, MAX_JOINTS};

/// `sensor_msgs/msg/JointState`'s DDS name and RIHS01 hash (Jazzy).
pub const JOINT_STATE: MessageType = MessageType {
    dds: "sensor_msgs::msg::dds_::JointState_",
    hash: "RIHS01_a13ee3a330e346c9d87b5aa18d24e11690752bd33a0350f11c5882bc9179260e",
};
/// `std_msgs/msg/Float64MultiArray` (Jazzy).
pub const FLOAT64_MULTI_ARRAY: MessageType = MessageType {
    dds: "std_msgs::msg::dds_::Float64MultiArray_",
    hash: "RIHS01_1025ddc6b9552d191f89ef1a8d2f60f3d373e28b283d8891ddcc974e8c55397f",
};
/// `rosgraph_msgs/msg/Clock` (Jazzy).
pub const CLOCK: MessageType = MessageType {
    dds: "rosgraph_msgs::msg::dds_::Clock_",
    hash: "RIHS01_692f7a66e93a3c83e71765d033b60349ba68023a8c689a79e48078bcb5c58564",
};

/// The bench's topics: samples out, the two command conventions in, the clock out.
pub const JOINT_STATES_TOPIC: &str = "/joint_states";
/// ros2_control's topic-based hardware interface's command topic.
pub const JOINT_COMMANDS_TOPIC: &str = "/joint_commands";
/// ros2_controllers' JointGroupEffortController's command topic.
pub const EFFORT_COMMANDS_TOPIC: &str = "/effort_controller/commands";
pub const CLOCK_TOPIC: &str = "/clock";

/// Where ROS 2 nodes connect by default: rmw_zenoh's router address.
pub const DEFAULT_LISTEN: &str = "tcp/127.0.0.1:7447";

/// The ROS 2 distribution whose type hashes the bench speaks.
pub const DISTRO: &str = "jazzy";

/// `[ros2]` of a scenario: the trial's controller is a ROS 2 node over rmw_zenoh's wire
/// (docs/ros2.md). Every field has a default; `run --ros2` writes the section into the
/// run's scenario, `--ros2-listen` and `--ros2-domain` over it.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct Ros2Section {
    /// The ROS 2 domain (absent: `ROS_DOMAIN_ID`, else 0).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub domain: Option<u32>,
    /// Where ROS 2 nodes connect: a Zenoh router the bench runs.
    pub listen: String,
    /// The distribution whose type hashes the bench speaks (only `jazzy`).
    pub distro: String,
    /// The samples out, as `sensor_msgs/msg/JointState`.
    pub joint_states_topic: String,
    /// Commands in as `sensor_msgs/msg/JointState` efforts, stamped with the sample's stamp.
    pub joint_commands_topic: String,
    /// Commands in as `std_msgs/msg/Float64MultiArray` (no stamp: the newest sample).
    pub effort_commands_topic: String,
    /// t_k out as `rosgraph_msgs/msg/Clock`.
    pub clock_topic: String,
}

impl Default for Ros2Section {
    fn default() -> Self {
        Ros2Section {
            domain: None,
            listen: DEFAULT_LISTEN.into(),
            distro: DISTRO.into(),
            joint_states_topic: JOINT_STATES_TOPIC.into(),
            joint_commands_topic: JOINT_COMMANDS_TOPIC.into(),
            effort_commands_topic: EFFORT_COMMANDS_TOPIC.into(),
            clock_topic: CLOCK_TOPIC.into(),
        }
    }
}

impl Ros2Section {
    /// The four topics with their fields' names.
    pub fn topics(&self) -> [(&'static str, &str); 4] {
        [
            ("ros2.joint_states_topic", &self.joint_states_topic),
            ("ros2.joint_commands_topic", &self.joint_commands_topic),
            ("ros2.effort_commands_topic", &self.effort_commands_topic),
            ("ros2.clock_topic", &self.clock_topic),
        ]
    }

    /// Checks the section: (field, what is wrong) of the first bad value.
    pub fn check(&self) -> Result<(), (String, String)> {
        crate::endpoint::check(&self.listen).map_err(|why| ("ros2.listen".to_owned(), why))?;
        if self.distro != DISTRO {
            return Err((
                "ros2.distro".into(),
                format!("{:?}: the bench speaks ROS 2 {DISTRO}'s type hashes only", self.distro),
            ));
        }
        let topics = self.topics();
        for (i, (field, topic)) in topics.iter().enumerate() {
            check_topic(topic).map_err(|why| (field.to_string(), format!("{topic:?}: {why}")))?;
            if RECORDING_TOPICS.iter().any(|r| topic == r || topic.starts_with(&format!("{r}/"))) {
                return Err((
                    field.to_string(),
                    format!("{topic:?}: under {RECORDING_TOPICS:?}, the recording's own channels (run.mcap)"),
                ));
            }
            if let Some((other, _)) = topics[..i].iter().find(|(_, t)| t == topic) {
                return Err((field.to_string(), format!("{topic:?} is {other} already: each topic once")));
            }
        }
        Ok(())
    }
}

/// The recording's own channels (run.mcap: `/scenario`, `/plant/...`, `/controller/...`,
/// `/monitor/...`): no ROS 2 topic of the bench may be one or lie under one.
pub const RECORDING_TOPICS: [&str; 4] = ["/scenario", "/plant", "/controller", "/monitor"];

/// The longest fully qualified topic name rmw accepts (`RMW_TOPIC_MAX_NAME_LENGTH`,
/// 255 less 8 kept for the middleware's prefixes).
pub const TOPIC_MAX_LEN: usize = 255 - 8;

/// A fully qualified ROS 2 topic name (rmw's `rmw_validate_full_topic_name` and the
/// design article "Topic and Service name mapping"): `/` then tokens of letters, digits
/// and `_`, none starting with a digit, one `/` between them, none at the end, at most
/// [`TOPIC_MAX_LEN`] characters, no repeated `_`; no `~` or `{}` substitution (the
/// bench's node has no namespace to expand them in).
pub fn check_topic(topic: &str) -> Result<(), &'static str> {
    let Some(rest) = topic.strip_prefix('/') else {
        return Err("a topic starts with / (fully qualified)");
    };
    if rest.is_empty() {
        return Err("no name after /");
    }
    if topic.len() > TOPIC_MAX_LEN {
        return Err("longer than 247 characters (rmw's RMW_TOPIC_MAX_NAME_LENGTH, 255 - 8)");
    }
    for token in rest.split('/') {
        if token.is_empty() {
            return Err("an empty token (// or a / at the end)");
        }
        if !token.chars().all(|c| c.is_ascii_alphanumeric() || c == '_') {
            return Err("characters other than letters, digits, _ and /");
        }
        if token.starts_with(|c: char| c.is_ascii_digit()) {
            return Err("a token starts with a digit");
        }
        if token.contains("__") {
            return Err("repeated underscores");
        }
    }
    Ok(())
}

/// QoS of the bench's endpoints in rmw_zenoh's token form: reliable, volatile, keep last
/// 10 (the fields equal to rmw_zenoh's defaults left empty).
pub const QOS_KEEP_LAST_10: &str = "::,10:,:,:,,";

/// The largest message the bench decodes (bytes): a JointState of 8 joints with long
/// names is under 1 KiB.
pub const MAX_MESSAGE_BYTES: usize = 64 * 1024;

/// A message type on rmw_zenoh's wire.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct MessageType {
    pub dds: &'static str,
    pub hash: &'static str,
}

/// A topic's data key: `<domain>/<topic>/<type>/<hash>`.
pub fn topic_key(domain: u32, topic: &str, ty: &MessageType) -> String {
    format!("{domain}/{}/{}/{}", topic.trim_matches('/'), ty.dds, ty.hash)
}

/// A topic's data key with any type hash (`*`): what a subscriber declares, so that a
/// publisher of another hash (another distribution's type) is heard and counted.
pub fn topic_key_any_hash(domain: u32, topic: &str, ty: &MessageType) -> String {
    format!("{domain}/{}/{}/*", topic.trim_matches('/'), ty.dds)
}

/// A name in a liveliness key: `/` written `%`, an empty name `%` (a key has no empty
/// chunk).
fn mangle(name: &str) -> String {
    if name.is_empty() { "%".into() } else { name.replace('/', "%") }
}

/// An entity of the ROS 2 graph, as its liveliness token names it.
#[derive(Debug, Clone)]
pub struct GraphNode {
    pub domain: u32,
    /// The Zenoh session's id (hex).
    pub zid: String,
    pub node_id: u32,
    pub namespace: String,
    pub name: String,
}

/// Publisher or subscription.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum EndpointKind {
    Publisher,
    Subscription,
}

impl GraphNode {
    fn prefix(&self, entity_id: u32, kind: &str) -> String {
        format!(
            "@ros2_lv/{}/{}/{}/{entity_id}/{kind}/%/{}/{}",
            self.domain,
            self.zid,
            self.node_id,
            mangle(&self.namespace),
            mangle(&self.name)
        )
    }

    /// The node's token.
    pub fn node_token(&self) -> String {
        self.prefix(self.node_id, "NN")
    }

    /// A publisher's or subscription's token.
    pub fn endpoint_token(&self, entity_id: u32, kind: EndpointKind, topic: &str, ty: &MessageType) -> String {
        let k = match kind {
            EndpointKind::Publisher => "MP",
            EndpointKind::Subscription => "MS",
        };
        format!("{}/{}/{}/{}/{QOS_KEEP_LAST_10}", self.prefix(entity_id, k), mangle(topic), ty.dds, ty.hash)
    }
}

/// A publisher's GID: 16 bytes naming it (rmw_zenoh hashes its token with XXH3-128; here
/// two FNV-1a 64 of the token, which is as unique for the graph's purposes).
pub fn gid_of(token: &str) -> [u8; 16] {
    let fnv = |seed: u64| token.bytes().fold(seed, |h, b| (h ^ u64::from(b)).wrapping_mul(0x0000_0100_0000_01b3));
    let mut g = [0u8; 16];
    g[..8].copy_from_slice(&fnv(0xcbf2_9ce4_8422_2325).to_le_bytes());
    g[8..].copy_from_slice(&fnv(0x8422_2325_cbf2_9ce4).to_le_bytes());
    g
}

/// The attachment of a published sample.
pub fn attachment(sequence: i64, timestamp_ns: i64, gid: &[u8; 16]) -> Vec<u8> {
    let mut a = Vec::with_capacity(33);
    a.extend_from_slice(&sequence.to_le_bytes());
    a.extend_from_slice(&timestamp_ns.to_le_bytes());
    a.push(16);
    a.extend_from_slice(gid);
    a
}

/// builtin_interfaces/msg/Time: seconds and nanoseconds.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct Stamp {
    pub sec: i32,
    pub nanosec: u32,
}

impl Stamp {
    /// t (ns) as a stamp; None past 2^31 s.
    pub fn from_ns(t_ns: u64) -> Option<Stamp> {
        let sec = i32::try_from(t_ns / 1_000_000_000).ok()?;
        Some(Stamp { sec, nanosec: (t_ns % 1_000_000_000) as u32 })
    }

    /// The stamp in ns; None before 0 or past range.
    pub fn ns(&self) -> Option<u64> {
        let sec = u64::try_from(self.sec).ok()?;
        (self.nanosec < 1_000_000_000).then(|| sec * 1_000_000_000 + u64::from(self.nanosec))
    }
}

/// sensor_msgs/msg/JointState.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct JointState {
    pub stamp: Stamp,
    pub frame_id: String,
    pub name: Vec<String>,
    pub position: Vec<f64>,
    pub velocity: Vec<f64>,
    pub effort: Vec<f64>,
}

/// What a message could not be decoded for.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum CdrError {
    #[error("{0} bytes: shorter than the CDR header")]
    Short(usize),
    #[error("{0} bytes: larger than the {MAX_MESSAGE_BYTES} accepted")]
    Large(usize),
    #[error("encapsulation {0:02x?}: not CDR little endian (00 01)")]
    Encapsulation([u8; 2]),
    #[error("{what} at byte {at}: past the message's end")]
    Truncated { what: &'static str, at: usize },
    #[error("{what}: {len} elements, more than the message holds")]
    Length { what: &'static str, len: u32 },
    #[error("a string is not NUL-terminated UTF-8")]
    Text,
    #[error("{0} trailing bytes after the message")]
    Trailing(usize),
}

/// A CDR writer: the header, then aligned primitives.
struct Writer(Vec<u8>);

impl Writer {
    fn new() -> Writer {
        Writer(vec![0, 1, 0, 0])
    }
    fn align(&mut self, n: usize) {
        while !(self.0.len() - 4).is_multiple_of(n) {
            self.0.push(0);
        }
    }
    fn u32(&mut self, x: u32) {
        self.align(4);
        self.0.extend_from_slice(&x.to_le_bytes());
    }
    fn i32(&mut self, x: i32) {
        self.align(4);
        self.0.extend_from_slice(&x.to_le_bytes());
    }
    fn f64s(&mut self, xs: &[f64]) {
        self.u32(xs.len() as u32);
        if !xs.is_empty() {
            self.align(8);
        }
        for x in xs {
            self.0.extend_from_slice(&x.to_le_bytes());
        }
    }
    fn string(&mut self, s: &str) {
        self.u32(s.len() as u32 + 1);
        self.0.extend_from_slice(s.as_bytes());
        self.0.push(0);
    }
    fn stamp(&mut self, t: &Stamp) {
        self.i32(t.sec);
        self.u32(t.nanosec);
    }
}

/// A CDR reader over a message's bytes, every read bounds-checked.
struct Reader<'a> {
    b: &'a [u8],
    at: usize,
}

impl<'a> Reader<'a> {
    fn new(b: &'a [u8]) -> Result<Reader<'a>, CdrError> {
        if b.len() < 4 {
            return Err(CdrError::Short(b.len()));
        }
        if b.len() > MAX_MESSAGE_BYTES {
            return Err(CdrError::Large(b.len()));
        }
        if b[0..2] != [0, 1] {
            return Err(CdrError::Encapsulation([b[0], b[1]]));
        }
        Ok(Reader { b, at: 4 })
    }
    fn align(&mut self, n: usize) {
        let off = self.at - 4;
        self.at += (n - off % n) % n;
    }
    fn take(&mut self, n: usize, what: &'static str) -> Result<&'a [u8], CdrError> {
        let end = self.at.checked_add(n).filter(|e| *e <= self.b.len());
        let Some(end) = end else { return Err(CdrError::Truncated { what, at: self.at }) };
        let s = &self.b[self.at..end];
        self.at = end;
        Ok(s)
    }
    fn u32(&mut self, what: &'static str) -> Result<u32, CdrError> {
        self.align(4);
        let s = self.take(4, what)?;
        Ok(u32::from_le_bytes([s[0], s[1], s[2], s[3]]))
    }
    fn i32(&mut self, what: &'static str) -> Result<i32, CdrError> {
        self.u32(what).map(|x| x as i32)
    }
    /// A sequence's length, refused if its elements of at least `min_bytes` each could
    /// not fit in what is left (a length that lies).
    fn len(&mut self, what: &'static str, min_bytes: usize) -> Result<usize, CdrError> {
        let n = self.u32(what)?;
        let left = self.b.len().saturating_sub(self.at);
        if (n as usize).saturating_mul(min_bytes) > left {
            return Err(CdrError::Length { what, len: n });
        }
        Ok(n as usize)
    }
    fn f64s(&mut self, what: &'static str) -> Result<Vec<f64>, CdrError> {
        let n = self.len(what, 8)?;
        if n > 0 {
            self.align(8);
        }
        let s = self.take(8 * n, what)?;
        Ok(s.chunks_exact(8).map(|c| f64::from_le_bytes(c.try_into().unwrap_or([0; 8]))).collect())
    }
    fn string(&mut self, what: &'static str) -> Result<String, CdrError> {
        let n = self.len(what, 1)?;
        let s = self.take(n, what)?;
        match s.split_last() {
            Some((0, text)) => std::str::from_utf8(text).map(str::to_owned).map_err(|_| CdrError::Text),
            // ROS 2's CDR writes a NUL even for an empty string; an empty length is taken too
            None => Ok(String::new()),
            _ => Err(CdrError::Text),
        }
    }
    fn stamp(&mut self) -> Result<Stamp, CdrError> {
        Ok(Stamp { sec: self.i32("stamp.sec")?, nanosec: self.u32("stamp.nanosec")? })
    }
    /// The end: at most the padding of an alignment may follow.
    fn end(&self) -> Result<(), CdrError> {
        let left = self.b.len() - self.at;
        if left > 7 { Err(CdrError::Trailing(left)) } else { Ok(()) }
    }
}

impl JointState {
    pub fn to_cdr(&self) -> Vec<u8> {
        let mut w = Writer::new();
        w.stamp(&self.stamp);
        w.string(&self.frame_id);
        w.u32(self.name.len() as u32);
        for n in &self.name {
            w.string(n);
        }
        w.f64s(&self.position);
        w.f64s(&self.velocity);
        w.f64s(&self.effort);
        w.0
    }

    pub fn from_cdr(b: &[u8]) -> Result<JointState, CdrError> {
        let mut r = Reader::new(b)?;
        let stamp = r.stamp()?;
        let frame_id = r.string("header.frame_id")?;
        // a string is at least its length and its NUL: 5 bytes
        let names = r.len("name", 5)?;
        let name = (0..names).map(|_| r.string("name")).collect::<Result<_, _>>()?;
        let m = JointState {
            stamp,
            frame_id,
            name,
            position: r.f64s("position")?,
            velocity: r.f64s("velocity")?,
            effort: r.f64s("effort")?,
        };
        r.end()?;
        Ok(m)
    }
}

/// std_msgs/msg/Float64MultiArray's data (its layout read and left: ros2_controllers'
/// effort controller sends an empty one).
pub fn float64_multi_array_from_cdr(b: &[u8]) -> Result<Vec<f64>, CdrError> {
    let mut r = Reader::new(b)?;
    // layout.dim: label (string), size, stride (u32): at least 13 bytes each
    let dims = r.len("layout.dim", 13)?;
    for _ in 0..dims {
        r.string("layout.dim.label")?;
        r.u32("layout.dim.size")?;
        r.u32("layout.dim.stride")?;
    }
    r.u32("layout.data_offset")?;
    let data = r.f64s("data")?;
    r.end()?;
    Ok(data)
}

/// A Float64MultiArray of `data` with an empty layout.
pub fn float64_multi_array_to_cdr(data: &[f64]) -> Vec<u8> {
    let mut w = Writer::new();
    w.u32(0);
    w.u32(0);
    w.f64s(data);
    w.0
}

/// rosgraph_msgs/msg/Clock.
pub fn clock_to_cdr(t: &Stamp) -> Vec<u8> {
    let mut w = Writer::new();
    w.stamp(t);
    w.0
}

/// The efforts of a JointState command in the arm's joint order: by name when the
/// message names its joints (each of the arm's once), else in the message's order.
pub fn efforts_by_name(m: &JointState, joints: &[String]) -> Result<Joints<f64>, String> {
    if m.effort.len() > MAX_JOINTS {
        return Err(format!("{} efforts: the bench carries at most {MAX_JOINTS}", m.effort.len()));
    }
    if m.name.is_empty() {
        return Joints::from_slice(&m.effort).map_err(|e| e.to_string());
    }
    if m.name.len() != m.effort.len() {
        return Err(format!("{} names for {} efforts", m.name.len(), m.effort.len()));
    }
    let mut out = Joints::splat(joints.len(), f64::NAN).map_err(|e| e.to_string())?;
    if m.name.len() != joints.len() {
        return Err(format!("joints {:?}, the arm's are {joints:?}", m.name));
    }
    for (i, j) in joints.iter().enumerate() {
        let hits: Vec<usize> = (0..m.name.len()).filter(|k| m.name[*k] == *j).collect();
        match hits.as_slice() {
            [k] => out[i] = m.effort[*k],
            _ => return Err(format!("joints {:?}, the arm's are {joints:?}", m.name)),
        }
    }
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// ROS 2's rules for a fully qualified topic name, each broken once; and a section
    /// that names one topic twice, or another distribution, is refused by its field.
    #[test]
    fn topic_names_follow_ros2s_rules() {
        for ok in ["/joint_states", "/effort_controller/commands", "/a/b_2/C", "/_x"] {
            assert_eq!(check_topic(ok), Ok(()), "{ok}");
        }
        for bad in ["joint_states", "/", "/a//b", "/a/", "/a b", "/2a", "/a/__b", "/~/x", "/{node}/x", "/a-b"] {
            assert!(check_topic(bad).is_err(), "{bad}");
        }
        assert!(check_topic(&format!("/{}", "a".repeat(TOPIC_MAX_LEN - 1))).is_ok());
        assert!(check_topic(&format!("/{}", "a".repeat(TOPIC_MAX_LEN))).is_err());
        assert_eq!(Ros2Section::default().check(), Ok(()));
        let twice = Ros2Section { clock_topic: JOINT_STATES_TOPIC.into(), ..Ros2Section::default() };
        assert_eq!(twice.check().unwrap_err().0, "ros2.clock_topic");
        let humble = Ros2Section { distro: "humble".into(), ..Ros2Section::default() };
        assert_eq!(humble.check().unwrap_err().0, "ros2.distro");
    }

    fn panda_like() -> JointState {
        JointState {
            stamp: Stamp { sec: 3, nanosec: 250_000_000 },
            frame_id: String::new(),
            name: vec!["joint1".into(), "joint2".into()],
            position: vec![0.5, -1.25],
            velocity: vec![],
            effort: vec![1.5, f64::NAN],
        }
    }

    #[test]
    fn joint_state_round_trips_with_the_alignment_of_cdr() {
        let m = panda_like();
        let b = m.to_cdr();
        assert_eq!(&b[..4], &[0, 1, 0, 0]);
        // sec, nanosec, frame_id "" (length 1, NUL, 3 pad), 2 names (4 + 7 + pad 1 each)
        assert_eq!(&b[4..12], &[3, 0, 0, 0, 0x80, 0xb2, 0xe6, 0x0e]);
        assert_eq!(&b[12..17], &[1, 0, 0, 0, 0]);
        let back = JointState::from_cdr(&b).unwrap();
        assert_eq!(back.name, m.name);
        assert_eq!(back.position, m.position);
        assert!(back.effort[1].is_nan() && back.effort[0] == 1.5 && back.velocity.is_empty());
        // the doubles sit on 8-byte boundaries counted from the header's end
        let pos = b.windows(8).position(|w| w == 0.5f64.to_le_bytes()).unwrap();
        assert_eq!((pos - 4) % 8, 0);
    }

    #[test]
    fn lying_lengths_and_truncations_are_refused_not_allocated() {
        let b = panda_like().to_cdr();
        for cut in [0, 3, 8, 20, b.len() - 1] {
            assert!(JointState::from_cdr(&b[..cut]).is_err(), "cut at {cut}");
        }
        // the name count says 2^31
        let mut lie = b.clone();
        lie[20..24].copy_from_slice(&0x8000_0000u32.to_le_bytes());
        assert!(matches!(JointState::from_cdr(&lie), Err(CdrError::Length { .. }) | Err(CdrError::Truncated { .. })));
        let mut be = b.clone();
        be[1] = 0;
        assert_eq!(JointState::from_cdr(&be).unwrap_err(), CdrError::Encapsulation([0, 0]));
        assert!(float64_multi_array_from_cdr(&[0, 1, 0, 0, 0xff, 0xff, 0xff, 0xff]).is_err());
    }

    #[test]
    fn float64_multi_array_and_clock() {
        let b = float64_multi_array_to_cdr(&[1.0, -2.0]);
        assert_eq!(float64_multi_array_from_cdr(&b).unwrap(), vec![1.0, -2.0]);
        assert_eq!(clock_to_cdr(&Stamp { sec: 1, nanosec: 2 }), vec![0, 1, 0, 0, 1, 0, 0, 0, 2, 0, 0, 0]);
    }

    #[test]
    fn keys_and_tokens_are_rmw_zenohs() {
        assert_eq!(
            topic_key(0, "/joint_states", &JOINT_STATE),
            "0/joint_states/sensor_msgs::msg::dds_::JointState_/RIHS01_a13ee3a330e346c9d87b5aa18d24e11690752bd33a0350f11c5882bc9179260e"
        );
        let node =
            GraphNode { domain: 2, zid: "ab12".into(), node_id: 0, namespace: "/".into(), name: "hilbench".into() };
        assert_eq!(node.node_token(), "@ros2_lv/2/ab12/0/0/NN/%/%/hilbench");
        assert_eq!(
            node.endpoint_token(3, EndpointKind::Subscription, "/joint_commands", &JOINT_STATE),
            format!(
                "@ros2_lv/2/ab12/0/3/MS/%/%/hilbench/%joint_commands/{}/{}/::,10:,:,:,,",
                JOINT_STATE.dds, JOINT_STATE.hash
            )
        );
        let a = attachment(7, 1_000, &gid_of("x"));
        assert_eq!((a.len(), a[0], a[8], a[16]), (33, 7, 0xe8, 16));
    }

    #[test]
    fn efforts_are_taken_by_name() {
        let arm: Vec<String> = vec!["a".into(), "b".into()];
        let m = |names: &[&str], e: &[f64]| JointState {
            name: names.iter().map(|s| s.to_string()).collect(),
            effort: e.to_vec(),
            ..JointState::default()
        };
        assert_eq!(efforts_by_name(&m(&["b", "a"], &[2.0, 1.0]), &arm).unwrap().to_vec(), vec![1.0, 2.0]);
        assert_eq!(efforts_by_name(&m(&[], &[1.0, 2.0]), &arm).unwrap().to_vec(), vec![1.0, 2.0]);
        assert!(efforts_by_name(&m(&["a", "c"], &[1.0, 2.0]), &arm).is_err());
        assert!(efforts_by_name(&m(&["a", "a"], &[1.0, 2.0]), &arm).is_err());
        assert!(efforts_by_name(&m(&["a"], &[1.0, 2.0]), &arm).is_err());
    }
}
