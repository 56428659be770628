//! The scenario: everything a run needs, read from TOML. Defaults reproduce the paper.
//!
//! Every section rejects unknown keys; [`Scenario::validate`] names the field and the
//! allowed range of any bad value, before any process starts.

use crate::arm::ArmParams;
use crate::joints::Joints;
use crate::time::{Nanos, PAPER_TICK_NS, TickGrid};
use serde::{Deserialize, Serialize};
use std::path::{Path, PathBuf};

mod arm_section;
pub use arm_section::{
    ArmSection, MotionKind, MotionSection, URDF_ENCODER_COUNTS, URDF_START_CLEARANCE, gain_rule_bandwidth_rad_s,
};

/// The three velocity controllers of section 3.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize, clap::ValueEnum)]
#[serde(rename_all = "kebab-case")]
pub enum Law {
    /// Inverse dynamics, eqs. (13)-(14).
    InverseDynamics,
    /// PD control with compensation, eqs. (15)-(16).
    PdCompensation,
    /// PD+ control, eqs. (18)-(19).
    PdPlus,
}

impl Law {
    pub const ALL: [Law; 3] = [Law::InverseDynamics, Law::PdCompensation, Law::PdPlus];

    pub fn name(self) -> &'static str {
        match self {
            Law::InverseDynamics => "inverse-dynamics",
            Law::PdCompensation => "pd-compensation",
            Law::PdPlus => "pd-plus",
        }
    }

    /// The paper's gains (Kv, Ki), diagonal: section 4.2 for inverse dynamics,
    /// eqs. (25)-(26) for PD with compensation and PD+ (section 4.4 reuses them).
    pub fn paper_gains(self) -> Gains {
        match self {
            Law::InverseDynamics => Gains { kv: [63.25, 141.42].into(), ki: [1000.0, 5000.0].into() },
            Law::PdCompensation | Law::PdPlus => Gains { kv: [63.25, 15.0].into(), ki: [1000.0, 1000.0].into() },
        }
    }
}

impl std::fmt::Display for Law {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.name())
    }
}

/// Diagonal gain matrices Kv, Ki (units depend on the law: 1/s and 1/s^2 for inverse
/// dynamics, N m s/rad and N m/rad for the other two).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Gains {
    pub kv: Joints<f64>,
    pub ki: Joints<f64>,
}

/// How the controller gets joint velocity.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, clap::ValueEnum)]
#[serde(rename_all = "kebab-case")]
pub enum VelocitySource {
    /// Backward difference of encoder positions, as in the paper's experiments (section 4.5).
    BackwardDifference,
    /// The plant's exact velocity (validation only: no real board has it).
    Exact,
}

/// Arithmetic of the controller (the TMS320C31 computed in single precision).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, clap::ValueEnum)]
#[serde(rename_all = "kebab-case")]
pub enum Arith {
    F64,
    F32,
}

/// When a command takes effect once it has arrived (docs/timing.md, step 4).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, clap::ValueEnum)]
#[serde(rename_all = "kebab-case")]
pub enum Actuation {
    /// At the first tick boundary at or after arrival (the DSP's quantised timing).
    NextTick,
    /// At the first integration substep boundary at or after arrival.
    OnArrival,
}

/// What ends the watchdog's safe state.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, clap::ValueEnum)]
#[serde(rename_all = "kebab-case")]
pub enum Rearm {
    /// A fresh command taking effect re-arms the actuators.
    FreshCommand,
    /// The safe state lasts until the end of the run.
    Never,
}

/// Which clock drives simulated time.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, clap::ValueEnum)]
#[serde(rename_all = "kebab-case")]
pub enum ClockMode {
    /// Virtual time: as fast as messages go, injected delays only, bit-reproducible.
    Lockstep,
    /// Wall clock on absolute deadlines; delays are transport plus injected.
    Realtime,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct ControllerSection {
    pub law: Law,
    /// Kv diagonal; default: the paper's for the chosen law (a URDF arm: the rule of
    /// [`Scenario::gains`]).
    pub kv: Option<Joints<f64>>,
    /// Ki diagonal; default as Kv.
    pub ki: Option<Joints<f64>>,
    pub velocity: VelocitySource,
    pub arith: Arith,
    /// Relative error of the controller's model per arm parameter (0.1 = 10 % high);
    /// a parameter not given has none (not the arm's value, as a plain `ArmParams`
    /// table would default it).
    #[serde(deserialize_with = "relative_errors")]
    pub model_error: ArmParams,
}

/// `[controller.model_error]`: the parameters given, every other one 0 (no error).
fn relative_errors<'de, D: serde::Deserializer<'de>>(d: D) -> Result<ArmParams, D::Error> {
    use serde::de::Error;
    let given = std::collections::BTreeMap::<String, f64>::deserialize(d)?;
    let mut e = ArmParams::ZERO;
    for (name, x) in given {
        let unknown = || {
            let names: Vec<&str> = ArmParams::ZERO.fields().iter().map(|(n, _)| *n).collect();
            D::Error::custom(format!("unknown field `{name}`, expected one of {}", names.join(", ")))
        };
        *e.field_mut(&name).ok_or_else(unknown)? = x;
    }
    Ok(e)
}

impl Default for ControllerSection {
    fn default() -> Self {
        ControllerSection {
            law: Law::PdCompensation,
            kv: None,
            ki: None,
            velocity: VelocitySource::BackwardDifference,
            arith: Arith::F64,
            model_error: ArmParams::ZERO,
        }
    }
}

/// Unmodelled friction of the plant (a disturbance to every controller).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct FrictionSection {
    /// Coulomb friction level per joint (N m); 0 turns it off. Default (7.17, 1.734),
    /// identified for this arm in the literature (Reyes and Kelly 2001).
    /// A URDF arm: each joint's `<dynamics friction>`.
    pub coulomb_nm: Joints<f64>,
    /// Static (breakaway) friction per joint (N m), at least the Coulomb level: a joint
    /// at rest moves once the torque on it exceeds this, and the friction of a sliding
    /// joint falls from it to the Coulomb level along a Stribeck curve,
    /// fc + (fs - fc) exp(-(v / vs)^2). None: no stiction (fs = fc).
    pub static_nm: Option<Joints<f64>>,
    /// Stribeck velocity vs (rad/s) of that curve.
    pub stribeck_rad_s: f64,
}

