//! `hilbench soak --minutes N`: one long real-time run of the three processes, with
//! each role's resident memory (RSS, from /proc/<pid>/status) sampled while it goes.
//! Writes `soak.csv` and `soak.png`/`soak.svg` (RSS over time) beside the run's own
//! files, and reports growth per role, deadline misses and watchdog trips.

pub mod figure;

use crate::launch::{Launch, launch};
use crate::scenario_args::ScenarioArgs;
use hil_common::scenario::ClockMode;
use std::path::PathBuf;
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::{Duration, Instant};

/// Samples before this fraction of the run are warm-up (allocators, Zenoh's buffers
/// and the recorder's first chunks fill up): growth is measured after it.
pub const WARM_UP_FRACTION: f64 = 0.1;
/// A sampling window in which the host stole at least this much CPU time (s) is a
/// stolen window: deadline misses in it are explained by the host, not the bench.
pub const STOLEN_WINDOW_S: f64 = 0.01;
/// USER_HZ: the unit of /proc/stat's times on Linux.
const USER_HZ: f64 = 100.0;
/// Longest soak (minutes): a day.
pub const MAX_MINUTES: f64 = 1440.0;

#[derive(Debug, clap::Args)]
pub struct SoakArgs {
    /// Length of the run (minutes).
    #[arg(long, default_value_t = 10.0, value_parser = hil_common::time::parse_minutes)]
    pub minutes: f64,
    /// Seconds between RSS samples.
    #[arg(long, default_value_t = 5.0, value_parser = hil_common::time::parse_seconds)]
    pub every_s: f64,
    /// Run folder (default: runs/soak-<bench-id>/).
    #[arg(long, value_name = "DIR")]
    pub out: Option<PathBuf>,
    /// Print the report as JSON on stdout.
    #[arg(long)]
    pub json: bool,
    #[command(flatten)]
    pub priority: crate::launch::PriorityArgs,
    #[command(flatten)]
    pub scenario: ScenarioArgs,
}

/// One RSS sample of one role.
#[derive(Debug, Clone, serde::Serialize)]
pub struct RssSample {
    pub t_s: f64,
    pub role: String,
    pub rss_kib: u64,
}

/// Memory of one role over the soak.
#[derive(Debug, Clone, serde::Serialize)]
pub struct RoleMemory {
    pub role: String,
    /// RSS at the end of the warm-up and at the last sample (KiB).
    pub after_warm_up_kib: u64,
    pub last_kib: u64,
    pub max_kib: u64,
    /// Least-squares slope of RSS after the warm-up (KiB per minute).
    pub slope_kib_per_min: f64,
}

/// One sampling window: host steal time, how busy the machine was, how often the
/// plant was preempted, and the deadline misses of the ticks in it.
#[derive(Debug, Clone, Copy, Default, serde::Serialize)]
pub struct Window {
    pub start_s: f64,
    pub steal_s: f64,
    /// Fraction of all CPUs' time not idle.
    pub busy: f64,
    /// Times the plant's threads were preempted (involuntary context switches).
    pub plant_preempted: u64,
    pub misses: u64,
    /// Late wake-ups of the canary: a thread of the soak process that sleeps to the same
    /// deadlines as the plant and does nothing else.
    pub canary_misses: u64,
}

/// Machine-wide counters read at each sample.
#[derive(Debug, Clone, Copy, Default)]
pub struct Counters {
    pub t_s: f64,
    pub steal_s: f64,
    pub busy_s: f64,
    pub total_s: f64,
    pub plant_preempted: u64,
}

