//! The waits between the bench's processes, in one table: how long each role gives the
//! others to appear, answer, drain and end, and how long the launcher gives the roles.
//! (A stop's own graces stay with the code they time: [`crate::lifecycle::STOP_GRACE`],
//! the ROS 2 node's stop in bench/src/bridge/ros2.rs.)
//! They hold together only as a set (a monitor that waits longer for the last messages
//! than the launcher lets it live writes no summary), so they are written here side by
//! side, and the rules that tie them are the tests below. Polling periods that concern
//! one process alone (a thread's look at a flag, a frame of a display) stay with it.
//!
//! | wait | who waits | for what |
//! |---|---|---|
//! | [`PEER_TIMEOUT`] 30 s | every role | the roles it needs, its publishers' subscribers |
//! | [`START_WAIT`] 10 s | controller, monitor | the trial's start, once the plant is present |
//! | [`START_REQUEST_TIMEOUT`] 600 s | a `--wait-start` plant | its start request (`coordinate`) |
//! | [`LIVELINESS_QUERY_TIMEOUT`] 1 s | every role | answers about other instances of its role |
//! | [`MATCH_TIMEOUT`] 10 s | `coordinate` | a present plant to subscribe to the start request |
//! | [`LOCKSTEP_REPLY_TIMEOUT`] 10 s | the plant, lockstep | the controller's answer to a sample |
//! | [`FORGED_SAMPLE_WAIT`] 1 s | the plant, lockstep | the answers it expects, after an answer to a sample it never sent |
//! | [`REALTIME_SILENCE`] 2 s | the plant, real time | a command from a controller that answered before, once a sample is out |
//! | [`START_MARGIN`] 20 ms | the plant, real time | its first deadline, so that tick 0 is on time |
//! | [`END_GRACE`] 50 ms | the plant, real time | the answers in flight after its last tick |
//! | [`END_ANSWER_WAIT`] 1 s | the controller | its answer in flight (command and trace) at the end |
//! | [`TAIL_TIMEOUT`] 2 s | the monitor | the streams' last messages after the plant's end event |
//! | [`SUMMARY_LINGER`] 300 ms | the monitor | a coordinator to take the summary it published |
//! | [`DRAIN_TIMEOUT`] 10 s | the plant | the monitor to drain its streams after the trial |
//! | [`ENDPOINTS_WAIT`] 30 s | `plant --ros2` | its session to report where it listens |
//! | [`LISTEN_TIMEOUT`] 20 s | the launcher | a process it started to listen |
//! | [`EXTERNAL_CONTROLLER_WAIT`] 120 s | the plant of `run --external-controller` | an external controller to appear |
//! | [`STARTUP_ALLOWANCE`] 60 s | the launcher | start-up, on top of the plant's waits and the trial |
//! | [`LOCKSTEP_TICK_ALLOWANCE`] 2 ms | the launcher | each lockstep tick, on top of 3 T |
//! | [`COMMAND_EXIT_GRACE`] 10 s | the launcher | the plant, after a `--controller-cmd` exited 0 |
//! | [`WIND_DOWN`] 5 s | the launcher | the others, from the first role's end or failure; then it sends SIGTERM to those still running |
//! | [`STOP_WIND_DOWN`] 10 s | the launcher and its guard | the roles, from the first role's end after a stop request, or from the launcher's own SIGTERM; then SIGKILL |
//!
//! After a role's death the plant may linger its whole [`DRAIN_TIMEOUT`] (10 s) for a
//! slow monitor, longer than [`WIND_DOWN`] (5 s): the launcher's SIGTERM at the end of
//! [`WIND_DOWN`] cuts the monitor's tail (its stop), the monitor writes what it has and
//! leaves, and the plant's drain ends with it.

use std::time::Duration;

/// How long a role waits for the roles it needs (the plant for the others; the others
/// for the plant), and for its publishers to find their subscribers.
pub const PEER_TIMEOUT: Duration = Duration::from_secs(30);

/// How long a plant started with `--wait-start` waits for its start request; the other
/// roles wait as long while its `starting` token is present (a plant holds it from its
/// start to tick 0).
pub const START_REQUEST_TIMEOUT: Duration = Duration::from_secs(600);

/// How long a role waits, once the plant is present, for the trial to start, unless the
/// plant holds its `starting` token (then [`START_REQUEST_TIMEOUT`]).
pub const START_WAIT: Duration = Duration::from_secs(10);

/// How long a liveliness query for other instances of a role waits for answers.
pub const LIVELINESS_QUERY_TIMEOUT: Duration = Duration::from_secs(1);

