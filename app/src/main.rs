//! The `ringside` binary: parses the command line and runs a sub-command or the GUI.

use std::process::ExitCode;

use clap::Parser;
use ringside_app::cli;

fn main() -> ExitCode {
    // Warnings and errors from every crate (a stopped predictor worker, the GEMM pool's
    // fallback, a worker's panic) reach stderr and the workstation's log window; RUST_LOG
    // picks other levels.
    ringside_app::logging::init();
    let args = cli::Cli::parse();
    match cli::run(args) {
        Ok(code) => code,
        Err(error) => {
            eprintln!("ringside: {}", ringside_app::error_text::error_text(&error));
            ExitCode::FAILURE
        }
    }
}
