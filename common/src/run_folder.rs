//! A run folder has one owner: the process that claims it holds an exclusive lock on
//! it for as long as it runs, and a folder that holds another run's files is refused
//! unless the caller asked to overwrite them. Files that readers rely on (the summary)
//! are written to a temporary name and renamed, so a reader sees all or nothing.

use std::fs::File;
use std::path::{Path, PathBuf};

/// The lock file of a run folder; it holds the owner's pid.
pub const LOCK_FILE: &str = ".hilbench.lock";

/// What a run leaves in its folder: a folder holding any of these holds a run.
pub const RUN_FILES: [&str; 14] = [
    "summary.json",
    "run.mcap",
    "scenario.toml",
    "arm.urdf",
    "endpoints.json",
    "errors.png",
    "errors.svg",
    "timing.png",
    "timing.svg",
    "plant.log",
    "controller.log",
    "monitor.log",
    "router.log",
    "secure",
];

#[derive(Debug, thiserror::Error)]
pub enum FolderError {
    #[error("run folder {path}: in use by another run (pid {holder}); give each run its own --out or --bench-id")]
    InUse { path: PathBuf, holder: String },
    #[error(
        "run folder {path}: holds another run's files ({files}); pass --overwrite to replace them, or choose another --out"
    )]
    NotEmpty { path: PathBuf, files: String },
    #[error("run folder {0}: exists and is not a folder")]
    NotAFolder(PathBuf),
    #[error("run folder {0}: a file stands where one of its parent folders should be")]
    UnderAFile(PathBuf),
    /// (`cause`, not a `source`: the message carries it, and a chain printed with `{:#}`
    /// would say it twice)
    #[error("run folder {path}: {cause}")]
    Io { path: PathBuf, cause: std::io::Error },
}

impl FolderError {
    /// Conflicts and wrong paths are the user's input; I/O failures are not.
    pub fn is_bad_input(&self) -> bool {
        !matches!(self, FolderError::Io { .. })
    }
}

/// A claimed run folder: the lock is held until this is dropped (or the process ends).
#[derive(Debug)]
pub struct RunFolder {
    pub path: PathBuf,
    _lock: File,
}

fn io(path: &Path) -> impl FnOnce(std::io::Error) -> FolderError + '_ {
    move |cause| FolderError::Io { path: path.to_owned(), cause }
}

impl RunFolder {
    /// Creates `path` if needed and takes its lock; refuses a folder in use by another
    /// run, or holding another run's files unless `overwrite` (which removes them).
    pub fn claim(path: &Path, overwrite: bool) -> Result<RunFolder, FolderError> {
        let folder = Self::lock(path)?;
        let present: Vec<&str> = RUN_FILES.iter().copied().filter(|f| path.join(f).exists()).collect();
        if !present.is_empty() {
            if !overwrite {
                return Err(FolderError::NotEmpty { path: path.to_owned(), files: present.join(", ") });
            }
            for f in present {
                let p = path.join(f);
                let removed = if p.is_dir() { std::fs::remove_dir_all(&p) } else { std::fs::remove_file(&p) };
                removed.map_err(io(&p))?;
            }
        }
        Ok(folder)
    }

    /// Creates `path` if needed and takes its lock, whatever it holds (a sweep folder,
    /// which a second sweep resumes).
    pub fn lock(path: &Path) -> Result<RunFolder, FolderError> {
        use std::io::{Read, Seek, Write};
        use std::os::fd::AsRawFd;
        create_folder(path)?;
        let lock_path = path.join(LOCK_FILE);
        let mut lock = std::fs::OpenOptions::new()
            .read(true)
            .write(true)
            .create(true)
            .truncate(false)
            .open(&lock_path)
            .map_err(io(&lock_path))?;
        // SAFETY: flock on a descriptor we own; no memory is shared with the kernel.
        if unsafe { libc::flock(lock.as_raw_fd(), libc::LOCK_EX | libc::LOCK_NB) } != 0 {
            let err = std::io::Error::last_os_error();
            if err.raw_os_error() != Some(libc::EWOULDBLOCK) {
                return Err(FolderError::Io { path: lock_path, cause: err });
            }
            let mut holder = String::new();
            let _ = lock.read_to_string(&mut holder);
            let holder = holder.trim().to_owned();
            return Err(FolderError::InUse {
                path: path.to_owned(),
                holder: if holder.is_empty() { "unknown".into() } else { holder },
            });
        }
        lock.set_len(0).and_then(|()| lock.rewind()).map_err(io(&lock_path))?;
        writeln!(lock, "{}", std::process::id()).map_err(io(&lock_path))?;
        Ok(RunFolder { path: path.to_owned(), _lock: lock })
    }
}

