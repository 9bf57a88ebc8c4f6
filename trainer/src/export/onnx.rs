//! A model as an ONNX graph (opset 15) for game engines (Unity Sentis, Unreal NNE): the
//! gating network, a softmax, and each expert layer as one `Gemm` per expert blended by the
//! gate (`Split`, `Mul`, `Sum`), which equals blending the weights because each layer is
//! linear in them. The normalization is folded in (raw `x` and `g` in, raw `y` out), the
//! batch dimension is free, and the feature layout travels as JSON metadata.

use std::path::Path;

use ndarray::{Array2, s};
use prost::Message;
use ringside_core::features::{Column, FeatureLayout};
use serde::{Deserialize, Serialize};

use super::onnx_proto::{
    ATTRIBUTE_INT, AttributeProto, DATA_TYPE_FLOAT, Dimension, GraphProto, ModelProto, NodeProto,
    OperatorSetIdProto, StringStringEntryProto, TensorProto, TensorShapeProto, TensorTypeProto,
    TypeProto, ValueInfoProto,
};
use crate::model::{Model, ModelError};

/// The operator set the graph uses: every Sentis backend and ONNX Runtime run it.
pub const OPSET: i64 = 15;
/// The ONNX IR version of opset 15 (ONNX 1.10).
pub const IR_VERSION: i64 = 8;
/// Metadata key of the feature sheet (JSON) in the ONNX file.
pub const FEATURES_KEY: &str = "ringside.features";
/// The operators the graph may hold (no `Einsum`, no `Reshape`).
pub const OPERATORS: [&str; 9] = [
    "Sub", "Div", "Gemm", "Elu", "Softmax", "Split", "Mul", "Sum", "Add",
];
/// Name of the free batch dimension.
pub const BATCH: &str = "batch";

/// What an engine needs to build the input row and read the output row, written into
/// the ONNX file's metadata (`ringside.features`) and beside it as JSON.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct FeatureSheet {
    /// Version of this sheet.
    pub format_version: u32,
    /// The graph's inputs and outputs and how normalization is handled.
    pub tensors: String,
    /// The coordinate frames of the rows.
    pub frames: String,
    /// Window, step, feature joints, effectors and gating groups.
    pub layout: FeatureLayout,
    /// Frame offsets of the trajectory samples in `x` (past to future).
    pub sample_offsets: Vec<isize>,
    /// Frame offsets of the future samples in `y`.
    pub future_offsets: Vec<isize>,
    /// Number of experts (the width of `alpha`).
    pub experts: usize,
    /// Columns of `x`, in order.
    pub x_columns: Vec<Column>,
    /// Columns of `g`, in order.
    pub g_columns: Vec<Column>,
    /// For each column of `g`, the column of `x` holding the same value (`None`: an
    /// effector column that only the gating network sees).
    pub g_from_x: Vec<Option<usize>>,
    /// Columns of `y`, in order.
    pub y_columns: Vec<Column>,
}

/// Version of [`FeatureSheet`].
pub const FEATURE_SHEET_VERSION: u32 = 1;

impl FeatureSheet {
    /// The sheet of `model`.
    #[must_use]
    pub fn of(model: &Model) -> Self {
        let ds = &model.header.dataset;
        let g_from_x = ds
            .g_columns
            .iter()
            .map(|g| ds.x_columns.iter().position(|x| x.name == g.name))
            .collect();
        Self {
            format_version: FEATURE_SHEET_VERSION,
            tensors: "inputs x [batch, x_columns] and g [batch, g_columns], raw (the \
                      normalization is folded into the graph); outputs y [batch, y_columns], \
                      raw, and alpha [batch, experts], the gate's expert weights (sum 1)"
                .to_owned(),
            frames: "positions, velocities and directions are in the character frame of \
                     the current frame: origin the root projected on the floor, +y up, +z \
                     the facing direction, +x the character's left; metres and metres per \
                     second. y's next.* columns are the next frame's samples in that same \
                     frame; root.update (dx, dz, dyaw) moves the character frame to the \
                     next frame's"
                .to_owned(),
            layout: ds.layout.clone(),
            sample_offsets: ds.layout.offsets(),
            future_offsets: ds.layout.future_offsets(),
            experts: model.network.dims.experts,
            x_columns: ds.x_columns.clone(),
            g_columns: ds.g_columns.clone(),
            g_from_x,
            y_columns: ds.y_columns.clone(),
        }
    }
}

/// Builds the graph node by node.
#[derive(Default)]
struct Graph {
    nodes: Vec<NodeProto>,
    initializers: Vec<TensorProto>,
}

