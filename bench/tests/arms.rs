//! Your arm on the bench: a 7-joint Panda from its URDF through the three laws, in
//! process, in lockstep over Zenoh and in real time at 1 kHz; a 6-joint UR5; the
//! paper's arm selected by name unchanged; wrong per-joint values refused.

mod support;
use std::process::Command;
use std::time::Duration;
use support::*;

const TIMEOUT: Duration = Duration::from_secs(120);

/// The real-time trial runs alone: the others of this file would load the machine.
static ONE_AT_A_TIME: std::sync::Mutex<()> = std::sync::Mutex::new(());

fn alone() -> std::sync::MutexGuard<'static, ()> {
    ONE_AT_A_TIME.lock().unwrap_or_else(|e| e.into_inner())
}

fn repo() -> std::path::PathBuf {
    std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("..")
}

fn example(file: &str) -> String {
    format!("{}/../examples/arms/{file}", env!("CARGO_MANIFEST_DIR"))
}

fn f64s(v: &serde_json::Value) -> Vec<f64> {
    v.as_array().unwrap_or_else(|| panic!("not an array: {v}")).iter().map(|x| x.as_f64().unwrap()).collect()
}

/// The tracking of one trial of the Panda with `law`: complete, 7 joints in every
/// per-joint figure, no saturation. Inverse dynamics (the example's law): joints 1-6
/// within 10 % of each joint's peak velocity. Joint 7, the flange, moves 0.01 kg m^2
/// against 0.25 N m of Coulomb friction (Gaz et al.) that none of the paper's laws
/// models: it peaks near 20 % at each reversal, held to 30 %. The PD laws, whose default
/// Kv the Panda's coupling scales down (docs/arms.md), are held to a stable loop: every
/// joint within 90 % of its peak (PD+'s flange near 83 % at the example's start, the
/// elbow bent into its range).
fn assert_tracks(s: &serde_json::Value, law: &str, what: &str) {
    assert_eq!(s["outcome"], "complete", "{what}: {s}");
    let max_err = f64s(&s["max_abs_error_true_rad_s"]);
    let pct = f64s(&s["max_error_pct"]);
    assert_eq!((max_err.len(), pct.len()), (7, 7), "{what}: one figure per joint: {s}");
    assert!(f64s(&s["saturated_ticks"]).iter().all(|n| *n == 0.0), "{what}: {s}");
    let l2 = s["l2_true_rad_s"].as_f64().unwrap();
    if law == "inverse-dynamics" {
        assert!(pct[..6].iter().all(|p| *p < 10.0) && pct[6] < 30.0, "{what}: max error {pct:?} % of each peak");
        assert!(l2 > 0.0 && l2 < 0.05, "{what}: L2 {l2}");
    } else {
        assert!(pct.iter().all(|p| *p < 90.0), "{what}: max error {pct:?} % of each peak");
        assert!(l2 > 0.0 && l2 < 0.2, "{what}: L2 {l2}");
    }
}

/// The Panda of examples/arms/panda.toml (1 kHz, 2 s) with each law: in process, and in
/// lockstep over Zenoh with the same figures bit for bit.
#[test]
fn a_panda_tracks_with_each_law_in_process_and_in_lockstep() {
    let _alone = alone();
    let panda = example("panda.toml");
    for law in ["inverse-dynamics", "pd-compensation", "pd-plus"] {
        let args = ["--scenario", panda.as_str(), "--controller", law];
        let offline = sim(&args);
        assert_tracks(&offline, law, &format!("sim {law}"));
        assert_eq!(offline["ticks"], 2000, "1 kHz for 2 s");
        let mut run_args = args.to_vec();
        run_args.extend(["--clock", "lockstep"]);
        let name = format!("arm-panda-ls-{law}");
        let r = run(&name, &run_args, TIMEOUT);
        assert!(r.status.is_some_and(|s| s.success()), "{name}: {}", r.stderr);
        let live = r.expect_summary();
        assert_eq!(live["messages"]["rejected"], 0, "{live}");
        assert_same_tracking(&live, &offline, &name);
        if law == "inverse-dynamics" {
            // the run folder's Foxglove layout plots all seven joints, and every path of it
            // addresses the recording's schemas
            let layout = r.dir.join("foxglove-layout.json");
            let text = std::fs::read_to_string(&layout).expect("the monitor wrote the layout");
            assert!(text.contains("error_true_rad_s[6]") && !text.contains("error_true_rad_s[7]"), "{text}");
            let out = Command::new(python())
                .arg(repo().join("bench/tests/python/foxglove_check.py"))
                .args(["check", r.dir.join("run.mcap").to_str().unwrap(), layout.to_str().unwrap()])
                .output()
                .expect("the tests' Python runs");
            assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
        }
        println!("panda {law}: L2 {} rad/s, max error {} %", live["l2_true_rad_s"], live["max_error_pct"]);
    }
}

