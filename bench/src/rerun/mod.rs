//! `hilbench rerun`: a recorded run again, in one process and in lockstep, under the
//! timing its recording holds (docs/rerun.md).
//!
//! Inputs: a recording's scenario, its plant statuses, controller traces and the plant
//! board's inputs ([`BoardInput`]: for every command received, the board tick at which
//! it was taken and the instants its copies arrived; the safe states the plant forced).
//! State: a board and a controller of the scenario. Outputs: the rerun's statuses,
//! traces and summary, and where they first differ from the recording's.
//!
//! The board is a function of the scenario and its inputs, and the bench's controllers
//! are functions of the samples they answered (in tick order, each newer than the
//! last): so the rerun latches each sample from its own board, has the controller
//! answer the samples the run's controller answered, and gives each answer the recorded
//! arrival of the command it stands for. Unchanged, that reproduces the run bit for bit;
//! with another law (or gains, or model error) it is what that law would have done
//! under the run's timing.

use anyhow::Context;
use hil_common::exit::BadInput;
use hil_common::joints::Joints;
use hil_common::metrics::{Outcome, RunClock, Summary};
use hil_common::scenario::{Law, Scenario};
use hil_common::wire::{BoardInput, ControllerTrace, EndReason, PlantCounters, PlantStatus, RunEvent};
use hil_controller::AnyController;
use hil_monitor::collector::{Collector, Record};
use hil_plant::engine::{Clock, Tick};
use hil_plant::{Board, BoardConfig};
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

pub mod command;
pub mod timing;

/// A run as its recording holds it.
#[derive(Debug, Clone)]
pub struct Recorded {
    pub path: PathBuf,
    pub scenario: Scenario,
    /// By tick: the first copy of each.
    pub statuses: BTreeMap<u32, PlantStatus>,
    pub traces: BTreeMap<u32, ControllerTrace>,
    /// In the order the board took them (by `n`), whole from 0.
    pub inputs: Vec<BoardInput>,
    /// The plant's end event: its reason and counters.
    pub end: Option<(EndReason, PlantCounters)>,
    /// The outcome the monitor decided (a vanished plant), if it did.
    pub outcome: Option<Outcome>,
    /// The last tick whose status the recorded inputs determine.
    pub horizon: u32,
    /// Why the horizon is not the run's end, when it is not (a prefix is rerun).
    pub partial: Option<String>,
    /// The run's controller when it was not the bench's (its summary's
    /// `controller_command`).
    pub controller_command: Option<String>,
}

fn bad(path: &Path, why: impl std::fmt::Display) -> anyhow::Error {
    BadInput(format!("{}: {why}", path.display())).into()
}

