//! `[arm]` and `[motion]`: which arm the bench emulates (the paper's, or any serial arm
//! from a URDF file) and the desired motion of its joints; and how the arm fills in
//! every per-joint value a scenario leaves out.

use super::{Gains, Law, Scenario, ScenarioError, finite_in};
use crate::arm::ArmParams;
use crate::joints::Joints;
use crate::robot::urdf::{ReadOptions, Urdf};
use crate::robot::{STANDARD_GRAVITY_M_S2, SerialArm};
use crate::trajectory::{Motion, Sine};
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

/// Encoder resolution of a URDF arm's joints unless the scenario gives one (counts/rev):
/// 2^20, a 20-bit encoder, typical of today's arms' joint encoders (an assumption: a
/// URDF carries no sensor resolution).
pub const URDF_ENCODER_COUNTS: i64 = 1 << 20;

/// Default desired motion of a URDF arm: each joint's velocity a sinusoid of this
/// share of its velocity limit...
pub const URDF_MOTION_SHARE_OF_LIMIT: f64 = 0.25;
/// ... at this frequency (Hz), in phase (qd'(0) = 0: the trial starts without error).
pub const URDF_MOTION_FREQUENCY_HZ: f64 = 0.5;
/// The default amplitude of a joint whose URDF gives no `<limit velocity>` (a continuous
/// joint may have no `<limit>`): rad/s, a slow wrist's pace.
pub const URDF_UNLIMITED_AMPLITUDE_RAD_S: f64 = 0.25;
/// Share of each joint's torque limit the default motion may ask of its model (gravity,
/// inertia, Coulomb and viscous friction along qd): the rest is kept for the feedback.
pub const URDF_TORQUE_SHARE_OF_LIMIT: f64 = 0.8;
/// The narrowest `<limit lower upper>` range (rad) a default motion is drawn in (about
/// 0.6 degrees: no arm's joint is narrower; in a range of 1e-4 rad the trial's tracking
/// error alone takes the joint out, and the trial would test its limits, not its law).
pub const URDF_MIN_RANGE_RAD: f64 = 0.01;
/// How many times the default amplitudes are halved to fit the torque limits before the
/// default trial is refused (down to 1/64 of the first).
pub const URDF_AMPLITUDE_HALVINGS: u32 = 6;

/// What the bench knows of a URDF arm once its file is read.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct UrdfFacts {
    pub joint_names: Vec<String>,
    /// The PD laws' default Kv per unit of bandwidth (kg m^2): each joint's least M_ii(q)
    /// along the desired motion, times the arm's coupling factor (see
    /// [`default_gains`]); filled in once the motion is known.
    pub pd_inertia_kgm2: Joints<f64>,
    /// `<limit effort>` (N m), `<limit velocity>` (rad/s), `<dynamics friction>` (N m).
    pub effort_nm: Joints<f64>,
    pub velocity_rad_s: Joints<f64>,
    pub friction_nm: Joints<f64>,
    /// `<limit lower upper>` (rad); (-inf, inf) for a joint without `<limit>`.
    pub position_rad: Joints<(f64, f64)>,
    /// What the trial leaves out of the file: joints off the chain (locked at zero, part
    /// of a body) and `<mesh>` references (not read).
    pub locked: Vec<String>,
    pub ignored_meshes: usize,
    /// Links whose principal moments break the triangle inequality slightly, read as
    /// written ([`crate::robot::SerialArm::inexact_inertias`]).
    pub inexact_inertias: Vec<String>,
    /// Links whose principal moments were replaced by their mean (`arm.balance_inertia`,
    /// [`crate::robot::SerialArm::balanced_inertias`]).
    pub balanced_inertias: Vec<String>,
}

impl UrdfFacts {
    /// The note a trial of this arm prints once (None: nothing left out).
    pub fn note(&self) -> Option<String> {
        let mut parts = Vec::new();
        if !self.locked.is_empty() {
            parts.push(format!("joints off the chain locked at zero: {}", self.locked.join(", ")));
        }
        if self.ignored_meshes > 0 {
            parts.push(format!(
                "{} <mesh> references (package:// files) ignored: the bench reads inertials, not visuals or collisions",
                self.ignored_meshes
            ));
        }
        if !self.inexact_inertias.is_empty() {
            parts.push(format!(
                "inertias off a physical body's (a principal moment over the sum of the other two by): {}, read as written",
                self.inexact_inertias.join(", ")
            ));
        }
        if !self.balanced_inertias.is_empty() {
            parts.push(format!(
                "inertias beyond rounding given the mean of their principal moments in each (arm.balance_inertia; off by): {}",
                self.balanced_inertias.join(", ")
            ));
        }
        (!parts.is_empty()).then(|| parts.join("; "))
    }
}

/// `[arm]`: the paper's arm (its parameters, Table 1 by default), or `urdf = "FILE"`
/// with an optional `chain = ["BASE", "TIP"]` and `g_m_s2` (gravity along the base's
/// -z; default 9.81).
#[derive(Debug, Clone, PartialEq)]
pub struct ArmSection {
    /// The URDF file (absolute once the scenario is read); None: the paper's arm.
    pub urdf: Option<PathBuf>,
    pub chain: Option<(String, String)>,
    /// `balance_inertia = true`: a link whose principal moments are beyond rounding off a
    /// physical body's gets their mean in each instead of being refused
    /// ([`crate::robot::urdf::ReadOptions::balance_inertia`]).
    pub balance_inertia: bool,
    /// The paper's arm's parameters; for a URDF arm only `g_m_s2` counts.
    pub params: ArmParams,
    /// Filled in when the scenario is read (not written out).
    pub facts: Option<UrdfFacts>,
    /// The URDF's text, read once when the scenario is read (a pipe or FIFO reads once).
    pub text: Option<std::sync::Arc<str>>,
    /// The arm parsed from `text` when the scenario was resolved: the board, the
    /// controller and the analysis take it from here, not from the text again.
    parsed: Parsed,
}

