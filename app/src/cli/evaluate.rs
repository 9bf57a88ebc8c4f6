//! `ringside evaluate`: the thesis' protocols for a trained model, driven through the live
//! controller from a frame of a labelled take: Punch Accuracy and Punch Error at the take's
//! punch targets and at a uniform 4 x 4 x 4 grid per hand, the Stepping Path Error and Foot
//! Skating Error of stepping forward and backward, and optionally a free-driving soak.
//! Exits non-zero when a trial's controller refused a diverged prediction and did not
//! recover within 30 frames, or a figure is not finite.

use std::path::PathBuf;
use std::process::ExitCode;

use anyhow::Context as _;
use clap::Args;

use ringside_trainer::closed_loop::{CheckPart, ClosedLoopCheck};
use ringside_trainer::control_settings::ControlSettings;
use ringside_trainer::evaluate::{EvalSettings, HandScores, PunchScore};
use ringside_trainer::model::Model;

/// Arguments of `ringside evaluate`.
#[derive(Debug, Args)]
pub struct EvaluateArgs {
    /// The model file (`ringside train` writes it).
    pub model: PathBuf,
    /// A labelled take on the model's skeleton: the controller starts from it, and its punch
    /// labels give the dataset targets and the uniform grid's box.
    pub take: PathBuf,
    /// Frame to start every trial from (default: the first the features allow).
    #[arg(long)]
    pub start: Option<usize>,
    /// Stepping speed, m/s.
    #[arg(long, default_value_t = 0.5)]
    pub speed: f32,
    /// Uniform targets per axis and hand (4: 64 per hand).
    #[arg(long, default_value_t = 4)]
    pub grid: usize,
    /// At most this many punches at the take's targets, evenly spaced through its labels.
    #[arg(long, default_value_t = 500)]
    pub max_punches: usize,
    /// Minutes of free driving with scripted random commands (0: none).
    #[arg(long, default_value_t = 0.0)]
    pub soak: f64,
    /// Write every trial's driven motion into this new folder as a take: BVH on the take's
    /// skeleton (`stepping_forward.bvh`, `stepping_backward.bvh`, `punch_dataset_001.bvh`,
    /// ..., `punch_grid_001.bvh`, ...; rotations solved from the poses) and a take file
    /// labelling what was asked (origin "requested": the punch, or the steps taken).
    #[arg(long, value_name = "DIR")]
    pub record: Option<PathBuf>,
    /// Controller settings.
    #[command(flatten)]
    pub control: super::control_args::ControlArgs,
    /// Run the network with bf16 expert weights: about half the time per frame, at a small
    /// error against f32 (see docs/benchmarks.md)
    #[arg(long)]
    pub bf16: bool,
    /// A target set punched as its own protocol: a JSON list of character-local [x, y, z]
    /// in metres (the thesis' format; the hand from the file's name, `..._left.json`, or
    /// from a `left:` / `right:` prefix) or an object `{"left": [...], "right": [...]}`.
    /// May be given more than once.
    #[arg(long, value_name = "FILE")]
    pub targets: Vec<String>,
    /// A punch counts as a hit within this many metres of its target (0.10; the thesis'
    /// code used 0.15).
    #[arg(long, value_name = "M", default_value_t = 0.10)]
    pub threshold: f32,
    /// Random targets per hand in the fixed volume (the thesis' box), seeded by
    /// `--random-seed`; 0: none.
    #[arg(long, default_value_t = 64)]
    pub random_targets: usize,
    /// Seed of the random targets.
    #[arg(long, default_value_t = 1)]
    pub random_seed: u64,
    /// Print JSON instead of text.
    #[arg(long)]
    pub json: bool,
}

/// Reads every `--targets` argument (`FILE`, `left:FILE` or `right:FILE`).
pub fn read_target_sets(args: &[String]) -> anyhow::Result<Vec<(usize, glam::Vec3)>> {
    use ringside_core::annotate::target_volume::{hand_from_name, parse_target_set};
    let mut out = Vec::new();
    for arg in args {
        let (hand, file) = match arg.split_once(':') {
            Some(("left", f)) => (Some(0), f),
            Some(("right", f)) => (Some(1), f),
            _ => (None, arg.as_str()),
        };
        let path = std::path::Path::new(file);
        let hand = hand.or_else(|| {
            path.file_name()
                .and_then(|n| hand_from_name(&n.to_string_lossy()))
        });
        let text = crate::cli::read_text_file(path)
            .with_context(|| format!("--targets {}", path.display()))?;
        let targets = parse_target_set(&text, hand)
            .with_context(|| format!("--targets {}", path.display()))?;
        if targets.is_empty() {
            anyhow::bail!("--targets {}: holds no targets", path.display());
        }
        out.extend(targets);
    }
    Ok(out)
}

