//! The sparring synthesizer: physical sanity of the clean take, truth consistency, counts
//! against the real reference, determinism, and that its BVH reads back everywhere.

use std::sync::OnceLock;

use glam::Vec3;
use ringside_core::io::bvh_read::parse_bvh;
use ringside_core::io::bvh_write::xsens_bvh;
use ringside_core::kinematics::fk::{Pose, pose_at};
use ringside_core::rig::side::Side;
use ringside_core::synth::{ArtifactParams, SynthParams, SynthTake, synthesize};

/// One 10-minute default take shared by the tests (seed 7).
fn ten_minutes() -> &'static SynthTake {
    static TAKE: OnceLock<SynthTake> = OnceLock::new();
    TAKE.get_or_init(|| {
        synthesize(&SynthParams {
            minutes: 10.0,
            seed: 7,
            ..SynthParams::default()
        })
        .expect("synthesize")
    })
}

fn poses(clip: &ringside_core::Clip) -> Vec<Pose> {
    (0..clip.frame_count())
        .map(|f| {
            let mut p = Pose::default();
            pose_at(clip, f, &mut p);
            p
        })
        .collect()
}

#[test]
fn bones_keep_their_length_and_nothing_goes_below_the_floor() {
    let take = ten_minutes();
    for (clean, clip) in [(true, &take.clean), (false, &take.clip)] {
        let mut worst = 0.0_f32;
        let mut pose = Pose::default();
        let mut lowest = f32::INFINITY;
        for f in 0..clip.frame_count() {
            pose_at(clip, f, &mut pose);
            for (j, joint) in clip.skeleton.joints.iter().enumerate() {
                if let Some(p) = joint.parent {
                    let d = (pose.world_positions[j] - pose.world_positions[p]).length();
                    worst = worst.max((d - joint.offset.length()).abs());
                }
                lowest = lowest
                    .min(pose.world_positions[j].y)
                    .min(pose.end_site_position(clip, j).y);
            }
        }
        println!("bone length error {worst:e} m, lowest point {lowest:.4} m");
        assert!(worst < 1e-4);
        if clean {
            // The sole (toe end site) touches the floor; nothing goes under it.
            assert!(lowest > -1e-3, "lowest {lowest}");
            assert!(lowest < 1e-3, "the feet never touch the floor: {lowest}");
        }
    }
}

#[test]
fn planted_feet_stand_still_in_the_clean_take() {
    let take = ten_minutes();
    let ps = poses(&take.clean);
    let roles = &take.roles;
    let contacts = &take.truth.contacts;
    let mut worst = 0.0_f32;
    let mut checked = 0;
    for side in Side::BOTH {
        let [_, _, ankle, toe] = side.leg().map(|r| roles.joint(r));
        let effector = 2 * side.index();
        for f in 1..ps.len() {
            if contacts.planted(effector, f) && contacts.planted(effector, f - 1) {
                for j in [ankle, toe] {
                    let d = ps[f].world_positions[j] - ps[f - 1].world_positions[j];
                    worst = worst.max(Vec3::new(d.x, 0.0, d.z).length() * 60.0);
                    checked += 1;
                }
            }
        }
    }
    println!("planted effector-frames {checked}, fastest {worst:.5} m/s");
    assert!(checked > 10_000);
    assert!(worst < 0.01, "planted foot moves at {worst} m/s");
}

#[test]
fn every_wrist_reaches_its_target_at_the_apex() {
    let take = ten_minutes();
    let ps = poses(&take.clean);
    let mut worst = 0.0_f32;
    for p in &take.truth.punches {
        let wrist = ps[p.apex].world_positions[take.roles.joint(p.hand.arm()[2])];
        worst = worst.max((wrist - Vec3::from(p.target_world)).length());
    }
    println!(
        "{} punches, worst apex miss {:.2} mm",
        take.truth.punches.len(),
        worst * 1000.0
    );
    assert!(worst < 0.01);
}

