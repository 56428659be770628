//! `hilbench dynamics`: an arm's M(q), C(q, q') q' + g(q), g(q) and forward dynamics from
//! its URDF, checked against Pinocchio (its own URDF parser and algorithms) on the
//! shipped arms, and bad URDFs refused with exit 2, naming the file and the element.

mod support;
use serde_json::Value;
use std::process::Command;
use support::*;

/// The shipped URDF arms, from the repository's root.
const ARMS: [&str; 3] = ["assets/arms/paper-two-link.urdf", "examples/arms/panda.urdf", "examples/arms/ur5.urdf"];

fn repo(path: &str) -> String {
    format!("{}/../{path}", env!("CARGO_MANIFEST_DIR"))
}

fn dynamics(args: &[&str]) -> std::process::Output {
    Command::new(HILBENCH).arg("dynamics").args(args).output().expect("hilbench dynamics runs")
}

/// Pinocchio and the bench agree on every shipped arm at random states to 1e-9 (relative).
#[test]
fn the_shipped_arms_agree_with_pinocchio() {
    let script = repo("bench/tests/python/pinocchio_check.py");
    let mut cmd = Command::new(python());
    cmd.arg(&script).args([HILBENCH, "7", "25"]);
    for a in ARMS {
        cmd.arg(repo(a));
    }
    // and an arm of continuous joints (one without a <limit>), as Kinova's and PR2's wrists
    let wrist = support::continuous_arm(&run_dir("dynamics-continuous"));
    cmd.arg(&wrist);
    let out = cmd.output().expect("python runs");
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let report: Value = serde_json::from_slice(&out.stdout).expect("the check prints JSON");
    let joints = [2, 7, 6];
    for (a, n) in ARMS.iter().zip(joints) {
        let r = &report[repo(a)];
        assert_eq!(r["joints"].as_array().map(Vec::len), Some(n), "{a}: {r}");
        for (k, e) in r["worst_relative_error"].as_object().expect("errors") {
            let e = e.as_f64().unwrap();
            println!("{a}: {k} worst relative error {e:.2e} over {} states", r["states"]);
            assert!(e <= 1e-9, "{a}: {k} differs from Pinocchio's by {e:e}");
        }
    }
    let r = &report[wrist.to_str().unwrap()];
    assert_eq!(r["joints"].as_array().map(Vec::len), Some(3), "{r}");
    for (k, e) in r["worst_relative_error"].as_object().expect("errors") {
        assert!(e.as_f64().unwrap() <= 1e-9, "continuous joints: {k} differs from Pinocchio's by {e}");
    }
}

/// `--arm paper` is the paper's arm with the paper's gravity; the JSON has the promised keys.
#[test]
fn the_paper_arm_by_name() {
    let out = dynamics(&["--arm", "paper", "--q", "0.5,-0.3", "--dq", "1,2", "--json"]);
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let j: Value = serde_json::from_slice(&out.stdout).unwrap();
    assert_eq!(j["joints"], serde_json::json!(["joint1", "joint2"]));
    assert_eq!(j["gravity_m_s2"], 9.8);
    // g(q) of section 4: (m1 lc1 + m2 l1) g sin q1 + m2 lc2 g sin(q1 + q2), m2 lc2 g sin(q1 + q2)
    let (g1, g2) = ((23.9 * 0.091 + 3.88 * 0.45) * 9.8, 3.88 * 0.048 * 9.8);
    let expect = [g1 * 0.5f64.sin() + g2 * 0.2f64.sin(), g2 * 0.2f64.sin()];
    for k in 0..2 {
        let got = j["gravity"][k].as_f64().unwrap();
        assert!((got - expect[k]).abs() < 1e-12, "{got} vs {}", expect[k]);
    }
    assert_eq!(j["mass_matrix"].as_array().map(Vec::len), Some(2));
    assert_eq!(j["bias"].as_array().map(Vec::len), Some(2));
    let text = dynamics(&["--arm", "paper"]);
    assert!(String::from_utf8_lossy(&text.stdout).contains("M(q) (kg m^2)"));
}

/// A URDF with `body` as its content, in a file named `name`.
fn urdf(name: &str, body: &str) -> std::path::PathBuf {
    let dir = run_dir("dynamics-bad");
    let path = dir.join(name);
    std::fs::write(&path, body).unwrap();
    path
}

const LINK_OK: &str =
    r#"<inertial><mass value="1"/><inertia ixx="0.1" ixy="0" ixz="0" iyy="0.1" iyz="0" izz="0.1"/></inertial>"#;

fn two_links(joint_type: &str, child_inertial: &str) -> String {
    format!(
        r#"<robot name="r"><link name="base"/><joint name="j1" type="{joint_type}"><parent link="base"/><child link="l1"/><axis xyz="0 0 1"/><limit lower="-1" upper="1" effort="10" velocity="1"/></joint><link name="l1">{child_inertial}</link></robot>"#
    )
}

