//! Signals as the roles get them: SIGINT and SIGTERM become one stop request, a second
//! SIGINT exits at once. In a test binary of its own, each case in a child process of
//! it: the flags are process-wide, and a child forked beside the library's other tests
//! would, until its exec, share the run-folder locks they hold.

use hil_common::lifecycle::{install_stop_handlers, stop_requested, stop_signal};

/// In a child process (this test binary again): `CHILD_ENV` names the signals to raise.
const CHILD_ENV: &str = "HILBENCH_LIFECYCLE_CHILD";

#[test]
fn signals_become_one_stop_request_and_a_second_sigint_exits() {
    if let Ok(signals) = std::env::var(CHILD_ENV) {
        install_stop_handlers().unwrap();
        assert!(!stop_requested());
        for sig in signals.split(',') {
            let sig = if sig == "INT" { libc::SIGINT } else { libc::SIGTERM };
            // SAFETY: raise(3) on this process, whose handlers are installed above
            unsafe { libc::raise(sig) };
        }
        println!("stop {} signal {:?}", stop_requested(), stop_signal());
        return;
    }
    let child = |signals: &str| {
        std::process::Command::new(std::env::current_exe().unwrap())
            .args(["--exact", "signals_become_one_stop_request_and_a_second_sigint_exits"])
            .args(["--nocapture", "--test-threads", "1"])
            .env(CHILD_ENV, signals)
            .output()
            .unwrap()
    };
    let said = |o: &std::process::Output| String::from_utf8_lossy(&o.stdout).into_owned();
    let term = child("TERM");
    assert!(term.status.success() && said(&term).contains("stop true signal Some(15)"), "{}", said(&term));
    // the launcher's SIGTERM, then the group's SIGINT: one stop, not a second Ctrl-C
    let term_int = child("TERM,INT");
    // and the stop's signal is the first: SIGTERM
    assert!(term_int.status.success() && said(&term_int).contains("stop true signal Some(15)"), "{}", said(&term_int));
    let int_int = child("INT,INT");
    assert_eq!(int_int.status.code(), Some(130), "a second SIGINT exits at once: {}", said(&int_int));
}
