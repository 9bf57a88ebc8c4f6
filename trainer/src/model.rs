//! The model file: one safetensors file holding the weights and the normalization, with a
//! JSON header (format version, dims, expert count, feature layout, columns, training config,
//! final losses) in its metadata. Loading validates every shape against the header.

use std::collections::HashMap;
use std::path::{Path, PathBuf};

use ndarray::Array2;
use ringside_core::features::dataset::{DatasetHeader, HeaderFieldError, Normalization};
use safetensors::tensor::{Dtype, TensorView};
use serde::{Deserialize, Serialize};

use crate::network::{Dims, Mann, param, shapes};

/// Version of the model file format.
pub const MODEL_FORMAT_VERSION: u32 = 1;

/// The JSON header of a model file.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct ModelHeader {
    /// Format version.
    pub format_version: u32,
    /// Network sizes.
    pub dims: Dims,
    /// The dataset header it was trained on (layout, columns, normalization, sources).
    pub dataset: DatasetHeader,
    /// Training settings (JSON of the train config).
    pub training: serde_json::Value,
    /// Training loss of the last epoch.
    pub final_train_loss: Option<f64>,
    /// Validation loss of the last epoch.
    pub final_validation_loss: Option<f64>,
    /// Epochs trained.
    pub epochs: usize,
    /// Every epoch of the run that made it: losses, learning rate, closed-loop scores.
    #[serde(default)]
    pub history: Vec<EpochRecord>,
    /// Which epoch's weights the file holds, and why.
    #[serde(default)]
    pub kept: Option<KeptModel>,
    /// Wall time of the run, seconds.
    #[serde(default)]
    pub wall_time_s: Option<f64>,
    /// Controller settings the run chose for these weights, as a JSON object of the fields
    /// that differ from the defaults (read by the control layer; `None`: the defaults).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub control: Option<serde_json::Value>,
}

/// One epoch of a training run.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct EpochRecord {
    /// Epochs done (1-based).
    pub epoch: usize,
    /// Mean training loss.
    pub train_loss: f64,
    /// Validation loss.
    pub validation_loss: Option<f64>,
    /// Learning rate at its end.
    pub learning_rate: f64,
    /// The closed-loop check after it, when one ran.
    pub closed_loop: Option<ClosedLoopScores>,
}

/// The weights a model file holds.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct KeptModel {
    /// After this many epochs.
    pub epoch: usize,
    /// Why these: `best closed-loop score` or `last epoch (...)`.
    pub rule: String,
    /// Their closed-loop score, when checked.
    pub score: Option<f64>,
    /// Their training and validation loss.
    pub losses: (Option<f64>, Option<f64>),
}

/// The run record written beside a model (`MODEL.run.json`): what a user compares runs by.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct RunRecord {
    /// Training settings.
    pub training: serde_json::Value,
    /// The dataset's source takes with their fingerprints.
    pub sources: Vec<ringside_core::features::dataset::SourceTake>,
    /// Dataset rows (train, validation).
    pub rows: (usize, usize),
    /// Epochs trained.
    pub epochs: usize,
    /// Every epoch.
    pub history: Vec<EpochRecord>,
    /// The weights kept.
    pub kept: Option<KeptModel>,
    /// Wall time, seconds.
    pub wall_time_s: Option<f64>,
    /// Controller settings the run chose (`None`: the defaults).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub control: Option<serde_json::Value>,
}

impl RunRecord {
    /// The record of a model's run.
    #[must_use]
    pub fn of(h: &ModelHeader) -> Self {
        Self {
            training: h.training.clone(),
            sources: h.dataset.sources.clone(),
            rows: (h.dataset.train_rows, h.dataset.validation_rows),
            epochs: h.epochs,
            history: h.history.clone(),
            kept: h.kept.clone(),
            wall_time_s: h.wall_time_s,
            control: h.control.clone(),
        }
    }

    /// Where the record of the model at `model_path` goes.
    #[must_use]
    pub fn path_for(model_path: &Path) -> PathBuf {
        model_path.with_extension("run.json")
    }

