//! Hostile cases of the second round (issue "honest under every fault, part two") that
//! the bench now handles: signals to `router`, `sim`, `analyze` and `soak`, `--tui` without a terminal, a
//! trial too long for its tick count, a controller command that names `hilbench` by
//! its bare name.

mod support;
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};
use support::*;

/// Sends `sig` once the child has its disposition for it, caught or ignored (read from
/// `/proc/PID/status`, 10 s at most): sent before a loaded machine got the process to
/// its handlers, the default action would kill it, which is not what a test asks about.
fn signal(child: &std::process::Child, sig: i32) {
    let mask = 1u64 << (sig - 1);
    let disposed = || {
        std::fs::read_to_string(format!("/proc/{}/status", child.id())).is_ok_and(|st| {
            st.lines()
                .filter_map(|l| l.strip_prefix("SigCgt:").or_else(|| l.strip_prefix("SigIgn:")))
                .any(|hex| u64::from_str_radix(hex.trim(), 16).is_ok_and(|m| m & mask != 0))
        })
    };
    let deadline = Instant::now() + Duration::from_secs(10);
    while !disposed() && Instant::now() < deadline {
        std::thread::sleep(Duration::from_millis(5));
    }
    // SAFETY: kill(2) on a child this test started and has not reaped
    assert_eq!(unsafe { libc::kill(child.id() as i32, sig) }, 0);
}

/// `hilbench router` ends on SIGTERM and on SIGINT, 128 + the signal, at once.
#[test]
fn the_router_stops_on_a_signal() {
    for (sig, code) in [(libc::SIGTERM, 143), (libc::SIGINT, 130)] {
        let mut cmd = Command::new(HILBENCH);
        cmd.arg("router").stderr(Stdio::null());
        let (mut router, _ep) = spawn_listening(cmd, &format!("router-signal-{sig}"));
        signal(&router, sig);
        let st =
            wait_bounded(&mut router, Duration::from_secs(5)).unwrap_or_else(|| panic!("router ignored signal {sig}"));
        assert_eq!(st.code(), Some(code), "signal {sig}");
    }
}

/// `sim --arm FIFO` with no writer blocks in open, as `cat` would; SIGTERM and SIGINT
/// still stop it at once, exit 128 + the signal (was: it ignored them).
#[test]
fn a_signal_stops_sim_waiting_on_a_fifo_arm() {
    let dir = run_dir("hostile-fifo-arm");
    let fifo = dir.join("arm.urdf");
    if !Command::new("mkfifo").arg(&fifo).status().is_ok_and(|s| s.success()) {
        eprintln!("NOT CHECKED: a FIFO as the arm (mkfifo is not on this machine)");
        return;
    }
    for (sig, code) in [(libc::SIGTERM, 143), (libc::SIGINT, 130)] {
        let mut sim = Command::new(HILBENCH)
            .args(["sim", "--arm", fifo.to_str().unwrap(), "--duration", "1"])
            .stdout(Stdio::piped())
            .stderr(Stdio::piped())
            .spawn()
            .unwrap();
        std::thread::sleep(Duration::from_millis(500));
        signal(&sim, sig);
        let st = wait_bounded(&mut sim, Duration::from_secs(5)).expect("sim stops on the signal");
        assert_eq!(st.code(), Some(code));
    }
}

/// `coordinate` waiting for roles that never come stops at SIGINT or SIGTERM, 128 + the
/// signal (was: it waited out --wait-s).
#[test]
fn a_signal_stops_coordinate_waiting_for_roles() {
    for (sig, code) in [(libc::SIGINT, 130), (libc::SIGTERM, 143)] {
        let mut c = Command::new(HILBENCH)
            .args(["coordinate", "--bench-id", &format!("hostile-coord-{sig}"), "--listen", "tcp/127.0.0.1:0"])
            .args(["--wait-s", "120"])
            .stdout(Stdio::piped())
            .stderr(Stdio::piped())
            .spawn()
            .unwrap();
        std::thread::sleep(Duration::from_millis(1500));
        let sent = Instant::now();
        signal(&c, sig);
        let st = wait_bounded(&mut c, Duration::from_secs(10)).expect("coordinate stops on the signal");
        assert!(sent.elapsed() < Duration::from_secs(5));
        let out = c.wait_with_output().unwrap();
        assert_eq!(st.code(), Some(code), "{}", String::from_utf8_lossy(&out.stderr));
    }
}

