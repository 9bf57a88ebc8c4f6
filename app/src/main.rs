//! The `ringside` binary: parses the command line and runs a sub-command or the GUI.

use std::process::ExitCode;

use clap::Parser;
use ringside_app::cli;

fn main() -> ExitCode {
    let args = cli::Cli::parse();
    match cli::run(args) {
        Ok(code) => code,
        Err(error) => {
            eprintln!("ringside: {}", ringside_app::error_text::error_text(&error));
            ExitCode::FAILURE
        }
    }
}
