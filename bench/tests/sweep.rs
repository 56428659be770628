//! `hilbench sweep`: processes and in-process engines agree, a sweep resumes, the
//! figure is drawn.

mod support;
use std::process::Command;
use support::*;

fn sweep(dir: &std::path::Path, engine: &str) -> std::process::Output {
    Command::new(HILBENCH)
        .args(["sweep", "--controllers", "pd-plus,inverse-dynamics", "--delay", "0ms..5ms:2.5ms", "--jitter", "0,1ms"])
        .args(["--seeds", "2", "--duration", "1", "--engine", engine, "--out"])
        .arg(dir)
        .output()
        .expect("sweep runs")
}

fn rows(dir: &std::path::Path) -> Vec<Vec<String>> {
    let text = std::fs::read_to_string(dir.join("sweep.csv")).expect("sweep.csv");
    let mut v: Vec<Vec<String>> = text.lines().skip(1).map(|l| l.split(',').map(str::to_owned).collect()).collect();
    v.sort();
    v
}

#[test]
fn engines_agree_and_a_sweep_resumes() {
    let (a, b) = (run_dir("sweep-processes"), run_dir("sweep-in-process"));
    let out = sweep(&a, "processes");
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    assert!(sweep(&b, "in-process").status.success());
    let (ra, rb) = (rows(&a), rows(&b));
    assert_eq!(ra.len(), 2 * 3 * 2 * 2);
    assert_eq!(ra, rb, "lockstep processes and the in-process trial must give the same rows");
    // delay hurts: at 5 ms every controller tracks worse than at 0 ms
    for law in ["pd-plus", "inverse-dynamics"] {
        let l2 = |d: &str| {
            ra.iter().find(|r| r[0] == law && r[1] == d && r[2] == "0.0").map(|r| r[5].parse::<f64>().unwrap()).unwrap()
        };
        assert!(l2("5000.0") > l2("0.0"), "{law}");
    }
    let png = std::fs::read(a.join("sweep.png")).expect("sweep.png");
    assert_eq!(&png[1..4], b"PNG");
    assert!(std::fs::read_to_string(a.join("sweep.svg")).expect("sweep.svg").contains("<svg"));
    // resume: drop the last two rows, run again, get exactly the same table back
    let csv = std::fs::read_to_string(a.join("sweep.csv")).unwrap();
    let kept: Vec<&str> = csv.lines().collect();
    std::fs::write(a.join("sweep.csv"), kept[..kept.len() - 2].join("\n") + "\n").unwrap();
    let before = std::fs::read_dir(a.join("runs")).unwrap().count();
    assert!(sweep(&a, "processes").status.success());
    assert_eq!(std::fs::read_dir(a.join("runs")).unwrap().count(), before + 2, "only the missing runs ran again");
    assert_eq!(rows(&a), rb);
    // a last row torn mid-field (a killed sweep) is dropped and run again, not joined
    let csv = std::fs::read_to_string(b.join("sweep.csv")).unwrap();
    std::fs::write(b.join("sweep.csv"), &csv[..csv.len() - 20]).unwrap();
    let out = sweep(&b, "in-process");
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    assert!(String::from_utf8_lossy(&out.stderr).contains("torn last row"));
    assert_eq!(rows(&b), ra, "every row whole, none twice");
    // the same grid of another base scenario is not this folder's sweep: refused, named
    let other = Command::new(HILBENCH)
        .args(["sweep", "--controllers", "pd-plus,inverse-dynamics", "--delay", "0ms..5ms:2.5ms", "--jitter", "0,1ms"])
        .args(["--seeds", "2", "--duration", "2", "--engine", "in-process", "--out"])
        .arg(&b)
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&other.stderr);
    assert_eq!(other.status.code(), Some(2), "{err}");
    assert!(err.contains("another base scenario"), "{err}");
    assert_eq!(rows(&b), ra, "nothing was added");
}

/// The grid of the shard tests: 3 laws x 3 delays x 2 jitters x 2 seeds = 36 points.
const SHARD_GRID: [&str; 12] = [
    "--controllers",
    "all",
    "--delay",
    "0ms..5ms:2.5ms",
    "--jitter",
    "0,1ms",
    "--seeds",
    "2",
    "--duration",
    "0.5",
    "--engine",
    "in-process",
];

