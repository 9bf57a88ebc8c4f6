//! The training loop: normalized rows, reshuffled every epoch, MSE, `AdamWR` per batch,
//! events to a callback that may stop the run, checkpoints that resume to the same numbers,
//! and a clear error on a non-finite loss.

use std::path::{Path, PathBuf};

use ndarray::Array2;
use ringside_core::features::dataset::{DatasetError, DatasetHeader};
use ringside_core::rng::Rng;
use safetensors::tensor::Dtype;
use serde::{Deserialize, Serialize};

use crate::bf16::Bf16;
use crate::closed_loop::{ClosedLoopCheck, ClosedLoopScores};
use crate::control_settings::ControlSettings;
use crate::controller::ControllerError;
use crate::model::{EpochRecord, KeptModel, MODEL_FORMAT_VERSION, Model, ModelHeader};
use crate::network::{Cache, Dims, DropoutRng, Mann, mse};
use crate::optimizer::{AdamW, AdamWConfig, Moments, WeightDecayMode};
use crate::soak::{SoakGoal, SoakReport};

mod rows;
mod side_by_side;

pub use rows::{DiskRows, Rows, TrainingData};

/// Training settings.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct TrainConfig {
    /// Experts K.
    pub experts: usize,
    /// MPN hidden units.
    pub hidden: usize,
    /// Gating hidden units.
    pub gating_hidden: usize,
    /// Rows per batch.
    pub batch_size: usize,
    /// Epochs to run.
    pub epochs: usize,
    /// Dropout keep probability (1 = off).
    pub keep_probability: f64,
    /// Optimizer.
    pub optimizer: AdamWConfig,
    /// Seed of initialization, shuffling and dropout.
    pub seed: u64,
    /// Rows of the validation set whose gating activations are reported each epoch.
    pub probe_rows: usize,
    /// Write a checkpoint every this many epochs (0 = never).
    pub checkpoint_every: usize,
    /// Where checkpoints go.
    pub checkpoint_path: Option<PathBuf>,
    /// Run the closed-loop check (when one is given) every this many epochs, and after the
    /// last (0 = only after the last).
    #[serde(default = "default_closed_loop_every")]
    pub closed_loop_every: usize,
    /// Which weights the model keeps.
    #[serde(default)]
    pub keep: Keep,
    /// Stop when this many closed-loop checks in a row did not improve on the best score
    /// (`None`: run every epoch).
    #[serde(default)]
    pub early_stop_checks: Option<usize>,
    /// Standard deviation of Gaussian noise added to the normalized inputs of every
    /// training batch (0: none).
    #[serde(default)]
    pub input_noise_std: f32,
    /// With `keep == Best`, the checked epochs are driven this many frames of free driving
    /// (the soak of `ringside evaluate --soak`), best score first, and the first that passes
    /// ([`crate::soak::SoakReport::failures`]) is kept (36,000: 10 minutes; 0: none). A
    /// 300-frame soak between epochs kept an epoch that fell apart after 400 frames.
    #[serde(default)]
    pub final_soak_frames: usize,
}

fn default_closed_loop_every() -> usize {
    5
}

/// Which weights a run keeps.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Keep {
    /// The epoch with the best (lowest) closed-loop score; the last epoch when no check ran.
    #[default]
    Best,
    /// The last epoch.
    Last,
}

impl std::str::FromStr for Keep {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        match s {
            "best" => Ok(Self::Best),
            "last" => Ok(Self::Last),
            _ => Err(format!("`{s}`: expected best or last")),
        }
    }
}

impl TrainConfig {
    /// The thesis' best settings: lr 1e-3, 8 experts, 512 hidden, batch 32.
    #[must_use]
    pub fn thesis() -> Self {
        Self {
            experts: 8,
            hidden: 512,
            gating_hidden: 32,
            batch_size: 32,
            epochs: 150,
            keep_probability: 1.0,
            optimizer: AdamWConfig {
                learning_rate: 1e-3,
                ..AdamWConfig::default()
            },
            seed: 1,
            probe_rows: 64,
            checkpoint_every: 10,
            checkpoint_path: None,
            closed_loop_every: default_closed_loop_every(),
            keep: Keep::Best,
            early_stop_checks: None,
            input_noise_std: 0.0,
            final_soak_frames: 36_000,
        }
    }

    /// The original MANN code: lr 1e-4, wd 2.5e-3, keep 0.7, gating hidden 32, 150 epochs.
    #[must_use]
    pub fn mann_paper() -> Self {
        Self {
            keep_probability: 0.7,
            optimizer: AdamWConfig {
                learning_rate: 1e-4,
                weight_decay: 2.5e-3,
                weight_decay_mode: WeightDecayMode::Normalized,
                ..AdamWConfig::default()
            },
            ..Self::thesis()
        }
    }

    /// A small, fast setting for trying the pipeline (4 experts, 64 hidden, 10 epochs).
    #[must_use]
    pub fn quick() -> Self {
        Self {
            experts: 4,
            hidden: 64,
            gating_hidden: 16,
            epochs: 10,
            checkpoint_every: 0,
            final_soak_frames: 0,
            ..Self::thesis()
        }
    }

    /// A preset by name: `thesis`, `mann`, `quick`.
    #[must_use]
    pub fn preset(name: &str) -> Option<Self> {
        match name {
            "thesis" => Some(Self::thesis()),
            "mann" => Some(Self::mann_paper()),
            "quick" => Some(Self::quick()),
            _ => None,
        }
    }

