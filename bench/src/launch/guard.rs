//! Nothing the launcher started outlives it, whatever kills it: a guardian process,
//! forked before the roles, holds the read end of a pipe whose only write end is the
//! launcher's. The launcher tells it each role's process (or process group, for a
//! user's command and whatever that started in the background); when the pipe closes,
//! because the launcher ended or was killed (even by SIGKILL, which no handler sees),
//! the guardian sends each SIGTERM (a role stops cleanly, a process group's background
//! processes go too), and SIGKILL to what is left 10 s later. The roles' own
//! parent-death signal reaches only the processes the launcher started itself, not
//! their children.

use std::os::fd::{AsRawFd, FromRawFd, OwnedFd};

/// After the launcher's death, how long (in 50-ms steps) the roles get to stop on SIGTERM
/// before SIGKILL: the launcher's own stop wind-down.
const GRACE_TICKS: u32 = (hil_common::waits::STOP_WIND_DOWN.as_millis() / 50) as u32;
/// The launcher ended normally: kill nothing.
const STAND_DOWN: libc::pid_t = 0;
/// Most processes one guardian watches (a run has at most four: router and roles).
const MAX_WATCHED: usize = 64;

/// The launcher's end of the guardian.
pub struct Guard {
    write: Option<OwnedFd>,
    pid: libc::pid_t,
}

impl Guard {
    /// Forks the guardian.
    pub fn start() -> std::io::Result<Guard> {
        let mut fds = [0; 2];
        // SAFETY: pipe2 fills two descriptors we then own; O_CLOEXEC keeps them out of the
        // roles, which are exec'd.
        if unsafe { libc::pipe2(fds.as_mut_ptr(), libc::O_CLOEXEC) } != 0 {
            return Err(std::io::Error::last_os_error());
        }
        // SAFETY: the descriptors are fresh and ours alone.
        let (read, write) = unsafe { (OwnedFd::from_raw_fd(fds[0]), OwnedFd::from_raw_fd(fds[1])) };
        // SAFETY: after fork the child calls only async-signal-safe functions (close,
        // signal, read, kill, _exit) and allocates nothing: the other threads of this
        // process do not exist in it.
        match unsafe { libc::fork() } {
            -1 => Err(std::io::Error::last_os_error()),
            0 => unsafe { guardian(read.as_raw_fd(), write.as_raw_fd()) },
            pid => {
                drop(read);
                Ok(Guard { write: Some(write), pid })
            }
        }
    }

    /// Watch `target`: a pid, or minus a process group's id.
    pub fn watch(&self, target: libc::pid_t) {
        let bytes = target.to_ne_bytes();
        if let Some(w) = &self.write {
            // SAFETY: a write of 4 bytes from a live buffer to our pipe (atomic: below
            // PIPE_BUF).
            unsafe { libc::write(w.as_raw_fd(), bytes.as_ptr().cast(), bytes.len()) };
        }
    }
}

impl Drop for Guard {
    /// The launcher is done with its roles (it killed and reaped them): the guardian
    /// exits without killing anything.
    fn drop(&mut self) {
        // the roles are reaped by now (their pids may be another's soon): stand down
        self.watch(STAND_DOWN);
        drop(self.write.take());
        let mut st = 0;
        // SAFETY: reaping our own child, which exits as soon as its pipe closes.
        unsafe { libc::waitpid(self.pid, &mut st, 0) };
    }
}

/// The guardian's life: read targets until the pipe closes, then kill them.
///
/// # Safety
/// Only in the child of a fork; never returns.
unsafe fn guardian(read: i32, write: i32) -> ! {
    unsafe {
        libc::close(write);
        // a Ctrl-C to the launcher's group, or a SIGTERM, is the launcher's to handle:
        // the guardian stays until its pipe closes
        for sig in [libc::SIGINT, libc::SIGTERM, libc::SIGHUP, libc::SIGPIPE] {
            libc::signal(sig, libc::SIG_IGN);
        }
        let mut watched = [0 as libc::pid_t; MAX_WATCHED];
        let mut n = 0;
        let mut buf = [0u8; 4];
        loop {
            let got = libc::read(read, buf.as_mut_ptr().cast(), buf.len());
            if got == 4 {
                if libc::pid_t::from_ne_bytes(buf) == STAND_DOWN {
                    libc::_exit(0);
                }
                if n < MAX_WATCHED {
                    watched[n] = libc::pid_t::from_ne_bytes(buf);
                    n += 1;
                }
                continue;
            }
            if got < 0 && *libc::__errno_location() == libc::EINTR {
                continue;
            }
            break;
        }
        // first the stop a role handles (it ends the trial and writes what it has; a
        // process group's background processes go with it), then, for what is left after
        // the grace, SIGKILL
        for t in &watched[..n] {
            libc::kill(*t, libc::SIGTERM);
        }
        let tick = libc::timespec { tv_sec: 0, tv_nsec: 50_000_000 };
        for _ in 0..GRACE_TICKS {
            if watched[..n].iter().all(|t| libc::kill(*t, 0) != 0) {
                libc::_exit(0);
            }
            libc::nanosleep(&tick, std::ptr::null_mut());
        }
        for t in &watched[..n] {
            libc::kill(*t, libc::SIGKILL);
        }
        libc::_exit(0)
    }
}