/// `hilbench sweep` of SHARD_GRID with `extra` flags and `env` (the schedulers' variables
/// cleared first, so that the test's own environment does not shard it).
fn shard_sweep(dir: &std::path::Path, extra: &[&str], env: &[(&str, &str)]) -> std::process::Output {
    let mut c = Command::new(HILBENCH);
    c.arg("sweep").args(SHARD_GRID).args(extra).arg("--out").arg(dir);
    for v in [
        "SLURM_ARRAY_TASK_ID",
        "SLURM_ARRAY_TASK_COUNT",
        "SLURM_ARRAY_TASK_MIN",
        "SLURM_ARRAY_TASK_STEP",
        "JOB_COMPLETION_INDEX",
    ] {
        c.env_remove(v);
    }
    c.envs(env.iter().copied()).output().expect("sweep runs")
}

fn merge(dirs: &[&std::path::Path], out: &std::path::Path, extra: &[&str]) -> std::process::Output {
    Command::new(HILBENCH).args(["sweep", "merge"]).args(dirs).arg("--out").arg(out).args(extra).output().unwrap()
}

fn ok(o: &std::process::Output) -> String {
    let err = String::from_utf8_lossy(&o.stderr).into_owned();
    assert!(o.status.success(), "{err}");
    err
}

fn refused(o: &std::process::Output, needle: &str) {
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(2), "{err}");
    assert!(err.contains(needle), "wanted `{needle}` in: {err}");
}