    /// Writes the record beside `model_path`, atomically.
    pub fn save_beside(&self, model_path: &Path) -> Result<PathBuf, ModelError> {
        let path = Self::path_for(model_path);
        let json = serde_json::to_vec_pretty(self).map_err(|e| ModelError::Header {
            path: path.clone(),
            message: e.to_string(),
        })?;
        ringside_core::io::atomic::write_atomic(&path, &json).map_err(|source| ModelError::Io {
            path: path.clone(),
            source,
        })?;
        Ok(path)
    }
}

/// A trained network with everything needed to use it.
#[derive(Clone, Debug, PartialEq)]
pub struct Model {
    /// Header.
    pub header: ModelHeader,
    /// Weights.
    pub network: Mann<f32>,
}

/// Why a model file was refused, or a model does not fit a take.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum ModelError {
    /// Reading or writing the file failed.
    #[error("{}: {source}", path.display())]
    Io {
        /// File.
        path: PathBuf,
        /// What failed.
        #[source]
        source: std::io::Error,
    },
    /// The bytes are not a safetensors file (or could not be made one).
    #[error("{}: not a safetensors file: {source}", path.display())]
    Safetensors {
        /// File.
        path: PathBuf,
        /// What failed.
        #[source]
        source: safetensors::SafeTensorError,
    },
    /// The header is missing or not valid JSON of a model header.
    #[error("{}: model header: {message}", path.display())]
    Header {
        /// File.
        path: PathBuf,
        /// What is wrong.
        message: String,
    },
    /// The header names a field whose value cannot be right.
    #[error("{}: header field `{field}`: {message}", path.display())]
    Field {
        /// File.
        path: PathBuf,
        /// The field, e.g. `dataset.layout` or `dataset.x_norm[3]`.
        field: String,
        /// What is wrong with its value.
        message: String,
    },
    /// A tensor is missing or has the wrong shape.
    #[error("{}: tensor `{name}` {problem}", path.display())]
    Tensor {
        /// File.
        path: PathBuf,
        /// Tensor name.
        name: String,
        /// What is wrong (missing, or its shape against the header's).
        problem: String,
    },
    /// The model was trained on another skeleton.
    #[error(
        "the model was trained on a skeleton of {model_joints} joints ({model_first}...), this one has {take_joints} ({take_first}...)"
    )]
    Skeleton {
        /// Joints of the model.
        model_joints: usize,
        /// Its first joint's name.
        model_first: String,
        /// Joints of the take.
        take_joints: usize,
        /// Its first joint's name.
        take_first: String,
    },
}

fn bytes_of(a: &Array2<f32>) -> Vec<u8> {
    a.iter().flat_map(|v| v.to_le_bytes()).collect()
}

fn norm_tensors(prefix: &str, n: &Normalization) -> [(String, Vec<f32>); 2] {
    [
        (format!("norm.{prefix}.mean"), n.mean.clone()),
        (format!("norm.{prefix}.std"), n.std.clone()),
    ]
}

