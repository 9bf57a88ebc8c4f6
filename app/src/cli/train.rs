//! `ringside train`: train a MANN on a dataset folder with a progress line, ETA and
//! per-epoch losses; Ctrl-C saves a checkpoint and the model so far.

use std::io::Write as _;
use std::path::PathBuf;
use std::process::ExitCode;
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::Instant;

use anyhow::Context as _;
use clap::Args;
use ringside_core::dataset::load_dataset;
use ringside_trainer::train::{Checkpoint, Event, Flow, TrainConfig, TrainingData, train};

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
}

/// Runs `ringside train`.
pub fn run(args: &TrainArgs) -> anyhow::Result<ExitCode> {
    let mut config = TrainConfig::preset(&args.preset)
        .with_context(|| format!("--preset `{}`: expected thesis, mann or quick", args.preset))?;
    if let Some(e) = args.epochs {
        config.epochs = e;
    }
    let checkpoint = args.out.with_extension("ckpt");
    config.checkpoint_path = Some(checkpoint.clone());
    let dataset = load_dataset(&args.dataset).map_err(|e| anyhow::anyhow!(e))?;
    let data = TrainingData::from_dataset(&dataset).map_err(|e| anyhow::anyhow!(e))?;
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
        "training on {} rows ({} validation): X {}, G {}, Y {}; {} experts, {} hidden, {} epochs",
        dataset.header.train_rows,
        dataset.header.validation_rows,
        dataset.header.x_columns.len(),
        dataset.header.g_columns.len(),
        dataset.header.y_columns.len(),
        config.experts,
        config.hidden,
        config.epochs
    );
    let start = Instant::now();
    let total_epochs = config.epochs;
    let mut done_batches = 0usize;
    let model = train(&config, &dataset, &data, resume, |event| {
        match event {
            Event::Batch {
                epoch,
                batch,
                batches,
                loss,
            } => {
                done_batches += 1;
                if batch % 20 == 0 {
                    let per = start.elapsed().as_secs_f64() / done_batches as f64;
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
        }
        if interrupted.load(Ordering::SeqCst) {
            Flow::Stop
        } else {
            Flow::Continue
        }
    })?;
    model.save(&args.out)?;
    if interrupted.load(Ordering::SeqCst) {
        println!(
            "\ninterrupted: model so far written to {} (checkpoints go to {})",
            args.out.display(),
            checkpoint.display()
        );
    } else {
        println!(
            "wrote {} ({} epochs, {:.1} s)",
            args.out.display(),
            model.header.epochs,
            start.elapsed().as_secs_f64()
        );
    }
    Ok(ExitCode::SUCCESS)
}
