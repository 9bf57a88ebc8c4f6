//! Unit checks of the import pieces: number parsing, rotation composition, resampling,
//! role maps and unit detection.

use glam::{EulerRot, Quat, Vec3};
use ringside_core::io::bvh_read::parse_number;
use ringside_core::io::normalize::{LengthUnit, decide_unit, resample};
use ringside_core::rig::role_detection::detect_roles;
use ringside_core::rig::roles::{JointRole, RoleMap, builtin_maps};
use ringside_core::rig::skeleton::compose_rotation;
use ringside_core::{Channel, Clip, Joint, Skeleton};

#[test]
fn fast_number_parser_agrees_with_the_standard_library() {
    let tokens = [
        "0",
        "-0.000000",
        "86.390162",
        "-5.826342",
        ".0083333",
        "1e-5",
        "-2.5E-1",
        "+3.25",
        "123456789012345.6",
        "0.1234567890123456789",
        "1.",
        "17",
        "-180.000000",
        "1e400",
    ];
    for t in tokens {
        let ours = parse_number(t.as_bytes());
        let std: Option<f64> = t.parse().ok();
        assert_eq!(ours, std, "{t}");
    }
    for bad in ["", "-", ".", "1.2.3", "abc", "1,5", "--1"] {
        assert_eq!(parse_number(bad.as_bytes()), None, "{bad}");
    }
    // Every six-decimal value between -200 and 200 in a coarse sweep is exact.
    for i in -200_000..200_000 {
        let v = f64::from(i) * 0.001_37;
        let t = format!("{v:.6}");
        assert_eq!(parse_number(t.as_bytes()), t.parse().ok(), "{t}");
    }
}

#[test]
fn channel_composition_is_intrinsic_in_channel_order() {
    let (z, x, y) = (0.3_f32, -1.1_f32, 2.0_f32);
    let q = compose_rotation(
        &[Channel::Zrotation, Channel::Xrotation, Channel::Yrotation],
        [z, x, y].into_iter(),
    );
    let expected = Quat::from_euler(EulerRot::ZXY, z, x, y);
    assert!(q.dot(expected).abs() > 1.0 - 1e-6);
    // = Rz * Rx * Ry applied to a vector.
    let v = Vec3::new(0.2, 0.5, -0.7);
    let manual =
        Quat::from_rotation_z(z) * (Quat::from_rotation_x(x) * (Quat::from_rotation_y(y) * v));
    assert!((q * v - manual).length() < 1e-6);
}

fn two_joint_clip(frames: usize, fps: f64) -> Clip {
    let skeleton = Skeleton {
        joints: vec![
            Joint {
                name: "Hips".into(),
                parent: None,
                offset: Vec3::ZERO,
                channels: vec![],
                end_site: None,
            },
            Joint {
                name: "Chest".into(),
                parent: Some(0),
                offset: Vec3::Y,
                channels: vec![],
                end_site: None,
            },
        ],
    };
    let mut rotations = Vec::new();
    let mut root_positions = Vec::new();
    for f in 0..frames {
        let t = f as f64 / fps;
        rotations.push(Quat::from_rotation_y(t as f32));
        // Alternate signs: the same rotations, a discontinuous sign.
        let q = Quat::from_rotation_x(0.5 * t as f32);
        rotations.push(if f % 2 == 0 { q } else { -q });
        root_positions.push(Vec3::new(t as f32, 1.0, 0.0));
    }
    Clip {
        skeleton,
        frame_time_s: 1.0 / fps,
        rotations,
        root_positions,
    }
}

#[test]
fn resampling_120_to_60_keeps_every_second_frame() {
    let clip = two_joint_clip(121, 120.0);
    let out = resample(&clip, 60.0);
    assert_eq!(out.frame_count(), 61);
    for i in 0..61 {
        let src = clip.frame_rotations(2 * i);
        let dst = out.frame_rotations(i);
        for j in 0..2 {
            assert!(src[j].dot(dst[j]).abs() > 1.0 - 1e-6, "frame {i} joint {j}");
        }
        assert!((out.root_positions[i] - clip.root_positions[2 * i]).length() < 1e-6);
    }
    // Signs were made continuous.
    for i in 1..61 {
        assert!(out.frame_rotations(i)[1].dot(out.frame_rotations(i - 1)[1]) >= 0.0);
    }
}

