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
/// late on this machine, and tokio timers are coarser still.
pub const SPIN_NS: u64 = 150_000;

/// Sleeps until `deadline` on the monotonic clock, spinning for the last [`SPIN_NS`].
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
    fn ten_seconds_are_4000_paper_ticks() {
        let grid = TickGrid { period_ns: PAPER_TICK_NS, substeps: 10 };
        assert_eq!(grid.ticks_in(10.0), 4000);
        assert_eq!(grid.substep_ns(), 250_000);
        assert_eq!(grid.t_ns(3), 7_500_000);
    }
}