/// Stribeck velocity used when a scenario sets a static friction level but no velocity
/// (rad/s): the breakaway excess is gone at a few hundredths of a rad/s, a typical
/// order for direct-drive joints (an assumption, not a measurement of the paper's arm).
pub const DEFAULT_STRIBECK_RAD_S: f64 = 0.05;

impl Default for FrictionSection {
    fn default() -> Self {
        FrictionSection { coulomb_nm: Joints::default(), static_nm: None, stribeck_rad_s: DEFAULT_STRIBECK_RAD_S }
    }
}

/// Coulomb friction levels of the arm's joints (N m), Reyes and Kelly (2001).
pub const DEFAULT_COULOMB_NM: [f64; 2] = [7.17, 1.734];

/// Encoder resolution (counts/rev). Not in the paper: the values of the same CICESE
/// arm's encoders as given by Kelly, Santibanez and Loria, "Control of Robot
/// Manipulators in Joint Space" (2005), ch. 5: 1 024 000 (shoulder), 655 360 (elbow).
/// Treat them as a literature assumption.
pub const DEFAULT_ENCODER_COUNTS: [i64; 2] = [1_024_000, 655_360];

#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct SensorSection {
    /// Counts per revolution per joint; all 0 turns quantization off. Default: the
    /// paper's arm's ([`DEFAULT_ENCODER_COUNTS`]); a URDF arm's, [`URDF_ENCODER_COUNTS`].
    pub encoder_counts: Joints<i64>,
}

impl SensorSection {
    /// Counts per revolution, or None when quantization is off (all zero).
    pub fn quantized(&self) -> Option<Joints<i64>> {
        self.encoder_counts.iter().any(|n| *n != 0).then_some(self.encoder_counts)
    }
}

/// Motor capabilities: 200 N m and 15 N m (section 4).
pub const PAPER_TORQUE_LIMIT_NM: [f64; 2] = [200.0, 15.0];

#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct ActuatorSection {
    /// Torque saturation per joint (N m). A URDF arm: each joint's `<limit effort>`.
    pub torque_limit_nm: Joints<f64>,
    /// DAC resolution in bits over +-limit; 0 = no DAC quantization.
    pub dac_bits: u32,
}

/// RK4 substeps per tick (assumption: 0.25 ms steps resolve the arm's dynamics).
pub const DEFAULT_SUBSTEPS: u32 = 10;
/// Watchdog: ticks without a fresh command before the safe state (assumption).
pub const DEFAULT_WATCHDOG_TICKS: u32 = 4;

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct TimingSection {
    /// Sampling period h (ns). Paper: 2.5 ms.
    pub tick_ns: u64,
    /// RK4 substeps per tick; must divide `tick_ns`.
    pub substeps: u32,
    /// Controller compute time c (us), in virtual time.
    pub compute_time_us: f64,
    /// Extra command delay of K whole ticks.
    pub delay_ticks: u32,
    pub actuation: Actuation,
    /// Ticks without a fresh command before the safe state; 0 disables the watchdog.
    pub watchdog_ticks: u32,
    pub rearm: Rearm,
    /// Lockstep: let answers be in flight while the plant integrates, where the virtual
    /// delay allows (same results; off = one full round trip per tick, for measuring).
    pub lockstep_pipeline: bool,
    /// Real time: how long a role waits for a lost peer (its liveliness token gone) to
    /// come back before it gives up (ms). 0: the plant ends the trial once the arm is
    /// safe, the others leave at once. Above 0, the plant puts the arm in the safe state
    /// at once and keeps ticking; a controller that comes back re-arms it by the
    /// `rearm` policy (a restarted controller, a Zenoh router restarted).
    pub reconnect_ms: u32,
}

impl Default for TimingSection {
    fn default() -> Self {
        TimingSection {
            tick_ns: PAPER_TICK_NS,
            substeps: DEFAULT_SUBSTEPS,
            compute_time_us: 0.0,
            delay_ticks: 0,
            actuation: Actuation::NextTick,
            watchdog_ticks: DEFAULT_WATCHDOG_TICKS,
            rearm: Rearm::FreshCommand,
            lockstep_pipeline: true,
            reconnect_ms: 0,
        }
    }
}

