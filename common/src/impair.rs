//! Link impairment: delay, jitter, loss, duplication and reordering of one link, with
//! netem's words and the same meaning in lockstep and in real time.
//!
//! Every random draw comes from a counter-based generator keyed by (seed, link, tick,
//! stream): any process computes the fate of any message without asking anyone, in
//! any order, and lockstep stays deterministic. Correlated jitter and Gilbert-Elliott
//! loss carry state from one message to the next; [`LinkModel`] advances it in tick
//! order (and replays from the start if asked for an earlier tick).

use crate::time::Nanos;
use serde::{Deserialize, Serialize};

/// Which link a model belongs to (part of the generator's key).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub enum LinkId {
    /// Plant -> controller (samples).
    Sensor = 1,
    /// Controller -> plant (commands).
    Command = 2,
    /// The controller's compute time, drawn like a link's delay.
    Compute = 3,
}

/// Shape of the jitter around the base delay.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Distribution {
    /// delay + jitter * U(-1, 1)
    Uniform,
    /// delay + jitter * N(0, 1)
    Normal,
    /// delay + jitter * P, P a Pareto(alpha = 3) variate shifted and scaled to mean 0, sd 1
    /// (netem's Pareto table uses alpha = 3): a heavy right tail.
    Pareto,
    /// delay + jitter * (N/4 + 3P/4) / sd, the mixture of netem's paretonormal.
    Paretonormal,
    /// A user table: each delay drawn uniformly from these values (ns); delay and jitter unused.
    Table(Vec<Nanos>),
}

/// Loss process of a link.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Loss {
    None,
    /// Each message lost with probability p.
    Bernoulli {
        p: f64,
    },
    /// Gilbert-Elliott: good -> bad with p, bad -> good with r; a message is lost with
    /// probability `loss_bad` in the bad state and `loss_good` in the good one
    /// (netem's `loss gemodel p r 1-h 1-k`).
    GilbertElliott {
        p: f64,
        r: f64,
        loss_bad: f64,
        loss_good: f64,
    },
}

/// One link's impairment, as netem words describe it.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct LinkSpec {
    pub delay_ns: Nanos,
    pub jitter_ns: Nanos,
    /// Correlation of each jitter draw with the previous one, in [0, 1).
    pub correlation: f64,
    pub distribution: Distribution,
    pub loss: Loss,
    /// Probability that a message is sent twice (the copy gets its own delay).
    pub duplicate: f64,
    /// Probability that a message skips the delay and overtakes those before it.
    pub reorder: f64,
}

impl Default for LinkSpec {
    fn default() -> Self {
        LinkSpec {
            delay_ns: 0,
            jitter_ns: 0,
            correlation: 0.0,
            distribution: Distribution::Uniform,
            loss: Loss::None,
            duplicate: 0.0,
            reorder: 0.0,
        }
    }
}

/// A spec that does not parse: the offending word and why.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("link spec: `{word}`: {why}")]
pub struct SpecError {
    pub word: String,
    pub why: String,
}

fn err(word: &str, why: impl Into<String>) -> SpecError {
    SpecError { word: word.into(), why: why.into() }
}

/// The longest delay (or jitter) a link takes: 60 s, 24 000 of the paper's ticks.
pub const MAX_DELAY_NS: Nanos = 60_000_000_000;

/// "2.5ms", "250us", "1s", "800ns" -> ns, at most [`MAX_DELAY_NS`].
pub fn parse_duration_ns(w: &str) -> Result<Nanos, SpecError> {
    // the unit is a suffix, so that numbers in exponent form ("1e3us") parse
    let (num, scale) = [("ms", 1e6), ("us", 1e3), ("ns", 1.0), ("s", 1e9)]
        .into_iter()
        .find_map(|(unit, scale)| w.strip_suffix(unit).map(|n| (n, scale)))
        .ok_or_else(|| {
            if w.ends_with(|c: char| c.is_ascii_alphabetic()) {
                err(w, "unknown unit (s, ms, us, ns)")
            } else {
                err(w, "a duration needs a unit: s, ms, us or ns")
            }
        })?;
    let x: f64 = num.trim().parse().map_err(|_| err(w, "not a number"))?;
    let ns = x * scale;
    if !(ns.is_finite() && (0.0..=MAX_DELAY_NS as f64).contains(&ns)) {
        return Err(err(w, "must be in 0..=60s"));
    }
    Ok(ns.round() as Nanos)
}