/// The Panda in real time at 1 kHz: complete, every tick recorded, the run reruns
/// exactly; on a machine that is not busy, a stable loop that tracks, at least 99 % of
/// the commands act at their next tick and L2 is within 10 % of its lockstep twin's
/// (commands a tick late).
#[test]
fn a_panda_runs_in_real_time_at_1_khz() {
    let _alone = alone();
    let panda = example("panda.toml");
    let r = run("arm-panda-rt", &["--scenario", &panda, "--clock", "realtime"], TIMEOUT);
    assert!(r.status.is_some_and(|s| s.success()), "{}", r.stderr);
    let live = r.expect_summary();
    assert_eq!(live["outcome"], "complete", "{live}");
    assert_eq!(live["samples_true"], 2001, "every status of the 2001 ticks: {live}");
    assert_reruns_exactly(&r.dir, &live);
    let ticks = live["ticks"].as_f64().unwrap();
    let late = live["link"]["commands_late"].as_f64().unwrap();
    let canary = live["platform_late_wakeups"].as_f64().unwrap();
    let twin = sim(&["--scenario", &panda, "--compute-time-us", "1"]);
    let (l2_rt, l2_twin) = (live["l2_true_rad_s"].as_f64().unwrap(), twin["l2_true_rad_s"].as_f64().unwrap());
    println!("panda at 1 kHz: L2 {l2_rt} (twin {l2_twin}), {late} late commands of {ticks}, canary {canary}");
    if let Some(why) = machine_was_busy(&live) {
        say_not_checked(
            "the Panda at 1 kHz",
            &format!("{late} late commands, L2 {l2_rt:.4} against the twin's {l2_twin:.4}: {why}"),
        );
        return;
    }
    // the tracking thresholds of a trial in time are lockstep's; here, a stable loop (a
    // busy machine's stall trips the watchdog, and the arm's safe state is not tracking)
    assert_tracks(&live, "pd-plus", "real time");
    // issue 25's ">= 99 % on time" is for 10-s runs (BENCHMARKS.md: 99.0-99.5 %); in this
    // 2-s run the first ticks' warm-up weighs five times as much (22 of 2000 seen in CI
    // with a quiet canary): 2 % here
    assert!(late <= 0.02 * ticks, "{late} of {ticks} commands late");
    assert!((l2_rt - l2_twin).abs() < 0.1 * l2_twin, "L2 {l2_rt} against the twin's {l2_twin}");
}

/// `hilbench analyze` on the UR5 (six joints; under inverse dynamics at rest six
/// identical decoupled loops, whose eigenvalues once stalled the iteration: NaN, then an
/// analysis that never ended): every law's figures are finite, in seconds, and each
/// predicted whole-tick margin m is the measured onset: `sim` with m ticks of delay
/// keeps every motor out of saturation, and with m + 1 a motor saturates. Where the
/// predicted boundary lies within 2 % of a tick below (m + 1) h, the loop at m + 1 ticks
/// is barely unstable (rho - 1 near 2e-4 a tick: e^0.4 over the 2-s trial), which the arm's
/// friction can hold: then the onset must come by m + 2.
#[test]
fn analyze_predicts_the_ur5_margins_that_sim_measures() {
    let _alone = alone();
    let (ur5, urdf) = (example("ur5.toml"), example("ur5.urdf"));
    // the example, and the URDF's default trial (whose inverse-dynamics loop, six copies of
    // one coupled at 1e-9 by rounding, stalled nalgebra's Schur iteration: "could not be
    // computed" until the EISPACK hqr fallback)
    margins_are_the_measured_onsets(&["--scenario", &ur5]);
    margins_are_the_measured_onsets(&["--arm", &urdf, "--duration", "2"]);
}

fn margins_are_the_measured_onsets(scenario: &[&str]) {
    let mut child = Command::new(HILBENCH)
        .args(["analyze", "--json"])
        .args(scenario)
        .stdout(std::process::Stdio::piped())
        .stderr(std::process::Stdio::piped())
        .spawn()
        .unwrap();
    let mut stdout = child.stdout.take().unwrap();
    let reader = std::thread::spawn(move || {
        let mut v = Vec::new();
        std::io::Read::read_to_end(&mut stdout, &mut v).map(|_| v)
    });
    let st = wait_bounded(&mut child, Duration::from_secs(120)).expect("analyze of the UR5 ends");
    assert!(st.success(), "analyze failed");
    let a: serde_json::Value = serde_json::from_slice(&reader.join().unwrap().unwrap()).expect("analyze prints JSON");
    let laws = a["laws"].as_array().expect("laws");
    assert_eq!(laws.len(), 3, "{a}");
    let h_ms = a["h_ms"].as_f64().unwrap();
    let saturated = |v: &serde_json::Value| f64s(&v["saturated_ticks"]).iter().any(|n| *n > 0.0);
    for l in laws {
        let law = l["law"].as_str().unwrap();
        let rates = f64s(&l["loop_rates_per_s"]);
        assert_eq!(rates.len(), 6, "one rate per joint: {l}");
        assert!(rates.iter().all(|r| r.is_finite() && *r > 0.0), "{law}: {rates:?}");
        assert!(l["rho_nominal"].as_f64().is_some_and(|r| r < 1.0), "{law}: {l}");
        let m =
            l["delay_margin_ticks"].as_u64().unwrap_or_else(|| panic!("{scenario:?} {law}: a whole-tick margin: {l}"));
        let with = |ticks: u64| {
            let ticks = ticks.to_string();
            sim(&[scenario, &["--controller", law, "--delay-ticks", &ticks]].concat())
        };
        let at = with(m);
        assert_eq!(at["outcome"], "complete", "{law}: {at}");
        assert!(!saturated(&at), "{law}: {m} ticks predicted stable: {at}");
        // no boundary: stable over the whole range analysed (10 ms), m its last tick
        let Some(boundary) = l["boundary_ms"].as_f64() else {
            assert!(l["unstable_ticks"].is_null() && (m as f64 + 1.0) * h_ms > 10.0 - 1e-9, "{law}: {l}");
            println!("ur5 {scenario:?} {law}: stable to 10 ms, {m} ticks measured");
            continue;
        };
        let marginal = (m + 1) as f64 * h_ms - boundary < 0.02 * h_ms;
        let lost = saturated(&with(m + 1)) || (marginal && saturated(&with(m + 2)));
        assert!(
            lost,
            "{scenario:?} {law}: {} ticks predicted unstable (boundary {boundary} ms), no motor saturated",
            m + 1
        );
        println!(
            "ur5 {scenario:?} {law}: margin {m} ticks, boundary {boundary:.3} ms{}",
            if marginal { " (marginal)" } else { "" }
        );
    }
}

