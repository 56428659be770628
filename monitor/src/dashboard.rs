//! The terminal dashboard of `hilbench run --tui` (ratatui): per-joint velocity error,
//! desired against measured velocity, torques with saturation marks, round-trip and
//! jitter histograms, link counters. Fits an 80x24 terminal.
//!
//! Inputs: the run's records (the same [`Record`]s the monitor handles). State: a
//! [`Collector`] and the last [`WINDOW_S`] of each series. Output: one frame.

use crate::collector::{Collector, Record};
use hil_common::hist::LatencyHist;
use hil_common::joints::Joints;
use hil_common::scenario::Scenario;
use hil_common::wire::RunEvent;
use ratatui::Frame;
use ratatui::layout::{Constraint, Direction, Layout, Rect};
use ratatui::style::{Color, Style};
use ratatui::symbols::Marker;
use ratatui::text::Line;
use ratatui::widgets::{Axis, BarChart, Block, Chart, Dataset, GraphType, Paragraph};
use std::collections::VecDeque;

/// Seconds of each series on screen.
pub const WINDOW_S: f64 = 2.0;
/// Characters of a full-scale torque bar.
const TORQUE_BAR: usize = 12;
/// A chart's series: its name, its points (t, value) and its colour.
type Series<'a> = (&'a str, &'a VecDeque<(f64, f64)>, Color);

/// A joint's colour in the charts.
fn joint_color(j: usize) -> Color {
    [
        Color::Cyan,
        Color::Magenta,
        Color::Yellow,
        Color::Green,
        Color::Blue,
        Color::LightRed,
        Color::White,
        Color::LightCyan,
    ][j % 8]
}

/// Bars of each timing histogram.
const HIST_BARS: usize = 8;

pub struct Dashboard {
    bench_id: String,
    clock: &'static str,
    duration_s: f64,
    limits_nm: Joints<f64>,
    pub col: Collector,
    motion: hil_common::trajectory::Motion,
    error: Vec<VecDeque<(f64, f64)>>,
    desired: Vec<VecDeque<(f64, f64)>>,
    measured: Vec<VecDeque<(f64, f64)>>,
    tau_nm: Joints<f64>,
    saturated: Joints<bool>,
    now_s: f64,
    outcome: Option<String>,
}

fn push(q: &mut VecDeque<(f64, f64)>, p: (f64, f64), now: f64) {
    q.push_back(p);
    while q.front().is_some_and(|f| f.0 < now - WINDOW_S) {
        q.pop_front();
    }
}

impl Dashboard {
    pub fn new(s: &Scenario, bench_id: &str) -> Dashboard {
        Dashboard {
            bench_id: bench_id.into(),
            clock: match s.clock {
                hil_common::scenario::ClockMode::Lockstep => "lockstep",
                hil_common::scenario::ClockMode::Realtime => "realtime",
            },
            duration_s: s.duration_s,
            limits_nm: s.actuator.torque_limit_nm,
            col: Collector::new(s),
            motion: s.desired(),
            error: vec![VecDeque::new(); s.joints()],
            desired: vec![VecDeque::new(); s.joints()],
            measured: vec![VecDeque::new(); s.joints()],
            tau_nm: s.actuator.torque_limit_nm.map(|_| 0.0),
            saturated: s.actuator.torque_limit_nm.map(|_| false),
            now_s: 0.0,
            outcome: None,
        }
    }

