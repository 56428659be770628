//! ROS 2 in the loop: a node of rmw_zenoh's wire that is not the bench's code
//! (bench/tests/python/ros2_node.py: Zenoh for Python, rosbags' CDR and RIHS01 type
//! hashes, the paper's PD+ of examples/python) is the controller of a lockstep run through
//! `hilbench bridge --ros2`; a faulty node's commands are counted and the trial is never
//! called complete.

mod support;
use std::process::{Child, Command, Stdio};
use std::sync::Mutex;
use std::time::Duration;
use support::*;

const TIMEOUT: Duration = Duration::from_secs(120);

/// The runs of this file one at a time (each has its own bench id and ports; this keeps
/// the 2-core machine's lockstep runs from starving each other's Python node).
static ONE_AT_A_TIME: Mutex<()> = Mutex::new(());

fn repo() -> std::path::PathBuf {
    std::path::PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("..")
}

/// The ROS 2 node, started and declared ("ready"); its stdin ends it.
fn node(scenario: &std::path::Path, endpoint: &str, args: &[&str], fault: &str) -> (Child, Lines) {
    let mut child = Command::new(python())
        .arg(repo().join("bench/tests/python/ros2_node.py"))
        .arg(endpoint)
        .args(args)
        .env("HILBENCH_SCENARIO", scenario)
        .env("ROS2_NODE_FAULT", fault)
        .env_remove("ROS_DOMAIN_ID")
        .stdin(Stdio::piped())
        .stdout(Stdio::piped())
        .stderr(Stdio::inherit())
        .spawn()
        .expect("the ROS 2 node starts");
    let lines = Lines::of(child.stdout.take().unwrap());
    let first = lines.next_within(Duration::from_secs(60));
    if first.as_deref() != Some("ready") {
        let _ = child.kill();
        let _ = child.wait();
        panic!("the ROS 2 node did not declare itself within 60 s: {first:?}");
    }
    (child, lines)
}

/// Ends the node (its stdin closed) within a bound; what it printed last.
fn end_node(mut child: Child, lines: Lines) -> String {
    drop(child.stdin.take());
    let status = wait_bounded(&mut child, Duration::from_secs(20));
    if status.is_none() {
        let _ = child.kill();
        let _ = child.wait();
        panic!("the ROS 2 node did not end");
    }
    lines.next_within(Duration::from_secs(5)).unwrap_or_default()
}

fn bridge_cmd(endpoint: &str, extra: &str) -> String {
    format!(
        "hilbench bridge --bench-id $HILBENCH_BENCH_ID --scenario $HILBENCH_SCENARIO --connect $HILBENCH_CONNECT --ros2 --ros2-listen {endpoint} {extra}"
    )
}

/// The bridge's report from the controller's log.
fn bridge_report(r: &RunOutput) -> serde_json::Value {
    let log = std::fs::read_to_string(r.dir.join("controller.log")).unwrap();
    let line = log.lines().find_map(|l| l.strip_prefix("hilbench bridge: {")).unwrap_or_else(|| panic!("{log}"));
    serde_json::from_str(&format!("{{{line}")).unwrap()
}

