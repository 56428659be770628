//! The scenario flags shared by `sim` and `run`: a flag overrides the scenario file,
//! which overrides the defaults.

use clap::Args;
use hil_common::joints::Joints;
use hil_common::scenario::{Actuation, Arith, Law, Scenario, ScenarioError, VelocitySource};
use std::path::PathBuf;
use std::str::FromStr;

/// Parses "A,B,..." into one value per joint (the scenario checks the count).
fn per_joint<T: FromStr + Copy + Default>(s: &str) -> Result<Joints<T>, String> {
    let parts: Result<Vec<T>, _> = s.split(',').map(str::trim).map(str::parse).collect();
    match parts {
        Ok(v) if !v.is_empty() => Joints::from_slice(&v).map_err(|e| e.to_string()),
        _ => Err(format!("expected one number per joint, A,B,..., got `{s}`")),
    }
}

/// Parses "BASE,TIP".
pub(crate) fn chain(s: &str) -> Result<(String, String), String> {
    match s.split(',').map(str::trim).collect::<Vec<_>>().as_slice() {
        [b, t] if !b.is_empty() && !t.is_empty() => Ok((b.to_string(), t.to_string())),
        _ => Err(format!("expected two link names BASE,TIP, got `{s}`")),
    }
}

#[derive(Debug, Clone, Default, Args)]
pub struct ScenarioArgs {
    /// Scenario file (TOML); flags override it.
    #[arg(long, value_name = "FILE")]
    pub scenario: Option<PathBuf>,
    /// The arm: `paper` (the paper's two-link arm) or a URDF file; its per-joint
    /// defaults (limits, friction, gains, motion) replace the scenario's.
    #[arg(long, value_name = "FILE.urdf|paper")]
    pub arm: Option<String>,
    /// The serial chain of a URDF arm, from link BASE to link TIP (default: the root to
    /// the end of the longest chain of revolute joints).
    #[arg(long, value_name = "BASE,TIP", value_parser = chain, requires = "arm")]
    pub chain: Option<(String, String)>,
    /// A URDF link whose principal moments break the triangle inequality beyond rounding
    /// (5 %) gets their mean in each instead of being refused (`arm.balance_inertia`).
    #[arg(long)]
    pub balance_inertia: bool,
    /// Velocity controller (section 3).
    #[arg(long, value_enum)]
    pub controller: Option<Law>,
    /// Trial duration T (s); default 10.
    #[arg(long, value_name = "SECONDS", allow_negative_numbers = true)]
    pub duration: Option<f64>,
    /// Velocity the controller uses.
    #[arg(long, value_enum)]
    pub velocity: Option<VelocitySource>,
    /// Encoder counts per revolution per joint; all 0 = no quantization.
    #[arg(long, value_name = "N1,N2,..", value_parser = per_joint::<i64>, allow_hyphen_values = true)]
    pub encoder_counts: Option<Joints<i64>>,
    /// Coulomb friction per joint (N m); all 0 turns it off.
    #[arg(long, value_name = "F1,F2,..", value_parser = per_joint::<f64>, allow_hyphen_values = true)]
    pub coulomb: Option<Joints<f64>>,
    /// Static (breakaway) friction per joint (N m), at least the Coulomb level: stiction
    /// with a Stribeck curve down to the Coulomb level.
    #[arg(long, value_name = "F1,F2,..", value_parser = per_joint::<f64>, allow_hyphen_values = true)]
    pub static_friction: Option<Joints<f64>>,
    /// Controller compute time c (us), in virtual time.
    #[arg(long, value_name = "U", allow_negative_numbers = true)]
    pub compute_time_us: Option<f64>,
    /// Extra command delay of K whole ticks.
    #[arg(long, value_name = "K")]
    pub delay_ticks: Option<u32>,
    /// When a command takes effect after it arrives.
    #[arg(long, value_enum)]
    pub actuation: Option<Actuation>,
    /// Real time: wait this long for a lost peer to come back (ms; 0 = give up at once).
    #[arg(long, value_name = "MS")]
    pub reconnect_ms: Option<u32>,
    /// The controller's arithmetic.
    #[arg(long, value_enum)]
    pub arith: Option<Arith>,
    /// Sensor link (plant -> controller) in netem's words, e.g. "delay 1ms 0.5ms distribution normal loss 1%".
    #[arg(long, value_name = "SPEC", allow_hyphen_values = true)]
    pub sensor_link: Option<String>,
    /// Command link (controller -> plant) in netem's words.
    #[arg(long, value_name = "SPEC", allow_hyphen_values = true)]
    pub command_link: Option<String>,
    /// Compute time drawn like a link's delay, on top of --compute-time-us, e.g. "delay 200us 50us".
    #[arg(long, value_name = "SPEC", allow_hyphen_values = true)]
    pub compute_link: Option<String>,
    /// Seed of everything random in the run.
    #[arg(long, value_name = "N")]
    pub seed: Option<u64>,
}

