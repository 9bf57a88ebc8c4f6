//! The live controller: its memory, read through the training-row builder, gives the
//! exported inputs; a model trained on a synthesized take steps where it is asked and
//! reaches towards punch targets, frame after frame, without blowing up.

use std::sync::{Arc, OnceLock};

use glam::Vec3;
use ringside_core::annotate::Track;
use ringside_core::cleanup::contacts::ContactTrack;
use ringside_core::features::dataset::{
    Dataset, DatasetParams, EdgeMode, RecordedTake, build_dataset, layout_for, mirror_pairs,
};
use ringside_core::features::{FrameSource, RowBuilder};
use ringside_trainer::closed_loop::{CheckPart, ClosedLoopCheck, between_epochs};
use ringside_trainer::controller::{ControlInput, ControlSettings, Controller, ControllerState};
use ringside_trainer::evaluate::{EvalSettings, TrialStart, evaluate, punch_score};
use ringside_trainer::model::Model;
use ringside_trainer::model::RunRecord;
use ringside_trainer::recovery::RecoveryPoses;
use ringside_trainer::train::{Event, Flow, Keep, TrainConfig, TrainingData, train, train_with};

struct Fixture {
    /// The synthesized take itself (clip, roles) and its labels.
    synth: ringside_core::synth::SynthTake,
    labels: Vec<ringside_core::annotate::Label>,
    take: RecordedTake,
    /// Its contacts (resting heights for the skating measure).
    contacts: ContactTrack,
    /// Its punch targets, character-local: (hand, target).
    targets: Vec<(usize, Vec3)>,
    dataset: Dataset,
    model: Model,
    /// Parent of every joint.
    parents: Vec<Option<usize>>,
}

/// Two minutes of synthesized sparring, its rows (w 14, fs 3) and a quick model on them.
fn fixture() -> &'static Fixture {
    static F: OnceLock<Fixture> = OnceLock::new();
    F.get_or_init(|| {
        let ringside_tests::AnnotatedTake {
            synth,
            contacts,
            labels,
        } = ringside_tests::annotated_take(2.0, 11);
        let take = RecordedTake::new(
            "synth",
            &synth.clean,
            &synth.roles,
            &contacts,
            &labels,
            EdgeMode::Skip,
        )
        .expect("recorded");
        let params = DatasetParams::default();
        let layout = layout_for(&synth.clean, &synth.roles, &params).expect("layout");
        let pairs = mirror_pairs(&synth.clean, &synth.roles);
        let dataset =
            build_dataset(&layout, &[(take.clone(), None)], Some(&pairs), &params).expect("rows");
        let data = TrainingData::from_dataset(&dataset).expect("normalized");
        let config = TrainConfig {
            epochs: 10,
            ..TrainConfig::quick()
        };
        let model =
            train(&config, &dataset.header, &data, None, |_| Flow::Continue).expect("trained");
        let targets = labels
            .iter()
            .filter(|l| l.track.is_punch())
            .filter_map(|l| {
                l.target_local
                    .map(|t| (usize::from(l.track == Track::RightPunch), Vec3::from(t)))
            })
            .collect();
        let parents = synth.clean.skeleton.parents();
        Fixture {
            synth,
            labels,
            take,
            contacts,
            targets,
            dataset,
            model,
            parents,
        }
    })
}

#[test]
fn the_controllers_memory_gives_the_exported_inputs() {
    let f = fixture();
    let layout = &f.dataset.header.layout;
    let builder = RowBuilder::new(layout.clone());
    let (dx, dg, _) = builder.dims();
    let frames = f.take.row_frames(layout);
    let (mut x, mut g) = (Vec::new(), Vec::new());
    let mut worst = 0.0_f32;
    let mut checked = 0;
    for (row, frame) in frames.enumerate().step_by(97) {
        if row >= f.dataset.header.train_rows {
            break;
        }
        let state = ControllerState::from_recording(&f.take, layout, frame);
        state.inputs(&builder, &mut x, &mut g);
        for (ours, theirs) in x.iter().zip(&f.dataset.train.x[row * dx..(row + 1) * dx]) {
            worst = worst.max((ours - theirs).abs());
        }
        for (ours, theirs) in g.iter().zip(&f.dataset.train.g[row * dg..(row + 1) * dg]) {
            worst = worst.max((ours - theirs).abs());
        }
        assert_eq!((x.len(), g.len()), (dx, dg));
        checked += 1;
    }
    println!("{checked} frames: worst input difference {worst:e}");
    // Facing goes through yaw and back: float rounding only.
    assert!(worst < 1e-4, "{worst}");
    assert!(checked > 50);
}

/// Bone lengths of a pose.
fn bones(parents: &[Option<usize>], positions: &[Vec3]) -> Vec<f32> {
    parents
        .iter()
        .enumerate()
        .filter_map(|(j, p)| p.map(|p| (positions[j] - positions[p]).length()))
        .collect()
}