impl TimingSection {
    pub fn grid(&self) -> TickGrid {
        TickGrid { period_ns: self.tick_ns, substeps: self.substeps }
    }

    /// c in integer nanoseconds.
    pub fn compute_time_ns(&self) -> Nanos {
        (self.compute_time_us * 1e3).round() as Nanos
    }

    /// [`TimingSection::reconnect_ms`] in ticks (rounded up).
    pub fn reconnect_ticks(&self) -> u64 {
        (u64::from(self.reconnect_ms) * 1_000_000).div_ceil(self.tick_ns)
    }

    /// [`TimingSection::reconnect_ms`] as a duration.
    pub fn reconnect(&self) -> std::time::Duration {
        std::time::Duration::from_millis(u64::from(self.reconnect_ms))
    }

    /// Fixed part of the command's delay, K h + c (ns).
    pub fn command_latency_ns(&self) -> Nanos {
        u64::from(self.delay_ticks) * self.tick_ns + self.compute_time_ns()
    }
}

/// The arm's state at t = 0. Default: at rest, hanging (q = 0), which with qd'(0) = 0
/// starts every trial with zero velocity error.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct InitialSection {
    pub q_rad: Joints<f64>,
    pub dq_rad_s: Joints<f64>,
}

/// One link's impairment in netem's words (see [`crate::impair::LinkSpec::parse`]).
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct LinkSection {
    /// e.g. "delay 1ms 0.5ms distribution normal loss 1%"; empty = ideal link.
    pub netem: String,
}

impl LinkSection {
    pub fn spec(&self) -> Result<crate::impair::LinkSpec, crate::impair::SpecError> {
        crate::impair::LinkSpec::parse(&self.netem)
    }
}

/// The links of the loop. Default: ideal (no delay, no loss).
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct LinksSection {
    /// Plant -> controller (samples).
    pub sensor: LinkSection,
    /// Controller -> plant (commands).
    pub command: LinkSection,
    /// The controller's compute time on top of `timing.compute_time_us` (delay words only).
    pub compute: LinkSection,
}

pub use crate::trajectory::PAPER_DURATION_S;

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default = "Scenario::unresolved", deny_unknown_fields)]
pub struct Scenario {
    /// Trial duration T (s).
    pub duration_s: f64,
    pub seed: u64,
    pub clock: ClockMode,
    pub controller: ControllerSection,
    /// The arm: the paper's (its parameters, Table 1) or a URDF file's.
    pub arm: ArmSection,
    /// The desired motion: eq. (21) for the paper's arm, sinusoids for a URDF arm.
    pub motion: MotionSection,
    pub friction: FrictionSection,
    pub sensor: SensorSection,
    pub actuator: ActuatorSection,
    pub timing: TimingSection,
    pub initial: InitialSection,
    pub link: LinksSection,
    /// A ROS 2 node is the controller (docs/ros2.md); absent in every other scenario.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub ros2: Option<crate::ros2::Ros2Section>,
}

impl Default for Scenario {
    /// The paper's scenario, every per-joint value filled in.
    fn default() -> Self {
        let mut s = Scenario::unresolved();
        s.resolve(None).unwrap_or_else(|e| unreachable!("the paper's scenario resolves: {e}"));
        s
    }
}

impl Scenario {
    /// A digest of the resolved scenario (16 hex digits), which every role of a bench
    /// must share: the whole scenario as JSON, a URDF arm's file by its text rather than
    /// its path (the same file lies elsewhere on another host). FNV-1a 64
    /// ([`crate::digest`]): roles on different hosts compare it.
    pub fn digest(&self) -> String {
        let mut s = self.clone();
        let text = self.arm.urdf_text().ok().flatten();
        let urdf = s.arm.urdf.take().map(|path| match &text {
            Some(t) => t.as_bytes().to_vec(),
            None => path.display().to_string().into_bytes(),
        });
        s.arm.urdf = urdf.as_ref().map(|_| std::path::PathBuf::from("urdf"));
        let json = serde_json::to_vec(&s).unwrap_or_default();
        format!("{:016x}", crate::digest::fnv1a_64(json.iter().chain(urdf.iter().flatten())))
    }

    /// The `[controller]` section of scenario TOML `text` alone (the default section if it
    /// has none), the rest of the file unread: for a section laid over another scenario.
    pub fn controller_from_toml(text: &str) -> Result<ControllerSection, ScenarioError> {
        let table: toml::Table = toml::from_str(text).map_err(|e| ScenarioError::invalid("scenario", e.to_string()))?;
        match table.get("controller") {
            None => Ok(ControllerSection::default()),
            Some(c) => {
                c.clone().try_into().map_err(|e: toml::de::Error| ScenarioError::invalid("controller", e.to_string()))
            }
        }
    }

    /// The defaults before the arm fills in its per-joint values (empty arrays).
    pub fn unresolved() -> Self {
        Scenario {
            duration_s: PAPER_DURATION_S,
            seed: 0,
            clock: ClockMode::Realtime,
            controller: ControllerSection::default(),
            arm: ArmSection::default(),
            motion: MotionSection::default(),
            friction: FrictionSection::default(),
            sensor: SensorSection::default(),
            actuator: ActuatorSection::default(),
            timing: TimingSection::default(),
            initial: InitialSection::default(),
            link: LinksSection::default(),
            ros2: None,
        }
    }
}

