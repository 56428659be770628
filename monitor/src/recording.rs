//! `run.mcap`: every stream of a run, JSON with JSON Schema per channel, so that
//! Foxglove and the standard MCAP readers open it without plugins. Chunked (small
//! chunks) and zstd-compressed: if the monitor is killed, the file reads back up to its
//! last complete chunk.

use crate::collector::Record;
use anyhow::Context;
use hil_common::scenario::Scenario;
use serde::Serialize;
use std::collections::BTreeMap;
use std::io::BufWriter;
use std::path::Path;

/// Name of the recording in the run folder.
pub const MCAP_FILE: &str = "run.mcap";
/// Chunk size (bytes before compression): about a second of a run's streams, so that a
/// killed monitor loses little. The writer keeps an index entry per chunk for the
/// file's summary (about 260 B each): 64 KiB chunks made the monitor grow by 65 KiB per
/// minute in a soak, 256 KiB chunks a quarter of that.
pub const CHUNK_BYTES: u64 = 256 * 1024;

/// Topics of the recording.
pub mod topic {
    pub const SCENARIO: &str = "/scenario";
    pub const STATUS: &str = "/plant/status";
    pub const TRACE: &str = "/controller/trace";
    pub const EVENT: &str = "/plant/event";
    pub const OUTCOME: &str = "/monitor/outcome";
}

const NUM2: &str = r#"{"type":"array","items":{"type":"number"},"minItems":2,"maxItems":2}"#;

