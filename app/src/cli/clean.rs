//! `ringside clean`: detect foot contacts, pin planted feet, fix root drift; report foot
//! skating before and after, and write the cleaned take.

use std::path::PathBuf;
use std::process::ExitCode;

use anyhow::Context as _;
use clap::Args;
use ringside_core::cleanup::contacts::{agreement_with_xsens, detect_contacts};
use ringside_core::cleanup::{CleanupParams, clean};
use ringside_core::io::bvh_write::xsens_bvh;
use ringside_core::load_capture;
use serde_json::json;

/// Arguments of `ringside clean`.
#[derive(Debug, Args)]
pub struct CleanArgs {
    /// The capture to clean (.bvh or .mvnx); it is never modified.
    pub input: PathBuf,
    /// Where to write the cleaned take (BVH, centimetres, 60 Hz).
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// Cleanup parameters as JSON (any subset of the fields; the rest keep their defaults).
    #[arg(long)]
    pub params: Option<PathBuf>,
    /// Joint-role map (JSON) for a skeleton the built-in tables and names do not cover.
    #[arg(long)]
    pub roles: Option<PathBuf>,
    /// Print JSON instead of text.
    #[arg(long)]
    pub json: bool,
}

/// Runs `ringside clean`.
pub fn run(args: &CleanArgs) -> anyhow::Result<ExitCode> {
    let params: CleanupParams = match &args.params {
        Some(path) => {
            let text = super::read_text_file(path)?;
            ringside_core::io::json::from_str(&text)
                .with_context(|| format!("{}: not valid cleanup parameters", path.display()))?
        }
        None => CleanupParams::default(),
    };
    if let Some(path) = &args.params {
        // Trim bounds need the capture; every other field is the params file's to answer for.
        params
            .validate(usize::MAX)
            .with_context(|| format!("{}: not valid cleanup parameters", path.display()))?;
    }
    let capture = load_capture(&args.input, &super::load_options(args.roles.as_deref())?)?;
    // A loader warning (a cut-off file, a header that promises more frames) reaches the
    // user here as in every command, not only in `inspect`.
    for w in &capture.report.warnings {
        eprintln!("warning: {}: {w}", args.input.display());
    }
    let result = clean(&capture.clip, &capture.roles, &params).with_context(|| {
        format!(
            "{}: the cleanup parameters do not fit this capture",
            args.input.display()
        )
    })?;
    if let Some(out) = &args.out {
        let mut inputs = vec![
            ("the source capture", args.input.clone()),
            (
                "the capture's take file",
                ringside_core::io::take::take_path(&args.input),
            ),
        ];
        if let Some(p) = &args.params {
            inputs.push(("the --params file", p.clone()));
        }
        super::outputs::refuse_overwrite(out, "--out", &inputs)?;
        ringside_core::io::bvh_write::check_writable(&result.clip).with_context(|| {
            format!(
                "{}: the cleaned clip cannot be written to {}",
                args.input.display(),
                out.display()
            )
        })?;
        ringside_core::io::atomic::write_atomic(out, xsens_bvh(&result.clip).as_bytes())
            .with_context(|| format!("writing {}", out.display()))?;
    }
    // Xsens' own contacts (MVNX) against ours on the untouched capture, frame by frame.
    let xsens_agreement = match &capture.xsens_contacts {
        Some(theirs) => {
            let ours = detect_contacts(&capture.clip, &capture.roles, &params.contacts)
                .map_err(|e| anyhow::anyhow!("{}: {e}", args.input.display()))?;
            agreement_with_xsens(&ours, theirs)
        }
        None => Vec::new(),
    };
    let c = &result.contacts;
    if args.json {
        let spans: Vec<_> = (0..c.labels.len())
            .map(|e| json!({ "effector": c.labels[e], "spans": c.spans(e).iter().map(|s| [s.start, s.end]).collect::<Vec<_>>() }))
            .collect();
        let report = json!({
            "file": args.input.display().to_string(),
            "frames": result.clip.frame_count(),
            "contacts": spans,
            "before": result.before,
            "after": result.after,
            "rounds": result.rounds,
            "xsens_agreement": xsens_agreement
                .iter()
                .map(|(effector, a)| json!({ "effector": effector, "accuracy": a.accuracy, "precision": a.precision, "recall": a.recall, "f1": a.f1 }))
                .collect::<Vec<_>>(),
            "written": args.out.as_ref().map(|p| p.display().to_string()),
        });
        println!("{}", serde_json::to_string_pretty(&report)?);
        return Ok(ExitCode::SUCCESS);
    }
    println!(
        "{}: {} frames",
        args.input.display(),
        result.clip.frame_count()
    );
    for e in 0..c.labels.len() {
        let spans = c.spans(e);
        let planted: usize = spans.iter().map(|s| s.end - s.start).sum();
        let shown: Vec<String> = spans
            .iter()
            .take(8)
            .map(|s| format!("{}-{}", s.start, s.end - 1))
            .collect();
        println!(
            "  {:<15} {:>4} spans, {:>5.1} % planted: {}{}",
            c.labels[e],
            spans.len(),
            100.0 * planted as f64 / c.frame_count().max(1) as f64,
            shown.join(" "),
            if spans.len() > 8 { " ..." } else { "" }
        );
    }
    println!(
        "  FSE      {:.4} cm -> {:.4} cm",
        result.before.fse_cm, result.after.fse_cm
    );
    println!(
        "  sliding  {:.4} m/s -> {:.4} m/s (planted feet)",
        result.before.sliding_m_s, result.after.sliding_m_s
    );
    for (effector, a) in &xsens_agreement {
        println!(
            "  vs Xsens {:<15} accuracy {:.3}, F1 {:.3} (ours on the untouched capture)",
            effector, a.accuracy, a.f1
        );
    }
    if let Some(out) = &args.out {
        println!("wrote {}", out.display());
    }
    Ok(ExitCode::SUCCESS)
}