/// Writes every punch trial into `dir` as a take (`punch_dataset_001.bvh`, ...,
/// `punch_grid_001.bvh`, ...), each with a take file holding its one requested punch.
fn record_punches(
    dir: &std::path::Path,
    labelled: &super::LabelledTake,
    result: &ringside_trainer::evaluate::Evaluation,
) -> anyhow::Result<()> {
    let mut worst_m = 0.0_f32;
    let mut written = 0;
    for (kind, trials) in [
        ("dataset", &result.dataset_punches),
        ("grid", &result.grid_punches),
    ] {
        for (i, t) in trials.iter().enumerate() {
            let file = dir.join(format!("punch_{kind}_{:03}.bvh", i + 1));
            let mut asked = crate::motion_out::RequestLog::default();
            asked.punch(
                t.hand,
                0,
                t.frames.saturating_sub(1),
                t.closest_frame,
                glam::Vec3::from_array(t.target_world),
            );
            let (_, _, worst) = crate::motion_out::write_driven_take(
                &file,
                &labelled.clip.skeleton,
                &labelled.capture.roles,
                labelled.clip.frame_time_s,
                &t.poses,
                asked,
            )?;
            worst_m = worst_m.max(worst);
            written += 1;
        }
    }
    eprintln!(
        "ringside evaluate: wrote {written} punch trials to {} (punch_dataset_*.bvh, punch_grid_*.bvh, each with its punch labelled; FK within {:.2} mm)",
        dir.display(),
        worst_m * 1000.0
    );
    Ok(())
}

fn score_text(s: &PunchScore) -> String {
    format!(
        "PA {:>5.1} %  PE {} (hits {})",
        s.accuracy_percent,
        s.error_cm.map_or("-".to_owned(), |e| format!("{e:5.2} cm")),
        s.hit_error_cm
            .map_or("-".to_owned(), |e| format!("{e:.2} cm"))
    )
}

fn scores_line(what: &str, s: &HandScores) {
    println!(
        "  {what:<16} {:>4} punches  {}   left {}   right {}",
        s.all.punches,
        score_text(&s.all),
        score_text(&s.left),
        score_text(&s.right)
    );
}

