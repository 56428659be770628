//! A sweep split across machines: `--shard K/N` runs the K-th of N disjoint parts of the
//! grid, with K and N taken from Slurm's or Kubernetes' environment when not given.
//!
//! The parts: point i of the grid (in the order of `sweep.csv`) belongs to shard i mod N.
//! Every point of one sweep has the same arm, tick and duration, so its expected cost is
//! the same up to its law and to trials that end early; interleaving gives each shard the
//! same number of points of each controller, jitter and loss to within one, and a spread
//! of delays and seeds. The parts depend on the grid alone: the same grid gives the same
//! parts on every machine.
//!
//! A shard's folder is a normal sweep folder that also records which shard it is and of
//! which sweep (`sweep-shard.json`: the sweep's identity, a digest of its base scenario
//! and its points, and the grid itself), so that `hilbench sweep merge` can check that
//! its inputs belong together and are whole.

use super::{Durations, Grid, Point, bad};
use hil_common::scenario::{Law, Scenario};
use serde::{Deserialize, Serialize};
use std::path::Path;

/// The record of a shard in its folder.
pub const SHARD_FILE: &str = "sweep-shard.json";

/// One of N parts of a grid (K counts from 0, as Kubernetes' indexes do).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub struct Shard {
    pub index: u64,
    pub count: u64,
}

impl Shard {
    /// Point `i` of the grid is this shard's.
    pub fn has(&self, i: u64) -> bool {
        i % self.count == self.index
    }

    /// Shard `index` of `count`, or why not (a message to follow the name of its source).
    pub fn new(index: u64, count: u64) -> Result<Shard, String> {
        if count == 0 {
            return Err("the number of shards must be at least 1, got 0".into());
        }
        if index >= count {
            return Err(format!(
                "shard index {index} is out of range for {count} shards (indexes count from 0: 0..={})",
                count - 1
            ));
        }
        Ok(Shard { index, count })
    }
}

impl std::fmt::Display for Shard {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "{}/{}", self.index, self.count)
    }
}

/// `K/N`, K in 0..N.
pub fn parse_shard(s: &str) -> Result<Shard, String> {
    let (k, n) = s.split_once('/').ok_or_else(|| format!("`{s}`: expected K/N, e.g. 0/4 (K counts from 0)"))?;
    let num = |w: &str, what: &str| whole(w).map_err(|e| format!("`{s}`: {what} {e}"));
    Shard::new(num(k, "K")?, num(n, "N")?).map_err(|e| format!("`{s}`: {e}"))
}

/// A whole number of u64, or why not.
fn whole(w: &str) -> Result<u64, String> {
    let t = w.trim();
    match t.parse::<u64>() {
        Ok(x) => Ok(x),
        Err(_) if !t.is_empty() && t.bytes().all(|b| b.is_ascii_digit()) => Err(format!("`{t}` is too large")),
        Err(_) => Err(format!("`{w}` is not a whole number")),
    }
}

