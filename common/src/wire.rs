//! Wire messages: compact postcard encodings of the loop's streams.
//!
//! Fixed-size arrays, not nalgebra types, go on the wire (postcard's `MaxSize` has no
//! nalgebra impls). A frame is the postcard body followed by a CRC-32 (IEEE, little
//! endian) over the message type's tag and the body: a truncated, bit-flipped or random
//! payload, or a payload of one type put on another type's key, fails the checksum.
//! Every decoder then checks that the bytes are exactly one message and that its values
//! are finite and in range; anything else is a [`WireError`], counted and dropped by the
//! receiver, never applied.
//!
//! The checksum is integrity, not authentication: whoever can publish on the bench's
//! keys can forge a well-formed frame. The secure profile (Zenoh user/password
//! authentication and access control) is what keeps such publishers out.

use crate::joints::Joints;
use postcard::experimental::max_size::MaxSize;
use serde::{Deserialize, Serialize, de::DeserializeOwned};

/// The wire protocol's version, mixed into every frame's checksum. 2: joint arrays
/// carry their length (n joints). A frame of protocol 1 (two joints, fixed arrays) is
/// recognised and refused as such ([`WireError::OldProtocol`]), never read as another.
pub const PROTOCOL: u8 = 2;

/// Largest torque a command may carry (N m); the plant then saturates it at the
/// motor's limit. Anything larger or non-finite is a malformed command.
pub const MAX_COMMAND_NM: f64 = 1e6;
/// Largest payload any decoder accepts (bytes).
pub const MAX_PAYLOAD_BYTES: usize = 512;
/// Bytes of the checksum that ends every frame.
pub const CRC_BYTES: usize = 4;

/// A message of the wire protocol: its tag is mixed into the frame's checksum.
pub trait Message: Serialize + DeserializeOwned + Validate {
    /// Distinct for every message type.
    const TAG: u8;
}

/// Exact joint state, sent only when the scenario asks (no quantization, or exact velocity).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize, MaxSize)]
pub struct ExactState {
    pub q_rad: Joints<f64>,
    pub dq_rad_s: Joints<f64>,
}

/// Sensor sample k: the encoder counts latched at t_k (plant -> controller).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize, MaxSize)]
pub struct Sample {
    pub seq: u32,
    pub tick: u32,
    pub counts: Joints<i32>,
    pub exact: Option<ExactState>,
}

/// Command k: the torques computed from sample k (controller -> plant).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize, schemars::JsonSchema, MaxSize)]
pub struct Command {
    pub seq: u32,
    /// The tick of the sample this command answers.
    pub tick: u32,
    pub tau_nm: Joints<f64>,
}

/// The torque in force at sample k's t_k (plant -> the ROS 2 link, only in a trial with
/// a `[ros2]` section): what the motors applied over the substep that ended at t_k, the
/// `tau_applied_nm` of the plant's status of tick k; the `effort` of the sample's ROS 2
/// JointState. Published right before the sample it goes with.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize, MaxSize)]
pub struct Effort {
    pub tick: u32,
    pub tau_nm: Joints<f64>,
}

/// Status flags of [`PlantStatus`].
pub mod flags {
    /// The command in force arrived after its tick (it was delayed past t_k).
    pub const LATE: u8 = 1;
    /// A command was discarded as older than the newest applied.
    pub const STALE: u8 = 2;
    /// Some joint's command exceeded its torque limit ([`super::PlantStatus::saturated`]
    /// says which).
    pub const SATURATED: u8 = 4;
    /// The watchdog holds the arm in the safe state (zero torque).
    pub const SAFE: u8 = 16;
    /// The watchdog tripped at this tick.
    pub const TRIPPED: u8 = 32;
}