/// `distribution NAME [TABLE]`, from the word after `distribution` (at `*i`).
fn parse_distribution(words: &[&str], i: &mut usize, w: &str) -> Result<Distribution, SpecError> {
    let name = *words.get(*i).ok_or_else(|| err(w, "needs a name"))?;
    *i += 1;
    Ok(match name {
        "uniform" => Distribution::Uniform,
        "normal" => Distribution::Normal,
        "pareto" => Distribution::Pareto,
        "paretonormal" => Distribution::Paretonormal,
        "table" => {
            let list = words.get(*i).ok_or_else(|| err(name, "needs comma-separated delays"))?;
            *i += 1;
            let t: Vec<Nanos> = list.split(',').map(parse_duration_ns).collect::<Result<_, _>>()?;
            if t.is_empty() {
                return Err(err(list, "empty table"));
            }
            Distribution::Table(t)
        }
        other => return Err(err(other, "unknown distribution (uniform, normal, pareto, paretonormal, table)")),
    })
}

/// `loss P%` or `loss gemodel P% R% [1-H% [1-K%]]`, from the word after `loss`.
fn parse_loss(words: &[&str], i: &mut usize, w: &str) -> Result<Loss, SpecError> {
    let is_pct = |w: &str| w.ends_with('%') || w.parse::<f64>().is_ok();
    let first = *words.get(*i).ok_or_else(|| err(w, "needs a probability or gemodel"))?;
    *i += 1;
    if first != "gemodel" {
        let p = parse_probability(first)?;
        return Ok(if p == 0.0 { Loss::None } else { Loss::Bernoulli { p } });
    }
    let mut ps = Vec::new();
    while ps.len() < 4 && words.get(*i).is_some_and(|w| is_pct(w)) {
        ps.push(parse_probability(words[*i])?);
        *i += 1;
    }
    if ps.len() < 2 {
        return Err(err(first, "needs at least p and r"));
    }
    if ps[1] == 0.0 {
        return Err(err(words[*i - ps.len() + 1], "r = 0 never leaves the bad state"));
    }
    Ok(Loss::GilbertElliott {
        p: ps[0],
        r: ps[1],
        loss_bad: ps.get(2).copied().unwrap_or(1.0),
        loss_good: ps.get(3).copied().unwrap_or(0.0),
    })
}

/// "1%" -> 0.01; also a bare fraction "0.01".
pub fn parse_probability(w: &str) -> Result<f64, SpecError> {
    let p = match w.strip_suffix('%') {
        Some(n) => n.parse::<f64>().map_err(|_| err(w, "not a percentage"))? / 100.0,
        None => w.parse::<f64>().map_err(|_| err(w, "not a probability (use 1% or 0.01)"))?,
    };
    if !(p.is_finite() && (0.0..=1.0).contains(&p)) {
        return Err(err(w, "must be in 0%..=100%"));
    }
    Ok(p)
}