#[test]
fn a_ten_minute_take_has_real_counts_and_durations() {
    let t = &ten_minutes().truth;
    let n = t.punches.len() as f64;
    let mean_punch = t
        .punches
        .iter()
        .map(|p| (p.end - p.start) as f64)
        .sum::<f64>()
        / n;
    let mean_step = t
        .steps
        .iter()
        .map(|s| (s.land - s.lift) as f64)
        .sum::<f64>()
        / t.steps.len() as f64;
    let left = t.punches.iter().filter(|p| p.hand == Side::Left).count();
    let right = t.punches.len() - left;
    let shortest = t.punches.iter().map(|p| p.end - p.start).min().unwrap();
    let longest = t.punches.iter().map(|p| p.end - p.start).max().unwrap();
    println!(
        "punches {n} (left {left}, right {right}, half {}), mean {mean_punch:.1} frames [{shortest}, {longest}]; \
         steps {} mean {mean_step:.1} frames (reference: 451 punches, 27 frames; steps 20 frames)",
        t.punches.iter().filter(|p| p.half).count(),
        t.steps.len()
    );
    assert!((380.0..=560.0).contains(&n), "{n} punches");
    assert!((23.0..=31.0).contains(&mean_punch), "{mean_punch}");
    assert!(shortest >= 15 && longest <= 45);
    assert!((17.0..=23.0).contains(&mean_step), "{mean_step}");
    assert!(left > 100 && right > 100);
    assert!(t.steps.len() > 200);
    // Half punches are slower than the rest.
    let speed = |half: bool| {
        let v: Vec<f32> = t
            .punches
            .iter()
            .filter(|p| p.half == half)
            .map(|p| p.peak_wrist_speed_m_s)
            .collect();
        v.iter().sum::<f32>() / v.len() as f32
    };
    println!(
        "mean peak wrist speed: full {:.2} m/s, half {:.2} m/s",
        speed(false),
        speed(true)
    );
    assert!(speed(true) < 0.75 * speed(false));
}

#[test]
fn same_seed_same_bytes_other_seed_other_take() {
    let params = SynthParams {
        minutes: 0.25,
        seed: 11,
        ..SynthParams::default()
    };
    let a = synthesize(&params).unwrap();
    let b = synthesize(&params).unwrap();
    let c = synthesize(&SynthParams { seed: 12, ..params }).unwrap();
    assert_eq!(xsens_bvh(&a.clip), xsens_bvh(&b.clip));
    assert_eq!(
        serde_json::to_string(&a.truth).unwrap(),
        serde_json::to_string(&b.truth).unwrap()
    );
    assert_ne!(xsens_bvh(&a.clip), xsens_bvh(&c.clip));
}

#[test]
fn the_written_bvh_reads_back_through_both_parsers() {
    let take = synthesize(&SynthParams {
        minutes: 0.2,
        seed: 5,
        ..SynthParams::default()
    })
    .unwrap();
    let text = xsens_bvh(&take.clip);
    let ours = parse_bvh(text.as_bytes()).unwrap();
    let theirs = bvh_anim::from_bytes(text.as_bytes()).unwrap();
    assert_eq!(ours.frame_count(), take.clip.frame_count());
    assert_eq!(theirs.frames().len(), ours.frame_count());
    let cc = ours.skeleton.channel_count();
    for (f, frame) in theirs.frames().enumerate() {
        for (k, v) in frame.as_slice().iter().enumerate() {
            assert_eq!(*v, ours.motion[f * cc + k], "frame {f} value {k}");
        }
    }
    // Centimetres, Xsens names, 60 Hz.
    assert!(text.contains("Frame Time: 0.016667"));
    assert_eq!(ours.skeleton.joints[12].name, "LeftShoulder");
    let (back, _) = ours.to_clip();
    let mut pose = Pose::default();
    pose_at(&back, 0, &mut pose);
    assert!((pose.world_positions[0].y - take.clip.root_positions[0].y * 100.0).abs() < 1e-3);
}

#[test]
fn no_artifacts_means_the_take_is_the_clean_take() {
    let take = synthesize(&SynthParams {
        minutes: 0.2,
        seed: 2,
        artifacts: ArtifactParams::NONE,
        ..SynthParams::default()
    })
    .unwrap();
    assert_eq!(take.clip, take.clean);
    assert!(take.truth.punches.iter().all(|p| !p.half));
}

#[test]
fn bad_parameters_are_refused_by_name() {
    let e = synthesize(&SynthParams {
        minutes: -1.0,
        ..SynthParams::default()
    })
    .unwrap_err();
    assert_eq!(
        (e.field.as_str(), e.value.as_str()),
        ("minutes", "-1"),
        "{e}"
    );
    assert_eq!(e.to_string(), "minutes must be in (0, 120], got -1");
    let mut p = SynthParams::default();
    p.artifacts.jitter_deg = f32::NAN;
    let e = synthesize(&p).unwrap_err();
    assert_eq!(e.field, "artifacts.jitter_deg", "{e}");
    assert_eq!(e.allowed, "in [0, 10]");
}