/// SIGTERM to `hilbench sim` ends the trial at the next tick: "aborted: stopped", with
/// the ticks it ran, exit 143; not a "complete" trial, and not one whose watchdog tripped.
#[test]
fn sim_stops_on_sigterm_and_says_so() {
    for sig in [libc::SIGTERM, libc::SIGHUP] {
        sim_stops_on(sig);
    }
}

/// A result that stdout cannot take (`> /dev/full`: a log on a full disk) is an error
/// naming stdout, exit 1, not a panic (exit 101 with a backtrace).
#[test]
fn a_full_stdout_is_an_error_not_a_panic() {
    if !std::path::Path::new("/dev/full").exists() {
        support::say_not_checked("a_full_stdout_is_an_error_not_a_panic", "this system has no /dev/full");
        return;
    }
    for args in
        [&["sim", "--json", "--duration", "0.2"][..], &["sim", "--duration", "0.2"], &["analyze", "--duration", "1"]]
    {
        let full = std::fs::OpenOptions::new().write(true).open("/dev/full").unwrap();
        let out = Command::new(HILBENCH).args(args).stdout(full).stderr(Stdio::piped()).output().unwrap();
        let err = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(1), "{args:?}: {err}");
        assert!(err.contains("writing the result to stdout") && !err.contains("panicked"), "{args:?}: {err}");
    }
}

/// Under `nohup` (SIGHUP ignored) a hangup does not stop `sim`: the user asked for it
/// to outlive the terminal. SIGTERM still does.
#[test]
fn sim_under_nohup_outlives_a_hangup() {
    let mut sim = sim_of_a_day(libc::SIG_IGN);
    std::thread::sleep(Duration::from_millis(700));
    signal(&sim, libc::SIGHUP);
    std::thread::sleep(Duration::from_millis(700));
    assert!(sim.try_wait().unwrap().is_none(), "a hangup under nohup stopped sim");
    signal(&sim, libc::SIGTERM);
    let st = wait_bounded(&mut sim, Duration::from_secs(20)).expect("sim stops on SIGTERM");
    assert_eq!(st.code(), Some(143));
}

/// `sim --json` of a day of ticks (far longer than a test waits), SIGHUP's disposition
/// set to `sighup` before exec: SIG_DFL as a terminal's session has it, whatever this
/// test inherited (a CI started under nohup ignores it), or SIG_IGN as nohup sets it.
fn sim_of_a_day(sighup: libc::sighandler_t) -> std::process::Child {
    use std::os::unix::process::CommandExt;
    let mut cmd = Command::new(HILBENCH);
    cmd.args(["sim", "--json", "--duration", "86400"]).stdout(Stdio::piped()).stderr(Stdio::piped());
    // SAFETY: signal(2) in the child between fork and exec touches no memory
    unsafe {
        cmd.pre_exec(move || {
            libc::signal(libc::SIGHUP, sighup);
            Ok(())
        });
    }
    cmd.spawn().unwrap()
}

/// `sim` of a day, stopped by `sig` (SIGHUP: a closed terminal) 0.7 s in.
fn sim_stops_on(sig: i32) {
    let mut sim = sim_of_a_day(libc::SIG_DFL);
    std::thread::sleep(Duration::from_millis(700));
    let sent = Instant::now();
    signal(&sim, sig);
    let st = wait_bounded(&mut sim, Duration::from_secs(20)).expect("sim stops");
    assert!(sent.elapsed() < Duration::from_secs(10), "it stopped at the next tick, not at the end");
    let out = sim.wait_with_output().unwrap();
    assert_eq!(st.code(), Some(128 + sig), "{}", String::from_utf8_lossy(&out.stderr));
    let s: serde_json::Value = serde_json::from_slice(&out.stdout).expect("the summary of the cut trial");
    assert_eq!(s["outcome"], "aborted: stopped", "{s}");
    let ran = s["samples_true"].as_u64().unwrap();
    assert!(ran > 0 && ran < 34_560_001, "{ran} ticks");
    assert_eq!(s["ticks"].as_u64(), Some(ran - 1), "{s}");
    // the stop made the arm safe: the trial's end, no trip of the watchdog
    assert_eq!(s["watchdog_trips"], 0, "{s}");
    assert!(!s["degraded"].to_string().contains("watchdog"), "{s}");
}