    pub fn on_record(&mut self, r: &Record, at_ns: u64) {
        self.col.handle(r, at_ns);
        match r {
            Record::Status(st) if st.q_rad.len() == self.error.len() => {
                let t = st.tick as f64 * self.col.t_s_of(1);
                self.now_s = t;
                let qd = self.motion.velocity(t);
                for j in 0..self.error.len() {
                    push(&mut self.error[j], (t, qd[j] - st.dq_rad_s[j]), t);
                    push(&mut self.desired[j], (t, qd[j]), t);
                }
                self.tau_nm = st.tau_applied_nm;
                self.saturated = Joints::from_fn_like(&st.q_rad, |j| st.saturated & (1 << j) != 0);
            }
            Record::Trace(tr) if tr.dq_measured_rad_s.len() == self.measured.len() => {
                let t = tr.tick as f64 * self.col.t_s_of(1);
                for j in 0..self.measured.len() {
                    push(&mut self.measured[j], (t, tr.dq_measured_rad_s[j]), self.now_s);
                }
            }
            // the end the collector took (a forged or impossible one is not)
            Record::Event(RunEvent::Done { .. }) => {
                self.outcome = self.col.end_reason().map(|r| r.describe().into());
            }
            _ => {}
        }
    }

    pub fn outcome(&self) -> Option<&str> {
        self.outcome.as_deref()
    }

    /// Draws the whole dashboard into `area` of `f`.
    pub fn render(&self, f: &mut Frame) {
        let rows = Layout::default()
            .direction(Direction::Vertical)
            .constraints([
                Constraint::Length(1),
                Constraint::Min(7),
                Constraint::Length(2 + self.torque_lines() as u16),
                Constraint::Length(7),
                Constraint::Length(1),
            ])
            .split(f.area());
        let live = self.col.live();
        let state = if live.safe { "SAFE (watchdog)" } else { "armed" };
        f.render_widget(
            Paragraph::new(format!(
                "{} {} {} {:.2}/{:.0}s L2 {:.4} (1s {:.4}) {}",
                self.bench_id,
                self.col.controller(),
                self.clock,
                self.now_s,
                self.duration_s,
                live.l2_true_rad_s,
                live.l2_window_rad_s,
                state
            ))
            .style(Style::default().fg(if live.safe { Color::Red } else { Color::Green })),
            rows[0],
        );
        let top = Layout::default()
            .direction(Direction::Horizontal)
            .constraints([Constraint::Percentage(50), Constraint::Percentage(50)])
            .split(rows[1]);
        let names: Vec<(String, String, String)> =
            (1..=self.error.len()).map(|j| (format!("joint {j}"), format!("qd'{j}"), format!("q'{j}"))).collect();
        let errors: Vec<Series> =
            (0..self.error.len()).map(|j| (names[j].0.as_str(), &self.error[j], joint_color(j))).collect();
        self.chart(f, top[0], "velocity error (rad/s)", &errors);
        let velocities: Vec<Series> = (0..self.error.len())
            .flat_map(|j| {
                let dim = if j % 2 == 0 { Color::Gray } else { Color::DarkGray };
                [(names[j].1.as_str(), &self.desired[j], dim), (names[j].2.as_str(), &self.measured[j], joint_color(j))]
            })
            .collect();
        self.chart(f, top[1], "desired / measured (rad/s)", &velocities);
        self.torques_and_counters(f, rows[2], &live);
        let bottom = Layout::default()
            .direction(Direction::Horizontal)
            .constraints([Constraint::Percentage(50), Constraint::Percentage(50)])
            .split(rows[3]);
        let [rtt, jitter, _] = self.col.timing_hists();
        self.histogram(f, bottom[0], "round trip", rtt.1);
        self.histogram(f, bottom[1], "tick lateness", jitter.1);
        let footer = match &self.outcome {
            Some(o) => format!("run ended: {o}"),
            None => "q or Ctrl-C: stop the run (the recording is closed cleanly)".into(),
        };
        f.render_widget(Paragraph::new(footer).style(Style::default().fg(Color::Yellow)), rows[4]);
    }

