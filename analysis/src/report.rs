//! `analyze`: the predictions for a scenario, per law, as a table or JSON.
//!
//! Each law is linearised at frozen points along the trial's desired motion; a margin is
//! that of the worst point (the configuration q2 where it is smallest). Frozen-time
//! eigenvalues are not a proof for the time-varying loop: a loop can be unstable with
//! every frozen point stable (the motion varies fast against the loop's time constants:
//! eq. (21)'s joint 1 oscillates at 15 rad/s) or stay bounded with some unstable ones (it
//! passes through them quickly). The predictions say where tracking is lost, not by how
//! much; saturation, Coulomb friction and the quantisation are outside the linear loop.

use crate::arm_loop::arm_loop;
use crate::cost::{Noise, TickDelays, constant_delay_cost, random_delay_cost};
use crate::jitter::jitter_margin_at;
use crate::linear::{Frozen, Linear, VelocityLoop, along_trajectory};
use crate::margins::{Policy, UnknownAt, boundary_s, first_unstable_ticks, rho};
use crate::sampled::Loop;
use hil_common::joints::Joints;
use hil_common::scenario::{Actuation, Law, Scenario, ScenarioError};
use hil_plant::network::Impairments;
use serde::Serialize;

/// The largest constant delay the analysis looks at (s).
pub const MAX_DELAY_S: f64 = 0.010;
/// Frozen points along the trial's motion.
pub const FROZEN_POINTS: usize = 24;
/// The oldest command age the jump-linear model keeps (ticks; at most the watchdog's).
const MAX_AGE_TICKS: usize = 8;
/// Draws of the links to estimate the random delays' distribution.
const DELAY_DRAWS: u32 = 4_000;

/// The predictions for one law.
#[derive(Debug, Clone, Serialize)]
pub struct LawAnalysis {
    pub law: String,
    /// The largest constant extra delay that keeps the loop stable under the scenario's
    /// actuation policy (ms); null when it is not stable at the scenario's own delay.
    pub delay_margin_ms: Option<f64>,
    /// The same in whole extra ticks with `next-tick` actuation.
    pub delay_margin_ticks: Option<u32>,
    /// The first unstable total delay, with the hold split at any instant (ms); null:
    /// stable up to 10 ms.
    pub boundary_ms: Option<f64>,
    /// The first unstable total delay in whole ticks (`next-tick`).
    pub unstable_ticks: Option<u32>,
    /// Where the margin is smallest: q2 (joint 2's angle; joint 1's on a one-joint
    /// arm), the whole configuration q and the time on the motion.
    pub worst_q2_rad: f64,
    pub worst_q_rad: Vec<f64>,
    pub worst_t_s: f64,
    /// rho at the scenario's delay, worst point.
    pub rho_nominal: f64,
    /// The velocity loop's rates at the worst point (1/s): the eigenvalues of
    /// -(A_v + B_v K_dq), dv' = -R dv + ... (real parts, smaller first, one per joint).
    /// A loop of rate k with a delay d loses its phase margin near d = pi / (2 k): the
    /// fastest sets the margin.
    pub loop_rates_per_s: Vec<f64>,
    /// The jitter margin at the scenario's delay (ms): extra time-varying delay in
    /// [0, J] that the small-gain bound proves harmless (at most h - f).
    pub jitter_margin_ms: f64,
    /// Predicted RMS velocity error of the linear loop under the noise (rad/s), at the
    /// scenario's delay (random delays: the jump-linear loop); null: not (mean-square)
    /// stable.
    pub expected_rms_rad_s: Option<f64>,
    /// Random delays: the stationary probability that the command in force is older
    /// than one tick.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub p_age_over_1: Option<f64>,
    /// Why the margins are unknown (null fields then mean "not computed", not
    /// "unstable"): eigenvalues that could not be computed, or a PD law's frozen loop
    /// growing at zero delay, in continuous time too, no faster than the motion changes
    /// the arm's inertia ([`frozen_test_inconclusive`]); absent when they were computed.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub unknown: Option<String>,
    /// (total delay ms, rho) at the worst point, 0 to 10 ms.
    pub rho_curve: Vec<(f64, f64)>,
    /// (constant delay ms, jitter margin ms) at the worst point, every h/2 from 0 to the
    /// boundary: how much time-varying delay each constant delay leaves room for.
    pub jitter_curve: Vec<(f64, f64)>,
}

