//! Exit codes, decided in one place: every command exits [`EXIT_OK`], [`EXIT_FAILURE`],
//! [`EXIT_BAD_INPUT`], [`EXIT_ABORTED`] or 128 + the signal that stopped it, and
//! [`exit_code_of`] maps an error to its code.

/// Exit code of a command that ran as asked.
pub const EXIT_OK: u8 = 0;
/// Exit code of any error that is not bad input (I/O, Zenoh, a role that died).
pub const EXIT_FAILURE: u8 = 1;
/// Exit code of bad input: flags, scenario values, paths, a conflicting run or role.
pub const EXIT_BAD_INPUT: u8 = 2;
/// Exit code of a trial that ran but did not complete (aborted: ...).
pub const EXIT_ABORTED: u8 = 3;

/// Bad input found after parsing (a path, a conflicting peer): exits [`EXIT_BAD_INPUT`].
#[derive(Debug, thiserror::Error)]
#[error("{0}")]
pub struct BadInput(pub String);

/// The exit code for an error: [`EXIT_BAD_INPUT`] if bad input is behind it (a
/// [`crate::scenario::ScenarioError`], a [`BadInput`], a refused run folder, a Zenoh
/// config that does not parse, a second instance of a role, a role of another
/// scenario), 128 + the signal if a stop by signal interrupted a wait, [`EXIT_FAILURE`]
/// otherwise.
pub fn exit_code_of(e: &(dyn std::error::Error + 'static)) -> u8 {
    let mut cur = Some(e);
    while let Some(err) = cur {
        let bad = err.is::<crate::scenario::ScenarioError>()
            || err.is::<BadInput>()
            || err.downcast_ref::<crate::run_folder::FolderError>().is_some_and(|f| f.is_bad_input());
        #[cfg(feature = "zenoh")]
        let bad = bad
            || matches!(
                err.downcast_ref::<crate::session::SessionError>(),
                Some(
                    crate::session::SessionError::Config(_)
                        | crate::session::SessionError::Duplicate(_)
                        | crate::session::SessionError::Mismatch(_)
                )
            );
        if bad {
            return EXIT_BAD_INPUT;
        }
        #[cfg(feature = "zenoh")]
        if matches!(err.downcast_ref::<crate::session::SessionError>(), Some(crate::session::SessionError::Interrupted))
        {
            return exit_code_for_signal(crate::lifecycle::stop_signal().unwrap_or(libc::SIGTERM));
        }
        cur = err.source();
    }
    EXIT_FAILURE
}

pub use crate::lifecycle::exit_code_for_signal;

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn signal_exit_codes_follow_the_shell_convention() {
        assert_eq!(exit_code_for_signal(2), 130);
        assert_eq!(exit_code_for_signal(15), 143);
    }

    #[test]
    fn bad_input_is_found_behind_context() {
        let e: Box<dyn std::error::Error + 'static> = Box::new(BadInput("x".into()));
        assert_eq!(exit_code_of(e.as_ref()), EXIT_BAD_INPUT);
        let io = std::io::Error::other("disk");
        assert_eq!(exit_code_of(&io), EXIT_FAILURE);
    }

    /// A Zenoh config the user wrote is bad input; a session's file that a full disk
    /// would not take (its endpoint file) is not; a path through a file is the user's.
    #[cfg(feature = "zenoh")]
    #[test]
    fn a_full_disk_is_a_failure_a_bad_path_is_bad_input() {
        use crate::session::SessionError;
        assert_eq!(exit_code_of(&SessionError::Config("x".into())), EXIT_BAD_INPUT);
        assert_eq!(exit_code_of(&SessionError::Io("No space left on device".into())), EXIT_FAILURE);
        let dir = std::env::temp_dir().join(format!("hil-exit-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let file = dir.join("a-file");
        std::fs::write(&file, "").unwrap();
        let e = crate::run_folder::RunFolder::lock(&file.join("sub")).unwrap_err();
        assert_eq!(exit_code_of(&e), EXIT_BAD_INPUT, "{e}");
        let _ = std::fs::remove_dir_all(&dir);
    }
}
