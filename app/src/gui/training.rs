//! The Train tab: a training set from the open take (as labelled now) or a dataset folder, a
//! MANN trained on a named background thread, live loss and expert-activation plots, Stop
//! (the model so far is kept), and the model file written atomically.
//!
//! The worker owns copies of what it needs; it sends messages over a channel and wakes the
//! UI, which never waits on it. The trainer crate knows nothing of egui: the worker turns
//! its events into messages and answers Stop when asked.

use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};

use egui::Ui;
use egui_plot::{Legend, Line, Plot, PlotPoints};
use ringside_core::features::dataset::{Dataset, DatasetParams, dataset_from_takes, load_dataset};
use ringside_trainer::closed_loop::{CheckPart, ClosedLoopCheck, ClosedLoopScores, between_epochs};
use ringside_trainer::model::{Model, RunRecord};
use ringside_trainer::train::{Event, Flow, TrainConfig, TrainingData, train_with};
use serde::{Deserialize, Serialize};

use super::document::Document;
use super::jobs::{BackgroundJob, Outbox, Polled};
use super::plots;
use super::take_rows::TakeRows;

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
    /// Model file; `None` puts it beside the take or in the dataset folder.
    pub out: Option<PathBuf>,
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

/// What the worker trains on.
pub enum TrainInput {
    /// Rows cut from one take.
    Take(Box<TakeRows>),
    /// A dataset folder.
    Folder(PathBuf),
}

impl TrainInput {
    /// The open take as it is now.
    #[must_use]
    pub fn from_document(doc: &Document, settings: &TrainSettings) -> Self {
        Self::Take(Box::new(TakeRows::of_document(
            doc,
            DatasetParams {
                window_frames: settings.window_frames,
                step_frames: settings.step_frames,
                mirror: settings.mirror,
                ..DatasetParams::default()
            },
        )))
    }

    /// The training set, and the closed-loop check on the take's held-out end (none for a
    /// dataset folder, whose takes are not at hand).
    fn dataset(self) -> Result<(Dataset, Option<ClosedLoopCheck>), String> {
        match self {
            Self::Folder(dir) => Ok((load_dataset(&dir).map_err(|e| e.to_string())?, None)),
            Self::Take(t) => {
                let take = t.as_labelled();
                let dataset = dataset_from_takes(&[take], &t.params).map_err(|e| e.to_string())?;
                let check = ClosedLoopCheck::from_take(
                    &take,
                    &dataset.header.layout,
                    CheckPart::HeldOut {
                        fraction: t.params.validation_fraction,
                    },
                    between_epochs(),
                )
                .map_err(|e| format!("closed-loop check: {e}"))?;
                Ok((dataset, Some(check)))
            }
        }
    }
}

/// How a finished run ended.
#[derive(Clone, Debug, PartialEq)]
pub struct Finished {
    /// The model file written.
    pub path: PathBuf,
    /// Epochs the model trained.
    pub epochs: usize,
    /// True when Stop ended it early.
    pub stopped: bool,
    /// Which epoch's weights the file holds, and why.
    pub kept: Option<ringside_trainer::model::KeptModel>,
}

/// What the worker sends.
enum Message {
    /// The training set is ready: train and validation rows.
    Rows(usize, usize),
    /// A trainer event.
    Event(Event),
    /// The run ended.
    Done(Result<Finished, String>),
}

/// A training run on its own thread. Dropping it asks it to stop and waits for the model
/// so far to be written.
pub struct TrainJob {
    job: BackgroundJob<Message>,
}

impl TrainJob {
    /// Starts training; `wake` runs on the worker whenever it has news for the UI.
    pub fn start(
        input: TrainInput,
        config: TrainConfig,
        out: PathBuf,
        wake: impl Fn() + Send + 'static,
    ) -> std::io::Result<Self> {
        let job = BackgroundJob::spawn("ringside-train", wake, move |outbox| {
            let result = run(input, &config, &out, outbox);
            outbox.send(Message::Done(result));
        })?;
        Ok(Self { job })
    }

    /// Asks the run to stop after the batch in progress (the model so far is written).
    pub fn stop(&self) {
        self.job.stop();
    }

    /// True once Stop was asked.
    #[must_use]
    pub fn stopping(&self) -> bool {
        self.job.stopping()
    }
}

/// Least time between batch messages.
const BATCH_MESSAGE_EVERY: Duration = Duration::from_millis(50);

