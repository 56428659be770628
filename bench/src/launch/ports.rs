//! Loopback ports for the roles' listen endpoints, claimed among hilbench's processes
//! of this host so that two launchers never hand out the same one.

use std::time::{Duration, Instant};

/// Listen ports are drawn below Linux's default ephemeral range (32768-60999): a port
/// the kernel hands out for outgoing connections (Zenoh opens many) can then never be
/// one a role is about to listen on.
pub const LISTEN_PORTS: std::ops::Range<u16> = 20_000..32_768;

/// A port handed out by [`free_port`] is not handed out again on this host for this
/// long: between the probe and the role's own bind another of our processes could
/// otherwise draw the same port (seen once in CI: "Address already in use").
pub const PORT_RESERVATION: Duration = Duration::from_secs(120);

/// How long a process we started gets to start listening.
pub const LISTEN_TIMEOUT: Duration = Duration::from_secs(10);

/// Claims `port` for this process among hilbench's processes on this host: a file
/// created exclusively in the temp dir; a claim older than [`PORT_RESERVATION`] lapses.
fn reserve(port: u16) -> bool {
    let dir = std::env::temp_dir().join("hilbench-ports");
    if std::fs::create_dir_all(&dir).is_err() {
        return true; // no shared place to claim in: the bind probe alone decides
    }
    let file = dir.join(port.to_string());
    let create = || std::fs::OpenOptions::new().write(true).create_new(true).open(&file).is_ok();
    if create() {
        return true;
    }
    let lapsed = std::fs::metadata(&file)
        .and_then(|m| m.modified())
        .is_ok_and(|t| t.elapsed().is_ok_and(|age| age > PORT_RESERVATION));
    lapsed && std::fs::remove_file(&file).is_ok() && create()
}

/// A TCP port on loopback that was free a moment ago, outside the ephemeral range, and
/// not handed out to another hilbench process of this host lately.
pub fn free_port() -> anyhow::Result<u16> {
    use std::hash::{BuildHasher, Hasher};
    for attempt in 0..1000u64 {
        let mut h = std::collections::hash_map::RandomState::new().build_hasher();
        h.write_u64(attempt);
        let span = u64::from(LISTEN_PORTS.end - LISTEN_PORTS.start);
        let port = LISTEN_PORTS.start + (h.finish() % span) as u16;
        if std::net::TcpListener::bind(("127.0.0.1", port)).is_ok() && reserve(port) {
            return Ok(port);
        }
    }
    anyhow::bail!("no free TCP port in {LISTEN_PORTS:?} on 127.0.0.1")
}

/// Waits until something listens on 127.0.0.1:`port`.
pub fn wait_listening(port: u16) -> anyhow::Result<()> {
    let start = Instant::now();
    while std::net::TcpStream::connect(("127.0.0.1", port)).is_err() {
        anyhow::ensure!(start.elapsed() < LISTEN_TIMEOUT, "nothing listened on port {port} within {LISTEN_TIMEOUT:?}");
        std::thread::sleep(Duration::from_millis(10));
    }
    Ok(())
}

/// The loopback endpoint of `port`.
pub fn loopback(port: u16) -> String {
    format!("tcp/127.0.0.1:{port}")
}