/// Runs the controller from a recorded frame for `frames` frames with a fixed request;
/// returns the root positions and the worst bone length error of any frame, metres.
fn drive(velocity: Vec3, frames: usize) -> (Vec<Vec3>, f32) {
    let f = fixture();
    let layout = &f.dataset.header.layout;
    let start = f.take.row_frames(layout).start + 200;
    let state = ControllerState::from_recording(&f.take, layout, start);
    let rest = bones(&f.parents, &state.past[0].positions);
    let mut c = Controller::new(&f.model, state, &f.parents, 1).expect("controller");
    let input = ControlInput {
        velocity,
        punch: None,
        facing: None,
    };
    let mut worst = 0.0_f32;
    let path = (0..frames)
        .map(|_| {
            c.step(&input);
            let pose = c.pose();
            assert!(
                pose.positions.iter().all(|p| p.is_finite()),
                "frame {}: {:?}",
                c.state.frame,
                pose.positions
            );
            for (a, b) in bones(&f.parents, &pose.positions).iter().zip(&rest) {
                worst = worst.max((a - b).abs());
            }
            pose.local.origin
        })
        .collect();
    // A working model never needs the divergence guard.
    assert_eq!(c.guard_report.events, 0, "{:?}", c.guard_report);
    (path, worst)
}

#[test]
fn the_boxer_steps_the_asked_way_on_its_own_skeleton() {
    // Asked 1 m/s for 5 s, a quick 10-epoch model on two minutes steps the asked way:
    // measured +4.52 m forward and -2.72 m backward (of 5 m; +4.37 and -1.88 with the
    // stepping blend's earlier tau of 0.5). Its poses stay on the skeleton.
    let (forward, bones_forward) = drive(Vec3::Z, 300);
    let (backward, bones_backward) = drive(Vec3::NEG_Z, 300);
    let gone = |p: &[Vec3]| p[p.len() - 1] - p[0];
    let (ahead, behind) = (gone(&forward), gone(&backward));
    println!(
        "asked +-1 m/s along Z for 5 s: moved {ahead} and {behind}; bones off by up to {:.2e} m",
        bones_forward.max(bones_backward)
    );
    assert!(ahead.z > 2.0 && behind.z < -1.0, "{ahead} {behind}");
    assert!(bones_forward.max(bones_backward) < 1e-4);
}

#[test]
fn punches_reach_out_end_and_refuse_a_second_request_meanwhile() {
    let f = fixture();
    let layout = &f.dataset.header.layout;
    let start = f.take.row_frames(layout).start + 400;
    let state = ControllerState::from_recording(&f.take, layout, start);
    let mut c = Controller::new(&f.model, state, &f.parents, 2).expect("controller");
    let right = layout.effectors.hands[1];
    let lf = c.state.current;
    // Straight ahead at head height, 0.55 m in front of the hips.
    let target = lf.point_to_world(Vec3::new(0.0, 1.55, 0.55));
    let before = (f.take.joint_position(start - 1, right) - target).length();
    c.step(&ControlInput {
        velocity: Vec3::ZERO,
        punch: Some((1, target)),
        facing: None,
    });
    assert_eq!(c.punch_target(1), Some(target));
    // A second request while it runs is refused.
    c.step(&ControlInput {
        velocity: Vec3::ZERO,
        punch: Some((1, target + Vec3::X)),
        facing: None,
    });
    assert_eq!(c.punch_target(1), Some(target));
    let mut closest = f32::INFINITY;
    let mut frames = 2;
    while c.punching(1) && frames < 100 {
        closest = closest.min((c.pose().positions[right] - target).length());
        let sum: f32 = c.alpha.iter().sum();
        assert!((sum - 1.0).abs() < 1e-4, "{:?}", c.alpha);
        c.step(&ControlInput::default());
        frames += 1;
    }
    println!(
        "right wrist {before:.3} m from the target, closest {closest:.3} m, the punch ended after {frames} frames"
    );
    // A hit by the thesis' measure (within 0.10 m): measured 0.078 m from 0.317 m, ending
    // when the wrist turned back (22 frames).
    assert!(closest < 0.10, "{closest} {before}");
    assert!(!c.punching(1) && frames < c.settings.punch_frames);

    // A target out of reach ends the punch at the time limit.
    let far = lf.point_to_world(Vec3::new(0.0, 1.5, 8.0));
    c.step(&ControlInput {
        velocity: Vec3::ZERO,
        punch: Some((0, far)),
        facing: None,
    });
    let mut frames = 1;
    while c.punching(0) {
        c.step(&ControlInput::default());
        frames += 1;
        assert!(frames <= 100);
    }
    println!("a punch at a target 8 m away ended after {frames} frames");
    assert!((c.settings.min_punch_frames..=c.settings.punch_frames).contains(&frames));
}

