//! `ringside dataset`: cut the thesis' X/G/Y rows from labelled takes and write a dataset
//! folder (header.json and `.npy` matrices).

use std::path::PathBuf;
use std::process::ExitCode;

use clap::Args;

use ringside_core::features::dataset::{
    DatasetParams, EdgeMode, LabelledClip, dataset_from_takes, save_dataset,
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
    let inputs: Vec<(&str, PathBuf)> = args
        .takes
        .iter()
        .flat_map(|t| {
            [
                ("a source capture", t.clone()),
                ("a source take file", ringside_core::io::take::take_path(t)),
            ]
        })
        .collect();
    for name in ringside_core::features::dataset::FILES
        .iter()
        .chain(&["header.json"])
    {
        super::outputs::refuse_overwrite(&args.out.join(name), "--out", &inputs)?;
    }
    let opened = args
        .takes
        .iter()
        .map(|path| super::open_labelled(path).map(|t| (path.display().to_string(), t)))
        .collect::<anyhow::Result<Vec<_>>>()?;
    super::outputs::check_writable(&args.out.join("header.json"))?;
    let takes: Vec<LabelledClip<'_>> = opened.iter().map(|(name, t)| t.as_labelled(name)).collect();
    let d = dataset_from_takes(&takes, &params)?;
    save_dataset(&args.out, &d)?;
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