/// The node's PD+ (ros2_control's JointState on /joint_commands, stamped with the
/// sample's time; then a JointGroupEffortController's Float64MultiArray, unstamped) gives
/// the bench's own PD+ result in lockstep, to 1e-9, every sample answered. (When written:
/// the same L2 bit for bit, 0.05240164806258617.)
#[test]
fn a_ros2_node_is_the_controller_of_a_lockstep_run() {
    let _g = ONE_AT_A_TIME.lock().unwrap_or_else(|e| e.into_inner());
    let bench = sim(&["--controller", "pd-plus", "--duration", "2"]);
    for (name, args) in [("joint-commands", &[][..]), ("float64", &["--float64"][..])] {
        let dir = run_dir(&format!("ros2-{name}"));
        let scenario = dir.join("scenario.toml");
        std::fs::write(&scenario, "duration_s = 2.0\nclock = \"lockstep\"\n[controller]\nlaw = \"pd-plus\"\n").unwrap();
        let endpoint = format!("tcp/127.0.0.1:{}", free_port());
        let (child, lines) = node(&scenario, &endpoint, args, "");
        let bridge = bridge_cmd(&endpoint, "");
        let s = scenario.to_str().unwrap();
        let r = run(&format!("ros2-{name}-run"), &["--scenario", s, "--controller-cmd", &bridge], TIMEOUT);
        let said = end_node(child, lines);
        let live = r.expect_summary();
        assert_eq!(live["outcome"], "complete", "{name}: {}", r.stderr);
        let (a, b) = (live["l2_true_rad_s"].as_f64().unwrap(), bench["l2_true_rad_s"].as_f64().unwrap());
        assert!((a - b).abs() <= 1e-9 * b, "{name}: the ROS 2 node's L2 {a} against the bench's {b}");
        // a ROS 2 node sends no controller trace: no measured L2, and said so
        assert!(live["l2_measured_rad_s"].is_null() && live["samples_measured"] == 0, "{name}: {live}");
        let report = bridge_report(&r);
        assert_eq!(report["forwarded"], 801, "{name}: {report}");
        assert_eq!(report["answered"], 801, "{name}: {report}");
        assert!(report.get("rejected").is_none(), "{name}: {report}");
        assert_eq!(said, "answered 801", "{name}: the node saw every sample once");
        println!("ROS 2 node over {name}: L2 {} (bench {}), {report}", live["l2_true_rad_s"], bench["l2_true_rad_s"]);
    }
}

/// A node that sends each stamped answer twice: each duplicate is dropped before the next
/// sample or refused by its stamp during it (counted late), never taken as the next
/// sample's answer, so the result is still the bench's, bit for bit. (An unstamped
/// Float64MultiArray is matched by order alone: a duplicate that arrives after the next
/// sample went out answers it; docs/ros2.md says so.)
#[test]
fn a_duplicate_answer_never_answers_the_next_sample() {
    let _g = ONE_AT_A_TIME.lock().unwrap_or_else(|e| e.into_inner());
    let bench = sim(&["--controller", "pd-plus", "--duration", "2"]);
    let dir = run_dir("ros2-twice");
    let scenario = dir.join("scenario.toml");
    std::fs::write(&scenario, "duration_s = 2.0\nclock = \"lockstep\"\n[controller]\nlaw = \"pd-plus\"\n").unwrap();
    let endpoint = format!("tcp/127.0.0.1:{}", free_port());
    let (child, lines) = node(&scenario, &endpoint, &[], "twice");
    let bridge = bridge_cmd(&endpoint, "");
    let r = run("ros2-twice-run", &["--scenario", scenario.to_str().unwrap(), "--controller-cmd", &bridge], TIMEOUT);
    end_node(child, lines);
    let live = r.expect_summary();
    assert_eq!(live["outcome"], "complete", "{}", r.stderr);
    assert_eq!(live["l2_true_rad_s"], bench["l2_true_rad_s"], "a duplicate answered a later sample");
    let report = bridge_report(&r);
    assert_eq!(report["answered"], 801, "{report}");
    assert!(report["late"].as_u64().unwrap() >= 800, "the duplicates counted late: {report}");
}

