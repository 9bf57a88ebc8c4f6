//! The Train tab: a training set from the open take (as labelled now) or a dataset folder, a
//! MANN trained on a named background thread, live loss and expert-activation plots, Stop
//! (the model so far is kept), and the model file written atomically.
//!
//! The worker owns copies of what it needs; it sends messages over a channel and wakes the
//! UI, which never waits on it. The trainer crate knows nothing of egui: the worker turns
//! its events into messages and answers Stop when asked.
//!
//! Split by concern: [`job`] (the worker and what it writes), [`runs`] (the run records of
//! the model's folder and the sweep launcher's grid), [`ui`] (the tab's widgets); this file
//! holds the settings, the queue of runs and the panel's state fed by the worker's
//! messages.

mod job;
pub mod runs;
mod ui;

use std::path::PathBuf;
use std::time::Instant;

use ringside_trainer::closed_loop::ClosedLoopScores;
use ringside_trainer::optimizer::MomentPrecision;
use ringside_trainer::train::{Event, TrainConfig};
use serde::{Deserialize, Serialize};

use super::document::Document;
use super::error::GuiError;
use super::jobs::Polled;

/// Where the training rows come from.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
pub enum SourceKind {
    /// The open take, with its labels and cleanup as they are now.
    #[default]
    OpenTake,
    /// A dataset folder written by `ringside dataset`.
    Folder,
}

/// Settings of the Train tab (saved between runs).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default)]
pub struct TrainSettings {
    /// Where the rows come from.
    pub source: SourceKind,
    /// The dataset folder, for [`SourceKind::Folder`].
    pub folder: Option<PathBuf>,
    /// Trajectory half-width `w` and sample step `fs` for rows cut from the open take.
    pub window_frames: usize,
    /// Sample step `fs`, frames.
    pub step_frames: usize,
    /// Add the mirrored take.
    pub mirror: bool,
    /// Preset: `quick`, `thesis` or `mann`.
    pub preset: String,
    /// Epochs (the preset's unless changed).
    pub epochs: usize,
    /// Store the optimizer's moments in bf16 (off: f32).
    pub bf16_moments: bool,
    /// Model file; `None` puts it beside the take or in the dataset folder.
    pub out: Option<PathBuf>,
}

impl TrainSettings {
    /// The training settings these choose: the preset, with the epochs and moments set here.
    pub fn config(&self) -> Result<TrainConfig, GuiError> {
        let mut c = TrainConfig::preset(&self.preset)
            .ok_or_else(|| GuiError::UnknownPreset(self.preset.clone()))?;
        c.epochs = self.epochs.max(1);
        c.optimizer.moments = if self.bf16_moments {
            MomentPrecision::Bf16
        } else {
            MomentPrecision::F32
        };
        Ok(c)
    }
}

impl Default for TrainSettings {
    fn default() -> Self {
        Self {
            source: SourceKind::OpenTake,
            folder: None,
            window_frames: 14,
            step_frames: 3,
            mirror: false,
            preset: "quick".to_owned(),
            epochs: TrainConfig::quick().epochs,
            bf16_moments: false,
            out: None,
        }
    }
}

/// The presets offered, with a line each.
const PRESETS: [(&str, &str); 3] = [
    (
        "quick",
        "4 experts, 64 hidden, lr 1e-3: minutes, to try the pipeline",
    ),
    (
        "thesis",
        "8 experts, 512 hidden, lr 1e-3, batch 32 (the thesis' best)",
    ),
    (
        "mann",
        "8 experts, 512 hidden, lr 1e-4, wd 2.5e-3, keep 0.7 (the MANN paper)",
    ),
];

/// One finished epoch as plotted.
#[derive(Clone, Debug, PartialEq)]
pub struct EpochRow {
    /// Training loss.
    pub train: f64,
    /// Validation loss.
    pub validation: Option<f64>,
    /// Learning rate at its end.
    pub learning_rate: f64,
    /// Mean activation of each expert over the probe rows.
    pub experts: Vec<f64>,
}

/// Runs waiting their turn (the sweep launcher): what they train on, each run's config and
/// model file, how many there were and how many finished, and the UI's wake-up.
pub struct Queue {
    input: TrainInput,
    runs: std::collections::VecDeque<(TrainConfig, PathBuf)>,
    /// Runs queued in all.
    pub total: usize,
    /// Runs finished (written) so far.
    pub finished: Vec<PathBuf>,
    wake: std::sync::Arc<dyn Fn() + Send + Sync>,
}

