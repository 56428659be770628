//! Across hosts on one machine: the plant, the controller and the monitor each in a
//! network namespace of their own, joined by veth pairs to a fourth namespace with the
//! Zenoh router (zenohd when `.ci/run` installed it, else `hilbench router`, the same
//! routing engine). `hilbench coordinate` starts the trials once all three are present.
//!
//! Needs root and iproute2 (CI has both); the test makes its namespaces under names of
//! its own and removes them, whatever happens. A second test coordinates roles started
//! by hand on loopback, without root.

mod support;
use std::path::PathBuf;
use std::process::{Child, Command, Stdio};
use std::time::Duration;
use support::*;

const TIMEOUT: Duration = Duration::from_secs(120);
const ROUTER_PORT: u16 = 7447;

fn ip(args: &[&str]) {
    let out = Command::new("ip").args(args).output().expect("iproute2's ip runs");
    assert!(out.status.success(), "ip {}: {}", args.join(" "), String::from_utf8_lossy(&out.stderr));
}

/// Four namespaces: `router` in the middle, a veth pair to each role's; removed on drop.
struct Hosts {
    router: String,
    roles: Vec<(String, String)>, // (namespace, the router's address seen from it)
}

impl Hosts {
    fn create(tag: &str) -> Hosts {
        let router = format!("hr{tag}");
        let mut hosts = Hosts { router: router.clone(), roles: Vec::new() };
        ip(&["netns", "add", &router]);
        ip(&["-n", &router, "link", "set", "lo", "up"]);
        for (i, role) in ["p", "c", "m"].iter().enumerate() {
            let ns = format!("h{role}{tag}");
            ip(&["netns", "add", &ns]);
            hosts.roles.push((ns.clone(), format!("10.201.{i}.1")));
            let (a, b) = (format!("v{role}r{tag}"), format!("v{role}h{tag}"));
            ip(&["link", "add", &a, "type", "veth", "peer", "name", &b]);
            ip(&["link", "set", &a, "netns", &router]);
            ip(&["link", "set", &b, "netns", &ns]);
            ip(&["-n", &router, "addr", "add", &format!("10.201.{i}.1/24"), "dev", &a]);
            ip(&["-n", &ns, "addr", "add", &format!("10.201.{i}.2/24"), "dev", &b]);
            for (n, dev) in [(&router, &a), (&ns, &b), (&ns, &"lo".to_owned())] {
                ip(&["-n", n, "link", "set", dev, "up"]);
            }
        }
        hosts
    }
}

impl Drop for Hosts {
    fn drop(&mut self) {
        // deleting a namespace deletes its end of each veth pair, and with it the pair
        for ns in self.roles.iter().map(|(n, _)| n).chain(std::iter::once(&self.router)) {
            let _ = Command::new("ip").args(["netns", "del", ns]).status();
        }
    }
}

/// zenohd: HILBENCH_ZENOHD, else the workspace's build of it beside hilbench
/// (tools/zenohd; `cargo test --workspace` builds it), else None.
fn zenohd() -> Option<PathBuf> {
    let beside = std::path::Path::new(HILBENCH).with_file_name("zenohd");
    std::env::var_os("HILBENCH_ZENOHD").map(PathBuf::from).or(Some(beside)).filter(|p| p.exists())
}

fn in_ns(ns: &str, program: &std::path::Path, args: &[&str], log: &std::path::Path) -> Child {
    Command::new("ip")
        .args(["netns", "exec", ns])
        .arg(program)
        .args(args)
        .stdout(Stdio::null())
        .stderr(std::fs::File::create(log).expect("log file"))
        .spawn()
        .expect("ip netns exec starts")
}

struct Killed(Vec<Child>);
impl Drop for Killed {
    fn drop(&mut self) {
        for c in &mut self.0 {
            let _ = c.kill();
            let _ = c.wait();
        }
    }
}