/// Runs `ringside evaluate`.
pub fn run(args: &EvaluateArgs) -> anyhow::Result<ExitCode> {
    // The flags are checked before the model loads, then put over the model's own settings.
    let control = args.control.settings_over(ControlSettings::default())?;
    // The soak in minutes is checked before it becomes frames (an infinite one would not).
    let soak = *EvalSettings::SOAK_MINUTES.start()..=*EvalSettings::SOAK_MINUTES.end();
    if !(args.soak.is_finite() && soak.contains(&(args.soak as f32))) {
        anyhow::bail!(
            "--soak {}: expected {} to {} minutes",
            args.soak,
            soak.start(),
            soak.end()
        );
    }
    let settings = EvalSettings {
        step_speed_m_s: args.speed,
        grid: args.grid,
        soak_frames: (args.soak * 60.0 * 60.0).round() as usize,
        max_dataset_punches: Some(args.max_punches),
        control,
        keep_poses: args.record.is_some(),
        bf16_weights: args.bf16,
        p_threshold_m: args.threshold,
        random_per_hand: args.random_targets,
        random_seed: args.random_seed,
        ..EvalSettings::default()
    };
    settings.validate().map_err(|e| {
        let flag = match e.field.as_str() {
            "grid" => "--grid",
            "max_dataset_punches" => "--max-punches",
            "step_speed_m_s" => "--speed",
            "soak_frames" => "--soak",
            "p_threshold_m" => "--threshold",
            "random_per_hand" => "--random-targets",
            _ => "--settings",
        };
        anyhow::anyhow!("{flag}: {e}")
    })?;
    let target_set = read_target_sets(&args.targets)?;
    let model = Model::load(&args.model)?;
    let labelled = super::open_labelled(&args.take)?;
    model
        .fits_skeleton(&labelled.clip.skeleton)
        .with_context(|| format!("{} on {}", args.model.display(), args.take.display()))?;
    let layout = &model.header.dataset.layout;
    let name = args.take.display().to_string();
    let own =
        ControlSettings::of_model(&model).with_context(|| format!("{}", args.model.display()))?;
    if model.header.control.is_some() {
        eprintln!(
            "ringside evaluate: {} carries its own controller settings ({}; flags and --settings go over them)",
            args.model.display(),
            own.differences_text()
        );
    }
    let settings = EvalSettings {
        target_set,
        control: args.control.settings_over(own)?,
        ..settings
    };
    let check = ClosedLoopCheck::from_take(
        &labelled.as_labelled(&name),
        layout,
        CheckPart::Whole {
            start: args.start.unwrap_or(0),
        },
        settings.clone(),
    )?;
    if let Some(asked) = args.start
        && asked != check.start_frame
    {
        eprintln!(
            "ringside evaluate: --start {asked} is outside the frames the model's features allow on {name}; starting at frame {}",
            check.start_frame
        );
    }
    if check.targets.len() > args.max_punches {
        eprintln!(
            "ringside evaluate: {name} has {} punch targets; punching {} of them, evenly spaced (--max-punches)",
            check.targets.len(),
            args.max_punches
        );
    }
    let seen = model
        .header
        .dataset
        .sources
        .iter()
        .any(|s| s.fingerprint.as_ref() == Some(&labelled.fingerprint));
    let record_file = |forward: bool| {
        args.record.as_ref().map(|dir| {
            dir.join(if forward {
                "stepping_forward.bvh"
            } else {
                "stepping_backward.bvh"
            })
        })
    };
    // The recorded files are checked before the evaluation runs, not after it.
    if let Some(dir) = &args.record {
        check_record_folder(args, dir, &record_file)?;
    }
    let result = check.run(&model).context("evaluation")?;
    if let Some(dir) = &args.record {
        write_recordings(dir, &labelled, &result, &record_file)?;
    }
    if args.json {
        println!("{}", serde_json::to_string_pretty(&result)?);
    } else {
        print_report(args, &name, check.start_frame, seen, &settings, &result);
    }
    Ok(exit_status(&result))
}

/// Refuses a `--record` folder that holds an earlier run's recordings, or whose files could
/// not be written or would overwrite the take or the model.
fn check_record_folder(
    args: &EvaluateArgs,
    dir: &std::path::Path,
    record_file: &dyn Fn(bool) -> Option<std::path::PathBuf>,
) -> anyhow::Result<()> {
    std::fs::create_dir_all(dir).with_context(|| format!("--record {}", dir.display()))?;
    // The punch trials' files are numbered: a folder with an earlier run's would mix
    // two runs, so it is refused.
    let earlier = std::fs::read_dir(dir)
        .with_context(|| format!("--record {}", dir.display()))?
        .flatten()
        .map(|e| e.file_name().to_string_lossy().into_owned())
        .find(|n| n.starts_with("punch_") || n.starts_with("stepping_"));
    if let Some(name) = earlier {
        anyhow::bail!(
            "--record {}: holds the recordings of an earlier run ({name}); choose another folder",
            dir.display()
        );
    }
    let files = [true, false].into_iter().filter_map(record_file);
    for file in files.flat_map(|f| [ringside_core::io::take::take_path(&f), f]) {
        super::outputs::check_writable(&file)?;
        super::outputs::refuse_overwrite(
            &file,
            "--record",
            &[
                ("the take", args.take.clone()),
                ("the model", args.model.clone()),
            ],
        )?;
    }
    Ok(())
}

/// Writes the stepping trials as labelled takes (`stepping_forward.bvh`, ...) and every
/// punch trial (`punch_dataset_001.bvh`, ...) into `dir`.
fn write_recordings(
    dir: &std::path::Path,
    labelled: &super::LabelledTake,
    result: &ringside_trainer::evaluate::Evaluation,
    record_file: &dyn Fn(bool) -> Option<std::path::PathBuf>,
) -> anyhow::Result<()> {
    for s in &result.steps {
        let Some(file) = record_file(s.direction > 0.0) else {
            continue;
        };
        let (frames, steps, worst_m) = crate::motion_out::write_driven_take(
            &file,
            &labelled.clip.skeleton,
            &labelled.capture.roles,
            labelled.clip.frame_time_s,
            &s.poses,
            crate::motion_out::RequestLog::stepping_throughout(s.poses.len()),
        )?;
        eprintln!(
            "ringside evaluate: wrote {} ({frames} frames, {steps} steps labelled in its take file; FK of its rotations is within {:.2} mm of the driven joints)",
            file.display(),
            worst_m * 1000.0
        );
    }
    record_punches(dir, labelled, result)
}