/// Bad URDFs exit 2, each naming the file and what is wrong (and the element).
#[test]
fn bad_urdfs_are_refused_naming_the_file_and_element() {
    let cases: Vec<(&str, String, Vec<&str>, Vec<&str>)> = vec![
        ("not-xml.urdf", "<robot><link name=".into(), vec![], vec!["not XML"]),
        ("not-robot.urdf", "<model/>".into(), vec![], vec!["<robot>"]),
        ("empty-robot.urdf", "<robot name=\"r\"/>".into(), vec![], vec!["<robot>", "no links"]),
        (
            "featherweight.urdf",
            two_links("revolute", &LINK_OK.replace(r#"mass value="1""#, r#"mass value="1e-30""#).replace("0.1", "1e-31")),
            vec![],
            vec!["<joint name=\"j1\">", "numerically massless"],
        ),
        ("prismatic.urdf", two_links("prismatic", LINK_OK), vec![], vec!["<joint name=\"j1\">", "prismatic"]),
        ("planar.urdf", two_links("planar", LINK_OK), vec![], vec!["<joint name=\"j1\">", "only revolute, continuous"]),
        ("no-inertia.urdf", two_links("revolute", ""), vec![], vec!["<joint name=\"j1\">", "moves no inertia"]),
        (
            "nan-mass.urdf",
            two_links("revolute", &LINK_OK.replace(r#"mass value="1""#, r#"mass value="nan""#)),
            vec![],
            vec!["<link name=\"l1\">", "not finite"],
        ),
        (
            "negative-mass.urdf",
            two_links("revolute", &LINK_OK.replace(r#"mass value="1""#, r#"mass value="-2""#)),
            vec![],
            vec!["<link name=\"l1\">", "negative"],
        ),
        (
            "bad-inertia.urdf",
            two_links("revolute", &LINK_OK.replace(r#"izz="0.1""#, r#"izz="5""#)),
            vec![],
            vec!["<link name=\"l1\">", "not a physical body"],
        ),
        ("no-chain.urdf", two_links("revolute", LINK_OK), vec!["--chain", "l1,base"], vec!["no serial chain"]),
        ("no-link.urdf", two_links("revolute", LINK_OK), vec!["--chain", "base,hand"], vec!["no link \"hand\""]),
        (
            "two-parents.urdf",
            two_links("revolute", LINK_OK).replace(
                "</robot>",
                r#"<joint name="j2" type="fixed"><parent link="base"/><child link="l1"/></joint></robot>"#,
            ),
            vec![],
            vec!["<joint name=\"j2\">", "not a tree"],
        ),
        (
            // one root and one parent a link, and still a cycle beside the tree
            "cycle.urdf",
            two_links("revolute", LINK_OK).replace(
                "</robot>",
                r#"<link name="a"/><link name="b"/><joint name="ab" type="fixed"><parent link="a"/><child link="b"/></joint><joint name="ba" type="fixed"><parent link="b"/><child link="a"/></joint></robot>"#,
            ),
            vec!["--chain", "a,b"],
            vec!["<link name=\"a\">", "cycle"],
        ),
        (
            "huge-inertia.urdf",
            two_links("revolute", &LINK_OK.replace(r#"<mass value="1"/>"#, r#"<origin xyz="1e10 0 0"/><mass value="1e300"/>"#)),
            vec![],
            vec!["not finite"],
        ),
    ];
    for (name, body, extra, needles) in cases {
        let path = urdf(name, &body);
        let p = path.to_str().unwrap();
        let out = dynamics(&[&["--arm", p], extra.as_slice()].concat());
        let err = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(2), "{name}: {err}");
        assert!(err.contains(name), "{name}: the file is named: {err}");
        for n in needles {
            assert!(err.contains(n), "{name}: `{n}` in: {err}");
        }
    }
    // a state of the wrong length or not a number, and a missing file
    let ok = urdf("ok.urdf", &two_links("revolute", LINK_OK));
    for args in [
        vec!["--q", "1,2"],
        vec!["--dq", "x"],
        vec!["--tau", "nan"],
        vec!["--gravity-m-s2", "1e308"],
        vec!["--tau", "1e308"],
    ] {
        let out = dynamics(&[&["--arm", ok.to_str().unwrap()], args.as_slice()].concat());
        assert_eq!(out.status.code(), Some(2), "{args:?}: {}", String::from_utf8_lossy(&out.stderr));
    }
    // a state whose figures overflow f64 (the paper's arm's Coriolis terms at 1e200 rad/s)
    // is refused, not printed as JSON nulls; a finite one with gravity upwards is not
    let out = dynamics(&["--arm", "paper", "--dq", "1e200,1e200", "--json"]);
    assert_eq!(out.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&out.stderr).contains("the bias: not finite"));
    let out = dynamics(&["--arm", "paper", "--dq", "1e100,1e100", "--gravity-m-s2", "-9.8", "--json"]);
    assert_eq!(out.status.code(), Some(0), "{}", String::from_utf8_lossy(&out.stderr));
    // a file without end is read no further than a URDF could be
    let out = dynamics(&["--arm", "/dev/zero"]);
    assert_eq!(out.status.code(), Some(2), "{}", String::from_utf8_lossy(&out.stderr));
    assert!(String::from_utf8_lossy(&out.stderr).contains("/dev/zero: larger than 16 MiB"));
    let out = dynamics(&["--arm", "/nonexistent/arm.urdf"]);
    assert_eq!(out.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&out.stderr).contains("/nonexistent/arm.urdf"));
}