/// A [`SerialArm`] and what it was parsed from (the text, the chain, `balance_inertia`):
/// [`ArmSection::serial_arm`] takes it while the section still says the same. Not part
/// of what the section says: two sections are equal whatever they have parsed.
#[derive(Debug, Clone, Default)]
struct Parsed(Option<ParsedArm>);

#[derive(Debug, Clone)]
struct ParsedArm {
    text: std::sync::Arc<str>,
    chain: Option<(String, String)>,
    balance_inertia: bool,
    arm: std::sync::Arc<SerialArm>,
}

impl PartialEq for Parsed {
    fn eq(&self, _: &Parsed) -> bool {
        true
    }
}

impl Default for ArmSection {
    fn default() -> Self {
        ArmSection {
            urdf: None,
            chain: None,
            balance_inertia: false,
            params: ArmParams::PAPER,
            facts: None,
            text: None,
            parsed: Parsed::default(),
        }
    }
}

#[derive(Deserialize)]
struct RawArm {
    urdf: Option<PathBuf>,
    chain: Option<(String, String)>,
    balance_inertia: Option<bool>,
    #[serde(flatten)]
    params: BTreeMap<String, f64>,
}

impl<'de> Deserialize<'de> for ArmSection {
    fn deserialize<D: serde::Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        use serde::de::Error;
        let raw = RawArm::deserialize(d)?;
        let balance_inertia = raw.balance_inertia.unwrap_or(false);
        let mut a = ArmSection { urdf: raw.urdf, chain: raw.chain, balance_inertia, ..ArmSection::default() };
        if a.urdf.is_some() {
            a.params.g_m_s2 = STANDARD_GRAVITY_M_S2;
        } else if a.chain.is_some() {
            return Err(D::Error::custom("`arm.chain` names links of a URDF arm: give `arm.urdf` too"));
        }
        for (name, x) in raw.params {
            if a.urdf.is_some() && name != "g_m_s2" {
                return Err(D::Error::custom(format!(
                    "`arm.{name}` is a parameter of the paper's arm; a URDF arm takes its parameters from its file \
                     (`arm.g_m_s2`, the gravity, is the one it takes)"
                )));
            }
            let unknown = || {
                let names: Vec<&str> = ArmParams::ZERO.fields().iter().map(|(n, _)| *n).collect();
                D::Error::custom(format!(
                    "unknown field `{name}`, expected urdf, chain, balance_inertia or one of {}",
                    names.join(", ")
                ))
            };
            *a.params.field_mut(&name).ok_or_else(unknown)? = x;
        }
        Ok(a)
    }
}

impl Serialize for ArmSection {
    fn serialize<S: serde::Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        use serde::ser::SerializeMap;
        let mut m = s.serialize_map(None)?;
        match &self.urdf {
            None => {
                for (name, x) in self.params.fields() {
                    m.serialize_entry(name, &x)?;
                }
            }
            Some(path) => {
                m.serialize_entry("urdf", path)?;
                if let Some(chain) = &self.chain {
                    m.serialize_entry("chain", chain)?;
                }
                if self.balance_inertia {
                    m.serialize_entry("balance_inertia", &true)?;
                }
                m.serialize_entry("g_m_s2", &self.params.g_m_s2)?;
            }
        }
        m.end()
    }
}

impl ArmSection {
    /// The number of joints n.
    pub fn joints(&self) -> usize {
        match &self.facts {
            Some(f) => f.joint_names.len(),
            None => 2,
        }
    }

    /// The joints' names: the URDF's, or the paper's "joint1", "joint2".
    pub fn joint_names(&self) -> Vec<String> {
        match &self.facts {
            Some(f) => f.joint_names.clone(),
            None => vec!["joint1".into(), "joint2".into()],
        }
    }

    /// What the arm is, for messages: "the paper's arm" or the file's name.
    pub fn describe(&self) -> String {
        match &self.urdf {
            None => "the paper's arm".into(),
            Some(p) => p.file_name().map_or_else(|| p.display().to_string(), |n| n.to_string_lossy().into_owned()),
        }
    }

    pub(super) fn pd_inertia_kgm2(&self) -> Joints<f64> {
        self.facts.as_ref().map(|f| f.pd_inertia_kgm2).unwrap_or_default()
    }

