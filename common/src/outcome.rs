//! How a run ended and which clock drove it, as types: the summary holds these and
//! writes them as the strings users read ("complete", "aborted: plant lost", ...), and
//! reads those strings back (a recording, `summary.json`, a sweep's CSV).

use crate::scenario::ClockMode;
use crate::wire::EndReason;
use serde::{Deserialize, Deserializer, Serialize, Serializer};
use std::fmt;

/// How a run ended.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum Outcome {
    /// The plant ended the trial, for this reason (`complete`, `aborted: stopped`, ...).
    Ended(EndReason),
    /// The plant ran its trial but no command of the controller ever reached it.
    NoCommand {
        /// Ticks the arm spent in the safe state.
        safe_ticks: u64,
        /// Ticks the trial ran.
        ticks: u32,
    },
    /// The plant's token vanished before its end event (and did not come back).
    PlantLost,
    /// The plant left before it started the trial (it did not get its roles: its log
    /// says which it waited for).
    NotStarted,
    /// A recording that ends before its summary section (a killed monitor).
    RecordingCutShort,
    /// The trial could not go on, for this reason (an in-process trial's error).
    Failed(String),
}

const PREFIX: &str = "aborted: ";
const PLANT_LOST: &str = "aborted: plant lost";
const CUT_SHORT: &str = "aborted: recording cut short";
const NOT_STARTED: &str = "aborted: the plant left before starting the trial";

impl Outcome {
    pub const COMPLETE: Outcome = Outcome::Ended(EndReason::Complete);
    pub const STOPPED: Outcome = Outcome::Ended(EndReason::Stopped);

    /// The trial ran to its end.
    pub fn is_complete(&self) -> bool {
        *self == Outcome::COMPLETE
    }

    /// The trial ran to its end, or the user stopped it: not cut short by a fault.
    pub fn ended_normally(&self) -> bool {
        matches!(self, Outcome::Ended(r) if r.is_normal())
    }

    /// Reads back the text [`fmt::Display`] writes.
    pub fn parse(text: &str) -> Option<Outcome> {
        if let Some(r) = EndReason::ALL.iter().find(|r| r.describe() == text) {
            return Some(Outcome::Ended(*r));
        }
        match text {
            PLANT_LOST => return Some(Outcome::PlantLost),
            CUT_SHORT => return Some(Outcome::RecordingCutShort),
            NOT_STARTED => return Some(Outcome::NotStarted),
            _ => {}
        }
        if let Some(rest) = text.strip_prefix(EndReason::NoCommand.describe()) {
            let inner = rest.strip_prefix(" (arm safe for ")?.strip_suffix(" ticks)")?;
            let (safe, ticks) = inner.split_once(" of ")?;
            return Some(Outcome::NoCommand { safe_ticks: safe.parse().ok()?, ticks: ticks.parse().ok()? });
        }
        text.strip_prefix(PREFIX).map(|why| Outcome::Failed(why.to_owned()))
    }
}

impl fmt::Display for Outcome {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Outcome::Ended(r) => f.write_str(r.describe()),
            Outcome::NoCommand { safe_ticks, ticks } => {
                write!(f, "{} (arm safe for {safe_ticks} of {ticks} ticks)", EndReason::NoCommand.describe())
            }
            Outcome::PlantLost => f.write_str(PLANT_LOST),
            Outcome::RecordingCutShort => f.write_str(CUT_SHORT),
            Outcome::NotStarted => f.write_str(NOT_STARTED),
            Outcome::Failed(why) => write!(f, "{PREFIX}{why}"),
        }
    }
}

impl Serialize for Outcome {
    fn serialize<S: Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        s.collect_str(self)
    }
}

impl<'de> Deserialize<'de> for Outcome {
    fn deserialize<D: Deserializer<'de>>(d: D) -> Result<Outcome, D::Error> {
        let text = String::deserialize(d)?;
        Outcome::parse(&text).ok_or_else(|| serde::de::Error::custom(format!("not an outcome: {text:?}")))
    }
}

/// The clock of a run as its summary names it: one of the scenario's two, or the
/// in-process trial of `sim` (virtual time, the controller called, not messaged).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum RunClock {
    Lockstep,
    Realtime,
    InProcess,
}

impl RunClock {
    pub fn name(self) -> &'static str {
        match self {
            RunClock::Lockstep => "lockstep",
            RunClock::Realtime => "realtime",
            RunClock::InProcess => "in-process",
        }
    }
}

impl From<ClockMode> for RunClock {
    fn from(c: ClockMode) -> RunClock {
        match c {
            ClockMode::Lockstep => RunClock::Lockstep,
            ClockMode::Realtime => RunClock::Realtime,
        }
    }
}

impl fmt::Display for RunClock {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_outcome_reads_back_from_its_text() {
        let all = [
            Outcome::COMPLETE,
            Outcome::STOPPED,
            Outcome::Ended(EndReason::ForgedSample),
            Outcome::Ended(EndReason::NoCommand),
            Outcome::NoCommand { safe_ticks: 3996, ticks: 4000 },
            Outcome::PlantLost,
            Outcome::NotStarted,
            Outcome::RecordingCutShort,
            Outcome::Failed("the controller did not answer samples [3]".into()),
        ];
        for o in all {
            let text = o.to_string();
            assert_eq!(Outcome::parse(&text), Some(o.clone()), "{text}");
            let json = serde_json::to_string(&o).unwrap();
            assert_eq!(json, serde_json::to_string(&text).unwrap());
            assert_eq!(serde_json::from_str::<Outcome>(&json).unwrap(), o);
        }
        assert_eq!(Outcome::COMPLETE.to_string(), "complete");
        assert_eq!(Outcome::parse("finished"), None);
        assert!(Outcome::STOPPED.ended_normally() && !Outcome::STOPPED.is_complete());
        assert!(!Outcome::PlantLost.ended_normally());
    }

    #[test]
    fn clocks_keep_their_names() {
        for (c, name) in
            [(RunClock::Lockstep, "lockstep"), (RunClock::Realtime, "realtime"), (RunClock::InProcess, "in-process")]
        {
            assert_eq!(serde_json::to_string(&c).unwrap(), format!("\"{name}\""));
            assert_eq!(c.to_string(), name);
        }
    }
}
