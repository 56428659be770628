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
            use std::io::{BufRead, Write};
            for line in std::io::BufReader::new(stderr).lines() {
                let Ok(line) = line else { break };
                // what a role announces for the user (the Foxglove address) reaches them
                if line.contains(hil_monitor::foxglove::ANNOUNCE) {
                    hil_common::report!("hilbench: {line}");
                }
                let written = writeln!(file, "{line}");
                let mut heard = h.lock().unwrap_or_else(std::sync::PoisonError::into_inner);
                if let Err(e) = written {
                    heard.log_error.get_or_insert(e.to_string());
                }
                heard.tail.push_back(line);
                if heard.tail.len() > TAIL_LINES {
                    heard.tail.pop_front();
                }
            }
        })
    });
    Ok(Role { name, child, status: None, log: log.to_owned(), heard, tee, group, cpus })
}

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
        if let Some(t) = self.tee.take() {
            let _ = t.join();
        }
        let heard = self.heard.lock().unwrap_or_else(std::sync::PoisonError::into_inner);
        (heard.tail.iter().cloned().collect(), heard.log_error.clone())
    }

    /// Kills the role (if it runs) and reaps it; a user's command's whole process group
    /// too, whatever its shell left behind.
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
}

impl Drop for Started {
    fn drop(&mut self) {
        for r in &mut self.roles {
            r.kill();
        }
    }
}

/// "exited with code 3", "killed by signal 9".
pub fn describe(st: &ExitStatus) -> String {
    use std::os::unix::process::ExitStatusExt;
    match (st.code(), st.signal()) {
        (Some(c), _) => format!("exited with code {c}"),
        (None, Some(s)) => format!("killed by signal {s}"),
        _ => "ended".into(),
    }
}
