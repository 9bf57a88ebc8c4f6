//! `ringside dataset`: cut the thesis' X/G/Y rows from labelled takes and write a dataset
//! folder (header.json and `.npy` matrices).

use std::path::PathBuf;
use std::process::ExitCode;

use anyhow::Context as _;
use clap::Args;

use ringside_core::dataset::{
    DatasetParams, EdgeMode, RecordedTake, build_dataset, layout_for, mirror_pairs, save_dataset,
};

/// Arguments of `ringside dataset`.
#[derive(Debug, Args)]
pub struct DatasetArgs {
    /// Captures whose take files hold labels (`ringside annotate` makes them).
    #[arg(required = true)]
    pub takes: Vec<PathBuf>,
    /// Trajectory half-width, frames.
    #[arg(long, default_value_t = 14)]
    pub w: usize,
    /// Sample step, frames.
    #[arg(long, default_value_t = 3)]
    pub fs: usize,
    /// Add the left/right mirrored copy of every take.
    #[arg(long)]
    pub mirror: bool,
    /// Pad take ends by mirroring time instead of skipping their frames.
    #[arg(long)]
    pub pad: bool,
    /// Fraction of each take kept for validation (its last block).
    #[arg(long, default_value_t = 0.1)]
    pub validation: f64,
    /// Output folder.
    #[arg(long)]
    pub out: PathBuf,
}

/// Runs `ringside dataset`.
pub fn run(args: &DatasetArgs) -> anyhow::Result<ExitCode> {
    let params = DatasetParams {
        window_frames: args.w,
        step_frames: args.fs,
        mirror: args.mirror,
        edges: if args.pad {
            EdgeMode::Mirror
        } else {
            EdgeMode::Skip
        },
        validation_fraction: args.validation,
        ..DatasetParams::default()
    };
    let mut takes = Vec::new();
    let mut layout = None;
    let mut pairs = None;
    let mut first_names: Option<Vec<String>> = None;
    for path in &args.takes {
        let super::LabelledTake {
            capture,
            fingerprint,
            take,
            clip,
            contacts,
        } = super::open_labelled(path)?;
        let names: Vec<String> = capture.clip.skeleton.names().map(str::to_owned).collect();
        match &first_names {
            None => first_names = Some(names),
            Some(first) if *first != names => anyhow::bail!(
                "{}: its skeleton ({} joints) differs from the first take's ({} joints); one dataset needs one skeleton",
                path.display(),
                names.len(),
                first.len()
            ),
            Some(_) => {}
        }
        let name = path.display().to_string();
        let recorded = RecordedTake::new(
            &name,
            &clip,
            &capture.roles,
            &contacts,
            &take.labels,
            params.edges,
        )
        .map_err(|e| anyhow::anyhow!(e))?;
        if layout.is_none() {
            layout =
                Some(layout_for(&clip, &capture.roles, &params).map_err(|e| anyhow::anyhow!(e))?);
            pairs = Some(mirror_pairs(&clip, &capture.roles));
        }
        takes.push((recorded, Some(fingerprint)));
    }
    let layout = layout.context("no takes")?;
    let d = build_dataset(&layout, &takes, pairs.as_deref(), &params)
        .map_err(|e| anyhow::anyhow!(e))?;
    save_dataset(&args.out, &d).map_err(|e| anyhow::anyhow!(e))?;
    let h = &d.header;
    println!(
        "{} takes{}: {} rows ({} train, {} validation); X {} columns, G {}, Y {}",
        takes.len(),
        if args.mirror {
            " (and their mirror images)"
        } else {
            ""
        },
        h.train_rows + h.validation_rows,
        h.train_rows,
        h.validation_rows,
        h.x_columns.len(),
        h.g_columns.len(),
        h.y_columns.len()
    );
    println!("wrote {}", args.out.display());
    Ok(ExitCode::SUCCESS)
}
