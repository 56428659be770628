//! Real-time runs of the real processes: timing, and a controller killed mid-run.
//! These tests share the machine's two cores: they take a lock so they run one at a time.

mod support;
use std::sync::Mutex;
use std::time::Duration;
use support::*;

static ONE_AT_A_TIME: Mutex<()> = Mutex::new(());

/// Starts a real-time run ([`start`]).
fn start_run(name: &str, extra: &[&str]) -> Started {
    start(name, &[&["--clock", "realtime"], extra].concat())
}

/// A real-time 10-s trial without injected delay tracks like the lockstep run of the
/// same timing: a real round trip always lands after t_k, so with `next-tick` every
/// command acts one tick later, and the lockstep twin has c in (0, h]. On a quiet
/// machine (the plant's canary late on at most 0.1 % of ticks, and no tick of the plant
/// woken later than the watchdog's window) L2 is within 5 % of the
/// twin's and the plant misses few deadlines; on a busy one each stall delays commands
/// and can trip the watchdog, so those two checks say visibly that they were left out
/// and the run's warning names the machine (tested here too).
#[test]
fn realtime_trial_meets_its_deadlines_and_tracks_like_lockstep() {
    tracks_like_lockstep("pd-compensation");
}

/// The same for the other two laws (issue 17: within 5 % for each controller).
#[test]
fn realtime_inverse_dynamics_tracks_like_lockstep() {
    tracks_like_lockstep("inverse-dynamics");
}

#[test]
fn realtime_pd_plus_tracks_like_lockstep() {
    tracks_like_lockstep("pd-plus");
}

fn tracks_like_lockstep(law: &str) {
    let _guard = ONE_AT_A_TIME.lock().unwrap_or_else(|e| e.into_inner());
    let r = run(&format!("rt-10s-{law}"), &["--clock", "realtime", "--controller", law], Duration::from_secs(90));
    assert!(r.status.is_some_and(|s| s.success()), "{}", r.stderr);
    let live = r.expect_summary();
    assert_eq!(live["controller"], law);
    let twin = sim(&["--compute-time-us", "1", "--controller", law]);
    let (l2_rt, l2_ls) = (live["l2_true_rad_s"].as_f64().unwrap(), twin["l2_true_rad_s"].as_f64().unwrap());
    let (misses, canary) =
        (live["deadline_misses"].as_u64().unwrap(), live["platform_late_wakeups"].as_u64().expect("canary counted"));
    let ticks = live["ticks"].as_u64().unwrap();
    println!(
        "realtime {law}: L2 {l2_rt:.6} vs lockstep twin {l2_ls:.6}; rtt {}; jitter {}; misses {misses}; canary {canary}",
        live["rtt_us"], live["tick_jitter_us"]
    );
    assert_eq!(live["outcome"], "complete", "{live}");
    assert_eq!(live["messages"]["lost"], 0, "nothing is lost on loopback: {live}");
    // busy machine or not, the run reruns exactly under its recorded timing
    assert_reruns_exactly(&r.dir, &live);
    let busy = canary as f64 > 1e-3 * ticks as f64;
    assert_eq!(busy, r.stderr.contains("warning: this machine woke"), "the warning goes with the canary: {}", r.stderr);
    if let Some(why) = machine_was_busy(&live) {
        say_not_checked(
            &format!("the real-time trial of {law}"),
            &format!(
                "L2 {l2_rt:.4} against the lockstep twin's {l2_ls:.4}, {misses} deadline misses and tick jitter {}: {why}",
                live["tick_jitter_us"]
            ),
        );
        return;
    }
    // the tick's own lateness, on a machine that did not stall it (a busy one, with other
    // builds beside the test, put the median at 207 us)
    assert!(live["tick_jitter_us"]["p50"].as_f64().unwrap() < 100.0, "{}", live["tick_jitter_us"]);
    assert!((l2_rt - l2_ls).abs() < 0.05 * l2_ls, "{l2_rt} vs {l2_ls}");
    // a quiet machine can still stall a thread once or twice: allow 1 % of ticks
    assert!(misses <= 40, "{misses} deadline misses: {}", live["tick_jitter_us"]);
}