#[test]
fn shards_by_flag_slurm_and_kubernetes_merge_to_the_unsharded_sweep() {
    let root = run_dir("sweep-shards");
    let (whole, one_job) = (root.join("whole"), root.join("one-job"));
    ok(&shard_sweep(&whole, &["--jobs", "2"], &[]));
    ok(&shard_sweep(&one_job, &["--jobs", "1"], &[]));
    let csv = std::fs::read(whole.join("sweep.csv")).unwrap();
    assert_eq!(csv, std::fs::read(one_job.join("sweep.csv")).unwrap(), "rows in the grid's order for any --jobs");
    assert!(!whole.join("sweep-shard.json").exists(), "an unsharded sweep records no shard");
    let (a, b, c) = (root.join("a"), root.join("b"), root.join("c"));
    let ea = ok(&shard_sweep(&a, &["--shard", "0/3"], &[]));
    assert!(ea.contains("shard 0/3") && ea.contains("12 of the grid's 36 runs"), "{ea}");
    let eb = ok(&shard_sweep(&b, &[], &[("SLURM_ARRAY_TASK_ID", "1"), ("SLURM_ARRAY_TASK_COUNT", "3")]));
    assert!(eb.contains("shard 1/3") && eb.contains("SLURM_ARRAY_TASK_ID=1"), "{eb}");
    let ec = ok(&shard_sweep(&c, &["--shards", "3"], &[("JOB_COMPLETION_INDEX", "2")]));
    assert!(ec.contains("shard 2/3") && ec.contains("JOB_COMPLETION_INDEX=2"), "{ec}");
    // disjoint, and together the grid
    let (ra, rb, rc) = (rows(&a), rows(&b), rows(&c));
    assert_eq!((ra.len(), rb.len(), rc.len()), (12, 12, 12));
    let mut all: Vec<Vec<String>> = ra.iter().chain(&rb).chain(&rc).cloned().collect();
    all.sort();
    let before = all.len();
    all.dedup();
    assert_eq!(all.len(), before, "a point in two shards");
    assert_eq!(all, rows(&whole));
    // merged: the unsharded sweep's file byte for byte (any order of the folders)
    let out = root.join("merged");
    let e = ok(&merge(&[&c, &a, &b], &out, &[]));
    assert!(e.contains("3 shards") && e.contains("the whole grid"), "{e}");
    assert_eq!(std::fs::read(out.join("sweep.csv")).unwrap(), csv, "the merged rows are the unsharded sweep's");
    assert_eq!(&std::fs::read(out.join("sweep.png")).unwrap()[1..4], b"PNG");
    assert_eq!(
        std::fs::read_to_string(out.join("sweep-scenario.toml")).unwrap(),
        std::fs::read_to_string(whole.join("sweep-scenario.toml")).unwrap()
    );
    // a missing shard, a shard twice, a folder twice: refused, named
    refused(&merge(&[&a, &b], &root.join("m2"), &[]), "missing shard 2/3");
    refused(&merge(&[&a, &b, &c, &a], &root.join("m3"), &[]), "given twice");
    let a_copy = root.join("a-copy");
    std::fs::create_dir_all(&a_copy).unwrap();
    for f in ["sweep.csv", "sweep-scenario.toml", "sweep-shard.json"] {
        std::fs::copy(a.join(f), a_copy.join(f)).unwrap();
    }
    refused(&merge(&[&a, &b, &a_copy], &root.join("m4"), &[]), "shard 0/3 given twice");
    // --partial merges what is there and says so
    let e = ok(&merge(&[&a, &b], &root.join("m5"), &["--partial"]));
    assert!(e.contains("PARTIAL") && e.contains("2/3"), "{e}");
    assert_eq!(rows(&root.join("m5")).len(), 24);
    // the shard of another sweep (another duration): refused, both named
    let other = root.join("other");
    ok(&Command::new(HILBENCH)
        .arg("sweep")
        .args(&SHARD_GRID[..8])
        .args(["--duration", "0.25", "--engine", "in-process", "--shard", "2/3", "--out"])
        .arg(&other)
        .output()
        .unwrap());
    refused(&merge(&[&a, &b, &other], &root.join("m6"), &[]), "different sweeps");
    // a shard that lost rows is incomplete: refused, then resumed by the same command
    let text = std::fs::read_to_string(b.join("sweep.csv")).unwrap();
    let lines: Vec<&str> = text.lines().collect();
    std::fs::write(b.join("sweep.csv"), lines[..lines.len() - 3].join("\n") + "\n").unwrap();
    refused(&merge(&[&a, &b, &c], &root.join("m7"), &[]), "lacks 3 of its 12 rows");
    let e = ok(&shard_sweep(&b, &[], &[("SLURM_ARRAY_TASK_ID", "1"), ("SLURM_ARRAY_TASK_COUNT", "3")]));
    assert!(e.contains("3/3 runs") || e.contains("rows in"), "{e}");
    ok(&merge(&[&a, &b, &c], &out, &[]));
    assert_eq!(std::fs::read(out.join("sweep.csv")).unwrap(), csv, "resumed shard, same merge");
    // a shard's folder is that shard's: another shard or no shard into it is refused
    refused(&shard_sweep(&b, &["--shard", "0/3"], &[]), "shard 1/3");
    refused(&shard_sweep(&b, &[], &[]), "no --shard was given");
    refused(&shard_sweep(&whole, &["--shard", "0/3"], &[]), "not a shard");
    // an index out of range, a count without an index: exit 2
    refused(&shard_sweep(&root.join("x1"), &["--shard", "3/3"], &[]), "out of range");
    refused(
        &shard_sweep(&root.join("x2"), &[], &[("SLURM_ARRAY_TASK_ID", "3"), ("SLURM_ARRAY_TASK_COUNT", "3")]),
        "out of range",
    );
    refused(&shard_sweep(&root.join("x3"), &["--shards", "3"], &[("JOB_COMPLETION_INDEX", "5")]), "out of range");
    refused(&shard_sweep(&root.join("x4"), &[], &[("JOB_COMPLETION_INDEX", "0")]), "--shards");
    // merging into a sweep's folder or a shard's: refused
    refused(&merge(&[&a, &b, &c], &whole, &[]), "no merge wrote");
    refused(&merge(&[&a, &b, &c], &a, &[]), "the folder of shard 0/3");
}