    /// The URDF arm, as parsed when the scenario was resolved (else from the text read
    /// with the scenario, or from its file, read now, when the scenario was built in
    /// code), with the scenario's gravity.
    pub fn serial_arm(&self) -> Result<Option<SerialArm>, ScenarioError> {
        let Some(path) = &self.urdf else { return Ok(None) };
        if let (Some(p), Some(now)) = (&self.parsed.0, &self.text)
            && std::sync::Arc::ptr_eq(&p.text, now)
            && (&p.chain, p.balance_inertia) == (&self.chain, self.balance_inertia)
        {
            let mut arm = SerialArm::clone(&p.arm);
            arm.set_gravity(self.params.g_m_s2);
            return Ok(Some(arm));
        }
        let chain = self.chain.as_ref();
        let (base, tip) = (chain.map(|c| c.0.as_str()), chain.map(|c| c.1.as_str()));
        let options = ReadOptions { balance_inertia: self.balance_inertia };
        let urdf = match &self.text {
            Some(text) => Urdf::parse_with(text, path, options),
            None => Urdf::read_with(path, options),
        };
        let arm = urdf.and_then(|u| SerialArm::from_urdf(&u, path, base, tip));
        let mut arm = arm.map_err(|e| ScenarioError::invalid("arm.urdf", e.to_string()))?;
        arm.set_gravity(self.params.g_m_s2);
        Ok(Some(arm))
    }

    /// The URDF's text: as read with the scenario, or from its file now (None: the
    /// paper's arm).
    pub fn urdf_text(&self) -> Result<Option<std::sync::Arc<str>>, ScenarioError> {
        let Some(path) = &self.urdf else { return Ok(None) };
        if let Some(t) = &self.text {
            return Ok(Some(t.clone()));
        }
        crate::robot::urdf::Urdf::read_text(path)
            .map(|t| Some(t.into()))
            .map_err(|e| ScenarioError::invalid("arm.urdf", e.to_string()))
    }

    /// Reads the URDF (a relative path against `dir`) and keeps what the scenario's
    /// defaults need.
    fn read(&mut self, dir: Option<&Path>) -> Result<Option<SerialArm>, ScenarioError> {
        let Some(path) = &self.urdf else {
            if self.balance_inertia {
                return Err(ScenarioError::invalid(
                    "arm.balance_inertia",
                    "is about a URDF arm's links: the paper's arm (Table 1) has none to balance".to_string(),
                ));
            }
            return Ok(None);
        };
        if path.is_relative()
            && let Some(dir) = dir
        {
            let joined = dir.join(path);
            self.urdf = Some(std::path::absolute(&joined).unwrap_or(joined));
        }
        finite_in("arm.g_m_s2", self.params.g_m_s2, 0.0, 1e3, "finite and in [0, 1000] m/s^2")?;
        if self.text.is_none()
            && let Some(path) = &self.urdf
        {
            let text = crate::robot::urdf::Urdf::read_text(path)
                .map_err(|e| ScenarioError::invalid("arm.urdf", e.to_string()))?;
            self.text = Some(text.into());
        }
        let Some(arm) = self.serial_arm()? else { return Ok(None) };
        if let Some(text) = &self.text {
            self.parsed = Parsed(Some(ParsedArm {
                text: text.clone(),
                chain: self.chain.clone(),
                balance_inertia: self.balance_inertia,
                arm: std::sync::Arc::new(arm.clone()),
            }));
        }
        let n = arm.dof();
        let too_many = |e: crate::joints::TooManyJoints| ScenarioError::invalid("arm.urdf", e.to_string());
        let per_joint = |f: &dyn Fn(&crate::robot::ArmJoint) -> f64| {
            Joints::try_from_fn(n, |i| f(&arm.joints[i])).map_err(too_many)
        };
        self.facts = Some(UrdfFacts {
            joint_names: arm.joint_names(),
            pd_inertia_kgm2: Joints::default(),
            effort_nm: per_joint(&|j| j.limits.map_or(f64::NAN, |l| l.effort_nm))?,
            velocity_rad_s: per_joint(&|j| j.limits.map_or(f64::NAN, |l| l.velocity_rad_s))?,
            friction_nm: per_joint(&|j| j.friction_nm)?,
            position_rad: Joints::try_from_fn(n, |i| {
                arm.joints[i].limits.map_or((f64::NEG_INFINITY, f64::INFINITY), |l| (l.lower_rad, l.upper_rad))
            })
            .map_err(too_many)?,
            locked: arm.locked.clone(),
            ignored_meshes: arm.ignored_meshes,
            inexact_inertias: arm.inexact_inertias.clone(),
            balanced_inertias: arm.balanced_inertias.clone(),
        });
        Ok(Some(arm))
    }
}

/// `[motion] kind`: which desired motion.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum MotionKind {
    /// Eq. (21), the paper's two joints.
    Eq21,
    /// qd'_i(t) = amplitude_i sin(2 pi frequency_i t + phase_i), one per joint.
    Sines,
}

/// `[motion]`: the desired joint velocities. Default: eq. (21) for the paper's arm; for a
/// URDF arm, sinusoids of a quarter of each joint's velocity limit at 0.5 Hz.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct MotionSection {
    pub kind: Option<MotionKind>,
    #[serde(skip_serializing_if = "<[f64]>::is_empty")]
    pub amplitude_rad_s: Joints<f64>,
    #[serde(skip_serializing_if = "<[f64]>::is_empty")]
    pub frequency_hz: Joints<f64>,
    #[serde(skip_serializing_if = "<[f64]>::is_empty")]
    pub phase_rad: Joints<f64>,
}

impl MotionSection {
    pub fn motion(&self) -> Motion {
        match self.kind {
            Some(MotionKind::Sines) => Motion::Sines(
                self.amplitude_rad_s
                    .zip_map(&self.frequency_hz, |a, f| Sine { amplitude_rad_s: a, frequency_hz: f, phase_rad: 0.0 })
                    .zip_map(&self.phase_rad, |s, p| Sine { phase_rad: p, ..s }),
            ),
            _ => Motion::Eq21,
        }
    }

