//! The processes a launcher starts: each ends with the launcher (parent-death signal),
//! each one's stderr is copied to its log by the launcher (so that what a role says
//! reaches the user even when its log cannot be written), and the [`Started`] guard
//! stops whatever is still running on every exit path.

use super::affinity::CpuSet;
use anyhow::Context;
use std::collections::VecDeque;
use std::path::{Path, PathBuf};
use std::process::{Child, Command, ExitStatus, Stdio};
use std::sync::{Arc, Mutex};

/// Lines of a role's stderr the launcher keeps to show when the role fails.
const TAIL_LINES: usize = 12;

/// What the launcher heard from one role.
#[derive(Debug, Default)]
struct Heard {
    tail: VecDeque<String>,
    /// The first error writing the role's log, if any.
    log_error: Option<String>,
}

/// One process started by the launcher.
pub struct Role {
    pub name: &'static str,
    pub child: Child,
    pub status: Option<ExitStatus>,
    pub log: PathBuf,
    heard: Arc<Mutex<Heard>>,
    tee: Option<std::thread::JoinHandle<()>>,
    /// The role leads a process group of its own (a user's command): signals go to it.
    group: bool,
    /// The CPUs it was confined to (empty: wherever the scheduler puts it).
    pub cpus: CpuSet,
}

/// Starts `exe NAME ARGS`, its stderr copied to `log`; it gets SIGTERM if we die. A
/// `nice` above 0 lowers the whole process's priority from its first instruction (every
/// thread it starts inherits it); a non-empty `cpus` confines it to those CPUs the same
/// way.
pub fn spawn(
    exe: &Path,
    name: &'static str,
    args: &[String],
    env: &[(String, String)],
    log: &Path,
    nice: i32,
    cpus: CpuSet,
) -> anyhow::Result<Role> {
    let mut cmd = Command::new(exe);
    cmd.arg(name).args(args);
    if nice > 0 || !cpus.is_empty() {
        use std::os::unix::process::CommandExt;
        let set = cpus.to_libc();
        let pin = !cpus.is_empty();
        // SAFETY: setpriority and sched_setaffinity are plain system calls (async-signal-
        // safe, no allocation; the set was built before the fork). A failure leaves the
        // priority or the CPUs as they were, which is harmless.
        unsafe {
            cmd.pre_exec(move || {
                if nice > 0 {
                    libc::setpriority(libc::PRIO_PROCESS, 0, nice);
                }
                if pin {
                    libc::sched_setaffinity(0, std::mem::size_of::<libc::cpu_set_t>(), &set);
                }
                Ok(())
            });
        }
    }
    start(cmd, name, env, log, false, cpus)
}

/// Starts a user's shell command in the role `name` (`sh -c COMMAND`), in a process
/// group of its own, so that stopping it reaches whatever it started.
pub fn spawn_shell(name: &'static str, command: &str, env: &[(String, String)], log: &Path) -> anyhow::Result<Role> {
    let mut cmd = Command::new("sh");
    cmd.arg("-c").arg(command);
    start(cmd, name, env, log, true, CpuSet::default())
}

fn start(
    mut cmd: Command,
    name: &'static str,
    env: &[(String, String)],
    log: &Path,
    group: bool,
    cpus: CpuSet,
) -> anyhow::Result<Role> {
    use std::os::unix::process::CommandExt;
    let mut file = std::fs::File::create(log).with_context(|| format!("creating {}", log.display()))?;
    cmd.envs(env.iter().cloned()).stdin(Stdio::null()).stdout(Stdio::null()).stderr(Stdio::piped());
    if group {
        cmd.process_group(0);
    }
    hil_common::lifecycle::end_with_parent(&mut cmd);
    let mut child = cmd.spawn().with_context(|| format!("starting the {name}"))?;
    let heard = Arc::new(Mutex::new(Heard::default()));
    let stderr = child.stderr.take();
    let h = heard.clone();
    let tee = stderr.map(|stderr| {
        std::thread::spawn(move || {
            copy_log(stderr, &mut file, &h);
        })
    });
    Ok(Role { name, child, status: None, log: log.to_owned(), heard, tee, group, cpus })
}

/// Most bytes of a role's stderr the launcher writes to its log; past it the log says
/// it was cut and the rest is read and dropped (the role never blocks on its stderr).
pub const LOG_CAP_BYTES: u64 = 64 << 20;
/// Longest line kept whole: a longer one is written in pieces of this size.
const LINE_PIECE_BYTES: usize = 64 << 10;