/// The plant's truth at t_k and what happened over [t_k-1, t_k] (plant -> monitor).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize, schemars::JsonSchema, MaxSize)]
pub struct PlantStatus {
    pub tick: u32,
    pub q_rad: Joints<f64>,
    pub dq_rad_s: Joints<f64>,
    /// Torque in force at the end of the interval, after saturation (N m).
    pub tau_applied_nm: Joints<f64>,
    /// [`flags`] of the interval that ended at t_k.
    pub flags: u8,
    /// The joints whose command exceeded their limit in the interval (bit i: joint i+1).
    pub saturated: u8,
    /// Lateness of this tick against its absolute deadline: from the deadline to the
    /// tick's sample handed to the sensor link, before the transport's put (ns; 0 in
    /// lockstep).
    pub lateness_ns: u32,
    /// Sample latched to its command available, for the command received in the
    /// interval, injected delays included (ns); 0 if none came.
    pub rtt_ns: u32,
    /// The injected part of `rtt_ns`.
    pub injected_ns: u32,
    /// Tick of the command in force; `u32::MAX` before the first one.
    pub command_tick: u32,
    /// Tick boundary at (or interval in) which a fresh command last took effect.
    pub last_effect_tick: u32,
}

/// What the controller did with sample k (controller -> monitor).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize, schemars::JsonSchema, MaxSize)]
pub struct ControllerTrace {
    pub tick: u32,
    pub dq_measured_rad_s: Joints<f64>,
    pub qd_dot_rad_s: Joints<f64>,
    /// Velocity error as the controller computed it, in its arithmetic.
    pub error_rad_s: Joints<f64>,
    /// Integral state z (eqs. 14, 16, 19).
    pub z_rad: Joints<f64>,
    pub tau_nm: Joints<f64>,
    pub compute_ns: u32,
    /// Samples the controller rejected so far (malformed or stale).
    pub rejected: u32,
}

/// Counters the plant reports at the end of a trial.
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize, Deserialize, schemars::JsonSchema, MaxSize)]
pub struct PlantCounters {
    pub samples_sent: u64,
    pub commands_received: u64,
    pub commands_rejected: u64,
    pub link: LinkCounts,
    pub watchdog_trips: u64,
    pub deadline_misses: u64,
    /// Largest sample and command payloads (bytes).
    pub sample_bytes: u64,
    pub command_bytes: u64,
    /// Real time: late wake-ups (> h/2) of the plant's canary, a thread that only sleeps
    /// to the same deadlines ([`crate::canary`]); 0 in lockstep.
    pub platform_late_wakeups: u64,
}

/// Start and end of a trial (plant -> all).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize, schemars::JsonSchema, MaxSize)]
pub enum RunEvent {
    /// Tick 0 is next; the trial has `ticks` ticks.
    Started { ticks: u32 },
    /// The trial ended at `last_tick`; `complete` is false if it was cut short.
    Done { last_tick: u32, complete: bool, reason: EndReason, counters: PlantCounters },
}

/// Most copies of one command the links deliver (the command and a duplicate).
pub const MAX_COPIES: usize = 2;

/// What the plant's board was given besides time: the run's timing, one message per
/// input, in the order the board took them (plant -> monitor, `hil/<id>/input`;
/// recorded on `/plant/input`, docs/protocol.md "A recording's contract"). With the
/// scenario, these inputs determine every tick of the plant: `hilbench rerun` re-derives
/// a run from them. `n` counts the inputs from 0, so that a gap shows; `board_tick` is
/// the board's tick when it took the input (after the status of that tick, before it
/// integrates from it).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize, schemars::JsonSchema, MaxSize)]
pub enum BoardInput {
    /// A command the plant received: the board got a copy at each of the first `copies`
    /// arrival times (simulated ns since t_0; the injected compute and command-link delay
    /// included); `copies` 0: the command link lost it. `non_finite`: its torque was not
    /// finite (recorded as 0 where it was not; the board never applied it).
    Command { n: u32, board_tick: u32, command: Command, copies: u8, arrival_ns: [u64; MAX_COPIES], non_finite: bool },
    /// The plant put the arm in the safe state (the controller's liveliness was lost, or a
    /// stop ended the trial).
    ForcedSafe { n: u32, board_tick: u32 },
    /// The plant's last input: `n` inputs came before it; the trial ended at `board_tick`.
    End { n: u32, board_tick: u32 },
}

impl BoardInput {
    /// The index of this input.
    pub fn n(&self) -> u32 {
        match *self {
            BoardInput::Command { n, .. } | BoardInput::ForcedSafe { n, .. } | BoardInput::End { n, .. } => n,
        }
    }

    pub fn board_tick(&self) -> u32 {
        match *self {
            BoardInput::Command { board_tick, .. }
            | BoardInput::ForcedSafe { board_tick, .. }
            | BoardInput::End { board_tick, .. } => board_tick,
        }
    }
}

