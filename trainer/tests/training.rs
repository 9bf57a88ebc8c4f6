//! Training runs on a small synthesized dataset: the loss goes down, a resumed run equals
//! one that never stopped, Stop keeps a usable model, the model file round-trips
//! bit-identically and broken files are refused.

use std::sync::OnceLock;

use ringside_core::annotate::{AnnotationParams, auto_annotate};
use ringside_core::cleanup::contacts::ContactParams;
use ringside_core::features::dataset::{
    Dataset, DatasetParams, RecordedTake, build_dataset, layout_for,
};
use ringside_core::synth::{SynthParams, synthesize};
use ringside_trainer::model::Model;
use ringside_trainer::optimizer::MomentPrecision;
use ringside_trainer::train::{Checkpoint, Event, Flow, TrainConfig, TrainingData, train};

fn dataset() -> &'static Dataset {
    static D: OnceLock<Dataset> = OnceLock::new();
    D.get_or_init(|| {
        let take = synthesize(&SynthParams {
            minutes: 0.5,
            seed: 9,
            ..SynthParams::default()
        })
        .expect("synth");
        let (contacts, labels) = auto_annotate(
            &take.clean,
            &take.roles,
            &ContactParams::default(),
            &AnnotationParams::default(),
        )
        .expect("labels");
        let params = DatasetParams {
            window_frames: 6,
            step_frames: 3,
            ..DatasetParams::default()
        };
        let layout = layout_for(&take.clean, &take.roles, &params).expect("layout");
        let rec = RecordedTake::new(
            "synth",
            &take.clean,
            &take.roles,
            &contacts,
            &labels,
            params.edges,
        )
        .expect("recorded");
        build_dataset(&layout, &[(rec, None)], None, &params).expect("dataset")
    })
}

fn small() -> TrainConfig {
    TrainConfig {
        experts: 4,
        hidden: 32,
        gating_hidden: 8,
        batch_size: 32,
        epochs: 4,
        checkpoint_every: 0,
        ..TrainConfig::thesis()
    }
}

/// The small network after one epoch on [`dataset`].
fn one_epoch_model() -> Model {
    let d = dataset();
    let data = TrainingData::from_dataset(d).expect("normalized");
    let config = TrainConfig {
        epochs: 1,
        ..small()
    };
    train(&config, &d.header, &data, None, |_| Flow::Continue).expect("trained")
}

#[test]
fn the_loss_goes_down_on_a_real_dataset() {
    let d = dataset();
    let data = TrainingData::from_dataset(d).unwrap();
    let mut losses = Vec::new();
    let model = train(&small(), &d.header, &data, None, |e| {
        if let Event::Epoch {
            train_loss,
            validation_loss,
            gating,
            ..
        } = e
        {
            losses.push((*train_loss, validation_loss.unwrap()));
            assert!(
                gating
                    .iter()
                    .all(|a| (a.iter().sum::<f32>() - 1.0).abs() < 1e-4)
            );
        }
        Flow::Continue
    })
    .unwrap();
    println!(
        "rows {}; (train, validation) loss per epoch {losses:?}",
        d.header.train_rows
    );
    assert!(losses.last().unwrap().0 < 0.5 * losses[0].0);
    assert!(losses.last().unwrap().1 < losses[0].1);
    assert_eq!(model.header.epochs, 4);
}

#[test]
fn a_resumed_run_gives_the_same_losses_as_one_that_never_stopped() {
    resumed_run_matches(MomentPrecision::F32);
}

/// With bf16 moments too: the checkpoint keeps them exactly (as BF16 tensors, half the
/// bytes of f32 ones) and the rounding draws follow the step count, not the process.
#[test]
fn a_resumed_run_with_bf16_moments_gives_the_same_losses() {
    let bytes = resumed_run_matches(MomentPrecision::Bf16);
    let f32_bytes = resumed_run_matches(MomentPrecision::F32);
    // Weights (4 bytes each) plus two moments: 8 bytes a weight against 12, less the header.
    let ratio = bytes as f64 / f32_bytes as f64;
    assert!(
        (ratio - 8.0 / 12.0).abs() < 0.01,
        "checkpoint sizes {bytes} / {f32_bytes}"
    );
}