impl Graph {
    /// A constant tensor named `name`.
    fn constant(&mut self, name: &str, dims: &[usize], values: impl IntoIterator<Item = f32>) {
        let raw_data: Vec<u8> = values.into_iter().flat_map(f32::to_le_bytes).collect();
        debug_assert_eq!(raw_data.len(), dims.iter().product::<usize>() * 4);
        self.initializers.push(TensorProto {
            dims: dims.iter().map(|&d| d as i64).collect(),
            data_type: DATA_TYPE_FLOAT,
            name: name.to_owned(),
            raw_data,
        });
    }

    /// A node `op(inputs) -> outputs`, named after its first output.
    fn node(
        &mut self,
        op: &str,
        inputs: &[&str],
        outputs: &[&str],
        attribute: Vec<AttributeProto>,
    ) {
        debug_assert!(OPERATORS.contains(&op));
        self.nodes.push(NodeProto {
            input: inputs.iter().map(|s| (*s).to_owned()).collect(),
            output: outputs.iter().map(|s| (*s).to_owned()).collect(),
            name: format!("{op}:{}", outputs[0]),
            op_type: op.to_owned(),
            attribute,
        });
    }

    /// `Gemm(input, weight, bias)` with `weight` and `bias` added as constants.
    fn dense(&mut self, name: &str, input: &str, weight: &Array2<f32>, bias: &[f32], out: &str) {
        let (w, b) = (format!("{name}.weight"), format!("{name}.bias"));
        self.constant(
            &w,
            &[weight.nrows(), weight.ncols()],
            weight.iter().copied(),
        );
        self.constant(&b, &[bias.len()], bias.iter().copied());
        self.node("Gemm", &[input, &w, &b], &[out], Vec::new());
    }

    /// `(input - mean) / std`.
    fn normalize(&mut self, input: &str, mean: &[f32], std: &[f32], out: &str) {
        let (m, d, centred) = (
            format!("{input}.mean"),
            format!("{input}.std"),
            format!("{input}.centred"),
        );
        self.constant(&m, &[mean.len()], mean.iter().copied());
        self.constant(&d, &[std.len()], std.iter().copied());
        self.node("Sub", &[input, &m], &[&centred], Vec::new());
        self.node("Div", &[&centred, &d], &[out], Vec::new());
    }

    /// Layer `l` of the motion network: every expert's `Gemm` weighted by its `alpha`
    /// column, summed; the output's name.
    fn expert_layer(&mut self, model: &Model, l: usize, input: &str, alphas: &[String]) -> String {
        let layer = model.network.layers().experts[l];
        let (w, b) = (layer.weight, layer.bias);
        let out_width = b.ncols();
        let mut weighted = Vec::with_capacity(alphas.len());
        for (e, alpha) in alphas.iter().enumerate() {
            let name = format!("experts.{l}.{e}");
            let weight = w
                .slice(s![.., e * out_width..(e + 1) * out_width])
                .to_owned();
            let out = format!("{name}.out");
            self.dense(&name, input, &weight, &b.row(e).to_vec(), &out);
            let scaled = format!("{name}.weighted");
            self.node("Mul", &[&out, alpha], &[&scaled], Vec::new());
            weighted.push(scaled);
        }
        let blend = format!("experts.{l}.blend");
        let inputs: Vec<&str> = weighted.iter().map(String::as_str).collect();
        self.node("Sum", &inputs, &[&blend], Vec::new());
        blend
    }
}

/// A float tensor value `[batch, width]`.
fn batch_rows(name: &str, width: usize, doc: &str) -> ValueInfoProto {
    ValueInfoProto {
        name: name.to_owned(),
        r#type: Some(TypeProto {
            tensor_type: Some(TensorTypeProto {
                elem_type: DATA_TYPE_FLOAT,
                shape: Some(TensorShapeProto {
                    dim: vec![
                        Dimension {
                            dim_value: None,
                            dim_param: Some(BATCH.to_owned()),
                        },
                        Dimension {
                            dim_value: Some(width as i64),
                            dim_param: None,
                        },
                    ],
                }),
            }),
        }),
        doc_string: doc.to_owned(),
    }
}

fn int_attribute(name: &str, i: i64) -> AttributeProto {
    AttributeProto {
        name: name.to_owned(),
        i,
        r#type: ATTRIBUTE_INT,
        ..AttributeProto::default()
    }
}

/// The ONNX model of `model`.
#[must_use]
pub fn onnx_model(model: &Model) -> ModelProto {
    onnx_model_with(model, &FeatureSheet::of(model))
}