    /// Amplitudes within the joints' velocity limits, frequencies and phases sound.
    pub(super) fn validate(&self, arm: &ArmSection) -> Result<(), ScenarioError> {
        if self.kind != Some(MotionKind::Sines) {
            return Ok(());
        }
        let limits = arm.facts.as_ref().map(|f| f.velocity_rad_s);
        for i in 0..self.amplitude_rad_s.len() {
            // a joint without <limit> (continuous) has no velocity limit: any sound amplitude
            let limit = limits.map(|l| l[i]).filter(|l| l.is_finite()).unwrap_or(1e3);
            let what = format!("within joint {}'s velocity limit, [-{limit}, {limit}] rad/s", i + 1);
            finite_in(&format!("motion.amplitude_rad_s[{i}]"), self.amplitude_rad_s[i], -limit, limit, &what)?;
            finite_in(&format!("motion.frequency_hz[{i}]"), self.frequency_hz[i], 0.0, 100.0, "in [0, 100] Hz")?;
            finite_in(&format!("motion.phase_rad[{i}]"), self.phase_rad[i], -1e3, 1e3, "finite")?;
        }
        Ok(())
    }
}

impl Scenario {
    /// A URDF arm's initial position and desired motion within each joint's `<limit
    /// lower upper>` over the trial (a real arm cannot start or be asked to go beyond its
    /// range).
    pub(super) fn validate_positions(&self) -> Result<(), ScenarioError> {
        let Some(f) = &self.arm.facts else { return Ok(()) };
        let q0 = &self.initial.q_rad;
        let sines = match self.motion.motion() {
            Motion::Sines(s) => Some(s),
            Motion::Eq21 => None,
        };
        for (i, &(lower, upper)) in f.position_rad.iter().enumerate() {
            let (Some(&q), Some(name)) = (q0.get(i), f.joint_names.get(i)) else { continue };
            let range = format!("joint {} ({name})'s limits [{lower}, {upper}] rad (its URDF <limit>)", i + 1);
            if !(lower <= q && q <= upper) {
                return Err(ScenarioError::invalid(format!("initial.q_rad[{i}]"), format!("{q} is outside {range}")));
            }
            let Some(s) = sines.as_ref().and_then(|s| s.get(i)) else { continue };
            let (lo, hi) = s.position_range(q, self.duration_s);
            if lo < lower || hi > upper {
                return Err(ScenarioError::invalid(
                    format!("motion.amplitude_rad_s[{i}]"),
                    format!(
                        "the desired motion from initial.q_rad[{i}] = {q} sweeps [{lo:.4}, {hi:.4}] rad in {} s, \
                         outside {range}: a smaller amplitude, a higher frequency or another initial.q_rad",
                        self.duration_s
                    ),
                ));
            }
        }
        Ok(())
    }
}

/// Share of a joint's range kept clear at each end by a URDF arm's default start.
pub const URDF_START_CLEARANCE: f64 = 0.05;

/// A URDF arm's default initial position: per joint, the position nearest the URDF's
/// zero at which the desired motion's swing (over a whole period) stays within the
/// joint's `<limit lower upper>` less [`URDF_START_CLEARANCE`] of the range at each end
/// (0 for a joint without limits; the swing centred if it is wider than that). None if
/// the motion's joints are not the arm's.
fn centred_start(limits: &Joints<(f64, f64)>, motion: &Motion) -> Option<Joints<f64>> {
    let Motion::Sines(sines) = motion else { return None };
    if sines.len() != limits.len() {
        return None;
    }
    Some(Joints::from_fn_like(sines, |i| {
        let (lower, upper) = limits[i];
        let Some((from, to)) = start_span(limits[i], &sines[i]) else { return 0.0 };
        // a swing wider than the range: centred, and the start itself inside the range (the
        // check of the motion then names the amplitude, not a start nobody gave)
        if from <= to { 0.0_f64.clamp(from, to) } else { ((from + to) / 2.0).clamp(lower, upper) }
    }))
}

/// The starts from which the sine's swing over a whole period stays within `(lower,
/// upper)` less [`URDF_START_CLEARANCE`] of the range at each end (from > to: none does);
/// None for a joint without a range.
fn start_span((lower, upper): (f64, f64), s: &Sine) -> Option<(f64, f64)> {
    if !(lower.is_finite() && upper.is_finite()) {
        return None;
    }
    let period_s = if s.frequency_hz > 0.0 { 1.0 / s.frequency_hz } else { 0.0 };
    let (lo, hi) = s.position_range(0.0, period_s);
    let clear = URDF_START_CLEARANCE * (upper - lower);
    Some((lower + clear - lo, upper - clear - hi))
}

/// Sweeps and positions a joint of [`lighter_start`]'s coordinate search.
const START_SWEEPS: usize = 4;
const START_POSITIONS: usize = 41;