/// The shard to run, and where it came from (for the progress line): `--shard` wins;
/// then Kubernetes' `JOB_COMPLETION_INDEX` with `--shards N`; then Slurm's
/// `SLURM_ARRAY_TASK_ID` and `SLURM_ARRAY_TASK_COUNT` (less `SLURM_ARRAY_TASK_MIN`, over
/// `SLURM_ARRAY_TASK_STEP`, so `--array=1-4` or `--array=0-6:2` work too). None: the
/// whole grid.
pub fn shard_from(
    flag: Option<Shard>,
    shards: Option<u64>,
    env: impl Fn(&str) -> Option<String>,
) -> anyhow::Result<Option<(Shard, String)>> {
    if let Some(s) = flag {
        if let Some(n) = shards.filter(|n| *n != s.count) {
            return Err(bad("--shards", format!("{n} disagrees with --shard {s}")));
        }
        return Ok(Some((s, format!("--shard {s}"))));
    }
    let var = |name: &str| -> anyhow::Result<Option<u64>> {
        match env(name) {
            None => Ok(None),
            Some(v) if v.trim().is_empty() => Ok(None),
            Some(v) => whole(&v).map(Some).map_err(|e| bad(name, e)),
        }
    };
    if let Some(i) = var("JOB_COMPLETION_INDEX")? {
        let n = shards.ok_or_else(|| {
            bad(
                "JOB_COMPLETION_INDEX",
                format!("is {i} (a Kubernetes Indexed Job): give --shards N, the Job's completions, or --shard K/N"),
            )
        })?;
        let s = Shard::new(i, n).map_err(|e| bad(&format!("JOB_COMPLETION_INDEX={i} with --shards {n}"), e))?;
        return Ok(Some((s, format!("JOB_COMPLETION_INDEX={i}, --shards {n}"))));
    }
    if let Some(id) = var("SLURM_ARRAY_TASK_ID")? {
        let count = var("SLURM_ARRAY_TASK_COUNT")?
            .ok_or_else(|| bad("SLURM_ARRAY_TASK_ID", format!("is {id} but SLURM_ARRAY_TASK_COUNT is not set")))?;
        if count == 0 {
            return Err(bad("SLURM_ARRAY_TASK_COUNT", "is 0: an array has at least one task"));
        }
        let min = var("SLURM_ARRAY_TASK_MIN")?.unwrap_or(0);
        let step = var("SLURM_ARRAY_TASK_STEP")?.unwrap_or(1);
        if step == 0 {
            return Err(bad("SLURM_ARRAY_TASK_STEP", "is 0"));
        }
        if id < min || (id - min) % step != 0 {
            return Err(bad(
                "SLURM_ARRAY_TASK_ID",
                format!("{id} is not in the array (SLURM_ARRAY_TASK_MIN {min}, SLURM_ARRAY_TASK_STEP {step})"),
            ));
        }
        if let Some(n) = shards.filter(|n| *n != count) {
            return Err(bad("--shards", format!("{n} disagrees with SLURM_ARRAY_TASK_COUNT={count}")));
        }
        let s = Shard::new((id - min) / step, count).map_err(|e| {
            bad(&format!("SLURM_ARRAY_TASK_ID={id} (SLURM_ARRAY_TASK_MIN {min}, SLURM_ARRAY_TASK_STEP {step}, SLURM_ARRAY_TASK_COUNT {count})"), e)
        })?;
        return Ok(Some((s, format!("SLURM_ARRAY_TASK_ID={id}, SLURM_ARRAY_TASK_COUNT={count}"))));
    }
    if var("SLURM_ARRAY_TASK_COUNT")?.is_some() {
        return Err(bad("SLURM_ARRAY_TASK_COUNT", "is set but SLURM_ARRAY_TASK_ID is not (or is empty)"));
    }
    match shards {
        Some(0) => Err(bad("--shards", "must be at least 1, got 0")),
        Some(n) => Err(bad(
            "--shards",
            format!("{n} shards but no index: give --shard K/{n}, or run it where JOB_COMPLETION_INDEX is set"),
        )),
        None => Ok(None),
    }
}

/// A grid as written down, enough to make it again.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct GridSpec {
    pub controllers: Vec<String>,
    pub distribution: String,
    pub delays: Durations,
    pub jitters: Durations,
    pub losses: Vec<f64>,
    pub seeds: u64,
    pub first_seed: u64,
}

impl GridSpec {
    pub fn of(g: &Grid) -> GridSpec {
        GridSpec {
            controllers: g.laws.iter().map(|l| l.name().to_owned()).collect(),
            distribution: g.distribution.to_owned(),
            delays: g.delays.clone(),
            jitters: g.jitters.clone(),
            losses: g.losses.clone(),
            seeds: g.seeds,
            first_seed: g.first_seed,
        }
    }

