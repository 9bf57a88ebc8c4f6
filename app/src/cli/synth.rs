//! `ringside synth`: write a procedural sparring take and its ground truth.

use std::path::PathBuf;
use std::process::ExitCode;

use anyhow::Context as _;
use clap::Args;
use ringside_core::annotate::TargetVolume;
use ringside_core::synth::{ArtifactParams, ReachShortfall, SynthParams, synthesize, write_take};

/// Arguments of `ringside synth`.
#[derive(Debug, Args)]
pub struct SynthArgs {
    /// Length of the take in minutes.
    #[arg(long, default_value_t = 2.0)]
    pub minutes: f64,
    /// Seed; the same seed writes the same bytes.
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    /// Suit artifacts: none, default or heavy.
    #[arg(long, default_value = "default")]
    pub artifacts: String,
    /// Boxer height in metres.
    #[arg(long, default_value_t = 1.78)]
    pub height: f32,
    /// Where the punches aim: `narrow` (the first synthesizer's head and body targets
    /// straight ahead) or `thesis` (over the thesis' target volume per hand, scaled to
    /// `--height`; body shots, wide hooks, low uppercuts).
    #[arg(long, default_value = "narrow")]
    pub volume: String,
    /// Also write the take without artifacts as NAME.clean.bvh.
    #[arg(long)]
    pub clean: bool,
    /// Output BVH; the truth goes to NAME.truth.json beside it.
    #[arg(long)]
    pub out: PathBuf,
}

/// Runs `ringside synth`.
pub fn run(args: &SynthArgs) -> anyhow::Result<ExitCode> {
    let artifacts = ArtifactParams::preset(&args.artifacts).with_context(|| {
        format!(
            "--artifacts `{}`: expected none, default or heavy",
            args.artifacts
        )
    })?;
    let target_volume = match args.volume.as_str() {
        "narrow" => None,
        "thesis" => Some(TargetVolume::thesis_for_height(args.height)),
        other => anyhow::bail!("--volume `{other}`: expected narrow or thesis"),
    };
    let params = SynthParams {
        minutes: args.minutes,
        seed: args.seed,
        height_m: args.height,
        artifacts,
        target_volume,
    };
    let take = synthesize(&params).map_err(|e| anyhow::anyhow!("synth: {e}"))?;
    let written = write_take(&take, &args.out, args.clean)
        .with_context(|| format!("writing {}", args.out.display()))?;
    let t = &take.truth;
    let halves = t.punches.iter().filter(|p| p.half).count();
    println!(
        "{} frames ({:.1} s at 60 Hz): {} punches ({} half), {} foot steps",
        t.frames,
        t.frames as f64 / t.fps,
        t.punches.len(),
        halves,
        t.steps.len()
    );
    if params.target_volume.is_some() {
        let r = t.reach_shortfall(None);
        println!(
            "target volume: {} of {} whole punches aimed more than {:.0} cm beyond reach (the farthest {:.1} cm)",
            r.short,
            r.whole,
            ReachShortfall::SHORT_M * 100.0,
            r.farthest_m * 100.0
        );
    }
    for path in written {
        println!("wrote {}", path.display());
    }
    Ok(ExitCode::SUCCESS)
}
