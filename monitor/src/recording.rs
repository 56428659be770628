//! `run.mcap`: every stream of a run, JSON with JSON Schema per channel, so that
//! Foxglove and the standard MCAP readers open it without plugins. Chunked (small
//! chunks) and zstd-compressed: if the monitor is killed, the file reads back up to its
//! last complete chunk.

use crate::collector::Record;
use crate::sealed::Sealed;
use anyhow::Context;
use hil_common::joints::Joints;
use hil_common::metrics::Outcome;
use hil_common::scenario::Scenario;
use serde::Serialize;
use std::collections::BTreeMap;
use std::path::Path;

/// Name of the recording in the run folder.
pub const MCAP_FILE: &str = "run.mcap";
/// Chunk size (bytes before compression): about a second of a run's streams, so that a
/// killed monitor loses little. The writer keeps an index entry per chunk for the
/// file's summary (about 260 B each): 64 KiB chunks made the monitor grow by 65 KiB per
/// minute in a soak, 256 KiB chunks a quarter of that.
pub const CHUNK_BYTES: u64 = 256 * 1024;

/// Topics of the recording (and of the Foxglove server: the same names and schemas).
pub mod topic {
    pub const SCENARIO: &str = "/scenario";
    pub const STATUS: &str = "/plant/status";
    pub const TRACE: &str = "/controller/trace";
    pub const EVENT: &str = "/plant/event";
    /// The plant board's inputs: the run's timing ([`hil_common::wire::BoardInput`]).
    pub const INPUT: &str = "/plant/input";
    pub const OUTCOME: &str = "/monitor/outcome";
    /// Derived by the monitor from each status: the true velocity error and the limits.
    pub const TRACKING: &str = "/monitor/tracking";
    /// The live metrics (about 10 Hz).
    pub const METRICS: &str = "/monitor/metrics";
}

/// The run's scenario: its TOML, and every key as a row (for a table panel).
#[derive(Serialize, schemars::JsonSchema)]
pub struct ScenarioMsg {
    pub toml: String,
    pub entries: Vec<ScenarioEntry>,
    /// A URDF arm's file as the run read it: the recording reruns with it wherever it is
    /// read, whatever became of the file since.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub urdf: Option<String>,
}

#[derive(Serialize, schemars::JsonSchema)]
pub struct ScenarioEntry {
    pub key: String,
    pub value: String,
}

/// How the run ended, when the monitor (not the plant) decided it.
#[derive(Serialize, schemars::JsonSchema)]
pub struct OutcomeMsg {
    pub outcome: String,
}

/// The monitor's view of one status: desired against true velocity, the true error
/// (qd' - q', what eq. (24) integrates) and the torques against their limits.
#[derive(Serialize, schemars::JsonSchema)]
pub struct TrackingMsg {
    pub tick: u32,
    pub t_s: f64,
    pub qd_dot_rad_s: Joints<f64>,
    pub dq_rad_s: Joints<f64>,
    pub error_true_rad_s: Joints<f64>,
    pub tau_applied_nm: Joints<f64>,
    pub tau_limit_nm: Joints<f64>,
}

/// The JSON Schema of `T`, stated as an object at its top (every message of the
/// recording is a JSON object; an enum's schema is a `oneOf` of objects).
fn schema<T: schemars::JsonSchema>() -> String {
    let mut v = serde_json::to_value(schemars::schema_for!(T)).unwrap_or_default();
    if let Some(obj) = v.as_object_mut() {
        obj.entry("type").or_insert_with(|| "object".into());
    }
    v.to_string()
}

