//! How every process of the bench lives and ends: stop requests by signal, roles that
//! end with their launcher, and reports on stderr that never panic (exit codes:
//! [`crate::exit`]).
//!
//! SIGINT and SIGTERM do not kill a process of the bench: they set one flag
//! ([`stop_requested`]) that each process turns into a clean stop (the plant ends the
//! trial at the next tick, the monitor closes the recording and writes the summary).
//! A second SIGINT ends the process at once.

use std::sync::atomic::{AtomicBool, AtomicUsize, Ordering};
use std::sync::{Arc, LazyLock};

/// After a stop request, how long the controller and the monitor go on (answering,
/// collecting) so that the plant can end the trial and its end event arrive.
pub const STOP_GRACE: std::time::Duration = std::time::Duration::from_secs(3);

static STOP: LazyLock<Arc<AtomicBool>> = LazyLock::new(|| Arc::new(AtomicBool::new(false)));
static SIGNAL: LazyLock<Arc<AtomicUsize>> = LazyLock::new(|| Arc::new(AtomicUsize::new(0)));
/// A SIGINT has been seen: only a second one exits at once. (When any stop armed the
/// exit, a Ctrl-C to the whole process group killed roles silently: the launcher
/// forwards the stop as SIGTERM, and a role that handled that SIGTERM before the
/// group's SIGINT took the SIGINT for a second one.)
static INTERRUPTED: LazyLock<Arc<AtomicBool>> = LazyLock::new(|| Arc::new(AtomicBool::new(false)));

/// Turns SIGINT, SIGTERM and SIGHUP (a closed terminal or ssh session) into a stop
/// request (a second SIGINT exits at once, code 130). SIGHUP only where it is not
/// ignored: a command started under `nohup` outlives its terminal, as the user asked.
/// Idempotent: a second call does nothing.
pub fn install_stop_handlers() -> std::io::Result<()> {
    use signal_hook::consts::{SIGHUP, SIGINT, SIGTERM};
    static INSTALLED: AtomicBool = AtomicBool::new(false);
    if INSTALLED.swap(true, Ordering::SeqCst) {
        return Ok(());
    }
    // order matters: the exit sees the flag as it was before this signal
    let said: &'static [u8] = Box::leak(second_interrupt_line().into_bytes().into_boxed_slice());
    let seen = INTERRUPTED.clone();
    // SAFETY: the action only loads an atomic, writes a prepared buffer to stderr and
    // calls _exit: all async-signal-safe
    unsafe {
        signal_hook::low_level::register(SIGINT, move || {
            if seen.load(Ordering::SeqCst) {
                libc::write(2, said.as_ptr().cast(), said.len());
                libc::_exit(130);
            }
        })
    }?;
    signal_hook::flag::register(SIGINT, INTERRUPTED.clone())?;
    let hangup = (!is_ignored(SIGHUP)).then_some(SIGHUP);
    for sig in [SIGINT, SIGTERM].into_iter().chain(hangup) {
        // the first signal is the stop's (SIGTERM then SIGINT: stopped by SIGTERM)
        let first = SIGNAL.clone();
        // SAFETY: the action only does a compare-exchange on an atomic: async-signal-safe
        unsafe {
            signal_hook::low_level::register(sig, move || {
                let _ = first.compare_exchange(0, sig as usize, Ordering::SeqCst, Ordering::SeqCst);
            })
        }?;
        signal_hook::flag::register(sig, STOP.clone())?;
    }
    Ok(())
}

/// What a second SIGINT says as it ends the process at once: the process by its command
/// (`hilbench run`, `plant`), and what is left undone.
fn second_interrupt_line() -> String {
    let args: Vec<String> = std::env::args_os().take(2).map(|a| a.to_string_lossy().into_owned()).collect();
    let program = args.first().map(|a| a.rsplit('/').next().unwrap_or(a).to_owned()).unwrap_or_default();
    let name = match args.get(1) {
        Some(sub) if program == "hilbench" && !sub.starts_with('-') => format!("{program} {sub}"),
        _ => program,
    };
    // `hilbench` alone is `hilbench run`; these launch roles, which their guard ends
    let launches =
        name == "hilbench" || ["run", "sweep", "soak", "perf"].iter().any(|c| name == format!("hilbench {c}"));
    let undone = if launches {
        "its roles are ended by its guard, SIGTERM then SIGKILL 10 s later: a summary may be missing, a recording \
         cut short"
    } else {
        "no summary written; a recording is cut short"
    };
    format!("{name}: a second SIGINT: ended at once, without a clean stop ({undone})\n")
}