impl LinkSpec {
    /// Parses netem-like words: `delay D [J [C%]] [distribution NAME [TABLE]]`,
    /// `loss P%`, `loss gemodel P% R% [1-H% [1-K%]]`, `duplicate P%`, `reorder P%`.
    pub fn parse(text: &str) -> Result<LinkSpec, SpecError> {
        let words: Vec<&str> = text.split_whitespace().collect();
        let mut s = LinkSpec::default();
        let mut i = 0;
        let next_is_value = |i: usize, f: &dyn Fn(&str) -> bool| words.get(i).is_some_and(|w| f(w));
        let is_duration = |w: &str| w.starts_with(|c: char| c.is_ascii_digit() || c == '.') && !w.ends_with('%');
        let mut seen: Vec<&str> = Vec::new();
        while i < words.len() {
            let w = words[i];
            i += 1;
            // each keyword once: a second one would silently replace the first
            if matches!(w, "delay" | "distribution" | "loss" | "duplicate" | "reorder") {
                if seen.contains(&w) {
                    return Err(err(
                        w,
                        "given twice (each of delay, distribution, loss, duplicate, reorder at most once)",
                    ));
                }
                seen.push(w);
            }
            match w {
                "delay" => {
                    let d = words.get(i).ok_or_else(|| err(w, "needs a duration"))?;
                    s.delay_ns = parse_duration_ns(d)?;
                    i += 1;
                    if next_is_value(i, &is_duration) {
                        s.jitter_ns = parse_duration_ns(words[i])?;
                        i += 1;
                        if next_is_value(i, &|w: &str| w.ends_with('%')) {
                            s.correlation = parse_probability(words[i])?;
                            if s.correlation >= 1.0 {
                                return Err(err(words[i], "correlation must be below 100%"));
                            }
                            i += 1;
                        }
                    }
                }
                "distribution" => s.distribution = parse_distribution(&words, &mut i, w)?,
                "loss" => s.loss = parse_loss(&words, &mut i, w)?,
                "duplicate" => {
                    s.duplicate = parse_probability(words.get(i).ok_or_else(|| err(w, "needs a probability"))?)?;
                    i += 1;
                }
                "reorder" => {
                    s.reorder = parse_probability(words.get(i).ok_or_else(|| err(w, "needs a probability"))?)?;
                    i += 1;
                }
                other => return Err(err(other, "unknown word (delay, distribution, loss, duplicate, reorder)")),
            }
        }
        Ok(s)
    }

    /// A lower bound of the delay of every message of this link (0 where reordering or
    /// an unbounded distribution allows any delay). Lockstep uses it to hand out samples
    /// early without changing the order the controller sees them in.
    pub fn min_delay_ns(&self) -> Nanos {
        if self.reorder > 0.0 {
            return 0;
        }
        let (d, j) = (self.delay_ns as f64, self.jitter_ns as f64);
        let lower = match &self.distribution {
            _ if self.jitter_ns == 0 && !matches!(self.distribution, Distribution::Table(_)) => d,
            Distribution::Uniform => d - j,
            // the standardized Pareto(1, 3) starts at (1 - 1.5) / sqrt(0.75)
            Distribution::Pareto => d + j * (1.0 - 1.5) / 0.75f64.sqrt(),
            Distribution::Normal | Distribution::Paretonormal => 0.0,
            Distribution::Table(t) => t.iter().copied().min().unwrap_or(0) as f64,
        };
        // correlation averages draws: the same bounds hold; round down to stay a bound
        lower.max(0.0).floor() as Nanos
    }

    pub fn is_ideal(&self) -> bool {
        *self == LinkSpec::default()
    }
}

