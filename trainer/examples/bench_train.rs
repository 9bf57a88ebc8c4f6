//! Training and inference benchmark at the sizes of the `PyTorch` reference (`../shared/bench`):
//! K=8, input 400, hidden 512, output 350, gating 40 -> 32 -> 32 -> 8, batch 32, 36,000
//! synthetic rows. Prints samples/s, achieved GFLOP/s (31.0 MFLOP per sample per step),
//! peak memory, and one-frame inference latency on one and two threads.
//!
//! Run: `MATMUL_NUM_THREADS=2 cargo run --release -p ringside_trainer --example bench_train [-- --steps 400] [--no-infer] [--moments bf16]`
//! (add `--features openblas` and `OPENBLAS_NUM_THREADS=2` for the system `OpenBLAS`).

use ringside_trainer::predictor::Precision;
use std::time::Instant;

use ndarray::Array2;
use ringside_core::rng::Rng;
use ringside_trainer::network::{Cache, Dims, Mann, mse};
use ringside_trainer::optimizer::{AdamW, AdamWConfig, MomentPrecision};

fn peak_rss_mib() -> f64 {
    std::fs::read_to_string("/proc/self/status")
        .ok()
        .and_then(|s| {
            s.lines()
                .find(|l| l.starts_with("VmHWM:"))
                .and_then(|l| l.split_whitespace().nth(1)?.parse::<f64>().ok())
        })
        .map_or(0.0, |kb| kb / 1024.0)
}

fn main() {
    // matrixmultiply's thread pool reads MATMUL_NUM_THREADS (default 1 here).
    let threads = std::env::var("MATMUL_NUM_THREADS").unwrap_or_else(|_| "1".to_owned());
    let backend = if cfg!(feature = "openblas") {
        "Ringside kernels, OpenBLAS for what they leave"
    } else {
        "Ringside kernels, matrixmultiply for what they leave"
    };
    let steps: usize = std::env::args()
        .skip_while(|a| a != "--steps")
        .nth(1)
        .and_then(|s| s.parse().ok())
        .unwrap_or(1125);
    let dims = Dims {
        x: 400,
        g: 40,
        y: 350,
        hidden: 512,
        gating_hidden: 32,
        experts: 8,
    };
    let rows = 36_000;
    let mut rng = Rng::new(1);
    let x = Array2::from_shape_fn((rows, dims.x), |_| {
        (f64::from(rng.unit()) * 2.0 - 1.0) as f32
    });
    let g = Array2::from_shape_fn((rows, dims.g), |_| {
        (f64::from(rng.unit()) * 2.0 - 1.0) as f32
    });
    let y = Array2::from_shape_fn((rows, dims.y), |_| {
        (f64::from(rng.unit()) * 2.0 - 1.0) as f32
    });
    let mut net = Mann::<f32>::init(dims, || f64::from(rng.unit()));
    // `--moments bf16`: the optimizer's moments in bfloat16 (off by default, as in training).
    let moments = if std::env::args().any(|a| a == "bf16") {
        MomentPrecision::Bf16
    } else {
        MomentPrecision::F32
    };
    let config = AdamWConfig {
        moments,
        ..AdamWConfig::default()
    };
    let mut opt = AdamW::new(config, &net.params);
    let mut cache = Cache::default();
    let mut d_out = Array2::zeros((0, 0));
    let batch = 32;
    let batches = rows / batch;
    let order: Vec<usize> = (0..rows).collect();
    // Seconds spent in forward (with the loss) and in backward with the optimizer step.
    let mut stages = [0.0_f64; 2];
    let mut run = |net: &mut Mann<f32>, n: usize, stages: &mut [f64; 2]| {
        let mut loss = 0.0;
        for b in 0..n {
            let idx = &order[(b % batches) * batch..(b % batches + 1) * batch];
            let (xb, gb, yb) = (
                x.select(ndarray::Axis(0), idx),
                g.select(ndarray::Axis(0), idx),
                y.select(ndarray::Axis(0), idx),
            );
            let t0 = Instant::now();
            net.forward(xb.view(), gb.view(), 1.0, None, &mut cache);
            loss = mse(&cache.output, yb.view(), &mut d_out);
            let t1 = Instant::now();
            net.backward_and_step(&mut cache, &d_out, &mut opt, batches);
            stages[0] += (t1 - t0).as_secs_f64();
            stages[1] += t1.elapsed().as_secs_f64();
        }
        loss
    };
    println!("{}", ringside_trainer::gemm::machine());
    run(&mut net, 20, &mut [0.0; 2]);
    let t = Instant::now();
    let loss = run(&mut net, steps, &mut stages);
    let s = t.elapsed().as_secs_f64();
    let samples = (steps * batch) as f64;
    println!(
        "training, batch 32, {threads} thread(s) ({backend}, {moments:?} moments): {:.0} samples/s, {:.1} GFLOP/s, {:.2} ms/step, {steps} steps, last loss {loss:.4}",
        samples / s,
        samples * 31.03e6 / s / 1e9,
        s * 1000.0 / steps as f64
    );
    let per_step = |v: f64| v * 1000.0 / steps as f64;
    println!(
        "  per step: forward + loss {:.2} ms, backward + AdamW {:.2} ms",
        per_step(stages[0]),
        per_step(stages[1])
    );
    println!("peak memory (VmHWM): {:.0} MiB", peak_rss_mib());
    if std::env::args().any(|a| a == "--no-infer") {
        return;
    }
    // Batch-1 inference.
    let model = ringside_trainer::model::Model {
        header: fake_header(dims),
        network: net,
    };
    let (mut yo, mut a) = (vec![0.0; dims.y], vec![0.0; dims.experts]);
    let xs = x.row(0).to_vec();
    let gs = g.row(0).to_vec();
    // Back to back, then one frame every 4 ms (the workers sleep between frames, as they do
    // in a 60 Hz controller, and are woken at the start of each frame).
    let mut exact = vec![0.0; dims.y];
    model.predictor().predict(&xs, &gs, &mut exact, &mut a);
    for (threads, pause_ms, precision) in [
        (1, 0, Precision::F32),
        (2, 0, Precision::F32),
        (2, 4, Precision::F32),
        (1, 0, Precision::Bf16),
        (2, 0, Precision::Bf16),
    ] {
        let mut p = model.predictor_with(threads, precision);
        for _ in 0..200 {
            p.predict(&xs, &gs, &mut yo, &mut a);
        }
        let frames = if pause_ms == 0 { 2000 } else { 300 };
        let mut times: Vec<f64> = (0..frames)
            .map(|_| {
                std::thread::sleep(std::time::Duration::from_millis(pause_ms));
                let t = Instant::now();
                p.predict(&xs, &gs, &mut yo, &mut a);
                t.elapsed().as_secs_f64() * 1e6
            })
            .collect();
        times.sort_by(f64::total_cmp);
        let pacing = if pause_ms == 0 {
            "back to back".to_owned()
        } else {
            format!("one frame every {pause_ms} ms")
        };
        // The error of this precision against f32: the largest output difference over
        // the largest output magnitude.
        let scale = exact.iter().fold(0.0_f32, |m, v| m.max(v.abs())).max(1e-12);
        let error = yo
            .iter()
            .zip(&exact)
            .fold(0.0_f32, |m, (a, b)| m.max((a - b).abs()))
            / scale;
        println!(
            "batch-1 inference ({precision:?} weights, {} thread(s), {pacing}): median {:.0} us, p90 {:.0} us; largest output error {:.1e} of the largest output",
            p.threads(),
            times[frames / 2],
            times[frames * 9 / 10],
            error
        );
    }
}