/// A punch at a target beyond the arm's reach steps in towards it (the default), and
/// without the step-in the boxer stands and falls short: the root's travel and the wrist's
/// closest approach, each way, from the same start.
#[test]
fn a_punch_beyond_reach_steps_in() {
    let f = fixture();
    let layout = &f.dataset.header.layout;
    let start = f.take.row_frames(layout).start + 400;
    let right = layout.effectors.hands[1];
    let drive = |reach_step_m_s: f32| {
        let state = ControllerState::from_recording(&f.take, layout, start);
        let mut c = Controller::new(&f.model, state, &f.parents, 2).expect("controller");
        c.settings.reach_step_m_s = reach_step_m_s;
        let lf = c.state.current;
        // Straight ahead at head height, 0.95 m in front of the hips: a step beyond reach.
        let target = lf.point_to_world(Vec3::new(-0.1, 1.5, 0.95));
        c.step(&ControlInput {
            velocity: Vec3::ZERO,
            punch: Some((1, target)),
            facing: None,
        });
        let mut closest = f32::INFINITY;
        let mut frames = 1;
        while c.punching(1) {
            closest = closest.min((c.pose().positions[right] - target).length());
            c.step(&ControlInput::default());
            frames += 1;
            assert!(frames <= 100);
        }
        let travel = (c.state.current.origin - lf.origin).length();
        (closest, travel)
    };
    let (still, still_travel) = drive(0.0);
    let (stepped, stepped_travel) = drive(ControlSettings::default().reach_step_m_s);
    println!(
        "standing: closest {still:.3} m, root moved {still_travel:.3} m; stepping in: closest {stepped:.3} m, root moved {stepped_travel:.3} m"
    );
    // The tests' quick model: 0.441 m short standing (the root 2 cm off), 0.157 m stepping
    // in (the root 0.54 m on).
    assert!(
        stepped_travel > still_travel + 0.05,
        "{stepped_travel} {still_travel}"
    );
    assert!(stepped < still - 0.03, "{stepped} {still}");
}

#[test]
fn the_thesis_protocols_run_through_the_controller() {
    let f = fixture();
    let layout = &f.dataset.header.layout;
    let start = f.take.row_frames(layout).start + 200;
    let state = ControllerState::from_recording(&f.take, layout, start);
    let settings = EvalSettings::default();
    let e = evaluate(
        &f.model,
        &TrialStart {
            state: &state,
            parents: &f.parents,
            recovery: None,
        },
        &f.targets,
        &f.contacts,
        &settings,
    )
    .expect("evaluation");
    println!(
        "{} dataset punches: PA {:.1} %, PE {:?} cm (hits {:?}); uniform: PA {:.1} %, PE {:?} cm (hits {:?}); closed-loop score {:.1}",
        e.dataset_punches.len(),
        e.dataset_score.all.accuracy_percent,
        e.dataset_score.all.error_cm,
        e.dataset_score.all.hit_error_cm,
        e.grid_score.all.accuracy_percent,
        e.grid_score.all.error_cm,
        e.grid_score.all.hit_error_cm,
        e.closed_loop_score()
    );
    for s in &e.steps {
        println!(
            "stepping {:+}: SPE {:.2} cm, FSE {:.3} cm, progress {:.3} m",
            s.direction, s.spe_cm, s.fse_cm, s.progress_m
        );
    }
    assert_eq!(e.dataset_punches.len(), f.targets.len());
    assert!(f.targets.len() > 30);
    // 4 x 4 x 4 uniform targets per hand.
    assert_eq!(e.grid_punches.len(), 128);
    assert_eq!(
        (e.grid_score.left.punches, e.grid_score.right.punches),
        (64, 64)
    );
    // The scores are those of the trials' closest approaches.
    let closest: Vec<f32> = e.grid_punches.iter().map(|t| t.closest_m).collect();
    assert_eq!(
        e.grid_score.all,
        punch_score(&closest, settings.p_threshold_m)
    );
    let left: Vec<f32> = e
        .grid_punches
        .iter()
        .filter(|t| t.hand == 0)
        .map(|t| t.closest_m)
        .collect();
    assert_eq!(
        e.grid_score.left,
        punch_score(&left, settings.p_threshold_m)
    );
    // This model never needs the divergence guard.
    assert!(e.diverged_trials().is_empty(), "{:?}", e.diverged_trials());
    assert!(e.non_finite_figures().is_empty());
    assert!(
        e.grid_punches
            .iter()
            .all(|t| t.frames <= settings.step_frames && t.closest_m.is_finite())
    );
    // Stepping: two trials; the goal runs 2.5 m at 0.5 m/s for 5 s, so a boxer standing
    // still scores an SPE of 125 cm (the goal's mean distance). This quick model gets 2.6 m
    // forward and 1.3 m backward: SPE 77 and 62 cm.
    assert_eq!(e.steps.len(), 2);
    for s in &e.steps {
        assert!(
            s.spe_cm.is_finite() && s.spe_cm > 0.0 && s.spe_cm < 125.0,
            "{s:?}"
        );
        assert!(s.fse_cm.is_finite() && s.fse_cm >= 0.0);
        assert!(s.progress_m > 0.5, "{s:?}");
    }
}

/// The fixture's model with every weight scaled: its predictions leave the body behind
/// (or overflow) from the first frame.
fn diverging(scale: f32) -> Model {
    let mut m = fixture().model.clone();
    for p in &mut m.network.params {
        p.mapv_inplace(|w| w * scale);
    }
    m
}