    /// Checks every field.
    pub fn validate(&self) -> Result<(), TrainError> {
        let at_least_one = |field: &'static str, value: usize| {
            if value == 0 {
                Err(TrainError::Config {
                    field,
                    value: value.to_string(),
                    allowed: "at least 1",
                })
            } else {
                Ok(())
            }
        };
        // Zero epochs would write an untrained model and call it a success.
        at_least_one("epochs", self.epochs)?;
        at_least_one("experts", self.experts)?;
        at_least_one("hidden", self.hidden)?;
        at_least_one("gating_hidden", self.gating_hidden)?;
        at_least_one("batch_size", self.batch_size)?;
        if !(self.keep_probability > 0.0 && self.keep_probability <= 1.0) {
            return Err(TrainError::Config {
                field: "keep_probability",
                value: self.keep_probability.to_string(),
                allowed: "(0, 1]",
            });
        }
        if !(self.input_noise_std.is_finite() && (0.0..=10.0).contains(&self.input_noise_std)) {
            return Err(TrainError::Config {
                field: "input_noise_std",
                value: self.input_noise_std.to_string(),
                allowed: "between 0 and 10",
            });
        }
        let lr = self.optimizer.learning_rate;
        if !(lr.is_finite() && lr > 0.0) {
            return Err(TrainError::Config {
                field: "optimizer.learning_rate",
                value: lr.to_string(),
                allowed: "a positive number",
            });
        }
        Ok(())
    }
}

/// What the run reports.
#[derive(Clone, Debug, PartialEq)]
pub enum Event {
    /// The run is about to take its first step from these weights (the initialization, or
    /// the checkpoint resumed from): what another trainer needs to start from the same
    /// point (`ringside train --trace`).
    Started(Box<Mann<f32>>),
    /// An epoch's rows were shuffled: the batches take them in this order, `batch_size` at
    /// a time.
    Shuffled {
        /// Epoch (0-based).
        epoch: usize,
        /// Training row indices.
        order: Vec<usize>,
    },
    /// A batch finished.
    Batch {
        /// Epoch (0-based).
        epoch: usize,
        /// Batch within the epoch.
        batch: usize,
        /// Batches per epoch.
        batches: usize,
        /// Its loss.
        loss: f64,
    },
    /// An epoch finished.
    Epoch {
        /// Epoch (0-based).
        epoch: usize,
        /// Mean training loss.
        train_loss: f64,
        /// Validation loss (`None` without validation rows).
        validation_loss: Option<f64>,
        /// Learning rate at the epoch's end.
        learning_rate: f64,
        /// Gating activations of the probe rows (rows x K).
        gating: Vec<Vec<f32>>,
    },
    /// A checkpoint was written.
    Checkpoint(PathBuf),
    /// The closed-loop check ran on the model as it stood after an epoch.
    ClosedLoop(ClosedLoopScores),
    /// A checked epoch was driven in the long soak before it could be kept.
    FinalSoak {
        /// The epoch.
        epoch: usize,
        /// What the soak measured.
        report: SoakReport,
        /// The goals it missed (empty: kept).
        failures: Vec<String>,
    },
    /// The kept weights were driven with other controller settings than the check's.
    ControlTried(Box<ControlTrial>),
}

/// The kept weights driven with other controller settings than the check's.
#[derive(Clone, Debug, PartialEq)]
pub struct ControlTrial {
    /// The settings tried.
    pub settings: ControlSettings,
    /// The check's figures with them.
    pub scores: ClosedLoopScores,
    /// The check's figures with its own settings.
    pub base: ClosedLoopScores,
    /// The goals the long soak missed with them, each with its sentence (`None`: not
    /// soaked, as the score was no better or better settings had passed already).
    pub failures: Option<Vec<(SoakGoal, String)>>,
    /// They became the model's own settings.
    pub chosen: bool,
}

impl ControlTrial {
    /// One line for a terminal or the Train tab.
    #[must_use]
    pub fn line(&self) -> String {
        let texts = |f: &[(SoakGoal, String)]| {
            f.iter()
                .map(|(_, text)| text.as_str())
                .collect::<Vec<_>>()
                .join("; ")
        };
        let verdict = match (&self.failures, self.chosen) {
            (Some(f), true) if !f.is_empty() => format!(
                "missed in the long soak only what the check's own settings missed too ({}): saved as the model's own settings",
                texts(f)
            ),
            (_, true) => "passed the long soak: saved as the model's own settings".to_owned(),
            (Some(f), false) => {
                format!("failed the long soak: {}", texts(f))
            }
            (None, false) if self.scores.beats(&self.base) => {
                "not soaked: better settings passed already".to_owned()
            }
            (None, false) => "no better".to_owned(),
        };
        let goals = |s: &ClosedLoopScores| match s.missed_step_goals() {
            m if m.is_empty() => "meeting the stepping goals".to_owned(),
            m => format!("missing {}", m.join(", ")),
        };
        format!(
            "controller with {}: score {:.1}, {}; the check's own settings {:.1}, {}; {verdict}",
            self.settings.differences_text(),
            self.scores.score,
            goals(&self.scores),
            self.base.score,
            goals(&self.base)
        )
    }
}

/// The callback's answer.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Flow {
    /// Keep going.
    Continue,
    /// Stop after this step and return the model so far.
    Stop,
}