/// `run --ros2 --controller-cmd NODE`: the bench starts the bridge as its controller and
/// the bridge the node (with ROS_DOMAIN_ID, RMW_IMPLEMENTATION and ZENOH_CONFIG_OVERRIDE
/// pointing at --ros2-listen), and ends it with the run: no process left behind; run.mcap
/// holds the run as ROS 2 JointStates that ROS 2's tools read; each live JointState's
/// effort is the torque in force at its stamp (the recording's, from the plant's status).
#[test]
fn run_ros2_starts_and_ends_the_node() {
    let _g = ONE_AT_A_TIME.lock().unwrap_or_else(|e| e.into_inner());
    let bench = sim(&["--controller", "pd-plus", "--duration", "2"]);
    let efforts = run_dir("ros2-run-efforts").join("efforts.txt");
    let node = format!(
        "{} {} --float64 --efforts {}",
        python_str(),
        repo().join("bench/tests/python/ros2_node.py").display(),
        efforts.display()
    );
    let endpoint = format!("tcp/127.0.0.1:{}", free_port());
    let args = [
        "--controller",
        "pd-plus",
        "--duration",
        "2",
        "--clock",
        "lockstep",
        "--ros2",
        "--ros2-listen",
        &endpoint,
        "--controller-cmd",
        &node,
    ];
    let r = run("ros2-run", &args, TIMEOUT);
    let live = r.expect_summary();
    assert_eq!(live["outcome"], "complete", "{}", r.stderr);
    let (a, b) = (live["l2_true_rad_s"].as_f64().unwrap(), bench["l2_true_rad_s"].as_f64().unwrap());
    assert!((a - b).abs() <= 1e-9 * b, "the ROS 2 node's L2 {a} against the bench's {b}");
    let log = std::fs::read_to_string(r.dir.join("controller.log")).unwrap();
    assert!(log.contains("ros2_node: answered 801"), "the node ran to the end and was ended: {log}");
    // the recording holds a sensor_msgs/msg/JointState a tick, read by rosbags' CDR
    let check = Command::new(python())
        .arg(repo().join("bench/tests/python/ros2_mcap_check.py"))
        .arg(r.dir.join("run.mcap"))
        .arg("/joint_states")
        .arg(&efforts)
        .output()
        .unwrap();
    assert!(check.status.success(), "{}", String::from_utf8_lossy(&check.stderr));
    let m: serde_json::Value = serde_json::from_slice(&check.stdout).unwrap();
    assert_eq!(m["schema"], "sensor_msgs/msg/JointState", "{m}");
    assert_eq!((&m["schema_encoding"], &m["message_encoding"]), (&"ros2msg".into(), &"cdr".into()), "{m}");
    assert!(m["count"].as_u64().unwrap() >= live["ticks"].as_u64().unwrap(), "one a tick: {m} {live}");
    assert_eq!((m["first_ns"].as_u64(), m["last_ns"].as_u64()), (Some(0), Some(2_000_000_000)), "{m}");
    assert_eq!(m["names"], serde_json::json!(["joint1", "joint2"]), "{m}");
    assert_eq!(m["log_time_matches"], true, "{m}");
    // the node saw every sample's effort, the torque the plant applied at its stamp
    assert_eq!(m["efforts_checked"], 801, "{m}");
    assert_eq!(m["efforts_equal"], true, "live efforts against the recording's: {m}");
    // (zero at t_0 and t_1: the first command acts from t_1 on, the next tick)
    assert_eq!(m["efforts_nonzero"], 799, "efforts are the torques, not zeros: {m}");
    // and the run reruns exactly from its folder (the node's recorded commands)
    assert_reruns_exactly(&r.dir, &live);
    std::thread::sleep(Duration::from_millis(300));
    let left = processes_with(&["ros2_node.py", "--float64"]);
    assert!(left.is_empty(), "processes left behind: {left:?}");
}

/// A node that sends other joint names, a CDR length that lies, the stamp of a tick never
/// sent, another distribution's type hash, or NaN efforts: the messages are refused and
/// counted by kind (the NaN by the plant, as a faulty controller), the arm kept safe, and
/// the trial is never "complete".
#[test]
fn a_faulty_ros2_node_is_counted_and_never_complete() {
    let _g = ONE_AT_A_TIME.lock().unwrap_or_else(|e| e.into_inner());
    for (fault, kind) in [("names", "joints"), ("lie", "cdr"), ("stamp", "stamp"), ("hash", "type hash"), ("nan", "")] {
        let dir = run_dir(&format!("ros2-fault-{fault}"));
        let scenario = dir.join("scenario.toml");
        std::fs::write(&scenario, "duration_s = 1.0\nclock = \"lockstep\"\n[controller]\nlaw = \"pd-plus\"\n").unwrap();
        let endpoint = format!("tcp/127.0.0.1:{}", free_port());
        let (child, lines) = node(&scenario, &endpoint, &[], fault);
        let bridge = bridge_cmd(&endpoint, "--answer-timeout-ms 300");
        let s = scenario.to_str().unwrap();
        let r = run(&format!("ros2-fault-{fault}-run"), &["--scenario", s, "--controller-cmd", &bridge], TIMEOUT);
        end_node(child, lines);
        assert_ne!(r.status.and_then(|s| s.code()), Some(0), "{fault}: {}", r.stderr);
        let live = r.expect_summary();
        let outcome = live["outcome"].as_str().unwrap_or_default();
        assert_ne!(outcome, "complete", "{fault}: {live}");
        let report = bridge_report(&r);
        if kind.is_empty() {
            assert!(outcome.contains("controller"), "{fault}: {outcome}");
            assert!(report.get("rejected").is_none(), "{fault}: the NaN is the plant's to refuse: {report}");
        } else {
            assert!(report["rejected"][kind].as_u64().is_some_and(|n| n >= 1), "{fault}: {report}");
            assert_eq!(report["answered"], 0, "{fault}: {report}");
        }
        println!("ROS 2 node with {fault}: {outcome}; {report}");
    }
}

