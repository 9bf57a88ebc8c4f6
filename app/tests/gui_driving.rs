//! Driving from the workstation: a model trained in the Train tab drives the boxer live
//! from the playhead; W steps it, a click in the viewport sends a punch there, and the
//! experts' activations are kept for the plot; Record keeps the driven motion and writes it
//! as BVH beside the take.

mod common;

use std::time::{Duration, Instant};

use common::{harness, run_until, sample_copy};
use egui_kittest::kittest::Queryable;
use ringside_app::gui::app::{Persisted, RingsideApp, Tab};
use ringside_app::gui::training::{TrainInput, TrainSettings, TrainingPanel};
use ringside_trainer::train::TrainConfig;

#[test]
fn a_trained_model_drives_the_boxer_from_the_drive_tab() {
    let path = sample_copy("drive");
    let model = path.with_extension("model.safetensors");
    {
        let app = RingsideApp::new(Persisted::default(), Some(path.clone()), None);
        let mut panel = TrainingPanel::default();
        let config = TrainConfig {
            epochs: 3,
            ..TrainConfig::quick()
        };
        let input = TrainInput::from_document(app.doc.as_ref().unwrap(), &TrainSettings::default());
        panel.start(input, config, model.clone(), || {}).unwrap();
        let start = Instant::now();
        while !panel.poll() {
            assert!(start.elapsed() < Duration::from_mins(5));
            std::thread::sleep(Duration::from_millis(20));
        }
        panel.outcome.unwrap().expect("trained");
    }
    let mut persisted = Persisted {
        tab: Tab::Drive,
        ..Persisted::default()
    };
    persisted.drive.model = Some(model);
    let app = RingsideApp::new(persisted, Some(path.clone()), None);
    let mut h = harness(app, [1400.0, 1000.0]);
    h.run_steps(2);
    h.get_by_label("Drive from the playhead").click();
    h.run_steps(2);
    assert!(h.state().driving.is_some());
    let origin = |h: &egui_kittest::Harness<'_, RingsideApp>| {
        h.state().driving.as_ref().unwrap().view().local.origin
    };
    // Let the controller start, then hold W for a second and a half.
    let wait_frames = |h: &mut egui_kittest::Harness<'_, RingsideApp>, frames: usize| {
        let start = Instant::now();
        while h.state().driving.as_ref().unwrap().view().frames < frames {
            assert!(
                start.elapsed() < Duration::from_mins(1),
                "the controller runs"
            );
            h.run_steps(1);
            std::thread::sleep(Duration::from_millis(10));
        }
    };
    wait_frames(&mut h, 5);
    let before = origin(&h);
    h.key_down(egui::Key::W);
    let frames_before = h.state().driving.as_ref().unwrap().view().frames;
    wait_frames(&mut h, frames_before + 90);
    h.key_up(egui::Key::W);
    let view = h.state().driving.as_ref().unwrap().view();
    assert!(view.error.is_none(), "{:?}", view.error);
    assert!(view.positions.iter().all(|p| p.is_finite()));
    let moved = view.local.origin - before;
    println!(
        "{} frames driven at {:.2} ms each; W for 90 frames moved the root {moved}",
        view.frames,
        view.step_us / 1000.0
    );
    // W steps away from the camera: a 3-epoch model got 0.50 m of the 1.2 m asked.
    let camera = h.state().persisted.camera;
    let eye = camera.eye();
    let forward = glam::Vec3::new(camera.target[0] - eye.x, 0.0, camera.target[2] - eye.z);
    assert!(
        moved.length() > 0.2 && moved.dot(forward.normalize()) > 0.7 * moved.length(),
        "the boxer steps forward: {moved}, camera forward {forward}"
    );
    let k = view.alpha.back().map_or(0, Vec::len);
    assert_eq!(k, 4);
    assert!(view.alpha.len() >= 90);

    // A click in the viewport asks for a left punch there.
    let centre = egui::pos2(860.0, 380.0);
    h.event(egui::Event::PointerMoved(centre));
    h.event(egui::Event::PointerButton {
        pos: centre,
        button: egui::PointerButton::Primary,
        pressed: true,
        modifiers: egui::Modifiers::NONE,
    });
    h.event(egui::Event::PointerButton {
        pos: centre,
        button: egui::PointerButton::Primary,
        pressed: false,
        modifiers: egui::Modifiers::NONE,
    });
    let start = Instant::now();
    let mut seen = None;
    while seen.is_none() && start.elapsed() < Duration::from_secs(20) {
        h.run_steps(1);
        seen = h.state().driving.as_ref().unwrap().view().targets[0];
        std::thread::sleep(Duration::from_millis(5));
    }
    let target = seen.expect("the click started a left punch");
    println!("punch target {target}");
    assert!((target.y - h.state().persisted.drive.target_height_m).abs() < 1e-3);

    // The click's punch ends before the recording starts, so the recording holds J's alone.
    let start = Instant::now();
    while h.state().driving.as_ref().unwrap().view().targets[0].is_some()
        && start.elapsed() < Duration::from_secs(20)
    {
        h.run_steps(1);
        std::thread::sleep(Duration::from_millis(5));
    }

    // Record a second and a half of driving, stepping forward (W) and punching left (J);
    // Stop writes it beside the take as BVH on its skeleton, with a take file of what was
    // asked.
    h.get_by_label("Record").click();
    h.run_steps(1);
    let frames_before = h.state().driving.as_ref().unwrap().view().frames;
    h.key_down(egui::Key::W);
    wait_frames(&mut h, frames_before + 10);
    h.key_press(egui::Key::J);
    let start = Instant::now();
    let mut asked = None;
    while asked.is_none() && start.elapsed() < Duration::from_secs(20) {
        h.run_steps(1);
        asked = h.state().driving.as_ref().unwrap().view().targets[0];
        std::thread::sleep(Duration::from_millis(5));
    }
    let asked = asked.expect("J started a left punch");
    wait_frames(&mut h, frames_before + 90);
    h.key_up(egui::Key::W);
    h.get_by_label_contains("Stop recording").click();
    h.run_steps(2);
    let recording = path.with_file_name("take.drive-001.bvh");
    let (clip, _) = ringside_core::io::bvh_read::parse_bvh(
        &std::fs::read(&recording).expect("the recording is written"),
    )
    .expect("the recording reads back")
    .to_clip();
    let doc_joints = h.state().doc.as_ref().unwrap().capture.clip.joint_count();
    println!(
        "recorded {} frames on {} joints",
        clip.frame_count(),
        clip.joint_count()
    );
    assert_eq!(clip.joint_count(), doc_joints);
    assert!(clip.frame_count() >= 60, "{} frames", clip.frame_count());
    assert!(
        h.state()
            .messages
            .iter()
            .any(|m| m.contains("take.drive-001.bvh"))
    );
    // The recording opens as a take: its fingerprint matches, and its labels are what was
    // asked: the left punch at its target, and the steps taken while W was held.
    let opened =
        ringside_core::io::take::open_take(&recording, &ringside_core::LoadOptions::default())
            .expect("the recorded take opens");
    assert!(opened.notices.is_empty(), "{:?}", opened.notices);
    let labels = &opened.take.labels;
    println!(
        "asked labels: {:?}",
        labels
            .iter()
            .map(|l| (l.track, l.start, l.end))
            .collect::<Vec<_>>()
    );
    assert!(
        labels
            .iter()
            .all(|l| l.origin == ringside_core::annotate::Origin::Requested)
    );
    let punch = labels
        .iter()
        .find(|l| l.track == ringside_core::annotate::Track::LeftPunch)
        .expect("the left punch is labelled");
    let target = punch.target_world.expect("with its target");
    assert!(
        (glam::Vec3::from_array(target) - asked).length() < 1e-4,
        "labelled at {target:?}, asked at {asked}"
    );
    assert!(punch.start <= punch.apex && punch.apex <= punch.end && punch.end < clip.frame_count());
    let steps = labels.iter().filter(|l| !l.track.is_punch()).count();
    assert!(steps >= 1, "the steps taken while W was held are labelled");

    h.get_by_label("Stop driving").click();
    h.run_steps(2);
    assert!(h.state().driving.is_none());

    // The Stats tab runs the model over the take: one activation per expert for every
    // frame with a row, drawn under the timeline, the class table, and the CSV export.
    h.state_mut().persisted.tab = Tab::Stats;
    h.run_steps(2);
    let timeline_before = h.state().timeline.rect.expect("drawn").height();
    // Through accesskit: the button may sit below the fold of the side panel.
    h.get_by_label("Run over this take").click_accesskit();
    run_until(&mut h, Duration::from_mins(1), |h| {
        h.state().experts.result.is_some()
    });
    h.run_steps(2);
    let frames = h.state().doc.as_ref().unwrap().frame_count();
    let r = h.state().experts.result.as_ref().unwrap();
    let rows = r.trace.frames.len();
    println!("experts over {rows} of {frames} frames");
    assert!(rows > frames - 200 && rows <= frames, "{rows} of {frames}");
    assert!(
        r.trace
            .alpha
            .iter()
            .all(|a| a.len() == 4 && (a.iter().sum::<f32>() - 1.0).abs() < 1e-4)
    );
    assert_eq!(r.means.mean.len(), 4);
    assert!(
        h.state().timeline.rect.unwrap().height() > timeline_before + 40.0,
        "the strip is drawn under the tracks"
    );
    h.get_by_label("Export CSV...").click_accesskit();
    h.run_steps(2);
    h.get_by_label("Save").click();
    h.run_steps(2);
    let csv = std::fs::read_to_string(path.with_extension("gating.csv")).expect("the CSV");
    assert_eq!(
        csv.lines().count(),
        rows + 1,
        "a header and a line per frame"
    );

    // The Evaluate tab runs the protocols from the playhead on a worker, shows them, and
    // saves them beside the model.
    h.state_mut().persisted.tab = Tab::Evaluate;
    h.state_mut().evaluation.grid = 2;
    h.state_mut().evaluation.max_punches = 4;
    // A 6-second soak (360 frames), whose verdict the tab shows as the report gives it.
    h.state_mut().evaluation.soak_minutes = 0.1;
    h.run_steps(2);
    h.get_by_label("Evaluate from the playhead").click();
    run_until(&mut h, Duration::from_mins(2), |h| {
        h.state().evaluation.outcome.is_some()
    });
    h.run_steps(3);
    let o = h.state().evaluation.outcome.as_ref().unwrap();
    let e = &o.evaluation;
    println!(
        "evaluated: dataset PA {:.1} %, uniform PA {:.1} %, stepping {:.2} / {:.2} m",
        e.dataset_score.all.accuracy_percent,
        e.grid_score.all.accuracy_percent,
        e.steps[0].progress_m,
        e.steps[1].progress_m
    );
    assert_eq!(e.dataset_punches.len(), 4);
    assert_eq!(e.grid_punches.len(), 16, "2 x 2 x 2 per hand");
    assert!(e.steps.iter().all(|s| s.path_m.len() == 300));
    let saved = o.saved.as_ref().expect("saved").clone();
    let back: ringside_trainer::evaluate::Evaluation =
        serde_json::from_slice(&std::fs::read(&saved).expect("the JSON")).expect("parses");
    assert_eq!(back.grid_punches.len(), 16);
    assert!(
        (back.dataset_score.all.accuracy_percent - e.dataset_score.all.accuracy_percent).abs()
            < 1e-9
    );
    h.get_by_label("left hand");
    let soak = e.soak.as_ref().expect("the soak ran");
    assert_eq!(soak.frames, 360);
    let failures = soak.failures();
    let verdict = if failures.is_empty() {
        "the soak meets its goals".to_owned()
    } else {
        format!("the soak misses: {}", failures.join("; "))
    };
    h.get_by_label(&verdict);
    std::fs::remove_dir_all(path.parent().unwrap()).ok();
}