/// Why training failed.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum TrainError {
    /// A setting outside its range.
    #[error("training setting {field} must be {allowed}, got {value}")]
    Config {
        /// Field name.
        field: &'static str,
        /// The value given.
        value: String,
        /// What it may be.
        allowed: &'static str,
    },
    /// The dataset has no training rows.
    #[error("the dataset has no training rows")]
    NoRows,
    /// A matrix's length is not a whole number of rows.
    #[error("the {matrix} matrix has {len} values, not a whole number of rows of {columns}")]
    Shape {
        /// Which matrix (`train.x`, ...).
        matrix: &'static str,
        /// Its values.
        len: usize,
        /// Columns per row.
        columns: usize,
    },
    /// The checkpoint's network has other sizes than this dataset and config.
    #[error(
        "the checkpoint's network {checkpoint:?} does not fit this dataset and config {wanted:?}"
    )]
    Resume {
        /// The checkpoint's.
        checkpoint: Dims,
        /// This run's.
        wanted: Dims,
    },
    /// The loss became NaN or infinite.
    #[error(
        "the loss became {loss} at epoch {epoch}, batch {batch}; training stopped (the last checkpoint, if any, is intact)"
    )]
    NonFinite {
        /// Epoch.
        epoch: usize,
        /// Batch.
        batch: usize,
        /// The value.
        loss: f64,
    },
    /// A checkpoint could not be read or written.
    #[error("checkpoint {}: {message}", path.display())]
    Checkpoint {
        /// File.
        path: PathBuf,
        /// What failed.
        message: String,
    },
    /// The dataset's files could not be read.
    #[error(transparent)]
    Dataset(#[from] DatasetError),
    /// The closed-loop check could not run.
    #[error("closed-loop check: {0}")]
    ClosedLoop(#[from] ControllerError),
}

struct RngDrop<'a>(&'a mut Rng);

impl DropoutRng for RngDrop<'_> {
    fn unit(&mut self) -> f64 {
        f64::from(self.0.unit())
    }
}

/// Everything a resumed run needs.
#[derive(Clone, Debug, PartialEq)]
pub struct Checkpoint {
    /// Weights.
    pub network: Mann<f32>,
    /// Optimizer state.
    pub optimizer: AdamW,
    /// Epochs completed.
    pub epochs_done: usize,
    /// Random stream state.
    pub rng_state: u64,
}