/// Without a ROS 2 controller the bridge waits a bounded time, then says what is missing
/// (exit 1 from the role, a run that did not start its trial).
#[test]
fn no_ros2_controller_is_named() {
    let _g = ONE_AT_A_TIME.lock().unwrap_or_else(|e| e.into_inner());
    let endpoint = format!("tcp/127.0.0.1:{}", free_port());
    let out = Command::new(HILBENCH)
        .args(["bridge", "--bench-id", "ros2-none", "--scenario"])
        .arg(repo().join("examples/arms/ur5.toml"))
        .args(["--connect", "tcp/127.0.0.1:1", "--ros2", "--ros2-listen", &endpoint, "--ros2-wait-s", "1"])
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(!out.status.success(), "{err}");
    assert!(err.contains("no ROS 2 controller joined") && err.contains("/joint_states"), "{err}");
    let bad = Command::new(HILBENCH)
        .args(["bridge", "--bench-id", "ros2-none", "--scenario"])
        .arg(repo().join("examples/arms/ur5.toml"))
        .args(["--connect", "tcp/127.0.0.1:1", "--ros2", "--ros2-listen", "tcp/nowhere"])
        .output()
        .unwrap();
    assert_eq!(bad.status.code(), Some(2), "{}", String::from_utf8_lossy(&bad.stderr));
    assert!(String::from_utf8_lossy(&bad.stderr).contains("--ros2-listen"));
}

/// A scenario's `[ros2]` section makes `run` a ROS 2 run without `--ros2`: its domain and
/// its topics are the ones the bench speaks (a node on the default topics or domain would
/// never join: the node is told them itself, not by the bench), the recording's
/// JointStates on its topic; under a sensor delay of two ticks each JointState still
/// carries the effort of its own tick; bad values are refused before anything starts,
/// naming the key.
#[test]
fn a_ros2_section_names_the_topics_and_the_domain() {
    let _g = ONE_AT_A_TIME.lock().unwrap_or_else(|e| e.into_inner());
    let dir = run_dir("ros2-section");
    let endpoint = format!("tcp/127.0.0.1:{}", free_port());
    let scenario = dir.join("scenario.toml");
    std::fs::write(
        &scenario,
        format!(
            "duration_s = 2.0\nclock = \"lockstep\"\n[controller]\nlaw = \"pd-plus\"\n[link.sensor]\nnetem = \"delay 5ms\"\n\
             [ros2]\ndomain = 17\nlisten = \"{endpoint}\"\njoint_states_topic = \"/arm/joint_states\"\n\
             effort_commands_topic = \"/arm/effort_controller/commands\"\n"
        ),
    )
    .unwrap();
    // the bench's own PD+ under the same delay (`sim` leaves the section aside)
    let bench = sim(&["--scenario", scenario.to_str().unwrap()]);
    let efforts = dir.join("efforts.txt");
    let node = format!(
        "{} {} --float64 --domain 17 --states-topic /arm/joint_states --commands-topic /arm/effort_controller/commands --efforts {}",
        python_str(),
        repo().join("bench/tests/python/ros2_node.py").display(),
        efforts.display()
    );
    let r = run("ros2-section-run", &["--scenario", scenario.to_str().unwrap(), "--controller-cmd", &node], TIMEOUT);
    let live = r.expect_summary();
    assert_eq!(live["outcome"], "complete", "{}", r.stderr);
    let (a, b) = (live["l2_true_rad_s"].as_f64().unwrap(), bench["l2_true_rad_s"].as_f64().unwrap());
    assert!((a - b).abs() <= 1e-9 * b, "the ROS 2 node's L2 {a} against the bench's {b}");
    let written = std::fs::read_to_string(r.dir.join("scenario.toml")).unwrap();
    assert!(written.contains("domain = 17") && written.contains("/arm/joint_states"), "{written}");
    let check = Command::new(python())
        .arg(repo().join("bench/tests/python/ros2_mcap_check.py"))
        .arg(r.dir.join("run.mcap"))
        .arg("/arm/joint_states")
        .arg(&efforts)
        .output()
        .unwrap();
    let m: serde_json::Value = serde_json::from_slice(&check.stdout).unwrap();
    assert!(m["count"].as_u64().unwrap() >= 800, "the recording on the section's topic: {m}");
    // every sample reached the node two ticks late, each with its own tick's effort
    assert_eq!(m["efforts_checked"], 801, "{m}");
    assert_eq!(m["efforts_equal"], true, "live efforts against the recording's: {m}");
    std::thread::sleep(Duration::from_millis(300));
    let left = processes_with(&["ros2_node.py", "--domain", "17"]);
    assert!(left.is_empty(), "processes left behind: {left:?}");
    for (line, field) in [
        ("joint_states_topic = \"joint_states\"", "ros2.joint_states_topic"),
        ("clock_topic = \"/a//b\"", "ros2.clock_topic"),
        ("joint_commands_topic = \"/joint_states\"", "ros2.joint_commands_topic"),
        ("joint_states_topic = \"/plant/status\"", "ros2.joint_states_topic"),
        ("distro = \"humble\"", "ros2.distro"),
        ("listen = \"tcp/nowhere\"", "ros2.listen"),
        ("topic = \"/x\"", "unknown field `topic`"),
    ] {
        let bad = dir.join("bad.toml");
        std::fs::write(&bad, format!("duration_s = 1.0\n[ros2]\n{line}\n")).unwrap();
        let out = Command::new(HILBENCH).args(["sim", "--scenario"]).arg(&bad).output().unwrap();
        let err = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(2), "{line}: {err}");
        assert!(err.contains(field), "{line}: the error names {field}: {err}");
    }
}

