//! `export onnx`: the graph holds only the operators engines run (opset 15, a free batch
//! dimension, no Einsum or Reshape), carries its feature sheet, and computes what
//! Ringside's predictor computes: read back and run here by a small interpreter of its
//! operators, and in ONNX Runtime (with the full ONNX checker) where Python has them.

use std::collections::HashMap;
use std::sync::OnceLock;

use ndarray::{Array2, Axis, Zip};
use prost::Message;
use ringside_core::features::dataset::{
    Dataset, DatasetParams, EdgeMode, RecordedTake, build_dataset, layout_for, mirror_pairs,
};
use ringside_tests::onnx_check;
use ringside_trainer::export::onnx::{BATCH, FEATURES_KEY, FeatureSheet, OPERATORS, OPSET};
use ringside_trainer::export::onnx_proto::{ModelProto, NodeProto, TensorProto};
use ringside_trainer::model::Model;
use ringside_trainer::network::{Dims, Mann};
use ringside_trainer::train::{Flow, TrainConfig, TrainingData, train};

/// Validation rows compared (all of them when there are fewer).
const ROWS: usize = 1000;

struct Fixture {
    dataset: Dataset,
    /// Trained for 3 epochs at the quick sizes (4 experts, 64 hidden).
    quick: Model,
    /// The thesis' sizes (8 experts, 512 hidden, gating 32), initialized, on the same rows.
    thesis: Model,
}

fn fixture() -> &'static Fixture {
    static F: OnceLock<Fixture> = OnceLock::new();
    F.get_or_init(|| {
        let t = ringside_tests::annotated_take(2.0, 13);
        let take = RecordedTake::new(
            "synth",
            &t.synth.clean,
            &t.synth.roles,
            &t.contacts,
            &t.labels,
            EdgeMode::Skip,
        )
        .expect("recorded");
        let params = DatasetParams {
            mirror: true,
            ..DatasetParams::default()
        };
        let layout = layout_for(&t.synth.clean, &t.synth.roles, &params).expect("layout");
        let pairs = mirror_pairs(&t.synth.clean, &t.synth.roles);
        let dataset = build_dataset(&layout, &[(take, None)], Some(&pairs), &params).expect("rows");
        let data = TrainingData::from_dataset(&dataset).expect("normalized");
        let config = TrainConfig {
            epochs: 3,
            ..TrainConfig::quick()
        };
        let quick =
            train(&config, &dataset.header, &data, None, |_| Flow::Continue).expect("trained");
        let mut thesis = quick.clone();
        let mut rng = ringside_core::rng::Rng::new(5);
        thesis.network = Mann::init(
            Dims {
                hidden: 512,
                gating_hidden: 32,
                experts: 8,
                ..quick.network.dims
            },
            || f64::from(rng.unit()),
        );
        thesis.header.dims = thesis.network.dims;
        Fixture {
            dataset,
            quick,
            thesis,
        }
    })
}

fn rows() -> usize {
    let f = fixture();
    ROWS.min(f.dataset.header.validation_rows)
}

fn exported(model: &Model) -> ModelProto {
    let folder = ringside_tests::temp_folder("onnx");
    let path = folder.join("model.onnx");
    ringside_trainer::export::onnx::write_onnx(model, &path).expect("written");
    let bytes = std::fs::read(&path).expect("read");
    let sheet: FeatureSheet =
        serde_json::from_slice(&std::fs::read(folder.join("model.onnx.json")).expect("sheet"))
            .expect("the sheet is JSON");
    assert_eq!(sheet, FeatureSheet::of(model));
    std::fs::remove_dir_all(&folder).ok();
    ModelProto::decode(bytes.as_slice()).expect("the file decodes as an ONNX ModelProto")
}

/// A tensor's values as a matrix (a 1-D tensor as one row).
fn tensor(t: &TensorProto) -> Array2<f32> {
    let values: Vec<f32> = t
        .raw_data
        .chunks_exact(4)
        .map(|b| f32::from_le_bytes([b[0], b[1], b[2], b[3]]))
        .collect();
    let shape = match t.dims[..] {
        [n] => (1, n as usize),
        [r, c] => (r as usize, c as usize),
        _ => panic!("{}: {}-D", t.name, t.dims.len()),
    };
    Array2::from_shape_vec(shape, values).expect("the shape holds the data")
}