impl Recorded {
    /// Reads a run folder (or its run.mcap) and checks that its timing is whole, or
    /// finds the prefix of the run it determines.
    pub fn read(dir: &Path) -> anyhow::Result<Recorded> {
        let path = if dir.is_dir() { dir.join(hil_monitor::recording::MCAP_FILE) } else { dir.to_owned() };
        // a folder or file that cannot be read is not "no recording": say why (the
        // reader refuses what is no regular file, unopened: a FIFO would wait for a writer)
        match std::fs::metadata(&path) {
            Err(e) if e.kind() == std::io::ErrorKind::NotFound => {
                return Err(bad(dir, "no recording here (a run folder holds run.mcap)"));
            }
            Err(e) => return Err(bad(&path, format!("cannot read it: {e}"))),
            Ok(_) => {}
        }
        let r = hil_monitor::recording::read(&path)?;
        let mut statuses = BTreeMap::new();
        let mut traces = BTreeMap::new();
        let mut by_n: BTreeMap<u32, BoardInput> = BTreeMap::new();
        let mut end = None;
        for (_, record) in &r.records {
            match record {
                Record::Status(st) => {
                    statuses.entry(st.tick).or_insert(*st);
                }
                Record::Trace(tr) => {
                    traces.entry(tr.tick).or_insert(*tr);
                }
                Record::Input(i) => {
                    by_n.entry(i.n()).or_insert(*i);
                }
                // as the monitor takes them (the rules of EndReason::possible_end, replaces)
                Record::Event(RunEvent::Done { reason, counters, last_tick, .. }) => {
                    if reason.possible_end(*last_tick, r.scenario.ticks())
                        && end.is_none_or(|(taken, _)| reason.replaces(taken))
                    {
                        end = Some((*reason, *counters));
                    }
                }
                _ => {}
            }
        }
        if by_n.is_empty() {
            let why = if statuses.is_empty() {
                "the recording holds no tick of a trial (the plant never started)".to_owned()
            } else {
                format!(
                    "the recording has {} statuses but no board inputs (/plant/input): it was made by a bench that \
                     did not record its timing, so it cannot be rerun",
                    statuses.len()
                )
            };
            return Err(bad(&path, why));
        }
        let last_status = statuses.keys().next_back().copied().unwrap_or(0);
        let (inputs, horizon, partial) = whole_inputs(&by_n, last_status);
        // a status missing where the inputs are whole is a gap the rerun names; none at all
        // up to the horizon means nothing to compare against
        if statuses.range(..=horizon).next().is_none() {
            return Err(bad(&path, "no status of the ticks the recorded timing covers"));
        }
        Ok(Recorded {
            path,
            scenario: r.scenario,
            statuses,
            traces,
            inputs,
            end,
            outcome: r.outcome.or_else(|| r.truncated.then_some(Outcome::RecordingCutShort)),
            horizon,
            // a recording cut short is never "reproduced", whatever its part holds
            partial: partial.or_else(|| {
                r.truncated.then(|| {
                    format!(
                        "the recording was cut short (it ends before its footer): the rerun covers what it holds, up to tick {horizon}"
                    )
                })
            }),
            controller_command: None,
        })
    }

    /// The samples the run's controller answered (ticks), in order: those of the
    /// commands the plant received, and of the traces (a command lost on the way).
    fn answered(&self) -> std::collections::BTreeSet<u32> {
        let commands = self.inputs.iter().filter_map(|i| match i {
            BoardInput::Command { command, board_tick, .. } if command.tick <= *board_tick => Some(command.tick),
            _ => None,
        });
        commands.chain(self.traces.keys().copied().filter(|t| *t <= self.horizon)).collect()
    }

    /// The clock the run ran on.
    pub fn clock(&self) -> RunClock {
        self.scenario.clock.into()
    }
}

/// Where the commands of a rerun come from.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize)]
#[serde(rename_all = "kebab-case")]
pub enum Commands {
    /// Computed anew by the scenario's law from the rerun's own samples.
    Recomputed,
    /// As recorded (a controller that is not the bench's: its commands replayed).
    Recorded,
}

/// What a [`Difference`] names when a recomputed command is not the recorded one.
const COMMAND_DIFFERS: &str = "command tau_nm";

/// The first place a rerun differs from its recording.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct Difference {
    pub tick: u32,
    pub what: String,
    pub recorded: String,
    pub rerun: String,
}

impl std::fmt::Display for Difference {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "tick {}: {} recorded {} , rerun {}", self.tick, self.what, self.recorded, self.rerun)
    }
}

/// A rerun's result.
#[derive(Debug, Clone)]
pub struct Rerun {
    pub commands: Commands,
    pub summary: Summary,
    /// The rerun's streams, in the order a monitor would have handled them.
    pub records: Vec<Record>,
    pub collector: Collector,
    /// Ticks rerun (0..=last).
    pub last_tick: u32,
    /// The first difference from the recording (statuses, commands, traces), if any.
    pub first_difference: Option<Difference>,
    /// Statuses the recording lacks among the ticks rerun.
    pub missing_statuses: u64,
    /// The board's own counts, for the counters of a counterfactual.
    board_rejected: u64,
}

fn bits(x: &[f64]) -> Vec<u64> {
    x.iter().map(|v| v.to_bits()).collect()
}

