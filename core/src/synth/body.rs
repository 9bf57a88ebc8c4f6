//! The synthesized boxer's skeleton: the 23-joint Xsens BVH layout and channel order, with
//! bone lengths of the real Xsens take (`xsens_upper_body_60hz.bvh`, 1.634 m) scaled to the
//! requested height.

use glam::Vec3;

use crate::rig::roles::{JointRole, RoleTable};
use crate::rig::skeleton::{Channel, Joint, Skeleton};

/// Standing height of the reference skeleton below, metres.
const REFERENCE_HEIGHT_M: f32 = 1.633_8;

/// (name, parent, offset in cm, end site in cm) of one joint.
type JointSpec = (&'static str, Option<usize>, [f32; 3], Option<[f32; 3]>);

/// The Xsens MVN BVH skeleton.
const XSENS: [JointSpec; 23] = [
    ("Hips", None, [0.0, 0.0, 0.0], None),
    ("Chest", Some(0), [0.0, 11.495_99, -0.022_047], None),
    ("Chest2", Some(1), [0.0, 9.325_056, 0.040_047], None),
    ("Chest3", Some(2), [0.0, 8.424_026, 0.0], None),
    ("Chest4", Some(3), [0.0, 8.424_026, 0.0], None),
    ("Neck", Some(4), [0.0, 12.020_342, 0.0], None),
    (
        "Head",
        Some(5),
        [0.0, 8.654_99, 0.030_798],
        Some([0.0, 17.150_5, -0.017_569]),
    ),
    ("RightCollar", Some(4), [-2.821_348, 6.732_182, 0.0], None),
    ("RightShoulder", Some(7), [-13.824_266, 0.0, 0.0], None),
    ("RightElbow", Some(8), [-26.369_738, 0.0, 0.0], None),
    (
        "RightWrist",
        Some(9),
        [-21.766_26, 0.0, 0.009_022],
        Some([-16.375_26, 0.0, 0.0]),
    ),
    ("LeftCollar", Some(4), [2.821_348, 6.732_182, 0.0], None),
    ("LeftShoulder", Some(11), [13.824_266, 0.0, 0.0], None),
    ("LeftElbow", Some(12), [26.369_738, 0.0, 0.0], None),
    (
        "LeftWrist",
        Some(13),
        [21.766_26, 0.0, 0.009_022],
        Some([16.375_26, 0.0, 0.0]),
    ),
    (
        "RightHip",
        Some(0),
        [-9.511_465, 0.108_029, 0.011_023],
        None,
    ),
    ("RightKnee", Some(15), [0.0, -39.587_65, -0.004_791], None),
    ("RightAnkle", Some(16), [0.0, -40.034_99, 0.030_11], None),
    (
        "RightToe",
        Some(17),
        [0.0, -7.051_814, 15.018_475],
        Some([0.0, -1.314_706, 5.387_527]),
    ),
    ("LeftHip", Some(0), [9.511_465, 0.108_029, 0.011_023], None),
    ("LeftKnee", Some(19), [0.0, -39.587_65, -0.004_791], None),
    ("LeftAnkle", Some(20), [0.0, -40.034_99, 0.030_11], None),
    (
        "LeftToe",
        Some(21),
        [0.0, -7.051_814, 15.018_475],
        Some([0.0, -1.314_706, 5.387_527]),
    ),
];

/// The Xsens skeleton in metres for a boxer `height_m` tall, with Xsens' channel layout
/// (root `Xposition Yposition Zposition Yrotation Xrotation Zrotation`, joints
/// `Yrotation Xrotation Zrotation`).
#[must_use]
pub fn xsens_skeleton(height_m: f32) -> Skeleton {
    let scale = 0.01 * height_m / REFERENCE_HEIGHT_M;
    let rot = [Channel::Yrotation, Channel::Xrotation, Channel::Zrotation];
    let joints = XSENS
        .iter()
        .map(|(name, parent, offset, end)| {
            let mut channels = Vec::new();
            if parent.is_none() {
                channels.extend([Channel::Xposition, Channel::Yposition, Channel::Zposition]);
            }
            channels.extend(rot);
            Joint {
                name: (*name).to_owned(),
                parent: *parent,
                offset: Vec3::from(*offset) * scale,
                channels,
                end_site: end.map(|e| Vec3::from(e) * scale),
            }
        })
        .collect();
    Skeleton { joints }
}

/// Roles of the synthesized skeleton (the Xsens BVH map applied to it).
#[must_use]
pub fn xsens_roles() -> RoleTable {
    use JointRole as R;
    RoleTable::from_pairs(
        "Xsens BVH",
        [
            (R::Hips, 0),
            (R::Spine, 1),
            (R::Spine1, 2),
            (R::Spine2, 3),
            (R::Spine3, 4),
            (R::Neck, 5),
            (R::Head, 6),
            (R::RightShoulder, 7),
            (R::RightUpperArm, 8),
            (R::RightForeArm, 9),
            (R::RightHand, 10),
            (R::LeftShoulder, 11),
            (R::LeftUpperArm, 12),
            (R::LeftForeArm, 13),
            (R::LeftHand, 14),
            (R::RightUpperLeg, 15),
            (R::RightLowerLeg, 16),
            (R::RightFoot, 17),
            (R::RightToe, 18),
            (R::LeftUpperLeg, 19),
            (R::LeftLowerLeg, 20),
            (R::LeftFoot, 21),
            (R::LeftToe, 22),
        ],
    )
}
