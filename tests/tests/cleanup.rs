//! Contacts and cleanup on a synthesized take with sliding feet (against its truth and its
//! clean twin) and on real CMU walking; idempotence; bad parameters.

use std::sync::OnceLock;

use glam::Vec3;
use ringside_core::cleanup::contacts::{ContactParams, agreement, detect_contacts};
use ringside_core::cleanup::metrics::foot_skating;
use ringside_core::cleanup::{CleanupParams, FrameRange, clean};
use ringside_core::kinematics::fk::world_positions;
use ringside_core::rig::side::Side;
use ringside_core::synth::{SynthParams, SynthTake, synthesize};
use ringside_core::{Clip, LoadOptions, RoleTable, load_capture};
use ringside_tests::mocap_file;

fn take() -> &'static SynthTake {
    static TAKE: OnceLock<SynthTake> = OnceLock::new();
    TAKE.get_or_init(|| {
        synthesize(&SynthParams {
            minutes: 3.0,
            seed: 21,
            ..SynthParams::default()
        })
        .expect("synth")
    })
}

#[test]
fn contacts_match_the_truth() {
    let t = take();
    let ours = detect_contacts(&t.clip, &t.roles, &ContactParams::default()).unwrap();
    for e in 0..4 {
        let truth: Vec<bool> = (0..t.truth.frames)
            .map(|f| t.truth.contacts.planted(e, f))
            .collect();
        let a = agreement(&ours.planted[e], &truth);
        println!(
            "{}: accuracy {:.4}, precision {:.4}, recall {:.4}, F1 {:.4}",
            ours.labels[e], a.accuracy, a.precision, a.recall, a.f1
        );
        assert!(a.f1 >= 0.95, "{} F1 {}", ours.labels[e], a.f1);
    }
}

#[test]
fn cleanup_removes_the_sliding_down_to_the_clean_take() {
    let t = take();
    let result = clean(&t.clip, &t.roles, &CleanupParams::default()).unwrap();
    let clean_contacts = detect_contacts(&t.clean, &t.roles, &ContactParams::default()).unwrap();
    let reference = foot_skating(&t.clean, &t.roles, &clean_contacts);
    println!(
        "FSE before {:.4} cm, after {:.4} cm, clean take {:.4} cm; sliding before {:.4} m/s, after {:.4} m/s",
        result.before.fse_cm,
        result.after.fse_cm,
        reference.fse_cm,
        result.before.sliding_m_s,
        result.after.sliding_m_s
    );
    assert!(result.after.fse_cm <= 0.25 * result.before.fse_cm);
    assert!((result.after.fse_cm - reference.fse_cm).abs() <= 0.1);
    assert!(result.after.sliding_m_s < 0.5 * result.before.sliding_m_s);
    // The reported figures are those of the two clips measured afresh (cleanup derives them
    // from the tracks it already has), with the source's contacts, to 1e-6.
    let source_contacts = detect_contacts(&t.clip, &t.roles, &ContactParams::default()).unwrap();
    for (reported, clip) in [(result.before, &t.clip), (result.after, &result.clip)] {
        let measured = foot_skating(clip, &t.roles, &source_contacts);
        assert!(
            (reported.fse_cm - measured.fse_cm).abs() < 1e-6,
            "{reported:?} {measured:?}"
        );
        assert!((reported.sliding_m_s - measured.sliding_m_s).abs() < 1e-6);
    }
    assert_bones_kept(&t.clip, &result.clip);
}

fn assert_bones_kept(a: &Clip, b: &Clip) {
    let pa = world_positions(b);
    let n = b.joint_count();
    for f in (0..b.frame_count()).step_by(7) {
        for (j, joint) in b.skeleton.joints.iter().enumerate().skip(1) {
            let p = joint.parent.expect("non-root joint");
            let d = (pa[f * n + j] - pa[f * n + p]).length();
            assert!((d - a.skeleton.joints[j].offset.length()).abs() < 1e-4);
        }
    }
}

/// Cleanup settles: cleaning a cleaned take again moves nothing beyond 1 mm.
#[test]
fn cleaning_a_cleaned_take_changes_nothing() {
    let t = take();
    let once = clean(&t.clip, &t.roles, &CleanupParams::default())
        .unwrap()
        .clip;
    let twice = clean(&once, &t.roles, &CleanupParams::default())
        .unwrap()
        .clip;
    let worst = world_positions(&once)
        .iter()
        .zip(world_positions(&twice))
        .map(|(a, b)| (*a - b).length())
        .fold(0.0_f32, f32::max);
    println!("second cleanup: worst joint move {:.3} mm", worst * 1000.0);
    assert!(worst <= 1e-3, "{worst}");
}

/// Real takes too: cleaning a cleaned capture moves no joint beyond 1 mm (measured 0.4 mm
/// on both CMU takes, 0.1 mm on the boxing warm-up), though their contacts end with moving
/// frames, their legs cannot always reach a pin and their roots drift.
#[test]
fn cleaning_a_cleaned_capture_changes_nothing() {
    for name in [
        "cmu_131_01_walk_start_stop_120hz.bvh",
        "cmu_131_03_hop_start_stop_120hz.bvh",
        "boxing_warmup_100hz.bvh",
    ] {
        let Some(path) = mocap_file("cleaned_capture_fixed_point", name) else {
            return;
        };
        let capture = load_capture(&path, &LoadOptions::default()).unwrap();
        let params = CleanupParams::default();
        let once = clean(&capture.clip, &capture.roles, &params).unwrap();
        let twice = clean(&once.clip, &capture.roles, &params).unwrap();
        let worst = world_positions(&once.clip)
            .iter()
            .zip(world_positions(&twice.clip))
            .map(|(a, b)| (*a - b).length())
            .fold(0.0_f32, f32::max);
        println!(
            "{name}: settled in {} rounds, second cleanup moves joints up to {:.3} mm",
            once.rounds,
            worst * 1000.0
        );
        assert!(worst <= 1e-3, "{name}: {worst}");
    }
}