impl Checkpoint {
    /// Writes the checkpoint (safetensors: weights and moments, JSON metadata) atomically.
    pub fn save(&self, path: &Path) -> Result<(), TrainError> {
        let err = |message: String| TrainError::Checkpoint {
            path: path.to_owned(),
            message,
        };
        let mut owned: Vec<(String, Dtype, Vec<usize>, Vec<u8>)> = Vec::new();
        let mut add = |group: &str, i: usize, dtype: Dtype, dim: (usize, usize), bytes: Vec<u8>| {
            owned.push((format!("{group}.{i}"), dtype, vec![dim.0, dim.1], bytes));
        };
        let f32_bytes = |t: &Array2<f32>| t.iter().flat_map(|v| v.to_le_bytes()).collect();
        let bf16_bytes = |t: &Array2<Bf16>| t.iter().flat_map(|v| v.0.to_le_bytes()).collect();
        for (i, t) in self.network.params.iter().enumerate() {
            add("param", i, Dtype::F32, t.dim(), f32_bytes(t));
        }
        // The moments at the precision they train at (bf16 moments saved as BF16 tensors).
        match &self.optimizer.moments {
            Moments::F32 { m, v } => {
                for (group, tensors) in [("adam.m", m), ("adam.v", v)] {
                    for (i, t) in tensors.iter().enumerate() {
                        add(group, i, Dtype::F32, t.dim(), f32_bytes(t));
                    }
                }
            }
            Moments::Bf16 { m, v } => {
                for (group, tensors) in [("adam.m", m), ("adam.v", v)] {
                    for (i, t) in tensors.iter().enumerate() {
                        add(group, i, Dtype::BF16, t.dim(), bf16_bytes(t));
                    }
                }
            }
        }
        let views: Vec<(String, safetensors::tensor::TensorView<'_>)> = owned
            .iter()
            .map(|(n, dtype, s, d)| {
                safetensors::tensor::TensorView::new(*dtype, s.clone(), d)
                    .map(|v| (n.clone(), v))
                    .map_err(|e| err(e.to_string()))
            })
            .collect::<Result<_, _>>()?;
        let meta = serde_json::json!({
            "dims": self.network.dims,
            "optimizer": self.optimizer.config,
            "step": self.optimizer.step,
            "epochs_done": self.epochs_done,
            "rng_state": self.rng_state.to_string(),
        });
        let mut m = std::collections::HashMap::new();
        m.insert("ringside_checkpoint".to_owned(), meta.to_string());
        let bytes = safetensors::serialize(views, Some(m)).map_err(|e| err(e.to_string()))?;
        ringside_core::io::atomic::write_atomic(path, &bytes).map_err(|e| err(e.to_string()))
    }

    /// Reads a checkpoint.
    pub fn load(path: &Path) -> Result<Self, TrainError> {
        let err = |message: String| TrainError::Checkpoint {
            path: path.to_owned(),
            message,
        };
        let bytes = std::fs::read(path).map_err(|e| err(e.to_string()))?;
        let (_, metadata) =
            safetensors::SafeTensors::read_metadata(&bytes).map_err(|e| err(e.to_string()))?;
        let tensors =
            safetensors::SafeTensors::deserialize(&bytes).map_err(|e| err(e.to_string()))?;
        let json = metadata
            .metadata()
            .as_ref()
            .and_then(|m| m.get("ringside_checkpoint"))
            .ok_or_else(|| err("not a Ringside checkpoint".to_owned()))?;
        let v: serde_json::Value = serde_json::from_str(json).map_err(|e| err(e.to_string()))?;
        let dims: Dims =
            serde_json::from_value(v["dims"].clone()).map_err(|e| err(e.to_string()))?;
        let config: AdamWConfig =
            serde_json::from_value(v["optimizer"].clone()).map_err(|e| err(e.to_string()))?;
        let read = |group: &str| -> Result<Vec<Array2<f32>>, TrainError> {
            crate::network::shapes(&dims)
                .iter()
                .enumerate()
                .map(|(i, &(r, c))| {
                    let t = tensors
                        .tensor(&format!("{group}.{i}"))
                        .map_err(|_| err(format!("tensor {group}.{i} is missing")))?;
                    if t.shape() != [r, c] {
                        return Err(err(format!(
                            "tensor {group}.{i} has shape {:?}, expected [{r}, {c}]",
                            t.shape()
                        )));
                    }
                    // f32, or the moments' bf16 (widened exactly).
                    let vals = match t.dtype() {
                        Dtype::F32 => t
                            .data()
                            .chunks_exact(4)
                            .map(|b| f32::from_le_bytes([b[0], b[1], b[2], b[3]]))
                            .collect(),
                        Dtype::BF16 if group != "param" => t
                            .data()
                            .chunks_exact(2)
                            .map(|b| Bf16(u16::from_le_bytes([b[0], b[1]])).value())
                            .collect(),
                        other => {
                            return Err(err(format!(
                                "tensor {group}.{i} is {other:?}, expected F32"
                            )));
                        }
                    };
                    Array2::from_shape_vec((r, c), vals).map_err(|e| err(e.to_string()))
                })
                .collect()
        };
        let step = v["step"]
            .as_u64()
            .ok_or_else(|| err("no step".to_owned()))? as usize;
        let rng_state = v["rng_state"]
            .as_str()
            .and_then(|s| s.parse().ok())
            .ok_or_else(|| err("no rng_state".to_owned()))?;
        Ok(Self {
            network: Mann {
                dims,
                params: read("param")?,
            },
            optimizer: AdamW {
                config,
                moments: Moments::from_f32(config.moments, read("adam.m")?, read("adam.v")?),
                step,
            },
            epochs_done: v["epochs_done"].as_u64().unwrap_or(0) as usize,
            rng_state,
        })
    }
}

/// Mean loss over `data` in batches (no dropout).
fn evaluate(net: &Mann<f32>, data: &Rows, batch: usize) -> Result<Option<f64>, TrainError> {
    let n = data.len();
    if n == 0 {
        return Ok(None);
    }
    let mut cache = Cache::default();
    let mut grad = Array2::zeros((0, 0));
    let mut scratch = Vec::new();
    let mut total = 0.0;
    for start in (0..n).step_by(batch.max(256)) {
        let end = (start + batch.max(256)).min(n);
        let loss = data.with_range(start, end, &mut scratch, |[x, g, y]| {
            net.forward(x, g, 1.0, None, &mut cache);
            f64::from(mse(&cache.output, y, &mut grad))
        })?;
        total += loss * (end - start) as f64;
    }
    Ok(Some(total / n as f64))
}

/// Trains a network (from scratch, or continuing `resume`) without closed-loop checks: the
/// last epoch's weights are kept.
pub fn train(
    config: &TrainConfig,
    dataset: &DatasetHeader,
    data: &TrainingData,
    resume: Option<Checkpoint>,
    on_event: impl FnMut(&Event) -> Flow,
) -> Result<Model, TrainError> {
    train_with(config, dataset, data, resume, None, on_event)
}

/// The model of `net` after `epochs` epochs (its header from the dataset and config).
#[must_use]
pub fn model_of(
    net: &Mann<f32>,
    config: &TrainConfig,
    dataset: &DatasetHeader,
    epochs: usize,
    losses: (Option<f64>, Option<f64>),
) -> Model {
    Model {
        header: ModelHeader {
            format_version: MODEL_FORMAT_VERSION,
            dims: net.dims,
            dataset: dataset.clone(),
            training: serde_json::to_value(config).unwrap_or_default(),
            final_train_loss: losses.0,
            final_validation_loss: losses.1,
            epochs,
            history: Vec::new(),
            kept: None,
            wall_time_s: None,
            control: None,
        },
        network: net.clone(),
    }
}

/// The best closed-loop result so far: its weights, epoch and losses.
struct Best {
    net: Mann<f32>,
    scores: ClosedLoopScores,
    losses: (Option<f64>, Option<f64>),
    /// Checks since it was found.
    stale: usize,
}

/// What the long soaks of the checked epochs found.
struct Soaked {
    /// The first epoch to pass, best score first, with how many were tried (`None` when
    /// none passed).
    passed: Option<(Best, usize)>,
    /// The goals the best-scoring epoch's soak missed (none when one passed or there was
    /// nothing to soak).
    best_missed: Vec<SoakGoal>,
}

/// Drives each checked epoch, best score first, through the long soak until one passes
/// (as many at once as training had cores: the same answer and events as one by one).
fn first_to_pass_the_soak(
    config: &TrainConfig,
    dataset: &DatasetHeader,
    check: &ClosedLoopCheck,
    mut candidates: Vec<Best>,
    on_event: &mut impl FnMut(&Event) -> Flow,
) -> Result<Soaked, TrainError> {
    candidates.sort_by(|a, b| a.scores.score.total_cmp(&b.scores.score));
    let tried = candidates.len();
    let mut best_missed = None;
    let mut outcome = Ok(None);
    side_by_side::in_order(
        candidates,
        crate::gemm::threads(),
        |c| {
            let model = model_of(&c.net, config, dataset, c.scores.epoch, c.losses);
            check.long_soak(&model, config.final_soak_frames)
        },
        |c, report| {
            let report = match report {
                Ok(r) => r,
                Err(e) => {
                    outcome = Err(e);
                    return true;
                }
            };
            let missed = report.missed();
            best_missed.get_or_insert_with(|| missed.iter().map(|(g, _)| *g).collect());
            let failures: Vec<String> = missed.into_iter().map(|(_, text)| text).collect();
            let passed = failures.is_empty();
            on_event(&Event::FinalSoak {
                epoch: c.scores.epoch,
                report,
                failures,
            });
            if passed {
                outcome = Ok(Some(c));
            }
            passed
        },
    );
    Ok(match outcome? {
        Some(c) => Soaked {
            passed: Some((c, tried)),
            best_missed: Vec::new(),
        },
        None => Soaked {
            passed: None,
            best_missed: best_missed.unwrap_or_default(),
        },
    })
}

/// The controller settings a run tries on its kept weights after the check's own, over
/// `base`:
/// - every future wrist sample of a punch at its target (`punch_strength` 4; on two
///   thesis-preset models from three unseen takes, the thesis' 128 targets within 10 cm
///   rose from 71-79 % to 88-94 %, the right hand from 56-73 % to 81-97 %; docs/benchmarks.md
///   "Punch strength"). No default, because a weak model can stop stepping under it (the
///   tests' 3-epoch model, and its feet in a soak), and stepping while punching loses up to
///   29 points of the way on one of those two models;
/// - each joint's new position 70 % its last one moved on by the predicted velocity, with a
///   speed correction of 1.5 (on four thesis-preset models from two unseen takes each,
///   stepping 90-105 % of the way and the network's own feet at 0.30-0.64 cm, against
///   84-108 % and 0.39-0.96 cm with the defaults; docs/benchmarks.md, "A stronger velocity
///   blend and speed correction"). No default because a weak model drifts with them;
/// - both;
/// - each of those two with the speed correction's path term at 0.5 (it makes up the
///   root's lag behind the asked path: seed 7575, whose network steps backward at about
///   63 % of what it is asked, went 94 % of the way instead of 81-89 % from two unseen
///   takes; at 1, 98 %, but seed 7676's network feet skated 0.78-0.80 cm stepping forward
///   instead of 0.55-0.61; docs/benchmarks.md, "The speed correction's path term"). No
///   default: the tests' quick-preset model, asked for more than it can step, lifts its
///   feet;
/// - the full pull with 85 % of each joint's new position from the velocity, the speed
///   correction at 1.5 and the path term at 0.5 and at 1: the network's own feet where the
///   0.7 blend leaves them skating (seed 9595 stepping backward from an unseen take, 0.74 cm
///   at 0.7, 0.58 at 0.85; on five models from three unseen takes 0.19-0.65 cm against
///   0.28-0.80; docs/benchmarks.md, "Selection that holds the network's feet").
#[must_use]
pub fn control_candidates(base: &ControlSettings) -> Vec<ControlSettings> {
    let full_pull = ControlSettings {
        punch_strength: 4.0,
        ..*base
    };
    let blend = |s: ControlSettings| ControlSettings {
        velocity_blend: 0.7,
        speed_feedback: 1.5,
        ..s
    };
    let path = |path_feedback: f32, s: ControlSettings| ControlSettings { path_feedback, ..s };
    let stiff = |s: ControlSettings| ControlSettings {
        velocity_blend: 0.85,
        ..blend(s)
    };
    vec![
        full_pull,
        blend(*base),
        blend(full_pull),
        path(0.5, blend(*base)),
        path(0.5, blend(full_pull)),
        path(0.5, stiff(full_pull)),
        path(1.0, stiff(full_pull)),
    ]
}

/// What a candidate's long soak missed (`None`: not soaked).
type Missed = Option<Vec<(SoakGoal, String)>>;

/// Drives the kept weights with each of [`control_candidates`] through the check; then,
/// best first, those that beat `base` (the check's figures with its own settings) through
/// the long soak: the first to pass becomes the model's own settings (the fields that
/// differ from the defaults, for its header). Best and beating are
/// [`ClosedLoopScores::beats`]: fewer missed stepping goals (the network's own feet, each
/// way's share of the asked distance), then the score, so that a candidate that holds the
/// legs is not passed over for one that punches closer. Where the kept weights missed soak goals
/// with the check's settings (`kept_missed`: no epoch passed), passing means missing no
/// other goal: a candidate is held to what the weights it runs met, not to more.
fn choose_control(
    config: &TrainConfig,
    check: &ClosedLoopCheck,
    model: &Model,
    (base, kept_missed): (&ClosedLoopScores, &[SoakGoal]),
    on_event: &mut impl FnMut(&Event) -> Flow,
) -> Result<Option<serde_json::Value>, TrainError> {
    let epoch = model
        .header
        .kept
        .as_ref()
        .map_or(model.header.epochs, |k| k.epoch);
    // Scored side by side, then soaked side by side: the first to pass in score order is
    // chosen, as one by one.
    let threads = crate::gemm::threads();
    let mut scored = Vec::new();
    let mut failed = None;
    side_by_side::in_order(
        control_candidates(&check.settings.control),
        threads,
        |&settings| {
            let trial = check.with_control(settings);
            let scores = trial.scores(model, epoch);
            (trial, scores)
        },
        |settings, (trial, scores)| match scores {
            Ok(scores) => {
                scored.push((settings, trial, scores));
                false
            }
            Err(e) => {
                failed = Some(e);
                true
            }
        },
    );
    if let Some(e) = failed {
        return Err(e.into());
    }
    scored.sort_by(|a, b| a.2.cmp_rank(&b.2));
    // The soak of each candidate that beats the check, best first, up to the first to pass;
    // each candidate's event as soon as its outcome is known.
    let mut chosen_at = None;
    let mut reported = 0;
    let mut report_until = |end: usize, missed: &mut [Missed], chosen_at: Option<usize>| {
        for (i, (settings, _, scores)) in scored.iter().enumerate().take(end).skip(reported) {
            on_event(&Event::ControlTried(Box::new(ControlTrial {
                settings: *settings,
                scores: *scores,
                base: *base,
                failures: missed[i].take(),
                chosen: chosen_at == Some(i),
            })));
        }
        reported = reported.max(end);
    };
    let mut missed: Vec<Missed> = vec![None; scored.len()];
    let better: Vec<usize> = (0..scored.len())
        .filter(|&i| scored[i].2.beats(base))
        .collect();
    side_by_side::in_order(
        better,
        threads,
        |&i| scored[i].1.long_soak(model, config.final_soak_frames),
        |i, report| match report {
            Ok(report) => {
                let m = report.missed();
                let passed = m.iter().all(|(g, _)| kept_missed.contains(g));
                missed[i] = Some(m);
                if passed {
                    chosen_at = Some(i);
                }
                report_until(i + 1, &mut missed, chosen_at);
                passed
            }
            Err(e) => {
                failed = Some(e);
                true
            }
        },
    );
    if let Some(e) = failed {
        return Err(e.into());
    }
    report_until(scored.len(), &mut missed, chosen_at);
    Ok(chosen_at.map(|i| scored[i].0.differences()))
}

/// The weights the model keeps and why: the epoch the long soak kept (or the best check's
/// when none passed), the best check's without a soak, else the last epoch's.
fn kept_weights(
    config: &TrainConfig,
    soaked: Option<(Best, usize)>,
    best: Option<Best>,
    net: Mann<f32>,
    epochs: usize,
    last: (Option<f64>, Option<f64>),
    history: &[EpochRecord],
) -> (Mann<f32>, KeptModel) {
    let minutes = config.final_soak_frames as f64 / 3600.0;
    match (config.keep, soaked, best) {
        (Keep::Best, Some((b, tried)), _) => {
            let rule = if tried > 0 {
                format!("best closed-loop score that passed the {minutes:.0}-minute soak")
            } else {
                format!(
                    "best closed-loop score (no checked epoch passed the {minutes:.0}-minute soak)"
                )
            };
            (
                b.net,
                KeptModel {
                    epoch: b.scores.epoch,
                    rule,
                    score: Some(b.scores.score),
                    losses: b.losses,
                },
            )
        }
        (Keep::Best, None, Some(b)) => (
            b.net,
            KeptModel {
                epoch: b.scores.epoch,
                rule: "best closed-loop score".to_owned(),
                score: Some(b.scores.score),
                losses: b.losses,
            },
        ),
        (keep, _, best) => (
            net,
            KeptModel {
                epoch: epochs,
                rule: if keep == Keep::Last {
                    "last epoch (--keep last)".to_owned()
                } else {
                    "last epoch (no closed-loop check ran)".to_owned()
                },
                score: best
                    .filter(|b| b.scores.epoch == epochs)
                    .map(|b| b.scores.score)
                    .or_else(|| history.last().and_then(|r| r.closed_loop.map(|c| c.score))),
                losses: last,
            },
        ),
    }
}

/// What a run carries from batch to batch: the weights, the optimizer, the random stream
/// (shuffles, dropout, input noise) and the forward and backward passes' scratch.
struct Stepper {
    net: Mann<f32>,
    opt: AdamW,
    rng: Rng,
    cache: Cache<f32>,
    d_out: Array2<f32>,
}

impl Stepper {
    /// A fresh network from `config.seed`, or the checkpoint `resume` (which must have
    /// `dims`); with the epochs already done.
    fn start(
        config: &TrainConfig,
        dims: Dims,
        resume: Option<Checkpoint>,
    ) -> Result<(Self, usize), TrainError> {
        let (net, opt, epochs_done, rng) = if let Some(c) = resume {
            if c.network.dims != dims {
                return Err(TrainError::Resume {
                    checkpoint: c.network.dims,
                    wanted: dims,
                });
            }
            (
                c.network,
                c.optimizer,
                c.epochs_done,
                Rng::from_state(c.rng_state),
            )
        } else {
            let mut rng = Rng::new(config.seed);
            let net = Mann::<f32>::init(dims, || f64::from(rng.unit()));
            let opt = AdamW::new(config.optimizer, &net.params);
            (net, opt, 0, rng)
        };
        let stepper = Self {
            net,
            opt,
            rng,
            cache: Cache::default(),
            d_out: Array2::zeros((0, 0)),
        };
        Ok((stepper, epochs_done))
    }