/// An independent controller of the Panda, written from the docs with Pinocchio's RNEA
/// (bench/tests/python/pinocchio_id.py), through the Python client's n-joint frames: in
/// lockstep it tracks as the bench's own inverse dynamics does (the same law, gains and
/// motion; another RNEA's rounding: L2 agreed to 1e-11 relative when written, the bound
/// is 1e-6).
#[test]
fn a_pinocchio_controller_of_the_panda_tracks_as_the_bench_does() {
    let _alone = alone();
    let panda = example("panda.toml");
    let cmd = format!("{} {}", python().display(), repo().join("bench/tests/python/pinocchio_id.py").display());
    let args = ["--scenario", panda.as_str(), "--controller", "inverse-dynamics"];
    let r = run("arm-panda-pin", &[&args[..], &["--clock", "lockstep", "--controller-cmd", &cmd]].concat(), TIMEOUT);
    assert!(r.status.is_some_and(|s| s.success()), "{}", r.stderr);
    let live = r.expect_summary();
    let bench = sim(&args);
    assert_eq!(live["messages"]["rejected"], 0, "{live}");
    assert_eq!(live["samples_measured"], 2001, "a 7-joint trace for every sample: {live}");
    assert_tracks(&live, "inverse-dynamics", "the Pinocchio controller");
    for k in ["l2_true_rad_s", "l2_measured_rad_s"] {
        let (a, b) = (live[k].as_f64().unwrap(), bench[k].as_f64().unwrap());
        println!("{k}: Pinocchio controller {a}, the bench's {b}");
        assert!((a - b).abs() <= 1e-6 * b, "{k}: {a} against the bench's {b}");
    }
}

