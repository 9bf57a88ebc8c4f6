//! Training gives the same numbers on 1, 2 and 3 threads, to the bit: 400 steps of a network
//! large enough for every expert product to take the crate's own kernels (the fused weight
//! update and both split products), with f32 and with bf16 optimizer moments (whose rounding
//! draws depend on each element's index, not on the thread that updates it), each thread
//! count in its own process because the thread count is read once from `MATMUL_NUM_THREADS`.

use std::process::Command;

use ndarray::Array2;
use ringside_core::rng::Rng;
use ringside_trainer::network::{Cache, Dims, Mann, mse};
use ringside_trainer::optimizer::{AdamW, AdamWConfig, MomentPrecision};

const CHILD: &str = "RINGSIDE_THREAD_COUNT_CHILD";

/// Runs 400 steps at each moment precision and prints the thread count, the loss every 100
/// steps and a checksum of the final parameters, all as exact bits. Only does so in a child
/// of the test below.
#[test]
fn steps_on_this_thread_count() {
    if std::env::var_os(CHILD).is_none() {
        return;
    }
    println!("threads {}", ringside_trainer::gemm::threads());
    for moments in [MomentPrecision::F32, MomentPrecision::Bf16] {
        train_400_steps(moments);
    }
}

fn train_400_steps(moments: MomentPrecision) {
    let dims = Dims {
        x: 96,
        g: 12,
        y: 64,
        hidden: 128,
        gating_hidden: 16,
        experts: 4,
    };
    let (rows, batch) = (640, 32);
    let mut rng = Rng::new(7);
    let mut uniform = || f64::from(rng.unit()) * 2.0 - 1.0;
    let x = Array2::from_shape_fn((rows, dims.x), |_| uniform() as f32);
    let g = Array2::from_shape_fn((rows, dims.g), |_| uniform() as f32);
    // A target the network can learn: a fixed mix of the inputs.
    let y = Array2::from_shape_fn((rows, dims.y), |(r, c)| {
        (x[[r, c]] * 0.5 - x[[r, c + 1]] * g[[r, c % dims.g]]).tanh()
    });
    let mut net = Mann::<f32>::init(dims, || f64::from(rng.unit()));
    let config = AdamWConfig {
        moments,
        ..AdamWConfig::default()
    };
    let mut opt = AdamW::new(config, &net.params);
    let (mut cache, mut d_out) = (Cache::default(), Array2::zeros((0, 0)));
    let batches = rows / batch;
    for step in 0..400 {
        let span = ndarray::s![(step % batches) * batch..(step % batches + 1) * batch, ..];
        net.forward(x.slice(span), g.slice(span), 1.0, None, &mut cache);
        let loss = mse(&cache.output, y.slice(span), &mut d_out);
        net.backward_and_step(&mut cache, &d_out, &mut opt, batches);
        if step % 100 == 0 || step == 399 {
            println!("loss {moments:?} {step} {loss} {:08x}", loss.to_bits());
        }
    }
    let checksum = net
        .params
        .iter()
        .flat_map(|p| p.iter())
        .fold(0u64, |h, v| h.rotate_left(5) ^ u64::from(v.to_bits()));
    println!("params {moments:?} {checksum:016x}");
}

#[test]
fn losses_after_400_steps_are_the_same_on_1_2_and_3_threads() {
    let exe = std::env::current_exe().expect("the test binary's path");
    let runs: Vec<Vec<String>> = [1, 2, 3]
        .into_iter()
        .map(|threads| {
            let out = Command::new(&exe)
                .args(["--exact", "steps_on_this_thread_count", "--nocapture"])
                .env(CHILD, "1")
                .env("MATMUL_NUM_THREADS", threads.to_string())
                .output()
                .expect("the test binary runs");
            assert!(out.status.success(), "{threads} threads: {out:?}");
            let lines: Vec<String> = String::from_utf8_lossy(&out.stdout)
                .lines()
                .filter(|l| {
                    ["threads ", "loss ", "params "]
                        .iter()
                        .any(|p| l.starts_with(p))
                })
                .map(str::to_owned)
                .collect();
            assert_eq!(lines.first(), Some(&format!("threads {threads}")));
            assert_eq!(
                lines.len(),
                1 + 2 * (5 + 1),
                "{threads} threads printed {lines:?}"
            );
            lines[1..].to_vec()
        })
        .collect();
    let loss_at = |line: &str| -> f32 {
        line.split_whitespace()
            .nth(3)
            .and_then(|v| v.parse().ok())
            .expect("a loss")
    };
    // The network learns (so the runs compare real training), then the three agree exactly.
    // Lines 0-4 are the f32 run's losses, 6-10 the bf16 run's.
    let (first, last) = (loss_at(&runs[0][0]), loss_at(&runs[0][4]));
    assert!(last < 0.5 * first, "loss {first} -> {last}");
    // bf16 moments learn as well: the same first loss (nothing stepped yet), and after 400
    // steps within 0.5 % of the f32 run's loss (0.004 % on an Ice Lake Xeon).
    let (first_bf16, last_bf16) = (loss_at(&runs[0][6]), loss_at(&runs[0][10]));
    assert_eq!(first_bf16, first);
    assert!(
        (last_bf16 - last).abs() < 0.005 * last,
        "loss after 400 steps: bf16 moments {last_bf16}, f32 {last}"
    );
    assert_eq!(runs[0], runs[1], "1 against 2 threads");
    assert_eq!(runs[0], runs[2], "1 against 3 threads");
}