impl Validate for BoardInput {
    fn validate(&self) -> Result<(), WireError> {
        match self {
            BoardInput::Command { command, copies, .. } => {
                finite(&command.tau_nm, "input torque")?;
                if usize::from(*copies) > MAX_COPIES {
                    return Err(WireError::OutOfRange("input copies"));
                }
                Ok(())
            }
            _ => Ok(()),
        }
    }
}

/// Requests to the plant.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, MaxSize)]
pub enum Control {
    /// End the trial at the next tick (the streams and the recording close normally).
    Stop,
    /// Start the trial (a plant started with `--wait-start` waits for it after the other
    /// roles are present: `hilbench coordinate`).
    Start,
}

impl Validate for Control {
    fn validate(&self) -> Result<(), WireError> {
        Ok(())
    }
}

impl Message for Sample {
    const TAG: u8 = 1;
}
impl Message for Command {
    const TAG: u8 = 2;
}
impl Message for PlantStatus {
    const TAG: u8 = 3;
}
impl Message for ControllerTrace {
    const TAG: u8 = 4;
}
impl Message for RunEvent {
    const TAG: u8 = 5;
}
impl Message for Control {
    const TAG: u8 = 6;
}
impl Message for BoardInput {
    const TAG: u8 = 8;
}
impl Message for Effort {
    const TAG: u8 = 9;
}
// tag 7: LiveMetrics, below. The tags of every message type are in this one file, and
// `tags_are_distinct` holds them to it.

/// What the links did to the loop's messages (in-process trial and processes alike).
#[derive(
    Debug,
    Clone,
    Copy,
    Default,
    PartialEq,
    Serialize,
    Deserialize,
    schemars::JsonSchema,
    postcard::experimental::max_size::MaxSize,
)]
pub struct LinkCounts {
    pub samples_lost: u64,
    pub samples_duplicated: u64,
    /// Samples the controller discarded: overtaken (reordered) or duplicate copies.
    pub samples_stale: u64,
    pub commands_lost: u64,
    pub commands_duplicated: u64,
    /// Commands discarded by the plant as older than the newest applied.
    pub commands_stale: u64,
    /// Commands that took effect more than one tick after their sample.
    pub commands_late: u64,
}

impl LinkCounts {
    /// A message sent to `copies` deliveries: 0 lost, 2 duplicated.
    pub fn count(lost: &mut u64, duplicated: &mut u64, copies: usize) {
        *lost += u64::from(copies == 0);
        *duplicated += u64::from(copies > 1);
    }
}

/// Live metrics of a run, on `hil/<bench-id>/metrics` (postcard) and
/// `hil/<bench-id>/metrics/json` (the same as JSON) at about 10 Hz.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize, schemars::JsonSchema)]
pub struct LiveMetrics {
    /// The newest tick seen, of `ticks`.
    pub tick: u32,
    pub ticks: u32,
    /// eq. (24) over [0, t_tick] so far.
    pub l2_true_rad_s: f64,
    /// RMS of the true velocity error over the last second of ticks (400 at h = 2.5 ms).
    pub l2_window_rad_s: f64,
    pub max_abs_error_true_rad_s: Joints<f64>,
    /// Ticks more than h/2 late so far (real time).
    pub deadline_misses: u64,
    pub rtt_us: crate::hist::Percentiles,
    pub tick_jitter_us: crate::hist::Percentiles,
    /// The watchdog holds the arm in the safe state now.
    pub safe: bool,
    pub watchdog_trips: u64,
    pub saturated_ticks: Joints<u64>,
    /// Statuses that never arrived.
    pub status_gaps: u64,
    pub rejected: u64,
}

impl Validate for LiveMetrics {
    fn validate(&self) -> Result<(), WireError> {
        let (r, j) = (self.rtt_us, self.tick_jitter_us);
        let xs = [self.l2_true_rad_s, self.l2_window_rad_s, r.p50, r.p99, r.max, j.p50, j.p99, j.max];
        finite(&xs, "live metrics value")?;
        finite(&self.max_abs_error_true_rad_s, "live metrics value")
    }
}

impl Message for LiveMetrics {
    const TAG: u8 = 7;
}

