//! Every gradient of the network against central finite differences in f64, without and
//! with dropout, the schedule against hand-written values, and learning a known smooth
//! function.

use ndarray::Array2;
use ringside_core::rng::Rng;
use ringside_trainer::network::{Cache, Dims, DropoutRng, Mann, mse};
use ringside_trainer::optimizer::{MomentPrecision, schedule};

/// Dropout draws replayed from a seed, so every forward pass of one check drops the same
/// inputs.
struct Replay(Rng);

impl DropoutRng for Replay {
    fn unit(&mut self) -> f64 {
        f64::from(self.0.unit())
    }
}

/// The forward pass with dropout keeping `keep` (masks drawn from seed 7 every time).
fn forward(net: &Mann<f64>, x: &Array2<f64>, g: &Array2<f64>, keep: f64, c: &mut Cache<f64>) {
    let mut rng = Replay(Rng::new(7));
    net.forward(x.view(), g.view(), keep, Some(&mut rng), c);
}

fn loss(net: &Mann<f64>, x: &Array2<f64>, g: &Array2<f64>, y: &Array2<f64>, keep: f64) -> f64 {
    let mut c = Cache::default();
    forward(net, x, g, keep, &mut c);
    let mut grad = Array2::zeros((0, 0));
    mse(&c.output, y.view(), &mut grad)
}

#[test]
fn every_parameter_gradient_matches_finite_differences() {
    check_gradients(1.0);
}

/// With dropout the backward pass takes the ELU's slope from the dropped-out input
/// (`input + scale`), which only holds where the mask is right.
#[test]
fn gradients_through_dropout_match_finite_differences() {
    check_gradients(0.7);
}

fn check_gradients(keep: f64) {
    let dims = Dims {
        x: 5,
        g: 4,
        y: 3,
        hidden: 6,
        gating_hidden: 5,
        experts: 3,
    };
    let mut rng = Rng::new(42);
    let mut net = Mann::<f64>::init(dims, || f64::from(rng.unit()));
    // Non-zero biases so their gradients are exercised away from zero.
    for p in &mut net.params {
        p.mapv_inplace(|v| v + 0.1 * (f64::from(rng.unit()) - 0.5));
    }
    let b = 4;
    let x = Array2::from_shape_fn((b, dims.x), |_| f64::from(rng.unit()) * 2.0 - 1.0);
    let g = Array2::from_shape_fn((b, dims.g), |_| f64::from(rng.unit()) * 2.0 - 1.0);
    let y = Array2::from_shape_fn((b, dims.y), |_| f64::from(rng.unit()) * 2.0 - 1.0);
    let mut c = Cache::default();
    forward(&net, &x, &g, keep, &mut c);
    let mut d_out = Array2::zeros((0, 0));
    mse(&c.output, y.view(), &mut d_out);
    let mut grads: Vec<Array2<f64>> = net.params.iter().map(|p| Array2::zeros(p.dim())).collect();
    net.backward(&c, &d_out, &mut grads);
    let h = 1e-5;
    for (t, name) in ringside_trainer::network::param::NAMES.iter().enumerate() {
        let mut worst = 0.0_f64;
        for idx in 0..net.params[t].len() {
            let (r, col) = (idx / net.params[t].ncols(), idx % net.params[t].ncols());
            let orig = net.params[t][[r, col]];
            net.params[t][[r, col]] = orig + h;
            let up = loss(&net, &x, &g, &y, keep);
            net.params[t][[r, col]] = orig - h;
            let down = loss(&net, &x, &g, &y, keep);
            net.params[t][[r, col]] = orig;
            let numeric = (up - down) / (2.0 * h);
            let analytic = grads[t][[r, col]];
            let rel = (numeric - analytic).abs() / numeric.abs().max(analytic.abs()).max(1e-6);
            worst = worst.max(rel);
        }
        println!("{name:<18} keep {keep}: worst relative error {worst:.2e}");
        assert!(worst < 1e-5, "{name}, keep {keep}: {worst}");
    }
}

#[test]
fn the_warm_restart_schedule_matches_hand_written_values() {
    // 2 batches per epoch, first period 1 epoch (2 batches), then 2 epochs (4), then 4 (8).
    // multiplier = 0.5 (1 + cos(pi t / T)).
    let expected = [
        (0, 1.0, 1),
        (1, 0.5, 1),
        (2, 1.0, 2), // restart
        (3, 0.853_553_390_593_273_8, 2),
        (4, 0.5, 2),
        (5, 0.146_446_609_406_726_24, 2),
        (6, 1.0, 4), // restart
        (10, 0.5, 4),
    ];
    for (step, m, period) in expected {
        let s = schedule(step, 2, 1);
        assert!(
            (s.multiplier - m).abs() < 1e-12,
            "step {step}: {} vs {m}",
            s.multiplier
        );
        assert_eq!(s.period_epochs, period, "step {step}");
    }
}

