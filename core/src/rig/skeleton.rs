//! The joint hierarchy of a capture: names, parents, rest offsets, channels and end sites.

use glam::{EulerRot, Quat, Vec3};
use serde::{Deserialize, Serialize};

/// One BVH-style motion channel of a joint.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Serialize, Deserialize)]
pub enum Channel {
    /// Translation along the parent's X axis.
    Xposition,
    /// Translation along the parent's Y axis.
    Yposition,
    /// Translation along the parent's Z axis.
    Zposition,
    /// Rotation about the X axis.
    Xrotation,
    /// Rotation about the Y axis.
    Yrotation,
    /// Rotation about the Z axis.
    Zrotation,
}

impl Channel {
    /// The Xsens layout of a joint's channels, for formats that key rotations rather than
    /// name channels: the root's position, then `Zrotation Xrotation Yrotation`.
    #[must_use]
    pub fn xsens_layout(root: bool) -> Vec<Self> {
        let position = [Self::Xposition, Self::Yposition, Self::Zposition];
        let rotation = [Self::Zrotation, Self::Xrotation, Self::Yrotation];
        if root {
            position.into_iter().chain(rotation).collect()
        } else {
            rotation.to_vec()
        }
    }

    /// Parses a BVH channel name (`Xposition` ... `Zrotation`, case-insensitive).
    #[must_use]
    pub fn parse(name: &str) -> Option<Self> {
        const NAMES: [(&str, Channel); 6] = [
            ("xposition", Channel::Xposition),
            ("yposition", Channel::Yposition),
            ("zposition", Channel::Zposition),
            ("xrotation", Channel::Xrotation),
            ("yrotation", Channel::Yrotation),
            ("zrotation", Channel::Zrotation),
        ];
        NAMES
            .iter()
            .find(|(n, _)| n.eq_ignore_ascii_case(name))
            .map(|(_, c)| *c)
    }

    /// The BVH spelling of this channel.
    #[must_use]
    pub fn name(self) -> &'static str {
        match self {
            Channel::Xposition => "Xposition",
            Channel::Yposition => "Yposition",
            Channel::Zposition => "Zposition",
            Channel::Xrotation => "Xrotation",
            Channel::Yrotation => "Yrotation",
            Channel::Zrotation => "Zrotation",
        }
    }

    /// True for the three rotation channels.
    #[must_use]
    pub fn is_rotation(self) -> bool {
        matches!(
            self,
            Channel::Xrotation | Channel::Yrotation | Channel::Zrotation
        )
    }

    /// Unit axis of this channel.
    #[must_use]
    pub fn axis(self) -> Vec3 {
        match self {
            Channel::Xposition | Channel::Xrotation => Vec3::X,
            Channel::Yposition | Channel::Yrotation => Vec3::Y,
            Channel::Zposition | Channel::Zrotation => Vec3::Z,
        }
    }

    /// Index of the axis (0 = X, 1 = Y, 2 = Z).
    #[must_use]
    pub fn axis_index(self) -> usize {
        match self {
            Channel::Xposition | Channel::Xrotation => 0,
            Channel::Yposition | Channel::Yrotation => 1,
            Channel::Zposition | Channel::Zrotation => 2,
        }
    }
}

/// One joint of a [`Skeleton`].
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Joint {
    /// Name as written in the file.
    pub name: String,
    /// Index of the parent joint; `None` for the root.
    pub parent: Option<usize>,
    /// Rest translation from the parent joint, in the parent's frame (file units until
    /// normalization, metres after).
    pub offset: Vec3,
    /// Motion channels in file order (BVH layout; rotations compose in this order).
    pub channels: Vec<Channel>,
    /// Offset of the End Site below this joint, if the file has one.
    pub end_site: Option<Vec3>,
}

/// Joints in parent-before-child order.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct Skeleton {
    /// The joints; `joints[0]` is the root and every parent index is smaller than its child's.
    pub joints: Vec<Joint>,
}

impl Skeleton {
    /// Number of joints.
    #[must_use]
    pub fn len(&self) -> usize {
        self.joints.len()
    }

    /// True when there are no joints.
    #[must_use]
    pub fn is_empty(&self) -> bool {
        self.joints.is_empty()
    }

    /// Index of the joint called `name` (exact match).
    #[must_use]
    pub fn index_of(&self, name: &str) -> Option<usize> {
        self.joints.iter().position(|j| j.name == name)
    }

    /// Parent of every joint (`None` for the root), in joint order.
    #[must_use]
    pub fn parents(&self) -> Vec<Option<usize>> {
        self.joints.iter().map(|j| j.parent).collect()
    }

    /// Names of all joints in order.
    pub fn names(&self) -> impl Iterator<Item = &str> {
        self.joints.iter().map(|j| j.name.as_str())
    }

    /// Total number of channels over all joints (the width of a BVH motion row).
    #[must_use]
    pub fn channel_count(&self) -> usize {
        self.joints.iter().map(|j| j.channels.len()).sum()
    }

    /// Multiplies every offset and end site by `scale` (unit conversion).
    pub fn scale(&mut self, scale: f32) {
        for joint in &mut self.joints {
            joint.offset *= scale;
            if let Some(end) = &mut joint.end_site {
                *end *= scale;
            }
        }
    }

    /// True when every parent index precedes its child (the invariant FK relies on).
    #[must_use]
    pub fn is_topologically_ordered(&self) -> bool {
        self.joints.iter().enumerate().all(|(i, j)| match j.parent {
            None => i == 0,
            Some(p) => p < i,
        })
    }
}

/// The rotation channels of a joint as a glam Euler order, when they are a full permutation
/// of X, Y, Z (BVH `Zrotation Xrotation Yrotation` is intrinsic `EulerRot::ZXY`).
#[must_use]
pub fn euler_order(channels: &[Channel]) -> Option<EulerRot> {
    let axes: Vec<usize> = channels
        .iter()
        .filter(|c| c.is_rotation())
        .map(|c| c.axis_index())
        .collect();
    Some(match axes.as_slice() {
        [0, 1, 2] => EulerRot::XYZ,
        [0, 2, 1] => EulerRot::XZY,
        [1, 0, 2] => EulerRot::YXZ,
        [1, 2, 0] => EulerRot::YZX,
        [2, 0, 1] => EulerRot::ZXY,
        [2, 1, 0] => EulerRot::ZYX,
        _ => return None,
    })
}

/// Composes rotation channel values (radians, in channel order) into one rotation:
/// `R = R_c1 * R_c2 * R_c3`, i.e. intrinsic rotations in the listed order.
#[must_use]
pub fn compose_rotation(channels: &[Channel], angles_rad: impl Iterator<Item = f32>) -> Quat {
    let mut q = Quat::IDENTITY;
    for (c, a) in channels.iter().filter(|c| c.is_rotation()).zip(angles_rad) {
        let r = match c.axis_index() {
            0 => Quat::from_rotation_x(a),
            1 => Quat::from_rotation_y(a),
            _ => Quat::from_rotation_z(a),
        };
        q *= r;
    }
    q
}