/// Trains `small()` at `moments` straight through and again stopped after epoch 2 and
/// resumed from its checkpoint; both must agree to the bit. Returns the checkpoint's size.
#[allow(clippy::unwrap_used)] // a test's helper: a failure is the test's
fn resumed_run_matches(moments: MomentPrecision) -> u64 {
    // A folder of its own per call: two tests run this at once for f32.
    let d = dataset();
    let data = TrainingData::from_dataset(d).unwrap();
    let tmp = tempfile::Builder::new()
        .prefix(&format!("ringside-train-{moments:?}-"))
        .tempdir()
        .unwrap();
    let dir = tmp.path().to_path_buf();
    let ckpt = dir.join("run.ckpt");
    let epochs = |e: &Event, out: &mut Vec<f64>| {
        if let Event::Epoch { train_loss, .. } = e {
            out.push(*train_loss);
        }
        Flow::Continue
    };
    let small = || {
        let mut c = small();
        c.optimizer.moments = moments;
        c
    };
    let mut straight = Vec::new();
    let full = train(&small(), &d.header, &data, None, |e| {
        epochs(e, &mut straight)
    })
    .unwrap();
    // Same run, checkpointing every 2 epochs and stopped after epoch 2.
    let config = TrainConfig {
        checkpoint_every: 2,
        checkpoint_path: Some(ckpt.clone()),
        ..small()
    };
    let mut first = Vec::new();
    let _ = train(&config, &d.header, &data, None, |e| {
        let f = epochs(e, &mut first);
        if first.len() == 2 { Flow::Stop } else { f }
    })
    .unwrap();
    let bytes = std::fs::metadata(&ckpt).unwrap().len();
    let resumed_state = Checkpoint::load(&ckpt).unwrap();
    assert_eq!(resumed_state.epochs_done, 2);
    assert_eq!(resumed_state.optimizer.moments.precision(), moments);
    let mut second = Vec::new();
    let resumed = train(&small(), &d.header, &data, Some(resumed_state), |e| {
        epochs(e, &mut second)
    })
    .unwrap();
    first.extend(second);
    println!("{moments:?}: straight {straight:?}\nresumed  {first:?}");
    assert_eq!(straight, first);
    assert_eq!(full.network, resumed.network);
    std::fs::remove_dir_all(dir).ok();
    bytes
}

