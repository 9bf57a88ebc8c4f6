//! `ringside evaluate`: the thesis' protocols for a trained model, driven through the live
//! controller from a frame of a labelled take: Punch Accuracy and Punch Error at the take's
//! punch targets and at a grid per hand, and the Stepping Path Error and Foot Skating Error
//! of stepping forward and backward.

use std::path::PathBuf;
use std::process::ExitCode;

use anyhow::Context as _;
use clap::Args;
use glam::Vec3;

use ringside_core::dataset::{EdgeMode, RecordedTake};

use ringside_trainer::controller::ControllerState;
use ringside_trainer::evaluate::{EvalSettings, PunchScore, evaluate};
use ringside_trainer::model::Model;

/// Arguments of `ringside evaluate`.
#[derive(Debug, Args)]
pub struct EvaluateArgs {
    /// The model file (`ringside train` writes it).
    pub model: PathBuf,
    /// A labelled take on the model's skeleton: the controller starts from it, and its punch
    /// labels give the dataset targets.
    pub take: PathBuf,
    /// Frame to start every trial from (default: the first the features allow).
    #[arg(long)]
    pub start: Option<usize>,
    /// Stepping speed, m/s.
    #[arg(long, default_value_t = 0.5)]
    pub speed: f32,
    /// Print JSON instead of text.
    #[arg(long)]
    pub json: bool,
}

/// Runs `ringside evaluate`.
pub fn run(args: &EvaluateArgs) -> anyhow::Result<ExitCode> {
    let model = Model::load(&args.model)?;
    let super::LabelledTake {
        capture,
        take,
        clip,
        contacts,
        ..
    } = super::open_labelled(&args.take)?;
    model
        .fits_skeleton(&clip.skeleton)
        .map_err(|e| anyhow::anyhow!("{} on {}: {e}", args.model.display(), args.take.display()))?;
    let layout = &model.header.dataset.layout;
    let name = args.take.display().to_string();
    let recorded = RecordedTake::new(
        &name,
        &clip,
        &capture.roles,
        &contacts,
        &take.labels,
        EdgeMode::Skip,
    )
    .map_err(|e| anyhow::anyhow!(e))?;
    let (state, start) = ControllerState::start_at(&recorded, layout, args.start.unwrap_or(0))
        .map_err(|e| anyhow::anyhow!(e))?;
    let targets: Vec<(usize, Vec3)> = take
        .labels
        .iter()
        .filter(|l| l.track.is_punch())
        .filter_map(|l| {
            let hand = usize::from(l.track == ringside_core::annotate::Track::RightPunch);
            l.target_local.map(|t| (hand, Vec3::from(t)))
        })
        .collect();
    let parents = clip.skeleton.parents();
    let settings = EvalSettings {
        step_speed_m_s: args.speed,
        ..EvalSettings::default()
    };
    let result = evaluate(&model, &state, &parents, &targets, &contacts, &settings)
        .map_err(|e| anyhow::anyhow!(e))
        .context("evaluation")?;
    if args.json {
        println!("{}", serde_json::to_string_pretty(&result)?);
        return Ok(ExitCode::SUCCESS);
    }
    println!(
        "{} from frame {start} of {name} (threshold {:.0} cm)",
        args.model.display(),
        settings.p_threshold_m * 100.0
    );
    let line = |what: &str, s: &PunchScore| {
        println!(
            "  {what:<16} {:>4} punches  PA {:>5.1} %  PE {}",
            s.punches,
            s.accuracy_percent,
            s.error_cm.map_or("-".to_owned(), |e| format!("{e:.2} cm"))
        );
    };
    line("dataset targets", &result.dataset_score);
    line("grid targets", &result.grid_score);
    for s in &result.steps {
        println!(
            "  stepping {:<8} {:.1} m/s for {} frames: SPE {:.2} cm, FSE {:.3} cm, got {:.2} m of {:.2} m",
            if s.direction > 0.0 {
                "forward"
            } else {
                "backward"
            },
            settings.step_speed_m_s,
            settings.step_frames,
            s.spe_cm,
            s.fse_cm,
            s.progress_m,
            settings.step_speed_m_s * settings.step_frames as f32 / 60.0
        );
    }
    Ok(ExitCode::SUCCESS)
}
