//! Ctrl-C for a child process in tests: SIGINT sent through Python, which every machine
//! that runs the tests has (a `kill` binary may be absent).

use std::process::Command;

/// Sends SIGINT to process `pid`; true when it was sent.
pub fn interrupt(pid: u32) -> bool {
    Command::new("python3")
        .args([
            "-c",
            &format!("import os, signal; os.kill({pid}, signal.SIGINT)"),
        ])
        .status()
        .is_ok_and(|s| s.success())
}