#[test]
fn stop_keeps_a_usable_model_and_the_model_file_round_trips() {
    let d = dataset();
    let data = TrainingData::from_dataset(d).unwrap();
    let mut batches = 0;
    let model = train(&small(), &d.header, &data, None, |e| {
        if matches!(e, Event::Batch { .. }) {
            batches += 1;
        }
        if batches >= 10 {
            Flow::Stop
        } else {
            Flow::Continue
        }
    })
    .unwrap();
    assert_eq!(model.header.epochs, 1);
    let bytes = model.to_bytes().unwrap();
    let back = Model::from_bytes(&bytes).unwrap();
    assert_eq!(back, model);
    let (dx, dg, dy, k) = (
        d.header.x_columns.len(),
        d.header.g_columns.len(),
        d.header.y_columns.len(),
        4,
    );
    let (x, g) = (&d.validation.x[..dx], &d.validation.g[..dg]);
    let (mut y1, mut a1, mut y2, mut a2) =
        (vec![0.0; dy], vec![0.0; k], vec![0.0; dy], vec![0.0; k]);
    model.predictor().predict(x, g, &mut y1, &mut a1);
    back.predictor().predict(x, g, &mut y2, &mut a2);
    assert_eq!(y1, y2, "bit-identical predictions");
    assert_eq!(a1, a2);
    assert!(y1.iter().all(|v| v.is_finite()) && (a1.iter().sum::<f32>() - 1.0).abs() < 1e-5);
    // The predictor agrees with the batched forward pass.
    let mut cache = ringside_trainer::network::Cache::default();
    let xn = ndarray::Array2::from_shape_fn((1, dx), |(_, c)| {
        (x[c] - d.header.x_norm.mean[c]) / d.header.x_norm.std[c]
    });
    let gn = ndarray::Array2::from_shape_fn((1, dg), |(_, c)| {
        (g[c] - d.header.g_norm.mean[c]) / d.header.g_norm.std[c]
    });
    model
        .network
        .forward(xn.view(), gn.view(), 1.0, None, &mut cache);
    for (c, ours) in y1.iter().enumerate() {
        let raw = cache.output[[0, c]] * d.header.y_norm.std[c] + d.header.y_norm.mean[c];
        assert!(
            (raw - ours).abs() <= 1e-3 * raw.abs().max(1.0),
            "column {c}: {raw} vs {ours}"
        );
    }
    // Predictors splitting the products over 2 and 3 threads give the one-thread result up to
    // float rounding (1e-5 relative), frame after frame, also after their workers went to
    // sleep (2 ms pause > the 1 ms spin).
    let mut one = model.predictor();
    for threads in [2, 3] {
        let mut split = model.predictor_on(threads);
        assert_eq!(split.threads(), threads);
        for frame in 0..40 {
            if frame % 10 == 9 {
                std::thread::sleep(std::time::Duration::from_millis(2));
            }
            let row = frame % d.header.validation_rows;
            let (x, g) = (
                &d.validation.x[row * dx..(row + 1) * dx],
                &d.validation.g[row * dg..(row + 1) * dg],
            );
            one.predict(x, g, &mut y1, &mut a1);
            split.predict(x, g, &mut y2, &mut a2);
            assert_eq!(a1, a2, "the gating runs on the calling thread alone");
            // The gating network alone gives the very weights the whole network blends by.
            let mut alone = vec![0.0; a1.len()];
            one.gate(g, &mut alone);
            assert_eq!(alone, a1, "gate() is predict()'s gating");
            for (c, (a, b)) in y1.iter().zip(&y2).enumerate() {
                assert!(
                    (a - b).abs() <= 1e-5 * a.abs().max(1.0),
                    "{threads} threads, frame {frame}, column {c}: {a} vs {b}"
                );
            }
        }
    }
    // bf16 expert weights: on 1 and 2 threads the outputs stay within 0.1 % of the largest
    // f32 output of the frame (4.8e-5 where this was written: bf16 keeps 8 bits of
    // mantissa, 0.4 % per weight at most, and the errors cancel in the sums), and the
    // gating, kept f32, is exact.
    for threads in [1, 2] {
        let mut reduced =
            model.predictor_with(threads, ringside_trainer::predictor::Precision::Bf16);
        let mut worst = 0.0_f32;
        for row in 0..d.header.validation_rows.min(20) {
            let (x, g) = (
                &d.validation.x[row * dx..(row + 1) * dx],
                &d.validation.g[row * dg..(row + 1) * dg],
            );
            one.predict(x, g, &mut y1, &mut a1);
            reduced.predict(x, g, &mut y2, &mut a2);
            assert_eq!(a1, a2, "the gating stays f32");
            let scale = y1.iter().fold(0.0_f32, |m, v| m.max(v.abs())).max(1e-6);
            for (a, b) in y1.iter().zip(&y2) {
                worst = worst.max((a - b).abs() / scale);
            }
        }
        println!(
            "bf16 on {threads} thread(s): largest error {worst:.2e} of the frame's largest output"
        );
        assert!(worst > 0.0, "the weights are really rounded");
        assert!(worst < 1e-3, "{threads} threads: {worst}");
    }
    // Truncated and mismatched files are refused with a reason.
    let e = Model::from_bytes(&bytes[..bytes.len() / 2])
        .unwrap_err()
        .to_string();
    assert!(e.contains("not a safetensors file"), "{e}");
    let mut wrong = model.clone();
    wrong.header.dims.hidden += 1;
    let e = Model::from_bytes(&wrong.to_bytes().unwrap())
        .unwrap_err()
        .to_string();
    assert!(e.contains("tensor `experts.0.weight` has shape"), "{e}");
}