/// The shipped Slurm scripts, run as Slurm runs them (bash, with its array variables):
/// three tasks and the merge give the unsharded sweep's rows.
#[test]
fn the_slurm_array_script_and_its_merge_run() {
    let root = run_dir("sweep-slurm");
    let repo = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("..");
    let grid = SHARD_GRID[..10].join(" ");
    let whole = root.join("whole");
    ok(&shard_sweep(&whole, &[], &[]));
    let results = root.join("results");
    for id in 1..=3 {
        let o = Command::new("bash")
            .arg(repo.join("examples/cluster/sweep.sbatch"))
            .env("HILBENCH", HILBENCH)
            .env("RESULTS", &results)
            .env("SWEEP_ARGS", &grid)
            // --array=1-3
            .envs([("SLURM_ARRAY_TASK_ID", id.to_string()), ("SLURM_ARRAY_TASK_COUNT", "3".into())])
            .env("SLURM_ARRAY_TASK_MIN", "1")
            .env_remove("JOB_COMPLETION_INDEX")
            .output()
            .unwrap();
        ok(&o);
    }
    let o = Command::new("bash")
        .arg(repo.join("examples/cluster/merge.sbatch"))
        .env("HILBENCH", HILBENCH)
        .env("RESULTS", &results)
        .output()
        .unwrap();
    ok(&o);
    assert_eq!(
        std::fs::read(results.join("merged/sweep.csv")).unwrap(),
        std::fs::read(whole.join("sweep.csv")).unwrap()
    );
    // the Kubernetes manifests' command lines, run by sh as their pods do (JOB_COMPLETION_INDEX
    // set by the Job controller; /results the shared volume; three completions here)
    let job = std::fs::read_to_string(repo.join("examples/cluster/sweep-job.yaml")).unwrap();
    assert!(job.contains("completionMode: Indexed") && job.contains("completions: 10"));
    assert!(job.contains("name: SHARDS\n              value: \"10\""), "--shards must be the Job's completions");
    let line = |yaml: &str| -> String {
        let l = yaml.lines().find(|l| l.trim_start().starts_with("- exec hilbench")).expect("the pod's command");
        let volume = root.join("volume");
        l.trim_start()[2..].replacen("hilbench", HILBENCH, 1).replace("/results", volume.to_str().unwrap())
    };
    for index in 0..3 {
        let o = Command::new("sh")
            .args(["-c", &line(&job)])
            .env("SHARDS", "3")
            .env("SWEEP_ARGS", &grid)
            .env("JOB_COMPLETION_INDEX", index.to_string())
            .env_remove("SLURM_ARRAY_TASK_ID")
            .output()
            .unwrap();
        ok(&o);
    }
    let merge_job = std::fs::read_to_string(repo.join("examples/cluster/merge-job.yaml")).unwrap();
    ok(&Command::new("sh").args(["-c", &line(&merge_job)]).output().unwrap());
    assert_eq!(
        std::fs::read(root.join("volume/merged/sweep.csv")).unwrap(),
        std::fs::read(whole.join("sweep.csv")).unwrap()
    );
}

