//! Tracking metrics and the run summary.
//!
//! L2_T of section 4.1, discrete form: sqrt( (1/T) sum_{k=0}^{T/h} ||e(kh)||^2 h ), with
//! e = qd' - q' the velocity error. The same accumulator serves the in-process trial and
//! the monitor process, so that both give bit-identical figures from the same samples.

use crate::hist::Percentiles;
use crate::joints::Joints;
pub use crate::outcome::{Outcome, RunClock};
use crate::scenario::Law;
use crate::time::{NS_PER_S, TickGrid};
use crate::trajectory::Motion;
use crate::wire::LinkCounts;
use serde::{Deserialize, Serialize};

/// One in the fixed point of the measured error's sum: 2^64 (a squared error is kept
/// to about 5e-20 (rad/s)^2; a day of ticks of errors up to 1e6 rad/s fits an i128).
pub const FIXED_ONE: f64 = 18_446_744_073_709_551_616.0;

fn to_fixed(x: f64) -> i128 {
    // `as` saturates (and maps NaN to 0): a diverged run saturates the sum, never wraps
    (x * FIXED_ONE).round() as i128
}

/// Accumulates eq. (24) and the per-joint maxima over a trial.
#[derive(Debug, Clone)]
pub struct Tracking {
    grid: TickGrid,
    motion: Motion,
    sum_sq_true: f64,
    /// Sum of the squared measured errors in fixed point ([`FIXED_ONE`]): integer sums
    /// do not depend on the order of their terms, and traces may come in any order.
    sum_sq_measured_fixed: i128,
    max_abs_true: Joints<f64>,
    max_abs_measured: Joints<f64>,
    max_qd: Joints<f64>,
    samples_true: u64,
    samples_measured: u64,
    saturated_ticks: Joints<u64>,
    safe_ticks: u64,
}

impl Tracking {
    /// The tracking of `motion` on `grid`.
    pub fn new(grid: TickGrid, motion: Motion) -> Self {
        let n = motion.joints();
        let zeros = Joints::splat(n, 0.0).unwrap_or_default();
        Tracking {
            grid,
            motion,
            sum_sq_true: 0.0,
            sum_sq_measured_fixed: 0,
            max_abs_true: zeros,
            max_abs_measured: zeros,
            max_qd: zeros,
            samples_true: 0,
            samples_measured: 0,
            saturated_ticks: zeros.map(|_| 0),
            safe_ticks: 0,
        }
    }

    /// t_k in seconds, the argument of eq. (21) at tick k.
    pub fn t_s(&self, tick: u32) -> f64 {
        self.grid.t_ns(tick) as f64 / NS_PER_S
    }

    /// The desired velocity qd'(t_k).
    pub fn desired(&self, tick: u32) -> Joints<f64> {
        self.motion.velocity(self.t_s(tick))
    }

    /// The plant's true velocity at the sampling instant t_k; returns the error it
    /// recorded, qd'(t_k) - q'(t_k).
    pub fn record_true(&mut self, tick: u32, dq_true_rad_s: &[f64]) -> Joints<f64> {
        let qd = self.desired(tick);
        let e = qd.zip_map(&Joints::from_slice(dq_true_rad_s).unwrap_or_default(), |d, v| d - v);
        self.sum_sq_true += sum_sq(&e);
        for i in 0..e.len() {
            self.max_abs_true[i] = self.max_abs_true[i].max(e[i].abs());
            self.max_qd[i] = self.max_qd[i].max(qd[i].abs());
        }
        self.samples_true += 1;
        e
    }

    /// The velocity error the controller saw at tick k (its estimate, its arithmetic).
    pub fn record_measured(&mut self, error_rad_s: &[f64]) {
        let sq = sum_sq(error_rad_s);
        self.sum_sq_measured_fixed = self.sum_sq_measured_fixed.saturating_add(to_fixed(sq));
        for (max, e) in self.max_abs_measured.iter_mut().zip(error_rad_s) {
            *max = max.max(e.abs());
        }
        self.samples_measured += 1;
    }

    /// One integration interval [t_k, t_k+1]: which joints saturated, whether it was safe.
    pub fn record_interval(&mut self, saturated: &[bool], safe: bool) {
        for (n, s) in self.saturated_ticks.iter_mut().zip(saturated) {
            *n += u64::from(*s);
        }
        self.safe_ticks += u64::from(safe);
    }