/// A scenario value outside its allowed range, or a file that does not parse.
#[derive(Debug, thiserror::Error)]
pub enum ScenarioError {
    #[error("scenario field `{field}`: {message}")]
    Invalid { field: String, message: String },
    #[error("scenario file {path}: {message}")]
    Parse { path: String, message: String },
    /// (`cause`, not a `source`: the message carries it, and a chain printed with `{:#}`
    /// would say it twice)
    #[error("scenario file {path}: {cause}")]
    Io { path: String, cause: std::io::Error },
    /// A command-line value outside the scenario (e.g. `--bench-id`).
    #[error("--{flag}: {message}")]
    Flag { flag: String, message: String },
}

impl ScenarioError {
    fn invalid(field: impl Into<String>, message: impl Into<String>) -> Self {
        ScenarioError::Invalid { field: field.into(), message: message.into() }
    }
}

/// Longest trial accepted (s): one day.
pub const MAX_DURATION_S: f64 = 86_400.0;
/// Most ticks N = T / h of a trial: a day at 1 kHz fits; the tick count, the monitor's
/// per-tick bookkeeping and the recording stay bounded (a u32 tick would wrap at 2^32).
pub const MAX_TICKS: f64 = 100_000_000.0;
/// Shortest and longest tick accepted (ns): 10 us to 1 s.
pub const TICK_NS_RANGE: std::ops::RangeInclusive<u64> = 10_000..=1_000_000_000;
/// The largest scenario file the bench reads (a scenario is a few kB; a URDF travels
/// in its own file).
pub const MAX_SCENARIO_BYTES: u64 = 1 << 20;

/// Substeps per tick accepted.
pub const SUBSTEPS_RANGE: std::ops::RangeInclusive<u32> = 1..=1000;
/// Largest compute time accepted (us): 1 s.
pub const MAX_COMPUTE_TIME_US: f64 = 1e6;
/// Largest extra delay accepted (ticks).
pub const MAX_DELAY_TICKS: u32 = 10_000;
/// The largest `timing.watchdog_ticks` (the least is 1: a watchdog that never trips
/// would hold a hung controller's last torque to the end of the trial).
pub const MAX_WATCHDOG_TICKS: u32 = 10_000;

/// Longest wait for a lost peer (ms): ten minutes.
pub const MAX_RECONNECT_MS: u32 = 600_000;
/// Largest encoder resolution accepted (counts/rev) so that counts fit an i32 for 1000 rev.
pub const MAX_ENCODER_COUNTS: i64 = 2_000_000;

fn finite_in(field: &str, x: f64, lo: f64, hi: f64, what: &str) -> Result<(), ScenarioError> {
    if x.is_finite() && x >= lo && x <= hi {
        Ok(())
    } else {
        Err(ScenarioError::invalid(field, format!("must be {what}, got {x}")))
    }
}

impl Scenario {
    /// A scenario from its TOML text; `path` names the file (and the folder a relative
    /// `arm.urdf` is found in). Every per-joint array is then filled in from the arm, or
    /// checked to have one value per joint.
    pub fn from_toml_str(text: &str, path: &str) -> Result<Scenario, ScenarioError> {
        Self::from_toml_str_with(text, path, &|_| {})
    }

    /// [`Scenario::from_toml_str`] with `before` applied to the parsed scenario before it
    /// is resolved: an override the default trial's fit must see (a flag's friction).
    pub fn from_toml_str_with(
        text: &str,
        path: &str,
        before: &dyn Fn(&mut Scenario),
    ) -> Result<Scenario, ScenarioError> {
        let parse = |message: String| ScenarioError::Parse { path: path.into(), message };
        let mut s: Scenario = toml::from_str(text).map_err(|e| parse(e.to_string()))?;
        before(&mut s);
        s.resolve(Path::new(path).parent())?;
        Ok(s)
    }

    /// The scenario with `arm` as its arm (`--arm`): `paper`, or a URDF file (a path
    /// relative to the working directory), every per-joint value the new arm's default.
    pub fn with_arm(&self, arm: &str, chain: Option<(String, String)>) -> Result<Scenario, ScenarioError> {
        self.with_arm_and(arm, chain, &|_| {})
    }

    /// [`Scenario::with_arm`] with `before` applied once the arm's defaults are cleared,
    /// before the scenario is resolved (see [`Scenario::from_toml_str_with`]).
    pub fn with_arm_and(
        &self,
        arm: &str,
        chain: Option<(String, String)>,
        before: &dyn Fn(&mut Scenario),
    ) -> Result<Scenario, ScenarioError> {
        let mut s = self.clone();
        s.arm = ArmSection::default();
        if arm != crate::robot::PAPER_ARM {
            s.arm.urdf = Some(PathBuf::from(arm));
            s.arm.chain = chain;
            s.arm.params.g_m_s2 = crate::robot::STANDARD_GRAVITY_M_S2;
        }
        s.motion = MotionSection::default();
        s.friction.coulomb_nm = Joints::default();
        s.friction.static_nm = None;
        s.sensor.encoder_counts = Joints::default();
        s.actuator.torque_limit_nm = Joints::default();
        s.initial = InitialSection::default();
        (s.controller.kv, s.controller.ki) = (None, None);
        before(&mut s);
        s.resolve(Some(Path::new(".")))?;
        Ok(s)
    }