#[test]
fn a_diverging_model_never_puts_nan_or_a_stretched_bone_into_the_pose() {
    let f = fixture();
    let layout = &f.dataset.header.layout;
    let start = f.take.row_frames(layout).start + 200;
    for scale in [30.0, 1e30] {
        let model = diverging(scale);
        let state = ControllerState::from_recording(&f.take, layout, start);
        let rest = bones(&f.parents, &state.past[state.past.len() - 1].positions);
        let origin = state.current.origin;
        let mut c = Controller::new(&model, state, &f.parents, 1).expect("controller");
        for frame in 0..120 {
            c.step(&ControlInput {
                velocity: Vec3::Z,
                punch: (frame == 10).then(|| (1, origin + Vec3::new(0.0, 1.5, 0.5))),
                facing: None,
            });
            let pose = c.pose();
            assert!(
                pose.positions.iter().all(|p| p.is_finite()) && pose.local.origin.is_finite(),
                "scale {scale}, frame {frame}"
            );
            assert!(c.alpha.iter().all(|a| a.is_finite()));
            for (a, b) in bones(&f.parents, &pose.positions).iter().zip(&rest) {
                assert!((a - b).abs() < 1e-4, "scale {scale}: bone {a} vs {b}");
            }
        }
        let report = c.guard_report;
        println!(
            "weights x{scale:e}: {} of 120 frames refused, first {:?}",
            report.events, report.first
        );
        // Every frame of this model is refused (its first at the start frame), and the
        // boxer coasts: at most the start's root speed times 2 s away.
        assert_eq!(report.events, 120);
        assert_eq!(report.first.map(|f| f.0), Some(start));
        assert!((c.pose().local.origin - origin).length() < 2.0 * 3.0);
    }
    // The protocols say which trials hit the guard, and the closed-loop score ranks the
    // model behind any that did not.
    let model = diverging(30.0);
    let state = ControllerState::from_recording(&f.take, layout, start);
    let settings = EvalSettings {
        grid: 1,
        max_dataset_punches: Some(3),
        step_frames: 30,
        soak_frames: 200,
        random_per_hand: 0,
        ..EvalSettings::default()
    };
    let e = evaluate(
        &model,
        &TrialStart {
            state: &state,
            parents: &f.parents,
            recovery: None,
        },
        &f.targets,
        &f.contacts,
        &settings,
    )
    .expect("evaluation");
    let names: Vec<String> = e.diverged_trials().into_iter().map(|t| t.0).collect();
    println!("diverged trials: {names:?}");
    // 3 dataset punches, 2 uniform and 2 at the fixed volume (one per hand), 2 stepping
    // trials, the soak.
    assert_eq!(names.len(), 10, "{names:?}");
    // Without recorded poses none of them recovered, so each fell apart.
    assert_eq!(e.unrecovered_trials().len(), 10);
    assert!(names.contains(&"stepping forward".to_owned()) && names.contains(&"soak".to_owned()));
    assert!(e.non_finite_figures().is_empty());
    assert!(e.closed_loop_score() >= 800.0, "{}", e.closed_loop_score());
    let soak = e.soak.expect("soak");
    assert_eq!(soak.guard.events, 200);
    assert!(soak.worst_bone_error_m < 1e-4);
}

#[test]
fn a_short_soak_of_the_quick_model_keeps_its_invariants() {
    let f = fixture();
    let layout = &f.dataset.header.layout;
    let start = f.take.row_frames(layout).start + 200;
    let state = ControllerState::from_recording(&f.take, layout, start);
    let frames = 1200;
    let settings = EvalSettings {
        soak_frames: frames,
        soak_seed: 7,
        ..EvalSettings::default()
    };
    let s = ringside_trainer::soak::soak(
        &f.model,
        &TrialStart {
            state: &state,
            parents: &f.parents,
            recovery: None,
        },
        &f.targets,
        &f.contacts,
        &settings,
    )
    .expect("soak");
    println!("{s:?}");
    assert_eq!(s.frames, frames);
    // 20 s less the 2 quiet seconds, in segments of 20-90 frames: 12 to 54 segments, most
    // of them commands.
    assert!((5..=54).contains(&s.commands), "{}", s.commands);
    assert_eq!(s.guard.events, 0);
    // Bones are put back on the skeleton every frame (float rounding only).
    assert!(s.worst_bone_error_m < 1e-4, "{}", s.worst_bone_error_m);
    // The foot lock stands planted feet on the take's floor and keeps free ones above it:
    // a foot within 3 cm of the floor in 98.3 % of frames on the machine this was written
    // on (the margin is for other CPUs' rounding).
    assert!(s.feet_on_floor_share >= 0.9, "{}", s.feet_on_floor_share);
    assert!(s.pelvis_height_m[0] <= s.start_pelvis_height_m + 0.2);
    assert!(s.pelvis_height_m[0] <= s.pelvis_height_m[1]);
    // Seconds are frames / 60.
    assert!(s.longest_pinned_expert_s <= frames as f32 / 60.0 + 1e-3);
    if let Some(t) = s.settle_s {
        assert!((0.0..=2.0).contains(&t), "{t}");
    }
    // A 20-second soak has no settle break: one settle, at the end.
    assert_eq!(s.settles_s, vec![s.settle_s]);
    // The closest approach to guard comes after the last command, within the soak's 20
    // seconds; the three joints farthest from the guard there are named, farthest first,
    // and the farthest is at least the mean over all joints.
    let (closest, after) = s
        .closest_to_guard
        .expect("quiet frames after the last command");
    assert!(after > 0.0 && after <= 20.0, "{after}");
    assert!(closest >= 0.0 && closest.is_finite());
    let far = &s.farthest_from_guard;
    assert_eq!(far.len(), ringside_trainer::soak::FARTHEST_JOINTS);
    assert!(
        far.iter()
            .all(|(name, _)| layout.joint_names.contains(name))
    );
    assert!(far.windows(2).all(|w| w[0].1 >= w[1].1), "{far:?}");
    assert!(far[0].1 >= closest - 1e-6, "{far:?} against {closest}");
}

