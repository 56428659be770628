//! The router this workspace builds is zenohd 1.10.2: it names its version and routes
//! a listen endpoint it is given. (The integration test also makes `cargo test` build
//! the `zenohd` binary itself, for bench/tests/netns.rs and `hilbench perf`.)

use std::process::Command;
use std::time::{Duration, Instant};

#[test]
fn zenohd_names_its_version_and_listens() {
    let exe = env!("CARGO_BIN_EXE_zenohd");
    let out = Command::new(exe)
        .arg("--version")
        .output()
        .expect("zenohd runs");
    let text = String::from_utf8_lossy(&out.stdout);
    assert!(
        out.status.success() && text.contains("zenohd v1.10.2"),
        "{text}"
    );
    let listener = std::net::TcpListener::bind("127.0.0.1:0").unwrap();
    let port = listener.local_addr().unwrap().port();
    drop(listener);
    let mut child = Command::new(exe)
        .args([
            "--no-multicast-scouting",
            "--listen",
            &format!("tcp/127.0.0.1:{port}"),
        ])
        .stdout(std::process::Stdio::null())
        .stderr(std::process::Stdio::null())
        .spawn()
        .unwrap();
    let start = Instant::now();
    let mut up = false;
    while start.elapsed() < Duration::from_secs(10) {
        if std::net::TcpStream::connect(("127.0.0.1", port)).is_ok() {
            up = true;
            break;
        }
        std::thread::sleep(Duration::from_millis(20));
    }
    let _ = child.kill();
    let _ = child.wait();
    assert!(up, "zenohd did not listen on {port} within 10 s");
}