/// How long `coordinate` gives a present plant to subscribe to the start request.
pub const MATCH_TIMEOUT: Duration = Duration::from_secs(10);

/// Lockstep: how long without a reply before the plant gives up on the controller.
pub const LOCKSTEP_REPLY_TIMEOUT: Duration = Duration::from_secs(10);

/// Lockstep: once a command answered a sample the plant never sent, how long the plant
/// waits for the answers it expects before it calls the trial forged.
pub const FORGED_SAMPLE_WAIT: Duration = Duration::from_secs(1);

/// Real time: how long the plant goes on without any command from a controller that
/// has answered before, while its samples go out (the reconnect window when longer). A
/// controller still present but silent (hung, stopped) ends the trial "the controller
/// stopped answering" rather than leaving the arm safe to the end and calling that
/// complete. Longer than a busy machine's stalls.
pub const REALTIME_SILENCE: Duration = Duration::from_secs(2);

/// Real time: first deadline this long after start, so that tick 0 is on time.
pub const START_MARGIN: Duration = Duration::from_millis(20);

/// Real time: how long the plant waits after the last tick for the answers in flight.
pub const END_GRACE: Duration = Duration::from_millis(50);

/// At the end, how long the controller's main thread waits for the answer in flight (its
/// command and its trace) before the process ends.
pub const END_ANSWER_WAIT: Duration = Duration::from_secs(1);

/// After the plant's end event, how long the monitor waits for the streams' last
/// messages.
pub const TAIL_TIMEOUT: Duration = Duration::from_secs(2);

/// How long the monitor lingers after publishing the summary to a coordinator.
pub const SUMMARY_LINGER: Duration = Duration::from_millis(300);

/// How long the plant lingers after the trial for the monitor to drain its streams.
pub const DRAIN_TIMEOUT: Duration = Duration::from_secs(10);

/// How long `plant --ros2`'s session has to report where it listens.
pub const ENDPOINTS_WAIT: Duration = Duration::from_secs(30);

/// How long a process the launcher started gets to start listening.
pub const LISTEN_TIMEOUT: Duration = Duration::from_secs(20);

/// How long the plant waits for an external controller to appear.
pub const EXTERNAL_CONTROLLER_WAIT: Duration = Duration::from_secs(120);

/// The launcher's start-up allowance on top of the plant's wait for the other roles and
/// the trial.
pub const STARTUP_ALLOWANCE: Duration = Duration::from_secs(60);

/// Lockstep: wall time the launcher allows per tick on top of 3 T (a lockstep tick over
/// processes takes 0.1-0.3 ms here; the trial's wall time has no bound in T alone).
pub const LOCKSTEP_TICK_ALLOWANCE: Duration = Duration::from_millis(2);

/// A controller command that exited with status 0 while the plant still runs this long
/// after was no controller of the trial (`true`, a script that started something and
/// left): the launcher says so and ends the run, instead of waiting for the plant's wait
/// for a controller ([`PEER_TIMEOUT`]) to run out.
pub const COMMAND_EXIT_GRACE: Duration = Duration::from_secs(10);

/// After a role dies, how long the launcher gives the others to end the trial and write
/// what they have.
pub const WIND_DOWN: Duration = Duration::from_secs(5);

/// After a stop request (signal), or its own SIGTERM at the end of [`WIND_DOWN`], how
/// long the launcher gives the roles to end the trial cleanly before it kills them.
pub const STOP_WIND_DOWN: Duration = Duration::from_secs(10);

#[cfg(test)]
mod tests {
    use super::*;

    /// What the table's waits must keep to one another.
    #[test]
    fn the_waits_hold_together() {
        // the controller's last answer (command and trace) reaches the monitor before the
        // monitor stops listening
        assert!(END_ANSWER_WAIT < TAIL_TIMEOUT);
        // a monitor that waited out its tail has written its summary before the launcher
        // gives up on it, after a role's death or a stop
        assert!(TAIL_TIMEOUT < WIND_DOWN && WIND_DOWN <= STOP_WIND_DOWN);
        // a command that exited 0 ends the run before the plant's own wait runs out
        assert!(COMMAND_EXIT_GRACE < PEER_TIMEOUT);
        // a forged answer is called so before the plant would give up on the controller
        assert!(FORGED_SAMPLE_WAIT < LOCKSTEP_REPLY_TIMEOUT);
        // a role asks about other instances of itself before it waits for the start
        assert!(LIVELINESS_QUERY_TIMEOUT < START_WAIT && START_WAIT < PEER_TIMEOUT);
        // a plant held for its start request waits longer than for its peers
        assert!(PEER_TIMEOUT < START_REQUEST_TIMEOUT);
    }
}