/// The Train tab's state.
#[derive(Default)]
pub struct TrainingPanel {
    /// The sweep under way, if any.
    pub queue: Option<Queue>,
    /// The run records of the model's folder.
    pub runs: runs::RunsPanel,
    /// The sweep launcher's values: learning rates, expert counts, hidden sizes.
    pub sweep_text: [String; 3],
    /// The run in progress.
    pub job: Option<TrainJob>,
    /// Epochs finished in the current (or last) run.
    pub epochs: Vec<EpochRow>,
    /// Closed-loop checks of the current (or last) run.
    pub closed_loop: Vec<ClosedLoopScores>,
    /// The long soaks at the end of the current (or last) run: one line per epoch driven.
    pub final_soaks: Vec<String>,
    /// Latest batch: epoch, batch, batches, loss.
    pub batch: Option<(usize, usize, usize, f64)>,
    /// Rows of the training set (train, validation).
    pub rows: Option<(usize, usize)>,
    /// Epochs asked for.
    pub total_epochs: usize,
    /// When the run started.
    pub started: Option<Instant>,
    /// How the last run ended.
    pub outcome: Option<Result<Finished, GuiError>>,
    /// A model a run just wrote, for the app to make current (taken once).
    pub new_model: Option<PathBuf>,
}

impl TrainingPanel {
    /// True while a run is going.
    #[must_use]
    pub fn running(&self) -> bool {
        self.job.is_some()
    }

    /// Starts a run (ignored while one is going).
    pub fn start(
        &mut self,
        input: TrainInput,
        config: TrainConfig,
        out: PathBuf,
        wake: impl Fn() + Send + 'static,
    ) -> Result<(), GuiError> {
        if self.running() {
            return Ok(());
        }
        config.validate().map_err(|e| GuiError::Failed(e.into()))?;
        let epochs = config.epochs;
        let job = TrainJob::start(input, config, out, wake)
            .map_err(|e| GuiError::spawn("training", e))?;
        *self = Self {
            job: Some(job),
            total_epochs: epochs,
            started: Some(Instant::now()),
            queue: self.queue.take(),
            runs: std::mem::take(&mut self.runs),
            sweep_text: std::mem::take(&mut self.sweep_text),
            ..Self::default()
        };
        Ok(())
    }

    /// Queues `runs` on `input` and starts the first; each next one starts when the one
    /// before finishes, and Stop ends the queue (keeping what finished and the model so
    /// far of the one under way).
    pub fn start_queue(
        &mut self,
        input: TrainInput,
        runs: Vec<(TrainConfig, PathBuf)>,
        wake: impl Fn() + Send + Sync + 'static,
    ) -> Result<(), GuiError> {
        if self.running() || runs.is_empty() {
            return Ok(());
        }
        self.queue = Some(Queue {
            input,
            total: runs.len(),
            runs: runs.into(),
            finished: Vec::new(),
            wake: std::sync::Arc::new(wake),
        });
        self.start_next()
    }

    /// Starts the queue's next run; ends the queue when none is left.
    fn start_next(&mut self) -> Result<(), GuiError> {
        let Some(q) = self.queue.as_mut() else {
            return Ok(());
        };
        let Some((config, out)) = q.runs.pop_front() else {
            return Ok(());
        };
        let (input, wake) = (q.input.clone(), q.wake.clone());
        self.start(input, config, out, move || wake())
    }

    /// Ends the queue after the run under way (which stops now, keeping its model so far).
    pub fn stop_queue(&mut self) {
        if let Some(q) = self.queue.as_mut() {
            q.runs.clear();
        }
        if let Some(job) = &self.job {
            job.stop();
        }
    }

