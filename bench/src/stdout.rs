//! A command's result on stdout.
//!
//! `println!` panics when stdout cannot take the text (`> /dev/full`, a log on a full
//! disk): exit 101 and a backtrace, where the result was lost. Every command prints its
//! result here instead: a failed write is an error naming stdout (exit 1). A closed pipe
//! (`| head`) still ends the process by SIGPIPE, as it does any Unix tool.

use std::io::Write;

/// Writes `text` to stdout and flushes it, or says why it could not. After a stop by
/// signal (a terminal hung up: its stdout then fails with EIO) the failure is said and
/// the command keeps its signal's exit code.
pub fn print_out(text: &str) -> anyhow::Result<()> {
    let mut out = std::io::stdout().lock();
    match out.write_all(text.as_bytes()).and_then(|()| out.flush()) {
        Ok(()) => Ok(()),
        Err(e) if hil_common::lifecycle::stop_signal().is_some() => {
            hil_common::report!("hilbench: writing the result to stdout: {e}");
            Ok(())
        }
        Err(e) => Err(anyhow::anyhow!("writing the result to stdout: {e}")),
    }
}

/// A result as pretty JSON (`json`) or as the text `text` gives for it.
pub fn print_result<T: serde::Serialize>(json: bool, value: &T, text: impl FnOnce(&T) -> String) -> anyhow::Result<()> {
    if json { print_out(&(serde_json::to_string_pretty(value)? + "\n")) } else { print_out(&text(value)) }
}