/// SplitMix64's finalizer: a bijective mix of 64 bits.
pub fn mix(mut z: u64) -> u64 {
    z = (z ^ (z >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
    z ^ (z >> 31)
}

/// Uniform in [0, 1) keyed by (seed, link, tick, stream): the counter-based generator.
pub fn uniform(seed: u64, link: LinkId, tick: u32, stream: u32) -> f64 {
    let key = mix(seed ^ mix((link as u64) << 56 ^ u64::from(stream) << 32 ^ u64::from(tick)));
    (mix(key) >> 11) as f64 * (1.0 / (1u64 << 53) as f64)
}

/// Draw streams of one message.
mod stream {
    pub const LOSS: u32 = 0;
    pub const STATE: u32 = 1;
    pub const JITTER_A: u32 = 2;
    pub const JITTER_B: u32 = 3;
    pub const DUPLICATE: u32 = 4;
    pub const REORDER: u32 = 5;
    pub const COPY_JITTER_A: u32 = 6;
    pub const COPY_JITTER_B: u32 = 7;
    pub const PARETO: u32 = 8;
    pub const COPY_PARETO: u32 = 9;
}

/// Pareto shape of the heavy-tailed distributions (netem's table uses alpha = 3).
const PARETO_ALPHA: f64 = 3.0;

/// A standardized variate (mean 0, sd 1) of the distribution's shape.
fn standard(dist: &Distribution, u1: f64, u2: f64, u3: f64) -> f64 {
    let normal = || (-2.0 * (1.0 - u1).ln()).sqrt() * (std::f64::consts::TAU * u2).cos();
    // Pareto(x_m = 1, alpha): mean alpha/(alpha-1), var alpha/((alpha-1)^2 (alpha-2))
    let pareto = || {
        let x = (1.0 - u3).powf(-1.0 / PARETO_ALPHA);
        let mean = PARETO_ALPHA / (PARETO_ALPHA - 1.0);
        let sd = (PARETO_ALPHA / ((PARETO_ALPHA - 1.0).powi(2) * (PARETO_ALPHA - 2.0))).sqrt();
        (x - mean) / sd
    };
    match dist {
        Distribution::Uniform => 2.0 * u1 - 1.0,
        Distribution::Normal => normal(),
        Distribution::Pareto => pareto(),
        Distribution::Paretonormal => (0.25 * normal() + 0.75 * pareto()) / (0.25f64.powi(2) + 0.75f64.powi(2)).sqrt(),
        Distribution::Table(_) => 0.0,
    }
}

/// What the link does to one message.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Fate {
    /// None: lost.
    pub delay_ns: Option<Nanos>,
    /// A duplicate and its own delay.
    pub copy_delay_ns: Option<Nanos>,
}

/// A link's model with its sequential state (jitter correlation, Gilbert-Elliott).
#[derive(Debug, Clone)]
pub struct LinkModel {
    spec: LinkSpec,
    seed: u64,
    link: LinkId,
    /// State after the last tick computed: (tick, previous jitter, in bad state).
    cursor: Option<(u32, f64, bool)>,
}

impl LinkModel {
    pub fn new(spec: LinkSpec, seed: u64, link: LinkId) -> Self {
        LinkModel { spec, seed, link, cursor: None }
    }

    pub fn spec(&self) -> &LinkSpec {
        &self.spec
    }

    fn u(&self, tick: u32, stream: u32) -> f64 {
        uniform(self.seed, self.link, tick, stream)
    }

    fn jitter_draw(&self, tick: u32, a: u32, b: u32, c: u32) -> f64 {
        standard(&self.spec.distribution, self.u(tick, a), self.u(tick, b), self.u(tick, c))
    }

    fn delay_from(&self, tick: u32, z: f64, copy: bool) -> Nanos {
        if let Distribution::Table(t) = &self.spec.distribution {
            let stream = if copy { stream::COPY_JITTER_A } else { stream::JITTER_A };
            let i = ((self.u(tick, stream) * t.len() as f64) as usize).min(t.len() - 1);
            return t[i];
        }
        let d = self.spec.delay_ns as f64 + self.spec.jitter_ns as f64 * z;
        d.max(0.0).round() as Nanos
    }

    /// Advances the state to `tick`, returning (correlated jitter, in bad state).
    fn state_at(&mut self, tick: u32) -> (f64, bool) {
        let start = match self.cursor {
            Some((t, _, _)) if t < tick => t + 1,
            Some((t, j, b)) if t == tick => return (j, b),
            _ => {
                self.cursor = None;
                0
            }
        };
        let (mut prev_j, mut bad) = self.cursor.map(|(_, j, b)| (j, b)).unwrap_or((0.0, false));
        for k in start..=tick {
            let fresh = self.jitter_draw(k, stream::JITTER_A, stream::JITTER_B, stream::PARETO);
            let c = self.spec.correlation;
            // netem's correlation: a weighted mean of the fresh draw and the previous one
            prev_j = if self.cursor.is_none() && k == 0 { fresh } else { c * prev_j + (1.0 - c) * fresh };
            if let Loss::GilbertElliott { p, r, .. } = self.spec.loss {
                let u = self.u(k, stream::STATE);
                bad = if bad { u >= r } else { u < p };
            }
            self.cursor = Some((k, prev_j, bad));
        }
        (prev_j, bad)
    }

    /// The fate of the message of tick `tick`.
    pub fn fate(&mut self, tick: u32) -> Fate {
        if self.spec.is_ideal() {
            return Fate { delay_ns: Some(0), copy_delay_ns: None };
        }
        let (z, bad) = self.state_at(tick);
        let lost = match self.spec.loss {
            Loss::None => false,
            Loss::Bernoulli { p } => self.u(tick, stream::LOSS) < p,
            Loss::GilbertElliott { loss_bad, loss_good, .. } => {
                self.u(tick, stream::LOSS) < if bad { loss_bad } else { loss_good }
            }
        };
        let reordered = self.spec.reorder > 0.0 && self.u(tick, stream::REORDER) < self.spec.reorder;
        let delay = if reordered { 0 } else { self.delay_from(tick, z, false) };
        let copy = (self.spec.duplicate > 0.0 && self.u(tick, stream::DUPLICATE) < self.spec.duplicate).then(|| {
            let zc = self.jitter_draw(tick, stream::COPY_JITTER_A, stream::COPY_JITTER_B, stream::COPY_PARETO);
            self.delay_from(tick, zc, true)
        });
        Fate { delay_ns: (!lost).then_some(delay), copy_delay_ns: if lost { None } else { copy } }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const N: u32 = 100_000;

    fn delays(spec: &str) -> Vec<f64> {
        let mut m = LinkModel::new(LinkSpec::parse(spec).unwrap(), 42, LinkId::Sensor);
        (0..N).filter_map(|k| m.fate(k).delay_ns).map(|d| d as f64).collect()
    }

    fn mean_sd(x: &[f64]) -> (f64, f64) {
        let n = x.len() as f64;
        let m = x.iter().sum::<f64>() / n;
        (m, (x.iter().map(|v| (v - m).powi(2)).sum::<f64>() / (n - 1.0)).sqrt())
    }

    fn quantile(x: &[f64], q: f64) -> f64 {
        let mut v = x.to_vec();
        v.sort_by(f64::total_cmp);
        v[((v.len() - 1) as f64 * q) as usize]
    }

    #[test]
    fn a_repeated_word_is_refused() {
        for spec in ["delay 1ms delay 2ms", "loss 1% loss 2%", "delay 1ms reorder 5% reorder 1%"] {
            let e = LinkSpec::parse(spec).unwrap_err();
            assert!(e.why.contains("given twice"), "{spec}: {e}");
        }
        assert!(LinkSpec::parse("delay 1ms 1ms distribution uniform loss 2%").is_ok());
    }

    #[test]
    fn parses_netem_words() {
        let s =
            LinkSpec::parse("delay 1ms 0.2ms 25% distribution pareto loss gemodel 1% 10% duplicate 0.1% reorder 1%")
                .unwrap();
        assert_eq!((s.delay_ns, s.jitter_ns, s.correlation), (1_000_000, 200_000, 0.25));
        assert_eq!(s.distribution, Distribution::Pareto);
        assert_eq!(s.loss, Loss::GilbertElliott { p: 0.01, r: 0.1, loss_bad: 1.0, loss_good: 0.0 });
        assert_eq!((s.duplicate, s.reorder), (0.001, 0.01));
        assert_eq!(LinkSpec::parse("delay 2500us").unwrap().delay_ns, 2_500_000);
        let t = LinkSpec::parse("distribution table 1ms,3ms").unwrap();
        assert_eq!(t.distribution, Distribution::Table(vec![1_000_000, 3_000_000]));
    }

    #[test]
    fn bad_words_are_named() {
        for (spec, word) in [
            ("delay 1xs", "1xs"),
            ("dealy 1ms", "dealy"),
            ("loss 120%", "120%"),
            ("delay 1ms distribution cauchy", "cauchy"),
            ("loss gemodel 1%", "gemodel"),
        ] {
            let e = LinkSpec::parse(spec).unwrap_err();
            assert_eq!(e.word, word, "{spec}: {e}");
        }
    }

    /// Mean within 4 standard errors, sd within 2 %, over 10^5 draws.
    fn check_moments(spec: &str, mean: f64, sd: f64) -> Vec<f64> {
        let x = delays(spec);
        let (m, s) = mean_sd(&x);
        let se = sd / (x.len() as f64).sqrt();
        assert!((m - mean).abs() < 4.0 * se, "{spec}: mean {m} vs {mean}");
        assert!((s - sd).abs() < 0.02 * sd, "{spec}: sd {s} vs {sd}");
        x
    }

    #[test]
    fn uniform_matches_its_distribution() {
        // U(mu - j, mu + j): sd = j / sqrt(3), quantiles linear
        let x = check_moments("delay 1ms 0.5ms distribution uniform", 1e6, 0.5e6 / 3f64.sqrt());
        assert!((quantile(&x, 0.1) - 0.6e6).abs() < 0.01e6 && (quantile(&x, 0.9) - 1.4e6).abs() < 0.01e6);
    }

    #[test]
    fn normal_matches_its_distribution() {
        let x = check_moments("delay 5ms 1ms distribution normal", 5e6, 1e6);
        // the 97.5 % quantile of N(mu, sd) is mu + 1.96 sd
        assert!((quantile(&x, 0.975) - 6.96e6).abs() < 0.03e6);
    }

    #[test]
    fn pareto_matches_its_distribution() {
        let x = delays("delay 10ms 1ms distribution pareto");
        let (m, s) = mean_sd(&x);
        // alpha = 3 has an infinite fourth moment: the sample sd converges slowly
        assert!((m - 10e6).abs() < 0.02e6, "{m}");
        assert!((s - 1e6).abs() < 0.1e6, "{s}");
        // the median of Pareto(1, 3) is 2^(1/3); standardized: (2^(1/3) - 1.5) / 0.866
        let med = 10e6 + 1e6 * (2f64.powf(1.0 / 3.0) - 1.5) / 0.75f64.sqrt();
        assert!((quantile(&x, 0.5) - med).abs() < 0.02e6, "median {} vs {med}", quantile(&x, 0.5));
        assert!(quantile(&x, 0.999) - 10e6 > 3.0 * (10e6 - quantile(&x, 0.001)), "not right-skewed");
    }

    #[test]
    fn paretonormal_has_the_configured_mean_and_spread() {
        let x = delays("delay 10ms 1ms distribution paretonormal");
        let (m, s) = mean_sd(&x);
        assert!((m - 10e6).abs() < 0.02e6 && (s - 1e6).abs() < 0.1e6, "{m} {s}");
    }

    #[test]
    fn table_draws_only_its_values_evenly() {
        let x = delays("distribution table 1ms,2ms,4ms");
        for v in [1e6, 2e6, 4e6] {
            let share = x.iter().filter(|d| **d == v).count() as f64 / x.len() as f64;
            assert!((share - 1.0 / 3.0).abs() < 0.01, "{v}: {share}");
        }
    }

    #[test]
    fn correlation_keeps_the_mean_and_correlates_neighbours() {
        let x = delays("delay 5ms 1ms 50% distribution normal");
        let (m, _) = mean_sd(&x);
        assert!((m - 5e6).abs() < 0.02e6);
        let c: f64 = x.windows(2).map(|w| (w[0] - 5e6) * (w[1] - 5e6)).sum::<f64>()
            / x.iter().map(|v| (v - 5e6).powi(2)).sum::<f64>();
        assert!(c > 0.4, "lag-1 correlation {c}");
    }

    fn losses(spec: &str) -> Vec<bool> {
        let mut m = LinkModel::new(LinkSpec::parse(spec).unwrap(), 7, LinkId::Command);
        (0..N).map(|k| m.fate(k).delay_ns.is_none()).collect()
    }

    fn bursts(l: &[bool]) -> f64 {
        let (mut n, mut total, mut run) = (0, 0, 0);
        for &x in l {
            if x {
                run += 1;
            } else if run > 0 {
                n += 1;
                total += run;
                run = 0;
            }
        }
        total as f64 / n as f64
    }

    #[test]
    fn bernoulli_loss_rate_and_bursts_match_theory() {
        let l = losses("loss 5%");
        let rate = l.iter().filter(|x| **x).count() as f64 / N as f64;
        // binomial standard error sqrt(p(1-p)/N) = 0.00069
        assert!((rate - 0.05).abs() < 0.003, "{rate}");
        // geometric bursts: mean 1 / (1 - p)
        assert!((bursts(&l) - 1.0 / 0.95).abs() < 0.02);
    }

    #[test]
    fn gilbert_elliott_loss_rate_and_bursts_match_theory() {
        let l = losses("loss gemodel 1% 10%");
        let rate = l.iter().filter(|x| **x).count() as f64 / N as f64;
        // stationary bad-state share p / (p + r) = 1/11; bursts are bad-state stays: 1/r
        assert!((rate - 1.0 / 11.0).abs() < 0.01, "{rate}");
        assert!((bursts(&l) - 10.0).abs() < 1.0, "{}", bursts(&l));
    }

    #[test]
    fn fates_do_not_depend_on_the_order_of_asking() {
        let spec = LinkSpec::parse("delay 1ms 0.5ms 30% distribution normal loss gemodel 5% 20% duplicate 5%").unwrap();
        let mut a = LinkModel::new(spec.clone(), 3, LinkId::Sensor);
        let forward: Vec<Fate> = (0..500).map(|k| a.fate(k)).collect();
        let mut b = LinkModel::new(spec, 3, LinkId::Sensor);
        for k in (0..500).rev() {
            assert_eq!(b.fate(k), forward[k as usize], "tick {k}");
        }
    }

    #[test]
    fn min_delay_bounds_every_draw() {
        for spec in [
            "delay 2ms",
            "delay 2ms 0.5ms",
            "delay 2ms 0.5ms 50% distribution pareto",
            "distribution table 1ms,3ms",
            "delay 1ms 0.2ms distribution normal",
        ] {
            let sp = LinkSpec::parse(spec).unwrap();
            let lo = sp.min_delay_ns();
            let mut m = LinkModel::new(sp, 5, LinkId::Sensor);
            for k in 0..20_000 {
                if let Some(d) = m.fate(k).delay_ns {
                    assert!(d >= lo, "{spec}: {d} < {lo}");
                }
            }
        }
        assert_eq!(LinkSpec::parse("delay 2ms 0.5ms").unwrap().min_delay_ns(), 1_500_000);
        assert_eq!(LinkSpec::parse("delay 2ms reorder 1%").unwrap().min_delay_ns(), 0);
    }

    #[test]
    fn seeds_and_links_draw_differently() {
        assert_ne!(uniform(1, LinkId::Sensor, 5, 0), uniform(2, LinkId::Sensor, 5, 0));
        assert_ne!(uniform(1, LinkId::Sensor, 5, 0), uniform(1, LinkId::Command, 5, 0));
        assert_ne!(uniform(1, LinkId::Sensor, 5, 0), uniform(1, LinkId::Sensor, 6, 0));
    }
}
