//! Training from the workstation: the Train tab cuts rows from the open take, trains on a
//! background thread while the UI keeps drawing, plots the curves, writes the model, and
//! Stop keeps the model so far.

mod common;

use std::path::Path;
use std::time::{Duration, Instant};

use common::{harness, run_until, sample_copy};
use egui::accesskit::Role;
use egui_kittest::Harness;
use egui_kittest::kittest::{NodeT, Queryable};
use ringside_app::gui::app::{Persisted, RingsideApp, Tab};
use ringside_app::gui::training::{TrainInput, TrainSettings, TrainingPanel};
use ringside_trainer::model::Model;
use ringside_trainer::train::TrainConfig;

/// Polls until the run ends (at most five minutes).
fn wait(panel: &mut TrainingPanel) {
    let start = Instant::now();
    while !panel.poll() {
        assert!(
            start.elapsed() < Duration::from_mins(5),
            "training did not end"
        );
        std::thread::sleep(Duration::from_millis(20));
    }
}

#[test]
fn the_open_take_trains_into_a_model_with_its_curves() {
    let path = sample_copy("api");
    let app = RingsideApp::new(Persisted::default(), Some(path.clone()), None);
    let doc = app.doc.as_ref().expect("sample take");
    let settings = TrainSettings::default();
    let config = TrainConfig {
        epochs: 2,
        ..TrainConfig::quick()
    };
    let out = path.with_extension("model.safetensors");
    let mut panel = TrainingPanel::default();
    panel
        .start(
            TrainInput::from_document(doc, &settings),
            config,
            out.clone(),
            || {},
        )
        .unwrap();
    assert!(panel.running());
    wait(&mut panel);
    let finished = panel
        .outcome
        .as_ref()
        .unwrap()
        .as_ref()
        .expect("training succeeded")
        .clone();
    assert_eq!(finished.path, out);
    assert_eq!(finished.epochs, 2);
    assert!(!finished.stopped);
    assert!(
        (panel.progress().0 - 1.0).abs() < 1e-6,
        "a finished run shows 100 %"
    );
    let (train, validation) = panel.rows.expect("rows reported");
    println!("{train} training rows, {validation} validation rows");
    assert!(train > 1000 && validation > 100, "{train} {validation}");
    assert_eq!(panel.epochs.len(), 2);
    for e in &panel.epochs {
        assert!(e.train.is_finite() && e.validation.is_some_and(f64::is_finite));
        // Mean softmax activations of 4 experts: each in [0, 1], together 1.
        assert_eq!(e.experts.len(), 4);
        let sum: f64 = e.experts.iter().sum();
        assert!((sum - 1.0).abs() < 1e-4, "{:?}", e.experts);
    }
    // The second epoch learns something.
    assert!(panel.epochs[1].train < panel.epochs[0].train);
    let model = Model::load(&out).expect("the model file loads");
    assert_eq!(model.header.epochs, 2);
    std::fs::remove_dir_all(path.parent().unwrap()).ok();
}

/// Runs frames until training ends, as the window would while the user waits.
fn run_until_done(h: &mut Harness<'_, RingsideApp>) {
    run_until(h, Duration::from_mins(5), |h| !h.state().training.running());
    h.run_steps(2);
}

/// The finished run's outcome (the test fails if the run failed).
fn finished(h: &Harness<'_, RingsideApp>) -> ringside_app::gui::training::Finished {
    let outcome = h.state().training.outcome.as_ref().expect("an outcome");
    outcome.as_ref().expect("the run succeeded").clone()
}

fn model_epochs(path: &Path) -> usize {
    Model::load(path).expect("model loads").header.epochs
}