/// Training with a closed-loop check every epoch keeps the weights of the best check: the
/// model equals a run stopped at that epoch, and its record names the epoch and the rule.
#[test]
fn keep_best_keeps_the_best_closed_loop_epoch() {
    let f = fixture();
    let layout = &f.dataset.header.layout;
    let take = ringside_core::features::dataset::LabelledClip {
        name: "synth",
        clip: &f.synth.clean,
        roles: &f.synth.roles,
        contacts: &f.contacts,
        labels: &f.labels,
        fingerprint: None,
    };
    let check = ClosedLoopCheck::from_take(
        &take,
        layout,
        CheckPart::HeldOut { fraction: 0.1 },
        between_epochs(),
    )
    .expect("check");
    let data = TrainingData::from_dataset(&f.dataset).expect("normalized");
    let config = TrainConfig {
        epochs: 6,
        closed_loop_every: 1,
        keep: Keep::Best,
        ..TrainConfig::quick()
    };
    let mut seen = Vec::new();
    let best = train_with(&config, &f.dataset.header, &data, None, Some(&check), |e| {
        if let Event::ClosedLoop(s) = e {
            seen.push(*s);
        }
        Flow::Continue
    })
    .expect("trained");
    let scores: Vec<(usize, f64)> = seen.iter().map(|s| (s.epoch, s.score)).collect();
    println!("closed-loop scores by epoch: {scores:?}");
    assert_eq!(
        seen.len(),
        6,
        "one check per epoch (the last is not run twice)"
    );
    let (best_epoch, best_score) = scores
        .iter()
        .copied()
        .fold((0, f64::INFINITY), |b, s| if s.1 < b.1 { s } else { b });
    let kept = best.header.kept.clone().expect("kept");
    assert_eq!(
        (kept.epoch, kept.rule.as_str()),
        (best_epoch, "best closed-loop score")
    );
    assert_eq!(kept.score, Some(best_score));
    assert_eq!(best.header.epochs, 6);
    assert_eq!(best.header.history.len(), 6);
    assert!(best.header.history.iter().all(|r| r.closed_loop.is_some()));
    // The run record says the same, through a file.
    let dir = ringside_tests::temp_folder("keep");
    let model_path = dir.join("m.safetensors");
    best.save(&model_path).unwrap();
    let record_path = RunRecord::of(&best.header)
        .save_beside(&model_path)
        .unwrap();
    let record: RunRecord = serde_json::from_slice(&std::fs::read(&record_path).unwrap()).unwrap();
    assert_eq!(record.kept.as_ref().map(|k| k.epoch), Some(best_epoch));
    let loaded = ringside_trainer::model::Model::load(&model_path).unwrap();
    // The same run stopped at the best epoch has the same weights.
    let until_best = TrainConfig {
        epochs: best_epoch,
        keep: Keep::Last,
        ..config
    };
    let reference = train(&until_best, &f.dataset.header, &data, None, |_| {
        Flow::Continue
    })
    .unwrap();
    assert_eq!(loaded.network.params, reference.network.params);
    std::fs::remove_dir_all(dir).ok();
}