    /// Fisher-Yates shuffle of the identity from the run's stream (so a resumed run, which
    /// restores only the stream, shuffles alike).
    fn shuffle(&mut self, order: &mut [usize]) {
        for (i, o) in order.iter_mut().enumerate() {
            *o = i;
        }
        for i in (1..order.len()).rev() {
            let j = (self.rng.next_u64() % (i as u64 + 1)) as usize;
            order.swap(i, j);
        }
    }

    /// One epoch's batches in `order`: forward, MSE, backward and step, an event per
    /// batch. Returns the sum of the batch losses, the batches run and whether the callback
    /// asked to stop.
    fn epoch(
        &mut self,
        config: &TrainConfig,
        data: &TrainingData,
        order: &[usize],
        epoch: usize,
        on_event: &mut dyn FnMut(&Event) -> Flow,
    ) -> Result<(f64, usize, bool), TrainError> {
        let batches = data.train.len().div_ceil(config.batch_size);
        let mut sum = 0.0;
        let mut done = 0usize;
        let mut stop = false;
        let Self {
            net,
            opt,
            rng,
            cache,
            d_out,
        } = self;
        data.train
            .for_each_batch(order, config.batch_size, |b, [mut x, mut g, y]| {
                if config.input_noise_std > 0.0 {
                    // Noisy inputs teach the network to forgive its own fed-back errors.
                    let s = config.input_noise_std;
                    x.mapv_inplace(|v| v + s * rng.normal());
                    g.mapv_inplace(|v| v + s * rng.normal());
                }
                let mut drop = RngDrop(rng);
                let dropout: Option<&mut dyn DropoutRng> = if config.keep_probability < 1.0 {
                    Some(&mut drop)
                } else {
                    None
                };
                net.forward(x.view(), g.view(), config.keep_probability, dropout, cache);
                let loss = f64::from(mse(&cache.output, y.view(), d_out));
                if !loss.is_finite() {
                    return Err(TrainError::NonFinite {
                        epoch,
                        batch: b,
                        loss,
                    });
                }
                net.backward_and_step(cache, d_out, opt, batches);
                sum += loss;
                done += 1;
                let flow = on_event(&Event::Batch {
                    epoch,
                    batch: b,
                    batches,
                    loss,
                });
                stop = flow == Flow::Stop;
                Ok(if stop {
                    std::ops::ControlFlow::Break(())
                } else {
                    std::ops::ControlFlow::Continue(())
                })
            })?;
        Ok((sum, done, stop))
    }

