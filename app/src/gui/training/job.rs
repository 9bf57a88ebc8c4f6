//! The training worker: what it trains on (the open take's rows or a dataset folder), the
//! run on a named background thread that streams trainer events back, and what it writes
//! (the model, atomically, and its run record).

use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};

use ringside_core::features::dataset::{Dataset, DatasetParams, dataset_from_takes, load_dataset};
use ringside_trainer::closed_loop::{CheckPart, ClosedLoopCheck, between_epochs};
use ringside_trainer::model::{Model, RunRecord};
use ringside_trainer::train::{Event, Flow, TrainConfig, TrainingData, train_with};

use super::TrainSettings;
use crate::gui::document::Document;
use crate::gui::error::GuiError;
use crate::gui::jobs::{BackgroundJob, Outbox};
use crate::gui::take_rows::TakeRows;

/// What the worker trains on.
#[derive(Clone)]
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
    fn dataset(self) -> Result<(Dataset, Option<ClosedLoopCheck>), GuiError> {
        match self {
            Self::Folder(dir) => Ok((
                load_dataset(&dir).map_err(|e| GuiError::file(&dir, e))?,
                None,
            )),
            Self::Take(t) => {
                let take = t.as_labelled();
                let dataset = dataset_from_takes(&[take], &t.params)
                    .map_err(|e| GuiError::step("the training set", e))?;
                let check = ClosedLoopCheck::from_take(
                    &take,
                    &dataset.header.layout,
                    CheckPart::HeldOut {
                        fraction: t.params.validation_fraction,
                    },
                    between_epochs(),
                )
                .map_err(|e| GuiError::step("closed-loop check", e))?;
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
pub(super) enum Message {
    /// The training set is ready: train and validation rows.
    Rows(usize, usize),
    /// A trainer event.
    Event(Event),
    /// The run ended.
    Done(Result<Finished, GuiError>),
}

/// A training run on its own thread. Dropping it asks it to stop and waits for the model
/// so far to be written.
pub struct TrainJob {
    pub(super) job: BackgroundJob<Message>,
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
) -> Result<Finished, GuiError> {
    let (dataset, check) = input.dataset()?;
    outbox.send(Message::Rows(
        dataset.header.train_rows,
        dataset.header.validation_rows,
    ));
    let data = TrainingData::from_dataset(&dataset).map_err(|e| GuiError::Failed(e.into()))?;
    let mut config = config.clone();
    config.checkpoint_path = Some(out.with_extension("ckpt"));
    let mut last_batch: Option<Instant> = None;
    let model: Model = train_with(
        &config,
        &dataset.header,
        &data,
        None,
        check.as_ref(),
        |event| {
            let send = match event {
                // The window shows neither the weights nor the order.
                Event::Started(_) | Event::Shuffled { .. } => false,
                Event::Batch { .. } => {
                    let due = last_batch.is_none_or(|t| t.elapsed() >= BATCH_MESSAGE_EVERY);
                    if due {
                        last_batch = Some(Instant::now());
                    }
                    due
                }
                Event::Epoch { .. }
                | Event::Checkpoint(_)
                | Event::ClosedLoop(_)
                | Event::FinalSoak { .. }
                | Event::ControlTried(_) => true,
            };
            if send {
                outbox.send(Message::Event(event.clone()));
            }
            if outbox.stop_requested() {
                Flow::Stop
            } else {
                Flow::Continue
            }
        },
    )
    .map_err(|e| GuiError::Failed(e.into()))?;
    model
        .save(out)
        .map_err(|e| GuiError::step("the model could not be written", e))?;
    RunRecord::of(&model.header)
        .save_beside(out)
        .map_err(|e| GuiError::step("the run record could not be written", e))?;
    Ok(Finished {
        path: out.to_path_buf(),
        epochs: model.header.epochs,
        stopped: outbox.stop_requested(),
        kept: model.header.kept.clone(),
    })
}