#[derive(Debug, Clone, serde::Serialize)]
pub struct SoakReport {
    /// The length asked for (minutes).
    pub minutes: f64,
    /// The length it ran (minutes): shorter when a signal stopped it.
    pub ran_minutes: f64,
    /// The signal that stopped the soak early, if one did.
    pub stopped_by_signal: Option<i32>,
    pub ticks: u32,
    pub outcome: hil_common::metrics::Outcome,
    pub deadline_misses: u64,
    /// CPU time the host stole from this VM over the run (s, all vCPUs).
    pub host_steal_s: f64,
    /// Deadline misses in windows where the host stole at least [`STOLEN_WINDOW_S`].
    pub misses_in_stolen_windows: u64,
    /// The canary's late wake-ups (> h/2), and the plant's misses in windows where the
    /// canary was late too: those are the machine's, not the bench's.
    pub canary_misses: u64,
    pub misses_with_canary: u64,
    /// The plant's own canary (a thread of the plant process, the summary's
    /// `platform_late_wakeups`), and the plant's misses as a multiple of it.
    pub plant_canary_misses: u64,
    /// Misses per window against the plant's preemptions in it, in quartiles of the
    /// windows by preemptions: (most preemptions in the quartile, misses per window).
    pub misses_by_preemption: Vec<(u64, f64)>,
    pub windows: usize,
    pub stolen_windows: usize,
    pub watchdog_trips: u64,
    pub l2_true_rad_s: f64,
    pub memory: Vec<RoleMemory>,
    pub run_folder: PathBuf,
}

/// Resident set size of a process (KiB), from /proc.
pub fn rss_kib(pid: u32) -> Option<u64> {
    let status = std::fs::read_to_string(format!("/proc/{pid}/status")).ok()?;
    let line = status.lines().find(|l| l.starts_with("VmRSS:"))?;
    line.split_whitespace().nth(1)?.parse().ok()
}

/// CPU time a process (all its threads) has used so far (s, user and system), from /proc.
pub fn process_cpu_s(pid: u32) -> Option<f64> {
    let stat = std::fs::read_to_string(format!("/proc/{pid}/stat")).ok()?;
    // the fields after the command's closing parenthesis: state is the 3rd field, utime
    // and stime the 14th and 15th
    let rest = stat.rsplit_once(')')?.1;
    let f: Vec<&str> = rest.split_whitespace().collect();
    let (utime, stime): (f64, f64) = (f.get(11)?.parse().ok()?, f.get(12)?.parse().ok()?);
    Some((utime + stime) / USER_HZ)
}

/// /proc/stat's all-CPU times so far (s): (steal, not idle, total).
pub fn cpu_times_s() -> Option<(f64, f64, f64)> {
    let stat = std::fs::read_to_string("/proc/stat").ok()?;
    let cpu = stat.lines().find(|l| l.starts_with("cpu "))?;
    let v: Vec<f64> = cpu.split_whitespace().skip(1).take(8).filter_map(|x| x.parse().ok()).collect();
    // user nice system idle iowait irq softirq steal
    let a: [f64; 8] = v.try_into().ok()?;
    let (idle, iowait, steal) = (a[3], a[4], a[7]);
    let total: f64 = a.iter().sum();
    Some((steal / USER_HZ, (total - idle - iowait) / USER_HZ, total / USER_HZ))
}

/// Involuntary context switches of all of a process's threads so far.
pub fn preempted(pid: u32) -> Option<u64> {
    let dir = std::fs::read_dir(format!("/proc/{pid}/task")).ok()?;
    let mut n = 0;
    // a thread may end while we read: it just does not count
    for task in dir.flatten() {
        let Ok(status) = std::fs::read_to_string(task.path().join("status")) else { continue };
        let line = status.lines().find(|l| l.starts_with("nonvoluntary_ctxt_switches:"));
        n += line.and_then(|l| l.split_whitespace().nth(1)).and_then(|x| x.parse::<u64>().ok()).unwrap_or(0);
    }
    Some(n)
}

/// Sampling windows between consecutive counter readings, with the deadline misses of
/// the ticks whose status arrived in them.
pub fn windows(c: &[Counters], late_at_s: &[f64], canary_late_at_s: &[f64]) -> Vec<Window> {
    let mut w: Vec<Window> = c
        .windows(2)
        .map(|p| Window {
            start_s: p[0].t_s,
            steal_s: (p[1].steal_s - p[0].steal_s).max(0.0),
            busy: (p[1].busy_s - p[0].busy_s) / (p[1].total_s - p[0].total_s).max(1e-9),
            plant_preempted: p[1].plant_preempted.saturating_sub(p[0].plant_preempted),
            misses: 0,
            canary_misses: 0,
        })
        .collect();
    let end_s = c.last().map(|x| x.t_s).unwrap_or(0.0);
    let mut count = |times: &[f64], field: fn(&mut Window) -> &mut u64| {
        for t in times.iter().filter(|t| **t < end_s) {
            let i = w.partition_point(|x| x.start_s <= *t);
            if let Some(x) = i.checked_sub(1).and_then(|i| w.get_mut(i)) {
                *field(x) += 1;
            }
        }
    };
    count(late_at_s, |x| &mut x.misses);
    count(canary_late_at_s, |x| &mut x.canary_misses);
    w
}