fn run(
    input: TrainInput,
    config: &TrainConfig,
    out: &Path,
    outbox: &Outbox<Message>,
) -> Result<Finished, String> {
    let (dataset, check) = input.dataset()?;
    outbox.send(Message::Rows(
        dataset.header.train_rows,
        dataset.header.validation_rows,
    ));
    let data = TrainingData::from_dataset(&dataset).map_err(|e| e.to_string())?;
    let mut config = config.clone();
    config.checkpoint_path = Some(out.with_extension("ckpt"));
    let mut last_batch: Option<Instant> = None;
    let model: Model = train_with(&config, &dataset, &data, None, check.as_ref(), |event| {
        let send = match event {
            Event::Batch { .. } => {
                let due = last_batch.is_none_or(|t| t.elapsed() >= BATCH_MESSAGE_EVERY);
                if due {
                    last_batch = Some(Instant::now());
                }
                due
            }
            Event::Epoch { .. } | Event::Checkpoint(_) | Event::ClosedLoop(_) => true,
        };
        if send {
            outbox.send(Message::Event(event.clone()));
        }
        if outbox.stop_requested() {
            Flow::Stop
        } else {
            Flow::Continue
        }
    })
    .map_err(|e| e.to_string())?;
    model
        .save(out)
        .map_err(|e| format!("the model could not be written: {e}"))?;
    RunRecord::of(&model.header)
        .save_beside(out)
        .map_err(|e| format!("the run record could not be written: {e}"))?;
    Ok(Finished {
        path: out.to_path_buf(),
        epochs: model.header.epochs,
        stopped: outbox.stop_requested(),
        kept: model.header.kept.clone(),
    })
}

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

