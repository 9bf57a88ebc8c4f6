//! The model file: one safetensors file holding the weights and the normalization, with a
//! JSON header (format version, dims, expert count, feature layout, columns, training config,
//! final losses) in its metadata. Loading validates every shape against the header.

use std::collections::HashMap;
use std::path::Path;

use ndarray::Array2;
use ringside_core::dataset::{DatasetHeader, Normalization};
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
}

/// A trained network with everything needed to use it.
#[derive(Clone, Debug, PartialEq)]
pub struct Model {
    /// Header.
    pub header: ModelHeader,
    /// Weights.
    pub network: Mann<f32>,
}

/// Why a model file was refused.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum ModelError {
    /// Reading or writing failed.
    #[error("{path}: {message}")]
    Io {
        /// File.
        path: String,
        /// What failed.
        message: String,
    },
    /// The file is not a valid model.
    #[error("{path}: {message}")]
    Invalid {
        /// File.
        path: String,
        /// What is wrong.
        message: String,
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
    pub fn to_bytes(&self) -> Result<Vec<u8>, String> {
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
                    .map_err(|e| e.to_string())
            })
            .collect::<Result<_, _>>()?;
        let mut meta = HashMap::new();
        meta.insert(
            "ringside".to_owned(),
            serde_json::to_string(&self.header).map_err(|e| e.to_string())?,
        );
        safetensors::serialize(views, Some(meta)).map_err(|e| e.to_string())
    }

    /// Checks that the model was trained on `skeleton`'s joints (names, in order); the
    /// message says what each has.
    pub fn fits_skeleton(&self, skeleton: &ringside_core::Skeleton) -> Result<(), String> {
        let ours = &self.header.dataset.layout.joint_names;
        if skeleton.names().eq(ours.iter().map(String::as_str)) {
            return Ok(());
        }
        Err(format!(
            "the model was trained on a skeleton of {} joints ({}...), this one has {} ({}...)",
            ours.len(),
            ours.first().cloned().unwrap_or_default(),
            skeleton.len(),
            skeleton.names().next().unwrap_or_default()
        ))
    }

    /// Writes the model atomically.
    pub fn save(&self, path: &Path) -> Result<(), ModelError> {
        let bytes = self.to_bytes().map_err(|message| ModelError::Io {
            path: path.display().to_string(),
            message,
        })?;
        ringside_core::atomic::write_atomic(path, &bytes).map_err(|e| ModelError::Io {
            path: path.display().to_string(),
            message: e.to_string(),
        })
    }

    /// Reads and validates a model.
    pub fn load(path: &Path) -> Result<Self, ModelError> {
        let name = path.display().to_string();
        let bytes = std::fs::read(path).map_err(|e| ModelError::Io {
            path: name.clone(),
            message: e.to_string(),
        })?;
        Self::from_bytes(&bytes).map_err(|message| ModelError::Invalid {
            path: name,
            message,
        })
    }

    /// Parses and validates safetensors bytes.
    pub fn from_bytes(bytes: &[u8]) -> Result<Self, String> {
        let (_, metadata) = safetensors::SafeTensors::read_metadata(bytes)
            .map_err(|e| format!("not a safetensors file: {e}"))?;
        let tensors = safetensors::SafeTensors::deserialize(bytes)
            .map_err(|e| format!("not a safetensors file: {e}"))?;
        let json = metadata
            .metadata()
            .as_ref()
            .and_then(|m| m.get("ringside"))
            .ok_or("no `ringside` header in the file's metadata (not a Ringside model)")?;
        let header: ModelHeader =
            serde_json::from_str(json).map_err(|e| format!("model header: {e}"))?;
        if header.format_version > MODEL_FORMAT_VERSION {
            return Err(format!(
                "model format {} is newer than this build reads ({MODEL_FORMAT_VERSION})",
                header.format_version
            ));
        }
        let d = &header.dims;
        let ds = &header.dataset;
        if (ds.x_columns.len(), ds.g_columns.len(), ds.y_columns.len()) != (d.x, d.g, d.y) {
            return Err(format!(
                "header dims x {}, g {}, y {} disagree with its columns ({}, {}, {})",
                d.x,
                d.g,
                d.y,
                ds.x_columns.len(),
                ds.g_columns.len(),
                ds.y_columns.len()
            ));
        }
        let mut params = Vec::new();
        for (name, &(r, c)) in param::NAMES.iter().zip(shapes(d).iter()) {
            let t = tensors
                .tensor(name)
                .map_err(|_| format!("tensor `{name}` is missing"))?;
            if t.dtype() != Dtype::F32 || t.shape() != [r, c] {
                return Err(format!(
                    "tensor `{name}` has shape {:?} ({:?}), the header needs [{r}, {c}] (F32)",
                    t.shape(),
                    t.dtype()
                ));
            }
            let values: Vec<f32> = t
                .data()
                .chunks_exact(4)
                .map(|b| f32::from_le_bytes([b[0], b[1], b[2], b[3]]))
                .collect();
            params.push(Array2::from_shape_vec((r, c), values).map_err(|e| e.to_string())?);
        }
        for (prefix, n) in [("x", d.x), ("g", d.g), ("y", d.y)] {
            for kind in ["mean", "std"] {
                let name = format!("norm.{prefix}.{kind}");
                let t = tensors
                    .tensor(&name)
                    .map_err(|_| format!("tensor `{name}` is missing"))?;
                if t.shape() != [n] {
                    return Err(format!(
                        "tensor `{name}` has shape {:?}, the header needs [{n}]",
                        t.shape()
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