/// Why a trial ended.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, schemars::JsonSchema, MaxSize)]
pub enum EndReason {
    Complete,
    ControllerLost,
    MonitorLost,
    Diverged,
    Stopped,
    /// The controller sent a non-finite or out-of-range torque.
    ControllerFault,
    /// The controller's token was present, but not one command reached the plant.
    NoCommand,
    /// A second instance of a role joined the bench during the trial.
    SecondPlant,
    SecondController,
    SecondMonitor,
    /// Lockstep: the controller answered a sample the plant never sent, and not the
    /// plant's (a forged sample on the bench's keys made it skip them as stale).
    ForgedSample,
    /// Lockstep: the controller's token is there, but it did not answer a sample within
    /// the plant's wait (a hung controller, or a board that sends nothing that decodes).
    NoAnswer,
    /// The emulator's integration failed, not the arm: a substep's state was not finite
    /// (or past the encoders' range) while the same interval in smaller steps was.
    IntegrationFailed,
    /// The controller sent a command of another joint count than the arm's.
    ControllerJointCount,
}

impl EndReason {
    /// Every reason, in declaration order.
    pub const ALL: [EndReason; 14] = [
        EndReason::Complete,
        EndReason::ControllerLost,
        EndReason::MonitorLost,
        EndReason::Diverged,
        EndReason::Stopped,
        EndReason::ControllerFault,
        EndReason::NoCommand,
        EndReason::SecondPlant,
        EndReason::SecondController,
        EndReason::SecondMonitor,
        EndReason::ForgedSample,
        EndReason::NoAnswer,
        EndReason::IntegrationFailed,
        EndReason::ControllerJointCount,
    ];

    /// An end event the plant could have sent for a trial of `ticks` ticks: it ends at no
    /// tick beyond the last, and completes at the last. (The monitor, `replay` and `rerun`
    /// take no other.)
    pub fn possible_end(self, last_tick: u32, ticks: u32) -> bool {
        last_tick <= ticks && (self != EndReason::Complete || last_tick == ticks)
    }

    /// Of two different end events heard, `self` replaces the one taken (`taken`) only if
    /// it did not complete and that one did: a forged "complete" must not hide the
    /// plant's abort; any other pair keeps the first.
    pub fn replaces(self, taken: EndReason) -> bool {
        taken == EndReason::Complete && self != EndReason::Complete
    }

    pub fn describe(self) -> &'static str {
        match self {
            EndReason::Complete => "complete",
            EndReason::ControllerLost => "aborted: controller lost",
            EndReason::MonitorLost => "aborted: monitor lost",
            EndReason::Diverged => "aborted: plant state diverged",
            EndReason::Stopped => "aborted: stopped",
            EndReason::ControllerFault => "aborted: the controller sent a non-finite or out-of-range torque",
            EndReason::NoCommand => "aborted: no command received from the controller",
            EndReason::SecondPlant => "aborted: a second plant joined the bench",
            EndReason::SecondController => "aborted: a second controller joined the bench",
            EndReason::SecondMonitor => "aborted: a second monitor joined the bench",
            EndReason::NoAnswer => {
                "aborted: the controller stopped answering (10 s for an answer in lockstep; in real time 2 s, or the reconnect window, without a command)"
            }
            EndReason::ControllerJointCount => {
                "aborted: the controller sent a command for another number of joints than the arm has"
            }
            EndReason::IntegrationFailed => {
                "aborted: the emulator's integration failed (the arm's state was not finite after a substep that \
                 smaller steps integrate): raise timing.substeps"
            }
            EndReason::ForgedSample => {
                "aborted: the controller answered a sample the plant never sent (a forged sample on the bench's keys; \
                 the secure profile keeps forgers out)"
            }
        }
    }

    /// The trial ran to its end (a stop asked for by the user is an end too).
    pub fn is_normal(self) -> bool {
        matches!(self, EndReason::Complete | EndReason::Stopped)
    }

    /// An end the plant's board decided (a faulty command, a divergence): the trial's
    /// last tick is the one after it (docs/timing.md, the end rules).
    pub fn is_board_end(self) -> bool {
        matches!(
            self,
            EndReason::ControllerFault
                | EndReason::ControllerJointCount
                | EndReason::Diverged
                | EndReason::IntegrationFailed
        )
    }
}

