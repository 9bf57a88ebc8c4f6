//! `ringside gating`: what each expert of a trained model does over a recorded take: the
//! model run on the take's own rows, each expert's mean activation per label class (left
//! punch, right punch, left step, right step, idle) and the class it is most active for,
//! and optionally every frame's activations as CSV.

use std::path::PathBuf;
use std::process::ExitCode;

use anyhow::Context as _;
use clap::Args;

use ringside_trainer::gating::{CLASSES, class_means, gating_over_take, trace_csv};
use ringside_trainer::model::Model;

/// Arguments of `ringside gating`.
#[derive(Debug, Args)]
pub struct GatingArgs {
    /// The model file.
    pub model: PathBuf,
    /// A labelled take on the model's skeleton.
    pub take: PathBuf,
    /// Write every frame's activations here (CSV: `frame, expert_0, ...`).
    #[arg(long)]
    pub csv: Option<PathBuf>,
}

/// Runs `ringside gating`.
pub fn run(args: &GatingArgs) -> anyhow::Result<ExitCode> {
    let model = Model::load(&args.model)?;
    let labelled = super::open_labelled(&args.take)?;
    model
        .fits_skeleton(&labelled.clip.skeleton)
        .with_context(|| format!("{} on {}", args.model.display(), args.take.display()))?;
    if let Some(csv) = &args.csv {
        super::outputs::refuse_overwrite(
            csv,
            "--csv",
            &[
                ("the model", args.model.clone()),
                ("the take", args.take.clone()),
            ],
        )?;
    }
    let name = args.take.display().to_string();
    let take = labelled.as_labelled(&name);
    let trace = gating_over_take(&model, &take).with_context(|| name.clone())?;
    let means = class_means(&trace, take.labels);
    println!(
        "{} over {} frames of {name} (the take's own rows, no feedback)",
        args.model.display(),
        trace.frames.len()
    );
    print!("  {:<8}", "expert");
    for (c, class) in CLASSES.iter().enumerate() {
        print!(" {:>18}", format!("{class} ({})", means.frames[c]));
    }
    println!("  most active for");
    for (e, row) in means.mean.iter().enumerate() {
        print!("  {e:<8}");
        for v in row {
            print!(" {v:>18.3}");
        }
        println!("  {}", means.favourite(e).map_or("-", |c| CLASSES[c]));
    }
    if let Some(csv) = &args.csv {
        ringside_core::io::atomic::write_atomic(csv, trace_csv(&trace).as_bytes())
            .with_context(|| format!("writing {}", csv.display()))?;
        println!("wrote {}", csv.display());
    }
    Ok(ExitCode::SUCCESS)
}