    /// Writes where the run stands to `path` as having done `epochs_done` epochs.
    fn checkpoint(
        &self,
        path: &Path,
        epochs_done: usize,
        on_event: &mut dyn FnMut(&Event) -> Flow,
    ) -> Result<(), TrainError> {
        Checkpoint {
            network: self.net.clone(),
            optimizer: self.opt.clone(),
            epochs_done,
            rng_state: self.rng.state(),
        }
        .save(path)?;
        on_event(&Event::Checkpoint(path.to_owned()));
        Ok(())
    }
}

/// The checked epochs of a run: the best so far and, for the long soak, every one.
struct Selection<'c> {
    check: Option<&'c ClosedLoopCheck>,
    config: &'c TrainConfig,
    dataset: &'c DatasetHeader,
    best: Option<Best>,
    candidates: Vec<Best>,
}

impl Selection<'_> {
    /// Runs the check on `net` after `epochs` epochs and records it in `history`; true
    /// when the run should stop early.
    fn check(
        &mut self,
        net: &Mann<f32>,
        epochs: usize,
        losses: (Option<f64>, Option<f64>),
        history: &mut [EpochRecord],
        on_event: &mut dyn FnMut(&Event) -> Flow,
    ) -> Result<bool, TrainError> {
        let (config, dataset) = (self.config, self.dataset);
        let Some(check) = self.check else {
            return Ok(false);
        };
        let scores = check.scores(&model_of(net, config, dataset, epochs, losses), epochs)?;
        if let Some(record) = history.last_mut().filter(|r| r.epoch == epochs) {
            record.closed_loop = Some(scores);
        }
        on_event(&Event::ClosedLoop(scores));
        let found = || Best {
            net: net.clone(),
            scores,
            losses,
            stale: 0,
        };
        if config.keep == Keep::Best && config.final_soak_frames > 0 {
            self.candidates.push(found());
        }
        match &mut self.best {
            Some(b) if scores.score >= b.scores.score => b.stale += 1,
            _ => self.best = Some(found()),
        }
        Ok(config
            .early_stop_checks
            .is_some_and(|patience| self.best.as_ref().is_some_and(|b| b.stale >= patience)))
    }
}