/// The recording keeps the arm's URDF: a run reruns exactly after its URDF file is gone
/// (or changed), from the text it was run with.
#[test]
fn a_run_reruns_exactly_after_its_urdf_is_gone() {
    let _alone = alone();
    let dir = run_dir("arm-urdf-kept-files");
    let urdf = dir.join("my-arm.urdf");
    std::fs::copy(example("ur5.urdf"), &urdf).unwrap();
    let scenario = dir.join("my-arm.toml");
    std::fs::write(
        &scenario,
        "duration_s = 1.0\n[arm]\nurdf = \"my-arm.urdf\"\n[timing]\ntick_ns = 1000000\nsubsteps = 2\n",
    )
    .unwrap();
    let r = run("arm-urdf-kept", &["--scenario", scenario.to_str().unwrap(), "--clock", "lockstep"], TIMEOUT);
    assert!(r.status.is_some_and(|s| s.success()), "{}", r.stderr);
    let live = r.expect_summary();
    std::fs::write(&urdf, "<robot name=\"changed\"/>").unwrap();
    assert_reruns_exactly(&r.dir, &live);
    std::fs::remove_file(&urdf).unwrap();
    assert_reruns_exactly(&r.dir, &live);
    // from memory: the recorded text is parsed, no file is written for it anywhere
    let tmp = dir.join("tmp");
    std::fs::create_dir_all(&tmp).unwrap();
    let out = Command::new(HILBENCH).args(["rerun", "--json"]).arg(&r.dir).env("TMPDIR", &tmp).output().unwrap();
    assert_eq!(out.status.code(), Some(0), "{}", String::from_utf8_lossy(&out.stderr));
    let left: Vec<_> = std::fs::read_dir(&tmp).unwrap().flatten().map(|e| e.file_name()).collect();
    assert!(left.is_empty(), "rerun wrote {left:?} into the temporary folder");
    // another controller from a scenario file: its per-joint gains are checked against the
    // run's arm (six joints), not against the arm that file alone would give (the paper's)
    let rerun_with = |kv: &str| {
        let f = dir.join(format!("gains-{}.toml", kv.len()));
        std::fs::write(&f, format!("[controller]\nlaw = \"pd-plus\"\nkv = [{kv}]\nki = [{kv}]\n")).unwrap();
        Command::new(HILBENCH)
            .arg("rerun")
            .arg(&r.dir)
            .args(["--scenario", f.to_str().unwrap(), "--json"])
            .output()
            .unwrap()
    };
    let six = rerun_with("20, 20, 20, 5, 5, 5");
    assert!(six.status.code().is_some_and(|c| c != 2), "{}", String::from_utf8_lossy(&six.stderr));
    let two = rerun_with("20, 20");
    let err = String::from_utf8_lossy(&two.stderr);
    assert_eq!(two.status.code(), Some(2), "{err}");
    assert!(err.contains("controller.kv") && err.contains("expected 6"), "{err}");
    // the recording's URDF text edited (a mass changed): not reproduced, exit 3, and the
    // message names the arm as a possible cause, not only "another controller"
    let edited = dir.join("edited");
    std::fs::create_dir_all(&edited).unwrap();
    let code = "import json, sys\nfrom mcap.reader import make_reader\nfrom mcap.writer import Writer\n\
        src, dst = sys.argv[1], sys.argv[2]\n\
        with open(src, 'rb') as f, open(dst, 'wb') as o:\n\
        \x20   w = Writer(o); w.start(profile='hilbench'); ids = {}; sch = {}\n\
        \x20   for s, c, m in make_reader(f).iter_messages():\n\
        \x20       data = m.data\n\
        \x20       if c.topic == '/scenario':\n\
        \x20           d = json.loads(data); d['urdf'] = d['urdf'].replace('<mass value=\"', '<mass value=\"1', 1); data = json.dumps(d).encode()\n\
        \x20       if s.id not in sch: sch[s.id] = w.register_schema(s.name, s.encoding, s.data)\n\
        \x20       if c.id not in ids: ids[c.id] = w.register_channel(c.topic, c.message_encoding, sch[s.id])\n\
        \x20       w.add_message(ids[c.id], m.log_time, data, m.publish_time)\n\
        \x20   w.finish()";
    let out = Command::new(python())
        .args(["-c", code])
        .arg(r.dir.join("run.mcap"))
        .arg(edited.join("run.mcap"))
        .output()
        .unwrap();
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    std::fs::copy(r.dir.join("summary.json"), edited.join("summary.json")).unwrap();
    let out = Command::new(HILBENCH).arg("rerun").arg(&edited).output().unwrap();
    let text = String::from_utf8_lossy(&out.stdout);
    assert_eq!(out.status.code(), Some(3), "{text}\n{}", String::from_utf8_lossy(&out.stderr));
    assert!(text.contains("NOT reproduced") && text.contains("its arm"), "{text}");
}

/// A 6-joint UR5 from the command line (`--arm`), and the paper's arm by name: the
/// latter is today's default bit for bit.
#[test]
fn any_arm_by_flag_and_the_paper_arm_by_name() {
    let _alone = alone();
    let ur5 = sim(&["--arm", &example("ur5.urdf"), "--duration", "1"]);
    assert_eq!(ur5["outcome"], "complete", "{ur5}");
    assert_eq!(f64s(&ur5["max_abs_error_true_rad_s"]).len(), 6);
    assert_same_tracking(&sim(&["--arm", "paper"]), &sim(&[]), "--arm paper");
}

fn refused(args: &[&str]) -> String {
    let out = Command::new(HILBENCH).arg("sim").args(args).output().expect("hilbench runs");
    assert_eq!(out.status.code(), Some(2), "{args:?}: {}", String::from_utf8_lossy(&out.stdout));
    String::from_utf8_lossy(&out.stderr).into_owned()
}

/// Per-joint values of the wrong count, a motion beyond a joint's velocity limit, a start
/// or a motion beyond a joint's position limits, the paper's motion or parameters on a
/// URDF arm: exit 2, naming the field.
#[test]
fn wrong_per_joint_values_are_refused_naming_the_field() {
    let _alone = alone();
    let panda = example("panda.urdf");
    let e = refused(&["--arm", &panda, "--coulomb", "1,2"]);
    assert!(e.contains("friction.coulomb_nm") && e.contains("expected 7 values"), "{e}");
    let dir = run_dir("arm-bad-scenarios");
    for (text, field) in [
        ("[motion]\namplitude_rad_s = [9, 0, 0, 0, 0, 0, 0]\n", "motion.amplitude_rad_s[0]"),
        ("[motion]\nkind = \"eq21\"\n", "motion.kind"),
        ("[controller]\nkv = [1.0, 2.0]\n", "controller.kv"),
        // the Panda's joint 4 lives in [-3.0718, -0.0698] rad: not at 0
        ("[initial]\nq_rad = [0, 0, 0, 0, 0, 0, 0]\n", "initial.q_rad[3]"),
        // from -0.1 its default sinusoid sweeps up to 0.25 rad
        ("[initial]\nq_rad = [0, 0, 0, -0.1, 0, 0, 0]\n", "motion.amplitude_rad_s[3]"),
    ] {
        let file = dir.join("s.toml");
        std::fs::write(&file, format!("[arm]\nurdf = \"{panda}\"\n{text}")).unwrap();
        let e = refused(&["--scenario", file.to_str().unwrap()]);
        assert!(e.contains(field), "{field}: {e}");
    }
    let file = dir.join("p.toml");
    std::fs::write(&file, format!("[arm]\nurdf = \"{panda}\"\nm1_kg = 3.0\n")).unwrap();
    let e = refused(&["--scenario", file.to_str().unwrap()]);
    assert!(e.contains("arm.m1_kg") && e.contains("paper's arm"), "{e}");
}