/// Input noise is part of the seeded stream: the same config trains the same weights twice,
/// noise changes them, and a bad noise level is refused by field name.
#[test]
fn input_noise_is_seeded_and_checked() {
    let d = dataset();
    let data = TrainingData::from_dataset(d).unwrap();
    let noisy = TrainConfig {
        epochs: 1,
        input_noise_std: 0.1,
        ..small()
    };
    let a = train(&noisy, &d.header, &data, None, |_| Flow::Continue).unwrap();
    let b = train(&noisy, &d.header, &data, None, |_| Flow::Continue).unwrap();
    assert_eq!(a.network.params, b.network.params);
    let quiet = TrainConfig {
        input_noise_std: 0.0,
        ..noisy.clone()
    };
    let c = train(&quiet, &d.header, &data, None, |_| Flow::Continue).unwrap();
    assert_ne!(a.network.params, c.network.params);
    for bad in [f32::NAN, -0.1, 11.0] {
        let e = train(
            &TrainConfig {
                input_noise_std: bad,
                ..noisy.clone()
            },
            &d.header,
            &data,
            None,
            |_| Flow::Continue,
        )
        .expect_err("refused")
        .to_string();
        assert!(
            e.contains("input_noise_std must be between 0 and 10"),
            "{e}"
        );
    }
}

/// A model file whose header cannot be right is refused at load, naming the field, instead
/// of panicking later (the hostile-input cases: step 0, a hand index out of range, normalization
/// vectors of the wrong length, a zero spread).
#[test]
fn a_model_header_that_cannot_be_right_is_refused_by_field() {
    let model = one_epoch_model();
    let refused = |edit: &dyn Fn(&mut Model)| {
        let mut m = model.clone();
        edit(&mut m);
        Model::from_bytes(&m.to_bytes().unwrap())
            .expect_err("refused")
            .to_string()
    };
    let e = refused(&|m| m.header.dataset.layout.step_frames = 0);
    assert!(
        e.contains("header field `dataset.layout`: fs (frame step) must be at least 1"),
        "{e}"
    );
    let e = refused(&|m| m.header.dataset.layout.effectors.hands = [999, 10]);
    assert!(e.contains("effector joint 999 is outside the"), "{e}");
    let e = refused(&|m| m.header.dataset.x_norm.mean.truncate(3));
    assert!(
        e.contains("header field `dataset.x_norm`: mean has 3 and std"),
        "{e}"
    );
    let e = refused(&|m| m.header.dataset.y_norm.std[5] = 0.0);
    assert!(
        e.contains("`dataset.y_norm[5]`: mean") && e.contains("std 0"),
        "{e}"
    );
    let e = refused(&|m| m.header.dataset.layout.window_frames += 3);
    assert!(
        e.contains("`dataset.x_columns`: ") && e.contains("columns, the layout gives"),
        "{e}"
    );
    let e = refused(&|m| m.header.dataset.x_columns[4].group = "nonsense".to_owned());
    assert!(
        e.contains("`dataset.x_columns[4]`:") && e.contains("`nonsense`"),
        "{e}"
    );
}