    /// The torques against their limits, and the link and fault counters.
    fn torques_and_counters(&self, f: &mut Frame, area: Rect, live: &hil_common::wire::LiveMetrics) {
        let mid = Layout::default()
            .direction(Direction::Horizontal)
            .constraints([Constraint::Percentage(50), Constraint::Percentage(50)])
            .split(area);
        if self.tau_nm.len() > 2 {
            return self.compact_torques_and_counters(f, mid, live);
        }
        // one line a joint: one or two of them
        let torque: Vec<Line> = (0..self.tau_nm.len())
            .map(|j| {
                let frac = (self.tau_nm[j].abs() / self.limits_nm[j]).min(1.0);
                let bar = "#".repeat((frac * TORQUE_BAR as f64).round() as usize);
                let mark = if self.saturated[j] { " SAT" } else { "" };
                Line::styled(
                    format!(
                        "tau{} {:>6.1} of {:.0} Nm {:<w$}{}",
                        j + 1,
                        self.tau_nm[j],
                        self.limits_nm[j],
                        bar,
                        mark,
                        w = TORQUE_BAR
                    ),
                    Style::default().fg(if self.saturated[j] { Color::Red } else { Color::White }),
                )
            })
            .collect();
        f.render_widget(Paragraph::new(torque).block(Block::bordered().title("torque (saturated ticks)")), mid[0]);
        self.counters(f, mid[1], live);
    }

    /// Lines of the torque panel: one per joint up to two, then two joints a line.
    fn torque_lines(&self) -> usize {
        if self.tau_nm.len() <= 2 { 2 } else { self.tau_nm.len().div_ceil(2) }
    }

    /// The torques of an arm of more than two joints, two a line, in % of the limit.
    fn compact_torques_and_counters(
        &self,
        f: &mut Frame,
        mid: std::rc::Rc<[Rect]>,
        live: &hil_common::wire::LiveMetrics,
    ) {
        let lines: Vec<Line> = (0..self.tau_nm.len())
            .collect::<Vec<_>>()
            .chunks(2)
            .map(|js| {
                let text: Vec<String> = js
                    .iter()
                    .map(|&j| {
                        let pct = 100.0 * self.tau_nm[j].abs() / self.limits_nm[j];
                        let mark = if self.saturated[j] { " SAT" } else { "" };
                        format!("{}:{:>7.1} {:>3.0}%{mark:<4}", j + 1, self.tau_nm[j], pct)
                    })
                    .collect();
                let any_sat = js.iter().any(|&j| self.saturated[j]);
                Line::styled(text.join("  "), Style::default().fg(if any_sat { Color::Red } else { Color::White }))
            })
            .collect();
        f.render_widget(Paragraph::new(lines).block(Block::bordered().title("joint: torque N m, % of limit")), mid[0]);
        self.counters(f, mid[1], live);
    }

    fn counters(&self, f: &mut Frame, area: Rect, live: &hil_common::wire::LiveMetrics) {
        let sat: Vec<String> = live.saturated_ticks.iter().map(|n| n.to_string()).collect();
        let sat = if sat.len() <= 2 { sat.join(" / ") } else { sat.join(",") };
        let counters = vec![
            Line::from(format!("saturated {sat} ticks, trips {}", live.watchdog_trips)),
            Line::from(format!("gaps {} rejected {} misses {}", live.status_gaps, live.rejected, live.deadline_misses)),
        ];
        f.render_widget(Paragraph::new(counters).block(Block::bordered().title("links and faults")), area);
    }

    fn chart(&self, f: &mut Frame, area: Rect, title: &str, series: &[Series]) {
        let data: Vec<Vec<(f64, f64)>> = series.iter().map(|(_, q, _)| q.iter().copied().collect()).collect();
        let lim = data.iter().flatten().fold(1e-3f64, |m, p| m.max(p.1.abs())) * 1.1;
        let datasets: Vec<Dataset> = series
            .iter()
            .zip(&data)
            .map(|((name, _, color), d)| {
                Dataset::default()
                    .name(*name)
                    .marker(Marker::Braille)
                    .graph_type(GraphType::Line)
                    .style(Style::default().fg(*color))
                    .data(d)
            })
            .collect();
        let (t0, t1) = ((self.now_s - WINDOW_S).max(0.0), self.now_s.max(WINDOW_S));
        let chart = Chart::new(datasets)
            .block(Block::bordered().title(title.to_owned()))
            .x_axis(Axis::default().bounds([t0, t1]).labels([format!("{t0:.1}s"), format!("{t1:.1}s")]))
            .y_axis(Axis::default().bounds([-lim, lim]).labels([format!("{:.2}", -lim), format!("{lim:.2}")]));
        f.render_widget(chart, area);
    }