/// `plant --ros2`: the plant process speaks ROS 2 itself (no bridge process), with a
/// monitor started by hand: the node it starts is the controller, the bench's PD+ result
/// to 1e-9, each JointState's effort the torque the recording says was applied, and
/// nothing left behind once the plant has ended.
#[test]
fn the_plant_speaks_ros2_itself() {
    let _g = ONE_AT_A_TIME.lock().unwrap_or_else(|e| e.into_inner());
    let bench = sim(&["--controller", "pd-plus", "--duration", "2"]);
    let id = "ros2-plant";
    let dir = run_dir(id);
    let scenario = dir.join("scenario.toml");
    std::fs::write(&scenario, "duration_s = 2.0\nclock = \"lockstep\"\n[controller]\nlaw = \"pd-plus\"\n").unwrap();
    let endpoint = format!("tcp/127.0.0.1:{}", free_port());
    let efforts = dir.join("efforts.txt");
    let node = format!(
        "{} {} --float64 --states-topic /joint_states --efforts {}",
        python_str(),
        repo().join("bench/tests/python/ros2_node.py").display(),
        efforts.display()
    );
    let ros2 = ["--ros2", "--ros2-listen", &endpoint, "--ros2-node-cmd", &node];
    let (mut plant, plant_ep) = spawn_role("plant", id, &scenario, &[], &ros2);
    let out = dir.join("run");
    let (mut monitor, _) =
        spawn_role("monitor", id, &scenario, &[plant_ep], &["--out", out.to_str().unwrap(), "--ros2-joint-states"]);
    let p = wait_bounded(&mut plant, TIMEOUT);
    let m = wait_bounded(&mut monitor, TIMEOUT);
    let _ = (plant.kill(), monitor.kill());
    let mut err = String::new();
    use std::io::Read;
    let _ = plant.stderr.take().unwrap().read_to_string(&mut err);
    assert_eq!(p.and_then(|s| s.code()), Some(0), "the plant: {err}");
    assert_eq!(m.and_then(|s| s.code()), Some(0), "the monitor");
    let live: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("summary.json")).unwrap()).unwrap();
    assert_eq!(live["outcome"], "complete", "{err}");
    let (a, b) = (live["l2_true_rad_s"].as_f64().unwrap(), bench["l2_true_rad_s"].as_f64().unwrap());
    assert!((a - b).abs() <= 1e-9 * b, "the ROS 2 node's L2 {a} against the bench's {b}");
    assert!(err.contains("\"answered\":801"), "the plant's ROS 2 side answered every sample: {err}");
    let check = Command::new(python())
        .arg(repo().join("bench/tests/python/ros2_mcap_check.py"))
        .arg(out.join("run.mcap"))
        .arg("/joint_states")
        .arg(&efforts)
        .output()
        .unwrap();
    let m: serde_json::Value = serde_json::from_slice(&check.stdout).unwrap();
    assert_eq!((&m["efforts_checked"], &m["efforts_equal"]), (&801.into(), &true.into()), "{m}");
    assert_eq!(m["efforts_nonzero"], 799, "{m}");
    std::thread::sleep(Duration::from_millis(300));
    let left = processes_with(&["ros2_node.py", &efforts.display().to_string()]);
    assert!(left.is_empty(), "processes left behind: {left:?}");
}

