//! The in-process trial: the plant's board, the links and the controller in one
//! process, in virtual time, on the lockstep plant's own clock
//! ([`hil_plant::engine::lockstep`]): the controller is reached by a call instead of
//! over Zenoh, and the monitor's [`Collector`] gets the same statuses, traces and end
//! event the monitor process would, so that the summary is made in one place.

pub use hil_common::metrics::TickRecord;
use hil_common::metrics::{Outcome, RunClock, Summary};
use hil_common::scenario::Scenario;
use hil_common::wire::{Command, EndReason, PlantCounters, Sample};
use hil_controller::AnyController;
use hil_monitor::collector::Collector;
use hil_plant::engine::lockstep::Port;
use hil_plant::network::Impairments;
use hil_plant::{Board, BoardConfig};
use std::collections::VecDeque;
use std::time::{Duration, Instant};

/// The lockstep clock's port in one process: the controller answers at once; its traces and
/// the board's statuses go to the collector as they would reach the monitor.
struct InProcess {
    ctl: AnyController,
    answers: VecDeque<(Command, Instant)>,
    col: Collector,
}

impl Port for InProcess {
    fn hand(&mut self, sample: &Sample, _effort: Option<hil_common::joints::Joints<f64>>) -> anyhow::Result<()> {
        // a stale sample gets no answer (the clock knows it from the network)
        if let Ok(out) = self.ctl.step(sample) {
            if let Some(trace) = &out.trace {
                self.col.on_trace(trace);
            }
            self.answers.push_back((out.command, Instant::now()));
        }
        Ok(())
    }

    fn answer(&mut self, _wait: Duration) -> anyhow::Result<Option<(Command, Instant)>> {
        Ok(self.answers.pop_front())
    }

    fn idle(&mut self, _waited: Duration, missing: &[u32], _: bool) -> anyhow::Result<Option<EndReason>> {
        anyhow::bail!("the controller did not answer samples {missing:?}")
    }

    /// A stop request (SIGINT, SIGTERM) ends the trial at the next tick, as the
    /// lockstep plant's does.
    fn interruption(&self) -> Option<EndReason> {
        hil_common::lifecycle::stop_requested().then_some(EndReason::Stopped)
    }

    fn status(&mut self, board: &mut Board, _rtt_ns: u64) -> anyhow::Result<()> {
        self.col.on_status(&board.status(0, 0, 0));
        Ok(())
    }
}

/// Runs the whole trial; `trace` receives the collector's series of the run (one
/// record per tick up to [`hil_monitor::collector::MAX_RECORDS`], evenly thinned past
/// it) when given.
pub fn run_traced(s: &Scenario, trace: Option<&mut Vec<TickRecord>>) -> Summary {
    // the scenario read its arm when it was loaded; a file gone since fails the trial
    let (board_cfg, ctl) = match (BoardConfig::from_scenario(s), AnyController::from_scenario(s)) {
        (Ok(b), Ok(c)) => (b, c),
        (Err(e), _) | (_, Err(e)) => {
            return Collector::on_clock(s, RunClock::InProcess).summary(Some(Outcome::Failed(e.to_string())));
        }
    };
    let mut board = Board::new(board_cfg);
    board.check_integration();
    // the scenario was validated, links included: an ideal link is the only fallback
    let mut net = Impairments::from_scenario(s).unwrap_or_else(|_| {
        Impairments::from_scenario(&Scenario { link: Default::default(), ..s.clone() }).expect("ideal links")
    });
    let mut port = InProcess { ctl, answers: VecDeque::new(), col: Collector::on_clock(s, RunClock::InProcess) };
    let mut c = PlantCounters::default();
    let ran = hil_plant::engine::lockstep::lockstep(
        s.ticks(),
        s.timing.lockstep_pipeline,
        &mut board,
        &mut net,
        &mut port,
        &mut c,
    );
    // a clock that failed ended the trial where it stood: its counters still count
    let (mut reason, failed) = match ran {
        Ok(reason) => (reason, None),
        Err(e) => (EndReason::Stopped, Some(Outcome::Failed(format!("{e:#}")))),
    };
    // the plant process's end-of-trial rule: no command took effect, no control
    reason = board.end_trial(reason, s.ticks());
    board.settle_counters(&mut c);
    port.col.on_end(reason, c);
    if let Some(check) = board.integration_check() {
        port.col.on_integration(check);
    }
    port.col.flush();
    if let Some(trace) = trace {
        trace.extend_from_slice(&port.col.records);
    }
    port.col.summary(failed)
}

/// Runs the whole trial and returns its summary.
pub fn run(s: &Scenario) -> Summary {
    run_traced(s, None)
}