/// With the long soak on, the kept weights are driven once more with each candidate (the full
/// punch pull, the stronger pose update and speed correction, both, with the path term),
/// reported fewest missed stepping goals first, then best score; the model carries the first
/// that beats the check's own settings so and
/// misses no soak goal the kept weights met as its own settings, only that one, and they
/// survive a save.
#[test]
fn the_kept_weights_take_other_controller_settings_only_when_they_do_better() {
    use ringside_trainer::control_settings::ControlSettings;
    let f = fixture();
    let take = ringside_core::features::dataset::LabelledClip {
        name: "synth",
        clip: &f.synth.clean,
        roles: &f.synth.roles,
        contacts: &f.contacts,
        labels: &f.labels,
        fingerprint: None,
    };
    let check = ClosedLoopCheck::from_take(
        &take,
        &f.dataset.header.layout,
        CheckPart::HeldOut { fraction: 0.1 },
        between_epochs(),
    )
    .expect("check");
    let data = TrainingData::from_dataset(&f.dataset).expect("normalized");
    let config = TrainConfig {
        epochs: 3,
        closed_loop_every: 1,
        keep: Keep::Best,
        final_soak_frames: 1200,
        ..TrainConfig::quick()
    };
    let (mut tried, mut soaked) = (Vec::new(), Vec::new());
    let model = train_with(&config, &f.dataset.header, &data, None, Some(&check), |e| {
        match e {
            Event::ControlTried(t) => tried.push(t.clone()),
            Event::FinalSoak { epoch, report, .. } => soaked.push((*epoch, report.missed())),
            _ => {}
        }
        Flow::Continue
    })
    .expect("trained");
    // The goals the kept weights' own soak missed (none when an epoch passed).
    let kept_epoch = model.header.kept.as_ref().expect("kept").epoch;
    let kept_missed: Vec<_> = soaked
        .iter()
        .find(|(e, _)| *e == kept_epoch)
        .expect("the kept epoch was soaked")
        .1
        .iter()
        .map(|(g, _)| *g)
        .collect();
    let candidates = ringside_trainer::train::control_candidates(&ControlSettings::default());
    assert_eq!(
        tried.len(),
        7,
        "seven candidates besides the check's own settings"
    );
    for t in &tried {
        println!("{}", t.line());
        assert!(candidates.contains(&t.settings), "{:?}", t.settings);
        assert_eq!(
            Some(t.base.score),
            model.header.kept.as_ref().and_then(|k| k.score)
        );
        // The worst trial's share and network feet are part of the figures.
        let [lo, hi] = t.scores.step_share_range.expect("stepping trials ran");
        assert!(lo <= t.scores.step_progress && t.scores.step_progress <= hi);
        assert!(t.scores.network_fse_cm.is_some_and(f64::is_finite));
    }
    assert!((candidates[0].punch_strength - 4.0).abs() < 1e-6);
    assert!((candidates[1].velocity_blend - 0.7).abs() < 1e-6);
    assert!((candidates[1].speed_feedback - 1.5).abs() < 1e-6);
    assert_eq!(candidates[1].path_feedback, 0.0);
    assert!((candidates[4].path_feedback - 0.5).abs() < 1e-6);
    assert!((candidates[4].punch_strength - 4.0).abs() < 1e-6);
    assert!((candidates[6].velocity_blend - 0.85).abs() < 1e-6);
    assert!((candidates[6].path_feedback - 1.0).abs() < 1e-6);
    // Fewest missed stepping goals first, then best score.
    assert!(tried.windows(2).all(|w| {
        let (a, b) = (w[0].scores.rank(), w[1].scores.rank());
        a.0 < b.0 || (a.0 == b.0 && a.1 <= b.1)
    }));
    // Soaked only when it beat the check's own settings and none before it passed; chosen
    // only when its soak missed no goal the kept weights' own soak met; at most one chosen.
    let mut passed_before = false;
    for t in &tried {
        assert_eq!(
            t.failures.is_some(),
            t.scores.beats(&t.base) && !passed_before
        );
        assert_eq!(
            t.chosen,
            t.failures
                .as_ref()
                .is_some_and(|f| f.iter().all(|(g, _)| kept_missed.contains(g)))
        );
        passed_before |= t.chosen;
    }
    let chosen: Vec<_> = tried.iter().filter(|t| t.chosen).collect();
    assert!(chosen.len() <= 1);
    let own = ControlSettings::of_model(&model).expect("its own settings");
    if let Some(t) = chosen.first() {
        assert_eq!(model.header.control, Some(t.settings.differences()));
        assert_eq!(own, t.settings);
    } else {
        assert_eq!(model.header.control, None);
        assert_eq!(own, ControlSettings::default());
    }
    let dir = ringside_tests::temp_folder("own-control");
    let path = dir.join("m.safetensors");
    model.save(&path).unwrap();
    let loaded = ringside_trainer::model::Model::load(&path).unwrap();
    assert_eq!(loaded.header.control, model.header.control);
    // A header whose settings are out of range is refused, naming the field.
    let mut odd = loaded;
    odd.header.control = Some(serde_json::json!({"velocity_blend": 3.0}));
    let e = ControlSettings::of_model(&odd).unwrap_err().to_string();
    assert!(e.contains("control.velocity_blend"), "{e}");
    std::fs::remove_dir_all(dir).ok();
}