impl Validate for RunEvent {
    fn validate(&self) -> Result<(), WireError> {
        Ok(())
    }
}

/// Why a payload was dropped.
#[derive(Debug, thiserror::Error, PartialEq)]
pub enum WireError {
    #[error("payload of {0} bytes exceeds the limit")]
    Oversized(usize),
    #[error("payload does not decode: {0}")]
    Decode(String),
    #[error("{0} trailing bytes after the message")]
    Trailing(usize),
    #[error("value out of range: {0}")]
    OutOfRange(&'static str),
    #[error("payload of {0} bytes is shorter than a frame")]
    Truncated(usize),
    #[error("checksum mismatch (corrupt, truncated or of another message type)")]
    Checksum,
    #[error(
        "a frame of wire protocol 1 (two joints, without their count): this bench speaks protocol {PROTOCOL} (docs/protocol.md)"
    )]
    OldProtocol,
    #[error("{0} of different joint counts in one message")]
    JointCounts(&'static str),
}

/// Range checks a decoded message must pass before it reaches the loop.
pub trait Validate {
    fn validate(&self) -> Result<(), WireError>;
}

fn finite(xs: &[f64], what: &'static str) -> Result<(), WireError> {
    if xs.iter().all(|x| x.is_finite()) { Ok(()) } else { Err(WireError::OutOfRange(what)) }
}

/// Every array of a message is one value per joint of one arm: 1 to MAX_JOINTS, and
/// all of the same length.
fn same_joints(lens: &[usize], what: &'static str) -> Result<(), WireError> {
    match lens.split_first() {
        Some((0, _)) => Err(WireError::OutOfRange(what)),
        Some((&n, rest)) if rest.iter().all(|&m| m == n) => Ok(()),
        _ => Err(WireError::JointCounts(what)),
    }
}

impl Sample {
    /// The joints this sample is of.
    pub fn joints(&self) -> usize {
        self.counts.len()
    }
}

impl Validate for Sample {
    fn validate(&self) -> Result<(), WireError> {
        if let Some(e) = &self.exact {
            same_joints(&[self.counts.len(), e.q_rad.len(), e.dq_rad_s.len()], "sample arrays")?;
            finite(&e.q_rad, "sample q")?;
            finite(&e.dq_rad_s, "sample dq")?;
        }
        same_joints(&[self.counts.len()], "sample counts")
    }
}

impl Validate for Command {
    fn validate(&self) -> Result<(), WireError> {
        same_joints(&[self.tau_nm.len()], "command torques")?;
        finite(&self.tau_nm, "command torque")?;
        if self.tau_nm.iter().any(|t| t.abs() > MAX_COMMAND_NM) {
            return Err(WireError::OutOfRange("command torque magnitude"));
        }
        Ok(())
    }
}

impl Validate for Effort {
    fn validate(&self) -> Result<(), WireError> {
        same_joints(&[self.tau_nm.len()], "effort torques")?;
        finite(&self.tau_nm, "effort torque")
    }
}

impl Validate for PlantStatus {
    fn validate(&self) -> Result<(), WireError> {
        same_joints(&[self.q_rad.len(), self.dq_rad_s.len(), self.tau_applied_nm.len()], "status arrays")?;
        finite(&self.q_rad, "status q")?;
        finite(&self.dq_rad_s, "status dq")?;
        finite(&self.tau_applied_nm, "status torque")
    }
}

impl Validate for ControllerTrace {
    fn validate(&self) -> Result<(), WireError> {
        let all = [self.dq_measured_rad_s, self.qd_dot_rad_s, self.error_rad_s, self.z_rad, self.tau_nm];
        same_joints(&all.map(|xs| xs.len()), "trace arrays")?;
        for xs in all {
            finite(&xs, "trace value")?;
        }
        Ok(())
    }
}

/// Angle of an encoder counter value (rad): the controller's side of the encoder.
pub fn counts_to_rad(counts: i32, counts_per_rev: i64) -> f64 {
    f64::from(counts) * std::f64::consts::TAU / counts_per_rev as f64
}

/// CRC-32 over the protocol version, the message's tag and the body.
fn checksum(tag: u8, body: &[u8]) -> u32 {
    let mut h = crc32fast::Hasher::new();
    h.update(&[PROTOCOL, tag]);
    h.update(body);
    h.finalize()
}