/// The start of least gravity torque, when the one nearest 0 asks too much (an arm whose
/// zero holds it horizontal: Baxter's shoulder): per joint, the positions from which the
/// motion's swing stays within its range less [`URDF_START_CLEARANCE`] (as for
/// [`centred_start`]); a coordinate search, [`START_SWEEPS`] sweeps of
/// [`START_POSITIONS`] evenly spaced positions a joint, for the least of max_i |g_i(q)| /
/// limit_i, from the centred start (ties: the nearer to it). None: no joint can move.
fn lighter_start(
    arm: &SerialArm,
    limits: &Joints<(f64, f64)>,
    motion: &Motion,
    torque_limit_nm: &Joints<f64>,
) -> Option<Joints<f64>> {
    let Motion::Sines(sines) = motion else { return None };
    let mut q = centred_start(limits, motion)?;
    let spans = Joints::from_fn_like(sines, |i| {
        start_span(limits[i], &sines[i]).unwrap_or((-std::f64::consts::PI, std::f64::consts::PI))
    });
    let cost = |q: &Joints<f64>| {
        arm.gravity(q).ok().map_or(f64::INFINITY, |g| {
            g.iter().zip(torque_limit_nm.iter()).map(|(g, l)| g.abs() / l).fold(0.0, f64::max)
        })
    };
    let mut best = cost(&q);
    for _ in 0..START_SWEEPS {
        for i in 0..q.len() {
            let (from, to) = spans[i];
            if !(from < to) {
                continue;
            }
            for k in 0..START_POSITIONS {
                let mut c = q;
                c[i] = from + (to - from) * k as f64 / (START_POSITIONS - 1) as f64;
                let v = cost(&c);
                if v < best || (v == best && (c[i]).abs() < q[i].abs()) {
                    (best, q) = (v, c);
                }
            }
        }
    }
    Some(q)
}

/// `default` where the scenario left `xs` out.
fn fill(xs: &mut Joints<f64>, default: Joints<f64>) {
    if xs.is_empty() {
        *xs = default;
    }
}

/// The first joint a default motion of `amplitude` cannot move, and why: no range, a
/// range narrower than [`URDF_MIN_RANGE_RAD`], or no velocity.
fn motionless_joint(f: &UrdfFacts, amplitude: &Joints<f64>) -> Option<(usize, String)> {
    let i = (0..amplitude.len()).find(|&i| {
        let (lower, upper) = f.position_rad[i];
        amplitude[i] == 0.0 || upper - lower < URDF_MIN_RANGE_RAD
    })?;
    let (lower, upper) = f.position_rad[i];
    let why = if lower == upper {
        format!("its <limit lower upper> is the one position {lower} rad")
    } else if upper - lower < URDF_MIN_RANGE_RAD {
        format!(
            "its <limit lower upper> [{lower}, {upper}] spans less than the {URDF_MIN_RANGE_RAD} rad \
             a default motion needs (its tracking error alone would take the joint out)"
        )
    } else {
        format!("its <limit velocity> is {} rad/s", f.velocity_rad_s[i])
    };
    Some((i, why))
}

/// The default amplitude of one joint (rad/s): [`URDF_MOTION_SHARE_OF_LIMIT`] of its
/// `<limit velocity>` ([`URDF_UNLIMITED_AMPLITUDE_RAD_S`] without one), at most what keeps
/// the swing 2 A / w within its `<limit lower upper>` less [`URDF_START_CLEARANCE`] at each
/// end (w = 2 pi f; a joint without a range is not bounded so).
fn amplitude_rule(velocity_rad_s: f64, (lower, upper): (f64, f64), frequency_hz: f64) -> f64 {
    let pace = if velocity_rad_s.is_finite() {
        URDF_MOTION_SHARE_OF_LIMIT * velocity_rad_s
    } else {
        URDF_UNLIMITED_AMPLITUDE_RAD_S
    };
    let range = upper - lower;
    if !range.is_finite() || frequency_hz <= 0.0 {
        return pace;
    }
    let w = std::f64::consts::TAU * frequency_hz;
    pace.min((1.0 - 2.0 * URDF_START_CLEARANCE) * range * w / 2.0)
}

/// Configurations sampled along the desired motion for [`torque_along`].
const TORQUE_SAMPLES: usize = 400;

/// What the desired motion asks of one joint's motor: the most of |M qd'' + C qd' + g + B
/// qd' + F_c sign(qd')| and of |g| along it, and where.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
struct Need {
    tau_nm: f64,
    gravity_nm: f64,
    /// |g_i(q0)|: what the start alone asks (a smaller motion does not lower it).
    gravity_start_nm: f64,
    t_s: f64,
}

/// The torque the desired motion needs of each joint from `q0`, over one period of its
/// slowest joint (at most 100 s), by inverse dynamics.
fn torque_along(arm: &SerialArm, q0: &Joints<f64>, motion: &Motion, coulomb_nm: &Joints<f64>) -> Option<Joints<Need>> {
    let Motion::Sines(sines) = motion else { return None };
    let slowest_hz = sines.iter().map(|s| s.frequency_hz).filter(|f| *f > 0.0).fold(f64::INFINITY, f64::min);
    let span_s = if slowest_hz.is_finite() { (1.0 / slowest_hz).min(100.0) } else { 1.0 };
    let mut need = q0.map(|_| Need::default());
    for k in 0..=TORQUE_SAMPLES {
        let t = span_s * k as f64 / TORQUE_SAMPLES as f64;
        let q = sines.zip_map(q0, |s, q0| s.position(q0, t));
        let (v, a) = motion.velocity_and_acceleration(t);
        let tau = arm.inverse_dynamics(&q, &v, &a).ok()?;
        let g = arm.gravity(&q).ok()?;
        for (i, n) in need.iter_mut().enumerate() {
            // Coulomb friction against the motion (none asked at rest)
            let sign = if v[i] == 0.0 { 0.0 } else { v[i].signum() };
            let total = tau[i] + arm.joints[i].damping_nms * v[i] + coulomb_nm.get(i).copied().unwrap_or(0.0) * sign;
            if total.abs() > n.tau_nm {
                n.tau_nm = total.abs();
                n.t_s = t;
            }
            n.gravity_nm = n.gravity_nm.max(g[i].abs());
            if k == 0 {
                n.gravity_start_nm = g[i].abs();
            }
        }
    }
    Some(need)
}

