//! `ringside annotate`: label punches and steps, print them with statistics, and save the
//! take file (keeping every manual label already in it).

use std::path::PathBuf;
use std::process::ExitCode;

use anyhow::Context as _;
use clap::Args;
use ringside_core::annotate::{
    AnnotationInput, AnnotationParams, LabelSet, label_stats, reannotate,
};
use ringside_core::io::take::{
    Fingerprint, TakeFile, load_take, open_take, save_take, take_path, working_clip,
};
use serde_json::json;

/// Arguments of `ringside annotate`.
#[derive(Debug, Args)]
pub struct AnnotateArgs {
    /// The capture (.bvh or .mvnx); it is never modified.
    pub input: PathBuf,
    /// Annotation thresholds as JSON (any subset of `AnnotationParams`); default: the take
    /// file's, else the built-in defaults.
    #[arg(long)]
    pub params: Option<PathBuf>,
    /// Take file to read and write; default `INPUT.ringside.json` beside the capture.
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// Joint-role map (JSON) for a skeleton the built-in tables and names do not cover;
    /// stored in the take file, so later commands on the take use it without the flag.
    #[arg(long)]
    pub roles: Option<PathBuf>,
    /// Print JSON instead of text.
    #[arg(long)]
    pub json: bool,
}

/// Labels `take` afresh with its own thresholds (keeping its manual labels) for `capture`,
/// whose fingerprint it then carries.
pub fn label_take(
    capture: &ringside_core::Capture,
    fingerprint: Fingerprint,
    take: &mut TakeFile,
) -> anyhow::Result<()> {
    let (clip, contacts) =
        working_clip(capture, take).map_err(|e| anyhow::anyhow!("cleanup: {e}"))?;
    let input = AnnotationInput::new(&clip, &capture.roles, &take.annotation);
    // Labels live in source frames; annotation sees the working clip's. Manual labels
    // outside the trimmed clip are kept; auto ones there are dropped (annotation re-finds
    // what the clip holds).
    let working = take.working_labels(clip.frame_count());
    super::refuse_labels_past(&working.hidden, fingerprint.frames).context("the take file")?;
    let mut labels = LabelSet::from_labels(working.shown);
    reannotate(&mut labels, &input, &contacts, &take.annotation, false).context("annotation")?;
    let hidden: Vec<_> = working
        .hidden
        .into_iter()
        .filter(|l| l.origin.is_kept())
        .collect();
    take.set_working_labels(labels.labels(), &hidden);
    take.capture = fingerprint;
    Ok(())
}

/// Runs `ringside annotate`.
pub fn run(args: &AnnotateArgs) -> anyhow::Result<ExitCode> {
    let opened = open_take(&args.input, &super::load_options(args.roles.as_deref())?)?;
    for notice in &opened.notices {
        eprintln!("warning: {}: {notice}", args.input.display());
    }
    let (capture, fingerprint, mut take) = (opened.capture, opened.fingerprint, opened.take);
    let take_file = args.out.clone().unwrap_or_else(|| take_path(&args.input));
    let mut inputs = vec![("the source capture", args.input.clone())];
    if let Some(p) = &args.params {
        inputs.push(("the --params file", p.clone()));
    }
    if let Some(p) = &args.roles {
        inputs.push(("the --roles file", p.clone()));
    }
    super::outputs::refuse_overwrite(&take_file, "the take file", &inputs)?;
    if args.out.is_some() && take_file.exists() {
        let role_map = take.role_map.take();
        take = load_take(&take_file)?;
        take.role_map = role_map;
    }
    if let Some(path) = &args.params {
        let text = super::read_text_file(path)?;
        take.annotation = ringside_core::io::json::from_str::<AnnotationParams>(&text)
            .with_context(|| format!("{}: not valid annotation parameters", path.display()))?;
        // A value out of range is the params file's fault: name it, not the capture.
        take.annotation
            .validate()
            .with_context(|| format!("{}: not valid annotation parameters", path.display()))?;
    }
    label_take(&capture, fingerprint, &mut take)?;
    let stats = label_stats(&take.labels);
    let saved = save_take(&take_file, &take);

    if args.json {
        println!(
            "{}",
            serde_json::to_string_pretty(&json!({
                "file": args.input.display().to_string(),
                "take_file": take_file.display().to_string(),
                "saved": saved.is_ok(),
                "labels": take.labels,
                "stats": stats,
            }))?
        );
    } else {
        println!(
            "{:<11} {:>6} {:>6} {:>6} {:>7} {:>9}  {:<8} target (local, m)",
            "track", "start", "apex", "end", "frames", "speed m/s", "origin"
        );
        for l in &take.labels {
            let target = l
                .target_local
                .map(|t| format!("{:+.2} {:+.2} {:+.2}", t[0], t[1], t[2]))
                .unwrap_or_default();
            let extra = l.step_direction.map_or(target, |d| format!("{d:?}"));
            println!(
                "{:<11} {:>6} {:>6} {:>6} {:>7} {:>9.2}  {:<8} {extra}",
                format!("{:?}", l.track),
                l.start,
                l.apex,
                l.end,
                l.duration_frames(),
                l.peak_speed_m_s,
                format!("{:?}", l.origin).to_lowercase()
            );
        }
        println!(
            "punches: left {} (mean {:.1} frames), right {} (mean {:.1} frames); steps: left {}, right {} (mean {:.1} frames)",
            stats.punches[0],
            stats.mean_punch_frames[0],
            stats.punches[1],
            stats.mean_punch_frames[1],
            stats.steps[0],
            stats.steps[1],
            stats.mean_step_frames
        );
        println!(
            "(reference, real boxing: 451 punches in 10 min, mean 27 frames; steps mean 20 frames)"
        );
        println!("punch kinds (count, mean frames):   left          right");
        for kind in ringside_core::annotate::PunchKind::ALL {
            let [l, r] = [0, 1].map(|h| stats.by_kind[h][kind.index()]);
            println!(
                "  {:<10} {:>20} {:>14}",
                kind.name(),
                format!("{} ({:.1})", l.count, l.mean_frames),
                format!("{} ({:.1})", r.count, r.mean_frames)
            );
        }
    }
    match saved {
        Ok(()) => {
            if !args.json {
                println!("saved {}", take_file.display());
            }
            Ok(ExitCode::SUCCESS)
        }
        Err(e) => {
            eprintln!("error: the take file was not saved: {e}");
            Ok(ExitCode::FAILURE)
        }
    }
}