    /// The number of joints n of the arm.
    pub fn joints(&self) -> usize {
        self.arm.joints()
    }

    /// The gains in force: the scenario's where given; else the paper's for the paper's
    /// arm, and for a URDF arm the stated rule ([`arm_section::default_gains`]).
    pub fn gains(&self) -> Gains {
        let c = &self.controller;
        let default = if self.arm.urdf.is_none() {
            c.law.paper_gains()
        } else {
            arm_section::default_gains(c.law, self.timing.tick_ns, &self.arm.pd_inertia_kgm2())
        };
        Gains { kv: c.kv.unwrap_or(default.kv), ki: c.ki.unwrap_or(default.ki) }
    }

    /// The desired motion of the trial.
    pub fn desired(&self) -> crate::trajectory::Motion {
        self.motion.motion()
    }

    pub fn from_file(path: &Path) -> Result<Scenario, ScenarioError> {
        Self::from_file_with(path, &|_| {})
    }

    /// [`Scenario::from_file`] with `before` (see [`Scenario::from_toml_str_with`]).
    pub fn from_file_with(path: &Path, before: &dyn Fn(&mut Scenario)) -> Result<Scenario, ScenarioError> {
        let p = path.display().to_string();
        Self::from_toml_str_with(&Self::read_text(path)?, &p, before)
    }

    /// The text of the scenario file at `path`, at most [`MAX_SCENARIO_BYTES`] of it (a
    /// pipe reads as a file does; `/dev/zero` stops there instead of taking the memory).
    pub fn read_text(path: &Path) -> Result<String, ScenarioError> {
        use std::io::ErrorKind;
        let p = path.display().to_string();
        crate::run_folder::read_at_most(path, MAX_SCENARIO_BYTES).map_err(|cause| match cause.kind() {
            ErrorKind::FileTooLarge => {
                ScenarioError::Invalid { field: p, message: format!("{cause}: not a scenario file") }
            }
            ErrorKind::InvalidData => ScenarioError::Invalid { field: p, message: cause.to_string() },
            _ => ScenarioError::Io { path: p, cause },
        })
    }

    pub fn to_toml(&self) -> String {
        toml::to_string(self).unwrap_or_default()
    }

    /// Number of ticks N = T / h; samples are taken at k = 0..=N.
    pub fn ticks(&self) -> u32 {
        self.timing.grid().ticks_in(self.duration_s)
    }

    /// Checks every value; the error names the field and the allowed range.
    pub fn validate(&self) -> Result<(), ScenarioError> {
        self.validate_joints()?;
        self.validate_timing()?;
        self.validate_model()?;
        self.validate_devices()?;
        match &self.ros2 {
            Some(r) => r.check().map_err(|(field, message)| ScenarioError::invalid(field, message)),
            None => Ok(()),
        }
    }

    /// The trial's length and the board's timing.
    fn validate_timing(&self) -> Result<(), ScenarioError> {
        finite_in("duration_s", self.duration_s, f64::MIN_POSITIVE, MAX_DURATION_S, "in (0, 86400] s")?;
        let t = &self.timing;
        if !TICK_NS_RANGE.contains(&t.tick_ns) {
            return Err(ScenarioError::invalid(
                "timing.tick_ns",
                format!("must be in 10000..=1000000000 ns, got {}", t.tick_ns),
            ));
        }
        if !SUBSTEPS_RANGE.contains(&t.substeps) || !t.tick_ns.is_multiple_of(u64::from(t.substeps)) {
            return Err(ScenarioError::invalid(
                "timing.substeps",
                format!("must be in 1..=1000 and divide timing.tick_ns = {}, got {}", t.tick_ns, t.substeps),
            ));
        }
        let h_s = t.tick_ns as f64 / 1e9;
        let ticks_exact = self.duration_s / h_s;
        if ticks_exact > MAX_TICKS {
            return Err(ScenarioError::invalid(
                "duration_s",
                format!(
                    "must be at most {MAX_TICKS} ticks (T / h), got {} s / {} ms = {ticks_exact:.0} ticks: \
                     a shorter duration_s or a longer timing.tick_ns",
                    self.duration_s,
                    h_s * 1e3
                ),
            ));
        }
        if self.ticks() == 0 || ticks_exact < 1.0 - 1e-9 {
            return Err(ScenarioError::invalid(
                "duration_s",
                format!("must last at least one tick (h = {} ms), got {} s", h_s * 1e3, self.duration_s),
            ));
        }
        if (ticks_exact - ticks_exact.round()).abs() > 1e-6 {
            return Err(ScenarioError::invalid(
                "duration_s",
                format!(
                    "must be a whole number of ticks (h = {} ms): {} s is {ticks_exact:.3} ticks; {} s or {} s would do",
                    h_s * 1e3,
                    self.duration_s,
                    ticks_exact.floor().max(1.0) * h_s,
                    ticks_exact.ceil() * h_s
                ),
            ));
        }
        finite_in("timing.compute_time_us", t.compute_time_us, 0.0, MAX_COMPUTE_TIME_US, "in [0, 1e6] us")?;
        if t.delay_ticks > MAX_DELAY_TICKS {
            return Err(ScenarioError::invalid(
                "timing.delay_ticks",
                format!("must be in 0..=10000, got {}", t.delay_ticks),
            ));
        }
        // 0 would never trip: a hung controller's last torque held to the end of the trial
        if !(1..=MAX_WATCHDOG_TICKS).contains(&t.watchdog_ticks) {
            return Err(ScenarioError::invalid(
                "timing.watchdog_ticks",
                format!(
                    "must be in 1..={MAX_WATCHDOG_TICKS} (the watchdog cannot be turned off), got {}",
                    t.watchdog_ticks
                ),
            ));
        }
        if t.reconnect_ms > MAX_RECONNECT_MS {
            return Err(ScenarioError::invalid(
                "timing.reconnect_ms",
                format!("must be in 0..={MAX_RECONNECT_MS}, got {}", t.reconnect_ms),
            ));
        }
        Ok(())
    }