#[test]
fn a_small_network_learns_a_smooth_function() {
    assert!(learns_a_smooth_function(MomentPrecision::F32) < 0.005);
}

/// The same with bf16 moments, and after one step the same weights as with f32 moments (the
/// step is computed from the moments before they are rounded for storage), which differ from
/// the f32 ones by less than one bfloat16 step.
#[test]
fn bf16_moments_step_like_f32_ones_and_learn_as_well() {
    use ringside_trainer::optimizer::{AdamW, AdamWConfig, Moments};
    let dims = Dims {
        x: 5,
        g: 3,
        y: 4,
        hidden: 16,
        gating_hidden: 8,
        experts: 4,
    };
    let mut rng = Rng::new(3);
    let net = Mann::<f32>::init(dims, || f64::from(rng.unit()));
    let grads: Vec<Array2<f32>> = net
        .params
        .iter()
        .map(|p| p.mapv(|w| w * 0.37 + 0.01))
        .collect();
    let mut after = Vec::new();
    for moments in [MomentPrecision::F32, MomentPrecision::Bf16] {
        let mut params = net.params.clone();
        let config = AdamWConfig {
            moments,
            ..AdamWConfig::default()
        };
        let mut opt = AdamW::new(config, &params);
        opt.step(&mut params, &grads, 10);
        after.push((params, opt.moments.to_f32()));
    }
    assert_eq!(after[0].0, after[1].0, "the first step's weights");
    let (f32_moments, bf16_moments) = (&after[0].1, &after[1].1);
    for (exact, rounded) in [
        (&f32_moments.0, &bf16_moments.0),
        (&f32_moments.1, &bf16_moments.1),
    ] {
        for (a, b) in exact.iter().zip(rounded) {
            for (a, b) in a.iter().zip(b) {
                // One bfloat16 step is 2^-7 of the power of two below the value.
                assert!(
                    (a - b).abs() <= a.abs() * 2.0_f32.powi(-7),
                    "{a} stored as {b}"
                );
            }
        }
    }
    assert!(matches!(
        AdamW::new(
            AdamWConfig {
                moments: MomentPrecision::Bf16,
                ..AdamWConfig::default()
            },
            &net.params
        )
        .moments,
        Moments::Bf16 { .. }
    ));
    let end = learns_a_smooth_function(MomentPrecision::Bf16);
    let reference = learns_a_smooth_function(MomentPrecision::F32);
    // Within 10 % of the f32 run's validation error after 3,000 batches.
    assert!(
        (end - reference).abs() < 0.1 * reference,
        "bf16 {end}, f32 {reference}"
    );
}

/// 3,000 batches of a small network on `sin(2a) cos(1.5b)`: the validation MSE at the end.
fn learns_a_smooth_function(moments: MomentPrecision) -> f32 {
    use ringside_trainer::optimizer::{AdamW, AdamWConfig, WeightDecayMode};
    let dims = Dims {
        x: 2,
        g: 2,
        y: 1,
        hidden: 32,
        gating_hidden: 8,
        experts: 4,
    };
    let mut rng = Rng::new(7);
    let mut net = Mann::<f32>::init(dims, || f64::from(rng.unit()));
    let config = AdamWConfig {
        learning_rate: 3e-3,
        weight_decay: 0.0,
        weight_decay_mode: WeightDecayMode::Plain,
        restart_epochs: 1000,
        moments,
        ..AdamWConfig::default()
    };
    let mut opt = AdamW::new(config, &net.params);
    let f = |a: f32, b: f32| (2.0 * a).sin() * (1.5 * b).cos();
    let sample = |rng: &mut Rng, n: usize| {
        let x = Array2::from_shape_fn((n, 2), |_| (f64::from(rng.unit()) * 2.0 - 1.0) as f32);
        let y = Array2::from_shape_fn((n, 1), |(r, _)| f(x[[r, 0]], x[[r, 1]]));
        (x, y)
    };
    let (vx, vy) = sample(&mut rng, 512);
    let mut cache = Cache::default();
    let mut grad = Array2::zeros((0, 0));
    let mut grads: Vec<Array2<f32>> = net.params.iter().map(|p| Array2::zeros(p.dim())).collect();
    net.forward(vx.view(), vx.view(), 1.0, None, &mut cache);
    let start = mse(&cache.output, vy.view(), &mut grad);
    for _ in 0..3000 {
        let (x, y) = sample(&mut rng, 32);
        net.forward(x.view(), x.view(), 1.0, None, &mut cache);
        mse(&cache.output, y.view(), &mut grad);
        net.backward(&cache, &grad, &mut grads);
        opt.step(&mut net.params, &grads, 100);
    }
    net.forward(vx.view(), vx.view(), 1.0, None, &mut cache);
    let end = mse(&cache.output, vy.view(), &mut grad);
    println!("{moments:?} moments: validation MSE {start:.4} -> {end:.5} after 3000 batches");
    end
}