    /// eq. (24), discrete form, over T = N h, from `samples` of the N + 1 instants.
    /// With all of them (every complete run) it is the paper's sum; with some missing
    /// (statuses lost on the way, a trial cut short) the missing ones are not taken as
    /// zero error: the mean square of those recorded stands in for every instant. With
    /// none, it is not measured: NaN (JSON null).
    fn l2(&self, sum_sq: f64, ticks: u32, samples: u64) -> f64 {
        let h_s = self.grid.period_s();
        let t_s = f64::from(ticks) * h_s;
        let instants = u64::from(ticks) + 1;
        match samples {
            0 => f64::NAN,
            n if n >= instants => (sum_sq * h_s / t_s).sqrt(),
            n => (sum_sq / n as f64 * instants as f64 * h_s / t_s).sqrt(),
        }
    }

    /// The tracking part of the summary, for a trial of N = `ticks` ticks.
    /// Ticks the arm spent in the safe state so far.
    pub fn safe_ticks(&self) -> u64 {
        self.safe_ticks
    }

    pub fn finish(&self, ticks: u32) -> TrackingSummary {
        let pct = |i: usize| {
            if self.max_qd[i] > 0.0 { 100.0 * self.max_abs_true[i] / self.max_qd[i] } else { f64::NAN }
        };
        TrackingSummary {
            l2_true_rad_s: self.l2(self.sum_sq_true, ticks, self.samples_true),
            l2_measured_rad_s: self.l2(self.sum_sq_measured_fixed as f64 / FIXED_ONE, ticks, self.samples_measured),
            max_abs_error_true_rad_s: self.max_abs_true,
            max_abs_error_measured_rad_s: self.max_abs_measured,
            max_error_pct: Joints::from_fn_like(&self.max_qd, pct),
            max_qd_dot_rad_s: self.max_qd,
            saturated_ticks: self.saturated_ticks,
            safe_ticks: self.safe_ticks,
            samples_true: self.samples_true,
            samples_measured: self.samples_measured,
        }
    }
}

/// Tracking figures of a trial (the part that lockstep and the in-process trial share).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct TrackingSummary {
    /// eq. (24) on the plant's true velocity error at t_k, k = 0..=N (over the ticks
    /// recorded, when some were not); NaN (JSON null) for a trial without a status.
    #[serde(deserialize_with = "null_is_nan_f64")]
    pub l2_true_rad_s: f64,
    /// eq. (24) on the error the controller saw (its traces); NaN (JSON null) when it
    /// sent none: not measured, not a perfect score.
    #[serde(deserialize_with = "null_is_nan_f64")]
    pub l2_measured_rad_s: f64,
    pub max_abs_error_true_rad_s: Joints<f64>,
    pub max_abs_error_measured_rad_s: Joints<f64>,
    /// Max true error as % of max |qd'_i| over the trial (section 4's form); NaN
    /// (JSON null) for a trial without a status.
    #[serde(deserialize_with = "null_is_nan")]
    pub max_error_pct: Joints<f64>,
    /// max |qd'_i| over the sampling instants of the trial.
    pub max_qd_dot_rad_s: Joints<f64>,
    /// Ticks in which joint i's torque was clipped at its limit.
    pub saturated_ticks: Joints<u64>,
    /// Ticks spent in the watchdog's safe state.
    pub safe_ticks: u64,
    pub samples_true: u64,
    pub samples_measured: u64,
}

/// One tick of a trial, for figures and tests.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TickRecord {
    pub tick: u32,
    pub t_s: f64,
    /// True velocity error qd' - q' at t_k.
    pub error_true_rad_s: Joints<f64>,
    /// The error the controller computed from the newest sample it used by t_k.
    pub error_measured_rad_s: Joints<f64>,
    pub tau_applied_nm: Joints<f64>,
}

/// Message counters of a process run.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct MessageCounts {
    pub sent: u64,
    pub received: u64,
    pub lost: u64,
    pub stale: u64,
    pub rejected: u64,
}