/// The windows in quartiles by the plant's preemptions: (largest count, mean misses).
fn by_preemption(w: &[Window]) -> Vec<(u64, f64)> {
    let mut sorted: Vec<&Window> = w.iter().collect();
    sorted.sort_by_key(|x| x.plant_preempted);
    let q = sorted.len().div_ceil(4).max(1);
    sorted
        .chunks(q)
        .map(|c| {
            let top = c.last().map(|x| x.plant_preempted).unwrap_or(0);
            (top, c.iter().map(|x| x.misses as f64).sum::<f64>() / c.len() as f64)
        })
        .collect()
}

/// Slope of y over x by least squares (0 for fewer than two points).
fn slope(points: &[(f64, f64)]) -> f64 {
    let n = points.len() as f64;
    if points.len() < 2 {
        return 0.0;
    }
    let (mx, my) = (points.iter().map(|p| p.0).sum::<f64>() / n, points.iter().map(|p| p.1).sum::<f64>() / n);
    let sxx: f64 = points.iter().map(|p| (p.0 - mx).powi(2)).sum();
    let sxy: f64 = points.iter().map(|p| (p.0 - mx) * (p.1 - my)).sum();
    if sxx > 0.0 { sxy / sxx } else { 0.0 }
}

/// What the samples say of each role's memory.
pub fn memory(samples: &[RssSample], total_s: f64) -> Vec<RoleMemory> {
    let warm_s = total_s * WARM_UP_FRACTION;
    let mut roles: Vec<String> = samples.iter().map(|s| s.role.clone()).collect();
    roles.sort();
    roles.dedup();
    roles
        .into_iter()
        .map(|role| {
            let mine: Vec<&RssSample> = samples.iter().filter(|s| s.role == role).collect();
            let after: Vec<&RssSample> = mine.iter().copied().filter(|s| s.t_s >= warm_s).collect();
            let pts: Vec<(f64, f64)> = after.iter().map(|s| (s.t_s / 60.0, s.rss_kib as f64)).collect();
            RoleMemory {
                after_warm_up_kib: after.first().map(|s| s.rss_kib).unwrap_or(0),
                last_kib: mine.last().map(|s| s.rss_kib).unwrap_or(0),
                max_kib: mine.iter().map(|s| s.rss_kib).max().unwrap_or(0),
                slope_kib_per_min: slope(&pts),
                role,
            }
        })
        .collect()
}