#[test]
fn the_train_tab_starts_shows_progress_and_stops() {
    let path = sample_copy("tab");
    let persisted = Persisted {
        tab: Tab::Train,
        ..Persisted::default()
    };
    let app = RingsideApp::new(persisted, Some(path.clone()), None);
    let mut h = harness(app, [1400.0, 1000.0]);
    h.run_steps(2);
    h.get_by_role_and_label(Role::Slider, "epochs")
        .set_value_accesskit(1.0);
    h.run_steps(2);
    assert_eq!(h.state().persisted.train.epochs, 1);
    h.get_by_label("Start training").click();
    h.run_steps(1);
    assert!(h.state().training.running());
    run_until_done(&mut h);
    let out = path.with_extension("model.safetensors");
    let outcome = finished(&h);
    assert_eq!(outcome.path, out);
    assert_eq!(model_epochs(&out), 1);
    assert!(
        h.query_by_label_contains("Done: wrote").is_some(),
        "the tab says where the model went"
    );
    assert!(h.query_by_label_contains("epoch 1: train").is_some());
    // The model just trained is the current one: Stats can run it without a visit to Drive.
    assert_eq!(h.state().persisted.drive.model.as_ref(), Some(&out));
    h.state_mut().persisted.tab = Tab::Stats;
    h.run_steps(3);
    assert!(
        h.query_by_label("take.model.safetensors").is_some(),
        "its name is shown"
    );
    assert!(
        !h.get_by_label("Run over this take")
            .accesskit_node()
            .is_disabled()
    );
    h.state_mut().persisted.tab = Tab::Train;
    h.run_steps(2);

    // A long run stopped at once still leaves a usable model.
    h.get_by_role_and_label(Role::Slider, "epochs")
        .set_value_accesskit(200.0);
    h.run_steps(2);
    h.get_by_label("Start training").click();
    h.run_steps(2);
    assert!(h.state().training.running());
    h.get_by_label("Stop (keeps the model so far)").click();
    run_until_done(&mut h);
    let outcome = finished(&h);
    assert!(outcome.stopped);
    assert!(model_epochs(&out) < 200);
    assert!(h.query_by_label_contains("the model so far").is_some());
    std::fs::remove_dir_all(path.parent().unwrap()).ok();
}

/// The sweep launcher queues every combination (2 learning rates x 1 K x 1 hidden, one
/// epoch each) one after another; each run writes its model and run record named by its
/// values, and the runs list shows them with their loss curves overlaid when ticked.
#[test]
fn the_sweep_launcher_queues_runs_and_the_runs_list_compares_them() {
    let path = sample_copy("sweep");
    let persisted = Persisted {
        tab: Tab::Train,
        ..Persisted::default()
    };
    let app = RingsideApp::new(persisted, Some(path.clone()), None);
    let mut h = harness(app, [1400.0, 1400.0]);
    h.state_mut().persisted.train.epochs = 1;
    h.state_mut().training.sweep_text =
        ["0.001, 0.002".to_owned(), "2".to_owned(), "16".to_owned()];
    h.run_steps(2);
    h.get_by_label("Sweep: queue runs over lr, K and hidden")
        .click();
    h.run_steps(2);
    h.get_by_label("Queue 2 runs (1 epochs each)").click();
    h.run_steps(1);
    let start = Instant::now();
    while h
        .state()
        .training
        .queue
        .as_ref()
        .is_none_or(|q| q.finished.len() < 2)
    {
        assert!(
            start.elapsed() < Duration::from_mins(5),
            "the sweep did not end"
        );
        assert!(
            !matches!(h.state().training.outcome, Some(Err(_))),
            "{:?}",
            h.state().training.outcome
        );
        h.run_steps(1);
        std::thread::sleep(Duration::from_millis(20));
    }
    let q = h.state().training.queue.as_ref().unwrap();
    assert_eq!(q.total, 2);
    let dir = path.parent().unwrap();
    for lr in ["0.001", "0.002"] {
        let model = dir.join(format!("take.model.lr{lr}_k2_h16.safetensors"));
        assert_eq!(model_epochs(&model), 1, "{}", model.display());
        let m = Model::load(&model).unwrap();
        assert_eq!(m.network.dims.experts, 2);
        assert!(model.with_extension("run.json").exists());
    }
    // The runs list reads the folder on a worker; both runs appear and can be drawn.
    let start = Instant::now();
    while h.state().training.runs.runs.len() < 2 {
        assert!(
            start.elapsed() < Duration::from_secs(30),
            "the runs are listed"
        );
        h.run_steps(1);
        std::thread::sleep(Duration::from_millis(50));
    }
    let runs: Vec<_> = h
        .state()
        .training
        .runs
        .runs
        .iter()
        .map(|r| r.path.clone())
        .collect();
    h.state_mut().training.runs.ticked.extend(runs);
    h.state_mut().training.runs.log_scale = true;
    h.run_steps(2);
    std::fs::remove_dir_all(dir).ok();
}