/// The process ignores `sig` (as `nohup` makes it ignore SIGHUP).
fn is_ignored(sig: i32) -> bool {
    // SAFETY: sigaction with no new action only reads the current one into `old`.
    let mut old: libc::sigaction = unsafe { std::mem::zeroed() };
    unsafe { libc::sigaction(sig, std::ptr::null(), &mut old) == 0 && old.sa_sigaction == libc::SIG_IGN }
}

/// A stop was requested (by a signal, or by [`request_stop`]).
pub fn stop_requested() -> bool {
    STOP.load(Ordering::Relaxed)
}

/// Requests a stop from inside the process (as a signal would).
pub fn request_stop() {
    STOP.store(true, Ordering::Relaxed);
}

/// The signal that asked for the stop, if one did.
pub fn stop_signal() -> Option<i32> {
    match SIGNAL.load(Ordering::Relaxed) {
        0 => None,
        s => Some(s as i32),
    }
}

/// The conventional exit code of a process ended by signal `sig` (128 + sig).
pub fn exit_code_for_signal(sig: i32) -> u8 {
    (128 + sig.clamp(1, 127)) as u8
}

/// For a command that computes without polling [`stop_requested`] (`analyze`,
/// `replay`, `rerun`, `dynamics`: they write nothing but their output): a watcher thread
/// that ends the process on a stop request, saying so, with 128 + the signal (a
/// half-done analysis is no result, and a stop must not wait minutes for one).
pub fn exit_on_stop() {
    watch_stop(Arc::new(AtomicBool::new(false)), "no result");
}

/// A thread that, until `done` is set, ends the process on a stop request: it says so
/// (`what` is left undone) and exits with 128 + the signal.
fn watch_stop(done: Arc<AtomicBool>, what: &'static str) {
    let _ = std::thread::Builder::new().name("stop-watcher".into()).spawn(move || {
        while !done.load(Ordering::SeqCst) {
            if stop_requested() {
                let sig = stop_signal().unwrap_or(libc::SIGTERM);
                crate::report!("hilbench: stopped by signal {sig}: {what}");
                std::process::exit(i32::from(exit_code_for_signal(sig)));
            }
            std::thread::sleep(std::time::Duration::from_millis(20));
        }
    });
}

/// While it lives, a stop request ends the process as [`exit_on_stop`] does: for the
/// reads that block without polling [`stop_requested`] (a scenario's arm from a FIFO
/// nobody writes to waits in `open`, as `cat` would), so that a signal still stops them.
/// Dropped, the process goes back to polling the flag itself.
pub struct ExitOnStop(Arc<AtomicBool>);

impl Drop for ExitOnStop {
    fn drop(&mut self) {
        self.0.store(true, Ordering::SeqCst);
    }
}

/// [`ExitOnStop`] from now until it is dropped.
pub fn exit_on_stop_while() -> ExitOnStop {
    let done = Arc::new(AtomicBool::new(false));
    watch_stop(done.clone(), "nothing started");
    ExitOnStop(done)
}

/// The child started by `cmd` gets SIGTERM when this thread's process dies, even by
/// SIGKILL (Linux's parent-death signal): a role never outlives its launcher. Call from
/// the thread that will wait for the child (the signal follows the forking thread).
pub fn end_with_parent(cmd: &mut std::process::Command) {
    use std::os::unix::process::CommandExt;
    // SAFETY: getpid, prctl, getppid and raise are async-signal-safe; nothing allocates.
    let parent = unsafe { libc::getpid() };
    unsafe {
        cmd.pre_exec(move || {
            if libc::prctl(libc::PR_SET_PDEATHSIG, libc::SIGTERM as libc::c_ulong, 0, 0, 0) != 0 {
                return Err(std::io::Error::last_os_error());
            }
            // the parent may have died between fork and prctl
            if libc::getppid() != parent {
                libc::raise(libc::SIGTERM);
            }
            Ok(())
        });
    }
}

/// Writes one line to stderr; a closed or full stderr (a log on a full disk) is ignored
/// instead of panicking as `eprintln!` does.
pub fn report(line: std::fmt::Arguments<'_>) {
    use std::io::Write;
    let mut err = std::io::stderr().lock();
    let _ = err.write_fmt(line).and_then(|()| err.write_all(b"\n"));
}

/// `report!("...", args)`: [`report`] with `format!`'s syntax.
#[macro_export]
macro_rules! report {
    ($($t:tt)*) => { $crate::lifecycle::report(format_args!($($t)*)) };
}
