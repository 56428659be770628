//! `[arm]` and `[motion]`: which arm the bench emulates (the paper's, or any serial arm
//! from a URDF file) and the desired motion of its joints; and how the arm fills in
//! every per-joint value a scenario leaves out.

use super::{Gains, Law, Scenario, ScenarioError, finite_in};
use crate::arm::ArmParams;
use crate::joints::Joints;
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
}

/// `[arm]`: the paper's arm (its parameters, Table 1 by default), or `urdf = "FILE"`
/// with an optional `chain = ["BASE", "TIP"]` and `g_m_s2` (gravity along the base's
/// -z; default 9.81).
#[derive(Debug, Clone, PartialEq)]
pub struct ArmSection {
    /// The URDF file (absolute once the scenario is read); None: the paper's arm.
    pub urdf: Option<PathBuf>,
    pub chain: Option<(String, String)>,
    /// The paper's arm's parameters; for a URDF arm only `g_m_s2` counts.
    pub params: ArmParams,
    /// Filled in when the scenario is read (not written out).
    pub facts: Option<UrdfFacts>,
}

impl Default for ArmSection {
    fn default() -> Self {
        ArmSection { urdf: None, chain: None, params: ArmParams::PAPER, facts: None }
    }
}

#[derive(Deserialize)]
struct RawArm {
    urdf: Option<PathBuf>,
    chain: Option<(String, String)>,
    #[serde(flatten)]
    params: BTreeMap<String, f64>,
}

impl<'de> Deserialize<'de> for ArmSection {
    fn deserialize<D: serde::Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        use serde::de::Error;
        let raw = RawArm::deserialize(d)?;
        let mut a = ArmSection { urdf: raw.urdf, chain: raw.chain, ..ArmSection::default() };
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
                D::Error::custom(format!("unknown field `{name}`, expected urdf, chain or one of {}", names.join(", ")))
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

    /// The URDF arm, read from its file, with the scenario's gravity.
    pub fn serial_arm(&self) -> Result<Option<SerialArm>, ScenarioError> {
        let Some(path) = &self.urdf else { return Ok(None) };
        let chain = self.chain.as_ref();
        let mut arm = SerialArm::from_urdf_file(path, chain.map(|c| c.0.as_str()), chain.map(|c| c.1.as_str()))
            .map_err(|e| ScenarioError::invalid("arm.urdf", e.to_string()))?;
        arm.set_gravity(self.params.g_m_s2);
        Ok(Some(arm))
    }

    /// Reads the URDF (a relative path against `dir`) and keeps what the scenario's
    /// defaults need.
    fn read(&mut self, dir: Option<&Path>) -> Result<Option<SerialArm>, ScenarioError> {
        let Some(path) = &self.urdf else { return Ok(None) };
        if path.is_relative()
            && let Some(dir) = dir
        {
            let joined = dir.join(path);
            self.urdf = Some(std::path::absolute(&joined).unwrap_or(joined));
        }
        finite_in("arm.g_m_s2", self.params.g_m_s2, 0.0, 1e3, "finite and in [0, 1000] m/s^2")?;
        let Some(arm) = self.serial_arm()? else { return Ok(None) };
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
            let limit = limits.map_or(1e3, |l| l[i]);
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
        let ((lower, upper), s) = (limits[i], sines[i]);
        let period_s = if s.frequency_hz > 0.0 { 1.0 / s.frequency_hz } else { 0.0 };
        let (lo, hi) = s.position_range(0.0, period_s);
        if !(lower.is_finite() && upper.is_finite()) {
            return 0.0;
        }
        let clear = URDF_START_CLEARANCE * (upper - lower);
        let (from, to) = (lower + clear - lo, upper - clear - hi);
        if from <= to { 0.0_f64.clamp(from, to) } else { (from + to) / 2.0 }
    }))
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
        let q = sines.zip_map(q0, |s, q0| {
            let w = std::f64::consts::TAU * s.frequency_hz;
            let moved = if w > 0.0 {
                s.amplitude_rad_s / w * (s.phase_rad.cos() - (w * t + s.phase_rad).cos())
            } else {
                s.amplitude_rad_s * s.phase_rad.sin() * t
            };
            q0 + moved
        });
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

    /// Reads the arm (a relative `arm.urdf` against `dir`), fills every per-joint value
    /// the scenario leaves out with the arm's, and checks that every per-joint array has
    /// one value per joint.
    pub fn resolve(&mut self, dir: Option<&Path>) -> Result<(), ScenarioError> {
        let arm = self.arm.read(dir)?;
        let n = self.arm.joints();
        let facts = self.arm.facts.clone();
        let fill = |xs: &mut Joints<f64>, default: Joints<f64>| {
            if xs.is_empty() {
                *xs = default;
            }
        };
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
                let amplitude = match &facts {
                    Some(f) => f.velocity_rad_s.map(|v| URDF_MOTION_SHARE_OF_LIMIT * v),
                    None => Joints::splat(n, 1.0).unwrap_or_default(),
                };
                fill(&mut m.amplitude_rad_s, amplitude);
                fill(&mut m.frequency_hz, Joints::splat(n, URDF_MOTION_FREQUENCY_HZ).unwrap_or_default());
                fill(&mut m.phase_rad, zeros);
            }
        }
        let home = match &facts {
            Some(f) if self.motion.kind == Some(MotionKind::Sines) => {
                centred_start(&f.position_rad, &self.motion.motion()).unwrap_or(zeros)
            }
            _ => zeros,
        };
        fill(&mut self.initial.q_rad, home);
        // every array one value per joint, before the motion is walked
        self.validate_joints()?;
        if let Some(arm) = arm {
            let inertia = pd_inertia_along(&arm, &self.initial.q_rad, &self.motion.motion());
            if let Some(f) = &mut self.arm.facts {
                f.pd_inertia_kgm2 = inertia;
            }
        }
        Ok(())
    }
}
