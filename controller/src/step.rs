//! What one step of a controller takes and gives, whatever computes it: a sample's
//! freshness and its joint angles in, the command and the trace (or why there is none)
//! out. The bench's controller ([`crate::control`]) and a controller of one's own
//! ([`crate::api`]) share these.

use hil_common::joints::Joints;
use hil_common::wire::{Command, ControllerTrace, Sample, counts_to_rad};

/// Why a sample produced no command.
#[derive(Debug, Clone, Copy, PartialEq, thiserror::Error)]
pub enum StepError {
    #[error("sample of tick {tick} is not newer than tick {newest} already used")]
    Stale { tick: u32, newest: u32 },
    #[error("sample of tick {0} lacks the exact state this scenario needs")]
    MissingExact(u32),
    #[error("no answer to the sample of tick {0}")]
    Unanswered(u32),
    #[error("sample of tick {tick} carries {got} joints; the bench's arm has {expected}")]
    Joints { tick: u32, got: usize, expected: usize },
}

/// A sample is fresh if it is newer than the newest one used (`newest`); else stale.
pub fn check_fresh(newest: Option<u32>, tick: u32) -> Result<(), StepError> {
    match newest {
        Some(newest) if tick <= newest => Err(StepError::Stale { tick, newest }),
        _ => Ok(()),
    }
}

/// The joint angles of a sample: its encoder counts (`counts_per_rev`), or its exact
/// state where the scenario has no encoder; a sample of another number of joints than
/// `joints` is refused.
pub fn position_rad(counts_per_rev: Option<Joints<i64>>, joints: usize, s: &Sample) -> Result<Joints<f64>, StepError> {
    if s.joints() != joints {
        return Err(StepError::Joints { tick: s.tick, got: s.joints(), expected: joints });
    }
    match (counts_per_rev, &s.exact) {
        (Some(n), _) => Ok(s.counts.zip_map(&n, counts_to_rad)),
        (None, Some(e)) => Ok(e.q_rad),
        (None, None) => Err(StepError::MissingExact(s.tick)),
    }
}

/// The command for the plant and the trace for the monitor.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct StepOutput {
    pub command: Command,
    /// What the controller saw, for the monitor (None: a controller that tells nothing).
    pub trace: Option<ControllerTrace>,
}