/// The predictions for a scenario.
#[derive(Debug, Clone, Serialize)]
pub struct Analysis {
    pub h_ms: f64,
    pub actuation: String,
    /// The scenario's constant command delay: K h + c + the links' least delays (ms).
    pub nominal_delay_ms: f64,
    /// The delay the board gives it (rounded up to a tick or a substep).
    pub effective_delay_ms: f64,
    /// The links draw random delays (jitter, loss, reordering).
    pub random_delays: bool,
    /// The scenario's own law, and its predictions at the top level.
    pub law: String,
    pub delay_margin_ms: Option<f64>,
    pub delay_margin_ticks: Option<u32>,
    pub worst_q2_rad: f64,
    pub jitter_margin_ms: f64,
    pub laws: Vec<LawAnalysis>,
    /// Where the prediction can be wrong.
    pub caveats: Vec<&'static str>,
}

pub const CAVEATS: [&str; 4] = [
    "frozen-time eigenvalues are not a proof for a time-varying loop: the motion's configuration and velocity change as fast as the loop settles (eq. 21's joint 1 oscillates at 15 rad/s)",
    "the linear loop has no torque saturation, Coulomb friction (a disturbance here) or quantisation: tracking can be lost by saturation before the predicted margin, and a poorly damped stable loop already tracks badly",
    "the plant acts at substep boundaries; on-arrival delays are rounded up to them",
    "random delays are taken per command, independent, in whole ticks (exact for next-tick, conservative by up to h for on-arrival); the jitter margin is a sufficient bound",
];

/// The noise of the scenario ([`crate::cost`]).
pub fn noise(s: &Scenario) -> Noise {
    let q = |counts: i64| if counts > 0 { std::f64::consts::TAU / counts as f64 } else { 0.0 };
    let c = &s.sensor.encoder_counts;
    let n = s.joints();
    let per_joint = |f: &dyn Fn(usize) -> f64| Joints::try_from_fn(n, f).unwrap_or_default();
    Noise {
        position_var: per_joint(&|i| q(c.get(i).copied().unwrap_or(0)).powi(2) / 12.0),
        torque_var: per_joint(&|i| s.friction.coulomb_nm.get(i).map_or(0.0, |f| f.powi(2))),
    }
}

pub fn policy(s: &Scenario) -> Policy {
    let g = s.timing.grid();
    Policy { actuation: s.timing.actuation, h_s: g.period_s(), substep_s: g.substep_ns() as f64 / 1e9 }
}

/// The constant part of a command's delay (s): K h + c and each link's least delay.
pub fn nominal_delay_s(s: &Scenario) -> f64 {
    let least = |l: &hil_common::scenario::LinkSection| l.spec().map(|x| x.min_delay_ns()).unwrap_or(0);
    (s.timing.command_latency_ns() + least(&s.link.sensor) + least(&s.link.command) + least(&s.link.compute)) as f64
        / 1e9
}

/// The links draw random delays.
pub fn has_random_delays(s: &Scenario) -> bool {
    [&s.link.sensor, &s.link.command, &s.link.compute].iter().any(|l| {
        l.spec().is_ok_and(|x| {
            x.jitter_ns > 0
                || x.loss != hil_common::impair::Loss::None
                || x.reorder > 0.0
                || matches!(x.distribution, hil_common::impair::Distribution::Table(_))
        })
    })
}

/// The distribution of a command's delay in whole ticks, from the scenario's own link
/// models: sensor delay (a sample overtaken by a newer one is never answered) + compute
/// + command link, rounded up to a tick.
pub fn tick_delays(s: &Scenario, max_ticks: usize) -> TickDelays {
    let mut p = vec![0.0; max_ticks + 1];
    let Ok(mut net) = Impairments::from_scenario(s) else { return TickDelays { p } };
    let h = s.timing.tick_ns;
    let n = DELAY_DRAWS;
    let sensor: Vec<Option<u64>> =
        (0..n).map(|k| net.sample_deliveries(k, u64::from(k) * h).into_iter().min()).collect();
    // a sample is used if no newer one reached the controller before it
    let mut newest_arrival = u64::MAX;
    let mut used = vec![false; n as usize];
    for k in (0..n as usize).rev() {
        if let Some(at) = sensor[k] {
            used[k] = at < newest_arrival;
            newest_arrival = newest_arrival.min(at);
        }
    }
    for k in 0..n {
        let (Some(at), true) = (sensor[k as usize], used[k as usize]) else { continue };
        let Some(arrive) = net.command_arrivals(k, at).into_iter().min() else { continue };
        let ticks = (arrive - u64::from(k) * h).div_ceil(h) as usize;
        if ticks <= max_ticks {
            p[ticks] += 1.0 / f64::from(n);
        }
    }
    TickDelays { p }
}