impl ScenarioArgs {
    /// Defaults, then the file, then the flags; validated.
    pub fn resolve(&self) -> Result<Scenario, ScenarioError> {
        // reading the scenario and its arm may block (a FIFO): a signal still stops it
        let _stoppable = hil_common::lifecycle::exit_on_stop_while();
        // the friction of --coulomb before the scenario is resolved: a URDF arm's default
        // trial is fitted to its torque limits with the friction it will run with; and
        // --balance-inertia, which the URDF is read with
        let before = |s: &mut Scenario| {
            if let Some(v) = self.coulomb {
                s.friction.coulomb_nm = v;
            }
            s.arm.balance_inertia |= self.balance_inertia;
        };
        if self.balance_inertia && self.arm.is_none() && self.scenario.is_none() {
            return Err(ScenarioError::Invalid {
                field: "--balance-inertia".into(),
                message: "is about a URDF arm's links: give --arm FILE.urdf (or a --scenario with one)".into(),
            });
        }
        let mut s = match &self.scenario {
            // the file's own arm when --arm does not replace it (a count for another arm
            // would be refused against the file's)
            Some(p) if self.arm.is_none() => Scenario::from_file_with(p, &before)?,
            Some(p) => Scenario::from_file(p)?,
            None => Scenario::default(),
        };
        if let Some(arm) = &self.arm {
            s = s.with_arm_and(arm, self.chain.clone(), &before)?;
        }
        if let Some(v) = self.controller {
            s.controller.law = v;
        }
        if let Some(v) = self.duration {
            s.duration_s = v;
        }
        if let Some(v) = self.velocity {
            s.controller.velocity = v;
        }
        if let Some(v) = self.encoder_counts {
            s.sensor.encoder_counts = v;
        }
        if let Some(v) = self.static_friction {
            s.friction.static_nm = Some(v);
        }
        if let Some(v) = self.coulomb {
            s.friction.coulomb_nm = v;
        }
        if let Some(v) = self.compute_time_us {
            s.timing.compute_time_us = v;
        }
        if let Some(v) = self.delay_ticks {
            s.timing.delay_ticks = v;
        }
        if let Some(v) = self.reconnect_ms {
            s.timing.reconnect_ms = v;
        }
        if let Some(v) = self.actuation {
            s.timing.actuation = v;
        }
        if let Some(v) = self.arith {
            s.controller.arith = v;
        }
        if let Some(v) = &self.sensor_link {
            s.link.sensor.netem = v.clone();
        }
        if let Some(v) = &self.command_link {
            s.link.command.netem = v.clone();
        }
        if let Some(v) = &self.compute_link {
            s.link.compute.netem = v.clone();
        }
        if let Some(v) = self.seed {
            s.seed = v;
        }
        s.validate()?;
        Ok(s)
    }
}