/// One trial with each role in its namespace; the coordinator's summary.
fn trial(hosts: &Hosts, dir: &std::path::Path, id: &str, clock: &str) -> serde_json::Value {
    let scenario = dir.join(format!("{id}.toml"));
    std::fs::write(&scenario, format!("clock = \"{clock}\"\n")).unwrap();
    let client = dir.join("client.json5");
    std::fs::write(&client, "{ mode: \"client\", scouting: { multicast: { enabled: false } } }").unwrap();
    let exe = std::path::Path::new(HILBENCH);
    let mut roles = Killed(Vec::new());
    for ((ns, router_ip), role) in hosts.roles.iter().zip(["plant", "controller", "monitor"]) {
        let connect = format!("tcp/{router_ip}:{ROUTER_PORT}");
        let mut args = vec![role, "--bench-id", id, "--scenario", scenario.to_str().unwrap()];
        args.extend(["--zenoh-config", client.to_str().unwrap(), "--connect", &connect]);
        let out = dir.join(format!("{id}-run"));
        let out = out.to_str().unwrap().to_owned();
        match role {
            "plant" => args.push("--wait-start"),
            "monitor" => args.extend(["--out", &out]),
            _ => {}
        }
        roles.0.push(in_ns(ns, exe, &args, &dir.join(format!("{id}-{role}.log"))));
    }
    let local = format!("tcp/127.0.0.1:{ROUTER_PORT}");
    let co = Command::new("ip")
        .args(["netns", "exec", &hosts.router, HILBENCH, "coordinate", "--json", "--bench-id", id, "--wait-s", "60"])
        .args(["--zenoh-config", client.to_str().unwrap(), "--connect", &local])
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .expect("the coordinator starts");
    let mut co = co;
    let status = wait_bounded(&mut co, TIMEOUT);
    let out = co.wait_with_output().expect("coordinator output");
    let logs: Vec<String> = ["plant", "controller", "monitor"]
        .iter()
        .map(|r| std::fs::read_to_string(dir.join(format!("{id}-{r}.log"))).unwrap_or_default())
        .collect();
    assert!(status.is_some_and(|s| s.success()), "coordinator: {}\n{logs:?}", String::from_utf8_lossy(&out.stderr));
    for c in &mut roles.0 {
        assert!(wait_bounded(c, Duration::from_secs(20)).is_some_and(|s| s.success()), "a role failed: {logs:?}");
    }
    serde_json::from_slice(&out.stdout).expect("the coordinator prints the summary")
}

