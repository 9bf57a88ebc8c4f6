//! Command-line interface: argument definitions and dispatch to one module per sub-command.

mod annotate;
mod clean;
mod inspect;
mod synth;

use std::path::PathBuf;
use std::process::ExitCode;

use clap::{Parser, Subcommand};

/// Ringside: a motion-capture workstation for interactive boxing controllers.
#[derive(Debug, Parser)]
#[command(name = "ringside", version, about)]
pub struct Cli {
    /// What to do.
    #[command(subcommand)]
    pub command: Option<Command>,
}

/// Sub-commands.
#[derive(Debug, Subcommand)]
pub enum Command {
    /// Load capture files and report format, joints, roles, frames, units and warnings.
    Inspect(inspect::InspectArgs),
    /// Detect foot contacts, pin planted feet and fix root drift; report foot skating.
    Clean(clean::CleanArgs),
    /// Label punches and steps, print them with statistics, save the take file.
    Annotate(annotate::AnnotateArgs),
    /// Write a procedural sparring take (BVH, Xsens layout, 60 Hz) and its ground truth.
    Synth(synth::SynthArgs),
}

/// Runs the parsed command line.
pub fn run(cli: Cli) -> anyhow::Result<ExitCode> {
    match cli.command {
        Some(Command::Inspect(args)) => inspect::run(&args),
        Some(Command::Synth(args)) => synth::run(&args),
        Some(Command::Clean(args)) => clean::run(&args),
        Some(Command::Annotate(args)) => annotate::run(&args),
        None => {
            eprintln!(
                "The workstation GUI is not built yet. Inspect a capture instead:\n  ringside inspect {}",
                default_take().display()
            );
            Ok(ExitCode::from(2))
        }
    }
}

/// The shipped sample take, relative to the repository root.
pub fn default_take() -> PathBuf {
    PathBuf::from("sample_data/sparring_2min.bvh")
}
