//! The in-process trial: the plant's board and the controller in one loop, with the
//! scenario's compute time and extra delay in virtual time. The process version runs
//! the same board and controller code, split over three processes.

use hil_common::metrics::{Summary, Tracking};
use hil_common::scenario::Scenario;
use hil_common::time::Tick;
use hil_controller::AnyController;
use hil_plant::{Board, BoardConfig};

/// Clock name of the in-process trial in the summary.
pub const IN_PROCESS_CLOCK: &str = "in-process";

/// One tick of an in-process trial, for figures and tests.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TickRecord {
    pub tick: u32,
    pub t_s: f64,
    /// True velocity error qd' - q' at t_k.
    pub error_true_rad_s: [f64; 2],
    /// The error the controller computed from its estimate.
    pub error_measured_rad_s: [f64; 2],
    pub tau_applied_nm: [f64; 2],
}

/// Runs the whole trial; `trace` receives one record per tick when given.
pub fn run_traced(s: &Scenario, mut trace: Option<&mut Vec<TickRecord>>) -> Summary {
    let mut board = Board::new(BoardConfig::from_scenario(s));
    let mut ctl = AnyController::from_scenario(s);
    let grid = board.grid();
    let mut tracking = Tracking::new(grid);
    let n = s.ticks();
    let latency_ns = s.timing.command_latency_ns();
    let mut outcome = "complete";
    for k in 0..=n {
        let status = board.status(0, 0);
        tracking.record_true(Tick(k), status.dq_rad_s);
        let sample = board.latch();
        let measured = match ctl.step(&sample) {
            Ok(out) => {
                tracking.record_measured(out.trace.error_rad_s);
                board.deliver(out.command, grid.t_ns(Tick(k)) + latency_ns);
                out.trace.error_rad_s
            }
            Err(_) => [f64::NAN; 2],
        };
        if let Some(tr) = trace.as_deref_mut() {
            let qd = hil_common::trajectory::desired_velocity(tracking.t_s(Tick(k)));
            tr.push(TickRecord {
                tick: k,
                t_s: tracking.t_s(Tick(k)),
                error_true_rad_s: [qd[0] - status.dq_rad_s[0], qd[1] - status.dq_rad_s[1]],
                error_measured_rad_s: measured,
                tau_applied_nm: status.tau_applied_nm,
            });
        }
        if k < n {
            let r = board.advance();
            tracking.record_interval(r.saturated, r.safe);
            if r.diverged {
                outcome = "diverged";
                break;
            }
        }
    }
    Summary {
        controller: s.controller.law.name().into(),
        clock: IN_PROCESS_CLOCK.into(),
        duration_s: s.duration_s,
        ticks: n,
        seed: s.seed,
        tracking: tracking.finish(n),
        watchdog_trips: board.trips,
        outcome: outcome.into(),
        timing: None,
    }
}

/// Runs the whole trial and returns its summary.
pub fn run(s: &Scenario) -> Summary {
    run_traced(s, None)
}
