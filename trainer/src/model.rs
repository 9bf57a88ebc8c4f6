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

    /// A predictor with its buffers allocated once.
    #[must_use]
    pub fn predictor(&self) -> Predictor<'_> {
        let d = self.network.dims;
        Predictor {
            model: self,
            xn: vec![0.0; d.x],
            gn: vec![0.0; d.g],
            gh: [vec![0.0; d.gating_hidden], vec![0.0; d.gating_hidden]],
            stacked: vec![0.0; d.experts * d.hidden.max(d.y)],
            h: [vec![0.0; d.hidden], vec![0.0; d.hidden]],
        }
    }
}

/// One-frame inference without allocation (for the live controller).
pub struct Predictor<'a> {
    model: &'a Model,
    xn: Vec<f32>,
    gn: Vec<f32>,
    gh: [Vec<f32>; 2],
    stacked: Vec<f32>,
    h: [Vec<f32>; 2],
}

/// `out = input . w` for a row-major `w` (in x out), eight rows at a time: eight streams
/// from memory in flight and an eighth of the passes over `out`, compiled for the best vector
/// unit found at run time. Batch-1 inference is bound by reading `w`: one row at a time
/// streamed at about 13 GB/s here, eight at about 21 GB/s (1.5 ms -> 0.98 ms per frame).
fn vec_mat(input: &[f32], w: &Array2<f32>, out: &mut [f32]) {
    /// Rows streamed together.
    const R: usize = 8;
    struct VecMat<'a> {
        input: &'a [f32],
        w: &'a [f32],
        out: &'a mut [f32],
    }
    impl pulp::WithSimd for VecMat<'_> {
        type Output = ();
        // pulp compiles this with AVX2/FMA only if it inlines into its dispatch.
        #[allow(clippy::inline_always)]
        #[inline(always)]
        fn with_simd<S: pulp::Simd>(self, _simd: S) {
            let Self { input, w, out } = self;
            out.fill(0.0);
            let cols = out.len();
            let full = input.len() / R * R;
            for (block, vs) in w[..full * cols]
                .chunks_exact(R * cols)
                .zip(input.chunks_exact(R))
            {
                let r: [&[f32]; R] = std::array::from_fn(|q| &block[q * cols..(q + 1) * cols]);
                for j in 0..cols {
                    let mut acc = out[j];
                    for q in 0..R {
                        acc = vs[q].mul_add(r[q][j], acc);
                    }
                    out[j] = acc;
                }
            }
            for (row, &v) in w[full * cols..].chunks_exact(cols).zip(&input[full..]) {
                for (o, &a) in out.iter_mut().zip(row) {
                    *o = v.mul_add(a, *o);
                }
            }
        }
    }
    let w = w.as_slice().unwrap_or(&[]);
    pulp::Arch::new().dispatch(VecMat { input, w, out });
}

fn elu(v: f32) -> f32 {
    if v > 0.0 { v } else { v.exp_m1() }
}

impl Predictor<'_> {
    /// Predicts one frame from raw (unnormalized) `x` and `g`; writes the raw output into `y`
    /// and the expert weights into `alpha`.
    pub fn predict(&mut self, x: &[f32], g: &[f32], y: &mut [f32], alpha: &mut [f32]) {
        let m = self.model;
        let d = m.network.dims;
        let p = &m.network.params;
        let ds = &m.header.dataset;
        for (i, v) in self.xn.iter_mut().enumerate() {
            *v = (x[i] - ds.x_norm.mean[i]) / ds.x_norm.std[i];
        }
        for (i, v) in self.gn.iter_mut().enumerate() {
            *v = (g[i] - ds.g_norm.mean[i]) / ds.g_norm.std[i];
        }
        let (a, b) = self.gh.split_at_mut(1);
        vec_mat(&self.gn, &p[param::V0], &mut a[0]);
        for (v, c) in a[0].iter_mut().zip(p[param::C0].iter()) {
            *v = elu(*v + c);
        }
        vec_mat(&a[0], &p[param::V1], &mut b[0]);
        for (v, c) in b[0].iter_mut().zip(p[param::C1].iter()) {
            *v = elu(*v + c);
        }
        vec_mat(&b[0], &p[param::V2], alpha);
        let mut max = f32::NEG_INFINITY;
        for (v, c) in alpha.iter_mut().zip(p[param::C2].iter()) {
            *v += c;
            max = max.max(*v);
        }
        let mut sum = 0.0;
        for v in alpha.iter_mut() {
            *v = (*v - max).exp();
            sum += *v;
        }
        for v in alpha.iter_mut() {
            *v /= sum;
        }
        let k = d.experts;
        let blend =
            |stacked: &[f32], bias: &Array2<f32>, alpha: &[f32], out: &mut [f32], act: bool| {
                let o = out.len();
                out.fill(0.0);
                for e in 0..k {
                    let a = alpha[e];
                    for j in 0..o {
                        out[j] += a * (stacked[e * o + j] + bias[[e, j]]);
                    }
                }
                if act {
                    for v in out.iter_mut() {
                        *v = elu(*v);
                    }
                }
            };
        let hk = k * d.hidden;
        vec_mat(&self.xn, &p[param::W0], &mut self.stacked[..hk]);
        blend(
            &self.stacked[..hk],
            &p[param::B0],
            alpha,
            &mut self.h[0],
            true,
        );
        let (h0, h1) = self.h.split_at_mut(1);
        vec_mat(&h0[0], &p[param::W1], &mut self.stacked[..hk]);
        blend(&self.stacked[..hk], &p[param::B1], alpha, &mut h1[0], true);
        let yk = k * d.y;
        vec_mat(&h1[0], &p[param::W2], &mut self.stacked[..yk]);
        blend(&self.stacked[..yk], &p[param::B2], alpha, y, false);
        for (i, v) in y.iter_mut().enumerate() {
            *v = *v * ds.y_norm.std[i] + ds.y_norm.mean[i];
        }
    }
}