/// The ONNX model of `model` carrying `sheet` as its metadata.
fn onnx_model_with(model: &Model, sheet: &FeatureSheet) -> ModelProto {
    let d = model.network.dims;
    let ds = &model.header.dataset;
    let mut graph = Graph::default();
    graph.normalize("x", &ds.x_norm.mean, &ds.x_norm.std, "x.normalized");
    graph.normalize("g", &ds.g_norm.mean, &ds.g_norm.std, "g.normalized");
    // The gating network.
    let [g0, g1, g2] = model.network.layers().gating;
    let mut input = "g.normalized".to_owned();
    for (l, layer) in [g0, g1].iter().enumerate() {
        let (pre, out) = (format!("gating.{l}.pre"), format!("gating.{l}.out"));
        graph.dense(
            &format!("gating.{l}"),
            &input,
            layer.weight,
            &layer.bias.row(0).to_vec(),
            &pre,
        );
        graph.node("Elu", &[&pre], &[&out], Vec::new());
        input = out;
    }
    graph.dense(
        "gating.2",
        &input,
        g2.weight,
        &g2.bias.row(0).to_vec(),
        "gating.2.logits",
    );
    graph.node(
        "Softmax",
        &["gating.2.logits"],
        &["alpha"],
        vec![int_attribute("axis", 1)],
    );
    let alphas: Vec<String> = (0..d.experts).map(|e| format!("alpha.{e}")).collect();
    let outputs: Vec<&str> = alphas.iter().map(String::as_str).collect();
    graph.node(
        "Split",
        &["alpha"],
        &outputs,
        vec![int_attribute("axis", 1)],
    );
    // The motion prediction network.
    let mut input = "x.normalized".to_owned();
    for l in 0..2 {
        let blend = graph.expert_layer(model, l, &input, &alphas);
        let out = format!("experts.{l}.out");
        graph.node("Elu", &[&blend], &[&out], Vec::new());
        input = out;
    }
    let blend = graph.expert_layer(model, 2, &input, &alphas);
    graph.constant("y.std", &[d.y], ds.y_norm.std.iter().copied());
    graph.constant("y.mean", &[d.y], ds.y_norm.mean.iter().copied());
    graph.node("Mul", &[&blend, "y.std"], &["y.scaled"], Vec::new());
    graph.node("Add", &["y.scaled", "y.mean"], &["y"], Vec::new());

    ModelProto {
        ir_version: IR_VERSION,
        opset_import: vec![OperatorSetIdProto {
            domain: String::new(),
            version: OPSET,
        }],
        producer_name: "ringside".to_owned(),
        producer_version: env!("CARGO_PKG_VERSION").to_owned(),
        doc_string: format!(
            "Mode-Adaptive Neural Network: {} experts, {} hidden units, gating {} hidden units",
            d.experts, d.hidden, d.gating_hidden
        ),
        graph: Some(GraphProto {
            node: graph.nodes,
            name: "mann".to_owned(),
            initializer: graph.initializers,
            doc_string: sheet.tensors.clone(),
            input: vec![
                batch_rows(
                    "x",
                    d.x,
                    "motion network input, raw (see ringside.features)",
                ),
                batch_rows("g", d.g, "gating network input, raw"),
            ],
            output: vec![
                batch_rows("y", d.y, "the next frame, raw"),
                batch_rows("alpha", d.experts, "expert weights, summing to 1"),
            ],
        }),
        metadata_props: vec![StringStringEntryProto {
            key: FEATURES_KEY.to_owned(),
            value: serde_json::to_string(sheet).unwrap_or_default(),
        }],
    }
}

/// Writes `model` as ONNX to `out` and its feature sheet to `out` + `.json`, both
/// atomically; returns the sheet's path.
pub fn write_onnx(model: &Model, out: &Path) -> Result<std::path::PathBuf, ModelError> {
    let sheet = FeatureSheet::of(model);
    let bytes = onnx_model_with(model, &sheet).encode_to_vec();
    let io = |path: &Path| {
        let path = path.to_owned();
        move |source| ModelError::Io { path, source }
    };
    ringside_core::io::atomic::write_atomic(out, &bytes).map_err(io(out))?;
    let mut sheet_path = out.as_os_str().to_owned();
    sheet_path.push(".json");
    let sheet_path = std::path::PathBuf::from(sheet_path);
    let json =
        serde_json::to_vec_pretty(&FeatureSheet::of(model)).map_err(|e| ModelError::Header {
            path: sheet_path.clone(),
            message: e.to_string(),
        })?;
    ringside_core::io::atomic::write_atomic(&sheet_path, &json).map_err(io(&sheet_path))?;
    Ok(sheet_path)
}
