//! `hilbench sweep merge DIR... --out DIR`: the shards of one sweep made one sweep folder
//! again, with the rows the unsharded sweep writes (the same rows in the same order), its
//! figure and its printed onsets.

use super::shard::{SHARD_FILE, Shard, ShardRecord, shard_runs, sweep_id};
use super::{BASE_FILE, CSV_FILE, Grid, Row, write_rows};
use hil_common::exit::BadInput;
use serde::Serialize;
use std::collections::HashMap;
use std::path::{Path, PathBuf};

/// The record of a merge in its folder.
pub const MERGE_FILE: &str = "sweep-merge.json";

/// The largest grid a merge rebuilds (a sweep's own `--max-runs` may be raised to it).
pub const MAX_MERGED_RUNS: u64 = 10_000_000;

/// Missing shards named in a message before the rest are counted.
const NAMED_AT_MOST: usize = 10;

#[derive(Debug, clap::Args)]
pub struct MergeArgs {
    /// The shards' folders (each written by `hilbench sweep --shard K/N`).
    #[arg(required = true, value_name = "DIR")]
    pub dirs: Vec<PathBuf>,
    /// The merged sweep's folder: sweep.csv, sweep-scenario.toml, sweep.png, sweep.svg.
    #[arg(long, value_name = "DIR")]
    pub out: PathBuf,
    /// Merge the shards and rows that are there when some are missing (said on stderr and
    /// in sweep-merge.json), instead of refusing.
    #[arg(long)]
    pub partial: bool,
}

/// What a merged folder records.
#[derive(Debug, Clone, Serialize)]
pub struct MergeRecord {
    pub sweep: String,
    pub shards: u64,
    /// The shards merged, and their folders as given.
    pub merged: Vec<u64>,
    pub sources: Vec<PathBuf>,
    /// Shards not given, and rows missing from the ones given (`--partial`).
    pub missing_shards: Vec<u64>,
    pub missing_rows: u64,
    pub partial: bool,
    pub rows: u64,
    pub grid_runs: u64,
}

fn bad(e: String) -> anyhow::Error {
    BadInput(e).into()
}

struct Input {
    dir: PathBuf,
    record: ShardRecord,
    base_toml: String,
    /// The grid its record gives, checked against the record's counts and identity.
    grid: Grid,
}

/// A shard's record or base scenario: a regular file of at most 1 MiB (a FIFO would be
/// waited on, `/dev/zero` read without end).
fn read_small(path: &Path) -> std::io::Result<String> {
    if !std::fs::metadata(path)?.is_file() {
        return Err(std::io::Error::other("not a regular file"));
    }
    hil_common::run_folder::read_at_most(path, hil_common::scenario::MAX_SCENARIO_BYTES)
}

fn read_input(dir: &Path) -> anyhow::Result<Input> {
    let d = dir.display();
    if !dir.is_dir() {
        return Err(bad(format!(
            "{d}: no such folder (a shard's folder, from `hilbench sweep --shard K/N --out DIR`)"
        )));
    }
    let file = dir.join(SHARD_FILE);
    let text = read_small(&file).map_err(|e| {
        bad(if e.kind() == std::io::ErrorKind::NotFound {
            format!("{d}: not a shard of a sweep (no {SHARD_FILE}; made by `hilbench sweep --shard K/N`)")
        } else {
            format!("{}: {e}", file.display())
        })
    })?;
    let record: ShardRecord =
        serde_json::from_str(&text).map_err(|e| bad(format!("{}: not a shard record: {e}", file.display())))?;
    let base_toml =
        read_small(&dir.join(BASE_FILE)).map_err(|e| bad(format!("{d}: its base scenario {BASE_FILE}: {e}")))?;
    let edited = |what: &str| bad(format!("{}: {what} (edited?)", file.display()));
    Shard::new(record.shard.index, record.shard.count).map_err(|e| edited(&e))?;
    let grid = record.grid.grid(MAX_MERGED_RUNS).ok_or_else(|| {
        edited(&format!("a grid no sweep makes (a range without a step, no seeds, a loss outside [0, 1], a name this build does not know, or more than {MAX_MERGED_RUNS} runs)"))
    })?;
    let runs = grid.runs() as u64;
    if record.grid_runs != runs || record.shard_runs != shard_runs(runs, record.shard) {
        return Err(edited(&format!(
            "it says the grid has {} runs and shard {} {} of them; the grid has {runs}, shard {} {} of them",
            record.grid_runs,
            record.shard,
            record.shard_runs,
            record.shard,
            shard_runs(runs, record.shard)
        )));
    }
    if record.shard.count > runs.max(1) {
        return Err(edited(&format!("{} shards of a grid of {runs} runs", record.shard.count)));
    }
    if sweep_id(&base_toml, &grid) != record.sweep {
        return Err(bad(format!(
            "{d}: its {BASE_FILE} and grid are not those of sweep {} its {SHARD_FILE} names (edited?)",
            record.sweep
        )));
    }
    Ok(Input { dir: dir.to_owned(), record, base_toml, grid })
}