/// J (rad^2/s^2) of loop `lp` under the scenario's noise and delays (None: not
/// mean-square stable), and with random delays the stationary probability that the
/// command in force is older than one tick. `eff_s`: the effective constant delay.
pub fn expected_cost(s: &Scenario, lp: &Loop, eff_s: f64) -> (Option<f64>, Option<f64>) {
    let noise = noise(s);
    if has_random_delays(s) {
        let cap = age_cap(s);
        let jc = random_delay_cost(lp, s.controller.velocity, &tick_delays(s, cap + 4), cap, &noise);
        (jc.j, Some(jc.p_older))
    } else {
        (constant_delay_cost(lp, s.controller.velocity, eff_s, &noise), None)
    }
}

/// The loops of a law over the frozen points: the first unstable whole tick over all,
/// the least boundary delay (s) and its point, and why the margins are unknown, if they
/// are.
struct Scan {
    unstable_ticks: Option<usize>,
    worst: (f64, usize),
    unknown: Option<String>,
}

fn scan(loops: &[Loop], points: &[Frozen], h: f64, max_ticks: usize) -> Scan {
    // whole ticks at every point; the fractional boundary searched from each point's
    // last stable whole tick (rho grows with the delay on these loops: the scan from 0
    // finds the same boundaries, at four times the cost)
    let mut unstable_ticks: Option<usize> = None;
    let mut worst = (f64::INFINITY, 0usize);
    let per_point = crate::par::par_map(loops, |lp| {
        let n = first_unstable_ticks(lp, 0, max_ticks + 1);
        let from = match n {
            Ok(Some(n)) => (n.saturating_sub(1) as f64 * h).min(MAX_DELAY_S),
            _ => MAX_DELAY_S,
        };
        (n, boundary_s(lp, from, MAX_DELAY_S).unwrap_or(f64::INFINITY))
    });
    // a point whose eigenvalues could not be computed leaves the law's margins unknown:
    // none is reported rather than a number that may be wrong
    let unknown = per_point.iter().enumerate().find_map(|(i, (n, _))| match n {
        Err(UnknownAt(k)) => Some(format!(
            "the eigenvalues of the loop at t = {:.3} s with {k} ticks of delay could not be computed",
            points[i].t_s
        )),
        Ok(_) => None,
    });
    let per_point: Vec<(Option<usize>, f64)> = per_point.into_iter().map(|(n, b)| (n.unwrap_or(None), b)).collect();
    for (i, (n, b)) in per_point.into_iter().enumerate() {
        if let Some(n) = n {
            unstable_ticks = Some(unstable_ticks.map_or(n, |m| m.min(n)));
        }
        if b < worst.0 {
            worst = (b, i);
        }
    }
    Scan { unstable_ticks, worst, unknown }
}

