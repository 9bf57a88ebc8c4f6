//! `ringside train`: train a MANN on a dataset folder with a progress line, ETA and
//! per-epoch losses; closed-loop checks on a labelled take every few epochs pick the weights
//! kept; Ctrl-C saves a checkpoint and the model so far. A run record goes beside the model.

use std::io::Write as _;
use std::path::{Path, PathBuf};
use std::process::ExitCode;
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::Instant;

use anyhow::Context as _;
use clap::Args;
use ringside_core::features::dataset::{DatasetHeader, load_dataset};
use ringside_trainer::closed_loop::{CheckPart, ClosedLoopCheck, between_epochs};
use ringside_trainer::model::RunRecord;
use ringside_trainer::optimizer::MomentPrecision;
use ringside_trainer::train::{
    Checkpoint, Event, Flow, Keep, TrainConfig, TrainingData, train_with,
};

use super::train_trace::Trace;

/// Arguments of `ringside train`.
#[derive(Debug, Args)]
pub struct TrainArgs {
    /// Dataset folder (`ringside dataset` makes it).
    pub dataset: PathBuf,
    /// Settings: thesis (lr 1e-3, 8 experts, 512 hidden), mann (lr 1e-4, dropout 0.3), quick.
    #[arg(long, default_value = "thesis")]
    pub preset: String,
    /// Epochs (overrides the preset).
    #[arg(long)]
    pub epochs: Option<usize>,
    /// Output model file.
    #[arg(long)]
    pub out: PathBuf,
    /// Continue from a checkpoint.
    #[arg(long)]
    pub resume: Option<PathBuf>,
    /// A labelled take for the closed-loop checks (default: the dataset's first source take,
    /// where that file is found; its held-out end when it was a source).
    #[arg(long)]
    pub check: Option<PathBuf>,
    /// Run no closed-loop check (the last epoch is kept).
    #[arg(long, conflicts_with = "check")]
    pub no_check: bool,
    /// Closed-loop check every N epochs (and after the last).
    #[arg(long, default_value_t = 5)]
    pub check_every: usize,
    /// Which weights to keep: best (by the closed-loop score) or last.
    #[arg(long, default_value = "best")]
    pub keep: Keep,
    /// Gaussian noise added to the normalized inputs of every batch (standard deviation).
    #[arg(long, default_value_t = 0.0)]
    pub noise: f32,
    /// Stop when N checks in a row did not improve the best closed-loop score.
    #[arg(long)]
    pub early_stop: Option<usize>,
    /// How the optimizer stores its moments: f32, or bf16 (stochastically rounded; less
    /// memory traffic per step, the update still computed in f32).
    #[arg(long, default_value = "f32", value_parser = parse_moments)]
    pub moments: MomentPrecision,
    /// Where the rows are read from: memory (the dataset loaded whole), disk (read from its
    /// files batch by batch, memory independent of its size), or auto (disk above 2 GiB of
    /// files). Both give the same numbers.
    #[arg(long, default_value = "auto")]
    pub rows: RowsFrom,
    /// Stop after this many batches (optimizer steps), keeping the weights reached.
    #[arg(long, value_parser = clap::value_parser!(u64).range(1..))]
    pub max_steps: Option<u64>,
    /// Write the starting weights, every epoch's row order and every batch's loss into this
    /// folder (the `PyTorch` trainer starts from them to be compared step by step).
    #[arg(long)]
    pub trace: Option<PathBuf>,
}

/// `--rows`.
#[derive(Clone, Copy, Debug, PartialEq, Eq, clap::ValueEnum)]
pub enum RowsFrom {
    /// Memory up to 2 GiB of files, else disk.
    Auto,
    /// The dataset loaded whole.
    Memory,
    /// Read from the files batch by batch.
    Disk,
}

/// Files above this size are read batch by batch under `--rows auto`.
const IN_MEMORY_UP_TO_BYTES: u64 = 2 << 30;

/// The dataset's header and rows, from memory or from its files.
fn training_data(
    dir: &std::path::Path,
    from: RowsFrom,
) -> anyhow::Result<(DatasetHeader, TrainingData, bool)> {
    let on_disk = match from {
        RowsFrom::Memory => false,
        RowsFrom::Disk => true,
        RowsFrom::Auto => {
            let bytes: u64 = ringside_core::features::dataset::FILES
                .iter()
                .filter_map(|n| std::fs::metadata(dir.join(n)).ok())
                .map(|m| m.len())
                .sum();
            bytes > IN_MEMORY_UP_TO_BYTES
        }
    };
    if on_disk {
        let (header, data) = TrainingData::open(dir)?;
        Ok((header, data, true))
    } else {
        let dataset = load_dataset(dir)?;
        let data = TrainingData::from_dataset(&dataset)?;
        Ok((dataset.header, data, false))
    }
}