/// `hilbench analyze` on the Panda: the linearised 7-joint loop of each law, one rate per
/// joint and the worst configuration of all seven; the example's own law's velocity loop
/// is stable, and each law's predicted whole-tick margin m holds and is the measured onset
/// or a tick short of it: `sim` with m ticks of delay keeps tracking (no saturation, L2
/// under 5x that of no delay), and with m + 1 loses it (a motor saturates or L2 reaches
/// 5x) for inverse dynamics and PD with compensation, with m + 1 or m + 2 for PD+ (at
/// m + 1 its linear loop grows slowly and the arm's Coulomb friction holds it for the
/// trial's 2 s: docs/arms.md).
#[test]
fn analyze_predicts_the_panda_margins_that_sim_measures() {
    let _alone = alone();
    let panda = example("panda.toml");
    let out = Command::new(HILBENCH).args(["analyze", "--json", "--scenario", &panda]).output().unwrap();
    assert!(out.status.success(), "analyze: {}", String::from_utf8_lossy(&out.stderr));
    let a: serde_json::Value = serde_json::from_slice(&out.stdout).expect("analyze prints JSON");
    let laws = a["laws"].as_array().expect("laws");
    assert_eq!(laws.len(), 3, "{a}");
    assert_eq!(a["law"], "inverse-dynamics");
    let rates = f64s(&laws[0]["loop_rates_per_s"]);
    assert!(rates.iter().all(|r| *r > 0.0), "the own law's velocity loop is stable: {rates:?}");
    let saturated = |v: &serde_json::Value| f64s(&v["saturated_ticks"]).iter().any(|n| *n > 0.0);
    let l2 = |v: &serde_json::Value| v["l2_true_rad_s"].as_f64().unwrap();
    for l in laws {
        let law = l["law"].as_str().unwrap();
        let rates = f64s(&l["loop_rates_per_s"]);
        assert_eq!(rates.len(), 7, "one rate per joint: {l}");
        assert!(rates.iter().all(|r| r.is_finite()), "{l}");
        assert_eq!(f64s(&l["worst_q_rad"]).len(), 7, "{l}");
        let m = l["delay_margin_ticks"].as_u64().unwrap_or_else(|| panic!("{law}: a whole-tick margin: {l}"));
        let with = |ticks: u64| sim(&["--scenario", &panda, "--controller", law, "--delay-ticks", &ticks.to_string()]);
        let (base, at, past) = (l2(&with(0)), with(m), with(m + 1));
        assert_eq!(at["outcome"], "complete", "{law}: {at}");
        assert!(
            !saturated(&at) && l2(&at) < 5.0 * base,
            "{law}: {m} ticks predicted stable: L2 {} (base {base})",
            l2(&at)
        );
        let lost = |v: &serde_json::Value| saturated(v) || l2(v) >= 5.0 * base;
        let onset = if lost(&past) { m + 1 } else { m + 2 };
        assert!(
            lost(&past) || (law == "pd-plus" && lost(&with(m + 2))),
            "{law}: {} ticks predicted unstable: L2 {} (base {base})",
            m + 1,
            l2(&past)
        );
        println!("panda {law}: margin {m} ticks, onset at {onset}");
    }
}

/// `hilbench sim` of a URDF written into its own folder, with `toml` as the scenario's
/// other sections: (exit code, summary JSON or Null, stderr).
fn sim_urdf(name: &str, urdf: &str, toml: &str, extra: &[&str]) -> (Option<i32>, serde_json::Value, String) {
    let dir = run_dir(name);
    let path = dir.join("arm.urdf");
    std::fs::write(&path, urdf).unwrap();
    let scenario = dir.join("s.toml");
    std::fs::write(&scenario, format!("[arm]\nurdf = {:?}\n{toml}", path.to_str().unwrap())).unwrap();
    sim_scenario(&scenario, extra)
}

fn sim_scenario(scenario: &std::path::Path, extra: &[&str]) -> (Option<i32>, serde_json::Value, String) {
    let duration: &[&str] = if extra.contains(&"--duration") { &[] } else { &["--duration", "2"] };
    let out = Command::new(HILBENCH)
        .args(["sim", "--json", "--scenario"])
        .arg(scenario)
        .args(duration)
        .args(extra)
        .output()
        .unwrap();
    let j = serde_json::from_slice(&out.stdout).unwrap_or(serde_json::Value::Null);
    (out.status.code(), j, String::from_utf8_lossy(&out.stderr).into_owned())
}

/// One link on a revolute joint about y (gravity acts on it), `joint` its joint's
/// attributes and children.
fn one_link(mass_kg: f64, joint: &str) -> String {
    let i = mass_kg * 0.01;
    format!(
        r#"<robot name="r"><link name="base"/><joint name="j1" type="revolute"><parent link="base"/><child link="l1"/><axis xyz="0 1 0"/>{joint}</joint><link name="l1"><inertial><origin xyz="0.3 0 0"/><mass value="{mass_kg}"/><inertia ixx="{i}" ixy="0" ixz="0" iyy="{i}" iyz="0" izz="{i}"/></inertial></link></robot>"#
    )
}