/// Why the frozen-time test cannot decide a PD law's loop, if it cannot: the sampled
/// loop grows at zero delay, and at every point where it does the frozen loop grows in
/// continuous time too ([`VelocityLoop::continuous_growth_per_s`]: not the sampling's
/// doing), no faster than the motion changes the arm's inertia there
/// ([`Linear::inertia_rate_per_s`]).
///
/// The PD laws (eqs. 15, 18) keep the moving loop's energy s^T M(q) s / 2 decreasing
/// because M' - 2C is skew-symmetric; a frozen point keeps C but not M', and the growth
/// that leaves out can reach that rate. Such an "unstable at zero delay" says nothing of
/// the trial (the light arms' PD trials complete with small errors where it was said:
/// docs/arms.md). Inverse dynamics (eq. 13) cancels the arm, dv' = -K_v dv: its frozen
/// loop is the moving one, and a growth there is the loop's.
pub fn frozen_test_inconclusive(
    linear: &Linear,
    law: Law,
    lins: &[VelocityLoop],
    loops: &[Loop],
    points: &[Frozen],
) -> Option<String> {
    if law == Law::InverseDynamics {
        return None;
    }
    let mut worst: Option<(usize, f64, f64)> = None;
    for (i, lp) in loops.iter().enumerate() {
        if rho(lp, 0.0) < 1.0 {
            continue;
        }
        let (growth, rate) = (lins[i].continuous_growth_per_s(), linear.inertia_rate_per_s(&points[i]));
        // a sampled growth whose continuous loop does not grow is the sampling's (a gain
        // past its limit); one that grows faster than the inertia changes is the loop's;
        // NaN decides nothing either way
        if !(growth > 0.0 && growth <= rate) {
            return None;
        }
        if worst.is_none_or(|(_, g, _)| growth > g) {
            worst = Some((i, growth, rate));
        }
    }
    let (i, growth, rate) = worst?;
    Some(format!(
        "at zero delay the frozen loop grows, without the sampling too ({growth:.2}/s at t = {:.3} s), no faster than \
         the motion changes the arm's inertia there ({rate:.2}/s): a frozen point leaves that change out, and with it \
         what keeps this law's loop stable along the motion (its energy s^T M s / 2 decreases, M' - 2C skew); no \
         margin is predicted",
        points[i].t_s
    ))
}

fn analyze_law(s: &Scenario, linear: &Linear, law: Law, points: &[Frozen]) -> LawAnalysis {
    let pol = policy(s);
    let h = pol.h_s;
    let d0 = nominal_delay_s(s);
    let lins: Vec<_> = points.iter().map(|p| linear.at(law, p)).collect();
    let loops: Vec<Loop> = lins.iter().map(|lin| arm_loop(lin, s.controller.velocity, h)).collect();
    let max_ticks = (MAX_DELAY_S / h).round() as usize;
    let Scan { unstable_ticks, worst, unknown } = scan(&loops, points, h, max_ticks);
    let unknown = unknown.or_else(|| {
        if unstable_ticks == Some(0) { frozen_test_inconclusive(linear, law, &lins, &loops, points) } else { None }
    });
    let (b, wi) = worst;
    let boundary = b.is_finite().then_some(b);
    let lp = &loops[wi];
    let lin = &lins[wi];
    let loop_rates_per_s = lin.rates_per_s();
    let d0_ticks = (d0 / h - 1e-9).ceil().max(0.0) as usize;
    let eff = pol.effective_s(d0);
    let delay_margin_ticks = match unstable_ticks {
        Some(n) if n > d0_ticks => Some((n - 1 - d0_ticks) as u32),
        Some(_) => None,
        None => Some((max_ticks + 1 - d0_ticks) as u32),
    };
    let delay_margin_ms = match pol.actuation {
        // whole ticks: the first unstable tick over every point
        Actuation::NextTick => delay_margin_ticks.map(|_| {
            let first_bad = unstable_ticks.map_or(MAX_DELAY_S + h, |n| n as f64 * h);
            ((first_bad - h) - d0).max(0.0) * 1e3
        }),
        Actuation::OnArrival => pol.margin_s(d0, boundary, MAX_DELAY_S).map(|x| x * 1e3),
    };
    let delays: Vec<f64> = (0..=80).map(|i| MAX_DELAY_S * i as f64 / 80.0).collect();
    let rho_curve: Vec<(f64, f64)> = crate::par::par_map(&delays, |d| (d * 1e3, rho(lp, *d)));
    let unscaled = crate::arm_loop::velocity_rows(lin.joints()).end;
    let half = h / 2.0;
    let last = boundary.map_or(MAX_DELAY_S, |b| b.min(MAX_DELAY_S));
    let constant: Vec<f64> = (0..).map(|k| k as f64 * half).take_while(|d| *d < last - 1e-12).collect();
    let jitter_curve: Vec<(f64, f64)> =
        crate::par::par_map(&constant, |d| (d * 1e3, jitter_margin_at(lp, *d, unscaled) * 1e3));
    let (expected, p_age) = expected_cost(s, lp, eff);
    let known = unknown.is_none();
    LawAnalysis {
        law: law.name().to_owned(),
        delay_margin_ms: delay_margin_ms.filter(|_| known),
        delay_margin_ticks: delay_margin_ticks.filter(|_| known),
        boundary_ms: boundary.map(|x| x * 1e3).filter(|_| known),
        unstable_ticks: unstable_ticks.map(|n| n as u32).filter(|_| known),
        worst_q2_rad: points[wi].q_rad.get(1).or(points[wi].q_rad.first()).copied().unwrap_or(0.0),
        worst_q_rad: points[wi].q_rad.to_vec(),
        worst_t_s: points[wi].t_s,
        rho_nominal: rho(lp, eff),
        loop_rates_per_s,
        jitter_margin_ms: jitter_margin_at(lp, eff, unscaled) * 1e3,
        expected_rms_rad_s: expected.map(f64::sqrt),
        p_age_over_1: p_age,
        unknown,
        rho_curve,
        jitter_curve,
    }
}

