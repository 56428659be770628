//! `hilbench perf --rates`: the real-time loop at several rates against raw Zenoh and
//! the TCP floor, each measured at that rate in the same run and placement.
//!
//! Per rate: the TCP floor and raw Zenoh ping-pong paced on absolute deadlines of period
//! h (the loop's payload sizes), then a real-time trial of the default law at
//! `timing.tick_ns = h`. Each gives p50/p99/p99.9 of the round trip; the ping-pongs the
//! share under h, the bench the share of ticks at which the command of the previous
//! sample acted (it came back in time), its deadline misses, its canary's late wake-ups
//! and its watchdog trips (read from the run's recording and summary); where the
//! bench's median round trip goes (the plant's tick work, the controller's compute, the
//! transport) and the CPU each role's process used.

use super::perf::{
    OneRoundTrip, PING_BYTES, PONG_BYTES, PerfArgs, Variant, pin_ping_side, with_raw_pong, with_tcp_pong,
};
use crate::launch::affinity::Affinity;
use crate::launch::{Launch, PriorityArgs, launch};
use anyhow::Context;
use hil_common::hist::LatencyHist;
use hil_common::scenario::{ClockMode, Scenario};
use hil_common::session::ZenohProfile;
use hil_common::time::{sleep_until, tighten_timer_slack};
use hil_monitor::collector::Record;
use serde::Serialize;
use std::path::Path;
use std::time::{Duration, Instant};

/// Which of a rung's round-trip tails a series draws.
type RungTail = fn(&Rung) -> &Tail;

/// A round-trip distribution (us).
#[derive(Debug, Clone, Copy, Default, Serialize)]
pub struct Tail {
    pub p50: f64,
    pub p99: f64,
    pub p999: f64,
    pub max: f64,
    pub count: u64,
}

fn tail(h: &LatencyHist) -> Tail {
    let p = h.percentiles_us();
    Tail { p50: p.p50, p99: p.p99, p999: h.quantile_us(0.999), max: p.max, count: p.count }
}

/// One rung of the ladder.
#[derive(Debug, Clone, Serialize)]
pub struct Rung {
    pub rate_hz: u32,
    pub period_us: f64,
    pub tcp_floor_us: Tail,
    pub raw_zenoh_us: Tail,
    pub bench_us: Tail,
    /// Shares of the ping-pongs' round trips under h.
    pub tcp_under_h: f64,
    pub raw_under_h: f64,
    /// Share of the bench's intervals (from tick 2) driven by the command of the sample
    /// before: each such command acted at its next tick (the loop closed in one tick).
    pub bench_next_tick: f64,
    pub ticks: u32,
    pub deadline_misses: u64,
    pub canary_late_wakeups: u64,
    pub watchdog_trips: u64,
    /// The bench's round trip over raw Zenoh's at this rate, p50 and p99.
    pub bench_over_raw: [f64; 2],
    pub bench_over_tcp: [f64; 2],
    /// Where the bench's median round trip goes (us).
    pub parts_p50_us: Parts,
    /// CPU each role used, per second of the trial (1.0: one CPU busy all the time).
    pub cpu: RoleCpu,
}

/// The bench's median round trip in parts (us): the plant's tick work up to the
/// sample's put (the status's tick lateness), the controller's compute (the trace's
/// `compute_ns`), and the rest, Zenoh's two hops with the wake-ups of each side's
/// threads (round trip less the other two; medians, so the parts only approximate a sum).
#[derive(Debug, Clone, Copy, Default, Serialize)]
pub struct Parts {
    pub plant_tick: f64,
    pub controller_compute: f64,
    pub transport: f64,
}

/// CPU seconds each role's process used over its life (set-up and wind-down included),
/// per second of the trial.
#[derive(Debug, Clone, Copy, Default, Serialize)]
pub struct RoleCpu {
    pub plant: f64,
    pub controller: f64,
    pub monitor: f64,
}

