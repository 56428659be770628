//! The in-process trial: the plant's board, the links and the controller in one loop,
//! in virtual time. The lockstep plant process runs the same board, the same links
//! ([`hil_plant::network`]) and the same controller, split over three processes.

pub use hil_common::metrics::TickRecord;
use hil_common::metrics::{Summary, Tracking};
use hil_common::scenario::Scenario;
use hil_common::time::Tick;
use hil_common::wire::LinkCounts;
use hil_controller::AnyController;
use hil_plant::network::{Impairments, InFlight, SensorQueue};
use hil_plant::{Board, BoardConfig};

/// Clock name of the in-process trial in the summary.
pub const IN_PROCESS_CLOCK: &str = "in-process";

struct Trial<'a> {
    board: Board,
    ctl: AnyController,
    net: Impairments,
    tracking: Tracking,
    links: LinkCounts,
    last_measured: [f64; 2],
    trace: Option<&'a mut Vec<TickRecord>>,
}

impl Trial<'_> {
    /// The controller gets a sample; its command goes back over the command link
    /// (unless the trial is over: `deliver` false).
    fn controller_gets(&mut self, d: InFlight, deliver: bool) {
        match self.ctl.step(&d.sample) {
            Ok(out) => {
                self.tracking.record_measured(out.trace.error_rad_s);
                self.last_measured = out.trace.error_rad_s;
                let arrivals = self.net.command_arrivals(d.sample.tick, d.at_ns);
                LinkCounts::count(&mut self.links.commands_lost, &mut self.links.commands_duplicated, arrivals.len());
                if deliver {
                    for a in arrivals {
                        self.board.deliver(out.command, a);
                    }
                }
            }
            Err(_) => self.links.samples_stale += 1,
        }
    }
}

/// Runs the whole trial; `trace` receives one record per tick when given.
pub fn run_traced(s: &Scenario, trace: Option<&mut Vec<TickRecord>>) -> Summary {
    let board = Board::new(BoardConfig::from_scenario(s));
    let grid = board.grid();
    // the scenario was validated, links included: an ideal link is the only fallback
    let net = Impairments::from_scenario(s).unwrap_or_else(|_| {
        Impairments::from_scenario(&Scenario { link: Default::default(), ..s.clone() }).expect("ideal links")
    });
    let mut t = Trial {
        board,
        ctl: AnyController::from_scenario(s),
        net,
        tracking: Tracking::new(grid),
        links: LinkCounts::default(),
        last_measured: [f64::NAN; 2],
        trace,
    };
    let mut queue = SensorQueue::default();
    let n = s.ticks();
    let mut outcome = "complete";
    for k in 0..=n {
        let status = t.board.status(0, 0, 0);
        t.tracking.record_true(Tick(k), status.dq_rad_s);
        t.net.send(&mut queue, t.board.latch(), grid.t_ns(Tick(k)), &mut t.links);
        // everything the controller receives before t_k+1 may act within [t_k, t_k+1]
        while let Some(d) = queue.pop_due(Some(grid.t_ns(Tick(k + 1)))) {
            t.controller_gets(d, k < n);
        }
        if let Some(tr) = t.trace.as_deref_mut() {
            let qd = hil_common::trajectory::desired_velocity(t.tracking.t_s(Tick(k)));
            tr.push(TickRecord {
                tick: k,
                t_s: t.tracking.t_s(Tick(k)),
                error_true_rad_s: [qd[0] - status.dq_rad_s[0], qd[1] - status.dq_rad_s[1]],
                error_measured_rad_s: t.last_measured,
                tau_applied_nm: status.tau_applied_nm,
            });
        }
        if k < n {
            let r = t.board.advance();
            t.tracking.record_interval(r.saturated, r.safe);
            if r.diverged {
                outcome = "diverged";
                break;
            }
        }
    }
    // samples still in flight at T reach the controller; their commands come too late
    while let Some(d) = queue.pop_due(None) {
        t.controller_gets(d, false);
    }
    t.links.commands_stale = t.board.stale;
    t.links.commands_late = t.board.late;
    Summary {
        controller: s.controller.law.name().into(),
        clock: IN_PROCESS_CLOCK.into(),
        duration_s: s.duration_s,
        ticks: n,
        seed: s.seed,
        tracking: t.tracking.finish(n),
        watchdog_trips: t.board.trips,
        link: t.links,
        outcome: outcome.into(),
        timing: None,
    }
}

/// Runs the whole trial and returns its summary.
pub fn run(s: &Scenario) -> Summary {
    run_traced(s, None)
}