/// Where the knee sits off the hip-ankle line (the direction the knee bends).
fn knee_bend(positions: &[Vec3], n: usize, f: usize, [hip, knee, ankle]: [usize; 3]) -> Vec3 {
    let (h, k, a) = (
        positions[f * n + hip],
        positions[f * n + knee],
        positions[f * n + ankle],
    );
    let axis = (a - h).normalize();
    (k - h) - axis * (k - h).dot(axis)
}

#[test]
fn cmu_walk_cleanup_halves_skating_without_knee_flips() {
    let Some(path) = mocap_file("cmu_walk_cleanup", "cmu_131_01_walk_start_stop_120hz.bvh") else {
        return;
    };
    let capture = load_capture(&path, &LoadOptions::default()).unwrap();
    let (clip, roles): (&Clip, &RoleTable) = (&capture.clip, &capture.roles);
    let result = clean(clip, roles, &CleanupParams::default()).unwrap();
    println!(
        "CMU walk: FSE {:.4} -> {:.4} cm, sliding {:.4} -> {:.4} m/s",
        result.before.fse_cm,
        result.after.fse_cm,
        result.before.sliding_m_s,
        result.after.sliding_m_s
    );
    // The goal is at most half; measured 0.479 (0.1914 -> 0.0917 cm). Most of what
    // is left is toes moving low over the floor between contacts (toe-off, landing, turning
    // on the heel at the stop), which pinning planted feet must not freeze; the planted part
    // goes: sliding drops by four fifths (0.1124 -> 0.0224 m/s; where a leg cannot reach
    // its pin the foot stops short).
    assert!(result.after.fse_cm <= 0.5 * result.before.fse_cm);
    assert!(result.after.sliding_m_s <= 0.25 * result.before.sliding_m_s);

    // Pinning only (no root correction): frames outside spans and blend zones are untouched.
    let params = CleanupParams {
        fix_root_height: false,
        ..CleanupParams::default()
    };
    let pinned = clean(clip, roles, &params).unwrap();
    let n = clip.joint_count();
    let before = world_positions(clip);
    let after = world_positions(&pinned.clip);
    let mut untouched = 0;
    let mut flips = 0;
    let legs: Vec<[usize; 4]> = Side::BOTH
        .iter()
        .map(|s| s.leg().map(|r| roles.joint(r)))
        .collect();
    for f in 0..clip.frame_count() {
        for (i, leg) in legs.iter().enumerate() {
            let [up, low, foot, _] = *leg;
            // A flip: a knee bent clearly (more than 1 cm off the hip-ankle line) now bends
            // the other way (straightening is not a flip).
            let b0 = knee_bend(&before, n, f, [up, low, foot]);
            let b1 = knee_bend(&after, n, f, [up, low, foot]);
            if b0.length() > 0.01 && b1.length() > 0.005 && b0.dot(b1) < 0.0 {
                flips += 1;
            }
            if pinned.pin_weights[i][f] == 0.0 {
                for j in [up, low, foot] {
                    assert_eq!(
                        clip.frame_rotations(f)[j],
                        pinned.clip.frame_rotations(f)[j],
                        "frame {f} joint {j}"
                    );
                }
                untouched += 1;
            }
        }
        // Joints outside the legs and the root are never touched without root correction.
        for j in 0..n {
            if !legs.iter().any(|l| l[..3].contains(&j)) {
                assert_eq!(
                    clip.frame_rotations(f)[j],
                    pinned.clip.frame_rotations(f)[j]
                );
            }
        }
        assert_eq!(clip.root_positions[f], pinned.clip.root_positions[f]);
    }
    println!("{untouched} leg-frames outside pinning untouched, {flips} knee flips");
    assert_eq!(flips, 0);
    assert!(untouched > 20);
}

#[test]
fn bad_parameters_are_refused_clearly() {
    let t = take();
    let mut p = CleanupParams::default();
    p.contacts.height_on_m = -0.01;
    assert_eq!(
        clean(&t.clip, &t.roles, &p).unwrap_err().to_string(),
        "contacts.height_on_m must be a positive number, got -0.01"
    );
    let mut p = CleanupParams::default();
    p.contacts.filter_frames = 0;
    let e = clean(&t.clip, &t.roles, &p).unwrap_err();
    assert_eq!(
        (e.field.as_str(), e.value.as_str()),
        ("contacts.filter_frames", "0")
    );
    let p = CleanupParams {
        trim: Some(FrameRange { start: 50, end: 50 }),
        ..CleanupParams::default()
    };
    assert_eq!(
        clean(&t.clip, &t.roles, &p).unwrap_err().to_string(),
        "trim must be a non-empty range, got 50..50"
    );
    let p = CleanupParams {
        trim: Some(FrameRange {
            start: 0,
            end: 10_000_000,
        }),
        ..CleanupParams::default()
    };
    let e = clean(&t.clip, &t.roles, &p).unwrap_err();
    assert_eq!(e.value, "0..10000000");
    assert_eq!(
        e.allowed,
        format!("within the clip's {} frames", t.clip.frame_count())
    );
    let p = CleanupParams {
        trim: Some(FrameRange {
            start: 100,
            end: 400,
        }),
        ..CleanupParams::default()
    };
    assert_eq!(
        clean(&t.clip, &t.roles, &p).unwrap().clip.frame_count(),
        300
    );
}