/// The emulator's own integration error, by step doubling: on every
/// [`IntegrationCheck::EVERY`]-th tick the board integrates the tick again in twice its
/// substeps (the same torques) and compares (a URDF arm's in-process trial; absent for
/// the paper's arm, whose closed form is checked once in BENCHMARKS.md).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, Default)]
pub struct IntegrationCheck {
    /// "rk4", or "imex-ars222" (the damping implicit, docs/arms.md).
    pub method: String,
    pub substeps: u32,
    pub ticks_checked: u64,
    /// The largest |q'(S) - q'(2S)| and |q(S) - q(2S)| over the joints and checked ticks:
    /// about the error of one tick at S substeps (RK4: 16/15 of it; ARS(2,2,2): 4/3).
    pub max_velocity_error_rad_s: f64,
    pub max_position_error_rad: f64,
}

impl IntegrationCheck {
    /// Ticks between two checked ticks.
    pub const EVERY: u32 = 50;
    /// A trial whose velocity error estimate passes this share of the motion's peak
    /// velocity is degraded (its result would depend on the step).
    pub const DEGRADED_SHARE: f64 = 1e-2;
}

/// Timing figures of a process run (absent from the in-process trial).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct TimingSummary {
    /// Sample latched to its command available at the plant, injected delays included (us).
    pub rtt_us: Percentiles,
    /// The injected part of that round trip (us).
    pub injected_us: Percentiles,
    /// Lateness of the plant's tick against its absolute deadline (us).
    pub tick_jitter_us: Percentiles,
    /// Controller compute time (us).
    pub compute_us: Percentiles,
    pub deadline_misses: u64,
    /// Late wake-ups (> h/2) of the plant's canary, a thread that only sleeps to the same
    /// deadlines: the machine's own lateness beside the plant's misses.
    #[serde(default)]
    pub platform_late_wakeups: u64,
    pub messages: MessageCounts,
    /// Encoded sizes on the wire (bytes, largest seen).
    pub sample_bytes: u64,
    pub command_bytes: u64,
    /// Wall-clock length of the trial (s).
    pub wall_s: f64,
    /// The first watchdog trip: its tick and the tick of the command then in force.
    #[serde(skip_serializing_if = "Option::is_none", default)]
    pub first_trip: Option<WatchdogTrip>,
}

impl TimingSummary {
    /// The machine woke the canary late on more than [`crate::canary::BUSY_FRACTION`] of
    /// the trial's ticks.
    pub fn platform_busy(&self, ticks: u32) -> bool {
        crate::canary::is_busy(self.platform_late_wakeups, u64::from(ticks))
    }

    /// What a busy machine does to a real-time result of `ticks` ticks of h = `tick_s`,
    /// for the user; None when it was not busy.
    pub fn busy_warning(&self, ticks: u32, tick_s: f64) -> Option<String> {
        self.platform_busy(ticks).then(|| {
            format!(
                "this machine woke a thread that only sleeps to the tick deadlines more than h/2 late \
                 {} in {} ticks (more than {} %): a {}-ms loop does not tolerate that. The plant's \
                 deadline misses ({}) are the machine's as much as the bench's; each stall delays commands \
                 and can trip the watchdog, so L2 and the round trip's tail are worse than the bench \
                 alone makes them. Use a quieter machine, isolated cores or a real-time kernel, or \
                 lockstep for results that do not depend on the machine (docs/realtime.md).",
                times(self.platform_late_wakeups),
                ticks,
                crate::canary::BUSY_FRACTION * 100.0,
                tick_s * 1e3,
                self.deadline_misses
            )
        })
    }
}

/// When the watchdog first tripped.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct WatchdogTrip {
    /// The tick boundary at which the arm went to the safe state.
    pub tick: u32,
    /// Tick of the command in force then (`u32::MAX`: none ever was).
    pub command_tick: u32,
    /// The tick at which a fresh command last took effect before the trip.
    pub last_effect_tick: u32,
}

/// JSON has no NaN: serde_json writes it as null; read null back as NaN.
fn null_is_nan_f64<'de, D: serde::Deserializer<'de>>(d: D) -> Result<f64, D::Error> {
    Ok(Option::<f64>::deserialize(d)?.unwrap_or(f64::NAN))
}

/// JSON has no NaN: serde_json writes it as null; read null back as NaN.
fn null_is_nan<'de, D: serde::Deserializer<'de>>(d: D) -> Result<Joints<f64>, D::Error> {
    let v: Joints<Option<f64>> = Deserialize::deserialize(d)?;
    Ok(v.map(|x| x.unwrap_or(f64::NAN)))
}