/// Creates the folder `path` and its parents (a command's `--out`), refusing as the
/// user's input a file where it, or one of its parents, should be.
pub fn create_folder(path: &Path) -> Result<(), FolderError> {
    if path.exists() && !path.is_dir() {
        return Err(FolderError::NotAFolder(path.to_owned()));
    }
    std::fs::create_dir_all(path).map_err(|cause| match cause.raw_os_error() {
        // a file where a parent folder should be (`--out afile/sub`)
        Some(libc::ENOTDIR) => FolderError::UnderAFile(path.to_owned()),
        _ => FolderError::Io { path: path.to_owned(), cause },
    })
}

/// Writes `bytes` to `path` through a temporary file in the same folder and a rename:
/// whoever reads `path` sees either nothing or a whole content. The temporary's name is
/// this write's own (the process and a count), and it is made new: two writers of one
/// path (two threads, two processes) do not write into each other's, and a file or a
/// link already under that name is left alone (the next count is taken), never written
/// through. A write that fails removes its temporary. Errors name `path`.
pub fn write_atomic(path: &Path, bytes: &[u8]) -> Result<(), FolderError> {
    use std::io::Write;
    use std::sync::atomic::{AtomicU64, Ordering};
    static WRITES: AtomicU64 = AtomicU64::new(0);
    /// Names tried before a folder full of others' temporaries is an error.
    const TRIES: u32 = 64;
    let name = path.file_name().map(|n| n.to_string_lossy().into_owned()).unwrap_or_default();
    let mut tries = 0;
    let (tmp, mut file) = loop {
        let own = WRITES.fetch_add(1, Ordering::Relaxed);
        let tmp = path.with_file_name(format!(".{name}.{}.{own}.tmp", std::process::id()));
        match std::fs::OpenOptions::new().write(true).create_new(true).open(&tmp) {
            Ok(file) => break (tmp, file),
            Err(e) if e.kind() == std::io::ErrorKind::AlreadyExists && tries < TRIES => tries += 1,
            Err(cause) => return Err(FolderError::Io { path: path.to_owned(), cause }),
        }
    };
    let written = file.write_all(bytes).and_then(|()| file.sync_all());
    if let Err(cause) = written.and_then(|()| std::fs::rename(&tmp, path)) {
        let _ = std::fs::remove_file(&tmp);
        return Err(FolderError::Io { path: path.to_owned(), cause });
    }
    Ok(())
}

