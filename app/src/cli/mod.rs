//! Command-line interface: argument definitions and dispatch to one module per sub-command.

pub mod annotate;
pub mod clean;
pub mod control_args;
pub mod dataset;
pub mod evaluate;
pub mod export;
pub mod gating;
pub mod inspect;
pub mod outputs;
pub mod serve;
pub mod sweep;
pub mod synth;
pub mod train;
pub mod train_trace;

use std::path::PathBuf;
use std::process::ExitCode;

use clap::{Parser, Subcommand};

/// Ringside: a motion-capture workstation for interactive boxing controllers.
///
/// With no sub-command, opens the workstation on FILE (else the last take, else the
/// shipped sample take).
#[derive(Debug, Parser)]
#[command(
    name = "ringside",
    version,
    about,
    args_conflicts_with_subcommands = true
)]
pub struct Cli {
    /// What to do.
    #[command(subcommand)]
    pub command: Option<Command>,
    /// A capture to open in the workstation.
    pub file: Option<PathBuf>,
    /// Render the default take, save a PNG of the window here, and exit (1 = not blank).
    #[arg(long)]
    pub screenshot: Option<PathBuf>,
    /// A model to drive in the Drive tab (instead of choosing it in a file dialog).
    #[arg(long)]
    pub model: Option<PathBuf>,
    /// The side panel's tab to open on (with `--screenshot`, the tab pictured).
    #[arg(long, value_enum)]
    pub tab: Option<crate::gui::app::Tab>,
    /// The window's size in points, `WIDTHxHEIGHT` (default `1400x860`).
    #[arg(long, value_parser = parse_window_size)]
    pub window: Option<[f32; 2]>,
}

/// `800x500` as [800, 500]: each side a number of points from 200 to 10,000.
fn parse_window_size(text: &str) -> Result<[f32; 2], String> {
    let (w, h) = text
        .split_once(['x', 'X'])
        .ok_or_else(|| format!("`{text}`: expected WIDTHxHEIGHT, such as 800x500"))?;
    let side = |s: &str, what: &str| -> Result<f32, String> {
        let v: f32 = s
            .trim()
            .parse()
            .map_err(|_| format!("`{text}`: the {what} `{s}` is not a number"))?;
        if (200.0..=10_000.0).contains(&v) {
            Ok(v)
        } else {
            Err(format!("`{text}`: the {what} must be 200 to 10000 points"))
        }
    };
    Ok([side(w, "width")?, side(h, "height")?])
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
    /// Build a training set (X, G, Y as .npy with a JSON header) from labelled takes.
    Dataset(dataset::DatasetArgs),
    /// Train a Mode-Adaptive Neural Network on a dataset folder.
    Train(train::TrainArgs),
    /// Run the thesis' punch and stepping protocols for a trained model (PA, PE, SPE, FSE).
    Evaluate(evaluate::EvaluateArgs),
    /// Mean expert activation per label class over a recorded take, and per-frame CSV.
    Gating(gating::GatingArgs),
    /// Train and evaluate every (w, fs) window of the thesis' punch and stepping tables;
    /// resumable.
    Sweep(sweep::SweepArgs),
    /// Serve the controller over WebSocket (JSON, one message per frame) for game engines
    /// and scripts; loopback only unless `--listen` says otherwise.
    Serve(serve::ServeArgs),
    /// Hand a trained model to a game engine (ONNX).
    Export(export::ExportArgs),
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
        Some(Command::Dataset(args)) => dataset::run(&args),
        Some(Command::Train(args)) => train::run(&args),
        Some(Command::Evaluate(args)) => evaluate::run(&args),
        Some(Command::Gating(args)) => gating::run(&args),
        Some(Command::Sweep(args)) => sweep::run(&args),
        Some(Command::Serve(args)) => serve::run(&args),
        Some(Command::Export(args)) => export::run(&args),
        None => crate::gui::run(cli.file, cli.screenshot, cli.model, cli.tab, cli.window),
    }
}

/// A capture opened with its take file, as the commands that need labels open it.
pub struct LabelledTake {
    /// The normalized capture.
    pub capture: ringside_core::Capture,
    /// Its fingerprint.
    pub fingerprint: ringside_core::io::take::Fingerprint,
    /// The take file (labels, cleanup).
    pub take: ringside_core::io::take::TakeFile,
    /// The clip the take file's cleanup makes of it (the capture's own with cleanup off).
    pub clip: ringside_core::Clip,
    /// That clip's foot contacts.
    pub contacts: ringside_core::cleanup::contacts::ContactTrack,
    /// The labels inside that clip, in its frames (the take file holds source frames).
    pub labels: Vec<ringside_core::annotate::Label>,
}