/// SIGKILL the controller mid-run: the plant is safe within W ticks of the last command
/// that took effect, the launcher names the dead process and exits non-zero, and the
/// summary up to the crash is written.
#[test]
fn killed_controller_puts_the_arm_in_the_safe_state() {
    let _guard = ONE_AT_A_TIME.lock().unwrap_or_else(|e| e.into_inner());
    let run = start_run("rt-kill", &[]);
    run.wait_ticking();
    let Started { dir, mut child, mut stderr, pids } = run;
    let pid = pids["controller"];
    std::thread::sleep(Duration::from_millis(2500));
    sigkill(pid);
    let status = wait_bounded(&mut child, Duration::from_secs(30)).expect("launcher ends");
    let mut rest = String::new();
    use std::io::Read;
    stderr.read_to_string(&mut rest).unwrap();
    assert!(!status.success());
    assert!(rest.contains("the controller was killed by signal 9"), "{rest}");
    let summary: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.join("summary.json")).expect("summary written")).unwrap();
    assert_eq!(summary["outcome"], "aborted: controller lost");
    let trip = &summary["first_trip"];
    let trip_tick = trip["tick"].as_u64().expect("tripped");
    let (cmd_tick, effect_tick) = (trip["command_tick"].as_u64().unwrap(), trip["last_effect_tick"].as_u64().unwrap());
    // the last command took effect after its own tick; exactly W ticks later the arm is safe
    let w = hil_common::scenario::DEFAULT_WATCHDOG_TICKS as u64;
    assert!(effect_tick > cmd_tick, "{trip}");
    assert_eq!(trip_tick - effect_tick, w, "{trip}");
    assert!(summary["ticks"].as_u64().unwrap() < 4000 && summary["samples_true"].as_u64().unwrap() > 500);
    assert_reruns_exactly(&dir, &summary);
}

/// 1 ms +- 0.2 ms injected on each link: the measured round trip is the injected one
/// plus the transport.
#[test]
fn injected_delay_adds_to_the_transport() {
    let _guard = ONE_AT_A_TIME.lock().unwrap_or_else(|e| e.into_inner());
    let link = "delay 1ms 0.2ms distribution uniform";
    let r = run(
        "rt-injected",
        &["--clock", "realtime", "--duration", "4", "--sensor-link", link, "--command-link", link],
        Duration::from_secs(60),
    );
    assert!(r.status.is_some_and(|s| s.success()), "{}", r.stderr);
    let live = r.expect_summary();
    let (rtt, inj) = (&live["rtt_us"], &live["injected_us"]);
    let (rtt50, inj50) = (rtt["p50"].as_f64().unwrap(), inj["p50"].as_f64().unwrap());
    println!("injected 2 x (1 ms +- 0.2 ms): round trip {rtt}, injected {inj}, transport p50 {:.0} us", rtt50 - inj50);
    // the sum of two U(0.8, 1.2) ms has median 2 ms
    assert!((inj50 - 2000.0).abs() < 60.0, "{inj}");
    // transport: more than nothing, less than a tick
    assert!(rtt50 - inj50 > 10.0 && rtt50 - inj50 < 2500.0, "{rtt} vs {inj}");
    assert_reruns_exactly(&r.dir, &live);
}

/// SIGKILL the monitor mid-run: the loop goes on, and run.mcap reads back up to its
/// last complete chunk.
#[test]
fn killed_monitor_leaves_a_readable_recording() {
    let _guard = ONE_AT_A_TIME.lock().unwrap_or_else(|e| e.into_inner());
    let Started { dir, mut child, pids, mut stderr } = start_run("rt-kill-monitor", &["--duration", "6"]);
    let pid = pids["monitor"];
    std::thread::sleep(Duration::from_millis(3000));
    sigkill(pid);
    let status = wait_bounded(&mut child, Duration::from_secs(30)).expect("launcher ends");
    assert!(!status.success(), "a dead monitor is a failed run");
    // the plant ran its trial to the end without the monitor, and said nothing of a failure
    let plant_log = std::fs::read_to_string(dir.join("plant.log")).unwrap_or_default();
    assert!(plant_log.trim().is_empty(), "the loop must not fail with the monitor: {plant_log}");
    let mut rest = String::new();
    use std::io::Read;
    stderr.read_to_string(&mut rest).unwrap();
    assert!(rest.contains("the monitor was killed by signal 9"), "{rest}");
    assert!(!rest.contains("the plant"), "only the monitor failed: {rest}");
    let out =
        std::process::Command::new(HILBENCH).args(["replay", "--json"]).arg(dir.join("run.mcap")).output().unwrap();
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    assert!(String::from_utf8_lossy(&out.stderr).contains("last complete chunk"));
    let s: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    let n = s["samples_true"].as_u64().unwrap();
    // about 3 s of 400 Hz were recorded, less what the last chunk held
    assert!((400..1300).contains(&n), "{n} statuses read back");
    assert_eq!(s["messages"]["lost"], 0, "the statuses read back are the first n, in order: {s}");
    // and Python's standard MCAP reader reads it too, as far (a seeking reader: it finds
    // the interim footer, no summary, and reads the chunks from the start)
    let script = "import sys\n\
        from mcap.reader import make_reader\n\
        with open(sys.argv[1], 'rb') as f:\n\
        \x20   r = make_reader(f)\n\
        \x20   assert r.get_summary() is None\n\
        \x20   print(sum(1 for _, c, _ in r.iter_messages() if c.topic == '/plant/status'))\n";
    let py = std::process::Command::new(python()).args(["-c", script]).arg(dir.join("run.mcap")).output().unwrap();
    assert!(py.status.success(), "the standard reader failed: {}", String::from_utf8_lossy(&py.stderr));
    let statuses: u64 = String::from_utf8_lossy(&py.stdout).trim().parse().unwrap();
    assert_eq!(statuses, n, "the standard reader reads the statuses replay reads");
}

