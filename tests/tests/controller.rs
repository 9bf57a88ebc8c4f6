//! The live controller: its memory, read through the training-row builder, gives the
//! exported inputs; a model trained on a synthesized take steps where it is asked and
//! reaches towards punch targets, frame after frame, without blowing up.

use std::sync::OnceLock;

use glam::Vec3;
use ringside_core::annotate::{AnnotationParams, auto_annotate};
use ringside_core::contacts::ContactParams;
use ringside_core::dataset::{
    Dataset, DatasetParams, EdgeMode, RecordedTake, build_dataset, layout_for, mirror_pairs,
};
use ringside_core::features::{FrameSource, RowBuilder};
use ringside_core::synth::{SynthParams, synthesize};
use ringside_trainer::controller::{ControlInput, Controller, ControllerState};
use ringside_trainer::model::Model;
use ringside_trainer::train::{Flow, TrainConfig, TrainingData, train};

struct Fixture {
    take: RecordedTake,
    dataset: Dataset,
    model: Model,
}

/// Two minutes of synthesized sparring, its rows (w 14, fs 3) and a quick model on them.
fn fixture() -> &'static Fixture {
    static F: OnceLock<Fixture> = OnceLock::new();
    F.get_or_init(|| {
        let synth = synthesize(&SynthParams {
            minutes: 2.0,
            seed: 11,
            ..SynthParams::default()
        })
        .expect("synth");
        let (contacts, labels) = auto_annotate(
            &synth.clean,
            &synth.roles,
            &ContactParams::default(),
            &AnnotationParams::default(),
        )
        .expect("labels");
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
        let model = train(&config, &dataset, &data, None, |_| Flow::Continue).expect("trained");
        Fixture {
            take,
            dataset,
            model,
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

/// Runs the controller from a recorded frame for `frames` frames with a fixed request;
/// returns the root positions.
fn drive(velocity: Vec3, frames: usize) -> Vec<Vec3> {
    let f = fixture();
    let layout = &f.dataset.header.layout;
    let start = f.take.row_frames(layout).start + 200;
    let state = ControllerState::from_recording(&f.take, layout, start);
    let mut c = Controller::new(&f.model, state, 1).expect("controller");
    let input = ControlInput {
        velocity,
        punch: None,
    };
    (0..frames)
        .map(|_| {
            c.step(&input);
            let pose = c.pose();
            assert!(
                pose.positions.iter().all(|p| p.is_finite()),
                "frame {}: {:?}",
                c.state.frame,
                pose.positions
            );
            pose.local.origin
        })
        .collect()
}

#[test]
fn the_boxer_steps_where_it_is_asked() {
    let forward = drive(Vec3::new(0.0, 0.0, 0.6), 300);
    let backward = drive(Vec3::new(0.0, 0.0, -0.6), 300);
    let gone = |path: &[Vec3]| path[path.len() - 1] - path[0];
    let (ahead, behind) = (gone(&forward), gone(&backward));
    println!("asked 0.6 m/s for 5 s: +Z moved {ahead}, -Z moved {behind}");
    // A quick 10-epoch model on two minutes follows the request's direction, not its full
    // distance (3 m): measured +0.24 m and -0.09 m.
    assert!(ahead.z > 0.1 && behind.z < 0.0, "{ahead} {behind}");
    assert!(ahead.z > behind.z + 0.2, "{ahead} {behind}");
}

#[test]
fn a_punch_request_brings_the_wrist_towards_its_target() {
    let f = fixture();
    let layout = &f.dataset.header.layout;
    let start = f.take.row_frames(layout).start + 400;
    let state = ControllerState::from_recording(&f.take, layout, start);
    let mut c = Controller::new(&f.model, state, 2).expect("controller");
    let right = layout.effectors.hands[1];
    let lf = c.state.current;
    // Straight ahead at head height, 0.55 m in front of the hips.
    let target = lf.point_to_world(Vec3::new(0.0, 1.55, 0.55));
    let before = (f.take.joint_position(start - 1, right) - target).length();
    c.step(&ControlInput {
        velocity: Vec3::ZERO,
        punch: Some((1, target)),
    });
    let mut closest = f32::INFINITY;
    let mut frames = 0;
    while c.punching(1) && frames < 100 {
        closest = closest.min((c.pose().positions[right] - target).length());
        c.step(&ControlInput::default());
        frames += 1;
    }
    println!(
        "right wrist {before:.3} m from the target, closest {closest:.3} m, punch ended after {frames} frames; alpha {:?}",
        c.alpha
    );
    assert!(!c.punching(1), "the punch ends");
    // A hit by the thesis' measure (closest approach within 0.10 m): measured 0.057 m,
    // from 0.317 m when asked.
    assert!(closest < 0.10 && closest < before, "{closest} {before}");
    let sum: f32 = c.alpha.iter().sum();
    assert!((sum - 1.0).abs() < 1e-4);
}