/// Runs the soak and writes its files.
pub fn soak(args: &SoakArgs) -> anyhow::Result<SoakReport> {
    let mut s = args.scenario.resolve()?;
    s.clock = ClockMode::Realtime;
    s.duration_s = args.minutes * 60.0;
    s.validate()?;
    let bench_id = crate::launch::fresh_bench_id();
    let out = args.out.clone().unwrap_or_else(|| PathBuf::from("runs").join(format!("soak-{bench_id}")));
    let l = Launch { priority: args.priority, ..Launch::new(s, &bench_id, out.clone()) };
    let stop = Arc::new(AtomicBool::new(false));
    let start = Instant::now();
    let period = Duration::from_nanos(l.scenario.timing.tick_ns);
    let canary = hil_common::canary::Canary::start(period, start)?;
    let mut sampler: Option<std::thread::JoinHandle<(Vec<RssSample>, Vec<Counters>)>> = None;
    let (every, total_s) = (Duration::from_secs_f64(args.every_s), args.minutes * 60.0);
    let result = launch(&l, |pids| {
        let pids: Vec<(String, u32)> = pids.iter().map(|(n, p)| ((*n).to_owned(), *p)).collect();
        let stop = stop.clone();
        sampler = Some(std::thread::spawn(move || sample(&pids, every, total_s, start, &stop)));
    })?;
    stop.store(true, Ordering::Relaxed);
    let (samples, counters) = sampler.and_then(|h| h.join().ok()).unwrap_or_default();
    let canary_late: Vec<f64> = canary.finish().late_at.iter().map(Duration::as_secs_f64).collect();
    let summary = result.summary.ok_or_else(|| anyhow::anyhow!("no summary in {}", out.display()))?;
    // when each late tick's status reached the monitor (its clock starts with ours)
    let slack_ns = l.scenario.timing.tick_ns / 2;
    let rec = hil_monitor::recording::read(&out.join(hil_monitor::recording::MCAP_FILE))?;
    let late_at_s: Vec<f64> = rec
        .records
        .iter()
        .filter_map(|(at, r)| match r {
            hil_monitor::collector::Record::Status(st) if u64::from(st.lateness_ns) > slack_ns => {
                Some(*at as f64 / 1e9)
            }
            _ => None,
        })
        .collect();
    // the monitor's clock starts once the plant is present, a few hundred ms after
    // ours: small against the sampling windows (5 s by default)
    let win = windows(&counters, &late_at_s, &canary_late);
    write_csv(&samples, &out.join("soak.csv"))?;
    write_csv(&win, &out.join("soak-windows.csv"))?;
    figure::soak_figure(&samples, &win, total_s, &out.join("soak.png"), &out.join("soak.svg"))?;
    let stolen = |w: &&Window| w.steal_s >= STOLEN_WINDOW_S;
    Ok(SoakReport {
        minutes: args.minutes,
        ran_minutes: f64::from(summary.ticks) * l.scenario.timing.tick_ns as f64 / 60e9,
        stopped_by_signal: result.stopped_by,
        ticks: summary.ticks,
        outcome: summary.outcome.clone(),
        deadline_misses: summary.timing.as_ref().map(|t| t.deadline_misses).unwrap_or(0),
        host_steal_s: counters.last().map(|c| c.steal_s).unwrap_or(0.0)
            - counters.first().map(|c| c.steal_s).unwrap_or(0.0),
        misses_by_preemption: by_preemption(&win),
        misses_in_stolen_windows: win.iter().filter(stolen).map(|w| w.misses).sum(),
        canary_misses: canary_late.len() as u64,
        plant_canary_misses: summary.timing.as_ref().map(|t| t.platform_late_wakeups).unwrap_or(0),
        misses_with_canary: win.iter().filter(|w| w.canary_misses > 0).map(|w| w.misses).sum(),
        windows: win.len(),
        stolen_windows: win.iter().filter(stolen).count(),
        watchdog_trips: summary.watchdog_trips,
        l2_true_rad_s: summary.tracking.l2_true_rad_s,
        memory: memory(&samples, total_s),
        run_folder: out,
    })
}

fn sample(
    pids: &[(String, u32)],
    every: Duration,
    total_s: f64,
    start: Instant,
    stop: &AtomicBool,
) -> (Vec<RssSample>, Vec<Counters>) {
    let mut out = Vec::new();
    let mut counters = Vec::new();
    let plant = pids.iter().find(|(r, _)| r == "plant").map(|(_, p)| *p);
    let read = |t_s: f64| {
        cpu_times_s().map(|(steal_s, busy_s, total_s)| Counters {
            t_s,
            steal_s,
            busy_s,
            total_s,
            plant_preempted: plant.and_then(preempted).unwrap_or(0),
        })
    };
    let mut next = start;
    while !stop.load(Ordering::Relaxed) {
        if Instant::now() >= next {
            next += every;
            let t_s = start.elapsed().as_secs_f64();
            counters.extend(read(t_s));
            let mut line = format!("soak {:>6.0} s of {total_s:.0} s: RSS", t_s);
            for (role, pid) in pids {
                if let Some(kib) = rss_kib(*pid) {
                    out.push(RssSample { t_s, role: role.clone(), rss_kib: kib });
                    line.push_str(&format!("  {role} {:.1} MiB", kib as f64 / 1024.0));
                }
            }
            eprintln!("{line}");
        }
        std::thread::sleep(Duration::from_millis(50));
    }
    counters.extend(read(start.elapsed().as_secs_f64()));
    (out, counters)
}

fn write_csv<T: serde::Serialize>(samples: &[T], path: &std::path::Path) -> anyhow::Result<()> {
    let mut w = csv::Writer::from_path(path)?;
    for s in samples {
        w.serialize(s)?;
    }
    w.flush()?;
    Ok(())
}

