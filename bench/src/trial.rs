//! The in-process trial: the plant's board, the links and the controller in one
//! process, in virtual time, through the lockstep plant's own schedule
//! ([`hil_plant::schedule::lockstep`]): the controller is reached by a call instead of
//! over Zenoh, and the summary is accumulated here instead of at the monitor.

pub use hil_common::metrics::TickRecord;
use hil_common::metrics::{Summary, Tracking};
use hil_common::scenario::Scenario;
use hil_common::wire::{Command, EndReason, PlantCounters, Sample, flags};
use hil_controller::AnyController;
use hil_plant::network::Impairments;
use hil_plant::schedule::Port;
use hil_plant::{Board, BoardConfig};
use std::collections::VecDeque;
use std::time::{Duration, Instant};

/// Clock name of the in-process trial in the summary.
pub const IN_PROCESS_CLOCK: &str = "in-process";

/// The schedule's port in one process: the controller answers at once; each status is
/// accumulated as the monitor accumulates the statuses it receives.
struct InProcess<'a> {
    ctl: AnyController,
    answers: VecDeque<(Command, Instant)>,
    tracking: Tracking,
    last_measured: [f64; 2],
    trace: Option<&'a mut Vec<TickRecord>>,
}

impl Port for InProcess<'_> {
    fn hand(&mut self, sample: &Sample) -> anyhow::Result<()> {
        // a stale sample gets no answer (the schedule knows it from the network)
        if let Ok(out) = self.ctl.step(sample) {
            if let Some(trace) = out.trace {
                self.tracking.record_measured(trace.error_rad_s);
                self.last_measured = trace.error_rad_s;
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

    fn interruption(&self) -> Option<EndReason> {
        None
    }

    fn status(&mut self, board: &Board, _rtt_ns: u64) -> anyhow::Result<()> {
        let st = board.status(0, 0, 0);
        if st.tick > 0 {
            // the status of tick k describes the interval [t_k-1, t_k]
            let sat = [st.flags & flags::SATURATED_1 != 0, st.flags & flags::SATURATED_2 != 0];
            self.tracking.record_interval(sat, st.flags & flags::SAFE != 0);
        }
        self.tracking.record_true(st.tick, st.dq_rad_s);
        if let Some(tr) = self.trace.as_deref_mut() {
            let t_s = self.tracking.t_s(st.tick);
            let qd = hil_common::trajectory::desired_velocity(t_s);
            tr.push(TickRecord {
                tick: st.tick,
                t_s,
                error_true_rad_s: [qd[0] - st.dq_rad_s[0], qd[1] - st.dq_rad_s[1]],
                error_measured_rad_s: self.last_measured,
                tau_applied_nm: st.tau_applied_nm,
            });
        }
        Ok(())
    }
}

/// Runs the whole trial; `trace` receives one record per tick when given.
pub fn run_traced(s: &Scenario, trace: Option<&mut Vec<TickRecord>>) -> Summary {
    let mut board = Board::new(BoardConfig::from_scenario(s));
    // the scenario was validated, links included: an ideal link is the only fallback
    let mut net = Impairments::from_scenario(s).unwrap_or_else(|_| {
        Impairments::from_scenario(&Scenario { link: Default::default(), ..s.clone() }).expect("ideal links")
    });
    let mut port = InProcess {
        ctl: AnyController::from_scenario(s),
        answers: VecDeque::new(),
        tracking: Tracking::new(board.grid()),
        last_measured: [f64::NAN; 2],
        trace,
    };
    let mut c = PlantCounters::default();
    let n = s.ticks();
    let outcome =
        match hil_plant::schedule::lockstep(n, s.timing.lockstep_pipeline, &mut board, &mut net, &mut port, &mut c) {
            Ok(reason) => reason.describe().to_owned(),
            Err(e) => format!("aborted: {e:#}"),
        };
    let mut link = c.link;
    link.commands_stale = board.stale;
    link.commands_late = board.late;
    Summary {
        controller: s.controller.law.name().into(),
        clock: IN_PROCESS_CLOCK.into(),
        duration_s: s.duration_s,
        ticks: n,
        seed: s.seed,
        tracking: port.tracking.finish(n),
        watchdog_trips: board.trips,
        link,
        outcome,
        timing: None,
    }
}

/// Runs the whole trial and returns its summary.
pub fn run(s: &Scenario) -> Summary {
    run_traced(s, None)
}