/// Configurations sampled along the desired motion for [`pd_inertia_along`].
const INERTIA_SAMPLES: usize = 400;

/// d_i = min over the desired motion of M_ii(q), times s = min over the motion of the
/// least eigenvalue of D^-1/2 M(q) D^-1/2 (D = diag(d)): then every mode of
/// M(q)^-1 diag(s d) is at most 1, whatever the coupling of the joints. q(t) = q0 + the
/// integral of the sinusoids, sampled over one period of the slowest joint (at most
/// 100 s).
fn pd_inertia_along(arm: &SerialArm, q0: &Joints<f64>, motion: &Motion) -> Joints<f64> {
    let Motion::Sines(sines) = motion else {
        return Joints::default();
    };
    let slowest_hz = sines.iter().map(|s| s.frequency_hz).filter(|f| *f > 0.0).fold(f64::INFINITY, f64::min);
    let span_s = if slowest_hz.is_finite() { (1.0 / slowest_hz).min(100.0) } else { 1.0 };
    let mut least = q0.map(|_| f64::INFINITY);
    let mut path = Vec::with_capacity(INERTIA_SAMPLES + 1);
    for k in 0..=INERTIA_SAMPLES {
        let t = span_s * k as f64 / INERTIA_SAMPLES as f64;
        let q = sines.zip_map(q0, |s, q0| s.position(q0, t));
        let m = arm.mass_matrix(&q);
        for (i, l) in least.iter_mut().enumerate() {
            *l = l.min(m[(i, i)]);
        }
        path.push(m);
    }
    let n = least.len();
    let scale = path
        .iter()
        .map(|m| {
            let normed = crate::robot::DMatrix::from_fn(n, n, |i, j| m[(i, j)] / (least[i] * least[j]).sqrt());
            normed.symmetric_eigenvalues().min()
        })
        .fold(1.0f64, f64::min)
        .max(0.0);
    least.map(|d| d * scale)
}

/// The default gains' bandwidth at sampling period h (rad/s): 0.15 / h, 150 rad/s at
/// 1 kHz, 60 rad/s at the paper's 2.5 ms (the paper's inverse-dynamics joints are at
/// 31.6 and 70.7 rad/s). Measured on the Panda and the UR5 at 1 kHz: at 0.3 / h inverse
/// dynamics diverges when commands act two ticks late; the rule keeps half of that.
pub fn gain_rule_bandwidth_rad_s(tick_ns: u64) -> f64 {
    0.15 / (tick_ns as f64 / 1e9)
}

/// The gains of a URDF arm the scenario does not give (the rule, per joint i, with
/// w = [`gain_rule_bandwidth_rad_s`]): inverse dynamics, Kv = 2 w, Ki = w^2 (each
/// joint's velocity error e'' + Kv e' + Ki e = 0 critically damped at w); the PD laws,
/// Kv = w s d_i, Ki = Kv w / 2 (Lambda = w / 2), d_i the joint's least inertia M_ii(q)
/// along the desired motion and s <= 1 the arm's coupling factor, so that no mode of
/// M(q)^-1 Kv is faster than w anywhere on the motion (as inverse dynamics, whose
/// M(q) Kv makes every mode exactly w).
pub(super) fn default_gains(law: Law, tick_ns: u64, pd_inertia_kgm2: &Joints<f64>) -> Gains {
    let w = gain_rule_bandwidth_rad_s(tick_ns);
    match law {
        Law::InverseDynamics => Gains { kv: pd_inertia_kgm2.map(|_| 2.0 * w), ki: pd_inertia_kgm2.map(|_| w * w) },
        Law::PdCompensation | Law::PdPlus => {
            let kv = pd_inertia_kgm2.map(|m| w * m);
            Gains { kv, ki: kv.map(|k| k * w / 2.0) }
        }
    }
}