    /// The controller's gains, the arm and the controller's model of it.
    fn validate_model(&self) -> Result<(), ScenarioError> {
        let gains = self.gains();
        for (name, g) in [("controller.kv", gains.kv), ("controller.ki", gains.ki)] {
            for (i, x) in g.iter().enumerate() {
                if !(x.is_finite() && *x > 0.0) {
                    return Err(ScenarioError::invalid(
                        format!("{name}[{i}]"),
                        format!("gains must be positive definite (finite, > 0 on the diagonal), got {x}"),
                    ));
                }
            }
        }
        let p = &self.arm.params;
        for (name, x) in p.fields() {
            finite_in(&format!("arm.{name}"), x, 0.0, 1e6, "finite and in [0, 1e6]")?;
        }
        for (name, x) in ["m1_kg", "m2_kg", "i1_kgm2", "i2_kgm2"].iter().zip([p.m1_kg, p.m2_kg, p.i1_kgm2, p.i2_kgm2]) {
            if x <= 0.0 {
                return Err(ScenarioError::invalid(format!("arm.{name}"), format!("must be > 0, got {x}")));
            }
        }
        for (name, x) in self.controller.model_error.fields() {
            finite_in(&format!("controller.model_error.{name}"), x, -0.99, 10.0, "a relative error in [-0.99, 10]")?;
            if x != 0.0 && self.arm.urdf.is_some() {
                return Err(ScenarioError::invalid(
                    format!("controller.model_error.{name}"),
                    "is an error in a parameter of the paper's arm; a URDF arm's controller has the URDF's model",
                ));
            }
        }
        if self.arm.urdf.is_some() && self.controller.arith == Arith::F32 {
            return Err(ScenarioError::invalid(
                "controller.arith",
                "f32 is for the paper's arm (its closed-form model); a URDF arm's controller computes in f64",
            ));
        }
        self.motion.validate(&self.arm)?;
        self.validate_positions()
    }