/// SIGTERM and SIGINT end `hilbench analyze` at once (its linear algebra polls no flag):
/// 128 + the signal, a line saying there is no result, no half-written table.
#[test]
fn analyze_stops_on_a_signal() {
    let panda = format!("{}/../examples/arms/panda.toml", env!("CARGO_MANIFEST_DIR"));
    for (sig, code) in [(libc::SIGTERM, 143), (libc::SIGINT, 130)] {
        let mut a = Command::new(HILBENCH)
            .args(["analyze", "--json", "--scenario", &panda])
            .stdout(Stdio::piped())
            .stderr(Stdio::piped())
            .spawn()
            .unwrap();
        std::thread::sleep(Duration::from_millis(300));
        signal(&a, sig);
        let Some(st) = wait_bounded(&mut a, Duration::from_secs(5)) else {
            let _ = a.kill();
            let _ = a.wait();
            panic!("analyze went on after signal {sig}");
        };
        let out = a.wait_with_output().unwrap();
        let err = String::from_utf8_lossy(&out.stderr);
        assert_eq!(st.code(), Some(code), "signal {sig}: {err}");
        assert!(err.contains("stopped by signal") && err.contains("no result"), "{err}");
        assert!(out.stdout.is_empty(), "no half a result on stdout: {}", String::from_utf8_lossy(&out.stdout));
    }
}

/// SIGTERM to `hilbench soak` stops its run cleanly: exit 143 (as `run`), and the report
/// says how long it ran of what was asked, not the minutes asked as if it had run them.
#[test]
fn soak_stopped_by_a_signal_says_how_long_it_ran() {
    let dir = run_dir("soak-signal");
    let mut soak = Command::new(HILBENCH)
        .args(["soak", "--minutes", "1", "--json", "--out"])
        .arg(&dir)
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    std::thread::sleep(Duration::from_secs(3));
    signal(&soak, libc::SIGTERM);
    let st = wait_bounded(&mut soak, Duration::from_secs(30)).expect("soak stops");
    let out = soak.wait_with_output().unwrap();
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(st.code(), Some(143), "{err}");
    let r: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap_or_else(|e| panic!("{e}: {err}"));
    assert_eq!(r["outcome"], "aborted: stopped", "{r}");
    assert_eq!(r["stopped_by_signal"], libc::SIGTERM, "{r}");
    let ran = r["ran_minutes"].as_f64().unwrap();
    assert!(ran > 0.0 && ran < 0.5, "ran {ran} of 1 min: {r}");
    assert_eq!(r["minutes"], 1.0);
}

/// `run --tui` with stdout not a terminal is refused before anything starts.
#[test]
fn the_dashboard_without_a_terminal_is_refused() {
    let dir = run_dir("tui-no-tty");
    let out = Command::new(HILBENCH).args(["run", "--tui", "--out"]).arg(&dir).output().unwrap();
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(2), "{err}");
    assert!(err.contains("--tui") && err.contains("terminal"), "{err}");
    assert!(out.stdout.is_empty(), "nothing drawn: {:?}", String::from_utf8_lossy(&out.stdout));
    assert!(!dir.join("plant.log").exists(), "nothing started");
}

/// More ticks than the bench counts (T / h past 10^8) is refused naming the field,
/// not run with a tick count that wraps.
#[test]
fn a_trial_too_long_for_its_tick_count_is_refused() {
    let dir = run_dir("too-many-ticks");
    let scenario = dir.join("s.toml");
    std::fs::write(&scenario, "duration_s = 50000.0\n[timing]\ntick_ns = 10000\nsubsteps = 10\n").unwrap();
    let out = Command::new(HILBENCH).args(["sim", "--scenario"]).arg(&scenario).output().unwrap();
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(2), "{err}");
    assert!(err.contains("duration_s") && err.contains("ticks"), "{err}");
}

/// A controller command that names `hilbench` without a path gets this launcher's own
/// (its directory is first on the command's PATH), and closes the loop as in `sim`.
#[test]
fn a_controller_command_finds_this_hilbench_by_name() {
    let args = ["--duration", "1"];
    let cmd = "exec hilbench controller --bench-id $HILBENCH_BENCH_ID --scenario $HILBENCH_SCENARIO --connect $HILBENCH_CONNECT";
    let r = run(
        "bare-hilbench",
        &[&args[..], &["--clock", "lockstep", "--controller-cmd", cmd]].concat(),
        Duration::from_secs(60),
    );
    let s = r.expect_summary();
    assert_eq!(s["outcome"], "complete", "{}", r.stderr);
    assert_same_tracking(&s, &sim(&args), "a controller found on PATH vs sim");
}