#[test]
fn resampling_30_to_60_interpolates_by_slerp() {
    let clip = two_joint_clip(31, 30.0);
    let out = resample(&clip, 60.0);
    assert_eq!(out.frame_count(), 61);
    // Frame 1 of the output is halfway between source frames 0 and 1: rotation 0.5/60 s * 1 rad/s about Y.
    let expected = Quat::from_rotation_y(1.0 / 60.0);
    assert!(out.frame_rotations(1)[0].dot(expected).abs() > 1.0 - 1e-7);
    let expected_x = Quat::from_rotation_x(0.5 / 60.0);
    assert!(
        out.frame_rotations(1)[1].dot(expected_x).abs() > 1.0 - 1e-7,
        "slerp across a sign flip"
    );
    assert!((out.root_positions[1].x - 1.0 / 60.0).abs() < 1e-6);
}

#[test]
fn unit_detection_picks_the_plausible_unit_and_explains() {
    assert_eq!(decide_unit(175.0, None, None).unit, LengthUnit::Centimetre);
    assert_eq!(decide_unit(1.8, None, None).unit, LengthUnit::Metre);
    assert_eq!(decide_unit(1700.0, None, None).unit, LengthUnit::Millimetre);
    assert_eq!(decide_unit(69.0, None, None).unit, LengthUnit::Inch);
    assert_eq!(decide_unit(31.0, None, None).unit, LengthUnit::Cmu);
    let d = decide_unit(175.0, None, None);
    assert!((d.standing_height_m - 1.75).abs() < 1e-9);
    assert!(
        d.reason.contains("175.00 units") && d.reason.contains("1.75 m"),
        "{}",
        d.reason
    );
    let forced = decide_unit(175.0, Some(LengthUnit::Millimetre), None);
    assert_eq!(forced.metres_per_unit, 0.001);
}

fn skeleton_of(names: &[&str]) -> Skeleton {
    Skeleton {
        joints: names
            .iter()
            .enumerate()
            .map(|(i, n)| Joint {
                name: (*n).into(),
                parent: (i > 0).then_some(0),
                offset: Vec3::ZERO,
                channels: vec![],
                end_site: None,
            })
            .collect(),
    }
}

#[test]
fn mixamo_names_are_recognized_through_their_prefix() {
    let names = [
        "mixamorig:Hips",
        "mixamorig:Spine",
        "mixamorig:Neck",
        "mixamorig:Head",
        "mixamorig:LeftShoulder",
        "mixamorig:LeftArm",
        "mixamorig:LeftForeArm",
        "mixamorig:LeftHand",
        "mixamorig:RightShoulder",
        "mixamorig:RightArm",
        "mixamorig:RightForeArm",
        "mixamorig:RightHand",
        "mixamorig:LeftUpLeg",
        "mixamorig:LeftLeg",
        "mixamorig:LeftFoot",
        "mixamorig:LeftToeBase",
        "mixamorig:RightUpLeg",
        "mixamorig:RightLeg",
        "mixamorig:RightFoot",
        "mixamorig1:RightToeBase",
    ];
    let table = detect_roles(&skeleton_of(&names), None);
    assert!(
        table.missing_required().is_empty(),
        "{:?}",
        table.missing_required()
    );
    assert_eq!(table.get(JointRole::LeftUpperArm), Some(5));
    assert_eq!(table.get(JointRole::RightToe), Some(19));
}