    /// The grid again, checked as `sweep` checks its flags: durations in order with a step,
    /// at least one seed, at most `max_runs` runs (None: a name this build does not know,
    /// or a grid no sweep makes).
    pub fn grid(&self, max_runs: u64) -> Option<Grid> {
        // as the flags take them: each duration at most a link's longest delay
        let max = hil_common::impair::MAX_DELAY_NS;
        let sound = |d: &Durations| match d {
            Durations::Range { from_ns, to_ns, step_ns } => {
                *step_ns > 0 && from_ns <= to_ns && *to_ns <= max && *step_ns <= max
            }
            Durations::List(v) => !v.is_empty() && v.iter().all(|d| *d <= max),
        };
        if !(sound(&self.delays) && sound(&self.jitters))
            || self.losses.is_empty()
            || self.losses.iter().any(|l| !(0.0..=1.0).contains(l))
            || self.seeds == 0
            || self.controllers.is_empty()
        {
            return None;
        }
        let laws = self
            .controllers
            .iter()
            .map(|c| Law::ALL.into_iter().find(|l| l.name() == c))
            .collect::<Option<Vec<_>>>()?;
        let distribution = super::DISTRIBUTIONS.into_iter().find(|d| *d == self.distribution)?;
        let g = Grid {
            laws,
            distribution,
            delays: self.delays.clone(),
            jitters: self.jitters.clone(),
            losses: self.losses.clone(),
            seeds: self.seeds,
            first_seed: self.first_seed,
        };
        (g.runs() <= u128::from(max_runs) && self.first_seed.checked_add(self.seeds).is_some()).then_some(g)
    }
}

/// A sweep's identity: FNV-1a 64 of its base scenario and of its points in order (a grid
/// spelled otherwise, `0,1ms` or `0ms..1ms:1ms`, is the same sweep).
pub fn sweep_id(base_toml: &str, grid: &Grid) -> String {
    let mut bytes = base_toml.as_bytes().to_vec();
    for p in grid.points() {
        let Point { law, distribution, delay_ns, jitter_ns, loss, seed } = p;
        bytes.extend_from_slice(
            format!("\n{} {distribution} {delay_ns} {jitter_ns} {:016x} {seed}", law.name(), loss.to_bits()).as_bytes(),
        );
    }
    format!("{:016x}", hil_common::digest::fnv1a_64(&bytes))
}

/// What a shard's folder records.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ShardRecord {
    /// The sweep's identity ([`sweep_id`]).
    pub sweep: String,
    pub shard: Shard,
    /// The points of the whole grid, and how many are this shard's.
    pub grid_runs: u64,
    pub shard_runs: u64,
    pub grid: GridSpec,
}

impl ShardRecord {
    pub fn new(base: &Scenario, grid: &Grid, shard: Shard) -> ShardRecord {
        let grid_runs = grid.runs() as u64;
        ShardRecord {
            sweep: sweep_id(&base.to_toml(), grid),
            shard,
            grid_runs,
            shard_runs: shard_runs(grid_runs, shard),
            grid: GridSpec::of(grid),
        }
    }
}

/// The points of a grid of `runs` that are `shard`'s.
pub fn shard_runs(runs: u64, shard: Shard) -> u64 {
    runs / shard.count + u64::from(runs % shard.count > shard.index)
}

/// A shard of N > 1 parts of a grid of fewer runs than N is refused: every shard past the
/// grid's runs would be empty (and a merge would wait for each).
pub fn check_fits(shard: Shard, runs: u128) -> anyhow::Result<()> {
    if u128::from(shard.count) > runs.max(1) {
        return Err(bad(
            "--shard",
            format!("{} shards of a grid of {runs} runs: at most one shard a run", shard.count),
        ));
    }
    Ok(())
}