/// Rows read from the dataset's files batch by batch train to the same weights, bit for bit,
/// as the dataset loaded whole (the same rows in the same order); a non-finite cell in a file
/// stops the run naming the file, row and column.
#[test]
fn training_from_the_files_equals_training_in_memory() {
    let d = dataset();
    let dir = tempfile::tempdir().expect("a temporary folder");
    ringside_core::features::dataset::save_dataset(dir.path(), d).expect("saved");
    let config = TrainConfig {
        epochs: 2,
        input_noise_std: 0.05,
        keep_probability: 0.8,
        ..small()
    };
    let in_memory = TrainingData::from_dataset(d).unwrap();
    let a = train(&config, &d.header, &in_memory, None, |_| Flow::Continue).unwrap();
    let (header, from_files) = TrainingData::open(dir.path()).expect("opened");
    assert!(matches!(
        from_files.train,
        ringside_trainer::train::Rows::Disk(_)
    ));
    assert_eq!(header, d.header);
    let b = train(&config, &header, &from_files, None, |_| Flow::Continue).unwrap();
    assert_eq!(a.network.params, b.network.params);
    assert_eq!(
        a.header.final_validation_loss,
        b.header.final_validation_loss
    );
    let losses = |m: &Model| -> Vec<(f64, Option<f64>)> {
        m.header
            .history
            .iter()
            .map(|r| (r.train_loss, r.validation_loss))
            .collect()
    };
    assert_eq!(losses(&a), losses(&b));
    assert_eq!(losses(&a).len(), 2);

    // A NaN at row 5, column 7 of X_train.npy (header 128 bytes, f32 cells).
    let path = dir.path().join("X_train.npy");
    let mut bytes = std::fs::read(&path).unwrap();
    let cols = d.header.x_columns.len();
    let at = 128 + (5 * cols + 7) * 4;
    bytes[at..at + 4].copy_from_slice(&f32::NAN.to_le_bytes());
    std::fs::write(&path, &bytes).unwrap();
    let (_, broken) = TrainingData::open(dir.path()).expect("the shapes still hold");
    let e = train(&config, &header, &broken, None, |_| Flow::Continue)
        .expect_err("refused")
        .to_string();
    assert!(e.contains("X_train.npy: row 5, column 7 is NaN"), "{e}");
    // A file cut short is refused at open, naming it.
    std::fs::write(&path, &bytes[..bytes.len() - 4]).unwrap();
    let e = TrainingData::open(dir.path())
        .err()
        .expect("refused")
        .to_string();
    assert!(e.contains("X_train.npy") && e.contains("needs"), "{e}");
}

/// The batched predictor gives every row the bits the one-row predictor gives it, whatever
/// the batch's size, its split over cores, the weights' precision and each row's clamp.
#[test]
fn a_batched_prediction_is_each_row_alone_bit_for_bit() {
    use ringside_trainer::batch_predictor::BatchPredictor;
    use ringside_trainer::predictor::Precision;
    let d = dataset();
    let model = one_epoch_model();
    let dims = model.network.dims;
    let rows = 11;
    let x = &d.validation.x[..rows * dims.x];
    let g = &d.validation.g[..rows * dims.g];
    // Every third row clamped at 0.5 standard deviations: a setting each session has.
    let clamps: Vec<Option<f32>> = (0..rows).map(|r| (r % 3 == 0).then_some(0.5)).collect();
    for precision in [Precision::F32, Precision::Bf16] {
        let mut alone = model.predictor_with(1, precision);
        let mut expected_y = vec![0.0; rows * dims.y];
        let mut expected_a = vec![0.0; rows * dims.experts];
        for r in 0..rows {
            alone.input_clamp = clamps[r];
            alone.predict(
                &x[r * dims.x..(r + 1) * dims.x],
                &g[r * dims.g..(r + 1) * dims.g],
                &mut expected_y[r * dims.y..(r + 1) * dims.y],
                &mut expected_a[r * dims.experts..(r + 1) * dims.experts],
            );
        }
        for threads in [1, 2, 3] {
            let mut batch = BatchPredictor::new(&model, threads, precision);
            for n in [1, 2, 5, rows] {
                let mut y = vec![0.0; n * dims.y];
                let mut a = vec![0.0; n * dims.experts];
                batch.predict(
                    &x[..n * dims.x],
                    &g[..n * dims.g],
                    &clamps[..n],
                    &mut y,
                    &mut a,
                );
                let same =
                    |p: &[f32], q: &[f32]| p.iter().zip(q).all(|(a, b)| a.to_bits() == b.to_bits());
                assert!(
                    same(&y, &expected_y[..n * dims.y])
                        && same(&a, &expected_a[..n * dims.experts]),
                    "{precision:?}, {threads} threads, {n} rows"
                );
            }
        }
        // The clamp matters, so the test would see it ignored.
        alone.input_clamp = None;
        let mut free = vec![0.0; dims.y];
        let mut free_a = vec![0.0; dims.experts];
        alone.predict(&x[..dims.x], &g[..dims.g], &mut free, &mut free_a);
        assert_ne!(free, expected_y[..dims.y]);
    }
}