/// Every channel: topic, schema name, JSON Schema generated from the type recorded on it.
pub fn channels() -> Vec<(&'static str, &'static str, String)> {
    use hil_common::wire::LiveMetrics;
    use hil_common::wire::{BoardInput, ControllerTrace, PlantStatus, RunEvent};
    vec![
        (topic::SCENARIO, "hilbench.Scenario", schema::<ScenarioMsg>()),
        (topic::STATUS, "hilbench.PlantStatus", schema::<PlantStatus>()),
        (topic::TRACE, "hilbench.ControllerTrace", schema::<ControllerTrace>()),
        (topic::EVENT, "hilbench.RunEvent", schema::<RunEvent>()),
        (topic::INPUT, "hilbench.BoardInput", schema::<BoardInput>()),
        (topic::OUTCOME, "hilbench.Outcome", schema::<OutcomeMsg>()),
        (topic::TRACKING, "hilbench.Tracking", schema::<TrackingMsg>()),
        (topic::METRICS, "hilbench.LiveMetrics", schema::<LiveMetrics>()),
    ]
}

/// The scenario's keys as rows, `section.key = value`.
fn entries(toml_text: &str) -> Vec<ScenarioEntry> {
    fn walk(prefix: &str, v: &toml::Value, out: &mut Vec<ScenarioEntry>) {
        match v {
            toml::Value::Table(t) => {
                for (k, v) in t {
                    let key = if prefix.is_empty() { k.clone() } else { format!("{prefix}.{k}") };
                    walk(&key, v, out);
                }
            }
            other => out.push(ScenarioEntry { key: prefix.to_owned(), value: other.to_string() }),
        }
    }
    let mut out = Vec::new();
    if let Ok(v) = toml_text.parse::<toml::Value>() {
        walk("", &v, &mut out);
    }
    out
}

/// Writes a run's streams as they are handled, and hands each message to the Foxglove
/// server if one runs. Each message's log time is the run's simulated time (t_k of its
/// tick); its publish time is when the monitor received it.
pub struct Recorder {
    w: mcap::Writer<Sealed>,
    /// The file behind the writer, sealed after each record ([`crate::sealed`]).
    sink: Sealed,
    channels: BTreeMap<&'static str, u16>,
    seq: u32,
    path: std::path::PathBuf,
    grid: hil_common::time::TickGrid,
    tau_limit_nm: Joints<f64>,
    motion: hil_common::trajectory::Motion,
    last_sim_ns: u64,
    live: Option<crate::foxglove::FoxgloveServer>,
    /// `/joint_states` (ROS 2 CDR) and the arm's joint names, when recorded.
    ros2: Option<(u16, Vec<String>)>,
}

/// `sensor_msgs/msg/JointState`'s definition as ROS 2's MCAP files carry it (`ros2msg`:
/// the message, then each dependency after a line of 80 `=` and `MSG: <type>`).
const JOINT_STATE_MSG: &str = "std_msgs/Header header\nstring[] name\nfloat64[] position\nfloat64[] velocity\nfloat64[] effort\n\
================================================================================\nMSG: std_msgs/Header\nbuiltin_interfaces/Time stamp\nstring frame_id\n\
================================================================================\nMSG: builtin_interfaces/Time\nint32 sec\nuint32 nanosec\n";

/// The ROS 2 topic of the recorded joint states.
pub const ROS2_JOINT_STATES: &str = "/joint_states";

impl Recorder {
    pub fn create(path: &Path, s: &Scenario) -> anyhow::Result<Recorder> {
        Self::create_inner(path, s).with_context(|| format!("writing {}", path.display()))
    }

    fn create_inner(path: &Path, s: &Scenario) -> anyhow::Result<Recorder> {
        let sink = Sealed::new(std::fs::File::create(path)?);
        let w = mcap::WriteOptions::new()
            .compression(Some(mcap::Compression::Zstd))
            .chunk_size(Some(CHUNK_BYTES))
            // each chunk is made in memory and written whole: a monitor killed at any
            // moment leaves whole chunks (a seeking writer leaves the open chunk's length
            // as 2^64-1, which the standard readers refuse)
            .disable_seeking(true)
            .profile("hilbench")
            .create(sink.clone())?;
        let mut r = Recorder {
            w,
            sink,
            channels: BTreeMap::new(),
            seq: 0,
            path: path.to_owned(),
            grid: s.timing.grid(),
            tau_limit_nm: s.actuator.torque_limit_nm,
            motion: s.desired(),
            last_sim_ns: 0,
            live: None,
            ros2: None,
        };
        for (t, name, schema) in channels() {
            let id = r.w.add_schema(name, "jsonschema", schema.as_bytes())?;
            let ch = r.w.add_channel(id, t, "json", &BTreeMap::new())?;
            r.channels.insert(t, ch);
        }
        let toml = s.to_toml();
        let urdf = s.arm.urdf_text().context("reading the arm's URDF")?.map(|t| t.to_string());
        r.put(topic::SCENARIO, 0, 0, &ScenarioMsg { entries: entries(&toml), toml, urdf })?;
        // the header, schemas and channels on disk from the start
        r.w.flush()?;
        r.sink.seal()?;
        Ok(r)
    }