/// A role's stderr is bytes: one byte of invalid UTF-8 does not end the launcher's copy
/// (the role would then die of SIGPIPE at its next line); the log keeps what follows.
#[test]
fn invalid_utf8_on_a_roles_stderr_is_logged_not_fatal() {
    let args = ["--duration", "1"];
    let cmd = "printf 'bad \\377 byte\\n' >&2; sleep 0.3; echo after the bad byte >&2; \
               exec hilbench controller --bench-id $HILBENCH_BENCH_ID --scenario $HILBENCH_SCENARIO --connect $HILBENCH_CONNECT";
    let r = run(
        "utf8-stderr",
        &[&args[..], &["--clock", "lockstep", "--controller-cmd", cmd]].concat(),
        Duration::from_secs(60),
    );
    let s = r.expect_summary();
    assert_eq!(s["outcome"], "complete", "{}", r.stderr);
    let log = std::fs::read(r.dir.join("controller.log")).unwrap();
    let text = String::from_utf8_lossy(&log);
    assert!(log.windows(3).any(|w| w == b"\xff b"), "the byte is logged as it came: {text}");
    assert!(text.contains("after the bad byte"), "{text}");
}

/// A controller command that exits at once and leaves a process behind holding its
/// stderr: the launcher does not hang on that stream, and kills what it left.
#[test]
fn a_controller_command_that_leaves_a_process_behind_does_not_hang_the_launcher() {
    let marker = "987.6543";
    let cmd = format!("sleep {marker} & exit 1");
    let start = Instant::now();
    let r = run(
        "left-behind",
        &["--clock", "lockstep", "--duration", "1", "--controller-cmd", &cmd],
        Duration::from_secs(90),
    );
    assert!(r.status.is_some(), "the launcher hung: {}", r.stderr);
    assert!(start.elapsed() < Duration::from_secs(60), "{:?}", start.elapsed());
    assert!(!r.status.unwrap().success(), "{}", r.stderr);
    std::thread::sleep(Duration::from_millis(300));
    let left = processes_with(&[&format!("sleep {marker}")]);
    for (pid, _) in &left {
        // SAFETY: kill(2) on what this test's command started, to leave nothing behind
        unsafe { libc::kill(*pid, libc::SIGKILL) };
    }
    assert!(left.is_empty(), "left running: {left:?}");
}

/// A controller command that exits at once with status 0 (`true`): the launcher says
/// so and ends the run well before the plant's 30-s wait for a controller runs out.
#[test]
fn a_controller_command_that_exits_at_once_is_named() {
    let start = Instant::now();
    let r = run(
        "exits-at-once",
        &["--clock", "lockstep", "--duration", "1", "--controller-cmd", "true"],
        Duration::from_secs(90),
    );
    assert!(start.elapsed() < Duration::from_secs(25), "took {:?}: {}", start.elapsed(), r.stderr);
    assert_eq!(r.status.and_then(|s| s.code()).map(|c| c != 0), Some(true), "{}", r.stderr);
    let said = "hilbench: the controller command exited (status 0) while the trial had not ended (the plant still ran";
    assert!(r.stderr.contains(said), "{}", r.stderr);
}

/// A controller command that fails at once (`exit 2`): the plant and the monitor, waiting
/// for a controller that will not come, are asked to stop (SIGTERM) once the launcher's
/// 5-s wind-down is over, not killed; the run fails saying so and leaves nothing behind.
#[test]
fn a_controller_command_that_fails_at_once_stops_the_others() {
    let start = Instant::now();
    let r = run(
        "fails-at-once",
        &["--clock", "lockstep", "--duration", "1", "--controller-cmd", "exit 2"],
        Duration::from_secs(90),
    );
    assert!(start.elapsed() < Duration::from_secs(25), "took {:?}: {}", start.elapsed(), r.stderr);
    assert_eq!(r.status.and_then(|s| s.code()).map(|c| c != 0), Some(true), "{}", r.stderr);
    assert!(r.stderr.contains("the controller exited with code 2"), "{}", r.stderr);
    for role in ["plant", "monitor"] {
        let said = format!("the {role} did not stop within 5 s after the run's end began; stopped by SIGTERM");
        assert!(r.stderr.contains(&said), "{}", r.stderr);
    }
    assert!(!r.stderr.contains("; killed"), "{}", r.stderr);
    assert_none_left("fails-at-once");
}