impl LabelledTake {
    /// The take as the pipeline takes it, named `name`.
    #[must_use]
    pub fn as_labelled<'a>(
        &'a self,
        name: &'a str,
    ) -> ringside_core::features::dataset::LabelledClip<'a> {
        ringside_core::features::dataset::LabelledClip {
            name,
            clip: &self.clip,
            roles: &self.capture.roles,
            contacts: &self.contacts,
            labels: &self.labels,
            fingerprint: Some(&self.fingerprint),
        }
    }
}

/// Reads a small text file (a params, role map or target file): anything that is not a
/// regular file (a folder, a named pipe, a device) or holds over 64 MB is refused with its
/// path before it is read (see [`ringside_core::io::regular_file::read_small_text`]).
pub fn read_text_file(path: &std::path::Path) -> anyhow::Result<String> {
    use anyhow::Context as _;
    ringside_core::io::regular_file::read_small_text(path)
        .with_context(|| path.display().to_string())
}

/// Load options with the role map of `--roles FILE`, if given (a JSON object of joint name
/// to role, or a named map; see docs/commands.md).
pub fn load_options(roles: Option<&std::path::Path>) -> anyhow::Result<ringside_core::LoadOptions> {
    use anyhow::Context as _;
    let mut options = ringside_core::LoadOptions::default();
    if let Some(path) = roles {
        let text = read_text_file(path).context("the role map")?;
        let map = ringside_core::RoleMap::from_json(&text)
            .map_err(|e| anyhow::anyhow!("{}: {e}", path.display()))?;
        options.role_map = Some(map);
    }
    Ok(options)
}

/// Refuses a take file whose labels run past the capture's `frames` (an edited or
/// mismatched take file): such labels would point at no motion.
pub fn refuse_labels_past(
    labels: &[ringside_core::annotate::Label],
    frames: usize,
) -> anyhow::Result<()> {
    if let Some(l) = labels.iter().find(|l| l.end >= frames || l.start > l.end) {
        anyhow::bail!(
            "label {} ({:?}) runs {}..{} with its apex at {}, past the capture's {frames} frames",
            l.id,
            l.track,
            l.start,
            l.end,
            l.apex
        );
    }
    Ok(())
}

/// The clip the take file of `path` makes of its capture (cleanup and trim), with its
/// contacts, after the take file's notices are printed; a take file made for another
/// capture is refused.
pub fn checked_working_clip(
    path: &std::path::Path,
    opened: &ringside_core::io::take::OpenedTake,
) -> anyhow::Result<(
    ringside_core::Clip,
    ringside_core::cleanup::contacts::ContactTrack,
)> {
    let take_file = ringside_core::io::take::take_path(path);
    if opened.take.capture.frames != opened.fingerprint.frames {
        anyhow::bail!(
            "{}: made for a capture of {} frames, but {} has {}; its labels would point at other motion (re-run `ringside annotate`)",
            take_file.display(),
            opened.take.capture.frames,
            path.display(),
            opened.fingerprint.frames
        );
    }
    for notice in &opened.notices {
        eprintln!("warning: {}: {notice}", path.display());
    }
    ringside_core::io::take::working_clip(&opened.capture, &opened.take)
        .map_err(|e| anyhow::anyhow!("{}: cleanup: {e}", take_file.display()))
}

/// Opens `path` with its take file; a capture without one is refused with the way out.
pub fn open_labelled(path: &std::path::Path) -> anyhow::Result<LabelledTake> {
    use anyhow::Context as _;
    let opened = ringside_core::io::take::open_take(path, &ringside_core::LoadOptions::default())?;
    if !opened.existed {
        anyhow::bail!(
            "{}: no take file ({}); label the take first with `ringside annotate`",
            path.display(),
            ringside_core::io::take::take_path(path).display()
        );
    }
    let take_file = ringside_core::io::take::take_path(path);
    let (clip, contacts) = checked_working_clip(path, &opened)?;
    let frames = clip.frame_count();
    let working = opened.take.working_labels(frames);
    refuse_labels_past(&working.hidden, opened.fingerprint.frames)
        .with_context(|| take_file.display().to_string())?;
    if !working.hidden.is_empty() {
        eprintln!(
            "note: {}: {} labels lie outside the trimmed clip and are left out",
            take_file.display(),
            working.hidden.len()
        );
    }
    Ok(LabelledTake {
        capture: opened.capture,
        fingerprint: opened.fingerprint,
        take: opened.take,
        clip,
        contacts,
        labels: working.shown,
    })
}