#[test]
fn roles_in_three_namespaces_through_a_router() {
    // SAFETY: geteuid has no preconditions.
    if unsafe { libc::geteuid() } != 0 {
        // CI runs as root and must run this: there, a skip is a failure
        assert!(std::env::var_os("HILBENCH_REQUIRE_ROOT_TESTS").is_none(), "netns test needs root, and CI requires it");
        // written past the test harness's capture, so that a skip shows in every run
        use std::io::Write;
        let _ = writeln!(
            std::io::stderr(),
            "SKIPPED roles_in_three_namespaces_through_a_router: network namespaces need root"
        );
        return;
    }
    let tag = format!("{}", std::process::id() % 100_000);
    let hosts = Hosts::create(&tag);
    let dir = run_dir("netns");
    let router_cfg = dir.join("router.json5");
    std::fs::write(
        &router_cfg,
        format!(
            "{{ mode: \"router\", listen: {{ endpoints: [\"tcp/0.0.0.0:{ROUTER_PORT}\"] }}, \
             scouting: {{ multicast: {{ enabled: false }} }}, plugins_loading: {{ enabled: false }} }}"
        ),
    )
    .unwrap();
    let (program, args): (PathBuf, Vec<&str>) = match zenohd() {
        Some(z) => (z, vec!["--config", router_cfg.to_str().unwrap()]),
        None => {
            // CI builds the workspace, zenohd with it: there the stock router must be the one
            assert!(
                std::env::var_os("HILBENCH_REQUIRE_ROOT_TESTS").is_none(),
                "no zenohd beside {HILBENCH} (cargo test --workspace builds it) and CI requires the stock router"
            );
            (PathBuf::from(HILBENCH), vec!["router", "--zenoh-config", router_cfg.to_str().unwrap()])
        }
    };
    eprintln!("router in the middle: {}", program.display());
    let _router = Killed(vec![in_ns(&hosts.router, &program, &args, &dir.join("router.log"))]);
    // the roles' client sessions try their router once: it listens before they start
    let (ns, ip) = &hosts.roles[0];
    let probe = format!("exec 3<>/dev/tcp/{ip}/{ROUTER_PORT}");
    let deadline = std::time::Instant::now() + Duration::from_secs(20);
    while !Command::new("ip")
        .args(["netns", "exec", ns, "bash", "-c", &probe])
        .stderr(Stdio::null())
        .status()
        .is_ok_and(|s| s.success())
    {
        assert!(std::time::Instant::now() < deadline, "the router in the middle did not listen within 20 s");
        std::thread::sleep(Duration::from_millis(50));
    }

    let lockstep = trial(&hosts, &dir, "ns-lockstep", "lockstep");
    assert_same_tracking(&lockstep, &sim(&[]), "lockstep across namespaces vs sim");

    let rt = trial(&hosts, &dir, "ns-realtime", "realtime");
    assert_eq!(rt["outcome"], "complete");
    let rtt = &rt["rtt_us"];
    println!("real time across the namespaces: rtt {rtt}, tick jitter {}", rt["tick_jitter_us"]);
    assert!(rtt["p50"].as_f64().unwrap() > 0.0 && rtt["count"].as_u64().unwrap() > 3000, "{rtt}");
    assert_eq!(rt["messages"]["lost"], 0, "{}", rt["messages"]);
    // the run across hosts reruns exactly under the timing its plant recorded
    assert_reruns_exactly(&dir.join("ns-realtime-run"), &rt);
}

/// The same coordination on loopback, without root: three roles started by hand, the
/// plant waiting for the start, `hilbench coordinate` through a `hilbench router`.
#[test]
fn coordinate_runs_roles_started_by_hand() {
    let router = Router::start("coordinate-router");
    let dir = run_dir("coordinate");
    let scenario = dir.join("s.toml");
    std::fs::write(&scenario, "clock = \"lockstep\"\n").unwrap();
    let cfg = router.config_arg();
    let mut roles = Killed(Vec::new());
    for role in ["plant", "controller", "monitor"] {
        let mut args =
            vec![role, "--bench-id", "coord", "--scenario", scenario.to_str().unwrap(), "--zenoh-config", &cfg];
        let out = dir.join("run");
        let out = out.to_str().unwrap().to_owned();
        match role {
            "plant" => args.push("--wait-start"),
            "monitor" => args.extend(["--out", &out]),
            _ => {}
        }
        let log = std::fs::File::create(dir.join(format!("{role}.log"))).unwrap();
        roles.0.push(Command::new(HILBENCH).args(&args).stderr(log).spawn().expect("a role starts"));
    }
    // the roles wait for the start: a lockstep trial would be over in 2 s, but nothing
    // runs before the coordinator asks
    std::thread::sleep(Duration::from_secs(2));
    assert!(!dir.join("run").join("summary.json").exists());
    let mut co = Command::new(HILBENCH)
        .args(["coordinate", "--json", "--bench-id", "coord", "--zenoh-config", &cfg])
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .expect("the coordinator starts");
    let status = wait_bounded(&mut co, TIMEOUT);
    let out = co.wait_with_output().expect("coordinator output");
    assert!(status.is_some_and(|s| s.success()), "{}", String::from_utf8_lossy(&out.stderr));
    let summary: serde_json::Value = serde_json::from_slice(&out.stdout).expect("the coordinator prints the summary");
    assert_same_tracking(&summary, &sim(&[]), "coordinated lockstep vs sim");
    assert!(String::from_utf8_lossy(&out.stderr).contains("all three roles present; started"));
}