/// One value per joint, joint 1 first, separated by commas.
fn joined<T: Copy>(xs: &[T], f: impl Fn(T) -> String) -> String {
    xs.iter().map(|x| f(*x)).collect::<Vec<_>>().join(", ")
}

/// The sum of squares, joint 1 first (for two joints e1^2 + e2^2: the sum starts from
/// -0.0, and -0.0 + x = x, so the paper's figures keep their bits).
pub fn sum_sq(e: &[f64]) -> f64 {
    e.iter().map(|x| x * x).sum()
}

/// The run summary: printed by `sim`, written as `summary.json` by the monitor.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Summary {
    /// The scenario's law: the bench's controller ran it, unless `controller_command` says
    /// another controller stood in.
    pub controller: Law,
    /// The controller that was not the bench's own: the `--controller-cmd` command, or
    /// "external" (`--external-controller`); absent for the bench's own controller.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub controller_command: Option<String>,
    pub clock: RunClock,
    pub duration_s: f64,
    pub ticks: u32,
    pub seed: u64,
    #[serde(flatten)]
    pub tracking: TrackingSummary,
    pub watchdog_trips: u64,
    pub link: LinkCounts,
    /// How the run ended: "complete", or what cut it short.
    pub outcome: Outcome,
    /// Why the result is worse than the loop alone makes it, when it is (the watchdog
    /// tripped, the arm was safe, commands acted late, statuses were lost, the machine
    /// was busy): empty for a clean trial. A degraded trial that completed still exits 0.
    #[serde(default)]
    pub degraded: Vec<String>,
    #[serde(flatten, skip_serializing_if = "Option::is_none")]
    pub timing: Option<TimingSummary>,
    /// The emulator's integration error estimate (a URDF arm's in-process trial).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub integration: Option<IntegrationCheck>,
}

impl Summary {
    /// A table a person reads.
    pub fn to_text(&self) -> String {
        let t = &self.tracking;
        let mut s = format!(
            "controller        {}\nclock             {}\noutcome           {}\nduration          {} s ({} ticks), seed {}\n\
             L2_T true         {}\nL2_T measured     {}\n\
             max |error|       {} rad/s  ({} of max |qd'|)\n\
             saturated ticks   {}\nwatchdog trips    {} ({} safe ticks)\n\
             links             samples lost {}, duplicated {}, stale {}; commands lost {}, duplicated {}, stale {}, late {}\n",
            match &self.controller_command {
                Some(c) => format!("{c} (not the bench's; the scenario's law: {})", self.controller.name()),
                None => self.controller.name().to_owned(),
            },
            self.clock,
            self.outcome,
            self.duration_s,
            self.ticks,
            self.seed,
            rad_s_or_not_measured(t.l2_true_rad_s),
            rad_s_or_not_measured(t.l2_measured_rad_s),
            joined(&t.max_abs_error_true_rad_s, |x| if x.abs() < 1e6 { format!("{x:.4}") } else { format!("{x:.4e}") }),
            // NaN: no desired velocity yet (a run stopped before its first tick)
            joined(&t.max_error_pct, |x| if x.is_finite() { format!("{x:.2} %") } else { "not measured".into() }),
            joined(&t.saturated_ticks, |n| n.to_string()),
            self.watchdog_trips,
            t.safe_ticks,
            self.link.samples_lost,
            self.link.samples_duplicated,
            self.link.samples_stale,
            self.link.commands_lost,
            self.link.commands_duplicated,
            self.link.commands_stale,
            self.link.commands_late,
        );
        if !self.degraded.is_empty() {
            s += &format!("degraded          {}\n", self.degraded.join("; "));
        }
        if let Some(tm) = &self.timing {
            s += &format!(
                "round trip        p50 {:.1} us, p99 {:.1} us, max {:.1} us (injected p50 {:.1} us)\n\
                 tick jitter       p50 {:.1} us, p99 {:.1} us, max {:.1} us\n\
                 compute           p50 {:.1} us, p99 {:.1} us\n\
                 deadline misses   {}\nplatform          {} late wake-ups of a thread that only sleeps to the same deadlines{}\nmessages          sent {}, received {}, lost {}, stale {}, rejected {}\n\
                 wire sizes        sample {} B, command {} B\nwall time         {:.3} s\n",
                tm.rtt_us.p50,
                tm.rtt_us.p99,
                tm.rtt_us.max,
                tm.injected_us.p50,
                tm.tick_jitter_us.p50,
                tm.tick_jitter_us.p99,
                tm.tick_jitter_us.max,
                tm.compute_us.p50,
                tm.compute_us.p99,
                tm.deadline_misses,
                tm.platform_late_wakeups,
                if tm.platform_busy(self.ticks) { " (a busy machine: see the warning)" } else { "" },
                tm.messages.sent,
                tm.messages.received,
                tm.messages.lost,
                tm.messages.stale,
                tm.messages.rejected,
                tm.sample_bytes,
                tm.command_bytes,
                tm.wall_s,
            );
        }
        s
    }
}