impl Scenario {
    /// A default trial that tests something: the default motion (amplitudes halved up to
    /// [`URDF_AMPLITUDE_HALVINGS`] times, each time from the default start again) asks
    /// each joint's model torque for at most [`URDF_TORQUE_SHARE_OF_LIMIT`] of its limit
    /// along the whole motion, gravity included; if no halving does, the trial is refused
    /// naming the joint, the torque it needs, its limit and the keys to set.
    fn fit_torque_limits(
        &mut self,
        arm: &SerialArm,
        default_start: bool,
        default_amplitude: bool,
    ) -> Result<(), ScenarioError> {
        let Some(f) = self.arm.facts.clone() else { return Ok(()) };
        let limits = self.actuator.torque_limit_nm;
        // limits out of range are refused by validate, naming the key
        if limits.iter().any(|l| !(l.is_finite() && *l > 0.0)) {
            return Ok(());
        }
        let halvings = if default_amplitude { URDF_AMPLITUDE_HALVINGS } else { 0 };
        let mut worst;
        // the start: nearest 0 (centred_start) until gravity there asks too much, then the
        // one of least gravity torque (lighter_start)
        let mut lighter = false;
        let start = |lighter: bool, motion: &Motion, q0: Joints<f64>| {
            let found = if lighter { lighter_start(arm, &f.position_rad, motion, &limits) } else { None };
            found.or_else(|| centred_start(&f.position_rad, motion)).unwrap_or(q0)
        };
        let mut h = 0;
        loop {
            let need = torque_along(arm, &self.initial.q_rad, &self.motion.motion(), &self.friction.coulomb_nm);
            let Some(need) = need else { return Ok(()) };
            let over = (0..need.len())
                .filter(|&i| need[i].tau_nm > URDF_TORQUE_SHARE_OF_LIMIT * limits[i])
                .max_by(|&a, &b| (need[a].tau_nm / limits[a]).total_cmp(&(need[b].tau_nm / limits[b])));
            let Some(i) = over else { return Ok(()) };
            worst = Some((i, need[i]));
            let share = URDF_TORQUE_SHARE_OF_LIMIT * limits[i];
            // gravity at a default start over the share: a start where it asks less, once
            if need[i].gravity_start_nm > share && default_start && !lighter {
                lighter = true;
                self.initial.q_rad = start(true, &self.motion.motion(), self.initial.q_rad);
                continue;
            }
            // gravity at the start or friction alone over the share: a smaller motion
            // cannot help
            let friction = self.friction.coulomb_nm.get(i).copied().unwrap_or(0.0);
            if need[i].gravity_start_nm > share || friction > share || h == halvings {
                break;
            }
            h += 1;
            self.motion.amplitude_rad_s = self.motion.amplitude_rad_s.map(|a| a / 2.0);
            if default_start {
                self.initial.q_rad = start(lighter, &self.motion.motion(), self.initial.q_rad);
            }
        }
        let Some((i, need)) = worst else { return Ok(()) };
        Err(self.torque_refusal(&f, i, &need, default_amplitude))
    }

    /// The refusal of a default trial whose joint `i` needs `need` of its torque limit
    /// along the motion: naming the joint, the torque, the limit and the key to set
    /// (friction, the start, or the motion).
    fn torque_refusal(&self, f: &UrdfFacts, i: usize, need: &Need, default_amplitude: bool) -> ScenarioError {
        let q0: Vec<String> = self.initial.q_rad.iter().map(|q| format!("{q:.4}")).collect();
        let limits = self.actuator.torque_limit_nm;
        let share = URDF_TORQUE_SHARE_OF_LIMIT * limits[i];
        let gravity = need.gravity_start_nm > share || need.gravity_nm > share;
        let friction = self.friction.coulomb_nm.get(i).copied().unwrap_or(0.0);
        let (key, what) = if friction > share {
            (
                "friction.coulomb_nm",
                format!(
                    "its Coulomb friction alone is {friction} N m: give a smaller friction.coulomb_nm (--coulomb or the scenario file), a larger actuator.torque_limit_nm, or a --chain (arm.chain) that ends before it"
                ),
            )
        } else if gravity {
            ("initial.q_rad", "gravity alone needs that much there: give initial.q_rad where it needs less (e.g. the arm hanging or upright), or a larger actuator.torque_limit_nm".to_owned())
        } else {
            ("motion.amplitude_rad_s", "give a smaller motion.amplitude_rad_s or motion.frequency_hz, another initial.q_rad, or a larger actuator.torque_limit_nm".to_owned())
        };
        ScenarioError::invalid(
            key,
            format!(
                "joint {} ({}) of {} needs {:.3} N m at t = {:.2} s of the {}desired motion from initial.q_rad = [{}] (gravity alone up to {:.3} N m), \
                 over {:.0} % of its torque limit {} N m (actuator.torque_limit_nm[{i}]; the rest is kept for the feedback): \
                 the trial would test saturation, not the law; {what}",
                i + 1,
                f.joint_names[i],
                self.arm.describe(),
                need.tau_nm,
                need.t_s,
                if default_amplitude { "default " } else { "" },
                q0.join(", "),
                need.gravity_nm,
                URDF_TORQUE_SHARE_OF_LIMIT * 100.0,
                limits[i],
            ),
        )
    }

    /// Every per-joint array has one value per joint of the arm (after flags or code
    /// changed a resolved scenario).
    pub(super) fn validate_joints(&self) -> Result<(), ScenarioError> {
        let n = self.arm.joints();
        let of_arm = self.arm.describe();
        let mut arrays = vec![
            ("friction.coulomb_nm", self.friction.coulomb_nm.len()),
            ("sensor.encoder_counts", self.sensor.encoder_counts.len()),
            ("actuator.torque_limit_nm", self.actuator.torque_limit_nm.len()),
            ("initial.q_rad", self.initial.q_rad.len()),
            ("initial.dq_rad_s", self.initial.dq_rad_s.len()),
        ];
        arrays.extend(self.friction.static_nm.map(|f| ("friction.static_nm", f.len())));
        arrays.extend(self.controller.kv.map(|k| ("controller.kv", k.len())));
        arrays.extend(self.controller.ki.map(|k| ("controller.ki", k.len())));
        if self.motion.kind == Some(MotionKind::Sines) {
            arrays.push(("motion.amplitude_rad_s", self.motion.amplitude_rad_s.len()));
            arrays.push(("motion.frequency_hz", self.motion.frequency_hz.len()));
            arrays.push(("motion.phase_rad", self.motion.phase_rad.len()));
        }
        match arrays.into_iter().find(|(_, len)| *len != n) {
            Some((field, len)) => Err(ScenarioError::invalid(
                field,
                format!("expected {n} values (one per joint of {of_arm}), got {len}"),
            )),
            None => Ok(()),
        }
    }