/// The expected cost of `law` under measured command delays `d` (a run's recorded
/// timing, `hilbench analyze --timing`): the jump-linear model of [`random_delay_cost`]
/// fed those delays instead of the link models', at the worst of the trial's frozen
/// points (J None there: not mean-square stable).
pub fn measured_delay_cost(s: &Scenario, law: Law, d: &TickDelays) -> Result<crate::cost::JumpCost, ScenarioError> {
    let h = policy(s).h_s;
    let linear = Linear::of(s)?;
    let cap = age_cap(s);
    let noise = noise(s);
    let cost_at = |p: &Frozen| {
        let lp = arm_loop(&linear.at(law, p), s.controller.velocity, h);
        random_delay_cost(&lp, s.controller.velocity, d, cap, &noise)
    };
    // the points on every core (a 7-joint arm's jump-linear loop takes seconds a law)
    let costs = crate::par::par_map(&frozen_points(s), cost_at);
    Ok(costs
        .into_iter()
        .reduce(|a, b| match (a.j, b.j) {
            (None, _) => a,
            (_, None) => b,
            (Some(x), Some(y)) => {
                if y > x {
                    b
                } else {
                    a
                }
            }
        })
        .unwrap_or(crate::cost::JumpCost { j: None, p_older: 0.0 }))
}

/// The ages a run's commands can have in the jump-linear model: its watchdog, capped.
pub fn age_cap(s: &Scenario) -> usize {
    (s.timing.watchdog_ticks.max(1) as usize).min(MAX_AGE_TICKS)
}

/// The frozen points of a scenario's trial.
pub fn frozen_points(s: &Scenario) -> Vec<Frozen> {
    along_trajectory(&s.desired(), &s.initial.q_rad, s.duration_s, FROZEN_POINTS)
}

/// The most states the analysis's delayed loop may hold: one per joint for each tick of
/// delay in it (the margin scan's loops reach [`MAX_DELAY_S`], the scenario's own its
/// delay). Its cost grows with the cube: the paper's arm at 1 s of delay (400 ticks, 800
/// states) took 18 s here, at 2 s more than a minute; the Panda at 100 ms (100 ticks at
/// 1 kHz, 700 states) 10 s, at 500 ms more than 100 s.
pub const MAX_DELAY_STATES: usize = 1000;

/// The states of the loop of scenario `s` at `delay_s` of delay: a joint's for each tick.
fn delay_states(s: &Scenario, delay_s: f64) -> f64 {
    ((delay_s / policy(s).h_s).ceil() + 1.0) * s.joints() as f64
}

/// Why the analysis does not take the scenario (None: it does): its loop would hold more
/// than [`MAX_DELAY_STATES`] states.
pub fn delay_out_of_range(s: &Scenario) -> Option<String> {
    refusal(s, nominal_delay_s(s).max(MAX_DELAY_S))
}

/// Why a sweep's point gets no prediction (None: it does): the one loop a prediction
/// builds, at the point's own delay, would hold more than [`MAX_DELAY_STATES`] states.
pub fn prediction_out_of_range(s: &Scenario) -> Option<String> {
    refusal(s, nominal_delay_s(s))
}

fn refusal(s: &Scenario, delay_s: f64) -> Option<String> {
    let states = delay_states(s, delay_s);
    let h_ms = policy(s).h_s * 1e3;
    (!(states <= MAX_DELAY_STATES as f64)).then(|| {
        format!(
            "{:.3} s of delay (the margins are searched to {:.0} ms) at a tick of {h_ms:.3} ms on {} joints is a loop \
             of {states} states, more than the {MAX_DELAY_STATES} the analysis takes (its time grows with their \
             cube); analyze a shorter delay or a longer tick (timing.tick_ns), or run the trial (`sim`), which takes \
             any delay",
            nominal_delay_s(s),
            MAX_DELAY_S * 1e3,
            s.joints()
        )
    })
}