/// Shards whose records or rows were edited are refused by name, never merged wrong.
#[test]
fn a_merge_refuses_edited_shards() {
    let root = run_dir("sweep-shards-edited");
    let dirs: Vec<std::path::PathBuf> = (0..3).map(|k| root.join(format!("s{k}"))).collect();
    for (k, d) in dirs.iter().enumerate() {
        ok(&shard_sweep(d, &["--shard", &format!("{k}/3")], &[]));
    }
    // a copy of the three with one file of shard 0 replaced, merged
    let edited = |name: &str, file: &str, edit: &dyn Fn(String) -> String| -> std::process::Output {
        let copy = root.join(name);
        for (k, d) in dirs.iter().enumerate() {
            let to = copy.join(format!("s{k}"));
            std::fs::create_dir_all(&to).unwrap();
            for f in ["sweep.csv", "sweep-scenario.toml", "sweep-shard.json"] {
                std::fs::copy(d.join(f), to.join(f)).unwrap();
            }
        }
        let path = copy.join("s0").join(file);
        std::fs::write(&path, edit(std::fs::read_to_string(&path).unwrap())).unwrap();
        let ins: Vec<std::path::PathBuf> = (0..3).map(|k| copy.join(format!("s{k}"))).collect();
        let refs: Vec<&std::path::Path> = ins.iter().map(|p| p.as_path()).collect();
        merge(&refs, &copy.join("out"), &[])
    };
    let json = |from: &str, to: &str| {
        let (from, to) = (from.to_owned(), to.to_owned());
        move |t: String| {
            assert!(t.contains(&from), "{from} in {t}");
            t.replacen(&from, &to, 1)
        }
    };
    refused(&edited("count0", "sweep-shard.json", &json("\"count\": 3", "\"count\": 0")), "edited?");
    refused(&edited("count1", "sweep-shard.json", &json("\"count\": 3", "\"count\": 1")), "edited?");
    refused(&edited("runs", "sweep-shard.json", &json("\"shard_runs\": 12", "\"shard_runs\": 5")), "edited?");
    refused(
        &edited("step0", "sweep-shard.json", &json("\"step_ns\": 2500000", "\"step_ns\": 0")),
        "a grid no sweep makes",
    );
    refused(
        &edited("seeds", "sweep-shard.json", &json("\"seeds\": 2", "\"seeds\": 18446744073709551615")),
        "a grid no sweep makes",
    );
    // a range that wraps u64 (it ran forever, taking memory, deaf to signals): refused
    let wraps = |t: String| {
        json("\"to_ns\": 5000000", "\"to_ns\": 18446744073709551615")(t).replacen(
            "\"step_ns\": 2500000",
            "\"step_ns\": 9223372036854775808",
            1,
        )
    };
    refused(&edited("wraps", "sweep-shard.json", &wraps), "a grid no sweep makes");
    // rows no sweep writes: L2 below zero, infinite or NaN in a complete trial
    let l2 = |x: &'static str| {
        move |t: String| {
            let mut lines: Vec<String> = t.lines().map(str::to_owned).collect();
            let header: Vec<&str> = lines[0].split(',').collect();
            let (col, outcome) = (
                header.iter().position(|h| *h == "l2_true_rad_s").unwrap(),
                header.iter().position(|h| *h == "outcome").unwrap(),
            );
            let mut f: Vec<String> = lines[1].split(',').map(str::to_owned).collect();
            assert_eq!(f[outcome], "complete", "{}", lines[1]);
            f[col] = x.into();
            lines[1] = f.join(",");
            lines.join("\n") + "\n"
        }
    };
    refused(&edited("negative", "sweep.csv", &l2("-1.0")), "below zero");
    refused(&edited("inf", "sweep.csv", &l2("inf")), "of a complete trial");
    refused(&edited("nan", "sweep.csv", &l2("NaN")), "of a complete trial");
    // rows: a different second row of one point, a swapped header, a line that is no row
    let dup = |t: String| {
        let mut lines: Vec<String> = t.lines().map(str::to_owned).collect();
        let mut f: Vec<String> = lines[1].split(',').map(str::to_owned).collect();
        f[5] = "0.5".into();
        lines.insert(1, f.join(","));
        lines.join("\n") + "\n"
    };
    refused(&edited("dup", "sweep.csv", &dup), "two different rows");
    refused(
        &edited("header", "sweep.csv", &json("l2_true_rad_s,l2_measured_rad_s", "l2_measured_rad_s,l2_true_rad_s")),
        "header",
    );
    refused(&edited("garbage", "sweep.csv", &|t: String| t + "totally,not,a,row\n"), "not a row");
    // the same row twice is one row: the merge is whole
    let twice = |t: String| {
        let l: Vec<&str> = t.lines().collect();
        format!("{t}{}\n", l[1])
    };
    ok(&edited("twice", "sweep.csv", &twice));
    // a shard's sweep.csv that is a FIFO (a merge waited on it forever): refused at once
    let fifo_copy = root.join("fifo");
    for (k, d) in dirs.iter().enumerate() {
        let to = fifo_copy.join(format!("s{k}"));
        std::fs::create_dir_all(&to).unwrap();
        for f in ["sweep-scenario.toml", "sweep-shard.json"] {
            std::fs::copy(d.join(f), to.join(f)).unwrap();
        }
        if k > 0 {
            std::fs::copy(d.join("sweep.csv"), to.join("sweep.csv")).unwrap();
        }
    }
    let fifo = fifo_copy.join("s0/sweep.csv");
    assert!(Command::new("mkfifo").arg(&fifo).status().unwrap().success());
    let ins: Vec<std::path::PathBuf> = (0..3).map(|k| fifo_copy.join(format!("s{k}"))).collect();
    let mut child = Command::new(HILBENCH)
        .args(["sweep", "merge"])
        .args(&ins)
        .arg("--out")
        .arg(fifo_copy.join("out"))
        .stderr(std::process::Stdio::piped())
        .spawn()
        .unwrap();
    let status = wait_bounded(&mut child, std::time::Duration::from_secs(20));
    if status.is_none() {
        let _ = child.kill();
    }
    let out = child.wait_with_output().unwrap();
    assert_eq!(status.and_then(|s| s.code()), Some(2), "{}", String::from_utf8_lossy(&out.stderr));
    assert!(String::from_utf8_lossy(&out.stderr).contains("not a regular file"));
    // a shard's folder as --out, more shards than runs
    refused(&merge(&[&dirs[0], &dirs[1], &dirs[2]], &dirs[0], &[]), "shard");
    let empty = root.join("empty-shard");
    std::fs::create_dir_all(&empty).unwrap();
    std::fs::copy(dirs[0].join("sweep-shard.json"), empty.join("sweep-shard.json")).unwrap();
    refused(&merge(&[&dirs[0], &dirs[1], &dirs[2]], &empty, &[]), "a shard's folder");
    refused(&shard_sweep(&root.join("too-many"), &["--shard", "0/37"], &[]), "at most one shard a run");
}