    fn histogram(&self, f: &mut Frame, area: Rect, title: &str, h: &LatencyHist) {
        let p = h.percentiles_us();
        let top = (p.p99 * 1.2).max(1.0);
        let width = top / HIST_BARS as f64;
        let mut bins = vec![0u64; HIST_BARS];
        for (edge, n) in h.buckets_us(width.max(0.001)) {
            bins[((edge / width) as usize).min(HIST_BARS - 1)] += n;
        }
        let labels: Vec<String> = (0..HIST_BARS).map(|i| format!("{:.0}", (i + 1) as f64 * width)).collect();
        let data: Vec<(&str, u64)> = labels.iter().map(String::as_str).zip(bins).collect();
        let title = if h.is_empty() {
            format!("{title}: none")
        } else {
            format!("{title} p50 {:.0} p99 {:.0} us", p.p50, p.p99)
        };
        f.render_widget(
            BarChart::default().block(Block::bordered().title(title)).data(&data).bar_width(3).bar_gap(1),
            area,
        );
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use hil_common::trajectory::desired_velocity;
    use hil_common::wire::{ControllerTrace, PlantStatus};
    use ratatui::Terminal;
    use ratatui::backend::TestBackend;

    fn screen(d: &Dashboard) -> String {
        let mut t = Terminal::new(TestBackend::new(80, 24)).unwrap();
        t.draw(|f| d.render(f)).unwrap();
        let buf = t.backend().buffer().clone();
        (0..24).map(|y| (0..80).map(|x| buf[(x, y)].symbol().to_owned()).collect::<String>() + "\n").collect()
    }

    /// Status `k` of a run whose round trip is 250 us; `saturated` the joint mask.
    fn status(
        k: u32,
        q_rad: Joints<f64>,
        dq_rad_s: Joints<f64>,
        tau_applied_nm: Joints<f64>,
        saturated: u8,
    ) -> PlantStatus {
        PlantStatus {
            tick: k,
            q_rad,
            dq_rad_s,
            tau_applied_nm,
            flags: if saturated != 0 { hil_common::wire::flags::SATURATED } else { 0 },
            saturated,
            lateness_ns: 5_000,
            rtt_ns: 250_000,
            injected_ns: 0,
            command_tick: k.saturating_sub(1),
            last_effect_tick: k,
        }
    }

    /// A one-joint arm's dashboard renders (its torque panel indexed a second joint).
    #[test]
    fn renders_a_one_joint_arm() {
        let dir = std::env::temp_dir().join(format!("hil-dash-one-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let urdf = dir.join("one.urdf");
        std::fs::write(
            &urdf,
            r#"<robot name="one"><link name="base"/><joint name="j1" type="revolute"><parent link="base"/><child link="l1"/><axis xyz="0 0 1"/><limit lower="-2" upper="2" effort="20" velocity="2"/></joint><link name="l1"><inertial><origin xyz="0.2 0 0"/><mass value="1"/><inertia ixx="0.01" ixy="0" ixz="0" iyy="0.01" iyz="0" izz="0.01"/></inertial></link></robot>"#,
        )
        .unwrap();
        let s = Scenario::from_toml_str(&format!("[arm]\nurdf = {:?}\n", urdf.to_str().unwrap()), "one.toml").unwrap();
        let mut d = Dashboard::new(&s, "bench-one");
        for k in 0..=100u32 {
            let st = status(k, [0.0].into(), [0.1].into(), [3.0].into(), 0);
            d.on_record(&Record::Status(st), u64::from(k) * 1_000_000);
        }
        let text = screen(&d);
        assert!(text.contains("tau1") && !text.contains("tau2"), "{text}");
        let _ = std::fs::remove_dir_all(&dir);
    }

    /// A 7-joint arm's dashboard: a torque line per two joints, still 80x24.
    #[test]
    fn renders_a_seven_joint_arm_in_80x24() {
        let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../examples/arms/panda.toml");
        let s = Scenario::from_file(&path).unwrap();
        let mut d = Dashboard::new(&s, "bench-panda");
        for k in 0..=500u32 {
            let qd = s.desired().velocity(f64::from(k) * 1e-3);
            let st = status(
                k,
                qd.map(|_| 0.0),
                qd.map(|v| v - 0.01),
                qd.map(|_| 12.0),
                if k == 500 { 0b100_0000 } else { 0 },
            );
            d.on_record(&Record::Status(st), u64::from(k) * 1_000_000);
        }
        let text = screen(&d);
        println!("{text}");
        assert!(text.contains("1:   12.0  14%"), "{text}");
        assert!(text.contains("3:   12.0  14%") && text.contains("7:   12.0 100% SAT"), "{text}");
        assert!(text.contains("saturated 0,0,0,0,0,0,1 ticks"), "{text}");
        assert!(text.lines().count() == 24 && text.lines().all(|l| l.chars().count() == 80));
    }

    #[test]
    fn renders_the_run_in_80x24() {
        let s = Scenario { clock: hil_common::scenario::ClockMode::Realtime, ..Scenario::default() };
        let mut d = Dashboard::new(&s, "bench-7");
        for k in 0..=800u32 {
            let t = f64::from(k) * 0.0025;
            let qd = desired_velocity(t);
            let sat = if k == 800 { hil_common::wire::flags::SATURATED } else { 0 };
            let st = PlantStatus {
                tick: k,
                q_rad: [0.0; 2].into(),
                dq_rad_s: [qd[0] - 0.05, qd[1]].into(),
                tau_applied_nm: [42.5, -15.0].into(),
                flags: sat,
                saturated: if k == 800 { 0b10 } else { 0 },
                lateness_ns: 5_000,
                rtt_ns: 250_000,
                injected_ns: 0,
                command_tick: k.saturating_sub(1),
                last_effect_tick: k,
            };
            d.on_record(&Record::Status(st), u64::from(k) * 2_500_000);
            let tr = ControllerTrace {
                tick: k,
                dq_measured_rad_s: [qd[0], qd[1]].into(),
                qd_dot_rad_s: [qd[0], qd[1]].into(),
                error_rad_s: [0.0; 2].into(),
                z_rad: [0.0; 2].into(),
                tau_nm: [42.5, -15.0].into(),
                compute_ns: 10_000,
                rejected: 3,
            };
            d.on_record(&Record::Trace(tr), u64::from(k) * 2_500_000 + 1000);
        }
        let text = screen(&d);
        println!("{text}");
        assert!(text.contains("bench-7 pd-compensation realtime 2.00/10s"), "{text}");
        assert!(text.contains("L2 0.0500"), "the running L2 of a constant 0.05 error: {text}");
        assert!(text.contains("velocity error"));
        assert!(text.contains("tau1   42.5 of 200 Nm ###"), "{text}");
        assert!(text.contains("tau2  -15.0 of 15 Nm ############ SAT"), "{text}");
        assert!(text.contains("round trip p50 250 p99 250 us"), "{text}");
        assert!(text.contains("rejected 3"), "{text}");
        assert!(text.contains("q or Ctrl-C"));
        assert!(text.lines().count() == 24 && text.lines().all(|l| l.chars().count() == 80));
    }
}
