//! Where a process the launcher started listens: it binds a port the system gives it
//! (`tcp/127.0.0.1:0`) and writes the endpoint it got to a file
//! ([`hil_common::session::NetworkArgs::endpoint_file`]), which the launcher waits for.
//! No port is ever probed and then handed out, so two runs (or tests) at once can never
//! be given the same one.

use super::roles::Role;
use std::path::Path;
use std::time::{Duration, Instant};

/// How long a process we started gets to start listening.
pub const LISTEN_TIMEOUT: Duration = Duration::from_secs(20);

/// Waits (bounded) for `role` to write where it listens to `file`; its first endpoint.
/// A role that exits first, or says nothing in time, is an error naming it and its log.
pub fn await_endpoint(role: &mut Role, file: &Path) -> anyhow::Result<String> {
    let start = Instant::now();
    loop {
        if let Some(ep) = std::fs::read_to_string(file).ok().and_then(|t| t.lines().next().map(str::to_owned)) {
            let _ = std::fs::remove_file(file);
            return Ok(ep);
        }
        if let Some(st) = role.child.try_wait()? {
            role.status = Some(st);
            let (words, _) = role.last_words();
            anyhow::bail!(
                "the {} {} before it listened (log {}): {}",
                role.name,
                super::roles::describe(&st),
                role.log.display(),
                words.join(" | ")
            );
        }
        anyhow::ensure!(
            start.elapsed() < LISTEN_TIMEOUT,
            "the {} did not listen within {LISTEN_TIMEOUT:?} (log {})",
            role.name,
            role.log.display()
        );
        std::thread::sleep(Duration::from_millis(5));
    }
}