#[test]
fn a_user_json_map_assigns_roles_and_rejects_unknown_ones() {
    let map = RoleMap::from_json(r#"{"pelvis": "Hips", "l_hand": "LeftHand"}"#).unwrap();
    let table = map.apply(&skeleton_of(&["Pelvis", "L_Hand"]));
    assert_eq!(table.get(JointRole::Hips), Some(0));
    assert_eq!(table.get(JointRole::LeftHand), Some(1));
    let err = RoleMap::from_json(r#"{"pelvis": "Tail"}"#)
        .unwrap_err()
        .to_string();
    assert!(
        err.contains("joint `pelvis` has unknown role `Tail`"),
        "{err}"
    );
    assert!(builtin_maps().len() >= 6);
}

/// A skeleton from (name, parent name) pairs, parents first.
fn hierarchy(joints: &[(&str, Option<&str>)]) -> Skeleton {
    let index = |n: &str| {
        joints
            .iter()
            .position(|(m, _)| *m == n)
            .expect("parents are listed first")
    };
    Skeleton {
        joints: joints
            .iter()
            .map(|(n, p)| Joint {
                name: (*n).into(),
                parent: p.map(index),
                offset: Vec3::ZERO,
                channels: vec![],
                end_site: None,
            })
            .collect(),
    }
}

/// A full body in one naming style: `side(part, left)` names a sided joint.
fn body(
    root: Option<&str>,
    centre: [&str; 5],
    side: impl Fn(&str, bool) -> String,
    arm: [&str; 4],
    leg: [&str; 4],
) -> (Skeleton, Vec<String>) {
    let [hips, spine, chest, neck, head] = centre;
    let mut names: Vec<(String, Option<String>)> = Vec::new();
    if let Some(r) = root {
        names.push((r.into(), None));
    }
    names.push((hips.into(), root.map(Into::into)));
    names.push((spine.into(), Some(hips.into())));
    names.push((chest.into(), Some(spine.into())));
    names.push((neck.into(), Some(chest.into())));
    names.push((head.into(), Some(neck.into())));
    for left in [true, false] {
        let mut up = chest.to_owned();
        for part in arm {
            let n = side(part, left);
            names.push((n.clone(), Some(up)));
            up = n;
        }
        let mut up = hips.to_owned();
        for part in leg {
            let n = side(part, left);
            names.push((n.clone(), Some(up)));
            up = n;
        }
    }
    let refs: Vec<(&str, Option<&str>)> = names
        .iter()
        .map(|(n, p)| (n.as_str(), p.as_deref()))
        .collect();
    (
        hierarchy(&refs),
        names.into_iter().map(|(n, _)| n).collect(),
    )
}

#[test]
fn rigs_no_table_names_get_their_roles_from_normalized_names() {
    type Side = fn(&str, bool) -> String;
    type Style = (
        &'static str,
        Option<&'static str>,
        [&'static str; 5],
        Side,
        [&'static str; 4],
        [&'static str; 4],
    );
    let styles: [Style; 3] = [
        (
            "suffix _L/_R under an extra root",
            Some("joint_Root"),
            ["Hips", "Spine", "Chest", "Neck", "Head"],
            |p, l| format!("{p}_{}", if l { "L" } else { "R" }),
            ["Shoulder", "UpperArm", "LowerArm", "Hand"],
            ["UpperLeg", "LowerLeg", "Foot", "Toes"],
        ),
        (
            "Blender .L/.R",
            None,
            ["pelvis", "spine", "spine.001", "neck", "head"],
            |p, l| format!("{p}.{}", if l { "L" } else { "R" }),
            ["shoulder", "upper_arm", "forearm", "hand"],
            ["thigh", "shin", "foot", "toe"],
        ),
        (
            "3ds Max Biped",
            None,
            [
                "Bip01 Pelvis",
                "Bip01 Spine",
                "Bip01 Spine1",
                "Bip01 Neck",
                "Bip01 Head",
            ],
            |p, l| format!("Bip01 {} {p}", if l { "L" } else { "R" }),
            ["Clavicle", "UpperArm", "Forearm", "Hand"],
            ["Thigh", "Calf", "Foot", "Toe0"],
        ),
    ];
    for (style, root, centre, side, arm, leg) in styles {
        let (skeleton, _) = body(root, centre, side, arm, leg);
        let table = detect_roles(&skeleton, None);
        assert!(
            table.missing_required().is_empty(),
            "{style}: missing {:?} (map {})",
            table.missing_required(),
            table.map_name
        );
        let name = |r: JointRole| skeleton.joints[table.joint(r)].name.clone();
        assert_eq!(name(JointRole::Hips), centre[0], "{style}");
        assert_eq!(name(JointRole::Head), centre[4], "{style}");
        for (left, sided) in [
            (true, JointRole::LeftUpperArm),
            (false, JointRole::RightUpperArm),
        ] {
            assert_eq!(name(sided), side(arm[1], left), "{style}: upper arm");
        }
        assert_eq!(name(JointRole::LeftShoulder), side(arm[0], true), "{style}");
        assert_eq!(name(JointRole::LeftForeArm), side(arm[2], true), "{style}");
        assert_eq!(name(JointRole::RightHand), side(arm[3], false), "{style}");
        assert_eq!(name(JointRole::LeftUpperLeg), side(leg[0], true), "{style}");
        assert_eq!(
            name(JointRole::RightLowerLeg),
            side(leg[1], false),
            "{style}"
        );
        assert_eq!(name(JointRole::LeftFoot), side(leg[2], true), "{style}");
        assert_eq!(name(JointRole::RightToe), side(leg[3], false), "{style}");
        println!("{style}: every role by {}", table.map_name);
    }
}

/// A Mixamo-named body in centimetres with adult bone lengths, standing upright at the
/// origin in every frame (3 frames, hips 98 cm up), with its rest pose an upright T-pose or
/// (`along_x`) with every bone of a chain along its parent's X axis, as in `LaFAN1` (the
/// bones that branch, spine, neck, hips and shoulders, keep their offsets; the frames turn the
/// joints upright).
fn adult_body(along_x: bool) -> Clip {
    let (mut skeleton, names) = body(
        None,
        ["Hips", "Spine", "Spine1", "Neck", "Head"],
        |p, l| format!("{}{p}", if l { "Left" } else { "Right" }),
        ["Shoulder", "Arm", "ForeArm", "Hand"],
        ["UpLeg", "Leg", "Foot", "ToeBase"],
    );
    // Upright T-pose offsets, cm (x towards the character's left).
    let upright = |name: &str| -> Vec3 {
        let s = if name.starts_with("Right") { -1.0 } else { 1.0 };
        let part = name.trim_start_matches("Left").trim_start_matches("Right");
        match part {
            "Spine" | "Head" => Vec3::new(0.0, 10.0, 0.0),
            "Spine1" => Vec3::new(0.0, 25.0, 0.0),
            "Neck" => Vec3::new(0.0, 20.0, 0.0),
            "Shoulder" => Vec3::new(s * 5.0, 15.0, 0.0),
            "Arm" => Vec3::new(s * 14.0, 0.0, 0.0),
            "ForeArm" => Vec3::new(s * 28.0, 0.0, 0.0),
            "Hand" => Vec3::new(s * 26.0, 0.0, 0.0),
            "UpLeg" => Vec3::new(s * 9.0, -5.0, 0.0),
            "Leg" => Vec3::new(0.0, -44.0, 0.0),
            "Foot" => Vec3::new(0.0, -42.0, 0.0),
            "ToeBase" => Vec3::new(0.0, -7.0, 14.0),
            _ => Vec3::ZERO,
        }
    };
    for (joint, name) in skeleton.joints.iter_mut().zip(&names) {
        let o = upright(name);
        let branches = [
            "Spine",
            "Neck",
            "LeftUpLeg",
            "RightUpLeg",
            "LeftShoulder",
            "RightShoulder",
        ];
        joint.offset = if along_x && !branches.contains(&name.as_str()) {
            Vec3::new(o.length(), 0.0, 0.0)
        } else {
            o
        };
        joint.channels = if joint.parent.is_none() {
            vec![
                Channel::Xposition,
                Channel::Yposition,
                Channel::Zposition,
                Channel::Zrotation,
                Channel::Xrotation,
                Channel::Yrotation,
            ]
        } else {
            vec![Channel::Zrotation, Channel::Xrotation, Channel::Yrotation]
        };
        joint.end_site = (name == "Head").then(|| {
            if along_x {
                Vec3::new(18.0, 0.0, 0.0)
            } else {
                Vec3::new(0.0, 18.0, 0.0)
            }
        });
    }
    let frames = 3;
    let upright_clip = |skeleton: Skeleton| Clip {
        rotations: vec![Quat::IDENTITY; frames * skeleton.len()],
        root_positions: vec![Vec3::new(0.0, 98.0, 0.0); frames],
        frame_time_s: 1.0 / 60.0,
        skeleton,
    };
    if !along_x {
        return upright_clip(skeleton);
    }
    // The frames of the upright body, solved for the bones-along-X skeleton.
    let mut standing = skeleton.clone();
    for (joint, name) in standing.joints.iter_mut().zip(&names) {
        joint.offset = upright(name);
    }
    let world = ringside_core::kinematics::fk::world_positions(&upright_clip(standing));
    let n = skeleton.len();
    let poses: Vec<Vec<Vec3>> = world.chunks(n).map(<[Vec3]>::to_vec).collect();
    let (clip, worst) = ringside_core::kinematics::from_positions::clip_from_positions(
        &skeleton,
        1.0 / 60.0,
        &poses,
    );
    assert!(worst < 1e-3, "the solved frames miss by {worst} cm");
    clip
}

/// Writes `clip` as BVH into a fresh temporary folder and loads it back as a capture.
fn written_and_loaded(clip: &Clip, name: &str) -> ringside_core::Capture {
    let dir = tempfile::Builder::new()
        .prefix(&format!("ringside-{name}-"))
        .tempdir()
        .expect("temp dir");
    let path = dir.path().join(format!("{name}.bvh"));
    std::fs::write(&path, ringside_core::io::bvh_write::bvh_string(clip)).expect("write");
    ringside_core::load_capture(&path, &ringside_core::LoadOptions::default())
        .unwrap_or_else(|e| panic!("{}: {e}", path.display()))
}

/// The adult body loaded from a written BVH, upright and with its bones along X: both are
/// centimetres, 1.7-1.9 m tall, and only the second says its rest pose is not upright (by
/// that pose it stands 6 units, metres before).
#[test]
fn units_come_from_bone_lengths_when_the_rest_pose_lies_along_x() {
    for along_x in [false, true] {
        let c = written_and_loaded(&adult_body(along_x), &format!("along-x-{along_x}"));
        let u = &c.report.unit;
        println!(
            "along x {along_x}: {} {:.3} m: {}",
            u.unit.symbol(),
            u.standing_height_m,
            u.reason
        );
        assert_eq!(u.unit, LengthUnit::Centimetre, "{}", u.reason);
        assert!(
            (1.7..=1.9).contains(&u.standing_height_m),
            "{}",
            u.standing_height_m
        );
        assert_eq!(u.reason.contains("not upright"), along_x, "{}", u.reason);
    }
}

/// The upright body written Z-up (and, to check the general case, X-down) opens Y-up: the
/// report names the file's up axis, the unit and height are the Y-up body's, and every
/// joint lands within 0.01 mm of where the Y-up file puts it.
#[test]
fn z_up_captures_are_detected_from_the_motion_and_turned_y_up() {
    let upright = adult_body(false);
    let reference = written_and_loaded(&upright, "y-up");
    assert!(reference.report.axes.contains("BVH convention"));
    let want = ringside_core::kinematics::fk::world_positions(&reference.clip);
    for (up, name) in [(Vec3::Z, "+Z"), (Vec3::NEG_X, "-X")] {
        let mut turned = upright.clone();
        ringside_core::io::normalize::rotate_clip(
            &mut turned,
            Quat::from_rotation_arc(Vec3::Y, up),
        );
        let c = written_and_loaded(&turned, &format!("up{name}"));
        println!("{name}: {}", c.report.axes);
        assert!(
            c.report.axes.starts_with(&format!("{name} up")),
            "{}",
            c.report.axes
        );
        assert_eq!(c.report.unit.unit, LengthUnit::Centimetre);
        assert!((c.report.unit.standing_height_m - 1.81).abs() < 1e-3);
        let got = ringside_core::kinematics::fk::world_positions(&c.clip);
        let worst = got
            .iter()
            .zip(&want)
            .map(|(g, w)| (*g - *w).length())
            .fold(0.0_f32, f32::max);
        assert!(worst < 1e-5, "{name}: joints off by {worst} m");
    }
}

/// Body motion written on `Hips` under a static `joint_Root` (every joint with 6 channels)
/// reaches the clip: Hips' world position in every frame is where the file puts it (the
/// root's rotation applied), where the clip used to freeze it at its first frame.
#[test]
fn motion_on_the_roots_only_child_moves_the_clip() {
    let text = "HIERARCHY
ROOT joint_Root
{
OFFSET 0 0 0
CHANNELS 6 Xposition Yposition Zposition Zrotation Xrotation Yrotation
JOINT Hips
{
OFFSET 0 90 0
CHANNELS 6 Xposition Yposition Zposition Zrotation Xrotation Yrotation
JOINT Chest
{
OFFSET 0 30 0
CHANNELS 3 Zrotation Xrotation Yrotation
End Site
{
OFFSET 0 20 0
}
}
}
}
MOTION
Frames: 3
Frame Time: 0.016667
0 0 0 0 0 0 0 90 0 0 0 0 0 0 0
0 0 0 0 0 0 26.26 90 0 0 0 0 0 0 0
5 0 0 0 0 90 26.26 90 0 0 0 0 0 0 0
";
    let (clip, warnings) = ringside_core::io::bvh_read::parse_bvh(text.as_bytes())
        .expect("parse")
        .to_clip();
    println!("{warnings:?}");
    assert!(
        warnings
            .iter()
            .any(|w| w.contains("carries the body's motion")),
        "{warnings:?}"
    );
    let world = ringside_core::kinematics::fk::world_positions(&clip);
    let hips = |f: usize| world[f * clip.joint_count() + 1];
    let chest = |f: usize| world[f * clip.joint_count() + 2];
    // Frame 1: 26.26 along X; frame 2: the root 5 along X and turned 90 degrees about Y,
    // so the child's 26.26 along the root's X points along world -Z.
    let want = [
        Vec3::new(0.0, 90.0, 0.0),
        Vec3::new(26.26, 90.0, 0.0),
        Vec3::new(5.0, 90.0, -26.26),
    ];
    for (f, w) in want.iter().enumerate() {
        assert!(
            (hips(f) - *w).length() < 1e-3,
            "frame {f}: {} against {w}",
            hips(f)
        );
        assert!((chest(f) - hips(f) - Vec3::new(0.0, 30.0, 0.0)).length() < 1e-3);
    }
}

/// A Blender-named rig that stops at the forearms (each ends in an End Site where the hand
/// would be) opens without a map: each End Site becomes a wrist joint with the hand's role,
/// at the world position the hand joint had in the same body with hands, on every frame.
#[test]
fn a_forearm_end_site_is_the_wrist_of_a_rig_without_hands() {
    let with_hands = adult_body(false);
    let blender = |name: &str| -> String {
        let (side, part) = name
            .strip_prefix("Left")
            .map(|p| (".L", p))
            .or_else(|| name.strip_prefix("Right").map(|p| (".R", p)))
            .unwrap_or(("", name));
        let part = match part {
            "Hips" => "pelvis",
            "Spine" => "spine",
            "Spine1" => "spine.001",
            "Neck" => "neck",
            "Head" => "head",
            "Shoulder" => "shoulder",
            "Arm" => "upper_arm",
            "ForeArm" => "forearm",
            "Hand" => "hand",
            "UpLeg" => "thigh",
            "Leg" => "shin",
            "Foot" => "foot",
            "ToeBase" => "toe",
            other => other,
        };
        format!("{part}{side}")
    };
    // Rename, then drop the hands: each hand's offset becomes its forearm's End Site.
    let n = with_hands.joint_count();
    let keep: Vec<usize> = (0..n)
        .filter(|&j| !with_hands.skeleton.joints[j].name.ends_with("Hand"))
        .collect();
    let new_index = |j: usize| keep.iter().position(|&k| k == j);
    let mut joints: Vec<Joint> = keep
        .iter()
        .map(|&j| {
            let old = &with_hands.skeleton.joints[j];
            Joint {
                name: blender(&old.name),
                parent: old.parent.and_then(new_index),
                ..old.clone()
            }
        })
        .collect();
    for hand in (0..n).filter(|&j| with_hands.skeleton.joints[j].name.ends_with("Hand")) {
        let h = &with_hands.skeleton.joints[hand];
        let forearm = h.parent.and_then(new_index).expect("the hand's forearm");
        joints[forearm].end_site = Some(h.offset);
    }
    let rotations = with_hands
        .rotations
        .chunks_exact(n)
        .flat_map(|frame| keep.iter().map(|&j| frame[j]))
        .collect();
    let without = Clip {
        skeleton: Skeleton { joints },
        rotations,
        ..with_hands.clone()
    };
    let c = written_and_loaded(&without, "no-hands");
    println!("{:?}", c.report.warnings);
    assert!(
        c.roles.missing_required().is_empty(),
        "{:?}",
        c.roles.missing_required()
    );
    let reference = written_and_loaded(&with_hands, "with-hands");
    let want = ringside_core::kinematics::fk::world_positions(&reference.clip);
    let got = ringside_core::kinematics::fk::world_positions(&c.clip);
    for (role, name) in [
        (JointRole::LeftHand, "forearm.L_wrist"),
        (JointRole::RightHand, "forearm.R_wrist"),
    ] {
        let wrist = c.roles.joint(role);
        assert_eq!(c.clip.skeleton.joints[wrist].name, name);
        let hand = reference.roles.joint(role);
        for f in 0..c.clip.frame_count() {
            let off = (got[f * c.clip.joint_count() + wrist]
                - want[f * reference.clip.joint_count() + hand])
                .length();
            assert!(off < 1e-5, "{name}, frame {f}: {off} m from the hand");
        }
        assert!(
            c.report
                .warnings
                .iter()
                .any(|w| w.contains(name) && w.contains("End Site is taken as the wrist")),
            "{:?}",
            c.report.warnings
        );
    }
}

/// The adult body with every joint renamed `joint0`, `joint1`, ... (no name says anything)
/// opens with the same roles as its Mixamo-named original, from the hierarchy's shape: in
/// an upright T-pose, with its bones along X (where the rest pose cannot tell up or left:
/// the motion does), and written Z-up; each in centimetres, 1.81 m tall.
#[test]
fn rigs_with_meaningless_names_get_their_roles_from_the_hierarchy() {
    use ringside_core::rig::topology_roles::TOPOLOGY_MAP;
    for (case, along_x, up) in [
        ("T-pose", false, Vec3::Y),
        ("bones along X", true, Vec3::Y),
        ("Z up", false, Vec3::Z),
    ] {
        let named = adult_body(along_x);
        // Compared as loaded: a written BVH lists the joints depth first.
        let mut anonymous = named.clone();
        let named = written_and_loaded(&named, &format!("named-{}", case.replace(' ', "-")));
        let want = roles_without_spine_numbers(&named);
        for (j, joint) in anonymous.skeleton.joints.iter_mut().enumerate() {
            joint.name = format!("joint{j}");
        }
        if up != Vec3::Y {
            ringside_core::io::normalize::rotate_clip(
                &mut anonymous,
                Quat::from_rotation_arc(Vec3::Y, up),
            );
        }
        let c = written_and_loaded(&anonymous, &format!("anonymous-{}", case.replace(' ', "-")));
        println!("{case}: {:?}", c.report.warnings);
        assert_eq!(c.roles.map_name, TOPOLOGY_MAP, "{case}");
        assert_eq!(roles_without_spine_numbers(&c), want, "{case}");
        assert_eq!(c.report.unit.unit, LengthUnit::Centimetre, "{case}");
        // 1.81 m by the upright rest pose, 1.77 m by the bones where it lies along X.
        assert!(
            (c.report.unit.standing_height_m - named.report.unit.standing_height_m).abs() < 1e-6,
            "{case}: {} vs {}",
            c.report.unit.standing_height_m,
            named.report.unit.standing_height_m
        );
        assert!(
            c.report
                .warnings
                .iter()
                .any(|w| w.contains("hierarchy's shape") && w.contains("LeftHand")),
            "{case}: {:?}",
            c.report.warnings
        );
        assert!(
            c.report
                .warnings
                .iter()
                .any(|w| w.contains("in 8 of 8 frames")),
            "{case}: sides from every frame looked at: {:?}",
            c.report.warnings
        );
    }
}

/// The same body turned to face -Z in every frame and with its rest pose mirrored (left
/// limbs at -X): the rest pose's convention would swap the sides, the motion does not.
#[test]
fn topology_sides_follow_the_motion_not_the_rest_pose() {
    let named = adult_body(false);
    let want = roles_without_spine_numbers(&written_and_loaded(&named, "named-turned"));
    // World positions of the body turned half a turn about Y, solved for a skeleton whose
    // rest offsets are mirrored in X (so the rest pose puts the left limbs at -X).
    let turned = {
        let mut c = named.clone();
        ringside_core::io::normalize::rotate_clip(
            &mut c,
            Quat::from_rotation_y(std::f32::consts::PI),
        );
        c
    };
    let mut mirrored = named.skeleton.clone();
    for (j, joint) in mirrored.joints.iter_mut().enumerate() {
        joint.offset.x = -joint.offset.x;
        joint.name = format!("joint{j}");
    }
    let world = ringside_core::kinematics::fk::world_positions(&turned);
    let n = mirrored.len();
    let poses: Vec<Vec<Vec3>> = world.chunks(n).map(<[Vec3]>::to_vec).collect();
    let (clip, worst) = ringside_core::kinematics::from_positions::clip_from_positions(
        &mirrored,
        1.0 / 60.0,
        &poses,
    );
    assert!(worst < 1e-3, "the solved frames miss by {worst} cm");
    let c = written_and_loaded(&clip, "anonymous-turned");
    println!("{:?}", c.report.warnings);
    assert_eq!(roles_without_spine_numbers(&c), want);
}

/// Every role and its joint, the spine's numbered roles as one set (maps number a chest
/// `Spine1` or `Spine2`; the joints are what matter).
fn roles_without_spine_numbers(
    c: &ringside_core::Capture,
) -> (Vec<(JointRole, usize)>, Vec<usize>) {
    use JointRole as R;
    let spine = [R::Spine, R::Spine1, R::Spine2, R::Spine3];
    let (mut numbered, rest): (Vec<_>, Vec<_>) =
        c.roles.found().partition(|(r, _)| spine.contains(r));
    numbered.sort_by_key(|&(_, j)| j);
    (rest, numbered.into_iter().map(|(_, j)| j).collect())
}

/// The upright body in every length unit, and in an A-pose (forearms and hands 45 degrees
/// down): each opens in its own unit at 1.81 m with the roles of the centimetre T-pose,
/// named and anonymous (roles then from the hierarchy).
#[test]
fn every_unit_and_an_a_pose_open_alike() {
    let reference = written_and_loaded(&adult_body(false), "unit-reference");
    let want = roles_without_spine_numbers(&reference);
    let a_pose = {
        let mut c = adult_body(false);
        for joint in &mut c.skeleton.joints {
            if joint.name.ends_with("ForeArm") || joint.name.ends_with("Hand") {
                let o = joint.offset;
                let d = std::f32::consts::FRAC_1_SQRT_2;
                joint.offset = Vec3::new(o.x * d, -o.x.abs() * d, 0.0);
            }
        }
        c
    };
    let cases = [
        ("metres", LengthUnit::Metre, 0.01, false),
        ("millimetres", LengthUnit::Millimetre, 10.0, false),
        ("inches", LengthUnit::Inch, 1.0 / 2.54, false),
        ("A-pose", LengthUnit::Centimetre, 1.0, true),
    ];
    for (case, unit, per_cm, a) in cases {
        let mut clip = if a { a_pose.clone() } else { adult_body(false) };
        ringside_core::io::normalize::scale_clip(&mut clip, per_cm);
        for anonymous in [false, true] {
            let mut clip = clip.clone();
            if anonymous {
                for (j, joint) in clip.skeleton.joints.iter_mut().enumerate() {
                    joint.name = format!("joint{j}");
                }
            }
            let c = written_and_loaded(&clip, &format!("unit-{case}-{anonymous}"));
            let u = &c.report.unit;
            assert_eq!(u.unit, unit, "{case}: {}", u.reason);
            assert!(
                (u.standing_height_m - 1.81).abs() < 2e-3,
                "{case}: {} m",
                u.standing_height_m
            );
            assert_eq!(
                roles_without_spine_numbers(&c),
                want,
                "{case}, anonymous {anonymous}"
            );
        }
    }
}