/// `a op b` with numpy broadcasting of a one-row or one-column operand.
fn broadcast(a: &Array2<f32>, b: &Array2<f32>, op: impl Fn(f32, f32) -> f32) -> Array2<f32> {
    let shape = (a.nrows().max(b.nrows()), a.ncols().max(b.ncols()));
    let (a, b) = (
        a.broadcast(shape).expect("broadcasts"),
        b.broadcast(shape).expect("broadcasts"),
    );
    Zip::from(&a).and(&b).map_collect(|&a, &b| op(a, b))
}

/// Runs one node on the values known so far.
fn run_node(n: &NodeProto, v: &mut HashMap<String, Array2<f32>>) {
    let input = |i: usize| &v[&n.input[i]];
    let out = match n.op_type.as_str() {
        "Sub" => broadcast(input(0), input(1), |a, b| a - b),
        "Div" => broadcast(input(0), input(1), |a, b| a / b),
        "Mul" => broadcast(input(0), input(1), |a, b| a * b),
        "Add" => broadcast(input(0), input(1), |a, b| a + b),
        "Sum" => (1..n.input.len()).fold(input(0).clone(), |s, i| {
            broadcast(&s, input(i), |a, b| a + b)
        }),
        "Gemm" => broadcast(&input(0).dot(input(1)), input(2), |a, b| a + b),
        "Elu" => input(0).mapv(|a| if a > 0.0 { a } else { a.exp() - 1.0 }),
        "Softmax" => {
            let mut m = input(0).clone();
            for mut row in m.rows_mut() {
                let max = row.fold(f32::NEG_INFINITY, |a, &b| a.max(b));
                row.mapv_inplace(|a| (a - max).exp());
                let sum = row.sum();
                row.mapv_inplace(|a| a / sum);
            }
            m
        }
        "Split" => {
            let whole = input(0).clone();
            for (i, name) in n.output.iter().enumerate() {
                v.insert(name.clone(), whole.slice(ndarray::s![.., i..=i]).to_owned());
            }
            return;
        }
        op => panic!("no interpreter for {op}"),
    };
    v.insert(n.output[0].clone(), out);
}

/// Runs the graph on raw `x` and `g`: (y, alpha).
fn interpret(m: &ModelProto, x: Array2<f32>, g: Array2<f32>) -> (Array2<f32>, Array2<f32>) {
    let graph = m.graph.as_ref().expect("a graph");
    let mut v: HashMap<String, Array2<f32>> = graph
        .initializer
        .iter()
        .map(|t| (t.name.clone(), tensor(t)))
        .collect();
    v.insert("x".into(), x);
    v.insert("g".into(), g);
    for n in &graph.node {
        run_node(n, &mut v);
    }
    (v.remove("y").expect("y"), v.remove("alpha").expect("alpha"))
}

/// Largest |a - b| over the largest |b|.
fn relative(a: &[f32], b: &[f32]) -> f64 {
    let scale = b
        .iter()
        .fold(0.0_f32, |m, v| m.max(v.abs()))
        .max(f32::MIN_POSITIVE);
    let diff = a
        .iter()
        .zip(b)
        .fold(0.0_f32, |m, (a, b)| m.max((a - b).abs()));
    f64::from(diff / scale)
}

