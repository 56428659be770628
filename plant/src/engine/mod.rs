//! The trial engine: one board, one clock, and one place where a tick happens.
//!
//! Every trial is [`run`] with a [`Clock`]: `hilbench sim` and the lockstep plant
//! process with the lockstep clock ([`lockstep`], virtual time), the real-time plant
//! process with its clock of absolute deadlines (`process`), `hilbench rerun` with the
//! replay of a recording's inputs.
//!
//! Inputs: the clock (what tick k puts out and takes in). State: the board. Outputs: a
//! status per tick through the clock, and how the trial ended. At tick k (0..=n) the
//! engine asks the clock for a reason to stop, has it put out sample k and status k and
//! take the inputs that act in [t_k, t_k+1]; then the board integrates that interval.
//! What ends a trial is decided here, for every clock:
//! - an interruption seen before tick k (a stop, a second role): status k, the arm made
//!   safe;
//! - an end the clock meets while it takes the inputs (a lost, silent or forging
//!   controller; a stop seen while it waits for them, which real time looks for
//!   before every tick but the last: a stop once tick n's sample is out lets the trial
//!   complete): the arm made safe, tick k's status already out;
//! - the board's own end in [t_k, t_k+1] (a faulty command: the interval integrated
//!   with the arm safe; a divergence or a failed integration: the last finite state
//!   held): tick k+1 is the last, its status out (and, as the clock does it, its sample:
//!   [`Clock::end_sample`]);
//! - tick n's inputs taken (at the end: the answers still in flight): complete.
//!   [`Board::end_trial`] then decides whether a complete trial controlled the arm.

pub mod lockstep;

use crate::board::Board;
use hil_common::wire::EndReason;

/// The tick the engine is at.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Tick {
    pub k: u32,
    /// k = n: the trial's last tick (no interval follows it).
    pub last: bool,
}

/// What a clock does at each tick: the engine calls these in this order.
pub trait Clock {
    /// Before tick k: a reason to end the trial now (a stop request, a second role).
    fn interruption(&mut self) -> Option<EndReason>;
    /// Tick k's sample ([`Board::latch`]) out to the controller, as the clock's links
    /// deliver it.
    fn sample(&mut self, tick: Tick, board: &mut Board) -> anyhow::Result<()>;
    /// The status of the board at its tick.
    fn status(&mut self, board: &mut Board) -> anyhow::Result<()>;
    /// The sample of the tick a board's end ends the trial at, before its status. None
    /// by default: lockstep hands out nothing after the board's end, so that such a
    /// trial's results are those it always had (the monitor waits for no trace of that
    /// tick). Real time puts it out as at every tick (the
    /// monitor has its trace); the replay answers it where the recorded run did.
    fn end_sample(&mut self, _tick: Tick, _board: &mut Board) -> anyhow::Result<()> {
        Ok(())
    }
    /// The inputs that act in [t_k, t_k+1] delivered to the board (at the last tick:
    /// the answers still to come, not delivered). Some(reason): the trial ends now.
    fn inputs(&mut self, tick: Tick, board: &mut Board) -> anyhow::Result<Option<EndReason>>;
}