fn fake_header(d: Dims) -> ringside_trainer::model::ModelHeader {
    use ringside_core::features::dataset::{DatasetHeader, DatasetParams, Normalization};
    use ringside_core::features::{Column, EffectorJoints, FeatureLayout};
    let cols = |n: usize, p: &str| {
        (0..n)
            .map(|i| Column {
                name: format!("{p}{i}"),
                group: p.to_owned(),
            })
            .collect::<Vec<_>>()
    };
    let norm = |n: usize| Normalization {
        mean: vec![0.0; n],
        std: vec![1.0; n],
    };
    let layout = FeatureLayout::new(
        3,
        3,
        vec!["j".into()],
        EffectorJoints {
            hands: [0, 0],
            feet: [0, 0, 0, 0],
        },
    )
    .expect("layout");
    ringside_trainer::model::ModelHeader {
        format_version: 1,
        dims: d,
        dataset: DatasetHeader {
            version: 1,
            params: DatasetParams::default(),
            layout,
            x_columns: cols(d.x, "x"),
            g_columns: cols(d.g, "g"),
            y_columns: cols(d.y, "y"),
            train_rows: 0,
            validation_rows: 0,
            x_norm: norm(d.x),
            g_norm: norm(d.g),
            y_norm: norm(d.y),
            sources: vec![],
        },
        training: serde_json::Value::Null,
        final_train_loss: None,
        final_validation_loss: None,
        epochs: 0,
        history: Vec::new(),
        kept: None,
        wall_time_s: None,
        control: None,
    }
}
