//! ONNX export benchmark: a model's ONNX graph against Ringside's own predictor on the
//! first rows of a dataset's validation split: the largest difference (relative to the
//! largest output) at batch 1 and 64, and batch-1 latency of both, each on 1 and 2 threads.
//!
//! Run: `cargo run --release -p ringside_tests --example bench_onnx -- MODEL DATASET_DIR
//! [ROWS]` with `RINGSIDE_ONNX_PYTHON` naming a Python that has `onnx` and `onnxruntime`.

use std::time::Instant;

use ringside_core::features::dataset::load_dataset;
use ringside_tests::onnx_check;
use ringside_trainer::model::Model;

/// Median and 99th percentile of `samples`, microseconds.
fn median_p99(mut samples: Vec<f64>) -> (f64, f64) {
    samples.sort_by(f64::total_cmp);
    let at = |q: f64| samples[((samples.len() - 1) as f64 * q).round() as usize] * 1e6;
    (at(0.5), at(0.99))
}

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let [model, dataset, rest @ ..] = args.as_slice() else {
        return Err("usage: bench_onnx MODEL DATASET_DIR [ROWS]".into());
    };
    let model = Model::load(model.as_ref())?;
    let dataset = load_dataset(dataset.as_ref())?;
    let d = model.network.dims;
    let rows = rest
        .first()
        .map_or(Ok(1000), |r| r.parse::<usize>())?
        .min(dataset.header.validation_rows);
    let (x, g) = (&dataset.validation.x, &dataset.validation.g);
    let python = onnx_check::python("bench_onnx").ok_or("no Python with onnxruntime")?;
    let folder = ringside_tests::temp_folder("bench-onnx");
    onnx_check::write_case(&model, x, g, rows, &folder);
    println!(
        "{rows} validation rows, {} experts x {} hidden ({} parameters)",
        d.experts,
        d.hidden,
        model.network.parameter_count()
    );
    println!(
        "{:<34} {:>12} {:>12}",
        "batch 1, per frame", "median us", "p99 us"
    );
    for threads in [1, 2] {
        let mut predictor = model.predictor_on(threads);
        let (mut y, mut alpha) = (vec![0.0; d.y], vec![0.0; d.experts]);
        let mut seconds = Vec::with_capacity(rows);
        for pass in 0..2 {
            for r in 0..rows {
                let start = Instant::now();
                predictor.predict(
                    &x[r * d.x..(r + 1) * d.x],
                    &g[r * d.g..(r + 1) * d.g],
                    &mut y,
                    &mut alpha,
                );
                if pass == 1 {
                    seconds.push(start.elapsed().as_secs_f64());
                }
            }
        }
        let (median, p99) = median_p99(seconds);
        println!(
            "{:<34} {median:>12.0} {p99:>12.0}",
            format!("Ringside predictor, {threads} thread(s)")
        );
        let report = onnx_check::run(&python, &folder, threads);
        let b1 = &report["batch_1"];
        println!(
            "{:<34} {:>12.0} {:>12.0}",
            format!(
                "ONNX Runtime {}, {threads} thread(s)",
                report["onnxruntime"].as_str().unwrap_or("?")
            ),
            b1["median_us"].as_f64().unwrap_or(f64::NAN),
            b1["p99_us"].as_f64().unwrap_or(f64::NAN)
        );
        if threads == 1 {
            for batch in ["batch_1", "batch_64"] {
                println!(
                    "  {batch}: y within {:.2e}, alpha within {:.2e} of the largest output",
                    report[batch]["y_relative"].as_f64().unwrap_or(f64::NAN),
                    report[batch]["alpha_relative"].as_f64().unwrap_or(f64::NAN)
                );
            }
        }
    }
    std::fs::remove_dir_all(&folder).ok();
    Ok(())
}
