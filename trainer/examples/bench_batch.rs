//! Batched inference benchmark: one pass of the network for N characters at once
//! ([`BatchPredictor`]) against N one-row passes ([`Predictor`], one thread), on a model
//! file and rows of its dataset: median time per pass and per row, 1 and 2 threads.
//!
//! Run: `cargo run --release -p ringside_trainer --example bench_batch -- MODEL DATASET`

use std::time::Instant;

use ringside_core::features::dataset::load_dataset;
use ringside_trainer::batch_predictor::BatchPredictor;
use ringside_trainer::model::Model;
use ringside_trainer::predictor::Precision;

fn median(mut v: Vec<f64>) -> f64 {
    v.sort_by(f64::total_cmp);
    v[v.len() / 2]
}

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let mut args = std::env::args().skip(1);
    let usage = || "usage: bench_batch MODEL DATASET".to_owned();
    let model = Model::load(std::path::Path::new(&args.next().ok_or_else(usage)?))?;
    let dataset = load_dataset(std::path::Path::new(&args.next().ok_or_else(usage)?))?;
    let d = model.network.dims;
    println!(
        "{} ({} cores); {} experts x {} hidden",
        ringside_trainer::gemm::machine(),
        std::thread::available_parallelism().map_or(1, std::num::NonZero::get),
        d.experts,
        d.hidden
    );
    println!(
        "rows | one-row passes, 1 thread | batched, 1 thread | batched, 2 threads (median per pass; per row)"
    );
    for rows in [1, 4, 16, 64] {
        let x = &dataset.validation.x[..rows * d.x];
        let g = &dataset.validation.g[..rows * d.g];
        let clamps = vec![None; rows];
        let (mut y, mut a) = (vec![0.0; rows * d.y], vec![0.0; rows * d.experts]);
        let reps = (400 / rows).max(20);
        let mut alone = model.predictor_with(1, Precision::F32);
        let one: Vec<f64> = (0..reps)
            .map(|_| {
                let t = Instant::now();
                for r in 0..rows {
                    alone.predict(
                        &x[r * d.x..(r + 1) * d.x],
                        &g[r * d.g..(r + 1) * d.g],
                        &mut y[r * d.y..(r + 1) * d.y],
                        &mut a[r * d.experts..(r + 1) * d.experts],
                    );
                }
                t.elapsed().as_secs_f64()
            })
            .collect();
        let mut batched = |threads: usize| {
            let mut b = BatchPredictor::new(&model, threads, Precision::F32);
            median(
                (0..reps)
                    .map(|_| {
                        let t = Instant::now();
                        b.predict(x, g, &clamps, &mut y, &mut a);
                        t.elapsed().as_secs_f64()
                    })
                    .collect(),
            )
        };
        let (b1, b2) = (batched(1), batched(2));
        let one = median(one);
        let ms = |t: f64| t * 1e3;
        println!(
            "{rows:>4} | {:>7.2} ms ({:.3}) | {:>7.2} ms ({:.3}) | {:>7.2} ms ({:.3})",
            ms(one),
            ms(one) / rows as f64,
            ms(b1),
            ms(b1) / rows as f64,
            ms(b2),
            ms(b2) / rows as f64
        );
    }
    Ok(())
}