/// The board inputs whole from n = 0 (up to the first gap), the last tick whose status
/// their timing determines, and why that is not the run's end when it is not.
fn whole_inputs(by_n: &BTreeMap<u32, BoardInput>, last_status: u32) -> (Vec<BoardInput>, u32, Option<String>) {
    // the inputs whole from n = 0: up to the first gap
    let mut inputs = Vec::with_capacity(by_n.len());
    for (n, i) in by_n {
        if *n as usize != inputs.len() {
            break;
        }
        inputs.push(*i);
    }
    let ended = inputs.iter().find_map(|i| match i {
        BoardInput::End { board_tick, .. } => Some(*board_tick),
        _ => None,
    });
    let (horizon, partial) = match ended {
        Some(t) => (t, None),
        None => {
            let gap = (inputs.len() < by_n.len()).then_some(inputs.len());
            // status k left after every input the board took before tick k; a gap
            // in the inputs leaves whole only the ticks before the input missing
            let (limit, why) = match gap {
                Some(n) => {
                    let before = inputs.last().map_or(0, BoardInput::board_tick);
                    (before, format!("board input {n} is missing"))
                }
                None => (last_status, "the inputs stop before their end record (the run was cut)".to_owned()),
            };
            let limit = limit.min(last_status);
            (limit, Some(format!("{why}: the timing is whole up to tick {limit} only")))
        }
    };
    (inputs, horizon, partial)
}

/// The first field in which two statuses differ (bit for bit), if any.
fn status_difference(rec: &PlantStatus, new: &PlantStatus) -> Option<Difference> {
    let d = |what: &str, a: String, b: String| Difference { tick: rec.tick, what: what.into(), recorded: a, rerun: b };
    let pairs: [(&str, &[f64], &[f64]); 3] = [
        ("q_rad", &rec.q_rad, &new.q_rad),
        ("dq_rad_s", &rec.dq_rad_s, &new.dq_rad_s),
        ("tau_applied_nm", &rec.tau_applied_nm, &new.tau_applied_nm),
    ];
    for (what, a, b) in pairs {
        if bits(a) != bits(b) {
            return Some(d(what, format!("{a:?}"), format!("{b:?}")));
        }
    }
    let ints = [
        ("flags", u64::from(rec.flags), u64::from(new.flags)),
        ("command_tick", u64::from(rec.command_tick), u64::from(new.command_tick)),
        ("last_effect_tick", u64::from(rec.last_effect_tick), u64::from(new.last_effect_tick)),
    ];
    ints.into_iter().find(|(_, a, b)| a != b).map(|(what, a, b)| d(what, a.to_string(), b.to_string()))
}

/// The rerun's controller: its answers to the samples the run's controller answered,
/// and the first place where they differ from the recorded commands.
struct Answers<'a> {
    rec: &'a Recorded,
    ctl: AnyController,
    commands: Commands,
    answered: std::collections::BTreeSet<u32>,
    /// The recorded command of each tick (the run's controller's).
    recorded_tau: BTreeMap<u32, Joints<f64>>,
    /// The rerun's answer to each tick.
    tau_of: BTreeMap<u32, Joints<f64>>,
    /// Another controller is a counterfactual: its commands and end are its own.
    same_controller: bool,
}

impl<'a> Answers<'a> {
    fn new(rec: &'a Recorded, s: &Scenario, commands: Commands) -> anyhow::Result<Self> {
        let recorded_tau = rec
            .inputs
            .iter()
            .filter_map(|i| match i {
                BoardInput::Command { command, .. } => Some((command.tick, command.tau_nm)),
                _ => None,
            })
            .collect();
        Ok(Answers {
            rec,
            ctl: AnyController::from_scenario(s)?,
            commands,
            answered: rec.answered(),
            recorded_tau,
            tau_of: BTreeMap::new(),
            same_controller: s.controller == rec.scenario.controller,
        })
    }