/// Trains a network (from scratch, or continuing `resume`). With a closed-loop `check`,
/// the protocols run every `config.closed_loop_every` epochs and after the last; with
/// `config.keep == Keep::Best` the model keeps the weights of the best check, and
/// `config.early_stop_checks` ends the run when the score stops improving. The model's
/// header records every epoch and which was kept.
pub fn train_with(
    config: &TrainConfig,
    dataset: &DatasetHeader,
    data: &TrainingData,
    resume: Option<Checkpoint>,
    check: Option<&ClosedLoopCheck>,
    mut on_event: impl FnMut(&Event) -> Flow,
) -> Result<Model, TrainError> {
    let started = std::time::Instant::now();
    config.validate()?;
    let n = data.train.len();
    if n == 0 {
        return Err(TrainError::NoRows);
    }
    let [dx, dg, dy] = data.train.widths();
    let dims = Dims {
        x: dx,
        g: dg,
        y: dy,
        hidden: config.hidden,
        gating_hidden: config.gating_hidden,
        experts: config.experts,
    };
    let (mut run, start_epoch) = Stepper::start(config, dims, resume)?;
    let batches = n.div_ceil(config.batch_size);
    let probe: Vec<usize> = (0..data.validation.len().min(config.probe_rows)).collect();
    let mut scratch = Vec::new();
    let mut order: Vec<usize> = (0..n).collect();
    let mut last = (None, None);
    let mut epochs = start_epoch;
    let mut history: Vec<EpochRecord> = Vec::new();
    let mut selection = Selection {
        check,
        config,
        dataset,
        best: None,
        candidates: Vec::new(),
    };
    let mut checked_at = None;
    on_event(&Event::Started(Box::new(run.net.clone())));
    for epoch in start_epoch..config.epochs {
        run.shuffle(&mut order);
        on_event(&Event::Shuffled {
            epoch,
            order: order.clone(),
        });
        let (sum, done, stop) = run.epoch(config, data, &order, epoch, &mut on_event)?;
        epochs = epoch + 1;
        // The mean over the batches run (all of them unless the run was stopped inside).
        let train_loss = sum / done.max(1) as f64;
        let validation_loss = evaluate(&run.net, &data.validation, config.batch_size)?;
        last = (Some(train_loss), validation_loss);
        let gating = if probe.is_empty() {
            Vec::new()
        } else {
            let [x, g, _] = data.validation.gather(&probe, &mut scratch)?;
            run.net
                .forward(x.view(), g.view(), 1.0, None, &mut run.cache);
            run.cache
                .alpha
                .rows()
                .into_iter()
                .map(|r| r.to_vec())
                .collect()
        };
        let learning_rate = run.opt.rates(batches).0;
        let flow = on_event(&Event::Epoch {
            epoch,
            train_loss,
            validation_loss,
            learning_rate,
            gating,
        });
        history.push(EpochRecord {
            epoch: epoch + 1,
            train_loss,
            validation_loss,
            learning_rate,
            closed_loop: None,
        });
        let mut converged = false;
        if !stop && config.closed_loop_every > 0 && (epoch + 1) % config.closed_loop_every == 0 {
            converged = selection.check(&run.net, epoch + 1, last, &mut history, &mut on_event)?;
            checked_at = Some(epoch + 1);
        }
        if let (Some(path), true) = (
            &config.checkpoint_path,
            config.checkpoint_every > 0 && (epoch + 1) % config.checkpoint_every == 0,
        ) {
            run.checkpoint(path, epoch + 1, &mut on_event)?;
        }
        if stop || flow == Flow::Stop || converged {
            // Keep where the run stood: a stop inside an epoch resumes at that epoch's start
            // with the weights reached so far.
            if let Some(path) = &config.checkpoint_path {
                run.checkpoint(path, if stop { epoch } else { epoch + 1 }, &mut on_event)?;
            }
            break;
        }
    }
    if checked_at != Some(epochs) && epochs > start_epoch {
        selection.check(&run.net, epochs, last, &mut history, &mut on_event)?;
    }
    let mut model = finish(selection, run.net, (epochs, last), history, &mut on_event)?;
    model.header.wall_time_s = Some(started.elapsed().as_secs_f64());
    Ok(model)
}