    /// Records each status from now on also as a ROS 2 JointState on `/joint_states` (the
    /// scenario's `[ros2]` topic, if it names another): stamp t_k, the arm's joint names,
    /// the true q and q' and the torque applied.
    pub fn record_ros2_joint_states(&mut self, s: &Scenario) -> anyhow::Result<()> {
        let schema = self.w.add_schema("sensor_msgs/msg/JointState", "ros2msg", JOINT_STATE_MSG.as_bytes())?;
        let topic = s.ros2.as_ref().map_or(ROS2_JOINT_STATES, |r| r.joint_states_topic.as_str());
        let ch = self.w.add_channel(schema, topic, "cdr", &BTreeMap::new())?;
        self.ros2 = Some((ch, s.arm.joint_names()));
        self.w.flush()?;
        self.sink.seal()?;
        Ok(())
    }

    /// Serves the recording's channels live over the Foxglove WebSocket protocol too.
    pub fn serve_live(&mut self, server: crate::foxglove::FoxgloveServer) {
        self.live = Some(server);
    }

    fn put<T: Serialize>(&mut self, topic: &'static str, sim_ns: u64, receive_ns: u64, msg: &T) -> anyhow::Result<()> {
        let channel_id = *self.channels.get(topic).ok_or_else(|| anyhow::anyhow!("no channel {topic}"))?;
        let data = serde_json::to_vec(msg)?;
        self.put_bytes(channel_id, sim_ns, receive_ns, &data)?;
        if let Some(live) = &self.live {
            live.publish(topic, sim_ns, &data);
        }
        Ok(())
    }

    /// One message of `channel_id`, as it is.
    fn put_bytes(&mut self, channel_id: u16, sim_ns: u64, receive_ns: u64, data: &[u8]) -> anyhow::Result<()> {
        let header =
            mcap::records::MessageHeader { channel_id, sequence: self.seq, log_time: sim_ns, publish_time: receive_ns };
        self.seq = self.seq.wrapping_add(1);
        self.w.write_to_known_channel(&header, data).with_context(|| format!("writing {}", self.path.display()))?;
        // a chunk the writer finished reaches the file whole, sealed
        self.sink.seal().with_context(|| format!("writing {}", self.path.display()))?;
        Ok(())
    }

    fn sim_ns(&self, tick: u32) -> u64 {
        self.grid.t_ns(tick)
    }

