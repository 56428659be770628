//! The runtime every role process shares (the plant, the controller, the monitor and
//! the bridge, which is a controller): its `main` (signals, the error report, the exit
//! code), and for the roles that follow the plant, the joining of a bench and the
//! rules of a trial seen from outside the plant.
//!
//! Inputs: the session, the bench's keys, the role, the reconnect window. State: the
//! presence of the bench's roles, when the plant was seen, when a stop was asked.
//! Output: what the follower should do now ([`Follower::check`]).
//!
//! A follower's own part is a [`Follow`]: one turn of its loop and its end. The loop is
//! the runtime's ([`Follower::run`]): between turns it looks at the plant's presence, a
//! stop request and the start's wait, and it ends the trial as the plant did or as cut.
//! The plant leads: the runtime has its wait for a start request ([`wait_for_start`])
//! and, after its end event, the monitor's drain ([`let_drain`]); its trial is the
//! engine's loop.

use crate::keys::{BenchKeys, Role};
use crate::lifecycle::{STOP_GRACE, stop_requested};
use crate::session::{Alive, Presence, SessionError, declare_alive};
use crate::waits::{DRAIN_TIMEOUT, PEER_TIMEOUT, START_REQUEST_TIMEOUT};
use std::process::ExitCode;
use std::time::{Duration, Instant};

/// The `main` of a role process: stop requests by signal, then `run`; an error is
/// reported as "ROLE: ..." and decides the exit code ([`crate::exit`]).
pub fn role_main<E>(role: &str, run: impl FnOnce() -> Result<ExitCode, E>) -> ExitCode
where
    E: std::fmt::Display + AsRef<dyn std::error::Error + Send + Sync + 'static>,
{
    if let Err(e) = crate::lifecycle::install_stop_handlers() {
        crate::report!("{role}: cannot handle signals: {e}");
    }
    match run() {
        Ok(code) => code,
        Err(e) => {
            crate::report!("{role}: {e:#}");
            ExitCode::from(crate::exit::exit_code_of(e.as_ref()))
        }
    }
}

/// Who joins a bench, and whom it waits for.
#[derive(Debug, Clone, Copy)]
pub struct Joining<'a> {
    pub role: Role,
    /// The roles it waits for (bounded by `timeout`).
    pub needs: &'a [Role],
    pub timeout: Duration,
    /// Its scenario's digest ([`crate::scenario::Scenario::digest`]).
    pub scenario_digest: &'a str,
}

/// Joins the bench as `j.role`, for every role: refused if another of the role is there,
/// then `ready` (what must be in place before the others may count on this process: the
/// plant's `starting` token, the controller's answers), then present (its token), then
/// waits (bounded) for the roles it needs, and refuses them if they run another
/// scenario than its own.
pub fn join<T>(
    presence: &Presence,
    session: &zenoh::Session,
    keys: &BenchKeys,
    j: Joining,
    ready: impl FnOnce() -> Result<T, SessionError>,
) -> Result<(Alive, T), SessionError> {
    presence.refuse_duplicate(session, keys, j.role, None)?;
    let readied = ready()?;
    let alive = declare_alive(session, keys, j.role, j.scenario_digest)?;
    let agree = || presence.refuse_other_scenario(keys, j.role, j.needs, j.scenario_digest);
    presence.wait_all(j.needs, j.timeout, |_| agree())?;
    agree()?;
    Ok((alive, readied))
}

/// A plant's wait (`--wait-start`) for its start request (`requested`), for
/// [`START_REQUEST_TIMEOUT`] at most: a stop, or the controller's leaving, ends it.
pub fn wait_for_start(presence: &Presence, requested: impl Fn() -> bool) -> Result<(), SessionError> {
    let waited = Instant::now();
    while !requested() {
        if waited.elapsed() >= START_REQUEST_TIMEOUT {
            let what = "a start request (hilbench coordinate)".to_owned();
            return Err(SessionError::Timeout(START_REQUEST_TIMEOUT, what));
        }
        if presence.gone(Role::Controller) {
            return Err(SessionError::LeftBeforeStart(Role::Controller));
        }
        if stop_requested() {
            return Err(SessionError::Interrupted);
        }
        std::thread::sleep(Duration::from_millis(5));
    }
    Ok(())
}

/// After the plant's end event: the monitor takes the streams' last messages and
/// leaves; the plant stays while it is present ([`DRAIN_TIMEOUT`] at most), so as not
/// to cut its streams short.
pub fn let_drain(presence: &Presence) {
    let start = Instant::now();
    while presence.is_alive(Role::Monitor) && start.elapsed() < DRAIN_TIMEOUT {
        std::thread::sleep(Duration::from_millis(5));
    }
}