/// The text of the file at `path`, at most `max_bytes` of it: one byte more is an error
/// of kind [`std::io::ErrorKind::FileTooLarge`] ("larger than N MiB", or N bytes), text that is not
/// UTF-8 one of kind `InvalidData`. A pipe reads as a file does (`/dev/stdin` after xacro);
/// `/dev/zero` stops at the bound instead of taking the memory.
pub fn read_at_most(path: &Path, max_bytes: u64) -> std::io::Result<String> {
    use std::io::{Error, ErrorKind, Read};
    let mut bytes = Vec::new();
    File::open(path)?.take(max_bytes.saturating_add(1)).read_to_end(&mut bytes)?;
    if bytes.len() as u64 > max_bytes {
        let bound = match max_bytes {
            b if b > 0 && b % (1 << 20) == 0 => format!("{} MiB", b >> 20),
            b => format!("{b} bytes"),
        };
        return Err(Error::new(ErrorKind::FileTooLarge, format!("larger than {bound}")));
    }
    String::from_utf8(bytes).map_err(|e| Error::new(ErrorKind::InvalidData, format!("not UTF-8 text: {e}")))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn fresh(name: &str) -> PathBuf {
        let d = std::env::temp_dir().join(format!("hil-folder-{name}-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&d);
        d
    }

    #[test]
    fn a_bounded_read_takes_the_bound_and_refuses_a_byte_more() {
        let d = fresh("bounded");
        std::fs::create_dir_all(&d).unwrap();
        let f = d.join("t.txt");
        std::fs::write(&f, vec![b'a'; 2 << 20]).unwrap();
        assert_eq!(read_at_most(&f, 2 << 20).unwrap().len(), 2 << 20);
        let e = read_at_most(&f, (2 << 20) - 1).unwrap_err();
        assert_eq!(e.kind(), std::io::ErrorKind::FileTooLarge);
        assert_eq!(e.to_string(), "larger than 2097151 bytes");
        std::fs::write(&f, [b'a', 0xff, b'b']).unwrap();
        assert_eq!(read_at_most(&f, 10).unwrap_err().kind(), std::io::ErrorKind::InvalidData);
        let e = read_at_most(Path::new("/dev/zero"), 1 << 20).unwrap_err();
        assert_eq!((e.kind(), e.to_string()), (std::io::ErrorKind::FileTooLarge, "larger than 1 MiB".into()));
        assert_eq!(read_at_most(&d.join("none"), 10).unwrap_err().kind(), std::io::ErrorKind::NotFound);
        let _ = std::fs::remove_dir_all(&d);
    }

    #[test]
    fn a_claimed_folder_is_refused_to_a_second_owner() {
        let d = fresh("twice");
        let first = RunFolder::claim(&d, false).expect("first claim");
        let second = RunFolder::claim(&d, false).expect_err("second claim must fail");
        assert!(matches!(&second, FolderError::InUse { holder, .. } if *holder == std::process::id().to_string()));
        drop(first);
        RunFolder::claim(&d, false).expect("free again once the owner is gone");
    }

    #[test]
    fn another_runs_files_need_overwrite() {
        let d = fresh("files");
        std::fs::create_dir_all(&d).unwrap();
        std::fs::write(d.join("summary.json"), "{}").unwrap();
        std::fs::write(d.join("notes.txt"), "mine").unwrap();
        let e = RunFolder::claim(&d, false).expect_err("a folder with a summary is another run's");
        assert!(e.to_string().contains("summary.json") && e.is_bad_input(), "{e}");
        RunFolder::claim(&d, true).expect("overwrite clears it");
        assert!(!d.join("summary.json").exists(), "the old summary is gone");
        assert!(d.join("notes.txt").exists(), "files that are not a run's are kept");
    }

    #[test]
    fn a_regular_file_is_not_a_run_folder() {
        let d = fresh("file");
        std::fs::write(&d, "x").unwrap();
        assert!(matches!(RunFolder::claim(&d, false), Err(FolderError::NotAFolder(_))));
    }

    #[test]
    fn atomic_writes_leave_no_temporary() {
        let d = fresh("atomic");
        std::fs::create_dir_all(&d).unwrap();
        write_atomic(&d.join("summary.json"), b"{\"a\":1}").unwrap();
        assert_eq!(std::fs::read_to_string(d.join("summary.json")).unwrap(), "{\"a\":1}");
        assert_eq!(std::fs::read_dir(&d).unwrap().count(), 1);
        let e = write_atomic(&d.join("missing").join("x.json"), b"1").expect_err("no such folder");
        assert!(e.to_string().contains("missing"), "{e}");
    }

    /// Four threads writing one file 200 times each: every write succeeds, the file
    /// holds one whole content, no temporary is left (with one temporary name for all,
    /// a writer's rename found its file renamed away by another, or renamed another's
    /// half-written one).
    #[test]
    fn concurrent_atomic_writes_of_one_file_are_each_whole() {
        let d = fresh("atomic-race");
        std::fs::create_dir_all(&d).unwrap();
        let path = d.join("summary.json");
        let contents: Vec<Vec<u8>> = (0..4u8).map(|t| vec![b'a' + t; 64 * 1024]).collect();
        std::thread::scope(|scope| {
            for c in &contents {
                let path = &path;
                scope.spawn(move || {
                    for _ in 0..200 {
                        write_atomic(path, c).unwrap();
                    }
                });
            }
        });
        let got = std::fs::read(&path).unwrap();
        assert!(contents.contains(&got), "a mixed or short file: {} bytes", got.len());
        assert_eq!(std::fs::read_dir(&d).unwrap().count(), 1);
    }
}