/// `--moments`: f32 or bf16.
fn parse_moments(s: &str) -> Result<MomentPrecision, String> {
    match s {
        "f32" => Ok(MomentPrecision::F32),
        "bf16" => Ok(MomentPrecision::Bf16),
        other => Err(format!("`{other}`: expected f32 or bf16")),
    }
}

/// The closed-loop check of a run: `--check`, else the dataset's first source when found.
fn closed_loop_check(
    args: &TrainArgs,
    dataset: &DatasetHeader,
) -> anyhow::Result<Option<ClosedLoopCheck>> {
    if args.no_check {
        return Ok(None);
    }
    let found = args.check.clone().or_else(|| {
        dataset
            .sources
            .first()
            .map(|s| PathBuf::from(&s.name))
            .filter(|p| p.is_file())
    });
    let Some(path) = found else {
        println!(
            "no closed-loop check: the dataset's source take is not found here (give one with --check TAKE); the last epoch is kept"
        );
        return Ok(None);
    };
    let labelled = super::open_labelled(&path)?;
    let h = dataset;
    let source = h
        .sources
        .iter()
        .any(|s| s.fingerprint.as_ref() == Some(&labelled.fingerprint));
    let part = if source {
        CheckPart::HeldOut {
            fraction: h.params.validation_fraction,
        }
    } else {
        CheckPart::Whole { start: 0 }
    };
    let name = path.display().to_string();
    let check = ClosedLoopCheck::from_take(
        &labelled.as_labelled(&name),
        &h.layout,
        part,
        between_epochs(),
    )
    .with_context(|| format!("closed-loop check on {}", path.display()))?;
    println!(
        "closed-loop check every {} epochs on {} from frame {} ({}, {} punch targets)",
        args.check_every,
        path.display(),
        check.start_frame,
        if source {
            "its held-out end"
        } else {
            "a take outside the dataset"
        },
        check.targets.len()
    );
    Ok(Some(check))
}

/// The preset with the flags over it, checkpointing beside `--out`.
fn train_config(args: &TrainArgs) -> anyhow::Result<TrainConfig> {
    let mut config = TrainConfig::preset(&args.preset)
        .with_context(|| format!("--preset `{}`: expected thesis, mann or quick", args.preset))?;
    if let Some(e) = args.epochs {
        config.epochs = e;
    }
    config.closed_loop_every = args.check_every;
    config.keep = args.keep;
    config.early_stop_checks = args.early_stop;
    config.input_noise_std = args.noise;
    config.optimizer.moments = args.moments;
    config.checkpoint_path = Some(args.out.with_extension("ckpt"));
    Ok(config)
}

/// Refuses a run whose model, checkpoint or run record would replace a file it reads (the
/// dataset's, the `--check` take), or whose `--out` folder cannot be written.
fn check_outputs(args: &TrainArgs, checkpoint: &Path) -> anyhow::Result<()> {
    let inputs: Vec<(&str, PathBuf)> = ringside_core::features::dataset::FILES
        .iter()
        .chain(&["header.json"])
        .map(|f| ("a file of the dataset", args.dataset.join(f)))
        .chain(args.check.iter().map(|c| ("the --check take", c.clone())))
        .collect();
    for (what, path) in [
        ("--out", args.out.clone()),
        ("the checkpoint", checkpoint.to_owned()),
        ("the run record", RunRecord::path_for(&args.out)),
    ] {
        super::outputs::refuse_overwrite(&path, what, &inputs)?;
    }
    super::outputs::check_writable(&args.out)
}

/// What the terminal shows of a run: a progress line per 20 batches with its ETA, a line
/// per epoch, check, soak and controller trial.
struct Printer {
    start: Instant,
    total_epochs: usize,
    done_batches: usize,
}