    /// One handled message, received at `receive_ns` (monitor clock).
    pub fn record(&mut self, r: &Record, receive_ns: u64) -> anyhow::Result<()> {
        use hil_common::wire::RunEvent;
        match r {
            Record::Status(m) => {
                let t = self.sim_ns(m.tick);
                self.last_sim_ns = self.last_sim_ns.max(t);
                self.put(topic::STATUS, t, receive_ns, m)?;
                let t_s = t as f64 / hil_common::time::NS_PER_S;
                let qd = self.motion.velocity(t_s);
                let tracking = TrackingMsg {
                    tick: m.tick,
                    t_s,
                    qd_dot_rad_s: qd,
                    dq_rad_s: m.dq_rad_s,
                    error_true_rad_s: qd.zip_map(&m.dq_rad_s, |d, v| d - v),
                    tau_applied_nm: m.tau_applied_nm,
                    tau_limit_nm: self.tau_limit_nm,
                };
                self.put(topic::TRACKING, t, receive_ns, &tracking)?;
                if let Some((ch, names)) = &self.ros2 {
                    let msg = hil_common::ros2::JointState {
                        stamp: hil_common::ros2::Stamp::from_ns(t).unwrap_or_default(),
                        frame_id: String::new(),
                        name: names.clone(),
                        position: m.q_rad.to_vec(),
                        velocity: m.dq_rad_s.to_vec(),
                        effort: m.tau_applied_nm.to_vec(),
                    };
                    let ch = *ch;
                    self.put_bytes(ch, t, receive_ns, &msg.to_cdr())?;
                }
                Ok(())
            }
            Record::Trace(m) => self.put(topic::TRACE, self.sim_ns(m.tick), receive_ns, m),
            Record::Event(m) => {
                let t = match m {
                    RunEvent::Started { .. } => 0,
                    RunEvent::Done { last_tick, .. } => self.sim_ns(*last_tick),
                };
                self.put(topic::EVENT, t, receive_ns, m)
            }
            Record::Input(m) => self.put(topic::INPUT, self.sim_ns(m.board_tick()), receive_ns, m),
            Record::Rejected => Ok(()),
        }
    }

    /// The live metrics as of `receive_ns`.
    pub fn metrics(&mut self, m: &hil_common::wire::LiveMetrics, receive_ns: u64) -> anyhow::Result<()> {
        self.put(topic::METRICS, self.sim_ns(m.tick), receive_ns, m)
    }

    pub fn finish(mut self, outcome: Option<&Outcome>, receive_ns: u64) -> anyhow::Result<()> {
        // what a viewer that did not keep up lost is said once, at the end (the
        // recording itself has every message)
        let dropped = self.live.as_ref().map_or(0, |l| l.dropped.load(std::sync::atomic::Ordering::Relaxed));
        if dropped > 0 {
            hil_common::report!(
                "monitor: Foxglove: {dropped} messages dropped for viewers that did not keep up (run.mcap has them all)"
            );
        }
        if let Some(o) = outcome {
            let t = self.last_sim_ns;
            self.put(topic::OUTCOME, t, receive_ns, &OutcomeMsg { outcome: o.to_string() })?;
        }
        self.w.finish().with_context(|| format!("closing {}", self.path.display()))?;
        self.sink.finish().with_context(|| format!("closing {}", self.path.display()))?;
        Ok(())
    }
}

/// The file ends in a footer without a summary section: the recording's interim end
/// ([`crate::sealed`]), never closed by its monitor.
fn interim_footer(bytes: &[u8]) -> bool {
    let Some(at) = bytes.len().checked_sub(8 + crate::sealed::FOOTER_BYTES) else { return false };
    let footer = &bytes[at..at + crate::sealed::FOOTER_BYTES];
    footer[0] == crate::sealed::OP_FOOTER && footer[9..17] == [0; 8]
}

/// What a recording holds.
pub struct Replayed {
    pub scenario: Scenario,
    /// (receive time ns, message) in the order the monitor handled them.
    pub records: Vec<(u64, Record)>,
    pub outcome: Option<Outcome>,
    /// The file ended before its footer (the monitor was killed): read to the last chunk.
    pub truncated: bool,
}

/// The largest recording `read` takes (bytes): 4 GiB, hours of a 4-kHz run.
pub const MAX_RECORDING_BYTES: u64 = 4 << 30;