impl Model {
    /// Serializes to safetensors bytes.
    pub fn to_bytes(&self) -> Result<Vec<u8>, ModelError> {
        let err = |source| ModelError::Safetensors {
            path: PathBuf::from("<model>"),
            source,
        };
        let mut owned: Vec<(String, Vec<usize>, Vec<u8>)> = Vec::new();
        for (name, p) in param::NAMES.iter().zip(&self.network.params) {
            owned.push(((*name).to_owned(), vec![p.nrows(), p.ncols()], bytes_of(p)));
        }
        let d = &self.header.dataset;
        for (name, v) in norm_tensors("x", &d.x_norm)
            .into_iter()
            .chain(norm_tensors("g", &d.g_norm))
            .chain(norm_tensors("y", &d.y_norm))
        {
            owned.push((
                name,
                vec![v.len()],
                v.iter().flat_map(|x| x.to_le_bytes()).collect(),
            ));
        }
        let views: Vec<(String, TensorView<'_>)> = owned
            .iter()
            .map(|(n, shape, data)| {
                TensorView::new(Dtype::F32, shape.clone(), data)
                    .map(|v| (n.clone(), v))
                    .map_err(err)
            })
            .collect::<Result<_, _>>()?;
        let mut meta = HashMap::new();
        let header = serde_json::to_string(&self.header).map_err(|e| ModelError::Header {
            path: PathBuf::from("<model>"),
            message: e.to_string(),
        })?;
        meta.insert("ringside".to_owned(), header);
        safetensors::serialize(views, Some(meta)).map_err(err)
    }

    /// Checks that the model was trained on `skeleton`'s joints (names, in order); the
    /// message says what each has.
    pub fn fits_skeleton(&self, skeleton: &ringside_core::Skeleton) -> Result<(), ModelError> {
        let ours = &self.header.dataset.layout.joint_names;
        if skeleton.names().eq(ours.iter().map(String::as_str)) {
            return Ok(());
        }
        Err(ModelError::Skeleton {
            model_joints: ours.len(),
            model_first: ours.first().cloned().unwrap_or_default(),
            take_joints: skeleton.len(),
            take_first: skeleton.names().next().unwrap_or_default().to_owned(),
        })
    }

    /// Writes the model atomically.
    pub fn save(&self, path: &Path) -> Result<(), ModelError> {
        let bytes = self.to_bytes().map_err(|e| e.at(path))?;
        ringside_core::io::atomic::write_atomic(path, &bytes).map_err(|source| ModelError::Io {
            path: path.to_owned(),
            source,
        })
    }

    /// Reads and validates a model.
    pub fn load(path: &Path) -> Result<Self, ModelError> {
        let bytes = std::fs::read(path).map_err(|source| ModelError::Io {
            path: path.to_owned(),
            source,
        })?;
        Self::from_bytes(&bytes).map_err(|e| e.at(path))
    }

    /// Parses and validates safetensors bytes: every tensor's shape against the header, and
    /// the header's layout and normalization against its dims, so nothing downstream can
    /// index out of range.
    pub fn from_bytes(bytes: &[u8]) -> Result<Self, ModelError> {
        let path = PathBuf::from("<model>");
        let st = |source| ModelError::Safetensors {
            path: path.clone(),
            source,
        };
        let (_, metadata) = safetensors::SafeTensors::read_metadata(bytes).map_err(st)?;
        let tensors = safetensors::SafeTensors::deserialize(bytes).map_err(st)?;
        let header_err = |message: String| ModelError::Header {
            path: path.clone(),
            message,
        };
        let json = metadata
            .metadata()
            .as_ref()
            .and_then(|m| m.get("ringside"))
            .ok_or_else(|| {
                header_err(
                    "no `ringside` header in the file's metadata (not a Ringside model)".to_owned(),
                )
            })?;
        let header: ModelHeader = ringside_core::io::json::from_str(json)
            .map_err(|e| header_err(format!("its metadata: {e}")))?;
        if header.format_version > MODEL_FORMAT_VERSION {
            return Err(header_err(format!(
                "model format {} is newer than this build reads ({MODEL_FORMAT_VERSION})",
                header.format_version
            )));
        }
        check_header(&header).map_err(|HeaderFieldError { field, message }| ModelError::Field {
            path: path.clone(),
            field,
            message,
        })?;
        let d = &header.dims;
        let tensor_err = |name: &str, problem: String| ModelError::Tensor {
            path: path.clone(),
            name: name.to_owned(),
            problem,
        };
        let mut params = Vec::new();
        for (name, &(r, c)) in param::NAMES.iter().zip(shapes(d).iter()) {
            let t = tensors
                .tensor(name)
                .map_err(|_| tensor_err(name, "is missing".to_owned()))?;
            if t.dtype() != Dtype::F32 || t.shape() != [r, c] {
                return Err(tensor_err(
                    name,
                    format!(
                        "has shape {:?} ({:?}), the header needs [{r}, {c}] (F32)",
                        t.shape(),
                        t.dtype()
                    ),
                ));
            }
            let values: Vec<f32> = t
                .data()
                .chunks_exact(4)
                .map(|b| f32::from_le_bytes([b[0], b[1], b[2], b[3]]))
                .collect();
            params.push(
                Array2::from_shape_vec((r, c), values)
                    .map_err(|e| tensor_err(name, e.to_string()))?,
            );
        }
        for (prefix, n) in [("x", d.x), ("g", d.g), ("y", d.y)] {
            for kind in ["mean", "std"] {
                let name = format!("norm.{prefix}.{kind}");
                let t = tensors
                    .tensor(&name)
                    .map_err(|_| tensor_err(&name, "is missing".to_owned()))?;
                if t.shape() != [n] {
                    return Err(tensor_err(
                        &name,
                        format!("has shape {:?}, the header needs [{n}]", t.shape()),
                    ));
                }
            }
        }
        Ok(Self {
            network: Mann { dims: *d, params },
            header,
        })
    }
}

impl ModelError {
    /// The same error naming `path` as its file.
    fn at(self, file: &Path) -> Self {
        let file = file.to_owned();
        match self {
            Self::Io { source, .. } => Self::Io { path: file, source },
            Self::Safetensors { source, .. } => Self::Safetensors { path: file, source },
            Self::Header { message, .. } => Self::Header {
                path: file,
                message,
            },
            Self::Field { field, message, .. } => Self::Field {
                path: file,
                field,
                message,
            },
            Self::Tensor { name, problem, .. } => Self::Tensor {
                path: file,
                name,
                problem,
            },
            other @ Self::Skeleton { .. } => other,
        }
    }
}

/// The most experts a model file may declare.
pub const MAX_EXPERTS: usize = 1024;
/// The most hidden units a model file may declare per layer.
pub const MAX_HIDDEN: usize = 1 << 16;

/// Checks the header's own fields against each other: the layout is valid and gives the
/// dims' widths, the normalization vectors are as long as the columns and their spreads
/// positive, the dims are not zero. Returns the field and what is wrong.
fn check_header(h: &ModelHeader) -> Result<(), HeaderFieldError> {
    let d = &h.dims;
    let ds = &h.dataset;
    // Bounds far above any network Ringside trains, so that no shape product overflows
    // before the tensors are compared with them.
    if !(1..=MAX_EXPERTS).contains(&d.experts)
        || !(1..=MAX_HIDDEN).contains(&d.hidden)
        || !(1..=MAX_HIDDEN).contains(&d.gating_hidden)
    {
        return Err(HeaderFieldError::new(
            "dims",
            format!(
                "hidden {}, gating_hidden {} and experts {} must be 1 to {MAX_HIDDEN} units and 1 to {MAX_EXPERTS} experts",
                d.hidden, d.gating_hidden, d.experts
            ),
        ));
    }
    ds.validate()
        .map_err(|e| HeaderFieldError::new(format!("dataset.{}", e.field), e.message))?;
    let widths = [ds.x_columns.len(), ds.g_columns.len(), ds.y_columns.len()];
    if widths != [d.x, d.g, d.y] {
        return Err(HeaderFieldError::new(
            "dims",
            format!(
                "x {}, g {}, y {} disagree with its columns ({}, {}, {})",
                d.x, d.g, d.y, widths[0], widths[1], widths[2]
            ),
        ));
    }
    Ok(())
}

/// The headline figures of one closed-loop check, as the run record keeps them (plain
/// data: [`crate::closed_loop`] computes them from an evaluation).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct ClosedLoopScores {
    /// Epochs trained when it ran.
    pub epoch: usize,
    /// [`crate::evaluate::Evaluation::closed_loop_score`]: lower is better.
    pub score: f64,
    /// PA at the take's targets, percent.
    pub dataset_pa: f64,
    /// PA at the uniform targets, percent.
    pub uniform_pa: f64,
    /// PE over every punch (both kinds), cm.
    pub pe_cm: f64,
    /// Mean SPE of the stepping trials, cm.
    pub spe_cm: f64,
    /// Mean FSE of the stepping trials, cm.
    pub fse_cm: f64,
    /// Mean share of the asked distance the stepping trials covered.
    pub step_progress: f64,
    /// The least and the most share of the asked distance one stepping trial covered
    /// (records before it have none).
    #[serde(default)]
    pub step_share_range: Option<[f64; 2]>,
    /// The worst stepping trial's FSE of the network's own feet, before the foot lock, cm
    /// (records before it have none).
    #[serde(default)]
    pub network_fse_cm: Option<f64>,
    /// Trials that hit the divergence guard.
    pub diverged_trials: usize,
    /// Of those, the ones that fell apart (see [`crate::evaluate::Evaluation::fallen_apart_trials`]).
    #[serde(default)]
    pub fallen_apart_trials: usize,
    /// The soak's share of frames with a foot on the floor (1 without a soak).
    pub feet_on_floor: f64,
}