fn schema_of(topic: &str) -> String {
    let props: Vec<(&str, &str)> = match topic {
        topic::STATUS => vec![
            ("tick", r#"{"type":"integer"}"#),
            ("q_rad", NUM2),
            ("dq_rad_s", NUM2),
            ("tau_applied_nm", NUM2),
            ("flags", r#"{"type":"integer"}"#),
            ("lateness_ns", r#"{"type":"integer"}"#),
            ("rtt_ns", r#"{"type":"integer"}"#),
            ("injected_ns", r#"{"type":"integer"}"#),
            ("command_tick", r#"{"type":"integer"}"#),
            ("last_effect_tick", r#"{"type":"integer"}"#),
        ],
        topic::TRACE => vec![
            ("tick", r#"{"type":"integer"}"#),
            ("dq_measured_rad_s", NUM2),
            ("qd_dot_rad_s", NUM2),
            ("error_rad_s", NUM2),
            ("z_rad", NUM2),
            ("tau_nm", NUM2),
            ("compute_ns", r#"{"type":"integer"}"#),
            ("rejected", r#"{"type":"integer"}"#),
        ],
        topic::SCENARIO => vec![("toml", r#"{"type":"string"}"#)],
        topic::OUTCOME => vec![("outcome", r#"{"type":"string"}"#)],
        _ => vec![],
    };
    let body: Vec<String> = props.iter().map(|(k, v)| format!("\"{k}\":{v}")).collect();
    format!(r#"{{"type":"object","title":"{topic}","properties":{{{}}}}}"#, body.join(","))
}

/// Writes a run's streams as they are handled.
pub struct Recorder {
    w: mcap::Writer<BufWriter<std::fs::File>>,
    channels: BTreeMap<&'static str, u16>,
    seq: u32,
    path: std::path::PathBuf,
}

#[derive(Serialize)]
struct ScenarioMsg {
    toml: String,
}

#[derive(Serialize)]
struct OutcomeMsg<'a> {
    outcome: &'a str,
}

impl Recorder {
    pub fn create(path: &Path, s: &Scenario) -> anyhow::Result<Recorder> {
        Self::create_inner(path, s).with_context(|| format!("writing {}", path.display()))
    }

    fn create_inner(path: &Path, s: &Scenario) -> anyhow::Result<Recorder> {
        let file = BufWriter::new(std::fs::File::create(path)?);
        let w = mcap::WriteOptions::new()
            .compression(Some(mcap::Compression::Zstd))
            .chunk_size(Some(CHUNK_BYTES))
            .profile("hilbench")
            .create(file)?;
        let mut r = Recorder { w, channels: BTreeMap::new(), seq: 0, path: path.to_owned() };
        for t in [topic::SCENARIO, topic::STATUS, topic::TRACE, topic::EVENT, topic::OUTCOME] {
            let schema = r.w.add_schema(t, "jsonschema", schema_of(t).as_bytes())?;
            let ch = r.w.add_channel(schema, t, "json", &BTreeMap::new())?;
            r.channels.insert(t, ch);
        }
        r.put(topic::SCENARIO, 0, &ScenarioMsg { toml: s.to_toml() })?;
        Ok(r)
    }

    fn put<T: Serialize>(&mut self, topic: &'static str, log_time_ns: u64, msg: &T) -> anyhow::Result<()> {
        let channel_id = *self.channels.get(topic).ok_or_else(|| anyhow::anyhow!("no channel {topic}"))?;
        let data = serde_json::to_vec(msg)?;
        let header = mcap::records::MessageHeader {
            channel_id,
            sequence: self.seq,
            log_time: log_time_ns,
            publish_time: log_time_ns,
        };
        self.seq = self.seq.wrapping_add(1);
        self.w.write_to_known_channel(&header, &data).with_context(|| format!("writing {}", self.path.display()))?;
        Ok(())
    }

    /// One handled message, at the monitor's receive time.
    pub fn record(&mut self, r: &Record, log_time_ns: u64) -> anyhow::Result<()> {
        match r {
            Record::Status(m) => self.put(topic::STATUS, log_time_ns, m),
            Record::Trace(m) => self.put(topic::TRACE, log_time_ns, m),
            Record::Event(m) => self.put(topic::EVENT, log_time_ns, m),
            Record::Rejected => Ok(()),
        }
    }

    pub fn finish(mut self, outcome: Option<&str>, log_time_ns: u64) -> anyhow::Result<()> {
        if let Some(o) = outcome {
            self.put(topic::OUTCOME, log_time_ns, &OutcomeMsg { outcome: o })?;
        }
        self.w.finish().with_context(|| format!("closing {}", self.path.display()))?;
        Ok(())
    }
}

/// What a recording holds.
pub struct Replayed {
    pub scenario: Scenario,
    /// (receive time ns, message) in the order the monitor handled them.
    pub records: Vec<(u64, Record)>,
    pub outcome: Option<String>,
    /// The file ended before its footer (the monitor was killed): read to the last chunk.
    pub truncated: bool,
}

/// Reads a recording back, up to its last complete chunk.
pub fn read(path: &Path) -> anyhow::Result<Replayed> {
    let bad = |why: String| hil_common::lifecycle::BadInput(format!("{}: {why}", path.display()));
    if path.is_dir() {
        return Err(bad("is a folder, not a recording (give RUN/run.mcap)".into()).into());
    }
    let bytes = std::fs::read(path).map_err(|e| bad(e.to_string()))?;
    if !bytes.starts_with(mcap::MAGIC) {
        return Err(bad(format!("not an MCAP file ({} bytes, no MCAP magic at its start)", bytes.len())).into());
    }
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
        match m.channel.topic.as_str() {
            topic::SCENARIO => {
                let v: serde_json::Value = serde_json::from_slice(data)?;
                let toml = v["toml"].as_str().unwrap_or_default();
                scenario = Some(Scenario::from_toml_str(toml, &path.display().to_string())?);
            }
            topic::STATUS => records.push((m.log_time, Record::Status(serde_json::from_slice(data)?))),
            topic::TRACE => records.push((m.log_time, Record::Trace(serde_json::from_slice(data)?))),
            topic::EVENT => records.push((m.log_time, Record::Event(serde_json::from_slice(data)?))),
            topic::OUTCOME => {
                let v: serde_json::Value = serde_json::from_slice(data)?;
                outcome = v["outcome"].as_str().map(str::to_owned);
            }
            _ => {}
        }
    }
    // a file without its footer ends in a truncated record or stops short of the summary
    truncated |= !bytes.ends_with(mcap::MAGIC);
    let scenario = scenario.ok_or_else(|| anyhow::anyhow!("{}: no scenario record", path.display()))?;
    Ok(Replayed { scenario, records, outcome, truncated })
}
