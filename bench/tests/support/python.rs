//! The tests' own Python: a virtual environment under the build's target folder, made
//! once from `bench/tests/python/requirements.txt` (every package pinned, every file's
//! hash checked by pip) and reused by every later test and run. Nothing needs to be
//! pip-installed by hand: python3 with its venv module is all a machine must have.

use std::path::{Path, PathBuf};
use std::process::Command;

/// The pinned requirements, with hashes.
const REQUIREMENTS: &str = include_str!("../python/requirements.txt");

/// Set to an interpreter that already has the packages, to skip the venv.
pub const PYTHON_ENV: &str = "HILBENCH_TEST_PYTHON";

/// The interpreter of the tests' Python environment, made on first use (under a file
/// lock, so that test binaries and threads running at once make it once).
pub fn python() -> PathBuf {
    if let Ok(p) = std::env::var(PYTHON_ENV) {
        return PathBuf::from(p);
    }
    static ONCE: std::sync::OnceLock<PathBuf> = std::sync::OnceLock::new();
    ONCE.get_or_init(|| make_venv().unwrap_or_else(|e| panic!("the tests' Python environment: {e}"))).clone()
}

/// `python()` as a string, for shell command lines (`--controller-cmd`).
pub fn python_str() -> String {
    python().display().to_string()
}

/// The venv's folder: named by the requirements' hash, so that a change of pins makes
/// a new one.
fn venv_dir() -> PathBuf {
    let digest = hil_common::digest::fnv1a_64(REQUIREMENTS.as_bytes());
    PathBuf::from(env!("CARGO_TARGET_TMPDIR")).join(format!("python-{digest:016x}"))
}

fn make_venv() -> Result<PathBuf, String> {
    let dir = venv_dir();
    let interpreter = dir.join("bin").join("python");
    let ready = dir.join("ready");
    std::fs::create_dir_all(dir.parent().unwrap()).map_err(|e| format!("creating {}: {e}", dir.display()))?;
    let _lock = FileLock::take(&dir.with_extension("lock"))?;
    if ready.exists() {
        return Ok(interpreter);
    }
    let _ = std::fs::remove_dir_all(&dir);
    say(&format!("making the tests' Python environment in {} (once; about 15 s)", dir.display()));
    let venv = Command::new("python3").args(["-m", "venv"]).arg(&dir).output().map_err(|e| {
        format!("cannot run python3 ({e}): the tests need Python 3.9 or later with its venv module (Debian: apt install python3 python3-venv)")
    })?;
    if !venv.status.success() {
        return Err(format!(
            "`python3 -m venv` failed: install Python's venv module (Debian: apt install python3-venv): {}",
            String::from_utf8_lossy(&venv.stderr).trim()
        ));
    }
    let requirements = dir.join("requirements.txt");
    std::fs::write(&requirements, REQUIREMENTS).map_err(|e| format!("writing {}: {e}", requirements.display()))?;
    let pip = Command::new(&interpreter)
        .args(["-m", "pip", "install", "--quiet", "--disable-pip-version-check", "--require-hashes", "-r"])
        .arg(&requirements)
        .output()
        .map_err(|e| format!("running pip: {e}"))?;
    if !pip.status.success() {
        return Err(format!(
            "pip could not install bench/tests/python/requirements.txt (is PyPI reachable?): {}",
            String::from_utf8_lossy(&pip.stderr).trim()
        ));
    }
    std::fs::write(&ready, b"").map_err(|e| format!("writing {}: {e}", ready.display()))?;
    say("the tests' Python environment is ready");
    Ok(interpreter)
}

/// Says something on the real stderr, past the test harness's capture.
fn say(what: &str) {
    use std::io::Write;
    let _ = writeln!(std::io::stderr(), "hilbench tests: {what}");
}

/// An exclusive lock on a file (flock), released on drop.
struct FileLock(std::fs::File);

impl FileLock {
    fn take(path: &Path) -> Result<FileLock, String> {
        use std::os::fd::AsRawFd;
        let f = std::fs::OpenOptions::new()
            .create(true)
            .truncate(false)
            .write(true)
            .open(path)
            .map_err(|e| format!("opening {}: {e}", path.display()))?;
        // SAFETY: flock(2) on a descriptor this struct owns
        if unsafe { libc::flock(f.as_raw_fd(), libc::LOCK_EX) } != 0 {
            return Err(format!("locking {}: {}", path.display(), std::io::Error::last_os_error()));
        }
        Ok(FileLock(f))
    }
}

impl Drop for FileLock {
    fn drop(&mut self) {
        use std::os::fd::AsRawFd;
        // SAFETY: as in take
        unsafe { libc::flock(self.0.as_raw_fd(), libc::LOCK_UN) };
    }
}