#[test]
fn the_graph_uses_only_opset_15_operators_with_a_free_batch_and_its_sheet() {
    let f = fixture();
    for model in [&f.quick, &f.thesis] {
        let m = exported(model);
        let d = model.network.dims;
        assert_eq!(m.ir_version, 8);
        assert_eq!(m.opset_import.len(), 1);
        assert_eq!(
            (m.opset_import[0].domain.as_str(), m.opset_import[0].version),
            ("", OPSET)
        );
        let graph = m.graph.as_ref().expect("a graph");
        for n in &graph.node {
            assert!(OPERATORS.contains(&n.op_type.as_str()), "{}", n.op_type);
        }
        // One Gemm per expert and layer, three for the gating network.
        let gemms = graph.node.iter().filter(|n| n.op_type == "Gemm").count();
        assert_eq!(gemms, 3 * d.experts + 3);
        let widths: Vec<(String, Option<String>, Option<i64>)> = graph
            .input
            .iter()
            .chain(&graph.output)
            .map(|v| {
                let shape = v
                    .r#type
                    .as_ref()
                    .and_then(|t| t.tensor_type.as_ref())
                    .and_then(|t| t.shape.as_ref())
                    .expect("shaped");
                assert_eq!(shape.dim.len(), 2);
                (
                    v.name.clone(),
                    shape.dim[0].dim_param.clone(),
                    shape.dim[1].dim_value,
                )
            })
            .collect();
        let batch = Some(BATCH.to_owned());
        assert_eq!(
            widths,
            [
                ("x".to_owned(), batch.clone(), Some(d.x as i64)),
                ("g".to_owned(), batch.clone(), Some(d.g as i64)),
                ("y".to_owned(), batch.clone(), Some(d.y as i64)),
                ("alpha".to_owned(), batch, Some(d.experts as i64)),
            ]
        );
        // Every parameter of the network is in the file, plus the six normalization vectors.
        let weights: usize = graph.initializer.iter().map(|t| t.raw_data.len() / 4).sum();
        assert_eq!(
            weights,
            model.network.parameter_count() + 2 * (d.x + d.g + d.y)
        );
        let sheet = m
            .metadata_props
            .iter()
            .find(|p| p.key == FEATURES_KEY)
            .expect("the sheet");
        let sheet: FeatureSheet = serde_json::from_str(&sheet.value).expect("JSON");
        assert_eq!(sheet, FeatureSheet::of(model));
        assert_eq!(sheet.g_from_x.len(), d.g);
        // Every g column the motion network also sees points at the same column of x.
        for (i, at) in sheet.g_from_x.iter().enumerate() {
            if let Some(at) = at {
                assert_eq!(sheet.x_columns[*at], sheet.g_columns[i]);
            }
        }
    }
}

#[test]
fn the_graph_read_back_computes_what_the_predictor_computes() {
    let f = fixture();
    let n = rows();
    assert!(n >= 500, "{n} validation rows");
    for model in [&f.quick, &f.thesis] {
        let d = model.network.dims;
        let (x, g) = (
            &f.dataset.validation.x[..n * d.x],
            &f.dataset.validation.g[..n * d.g],
        );
        let (y, alpha) = model.predictor().predict_rows(x, g);
        let (oy, oalpha) = interpret(
            &exported(model),
            Array2::from_shape_vec((n, d.x), x.to_vec()).expect("x"),
            Array2::from_shape_vec((n, d.g), g.to_vec()).expect("g"),
        );
        let (ry, ralpha) = (
            relative(oy.as_slice().expect("y"), &y),
            relative(oalpha.as_slice().expect("alpha"), &alpha),
        );
        eprintln!(
            "{} experts: y within {ry:.2e}, alpha within {ralpha:.2e} of the largest",
            d.experts
        );
        assert!(ry <= 1e-5 && ralpha <= 1e-5, "{ry} {ralpha}");
        // The gate's weights of every row sum to 1.
        for s in oalpha.sum_axis(Axis(1)) {
            assert!((s - 1.0).abs() < 1e-5, "{s}");
        }
    }
}

#[test]
fn onnx_runtime_and_the_onnx_checker_agree_with_the_predictor_at_batch_1_and_64() {
    let test = "onnx_runtime_and_the_onnx_checker_agree";
    let Some(python) = onnx_check::python(test) else {
        return;
    };
    let f = fixture();
    for model in [&f.quick, &f.thesis] {
        let folder = ringside_tests::temp_folder("onnx-runtime");
        onnx_check::write_case(
            model,
            &f.dataset.validation.x,
            &f.dataset.validation.g,
            rows(),
            &folder,
        );
        let report = onnx_check::run(&python, &folder, 1);
        eprintln!("{report}");
        assert_eq!(report["checker"], "passed");
        assert_eq!(report["rows"], rows());
        assert_eq!(report["opset"], serde_json::json!([OPSET]));
        for batch in ["batch_1", "batch_64"] {
            for output in ["y_relative", "alpha_relative"] {
                let err = report[batch][output].as_f64().expect("a number");
                assert!(err <= 1e-5, "{batch} {output}: {err}");
            }
        }
        std::fs::remove_dir_all(&folder).ok();
    }
}