    /// Friction, sensors, actuators, the initial state and the links.
    fn validate_devices(&self) -> Result<(), ScenarioError> {
        for (i, x) in self.friction.coulomb_nm.iter().enumerate() {
            finite_in(&format!("friction.coulomb_nm[{i}]"), *x, 0.0, 1e4, "in [0, 1e4] N m")?;
        }
        if let Some(fs) = self.friction.static_nm {
            for (i, x) in fs.iter().enumerate() {
                let fc = self.friction.coulomb_nm[i];
                finite_in(&format!("friction.static_nm[{i}]"), *x, fc, 1e4, "in [coulomb_nm, 1e4] N m")?;
            }
        }
        finite_in("friction.stribeck_rad_s", self.friction.stribeck_rad_s, 1e-6, 1e3, "in [1e-6, 1e3] rad/s")?;
        let counts = self.sensor.encoder_counts;
        if self.sensor.quantized().is_some() {
            for (i, n) in counts.iter().enumerate() {
                if !(1..=MAX_ENCODER_COUNTS).contains(n) {
                    return Err(ScenarioError::invalid(
                        format!("sensor.encoder_counts[{i}]"),
                        format!("must be in 1..=2000000 counts/rev (or all 0 for no quantization), got {n}"),
                    ));
                }
            }
        }
        for (i, x) in self.actuator.torque_limit_nm.iter().enumerate() {
            // a URDF arm's limit comes from its file unless the scenario gives one: say so
            let from_urdf = self.arm.facts.as_ref().filter(|f| f.effort_nm.get(i) == Some(x)).map(|f| {
                format!(
                    " (the <limit effort> of joint {} in {}; set actuator.torque_limit_nm to override it)",
                    f.joint_names.get(i).map_or("?", String::as_str),
                    self.arm.describe()
                )
            });
            // a joint without <limit> (continuous joints may have none) gives no effort at all
            let no_limit =
                self.arm.facts.as_ref().filter(|f| x.is_nan() && f.effort_nm.get(i).is_some_and(|e| e.is_nan())).map(
                    |f| {
                        format!(
                            " (joint {} in {} has no <limit effort>: give actuator.torque_limit_nm, one per joint)",
                            f.joint_names.get(i).map_or("?", String::as_str),
                            self.arm.describe()
                        )
                    },
                );
            let what = format!("in (0, 1e6] N m{}", from_urdf.or(no_limit).unwrap_or_default());
            finite_in(&format!("actuator.torque_limit_nm[{i}]"), *x, f64::MIN_POSITIVE, 1e6, &what)?;
        }
        for (name, xs) in [("initial.q_rad", &self.initial.q_rad), ("initial.dq_rad_s", &self.initial.dq_rad_s)] {
            for (i, x) in xs.iter().enumerate() {
                finite_in(&format!("{name}[{i}]"), *x, -1e3, 1e3, "finite and in [-1000, 1000]")?;
            }
        }
        for (name, l) in [
            ("link.sensor.netem", &self.link.sensor),
            ("link.command.netem", &self.link.command),
            ("link.compute.netem", &self.link.compute),
        ] {
            l.spec().map_err(|e| ScenarioError::invalid(name, e.to_string()))?;
        }
        // a compute time is drawn like a delay: it has no loss, duplicates or reordering
        let compute =
            self.link.compute.spec().map_err(|e| ScenarioError::invalid("link.compute.netem", e.to_string()))?;
        if compute.loss != crate::impair::Loss::None || compute.duplicate > 0.0 || compute.reorder > 0.0 {
            return Err(ScenarioError::invalid(
                "link.compute.netem",
                format!(
                    "a compute time takes only delay words (delay D [J [C%]] [distribution ...]), got `{}`",
                    self.link.compute.netem
                ),
            ));
        }
        let bits = self.actuator.dac_bits;
        if bits != 0 && !(2..=32).contains(&bits) {
            return Err(ScenarioError::invalid(
                "actuator.dac_bits",
                format!("must be 0 (off) or in 2..=32, got {bits}"),
            ));
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::trajectory::Motion;

    #[test]
    fn defaults_are_the_paper_and_valid() {
        let s = Scenario::default();
        s.validate().unwrap();
        assert_eq!(s.ticks(), 4000);
        assert_eq!(s.gains().kv, [63.25, 15.0]);
        assert_eq!(Law::InverseDynamics.paper_gains().ki, [1000.0, 5000.0]);
    }

    #[test]
    fn an_array_of_another_length_is_refused_naming_its_key() {
        for (text, key) in [
            ("[sensor]\nencoder_counts = [1, 2, 3]\n", "sensor.encoder_counts"),
            ("[friction]\ncoulomb_nm = [1.0]\n", "friction.coulomb_nm"),
            ("[controller]\nkv = [1.0, 2.0, 3.0]\n", "controller.kv"),
            ("[initial]\nq_rad = [0.1]\n", "initial.q_rad"),
        ] {
            let e = Scenario::from_toml_str(text, "s.toml").unwrap_err().to_string();
            assert!(e.contains(key) && e.contains("2 values (one per joint of the paper's arm)"), "{e}");
        }
        assert!(Scenario::from_toml_str("[sensor]\nencoder_counts = [1, 2]\n", "s.toml").is_ok());
    }

    #[test]
    fn toml_round_trip() {
        let mut s = Scenario::default();
        s.controller.law = Law::PdPlus;
        s.timing.compute_time_us = 12.5;
        let back = Scenario::from_toml_str(&s.to_toml(), "x").unwrap();
        assert_eq!(back, s);
    }

    #[test]
    fn unknown_key_is_named() {
        let e = Scenario::from_toml_str("[timing]\nsubstepz = 3\n", "f.toml").unwrap_err().to_string();
        assert!(e.contains("substepz"), "{e}");
    }

    /// A URDF arm starts where its desired motion stays within every joint's limits, a
    /// twentieth of each range clear: at 0 where that holds (UR5: +-2 pi), else as near
    /// 0 as it holds (the Panda's joints 4, in [-3.0718, -0.0698] rad, and 6, in
    /// [-0.0175, 3.7525]); and the example validates.
    #[test]
    fn a_urdf_arm_starts_within_its_joint_limits() {
        let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("../examples/arms");
        let ur5 = Scenario::default().with_arm(root.join("ur5.urdf").to_str().unwrap(), None).unwrap();
        assert!(ur5.initial.q_rad.iter().all(|q| *q == 0.0), "{:?}", ur5.initial.q_rad);
        let panda = Scenario::default().with_arm(root.join("panda.urdf").to_str().unwrap(), None).unwrap();
        let q = &panda.initial.q_rad;
        assert!(q.iter().enumerate().all(|(i, q)| (i == 3 || i == 5) != (*q == 0.0)), "{q:?}");
        let Motion::Sines(s) = panda.motion.motion() else { panic!("a URDF arm's motion is sines") };
        let clear = |range: f64| range * URDF_START_CLEARANCE;
        let (_, hi) = s[3].position_range(q[3], 2.0);
        assert!((hi - (-0.0698 - clear(3.0718 - 0.0698))).abs() < 1e-12, "joint 4 up to {hi}");
        let (lo, _) = s[5].position_range(q[5], 2.0);
        assert!((lo - (-0.0175 + clear(3.7525 + 0.0175))).abs() < 1e-12, "joint 6 from {lo}");
        panda.validate().unwrap();
    }

    /// The arm is parsed once, when the scenario is resolved: `serial_arm` gives that arm
    /// (with the gravity in force), the same as a parse of the text; a chain changed since
    /// is parsed anew.
    #[test]
    fn a_resolved_scenario_gives_the_arm_it_parsed() {
        let file = Path::new(env!("CARGO_MANIFEST_DIR")).join("../examples/arms/panda.urdf");
        let mut s = Scenario::default().with_arm(file.to_str().unwrap(), None).unwrap();
        let text = s.arm.text.clone().expect("the text read with the scenario");
        let fresh = |base: Option<&str>, tip: Option<&str>, g: f64| {
            let mut a = crate::robot::SerialArm::from_urdf_text(&text, &file, base, tip).unwrap();
            a.set_gravity(g);
            a
        };
        assert_eq!(s.arm.serial_arm().unwrap().unwrap(), fresh(None, None, 9.81));
        s.arm.params.g_m_s2 = 3.7;
        assert_eq!(s.arm.serial_arm().unwrap().unwrap(), fresh(None, None, 3.7));
        s.arm.chain = Some(("panda_link0".into(), "panda_link4".into()));
        let short = s.arm.serial_arm().unwrap().unwrap();
        assert_eq!((short.dof(), &short), (4, &fresh(Some("panda_link0"), Some("panda_link4"), 3.7)));
    }

    /// A URDF joint of `<limit effort="0">` is refused naming the field, the joint and the
    /// file it came from.
    #[test]
    fn a_urdf_effort_of_zero_is_refused_naming_the_joint_and_file() {
        let dir = std::env::temp_dir().join(format!("hil-effort-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let urdf = dir.join("weak.urdf");
        std::fs::write(
            &urdf,
            r#"<robot name="weak"><link name="base"/><link name="l1"><inertial><mass value="1"/><inertia ixx="0.1" ixy="0" ixz="0" iyy="0.1" iyz="0" izz="0.1"/></inertial></link>
            <joint name="j1" type="revolute"><parent link="base"/><child link="l1"/><axis xyz="0 0 1"/><limit lower="-3" upper="3" effort="0" velocity="1"/></joint></robot>"#,
        )
        .unwrap();
        let e = Scenario::default().with_arm(urdf.to_str().unwrap(), None).and_then(|s| s.validate()).unwrap_err();
        let e = e.to_string();
        assert!(
            e.contains("actuator.torque_limit_nm[0]") && e.contains("<limit effort> of joint j1 in weak.urdf"),
            "{e}"
        );
        std::fs::remove_dir_all(&dir).ok();
    }

    /// The digest the roles compare: the same for the same scenario wherever its URDF
    /// lies, another for another value or another URDF text at the same path.
    #[test]
    fn the_scenario_digest_follows_the_content_not_the_path() {
        let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("../examples/arms");
        let dir = std::env::temp_dir().join(format!("hil-digest-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let copy = dir.join("ur5.urdf");
        std::fs::copy(root.join("ur5.urdf"), &copy).unwrap();
        let here = Scenario::default().with_arm(root.join("ur5.urdf").to_str().unwrap(), None).unwrap();
        let there = Scenario::default().with_arm(copy.to_str().unwrap(), None).unwrap();
        assert_eq!(here.digest(), there.digest());
        assert_eq!(here.digest().len(), 16);
        let mut law = here.clone();
        law.controller.law = Law::PdPlus;
        assert_ne!(law.digest(), here.digest());
        let text = std::fs::read_to_string(&copy).unwrap();
        std::fs::write(&copy, text.replacen("<mass value=\"", "<mass value=\"1", 1)).unwrap();
        // a scenario holds the text it read (the arm it runs); read again, the file is another
        assert_eq!(there.digest(), here.digest(), "the text read with the scenario, not the file now");
        let again = Scenario::default().with_arm(copy.to_str().unwrap(), None).unwrap();
        assert_ne!(again.digest(), here.digest(), "the file's text, read again, is another");
        assert_ne!(Scenario::default().digest(), here.digest());
        std::fs::remove_dir_all(&dir).ok();
    }

    /// A field's name and a change that makes it invalid.
    type BadValue = (&'static str, Box<dyn Fn(&mut Scenario)>);

    #[test]
    fn bad_values_name_their_field() {
        let cases: Vec<BadValue> = vec![
            ("duration_s", Box::new(|s| s.duration_s = -1.0)),
            ("timing.substeps", Box::new(|s| s.timing.substeps = 7)),
            ("timing.watchdog_ticks", Box::new(|s| s.timing.watchdog_ticks = 0)),
            ("timing.watchdog_ticks", Box::new(|s| s.timing.watchdog_ticks = MAX_WATCHDOG_TICKS + 1)),
            ("controller.kv[1]", Box::new(|s| s.controller.kv = Some([1.0, -2.0].into()))),
            ("sensor.encoder_counts[0]", Box::new(|s| s.sensor.encoder_counts = [0, 100].into())),
            ("friction.coulomb_nm[0]", Box::new(|s| s.friction.coulomb_nm = [f64::NAN, 0.0].into())),
            ("actuator.dac_bits", Box::new(|s| s.actuator.dac_bits = 1)),
        ];
        for (field, mutate) in cases {
            let mut s = Scenario::default();
            mutate(&mut s);
            let e = s.validate().unwrap_err().to_string();
            assert!(e.contains(&format!("`{field}`")), "{field}: {e}");
        }
    }
}