impl Printer {
    fn print(&mut self, event: &Event) {
        match event {
            Event::Batch {
                epoch,
                batch,
                batches,
                loss,
            } => {
                self.done_batches += 1;
                if batch % 20 == 0 {
                    let total_epochs = self.total_epochs;
                    let per = self.start.elapsed().as_secs_f64() / self.done_batches as f64;
                    let left = (total_epochs - epoch) * batches - batch;
                    print!(
                        "\repoch {:>3}/{total_epochs} batch {batch:>5}/{batches} loss {loss:.4} ETA {:.0} s   ",
                        epoch + 1,
                        per * left as f64
                    );
                    let _ = std::io::stdout().flush();
                }
            }
            Event::Epoch {
                epoch,
                train_loss,
                validation_loss,
                learning_rate,
                ..
            } => {
                println!(
                    "\repoch {:>3}: train {train_loss:.5}, validation {}, lr {learning_rate:.2e}                ",
                    epoch + 1,
                    validation_loss.map_or("-".to_owned(), |v| format!("{v:.5}"))
                );
            }
            Event::Checkpoint(p) => log::debug!("checkpoint {}", p.display()),
            Event::Started(_) | Event::Shuffled { .. } => {}
            Event::ClosedLoop(scores) => {
                println!("  after epoch {:>3}: {}", scores.epoch, scores.line());
            }
            Event::FinalSoak {
                epoch,
                report,
                failures,
            } => {
                println!(
                    "  {:.0}-minute soak of epoch {epoch}: {}; a foot on the floor {:.1} %; {}",
                    report.frames as f64 / 3600.0,
                    report.guard,
                    report.feet_on_floor_share * 100.0,
                    if failures.is_empty() {
                        "passed".to_owned()
                    } else {
                        format!("failed: {}", failures.join("; "))
                    }
                );
            }
            Event::ControlTried(trial) => println!("  {}", trial.line()),
        }
    }
}

/// Runs `ringside train`.
pub fn run(args: &TrainArgs) -> anyhow::Result<ExitCode> {
    let config = train_config(args)?;
    let checkpoint = args.out.with_extension("ckpt");
    check_outputs(args, &checkpoint)?;
    let (header, data, on_disk) = training_data(&args.dataset, args.rows)?;
    let check = closed_loop_check(args, &header)?;
    let resume = args
        .resume
        .as_ref()
        .map(|p| Checkpoint::load(p))
        .transpose()?;
    let interrupted = Arc::new(AtomicBool::new(false));
    let flag = interrupted.clone();
    ctrlc::set_handler(move || flag.store(true, Ordering::SeqCst))
        .context("installing the Ctrl-C handler")?;
    println!(
        "training on {} rows ({} validation{}): X {}, G {}, Y {}; {} experts, {} hidden, {} epochs",
        header.train_rows,
        header.validation_rows,
        if on_disk { ", read from disk" } else { "" },
        header.x_columns.len(),
        header.g_columns.len(),
        header.y_columns.len(),
        config.experts,
        config.hidden,
        config.epochs
    );
    let start = Instant::now();
    let mut printer = Printer {
        start,
        total_epochs: config.epochs,
        done_batches: 0,
    };
    let mut trace = args.trace.as_deref().map(Trace::create).transpose()?;
    let mut trace_error = None;
    let mut out_of_steps = false;
    let model = train_with(&config, &header, &data, resume, check.as_ref(), |event| {
        if let Some(t) = &mut trace
            && trace_error.is_none()
            && let Err(e) = t.record(event, &config, &header)
        {
            trace_error = Some(e);
        }
        printer.print(event);
        let done_batches = printer.done_batches;
        out_of_steps = args.max_steps.is_some_and(|m| done_batches as u64 >= m);
        if interrupted.load(Ordering::SeqCst) || out_of_steps || trace_error.is_some() {
            Flow::Stop
        } else {
            Flow::Continue
        }
    })?;
    if let Some(e) = trace_error {
        return Err(e);
    }
    if let Some(t) = trace {
        println!("trace written to {}", t.finish(&config)?.display());
    }
    model.save(&args.out)?;
    let record = RunRecord::of(&model.header).save_beside(&args.out)?;
    if let Some(kept) = &model.header.kept {
        println!(
            "kept the weights after epoch {} ({}{}); run record {}",
            kept.epoch,
            kept.rule,
            kept.score
                .map_or(String::new(), |s| format!(", closed-loop score {s:.1}")),
            record.display()
        );
    }
    if interrupted.load(Ordering::SeqCst) {
        println!(
            "\ninterrupted: model so far written to {} (checkpoints go to {})",
            args.out.display(),
            checkpoint.display()
        );
        // The convention for a run ended by SIGINT.
        return Ok(ExitCode::from(130));
    }
    if out_of_steps {
        println!("stopped after {} steps (--max-steps)", printer.done_batches);
    }
    println!(
        "wrote {} ({} epochs, {:.1} s)",
        args.out.display(),
        model.header.epochs,
        start.elapsed().as_secs_f64()
    );
    Ok(ExitCode::SUCCESS)
}