/// At 4 kHz the monitor's streams leave in bursts of 10 ticks (the plant's statuses and
/// inputs, the controller's traces): the recording still has every tick's status and
/// trace, the last burst included (4001 ticks: one left over), and the run reruns
/// exactly under its recorded timing.
#[test]
fn a_4_khz_trial_records_every_tick_through_the_bursts() {
    let _guard = ONE_AT_A_TIME.lock().unwrap_or_else(|e| e.into_inner());
    let scenario = run_dir("rt-4khz-scenario").join("4khz.toml");
    std::fs::write(&scenario, "duration_s = 1.0\n[timing]\ntick_ns = 250000\n").unwrap();
    let r = run("rt-4khz", &["--clock", "realtime", "--scenario", scenario.to_str().unwrap()], Duration::from_secs(60));
    assert!(r.status.is_some_and(|s| s.success()), "{}", r.stderr);
    let live = r.expect_summary();
    assert_eq!(live["ticks"], 4000, "{live}");
    assert_eq!(live["outcome"], "complete", "{live}");
    assert_eq!(live["messages"]["lost"], 0, "every status arrived: {live}");
    // every tick's trace reached the monitor: each is one measured sample of L2
    assert_eq!(live["samples_measured"], 4001, "{live}");
    assert_reruns_exactly(&r.dir, &live);
}

/// `perf --rates`: a rung of the ladder measures the TCP floor, raw Zenoh and the bench's
/// loop at that rate, draws the figure, and bad rates are refused.
#[test]
fn the_rate_ladder_measures_each_rate() {
    let _guard = ONE_AT_A_TIME.lock().unwrap_or_else(|e| e.into_inner());
    let dir = run_dir("ladder");
    let out = std::process::Command::new(HILBENCH)
        .args(["perf", "--rates", "1000", "--rate-seconds", "1", "--json", "--out"])
        .arg(&dir)
        .output()
        .unwrap();
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let rungs: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    let r = &rungs[0];
    assert_eq!(r["rate_hz"], 1000);
    assert_eq!(r["ticks"], 1000, "{r}");
    for k in ["tcp_floor_us", "raw_zenoh_us", "bench_us"] {
        let t = &r[k];
        let (p50, p99, p999) = (t["p50"].as_f64().unwrap(), t["p99"].as_f64().unwrap(), t["p999"].as_f64().unwrap());
        assert!(p50 > 0.0 && p50 <= p99 && p99 <= p999, "{k}: {t}");
    }
    let next = r["bench_next_tick"].as_f64().unwrap();
    assert!(next > 0.3 && next <= 1.0, "{r}");
    // where the round trip goes, and what each role's process cost
    // each part measured (the tick's lateness, the trace's compute time) and below the
    // median round trip it is part of; Zenoh's two hops take time
    let parts = &r["parts_p50_us"];
    let p50 = r["bench_us"]["p50"].as_f64().unwrap();
    for k in ["plant_tick", "controller_compute", "transport"] {
        let v = parts[k].as_f64().unwrap();
        assert!(v > 0.0 && v < p50, "{k}: {r}");
    }
    for role in ["plant", "controller", "monitor"] {
        let cpu = r["cpu"][role].as_f64().unwrap();
        assert!(cpu > 0.0 && cpu < 2.0, "{role}: {r}");
    }
    assert!(dir.join("ladder.png").exists() && dir.join("ladder.svg").exists());
    for bad in ["0", "3000", "400,x", "20000"] {
        let out = std::process::Command::new(HILBENCH).args(["perf", "--rates", bad]).output().unwrap();
        assert_eq!(out.status.code(), Some(2), "--rates {bad}: {}", String::from_utf8_lossy(&out.stderr));
    }
}