    /// Takes in what the worker sent; true when a run just ended.
    pub fn poll(&mut self) -> bool {
        let Some(job) = self.job.as_ref() else {
            return false;
        };
        loop {
            match job.job.poll() {
                Polled::Message(Message::Rows(train, validation)) => {
                    self.rows = Some((train, validation));
                }
                Polled::Message(Message::Event(Event::Batch {
                    epoch,
                    batch,
                    batches,
                    loss,
                })) => self.batch = Some((epoch, batch, batches, loss)),
                Polled::Message(Message::Event(Event::Epoch {
                    train_loss,
                    validation_loss,
                    learning_rate,
                    gating,
                    ..
                })) => self.epochs.push(EpochRow {
                    train: train_loss,
                    validation: validation_loss,
                    learning_rate,
                    experts: mean_activation(&gating),
                }),
                Polled::Message(Message::Event(
                    Event::Checkpoint(_) | Event::Started(_) | Event::Shuffled { .. },
                )) => {}
                Polled::Message(Message::Event(Event::ClosedLoop(scores))) => {
                    self.closed_loop.push(scores);
                }
                Polled::Message(Message::Event(Event::FinalSoak {
                    epoch, failures, ..
                })) => self.final_soaks.push(final_soak_line(epoch, &failures)),
                Polled::Message(Message::Event(Event::ControlTried(trial))) => {
                    self.final_soaks.push(trial.line());
                }
                Polled::Message(Message::Done(result)) => {
                    // Batch messages are thinned out: a finished run shows its last batch.
                    if let (Ok(f), Some((_, _, batches, loss))) = (&result, self.batch)
                        && !f.stopped
                    {
                        self.batch = Some((f.epochs.saturating_sub(1), batches - 1, batches, loss));
                    }
                    let go_on = matches!(&result, Ok(f) if !f.stopped);
                    if let (Some(q), Ok(f)) = (self.queue.as_mut(), &result) {
                        q.finished.push(f.path.clone());
                        if !go_on {
                            q.runs.clear();
                        }
                    }
                    self.outcome = Some(result);
                    self.job = None;
                    if self.queue.as_ref().is_some_and(|q| !q.runs.is_empty()) {
                        if let Err(e) = self.start_next() {
                            self.outcome = Some(Err(e));
                        }
                        // The queue goes on: the run just finished is not the end.
                        return self.job.is_none();
                    }
                    return true;
                }
                Polled::Empty => return false,
                Polled::Finished => {
                    self.outcome = Some(Err(GuiError::Ended(
                        job.job.ended_text("the training thread"),
                    )));
                    self.job = None;
                    return true;
                }
            }
        }
    }

    /// Fraction of the run done and the seconds it is expected to take still.
    #[must_use]
    pub fn progress(&self) -> (f32, Option<f64>) {
        let Some((epoch, batch, batches, _)) = self.batch else {
            return (0.0, None);
        };
        let total = self.total_epochs.max(1) as f64;
        let done = (epoch as f64 + (batch + 1) as f64 / batches.max(1) as f64) / total;
        let eta = self.started.map(|s| {
            let elapsed = s.elapsed().as_secs_f64();
            elapsed / done.max(1e-9) * (1.0 - done)
        });
        (done.clamp(0.0, 1.0) as f32, eta)
    }
}

/// Mean of each column of the probe rows' activations.
fn mean_activation(gating: &[Vec<f32>]) -> Vec<f64> {
    let k = gating.first().map_or(0, Vec::len);
    (0..k)
        .map(|e| gating.iter().map(|row| f64::from(row[e])).sum::<f64>() / gating.len() as f64)
        .collect()
}

/// Where the model goes unless chosen: beside the take (`take.model.safetensors`) or in the
/// dataset folder.
#[must_use]
pub fn default_model_path(settings: &TrainSettings, doc: Option<&Document>) -> Option<PathBuf> {
    match settings.source {
        SourceKind::OpenTake => doc.map(|d| d.path.with_extension("model.safetensors")),
        SourceKind::Folder => settings
            .folder
            .as_ref()
            .map(|f| f.join("model.safetensors")),
    }
}

use job::Message;
pub use job::{Finished, TrainInput, TrainJob};
pub use ui::{training_act, training_ui};

/// One line on a long soak at the end of a run.
#[must_use]
pub fn final_soak_line(epoch: usize, failures: &[String]) -> String {
    if failures.is_empty() {
        format!("epoch {epoch} passed the long soak: kept")
    } else {
        format!(
            "epoch {epoch} failed the long soak: {}",
            failures.join("; ")
        )
    }
}

/// `n` and the noun in its number: "1 run", "3 runs".
fn plural(n: usize, one: &str, many: &str) -> String {
    format!("{n} {}", if n == 1 { one } else { many })
}

impl crate::gui::jobs::PanelJob for TrainingPanel {
    /// A run that ended says how, and leaves the model it wrote in `new_model`.
    fn poll_news(&mut self) -> Option<String> {
        if !self.poll() {
            return None;
        }
        match &self.outcome {
            Some(Ok(f)) => {
                self.new_model = Some(f.path.clone());
                Some(format!(
                    "training {}: {} ({} epochs), now the current model",
                    if f.stopped { "stopped" } else { "done" },
                    f.path.display(),
                    f.epochs
                ))
            }
            Some(Err(e)) => Some(format!("training failed: {}", e.text())),
            None => None,
        }
    }
}