/// The inputs are shards of one sweep, split into one N, each index and folder once: by
/// their index.
fn one_sweep(inputs: &[Input]) -> anyhow::Result<HashMap<u64, &Input>> {
    let first = &inputs[0];
    let n = first.record.shard.count;
    let mut by_index: HashMap<u64, &Input> = HashMap::new();
    let mut seen: HashMap<PathBuf, &Path> = HashMap::new();
    for i in inputs {
        if i.record.sweep == first.record.sweep && i.record.shard.count != n {
            return Err(bad(format!(
                "{} is shard {} and {} shard {} of sweep {}: the sweep split into {} and into {n} shards",
                i.dir.display(),
                i.record.shard,
                first.dir.display(),
                first.record.shard,
                first.record.sweep,
                i.record.shard.count
            )));
        }
        if i.record.sweep != first.record.sweep {
            return Err(bad(format!(
                "{} is shard {} of sweep {}, {} shard {} of sweep {}: shards of different sweeps",
                i.dir.display(),
                i.record.shard,
                i.record.sweep,
                first.dir.display(),
                first.record.shard,
                first.record.sweep
            )));
        }
        let canonical = i.dir.canonicalize().unwrap_or_else(|_| i.dir.clone());
        if let Some(before) = seen.insert(canonical, &i.dir) {
            return Err(bad(format!("{} given twice ({} and {})", i.dir.display(), before.display(), i.dir.display())));
        }
        if let Some(before) = by_index.insert(i.record.shard.index, i) {
            return Err(bad(format!(
                "shard {} given twice: {} and {}",
                i.record.shard,
                before.dir.display(),
                i.dir.display()
            )));
        }
    }
    Ok(by_index)
}

/// Shards `missing` of `n` for a message: the first [`NAMED_AT_MOST`], then a count.
fn shard_names(missing: &[u64], n: u64) -> String {
    let mut names: Vec<String> = missing.iter().take(NAMED_AT_MOST).map(|k| format!("{k}/{n}")).collect();
    if missing.len() > NAMED_AT_MOST {
        names.push(format!("and {} more", missing.len() - NAMED_AT_MOST));
    }
    names.join(", ")
}

/// A shard's rows put in their grid slots (a row of another grid skipped; one of a
/// point not the shard's, or a second different row of a point, refused): how many it
/// filled.
fn place_rows(
    input: &Input,
    index: &HashMap<super::RowKey, usize>,
    slots: &mut [Option<Row>],
    partial: bool,
) -> anyhow::Result<u64> {
    let shard = input.record.shard;
    let mut have = 0u64;
    for row in shard_rows(&input.dir.join(CSV_FILE), partial)? {
        // rows of another grid run into the same folder are not this sweep's
        let Some(&i) = index.get(&row.key()) else { continue };
        if !shard.has(i as u64) {
            return Err(bad(format!(
                "{}: a row of point {i} ({} at {} us), which is not shard {shard}'s (edited?)",
                input.dir.display(),
                row.controller,
                row.delay_us
            )));
        }
        let slot = &mut slots[i];
        match slot {
            None => {
                *slot = Some(row);
                have += 1;
            }
            // the same row twice is one row; two different rows of one point are not
            Some(before) if before.to_csv() == row.to_csv() => {}
            Some(_) => {
                return Err(bad(format!(
                    "{}: two different rows of point {i} ({} at {} us, seed {}) (edited?)",
                    input.dir.display(),
                    row.controller,
                    row.delay_us,
                    row.seed
                )));
            }
        }
    }
    Ok(have)
}