/// Protocol 1's checksum: the tag and the body, no version.
fn checksum_v1(tag: u8, body: &[u8]) -> u32 {
    let mut h = crc32fast::Hasher::new();
    h.update(&[tag]);
    h.update(body);
    h.finalize()
}

/// Encodes a message: postcard body, then its checksum. Serializing these plain
/// structs into a Vec cannot fail.
pub fn encode<T: Message>(msg: &T) -> Vec<u8> {
    let mut bytes = postcard::to_stdvec(msg).unwrap_or_default();
    let crc = checksum(T::TAG, &bytes);
    bytes.extend_from_slice(&crc.to_le_bytes());
    bytes
}

/// Decodes exactly one well-formed frame of `T`, without the range checks: for the
/// receiver that must know what a faulty message was about (the plant, which puts the
/// arm in the safe state on a non-finite torque instead of waiting for its watchdog).
pub fn decode_unvalidated<T: Message>(bytes: &[u8]) -> Result<T, WireError> {
    if bytes.len() > MAX_PAYLOAD_BYTES {
        return Err(WireError::Oversized(bytes.len()));
    }
    let Some(split) = bytes.len().checked_sub(CRC_BYTES) else {
        return Err(WireError::Truncated(bytes.len()));
    };
    let (body, crc) = bytes.split_at(split);
    if crc != checksum(T::TAG, body).to_le_bytes() {
        if crc == checksum_v1(T::TAG, body).to_le_bytes() {
            return Err(WireError::OldProtocol);
        }
        return Err(WireError::Checksum);
    }
    let (msg, rest): (T, &[u8]) = postcard::take_from_bytes(body).map_err(|e| WireError::Decode(e.to_string()))?;
    if !rest.is_empty() {
        return Err(WireError::Trailing(rest.len()));
    }
    Ok(msg)
}

/// Frames raw `body` bytes as a message of type `T` (a valid checksum over whatever
/// they are): for tests and fuzzing, which must reach the decoder behind the checksum.
pub fn seal<T: Message>(body: &[u8]) -> Vec<u8> {
    let mut bytes = body.to_vec();
    bytes.extend_from_slice(&checksum(T::TAG, body).to_le_bytes());
    bytes
}

/// The property every decoder holds on any input (the proptests and the fuzz targets):
/// no panic, and whatever decodes is valid and survives a round trip. The first byte
/// says what the rest is: odd, a body that gets a valid checksum ([`seal`]), so that
/// postcard and the range checks see arbitrary bytes; even, a whole frame.
pub fn check_decoder<T: Message + PartialEq + std::fmt::Debug>(data: &[u8]) {
    let frame = match data.split_first() {
        Some((mode, rest)) if mode & 1 == 1 => seal::<T>(rest),
        Some((_, rest)) => rest.to_vec(),
        None => Vec::new(),
    };
    if let Ok(msg) = decode::<T>(&frame) {
        assert!(msg.validate().is_ok(), "{msg:?} decoded but is not valid");
        assert_eq!(decode::<T>(&encode(&msg)).as_ref(), Ok(&msg), "round trip");
    }
}