/// A file a recording can be read from whole: a regular file (a FIFO would block,
/// /dev/zero never end) of a bounded size, with MCAP's magic at its start.
fn check_recording_file(path: &Path) -> anyhow::Result<()> {
    let bad = |why: String| hil_common::exit::BadInput(format!("{}: {why}", path.display()));
    if path.is_dir() {
        return Err(bad("is a folder, not a recording (give RUN/run.mcap)".into()).into());
    }
    let meta = std::fs::metadata(path).map_err(|e| bad(e.to_string()))?;
    if !meta.is_file() {
        return Err(bad("not a regular file (a recording is read whole: give the run's run.mcap)".into()).into());
    }
    if meta.len() > MAX_RECORDING_BYTES {
        return Err(bad(format!(
            "{} bytes, larger than the {} GiB a recording is read into memory up to",
            meta.len(),
            MAX_RECORDING_BYTES >> 30
        ))
        .into());
    }
    {
        use std::io::Read;
        let mut head = [0u8; 8];
        let n = std::fs::File::open(path).and_then(|mut f| f.read(&mut head)).map_err(|e| bad(e.to_string()))?;
        if !head[..n].starts_with(mcap::MAGIC) {
            return Err(bad(format!("not an MCAP file ({} bytes, no MCAP magic at its start)", meta.len())).into());
        }
    }
    Ok(())
}

/// The recorded scenario: its TOML, with the arm the recorded URDF text (parsed from
/// memory: the file it came from may be gone or changed; nothing is written anywhere),
/// validated as any input (no trial of it is re-derived).
fn recorded_scenario(path: &Path, data: &[u8]) -> anyhow::Result<Scenario> {
    let bad = |why: String| hil_common::exit::BadInput(format!("{}: {why}", path.display()));
    let v: serde_json::Value = serde_json::from_slice(data)
        .map_err(|e| bad(format!("a message on {} does not parse: {e}", topic::SCENARIO)))?;
    let toml = v["toml"].as_str().unwrap_or_default();
    // the arm is the recorded URDF text, parsed from memory (the file it came
    // from may be gone or changed; nothing is written anywhere)
    let text: Option<std::sync::Arc<str>> = v["urdf"].as_str().map(Into::into);
    let recorded = |s: &mut Scenario| {
        if let Some(t) = &text {
            s.arm.urdf.get_or_insert_with(|| std::path::PathBuf::from("recorded.urdf"));
            s.arm.text = Some(t.clone());
        }
    };
    let s = Scenario::from_toml_str_with(toml, &path.display().to_string(), &recorded)?;
    // a recording's scenario is input like any other: no trial of it is re-derived
    s.validate().map_err(|e| bad(format!("its scenario: {e}")))?;
    Ok(s)
}