/// What ended a trial for a follower before the plant's end event.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Cut {
    /// The plant's token vanished (and did not come back within the reconnect window).
    PlantLost,
    /// The plant's token vanished before the trial started.
    PlantLeftBeforeStart,
    /// A stop request (signal) and no end event within [`STOP_GRACE`].
    Stopped,
}

impl Cut {
    /// The run's outcome when a follower's view of it was cut.
    pub fn outcome(self) -> crate::outcome::Outcome {
        match self {
            Cut::PlantLost => crate::outcome::Outcome::PlantLost,
            Cut::PlantLeftBeforeStart => crate::outcome::Outcome::NotStarted,
            Cut::Stopped => crate::outcome::Outcome::STOPPED,
        }
    }
}

/// What a follower saw in one turn of its loop.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Turn {
    /// The trial goes on (`started`: the plant's start event came): the runtime looks at
    /// the plant's presence and at a stop request before the next turn.
    Running { started: bool },
    /// The plant ended the trial and the follower still takes its last messages: the
    /// next turn comes at once (the follower bounds its own tail).
    Tail,
    /// The follower has the whole trial.
    Ended,
}

/// A role's part of a trial, as [`Follower::run`] runs it.
///
/// Inputs: what the role subscribed to. Output: each turn's [`Turn`], then its end.
pub trait Follow {
    type Output;
    type Error: From<SessionError>;
    /// One turn: bounded (a poll period at most, the turn waits for its messages).
    fn turn(&mut self) -> Result<Turn, Self::Error>;
    /// The end: as the plant ended the trial (`None`), or what cut the follower's view of
    /// it.
    fn end(self, cut: Option<Cut>) -> Result<Self::Output, Self::Error>;
}

/// A role that follows the plant (the controller, the monitor), on its bench.
pub struct Follower {
    pub presence: Presence,
    keys: BenchKeys,
    reconnect: Duration,
    plant_seen: Instant,
    stop_at: Option<Instant>,
    _alive: Alive,
}

impl Follower {
    /// Joins the bench as `role` ([`join`]) and waits for the plant. `ready` runs before
    /// the token: the controller arms its answers there.
    pub fn join(
        session: &zenoh::Session,
        keys: &BenchKeys,
        role: Role,
        reconnect: Duration,
        scenario_digest: &str,
        ready: impl FnOnce(),
    ) -> Result<Follower, SessionError> {
        let presence = Presence::watch(session, keys)?;
        let joining = Joining { role, needs: &[Role::Plant], timeout: PEER_TIMEOUT, scenario_digest };
        let (alive, ()) = join(&presence, session, keys, joining, || {
            ready();
            Ok(())
        })?;
        Ok(Follower {
            presence,
            keys: keys.clone(),
            reconnect,
            plant_seen: Instant::now(),
            stop_at: None,
            _alive: alive,
        })
    }

    /// When the plant was first seen.
    pub fn plant_seen(&self) -> Instant {
        self.plant_seen
    }

    /// The follower's loop, to the end of the trial: `part`'s turns, and between them a
    /// look at the trial ([`Follower::check`]) while it has not ended; then `part`'s end.
    pub fn run<F: Follow>(mut self, mut part: F) -> Result<F::Output, F::Error> {
        let cut = loop {
            match part.turn()? {
                Turn::Ended => break None,
                Turn::Tail => {}
                Turn::Running { started } => {
                    if let Some(cut) = self.check(started)? {
                        break Some(cut);
                    }
                }
            }
        };
        // still present while it ends (`self` goes after): the plant drains its streams
        // to a present monitor
        part.end(cut)
    }

    /// One look at the trial, for a follower that has not seen its end (`started`: the
    /// plant's start event came). A plant present that never starts is an error naming
    /// what was waited for.
    pub fn check(&mut self, started: bool) -> Result<Option<Cut>, SessionError> {
        if self.presence.lost_for(Role::Plant).is_some_and(|d| d >= self.reconnect) {
            return Ok(Some(match (started, stop_requested()) {
                (true, _) => Cut::PlantLost,
                // stopped before the start, as the plant was (a launcher stops them all)
                (false, true) => Cut::Stopped,
                (false, false) => Cut::PlantLeftBeforeStart,
            }));
        }
        // a stop by signal: go on a little, the plant ends the trial
        if stop_requested() && self.stop_at.get_or_insert_with(Instant::now).elapsed() > STOP_GRACE {
            return Ok(Some(Cut::Stopped));
        }
        let wait = self.presence.start_wait();
        if !started && self.plant_seen.elapsed() > wait {
            return Err(SessionError::NotStarted(self.keys.id.clone(), wait));
        }
        Ok(None)
    }
}