/// A sweep of a one-joint arm runs (its second joint's columns NaN and 0), and a sweep
/// without predictions leaves `predicted_stable` empty (was `false` in every row).
#[test]
fn a_one_joint_sweep_runs_and_no_predictions_leave_the_columns_empty() {
    let root = run_dir("sweep-one-joint");
    let urdf = root.join("one.urdf");
    std::fs::write(
        &urdf,
        r#"<robot name="one"><link name="base"/><joint name="j1" type="revolute"><parent link="base"/><child link="l1"/><axis xyz="0 0 1"/><limit lower="-2" upper="2" effort="20" velocity="2"/></joint><link name="l1"><inertial><origin xyz="0.2 0 0"/><mass value="1"/><inertia ixx="0.01" ixy="0" ixz="0" iyy="0.01" iyz="0" izz="0.01"/></inertial></link></robot>"#,
    )
    .unwrap();
    let out = Command::new(HILBENCH)
        .args(["sweep", "--arm", urdf.to_str().unwrap(), "--controllers", "all", "--delay", "0ms,2ms", "--seeds", "1"])
        .args(["--duration", "0.5", "--engine", "in-process", "--out"])
        .arg(root.join("s"))
        .output()
        .unwrap();
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let text = std::fs::read_to_string(root.join("s/sweep.csv")).unwrap();
    let header: Vec<&str> = text.lines().next().unwrap().split(',').collect();
    let col = |name: &str| header.iter().position(|h| *h == name).unwrap();
    let rows: Vec<Vec<&str>> = text.lines().skip(1).map(|l| l.split(',').collect()).collect();
    assert_eq!(rows.len(), 6);
    for r in &rows {
        assert_eq!(r[col("max_error_pct_2")], "NaN", "{r:?}");
        assert_eq!(r[col("outcome")], "complete", "{r:?}");
    }
    let paper = root.join("p");
    let out = Command::new(HILBENCH)
        .args(["sweep", "--controllers", "pd-plus", "--delay", "0ms", "--seeds", "1", "--duration", "0.5"])
        .args(["--engine", "in-process", "--no-predictions", "--out"])
        .arg(&paper)
        .output()
        .unwrap();
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let text = std::fs::read_to_string(paper.join("sweep.csv")).unwrap();
    let header: Vec<&str> = text.lines().next().unwrap().split(',').collect();
    let i = header.iter().position(|h| *h == "predicted_stable").unwrap();
    assert_eq!(text.lines().nth(1).unwrap().split(',').nth(i), Some(""));
}