/// A plant that never gets its controller gives up (its log says what it waited for),
/// and the monitor's summary says the trial never started, not "plant lost".
#[test]
fn a_plant_that_never_gets_its_controller_is_not_a_plant_lost() {
    let id = "no-controller";
    let dir = run_dir(id);
    let scenario = dir.join("s.toml");
    std::fs::write(&scenario, "clock = \"lockstep\"\nduration_s = 1.0\n").unwrap();
    let (mut plant, plant_ep) = spawn_role("plant", id, &scenario, &[], &["--presence-timeout-s", "2"]);
    let out = dir.join("run");
    let (mut monitor, _) = spawn_role("monitor", id, &scenario, &[plant_ep], &["--out", out.to_str().unwrap()]);
    let p = wait_bounded(&mut plant, Duration::from_secs(30));
    let m = wait_bounded(&mut monitor, Duration::from_secs(30));
    let _ = (plant.kill(), monitor.kill());
    assert_eq!(p.and_then(|s| s.code()), Some(1));
    let mut err = String::new();
    use std::io::Read;
    let _ = plant.stderr.take().unwrap().read_to_string(&mut err);
    assert!(err.contains("waiting for the controller"), "{err}");
    assert_eq!(m.and_then(|s| s.code()), Some(3));
    let summary: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("summary.json")).unwrap()).unwrap();
    assert_eq!(summary["outcome"], "aborted: the plant left before starting the trial");
}

/// SIGKILL of the launcher (no handler runs): a background child of the controller
/// command does not outlive it, nor do the roles.
#[test]
fn nothing_outlives_a_launcher_killed_by_sigkill() {
    let marker = "876.5432";
    let cmd = format!(
        "sleep {marker} & exec hilbench controller --bench-id $HILBENCH_BENCH_ID --scenario $HILBENCH_SCENARIO --connect $HILBENCH_CONNECT"
    );
    let started = start("killed-launcher", &["--clock", "realtime", "--duration", "20", "--controller-cmd", &cmd]);
    let pids: Vec<i32> = started.pids.values().copied().collect();
    std::thread::sleep(Duration::from_millis(1500));
    let sleeping = || -> Vec<(i32, String)> {
        let me = format!("sleep {marker}");
        processes_with(&[&me]).into_iter().filter(|(_, c)| c.trim() == me).collect()
    };
    assert_eq!(sleeping().len(), 1, "the background child runs");
    let Started { mut child, .. } = started;
    let _ = child.kill(); // SIGKILL
    let _ = child.wait();
    // the roles stop on SIGTERM; the guardian SIGKILLs what is left after 10 s
    let deadline = Instant::now() + Duration::from_secs(15);
    let alive = |pid: i32| std::fs::read_to_string(format!("/proc/{pid}/stat")).is_ok_and(|s| !s.contains(") Z "));
    let mut left = sleeping();
    while Instant::now() < deadline && (!left.is_empty() || pids.iter().any(|p| alive(*p))) {
        std::thread::sleep(Duration::from_millis(100));
        left = sleeping();
    }
    for (pid, _) in &left {
        // SAFETY: kill(2) on what this test's command started, to leave nothing behind
        unsafe { libc::kill(*pid, libc::SIGKILL) };
    }
    assert!(left.is_empty(), "left running after the launcher's SIGKILL: {left:?}");
    let roles: Vec<&i32> = pids.iter().filter(|p| alive(**p)).collect();
    assert!(roles.is_empty(), "roles left running: {roles:?}");
}

/// A Zenoh config file that is not JSON5: the error says where (file, line, column),
/// what was expected and the line, not a bare position.
#[test]
fn a_malformed_zenoh_config_is_refused_saying_where() {
    let dir = run_dir("bad-json5");
    let cfg = dir.join("bad.json5");
    std::fs::write(&cfg, "{\n  mode: \"peer\",\n  connect: { endpoints: [ \"tcp/127.0.0.1:1\" },\n}\n").unwrap();
    let out = Command::new(HILBENCH).args(["router", "--zenoh-config"]).arg(&cfg).output().unwrap();
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(2), "{err}");
    assert!(err.contains("bad.json5:3:"), "{err}");
    assert!(err.contains("expected") && err.contains("connect: {"), "{err}");
}