/// Follows the CPU time of the roles' processes while they run: the last reading of
/// each before it exits.
struct CpuWatch {
    stop: std::sync::Arc<std::sync::atomic::AtomicBool>,
    thread: std::thread::JoinHandle<Vec<(&'static str, f64)>>,
}

/// How often [`CpuWatch`] reads /proc.
const CPU_WATCH_PERIOD: Duration = Duration::from_millis(20);

impl CpuWatch {
    fn start(pids: &[(&'static str, u32)]) -> CpuWatch {
        let stop = std::sync::Arc::new(std::sync::atomic::AtomicBool::new(false));
        let (st, pids) = (stop.clone(), pids.to_vec());
        let thread = std::thread::spawn(move || {
            let mut last: Vec<(&'static str, f64)> = pids.iter().map(|(n, _)| (*n, 0.0)).collect();
            while !st.load(std::sync::atomic::Ordering::Relaxed) {
                for ((_, pid), (_, cpu)) in pids.iter().zip(last.iter_mut()) {
                    if let Some(s) = super::soak::process_cpu_s(*pid) {
                        *cpu = s;
                    }
                }
                std::thread::sleep(CPU_WATCH_PERIOD);
            }
            last
        });
        CpuWatch { stop, thread }
    }

    fn finish(self, trial_s: f64) -> RoleCpu {
        self.stop.store(true, std::sync::atomic::Ordering::Relaxed);
        let last = self.thread.join().unwrap_or_default();
        let of = |name: &str| last.iter().find(|(n, _)| *n == name).map_or(0.0, |(_, s)| s / trial_s);
        RoleCpu { plant: of("plant"), controller: of("controller"), monitor: of("monitor") }
    }
}

/// `count` round trips of `one` on absolute deadlines `period` apart.
fn paced(one: OneRoundTrip, count: usize, period: Duration) -> anyhow::Result<(LatencyHist, u64)> {
    let mut h = LatencyHist::new();
    let mut under = 0;
    // paced as the plant paces its ticks: the same timer slack and spin
    tighten_timer_slack()?;
    let t0 = Instant::now() + Duration::from_millis(10);
    for k in 0..count {
        sleep_until(t0 + period * k as u32);
        let ns = one()?;
        under += u64::from(ns < period.as_nanos() as u64);
        h.record_ns(ns);
    }
    Ok((h, under))
}

/// What the bench's loop did at one rate.
struct BenchLoop {
    us: Tail,
    parts: Parts,
    cpu: RoleCpu,
    next_tick: f64,
    ticks: u32,
    deadline_misses: u64,
    canary_late_wakeups: u64,
    watchdog_trips: u64,
}

/// The bench's real-time loop at `rate_hz` for `seconds`: its round trips from the
/// recording's statuses, the share of ticks closed in one tick, and its summary.
fn bench_at(rate_hz: u32, seconds: f64, affinity: Affinity, out: &Path, id: &str) -> anyhow::Result<BenchLoop> {
    let mut s = Scenario { clock: ClockMode::Realtime, duration_s: seconds, ..Scenario::default() };
    s.timing.tick_ns = 1_000_000_000 / u64::from(rate_hz);
    s.validate().with_context(|| format!("a trial at {rate_hz} Hz"))?;
    let dir = out.join(id);
    let l = Launch {
        figures: false,
        overwrite: true,
        priority: PriorityArgs { affinity, ..PriorityArgs::default() },
        ..Launch::new(s, id, dir.clone())
    };
    let mut watch = None;
    let r = launch(&l, |pids| watch = Some(CpuWatch::start(pids)))?;
    let cpu = watch.map(|w| w.finish(seconds)).unwrap_or_default();
    let summary = r.summary.with_context(|| format!("{id}: no summary ({:?})", r.failed))?;
    let timing = summary.timing.clone().context("a real-time summary has timing")?;
    let rec = hil_monitor::recording::read(&dir.join(hil_monitor::recording::MCAP_FILE))?;
    let mut rtt = LatencyHist::new();
    let (mut closed, mut ticks) = (0u64, 0u64);
    for (_, record) in &rec.records {
        if let Record::Status(st) = record {
            if st.rtt_ns > 0 {
                rtt.record_ns(u64::from(st.rtt_ns));
            }
            // the status of tick k describes [t_k-1, t_k]: on time, the command in force
            // there answers sample k-2 and took effect at t_k-1, its next tick
            if st.tick > 1 {
                ticks += 1;
                closed += u64::from(st.command_tick == st.tick - 2);
            }
        }
    }
    let us = tail(&rtt);
    let (plant_tick, controller_compute) = (timing.tick_jitter_us.p50, timing.compute_us.p50);
    let parts =
        Parts { plant_tick, controller_compute, transport: (us.p50 - plant_tick - controller_compute).max(0.0) };
    Ok(BenchLoop {
        us,
        parts,
        cpu,
        next_tick: closed as f64 / ticks.max(1) as f64,
        ticks: summary.ticks,
        deadline_misses: timing.deadline_misses,
        canary_late_wakeups: timing.platform_late_wakeups,
        watchdog_trips: summary.watchdog_trips,
    })
}

/// Measures every rung.
pub fn ladder(rates: &[u32], seconds: f64, affinity: Affinity, out: &Path) -> anyhow::Result<Vec<Rung>> {
    let standard = Variant { name: "standard", profile: ZenohProfile::Standard, env: vec![], hub: None };
    let mut rungs = Vec::new();
    for &rate in rates {
        let period = Duration::from_nanos(1_000_000_000 / u64::from(rate));
        let count = ((seconds * f64::from(rate)) as usize).max(100);
        eprintln!("perf --rates [{rate} Hz]: the TCP floor, raw Zenoh, then the bench, {count} round trips each");
        let (floor, floor_under) = with_tcp_pong(|one| paced(one, count, period))?;
        let id = format!("perf-rate-{rate}-{}", std::process::id());
        let (raw, raw_under) = with_raw_pong(&standard, &id, None, false, |one| paced(one, count, period))?;
        let b = bench_at(rate, seconds, affinity, out, &format!("{id}-rt"))?;
        let (tcp_floor_us, raw_zenoh_us) = (tail(&floor), tail(&raw));
        rungs.push(Rung {
            rate_hz: rate,
            period_us: 1e6 / f64::from(rate),
            bench_over_raw: [b.us.p50 / raw_zenoh_us.p50, b.us.p99 / raw_zenoh_us.p99],
            bench_over_tcp: [b.us.p50 / tcp_floor_us.p50, b.us.p99 / tcp_floor_us.p99],
            tcp_floor_us,
            raw_zenoh_us,
            bench_us: b.us,
            tcp_under_h: floor_under as f64 / count as f64,
            raw_under_h: raw_under as f64 / count as f64,
            bench_next_tick: b.next_tick,
            ticks: b.ticks,
            deadline_misses: b.deadline_misses,
            canary_late_wakeups: b.canary_late_wakeups,
            watchdog_trips: b.watchdog_trips,
            parts_p50_us: b.parts,
            cpu: b.cpu,
        });
    }
    Ok(rungs)
}

/// `hilbench perf --rates`: the ladder, its table (or JSON) and its figure.
pub fn run(args: &PerfArgs, rates: &[u32]) -> anyhow::Result<()> {
    anyhow::ensure!(
        args.rate_seconds.is_finite() && (0.5..=600.0).contains(&args.rate_seconds),
        hil_common::exit::BadInput(format!("--rate-seconds {}: 0.5 to 600", args.rate_seconds))
    );
    let sets = pin_ping_side(args)?;
    let out = args
        .out
        .clone()
        .unwrap_or_else(|| std::path::PathBuf::from("runs").join(format!("perf-{}", std::process::id())));
    hil_common::run_folder::create_folder(&out)?;
    let rungs = ladder(rates, args.rate_seconds, Affinity::Explicit(sets), &out)?;
    let [png, svg] = ["ladder.png", "ladder.svg"].map(|f| out.join(f));
    ladder_figure(&rungs, &png, &svg).with_context(|| format!("drawing {}", png.display()))?;
    crate::stdout::print_result(args.json, &rungs, |r| format!("{}\nfigure: {}\n", render(r), png.display()))?;
    Ok(())
}

/// The ladder as a table.
pub fn render(rungs: &[Rung]) -> String {
    let mut s = format!(
        "Round trips at each rate ({PING_BYTES} B out, {PONG_BYTES} B back), p50/p99/p99.9 (us); the same run and placement\n\n\
         | rate | h (us) | TCP floor | raw Zenoh | bench loop | bench / raw p50, p99 | bench / TCP p50, p99 | raw under h | bench: next tick | misses | canary late | trips | p50 parts: plant tick / controller / transport | CPU plant / controller / monitor |\n\
         |---|---|---|---|---|---|---|---|---|---|---|---|---|---|\n"
    );
    let t = |x: &Tail| format!("{:.0}/{:.0}/{:.0}", x.p50, x.p99, x.p999);
    for r in rungs {
        s += &format!(
            "| {} Hz | {:.0} | {} | {} | {} | {:.2}, {:.2} | {:.1}, {:.1} | {:.2} % | {:.2} % | {} | {} | {} | {:.0} / {:.0} / {:.0} | {:.0} / {:.0} / {:.0} % |\n",
            r.rate_hz,
            r.period_us,
            t(&r.tcp_floor_us),
            t(&r.raw_zenoh_us),
            t(&r.bench_us),
            r.bench_over_raw[0],
            r.bench_over_raw[1],
            r.bench_over_tcp[0],
            r.bench_over_tcp[1],
            100.0 * r.raw_under_h,
            100.0 * r.bench_next_tick,
            r.deadline_misses,
            r.canary_late_wakeups,
            r.watchdog_trips,
            r.parts_p50_us.plant_tick,
            r.parts_p50_us.controller_compute,
            r.parts_p50_us.transport,
            100.0 * r.cpu.plant,
            100.0 * r.cpu.controller,
            100.0 * r.cpu.monitor,
        );
    }
    s
}

const LADDER_SIZE: (u32, u32) = (1000, 620);

use plotters::prelude::*;

fn draw_ladder<DB: DrawingBackend>(root: &DrawingArea<DB, plotters::coord::Shift>, rungs: &[Rung]) -> anyhow::Result<()>
where
    DB::ErrorType: 'static,
{
    use hil_monitor::plot::{FAMILY, PALETTE};
    root.fill(&WHITE)?;
    let x_min = rungs.iter().map(|r| f64::from(r.rate_hz)).fold(f64::INFINITY, f64::min) * 0.8;
    let x_max = rungs.iter().map(|r| f64::from(r.rate_hz)).fold(0.0, f64::max) * 1.25;
    let y_max = rungs.iter().flat_map(|r| [r.bench_us.p99, r.raw_zenoh_us.p99, r.period_us]).fold(1.0, f64::max) * 1.5;
    let y_min = rungs.iter().map(|r| r.tcp_floor_us.p50).fold(f64::INFINITY, f64::min).max(1.0) * 0.6;
    let mut chart = ChartBuilder::on(root)
        .caption("Round trip against the loop's rate: TCP floor, raw Zenoh, the bench", (FAMILY, 18))
        .margin(14)
        .x_label_area_size(40)
        .y_label_area_size(60)
        .build_cartesian_2d((x_min..x_max).log_scale(), (y_min..y_max).log_scale())?;
    chart
        .configure_mesh()
        .x_desc("rate (Hz)")
        .y_desc("round trip (us)")
        .label_style((FAMILY, 13))
        .axis_desc_style((FAMILY, 14))
        .draw()?;
    let series: [(&str, RungTail); 3] =
        [("TCP floor", |r| &r.tcp_floor_us), ("raw Zenoh", |r| &r.raw_zenoh_us), ("bench loop", |r| &r.bench_us)];
    for (i, (name, of)) in series.iter().enumerate() {
        let color = PALETTE[i];
        let p50: Vec<(f64, f64)> = rungs.iter().map(|r| (f64::from(r.rate_hz), of(r).p50.max(y_min))).collect();
        let p99: Vec<(f64, f64)> = rungs.iter().map(|r| (f64::from(r.rate_hz), of(r).p99.max(y_min))).collect();
        chart
            .draw_series(LineSeries::new(p50.clone(), color.stroke_width(2)))?
            .label(format!("{name} p50"))
            .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 18, y)], color.stroke_width(2)));
        chart.draw_series(p50.iter().map(|p| Circle::new(*p, 4, color.filled())))?;
        chart
            .draw_series(DashedLineSeries::new(p99, 6, 4, color.stroke_width(1)))?
            .label(format!("{name} p99"))
            .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 18, y)], color.stroke_width(1)));
    }
    let h: Vec<(f64, f64)> = rungs.iter().map(|r| (f64::from(r.rate_hz), r.period_us)).collect();
    chart
        .draw_series(LineSeries::new(h, BLACK.mix(0.5)))?
        .label("the period h")
        .legend(|(x, y)| PathElement::new(vec![(x, y), (x + 18, y)], BLACK.mix(0.5)));
    hil_monitor::plot::draw_legend(&mut chart, SeriesLabelPosition::UpperLeft)?;
    root.present()?;
    Ok(())
}

/// Draws the ladder (p50 solid, p99 dashed, the period h in grey) into a PNG and an SVG.
pub fn ladder_figure(rungs: &[Rung], png: &Path, svg: &Path) -> anyhow::Result<()> {
    hil_monitor::png_and_svg!(draw_ladder, LADDER_SIZE, png, svg, rungs)
}
