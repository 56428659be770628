//! Simulated time: integer nanoseconds, so that ticks and delays add up exactly.

/// Nanoseconds of simulated (or wall-clock) time since tick 0.
pub type Nanos = u64;

/// Sampling period of the paper's TMS320C31 board: h = 2.5 ms (section 4).
pub const PAPER_TICK_NS: Nanos = 2_500_000;

/// Nanoseconds per second.
pub const NS_PER_S: f64 = 1e9;

/// The board's tick grid: period h and S integration substeps per tick.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct TickGrid {
    pub period_ns: Nanos,
    pub substeps: u32,
}

impl TickGrid {
    /// t_k = k h.
    pub fn t_ns(&self, tick: u32) -> Nanos {
        u64::from(tick) * self.period_ns
    }

    /// Length of one integration substep, h / S (exact: validated to divide h).
    pub fn substep_ns(&self) -> Nanos {
        self.period_ns / u64::from(self.substeps)
    }

    /// h in seconds.
    pub fn period_s(&self) -> f64 {
        self.period_ns as f64 / NS_PER_S
    }

    /// First multiple of `step_ns` at or after `t_ns`.
    pub fn ceil_to(t_ns: Nanos, step_ns: Nanos) -> Nanos {
        t_ns.div_ceil(step_ns) * step_ns
    }

    /// Number of ticks in a trial of `duration_s` (T / h, rounded to the nearest tick).
    pub fn ticks_in(&self, duration_s: f64) -> u32 {
        (duration_s * NS_PER_S / self.period_ns as f64).round() as u32
    }
}

/// Sleep until this close to a deadline, then spin: a plain sleep wakes up 50-100 us
/// late on this machine with the kernel's default timer slack (50 us), and tokio timers
/// are coarser still.
pub const SPIN_NS: u64 = 150_000;

/// The timer slack the loop's threads ask for (ns): the kernel may defer a sleeping
/// thread's wake-up by its slack to merge timers, 50 us by default on Linux.
pub const TIMER_SLACK_NS: u64 = 1;

/// The monitor's streams (the plant's statuses and inputs, the controller's traces) leave
/// in bursts, at most one per this period: at 4 kHz a burst of 10 ticks' messages in place
/// of a message each, so that neither the senders' Zenoh threads nor the monitor's wake
/// up at the loop's rate on the machine the loop shares (BENCHMARKS.md, "Holding
/// faster loops"). At the paper's 2.5 ms and slower, each tick's messages leave on their own.
/// The recording and the summary keep every tick; MCAP log times are the ticks' own.
pub const STREAM_BURST_NS: Nanos = PAPER_TICK_NS;

/// Ticks of period `period_ns` per burst of the monitor's streams ([`STREAM_BURST_NS`]).
pub fn stream_burst_ticks(period_ns: Nanos) -> u64 {
    (STREAM_BURST_NS / period_ns.max(1)).max(1)
}

/// Asks the kernel to wake the calling thread from its sleeps without deferring them
/// ([`TIMER_SLACK_NS`]; `prctl(PR_SET_TIMERSLACK)`, per thread, Linux only; elsewhere a
/// no-op). Call it on a thread that sleeps to deadlines.
pub fn tighten_timer_slack() -> std::io::Result<()> {
    #[cfg(target_os = "linux")]
    {
        // SAFETY: PR_SET_TIMERSLACK takes one integer argument and touches no memory.
        let rc = unsafe { libc::prctl(libc::PR_SET_TIMERSLACK, TIMER_SLACK_NS as libc::c_ulong, 0, 0, 0) };
        if rc != 0 {
            return Err(std::io::Error::last_os_error());
        }
    }
    Ok(())
}

/// Sleeps until `deadline` on the monotonic clock, spinning for the last [`SPIN_NS`]
/// (at every rate: a spin of at most h / 5, tried at 4 kHz, saved the plant's core 10-15 %
/// and made its ticks late more often: BENCHMARKS.md, "Holding faster loops").
pub fn sleep_until(deadline: std::time::Instant) {
    use std::time::{Duration, Instant};
    let now = Instant::now();
    if deadline > now + Duration::from_nanos(SPIN_NS) {
        std::thread::sleep(deadline - now - Duration::from_nanos(SPIN_NS));
    }
    while Instant::now() < deadline {
        std::hint::spin_loop();
    }
}

/// The longest duration a flag takes (s): 10^6 s, 11.6 days (a longer wait is a typo, and
/// beyond it a `Duration` of the f64 loses the nanosecond).
pub const MAX_FLAG_SECONDS: f64 = 1e6;

/// A duration flag in seconds (`--wait-s 30`): finite, above 0 and at most
/// [`MAX_FLAG_SECONDS`], or why not (clap names the flag).
pub fn parse_seconds(s: &str) -> Result<f64, String> {
    parse_duration_flag(s, 1.0, "s")
}

/// A duration flag in minutes: as [`parse_seconds`], of 60 s each.
pub fn parse_minutes(s: &str) -> Result<f64, String> {
    parse_duration_flag(s, 60.0, "minutes")
}

/// A number of `unit`s of `unit_s` seconds each, above 0 and at most [`MAX_FLAG_SECONDS`].
fn parse_duration_flag(s: &str, unit_s: f64, unit: &str) -> Result<f64, String> {
    let x: f64 = s.trim().parse().map_err(|_| format!("`{s}` is not a number of {unit}"))?;
    if x.is_finite() && x > 0.0 && x * unit_s <= MAX_FLAG_SECONDS {
        Ok(x)
    } else {
        Err(format!("must be above 0 and at most {} {unit}, got {s}", MAX_FLAG_SECONDS / unit_s))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn ceil_to_is_idempotent_on_the_grid_and_rounds_up_between() {
        assert_eq!(TickGrid::ceil_to(5_000_000, PAPER_TICK_NS), 5_000_000);
        assert_eq!(TickGrid::ceil_to(5_000_001, PAPER_TICK_NS), 7_500_000);
        assert_eq!(TickGrid::ceil_to(0, PAPER_TICK_NS), 0);
    }

    #[test]
    fn the_timer_slack_can_be_tightened() {
        assert!(tighten_timer_slack().is_ok());
        #[cfg(target_os = "linux")]
        {
            // SAFETY: PR_GET_TIMERSLACK returns this thread's slack and touches no memory.
            let slack = unsafe { libc::prctl(libc::PR_GET_TIMERSLACK, 0, 0, 0, 0) };
            assert_eq!(slack as u64, TIMER_SLACK_NS);
        }
    }

    #[test]
    fn streams_burst_at_most_400_times_a_second() {
        assert_eq!(stream_burst_ticks(PAPER_TICK_NS), 1);
        assert_eq!(stream_burst_ticks(10_000_000), 1);
        assert_eq!(stream_burst_ticks(1_000_000), 2);
        assert_eq!(stream_burst_ticks(250_000), 10);
    }

    #[test]
    fn ten_seconds_are_4000_paper_ticks() {
        let grid = TickGrid { period_ns: PAPER_TICK_NS, substeps: 10 };
        assert_eq!(grid.ticks_in(10.0), 4000);
        assert_eq!(grid.substep_ns(), 250_000);
        assert_eq!(grid.t_ns(3), 7_500_000);
    }
}