/// A `--foxglove` address that is not one is bad input, found before anything starts.
#[test]
fn a_bad_foxglove_address_is_refused_before_the_run() {
    let dir = run_dir("bad-foxglove");
    let out = Command::new(HILBENCH).args(["run", "--foxglove", "not an address", "--out"]).arg(&dir).output().unwrap();
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(2), "{err}");
    assert!(err.contains("--foxglove"), "{err}");
    assert!(!dir.join("plant.log").exists(), "nothing started");
}

/// A recording whose scenario is out of range (written here with Python's standard MCAP
/// writer) is refused by `replay` naming the field, not re-derived as "complete".
#[test]
fn replay_refuses_a_recorded_scenario_out_of_range() {
    let dir = run_dir("replay-bad-scenario");
    let file = dir.join("run.mcap");
    let script = "import sys, json\n\
        from mcap.writer import Writer\n\
        with open(sys.argv[1], 'wb') as f:\n\
        \x20   w = Writer(f)\n\
        \x20   w.start()\n\
        \x20   s = w.register_schema(name='scenario', encoding='jsonschema', data=b'{}')\n\
        \x20   c = w.register_channel(topic='/scenario', message_encoding='json', schema_id=s)\n\
        \x20   w.add_message(channel_id=c, log_time=0, publish_time=0, data=json.dumps({'toml': 'duration_s = -5.0\\n'}).encode())\n\
        \x20   w.finish()\n";
    let made = Command::new(python()).args(["-c", script]).arg(&file).output().unwrap();
    assert!(made.status.success(), "{}", String::from_utf8_lossy(&made.stderr));
    let out = Command::new(HILBENCH).arg("replay").arg(&file).output().unwrap();
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(2), "{err}");
    assert!(err.contains("duration_s") && err.contains("run.mcap"), "{err}");
}

/// A compute time is drawn like a delay: loss, duplicates or reordering on it would be
/// silently meaningless, so they are refused naming the field.
#[test]
fn loss_on_the_compute_time_is_refused() {
    for spec in ["loss 50%", "delay 1ms duplicate 5%", "reorder 10%"] {
        let out = Command::new(HILBENCH).args(["sim", "--compute-link", spec]).output().unwrap();
        let err = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(2), "{spec}: {err}");
        assert!(err.contains("link.compute.netem") && err.contains("delay words"), "{spec}: {err}");
    }
    let ok = Command::new(HILBENCH).args(["sim", "--compute-link", "delay 1ms 0.5ms"]).output().unwrap();
    assert!(ok.status.success(), "{}", String::from_utf8_lossy(&ok.stderr));
}

/// A partial `[controller.model_error]` means no error in the parameters not given
/// (it was refused naming a field the user never wrote, at the arm's own value).
#[test]
fn a_partial_model_error_table_leaves_the_rest_exact() {
    let dir = run_dir("partial-model-error");
    let partial = dir.join("partial.toml");
    std::fs::write(&partial, "duration_s = 2.0\n[controller.model_error]\nm2_kg = 0.2\n").unwrap();
    let out = Command::new(HILBENCH).args(["sim", "--json", "--scenario"]).arg(&partial).output().unwrap();
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let with: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    let exact = sim(&["--duration", "2"]);
    assert_ne!(with["l2_true_rad_s"], exact["l2_true_rad_s"], "the given error has its effect");
    let unknown = dir.join("unknown.toml");
    std::fs::write(&unknown, "[controller.model_error]\nm3_kg = 0.2\n").unwrap();
    let out = Command::new(HILBENCH).args(["sim", "--scenario"]).arg(&unknown).output().unwrap();
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(2), "{err}");
    assert!(err.contains("m3_kg"), "{err}");
}