/// Checks that the inputs are the shards of one sweep, each once, and merges their rows
/// in the grid's order.
pub fn merge(args: &MergeArgs) -> anyhow::Result<Vec<Row>> {
    let inputs = {
        // the reads poll no flag: a signal ends the merge there (not in its writes, which
        // must leave sweep.csv and its record together)
        let _stoppable = hil_common::lifecycle::exit_on_stop_while();
        args.dirs.iter().map(|d| read_input(d)).collect::<anyhow::Result<Vec<_>>>()?
    };
    let first = &inputs[0];
    let n = first.record.shard.count;
    let by_index = one_sweep(&inputs)?;
    let missing_shards: Vec<u64> = (0..n).filter(|k| !by_index.contains_key(k)).collect();
    if !missing_shards.is_empty() && !args.partial {
        let plural = missing_shards.len() > 1;
        return Err(bad(format!(
            "missing shard{} {} of sweep {}: give {} folder{}, or --partial to merge what is there",
            if plural { "s" } else { "" },
            shard_names(&missing_shards, n),
            first.record.sweep,
            if plural { "their" } else { "its" },
            if plural { "s" } else { "" }
        )));
    }
    let out_canonical = args.out.canonicalize().ok();
    if let Some(i) = inputs.iter().find(|i| i.dir.canonicalize().ok() == out_canonical && out_canonical.is_some()) {
        return Err(bad(format!("--out {}: that is the folder of shard {}", args.out.display(), i.record.shard)));
    }
    let index = first.grid.index();
    let mut slots: Vec<Option<Row>> = vec![None; index.len()];
    let mut missing_rows = 0u64;
    let mut keys: Vec<u64> = by_index.keys().copied().collect();
    keys.sort_unstable();
    for k in &keys {
        let input = by_index[k];
        let shard = input.record.shard;
        let have = place_rows(input, &index, &mut slots, args.partial)?;
        let lacking = input.record.shard_runs.saturating_sub(have);
        if lacking > 0 && !args.partial {
            return Err(bad(format!(
                "shard {shard} ({}) lacks {lacking} of its {} rows: run it again to resume it, or --partial",
                input.dir.display(),
                input.record.shard_runs
            )));
        }
        missing_rows += lacking;
    }
    let filled = slots.iter().filter(|s| s.is_some()).count() as u64;
    if !args.partial && filled != first.record.grid_runs {
        return Err(bad(format!("the shards hold {filled} of the grid's {} rows", first.record.grid_runs)));
    }
    let rows: Vec<Row> = slots.into_iter().flatten().collect();
    write_merged(args, first, &keys, &missing_shards, missing_rows, &rows, n)?;
    if args.partial && (!missing_shards.is_empty() || missing_rows > 0) {
        hil_common::report!(
            "hilbench sweep merge: PARTIAL: {} of {} rows (shards missing: {}; rows missing from the shards given: {missing_rows})",
            rows.len(),
            first.record.grid_runs,
            if missing_shards.is_empty() { "none".to_owned() } else { shard_names(&missing_shards, n) }
        );
    } else {
        hil_common::report!(
            "hilbench sweep merge: {} shards of sweep {}, {} rows, the whole grid",
            keys.len(),
            first.record.sweep,
            rows.len()
        );
    }
    Ok(rows)
}

fn write_merged(
    args: &MergeArgs,
    first: &Input,
    merged: &[u64],
    missing_shards: &[u64],
    missing_rows: u64,
    rows: &[Row],
    n: u64,
) -> anyhow::Result<()> {
    let out = &args.out;
    let _folder = hil_common::run_folder::RunFolder::lock(out)?;
    if out.join(SHARD_FILE).exists() {
        return Err(bad(format!(
            "--out {}: it is a shard's folder ({SHARD_FILE}); merge into another folder",
            out.display()
        )));
    }
    if out.join(CSV_FILE).exists() && !out.join(MERGE_FILE).exists() {
        return Err(bad(format!(
            "--out {}: it holds a sweep's rows that no merge wrote; merge into another folder",
            out.display()
        )));
    }
    hil_common::run_folder::write_atomic(&out.join(BASE_FILE), first.base_toml.as_bytes())?;
    write_rows(&out.join(CSV_FILE), rows)?;
    let record = MergeRecord {
        sweep: first.record.sweep.clone(),
        shards: n,
        merged: merged.to_vec(),
        sources: args.dirs.clone(),
        missing_shards: missing_shards.to_vec(),
        missing_rows,
        partial: !missing_shards.is_empty() || missing_rows > 0,
        rows: rows.len() as u64,
        grid_runs: first.record.grid_runs,
    };
    hil_common::run_folder::write_atomic(
        &out.join(MERGE_FILE),
        (serde_json::to_string_pretty(&record)? + "\n").as_bytes(),
    )?;
    super::figure::sweep_figure(rows, &out.join("sweep.png"), &out.join("sweep.svg"))?;
    Ok(())
}

