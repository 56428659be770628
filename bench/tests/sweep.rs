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