/// The evaluation as text: the scores per protocol and hand, PA at the thesis' 15 cm, the
/// stepping trials, the soak and the closed-loop score.
fn print_report(
    args: &EvaluateArgs,
    name: &str,
    start_frame: usize,
    seen: bool,
    settings: &EvalSettings,
    result: &ringside_trainer::evaluate::Evaluation,
) {
    println!(
        "{} from frame {} of {name} ({}; threshold {:.0} cm)",
        args.model.display(),
        start_frame,
        if seen {
            "a take the model was trained on"
        } else {
            "a take the model never saw"
        },
        settings.p_threshold_m * 100.0
    );
    scores_line("dataset targets", &result.dataset_score);
    scores_line("uniform targets", &result.grid_score);
    for (what, trials) in result.target_protocols() {
        let name = match what {
            "volume" => "volume grid",
            "random" => "volume random",
            other => other,
        };
        scores_line(name, &trials.score);
    }
    if (settings.p_threshold_m - 0.15).abs() > 1e-6 {
        // The thesis' code counted a hit within 15 cm: its figures beside ours.
        let at_15 = |t: &[ringside_trainer::evaluate::PunchTrial]| HandScores::of(t, 0.15);
        let mut parts = vec![format!(
            "dataset {:.1} %",
            at_15(&result.dataset_punches).all.accuracy_percent
        )];
        parts.push(format!(
            "uniform {:.1} %",
            at_15(&result.grid_punches).all.accuracy_percent
        ));
        for (what, trials) in result.target_protocols() {
            let s = at_15(&trials.punches);
            parts.push(format!(
                "{what} {:.1} % (left {:.1} %, right {:.1} %)",
                s.all.accuracy_percent, s.left.accuracy_percent, s.right.accuracy_percent
            ));
        }
        println!(
            "  PA at 15 cm (the thesis' threshold): {}",
            parts.join(", ")
        );
    }
    for s in &result.steps {
        println!(
            "  stepping {:<8} {:.1} m/s for {} frames: SPE {:.2} cm, FSE {:.3} cm ({:.3} cm before the foot lock), got {:.2} m of {:.2} m ({:.0} %)",
            if s.direction > 0.0 {
                "forward"
            } else {
                "backward"
            },
            settings.step_speed_m_s,
            settings.step_frames,
            s.spe_cm,
            s.fse_cm,
            s.network_fse_cm,
            s.progress_m,
            s.asked_m,
            100.0 * s.share()
        );
    }
    if let Some(s) = &result.soak {
        println!("  soak guard: {}", s.guard);
        println!(
            "  soak {:.1} min, {} commands: worst bone error {:.2} mm, a foot on the floor in {:.1} % of frames, {}, one expert above 0.99 for at most {:.1} s{}, {}",
            s.frames as f64 / 3600.0,
            s.commands,
            s.worst_bone_error_m * 1000.0,
            s.feet_on_floor_share * 100.0,
            s.pelvis_text(),
            s.longest_pinned_expert_s,
            s.pinned_expert
                .map_or(String::new(), |k| format!(" (expert {k})")),
            s.settle_text()
        );
    }
    println!(
        "  closed-loop score {:.1} (lower is better)",
        result.closed_loop_score()
    );
}

/// Names every trial with a refusal and every non-finite figure on stderr; exit status 3
/// when a refusal was not recovered within 30 frames or a figure is not finite, else 0.
fn exit_status(result: &ringside_trainer::evaluate::Evaluation) -> ExitCode {
    let diverged = result.diverged_trials();
    let non_finite = result.non_finite_figures();
    let unrecovered = result.unrecovered_trials();
    for (trial, events) in &diverged {
        eprintln!(
            "ringside evaluate: {trial}: the controller refused {events} diverged prediction(s){}",
            if unrecovered.iter().any(|(t, _)| t == trial) {
                "; it did not recover within 30 frames, so its figures describe the guarded motion"
            } else {
                ", each recovered within 30 frames"
            }
        );
    }
    for figure in &non_finite {
        eprintln!("ringside evaluate: {figure} is not finite");
    }
    if unrecovered.is_empty() && non_finite.is_empty() {
        ExitCode::SUCCESS
    } else {
        ExitCode::from(3)
    }
}