/// Reads a recording back, up to its last complete chunk.
pub fn read(path: &Path) -> anyhow::Result<Replayed> {
    let bad = |why: String| hil_common::exit::BadInput(format!("{}: {why}", path.display()));
    check_recording_file(path)?;
    let bytes = std::fs::read(path).map_err(|e| bad(e.to_string()))?;
    let stream = mcap::MessageStream::new_with_options(&bytes, mcap::read::Options::IgnoreEndMagic.into())?;
    let mut scenario = None;
    let mut records = Vec::new();
    let mut outcome = None;
    let mut truncated = false;
    for m in stream {
        let m = match m {
            Ok(m) => m,
            Err(_) => {
                truncated = true;
                break;
            }
        };
        let data = &m.data;
        let topic = m.channel.topic.as_str();
        let json = |e: serde_json::Error| bad(format!("a message on {topic} does not parse: {e}"));
        // a message is checked as the live monitor checks it off the wire: one that a
        // plant or a controller would not have sent is a rejected payload, not data
        fn checked<T: hil_common::wire::Validate>(m: T, record: fn(T) -> Record) -> Record {
            if m.validate().is_ok() { record(m) } else { Record::Rejected }
        }
        let once = |what: &str, seen: bool| {
            if seen { Err(bad(format!("two {what} records: edited or not one run's recording"))) } else { Ok(()) }
        };
        match topic {
            topic::SCENARIO => {
                once("scenario", scenario.is_some())?;
                scenario = Some(recorded_scenario(path, data)?);
            }
            // the monitor's receive time is the publish time (the log time is simulated)
            topic::STATUS => {
                records.push((m.publish_time, checked(serde_json::from_slice(data).map_err(json)?, Record::Status)))
            }
            topic::TRACE => {
                records.push((m.publish_time, checked(serde_json::from_slice(data).map_err(json)?, Record::Trace)))
            }
            topic::EVENT => {
                records.push((m.publish_time, checked(serde_json::from_slice(data).map_err(json)?, Record::Event)))
            }
            topic::INPUT => {
                records.push((m.publish_time, checked(serde_json::from_slice(data).map_err(json)?, Record::Input)))
            }
            topic::OUTCOME => {
                once("outcome", outcome.is_some())?;
                let v: serde_json::Value = serde_json::from_slice(data).map_err(json)?;
                let text = v["outcome"].as_str().unwrap_or_default();
                outcome = Some(Outcome::parse(text).ok_or_else(|| bad(format!("not an outcome: {text:?}")))?);
            }
            _ => {}
        }
    }
    // a file without its footer ends in a truncated record or stops short of the summary;
    // one a killed monitor left ends in the interim footer, which has no summary
    truncated |= !bytes.ends_with(mcap::MAGIC) || interim_footer(&bytes);
    let scenario = scenario
        .ok_or_else(|| bad("no scenario record: not a recording of a hilbench run, or cut before it".into()))?;
    Ok(Replayed { scenario, records, outcome, truncated })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn status(tick: u32, dq: &[f64]) -> hil_common::wire::PlantStatus {
        hil_common::wire::PlantStatus {
            tick,
            q_rad: Joints::from_slice(&[0.0; 2]).unwrap(),
            dq_rad_s: Joints::from_slice(dq).unwrap(),
            tau_applied_nm: Joints::from_slice(&[0.0; 2]).unwrap(),
            flags: 0,
            saturated: 0,
            lateness_ns: 0,
            rtt_ns: 0,
            injected_ns: 0,
            command_tick: 0,
            last_effect_tick: 0,
        }
    }

    /// A recording is read as the live monitor reads the wire: a status the plant would
    /// not send (one joint's velocity on a two-joint arm) is a rejected payload, not
    /// data; a second scenario record (an edited file) is refused, not taken.
    #[test]
    fn a_recording_read_back_is_checked_as_the_wire_is() {
        let dir = std::env::temp_dir().join(format!("hil-rec-check-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let s = Scenario::default();
        let path = dir.join("one.mcap");
        let mut r = Recorder::create(&path, &s).unwrap();
        r.record(&Record::Status(status(0, &[0.1, 0.2])), 1).unwrap();
        // as an edited file holds it (the monitor would not have recorded it)
        r.put(topic::STATUS, 2_500_000, 2, &status(1, &[0.1])).unwrap();
        r.finish(None, 3).unwrap();
        let read_back = read(&path).unwrap();
        let kinds: Vec<bool> = read_back.records.iter().map(|(_, r)| matches!(r, Record::Rejected)).collect();
        assert_eq!(kinds, [false, true], "{:?}", read_back.records);
        let two = dir.join("two.mcap");
        let mut r = Recorder::create(&two, &s).unwrap();
        let toml = Scenario { duration_s: 1.0, ..Scenario::default() }.to_toml();
        r.put(topic::SCENARIO, 0, 0, &ScenarioMsg { entries: entries(&toml), toml, urdf: None }).unwrap();
        r.finish(None, 3).unwrap();
        let e = read(&two).err().expect("a second scenario record refused").to_string();
        assert!(e.contains("two scenario records"), "{e}");
        let _ = std::fs::remove_dir_all(&dir);
    }

    /// No ROS 2 topic of a `[ros2]` section can be one of the recording's own channels
    /// (its reader parses those as the bench's messages).
    #[test]
    fn the_recordings_channels_are_no_ros2_topic() {
        let all = [
            topic::SCENARIO,
            topic::STATUS,
            topic::TRACE,
            topic::EVENT,
            topic::INPUT,
            topic::OUTCOME,
            topic::TRACKING,
            topic::METRICS,
        ];
        for t in all {
            let s = hil_common::ros2::Ros2Section { joint_states_topic: t.into(), ..Default::default() };
            assert_eq!(s.check().map_err(|e| e.0), Err("ros2.joint_states_topic".to_owned()), "{t}");
        }
        assert_eq!(hil_common::ros2::Ros2Section::default().check(), Ok(()));
    }
}