/// The model a run ends with: the long soak over its checked epochs (best score first, the
/// first that passes is kept), the kept weights and why, and the controller settings they
/// take; `last` are the last epoch's number and losses.
fn finish(
    selection: Selection<'_>,
    net: Mann<f32>,
    (epochs, last): (usize, (Option<f64>, Option<f64>)),
    history: Vec<EpochRecord>,
    on_event: &mut impl FnMut(&Event) -> Flow,
) -> Result<Model, TrainError> {
    let Selection {
        check,
        config,
        dataset,
        mut best,
        candidates,
    } = selection;
    let mut soaked = None;
    // The soak goals the kept weights missed with the check's settings.
    let mut kept_missed = Vec::new();
    if let (Keep::Best, Some(check), true) = (config.keep, check, config.final_soak_frames > 0) {
        let found = first_to_pass_the_soak(config, dataset, check, candidates, on_event)?;
        (soaked, kept_missed) = (found.passed, found.best_missed);
        if soaked.is_none() {
            soaked = best.take().map(|b| (b, 0));
        }
    }
    let (kept_net, kept) = kept_weights(config, soaked, best, net, epochs, last, &history);
    // The kept epoch's check with the check's own settings.
    let base = history
        .iter()
        .find(|r| r.epoch == kept.epoch)
        .and_then(|r| r.closed_loop);
    let mut model = model_of(&kept_net, config, dataset, epochs, kept.losses);
    model.header.history = history;
    model.header.kept = Some(kept);
    // The kept weights with other controller settings, where the long soak ran.
    if let (Keep::Best, Some(check), true, Some(base)) =
        (config.keep, check, config.final_soak_frames > 0, base)
    {
        model.header.control =
            choose_control(config, check, &model, (&base, &kept_missed), on_event)?;
    }
    Ok(model)
}