/// Copies a role's stderr into its log, as bytes (invalid UTF-8 included, written as
/// is), in bounded pieces, up to [`LOG_CAP_BYTES`]; keeps its last lines (lossily
/// decoded) for the user. Reads to the end whatever happens to the log, so that the
/// role never gets SIGPIPE from us.
fn copy_log(stderr: impl std::io::Read, file: &mut std::fs::File, heard: &Mutex<Heard>) {
    use std::io::{BufRead, Write};
    let mut r = std::io::BufReader::new(stderr);
    let mut written = 0u64;
    let mut piece = Vec::new();
    loop {
        piece.clear();
        match std::io::Read::take(&mut r, LINE_PIECE_BYTES as u64).read_until(b'\n', &mut piece) {
            Ok(0) | Err(_) => break,
            Ok(_) => {}
        }
        let line = String::from_utf8_lossy(&piece).trim_end_matches('\n').to_owned();
        // what a role announces for the user (the Foxglove address) reaches them
        if line.contains(hil_monitor::foxglove::ANNOUNCE) {
            hil_common::report!("hilbench: {line}");
        }
        let mut h = heard.lock().unwrap_or_else(std::sync::PoisonError::into_inner);
        if written < LOG_CAP_BYTES {
            written += piece.len() as u64;
            let mut res = file.write_all(&piece);
            if !piece.ends_with(b"\n") && piece.len() < LINE_PIECE_BYTES {
                res = res.and_then(|()| file.write_all(b"\n"));
            }
            if written >= LOG_CAP_BYTES {
                res = res.and_then(|()| {
                    writeln!(file, "[hilbench: log cut at {LOG_CAP_BYTES} bytes; the rest was dropped]")
                });
            }
            if let Err(e) = res {
                h.log_error.get_or_insert(e.to_string());
            }
        }
        h.tail.push_back(line);
        if h.tail.len() > TAIL_LINES {
            h.tail.pop_front();
        }
    }
}

/// How long the launcher waits for a role's stderr to close after the role ended (a
/// process the role left behind may hold it open).
const TEE_WAIT: std::time::Duration = std::time::Duration::from_secs(2);

impl Role {
    pub fn pid(&self) -> u32 {
        self.child.id()
    }

    /// Sends `sig` to the role if it still runs.
    pub fn signal(&self, sig: i32) {
        if self.status.is_none() {
            let pid = self.child.id() as libc::pid_t;
            // SAFETY: kill(2) on the pid (or group) of a child we have not reaped yet.
            unsafe { libc::kill(if self.group { -pid } else { pid }, sig) };
        }
    }

    /// What the role said last, and whether its log is missing some of it (the last
    /// lines of its stderr, for the user when the role failed).
    pub fn last_words(&mut self) -> (Vec<String>, Option<String>) {
        // the copy ends when the role's stderr closes; a process it left behind may hold
        // it open (`sleep 1000 &` in a command): then what was heard by now is all
        let waited = std::time::Instant::now();
        while self.tee.as_ref().is_some_and(|t| !t.is_finished()) && waited.elapsed() < TEE_WAIT {
            std::thread::sleep(std::time::Duration::from_millis(5));
        }
        if let Some(t) = self.tee.take_if(|t| t.is_finished()) {
            let _ = t.join();
        }
        let heard = self.heard.lock().unwrap_or_else(std::sync::PoisonError::into_inner);
        (heard.tail.iter().cloned().collect(), heard.log_error.clone())
    }

    /// Kills the role (if it runs) and reaps it; a user's command's whole process group
    /// too, whatever its shell left behind.
    /// What the guardian must kill of this role: its process group, or its process.
    pub fn target(&self) -> libc::pid_t {
        let pid = self.child.id() as libc::pid_t;
        if self.group { -pid } else { pid }
    }

    pub fn kill(&mut self) -> Option<ExitStatus> {
        if self.group {
            // SAFETY: kill(2) on the process group this role led; ESRCH if it is empty.
            unsafe { libc::kill(-(self.child.id() as libc::pid_t), libc::SIGKILL) };
        }
        if self.status.is_none() {
            let _ = self.child.kill();
            self.status = self.child.wait().ok();
        }
        self.status
    }
}

/// Every process a launch started; dropping it kills and reaps whatever still runs.
#[derive(Default)]
pub struct Started {
    pub roles: Vec<Role>,
    /// Kills what is left of the roles if the launcher dies ([`super::guard`]).
    pub guard: Option<super::guard::Guard>,
}

impl Started {
    /// A role started: the guardian watches it from now on.
    pub fn push(&mut self, role: Role) {
        if let Some(g) = &self.guard {
            g.watch(role.target());
        }
        self.roles.push(role);
    }
}

impl Drop for Started {
    fn drop(&mut self) {
        for r in &mut self.roles {
            r.kill();
        }
    }
}

/// What became of a process, after its name: "exited with code 3", "was killed by
/// signal 9".
pub fn describe(st: &ExitStatus) -> String {
    use std::os::unix::process::ExitStatusExt;
    match (st.code(), st.signal()) {
        (Some(c), _) => format!("exited with code {c}"),
        (None, Some(s)) => format!("was killed by signal {s}"),
        _ => "ended".into(),
    }
}

/// [`describe`] in parentheses, after what ended it: "(exited with code 143)",
/// "(killed by signal 9)".
pub fn describe_aside(st: &ExitStatus) -> String {
    format!("({})", describe(st).trim_start_matches("was "))
}