/// The predictions for every law of the scenario (its own first); a URDF arm's file is
/// read (it can fail).
pub fn analyze(s: &Scenario) -> Result<Analysis, ScenarioError> {
    analyze_with_progress(s, |_, _, _| {})
}

/// [`analyze`], calling `progress(law, k, of)` as the k-th law of `of` begins (a 7-joint
/// arm takes seconds: a caller shows it).
pub fn analyze_with_progress(
    s: &Scenario,
    mut progress: impl FnMut(Law, usize, usize),
) -> Result<Analysis, ScenarioError> {
    if let Some(why) = delay_out_of_range(s) {
        return Err(ScenarioError::Invalid { field: "link (the analysis's delay)".into(), message: why });
    }
    let linear = Linear::of(s)?;
    let points = frozen_points(s);
    let mut laws = vec![s.controller.law];
    laws.extend(Law::ALL.iter().copied().filter(|l| *l != s.controller.law));
    let per: Vec<LawAnalysis> = laws
        .iter()
        .enumerate()
        .map(|(k, l)| {
            progress(*l, k + 1, laws.len());
            analyze_law(s, &linear, *l, &points)
        })
        .collect();
    let pol = policy(s);
    let d0 = nominal_delay_s(s);
    let own = &per[0];
    Ok(Analysis {
        h_ms: pol.h_s * 1e3,
        actuation: match s.timing.actuation {
            Actuation::NextTick => "next-tick".into(),
            Actuation::OnArrival => "on-arrival".into(),
        },
        nominal_delay_ms: d0 * 1e3,
        effective_delay_ms: pol.effective_s(d0) * 1e3,
        random_delays: has_random_delays(s),
        law: own.law.clone(),
        delay_margin_ms: own.delay_margin_ms,
        delay_margin_ticks: own.delay_margin_ticks,
        worst_q2_rad: own.worst_q2_rad,
        jitter_margin_ms: own.jitter_margin_ms,
        caveats: CAVEATS.to_vec(),
        laws: per,
    })
}