#[test]
fn the_shipped_sample_is_what_its_command_makes() {
    // sample_data/README.md: synth --minutes 2 --seed 1 --artifacts default
    let root = ringside_tests::repo_root().join("sample_data");
    let take = synthesize(&SynthParams {
        minutes: 2.0,
        seed: 1,
        ..SynthParams::default()
    })
    .unwrap();
    let bvh = std::fs::read_to_string(root.join("sparring_2min.bvh")).unwrap();
    assert!(
        bvh == xsens_bvh(&take.clip),
        "sample_data/sparring_2min.bvh differs from its command's output"
    );
    let truth: ringside_core::synth::Truth =
        serde_json::from_slice(&std::fs::read(root.join("sparring_2min.truth.json")).unwrap())
            .unwrap();
    assert_eq!(truth, take.truth);
    assert_eq!(
        (truth.frames, truth.punches.len(), truth.steps.len()),
        (7200, 108, 80)
    );
}

#[test]
fn punch_targets_fill_the_thesis_volume_per_hand() {
    // The thesis' real-data box per hand; the old synthesizer's targets filled
    // 22 x 48 x 17 cm of the left hand's 57 x 52 x 35, and still do by default. Aimed over
    // the box, each hand's targets span at least 75 % of it along every axis, none lies
    // more than 5 cm outside it, and at least 50 of its 64 grid points have a target within
    // 10 cm (about 44 while the aims were uniform in each punch kind's part of the box; a
    // model trained on them missed twice as often at the grid points without one). What
    // stays uncovered is out of a standing boxer's reach: the far, high and wide corners.
    use ringside_core::annotate::TargetVolume;
    let volume = TargetVolume::THESIS;
    let take = synthesize(&SynthParams {
        minutes: 10.0,
        seed: 7,
        target_volume: Some(volume),
        ..SynthParams::default()
    })
    .expect("synthesize");
    for hand in [Side::Left, Side::Right] {
        let b = volume.hand(hand.index());
        let targets: Vec<Vec3> = take
            .truth
            .punches
            .iter()
            .filter(|p| p.hand == hand)
            .map(|p| Vec3::from(p.target_local))
            .collect();
        let span = ringside_core::annotate::TargetBox::of_points(targets.iter().copied())
            .expect("targets");
        let share = span.size() / b.size();
        println!(
            "{hand:?}: {} targets span {share:.2} of the thesis box",
            targets.len()
        );
        assert!(share.min_element() > 0.75, "{hand:?}: {share}");
        for p in &targets {
            for i in 0..3 {
                assert!(
                    p[i] > b.lo[i] - 0.05 && p[i] < b.hi[i] + 0.05,
                    "{hand:?}: {p}"
                );
            }
        }
        let grid = volume.grid(4);
        let near = grid
            .iter()
            .filter(|(h, _)| *h == hand.index())
            .filter(|(_, g)| targets.iter().any(|t| t.distance(*g) < 0.10))
            .count();
        println!("{hand:?}: {near} of 64 grid points have a target within 10 cm");
        assert!(near >= 50, "{hand:?}: {near}");
        // What the reach clamp took off, as the truth keeps it: a third of the whole
        // punches aim more than 3 cm beyond reach (the far and high faces), none by more
        // than the box's depth.
        let r = take.truth.reach_shortfall(Some(hand));
        let short = r.short as f64 / r.whole as f64;
        let worst = r.farthest_m;
        println!(
            "{hand:?}: {:.1} % of whole punches aimed more than 3 cm beyond reach, the farthest {:.1} cm",
            short * 100.0,
            worst * 100.0
        );
        assert!(
            (0.1..=0.5).contains(&short) && worst > 0.03 && worst < b.size().z,
            "{hand:?}: {short} {worst}"
        );
    }
    // Narrow aiming places every target within reach.
    let narrow = synthesize(&SynthParams {
        minutes: 2.0,
        seed: 7,
        ..SynthParams::default()
    })
    .expect("synthesize");
    assert!(narrow.truth.punches.iter().all(|p| p.beyond_reach_m == 0.0));
}
