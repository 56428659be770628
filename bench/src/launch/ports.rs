//! Where a process the launcher started listens: it binds a port the system gives it
//! (`tcp/127.0.0.1:0`) and writes the endpoint it got to a file
//! ([`hil_common::session::NetworkArgs::endpoint_file`]), which the launcher waits for.
//! No port is ever probed and then handed out, so two runs (or tests) at once can never
//! be given the same one.

use super::roles::Role;
use hil_common::waits::LISTEN_TIMEOUT;
use std::path::Path;
use std::time::{Duration, Instant};

/// The first endpoint a process wrote to its endpoint file, once it has.
pub fn endpoint_in(file: &Path) -> Option<String> {
    std::fs::read_to_string(file).ok().and_then(|t| t.lines().next().map(str::to_owned))
}

/// Waits (bounded by [`LISTEN_TIMEOUT`]) until `said` gives where `child` listens; a
/// child that exits first, or says nothing in time, is an error naming `what`.
pub fn await_said(
    what: &str,
    child: &mut std::process::Child,
    mut said: impl FnMut() -> Option<String>,
) -> anyhow::Result<Result<String, std::process::ExitStatus>> {
    let start = Instant::now();
    loop {
        if let Some(ep) = said() {
            return Ok(Ok(ep));
        }
        if let Some(st) = child.try_wait()? {
            return Ok(Err(st));
        }
        anyhow::ensure!(start.elapsed() < LISTEN_TIMEOUT, "{what} did not listen within {LISTEN_TIMEOUT:?}");
        std::thread::sleep(Duration::from_millis(5));
    }
}

/// Waits (bounded) for `role` to write where it listens to `file`; its first endpoint.
/// A role that exits first, or says nothing in time, is an error naming it and its log.
pub fn await_endpoint(role: &mut Role, file: &Path) -> anyhow::Result<String> {
    let what = format!("the {} (log {})", role.name, role.log.display());
    match await_said(&what, &mut role.child, || endpoint_in(file))? {
        Ok(ep) => {
            let _ = std::fs::remove_file(file);
            Ok(ep)
        }
        Err(st) => {
            role.status = Some(st);
            let (words, _) = role.last_words();
            anyhow::bail!("{what} {} before it listened: {}", super::roles::describe(&st), words.join(" | "))
        }
    }
}