/// Decodes exactly one valid message from `bytes`.
pub fn decode<T: Message>(bytes: &[u8]) -> Result<T, WireError> {
    let msg = decode_unvalidated::<T>(bytes)?;
    msg.validate()?;
    Ok(msg)
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    fn sample() -> Sample {
        // counts of q = 1 rad on the default encoders, a 10-s trial's last tick
        Sample { seq: 4000, tick: 4000, counts: [162_975, -104_308].into(), exact: None }
    }

    fn command() -> Command {
        Command { seq: 4000, tick: 4000, tau_nm: [-123.456789, 14.9].into() }
    }

    #[test]
    fn loop_payloads_are_small() {
        let (s, c) = (encode(&sample()).len(), encode(&command()).len());
        println!(
            "sample {s} B (max {}), command {c} B (max {})",
            Sample::POSTCARD_MAX_SIZE,
            Command::POSTCARD_MAX_SIZE
        );
        // protocol 2 adds one length byte to each: 16 and 25 bytes for the paper's arm
        assert!(s <= 16 && c <= 25, "sample {s} B, command {c} B");
    }

    /// A frame of protocol 1 (two joints, no lengths, the checksum without the version)
    /// is refused as such; a frame of another joint count decodes, for the receiver to
    /// refuse against its arm; an empty or inconsistent one does not.
    #[test]
    fn old_frames_are_refused_by_name_and_joint_counts_checked() {
        let v1_body = postcard::to_stdvec(&(7u32, 7u32, [12.5f64, -0.75f64])).unwrap();
        let mut v1 = v1_body.clone();
        v1.extend_from_slice(&checksum_v1(Command::TAG, &v1_body).to_le_bytes());
        assert_eq!(decode::<Command>(&v1), Err(WireError::OldProtocol));
        assert!(WireError::OldProtocol.to_string().contains("protocol 1"));
        let seven = Command { seq: 1, tick: 1, tau_nm: [1.0; 7].into() };
        assert_eq!(decode::<Command>(&encode(&seven)).unwrap().tau_nm.len(), 7);
        let none = Command { seq: 1, tick: 1, tau_nm: crate::joints::Joints::default() };
        assert!(decode::<Command>(&encode(&none)).is_err());
        let mixed = PlantStatus {
            tick: 1,
            q_rad: [0.0; 7].into(),
            dq_rad_s: [0.0; 2].into(),
            tau_applied_nm: [0.0; 7].into(),
            flags: 0,
            saturated: 0,
            lateness_ns: 0,
            rtt_ns: 0,
            injected_ns: 0,
            command_tick: 0,
            last_effect_tick: 0,
        };
        assert_eq!(decode::<PlantStatus>(&encode(&mixed)), Err(WireError::JointCounts("status arrays")));
    }

    #[test]
    fn round_trip() {
        assert_eq!(decode::<Sample>(&encode(&sample())).unwrap(), sample());
        assert_eq!(decode::<Command>(&encode(&command())).unwrap(), command());
    }

    #[test]
    fn non_finite_and_huge_torques_are_rejected() {
        for bad in [f64::NAN, f64::INFINITY, -f64::INFINITY, 2.0 * MAX_COMMAND_NM] {
            let c = Command { tau_nm: [1.0, bad].into(), ..command() };
            assert!(matches!(decode::<Command>(&encode(&c)), Err(WireError::OutOfRange(_))));
            // the frame itself is sound: the plant can tell which tick was faulty
            assert_eq!(decode_unvalidated::<Command>(&encode(&c)).map(|c| c.tick), Ok(4000));
        }
    }

    #[test]
    fn truncated_and_trailing_are_rejected() {
        let bytes = encode(&command());
        for n in 0..bytes.len() {
            assert!(decode::<Command>(&bytes[..n]).is_err(), "prefix of {n} bytes decoded");
        }
        let mut long = bytes.clone();
        long.push(0);
        assert_eq!(decode::<Command>(&long), Err(WireError::Checksum));
        // a body with a byte too many under a valid checksum
        let mut body = postcard::to_stdvec(&command()).unwrap();
        body.push(0);
        let crc = checksum(Command::TAG, &body);
        body.extend_from_slice(&crc.to_le_bytes());
        assert_eq!(decode::<Command>(&body), Err(WireError::Trailing(1)));
        assert_eq!(decode::<Command>(&[0; MAX_PAYLOAD_BYTES + 1]), Err(WireError::Oversized(MAX_PAYLOAD_BYTES + 1)));
    }

    /// CRC-32 detects every single-bit error: no flipped copy of a frame decodes.
    #[test]
    fn every_single_bit_flip_is_rejected() {
        for bytes in [encode(&sample()), encode(&command()), encode(&Control::Stop)] {
            for bit in 0..bytes.len() * 8 {
                let mut b = bytes.clone();
                b[bit / 8] ^= 1 << (bit % 8);
                assert!(decode::<Sample>(&b).is_err() && decode::<Command>(&b).is_err(), "bit {bit} of {bytes:?}");
                assert!(decode::<Control>(&b).is_err(), "bit {bit} of {bytes:?}");
            }
        }
    }

    /// A frame of one type never decodes as another, whatever the bodies' shapes.
    #[test]
    fn a_frame_decodes_only_as_its_own_type() {
        let sample = encode(&sample());
        let stop = encode(&Control::Stop);
        let started = encode(&RunEvent::Started { ticks: 4000 });
        assert!(decode::<Command>(&sample).is_err() && decode::<PlantStatus>(&sample).is_err());
        assert!(decode::<RunEvent>(&stop).is_err() && decode::<Sample>(&stop).is_err());
        assert!(decode::<Control>(&started).is_err());
        assert_eq!(decode::<Control>(&stop), Ok(Control::Stop));
    }

    fn any_of_every_decoder(bytes: &[u8]) -> bool {
        if let Ok(c) = decode::<Command>(bytes) {
            assert!(c.tau_nm.iter().all(|t| t.is_finite()));
        }
        [
            decode::<Sample>(bytes).is_ok(),
            decode::<Command>(bytes).is_ok(),
            decode::<PlantStatus>(bytes).is_ok(),
            decode::<ControllerTrace>(bytes).is_ok(),
            decode::<RunEvent>(bytes).is_ok(),
            decode::<Control>(bytes).is_ok(),
            decode::<LiveMetrics>(bytes).is_ok(),
            decode::<BoardInput>(bytes).is_ok(),
        ]
        .iter()
        .any(|ok| *ok)
    }

    #[test]
    fn tags_are_distinct() {
        let tags = [
            Sample::TAG,
            Command::TAG,
            PlantStatus::TAG,
            ControllerTrace::TAG,
            RunEvent::TAG,
            Control::TAG,
            LiveMetrics::TAG,
            BoardInput::TAG,
            Effort::TAG,
        ];
        let set: std::collections::HashSet<u8> = tags.into_iter().collect();
        assert_eq!(set.len(), tags.len(), "{tags:?}");
    }

    fn hex(bytes: &[u8]) -> String {
        bytes.iter().map(|b| format!("{b:02x}")).collect::<Vec<_>>().join(" ")
    }

    /// The example frames of docs/protocol.md are what the bench sends.
    #[test]
    fn the_documented_frames_are_the_real_ones() {
        let doc = include_str!("../../docs/protocol.md");
        let sample = Sample { seq: 7, tick: 7, counts: [1234, -567].into(), exact: None };
        let command = Command { seq: 7, tick: 7, tau_nm: [12.5, -0.75].into() };
        for frame in [
            hex(&encode(&sample)),
            hex(&encode(&command)),
            hex(&encode(&RunEvent::Started { ticks: 4000 })),
            hex(&encode(&Control::Stop)),
            hex(&encode(&Control::Start)),
        ] {
            assert!(doc.contains(&frame), "docs/protocol.md lacks the frame {frame}");
        }
        assert_eq!(hex(&encode(&sample)), "07 07 02 a4 13 ed 08 00 48 32 46 dc");
    }

    proptest! {
        #[test]
        fn arbitrary_bytes_never_panic_and_never_decode(bytes in proptest::collection::vec(any::<u8>(), 0..600)) {
            // a random payload passes a 32-bit checksum with probability 2^-32
            prop_assert!(!any_of_every_decoder(&bytes));
        }

        #[test]
        fn every_decoder_holds_its_property_on_sealed_bodies(body in proptest::collection::vec(any::<u8>(), 0..96)) {
            let sealed: Vec<u8> = std::iter::once(1).chain(body.iter().copied()).collect();
            check_decoder::<Sample>(&sealed);
            check_decoder::<Command>(&sealed);
            check_decoder::<PlantStatus>(&sealed);
            check_decoder::<ControllerTrace>(&sealed);
            check_decoder::<RunEvent>(&sealed);
            check_decoder::<Control>(&sealed);
            check_decoder::<LiveMetrics>(&sealed);
            check_decoder::<BoardInput>(&sealed);
        }

        #[test]
        fn corrupted_frames_never_decode(seq in any::<u32>(), tick in any::<u32>(), tau in any::<[f64; 2]>(),
                                         flips in proptest::collection::vec((any::<usize>(), 0u8..8), 1..4)) {
            let mut bytes = encode(&Command { seq, tick, tau_nm: tau.into() });
            let n = bytes.len();
            let mut flipped = std::collections::HashSet::new();
            for (i, bit) in flips {
                if flipped.insert((i % n, bit)) {
                    bytes[i % n] ^= 1 << bit;
                }
            }
            // CRC-32 detects every error of up to 3 bits in frames this short
            prop_assert!(!any_of_every_decoder(&bytes));
        }
    }
}