/// `plant --ros2` ends with its ROS 2 side: no node within `--ros2-wait-s` ends the plant
/// then (not at its presence timeout), a bad `--ros2-listen` at once (exit 2, named), and
/// SIGINT while it waits for the node ends the plant (128 + 2) and the node's whole
/// process group.
#[test]
fn a_plant_ends_with_its_ros2_side() {
    let _g = ONE_AT_A_TIME.lock().unwrap_or_else(|e| e.into_inner());
    let dir = run_dir("ros2-plant-ends");
    let scenario = dir.join("scenario.toml");
    std::fs::write(&scenario, "duration_s = 1.0\nclock = \"lockstep\"\n").unwrap();
    let plant = |extra: &[&str]| {
        let mut c = Command::new(HILBENCH);
        c.args(["plant", "--bench-id", "ros2-plant-ends", "--scenario"]).arg(&scenario);
        c.args(["--listen", "tcp/127.0.0.1:0", "--ros2"]).args(extra).stdout(Stdio::null()).stderr(Stdio::piped());
        c
    };
    let endpoint = format!("tcp/127.0.0.1:{}", free_port());
    let started = std::time::Instant::now();
    let out = plant(&["--ros2-listen", &endpoint, "--ros2-wait-s", "1"]).output().unwrap();
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(1), "{err}");
    assert!(err.contains("no ROS 2 controller joined"), "{err}");
    assert!(started.elapsed() < Duration::from_secs(15), "ended with its side, not its presence timeout: {err}");
    let started = std::time::Instant::now();
    let out = plant(&["--ros2-listen", "tcp/nowhere"]).output().unwrap();
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(2), "{err}");
    assert!(err.contains("--ros2-listen") && started.elapsed() < Duration::from_secs(5), "{err}");
    // a node whose shell started a child of its own, never joining
    let marker = "1234.5678";
    let mut child =
        plant(&["--ros2-listen", &endpoint, "--ros2-node-cmd", &format!("sleep {marker} & wait")]).spawn().unwrap();
    // the sleep itself (the plant's own command line and the node's shell name it too: a
    // match on them sent the SIGINT before the plant had its handlers, killing it)
    let sleeping = || {
        let found = processes_with(&["sleep", marker]);
        found.into_iter().filter(|(_, cmd)| cmd.starts_with("sleep ")).collect::<Vec<_>>()
    };
    let until = std::time::Instant::now() + Duration::from_secs(10);
    while sleeping().is_empty() && std::time::Instant::now() < until {
        std::thread::sleep(Duration::from_millis(50));
    }
    assert!(!sleeping().is_empty(), "the node started");
    unsafe { libc::kill(child.id() as i32, libc::SIGINT) };
    let stopped = std::time::Instant::now();
    // bounded: the plant's end waits for its side (at most 10 s) and ends its nodes (3 s
    // each), with this suite's other tests starting processes beside it
    let st = wait_bounded(&mut child, Duration::from_secs(30));
    let _ = child.kill();
    let mut err = String::new();
    if let Some(mut e) = child.stderr.take() {
        let _ = std::io::Read::read_to_string(&mut e, &mut err);
    }
    assert_eq!(st.and_then(|s| s.code()), Some(130), "128 + SIGINT, after {:?}: {err}", stopped.elapsed());
    std::thread::sleep(Duration::from_millis(300));
    assert!(sleeping().is_empty(), "the node's group outlived the plant: {:?}", sleeping());
}