#[test]
fn a_controller_whose_predictions_go_bad_for_a_few_frames_recovers_within_30_frames() {
    // The model's weights are blown up for 6 frames (every prediction refused), then
    // restored: the controller restarts from the nearest recorded pose of the take and must
    // be accepting predictions again within 30 frames, its pose on the skeleton, a foot near
    // the floor and the pelvis at standing height. Without recorded poses it can only coast.
    let f = fixture();
    let layout = &f.dataset.header.layout;
    let recovery = RecoveryPoses::from_take(&f.take, layout).map(Arc::new);
    assert!(recovery.as_ref().is_some_and(|r| r.len() > 100));
    let mut broken = f.model.clone();
    for p in &mut broken.network.params {
        p.mapv_inplace(|w| w * 1e4);
    }
    let start = f.take.row_frames(layout).start + 300;
    let state = ControllerState::from_recording(&f.take, layout, start);
    let rest = bones(&f.parents, &state.past[0].positions);
    let floor = &f.contacts.rest_height_m;
    let feet = layout.effectors.feet;
    let pelvis_start = state.past[state.past.len() - 1].positions[0].y;
    let mut c = Controller::new(&f.model, state, &f.parents, 1)
        .expect("controller")
        .with_recovery(recovery);
    let walk = ControlInput {
        velocity: c.state.current.facing() * 0.5,
        punch: None,
        facing: None,
    };
    for _ in 0..60 {
        c.step(&walk);
    }
    assert_eq!(c.guard_report.events, 0);
    c.swap_model(&broken).expect("same widths");
    for _ in 0..6 {
        c.step(&walk);
    }
    assert_eq!(c.guard_report.events, 6, "{}", c.guard_report);
    assert_eq!(c.guard_report.restarts, 6);
    c.swap_model(&f.model).expect("same widths");
    for _ in 0..120 {
        c.step(&walk);
        let pose = c.pose();
        assert!(pose.positions.iter().all(|p| p.is_finite()));
    }
    let r = c.guard_report;
    println!("after 6 corrupted frames: {r}");
    assert!(r.recovered(), "{r}");
    assert_eq!((r.events, r.recoveries), (6, 1), "{r}");
    assert!(r.longest_recovery_frames <= 30, "{r}");
    let pose = c.pose();
    for (a, b) in bones(&f.parents, &pose.positions).iter().zip(&rest) {
        assert!((a - b).abs() < 1e-3, "bone {a} against {b}");
    }
    let lowest = (0..4)
        .map(|e| (pose.positions[feet[e]].y - floor[e]).abs())
        .fold(f32::INFINITY, f32::min);
    assert!(lowest < 0.05, "lowest foot {lowest} m off the floor");
    let pelvis = pose.positions[0].y;
    assert!(
        (pelvis - pelvis_start).abs() < 0.1,
        "pelvis {pelvis} m, started at {pelvis_start} m"
    );

    // A controller still refusing after 40 frames (no recorded poses, a model that stays
    // broken) is reported as not recovered, with every frame in recovery.
    let state = ControllerState::from_recording(&f.take, layout, start);
    let mut coasting = Controller::new(&broken, state, &f.parents, 1).expect("controller");
    for _ in 0..40 {
        coasting.step(&walk);
    }
    assert!(!coasting.guard_report.recovered());
    assert_eq!(coasting.guard_report.restarts, 0);
    assert_eq!(coasting.guard_report.frames_in_recovery(), 40);
}

/// The pelvis hold keeps a soak's pelvis within the heights of the take the controller
/// restarts from: with a margin of 0 the pelvis never goes above the take's highest or
/// below its lowest (1e-4 m for rounding); the same soak without the hold leaves that
/// range, so the hold had something to hold.
#[test]
fn the_pelvis_hold_keeps_a_soak_within_the_takes_heights() {
    let f = fixture();
    let layout = &f.dataset.header.layout;
    let start = f.take.row_frames(layout).start + 200;
    let state = ControllerState::from_recording(&f.take, layout, start);
    let recovery = RecoveryPoses::from_take(&f.take, layout).map(Arc::new);
    let [lo, hi] = recovery
        .as_ref()
        .and_then(|r| r.pelvis_range())
        .expect("the take's pelvis heights");
    assert!(lo > 0.5 && hi < 1.2 && lo < hi, "{lo}-{hi}");
    let soak = |margin: Option<f32>| {
        let settings = EvalSettings {
            soak_frames: 3600,
            soak_seed: 7,
            control: ringside_trainer::control_settings::ControlSettings {
                pelvis_margin_m: margin,
                ..Default::default()
            },
            ..EvalSettings::default()
        };
        ringside_trainer::soak::soak(
            &f.model,
            &TrialStart {
                state: &state,
                parents: &f.parents,
                recovery: recovery.as_ref(),
            },
            &f.targets,
            &f.contacts,
            &settings,
        )
        .expect("soak")
    };
    let free_soak = soak(None);
    let free = free_soak.pelvis_height_m;
    assert!(
        free[0] < lo - 1e-4 || free[1] > hi + 1e-4,
        "the soak without the hold stays within {lo}-{hi}: {free:?}"
    );
    // Without the hold the network's pelvis is the one shown (a restart's fade aside: 2 cm).
    let own = free_soak
        .network_pelvis_height_m
        .expect("the network's pelvis");
    assert!(
        (own[0] - free[0]).abs() < 0.02 && (own[1] - free[1]).abs() < 0.02,
        "{own:?} {free:?}"
    );
    // The hold is the default.
    let held_soak =
        soak(ringside_trainer::control_settings::ControlSettings::default().pelvis_margin_m);
    let held = held_soak.pelvis_height_m;
    assert!(
        held[0] >= lo - 1e-4 && held[1] <= hi + 1e-4,
        "held {held:?}, the take's {lo}-{hi}"
    );
    // The network's own pelvis is still reported, and the shown one lies within it (1 mm).
    let own = held_soak
        .network_pelvis_height_m
        .expect("the network's pelvis");
    assert!(
        own[0] <= held[0] + 1e-3 && own[1] >= held[1] - 1e-3,
        "the network's {own:?}, shown {held:?}"
    );
    println!("pelvis: free {free:?}, held {held:?}, the network's while held {own:?}");
}