/// The Train tab's state.
#[derive(Default)]
pub struct TrainingPanel {
    /// The run in progress.
    pub job: Option<TrainJob>,
    /// Epochs finished in the current (or last) run.
    pub epochs: Vec<EpochRow>,
    /// Closed-loop checks of the current (or last) run.
    pub closed_loop: Vec<ClosedLoopScores>,
    /// Latest batch: epoch, batch, batches, loss.
    pub batch: Option<(usize, usize, usize, f64)>,
    /// Rows of the training set (train, validation).
    pub rows: Option<(usize, usize)>,
    /// Epochs asked for.
    pub total_epochs: usize,
    /// When the run started.
    pub started: Option<Instant>,
    /// How the last run ended.
    pub outcome: Option<Result<Finished, String>>,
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
    ) -> Result<(), String> {
        if self.running() {
            return Ok(());
        }
        config.validate().map_err(|e| e.to_string())?;
        let epochs = config.epochs;
        let job = TrainJob::start(input, config, out, wake)
            .map_err(|e| format!("cannot start training: {e}"))?;
        *self = Self {
            job: Some(job),
            total_epochs: epochs,
            started: Some(Instant::now()),
            ..Self::default()
        };
        Ok(())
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
                Polled::Message(Message::Event(Event::Checkpoint(_))) => {}
                Polled::Message(Message::Event(Event::ClosedLoop(scores))) => {
                    self.closed_loop.push(scores);
                }
                Polled::Message(Message::Done(result)) => {
                    // Batch messages are thinned out: a finished run shows its last batch.
                    if let (Ok(f), Some((_, _, batches, loss))) = (&result, self.batch)
                        && !f.stopped
                    {
                        self.batch = Some((f.epochs.saturating_sub(1), batches - 1, batches, loss));
                    }
                    self.outcome = Some(result);
                    self.job = None;
                    return true;
                }
                Polled::Empty => return false,
                Polled::Finished => {
                    self.outcome = Some(Err("the training thread stopped unexpectedly".to_owned()));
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

/// The Train tab.
pub fn training_ui(
    ui: &mut Ui,
    panel: &mut TrainingPanel,
    settings: &mut TrainSettings,
    doc: Option<&Document>,
) -> Option<String> {
    let mut message = None;
    let running = panel.running();
    ui.add_enabled_ui(!running, |ui| settings_ui(ui, settings, doc));
    let out = settings
        .out
        .clone()
        .or_else(|| default_model_path(settings, doc));
    ui.horizontal(|ui| {
        ui.label("Model file:");
        ui.label(
            out.as_ref()
                .map_or("(choose a source)".to_owned(), |p| p.display().to_string()),
        );
    });
    ui.add_enabled_ui(!running, |ui| {
        if ui.button("Save model as...").clicked()
            && let Some(p) = rfd::FileDialog::new()
                .add_filter("model", &["safetensors"])
                .set_file_name("model.safetensors")
                .save_file()
        {
            settings.out = Some(p);
        }
    });
    ui.horizontal(|ui| {
        if running {
            let stopping = panel.job.as_ref().is_some_and(TrainJob::stopping);
            if ui
                .add_enabled(
                    !stopping,
                    egui::Button::new("Stop (keeps the model so far)"),
                )
                .clicked()
                && let Some(job) = &panel.job
            {
                job.stop();
            }
        } else if ui.button("Start training").clicked() {
            message = start(ui.ctx(), panel, settings, doc, out.clone()).err();
        }
    });
    progress_ui(ui, panel);
    plots_ui(ui, panel);
    message
}

fn start(
    ctx: &egui::Context,
    panel: &mut TrainingPanel,
    settings: &TrainSettings,
    doc: Option<&Document>,
    out: Option<PathBuf>,
) -> Result<(), String> {
    let mut config = TrainConfig::preset(&settings.preset)
        .ok_or_else(|| format!("unknown preset `{}`", settings.preset))?;
    config.epochs = settings.epochs.max(1);
    let input = match settings.source {
        SourceKind::OpenTake => TrainInput::from_document(doc.ok_or("no take is open")?, settings),
        SourceKind::Folder => TrainInput::Folder(
            settings
                .folder
                .clone()
                .ok_or("choose a dataset folder first")?,
        ),
    };
    let out = out.ok_or("choose where the model goes")?;
    let ctx = ctx.clone();
    panel.start(input, config, out, move || ctx.request_repaint())
}

fn settings_ui(ui: &mut Ui, settings: &mut TrainSettings, doc: Option<&Document>) {
    ui.heading("Training set");
    ui.radio_value(
        &mut settings.source,
        SourceKind::OpenTake,
        "The open take, as labelled now",
    );
    if settings.source == SourceKind::OpenTake {
        ui.indent("take_rows", |ui| {
            if let Some(d) = doc {
                let punches = d
                    .labels
                    .labels()
                    .iter()
                    .filter(|l| l.track.is_punch())
                    .count();
                ui.label(format!(
                    "{} frames, {punches} punch labels{}",
                    d.frame_count(),
                    if d.take.cleanup_enabled {
                        ", cleaned"
                    } else {
                        ""
                    }
                ));
            } else {
                ui.label("No take is open.");
            }
            ui.add(egui::Slider::new(&mut settings.window_frames, 2..=60).text("window w"));
            ui.add(egui::Slider::new(&mut settings.step_frames, 1..=10).text("step fs"));
            ui.checkbox(&mut settings.mirror, "Add the mirrored take");
        });
    }
    ui.radio_value(&mut settings.source, SourceKind::Folder, "A dataset folder");
    if settings.source == SourceKind::Folder {
        ui.indent("folder_rows", |ui| {
            ui.label(
                settings
                    .folder
                    .as_ref()
                    .map_or("(none chosen)".to_owned(), |p| p.display().to_string()),
            );
            if ui.button("Choose folder...").clicked()
                && let Some(p) = rfd::FileDialog::new().pick_folder()
            {
                settings.folder = Some(p);
            }
        });
    }
    ui.heading("Network");
    let before = settings.preset.clone();
    egui::ComboBox::from_label("Preset")
        .selected_text(settings.preset.clone())
        .show_ui(ui, |ui| {
            for (name, _) in PRESETS {
                ui.selectable_value(&mut settings.preset, name.to_owned(), name);
            }
        });
    if settings.preset != before
        && let Some(c) = TrainConfig::preset(&settings.preset)
    {
        settings.epochs = c.epochs;
    }
    if let Some((_, line)) = PRESETS.iter().find(|(n, _)| *n == settings.preset) {
        ui.label(*line);
    }
    ui.add(egui::Slider::new(&mut settings.epochs, 1..=300).text("epochs"));
}

fn progress_ui(ui: &mut Ui, panel: &TrainingPanel) {
    if let Some((train, validation)) = panel.rows {
        ui.label(format!(
            "{train} training rows, {validation} validation rows"
        ));
    } else if panel.running() {
        ui.horizontal(|ui| {
            ui.spinner();
            ui.label("building the training set");
        });
    }
    if panel.running() || panel.batch.is_some() {
        let (done, eta) = panel.progress();
        let text = match panel.batch {
            Some((epoch, batch, batches, loss)) => format!(
                "epoch {}/{} batch {}/{batches} loss {loss:.4}{}",
                epoch + 1,
                panel.total_epochs,
                batch + 1,
                eta.filter(|_| panel.running())
                    .map_or(String::new(), |s| format!(", {s:.0} s left"))
            ),
            None => "starting".to_owned(),
        };
        ui.add(egui::ProgressBar::new(done).text(text));
    }
    if let Some(last) = panel.epochs.last() {
        ui.label(format!(
            "epoch {}: train {:.5}, validation {}, learning rate {:.2e}",
            panel.epochs.len(),
            last.train,
            last.validation
                .map_or("-".to_owned(), |v| format!("{v:.5}")),
            last.learning_rate
        ));
    }
    match &panel.outcome {
        Some(Ok(f)) => {
            ui.label(format!(
                "{} {} ({} epochs)",
                if f.stopped {
                    "Stopped; the model so far is in"
                } else {
                    "Done: wrote"
                },
                f.path.display(),
                f.epochs
            ));
            if let Some(k) = &f.kept {
                ui.label(format!(
                    "It holds the weights after epoch {} ({}{}).",
                    k.epoch,
                    k.rule,
                    k.score
                        .map_or(String::new(), |s| format!(", closed-loop score {s:.1}"))
                ));
            }
        }
        Some(Err(e)) => {
            ui.colored_label(ui.visuals().error_fg_color, e);
        }
        None => {}
    }
}

fn plots_ui(ui: &mut Ui, panel: &TrainingPanel) {
    if panel.epochs.is_empty() {
        return;
    }
    ui.label("Loss (normalized MSE) per epoch");
    let series = |f: &dyn Fn(&EpochRow) -> Option<f64>| -> Vec<[f64; 2]> {
        panel
            .epochs
            .iter()
            .enumerate()
            .filter_map(|(i, e)| f(e).map(|v| [(i + 1) as f64, v]))
            .collect()
    };
    let train = series(&|e| Some(e.train));
    let validation = series(&|e| e.validation);
    Plot::new("training_loss")
        .height(150.0)
        .legend(Legend::default())
        .show(ui, |plot| {
            plot.line(Line::new("train", PlotPoints::from(train)));
            plot.line(Line::new("validation", PlotPoints::from(validation)));
        });
    if !panel.closed_loop.is_empty() {
        ui.label("Closed-loop checks: score (lower is better), PA %, SPE cm")
            .on_hover_text(
                "score = (100 - PA) + SPE + 10 FSE + 100 x trials that diverged; punches at the take's held-out targets and a 2 x 2 x 2 grid per hand, 150 frames of stepping each way, a 300-frame soak",
            );
        let points = |f: &dyn Fn(&ClosedLoopScores) -> f64| -> Vec<[f64; 2]> {
            panel
                .closed_loop
                .iter()
                .map(|c| [c.epoch as f64, f(c)])
                .collect()
        };
        Plot::new("closed_loop")
            .height(150.0)
            .legend(Legend::default())
            .include_y(0.0)
            .show(ui, |plot| {
                plot.line(Line::new("score", PlotPoints::from(points(&|c| c.score))));
                plot.line(Line::new(
                    "PA (all punches)",
                    PlotPoints::from(points(&|c| 0.5 * (c.dataset_pa + c.uniform_pa))),
                ));
                plot.line(Line::new("SPE", PlotPoints::from(points(&|c| c.spe_cm))));
            });
        if let Some(last) = panel.closed_loop.last() {
            ui.label(last.line());
        }
    }
    let experts = panel.epochs.last().map_or(0, |e| e.experts.len());
    if experts == 0 {
        return;
    }
    ui.label("Mean expert activation on the probe rows, latest epoch");
    let latest = panel
        .epochs
        .last()
        .map(|e| e.experts.clone())
        .unwrap_or_default();
    plots::expert_bars(ui, "expert_activation", 120.0, "latest epoch", &latest);
    ui.label("Mean activation per expert over epochs");
    plots::expert_lines(ui, "expert_history", 120.0, experts, |k| {
        series(&|e| e.experts.get(k).copied())
    });
}
