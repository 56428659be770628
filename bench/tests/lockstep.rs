//! Lockstep runs of the real processes over real Zenoh reproduce the in-process trial.

mod support;
use std::time::Duration;
use support::*;

const TIMEOUT: Duration = Duration::from_secs(120);

/// For each law, with and without compute time and extra delay ticks, the lockstep
/// summary equals `hilbench sim` bit for bit on the tracking figures.
#[test]
fn lockstep_equals_sim_for_each_law_and_timing() {
    let timings: [&[&str]; 3] =
        [&[], &["--compute-time-us", "700", "--actuation", "on-arrival"], &["--delay-ticks", "2"]];
    for law in ["inverse-dynamics", "pd-compensation", "pd-plus"] {
        for (i, timing) in timings.iter().enumerate() {
            let mut args = vec!["--controller", law, "--duration", "2"];
            args.extend_from_slice(timing);
            let name = format!("ls-eq-{law}-{i}");
            let mut run_args = args.clone();
            run_args.extend(["--clock", "lockstep"]);
            let r = run(&name, &run_args, TIMEOUT);
            assert!(r.status.is_some_and(|s| s.success()), "{name}: {}", r.stderr);
            let live = r.expect_summary();
            assert_eq!(live["outcome"], "complete");
            assert_eq!(live["messages"]["rejected"], 0);
            assert_same_tracking(&live, &sim(&args), &name);
        }
    }
}

/// Lockstep over an impaired network equals the in-process trial of the same seed, and
/// a pure one-tick sensor delay equals `sim --delay-ticks 1`.
#[test]
fn impaired_lockstep_equals_sim() {
    let sensor = "delay 1ms 0.5ms distribution normal loss 2% duplicate 1% reorder 2%";
    let command = "delay 1ms 0.2ms 25% distribution pareto loss gemodel 1% 30%";
    for seed in ["3", "4"] {
        let args = ["--duration", "2", "--seed", seed, "--sensor-link", sensor, "--command-link", command];
        let mut run_args = args.to_vec();
        run_args.extend(["--clock", "lockstep"]);
        let r = run(&format!("ls-impaired-{seed}"), &run_args, TIMEOUT);
        assert!(r.status.is_some_and(|s| s.success()), "{}", r.stderr);
        let live = r.expect_summary();
        let offline = sim(&args);
        assert_same_tracking(&live, &offline, "impaired lockstep");
        assert_eq!(live["link"], offline["link"], "link counters");
        assert_eq!(live["watchdog_trips"], offline["watchdog_trips"]);
    }
    let r =
        run("ls-sensor-tick", &["--clock", "lockstep", "--duration", "2", "--sensor-link", "delay 2500us"], TIMEOUT);
    assert_same_tracking(&r.expect_summary(), &sim(&["--duration", "2", "--delay-ticks", "1"]), "sensor tick");
}

#[test]
fn two_lockstep_runs_are_identical() {
    let args = ["--clock", "lockstep", "--duration", "2", "--seed", "7", "--compute-time-us", "300"];
    let a = run("ls-twice-a", &args, TIMEOUT).expect_summary();
    let b = run("ls-twice-b", &args, TIMEOUT).expect_summary();
    assert_same_tracking(&a, &b, "two lockstep runs");
    assert_eq!(a["watchdog_trips"], b["watchdog_trips"]);
}

/// Two benches on one Zenoh network (a router between them), at once: each summary
/// equals its solo run. Different laws, so that cross-talk would show.
#[test]
fn two_benches_on_one_network_do_not_cross_talk() {
    let router = Router::start("two-benches");
    let cfg = router.config_arg();
    let runs: Vec<_> = [("two-a", "inverse-dynamics"), ("two-b", "pd-plus")]
        .into_iter()
        .map(|(id, law)| {
            let cfg = cfg.clone();
            std::thread::spawn(move || {
                let r = run(
                    id,
                    &["--clock", "lockstep", "--duration", "2", "--controller", law, "--zenoh-config", &cfg],
                    TIMEOUT,
                );
                (law, r)
            })
        })
        .collect();
    let results: Vec<_> = runs.into_iter().map(|h| h.join().expect("run thread")).collect();
    drop(router);
    for (law, r) in results {
        assert!(r.status.is_some_and(|s| s.success()), "{law}: {}", r.stderr);
        let live = r.expect_summary();
        assert_eq!(live["controller"], law);
        assert_eq!(live["messages"]["rejected"], 0, "{law}");
        assert_same_tracking(&live, &sim(&["--controller", law, "--duration", "2"]), law);
    }
}