impl Analysis {
    /// A table a person reads.
    pub fn to_text(&self) -> String {
        let opt = |x: Option<f64>, unit: &str| x.map_or("-".to_owned(), |v| format!("{v:.3}{unit}"));
        let mut t = format!(
            "h {:.3} ms, {} actuation, delay {:.3} ms (acts at {:.3} ms){}\n\n",
            self.h_ms,
            self.actuation,
            self.nominal_delay_ms,
            self.effective_delay_ms,
            if self.random_delays { ", random delays on the links" } else { "" }
        );
        t += &format!(
            "{:<18} {:>9} {:>6} {:>11} {:>9} {:>8} {:>15} {:>7} {:>9} {:>9}\n",
            "law",
            "margin ms",
            "ticks",
            "boundary",
            "unst. at",
            "worst q2",
            "rates 1/s",
            "rho",
            "jitter ms",
            "RMS rad/s"
        );
        for l in &self.laws {
            if let Some(why) = &l.unknown {
                t += &format!("{:<18} unknown: {why}\n", l.law);
                continue;
            }
            t += &format!(
                "{:<18} {:>9} {:>6} {:>11} {:>9} {:>8.3} {:>15} {:>7.4} {:>9.3} {:>9}\n",
                l.law,
                opt(l.delay_margin_ms, ""),
                l.delay_margin_ticks.map_or("-".to_owned(), |n| n.to_string()),
                opt(l.boundary_ms, " ms"),
                l.unstable_ticks.map_or("-".to_owned(), |n| format!("{n} ticks")),
                l.worst_q2_rad,
                format!(
                    "{:.0}, {:.0}",
                    l.loop_rates_per_s.first().unwrap_or(&f64::NAN),
                    l.loop_rates_per_s.last().unwrap_or(&f64::NAN)
                ),
                l.rho_nominal,
                l.jitter_margin_ms,
                opt(l.expected_rms_rad_s, ""),
            );
        }
        t += "\nmargin: extra constant delay that keeps the loop stable under this actuation; ticks: the same in\n\
              whole ticks with next-tick; boundary: first unstable total delay with the hold split at any instant;\n\
              rates: the velocity loop's slowest and fastest eigen-rates at the worst configuration (the fastest\n\
              sets the margin);\n\
              jitter: extra time-varying delay proven harmless (small gain); RMS: the linear loop's velocity error\n\
              under encoder and Coulomb noise. Where this can be wrong:\n";
        for c in &self.caveats {
            t += &format!("- {c}\n");
        }
        t
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::linear::{Linear, at_rest};
    use crate::margins::rho;
    use hil_common::arm::{ArmModel, ArmParams};
    use hil_common::scenario::VelocitySource;
    use nalgebra::Vector2;

    /// Section 3's DC-motor reduction (eqs. 10-12): with M = J and C = F constant and
    /// g = 0 each law is a PI velocity loop, d tau = -kv' dv + ki' dz, with section 3's
    /// gains (inverse dynamics kv' = J Kv - F, ki' = J Ki: F is cancelled by C' q'; PD with
    /// compensation J L + Kv, F L + Ki; PD+ Kv, Ki: F acts on qd'). The linearisation
    /// finds them; and the sampled loop of J v' = -F v + u, exact velocity, no delay
    /// (v_k+1 = phi v_k + gamma u_k, z_k+1 = z_k - h v_k) has the characteristic
    /// polynomial z^2 - (1 + a) z + a + h gamma ki' with a = phi - gamma kv'.
    #[test]
    fn the_dc_motor_reduction_gives_the_pi_loop_polynomial() {
        let arm = ArmParams { l1_m: 0.0, lc1_m: 0.0, lc2_m: 0.0, m2_kg: 0.0, ..ArmParams::PAPER };
        let mut s = Scenario::default();
        s.arm.params = arm;
        let jm = ArmModel::<f64>::new(&arm).inertia(&Vector2::zeros())[(0, 0)];
        let f = arm.b1_nms;
        let h = s.timing.grid().period_s();
        for law in Law::ALL {
            let g = law.paper_gains();
            let (kv, ki, lam) = (g.kv[0], g.ki[0], g.ki[0] / g.kv[0]);
            let (kv_pi, ki_pi) = match law {
                Law::InverseDynamics => (jm * kv - f, jm * ki),
                Law::PdCompensation => (jm * lam + kv, f * lam + ki),
                Law::PdPlus => (kv, ki),
            };
            let lin = Linear::of(&s).unwrap().at(law, &at_rest(0.3));
            assert!((lin.k_dq[(0, 0)] + kv_pi).abs() < 1e-6 * kv_pi.abs(), "{law:?}: {}", lin.k_dq);
            assert!((lin.k_z[(0, 0)] - ki_pi).abs() < 1e-6 * ki_pi.abs(), "{law:?}: {}", lin.k_z);
            // the motor alone (joint 2 another motor, uncoupled)
            let d = |a: f64, b: f64| nalgebra::DMatrix::from_row_slice(2, 2, &[a, 0.0, 0.0, b]);
            let motor = crate::linear::VelocityLoop {
                a_v: d(-f / jm, -1.0),
                b_v: d(1.0 / jm, 1.0),
                k_dq: d(-kv_pi, -1.0),
                k_z: d(ki_pi, 1.0),
            };
            let lp = crate::arm_loop::arm_loop(&motor, VelocitySource::Exact, h);
            let cl = lp.close(crate::sampled::Delay { ticks: 0, frac_s: 0.0 });
            // joint 1's block: rows/cols 0 (v1) and 2 (z1)
            let sub = nalgebra::Matrix2::new(cl.f[(0, 0)], cl.f[(0, 2)], cl.f[(2, 0)], cl.f[(2, 2)]);
            let phi = (-f / jm * h).exp();
            let gamma = (1.0 - phi) / f;
            let a = phi - gamma * kv_pi;
            let want = [-(1.0 + a), a + h * gamma * ki_pi];
            let got = [-sub.trace(), sub.determinant()];
            for i in 0..2 {
                assert!((got[i] - want[i]).abs() < 1e-12, "{law:?}: {got:?} vs {want:?}");
            }
        }
    }

    /// With no delay and the paper's gains every law is stable at every configuration.
    #[test]
    fn no_delay_is_stable_at_every_q2() {
        let s = Scenario::default();
        let linear = Linear::of(&s).unwrap();
        let h = s.timing.grid().period_s();
        for law in Law::ALL {
            for i in 0..=72 {
                let q2 = -std::f64::consts::PI + std::f64::consts::TAU * f64::from(i) / 72.0;
                for velocity in [VelocitySource::BackwardDifference, VelocitySource::Exact] {
                    let lp = crate::arm_loop::arm_loop(&linear.at(law, &at_rest(q2)), velocity, h);
                    let r = rho(&lp, 0.0);
                    assert!(r < 1.0, "{law:?} at q2 = {q2}: rho {r}");
                }
            }
        }
    }

    /// A sampled loop that grows at zero delay because of a gain just past the sampling's
    /// limit (the paper's arm, PD+ with Kv = 69: a pole of radius 1.0045, 1.8/s) does not
    /// grow in continuous time at any point where it grows sampled: the frozen test is
    /// conclusive by that, also at the points in motion alone (the point at rest, whose
    /// inertia does not change, left out).
    #[test]
    fn a_sampling_instability_is_not_taken_for_the_frozen_test_s_limit() {
        let mut s = Scenario::default();
        s.controller.law = Law::PdPlus;
        s.controller.kv = Some([69.0, 69.0].into());
        let h = s.timing.grid().period_s();
        let linear = Linear::of(&s).unwrap();
        let points: Vec<Frozen> = frozen_points(&s).into_iter().filter(|p| p.t_s > 0.0).collect();
        let lins: Vec<VelocityLoop> = points.iter().map(|p| linear.at(Law::PdPlus, p)).collect();
        let loops: Vec<Loop> = lins.iter().map(|l| arm_loop(l, s.controller.velocity, h)).collect();
        let growing: Vec<usize> = (0..points.len()).filter(|&i| rho(&loops[i], 0.0) >= 1.0).collect();
        assert!(!growing.is_empty(), "the sampled loop grows at zero delay");
        for &i in &growing {
            let g = lins[i].continuous_growth_per_s();
            assert!(g < 0.0, "t = {}: the continuous loop grows at {g}/s", points[i].t_s);
        }
        assert_eq!(frozen_test_inconclusive(&linear, Law::PdPlus, &lins, &loops, &points), None);
    }

    #[test]
    fn the_paper_scenario_has_whole_tick_margins_and_a_table() {
        let a = analyze(&Scenario::default()).unwrap();
        assert_eq!(a.laws.len(), 3);
        assert!(a.laws.iter().all(|l| l.delay_margin_ticks.is_some() && l.boundary_ms.is_some()));
        let text = a.to_text();
        assert!(text.contains("inverse-dynamics") && text.contains("frozen-time"), "{text}");
    }
}

#[cfg(test)]
mod cost_tests {
    use super::*;
    use crate::cost::{TickDelays, constant_delay_cost, random_delay_cost};
    use crate::linear::Linear;
    use hil_common::scenario::VelocitySource;

    /// A "random" delay that is always one tick is the constant delay of one tick: the
    /// jump-linear cost and the Lyapunov cost agree.
    #[test]
    fn a_certain_delay_costs_what_the_constant_one_does() {
        let s = Scenario::default();
        let h = s.timing.grid().period_s();
        let p = frozen_points(&s)[5];
        let lp = arm_loop(&Linear::of(&s).unwrap().at(Law::PdPlus, &p), VelocitySource::BackwardDifference, h);
        let n = noise(&s);
        let constant = constant_delay_cost(&lp, VelocitySource::BackwardDifference, h, &n).unwrap();
        let jump = random_delay_cost(&lp, VelocitySource::BackwardDifference, &TickDelays { p: vec![0.0, 1.0] }, 4, &n);
        assert!((jump.j.unwrap() - constant).abs() < 1e-4 * constant, "{jump:?} vs {constant}");
        assert_eq!(jump.p_older, 0.0);
        // and three ticks (unstable for PD+) diverge
        let three = random_delay_cost(
            &lp,
            VelocitySource::BackwardDifference,
            &TickDelays { p: vec![0.0, 0.0, 0.0, 1.0] },
            4,
            &n,
        );
        assert_eq!(three.j, None);
    }
}