    /// The motion the scenario leaves out: the paper's eq. (21) for its arm, a sine per
    /// joint for a URDF arm ([`amplitude_rule`]); a default motion that cannot move a
    /// joint is refused, naming it.
    fn fill_motion(&mut self, facts: Option<&UrdfFacts>, n: usize) -> Result<(), ScenarioError> {
        let zeros = Joints::splat(n, 0.0).unwrap_or_default();
        let m = &mut self.motion;
        let kind = *m.kind.get_or_insert(if facts.is_none() { MotionKind::Eq21 } else { MotionKind::Sines });
        match kind {
            MotionKind::Eq21 if n != 2 => {
                return Err(ScenarioError::invalid(
                    "motion.kind",
                    format!("eq21 is the paper's motion of two joints; {} has {n}: use \"sines\"", self.arm.describe()),
                ));
            }
            MotionKind::Eq21 => {
                if !(m.amplitude_rad_s.is_empty() && m.frequency_hz.is_empty() && m.phase_rad.is_empty()) {
                    return Err(ScenarioError::invalid(
                        "motion",
                        "amplitude_rad_s, frequency_hz and phase_rad are for kind = \"sines\"",
                    ));
                }
            }
            MotionKind::Sines => {
                fill(&mut m.frequency_hz, Joints::splat(n, URDF_MOTION_FREQUENCY_HZ).unwrap_or_default());
                let amplitude = match facts {
                    // frequencies of another count are refused by validate_joints below
                    Some(f) if m.frequency_hz.len() == n => Joints::from_fn_like(&f.velocity_rad_s, |i| {
                        amplitude_rule(f.velocity_rad_s[i], f.position_rad[i], m.frequency_hz[i])
                    }),
                    Some(f) => f.velocity_rad_s.map(|v| URDF_MOTION_SHARE_OF_LIMIT * v),
                    None => Joints::splat(n, 1.0).unwrap_or_default(),
                };
                if m.amplitude_rad_s.is_empty()
                    && let Some(f) = facts
                    && let Some((i, why)) = motionless_joint(f, &amplitude)
                {
                    return Err(ScenarioError::invalid(
                        "motion.amplitude_rad_s",
                        format!(
                            "joint {} ({}) of {}: {why}, so no motion of it is allowed and the trial would \
                             test nothing; the file's <limit> must give the joint a range and a velocity \
                             (edit the URDF), or a --chain (arm.chain) must leave the joint out",
                            i + 1,
                            f.joint_names[i],
                            self.arm.describe()
                        ),
                    ));
                }
                fill(&mut m.amplitude_rad_s, amplitude);
                fill(&mut m.phase_rad, zeros);
            }
        }
        Ok(())
    }

    /// Reads the arm (a relative `arm.urdf` against `dir`), fills every per-joint value
    /// the scenario leaves out with the arm's, and checks that every per-joint array has
    /// one value per joint.
    pub fn resolve(&mut self, dir: Option<&Path>) -> Result<(), ScenarioError> {
        let arm = self.arm.read(dir)?;
        let n = self.arm.joints();
        let facts = self.arm.facts.clone();
        let zeros = Joints::splat(n, 0.0).unwrap_or_default();
        match &facts {
            None => {
                fill(&mut self.friction.coulomb_nm, super::DEFAULT_COULOMB_NM.into());
                fill(&mut self.actuator.torque_limit_nm, super::PAPER_TORQUE_LIMIT_NM.into());
            }
            Some(f) => {
                fill(&mut self.friction.coulomb_nm, f.friction_nm);
                fill(&mut self.actuator.torque_limit_nm, f.effort_nm);
            }
        }
        if self.sensor.encoder_counts.is_empty() {
            self.sensor.encoder_counts = match facts {
                None => super::DEFAULT_ENCODER_COUNTS.into(),
                Some(_) => Joints::splat(n, URDF_ENCODER_COUNTS).unwrap_or_default(),
            };
        }
        fill(&mut self.initial.dq_rad_s, zeros);
        let default_amplitude = self.motion.amplitude_rad_s.is_empty();
        self.fill_motion(facts.as_ref(), n)?;
        let home = match &facts {
            Some(f) if self.motion.kind == Some(MotionKind::Sines) => {
                centred_start(&f.position_rad, &self.motion.motion()).unwrap_or(zeros)
            }
            _ => zeros,
        };
        let default_start = self.initial.q_rad.is_empty();
        fill(&mut self.initial.q_rad, home);
        // every array one value per joint, before the motion is walked
        self.validate_joints()?;
        if let Some(arm) = &arm
            && (default_start || default_amplitude)
        {
            self.fit_torque_limits(arm, default_start, default_amplitude)?;
        }
        if let Some(arm) = arm {
            let inertia = pd_inertia_along(&arm, &self.initial.q_rad, &self.motion.motion());
            if let Some(f) = &mut self.arm.facts {
                f.pd_inertia_kgm2 = inertia;
            }
        }
        Ok(())
    }
}