impl SoakReport {
    pub fn to_text(&self) -> String {
        let mut t = format!(
            "soak              {:.1} of {:.1} min, {} ticks, {}\ndeadline misses   {} ({} in the {} of {} windows where the host stole >= {} s; {:.1} s stolen in all)\nmisses/window     {} (quartiles of windows by the plant's preemptions: up to N preemptions, misses per window)\ncanary            {} late wake-ups of a thread that only sleeps to the same deadlines; {} of the plant's misses in windows where it was late too\nplant's canary    {} late wake-ups (the same, in the plant process): misses / canary {}\nwatchdog trips    {}\nL2_T true         {:.6} rad/s\n",
            self.ran_minutes,
            self.minutes,
            self.ticks,
            self.outcome,
            self.deadline_misses,
            self.misses_in_stolen_windows,
            self.stolen_windows,
            self.windows,
            STOLEN_WINDOW_S,
            self.host_steal_s,
            self.misses_by_preemption.iter().map(|(n, m)| format!("<={n}: {m:.2}")).collect::<Vec<_>>().join(", "),
            self.canary_misses,
            self.misses_with_canary,
            self.plant_canary_misses,
            match self.plant_canary_misses {
                0 => "-".to_owned(),
                n => format!("{:.2}", self.deadline_misses as f64 / n as f64),
            },
            self.watchdog_trips,
            self.l2_true_rad_s
        );
        for m in &self.memory {
            t.push_str(&format!(
                "RSS {:<13} {:.1} MiB after warm-up, {:.1} MiB at the end, max {:.1} MiB, slope {:+.1} KiB/min\n",
                m.role,
                m.after_warm_up_kib as f64 / 1024.0,
                m.last_kib as f64 / 1024.0,
                m.max_kib as f64 / 1024.0,
                m.slope_kib_per_min
            ));
        }
        t.push_str(&format!("files             {}/soak.csv, soak.png\n", self.run_folder.display()));
        t
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn slope_of_a_line_and_of_noise() {
        let line: Vec<(f64, f64)> = (0..10).map(|i| (f64::from(i), 3.0 * f64::from(i) + 7.0)).collect();
        assert!((slope(&line) - 3.0).abs() < 1e-12);
        let flat: Vec<(f64, f64)> = (0..10).map(|i| (f64::from(i), if i % 2 == 0 { 5.0 } else { 6.0 })).collect();
        assert!(slope(&flat).abs() < 0.1);
    }

    #[test]
    fn growth_is_measured_after_the_warm_up() {
        let mut samples = Vec::new();
        for i in 0..=60 {
            let t_s = f64::from(i) * 10.0;
            // a jump in the warm-up, then flat
            let kib = if t_s < 30.0 { 1000 + i as u64 * 500 } else { 9000 };
            samples.push(RssSample { t_s, role: "plant".into(), rss_kib: kib });
        }
        let m = &memory(&samples, 600.0)[0];
        assert_eq!((m.after_warm_up_kib, m.last_kib), (9000, 9000));
        assert_eq!(m.slope_kib_per_min, 0.0);
        assert!(rss_kib(std::process::id()).is_some_and(|k| k > 0));
    }

    #[test]
    fn misses_land_in_their_windows() {
        let c = |t_s, steal_s| Counters { t_s, steal_s, busy_s: t_s, total_s: 2.0 * t_s, plant_preempted: 0 };
        let steal = [c(0.0, 10.0), c(5.0, 10.0), c(10.0, 10.5), c(15.0, 10.5)];
        let w = windows(&steal, &[1.0, 11.0, 12.0, 14.9, 20.0], &[12.5]);
        assert_eq!(w.iter().map(|x| x.canary_misses).collect::<Vec<_>>(), [0, 0, 1]);
        assert!((w[0].busy - 0.5).abs() < 1e-12);
        assert!(cpu_times_s().is_some_and(|(_, busy, total)| busy <= total));
        assert!(preempted(std::process::id()).is_some());
        assert_eq!(w.len(), 3);
        // the miss at 20 s is after the last reading: in no window
        assert_eq!(w.iter().map(|x| x.misses).collect::<Vec<_>>(), [1, 0, 3]);
        assert!((w[1].steal_s - 0.5).abs() < 1e-12 && w[0].steal_s == 0.0);
    }
}