/// The folder holds this shard's rows, or none yet (then it records the shard); a folder
/// of another shard, another sweep or an unsharded sweep is refused, as is a shard into
/// a folder of an unsharded sweep's rows.
pub fn claim_shard(out: &Path, ours: Option<&ShardRecord>) -> anyhow::Result<()> {
    let file = out.join(SHARD_FILE);
    let theirs = match std::fs::read_to_string(&file) {
        Ok(text) => Some(
            serde_json::from_str::<ShardRecord>(&text)
                .map_err(|e| hil_common::exit::BadInput(format!("{}: not a shard record: {e}", file.display())))?,
        ),
        Err(_) => None,
    };
    let refuse = |what: String| -> anyhow::Result<()> {
        Err(hil_common::exit::BadInput(format!("{}: {what}; run this sweep into another --out", out.display())).into())
    };
    match (theirs, ours) {
        (None, None) => Ok(()),
        (Some(t), None) => refuse(format!(
            "its rows are shard {} of sweep {} (no --shard was given; to resume it, give --shard {})",
            t.shard, t.sweep, t.shard
        )),
        (None, Some(_)) if out.join(super::CSV_FILE).exists() => {
            refuse("it holds the rows of a sweep that is not a shard".into())
        }
        (None, Some(o)) => {
            let json = serde_json::to_string_pretty(o)? + "\n";
            hil_common::run_folder::write_atomic(&file, json.as_bytes()).map_err(Into::into)
        }
        (Some(t), Some(o)) if t == *o => Ok(()),
        (Some(t), Some(o)) => refuse(format!(
            "its rows are shard {} of sweep {}, this is shard {} of sweep {}",
            t.shard, t.sweep, o.shard, o.sweep
        )),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn env(pairs: &[(&str, &str)]) -> impl Fn(&str) -> Option<String> {
        let v: Vec<(String, String)> = pairs.iter().map(|(a, b)| (a.to_string(), b.to_string())).collect();
        move |k| v.iter().find(|(a, _)| a == k).map(|(_, b)| b.clone())
    }

    #[test]
    fn shards_come_from_the_flag_then_kubernetes_then_slurm() {
        let s = |k, n| Shard { index: k, count: n };
        assert_eq!(parse_shard("2/3"), Ok(s(2, 3)));
        for wrong in ["3/3", "1/0", "-1/3", "a/3", "1", "1/3/4", ""] {
            assert!(parse_shard(wrong).is_err(), "{wrong}");
        }
        let none = env(&[]);
        assert_eq!(shard_from(None, None, &none).unwrap(), None);
        let both = env(&[("JOB_COMPLETION_INDEX", "1"), ("SLURM_ARRAY_TASK_ID", "0"), ("SLURM_ARRAY_TASK_COUNT", "3")]);
        // an explicit --shard wins over either
        assert_eq!(shard_from(Some(s(2, 3)), None, &both).unwrap().unwrap().0, s(2, 3));
        // Kubernetes' index needs --shards
        assert_eq!(shard_from(None, Some(3), &both).unwrap().unwrap().0, s(1, 3));
        assert!(shard_from(None, None, &both).is_err());
        let slurm = env(&[("SLURM_ARRAY_TASK_ID", "2"), ("SLURM_ARRAY_TASK_COUNT", "3")]);
        assert_eq!(shard_from(None, None, &slurm).unwrap().unwrap().0, s(2, 3));
        assert!(shard_from(None, Some(4), &slurm).is_err(), "--shards against Slurm's count");
        // --array=1-3 and --array=0-4:2
        let one_based =
            env(&[("SLURM_ARRAY_TASK_ID", "3"), ("SLURM_ARRAY_TASK_COUNT", "3"), ("SLURM_ARRAY_TASK_MIN", "1")]);
        assert_eq!(shard_from(None, None, &one_based).unwrap().unwrap().0, s(2, 3));
        let stepped = env(&[
            ("SLURM_ARRAY_TASK_ID", "4"),
            ("SLURM_ARRAY_TASK_COUNT", "3"),
            ("SLURM_ARRAY_TASK_MIN", "0"),
            ("SLURM_ARRAY_TASK_STEP", "2"),
        ]);
        assert_eq!(shard_from(None, None, &stepped).unwrap().unwrap().0, s(2, 3));
        // out of range, missing or garbled: refused
        for bad in [
            env(&[("SLURM_ARRAY_TASK_ID", "3"), ("SLURM_ARRAY_TASK_COUNT", "3")]),
            env(&[("SLURM_ARRAY_TASK_ID", "0")]),
            env(&[("SLURM_ARRAY_TASK_ID", "x"), ("SLURM_ARRAY_TASK_COUNT", "3")]),
        ] {
            assert!(shard_from(None, None, &bad).is_err());
        }
        assert!(shard_from(None, Some(3), &env(&[("JOB_COMPLETION_INDEX", "3")])).is_err());
        assert!(shard_from(None, Some(3), &none).is_err(), "--shards without an index");
        assert!(shard_from(Some(s(0, 2)), Some(3), &none).is_err());
    }

    #[test]
    fn shards_are_disjoint_and_cover_the_grid() {
        for n in 1..=7u64 {
            let mut owners = vec![0u32; 100];
            for k in 0..n {
                let s = Shard { index: k, count: n };
                for (i, o) in owners.iter_mut().enumerate() {
                    if s.has(i as u64) {
                        *o += 1;
                    }
                }
            }
            assert!(owners.iter().all(|o| *o == 1), "{n} shards");
        }
    }
}