/// One deadline rule for the launcher, consistent with what it says: an external
/// controller is given the 120 s the launcher announces, and a lockstep trial its ticks.
#[test]
fn the_launchers_deadline_covers_what_it_promises() {
    use hil_common::waits::EXTERNAL_CONTROLLER_WAIT;
    use hilbench::launch::{ControllerSource, Launch, run_deadline};
    let s = hil_common::scenario::Scenario { duration_s: 2.0, ..Default::default() };
    let mut l = Launch::new(s.clone(), "deadline", std::env::temp_dir());
    l.controller = ControllerSource::External;
    assert!(run_deadline(&l) > EXTERNAL_CONTROLLER_WAIT + Duration::from_secs(6), "{:?}", run_deadline(&l));
    // 10-us ticks in lockstep: 100 000 ticks for a 1-s trial take far longer than 3 T
    let mut fast = s;
    fast.duration_s = 1.0;
    fast.clock = hil_common::scenario::ClockMode::Lockstep;
    fast.timing.tick_ns = 10_000;
    let l = Launch::new(fast, "deadline", std::env::temp_dir());
    assert!(run_deadline(&l) >= Duration::from_secs(200), "{:?}", run_deadline(&l));
}

/// A completed real-time trial whose loop broke (the controller stalled 300 ms) says so
/// plainly: `degraded` names the watchdog and the safe ticks, in the summary and in
/// its text; it still exits 0 (it completed: the summary says how well).
#[test]
fn a_completed_trial_whose_loop_broke_says_it_was_degraded() {
    let run = start("stalled-controller", &["--clock", "realtime", "--duration", "4"]);
    run.wait_ticking();
    std::thread::sleep(Duration::from_millis(1500));
    let ctl = run.pids["controller"];
    // SAFETY: kill(2) on the controller the launcher reported for this test's run
    unsafe { libc::kill(ctl, libc::SIGSTOP) };
    std::thread::sleep(Duration::from_millis(300));
    unsafe { libc::kill(ctl, libc::SIGCONT) };
    let out = run.finish(Duration::from_secs(60));
    let s = out.expect_summary();
    assert_eq!(s["outcome"], "complete", "{}", out.stderr);
    assert!(out.status.is_some_and(|st| st.success()), "{}", out.stderr);
    let degraded: Vec<String> =
        s["degraded"].as_array().expect("a list").iter().map(|v| v.as_str().unwrap().to_owned()).collect();
    assert!(degraded.iter().any(|d| d.contains("watchdog tripped")), "{degraded:?}");
    let text = Command::new(HILBENCH).arg("replay").arg(out.dir.join("run.mcap")).output().unwrap();
    let text = String::from_utf8_lossy(&text.stdout);
    assert!(text.contains("degraded") && text.contains("watchdog tripped"), "{text}");
}

/// A figure that cannot be written (here `errors.png` is a folder; a disk that fills
/// while the figures are drawn is the same) loses that figure, not the summary: it was
/// written first; the monitor exits 1 naming the figure's file.
#[test]
fn a_figure_that_cannot_be_written_does_not_lose_the_summary() {
    let id = "figure-fails";
    let dir = run_dir(id);
    let scenario = dir.join("s.toml");
    std::fs::write(&scenario, "clock = \"lockstep\"\nduration_s = 1.0\n").unwrap();
    let out = dir.join("run");
    std::fs::create_dir_all(out.join("errors.png")).unwrap();
    let (mut plant, plant_ep) = spawn_role("plant", id, &scenario, &[], &[]);
    let (mut controller, ctl_ep) = spawn_role("controller", id, &scenario, std::slice::from_ref(&plant_ep), &[]);
    // the launcher's way: it owns the folder (so the folder's own checks are not in the way)
    let (mut monitor, _) = spawn_role(
        "monitor",
        id,
        &scenario,
        &[plant_ep, ctl_ep],
        &["--out", out.to_str().unwrap(), "--folder-owned-by-launcher"],
    );
    let st = wait_bounded(&mut monitor, Duration::from_secs(60)).expect("the monitor ends");
    let mut err = String::new();
    use std::io::Read;
    monitor.stderr.take().unwrap().read_to_string(&mut err).unwrap();
    for r in [&mut plant, &mut controller] {
        wait_bounded(r, Duration::from_secs(30));
    }
    assert_eq!(st.code(), Some(1), "{err}");
    assert!(err.contains("errors.png"), "the file is named: {err}");
    let s: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("summary.json")).expect("summary.json written"))
            .unwrap();
    assert_eq!(s["outcome"], "complete", "{s}");
}