    /// The controller's answer to sample `j` when the run's controller answered it (or
    /// the recorded trace, replaying the recorded commands), its trace into `records`.
    fn answer(&mut self, j: u32, board: &Board, records: &mut Vec<Record>, first: &mut Option<Difference>) {
        if self.commands == Commands::Recorded {
            if let Some(tr) = self.rec.traces.get(&j) {
                records.push(Record::Trace(*tr));
            }
            return;
        }
        if !self.answered.contains(&j) {
            return;
        }
        let Ok(out) = self.ctl.step(&board.latch()) else { return };
        self.tau_of.insert(j, out.command.tau_nm);
        if let Some(mut tr) = out.trace {
            match self.rec.traces.get(&j) {
                Some(r) => {
                    // the controller's own measurements of the run
                    (tr.compute_ns, tr.rejected) = (r.compute_ns, r.rejected);
                    records.push(Record::Trace(tr));
                }
                // a trace the run did not record (its controller killed between the
                // command and the trace, a trace lost on the way) is not measured in a
                // reproduction either; another law's are its own
                None if self.same_controller => {}
                None => records.push(Record::Trace(tr)),
            }
        }
        if let Some(t) = self.recorded_tau.get(&j)
            && self.same_controller
            && bits(t) != bits(&out.command.tau_nm)
        {
            first.get_or_insert(Difference {
                tick: j,
                what: COMMAND_DIFFERS.into(),
                recorded: format!("{t:?}"),
                rerun: format!("{:?}", out.command.tau_nm),
            });
        }
    }

    /// The torque a recorded input carries in the rerun (None: the recorded one).
    fn tau_for(&self, input: &BoardInput) -> Option<Joints<f64>> {
        match input {
            BoardInput::Command { command, .. } if self.commands == Commands::Recomputed => {
                self.tau_of.get(&command.tick).copied()
            }
            _ => None,
        }
    }
}

/// The replay clock: each tick's recorded inputs delivered at the board tick that took
/// them, the rerun's controller answering the samples the run's controller answered; the
/// rerun's records, and the first place where they differ from the recording's.
struct Replay<'a> {
    rec: &'a Recorded,
    answers: Answers<'a>,
    records: Vec<Record>,
    first: Option<Difference>,
    /// Ticks of the rerun whose status the recording lacks.
    missing: u64,
    next_input: usize,
}

impl Clock for Replay<'_> {
    /// A rerun runs to its horizon: the run's own interruptions are among its inputs.
    fn interruption(&mut self) -> Option<EndReason> {
        None
    }

    fn sample(&mut self, tick: Tick, board: &mut Board) -> anyhow::Result<()> {
        self.answers.answer(tick.k, board, &mut self.records, &mut self.first);
        Ok(())
    }

    /// The answer to the last tick's sample, where the recorded run answered it (a
    /// real-time run puts that sample out).
    fn end_sample(&mut self, tick: Tick, board: &mut Board) -> anyhow::Result<()> {
        self.sample(tick, board)
    }

    fn status(&mut self, board: &mut Board) -> anyhow::Result<()> {
        let recorded = self.rec.statuses.get(&board.tick());
        let (lateness, rtt, injected) = recorded.map_or((0, 0, 0), |r| (r.lateness_ns, r.rtt_ns, r.injected_ns));
        let status = board.status(lateness, rtt, injected);
        match recorded {
            Some(r) => {
                if let Some(d) = status_difference(r, &status) {
                    self.first.get_or_insert(d);
                }
            }
            None => self.missing += 1,
        }
        self.records.push(Record::Status(status));
        Ok(())
    }

    fn inputs(&mut self, tick: Tick, board: &mut Board) -> anyhow::Result<Option<EndReason>> {
        while let Some(input) = self.rec.inputs.get(self.next_input).filter(|i| i.board_tick() == tick.k) {
            board.replay(input, self.answers.tau_for(input));
            self.next_input += 1;
        }
        self.records.extend(board.drain_inputs().map(Record::Input));
        Ok(None)
    }
}

/// How the rerun ended: its board's end, complete after the scenario's `n` ticks, or
/// the recording's end where the recording stops before its board did.
fn rerun_end(board_end: Option<EndReason>, rec: &Recorded, j: u32, n: u32) -> EndReason {
    match (board_end, &rec.end) {
        (Some(r), _) => r,
        (None, _) if j == n => EndReason::Complete,
        // the recording ends the run here, for a reason of the run's (a stop, a peer
        // lost), or for one of its board's that this rerun did not meet: it has no timing
        // beyond
        (None, Some((r, _)))
            if !matches!(
                r,
                EndReason::Diverged
                    | EndReason::IntegrationFailed
                    | EndReason::ControllerFault
                    | EndReason::ControllerJointCount
            ) =>
        {
            *r
        }
        (None, _) => EndReason::Stopped,
    }
}