/// Real arms as their makers ship them: continuous joints run; a stiff damper on a light
/// link neither diverges nor makes the result depend on the step; a default trial that
/// would test nothing (no motion, or torque past the limits) is refused before it starts,
/// naming the joint, the quantity and the key to set.
#[test]
fn real_arms_default_trials_test_something_or_are_refused() {
    // continuous joints: the last has no <limit>, so its torque limit must be given
    let dir = run_dir("arms-continuous");
    let wrist = support::continuous_arm(&dir);
    let scenario = dir.join("s.toml");
    std::fs::write(&scenario, format!("[arm]\nurdf = {:?}\n", wrist.to_str().unwrap())).unwrap();
    let (code, _, err) = sim_scenario(&scenario, &[]);
    assert_eq!(code, Some(2), "{err}");
    assert!(err.contains("actuator.torque_limit_nm[2]"), "{err}");
    std::fs::write(
        &scenario,
        format!("[arm]\nurdf = {:?}\n[actuator]\ntorque_limit_nm = [30, 30, 10]\n", wrist.to_str().unwrap()),
    )
    .unwrap();
    for law in ["inverse-dynamics", "pd-compensation", "pd-plus"] {
        let (code, s, err) = sim_scenario(&scenario, &["--controller", law]);
        assert_eq!(code, Some(0), "{law}: {err}");
        assert_eq!(s["outcome"], "complete", "{law}: {s}");
        assert_eq!(s["degraded"], serde_json::json!([]), "{law}: a continuous joint has no position limits");
        assert!(f64s(&s["max_qd_dot_rad_s"])[2] > 0.0, "{law}: the limitless joint moves");
    }
    // 1000 N m s/rad on a 10-g link: rate ~10^7 /s; complete at any substeps, the same L2
    let stiff = one_link(0.01, r#"<limit lower="-1" upper="1" effort="5000" velocity="2"/><dynamics damping="1000"/>"#);
    let mut l2 = Vec::new();
    for substeps in [10, 40] {
        let (code, s, err) = sim_urdf(
            &format!("arms-stiff-{substeps}"),
            &stiff,
            &format!("[timing]\nsubsteps = {substeps}\n"),
            &["--controller", "pd-plus"],
        );
        assert_eq!(code, Some(0), "{err}");
        assert_eq!(s["outcome"], "complete", "{substeps} substeps: {s}");
        l2.push(s["l2_true_rad_s"].as_f64().unwrap());
    }
    assert!((l2[0] - l2[1]).abs() <= 0.02 * l2[1], "L2 depends on the step: {l2:?}");
    // no motion: lower = upper, a range too narrow to move in, or velocity 0
    for (name, limit, why) in [
        ("arms-no-range", r#"<limit lower="0" upper="0" effort="5" velocity="1"/>"#, "one position"),
        ("arms-no-velocity", r#"<limit lower="-1" upper="1" effort="5" velocity="0"/>"#, "velocity> is 0"),
        // a range of 1e-4 rad: the tracking error alone took the joint out (a trial
        // called complete with the joint outside its limits for 312 ticks)
        ("arms-narrow-range", r#"<limit lower="0.1" upper="0.1001" effort="5" velocity="1"/>"#, "spans less than"),
    ] {
        let (code, _, err) = sim_urdf(name, &one_link(1.0, limit), "", &[]);
        assert_eq!(code, Some(2), "{name}: {err}");
        assert!(err.contains("motion.amplitude_rad_s") && err.contains(why) && err.contains("j1"), "{name}: {err}");
    }
    // gravity alone past the limit: 5 kg at 0.3 m held within +-0.5 rad of horizontal needs
    // 12.9-14.7 N m of a 10, at every start (the search for a lighter one finds none)
    let (code, _, err) = sim_urdf(
        "arms-heavy",
        &one_link(5.0, r#"<limit lower="-0.5" upper="0.5" effort="10" velocity="1"/>"#),
        "",
        &[],
    );
    assert_eq!(code, Some(2), "{err}");
    assert!(
        err.contains("initial.q_rad") && err.contains("j1") && err.contains("gravity alone") && err.contains("10 N m"),
        "{err}"
    );
    // the same link with room to hang (+-1.5 rad): the start of least gravity torque, and
    // a trial that completes unsaturated (Baxter's shoulder, held horizontal at 0)
    let (code, s, err) = sim_urdf(
        "arms-hangs",
        &one_link(5.0, r#"<limit lower="-1.5" upper="1.5" effort="10" velocity="1"/>"#),
        "",
        &[],
    );
    assert_eq!(code, Some(0), "{err}");
    assert_eq!(s["outcome"], "complete", "{s}");
    assert!(f64s(&s["saturated_ticks"])[0] <= 0.01 * s["ticks"].as_f64().unwrap(), "{s}");
    assert_eq!(s["degraded"], serde_json::json!([]), "{s}");
    // friction alone past the limit (Talos' gripper: friction = effort)
    let (code, _, err) = sim_urdf(
        "arms-friction",
        &one_link(0.1, r#"<limit lower="-1" upper="1" effort="1" velocity="1"/><dynamics friction="1"/>"#),
        "",
        &[],
    );
    assert_eq!(code, Some(2), "{err}");
    assert!(err.contains("friction.coulomb_nm"), "{err}");
    // the same friction given by --coulomb is fitted as the file's: by a scenario naming
    // the arm, and by --arm (it was applied after the fit, and the trial ran saturated)
    let frictionless = one_link(0.1, r#"<limit lower="-1" upper="1" effort="1" velocity="1"/>"#);
    let (code, _, err) = sim_urdf("arms-friction-flag", &frictionless, "", &["--coulomb", "1"]);
    assert_eq!(code, Some(2), "{err}");
    assert!(err.contains("friction.coulomb_nm") && err.contains("Coulomb friction alone is 1 N m"), "{err}");
    let path = support::run_dir_path("arms-friction-flag").join("arm.urdf");
    let e = refused(&["--arm", path.to_str().unwrap(), "--coulomb", "1", "--duration", "1"]);
    assert!(e.contains("friction.coulomb_nm") && e.contains("Coulomb friction alone is 1 N m"), "{e}");
    let (code, s, err) = sim_urdf("arms-friction-flag-small", &frictionless, "", &["--coulomb", "0.1"]);
    assert_eq!((code, &s["outcome"]), (Some(0), &serde_json::json!("complete")), "{err}");
    // a velocity limit far beyond its range (1000 rad/s in +-1.57): the default motion fits
    // the range; an amplitude given too large is named, not a start nobody gave
    let fast = one_link(0.2, r#"<limit lower="-1.57" upper="1.57" effort="20" velocity="1000"/>"#);
    let (code, s, err) = sim_urdf("arms-fast", &fast, "", &[]);
    assert_eq!(code, Some(0), "{err}");
    assert_eq!(s["outcome"], "complete", "{s}");
    let (code, _, err) = sim_urdf("arms-fast-given", &fast, "[motion]\namplitude_rad_s = [100]\n", &[]);
    assert_eq!(code, Some(2), "{err}");
    assert!(err.contains("motion.amplitude_rad_s") && !err.contains("initial.q_rad[0]`"), "{err}");
}

/// An arm read from a pipe (`--arm /dev/stdin`, as after xacro) is read once: `sim` and a
/// lockstep `run` (whose roles read the run folder's copy) complete, with the results of
/// the same file given by path.
#[test]
fn an_arm_from_a_pipe_is_read_once() {
    let urdf = repo().join("examples/arms/ur5.urdf");
    let piped =
        |args: &[&str]| Command::new(HILBENCH).args(args).stdin(std::fs::File::open(&urdf).unwrap()).output().unwrap();
    let by_pipe = piped(&["sim", "--arm", "/dev/stdin", "--duration", "1", "--json"]);
    assert!(by_pipe.status.success(), "{}", String::from_utf8_lossy(&by_pipe.stderr));
    let by_path = Command::new(HILBENCH)
        .args(["sim", "--arm", urdf.to_str().unwrap(), "--duration", "1", "--json"])
        .output()
        .unwrap();
    let l2 = |o: &std::process::Output| {
        serde_json::from_slice::<serde_json::Value>(&o.stdout).unwrap()["l2_true_rad_s"].clone()
    };
    assert_eq!(l2(&by_pipe), l2(&by_path));
    let _g = alone();
    let dir = run_dir("arms-pipe-run");
    let out = piped(&[
        "run",
        "--arm",
        "/dev/stdin",
        "--clock",
        "lockstep",
        "--duration",
        "1",
        "--json",
        "--bench-id",
        "arms-pipe",
        "--out",
        dir.to_str().unwrap(),
    ]);
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    assert_eq!(l2(&out), l2(&by_path), "lockstep over the pipe's copy equals sim");
    assert!(dir.join("arm.urdf").exists());
}

/// `sim` and `run` give one exit code per outcome: a trial cut short exits 3 from `sim`
/// too. Here a continuous joint spun at 1000 rad/s passes its encoder's 32-bit count
/// (1073 turns at 2 000 000 counts a turn): "aborted: plant state diverged", the arm's
/// doing, not the integration's.
#[test]
fn sim_exits_3_for_a_trial_cut_short() {
    let spin = r#"<robot name="spin"><link name="base"/><joint name="j1" type="continuous"><parent link="base"/><child link="l1"/><axis xyz="0 0 1"/><limit effort="1000" velocity="1000"/></joint><link name="l1"><inertial><origin xyz="0.1 0 0"/><mass value="1"/><inertia ixx="0.01" ixy="0" ixz="0" iyy="0.01" iyz="0" izz="0.01"/></inertial></link></robot>"#;
    let toml = "[motion]\namplitude_rad_s = [1000]\nfrequency_hz = [0]\nphase_rad = [1.5707963267948966]\n[sensor]\nencoder_counts = [2000000]\n";
    let (code, s, err) = sim_urdf("arms-spin", spin, toml, &["--duration", "12"]);
    assert_eq!(s["outcome"], "aborted: plant state diverged", "{s}\n{err}");
    assert_eq!(code, Some(3), "{err}");
}

/// `rerun RUN --controller all` of a 1-joint and of a 3-joint arm's run: a row per law
/// with every joint's max |e| (was: a panic indexing joint 2; two joints shown of three).
#[test]
fn rerun_tables_show_every_joint_for_one_and_three_joints() {
    let _g = alone();
    let dir = run_dir("arms-rerun-n");
    let one = dir.join("one.urdf");
    std::fs::write(&one, one_link(1.0, r#"<limit lower="-1.5" upper="1.5" effort="30" velocity="2"/>"#)).unwrap();
    let three = support::continuous_arm(&dir);
    for (name, urdf, joints, extra) in
        [("one", &one, 1, ""), ("three", &three, 3, "[actuator]\ntorque_limit_nm = [30, 30, 10]\n")]
    {
        let scenario = dir.join(format!("{name}.toml"));
        std::fs::write(&scenario, format!("duration_s = 0.5\n[arm]\nurdf = {:?}\n{extra}", urdf.to_str().unwrap()))
            .unwrap();
        let r = run(
            &format!("arms-rerun-{name}"),
            &["--scenario", scenario.to_str().unwrap(), "--clock", "lockstep"],
            TIMEOUT,
        );
        assert!(r.status.is_some_and(|s| s.success()), "{}", r.stderr);
        let out = Command::new(HILBENCH).arg("rerun").arg(&r.dir).args(["--controller", "all"]).output().unwrap();
        let text = String::from_utf8_lossy(&out.stdout);
        assert!(
            matches!(out.status.code(), Some(0) | Some(3)),
            "{name}: {text}\n{}",
            String::from_utf8_lossy(&out.stderr)
        );
        let law =
            |l: &str| ["inverse-dynamics", "pd-plus", "pd-compensation"].iter().any(|n| l.trim_start().starts_with(n));
        let rows: Vec<&str> = text.lines().filter(|l| l.starts_with("  ") && law(l)).collect();
        assert!(rows.len() >= 3, "{name}: {text}");
        for row in rows.iter().filter(|r| !r.contains("(the run)")) {
            // the max |e| column: one number a joint, joined by ", "
            let commas = row.split_whitespace().filter(|w| w.ends_with(',')).count();
            assert_eq!(commas, joints - 1, "{name}: {row}");
        }
    }
}

/// A link whose principal moments break the triangle inequality far beyond rounding
/// (0.01, 0.01, 0.03: 50 % over) is refused naming the key; with `arm.balance_inertia`
/// (or `--balance-inertia`) it runs with their mean in each, says so, and its run
/// reruns from its recording (the key travels with the recorded scenario).
#[test]
fn an_unphysical_inertia_runs_only_when_balanced_and_says_so() {
    let _g = alone();
    let dir = run_dir("arms-balance");
    let urdf = dir.join("arm.urdf");
    let link = one_link(1.0, r#"<limit lower="-1.5" upper="1.5" effort="30" velocity="2"/>"#);
    std::fs::write(&urdf, link.replace(r#"izz="0.01""#, r#"izz="0.03""#)).unwrap();
    let arm = format!("[arm]\nurdf = {:?}\n", urdf.to_str().unwrap());
    let (plain, keyed) = (dir.join("plain.toml"), dir.join("keyed.toml"));
    std::fs::write(&plain, &arm).unwrap();
    std::fs::write(&keyed, format!("{arm}balance_inertia = true\n")).unwrap();
    let (code, _, err) = sim_scenario(&plain, &[]);
    assert_eq!(code, Some(2), "{err}");
    assert!(err.contains(r#"<link name="l1">"#) && err.contains("balance_inertia = true"), "{err}");
    let (code, by_key, err) = sim_scenario(&keyed, &[]);
    assert_eq!((code, by_key["outcome"].as_str()), (Some(0), Some("complete")), "{err}");
    assert!(err.contains("arm.balance_inertia") && err.contains("l1 (50.00 %)"), "the note lists the link: {err}");
    let (code, by_flag, err) = sim_scenario(&plain, &["--balance-inertia"]);
    assert_eq!(code, Some(0), "{err}");
    let tracking =
        |j: &serde_json::Value| (j["l2_true_rad_s"].clone(), j["max_abs_error_true_rad_s"].clone(), j["ticks"].clone());
    assert_eq!(tracking(&by_flag), tracking(&by_key), "the flag is the key");
    // the paper's arm has no link to balance
    let out = Command::new(HILBENCH).args(["sim", "--balance-inertia", "--duration", "0.1"]).output().unwrap();
    assert_eq!(out.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&out.stderr).contains("balance-inertia"), "{out:?}");
    // a run of the balanced arm reruns exactly from its recording
    let r = run(
        "arms-balance-run",
        &["--scenario", keyed.to_str().unwrap(), "--clock", "lockstep", "--duration", "0.5"],
        TIMEOUT,
    );
    assert!(r.status.is_some_and(|s| s.success()), "{}", r.stderr);
    let out = Command::new(HILBENCH).arg("rerun").arg(&r.dir).arg("--json").output().unwrap();
    assert_eq!(out.status.code(), Some(0), "{}", String::from_utf8_lossy(&out.stderr));
}