/// The guard the controller pulls idle hands to is where the take's hands rest between
/// punches: the median over its quiet recorded states lies within 5 cm of the mean over
/// every quiet frame worked out here (no punch within half a second, the root under
/// 0.2 m/s), in front of the chest, the left hand left of the right.
#[test]
fn the_guard_wrists_are_where_the_takes_hands_rest_between_punches() {
    let f = fixture();
    let layout = &f.dataset.header.layout;
    let recovery = RecoveryPoses::from_take(&f.take, layout).expect("recorded states");
    let guard = recovery.guard_wrists().expect("quiet frames");
    let rows = f.take.row_frames(layout);
    let hands = layout.effectors.hands;
    let quiet = rows.clone().filter(|&i| {
        let near = i.saturating_sub(30)..(i + 30).min(rows.end);
        let v = f.take.root_velocity(i);
        near.clone()
            .all(|j| f.take.punch(j, 0).0 <= 0.0 && f.take.punch(j, 1).0 <= 0.0)
            && Vec3::new(v.x, 0.0, v.z).length() < 0.2
    });
    let mut sums = [Vec3::ZERO; 2];
    let mut n = 0usize;
    for i in quiet {
        for (hand, sum) in sums.iter_mut().enumerate() {
            *sum += f
                .take
                .local(i)
                .point_to_local(f.take.joint_position(i, hands[hand]));
        }
        n += 1;
    }
    assert!(n > 100, "{n} quiet frames");
    for (hand, sum) in sums.iter().enumerate() {
        let mean = *sum / n as f32;
        let g = guard[hand];
        println!("hand {hand}: guard {g:.3}, mean of {n} quiet frames {mean:.3}");
        assert!(
            (g - mean).length() < 0.05,
            "hand {hand}: {g} against {mean}"
        );
        assert!(
            (1.0..1.8).contains(&g.y) && (0.0..0.6).contains(&g.z),
            "{g}"
        );
    }
    assert!(guard[0].x > guard[1].x, "{guard:?}");
}

/// A boxer asked nothing keeps facing where it faced (within 0.15 rad over 5 s with the
/// facing held); asked to face half a radian to its left, it turns there (within 0.15 rad
/// after 2 s; the held facing turns at 1.5 rad/s).
#[test]
fn a_boxer_asked_nothing_keeps_its_facing_and_turns_when_asked() {
    let f = fixture();
    let layout = &f.dataset.header.layout;
    let recovery = RecoveryPoses::from_take(&f.take, layout).map(Arc::new);
    let start = f.take.row_frames(layout).start + 400;
    let state = ControllerState::from_recording(&f.take, layout, start);
    let mut c = Controller::new(&f.model, state, &f.parents, 1)
        .expect("controller")
        .with_recovery(recovery);
    let yaw0 = c.state.current.yaw;
    let off = |yaw: f32, from: f32| {
        (yaw - from + std::f32::consts::PI).rem_euclid(std::f32::consts::TAU) - std::f32::consts::PI
    };
    let mut worst = 0.0_f32;
    for _ in 0..300 {
        c.step(&ControlInput::default());
        worst = worst.max(off(c.state.current.yaw, yaw0).abs());
    }
    println!("asked nothing: facing within {worst:.3} rad of the start over 5 s");
    assert!(worst < 0.15, "{worst}");
    let held = c.heading();
    let asked = glam::Quat::from_rotation_y(0.5) * held;
    c.step(&ControlInput {
        facing: Some(asked),
        ..ControlInput::default()
    });
    for _ in 0..119 {
        c.step(&ControlInput::default());
    }
    let target = held.x.atan2(held.z) + 0.5;
    let miss = off(c.state.current.yaw, target);
    println!("asked 0.5 rad left: {miss:.3} rad off after 2 s");
    assert!((c.heading() - asked).length() < 1e-4);
    assert!(miss.abs() < 0.15, "{miss}");
    assert_eq!(c.guard_report.events, 0);
    // Without the hold the network turns as it likes: asked the same, it does not turn
    // there by itself (more than 0.3 rad off after the same 5 s and 2 s).
    let state = ControllerState::from_recording(&f.take, layout, start);
    let mut free = Controller::new(&f.model, state, &f.parents, 1).expect("controller");
    free.settings.facing_hold = 0.0;
    for _ in 0..300 {
        free.step(&ControlInput::default());
    }
    free.step(&ControlInput {
        facing: Some(asked),
        ..ControlInput::default()
    });
    for _ in 0..119 {
        free.step(&ControlInput::default());
    }
    let free_miss = off(free.state.current.yaw, target);
    println!("without the hold: {free_miss:.3} rad off");
    assert!(free_miss.abs() > 0.3, "{free_miss}");
}