/// The run's counters as the rerun's board settles them, and the board's own
/// rejections: the plant process's (payloads that did not decode) are the run's.
fn rerun_counters(rec: &Recorded, board: &Board, base_board_rejected: Option<u64>) -> (PlantCounters, u64) {
    let mut counters = rec.end.map(|(_, c)| c).unwrap_or_default();
    let recorded_rejected = counters.commands_rejected;
    board.settle_counters(&mut counters);
    let board_rejected = board.rejected;
    counters.commands_rejected =
        recorded_rejected - base_board_rejected.unwrap_or(board_rejected).min(recorded_rejected) + board_rejected;
    (counters, board_rejected)
}

/// The rerun's records through the monitor's collector on the run's clock: its summary
/// (the run's outcome when the controller is the run's).
fn collect(rec: &Recorded, s: &Scenario, records: &[Record], same_controller: bool) -> (Collector, Summary) {
    let mut col = Collector::on_clock(s, rec.clock());
    col.controller_command.clone_from(&rec.controller_command);
    for r in records {
        col.handle(r, 0);
    }
    col.flush();
    let summary = col.summary(if same_controller { rec.outcome.clone() } else { None });
    (col, summary)
}

/// Reruns `rec` with the controller of `s` (the recorded scenario, or one whose
/// controller section differs), its commands from `commands`.
pub fn rerun(
    rec: &Recorded,
    s: &Scenario,
    commands: Commands,
    base_board_rejected: Option<u64>,
) -> anyhow::Result<Rerun> {
    let mut board = Board::new(BoardConfig::from_scenario(s)?);
    board.record_inputs();
    let mut clock = Replay {
        rec,
        answers: Answers::new(rec, s, commands)?,
        records: vec![Record::Event(RunEvent::Started { ticks: s.ticks() })],
        first: None,
        missing: 0,
        next_input: 0,
    };
    let ran = hil_plant::engine::run(rec.horizon, &mut board, &mut clock)?;
    let board_end = (ran != EndReason::Complete).then_some(ran);
    let Replay { answers, mut records, mut first, missing, .. } = clock;
    let j = board.tick();
    // the plant's own rule (the end's safe state counts no trip: the recording's inputs
    // have the safe states that do)
    let reason = board.end_of_trial(rerun_end(board_end, rec, j, s.ticks()), s.ticks());
    let (counters, board_rejected) = rerun_counters(rec, &board, base_board_rejected);
    let same_controller = answers.same_controller;
    if same_controller && first.is_none() {
        first = rec.end.filter(|(r, _)| *r != reason).map(|(r, _)| Difference {
            tick: j,
            what: "end of the trial".into(),
            recorded: r.describe().into(),
            rerun: reason.describe().into(),
        });
    }
    board.end_inputs();
    records.extend(board.drain_inputs().map(Record::Input));
    records.push(Record::Event(RunEvent::Done {
        last_tick: j,
        complete: reason == EndReason::Complete,
        reason,
        counters,
    }));
    let (collector, summary) = collect(rec, s, &records, same_controller);
    Ok(Rerun {
        commands,
        summary,
        records,
        collector,
        last_tick: j,
        first_difference: first,
        missing_statuses: missing,
        board_rejected,
    })
}

/// Reproduces a recorded run: its commands recomputed by the scenario's law; if the run's
/// summary says its controller was not the bench's, or its very first command is not
/// that law's, its recorded commands are replayed instead.
pub fn reproduce(rec: &Recorded) -> anyhow::Result<Rerun> {
    if rec.controller_command.is_some() {
        return rerun(rec, &rec.scenario, Commands::Recorded, None);
    }
    let r = rerun(rec, &rec.scenario, Commands::Recomputed, None)?;
    let first_answer = rec.answered().into_iter().next();
    match &r.first_difference {
        Some(d) if d.what == COMMAND_DIFFERS && Some(d.tick) == first_answer => {
            rerun(rec, &rec.scenario, Commands::Recorded, None)
        }
        _ => Ok(r),
    }
}