/// Commands that act after their next tick, beyond this share of the ticks, degrade
/// a trial (1 %: a loop that holds its timing sees next to none).
pub const LATE_SHARE: f64 = 0.01;

/// "0.046324 rad/s", or "not measured" for NaN (nothing to measure it from).
fn rad_s_or_not_measured(x: f64) -> String {
    if x.is_nan() { "not measured".to_owned() } else { format!("{x:.6} rad/s") }
}

/// Ticks of the windowed L2 of the live metrics: the last second at h = 2.5 ms.
pub const WINDOW_TICKS: usize = 400;

/// `n` times in words: "once", else "N times".
pub fn times(n: u64) -> String {
    if n == 1 { "once".to_owned() } else { format!("{n} times") }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::time::PAPER_TICK_NS;
    use crate::trajectory::desired_velocity;

    /// Missing instants are not zero error: the recorded ones' mean square stands in;
    /// with none recorded, L2 is not measured.
    #[test]
    fn lost_samples_do_not_improve_l2_and_none_is_not_measured() {
        let n = 400u32;
        let mut all = Tracking::new(GRID, crate::trajectory::Motion::Eq21);
        let mut half = Tracking::new(GRID, crate::trajectory::Motion::Eq21);
        for k in 0..=n {
            all.record_measured(&[3.0, 4.0]);
            if k % 2 == 0 {
                half.record_measured(&[3.0, 4.0]);
            }
        }
        let (a, h) = (all.finish(n).l2_measured_rad_s, half.finish(n).l2_measured_rad_s);
        assert!((a - h).abs() < 1e-12, "all {a}, half {h}");
        let none = Tracking::new(GRID, crate::trajectory::Motion::Eq21).finish(n);
        assert!(none.l2_measured_rad_s.is_nan() && none.l2_true_rad_s.is_nan());
        let json = serde_json::to_value(&none).unwrap();
        assert!(json["l2_measured_rad_s"].is_null(), "{json}");
        let back: TrackingSummary = serde_json::from_value(json).unwrap();
        assert!(back.l2_measured_rad_s.is_nan());
        assert_eq!(rad_s_or_not_measured(f64::NAN), "not measured");
    }

    const GRID: TickGrid = TickGrid { period_ns: PAPER_TICK_NS, substeps: 10 };

    #[test]
    fn l2_of_a_constant_error_is_that_error_with_the_extra_sample() {
        // sum over k = 0..=N of c^2 h / (N h) = c^2 (N+1)/N
        let mut m = Tracking::new(GRID, crate::trajectory::Motion::Eq21);
        let n = 400u32;
        for _ in 0..=n {
            m.record_measured(&[3.0, 4.0]);
        }
        let l2 = m.finish(n).l2_measured_rad_s;
        assert!((l2 - 5.0 * ((f64::from(n) + 1.0) / f64::from(n)).sqrt()).abs() < 1e-12);
    }

    #[test]
    fn perfect_tracking_has_zero_true_error() {
        let mut m = Tracking::new(GRID, crate::trajectory::Motion::Eq21);
        for k in 0..=100 {
            let qd = desired_velocity(m.t_s(k));
            let _ = m.record_true(k, &[qd[0], qd[1]]);
        }
        let s = m.finish(100);
        assert_eq!(s.l2_true_rad_s, 0.0);
        assert!(s.max_qd_dot_rad_s[1] > 1.0);
        assert_eq!(s.max_error_pct, [0.0, 0.0]);
    }
}