/// Why `row` cannot be one a sweep wrote (None: it can be): a norm below zero, a
/// complete trial's L2 not finite, a point off the axes a sweep takes.
fn impossible(row: &Row) -> Option<String> {
    let norms = [
        ("l2_true_rad_s", row.l2_true_rad_s),
        ("l2_measured_rad_s", row.l2_measured_rad_s),
        ("max_error_pct_1", row.max_error_pct_1),
        ("max_error_pct_2", row.max_error_pct_2),
        ("max_error_pct_worst", row.max_error_pct_worst),
    ];
    if let Some((name, x)) = norms.iter().find(|(_, x)| *x < 0.0) {
        return Some(format!("{name} {x} is below zero"));
    }
    if row.outcome.is_complete()
        && let Some((name, x)) = norms[..2].iter().find(|(_, x)| !x.is_finite())
    {
        return Some(format!("{name} {x} of a complete trial"));
    }
    let max_us = hil_common::impair::MAX_DELAY_NS as f64 / 1e3;
    if let Some((name, x)) = [("delay_us", row.delay_us), ("jitter_us", row.jitter_us)]
        .into_iter()
        .find(|(_, x)| !(0.0..=max_us).contains(x))
    {
        return Some(format!("{name} {x} is outside 0..={max_us}"));
    }
    (!(0.0..=1.0).contains(&row.loss)).then(|| format!("loss {} is not a probability", row.loss))
}

/// A shard's rows, strictly: the header must be sweep.csv's and every line a row (a
/// torn last line, from a killed shard, only with `partial`: the shard is short anyway).
fn shard_rows(path: &Path, partial: bool) -> anyhow::Result<Vec<Row>> {
    match std::fs::metadata(path) {
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => return Ok(Vec::new()),
        // a FIFO (or a device) would be read until someone writes to it, if ever
        Ok(m) if !m.is_file() => return Err(bad(format!("{}: not a regular file", path.display()))),
        _ => {}
    }
    let text = std::fs::read(path).map_err(|e| bad(format!("{}: {e}", path.display())))?;
    if text.is_empty() {
        return Ok(Vec::new());
    }
    let torn = !text.ends_with(b"\n");
    let mut r = csv::ReaderBuilder::new().has_headers(true).from_reader(&text[..]);
    let header = r.headers().map_err(|e| bad(format!("{}: {e}", path.display())))?.clone();
    let records: Vec<_> = r.records().collect();
    let last = records.len();
    let mut rows = Vec::with_capacity(last);
    for (k, rec) in records.into_iter().enumerate() {
        let row = rec.ok().and_then(|rec| rec.deserialize::<Row>(Some(&header)).ok());
        match row {
            Some(row) => {
                if let Some(why) = impossible(&row) {
                    let line = k + 2;
                    return Err(bad(format!(
                        "{}: line {line}: {why}: not a row a sweep writes (edited?)",
                        path.display()
                    )));
                }
                rows.push(row)
            }
            None if torn && partial && k + 1 == last => {}
            None => {
                return Err(bad(format!(
                    "{}: line {} is not a row of a sweep (edited or cut?)",
                    path.display(),
                    k + 2
                )));
            }
        }
    }
    // the columns in sweep.csv's order, named as it names them (a swapped pair of names
    // would swap the figures)
    if rows.first().is_some_and(|r| !header.iter().eq(r.header().iter().map(String::as_str))) {
        return Err(bad(format!("{}: its header is not sweep.csv's (edited?)", path.display())));
    }
    Ok(rows)
}