/// A run folder reproduced, and the verdict.
pub struct Reproduction {
    pub rec: Recorded,
    /// The run's summary.json (or, without one, the replay of its recording).
    pub recorded_summary: serde_json::Value,
    pub base: Rerun,
    /// The first difference: of a status, a command or the end, or else of the summary.
    pub first_difference: Option<Difference>,
    /// Every tick and the summary reproduced, over the whole run (no prefix, no status
    /// missing from the recording).
    pub reproduced: bool,
}

/// Reads the run at `dir` (a folder, or its run.mcap) and reproduces it.
pub fn reproduce_run(dir: &Path) -> anyhow::Result<Reproduction> {
    let mut rec = Recorded::read(dir)?;
    let recorded_summary = recorded_summary(&rec, dir)?;
    rec.controller_command = recorded_summary.get("controller_command").and_then(|c| c.as_str()).map(str::to_owned);
    let base = reproduce(&rec)?;
    let whole = base.missing_statuses == 0 && rec.partial.is_none();
    let mut first_difference = base.first_difference.clone();
    if first_difference.is_none() && whole {
        let rerun = serde_json::to_value(&base.summary)?;
        first_difference =
            summary_difference(&recorded_summary, &rerun).map(|d| Difference { tick: base.last_tick, ..d });
    }
    let reproduced = first_difference.is_none() && whole;
    Ok(Reproduction { rec, recorded_summary, base, first_difference, reproduced })
}

/// What `law` (and the rest of `s`'s controller section) would have done under the
/// run's timing.
pub fn counterfactual(rec: &Recorded, base: &Rerun, s: &Scenario) -> anyhow::Result<Rerun> {
    rerun(rec, s, Commands::Recomputed, Some(base.board_rejected))
}

/// The summaries' fields that must be equal for a reproduction: all but the monitor's
/// own observations (its wall time, the payloads it dropped).
fn summary_difference(recorded: &serde_json::Value, rerun: &serde_json::Value) -> Option<Difference> {
    let (Some(a), Some(b)) = (recorded.as_object(), rerun.as_object()) else {
        return Some(Difference { tick: 0, what: "summary".into(), recorded: "?".into(), rerun: "?".into() });
    };
    const MONITOR_OWN: [&str; 1] = ["wall_s"];
    for (k, va) in a {
        if MONITOR_OWN.contains(&k.as_str()) {
            continue;
        }
        let mut vb = b.get(k).cloned().unwrap_or(serde_json::Value::Null);
        let mut va = va.clone();
        if k == "messages" {
            for v in [&mut va, &mut vb] {
                if let Some(o) = v.as_object_mut() {
                    o.remove("rejected");
                }
            }
        }
        if va != vb {
            return Some(Difference {
                tick: 0,
                what: format!("summary {k}"),
                recorded: va.to_string(),
                rerun: vb.to_string(),
            });
        }
    }
    None
}

/// The recorded summary of a run folder: its summary.json, else re-derived from the
/// recording (a monitor killed before writing it).
fn recorded_summary(rec: &Recorded, dir: &Path) -> anyhow::Result<serde_json::Value> {
    let file = if dir.is_dir() { dir.join(hil_monitor::process::SUMMARY_FILE) } else { PathBuf::new() };
    if file.is_file() {
        let text = std::fs::read_to_string(&file).with_context(|| format!("reading {}", file.display()))?;
        return serde_json::from_str(&text).map_err(|e| bad(&file, format!("not a summary: {e}")));
    }
    let (summary, _) = hil_monitor::process::replay(&rec.path)?;
    Ok(serde_json::to_value(summary)?)
}

/// The scenario of a counterfactual: the recorded one with the controller section of
/// `with` (law, gains, model error, velocity, arithmetic).
pub fn with_controller(rec: &Scenario, law: Option<Law>, from: Option<&Scenario>) -> Scenario {
    let mut s = rec.clone();
    if let Some(f) = from {
        s.controller = f.controller.clone();
    }
    if let Some(l) = law {
        s.controller.law = l;
    }
    s
}