/// Runs a trial of `ticks` ticks on `clock` to its end.
pub fn run(ticks: u32, board: &mut Board, clock: &mut impl Clock) -> anyhow::Result<EndReason> {
    for k in 0..=ticks {
        let tick = Tick { k, last: k == ticks };
        if let Some(r) = clock.interruption() {
            // every tick up to the last has its status (the recording's contract)
            clock.status(board)?;
            board.end_safe();
            return Ok(r);
        }
        clock.sample(tick, board)?;
        clock.status(board)?;
        if let Some(r) = clock.inputs(tick, board)? {
            board.end_safe();
            return Ok(r);
        }
        if tick.last {
            break;
        }
        // a faulty command ends the trial once its interval is integrated (safe), a
        // divergence where it happened: the tick it ends at is the trial's last
        let fault = board.fault_end();
        let interval = board.advance();
        if let Some(end) = fault.or_else(|| interval.end()) {
            clock.end_sample(Tick { k: k + 1, last: true }, board)?;
            clock.status(board)?;
            return Ok(end);
        }
    }
    Ok(EndReason::Complete)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::board::BoardConfig;
    use hil_common::scenario::Scenario;
    use hil_common::wire::Command;

    /// A clock that answers each sample with a torque at once (`bad_at`: a NaN torque
    /// for that tick), and asks to stop before tick `stop_at`.
    struct Scripted {
        samples: Vec<u32>,
        statuses: Vec<u32>,
        bad_at: Option<u32>,
        stop_at: Option<u32>,
        end_at: Option<u32>,
        k: u32,
    }

    impl Clock for Scripted {
        fn interruption(&mut self) -> Option<EndReason> {
            (Some(self.k) == self.stop_at).then_some(EndReason::Stopped)
        }
        fn sample(&mut self, tick: Tick, board: &mut Board) -> anyhow::Result<()> {
            assert_eq!(board.tick(), tick.k);
            self.samples.push(tick.k);
            self.k = tick.k;
            Ok(())
        }
        fn status(&mut self, board: &mut Board) -> anyhow::Result<()> {
            self.statuses.push(board.tick());
            Ok(())
        }
        fn end_sample(&mut self, tick: Tick, board: &mut Board) -> anyhow::Result<()> {
            self.sample(tick, board)
        }
        fn inputs(&mut self, tick: Tick, board: &mut Board) -> anyhow::Result<Option<EndReason>> {
            if Some(tick.k) == self.end_at {
                return Ok(Some(EndReason::NoAnswer));
            }
            let tau = if Some(tick.k) == self.bad_at { f64::NAN } else { 1.0 };
            let arrival_ns = board.grid().t_ns(tick.k);
            board.receive(Command { seq: tick.k, tick: tick.k, tau_nm: [tau, 0.0].into() }, &[arrival_ns]);
            self.k = tick.k + 1;
            Ok(None)
        }
    }

    /// The trial's end, the ticks of its statuses and the board; each tick with a status
    /// had its sample, but one an interruption ended.
    fn trial(bad_at: Option<u32>, stop_at: Option<u32>, end_at: Option<u32>) -> (EndReason, Vec<u32>, Board) {
        let mut board = Board::new(BoardConfig::from_scenario(&Scenario::default()).unwrap());
        let mut clock = Scripted { samples: Vec::new(), statuses: Vec::new(), bad_at, stop_at, end_at, k: 0 };
        let end = run(10, &mut board, &mut clock).unwrap();
        let mut sampled = clock.samples.clone();
        if end == EndReason::Stopped {
            sampled.push(board.tick());
        }
        assert_eq!(sampled, clock.statuses);
        (end, clock.statuses, board)
    }

    #[test]
    fn each_end_of_a_trial_is_the_engines() {
        let (end, statuses, board) = trial(None, None, None);
        assert_eq!((end, statuses, board.tick()), (EndReason::Complete, (0..=10).collect(), 10));
        assert!(!board.is_safe());
        // a stop before tick 4: tick 4's status, the arm safe, no interval integrated after it
        let (end, statuses, board) = trial(None, Some(4), None);
        assert_eq!((end, statuses, board.tick()), (EndReason::Stopped, (0..=4).collect(), 4));
        // safe by the trial's end, not by a trip of the watchdog
        assert_eq!((board.is_safe(), board.trips), (true, 0));
        // a faulty command taken at tick 6: its interval integrated safe, tick 7 the last
        let (end, statuses, board) = trial(Some(6), None, None);
        assert_eq!((end, statuses, board.tick()), (EndReason::ControllerFault, (0..=7).collect(), 7));
        assert_eq!((board.is_safe(), board.trips), (true, 1));
        // an end the clock meets while it takes tick 2's inputs: the arm safe at tick 2
        let (end, statuses, board) = trial(None, None, Some(2));
        assert_eq!((end, statuses, board.tick()), (EndReason::NoAnswer, (0..=2).collect(), 2));
        assert_eq!((board.is_safe(), board.trips), (true, 0));
    }

    /// A clock that keeps [`Clock::end_sample`]'s default (lockstep's): the tick a
    /// board's end ends the trial at has its status and no sample.
    struct WithoutEndSample(Scripted);

    impl Clock for WithoutEndSample {
        fn interruption(&mut self) -> Option<EndReason> {
            self.0.interruption()
        }
        fn sample(&mut self, tick: Tick, board: &mut Board) -> anyhow::Result<()> {
            self.0.sample(tick, board)
        }
        fn status(&mut self, board: &mut Board) -> anyhow::Result<()> {
            self.0.status(board)
        }
        fn inputs(&mut self, tick: Tick, board: &mut Board) -> anyhow::Result<Option<EndReason>> {
            self.0.inputs(tick, board)
        }
    }

    #[test]
    fn by_default_the_last_tick_of_a_board_end_has_no_sample() {
        let mut board = Board::new(BoardConfig::from_scenario(&Scenario::default()).unwrap());
        let scripted =
            Scripted { samples: Vec::new(), statuses: Vec::new(), bad_at: Some(6), stop_at: None, end_at: None, k: 0 };
        let mut clock = WithoutEndSample(scripted);
        assert_eq!(run(10, &mut board, &mut clock).unwrap(), EndReason::ControllerFault);
        assert_eq!((clock.0.samples, clock.0.statuses), ((0..=6).collect(), (0..=7).collect()));
    }
}
